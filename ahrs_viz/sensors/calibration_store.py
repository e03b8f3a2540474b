"""Calibrations in a device profile YAML file: read them, and write sections without losing the rest.

The schema is in docs/calibration.md; the mapping <-> record conversion is
:meth:`ahrs_viz.sensors.calibration.Calibration.to_profile` / ``from_profile``.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

import yaml

from ..config import read_yaml
from ..errors import UserError
from .calibration import Calibration, merge_sections

log = logging.getLogger(__name__)

HEADER = "# ahrs-viz device profile; calibration keys are described in docs/calibration.md\n"


PROFILE_SUFFIXES = (".yaml", ".yml")


def _refused(text, why: str) -> UserError:
    log.warning("save calibration: refused %r: %s", text, why)
    return UserError(f"{text}: {why}" if text else why)


def safe_profile_path(text: str, folders) -> Path:
    """The profile file a user typed (the dashboard's save field), refused unless it is a ``.yaml``
    file inside one of ``folders`` (the current folder and configured ones) after resolving ``..``
    and symbolic links, in a folder that exists, not hidden, and either new or a device profile
    already (so no other YAML there, a settings file, a maneuver, a CI file, is ever rewritten). A
    browser can write files only there. Every refusal is logged."""
    text = (text if isinstance(text, str) else "").strip()
    if not text:
        raise _refused("", "give a profile file name, e.g. my-board.yaml")
    if "\x00" in text or len(text) > 1000:
        raise _refused(text[:80], "not a file name")
    roots = [Path(f).resolve() for f in folders]
    path = Path(text)
    if not path.is_absolute():
        path = roots[0] / path
    try:
        path = path.resolve()
    except (OSError, RuntimeError):  # a symlink loop, a name too long
        raise _refused(text, "not a file name") from None
    if path.suffix.lower() not in PROFILE_SUFFIXES:
        raise _refused(text, "a profile is a .yaml file")
    root = next((r for r in roots if path.is_relative_to(r)), None)
    if root is None:
        raise _refused(text, f"outside the folders profiles may be saved in ({', '.join(map(str, roots))})")
    if any(part.startswith(".") for part in path.relative_to(root).parts):
        raise _refused(text, "a hidden file or folder")
    if not path.parent.is_dir():
        raise _refused(text, f"the folder {path.parent} does not exist")
    if path.exists():
        if not path.is_file():
            raise _refused(text, "not a regular file")
        from .profiles import load_profile

        try:
            load_profile(str(path))
        except UserError:
            raise _refused(text, "exists and is not a device profile: not overwritten") from None
    return path


def load_calibration(path: str | Path) -> Calibration:
    """The calibrations of the profile at ``path`` (sections without calibration keys are inactive)."""
    return Calibration.from_profile(read_yaml(path), str(path))


def _has_own_comments(text: str) -> bool:
    return any(line.lstrip().startswith("#") and line != HEADER.rstrip("\n") for line in text.splitlines())


def update_profile(path: str | Path, sections: Mapping[str, Mapping]) -> Path | None:
    """Write ``sections`` (e.g. ``{"magnetometer": {...}}``) into the profile at ``path``.

    Only the given keys of the given sections change; every other key and section stays as it was. A
    missing file is created. The file is replaced atomically (written beside it, then renamed), so a
    crash leaves the old or the new profile, never half of one. YAML comments cannot be kept by
    ``yaml.safe_dump``: when the old file had any, it is first copied to ``PATH.bak``, whose path is
    returned (None otherwise).
    """
    path = Path(path)
    backup = None
    old = {}
    if path.exists():
        if path.is_dir():
            raise UserError(f"{path}: is a folder, not a profile file")
        old = read_yaml(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as e:
            raise UserError(f"{path}: cannot read ({e.strerror or e})") from None
        if _has_own_comments(text):
            backup = path.with_name(path.name + ".bak")
            try:
                shutil.copy2(path, backup)
            except OSError as e:
                raise UserError(f"{backup}: cannot keep a copy of the old profile ({e.strerror or e})") from None
    data = merge_sections(old, sections)
    body = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, allow_unicode=True, width=100)
    text = HEADER + body
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as e:
        raise UserError(f"{path}: cannot write ({e.strerror or e})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        if path.exists():
            shutil.copymode(path, tmp)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise UserError(f"{path}: cannot write ({e.strerror or e})") from None
    return backup

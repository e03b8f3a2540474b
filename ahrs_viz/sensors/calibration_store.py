"""Calibrations in a device profile YAML file: read them, and write sections without losing the rest.

The schema is in docs/calibration.md; the mapping <-> record conversion is
:meth:`ahrs_viz.sensors.calibration.Calibration.to_profile` / ``from_profile``.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Mapping

import yaml

from ..config import read_yaml
from ..errors import UserError
from .calibration import Calibration, merge_sections

HEADER = "# ahrs-viz device profile; calibration keys are described in docs/calibration.md\n"


PROFILE_SUFFIXES = (".yaml", ".yml")


def safe_profile_path(text: str, folders) -> Path:
    """The profile file a user typed (the dashboard's save field), refused unless it is a ``.yaml``
    file inside one of ``folders`` (the current folder and configured ones) after resolving ``..``
    and symbolic links, in a folder that exists. A browser can write files only there."""
    text = (text or "").strip()
    if not text:
        raise UserError("give a profile file name, e.g. my-board.yaml")
    if "\x00" in text:
        raise UserError(f"{text!r}: not a file name")
    roots = [Path(f).resolve() for f in folders]
    path = Path(text)
    if not path.is_absolute():
        path = roots[0] / path
    path = path.resolve()
    if path.suffix.lower() not in PROFILE_SUFFIXES:
        raise UserError(f"{text}: a profile is a .yaml file")
    if not any(path.is_relative_to(r) for r in roots):
        raise UserError(f"{text}: outside the folders profiles may be saved in ({', '.join(map(str, roots))})")
    if not path.parent.is_dir():
        raise UserError(f"{text}: the folder {path.parent} does not exist")
    if path.exists() and not path.is_file():
        raise UserError(f"{text}: not a regular file")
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

"""The recordings browser's folders, and the one way from a name to a file inside them.

The browser lists the shipped ``recordings/``, the current folder's ``recordings/`` and the folders
the configuration names (``replay.folders``), and nothing else. A name that comes back from a
browser is untrusted (any client can send any string): :func:`resolve_in` is the only function that
turns one into a path, and it refuses — and logs — anything that is not a plain relative name of a
regular file inside the folder once every symlink is followed.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path, PurePosixPath, PureWindowsPath

from ..errors import UserError
from ..resources import data_dir

log = logging.getLogger(__name__)

# ours, BROAD's, and flight controllers' logs: PX4 ULog, ArduPilot DataFlash (binary, text), ROS 2 bag storage
EXTENSIONS = (".rec", ".csv", ".csv.gz", ".hdf5", ".h5", ".ulg", ".bin", ".log", ".mcap", ".db3")
MAX_DEPTH = 3  # folder levels listed below each folder
MAX_LISTED = 2000


class UnsafePath(UserError):
    """A name that would lead outside its folder (or to no regular file): refused."""


def _refuse(folder, name, why: str) -> UnsafePath:
    log.warning("recordings browser: refused %r in %s: %s", name, folder, why)
    return UnsafePath(f"{name!r}: {why}")


def resolve_in(folder: str | Path, name: str) -> Path:
    """The regular file ``name`` inside ``folder``, every symlink followed; :class:`UnsafePath` for a
    name that is absolute, has a drive, a backslash, a NUL or a ``..`` part, or resolves outside the
    folder (through a symlink) or to anything but a regular file. Every refusal is logged."""
    if not isinstance(name, str) or not name.strip():
        raise _refuse(folder, name, "not a file name")
    if "\x00" in name or "\\" in name:
        raise _refuse(folder, name, "not a plain relative name")
    pure = PurePosixPath(name)
    if pure.is_absolute() or PureWindowsPath(name).drive or name.startswith("~"):
        raise _refuse(folder, name, "not a plain relative name")
    if ".." in pure.parts:
        raise _refuse(folder, name, "leads out of the folder")
    try:
        root = Path(folder).resolve(strict=True)
        target = (root / pure).resolve(strict=True)
    except (OSError, RuntimeError):  # missing, a symlink loop, no permission
        raise _refuse(folder, name, "no such file") from None
    if root not in target.parents:
        raise _refuse(folder, name, "leads out of the folder (a symlink)")
    if not target.is_file():
        raise _refuse(folder, name, "not a regular file")
    return target


@dataclass(frozen=True)
class Folder:
    label: str  # what the browser shows
    path: Path  # as configured (absolute)
    configured: bool = False  # from the configuration or --folder (written to by exports)

    @property
    def exists(self) -> bool:
        return self.path.is_dir()


def replay_folders(configured=(), cwd: str | Path | None = None) -> list[Folder]:
    """The shipped recordings, ``./recordings`` and the configured folders (``~`` expanded, relative
    ones under ``cwd``), each once; configured ones first, so exports go to the first of them."""
    cwd = Path.cwd() if cwd is None else Path(cwd)
    out: list[Folder] = []
    seen: set[Path] = set()

    def add(label: str, path: Path, configured: bool = False) -> None:
        path = path if path.is_absolute() else cwd / path
        key = path.resolve()
        if key not in seen:
            seen.add(key)
            out.append(Folder(label, path, configured))

    for f in configured:
        add(str(f), Path(os.path.expanduser(str(f))), True)
    add("recordings", cwd / "recordings")
    add("shipped", data_dir("recordings"))
    return out


@dataclass(frozen=True)
class Entry:
    folder: Folder
    name: str  # relative to the folder, with /
    size: int

    @property
    def key(self) -> str:
        """What the browser lists and sends back."""
        return f"{self.folder.label}: {self.name}"

    def path(self) -> Path:
        return resolve_in(self.folder.path, self.name)


def _wanted(name: str) -> bool:
    return not name.startswith(".") and name.lower().endswith(EXTENSIONS)


def list_recordings(folders) -> list[Entry]:
    """The replayable files of each folder (and its subfolders, a few levels down), by folder then
    name; only those :func:`resolve_in` accepts."""
    out: list[Entry] = []
    for folder in folders:
        if not folder.exists:
            continue
        found: list[str] = []
        stack = [(folder.path, "", 0)]
        while stack and len(found) < MAX_LISTED:
            path, prefix, depth = stack.pop()
            try:
                items = list(os.scandir(path))
            except OSError:
                continue
            for e in items:
                rel = f"{prefix}{e.name}"
                if e.is_dir(follow_symlinks=False):
                    if depth + 1 < MAX_DEPTH and not e.name.startswith("."):
                        stack.append((Path(e.path), rel + "/", depth + 1))
                elif _wanted(e.name):
                    found.append(rel)
        for rel in sorted(found):
            try:
                p = resolve_in(folder.path, rel)
            except UnsafePath:
                continue
            out.append(Entry(folder, rel, p.stat().st_size))
    return out


def export_folder(folders) -> Path:
    """Where the GUI writes exports: the first configured folder, else ``./recordings`` (created)."""
    for f in folders:
        if f.configured:
            return f.path
    for f in folders:
        if f.label == "recordings":
            return f.path
    return Path.cwd() / "recordings"


def new_file(folder: Path, stem: str, suffix: str) -> Path:
    """A new file in ``folder`` (created empty, never overwriting): ``stem + suffix``, else with
    ``-2``, ``-3`` ... appended. The stem is made of safe characters only."""
    safe = "".join(c if c.isalnum() or c in "-_.+" else "_" for c in stem).strip("._") or "export"
    folder.mkdir(parents=True, exist_ok=True)
    for k in range(1, 1000):
        p = folder / (safe + ("" if k == 1 else f"-{k}") + suffix)
        try:
            with open(p, "x"):
                return p
        except FileExistsError:
            continue
    raise UserError(f"{folder}: too many files named {safe}*{suffix}")

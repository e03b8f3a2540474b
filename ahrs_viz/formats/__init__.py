"""Readers for every supported file, all returning :class:`ahrs_viz.samples.ImuData`.

``load(path)`` tells the format from the file's content, not its name: BROAD HDF5 (by the HDF5
signature), an ahrs-viz recording (by its first line) or plain CSV (by its header row).
"""

from __future__ import annotations

import zlib
from pathlib import Path

from ..errors import FormatError, UserError
from ..samples import ImuData
from . import broad, plain_csv

FORMATS = ("csv", "broad", "recording")


def detect_format(path: str | Path) -> str:
    path = Path(path)
    if not path.exists():
        raise UserError(f"{path}: no such file")
    if path.is_dir():
        raise UserError(f"{path}: is a folder, not a file")
    try:
        if broad.looks_like_hdf5(path):
            return "broad"
        from .. import recording

        if recording.looks_like_recording(path):
            return "recording"
        if plain_csv.looks_like_csv(path):
            return "csv"
    except PermissionError:
        raise UserError(f"{path}: permission denied") from None
    raise FormatError(
        f"{path}: unknown format (expected a plain CSV with header "
        f"{','.join(plain_csv.REQUIRED + plain_csv.MAG)}, an ahrs-viz recording or a BROAD HDF5 trial)"
    )


def load(path: str | Path, config=None, calibrated: bool = True) -> ImuData:
    """Read any supported file. ``config`` (a device profile) decodes recordings of raw devices;
    ``calibrated=False`` reads a recording without its profile's calibration stage."""
    kind = detect_format(path)
    try:
        if kind == "broad":
            return broad.read_broad(path)
        if kind == "recording":
            from .. import recording

            return recording.load_recording(path, config=config, calibrated=calibrated)
        return plain_csv.read_csv(path)
    except (EOFError, zlib.error, OSError, UnicodeDecodeError) as e:
        # a cut .gz, a disk error, bytes that are no text: the file's fault, said in one line
        why = getattr(e, "strerror", None) or str(e) or type(e).__name__
        raise FormatError(f"{path}: cannot read it as {kind} ({why})") from None

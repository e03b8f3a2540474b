"""Readers for every supported file, all returning :class:`ahrs_viz.samples.ImuData`.

``load(path)`` tells the format from the file's content, not its name: BROAD HDF5 (by the HDF5
signature), an ahrs-viz recording (by its first line), Parquet (by its signature) or plain CSV (by
its header row).
"""

from __future__ import annotations

import zlib
from pathlib import Path

from ..errors import FormatError, UserError
from ..samples import ImuData
from . import broad, parquet, plain_csv
from ..limits import check_rows, check_times

FORMATS = ("csv", "broad", "recording", "parquet")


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
        if parquet.looks_like_parquet(path):
            return "parquet"
        if plain_csv.looks_like_csv(path):
            return "csv"
    except PermissionError:
        raise UserError(f"{path}: permission denied") from None
    raise FormatError(
        f"{path}: unknown format (expected a plain CSV with header "
        f"{','.join(plain_csv.REQUIRED + plain_csv.MAG)}, Parquet with those columns, an ahrs-viz recording or a "
        "BROAD HDF5 trial)"
    )


def load(path: str | Path, config=None, calibrated: bool = True) -> ImuData:
    """Read any supported file. ``config`` (a device profile) decodes a recording through its
    calibration stage (as live), and calibrates a plain CSV or BROAD file with the profile's
    calibration keys; ``calibrated=False`` reads a recording without its calibration stage."""
    kind = detect_format(path)
    try:
        if kind == "recording":
            from .. import recording

            return recording.load_recording(path, config=config, calibrated=calibrated)
        read = {"broad": broad.read_broad, "parquet": parquet.read_parquet, "csv": plain_csv.read_csv}[kind]
        data = read(path)
    except (EOFError, zlib.error, OSError, UnicodeDecodeError) as e:
        # a cut .gz, a disk error, bytes that are no text: the file's fault, said in one line
        why = getattr(e, "strerror", None) or str(e) or type(e).__name__
        raise FormatError(f"{path}: cannot read it as {kind} ({why})") from None
    check_rows(path, len(data.t), "samples")
    if kind not in ("csv", "parquet"):  # (those readers check their rows themselves)
        check_times(path, data.t, 1, "sample")
    if config is not None and calibrated:
        data = apply_profile(data, config)
    return data


def apply_profile(data: ImuData, profile) -> ImuData:
    """``data`` (body axes already) with ``profile``'s calibrations applied (``meta["calibration"]``
    lists them). The profile's mounting is not: such files are in the vehicle's body axes."""
    import numpy as np

    from ..rotation import axis_remap_matrix

    from ..sensors.device import CalibrationStage

    cal = profile.calibration()
    out = cal.apply_data(data)
    out.meta["calibration_stage"] = CalibrationStage.of(cal)
    if not np.allclose(axis_remap_matrix(profile.mounting), np.eye(3)):
        out.meta["warnings"] = list(out.meta.get("warnings", [])) + [
            f"{data.meta.get('path', 'input')}: the profile's mounting {profile.mounting} is not applied "
            "(plain CSV and BROAD files are in body axes already)"]
    return out

"""Readers for every supported file, all returning :class:`ahrs_viz.samples.ImuData`.

``load(path)`` tells the format from the file's content, not its name: BROAD HDF5 (by the HDF5
signature), PX4 ULog (its magic bytes), ArduPilot DataFlash (a binary log's first FMT message
header, a text log's ``FMT,`` line), a ROS 2 bag (a folder with ``metadata.yaml``, an MCAP file's
magic, an SQLite ``.db3``), an ahrs-viz recording (by its first line), Parquet (by its signature) or
plain CSV (by its header row).

Beside the readers: the writers of the formats ahrs-viz writes (:mod:`.plain_csv`, :mod:`.recording`,
which a live source records through) and the GPS files (:mod:`.gps`). A format may decode through
:mod:`ahrs_viz.sensors` (a recording through its device); it never imports a source.
"""

from __future__ import annotations

import zlib
from pathlib import Path
from typing import TYPE_CHECKING

from ..errors import FormatError, UserError
from ..limits import check_rows, check_times
from ..samples import ImuData
from . import broad, parquet, plain_csv

if TYPE_CHECKING:
    from ..sensors.profiles import DeviceProfile

FORMATS = ("csv", "broad", "recording", "ulog", "dataflash", "rosbag", "parquet")
FLIGHT_LOGS = ("ulog", "dataflash", "rosbag")  # the formats ``imu=`` picks a sensor of


def detect_format(path: str | Path) -> str:
    path = Path(path)
    if not path.exists():
        raise UserError(f"{path}: no such file")
    from . import dataflash, rosbag, ulog

    if path.is_dir():
        if rosbag.looks_like_bag(path):
            return "rosbag"
        raise UserError(f"{path}: is a folder, not a file (nor a ROS 2 bag: no metadata.yaml)")
    try:
        if broad.looks_like_hdf5(path):
            return "broad"
        if ulog.looks_like_ulog(path):
            return "ulog"
        if dataflash.looks_like_dataflash(path):
            return "dataflash"
        if rosbag.looks_like_bag(path):
            return "rosbag"
        from . import recording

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
        f"{','.join(plain_csv.REQUIRED + plain_csv.MAG)}, Parquet with those columns, an ahrs-viz recording, a "
        "BROAD HDF5 trial, a PX4 ULog, an ArduPilot DataFlash log or a ROS 2 bag)"
    )


def load(
    path: str | Path, config: DeviceProfile | None = None, calibrated: bool = True, imu: int | None = None
) -> ImuData:
    """Read any supported file. ``config`` (a device profile) decodes a recording through its
    calibration stage (as live), and calibrates any other file with the profile's calibration keys;
    ``calibrated=False`` reads a recording without its calibration stage. ``imu``: which IMU of a
    flight log (a ULog's sensor_gyro/sensor_accel instance, a DataFlash IMU instance, the n-th
    Imu topic of a bag; None: the one the flight controller selected, or the bag's busiest)."""
    kind = detect_format(path)
    if imu is not None and kind not in FLIGHT_LOGS:
        raise UserError(
            f"{path}: --imu picks a sensor of a flight log (ULog, DataFlash, ROS 2 bag), not of a {kind} file"
        )
    try:
        if kind == "recording":
            from . import recording

            return recording.load_recording(path, config=config, calibrated=calibrated)
        if kind in FLIGHT_LOGS:
            from . import dataflash, rosbag, ulog

            reader = {"ulog": ulog.read_ulog, "dataflash": dataflash.read_dataflash, "rosbag": rosbag.read_bag}[kind]
            try:
                data = reader(path, imu=imu)
            except (ValueError, TypeError, IndexError, KeyError, OverflowError, MemoryError) as e:
                # what a log's content still throws past its reader's checks: the file's fault, one line
                raise FormatError(f"{path}: cannot read it as {kind} ({type(e).__name__}: {e})") from None
        else:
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


def apply_profile(data: ImuData, profile: DeviceProfile) -> ImuData:
    """``data`` (body axes already) with ``profile``'s calibrations applied (``meta["calibration"]``
    lists them). The profile's mounting is not: such files are in the vehicle's body axes."""
    import numpy as np

    from ..rotation import axis_remap_matrix
    from ..sensors.device import CalibrationStage

    cal = profile.calibration()
    out = cal.apply_data(data)
    out.meta["calibration_stage"] = CalibrationStage.of(cal)
    out.meta["gyro_range_dps"] = profile.gyro_limit_dps()  # the profile's device: where its gyro clips
    if not np.allclose(axis_remap_matrix(profile.mounting), np.eye(3)):
        out.meta["warnings"] = list(out.meta.get("warnings", [])) + [
            f"{data.meta.get('path', 'input')}: the profile's mounting {profile.mounting} is not applied "
            "(plain CSV, BROAD and flight logs are in body axes already)"
        ]
    return out

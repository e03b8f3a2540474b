"""BROAD trials (HDF5), the benchmark of Laidig, Caruso, Cereatti and Seel, Data 6(7), 2021 (CC BY 4.0).

Each file holds ``imu_gyr`` (rad/s), ``imu_acc`` (m/s²), ``imu_mag`` (µT) in the IMU's own axes,
``opt_quat`` (the optical reference, IMU -> ENU, NaN where markers were occluded), ``movement`` (the
samples over which errors are computed) and the attribute ``sampling_rate`` (Hz).

Conversions made here, at the edge, so the rest of ahrs-viz sees its own conventions:

- earth frame ENU -> NED for the reference;
- body axes: the IMU lies flat with its z axis up (it reads +9.81 m/s² on z at rest), so its axes
  are turned by 180° about x into FRD (``y -> −y``, ``z -> −z``) for the sensors and the reference
  alike. A level IMU then shows roll = pitch = 0. BROAD's metrics do not change under this: the same
  constant body rotation applied to estimate and reference cancels in ``q_est ⊗ q_ref*``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import rotation as rot
from ..errors import FormatError, UserError
from ..samples import ImuData

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
BROAD_TO_FRD = rot.axis_remap_matrix("+x-y-z")
CREDIT = (
    "BROAD (Laidig, Caruso, Cereatti, Seel, 'BROAD - A Benchmark for Robust Inertial Orientation "
    "Estimation', Data 6(7), 2021), CC BY 4.0"
)


def looks_like_hdf5(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(8) == HDF5_MAGIC


def read_broad(path: str | Path) -> ImuData:
    path = Path(path)
    try:
        import h5py
    except ImportError:
        raise UserError(f"{path}: reading HDF5 needs h5py, a dependency missing from this install: pip install h5py") from None
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise FormatError(f"{path}: not a readable HDF5 file ({e})") from None
    with f:
        missing = [k for k in ("imu_gyr", "imu_acc", "imu_mag") if k not in f]
        if missing:
            raise FormatError(f"{path}: HDF5 file lacks {', '.join(missing)}: not a BROAD trial")
        gyr = np.asarray(f["imu_gyr"], dtype=float)
        acc = np.asarray(f["imu_acc"], dtype=float)
        mag = np.asarray(f["imu_mag"], dtype=float)
        rate = float(f.attrs.get("sampling_rate", 0.0))
        if not rate > 0:
            raise FormatError(f"{path}: attribute sampling_rate is missing or not positive ({rate})")
        ref = np.asarray(f["opt_quat"], dtype=float) if "opt_quat" in f else None
        movement = np.asarray(f["movement"], dtype=bool) if "movement" in f else None
    n = len(gyr)
    M = BROAD_TO_FRD
    if ref is not None:
        valid = np.all(np.isfinite(ref), axis=1)
        out = np.full_like(ref, np.nan)
        out[valid] = rot.quat_normalize(rot.remap_attitude(rot.earth_frame_to_ned(ref[valid], "ENU"), M))
        ref = out
    return ImuData(
        t=np.arange(n) / rate,
        gyr=gyr @ M.T,
        acc=acc @ M.T,
        mag=mag @ M.T,
        ref_q=ref,
        movement=movement,
        meta={"format": "broad", "path": str(path), "sample_rate": rate, "warnings": [], "bad_lines": 0,
              "credit": CREDIT},
    )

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
from typing import TYPE_CHECKING

import numpy as np

from .. import rotation as rot
from ..errors import FormatError, UserError
from ..limits import check_rows
from ..samples import ImuData

if TYPE_CHECKING:
    import h5py  # (imported where a file is read: the HDF5 library loads only for BROAD files)

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"
BROAD_TO_FRD = rot.axis_remap_matrix("+x-y-z")
CREDIT = (
    "BROAD (Laidig, Caruso, Cereatti, Seel, 'BROAD - A Benchmark for Robust Inertial Orientation "
    "Estimation', Data 6(7), 2021), CC BY 4.0"
)


def looks_like_hdf5(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(8) == HDF5_MAGIC


MAX_RATE_HZ = 100_000.0


def read_broad(path: str | Path) -> ImuData:
    """A BROAD trial. Only plain datasets stored in the file itself are read: external storage
    (raw bytes of another file, ``/etc/passwd`` read as gyro data), external links, virtual
    datasets and soft links are refused, as are shapes, lengths and attributes that are not BROAD's."""
    path = Path(path)
    try:
        import h5py
    except ImportError:
        raise UserError(
            f"{path}: reading HDF5 needs h5py, a dependency missing from this install: pip install h5py"
        ) from None
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise FormatError(f"{path}: not a readable HDF5 file ({str(e)[:200]})") from None
    try:
        with f:
            missing = [k for k in ("imu_gyr", "imu_acc", "imu_mag") if k not in _names(f)]
            if missing:
                raise FormatError(f"{path}: HDF5 file lacks {', '.join(missing)}: not a BROAD trial")
            gyr, acc, mag = (_dataset(f, path, k, 3) for k in ("imu_gyr", "imu_acc", "imu_mag"))
            rate = _rate(f, path)
            ref = _dataset(f, path, "opt_quat", 4) if "opt_quat" in _names(f) else None
            movement = _dataset(f, path, "movement", None) if "movement" in _names(f) else None
    except (OSError, KeyError, RuntimeError, TypeError, ValueError) as e:  # h5py's for a damaged file
        raise FormatError(f"{path}: damaged HDF5 file ({type(e).__name__}: {str(e)[:200]})") from None
    lengths = {
        k: len(a)
        for k, a in (("imu_gyr", gyr), ("imu_acc", acc), ("imu_mag", mag), ("opt_quat", ref), ("movement", movement))
        if a is not None
    }
    if len(set(lengths.values())) != 1:
        raise FormatError(f"{path}: datasets differ in length ({', '.join(f'{k} {n}' for k, n in lengths.items())})")
    movement = None if movement is None else movement.astype(bool)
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
        meta={
            "format": "broad",
            "path": str(path),
            "sample_rate": rate,
            "warnings": [],
            "bad_lines": 0,
            "credit": CREDIT,
        },
    )


def _names(f: h5py.File) -> list[str]:
    return list(f.keys())


def _dataset(f: h5py.File, path: Path, name: str, width: int | None) -> np.ndarray:
    """Dataset ``name`` as floats, (N, width) or (N,) when ``width`` is None; refused in one line
    when it is not a plain dataset of this file or not of that shape."""
    import h5py

    link = f.get(name, getlink=True)
    if isinstance(link, h5py.ExternalLink):
        raise FormatError(
            f"{path}: {name} is a link to another file ({link.filename}): refused, "
            "ahrs-viz reads only what a trial holds itself"
        )
    if not isinstance(link, h5py.HardLink):
        raise FormatError(f"{path}: {name} is a {type(link).__name__}, not a dataset: refused")
    d = f[name]
    if not isinstance(d, h5py.Dataset):
        raise FormatError(f"{path}: {name} is a {type(d).__name__.lower()}, not a dataset")
    if d.is_virtual:
        raise FormatError(
            f"{path}: {name} is a virtual dataset (made of other files): refused, "
            "ahrs-viz reads only what a trial holds itself"
        )
    if d.external:
        raise FormatError(
            f"{path}: {name} is stored outside the file (in {d.external[0][0]!r:.100}): refused, "
            "ahrs-viz reads only what a trial holds itself"
        )
    want = "(N,)" if width is None else f"(N, {width})"
    if d.shape is None or len(d.shape) != (1 if width is None else 2) or (width is not None and d.shape[1] != width):
        raise FormatError(f"{path}: {name} has shape {d.shape}, expected {want}")
    if d.dtype.kind not in "fiub":
        raise FormatError(f"{path}: {name} holds {d.dtype}, not numbers")
    check_rows(path, d.shape[0], f"rows in {name}")
    return np.asarray(d[()], dtype=float)


def _rate(f: h5py.File, path: Path) -> float:
    value = f.attrs.get("sampling_rate", None)
    a = np.asarray(value) if value is not None else None
    if a is None or a.size != 1 or a.dtype.kind not in "fiu":
        raise FormatError(f"{path}: attribute sampling_rate is missing or not one number ({value!r:.80})")
    rate = float(a.reshape(()))
    if not 0 < rate <= MAX_RATE_HZ:
        raise FormatError(f"{path}: attribute sampling_rate {rate} Hz is not in (0, {MAX_RATE_HZ:g}]")
    return rate

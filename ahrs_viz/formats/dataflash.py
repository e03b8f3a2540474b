"""ArduPilot DataFlash logs, binary (``.bin``) and text (``.log``), read with pymavlink's DFReader.

Messages read (ArduPilot's log message definitions; body FRD, earth NED, as ahrs-viz's own):

- ``IMU`` (the instance ``I``, or ``IMU2``/``IMU3`` in older logs; ``imu=N`` picks one, default 0):
  ``GyrX..Z`` rad/s, ``AccX..Z`` m/s² (specific force);
- ``MAG`` (instance 0, or the message ``MAG``): ``MagX..Z`` milligauss × 0.1 = µT;
- ``GPS`` (instance 0): ``Spd`` (ground speed, m/s) where ``Status`` ≥ 3 (a 3D fix) as the forward
  speed of the centripetal correction, ``Lat``/``Lng``/``Alt`` for the declination;
- ``ATT``: ``Roll``, ``Pitch``, ``Yaw`` (degrees, ZYX), the FC's own estimate, as the reference
  ("ArduPilot EKF"), interpolated onto the IMU's samples.

Times are ``TimeUS`` (µs of the FC's clock; ``TimeMS`` in old logs), sorted. ArduPilot's attitude is
relative to true north: its declination is the World Magnetic Model's at the first 3D fix where
``COMPASS_AUTODEC`` is on (ArduPilot's default) and the log has a fix, else ``COMPASS_DEC``
(radians); the reference is turned by it into the magnetic frame the filters work in.

DFReader skips damaged bytes to the next message header and stops at a cut-off end; the readable
part is used, with a warning. A file it cannot read at all is one line naming the file.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .. import rotation as rot
from ..errors import FormatError, UserError
from ..samples import ImuData
from . import streams

if TYPE_CHECKING:
    from pymavlink.DFReader import DFReader_binary, DFReader_text  # (imported where a log is read)

HEAD = b"\xa3\x95\x80"  # a binary log starts with its first FMT message
MILLIGAUSS_TO_UT = 0.1
TYPES = ["IMU", "IMU2", "IMU3", "MAG", "MAG2", "GPS", "ATT", "PARM"]


def looks_like_dataflash(path: Path) -> str | None:
    """ "bin", "text" or None."""
    with open(path, "rb") as f:
        head = f.read(256)
    if head.startswith(HEAD):
        return "bin"
    if head.lstrip().startswith(b"FMT,"):
        return "text"
    return None


FIELDS = {
    "IMU": ("GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ"),
    "MAG": ("MagX", "MagY", "MagZ"),
    "GPS": ("Status", "Spd", "Lat", "Lng", "Alt"),
    "ATT": ("Roll", "Pitch", "Yaw"),
}
NUMPY = {
    "b": "i1",
    "B": "u1",
    "h": "<i2",
    "H": "<u2",
    "i": "<i4",
    "I": "<u4",
    "f": "<f4",
    "d": "<f8",
    "q": "<i8",
    "Q": "<u8",
    "e": "<f2",
}


def _columns_bin(reader: DFReader_binary, name: str) -> dict | None:
    """All ``name`` messages of a binary log as arrays per column (scaled as the format says), in
    bulk from DFReader's index of message offsets (a Python object per message is 30× slower)."""
    tid = reader.name_to_id.get(name)
    if tid is None or not reader.offsets[tid]:
        return None
    fmt = reader.formats[tid]
    spec = re.findall(r"(\d*)([a-zA-Z])", fmt.msg_struct)
    if any(c != "s" and c not in NUMPY for _, c in spec):
        return None  # a field type this bulk path does not know: the message type is left out
    dtype = np.dtype([(f"f{k}", f"S{n or 1}" if c == "s" else NUMPY[c]) for k, (n, c) in enumerate(spec)])
    size = fmt.len - 3
    if dtype.itemsize != size or len(fmt.columns) != len(spec):
        return None  # a format whose length disagrees with its fields: not decodable, said by the caller
    buf = np.frombuffer(reader.data_map, dtype=np.uint8)
    start = np.asarray(reader.offsets[tid], dtype=np.int64) + 3
    start = start[start + size <= len(buf)]  # a message cut by the end of the file
    rows = buf[start[:, None] + np.arange(size)].copy().view(dtype).reshape(-1)
    out = {}
    for k, (col, mul) in enumerate(
        zip(fmt.columns, fmt.msg_mults, strict=False)
    ):  # (a hostile FMT: its shorter list rules)
        v = rows[f"f{k}"]
        out[col] = v if v.dtype.kind == "S" else v.astype(float) * (1.0 if mul is None else mul)
    return out


def _columns_text(reader: DFReader_text, warnings: list[str], path: Path) -> dict:
    """The text log's messages of :data:`TYPES`, per name, as arrays per column (one object a line)."""
    got: dict[str, dict[str, list]] = {}
    n_imu = 0
    while True:
        m = reader.recv_match(type=TYPES)
        if m is None:
            break
        name = m.get_type()
        cols = got.get(name)
        if cols is None:  # the columns of the type's first message; later ones fill the same (NaN if absent)
            cols = got[name] = {c: [] for c in m.get_fieldnames()}
        for c, values in cols.items():
            values.append(getattr(m, c, None))
        n_imu += name.startswith("IMU")
        if n_imu > streams.MAX_ROWS:
            warnings.append(f"{path}: more than {streams.MAX_ROWS} IMU samples; the first are read")
            break
    return {
        name: {c: (np.array(v, dtype=object) if c == "Name" else np.array(v, dtype=float)) for c, v in cols.items()}
        for name, cols in got.items()
    }


@contextlib.contextmanager
def _closing(reader: DFReader_binary | DFReader_text) -> Iterator:
    """The reader, its map and file closed after use (DFReader's text reader has no ``close``, and
    its binary one is left open by its users): a replay browsing many logs would keep every one open."""
    try:
        yield reader
    finally:
        for part in (getattr(reader, "data_map", None), getattr(reader, "filehandle", None)):
            with contextlib.suppress(Exception):  # an mmap still viewed (BufferError) is closed when freed
                part.close()  # type: ignore[union-attr]


def read_dataflash(path: str | Path, imu: int | None = None) -> ImuData:
    path = Path(path)
    kind = looks_like_dataflash(path)
    try:
        from pymavlink import DFReader
    except ImportError:
        raise UserError(f"{path}: reading ArduPilot DataFlash needs pymavlink: pip install pymavlink") from None
    chatter = io.StringIO()
    want = 0 if imu is None else int(imu)
    warnings: list[str] = []
    try:
        with contextlib.redirect_stdout(chatter), contextlib.redirect_stderr(chatter), _python_indexer():
            if kind == "bin":
                with _closing(DFReader.DFReader_binary(str(path))) as reader:
                    msgs = {n: c for n in TYPES if (c := _columns_bin(reader, n)) is not None}
            else:
                with _closing(DFReader.DFReader_text(str(path))) as text:
                    msgs = _columns_text(text, warnings, path)
    except Exception as e:  # DFReader raises what it meets on a hostile file (struct.error, ValueError ...)
        raise FormatError(f"{path}: not a readable ArduPilot DataFlash log ({e or type(e).__name__})") from None
    if any(w in chatter.getvalue() for w in ("bad header", "Skipped", "Failed", "unknown msg", "Invalid")):
        warnings.append(f"{path}: the log has damaged bytes: DFReader skipped them to the next message")

    def stream(base: str, instance: int) -> tuple[np.ndarray, np.ndarray] | None:
        """(t, columns) of ``base``'s messages of one sensor instance: field ``I``, else IMU2/IMU3."""
        for name in (base, f"{base}{instance + 1}"):
            c = msgs.get(name)
            if c is None or not all(f in c for f in FIELDS[base]):
                continue
            t = (
                c["TimeUS"] * 1e-6
                if "TimeUS" in c
                else c.get("TimeMS", np.full(len(c[FIELDS[base][0]]), np.nan)) * 1e-3
            )
            if "I" in c:
                keep = c["I"] == instance
            elif name == base:
                keep = np.full(len(t), instance == 0)
            else:
                keep = np.ones(len(t), dtype=bool)
            if keep.any():
                v = np.column_stack([c[f][keep] for f in FIELDS[base]])
                ts, v, _ = streams.ordered(t[keep], v)
                return ts, v
        return None

    imus = sorted(
        {
            int(i)
            for n in ("IMU", "IMU2", "IMU3")
            if n in msgs
            for i in (np.unique(msgs[n]["I"]) if "I" in msgs[n] else [int(n[-1]) - 1 if n[-1].isdigit() else 0])
        }
    )
    got = stream("IMU", want)
    if got is None:
        if imus:
            raise UserError(f"{path}: no IMU instance {want} (instances in the log: {', '.join(map(str, imus))})")
        raise FormatError(f"{path}: no IMU messages in the log")
    t, imu_v = got
    n = streams.capped(len(t), path, warnings)
    t, gyr, acc = t[:n], imu_v[:n, :3], imu_v[:n, 3:]
    mag = None
    if (m := stream("MAG", 0)) is not None:
        mag = streams.hold(m[0], m[1] * MILLIGAUSS_TO_UT, t, max_age=1.0)
    speed, fix = None, None
    if (g := stream("GPS", 0)) is not None:
        tg, g = g
        ok = g[:, 0] >= 3
        speed = streams.hold(tg, np.where(ok, g[:, 1], np.nan), t, max_age=2.0)
        good = np.flatnonzero(ok & np.isfinite(g[:, 2]) & ((g[:, 2] != 0) | (g[:, 3] != 0)))
        fix = tuple(g[good[0], 2:5]) if len(good) else None
    params = {}
    if "PARM" in msgs and "Name" in msgs["PARM"]:
        for name, value in zip(msgs["PARM"]["Name"], msgs["PARM"]["Value"], strict=True):
            key = name.split(b"\0")[0].decode("ascii", "replace") if isinstance(name, bytes) else str(name)
            params[key] = float(value)
    ref, ref_name, decl, decl_from = None, None, None, None
    if (a := stream("ATT", 0)) is not None:
        ta, euler = a
        q = rot.euler_to_quat(*np.deg2rad(euler).T)
        ref = streams.interpolate_quat(ta, q, t)
        decl, decl_from = _declination(params, fix)
        ref = streams.true_to_magnetic(ref, decl)
        ref_name = "ArduPilot EKF"
    meta = {
        "imu": f"IMU instance {want}",
        "imu_instances": imus,
        "reference_declination_deg": decl,
        "reference_declination_from": decl_from,
        "dataflash": kind,
    }
    data = streams.assemble(
        path, "dataflash", t, gyr, acc, mag=mag, ref=ref, speed=speed, ref_name=ref_name, warnings=warnings, meta=meta
    )
    data.meta["sample_rate"] = data.sample_rate
    return data


@contextlib.contextmanager
def _python_indexer() -> Iterator[None]:
    """DFReader's pure-Python index: its compiled one prints to the C stderr, past any redirection."""
    old = os.environ.get("PYMAVLINK_FAST_INDEX")
    os.environ["PYMAVLINK_FAST_INDEX"] = "0"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("PYMAVLINK_FAST_INDEX", None)
        else:
            os.environ["PYMAVLINK_FAST_INDEX"] = old


def _declination(params: dict, fix: tuple[float, ...] | None) -> tuple[float, str]:
    """The declination (degrees east) ArduPilot's estimate used, and where that figure comes from."""
    if params.get("COMPASS_AUTODEC", 1) and fix is not None:
        d = streams.wmm_declination([fix[0]], [fix[1]], [fix[2]])
        if d is not None:
            return float(d), f"World Magnetic Model at the first GPS fix ({fix[0]:.5f}, {fix[1]:.5f})"
    if "COMPASS_DEC" in params and math.isfinite(params["COMPASS_DEC"]) and abs(params["COMPASS_DEC"]) <= math.pi:
        return math.degrees(params["COMPASS_DEC"]), "parameter COMPASS_DEC"
    return 0.0, "none known (taken as 0)"

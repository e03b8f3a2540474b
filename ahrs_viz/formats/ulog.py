"""PX4 ULog flight logs (``.ulg``), read with ``pyulog`` (the PX4 project's own parser).

Topics read (PX4 uORB messages; body FRD, earth NED, as ahrs-viz's own conventions):

- IMU: ``sensor_combined`` (``gyro_rad`` rad/s, ``gyro_rad_s`` in old logs, ``accelerometer_m_s2`` m/s², the IMU the FC
  selected), or with ``imu=N`` the per-sensor topics ``sensor_gyro`` / ``sensor_accel`` instance N
  (``x, y, z``; also used when a log has no ``sensor_combined``, then the instance
  ``sensor_selection`` names);
- magnetometer: ``vehicle_magnetometer`` (``magnetometer_ga``, calibrated), else ``sensor_mag``
  (``x, y, z``), else an older log's ``sensor_combined.magnetometer_ga``; gauss × 100 = µT;
- GPS: ``vehicle_gps_position`` or ``sensor_gps``: ``vel_m_s`` (ground speed, the forward speed of
  the centripetal correction) where ``fix_type`` ≥ 3, and the position for the declination;
- reference: ``vehicle_attitude`` ``q`` ([w, x, y, z], FRD -> NED), the FC's own estimate,
  interpolated onto the IMU's samples and named after the estimator ("PX4 EKF2").

Times are the FC's microseconds (``timestamp_sample`` where a topic has it, else ``timestamp``),
sorted; the IMU's are the rows. PX4's estimate is relative to true north: its declination is the
World Magnetic Model's at the log's first GPS fix where ``EKF2_DECL_TYPE`` has bit 0 (geo lookup)
set and the log has a fix, else ``EKF2_MAG_DECL``; the reference is turned by it into the magnetic
frame the filters work in (``meta["reference_declination_deg"]`` says which was used).

A damaged log is read as far as pyulog can (it resynchronises after corrupt bytes, stops at a
cut-off end), with a warning; one it cannot read at all is one line naming the file. pyulog reads
through :class:`BoundedReader`, which stops a parse that keeps re-reading the file (a damaged
definitions section can make pyulog loop).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import io
import math
from pathlib import Path

import numpy as np

from ..errors import FormatError, UserError
from ..samples import ImuData
from . import streams

MAGIC = b"ULog\x01\x12\x35"
GAUSS_TO_UT = 100.0
TOPICS = (
    "sensor_combined",
    "sensor_gyro",
    "sensor_accel",
    "sensor_selection",
    "vehicle_magnetometer",
    "sensor_mag",
    "vehicle_gps_position",
    "sensor_gps",
    "vehicle_attitude",
)
_Fix = tuple[float, float, float, "_dt.date | None"]  # latitude, longitude (degrees), altitude (m), UTC date
RELATIVE_INVALID = 0x7FFFFFFF  # sensor_combined's "no accelerometer sample" relative timestamp


def looks_like_ulog(path: Path) -> bool:
    with open(path, "rb") as f:
        return f.read(7) == MAGIC


def _vec(d: dict, base: str) -> np.ndarray | None:
    """Columns ``base[0..2]`` (arrays) or ``base.x..z`` style ``x, y, z`` as an (M, 3) array, or None."""
    for names in ([f"{base}[{k}]" for k in range(3)], ["x", "y", "z"] if base == "xyz" else []):
        if names and all(n in d for n in names):
            return np.column_stack([np.asarray(d[n], dtype=float) for n in names])
    return None


def _time_s(d: dict) -> np.ndarray:
    """Seconds: ``timestamp_sample`` (when the sensor sampled) where the topic fills it, else ``timestamp``."""
    ts = np.asarray(d.get("timestamp_sample", ()), dtype=float)
    if len(ts) and np.all(ts > 0):
        return ts * 1e-6
    return np.asarray(d["timestamp"], dtype=float) * 1e-6


def read_ulog(path: str | Path, imu: int | None = None) -> ImuData:
    path = Path(path)
    try:
        from pyulog import ULog
    except ImportError:
        raise UserError(f"{path}: reading PX4 ULog needs pyulog: pip install pyulog") from None
    chatter = io.StringIO()
    try:
        with contextlib.redirect_stdout(chatter), BoundedReader(path) as f:  # pyulog prints its warnings
            log = ULog(f, list(TOPICS), disable_str_exceptions=True)
    except ReadBudgetExceeded:
        raise FormatError(f"{path}: damaged beyond recovery (pyulog kept re-reading it); not read") from None
    except Exception as e:  # pyulog raises what it meets (ULogException, struct.error, IndexError ...)
        raise FormatError(f"{path}: not a readable PX4 ULog ({e or type(e).__name__})") from None
    warnings = []
    if log.file_corruption or chatter.getvalue().strip():
        warnings.append(f"{path}: the log is damaged: read what pyulog could recover around the damage")
    topics: dict[tuple[str, int], dict] = {}
    for d in log.data_list:
        if len(d.data.get("timestamp", ())):
            topics[(d.name, d.multi_id)] = d.data
    params = dict(log.initial_parameters)

    def instances(name: str) -> list[int]:
        return sorted(k for (n, k) in topics if n == name)

    # ---- the IMU: the rows
    if imu is None and ("sensor_combined", 0) in topics:
        d = topics[("sensor_combined", 0)]
        t = np.asarray(d["timestamp"], dtype=float) * 1e-6
        gyr, acc = _vec(d, "gyro_rad") if "gyro_rad[0]" in d else _vec(d, "gyro_rad_s"), _vec(d, "accelerometer_m_s2")
        if gyr is None or acc is None:
            raise FormatError(f"{path}: sensor_combined lacks gyro_rad or accelerometer_m_s2")
        if "accelerometer_timestamp_relative" in d:
            acc[np.asarray(d["accelerometer_timestamp_relative"]) == RELATIVE_INVALID] = np.nan
        old_mag = _vec(d, "magnetometer_ga")
        imu_used = "sensor_combined"
    else:
        gyros, accels = instances("sensor_gyro"), instances("sensor_accel")
        if imu is None and not (set(gyros) & set(accels)):
            raise FormatError(f"{path}: no IMU data in the log (topics sensor_combined, sensor_gyro and sensor_accel)")
        if imu is None:
            imu = _selected(topics, gyros)
        if imu not in gyros or imu not in accels:
            have = sorted(set(gyros) & set(accels))
            raise UserError(
                f"{path}: no IMU instance {imu} (sensor_gyro and sensor_accel instances in the log: "
                f"{', '.join(map(str, have)) or 'none'}"
                + ("; without --imu sensor_combined is read" if ("sensor_combined", 0) in topics else "")
                + ")"
            )
        g, a = topics[("sensor_gyro", imu)], topics[("sensor_accel", imu)]
        gv, av = _vec(g, "xyz"), _vec(a, "xyz")
        if gv is None or av is None:
            raise FormatError(f"{path}: sensor_gyro or sensor_accel instance {imu} lacks its x, y, z fields")
        t, gyr, _ = streams.ordered(_time_s(g), gv)
        ta, acc_src, _ = streams.ordered(_time_s(a), av)
        acc = streams.hold(ta, acc_src, t, max_age=0.1)
        old_mag = None
        imu_used = f"sensor_gyro/sensor_accel instance {imu}"
    t, gyr, acc, *rest = streams.ordered(t, gyr, acc, *([old_mag] if old_mag is not None else []))
    dropped = rest[-1]
    old_mag = rest[0] if old_mag is not None else None
    if dropped:
        warnings.append(f"{path}: {dropped} IMU samples without a usable time (or repeated) dropped")
    n = streams.capped(len(t), path, warnings)
    t, gyr, acc = t[:n], gyr[:n], acc[:n]
    old_mag = None if old_mag is None else old_mag[:n]

    # ---- magnetometer
    mag, mag_used = None, None
    for name, base in (("vehicle_magnetometer", "magnetometer_ga"), ("sensor_mag", "xyz")):
        if (name, 0) in topics:
            d = topics[(name, 0)]
            v = _vec(d, base)
            if v is not None:
                tm, v, _ = streams.ordered(_time_s(d), v)
                mag, mag_used = streams.hold(tm, v * GAUSS_TO_UT, t, max_age=1.0), name
                break
    if mag is None and old_mag is not None and np.any(np.isfinite(old_mag)):
        mag, mag_used = old_mag * GAUSS_TO_UT, "sensor_combined.magnetometer_ga"

    # ---- GPS
    speed, fix = None, None
    for name in ("vehicle_gps_position", "sensor_gps"):
        if (name, 0) in topics:
            speed, fix = _gps(topics[(name, 0)], t)
            break

    # ---- the FC's estimate
    ref, ref_name, decl, decl_from = None, None, None, None
    if ("vehicle_attitude", 0) in topics:
        d = topics[("vehicle_attitude", 0)]
        q = np.column_stack([np.asarray(d[f"q[{k}]"], dtype=float) for k in range(4)]) if "q[0]" in d else None
        if q is not None:
            tq, q, _ = streams.ordered(_time_s(d), q)
            with np.errstate(all="ignore"):
                q = q / np.linalg.norm(q, axis=1, keepdims=True)
            good = np.all(np.isfinite(q), axis=1)
            ref = streams.interpolate_quat(tq[good], q[good], t)
            decl, decl_from = _declination(params, fix)
            ref = streams.true_to_magnetic(ref, decl)
            ref_name = "PX4 attitude_estimator_q" if _int_param(params, "SYS_MC_EST_GROUP", 2) == 3 else "PX4 EKF2"
    meta = {
        "imu": imu_used,
        "magnetometer": mag_used,
        "sample_rate": None,
        "reference_declination_deg": decl,
        "reference_declination_from": decl_from,
        "imu_instances": instances("sensor_gyro"),
    }
    data = streams.assemble(
        path, "ulog", t, gyr, acc, mag=mag, ref=ref, speed=speed, ref_name=ref_name, warnings=warnings, meta=meta
    )
    data.meta["sample_rate"] = data.sample_rate
    return data


class ReadBudgetExceeded(Exception):
    """More bytes read than any real log needs: the parser is going round in circles."""


class BoundedReader:
    """The file, for pyulog, with a budget of bytes read: pyulog's recovery from a damaged
    definitions section can seek back further than it read (at a cut-off end) and loop for ever;
    a normal log is read about once, so 64 times the file's size (+1 MiB) ends only such a loop."""

    def __init__(self, path: Path) -> None:
        self._f = open(path, "rb")
        self._left = 64 * path.stat().st_size + (1 << 20)

    def read(self, n: int = -1) -> bytes:
        data = self._f.read(n)
        self._left -= max(1, len(data))
        if self._left < 0:
            raise ReadBudgetExceeded()
        return data

    def seek(self, offset: int, whence: int = 0) -> int:
        return self._f.seek(offset, whence)

    def tell(self) -> int:
        return self._f.tell()

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> BoundedReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self._f.close()


def _int_param(params: dict, name: str, default: int) -> int:
    """An integer parameter, or ``default`` where it is absent or not a number (a damaged log)."""
    try:
        return int(params.get(name, default))
    except (TypeError, ValueError, OverflowError):
        return default


def _selected(topics: dict[tuple[str, int], dict], gyros: list[int]) -> int:
    """The gyro instance the FC selected (``sensor_selection.gyro_device_id``), else the first."""
    sel = topics.get(("sensor_selection", 0))
    if sel is not None and "gyro_device_id" in sel:
        dev = int(np.asarray(sel["gyro_device_id"])[-1])
        for k in gyros:
            ids = topics[("sensor_gyro", k)].get("device_id")
            if ids is not None and len(ids) and int(np.asarray(ids)[0]) == dev:
                return k
    return gyros[0] if gyros else 0


def _gps(d: dict, t: np.ndarray) -> tuple[np.ndarray | None, _Fix | None]:
    """(forward speed at the IMU's times, the first 3D fix (lat, lon, alt, date) or None)."""
    tg = _time_s(d)
    fix_ok = np.asarray(d.get("fix_type", np.full(len(tg), 3)), dtype=float) >= 3
    speed = None
    if "vel_m_s" in d:
        v = np.where(fix_ok, np.asarray(d["vel_m_s"], dtype=float), np.nan)
        tg2, v, _ = streams.ordered(tg, v)
        speed = streams.hold(tg2, v, t, max_age=2.0)
    if "latitude_deg" in d:
        lat, lon = np.asarray(d["latitude_deg"], float), np.asarray(d["longitude_deg"], float)
        alt = np.asarray(d.get("altitude_ellipsoid_m", np.zeros(len(tg))), float)
    elif "lat" in d:  # older logs: degrees × 1e7, millimetres
        lat, lon = np.asarray(d["lat"], float) * 1e-7, np.asarray(d["lon"], float) * 1e-7
        alt = np.asarray(d.get("alt_ellipsoid", d.get("alt", np.zeros(len(tg)))), float) * 1e-3
    else:
        return speed, None
    good = np.flatnonzero(fix_ok & np.isfinite(lat) & np.isfinite(lon) & ((lat != 0) | (lon != 0)))
    if not len(good):
        return speed, None
    i = good[0]
    date = None
    if "time_utc_usec" in d:
        us = float(np.asarray(d["time_utc_usec"])[i])
        if us > 1.4e15:  # after 2014: a real UTC time
            date = _dt.datetime.fromtimestamp(us * 1e-6, _dt.timezone.utc).date()
    return speed, (float(lat[i]), float(lon[i]), float(alt[i]), date)


def _declination(params: dict, fix: _Fix | None) -> tuple[float, str]:
    """The declination (degrees east) PX4's estimate used, and where that figure comes from."""
    kind = _int_param(params, "EKF2_DECL_TYPE", 1)  # (PX4's default, 7, has bit 0 set)
    if kind & 1 and fix is not None:
        d = streams.wmm_declination([fix[0]], [fix[1]], [fix[2]], fix[3])
        if d is not None:
            return float(d), f"World Magnetic Model at the first GPS fix ({fix[0]:.5f}, {fix[1]:.5f})"
    decl = params.get("EKF2_MAG_DECL")
    if isinstance(decl, (int, float)) and math.isfinite(decl) and abs(decl) <= 180:
        return float(decl), "parameter EKF2_MAG_DECL"
    return 0.0, "none known (taken as 0)"

"""What a GPS receiver would say of a simulated flight: NMEA 0183 RMC and GGA sentences.

A fix every ``1/rate_hz`` s (5 Hz by default) at the sample where a new fix falls due, carrying the
true position plus white noise of ``noise_m`` (1σ) on each horizontal axis and 1.5× that vertically
(receivers' vertical error is about 1.5× their horizontal one); RMC's speed over ground is the true
horizontal speed plus ``speed_noise_mps`` (a receiver's Doppler speed is far better than its
position), its course the true one. Positions are put on the WGS-84 ellipsoid around ``origin``
(Athens by default) by the local tangent plane of :func:`ahrs_viz.earth.ned_to_geodetic`.

The simulator's earth frame points to magnetic north unless the maneuver says ``north: geographic``;
a receiver's north is geographic, so the frame is turned by the declination first
(:func:`geographic_ne`). The UTC times start at :data:`START_UTC` + the sample time, so the file's
first fix is at its first sample (as ``--gps`` aligns an NMEA log).
"""

from __future__ import annotations

import datetime as _dt
import math
from functools import reduce

import numpy as np

from ..earth import ned_to_geodetic

DEFAULT_RATE_HZ = 5.0
DEFAULT_ACCURACY_M = 10.0  # the seed's GPS "with 10 m accuracy" (1σ on each horizontal axis)
VERTICAL_FACTOR = 1.5
DEFAULT_SPEED_NOISE = 0.1  # m/s
ORIGIN = (37.98, 23.73, 0.0)  # Athens, sea level (the simulator's default place)
START_UTC = _dt.datetime(2026, 1, 1, 12, 0, 0)
KNOT = 1852.0 / 3600.0


def checksum(body: str) -> str:
    return f"{reduce(lambda a, c: a ^ ord(c), body, 0):02X}"


def sentence(body: str) -> str:
    return f"${body}*{checksum(body)}"


def _dm(value: float, degree_digits: int) -> str:
    """ddmm.mmmmmm (dddmm.mmmmmm for longitude): 6 decimals of a minute, about 2 mm."""
    a = abs(value)
    deg = int(a)
    minutes = (a - deg) * 60.0
    if round(minutes, 6) >= 60.0:
        deg, minutes = deg + 1, 0.0
    return f"{deg:0{degree_digits}d}{minutes:09.6f}"


def geographic_ne(ned: np.ndarray, north: str, declination_deg: float) -> np.ndarray:
    """North and east (N, 2) from true north of the simulator's earth-frame vectors (N, 3)."""
    ned = np.asarray(ned, dtype=float)
    if north == "geographic":
        return ned[:, :2].copy()
    d = math.radians(declination_deg)
    c, s = math.cos(d), math.sin(d)
    return np.column_stack([c * ned[:, 0] - s * ned[:, 1], s * ned[:, 0] + c * ned[:, 1]])


def fix_indices(t: np.ndarray, rate_hz: float) -> np.ndarray:
    """The samples at which a new fix falls due (the first sample of each 1/rate_hz interval)."""
    k = np.floor(np.asarray(t, dtype=float) * rate_hz + 1e-9).astype(np.int64)
    return np.flatnonzero(np.diff(k, prepend=k[0] - 1) > 0)


def receiver_lines(
    t,
    position_ne,
    down,
    velocity_ne,
    rng,
    *,
    rate_hz: float = DEFAULT_RATE_HZ,
    noise_m: float = DEFAULT_ACCURACY_M,
    speed_noise_mps: float = DEFAULT_SPEED_NOISE,
    origin=ORIGIN,
    start: _dt.datetime = START_UTC,
) -> list[str]:
    """RMC then GGA of each fix, as lines (without line ends). ``position_ne`` (N, 2) and
    ``velocity_ne`` (N, 2) from true north, ``down`` (N,) m below ``origin``'s altitude."""
    if not (rate_hz > 0 and math.isfinite(rate_hz)):
        raise ValueError(f"GPS rate {rate_hz!r}: must be above 0 Hz")
    if not (noise_m >= 0 and math.isfinite(noise_m)):
        raise ValueError(f"GPS noise {noise_m!r}: must be 0 m or more")
    t = np.asarray(t, dtype=float)
    idx = fix_indices(t, rate_hz)
    n = len(idx)
    noise = rng.standard_normal((n, 3)) * noise_m * np.array([1.0, 1.0, VERTICAL_FACTOR])
    ned = np.column_stack([np.asarray(position_ne)[idx], np.asarray(down)[idx]]) + noise
    lat, lon, alt = ned_to_geodetic(ned, origin)
    v = np.asarray(velocity_ne)[idx]
    ground = np.hypot(v[:, 0], v[:, 1])
    speed = np.maximum(ground + speed_noise_mps * rng.standard_normal(n), 0.0)
    course = np.degrees(np.arctan2(v[:, 1], v[:, 0])) % 360.0
    lines = []
    for j in range(n):
        when = start + _dt.timedelta(seconds=round(float(t[idx[j]]), 2))
        hms = when.strftime("%H%M%S") + f".{when.microsecond // 10000:02d}"
        la = _dm(lat[j], 2) + ("," + ("N" if lat[j] >= 0 else "S"))
        lo = _dm(lon[j], 3) + ("," + ("E" if lon[j] >= 0 else "W"))
        cog = f"{course[j]:.1f}" if ground[j] >= 1.0 else ""
        lines.append(sentence(f"GPRMC,{hms},A,{la},{lo},{speed[j] / KNOT:.3f},{cog},{when:%d%m%y},,,A"))
        lines.append(sentence(f"GPGGA,{hms},{la},{lo},1,10,0.9,{alt[j]:.2f},M,0.0,M,,"))
    return lines


def _frame(environment) -> tuple[str, float, tuple[float, float, float]]:
    """(north, declination, origin) of a maneuver's environment."""
    w = environment.wmm
    origin = ORIGIN if w is None else (float(w.lat_deg), float(w.lon_deg), float(w.alt_m))
    return environment.north, float(environment.field()[2]), origin


def true_ne(data, environment) -> np.ndarray:
    """The simulated run's true position (N, 2): metres north and east (true north) of where it
    started, as a receiver's fixes put it (the CSV's ``north_m,east_m`` columns)."""
    north, declination, _ = _frame(environment)
    return geographic_ne(data.meta["truth"]["position"], north, declination)


def simulated_receiver(
    data, environment, rng, *, rate_hz: float = DEFAULT_RATE_HZ, noise_m: float = DEFAULT_ACCURACY_M
) -> list[str]:
    """:func:`receiver_lines` of a simulated run (``data`` from :class:`~ahrs_viz.sim.Simulator`)."""
    north, declination, origin = _frame(environment)
    truth = data.meta["truth"]
    return receiver_lines(
        data.t,
        geographic_ne(truth["position"], north, declination),
        truth["position"][:, 2],
        geographic_ne(truth["velocity"], north, declination),
        rng,
        rate_hz=rate_hz,
        noise_m=noise_m,
        origin=origin,
    )

"""The Earth's magnetic field where the device is: declination, inclination (dip) and strength.

From the World Magnetic Model (WMM2025 for 2025.0-2030.0, WMM2020 and WMM2015 before) of NOAA's
NCEI and the British Geological Survey, evaluated by ``pygeomag`` (MIT licence), which ships NOAA's
coefficient files unchanged (the WMM itself is public domain). Used for true heading (magnetic
heading + declination) and for the expected field that magnetic disturbance detection compares with.

Frames and units: the field vector is NED (north, east, down) in µT; angles in degrees, declination
positive east of true north, inclination positive below the horizontal; altitude in metres above
the WGS-84 ellipsoid.
"""

from __future__ import annotations

import datetime as _dt
import functools
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from . import rotation as rot
from .errors import UserError

# WMM's stated validity: up to 850 km above the ellipsoid, and 1 km below it.
MIN_ALT_M = -1000.0
MAX_ALT_M = 850000.0
# Where the horizontal field is this weak (µT) WMM calls declination unreliable ("blackout zone").
BLACKOUT_H_UT = 2.0


class EarthFieldError(UserError):
    """A location or date the model cannot answer for."""


class MagneticField(NamedTuple):
    """The model's field at one place and time."""

    declination_deg: float  # D: magnetic north east of true north
    inclination_deg: float  # I (dip): field below the horizontal
    total_uT: float  # F
    north_uT: float  # X
    east_uT: float  # Y
    down_uT: float  # Z
    model: str = ""  # e.g. "WMM-2025"

    @property
    def horizontal_uT(self) -> float:
        return math.hypot(self.north_uT, self.east_uT)

    @property
    def ned(self) -> np.ndarray:
        """The field vector (north, east, down) in µT."""
        return np.array([self.north_uT, self.east_uT, self.down_uT])

    @property
    def declination_reliable(self) -> bool:
        """False near the magnetic poles, where a compass (and the declination) cannot be trusted."""
        return self.horizontal_uT >= BLACKOUT_H_UT


def decimal_year(date: _dt.date | str | float) -> float:
    """A decimal year from a ``datetime.date``/``datetime``, an ISO date text or a number (e.g. 2025.5)."""
    if isinstance(date, bool):
        raise EarthFieldError(f"date {date!r}: expected a date such as 2025-06-30 or a decimal year")
    if isinstance(date, (int, float)):
        return float(date)
    if isinstance(date, str):
        try:
            date = _dt.date.fromisoformat(date.strip())
        except ValueError:
            raise EarthFieldError(f"date {date!r}: expected a date such as 2025-06-30") from None
    if isinstance(date, _dt.datetime):
        start = _dt.datetime(date.year, 1, 1, tzinfo=date.tzinfo)
        end = _dt.datetime(date.year + 1, 1, 1, tzinfo=date.tzinfo)
        return date.year + (date - start).total_seconds() / (end - start).total_seconds()
    if isinstance(date, _dt.date):
        days = (_dt.date(date.year + 1, 1, 1) - _dt.date(date.year, 1, 1)).days
        return date.year + (date - _dt.date(date.year, 1, 1)).days / days
    raise EarthFieldError(f"date {date!r}: expected a date such as 2025-06-30 or a decimal year")


@functools.cache
def _model(year_start: int):
    from pygeomag import GeoMag

    return GeoMag(base_year=year_start)


def magnetic_field(
    lat_deg: float, lon_deg: float, alt_m: float = 0.0, date: _dt.date | str | float | None = None
) -> MagneticField:
    """The World Magnetic Model's field at geodetic latitude/longitude (degrees, east positive),
    ``alt_m`` above the WGS-84 ellipsoid, on ``date`` (a date, ISO text or decimal year; None: today).

    Raises :class:`EarthFieldError` for a position out of range or a date outside the shipped models
    (2015.0-2030.0).
    """
    lat, lon, alt = float(lat_deg), float(lon_deg), float(alt_m)
    if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise EarthFieldError(f"latitude {lat_deg!r}: expected −90 to 90 degrees")
    if not math.isfinite(lon):
        raise EarthFieldError(f"longitude {lon_deg!r}: expected −180 to 360 degrees")
    if not -180.0 <= lon <= 360.0:
        raise EarthFieldError(f"longitude {lon_deg!r}: expected −180 to 360 degrees")
    if lon > 180.0:
        lon -= 360.0
    if not (math.isfinite(alt) and MIN_ALT_M <= alt <= MAX_ALT_M):
        raise EarthFieldError(f"altitude {alt_m!r} m: WMM covers −1 km to 850 km above the WGS-84 ellipsoid")
    year = decimal_year(_dt.date.today() if date is None else date)
    if not 2015.0 <= year <= 2030.0:
        raise EarthFieldError(
            f"date {date!r} ({year:.2f}) is outside the World Magnetic Models shipped (2015.0 to 2030.0)"
        )
    # Each model is valid for 5 years from its epoch (WMM2025: 2025.0 to 2030.0).
    geo = _model(min(int(year // 5) * 5, 2025))
    r = geo.calculate(glat=lat, glon=lon, alt=alt / 1000.0, time=year, allow_date_outside_lifespan=False)
    nT = 1e-3
    return MagneticField(
        float(r.d), float(r.i), float(r.f) * nT, float(r.x) * nT, float(r.y) * nT, float(r.z) * nT, geo.model
    )


def true_heading(magnetic_heading: ArrayLike, declination_deg: float) -> np.ndarray:
    """True heading (radians, wrapped to [−π, π)) from a magnetic heading and the declination."""
    return rot.wrap_angle(np.asarray(magnetic_heading, dtype=float) + math.radians(declination_deg))


@dataclass(frozen=True)
class Location:
    """Where the device is, for a configuration file (``location:`` with these keys)."""

    lat_deg: float = field(default=0.0, metadata={"range": (-90.0, 90.0)})
    lon_deg: float = field(default=0.0, metadata={"range": (-180.0, 360.0)})
    alt_m: float = field(default=0.0, metadata={"range": (MIN_ALT_M, MAX_ALT_M)})
    date: str | None = None  # ISO date; None: the day it runs

    def magnetic_field(self) -> MagneticField:
        return magnetic_field(self.lat_deg, self.lon_deg, self.alt_m, self.date)

    @property
    def text(self) -> str:
        """E.g. ``52.512° N, 13.327° E, 50 m`` (and the date when given)."""
        ns = "N" if self.lat_deg >= 0 else "S"
        lon = self.lon_deg - 360.0 if self.lon_deg > 180.0 else self.lon_deg
        ew = "E" if lon >= 0 else "W"
        out = f"{abs(self.lat_deg):.3f}° {ns}, {abs(lon):.3f}° {ew}, {self.alt_m:.0f} m"
        return out + (f", {self.date}" if self.date else "")


def parse_location(text: str, name: str = "--location", date: str | None = None) -> Location:
    """``LAT,LON[,ALT_M[,DATE]]`` (degrees, east positive; metres; ISO date) into a checked
    :class:`Location`; errors name ``name`` and the value. ``date`` (ISO text) is used when the text has none."""
    parts = [p.strip() for p in str(text).split(",")]
    if not 2 <= len(parts) <= 4:
        raise EarthFieldError(f"{name} {text!r}: expected LAT,LON[,ALT_M[,DATE]], e.g. 52.51,13.33,50")
    try:
        nums = [float(p) for p in parts[:3]]
    except ValueError:
        raise EarthFieldError(f"{name} {text!r}: latitude, longitude and altitude must be numbers") from None
    when = parts[3] if len(parts) == 4 else date
    loc = Location(nums[0], nums[1], nums[2] if len(nums) > 2 else 0.0, when)
    try:
        loc.magnetic_field()  # the model's own checks: ranges, the date's model
    except EarthFieldError as e:
        raise EarthFieldError(f"{name} {text!r}: {e}") from None
    return loc


WGS84_A, WGS84_F = 6378137.0, 1.0 / 298.257223563  # m, flattening


# --------------------------------------------------------------------------- a local metric plane


def _radii(lat_deg: float) -> tuple[float, float]:
    """The WGS-84 meridian and prime-vertical radii of curvature (m) at latitude ``lat_deg``."""
    e2 = WGS84_F * (2.0 - WGS84_F)
    s = math.sin(math.radians(lat_deg))
    w = 1.0 - e2 * s * s
    return WGS84_A * (1.0 - e2) / w**1.5, WGS84_A / math.sqrt(w)


def local_ned(lat_deg, lon_deg, alt_m=None, origin=None) -> tuple[np.ndarray, tuple[float, float, float]]:
    """Positions (N, 3) in metres north, east and down of ``origin`` (lat, lon, alt; default the first
    finite fix), and the origin. The local tangent plane with the WGS-84 radii of curvature at the
    origin (meridian ``M = a(1−e²)/(1−e² sin²φ)^1.5``, prime vertical ``N = a/√(1−e² sin²φ)``): within
    a few kilometres of the origin it is off by well under a metre. NaN where a fix lacks a value."""
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    alt = np.full(lat.shape, np.nan) if alt_m is None else np.asarray(alt_m, dtype=float)
    if origin is None:
        ok = np.flatnonzero(np.isfinite(lat) & np.isfinite(lon))
        if len(ok) == 0:
            return np.full(lat.shape + (3,), np.nan), (math.nan, math.nan, math.nan)
        i = ok[0]
        alts = alt[ok][np.isfinite(alt[ok])]
        origin = (float(lat[i]), float(lon[i]), float(alts[0]) if len(alts) else 0.0)
    lat0, lon0, alt0 = origin
    meridian, prime = _radii(lat0)
    dlon = (lon - lon0 + 180.0) % 360.0 - 180.0  # across the antimeridian
    north = np.radians(lat - lat0) * (meridian + alt0)
    east = np.radians(dlon) * (prime + alt0) * math.cos(math.radians(lat0))
    return np.stack([north, east, -(alt - alt0)], axis=-1), (lat0, lon0, alt0)


def ned_to_geodetic(ned, origin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The inverse of :func:`local_ned`: latitude, longitude (degrees) and altitude of (N, 3) positions."""
    ned = np.asarray(ned, dtype=float)
    lat0, lon0, alt0 = origin
    meridian, prime = _radii(lat0)
    lat = lat0 + np.degrees(ned[..., 0] / (meridian + alt0))
    lon = lon0 + np.degrees(ned[..., 1] / ((prime + alt0) * math.cos(math.radians(lat0))))
    return lat, lon, alt0 - ned[..., 2]

"""GPS: NMEA 0183 sentences (GGA, RMC, VTG) into position, ground speed and course.

Parsing is ``pynmea2``'s; this module decides what a line means for an AHRS and counts what it
cannot use, never raising:

- ``bad``: a line that is not a valid sentence: no ``$``, a missing or wrong checksum (upper- or
  lowercase hex both count as right), a field that is not a number, or a fix claimed with its
  position left empty. Each has a reason (``reasons``, ``last_reason``).
- ``no_fix``: a valid sentence whose receiver has no fix yet (GGA quality 0, RMC status V, VTG mode N,
  or empty fields): normal while a receiver starts, so it is not counted as bad.
- ``ignored``: valid sentences of other types (GSV, GSA, GLL, TXT, proprietary ...).

Any talker (GP, GN, GL, GA, BD ...) is accepted. Speeds are m/s (RMC's and VTG's knots × 1852/3600,
or VTG's km/h ÷ 3.6), course is degrees from true north, altitude metres above mean sea level (GGA).

:class:`NmeaDecoder` is fed lines (from a file, :func:`ahrs_viz.formats.gps.read_nmea`, or a serial
port, :class:`ahrs_viz.sources.gps.GpsSource`) and keeps the latest :class:`GpsState`, merged from all
sentences. Pure: no files, ports or threads here.
"""

from __future__ import annotations

import collections
import datetime as _dt
import decimal
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from ..errors import UserError
from .protocols.base import BoundedCounter

KNOT = 1852.0 / 3600.0  # m/s
MAX_AGE_S = 2.0  # s: a speed older than this is no longer used (a receiver sends 1 to 10 a second)
COURSE_MIN_SPEED = 1.0  # m/s: below this a receiver's course over ground is noise
KMH = 1.0 / 3.6  # m/s
MAX_LINE = 256  # NMEA allows 82 characters; some receivers send longer proprietary lines
SENTENCES = ("GGA", "RMC", "VTG")
NMEA_PROTOCOL = "nmea"  # a GPS recording's protocol header


class GpsFix(NamedTuple):
    """What one GGA, RMC or VTG sentence told (None where the sentence does not carry it)."""

    t: float  # s: host time of the line when fed live, else the fix's UTC time (see NmeaDecoder)
    sentence: str  # "GGA", "RMC" or "VTG"
    talker: str  # "GP", "GN", ...
    fix: bool
    utc: _dt.datetime | _dt.time | None = None
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None  # above mean sea level (GGA)
    speed_mps: float | None = None
    course_deg: float | None = None  # from true north
    satellites: int | None = None
    hdop: float | None = None


class GpsState(NamedTuple):
    """The latest of everything, merged over sentences; ``t_*`` say when each part last came (s)."""

    fix: bool = False
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    speed_mps: float | None = None
    course_deg: float | None = None
    satellites: int | None = None
    t_position: float | None = None
    t_velocity: float | None = None


class _Bad(Exception):
    pass


class _NoFix(Exception):
    pass


def _number(text: str, kind, name: str):
    try:
        x = kind(text)
    except ValueError:
        raise _Bad(f"{name} {text!r} is not a number") from None
    if kind is float and not math.isfinite(x):
        raise _Bad(f"{name} {text!r} is not a finite number")
    return x


def _field(msg, name: str, kind):
    """pynmea2's typed value of field ``name``: None when empty, _Bad when it does not parse.

    (pynmea2 hands back the raw text when its type conversion fails, so the type is checked here.)
    """
    raw = msg.data[msg.name_to_idx[name]] if name in msg.name_to_idx and msg.name_to_idx[name] < len(msg.data) else ""
    if raw.strip() == "":
        return None
    value = getattr(msg, name)
    if kind in (int, float) and isinstance(value, str):  # a field pynmea2 leaves untyped (or failed to type)
        return _number(value, kind, f"{msg.sentence_type}: {name}")
    if kind is float and isinstance(value, (int, float, decimal.Decimal)) and not isinstance(value, bool):
        value = float(value)
        if not math.isfinite(value):
            raise _Bad(f"{msg.sentence_type}: {name} {raw!r} is not a finite number")
    if not isinstance(value, kind):
        raise _Bad(f"{msg.sentence_type}: {name} {raw!r} is not valid")
    return value


def _position(msg) -> tuple[float, float]:
    """Latitude and longitude (degrees) of a sentence that claims a fix; _Bad when they are missing or wrong."""
    kind = msg.sentence_type
    if any((_field(msg, n, str) is None) for n in ("lat", "lat_dir", "lon", "lon_dir")):
        raise _Bad(f"{kind}: fix claimed but the position is empty")
    if msg.lat_dir not in ("N", "S") or msg.lon_dir not in ("E", "W"):
        raise _Bad(f"{kind}: hemisphere {msg.lat_dir!r}/{msg.lon_dir!r} is not N/S and E/W")
    try:
        lat, lon = float(msg.latitude), float(msg.longitude)
    except ValueError:
        raise _Bad(f"{kind}: position {msg.lat!r},{msg.lon!r} is not ddmm.mmm") from None
    if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
        raise _Bad(f"{kind}: position {msg.lat!r},{msg.lon!r} is out of range")
    return lat, lon


class NmeaDecoder:
    """NMEA 0183 lines in, :class:`GpsFix` out (None for lines that give nothing). Never raises.

    Timestamps: ``feed(line, t_host)`` stamps each fix with ``t_host`` (the same clock as the IMU
    samples, for a live port). Without ``t_host`` (a file) a fix is stamped with its UTC time as POSIX
    seconds, the date taken from the latest RMC; before any RMC date, as seconds of the UTC day. VTG
    carries no time and takes that of the sentence before it.
    """

    def __init__(self) -> None:
        self.lines = 0
        self.fixes = 0
        self.bad = 0
        self.no_fix = 0
        self.ignored = 0
        self.reasons: collections.Counter[str] = BoundedCounter()  # quoting values: kept bounded
        self.last_reason: str | None = None
        self.state = GpsState()
        self._date: _dt.date | None = None
        self._last_t: float | None = None

    # -- counting

    def counters(self) -> dict:
        return {
            "lines": self.lines,
            "fixes": self.fixes,
            "bad": self.bad,
            "no_fix": self.no_fix,
            "ignored": self.ignored,
            "last_reason": self.last_reason,
        }

    def _reject(self, reason: str) -> None:
        self.bad += 1
        self.reasons[reason] += 1
        self.last_reason = reason

    # -- decoding

    def feed(self, line: bytes | str, t_host: float | None = None) -> GpsFix | None:
        if not line.strip():  # blank lines between sentences are harmless and not counted
            return None
        self.lines += 1
        try:
            fix = self._decode(line, t_host)
        except _Bad as e:
            self._reject(str(e))
            return None
        except _NoFix:
            self.no_fix += 1
            return None
        except Exception as e:  # a parser bug must not stop the stream
            self._reject(f"decoder error: {type(e).__name__}: {e}")
            return None
        if fix is None:
            self.ignored += 1
            return None
        self.fixes += 1
        self._merge(fix)
        return fix

    def _decode(self, line: bytes | str, t_host: float | None) -> GpsFix | None:
        import pynmea2

        if isinstance(line, bytes):
            line = line.decode("ascii", errors="replace")
        text = line.strip()
        if len(text) > MAX_LINE:
            raise _Bad(f"line longer than {MAX_LINE} characters")
        start = text.find("$")
        if start < 0:
            raise _Bad("not an NMEA sentence (no '$')")
        text = text[start:]  # loggers and line noise may put bytes before the '$'
        star = text.rfind("*")
        if star < 0 or len(text) - star != 3:
            raise _Bad("no checksum")
        try:
            msg = pynmea2.parse(text, check=True)
        except pynmea2.ChecksumError:
            raise _Bad("bad checksum") from None
        except (pynmea2.ParseError, ValueError, TypeError) as e:
            raise _Bad(f"not a valid sentence ({type(e).__name__})") from None
        kind = getattr(msg, "sentence_type", "")
        if kind not in SENTENCES or not isinstance(msg, pynmea2.TalkerSentence):
            return None
        if kind == "GGA":
            return self._gga(msg, t_host)
        if kind == "RMC":
            return self._rmc(msg, t_host)
        return self._vtg(msg, t_host)

    def _stamp(self, utc: _dt.time | None, t_host: float | None) -> tuple[float, _dt.datetime | _dt.time | None]:
        when: _dt.datetime | _dt.time | None = utc
        if utc is not None and self._date is not None:
            when = _dt.datetime.combine(self._date, utc)
        if t_host is not None:
            return float(t_host), when
        if utc is None:
            return (self._last_t if self._last_t is not None else math.nan), when
        if isinstance(when, _dt.datetime):
            t = when.timestamp()
        else:
            t = utc.hour * 3600.0 + utc.minute * 60.0 + utc.second + utc.microsecond * 1e-6
        # A GGA just after midnight still carries the previous RMC's date.
        if self._last_t is not None and t < self._last_t - 43200.0:
            t += 86400.0
            if isinstance(when, _dt.datetime):
                when += _dt.timedelta(days=1)
        self._last_t = t
        return t, when

    def _gga(self, msg, t_host) -> GpsFix:
        utc = _field(msg, "timestamp", _dt.time)
        quality = _field(msg, "gps_qual", int)
        if not quality:
            self._stamp(utc, t_host)
            raise _NoFix
        lat, lon = _position(msg)
        t, when = self._stamp(utc, t_host)
        return GpsFix(
            t,
            "GGA",
            msg.talker,
            True,
            when,
            lat,
            lon,
            _field(msg, "altitude", float),
            satellites=_field(msg, "num_sats", int),
            hdop=_field(msg, "horizontal_dil", float),
        )

    def _rmc(self, msg, t_host) -> GpsFix:
        utc = _field(msg, "timestamp", _dt.time)
        date = _field(msg, "datestamp", _dt.date)
        if date is not None:
            self._date = date
        if (msg.status or "").strip() != "A":
            self._stamp(utc, t_host)
            raise _NoFix
        lat, lon = _position(msg)
        knots = _field(msg, "spd_over_grnd", float)
        t, when = self._stamp(utc, t_host)
        return GpsFix(
            t,
            "RMC",
            msg.talker,
            True,
            when,
            lat,
            lon,
            speed_mps=None if knots is None else knots * KNOT,
            course_deg=_field(msg, "true_course", float),
        )

    def _vtg(self, msg, t_host) -> GpsFix:
        if (getattr(msg, "faa_mode", "") or "").strip() == "N":
            raise _NoFix
        kmh, knots = _field(msg, "spd_over_grnd_kmph", float), _field(msg, "spd_over_grnd_kts", float)
        if kmh is None and knots is None:
            raise _NoFix
        speed = kmh * KMH if kmh is not None else knots * KNOT
        t, _ = self._stamp(None, t_host)
        return GpsFix(t, "VTG", msg.talker, True, None, speed_mps=speed, course_deg=_field(msg, "true_track", float))

    def _merge(self, fix: GpsFix) -> None:
        s = self.state._asdict()
        s["fix"] = fix.fix
        if fix.lat_deg is not None:
            s.update(lat_deg=fix.lat_deg, lon_deg=fix.lon_deg, t_position=fix.t)
            if fix.alt_m is not None:
                s["alt_m"] = fix.alt_m
            if fix.satellites is not None:
                s["satellites"] = fix.satellites
        if fix.speed_mps is not None:
            s.update(speed_mps=fix.speed_mps, course_deg=fix.course_deg, t_velocity=fix.t)
        self.state = GpsState(**s)


@dataclass
class GpsTrack:
    """A file's fixes as arrays, one row per GGA/RMC/VTG fix (NaN where the sentence lacks a value)."""

    t: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray
    speed_mps: np.ndarray
    course_deg: np.ndarray
    sentence: list[str]
    counters: dict = field(default_factory=dict)
    reasons: dict = field(default_factory=dict)
    clock: str = "utc"  # what ``t`` counts: "utc" (POSIX seconds from the sentences) or "host" (a recording's)
    path: str = ""

    def __len__(self) -> int:
        return len(self.t)

    def held(self, name: str, t, max_age_s: float = MAX_AGE_S) -> np.ndarray:
        """Column ``name`` as the live path sees it at time(s) ``t``: the latest value at or before
        each time, NaN before the first or when it is older than ``max_age_s``."""
        t = np.asarray(t, dtype=float)
        v = np.asarray(getattr(self, name), dtype=float)
        ok = np.isfinite(v) & np.isfinite(self.t)
        if not np.any(ok):
            return np.full(t.shape, np.nan)
        order = np.argsort(self.t[ok], kind="stable")
        tt, vv = self.t[ok][order], v[ok][order]
        i = np.searchsorted(tt, t, side="right") - 1
        out = np.where(i >= 0, vv[np.clip(i, 0, None)], np.nan)
        age = t - tt[np.clip(i, 0, None)]
        return np.where((i >= 0) & (age <= max_age_s), out, np.nan)

    def speed_at(self, t) -> np.ndarray:
        """Ground speed (m/s) linearly interpolated at time(s) ``t`` (NaN where no speed is known)."""
        ok = np.isfinite(self.speed_mps) & np.isfinite(self.t)
        if not np.any(ok):
            return np.full(np.shape(t), np.nan)
        tt, vv = self.t[ok], self.speed_mps[ok]
        order = np.argsort(tt, kind="stable")
        out = np.interp(t, tt[order], vv[order])
        t = np.asarray(t, dtype=float)
        return np.where((t < tt.min()) | (t > tt.max()), np.nan, out)

    @classmethod
    def from_fixes(cls, fixes: list[GpsFix], decoder: NmeaDecoder | None = None) -> GpsTrack:
        def col(name):
            return np.array([np.nan if getattr(f, name) is None else getattr(f, name) for f in fixes], dtype=float)

        return cls(
            col("t"),
            col("lat_deg"),
            col("lon_deg"),
            col("alt_m"),
            col("speed_mps"),
            col("course_deg"),
            [f.sentence for f in fixes],
            decoder.counters() if decoder else {},
            dict(decoder.reasons) if decoder else {},
        )


def decode_lines(lines, decoder: NmeaDecoder | None = None) -> GpsTrack:
    """Decode an iterable of NMEA lines (bytes or text) into a :class:`GpsTrack`."""
    decoder = decoder or NmeaDecoder()
    fixes = [f for f in (decoder.feed(line) for line in lines) if f is not None]
    return GpsTrack.from_fixes(fixes, decoder)


def track_times(data, track: GpsTrack, offset_s: float | None = None) -> tuple[np.ndarray, str]:
    """Each sample's time on the track's clock (:func:`attach_track` says how), and how it was aligned."""
    if track.clock == "host" and offset_s is None and "t_host" in data.meta:
        return np.asarray(data.meta["t_host"], dtype=float), "host receive times"
    first = track.t[np.isfinite(track.t)]
    if len(first) == 0:
        raise UserError(f"{track.path or 'GPS file'}: no GPS fix with a time in it")
    shift = float(data.t[0]) - float(first.min()) + (offset_s or 0.0)
    return data.t - shift, f"first fix {offset_s or 0.0:+g} s from the file's start"


def attach_track(data, track: GpsTrack, offset_s: float | None = None, max_age_s: float = MAX_AGE_S):
    """``data`` with the track's ground speed as its ``speed`` and its course in ``meta["gps_course_deg"]``,
    each sample taking the latest fix (as live: at most ``max_age_s`` old).

    A host-timed track (a companion recording) is on the recording's own clock: each sample's host
    receive time (``meta["t_host"]``). A UTC-timed NMEA log has no common clock with the file: its
    first fix is put ``offset_s`` (default 0) after the file's first sample.
    """
    import dataclasses

    times, how = track_times(data, track, offset_s)
    speed = track.held("speed_mps", times, max_age_s)
    course = track.held("course_deg", times, max_age_s)
    course[~(speed >= COURSE_MIN_SPEED)] = np.nan
    meta = dict(data.meta)
    meta["gps_course_deg"] = course
    meta["gps"] = {
        "path": track.path,
        "fixes": int(track.counters.get("fixes", len(track))),
        "bad_lines": int(track.counters.get("bad", 0)),
        "aligned": how,
        "with_speed": int(np.isfinite(speed).sum()),
    }
    return dataclasses.replace(data, speed=speed, meta=meta)

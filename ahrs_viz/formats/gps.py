"""GPS files: an NMEA 0183 log, or the companion recording ``ahrs-viz live --gps`` writes beside the
IMU's (``X.gps.rec``), read into a :class:`~ahrs_viz.sensors.gps.GpsTrack`.

The sentences are decoded by :class:`~ahrs_viz.sensors.gps.NmeaDecoder`, which counts what it cannot
use (bad lines never raise).
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from ..sensors.gps import NMEA_PROTOCOL, GpsTrack, NmeaDecoder, decode_lines
from . import recording


def read_nmea(path: str | Path) -> GpsTrack:
    """Read an NMEA log file (one sentence a line); bad lines are counted in ``counters``, never raised."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            track = decode_lines(f)
            track.path = str(path)
            return track
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, not a file") from None
    except OSError as e:
        raise UserError(f"{path}: cannot read ({e.strerror or e})") from None


def read_gps(path: str | Path) -> GpsTrack:
    """A GPS file: an NMEA log (times from its sentences, ``clock="utc"``) or the companion recording
    ``ahrs-viz live --gps`` writes (``protocol: nmea``; each line's host receive time, on the same
    clock as the IMU recording beside it, ``clock="host"``)."""
    path = Path(path)
    if path.is_file() and recording.looks_like_recording(path):
        rec = recording.read_recording(path)
        if rec.protocol != NMEA_PROTOCOL:
            raise UserError(f"{path}: a recording of {rec.protocol or 'an unnamed protocol'}, not of a GPS (nmea)")
        decoder = NmeaDecoder()
        fixes = [f for f in (decoder.feed(e.payload, e.t) for e in rec.device_lines()) if f is not None]
        track = GpsTrack.from_fixes(fixes, decoder)
        track.clock, track.path = "host", str(path)
        return track
    return read_nmea(path)


def companion_path(recording_path: str | Path) -> Path:
    """Where the GPS lines of recording ``X.rec`` go: ``X.gps.rec`` beside it."""
    p = Path(recording_path)
    return p.with_name(p.stem + ".gps" + (p.suffix or ".rec"))

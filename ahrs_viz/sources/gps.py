"""A source with a GPS beside it: the IMU's samples get the receiver's latest ground speed.

The GPS (:class:`ahrs_viz.sensors.gps.GpsSource`) reads its own serial port in its own thread; each
IMU sample, as it is handed on, takes the newest speed if it arrived within
:data:`~ahrs_viz.sensors.gps.MAX_AGE_S` (both stamped with the host's monotonic clock when they were
received: the clocks are aligned by the host, to the receiver's own latency of 0.1 to 0.5 s). The
speed reaches the filters' centripetal correction; the course over ground goes to the status
(``course_deg``, the compass's course mark). With ``record``, every GPS line is recorded beside the
IMU's recording (``X.gps.rec``, the same format and clock), so a replay gets the same speeds.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Iterator

from ..recording import RecordingWriter, recording_stopped
from ..samples import ImuSample
from ..sensors import gps as gpsmod
from . import Source

log = logging.getLogger(__name__)


class GpsSpeedSource(Source):
    def __init__(self, source: Source, port: str, baud: int = 9600, *, record=None, open_port=None,
                 max_age_s: float = gpsmod.MAX_AGE_S, tracker=None) -> None:
        """``tracker``: a position filter fed every fix (``feed(t, lat, lon, alt, speed, course, key)``)
        and asked for the speed and ``v̇`` at each sample (``at(t)``: the command passes
        :class:`ahrs_viz.fusion.track.LiveTrack`); None: the receiver's own ground speed."""
        self.source = source
        self.tracker = tracker
        self.kind = source.kind
        self.calibrates_live = source.calibrates_live
        self.clock = getattr(source, "clock", time.monotonic)
        self.max_age_s = max_age_s
        self.writer: RecordingWriter | None = None
        self.recording_error = ""
        if record is not None:
            self.writer = RecordingWriter(record, protocol=gpsmod.NMEA_PROTOCOL, port=port, baud=baud,
                                          clock=self.clock, t0=getattr(source, "t0", None))
        self.gps = gpsmod.GpsSource(port, baud, clock=self.clock, open_port=open_port,
                                    on_line=None if self.writer is None else self._record)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def _record(self, t: float, line: bytes, bad: bool) -> None:
        self._write(lambda w: w.write_line(t, line, bad))

    def _write(self, fn) -> None:
        with self._lock:
            if self.writer is not None and not self.writer.closed:
                try:
                    fn(self.writer)
                except OSError as e:  # a full or failing disk ends the GPS recording, not the GPS
                    self.recording_error = recording_stopped(self.writer.path, e)
                    log.error("%s; the live view goes on", self.recording_error)
                    try:
                        self.writer.close()
                    except OSError:
                        pass
                    self.writer = None

    def _read(self) -> None:
        for f in self.gps.fixes(self._stop):  # the decoder's state is what the samples read
            if self.tracker is not None and f.lat_deg is not None:
                with self._lock:
                    self.tracker.feed(f.t, f.lat_deg, f.lon_deg, f.alt_m, f.speed_mps, f.course_deg, f.utc)

    def speed_now(self) -> float | None:
        """The speed (m/s) the samples get now: the tracker's if it has one, else the receiver's latest
        ground speed if it is fresh, else None."""
        return self._speed()[0]

    def _speed(self) -> tuple[float | None, float | None]:
        if self.tracker is not None:
            with self._lock:
                v, dot = self.tracker.at(self.clock())
            if v is not None:
                return v, dot
        st = self.gps.state
        if st.speed_mps is None or st.t_velocity is None or self.clock() - st.t_velocity > self.max_age_s:
            return None, None
        return float(st.speed_mps), None

    def samples(self, stop: threading.Event) -> Iterator[ImuSample]:
        if self._thread is None:
            self._thread = threading.Thread(target=self._read, name="ahrs-viz-gps", daemon=True)
            self._thread.start()
        for s in self.source.samples(stop):
            if self.writer is not None:  # the GPS sends a line a second or less: flush on the IMU's beat too
                self._write(lambda w: w.maybe_flush())
            v, dot = self._speed()
            yield s if v is None else s._replace(speed=v, speed_dot=dot)

    def calibration_stage(self):
        return self.source.calibration_stage()

    def status(self) -> dict:
        out = dict(self.source.status())
        g = self.gps.status()
        v = self.speed_now()
        course = g.get("course_deg")
        out.update(gps_state=f"{g['port']}: {g['state']}" + ("" if g.get("fix") else ", no fix"),
                   gps_fixes=g["fixes"], gps_bad_lines=g["bad_lines"], speed_mps=v,
                   course_deg=course if v is not None and v >= gpsmod.COURSE_MIN_SPEED and course is not None
                   and math.isfinite(course) else None)
        if self.writer is not None:
            out["gps_recording"] = str(self.writer.path)
        if self.recording_error:
            out["gps_recording"] = self.recording_error
        return out

    def close(self) -> None:
        self._stop.set()
        self.gps.close()
        if self._thread is not None:
            self._thread.join(3.0)
        with self._lock:
            if self.writer is not None:
                try:
                    self.writer.close()
                except OSError as e:
                    log.error("%s", recording_stopped(self.writer.path, e))
        self.source.close()

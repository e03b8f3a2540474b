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

import math
import threading
import time
from typing import Iterator

from ..recording import RecordingWriter
from ..samples import ImuSample
from ..sensors import gps as gpsmod
from . import Source


class GpsSpeedSource(Source):
    def __init__(self, source: Source, port: str, baud: int = 9600, *, record=None, open_port=None,
                 max_age_s: float = gpsmod.MAX_AGE_S) -> None:
        self.source = source
        self.kind = source.kind
        self.calibrates_live = source.calibrates_live
        self.clock = getattr(source, "clock", time.monotonic)
        self.max_age_s = max_age_s
        self.writer: RecordingWriter | None = None
        if record is not None:
            self.writer = RecordingWriter(record, protocol=gpsmod.NMEA_PROTOCOL, port=port, baud=baud,
                                          clock=self.clock, t0=getattr(source, "t0", None))
        self.gps = gpsmod.GpsSource(port, baud, clock=self.clock, open_port=open_port,
                                    on_line=None if self.writer is None else self._record)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

    def _record(self, t: float, line: bytes, bad: bool) -> None:
        with self._lock:
            if self.writer is not None and not self.writer.closed:
                self.writer.write_line(t, line, bad)

    def _read(self) -> None:
        for _ in self.gps.fixes(self._stop):  # the decoder's state is what the samples read
            pass

    def speed_now(self) -> float | None:
        """The receiver's latest ground speed (m/s) if it is fresh, else None."""
        st = self.gps.state
        if st.speed_mps is None or st.t_velocity is None or self.clock() - st.t_velocity > self.max_age_s:
            return None
        return float(st.speed_mps)

    def samples(self, stop: threading.Event) -> Iterator[ImuSample]:
        if self._thread is None:
            self._thread = threading.Thread(target=self._read, name="ahrs-viz-gps", daemon=True)
            self._thread.start()
        for s in self.source.samples(stop):
            v = self.speed_now()
            yield s if v is None else s._replace(speed=v)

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
        return out

    def close(self) -> None:
        self._stop.set()
        self.gps.close()
        if self._thread is not None:
            self._thread.join(3.0)
        with self._lock:
            if self.writer is not None:
                self.writer.close()
        self.source.close()

"""A source with a GPS beside it: the IMU's samples get the receiver's latest ground speed.

The GPS (:class:`GpsSource`) reads its own serial port in its own thread; each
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
from collections.abc import Callable, Iterator

from ..formats.recording import RecordingWriter, recording_stopped
from ..samples import ImuSample
from ..sensors import gps as gpsmod
from . import Source

log = logging.getLogger(__name__)


class GpsSource:
    """A GPS receiver on its own serial port: lines in, fixes out, reconnecting when the port goes.

    ``fixes(stop)`` yields each :class:`~ahrs_viz.sensors.gps.GpsFix` stamped with ``clock()`` (use the IMU source's clock);
    ``state`` is the latest merged :class:`~ahrs_viz.sensors.gps.GpsState`; ``status()`` follows the sources' status keys.
    ``open_port`` (for tests) replaces ``serial.serial_for_url(port, baud, timeout=...)``;
    ``on_line(t, line, bad)`` sees every line read (to record it).
    """

    def __init__(
        self,
        port: str,
        baud: int = 9600,
        *,
        clock: Callable[[], float] = time.monotonic,
        reconnect_s: float = 2.0,
        open_port: Callable[[], object] | None = None,
        on_line: Callable[[float, bytes, bool], None] | None = None,
    ) -> None:
        self.port, self.baud, self.clock, self.reconnect_s = port, int(baud), clock, reconnect_s
        self._open_port = open_port
        self.on_line = on_line
        self.decoder = gpsmod.NmeaDecoder()
        self._state = f"waiting for {port}"
        self._serial = None
        self._lock = threading.Lock()
        self.reconnects = 0

    @property
    def state(self) -> gpsmod.GpsState:
        return self.decoder.state

    def _open(self):
        if self._open_port is not None:
            return self._open_port()
        import serial

        return serial.serial_for_url(self.port, self.baud, timeout=0.5)

    def fixes(self, stop: threading.Event) -> Iterator[gpsmod.GpsFix]:
        while not stop.is_set():
            try:
                with self._lock:
                    ser = self._serial = self._open()
                self._state = "connected"
                while not stop.is_set():
                    # at most a line's worth: a receiver flooding without newlines cannot grow memory
                    line = ser.readline(gpsmod.MAX_LINE + 1)
                    if not line:
                        continue
                    now = self.clock()
                    bad = self.decoder.bad
                    fix = self.decoder.feed(line, now)
                    if self.on_line is not None:
                        self.on_line(now, line.rstrip(b"\r\n"), self.decoder.bad > bad)
                    if fix is not None:
                        yield fix
            except ImportError:
                self._state = "pyserial is not installed (pip install pyserial): no serial port can be opened"
            except Exception as e:  # SerialException, OSError, a bad URL: a state and a retry, never a dead thread
                log.info("GPS port %s: %s", self.port, e)
                self._state = f"reconnecting in {self.reconnect_s:g} s ({e})"
                self.reconnects += 1
            finally:
                self._close_port()
            stop.wait(self.reconnect_s)

    def _close_port(self) -> None:
        with self._lock:
            s, self._serial = self._serial, None
        if s is not None:
            try:
                s.close()
            except Exception:  # closing a port that is already gone
                pass

    def close(self) -> None:
        self._close_port()

    def status(self) -> dict:
        c = self.decoder.counters()
        st = self.decoder.state
        return {
            "kind": "gps",
            "name": self.port,
            "port": self.port,
            "baud": self.baud,
            "state": self._state,
            "fixes": c["fixes"],
            "no_fix": c["no_fix"],
            "bad_lines": c["bad"],
            "last_bad_reason": c["last_reason"],
            "reconnects": self.reconnects,
            "fix": st.fix,
            "speed_mps": st.speed_mps,
            "course_deg": st.course_deg,
        }


class GpsSpeedSource(Source):
    def __init__(
        self,
        source: Source,
        port: str,
        baud: int = 9600,
        *,
        record=None,
        open_port=None,
        max_age_s: float = gpsmod.MAX_AGE_S,
        tracker=None,
    ) -> None:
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
            self.writer = RecordingWriter(
                record,
                protocol=gpsmod.NMEA_PROTOCOL,
                port=port,
                baud=baud,
                clock=self.clock,
                t0=getattr(source, "t0", None),
            )
        self.gps = GpsSource(
            port, baud, clock=self.clock, open_port=open_port, on_line=None if self.writer is None else self._record
        )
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
        out.update(
            gps_state=f"{g['port']}: {g['state']}" + ("" if g.get("fix") else ", no fix"),
            gps_fixes=g["fixes"],
            gps_bad_lines=g["bad_lines"],
            speed_mps=v,
            course_deg=course
            if v is not None and v >= gpsmod.COURSE_MIN_SPEED and course is not None and math.isfinite(course)
            else None,
        )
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

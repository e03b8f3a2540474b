"""Serial devices: a reader thread on pyserial that frames, decodes and records every line.

- The reader owns the port. Every line it frames (CR/LF; a line longer than :data:`MAX_LINE` is cut
  so a device flooding without newlines cannot grow memory) gets the host receive time, goes through
  the device's decoder and calibration (:class:`~ahrs_viz.sensors.device.Device`) and into the
  recording, flagged when the decoder rejected it; samples go into a bounded queue that the
  pipeline drains (when it falls behind, the oldest samples are dropped and counted; the recording
  keeps them all).
- When the port disappears or fails (unplugged, reset, permission), the reader says so in
  :meth:`SerialSource.status`, records the event, waits for the path to come back and reopens it,
  retrying with a backoff from 0.1 s to 2 s. It never dies: whatever goes wrong is a state.
- ``protocol="auto"`` recognises the protocol from the first lines (trying 115200 then 57600 baud
  when no baud is known); ``port="auto"`` picks a USB serial adapter or Arduino.
- Times: every line's host receive time is the monotonic clock, as seconds since the source
  started, rounded to the recording's microseconds, so a replay of the recording feeds the decoder
  exactly the times the live session did. Samples carry the device's time
  (:mod:`ahrs_viz.sensors.clock`: the raw protocol's own clock, or a fixed-loop firmware's sample
  count times its fitted period), so lines read in a burst keep their spacing; the status gives the
  device rate and how much the host times jitter around it (``device_rate_hz``, ``host_jitter_ms``).
- The recording has every line from the first: until the protocol is recognised lines are held
  (up to 4 MB), then written in order; a device whose protocol is never recognised (a wrong baud
  rate) still leaves a recording, of rejected lines, with the reason.
"""

from __future__ import annotations

import collections
import logging
import os
import queue
import re
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError
from ..formats.recording import RecordingWriter, recording_stopped
from ..samples import ImuSample
from ..sensors import profiles
from ..sensors.device import Device
from ..sensors.protocols import DECODERS, check_protocol, recognise
from . import Source

log = logging.getLogger(__name__)

MAX_LINE = 1024  # bytes: longer runs without CR/LF are cut into lines of this length
QUEUE_SIZE = 4096  # samples between the reader and the pipeline
READ_TIMEOUT = 0.1  # s: how often the reader looks at its stop flag and flushes the recording
RETRY_MIN, RETRY_MAX = 0.1, 2.0  # s: backoff between attempts to open a port that fails
DETECT_SECONDS = 2.5  # s at one baud rate before --protocol auto tries the next
AUTO_BAUDS = (115200, 57600)  # the MinIMU-9 sketch and raw firmware; the Razor firmware
GAP_SECONDS = 1.0  # silence longer than this is recorded as a gap event
PENDING_BYTES = 4 << 20  # lines held while the protocol is unknown; beyond, the recording opens without one
MAX_PENDING_EVENTS = 1024  # events held until the recording opens
RATE_WINDOW = 2.0  # s of arrivals the rate and jitter are measured over

# USB vendors of the boards and USB-serial chips an IMU is usually behind (for --serial auto).
USB_VENDORS = {
    0x2341: "Arduino",
    0x2A03: "Arduino",
    0x1B4F: "SparkFun",
    0x1FFB: "Pololu",
    0x239A: "Adafruit",
    0x16C0: "Teensy",
    0x0403: "FTDI",
    0x1A86: "CH340",
    0x10C4: "Silicon Labs CP210x",
    0x067B: "Prolific",
    0x2E8A: "Raspberry Pi",
}

_EOL = re.compile(rb"[\r\n]")
NO_PYSERIAL = "pyserial is not installed (pip install pyserial): no serial port can be opened"


class LineFramer:
    """Bytes in, lines out (without CR/LF; empty lines dropped), never holding more than ``max_line``."""

    def __init__(self, max_line: int = MAX_LINE) -> None:
        self.max_line = max_line
        self.buf = bytearray()
        self.cut = 0  # lines cut because no CR/LF came within max_line bytes

    def feed(self, data: bytes) -> list[bytes]:
        self.buf += data
        out = []
        while self.buf:
            m = _EOL.search(self.buf, 0, self.max_line + 1)
            if m is None:
                if len(self.buf) < self.max_line:
                    break
                out.append(bytes(self.buf[: self.max_line]))
                del self.buf[: self.max_line]
                self.cut += 1
                continue
            line = bytes(self.buf[: m.start()])
            del self.buf[: m.end()]
            if line:
                out.append(line)
        return out

    def rest(self) -> bytes:
        """What is left of an unfinished line (at a disconnect), and forget it."""
        rest = bytes(self.buf)
        self.buf.clear()
        return rest


# --------------------------------------------------------------------------- ports


def list_ports() -> list:
    """The serial ports pyserial sees, best candidates for an IMU first."""
    try:
        from serial.tools import list_ports as lp
    except ImportError:
        raise UserError(NO_PYSERIAL) from None

    return sorted(lp.comports(), key=lambda p: (-port_score(p), p.device))


def port_score(p) -> int:
    """2: a known IMU board or USB-serial chip; 1: another USB device; 0: anything else."""
    vid = getattr(p, "vid", None)
    if vid in USB_VENDORS:
        return 2
    return 1 if vid is not None else 0


def describe_port(p) -> str:
    vid = getattr(p, "vid", None)
    bits = [p.description or ""]
    if vid is not None:
        bits.append(f"USB {vid:04x}:{p.pid or 0:04x}" + (f" ({USB_VENDORS[vid]})" if vid in USB_VENDORS else ""))
    if getattr(p, "serial_number", None):
        bits.append(f"serial {p.serial_number}")
    return ", ".join(b for b in bits if b and b != "n/a")


def auto_port() -> str | None:
    """The port ``--serial auto`` takes: the best USB candidate, or None when there is none."""
    ports = [p for p in list_ports() if port_score(p) > 0]
    return ports[0].device if ports else None


def _missing(path: str) -> bool:
    """A device file that is not there (yet): nothing at the path, or a symlink to nothing.

    Only "not found" counts: a path that cannot be looked at (a folder on the way without
    permission) is not missing, so the open is tried and its error shown instead of "waiting"
    forever. Windows' COM ports and pyserial URLs are not files.
    """
    if os.name != "posix" or not path.startswith("/"):
        return False
    try:
        os.stat(path)
    except FileNotFoundError:
        return True
    except OSError:
        return False
    return False


def _open_error(path: str, e: BaseException) -> str:
    """What the status says when ``path`` cannot be opened (anything but "not found")."""
    if isinstance(e, ImportError):
        return NO_PYSERIAL
    text = str(e)
    errno = getattr(e, "errno", None)
    if "Permission denied" in text or errno == 13:
        return f"permission denied on {path} (on Linux: add yourself to the 'dialout' group, then log in again)"
    if "exclusively lock" in text or "busy" in text.lower() or errno == 16:
        return f"{path} is in use by another program"
    if "No such file" in text or errno == 2:
        return f"{path} went away while opening"
    return f"cannot open {path}: {text}"


class _CannotOpen(Exception):
    """No port can be opened at all (pyserial missing); the text is the state."""


# --------------------------------------------------------------------------- the source


class SerialSource(Source):
    kind = "serial"

    def __init__(
        self,
        port: str,
        protocol: str = "auto",
        *,
        baud: int | None = None,
        profile=None,
        record: str | Path | None = None,
        queue_size: int = QUEUE_SIZE,
        clock=time.monotonic,
    ) -> None:
        if protocol != "auto":
            check_protocol(protocol)
        if baud is not None and not 50 <= baud <= 4_000_000:
            raise UserError(f"--baud {baud}: not a baud rate (50 to 4000000)")
        self.port_spec = port
        self.protocol = None if protocol == "auto" else protocol
        self.user_baud = baud
        self.user_profile = profile
        self.record_path = None if record is None else Path(record)
        self.clock = clock
        self.t0 = clock()
        self.path: str | None = None if port == "auto" else port
        self.baud: int | None = None
        self.device: Device | None = None
        self.writer: RecordingWriter | None = None
        self.state = "starting"
        self.connects = 0
        self.dropped = 0
        self.recording_error = ""
        self._queue: queue.Queue[ImuSample] = queue.Queue(maxsize=queue_size)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._arrivals: collections.deque[float] = collections.deque(maxlen=2048)
        # Before the protocol is known every line is held (bounded: beyond PENDING_BYTES, or at the
        # end, the recording opens without a protocol), so the recording has every byte from the first.
        self._pending_lines: list[tuple[float, bytes]] = []
        self._pending_bytes = 0
        self._pending_events: list[tuple[float, str]] = []  # before the recording is open
        self._last_line_t: float | None = None
        self._reconnected = False  # the port came back: the next line gets a gap marker before it
        self._baud_index = 0

    # -- Source

    def start(self) -> SerialSource:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="ahrs-viz-serial", daemon=True)
            self._thread.start()
        return self

    def samples(self, stop: threading.Event) -> Iterator[ImuSample]:
        self.start()
        while not stop.is_set() and not self._stop.is_set():
            try:
                yield self._queue.get(timeout=READ_TIMEOUT)
            except queue.Empty:
                continue

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(5.0)
        if self.device is None:
            self._open_recording(None)  # nothing recognised: the recording still has what came, and why
        with self._lock:
            self._record(lambda w: w.close())
            self.state = "stopped"

    def calibration_stage(self):
        device = self.device
        return None if device is None else device.calibration

    def status(self) -> dict:
        with self._lock:
            arrivals = np.array(self._arrivals)
            s: dict[str, Any] = {
                "kind": self.kind,
                "name": self.path or self.port_spec,
                "port": self.path or self.port_spec,
                "protocol": self.protocol or "detecting",
                "baud": self.baud or self.user_baud or "",
                "state": self.state,
                "reconnects": max(self.connects - 1, 0),
                "dropped": self.dropped,
                "samples": 0,
                "bad_lines": 0,
                "last_bad_reason": "",
            }
            if self.device is not None:
                s.update(self.device.status())
            if self.writer is not None:
                s["recording"] = str(self.writer.path)
                s["recording_bytes"] = self.writer.bytes_written
            if self.recording_error:
                s["recording"] = self.recording_error
        now = self.clock() - self.t0
        recent = arrivals[arrivals > now - RATE_WINDOW] if len(arrivals) else arrivals
        if len(recent) >= 3:
            dt = np.diff(recent)
            s["rate_hz"] = round(float(1.0 / np.mean(dt)), 1) if np.mean(dt) > 0 else 0.0
            s["jitter_ms"] = round(float(np.std(dt) * 1000.0), 2)
        else:
            s["rate_hz"], s["jitter_ms"] = 0.0, 0.0
        return s

    # -- the reader thread

    def _set_state(self, text: str) -> None:
        with self._lock:
            self.state = text

    def _run(self) -> None:
        backoff = RETRY_MIN
        last_error = ""
        while not self._stop.is_set():
            try:
                try:
                    path = self._port_path()
                except _CannotOpen as e:
                    self._set_state(f"{e}; retrying in {RETRY_MAX:.0f} s")
                    self._stop.wait(RETRY_MAX)
                    continue
                if path is None:
                    self._set_state(
                        "waiting for a serial device (auto: no USB serial board plugged in; a fake-device is not one: give its --link path)"
                    )
                    self._stop.wait(READ_TIMEOUT * 5)
                    continue
                if _missing(path):
                    self._set_state(f"waiting for {path}")
                    self._stop.wait(READ_TIMEOUT)
                    continue
                baud = self._next_baud()
                try:
                    ser = self._open(path, baud)
                except (Exception, ImportError) as e:  # SerialException, OSError, ValueError: all mean "not now"
                    error = _open_error(path, e)
                    if error != last_error:
                        self._event(f"open failed: {error}")
                        last_error = error
                    self._set_state(f"{error}; retrying in {backoff:.1f} s")
                    self._stop.wait(backoff)
                    backoff = min(backoff * 2.0, RETRY_MAX)
                    continue
                backoff, last_error = RETRY_MIN, ""
                try:
                    reason = self._read(ser, path, baud)
                finally:
                    try:
                        ser.close()
                    except Exception:
                        pass
                self._event(reason)
                if not self._stop.is_set():
                    self._set_state(f"{reason}; reconnecting")
            except Exception as e:  # a bug here must not kill the thread: report, wait, go on
                log.exception("serial reader")
                self._set_state(f"internal error: {type(e).__name__}: {e}; retrying")
                self._stop.wait(RETRY_MAX)
        self._flush_recording()

    def _port_path(self) -> str | None:
        if self.path is None:  # auto: choose once, then keep to that path across reconnects
            try:
                self.path = auto_port()
            except UserError as e:  # pyserial missing
                raise _CannotOpen(str(e)) from None
        return self.path

    def _next_baud(self) -> int:
        if self.user_baud is not None:
            return self.user_baud
        if self.user_profile is not None:
            return self.user_profile.baud
        if self.protocol is not None:
            return DECODERS[self.protocol].default_baud
        baud = AUTO_BAUDS[self._baud_index % len(AUTO_BAUDS)]
        self._baud_index += 1
        return baud

    def _open(self, path: str, baud: int):
        import serial

        if "://" in path:
            return serial.serial_for_url(path, baudrate=baud, timeout=READ_TIMEOUT)
        return serial.Serial(path, baudrate=baud, timeout=READ_TIMEOUT, exclusive=True)

    def _read(self, ser, path: str, baud: int) -> str:
        """Read until the port fails or the source stops; returns why it ended."""
        opened = self.clock()
        with self._lock:
            self.baud = baud
            self.connects += 1
            self._reconnected = self.connects > 1
            if self._reconnected and self.device is not None:
                self.device.mark_gap()  # replayed from the recording's "connected" event
        self._event(f"connected {path} at {baud} baud")
        self._set_state("connected" if self.protocol else f"connected at {baud} baud; recognising the protocol")
        framer = LineFramer()
        commands_sent = False
        try:
            while not self._stop.is_set():
                try:
                    data = ser.read(max(1, ser.in_waiting))
                except Exception as e:  # unplugged, reset, I/O error
                    rest = framer.rest()
                    if rest:
                        self._line(rest, self.clock())  # the partial line is kept (and counted bad)
                    return f"disconnected: {e}"
                now = self.clock()
                for line in framer.feed(data):
                    self._line(line, now)
                if not commands_sent and self.protocol == "razor" and now - opened >= self._razor().command_delay_s:
                    commands_sent = True
                    self._send_commands(ser, now)
                if self.protocol is None and now - opened > DETECT_SECONDS and self._may_try_next_baud():
                    return f"no known protocol at {baud} baud"
                self._flush_recording(maybe=True)
        finally:
            self._flush_recording()
        return "stopped"

    def _may_try_next_baud(self) -> bool:
        return self.user_baud is None and self.user_profile is None

    def _razor(self):
        p = self.device.profile if self.device is not None and self.device.profile is not None else None
        return (p or profiles.DeviceProfile()).razor

    def _send_commands(self, ser, now: float) -> None:
        commands = self._razor().commands
        if not commands:
            return
        text = "".join(commands)
        try:
            ser.write(text.encode("ascii"))
            ser.flush()
            self._event(f"sent {text}")
        except Exception as e:
            self._event(f"could not send {text}: {e}")

    # -- lines, events, recording (reader thread only)

    def _t(self, t_abs: float) -> float:
        # The recording's own text for this time, read back: replay sees exactly this number.
        return float(f"{t_abs - self.t0:.6f}")

    def _line(self, line: bytes, t_abs: float) -> None:
        if self.device is not None:
            self._handle(line, t_abs)
            return
        protocol = self.protocol or recognise(line)
        if self.writer is not None and protocol is None:  # recording without a protocol already
            with self._lock:
                self._record(lambda w: w.write_line(t_abs, line, bad=True))
            return
        self._pending_lines.append((t_abs, line))
        self._pending_bytes += len(line) + 16
        if protocol is not None:
            self._begin(protocol)
        elif self._pending_bytes > PENDING_BYTES:
            self._open_recording(None)  # so much and nothing recognised: record it all the same
            if self._pending_lines:  # not recording: keep the newer half for the decoder, memory bounded
                del self._pending_lines[: len(self._pending_lines) // 2]
                self._pending_bytes = sum(len(ln) + 16 for _, ln in self._pending_lines)

    def _begin(self, protocol: str) -> None:
        """The protocol is known: make the device, decode the lines held so far (a raw board's
        identification among them names its profile), then open the recording with that profile."""
        profile = self.user_profile if self.user_profile is not None else profiles.default_profile(protocol)
        device = Device(protocol, profile, explicit=profile is not None)
        with self._lock:
            self.protocol = protocol
            self.device = device
            if self.state.startswith("connected"):
                self.state = "connected"
        pending, self._pending_lines, self._pending_bytes = self._pending_lines, [], 0
        results = [(t, ln, self._decode(ln, t)) for t, ln in pending]
        if self.writer is None:
            self._open_recording(device)
        with self._lock:
            for t, ln, r in results:
                self._record(lambda w, t=t, ln=ln, bad=r.bad is not None: w.write_line(t, ln, bad=bad))
        for _, _, r in results:
            if r.sample is not None:
                self._put(r.sample)

    def _open_recording(self, device: Device | None) -> None:
        """Open the recording (once): with ``device``'s protocol and profile, or with none (no protocol
        was recognised: every line so far is written as rejected, and so are later ones)."""
        if self.record_path is None or self.writer is not None or self.recording_error:
            return
        profile = None if device is None else device.profile
        try:
            writer = RecordingWriter(
                self.record_path,
                protocol="" if device is None else device.protocol,
                profile=profile.name if profile is not None else None,
                profile_data=profile.to_dict() if profile is not None else None,
                port=self.path,
                baud=self.baud,
                clock=self.clock,
                t0=self.t0,
            )
        except UserError as e:
            with self._lock:
                self.recording_error = f"not recording: {e}"
            log.error("%s; the live view goes on without recording", e)
            return
        with self._lock:
            self.writer = writer
            for t, text in self._pending_events:
                self._record(lambda w, t=t, text=text: w.write_event(t, text))
            self._pending_events.clear()
            if device is None:
                self._record(
                    lambda w: w.write_event(self.clock(), "no protocol recognised yet: lines recorded as rejected")
                )
                for t, ln in self._pending_lines:
                    self._record(lambda w, t=t, ln=ln: w.write_line(t, ln, bad=True))
                self._pending_lines, self._pending_bytes = [], 0

    def _handle(self, line: bytes, t_abs: float) -> None:
        """A line once the protocol is known: decode, record, hand the sample on."""
        r = self._decode(line, t_abs)
        with self._lock:
            self._record(lambda w: w.write_line(t_abs, line, bad=r.bad is not None))
        if r.sample is not None:
            self._put(r.sample)

    def _decode(self, line: bytes, t_abs: float):
        """Decode one line (reader thread): gap events, the device, the arrival statistics."""
        t = self._t(t_abs)
        if self._last_line_t is not None and (self._reconnected or t - self._last_line_t > GAP_SECONDS):
            why = " (the port was gone)" if self._reconnected else ""
            self._event(f"gap: {t - self._last_line_t:.2f} s without data{why}", t_abs)
        self._reconnected = False
        self._last_line_t = t
        with self._lock:
            device = self.device
            assert device is not None  # (lines are decoded once the protocol, so the device, is known)
            r = device.feed(line, t)
            if r.sample is not None:
                self._arrivals.append(t)
        return r

    def _put(self, sample: ImuSample) -> None:
        while True:
            try:
                self._queue.put_nowait(sample)
                return
            except queue.Full:
                try:
                    self._queue.get_nowait()  # the pipeline is behind: drop the oldest
                    with self._lock:
                        self.dropped += 1
                except queue.Empty:
                    pass

    def _event(self, text: str, t_abs: float | None = None) -> None:
        t_abs = self.clock() if t_abs is None else t_abs
        with self._lock:
            if self.writer is not None:
                self._record(lambda w: w.write_event(t_abs, text))
            elif self.record_path is not None:
                self._pending_events.append((t_abs, text))
                del self._pending_events[:-MAX_PENDING_EVENTS]

    def _flush_recording(self, maybe: bool = False) -> None:
        with self._lock:
            self._record(lambda w: w.maybe_flush() if maybe else w.flush())

    def _record(self, write) -> None:
        """``write(writer)``, with the lock held; a failing disk ends the recording, not the session."""
        w = self.writer
        if w is None or w.closed:
            return
        try:
            write(w)
        except OSError as e:
            self.recording_error = recording_stopped(w.path, e)
            log.error("%s; the live view goes on", self.recording_error)
            try:
                w.close()
            except OSError:
                pass
            self.writer = None

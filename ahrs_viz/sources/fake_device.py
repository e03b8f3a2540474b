"""A fake device: a pseudo-terminal that speaks a board's exact line protocol in real time.

The pseudo-terminal's slave end is symlinked at a path of your choice, so ``ahrs-viz live --serial
PATH`` reads it as it would a USB serial port. The board behind it:

- replays an :class:`ImuData` (a file, or the simulator) at the protocol's rate, looping; the
  attitude a real board computes itself (``!ANG:``, ``#YPR=``) is the seed's DCM filter run over the
  same data, as the sketch would;
- resets when a host opens the port (as an Arduino does on DTR): it prints its boot lines (the Pololu
  banner and offsets, the raw protocol's identification) and restarts its clock. The open is seen
  through the pty's packet mode, which reports the input flush every opening does;
- answers the commands a Razor takes (``#ot``, ``#ox``, ``#osct``, ``#o0``/``#o1``, ``#s<xy>``);
- can be unplugged and plugged in again at the same path (:meth:`unplug`, :meth:`replug`), and can
  inject garbage (:meth:`inject`, or ``garbage``: a fraction of frames followed by random bytes);
- can deliver its lines as a USB-serial adapter does, in chunks (``burst``), and hold them back for a
  while then deliver them at once (``stall``), as a host that stalls sees them.

Writes never block: when no host reads, the pty's buffer fills and later lines are dropped, as a
UART's would be.
"""

from __future__ import annotations

import copy
import fcntl
import logging
import math
import os
import struct
import termios
import threading
import time
import tty
from pathlib import Path

import numpy as np

from .. import fusion
from ..errors import UserError
from ..samples import ImuData

log = logging.getLogger(__name__)

TICK = 0.002  # s
MAX_PENDING = 1 << 16  # bytes waiting for the host before lines are dropped
TIOCPKT_FLUSHREAD = 0x01


def _waiting(fd: int) -> int:
    """Bytes in the pty waiting for the host to read them."""
    return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]


def resample(data: ImuData, rate: float | None) -> ImuData:
    """``data`` at ``rate`` Hz (nearest earlier sample), or as it is when ``rate`` is None."""
    if rate is None or len(data) < 2:
        return data
    t = np.arange(data.t[0], data.t[-1], 1.0 / rate)
    idx = np.clip(np.searchsorted(data.t, t, side="right") - 1, 0, len(data) - 1)
    out = data.slice(0, len(data))
    for name in ("gyr", "acc", "mag", "temp", "device_q", "ref_q"):
        v = getattr(out, name)
        if v is not None:
            setattr(out, name, v[idx])
    out.t = t
    out.movement = None
    return out


def with_board_attitude(data: ImuData) -> ImuData:
    """``data`` with the attitude a board prints itself: the file's own ``device_q`` where it has one
    (a recording of a real board), else the seed's DCM filter run over the data, as the sketch would."""
    out = data.slice(0, len(data))
    q = fusion.create("dcm").run(data.t, data.gyr, data.acc, data.mag)
    if data.device_q is not None:
        own = np.all(np.isfinite(data.device_q), axis=1)
        q[own] = data.device_q[own]
    out.device_q = q
    return out


class FakeDevice:
    def __init__(
        self,
        encoder,
        data: ImuData,
        link: str | Path,
        *,
        rate: float | None = None,
        loop: bool = True,
        reset_on_open: bool = True,
        garbage: float = 0.0,
        seed: int = 0,
        clock=time.monotonic,
        keep_sent: bool = False,
        burst: float = 0.0,
        stall: float = 0.0,
        stall_every: float = 2.0,
    ) -> None:
        if len(data) < 2:
            raise UserError("the fake device needs at least two samples to send")
        self.encoder = encoder
        data = resample(data, rate)
        self.data = with_board_attitude(data) if getattr(encoder, "prints_attitude", True) else data
        self.link = Path(link)
        self.loop = loop
        self.reset_on_open = reset_on_open
        self.garbage = float(garbage)
        # delivery faults: lines handed over in chunks every ``burst`` s (an FTDI adapter's latency
        # timer: 16 ms), and nothing at all for ``stall`` s every ``stall_every`` s, then all at once
        # (what a stalled host sees); the board's clock and lines go on meanwhile
        self.burst = float(burst)
        self.stall = float(stall)
        self.stall_every = float(stall_every)
        self._last_drain = -math.inf
        self.rng = np.random.default_rng(seed)
        self.clock = clock
        self.master: int | None = None
        self.slave: int | None = None
        self.lines_sent = 0
        self.lines_dropped = 0
        # keep_sent: every byte handed to the port since a host last opened it, per plug-in (tests check
        # the host recorded them all)
        self.sent: list[bytearray] | None = [] if keep_sent else None
        self.opens = 0  # times a host opened the port
        self.frame_index = 0  # the data row the next frame is made from (counting on past the end when looping)
        self.opened_at_frame: list[int] = []  # frame_index at each opening: what the host's first frame is
        self.boots = 0
        self._out = bytearray()
        self._holding = False  # unplug(drain=...) holds new lines back
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._boot_time = self._start_time = clock()
        self._encoder_state = copy.deepcopy(vars(encoder))  # to reset a stateful encoder (Razor mode) on boot

    # -- control

    def start(self) -> FakeDevice:
        self.replug()
        self._start_time = self.clock()
        self._thread = threading.Thread(target=self._run, name="ahrs-viz-fake-device", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread.is_alive():  # (a Ctrl-C may land before it started)
            self._thread.join(5.0)
        self.unplug()

    def __enter__(self) -> FakeDevice:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def plugged(self) -> bool:
        return self.master is not None

    def unplug(self, drain: float = 0.0) -> None:
        """Pull the cable: the pty goes away (a reader gets an I/O error) and so does the path.

        ``drain`` (s): first wait up to that long for the host to read what is in the port, so every
        byte :attr:`sent` records has reached it (a real unplug loses what is in flight).
        """
        if drain:
            self._holding = True  # no new lines while the host reads the last ones
            deadline = time.monotonic() + drain
            quiet = 0
            while self.plugged and time.monotonic() < deadline and quiet < 3:
                time.sleep(0.01)
                with self._lock:
                    # the pty hands written bytes to the reader's queue a moment later: wait until it has
                    # been empty a few times in a row
                    quiet = quiet + 1 if self.slave is not None and not self._out and _waiting(self.slave) == 0 else 0
        with self._lock:
            self._holding = False
            for fd in (self.master, self.slave):
                if fd is not None:
                    try:
                        os.close(fd)
                    except OSError:
                        pass
            self.master = self.slave = None
            self._out.clear()
            if self.link.is_symlink():
                self.link.unlink()

    def replug(self) -> None:
        """Plug it in again: a new pty at the same path; the board boots."""
        with self._lock:
            if self.plugged:
                return
            if self.link.exists() and not self.link.is_symlink():
                raise UserError(f"{self.link}: exists and is not a symlink; choose another --link")
            master, slave = os.openpty()
            tty.setraw(slave)
            fcntl.ioctl(master, termios.TIOCPKT, struct.pack("i", 1))
            os.set_blocking(master, False)
            self.link.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.link.with_name(self.link.name + ".new")
            if tmp.is_symlink():
                tmp.unlink()
            os.symlink(os.ttyname(slave), tmp)
            os.replace(tmp, self.link)
            self.master, self.slave = master, slave
            if self.sent is not None:
                self.sent.append(bytearray())
            self.boot()

    def boot(self) -> None:
        """Reset the board: its clock restarts and it prints its boot lines."""
        with self._lock:
            vars(self.encoder).update(copy.deepcopy(self._encoder_state))
            self._boot_time = self.clock()
            self.boots += 1
            for line in self.encoder.boot():
                self._send(line)

    def inject(self, data: bytes) -> None:
        """Send raw bytes as they are (garbage, a partial line, a burst at the wrong baud rate)."""
        with self._lock:
            self._out += data
            self._drain()

    # -- the thread

    def _run(self) -> None:
        d = self.data
        t = d.t - d.t[0]
        n = len(d)
        period = float(np.median(np.diff(t))) if n > 1 else 0.01
        i = 0
        while not self._stop.is_set():
            try:
                now = self.clock()
                with self._lock:
                    self._read_host()
                    due = (now - self._start_time) - t[i % n] - (i // n) * (t[-1] + period)
                    while due >= 0 and (self.loop or i < n):
                        self._frame(d.sample(i % n), now)
                        i += 1
                        self.frame_index = i
                        due = (now - self._start_time) - t[i % n] - (i // n) * (t[-1] + period)
                    if self._deliver(now):
                        self._drain()
                if not self.loop and i >= n:
                    break
            except Exception:  # keep the board alive for the tests and users relying on it
                log.exception("fake device")
            self._stop.wait(TICK)

    def _deliver(self, now: float) -> bool:
        """Whether the lines waiting go to the host now (``burst`` and ``stall``)."""
        since = now - self._start_time
        if self.stall > 0 and since % self.stall_every >= self.stall_every - self.stall:
            return False
        if self.burst > 0 and now - self._last_drain < self.burst:
            return False
        self._last_drain = now
        return True

    def _frame(self, sample, now: float) -> None:
        if not self.plugged or self._holding:
            return
        for line in self.encoder.frame(now - self._boot_time, sample):
            self._send(line)
        if self.garbage > 0 and self.rng.random() < self.garbage:
            n = int(self.rng.integers(4, 40))
            self._out += self.rng.integers(0, 256, n, dtype=np.uint8).tobytes()

    def _send(self, line: bytes) -> None:
        if not self.plugged:
            return
        if len(self._out) > MAX_PENDING:
            self.lines_dropped += 1
            return
        self._out += line + b"\r\n"
        self.lines_sent += 1

    def _drain(self) -> None:
        while self._out and (master := self.master) is not None:  # (plugged)
            try:
                k = os.write(master, self._out)
            except BlockingIOError:
                return
            except OSError:
                return
            if self.sent is not None:
                self.sent[-1] += self._out[:k]
            del self._out[:k]

    def _read_host(self) -> None:
        """What the host sent: commands for the encoder, and the flush that opening a port does."""
        while (master := self.master) is not None:  # (plugged)
            try:
                packet = os.read(master, 4096)
            except (BlockingIOError, OSError):
                return
            if not packet:
                return
            if packet[0] == 0:  # data the host wrote
                for reply in self.encoder.command(packet[1:]):
                    self._send(reply)
            elif packet[0] & TIOCPKT_FLUSHREAD:
                self.opens += 1
                self.opened_at_frame.append(self.frame_index)
                if self.sent is not None:
                    self.sent[-1] = bytearray()  # what was in the port before is flushed by the opening
                if self.reset_on_open:
                    self._out.clear()
                    self.boot()

"""Faults a classroom desk sees: boards unplugged mid-session, garbage, floods, a killed process, a full
or read-only disk, a port that cannot be opened. Each test runs a few seconds of real time through a
pseudo-terminal (the fake device) and, where it says so, the real CLI."""

import contextlib
import errno
import os
import re
import shutil
import subprocess
import sys
import threading
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from cli_proc import Cli, main_in_process
from test_live import encoder, motion, wait_for

from ahrs_viz import formats
from ahrs_viz.dashboard.view import md_cell, view_model
from ahrs_viz.formats import recording
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.sources import serial as serial_source
from ahrs_viz.sources.fake_device import FakeDevice
from ahrs_viz.sources.serial import MAX_LINE, SerialSource

RAW_LINE = re.compile(rb"\$RAW,(\d+),")


def device_payloads(entries):
    """The device lines of a recording, split at its connections: [[payload, ...], ...]."""
    sessions = []
    for e in entries:
        if e.kind == "E" and e.payload.startswith(b"connected "):
            sessions.append([])
        elif e.kind in ("L", "B"):
            sessions[-1].append(e.payload)
    return sessions


def assert_lossless(fake, entries):
    """Every byte the fake board handed to the port since it booted at the host's opening is in the
    recording, in order, per connection (CR and LF are where lines end: left out on both sides).

    The board boots when it sees the opening's flush, a tick after it happened: a line it sent in
    between reaches the host before the boot lines (and is recorded too)."""
    sessions = device_payloads(entries)
    sent = [bytes(b) for b in fake.sent if b]
    assert len(sessions) == len(sent)
    for i, (got, want) in enumerate(zip(sessions, sent, strict=True)):
        got, want = b"".join(got), re.sub(rb"[\r\n]", b"", want)
        assert got.endswith(want) and len(got) - len(want) < 200, (
            f"connection {i + 1}: the recording ({len(got)} bytes) differs from what was sent ({len(want)}): "
            f"{got[:80]!r}...{got[-80:]!r} vs {want[:80]!r}...{want[-80:]!r}"
        )


def good_lines(fake):
    """The $RAW lines the board sent whole, without garbage run into them."""
    return [
        ln
        for b in fake.sent
        for ln in re.split(rb"[\r\n]+", bytes(b))
        if RAW_LINE.match(ln) and ln.count(b",") in (10, 11) and re.fullmatch(rb"[$RAW0-9,.\-e+na]+", ln)
    ]


def test_twenty_unplugs_each_reconnect_into_the_same_recording_with_gap_markers(tmp_path):
    link, rec = tmp_path / "tty", tmp_path / "u.rec"
    fake = FakeDevice(encoder("raw"), motion(), link, keep_sent=True).start()
    source = SerialSource(str(link), "raw", record=rec)
    pipeline = Pipeline(source, "dcm").start()
    latencies = []
    try:
        wait_for(lambda: source.status()["samples"] > 10, what="first samples")
        for i in range(20):
            fake.unplug(drain=1.0)
            wait_for(lambda: source.status()["state"].startswith("waiting for"), what="the waiting state")
            shown = view_model(pipeline.latest()).status_md
            assert md_cell(f"waiting for {link}") in shown and f"| reconnects | {i} |" in shown  # the dashboard
            back = time.monotonic()
            fake.replug()
            wait_for(
                lambda i=i: source.status()["reconnects"] == i + 1 and source.status()["state"] == "connected",
                what=f"reconnection {i + 1}",
            )
            latencies.append(time.monotonic() - back)
            n = source.status()["samples"]
            wait_for(lambda n=n: source.status()["samples"] > n + 2, what="samples after replugging")
        fake.unplug(drain=1.0)
        wait_for(lambda: source.status()["state"].startswith("waiting for"), what="the last unplug")
        assert pipeline.running and not pipeline.latest().error
    finally:
        pipeline.stop()
        fake.stop()
    print(
        f"20 reconnections: latency after the port's return max {max(latencies):.2f} s, "
        f"median {np.median(latencies):.2f} s"
    )
    # (how fast: benchmarks/faults.py measures it; a timed assertion fails on a loaded machine)
    entries = recording.read_recording(rec).entries  # one file for the whole session
    events = [e.payload.decode() for e in entries if e.kind == "E"]
    assert sum(e.startswith("connected") for e in events) == 21
    assert sum(e.startswith("disconnected") for e in events) == 21
    assert sum(e.startswith("gap: ") and e.endswith("(the port was gone)") for e in events) == 20
    assert_lossless(fake, entries)
    data = formats.load(rec)
    assert len(data) == source.status()["samples"]


def test_live_cli_with_garbage_and_unplugs_keeps_running_and_records_every_good_line(tmp_path):
    """The issue's "done when": the real CLI, 5% garbage, an unplug every second or so."""
    link, rec = tmp_path / "tty", tmp_path / "e2e.rec"
    with (
        FakeDevice(encoder("raw"), motion(), link, garbage=0.05, seed=3, keep_sent=True) as fake,
        Cli("live", "--serial", link, "--headless", "--record", rec) as proc,
    ):
        proc.wait_for_text("samples", timeout=60)
        for i in range(3):
            time.sleep(0.6)
            fake.unplug(drain=1.0)
            time.sleep(0.3)
            fake.replug()
            proc.wait_for(
                lambda line, i=i: f"reconnects {i + 1}" in line and " connected " in line,
                timeout=30,
                start=len(proc.out),
            )
        time.sleep(0.5)
        fake.unplug(drain=1.0)
        proc.wait_for_text("waiting for", timeout=30)
        assert proc.stop() == 0
        err = proc.stderr
    assert "Traceback" not in err and "Traceback" not in proc.stdout
    assert "bad lines" in err  # the summary
    entries = recording.read_recording(rec).entries
    assert_lossless(fake, entries)
    recorded = {e.payload for e in entries if e.kind == "L"}
    good = good_lines(fake)
    assert len(good) > 300 and all(ln in recorded for ln in good)
    bad = [e for e in entries if e.kind == "B"]
    assert len(bad) > 5  # the garbage is there too, flagged


def _last_t_ms(data: bytes) -> int:
    return int(RAW_LINE.findall(data)[-1])


def test_sigkill_while_recording_at_100_hz_loses_at_most_half_a_second(tmp_path):
    link, rec = tmp_path / "tty", tmp_path / "k.rec"
    with (
        FakeDevice(encoder("raw"), motion(rate=100.0), link, rate=100.0, keep_sent=True) as fake,
        Cli("live", "--serial", link, "--headless", "--record", rec, "--protocol", "raw") as proc,
    ):
        proc.wait_for_text("samples", timeout=60)
        time.sleep(1.0)
        proc.proc.kill()  # SIGKILL: no handler runs, nothing is flushed on the way out
        sent = bytes(fake.sent[-1])
        proc.wait(10)
    lost = (_last_t_ms(sent) - _last_t_ms(rec.read_bytes())) / 1000.0
    print(f"SIGKILL at 100 Hz: {lost:.3f} s of lines not in the file")
    assert lost <= 0.5
    rec_data = recording.read_recording(rec)  # the file opens, at most its last line cut
    assert len(rec_data.warnings) <= 1
    assert len(formats.load(rec)) > 100
    assert main_in_process("process", rec, "--output", tmp_path / "est.csv").returncode == 0


@contextlib.contextmanager
def tmpfs(path: Path, options: str):
    """A tmpfs at ``path`` (root only); skips where it cannot be mounted."""
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_a_full_disk_stops_the_recording_with_a_message_and_the_view_goes_on(tmp_path, caplog):
    rec = tmp_path / "full.rec"
    with FakeDevice(encoder("raw"), motion(), tmp_path / "tty") as fake:
        source = SerialSource(str(fake.link), "raw", record=rec)
        pipeline = Pipeline(source, "dcm").start()
        try:
            wait_for(lambda: source.writer is not None and source.status()["samples"] > 10, what="recording")
            with source._lock:  # the disk fills up: from now on every write fails with ENOSPC
                source.writer._f = open("/dev/full", "w", encoding="ascii")
            wait_for(lambda: "recording stopped" in source.status().get("recording", ""), what="the message")
            n = pipeline.latest().samples
            wait_for(lambda: pipeline.latest().samples > n + 20, what="the live view going on")
            status = source.status()
            assert status["state"] == "connected" and "the disk is full" in status["recording"]
            assert "the disk is full" in view_model(pipeline.latest()).status_md
        finally:
            pipeline.stop()  # closing a recording that failed must not raise either
    assert any("the disk is full" in r.getMessage() and "live view goes on" in r.getMessage() for r in caplog.records)
    assert len(formats.load(rec)) > 10  # what was written before opens


def test_disk_full_and_read_only_folders_through_the_cli(tmp_path):
    link = tmp_path / "tty"
    with (
        tmpfs(tmp_path / "small", "size=12k") as small,
        tmpfs(tmp_path / "ro", "ro,size=1m") as ro,
        FakeDevice(encoder("raw"), motion(), link),
    ):
        with (
            Cli("live", "--serial", link, "--headless", "--record", small / "a.rec") as full,
            Cli("live", "--serial", link.with_name("tty-ro"), "--headless", "--record", ro / "b.rec") as rof,
        ):
            # the second session reads a board of its own
            with FakeDevice(encoder("raw"), motion(), link.with_name("tty-ro")):
                full.wait_for_text("the disk is full", timeout=60, stream="err")
                rof.wait_for_text("the file system is read-only", timeout=60, stream="err")
                n = len(full.out)
                full.wait_for(lambda line: "connected" in line and "samples" in line, start=n, timeout=30)
                rof.wait_for(lambda line: "connected" in line and "samples" in line, timeout=30)
                assert full.stop() == 0 and rof.stop() == 0
        for p in (full, rof):
            assert "Traceback" not in p.stderr
        assert "live view goes on" in full.stderr and "without recording" in rof.stderr
        assert len(recording.read_recording(small / "a.rec").entries) > 10
        assert not (ro / "b.rec").exists()


def test_a_device_flooding_without_newlines_does_not_grow_memory(tmp_path):
    rec = tmp_path / "flood.rec"
    with FakeDevice(encoder("raw"), motion(), tmp_path / "tty") as fake:
        source = SerialSource(str(fake.link), "raw", record=rec)
        pipeline = Pipeline(source, "dcm").start()
        try:
            wait_for(lambda: source.status()["samples"] > 10, what="first samples")
            chunk = bytes(range(14, 256)) * 256  # no CR, no LF: 60 kB
            tracemalloc.start()
            for _ in range(10):  # warm-up: the first lines allocate what every later line reuses
                fake.inject(chunk)
            wait_for(lambda: source.status()["bad_lines"] > 500, what="the first cut lines")
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            for _ in range(25):  # 1.5 MB more, no faster than the port takes it (the board holds no more)
                wait_for(lambda: not fake._out, what="the port taking the flood")
                fake.inject(chunk)
            wait_for(
                lambda: source.status()["bad_lines"] >= 35 * len(chunk) // MAX_LINE, timeout=30, what="the flood read"
            )
            peak = tracemalloc.get_traced_memory()[1] - base
            tracemalloc.stop()
            fake.inject(b"\r\n")
            n = source.status()["samples"]
            wait_for(lambda: source.status()["samples"] > n + 10, what="samples after the flood")
        finally:
            tracemalloc.stop()
            pipeline.stop()
    print(f"a 1.5 MB flood without newlines: traced memory peak +{peak / 1e6:.2f} MB")
    assert peak < 2e6  # a few lines' worth, not the flood
    cut = [e.payload for e in recording.read_recording(rec).entries if e.kind == "B"]
    assert max(map(len, cut)) == MAX_LINE


def test_without_pyserial_the_status_says_so_instead_of_waiting(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "serial", None)  # import serial -> ImportError
    monkeypatch.setitem(sys.modules, "serial.tools", None)
    from ahrs_viz import cli

    assert cli.main(["devices"]) == 1  # one line: what is missing and how to get it
    assert "pyserial is not installed" in capsys.readouterr().err
    link = tmp_path / "tty"
    with FakeDevice(encoder("raw"), motion(), link):
        for port in (str(link), "auto"):
            source = SerialSource(port, "raw").start()
            try:
                wait_for(
                    lambda source=source: "pyserial is not installed" in source.status()["state"],
                    what=f"{port}: the message",
                )
            finally:
                source.close()


class _Refusing:
    """A stand-in for serial.Serial that fails as pyserial does for a port it may not open."""

    def __init__(self, message, errno_):
        self.message, self.errno = message, errno_

    def __call__(self, path, **kw):
        import serial

        e = serial.SerialException(self.errno, self.message.format(path=path))
        raise e


@pytest.mark.parametrize(
    "message, errno_, shown",
    [
        ("could not open port {path}: [Errno 13] Permission denied: '{path}'", errno.EACCES, "permission denied on"),
        (
            "Could not exclusively lock port {path}: [Errno 11] Resource temporarily unavailable",
            errno.EAGAIN,
            "is in use by another program",
        ),
        (
            "could not open port {path}: [Errno 16] Device or resource busy: '{path}'",
            errno.EBUSY,
            "is in use by another program",
        ),
    ],
)
def test_a_port_that_exists_but_will_not_open_says_why(tmp_path, monkeypatch, message, errno_, shown):
    import serial

    monkeypatch.setattr(serial, "Serial", _Refusing(message, errno_))
    with FakeDevice(encoder("raw"), motion(), tmp_path / "tty") as fake:
        source = SerialSource(str(fake.link), "raw").start()
        try:
            wait_for(lambda: shown in source.status()["state"], what="the reason")
            assert "retrying" in source.status()["state"] and "waiting" not in source.status()["state"]
        finally:
            source.close()


def test_a_port_busy_with_another_reader_says_so_and_is_taken_when_freed(tmp_path):
    with FakeDevice(encoder("raw"), motion(), tmp_path / "tty") as fake:
        first = SerialSource(str(fake.link), "raw").start()
        wait_for(lambda: first.status()["samples"] > 3, what="the first reader")
        second = SerialSource(str(fake.link), "raw").start()
        try:
            wait_for(lambda: "in use by another program" in second.status()["state"], what="busy")
            first.close()
            wait_for(lambda: second.status()["samples"] > 3, what="the port freed")
        finally:
            first.close()
            second.close()


def test_a_folder_on_the_way_that_cannot_be_searched_is_not_waited_for(tmp_path, monkeypatch):
    real_stat = os.stat

    def stat(path, *a, **kw):
        if str(path).startswith(str(tmp_path / "locked")):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_stat(path, *a, **kw)

    monkeypatch.setattr(serial_source.os, "stat", stat)
    assert not serial_source._missing(str(tmp_path / "locked" / "ttyACM0"))
    assert serial_source._missing(str(tmp_path / "nothing-here"))
    (tmp_path / "dangling").symlink_to(tmp_path / "gone")
    assert serial_source._missing(str(tmp_path / "dangling"))


def test_no_thread_or_file_handle_is_left_after_many_reconnections(tmp_path):
    def fds():
        return len(os.listdir("/proc/self/fd"))

    link = tmp_path / "tty"
    with FakeDevice(encoder("raw"), motion(), link) as fake:
        source = SerialSource(str(link), "raw", record=tmp_path / "r.rec")
        pipeline = Pipeline(source, "dcm").start()
        wait_for(lambda: source.status()["samples"] > 5, what="samples")
        counts = []
        for i in range(8):
            fake.unplug()
            wait_for(lambda: source.status()["state"].startswith("waiting"), what="waiting")
            fake.replug()
            wait_for(
                lambda i=i: source.status()["reconnects"] == i + 1 and source.status()["samples"] > 0,
                what="reconnected",
            )
            wait_for(lambda: source.status()["state"] == "connected", what="connected")
            counts.append((threading.active_count(), fds()))
        pipeline.stop()
    assert len(set(counts[2:])) == 1, counts  # flat after the first reconnections


# --------------------------------------------------------------------------- the GPS port (live --gps)


def _gps_pty():
    import tty

    master, slave = os.openpty()
    tty.setraw(slave)
    return master, slave, os.ttyname(slave)


def test_a_gps_flooding_without_newlines_is_read_a_line_at_most_at_a_time(tmp_path):
    from ahrs_viz.sensors.gps import MAX_LINE as GPS_MAX_LINE
    from ahrs_viz.sources.gps import GpsSource

    master, slave, port = _gps_pty()
    longest = [0]
    gps = GpsSource(
        port, 9600, reconnect_s=0.1, on_line=lambda t, line, bad: longest.__setitem__(0, max(longest[0], len(line)))
    )
    stop = threading.Event()
    reader = threading.Thread(target=lambda: [None for _ in gps.fixes(stop)], daemon=True)
    reader.start()
    os.set_blocking(master, False)
    try:
        wait_for(lambda: gps.status()["state"] == "connected", what="the GPS port open")
        sent = 0
        while sent < 200_000:  # 200 kB of '$' and digits, never a newline (pyserial reads them byte by byte)
            try:
                sent += os.write(master, b"$GPRMC,1234567890" * 256)
            except BlockingIOError:
                time.sleep(0.002)
        wait_for(lambda: gps.status()["bad_lines"] >= sent // (GPS_MAX_LINE + 1) - 10, timeout=30, what="the flood")
        os.write(master, b"\r\n$GPVTG,054.7,T,034.4,M,005.5,N,010.2,K*48\r\n")
        wait_for(lambda: gps.status()["speed_mps"] is not None, what="a good sentence after the flood")
    finally:
        stop.set()
        gps.close()
        reader.join(5)
        os.close(master)
        os.close(slave)
    assert longest[0] <= GPS_MAX_LINE + 1  # never more than a line held: memory cannot grow with the flood


def test_without_pyserial_the_gps_says_so(monkeypatch):
    from ahrs_viz.sources.gps import GpsSource

    monkeypatch.setitem(sys.modules, "serial", None)
    gps = GpsSource("/dev/ttyUSB7", 9600, reconnect_s=0.05)
    stop = threading.Event()
    reader = threading.Thread(target=lambda: [None for _ in gps.fixes(stop)], daemon=True)
    reader.start()
    try:
        wait_for(lambda: "pyserial is not installed" in gps.status()["state"], what="the message")
    finally:
        stop.set()
        reader.join(5)
    assert not reader.is_alive()


def test_a_full_disk_stops_the_gps_recording_and_the_gps_goes_on(tmp_path, caplog):
    from ahrs_viz.sources.gps import GpsSpeedSource

    master, slave, port = _gps_pty()
    with FakeDevice(encoder("raw"), motion(), tmp_path / "tty") as fake:
        imu = SerialSource(str(fake.link), "raw")
        src = GpsSpeedSource(imu, port, 9600, record=tmp_path / "x.gps.rec")
        pipeline = Pipeline(src, "dcm").start()
        try:
            rmc = b"$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\r\n"
            wait_for(lambda: src.gps.status()["state"] == "connected", what="the GPS port open")
            os.write(master, rmc)
            wait_for(lambda: src.status()["gps_fixes"] >= 1, what="a fix")
            with src._lock:
                src.writer._f = open("/dev/full", "w", encoding="ascii")  # the disk is full from now on
            for _ in range(5):
                os.write(master, rmc)
                time.sleep(0.05)
            wait_for(lambda: "the disk is full" in src.status().get("gps_recording", ""), what="the message")
            n = src.status()["gps_fixes"]
            os.write(master, rmc)
            wait_for(lambda: src.status()["gps_fixes"] > n, what="the GPS going on")
            assert src.gps.reconnects == 0  # a disk error is not a port error
        finally:
            pipeline.stop()
            os.close(master)
            os.close(slave)
    assert any("the disk is full" in r.getMessage() for r in caplog.records)

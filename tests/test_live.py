"""The live path end to end: a fake board on a pseudo-terminal, read by the serial source, fused by the
pipeline, shown by the dashboard, recorded, replayed. Each test runs a few seconds of real time."""

import contextlib
import signal
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
from cli_proc import Cli, main_in_process

from ahrs_viz import cli, formats
from ahrs_viz import rotation as rot
from ahrs_viz.batch import run_filter
from ahrs_viz.dashboard.app import Dashboard, view_model
from ahrs_viz.formats import recording
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.samples import GRAVITY, ImuData
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.protocols import ENCODERS
from ahrs_viz.sources.fake_device import FakeDevice
from ahrs_viz.sources.serial import MAX_LINE, LineFramer, SerialSource, port_score

FIELD = np.array([20.0, 0.0, 40.0])  # µT, NED


def motion(seconds=8.0, rate=100.0, euler0=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0), still=0.0):
    """A board at ``euler0`` (rad) that lies still for ``still`` s, then turns at body rate ``omega``."""
    n = int(seconds * rate)
    t = np.arange(n) / rate
    w = np.where((t >= still)[:, None], np.asarray(omega, dtype=float), 0.0)
    q = np.empty((n, 4))
    q[0] = rot.euler_to_quat(*euler0)
    for i in range(1, n):
        q[i] = rot.quat_integrate(q[i - 1], w[i - 1], 1.0 / rate)
    R = rot.quat_to_dcm(q)
    acc = np.einsum("nji,j->ni", R, [0.0, 0.0, -GRAVITY])
    mag = np.einsum("nji,j->ni", R, FIELD)
    return ImuData(t=t, gyr=w, acc=acc, mag=mag, ref_q=q)


def encoder(protocol, **kw):
    profile = profiles.shipped_profile("minimu9-v5") if protocol == "raw" else profiles.default_profile(protocol)
    return ENCODERS[protocol](profile, field_ut=float(np.linalg.norm(FIELD)), **kw)


@contextlib.contextmanager
def live(link, data=None, protocol="pololu", record=None, enc=None, source_kw=None, **fake_kw):
    """A fake board at ``link`` and a started pipeline reading it; both stopped on exit."""
    fake = FakeDevice(enc or encoder(protocol), motion() if data is None else data, link, **fake_kw).start()
    source = SerialSource(str(link), (source_kw or {}).pop("protocol", "auto"), record=record, **(source_kw or {}))
    pipeline = Pipeline(source, "dcm").start()
    try:
        yield fake, source, pipeline
    finally:
        pipeline.stop()
        fake.stop()


def wait_for(cond, timeout=10.0, what="condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def angles(pipeline):
    vm = view_model(pipeline.latest())
    return vm.roll_deg, vm.pitch_deg, vm.heading_deg


@pytest.mark.parametrize("protocol, kw", [("pololu", {}), ("pololu", {"analogs": False}), ("razor", {}), ("raw", {})])
def test_a_board_shows_its_attitude(tmp_path, protocol, kw):
    truth = (20.0, -10.0, 60.0)
    data = motion(euler0=np.radians(truth))
    with live(tmp_path / "tty", data, protocol, enc=encoder(protocol, **kw)) as (fake, source, pipeline):

        def shown():
            r, p, y = angles(pipeline)
            return pipeline.latest().samples > 5 and np.allclose([r, p, y], truth, atol=1.0)

        wait_for(shown, what=f"{protocol} attitude on the dashboard")
        status = source.status()
        assert status["protocol"] == protocol and status["state"] == "connected" and status["bad_lines"] == 0
        assert status["rate_hz"] > 0 and "jitter_ms" in status
        expected = "device" if protocol == "razor" or kw.get("analogs") is False else "filter"
        assert pipeline.latest().estimate_source == expected


def test_banner_offsets_a_level_board_and_a_positive_roll(tmp_path):
    # still and level for 1 s, then rolling right-side down at 30 °/s
    data = motion(seconds=3.0, omega=(np.radians(30.0), 0.0, 0.0), still=1.0)
    enc = encoder("pololu", offsets=(20, -15, 8, 11, -6, 4))
    with live(tmp_path / "tty", data, enc=enc, loop=False) as (fake, source, pipeline):
        wait_for(lambda: pipeline.latest().samples >= 30, what="samples")
        s = source.status()
        assert s["offsets_from"] == "board" and s["offsets"] == [20, -15, 8, 11, -6, 4] and s["resets"] >= 1
        roll, pitch, _ = angles(pipeline)
        assert abs(roll) < 0.5 and abs(pitch) < 0.5
        snap = pipeline.latest()
        assert np.allclose(snap.gyr, 0.0, atol=np.radians(0.07)) and snap.acc[2] == pytest.approx(-GRAVITY, abs=0.1)
        wait_for(lambda: angles(pipeline)[0] > 25.0, what="positive roll")
        device_roll = np.degrees(rot.quat_to_euler(pipeline.latest().device_q))[0]
        assert device_roll > 20.0  # the board's own estimate rolls the same way


def test_garbage_partial_lines_nan_wrong_baud_and_floods_are_counted_and_the_stream_goes_on(tmp_path):
    rec = tmp_path / "g.rec"
    with live(tmp_path / "tty", record=rec) as (fake, source, pipeline):
        wait_for(lambda: source.status()["samples"] > 10, what="first samples")
        rng = np.random.default_rng(1)
        fake.inject(b"\x00\xff\xfe\x80garbage\r\n")
        fake.inject(b"!ANG:1.25,3.")  # cut off: the next line runs into it
        fake.inject(b"\r\n!ANG:nan,nan,nan,AN:0,0,0,0,0,256,nan,nan,nan\r\n")
        fake.inject(rng.integers(128, 256, 400, dtype=np.uint8).tobytes())  # a wrong baud rate: noise
        fake.inject(b"\r\n" + b"x" * (3 * MAX_LINE + 10) + b"\r\n")  # a flood without newlines
        n = source.status()["samples"]
        wait_for(lambda: source.status()["samples"] > n + 25, what="samples after the garbage")
        s = source.status()
        assert s["bad_lines"] >= 6 and s["nan_lines"] >= 1 and s["state"] == "connected"
    entries = recording.read_recording(rec).entries
    bad = [e.payload for e in entries if e.kind == "B"]
    assert b"\x00\xff\xfe\x80garbage" in bad and max(len(b) for b in bad) == MAX_LINE
    assert any(e.kind == "L" and e.payload.startswith(b"!ANG:nan") for e in entries)


def test_line_framer_bounds_memory_and_splits_on_cr_and_lf():
    f = LineFramer(max_line=8)
    assert f.feed(b"ab\r\ncd\ref\n\n") == [b"ab", b"cd", b"ef"]
    assert f.feed(b"0123456789abcdefXYZ") == [b"01234567", b"89abcdef"] and len(f.buf) == 3
    assert f.feed(b"\n") == [b"XYZ"] and f.cut == 2
    f.feed(b"partial")
    assert f.rest() == b"partial" and f.rest() == b""


def test_unplugging_for_a_second_costs_that_second(tmp_path):
    rec = tmp_path / "u.rec"
    with live(tmp_path / "tty", protocol="raw", record=rec) as (fake, source, pipeline):
        wait_for(lambda: source.status()["samples"] > 20, what="first samples")
        fake.unplug()
        wait_for(lambda: source.status()["state"].startswith("waiting for"), what="waiting state")
        time.sleep(1.0)
        fake.replug()
        wait_for(
            lambda: source.status()["reconnects"] == 1 and source.status()["state"] == "connected", what="reconnection"
        )
        n = pipeline.latest().samples
        wait_for(lambda: pipeline.latest().samples > n + 20, what="samples after replugging")
        assert pipeline.running and not pipeline.latest().error
    entries = recording.read_recording(rec).entries
    events = [e.payload.decode() for e in entries if e.kind == "E"]
    assert [e.split()[0] for e in events if e.startswith(("connected", "disconnected"))] == [
        "connected",
        "disconnected:",
        "connected",
    ]
    t = np.array([e.t for e in entries if e.kind == "L"])
    gap = np.max(np.diff(t))
    print(f"unplugged 1.0 s: data gap {gap:.2f} s")
    assert 1.0 <= gap < 2.0


def test_a_port_that_cannot_be_opened_is_retried_until_it_can(tmp_path):
    link = tmp_path / "tty"
    link.write_text("not a serial port")
    source = SerialSource(str(link), "raw")
    pipeline = Pipeline(source, "dcm").start()
    try:
        wait_for(lambda: "retrying" in source.status()["state"], what="a retry state")
        link.unlink()
        with FakeDevice(encoder("raw"), motion(), link):
            wait_for(lambda: source.status()["samples"] > 5, what="samples once the port is there")
        assert pipeline.running
    finally:
        pipeline.stop()


@pytest.mark.parametrize(
    "protocol, kw", [("pololu", {}), ("pololu", {"analogs": False}), ("raw", {}), ("razor", {"mode": "sensors"})]
)
def test_a_recording_replays_through_process_to_the_live_estimates(tmp_path, protocol, kw):
    rec, out = tmp_path / "s.rec", tmp_path / "est.csv"
    data = motion(omega=(0.3, -0.2, 0.5), euler0=(0.1, 0.2, 0.3))
    with live(tmp_path / "tty", data, protocol, record=rec, enc=encoder(protocol, **kw)) as (fake, source, pipeline):
        wait_for(lambda: pipeline.latest().samples > 60, what="samples")
        fake.unplug()  # a reconnection in the middle, to replay too
        wait_for(lambda: source.status()["state"].startswith("waiting for"), what="the unplug seen")
        fake.replug()
        n = pipeline.latest().samples
        wait_for(lambda: pipeline.latest().samples > n + 40, what="samples after the reconnection")
    hist = pipeline.history.snapshot()
    assert cli.main(["process", str(rec), "--filter", "dcm", "--output", str(out)]) == 0
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    n = len(hist["t"])
    assert n > 100 and len(table) >= n
    # the times as written, to the microsecond (%.6f and np.round part ways on a half microsecond)
    assert np.abs(table[:n, 0] - hist["t"][:, 0]).max() <= 0.5e-6 + 1e-9
    assert np.allclose(table[:n, 1:5], hist["q"], atol=1e-8)  # the CSV's nine decimals
    data = formats.load(rec)  # and before the CSV rounds them: the batch run is compiled, the live
    q, _ = run_filter("dcm", data)  # update the per-sample reference; they agree to 1e-9
    assert np.abs(q[:n] - hist["q"]).max() < 1e-9 and np.array_equal(data.t[:n], hist["t"][:, 0])
    assert data.meta["bad_lines"] == source.status()["bad_lines"]
    if protocol == "razor":  # no banner, no device clock: the reconnection itself marks the gap
        assert data.gap is not None and data.gap.sum() == 1


def test_dashboard_page_and_view_model_follow_the_board(tmp_path):
    truth = (-15.0, 5.0, 200.0)
    data = motion(euler0=np.radians(truth))
    with live(tmp_path / "tty", data, enc=encoder("pololu", analogs=False)) as (fake, source, pipeline):
        dash = Dashboard(pipeline, host="127.0.0.1", port=0).start()
        try:
            with urllib.request.urlopen(dash.url, timeout=10) as r:
                assert r.status == 200 and b"<html" in r.read(2000).lower()
            wait_for(
                lambda: dash.updates > 3 and np.allclose(angles(pipeline), (truth[0], truth[1], truth[2]), atol=0.5),
                what="the board on the dashboard",
            )
            vm = dash.refresh()
            assert np.allclose(dash.body.wxyz, vm.wxyz) and "serial" in vm.status_md
            assert (
                rot.quat_angle(
                    rot.quat_multiply(np.array(vm.wxyz), rot.quat_conjugate(rot.euler_to_quat(*np.radians(truth))))
                )
                < 0.01
            )
        finally:
            dash.stop()


def _cli(*args):
    return Cli(*args)


def test_live_headless_records_prints_status_and_stops_cleanly_on_ctrl_c(tmp_path):
    link, rec = tmp_path / "tty", tmp_path / "h.rec"
    with FakeDevice(encoder("pololu"), motion(euler0=np.radians((10.0, 0.0, 90.0))), link):
        with _cli("live", "--serial", str(link), "--headless", "--record", str(rec)) as proc:
            line = proc.wait_for_text("roll", timeout=60)
            assert "connected" in line and "pololu" in line
            roll = float(line.split("roll ")[1].split()[0])
            assert roll == pytest.approx(10.0, abs=0.5)
            assert proc.stop(signal.SIGINT) == 0
            err = proc.stderr
            assert "Traceback" not in err and f"recording to {rec}" in err
    text = rec.read_bytes()
    assert text.endswith(b"\n") and b" E stopped\n" in text
    assert len(recording.read_recording(rec).warnings) == 0


def test_recording_is_flushed_while_no_line_arrives(tmp_path):
    rec = tmp_path / "f.rec"
    with live(tmp_path / "tty", motion(seconds=0.5), record=rec, loop=False) as (fake, source, pipeline):
        wait_for(lambda: source.status()["samples"] >= 20, what="the samples")
        time.sleep(recording.FLUSH_INTERVAL + 0.3)  # the board is silent now
        on_disk = recording.read_recording(rec)
        assert len([e for e in on_disk.entries if e.kind == "L"]) == source.status()["lines"]
        assert source.writer is not None and not source.writer.closed


@pytest.mark.parametrize(
    "args, message",
    [
        (["live", "--serial", "auto", "--config", "nope-v9", "--headless"], "no device profile 'nope-v9'"),
        (["live", "--serial", "auto", "--protocol", "mavlink"], "invalid choice"),
        (["live", "--serial", "auto", "--baud", "7", "--no-record", "--headless"], "--baud 7"),
        (["fake-device", "--protocol", "pololu", "--source", "/no/such.csv", "--link", "x"], "no such file"),
        (["fake-device", "--protocol", "pololu", "--source", "sim", "--link", "x", "--stall", "3"], "--stall 3"),
        (["fake-device", "--protocol", "pololu", "--source", "sim", "--link", "x", "--burst", "-1"], "--burst -1"),
    ],
)
def test_live_and_fake_device_user_errors_are_one_line(args, message, tmp_path):
    r = main_in_process(*args, cwd=tmp_path)
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and message in r.stderr


def test_record_refuses_an_existing_file(tmp_path):
    rec = tmp_path / "x.rec"
    rec.write_text("keep me")
    r = main_in_process("live", "--serial", "auto", "--record", rec, "--headless")
    assert r.returncode == 1 and "exists" in r.stderr and rec.read_text() == "keep me"


def test_fake_device_from_the_simulator_or_a_clear_error(tmp_path):
    try:
        import ahrs_viz.sim  # noqa: F401
    except ImportError:
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "ahrs_viz",
                "fake-device",
                "--protocol",
                "pololu",
                "--source",
                "sim",
                "--link",
                str(tmp_path / "tty"),
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 1 and "simulator" in r.stderr and len(r.stderr.strip().splitlines()) == 1
        return
    with _cli("fake-device", "--protocol", "raw", "--source", "sim", "--link", str(tmp_path / "tty")) as proc:
        wait_for(lambda: (tmp_path / "tty").is_symlink(), timeout=60, what="the fake device's link")
        source = SerialSource(str(tmp_path / "tty"), "auto")
        pipeline = Pipeline(source, "dcm").start()
        try:
            wait_for(lambda: source.status()["samples"] > 10, what="simulated samples")
            assert source.status()["protocol"] == "raw" and source.status()["profile"] == "minimu9-v5"
        finally:
            pipeline.stop()
        assert proc.stop(signal.SIGINT) == 0


def test_devices_command_and_auto_port_preference(monkeypatch, capsys):
    class Port:
        def __init__(self, device, vid=None, description="n/a"):
            self.device, self.vid, self.pid, self.description, self.serial_number = device, vid, 1, description, None

    ports = [Port("/dev/ttyS0"), Port("/dev/ttyUSB0", 0x9999, "some USB thing"), Port("/dev/ttyACM0", 0x2341, "Uno")]
    from serial.tools import list_ports

    monkeypatch.setattr(list_ports, "comports", lambda: ports)
    assert [port_score(p) for p in ports] == [0, 1, 2]
    assert cli.main(["devices"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("* /dev/ttyACM0") and "Arduino" in out[0] and out[-1].startswith("  /dev/ttyS0")


def test_live_dashboard_command_serves_the_page_and_stops_on_ctrl_c(tmp_path):
    from test_dashboard import _free_port, _wait_for_url

    link, port = tmp_path / "tty", _free_port()
    with FakeDevice(encoder("razor"), motion(), link) as fake:
        with _cli("live", "--serial", str(link), "--no-browser", "--port", str(port), "--no-record") as proc:
            url, _ = _wait_for_url(proc)
            with urllib.request.urlopen(url, timeout=10) as r:
                assert r.status == 200
            wait_for(lambda: fake.opens >= 1, what="the port opened")
            assert proc.stop(signal.SIGINT) == 0
            assert "Traceback" not in proc.stderr


def test_razor_output_mode_commands_from_the_profile_are_sent_and_obeyed(tmp_path):
    profile = profiles.profile_from_dict(
        {**profiles.shipped_profile("razor").to_dict(), "razor": {"commands": ["#ox", "#o1"], "command_delay_s": 0.2}}
    )
    rec = tmp_path / "r.rec"
    with live(tmp_path / "tty", protocol="razor", record=rec, source_kw={"protocol": "razor", "profile": profile}) as (
        fake,
        source,
        pipeline,
    ):
        wait_for(lambda: pipeline.latest().estimate_source == "device", what="#YPR= lines first")
        wait_for(lambda: pipeline.latest().estimate_source == "filter", what="#YPRAG= lines after #ox")
        assert fake.encoder.mode == "yprag" and pipeline.latest().gyr is not None
    events = [e.payload for e in recording.read_recording(rec).entries if e.kind == "E"]
    assert b"sent #ox#o1" in events

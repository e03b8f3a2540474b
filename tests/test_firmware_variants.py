"""The firmware as it really is: every Pololu sketch output option, the Razor firmware's start-up
mode and replies; and a recording that holds every line from the first, whatever is recognised."""

from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ahrs_viz import rotation as rot
from ahrs_viz.formats import recording
from ahrs_viz.samples import GRAVITY, ImuData
from ahrs_viz.sensors import profiles
from ahrs_viz.sensors.device import Device
from ahrs_viz.sensors.protocols import recognise
from ahrs_viz.sensors.protocols.pololu import PololuEncoder
from ahrs_viz.sources.fake_device import FakeDevice
from ahrs_viz.sources.serial import SerialSource

sys.path.insert(0, str(Path(__file__).parent))
from test_live import encoder, live, motion, wait_for


def rest(n=60, euler=(0.2, -0.1, 1.0)):
    R = rot.euler_to_dcm(*euler)
    return ImuData(
        t=np.arange(n) * 0.02,
        gyr=np.tile([0.1, -0.2, 0.3], (n, 1)),
        acc=np.tile(R.T @ [0, 0, -GRAVITY], (n, 1)),
        mag=np.tile(R.T @ [20.0, 0, 40.0], (n, 1)),
        device_q=np.tile(rot.euler_to_quat(*euler), (n, 1)),
    )


@pytest.mark.parametrize("euler, analogs, dcm", list(itertools.product([True, False], repeat=3)))
def test_every_pololu_output_option_decodes_with_no_bad_line(euler, analogs, dcm):
    data = rest()
    enc = PololuEncoder(
        profiles.default_profile("pololu"),
        euler=euler,
        analogs=analogs,
        dcm=dcm,
        field_ut=float(np.linalg.norm([20.0, 0, 40.0])),
    )
    lines = enc.boot() + [ln for i in range(len(data)) for ln in enc.frame(data.t[i], data.sample(i))]
    dev = Device("pololu", profiles.default_profile("pololu"))
    results = [dev.feed(ln, 0.02 * i) for i, ln in enumerate(lines)]
    assert dev.decoder.bad == 0
    if euler or analogs or dcm:
        assert all(recognise(ln) == "pololu" for ln in lines[7:])
    samples = [r.sample for r in results if r.sample is not None]
    if analogs:  # gyro and accelerometer every loop; the magnetometer only where the sketch read it
        got = ImuData.from_samples([x for x in samples if x.gyr is not None])
        assert np.allclose(got.gyr, data.gyr[0], atol=np.radians(0.07))
        assert np.linalg.norm(got.acc, axis=1) == pytest.approx(GRAVITY, abs=0.1)  # 250 counts per g, z offset too
        read = np.all(np.isfinite(got.mag), axis=1)
        assert 0 < read.sum() <= len(got) // 5
    if euler or dcm:
        q = [s.device_q for s in samples if s.device_q is not None]
        assert q and max(
            rot.quat_angle(rot.quat_multiply(x, rot.quat_conjugate(data.device_q[0]))) for x in q
        ) < np.radians(1.0)
    if not (euler or analogs or dcm):  # '!' alone: a loop with nothing printed
        assert samples == [] and sum(dev.decoder.notes.values()) >= len(data)


def test_pololu_lines_as_the_sketch_prints_them():
    dev = Device("pololu", profiles.default_profile("pololu"))
    lines = [
        b"!,AN:12,-3,5,4,-2,-250,0.00,0.00,0.00",
        b"!,DCM:1.00,0.00,0.00,0.00,1.00,0.00,0.00,0.00,1.00",
        b"!",
        (
            b"!ANG:1.25,-0.50,90.00,AN:12,-3,5,4,-2,-250,0.21,-0.10,0.43,DCM:0.00,-1.00,0.02,"
            b"1.00,0.00,0.01,-0.01,0.02,1.00"
        ),
    ]
    assert [dev.feed(ln, 0.02 * i).bad for i, ln in enumerate(lines)] == [None] * 4


def test_razor_replies_are_not_bad_lines_and_the_shipped_profile_asks_for_sensors():
    dev = Device("razor", profiles.shipped_profile("razor"))
    for ln in (b"#SYNCH01", b"#AMG-ERR:0,3,0", b"#YPR=1.00,2.00,3.00"):
        assert dev.feed(ln, 0.0).bad is None and recognise(ln) == "razor"
    p = profiles.shipped_profile("razor")
    assert p.razor.commands == ("#osct", "#o1") and p.accelerometer.range_g == 2
    assert profiles.shipped_profile("razor-yprag").razor.commands == ("#ox", "#o1")


def test_a_razor_in_its_start_up_mode_delivers_raw_sensors_with_the_shipped_profile(tmp_path):
    profile = profiles.profile_from_dict(
        {
            **profiles.shipped_profile("razor").to_dict(),
            "razor": {**profiles.shipped_profile("razor").to_dict()["razor"], "command_delay_s": 0.2},
        }
    )
    enc = encoder("razor")  # the firmware's start-up mode: #YPR= angles only
    assert enc.mode == "ypr"
    with live(tmp_path / "tty", protocol="razor", enc=enc, source_kw={"protocol": "razor", "profile": profile}) as (
        fake,
        source,
        pipeline,
    ):
        wait_for(
            lambda: pipeline.latest().estimate_source == "filter" and pipeline.latest().mag is not None,
            what="calibrated sensor frames after #osct#o1",
        )
        assert fake.encoder.mode == "sensors" and source.status()["bad_lines"] == 0


class ChattyBoot(PololuEncoder):
    """A board that prints 3,000 lines of its own before the sketch's banner, once ``armed`` (class
    level: the fake device restores an encoder's own state at each boot); silent before."""

    armed = False

    def boot(self):
        return [b"boot %04d" % i for i in range(3000)] + super().boot() if ChattyBoot.armed else []

    def frame(self, t_device, sample):
        return super().frame(t_device, sample) if ChattyBoot.armed else []


@pytest.fixture
def chatty():
    ChattyBoot.armed = False
    yield ChattyBoot(profiles.default_profile("pololu"), field_ut=44.7)
    ChattyBoot.armed = False


def test_every_line_is_recorded_from_the_first_whatever_is_recognised_later(tmp_path, chatty):
    rec = tmp_path / "s.rec"
    with live(tmp_path / "tty", protocol="pololu", record=rec, enc=chatty, keep_sent=True, reset_on_open=False) as (
        fake,
        source,
        pipeline,
    ):
        wait_for(lambda: source.status()["state"].startswith("connected"), what="the port")
        time.sleep(0.2)
        ChattyBoot.armed = True
        fake.boot()
        wait_for(lambda: pipeline.latest().samples > 20, what="samples")
        fake.unplug(drain=1.0)
    r = recording.read_recording(rec)
    got = [e.payload for e in r.device_lines()]
    sent = [ln for ln in bytes(fake.sent[0]).split(b"\r\n") if ln]
    assert got[:3000] == [b"boot %04d" % i for i in range(3000)]
    assert got[: len(sent)] == sent and r.header["protocol"] == "pololu"


def test_a_device_never_recognised_still_leaves_its_recording(tmp_path, chatty):
    rec = tmp_path / "s.rec"
    link = tmp_path / "tty"
    with FakeDevice(chatty, motion(), link, reset_on_open=False) as fake:
        source = SerialSource(str(link), "auto", baud=9600, record=rec).start()
        wait_for(lambda: source.status()["state"].startswith("connected"), what="the port")
        time.sleep(0.2)
        fake.inject(b"\x8f\x13 ~~~ line noise at the wrong baud rate\r\n" * 5)
        time.sleep(0.5)
        source.close()
    r = recording.read_recording(rec)
    kinds = [e.kind for e in r.entries]
    assert r.header["protocol"] == "" and kinds.count("B") >= 5
    assert any(b"no protocol recognised" in e.payload for e in r.entries if e.kind == "E")


def test_the_recording_header_names_the_profile_the_device_announced(tmp_path):
    rec = tmp_path / "s.rec"
    with live(tmp_path / "tty", protocol="raw", record=rec) as (_, _, pipeline):
        wait_for(lambda: pipeline.latest().samples > 10, what="samples")
    header = recording.read_recording(rec).header
    assert header["profile"] == "minimu9-v5" and '"name":"minimu9-v5"' in header["profile_data"]


def test_a_stalled_and_bursty_board_records_and_processes_to_the_live_estimates(tmp_path):
    rec, out = tmp_path / "s.rec", tmp_path / "est.csv"
    data = motion(omega=(0.3, -0.2, 0.5), euler0=(0.1, 0.2, 0.3))
    with live(tmp_path / "tty", data, "pololu", record=rec, rate=50.0, burst=0.016, stall=0.3, stall_every=1.0) as (
        _,
        _,
        pipeline,
    ):
        wait_for(lambda: pipeline.latest().samples > 150, timeout=20.0, what="samples")
    hist = pipeline.history.snapshot()
    t_host = np.array([e.t for e in recording.read_recording(rec).device_lines() if e.payload.startswith(b"!")])
    assert (np.diff(t_host) < 1e-4).sum() > 10  # it did deliver in bursts
    dt = np.diff(hist["t"][:, 0])
    assert dt.min() > 0.0099 and dt.max() < 0.04  # and the samples kept the board's 50 Hz spacing
    from ahrs_viz import cli

    assert cli.main(["process", str(rec), "--filter", "dcm", "--output", str(out)]) == 0
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    n = len(hist["t"])
    # the times as written, to the microsecond (%.6f and np.round part ways on a half microsecond)
    assert np.abs(table[:n, 0] - hist["t"][:, 0]).max() <= 0.5e-6 + 1e-9
    assert np.allclose(table[:n, 1:5], hist["q"], atol=1e-8)


def test_lines_held_before_recognition_stay_bounded_without_a_recording(monkeypatch):
    from ahrs_viz.sources import serial

    monkeypatch.setattr(serial, "PENDING_BYTES", 10_000)
    source = serial.SerialSource("/nonexistent/tty", "auto")  # never started: lines fed by hand
    for i in range(5000):
        source._line(b"boot noise %05d" % i, float(i))
    assert source._pending_bytes <= 10_000 + 64 and source.device is None
    source._line(b"!ANG:1.00,2.00,3.00", 5000.0)  # recognised: the newest held lines are decoded
    assert source.protocol == "pololu" and source.status()["samples"] == 1

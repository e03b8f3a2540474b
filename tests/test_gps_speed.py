"""GPS into the AHRS: a receiver's ground speed reaches the centripetal correction (live from a second
port, or from a file beside the IMU's), its course the compass; clocks are aligned by host time."""

import functools
import json
import math
import operator
import threading
import time

import numpy as np
import pytest
import serial

from ahrs_viz import cli, formats
from ahrs_viz.earth import ned_to_geodetic
from ahrs_viz.formats import gps as gpsfiles
from ahrs_viz.formats.plain_csv import write_csv
from ahrs_viz.formats.recording import RecordingWriter, read_recording
from ahrs_viz.samples import ImuData, ImuSample
from ahrs_viz.sensors import gps
from ahrs_viz.sim.simulator import Simulator
from ahrs_viz.sources import Source
from ahrs_viz.sources.gps import GpsSpeedSource
from ahrs_viz.sources.replay import ReplaySource


def sentence(body):
    return f"${body}*{functools.reduce(operator.xor, body.encode(), 0):02X}"


def rmc(t_s, speed_mps, course_deg, day="010126", where="3758.800,N,02343.800,E"):
    hh, rem = divmod(t_s, 3600.0)
    mm, ss = divmod(rem, 60.0)
    return sentence(
        f"GPRMC,{int(hh):02d}{int(mm):02d}{ss:06.3f},A,{where},{speed_mps / gps.KNOT:.2f},{course_deg:.1f},{day},,"
    )


def test_held_values_are_the_latest_fix_and_go_stale():
    tr = gps.GpsTrack(
        t=np.array([10.0, 11.0, 12.0]),
        lat_deg=np.full(3, np.nan),
        lon_deg=np.full(3, np.nan),
        alt_m=np.full(3, np.nan),
        speed_mps=np.array([5.0, np.nan, 7.0]),
        course_deg=np.array([90.0, 91.0, 92.0]),
        sentence=["RMC"] * 3,
    )
    got = tr.held("speed_mps", [9.0, 10.0, 10.9, 11.5, 12.0, 13.9, 14.1], max_age_s=2.0)
    assert np.allclose(got, [np.nan, 5.0, 5.0, 5.0, 7.0, 7.0, np.nan], equal_nan=True)


def test_an_nmea_log_beside_a_csv_gives_its_speed_and_fixes_the_turn(tmp_path, capsys):
    d = Simulator("turn", 50.0, seed=5).run(10**7, until_pass_end=True)
    csv = tmp_path / "imu.csv"
    write_csv(csv, ImuData(t=d.t, gyr=d.gyr, acc=d.acc, mag=d.mag, ref_q=d.ref_q))  # no speed column
    v = d.meta["truth"]["velocity"]
    lines = ["$GPGSV,1,1,00*79"]  # quirks: another sentence type, a bad checksum
    lat, lon, _ = ned_to_geodetic(d.meta["truth"]["position"], (37.98, 23.73, 0.0))
    for i in range(0, len(d), 10):  # 5 Hz, the position moving with the speed (as a receiver's does)
        where = f"{int(lat[i]):02d}{(lat[i] % 1) * 60:09.6f},N,{int(lon[i]):03d}{(lon[i] % 1) * 60:09.6f},E"
        lines.append(
            rmc(
                43200.0 + d.t[i],
                float(np.hypot(*v[i, :2])),
                math.degrees(math.atan2(v[i, 1], v[i, 0])) % 360,
                where=where,
            )
        )
    lines[5] = lines[5][:-2] + "00"
    nmea = tmp_path / "gps.nmea"
    nmea.write_text("\n".join(lines) + "\n")

    capsys.readouterr()
    assert cli.main(["eval", str(csv), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["total_rmse_deg"] > 20.0  # the load factor of a 30° bank
    capsys.readouterr()
    assert cli.main(["eval", str(csv), "--json", "--gps", str(nmea)]) == 0
    out = capsys.readouterr()
    assert json.loads(out.out)["total_rmse_deg"] < 1.0
    assert "aligned by first fix +0 s from the file's start" in out.err
    data = formats.load(csv)
    withgps = gps.attach_track(data, gpsfiles.read_nmea(nmea))
    assert withgps.meta["gps"]["bad_lines"] == 1 and withgps.meta["gps"]["fixes"] == len(lines) - 2
    assert np.nanmax(np.abs(withgps.speed - 50.0)) < 0.01
    late = gps.attach_track(data, gpsfiles.read_nmea(nmea), offset_s=5.0)  # first fix 5 s in: no speed before it
    assert np.all(np.isnan(late.speed[data.t < 4.9])) and np.isfinite(late.speed[data.t > 5.5]).all()
    src = ReplaySource(withgps)
    src.index = 500
    st = src.status()
    assert st["course_deg"] == pytest.approx(withgps.meta["gps_course_deg"][500]) and st["speed_mps"] > 49


class Samples(Source):
    """An IMU source on the host's clock: one sample every 10 ms."""

    kind = "serial"

    def __init__(self, n):
        self.n, self.t0, self.clock = n, time.monotonic(), time.monotonic

    def samples(self, stop):
        for i in range(self.n):
            if stop.is_set():
                return
            time.sleep(0.01)
            yield ImuSample(i * 0.01, np.zeros(3), np.array([0.0, 0.0, -9.81]))

    def status(self):
        return {"kind": "serial", "name": "imu"}


def test_live_gps_on_a_second_port_feeds_the_samples_and_is_recorded_beside_the_imu(tmp_path):
    port = serial.serial_for_url("loop://", timeout=0.05)
    for k in range(3):
        port.write((rmc(43200.0 + k, 12.0 + k, 45.0) + "\r\n").encode())
    port.write(b"$GPRMC,garbage\r\n")
    rec = tmp_path / "flight.rec"
    comp = gpsfiles.companion_path(rec)
    assert comp.name == "flight.gps.rec"
    imu = Samples(60)
    src = GpsSpeedSource(imu, "loop://", 4800, record=comp, open_port=lambda: port)
    stop = threading.Event()
    got = [s.speed for s in src.samples(stop)]
    st = src.status()
    src.close()
    assert got[-1] == pytest.approx(14.0, abs=0.01) and got.count(None) < 30  # the latest fix, once it came
    assert st["speed_mps"] == pytest.approx(14.0, abs=0.01) and st["course_deg"] == 45.0
    assert st["gps_fixes"] == 3 and st["gps_bad_lines"] == 1 and st["name"] == "imu"
    r = read_recording(comp)
    assert r.protocol == "nmea" and [e.kind for e in r.entries] == ["L", "L", "L", "B"]
    track = gpsfiles.read_gps(comp)
    assert track.clock == "host" and list(track.speed_mps) == pytest.approx([12.0, 13.0, 14.0], abs=0.01)


def test_a_recording_replays_with_the_speed_of_its_companion_gps_recording(tmp_path, capsys):
    rec, comp = tmp_path / "x.rec", tmp_path / "x.gps.rec"
    with RecordingWriter(rec, protocol="raw", clock=lambda: 0.0, t0=0.0) as w:
        for i in range(300):
            w.write_line(i * 0.01, f"$RAW,{i * 10},0,0,0.1,0,0,-9.80665,20,0,40".encode())
    with RecordingWriter(comp, protocol="nmea", clock=lambda: 0.0, t0=0.0) as w:
        w.write_line(1.0, rmc(43200.0, 20.0, 10.0).encode())  # UTC times do not matter: host times do
        w.write_line(2.0, rmc(0.0, 25.0, 10.0).encode())
    out = tmp_path / "est.csv"
    assert cli.main(["process", str(rec), "-o", str(out)]) == 0
    assert "GPS from " + str(comp) in capsys.readouterr().err
    from ahrs_viz.commands import load

    d = load(str(rec), gps=None)  # None: the companion beside it
    assert np.all(np.isnan(d.speed[:100])) and d.speed[150] == pytest.approx(20.0, abs=0.01)
    # with positions the speed is the position track's (it extrapolates the speed-up); the receiver's own is kept
    assert d.meta["gps"]["speed_from"] == "track" and d.meta["gps"]["receiver_speed"][250] == pytest.approx(
        25.0, abs=0.01
    )
    assert d.speed[200] == pytest.approx(25.0, abs=0.1) and d.speed[250] > 25.0
    assert load(str(rec), gps=False).speed is None


def test_live_with_a_gps_on_a_second_port_shows_its_speed_and_records_it_beside(tmp_path):
    """The whole command: a fake IMU board and a GPS on two pseudo-terminals, headless."""
    import os
    import subprocess
    import sys

    from ahrs_viz.sensors import profiles
    from ahrs_viz.sensors.protocols import ENCODERS
    from ahrs_viz.sources.fake_device import FakeDevice

    master, slave = os.openpty()
    gps_port = os.ttyname(slave)
    stop = threading.Event()

    def receiver():  # a GPS sending 5 fixes a second
        k = 0
        while not stop.is_set():
            os.write(master, (rmc(43200.0 + k * 0.2, 30.0, 270.0) + "\r\n").encode())
            k += 1
            time.sleep(0.2)

    t = threading.Thread(target=receiver, daemon=True)
    t.start()
    link, rec = tmp_path / "tty", tmp_path / "fly.rec"
    n = 1000
    imu = ImuData(
        t=np.arange(n) / 100,
        gyr=np.zeros((n, 3)),
        acc=np.tile([0, 0, -9.80665], (n, 1)),
        mag=np.tile([20.0, 0, 40.0], (n, 1)),
    )
    enc = ENCODERS["raw"](profiles.shipped_profile("minimu9-v5"), field_ut=44.7)
    try:
        with FakeDevice(enc, imu, link):
            out = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "ahrs_viz",
                    "live",
                    "--serial",
                    str(link),
                    "--gps",
                    gps_port,
                    "--gps-baud",
                    "9600",
                    "--headless",
                    "--duration",
                    "3",
                    "--record",
                    str(rec),
                ],
                capture_output=True,
                text=True,
                timeout=60,
            )
    finally:
        stop.set()
        t.join(2)
        os.close(master)
        os.close(slave)
    assert out.returncode == 0, out.stderr
    assert "GPS " + gps_port in out.stdout and "30.0 m/s" in out.stdout.splitlines()[-1]
    assert f"recorded to {tmp_path / 'fly.gps.rec'}" in out.stderr
    track = gpsfiles.read_gps(tmp_path / "fly.gps.rec")
    assert track.clock == "host" and len(track) >= 5 and np.nanmax(np.abs(track.speed_mps - 30.0)) < 0.01

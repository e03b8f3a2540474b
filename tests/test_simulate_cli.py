"""``ahrs-viz simulate``, the simulator source and the demo that runs on it."""

import subprocess
import threading

import numpy as np
import pytest
from cli_proc import main_in_process

from ahrs_viz import cli, formats
from ahrs_viz import rotation as rot
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.sim import maneuver_names
from ahrs_viz.sources.simulator import SimulatorSource


def run_cli(*args):
    return main_in_process(*args)  # (tests/cli_proc.py: what the program prints, without a fresh interpreter)


def test_done_when_the_loop_file_integrates_to_its_own_reference(tmp_path):
    out = tmp_path / "loop.csv"
    assert (
        cli.main(
            ["simulate", "--maneuver", "loop", "--seconds", "60", "--rate", "100", "--ideal", "--output", str(out)]
        )
        == 0
    )
    d = formats.load(out)
    assert len(d) == 6000 and d.ref_q is not None and d.temp is not None and d.mag is not None
    header = [line for line in out.read_text().splitlines()[:10] if not line.startswith("#")][0]
    assert header == "t,gx,gy,gz,ax,ay,az,mx,my,mz,qw,qx,qy,qz,temp_c,speed_mps,north_m,east_m"
    assert d.speed == pytest.approx(np.full(len(d), 50.0), abs=1e-3)  # ideal: the true speed, every sample
    # the gyro, integrated from the first reference, stays on the reference
    q = d.ref_q[0]
    worst = 0.0
    for i in range(1, len(d)):
        q = rot.quat_integrate(q, d.gyr[i], d.t[i] - d.t[i - 1])
        worst = max(worst, rot.quat_angle(rot.quat_multiply(q, rot.quat_conjugate(d.ref_q[i]))))
    assert np.rad2deg(worst) < 0.1
    # the magnetometer rotated into the earth frame by the reference is one constant field
    m = rot.quat_rotate(d.ref_q, d.mag)
    assert np.ptp(m, axis=0).max() < 1e-3
    assert np.linalg.norm(m[0]) == pytest.approx(46.5, rel=1e-6)
    pitch = np.rad2deg(rot.quat_to_euler(d.ref_q)[:, 1])
    assert pitch.max() > 89 and pitch.min() < -89  # it did loop


def test_the_seed_makes_the_file_repeatable_and_comments_say_how(tmp_path):
    a, b = tmp_path / "a.csv.gz", tmp_path / "b.csv.gz"
    for p in (a, b):
        assert cli.main(["simulate", "-m", "desk", "-s", "3", "-r", "50", "--seed", "42", "-o", str(p)]) == 0
    da, db = formats.load(a), formats.load(b)
    assert np.array_equal(da.gyr, db.gyr) and np.array_equal(da.ref_q, db.ref_q)
    first = subprocess.run(["zcat", str(a)], capture_output=True, text=True).stdout.splitlines()[0]
    assert first.startswith("# ahrs-viz simulate --maneuver desk --seconds 3 --rate 50 --seed 42")


def test_an_unseeded_run_prints_its_seed(tmp_path):
    r = run_cli("simulate", "-m", "level", "-s", "1", "-r", "10", "-o", str(tmp_path / "x.csv"))
    assert r.returncode == 0 and "seed " in r.stderr


def test_list_names_every_maneuver():
    r = run_cli("simulate", "--list")
    assert r.returncode == 0
    assert [line.split()[0] for line in r.stdout.splitlines()[: len(maneuver_names())]] == maneuver_names()
    assert "seed-table1" in r.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["--maneuver", "hover"], "unknown maneuver 'hover' (known: aileron-roll, airshow,"),
        (["--seconds", "0"], "--seconds 0: the duration must be more than 0"),
        (["--seconds", "nan"], "--seconds nan"),
        (["--seconds", "ten"], "invalid float value: 'ten'"),
        (["--rate", "0"], "--rate 0: the sample rate must be between 1 and 10000 Hz"),
        (["--rate", "1e9"], "--rate 1e+09"),
        (["--seed", "-3"], "--seed -3: must be 0 or more"),
        (["--seed", "1.5"], "invalid int value"),
        (["--profile", "nope"], "unknown sensor profile 'nope'"),
        (["--output", "/no/such/dir/x.csv"], "cannot write"),
        ([], "--output FILE.csv is required"),
    ],
)
def test_bad_simulate_arguments_are_one_clear_line(args, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    if "--output" not in args and args:
        args = args + ["--output", "x.csv"]
    assert cli.main(["simulate", *args]) != 0  # an exception would fail the test: no traceback
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], err
    assert not (tmp_path / "x.csv").exists()


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now

    def sleep(self, s):
        self.now += s


def test_the_source_is_real_time_carries_the_truth_and_loops():
    clock = FakeClock()
    src = SimulatorSource("loop", rate=20.0, ideal=True, seed=1, clock=clock, sleep=clock.sleep)
    stop = threading.Event()
    out = []
    for s in src.samples(stop):
        out.append(s)
        if len(out) == 1200:  # 60 s: more than two passes of the loop
            stop.set()
    t = np.array([s.t for s in out])
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(59.95)
    assert clock.now - 100.0 == pytest.approx(t[-1], abs=0.01)  # handed on as they fell due
    assert all(s.ref_q is not None and s.temp is not None for s in out)
    st = src.status()
    assert st["kind"] == "simulator" and st["name"] == "loop" and st["loops"] == 2
    assert st["rate_hz"] == 20.0 and st["samples"] == 1200
    assert st["duration_s"] == pytest.approx(25.1, abs=0.1) and 0 <= st["position_s"] < 25.1
    assert "ideal sensors, seed 1" in st["state"]


def test_the_source_stops_after_one_pass_without_loop():
    clock = FakeClock()
    src = SimulatorSource("aileron-roll", rate=20.0, seed=1, loop=False, clock=clock, sleep=clock.sleep)
    out = list(src.samples(threading.Event()))
    assert out[-1].t == pytest.approx(14.0, abs=0.06) and src.status()["loops"] == 1


def test_the_pipeline_publishes_the_truth_beside_the_estimate():
    src = SimulatorSource("level", rate=50.0, seed=1)
    p = Pipeline(src, "dcm")
    data = src.sim.run(100)
    for i in range(len(data)):
        p.process(data.sample(i))
    snap = p.latest()
    assert snap.ref_q is not None and snap.source["kind"] == "simulator"
    assert np.rad2deg(rot.quat_angle(rot.quat_multiply(snap.q, rot.quat_conjugate(snap.ref_q)))) < 2.0


def test_demo_runs_the_simulator_by_default_and_the_recording_on_request(monkeypatch):
    from ahrs_viz.commands import serve
    from ahrs_viz.sources.replay import ReplaySource

    served = []
    monkeypatch.setattr(serve, "serve", lambda source, args: served.append(source) or 0)
    assert cli.main(["--no-browser"]) == 0
    assert isinstance(served[-1], SimulatorSource) and served[-1].name == "airshow"
    assert cli.main(["demo", "--maneuver", "desk", "--ideal", "--seed", "3", "--no-browser"]) == 0
    assert served[-1].name == "desk" and served[-1].sim.ideal and served[-1].sim.seed == 3
    assert cli.main(["demo", "--recording", "--no-browser"]) == 0
    assert isinstance(served[-1], ReplaySource)

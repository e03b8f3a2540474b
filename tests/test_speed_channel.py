"""The speed channel: a forward speed travels from the simulator and CSV files through the sources
and the pipeline into the filters that take one, and the demo's aircraft is tracked through its
figures once the default filter has it."""

import threading

import numpy as np
import pytest

from ahrs_viz import cli, formats, fusion, metrics
from ahrs_viz.batch import run_filter
from ahrs_viz.formats.plain_csv import write_csv
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.samples import ImuData
from ahrs_viz.sim.simulator import Simulator
from ahrs_viz.sources.replay import ReplaySource
from ahrs_viz.sources.simulator import SimulatorSource


def total_deg(q, ref):
    return np.rad2deg(metrics.error_angles(q, ref)["total"])


@pytest.fixture(scope="module")
def turn():
    return Simulator("turn", 50.0, seed=4).run(10**7, until_pass_end=True)


def test_the_simulators_speed_is_a_gps_like_5_hz_signal(turn):
    d = turn
    assert d.speed is not None and d.meta["speed"] == pytest.approx(np.full(len(d), 50.0))
    changes = d.t[1:][np.diff(d.speed) != 0]
    assert np.median(np.diff(changes)) == pytest.approx(0.2)  # held between 5 Hz updates
    err = d.speed - d.meta["speed"]
    assert 0.05 < np.std(err) < 0.2  # 0.1 m/s of noise per update
    board = Simulator("desk", 50.0, seed=1).run(100)
    assert board.speed is None  # a handheld board has no GPS speed


def test_csv_keeps_the_speed_column_with_unknown_rows(tmp_path, turn):
    d = turn.slice(0, 200)
    d.speed[50:60] = np.nan
    path = tmp_path / "s.csv"
    write_csv(path, d)
    assert open(path).read().splitlines()[0].endswith(",speed_mps")
    back = formats.load(path)
    assert np.allclose(back.speed, d.speed, atol=1e-3, equal_nan=True)
    assert back.sample(55).speed is None and back.sample(0).speed == pytest.approx(d.speed[0], abs=1e-3)
    write_csv(path, ImuData(t=d.t, gyr=d.gyr, acc=d.acc))
    assert formats.load(path).speed is None


def test_the_pipeline_gives_each_samples_speed_to_the_filters_as_the_batch_does(turn):
    d = turn.slice(0, 1500)
    batch, _ = run_filter("default", d)
    p = Pipeline(ReplaySource(d), "default")
    p.set_compare(["dcm"])
    for i in range(len(d)):
        s = p.process(d.sample(i))
    assert s.speed == pytest.approx(d.speed[-1])
    assert np.abs(s.q - batch[-1]).max() < 1e-9
    dcm, _ = run_filter("dcm", d)
    assert np.abs(s.compare["dcm"] - dcm[-1]).max() < 1e-9


def test_the_simulator_source_carries_the_speed():
    ticks = iter(np.arange(0.0, 1e6, 0.05))  # a clock that runs fast: no waiting
    src = SimulatorSource("turn", 50.0, seed=2, loop=False, clock=lambda: next(ticks), sleep=lambda s: None)
    stop = threading.Event()
    speeds = []
    for s in src.samples(stop):
        speeds.append(s.speed)
        if len(speeds) == 30:
            stop.set()
    assert all(v == pytest.approx(50.0, abs=0.5) for v in speeds)
    assert src.status()["course_deg"] == pytest.approx(src.sim.maneuver.start.heading_deg % 360, abs=5)  # the compass


def test_the_demo_airshow_tracks_the_truth_with_the_speed_and_not_without():
    d = Simulator("airshow", 50.0, seed=3).run(10**7, until_pass_end=True)
    with_speed, _ = run_filter("default", d)
    without = fusion.create("default").run(d.t, d.gyr, d.acc, d.mag)
    assert total_deg(without, d.ref_q).max() > 60  # the load factor fools it in the loop and the turns
    e = total_deg(with_speed, d.ref_q)
    assert e.max() < 2.0 and np.sqrt(np.mean(e**2)) < 1.0


def test_simulate_writes_the_speed_and_process_uses_it(tmp_path):
    sim = tmp_path / "turn.csv"
    assert (
        cli.main(
            ["simulate", "--maneuver", "turn", "--seconds", "30", "--rate", "50", "--seed", "1", "--output", str(sim)]
        )
        == 0
    )
    text = sim.read_text()
    assert "speed_mps: forward speed as a GPS gives it (5 Hz" in text
    out = tmp_path / "est.csv"
    assert cli.main(["process", str(sim), "--output", str(out)]) == 0
    est = np.loadtxt(out, delimiter=",", skiprows=1)
    d = formats.load(sim)
    assert total_deg(est[:, 1:5], d.ref_q).max() < 2.0

"""Issue 10's evidence, end to end through the CLI: the simulator's known hard and soft iron (the
``iron`` sensor profile) is recovered by ``ahrs-viz calibrate mag``, and the profile it writes, given
with ``--config``, makes the heading of another flight of the same board right."""

import json
import math

import numpy as np
import pytest

from ahrs_viz import cli, formats, metrics
from ahrs_viz.pipeline import Pipeline
from ahrs_viz.sensors import calibration as cal
from ahrs_viz.sensors.profiles import load_profile
from ahrs_viz.sim import load_profile as load_sensor_profile
from ahrs_viz.sim.simulator import Simulator
from ahrs_viz.sources.replay import ReplaySource

SEED, RATE = 7, 50.0  # the same seed draws the same sensor constants whatever the maneuver


def unit_det(S):
    return S / np.cbrt(np.linalg.det(S))


def known_distortion():
    """(D, h): the raw field is D m + h, from the profile's iron and the run's drawn magnetometer errors."""
    sim = Simulator("calibration-turns", RATE, seed=SEED, profile="iron")
    mag = sim.sensors.magnetometer
    m = load_sensor_profile("iron").magnetometer
    A, h = np.array(m.soft_iron), np.array(m.hard_iron_ut)
    return mag.C @ A, mag.C @ h + mag.bias


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("evidence")
    turns, profile = folder / "turns.csv", folder / "board.yaml"
    assert (
        cli.main(
            [
                "simulate",
                "-m",
                "calibration-turns",
                "--profile",
                "iron",
                "--seed",
                str(SEED),
                "--rate",
                str(RATE),
                "-s",
                "75",
                "-o",
                str(turns),
            ]
        )
        == 0
    )
    assert cli.main(["calibrate", "mag", str(turns), "-o", str(profile)]) == 0
    return folder, turns, profile


def test_calibrate_mag_recovers_the_simulators_hard_and_soft_iron(fitted):
    _, turns, profile = fitted
    c = load_profile(str(profile)).calibration().mag
    D, h = known_distortion()
    field = float(np.linalg.norm(Simulator("calibration-turns", RATE, seed=SEED).field_ned))  # 46.5 µT
    assert np.linalg.norm(c.h - h) < 0.01 * field
    # |S D m| constant for all m: S² ∝ (D Dᵀ)⁻¹; the symmetric root is the fit's (rotation unobservable)
    w, V = np.linalg.eigh(np.linalg.inv(D @ D.T))
    truth = unit_det((V * np.sqrt(w)) @ V.T)
    assert np.linalg.norm(unit_det(c.S) - truth) / np.linalg.norm(truth) < 0.02
    data = formats.load(turns)
    err = cal.heading_errors(c.apply(data.mag), data.ref_q)
    assert math.degrees(float(np.sqrt(np.mean(err**2)))) < 1.0
    raw = cal.heading_errors(data.mag, data.ref_q)
    assert math.degrees(float(np.sqrt(np.mean(raw**2)))) > 10.0


def heading_rmse(capsys, *args):
    capsys.readouterr()
    assert cli.main(["eval", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)["heading_rmse_deg"]


def test_the_profile_given_with_config_makes_another_flights_heading_right(fitted, capsys):
    folder, _, profile = fitted
    flight = folder / "turn.csv"
    assert (
        cli.main(
            [
                "simulate",
                "-m",
                "turn",
                "--profile",
                "iron",
                "--seed",
                str(SEED),
                "--rate",
                str(RATE),
                "-s",
                "60",
                "-o",
                str(flight),
            ]
        )
        == 0
    )
    raw = heading_rmse(capsys, str(flight))
    calibrated = heading_rmse(capsys, str(flight), "--config", str(profile))
    assert raw > 4.0 and calibrated < 1.0
    # process writes the calibrated estimates; replay feeds the pipeline the same calibrated samples
    out = folder / "est.csv"
    assert cli.main(["process", str(flight), "--config", str(profile), "-o", str(out)]) == 0
    est = np.loadtxt(out, delimiter=",", skiprows=1)
    data = formats.load(flight, config=load_profile(str(profile)))
    assert data.meta["calibration"] == ["mag ellipsoid"]
    e = metrics.error_angles(est[:, 1:5], data.ref_q)
    assert math.degrees(float(np.sqrt(np.mean(e["heading"] ** 2)))) < 1.0
    p = Pipeline(ReplaySource(data), "default")
    n = len(data) // 3  # (20 s, sample by sample in Python: process is causal, its row n-1 is the same instant)
    for i in range(n):
        s = p.process(data.sample(i))
    assert np.abs(s.q - est[n - 1, 1:5]).max() < 1e-6
    assert p.source.status()["calibration"] == "mag ellipsoid"

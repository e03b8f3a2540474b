"""Every registered filter on every shipped maneuver: it converges, and no figure breaks it.

Each maneuver is flown once with the seed's Table 1 sensors, then the vehicle rests (level flight
or the board still) for REST_S; the error over the last TAIL_S must be back under a bound. Where a
filter should not be fooled at all (no sustained acceleration), the bound holds for the whole run.
The bounds were measured with the dcm filter (its figures in the comments; seeds 1-3 at 50 Hz
agree within 0.5°) and set about twice that: a filter that converges meets them, one that is broken or diverges does
not. The seed's DCM has no centripetal compensation, so in turns and loops it is fooled by the
load factor (errors of tens of degrees); only its recovery is bounded there.
"""

import dataclasses
import json

import numpy as np
import pytest

from ahrs_viz import fusion, metrics
from ahrs_viz.sim import load_maneuver, maneuver_names
from ahrs_viz.sim.simulator import Simulator

RATE = 25.0
# 45 s: the default (decoupled) filter corrects heading with a ~9 s time constant (VQF's tau_mag), so
# after the airshow's 30° heading error it needs ~35 s to get under 2°; dcm (Kp_YAW 1.2) needs ~5 s.
REST_S = 45.0
TAIL_S = 10.0
SEED = 3
# maneuver: (bound on the whole run or None, bound on the last TAIL_S), degrees of total error
BOUNDS = {
    "level": (2.5, 2.5),  # dcm: 1.1 over the run
    "climb-descent": (4.0, 2.5),  # dcm: 2.1, 1.0
    "aileron-roll": (12.0, 2.5),  # dcm: 6.1, 1.0
    "desk": (3.0, 2.5),  # dcm: 1.3, 0.8
    "turn": (None, 2.5),  # dcm: 66 during the turn, 1.0 after
    "loop": (None, 3.5),  # dcm: 180 in the loop, 1.7 after
    "figure-eight": (None, 3.5),  # dcm: 180, 1.7
    "airshow": (None, 4.0),  # dcm: 180, 1.9
    "calibration-turns": (3.0, 2.5),  # dcm: 1.2, 0.3
    "six-positions": (3.5, 2.5),  # dcm: 1.5, 0.6
}

# Whole-run bounds for filters that the climb's and the roll's accelerations fool for longer than the
# dcm, measured (seed 3): tilt_compass (no gyroscope: every acceleration is an error) 12.8°
# aileron-roll, 17.0° climb-descent; madgwick (β = 0.1 rad/s caps its correction rate) 8.9° and
# mahony 4.1° climb-descent. About twice those, as above.
# The board turned by hand through every pose fools madgwick (5.0° calibration-turns, 5.6°
# six-positions) and mahony (2.8°, 3.7°) for a while too.
WHOLE_RUN_OVERRIDES = {
    ("tilt_compass", "aileron-roll"): 25.0,
    ("tilt_compass", "climb-descent"): 35.0,
    ("madgwick", "climb-descent"): 18.0,
    ("mahony", "climb-descent"): 8.0,
    ("madgwick", "calibration-turns"): 10.0,
    ("mahony", "calibration-turns"): 6.0,
    ("madgwick", "six-positions"): 12.0,
    ("mahony", "six-positions"): 8.0,
}


def test_every_shipped_maneuver_has_bounds():
    assert set(BOUNDS) == set(maneuver_names()) - {"static"}


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """Each maneuver once, then a rest: flown once and shared by all filters."""
    folder = tmp_path_factory.mktemp("maneuvers")
    out = {}
    for name in BOUNDS:
        m = load_maneuver(name)
        rest = "level" if m.vehicle.kind == "aircraft" else "still"
        path = folder / f"{name}-then-rest.yaml"
        start = {k: v for k, v in dataclasses.asdict(m.start).items() if v is not None}
        path.write_text(
            f"vehicle: {m.vehicle.kind}\nstart: {json.dumps(start)}\n"
            f"segments:\n  - include: {name}\n  - {rest}: {{duration_s: {REST_S}}}\n"
        )
        out[name] = Simulator(str(path), RATE, seed=SEED).run(10**7, until_pass_end=True)
    return out


@pytest.mark.parametrize("filter_name", sorted(fusion.FILTERS))
@pytest.mark.parametrize("maneuver", sorted(BOUNDS))
def test_filters_converge_on_every_maneuver(flights, maneuver, filter_name):
    d = flights[maneuver]
    q = fusion.create(filter_name).run(d.t, d.gyr, d.acc, d.mag)
    assert np.all(np.isfinite(q))
    err = np.rad2deg(metrics.error_angles(q, d.ref_q)["total"])
    whole, tail = BOUNDS[maneuver]
    whole = WHOLE_RUN_OVERRIDES.get((filter_name, maneuver), whole)
    last = err[d.t > d.t[-1] - TAIL_S]
    print(f"{filter_name} {maneuver}: max {err.max():.2f}°, last {TAIL_S:g} s max {last.max():.2f}°")
    assert last.max() < tail
    if whole is not None:
        assert err.max() < whole

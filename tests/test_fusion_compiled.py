"""Every filter's compiled paths against the plain-Python run of the same kernel source.

``run`` executes the compiled batch loop, ``update`` the compiled one-sample step; with
``plain = True`` the filter runs its kernel's source as plain Python, sample by sample: the
reference. They must agree to 1e-9 on real data (BROAD slices, 9- and 6-axis), on synthetic data
that visits every input rule (NaN, inf, zero vectors, gaps, time going back, a start from
reset(q0)), in chunks and sample by sample, and leave the same state and flags behind.
"""

import numpy as np
import pytest
from conftest import broad_trial
from test_fusion_decoupled import scenario

from ahrs_viz import formats, fusion, jit
from ahrs_viz import rotation as rot
from ahrs_viz.fusion.base import Filter
from ahrs_viz.fusion.compiled import kernels as compiled_kernels
from ahrs_viz.fusion.compiled import plain_kernels

RULES = jit.kernel_module("ahrs_viz.fusion.rules", plain=True)
COMPILED = ["quaternion", "tilt_compass", "mahony", "madgwick", "dcm", "ekf", "decoupled"]
TOL = 1e-9


def kernel_modules(name):
    return compiled_kernels(name), plain_kernels(name)


def reference(name, t, gyr, acc, mag=None, q0=None, **params):
    """The per-sample loop: Filter.run calls update (the plain Python step) for every sample."""
    f = fusion.create(name, **params)
    f.plain = True  # a kernel filter's source run as plain Python
    if q0 is not None:
        f.reset(q0)
    return f, Filter.run(f, t, gyr, acc, mag)


def compiled(name, t, gyr, acc, mag=None, q0=None, **params):
    f = fusion.create(name, **params)
    if q0 is not None:
        f.reset(q0)
    return f, f.run(t, gyr, acc, mag)


def assert_same_state(a, b):
    sa, sb = a.state(), b.state()
    assert sa["flags"] == sb["flags"]
    assert set(sa) == set(sb)
    for k in sa:
        if k == "flags":
            continue
        va, vb = np.asarray(sa[k], dtype=float), np.asarray(sb[k], dtype=float)
        assert np.allclose(va, vb, rtol=0, atol=TOL, equal_nan=True), k
    assert a.t_prev == b.t_prev and a.initialised == b.initialised


def hard(seed=0):
    """The decoupled filter's every-branch scenario, plus what the other filters branch on: a
    2.5 g shake (dcm weight 0, ekf gate), a zero accelerometer, an inf timestamp, a long gap."""
    t, gyr, acc, mag = scenario(seed)
    acc[1500:1530] *= 2.5
    acc[1800] = 0.0
    mag[1850] = np.inf
    t = t.copy()
    t[2500] = np.inf
    t[2600:] += 0.5  # over max_dt
    return t, gyr, acc, mag


@pytest.fixture(scope="module")
def broad_slices():
    out = {}
    for prefix, start in (("07", 21.5), ("31", 25.0)):
        d = formats.load(broad_trial(prefix))
        i = int(start * d.sample_rate)
        out[prefix] = d.slice(i, i + int(10 * d.sample_rate))
    return out


@pytest.mark.parametrize("name", COMPILED)
@pytest.mark.parametrize("case", ["07", "31", "07 6-axis"])
def test_compiled_run_equals_the_reference_on_broad(broad_slices, name, case):
    d = broad_slices[case[:2]]
    mag = None if "6-axis" in case else d.mag
    ref, expected = reference(name, d.t, d.gyr, d.acc, mag)
    fast, got = compiled(name, d.t, d.gyr, d.acc, mag)
    assert np.abs(got - expected).max() < TOL
    assert_same_state(fast, ref)


@pytest.mark.parametrize("name", COMPILED)
@pytest.mark.parametrize("six_axis", [False, True])
def test_compiled_run_equals_the_reference_through_every_input_rule(name, six_axis):
    t, gyr, acc, mag = hard()
    mag = None if six_axis else mag
    ref, expected = reference(name, t, gyr, acc, mag)
    fast, got = compiled(name, t, gyr, acc, mag)
    assert np.all(np.isfinite(got))
    assert np.abs(got - expected).max() < TOL
    assert_same_state(fast, ref)


@pytest.mark.parametrize("name", COMPILED)
def test_chunks_and_single_samples_continue_where_the_kernel_stopped(name):
    # run in uneven chunks, with single updates in between: the state handed back and forth
    t, gyr, acc, mag = hard(seed=3)
    q0 = rot.euler_to_quat(0.4, -0.2, 1.0)
    ref, expected = reference(name, t, gyr, acc, mag, q0=q0)
    f = fusion.create(name)
    f.reset(q0)
    parts = []
    for a, b in ((0, 1), (1, 777), (777, 778), (778, 1501), (1501, 2999), (2999, 3000), (3000, len(t))):
        if b - a == 1:
            parts.append(f.update(t[a], gyr[a], acc[a], mag[a])[None])
        else:
            parts.append(f.run(t[a:b], gyr[a:b], acc[a:b], mag[a:b]))
    assert np.abs(np.concatenate(parts) - expected).max() < TOL
    assert_same_state(f, ref)


@pytest.mark.parametrize("name", COMPILED)
def test_the_flags_after_a_run_are_those_of_its_last_sample(name):
    t, gyr, acc, mag = hard()
    lasts = (500, 703, 1250, 1515, 1800, 2000, 2500, 2600)  # NaN gyro, NaN acc, NaN mag, shake, ...
    ref, want = fusion.create(name), {}
    for i in range(max(lasts) + 1):  # one reference pass (what reference() on each prefix does), flags noted
        ref.update(t[i], gyr[i], acc[i], mag[i])
        if i in lasts:
            want[i] = ref.flags.as_dict()
    for last in lasts:
        fast, _ = compiled(name, t[: last + 1], gyr[: last + 1], acc[: last + 1], mag[: last + 1])
        assert fast.flags.as_dict() == want[last], last


def test_ekf_gate_timeouts_and_reasons_match():
    # short timeouts, so the scenario's shake and magnet run into them
    t, gyr, acc, mag = hard()
    kw = dict(acc_timeout=0.05, mag_timeout=0.3, gate_mag=1.0)
    ref, expected = reference("ekf", t, gyr, acc, mag, **kw)
    fast, got = compiled("ekf", t, gyr, acc, mag, **kw)
    assert np.abs(got - expected).max() < TOL
    reasons = set()
    f = fusion.create("ekf", **kw)
    for i in range(len(t)):
        f.update(t[i], gyr[i], acc[i], mag[i])
        reasons.add(f.flags.reason)
    assert {
        "accelerometer taken again after the gate timeout",
        "magnetometer heading reset to a changed field",
    } <= reasons


def test_dcm_speed_array_with_gaps_in_it():
    t, gyr, acc, mag = hard()
    speed = np.full(len(t), 15.0)
    speed[100:200] = np.nan  # no speed known there: none applied
    speed[2000:] = 0.0
    speed[3500:] = 25.0
    ref = fusion.create("dcm")
    expected = np.empty((len(t), 4))
    for i in range(len(t)):
        ref.set_speed(speed[i])
        expected[i] = ref.update(t[i], gyr[i], acc[i], mag[i])
    fast = fusion.create("dcm")
    got = fast.run(t, gyr, acc, mag, speed=speed)
    assert np.abs(got - expected).max() < TOL
    assert_same_state(fast, ref)
    held = fusion.create("dcm")
    held.set_speed(12.0)
    ref = fusion.create("dcm")
    ref.set_speed(12.0)
    assert np.abs(held.run(t, gyr, acc, mag) - Filter.run(ref, t, gyr, acc, mag)).max() < TOL


@pytest.mark.parametrize("name", COMPILED)
def test_a_filter_without_a_usable_sample_waits_in_batch_too(name):
    t, gyr, acc, mag = hard()
    acc[:50] = np.nan  # nothing to start from for half a second
    ref, expected = reference(name, t[:300], gyr[:300], acc[:300], mag[:300])
    fast, got = compiled(name, t[:300], gyr[:300], acc[:300], mag[:300])
    assert np.array_equal(got[:50], np.tile(rot.IDENTITY, (50, 1)))
    assert np.abs(got - expected).max() < TOL
    assert_same_state(fast, ref)


def test_the_kernel_source_runs_as_plain_python_too():
    t, gyr, acc, mag = hard()
    t, gyr, acc, mag = t[:400], gyr[:400], acc[:400], mag[:400]
    for name in COMPILED:
        f = fusion.create(name)
        compiled_module, plain = kernel_modules(f.kernel_module)
        assert plain is not compiled_module and not plain.COMPILED
        f.update(t[0], gyr[0], acc[0], mag[0])
        g = fusion.create(name)
        g.update(t[0], gyr[0], acc[0], mag[0])
        outs = []
        for K, filt in ((compiled_module, f), (plain, g)):
            S = filt.S
            out = np.empty((len(t), 4))
            info = np.zeros(RULES.N_INFO)
            info[RULES.I_T_PREV] = filt.t_prev
            j, code = getattr(K, "run_" + name)(
                S, filt._P, t, gyr, acc, mag, np.zeros(1), True, True, False, 0.2, 1, out, info
            )
            assert (j, code) == (len(t), RULES.DONE)
            outs.append(out[1:])
        assert np.abs(outs[0] - outs[1]).max() < 1e-12, name


def test_kernel_rotation_helpers_follow_rotation_py():
    # the helpers' source (compiled, they are called from kernels only; the filters' tests hold the
    # compiled kernels to this same source)
    quat = jit.kernel_module("ahrs_viz.fusion.quat", plain=True)
    rng = np.random.default_rng(11)
    for k in range(200):
        q = rot.quat_normalize(rng.normal(size=4))
        if k < 8:  # each of Shepperd's four branches, both signs
            q = rot.quat_normalize(np.eye(4)[k % 4] * (1 if k < 4 else -1) + 0.01 * rng.normal(size=4))
        v = rng.normal(size=3)
        R = rot.quat_to_dcm(q)
        assert np.allclose(quat.dcm_to_quat(R.reshape(9), 0), rot.dcm_to_quat(R), atol=1e-14)
        assert np.allclose(quat.to_earth(*q, *v), rot.q_to_earth(q, v), atol=1e-14)
        assert np.allclose(quat.down_in_body(*q), rot.q_down_in_body(q), atol=1e-15)
        r = rng.normal(size=3) * (1e-9 if k % 2 else 1.0)  # both branches of the exponential map
        assert np.allclose(quat.qexp(*r), rot.q_exp(*r), atol=1e-15)
        e = rng.uniform(-3, 3, 3)
        assert np.allclose(quat.from_euler(*e), rot.q_from_euler(*e), atol=1e-15)
        p = rot.quat_normalize(rng.normal(size=4))
        assert np.allclose(quat.qmul(*p, *q), rot.quat_multiply(p, q), atol=1e-14)
        assert np.allclose(quat.qrot(*q, *v), rot.quat_rotate(q, v), atol=1e-12)
        a = rng.uniform(-20, 20)
        assert quat.wrap(a) == pytest.approx(float(rot.wrap_angle(a)), abs=1e-12)
        assert quat.tilt_compensated_heading(*v, e[0], e[1]) == pytest.approx(
            rot.heading_from_mag(v, e[0], e[1]), abs=1e-12
        )


@pytest.mark.parametrize("name", COMPILED)
def test_every_kernel_parameter_is_the_params_field_of_its_name(name):
    # a slider or a --param reaches the kernel: each Params field the kernel has, set to a value
    # of its own, arrives in the parameter record under its name (degrees as radians)
    f = fusion.create(name)
    if f._P.dtype.names is None:
        pytest.skip("this filter's parameters are not named records yet")
    fields = {d["name"]: d for d in fusion.describe_params(f.Params)}
    overrides = {}
    for k, n in enumerate(f._P.dtype.names):
        if n in fields:
            d = fields[n]
            lo, hi = d["range"]
            if isinstance(d["default"], bool):
                overrides[n] = not d["default"]
            else:
                overrides[n] = lo + (hi - lo) * (k + 1) / 40 if lo is not None else d["default"] + k + 1
    g = fusion.create(name, **overrides)
    for n, v in overrides.items():
        want = np.radians(float(v)) if fields[n]["unit"].startswith(("°", "deg")) else float(v)
        assert g._P[0][n] == want, n
    assert set(f._P.dtype.names) - set(fields) == set(f.derived_params)


def test_a_kernel_parameter_without_a_params_field_is_refused():
    class Broken(fusion.MadgwickFilter):
        params_dtype = "MAHONY_PARAMS"  # kp, ki, ...: no such MadgwickParams fields

    with pytest.raises(TypeError, match="'kp' is not set"):
        Broken()


@pytest.mark.parametrize("name", COMPILED)
def test_a_deep_copy_continues_as_the_original_and_shares_no_state(name):
    # the replay clones a filter mid-file (copy.deepcopy) and runs the clone on
    import copy

    t, gyr, acc, mag = hard(seed=5)
    f = fusion.create(name)
    f.run(t[:1000], gyr[:1000], acc[:1000], mag[:1000])
    g = copy.deepcopy(f)
    rest = slice(1000, len(t))
    want = f.run(t[rest], gyr[rest], acc[rest], mag[rest])
    assert not np.array_equal(g.quaternion, f.quaternion)  # the original's run did not move the copy
    got = np.array([g.update(t[i], gyr[i], acc[i], mag[i]) for i in range(1000, len(t))])
    assert np.abs(got - want).max() < TOL
    assert_same_state(g, f)

"""The seed's position Kalman filter (chapter 7), the simulated receiver and ``ahrs-viz track``."""

from __future__ import annotations

import numpy as np
import pytest
from cli_proc import main_in_process

from ahrs_viz import earth
from ahrs_viz.estimator import Estimator, without_speed_dot
from ahrs_viz.fusion import track as trk
from ahrs_viz.sensors.gps import decode_lines
from ahrs_viz.sim import gps as simgps


def test_seed_filter_reproduces_the_printed_matlab_step_by_step():
    # The thesis' listing evaluated by hand: A with dt, H = [I 0 0], Q = eye(6), R = 1000 eye(2),
    # x_est = zeros(6,1), p_est = zeros(6,6), then per call:
    # x_prd = A x_est; p_prd = A p_est A' + Q; S = H p_prd' H' + R; B = H p_prd';
    # klm_gain = (S \ B)'; x_est = x_prd + klm_gain (z - H x_prd); p_est = p_prd - klm_gain H p_prd.
    dt = 1.0
    A = np.eye(6)
    A[0, 2] = A[1, 3] = A[2, 4] = A[3, 5] = dt
    H = np.zeros((2, 6))
    H[0, 0] = H[1, 1] = 1.0
    Q, R = np.eye(6), 1000.0 * np.eye(2)
    x_est, p_est = np.zeros(6), np.zeros((6, 6))
    rng = np.random.default_rng(7)
    zs = np.column_stack([np.arange(20) * 3.0, 100.0 - np.arange(20) * 1.5]) + rng.normal(0, 10, (20, 2))
    f = trk.SeedKalman()
    for z in zs:
        x_prd = A @ x_est
        p_prd = A @ p_est @ A.T + Q
        S = H @ p_prd.T @ H.T + R
        B = H @ p_prd.T
        klm_gain = np.linalg.solve(S, B).T
        x_est = x_prd + klm_gain @ (z - H @ x_prd)
        p_est = p_prd - klm_gain @ H @ p_prd
        y = f.step(z, dt)
        np.testing.assert_allclose(y, H @ x_est, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f.p_est, p_est, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(f.gain, klm_gain, rtol=1e-12, atol=1e-12)
    # The per-axis filter with the seed's model is the same filter ([x, vx, ax] and [y, vy, ay] blocks).
    run = trk.run_filter(np.arange(20) * dt, np.column_stack([zs, np.full(20, np.nan)]), trk.TrackModel("seed"))
    np.testing.assert_allclose(run.x_post[-1, 0], x_est[[0, 2, 4]], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(run.x_post[-1, 1], x_est[[1, 3, 5]], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(run.P_post[-1, 0], p_est[np.ix_([0, 2, 4], [0, 2, 4])], rtol=1e-10, atol=1e-10)


def test_the_seed_A_leaves_out_half_a_dt_squared_and_the_default_does_not():
    seed, ca = trk.TrackModel("seed").transition(2.0), trk.TrackModel().transition(2.0)
    assert seed[0, 2] == 0.0 and ca[0, 2] == pytest.approx(2.0)  # ½·a·dt² with dt = 2
    # Q of white jerk composes over a split interval (so predicting over a gap in pieces is the same).
    m = trk.TrackModel(jerk=2.0)
    whole = m.noise(1.5)
    a, b = m.transition(1.0), m.noise(0.5)
    np.testing.assert_allclose(whole, m.transition(0.5) @ m.noise(1.0) @ m.transition(0.5).T + b, rtol=1e-12)
    assert a.shape == (3, 3)


def _ramp(t, v=(12.0, -5.0), a=(0.4, 0.2)):
    t = np.asarray(t, dtype=float)
    n = v[0] * t + 0.5 * a[0] * t * t
    e = v[1] * t + 0.5 * a[1] * t * t
    return np.column_stack([n, e, np.full(len(t), np.nan)])


def test_irregular_and_dropped_fixes_predict_over_the_real_dt():
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.1, 0.4, 300))  # irregular fix times
    keep = np.ones(len(t), dtype=bool)
    keep[100:106] = False  # six fixes dropped (1.6 s, within the 2 s a causal track predicts ahead)
    model = trk.TrackModel(accuracy_m=0.05, jerk=0.05, velocity_m_s=None)
    tr = trk.track(t[keep], _ramp(t[keep]), t, model)  # causal, at every time including the dropped ones
    truth = _ramp(t)
    late = t > 20
    np.testing.assert_allclose(tr.pos[late, :2], truth[late, :2], atol=0.3)
    vel_true = np.column_stack([12.0 + 0.4 * t, -5.0 + 0.2 * t])
    np.testing.assert_allclose(tr.vel[late, :2], vel_true[late], atol=0.1)
    gap = ~keep
    assert np.all(np.isfinite(tr.pos[gap, 0]))  # predicted across the gap, not left empty
    assert np.all(np.isnan(tr.pos[:, 2]))  # no altitude given: no down axis
    # Fixes handed over unsorted and twice (RMC and GGA of the same instant) give the same track.
    order = rng.permutation(np.flatnonzero(keep))
    twice = np.concatenate([order, order])
    tr2 = trk.track(t[twice], _ramp(t[twice]), t, model)
    np.testing.assert_allclose(tr2.pos[:, :2], tr.pos[:, :2], rtol=1e-9, atol=1e-9)
    # Long after the last fix the causal track says nothing rather than extrapolate.
    far = trk.track(t[keep], _ramp(t[keep]), [t[-1] + 10.0], model)
    assert np.all(np.isnan(far.pos))


def test_a_still_receivers_smoothed_track_stays_within_the_fix_noise_over_root_n():
    rng = np.random.default_rng(5)
    sigma, n = 10.0, 600  # the seed's 10 m, two minutes at 5 Hz
    t = np.arange(n) * 0.2
    fixes = np.column_stack([rng.normal(0, sigma, (n, 2)), np.full(n, np.nan)])
    still = trk.TrackModel(accuracy_m=sigma, jerk=1e-4, velocity_m_s=None)  # a receiver known to be near still
    tr = trk.track(t, fixes, t, still, smoothed=True)
    err = np.hypot(tr.pos[:, 0], tr.pos[:, 1]) / np.sqrt(2)  # per axis
    # A least-squares quadratic over n fixes: per-axis error at most 3σ/√n (at the ends), σ·1.5/√n mid-way.
    assert np.sqrt(np.mean(err**2)) <= 3 * sigma / np.sqrt(n)
    assert np.abs(fixes[:, 0]).mean() > 5 * np.sqrt(np.mean(err**2))  # and it is far better than the raw fixes
    # The causal filter's covariance shrinks as fixes arrive.
    run = trk.run_filter(t, fixes, still)
    p = run.P_post[:, 0, 0, 0]
    assert p[10] < p[1] and p[-1] < p[10]


def test_a_long_file_is_evaluated_in_chunks_to_the_same_track(monkeypatch):
    rng = np.random.default_rng(4)
    t = np.arange(0, 60, 0.2)
    fixes = np.column_stack([3 * t, t, -t]) + rng.normal(0, 5, (len(t), 3))
    times = np.arange(0, 60, 0.01)
    whole = [trk.track(t, fixes, times, smoothed=s) for s in (False, True)]
    monkeypatch.setattr(trk, "CHUNK", 777)
    for s, ref in zip((False, True), whole, strict=True):
        part = trk.track(t, fixes, times, smoothed=s)
        np.testing.assert_array_equal(part.pos, ref.pos)
        np.testing.assert_array_equal(part.speed_dot, ref.speed_dot)


def test_the_live_filter_fed_sentence_by_sentence_gives_the_offline_causal_speed():
    from ahrs_viz.batch import attach_gps
    from ahrs_viz.sensors.gps import NmeaDecoder
    from ahrs_viz.sim.simulator import Simulator

    sim = Simulator("loop", 50, seed=3)
    d = sim.run(1500)
    lines = simgps.receiver_lines(
        d.t,
        simgps.geographic_ne(d.meta["truth"]["position"], "geographic", 0.0),
        d.meta["truth"]["position"][:, 2],
        simgps.geographic_ne(d.meta["truth"]["velocity"], "geographic", 0.0),
        np.random.default_rng(1),
    )
    gps = decode_lines(lines)
    t0 = gps.t[0]
    gps.t = np.round(gps.t - t0, 6)  # UTC seconds: on the samples' clock to the microsecond
    offline = attach_gps(d, gps)
    dec, live = NmeaDecoder(), trk.LiveTrack()
    fixes = [f for f in (dec.feed(line) for line in lines) if f is not None]
    speed, dot = np.full(len(d), np.nan), np.full(len(d), np.nan)
    j = 0
    for i, t in enumerate(d.t):
        while j < len(fixes) and round(fixes[j].t - t0, 6) <= t + 1e-6:
            f = fixes[j]
            live.feed(round(f.t - t0, 6), f.lat_deg, f.lon_deg, f.alt_m, f.speed_mps, f.course_deg, f.utc)
            j += 1
        v, a = live.at(t)
        speed[i], dot[i] = (np.nan, np.nan) if v is None else (v, a)
    assert live.fixes == len(fixes) // 2  # RMC and GGA of one instant are one fix
    ok = np.isfinite(offline.speed)
    assert np.isfinite(speed[ok]).all()
    np.testing.assert_allclose(speed[ok], offline.speed[ok], atol=0.05)  # the grid's interpolation
    np.testing.assert_allclose(dot[ok], offline.speed_dot[ok], atol=0.3)
    assert live.at(d.t[-1] + 10.0) == (None, None)  # a stale track gives no speed


def test_local_plane_round_trip_and_the_simulated_receiver_decodes_clean():
    ned = np.array([[0.0, 0.0, 0.0], [1234.5, -678.9, -300.0], [-50.0, 2500.0, 10.0]])
    lat, lon, alt = earth.ned_to_geodetic(ned, (37.98, 23.73, 0.0))
    back, _ = earth.local_ned(lat, lon, alt, (37.98, 23.73, 0.0))
    np.testing.assert_allclose(back, ned, atol=1e-6)
    t = np.arange(0, 10, 0.01)
    pos = np.column_stack([50.0 * t, np.zeros_like(t)])
    vel = np.column_stack([np.full_like(t, 50.0), np.zeros_like(t)])
    lines = simgps.receiver_lines(t, pos, -300.0 + 0 * t, vel, np.random.default_rng(0), noise_m=0.0)
    track = decode_lines(lines)
    assert track.counters["bad"] == 0 and len(lines) == 2 * 50  # RMC + GGA at 5 Hz
    ok = np.isfinite(track.lat_deg)
    got, _ = earth.local_ned(track.lat_deg[ok], track.lon_deg[ok], track.alt_m[ok], (37.98, 23.73, 0.0))
    np.testing.assert_allclose(got[:, 0][::2], pos[::20, 0], atol=0.01)  # 6 decimals of a minute: ~2 mm
    assert np.nanmax(np.abs(track.speed_mps - 50.0)) < 0.5


def test_speed_dot_comes_off_the_accelerometers_x_for_speed_filters_only():
    from ahrs_viz import fusion
    from ahrs_viz.samples import ImuData

    n = 200
    rng = np.random.default_rng(2)
    acc = np.tile([2.0, 0.0, -9.80665], (n, 1)) + rng.normal(0, 0.01, (n, 3))  # speeding up at 2 m/s² along x
    data = ImuData(
        t=np.arange(n) * 0.01,
        gyr=np.zeros((n, 3)),
        acc=acc,
        mag=np.tile([20.0, 0, 40.0], (n, 1)),
        speed=np.full(n, 30.0),
        speed_dot=np.full(n, 2.0),
    )
    np.testing.assert_allclose(without_speed_dot(acc, data.speed_dot)[:, 0], acc[:, 0] - 2.0)
    with_dot, _ = Estimator(fusion.create("dcm")).run(data)
    by_hand = fusion.create("dcm").run(
        data.t, data.gyr, without_speed_dot(acc, data.speed_dot), data.mag, speed=data.speed
    )
    np.testing.assert_allclose(with_dot, by_hand)
    plain, _ = Estimator(fusion.create("madgwick")).run(data)
    np.testing.assert_allclose(plain, fusion.create("madgwick").run(data.t, data.gyr, acc, data.mag))


def _columns(path) -> dict:
    rows = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    table = np.array([[float(x) for x in ln.split(",")] for ln in rows[1:]])
    return {name: table[:, k] for k, name in enumerate(rows[0].split(","))}


def test_track_command_on_the_simulated_airshow_meets_the_issue(tmp_path):
    csv, nmea, out = tmp_path / "air.csv", tmp_path / "air.nmea", tmp_path / "track.csv"
    r = main_in_process(
        "simulate",
        "-m",
        "airshow",
        "-s",
        "133",
        "--rate",
        "50",
        "--seed",
        "3",
        "-o",
        csv,
        "--gps-output",
        nmea,
    )
    assert r.returncode == 0, r.stderr
    r = main_in_process("track", csv, "--gps", nmea, "-o", out, "--origin", "37.98,23.73")
    assert r.returncode == 0, r.stderr
    assert "position error" in r.stderr
    header = next(ln for ln in out.read_text().splitlines() if not ln.startswith("#"))
    assert header == "t,north_m,east_m,vn_mps,ve_mps,an_mps2,ae_mps2,speed_mps,course_deg"
    tr, sim = _columns(out), _columns(csv)
    ok = np.isfinite(tr["north_m"])
    assert ok.mean() > 0.99
    e = np.hypot(tr["north_m"] - sim["north_m"], tr["east_m"] - sim["east_m"])[ok]
    assert np.sqrt(np.mean(e**2)) <= 3.0
    vn, ve = np.gradient(sim["north_m"], sim["t"]), np.gradient(sim["east_m"], sim["t"])
    s = (tr["speed_mps"] - np.hypot(vn, ve))[ok]
    assert np.sqrt(np.mean(s**2)) <= 0.3
    # A broken GPS file is one line, not a traceback.
    bad = tmp_path / "bad.nmea"
    bad.write_text("$GPRMC,garbage*00\nnot nmea\n")
    r = main_in_process("track", csv, "--gps", bad, "-o", tmp_path / "bad-track.csv")
    assert r.returncode == 1 and "Traceback" not in r.stderr and "bad.nmea: no GPS fix" in r.stderr
    # The track is never written over an existing file, nor over its input, without --force.
    r = main_in_process("track", csv, "--gps", nmea, "-o", out)
    assert r.returncode == 1 and "exists already (--force replaces it)" in r.stderr
    r = main_in_process("track", csv, "--gps", nmea, "-o", nmea, "--force")
    assert r.returncode == 1 and "is the input file" in r.stderr and nmea.stat().st_size > 0
    one = tmp_path / "one.nmea"
    one.write_text(nmea.read_text().splitlines()[0] + "\n")
    r = main_in_process("track", csv, "--gps", one, "-o", tmp_path / "one-track.csv")
    assert r.returncode == 1 and "fewer than two position fixes" in r.stderr


def test_the_tracks_v_dot_corrects_a_flight_whose_speed_changes(tmp_path):
    import dataclasses

    from ahrs_viz import fusion, metrics
    from ahrs_viz.batch import attach_gps
    from ahrs_viz.sim.simulator import Simulator

    yaml = tmp_path / "throttle.yaml"
    yaml.write_text(
        "description: throttle changes\nvehicle: aircraft\n"
        "start: {speed_mps: 50, altitude_m: 300, heading_deg: 0}\nsegments:\n"
        "  - level: {duration_s: 5}\n  - level: {duration_s: 15, speed_mps: 80}\n"
        "  - level: {duration_s: 20, speed_mps: 40}\n"
    )
    sim = Simulator(str(yaml), 50, seed=3)
    d = sim.run(10**6, until_pass_end=True)
    tracked = attach_gps(d, decode_lines(simgps.simulated_receiver(d, sim.maneuver.environment, sim.gps_rng)))

    def rms(data):
        q, _ = Estimator(fusion.create("default")).run(data)
        return float(np.sqrt(np.mean(np.rad2deg(metrics.error_angles(q, d.ref_q)["total"]) ** 2)))

    without, with_dot = rms(dataclasses.replace(tracked, speed_dot=None)), rms(tracked)
    assert with_dot < 0.5 * without  # 3 m/s² left in the accelerometer tilts gravity by up to 17°

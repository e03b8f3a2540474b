"""The simulator: a maneuver flown through the rigid-body equations, read by modelled sensors.

Sample ``i`` is at ``t_i = i / rate``. What it holds:

- ``ref_q``: the true attitude at ``t_i`` (body -> NED);
- gyro: the constant body rate that turns the true attitude at ``t_{i−1}`` into the one at ``t_i``
  over ``dt`` (an ideal rate-integrating gyro; the first sample covers the step before ``t = 0``).
  This is how every filter here integrates (sample ``i``'s rate over the step that ends at it), so
  ``quat_integrate(ref_q[i−1], gyr[i], dt) == ref_q[i]`` to rounding;
- accelerometer: the specific force at the IMU at ``t_i`` (plus the mean of any tap over the step);
- magnetometer: the earth's field rotated into the body at ``t_i`` (plus disturbances and iron);
- temperature: the air at the altitude (lapse rate) plus the board's warm-up, as read;
- speed (aircraft only): the forward speed as a GPS reports it (the profile's ``speed``: 5 Hz
  updates held in between, 0.1 m/s noise in Table 1's profile); no angle of attack or sideslip
  here, so the true speed is all along body x.

The truth behind them (position, velocity, rates, specific force, forces and moments) is in
``meta["truth"]``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import rotation as rot
from ..errors import UserError
from ..samples import ImuData
from . import dynamics, sensors
from .maneuvers import Maneuver, Pilot, load_maneuver

MAX_STEP = 0.02  # s: the longest integration step (the fastest dynamics: 0.25 s time constant, 4 rad/s)
MIN_RATE, MAX_RATE = 1.0, 10000.0  # Hz
MAX_SECONDS = 86400.0


def check_rate(rate: float | str, name: str = "rate") -> float:
    try:
        rate = float(rate)
    except (TypeError, ValueError):
        raise UserError(f"{name} {rate!r}: not a number") from None
    if not (MIN_RATE <= rate <= MAX_RATE):  # also refuses NaN
        raise UserError(f"{name} {rate:g}: the sample rate must be between {MIN_RATE:g} and {MAX_RATE:g} Hz")
    return rate


def check_seconds(seconds: float | str, name: str = "seconds") -> float:
    try:
        seconds = float(seconds)
    except (TypeError, ValueError):
        raise UserError(f"{name} {seconds!r}: not a number") from None
    if not (0.0 < seconds <= MAX_SECONDS):
        raise UserError(f"{name} {seconds:g}: the duration must be more than 0 and at most {MAX_SECONDS:g} s (a day)")
    return seconds


def new_seed() -> int:
    """A fresh seed, reported so the run can be repeated."""
    entropy = np.random.SeedSequence().entropy  # an int when drawn fresh (no entropy given)
    assert isinstance(entropy, int)
    return int(entropy % (2**31))


class Simulator:
    """A running simulation: ``run(n)`` returns the next ``n`` samples as :class:`ImuData`."""

    def __init__(
        self,
        maneuver: Maneuver | str | Path = "loop",
        rate: float = 100.0,
        *,
        ideal: bool = False,
        seed: int | None = None,
        profile: sensors.SensorProfile | str | Path | None = None,
    ) -> None:
        self.maneuver: Maneuver = load_maneuver(maneuver)
        self.rate = check_rate(rate)
        self.dt = 1.0 / self.rate
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise UserError(f"seed {seed!r}: must be a whole number, 0 or more")
        self.seed = new_seed() if seed is None else int(seed)
        prof = sensors.load_profile(profile)
        self.profile = prof.ideal() if ideal else prof
        self.ideal = ideal
        # spawn() children depend on their index only: the speed's stream and the GPS receiver's, last,
        # change no other draw.
        streams = np.random.SeedSequence(self.seed).spawn(1 + sensors.STREAMS + 2)
        gens = [np.random.default_rng(s) for s in streams]
        self.pilot = Pilot(self.maneuver, gens[0])
        self.sensors = sensors.SensorModel(self.profile, self.rate, gens[1:-2])
        self.gps_rng = gens[-1]  # the position noise of sim.gps.receiver_lines
        # An aircraft's AHRS is given its speed (a GPS) for the centripetal correction; a board has none.
        self.speed_sensor = (
            sensors.SpeedSensor(self.profile.speed, gens[-2]) if self.maneuver.vehicle.kind == "aircraft" else None
        )
        env = self.maneuver.environment
        self.field_ned = np.array(env.field_ned)
        self.substeps = max(1, math.ceil(self.dt / MAX_STEP - 1e-9))
        self.index = 0  # samples produced so far
        self.pass_start = 0.0  # time the current pass through the segments began
        self.pass_duration: float | None = None  # s, once the first pass has ended
        self.resting = False  # the last step found the body at rest in a segment that keeps it so
        # Start one sample early, so the first gyro sample has a step to describe.
        self.x = self.pilot.initial_state()
        self.pilot.begin(-self.dt, self.x)
        self.q_prev = np.array(self.x[6:10])
        self._step(-self.dt)

    @property
    def t(self) -> float:
        """Time of the next sample."""
        return self.index * self.dt

    @property
    def passes(self) -> int:
        return self.pilot.passes

    @property
    def segment_label(self) -> str:
        n = len(self.maneuver.segments)
        return f"{self.pilot.segment.kind} ({self.pilot.index + 1}/{n})"

    def _step(self, t: float, first=None) -> None:
        """Integrate the state from ``t`` to ``t + dt``; ``first``: the (force, moment) at ``t`` if known."""
        pilot = self.pilot
        h = self.dt / self.substeps
        x = self.x
        body, j_inv = pilot.body, pilot.j_inv

        def rhs(tt, xx):
            f, m, _ = pilot.command(tt, xx)
            return dynamics.derivative(xx, f, m, body, j_inv)

        self.resting = False
        for k in range(self.substeps):
            tk = t + k * h
            force, moment = first if (k == 0 and first is not None) else pilot.command(tk, x)[:2]
            k1 = dynamics.derivative(x, force, moment, body, j_inv)
            if pilot.leg is not None and pilot.leg.time_invariant and not any(k1):
                # At rest and told to stay: nothing changes until the segment does.
                self.resting = k == 0
                break
            x = dynamics.rk4_step(tk, x, h, rhs, k1)
        self.x = x

    def run(self, n: int, *, until_pass_end: bool = False) -> ImuData:
        """The next ``n`` samples (fewer with ``until_pass_end``, when a pass through the maneuver
        ends first)."""
        n = int(n)
        states = np.empty((n, dynamics.STATE_SIZE))
        forces = np.empty((n, 3))
        moments = np.empty((n, 3))
        f_imu = np.empty((n, 3))
        omega_dot = np.empty((n, 3))
        pilot = self.pilot
        count = 0
        last = None
        for i in range(n):
            t = self.t
            x = self.x
            leg = pilot.leg
            if self.resting and last is not None:
                # Nothing moves: the previous sample's truth again (a long static run stays cheap).
                states[i], forces[i], moments[i], omega_dot[i], f_imu[i] = last
            else:
                force, moment, wdot = pilot.command(t, x)
                states[i] = x
                forces[i] = force
                moments[i] = moment
                omega_dot[i] = wdot
                f_imu[i] = dynamics.specific_force(x, force, wdot, pilot.body)
                last = (states[i], forces[i], moments[i], omega_dot[i], f_imu[i])
            self.index += 1
            count += 1
            ended = pilot.advance(t, x)
            if pilot.leg is not leg:
                self.resting = False
                last = None
                self._step(t)
            elif not self.resting:
                self._step(t, (forces[i].tolist(), moments[i].tolist()))
            if ended:
                if self.pass_duration is None:
                    self.pass_duration = t - self.pass_start
                self.pass_start = t
                if until_pass_end:
                    break
        return self._readings(states[:count], forces[:count], moments[:count], f_imu[:count], omega_dot[:count])

    def _readings(self, states, forces, moments, f_imu, omega_dot) -> ImuData:
        n = len(states)
        t = (self.index - n + np.arange(n)) * self.dt
        q = states[:, 6:10]
        q_all = np.vstack([self.q_prev[None, :], q])
        self.q_prev = q[-1].copy() if n else self.q_prev
        # The rate held over (t_{i-1}, t_i] that takes the attitude at t_{i-1} to the one at t_i.
        rel = rot.quat_multiply(rot.quat_conjugate(q_all[:-1]), q_all[1:])
        gyro_true = rot.quat_to_rotation_vector(rel) / self.dt
        R = rot.quat_to_dcm(q)
        mag_true = np.einsum("nji,j->ni", R, self.field_ned)
        env = self.maneuver.environment
        altitude = -states[:, 2]
        air = env.air_c - env.lapse_c_per_km * altitude / 1000.0
        temp_true = self.sensors.true_temperature(t, air)
        gyr, acc, mag, temp = self.sensors.measure(t, gyro_true, f_imu, mag_true, temp_true, R)
        vn = np.einsum("nij,nj->ni", R, states[:, 3:6])
        speed_true = np.linalg.norm(vn, axis=1)
        speed = None if self.speed_sensor is None else self.speed_sensor.measure(t, speed_true)
        m = self.pilot.body.mass
        g_b = np.einsum("nji,j->ni", R, [0.0, 0.0, dynamics.GRAVITY])
        truth = {
            "position": states[:, 0:3].copy(),  # m, NED
            "velocity": vn,  # m/s, NED
            "omega": states[:, 10:13].copy(),  # rad/s, body, at t_i
            "omega_dot": omega_dot,  # rad/s², body
            "specific_force": f_imu,  # m/s², body, at the IMU, without taps
            "gyro": gyro_true,  # rad/s: the mean rate over the step to t_i
            "field": mag_true,  # µT, body
            "temperature": temp_true,  # °C
            "aero_force": forces - m * g_b,  # N, body: what lift, drag, thrust or the hand supply
            "moment": moments,  # N·m, body (eqs. 2.15-2.18)
        }
        return ImuData(
            t=t,
            gyr=gyr,
            acc=acc,
            mag=mag,
            temp=temp,
            ref_q=rot.quat_normalize(q),
            speed=speed,
            meta={
                "format": "simulator",
                "path": f"simulated {self.maneuver.name}",
                "maneuver": self.maneuver.name,
                "rate": self.rate,
                "seed": self.seed,
                "ideal": self.ideal,
                "profile": self.profile.name,
                "speed": speed_true,  # the true speed (m/s); the ``speed`` column is what a GPS reports
                "earth_field_ut": self.field_ned.copy(),
                "location": env.place,
                "north": env.north,
                "truth": truth,
                "sensor_errors": self.sensors.drawn(),
                "warnings": [],
                "bad_lines": 0,
            },
        )


def simulate(
    maneuver: Maneuver | str | Path = "loop",
    seconds: float = 60.0,
    rate: float = 100.0,
    *,
    ideal: bool = False,
    seed: int | None = None,
    profile: sensors.SensorProfile | str | Path | None = None,
) -> ImuData:
    """``seconds`` of ``maneuver`` sampled at ``rate`` Hz, with the true attitude as ``ref_q``.

    ``maneuver``: a name from :func:`maneuver_names` or a YAML file; ``profile``: a sensor profile
    name, file or :class:`~ahrs_viz.sim.sensors.SensorProfile` (default: the seed's Table 1);
    ``ideal``: every sensor error off; ``seed``: the same seed gives the same run.
    """
    seconds = check_seconds(seconds)
    sim = Simulator(maneuver, rate, ideal=ideal, seed=seed, profile=profile)
    n = max(1, int(round(seconds * sim.rate)))
    return sim.run(n)

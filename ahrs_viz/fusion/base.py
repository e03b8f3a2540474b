"""The interface every filter implements, and the input handling they all share.

A filter is pure: arrays and timestamps in, orientation out; no I/O, no threads, no globals.
``update(t, gyr, acc, mag=None, speed=None) -> q`` one sample, ``run(...) -> (N, 4)`` the same over
arrays, ``reset(q0=None)``; ``Params`` a frozen dataclass whose fields' metadata hold unit, meaning
and range; ``flags`` what the filter did with the last sample. The input rules applied before a
filter's own ``_step`` (:mod:`.rules`) are docs/DESIGN.md's "Where bad numbers stop"; the first
usable sample sets the attitude directly (tilt compass), so no filter swings slowly from identity.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .. import jit
from .. import rotation as rot

_RULES = jit.kernel_module(".rules", True, __package__)  # numba-free

DEFAULT_MAX_DT = 0.2  # s

# Flags.reason texts of the shared rules (compiled.py's kernels report them by code)
SKIPPED_REASON = "gyroscope or time not finite: sample skipped"
ACC_UNUSABLE_REASON = "accelerometer not usable"


def gap_reason(dt: float) -> str:
    return f"dt of {dt:.3g} s not integrated"


def param(default, unit: str, doc: str, lo: float | None = None, hi: float | None = None):
    """A parameter field: default value, unit and one-line meaning (and a sensible range for sliders)."""
    return field(default=default, metadata={"unit": unit, "doc": doc, "range": (lo, hi)})


@dataclass
class Flags:
    initialising: bool = True  # no usable sample yet: the output is the identity
    skipped: bool = False  # the last sample was rejected (non-finite gyro)
    gap: bool = False  # the last step was not integrated (dt of 0, over max_dt, or negative)
    accel_ignored: bool = False  # the accelerometer did not correct the last step
    mag_ignored: bool = False  # the magnetometer did not correct the last step (or there is none)
    mag_disturbed: bool = False  # the magnetometer was rejected as disturbed (innovation gate)
    rest: bool = False  # the filter judges the sensor to be at rest
    reason: str = ""  # why, for the last flag raised

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _usable(v) -> bool:
    # Python floats: overflow is inf, no warning
    return v is not None and _RULES.usable(float(v[0]), float(v[1]), float(v[2]))


def _broken(q) -> str:
    """Why attitude ``q`` is no attitude ("" when it is one: :func:`.rules.broken`)."""
    w, x, y, z = (float(v) for v in q)
    if not _RULES.broken(w, x, y, z):
        return ""
    n = w * w + x * x + y * y + z * z
    return "state became non-finite" if not math.isfinite(n) else f"attitude norm {math.sqrt(n):.3g}"


def _finite_rate(gyr) -> bool:
    return _RULES.finite_rate(float(gyr[0]), float(gyr[1]), float(gyr[2]))  # Python floats: no overflow warning


class Filter:
    """Base class of the filters. Subclasses set ``name``, ``description``, ``Params`` and implement
    ``_reset_state``, ``_set_attitude``, ``_attitude`` and ``_step``."""

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    Params: ClassVar[type]
    takes_speed: ClassVar[bool] = False  # uses the forward speed (centripetal correction)

    def __init__(self, params=None, **overrides) -> None:
        self.speed = 0.0  # m/s along body x, from outside the filter (a GPS): kept across resets
        if params is None:
            params = self.Params()
        if overrides:
            params = dataclasses.replace(params, **overrides)
        self.params = params
        self.flags = Flags()
        self.reset()

    # -- the public interface

    def reset(self, q0=None) -> None:
        """Forget the state; start again from ``q0`` when given, else from the next usable sample."""
        self.t_prev: float | None = None
        self.flags = Flags()
        self._reset_state()
        self.initialised = False
        if q0 is not None:
            self._set_attitude(rot.quat_normalize(np.asarray(q0, dtype=float)))
            self.initialised = True
            self.flags.initialising = False

    def reacquire(self) -> None:
        """After a gap in the data (unplug, reset): take the attitude again from the next usable
        sample, as at start-up (inclination from the accelerometer, heading from the magnetometer),
        keeping the rest of the state (the gyro bias). The default suits every filter here; one
        with an attitude covariance may override it to widen that too."""
        if not self.initialised:
            return
        self.initialised = False
        self.t_prev = None
        self.flags.initialising = True
        self.flags.reason = "gap in the data: re-acquiring the attitude"

    @property
    def quaternion(self) -> np.ndarray:
        """Current attitude (body -> NED), unit ``[w, x, y, z]``."""
        return self._attitude() if self.initialised else rot.IDENTITY.copy()

    @property
    def euler(self) -> np.ndarray:
        """Current (roll, pitch, yaw) in radians."""
        return rot.quat_to_euler(self.quaternion)

    def state(self) -> dict:
        """Inspectable state for views and tests (flags plus what the filter estimates)."""
        return {"flags": self.flags.as_dict()}

    def set_speed(self, speed: float) -> None:
        """Forward speed (m/s along body x), held until changed (0 or NaN: none)."""
        speed = float(speed)
        self.speed = speed if math.isfinite(speed) else 0.0

    def update(self, t: float, gyr, acc, mag=None, speed=None) -> np.ndarray:
        """Fuse one sample taken at time ``t`` (s), with the forward ``speed`` (m/s; None: the held
        one); returns the attitude after it."""
        if speed is not None:
            self.set_speed(speed)
        f = self.flags
        f.skipped = f.gap = f.accel_ignored = f.mag_ignored = False  # flags describe this sample only
        f.reason = ""
        gyr = np.asarray(gyr, dtype=float)
        acc = None if acc is None else np.asarray(acc, dtype=float)
        mag = None if mag is None else np.asarray(mag, dtype=float)
        acc_ok = _usable(acc)
        mag_ok = _usable(mag) and bool(getattr(self.params, "use_mag", True))
        t = float(t)
        if not _finite_rate(gyr) or not np.isfinite(t):
            f.skipped = True
            f.reason = SKIPPED_REASON
            return self.quaternion
        if not self.initialised or (self.t_prev is not None and t < self.t_prev):
            if self.initialised:
                self._reset_state()  # time went backwards: a new run
                self.initialised = False
            if acc_ok:
                q0 = rot.attitude_from_acc_mag(self._gravity_for_init(gyr, acc), mag if mag_ok else None)
                if q0 is not None:
                    self._set_attitude(q0)
                    self.initialised = True
                    f.initialising = False
            self.t_prev = t
            f.accel_ignored = not acc_ok
            f.mag_ignored = not mag_ok
            if not self.initialised:
                f.reason = "waiting for a usable accelerometer sample"
            return self.quaternion
        t_prev = self.t_prev
        first = t_prev is None  # started from reset(q0): nothing to integrate yet
        dt = 0.0 if t_prev is None else t - t_prev
        self.t_prev = t
        if not first and (dt <= 0.0 or dt > self.params.max_dt):
            f.gap = True
            f.reason = gap_reason(dt)
            dt = 0.0
        try:
            # Overflow on absurd but finite input is caught below as a broken state and flagged: no
            # RuntimeWarning on the user's terminal for it.
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                self._step(dt, gyr, acc if acc_ok else None, mag if mag_ok else None)
                broken = _broken(self._attitude())
        except (ArithmeticError, ValueError) as e:  # absurd but finite input (math.sin(inf), a singular matrix)
            broken = f"{type(e).__name__} in the step"
        if not acc_ok:
            f.accel_ignored = True
            f.reason = f.reason or ACC_UNUSABLE_REASON
        if not mag_ok:
            f.mag_ignored = True
        if broken:
            self._restart(broken)
        return self.quaternion

    def _restart(self, why: str) -> None:
        """After a broken state (``why``, from :func:`_broken`): numerical breakdown cannot be repaired
        in place, so start again from the next usable sample, flagged."""
        self._reset_state()
        self.initialised = False
        self.flags.initialising = True
        self.flags.reason = f"{why}: re-initialising"

    def run(self, t, gyr, acc, mag=None, speed=None) -> np.ndarray:
        """The attitude after every sample, (N, 4); the same as calling :meth:`update` in a loop.
        ``speed`` (N,) m/s, when given, is each sample's (NaN: none)."""
        t = np.asarray(t, dtype=float)
        gyr = np.asarray(gyr, dtype=float)
        acc = np.asarray(acc, dtype=float)
        mag = None if mag is None else np.asarray(mag, dtype=float)
        speed = None if speed is None else np.asarray(speed, dtype=float)
        out = np.empty((len(t), 4))
        for i in range(len(t)):
            out[i] = self.update(
                t[i], gyr[i], acc[i], None if mag is None else mag[i], None if speed is None else speed[i]
            )
        return out

    # -- what a filter implements

    def _reset_state(self) -> None:
        raise NotImplementedError

    def _set_attitude(self, q: np.ndarray) -> None:
        raise NotImplementedError

    def _attitude(self) -> np.ndarray:
        raise NotImplementedError

    def _gravity_for_init(self, gyr: np.ndarray, acc: np.ndarray) -> np.ndarray:
        """The specific force the first attitude is taken from (a filter that knows better corrects it)."""
        return acc

    def _step(self, dt: float, gyr: np.ndarray, acc: np.ndarray | None, mag: np.ndarray | None) -> None:
        """Advance by ``dt`` (0 for a gap) with the given sample; acc/mag are None when unusable."""
        raise NotImplementedError


def describe_params(params_cls) -> list[dict]:
    """Name, default, unit, meaning and range of every parameter (for docs, CLI and sliders)."""
    return [
        {"name": f.name, "default": f.default, "unit": "", "doc": "", "range": (None, None), **f.metadata}
        for f in dataclasses.fields(params_cls)
    ]

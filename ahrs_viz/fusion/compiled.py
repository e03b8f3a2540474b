"""Filters whose arithmetic is one kernel of :mod:`.kernels`, run compiled or as plain Python.

A kernel filter keeps its state as the kernel's own float64 array ``S`` (no copies between a
Python form and a compiled one) and runs the same source three ways:

- ``update`` (the live path): :class:`~.base.Filter`'s input rules, then the kernel's one-sample
  ``<name>_step``, compiled once loaded (till then the plain source: :class:`~.jit.Warmer`);
- ``run`` (batch): the kernel's ``run_<name>`` loop over the arrays, in compiled code;
- with ``plain`` set, both through the plain-Python source: the reference the tests hold the
  compiled paths to.

The first usable sample (and a restart when time goes backwards) goes through ``update`` in
``run`` too: the initialisation rules live in one place, :class:`~.base.Filter`.

numba is imported, and a kernel compiled or loaded from its on-disk cache, on the first ``run``
(or live ``update``) of that filter only: a filter nobody runs costs nothing at start-up.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import os
from typing import ClassVar

import numpy as np

from . import jit
from .base import ACC_UNUSABLE_REASON, SKIPPED_REASON, Filter, _broken, gap_reason


def kernels(module: str = "kernels"):
    """The kernel module, compiled (numba is imported here, on first use)."""
    return importlib.import_module(f"{__package__}.{module}")


def plain_kernels(module: str = "kernels"):
    """The kernel module loaded as plain Python (no numba): the reference, and the layout constants."""
    return jit.load_plain(f"{__package__}.{module}", os.path.join(jit.HERE, module + ".py"))


class KernelFilter(Filter):
    """A filter that is its kernel: state ``S`` and parameters ``P`` in the kernel's layout, the
    step and the loop the kernel's. Subclasses say how large the state is, how to start it and
    how to read the attitude and ``state()`` from it."""

    kernel_module: ClassVar[str] = "kernels"  # the module of this filter's kernel
    state_dtype: ClassVar[str] = ""  # the kernel module's state record dtype (<NAME>_STATE)
    params_dtype: ClassVar[str] = ""  # its parameter record dtype (<NAME>_PARAMS)
    derived_params: ClassVar[tuple[str, ...]] = ()  # params fields the subclass's _params sets itself
    n_state: ClassVar[str] = ""  # (a flat float state: the kernels constant with its length)
    n_work: ClassVar[str] = ""  # the kernels constant with the scratch floats the step needs ("": 1)
    has_bias: ClassVar[bool] = False  # a gyro-bias estimate at kernels.S_BIAS, reported as gyro_bias
    kernel_reasons: ClassVar[dict[str, str]] = {}  # kernel reason code name (rules.R_*) -> its text
    plain: bool = False  # True: the plain-Python source for update and run (the reference)

    # -- the batch loop

    def run(self, t, gyr, acc, mag=None, speed=None) -> np.ndarray:
        """The attitude after every sample, (N, 4): the same as :meth:`update` in a loop (to 1e-9),
        in compiled code. ``speed`` (N,) m/s reaches a filter that takes one, sample by sample."""
        K = self._batch_module()
        fn = getattr(K, "run_" + self.name)
        t = np.ascontiguousarray(t, dtype=float).reshape(-1)
        n = len(t)
        if speed is None and self.takes_speed and self.speed != 0.0:
            speed = np.full(n, self.speed)  # the held speed, as update() uses it
        gyr = np.ascontiguousarray(gyr, dtype=float).reshape(n, 3)
        acc = np.ascontiguousarray(acc, dtype=float).reshape(n, 3)
        has_mag = mag is not None
        mag = np.ascontiguousarray(mag, dtype=float).reshape(n, 3) if has_mag else np.zeros((1, 3))
        has_speed = speed is not None and self.takes_speed
        speed = np.ascontiguousarray(speed, dtype=float).reshape(n) if has_speed else np.zeros(1)
        use_mag = bool(getattr(self.params, "use_mag", True))
        max_dt = float(self.params.max_dt)
        out = np.empty((n, 4))
        info = np.zeros(K.N_INFO)
        i = 0
        while i < n:
            if not self.initialised:
                out[i] = self._update_one(i, t, gyr, acc, mag if has_mag else None, speed if has_speed else None)
                i += 1
                continue
            info[K.I_T_PREV] = math.nan if self.t_prev is None else self.t_prev
            j, code = fn(self.S, self._P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, i, out, info)
            if j > i:
                self._sync_flags(K, info)
            self.t_prev = None if math.isnan(info[K.I_T_PREV]) else float(info[K.I_T_PREV])
            if code == K.BACKWARDS:
                out[j] = self._update_one(
                    j, t, gyr, acc, mag if has_mag else None, speed if has_speed else None
                )  # re-initialises
                j += 1
            elif code == K.BROKEN:
                self._restart(_broken(out[j - 1]) or "state became non-finite")
                out[j - 1] = self.quaternion
            i = j
        if has_speed and n:
            self.set_speed(speed[n - 1])
        return out

    def _update_one(self, i, t, gyr, acc, mag, speed):
        return self.update(t[i], gyr[i], acc[i], None if mag is None else mag[i], None if speed is None else speed[i])

    def _reason(self, K, code: int) -> str:
        if code == K.R_NONE:
            return ""
        if code == K.R_SKIPPED:
            return SKIPPED_REASON
        if code == K.R_ACC_UNUSABLE:
            return ACC_UNUSABLE_REASON
        return next(text for name, text in self.kernel_reasons.items() if getattr(K, name) == code)

    def _sync_flags(self, K, info) -> None:
        """The flags Filter.update leaves after the kernel's last sample."""
        f = self.flags
        f.skipped = bool(info[K.I_SKIPPED])
        f.gap = bool(info[K.I_GAP])
        f.accel_ignored = bool(info[K.I_ACC_BAD])
        f.mag_ignored = bool(info[K.I_MAG_BAD])
        code = int(info[K.I_REASON])
        f.reason = gap_reason(info[K.I_DT]) if code == K.R_GAP else self._reason(K, code)
        self._state_flags(K)

    def __init__(self, params=None, **overrides) -> None:
        self._K = plain_kernels(self.kernel_module)  # the layout constants, without importing numba
        self._g, self._a, self._m = np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3))
        self._W = np.zeros(getattr(self._K, self.n_work) if self.n_work else 1)
        self._info = np.zeros(self._K.N_INFO)
        assert (self._K.I_ACC_BAD, self._K.I_MAG_BAD, self._K.I_REASON) == (2, 3, 6)  # _step's slots
        self._compiled_step = None, None
        super().__init__(params, **overrides)

    # -- what a subclass provides

    def _state_flags(self, K) -> None:
        """Flags the kernel keeps in its state (rest, a disturbed field)."""

    def _params(self) -> np.ndarray:
        """The parameter record: every field from the Params attribute of the same name (bools as
        1.0/0.0, degrees to radians where the unit says degrees); fields in ``derived_params`` are
        left NaN for the subclass to set. A field neither is an error, not a silent zero."""
        if not self.params_dtype:
            return np.zeros(1)
        dtype = getattr(self._K, self.params_dtype)
        P = np.zeros(1, dtype).view(np.recarray)
        p = P[0]
        units = {f.name: f.metadata.get("unit", "") for f in dataclasses.fields(self.params)}
        unset = []
        for name in dtype.names:
            if name in units:
                v = getattr(self.params, name)
                if isinstance(v, bool):
                    v = 1.0 if v else 0.0
                elif units[name].startswith(("°", "deg")):
                    v = v * (math.pi / 180.0)
                setattr(p, name, float(v))
            elif name in self.derived_params:
                setattr(p, name, math.nan)
            else:
                unset.append(name)
        if unset:
            raise TypeError(f"{type(self).__name__}: kernel parameters {', '.join(unset)} have no Params field")
        return P

    def _init_state(self, S) -> None:
        S[0] = 1.0  # q = identity

    # -- the state is the kernel's

    def state(self) -> dict:
        s = super().state()
        if self.has_bias:
            s["gyro_bias"] = (
                self.S[0].bias.copy() if self.state_dtype else self.S[self._K.S_BIAS : self._K.S_BIAS + 3].copy()
            )
        return s

    def _reset_state(self) -> None:
        self._P = self._params()
        self.S = self._new_state(self._K)
        self._init_state(self.S)

    def _new_state(self, K):
        if self.state_dtype:
            return np.zeros(1, getattr(K, self.state_dtype)).view(np.recarray)
        return np.zeros(getattr(K, self.n_state))

    def _set_attitude(self, q) -> None:
        if self.state_dtype:
            self.S[0].q[:] = q
        else:
            self.S[0:4] = q

    def _attitude(self) -> np.ndarray:
        return self.S[0].q.copy() if self.state_dtype else self.S[0:4].copy()

    def _batch_module(self):
        return self._K if self.plain else kernels(self.kernel_module)

    def _live(self, start: bool = False):
        """The module for one-sample calls: compiled once loaded, the plain source till then;
        ``start`` (the step) begins loading it in the background. A batch-only user never does,
        so its ``run`` does not compete with that compile."""
        if self.plain:
            return self._K
        w = jit.warmer(kernels(self.kernel_module), self._K, self._warm, start=start, key=self.name)
        return self._K if w is None else w.module()

    def _warm(self, K) -> None:
        S = self._new_state(K)
        self._init_state(S)
        z = np.zeros((1, 3))
        getattr(K, self.name + "_step")(
            S, self._P, np.zeros(len(self._W)), 0.01, z, z, z, 0, True, True, 0.0, np.zeros(K.N_INFO)
        )
        K.dcm_to_quat(np.eye(3).reshape(9), 0)

    def _step(self, dt, gyr, acc, mag) -> None:
        K, step = self._compiled_step
        if K is None:  # not loaded yet: ask again each sample (the plain source meanwhile)
            K = self._live(start=True)
            step = getattr(K, self.name + "_step")
            if K is not self._K or self.plain:
                self._compiled_step = K, step
        acc_ok, mag_ok = acc is not None, mag is not None
        self._g[0] = gyr
        if acc_ok:
            self._a[0] = acc
        if mag_ok:
            self._m[0] = mag
        info, f = self._info, self.flags
        info[2] = info[3] = 0.0  # I_ACC_BAD, I_MAG_BAD
        info[6] = K.R_GAP if f.reason else K.R_NONE  # I_REASON: the only reason set before a step is a gap's
        step(self.S, self._P, self._W, dt, self._g, self._a, self._m, 0, acc_ok, mag_ok, self.speed, info)
        if info[2]:
            f.accel_ignored = True
        if info[3]:
            f.mag_ignored = True
        if info[6] != K.R_NONE and info[6] != K.R_GAP:
            f.reason = self._reason(K, int(info[6]))
        self._state_flags(K)

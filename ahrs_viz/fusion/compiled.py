"""``run`` through a compiled kernel (:mod:`.kernels`), ``update`` through the plain reference.

A filter class that mixes :class:`CompiledRun` in keeps its per-sample Python ``_step`` (numpy and
:mod:`ahrs_viz.rotation`: the reference, and what the live path calls) and gets a batch ``run``
that hands its state to the kernel's loop and takes it back afterwards, so ``run`` and ``update``
can be mixed freely and ``state()`` and the flags after ``run`` are those of the per-sample loop.
The first usable sample (and a restart when time goes backwards) goes through ``update``: the
initialisation rules live in one place, :class:`~ahrs_viz.fusion.base.Filter`.

numba is imported, and a kernel compiled or loaded from its on-disk cache, on the first ``run``
of that filter only: a filter nobody runs in batch costs nothing at start-up.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from .base import ACC_UNUSABLE_REASON, SKIPPED_REASON, _broken, gap_reason


def kernels():
    from . import kernels as K  # numba is imported here, on first use

    return K


class CompiledRun:
    """Mixin for :class:`~ahrs_viz.fusion.base.Filter` subclasses with a ``run_<name>`` kernel."""

    # kernel reason code name (kernels.R_*) -> the text the Python step sets for it
    kernel_reasons: ClassVar[dict[str, str]] = {}

    # -- what a filter provides (defaults: a quaternion-state filter, q then the bias if it has one)

    def _kernel_state(self, K) -> np.ndarray:
        if getattr(self, "has_bias", False):
            return np.concatenate([self.q, self.bias])
        return np.array(self.q, dtype=float)

    def _set_kernel_state(self, K, S) -> None:
        self.q = S[0:4].copy()
        if getattr(self, "has_bias", False):
            self.bias = S[4:7].copy()

    def _kernel_params(self, K) -> np.ndarray:
        return np.zeros(1)

    # -- the batch loop

    def run(self, t, gyr, acc, mag=None, speed=None) -> np.ndarray:
        """The attitude after every sample, (N, 4): the same as :meth:`update` in a loop (to 1e-9),
        in compiled code. ``speed`` (N,) m/s reaches filters with ``set_speed`` before each sample."""
        K = kernels()
        fn = getattr(K, "run_" + self.name)
        t = np.ascontiguousarray(t, dtype=float).reshape(-1)
        n = len(t)
        gyr = np.ascontiguousarray(gyr, dtype=float).reshape(n, 3)
        acc = np.ascontiguousarray(acc, dtype=float).reshape(n, 3)
        has_mag = mag is not None
        mag = np.ascontiguousarray(mag, dtype=float).reshape(n, 3) if has_mag else np.zeros((1, 3))
        has_speed = speed is not None and hasattr(self, "set_speed")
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
            S = self._kernel_state(K)
            info[K.I_T_PREV] = math.nan if self.t_prev is None else self.t_prev
            j, code = fn(S, self._kernel_params(K), t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt,
                         i, out, info)
            self._set_kernel_state(K, S)
            if j > i:
                self._sync_flags(K, info)
            self.t_prev = None if math.isnan(info[K.I_T_PREV]) else float(info[K.I_T_PREV])
            if code == K.BACKWARDS:
                out[j] = self._update_one(j, t, gyr, acc, mag if has_mag else None,
                                          speed if has_speed else None)  # re-initialises
                j += 1
            elif code == K.BROKEN:
                self._restart(_broken(out[j - 1]) or "state became non-finite")
                out[j - 1] = self.quaternion
            i = j
        if has_speed and n:
            self.set_speed(speed[n - 1])
        return out

    def _update_one(self, i, t, gyr, acc, mag, speed):
        if speed is not None:
            self.set_speed(speed[i])
        return self.update(t[i], gyr[i], acc[i], None if mag is None else mag[i])

    def _sync_flags(self, K, info) -> None:
        """The flags Filter.update leaves after the kernel's last sample."""
        f = self.flags
        f.skipped = bool(info[K.I_SKIPPED])
        f.gap = bool(info[K.I_GAP])
        f.accel_ignored = bool(info[K.I_ACC_BAD])
        f.mag_ignored = bool(info[K.I_MAG_BAD])
        code = int(info[K.I_REASON])
        if code == K.R_NONE:
            f.reason = ""
        elif code == K.R_SKIPPED:
            f.reason = SKIPPED_REASON
        elif code == K.R_GAP:
            f.reason = gap_reason(info[K.I_DT])
        elif code == K.R_ACC_UNUSABLE:
            f.reason = ACC_UNUSABLE_REASON
        else:
            f.reason = next(text for name, text in self.kernel_reasons.items() if getattr(K, name) == code)

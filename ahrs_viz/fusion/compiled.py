"""KernelFilter: a filter that is its kernel, run three ways (docs/DESIGN.md, "The fusion core"):
``update`` calls the kernel's compiled ``<name>_step`` (the plain source till it is loaded:
:class:`ahrs_viz.jit.Warmer`), ``run`` its compiled ``run_<name>`` loop, and with ``plain`` set both
the plain-Python source, the reference. The first usable sample (and a restart when time goes
backwards) goes through ``update`` in ``run`` too: the initialisation rules are :class:`~.base.Filter`'s.
numba is imported on a filter's first ``run`` or live ``update`` only.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from .. import jit
from .base import ACC_UNUSABLE_REASON, SKIPPED_REASON, Filter, _broken, gap_reason

R = jit.kernel_module(".rules", True, __package__)  # the loops' stop codes, the info slots, the reason codes


def kernels(module: str = "kernels"):
    """The kernel module, compiled (numba is imported here, on first use)."""
    return jit.kernel_module("." + module, False, __package__)


def plain_kernels(module: str = "kernels"):
    """The kernel module loaded as plain Python (no numba): the reference, and the record dtypes."""
    return jit.kernel_module("." + module, True, __package__)


class KernelFilter(Filter):
    """A filter that is its kernel: state ``S`` and parameters ``P`` one-element record arrays of the
    kernel module's dtypes (:attr:`state_dtype`, :attr:`params_dtype`), the step and the loop the
    kernel's. ``_params`` fills each parameter field from the Params attribute of its name (bools as
    1/0, degrees as radians); a subclass sets the :attr:`derived_params` itself."""

    kernel_module: ClassVar[str] = "kernels"  # the module of this filter's kernel
    state_dtype: ClassVar[str] = ""  # the kernel module's dtype of the state record
    params_dtype: ClassVar[str] = ""  # ... of the parameters
    work_dtype: ClassVar[str] = ""  # ... of the step's scratch space ("": none)
    derived_params: ClassVar[tuple[str, ...]] = ()  # params fields the subclass's _params sets
    has_bias: ClassVar[bool] = False  # a gyro-bias estimate, S.bias, reported as gyro_bias
    kernel_reasons: ClassVar[dict[str, str]] = {}  # kernel reason code name (rules.R_*) -> its text
    plain: bool = False  # True: the plain-Python source for update and run (the reference)

    def __init__(self, params=None, **overrides) -> None:
        self._K = plain_kernels(self.kernel_module)  # the dtypes, without importing numba
        self._g, self._a, self._m = np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3))
        self._info = np.zeros(R.N_INFO)
        super().__init__(params, **overrides)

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
        info = np.zeros(R.N_INFO)

        def one(j):  # through update(): the first usable sample, or a restart after time went back
            return self.update(t[j], gyr[j], acc[j], mag[j] if has_mag else None, speed[j] if has_speed else None)

        i = 0
        while i < n:
            if not self.initialised:
                out[i] = one(i)
                i += 1
                continue
            info[R.I_T_PREV] = math.nan if self.t_prev is None else self.t_prev
            S, P, _ = self._arrays(K)
            j, code = fn(S, P, t, gyr, acc, mag, speed, has_mag, use_mag, has_speed, max_dt, i, out, info)
            if j > i:
                self._sync_flags(info)
            self.t_prev = None if math.isnan(info[R.I_T_PREV]) else float(info[R.I_T_PREV])
            if code == R.BACKWARDS:
                out[j] = one(j)
                j += 1
            elif code == R.BROKEN:
                self._restart(_broken(out[j - 1]) or "state became non-finite")
                out[j - 1] = self.quaternion
            i = j
        if has_speed and n:
            self.set_speed(speed[n - 1])
        return out

    def _reason(self, code: int) -> str:
        shared = {R.R_NONE: "", R.R_SKIPPED: SKIPPED_REASON, R.R_ACC_UNUSABLE: ACC_UNUSABLE_REASON}
        if code in shared:
            return shared[code]
        return next(text for name, text in self.kernel_reasons.items() if getattr(R, name) == code)

    def _sync_flags(self, info) -> None:
        """The flags Filter.update leaves after the kernel's last sample."""
        f = self.flags
        f.skipped = bool(info[R.I_SKIPPED])
        f.gap = bool(info[R.I_GAP])
        f.accel_ignored = bool(info[R.I_ACC_BAD])
        f.mag_ignored = bool(info[R.I_MAG_BAD])
        code = int(info[R.I_REASON])
        f.reason = gap_reason(info[R.I_DT]) if code == R.R_GAP else self._reason(code)
        self._state_flags(self._K)

    # -- what a subclass provides

    def _state_flags(self, K) -> None:
        """Flags the kernel keeps in its state (rest, a disturbed field)."""
        if self._disturbed is not None:
            self.flags.mag_disturbed = bool(self._disturbed[0])

    def _params(self):
        """The parameter record: each field from the Params attribute of its name."""
        P = _records(getattr(self._K, self.params_dtype))
        fields = {f.name: f for f in dataclasses.fields(self.params)}
        for name in P.dtype.names or ():
            if name in fields:
                v = float(getattr(self.params, name))
                P[0][name] = math.radians(v) if fields[name].metadata.get("unit", "").startswith(("°", "deg")) else v
            elif name not in self.derived_params:
                raise TypeError(f"{type(self).__name__}: parameter field {name!r} is not set (no Params attribute)")
        return P

    def _init_state(self, S) -> None:
        S[0].q[0] = 1.0  # identity

    # -- the state is the kernel's

    def state(self) -> dict:
        s = super().state()
        if self.has_bias:
            s["gyro_bias"] = self.S[0].bias.copy()
        return s

    def _reset_state(self) -> None:
        self._P = self._params()
        self.S = self._new_state(self._K)
        self._W = _records(getattr(self._K, self.work_dtype)) if self.work_dtype else np.zeros(1)
        self._bind()

    _DERIVED: ClassVar[tuple[str, ...]] = ("_K", "_nd", "_plain_records", "_q", "_disturbed", "_compiled_step")

    def _bind(self) -> None:
        """The views of S, P and W the paths read (made again for a copy: a view's deep copy is not one)."""
        self._nd = self.S.view(np.ndarray), self._P.view(np.ndarray), self._W.view(np.ndarray)
        self._plain_records = tuple(jit.PlainRecords(a) if a.dtype.names else a for a in self._nd)
        # the fields the per-sample path reads (a record array's attribute costs 5 µs, these 0.3)
        self._q, self._disturbed = self._field("q"), self._field("mag_disturbed", scalar=True)
        self._compiled_step = None, None

    def __getstate__(self):  # (copy.deepcopy: the replay's clones)
        return {k: v for k, v in vars(self).items() if k not in self._DERIVED}

    def __setstate__(self, state) -> None:
        vars(self).update(state)
        self._K = plain_kernels(self.kernel_module)
        self._bind()

    def _field(self, name: str, scalar: bool = False):
        """A fast view of the state's field ``name`` (None: no such field); ``scalar``: as a (1,) array."""
        S = self._nd[0]
        if name not in (S.dtype.names or ()):
            return None
        return S[name] if scalar else S[name][0]

    def _new_state(self, K):
        S = _records(getattr(K, self.state_dtype))
        self._init_state(S)
        return S

    def _arrays(self, K):
        """(S, P, W) for module K: for the plain source with fields by attribute (:class:`ahrs_viz.jit.PlainRecords`,
        faster than the record arrays' own), for compiled code the plain structured arrays (numba
        types a record array for each call: 10 µs, 1-2 µs these)."""
        return self._plain_records if K is self._K else self._nd

    def _set_attitude(self, q) -> None:
        self._q[:] = q  # S[0].q

    def _attitude(self) -> np.ndarray:
        return self._q.copy()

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
        S = self._new_state(K).view(np.ndarray)
        z = np.zeros((1, 3))
        getattr(K, self.name + "_step")(
            S, self._nd[1], self._nd[2].copy(), 0.01, z, z, z, 0, True, True, 0.0, np.zeros(R.N_INFO)
        )

    def _step(self, dt, gyr, acc, mag) -> None:
        K, step = self._compiled_step
        if K is None:  # not loaded yet: ask again each sample (the plain source meanwhile)
            K = self._live(start=True)
            step = getattr(K, self.name + "_step")
            if K is not self._K:
                step = _entry_point(step)
            if K is not self._K or self.plain:
                self._compiled_step = K, step
        acc_ok, mag_ok = acc is not None, mag is not None
        self._g[0] = gyr
        if acc_ok:
            self._a[0] = acc
        if mag_ok:
            self._m[0] = mag
        info, f = self._info, self.flags
        info[R.I_ACC_BAD] = info[R.I_MAG_BAD] = 0.0
        info[R.I_REASON] = R.R_GAP if f.reason else R.R_NONE  # the only reason set before a step is a gap's
        S, P, W = self._arrays(K)
        step(S, P, W, dt, self._g, self._a, self._m, 0, acc_ok, mag_ok, self.speed, info)
        if info[R.I_ACC_BAD]:
            f.accel_ignored = True
        if info[R.I_MAG_BAD]:
            f.mag_ignored = True
        if info[R.I_REASON] != R.R_NONE and info[R.I_REASON] != R.R_GAP:
            f.reason = self._reason(int(info[R.I_REASON]))
        self._state_flags(K)


def _entry_point(step):
    """The compiled step's machine code without numba's dispatch, which types every argument on
    each call (2-5 µs for the records, more than the step's work). Only for a step compiled for one
    signature, that of :meth:`KernelFilter._warm`'s call, whose argument types ``_step``'s are."""
    overloads = getattr(step, "overloads", {})
    return next(iter(overloads.values())).entry_point if len(overloads) == 1 else step


def _records(dtype) -> np.recarray:
    """One zeroed record of ``dtype``, as a record array (fields by attribute)."""
    return np.zeros(1, dtype).view(np.recarray)

"""An offline (acausal) estimate for recorded data: a forward and a backward pass, combined.

A causal filter knows only the past: at the start it has not converged yet, and after a magnetic
disturbance its heading has drifted and comes back with its correction time constant. A recording
can be read both ways. :func:`smooth` runs the filter forward, then again on the time-reversed
recording, and combines the two attitudes sample by sample (VQF's offline mode does the same in
spirit: D. Laidig and T. Seel, Information Fusion 91 (2023), section 4.4, ``offlineVQF``).

- Time reversal: the reversed recording's sample ``j`` is the original ``N − 1 − j`` at time
  ``t[-1] − t[N − 1 − j]``; its gyro reading is ``−ω`` of the step into it, which is the original
  step *out of* that sample, ``−gyr[N − j]`` (so the reversed pass is not a sample late, which
  costs accuracy in fast rotation). Specific force and field are unchanged. The reversed filter
  estimates the same body → NED attitude.
- Combination: a weighted mean of the two quaternions (``w q_f + (1 − w) q_b``, same hemisphere,
  normalised), with ``w = u_b / (u_f + u_b)`` from a heading "staleness" ``u`` of each pass: the
  time it has been without a trusted field, counted in its own direction of time, decaying with
  the filter's heading time constant (``TAU_HEADING``) once the field is trusted again, plus its own
  start-up (``START_S`` at its first sample). A sample is counted as disturbed where the field's
  norm is off the recording's median by more than ``mag_norm_th`` or its dip (taken with the forward
  pass's attitude) by more than ``mag_dip_th`` — the filter's own thresholds (VQF's 10 %, 10° for a
  filter without them). So inside and after a disturbance
  the pass that met it later (or not yet) is trusted more, and at either end the pass that has
  already converged.

- Drift taken out first (:func:`undrift`): through a disturbed stretch (gaps under ``MERGE_S``
  closed, widened by ``MARGIN_S``) both passes hold their heading on the gyro and drift, the
  forward from where it entered, the backward from where it left. At the stretch's far end the
  other pass is fresh, so the heading gap there is the drifting pass's error; each pass is turned
  back by it, grown linearly through the stretch (a constant drift: a gyro-bias error). This is
  what the magnet trials gain from (BROAD 31 2.54° → 1.76°, 34 2.76° → 1.85°).

Only the filter's public interface is used (``create``, ``run``, ``reset``): any registered filter
can be smoothed. Memory: a few (N, 4) arrays; time: two filter passes.
"""

from __future__ import annotations

import math

import numpy as np

from . import rotation as rot
from .fusion import create

TAU_HEADING = 9.0  # s: the default filter's tau_mag, how fast a heading comes back after a disturbance
START_S = 5.0  # s: a pass's staleness at its own first sample (it is converging)
FLOOR_S = 0.05  # s: keeps the weights finite where neither pass is stale
NORM_TH = 0.1  # share of the median field norm (a filter without mag_norm_th: VQF's)
DIP_TH = math.radians(10.0)  # (without mag_dip_th)
UNDRIFT = True  # take the drift through disturbed stretches out before combining
MERGE_S = 3.0  # s: disturbed stretches closer than this are one
MARGIN_S = 1.0  # s: and each is widened by this


def reverse(t, gyr, acc, mag=None):
    """The recording read backwards: (t, gyr, acc, mag) of the reversed pass (see the module)."""
    t = np.asarray(t, dtype=float)
    tb = t[-1] - t[::-1]
    g = -np.asarray(gyr, dtype=float)[::-1]
    gb = np.concatenate([g[:1], g[:-1]])
    ab = np.asarray(acc, dtype=float)[::-1]
    mb = None if mag is None else np.asarray(mag, dtype=float)[::-1]
    return tb, gb, ab, mb


def disturbed(q, mag, norm_th=NORM_TH, dip_th=DIP_TH):
    """Samples whose field is off the recording's typical one (norm by the share ``norm_th``, or dip
    with attitude q by ``dip_th`` rad)."""
    mag = np.asarray(mag, dtype=float)
    n = np.linalg.norm(mag, axis=1)
    ok = np.isfinite(n) & (n > 0)
    if not ok.any():
        return np.ones(len(mag), dtype=bool)
    h = rot.quat_rotate(q, np.where(ok[:, None], mag, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        dip = np.arcsin(np.clip(h[:, 2] / n, -1.0, 1.0))
    n0 = np.median(n[ok])
    d0 = np.median(dip[ok])
    return ~ok | (np.abs(n - n0) > norm_th * n0) | (np.abs(dip - d0) > dip_th)


def staleness(t, bad):
    """Seconds without a trusted field, in the order given (see the module); t increasing."""
    u = np.empty(len(t))
    s = START_S
    prev = t[0] if len(t) else 0.0
    for i in range(len(t)):
        dt = t[i] - prev
        if not (dt >= 0.0 and math.isfinite(dt)):
            dt = 0.0
        prev = t[i]
        s = s + dt if bad[i] else s * math.exp(-dt / TAU_HEADING)
        u[i] = s
    return u


def twist(q):
    """The rotation of q about the earth's vertical (NED down), rad: its swing-twist twist angle."""
    return 2.0 * np.arctan2(q[:, 3], q[:, 0])


def turn(q, angle):
    """q turned about the earth's vertical by ``angle`` (rad, per sample): Rz(angle) ⊗ q."""
    h = 0.5 * angle
    w, z = np.cos(h), np.sin(h)
    qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.column_stack([w * qw - z * qz, w * qx - z * qy, w * qy + z * qx, w * qz + z * qw])


def heading_gap(qf, qb):
    """Per sample, how far the forward pass's heading is turned from the backward's (rad)."""
    s = np.where(np.sum(qf * qb, axis=1) < 0.0, -1.0, 1.0)[:, None]
    r = rot.quat_multiply(qf, rot.quat_conjugate(s * qb))
    return (twist(r) + np.pi) % (2.0 * np.pi) - np.pi


def stretches(t, bad):
    """The disturbed samples as whole stretches: gaps shorter than MERGE_S closed, each stretch
    widened by MARGIN_S either side (the filters' own rejection starts and ends less sharply)."""
    bad = np.asarray(bad, dtype=bool).copy()
    idx = np.flatnonzero(bad)
    if len(idx) == 0:
        return bad
    gaps = np.flatnonzero(np.diff(idx) > 1)
    for g in gaps:
        a, b = idx[g], idx[g + 1]
        if t[b] - t[a] < MERGE_S:
            bad[a:b] = True
    lo = np.searchsorted(t, t[bad] - MARGIN_S)
    hi = np.searchsorted(t, t[bad] + MARGIN_S, side="right")
    mark = np.zeros(len(t) + 1, dtype=np.int64)
    np.add.at(mark, lo, 1)
    np.add.at(mark, hi, -1)
    return np.cumsum(mark[:-1]) > 0


def undrift(t, qf, qb, bad):
    """Through each disturbed stretch both passes hold their heading on the gyro alone and drift:
    the forward pass from where it entered, the backward pass from where it left. Where a stretch
    ends the other pass is fresh, so the gap there is the drifting pass's error; each pass's
    heading is turned back by that error, grown linearly over the stretch (a constant drift
    rate: a gyro-bias error)."""
    qf, qb = qf.copy(), qb.copy()
    n = len(t)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):  # bad[a:b]
        if a == 0 or b >= n or t[b] <= t[a - 1]:
            continue  # no fresh pass at one end
        gap = heading_gap(qf[[a - 1, b]], qb[[a - 1, b]])
        s = np.clip((t[a:b] - t[a - 1]) / (t[b] - t[a - 1]), 0.0, 1.0)
        qf[a:b] = turn(qf[a:b], -gap[1] * s)  # forward: the gap where it leaves is its error
        qb[a:b] = turn(qb[a:b], gap[0] * (1.0 - s))  # backward: the gap where it enters (−gap) is its
    return qf, qb


def combine(qf, qb, w):
    """Per-sample weighted mean of two attitudes, w the forward's weight."""
    s = np.where(np.sum(qf * qb, axis=1) < 0.0, -1.0, 1.0)[:, None]
    q = w[:, None] * qf + (1.0 - w[:, None]) * s * qb
    n = np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(n > 1e-9, q / np.where(n > 1e-9, n, 1.0), qf)


def _run(f, t, gyr, acc, mag, speed):
    return f.run(t, gyr, acc, mag, speed)  # a filter that takes no speed ignores it


def smooth(name, t, gyr, acc, mag=None, params=None, speed=None, **overrides):
    """The offline attitude (N, 4) of filter ``name`` on a recording: forward and backward passes
    combined (see the module). Same inputs as ``Filter.run``; ``speed`` (N,) m/s along body x
    (NaN: unknown) reaches filters with a centripetal correction, both ways."""
    t = np.asarray(t, dtype=float).reshape(-1)
    n = len(t)
    if n == 0:
        return np.empty((0, 4))
    f = create(name, params, **overrides)
    qf = _run(f, t, gyr, acc, mag, speed)
    tb, gb, ab, mb = reverse(t, gyr, acc, mag)
    sb = None if speed is None else np.asarray(speed, dtype=float)[::-1]
    qb = _run(create(name, params, **overrides), tb, gb, ab, mb, sb)[::-1]
    if mag is not None and getattr(f.params, "use_mag", True):
        p = f.params  # the filter's own thresholds where it has them
        bad = disturbed(qf, mag, getattr(p, "mag_norm_th", NORM_TH), math.radians(getattr(p, "mag_dip_th", 10.0)))
    else:
        bad = np.zeros(n, dtype=bool)
    finite = np.isfinite(t)
    tt = np.where(finite, t, np.nan)
    tt = np.fmax.accumulate(np.nan_to_num(tt, nan=-np.inf))  # times as the passes saw them: never backwards
    if UNDRIFT:
        bad = stretches(tt, bad)
    uf = staleness(tt, bad)
    ub = staleness((tt[-1] - tt)[::-1], bad[::-1])[::-1]
    w = (ub + FLOOR_S) / (uf + ub + 2.0 * FLOOR_S)
    ok = np.all(np.isfinite(qf), axis=1) & np.all(np.isfinite(qb), axis=1)
    if UNDRIFT and ok.all():
        qf, qb = undrift(tt, qf, qb, bad)
    out = combine(np.where(ok[:, None], qf, 0.0), np.where(ok[:, None], qb, 0.0), w)
    out[~ok] = np.where(np.all(np.isfinite(qf[~ok]), axis=1)[:, None], qf[~ok], qb[~ok])
    return out

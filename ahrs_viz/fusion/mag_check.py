"""The magnetic-disturbance check of the mahony and ekf kernels (issue 20), as the default filter
makes it ([VQF] magnetic disturbance rejection, ``decoupled_kernel.mag_update``).

The field's norm and dip in the earth frame are compared with a learned reference; outside
``NORM_TH`` (share of the norm) or ``DIP_TH`` the field is disturbed and the heading is not
corrected from it; it is trusted again after ``MIN_UNDIST`` within the thresholds, when the
reference follows it with ``REF_TAU``. The first field is the first reference. The thresholds are
the default filter's defaults.

Two departures, both because these filters carry the attitude the dip is measured with: the first
reference follows the field fully for ``FIRST_T`` (a filter started from a wrong attitude converges
meanwhile, and a reference taken at the wrong attitude would reject the right one afterwards); and
after ``MAX_REJECT`` of rejection in a row the field is trusted again with the reference left as it
was (VQF resumes slowed corrections then; the default filter also adopts a homogeneous new field as
the reference, which these filters do not), so the heading is never frozen for ever.

A filter's state record holds :data:`FIELDS`.
"""

from __future__ import annotations

import math

from ..jit import decorator

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit, _, COMPILED = decorator(_PLAIN)

NORM_TH = 0.1  # share of the reference norm (decoupled: mag_norm_th)
DIP_TH = math.radians(10.0)
MIN_UNDIST = 0.5  # s
MAX_REJECT = 60.0  # s
REF_TAU = 20.0  # s
FIRST_T = 5.0  # s

FIELDS = [
    ("mc_norm", "f8"),  # reference field norm (the magnetometer's unit; 0: none yet)
    ("mc_dip", "f8"),  # reference dip, rad
    ("mc_rejected", "f8"),  # s rejected in a row
    ("mc_undisturbed", "f8"),  # s within the thresholds in a row
    ("mc_since_first", "f8"),  # s since the first field
]


@_jit
def mag_check(s, h0, h1, h2, dt):
    """Is the earth-frame field h trusted? (updates the check's fields of the state record s)"""
    n = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
    if not n > 0.0:
        return False
    dip = math.asin(max(-1.0, min(1.0, h2 / n)))
    if s.mc_norm <= 0.0 or s.mc_since_first < FIRST_T:
        s.mc_norm, s.mc_dip, s.mc_rejected, s.mc_undisturbed = n, dip, 0.0, MIN_UNDIST
        s.mc_since_first += dt
        return True
    if abs(n - s.mc_norm) < NORM_TH * s.mc_norm and abs(dip - s.mc_dip) < DIP_TH:
        s.mc_undisturbed += dt
        if s.mc_undisturbed >= MIN_UNDIST:
            k = min(1.0, dt / REF_TAU)
            s.mc_norm += k * (n - s.mc_norm)
            s.mc_dip += k * (dip - s.mc_dip)
            s.mc_rejected = 0.0
            return True
        return False
    s.mc_undisturbed = 0.0
    s.mc_rejected += dt
    return s.mc_rejected >= MAX_REJECT

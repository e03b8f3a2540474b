"""The magnetic-disturbance check the default filter makes, for the other filters (issue 20).

As in the default filter ([VQF] magnetic disturbance rejection, ``decoupled_kernel.mag_update``): the
field's norm and dip in the earth frame are compared with a learned reference; outside
``NORM_TH`` (share of the norm) or ``DIP_TH`` the field is disturbed and the heading is not
corrected from it; it is trusted again after ``MIN_UNDISTURBED_T`` within the thresholds, when the
reference follows it with ``REF_TAU``; after ``MAX_REJECT_T`` of rejection in a row the field is
taken as the new reference (the heading is never frozen for ever). The first field is the first
reference. The thresholds are the default filter's defaults.

Two departures, both because these filters carry the attitude the dip is measured with: the first
reference follows the field fully for ``FIRST_T`` (a filter started from a wrong attitude
converges meanwhile, and a reference taken at the wrong attitude would reject the right one
afterwards); and after ``MAX_REJECT_T`` of rejection in a row the field is trusted again with the
reference left as it was (VQF resumes slowed corrections then; the default filter also adopts a
homogeneous new field as the reference, which these filters do not).

``check`` works on a float array ``ref`` of ``N_STATE`` (norm, dip, rejected s, undisturbed s, s
since the first field; norm 0: none yet), so the compiled twin (``kernels.mag_check``) keeps the
same state in the filter's state array.
"""

from __future__ import annotations

import math

NORM_TH = 0.1  # share of the reference norm (decoupled: mag_norm_th)
DIP_TH = math.radians(10.0)  # rad (mag_dip_th)
MIN_UNDISTURBED_T = 0.5  # s (mag_min_undisturbed_time)
MAX_REJECT_T = 60.0  # s (mag_max_rejection_time)
REF_TAU = 20.0  # s (mag_ref_tau)
FIRST_T = 5.0  # s (mag_new_first_time): the first reference follows the field fully this long
N_STATE = 5


def check(ref, h, dt) -> bool:
    """Is the field ``h`` (earth frame, any unit) trusted? Updates ``ref`` in place."""
    n = math.sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2])
    if not n > 0.0:
        return False
    dip = math.asin(max(-1.0, min(1.0, h[2] / n)))
    if ref[0] <= 0.0 or ref[4] < FIRST_T:
        ref[0], ref[1], ref[2], ref[3] = n, dip, 0.0, MIN_UNDISTURBED_T
        ref[4] += dt
        return True
    if abs(n - ref[0]) < NORM_TH * ref[0] and abs(dip - ref[1]) < DIP_TH:
        ref[3] += dt
        if ref[3] >= MIN_UNDISTURBED_T:
            k = min(1.0, dt / REF_TAU)
            ref[0] += k * (n - ref[0])
            ref[1] += k * (dip - ref[1])
            ref[2] = 0.0
            return True
        return False
    ref[3] = 0.0
    ref[2] += dt
    return ref[2] >= MAX_REJECT_T

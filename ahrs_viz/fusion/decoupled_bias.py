"""The default filter's gyro-bias estimate: a Kalman filter on the bias b (body, rad/s) with
covariance ``bias_P``, a random walk between samples, updated at rest from the low-passed gyro
(H = I) and in motion from the inclination correction (H = the low-passed horizontal rows of
R(q6)) [VQF rest and motion bias estimation]; stages of :func:`.decoupled_kernel.step`, on its
state and parameter records (:data:`.decoupled_kernel.DECOUPLED_STATE`).

Compiled or plain like the kernel module that asks for it (:func:`ahrs_viz.jit.kernel_module`).
"""

from __future__ import annotations

from ..jit import decorator

_PLAIN = globals().get("_PLAIN", False)  # set by load_plain() before this source runs
_jit = decorator(_PLAIN)[0]


@_jit
def bias_rest_update(s, z0, z1, z2, r):
    """Kalman update of the bias with a direct measurement z (H = I, variance r) [VQF rest bias]."""
    P = s.bias_P
    # A = P + r I, symmetric 3x3; K = P A⁻¹
    a00 = P[0, 0] + r
    a01 = P[0, 1]
    a02 = P[0, 2]
    a11 = P[1, 1] + r
    a12 = P[1, 2]
    a22 = P[2, 2] + r
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    inv = (c00 / det, c01 / det, c02 / det, c01 / det, c11 / det, c12 / det, c02 / det, c12 / det, c22 / det)
    K = (gain_row(P, inv, 0), gain_row(P, inv, 1), gain_row(P, inv, 2))
    b = s.bias
    e0 = z0 - b[0]
    e1 = z1 - b[1]
    e2 = z2 - b[2]
    for i in range(3):
        b[i] += K[i][0] * e0 + K[i][1] * e1 + K[i][2] * e2
    # P ← (I − K) P, kept symmetric
    Pn = (cov_row(P, K[0], 0), cov_row(P, K[1], 1), cov_row(P, K[2], 2))
    for i in range(3):
        for j in range(3):
            P[i, j] = 0.5 * (Pn[i][j] + Pn[j][i])


@_jit
def gain_row(P, inv, i):
    """Row i of K = P A⁻¹ (inv: A⁻¹ by rows)."""
    return (
        P[i, 0] * inv[0] + P[i, 1] * inv[3] + P[i, 2] * inv[6],
        P[i, 0] * inv[1] + P[i, 1] * inv[4] + P[i, 2] * inv[7],
        P[i, 0] * inv[2] + P[i, 1] * inv[5] + P[i, 2] * inv[8],
    )


@_jit
def cov_row(P, k, i):
    """Row i of (I − K) P, k: row i of K."""
    return (
        P[i, 0] - (k[0] * P[0, 0] + k[1] * P[1, 0] + k[2] * P[2, 0]),
        P[i, 1] - (k[0] * P[0, 1] + k[1] * P[1, 1] + k[2] * P[2, 1]),
        P[i, 2] - (k[0] * P[0, 2] + k[1] * P[1, 2] + k[2] * P[2, 2]),
    )


@_jit
def bias_motion_update(s, y0, y1, h0, h1, h2, h3, h4, h5, r):
    """Kalman update with two measurements y = H b (H: 2x3, rows (h0, h1, h2), (h3, h4, h5),
    variance r each)."""
    P, b = s.bias_P, s.bias
    # P Hᵀ (3x2): t_i0, t_i1
    t00 = P[0, 0] * h0 + P[0, 1] * h1 + P[0, 2] * h2
    t01 = P[0, 0] * h3 + P[0, 1] * h4 + P[0, 2] * h5
    t10 = P[1, 0] * h0 + P[1, 1] * h1 + P[1, 2] * h2
    t11 = P[1, 0] * h3 + P[1, 1] * h4 + P[1, 2] * h5
    t20 = P[2, 0] * h0 + P[2, 1] * h1 + P[2, 2] * h2
    t21 = P[2, 0] * h3 + P[2, 1] * h4 + P[2, 2] * h5
    # A = H P Hᵀ + r I (2x2), its inverse
    a00 = h0 * t00 + h1 * t10 + h2 * t20 + r
    a01 = h0 * t01 + h1 * t11 + h2 * t21
    a11 = h3 * t01 + h4 * t11 + h5 * t21 + r
    rdet = 1.0 / (a00 * a11 - a01 * a01)
    i00 = a11 * rdet
    i01 = -a01 * rdet
    i11 = a00 * rdet
    e0 = y0 - (h0 * b[0] + h1 * b[1] + h2 * b[2])
    e1 = y1 - (h3 * b[0] + h4 * b[1] + h5 * b[2])
    t = ((t00, t01), (t10, t11), (t20, t21))
    K = (
        (t00 * i00 + t01 * i01, t00 * i01 + t01 * i11),
        (t10 * i00 + t11 * i01, t10 * i01 + t11 * i11),
        (t20 * i00 + t21 * i01, t20 * i01 + t21 * i11),
    )
    for i in range(3):
        b[i] += K[i][0] * e0 + K[i][1] * e1
    # P ← P − K H P (K H P = K (P Hᵀ)ᵀ), kept symmetric
    for i in range(3):
        for j in range(i, 3):
            v = P[i, j] - 0.5 * ((K[i][0] * t[j][0] + K[i][1] * t[j][1]) + (K[j][0] * t[i][0] + K[j][1] * t[i][1]))
            P[i, j] = v
            P[j, i] = v


@_jit
def bias_clip(s, p):
    c = p.bias_clip
    b = s.bias
    for i in range(3):
        if b[i] > c:
            b[i] = c
        elif b[i] < -c:
            b[i] = -c

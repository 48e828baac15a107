"""sRGB to CIE Lab and CIEDE2000 for the fused metric pass (:mod:`._metric_kernels`).

ΔE follows colour-science (sRGB decoding, the sRGB matrix, CIE Lab with the D65 white point,
``delta_E(method="CIE 2000")``) in float64, with one rewrite that leaves every value equal up
to rounding: the hue difference term and the mean hue are taken from the unit hue vectors of
the two colours (ΔH' = sqrt(C'1 C'2) |u1 - u2| with the sign of u1 x u2; the mean hue is the
direction of u1 + u2, the bisector of the shorter arc, which is what colour-science's case
rules pick), and T's four cosines from the mean hue's cosine and sine by the multiple-angle
formulas. That needs one ``atan2``, one ``exp`` and one ``sin`` per pixel instead of two
``atan2`` and seven cosines and sines, and none where the mean hue is below 115 degrees (R_T
is then below rounding). Colours whose bisector is poorly defined (hues within 1e-3 rad of
opposite) take colour-science's own angle rules. Where libm would be called (``pow`` in sRGB decoding
and Lab's cube root; R_T's ``atan2``, ``exp`` and ``sin``) the kernels use Newton's method
or polynomials instead, accurate to a few ulp (below): a call costs 20-40 ns and keeps LLVM
from vectorising the loop around it. Per pixel the result is within 1e-11 of
colour-science's on random colours (the tests allow 1e-9, tests/test_metrics_fused.py).
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit

# colour-science's sRGB decoding threshold (its eotf_inverse_sRGB(0.0031308)), matrix and
# D65 white (xy = 0.3127, 0.3290 as XYZ with Y = 1).
SRGB_THRESHOLD = 12.92 * 0.0031308
M00, M01, M02 = 0.4124, 0.3576, 0.1805
M10, M11, M12 = 0.2126, 0.7152, 0.0722
M20, M21, M22 = 0.0193, 0.1192, 0.9505
WHITE_X = 0.3127 / 0.3290
WHITE_Z = (1.0 - 0.3127 - 0.3290) / 0.3290
_LAB_EPS = (24.0 / 116.0) ** 3
_LAB_K = 841.0 / 108.0
_LAB_OFF = 16.0 / 116.0
_P25_7 = 25.0**7
_RAD = math.pi / 180.0
_DEG = 180.0 / math.pi
_COS30, _SIN30 = math.cos(30.0 * _RAD), math.sin(30.0 * _RAD)
_COS6, _SIN6 = math.cos(6.0 * _RAD), math.sin(6.0 * _RAD)
_COS63, _SIN63 = math.cos(63.0 * _RAD), math.sin(63.0 * _RAD)
# Below this squared length of u1 + u2 (hues within 1e-3 rad of opposite) the bisector's
# direction loses precision: the angle rules take over.
_OPPOSITE = 1e-6
# For a mean hue in [0, 115) degrees, ((h - 275) / 25)^2 > 40: R_T = -sin(2 Δθ) R_C is below
# 1e-17, and R_T ΔC'/S_C ΔH'/S_H below a quarter of the last bit of the sum it is added to.
_COS_NO_RT = math.cos(115.0 * _RAD)


# sRGB decoding and the cube root without libm's pow (20-40 ns a call, and a call keeps a
# loop from vectorising): Newton's method for x^(-1/5) and x^(-1/3), multiplications only,
# from a polynomial first guess (Chebyshev interpolation, coefficients lowest power first)
# on a range reduced by exact powers of two. Four and three steps take the guess's relative
# error (2.4e-2, 4.7e-3) below 1e-17; what is left is rounding, a few ulp (decoding within
# 4e-15 of float64 pow on its whole range, the cube root 2e-15, tests/test_metrics_fused.py).
_INV_CBRT_C = (
    2.7987868607689044,
    -8.860647053263454,
    22.93195748750401,
    -33.09656863353663,
    24.29086083768184,
    -7.065834424342358,
)  # t^(-1/3) on [1/8, 1.0002]
_INV_5TH_C = (
    2.204012419937259,
    -9.206834617867964,
    40.39344302231424,
    -99.31309154753087,
    133.27585067055918,
    -91.39852781114332,
    25.047509226774896,
)  # a^(-1/5) on [1/32, 1]


@njit(error_model="numpy")
def clip01(v):
    """``v`` as float64 clipped to [0, 1]."""
    v = np.float64(v)
    return 0.0 if v < 0.0 else (1.0 if v > 1.0 else v)


@njit(error_model="numpy")
def _fifth_root(a):
    """a^(1/5) for a in [1/1024, 1]."""
    small = a < 1.0 / 32.0
    a = a * 32.0 if small else a
    c = _INV_5TH_C
    r = (((((c[6] * a + c[5]) * a + c[4]) * a + c[3]) * a + c[2]) * a + c[1]) * a + c[0]
    for _ in range(4):
        r2 = r * r
        r = r * (6.0 - a * (r2 * r2 * r)) * 0.2
    r2 = r * r
    v = a * (r2 * r2)
    return v * 0.5 if small else v


@njit(error_model="numpy")
def _cbrt(t):
    """t^(1/3) for t in [1/512, 1.0002]."""
    s1 = t < 0.125
    t = t * 8.0 if s1 else t
    s2 = t < 0.125
    t = t * 8.0 if s2 else t
    c = _INV_CBRT_C
    r = ((((c[5] * t + c[4]) * t + c[3]) * t + c[2]) * t + c[1]) * t + c[0]
    for _ in range(3):
        r = r * (4.0 - t * (r * r * r)) * (1.0 / 3.0)
    v = t * (r * r)
    v = v * 0.5 if s2 else v
    return v * 0.5 if s1 else v


@njit(error_model="numpy")
def _decode(v):
    """sRGB decoding of ``v`` in [0, 1]: ((v + 0.055) / 1.055)^2.4 = a a^(1/5) with a = u^2
    above the threshold (both branches computed: the loop stays branch-free)."""
    u = (v + 0.055) / 1.055
    a = u * u
    p = a * _fifth_root(a)
    return v / 12.92 if v <= SRGB_THRESHOLD else p


@njit(error_model="numpy")
def _f(t):
    """CIE 1976 f(t) for t in [0, 1.0002] (XYZ over the white of a colour in [0, 1]^3)."""
    y = _cbrt(min(max(t, 1.0 / 512.0), 1.0002))
    return y if t > _LAB_EPS else _LAB_K * t + _LAB_OFF


@njit(error_model="numpy", inline="always")
def lab(r, g, b):
    """sRGB-encoded (r, g, b) in [0, 1] -> CIE Lab (D65), colour-science's chain."""
    lr, lg, lb = _decode(r), _decode(g), _decode(b)
    fx = _f((M00 * lr + M01 * lg + M02 * lb) / WHITE_X)
    fy = _f(M10 * lr + M11 * lg + M12 * lb)
    fz = _f((M20 * lr + M21 * lg + M22 * lb) / WHITE_Z)
    return 116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)


@njit(error_model="numpy")
def lab_row(x, lum, a, b):
    """Lab of the interleaved RGB row ``x`` (clipped to [0, 1] here) into planes L, a, b.
    A function of its own: inlined into a kernel's row loop, LLVM no longer vectorises it."""
    for j in range(lum.shape[0]):
        lum[j], a[j], b[j] = lab(clip01(x[3 * j]), clip01(x[3 * j + 1]), clip01(x[3 * j + 2]))


@njit(error_model="numpy")
def _pow7(x):
    x2 = x * x
    return x2 * x2 * x2 * x


@njit(error_model="numpy")
def _hue_deg(b, ap):
    """colour-science's hue angle in [0, 360): 0 for a' = b = 0."""
    if b == 0.0 and ap == 0.0:
        return 0.0
    h = math.atan2(b, ap) * _DEG
    return h + 360.0 if h < 0.0 else h


@njit(error_model="numpy")
def _hue_terms_by_angles(ap1, b1, ap2, b2, cprod):
    """(ΔH', mean hue in degrees) by colour-science's case rules on hue angles."""
    h1 = _hue_deg(b1, ap1)
    h2 = _hue_deg(b2, ap2)
    dh = h2 - h1
    if cprod == 0.0:
        dh = 0.0
    elif dh > 180.0:
        dh -= 360.0
    elif dh < -180.0:
        dh += 360.0
    d_big_h = 2.0 * math.sqrt(cprod) * math.sin(dh * 0.5 * _RAD)
    hsum = h1 + h2
    if cprod == 0.0:
        hbar = hsum
    elif abs(h1 - h2) <= 180.0:
        hbar = hsum * 0.5
    elif hsum < 360.0:
        hbar = (hsum + 360.0) * 0.5
    else:
        hbar = (hsum - 360.0) * 0.5
    return d_big_h, hbar


@njit(error_model="numpy", inline="always")
def _hue_weight(ch, sh):
    """CIEDE2000's T from the mean hue's cosine ``ch`` and sine ``sh``: its four cosines by
    the multiple-angle formulas (no trigonometric call)."""
    c2h = ch * ch - sh * sh
    s2h = 2.0 * sh * ch
    c3h = ch * c2h - sh * s2h
    s3h = sh * c2h + ch * s2h
    c4h = c2h * c2h - s2h * s2h
    s4h = 2.0 * s2h * c2h
    t = (
        1.0
        - 0.17 * (ch * _COS30 + sh * _SIN30)
        + 0.24 * c2h
        + 0.32 * (c3h * _COS6 - s3h * _SIN6)
        - 0.20 * (c4h * _COS63 + s4h * _SIN63)
    )
    return t


@njit(error_model="numpy")
def ciede2000(l1, a1, b1, l2, a2, b2, c2):
    """CIEDE2000 ΔE of Lab colours 1 and 2 (``c2`` = chroma of colour 2, hypot(a2, b2))."""
    c1 = math.sqrt(a1 * a1 + b1 * b1)
    c7 = _pow7((c1 + c2) * 0.5)
    g = 0.5 * (1.0 - math.sqrt(c7 / (c7 + _P25_7)))
    ap1 = (1.0 + g) * a1
    ap2 = (1.0 + g) * a2
    cp1 = math.sqrt(ap1 * ap1 + b1 * b1)
    cp2 = math.sqrt(ap2 * ap2 + b2 * b2)
    cprod = cp1 * cp2
    hbar = -1.0  # the mean hue in degrees, found below only where R_T needs it
    if cprod == 0.0:
        d_big_h = 0.0
        # the mean hue is h1 + h2 with an achromatic colour's hue 0: the other's hue
        hx, hy = (ap1, b1) if cp1 != 0.0 else (ap2, b2)
        n = math.sqrt(hx * hx + hy * hy)
        ch, sh = (1.0, 0.0) if n == 0.0 else (hx / n, hy / n)
    else:
        u1x, u1y = ap1 / cp1, b1 / cp1
        u2x, u2y = ap2 / cp2, b2 / cp2
        sx, sy = u1x + u2x, u1y + u2y
        n2 = sx * sx + sy * sy
        if n2 < _OPPOSITE:
            d_big_h, hbar = _hue_terms_by_angles(ap1, b1, ap2, b2, cprod)
            ch, sh = math.cos(hbar * _RAD), math.sin(hbar * _RAD)
        else:
            dx, dy = u1x - u2x, u1y - u2y
            d_big_h = math.sqrt(cprod * (dx * dx + dy * dy))
            if u1x * u2y - u1y * u2x < 0.0:  # sin(h2 - h1) < 0
                d_big_h = -d_big_h
            n = math.sqrt(n2)
            ch, sh = sx / n, sy / n
    t = _hue_weight(ch, sh)
    cp_bar = (cp1 + cp2) * 0.5
    l50 = ((l1 + l2) * 0.5 - 50.0) ** 2
    s_l = 1.0 + 0.015 * l50 / math.sqrt(20.0 + l50)
    s_c = 1.0 + 0.045 * cp_bar
    s_h = 1.0 + 0.015 * cp_bar * t
    ql, qc, qh = (l2 - l1) / s_l, (cp2 - cp1) / s_c, d_big_h / s_h
    if sh >= 0.0 and ch > _COS_NO_RT:
        r_t = 0.0  # mean hue below 115 degrees: |R_T| < 1e-17, below rounding in the sum
    else:
        if hbar < 0.0:
            hbar = _hue_deg(sh, ch)
        q = (hbar - 275.0) / 25.0
        d_theta = 30.0 * math.exp(-(q * q))
        cb7 = _pow7(cp_bar)
        r_c = 2.0 * math.sqrt(cb7 / (cb7 + _P25_7))
        r_t = -math.sin(2.0 * d_theta * _RAD) * r_c
    return math.sqrt(max(ql * ql + qc * qc + qh * qh + r_t * qc * qh, 0.0))


# -- ΔE over a row, vectorised -------------------------------------------------------------
# R_T's atan2, exp and sin as polynomials, so that LLVM vectorises the row loop (libm calls
# stop it): the angle of a unit vector by an odd polynomial on [-tan(pi/8), tan(pi/8)]
# (Chebyshev interpolation of atan(t)/t in t^2, within 7e-16 rad of math.atan); exp(-y) for
# y in [0, 40] as exp(-y/64)^64 by Taylor to x^19/19!; sin on [0, pi/3] by Taylor to
# x^19/19!. R_T to 1e-13, far below what it can move ΔE by.
_ATAN_C = (
    1.0000000000000002,
    -0.3333333333329467,
    0.1999999998647968,
    -0.14285713018650445,
    0.11111056873805933,
    -0.0908963078261168,
    0.0767426110692613,
    -0.06508854136539335,
    0.05030155788624033,
    -0.025345761550124298,
)
_TAN_PI_8 = math.tan(math.pi / 8.0)
_ATAN_C = _ATAN_C[::-1]
_EXP_C = tuple((-1.0) ** k / math.factorial(k) for k in range(19, -1, -1))  # two _poly10
_SIN_C = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(9, -1, -1))


@njit(error_model="numpy")
def _poly10(c, x):
    """sum c[k] x^(9 - k) by Horner's rule, written out: a loop here (even one numba unrolls
    with a switch) would keep the row loop that calls it from vectorising."""
    v = c[0] * x + c[1]
    v = v * x + c[2]
    v = v * x + c[3]
    v = v * x + c[4]
    v = v * x + c[5]
    v = v * x + c[6]
    v = v * x + c[7]
    v = v * x + c[8]
    return v * x + c[9]


@njit(error_model="numpy")
def _angle_deg(c, s):
    """The angle of the unit vector (c, s) in degrees, in [0, 360) (``_hue_deg``'s range)."""
    ax, ay = abs(c), abs(s)
    t = min(ax, ay) / max(ax, ay)
    big = t > _TAN_PI_8
    t = (t - 1.0) / (t + 1.0) if big else t
    a = t * _poly10(_ATAN_C, t * t) + (0.25 * math.pi if big else 0.0)
    a = 0.5 * math.pi - a if ay > ax else a
    a = math.pi - a if c < 0.0 else a
    a = 2.0 * math.pi - a if s < 0.0 else a
    return a * _DEG


@njit(error_model="numpy")
def _exp_neg(y):
    """exp(-y) for y in [0, 40]."""
    x = y * (1.0 / 64.0)
    x10 = x * x
    x10 = x10 * x10 * x
    x10 = x10 * x10
    p = _poly10(_EXP_C[:10], x) * x10 + _poly10(_EXP_C[10:], x)
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    return p * p


@njit(error_model="numpy")
def _sin(x):
    """sin(x) for x in [0, pi/3]."""
    return x * _poly10(_SIN_C, x * x)


@njit(error_model="numpy")
def ciede2000_row(l1, a1, b1, lab2, de, redo):
    """:func:`ciede2000` of colours (l1, a1, b1)[j] and ``lab2[:, j]`` (L, a, b, chroma) into
    ``de[j]``, branch-free so that the loop vectorises; ``redo[j]`` is set where the hues are
    within 1e-3 rad of opposite, which the caller recomputes with :func:`ciede2000`."""
    for j in range(de.shape[0]):
        la, aa, ba = l1[j], a1[j], b1[j]
        lb, ab, bb = lab2[0, j], lab2[1, j], lab2[2, j]
        c1 = math.sqrt(aa * aa + ba * ba)
        c7 = _pow7((c1 + lab2[3, j]) * 0.5)
        g = 0.5 * (1.0 - math.sqrt(c7 / (c7 + _P25_7)))
        ap1 = (1.0 + g) * aa
        ap2 = (1.0 + g) * ab
        cp1 = math.sqrt(ap1 * ap1 + ba * ba)
        cp2 = math.sqrt(ap2 * ap2 + bb * bb)
        cprod = cp1 * cp2
        chromatic = cprod != 0.0
        u1x, u1y = ap1 / cp1, ba / cp1
        u2x, u2y = ap2 / cp2, bb / cp2
        sx, sy = u1x + u2x, u1y + u2y
        n2 = sx * sx + sy * sy
        dx, dy = u1x - u2x, u1y - u2y
        d_big_h = math.sqrt(cprod * (dx * dx + dy * dy))
        d_big_h = -d_big_h if u1x * u2y - u1y * u2x < 0.0 else d_big_h
        n = math.sqrt(n2)
        # achromatic: the other colour's hue (or 0)
        hx = ap1 if cp1 != 0.0 else ap2
        hy = ba if cp1 != 0.0 else bb
        na = math.sqrt(hx * hx + hy * hy)
        ch = sx / n if chromatic else (hx / na if na != 0.0 else 1.0)
        sh = sy / n if chromatic else (hy / na if na != 0.0 else 0.0)
        d_big_h = d_big_h if chromatic else 0.0
        redo[j] = chromatic & (n2 < _OPPOSITE)
        t = _hue_weight(ch, sh)
        cp_bar = (cp1 + cp2) * 0.5
        l50 = ((la + lb) * 0.5 - 50.0) ** 2
        s_l = 1.0 + 0.015 * l50 / math.sqrt(20.0 + l50)
        s_c = 1.0 + 0.045 * cp_bar
        s_h = 1.0 + 0.015 * cp_bar * t
        ql, qc, qh = (lb - la) / s_l, (cp2 - cp1) / s_c, d_big_h / s_h
        q = (_angle_deg(ch, sh) - 275.0) / 25.0
        d_theta = 30.0 * _exp_neg(min(q * q, 40.0))
        cb7 = _pow7(cp_bar)
        r_c = 2.0 * math.sqrt(cb7 / (cb7 + _P25_7))
        r_t = 0.0 if (sh >= 0.0) & (ch > _COS_NO_RT) else -_sin(2.0 * d_theta * _RAD) * r_c
        de[j] = math.sqrt(max(ql * ql + qc * qc + qh * qh + r_t * qc * qh, 0.0))

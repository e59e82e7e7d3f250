"""sin and cos in plain IEEE arithmetic, the same bits on every x86-64 (numba).

glibc picks its sin/cos/sincos at load time by CPU (an FMA build on AVX2 + FMA machines, an
SSE2 one elsewhere); the two round ~1 in 1000 arguments differently (docs/reproducibility.md),
which a chaotic run amplifies. This is fdlibm's (FreeBSD msun) k_sin.c / k_cos.c on
[-pi/4, pi/4] after a Cody-Waite reduction by pi/2 in three parts: +, -, *, / only, which
numba without fastmath neither fuses nor reorders. Error below 1 ulp; |x| up to 1e6 rad
(beyond: NaN, as for NaN and inf).
"""

from __future__ import annotations

import math

from numba import njit

_INV_PIO2 = 6.36619772367581382433e-01
#: pi/2 in three parts, each with its tail: (pio2_1, pio2_1t), (pio2_2, pio2_2t), (pio2_3, pio2_3t)
_PIO2 = (
    (1.57079632673412561417e00, 6.07710050650619224932e-11),
    (6.07710050630396597660e-11, 2.02226624879595063154e-21),
    (2.02226624871116645580e-21, 8.47842766036889956997e-32),
)
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_X_MAX = 1e6


@njit(cache=True, inline="always")
def _ksin(x, y):
    """sin(x + y), |x + y| <= pi/4, y the tail of the reduced argument (fdlibm __kernel_sin)."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    if y == 0.0:
        return x + v * (_S1 + z * r)
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@njit(cache=True, inline="always")
def _kcos(x, y):
    """cos(x + y), |x + y| <= pi/4 (fdlibm __kernel_cos)."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@njit(cache=True)
def sincos(x):
    """(sin x, cos x) of an angle x (rad)."""
    if not abs(x) <= _X_MAX:
        return math.nan, math.nan
    fn = math.floor(x * _INV_PIO2 + 0.5)
    if fn == 0.0:
        y0, y1 = x, 0.0
    else:  # fdlibm's __ieee754_rem_pio2, medium range: another part of pi/2 while r - w cancels bits
        j = math.frexp(x)[1]
        r = x - fn * _PIO2[0][0]
        w = fn * _PIO2[0][1]
        y0 = r - w
        for k in (1, 2):
            if j - math.frexp(y0)[1] <= (16 if k == 1 else 49):
                break
            t = r
            w = fn * _PIO2[k][0]
            r = t - w
            w = fn * _PIO2[k][1] - ((t - r) - w)
            y0 = r - w
        y1 = (r - y0) - w
    q = int(fn) & 3
    s, c = _ksin(y0, y1), _kcos(y0, y1)
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s

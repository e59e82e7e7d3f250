"""pymgran's own sin/cos (the reference kernel) and expm1 (the damping factors of both engines):
accurate, and the same bits whichever libm path glibc takes."""

import os
import subprocess
import sys

import numpy as np
from numba import njit

from pymgran.engines.portable_math import sincos
from pymgran.physics.freefall import EXPM1_SERIES_MAX, expm1

#: glibc's libm as on a CPU without AVX2 and FMA (its SSE2 sin/cos/exp: docs/reproducibility.md)
NO_FMA = "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4"


@njit(cache=True)
def _many(x):
    out = np.empty((2, x.size))
    for i in range(x.size):
        out[0, i], out[1, i] = sincos(x[i])
    return out


def _angles():
    """Random angles, a rod's angle as the kernel steps it, multiples of pi/2 and tiny ones."""
    rng = np.random.default_rng(1)
    near = np.arange(-500, 500) * (np.pi / 2)
    return np.concatenate(
        [
            rng.uniform(-10, 10, 40000),
            rng.uniform(-1e6, 1e6, 5000),
            np.cumsum(np.full(20000, -5.3e-6)),
            near,
            near + rng.uniform(-1e-9, 1e-9, near.size),
            rng.uniform(-1e-8, 1e-8, 500),
            [0.0, -0.0, 1e-300],
        ]
    )


def _rates():
    """k dt of damping factors: random, and spread over decades (ldexp, not geomspace: that calls libm)."""
    rng = np.random.default_rng(2)
    r = np.concatenate(
        [rng.uniform(0, EXPM1_SERIES_MAX, 40000), np.ldexp(rng.uniform(0.5, 1.0, 4000), rng.integers(-990, -4, 4000))]
    )
    return np.concatenate([r, -r])


def _both():
    return np.vstack([_many(_angles()).ravel(), np.resize(expm1(_rates()), 2 * _angles().size)])


def test_expm1_is_within_one_and_a_half_ulp():
    x = _rates()
    got = expm1(x).astype(np.longdouble)
    ref = np.expm1(x.astype(np.longdouble))
    assert np.max(np.abs(got - ref) / np.spacing(np.abs(ref).astype(np.float64))) < 1.5
    assert np.array_equal(expm1(np.array([0.5, -3.0])), np.expm1([0.5, -3.0]))  # beyond the series: libm's


def test_sincos_is_within_one_ulp():
    x = _angles()
    got = _many(x)
    xl = x.astype(np.longdouble)
    for row, ref in ((got[0], np.sin(xl)), (got[1], np.cos(xl))):
        ulp = np.spacing(np.abs(ref).astype(np.float64)).astype(np.longdouble)
        assert np.max(np.abs(row.astype(np.longdouble) - ref) / ulp) < 1.0


def test_sincos_outside_its_range_is_nan():
    for x in (np.nan, np.inf, -np.inf, 2e6):
        assert all(np.isnan(sincos(x)))
    assert all(np.isfinite(sincos(1e6))) and all(np.isfinite(sincos(-1e6)))


def test_sincos_and_expm1_give_the_same_bits_on_the_other_libm_path(tmp_path):
    code = (
        "import sys, numpy as np; sys.path.insert(0, sys.argv[1]); import test_portable_math as t; "
        "np.save(sys.argv[2], t._both())"
    )
    env = dict(os.environ, GLIBC_TUNABLES=NO_FMA)
    subprocess.run(
        [sys.executable, "-c", code, os.path.dirname(__file__), str(tmp_path / "there.npy")], env=env, check=True
    )
    assert np.array_equal(np.load(tmp_path / "there.npy"), _both())

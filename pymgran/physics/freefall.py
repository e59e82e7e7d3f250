"""Exact motion of a body under gravity and linear wall damping, m dv/dt = m g - beta v.

With k = beta / m and the terminal speed v_inf = g / k:
    v(t) = v_inf + (v0 - v_inf) exp(-k t)
    y(t) = v_inf t + (v0 - v_inf) (1 - exp(-k t)) / k      (distance fallen, v0 = 0 at release)
Both engines use these to skip the fall through the empty cell, and the pymunk
engine uses the one-step form to apply wall damping exactly for any dt.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

#: |x| up to which expm1 is the series (1/16: the 12th term is below 1e-20 of the sum)
EXPM1_SERIES_MAX = 1.0 / 16.0
_INV_FACTORIALS = tuple(1.0 / math.factorial(n) for n in range(1, 12))


def expm1(x):
    """exp(x) - 1: for |x| <= EXPM1_SERIES_MAX its Taylor series to x^11 by Horner (+ and *
    only: the same bits on every CPU, error ~1 ulp; libm's expm1 rounds ~1 argument in 2000
    differently by CPU, docs/reproducibility.md), libm's beyond."""
    x = np.asarray(x, dtype=float)
    p = np.full_like(x, _INV_FACTORIALS[-1])
    for c in _INV_FACTORIALS[-2::-1]:
        p = p * x + c
    return np.where(np.abs(x) <= EXPM1_SERIES_MAX, p * x, np.expm1(x))


def relax_factor(k, dt):
    """phi(k dt) = (1 - exp(-k dt)) / (k dt), which -> 1 as k -> 0 (numpy-safe)."""
    x = np.asarray(k, dtype=float) * dt
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(x > 1e-12, -expm1(-x) / np.where(x > 1e-12, x, 1.0), 1.0 - 0.5 * x)
    return out


def damped_velocity(v0, g, k, t):
    """Velocity (downward positive) after time t from v0 under gravity g and decay rate k."""
    if k == 0:
        return v0 + g * t
    v_inf = g / k
    return v_inf + (v0 - v_inf) * math.exp(-k * t)


def damped_distance(g, k, t):
    """Distance fallen from rest after time t."""
    if k == 0:
        return 0.5 * g * t * t
    v_inf = g / k
    return v_inf * t - v_inf * (-math.expm1(-k * t)) / k


def fall_speed(height_m: float, g: float, k: float) -> tuple[float, float]:
    """(speed, duration) after falling height_m from rest: the exact damped solution."""
    if height_m <= 0:
        return 0.0, 0.0
    if k == 0:
        return math.sqrt(2 * g * height_m), math.sqrt(2 * height_m / g)
    # y(t) is increasing and y(t) >= height at the undamped time * (1 + k t) bound
    t_hi = math.sqrt(2 * height_m / g)
    while damped_distance(g, k, t_hi) < height_m:
        t_hi *= 2
    t = brentq(lambda s: damped_distance(g, k, s) - height_m, 0.0, t_hi, xtol=1e-15, rtol=1e-15)
    return damped_velocity(0.0, g, k, t), t

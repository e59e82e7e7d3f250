"""Normal contact of the soft-sphere reference engine: Hertz spring + linear dashpot.

For a pair with overlap delta > 0 (m) and approach speed v_n = d(delta)/dt (m/s,
> 0 while the bodies close in)::

    F = max(0, k_n delta^1.5 + alpha v_n),   k_n = (4/3) E* sqrt(R*)   (N, N m^-1.5)
    1/E* = (1 - nu1^2)/E1 + (1 - nu2^2)/E2,  1/R* = 1/R1 + 1/R2,  m* = m1 m2 / (m1 + m2)

(a flat wall: R2 = m2 = inf). alpha (kg/s) is a constant per material pair.
:func:`normal_force` is the one compiled copy of this law: the reference
engine's kernel, :func:`binary_collision` and :func:`hertz_force` call it. Elastic Hertz theory:
t_c = C (m*^2 / (R* E*^2 v))^(1/5), C = 2.8683, delta_max = (15 m* v^2 / (16 E*
sqrt(R*)))^(2/5). Source: Hertz theory as in the study (soft-sphere DEM with a
Hertz spring and a linear dashpot); the constants are derived in docs/model.md.
Limits: head-on normal contacts only; the restitution of this law is not a
constant (it rises with the impact speed); clamp=False (attraction allowed at
the end of a contact) exists for comparison only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np
from numba import njit, vectorize

__all__ = [
    "HERTZ_TIME_INTEGRAL",
    "HERTZ_CONTACT_TIME_CONSTANT",
    "CollisionResult",
    "effective_modulus",
    "effective_radius",
    "effective_mass",
    "hertz_stiffness",
    "stiffness",
    "normal_force",
    "hertz_force",
    "hertz_contact_time",
    "hertz_max_overlap",
    "binary_collision",
    "restitution",
    "alpha_for_restitution",
    "stable_time_step",
    "stability_bound_dt",
]

#: I = int_0^1 dx / sqrt(1 - x^(5/2)) = (2/5) sqrt(pi) Gamma(2/5) / Gamma(9/10) = 1.47163759...
HERTZ_TIME_INTEGRAL = 0.4 * math.sqrt(math.pi) * math.gamma(0.4) / math.gamma(0.9)

#: C in t_c = C (m*^2 / (R* E*^2 v))^(1/5);  C = 2 I (15/16)^(2/5) = 2.86826570...
HERTZ_CONTACT_TIME_CONSTANT = 2.0 * HERTZ_TIME_INTEGRAL * (15.0 / 16.0) ** 0.4

# Safety caps of the collision integrator.
_MAX_CONTACT_TIMES = 200.0  # give up (unclamped: "stuck") after this many Hertz times
_MAX_STEPS = 4_000_000
_DASHPOT_DT_FRACTION = 0.05  # dt <= this * m*/alpha, keeps the explicit dashpot stable


# --------------------------------------------------------------------------- validation


def _fail(name: str, rule: str, value) -> None:
    raise ValueError(f"{name} must be {rule} (got {value!r})")


def _first_bad(arr: np.ndarray, bad: np.ndarray):
    return arr[bad].flat[0].item() if arr.ndim else arr.item()


def _as_array(name: str, value) -> np.ndarray:
    if isinstance(value, bool) or isinstance(value, np.bool_):
        _fail(name, "a real number, not a bool", value)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        _fail(name, "a real number or array of real numbers", value)
    return arr


def _check(name: str, value, *, low: float, low_open: bool, allow_inf: bool) -> np.ndarray:
    """Validate ``value`` (scalar or array) against ``low < x`` / ``low <= x`` and finiteness."""
    arr = _as_array(name, value)
    if allow_inf:
        rule = f"a number in {'(' if low_open else '['}{low:g}, inf]"
    else:
        rule = f"a finite number {'>' if low_open else '>='} {low:g}"
    bad = np.isnan(arr) | (arr <= low if low_open else arr < low)
    if not allow_inf:
        bad |= np.isinf(arr)
    if np.any(bad):
        _fail(name, rule, _first_bad(arr, bad))
    return arr


def _pos(name, value, allow_inf=False):
    return _check(name, value, low=0.0, low_open=True, allow_inf=allow_inf)


def _nonneg(name, value):
    return _check(name, value, low=0.0, low_open=False, allow_inf=False)


def _finite(name, value) -> np.ndarray:
    arr = _as_array(name, value)
    bad = ~np.isfinite(arr)
    if np.any(bad):
        _fail(name, "a finite real number", _first_bad(arr, bad))
    return arr


def _scalar(name, value, checker, **kw) -> float:
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        _fail(name, "a real number (scalar)", value)
    return float(checker(name, value, **kw))


def _check_bool(name, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        _fail(name, "True or False", value)
    return bool(value)


def _out(x: np.ndarray):
    """Return a Python float for 0-d results, else the array."""
    return float(x) if np.ndim(x) == 0 else x


def _not_both_inf(n1, a1, n2, a2) -> None:
    both = np.isinf(a1) & np.isinf(a2)
    if np.any(both):
        raise ValueError(f"{n1} and {n2} must not both be inf (at most one body may be a wall)")


# --------------------------------------------------------------------------- pair quantities


def effective_modulus(E1, nu1, E2, nu2):
    """E* with 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2 [Pa].

    E in (0, inf] (inf = rigid body, not both); nu in (-1, 0.5].
    """
    E1a = _pos("E1", E1, allow_inf=True)
    E2a = _pos("E2", E2, allow_inf=True)
    _not_both_inf("E1", E1a, "E2", E2a)
    nus = []
    for name, nu in (("nu1", nu1), ("nu2", nu2)):
        a = _as_array(name, nu)
        bad = ~((a > -1.0) & (a <= 0.5))  # also catches NaN
        if np.any(bad):
            _fail(name, "a Poisson ratio in (-1, 0.5]", _first_bad(a, bad))
        nus.append(a)
    with np.errstate(divide="ignore"):
        inv = (1.0 - nus[0] ** 2) / E1a + (1.0 - nus[1] ** 2) / E2a
    return _out(1.0 / inv)


def effective_radius(R1, R2):
    """R* with 1/R* = 1/R1 + 1/R2 [m]. R in (0, inf]; inf = flat wall (not both)."""
    R1a = _pos("R1", R1, allow_inf=True)
    R2a = _pos("R2", R2, allow_inf=True)
    _not_both_inf("R1", R1a, "R2", R2a)
    return _out(1.0 / (1.0 / R1a + 1.0 / R2a))


def effective_mass(m1, m2):
    """m* = m1 m2 / (m1 + m2) [kg]. m in (0, inf]; inf = immovable wall (not both)."""
    m1a = _pos("m1", m1, allow_inf=True)
    m2a = _pos("m2", m2, allow_inf=True)
    _not_both_inf("m1", m1a, "m2", m2a)
    return _out(1.0 / (1.0 / m1a + 1.0 / m2a))


@njit(cache=True, inline="always")
def stiffness(E_star, R_star):
    """k_n = (4/3) E* sqrt(R*) [N m^-1.5], compiled, unvalidated (the engines' copy)."""
    return 4.0 / 3.0 * E_star * math.sqrt(R_star)


@vectorize(["float64(float64, float64)"], cache=True)
def _stiffness_ufunc(E_star, R_star):
    return stiffness(E_star, R_star)


def hertz_stiffness(E_star, R_star):
    """k_n = (4/3) E* sqrt(R*) [N m^-1.5], so that F_elastic = k_n delta^1.5 (validated)."""
    E = _pos("E_star", E_star)
    R = _pos("R_star", R_star)
    return _out(np.asarray(_stiffness_ufunc(E, R)))


# --------------------------------------------------------------------------- force


@njit(cache=True, inline="always")
def normal_force(k_n, alpha, delta, v_n, clamp=True):
    """The contact law, compiled: F = k_n delta^1.5 + alpha v_n [N], 0 for delta <= 0,
    and clamped at 0 (no attraction) unless clamp is False.

    k_n [N m^-1.5], alpha [kg/s], delta: overlap [m], v_n: approach speed d(delta)/dt [m/s].
    No validation (the engine calls it per pair and step): use :func:`hertz_force` from Python.
    """
    if delta <= 0.0:
        return 0.0
    f = k_n * delta * math.sqrt(delta) + alpha * v_n
    if clamp and f < 0.0:
        f = 0.0
    return f


@vectorize(["float64(float64, float64, float64, float64, boolean)"], cache=True)
def _normal_force_ufunc(delta, v_n, k_n, alpha, clamp):
    return normal_force(k_n, alpha, delta, v_n, clamp)


def hertz_force(delta, rel_normal_speed, k_n, alpha, clamp=True):
    """:func:`normal_force` on validated, broadcast numpy arrays [N] (positive = repulsive).

    delta: overlap [m], any finite value; no force where delta <= 0.
    rel_normal_speed: approach speed d(delta)/dt [m/s] (> 0 approaching, < 0 separating).
    k_n: Hertz stiffness > 0 [N m^-1.5]; alpha: dashpot >= 0 [kg/s].
    clamp: True -> max(0, elastic + dashpot) (no attraction); False -> raw sum.
    """
    d = _finite("delta", delta)
    v = _finite("rel_normal_speed", rel_normal_speed)
    k = _pos("k_n", k_n)
    a = _nonneg("alpha", alpha)
    clamp = _check_bool("clamp", clamp)
    return _out(np.asarray(_normal_force_ufunc(d, v, k, a, clamp)))


# --------------------------------------------------------------------------- Hertz theory


def _overlap_from_k(m, k, v):
    """delta_max = (5 m v^2 / (4 k))^(2/5) for F = k delta^1.5."""
    return (1.25 * m * v * v / k) ** 0.4


def _time_from_k(m, k, v):
    return 2.0 * HERTZ_TIME_INTEGRAL * _overlap_from_k(m, k, v) / v


def hertz_contact_time(m_star, R_star, E_star, v):
    """Elastic Hertz contact duration [s]:

    t_c = C (m*^2 / (R* E*^2 v))^(1/5),  C = HERTZ_CONTACT_TIME_CONSTANT = 2.8682657
    (= (4/5)(15/16)^(2/5) sqrt(pi) Gamma(2/5)/Gamma(9/10)). v: impact speed > 0.
    """
    m = _pos("m_star", m_star)
    R = _pos("R_star", R_star)
    E = _pos("E_star", E_star)
    u = _pos("v", v)
    return _out(HERTZ_CONTACT_TIME_CONSTANT * (m * m / (R * E * E * u)) ** 0.2)


def hertz_max_overlap(m_star, R_star, E_star, v):
    """Elastic maximum overlap [m]: (15 m* v^2 / (16 E* sqrt(R*)))^(2/5)."""
    m = _pos("m_star", m_star)
    R = _pos("R_star", R_star)
    E = _pos("E_star", E_star)
    u = _pos("v", v)
    return _out((15.0 * m * u * u / (16.0 * E * np.sqrt(R))) ** 0.4)


# --------------------------------------------------------------------------- binary collision


@njit(cache=True)
def _collide_kernel(m, k, alpha, v0, dt, clamp, max_steps, record, t_rec, x_rec, u_rec, f_rec):
    """Velocity Verlet for m x'' = -F(x, u_half), from x=0, u=v0 until x <= 0 again.

    Returns (n_steps, separated, t_exit, u_exit, x_max, t_xmax, f_max, t_force_end).
    """
    x = 0.0
    u = v0
    f0 = alpha * v0  # right limit at touch-down: the dashpot acts at once
    a = -f0 / m
    t = 0.0
    x_max = 0.0
    t_xmax = 0.0
    f_max = f0
    t_force_end = -1.0
    if record:
        t_rec[0] = 0.0
        x_rec[0] = 0.0
        u_rec[0] = v0
        f_rec[0] = f0
    for n in range(1, max_steps + 1):
        u_half = u + 0.5 * a * dt
        x_new = x + u_half * dt
        t_new = n * dt
        f = normal_force(k, alpha, x_new, u_half, clamp)
        if t_force_end < 0.0 and f <= 0.0:
            t_force_end = t_new
        a_new = -f / m
        u_new = u_half + 0.5 * a_new * dt
        if record:
            t_rec[n] = t_new
            x_rec[n] = x_new
            u_rec[n] = u_new
            f_rec[n] = f
        if f > f_max:
            f_max = f
        if x_new > x_max:
            x_max = x_new
            t_xmax = t_new
        if x_new <= 0.0:
            # lift-off inside this step: linear interpolation of the zero crossing,
            # and the force of step n acts only up to it (not over the whole step)
            s = x / (x - x_new)
            t_exit = t + s * dt
            u_exit = u + a * s * dt
            if record:
                u_rec[n] = u_exit
            return n, True, t_exit, u_exit, x_max, t_xmax, f_max, t_force_end
        x = x_new
        u = u_new
        a = a_new
        t = t_new
    return max_steps, False, math.inf, u, x_max, t_xmax, f_max, t_force_end


@dataclass(frozen=True)
class CollisionResult:
    """Outcome of :func:`binary_collision` (all SI).

    restitution: -u_out / v (0 if the unclamped pair never separated).
    contact_duration: time with overlap > 0 (inf if not separated).
    force_duration: time until the normal force first drops to zero (<= contact_duration;
        equal for alpha = 0; clamped: from there on the bodies coast apart).
    max_overlap, time_of_max_overlap, max_force: extremes over the contact.
    separated: False if the overlap was still > 0 after 200 Hertz contact times
        (or 4e6 steps). In practice only unclamped, overdamped contacts, which stick:
        the overlap then creeps to zero in infinite time.
    dt, n_steps: integration step and number of steps taken.
    t, delta, delta_dot, force: the trajectory (full-step velocity) if record=True, else None.
    """

    restitution: float
    contact_duration: float
    force_duration: float
    max_overlap: float
    time_of_max_overlap: float
    max_force: float
    separated: bool
    clamp: bool
    dt: float
    n_steps: int
    t: np.ndarray | None = None
    delta: np.ndarray | None = None
    delta_dot: np.ndarray | None = None
    force: np.ndarray | None = None


def _check_steps(name, value, minimum) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        _fail(name, f"an integer >= {minimum}", value)
    return int(value)


def binary_collision(m_star, k_n, alpha, v, clamp=True, steps_per_contact=2000, *, record=False):
    """Simulate one head-on contact of the 1D relative motion m* x'' = -F (x = overlap).

    Starts at first touch (x = 0, approach speed v > 0) and runs until the overlap
    returns to zero. Velocity Verlet with the half-step velocity in the dashpot
    (docs/model.md); dt = (elastic Hertz contact time at v) / steps_per_contact,
    reduced to 0.05 m*/alpha when the dashpot is very strong.

    m_star > 0 [kg], k_n > 0 [N m^-1.5], alpha >= 0 [kg/s], v > 0 [m/s],
    steps_per_contact integer >= 10. record=True also returns the trajectory.
    """
    m = _scalar("m_star", m_star, _pos)
    k = _scalar("k_n", k_n, _pos)
    al = _scalar("alpha", alpha, _nonneg)
    u0 = _scalar("v", v, _pos)
    clamp = _check_bool("clamp", clamp)
    steps = _check_steps("steps_per_contact", steps_per_contact, 10)
    record = _check_bool("record", record)

    t_c = _time_from_k(m, k, u0)
    dt = t_c / steps
    if al > 0.0:
        dt = min(dt, _DASHPOT_DT_FRACTION * m / al)
    max_steps = int(min(_MAX_STEPS, math.ceil(_MAX_CONTACT_TIMES * t_c / dt)))
    nrec = max_steps + 1 if record else 1
    recs = [np.empty(nrec) for _ in range(4)]
    n, sep, t_exit, u_exit, x_max, t_xmax, f_max, t_fend = _collide_kernel(
        m, k, al, u0, dt, clamp, max_steps, record, *recs
    )
    if t_fend < 0.0:
        t_fend = math.inf
    traj = {}
    if record:
        traj = dict(t=recs[0][: n + 1], delta=recs[1][: n + 1], delta_dot=recs[2][: n + 1], force=recs[3][: n + 1])
    return CollisionResult(
        restitution=max(0.0, -u_exit / u0) if sep else 0.0,
        contact_duration=t_exit if sep else math.inf,
        force_duration=min(t_fend, t_exit),
        max_overlap=x_max,
        time_of_max_overlap=t_xmax,
        max_force=f_max,
        separated=bool(sep),
        clamp=clamp,
        dt=dt,
        n_steps=int(n),
        **traj,
    )


def restitution(m_star, k_n, alpha, v, clamp=True, *, steps_per_contact=2000):
    """Normal coefficient of restitution e = -u_out/v of the Hertz + dashpot contact."""
    return binary_collision(m_star, k_n, alpha, v, clamp, steps_per_contact).restitution


def alpha_for_restitution(m_star, k_n, e_target, v, clamp=True, *, steps_per_contact=2000, rtol=1e-9):
    """Dashpot alpha [kg/s] giving restitution e_target at impact speed v (brentq root).

    e_target in (0, 1] (1 -> alpha = 0). Uses the same integrator and clamp
    convention as :func:`restitution`, so the result round-trips.
    """
    m = _scalar("m_star", m_star, _pos)
    k = _scalar("k_n", k_n, _pos)
    u0 = _scalar("v", v, _pos)
    clamp = _check_bool("clamp", clamp)
    if (
        isinstance(e_target, bool)
        or not isinstance(e_target, (Real, np.floating))
        or not (0.0 < float(e_target) <= 1.0)
    ):
        _fail("e_target", "a restitution coefficient in (0, 1]", e_target)
    e_target = float(e_target)
    if e_target == 1.0:
        return 0.0
    from scipy.optimize import brentq

    def g(al):
        return restitution(m, k, al, u0, clamp, steps_per_contact=steps_per_contact) - e_target

    # natural scale: critical damping of the contact linearised at the maximum overlap
    k_eff = 1.5 * k * math.sqrt(_overlap_from_k(m, k, u0))
    hi = 0.5 * math.sqrt(m * k_eff)
    lo = 0.0
    for _ in range(60):
        if g(hi) < 0.0:
            break
        lo, hi = hi, 2.0 * hi
    else:
        raise ValueError(f"e_target = {e_target!r} is too small to reach with a finite alpha")
    return float(brentq(g, lo, hi, rtol=rtol, xtol=1e-300))


# --------------------------------------------------------------------------- time steps


def stable_time_step(m_star, R_star, E_star, v_max, steps_per_contact=20):
    """Default engine dt [s]: hertz_contact_time(m*, R*, E*, v_max) / steps_per_contact.

    t_c decreases with speed and stiffness, so call it for the stiffest pair at the
    largest expected impact speed and use the minimum over pairs (e.g. steel-steel
    in jets: ~13 us at 1.7 m/s -> 0.65 us at 20 steps).
    """
    if isinstance(steps_per_contact, bool):
        _fail("steps_per_contact", "a number > 0", steps_per_contact)
    s = _pos("steps_per_contact", steps_per_contact)
    return _out(hertz_contact_time(m_star, R_star, E_star, v_max) / s)


def stability_bound_dt(m_star, k_n, delta_max):
    """Velocity-Verlet stability limit [s]: 2/omega, omega = sqrt(1.5 k_n sqrt(delta_max)/m*).

    1.5 k_n sqrt(delta_max) is the tangent stiffness dF/d(delta) at the largest
    overlap (e.g. hertz_max_overlap at v_max). A hard ceiling; use
    stable_time_step for accuracy.
    """
    m = _pos("m_star", m_star)
    k = _pos("k_n", k_n)
    d = _pos("delta_max", delta_max)
    k_eff = 1.5 * k * np.sqrt(d)
    return _out(2.0 / np.sqrt(k_eff / m))

"""Tests of pymgran.physics.contact: Hertz + linear-dashpot normal contact law."""

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from pymgran.physics import contact as c

# Materials (the study's). All spheres d = 4.7 mm; Poisson ratio 0.3.
R_BEAD = 4.7e-3 / 2
NU = 0.3
EPS = dict(m=1.69e-6, E=5e6)
STEEL = dict(m=0.44e-3, E=200e9)


def pair(a, b):
    m = c.effective_mass(a["m"], b["m"])
    R = c.effective_radius(R_BEAD, R_BEAD)
    E = c.effective_modulus(a["E"], NU, b["E"], NU)
    return m, R, E, c.hertz_stiffness(E, R)


EPS_EPS = pair(EPS, EPS)
STEEL_EPS = pair(STEEL, EPS)
STEEL_STEEL = pair(STEEL, STEEL)


# ----------------------------------------------------------------- constants / pair quantities


def test_contact_time_constant_matches_quadrature():
    integral = quad(lambda x: 1.0 / math.sqrt(1.0 - x**2.5), 0.0, 1.0)[0]
    assert c.HERTZ_TIME_INTEGRAL == pytest.approx(integral, rel=1e-10)
    assert c.HERTZ_CONTACT_TIME_CONSTANT == pytest.approx(2 * integral * (15 / 16) ** 0.4, rel=1e-10)
    closed = 0.8 * (15 / 16) ** 0.4 * math.sqrt(math.pi) * math.gamma(0.4) / math.gamma(0.9)
    assert c.HERTZ_CONTACT_TIME_CONSTANT == pytest.approx(closed, rel=1e-12)
    assert round(c.HERTZ_CONTACT_TIME_CONSTANT, 3) == 2.868


def test_effective_quantities():
    m, R, E, k = EPS_EPS
    assert m == pytest.approx(1.69e-6 / 2)
    assert R == pytest.approx(R_BEAD / 2)
    assert E == pytest.approx(5e6 / (2 * (1 - NU**2)))
    assert k == pytest.approx(4 / 3 * E * math.sqrt(R))
    # walls / rigid bodies
    assert c.effective_radius(R_BEAD, math.inf) == pytest.approx(R_BEAD)
    assert c.effective_mass(1e-3, math.inf) == pytest.approx(1e-3)
    assert c.effective_modulus(5e6, NU, math.inf, NU) == pytest.approx(5e6 / (1 - NU**2))
    # symmetric and vectorised
    assert c.effective_mass(2.0, 3.0) == pytest.approx(c.effective_mass(3.0, 2.0))
    out = c.effective_radius(np.array([1e-3, 2e-3]), np.array([1e-3, math.inf]))
    np.testing.assert_allclose(out, [5e-4, 2e-3])


def test_max_overlap_from_energy_balance():
    m, R, E, k = EPS_EPS
    for v in (0.5, 2.0):
        d = c.hertz_max_overlap(m, R, E, v)
        assert 0.4 * k * d**2.5 == pytest.approx(0.5 * m * v * v, rel=1e-12)


# ----------------------------------------------------------------- force


def test_hertz_force_vectorised_and_clamped():
    k, alpha = 1e5, 0.01
    delta = np.array([-1e-5, 0.0, 1e-5, 2e-5, 2e-5])
    speed = np.array([1.0, 1.0, -3.0, -0.1, 0.5])
    elastic = k * np.maximum(delta, 0) ** 1.5
    raw = np.where(delta > 0, elastic + alpha * speed, 0.0)
    np.testing.assert_allclose(c.hertz_force(delta, speed, k, alpha, clamp=False), raw)
    np.testing.assert_allclose(c.hertz_force(delta, speed, k, alpha), np.maximum(raw, 0.0))
    assert c.hertz_force(delta, speed, k, alpha, clamp=False)[2] < 0  # attraction when unclamped
    assert isinstance(c.hertz_force(1e-5, 0.0, k, 0.0), float)
    assert c.hertz_force(1e-5, 0.0, k, 0.0) == pytest.approx(k * 1e-5**1.5)


@settings(max_examples=50, deadline=None)
@given(
    delta=st.floats(-1e-3, 1e-3),
    speed=st.floats(-10, 10),
    alpha=st.floats(0, 1),
)
def test_hertz_force_properties(delta, speed, alpha):
    k = 1e5
    fc = c.hertz_force(delta, speed, k, alpha, clamp=True)
    fu = c.hertz_force(delta, speed, k, alpha, clamp=False)
    assert fc >= 0.0 and fc >= fu
    if delta <= 0:
        assert fc == 0.0 and fu == 0.0


# ----------------------------------------------------------------- elastic collisions


@pytest.mark.parametrize("v", [0.5, 2.0])
@pytest.mark.parametrize("pr", [EPS_EPS, STEEL_STEEL], ids=["EPS-EPS", "steel-steel"])
def test_elastic_collision_matches_hertz(v, pr):
    m, R, E, k = pr
    res = c.binary_collision(m, k, 0.0, v, record=True)
    assert res.separated
    assert res.contact_duration == pytest.approx(c.hertz_contact_time(m, R, E, v), rel=1e-2)
    assert res.max_overlap == pytest.approx(c.hertz_max_overlap(m, R, E, v), rel=1e-2)
    assert abs(res.restitution - 1.0) < 1e-4
    assert res.force_duration == pytest.approx(res.contact_duration, rel=1e-3)
    energy = 0.5 * m * res.delta_dot**2 + 0.4 * k * np.maximum(res.delta, 0.0) ** 2.5
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 1e-6
    # actually much tighter than the 1% asked for
    assert res.contact_duration == pytest.approx(c.hertz_contact_time(m, R, E, v), rel=1e-5)


def test_contact_times_match_paper_scales():
    for v in (1.0, 1.72, 2.0):
        for pr in (EPS_EPS, STEEL_EPS):
            m, R, E, _ = pr
            assert c.hertz_contact_time(m, R, E, v) == pytest.approx(1e-4, rel=0.2)
        m, R, E, _ = STEEL_STEEL
        assert c.hertz_contact_time(m, R, E, v) == pytest.approx(13e-6, rel=0.2)


# ----------------------------------------------------------------- dissipative collisions


def test_restitution_decreases_with_alpha():
    m, _, _, k = EPS_EPS
    alphas = [0.0, 1e-3, 3e-3, 6e-3, 1e-2, 2e-2]
    for clamp in (True, False):
        es = [c.restitution(m, k, a, 1.0, clamp) for a in alphas]
        assert es[0] == pytest.approx(1.0, abs=1e-4)
        assert all(e1 > e2 for e1, e2 in zip(es, es[1:])), (clamp, es)


def test_restitution_increases_with_speed():
    m, _, _, k = EPS_EPS
    for clamp in (True, False):
        es = [c.restitution(m, k, 8e-3, v, clamp) for v in (0.2, 0.5, 1.0, 2.0, 5.0)]
        assert all(e1 < e2 for e1, e2 in zip(es, es[1:])), (clamp, es)


def test_clamped_restitution_exceeds_unclamped():
    for m, _, _, k in (EPS_EPS, STEEL_EPS):
        for alpha in (2e-3, 8e-3, 2e-2):
            rc = c.binary_collision(m, k, alpha, 1.0, clamp=True)
            ru = c.binary_collision(m, k, alpha, 1.0, clamp=False)
            assert rc.restitution > ru.restitution
            assert rc.force_duration < rc.contact_duration  # coasting apart after F hits 0


def test_eps_statement_unclamped_half_vs_clamped():
    """alpha with e = 0.50 unclamped (EPS-EPS, 1 m/s) gives e ~ 0.57 when clamped."""
    m, _, _, k = EPS_EPS
    alpha = c.alpha_for_restitution(m, k, 0.5, 1.0, clamp=False)
    assert alpha == pytest.approx(8.83e-3, rel=5e-3)
    assert c.restitution(m, k, alpha, 1.0, clamp=False) == pytest.approx(0.5, abs=1e-6)
    assert c.restitution(m, k, alpha, 1.0, clamp=True) == pytest.approx(0.573, abs=2e-3)


@pytest.mark.parametrize("clamp", [True, False])
@pytest.mark.parametrize("e", [0.3, 0.8])
def test_alpha_for_restitution_round_trip(e, clamp):
    m, _, _, k = STEEL_EPS
    alpha = c.alpha_for_restitution(m, k, e, 1.72, clamp=clamp)
    assert alpha > 0
    assert c.restitution(m, k, alpha, 1.72, clamp) == pytest.approx(e, abs=1e-6)


def test_alpha_for_restitution_edges():
    m, _, _, k = EPS_EPS
    assert c.alpha_for_restitution(m, k, 1.0, 1.0) == 0.0
    for bad in (0.0, -0.1, 1.2, math.nan):
        with pytest.raises(ValueError, match=r"e_target .*\(0, 1\]"):
            c.alpha_for_restitution(m, k, bad, 1.0)


def test_unclamped_overdamped_contact_sticks_clamped_does_not():
    m, _, _, k = EPS_EPS
    ru = c.binary_collision(m, k, 0.05, 1.0, clamp=False)
    assert not ru.separated and ru.restitution == 0.0 and ru.contact_duration == math.inf
    rc = c.binary_collision(m, k, 0.05, 1.0, clamp=True)
    assert rc.separated and 0.0 < rc.restitution < 0.2


def test_restitution_converged_in_dt():
    m, _, _, k = EPS_EPS
    for clamp in (True, False):
        e2000 = c.restitution(m, k, 8.8e-3, 1.0, clamp, steps_per_contact=2000)
        e8000 = c.restitution(m, k, 8.8e-3, 1.0, clamp, steps_per_contact=8000)
        assert abs(e2000 - e8000) < 1e-4


def test_binary_collision_is_fast():
    m, _, _, k = EPS_EPS
    c.binary_collision(m, k, 5e-3, 1.0)  # warm-up (numba compilation)
    t0 = time.perf_counter()
    for _ in range(10):
        c.binary_collision(m, k, 5e-3, 1.0)
    assert (time.perf_counter() - t0) / 10 < 0.05


# ----------------------------------------------------------------- time steps


def test_stable_time_step_and_bound():
    m, R, E, k = STEEL_STEEL
    v = 1.72
    dt = c.stable_time_step(m, R, E, v)
    assert dt == pytest.approx(c.hertz_contact_time(m, R, E, v) / 20)
    assert c.stable_time_step(m, R, E, v, steps_per_contact=40) == pytest.approx(dt / 2)
    d = c.hertz_max_overlap(m, R, E, v)
    bound = c.stability_bound_dt(m, k, d)
    assert bound == pytest.approx(2.0 / math.sqrt(1.5 * k * math.sqrt(d) / m))
    assert dt < bound < c.hertz_contact_time(m, R, E, v)
    # the study's dt = 5 us resolves EPS contacts (~20 steps) but not steel-steel ones
    assert c.hertz_contact_time(*EPS_EPS[:3], v) / 5e-6 > 15
    assert c.hertz_contact_time(m, R, E, v) / 5e-6 < 4
    # 20 steps per contact is still a decent elastic collision
    assert c.binary_collision(m, k, 0.0, v, steps_per_contact=20).restitution == pytest.approx(1, abs=1e-2)


# ----------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: c.effective_modulus(-5e6, 0.3, 5e6, 0.3), "E1"),
        (lambda: c.effective_modulus(5e6, 0.3, 5e6, 0.7), "nu2"),
        (lambda: c.effective_modulus(math.inf, 0.3, math.inf, 0.3), "E1"),
        (lambda: c.effective_radius(0.0, 1e-3), "R1"),
        (lambda: c.effective_radius(1e-3, math.nan), "R2"),
        (lambda: c.effective_mass(1e-3, -1.0), "m2"),
        (lambda: c.hertz_stiffness(0.0, 1e-3), "E_star"),
        (lambda: c.hertz_force(math.nan, 0.0, 1e5, 0.0), "delta"),
        (lambda: c.hertz_force(1e-5, math.inf, 1e5, 0.0), "rel_normal_speed"),
        (lambda: c.hertz_force([1e-5, 2e-5], 0.0, [1e5, -1.0], 0.0), "k_n"),
        (lambda: c.hertz_force(1e-5, 0.0, 1e5, -0.1), "alpha"),
        (lambda: c.hertz_force(1e-5, 0.0, 1e5, 0.1, clamp="yes"), "clamp"),
        (lambda: c.hertz_contact_time(1e-6, 1e-3, 1e6, 0.0), "v"),
        (lambda: c.hertz_max_overlap(-1e-6, 1e-3, 1e6, 1.0), "m_star"),
        (lambda: c.binary_collision(1e-6, 1e5, 0.0, -1.0), "v"),
        (lambda: c.binary_collision(1e-6, 1e5, math.nan, 1.0), "alpha"),
        (lambda: c.binary_collision(1e-6, 1e5, 0.0, 1.0, steps_per_contact=5), "steps_per_contact"),
        (lambda: c.restitution(1e-6, 0.0, 0.0, 1.0), "k_n"),
        (lambda: c.stable_time_step(1e-6, 1e-3, 1e6, 1.0, steps_per_contact=0), "steps_per_contact"),
        (lambda: c.stability_bound_dt(1e-6, 1e5, 0.0), "delta_max"),
    ],
)
def test_bad_inputs_raise_one_line_value_error(call, name):
    with pytest.raises(ValueError) as info:
        call()
    msg = str(info.value)
    assert msg.startswith(name + " ") and "\n" not in msg
    assert "must" in msg


def test_one_compiled_law_for_the_engine_and_the_collision_integrator():
    """normal_force is the law: the reference kernel imports this very function, and
    the vectorised hertz_force and the binary-collision integrator agree with it."""
    from pymgran.engines import reference_kernel

    assert reference_kernel.normal_force is c.normal_force
    k, alpha = 1e5, 0.02
    for delta, vn, clamp in [
        (1e-5, 0.3, True),
        (1e-5, -5.0, True),
        (1e-5, -5.0, False),
        (0.0, 1.0, True),
        (-1e-6, 1.0, False),
    ]:
        want = max(0.0, k * delta**1.5 + alpha * vn) if clamp else k * max(delta, 0) ** 1.5 + alpha * vn
        if delta <= 0:
            want = 0.0
        assert c.normal_force(k, alpha, delta, vn, clamp) == pytest.approx(want, rel=1e-12, abs=1e-300)
        assert c.hertz_force(delta, vn, k, alpha, clamp) == c.normal_force(k, alpha, delta, vn, clamp)
    # the integrator's recorded forces are the law at its overlaps (alpha = 0: no speed term)
    m, _, _, kn = EPS_EPS
    res = c.binary_collision(m, kn, 0.0, 1.0, steps_per_contact=50, record=True)
    assert all(f == c.normal_force(kn, 0.0, d, 0.0) for f, d in zip(res.force[1:], res.delta[1:]))

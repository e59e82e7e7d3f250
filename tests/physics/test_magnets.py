"""Tests for pymgran.physics.magnets: closed-form bending stiffness vs direct dipole sums."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pymgran.physics import magnets
from pymgran.physics.magnets import (
    BENDING_COEFF_LOCAL,
    BENDING_COEFF_NEAREST,
    BENDING_COEFF_RING,
    MU0,
    ZETA3,
    chain_bending_stiffness,
    critical_damping_rotary,
    dipole_chain_energy,
    dipole_moment,
    joint_rotary_stiffness,
)

D = 4.7e-3  # m, magnet diameter
BR = 1.3  # T, N42 remanence
M_BEAD = 0.48e-3  # kg
G = 9.81


# --------------------------------------------------------------------------- geometry
def arc_chain(n: int, curvature: float, d: float = D, m: float = 1.0):
    """n touching beads (chord d) on an arc of curvature 1/R, moments tangent."""
    if curvature == 0.0:
        x = np.arange(n) * d
        return np.c_[x, np.zeros(n)], np.c_[np.full(n, m), np.zeros(n)]
    radius = 1.0 / curvature
    phi = 2.0 * math.asin(curvature * d / 2.0)
    a = (np.arange(n) - (n - 1) / 2.0) * phi
    pos = np.c_[radius * np.sin(a), -radius * np.cos(a)]
    mom = m * np.c_[np.cos(a), np.sin(a)]
    return pos, mom


def ring_chain(n: int, d: float = D, m: float = 1.0):
    """Closed ring of n touching beads, moments tangent. Returns pos, mom, curvature."""
    radius = d / (2.0 * math.sin(math.pi / n))
    a = 2.0 * math.pi * np.arange(n) / n
    pos = radius * np.c_[np.cos(a), np.sin(a)]
    mom = m * np.c_[-np.sin(a), np.cos(a)]
    return pos, mom, 1.0 / radius


def b_closed(coeff: float, d: float = D, br: float = BR) -> float:
    m = dipole_moment(d, br)
    return coeff * MU0 * m**2 / (math.pi * d**2)


# --------------------------------------------------------------------------- basics
def test_dipole_moment_value():
    m = dipole_moment(D, BR)
    assert m == pytest.approx(BR / MU0 * math.pi * D**3 / 6.0, rel=1e-12)
    assert m == pytest.approx(0.05624, rel=1e-3)


def test_default_magnet_numbers():
    b = chain_bending_stiffness(D, BR)
    k = joint_rotary_stiffness(D, BR)
    assert b == pytest.approx(8.605e-6, rel=1e-3)
    assert k == pytest.approx(b / D, rel=1e-12)
    assert k == pytest.approx(1.831e-3, rel=1e-3)
    # closed form in terms of Br and d only
    assert b == pytest.approx(ZETA3 * math.pi * BR**2 * D**4 / (288.0 * MU0), rel=1e-12)


def test_two_dipole_energies():
    m = dipole_moment(D, BR)
    e0 = MU0 * m**2 / (4.0 * math.pi * D**3)
    pos = np.array([[0.0, 0.0], [D, 0.0]])
    head_to_tail = dipole_chain_energy(pos, np.array([[m, 0.0], [m, 0.0]]))
    side_by_side = dipole_chain_energy(pos, np.array([[0.0, m], [0.0, m]]))
    anti_side = dipole_chain_energy(pos, np.array([[0.0, m], [0.0, -m]]))
    crossed = dipole_chain_energy(pos, np.array([[m, 0.0], [0.0, m]]))
    assert head_to_tail == pytest.approx(-2.0 * e0, rel=1e-12)
    assert side_by_side == pytest.approx(e0, rel=1e-12)
    assert anti_side == pytest.approx(-e0, rel=1e-12)
    assert crossed == pytest.approx(0.0, abs=1e-15 * e0)
    # 3D input gives the same as 2D
    pos3 = np.c_[pos, np.zeros(2)]
    mom3 = np.array([[m, 0.0, 0.0], [m, 0.0, 0.0]])
    assert dipole_chain_energy(pos3, mom3) == pytest.approx(head_to_tail, rel=1e-12)
    assert dipole_chain_energy(pos[:1], mom3[:1, :2]) == 0.0


def test_straight_chain_is_the_zeta_sum():
    n = 60
    m = dipole_moment(D, BR)
    pos, mom = arc_chain(n, 0.0, m=m)
    k = np.arange(1, n)
    expected = -MU0 * m**2 / (2.0 * math.pi * D**3) * np.sum((n - k) / k**3.0)
    assert dipole_chain_energy(pos, mom) == pytest.approx(expected, rel=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    angle=st.floats(-math.pi, math.pi),
    shift=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
    seed=st.integers(0, 2**16),
)
def test_energy_is_invariant_under_rigid_motions(angle, shift, seed):
    rng = np.random.default_rng(seed)
    pos = np.cumsum(rng.uniform(0.5, 1.5, size=(8, 2)) * D, axis=0)
    mom = rng.normal(size=(8, 2)) * 0.05
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    e0 = dipole_chain_energy(pos, mom)
    e1 = dipole_chain_energy(pos @ rot.T + np.asarray(shift), mom @ rot.T)
    assert e1 == pytest.approx(e0, rel=1e-9, abs=1e-18)


# --------------------------------------------------------------------------- closed form vs direct sum
def test_closed_form_matches_direct_sum_on_a_long_open_arc():
    """Tolerance 0.5 %: fitted quadratic coefficient of E(kappa) of a 400-bead
    chain bent by at most 0.2 rad in total, against B = zeta(3) mu0 m^2/(8 pi d^2)."""
    n = 400
    m = dipole_moment(D, BR)
    e_straight = dipole_chain_energy(*arc_chain(n, 0.0, m=m))
    total_bends = np.array([0.05, 0.1, 0.15, 0.2])
    kappas = total_bends / ((n - 1) * D)
    de = np.array([dipole_chain_energy(*arc_chain(n, k, m=m)) - e_straight for k in kappas])
    # dE = (B/2) kappa^2 L + c kappa^4 ; fit both, keep the quadratic part
    a, _ = np.linalg.lstsq(np.c_[kappas**2, kappas**4], de, rcond=None)[0]
    b_direct = 2.0 * a / ((n - 1) * D)
    b = chain_bending_stiffness(D, BR)
    assert b_direct == pytest.approx(b, rel=5e-3)
    # and the finite-N small-angle result sum_k (N-k)/k^3 / ((N-1) zeta(3)) exactly
    k = np.arange(1, n)
    finite_n = np.sum((n - k) / k**3.0) / ((n - 1) * ZETA3)
    assert b_direct == pytest.approx(b * finite_n, rel=1e-4)


def test_ring_direct_sum_gives_the_nonlocal_ring_stiffness():
    """Closed ring: per-bead energy vs kappa^2 fitted over several N.

    Intercept = infinite straight chain, -zeta(3) mu0 m^2 / (2 pi d^3);
    slope = B_ring d / 2 with B_ring = (zeta(3) + 1/6) mu0 m^2 / (8 pi d^2),
    13.9 % above the adopted local value."""
    m = dipole_moment(D, BR)
    rows, e_per_bead = [], []
    for n in (120, 160, 240, 320):
        pos, mom, kappa = ring_chain(n, m=m)
        rows.append(kappa**2)
        e_per_bead.append(dipole_chain_energy(pos, mom) / n)
    intercept, slope = np.linalg.lstsq(np.c_[np.ones(len(rows)), rows], np.array(e_per_bead), rcond=None)[0]
    e_inf = -ZETA3 * MU0 * m**2 / (2.0 * math.pi * D**3)
    assert intercept == pytest.approx(e_inf, rel=1e-6)
    b_ring = 2.0 * slope / D
    assert b_ring == pytest.approx(b_closed(BENDING_COEFF_RING), rel=5e-3)
    assert b_ring / chain_bending_stiffness(D, BR) == pytest.approx(1.0 + 1.0 / (6.0 * ZETA3), rel=5e-3)


def test_nearest_neighbour_estimate():
    """Only consecutive pairs: B_nn = mu0 m^2 / (8 pi d^2) = B / zeta(3)."""
    n = 50
    m = dipole_moment(D, BR)

    def nn_energy(pos, mom):
        return sum(dipole_chain_energy(pos[i : i + 2], mom[i : i + 2]) for i in range(n - 1))

    kappas = np.array([0.5, 1.0]) / ((n - 1) * D)
    e0 = nn_energy(*arc_chain(n, 0.0, m=m))
    de = np.array([nn_energy(*arc_chain(n, k, m=m)) - e0 for k in kappas])
    a, _ = np.linalg.lstsq(np.c_[kappas**2, kappas**4], de, rcond=None)[0]
    b_nn = 2.0 * a / ((n - 1) * D)
    assert b_nn == pytest.approx(b_closed(BENDING_COEFF_NEAREST), rel=1e-4)
    assert b_nn * ZETA3 == pytest.approx(chain_bending_stiffness(D, BR), rel=1e-4)


# --------------------------------------------------------------------------- self-buckling check
def _hessian(f, n, h=1e-3):
    hmat = np.zeros((n, n))
    e = np.eye(n) * h
    for i in range(n):
        for j in range(i, n):
            hmat[i, j] = hmat[j, i] = (f(e[i] + e[j]) - f(e[i] - e[j]) - f(e[j] - e[i]) + f(-e[i] - e[j])) / (
                4.0 * h * h
            )
    return hmat


def _critical_weight(h_stiff, h_height):
    """Smallest bead weight w (N) at which h_stiff + w * h_height loses positivity."""
    from scipy.optimize import brentq

    return brentq(lambda w: np.linalg.eigvalsh(h_stiff + w * h_height).min(), 1e-9, 10.0, xtol=1e-14)


def _dipole_chain_critical_weight(n: int) -> float:
    """Rigid touching spheres standing on a clamped base bead (position and moment
    fixed), all other bond angles and moment angles free, all dipole pairs."""
    m = dipole_moment(D, BR)
    nb = n - 1

    def unpack(x):
        psi = x[:nb]
        pos = np.vstack([[0.0, 0.0], np.cumsum(D * np.c_[np.sin(psi), np.cos(psi)], axis=0)])
        alpha = np.r_[0.0, x[nb:]]
        return pos, m * np.c_[np.sin(alpha), np.cos(alpha)]

    ndof = 2 * nb
    h_mag = _hessian(lambda x: dipole_chain_energy(*unpack(x)), ndof)
    h_height = _hessian(lambda x: unpack(x)[0][:, 1].sum(), ndof)
    return _critical_weight(h_mag, h_height)


def _spring_chain_critical_weight(n: int, k_theta: float) -> float:
    """The simulator's model: beads pivoting at their contact points, rotary
    springs k_theta on consecutive relative angles, base bead clamped."""

    def angles(x):
        return np.r_[0.0, x]

    def height(x):
        th = angles(x)
        t = np.c_[np.sin(th), np.cos(th)]
        pos = np.vstack([[0.0, 0.0], np.cumsum(0.5 * D * (t[:-1] + t[1:]), axis=0)])
        return pos[:, 1].sum()

    h_spring = _hessian(lambda x: 0.5 * k_theta * np.sum(np.diff(angles(x)) ** 2), n - 1)
    h_height = _hessian(height, n - 1)
    return _critical_weight(h_spring, h_height)


def test_local_springs_reproduce_dipole_self_buckling():
    """k_theta = B/d with the adopted B gives the same self-buckling load as the
    full all-pairs dipole chain within 3 %; the ring and nearest-neighbour
    values do not."""
    n = 10
    w_dip = _dipole_chain_critical_weight(n)
    k = joint_rotary_stiffness(D, BR)
    w_spring = _spring_chain_critical_weight(n, k)
    assert w_spring == pytest.approx(w_dip, rel=0.03)
    ring_ratio = BENDING_COEFF_RING / BENDING_COEFF_LOCAL
    nn_ratio = BENDING_COEFF_NEAREST / BENDING_COEFF_LOCAL
    assert abs(w_spring * ring_ratio / w_dip - 1.0) > 0.1
    assert abs(w_spring * nn_ratio / w_dip - 1.0) > 0.1
    # the real magnets: a chain of 10 buckles under its own weight, 9 stands
    assert M_BEAD * G > w_dip
    assert M_BEAD * G < _dipole_chain_critical_weight(9)


# --------------------------------------------------------------------------- scaling
@settings(max_examples=30, deadline=None)
@given(
    d=st.floats(1e-4, 5e-2),
    br=st.floats(0.1, 2.0),
    sd=st.floats(0.1, 10.0),
    sb=st.floats(0.1, 10.0),
)
def test_scaling_laws(d, br, sd, sb):
    b0 = chain_bending_stiffness(d, br)
    assert chain_bending_stiffness(d * sd, br * sb) == pytest.approx(b0 * sb**2 * sd**4, rel=1e-9)
    k0 = joint_rotary_stiffness(d, br)
    assert joint_rotary_stiffness(d * sd, br * sb) == pytest.approx(k0 * sb**2 * sd**3, rel=1e-9)
    assert dipole_moment(d * sd, br * sb) == pytest.approx(dipole_moment(d, br) * sb * sd**3, rel=1e-9)


def test_critical_damping():
    assert critical_damping_rotary(4.0, 9.0) == pytest.approx(12.0)
    k = joint_rotary_stiffness(D, BR)
    inertia = 0.4 * M_BEAD * (D / 2) ** 2 + M_BEAD * (D / 2) ** 2
    assert critical_damping_rotary(k, inertia) == pytest.approx(2.0 * math.sqrt(k * inertia))


# --------------------------------------------------------------------------- bad input
BAD = [0.0, -1.0, -4.7e-3, math.nan, math.inf, -math.inf, None, "abc", True]


@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize("func", [dipole_moment, chain_bending_stiffness, joint_rotary_stiffness])
def test_bad_diameter_and_remanence_raise(func, bad):
    with pytest.raises(ValueError, match=r"^diameter_m must be > 0 and finite, got "):
        func(bad, BR)
    with pytest.raises(ValueError, match=r"^remanence_t must be > 0 and finite, got "):
        func(D, bad)


@pytest.mark.parametrize("bad", BAD)
def test_bad_damping_inputs_raise(bad):
    with pytest.raises(ValueError, match=r"^k_theta must be > 0 and finite"):
        critical_damping_rotary(bad, 1e-9)
    with pytest.raises(ValueError, match=r"^moment_of_inertia must be > 0 and finite"):
        critical_damping_rotary(1e-3, bad)


def test_bad_energy_inputs_raise():
    pos = np.array([[0.0, 0.0], [D, 0.0]])
    mom = np.array([[1.0, 0.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match="shape"):
        dipole_chain_energy(pos[0], mom[0])
    with pytest.raises(ValueError, match="shape"):
        dipole_chain_energy(pos, mom[:1])
    with pytest.raises(ValueError, match="distinct"):
        dipole_chain_energy(np.zeros((2, 2)), mom)
    with pytest.raises(ValueError, match="finite"):
        dipole_chain_energy(np.array([[0.0, 0.0], [math.nan, 0.0]]), mom)


def test_public_names():
    for name in (
        "dipole_moment",
        "chain_bending_stiffness",
        "joint_rotary_stiffness",
        "critical_damping_rotary",
        "dipole_chain_energy",
    ):
        assert callable(getattr(magnets, name))

"""Magnetic bending stiffness of a chain of sphere magnets (flexible rods).

A flexible rod is a chain of N touching NdFeB sphere magnets. In the
simulation consecutive beads are joined by a pivot joint at their contact
point and a damped rotary spring (rest angle 0) acting on the relative angle
theta between the two beads. This module derives that spring's stiffness
``k_theta`` from the magnetostatics of the chain instead of guessing it, and
provides the direct all-pairs dipole energy used to check the derivation.

Model (shared by every function here)
-------------------------------------
* Each sphere (diameter d) is uniformly and rigidly magnetised, M = Br / mu0
  (NdFeB: relative recoil permeability ~1.05, so induced magnetisation is
  neglected). Outside the sphere its field is *exactly* that of a point dipole
  m = M * pi d^3 / 6 at its centre, and because that field is harmonic inside
  any other sphere, the interaction energy of two non-overlapping spheres is
  *exactly* the point-dipole energy
      U_ij = mu0 / (4 pi r^3) [m_i . m_j - 3 (m_i . r^)(m_j . r^)].
* The moment of each bead lies along the local tangent of the chain. This is
  the assumption of the continuum literature and it is also what the
  simulator does (the moment is fixed along the body axis, the joints sit at
  the poles). Relaxing the orientations only changes the two end beads (see
  ``chain_bending_stiffness``).

References
----------
[V14] D. Vella, E. du Pontavice, C. L. Hall, A. Goriely, "The
      magneto-elastica: from self-buckling to self-assembly",
      Proc. R. Soc. A 470, 20130609 (2014); arXiv:1306.1014.
[H13] C. L. Hall, D. Vella, A. Goriely, "The mechanics of a chain or ring of
      spherical magnets", SIAM J. Appl. Math. 73 (2013); arXiv:1310.3436.
[SF17] J. Schönke, E. Fried, "Stability of vertical magnetic chains",
      Proc. R. Soc. A 473, 20160703 (2017).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "MU0",
    "ZETA3",
    "BENDING_COEFF_NEAREST",
    "BENDING_COEFF_LOCAL",
    "BENDING_COEFF_RING",
    "dipole_moment",
    "chain_bending_stiffness",
    "joint_rotary_stiffness",
    "critical_damping_rotary",
    "dipole_chain_energy",
]

#: Vacuum permeability, T m / A (CODATA 2018; 4 pi 1e-7 to 1e-10 relative).
MU0 = 1.25663706212e-6
#: Apery's constant zeta(3) = sum_k 1/k^3.
ZETA3 = 1.2020569031595942

# Dimensionless C in  B = C * mu0 m^2 / (pi d^2)  (derivation in docs/model.md).
#: Nearest-neighbour pairs only: C = 1/8.
BENDING_COEFF_NEAREST = 1.0 / 8.0
#: All pairs, open chain, local (small total bend): C = zeta(3)/8. Adopted.
BENDING_COEFF_LOCAL = ZETA3 / 8.0
#: All pairs, closed ring (includes non-local terms): C = (zeta(3) + 1/6)/8.
BENDING_COEFF_RING = (ZETA3 + 1.0 / 6.0) / 8.0


def _positive_finite(name: str, value: Any) -> float:
    """Return ``value`` as a float, or raise ValueError naming ``name``."""
    message = f"{name} must be > 0 and finite, got {value!r}"
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(message)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(message) from None
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(message)
    return x


def dipole_moment(diameter_m: float, remanence_t: float) -> float:
    """Magnetic moment of a uniformly magnetised sphere, A m^2.

    m = (Br / mu0) * pi d^3 / 6, i.e. magnetisation Br/mu0 times the volume.
    For d = 4.7 mm and Br = 1.3 T (N42): m = 0.0562 A m^2.
    """
    d = _positive_finite("diameter_m", diameter_m)
    br = _positive_finite("remanence_t", remanence_t)
    return br / MU0 * math.pi * d**3 / 6.0


def chain_bending_stiffness(diameter_m: float, remanence_t: float) -> float:
    """Effective bending stiffness B (N m^2) of a chain of touching sphere magnets.

    Adopted formula (open chain, local bending stiffness)::

        B = zeta(3) * mu0 m^2 / (8 pi d^2)
          = zeta(3) * pi * Br^2 d^4 / (288 mu0)          (m = Br pi d^3 / (6 mu0))
          = 0.1503 * mu0 m^2 / (pi d^2)

    d = 4.7 mm, Br = 1.3 T: B = 8.61e-6 N m^2 (k_theta = B/d = 1.83e-3 N m/rad).

    Source: the all-pairs dipole energy of a slightly bent open chain, matched to
    an elastic rod (derivation, and why not the ring value of [V14], in
    docs/model.md). Limits: rigid uniform magnetisation, moments along the local
    tangent, small curvature kappa d << 1, moments in the plane of the chain;
    an open chain of N beads is softer by (zeta(2)/zeta(3) - 1)/(N - 1) (N = 15: -2.6 %).
    """
    m = dipole_moment(diameter_m, remanence_t)
    d = float(diameter_m)
    return BENDING_COEFF_LOCAL * MU0 * m**2 / (math.pi * d**2)


def joint_rotary_stiffness(diameter_m: float, remanence_t: float) -> float:
    """Rotary-spring stiffness of one joint of the bead chain, N m / rad.

    k_theta = B / d, with B from ``chain_bending_stiffness`` and bond length d:
    a joint turning by theta between beads a distance d apart stores
    (B/2) (theta/d)^2 d = (k_theta/2) theta^2. Equivalently
    k_theta = zeta(3) mu0 m^2 / (8 pi d^3) = zeta(3) x (nearest-neighbour
    value mu0 m^2 / (8 pi d^3)). d = 4.7 mm, Br = 1.3 T: 1.83e-3 N m/rad.
    """
    d = _positive_finite("diameter_m", diameter_m)
    return chain_bending_stiffness(d, remanence_t) / d


def critical_damping_rotary(k_theta: float, moment_of_inertia: float) -> float:
    """Critical damping 2 sqrt(k I) of a rotary spring, N m s / rad.

    Use the inertia about the joint that the spring actually drives: for a
    bead pivoting about its contact point, (2/5) m r^2 + m r^2.
    """
    k = _positive_finite("k_theta", k_theta)
    inertia = _positive_finite("moment_of_inertia", moment_of_inertia)
    return 2.0 * math.sqrt(k * inertia)


def dipole_chain_energy(positions: Any, moments: Any) -> float:
    """Total magnetostatic energy (J) of point dipoles, summed over all pairs.

    E = sum_{i<j} mu0/(4 pi r^3) [m_i . m_j - 3 (m_i . r^)(m_j . r^)].

    ``positions`` (m) and ``moments`` (A m^2) are arrays of shape (N, 2) (or
    (N, 3)); in 2D the dipoles are 3D dipoles lying in the plane. Exact for
    uniformly magnetised, non-overlapping spheres centred at ``positions``.
    The self-energy of each sphere is a constant and is not included.
    Vectorised over the N (N-1) / 2 pairs (memory O(N^2)). Fewer than two
    dipoles give 0.0. Raises ValueError on bad shapes, non-finite values or
    coincident positions.
    """
    p = np.asarray(positions, dtype=float)
    mom = np.asarray(moments, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"positions must have shape (N, 2) or (N, 3), got {p.shape}")
    if mom.shape != p.shape:
        raise ValueError(f"moments must have the shape of positions {p.shape}, got {mom.shape}")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(mom))):
        raise ValueError("positions and moments must be finite")
    n = p.shape[0]
    if n < 2:
        return 0.0
    i, j = np.triu_indices(n, k=1)
    r = p[j] - p[i]
    r2 = np.einsum("ij,ij->i", r, r)
    if np.any(r2 == 0.0):
        raise ValueError("positions must be distinct (two dipoles coincide)")
    mi, mj = mom[i], mom[j]
    mimj = np.einsum("ij,ij->i", mi, mj)
    mir = np.einsum("ij,ij->i", mi, r)
    mjr = np.einsum("ij,ij->i", mj, r)
    inv_r3 = r2**-1.5
    return float(MU0 / (4.0 * math.pi) * np.sum(inv_r3 * (mimj - 3.0 * mir * mjr / r2)))

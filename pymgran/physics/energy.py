"""Mechanical-energy bookkeeping from an engine-neutral State.

What is counted: the translational kinetic energy of every bed grain and every
intruder bead, sum(m v^2 / 2), and the gravitational potential energy
sum(m g y) (y is up, measured from the floor). For a rigid rod the beads'
velocities carry the rod's rotation about its centre of mass, so that part of
its rotation is counted too; the spin of a disc about its own centre is not.

Not counted: the spin of discs and the elastic energy of contacts and springs
(small, see docs/model.md). Nothing feeds energy into a run, so a counted energy
above the initial one by more than the tolerance means the integrator made
energy: the run is unstable.
"""

from __future__ import annotations

import numpy as np

#: the relative tolerance: this fraction of the intruder's initial kinetic energy
ENERGY_REL_TOL = 0.05
#: the absolute tolerance term: the whole system's weight times this height, m
#: (5 % of a 4.7 mm diameter: far more than the bed's stored elastic energy,
#: far less than any explosion)
ENERGY_ABS_HEIGHT_M = 2.5e-4


def kinetic(mass: np.ndarray, vel: np.ndarray) -> float:
    """Translational kinetic energy sum(m |v|^2 / 2), J."""
    vel = np.asarray(vel, float)
    return float(0.5 * np.dot(np.asarray(mass, float), np.einsum("ij,ij->i", vel, vel)))


def potential(mass: np.ndarray, pos: np.ndarray, gravity: float) -> float:
    """Gravitational potential energy sum(m g y), J (zero at the floor, y = 0)."""
    return float(gravity * np.dot(np.asarray(mass, float), np.asarray(pos, float)[:, 1]))


def mechanical(state, intruder_mass: np.ndarray, bed_mass: np.ndarray | None, gravity: float) -> dict:
    """{'kinetic', 'potential', 'total', 'intruder_kinetic'} of a State, J.

    The bed is included when the state carries it (``bed_pos`` not None) and
    ``bed_mass`` is given; otherwise only the intruder is counted."""
    ke_i = kinetic(intruder_mass, state.intruder_vel)
    pe = potential(intruder_mass, state.intruder_pos, gravity)
    ke = ke_i
    if state.bed_pos is not None and bed_mass is not None and len(bed_mass):
        ke += kinetic(bed_mass, state.bed_vel)
        pe += potential(bed_mass, state.bed_pos, gravity)
    return {"kinetic": ke, "potential": pe, "total": ke + pe, "intruder_kinetic": ke_i}


def default_tolerance(
    intruder_kinetic0: float,
    total_mass: float,
    gravity: float,
    rel: float = ENERGY_REL_TOL,
    abs_height_m: float = ENERGY_ABS_HEIGHT_M,
) -> float:
    """Allowed rise of the counted energy above the initial one, J:
    rel x the intruder's initial kinetic energy + the system's weight x abs_height_m."""
    return rel * intruder_kinetic0 + total_mass * gravity * abs_height_m

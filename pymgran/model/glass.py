"""Static glass friction: each particle's Coulomb limit F_max, engine-neutral.

F_max,i = const_i + coeff_i L_i, with L_i = sum_c |f_c| the magnitude sum of the
contact forces on particle i (N) and the constants of scene.Glass, one
function per law in GLASS_LAWS (a new law is one entry there):
  none:     const = 0,                  coeff = 0
  constant: const = weight_fraction m g on EPS spheres only, coeff = 0
  janssen:  const = 0,                  coeff = mu_glass(material) tilt_sine
Both engines apply it as an implicit Coulomb projection of the velocity: a body
whose velocity within the step could be cancelled by an impulse F_max dt phi is
stopped, else its velocity is shortened by F_max dt phi / m, where
phi = (1 - exp(-k dt)) / (k dt), k = beta / m, makes a free slide the exact
damped motion under F - F_max (pymunk: a
PivotJoint to the static body with max_bias 0 and max_force F_max, as in
pymunk's examples/tank.py; reference: engines/reference_kernel.py's _coulomb).
A rigid rod (scene.Glass.rigid_friction): "centre" sums its beads' limits at its centre
of mass, its torque limit that sum x rigid_lever_m; "per_bead" keeps each bead's limit at
the bead, against the bead's own velocity (docs/model.md, "Per-bead glass friction on a
rigid rod"; reference_kernel.rod_coulomb, chipmunk_kernel.isotropic_pivots).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import SceneError


@dataclass(frozen=True)
class GlassLaw:
    """One glass law: ``limits(scene, bed_mass, bead_mass)`` gives (const N, coeff N/N) per
    particle, the bed's grains (masses bed_mass, kg) first, then the intruder's beads
    (bead_mass, kg); ``help`` is its one line for ``pymgran run --help``;
    ``uses_weight_fraction``: glass.weight_fraction is its parameter (other laws refuse one)."""

    limits: Callable[..., tuple[np.ndarray, np.ndarray]]
    help: str
    uses_weight_fraction: bool = False


def _zeros(bed_mass, bead_mass) -> tuple[np.ndarray, np.ndarray]:
    n = len(bed_mass) + len(bead_mass)
    return np.zeros(n), np.zeros(n)


def _none(scene, bed_mass, bead_mass):
    """const = 0, coeff = 0: the viscous glass alone."""
    return _zeros(bed_mass, bead_mass)


def _constant(scene, bed_mass, bead_mass):
    """const = weight_fraction m g on EPS spheres only, coeff = 0."""
    const, coeff = _zeros(bed_mass, bead_mass)
    nb = len(bed_mass)
    wg = scene.glass.weight_fraction * scene.drop.gravity_m_s2
    const[:nb] = wg * np.asarray(bed_mass, float)
    if scene.intruder.material == "eps":
        const[nb:] = wg * np.asarray(bead_mass, float)
    return const, coeff


def _janssen(scene, bed_mass, bead_mass):
    """const = 0, coeff = mu_glass(material) tilt_sine."""
    const, coeff = _zeros(bed_mass, bead_mass)
    nb = len(bed_mass)
    coeff[:nb] = scene.materials.eps.glass_friction * scene.glass.tilt_sine
    coeff[nb:] = scene.intruder_material.glass_friction * scene.glass.tilt_sine
    return const, coeff


#: scene.Glass.law -> its law: the one list of glass laws (Scene validation, the CLI's
#: --glass, run names and the calibration lookup read their names here)
GLASS_LAWS: dict[str, GlassLaw] = {
    "none": GlassLaw(_none, "the viscous glass alone"),
    "constant": GlassLaw(_constant, "F_max eps m g on EPS", uses_weight_fraction=True),
    "janssen": GlassLaw(_janssen, "F_max mu_glass tilt_sine x contact load"),
}


def glass_law(name: str) -> GlassLaw:
    """The law registered under name (SceneError naming the known ones)."""
    if not isinstance(name, str) or name not in GLASS_LAWS:
        raise SceneError(f"glass.law must be one of {', '.join(GLASS_LAWS)}, got {name!r}")
    return GLASS_LAWS[name]


def particle_limits(scene, bed_mass: np.ndarray, bead_mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(const N, coeff N/N) per particle: the bed's grains (masses bed_mass, kg) first,
    then the intruder's beads (bead_mass, kg), by the scene's glass law (GLASS_LAWS)."""
    const, coeff = glass_law(scene.glass.law).limits(scene, bed_mass, bead_mass)
    n = len(bed_mass) + len(bead_mass)
    if np.shape(const) != (n,) or np.shape(coeff) != (n,):
        raise ValueError(
            f"glass law {scene.glass.law!r} must give {n} limits, got {np.shape(const)}, {np.shape(coeff)}"
        )
    return const, coeff


def rigid_lever_m(offsets: np.ndarray) -> float:
    """A rigid rod's torque limit per newton of F_max: its beads' mean distance from the centre of mass
    (glass.rigid_friction "centre"; per_bead has no lever: each bead's limit acts at the bead)."""
    return float(np.mean(np.hypot(offsets[:, 0], offsets[:, 1])))

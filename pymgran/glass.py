"""Static glass friction: each particle's Coulomb limit F_max, engine-neutral.

F_max,i = const_i + coeff_i L_i, with L_i = sum_c |f_c| the magnitude sum of the
contact forces on particle i (N) and the constants of scene.Glass:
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
"""

from __future__ import annotations

import numpy as np


def particle_limits(scene, bed_mass: np.ndarray, bead_mass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(const N, coeff N/N) per particle: the bed's grains (masses bed_mass, kg) first,
    then the intruder's beads (bead_mass, kg)."""
    glass = scene.glass
    nb = len(bed_mass)
    const = np.zeros(nb + len(bead_mass))
    coeff = np.zeros(nb + len(bead_mass))
    if glass.law == "constant":
        wg = glass.weight_fraction * scene.drop.gravity_m_s2
        const[:nb] = wg * np.asarray(bed_mass, float)
        if scene.intruder.material == "eps":
            const[nb:] = wg * np.asarray(bead_mass, float)
    elif glass.law == "janssen":
        coeff[:nb] = scene.materials.eps.glass_friction * glass.tilt_sine
        coeff[nb:] = scene.intruder_material.glass_friction * glass.tilt_sine
    return const, coeff


def rigid_lever_m(offsets: np.ndarray) -> float:
    """A rigid rod's torque limit per newton of F_max: its beads' mean distance from the centre of mass."""
    return float(np.mean(np.hypot(offsets[:, 0], offsets[:, 1])))

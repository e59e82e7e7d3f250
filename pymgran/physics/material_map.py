"""One material description for both engines: the contact constants of every
material pair a scene can produce, for the Hertz reference engine and for pymunk.

What both engines share
-----------------------
* Masses, radii, gravity, and the glass-wall friction ``beta`` (f = -beta v,
  ``Material.wall_damping_kg_s``; a bed grain's beta scales with its mass):
  the same numbers, applied the same way (exactly for any dt, see the engines).
* The Coulomb friction coefficient of each pair (reference: with
  ``reference.friction = true``, the default; false is the study's frictionless MD).
* The coefficient of restitution of each pair at one reference impact speed.

Pair coefficients (the pymunk side)
-----------------------------------
``Material.elasticity`` / ``friction`` and ``Cell.wall_elasticity`` /
``wall_friction`` are the values of a pair of two bodies of that material; a
mixed pair takes the geometric mean, e_ab = sqrt(e_a e_b) (Chipmunk multiplies
per-shape values, and the pymunk engine gives each shape the square root).
:func:`pymunk_pair_coefficient` is that rule.

Restitution -> dashpot (reference side)
---------------------------------------
The reference's normal force is F = max(0, k_n delta^1.5 + alpha v_n),
k_n = (4/3) E* sqrt(R*) (contact.py, clamped: no attraction at the end of a
contact; the bodies coast apart once the total force reaches zero). Its
restitution e(v) is not a constant: alpha is a constant while the Hertz contact
shortens with speed (t_c ~ v^-1/5), so e(v) rises with the impact speed towards 1.
Given the pymunk pair restitution e_ab, alpha of the pair is the value for which
a head-on binary collision (contact.binary_collision, converged dt) at
``reference.restitution_speed_m_s`` (default 1 m/s) has e = e_ab: :func:`pair_models`. The effective mass
of a pair is that of two free spheres (rigid rod: its bead mass; a wall: infinite).

dashpot -> pymunk (the other way)
---------------------------------
Given reference dashpots (e.g. a fitted ``reference.alpha_kg_s``),
:func:`pymunk_elasticities` computes e(v_ref) of each pair and returns the
per-material pair values that reproduce them under the geometric-mean rule
(EPS from EPS-EPS, intruder from intruder-EPS, walls from EPS-wall; the
remaining pairs are then predicted, and their mismatch is returned).

Limits of the mapping
---------------------
Matched at v_ref only (Chipmunk's restitution does not depend on speed, the
Hertz pair's does), for head-on collisions (no tangential restitution), with one
number per material under the geometric-mean rule; measured differences in
docs/model.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from . import contact

PAIRS = ("eps-eps", "eps-wall", "intruder-eps", "intruder-wall", "intruder-intruder")
#: a restitution target below this is raised to it (e -> 0 needs alpha -> inf)
MIN_RESTITUTION = 0.02
#: a light grain hit by a heavy bead of speed V leaves at up to (1 + e) V < 2 V
GRAIN_SPEED_FACTOR = 2.0
MIN_IMPACT_SPEED_M_S = 0.1


def pymunk_pair_coefficient(a: float, b: float) -> float:
    """The pair value pymunk's engine gives two materials: the geometric mean."""
    return math.sqrt(a * b)


@dataclass(frozen=True)
class PairModel:
    """Contact constants of one material pair (SI)."""

    name: str
    m_star: float  # effective mass, kg
    R_star: float  # effective radius, m
    E_star: float  # effective modulus, Pa
    k_n: float  # (4/3) E* sqrt(R*), N m^-1.5
    restitution: float  # pymunk pair elasticity (the target at v_ref)
    alpha: float  # normal dashpot, kg/s
    mu: float  # Coulomb friction coefficient (pymunk pair value)
    v_max: float  # largest expected impact speed of the pair, m/s

    def contact_time(self, v: float | None = None) -> float:
        """Elastic Hertz contact duration at speed v (default v_max)."""
        return contact.hertz_contact_time(self.m_star, self.R_star, self.E_star, self.v_max if v is None else v)

    def stability_bound(self) -> float:
        """Velocity-Verlet stability ceiling of this pair at v_max: min(2/omega of the
        tangent Hertz stiffness at the largest overlap, 2 m*/alpha of the explicit dashpot)."""
        dmax = contact.hertz_max_overlap(self.m_star, self.R_star, self.E_star, self.v_max)
        b = contact.stability_bound_dt(self.m_star, self.k_n, dmax)
        if self.alpha > 0:
            b = min(b, 2.0 * self.m_star / self.alpha)
        return b

    def restitution_at(self, v: float) -> float:
        """e(v) of this pair's Hertz + dashpot contact (clamped), head-on binary collision."""
        return contact.restitution(self.m_star, self.k_n, self.alpha, v, True)


@lru_cache(maxsize=256)
def _alpha(m_star, k_n, e, v):
    if e >= 1.0:
        return 0.0
    return contact.alpha_for_restitution(m_star, k_n, max(e, MIN_RESTITUTION), v, True, rtol=1e-7)


def intruder_bead_mass(scene) -> float:
    it = scene.intruder
    return it.rigid_bead_mass_kg if it.kind == "rigid" else scene.intruder_material.mass_kg


def expected_impact_speed(scene, layout=None) -> float:
    """Largest speed the intruder can reach: its start speed plus a free fall (no
    damping) from its lowest point down to the floor."""
    g = scene.drop.gravity_m_s2
    if layout is None:
        v0, h = 0.0, scene.drop.h0_m + scene.bed.depth_m
    else:
        v0 = float(max(math.hypot(*v) for v in layout.velocity.reshape(-1, 2)))
        h = max(0.0, float((layout.pos[:, 1] - layout.radius).min()))
    return max(MIN_IMPACT_SPEED_M_S, math.sqrt(v0 * v0 + 2.0 * g * h))


def pair_models(scene, layout=None, *, has_bed: bool = True) -> dict[str, PairModel]:
    """The contact pairs the scene can produce (intruder-intruder for jets of more than
    one bead and flexible chains of more than two: a rigid rod's beads never touch each
    other, a chain's neighbours are held by their bond), with their constants."""
    eps, mat, cell = scene.materials.eps, scene.intruder_material, scene.cell
    num = scene.reference
    v_intr = expected_impact_speed(scene, layout)
    v_grain = GRAIN_SPEED_FACTOR * v_intr
    m_i = intruder_bead_mass(scene)
    bodies = {
        "eps": (eps.mass_kg, eps.radius_m, eps.youngs_pa, eps.poisson, eps.elasticity, eps.friction),
        "intruder": (m_i, mat.radius_m, mat.youngs_pa, mat.poisson, mat.elasticity, mat.friction),
        "wall": (math.inf, math.inf, cell.wall_youngs_pa, cell.wall_poisson, cell.wall_elasticity, cell.wall_friction),
    }
    wanted = []
    if has_bed:
        wanted += [("eps", "eps", v_grain), ("eps", "wall", v_grain), ("intruder", "eps", v_intr)]
    wanted.append(("intruder", "wall", v_intr))
    kind, n = scene.intruder.kind, scene.intruder.n
    if (kind == "jet" and n > 1) or (kind == "flexible" and n > 2):
        wanted.append(("intruder", "intruder", v_intr))
    out = {}
    for a, b, v in wanted:
        ma, ra, ea, na, ela, fa = bodies[a]
        mb, rb, eb, nb, elb, fb = bodies[b]
        m_star = contact.effective_mass(ma, mb)
        r_star = contact.effective_radius(ra, rb)
        e_star = contact.effective_modulus(ea, na, eb, nb)
        k_n = contact.hertz_stiffness(e_star, r_star)
        e = ela if a == b else pymunk_pair_coefficient(ela, elb)
        mu = fa if a == b else pymunk_pair_coefficient(fa, fb)
        if num.alpha_kg_s is not None:
            alpha = float(num.alpha_kg_s)
        else:
            alpha = _alpha(float(m_star), float(k_n), float(e), float(num.restitution_speed_m_s))
        name = f"{a}-{b}"
        out[name] = PairModel(
            name, float(m_star), float(r_star), float(e_star), float(k_n), float(e), alpha, float(mu), v
        )
    return out


def time_step(scene, layout=None, *, has_bed: bool = True) -> tuple[float, float, str]:
    """(default dt, stability bound, name of the stiffest pair).

    Default: min over the pairs of the Hertz contact time at the pair's largest
    expected impact speed / reference.steps_per_contact. Bound: min over the
    pairs of PairModel.stability_bound()."""
    pairs = pair_models(scene, layout, has_bed=has_bed)
    times = {k: p.contact_time() for k, p in pairs.items()}
    stiffest = min(times, key=times.get)
    dt = times[stiffest] / scene.reference.steps_per_contact
    bound = min(p.stability_bound() for p in pairs.values())
    return dt, bound, stiffest


def pymunk_elasticities(pairs: dict[str, PairModel], v_ref: float = 1.0) -> dict:
    """The pymunk pair elasticities that describe the reference's dashpots at v_ref.

    Returns {"eps": e, "intruder": e, "wall": e, "predicted": {pair: (e_reference,
    e_pymunk)}} with the per-material pair values under the geometric-mean rule
    (EPS from EPS-EPS, intruder from intruder-EPS, wall from EPS-wall)."""
    e = {k: p.restitution_at(v_ref) for k, p in pairs.items()}
    e_eps = e["eps-eps"]
    e_int = e["intruder-eps"] ** 2 / e_eps
    e_wall = e["eps-wall"] ** 2 / e_eps
    per = {"eps": e_eps, "intruder": e_int, "wall": e_wall}
    pred = {}
    for k, v in e.items():
        a, b = k.split("-")
        pred[k] = (v, per[a] if a == b else pymunk_pair_coefficient(per[a], per[b]))
    return {"eps": min(1.0, e_eps), "intruder": min(1.0, e_int), "wall": min(1.0, e_wall), "predicted": pred}

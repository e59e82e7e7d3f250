"""The reference engine: soft-sphere molecular dynamics, Hertz contacts, velocity Verlet.

The study's own method, written small and exact, as the yardstick of the fast
pymunk engine; it reads the same Scene and returns the same State.
* Normal contacts of every pair and with the floor and side walls (flat glass
  bodies: R* = r, m* = m): contact.normal_force, F = max(0, k_n delta^1.5 +
  alpha v_n), k_n = (4/3) E* sqrt(R*), alpha per material pair (material_map.py).
* Gravity; glass-wall friction -beta v (bed grains: beta scaled by the grain's
  mass) and static glass friction (glass.py), as in the pymunk engine.
* With reference.friction on (the default, as the pymunk engine) discs rotate
  (I = m r^2 / 2) and each contact carries an incremental tangential spring
  k_t = (2/7) dF_n/d(delta) with a dashpot alpha, capped at mu F_n; with it off
  (the study's frictionless MD) loose particles do not rotate and feel no
  tangential force.
* Rigid rod: one rigid body (moment intruder.rigid_rod_moment). Flexible rod:
  rotating beads held at their rims by stiff damped bonds (fastest mode as fast
  as the stiffest contact but the chain's own, 0.5 of critical damping) and bent by
  the rotary springs of intruder.rotary_spring; a rigid rod's beads never touch each
  other, a chain's beads touch all but their bonded neighbours (neighbours.py).
* Integrator: reference_kernel.py (velocity Verlet; the half kick is exact for
  the wall damping). Neighbours: a Verlet list (neighbours.py) with skin
  reference.skin_m, rebuilt when some particle has moved skin / 2.
* Bed: the pymunk bed brought to rest under these contacts and cached with its
  contact history (reference_relax.py; prepare_bed).
* Time step: reference.dt_s (fixed), or the Hertz contact time of a pair at its
  largest expected impact speed / reference.steps_per_contact: with
  reference.adaptive_dt (the default) the clock step dt is that of the stiffest
  pair always in play (EPS-EPS, EPS-wall, intruder-EPS, a chain's bonds) and each
  clock step is split into m equal kernel steps while a stiffer pair (the intruder
  on a wall, two intruder beads) can come into contact within the next stretch
  (_substeps); else (or with no such pair) dt is that of the stiffest pair of the
  scene. A dt above the stability bound runs with a RuntimeWarning naming the bound.
Why this design (numba, costs): docs/model.md.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from ..bed.bed import free_surface
from ..model.glass import particle_limits, rigid_lever_m
from ..physics.contact import stiffness
from ..physics.forces import rigid_share
from ..physics.intruder import IntruderLayout, rigid_rod_moment, rod_offsets, rotary_spring
from ..physics.material_map import pair_models
from .base import Engine, IntruderForces, State
from .neighbours import PairList, PairTables, build_verlet_list, empty_pair_list
from .reference_kernel import (
    RB_ANGLE,
    RB_DECAY_V,
    RB_DECAY_W,
    RB_GLASS_CONST,
    RB_GLASS_PER_LOAD,
    RB_INV_INERTIA,
    RB_INV_MASS,
    RB_KICK_V,
    RB_KICK_W,
    RB_LEVER,
    RB_OMEGA,
    RB_PER_BEAD,
    RB_SIZE,
    RB_VX,
    RB_VY,
    RB_X,
    RB_Y,
    Chain,
    Numerics,
    Particles,
    Rigid,
    Walls,
    forces,
    half_kick_factors,
    hold_changed,
    live_set,
    new_tally,
    no_rod,
    not_frozen,
    place_rigid,
    run,
    run_frozen,
)
from .reference_ledger import (
    BONDS,
    BOOK_SIZE,
    NORMAL,
    STATIC_BED,
    STATIC_INTR,
    TANGENTIAL,
    VISC_BED,
    VISC_INTR,
    run_booked,
    spin,
    stored,
)
from .reference_relax import relax_bed, settle_bed, settled_contacts

#: damping ratio of the fastest mode of a flexible rod's bonds
BOND_DAMPING_RATIO = 0.5
#: the stability bound of the bond mode is taken with this safety factor
BOND_BOUND_FACTOR = 0.8
#: the pairs that touch only when the intruder comes near (adaptive step, _substeps)
REACH_PAIRS = ("intruder-wall", "intruder-intruder")
#: the adaptive step is chosen anew at least every this long (s) of simulated time
REACH_SPAN_S = 1e-4


def clock_step(steady_s: float, fine_s: float) -> float:
    """The adaptive step's clock step (s) from the steady pairs' step and the stiffest reach
    pair's: steady_s, whose fine mode runs at steady_s / ceil(steady_s / fine_s), or the largest
    whole multiple of fine_s not above it, whose fine mode runs at fine_s; whichever gives up
    the smaller fraction of its longer step in its worse mode."""
    whole = math.floor(steady_s / fine_s * (1 + 1e-12))
    if whole < 1:
        return steady_s
    lost_fine = 1.0 - steady_s / math.ceil(steady_s / fine_s * (1 - 1e-12)) / fine_s
    lost_steady = 1.0 - whole * fine_s / steady_s
    return steady_s if lost_fine <= lost_steady else whole * fine_s


class ReferenceEngine(Engine):
    """Hertz / velocity-Verlet engine (see the module docstring).

    layout.velocity may be (2,) (every bead) or (k, 2) per bead (tests); for a
    rigid rod per-bead velocities are reduced to the body's V and omega.
    """

    name = "reference"
    supports_forces = True
    supports_freezing = True
    freeze_margin = 0.0  # the kernel wakes a frozen grain in the step its load reaches F_max: exact without one
    computes_frozen_contacts = True  # a frozen grain's F and L are complete: held sums + live contacts (run_frozen)

    def __init__(self, scene, bed, layout: IntruderLayout):
        self.scene = scene
        self.layout = layout
        num = scene.reference
        g = scene.drop.gravity_m_s2
        eps, mat = scene.materials.eps, scene.intruder_material
        nb, k = len(bed.radius), layout.count
        self.bed_count = nb
        n = nb + k
        kind = layout.kind
        self.kind = kind
        pairs = pair_models(scene, layout, has_bed=nb > 0)
        self.pairs = pairs
        times = {name: p.contact_time() for name, p in pairs.items()}
        self.stiffest_pair = min(times, key=times.get)
        t_c_min = times[self.stiffest_pair]
        self.default_dt = t_c_min / num.steps_per_contact
        bounds = {name: p.stability_bound() for name, p in pairs.items()}

        # -- particles: bed first, then the intruder's beads (bead 0 = tip)
        rad = np.concatenate([bed.radius, layout.radius]).astype(float)
        mass = np.concatenate([bed.mass, layout.bead_mass]).astype(float)
        beta = np.concatenate([eps.wall_damping_kg_s * bed.mass / eps.mass_kg, layout.bead_beta]).astype(float)
        bed_pos = np.asarray(bed.pos, float).reshape(-1, 2)
        # a bed settle_bed made starts with its contact history; any other is relaxed first
        settled = settled_contacts(scene, bed_pos, bed.radius, bed.mass) if nb > 0 else None
        if nb > 0 and settled is None:
            bed_pos = relax_bed(
                bed_pos,
                np.asarray(bed.radius, float),
                np.asarray(bed.mass, float),
                pairs,
                scene.cell.width_m,
                g,
                num.friction,
                num.skin_m,
            )
        self.bed_start = bed_pos.copy()
        x = np.concatenate([bed_pos, layout.pos]).astype(float)
        vel0 = np.broadcast_to(np.asarray(layout.velocity, float), (k, 2))
        v = np.concatenate([np.zeros((nb, 2)), vel0]).astype(float)
        th = np.zeros(n)
        th[nb:] = layout.angle
        w = np.zeros(n)
        matid = np.zeros(n, np.int64)
        matid[nb:] = 1
        group = np.zeros(n, np.int64)
        if kind != "jet":
            group[nb:] = 1 if kind == "rigid" else -1  # neighbours.py: a chain's non-neighbours touch
        dyn = np.ones(n, np.bool_)
        inv_m = 1.0 / mass
        rotates = num.friction or kind == "flexible"
        inv_I = np.zeros(n)
        if num.friction:
            inv_I[:] = 2.0 / (mass * rad**2)
        if kind == "flexible":
            inv_I[nb:] = 2.0 / (layout.bead_mass * layout.radius**2)

        # -- contact tables: materials 0 = EPS, 1 = intruder; walls per particle
        names = {(0, 0): "eps-eps", (0, 1): "intruder-eps", (1, 0): "intruder-eps", (1, 1): "intruder-intruder"}
        tables = PairTables(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2)))
        for (a, b), name in names.items():
            if name in pairs:
                tables.e_star[a, b], tables.alpha[a, b], tables.mu[a, b] = (
                    pairs[name].E_star,
                    pairs[name].alpha,
                    pairs[name].mu,
                )
        wall = [pairs.get("eps-wall"), pairs["intruder-wall"]]
        walls = Walls(
            np.array([0.0 if wall[m] is None else stiffness(wall[m].E_star, r) for m, r in zip(matid, rad)]),
            np.array([0.0 if wall[m] is None else wall[m].alpha for m in matid]),
            np.array([0.0 if wall[m] is None else wall[m].mu for m in matid]),
            np.zeros((n, 3)),
            float(scene.cell.width_m),
        )

        # -- rigid rod body
        rb = np.zeros(RB_SIZE)
        rb_first = -1
        rb_off = np.zeros((0, 2))
        if kind == "rigid":
            rb_first = nb
            rb_off = rod_offsets(k, mat.diameter_m)
            m_bead = float(layout.bead_mass[0])
            M = float(layout.bead_mass.sum())
            inertia = rigid_rod_moment(m_bead, mat.radius_m, rb_off)
            com = layout.pos.mean(axis=0)
            V = (vel0 * layout.bead_mass[:, None]).sum(axis=0) / M
            r = layout.pos - com
            rr = (layout.bead_mass * (r**2).sum(axis=1)).sum()
            L = float((layout.bead_mass * (r[:, 0] * (vel0[:, 1] - V[1]) - r[:, 1] * (vel0[:, 0] - V[0]))).sum())
            W = L / rr if rr > 0 else 0.0  # one bead: its velocity carries no spin
            k_v = layout.bead_beta.sum() / M
            k_w = layout.bead_beta[0] * (rb_off**2).sum() / inertia
            rb[[RB_X, RB_Y, RB_ANGLE, RB_VX, RB_VY, RB_OMEGA]] = [com[0], com[1], layout.angle, V[0], V[1], W]
            rb[RB_INV_MASS], rb[RB_INV_INERTIA] = 1.0 / M, 1.0 / inertia
            self.rod_mass, self.rod_moment = M, inertia
            dyn[nb:] = False
        self._k_v_body = (k_v, k_w) if kind == "rigid" else None

        # -- flexible rod bonds
        chain = no_rod()[1]
        if kind == "flexible" and k > 1:
            bonds = np.arange(nb, nb + k - 1, dtype=np.int64)
            kr, cr = rotary_spring(scene)
            m_b = float(layout.bead_mass.min())
            # the bond's fastest mode: as fast as the stiffest contact other than the chain's own
            # (bead on bead, only when it folds: it sets the step, not the bonds)
            t_bond = min((t for name, t in times.items() if name != "intruder-intruder"), default=t_c_min)
            omega = math.pi / t_bond
            kb = m_b * omega**2 / 6.0  # that mode: omega^2 = 6 kb / m (two beads, I = m r^2/2)
            cb = 2.0 * BOND_DAMPING_RATIO * math.sqrt(kb * m_b / 6.0)
            chain = Chain(bonds, float(kb), float(cb), float(kr), float(cr), float(layout.radius[0]))
            self.bond_stiffness, self.bond_damping = kb, cb
            self.rotary_stiffness, self.rotary_damping = kr, cr
            bounds["flexible-bond"] = BOND_BOUND_FACTOR * 2.0 / omega
        self.stability_bound = min(bounds.values())
        self.bound_pair = min(bounds, key=bounds.get)

        # -- the time step: the clock step dt and the pairs checked for reach (_substeps)
        spc = num.steps_per_contact
        steady = {name: t for name, t in times.items() if name not in REACH_PAIRS}
        if kind == "flexible" and k > 1:
            steady["flexible-bond"] = t_bond  # the bond mode's half period: as a contact time
        self.adaptive = bool(num.adaptive_dt and num.dt_s is None and steady)
        self._reach_dt = {name: times[name] / spc for name in REACH_PAIRS if name in times and self.adaptive}
        if self.adaptive:
            dt = clock_step(min(steady.values()) / spc, min(self._reach_dt.values(), default=math.inf))
        else:
            dt = float(num.dt_s) if num.dt_s is not None else self.default_dt
        self._touch_i, self._touch_j = np.triu_indices(k, 2 if kind == "flexible" else 1)
        if dt > self.stability_bound:
            warnings.warn(
                f"reference.dt_s = {dt:.3g} s is above the stability bound {self.stability_bound:.3g} s "
                f"({self.bound_pair} at {pairs.get(self.bound_pair, pairs[self.stiffest_pair]).v_max:.2f} m/s); "
                f"the default would be {self.default_dt:.3g} s (Hertz contact time of {self.stiffest_pair} / "
                f"{num.steps_per_contact}); expect an unstable run",
                RuntimeWarning,
                stacklevel=2,
            )
        self.dt = dt
        self.time = 0.0
        self.steps = 0
        self._kernel_steps = 0
        self.rebuilds = 0
        self.substeps = 0  # kernel steps per clock step now (0: not set yet, _set_substeps)
        self._dt_used = (math.inf, 0.0)
        self._stretch = max(1, int(round(REACH_SPAN_S / dt))) if self.adaptive else None
        rigid = Rigid(rb, rb_first, np.ascontiguousarray(rb_off, float))
        g_const, g_per_load = (np.array(a, float) for a in particle_limits(scene, bed.mass, layout.bead_mass))
        if kind == "rigid":  # the rod is one body: its beads' limits act on it (glass.py)
            rb[RB_GLASS_CONST], rb[RB_GLASS_PER_LOAD] = g_const[nb:].sum(), g_per_load[nb:].max(initial=0.0)
            if scene.glass.rigid_friction == "per_bead":  # each bead's own limit at the bead (rod_coulomb)
                rb[RB_PER_BEAD] = 1.0
            else:  # at the centre, the torque by a lever
                rb[RB_LEVER] = rigid_lever_m(rb_off)
                g_const[nb:], g_per_load[nb:] = 0.0, 0.0
        self.g = g
        self.width = walls.width
        self.friction = bool(num.friction)
        self.rotates = rotates
        self.skin = float(num.skin_m)
        self.mass = mass
        self.beta = beta
        self.particles = Particles(
            pos=x,
            vel=v,
            angle=th,
            omega=w,
            force=np.zeros((n, 2)),
            torque=np.zeros(n),
            inv_mass=inv_m,
            inv_inertia=inv_I,
            radius=rad,
            material=matid,
            group=group,
            moves=dyn,
            decay=np.ones(n),
            kick=np.zeros(n),
            pos_at_build=x.copy(),
            glass_const=g_const,
            glass_per_load=g_per_load,
            load=np.zeros(n),
            **not_frozen(n),
        )  # decay, kick: _set_substeps
        self.walls, self.tables, self.rigid, self.chain = walls, tables, rigid, chain
        self._frozen_all = self.particles.frozen  # frozen bed grains (set_frozen; the kernel wakes them)
        self._live = None  # the particles a frozen run visits (reference_kernel.LiveSet; set_frozen)
        self.numerics = Numerics(dt, float(g), self.friction, self.skin)
        self._set_substeps(1)
        if kind == "rigid":
            place_rigid(self.particles, rigid)
        history = empty_pair_list()
        self.bed_at_rest = settled is not None
        if settled is not None:  # the settled bed's tangential springs, carried into this list
            history = PairList(settled.start, settled.nbr, settled.ft, settled.ft, settled.ft, settled.ft)
            walls.ft[:nb] = settled.wall_ft
        self._list = build_verlet_list(x, rad, group, matid, self.skin, tables, history)
        self.particles.pos_at_build[:] = x
        forces(self.particles, walls, self._list, rigid, chain, self.friction, 0.0)
        self._tally = new_tally(0)
        self._tally_since = None  # (steps, bead positions) at the last read; None: not recording
        self._book = None  # the energy ledger's sums (reference_ledger.py); None: off

    @classmethod
    def prepare_bed(cls, scene, bed, use_cache: bool = True):
        """The bed at rest under this engine's own dynamics (reference_relax.settle_bed): a
        pymunk-settled bed expands by its overlaps (~1.7 mm at the top of a 0.5 m bed),
        so its free surface is measured again. Under a glass law with no static part
        (none, viscous) nothing stops the grains' ringing but their contacts, so the bed is
        only relaxed (relax_bed; it does not start at rest, Engine.bed_at_rest False)."""
        if len(bed) == 0:
            return bed
        const, coeff = particle_limits(scene, bed.mass, np.zeros(0))
        if np.any(const > 0) or np.any(coeff > 0):
            x = settle_bed(scene, bed, cls, use_cache)
        else:
            x = relax_bed(
                bed.pos,
                bed.radius,
                bed.mass,
                pair_models(scene, None, has_bed=True),
                scene.cell.width_m,
                scene.drop.gravity_m_s2,
                scene.reference.friction,
                scene.reference.skin_m,
                use_cache,
            )
        return dataclasses.replace(
            bed, pos=x, surface_y=free_surface(x, np.asarray(bed.radius, float), scene.cell.width_m)
        )

    # -- running ------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """n clock steps of dt; with the adaptive step, in stretches of at most REACH_SPAN_S,
        each of its clock steps split into the kernel steps _substeps asks for."""
        if n <= 0:
            return
        for k in self.freeze_chunks(n):  # n at once unless a freeze rule is attached (base.Engine)
            while k > 0:
                s = k if self._stretch is None else min(k, self._stretch)
                if self.adaptive:
                    self._set_substeps(self._substeps(s * self.dt))
                self._run(s * self.substeps)
                lo, hi = self._dt_used
                self._dt_used = (min(lo, self.numerics.dt), max(hi, self.numerics.dt))
                self.steps += s
                self._kernel_steps += s * self.substeps
                self.time = self.steps * self.dt
                k -= s

    def _run(self, k: int) -> None:
        """k kernel steps of numerics.dt."""
        if self._frozen_all.any():
            if self._book is not None:
                raise RuntimeError(
                    "the reference engine's energy ledger does not run with frozen bed grains "
                    "(skip.freeze_bed): turn one of them off"
                )
            self._list, self._live, rebuilds, woken = run_frozen(
                int(k),
                self.particles,
                self.walls,
                self._list,
                self.tables,
                self.rigid,
                self.chain,
                self.numerics,
                self._tally,
                self._live,
            )
        elif self._book is None:
            self._list, rebuilds = run(
                int(k),
                self.particles,
                self.walls,
                self._list,
                self.tables,
                self.rigid,
                self.chain,
                self.numerics,
                self._tally,
            )
        else:
            self._list, rebuilds = run_booked(
                int(k),
                self.particles,
                self.walls,
                self._list,
                self.tables,
                self.rigid,
                self.chain,
                self.numerics,
                self._tally,
                self._book,
                self.bed_count,
                self._book_scratch,
            )
        self.rebuilds += int(rebuilds)

    # -- the adaptive step --------------------------------------------------------
    def _substeps(self, span_s: float) -> int:
        """Kernel steps per clock step for the next span_s (s): dt over the shortest step of
        the REACH_PAIRS that can come into contact within span_s, rounded up (1: none can).
        A bead can reach a wall, or two beads each other (the pairs the Verlet list may hold),
        when their gap is below (speed + g span_s) span_s + the bead radius (the margin for
        what the contacts can add to the speed in span_s); speeds are the beads' own (a rigid
        rod's include its spin), relative for two beads."""
        pos, vel = self._intruder()
        r = self.layout.radius
        need = self.dt
        for name, dt_pair in self._reach_dt.items():
            if dt_pair >= need:
                continue
            if name == "intruder-wall":
                gap = np.minimum(np.minimum(pos[:, 0], self.width - pos[:, 0]), pos[:, 1]) - r
                speed, margin = np.hypot(vel[:, 0], vel[:, 1]), r
            else:
                i, j = self._touch_i, self._touch_j
                d, dv = pos[i] - pos[j], vel[i] - vel[j]
                gap = np.hypot(d[:, 0], d[:, 1]) - r[i] - r[j]
                speed, margin = np.hypot(dv[:, 0], dv[:, 1]), r[i]
            if np.any(gap < (speed + self.g * span_s) * span_s + margin):
                need = dt_pair
        return max(1, math.ceil(self.dt / need * (1 - 1e-12)))

    def _set_substeps(self, m: int) -> None:
        """Run m kernel steps of dt / m per clock step from now on: the half-kick factors of
        the new h = dt / (2 m). Called between two full steps only: the step that ended at t
        closed with the old h's half kick of a(t), the next opens with the new h's half kick of
        the same a(t), so each step is velocity Verlet (time-reversible, symplectic) at its
        own h and a change costs an energy error of the order of either step's own,
        (omega h)^2 / 4 of the contact energy (omega: the stiffest contact's frequency)."""
        if m == self.substeps:
            return
        self.substeps = m
        dt = self.dt / m
        h = 0.5 * dt
        p, rb = self.particles, self.rigid.body
        p.decay[:], p.kick[:] = half_kick_factors(self.beta / self.mass, h)
        if self.kind == "rigid":
            k_v, k_w = self._k_v_body
            rb[RB_DECAY_V], rb[RB_KICK_V] = half_kick_factors(k_v, h)
            rb[RB_DECAY_W], rb[RB_KICK_W] = half_kick_factors(k_w, h)
        self.numerics = self.numerics._replace(dt=dt)

    @property
    def integrator_steps(self) -> int:
        return self._kernel_steps

    @property
    def dt_range(self) -> tuple[float, float]:
        """(shortest, longest) kernel step taken so far, s ((dt, dt) before the first step)."""
        lo, hi = self._dt_used
        return (self.dt, self.dt) if hi == 0.0 else (lo, hi)

    # -- freezing: the bulk reads of freezing.py's rule ----------------------------
    @property
    def frozen(self) -> np.ndarray:
        return self._frozen_all[: self.bed_count].copy()

    def set_frozen(self, mask: np.ndarray) -> None:
        """Freeze the bed grains where mask is True (not integrated, at rest; their
        constant contacts summed once, reference_kernel.hold_changed, the live ones computed
        every step), wake the others (from rest, as they were)."""
        nb, p = self.bed_count, self.particles
        mask = np.asarray(mask, dtype=bool)
        change = np.flatnonzero(mask != self._frozen_all[:nb])
        p.vel[change] = 0.0
        p.omega[change] = 0.0
        p.moves[change] = ~mask[change]
        self._frozen_all[change] = mask[change]
        if len(change):
            n = len(p.radius)
            just, changed = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
            just[change[mask[change]]] = True
            changed[change] = True
            self._live = live_set(p, self._list, just)
            hold_changed(p, self.walls, self._list, self.friction, self._live, changed)

    def bed_loads(self):
        nb = self.bed_count
        return self.particles.force[:nb].copy(), self.particles.load[:nb].copy()

    # -- the energy ledger (reference_ledger.py) -------------------------------
    supports_energy_ledger = True

    def enable_energy_ledger(self) -> None:
        self._book = np.zeros(BOOK_SIZE)
        self._book_scratch = np.zeros((len(self.particles.radius), 8))
        self._tangential0 = self._stored()[1]

    def _stored(self):
        return stored(self.particles, self.walls, self._list, self.chain, self.friction)

    def energy_ledger(self) -> dict:
        if self._book is None:
            raise RuntimeError("energy_ledger needs enable_energy_ledger() first")
        b, p, nb = self._book, self.particles, self.bed_count
        u_n, u_t, u_b = self._stored()
        sp = spin(p.inv_inertia, p.omega, p.moves)
        spin_intr = float(sp[nb:].sum())
        if self.kind == "rigid":  # the beads' own spin about their centres: I - sum m r^2
            rb = self.rigid.body
            r2 = float((self.layout.bead_mass * (self.rigid.offsets**2).sum(axis=1)).sum())
            spin_intr += 0.5 * (self.rod_moment - r2) * rb[RB_OMEGA] ** 2
        return {
            "glass_viscous_bed": float(b[VISC_BED]),
            "glass_viscous_intruder": float(b[VISC_INTR]),
            "glass_static_bed": float(b[STATIC_BED]),
            "glass_static_intruder": float(b[STATIC_INTR]),
            "contacts": float(b[NORMAL] + b[TANGENTIAL] - (u_t - self._tangential0)),
            "contacts_normal": float(b[NORMAL]),
            "bonds": float(b[BONDS]),
            "spin_bed": float(sp[:nb].sum()),
            "spin_intruder": spin_intr,
            "elastic": float(u_n + u_t + u_b),
        }

    # -- forces on the intruder ----------------------------------------------
    def record_forces(self, on: bool = True) -> None:
        """Sum the intruder's impulses in the kernel every step (Tally): the contact part of
        the force kernel (before the bonds) and the static glass's velocity projections."""
        self._tally = new_tally(self.layout.count if on else 0)
        self._tally_since = (self.steps, self._intruder()[0]) if on else None

    def read_forces(self) -> IntruderForces:
        if self._tally_since is None:
            raise RuntimeError("read_forces needs record_forces(True) first")
        steps0, pos0 = self._tally_since
        pos = self._intruder()[0]
        c, st = self._tally.contact, self._tally.static
        k = self.layout.count
        if self.kind == "rigid":
            r = pos - self.rigid.body[[RB_X, RB_Y]]
            static = rigid_share(st[k, :2], st[k, 2], r)
        else:
            static = st[:k, :2]
        out = IntruderForces.from_impulses(
            (self.steps - steps0) * self.dt, c[:, :2], c[:, 2], static, self.layout.bead_beta, pos - pos0
        )
        c[:] = 0.0
        st[:] = 0.0
        self._tally_since = (self.steps, pos)
        return out

    def _intruder(self):
        p, nb = self.particles, self.bed_count
        pos = p.pos[nb:].copy()
        if self.kind == "rigid":
            rb = self.rigid.body
            r = pos - rb[[RB_X, RB_Y]]
            vel = np.column_stack([rb[RB_VX] - rb[RB_OMEGA] * r[:, 1], rb[RB_VY] + rb[RB_OMEGA] * r[:, 0]])
        else:
            vel = p.vel[nb:].copy()
        return pos, vel

    def state(self, bed: bool = False) -> State:
        pos, vel = self._intruder()
        angle = self.angles()
        if bed:
            nb = self.bed_count
            return State(
                self.time, self.steps, pos, vel, self.particles.pos[:nb].copy(), self.particles.vel[:nb].copy(), angle
            )
        return State(self.time, self.steps, pos, vel, intruder_angle=angle)

    # -- inspection (tests, diagnostics) ------------------------------------------
    def rigid_body(self) -> dict:
        """The rigid rod's pose and velocities: x, v (2,), angle, omega, mass, moment."""
        if self.kind != "rigid":
            raise ValueError("no rigid rod in this scene")
        rb = self.rigid.body
        return dict(
            x=rb[[RB_X, RB_Y]].copy(),
            v=rb[[RB_VX, RB_VY]].copy(),
            angle=float(rb[RB_ANGLE]),
            omega=float(rb[RB_OMEGA]),
            mass=self.rod_mass,
            moment=self.rod_moment,
        )

    def set_rigid_omega(self, omega: float) -> None:
        """Set the rigid rod's angular velocity about its centre of mass, rad/s (tests)."""
        if self.kind != "rigid":
            raise ValueError("no rigid rod in this scene")
        self.rigid.body[RB_OMEGA] = omega

    def angles(self) -> np.ndarray:
        """Body angles of the intruder's beads (flexible rods: each bead's own; a rigid
        rod's beads share the rod's)."""
        th = self.particles.angle[self.bed_count :].copy()
        if self.kind == "rigid":
            th[:] = self.rigid.body[RB_ANGLE]
        return th

    @property
    def pair_count(self) -> int:
        return int(self._list.start[-1])

"""The reference engine: soft-sphere molecular dynamics, Hertz contacts, velocity Verlet.

The study's own method (../shared/PAPER.md), written small and exact, as the
yardstick of the fast pymunk engine. It reads the same Scene and returns the
same State.

Model
-----
* Normal contact of every pair (grain-grain, grain-intruder, bead-bead in jets):
  F = max(0, k_n delta^1.5 + alpha v_n), k_n = (4/3) E* sqrt(R*), E* and R* of
  the pair (Young's moduli and Poisson ratios of the materials; polydisperse
  radii per pair), alpha per material pair (material_map.py: from the pymunk
  pair restitution at reference.restitution_speed_m_s, or reference.alpha_kg_s).
  Convention at the end of a contact: the total normal force is clamped at zero
  (contact.py's default), so a contact never attracts and bodies coast apart
  once the force has vanished; v_n is the half-step velocity (contact.py).
* Floor (y = 0) and side walls (x = 0, x = width) are Hertz contacts with a flat
  glass body: E = cell.wall_youngs_pa, nu = cell.wall_poisson, R* = r, m* = m.
* Gravity; glass-wall friction -beta v on every particle (bed grains: the EPS
  beta scaled by the grain's mass, as in the pymunk engine).
* Loose particles (bed, jet beads) do not rotate and feel no tangential force,
  as in the study, unless reference.friction is on: then every disc rotates
  (I = m r^2 / 2, pymunk's disc moment) and each contact carries an incremental
  tangential spring, k_t = (2/7) dF_n/d(delta), with a tangential dashpot alpha,
  capped at mu F_n (Coulomb; mu = the pymunk pair coefficient), the spring force
  kept across neighbour-list rebuilds and reset when the contact opens.
* Rigid rod: one rigid body (translation + rotation); forces summed over its
  beads, torque about the centre of mass; mass N * layout.bead_mass, moment
  intruder.rigid_rod_moment. Wall damping: force -beta_total V and torque
  -beta sum(r_i^2) omega (as the pymunk engine).
* Flexible rod: beads that rotate (I = m r^2 / 2, as pymunk's), held at their
  contact points by stiff damped bonds (linear springs between the two anchor
  points, playing the part of pymunk's pivot joints) and bent by damped rotary
  springs of intruder.rotary_spring (the pymunk engine's constants). The bond's
  fastest mode is as fast as the stiffest contact of the scene (so the default
  dt resolves it by the same steps_per_contact), damped at 0.5 of critical.
  Rod beads never touch each other (pymunk: one shape group).

Integrator (velocity Verlet, PAPER.md)
--------------------------------------
Per step, with h = dt / 2 and F the contact/bond force:
  1. half kick  v <- v D + (g + F/m) h phi,  D = exp(-k h), phi = (1 - D)/(k h), k = beta/m
  2. drift      x <- x + v dt  (angles: theta <- theta + omega dt)
  3. forces F(x, v) at the new positions with the half-step velocity
  4. half kick  as 1 with the new F.
With beta = 0 this is exactly r' = r + v dt + a dt^2/2, v' = v + (a + a') dt/2.
The half kick is the exact solution of m dv/dt = m g - beta v + F for F held
constant over the half step, so wall damping is exact for any dt in free flight
(the velocity after each whole step is the analytic v(t) of freefall.py) and
consistent with velocity Verlet in contact (second order, as the contact force).

Neighbours: a Verlet list (neighbours.py, cell list) with skin reference.skin_m,
rebuilt when some particle has moved skin / 2 since the last build.

Why numba: the study's bed has 6000 grains and a steel-steel contact needs
sub-microsecond steps, so a run is 1e11 particle-steps. Vectorised numpy costs
~1-3 us per particle-step (dozens of array passes, temporaries, fancy
indexing of pair lists); one compiled loop over the neighbour list that does the
whole step (kick, drift, rebuild check, forces, kick) in cache-resident arrays
costs ~0.1 us, in the range of LAMMPS granular on one core. Serial loops in a
fixed order keep it deterministic: same Scene and bed, same numbers.

Time step: reference.dt_s, or by default the Hertz contact time of the stiffest
pair the scene can produce at its largest expected impact speed divided by
reference.steps_per_contact (material_map.time_step). A dt above the stability
bound runs with a RuntimeWarning naming the bound.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numba import njit

from ..freefall import relax_factor
from ..glass import particle_limits, rigid_lever_m
from ..intruder import IntruderLayout, rigid_rod_moment, rod_offsets, rotary_spring
from ..material_map import pair_models
from .base import State
from .neighbours import build_verlet_list

#: tangential spring stiffness / tangent normal stiffness (friction on)
KT_RATIO = 2.0 / 7.0
#: damping ratio of the fastest mode of a flexible rod's bonds
BOND_DAMPING_RATIO = 0.5
#: the stability bound of the bond mode is taken with this safety factor
BOND_BOUND_FACTOR = 0.8
#: relaxing a pymunk-settled bed (relax_bed): duration, drag rate, speed scale of its overlaps
RELAX_S = 0.02
RELAX_RATE_S = 2000.0
RELAX_SPEED_M_S = 3.0

# rigid body record layout; the last four: glass friction's constant part (N), its load
# coefficient, the current F_max (N), the torque lever (m)
_X, _Y, _TH, _VX, _VY, _W, _FX, _FY, _T, _IM, _II, _DV, _PV, _DW, _PW, _GC, _GK, _GF, _LV = range(19)
RB_SIZE = 19
# glass array columns, per particle: constant part of F_max (N), load coefficient, contact load (N)
_G_CONST, _G_COEFF, _G_LOAD = range(3)


# ----------------------------------------------------------------------------- kernel
@njit(cache=True, inline="always")
def _normal_force(k, a, delta, vn):
    """Hertz + dashpot normal force, clamped at zero; returns (force, sqrt(delta))."""
    sq = math.sqrt(delta)
    fn = k * delta * sq + a * vn
    if fn < 0.0:
        fn = 0.0
    return fn, sq


@njit(cache=True, inline="always")
def _coulomb(vx, vy, lim):
    """Static glass friction as an implicit Coulomb projection of a trial velocity:
    stopped if an impulse of the friction limit cancels it (lim = F_max dt / m, m/s),
    else shortened by lim (glass.py)."""
    s = math.sqrt(vx * vx + vy * vy)
    if s <= lim:
        return 0.0, 0.0
    c = 1.0 - lim / s
    return vx * c, vy * c


@njit(cache=True, inline="always")
def _tangential(ft_el, vt, kt, gam, lim, dt):
    """Incremental tangential spring + dashpot capped at lim; returns (new elastic part, total)."""
    fe = ft_el - kt * vt * dt
    if abs(fe) > lim:
        fe = math.copysign(lim, fe)
        return fe, fe
    tot = fe - gam * vt
    if abs(tot) > lim:
        tot = math.copysign(lim, tot)
    return fe, tot


@njit(cache=True)
def _forces(x, v, th, w, f, tq, rad, start, nbr, kn, al, mu, ft, knw, alw, muw, ftw, width,
            friction, hdt, bonds, bond_p, rb, rb_first, rb_off, glass):
    """Contact, wall and bond forces at (x, v); updates the tangential history by hdt
    and each particle's contact load glass[:, _G_LOAD] = sum_c |f_c| (bonds excluded)."""
    n = x.shape[0]
    # -- walls: left (n = -x), right (n = +x), floor (n = -y); t = (-n_y, n_x)
    # (this pass also resets f and tq: it assigns instead of adding)
    for i in range(n):
        r = rad[i]
        if x[i, 0] > r and x[i, 0] + r < width and x[i, 1] > r:  # touches no wall (the usual case)
            f[i, 0] = 0.0
            f[i, 1] = 0.0
            tq[i] = 0.0
            glass[i, _G_LOAD] = 0.0
            if friction:
                ftw[i, 0] = 0.0
                ftw[i, 1] = 0.0
                ftw[i, 2] = 0.0
            continue
        fxi = 0.0
        fyi = 0.0
        tqi = 0.0
        load = 0.0
        for s in range(3):
            if s == 0:
                delta = r - x[i, 0]
                nx, ny = -1.0, 0.0
            elif s == 1:
                delta = x[i, 0] + r - width
                nx, ny = 1.0, 0.0
            else:
                delta = r - x[i, 1]
                nx, ny = 0.0, -1.0
            if delta <= 0.0:
                ftw[i, s] = 0.0
                continue
            fn, sq = _normal_force(knw[i], alw[i], delta, v[i, 0] * nx + v[i, 1] * ny)
            fx = -fn * nx
            fy = -fn * ny
            if friction:
                tx = -ny
                ty = nx
                vt = v[i, 0] * tx + v[i, 1] * ty + w[i] * r
                fe, tot = _tangential(ftw[i, s], vt, KT_RATIO * 1.5 * knw[i] * sq, alw[i], muw[i] * fn, hdt)
                ftw[i, s] = fe
                fx += tot * tx
                fy += tot * ty
                tqi += r * tot
            fxi += fx
            fyi += fy
            load += math.sqrt(fx * fx + fy * fy)
        f[i, 0] = fxi
        f[i, 1] = fyi
        tq[i] = tqi
        glass[i, _G_LOAD] = load
    # -- pairs of the Verlet list
    for i in range(n):
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        ri = rad[i]
        fxi = 0.0
        fyi = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = x[j, 0] - xi0
            dy = x[j, 1] - xi1
            rr = ri + rad[j]
            d2 = dx * dx + dy * dy
            if d2 >= rr * rr:
                ft[k] = 0.0
                continue
            d = math.sqrt(d2)
            nx = dx / d
            ny = dy / d
            delta = rr - d
            vrx = v[i, 0] - v[j, 0]
            vry = v[i, 1] - v[j, 1]
            fn, sq = _normal_force(kn[k], al[k], delta, vrx * nx + vry * ny)
            fx = -fn * nx
            fy = -fn * ny
            if friction:
                tx = -ny
                ty = nx
                vt = vrx * tx + vry * ty + w[i] * ri + w[j] * rad[j]
                fe, tot = _tangential(ft[k], vt, KT_RATIO * 1.5 * kn[k] * sq, al[k], mu[k] * fn, hdt)
                ft[k] = fe
                fx += tot * tx
                fy += tot * ty
                tq[i] += ri * tot
                tq[j] += rad[j] * tot
            fxi += fx
            fyi += fy
            f[j, 0] -= fx
            f[j, 1] -= fy
            fm = math.sqrt(fx * fx + fy * fy)
            glass[i, _G_LOAD] += fm
            glass[j, _G_LOAD] += fm
        f[i, 0] += fxi
        f[i, 1] += fyi
    # -- flexible rod: anchor bonds and rotary springs between beads i and i + 1
    kb, cb, kr, cr, ra = bond_p[0], bond_p[1], bond_p[2], bond_p[3], bond_p[4]
    for q in range(bonds.shape[0]):
        i = bonds[q]
        j = i + 1
        uix = -math.sin(th[i])
        uiy = math.cos(th[i])
        ujx = -math.sin(th[j])
        ujy = math.cos(th[j])
        # anchor of i towards the tail, of j towards the tip: x_i + ra u_i, x_j - ra u_j
        gx = x[i, 0] + ra * uix - x[j, 0] + ra * ujx
        gy = x[i, 1] + ra * uiy - x[j, 1] + ra * ujy
        gvx = v[i, 0] - w[i] * ra * uiy - v[j, 0] - w[j] * ra * ujy
        gvy = v[i, 1] + w[i] * ra * uix - v[j, 1] - w[j] * ra * ujx
        fx = -kb * gx - cb * gvx
        fy = -kb * gy - cb * gvy
        f[i, 0] += fx
        f[i, 1] += fy
        f[j, 0] -= fx
        f[j, 1] -= fy
        tq[i] += ra * (uix * fy - uiy * fx)
        tq[j] += ra * (ujx * fy - ujy * fx)
        t = -kr * (th[j] - th[i]) - cr * (w[j] - w[i])
        tq[j] += t
        tq[i] -= t
    # -- rigid rod: sum forces and torques of its beads about the centre of mass
    if rb_first >= 0:
        fx = 0.0
        fy = 0.0
        t = 0.0
        load = 0.0
        for p in range(rb_off.shape[0]):
            i = rb_first + p
            rx = x[i, 0] - rb[_X]
            ry = x[i, 1] - rb[_Y]
            fx += f[i, 0]
            fy += f[i, 1]
            t += rx * f[i, 1] - ry * f[i, 0] + tq[i]
            load += glass[i, _G_LOAD]
        rb[_FX] = fx
        rb[_FY] = fy
        rb[_T] = t
        rb[_GF] = rb[_GC] + rb[_GK] * load


@njit(cache=True, inline="always")
def _kick_one(v, f, inv_m, dh, ph, g, glass, i):
    """Half kick of particle i: exact damped update, then the glass's Coulomb projection."""
    vx = v[i, 0] * dh[i] + f[i, 0] * inv_m[i] * ph[i]
    vy = v[i, 1] * dh[i] + (f[i, 1] * inv_m[i] - g) * ph[i]
    fmax = glass[i, _G_CONST] + glass[i, _G_COEFF] * glass[i, _G_LOAD]
    if fmax > 0.0:
        vx, vy = _coulomb(vx, vy, fmax * inv_m[i] * ph[i])
    v[i, 0] = vx
    v[i, 1] = vy


@njit(cache=True)
def _kick(v, w, f, tq, inv_m, inv_I, dyn, dh, ph, g, h, rb, rb_first, glass):
    """Half kick: the exact solution of dv/dt = g - k v + F/m over h with F constant,
    then static glass friction (_coulomb)."""
    n = v.shape[0]
    for i in range(n):
        if dyn[i]:
            _kick_one(v, f, inv_m, dh, ph, g, glass, i)
            w[i] += tq[i] * inv_I[i] * h
    if rb_first >= 0:
        _kick_rigid(rb, g)


@njit(cache=True, inline="always")
def _kick_rigid(rb, g):
    vx = rb[_VX] * rb[_DV] + rb[_FX] * rb[_IM] * rb[_PV]
    vy = rb[_VY] * rb[_DV] + (rb[_FY] * rb[_IM] - g) * rb[_PV]
    w = rb[_W] * rb[_DW] + rb[_T] * rb[_II] * rb[_PW]
    if rb[_GF] > 0.0:
        vx, vy = _coulomb(vx, vy, rb[_GF] * rb[_IM] * rb[_PV])
        w, _ = _coulomb(w, 0.0, rb[_GF] * rb[_LV] * rb[_II] * rb[_PW])
    rb[_VX] = vx
    rb[_VY] = vy
    rb[_W] = w


@njit(cache=True)
def _place_rigid(x, v, w, rb, rb_first, rb_off):
    """Bead positions and velocities of the rigid rod from its pose."""
    c = math.cos(rb[_TH])
    s = math.sin(rb[_TH])
    for p in range(rb_off.shape[0]):
        i = rb_first + p
        rx = c * rb_off[p, 0] - s * rb_off[p, 1]
        ry = s * rb_off[p, 0] + c * rb_off[p, 1]
        x[i, 0] = rb[_X] + rx
        x[i, 1] = rb[_Y] + ry
        v[i, 0] = rb[_VX] - rb[_W] * ry
        v[i, 1] = rb[_VY] + rb[_W] * rx
        w[i] = rb[_W]


@njit(cache=True)
def _run(nsteps, dt, g, x, v, th, w, f, tq, inv_m, inv_I, rad, mat, group, dyn, dh, ph, xb,
         start, nbr, kn, al, mu, ft, knw, alw, muw, ftw, width, friction, skin,
         e_tab, a_tab, m_tab, bonds, bond_p, rb, rb_first, rb_off, glass):
    """nsteps of velocity Verlet; returns the (possibly rebuilt) list and the number of rebuilds."""
    h = 0.5 * dt
    n = x.shape[0]
    lim2 = 0.25 * skin * skin
    rebuilds = 0
    for _ in range(nsteps):
        # first half kick and drift, fused (one pass over the particles)
        dmax = 0.0
        for i in range(n):
            if dyn[i]:
                _kick_one(v, f, inv_m, dh, ph, g, glass, i)
                x[i, 0] += v[i, 0] * dt
                x[i, 1] += v[i, 1] * dt
                if inv_I[i] != 0.0:
                    w[i] += tq[i] * inv_I[i] * h
                    th[i] += w[i] * dt
                ddx = x[i, 0] - xb[i, 0]
                ddy = x[i, 1] - xb[i, 1]
                d2 = ddx * ddx + ddy * ddy
                if d2 > dmax or d2 != d2:
                    dmax = d2
        if rb_first >= 0:
            _kick_rigid(rb, g)
            rb[_X] += rb[_VX] * dt
            rb[_Y] += rb[_VY] * dt
            rb[_TH] += rb[_W] * dt
            _place_rigid(x, v, w, rb, rb_first, rb_off)
            for i in range(rb_first, rb_first + rb_off.shape[0]):
                ddx = x[i, 0] - xb[i, 0]
                ddy = x[i, 1] - xb[i, 1]
                d2 = ddx * ddx + ddy * ddy
                if d2 > dmax or d2 != d2:
                    dmax = d2
        if not dmax <= lim2:  # also true for NaN: the list is rebuilt, the guard reports it
            start, nbr, kn, al, mu, ft = build_verlet_list(x, rad, group, mat, skin, e_tab, a_tab, m_tab,
                                                           start, nbr, ft)
            for i in range(n):
                xb[i, 0] = x[i, 0]
                xb[i, 1] = x[i, 1]
            rebuilds += 1
        _forces(x, v, th, w, f, tq, rad, start, nbr, kn, al, mu, ft, knw, alw, muw, ftw, width,
                friction, dt, bonds, bond_p, rb, rb_first, rb_off, glass)
        _kick(v, w, f, tq, inv_m, inv_I, dyn, dh, ph, g, h, rb, rb_first, glass)
    return start, nbr, kn, al, mu, ft, rebuilds


# ----------------------------------------------------------------------------- engine
def _half_kick_factors(k, h):
    k = np.asarray(k, dtype=float)
    return np.exp(-k * h), h * relax_factor(k, h)


def relax_bed(pos, radius, mass, pairs, width, g, friction, skin):
    """The bed under this engine's own contact law: a pymunk-settled bed overlaps by
    up to ~2 % of a diameter (Chipmunk's collision slop and bias), which stores in
    Hertz springs the energy of a ~2.6 m/s impact and would make the bed pop.
    The grains are relaxed for RELAX_S under gravity with a strong drag
    (RELAX_RATE_S: faster than the contact vibrations) and returned at rest; they
    move by about the overlaps (tens of micrometres), so the bed stays the same packing."""
    n = len(radius)
    pe, pw = pairs["eps-eps"], pairs["eps-wall"]
    t_c = min(pe.contact_time(RELAX_SPEED_M_S), pw.contact_time(RELAX_SPEED_M_S))
    dt = t_c / 20
    x = np.array(pos, float)
    v = np.zeros((n, 2))
    th, w, f, tq = np.zeros(n), np.zeros(n), np.zeros((n, 2)), np.zeros(n)
    inv_m = 1.0 / mass
    inv_I = 2.0 / (mass * radius ** 2) if friction else np.zeros(n)
    mat, group, dyn = np.zeros(n, np.int64), np.zeros(n, np.int64), np.ones(n, np.bool_)
    dh, ph = _half_kick_factors(np.full(n, RELAX_RATE_S), 0.5 * dt)
    tab = [np.full((2, 2), getattr(pe, a)) for a in ("E_star", "alpha", "mu")]
    knw = 4.0 / 3.0 * pw.E_star * np.sqrt(radius)
    alw, muw = np.full(n, pw.alpha), np.full(n, pw.mu)
    e0 = np.zeros(1, np.int64)
    lst = build_verlet_list(x, radius, group, mat, skin, *tab, e0, e0[:0], np.zeros(0))
    xb = x.copy()
    ftw = np.zeros((n, 3))
    glass = np.zeros((n, 3))
    args = (knw, alw, muw, ftw, float(width), bool(friction), float(skin), *tab, np.zeros(0, np.int64),
            np.zeros(5), np.zeros(RB_SIZE), -1, np.zeros((0, 2)), glass)
    _forces(x, v, th, w, f, tq, radius, *lst, knw, alw, muw, ftw, float(width), bool(friction), 0.0,
            np.zeros(0, np.int64), np.zeros(5), np.zeros(RB_SIZE), -1, np.zeros((0, 2)), glass)
    _run(int(round(RELAX_S / dt)), dt, g, x, v, th, w, f, tq, inv_m, inv_I, radius, mat, group, dyn, dh, ph,
         xb, *lst, *args)
    return x


class ReferenceEngine:
    """Hertz / velocity-Verlet engine (see the module docstring).

    layout.velocity may be (2,) (every bead) or (k, 2) per bead (tests); for a
    rigid rod per-bead velocities are reduced to the body's V and omega.
    """

    name = "reference"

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
        if nb > 0:
            bed_pos = relax_bed(bed_pos, np.asarray(bed.radius, float), np.asarray(bed.mass, float), pairs,
                                scene.cell.width_m, g, num.friction, num.skin_m)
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
            group[nb:] = 1
        dyn = np.ones(n, np.bool_)
        inv_m = 1.0 / mass
        rotates = num.friction or kind == "flexible"
        inv_I = np.zeros(n)
        if num.friction:
            inv_I[:] = 2.0 / (mass * rad ** 2)
        if kind == "flexible":
            inv_I[nb:] = 2.0 / (layout.bead_mass * layout.radius ** 2)

        # -- contact tables: materials 0 = EPS, 1 = intruder; walls per particle
        names = {(0, 0): "eps-eps", (0, 1): "intruder-eps", (1, 0): "intruder-eps", (1, 1): "intruder-intruder"}
        e_tab, a_tab, m_tab = np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((2, 2))
        for (a, b), name in names.items():
            if name in pairs:
                e_tab[a, b], a_tab[a, b], m_tab[a, b] = pairs[name].E_star, pairs[name].alpha, pairs[name].mu
        wall = [pairs.get("eps-wall"), pairs["intruder-wall"]]
        knw = np.array([0.0 if wall[m] is None else 4.0 / 3.0 * wall[m].E_star for m in matid]) * np.sqrt(rad)
        alw = np.array([0.0 if wall[m] is None else wall[m].alpha for m in matid])
        muw = np.array([0.0 if wall[m] is None else wall[m].mu for m in matid])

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
            rr = (layout.bead_mass * (r ** 2).sum(axis=1)).sum()
            W = float((layout.bead_mass * (r[:, 0] * (vel0[:, 1] - V[1]) - r[:, 1] * (vel0[:, 0] - V[0]))).sum() / rr)
            k_v = layout.bead_beta.sum() / M
            k_w = layout.bead_beta[0] * (rb_off ** 2).sum() / inertia
            rb[[_X, _Y, _TH, _VX, _VY, _W]] = [com[0], com[1], layout.angle, V[0], V[1], W]
            rb[_IM], rb[_II] = 1.0 / M, 1.0 / inertia
            self.rod_mass, self.rod_moment = M, inertia
            dyn[nb:] = False
        self._k_v_body = (k_v, k_w) if kind == "rigid" else None

        # -- flexible rod bonds
        bonds = np.zeros(0, np.int64)
        bond_p = np.zeros(5)
        if kind == "flexible" and k > 1:
            bonds = np.arange(nb, nb + k - 1, dtype=np.int64)
            kr, cr = rotary_spring(scene)
            m_b = float(layout.bead_mass.min())
            omega = math.pi / t_c_min           # the bond's fastest mode: as fast as the stiffest contact
            kb = m_b * omega ** 2 / 6.0         # that mode: omega^2 = 6 kb / m (two beads, I = m r^2/2)
            cb = 2.0 * BOND_DAMPING_RATIO * math.sqrt(kb * m_b / 6.0)
            bond_p = np.array([kb, cb, kr, cr, float(layout.radius[0])])
            self.bond_stiffness, self.bond_damping = kb, cb
            self.rotary_stiffness, self.rotary_damping = kr, cr
            bounds["flexible-bond"] = BOND_BOUND_FACTOR * 2.0 / omega
        self.stability_bound = min(bounds.values())
        self.bound_pair = min(bounds, key=bounds.get)

        dt = float(num.dt_s) if num.dt_s is not None else self.default_dt
        if dt > self.stability_bound:
            warnings.warn(
                f"reference.dt_s = {dt:.3g} s is above the stability bound {self.stability_bound:.3g} s "
                f"({self.bound_pair} at {pairs.get(self.bound_pair, pairs[self.stiffest_pair]).v_max:.2f} m/s); "
                f"the default would be {self.default_dt:.3g} s (Hertz contact time of {self.stiffest_pair} / "
                f"{num.steps_per_contact}); expect an unstable run", RuntimeWarning, stacklevel=2)
        self.dt = dt
        self.time = 0.0
        self.steps = 0
        self.rebuilds = 0
        h = 0.5 * dt
        dh, ph = _half_kick_factors(beta / mass, h)
        if kind == "rigid":
            rb[_DV], rb[_PV] = _half_kick_factors(k_v, h)
            rb[_DW], rb[_PW] = _half_kick_factors(k_w, h)
            _place_rigid(x, v, w, rb, rb_first, rb_off)
        glass = np.zeros((n, 3))
        glass[:, _G_CONST], glass[:, _G_COEFF] = particle_limits(scene, bed.mass, layout.bead_mass)
        if kind == "rigid":   # the rod is one body: its beads' limits act on it (glass.py)
            rb[_GC], rb[_GK] = glass[nb:, _G_CONST].sum(), glass[nb:, _G_COEFF].max(initial=0.0)
            rb[_LV] = rigid_lever_m(rb_off)
            glass[nb:, :2] = 0.0
        self.g = g
        self.width = float(scene.cell.width_m)
        self.friction = bool(num.friction)
        self.rotates = rotates
        self.skin = float(num.skin_m)
        self._p = dict(x=x, v=v, th=th, w=w, f=np.zeros((n, 2)), tq=np.zeros(n), inv_m=inv_m, inv_I=inv_I,
                       rad=rad, mat=matid, group=group, dyn=dyn, dh=dh, ph=ph, knw=knw, alw=alw, muw=muw,
                       ftw=np.zeros((n, 3)), e_tab=e_tab, a_tab=a_tab, m_tab=m_tab, bonds=bonds,
                       bond_p=bond_p, rb=rb, rb_first=rb_first, rb_off=np.ascontiguousarray(rb_off, float),
                       glass=glass)
        self.mass = mass
        self.beta = beta
        p = self._p
        empty_i, empty_f = np.zeros(1, np.int64), np.zeros(0)
        self._list = build_verlet_list(x, rad, group, matid, self.skin, e_tab, a_tab, m_tab,
                                       empty_i, empty_i[:0], empty_f)
        self._xb = x.copy()
        _forces(x, v, th, w, p["f"], p["tq"], rad, *self._list[:6], knw, alw, muw, p["ftw"], self.width,
                self.friction, 0.0, bonds, bond_p, rb, rb_first, p["rb_off"], glass)

    # -- running ------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        if n <= 0:
            return
        p = self._p
        out = _run(int(n), self.dt, self.g, p["x"], p["v"], p["th"], p["w"], p["f"], p["tq"], p["inv_m"],
                   p["inv_I"], p["rad"], p["mat"], p["group"], p["dyn"], p["dh"], p["ph"], self._xb,
                   *self._list, p["knw"], p["alw"], p["muw"], p["ftw"], self.width, self.friction, self.skin,
                   p["e_tab"], p["a_tab"], p["m_tab"], p["bonds"], p["bond_p"], p["rb"], p["rb_first"],
                   p["rb_off"], p["glass"])
        self._list = out[:6]
        self.rebuilds += int(out[6])
        self.steps += n
        self.time = self.steps * self.dt

    def _intruder(self):
        p, nb = self._p, self.bed_count
        pos = p["x"][nb:].copy()
        if self.kind == "rigid":
            rb = p["rb"]
            r = pos - rb[[_X, _Y]]
            vel = np.column_stack([rb[_VX] - rb[_W] * r[:, 1], rb[_VY] + rb[_W] * r[:, 0]])
        else:
            vel = p["v"][nb:].copy()
        return pos, vel

    def state(self, bed: bool = False) -> State:
        pos, vel = self._intruder()
        angle = self.angles()
        if bed:
            nb = self.bed_count
            return State(self.time, self.steps, pos, vel, self._p["x"][:nb].copy(), self._p["v"][:nb].copy(), angle)
        return State(self.time, self.steps, pos, vel, intruder_angle=angle)

    # -- inspection (tests, diagnostics) ------------------------------------------
    def rigid_body(self) -> dict:
        """The rigid rod's pose and velocities: x, v (2,), angle, omega, mass, moment."""
        if self.kind != "rigid":
            raise ValueError("no rigid rod in this scene")
        rb = self._p["rb"]
        return dict(x=rb[[_X, _Y]].copy(), v=rb[[_VX, _VY]].copy(), angle=float(rb[_TH]), omega=float(rb[_W]),
                    mass=self.rod_mass, moment=self.rod_moment)

    def angles(self) -> np.ndarray:
        """Body angles of the intruder's beads (flexible rods: each bead's own; a rigid
        rod's beads share the rod's)."""
        th = self._p["th"][self.bed_count:].copy()
        if self.kind == "rigid":
            th[:] = self._p["rb"][_TH]
        return th

    @property
    def pair_count(self) -> int:
        return int(self._list[0][-1])

"""The reference engine's compiled step: velocity Verlet over Hertz contacts (numba).

Per step, with h = dt / 2 and F the contact / bond force (SI units):
  1. half kick  v <- v D + (g + F/m) h phi,  D = exp(-k h), phi = (1 - D)/(k h), k = beta/m,
     then the glass's static friction (an implicit Coulomb projection, glass.py)
  2. drift      x <- x + v dt  (angles: theta <- theta + omega dt)
  3. forces F(x, v) at the new positions with the half-step velocity (contact.normal_force)
  4. half kick  as 1 with the new F.
Source: velocity Verlet as in the study; with beta = 0 it is r' = r + v dt + a dt^2/2,
v' = v + (a + a') dt/2. Limits: explicit, stable below the bound of engines/reference.py.

The state lives in a few named tuples of arrays (Particles, Walls, neighbours.PairList,
Rigid, Chain, Numerics), mutated in place; serial loops in a fixed order keep a run
deterministic.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from ..physics.contact import normal_force
from ..physics.freefall import expm1, relax_factor
from .neighbours import rebuild_verlet_list
from .portable_math import sincos

#: tangential spring stiffness / tangent normal stiffness (friction on)
KT_RATIO = 2.0 / 7.0

#: every disc (bed grains first, then the intruder's beads): pos, vel (n, 2) m, m/s; angle
#: (rad), omega (rad/s), force (n, 2) N, torque (N m); inv_mass (1/kg), inv_inertia (0: does
#: not rotate); radius (m); material id (0 EPS, 1 intruder); group (rod beads share one > 0:
#: never in contact); moves (False: a rigid rod's beads, moved by the body); decay = D and
#: kick = h phi of the half kick (s); pos_at_build (the Verlet list's build positions);
#: glass friction's F_max = glass_const + glass_per_load * load (N), load = sum of |contact force|;
#: frozen: bed grains held static (freezing), whose contacts with walls and with each other
#: are constant and summed once into held_force (n, 2) N, held_torque (N m), held_load (N)
Particles = namedtuple(
    "Particles",
    "pos vel angle omega force torque inv_mass inv_inertia radius material "
    "group moves decay kick pos_at_build glass_const glass_per_load load "
    "frozen held_force held_torque held_load",
)
#: per particle, its contact with a flat wall (left x = 0, right x = width, floor y = 0):
#: k_n (N m^-1.5), alpha (kg/s), mu, tangential spring force per wall ft (n, 3) N; width (m)
Walls = namedtuple("Walls", "k_n alpha mu ft width")
#: a rigid rod: body record (the RB_* fields), index of its first bead (-1: no rod), bead
#: offsets from the centre of mass in the body frame (k, 2) m
Rigid = namedtuple("Rigid", "body first offsets")
#: a flexible rod: bonds[q] = i bonds beads i and i + 1; anchor springs k_bond (N/m) and
#: c_bond (kg/s) between the beads' rims (anchor = bead radius, m), rotary spring k_rot
#: (N m/rad) and c_rot (N m s/rad)
Chain = namedtuple("Chain", "bonds k_bond c_bond k_rot c_rot anchor")
#: dt (s), gravity g (m/s^2, pointing down), friction (tangential contact forces on),
#: skin of the Verlet list (m)
Numerics = namedtuple("Numerics", "dt g friction skin")
#: the intruder's impulses summed over the steps while forces are recorded (zero rows: off):
#: contact (k, 3) per bead, the contact forces' impulse x, y (N s) and their moment about
#: the bead's centre (N m s), bonds excluded; static (k + 1, 3) the static glass friction's
#: impulse x, y and angular impulse per bead, row k the rigid rod's body (its beads' rows stay 0)
Tally = namedtuple("Tally", "contact static")

# the rigid body record: pose, velocities, summed force and torque, inverse mass and
# moment, half-kick factors of translation and rotation, glass friction's constant part
# (N), its load coefficient, the current F_max (N), the torque lever (m), and 1.0 if the
# glass acts per bead (glass.rigid_friction "per_bead": rod_coulomb, each bead's own
# glass_const + glass_per_load load), 0.0 at the centre (F_max, the lever)
(
    RB_X,
    RB_Y,
    RB_ANGLE,
    RB_VX,
    RB_VY,
    RB_OMEGA,
    RB_FX,
    RB_FY,
    RB_TORQUE,
    RB_INV_MASS,
    RB_INV_INERTIA,
    RB_DECAY_V,
    RB_KICK_V,
    RB_DECAY_W,
    RB_KICK_W,
    RB_GLASS_CONST,
    RB_GLASS_PER_LOAD,
    RB_GLASS_FMAX,
    RB_LEVER,
    RB_PER_BEAD,
) = range(20)
RB_SIZE = 20
#: rod_coulomb: at most this many Gauss-Seidel sweeps over the beads, stopping early when no
#: bead's impulse changed by more than ROD_TOL x the largest bead limit in a sweep (a rod
#: of 15 reaches it in ~30 sweeps: each sweep shrinks the error ~3x, tests/test_rod_friction.py)
ROD_SWEEPS = 100
ROD_TOL = 1e-12


# -- plain-Python constructors of the state
def half_kick_factors(k, h):
    """(D, h phi) of the half kick over h (s) at damping rate k (1/s)."""
    k = np.asarray(k, dtype=float)
    return 1.0 + expm1(-k * h), h * relax_factor(k, h)


def new_tally(k: int) -> Tally:
    """A force tally for k intruder beads, zeroed (k = 0: recording off)."""
    return Tally(np.zeros((k, 3)), np.zeros((k + 1 if k else 0, 3)))


def not_frozen(n: int) -> dict:
    """Particles' freezing fields for n discs, none frozen."""
    return dict(
        frozen=np.zeros(n, np.bool_), held_force=np.zeros((n, 2)), held_torque=np.zeros(n), held_load=np.zeros(n)
    )


def no_rod():
    """(Rigid, Chain) of a scene with neither a rigid nor a flexible rod."""
    return Rigid(np.zeros(RB_SIZE), -1, np.zeros((0, 2))), Chain(np.zeros(0, np.int64), 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def coulomb(vx, vy, lim):
    """Static glass friction as an implicit Coulomb projection of a trial velocity:
    stopped if an impulse of the friction limit cancels it (lim = F_max dt / m, m/s),
    else shortened by lim (glass.py)."""
    s = math.sqrt(vx * vx + vy * vy)
    if s <= lim:
        return 0.0, 0.0
    c = 1.0 - lim / s
    return vx * c, vy * c


@njit(cache=True)
def rod_coulomb(vx, vy, w, angle, offsets, gc, gpl, load, first, im, ii, kick):
    """Static glass friction per bead of a rigid rod (glass.rigid_friction "per_bead"), an
    implicit Coulomb projection of the rod's trial velocity (vx, vy, w) (m/s, rad/s):
    impulses J_q on bead q at r_q = R(angle) offsets[q] (m), |J_q| <= L_q = F_q kick (N s;
    F_q = gc[i] + gpl[i] load[i], i = first + q, N; kick = h phi, s), with
      v' = v + im sum_q J_q,  w' = w + ii sum_q r_q x J_q   (im = 1/M, ii = 1/I)
    such that each bead sticks (u_q' = v' + w' z x r_q = 0) or slides with
    J_q = -L_q u_q' / |u_q'|: the minimiser of M |v' - v|^2 / 2 + I (w' - w)^2 / 2 +
    sum_q L_q |u_q'| (unique: strictly convex), so the static friction only removes kinetic
    energy. Solved by projected Gauss-Seidel over the beads in order q = 0..k-1: bead q's
    running total J_q <- clamp(J_q - c_q u_q) to its disk, c_q = 1 / (im + ii r_q^2) (the
    inverse of the largest mobility of the rod's point r_q, so each update lowers the
    energy), applied to (v, w); at most ROD_SWEEPS sweeps, until a sweep changes no J_q by
    more than ROD_TOL max_q L_q. A fixed point is exactly Coulomb's: inside the disk u_q' = 0,
    on it J_q is along -u_q'. (Clamping the stopping impulse K_q^-1 u_q instead, K_q = im 1 +
    ii (z x r_q)(z x r_q)^T, tilts a sliding bead's friction to -K_q^-1 u_q, towards the rod's
    axis: a rod of 15 sliding and turning kept 3.5 % too much spin after 2 ms, 16 % after 8 ms.)
    Returns (vx', vy', w'). One bead: coulomb's projection. Deterministic (fixed order)."""
    k = offsets.shape[0]
    s, c = sincos(angle)
    b = np.empty((k, 6))  # per bead: r x, r y, limit (N s), c_q, accumulated J x, J y
    lmax = 0.0
    for q in range(k):
        rx = c * offsets[q, 0] - s * offsets[q, 1]
        ry = s * offsets[q, 0] + c * offsets[q, 1]
        b[q, 0] = rx
        b[q, 1] = ry
        i = first + q
        b[q, 2] = (gc[i] + gpl[i] * load[i]) * kick
        b[q, 3] = 1.0 / (im + ii * (rx * rx + ry * ry))
        b[q, 4] = 0.0
        b[q, 5] = 0.0
        if b[q, 2] > lmax:
            lmax = b[q, 2]
    if lmax <= 0.0:
        return vx, vy, w
    for _ in range(ROD_SWEEPS):
        dmax = 0.0
        for q in range(k):
            lim = b[q, 2]
            if lim <= 0.0:
                continue
            rx = b[q, 0]
            ry = b[q, 1]
            cq = b[q, 3]
            nx = b[q, 4] - cq * (vx - w * ry)  # u = v + w z x r, z x r = (-ry, rx)
            ny = b[q, 5] - cq * (vy + w * rx)
            n2 = nx * nx + ny * ny
            if n2 > lim * lim:
                f = lim / math.sqrt(n2)
                nx *= f
                ny *= f
            dx = nx - b[q, 4]
            dy = ny - b[q, 5]
            b[q, 4] = nx
            b[q, 5] = ny
            vx += dx * im
            vy += dy * im
            w += ii * (rx * dy - ry * dx)
            d = math.sqrt(dx * dx + dy * dy)
            if d > dmax:
                dmax = d
        if dmax <= ROD_TOL * lmax:
            break
    return vx, vy, w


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
def forces(p, walls, pl, rigid, chain, friction, dt_t):
    """Contact, wall and bond forces at (pos, vel) into p.force / p.torque; updates the
    tangential history by dt_t (s) and each particle's contact load p.load = sum_c |f_c|
    (bonds excluded)."""
    rows = np.arange(p.pos.shape[0])
    _contacts(p, walls, pl, friction, dt_t, rows, rows.shape[0])
    _bonds(p, chain)
    _sum_rigid(p, rigid)


@njit(cache=True)
def _forces_rows(p, walls, pl, rigid, chain, friction, dt_t, tally, rows, nrows):
    """forces over the particles rows[:nrows] (sorted; every particle not frozen and every
    frozen one with a live partner, LiveSet), adding the intruder's contact impulses of this
    step (dt_t) to tally.contact if it has rows."""
    _contacts(p, walls, pl, friction, dt_t, rows, nrows)
    c = tally.contact
    first = p.pos.shape[0] - c.shape[0]
    for q in range(c.shape[0]):
        c[q, 0] += p.force[first + q, 0] * dt_t
        c[q, 1] += p.force[first + q, 1] * dt_t
        c[q, 2] += p.torque[first + q] * dt_t
    _bonds(p, chain)
    _sum_rigid(p, rigid)


@njit(cache=True, inline="always")
def wall_overlap(x, r, width, s):
    """Overlap (m) and outward normal of a disc at x, radius r, with wall s (0 left x = 0,
    1 right x = width, 2 floor y = 0), as forces() takes them."""
    if s == 0:
        return r - x[0], -1.0, 0.0
    if s == 1:
        return x[0] + r - width, 1.0, 0.0
    return r - x[1], 0.0, -1.0


@njit(cache=True, inline="always")
def _wall_contact(p, walls, i, friction, dt_t):
    """Particle i's contact forces from the three flat walls: (fx, fy, torque, load);
    updates its tangential histories walls.ft[i] by dt_t (s)."""
    x, v, r = p.pos, p.vel, p.radius[i]
    fxi = 0.0
    fyi = 0.0
    tqi = 0.0
    load = 0.0
    for s in range(3):  # t = (-n_y, n_x)
        delta, nx, ny = wall_overlap(x[i], r, walls.width, s)
        if delta <= 0.0:
            walls.ft[i, s] = 0.0
            continue
        fn = normal_force(walls.k_n[i], walls.alpha[i], delta, v[i, 0] * nx + v[i, 1] * ny)
        fx = -fn * nx
        fy = -fn * ny
        if friction:
            tx = -ny
            ty = nx
            vt = v[i, 0] * tx + v[i, 1] * ty + p.omega[i] * r
            kt = KT_RATIO * 1.5 * walls.k_n[i] * math.sqrt(delta)
            fe, tot = _tangential(walls.ft[i, s], vt, kt, walls.alpha[i], walls.mu[i] * fn, dt_t)
            walls.ft[i, s] = fe
            fx += tot * tx
            fy += tot * ty
            tqi += r * tot
        fxi += fx
        fyi += fy
        load += math.sqrt(fx * fx + fy * fy)
    return fxi, fyi, tqi, load


@njit(cache=True, inline="always")
def _pair_contact(p, pl, k, i, j, friction, dt_t, moving):
    """The force (fx, fy) on i from j of pair k of the Verlet list and its tangential part
    tot (torque r tot on each disc); (0, 0, 0) when apart. Updates pl.ft[k] by dt_t (s).
    moving False: as if both were at rest (the held sums of frozen grains)."""
    x, v, w, rad = p.pos, p.vel, p.omega, p.radius
    dx = x[j, 0] - x[i, 0]
    dy = x[j, 1] - x[i, 1]
    rr = rad[i] + rad[j]
    d2 = dx * dx + dy * dy
    if d2 >= rr * rr:
        pl.ft[k] = 0.0
        return 0.0, 0.0, 0.0
    d = math.sqrt(d2)
    nx = dx / d
    ny = dy / d
    delta = rr - d
    vrx = v[i, 0] - v[j, 0] if moving else 0.0
    vry = v[i, 1] - v[j, 1] if moving else 0.0
    fn = normal_force(pl.k_n[k], pl.alpha[k], delta, vrx * nx + vry * ny)
    fx = -fn * nx
    fy = -fn * ny
    tot = 0.0
    if friction:
        tx = -ny
        ty = nx
        vt = vrx * tx + vry * ty + (w[i] * rad[i] + w[j] * rad[j] if moving else 0.0)
        kt = KT_RATIO * 1.5 * pl.k_n[k] * math.sqrt(delta)
        fe, tot = _tangential(pl.ft[k], vt, kt, pl.alpha[k], pl.mu[k] * fn, dt_t)
        pl.ft[k] = fe
        fx += tot * tx
        fy += tot * ty
    return fx, fy, tot


@njit(cache=True)
def _contacts(p, walls, pl, friction, dt_t, rows, nrows):
    """Wall and pair contact forces of the particles rows[:nrows] (sorted) into p.force /
    p.torque / p.load (assigned, not added). A frozen grain starts from its held sums; pairs
    of two frozen grains are skipped (a frozen grain not in rows keeps its held sums).
    (The pair loop spells out _pair_contact: through that inlined helper this pass ran
    2.7x slower.)"""
    x, v, w, f, tq, rad, load_, fr = p.pos, p.vel, p.omega, p.force, p.torque, p.radius, p.load, p.frozen
    width = walls.width
    # -- walls: left (n = -x), right (n = +x), floor (n = -y); t = (-n_y, n_x)
    # (this pass also resets force, torque and load: it assigns instead of adding)
    for q in range(nrows):
        i = rows[q]
        if fr[i]:
            f[i, 0] = p.held_force[i, 0]
            f[i, 1] = p.held_force[i, 1]
            tq[i] = p.held_torque[i]
            load_[i] = p.held_load[i]
            continue
        r = rad[i]
        if x[i, 0] > r and x[i, 0] + r < width and x[i, 1] > r:  # touches no wall (the usual case)
            f[i, 0] = 0.0
            f[i, 1] = 0.0
            tq[i] = 0.0
            load_[i] = 0.0
            if friction:
                walls.ft[i, 0] = 0.0
                walls.ft[i, 1] = 0.0
                walls.ft[i, 2] = 0.0
            continue
        f[i, 0], f[i, 1], tq[i], load_[i] = _wall_contact(p, walls, i, friction, dt_t)
    # -- pairs of the Verlet list
    start, nbr, kn, al, mu, ft = pl.start, pl.nbr, pl.k_n, pl.alpha, pl.mu, pl.ft
    for q in range(nrows):
        i = rows[q]
        xi0 = x[i, 0]
        xi1 = x[i, 1]
        ri = rad[i]
        fi = fr[i]
        fxi = 0.0
        fyi = 0.0
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if fi and fr[j]:
                continue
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
            fn = normal_force(kn[k], al[k], delta, vrx * nx + vry * ny)
            fx = -fn * nx
            fy = -fn * ny
            if friction:
                tx = -ny
                ty = nx
                vt = vrx * tx + vry * ty + w[i] * ri + w[j] * rad[j]
                kt = KT_RATIO * 1.5 * kn[k] * math.sqrt(delta)
                fe, tot = _tangential(ft[k], vt, kt, al[k], mu[k] * fn, dt_t)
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
            load_[i] += fm
            load_[j] += fm
        f[i, 0] += fxi
        f[i, 1] += fyi


@njit(cache=True)
def hold_frozen(p, walls, pl, friction):
    """The held sums of every frozen grain: its wall contacts and its contacts with other
    frozen grains, at rest (constant while both stay frozen), also set as its force, torque
    and load; the others' are zeroed. The full pass, O(n): the engine updates them with
    hold_changed, and the tests check the two agree."""
    fr, hf, ht, hl = p.frozen, p.held_force, p.held_torque, p.held_load
    n = fr.shape[0]
    for i in range(n):
        hf[i, 0] = 0.0
        hf[i, 1] = 0.0
        ht[i] = 0.0
        hl[i] = 0.0
        if fr[i]:
            hf[i, 0], hf[i, 1], ht[i], hl[i] = _wall_contact(p, walls, i, friction, 0.0)
    for i in range(n):
        if not fr[i]:
            continue
        for k in range(pl.start[i], pl.start[i + 1]):
            j = pl.nbr[k]
            if fr[j]:
                _hold_pair(p, pl, k, i, j, friction, 1.0, 1.0)
    for i in range(n):  # what a frozen grain outside the live rows reads (bed_loads)
        if fr[i]:
            p.force[i, 0] = hf[i, 0]
            p.force[i, 1] = hf[i, 1]
            p.torque[i] = ht[i]
            p.load[i] = hl[i]


@njit(cache=True)
def hold_changed(p, walls, pl, friction, live, changed):
    """hold_frozen for a change of the frozen set (changed[i]: i was frozen or woken just
    now), in O(changed pairs): a grain just frozen starts from its wall contacts, a pair
    whose two ends are frozen now but were not before joins both ends' held sums, one that
    was and is no longer leaves the end still frozen (live: the LiveSet of the new set, for
    its reverse index). Equal to hold_frozen up to the order of the sums."""
    fr, hf, ht, hl = p.frozen, p.held_force, p.held_torque, p.held_load
    start, nbr = pl.start, pl.nbr
    for c in range(fr.shape[0]):
        if changed[c] and fr[c]:
            hf[c, 0], hf[c, 1], ht[c], hl[c] = _wall_contact(p, walls, c, friction, 0.0)
    for c in range(fr.shape[0]):
        if not changed[c]:
            continue
        for k in range(start[c], start[c + 1]):
            _hold_delta(p, pl, k, c, nbr[k], friction, changed)
        for r in range(live.rev_start[c], live.rev_start[c + 1]):
            i = live.rev_i[r]
            if not changed[i]:  # else its own row holds the pair
                _hold_delta(p, pl, live.rev_k[r], i, c, friction, changed)
    for c in range(fr.shape[0]):
        if changed[c] and fr[c]:
            p.force[c, 0] = hf[c, 0]
            p.force[c, 1] = hf[c, 1]
            p.torque[c] = ht[c]
            p.load[c] = hl[c]


@njit(cache=True, inline="always")
def _hold_delta(p, pl, k, i, j, friction, changed):
    """Pair k = (i, j) after a change of the frozen set: in the held sums iff both ends are frozen."""
    fr = p.frozen
    now = fr[i] and fr[j]
    was = (fr[i] != changed[i]) and (fr[j] != changed[j])
    if now and not was:
        _hold_pair(p, pl, k, i, j, friction, 1.0, 1.0)
    elif was and not now:
        _hold_pair(p, pl, k, i, j, friction, -1.0 if fr[i] else 0.0, -1.0 if fr[j] else 0.0)


@njit(cache=True, inline="always")
def _hold_pair(p, pl, k, i, j, friction, si, sj):
    """Add pair k's force at rest to the held sums of i (times si) and j (times sj)."""
    fx, fy, tot = _pair_contact(p, pl, k, i, j, friction, 0.0, False)
    fm = math.sqrt(fx * fx + fy * fy)
    hf, ht, hl = p.held_force, p.held_torque, p.held_load
    hf[i, 0] += si * fx
    hf[i, 1] += si * fy
    ht[i] += si * p.radius[i] * tot
    hl[i] += si * fm
    hf[j, 0] -= sj * fx
    hf[j, 1] -= sj * fy
    ht[j] += sj * p.radius[j] * tot
    hl[j] += sj * fm


@njit(cache=True)
def _bonds(p, chain):
    """A flexible rod's anchor bonds and rotary springs between beads i and i + 1, added."""
    x, v, th, w, f, tq = p.pos, p.vel, p.angle, p.omega, p.force, p.torque
    kb, cb, kr, cr, ra = chain.k_bond, chain.c_bond, chain.k_rot, chain.c_rot, chain.anchor
    for q in range(chain.bonds.shape[0]):
        i = chain.bonds[q]
        j = i + 1
        si, uiy = sincos(th[i])
        sj, ujy = sincos(th[j])
        uix = -si
        ujx = -sj
        # anchor of i towards the tail, of j towards the tip: x_i + ra u_i, x_j - ra u_j
        gx = x[i, 0] + ra * uix - x[j, 0] + ra * ujx
        gy = x[i, 1] + ra * uiy - x[j, 1] + ra * ujy
        gvx = v[i, 0] - w[i] * ra * uiy - v[j, 0] - w[j] * ra * ujy
        gvy = v[i, 1] + w[i] * ra * uix - v[j, 1] + w[j] * ra * ujx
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


@njit(cache=True)
def _sum_rigid(p, rigid):
    """A rigid rod: its beads' forces and torques summed about the centre of mass."""
    x, f, tq, load_ = p.pos, p.force, p.torque, p.load
    if rigid.first >= 0:
        rb = rigid.body
        fx = 0.0
        fy = 0.0
        t = 0.0
        load = 0.0
        for q in range(rigid.offsets.shape[0]):
            i = rigid.first + q
            rx = x[i, 0] - rb[RB_X]
            ry = x[i, 1] - rb[RB_Y]
            fx += f[i, 0]
            fy += f[i, 1]
            t += rx * f[i, 1] - ry * f[i, 0] + tq[i]
            load += load_[i]
        rb[RB_FX] = fx
        rb[RB_FY] = fy
        rb[RB_TORQUE] = t
        rb[RB_GLASS_FMAX] = rb[RB_GLASS_CONST] + rb[RB_GLASS_PER_LOAD] * load


@njit(cache=True, inline="always")
def kicked(vx, vy, fx, fy, inv_m, dh, ph, fmax, g):
    """Half kick of one particle from velocity (vx, vy) m/s under force (fx, fy) N: the
    exact damped update (dh = exp(-k h), ph = the kick factor), then the glass's Coulomb
    projection for its limit fmax (N); returns (vx', vy', sx, sy), (sx, sy) the projection's
    velocity change. Scalars in and out: an inlined helper that takes the state's arrays pays
    a reference count per array per call, more than this arithmetic (docs/performance.md)."""
    vx = vx * dh + fx * inv_m * ph
    vy = vy * dh + (fy * inv_m - g) * ph
    if fmax > 0.0:
        ux, uy = coulomb(vx, vy, fmax * inv_m * ph)
        return ux, uy, ux - vx, uy - vy
    return vx, vy, 0.0, 0.0


@njit(cache=True, inline="always")
def drifted(x0, x1, vx, vy, w, th, tq, inv_i, xb0, xb1, dt, h):
    """The drift of one particle over dt (s) after its first half kick, and the half kick of its
    spin w by its torque tq (inverse inertia inv_i; none when 0) over h; returns (x0', x1', w',
    th', its squared move since the neighbour list's build at (xb0, xb1), m^2). Scalars: see kicked."""
    x0 += vx * dt
    x1 += vy * dt
    if inv_i != 0.0:
        w += tq * inv_i * h
        th += w * dt
    ddx = x0 - xb0
    ddy = x1 - xb1
    return x0, x1, w, th, ddx * ddx + ddy * ddy


@njit(cache=True, inline="always")
def _kick_rigid(p, rigid, g, static):
    """The rigid rod's half kick; its static glass impulse goes to static's last row if it has rows.
    The glass: at the centre (F_max; the torque limit F_max x the lever), or per bead (rod_coulomb)."""
    rb = rigid.body
    vx = rb[RB_VX] * rb[RB_DECAY_V] + rb[RB_FX] * rb[RB_INV_MASS] * rb[RB_KICK_V]
    vy = rb[RB_VY] * rb[RB_DECAY_V] + (rb[RB_FY] * rb[RB_INV_MASS] - g) * rb[RB_KICK_V]
    w = rb[RB_OMEGA] * rb[RB_DECAY_W] + rb[RB_TORQUE] * rb[RB_INV_INERTIA] * rb[RB_KICK_W]
    if rb[RB_GLASS_FMAX] > 0.0:
        if rb[RB_PER_BEAD] != 0.0:
            ux, uy, uw = rod_coulomb(
                vx,
                vy,
                w,
                rb[RB_ANGLE],
                rigid.offsets,
                p.glass_const,
                p.glass_per_load,
                p.load,
                rigid.first,
                rb[RB_INV_MASS],
                rb[RB_INV_INERTIA],
                rb[RB_KICK_V],
            )
        else:
            ux, uy = coulomb(vx, vy, rb[RB_GLASS_FMAX] * rb[RB_INV_MASS] * rb[RB_KICK_V])
            uw, _ = coulomb(w, 0.0, rb[RB_GLASS_FMAX] * rb[RB_LEVER] * rb[RB_INV_INERTIA] * rb[RB_KICK_W])
        q = static.shape[0] - 1
        if q >= 0:
            static[q, 0] += (ux - vx) / rb[RB_INV_MASS]
            static[q, 1] += (uy - vy) / rb[RB_INV_MASS]
            static[q, 2] += (uw - w) / rb[RB_INV_INERTIA]
        vx, vy, w = ux, uy, uw
    rb[RB_VX] = vx
    rb[RB_VY] = vy
    rb[RB_OMEGA] = w


@njit(cache=True)
def _kick(p, rigid, g, h, static, rows, nrows):
    """Half kick of the particles rows[:nrows] (sorted): the exact solution of dv/dt = g - k v
    + F/m over h with F constant, then static glass friction (coulomb), its intruder
    impulses into static (tally)."""
    w, tq, inv_I, moves = p.omega, p.torque, p.inv_inertia, p.moves
    v, f, inv_m, dh, ph, gc, gpl, load = (
        p.vel,
        p.force,
        p.inv_mass,
        p.decay,
        p.kick,
        p.glass_const,
        p.glass_per_load,
        p.load,
    )
    n = p.pos.shape[0]
    # the tallied beads in a loop of their own: the tally's writes in the bed's loop cost it 5x
    first = n - static.shape[0] + 1 if static.shape[0] > 0 else n
    for q in range(nrows):
        i = rows[q]
        if i >= first:
            break
        if moves[i]:
            v[i, 0], v[i, 1], _, _ = kicked(
                v[i, 0], v[i, 1], f[i, 0], f[i, 1], inv_m[i], dh[i], ph[i], gc[i] + gpl[i] * load[i], g
            )
            w[i] += tq[i] * inv_I[i] * h
    for i in range(first, n):
        if moves[i]:
            v[i, 0], v[i, 1], sx, sy = kicked(
                v[i, 0], v[i, 1], f[i, 0], f[i, 1], inv_m[i], dh[i], ph[i], gc[i] + gpl[i] * load[i], g
            )
            static[i - first, 0] += sx / inv_m[i]
            static[i - first, 1] += sy / inv_m[i]
            w[i] += tq[i] * inv_I[i] * h
    if rigid.first >= 0:
        _kick_rigid(p, rigid, g, static)


@njit(cache=True)
def place_rigid(p, rigid):
    """Bead positions and velocities of the rigid rod from its pose."""
    rb, x, v, w = rigid.body, p.pos, p.vel, p.omega
    s, c = sincos(rb[RB_ANGLE])
    for q in range(rigid.offsets.shape[0]):
        i = rigid.first + q
        rx = c * rigid.offsets[q, 0] - s * rigid.offsets[q, 1]
        ry = s * rigid.offsets[q, 0] + c * rigid.offsets[q, 1]
        x[i, 0] = rb[RB_X] + rx
        x[i, 1] = rb[RB_Y] + ry
        v[i, 0] = rb[RB_VX] - rb[RB_OMEGA] * ry
        v[i, 1] = rb[RB_VY] + rb[RB_OMEGA] * rx
        w[i] = rb[RB_OMEGA]


@njit(cache=True)
def _step(p, walls, pl, tables, rigid, chain, num, tally, rows, nrows):
    """One step of velocity Verlet over the particles rows[:nrows] (sorted; all but frozen
    grains without a live partner). Returns (PairList, rebuilt)."""
    dt, g = num.dt, num.g
    static = tally.static
    tallying = tally.contact.shape[0] > 0
    x, v, w, th, xb, inv_I, tq = p.pos, p.vel, p.omega, p.angle, p.pos_at_build, p.inv_inertia, p.torque
    f, inv_m, dh, ph, gc, gpl, load, moves = (
        p.force,
        p.inv_mass,
        p.decay,
        p.kick,
        p.glass_const,
        p.glass_per_load,
        p.load,
        p.moves,
    )
    h = 0.5 * dt
    n = x.shape[0]
    lim2 = 0.25 * num.skin * num.skin
    first = n - tally.contact.shape[0] if tallying else n
    # first half kick and drift, fused (one pass over the particles), on the arrays taken out
    # of p above (kicked takes scalars: see its docstring); the tallied beads in a loop of their
    # own, as in _kick, which also adds their static glass impulses to the tally
    dmax = 0.0
    for q in range(nrows):
        i = rows[q]
        if i >= first:
            break
        if moves[i]:
            v[i, 0], v[i, 1], _, _ = kicked(
                v[i, 0], v[i, 1], f[i, 0], f[i, 1], inv_m[i], dh[i], ph[i], gc[i] + gpl[i] * load[i], g
            )
            x[i, 0], x[i, 1], w[i], th[i], d2 = drifted(
                x[i, 0], x[i, 1], v[i, 0], v[i, 1], w[i], th[i], tq[i], inv_I[i], xb[i, 0], xb[i, 1], dt, h
            )
            if d2 > dmax or d2 != d2:
                dmax = d2
    for i in range(first, n):
        if moves[i]:
            v[i, 0], v[i, 1], sx, sy = kicked(
                v[i, 0], v[i, 1], f[i, 0], f[i, 1], inv_m[i], dh[i], ph[i], gc[i] + gpl[i] * load[i], g
            )
            static[i - first, 0] += sx / inv_m[i]
            static[i - first, 1] += sy / inv_m[i]
            x[i, 0], x[i, 1], w[i], th[i], d2 = drifted(
                x[i, 0], x[i, 1], v[i, 0], v[i, 1], w[i], th[i], tq[i], inv_I[i], xb[i, 0], xb[i, 1], dt, h
            )
            if d2 > dmax or d2 != d2:
                dmax = d2
    if rigid.first >= 0:
        rb = rigid.body
        _kick_rigid(p, rigid, g, static)
        rb[RB_X] += rb[RB_VX] * dt
        rb[RB_Y] += rb[RB_VY] * dt
        rb[RB_ANGLE] += rb[RB_OMEGA] * dt
        place_rigid(p, rigid)
        for i in range(rigid.first, rigid.first + rigid.offsets.shape[0]):
            ddx = x[i, 0] - xb[i, 0]
            ddy = x[i, 1] - xb[i, 1]
            d2 = ddx * ddx + ddy * ddy
            if d2 > dmax or d2 != d2:
                dmax = d2
    rebuilt = not dmax <= lim2  # also true for NaN: the list is rebuilt, the guard reports it
    if rebuilt:
        pl = rebuild_verlet_list(x, xb, p.radius, p.group, p.material, num.skin, tables, pl)
        for i in range(n):
            xb[i, 0] = x[i, 0]
            xb[i, 1] = x[i, 1]
    return pl, rebuilt


@njit(cache=True)
def _step_forces(p, walls, pl, rigid, chain, num, tally, rows, nrows):
    """The second half of a step: forces at the new positions, then the second half kick."""
    _forces_rows(p, walls, pl, rigid, chain, num.friction, num.dt, tally, rows, nrows)
    _kick(p, rigid, num.g, 0.5 * num.dt, tally.static, rows, nrows)


@njit(cache=True)
def run(nsteps, p, walls, pl, tables, rigid, chain, num, tally):
    """nsteps of velocity Verlet; returns the (possibly rebuilt) PairList and the number of
    rebuilds. tally (Tally): the intruder's impulses are added to it if it has rows."""
    rows = np.arange(p.pos.shape[0])
    n = rows.shape[0]
    rebuilds = 0
    for _ in range(nsteps):
        pl, rebuilt = _step(p, walls, pl, tables, rigid, chain, num, tally, rows, n)
        rebuilds += rebuilt
        _step_forces(p, walls, pl, rigid, chain, num, tally, rows, n)
    return pl, rebuilds


# -- freezing (freezing.py's rule; the engine's set_frozen sets moves False for frozen grains)
#: the particles a step visits while some are frozen: rows[:count[0]] (sorted) are every
#: particle not frozen, every frozen one with such a partner in the Verlet list, and the
#: ones just frozen with their partners (checked once); mark[i] says whether i is in rows. Pairs of the list
#: by their second particle: the rows i < j that hold j are rev_i[rev_start[j]:rev_start[j + 1]],
#: at pair index rev_k. woken: (n,) scratch of the grains that woke in a step.
LiveSet = namedtuple("LiveSet", "rows count mark rev_start rev_i rev_k woken")


@njit(cache=True)
def live_set(p, pl, extra):
    """The LiveSet of the frozen state p.frozen and the list pl; extra (n,) bool: frozen
    grains to visit anyway with their partners (just frozen: their held sums and their
    frozen partners' changed, so they are checked in the next step)."""
    n = p.pos.shape[0]
    start, nbr = pl.start, pl.nbr
    m = start[n]
    rev_start = np.zeros(n + 1, np.int64)
    for k in range(m):
        rev_start[nbr[k] + 1] += 1
    for j in range(n):
        rev_start[j + 1] += rev_start[j]
    fill = rev_start[:-1].copy()
    rev_i = np.empty(m, np.int64)
    rev_k = np.empty(m, np.int64)
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            rev_i[fill[j]] = i
            rev_k[fill[j]] = k
            fill[j] += 1
    mark = np.zeros(n, np.bool_)
    for i in range(n):
        if not p.frozen[i] or extra[i]:
            _mark_around(i, mark, start, nbr, rev_start, rev_i)
    rows = np.empty(n, np.int64)
    count = np.zeros(1, np.int64)
    for i in range(n):
        if mark[i]:
            rows[count[0]] = i
            count[0] += 1
    return LiveSet(rows, count, mark, rev_start, rev_i, rev_k, np.empty(n, np.int64))


@njit(cache=True, inline="always")
def _mark_around(i, mark, start, nbr, rev_start, rev_i):
    """Mark i and its partners in the list (both directions)."""
    mark[i] = True
    for k in range(start[i], start[i + 1]):
        mark[nbr[k]] = True
    for q in range(rev_start[i], rev_start[i + 1]):
        mark[rev_i[q]] = True


@njit(cache=True)
def _wake_loaded(p, live, g, h):
    """Wake the frozen grains of the live rows (v = 0, moves False) the glass no longer
    holds: those whose half kick (kicked) gives a nonzero velocity, i.e. |F + m g| >
    F_max. A woken grain keeps that half kick, the one the unfrozen grain would have had
    after this step's forces; they go to live.woken; returns how many. (A frozen grain not
    in the rows has only its held sums, checked when it was frozen or last unloaded.)"""
    woken = 0
    frozen, v, f = p.frozen, p.vel, p.force
    inv_m, dh, ph, gc, gpl, load = p.inv_mass, p.decay, p.kick, p.glass_const, p.glass_per_load, p.load
    for q in range(live.count[0]):
        i = live.rows[q]
        if frozen[i]:
            v[i, 0], v[i, 1], _, _ = kicked(
                v[i, 0], v[i, 1], f[i, 0], f[i, 1], inv_m[i], dh[i], ph[i], gc[i] + gpl[i] * load[i], g
            )
            if v[i, 0] != 0.0 or v[i, 1] != 0.0:
                frozen[i] = False
                p.moves[i] = True
                p.omega[i] += p.torque[i] * p.inv_inertia[i] * h
                live.woken[woken] = i
                woken += 1
    return woken


@njit(cache=True)
def _unhold(p, pl, friction, live, woken):
    """The grains live.woken[:woken] woke this step: each pair of one with a frozen grain is
    live again, so it leaves the frozen grain's held sums (computed where the grains still
    are), and the woken grain's partners join the live rows (kept sorted)."""
    fr = p.frozen
    start, nbr = pl.start, pl.nbr
    for q in range(woken):
        w = live.woken[q]
        for k in range(start[w], start[w + 1]):
            j = nbr[k]
            if fr[j]:
                _hold_pair(p, pl, k, w, j, friction, 0.0, -1.0)
        for r in range(live.rev_start[w], live.rev_start[w + 1]):
            i = live.rev_i[r]
            if fr[i]:
                _hold_pair(p, pl, live.rev_k[r], i, w, friction, -1.0, 0.0)
    grew = False
    mark, rows, count = live.mark, live.rows, live.count
    for q in range(woken):
        w = live.woken[q]
        for k in range(start[w], start[w + 1]):
            j = nbr[k]
            if not mark[j]:
                mark[j] = True
                rows[count[0]] = j
                count[0] += 1
                grew = True
        for r in range(live.rev_start[w], live.rev_start[w + 1]):
            i = live.rev_i[r]
            if not mark[i]:
                mark[i] = True
                rows[count[0]] = i
                count[0] += 1
                grew = True
    if grew:
        rows[: count[0]].sort()


@njit(cache=True)
def run_frozen(nsteps, p, walls, pl, tables, rigid, chain, num, tally, live):
    """run() with frozen bed grains (p.frozen, moves False, at rest): only the live rows
    (LiveSet) are visited, the frozen grains' constant contacts taken from the held sums
    (hold_frozen), the live ones computed (so F and L are complete); after every step the
    loaded ones wake (_wake_loaded) and leave their frozen neighbours' held sums (_unhold).
    Returns (PairList, LiveSet, rebuilds, woken)."""
    rebuilds = 0
    woken = 0
    h = 0.5 * num.dt
    none = np.zeros(p.pos.shape[0], np.bool_)
    for _ in range(nsteps):
        pl, rebuilt = _step(p, walls, pl, tables, rigid, chain, num, tally, live.rows, live.count[0])
        if rebuilt:  # new partners: the live rows again (a frozen grain may have gained a live one)
            rebuilds += 1
            live = live_set(p, pl, none)
        _step_forces(p, walls, pl, rigid, chain, num, tally, live.rows, live.count[0])
        k = _wake_loaded(p, live, num.g, h)
        if k:
            _unhold(p, pl, num.friction, live, k)
            woken += k
    return pl, live, rebuilds, woken

"""The reference engine's energy ledger (numba): the kernel's steps, one at a time, booked.

``run_booked`` advances the kernel by ``run(1, ...)`` per step and books, from the
state before and after (nothing in the kernel changes; without the ledger this
module is never called), per step of dt:
  * the glass: each half kick v_b -> v_a is recomputed with the kernel's own
    factors, v_t = v_b D + (g + F/m) h phi then the Coulomb projection v_t -> v_a;
    viscous loss = -m dv_visc . (v_b + v_t) / 2 with dv_visc = v_b (D - 1) +
    (g + F/m) h (phi - 1) (the exact share of the kick's kinetic-energy change),
    static loss = m (|v_t|^2 - |v_a|^2) / 2 (exact: the projection only shortens v);
    a rigid rod likewise for V and omega. Bed grains and intruder apart.
  * the contacts: with the force F^(n+1) the kernel computed at x^(n+1) and the
    half-step velocity, and v^(n+1) the velocity about which that force's two half
    kicks are centred (second order in dt): normal dashpot loss f_d v_n dt,
    f_d = F_n - k_n delta^1.5 (the dashpot and the clamp, contact.normal_force);
    tangential: the energy the particles give the tangential forces, -F_t v_t dt,
    of which the springs keep F_s^2 / (2 k_t) (``stored``); bonds of a flexible
    rod: c_b gv_h . gv dt (gv_h the kernel's gap velocity, gv the anchors' true
    relative velocity: the kernel's _bonds has +w_j r u_jx in gv_y where the anchor's
    velocity has -: docs/energy.md) and c_r dw_h dw dt.
``stored`` gives the elastic energy at an instant: (2/5) k_n delta^2.5 per contact,
F_s^2 / (2 k_t) per tangential spring, k_b |gap|^2 / 2 per bond, k_r dtheta^2 / 2 per
rotary spring. Limits: a k_t that changes with the overlap at a fixed spring force
changes F_s^2 / (2 k_t) without work (the incremental tangential model is not
conservative): that, and velocity Verlet's own energy error, is the ledger's residual.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..physics.contact import normal_force
from .portable_math import sincos
from .reference_kernel import (
    KT_RATIO,
    RB_ANGLE,
    RB_DECAY_V,
    RB_DECAY_W,
    RB_FX,
    RB_FY,
    RB_GLASS_FMAX,
    RB_INV_INERTIA,
    RB_INV_MASS,
    RB_KICK_V,
    RB_KICK_W,
    RB_LEVER,
    RB_OMEGA,
    RB_PER_BEAD,
    RB_TORQUE,
    RB_VX,
    RB_VY,
    RB_X,
    RB_Y,
    coulomb,
    rod_coulomb,
    run,
    wall_overlap,
)

#: the book's slots, J: glass viscous (bed, intruder), glass static (bed, intruder), normal
#: dashpots, energy given to tangential forces, bond and rotary dashpots
(VISC_BED, VISC_INTR, STATIC_BED, STATIC_INTR, NORMAL, TANGENTIAL, BONDS) = range(7)
BOOK_SIZE = 7


@njit(cache=True, inline="always")
def _half_kick(vx, vy, fx, fy, im, g, d, hp, h, fmax):
    """(v_a x, v_a y, viscous loss * 2 / m, static loss * 2 / m) of one half kick from v_b = (vx, vy)."""
    tx = vx * d + fx * im * hp
    ty = vy * d + (fy * im - g) * hp
    dvx = tx - (vx + fx * im * h)
    dvy = ty - (vy + (fy * im - g) * h)
    visc = -(dvx * (vx + tx) + dvy * (vy + ty))
    ax, ay = tx, ty
    if fmax > 0.0:
        ax, ay = coulomb(tx, ty, fmax * im * hp)
    return ax, ay, visc, (tx * tx + ty * ty) - (ax * ax + ay * ay)


@njit(cache=True)
def run_booked(nsteps, p, walls, pl, tables, rigid, chain, num, tally, book, nb, save):
    """run() step by step, booking into book (BOOK_SIZE,) J; nb: bed grains (the first nb
    particles); save: scratch (n, 8) floats. Returns (PairList, rebuilds)."""
    dt, g = num.dt, num.g
    h = 0.5 * dt
    n = p.pos.shape[0]
    rebuilds = 0
    rb = rigid.body
    rb0 = rb.copy()
    limit0 = np.zeros(n)  # every particle's F_max before the step (save[:, 4], contiguous)
    zero = np.zeros(n)
    for _ in range(nsteps):
        for i in range(n):
            save[i, 0] = p.vel[i, 0]
            save[i, 1] = p.vel[i, 1]
            save[i, 2] = p.force[i, 0]
            save[i, 3] = p.force[i, 1]
            save[i, 4] = p.glass_const[i] + p.glass_per_load[i] * p.load[i]
            limit0[i] = save[i, 4]
            save[i, 5] = p.omega[i]
            save[i, 6] = p.torque[i]
        rb0[:] = rb
        pl, r = run(1, p, walls, pl, tables, rigid, chain, num, tally)
        rebuilds += r
        # the glass, from the two half kicks; save[:, 0:2] becomes v_h, save[:, 5] omega_h
        for i in range(n):
            if not p.moves[i]:
                continue
            m = 1.0 / p.inv_mass[i]
            ax, ay, v1, s1 = _half_kick(
                save[i, 0], save[i, 1], save[i, 2], save[i, 3], p.inv_mass[i], g, p.decay[i], p.kick[i], h, save[i, 4]
            )
            fmax = p.glass_const[i] + p.glass_per_load[i] * p.load[i]
            _, _, v2, s2 = _half_kick(
                ax, ay, p.force[i, 0], p.force[i, 1], p.inv_mass[i], g, p.decay[i], p.kick[i], h, fmax
            )
            q = 0 if i < nb else 1
            book[VISC_BED + q] += 0.5 * m * (v1 + v2)
            book[STATIC_BED + q] += 0.5 * m * (s1 + s2)
            save[i, 0] = ax
            save[i, 1] = ay
            save[i, 5] = save[i, 5] + save[i, 6] * p.inv_inertia[i] * h
        if rigid.first >= 0:
            _book_rigid(rb0, rb, g, h, book, rigid, p, limit0, zero)
            # the rod's beads: v_h and omega_h as the kernel placed them (after the first kick)
            for q in range(rigid.offsets.shape[0]):
                i = rigid.first + q
                save[i, 0] = p.vel[i, 0]
                save[i, 1] = p.vel[i, 1]
                save[i, 5] = p.omega[i]
        _book_contacts(p, walls, pl, chain, rigid, num.friction, save, dt, book)
    return pl, rebuilds


@njit(cache=True, inline="always")
def _rigid_kick(vx, vy, w, fx, fy, tq, rb, g, h, fmax, rigid, gc, gpl, load):
    """One half kick of the rod as the kernel's _kick_rigid; per bead (RB_PER_BEAD) its beads'
    limits gc + gpl load (rod_coulomb's arrays, at the kick's time)."""
    im, ii = rb[RB_INV_MASS], rb[RB_INV_INERTIA]
    per_bead = rb[RB_PER_BEAD] != 0.0
    ax, ay, visc, stat = _half_kick(vx, vy, fx, fy, im, g, rb[RB_DECAY_V], rb[RB_KICK_V], h, 0.0 if per_bead else fmax)
    tw = w * rb[RB_DECAY_W] + tq * ii * rb[RB_KICK_W]
    dw = tw - (w + tq * ii * h)
    aw = tw
    if fmax > 0.0:
        if per_bead:  # the KE the projection removes: its static loss (it only removes)
            tx, ty = ax, ay
            ax, ay, aw = rod_coulomb(
                tx, ty, tw, rb[RB_ANGLE], rigid.offsets, gc, gpl, load, rigid.first, im, ii, rb[RB_KICK_V]
            )
            stat = (tx * tx + ty * ty) - (ax * ax + ay * ay)
        else:
            aw, _ = coulomb(tw, 0.0, fmax * rb[RB_LEVER] * ii * rb[RB_KICK_W])
    return ax, ay, aw, 0.5 / im * visc - 0.5 / ii * dw * (w + tw), 0.5 / im * stat + 0.5 / ii * (tw * tw - aw * aw)


@njit(cache=True)
def _book_rigid(rb0, rb, g, h, book, rigid, p, limit0, zero):
    """The rigid rod's two half kicks: rb0 before the step, rb after; limit0 (n,): every
    particle's F_max before the step (its beads': the per-bead limits), zero (n,) zeros."""
    ax, ay, aw, visc1, stat1 = _rigid_kick(
        rb0[RB_VX],
        rb0[RB_VY],
        rb0[RB_OMEGA],
        rb0[RB_FX],
        rb0[RB_FY],
        rb0[RB_TORQUE],
        rb0,
        g,
        h,
        rb0[RB_GLASS_FMAX],
        rigid,
        limit0,
        zero,
        zero,
    )
    _, _, _, visc2, stat2 = _rigid_kick(
        ax,
        ay,
        aw,
        rb[RB_FX],
        rb[RB_FY],
        rb[RB_TORQUE],
        rb,
        g,
        h,
        rb[RB_GLASS_FMAX],
        rigid,
        p.glass_const,
        p.glass_per_load,
        p.load,
    )
    book[VISC_INTR] += visc1 + visc2
    book[STATIC_INTR] += stat1 + stat2


@njit(cache=True, inline="always")
def _end_velocity(p, rigid, i):
    """(vx, vy, omega) of particle i at the end of the step (a rigid rod's bead from its body)."""
    if p.moves[i] or rigid.first < 0:
        return p.vel[i, 0], p.vel[i, 1], p.omega[i]
    rb = rigid.body
    rx = p.pos[i, 0] - rb[RB_X]
    ry = p.pos[i, 1] - rb[RB_Y]
    return rb[RB_VX] - rb[RB_OMEGA] * ry, rb[RB_VY] + rb[RB_OMEGA] * rx, rb[RB_OMEGA]


@njit(cache=True, inline="always")
def _tangential_force(fe, vt_h, gam, lim):
    """The kernel's total tangential force from its updated spring force fe (_tangential):
    a spring at its cap slides (no dashpot), else spring + dashpot, capped."""
    if abs(fe) >= lim:
        return fe
    tot = fe - gam * vt_h
    if abs(tot) > lim:
        tot = math.copysign(lim, tot)
    return tot


@njit(cache=True)
def _touching(x, rad, width, pl):
    """The contacts that overlap, in the kernel's order (forces()): each disc's walls 0, 1, 2
    (wall_overlap), then the pairs of the Verlet list. Returns (ids (c, 3) int64: (i, -1, s)
    for disc i on wall s, (i, j, k) for pair k of the list; geo (c, 3): the overlap delta, m,
    and the unit normal (nx, ny) from i toward the wall or j)."""
    n = x.shape[0]
    start, nbr = pl.start, pl.nbr
    ids = np.empty((3 * n + start[n], 3), np.int64)
    geo = np.empty((3 * n + start[n], 3))
    c = 0
    for i in range(n):
        r = rad[i]
        if x[i, 0] > r and x[i, 0] + r < width and x[i, 1] > r:  # clear of every wall (the usual case)
            continue
        for s in range(3):
            delta, nx, ny = wall_overlap(x[i], r, width, s)
            if delta <= 0.0:
                continue
            ids[c, 0], ids[c, 1], ids[c, 2] = i, -1, s
            geo[c, 0], geo[c, 1], geo[c, 2] = delta, nx, ny
            c += 1
    for i in range(n):
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            dx = x[j, 0] - x[i, 0]
            dy = x[j, 1] - x[i, 1]
            rr = rad[i] + rad[j]
            d2 = dx * dx + dy * dy
            if d2 >= rr * rr:
                continue
            d = math.sqrt(d2)
            ids[c, 0], ids[c, 1], ids[c, 2] = i, j, k
            geo[c, 0], geo[c, 1], geo[c, 2] = rr - d, dx / d, dy / d
            c += 1
    return ids[:c], geo[:c]


@njit(cache=True)
def _book_contacts(p, walls, pl, chain, rigid, friction, save, dt, book):
    rad = p.radius
    ids, geo = _touching(p.pos, rad, walls.width, pl)
    dn = 0.0
    dtan = 0.0
    for c in range(ids.shape[0]):
        i, j, q = ids[c, 0], ids[c, 1], ids[c, 2]
        delta, nx, ny = geo[c, 0], geo[c, 1], geo[c, 2]
        vix, viy, wi = _end_velocity(p, rigid, i)
        # (hx, hy): the relative velocity at the half step, (ex, ey) at the end; vt_h, vt_e tangential
        if j < 0:  # wall q, at rest
            kn, al, mu, ft = walls.k_n[i], walls.alpha[i], walls.mu[i], walls.ft[i, q]
            hx, hy, ex, ey = save[i, 0], save[i, 1], vix, viy
            vt_h = -hx * ny + hy * nx + save[i, 5] * rad[i]
            vt_e = -ex * ny + ey * nx + wi * rad[i]
        else:
            kn, al, mu, ft = pl.k_n[q], pl.alpha[q], pl.mu[q], pl.ft[q]
            vjx, vjy, wj = _end_velocity(p, rigid, j)
            hx, hy, ex, ey = save[i, 0] - save[j, 0], save[i, 1] - save[j, 1], vix - vjx, viy - vjy
            vt_h = -hx * ny + hy * nx + save[i, 5] * rad[i] + save[j, 5] * rad[j]
            vt_e = -ex * ny + ey * nx + wi * rad[i] + wj * rad[j]
        fn = normal_force(kn, al, delta, hx * nx + hy * ny)
        dn += (fn - kn * delta * math.sqrt(delta)) * (ex * nx + ey * ny) * dt
        if friction:
            dtan -= _tangential_force(ft, vt_h, al, mu * fn) * vt_e * dt
    book[NORMAL] += dn
    book[TANGENTIAL] += dtan
    # flexible rod: the bonds' and rotary springs' dashpots
    cb, cr, ra = chain.c_bond, chain.c_rot, chain.anchor
    db = 0.0
    th = p.angle
    for q in range(chain.bonds.shape[0]):
        i = chain.bonds[q]
        j = i + 1
        si, uiy = sincos(th[i])
        sj, ujy = sincos(th[j])
        uix, ujx = -si, -sj
        # the dashpot force the kernel applied (its gap velocity at the half step, as in _bonds)
        # against the relative velocity of the two anchors at the end of the step
        ghx = save[i, 0] - save[i, 5] * ra * uiy - save[j, 0] - save[j, 5] * ra * ujy
        ghy = save[i, 1] + save[i, 5] * ra * uix - save[j, 1] + save[j, 5] * ra * ujx
        g1x = p.vel[i, 0] - p.omega[i] * ra * uiy - p.vel[j, 0] - p.omega[j] * ra * ujy
        g1y = p.vel[i, 1] + p.omega[i] * ra * uix - p.vel[j, 1] + p.omega[j] * ra * ujx
        db += (cb * (ghx * g1x + ghy * g1y) + cr * (save[j, 5] - save[i, 5]) * (p.omega[j] - p.omega[i])) * dt
    book[BONDS] += db


@njit(cache=True)
def stored(p, walls, pl, chain, friction):
    """Elastic energy at this instant, J: (Hertz contacts, tangential springs, bonds and rotary springs)."""
    x = p.pos
    ids, geo = _touching(x, p.radius, walls.width, pl)
    u = 0.0
    ut = 0.0
    for c in range(ids.shape[0]):
        i, j, q = ids[c, 0], ids[c, 1], ids[c, 2]
        delta = geo[c, 0]
        kn, ft = (walls.k_n[i], walls.ft[i, q]) if j < 0 else (pl.k_n[q], pl.ft[q])
        u += 0.4 * kn * delta * delta * math.sqrt(delta)
        if friction:
            kt = KT_RATIO * 1.5 * kn * math.sqrt(delta)
            ut += ft**2 / (2.0 * kt)
    ub = 0.0
    th = p.angle
    ra = chain.anchor
    for q in range(chain.bonds.shape[0]):
        i = chain.bonds[q]
        j = i + 1
        si, ci = sincos(th[i])
        sj, cj = sincos(th[j])
        gx = x[i, 0] - ra * si - x[j, 0] - ra * sj
        gy = x[i, 1] + ra * ci - x[j, 1] + ra * cj
        ub += 0.5 * chain.k_bond * (gx * gx + gy * gy) + 0.5 * chain.k_rot * (th[j] - th[i]) ** 2
    return u, ut, ub


def spin(inv_inertia: np.ndarray, omega: np.ndarray, moves: np.ndarray) -> np.ndarray:
    """Rotational kinetic energy I w^2 / 2 of each particle that rotates on its own, J."""
    on = moves & (inv_inertia > 0)
    out = np.zeros(len(omega))
    out[on] = 0.5 * omega[on] ** 2 / inv_inertia[on]
    return out

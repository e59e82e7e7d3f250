"""The pymunk engine's per-step bookkeeping around Chipmunk's step, compiled (numba).

- body_index: Chipmunk's body ids (pointer-sized handles) to our body indices, by a hash table;
- contact_loads: which bodies touch, and each body's sum of |contact impulse| (N s) over its
  arbiters, added in ascending order of |J|: the same arbiters give the same bits whatever
  order Chipmunk lists them in (it follows memory addresses), the sum that sorting the
  arbiters by (body, |J|) and adding them in turn gives;
- rod_bead_loads: a rigid rod's contact load per bead (its arbiters' contact points to the nearest
  bead), the same order-free sum as contact_loads;
- set_limits: each glass joint's maxForce, skipping the joints not in the space;
- isotropic_pivots: a per-bead rod's glass pivots' step size made isotropic (Coulomb's direction);
- damping_forces: every body's velocity read and its glass-wall damping force and torque written.
set_limits, isotropic_pivots and damping_forces read and write Chipmunk's structs in place (cffi does not know their layout:
the field positions below). Chipmunk's setters also wake the bodies (cpBodyActivate), which only
its sleeping reads: sleeping is off (pymunk's default, make_space).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .neighbours import insertion_sort

#: positions of fields in Chipmunk's structs, in doubles from the struct's start (64-bit builds;
#: chipmunk.check_layout verifies them against pymunk's getters and setters)
BODY_V, BODY_F, BODY_W, BODY_T = 10, 12, 15, 16  # cpBody: v (x, y), f (x, y), w, t
CONSTRAINT_MAX_FORCE = 6  # cpConstraint: maxForce
PIVOT_ANCHOR_A, PIVOT_R2, PIVOT_K = 13, 19, 21  # cpPivotJoint: anchorA, r2 (x, y), k (a, b, c, d)


@intrinsic
def _doubles(typingctx, addr):
    """The address addr (uint64) as a float64 pointer."""
    sig = types.CPointer(types.float64)(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.DoubleType().as_pointer())

    return sig, codegen


_GOLD = np.uint64(11400714819323198485)  # 2^64 / golden ratio: Fibonacci hashing


@njit(cache=True)
def _slot(x, shift):
    return ((x >> np.uint64(4)) * _GOLD) >> shift  # handles are 16-byte aligned addresses


def id_table(ids: np.ndarray) -> tuple:
    """(keys, vals, shift): an open-addressing table of body ids (non-zero uint64) to their
    index in ids, at most 1/4 full, for body_index."""
    bits = max(4, int(len(ids)).bit_length() + 2)
    keys, vals = np.zeros(1 << bits, np.uint64), np.full(1 << bits, -1, np.int64)
    shift = np.uint64(64 - bits)
    _fill(np.ascontiguousarray(ids, np.uint64), keys, vals, shift)
    return keys, vals, shift


@njit(cache=True)
def _fill(ids, keys, vals, shift):
    mask = np.uint64(len(keys) - 1)
    for j in range(len(ids)):
        s = _slot(ids[j], shift)
        while keys[s] != 0:
            s = (s + np.uint64(1)) & mask
        keys[s] = ids[j]
        vals[s] = j


@njit(cache=True)
def body_index(keys, vals, shift, ids, out):
    """out[a] = the index of body id ids[a] in id_table's ids, -1 if not there."""
    mask = np.uint64(len(keys) - 1)
    for a in range(len(ids)):
        x = ids[a]
        s = _slot(x, shift)
        while keys[s] != x and keys[s] != 0:
            s = (s + np.uint64(1)) & mask
        out[a] = vals[s]


@njit(cache=True)
def contact_loads(who, rec, n, impulses, touching, load):
    """touching[i]: body i is in an arbiter; load[i] (if impulses): sum over its arbiters of
    hypot(rec[a, 0], rec[a, 1]) (the total impulse), in ascending order. who (2m,): our body of
    arbiter a's A (2a) and B (2a + 1), -1 if not ours."""
    start = np.zeros(n + 1, np.int64)
    for a in range(len(who)):
        i = who[a]
        if i >= 0:
            touching[i] = True
            start[i + 1] += 1
    if not impulses:
        return
    for i in range(n):
        start[i + 1] += start[i]
    fill = start[:n].copy()
    mag = np.empty(start[n])
    for r in range(len(who) // 2):
        i, k = who[2 * r], who[2 * r + 1]
        if i >= 0 or k >= 0:
            m = math.hypot(rec[r, 0], rec[r, 1])  # each arbiter loads both its bodies
            if i >= 0:
                mag[fill[i]] = m
                fill[i] += 1
            if k >= 0:
                mag[fill[k]] = m
                fill[k] += 1
    for i in range(n):
        lo, hi = start[i], start[i + 1]
        insertion_sort(mag, lo, hi)  # a body has a handful of contacts
        s = 0.0
        for k in range(lo, hi):
            s += mag[k]
        load[i] = s


@njit(cache=True)
def rod_bead_loads(who, rec, rod, x, y, angle, offsets, load):
    """load[q] = the sum of hypot(rec[a, 0], rec[a, 1]) (total impulse, N s) over the arbiters a of
    body rod whose contact point on the rod (rec[a, 2:4] if it is a's body A, rec[a, 4:6] if B; the
    body at (x, y) m, angle rad) is nearest bead q (offsets (k, 2) m, body frame), in ascending
    order (contact_loads: the same arbiters give the same bits in any order). who: as contact_loads'.
    Chipmunk's arbiters name bodies, not shapes: the point tells the bead."""
    k = offsets.shape[0]
    m = len(who) // 2
    c = math.cos(angle)
    s = math.sin(angle)
    bead = np.empty(m, np.int64)
    mag = np.empty(m)
    count = np.zeros(k + 1, np.int64)
    n = 0
    for r in range(m):
        if who[2 * r] == rod:
            px, py = rec[r, 2], rec[r, 3]
        elif who[2 * r + 1] == rod:
            px, py = rec[r, 4], rec[r, 5]
        else:
            continue
        dx = px - x
        dy = py - y
        bx = c * dx + s * dy  # the point in the body frame
        by = -s * dx + c * dy
        best, q_best = math.inf, 0
        for q in range(k):
            ex = bx - offsets[q, 0]
            ey = by - offsets[q, 1]
            e2 = ex * ex + ey * ey
            if e2 < best:
                best, q_best = e2, q
        bead[n] = q_best
        mag[n] = math.hypot(rec[r, 0], rec[r, 1])
        count[q_best + 1] += 1
        n += 1
    for q in range(k):
        count[q + 1] += count[q]
    fill = count[:k].copy()
    ordered = np.empty(n)
    for a in range(n):
        ordered[fill[bead[a]]] = mag[a]
        fill[bead[a]] += 1
    for q in range(k):
        lo, hi = count[q], count[q + 1]
        for a in range(lo + 1, hi):  # insertion sort: a bead has a handful of contacts
            v = ordered[a]
            b = a - 1
            while b >= lo and ordered[b] > v:
                ordered[b + 1] = ordered[b]
                b -= 1
            ordered[b + 1] = v
        total = 0.0
        for a in range(lo, hi):
            total += ordered[a]
        load[q] = total


@njit(cache=True)
def set_limits(ptrs, live, limits, gear_slot, gear_ptrs, arm, bead_ptrs, bead_limits):
    """maxForce of the constraints at ptrs (uint64 addresses) = limits where live, of those at
    gear_ptrs = limits[s] arm[s] (s = gear_slot[g]) where live[s], and of those at bead_ptrs (a
    rigid rod's per-bead pivots, glass.rigid_friction "per_bead") = bead_limits."""
    for k in range(len(ptrs)):
        if live[k]:
            _doubles(ptrs[k])[CONSTRAINT_MAX_FORCE] = limits[k]
    for g in range(len(gear_ptrs)):
        s = gear_slot[g]
        if live[s]:
            _doubles(gear_ptrs[g])[CONSTRAINT_MAX_FORCE] = limits[s] * arm[s]
    for q in range(len(bead_ptrs)):
        _doubles(bead_ptrs[q])[CONSTRAINT_MAX_FORCE] = bead_limits[q]


@njit(cache=True)
def isotropic_pivots(ptrs, inv_mass, inv_moment):
    """For the PivotJoints at ptrs (a rigid rod's per-bead glass pivots, body B the rod of inverse
    mass inv_mass 1/kg and moment inv_moment 1/(kg m^2), body A static): k = c 1, c = 1 / (inv_mass +
    inv_moment |r2|^2), written after Chipmunk's preStep (which sets k to the inverse of the point's
    mobility K = inv_mass 1 + inv_moment (z x r2)(z x r2)^T) and before its iterations.

    Chipmunk's pivot iterates jAcc <- clamp(jAcc - k u, maxForce dt), u the rod's velocity at the
    anchor. With k = K^-1 a sliding bead's fixed point is jAcc along -K^-1 u, tilted from -u towards
    the rod's axis (its stiff direction); with k = c 1 it is along -u (Coulomb's isotropic friction)
    and the one that sticks has u = 0, as before; c is the inverse of K's largest eigenvalue, so each
    update lowers the energy (a projected gradient step). reference_kernel.rod_coulomb is the same."""
    for q in range(len(ptrs)):
        p = _doubles(ptrs[q])
        rx = p[PIVOT_R2]
        ry = p[PIVOT_R2 + 1]
        c = 1.0 / (inv_mass + inv_moment * (rx * rx + ry * ry))
        p[PIVOT_K] = c
        p[PIVOT_K + 1] = 0.0
        p[PIVOT_K + 2] = 0.0
        p[PIVOT_K + 3] = c


@njit(cache=True)
def damping_forces(bodies, inertia, gterm, lose, touching, still, v, f):
    """For the bodies at addresses bodies (uint64): v[j] = their (vx, vy, w), then
    f[j] = inertia[j] (gterm[j] [not touching[j]] - v[j] lose[j]) (0 if still[j]) per record
    (vx, vy, w) -> (fx, fy, torque), written as the bodies' force and torque."""
    for j in range(len(bodies)):
        p = _doubles(bodies[j])
        v[j, 0], v[j, 1], v[j, 2] = p[BODY_V], p[BODY_V + 1], p[BODY_W]
        t = 0.0 if touching[j] else 1.0
        for c in range(3):
            f[j, c] = 0.0 if still[j] else inertia[j, c] * (gterm[j, c] * t - v[j, c] * lose[j, c])
        p[BODY_F], p[BODY_F + 1], p[BODY_T] = f[j, 0], f[j, 1], f[j, 2]

"""The pymunk engine's per-step bookkeeping around Chipmunk's step, compiled (numba).

- body_index: Chipmunk's body ids (pointer-sized handles) to our body indices, by a hash table;
- contact_loads: which bodies touch, and each body's sum of |contact impulse| (N s) over its
  arbiters, added in ascending order of |J|: the same arbiters give the same bits whatever
  order Chipmunk lists them in (it follows memory addresses), the sum that sorting the
  arbiters by (body, |J|) and adding them in turn gives;
- set_limits: each glass joint's max_force through Chipmunk's own setter
  (cpConstraintSetMaxForce, called through its C address), skipping the joints not in the space;
- damping_forces: the glass-wall damping force of every body, written in Chipmunk's order.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


@intrinsic
def _call_ptr_double(typingctx, fn, ptr, value):
    """fn(ptr, value) for the C function void fn(void *, double) at address fn; fn, ptr: uint64."""
    sig = types.void(types.uint64, types.uint64, types.float64)

    def codegen(context, builder, signature, args):
        vp = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [vp, ir.DoubleType()])
        builder.call(builder.inttoptr(args[0], fnty.as_pointer()), [builder.inttoptr(args[1], vp), args[2]])
        return context.get_dummy_value()

    return sig, codegen


_GOLD = np.uint64(11400714819323198485)    # 2^64 / golden ratio: Fibonacci hashing


@njit(cache=True)
def _slot(x, shift):
    return ((x >> np.uint64(4)) * _GOLD) >> shift     # handles are 16-byte aligned addresses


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
            m = math.hypot(rec[r, 0], rec[r, 1])     # each arbiter loads both its bodies
            if i >= 0:
                mag[fill[i]] = m
                fill[i] += 1
            if k >= 0:
                mag[fill[k]] = m
                fill[k] += 1
    for i in range(n):
        lo, hi = start[i], start[i + 1]
        for k in range(lo + 1, hi):      # insertion sort: a body has a handful of contacts
            x = mag[k]
            q = k - 1
            while q >= lo and mag[q] > x:
                mag[q + 1] = mag[q]
                q -= 1
            mag[q + 1] = x
        s = 0.0
        for k in range(lo, hi):
            s += mag[k]
        load[i] = s


@njit(cache=True)
def set_limits(setter, ptrs, live, limits, gear_slot, gear_ptrs, arm):
    """setter(ptrs[k], limits[k]) for the live joints k, and setter(gear_ptrs[g], limits[s] arm[s])
    (s = gear_slot[g]) for the live gears; setter, ptrs: C addresses (uint64)."""
    for k in range(len(ptrs)):
        if live[k]:
            _call_ptr_double(setter, ptrs[k], limits[k])
    for g in range(len(gear_ptrs)):
        s = gear_slot[g]
        if live[s]:
            _call_ptr_double(setter, gear_ptrs[g], limits[s] * arm[s])


@njit(cache=True)
def damping_forces(vel, perm, inertia, gterm, lose, touching, still, f, native):
    """f[j] = inertia[j] (gterm[j] [not touching[j]] - v[j] lose[j]), 0 if still[j], per record
    (vx, vy, w) -> (fx, fy, torque); v[j] = vel[perm[j]] (Chipmunk's order), and the same f into
    native[perm[j]]."""
    for j in range(len(perm)):
        p = perm[j]
        t = 0.0 if touching[j] else 1.0
        for c in range(3):
            x = 0.0 if still[j] else inertia[j, c] * (gterm[j, c] * t - vel[p, c] * lose[j, c])
            f[j, c] = x
            native[p, c] = x

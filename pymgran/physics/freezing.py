"""Bed freezing: which grains the glass holds still, engine-neutral (numpy).

A bed grain i (mass m_i, contact forces f_c of the last step, F_i = sum_c f_c,
L_i = sum_c |f_c|, N) is held by the glass's static friction (glass.py) while

    |F_i + m_i g| <= F_max(L_i) = const_i + coeff_i L_i          (g = (0, -g))

Rule (Scene.skip), checked every check_interval_s:
- a dynamic grain is a candidate when it is slower than rest_speed, held with a
  margin, |F + m g| <= (1 - margin) F_max(L), and no body faster than mover_speed
  is within ``skin`` of its surface; it freezes after freeze_after_s as one (at the
  first check on a bed the engine settled itself, Engine.bed_at_rest: still since then);
- a frozen grain wakes when its load exceeds the limit, |F + m g| > F_max(L) +
  wake_allowance L, or a mover comes within the skin. A woken neighbour that
  unloads it is the same test: F changes when the neighbour's contact turns from
  held to live.
Under glass "none" F_max = 0 and nothing freezes. The allowance is for pymunk,
whose resting contact forces scatter by more than F_max (docs/model.md); the
reference engine's kernel also wakes every frozen grain at F_max exactly, in the
step its glass lets go (reference_kernel.run_frozen), which makes it exact there.

F and L of a frozen grain: the engine computes its contacts with dynamic bodies
(live); the contacts between two frozen grains (and a frozen grain's wall
contacts) are held at their value when they became frozen (``HeldContacts``),
which is exact while both stay still: contact forces depend only on the
positions and velocities (and the tangential springs' history, unchanged at
zero relative velocity). The reference engine computes every contact anyway
(Engine.computes_frozen_contacts) and needs no held table.

Why conservative: a frozen grain's increment of load is tested against its own
glass alone, with its frozen neighbours' contacts held fixed. In the unfrozen
bed those neighbours could take part of it (more capacity, never less), so a
grain wakes no later than it would start to move, and a woken grain that is in
fact held simply stays put (it is dynamic and computed). What is not exact: a
wake takes effect one check late (the engine treats the grain as immovable for
that step; the skin makes sure no moving body reaches a frozen grain between two
checks unless it covers the skin in one check interval), and pymunk's solver
propagates a push through many contacts within one step, while the wake front
advances one frozen layer per check. docs/model.md has the measured bias.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def net_force(force: np.ndarray, mass: np.ndarray, g: float) -> np.ndarray:
    """|F + m g| per grain, N: contact force sum F (n, 2) N plus the weight (0, -m g)."""
    return np.hypot(force[:, 0], force[:, 1] - mass * g)


def glass_limit(load: np.ndarray, const: np.ndarray, coeff: np.ndarray) -> np.ndarray:
    """F_max = const + coeff L per grain, N (glass.particle_limits' const and coeff)."""
    return const + coeff * load


def near_moving(
    pos: np.ndarray, radius: np.ndarray, movers: np.ndarray, mover_radius: float, skin: float
) -> np.ndarray:
    """Grains whose surface is within ``skin`` (m) of a moving body's: centre distance
    < r_i + mover_radius + skin, mover_radius the largest moving body's radius (so a
    smaller mover counts a little farther: the conservative side). The movers are binned
    in square cells of the largest reach, so each grain looks at its 3 x 3 cells only:
    O(grains + movers), the same answer as a distance to every mover."""
    if len(movers) == 0 or len(pos) == 0:
        return np.zeros(len(pos), dtype=bool)
    reach = np.asarray(radius, float) + mover_radius + skin
    return _near(np.ascontiguousarray(pos, float), reach, np.ascontiguousarray(movers, float), float(reach.max()))


#: at most this many cells in near_moving's grid (they grow if movers spread farther)
NEAR_MAX_CELLS = 1_000_000


@njit(cache=True)
def _near(pos, reach, movers, cell):
    ok = np.empty(movers.shape[0], np.bool_)  # a NaN or infinite mover is within no finite reach
    x0, x1, y0, y1 = np.inf, -np.inf, np.inf, -np.inf
    for k in range(movers.shape[0]):
        ok[k] = np.isfinite(movers[k, 0]) and np.isfinite(movers[k, 1])
        if ok[k]:
            x0, x1 = min(x0, movers[k, 0]), max(x1, movers[k, 0])
            y0, y1 = min(y0, movers[k, 1]), max(y1, movers[k, 1])
    idx = np.flatnonzero(ok)
    m = idx.shape[0]
    if m == 0:
        return np.zeros(pos.shape[0], np.bool_)
    while (int((x1 - x0) / cell) + 1) * (int((y1 - y0) / cell) + 1) > NEAR_MAX_CELLS:
        cell *= 2.0
    ncx, ncy = int((x1 - x0) / cell) + 1, int((y1 - y0) / cell) + 1
    first = np.zeros(ncx * ncy + 1, np.int64)
    where = np.empty(m, np.int64)
    for q in range(m):
        k = idx[q]
        cx = min(int((movers[k, 0] - x0) / cell), ncx - 1)
        cy = min(int((movers[k, 1] - y0) / cell), ncy - 1)
        where[q] = cy * ncx + cx
        first[where[q] + 1] += 1
    for c in range(ncx * ncy):
        first[c + 1] += first[c]
    order = np.empty(m, np.int64)
    fill = first[:-1].copy()
    for q in range(m):
        order[fill[where[q]]] = idx[q]
        fill[where[q]] += 1
    out = np.zeros(pos.shape[0], np.bool_)
    for i in range(pos.shape[0]):
        fx, fy = (pos[i, 0] - x0) / cell, (pos[i, 1] - y0) / cell
        if not (fx > -1.0 and fx < ncx + 1.0 and fy > -1.0 and fy < ncy + 1.0):
            continue  # more than a cell outside the movers' box (or NaN): none within reach
        cx, cy = int(np.floor(fx)), int(np.floor(fy))
        for gy in range(max(cy - 1, 0), min(cy + 2, ncy)):
            for gx in range(max(cx - 1, 0), min(cx + 2, ncx)):
                c = gy * ncx + gx
                for q in range(first[c], first[c + 1]):
                    k = order[q]
                    dx, dy = pos[i, 0] - movers[k, 0], pos[i, 1] - movers[k, 1]
                    if np.sqrt(dx * dx + dy * dy) < reach[i]:
                        out[i] = True
                        break
                if out[i]:
                    break
            if out[i]:
                break
    return out


def candidates(frozen, speed, net, limit, near, rest_speed: float, margin: float) -> np.ndarray:
    """Dynamic grains that may freeze (pure): slow, held with the margin (net <= (1 -
    margin) limit, with limit > 0) and not near a mover."""
    return ~frozen & (speed <= rest_speed) & (limit > 0) & (net <= (1.0 - margin) * limit) & ~near


def decide(frozen, ready, net, limit, near, allowance=0.0) -> np.ndarray:
    """The new frozen mask (pure): frozen grains stay frozen while held (net <= limit +
    allowance, N) and not near a mover; the ready grains (candidates for long enough)
    join them."""
    return (frozen & (net <= limit + allowance) & ~near) | ready


class HeldContacts:
    """The contacts a frozen grain holds at their freeze value: rows (i, j, f), f (N,
    2) the force on bed grain i from j (j = -1: a wall; j >= 0: a bed grain), kept
    sorted by the key i * (n + 1) + j + 1, one row per directed pair."""

    def __init__(self, n: int):
        self.n = n
        self.key = np.zeros(0, dtype=np.int64)
        self.force = np.zeros((0, 2))

    def _keys(self, i, j):
        return np.asarray(i, np.int64) * (self.n + 1) + np.asarray(j, np.int64) + 1

    def update(self, frozen: np.ndarray, i, j, f) -> None:
        """Drop the rows of grains no longer frozen (both ends), then hold the live
        contacts (i, j, f) whose two ends are now static (j = -1 or frozen, i frozen)
        and are not held yet; rows of one key (a grain on two walls) are summed."""
        if len(self.key):
            a = self.key // (self.n + 1)
            b = self.key % (self.n + 1) - 1
            keep = frozen[a] & ((b < 0) | frozen[np.maximum(b, 0)])
            self.key, self.force = self.key[keep], self.force[keep]
        i, j = np.asarray(i, np.int64), np.asarray(j, np.int64)
        bed = (i >= 0) & (i < self.n) & (j < self.n)
        static = bed & frozen[np.where(bed, i, 0)] & ((j < 0) | frozen[np.where(bed & (j >= 0), j, 0)])
        if not static.any():
            return
        # a grain in a corner touches two walls, both j = -1: its rows with one key are summed
        # (in FORCE_QUANTUM steps: the same sum whatever order the engine lists them in)
        k, inv = np.unique(self._keys(i[static], j[static]), return_inverse=True)
        q = np.rint(np.asarray(f, float)[static] / FORCE_QUANTUM).astype(np.int64)
        acc = np.zeros((len(k), 2), np.int64)
        np.add.at(acc, inv, q)
        new = ~np.isin(k, self.key)
        key = np.concatenate([self.key, k[new]])
        force = np.concatenate([self.force, (acc * FORCE_QUANTUM)[new]])
        order = np.argsort(key, kind="stable")
        self.key, self.force = key[order], force[order]

    def sums(self) -> tuple[np.ndarray, np.ndarray]:
        """(F (n, 2), L (n,)) of the held rows per bed grain."""
        a = self.key // (self.n + 1)
        F = np.column_stack([np.bincount(a, self.force[:, 0], self.n), np.bincount(a, self.force[:, 1], self.n)])
        return F, np.bincount(a, np.hypot(self.force[:, 0], self.force[:, 1]), self.n)


#: fixed-point quantum of pair_sums, N (2^-50 N ~ 1e-15 N, 1e-10 of a grain's weight)
FORCE_QUANTUM = 2.0**-50


def pair_sums(n: int, i, f) -> tuple[np.ndarray, np.ndarray]:
    """(F (n, 2), L (n,)) of directed contact rows (i, f) on bed grains 0..n-1 (rows
    with i outside are ignored). Summed in integer multiples of FORCE_QUANTUM, exactly,
    so that the same contacts give the same sums whatever order the engine lists them
    in (Chipmunk's arbiter order follows memory addresses)."""
    i = np.asarray(i, np.int64)
    ok = (i >= 0) & (i < n)
    i = i[ok]
    f = np.asarray(f, float)[ok]
    q = np.rint(np.column_stack([f, np.hypot(f[:, 0], f[:, 1])]) / FORCE_QUANTUM).astype(np.int64)
    acc = np.zeros((n, 3), np.int64)
    np.add.at(acc, i, q)
    out = acc * FORCE_QUANTUM
    return out[:, :2], out[:, 2]


class FreezeRule:
    """The rule of this module applied to an engine (engines/base.py Engine with
    supports_freezing). ``check(engine)`` reads the engine in bulk, decides, and
    calls engine.set_frozen when the mask changes. skip: a scene.Skipping; const,
    coeff: the bed grains' glass limits (glass.particle_limits); mass (kg), radius (m)
    of the bed grains; intruder_radius (m, its largest bead); g (m/s^2)."""

    def __init__(self, skip, const, coeff, mass, radius, intruder_radius, g, dt=None):
        self.rest_speed, self.margin, self.skin = skip.rest_speed_m_s, skip.margin, skip.skin_m
        self.mover_speed, self.allowance = skip.mover_speed_m_s, skip.wake_allowance
        self.const, self.coeff = np.asarray(const, float), np.asarray(coeff, float)
        self.mass, self.radius, self.g = np.asarray(mass, float), np.asarray(radius, float), float(g)
        self.mover_radius = max(float(self.radius.max(initial=0.0)), float(intruder_radius))
        self.n = len(self.mass)
        self.held = HeldContacts(self.n)
        self.active = bool(np.any(self.const > 0) or np.any(self.coeff > 0))  # glass "none": nothing freezes
        self.checks = 0
        self.wakes = 0
        self.still = np.zeros(self.n, dtype=np.int64)  # consecutive checks each grain has been a candidate
        self.after = 1 if dt is None else skip.freeze_after_checks(dt)

    def set_freeze_after(self, checks: int) -> None:
        """A candidate freezes after this many consecutive checks as one (>= 1)."""
        self.after = max(1, int(checks))

    def check(self, engine) -> np.ndarray:
        """One check: the engine's new frozen mask (bed_count,), already applied."""
        frozen = engine.frozen
        if not self.active:
            return frozen
        self.checks += 1
        if engine.computes_frozen_contacts:
            F, L = engine.bed_loads()
        else:  # live contacts from the engine, plus the held ones of frozen grains
            pairs = engine.contact_pairs()
            F, L = pair_sums(self.n, pairs[0], pairs[2])
            if len(self.held.key):
                Fh, Lh = self.held.sums()
                F, L = F + Fh, L + Lh
        st = engine.state(bed=True)
        speed = np.hypot(st.bed_vel[:, 0], st.bed_vel[:, 1])
        moving = ~frozen & (speed > self.mover_speed)
        movers = np.concatenate([st.bed_pos[moving], st.intruder_pos[np.hypot(*st.intruder_vel.T) > self.mover_speed]])
        near = np.zeros(self.n, dtype=bool)
        ask = frozen | (speed <= self.rest_speed)  # only frozen grains and slow ones can use the answer
        near[ask] = near_moving(st.bed_pos[ask], self.radius[ask], movers, self.mover_radius, self.skin)
        net, limit = net_force(F, self.mass, self.g), glass_limit(L, self.const, self.coeff)
        margin = engine.freeze_margin if self.margin is None else self.margin
        cand = candidates(frozen, speed, net, limit, near, self.rest_speed, margin)
        self.still = np.where(cand, self.still + 1, 0)
        if self.checks == 1 and engine.bed_at_rest:  # still since the bed settled: no wait
            self.still[cand] = self.after
        new = decide(frozen, self.still >= self.after, net, limit, near, self.allowance * L)
        if not np.array_equal(new, frozen):
            self.wakes += int((frozen & ~new).sum())
            if not engine.computes_frozen_contacts:
                self.held.update(new, *pairs)  # the last step's live contacts that turn static now
            engine.set_frozen(new)
        return new

"""The fast engine: pymunk (Chipmunk2D), an impulse-based rigid-body solver.

Units are SI. Chipmunk's defaults were made for worlds measured in pixels, so:
- collision_slop (allowed overlap) is a small fraction of a bead radius instead of 0.1;
- collision_bias is given per second, as Chipmunk defines it;
- iterations: a 0.44 g steel bead on 1.7 mg EPS grains is a 260:1 heavy-on-light
  stack, which sequential-impulse solvers resolve slowly; the count
  (scene.pymunk.iterations) is a benchmark choice (measurements in docs/model.md);
- broad phase: Chipmunk's spatial hash, faster than its AABB tree for many equal discs.

Contact coefficients: a Material's friction and elasticity are those of two
spheres of that material; Chipmunk multiplies per-shape values, so each shape
gets their square root and a mixed pair gets the geometric mean
(mu_ab = sqrt(mu_a mu_b), e_ab = sqrt(e_a e_b)). The walls are one more
material (cell.wall_friction, cell.wall_elasticity).

Glass-wall friction f = -beta v is applied exactly for any dt, through the
per-body force that Chipmunk adds in its velocity update, so that the contact
solver sees it (one compiled pass per step reads every velocity and writes every
force: chipmunk_kernel.damping_forces; no per-body Python callback). Chipmunk's update is
v_end = v + (g + F/m) dt + (contact impulses)/m; the exact damped update is
v D + g dt phi + (impulses)/m with D = exp(-k dt), phi = (1 - D)/(k dt), k = beta/m;
so before each step every body gets
    F = m [g (phi - 1) - v (1 - D) / dt],
and a rigid rod the torque -I omega (1 - D_w) / dt (its beads' wall friction gives
-beta sum(r_i^2) omega). The gravity term g (phi - 1) damps the velocity that
gravity adds within the step; a body held by contacts never gains it, so that term
goes only to bodies without a contact in the previous step (else a resting grain
would weigh less). Free flight stays exact for any dt. Why through the solver and
not after the step: docs/model.md.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pymunk
import pymunk.batch as pb
from pymunk._chipmunk_cffi import ffi as _ffi
from pymunk._chipmunk_cffi import lib as _cp

from ..model.glass import particle_limits, rigid_lever_m
from ..physics.forces import rigid_share
from ..physics.freefall import expm1, relax_factor
from ..physics.freezing import pair_sums
from ..physics.intruder import IntruderLayout, rigid_rod_moment, rod_offsets, rotary_spring
from . import chipmunk_kernel as ck
from .base import Engine, IntruderForces, State
from .chipmunk_kernel import (
    body_index,
    contact_loads,
    damping_forces,
    id_table,
    isotropic_pivots,
    rod_bead_loads,
    set_limits,
)

WALL_RADIUS_FACTOR = 0.5  # wall segments are this many bead diameters thick
_VEL = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY
_PAIR = pb.ArbiterFields.BODY_A_ID | pb.ArbiterFields.BODY_B_ID
_PAIR_IMPULSE = _PAIR | pb.ArbiterFields.TOTAL_IMPULSE
_ARB_FORCE = _PAIR_IMPULSE | pb.ArbiterFields.POINT_A_1 | pb.ArbiterFields.POINT_B_1
_POSE = pb.BodyFields.POSITION | pb.BodyFields.ANGLE | pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY


def make_space(numerics, gravity: float) -> pymunk.Space:
    space = pymunk.Space()
    space.gravity = (0.0, -gravity)
    space.iterations = int(numerics.iterations)
    space.collision_slop = float(numerics.collision_slop_m)
    space.collision_bias = float(numerics.collision_bias)
    space.damping = 1.0
    space.sleep_time_threshold = math.inf  # no sleeping: chipmunk_kernel writes forces without waking bodies
    return space


def use_spatial_hash(space: pymunk.Space, cell_size: float) -> None:
    """Chipmunk's spatial hash instead of its AABB tree (faster for thousands of
    equal discs: docs/model.md). Cells of about one bead diameter; ~10 cells per
    shape, as Chipmunk's docs advise."""
    space.use_spatial_hash(cell_size, max(1000, 10 * len(space.shapes)))


def add_walls(space: pymunk.Space, cell, bead_diameter: float) -> None:
    """Floor and side walls as thick static segments whose surfaces lie exactly
    at x = 0, x = width and y = 0 (thick, so nothing tunnels through)."""
    rw = WALL_RADIUS_FACTOR * bead_diameter
    w, h = cell.width_m, cell.height_m
    sb = space.static_body
    segs = [
        pymunk.Segment(sb, (-rw, -rw), (w + rw, -rw), rw),
        pymunk.Segment(sb, (-rw, -rw), (-rw, h), rw),
        pymunk.Segment(sb, (w + rw, -rw), (w + rw, h), rw),
    ]
    for s in segs:
        s.friction = math.sqrt(cell.wall_friction)
        s.elasticity = math.sqrt(cell.wall_elasticity)
    space.add(*segs)


def add_discs(space, pos, radius, mass, friction, elasticity):
    """One dynamic body with one circle per disc (the bed, jets, flexible rods).
    friction, elasticity: the same-material pair values (each shape gets the root)."""
    friction, elasticity = math.sqrt(friction), math.sqrt(elasticity)
    bodies = []
    for p, r, m in zip(pos, radius, mass):
        b = pymunk.Body(float(m), pymunk.moment_for_circle(float(m), 0, float(r)))
        b.position = (float(p[0]), float(p[1]))
        c = pymunk.Circle(b, float(r))
        c.friction = friction
        c.elasticity = elasticity
        space.add(b, c)
        bodies.append(b)
    return bodies


_STRIDES: dict = {}
_NO_REC = np.zeros((0, 2))  # contact_loads' records when only touching is asked


def _stride(fields, arbiters: bool = False) -> int:
    """Floats per body (or arbiter) record of these fields (pymunk builds a layout object per call)."""
    key = (arbiters, fields.value)
    if key not in _STRIDES:
        _STRIDES[key] = (pb.get_arbiter_layout if arbiters else pb.get_body_layout)(fields).float_stride
    return _STRIDES[key]


def _addresses(ptrs) -> np.ndarray:
    """The addresses of cffi pointers, uint64."""
    return np.array([int(_ffi.cast("uintptr_t", p)) for p in ptrs], dtype=np.uint64)


@functools.cache
def check_layout() -> None:
    """Check chipmunk_kernel's field positions in Chipmunk's cpBody and cpConstraint on a scratch
    body and joint, both ways (pymunk's setters read in place, in-place writes read by its getters),
    and in cpPivotJoint (anchors against pymunk's getters, r2 and k against a stepped pivot's)."""
    body = pymunk.Body(1.0, 1.0)
    joint = pymunk.PivotJoint(pymunk.Body(body_type=pymunk.Body.STATIC), body, (0.0, 0.0))
    body.velocity, body.angular_velocity, joint.max_force = (1.25, -2.5), 3.75, 4.125
    b = _ffi.cast("double *", body._body)
    c = _ffi.cast("double *", joint._constraint)
    seen = (b[ck.BODY_V], b[ck.BODY_V + 1], b[ck.BODY_W], c[ck.CONSTRAINT_MAX_FORCE])
    b[ck.BODY_F], b[ck.BODY_F + 1], b[ck.BODY_T] = 5.5, -6.25, 7.125
    # cpPivotJoint: its anchors by pymunk's getters, r2 and k as preStep leaves them after a step
    # (isotropic_pivots), for a body of inverse mass 0.5 and inverse moment 2 turned by 0.3 rad
    space = pymunk.Space()
    rod = pymunk.Body(2.0, 0.5)
    rod.angle = 0.3
    pivot = pymunk.PivotJoint(space.static_body, rod, (1.5, -0.25), (0.3, 0.1))
    space.add(rod, pivot)
    space.step(0.01)
    p = _ffi.cast("double *", pivot._constraint)
    anchors = tuple(p[ck.PIVOT_ANCHOR_A + i] for i in range(4))
    r2, k = np.array([p[ck.PIVOT_R2], p[ck.PIVOT_R2 + 1]]), np.array([p[ck.PIVOT_K + i] for i in range(4)])
    rot = np.array([[math.cos(0.3), -math.sin(0.3)], [math.sin(0.3), math.cos(0.3)]]) @ (0.3, 0.1)
    K = 0.5 * np.eye(2) + 2.0 * np.outer((-r2[1], r2[0]), (-r2[1], r2[0]))
    ok_pivot = (
        anchors == (*pivot.anchor_a, *pivot.anchor_b)
        and np.allclose(r2, rot, rtol=1e-12, atol=0)
        and np.allclose(k, np.linalg.inv(K).ravel(), rtol=1e-12, atol=0)
    )
    if seen != (1.25, -2.5, 3.75, 4.125) or (tuple(body.force), body.torque) != ((5.5, -6.25), 7.125) or not ok_pivot:
        raise RuntimeError(
            f"pymunk {pymunk.version}: Chipmunk's cpBody/cpConstraint/cpPivotJoint layout is "
            "not the one engines/chipmunk_kernel.py reads and writes (made for pymunk >=7.4,<8)"
        )


class BodyBatch:
    """Bulk access to a fixed list of bodies of a space, in our own order.

    Chipmunk's batch iteration lists the dynamic bodies first, then the static
    ones (the space's own static body, and bed grains while frozen); removing a
    body from the dynamic list reorders it. ``refresh`` re-reads the order by
    body id after any change of body type. (Writes go to the bodies' structs directly:
    chipmunk_kernel.)"""

    def __init__(self, space: pymunk.Space, bodies: list[pymunk.Body]):
        self.space = space
        self.buf = pb.Buffer()
        self.arb_buf = pb.Buffer()
        self.ids = np.array([b.id for b in bodies], dtype=np.uintp)
        self._table = id_table(self.ids)  # body ids are handles (pointer-sized, not a counter)
        self.refresh()

    def refresh(self) -> None:
        self.buf.clear()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, self.buf)
        native = np.frombuffer(self.buf.int_buf(), dtype=np.uintp)
        idx, ours = self._ours(native)
        self.perm = np.empty(len(self.ids), dtype=np.intp)  # perm[j] = native index of our body j
        self.perm[idx] = np.flatnonzero(ours)
        if int(ours.sum()) != len(self.ids):
            raise RuntimeError("a body of this batch is not in the space")
        self.identity = bool(np.all(self.perm == np.arange(len(self.ids))))

    def get(self, fields) -> np.ndarray:
        self.buf.clear()
        pb.get_space_bodies(self.space, fields, self.buf)
        stride = _stride(fields)
        a = np.frombuffer(self.buf.float_buf(), dtype=np.float64).reshape(-1, stride)
        return a[: len(self.perm)] if self.identity else a[self.perm]

    def touching(self) -> np.ndarray:
        """Which of our bodies had a contact (an arbiter) in the last step."""
        return self.contacts()[0]

    def arbiters(self, fields) -> tuple:
        """One batch read of the last step's arbiters: (who, rec): who (2m,) our index of each
        arbiter's body A and B (A, B, A, B, ...; -1: not ours), rec (m, floats) the fields'
        floats per arbiter (None if it has none). Valid until the next space.step or refresh
        (its own buffer: body reads leave it alone)."""
        buf = self.arb_buf
        buf.clear()
        pb.get_space_arbiters(self.space, fields, buf)
        stride = _stride(fields, arbiters=True)
        rec = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, stride) if stride else None
        return self.who(np.frombuffer(buf.int_buf(), dtype=np.uintp)), rec

    def contacts(self, impulses: bool = False, read: tuple | None = None):
        """(touching, impulse) of our bodies in the last step, from one arbiter read:
        which had a contact, and (if asked, else None) the sum of |total impulse| of
        their contacts, N s, in an order that does not depend on Chipmunk's (it lists the
        arbiters in its hash set's order, which follows the shapes' memory addresses), so that
        a run repeats bit for bit. read: that step's arbiters() with TOTAL_IMPULSE first
        among its floats, if already read (the force tally's), else they are read here."""
        who, rec = self.arbiters(_PAIR_IMPULSE if impulses else _PAIR) if read is None else read
        n = len(self.ids)
        out, load = np.zeros(n, dtype=bool), np.zeros(n)
        contact_loads(who, _NO_REC if rec is None else rec, n, impulses, out, load)
        return out, (load if impulses else None)

    def who(self, ids: np.ndarray) -> np.ndarray:
        """Our index of each native body id (-1: not of this batch)."""
        out = np.empty(len(ids), dtype=np.int64)
        body_index(*self._table, ids, out)
        return out

    def _ours(self, ids: np.ndarray):
        """(our indices, mask) of the native body ids that belong to this batch."""
        who = self.who(ids)
        ours = who >= 0
        return who[ours], ours


class ForceTally:
    """The intruder's impulses summed step by step (PymunkEngine.record_forces): one batch
    read of the arbiters (with their contact points; the glass update of the next step
    reuses it) and one of the bodies after each step, no per-arbiter Python.

    contact: each arbiter's total impulse J (on its body A; -J on B) at its contact point
    p, given to the intruder bead nearest p (a rigid rod's shapes share one body), with
    its moment (p - x_bead) x J. static: Chipmunk's velocity update is
    m (v1 - v0) = (m g + F) dt + sum J_contact + J_glass (F the damping force set before
    the step), so a body's glass impulse is that balance's remainder (exact for jet beads
    and a rigid rod, the torque likewise). A flexible rod's beads also carry its joints, so
    there J_glass is read from each bead's glass pivot, |J| (cpConstraintGetImpulse) along
    -v1: exact while the bead slides (the pivot sits at the centre, its clamped impulse
    opposes the final velocity), of no work when it sticks (v1 ~ 0, direction undefined)."""

    def __init__(self, engine: "PymunkEngine"):
        self.e = engine
        k = engine.layout.count
        nb = engine.bed_count
        m = np.array([b.mass for b in engine.intruder_bodies])
        self._m = np.column_stack([m, m, [b.moment for b in engine.intruder_bodies]])
        self._g = np.array([0.0, -engine.scene.drop.gravity_m_s2, 0.0])
        glass_slot = {int(i) - nb: j for j, i in enumerate(engine._glass_idx) if i >= nb}
        self._slots = [glass_slot.get(b) for b in range(len(engine.intruder_bodies))]
        self._pivots = [None if q is None else engine._glass_ptrs[q] for q in self._slots]
        self.reset()
        self.pose0 = self._pose()
        self.f_applied = np.zeros((len(engine.intruder_bodies), 3))
        self.k = k

    def reset(self) -> None:
        k = self.e.layout.count
        self.contact = np.zeros((k, 2))
        self.moment = np.zeros(k)
        self.static = np.zeros((k, 2))
        self.steps = 0
        self.pos0 = self.e.state().intruder_pos

    def _pose(self) -> np.ndarray:
        return self.e.batch.get(_POSE)[self.e.bed_count :].copy()  # (bodies, 6): angle, x, y, vx, vy, w

    def step(self) -> tuple:
        """Add the step just taken; returns its arbiter read (BodyBatch.arbiters), which the
        next step's glass update reuses."""
        e = self.e
        read = e.batch.arbiters(_ARB_FORCE)
        who, rec = read  # rec: J, point on A, point on B
        flat = np.flatnonzero(who >= 0)
        idx = who[flat]
        mine = idx >= e.bed_count
        row, side = np.divmod(flat[mine], 2)  # the arbiter, and whether our bead is its A or B
        body = idx[mine] - e.bed_count
        j = rec[row, 0:2] * (1.0 - 2.0 * side)[:, None]
        p = np.where(side[:, None] == 0, rec[row, 2:4], rec[row, 4:6])
        # Chipmunk moves the bodies first, then finds the contacts: the points are at the new positions
        pose, pose0 = self._pose(), self.pose0
        rigid = e.layout.kind == "rigid"
        if rigid:
            beads = e.bead_centres(pose[0])
            bead = np.argmin(((p[:, None, :] - beads[None]) ** 2).sum(axis=2), axis=1) if len(p) else body
        else:
            beads = pose[:, 1:3]
            bead = body
        r = p - beads[bead]
        mom = r[:, 0] * j[:, 1] - r[:, 1] * j[:, 0]
        order = np.lexsort((j[:, 0], bead))  # the arbiters' order follows memory addresses: sum in a fixed one
        bead, j, mom = bead[order], j[order], mom[order]
        k = self.k
        cj = np.column_stack([np.bincount(bead, j[:, 0], k), np.bincount(bead, j[:, 1], k)])
        cm = np.bincount(bead, mom, k)
        self.contact += cj
        self.moment += cm
        v1 = pose[:, 3:6]
        dt = e.dt
        rest = self._m * (v1 - pose0[:, 3:6]) - (self._m * self._g + self.f_applied) * dt
        if e.layout.kind == "flexible":
            self.static += self._chain_static(rest[:, :2].sum(axis=0) - cj.sum(axis=0), v1[:, :2])
        else:
            if rigid:
                rc = beads - pose[0, 1:3]
                torque = (rc[:, 0] * cj[:, 1] - rc[:, 1] * cj[:, 0]).sum() + cm.sum()
                self.static += rigid_share(rest[0, :2] - cj.sum(axis=0), rest[0, 2] - torque, rc)
            else:
                self.static += rest[:, :2] - cj
        self.pose0 = pose
        self.f_applied[:] = 0.0
        self.steps += 1
        return read

    def _chain_static(self, total: np.ndarray, v1: np.ndarray) -> np.ndarray:
        """A flexible rod's glass impulses per bead (k, 2) N s: a bead whose pivot is at its
        limit slides, its impulse |J| opposes its velocity; the stuck beads share the rest
        of the rod's total (the balance remainder, the joints being internal) by |J|."""
        e = self.e
        imp = np.array([0.0 if q is None else _cp.cpConstraintGetImpulse(q) for q in self._pivots])
        limit = np.array([0.0 if q is None else e._glass_limit[q] for q in self._slots]) * e.dt
        speed = np.hypot(v1[:, 0], v1[:, 1])
        slides = (imp >= (1.0 - 1e-6) * limit) & (imp > 0) & (speed > 0)
        out = np.zeros_like(v1)
        out[slides] = -(imp[slides] / speed[slides])[:, None] * v1[slides]
        stuck = ~slides & (imp > 0)
        if stuck.any():
            out[stuck] = (total - out.sum(axis=0)) * (imp[stuck] / imp[stuck].sum())[:, None]
        return out

    def read(self) -> IntruderForces:
        pos = self.e.state().intruder_pos
        out = IntruderForces.from_impulses(
            self.steps * self.e.dt, self.contact, self.moment, self.static, self.e.layout.bead_beta, pos - self.pos0
        )
        self.reset()
        return out


class PymunkLedger:
    """The energy the glass and the contacts remove, booked per step (PymunkEngine's
    energy ledger; one more batch read of the bodies and one of the arbiters per step
    while on, nothing when off), J. Chipmunk's step is a force phase,
    v' = v0 + (g + F/m) dt (F the damping force set before the step, module docstring),
    then impulses, v1 = v' + (J_contacts + J_joints)/m; each phase's kinetic-energy
    change splits exactly over its parts by the mean velocity of the phase:
      glass viscous: -F dt . (v0 + v') / 2 (torque likewise);
      contacts: -J_c . (v' + v1) / 2, J_c per body (and its moment) summed from the
        arbiters' total impulses at their contact points;
      glass static: -J_g . (v' + v1) / 2, J_g = m (v1 - v') - J_c, the momentum
        balance's remainder (the glass joints are a body's only joints); a flexible
        rod's beads also carry its pivots and rotary springs: there the remainder is
        glass + joints, the glass's share F_max phi |v1| dt (the joint at its limit
        slides the bead by |v1| dt; a held bead does no work) and the rest "bonds"
        (the rotary springs' dashpots, less the change of their elastic energy
        k dtheta^2 / 2, which energy_ledger counts).
    Not booked: the energy Chipmunk's position correction (bias velocities, not part
    of v) moves: the ledger's residual."""

    def __init__(self, engine: "PymunkEngine"):
        self.e = engine
        self.book = dict.fromkeys(
            ("glass_viscous_bed", "glass_viscous_intruder", "glass_static_bed", "glass_static_intruder", "contacts"),
            0.0,
        )
        self.buf = pb.Buffer()
        nb, n = engine.bed_count, len(engine.batch.ids)
        self.chain = engine.layout.kind == "flexible"
        self.book["bonds"] = 0.0 if self.chain else None
        self._bed = np.arange(n) < nb
        self._g = np.zeros((n, 3))
        self._g[:, 1] = -engine.scene.drop.gravity_m_s2
        self._glass = np.zeros(n, dtype=bool)
        self._glass[engine._glass_idx] = True
        self._chain = np.zeros(n, dtype=bool)  # bodies with joints of their own: the limit x slip
        if engine.layout.kind == "flexible":
            self._chain[nb:] = True
        self._slot = np.full(n, -1)
        self._slot[engine._glass_idx] = np.arange(len(engine._glass_idx))
        self._v0 = engine.batch.get(_VEL).copy()
        self._zero = np.zeros((n, 3))
        self._f = self._zero

    def before(self, v0: np.ndarray, f: np.ndarray) -> None:
        self._v0, self._f = v0.copy(), f.copy()  # v0 may be a view of the batch's buffer

    def _contact_impulses(self, pose: np.ndarray) -> np.ndarray:
        """(bodies, 3): each body's contact impulse x, y and its moment about the centre, N s, N m s."""
        e, buf = self.e, self.buf
        buf.clear()
        pb.get_space_arbiters(e.space, _ARB_FORCE, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp).reshape(-1, 2)
        rec = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 6)  # J, point on A, point on B
        n = len(pose)
        out = np.zeros((n, 3))
        for side, sign in ((0, 1.0), (1, -1.0)):
            body, ours = e.batch._ours(ids[:, side])
            j = sign * rec[ours, 0:2]
            r = rec[ours, 2 + 2 * side : 4 + 2 * side] - pose[body, 1:3]
            order = np.lexsort((j[:, 0], body))  # arbiters come in memory order: sum in a fixed one
            body, j, r = body[order], j[order], r[order]
            out[:, 0] += np.bincount(body, j[:, 0], n)
            out[:, 1] += np.bincount(body, j[:, 1], n)
            out[:, 2] += np.bincount(body, r[:, 0] * j[:, 1] - r[:, 1] * j[:, 0], n)
        return out

    def after(self) -> None:
        e, dt, b = self.e, self.e.dt, self.book
        pose = e.batch.get(_POSE)  # angle, x, y, vx, vy, w
        v1 = pose[:, 3:6]
        m = e._inertia
        moving = ~e._still
        v0, f = self._v0, self._f
        vp = v0 + (self._g * moving[:, None] + f / m) * dt  # after the force phase
        visc = -(f * (v0 + vp)).sum(axis=1) * (0.5 * dt)
        jc = self._contact_impulses(pose)
        mid = 0.5 * (vp + v1)
        cont = -(jc * mid).sum(axis=1)
        rest = -((m * (v1 - vp) - jc) * mid).sum(axis=1)  # the joints' share: glass (and a chain's own)
        stat = np.where(self._chain, 0.0, rest * self._glass)
        if self.chain:
            glass = np.flatnonzero(self._glass & self._chain)
            stat[glass] = e._glass_limit[self._slot[glass]] * np.hypot(v1[glass, 0], v1[glass, 1]) * dt
            b["bonds"] += float(rest[self._chain].sum() - stat[self._chain].sum())
        for key, x in (("glass_viscous", visc), ("glass_static", stat)):
            b[key + "_bed"] += float(np.sort(x[self._bed]).sum())
            b[key + "_intruder"] += float(x[~self._bed].sum())
        b["contacts"] += float(np.sort(cont).sum())
        self._v0 = v1.copy()
        self._f = self._zero  # a step without damping forces (apply_wall_damping not called) has none

    def spins(self) -> tuple[float, float]:
        """(bed, intruder) rotational kinetic energy that State's bead velocities do not carry, J."""
        e = self.e
        w = e.batch.get(_VEL)[:, 2]
        ke = 0.5 * e._inertia[:, 2] * w**2
        nb = e.bed_count
        intr = float(ke[nb:].sum())
        if e.layout.kind == "rigid":  # State's bead velocities carry sum m r^2 of the rod's moment
            r2 = float((e.layout.bead_mass * (e._rod_offsets**2).sum(axis=1)).sum())
            intr -= 0.5 * r2 * w[nb] ** 2
        return float(ke[:nb].sum()), intr


class PymunkEngine(Engine):
    name = "pymunk"
    supports_freezing = True
    supports_forces = True
    supports_energy_ledger = True
    computes_frozen_contacts = False  # a frozen grain is a static body: no arbiter with another

    def __init__(self, scene, bed, layout: IntruderLayout):
        self.scene = scene
        self.dt = scene.pymunk.resolved_dt(float(layout.radius.min()), layout.max_speed)
        self.time = 0.0
        self.steps = 0
        g = scene.drop.gravity_m_s2
        eps = scene.materials.eps
        space = make_space(scene.pymunk, g)
        add_walls(space, scene.cell, eps.diameter_m)
        self.space = space
        self.bed_count = len(bed.radius)
        bed_bodies = add_discs(space, bed.pos, bed.radius, bed.mass, eps.friction, eps.elasticity)
        self._bed_mass, self._bed_radius = [float(m) for m in bed.mass], [float(r) for r in bed.radius]
        beta_bed = eps.wall_damping_kg_s * (bed.mass / eps.mass_kg)  # beta scales with the sphere's size like its mass
        self.layout = layout
        intr_bodies, k_v_intr, k_w_intr = self._build_intruder(layout)
        bodies = bed_bodies + intr_bodies
        if scene.pymunk.spatial_hash:
            use_spatial_hash(space, 1.2 * max(eps.diameter_m, scene.intruder_material.diameter_m))
        self.bed_bodies = bed_bodies
        self.intruder_bodies = intr_bodies
        self._frozen = np.zeros(self.bed_count, dtype=bool)
        self._still = np.zeros(len(bodies), dtype=bool)  # frozen bodies: velocity held at 0
        self.batch = BodyBatch(space, bodies)
        check_layout()
        self._body_addr = _addresses(b._body for b in bodies)  # (vx, vy, w) in, force and torque out
        self.n_intr_bodies = len(intr_bodies)
        k_v = np.concatenate([beta_bed / bed.mass, k_v_intr])
        k_w = np.concatenate([np.zeros(self.bed_count), k_w_intr])
        self.damped = bool(np.any(k_v > 0) or np.any(k_w > 0))
        dt = self.dt
        masses = np.array([b.mass for b in bodies])
        moments = np.array([b.moment for b in bodies])
        # F = inertia * (gravity term - v * (1 - D) / dt), per record (vx, vy, w) -> (fx, fy, torque)
        self._inertia = np.column_stack([masses, masses, moments])
        self._lose = np.column_stack([-expm1(-k_v * dt), -expm1(-k_v * dt), -expm1(-k_w * dt)]) / dt
        self._gterm = np.zeros((len(bodies), 3))
        self._gterm[:, 1] = -g * (relax_factor(k_v, dt) - 1.0)
        self._add_glass_friction(bodies, bed, layout, k_v, k_w)

    # -- building -----------------------------------------------------------
    def _build_intruder(self, lay: IntruderLayout):
        scene, space = self.scene, self.space
        mat = scene.intruder_material
        kind = lay.kind
        if kind == "rigid":
            n = lay.count
            offsets = rod_offsets(n, mat.diameter_m)
            m_bead = float(lay.bead_mass[0])
            moment = rigid_rod_moment(m_bead, mat.radius_m, offsets)
            body = pymunk.Body(float(lay.bead_mass.sum()), moment)
            body.position = tuple(lay.pos.mean(axis=0))
            body.angle = lay.angle
            body.velocity = tuple(np.reshape(lay.velocity, (-1, 2))[0])  # released without spin: every bead alike
            shapes = [pymunk.Circle(body, mat.radius_m, offset=tuple(o)) for o in offsets]
            for c in shapes:
                c.friction, c.elasticity = math.sqrt(mat.friction), math.sqrt(mat.elasticity)
            space.add(body, *shapes)
            self._rod_offsets = offsets
            k_v = np.array([lay.bead_beta.sum() / body.mass])
            k_w = np.array([lay.bead_beta[0] * (offsets**2).sum() / moment])
            return [body], k_v, k_w
        bodies = add_discs(space, lay.pos, lay.radius, lay.bead_mass, mat.friction, mat.elasticity)
        for b, v in zip(bodies, np.broadcast_to(lay.velocity, (len(bodies), 2))):
            b.velocity = (float(v[0]), float(v[1]))
            b.angle = lay.angle
        if kind == "flexible":
            self.joints = self._join_chain(bodies, mat)
        k_v = lay.bead_beta / lay.bead_mass
        return bodies, k_v, np.zeros(len(bodies))

    def _join_chain(self, bodies, mat):
        """A pivot at each contact point plus a damped rotary spring of rest angle 0
        (constants from intruder.rotary_spring, shared with the reference engine). The
        joined neighbours do not collide (collide_bodies False); the chain's other beads do."""
        k, c = rotary_spring(self.scene)
        joints = []
        for a, b in zip(bodies[:-1], bodies[1:]):
            contact = (a.position + b.position) / 2
            pivot = pymunk.PivotJoint(a, b, contact)
            pivot.error_bias = self.scene.pymunk.joint_error_bias
            spring = pymunk.DampedRotarySpring(a, b, 0.0, k, c)
            pivot.collide_bodies = spring.collide_bodies = False
            joints += [pivot, spring]
        self.space.add(*joints)
        self.rotary_stiffness, self.rotary_damping = k, c
        return joints

    def _add_glass_friction(self, bodies, bed, layout, k_v, k_w) -> None:
        """Static glass friction (glass.py): a PivotJoint from a static body to each
        body's centre with max_bias 0 and max_force F_max phi (a rigid rod also gets a
        GearJoint, torque limit F_max phi_w rigid_lever_m); phi, phi_w = relax_factor
        of the body's damping rates k_v, k_w: the exact damped slide. Each body's joints
        hang on a static body of their own (no shape, never stepped): Chipmunk applies every
        joint's impulse to both its bodies, and thousands of joints on the space's one static
        body queue up on its velocity (docs/performance.md).

        glass.rigid_friction "per_bead": the rod gets no centre pivot and no gear but one
        PivotJoint per bead, anchored on the rod at the bead's offset, max_force F_i phi (its
        bead's limit, the rod's phi): Chipmunk clamps each pivot's 2D impulse to its disk, a
        Coulomb friction at each bead against that bead's velocity v + w x r_i, isotropic
        because the rod's velocity_func makes each pivot's step isotropic after Chipmunk's
        preStep (chipmunk_kernel.isotropic_pivots: else a sliding bead's friction tilts towards
        the rod's axis). The static body's anchor stays where the bead started: with max_bias 0
        the joint only removes the relative velocity at the rod's anchor (the static body
        neither moves nor turns, so its anchor enters only the position error, whose bias
        max_bias 0 zeroes). The rod keeps its slot among the glass bodies (its limit there:
        the beads' sum; its centre pivot none, _glass_live False)."""
        const, coeff = particle_limits(self.scene, bed.mass, layout.bead_mass)
        nb = self.bed_count
        lever = np.zeros(len(bodies))
        self._per_bead = layout.kind == "rigid" and self.scene.glass.rigid_friction == "per_bead"
        if layout.kind == "rigid":
            self._bead_const, self._bead_coeff = const[nb:].copy(), coeff[nb:].copy()
            const = np.append(const[:nb], const[nb:].sum())
            coeff = np.append(coeff[:nb], coeff[nb:].max(initial=0.0))
            if not self._per_bead:
                lever[-1] = rigid_lever_m(self._rod_offsets)
        idx = np.flatnonzero((const > 0) | (coeff > 0))
        self._glass_idx, self._glass_const, self._glass_coeff = idx, const[idx], coeff[idx]
        self._glass_phi = relax_factor(k_v, self.dt)[idx]
        self._glass_torque_arm = (lever * relax_factor(k_w, self.dt))[idx] / np.maximum(self._glass_phi, 1e-300)
        self.janssen = bool(np.any(self._glass_coeff > 0))
        sb = self.space.static_body
        self._glass_joints = []  # (pivot, gear or None) per body of idx (a per-bead rod: (None, None))
        self._rod_slot = None  # the rod's slot in idx, if it has per-bead pivots
        bead_pivots = []
        for k, (i, arm) in enumerate(zip(idx, self._glass_torque_arm)):
            b = bodies[i]
            if self._per_bead and i == len(bodies) - 1:
                self._rod_slot = k
                for o in self._rod_offsets:
                    pivot = pymunk.PivotJoint(sb, b, tuple(b.local_to_world(tuple(o))), tuple(o))
                    pivot.max_bias = 0.0
                    self.space.add(pivot)
                    bead_pivots.append(pivot)
                self._glass_joints.append((None, None))
                continue
            anchor = pymunk.Body(body_type=pymunk.Body.STATIC)  # its own: see the docstring
            self.space.add(anchor)
            pivot = pymunk.PivotJoint(anchor, b, tuple(b.position), (0.0, 0.0))
            gear = pymunk.GearJoint(anchor, b, 0.0, 1.0) if arm > 0 else None
            for j in (pivot, gear):
                if j is not None:
                    j.max_bias = 0.0
                    self.space.add(j)
            self._glass_joints.append((pivot, gear))
        self._glass_slot = None  # body index -> its slot in _glass_joints (set_frozen)
        self._glass_ptrs = [_ffi.NULL if p is None else p._constraint for p, _ in self._glass_joints]
        self._glass_addr = _addresses(self._glass_ptrs)
        self._glass_live = np.ones(len(idx), dtype=bool)  # the joint is in the space (its grain not frozen)
        if self._rod_slot is not None:
            self._glass_live[self._rod_slot] = False  # no centre pivot: the beads' pivots instead
        gears = [(k, g._constraint) for k, (_, g) in enumerate(self._glass_joints) if g is not None]
        self._gear_slot = np.array([k for k, _ in gears], dtype=np.int64)
        self._gear_addr = _addresses(g for _, g in gears)
        self._bead_joints = bead_pivots
        self._bead_addr = _addresses(p._constraint for p in bead_pivots)
        if bead_pivots:  # Coulomb's direction: the pivots' step made isotropic after each preStep
            rod, addr = bodies[-1], self._bead_addr
            inv_mass, inv_moment, update = 1.0 / rod.mass, 1.0 / rod.moment, pymunk.Body.update_velocity

            def velocity(body, gravity, damping, dt):
                """Chipmunk's velocity update, which it runs after the joints' preStep, then
                chipmunk_kernel.isotropic_pivots on the rod's bead pivots."""
                update(body, gravity, damping, dt)
                isotropic_pivots(addr, inv_mass, inv_moment)

            rod.velocity_func = velocity
        self._rod_phi = float(self._glass_phi[self._rod_slot]) if self._rod_slot is not None else 1.0
        self._bead_limit = self._bead_const * self._rod_phi if self._rod_slot is not None else np.zeros(0)
        self._set_glass_limits(self._glass_const * self._glass_phi, self._bead_limit)

    def _set_glass_limits(self, limits: np.ndarray, bead_limits: np.ndarray | None = None) -> None:
        """Each glass joint's max_force (N; a gear's torque limit: x its arm, m), and a per-bead
        rod's bead pivots' (bead_limits, N; None: as they are), in one compiled loop
        (chipmunk_kernel.set_limits); the joints of frozen grains (not in the space) are left
        as they are: a grain's limit is set anew before each step while it is awake."""
        self._glass_limit = limits  # N, per glass body (the force tally reads the intruder's)
        if bead_limits is not None:
            self._bead_limit = np.ascontiguousarray(bead_limits, float)
        set_limits(
            self._glass_addr,
            self._glass_live,
            np.ascontiguousarray(limits, float),
            self._gear_slot,
            self._gear_addr,
            self._glass_torque_arm,
            self._bead_addr,
            self._bead_limit,
        )

    def glass_limits(self, load_n: np.ndarray) -> np.ndarray:
        """F_max of the glass-friction bodies (N) for contact loads L (N, one per body)."""
        return self._glass_const + self._glass_coeff * load_n[self._glass_idx]

    # -- running ------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        space, dt = self.space, self.dt
        before = self.damped or self.janssen
        tally, ledger = self._tally, self._ledger
        for k in self.freeze_chunks(n):  # n at once unless a freeze rule is attached (base.Engine)
            read = None  # the tally's arbiter read of the last step, reused by the glass update
            for _ in range(k):
                if before:
                    self.apply_wall_damping(read)
                space.step(dt)
                if tally is not None:
                    read = tally.step()
                if ledger is not None:
                    ledger.after()
            self.steps += k
            self.time = self.steps * dt

    def apply_wall_damping(self, read: tuple | None = None) -> None:
        """Set every body's force for the coming step to the exact glass-wall friction
        (see the module docstring), and with the Janssen glass law each joint's limit
        from the last step's contact impulses: the engine's only per-step work besides
        space.step (one batch read of the arbiters, compiled passes over them, the joints
        and the bodies: chipmunk_kernel). read: the last step's arbiters if already read
        (BodyBatch.contacts)."""
        if self.janssen and self._rod_slot is not None:
            touching = self._set_rod_limits(read)
        else:
            touching, impulse = self.batch.contacts(self.janssen, read)
            if self.janssen:
                self._set_glass_limits(self.glass_limits(impulse / self.dt) * self._glass_phi)
        if not self.damped:
            return
        v, f = np.empty((len(self._body_addr), 3)), np.empty((len(self._body_addr), 3))
        damping_forces(self._body_addr, self._inertia, self._gterm, self._lose, touching, self._still, v, f)
        if self._tally is not None:
            self._tally.f_applied[:] = f[self.bed_count :]
        if self._ledger is not None:
            self._ledger.before(v, f)

    def _set_rod_limits(self, read: tuple | None) -> np.ndarray:
        """apply_wall_damping's Janssen update with a per-bead rod: every body's limit as there,
        the rod's beads' from each bead's own load (chipmunk_kernel.rod_bead_loads: the last
        step's arbiters with their contact points, read here unless read holds them, with
        TOTAL_IMPULSE, POINT_A_1, POINT_B_1 as its floats); returns touching."""
        if read is None or read[1] is None or read[1].shape[1] < 6:
            read = self.batch.arbiters(_ARB_FORCE)
        touching, impulse = self.batch.contacts(True, read)
        rod = self.intruder_bodies[0]
        pos = rod.position
        bead_load = np.empty(len(self._rod_offsets))
        rod_bead_loads(read[0], read[1], self.bed_count, pos.x, pos.y, rod.angle, self._rod_offsets, bead_load)
        limits = self.glass_limits(impulse / self.dt) * self._glass_phi
        bead = (self._bead_const + self._bead_coeff * (bead_load / self.dt)) * self._rod_phi
        limits[self._rod_slot] = bead.sum()
        self._set_glass_limits(limits, bead)
        return touching

    # -- the energy ledger -----------------------------------------------------
    _ledger: PymunkLedger | None = None

    def enable_energy_ledger(self) -> None:
        self._ledger = PymunkLedger(self)

    def energy_ledger(self) -> dict:
        if self._ledger is None:
            raise RuntimeError("energy_ledger needs enable_energy_ledger() first")
        spin_bed, spin_intr = self._ledger.spins()
        elastic = None
        if self.layout.kind == "flexible":  # the rotary springs, k dtheta^2 / 2 (the pivots store nothing)
            th = self.batch.get(pb.BodyFields.ANGLE)[self.bed_count :, 0]
            elastic = 0.5 * self.rotary_stiffness * float(np.sum(np.diff(th) ** 2))
        return {
            **self._ledger.book,
            "contacts_normal": None,
            "spin_bed": spin_bed,
            "spin_intruder": spin_intr,
            "elastic": elastic,
        }

    # -- forces on the intruder ----------------------------------------------
    _tally: ForceTally | None = None

    def record_forces(self, on: bool = True) -> None:
        self._tally = ForceTally(self) if on else None

    def read_forces(self) -> IntruderForces:
        if self._tally is None:
            raise RuntimeError("read_forces needs record_forces(True) first")
        return self._tally.read()

    def rod_offsets_at(self, angle: float) -> np.ndarray:
        """A rigid rod's bead offsets from its centre (k, 2) m at this body angle (rad)."""
        c, s = math.cos(angle), math.sin(angle)
        return self._rod_offsets @ np.array([[c, s], [-s, c]])

    def bead_centres(self, pose) -> np.ndarray:
        """A rigid rod's bead centres (k, 2) m from its body pose (angle, x, y, ...)."""
        return self.rod_offsets_at(pose[0]) + (pose[1], pose[2])

    def set_frozen(self, mask: np.ndarray) -> None:
        """Freeze (make static) the bed grains where mask is True, wake the others.

        A woken grain gets back its mass and moment (Chipmunk zeroes them when a
        body turns dynamic) and starts from rest, as it was when frozen."""
        change = np.flatnonzero(mask != self._frozen)
        if len(change) == 0:
            return
        static, dynamic = pymunk.Body.STATIC, pymunk.Body.DYNAMIC
        if self._glass_slot is None:
            self._glass_slot = {int(i): k for k, i in enumerate(self._glass_idx)}
        slot = self._glass_slot
        for i in change:
            b = self.bed_bodies[i]
            k = slot.get(int(i))
            pivot = None if k is None else self._glass_joints[k][0]
            if k is not None:
                self._glass_live[k] = not mask[i]
            if mask[i]:  # a static grain needs no glass
                if pivot is not None:
                    self.space.remove(pivot)
                b.velocity = (0.0, 0.0)
                b.angular_velocity = 0.0
                b.body_type = static
            else:
                m, r = self._bed_mass[i], self._bed_radius[i]
                b.body_type = dynamic
                b.mass = m
                b.moment = pymunk.moment_for_circle(m, 0, r)
                b.velocity = (0.0, 0.0)
                if pivot is not None:  # a woken grain is held where it is now (a joint needs a dynamic body)
                    pivot.anchor_a = tuple(b.position)
                    self.space.add(pivot)
        self._frozen = mask.copy()
        self._still[: self.bed_count] = mask
        self.batch.refresh()

    # -- freezing: the bulk reads of freezing.py's rule ----------------------------
    @property
    def frozen(self) -> np.ndarray:
        return self._frozen.copy()

    def contact_pairs(self):
        """The last step's arbiters as directed rows (i, j, f), f = total impulse / dt (N):
        Chipmunk's total impulse acts on body A (+j) and on body B (-j). Bodies not ours
        (the walls' static body) are j = -1. Arbiters between two static bodies (frozen
        grains, walls) are left out: Chipmunk keeps reporting such arbiters after a body
        turned static, with impulses that drift (docs/model.md), but
        they act on nothing; freezing.HeldContacts holds those contacts instead."""
        buf = self.batch.buf
        buf.clear()
        pb.get_space_arbiters(self.space, _PAIR_IMPULSE, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        f = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 2) / self.dt
        who = self.batch.who(ids)
        a, b = who[0::2], who[1::2]
        static = np.concatenate([self._frozen, np.zeros(self.n_intr_bodies, bool), [True]])  # [-1]: not ours
        live = ~(static[a] & static[b])
        a, b, f = a[live], b[live], f[live]
        return np.concatenate([a, b]), np.concatenate([b, a]), np.concatenate([f, -f])

    def bed_loads(self):
        i, _, f = self.contact_pairs()
        return pair_sums(self.bed_count, i, f)

    def state(self, bed: bool = False) -> State:
        a = self.batch.get(_POSE)  # angle, x, y, vx, vy, w
        nb = self.bed_count
        intr = a[nb:]
        if self.layout.kind == "rigid":
            ang, x, y, vx, vy, w = intr[0]
            off = self.rod_offsets_at(ang)
            pos = off + (x, y)
            vel = np.column_stack([vx - w * off[:, 1], vy + w * off[:, 0]])
            angle = np.full(len(pos), ang)
        else:
            pos = intr[:, 1:3].copy()
            vel = intr[:, 3:5].copy()
            angle = intr[:, 0].copy()
        if bed:
            return State(self.time, self.steps, pos, vel, a[:nb, 1:3].copy(), a[:nb, 3:5].copy(), angle)
        return State(self.time, self.steps, pos, vel, intruder_angle=angle)

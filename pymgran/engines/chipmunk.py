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
solver sees it (one batch read of all velocities and one batch write of all
forces per step; no per-body Python callback). Chipmunk's update is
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

import math

import numpy as np
import pymunk
import pymunk.batch as pb
from pymunk._chipmunk_cffi import lib as _cp

from ..freefall import relax_factor
from ..freezing import pair_sums
from ..glass import particle_limits, rigid_lever_m
from ..intruder import IntruderLayout, rigid_rod_moment, rod_offsets, rotary_spring
from .base import Engine, State

WALL_RADIUS_FACTOR = 0.5  # wall segments are this many bead diameters thick
_VEL = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY
_FORCE = pb.BodyFields.FORCE | pb.BodyFields.TORQUE
_PAIR = pb.ArbiterFields.BODY_A_ID | pb.ArbiterFields.BODY_B_ID
_PAIR_IMPULSE = _PAIR | pb.ArbiterFields.TOTAL_IMPULSE
_POSE = pb.BodyFields.POSITION | pb.BodyFields.ANGLE | pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY


def make_space(numerics, gravity: float) -> pymunk.Space:
    space = pymunk.Space()
    space.gravity = (0.0, -gravity)
    space.iterations = int(numerics.iterations)
    space.collision_slop = float(numerics.collision_slop_m)
    space.collision_bias = float(numerics.collision_bias)
    space.damping = 1.0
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
    segs = [pymunk.Segment(sb, (-rw, -rw), (w + rw, -rw), rw),
            pymunk.Segment(sb, (-rw, -rw), (-rw, h), rw),
            pymunk.Segment(sb, (w + rw, -rw), (w + rw, h), rw)]
    for s in segs:
        s.friction = math.sqrt(cell.wall_friction)
        s.elasticity = math.sqrt(cell.wall_elasticity)
    space.add(*segs)


def add_discs(space, pos, radius, mass, friction, elasticity, group: int = 0):
    """One dynamic body with one circle per disc (the bed, jets, flexible rods).
    friction, elasticity: the same-material pair values (each shape gets the root)."""
    friction, elasticity = math.sqrt(friction), math.sqrt(elasticity)
    bodies = []
    filt = pymunk.ShapeFilter(group=group) if group else None
    for p, r, m in zip(pos, radius, mass):
        b = pymunk.Body(float(m), pymunk.moment_for_circle(float(m), 0, float(r)))
        b.position = (float(p[0]), float(p[1]))
        c = pymunk.Circle(b, float(r))
        c.friction = friction
        c.elasticity = elasticity
        if filt is not None:
            c.filter = filt
        space.add(b, c)
        bodies.append(b)
    return bodies


_STRIDES: dict = {}


def _stride(fields) -> int:
    """Floats per body record of these fields (pymunk builds a layout object per call)."""
    if fields not in _STRIDES:
        _STRIDES[fields] = pb.get_body_layout(fields).float_stride
    return _STRIDES[fields]


class BodyBatch:
    """Bulk access to a fixed list of bodies of a space, in our own order.

    Chipmunk's batch iteration lists the dynamic bodies first, then the static
    ones (the space's own static body, and bed grains while frozen); removing a
    body from the dynamic list reorders it. ``refresh`` re-reads the order by
    body id after any change of body type. ``set`` writes zeros for records that
    are not ours, so it is for velocities only."""

    def __init__(self, space: pymunk.Space, bodies: list[pymunk.Body]):
        self.space = space
        self.buf = pb.Buffer()
        self.ids = np.array([b.id for b in bodies], dtype=np.uintp)
        # body ids are handles (pointer-sized, not a counter): map them by a sorted search
        self._order = np.argsort(self.ids)
        self._sorted_ids = self.ids[self._order]
        self._full = self._out = None
        self.refresh()

    def refresh(self) -> None:
        self.buf.clear()
        pb.get_space_bodies(self.space, pb.BodyFields.BODY_ID, self.buf)
        native = np.frombuffer(self.buf.int_buf(), dtype=np.uintp)
        idx, ours = self._ours(native)
        self.perm = np.empty(len(self.ids), dtype=np.intp)   # perm[j] = native index of our body j
        self.perm[idx] = np.flatnonzero(ours)
        if int(ours.sum()) != len(self.ids):
            raise RuntimeError("a body of this batch is not in the space")
        self.n_native = len(native)
        self._full = None   # the native order changed: rebuild the write buffer (zeros for bodies not ours)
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

    def contacts(self, impulses: bool = False):
        """(touching, impulse) of our bodies in the last step, from one arbiter read:
        which had a contact, and (if asked, else None) the sum of |total impulse| of
        their contacts, N s."""
        self.buf.clear()
        pb.get_space_arbiters(self.space, _PAIR_IMPULSE if impulses else _PAIR, self.buf)
        idx, ours = self._ours(np.frombuffer(self.buf.int_buf(), dtype=np.uintp))
        out = np.zeros(len(self.ids), dtype=bool)
        out[idx] = True
        if not impulses:
            return out, None
        j = np.frombuffer(self.buf.float_buf(), dtype=np.float64).reshape(-1, 2)
        mag = np.repeat(np.hypot(j[:, 0], j[:, 1]), 2)[ours]   # each arbiter loads both its bodies
        # Chipmunk lists the arbiters in its hash set's order, which follows the shapes' memory
        # addresses: sum in a sorted order so that a run repeats bit for bit
        order = np.lexsort((mag, idx))
        return out, np.bincount(idx[order], weights=mag[order], minlength=len(self.ids))

    def _ours(self, ids: np.ndarray):
        """(our indices, mask) of the native body ids that belong to this batch."""
        k = np.minimum(np.searchsorted(self._sorted_ids, ids), len(self.ids) - 1)
        ours = self._sorted_ids[k] == ids
        return self._order[k[ours]], ours

    def set(self, fields, values: np.ndarray) -> None:
        shape = (self.n_native, values.shape[1])
        if self._full is None or self._full.shape != shape:   # one buffer, reused every step
            self._full = np.zeros(shape)
            self._out = pb.Buffer()
            self._out.set_float_buf(self._full.ravel())      # a view: writes to _full reach Chipmunk
        self._full[self.perm] = values
        pb.set_space_bodies(self.space, fields, self._out)


class PymunkEngine(Engine):
    name = "pymunk"
    supports_freezing = True
    computes_frozen_contacts = False   # a frozen grain is a static body: no arbiter with another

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
        self._still = np.zeros(len(bodies), dtype=bool)   # frozen bodies: velocity held at 0
        self.batch = BodyBatch(space, bodies)
        self.n_intr_bodies = len(intr_bodies)
        k_v = np.concatenate([beta_bed / bed.mass, k_v_intr])
        k_w = np.concatenate([np.zeros(self.bed_count), k_w_intr])
        self.damped = bool(np.any(k_v > 0) or np.any(k_w > 0))
        dt = self.dt
        masses = np.array([b.mass for b in bodies])
        moments = np.array([b.moment for b in bodies])
        # F = inertia * (gravity term - v * (1 - D) / dt), per record (vx, vy, w) -> (fx, fy, torque)
        self._inertia = np.column_stack([masses, masses, moments])
        self._lose = np.column_stack([-np.expm1(-k_v * dt), -np.expm1(-k_v * dt), -np.expm1(-k_w * dt)]) / dt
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
            k_w = np.array([lay.bead_beta[0] * (offsets ** 2).sum() / moment])
            return [body], k_v, k_w
        group = 1 if kind == "flexible" else 0
        bodies = add_discs(space, lay.pos, lay.radius, lay.bead_mass, mat.friction, mat.elasticity, group)
        for b, v in zip(bodies, np.broadcast_to(lay.velocity, (len(bodies), 2))):
            b.velocity = (float(v[0]), float(v[1]))
            b.angle = lay.angle
        if kind == "flexible":
            self.joints = self._join_chain(bodies, mat)
        k_v = lay.bead_beta / lay.bead_mass
        return bodies, k_v, np.zeros(len(bodies))

    def _join_chain(self, bodies, mat):
        """A pivot at each contact point plus a damped rotary spring of rest angle 0
        (constants from intruder.rotary_spring, shared with the reference engine)."""
        k, c = rotary_spring(self.scene)
        joints = []
        for a, b in zip(bodies[:-1], bodies[1:]):
            contact = (a.position + b.position) / 2
            pivot = pymunk.PivotJoint(a, b, contact)
            pivot.error_bias = self.scene.pymunk.joint_error_bias
            joints += [pivot, pymunk.DampedRotarySpring(a, b, 0.0, k, c)]
        self.space.add(*joints)
        self.rotary_stiffness, self.rotary_damping = k, c
        return joints

    def _add_glass_friction(self, bodies, bed, layout, k_v, k_w) -> None:
        """Static glass friction (glass.py): a PivotJoint from the static body to each
        body's centre with max_bias 0 and max_force F_max phi (a rigid rod also gets a
        GearJoint, torque limit F_max phi_w rigid_lever_m); phi, phi_w = relax_factor
        of the body's damping rates k_v, k_w: the exact damped slide."""
        const, coeff = particle_limits(self.scene, bed.mass, layout.bead_mass)
        nb = self.bed_count
        lever = np.zeros(len(bodies))
        if layout.kind == "rigid":
            const = np.append(const[:nb], const[nb:].sum())
            coeff = np.append(coeff[:nb], coeff[nb:].max(initial=0.0))
            lever[-1] = rigid_lever_m(self._rod_offsets)
        idx = np.flatnonzero((const > 0) | (coeff > 0))
        self._glass_idx, self._glass_const, self._glass_coeff = idx, const[idx], coeff[idx]
        self._glass_phi = relax_factor(k_v, self.dt)[idx]
        self._glass_torque_arm = (lever * relax_factor(k_w, self.dt))[idx] / np.maximum(self._glass_phi, 1e-300)
        self.janssen = bool(np.any(self._glass_coeff > 0))
        sb = self.space.static_body
        self._glass_joints = []     # (pivot, gear or None) per body of idx
        for i, arm in zip(idx, self._glass_torque_arm):
            b = bodies[i]
            pivot = pymunk.PivotJoint(sb, b, tuple(b.position), (0.0, 0.0))
            gear = pymunk.GearJoint(sb, b, 0.0, 1.0) if arm > 0 else None
            for j in (pivot, gear):
                if j is not None:
                    j.max_bias = 0.0
                    self.space.add(j)
            self._glass_joints.append((pivot, gear))
        self._glass_slot = None   # body index -> its slot in _glass_joints (set_frozen)
        self._glass_ptrs = [p._constraint for p, _ in self._glass_joints]
        self._gear_ptrs = [(k, g._constraint) for k, (_, g) in enumerate(self._glass_joints) if g is not None]
        self._set_glass_limits(self._glass_const * self._glass_phi)

    def _set_glass_limits(self, limits: np.ndarray) -> None:
        """Each glass joint's max_force (N; a gear's torque limit: x its arm, m), through
        Chipmunk's own setter (pymunk's property costs 3x more per call; pymunk < 8)."""
        set_max = _cp.cpConstraintSetMaxForce
        for ptr, f in zip(self._glass_ptrs, limits.tolist()):
            set_max(ptr, f)
        for k, ptr in self._gear_ptrs:
            set_max(ptr, float(limits[k] * self._glass_torque_arm[k]))

    def glass_limits(self, load_n: np.ndarray) -> np.ndarray:
        """F_max of the glass-friction bodies (N) for contact loads L (N, one per body)."""
        return self._glass_const + self._glass_coeff * load_n[self._glass_idx]

    # -- running ------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        space, dt = self.space, self.dt
        before = self.damped or self.janssen
        for k in self.freeze_chunks(n):   # n at once unless a freeze rule is attached (base.Engine)
            for _ in range(k):
                if before:
                    self.apply_wall_damping()
                space.step(dt)
            self.steps += k
            self.time = self.steps * dt

    def apply_wall_damping(self) -> None:
        """Set every body's force for the coming step to the exact glass-wall friction
        (see the module docstring), and with the Janssen glass law each joint's limit
        from the last step's contact impulses: the engine's only per-step work besides
        space.step (one batch read of velocities and arbiters, one batch write)."""
        touching, impulse = self.batch.contacts(self.janssen)
        if self.janssen:
            self._set_glass_limits(self.glass_limits(impulse / self.dt) * self._glass_phi)
        if not self.damped:
            return
        v = self.batch.get(_VEL)        # (vx, vy, w) at the start of the step
        g = self._gterm * ~touching[:, None]
        f = self._inertia * (g - v * self._lose)
        f[self._still] = 0.0
        self.batch.set(_FORCE, f)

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
            if mask[i]:   # a static grain needs no glass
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
                if pivot is not None:   # a woken grain is held where it is now (a joint needs a dynamic body)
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
        turned static, with impulses that drift (measured: 7e-4 N within 5 steps), but
        they act on nothing; freezing.HeldContacts holds those contacts instead."""
        buf = self.batch.buf
        buf.clear()
        pb.get_space_arbiters(self.space, _PAIR_IMPULSE, buf)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uintp)
        f = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 2) / self.dt
        idx, ours = self.batch._ours(ids)
        who = np.full(len(ids), -1, dtype=np.int64)
        who[ours] = idx
        a, b = who[0::2], who[1::2]
        static = np.concatenate([self._frozen, np.zeros(self.n_intr_bodies, bool), [True]])   # [-1]: not ours
        live = ~(static[a] & static[b])
        a, b, f = a[live], b[live], f[live]
        return np.concatenate([a, b]), np.concatenate([b, a]), np.concatenate([f, -f])

    def bed_loads(self):
        i, _, f = self.contact_pairs()
        return pair_sums(self.bed_count, i, f)

    def state(self, bed: bool = False) -> State:
        a = self.batch.get(_POSE)          # angle, x, y, vx, vy, w
        nb = self.bed_count
        intr = a[nb:]
        if self.layout.kind == "rigid":
            ang, x, y, vx, vy, w = intr[0]
            c, s = math.cos(ang), math.sin(ang)
            off = self._rod_offsets @ np.array([[c, s], [-s, c]])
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

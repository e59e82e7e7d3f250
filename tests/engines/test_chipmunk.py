"""The pymunk engine: bodies as built, exact wall damping, no creep."""

import dataclasses
import math

import numpy as np
import pymunk
import pytest
from conftest import small_scene

from pymgran.bed.bed import BedState
from pymgran.engines.chipmunk import _PAIR_IMPULSE, PymunkEngine
from pymgran.engines.chipmunk_kernel import damping_forces
from pymgran.engines.pour import get_bed
from pymgran.model.scene import Cell, Drop, Glass, Intruder, PymunkNumerics, Scene
from pymgran.physics.freefall import damped_velocity
from pymgran.physics.intruder import layout_intruder
from pymgran.physics.magnets import joint_rotary_stiffness
from pymgran.run.observers.guard import chain_drift


def in_empty_cell(intruder, dt=2.5e-4, h=0.5, v0=0.0):
    """An engine with the intruder h above the floor of an empty cell, moving down at v0:
    the viscous glass alone, with its calibrated beta (the static glass part has its own
    tests, tests/model/test_glass.py)."""
    scene = Scene(
        intruder=intruder, pymunk=PymunkNumerics(dt_s=dt), drop=Drop(h0_m=0.0), glass=Glass(law="none")
    ).with_glass_calibration(Glass.law)
    bed = BedState.empty(scene.cell.width_m)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(lay, pos=lay.pos + (0.0, h), velocity=np.array([0.0, -v0]))
    return scene, PymunkEngine(scene, bed, lay)


def lone_bead(dt, h=0.5, v0=0.0):
    return in_empty_cell(Intruder(kind="jet", rows=1, columns=1), dt, h, v0)


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4, 3.7e-5])
def test_damped_fall_is_exact_for_any_dt(dt):
    scene, eng = lone_bead(dt, v0=0.3)
    m = scene.materials.steel.mass_kg
    k = scene.materials.steel.wall_damping_kg_s / m
    assert k > 0
    eng.step(int(round(0.2 / dt)))
    v = -eng.state().intruder_vel[0, 1]
    expect = damped_velocity(0.3, 9.81, k, eng.time)
    assert v == pytest.approx(expect, rel=1e-6)


def test_skipped_fall_gives_the_stepped_velocity():
    """Step a bead through a fall of h0 and compare with the analytic start velocity."""
    dt = 1e-4
    scene, eng = lone_bead(dt, h=0.5)
    lay = layout_intruder(scene.replace(drop=Drop(h0_m=0.15)), BedState.empty(0.25))
    steps = int(round(lay.fall_time_s / dt))
    eng.step(steps)
    # the stepped fall reaches the same time a fraction of a step off: compare at equal time
    v_engine = -eng.state().intruder_vel[0, 1]
    k = scene.materials.steel.wall_damping_kg_s / scene.materials.steel.mass_kg
    v_at = damped_velocity(0.0, 9.81, k, eng.time)
    assert v_engine == pytest.approx(v_at, rel=1e-6)
    assert abs(eng.time - lay.fall_time_s) <= dt
    assert abs(-lay.velocity[0, 1] - v_engine) <= 9.81 * dt * 1.01
    # the distance fallen (symplectic Euler) agrees to O(dt)
    y0 = lone_bead(dt, h=0.5)[1].state().intruder_pos[0, 1]
    assert y0 - eng.state().intruder_pos[0, 1] == pytest.approx(lay.fall_height_m, abs=9.81 * dt * lay.fall_time_s)


def test_rigid_rod_body():
    scene, eng = in_empty_cell(Intruder(kind="rigid", n=15))
    bodies = [b for b in eng.space.bodies]
    assert len(bodies) == 1
    rod = bodies[0]
    assert rod.mass == pytest.approx(15 * 0.48e-3)
    d, m, r = 4.7e-3, 0.48e-3, 2.35e-3
    s = (np.arange(15) - 7) * d
    assert rod.moment == pytest.approx(np.sum(m * s**2) + 15 * 0.4 * m * r * r, rel=1e-12)
    assert len(rod.shapes) == 15
    pos = eng.state().intruder_pos
    assert np.allclose(np.diff(pos[:, 1]), d) and np.allclose(pos[:, 0], pos[0, 0])


def test_flexible_rod_joints_and_self_collision_of_non_neighbours():
    scene, eng = in_empty_cell(Intruder(kind="flexible", n=10))
    pivots = [c for c in eng.space.constraints if isinstance(c, pymunk.PivotJoint)]
    springs = [c for c in eng.space.constraints if isinstance(c, pymunk.DampedRotarySpring)]
    assert len(pivots) == 9 and len(springs) == 9
    k = joint_rotary_stiffness(4.7e-3, 1.3)
    assert all(s.stiffness == pytest.approx(k) and s.rest_angle == 0 for s in springs)
    assert sum(b.mass for b in eng.space.bodies) == pytest.approx(10 * 0.48e-3)
    # the joined neighbours never collide (collide_bodies False), no filter group
    assert not any(c.collide_bodies for c in pivots + springs)
    assert {s.filter.group for b in eng.space.bodies for s in b.shapes} == {0}
    # touching beads of one rod produce no contact: after a step nothing has pushed them apart
    eng.step(10)
    gaps = np.linalg.norm(np.diff(eng.state().intruder_pos, axis=0), axis=1)
    assert np.allclose(gaps, 4.7e-3, rtol=1e-3)
    # a bead folded onto its neighbour's neighbour is in contact with it (a chain cannot
    # pass through itself)
    rod = eng.intruder_bodies
    b0, b2 = rod[0], rod[2]
    b2.position = b0.position + (0.6 * 4.7e-3, 0.0)
    eng.space.step(eng.dt)
    touching = set()
    b0.each_arbiter(lambda arb: touching.update(s.body for s in arb.shapes))
    assert b2 in touching and rod[1] not in touching


def test_joint_check_reads_the_pivots_anchors_on_a_bent_rod():
    # lay the rod out kinked by 40 deg at every joint, pivots intact: the guard's
    # chain_drift must equal the gap between each PivotJoint's two world anchors
    # (the engine's own convention), and stay ~0 while the centres sit 6 % closer (2 R cos 20 deg)
    scene, eng = in_empty_cell(Intruder(kind="flexible", n=6), dt=1e-4)
    pivots = [c for c in eng.space.constraints if isinstance(c, pymunk.PivotJoint)]
    beads = [pivots[0].a] + [j.b for j in pivots]
    r = 4.7e-3 / 2
    x = np.array(beads[0].position)
    for i, b in enumerate(beads):
        th = math.radians(40.0) * i
        u = r * np.array([-math.sin(th), math.cos(th)])
        if i:
            x = x + u
        b.position, b.angle = tuple(x), th
        x = x + u
    eng.batch.refresh()
    eng.step(5)
    st = eng.state()
    direct = max(abs(j.a.local_to_world(j.anchor_a) - j.b.local_to_world(j.anchor_b)) for j in pivots) / (2 * r)
    f, _ = chain_drift(st.intruder_pos, st.intruder_angle, r)
    assert f == pytest.approx(direct, rel=1e-6, abs=1e-9)
    centre_gap = np.linalg.norm(np.diff(st.intruder_pos, axis=0), axis=1) / (2 * r)
    # the springs start to straighten the kinks; the centres are still > 4 % closer than d
    assert centre_gap.max() < 0.96 and f < 1e-3


def test_jet_beads_touch_and_are_loose():
    scene, eng = in_empty_cell(Intruder(kind="jet", rows=4, columns=3))
    assert len(eng.space.bodies) == 12 and not eng.space.constraints
    p = eng.state().intruder_pos
    dist = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(12)
    assert dist.min() == pytest.approx(4.7e-3, rel=1e-5) and dist.min() >= 4.7e-3


@pytest.mark.slow
def test_a_resting_steel_bead_does_not_creep_into_the_bed():
    """The 260:1 heavy-on-light case. A steel bead set down on the bed first sinks
    a few centimetres (the bed is very light: ~6 Pa of lithostatic pressure at
    3 cm); once it has stopped, it must not keep creeping down through the bed
    by solver error: with the default settings it sinks less than 1.5 mm over
    the following second (measured: 0.3-0.5 mm for 10 to 100 iterations)."""
    scene = small_scene("jet", n=1, h0=0.0, width=0.06, depth=0.05)
    bed = get_bed(scene)
    eng = PymunkEngine(scene, bed, layout_intruder(scene, bed))
    eng.step(int(1.0 / eng.dt))  # sinks in and stops
    y0 = eng.state().intruder_pos[0, 1]
    assert bed.surface_y - y0 > 0.005  # it did go in
    eng.step(int(1.0 / eng.dt))
    assert y0 - eng.state().intruder_pos[0, 1] < 1.5e-3


def test_engine_step_follows_the_impact_speed():
    slow = small_scene("jet", n=1, h0=0.05).replace(pymunk=PymunkNumerics(iterations=30))  # dt automatic
    fast = slow.replace(drop=Drop(h0_m=2.0), cell=Cell(width_m=0.08, height_m=2.5))
    for scene in (slow, fast):
        bed = get_bed(scene)
        lay = layout_intruder(scene, bed)
        eng = PymunkEngine(scene, bed, lay)
        v = lay.max_speed
        assert eng.dt == pytest.approx(min(1e-4, 0.075 * lay.radius[0] / v))
    assert eng.dt < 8e-5  # 2 m: ~2.3 m/s at impact (the wall damping caps the fall speed near m g / beta)


@pytest.fixture(scope="module")
def loaded_bed():
    """The small rigid-rod scene a few ms after impact: a bed with contacts of many sizes."""
    scene = small_scene()
    bed = get_bed(scene)
    eng = PymunkEngine(scene, bed, layout_intruder(scene, bed))
    eng.step(60)
    return eng


def test_contact_loads_do_not_depend_on_the_arbiters_order(loaded_bed):
    """Each body's load is the sum of |J| over its arbiters in ascending order (bit for bit the
    sum of the arbiters sorted by body and |J|), whatever order and side the arbiters come in."""
    batch = loaded_bed.batch
    who, rec = batch.arbiters(_PAIR_IMPULSE)
    touching, load = batch.contacts(True, (who, rec))
    pairs = who.reshape(-1, 2)
    assert np.bincount(pairs[pairs >= 0], minlength=len(batch.ids)).max() >= 4  # bodies with several contacts
    mag = np.repeat(np.hypot(rec[:, 0], rec[:, 1]), 2)
    ours = who >= 0
    order = np.lexsort((mag[ours], who[ours]))
    expect = np.bincount(who[ours][order], weights=mag[ours][order], minlength=len(batch.ids))
    assert np.array_equal(load, expect) and np.array_equal(touching, np.bincount(who[ours], minlength=len(load)) > 0)
    rng = np.random.default_rng(1)
    for _ in range(5):
        p = rng.permutation(len(rec))
        flip = rng.random(len(rec)) < 0.5  # A and B swapped: the same contact
        pw = np.where(flip[:, None], pairs[p][:, ::-1], pairs[p]).ravel()
        t2, l2 = batch.contacts(True, (pw, rec[p].copy()))
        assert np.array_equal(l2, load) and np.array_equal(t2, touching)


def test_body_ids_map_to_the_batch_order(loaded_bed):
    batch = loaded_bed.batch
    rng = np.random.default_rng(2)
    p = rng.permutation(len(batch.ids))
    others = np.array([loaded_bed.space.static_body.id, 16, 2**60 + 32], dtype=np.uintp)
    assert np.array_equal(batch.who(batch.ids[p]), p)
    assert np.array_equal(batch.who(others), [-1, -1, -1])


def test_glass_limits_reach_the_joints_of_awake_bodies_only():
    """_set_glass_limits writes every glass pivot's max_force (and the rod's gear: x its arm);
    a frozen grain's pivot, out of the space, keeps the value it had (the rod's friction at its centre)."""
    from pymgran.model.scene import Glass

    scene = small_scene().replace(glass=Glass(rigid_friction="centre"))
    bed = get_bed(scene)
    eng = PymunkEngine(scene, bed, layout_intruder(scene, bed))
    pivots = [p for p, _ in eng._glass_joints]
    gears = [(k, g) for k, (_, g) in enumerate(eng._glass_joints) if g is not None]
    assert len(gears) == 1 and len(pivots) == eng.bed_count + 1
    first = np.linspace(1.0, 2.0, len(pivots))
    eng._set_glass_limits(first)
    mask = np.zeros(eng.bed_count, dtype=bool)
    mask[::3] = True
    eng.set_frozen(mask)
    second = first + 10.0
    eng._set_glass_limits(second)
    frozen = np.zeros(len(pivots), dtype=bool)
    frozen[eng._glass_idx < eng.bed_count] = mask[eng._glass_idx[eng._glass_idx < eng.bed_count]]
    got = np.array([p.max_force for p in pivots])
    assert np.array_equal(got, np.where(frozen, first, second))
    k, gear = gears[0]
    assert gear.max_force == second[k] * eng._glass_torque_arm[k]
    eng.set_frozen(np.zeros(eng.bed_count, dtype=bool))
    eng._set_glass_limits(first)
    assert np.array_equal([p.max_force for p in pivots], first)


def test_damping_forces_read_and_write_the_bodies(loaded_bed):
    """The compiled pass reads each body's velocity and writes numpy's formula bit for bit as
    its force and torque (as pymunk's getters see them)."""
    eng = loaded_bed
    bodies = eng.bed_bodies + eng.intruder_bodies
    rng = np.random.default_rng(3)
    v0 = np.array([(*b.velocity, b.angular_velocity) for b in bodies])
    w = rng.normal(size=len(bodies))
    for b, x in zip(bodies, w):
        b.angular_velocity = x  # a spin of every body, not only of the few that turn
    touching, still = rng.random(len(bodies)) < 0.5, rng.random(len(bodies)) < 0.2
    v, f = np.empty((len(bodies), 3)), np.empty((len(bodies), 3))
    damping_forces(eng._body_addr, eng._inertia, eng._gterm, eng._lose, touching, still, v, f)
    expect_v = np.column_stack([v0[:, :2], w])
    expect = eng._inertia * (eng._gterm * ~touching[:, None] - expect_v * eng._lose)
    expect[still] = 0.0
    got = np.array([(*b.force, b.torque) for b in bodies])
    assert np.array_equal(v, expect_v) and np.array_equal(f, expect) and np.array_equal(got, expect)
    for b, x in zip(bodies, v0[:, 2]):
        b.angular_velocity = x


@pytest.mark.parametrize("field", ["BODY_V", "BODY_W", "BODY_F", "BODY_T", "CONSTRAINT_MAX_FORCE"])
def test_layout_check_catches_a_wrong_field_position(monkeypatch, field):
    from pymgran.engines import chipmunk, chipmunk_kernel

    chipmunk.check_layout.__wrapped__()  # the positions in use pass
    monkeypatch.setattr(chipmunk_kernel, field, getattr(chipmunk_kernel, field) + 1)
    with pytest.raises(RuntimeError, match="layout"):
        chipmunk.check_layout.__wrapped__()

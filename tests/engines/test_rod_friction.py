"""Per-bead glass friction on a rigid rod (glass.rigid_friction = "per_bead"), both engines,
against the rigid body's equations of motion with Coulomb friction F_i at each bead.

A rod of 15 EPS-material beads (constant law: F_i = eps m g per bead) in an empty cell,
far from walls and floor, so that the glass and gravity are its only forces:
  M dV/dt = -sum_i F_i u_i / |u_i| - B V - M g y,   u_i = V + w z x r_i,
  I dw/dt = -sum_i r_i x F_i u_i / |u_i| - beta sum_i |r_i|^2 w
(B = sum beta_i, the viscous glass), solved by scipy's DOP853 at rtol 1e-11.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pymgran.bed.bed import BedState
from pymgran.cli import build_scene, make_parser
from pymgran.engines import make_engine
from pymgran.engines.chipmunk_kernel import rod_bead_loads
from pymgran.engines.reference_kernel import (
    RB_ANGLE,
    RB_GLASS_FMAX,
    RB_INV_INERTIA,
    RB_INV_MASS,
    RB_KICK_V,
    rod_coulomb,
)
from pymgran.model.glass import rigid_lever_m
from pymgran.model.naming import run_name
from pymgran.model.scene import Drop, Glass, Intruder, PymunkNumerics, Scene, SceneError
from pymgran.physics.intruder import layout_intruder, rigid_rod_moment, rod_offsets

ENGINES = ["pymunk", "reference"]
N = 15


def rod_in_space(engine, rigid_friction, v0=(0.0, 0.0), w0=0.0, wf=2.0, n=N):
    """An engine with a horizontal rod of n EPS-material beads 0.4 m above the floor of an empty
    cell (constant glass law, F_i = wf m g per bead), moving at v0 (m/s) and turning at w0 (rad/s)."""
    scene = Scene(
        intruder=Intruder(kind="rigid", n=n, tilt_deg=90.0, material="eps"),
        drop=Drop(h0_m=0.0),
        engine=engine,
        glass=Glass(law="constant", weight_fraction=wf, rigid_friction=rigid_friction),
        pymunk=PymunkNumerics(dt_s=1e-4),
    )
    bed = BedState.empty(scene.cell.width_m)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(lay, pos=lay.pos + (0.0, 0.4), velocity=np.array(v0, float))
    eng = make_engine(scene, bed, lay)
    if engine == "pymunk":
        eng.intruder_bodies[0].angular_velocity = w0
    else:
        eng.set_rigid_omega(w0)
    return scene, eng


def rod_motion(eng):
    """(V (2,) m/s, w rad/s) of the rod from its beads' velocities."""
    st = eng.state()
    v = st.intruder_vel.mean(axis=0)
    r = st.intruder_pos - st.intruder_pos.mean(axis=0)
    dv = st.intruder_vel - v
    return v, float(np.sum(r[:, 0] * dv[:, 1] - r[:, 1] * dv[:, 0]) / np.sum(r**2))


def rod_constants(scene, eng):
    """(bead offsets (k, 2) m, bead mass kg, moment I kg m^2, F per bead N, beta per bead kg/s)."""
    mat = scene.intruder_material
    off = rod_offsets(eng.layout.count, mat.diameter_m)
    m = float(eng.layout.bead_mass[0])
    return (
        off,
        m,
        rigid_rod_moment(m, mat.radius_m, off),
        scene.glass.weight_fraction * m * scene.drop.gravity_m_s2,
        float(eng.layout.bead_beta[0]),
    )


def per_bead_ode(scene, eng, v0, w0, t_end):
    """The rigid body's motion under Coulomb friction F_i at each bead (module docstring): dense solution
    of (x, y, Vx, Vy, theta, w)."""
    off, m, inertia, f, beta = rod_constants(scene, eng)
    k = len(off)
    mass, g = k * m, scene.drop.gravity_m_s2

    def rhs(t, y):
        _, _, vx, vy, th, w = y
        c, s = math.cos(th), math.sin(th)
        rx, ry = c * off[:, 0] - s * off[:, 1], s * off[:, 0] + c * off[:, 1]
        ux, uy = vx - w * ry, vy + w * rx
        un = np.hypot(ux, uy)
        fx, fy = -f * ux / un, -f * uy / un
        torque = np.sum(rx * fy - ry * fx) - beta * np.sum(rx**2 + ry**2) * w
        return [vx, vy, (fx.sum() - k * beta * vx) / mass, (fy.sum() - k * beta * vy) / mass - g, w, torque / inertia]

    th0 = float(eng.state().intruder_angle[0])
    return solve_ivp(
        rhs, (0.0, t_end), [0.0, 0.0, v0[0], v0[1], th0, w0], method="DOP853", rtol=1e-11, atol=1e-13, dense_output=True
    ).sol


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("v0, w0", [((0.3, 0.0), 15.0), ((0.15, 0.2), -10.0)])
def test_sliding_turning_rod_follows_the_per_bead_coulomb_ode(engine, v0, w0):
    """w(t) and V(t) at 2, 4, 6, 8 ms (before any bead stops) within 1 % of the ODE (measured: w within
    0.12 % for pymunk at dt 1e-4 s, 0.02 % for the reference; V within 0.07 % of |V0|). A bead friction
    tilted from -u_i towards the rod's axis, Chipmunk's own PivotJoint iteration (without
    chipmunk_kernel.isotropic_pivots), was off by 3.5 % at 2 ms and 16 % at 8 ms in the first case."""
    scene, eng = rod_in_space(engine, "per_bead", v0, w0)
    sol = per_bead_ode(scene, eng, v0, w0, 0.0085)
    for t in (0.002, 0.004, 0.006, 0.008):
        eng.step(int(round(t / eng.dt)) - eng.steps)
        v, w = rod_motion(eng)
        y = sol(eng.time)
        assert w == pytest.approx(y[5], rel=0.01), (t, w, y[5])
        assert v == pytest.approx(y[2:4], rel=0.01, abs=0.01 * math.hypot(*v0)), (t, v, y[2:4])


@pytest.mark.parametrize("engine", ENGINES)
def test_fast_axial_slide_keeps_its_spin_per_bead_not_at_the_centre(engine):
    """A rod sliding along its axis at V = 0.5 m/s with a spin w = 2 rad/s (w r_max / V = 0.13).
    centre: the torque limit F_tot lever = F sum |r_i| whatever V, dw/dt = -F sum |r_i| / I;
    per_bead: each bead's friction is nearly along V, its torque F_i r_i (w r_i / V), so
    dw/dt = -F sum r_i^2 w / (V I): 10.6 x slower for N = 15. Mean rates over the first 1 ms within
    5 % of these (the spin's share of |u_i| and V's own slowing are 2 % effects), their ratio > 5."""
    v0, w0, span = 0.5, 2.0, 1e-3
    rate = {}
    for rf in ("centre", "per_bead"):
        scene, eng = rod_in_space(engine, rf, (v0, 0.0), w0)
        eng.step(int(round(span / eng.dt)))
        rate[rf] = (w0 - rod_motion(eng)[1]) / eng.time
    off, m, inertia, f, beta = rod_constants(scene, eng)
    r = np.hypot(off[:, 0], off[:, 1])
    viscous = beta * np.sum(r**2) * w0 / inertia
    centre = f * r.sum() / inertia + viscous
    per_bead = f * np.sum(r**2) * w0 / (v0 * inertia) + viscous
    assert f * r.sum() == pytest.approx(N * f * rigid_lever_m(off), rel=1e-12)  # the centre's limit, per bead
    assert rate["centre"] == pytest.approx(centre, rel=0.05)
    assert rate["per_bead"] == pytest.approx(per_bead, rel=0.05)
    assert rate["centre"] / rate["per_bead"] > 5.0


@pytest.mark.parametrize("engine", ENGINES)
def test_spinning_rod_stops_by_the_per_bead_torque_limit(engine):
    """Turning about its centre (V = 0) every bead slides across the rod: the torque is F sum |r_i|
    (the centre bead, r = 0, feels none) plus the viscous -beta sum r_i^2 w, the centre stays put, and
    the rod stops where I dw/dt = -T - k_w I w stops (18 ms: 180 pymunk steps): 1 % on the angle
    turned. eps = 20: the centre bead alone holds the rod's weight (> N = 15)."""
    w0 = 150.0
    scene, eng = rod_in_space(engine, "per_bead", w0=w0, wf=20.0)
    off, m, inertia, f, beta = rod_constants(scene, eng)
    r = np.hypot(off[:, 0], off[:, 1])
    a, k = f * r.sum() / inertia, beta * np.sum(r**2) / inertia
    t_stop = math.log(1 + k * w0 / a) / k
    turn = (w0 + a / k) * (-math.expm1(-k * t_stop)) / k - a * t_stop / k
    th0, c0 = float(eng.state().intruder_angle[0]), eng.state().intruder_pos.mean(axis=0)
    eng.step(int(round((t_stop + 0.01) / eng.dt)))
    st = eng.state()
    assert float(st.intruder_angle[0]) - th0 == pytest.approx(turn, rel=0.01)
    assert np.abs(st.intruder_pos.mean(axis=0) - c0).max() < 1e-9
    assert abs(rod_motion(eng)[1]) < 1e-9


@pytest.mark.parametrize("engine", ENGINES)
def test_energy_ledger_books_the_per_bead_glass(engine):
    """A sliding, turning rod's lost energy (kinetic, with the beads' own spin, plus potential) over 6 ms
    is what the energy ledger books as glass, viscous plus static: 0.2 % (measured: pymunk 0.07 %, as
    with the centre rule; the reference 0.004 %)."""
    scene, eng = rod_in_space(engine, "per_bead", (0.3, 0.1), 12.0)
    eng.enable_energy_ledger()
    m, g = eng.layout.bead_mass, scene.drop.gravity_m_s2

    def energy():
        st = eng.state()
        return float(
            (0.5 * m * (st.intruder_vel**2).sum(axis=1) + m * g * st.intruder_pos[:, 1]).sum()
            + eng.energy_ledger()["spin_intruder"]
        )

    e0 = energy()
    eng.step(int(round(0.006 / eng.dt)))
    book = eng.energy_ledger()
    assert book["glass_static_intruder"] > 0.9 * (e0 - energy())
    assert book["glass_viscous_intruder"] + book["glass_static_intruder"] == pytest.approx(e0 - energy(), rel=2e-3)


def test_reference_projection_holds_a_torque_below_sum_f_r_and_turns_above():
    """rod_coulomb on the reference engine's own rod (its beads' limits, offsets, mass, moment, kick):
    the trial spin a torque T gives over a half kick, w_t = T kick / I, is stopped for T <= F sum |r_i|
    (0.98 of it: |w'| < 1e-12 w_t) and left at (T - F sum |r_i|) kick / I above (1.02 and 3 x: 1e-9),
    the centre never set moving."""
    scene, eng = rod_in_space("reference", "per_bead", wf=100.0)
    p, rigid = eng.particles, eng.rigid
    rb = rigid.body
    off, m, inertia, f, beta = rod_constants(scene, eng)
    limit = f * np.hypot(off[:, 0], off[:, 1]).sum()
    kick = rb[RB_KICK_V]
    for frac in (0.98, 1.02, 3.0):
        wt = frac * limit * kick * rb[RB_INV_INERTIA]
        vx, vy, w = rod_coulomb(
            0.0,
            0.0,
            wt,
            rb[RB_ANGLE],
            rigid.offsets,
            p.glass_const,
            p.glass_per_load,
            p.load,
            rigid.first,
            rb[RB_INV_MASS],
            rb[RB_INV_INERTIA],
            kick,
        )
        expect = max(frac - 1.0, 0.0) * limit * kick * rb[RB_INV_INERTIA]
        assert abs(vx) + abs(vy) < 1e-12 * wt * np.abs(off).max()  # next to the ends' speed w_t r_max
        if frac < 1:
            assert abs(w) < 1e-12 * wt
        else:
            assert w == pytest.approx(expect, rel=1e-9)
    assert rb[RB_INV_INERTIA] == pytest.approx(1.0 / inertia, rel=1e-12)


def with_torque(eng, torque):
    """Make a pymunk engine add a constant torque (N m) to its rod in every step (after the glass damping
    has set the rod's force and torque for the step)."""
    body, apply = eng.intruder_bodies[0], eng.apply_wall_damping

    def damping_and_torque(read=None):
        apply(read)
        body.torque += torque

    assert eng.damped  # else step() would not call apply_wall_damping
    eng.apply_wall_damping = damping_and_torque


@pytest.mark.parametrize("frac", [0.95, 1.05, 1.5])
def test_pymunk_rod_holds_a_torque_below_sum_f_r_and_turns_above(frac):
    """A rod at rest hung on the glass (eps = 100: its centre bead alone holds its weight) under a
    constant torque T: below F sum |r_i| it stays still (angle within 1e-9 rad over 20 ms), above it
    turns at dw/dt = (T - F sum |r_i|) / I less the viscous k_w w (2 %)."""
    scene, eng = rod_in_space("pymunk", "per_bead", wf=100.0)
    off, m, inertia, f, beta = rod_constants(scene, eng)
    r = np.hypot(off[:, 0], off[:, 1])
    limit = f * r.sum()
    with_torque(eng, frac * limit)
    body = eng.intruder_bodies[0]
    th0, c0 = body.angle, np.array(body.position)
    eng.step(200)
    k = beta * np.sum(r**2) / inertia
    if frac < 1:
        assert abs(body.angle - th0) < 1e-9 and abs(body.angular_velocity) < 1e-9
    else:
        expect = (frac - 1.0) * limit / inertia * -math.expm1(-k * eng.time) / k
        assert body.angular_velocity == pytest.approx(expect, rel=0.02)
    assert np.abs(np.array(body.position) - c0).max() < 1e-9


def test_pymunk_static_anchor_of_a_bead_pivot_does_not_matter():
    """With max_bias 0 a glass pivot removes only the rod's velocity at its own anchor: moving the static
    body's anchors (where the beads started) by 0.1 m leaves a sliding, turning rod's steps bit for bit."""
    runs = []
    for shift in (0.0, 0.1):
        _, eng = rod_in_space("pymunk", "per_bead", (0.3, 0.1), 12.0)
        for j in eng._bead_joints:
            j.anchor_a = (j.anchor_a[0] + shift, j.anchor_a[1] - shift)
        eng.step(50)
        b = eng.intruder_bodies[0]
        runs.append(np.array([*b.position, b.angle, *b.velocity, b.angular_velocity]))
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("engine", ENGINES)
def test_per_bead_janssen_loads_are_each_beads_own(engine):
    """A horizontal steel rod lying on the floor (janssen law): each bead's limit is mu tilt_sine
    times its own contact load, its floor contact, and their sum is the rod's F_max, between the rod's
    weight's and 1 / (1 - mu tilt_sine) of it (the glass locks the floor's first compression: measured
    1.5-2 % over, as with the centre rule). The reference's Hertz contacts share the weight equally
    (1e-6); Chipmunk's impulses on a rigid body's five floor contacts are a statically indeterminate
    share (measured 0.47-1.96 m g per bead), so there only each bead's is checked to be its own (> 0)."""
    scene = Scene(
        intruder=Intruder(kind="rigid", n=5, tilt_deg=90.0),
        drop=Drop(h0_m=0.0),
        engine=engine,
        glass=Glass(law="janssen", rigid_friction="per_bead"),
        pymunk=PymunkNumerics(dt_s=1e-4),
    )
    bed = BedState.empty(scene.cell.width_m)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(lay, pos=lay.pos + (0.0, lay.radius[0] - lay.pos[:, 1].min()))
    eng = make_engine(scene, bed, lay)
    eng.step(int(round(0.03 / eng.dt)))
    m, g = float(eng.layout.bead_mass[0]), scene.drop.gravity_m_s2
    coeff = scene.intruder_material.glass_friction * scene.glass.tilt_sine
    if engine == "pymunk":
        bead = eng._bead_limit / eng._rod_phi
        assert eng._glass_limit[eng._rod_slot] == pytest.approx(eng._bead_limit.sum(), rel=1e-12)
    else:
        p, first = eng.particles, eng.rigid.first
        sl = slice(first, first + 5)
        bead = p.glass_const[sl] + p.glass_per_load[sl] * p.load[sl]
        assert eng.rigid.body[RB_GLASS_FMAX] == pytest.approx(bead.sum(), rel=1e-12)
    if engine == "reference":
        assert bead == pytest.approx(np.full(5, bead.mean()), rel=1e-6)
    assert np.all(bead > 0.1 * coeff * m * g)
    assert coeff * m * g <= bead.mean() <= coeff * m * g / (1 - coeff)


def test_rod_bead_loads_take_each_contact_to_its_nearest_bead():
    """chipmunk_kernel.rod_bead_loads on made-up arbiters of a rod of 4 turned by 0.7 rad: each contact
    point (on the rod's side, body A or B) goes to the bead nearest it, |J| summed per bead, other
    bodies' arbiters left out; the same bits for the arbiters in any order."""
    off = rod_offsets(4, 0.01)
    x, y, angle = 0.2, 0.3, 0.7
    c, s = math.cos(angle), math.sin(angle)
    centres = off @ np.array([[c, s], [-s, c]]) + (x, y)
    rng = np.random.default_rng(1)
    rows, who, expect = [], [], np.zeros(4)
    for a in range(40):
        q = int(rng.integers(4))
        direction = rng.normal(size=2)
        point = centres[q] + 0.005 * direction / np.linalg.norm(direction)  # on bead q's surface
        j = rng.normal(size=2) * 1e-6
        side = int(rng.integers(3))  # 0: the rod is body A, 1: B, 2: neither (another pair)
        other = np.zeros(2) + 9.0
        rows.append([*j, *(point if side == 0 else other), *(point if side == 1 else other)])
        who += [7, 3] if side == 0 else [3, 7] if side == 1 else [3, 5]
        if side < 2:
            expect[q] += math.hypot(*j)
    rec, who = np.array(rows), np.array(who, np.int64)
    load = np.empty(4)
    rod_bead_loads(who, rec, 7, x, y, angle, off, load)
    assert load == pytest.approx(expect, rel=1e-12)
    perm = rng.permutation(len(rec))
    again = np.empty(4)
    rod_bead_loads(who.reshape(-1, 2)[perm].ravel(), rec[perm], 7, x, y, angle, off, again)
    assert np.array_equal(load, again)


def test_rigid_friction_is_a_scene_field_with_its_word_and_flag():
    """Validated (one line naming the field and the values), JSON round trip, run name word
    "centre" (the default, per_bead, adds none), pymunk run --rigid-friction."""
    with pytest.raises(SceneError, match=r"^glass.rigid_friction must be one of centre, per_bead, got 'tip'$"):
        Glass(rigid_friction="tip")
    s = Scene(glass=Glass(rigid_friction="centre"))
    assert Scene.from_json(s.to_json()) == s and Scene.from_dict(s.to_dict()).glass.rigid_friction == "centre"
    assert Scene().glass.rigid_friction == "per_bead"
    assert run_name(s) == "rigid15_h15cm_seed0_pymunk_centre" and run_name(Scene()) == "rigid15_h15cm_seed0_pymunk"
    args = make_parser().parse_args(["run", "--rigid-friction", "centre"])
    assert build_scene(args).glass.rigid_friction == "centre"
    assert build_scene(make_parser().parse_args(["run"])).glass.rigid_friction == "per_bead"
    with pytest.raises(SystemExit):
        make_parser().parse_args(["run", "--rigid-friction", "tip"])

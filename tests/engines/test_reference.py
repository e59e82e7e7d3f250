"""The Hertz / velocity-Verlet reference engine, tested through the engine itself."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

from pymgran.bed.bed import BedState
from pymgran.engines.reference import ReferenceEngine, clock_step
from pymgran.model.scene import Drop, Glass, Intruder, ReferenceNumerics, Scene, SceneError
from pymgran.physics import contact, material_map
from pymgran.physics.freefall import damped_distance, damped_velocity
from pymgran.physics.intruder import layout_intruder, rigid_rod_moment, rod_offsets

STEEL_NO_BETA = None


def undamped(scene):
    """The scene with every wall damping beta = 0."""
    m = scene.materials
    mats = dataclasses.replace(
        m, **{k: dataclasses.replace(getattr(m, k), wall_damping_kg_s=0.0) for k in ("eps", "steel", "magnet")}
    )
    return scene.replace(materials=mats)


def empty_cell_engine(intruder, *, pos=None, vel=None, h=0.5, g=9.81, beta=True, **numerics):
    """A reference engine with only the intruder in an empty cell, lowest point h above the floor;
    no static glass friction (glass.law none), so that the contact law is checked alone."""
    scene = Scene(
        intruder=intruder,
        drop=Drop(h0_m=0.0, gravity_m_s2=g),
        engine="reference",
        reference=ReferenceNumerics(**numerics),
        glass=Glass(law="none"),
    )
    if not beta:
        scene = undamped(scene)
    bed = BedState.empty(scene.cell.width_m)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(
        lay,
        pos=lay.pos + (0.0, h) if pos is None else np.asarray(pos, float),
        velocity=np.zeros(2) if vel is None else np.asarray(vel, float),
    )
    return scene, ReferenceEngine(scene, bed, lay)


# --------------------------------------------------------------------- binary Hertz collision
def steel_pair():
    s = Scene().materials.steel
    m_star = contact.effective_mass(s.mass_kg, s.mass_kg)
    r_star = contact.effective_radius(s.radius_m, s.radius_m)
    e_star = contact.effective_modulus(s.youngs_pa, s.poisson, s.youngs_pa, s.poisson)
    return s, m_star, r_star, e_star, contact.hertz_stiffness(e_star, r_star)


def head_on(v, alpha=0.0, steps_per_tc=1000, beta=False):
    """Two steel beads side by side (a 1 x 2 jet) colliding head-on at relative speed v.

    Returns per-step arrays t, overlap, kinetic + elastic energy (+ m g y), and the engine."""
    s, m_star, r_star, e_star, k_n = steel_pair()
    t_c = contact.hertz_contact_time(m_star, r_star, e_star, v)
    dt = t_c / steps_per_tc
    x0 = Scene().cell.width_m / 2
    gap = 20 * v * dt
    pos = [[x0 - s.radius_m - gap / 2, 0.5], [x0 + s.radius_m + gap / 2, 0.5]]
    vel = [[v / 2, 0.0], [-v / 2, 0.0]]
    scene, eng = empty_cell_engine(
        Intruder(kind="jet", rows=1, columns=2), pos=pos, vel=vel, beta=beta, dt_s=dt, alpha_kg_s=alpha
    )
    g, m = scene.drop.gravity_m_s2, s.mass_kg
    n = int(3 * steps_per_tc)
    ts, ov, en = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)

    def sample(i):
        st = eng.state()
        d = 2 * s.radius_m - np.linalg.norm(st.intruder_pos[1] - st.intruder_pos[0])
        ts[i], ov[i] = st.t, d
        ke = 0.5 * m * np.sum(st.intruder_vel**2)
        en[i] = ke + 0.4 * k_n * max(d, 0.0) ** 2.5 + m * g * st.intruder_pos[:, 1].sum()

    sample(0)
    for i in range(1, n + 1):
        eng.step(1)
        sample(i)
    return ts, ov, en, eng, dict(t_c=t_c, m_star=m_star, r_star=r_star, e_star=e_star, k_n=k_n, dt=dt)


def crossing_times(t, ov):
    """Interpolated times where the overlap turns positive and back to <= 0."""
    inside = np.flatnonzero(ov > 0)
    a, b = inside[0], inside[-1]
    t_in = t[a - 1] + (t[a] - t[a - 1]) * (0 - ov[a - 1]) / (ov[a] - ov[a - 1])
    t_out = t[b] + (t[b + 1] - t[b]) * (ov[b]) / (ov[b] - ov[b + 1])
    return t_in, t_out


@pytest.mark.parametrize("v", [0.3, 2.0])
def test_binary_hertz_collision_through_the_engine(v):
    t, ov, en, eng, th = head_on(v, steps_per_tc=2000)
    t_in, t_out = crossing_times(t, ov)
    duration = t_out - t_in
    theory = 2.87 * (th["m_star"] ** 2 / (th["r_star"] * th["e_star"] ** 2 * v)) ** 0.2
    assert duration == pytest.approx(theory, rel=1e-2)
    assert duration == pytest.approx(th["t_c"], rel=2e-3)  # the exact constant 2.8683
    dmax = contact.hertz_max_overlap(th["m_star"], th["r_star"], th["e_star"], v)
    assert ov.max() == pytest.approx(dmax, rel=1e-2)
    # energy (kinetic + Hertz + gravity) with alpha = beta = 0, relative to the collision's energy
    ke0 = 0.5 * th["m_star"] * v * v  # 2 * (1/2) m (v/2)^2 with m = 2 m*
    drift = np.max(np.abs(en - en[0])) / ke0
    assert drift < 1e-6
    vel = eng.state().intruder_vel
    ke1 = 0.5 * 2 * th["m_star"] * np.sum(vel[:, 0] ** 2)
    assert ke1 == pytest.approx(ke0, rel=1e-6)  # all kinetic again after the contact
    assert vel[0, 0] == pytest.approx(-v / 2, rel=1e-6)


def test_restitution_falls_with_alpha_and_rises_with_speed():
    def e_of(v, alpha):
        t, ov, en, eng, th = head_on(v, alpha=alpha, steps_per_tc=200)
        vel = eng.state().intruder_vel
        return (vel[1, 0] - vel[0, 0]) / v, th

    es = [e_of(1.0, a)[0] for a in (0.0, 0.5, 2.0, 5.0)]
    assert es[0] == pytest.approx(1.0, abs=1e-6)
    assert all(a > b for a, b in zip(es, es[1:])) and es[-1] > 0
    e_slow, th = e_of(0.3, 2.0)
    e_fast, _ = e_of(3.0, 2.0)
    assert e_slow < e_of(1.0, 2.0)[0] < e_fast
    # and the engine's e agrees with the converged binary collision of contact.py
    assert e_fast == pytest.approx(contact.restitution(th["m_star"], th["k_n"], 2.0, 3.0), abs=1e-2)


def test_material_map_round_trip_and_e_of_v():
    scene = Scene(intruder=Intruder(kind="jet", rows=3, columns=1))
    pairs = material_map.pair_models(scene)
    assert set(pairs) == set(material_map.PAIRS)
    for p in pairs.values():
        assert p.restitution_at(scene.reference.restitution_speed_m_s) == pytest.approx(p.restitution, abs=1e-5)
        assert p.restitution_at(0.2) < p.restitution < p.restitution_at(3.0)
    # reverse: reference dashpots -> pymunk elasticities (the geometric-mean rule holds for these)
    back = material_map.pymunk_elasticities(pairs)
    assert back["eps"] == pytest.approx(scene.materials.eps.elasticity, abs=1e-4)
    assert back["intruder"] == pytest.approx(scene.materials.steel.elasticity, abs=1e-3)
    assert back["wall"] == pytest.approx(scene.cell.wall_elasticity, abs=1e-3)
    # a rigid rod: no intruder-intruder contact; a flexible chain of more than two: its
    # non-neighbours touch when it folds (engines/neighbours.py)
    assert "intruder-intruder" not in material_map.pair_models(Scene(intruder=Intruder(kind="rigid", n=5)))
    assert "intruder-intruder" not in material_map.pair_models(Scene(intruder=Intruder(kind="flexible", n=2)))
    assert "intruder-intruder" in material_map.pair_models(Scene(intruder=Intruder(kind="flexible", n=5)))


# --------------------------------------------------------------------- time step
def test_default_dt_from_the_stiffest_pair_and_warning_above_the_bound():
    scene, eng = empty_cell_engine(Intruder(kind="jet", rows=3, columns=1))
    assert eng.stiffest_pair == "intruder-intruder"  # steel-steel
    p = eng.pairs["intruder-intruder"]
    assert eng.dt == pytest.approx(p.contact_time() / 20, rel=1e-12)
    assert p.v_max >= math.sqrt(2 * 9.81 * 0.5)
    with pytest.warns(RuntimeWarning, match=r"above the stability bound .* s"):
        empty_cell_engine(Intruder(kind="jet", rows=3, columns=1), dt_s=1e-4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        empty_cell_engine(Intruder(kind="jet", rows=3, columns=1), dt_s=0.5 * eng.stability_bound)
    with pytest.raises(SceneError, match="reference.steps_per_contact"):
        ReferenceNumerics(steps_per_contact=2)
    with pytest.raises(SceneError, match="reference.friction"):
        ReferenceNumerics(friction="yes")


def one_grain_engine(bead_pos, bead_vel, grain_pos, **numerics):
    """A steel bead and one EPS grain, frictionless, undamped (alpha = beta = 0, no glass), in a
    cell whose gravity is negligible (1e-6 m/s^2): a bed, so that the adaptive step has its
    steady pairs (EPS-EPS, EPS-wall, steel-EPS) and the steel-wall pair to check for reach."""
    scene = undamped(
        Scene(
            intruder=Intruder(kind="jet", rows=1, columns=1),
            drop=Drop(h0_m=0.0, gravity_m_s2=1e-6),
            engine="reference",
            glass=Glass(law="none"),
            reference=ReferenceNumerics(friction=False, alpha_kg_s=0.0, **numerics),
        )
    )
    eps, w = scene.materials.eps, scene.cell.width_m
    bed = BedState(
        np.array([grain_pos], float), np.array([eps.radius_m]), np.array([eps.mass_kg]), 0.0, 0.0, (0.0, w, 0.0)
    )
    lay = layout_intruder(scene, BedState.empty(w))
    lay = dataclasses.replace(lay, pos=np.array([bead_pos], float), velocity=np.array(bead_vel, float))
    return scene, ReferenceEngine(scene, bed, lay)


def run_to_the_wall(**numerics):
    """The bead 2.65 mm from the right wall at 1 m/s towards it, to and back from the wall, one clock
    step at a time: (engine, kernel steps per clock step, the bead's wall overlap after each, m)."""
    scene, eng = one_grain_engine([0.245, 0.05], [1.0, 0.0], [0.1, 0.05], **numerics)
    r, w = eng.layout.radius[0], scene.cell.width_m
    m, overlap = [], []
    for _ in range(int(round(0.016 / eng.dt))):
        eng.step(1)
        m.append(eng.integrator_steps - sum(m))
        overlap.append(eng.state().intruder_pos[0, 0] + r - w)
    return eng, np.array(m), np.array(overlap)


def test_adaptive_step_shortens_before_the_bead_reaches_the_wall():
    eng, m, overlap = run_to_the_wall()
    wall = eng.pairs["intruder-wall"].contact_time() / 20
    steady = min(eng.pairs[k].contact_time() for k in ("eps-eps", "eps-wall", "intruder-eps")) / 20
    assert eng.dt == pytest.approx(steady, rel=1e-12) and eng.dt > 3 * wall  # the clock step: steady pairs'
    touching = np.flatnonzero(overlap > 0)
    first = touching[0]
    assert first > 100 and m[0] == 1  # far from the wall: one kernel step per clock step
    # every kernel step while the bead touches the wall, and in the clock step before, is at most
    # the steel-wall pair's step
    assert np.all(eng.dt / m[first - 1 : touching[-1] + 1] <= wall * (1 + 1e-12))
    assert m[-1] == 1  # back out of reach: the long step again
    assert eng.dt_range == pytest.approx((eng.dt / m.max(), eng.dt), rel=1e-12)
    assert eng.time == pytest.approx(len(m) * eng.dt, rel=1e-12) and eng.integrator_steps == m.sum()
    vel = eng.state().intruder_vel[0]
    assert vel[0] == pytest.approx(-1.0, rel=1e-5)  # elastic: all kinetic again


def test_clock_step_gives_up_the_smaller_fraction():
    # a fine pair 3.6x faster: the steady step, fine mode at steady / 4 (6 % short of fine)
    assert clock_step(3.372, 0.931) == 3.372
    # 5.2x faster (steel-steel): 5 fine steps, the steady mode 3 % short, the fine one exact
    assert clock_step(3.372, 0.652) == pytest.approx(5 * 0.652, rel=1e-12)
    assert clock_step(3.372, 4.0) == 3.372 and clock_step(3.372, math.inf) == 3.372


def test_explicit_dt_is_not_adapted():
    eng, m, overlap = run_to_the_wall(dt_s=3e-6)
    assert overlap.max() > 0 and np.all(m == 1)  # through the wall contact at the one step
    assert eng.dt == 3e-6 and eng.dt_range == (3e-6, 3e-6) and eng.integrator_steps == eng.steps


def test_energy_is_conserved_across_step_changes_in_a_collision():
    """A frictionless, undamped steel-EPS collision at 1 m/s with the kernel step switched between
    dt and dt / 4 at every clock step. Velocity Verlet at step h conserves a shadow energy that
    differs from the energy by at most (omega h)^2 / 4 of the collision energy (harmonic oscillator;
    omega: the Hertz contact's tangent frequency at its deepest overlap); a change of h between
    two full steps keeps the error within the larger h's bound."""
    v = 1.0
    r_s = Scene().materials.steel.radius_m
    r_e = Scene().materials.eps.radius_m
    scene, eng = one_grain_engine([0.1 - r_s - r_e - 2e-5, 0.05], [v, 0.0], [0.1, 0.05])
    pair = eng.pairs["intruder-eps"]
    eng.adaptive = False  # the switches made here: the bead is far from the walls
    m_s, m_e = eng.layout.bead_mass[0], scene.materials.eps.mass_kg

    def energy():
        st = eng.state(bed=True)
        d = r_s + r_e - np.linalg.norm(st.intruder_pos[0] - st.bed_pos[0])
        ke = 0.5 * m_s * np.sum(st.intruder_vel**2) + 0.5 * m_e * np.sum(st.bed_vel**2)
        return ke + 0.4 * pair.k_n * max(d, 0.0) ** 2.5, d

    e0, _ = energy()
    en, ov = [], []
    for k in range(300):
        eng._set_substeps(4 if k % 2 else 1)
        eng.step(1)
        e, d = energy()
        en.append(e)
        ov.append(d)
    ov = np.array(ov)
    assert (ov > 0).sum() > 10 and ov[-1] < 0  # through the whole contact
    assert eng.dt_range == pytest.approx((eng.dt / 4, eng.dt), rel=1e-12)
    omega = math.sqrt(1.5 * pair.k_n * math.sqrt(ov.max()) / pair.m_star)
    bound = (omega * eng.dt) ** 2 / 4 * 0.5 * pair.m_star * v * v
    assert np.max(np.abs(np.array(en) - e0)) < bound


# --------------------------------------------------------------------- wall damping, walls
@pytest.mark.parametrize("dt", [1e-3, 2.5e-4, 1e-6])
def test_damped_fall_matches_the_analytic_solution(dt):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 1 ms is above the steel-glass bound; the bead never lands
        scene, eng = empty_cell_engine(Intruder(kind="jet", rows=1, columns=1), vel=[0.0, -0.3], dt_s=dt)
    m = scene.materials.steel.mass_kg
    k = scene.materials.steel.wall_damping_kg_s / m
    assert k > 0
    y0 = eng.state().intruder_pos[0, 1]
    steps = int(round(0.05 / dt))
    eng.step(steps)
    v = -eng.state().intruder_vel[0, 1]
    assert v == pytest.approx(damped_velocity(0.3, 9.81, k, eng.time), rel=1e-9)
    fallen = y0 - eng.state().intruder_pos[0, 1]
    exact = 0.3 * (-math.expm1(-k * eng.time)) / k + damped_distance(9.81, k, eng.time)
    assert fallen == pytest.approx(exact, abs=2 * 9.81 * dt * eng.time + 1e-12)


def test_rigid_rod_of_one_bead_falls_like_a_loose_bead():
    """N = 1 rigid: one body whose spin is zero (no lever arm), not 0/0."""
    scene, eng = empty_cell_engine(Intruder(kind="rigid", n=1), vel=[0.0, -0.3])
    assert eng.rigid_body()["omega"] == 0.0
    k = scene.intruder_material.wall_damping_kg_s / scene.intruder.rigid_bead_mass_kg
    eng.step(int(round(0.05 / eng.dt)))
    v = -eng.state().intruder_vel[0, 1]
    assert v == pytest.approx(damped_velocity(0.3, 9.81, k, eng.time), rel=1e-9)


def test_bead_rests_on_the_floor_with_the_hertz_overlap():
    scene, eng = empty_cell_engine(Intruder(kind="jet", rows=1, columns=1), h=1e-4)
    eng.step(int(0.2 / eng.dt))
    st = eng.state()
    s = scene.materials.steel
    wall = eng.pairs["intruder-wall"]
    static = (s.mass_kg * 9.81 / wall.k_n) ** (2 / 3)
    assert st.intruder_pos[0, 1] == pytest.approx(s.radius_m - static, abs=0.05 * static)
    assert abs(st.intruder_vel[0, 1]) < 1e-4


# --------------------------------------------------------------------- rods
def test_rigid_rod_in_free_flight_keeps_its_momenta():
    n, d = 5, 4.7e-3
    intr = Intruder(kind="rigid", n=n, tilt_deg=20.0)
    scene0 = Scene(intruder=intr, drop=Drop(h0_m=0.0))
    lay = layout_intruder(scene0, BedState.empty(0.25))
    com = lay.pos.mean(axis=0) + (0, 0.4)
    omega, V = 30.0, np.array([0.2, 0.5])
    r = lay.pos - lay.pos.mean(axis=0)
    vel = V + omega * np.column_stack([-r[:, 1], r[:, 0]])
    scene, eng = empty_cell_engine(intr, pos=r + com, vel=vel, beta=False)
    body = eng.rigid_body()
    m_bead = scene.intruder.rigid_bead_mass_kg
    assert body["mass"] == pytest.approx(n * m_bead)
    assert body["moment"] == pytest.approx(rigid_rod_moment(m_bead, d / 2, rod_offsets(n, d)))
    assert body["omega"] == pytest.approx(omega) and np.allclose(body["v"], V)
    eng.step(20000)
    b = eng.rigid_body()
    g = scene.drop.gravity_m_s2
    assert np.allclose(b["v"], V + (0, -g * eng.time), rtol=0, atol=1e-12)  # P = P0 + M g t
    assert b["omega"] == pytest.approx(omega, rel=1e-12)  # L = I omega
    assert b["angle"] == pytest.approx(lay.angle + omega * eng.time, rel=1e-9)
    st = eng.state()
    gaps = np.linalg.norm(np.diff(st.intruder_pos, axis=0), axis=1)
    assert np.allclose(gaps, d, rtol=1e-12)
    # bead 0 is the tip; bead velocities are those of the rigid motion
    rr = st.intruder_pos - b["x"]
    assert np.allclose(st.intruder_vel, b["v"] + b["omega"] * np.column_stack([-rr[:, 1], rr[:, 0]]))


def test_rigid_rod_wall_damping_of_rotation_is_exact():
    intr = Intruder(kind="rigid", n=5)
    scene0 = Scene(intruder=intr, drop=Drop(h0_m=0.0))
    lay = layout_intruder(scene0, BedState.empty(0.25))
    r = lay.pos - lay.pos.mean(axis=0)
    vel = 10.0 * np.column_stack([-r[:, 1], r[:, 0]])
    scene, eng = empty_cell_engine(intr, pos=r + (0.125, 0.5), vel=vel)
    b = eng.rigid_body()
    beta = scene.materials.steel.wall_damping_kg_s
    k_w = beta * (rod_offsets(5, 4.7e-3) ** 2).sum() / b["moment"]
    eng.step(50000)
    assert eng.rigid_body()["omega"] == pytest.approx(10.0 * math.exp(-k_w * eng.time), rel=1e-9)


def straightness(pos):
    """Largest distance of a bead from the tip-tail line."""
    a, b = pos[0], pos[-1]
    u = (b - a) / np.linalg.norm(b - a)
    rel = pos - a
    return float(np.max(np.abs(rel[:, 0] * u[1] - rel[:, 1] * u[0])))


def test_bent_flexible_rod_springs_back_straight():
    n, d = 5, 4.7e-3
    intr = Intruder(kind="flexible", n=n)
    lay = layout_intruder(Scene(intruder=intr, drop=Drop(h0_m=0.0)), BedState.empty(0.25))
    vel = np.zeros((n, 2))
    vel[n // 2, 0] = 0.5  # kick the middle bead sideways
    scene, eng = empty_cell_engine(intr, pos=lay.pos + (0, 0.5), vel=vel, g=1e-6)
    peak = 0.0
    for _ in range(100):
        eng.step(int(2e-3 / eng.dt))
        st = eng.state()
        peak = max(peak, straightness(st.intruder_pos))
        gaps = np.linalg.norm(np.diff(st.intruder_pos, axis=0), axis=1)
        assert np.allclose(gaps, d, rtol=1e-3)  # the bonds hold the beads at their contact points
    assert peak > 0.1 * d  # it did bend
    assert straightness(eng.state().intruder_pos) < 0.02 * peak
    ang = eng.angles()
    assert np.ptp(ang) < 0.02 * peak / d
    # momentum conserved (no gravity to speak of, no walls touched): the kick's momentum
    p = (eng.state().intruder_vel * lay.bead_mass[:, None]).sum(axis=0)
    beta = scene.materials.magnet.wall_damping_kg_s
    k = beta / scene.materials.magnet.mass_kg
    assert p[0] == pytest.approx(0.5 * lay.bead_mass[0] * math.exp(-k * eng.time), rel=1e-6)


# --------------------------------------------------------------------- determinism, bed
@pytest.mark.parametrize("law, max_moved_d", [("none", 0.1), ("janssen", 1.0)])
def test_same_seed_same_numbers_and_a_frictional_bed_stays_put(law, max_moved_d):
    """A pymunk bed (settled with friction) run by the reference with friction: after
    the reference has relaxed pymunk's overlaps it stays put; and it is deterministic.
    Under the Janssen glass (beta ~ 0) the bulk is held (median < 0.01 d) but a grain
    that relaxing left unsupported falls freely into its gap (measured: 4 of ~290
    grains, at most 0.85 d in 0.03 s, against 0.06 d with the viscous glass)."""
    from conftest import small_scene

    from pymgran.engines.pour import get_bed

    scene = small_scene("jet", n=1, h0=0.05, seed=3)
    scene = scene.replace(
        engine="reference", reference=ReferenceNumerics(friction=True), glass=Glass(law=law)
    ).with_glass_calibration(Glass.law)
    bed = get_bed(scene)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(lay, pos=lay.pos + (0, 0.3), velocity=np.zeros(2))  # far above: no impact
    runs = []
    for _ in range(2):
        eng = ReferenceEngine(scene, bed, lay)
        start = eng.bed_start
        eng.step(int(0.03 / eng.dt))
        runs.append(eng.state(bed=True))
    assert np.array_equal(runs[0].bed_pos, runs[1].bed_pos)
    assert np.array_equal(runs[0].intruder_pos, runs[1].intruder_pos)
    d = 4.7e-3
    assert np.max(np.linalg.norm(start - bed.pos, axis=1)) < 0.25 * d  # relaxing moved grains a little
    moved = np.linalg.norm(runs[0].bed_pos - start, axis=1)
    assert np.max(moved) < max_moved_d * d and np.median(moved) < 0.01 * d  # and then it stays
    if law == "none":
        assert np.max(np.abs(runs[0].bed_vel)) < 0.02


def test_flexible_rod_turning_rigidly_keeps_its_energy():
    """A straight flexible rod spinning as one rigid body in free flight (no gravity, no
    glass damping): its bonds' gaps stay closed, so their dashpots do no work and the
    kinetic energy (beads' translation + spin) is kept, within 2e-5 over a turn of 1 rad
    (measured 1.3e-6, from the first half step; a sign slip in the dashpot's gap velocity
    lost 2.9e-4 and growing)."""
    n, omega = 5, 20.0
    intr = Intruder(kind="flexible", n=n)
    lay = layout_intruder(Scene(intruder=intr, drop=Drop(h0_m=0.0)), BedState.empty(0.25))
    pos = lay.pos + (0, 0.5)
    r = pos - pos.mean(axis=0)
    vel = omega * np.column_stack([-r[:, 1], r[:, 0]])
    scene, eng = empty_cell_engine(intr, pos=pos, vel=vel, g=1e-6, beta=False)
    p = eng.particles
    p.omega[:] = omega  # each bead spins with the rod

    def energy():
        ke = 0.5 * float(np.sum(lay.bead_mass * np.sum(eng.state().intruder_vel ** 2, axis=1)))
        return ke + 0.5 * float(np.sum(p.omega**2 / p.inv_inertia))

    e0 = energy()
    eng.step(int(0.05 / eng.dt))
    assert float(np.ptp(eng.angles())) < 0.01  # still straight
    assert float(np.mean(eng.angles())) == pytest.approx(omega * eng.time, rel=0.02)
    assert energy() == pytest.approx(e0, rel=2e-5)

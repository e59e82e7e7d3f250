"""One contract, both engines: the same test body run on pymunk and on the reference.

Each engine is built by engines.make_engine from the same Scene (only
``engine`` differs) and the same intruder layout, and is judged by the same
numbers: free fall, a bead resting on the floor, two beads bouncing on it, a
tilted rigid rod and a flexible chain toppling over on the floor, a bead
entering a small bed.
"""

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import small_scene

from pymgran.bed.bed import BedState
from pymgran.engines import REGISTRY, Engine, State, engine_class, make_engine
from pymgran.engines.pour import get_bed
from pymgran.model.scene import ENGINES as ENGINE_NAMES
from pymgran.model.scene import Drop, Glass, Intruder, Scene
from pymgran.physics import energy
from pymgran.physics.freefall import damped_velocity
from pymgran.physics.intruder import layout_intruder

ENGINES = ["pymunk", "reference"]


def build(engine, intruder, h, v0=0.0, **scene):
    """An engine with the intruder's lowest point h above the floor of an empty cell."""
    scene = Scene(intruder=intruder, drop=Drop(h0_m=0.0), engine=engine, **scene)
    bed = BedState.empty(scene.cell.width_m)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(
        lay, pos=lay.pos + (0.0, h - lay.pos[:, 1].min() + lay.radius[0]), velocity=np.array([0.0, -v0])
    )
    return scene, make_engine(scene, bed, lay)


def run_for(eng, seconds, every=None):
    """Step for `seconds`; return the states sampled every `every` seconds."""
    states = [eng.state()]
    every = seconds if every is None else every
    per = max(1, int(round(every / eng.dt)))
    while eng.time < seconds - 0.5 * eng.dt:
        eng.step(min(per, int(round((seconds - eng.time) / eng.dt))) or 1)
        states.append(eng.state())
    return states


@pytest.mark.parametrize("engine", ENGINES)
def test_interface(engine):
    scene, eng = build(engine, Intruder(kind="rigid", n=5), 0.3)
    assert eng.name == engine and eng.bed_count == 0 and eng.dt > 0
    eng.step(3)
    assert eng.steps == 3 and eng.time == pytest.approx(3 * eng.dt)
    st = eng.state(bed=True)
    assert isinstance(st, State) and st.intruder_pos.shape == (5, 2) and st.intruder_vel.shape == (5, 2)
    assert st.bed_pos.shape == (0, 2)
    assert np.all(np.diff(st.intruder_pos[:, 1]) > 0)  # bead 0 is the tip (lowest)


@pytest.mark.parametrize("engine", ENGINES)
def test_free_fall(engine):
    scene, eng = build(engine, Intruder(kind="jet", rows=1, columns=1), 0.6, v0=0.2)
    m = scene.materials.steel.mass_kg
    k = scene.materials.steel.wall_damping_kg_s / m
    run_for(eng, 0.2)
    v = -eng.state().intruder_vel[0, 1]
    assert v == pytest.approx(damped_velocity(0.2, scene.drop.gravity_m_s2, k, eng.time), rel=1e-6)


@pytest.mark.parametrize("engine", ENGINES)
def test_bead_resting_on_the_floor(engine):
    scene, eng = build(engine, Intruder(kind="jet", rows=1, columns=1), 1e-4)
    r = scene.materials.steel.radius_m
    states = run_for(eng, 0.5, every=0.01)
    st = states[-1]
    assert st.intruder_pos[0, 1] == pytest.approx(r, abs=5e-5)
    assert np.abs(st.intruder_vel).max() < 1e-3
    assert st.intruder_pos[0, 0] == pytest.approx(scene.cell.width_m / 2, abs=1e-9)


@pytest.mark.parametrize("engine", ENGINES)
def test_two_bead_bounce(engine):
    """A 2 x 1 jet falls 2 cm onto the floor: the lower bead bounces off the floor
    and into the upper one, no energy is created, the beads never interpenetrate
    and come to rest stacked."""
    scene, eng = build(engine, Intruder(kind="jet", rows=2, columns=1), 0.02)
    r = scene.materials.steel.radius_m
    y_top0 = eng.state().intruder_pos[1, 1]
    states = run_for(eng, 1.0, every=2e-4)
    pos = np.array([s.intruder_pos for s in states])
    vel = np.array([s.intruder_vel for s in states])
    gap = pos[:, 1, 1] - pos[:, 0, 1] - 2 * r
    # overlaps: pymunk's impulses let a bead travel into the other for ~one step
    # (v dt = 0.16 mm at 2.5e-4 s); the reference's Hertz overlap is ~1 um
    assert gap.min() > -0.15 * r
    assert pos[:, :, 1].min() > r - 0.15 * r
    assert vel[:, 0, 1].max() > 0.1  # the lower bead bounced up
    assert vel[:, 1, 1].max() > 0.05  # and pushed the upper one up
    hit = np.argmax(vel[:, 0, 1] > 0)
    assert pos[hit:, 1, 1].max() < y_top0  # neither rises to its release height
    assert np.allclose(pos[:, :, 0], scene.cell.width_m / 2, atol=1e-9)
    assert pos[-1, 0, 1] == pytest.approx(r, abs=5e-5)
    assert pos[-1, 1, 1] == pytest.approx(3 * r, abs=1e-4)
    assert np.abs(vel[-1]).max() < 1e-3


def test_registry_and_interface_declarations():
    assert ENGINE_NAMES is REGISTRY  # what a Scene accepts
    for name in REGISTRY:
        cls = engine_class(name)
        assert issubclass(cls, Engine) and cls.name == name
    assert engine_class("pymunk").supports_freezing and engine_class("reference").supports_freezing
    # pymunk's frozen grains are static bodies (no contacts among them); the reference computes them
    assert not engine_class("pymunk").computes_frozen_contacts and engine_class("reference").computes_frozen_contacts
    assert engine_class("pymunk").stability_bound == math.inf
    with pytest.raises(ValueError, match="^engine must be one of pymunk, reference"):
        engine_class("box2d")


@pytest.mark.parametrize("glass", ["none", "janssen"])
@pytest.mark.parametrize("kind", ["rigid", "flexible"])
@pytest.mark.parametrize("engine", ENGINES)
def test_tilted_rod_falls_topples_and_lies_on_the_floor(engine, kind, glass):
    """A 5-bead rod tilted 30 deg (tip lowest, to the right of the tail) falls 1 cm:
    no rotation in free fall, then it turns about its tip (the angle grows, as
    the torque of its weight about the tip says) until it lies on the floor, tip on
    the right; a flexible chain does so with its joints intact and ends straight."""
    scene, eng = build(engine, Intruder(kind=kind, n=5, tilt_deg=30.0), 0.01, glass=Glass(law=glass))
    d, r = scene.intruder_material.diameter_m, scene.intruder_material.radius_m
    t_hit = math.sqrt(2 * 0.01 / scene.drop.gravity_m_s2)
    states = run_for(eng, 0.4, every=0.005)
    t = np.array([s.t for s in states])
    ang = np.degrees([s.intruder_angle for s in states])  # (samples, beads)
    pos = np.array([s.intruder_pos for s in states])
    falling = t < 0.9 * t_hit
    assert np.allclose(ang[falling], 30.0, atol=1e-6)  # no spin in free flight
    assert ang[~falling].max() > 80.0 and ang.min() > 30.0 - 1.0  # it turned the right way
    last = states[-1]
    assert np.allclose(np.degrees(last.intruder_angle), 90.0, atol=1.0)
    assert np.allclose(last.intruder_pos[:, 1], r, atol=2e-3 * r)  # every bead on the floor
    assert np.all(np.diff(last.intruder_pos[:, 0]) < 0)  # tip (bead 0) on the right
    assert np.abs(last.intruder_vel[:, 1]).max() < 1e-3  # at rest on it (it may still slide)
    gaps = np.linalg.norm(np.diff(pos, axis=1), axis=2)  # centre distances of neighbours
    assert np.all(np.abs(gaps / d - 1.0) < 0.01)  # rigid; or the chain's joints held


@pytest.mark.parametrize("engine", ENGINES)
def test_bead_enters_a_small_bed(engine):
    """A steel bead dropped 5 cm onto a ~200-grain bed: it goes in, every grain stays
    in the cell, no energy is made, the states carry the bed."""
    scene = small_scene("jet", n=1, h0=0.05).replace(engine=engine)
    bed = get_bed(scene)
    eng = make_engine(scene, bed, layout_intruder(scene, bed))
    assert eng.bed_count == len(bed.radius)
    steel = scene.intruder_material
    g = scene.drop.gravity_m_s2

    def total(st):
        return energy.mechanical(st, np.array([steel.mass_kg]), bed.mass, g)

    s0 = eng.state(bed=True)
    assert s0.bed_pos.shape == s0.bed_vel.shape == (len(bed.radius), 2)
    e0 = total(s0)
    tol = energy.default_tolerance(e0["intruder_kinetic"], steel.mass_kg + bed.mass.sum(), g)
    rise = []
    for _ in range(8):  # 80 ms, sampled every 10 ms
        eng.step(int(round(0.01 / eng.dt)))
        st = eng.state(bed=True)
        rise.append(total(st)["total"] - e0["total"])
    assert np.all(np.isfinite(st.bed_pos)) and np.all(np.isfinite(st.intruder_pos))
    assert bed.surface_y - st.intruder_pos[0, 1] > 0.01  # it went in by more than 1 cm
    r = bed.radius
    assert np.all(st.bed_pos[:, 0] > r * 0.9) and np.all(st.bed_pos[:, 0] < scene.cell.width_m - 0.9 * r)
    assert np.all(st.bed_pos[:, 1] > 0.9 * r)
    assert max(rise) < tol and rise[-1] < 0  # no energy made; the drop's is spent


def test_the_interface_imports_no_engine():
    """engines/base.py and the registry load no engine module (no import cycle back to base)."""
    code = (
        "import sys, pymgran.engines, pymgran.engines.base; "
        "print(sorted(m for m in sys.modules if m.startswith('pymgran.engines.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['pymgran.engines.base']"


@pytest.mark.slow
def test_a_folding_flexible_rod_does_not_pass_through_itself():
    """The rod of 15 from H0 = 0.15 m into the plain-poured 8 x 8 cm bed of seed 4 folds on
    itself in pymunk at a glass friction coefficient of 0.453 (two beads that are not
    neighbours come within 0.99 d; of seeds 0-13 the only one that folds this tightly
    there, 2026-12-24; at 0.5 it was seed 9): the bed and the constant are pinned, since
    the fold, not the calibration, is under test. When a chain's beads never collided, a
    bead of a folding rod went into another by 144 % of a radius and the guard stopped the
    run. Now the run ends at rest and no two beads of the rod that are not neighbours come
    closer than 0.9 d. (The reference's rule: tests/engines/test_neighbours.py.)"""
    import dataclasses

    engine = "pymunk"
    from pymgran import api
    from pymgran.model.scene import Bed, Cell, RunControl

    scene = Scene(
        intruder=Intruder(kind="flexible", n=15),
        drop=Drop(h0_m=0.15),
        engine=engine,
        cell=Cell(width_m=0.08),
        bed=Bed(depth_m=0.08, seed=4, pour_glass=False),
        run=RunControl(t_max_s=2.0, rest_window_s=0.1, rest_displacement_m=5e-4),
    )
    m = scene.materials
    pinned = {k: dataclasses.replace(getattr(m, k), glass_friction=0.453) for k in ("eps", "steel", "magnet")}
    scene = scene.replace(materials=dataclasses.replace(m, **pinned))
    run = api.run(scene)
    assert run.result["stop_reason"] == "rest"
    d = scene.intruder_material.diameter_m
    i, j = np.triu_indices(15, 2)
    gap = np.hypot(*(run.pos[:, j] - run.pos[:, i]).transpose(2, 0, 1)) / d
    assert 0.9 < gap.min() < 1.1  # it folded onto itself, and did not pass through

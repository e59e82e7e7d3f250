"""The forces on the intruder (Engine.record_forces / read_forces) on both engines,
against analytic cases and Newton's second law:

- at rest on the floor of an empty cell (bead, rigid and flexible rod lying flat, a
  3 x 1 column): the contacts carry the weight (glass none, to 1e-6), or the contacts
  and the static glass friction together do (janssen), the glass within its Coulomb limit;
- a rigid rod tilted 80 deg dropped on its tip: until the tail lands only the tip bead
  is pushed, and the contact torque about the centre of mass (force x lever arm + the
  bead's own moment) is the rod's rate of change of angular momentum, I d omega / dt;
- a bead entering a small bed: the momentum it gains is the impulse of the recorded
  forces and gravity (glass none: nothing else acts on it).
Tolerances are stated where they are asserted.
"""

import dataclasses
import os
import sys

import numpy as np
import pytest

from pymgran.bed.bed import BedState
from pymgran.engines import make_engine
from pymgran.engines.pour import get_bed
from pymgran.model.scene import Drop, Glass, Intruder, Scene
from pymgran.physics.forces import torque_about
from pymgran.physics.intruder import layout_intruder, rigid_rod_moment, rod_offsets

sys.path.insert(0, os.path.dirname(os.path.dirname(__file__)))
from conftest import small_scene  # noqa: E402

ENGINES = ["pymunk", "reference"]
G = 9.81


def build(engine, intruder, glass, y_low, v0=(0.0, 0.0)):
    """An engine whose intruder's lowest bead surface is y_low above the floor of an empty cell."""
    scene = Scene(intruder=intruder, drop=Drop(h0_m=0.0), engine=engine, glass=glass)
    bed = BedState.empty(scene.cell.width_m)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(
        lay, pos=lay.pos + (0.0, y_low - lay.pos[:, 1].min() + lay.radius[0]), velocity=np.array(v0, float)
    )
    return scene, make_engine(scene, bed, lay)


RESTING = {
    "bead": Intruder(kind="jet", rows=1, columns=1),
    "rigid": Intruder(kind="rigid", n=5, tilt_deg=90),
    "flexible": Intruder(kind="flexible", n=5, tilt_deg=90),
    "column": Intruder(kind="jet", rows=3, columns=1),
}


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("what", list(RESTING))
@pytest.mark.parametrize("law", ["none", "janssen"])
def test_resting_on_the_floor_the_forces_carry_the_weight(engine, what, law):
    scene, eng = build(engine, RESTING[what], Glass(law=law), 5e-4)
    assert eng.supports_forces
    eng.record_forces(True)
    eng.step(int(round(0.2 / eng.dt)))  # settle
    eng.read_forces()
    eng.step(int(round(0.05 / eng.dt)))
    f = eng.read_forces()
    assert f.elapsed_s == pytest.approx(0.05, rel=1e-3)
    weight = eng.layout.bead_mass.sum() * G
    total = f.contact.sum(axis=0) + f.glass_static.sum(axis=0) + f.glass_viscous.sum(axis=0)
    assert np.allclose(total, (0.0, weight), atol=1e-6 * weight)  # at rest: they carry the weight
    assert np.abs(f.glass_viscous).max() < 1e-9 * weight  # nothing moves
    if law == "none":
        assert np.abs(f.glass_static).max() < 1e-9 * weight
        assert np.allclose(f.contact.sum(axis=0), (0.0, weight), atol=1e-6 * weight)
    elif what != "column":
        # the glass holds a part of the weight, within its Coulomb limit mu tilt_sine sum_c |f_c| (each bead
        # has one contact, the floor's; in a column the beads' static friction may point either way, and so
        # may a rigid rod's: one body on five floor contacts and the glass is statically indeterminate, and
        # the impulse solver leaves the floor carrying a little more or less than the weight; a bead's glass
        # may hold none of it: the floor alone can carry the weight)
        limit = scene.intruder_material.glass_friction * scene.glass.tilt_sine * np.hypot(*f.contact.T).sum()
        held = f.glass_static.sum(axis=0)[1]
        assert (abs(held) if what == "rigid" else held) <= limit * (1 + 1e-6) and (what == "rigid" or held >= 0)


@pytest.mark.parametrize("engine", ENGINES)
def test_reads_are_nan_without_a_step_and_need_recording(engine):
    _, eng = build(engine, RESTING["bead"], Glass(law="none"), 0.01)
    with pytest.raises(RuntimeError, match="record_forces"):
        eng.read_forces()
    eng.record_forces(True)
    f = eng.read_forces()
    assert f.elapsed_s == 0 and np.isnan(f.contact).all()
    eng.step(10)
    f = eng.read_forces()  # free fall: no contact, no glass
    weight = eng.layout.bead_mass.sum() * G
    assert np.all(f.contact == 0) and np.abs(f.glass_static).max() < 1e-12 * weight  # (rounding)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("what", ["rigid", "flexible", "column"])
def test_recording_changes_nothing(engine, what):
    """Bit for bit: a tilted intruder falling on the floor and settling, recorded or not."""
    intr = dict(RESTING[what].__dict__)
    intr["tilt_deg"] = 30.0 if what != "column" else 0.0
    runs = []
    for rec in (False, True):
        _, eng = build(engine, Intruder(**intr), Glass(law="janssen"), 2e-3, v0=(0.1, -0.5))
        eng.record_forces(rec)
        eng.step(int(round(0.03 / eng.dt)))
        runs.append(eng.state())
    assert np.array_equal(runs[0].intruder_pos, runs[1].intruder_pos)
    assert np.array_equal(runs[0].intruder_vel, runs[1].intruder_vel)


def _omega(state) -> float:
    """A rigid rod's angular velocity from its beads' velocities (rad/s)."""
    r = state.intruder_pos - state.intruder_pos.mean(axis=0)
    dv = state.intruder_vel - state.intruder_vel.mean(axis=0)
    return float((r[:, 0] * dv[:, 1] - r[:, 1] * dv[:, 0]).sum() / (r**2).sum())


@pytest.mark.parametrize("engine", ENGINES)
def test_rod_pushed_at_one_end_torque_is_force_times_lever(engine):
    """Tolerance 2 %: the forces are read every ~10 us and their torque taken about the
    mean of the positions before and after, so the lever is off by the rotation within
    one read (< 1e-3 rad)."""
    n = 5
    scene, eng = build(engine, Intruder(kind="rigid", n=n, tilt_deg=80), Glass(law="none"), 1e-4, v0=(0.0, -0.5))
    every = max(1, int(round(1e-5 / eng.dt)))
    eng.record_forces(True)
    s0 = eng.state()
    angular, linear, t0 = 0.0, np.zeros(2), s0.t
    pushed = False
    for _ in range(100000):
        before = eng.state()
        eng.step(every)
        after = eng.state()
        f = eng.read_forces()
        if np.any(f.contact[1:] != 0):  # another bead (the tail) landed: the window ends
            break
        pushed |= bool(np.any(f.contact[0] != 0))
        mid = 0.5 * (before.intruder_pos + after.intruder_pos)
        fa = f.contact + f.glass_viscous
        angular += float(torque_about(mid, fa, f.contact_moment)) * f.elapsed_s
        linear += fa.sum(axis=0) * f.elapsed_s
        end = after
    assert pushed and end.t - t0 > 1e-3  # the tip was pushed, for a while
    inertia = rigid_rod_moment(
        float(eng.layout.bead_mass[0]),
        scene.intruder_material.radius_m,
        rod_offsets(n, scene.intruder_material.diameter_m),
    )
    d_l = inertia * (_omega(end) - _omega(s0))
    assert abs(d_l) > 1e-7  # it was set turning
    assert angular == pytest.approx(d_l, rel=0.02)
    mass = eng.layout.bead_mass.sum()
    d_p = mass * (end.intruder_vel.mean(axis=0) - s0.intruder_vel.mean(axis=0))
    assert np.allclose(linear - (0.0, mass * G * (end.t - t0)), d_p, atol=0.02 * np.abs(d_p).max())


@pytest.mark.parametrize("engine", ENGINES)
def test_bead_entering_a_bed_gains_the_impulse_of_its_forces(engine):
    """Glass none: contacts, viscous glass and gravity are all that act on the bead; over
    the first 25 ms in the bed their impulse is its momentum change, to 1 % of the momentum
    it brought in (pymunk: exact up to rounding; the reference's kicks use the force of
    the step's end for half of the next step, an error of order F dt / 2 per read)."""
    scene = small_scene(kind="jet", n=1, h0=0.05).replace(engine=engine, glass=Glass(law="none"))
    scene = scene.with_glass_calibration(Scene().glass.law)
    bed = get_bed(scene)
    eng = make_engine(scene, bed, layout_intruder(scene, bed))
    m = float(eng.layout.bead_mass[0])
    eng.record_forces(True)
    s0 = eng.state()
    p_in = m * np.abs(s0.intruder_vel[0]).max()
    every = max(1, int(round(1e-3 / eng.dt)))
    impulse = np.zeros(2)
    contact = 0.0
    for _ in range(25):
        eng.step(every)
        f = eng.read_forces()
        impulse += (f.contact + f.glass_viscous + f.glass_static).sum(axis=0) * f.elapsed_s
        contact += np.abs(f.contact).sum() * f.elapsed_s
    s1 = eng.state()
    assert contact > 0.5 * p_in  # the bed did stop it, mostly
    d_p = m * (s1.intruder_vel[0] - s0.intruder_vel[0])
    assert np.allclose(impulse - (0.0, m * G * (s1.t - s0.t)), d_p, atol=0.01 * p_in)

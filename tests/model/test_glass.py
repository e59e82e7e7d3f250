"""Static glass friction (pymgran/model/glass.py) on both engines, against analytic motion.

- constant law: an EPS bead in an empty cell hangs on the glass when its limit
  exceeds its weight, and falls with the exact damped motion under g (1 - eps)
  when it does not;
- Janssen law: a steel bead (or a rigid rod lying flat) slides on a frictionless
  floor; its load is its weight, so it decelerates by mu tilt_sine g plus the
  viscous -beta v and stops where the analytic motion stops.
"""

import dataclasses
import math

import numpy as np
import pytest

from pymgran.bed.bed import BedState
from pymgran.engines import make_engine
from pymgran.model.glass import particle_limits, rigid_lever_m
from pymgran.model.scene import Cell, Drop, Glass, Intruder, Scene, SceneError
from pymgran.physics.freefall import damped_velocity
from pymgran.physics.intruder import layout_intruder, rod_offsets

ENGINES = ["pymunk", "reference"]


def build(engine, intruder, glass, y_low, v0=(0.0, 0.0), cell=Cell()):
    """An engine whose intruder's lowest point is y_low above the floor of an empty cell."""
    scene = Scene(intruder=intruder, drop=Drop(h0_m=0.0), engine=engine, glass=glass, cell=cell)
    bed = BedState.empty(scene.cell.width_m)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(
        lay, pos=lay.pos + (0.0, y_low - lay.pos[:, 1].min() + lay.radius[0]), velocity=np.array(v0, float)
    )
    return scene, make_engine(scene, bed, lay)


def advance(eng, seconds):
    eng.step(int(round(seconds / eng.dt)))
    return eng.state()


EPS_BEAD = Intruder(kind="jet", rows=1, columns=1, material="eps")


@pytest.mark.parametrize("engine", ENGINES)
def test_constant_law_holds_a_bead_below_its_limit(engine):
    scene, eng = build(engine, EPS_BEAD, Glass(law="constant", weight_fraction=1.05), 0.3)
    p0 = eng.state().intruder_pos.copy()
    st = advance(eng, 0.05)
    assert np.abs(st.intruder_pos - p0).max() < 1e-12
    assert np.abs(st.intruder_vel).max() < 1e-12


@pytest.mark.parametrize("engine", ENGINES)
def test_constant_law_bead_slides_with_the_rest_of_its_weight(engine):
    """(F - F_max) / m with F = m g: the damped fall under g (1 - eps), to 1e-6."""
    wf = 0.4
    scene, eng = build(engine, EPS_BEAD, Glass(law="constant", weight_fraction=wf), 0.3)
    eps = scene.materials.eps
    k = eps.wall_damping_kg_s / eps.mass_kg
    g_eff = scene.drop.gravity_m_s2 * (1 - wf)
    st = advance(eng, 0.02)
    assert -st.intruder_vel[0, 1] == pytest.approx(damped_velocity(0.0, g_eff, k, eng.time), rel=1e-6)


def sliding_stop(v0, a, k):
    """Stop time and distance of m dv/dt = -m a - m k v from v0 (a: Coulomb deceleration)."""
    t = math.log(1 + k * v0 / a) / k
    x = (v0 + a / k) * (-math.expm1(-k * t)) / k - a * t / k
    return t, x


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("kind", ["jet", "rigid", "rigid_per_bead"])
def test_janssen_law_slide_stops_where_the_analytic_one_does(engine, kind):
    """On a frictionless floor the load is the weight: a = mu_glass tilt_sine g. 2 % on the distance
    (pymunk's load lags a step; the reference's floor contact rings at first). A rod with its glass
    per bead (glass.rigid_friction) slides alike: every bead moves at V, its friction opposes V."""
    intruder = Intruder(kind="jet", rows=1, columns=1) if kind == "jet" else Intruder(kind="rigid", n=3, tilt_deg=90.0)
    glass = Glass(law="janssen", rigid_friction="per_bead" if kind == "rigid_per_bead" else "centre")
    v0 = 0.05
    scene, eng = build(engine, intruder, glass, 0.0, v0=(v0, 0.0), cell=Cell(wall_friction=0.0))
    steel = scene.materials.steel
    m = float(np.sum(eng.layout.bead_mass))
    k = float(np.sum(eng.layout.bead_beta)) / m
    a = steel.glass_friction * glass.tilt_sine * scene.drop.gravity_m_s2
    t_stop, x_stop = sliding_stop(v0, a, k)
    x0 = eng.state().intruder_pos[:, 0].mean()
    st = advance(eng, t_stop + 0.05)
    assert st.intruder_pos[:, 0].mean() - x0 == pytest.approx(x_stop, rel=0.02)
    assert np.abs(st.intruder_vel[:, 0]).max() < 1e-6  # stopped, and stays stopped
    x1 = st.intruder_pos[:, 0].mean()
    st = advance(eng, 0.05)
    assert abs(st.intruder_pos[:, 0].mean() - x1) < 1e-9


def spin(eng, omega):
    """Set a rigid rod's angular velocity about its centre (engine-specific: no layout field for it)."""
    if eng.name == "pymunk":
        eng.intruder_bodies[0].angular_velocity = omega
    else:
        eng.set_rigid_omega(omega)


def rod_angle(eng):
    return float(eng.state().intruder_angle[0])


@pytest.mark.parametrize("engine", ENGINES)
def test_glass_stops_a_spinning_rod_by_its_torque_limit(engine):
    """A rod of EPS-material beads hung on the glass (constant law, eps > 1) and spun about
    its centre: the torque limit F_max mean|r_i| and the viscous -beta sum r_i^2 omega stop
    it where the analytic motion does, and its centre never moves."""
    glass = Glass(law="constant", weight_fraction=1.5, rigid_friction="centre")
    scene, eng = build(engine, Intruder(kind="rigid", n=3, tilt_deg=90.0, material="eps"), glass, 0.3)
    omega0 = 50.0  # stops within ~150 steps: one step's discretisation is < 1 %
    spin(eng, omega0)
    th0, c0 = rod_angle(eng), eng.state().intruder_pos.mean(axis=0)
    off = rod_offsets(3, scene.materials.eps.diameter_m)
    inertia = eng.rod_moment if engine == "reference" else eng.intruder_bodies[0].moment
    m = float(np.sum(eng.layout.bead_mass))
    torque = glass.weight_fraction * m * scene.drop.gravity_m_s2 * rigid_lever_m(off)
    k_w = float(eng.layout.bead_beta[0]) * float((off**2).sum()) / inertia
    t_stop, th_stop = sliding_stop(omega0, torque / inertia, k_w)
    st = advance(eng, t_stop + 0.05)
    assert rod_angle(eng) - th0 == pytest.approx(th_stop, rel=1e-2)
    assert np.abs(st.intruder_pos.mean(axis=0) - c0).max() < 1e-9


def test_limits_per_law_and_material():
    scene = Scene(glass=Glass(law="constant", weight_fraction=0.5))
    const, coeff = particle_limits(scene, np.array([1e-6, 2e-6]), np.full(3, 0.48e-3))
    assert const[:2] == pytest.approx(0.5 * 9.81 * np.array([1e-6, 2e-6]))
    assert np.all(const[2:] == 0) and np.all(coeff == 0)  # the steel rod gets none
    scene = Scene(glass=Glass(law="janssen"))
    const, coeff = particle_limits(scene, np.array([1e-6]), np.full(2, 0.44e-3))
    mu = scene.materials.eps.glass_friction  # the engine's calibrated glass friction (calibration.json)
    assert scene.materials.steel.glass_friction == mu  # calibrated alike for every sphere
    assert np.all(const == 0) and coeff == pytest.approx(mu * 0.3 / 4.7)
    assert np.all(particle_limits(Scene(), np.ones(4), np.ones(2))[0] == 0)
    assert rigid_lever_m(rod_offsets(3, 1.0)) == pytest.approx(2 / 3)


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(law="sticky"), "glass.law must be one of none, constant, janssen"),
        (dict(law="constant", weight_fraction=-1), "glass.weight_fraction"),
        (dict(law="janssen", weight_fraction=0.5), "glass.weight_fraction is for glass.law = 'constant'"),
        (dict(tilt_sine=2.0), "glass.tilt_sine"),
    ],
)
def test_bad_glass_is_a_one_line_error(bad, match):
    with pytest.raises(SceneError, match=match):
        Glass(**bad)

"""The energy ledger (Engine.energy_ledger, observers/ledger.py) on both engines:
analytic cases in an empty cell, then closure on a small bed.

- free fall with the viscous glass only: the glass's loss is the damped fall's
  m g d(t) - m v(t)^2 / 2 (freefall.py), to 1e-6;
- a bead sliding down the glass under the constant law: the static loss is
  F_max x the distance, F_max = eps m g, to first order in dt (2e-4 reference, 1 % pymunk);
- the ledger changes no trajectory (bit for bit) and is off unless enabled;
- a 3 x 1 jet on the ~250-grain bed closes: |residual| / KE_in below 1 % on pymunk
  (measured 0.35 %: docs/energy.md), below 0.2 % on the reference (measured 0.06 %, slow).
"""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from pymgran.bed.bed import BedState
from pymgran.engines import make_engine
from pymgran.model.scene import Drop, Glass, Intruder, Scene
from pymgran.physics.freefall import damped_distance, damped_velocity
from pymgran.physics.intruder import layout_intruder

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from conftest import small_scene  # noqa: E402

ENGINES = ["pymunk", "reference"]
EPS_BEAD = Intruder(kind="jet", rows=1, columns=1, material="eps")


def empty_cell(engine, glass, y=0.3, beta=None):
    """A bead y m above the floor of an empty cell; beta (kg/s, every material) instead of the engine's own."""
    scene = Scene(intruder=EPS_BEAD, drop=Drop(h0_m=0.0), engine=engine, glass=glass)
    if beta is not None:
        m = scene.materials
        scene = scene.replace(
            materials=dataclasses.replace(
                m, **{k: dataclasses.replace(getattr(m, k), wall_damping_kg_s=beta) for k in ("eps", "steel", "magnet")}
            )
        )
    bed = BedState.empty(scene.cell.width_m)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(lay, pos=lay.pos + (0.0, y - lay.pos[:, 1].min()), velocity=np.zeros(2))
    return scene, make_engine(scene, bed, lay)


def advance(eng, seconds):
    eng.step(int(round(seconds / eng.dt)))
    return eng.state()


@pytest.mark.parametrize("engine", ENGINES)
def test_free_fall_viscous_loss_is_analytic(engine):
    scene, eng = empty_cell(engine, Glass(law="none"))
    eps, g = scene.materials.eps, scene.drop.gravity_m_s2
    m, k = eps.mass_kg, eps.wall_damping_kg_s / eps.mass_kg
    eng.enable_energy_ledger()
    advance(eng, 0.05)
    t = eng.time
    loss = m * g * damped_distance(g, k, t) - 0.5 * m * damped_velocity(0.0, g, k, t) ** 2
    book = eng.energy_ledger()
    assert loss > 0.05 * m * g * damped_distance(g, k, t)  # a case that can fail: ~10 % of the drop
    assert book["glass_viscous_intruder"] == pytest.approx(loss, rel=1e-6)
    assert book["glass_static_intruder"] == pytest.approx(0.0, abs=1e-12 * loss)
    assert book["glass_viscous_bed"] == 0.0 and abs(book["contacts"]) < 1e-12 * loss


@pytest.mark.parametrize("engine", ENGINES)
def test_sliding_bead_static_loss_is_limit_times_distance(engine):
    wf = 0.4
    # pymunk's beta on both (the reference's calibrated one, 44x it, holds the bead to ~1 mm in 0.05 s)
    scene, eng = empty_cell(engine, Glass(law="constant", weight_fraction=wf), beta=1e-5)
    m, g = scene.materials.eps.mass_kg, scene.drop.gravity_m_s2
    eng.enable_energy_ledger()
    y0 = eng.state().intruder_pos[0, 1]
    st = advance(eng, 0.05)
    book = eng.energy_ledger()
    distance = y0 - st.intruder_pos[0, 1]
    assert distance > 0.004  # it slides
    # both book the kinetic energy the Coulomb impulse F_max phi dt takes, at the kick's (step's) mean
    # velocity, while the bead moves by the velocity after it: first order in dt, measured +6e-5
    # (reference, 2 half kicks per step) and +0.50 % (pymunk, dt 1e-4 s) here
    assert book["glass_static_intruder"] == pytest.approx(
        wf * m * g * distance, rel=2e-4 if engine == "reference" else 1e-2
    )


@pytest.mark.parametrize("engine", ENGINES)
def test_ledger_changes_no_trajectory_and_is_off_by_default(engine):
    from pymgran.engines.pour import get_bed

    scene = small_scene("jet", n=3).replace(engine=engine)
    bed = get_bed(scene)
    runs = []
    for on in (False, True):
        eng = make_engine(scene, bed, layout_intruder(scene, bed))
        if on:
            eng.enable_energy_ledger()
        else:
            with pytest.raises(RuntimeError, match="enable_energy_ledger"):
                eng.energy_ledger()
        eng.step(300 if engine == "pymunk" else 1500)
        runs.append(eng.state(bed=True))
    assert np.array_equal(runs[0].intruder_pos, runs[1].intruder_pos)
    assert np.array_equal(runs[0].bed_vel, runs[1].bed_vel)


def closure(engine, t_max):
    from pymgran.run.simulate import simulate

    scene = small_scene("jet", n=3).replace(engine=engine)
    scene = scene.replace(run=dataclasses.replace(scene.run, t_max_s=t_max))
    return simulate(scene, None, progress=False, energy=True)["energy"]


def check_closure(e, tol):
    assert e["ke_in_j"] > 0
    spent = sum(
        e[k]
        for k in (
            "glass_viscous_bed_j",
            "glass_viscous_intruder_j",
            "glass_static_bed_j",
            "glass_static_intruder_j",
            "contacts_j",
        )
    )
    assert spent > 0.5 * (e["ke_in_j"] + e["gravity_work_intruder_j"])  # most of it is gone by the end
    assert e["contacts_j"] > 0 and e["glass_static_bed_j"] > 0
    assert e["residual_max_rel"] < tol


def test_pymunk_closes_on_a_small_bed():
    check_closure(closure("pymunk", 0.15), 0.01)


@pytest.mark.slow
def test_reference_closes_on_a_small_bed():
    check_closure(closure("reference", 0.1), 0.002)

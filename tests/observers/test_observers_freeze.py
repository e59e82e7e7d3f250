"""Freezing the far bed: the decision rule and the pymunk engine's static grains."""

import numpy as np
import pymunk
from conftest import small_scene

from pymgran.bed import get_bed
from pymgran.engines.chipmunk import PymunkEngine
from pymgran.intruder import layout_intruder
from pymgran.observers.freeze import freeze_decision
from pymgran.scene import Skipping
from pymgran.simulate import simulate


def test_decision_freezes_far_slow_grains_and_wakes_near_or_touched_ones():
    bed = np.array([[0.0, 0.0], [0.2, 0.0], [0.3, 0.0], [0.304, 0.0]])
    vel = np.zeros_like(bed)
    intr = np.array([[0.0, 0.01]])
    frozen = freeze_decision(np.zeros(4, bool), bed, vel, intr, 0.05, 0.005, 0.0047)
    assert frozen.tolist() == [False, True, True, True]
    # a fast grain is never frozen, and wakes a frozen grain it touches
    vel[2] = (0.1, 0.0)
    again = freeze_decision(np.array([False, True, False, True]), bed, vel, intr, 0.05, 0.005, 0.0047)
    assert again.tolist() == [False, True, False, False]
    # the intruder coming near wakes a grain
    near = freeze_decision(again, bed, np.zeros_like(bed), np.array([[0.19, 0.0]]), 0.05, 0.005, 0.0047)
    assert not near[1]


def test_frozen_grains_are_static_and_wake_with_their_mass():
    scene = small_scene("jet", n=1)
    bed = get_bed(scene)
    eng = PymunkEngine(scene, bed, layout_intruder(scene, bed))
    mask = np.zeros(len(bed), bool)
    mask[::2] = True
    eng.set_frozen(mask)
    assert sum(b.body_type == pymunk.Body.STATIC for b in eng.bed_bodies) == mask.sum()
    before = eng.state(bed=True).bed_pos
    eng.step(200)
    after = eng.state(bed=True)
    assert np.array_equal(after.bed_pos[mask], before[mask])
    assert np.all(after.bed_vel[mask] == 0)
    eng.set_frozen(np.zeros(len(bed), bool))
    assert all(b.body_type == pymunk.Body.DYNAMIC for b in eng.bed_bodies)
    assert np.allclose([b.mass for b in eng.bed_bodies], bed.mass)
    eng.step(10)
    assert np.all(np.isfinite(eng.state(bed=True).bed_pos))


def test_a_run_with_freezing_ends_at_rest_and_reports_it():
    scene = small_scene("rigid", n=3, width=0.12, h0=0.05)
    scene = scene.replace(skip=Skipping(freeze_bed=True, active_radius_m=0.02))
    res = simulate(scene, None, progress=False)
    assert res["at_rest"] and 0 < res["final_depth_m"] < 0.06
    assert 0.1 < res["frozen_fraction_mean"] < 1.0

"""The static far bed (far_bed.py): who starts static, who wakes, that nobody freezes
again, that a static grain never steps in either engine, and what the shadow reports."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pymunk
import pytest
from conftest import small_scene

from pymgran.engines.pour import get_bed
from pymgran.model.errors import SceneError
from pymgran.model.scene import Drop, Skipping
from pymgran.physics.far_bed import FarBedRule, FarBedShadow
from pymgran.physics.intruder import layout_intruder
from pymgran.run.simulate import build_run, no_skip, simulate

R = 0.0025  # grain radius, m
SKIP = Skipping(static_far_bed=True, far_reach_m=0.02, mover_speed_m_s=1e-3)


class FakeEngine:
    """Grains on a line at x (m), an intruder bead at x = -0.01 m (radius 5 mm)."""

    def __init__(self, x):
        self.pos = np.column_stack([x, np.zeros(len(x))])
        self.vel = np.zeros_like(self.pos)
        self.frozen = np.zeros(len(x), bool)
        self.sets = 0

    def state(self, bed=False):
        return SimpleNamespace(bed_pos=self.pos.copy(), bed_vel=self.vel.copy(), intruder_pos=np.array([[-0.01, 0.0]]))

    def set_frozen(self, mask):
        self.frozen = np.asarray(mask, bool).copy()
        self.sets += 1


def test_grains_out_of_reach_start_static_and_wake_only_when_a_mover_comes_near():
    # reach from a centre: r + max(r, intruder radius 5 mm) + 2 cm = 2.75 cm
    eng = FakeEngine(np.array([0.0, 0.025, 0.05, 0.2]))
    rule = FarBedRule(SKIP, np.full(4, R), 0.005)
    assert list(rule.start(eng)) == [False, True, True, True]  # only grain 0 is within 2.75 cm of the bead
    rule.check(eng)
    assert list(eng.frozen) == [False, True, True, True]  # grain 0 is slow: it wakes nobody
    eng.vel[0] = (0.0, -2e-3)
    rule.check(eng)
    assert list(eng.frozen) == [False, False, True, True]  # grain 0 moves: grain 1 (2.5 cm away) wakes
    eng.vel[1] = (0.0, 2e-3)
    rule.check(eng)
    assert list(eng.frozen) == [False, False, False, True]  # the front goes on, grain by grain
    eng.vel[:] = 0.0
    for _ in range(3):
        rule.check(eng)
    assert list(eng.frozen) == [False, False, False, True]  # nobody freezes again; the far grain never woke
    assert rule.wakes == 2


def test_a_static_grain_faster_than_the_threshold_wakes_nobody():
    """Only awake grains are movers: a static grain's velocity (an engine's leftover) is no
    signal, since the engine does not move it."""
    eng = FakeEngine(np.array([0.0, 0.05, 0.075]))
    rule = FarBedRule(SKIP, np.full(3, R), 0.005)
    rule.start(eng)
    eng.vel[1] = (1.0, 0.0)
    rule.check(eng)
    assert list(eng.frozen) == [False, True, True]


def test_the_shadow_freezes_nothing_and_reports_what_its_static_grains_did():
    eng = FakeEngine(np.array([0.0, 0.025, 0.2]))
    shadow = FarBedShadow(SKIP, np.full(3, R), 0.005)
    shadow.start(eng)
    assert list(shadow.mask) == [False, True, True] and eng.sets == 0 and not eng.frozen.any()
    eng.pos[2, 0] += 3e-6  # the far grain creeps 3 um while the rule would hold it
    eng.pos[1, 0] += 7e-6  # grain 1 too, then it is woken at this check:
    eng.vel[0] = (0.0, -2e-3)  # its 7 um count (it was held until now)
    shadow.check(eng)
    assert list(shadow.mask) == [False, False, True]
    assert shadow.max_displacement_m == pytest.approx(7e-6)
    eng.pos[1, 0] += 1e-3  # an awake grain's motion is none of the shadow's business
    shadow.check(eng)
    assert shadow.max_displacement_m == pytest.approx(7e-6)


def test_the_two_rules_exclude_each_other_and_the_reach_is_checked():
    with pytest.raises(SceneError, match="static_far_bed"):
        Skipping(freeze_bed=True, static_far_bed=True)
    with pytest.raises(SceneError, match="skip.far_reach_m"):
        Skipping(static_far_bed=True, far_reach_m=0.0)
    with pytest.raises(SceneError, match="skip.static_far_bed"):
        Skipping(static_far_bed="yes")


def far_run(engine, lift, h0=0.0):
    scene = small_scene("jet", n=1).replace(engine=engine, drop=Drop(h0_m=h0), skip=SKIP)
    bed = get_bed(scene)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(lay, pos=lay.pos + (0.0, lift))
    if lift:
        lay = dataclasses.replace(lay, velocity=np.zeros(2))
    eng, obs = build_run(scene, bed, layout=lay)
    obs.freezer.start(eng, scene, lay)
    return eng


@pytest.mark.parametrize("engine", ["pymunk", "reference"])
def test_with_the_intruder_out_of_reach_the_whole_bed_is_static_and_never_steps(engine):
    eng = far_run(engine, lift=1.0)
    start = eng.state(bed=True)
    assert eng.frozen.all()
    if engine == "pymunk":
        assert all(b.body_type == pymunk.Body.STATIC for b in eng.bed_bodies)
    eng.step(int(round(0.02 / eng.dt)))
    after = eng.state(bed=True)
    assert eng.frozen.all()
    assert np.array_equal(after.bed_pos, start.bed_pos) and not after.bed_vel.any()


@pytest.mark.parametrize("engine", ["pymunk", "reference"])
def test_an_impact_wakes_the_grains_it_reaches_and_the_static_ones_stay_put(engine):
    eng = far_run(engine, lift=0.0, h0=0.05)  # the bead arrives at the surface at ~1 m/s
    start, frozen0 = eng.state(bed=True), eng.frozen
    assert 0 < (~frozen0).sum() < 0.5 * len(frozen0)
    still = frozen0.copy()
    for _ in range(20):
        eng.step(int(round(2e-4 / eng.dt)))
        still &= eng.frozen
    st = eng.state(bed=True)
    assert (~eng.frozen).sum() > (~frozen0).sum()  # the impact woke more
    assert np.array_equal(st.bed_pos[still], start.bed_pos[still])  # static all along: never moved
    assert not (~frozen0 & eng.frozen).any()  # nobody froze again


def test_a_run_with_the_static_far_bed_reports_it_and_no_skip_turns_it_off():
    scene = small_scene("rigid", n=3).replace(skip=SKIP)
    res = simulate(scene, None, progress=False)
    assert res["at_rest"] and 0 < res["frozen_fraction_mean"] < 1
    off, _ = no_skip(scene)
    assert not off.skip.static_far_bed

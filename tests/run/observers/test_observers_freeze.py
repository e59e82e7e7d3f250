"""Bed freezing in both engines: a settled bed freezes and stays still, a loaded grain
wakes and slides, a run reports it (the rule itself: tests/physics/test_freezing.py)."""

import dataclasses

import numpy as np
import pymunk
import pytest
from conftest import small_scene

from pymgran.engines.chipmunk import PymunkEngine
from pymgran.engines.pour import get_bed
from pymgran.model.scene import Drop, Skipping
from pymgran.physics.intruder import layout_intruder
from pymgran.run.simulate import build_run, simulate

ENGINES = ["pymunk", "reference"]


def frozen_run(engine, skip, lift=0.0, h0=0.0):
    """(engine, bed) of a small settled bed under the default glass (janssen) with the
    freeze rule attached; a single bead at rest `lift` m above its start over the bed."""
    scene = small_scene("jet", n=1).replace(engine=engine, drop=Drop(h0_m=h0), skip=skip)
    bed = get_bed(scene)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(lay, pos=lay.pos + (0.0, lift), velocity=np.zeros(2))
    eng, obs = build_run(scene, bed, layout=lay)
    if obs.freezer is not None:
        obs.freezer.start(eng, scene, lay)
    return eng, bed


@pytest.mark.parametrize("engine", ENGINES)
def test_a_settled_bed_freezes_and_its_frozen_grains_stay_bit_for_bit_still(engine):
    eng, bed = frozen_run(engine, Skipping(freeze_bed=True), lift=1.0)  # the bead stays 1 m up
    eng.step(int(round((0.06 if engine == "pymunk" else 0.03) / eng.dt)))  # the reference: ~30x the steps
    before, still = eng.state(bed=True), eng.frozen
    for _ in range(10):  # the grains frozen all through the next 10 ms
        eng.step(int(round(0.001 / eng.dt)))
        still &= eng.frozen
    after = eng.state(bed=True)
    # most of the bed: measured at 0.07 s 78 % (pymunk, 30 iterations); the reference 74 % at 30 ms
    # (on the beds before BED_FORMAT_VERSION 6); the others at their glass limit
    assert still.mean() > 0.5
    assert np.array_equal(after.bed_pos[still], before.bed_pos[still]) and np.all(after.bed_vel[still] == 0)
    if engine == "pymunk":
        assert sum(b.body_type == pymunk.Body.STATIC for b in eng.bed_bodies) == eng.frozen.sum()


def test_reference_freezing_leaves_a_settled_bed_as_it_would_be():
    """The reference's held grains are exactly still, so freezing them changes nothing but
    the grains frozen while still creeping below rest_speed (measured: 0.24 um on one
    grain of this bed; a rolling grain elsewhere goes on rolling in both runs)."""
    eng, bed = frozen_run("reference", Skipping(freeze_bed=True), lift=1.0)
    ref, _ = frozen_run("reference", Skipping(freeze_bed=False), lift=1.0)
    n = int(round(0.05 / eng.dt))
    eng.step(n)
    ref.step(n)
    assert eng.frozen.mean() > 0.7
    assert np.abs(eng.state(bed=True).bed_pos - ref.state(bed=True).bed_pos).max() < 1e-6


@pytest.mark.parametrize("engine", ENGINES)
def test_grains_loaded_past_their_glass_limit_wake_and_give_way(engine):
    """A bead (260 grain weights) dropped onto a frozen bed with the skin rule off
    (movers wake nothing): only the load rule can wake the grains it lands on, and it
    must; they give way under the bead. (pymunk: such a grain is immovable in the step
    of the impact and the bead bounces off it first: the one-step delay that the skin
    rule is there to avoid. From 2 cm pymunk's bead can bounce off the frozen surface and
    roll aside onto grains that were awake, as it does on this bed at its calibrated glass;
    from 5 mm, landing after ~32 ms, it stays where it lands.)"""
    skip = Skipping(freeze_bed=True, mover_speed_m_s=10.0, skin_m=0.0)
    eng, bed = frozen_run(
        engine, skip, lift=0.005 if engine == "pymunk" else 0.02
    )  # the reference's lands after ~64 ms
    eng.step(int(round((0.03 if engine == "pymunk" else 0.05) / eng.dt)))  # just before the bead lands
    assert eng.frozen.mean() > 0.5
    # the whole bed frozen under it (the rule leaves a few surface grains awake, and at the calibrated
    # glass those under the drop point may be among them): what wakes now, only the load rule wakes
    eng.set_frozen(np.ones(len(eng.frozen), bool))
    start, frozen0 = eng.state(bed=True), eng.frozen
    eng._freezer.set_freeze_after(10**6)  # nothing freezes again
    touched = np.zeros(len(frozen0), bool)
    for _ in range(8):
        eng.step(int(round(0.01 / eng.dt)))
        st = eng.state(bed=True)
        touch = np.hypot(*(st.bed_pos - st.intruder_pos[0]).T) < bed.radius + 0.00235 + 1e-4
        assert not np.any(eng.frozen[touch])  # nothing the bead rests on is frozen
        touched |= touch
    moved = np.hypot(*(eng.state(bed=True).bed_pos - start.bed_pos).T)
    # frozen ones among them, pushed > 0.1 mm (which way the bead shoves them is chaos: down on
    # one bed, up and aside on another)
    assert np.any(touched & frozen0 & (moved > 1e-4))


def test_frozen_pymunk_grains_are_static_and_wake_with_their_mass():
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
    i, j, _ = eng.contact_pairs()  # no contact between two static bodies is reported
    static = np.concatenate([mask, [False], [True]])
    assert not np.any(static[i] & static[j])
    eng.set_frozen(np.zeros(len(bed), bool))
    assert all(b.body_type == pymunk.Body.DYNAMIC for b in eng.bed_bodies)
    assert np.allclose([b.mass for b in eng.bed_bodies], bed.mass)
    eng.step(10)
    assert np.all(np.isfinite(eng.state(bed=True).bed_pos))


def test_a_run_with_freezing_ends_at_rest_and_reports_it():
    scene = small_scene("rigid", n=3, width=0.12, h0=0.05)
    scene = scene.replace(skip=Skipping(freeze_bed=True))
    res = simulate(scene, None, progress=False)
    assert res["at_rest"] and 0 < res["final_depth_m"] < 0.06
    # some of the bed froze, never all of it (how much is chaos: 0.06-0.11 on two CPU settings)
    assert 0.0 < res["frozen_fraction_mean"] < 1.0


@pytest.mark.slow
def test_a_dropped_bead_goes_as_deep_on_a_frozen_bed():
    """The single bead from 0.15 m on the cross-check beds (8 x 8 cm, janssen glass,
    pymunk 1e-4 s / 60 iterations), frozen against unfrozen on bed seeds 0-2. Tolerance
    0.6 cm on the three-seed mean difference: 3 standard errors of the per-seed scatter
    measured with scenarios/freeze_bias.py (8 seeds: differences -0.75..+0.37 cm, standard
    deviation 0.36 cm, mean -0.19 +- 0.12 cm). Single seeds are chaotic and not compared."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from test_crosscheck import scene_for

    diffs = []
    for seed in (0, 1, 2):
        sc = scene_for("bead (jet 1x1)", seed, "pymunk", "janssen")
        bed = get_bed(sc)
        off = simulate(sc, None, bed=bed, progress=False)
        on = simulate(sc.replace(skip=Skipping(freeze_bed=True)), None, bed=bed, progress=False)
        assert on["stop_reason"] == off["stop_reason"] == "rest"
        diffs.append(on["final_depth_m"] - off["final_depth_m"])
    assert abs(np.mean(diffs)) < 0.006, diffs


@pytest.mark.parametrize("engine", ENGINES)
def test_a_bed_the_engine_settled_freezes_at_the_first_check(engine):
    """The reference starts on a bed it settled itself (Engine.bed_at_rest): its held grains
    freeze at the first check instead of after freeze_after_s; pymunk's bed waits."""
    eng, bed = frozen_run(engine, Skipping(freeze_bed=True), lift=1.0)
    assert eng.bed_at_rest == (engine == "reference")
    eng.step(eng._freeze_every)  # one check interval: the first check
    frozen = eng.frozen.mean()
    if engine == "reference":
        assert frozen > 0.5
    else:
        assert frozen == 0.0


def _woken_reference_bed():
    """(engine, bed): the small bed frozen whole, then partly woken by a landing bead."""
    eng, bed = frozen_run("reference", Skipping(freeze_bed=False), lift=0.0, h0=0.02)
    # the bead, released at rest 0.6 mm above the bed, lands at ~13 ms; the settled bed rests
    # near its glass limit, so the wake runs through this small bed within ~2 ms of the landing
    eng.step(int(round(0.012 / eng.dt)))
    eng.set_frozen(np.ones(len(bed), bool))
    eng.step(int(round(0.0035 / eng.dt)))
    return eng, bed


def test_reference_visits_every_pair_with_a_live_end():
    """A frozen run visits only its live rows (reference_kernel.LiveSet): every particle not
    frozen and each of its partners in the Verlet list; a frozen grain outside them reads
    its held sums, exactly."""
    eng, bed = _woken_reference_bed()
    p, live, pl = eng.particles, eng._live, eng._list
    rows = live.rows[: live.count[0]]
    assert np.array_equal(rows, np.flatnonzero(live.mark)) and 0 < len(rows) < len(p.radius)
    i = np.repeat(np.arange(len(p.radius)), np.diff(pl.start))
    j = pl.nbr
    live_pair = ~p.frozen[i] | ~p.frozen[j]
    assert live_pair.any() and live.mark[i[live_pair]].all() and live.mark[j[live_pair]].all()
    outside = p.frozen & ~live.mark
    assert outside.sum() >= 5
    assert np.array_equal(p.force[outside], p.held_force[outside]) and np.array_equal(
        p.load[outside], p.held_load[outside]
    )


def test_reference_held_sums_follow_the_frozen_set_as_grains_wake():
    """The reference sums a frozen grain's wall contacts and contacts with other frozen
    grains once (hold_frozen) and drops a pair from them when one end wakes (_unhold):
    after a bead has hit a wholly frozen bed and woken grains step by step, the held sums
    equal those computed afresh for the grains still frozen, and a frozen grain with no
    awake body in reach has the force and load of the full computation (every pair)."""
    from scipy.spatial import cKDTree

    from pymgran.engines.reference_kernel import forces, hold_frozen

    eng, bed = _woken_reference_bed()
    p, nb = eng.particles, len(bed)
    frozen = eng.frozen
    assert 0 < (~frozen).sum() < 0.9 * nb  # the impact woke some, others stay frozen
    held = [a.copy() for a in (p.held_force, p.held_torque, p.held_load)]
    full = p._replace(**{name: getattr(p, name).copy() for name in p._fields})
    hold_frozen(p, eng.walls, eng._list, eng.friction)
    for a, b in zip(held, (p.held_force, p.held_torque, p.held_load)):
        assert np.abs(a[:nb][frozen] - b[:nb][frozen]).max() <= 1e-9 * np.abs(b).max()
    full.frozen[:] = False
    forces(
        full,
        eng.walls._replace(ft=eng.walls.ft.copy()),
        eng._list._replace(ft=eng._list.ft.copy()),
        eng.rigid._replace(body=eng.rigid.body.copy()),
        eng.chain,
        eng.friction,
        0.0,
    )
    awake = np.concatenate([~frozen, np.ones(len(p.radius) - nb, bool)])
    reach = cKDTree(p.pos[awake]).query(p.pos[:nb])[0] > 2 * p.radius.max() + 1e-4
    inner = frozen & reach
    assert inner.sum() >= 5
    assert np.abs(full.force[:nb][inner] - p.force[:nb][inner]).max() <= 1e-9 * np.abs(full.force).max()
    assert np.abs(full.load[:nb][inner] - p.load[:nb][inner]).max() <= 1e-9 * full.load.max()

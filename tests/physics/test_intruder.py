"""Intruder layouts (pymgran/physics/intruder.py): the touching jet as before, the gapped jet release."""

import dataclasses
import itertools
import math

import numpy as np
import pytest

from pymgran.bed.bed import BedState
from pymgran.model.errors import SceneError
from pymgran.model.scene import Bed, Drop, Intruder, Scene
from pymgran.physics.freefall import damped_distance, damped_velocity, fall_speed
from pymgran.physics.intruder import START_GAP_FRACTION, falling_clusters, layout_intruder, release_draws

WIDTH = 0.25


def bumpy_bed(surface=0.1):
    """A row of grains of unequal heights around the surface, so that the start
    height depends on which grains lie under the jet."""
    x = np.arange(0.0025, WIDTH, 0.0047)
    r = np.full(len(x), 0.00235)
    y = surface - r + 1e-3 * np.sin(37.0 * x)
    return BedState(np.column_stack([x, y]), r, np.full(len(x), 1.69e-6), surface, 0.8, (0.0, WIDTH, 0.0), 0)


def jet_scene(rows, columns, h0=0.15, seed=0, **release):
    return Scene(
        bed=Bed(seed=seed), intruder=Intruder(kind="jet", rows=rows, columns=columns, **release), drop=Drop(h0_m=h0)
    )


def old_jet_layout(scene, bed):
    """The jet branch of layout_intruder before the release choice (commit afb178e),
    kept verbatim to pin 'touching' to it bit for bit."""
    it = scene.intruder
    mat = scene.intruder_material
    d, r = mat.diameter_m, mat.radius_m
    x0 = 0.5 * scene.cell.width_m + it.offset_m
    cols = (np.arange(it.columns) - 0.5 * (it.columns - 1)) * d
    rows = np.arange(it.rows) * d
    gx, gy = np.meshgrid(cols, rows)
    local = np.column_stack([gx.ravel(), gy.ravel()])
    local[:, 1] -= local[:, 1].min()
    mass = np.full(len(local), mat.mass_kg)
    local = local * (1 + 1e-6)
    beta = np.full(len(local), mat.wall_damping_kg_s)
    xs = local[:, 0] + x0
    top = bed.top_between(xs.min() - r, xs.max() + r)
    bottom = top + START_GAP_FRACTION * d
    pos = np.column_stack([xs, local[:, 1] + bottom + r])
    fall = scene.drop.h0_m - (bottom - bed.surface_y)
    k = beta.sum() / mass.sum()
    speed, t_fall = fall_speed(max(fall, 0.0), scene.drop.gravity_m_s2, k)
    return pos, beta, mass, np.array([0.0, -speed]), t_fall, max(fall, 0.0)


def gaps(lay, rows, columns, d):
    """Gaps opened in the fall between consecutive beads of each column (beyond the
    release's hair of 1e-6 d), m: (rows - 1, columns)."""
    y = lay.pos[:, 1].reshape(rows, columns)
    return np.diff(y, axis=0) - d * (1 + 1e-6)


# -- touching: today's release, unchanged ------------------------------------------
@pytest.mark.parametrize("rows, columns, offset", [(15, 1, 0.0), (5, 2, 0.013)])
def test_touching_is_bit_identical_to_the_old_layout(rows, columns, offset):
    scene = Scene(intruder=Intruder(kind="jet", rows=rows, columns=columns, offset_m=offset))
    assert scene.intruder.jet_release == "touching"
    bed = bumpy_bed()
    lay = layout_intruder(scene, bed)
    pos, beta, mass, vel, t_fall, fall = old_jet_layout(scene, bed)
    assert lay.velocity.shape == (rows * columns, 2)
    assert np.array_equal(lay.pos, pos)
    assert np.array_equal(lay.velocity, np.broadcast_to(vel, lay.velocity.shape))
    assert np.array_equal(lay.bead_beta, beta) and np.array_equal(lay.bead_mass, mass)
    assert (lay.fall_time_s, lay.fall_height_m) == (t_fall, fall)
    assert lay.max_speed == -vel[1]


def test_rod_layouts_keep_one_velocity_per_bead():
    lay = layout_intruder(Scene(intruder=Intruder(kind="flexible", n=4)), bumpy_bed())
    assert lay.velocity.shape == (4, 2) and np.all(lay.velocity == lay.velocity[0])


# -- gapped ----------------------------------------------------------------------------
def test_gapped_is_reproducible_and_seeded_by_the_bed_unless_given():
    bed = bumpy_bed()
    a = layout_intruder(jet_scene(15, 1, seed=3), bed)
    b = layout_intruder(jet_scene(15, 1, seed=3, jet_release="gapped"), bed)
    again = layout_intruder(jet_scene(15, 1, seed=3, jet_release="gapped"), bed)
    other = layout_intruder(jet_scene(15, 1, seed=4, jet_release="gapped"), bed)
    given = layout_intruder(jet_scene(15, 1, seed=0, jet_release="gapped", release_seed=3), bed)
    assert np.array_equal(b.pos, again.pos) and np.array_equal(b.velocity, again.velocity)
    assert np.array_equal(b.pos, given.pos) and np.array_equal(b.bead_beta, given.bead_beta)
    assert not np.array_equal(b.pos, other.pos) and not np.array_equal(b.bead_beta, other.bead_beta)
    assert not np.array_equal(a.pos, b.pos)
    # the release draws are not the bed's own stream of the same seed
    xi, _ = release_draws(jet_scene(15, 1, seed=3, jet_release="gapped"), 15)
    assert not np.allclose(xi, np.clip(np.random.default_rng(3).standard_normal(15), -3, 3))


@pytest.mark.parametrize("rows, columns, h0", [(15, 1, 0.15), (5, 2, 0.15), (25, 5, 0.30)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_gapped_beads_start_above_the_bed_without_overlap(rows, columns, h0, seed):
    bed = bumpy_bed()
    scene = jet_scene(rows, columns, h0, seed, jet_release="gapped")
    lay = layout_intruder(scene, bed)
    d = scene.intruder_material.diameter_m
    r = lay.radius[0]
    top = bed.top_between(lay.pos[:, 0].min() - r, lay.pos[:, 0].max() + r)
    # the lowest bead exactly at the start height, every other one above it
    assert (lay.pos[:, 1] - r).min() == pytest.approx(top + START_GAP_FRACTION * d, abs=1e-12)
    dist = np.hypot(*(lay.pos[:, None, :] - lay.pos[None, :, :]).transpose(2, 0, 1))
    assert dist[np.triu_indices(lay.count, 1)].min() >= 2 * r
    assert np.all(lay.bead_beta >= 0) and np.all(lay.velocity[:, 0] == 0) and np.all(lay.velocity[:, 1] < 0)
    assert lay.max_speed == pytest.approx(-lay.velocity[:, 1].min())


@pytest.mark.parametrize("rows, columns", [(15, 1), (25, 5)])
def test_gapped_beads_fall_the_exact_damped_fall_of_their_own_beta(rows, columns):
    """Each bead's start equals freefall.py's damped fall from the rail for the time the
    lowest bead takes to reach the start: a lone bead with k = beta_i / m, a group of
    beads that push each other with k = sum beta / sum m."""
    bed = bumpy_bed()
    scene = jet_scene(rows, columns, 0.3, 5, jet_release="gapped")
    lay = layout_intruder(scene, bed)
    g, d, r = 9.81, scene.intruder_material.diameter_m, lay.radius[0]
    t = lay.fall_time_s
    assert t > 0
    lone = 0
    for c in range(columns):
        idx = np.arange(rows) * columns + c
        for a, b in falling_clusters(lay.bead_beta[idx], lay.bead_mass[idx]):
            group = idx[a:b]
            k = lay.bead_beta[group].sum() / lay.bead_mass[group].sum()
            if len(group) == 1:
                lone += 1
                assert k == lay.bead_beta[group[0]] / lay.bead_mass[group[0]]
            for i in group:
                row = i // columns
                y_rail = bed.surface_y + scene.drop.h0_m + r + row * d * (1 + 1e-6)
                assert lay.velocity[i, 1] == pytest.approx(-damped_velocity(0.0, g, k, t), abs=1e-9)
                assert lay.pos[i, 1] == pytest.approx(y_rail - damped_distance(g, k, t), abs=1e-9)
                assert lay.release_pos[i, 1] == pytest.approx(y_rail, abs=1e-12)
    assert np.array_equal(lay.release_pos[:, 0], lay.pos[:, 0])
    assert lone >= 2  # the check covers beads falling alone with their own beta
    # the lowest bead fell exactly the skipped height in the skipped time
    low = int(np.argmin(lay.pos[:, 1]))
    assert -lay.velocity[low, 1] == lay.max_speed  # the least damped group leads
    assert bed.surface_y + scene.drop.h0_m - lay.fall_height_m == pytest.approx(lay.pos[low, 1] - r, abs=1e-12)


def test_lateral_jitter_stays_in_its_band():
    scene = jet_scene(25, 5, jet_release="gapped", jet_lateral_jitter_m=0.8e-3)
    lay = layout_intruder(scene, bumpy_bed())
    d, j = scene.intruder_material.diameter_m, 0.8e-3
    x0 = 0.5 * WIDTH
    col = np.arange(lay.count) % 5
    nominal = x0 + (col - 2) * (d * (1 + 1e-6) + j)
    off = lay.pos[:, 0] - nominal
    assert np.abs(off).max() <= j / 2 and off.std() > j / 6


def contiguous_partitions(n):
    for cuts in itertools.product([False, True], repeat=n - 1):
        edges = [0] + [i + 1 for i, c in enumerate(cuts) if c] + [n]
        yield list(zip(edges[:-1], edges[1:]))


@pytest.mark.parametrize("seed", range(8))
def test_falling_groups_are_the_only_consistent_split(seed):
    """Among all splits of a column into contiguous groups exactly one has pushing
    (compressive) contacts inside every group, F = v m_B (k_B - k_group) >= 0 for each
    lower part B, and opening gaps between groups (the lower group less damped)."""
    rng = np.random.default_rng(seed)
    beta = 1.664e-3 * (1 + 0.33 * np.clip(rng.standard_normal(7), -3, 3))
    mass = np.full(7, 0.44e-3)
    k = lambda a, b: beta[a:b].sum() / mass[a:b].sum()

    def consistent(groups):
        inside = all(k(a, s) >= k(a, b) - 1e-12 for a, b in groups for s in range(a + 1, b))
        apart = all(k(*lo) < k(*hi) for lo, hi in zip(groups[:-1], groups[1:]))
        return inside and apart

    good = [p for p in contiguous_partitions(7) if consistent(p)]
    assert good == [falling_clusters(beta, mass)]


def test_gaps_grow_with_the_spread_and_vanish_without_it():
    bed = bumpy_bed()
    total = []
    for s in (0.0, 0.1, 0.2, 1.0 / 3.0):
        scene = jet_scene(15, 1, jet_release="gapped", jet_beta_spread=s)
        total.append(gaps(layout_intruder(scene, bed), 15, 1, scene.intruder_material.diameter_m).sum())
    assert total[0] == pytest.approx(0.0, abs=1e-12)
    assert all(a < b for a, b in zip(total, total[1:]))
    # no spread and no jitter: the touching jet, to rounding
    for rows, columns in ((15, 1), (5, 2)):
        touching = layout_intruder(jet_scene(rows, columns), bed)
        still = layout_intruder(
            jet_scene(rows, columns, jet_release="gapped", jet_beta_spread=0.0, jet_lateral_jitter_m=0.0), bed
        )
        assert np.allclose(still.pos, touching.pos, rtol=0, atol=1e-12)
        assert np.allclose(still.velocity, touching.velocity, rtol=0, atol=1e-12)
        assert still.fall_time_s == pytest.approx(touching.fall_time_s, rel=1e-12)


# -- validation ----------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(kind="jet", jet_release="apart"), "intruder.jet_release"),
        (dict(kind="jet", jet_beta_spread=-0.1), "intruder.jet_beta_spread"),
        (dict(kind="jet", jet_beta_spread=0.34), "intruder.jet_beta_spread"),
        (dict(kind="jet", jet_beta_spread="0.1"), "intruder.jet_beta_spread"),
        (dict(kind="jet", jet_lateral_jitter_m=-1e-4), "intruder.jet_lateral_jitter_m"),
        (dict(kind="jet", jet_lateral_jitter_m=2e-3), "intruder.jet_lateral_jitter_m"),
        (dict(kind="jet", release_seed=-1), "intruder.release_seed"),
        (dict(kind="jet", release_seed=1.5), "intruder.release_seed"),
        (dict(kind="rigid", jet_release="gapped"), "intruder.jet_release"),
        (dict(kind="flexible", jet_beta_spread=0.1), "intruder.jet_beta_spread"),
        (dict(kind="rigid", jet_lateral_jitter_m=0.0), "intruder.jet_lateral_jitter_m"),
        (dict(kind="rigid", release_seed=2), "intruder.release_seed"),
    ],
)
def test_bad_release_fields_are_one_line_errors(kwargs, field):
    with pytest.raises(SceneError) as exc:
        Intruder(**kwargs)
    msg = str(exc.value)
    assert msg.startswith(field) and "\n" not in msg


def test_release_fields_round_trip_through_json():
    scene = jet_scene(5, 2, jet_release="gapped", jet_beta_spread=0.2, release_seed=7)
    again = Scene.from_json(scene.to_json())
    assert again == scene and again.intruder.release_seed == 7
    with pytest.raises(SceneError, match="intruder.jet_release"):
        Scene.from_dict({"intruder": {"kind": "rigid", "jet_release": "gapped"}})


def test_cli_jet_release_option():
    from pymgran.cli import build_scene, make_parser

    parse = lambda *a: build_scene(make_parser().parse_args(["run", *a]))
    assert parse("--intruder", "jet").intruder.jet_release == "touching"
    assert parse("--intruder", "jet", "--rows", "5", "--jet-release", "gapped").intruder.jet_release == "gapped"
    with pytest.raises(SceneError, match="--jet-release"):
        parse("--jet-release", "gapped")  # the default intruder is a rigid rod


def test_cli_switching_a_gapped_scene_to_a_rod(tmp_path):
    from pymgran.cli import build_scene, make_parser

    f = tmp_path / "scene.json"
    f.write_text(jet_scene(5, 1, jet_release="gapped", release_seed=4).to_json())
    scene = build_scene(make_parser().parse_args(["run", "--scene", str(f), "--intruder", "rigid"]))
    assert scene.intruder.kind == "rigid" and scene.intruder.jet_release == "touching"
    assert scene.intruder.release_seed is None


# -- the engines take each bead's own start and damping ----------------------------
@pytest.mark.parametrize("engine", ["pymunk", "reference"])
def test_each_bead_keeps_its_own_velocity_and_damping_in_the_engines(engine):
    """Gapped beads spread far apart in an empty cell: each starts with its layout
    velocity and then follows the exact damped fall of its own beta_i."""
    from pymgran.engines import make_engine

    scene = jet_scene(5, 1, jet_release="gapped", seed=2).replace(engine=engine)
    bed = BedState.empty(WIDTH)
    lay = layout_intruder(scene, bed)
    assert np.ptp(lay.bead_beta) > 0 and np.ptp(lay.velocity[:, 1]) > 0
    apart = lay.pos + np.column_stack([np.zeros(5), 0.5 + 0.02 * np.arange(5)])
    eng = make_engine(scene, bed, dataclasses.replace(lay, pos=apart))
    assert np.allclose(eng.state().intruder_vel, lay.velocity, rtol=0, atol=1e-12)
    eng.step(int(round(0.02 / eng.dt)))
    k = lay.bead_beta / lay.bead_mass
    expect = [-damped_velocity(-v0, 9.81, ki, eng.time) for v0, ki in zip(lay.velocity[:, 1], k)]
    assert eng.state().intruder_vel[:, 1] == pytest.approx(expect, rel=1e-6)


@pytest.mark.parametrize("engine", ["pymunk", "reference"])
def test_a_gapped_jet_runs_on_a_small_bed(engine):
    from conftest import small_scene

    from pymgran.engines.pour import get_bed
    from pymgran.model.scene import RunControl
    from pymgran.run.simulate import simulate

    scene = small_scene("jet", n=5, jet_release="gapped").replace(engine=engine, run=RunControl(t_max_s=0.05))
    res = simulate(scene, None, progress=False)
    assert res["scene"]["intruder"]["jet_release"] == "gapped"
    assert res["sim_time_s"] == pytest.approx(0.05, abs=1e-3)
    assert math.isfinite(res["final_depth_m"]) and res["final_depth_m"] > -0.05
    assert res["impact_speed_m_s"] == layout_intruder(scene, get_bed(scene)).max_speed

"""Real runs of each intruder kind on a small bed."""

import json

import numpy as np
import pytest
from conftest import small_scene

from pymgran.model.scene import Scene
from pymgran.run.simulate import simulate

KINDS = [("rigid", {}), ("flexible", {}), ("jet", {"rows": 3, "columns": 2})]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for kind, extra in KINDS:
        d = tmp_path_factory.mktemp(kind)
        scene = small_scene(kind, n=5, h0=0.10, **extra)
        out[kind] = (scene, simulate(scene, d, progress=False), d)
    return out


@pytest.mark.parametrize("kind", [k for k, _ in KINDS])
def test_each_kind_ends_at_rest_below_the_surface(runs, kind):
    scene, res, d = runs[kind]
    assert res["at_rest"] and res["stop_reason"] == "rest"
    assert 0 < res["final_depth_m"] < scene.bed.depth_m
    assert res["final_depth_max_m"] > res["final_depth_m"]
    assert res["engine"] == "pymunk" and res["intruder"] == kind
    assert res["bed_particles"] > 100 and 0.7 < res["phi"] < 0.9
    assert res["stop_time_s"] < res["sim_time_s"] <= scene.run.t_max_s
    # rest means rest: the measured window speed is reported and below 1e-4 m/s
    w = scene.run.rest_window_s
    assert res["rest_window_s"] == pytest.approx(w)
    assert res["rest_displacement_max_m"] < scene.run.rest_displacement_m
    assert res["rest_speed_m_s"] == pytest.approx(res["rest_displacement_max_m"] / w) and res["rest_speed_m_s"] < 1e-4
    assert res["sim_time_s"] - res["stop_time_s"] == pytest.approx(w, abs=2e-3)
    # the wall flag follows its two criteria (where the rod drifts in an 8 cm cell is chaos, not a law)
    assert res["reached_wall"] is (res["wall_gap_min_m"] < 4 * 2.35e-3 or res["wall_grains_moved"] > 0)
    assert res["reached_floor"] is True and res["floor_grains_moved"] > 0
    for f in ("result.json", "track.csv", "track.npz", "scene.json"):
        assert (d / f).exists()
    assert Scene.load(d / "scene.json") == scene
    saved = json.loads((d / "result.json").read_text())
    assert saved["final_depth_m"] == res["final_depth_m"]
    assert Scene.from_dict(saved["scene"]) == scene


@pytest.mark.parametrize("kind", ["rigid", "flexible"])
def test_rod_tilt_grows_from_zero(runs, kind):
    _, res, d = runs[kind]
    track = np.genfromtxt(d / "track.csv", delimiter=",", names=True)
    assert track["tilt_deg"][0] == pytest.approx(0.0, abs=1e-6)
    assert res["final_tilt_deg"] > 1.0
    last = abs(track["tilt_deg"][-1])  # signed tip-to-tail tilt, (-180, 180]; the final one is its line's, 0-90
    assert 0.0 <= res["final_tilt_deg"] <= 90.0
    assert res["final_tilt_deg"] == pytest.approx(min(last, 180.0 - last), abs=1e-6)
    assert res["turn_side"] in ("left", "right")


def test_track_csv_matches_the_result(runs):
    scene, res, d = runs["jet"]
    track = np.genfromtxt(d / "track.csv", delimiter=",", names=True)
    assert set(track.dtype.names) >= {"t_s", "com_x_m", "com_y_m", "spread_x_m", "spread_y_m", "deepest_y_m", "depth_m"}
    assert track["depth_m"][-1] == pytest.approx(res["final_depth_m"], rel=1e-6)
    assert np.allclose(np.diff(track["t_s"]), 1.0 / scene.run.sample_hz)


@pytest.mark.slow
def test_same_seed_same_numbers(runs):
    scene, res, _ = runs["rigid"]
    again = simulate(scene, None, progress=False)
    for key in ("final_depth_m", "final_depth_max_m", "final_tilt_deg", "stop_time_s", "steps"):
        assert again[key] == res[key]


@pytest.mark.slow
def test_different_seed_different_run(runs):
    scene, res, _ = runs["rigid"]
    other = simulate(small_scene("rigid", n=5, h0=0.10, seed=1), None, progress=False)
    assert other["final_depth_m"] != res["final_depth_m"]


def test_a_bead_dropped_beside_a_wall_is_wall_limited():
    r, gap = 2.35e-3, 5e-3  # released 5 mm (about one diameter) from the right wall
    scene = small_scene("jet", n=1, h0=0.05, offset_m=0.04 - r - gap)
    res = simulate(scene, None, progress=False)
    assert res["wall_gap_min_m"] <= gap + 1e-9
    assert res["reached_wall"] is True


def test_the_cli_summary_says_when_a_run_is_limited_or_not_at_rest():
    from pymgran.cli import _run_warnings

    ok = dict(reached_floor=False, reached_wall=False, at_rest=True)
    assert _run_warnings(ok) == []
    bad = dict(
        reached_floor=True,
        reached_wall=True,
        at_rest=False,
        rest_speed_m_s=3e-4,
        rest_window_s=0.5,
        stop_reason="t_max",
    )
    notes = _run_warnings(bad)
    assert len(notes) == 3 and "floor-limited" in notes[0] and "wall-limited" in notes[1]
    assert "never came to rest (last 0.5 s: 0.300 mm/s)" in notes[2] and "t_max" in notes[2]


def test_build_run_is_the_one_assembly():
    import dataclasses

    from pymgran.engines.pour import get_bed
    from pymgran.run.observers import BedFreezer, BedReach, FrameCapture, RestDetector, StabilityGuard, TrackRecorder
    from pymgran.run.simulate import build_run

    scene = small_scene("rigid", n=3)
    bed = get_bed(scene)
    engine, obs = build_run(scene, bed)
    assert [type(o) for o in obs] == [StabilityGuard, TrackRecorder, RestDetector, BedReach]
    assert obs.rest.stop == scene.run.stop_at_rest and obs.layout.count == 3 and engine.name == scene.engine
    frozen = scene.replace(
        skip=dataclasses.replace(scene.skip, freeze_bed=True), run=dataclasses.replace(scene.run, stop_at_rest=False)
    )
    extra = TrackRecorder()
    engine, obs = build_run(frozen, bed, capture_hz=500.0, observers=[extra])
    assert [type(o) for o in obs] == [
        StabilityGuard,
        BedFreezer,
        TrackRecorder,
        RestDetector,
        BedReach,
        FrameCapture,
        TrackRecorder,
    ]
    assert list(obs)[-1] is extra and not obs.rest.stop


def test_no_skip_turns_every_skip_off_and_settles_a_new_bed():
    import dataclasses

    from pymgran.engines.pour import get_bed
    from pymgran.run.simulate import no_skip

    scene = small_scene("rigid", n=3, width=0.06, depth=0.05)
    scene = scene.replace(skip=dataclasses.replace(scene.skip, freeze_bed=True))
    cached = get_bed(scene)
    off, bed = no_skip(scene)
    assert not off.skip.freeze_bed and not off.run.stop_at_rest
    assert off.replace(skip=scene.skip, run=scene.run) == scene  # nothing else changed
    assert bed is not cached and np.array_equal(bed.pos, cached.pos)  # settled anew: the same bed

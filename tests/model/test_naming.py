"""Run folders that never overwrite each other: names that tell scenes apart, --overwrite."""

import dataclasses
import json

import pytest

from pymgran.cli import build_scene, main, make_parser
from pymgran.model.naming import run_name
from pymgran.model.scene import Scene

TINY = ["--bed-width", "0.08", "--bed-depth", "0.06", "--h0", "0.05", "--n", "3", "--t-max", "0.03", "--no-video"]


def name_of(*argv):
    return run_name(build_scene(make_parser().parse_args(["run", *argv])))


def test_default_scene_keeps_its_plain_name():
    assert run_name(Scene()) == Scene().name == "rigid15_h15cm_seed0_pymunk"


@pytest.mark.parametrize(
    "argv, word",
    [
        (["--fast"], "_fast"),
        (["--bed-depth", "0.1"], "_bed25x10cm"),
        (["--glass", "none"], "_glass-none"),
        (["--intruder", "jet", "--rows", "25", "--columns", "5", "--jet-release", "gapped"], "_gapped"),
        (["--dt", "5e-5"], "_dt5e-05s"),
        (["--iterations", "45"], "_it45"),
        (["--t-max", "0.5"], "_tmax0.5s"),
        (["--tilt", "10"], "_tilt10deg"),
    ],
)
def test_the_name_says_what_differs_from_the_default(argv, word):
    assert name_of(*argv).endswith(word)


def test_different_scenes_never_share_a_name():
    variants = [
        [],
        ["--fast"],
        ["--dt", "2.5e-4"],
        ["--iterations", "30"],
        ["--bed-depth", "0.1"],
        ["--bed-width", "0.1"],
        ["--glass", "none"],
        ["--glass", "constant", "--glass-weight-fraction", "0.5"],
        ["--glass", "constant", "--glass-weight-fraction", "0.25"],
        ["--t-max", "1"],
        ["--phi", "0.85"],
        ["--bed-depth", "0.1000000001"],
        ["--offset", "0.001"],
    ]
    names = [name_of(*v) for v in variants]
    # a field without a word of its own (a material constant) adds the scene's hash
    s = Scene()
    odd = s.replace(materials=dataclasses.replace(s.materials, eps=dataclasses.replace(s.materials.eps, friction=0.4)))
    names.append(run_name(odd))
    assert odd.hash()[:8] in names[-1]
    assert len(set(names)) == len(names), names


def test_fast_next_to_accurate_run_keeps_both(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *TINY]) == 0
    assert main(["run", *TINY, "--fast"]) == 0
    runs = sorted(p for p in (tmp_path / "renders").iterdir())
    assert [p.name for p in runs] == [
        "rigid3_h5cm_seed0_pymunk_bed8x6cm_tmax0.03s",
        "rigid3_h5cm_seed0_pymunk_fast_bed8x6cm_tmax0.03s",
    ]
    dts = [json.loads((p / "result.json").read_text())["dt_s"] for p in runs]
    assert dts == [1e-4, 2.5e-4]


def test_out_onto_a_run_needs_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", *TINY, "--out", str(out)]) == 0
    before = (out / "result.json").read_text()
    capsys.readouterr()
    assert main(["run", *TINY, "--fast", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "already holds a run" in err and "--overwrite" in err
    assert (out / "result.json").read_text() == before  # untouched
    assert main(["run", *TINY, "--fast", "--out", str(out), "--overwrite"]) == 0
    assert json.loads((out / "result.json").read_text())["dt_s"] == 2.5e-4
    # a folder without a run in it (no result.json) is simply used
    (tmp_path / "empty").mkdir()
    assert main(["run", *TINY, "--out", str(tmp_path / "empty")]) == 0


def test_glass_law_word_covers_its_calibrated_beta():
    """--glass none picks that law's beta: the word says it, no hash; a beta of one's own adds the hash."""
    assert name_of("--glass", "none") == "rigid15_h15cm_seed0_pymunk_glass-none"
    s = build_scene(make_parser().parse_args(["run", "--glass", "none"]))
    own = s.replace(
        materials=dataclasses.replace(s.materials, steel=dataclasses.replace(s.materials.steel, wall_damping_kg_s=3e-3))
    )
    assert run_name(own) == "rigid15_h15cm_seed0_pymunk_glass-none_" + own.hash()[:8]

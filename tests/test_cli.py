"""The command line: one-line errors with exit code 2, runs that repeat exactly."""

import json
import os
import subprocess
import sys

import pytest

from pymgran.cli import main

SMALL = ["--bed-width", "0.08", "--bed-depth", "0.06", "--h0", "0.05", "--n", "3", "--fast"]


@pytest.mark.parametrize(
    "argv, name",
    [
        (["run", "--n", "0"], "intruder.n"),
        (["run", "--n", "-2"], "intruder.n"),
        (["run", "--h0=-0.1"], "drop.h0_m"),
        (["run", "--dt", "0"], "pymunk.dt_s"),
        (["run", "--dt=-1e-4"], "pymunk.dt_s"),
        (["run", "--intruder", "banana"], "intruder.kind"),
        (["run", "--bed-depth", "3", "--bed-width", "0.1"], "cell.height_m"),
        (["run", "--bed-width", "0"], "cell.width_m"),
        (["run", "--intruder", "rigid", "--rows", "3"], "--rows"),
        (["run", "--n", "three"], "--n"),
        (["run", "--bed", "/nonexistent/bed.npz"], "bed file"),
        (["run", "--scene", "/nonexistent/scene.json"], "scene file"),
        (["run", "--glass", "sticky"], "--glass"),
        (["run", "--glass", "janssen", "--glass-weight-fraction", "0.5"], "glass.weight_fraction"),
        (["run", "--glass", "constant", "--glass-weight-fraction=-1"], "glass.weight_fraction"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, name, capsys):
    with pytest.raises(SystemExit) as ex:
        code = main(argv)
        raise SystemExit(code)
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert name in err and err.count("\n") == 1 and "Traceback" not in err


def test_malformed_files(tmp_path, capsys):
    bad_scene = tmp_path / "scene.json"
    bad_scene.write_text('{"intruder": {"kind": "rigid", "n": 0}}')
    assert main(["run", "--scene", str(bad_scene)]) == 2
    bad_scene.write_text("{oops")
    assert main(["run", "--scene", str(bad_scene)]) == 2
    bad_bed = tmp_path / "bed.npz"
    bad_bed.write_bytes(b"\x00\x01 not an npz")
    assert main(["run", "--bed", str(bad_bed)]) == 2
    text_bed = tmp_path / "bed.txt"
    text_bed.write_text("not a bed\n")
    assert main(["run", "--bed", str(text_bed)]) == 2
    errs = capsys.readouterr().err.strip().splitlines()
    assert len(errs) == 4 and all(e.startswith("pymgran: SceneError") for e in errs)
    # the malformed scene file is named, whether its JSON or its values are wrong
    assert str(bad_scene) in errs[0] and "intruder.n" in errs[0]
    assert str(bad_scene) in errs[1] and "not valid JSON" in errs[1]
    assert "not an npz bed file" in errs[3] and "pickled" not in errs[3]


def test_fast_preset_and_overrides():
    from pymgran.cli import build_scene, make_parser

    args = make_parser().parse_args(["run", "--fast"])
    assert (build_scene(args).pymunk.dt_s, build_scene(args).pymunk.iterations) == (2.5e-4, 30)
    args = make_parser().parse_args(["run", "--fast", "--iterations", "45"])
    assert build_scene(args).pymunk.iterations == 45
    assert build_scene(make_parser().parse_args(["run"])).pymunk.iterations == 60


def test_console_script_exit_code_and_one_line():
    env = dict(os.environ, PYMGRAN_NO_PROGRESS="1")
    p = subprocess.run(
        [sys.executable, "-m", "pymgran.cli", "run", "--n", "0"], capture_output=True, text=True, env=env
    )
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "intruder.n" in p.stderr and not p.stdout


def test_run_writes_outputs_and_scene_repeats_it(tmp_path, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", *SMALL, "--seed", "3", "--out", str(a)]) == 0
    assert "final depth" in capsys.readouterr().out
    assert main(["run", "--scene", str(a / "scene.json"), "--out", str(b)]) == 0
    ra, rb = (json.loads((d / "result.json").read_text()) for d in (a, b))
    for key in ("final_depth_m", "final_tilt_deg", "stop_time_s", "steps", "seed"):
        assert ra[key] == rb[key]
    assert ra["seed"] == 3 and ra["intruder"] == "rigid" and ra["n"] == 3
    assert (a / "track.csv").read_text() == (b / "track.csv").read_text()
    assert (a / "track.png").stat().st_size > 10_000 and (b / "track.png").is_file()  # with no renders asked


def test_bed_command_and_run_on_that_bed(tmp_path):
    bed = tmp_path / "bed.npz"
    assert main(["bed", "--bed-width", "0.08", "--bed-depth", "0.06", "--seed", "2", "--out", str(bed)]) == 0
    import numpy as np

    with np.load(bed) as z:
        assert {"pos", "radius", "mass", "surface_y", "phi", "walls"} <= set(z.files)
        n = len(z["radius"])
    out = tmp_path / "run"
    assert (
        main(["run", "--bed", str(bed), "--intruder", "jet", "--n", "2", "--h0", "0.05", "--fast", "--out", str(out)])
        == 0
    )
    res = json.loads((out / "result.json").read_text())
    assert res["bed_particles"] == n and res["seed"] == 2 and res["n"] == 2 and res["rows"] == 2
    assert res["scene"]["bed"]["file"] == str(bed.resolve())


def test_glass_options_reach_the_scene():
    from pymgran.cli import build_scene, make_parser

    glass = build_scene(
        make_parser().parse_args(["run", "--glass", "constant", "--glass-weight-fraction", "0.5"])
    ).glass
    assert (glass.law, glass.weight_fraction) == ("constant", 0.5)
    assert build_scene(make_parser().parse_args(["run", "--glass", "janssen"])).glass.law == "janssen"
    assert build_scene(make_parser().parse_args(["run"])).glass.law == "janssen"
    from pymgran.model.scene import Scene

    viscous = build_scene(make_parser().parse_args(["run", "--glass", "none"]))
    assert viscous.materials.steel.wall_damping_kg_s > 10 * Scene().materials.steel.wall_damping_kg_s


def test_run_summary_says_the_limits_in_words(tmp_path, capsys):
    """`pymgran run` prints, in words, what result.json flags: floor- or wall-limited, not at rest."""
    out = tmp_path / "run"
    argv = [
        "run",
        "--bed-width",
        "0.08",
        "--bed-depth",
        "0.06",
        "--h0",
        "0.05",
        "--n",
        "3",
        "--t-max",
        "0.03",
        "--no-video",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    res = json.loads((out / "result.json").read_text())
    assert (out / "track.png").is_file() and str(out / "track.png") in printed  # --no-video too
    assert not res["at_rest"] and "never came to rest" in printed and "ended on t_max" in printed
    assert ("floor-limited" in printed) == res["reached_floor"]
    assert ("wall-limited" in printed) == res["reached_wall"]


def test_drag_fit_and_energy_on_request_only(tmp_path, capsys):
    """--drag-fit and --energy add result.json's drag_fit / energy (and energy.csv); without them
    neither is there and nothing is computed."""
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", *SMALL, "--out", str(a)]) == 0
    ra = json.loads((a / "result.json").read_text())
    assert "drag_fit" not in ra and "energy" not in ra and not (a / "energy.csv").exists()
    capsys.readouterr()
    assert main(["run", *SMALL, "--out", str(b), "--drag-fit", "--energy"]) == 0
    out = capsys.readouterr().out
    assert "drag fit over" in out and "energy: in" in out and "residual" in out
    rb = json.loads((b / "result.json").read_text())
    assert rb["final_depth_m"] == ra["final_depth_m"]  # recording changes nothing
    kd = rb["drag_fit"]["katsuragi_durian"]
    assert set(kd["params"]) == {"kappa_n_m", "eta_kg_m"} and all(v >= 0 for v in kd["errors"].values())
    e = rb["energy"]
    assert e["ke_in_j"] > 0 and abs(e["residual_rel"]) < 0.05
    header = (b / "energy.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t_s" and "residual_j" in header

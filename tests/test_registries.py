"""One registry per choice: a glass law is one entry of glass.GLASS_LAWS and an engine one
entry of engines.REGISTRY; Scene validation, ``pymgran run`` (--glass, --engine, --help),
run names and the calibration lookup all take it from there.

The toy law double_janssen (twice janssen's coefficient) and the toy engine "toy" (the
pymunk engine under another name, a class of this module) are registered in one place
each and run through the command line on a small scene (~1 s a run).
"""

import json

import numpy as np
import pytest

from pymgran import engines
from pymgran.cli import main
from pymgran.engines.chipmunk import PymunkEngine
from pymgran.model.errors import SceneError
from pymgran.model.glass import GLASS_LAWS, GlassLaw, particle_limits
from pymgran.model.materials import CALIBRATION_ENV, calibration_path, load_calibration
from pymgran.model.scene import Glass, Scene

SMALL = [
    "--bed-width",
    "0.08",
    "--bed-depth",
    "0.06",
    "--h0",
    "0.05",
    "--n",
    "3",
    "--fast",
    "--t-max",
    "0.1",
    "--no-video",
]
CALLS = []


def _double_janssen(scene, bed_mass, bead_mass):
    CALLS.append(len(bed_mass))
    const, coeff = GLASS_LAWS["janssen"].limits(scene, bed_mass, bead_mass)
    return const, 2.0 * coeff


class ToyEngine(PymunkEngine):
    """The pymunk engine under another name."""

    name = "toy"
    built = 0

    def __init__(self, scene, bed, layout):
        type(self).built += 1
        super().__init__(scene, bed, layout)


@pytest.fixture
def toys(monkeypatch, tmp_path):
    """The toy law and the toy engine, each registered in its one registry; the toy engine's
    calibration is pymunk's (a calibration file whose janssen law gives "toy" pymunk's constants)."""
    monkeypatch.setitem(GLASS_LAWS, "double_janssen", GlassLaw(_double_janssen, "janssen x 2 (a test's toy)"))
    monkeypatch.setitem(engines.REGISTRY, "toy", (__name__, "ToyEngine"))
    data = json.loads(calibration_path().read_text())
    own = data["glass_laws"]["janssen"].setdefault("engines", {})
    own["toy"] = own.get("pymunk", {"materials": {}})
    (tmp_path / "calibration.json").write_text(json.dumps(data))
    monkeypatch.setenv(CALIBRATION_ENV, str(tmp_path / "calibration.json"))
    CALLS.clear()
    ToyEngine.built = 0


def _run(argv, out, capsys):
    assert main(["run", *SMALL, *argv, "--out", str(out)]) == 0, capsys.readouterr().err
    err = capsys.readouterr().err
    return json.loads((out / "result.json").read_text()), (out / "track.csv").read_text(), err


def test_toy_law_and_engine_run_through_the_command_line(toys, tmp_path, capsys):
    base, base_track, _ = _run([], tmp_path / "pymunk", capsys)
    assert not CALLS and ToyEngine.built == 0
    # the toy engine: built, and it is the pymunk engine, so the run repeats bit for bit
    toy, toy_track, _ = _run(["--engine", "toy"], tmp_path / "toy", capsys)
    assert ToyEngine.built == 1 and toy["scene"]["engine"] == "toy"
    assert toy_track == base_track and toy["final_depth_m"] == base["final_depth_m"]
    # the toy law: its limits are the ones the run uses, and it stops the rod elsewhere
    law, law_track, err = _run(["--glass", "double_janssen"], tmp_path / "law", capsys)
    assert CALLS and law["scene"]["glass"]["law"] == "double_janssen"
    assert law_track != base_track and law["final_depth_m"] != base["final_depth_m"]
    # no betas calibrated for it: one line says so and the materials keep the ones they had
    assert err.count("\n") == 1 and "no calibrated beta for glass law 'double_janssen'" in err
    janssen_beta = load_calibration("janssen")["steel"]["wall_damping_kg_s"]
    assert law["scene"]["materials"]["steel"]["wall_damping_kg_s"] == janssen_beta
    assert load_calibration("double_janssen") is None


def test_toy_law_limits_validation_names_and_help(toys, tmp_path, capsys, monkeypatch):
    scene = Scene(glass=Glass(law="double_janssen"))
    bed, beads = np.array([1e-6, 2e-6]), np.full(3, 0.44e-3)
    const, coeff = particle_limits(scene, bed, beads)
    ref = particle_limits(Scene(glass=Glass(law="janssen")), bed, beads)
    assert np.array_equal(const, ref[0]) and np.array_equal(coeff, 2 * ref[1]) and coeff.max() > 0
    # validation: the toy is known, takes no weight fraction, and is named among the laws
    with pytest.raises(SceneError, match="glass.weight_fraction is for glass.law = 'constant', not 'double_janssen'"):
        Glass(law="double_janssen", weight_fraction=0.5)
    with pytest.raises(SceneError, match="^glass.law must be one of none, constant, janssen, double_janssen, got 'x'$"):
        Glass(law="x")
    with pytest.raises(SceneError, match="^glass.law must be one of .*double_janssen"):
        load_calibration("x")
    assert Scene(engine="toy").engine == "toy"
    with pytest.raises(SceneError, match="^engine must be one of pymunk, reference, toy, got 'box2d'$"):
        Scene(engine="box2d")
    # the default run folder names the law
    monkeypatch.chdir(tmp_path)
    assert main(["run", *SMALL, "--t-max", "0.002", "--glass", "double_janssen"]) == 0
    assert [p.name for p in (tmp_path / "renders").iterdir()] == [
        "rigid3_h5cm_seed0_pymunk_fast_bed8x6cm_glass-double_janssen_tmax0.002s"
    ]
    # --help lists both toys: the parser is built when main runs
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--engine {pymunk,reference,toy}" in text and "--glass {none,constant,janssen,double_janssen}" in text
    assert "double_janssen = janssen x 2 (a test's toy)" in text


def test_without_the_toys_they_are_refused(capsys):
    assert "double_janssen" not in GLASS_LAWS and "toy" not in engines.REGISTRY
    for argv in (["--glass", "double_janssen"], ["--engine", "toy"]):
        with pytest.raises(SystemExit) as ex:
            main(["run", *argv])
        assert ex.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and "--glass" in err[0] and "--engine" in err[1]


def test_every_calibrated_law_is_registered():
    laws = json.loads(calibration_path().read_text())["glass_laws"]
    assert set(laws) <= set(GLASS_LAWS)
    assert set(laws) >= {Glass.law}  # the default law has its betas

"""The Python API, and docs/python_api.md's example run exactly as written."""

import re
from pathlib import Path

import numpy as np
import pytest

from pymgran import api
from pymgran.model.errors import SceneError

DOC = Path(__file__).resolve().parents[1] / "docs" / "python_api.md"


def example_code() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), re.S)
    assert len(blocks) == 2, "docs/python_api.md should hold two python examples: the API's, an observer's"
    return blocks[0]


def test_the_documented_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(example_code(), str(DOC), "exec"), {})
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("y_F ") and " cm, tilt " in out[0] and "samples; deepest" in out[1]
    d = tmp_path / "renders" / "api_example"
    for name in ("result.json", "track.csv", "scene.json", "states.npz", "run.mp4", "snapshots.png"):
        assert (d / name).is_file(), name


def test_scene_overrides_sections_and_dotted_paths():
    s = api.scene({"bed.depth_m": 0.1, "drop.h0_m": 0.1}, intruder={"kind": "flexible", "n": 10})
    assert (s.bed.depth_m, s.drop.h0_m, s.intruder.kind, s.intruder.n) == (0.1, 0.1, "flexible", 10)
    assert s.intruder.material == "magnet"  # the new kind's own material
    jet = api.scene(intruder={"kind": "jet", "rows": 25, "columns": 5}, engine="reference")
    assert (jet.intruder.n, jet.intruder.material, jet.engine) == (125, "steel", "reference")
    assert api.scene(intruder={"kind": "jet", "n": 4}).intruder.rows == 4
    back = api.scene(base=jet, intruder={"kind": "rigid", "n": 3})
    assert (back.intruder.kind, back.intruder.rows, back.intruder.n) == ("rigid", None, 3)
    with pytest.raises(SceneError, match="bed.depth_m"):
        api.scene(bed={"depth_m": -1})
    with pytest.raises(SceneError, match="'depth'"):
        api.scene(bed={"depth": 0.1})
    with pytest.raises(SceneError, match="scene.bed is a section"):
        api.scene(bed=0.1)


def test_run_in_memory_gives_arrays_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    s = api.scene(
        intruder={"n": 3}, bed={"depth_m": 0.06}, cell={"width_m": 0.08}, drop={"h0_m": 0.05}, run={"t_max_s": 0.05}
    )
    r = api.run(s, progress=False)
    assert r.out is None and list(tmp_path.iterdir()) == []
    assert isinstance(r.track["depth_m"], np.ndarray) and r.pos.shape == (len(r.track["t_s"]), 3, 2)
    assert r.track["depth_m"][-1] == pytest.approx(r.result["final_depth_m"])
    with pytest.raises(SceneError, match="needs an out folder"):
        api.run(s, frames=True)


def test_a_new_glass_law_takes_its_calibrated_beta_like_the_cli():
    from pymgran.cli import build_scene, make_parser

    cli = build_scene(make_parser().parse_args(["run", "--glass", "none"]))
    assert api.scene(glass={"law": "none"}) == cli
    own = api.scene(glass={"law": "none"}, materials={"steel": {"wall_damping_kg_s": 2e-5}})
    assert own.materials.steel.wall_damping_kg_s == 2e-5


def test_the_readme_shows_the_documented_example():
    """The README's Python example is docs/python_api.md's, which the test above runs."""
    readme = (DOC.parents[1] / "README.md").read_text()
    assert re.findall(r"```python\n(.*?)```", readme, re.S) == [example_code()]

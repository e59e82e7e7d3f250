"""The force recorder in a run: off by default (no columns, no arrays, the same
trajectory), on it fills track.npz and track.csv's force columns; the CLI's
--forces-plot draws the figure."""

import csv
import os
import sys

import numpy as np
import pytest

from pymgran.cli import main
from pymgran.engines.base import Engine
from pymgran.model.errors import SceneError
from pymgran.model.scene import RunControl
from pymgran.run.observers import ForceRecorder
from pymgran.run.simulate import simulate

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
from conftest import small_scene  # noqa: E402


def _header(path):
    with open(path) as fh:
        return next(csv.reader(fh))


def test_forces_in_the_track_and_the_same_run_without(tmp_path):
    scene = small_scene(kind="rigid", n=5).replace(run=RunControl(t_max_s=0.1))
    on = simulate(scene, tmp_path / "on", progress=False, forces=True)
    off = simulate(scene, tmp_path / "off", progress=False)
    a, b = np.load(tmp_path / "on" / "track.npz"), np.load(tmp_path / "off" / "track.npz")
    assert np.array_equal(a["pos"], b["pos"])  # recording changes nothing
    assert "contact" not in b and "forces" not in off
    n = len(a["t"])
    assert a["contact"].shape == (n, 5, 2) and a["contact_moment"].shape == (n, 5)
    assert a["glass_viscous"].shape == a["glass_static"].shape == (n, 5, 2)
    assert np.isnan(a["contact"][0]).all() and np.isfinite(a["contact"][1:]).all()
    assert np.abs(a["contact"][1:]).max() > 0  # the bed pushed it
    assert np.array_equal(on["forces"]["contact"][1:], a["contact"][1:])
    head = _header(tmp_path / "on" / "track.csv")
    assert head[-7:] == ["force_x_n", "force_y_n", "torque_n_m", "lead_x_n", "lead_y_n", "tail_x_n", "tail_y_n"]
    assert "force_x_n" not in _header(tmp_path / "off" / "track.csv")


def test_an_engine_without_forces_is_refused():
    class NoForces(Engine):
        name = "plain"

    with pytest.raises(SceneError, match="plain engine cannot record"):
        ForceRecorder().start(NoForces(), None, None)


def test_cli_forces_plot(tmp_path, capsys):
    png = tmp_path / "forces.png"
    argv = [
        "run",
        "--bed-width",
        "0.08",
        "--bed-depth",
        "0.06",
        "--h0",
        "0.05",
        "--n",
        "4",
        "--tilt",
        "20",
        "--t-max",
        "0.1",
        "--out",
        str(tmp_path / "run"),
        "--forces-plot",
        str(png),
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert png.stat().st_size > 10000 and "|F1| > |F2| in" in out
    assert "contact" in np.load(tmp_path / "run" / "track.npz")

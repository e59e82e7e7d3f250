"""Tests of pymgran.render.track_plot: track.png from a synthetic track.npz and result.json."""

import json

import numpy as np
import pytest
from PIL import Image

from pymgran.model.errors import SceneError
from pymgran.render.track_plot import DPI, FIGSIZE_IN, track_figure, track_plot

SURFACE, RADIUS, WIDTH = 0.20, 0.0025, 0.25


def rod_track(beads=5, samples=200):
    """A rod entering tip first at x = 12 cm, its tip turning right to 40 degrees as it sinks 6 cm."""
    t = np.arange(samples) * 1e-3
    s = np.linspace(0.0, 1.0, samples)
    cx, cy, tilt = 0.12 + 0.02 * s, SURFACE + 0.01 - 0.06 * np.sqrt(s), np.radians(40.0 * s)
    off = ((beads - 1) / 2 - np.arange(beads)) * 2 * RADIUS  # bead 0 (the tip) lowest
    pos = np.stack([cx[:, None] + off * np.sin(tilt)[:, None], cy[:, None] - off * np.cos(tilt)[:, None]], axis=-1)
    return t, pos


def jet_track(beads=6, samples=150):
    t = np.arange(samples) * 1e-3
    rng = np.random.default_rng(4)
    x0, y0 = rng.normal(0.12, 0.005, beads), rng.normal(SURFACE + 0.01, 0.005, beads)
    sink = 0.05 * np.sqrt(np.linspace(0.0, 1.0, samples))
    pos = np.stack([np.broadcast_to(x0, (samples, beads)), y0[None, :] - sink[:, None]], axis=-1)
    return t, pos


def result_for(kind, n, rows=None, columns=None):
    return {
        "intruder": kind,
        "n": n,
        "rows": rows,
        "columns": columns,
        "final_depth_m": 0.05,
        "final_tilt_deg": None if kind == "jet" else 40.0,
        "at_rest": True,
        "stop_time_s": 0.1,
        "scene": {"cell": {"width_m": WIDTH}},
    }


def write_run(tmp_path, name, t, pos, result):
    d = tmp_path / name
    d.mkdir()
    np.savez_compressed(d / "track.npz", t=t, pos=pos, radius=RADIUS, surface_y=SURFACE)
    (d / "result.json").write_text(json.dumps(result))
    return d


def lines_by_label(ax):
    return {ln.get_label(): ln for ln in ax.get_lines()}


def test_a_rod_has_its_path_depth_and_tilt(tmp_path):
    t, pos = rod_track()
    fig = track_plot(t, pos, RADIUS, SURFACE, result_for("rigid", 5))
    cell, depth, tilt = fig.axes
    assert len(fig.axes) == 3
    assert (cell.get_xlabel(), cell.get_ylabel()) == ("x (cm)", "y (cm)")
    assert depth.get_ylabel() == "depth of the centre (cm)" and tilt.get_ylabel() == "tilt from vertical (deg)"
    assert tilt.get_xlabel() == "t since impact (ms)"
    assert cell.get_xlim() == pytest.approx((0.0, WIDTH * 100))
    paths = lines_by_label(cell)
    assert {"tip", "centre", "tail"} <= set(paths)
    assert np.allclose(paths["tip"].get_xydata(), pos[:, 0] * 100)  # first bead
    assert np.allclose(paths["tail"].get_xydata(), pos[:, -1] * 100)  # last bead
    assert np.allclose(paths["centre"].get_xydata(), pos.mean(axis=1) * 100)
    surface = [ln for ln in cell.get_lines() if ln.get_label() == "bed surface"]
    assert len(surface) == 1 and np.allclose(surface[0].get_ydata(), SURFACE * 100)
    d_line = depth.get_lines()[0]
    assert np.allclose(d_line.get_xdata(), t * 1000)
    assert np.allclose(d_line.get_ydata(), (SURFACE - pos.mean(axis=1)[:, 1]) * 100)
    assert depth.yaxis_inverted()  # deeper is lower
    tilt_line = tilt.get_lines()[0]
    assert tilt_line.get_ydata()[0] == pytest.approx(0.0, abs=1e-9)
    assert tilt_line.get_ydata()[-1] == pytest.approx(40.0)  # tip to the right of the tail: positive
    assert "rigid rod, 5 beads" in fig.get_suptitle() and "5.00 cm" in fig.get_suptitle()

    run = write_run(tmp_path, "rod", t, pos, result_for("rigid", 5))
    png = track_figure(run)
    assert png == run / "track.png" and png.stat().st_size > 10_000
    with Image.open(png) as im:
        assert im.size == (int(FIGSIZE_IN[0] * DPI), int(FIGSIZE_IN[1] * DPI))


def test_a_jet_draws_every_bead_and_its_centre_of_mass_without_tilt(tmp_path):
    t, pos = jet_track()
    fig = track_plot(t, pos, RADIUS, SURFACE, result_for("jet", 6, rows=3, columns=2))
    assert len(fig.axes) == 2
    cell, depth = fig.axes
    (beads,) = cell.collections
    assert len(beads.get_segments()) == 6
    assert np.allclose(beads.get_segments()[2], pos[:, 2] * 100)
    assert np.allclose(lines_by_label(cell)["centre of mass"].get_xydata(), pos.mean(axis=1) * 100)
    assert depth.get_ylabel() == "depth of the centre of mass (cm)" and depth.get_xlabel() == "t since impact (ms)"
    assert np.allclose(depth.get_lines()[0].get_ydata(), (SURFACE - pos.mean(axis=1)[:, 1]) * 100)
    assert "jet 3 x 2" in fig.get_suptitle()

    png = track_figure(
        write_run(tmp_path, "jet", t, pos, result_for("jet", 6, rows=3, columns=2)), tmp_path / "figs" / "jet.png"
    )
    assert png == tmp_path / "figs" / "jet.png" and png.stat().st_size > 10_000


def test_a_single_bead_has_no_tilt():
    t, pos = rod_track(beads=1)
    fig = track_plot(t, pos, RADIUS, SURFACE, result_for("rigid", 1))
    assert len(fig.axes) == 2 and fig.axes[1].get_ylabel() == "depth of the bead (cm)"
    assert np.allclose(lines_by_label(fig.axes[0])["bead"].get_xydata(), pos[:, 0] * 100)
    assert "a single bead" in fig.get_suptitle()


def test_bad_input_is_a_one_line_error(tmp_path):
    with pytest.raises(SceneError, match="has no track.npz"):
        track_figure(tmp_path)
    t, pos = rod_track()
    with pytest.raises(SceneError, match=r"pos must be \(samples >= 1, beads >= 1, 2\)"):
        track_plot(t[:-1], pos, RADIUS, SURFACE, result_for("rigid", 5))

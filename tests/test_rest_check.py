"""scenarios/rest_check.py's measurement on synthetic tracks: where the criterion stops a
track, and how far the intruder goes after that stop."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

spec = importlib.util.spec_from_file_location(
    "rest_check", Path(__file__).parent.parent / "scenarios" / "rest_check.py"
)
rest_check = importlib.util.module_from_spec(spec)
spec.loader.exec_module(rest_check)

DT = 1e-3
SURFACE_Y = 0.2


def _track(slip_at: int | None, slip_m: float):
    t = np.arange(600) * DT
    pos = np.tile([[[0.1, 0.15]]], (len(t), 1, 1))
    pos[:100, 0, 1] += np.linspace(0.03, 0.0, 100)  # falls, stops dead at sample 99
    if slip_at is not None:
        pos[slip_at:, 0, 1] -= slip_m  # a late slip, down
    return t, pos


def test_a_stop_that_holds_misses_nothing():
    t, pos = _track(None, 0.0)
    row = rest_check.later_check("jet", t, pos, 2.35e-3, SURFACE_Y, 0.05, 5e-6)
    assert row["stop_s"] == pytest.approx(0.149)
    assert row["later_displacement_m"] == 0.0 and row["y_stop_m"] == row["y_end_m"]


def test_a_late_slip_is_what_the_stop_missed():
    t, pos = _track(400, 2e-5)
    row = rest_check.later_check("jet", t, pos, 2.35e-3, SURFACE_Y, 0.05, 5e-6)
    assert row["stop_s"] == pytest.approx(0.149)
    assert row["later_displacement_m"] == pytest.approx(2e-5)
    assert row["y_end_m"] - row["y_stop_m"] == pytest.approx(2e-5)


def test_a_track_that_never_rests_has_no_stop():
    t, pos = _track(None, 0.0)
    pos[:, 0, 1] -= 1e-3 * t  # creeps at 1 mm/s throughout
    row = rest_check.later_check("jet", t, pos, 2.35e-3, SURFACE_Y, 0.05, 5e-6)
    assert np.isnan(row["stop_s"]) and np.isnan(row["later_displacement_m"])

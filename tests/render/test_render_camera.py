"""Tests of pymgran.render.camera (follow views, intruder track)."""

import numpy as np
import pytest

from pymgran.render import follow


def test_follow_tracks_and_snaps():
    track = np.column_stack([np.linspace(0.0, 0.05, 11), np.linspace(0.2, 0.1, 11)])
    track[3] = np.nan
    views = follow(track, 0.06, 0.04, 2000.0)
    assert len(views) == 11
    assert {(v.width_px, v.height_px) for v in views} == {(120, 80)}
    for k, v in enumerate(views):
        exp = track[2] if k == 3 else track[k]
        assert v.center == pytest.approx(tuple(exp), abs=1 / 2000)
        assert abs(v.x0_m * 2000 - round(v.x0_m * 2000)) < 1e-6
    clamped = follow(track, 0.06, 0.04, 2000.0, bounds=(-0.01, 0.1, 0.0, 0.15))
    for v in clamped:
        x_lo, x_hi, y_lo, y_hi = v.bounds
        assert x_lo >= -0.01 - 1e-3 and x_hi <= 0.1 + 1e-3 and y_hi <= 0.15 + 1e-3
    smooth = follow(track, 0.06, 0.04, 2000.0, smooth_frames=3)
    assert smooth[5].center == pytest.approx(tuple(track[5]), abs=1e-3)

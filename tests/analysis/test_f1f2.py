"""pymgran/analysis/f1f2.py on synthetic rod tracks whose answers are known by construction."""

import numpy as np
import pytest

from pymgran.analysis.f1f2 import analyse, lead_lag_s, normal_halves, rod_normal, running_mean

K = 6
D = 0.005


def rod_track(theta_deg, centre_y):
    """(samples, K, 2) bead positions of a straight rod, tip (bead 0) below, at signed
    tilts theta (tip to the right for theta > 0), centre at (0, centre_y)."""
    th = np.radians(np.asarray(theta_deg, float))
    u = np.stack([np.sin(th), -np.cos(th)], axis=-1)  # tail -> tip
    s = (np.arange(K)[::-1] - (K - 1) / 2) * D  # bead 0 farthest along u
    return np.stack([np.zeros_like(th), centre_y], axis=-1)[:, None, :] + s[None, :, None] * u[:, None, :]


def normal_load(pos, tip_n, tail_n):
    """Contact forces along the rod's normal: tip_n on each tip-half bead, tail_n on each tail-half one."""
    n = rod_normal(pos)
    w = np.r_[np.full(K // 2, 1.0), np.full(K // 2, 0.0)]
    mag = tip_n * w + tail_n * (1 - w)
    return mag[None, :, None] * n[:, None, :]


def test_rod_normal_and_halves():
    pos = rod_track([0.0], np.array([0.0]))
    assert np.allclose(rod_normal(pos), [[1.0, 0.0]])  # vertical rod, tip down: n = z x (0, -1) = (1, 0)
    f1, f2 = normal_halves(pos, normal_load(pos, 2.0, 0.5))
    assert f1[0] == pytest.approx(3 * 2.0) and f2[0] == pytest.approx(3 * 0.5)


def test_f1_above_f2_and_a_torque_that_tilts_the_rod():
    """The study's picture: the rod tilts from 10 to 60 deg while sinking; the grains push
    its tip half harder than its tail half, along the normal that turns it away from the
    vertical (counter-clockwise for a positive tilt): every count is 1."""
    t = np.arange(0, 0.2, 1e-3)
    theta = 10 + 250 * t
    pos = rod_track(theta, -0.5 * t)
    f = normal_load(pos, 1e-2, 4e-3)  # along +n (upward, against the sinking): counter-clockwise
    out = analyse(t, pos, f)
    assert out["samples"] > 150
    assert out["f1_gt_f2"] == 1.0 and out["torque_with_rotation"] == 1.0 and out["torque_tilts"] == 1.0
    assert out["first_s"] == pytest.approx(t[0], abs=2e-3) and 10 < out["tilt_deg_when"] < 60
    assert out["f1_gt_f2_early"] == out["f1_gt_f2_late"] == 1.0


def test_early_and_late_halves():
    """F1 wins in the first 60 ms only: early 1, late 0 of the halves of the tilted samples."""
    t = np.arange(0, 0.12, 1e-3)
    pos = rod_track(20 + 100 * t, -0.5 * t)
    f = np.where((t < 0.06)[:, None, None], normal_load(pos, 2e-3, 1e-3), normal_load(pos, 1e-3, 2e-3))
    out = analyse(t, pos, f, smooth_s=0.0)
    assert out["f1_gt_f2_early"] == 1.0 and out["f1_gt_f2_late"] == 0.0
    assert out["last_s"] == pytest.approx(0.059, abs=1e-9)


def test_f2_above_f1_turns_the_rod_back():
    t = np.arange(0, 0.2, 1e-3)
    pos = rod_track(30 - 100 * t, -0.5 * t)  # a left-turning, 30 -> 10 deg rod
    out = analyse(t, pos, normal_load(pos, 1e-3, 5e-3))
    assert out["f1_gt_f2"] == 0.0 and out["torque_tilts"] == 0.0 and np.isnan(out["first_s"])
    assert out["torque_with_rotation"] == 1.0


def test_upright_or_resting_rods_are_left_out():
    t = np.arange(0, 0.1, 1e-3)
    pos = rod_track(np.full_like(t, 2.0), -0.5 * t)  # below tilt_min
    assert analyse(t, pos, normal_load(pos, 1, 0))["samples"] == 0
    pos = rod_track(np.full_like(t, 40.0), np.zeros_like(t))  # tilted but still
    out = analyse(t, pos, normal_load(pos, 1, 0))
    assert out["samples"] == 0 and np.isnan(out["f1_gt_f2"])


def test_lead_lag_finds_a_known_shift():
    dt = 1e-3
    t = np.arange(0, 0.5, dt)
    a = np.sin(2 * np.pi * 7 * t)
    assert lead_lag_s(a, np.roll(a, 6), dt) == pytest.approx(6e-3)  # b is a, 6 ms later: a leads
    assert lead_lag_s(a, np.roll(a, -4), dt) == pytest.approx(-4e-3)
    assert np.isnan(lead_lag_s(np.zeros_like(t), a, dt))


def test_running_mean_skips_nan():
    x = np.array([np.nan, 1.0, 2.0, 3.0, 4.0])
    assert np.allclose(running_mean(x, 3), [1.0, 1.5, 2.0, 3.0, 3.5])
    assert np.array_equal(running_mean(x, 1)[1:], x[1:])

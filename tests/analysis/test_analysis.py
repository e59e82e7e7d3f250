"""Track analysis on synthetic arrays."""

import numpy as np
import pytest

from pymgran.analysis.track import buckling, final_numbers, jet_stats, rod_points, tilt_deg


def rod(theta_deg, n=5, d=1.0):
    th = np.radians(theta_deg)
    s = (np.arange(n) - (n - 1) / 2) * d
    # tip (bead 0) at the bottom; theta > 0 puts the tip to the right
    return np.column_stack([-s * np.sin(th), s * np.cos(th)])


@pytest.mark.parametrize("theta", [0.0, 30.0, -45.0, 90.0, -90.0])
def test_tilt_convention(theta):
    assert tilt_deg(rod(theta)) == pytest.approx(theta)
    out = final_numbers("rigid", rod(theta) + (0, -5), 0.5, 0.0)
    assert out["final_tilt_deg"] == pytest.approx(abs(theta))
    assert out["final_depth_m"] == pytest.approx(5.0)


@pytest.mark.parametrize(
    "theta, folded, side", [(95.0, 85.0, "right"), (-94.0, 86.0, "left"), (180.0, 0.0, "none"), (135.0, 45.0, "right")]
)
def test_final_tilt_is_an_axis_angle_in_0_90(theta, folded, side):
    """A rod rolled past horizontal (tip above tail) reports the angle of its line from the
    vertical, 0-90 deg, not 94-95 deg; the signed track tilt keeps the full range."""
    assert tilt_deg(rod(theta)) == pytest.approx(theta if theta != 180.0 else 180.0)
    out = final_numbers("rigid", rod(theta), 0.5, 0.0)
    assert 0.0 <= out["final_tilt_deg"] <= 90.0
    assert out["final_tilt_deg"] == pytest.approx(folded, abs=1e-9)
    if side != "none":
        assert out["turn_side"] == side


def test_rod_points_and_depth():
    p = rod(0.0)
    pts = rod_points(p)
    assert np.allclose(pts["tip"], p[0]) and np.allclose(pts["tail"], p[-1]) and np.allclose(pts["centre"], 0)
    out = final_numbers("rigid", p + (0, -10), 0.5, 0.0)
    assert out["final_depth_max_m"] == pytest.approx(10 + 2 + 0.5)


def test_buckling_sign():
    straight = rod(45.0)
    assert buckling(straight) == pytest.approx(0.0, abs=1e-12)
    bent = straight.copy()
    bent[-1] += (0.0, -0.3)  # tail drops below the tip-centre line
    assert buckling(bent) > 0


def test_jet_stats():
    p = np.array([[[0.0, 0.0], [2.0, 0.0], [1.0, 3.0]]])
    js = jet_stats(p, 0.5)
    assert np.allclose(js["com"], [[1.0, 1.0]]) and js["deepest_y"][0] == -0.5
    assert js["spread_x"][0] == pytest.approx(np.std([0, 2, 1]))


def test_fit_saturation_recovers_known_parameters_within_its_errors():
    from pymgran.analysis.track import fit_saturation, saturation

    rng = np.random.default_rng(3)
    n = np.repeat([1, 2, 3, 5, 7, 10, 15, 20, 30], 5)
    y = saturation(n, 0.12, 6.0) + rng.normal(0, 0.005, len(n))
    f = fit_saturation(n, y)
    assert f["runs"] == 45 and abs(f["rms_m"] - 0.005) < 0.0015
    assert abs(f["a_m"] - 0.12) < 3 * f["a_err_m"] and f["a_err_m"] < 0.01
    assert abs(f["n_star"] - 6.0) < 3 * f["n_star_err"] and f["n_star_err"] < 1.5
    # too little data to fix two parameters: no numbers pretending otherwise
    bad = fit_saturation([5, 5, 5], [0.1, 0.11, 0.09])
    assert np.isnan(bad["a_m"]) and bad["a_err_m"] == np.inf

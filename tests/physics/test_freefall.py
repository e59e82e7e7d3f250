"""The exact damped fall used to skip the flight through the empty cell."""

import math

import pytest

from pymgran.physics.freefall import damped_distance, damped_velocity, fall_speed


def test_undamped_fall_is_torricelli():
    v, t = fall_speed(0.15, 9.81, 0.0)
    assert v == pytest.approx(math.sqrt(2 * 9.81 * 0.15), rel=1e-12)
    assert t == pytest.approx(math.sqrt(2 * 0.15 / 9.81), rel=1e-12)


@pytest.mark.parametrize("k", [0.1, 1.0, 20.0])
def test_damped_fall_matches_the_ode(k):
    """Integrate m dv/dt = m g - beta v finely and compare with the closed form."""
    from scipy.integrate import solve_ivp

    g, h = 9.81, 0.15
    v, t = fall_speed(h, g, k)
    sol = solve_ivp(lambda _, y: [y[1], g - k * y[1]], (0, t), [0, 0], rtol=1e-12, atol=1e-14)
    assert sol.y[0, -1] == pytest.approx(h, rel=1e-8)
    assert sol.y[1, -1] == pytest.approx(v, rel=1e-8)
    assert damped_distance(g, k, t) == pytest.approx(h, rel=1e-12)
    assert v < math.sqrt(2 * g * h)
    assert damped_velocity(0.0, g, k, 1e6) == pytest.approx(g / k)

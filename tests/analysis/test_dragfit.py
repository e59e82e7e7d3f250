"""dragfit.py on synthetic tracks: the laws' own motions, sampled like the camera (1000 Hz),
must give back the constants they were made with (stated tolerances)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pymgran.analysis import dragfit

G = 9.81
M = 7.2e-3  # kg: a rigid rod of 15
V0 = 1.7  # m/s: the impact from 0.15 m


def track(force, hz=1000.0, t_end=0.3, noise_m=0.0, seed=0):
    """z(t) of m z'' = m g - force(z, v) from z = 0, v = V0, until v = 0; then held (as at rest)."""

    def rhs(_t, y):
        return [y[1], G - force(y[0], y[1]) / M]

    stop = lambda _t, y: y[1]  # noqa: E731
    stop.terminal, stop.direction = True, -1
    sol = solve_ivp(rhs, (0, t_end), [0.0, V0], events=stop, dense_output=True, rtol=1e-10, atol=1e-13)
    t = np.arange(-0.01, t_end, 1.0 / hz)
    t_stop = sol.t[-1]
    z = np.where(t < 0, V0 * t, sol.sol(np.clip(t, 0, t_stop))[0])
    return t, z + noise_m * np.random.default_rng(seed).standard_normal(len(t))


@pytest.mark.parametrize("kappa, eta", [(2.0, 0.02), (0.8, 0.05)])
def test_katsuragi_durian_recovered(kappa, eta):
    t, z = track(lambda z, v: kappa * z + eta * v * v)
    fit = dragfit.fit_track(t, z, M, G)["katsuragi_durian"]
    assert fit["params"]["kappa_n_m"] == pytest.approx(kappa, rel=0.01)  # measured: within 0.03 %
    assert fit["params"]["eta_kg_m"] == pytest.approx(eta, rel=0.01)
    assert fit["r2"] > 0.99


def test_poncelet_recovered():
    f0, eta = 0.12, 0.03
    t, z = track(lambda z, v: f0 + eta * v * v)
    fit = dragfit.fit_track(t, z, M, G)["poncelet"]
    assert fit["params"]["f0_n"] == pytest.approx(f0, rel=0.01)  # measured: within 0.1 %
    assert fit["params"]["eta_kg_m"] == pytest.approx(eta, rel=0.01)


def test_noisy_track_within_its_errors():
    """1 um position noise (far above the tracks' 9 digits): the constants within 5 % and
    within 4 standard errors (+ 1 %) of the truth (measured: 0.05 %, 1.5 errors)."""
    kappa, eta = 2.0, 0.02
    t, z = track(lambda z, v: kappa * z + eta * v * v, noise_m=1e-6)
    fit = dragfit.fit_track(t, z, M, G)["katsuragi_durian"]
    for name, true in (("kappa_n_m", kappa), ("eta_kg_m", eta)):
        assert fit["params"][name] == pytest.approx(true, rel=0.05)
        assert abs(fit["params"][name] - true) < 4 * fit["errors"][name] + 0.01 * true


def test_predict_and_window():
    t, z = track(lambda z, v: 2.0 * z + 0.02 * v * v)
    kin = dragfit.kinematics(t, z)
    idx = dragfit.fit_window(kin)
    assert kin.z[idx[0]] > 0 and kin.v[idx[-1]] >= dragfit.STOP_FRACTION * V0 * 0.9
    fit = dragfit.fit_force("katsuragi_durian", kin.z[idx], kin.v[idx], dragfit.drag_force(kin, M, G)[idx])
    pred = fit.predict(kin.z[idx], kin.v[idx])
    assert np.sqrt(np.mean((pred - dragfit.drag_force(kin, M, G)[idx]) ** 2)) == pytest.approx(fit.rms_n, rel=1e-9)


def test_bad_input():
    with pytest.raises(ValueError, match="law must be"):
        dragfit.fit_force("stokes", [1, 2, 3], [1, 2, 3], [1, 2, 3])
    with pytest.raises(ValueError, match="too short"):
        dragfit.kinematics([0.0, 1.0], [0.0, 1.0])

"""Drag-law fits from an intruder's centre-of-mass track (pure numpy / scipy).

Depth z (m, positive down from the bed's free surface), velocity v = dz/dt and
acceleration a = d2z/dt2 come from one Savitzky-Golay filter of z(t)
(scipy.signal.savgol_filter, a cubic over ``window_s``). Newton's law along the
vertical, m a = m g - F, gives the resisting force the bed and the glass exert,

    F = m (g - a)                                    (N, upward positive),

which is fitted, by linear least squares with the parameters' standard errors
(scipy.optimize.curve_fit's covariance), to
  * Katsuragi-Durian: F = kappa z + eta v^2           (kappa N/m, eta kg/m), i.e.
    m dv/dt = m g - kappa z - eta v^2 (Katsuragi & Durian, Nat. Phys. 3, 420, 2007);
  * Poncelet:         F = f0 + eta v^2                 (f0 N, eta kg/m): a depth-
    independent static resistance plus inertial drag (Poncelet's law as used for
    projectiles in sand).
The fit window is the penetration itself: from half a filter window after the
impact (z > 0) to the first
time v falls below ``stop_fraction`` of the impact speed (after that the glass's
static friction and the bed's jamming hold the intruder, which neither law
describes). Limits: the filter smears the impact transient over ~window_s / 2;
the COM is the mean of the beads (every intruder's beads weigh the same).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: Savitzky-Golay window (s) and polynomial order of the smoothing of z(t)
WINDOW_S = 0.011
POLYORDER = 3
#: the fit ends when the speed first drops below this fraction of the impact speed
STOP_FRACTION = 0.05
LAWS = ("katsuragi_durian", "poncelet")


@dataclass(frozen=True)
class Kinematics:
    t: np.ndarray  # s
    z: np.ndarray  # m, down from the surface (smoothed)
    v: np.ndarray  # m/s, down positive
    a: np.ndarray  # m/s^2, down positive


def _window(t, window_s: float, polyorder: int) -> tuple[int, float]:
    """(odd filter length in samples, sample interval s) of a uniform clock t."""
    t = np.asarray(t, float)
    if len(t) < 3:
        raise ValueError(f"a track of {len(t)} samples is too short for a drag fit")
    dt = float(np.median(np.diff(t)))
    if not np.allclose(np.diff(t), dt, rtol=1e-3, atol=1e-9):
        raise ValueError("the track is not uniformly sampled")
    n = max(polyorder + 2, int(round(window_s / dt)) | 1)
    n = min(n, len(t) if len(t) % 2 else len(t) - 1)
    if n <= polyorder:
        raise ValueError(f"a track of {len(t)} samples is too short for a drag fit")
    return n, dt


def smooth(t, y, window_s: float = WINDOW_S, polyorder: int = POLYORDER) -> np.ndarray:
    """y(t) through the same Savitzky-Golay filter as the kinematics (e.g. a recorded force,
    to compare it with m (g - a) at the same resolution)."""
    from scipy.signal import savgol_filter

    n, _ = _window(t, window_s, polyorder)
    return savgol_filter(np.asarray(y, float), n, polyorder, mode="interp")


def kinematics(t, z, window_s: float = WINDOW_S, polyorder: int = POLYORDER) -> Kinematics:
    """Smoothed z and its first two derivatives on a uniform sample clock (Savitzky-Golay)."""
    from scipy.signal import savgol_filter

    t, z = np.asarray(t, float), np.asarray(z, float)
    n, dt = _window(t, window_s, polyorder)
    zs = savgol_filter(z, n, polyorder, mode="interp")
    v = savgol_filter(z, n, polyorder, deriv=1, delta=dt, mode="interp")
    a = savgol_filter(z, n, polyorder, deriv=2, delta=dt, mode="interp")
    return Kinematics(t, zs, v, a)


def fit_window(kin: Kinematics, stop_fraction: float = STOP_FRACTION, window_s: float = WINDOW_S) -> np.ndarray:
    """Indices of the penetration: from half a filter window after the impact (the first
    z > 0; the filter smears the impact's jump of a over that) to the first v below
    stop_fraction x the impact speed."""
    inside = np.flatnonzero(kin.z > 0)
    if len(inside) == 0:
        return inside
    i0 = inside[0]
    v0 = max(float(kin.v[i0 : i0 + 3].max()), 1e-12)
    slow = np.flatnonzero(kin.v[i0:] < stop_fraction * v0)
    i1 = i0 + (slow[0] if len(slow) else len(kin.v) - i0)
    dt = float(kin.t[1] - kin.t[0])
    return np.arange(i0 + int(np.ceil(0.5 * window_s / dt)), i1)


def _design(law: str, z, v):
    if law == "katsuragi_durian":
        return np.column_stack([z, v * v])
    if law == "poncelet":
        return np.column_stack([np.ones_like(z), v * v])
    raise ValueError(f"law must be one of {', '.join(LAWS)}, got {law!r}")


@dataclass(frozen=True)
class DragFit:
    law: str
    params: dict  # name -> value (SI)
    errors: dict  # name -> standard error
    r2: float  # coefficient of determination of F
    rms_n: float  # rms residual of F, N
    samples: int

    def predict(self, z, v) -> np.ndarray:
        return _design(self.law, np.asarray(z, float), np.asarray(v, float)) @ np.array(list(self.params.values()))

    def to_dict(self) -> dict:
        return asdict(self)


_NAMES = {"katsuragi_durian": ("kappa_n_m", "eta_kg_m"), "poncelet": ("f0_n", "eta_kg_m")}


def fit_force(law: str, z, v, force) -> DragFit:
    """Least-squares fit of force (N) to the law's form in z (m), v (m/s), with standard errors."""
    from scipy.optimize import curve_fit

    z, v, force = (np.asarray(x, float) for x in (z, v, force))
    X = _design(law, z, v)
    if len(force) <= X.shape[1]:
        raise ValueError(f"{len(force)} samples cannot fit the {X.shape[1]} parameters of {law}")
    p0 = np.linalg.lstsq(X, force, rcond=None)[0]
    p, cov = curve_fit(lambda _x, *q: X @ np.array(q), np.zeros(len(force)), force, p0=p0)
    res = force - X @ p
    ss = float(np.sum((force - force.mean()) ** 2))
    names = _NAMES[law]
    err = np.sqrt(np.clip(np.diag(cov), 0, None))
    return DragFit(
        law,
        dict(zip(names, map(float, p))),
        dict(zip(names, map(float, err))),
        1.0 - float(np.sum(res**2)) / ss if ss > 0 else float("nan"),
        float(np.sqrt(np.mean(res**2))),
        len(force),
    )


def drag_force(kin: Kinematics, mass_kg: float, gravity: float) -> np.ndarray:
    """F = m (g - a), N: the bed's and the glass's resistance on the intruder (upward positive)."""
    return mass_kg * (gravity - kin.a)


def fit_track(
    t, z, mass_kg: float, gravity: float, *, window_s: float = WINDOW_S, stop_fraction: float = STOP_FRACTION
) -> dict:
    """Both laws fitted to a centre-of-mass track; a JSON-ready dict (SI units):
    {'window_s', 'fit_t0_s', 'fit_t1_s', 'impact_speed_m_s', <law>: DragFit.to_dict()}
    (a law is None when the penetration has too few samples)."""
    kin = kinematics(t, z, window_s)
    idx = fit_window(kin, stop_fraction, window_s)
    out = {
        "window_s": window_s,
        "stop_fraction": stop_fraction,
        "mass_kg": mass_kg,
        "impact_speed_m_s": float(kin.v[kin.z > 0][0]) if np.any(kin.z > 0) else None,
        "fit_t0_s": float(kin.t[idx[0]]) if len(idx) else None,
        "fit_t1_s": float(kin.t[idx[-1]]) if len(idx) else None,
    }
    force = drag_force(kin, mass_kg, gravity)
    for law in LAWS:
        out[law] = fit_force(law, kin.z[idx], kin.v[idx], force[idx]).to_dict() if len(idx) > 4 else None
    return out


def com_depth(pos: np.ndarray, surface_y: float) -> np.ndarray:
    """The centre of mass's depth below the surface (m) from track.npz's pos (samples, beads, 2)."""
    return surface_y - np.asarray(pos, float)[..., 1].mean(axis=-1)

"""The study's F1 / F2 test on a recorded rod track (plain numpy, no engine imports).

The study's argument: once a rod is tilted, its tip meets grains at rest and feels a
normal force F1, while its tail moves through grains the tip has set moving and feels
F2 < F1; the difference is a torque about the centre of mass that tilts the rod further.
Here, per sample:
  n    = z x u, u the unit vector from the tail to the tip (the rod's normal);
  F1   = sum of contact_i . n over the tip half (beads 0 .. k//2 - 1), F2 likewise over
         the tail half (the last k//2 beads; an odd rod's middle bead is in neither), N;
  tau  = the contact torque about the centre of mass (forces.torque_about), N m, positive
         counter-clockwise, which is the sense that drives the signed tilt theta up
         (d theta / dt = omega, analysis.tilt_deg's convention);
  F1 > F2 is read on the magnitudes, |F1| > |F2|. Both are smoothed by a centred
  running mean over smooth_s first (the contact forces of a granular bed flicker from one
  millisecond to the next). Tilted: tilt_min_deg <= |theta| <= 90 - tilt_min_deg; moving:
  the centre's speed above moving_m_s. Limits: a flexible rod's u is its tip-tail chord.
"""

from __future__ import annotations

import numpy as np

from ..physics.forces import torque_about
from .track import tilt_deg

#: defaults of analyse: smoothing window (s), the tilt that counts as tilted (deg), the
#: speed that counts as moving (m/s), the longest lag looked at (s)
SMOOTH_S = 0.005
TILT_MIN_DEG = 5.0
MOVING_M_S = 0.01
MAX_LAG_S = 0.02


def rod_normal(pos: np.ndarray) -> np.ndarray:
    """n = z x u, u the unit tail-to-tip vector; pos (..., k, 2) -> (..., 2)."""
    u = pos[..., 0, :] - pos[..., -1, :]
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return np.stack([-u[..., 1], u[..., 0]], axis=-1)


def normal_halves(pos: np.ndarray, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F1, F2): the contact force's component along the rod's normal summed over the tip
    half and over the tail half, N (signed along rod_normal). pos, contact (..., k, 2)."""
    fn = (contact * rod_normal(pos)[..., None, :]).sum(axis=-1)
    h = pos.shape[-2] // 2
    return fn[..., :h].sum(axis=-1), fn[..., pos.shape[-2] - h :].sum(axis=-1)


def running_mean(x: np.ndarray, width: int) -> np.ndarray:
    """Centred running mean over width samples (odd; 1: unchanged), NaN-aware; the ends
    average what they have."""
    x = np.asarray(x, float)
    if width <= 1:
        return x.copy()
    ok = np.isfinite(x)
    k = np.ones(width)
    num = np.convolve(np.where(ok, x, 0.0), k, mode="same")
    den = np.convolve(ok.astype(float), k, mode="same")
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def series(t, pos, contact, moment=None, smooth_s: float = SMOOTH_S) -> dict:
    """Per-sample series of a rod track: t_s, tilt_deg, omega_rad_s (d theta/dt), speed_m_s
    (the centre's), f1_n, f2_n, torque_n_m (the last three smoothed over smooth_s)."""
    t = np.asarray(t, float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    width = max(1, int(round(smooth_s / dt)) | 1)
    theta = tilt_deg(pos)
    omega = np.gradient(np.unwrap(np.radians(theta)), t) if len(t) > 1 else np.zeros_like(t)
    centre = pos.mean(axis=-2)
    speed = np.hypot(*np.gradient(centre, t, axis=0).T) if len(t) > 1 else np.zeros_like(t)
    f1, f2 = normal_halves(pos, contact)
    tau = torque_about(pos, contact, moment)
    return {
        "t_s": t,
        "tilt_deg": theta,
        "omega_rad_s": omega,
        "speed_m_s": speed,
        "f1_n": running_mean(f1, width),
        "f2_n": running_mean(f2, width),
        "torque_n_m": running_mean(tau, width),
    }


def lead_lag_s(a: np.ndarray, b: np.ndarray, dt: float, max_lag_s: float = MAX_LAG_S) -> float:
    """The lag (s, within +- max_lag_s) at which a, shifted later, best correlates with b
    (Pearson, over the overlap): > 0 when a leads b. NaN if either is constant or too short."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    m = int(round(max_lag_s / dt))
    if len(a) < 2 * m + 3 or a.std() == 0 or b.std() == 0:
        return float("nan")
    lags = np.arange(-m, m + 1)
    pairs = [(a[: len(a) - L], b[L:]) if L >= 0 else (a[-L:], b[: len(b) + L]) for L in lags]
    corr = [np.corrcoef(x, y)[0, 1] if x.std() > 0 and y.std() > 0 else -np.inf for x, y in pairs]
    return float(lags[int(np.argmax(corr))] * dt)


def analyse(
    t,
    pos,
    contact,
    moment=None,
    *,
    smooth_s: float = SMOOTH_S,
    tilt_min_deg: float = TILT_MIN_DEG,
    moving_m_s: float = MOVING_M_S,
    max_lag_s: float = MAX_LAG_S,
) -> dict:
    """The F1 / F2 test on one rod track; keys (fractions of the tilted, moving samples):
    samples (how many), f1_gt_f2 (|F1| > |F2|), f1_gt_f2_early / _late (the same in the
    first and the second half of those samples in time), first_s / last_s (the first and last time it
    holds), tilt_deg_when (the median |tilt| where it holds), torque_with_rotation
    (sign tau = sign omega: the torque drives the rotation under way), torque_tilts
    (tau turns the rod away from the vertical: sign theta, or -sign theta once it has rolled
    past horizontal), lead_s (the lag at which tau best
    correlates with omega, > 0: the torque leads the rotation). NaN where nothing counts."""
    s = series(t, pos, contact, moment, smooth_s)
    th = s["tilt_deg"]
    a = np.abs(th)
    a = np.minimum(a, 180.0 - a)
    sel = (
        (a >= tilt_min_deg)
        & (a <= 90.0 - tilt_min_deg)
        & (s["speed_m_s"] > moving_m_s)
        & np.isfinite(s["f1_n"])
        & np.isfinite(s["f2_n"])
        & np.isfinite(s["torque_n_m"])
    )
    n = int(sel.sum())
    nan = float("nan")
    out = {
        "samples": n,
        "f1_gt_f2": nan,
        "f1_gt_f2_early": nan,
        "f1_gt_f2_late": nan,
        "first_s": nan,
        "last_s": nan,
        "tilt_deg_when": nan,
        "torque_with_rotation": nan,
        "torque_tilts": nan,
        "lead_s": nan,
    }
    if n == 0:
        return out
    holds = np.abs(s["f1_n"]) > np.abs(s["f2_n"])
    # the sense of rotation that takes the rod away from the vertical: +theta below 90 deg, -theta past it
    away = np.sign(th) * np.where(np.abs(th) <= 90.0, 1.0, -1.0)
    tau, om = s["torque_n_m"][sel], s["omega_rad_s"][sel]
    h = holds[sel]
    out.update(
        f1_gt_f2=float(h.mean()),
        f1_gt_f2_early=float(h[: (n + 1) // 2].mean()),
        f1_gt_f2_late=float(h[(n + 1) // 2 :].mean()) if n > 1 else nan,
        torque_with_rotation=float(np.mean(np.sign(tau) == np.sign(om))),
        torque_tilts=float(np.mean(np.sign(tau) == away[sel])),
    )
    when = sel & holds
    if when.any():
        out.update(
            first_s=float(s["t_s"][when][0]), last_s=float(s["t_s"][when][-1]), tilt_deg_when=float(np.median(a[when]))
        )
    idx = np.flatnonzero(sel)
    span = slice(idx[0], idx[-1] + 1)  # the tilted, moving stretch, whole (lags need contiguous samples)
    dt = float(np.median(np.diff(s["t_s"])))
    out["lead_s"] = lead_lag_s(np.nan_to_num(s["torque_n_m"][span]), s["omega_rad_s"][span], dt, max_lag_s)
    return out

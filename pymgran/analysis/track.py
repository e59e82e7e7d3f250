"""Plain functions on recorded arrays: tracks, depths, tilt. No engine imports.

Conventions: y up; depth measured downward from the bed's initial
free surface; tilt is the angle of the rod's tip-to-tail axis from the vertical,
0 as released, 90 degrees horizontal, signed positive when the tip is to the
right of the tail.
"""

from __future__ import annotations

import numpy as np


def rod_points(pos: np.ndarray) -> dict:
    """Tip (bead 0), centre (centre of mass, equal beads) and tail (last bead).

    pos: (samples, beads, 2) or (beads, 2)."""
    return {"tip": pos[..., 0, :], "centre": pos.mean(axis=-2), "tail": pos[..., -1, :]}


def tilt_deg(pos: np.ndarray) -> np.ndarray:
    """Signed tilt of the tip-to-tail axis from the vertical, degrees in (-180, 180]."""
    tip, tail = pos[..., 0, :], pos[..., -1, :]
    return np.degrees(np.arctan2(tip[..., 0] - tail[..., 0], tail[..., 1] - tip[..., 1]))


def jet_stats(pos: np.ndarray, radius: float) -> dict:
    """Centre of mass, horizontal and vertical spread (standard deviations) and the
    deepest bead's lowest point of a jet. pos: (samples, beads, 2)."""
    return {
        "com": pos.mean(axis=-2),
        "spread_x": pos[..., 0].std(axis=-1),
        "spread_y": pos[..., 1].std(axis=-1),
        "deepest_y": pos[..., 1].min(axis=-1) - radius,
    }


def depth_below(surface_y: float, y) -> np.ndarray:
    return surface_y - np.asarray(y)


def buckling(pos: np.ndarray) -> np.ndarray:
    """Signed distance of the tail from the tip-centre line (m), positive when the
    tail lies below that line: the study's sign that a flexible rod buckles."""
    tip, tail = pos[..., 0, :], pos[..., -1, :]
    centre = pos.mean(axis=-2)
    u = centre - tip
    norm = np.linalg.norm(u, axis=-1)
    norm = np.where(norm > 0, norm, 1.0)
    w = tail - tip
    cross = (u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]) / norm
    # the normal that points down, whichever way the rod leans
    sign = np.where(u[..., 0] >= 0, -1.0, 1.0)
    return sign * cross


def track_table(kind: str, t: np.ndarray, pos: np.ndarray, radius: float, surface_y: float) -> dict:
    """Columns of track.csv, name -> array. Names carry their units."""
    cols = {"t_s": t}
    if kind == "jet":
        js = jet_stats(pos, radius)
        cols.update(
            com_x_m=js["com"][:, 0],
            com_y_m=js["com"][:, 1],
            spread_x_m=js["spread_x"],
            spread_y_m=js["spread_y"],
            deepest_y_m=js["deepest_y"],
            depth_m=depth_below(surface_y, js["com"][:, 1]),
        )
    else:
        pts = rod_points(pos)
        for name in ("tip", "centre", "tail"):
            cols[f"{name}_x_m"] = pts[name][:, 0]
            cols[f"{name}_y_m"] = pts[name][:, 1]
        cols["tilt_deg"] = tilt_deg(pos)
        cols["depth_m"] = depth_below(surface_y, pts["centre"][:, 1])
        if kind == "flexible":
            cols["buckling_m"] = buckling(pos)
    return cols


def final_numbers(kind: str, pos_final: np.ndarray, radius: float, surface_y: float) -> dict:
    """final_depth_m (centre of mass), final_depth_max_m (deepest point), final_tilt_deg, turn_side.

    final_tilt_deg: the angle between the rod's tip-tail line and the vertical,
    0-90 degrees (0 upright, 90 lying flat), whichever end is higher: a rod that
    rolled a few degrees past horizontal (tip above tail, signed tilt 95 deg in
    track.csv) has 85. turn_side: the side of the tail the tip is on (the sign
    of the signed tilt)."""
    com_y = pos_final[:, 1].mean()
    out = {
        "final_depth_m": float(surface_y - com_y),
        "final_depth_max_m": float(surface_y - (pos_final[:, 1].min() - radius)),
    }
    if kind == "jet":
        out["final_tilt_deg"] = None
        out["turn_side"] = None
    else:
        tilt = float(tilt_deg(pos_final))
        out["final_tilt_deg"] = min(abs(tilt), 180.0 - abs(tilt))
        out["turn_side"] = "right" if tilt > 0 else ("left" if tilt < 0 else "none")
    return out


def saturation(n, a, n_star):
    """The study's fit of final depth against intruder size: y_F = A (1 - exp(-N / N*))."""
    return a * -np.expm1(-np.asarray(n, float) / n_star)


def fit_saturation(n, y_f) -> dict:
    """Least-squares fit of y_F = A (1 - exp(-N / N*)) to single runs (scipy's curve_fit).

    n, y_f: one entry per run (not per-N means, so the scatter over seeds sets the
    uncertainties: the covariance is scaled by the residual variance). Returns A (m),
    N*, their standard errors, the residual RMS (m) and the number of runs; the
    errors are inf when the data cannot fix both parameters (fewer than three runs
    or N values, or a fit that does not converge)."""
    from scipy.optimize import curve_fit

    n, y_f = np.asarray(n, float), np.asarray(y_f, float)
    out = {
        "a_m": float("nan"),
        "a_err_m": float("inf"),
        "n_star": float("nan"),
        "n_star_err": float("inf"),
        "rms_m": float("nan"),
        "runs": int(len(n)),
    }
    if len(n) < 3 or len(np.unique(n)) < 2:
        return out
    guess = (float(y_f.max()), float(max(np.median(n), 1.0)))
    try:
        p, cov = curve_fit(saturation, n, y_f, p0=guess, bounds=([0.0, 1e-3], [np.inf, 1e4]))
    except (RuntimeError, ValueError):
        return out
    err = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else np.full(2, np.inf)
    out.update(
        a_m=float(p[0]),
        a_err_m=float(err[0]),
        n_star=float(p[1]),
        n_star_err=float(err[1]),
        rms_m=float(np.sqrt(np.mean((saturation(n, *p) - y_f) ** 2))),
    )
    return out

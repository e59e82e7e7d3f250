"""Several realisations from one bed: drop positions on a wide bed, tested for independence.

Runs: each bed seed b (m beds) at each lateral offset o (k drop positions), every run on a
fresh copy of the same settled bed. Two-way analysis of variance without replication of
y[b, o] (N = m k runs): mean squares of beds MS_b = k sum_b (ybar_b - ybar)^2 / (m - 1),
of offsets MS_o = m sum_o (ybar_o - ybar)^2 / (k - 1) and the residual MS_r; each tested
against MS_r with the F distribution (scipy.stats.f). Drops on one bed are as independent
as separate seeds when neither the bed nor the position explains the spread: then the sd
across positions on one bed, sqrt(MS_within), matches the sd across beds at one position.
Only beds with a finite, unlimited (no floor or wall flag) depth at every offset count.
"""

from __future__ import annotations

import math

import numpy as np

from .paired import is_limited, limited


def _balanced(rows, arm_col: str, key: str):
    """(seeds, offsets, y[m, k]) over the seeds with a usable value at every offset."""
    ok = [r for r in rows if r.get(key) is not None and math.isfinite(r[key]) and not is_limited(r)]
    offsets = sorted({r[arm_col] for r in rows})
    by = {(r["seed"], r[arm_col]): r[key] for r in ok}
    seeds = sorted(s for s in {r["seed"] for r in rows} if all((s, o) in by for o in offsets))
    return (
        seeds,
        offsets,
        np.array([[by[(s, o)] for o in offsets] for s in seeds], float).reshape(len(seeds), len(offsets)),
    )


def spread(rows, arm_col: str = "offset_m", key: str = "final_depth_m") -> dict:
    """The two-way table of one scene's rows (see the module docstring): means, sds, F and p."""
    from scipy import stats

    seeds, offsets, y = _balanced(rows, arm_col, key)
    m, k = y.shape
    out = dict(
        beds=m,
        offsets=k,
        runs=len(rows),
        used=m * k,
        mean=math.nan,
        sem=math.nan,
        sd_within_bed=math.nan,
        sd_across_beds=math.nan,
        F_bed=math.nan,
        p_bed=math.nan,
        F_offset=math.nan,
        p_offset=math.nan,
    )
    if m < 2 or k < 2:
        return out
    grand = y.mean()
    bed_mean, off_mean = y.mean(axis=1), y.mean(axis=0)
    ms_b = k * np.sum((bed_mean - grand) ** 2) / (m - 1)
    ms_o = m * np.sum((off_mean - grand) ** 2) / (k - 1)
    resid = y - bed_mean[:, None] - off_mean[None, :] + grand
    df_r = (m - 1) * (k - 1)
    ms_r = np.sum(resid**2) / df_r
    ms_within = np.sum((y - bed_mean[:, None]) ** 2) / (m * (k - 1))
    ms_across = np.sum((y - off_mean[None, :]) ** 2) / (k * (m - 1))
    f_b, f_o = (ms_b / ms_r, ms_o / ms_r) if ms_r > 0 else (math.inf, math.inf)
    return dict(
        out,
        mean=float(grand),
        sem=float(y.std(ddof=1) / math.sqrt(y.size)),
        sd_within_bed=float(math.sqrt(ms_within)),
        sd_across_beds=float(math.sqrt(ms_across)),
        F_bed=float(f_b),
        p_bed=float(stats.f.sf(f_b, m - 1, df_r)),
        F_offset=float(f_o),
        p_offset=float(stats.f.sf(f_o, k - 1, df_r)),
        offset_means=[float(v) for v in off_mean],
        bed_means=[float(v) for v in bed_mean],
        offset_values=offsets,
        seeds=seeds,
    )


def summary(rows, arm_col: str = "offset_m") -> list[str]:
    """One line per scene: beds x offsets used, <y_F> +- sem, the two sds, the F tests."""
    lines = [
        "scene       beds x offsets (runs)  <y_F> (cm)      sd on one bed  sd across beds   "
        "F_bed (p)       F_offset (p)   limited"
    ]
    for label in dict.fromkeys(r["scene"] for r in rows):
        mine = [r for r in rows if r["scene"] == label]
        s = spread(mine, arm_col)
        lines.append(
            f"{label:11s} {s['beds']:2d} x {s['offsets']:d} ({s['runs']:3d})          "
            f"{s['mean'] * 100:6.2f} +- {s['sem'] * 100:4.2f}   {s['sd_within_bed'] * 100:6.2f}"
            f"         {s['sd_across_beds'] * 100:6.2f}         {s['F_bed']:5.2f} ({s['p_bed']:.2f})"
            f"    {s['F_offset']:5.2f} ({s['p_offset']:.2f})   {limited(mine):4d}"
        )
    return lines

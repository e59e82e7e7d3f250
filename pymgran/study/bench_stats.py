"""The benchmark's statistics: errors against the converged reference, seed means,
the Pareto front of CPU time against error, the skip table and the recommendation.

error_rel = |y_F - y_F,conv| / y_F,conv per run (same scene and bed seed);
error_mean_rel = |<y_F> - <y_F,conv>| / <y_F,conv> over seeds, with the two means'
standard errors combined (error_sem_rel); track_rms_m = RMS distance between two
centre tracks on a 1 ms grid. Rows are the dicts of bench.run_job.
"""

from __future__ import annotations

import math

import numpy as np


def track_rms(t_a, c_a, t_b, c_b) -> float:
    """RMS distance between two centre tracks over the time both cover (1 ms grid)."""
    t_end = min(t_a[-1], t_b[-1])
    if t_end <= 0:
        return float("nan")
    t = np.linspace(0.0, t_end, max(2, int(t_end / 1e-3) + 1))
    a = np.column_stack([np.interp(t, t_a, c_a[:, i]) for i in range(2)])
    b = np.column_stack([np.interp(t, t_b, c_b[:, i]) for i in range(2)])
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


def attach_errors(rows: list[dict], ref_dt: float) -> None:
    """error_rel, y_conv_m, track_rms_m of every grid row against the reference at ref_dt (same scene, seed)."""
    conv = {
        (r["scene"], r["seed"]): r
        for r in rows
        if r["group"] == "grid"
        and r["engine"] == "reference"
        and r["status"] == "ok"
        and not r.get("frozen")
        and abs(r["dt_s"] - ref_dt) < 1e-12
    }
    for r in rows:
        if r["group"] != "grid" or r["status"] != "ok":
            continue
        c = conv.get((r["scene"], r["seed"]))
        if c is None:
            continue
        r["y_conv_m"] = c["final_depth_m"]
        r["error_rel"] = abs(r["final_depth_m"] - c["final_depth_m"]) / c["final_depth_m"]
        r["track_rms_m"] = track_rms(r["_t"], r["_c"], c["_t"], c["_c"])


KEY = ("scene", "engine", "dt_s", "iterations", "collision_slop_m", "collision_bias", "frozen")


def config_key(r):
    return tuple(bool(r.get(k)) if k == "frozen" else r[k] for k in KEY)


def pareto_mask(x, y) -> np.ndarray:
    """True for points no other point beats in both x and y (lower is better)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.ones(len(x), bool)
    for i in range(len(x)):
        keep[i] = not np.any((x <= x[i]) & (y <= y[i]) & ((x < x[i]) | (y < y[i])))
    return keep


def summarise(rows: list[dict]) -> list[dict]:
    groups: dict = {}
    failed: dict = {}
    for r in rows:
        if r["group"] == "grid" and r["status"] == "ok" and r.get("y_conv_m") is not None:
            groups.setdefault(config_key(r), []).append(r)
        elif r["group"] == "grid" and r["status"] != "ok":
            failed[config_key(r)] = failed.get(config_key(r), 0) + 1
    ref5 = {}
    out = []
    for key, rs in groups.items():
        y = np.array([r["final_depth_m"] for r in rs])
        yc = np.array([r["y_conv_m"] for r in rs])
        s = dict(zip(KEY, key))
        s.update(
            seeds=len(rs),
            failed=failed.get(key, 0),
            wall_s_median=float(np.median([r["wall_s"] for r in rs])),
            cpu_s_median=float(np.median([r["cpu_s"] for r in rs])),
            y_mean_m=float(y.mean()),
            y_sem_m=float(y.std(ddof=1) / math.sqrt(len(y))) if len(y) > 1 else None,
            y_conv_mean_m=float(yc.mean()),
            error_mean_rel=float(abs(y.mean() - yc.mean()) / yc.mean()),
            # how well the seeds resolve that error: the two means' standard errors combined
            # (chaos makes a run and its converged twin independent draws)
            error_sem_rel=(
                float(math.hypot(y.std(ddof=1), yc.std(ddof=1)) / math.sqrt(len(y)) / yc.mean())
                if len(y) > 1 and not np.array_equal(y, yc)
                else None
            ),  # None: converged itself
            error_rel_mean=float(np.mean([r["error_rel"] for r in rs])),
            track_rms_m_mean=float(np.nanmean([r["track_rms_m"] for r in rs])),
        )
        if s["engine"] == "reference" and abs(s["dt_s"] - 5e-6) < 1e-12 and not s["frozen"]:
            ref5[s["scene"]] = s["cpu_s_median"]
        out.append(s)
    for s in out:
        s["speedup_vs_ref5us"] = ref5[s["scene"]] / s["cpu_s_median"] if s["scene"] in ref5 else None
    for scene in {s["scene"] for s in out}:
        for s in out:
            s.setdefault("pareto", False)  # a configuration with a failed run is never on the front
        mine = [s for s in out if s["scene"] == scene and not s["failed"]]
        mask = pareto_mask([s["cpu_s_median"] for s in mine], [max(s["error_mean_rel"], 1e-4) for s in mine])
        for s, m in zip(mine, mask):
            s["pareto"] = bool(m)
    out.sort(key=lambda s: (s["scene"], s["engine"], s["cpu_s_median"]))
    return out


def skip_table(rows) -> list[dict]:
    """Per skip variant: median wall time, speed-up of all_on over it, y_F change against all_on per seed."""
    sk = [r for r in rows if r["group"] in ("skip", "width") and r["status"] == "ok"]
    by = {}
    for r in sk:
        by.setdefault((r["group"], r["variant"]), {})[r["seed"]] = r
    on = by.get(("skip", "all_on"), {})
    out = []
    for (group, variant), seeds in by.items():
        ref = on if group == "skip" else by.get(("width", "x1_" + variant.split("_", 1)[1]), {})
        common = sorted(set(seeds) & set(ref))
        dy = [seeds[s]["final_depth_m"] - ref[s]["final_depth_m"] for s in common]
        rel = [abs(d) / ref[s]["final_depth_m"] for d, s in zip(dy, common)]
        wall = float(np.median([r["cpu_s"] for r in seeds.values()]))
        wall_ref = float(np.median([ref[s]["cpu_s"] for s in common])) if common else float("nan")
        out.append(
            dict(
                group=group,
                variant=variant,
                seeds=len(seeds),
                cpu_s_median=wall,
                wall_s_median=float(np.median([r["wall_s"] for r in seeds.values()])),
                time_ratio=wall / wall_ref if wall_ref else None,
                y_mean_m=float(np.mean([r["final_depth_m"] for r in seeds.values()])),
                dy_max_cm=100 * max(map(abs, dy)) if dy else None,
                dy_mean_cm=100 * float(np.mean(dy)) if dy else None,
                rel_change_max=max(rel) if rel else None,
                frozen_fraction=np.mean([r["frozen_fraction"] or 0 for r in seeds.values()]),
            )
        )
    out.sort(key=lambda d: (d["group"], d["variant"]))
    return out


def cfg_label(s) -> str:
    frozen = " frozen" if s.get("frozen") else ""
    if s["engine"] == "reference":
        return f"ref {s['dt_s'] * 1e6:g}us{frozen}"
    lab = f"1/{round(1 / s['dt_s'])} it{s['iterations']}"
    if s["collision_slop_m"] is not None and abs(s["collision_slop_m"] - 2e-5) > 1e-12:
        lab += f" slop{s['collision_slop_m']:g}"
    if s["collision_bias"] is not None and abs(s["collision_bias"] - 1e-3) > 1e-12:
        lab += f" bias{s['collision_bias']:g}"
    return lab + frozen


def recommend(summary, max_error=0.05):
    """The fastest pymunk configuration whose seed-mean error is <= max_error on every scene it ran."""
    by = {}
    scenes = {s["scene"] for s in summary}
    for s in summary:
        if s["engine"] == "pymunk":
            by.setdefault(config_key(s)[2:], []).append(s)
    cands = []
    for cfg, ss in by.items():
        if {s["scene"] for s in ss} != scenes:
            continue
        worst = max(s["error_mean_rel"] if not s["failed"] else math.inf for s in ss)
        wall = sum(s["cpu_s_median"] for s in ss)
        cands.append((worst <= max_error, -wall if worst <= max_error else -worst, cfg, worst, wall, ss))
    if not cands:
        return None
    cands.sort(key=lambda c: (c[0], c[1] if math.isfinite(c[1]) else -1e300), reverse=True)
    ok, _, cfg, worst, wall, ss = cands[0]
    # error + 2 standard errors: how far off the setting may be, given the seeds' scatter
    upper = {s["scene"]: s["error_mean_rel"] + 2 * (s.get("error_sem_rel") or math.inf) for s in ss}
    return dict(
        meets_target=ok,
        dt_s=cfg[0],
        iterations=cfg[1],
        collision_slop_m=cfg[2],
        collision_bias=cfg[3],
        frozen=cfg[4],
        worst_error_mean_rel=worst,
        total_wall_s=wall,
        worst_error_upper_rel=max(upper.values()),
        worst_upper_scene=max(upper, key=upper.get),
        min_speedup_vs_ref5us=min((s["speedup_vs_ref5us"] for s in ss if s["speedup_vs_ref5us"]), default=None),
        per_scene={
            s["scene"]: dict(
                error_mean_rel=s["error_mean_rel"], cpu_s=s["cpu_s_median"], speedup_vs_ref5us=s["speedup_vs_ref5us"]
            )
            for s in ss
        },
    )


def failed_configs(rows) -> list[str]:
    """Grid configurations of which every run failed (no summary row), with the first error."""
    ok = {config_key(r) for r in rows if r["group"] == "grid" and r["status"] == "ok"}
    out = {}
    for r in rows:
        if r["group"] == "grid" and r["status"] != "ok" and config_key(r) not in ok:
            out.setdefault(config_key(r), r.get("error", ""))
    return [f"{k[0]} {cfg_label(dict(zip(KEY, k)))}: all seeds failed ({e[:160]})" for k, e in out.items()]

"""Rotation statistics: which way rigid and flexible rods turn, their tilt over time, and how flexible rods buckle.

    python scenarios/rotation_stats.py [--quick] [--out DIR] [--ns 5,10,15] [--seeds 10] [--h0 0.15] [--workers 2 | --scheduler ADDRESS]
                                     [--dt S] [--width M --depth M]

The study sees rods tilt to the left or to the right with no preferred side.
Each (N, seed) is its own bed: seeds i_N * SEEDS + 0 .. SEEDS - 1, so that no
two runs of one kind share a packing and the left / right counts are
independent trials (the binomial test needs that); rigid and flexible rods of
one N meet the same beds. Runs through pymgran's sweep. Writes into
renders/rotation_stats/ (or --out):

- rotation_stats.toml, rotation_stats.csv, rotation_stats_runs/: the sweep;
- rotation_counts.csv: kind, n (a number, or "all" for the kind pooled over N),
  runs, left, right, none, p_value: two-sided binomial test of right vs left
  against 1/2 (scipy.stats.binomtest; empty when no run turned);
- rotation_runs.csv: kind, n, seed, turn_side, final_tilt_deg, final_depth_m,
  reached_floor; for flexible rods final_buckling_m (pymgran.analysis.track.buckling
  at the end: the tail's signed distance from the tip-centre line, positive
  below it) and max_buckling_m (the largest distance, either side);
- rotation_stats.png: signed tilt(t) for each kind (positive: tip to the right
  of the tail), and for the flexible rods the size of the buckling (its
  absolute value) over time; one colour per N. The sign is left out of the
  plot: where the tip-centre line is near vertical (a straight falling rod,
  or a chain bent into a U with its centre above its tip) "below" is
  undefined and buckling's sign flips by the whole distance.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import study
from scipy.stats import binomtest

NS = (5, 10, 15)
QUICK_NS = (3, 5)
COUNT_COLUMNS = ("kind", "n", "runs", "left", "right", "none", "p_value")
RUN_COLUMNS = (
    "kind",
    "n",
    "seed",
    "turn_side",
    "final_tilt_deg",
    "final_depth_m",
    "reached_floor",
    "final_buckling_m",
    "max_buckling_m",
)


def counts(kind, n, runs) -> dict:
    sides = [r["turn_side"] for r in runs]
    left, right = sides.count("left"), sides.count("right")
    p = binomtest(right, left + right, 0.5, alternative="two-sided").pvalue if left + right else None
    return {
        "kind": kind,
        "n": n,
        "runs": len(runs),
        "left": left,
        "right": right,
        "none": len(runs) - left - right,
        "p_value": p,
    }


def main(argv=None) -> int:
    ap = study.parser(__doc__, dt=True, cell=True, scheduler=True)
    study.add_size_options(ap, "rod lengths N", NS, QUICK_NS, 10, 2)
    a, out, ns, n_seeds, cell, dt, t0 = study.start(ap, argv, __file__)
    cases = [
        {
            "intruder.kind": list(study.KINDS),
            "intruder.n": n,
            "drop.h0_m": a.h0,
            "bed.seed": study.seeds(n_seeds, start=i * n_seeds),
        }
        for i, n in enumerate(ns)
    ]
    rows, runs, failed = study.run_sweep(
        out, "rotation_stats", a.quick, None, a.workers, cases=cases, dt_s=dt, cell=cell, scheduler=a.scheduler
    )
    rows.sort(key=lambda r: (study.KINDS.index(r["intruder"]), int(r["n"]), int(r["seed"])))

    count_rows, run_rows = [], []
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    colours = dict(zip(ns, plt.cm.viridis(np.linspace(0, 0.9, len(ns)))))
    for kind, ax in zip(study.KINDS, axes):
        mine = [r for r in rows if r["intruder"] == kind]
        for n in ns:
            count_rows.append(counts(kind, n, [r for r in mine if int(r["n"]) == n]))
        pooled = counts(kind, "all", mine)
        count_rows.append(pooled)
        for r in mine:
            n = int(r["n"])
            tr = study.read_track(runs / r["scene_hash"])
            run = {
                "kind": kind,
                "n": n,
                "seed": int(r["seed"]),
                "turn_side": r["turn_side"],
                "final_tilt_deg": r["final_tilt_deg"],
                "final_depth_m": r["final_depth_m"],
                "reached_floor": r["reached_floor"],
            }
            if "buckling_m" in tr:
                b = tr["buckling_m"]
                run.update(final_buckling_m=b[-1], max_buckling_m=np.abs(b).max())
                # the distance, not its sign: the sign ("below") flips by the whole distance
                # whenever the tip-centre line passes the vertical
                axes[2].plot(1e3 * tr["t_s"], 100 * np.abs(b), color=colours[n], lw=0.8, alpha=0.7)
            run_rows.append(run)
            ax.plot(1e3 * tr["t_s"], tr["tilt_deg"], color=colours[n], lw=0.8, alpha=0.7)
        p = "-" if pooled["p_value"] is None else f"{pooled['p_value']:.2g}"
        ax.set_title(
            f"{kind}: {pooled['left']} left, {pooled['right']} right of {pooled['runs']} (p = {p})", fontsize=9
        )
        ax.set(xlabel="t (ms)", ylabel="tilt (deg, + = tip right of tail)")
        ax.axhline(0, color="0.6", lw=0.6)
    axes[2].set(xlabel="t (ms)", ylabel="tail's distance from the tip-centre line (cm)")
    axes[2].set_title("flexible rods: buckling", fontsize=9)
    handles = [plt.Line2D([], [], color=colours[n], label=f"N = {n}") for n in ns]
    axes[0].legend(handles=handles, fontsize=8)
    png = study.save_figure(
        fig, out / "rotation_stats.png", dpi=150, quick=a.quick, title=f"H0 = {a.h0 * 100:g} cm, {n_seeds} bed(s) per N"
    )
    for c in count_rows:
        p = "-" if c["p_value"] is None else f"{c['p_value']:.3g}"
        print(
            f"{c['kind']:8s} N = {c['n']!s:3s}: {c['left']} left, {c['right']} right, {c['none']} none "
            f"of {c['runs']}; binomial p = {p}"
        )
    paths = [
        study.write_csv(out / "rotation_counts.csv", count_rows, COUNT_COLUMNS),
        study.write_csv(out / "rotation_runs.csv", run_rows, RUN_COLUMNS),
        png,
    ]
    study.done(__file__, t0, paths)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())

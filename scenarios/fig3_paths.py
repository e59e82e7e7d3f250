"""Figure 3: paths of the tip, centre and tail of rigid and flexible rods for several N (H0 = 0.15 m).

    python scenarios/fig3_paths.py [--quick] [--out DIR] [--ns 3,5,10,15,20,30] [--seeds 1] [--workers 2 | --scheduler ADDRESS]
                                   [--dt S] [--width M --depth M] [--from-csv CSV ...]

Runs through pymgran's sweep (rigid and flexible x N x seeds, kept run folders)
and reads each run's track.csv; ``--from-csv`` (repeatable) instead draws the rods
of sweep tables already made, with their kept runs (e.g. fig5_depth_vs_n.csv): those
at the chosen N, seeds 0 .. --seeds - 1 and H0, nothing run. Writes into renders/fig3_paths/ (or --out):

- fig3_paths.toml, fig3_paths.csv, fig3_paths_runs/: the sweep's spec, table and runs;
- fig3_paths_long.csv: kind, n, seed, t_s, point (tip | centre | tail), x_m
  (horizontal, from the release line), depth_m (below the bed's initial free
  surface, downward positive), one row per point per 1 ms sample;
- fig3.png: one panel per kind, one colour per N, tip solid / centre dashed /
  tail dotted (cm, depth downward).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import study

NS = (3, 5, 10, 15, 20, 30)
QUICK_NS = (3, 15)
POINTS = {"tip": "-", "centre": "--", "tail": ":"}
LONG_COLUMNS = ("kind", "n", "seed", "t_s", "point", "x_m", "depth_m")


def main(argv=None) -> int:
    ap = study.parser(__doc__, dt=True, cell=True, scheduler=True)
    study.add_size_options(ap, "rod lengths N", NS, QUICK_NS, 1, 1)
    study.add_from_csv(ap)
    a, out, ns, n_seeds, cell, dt, t0 = study.start(ap, argv, __file__)
    seeds = study.seeds(n_seeds)
    if a.from_csv:
        rows, failed = study.rows_from_csvs(a.from_csv), 0
        rows = [
            r
            for r in rows
            if r["intruder"] in study.KINDS
            and int(r["n"]) in ns
            and int(r["seed"]) in seeds
            and abs(float(r["h0_m"]) - a.h0) < 1e-9
        ]
        if not rows:
            raise SystemExit(f"--from-csv: no rod runs at N in {ns}, seeds {seeds}, H0 {a.h0:g} m in those tables")
        ns = sorted({int(r["n"]) for r in rows})
    else:
        grid = {"intruder.kind": list(study.KINDS), "intruder.n": ns, "drop.h0_m": [a.h0], "bed.seed": seeds}
        rows, runs, failed = study.run_sweep(
            out, "fig3_paths", a.quick, grid, a.workers, dt_s=dt, cell=cell, scheduler=a.scheduler
        )
        rows = [{**r, "run_dir": runs / r["scene_hash"]} for r in rows]

    long_rows = []
    fig, axes = plt.subplots(1, len(study.KINDS), figsize=(8, 6), sharex=True, sharey=True, squeeze=False)
    colours = dict(zip(ns, plt.cm.viridis(np.linspace(0, 0.9, len(ns)))))
    for ax, kind in zip(axes[0], study.KINDS):
        for r in sorted((r for r in rows if r["intruder"] == kind), key=lambda r: (int(r["n"]), int(r["seed"]))):
            n, seed = int(r["n"]), int(r["seed"])
            run_dir = r["run_dir"]
            scene = study.read_result(run_dir)["scene"]
            x0 = 0.5 * scene["cell"]["width_m"] + scene["intruder"]["offset_m"]  # the release line
            surface = float(r["surface_y_m"])
            tr = study.read_track(run_dir)
            for point, style in POINTS.items():
                x, depth = tr[f"{point}_x_m"] - x0, surface - tr[f"{point}_y_m"]
                long_rows += [
                    {
                        "kind": kind,
                        "n": n,
                        "seed": seed,
                        "t_s": f"{t:.4f}",
                        "point": point,
                        "x_m": f"{xi:.6g}",
                        "depth_m": f"{di:.6g}",
                    }
                    for t, xi, di in zip(tr["t_s"], x, depth)
                ]
                label = f"N = {n}" if point == "tip" and seed == 0 else None
                ax.plot(100 * x, 100 * depth, style, color=colours[n], lw=1.2, label=label)
        ax.set_title(f"{kind} rods, H0 = {a.h0 * 100:g} cm")
        ax.set_xlabel("x from the release line (cm)")
        ax.axhline(0, color="0.6", lw=0.6)
        ax.set_aspect("equal", adjustable="box")
    axes[0][0].set_ylabel("depth below the free surface (cm)")
    axes[0][0].invert_yaxis()  # depth downward, as in the cell
    handles = [plt.Line2D([], [], color="k", ls=s, label=p) for p, s in POINTS.items()]
    axes[0][0].legend(handles=handles, loc="lower left", fontsize=8)
    axes[0][-1].legend(loc="lower right", fontsize=8)
    png = study.save_figure(fig, out / "fig3.png", dpi=150, quick=a.quick)
    long_csv = study.write_csv(out / "fig3_paths_long.csv", long_rows, LONG_COLUMNS)
    study.done(__file__, t0, [long_csv, png] + ([] if a.from_csv else [out / "fig3_paths.csv"]))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())

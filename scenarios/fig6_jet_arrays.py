"""Figure 6: final depth y_F of 25 x b granular jets against the number of columns b, for several H0.

    python scenarios/fig6_jet_arrays.py [--quick] [--out DIR] [--columns 1,2,3,4,5] [--h0s 0.15,0.30,0.45]
                                        [--rows 25] [--seeds 5] [--workers 2 | --scheduler ADDRESS]

Runs through pymgran's sweep (b x H0 x bed seeds; interrupted, it resumes).
y_F is result.json's final_depth_m: the jet's centre of mass below the bed's
initial free surface. Writes into renders/fig6_jet_arrays/ (or --out):

- fig6_jet_arrays.toml, fig6_jet_arrays.csv (the sweep's table: one row per
  run), fig6_jet_arrays_runs/: the spec, the table and every run's folder;
- fig6_summary.csv: h0_m, columns, runs, yf_mean_m, yf_std_m (population std
  over the seeds), reached_floor (runs the floor limited);
- fig6.png: y_F mean +- std over seeds against b, one line per H0.
"""

from __future__ import annotations

import time

import matplotlib.pyplot as plt
import numpy as np
import study

COLUMNS_B = (1, 2, 3, 4, 5)
H0S_M = (0.15, 0.30, 0.45)
QUICK_COLUMNS_B = (1, 2)
QUICK_H0S_M = (0.15, 0.30)
SUMMARY_COLUMNS = ("h0_m", "columns", "runs", "yf_mean_m", "yf_std_m", "reached_floor")


def floats(text):
    return [float(x) for x in text.split(",")]


def main(argv=None) -> int:
    ap = study.parser(__doc__, scheduler=True)
    ap.add_argument("--columns", help="values of b, comma-separated (default 1,2,3,4,5; --quick: 1,2)")
    ap.add_argument("--h0s", help="drop heights, m (default 0.15,0.30,0.45; --quick: 0.15,0.30)")
    ap.add_argument("--rows", type=int, default=25, help="beads tall (a)")
    ap.add_argument("--seeds", type=int, help="bed seeds per point: 0, 1, ... (default 5; --quick: 1)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    out = study.out_dir(a, __file__)
    bs = [int(x) for x in a.columns.split(",")] if a.columns else list(QUICK_COLUMNS_B if a.quick else COLUMNS_B)
    h0s = floats(a.h0s) if a.h0s else list(QUICK_H0S_M if a.quick else H0S_M)
    n_seeds = a.seeds if a.seeds is not None else (1 if a.quick else 5)
    grid = {
        "intruder.kind": ["jet"],
        "intruder.rows": [a.rows],
        "intruder.columns": bs,
        "drop.h0_m": h0s,
        "bed.seed": study.seeds(n_seeds),
    }
    rows, _, failed = study.run_sweep(out, "fig6_jet_arrays", a.quick, grid, a.workers, scheduler=a.scheduler)

    summary = []
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for h0 in h0s:
        pts = []
        for b in bs:
            sel = [r for r in rows if int(r["columns"]) == b and abs(float(r["h0_m"]) - h0) < 1e-12]
            if not sel:
                continue
            yf = np.array([float(r["final_depth_m"]) for r in sel])
            floor = sum(r["reached_floor"] == "true" for r in sel)
            summary.append(
                {
                    "h0_m": h0,
                    "columns": b,
                    "runs": len(sel),
                    "yf_mean_m": yf.mean(),
                    "yf_std_m": yf.std(),
                    "reached_floor": floor,
                }
            )
            pts.append((b, yf.mean(), yf.std()))
        if pts:
            b_, m_, s_ = np.array(pts).T
            ax.errorbar(b_, 100 * m_, yerr=100 * s_, marker="o", capsize=3, label=f"H0 = {h0 * 100:g} cm")
    ax.set(xlabel="columns b (jet of %d x b beads)" % a.rows, ylabel="final depth y_F, centre of mass (cm)", xticks=bs)
    ax.set_title(f"mean +- std over {n_seeds} bed seed(s)" + (f"\n{study.QUICK_NOTE}" if a.quick else ""), fontsize=9)
    ax.legend(fontsize=8)
    png = study.save_figure(fig, out / "fig6.png", dpi=150)
    summary_csv = study.write_csv(out / "fig6_summary.csv", summary, SUMMARY_COLUMNS)
    study.done(__file__, t0, [out / "fig6_jet_arrays.csv", summary_csv, png])
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())

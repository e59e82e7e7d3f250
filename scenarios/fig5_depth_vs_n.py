"""Figure 5: final depth y_F against N for rigid rods, flexible rods and granular jets (H0 = 0.15 m).

    python scenarios/fig5_depth_vs_n.py [--quick] [--out DIR] [--ns 1,2,3,5,7,10,15,20,30] [--seeds 5]
                                        [--h0 0.15] [--workers 2 | --scheduler ADDRESS] [--dt S] [--from-csv CSV ...]
                                        [--width M --depth M]

Runs through pymgran's sweep (kind x N x bed seeds; interrupted, it resumes);
``--from-csv`` summarises and draws the ok rows of a sweep table already made instead
(repeated, the tables combined: e.g. the default bed's short rods and a wider bed's long ones):
rods of N beads, and jets of N loose beads in one column (N x 1), each point
the mean and standard deviation over the seeds (the study's five runs). Each
kind is fitted with y_F = A (1 - exp(-N / N*)) by scipy's curve_fit on the
single runs (pymgran.analysis.track.fit_saturation), with standard errors.
y_F is result.json's final_depth_m: the intruder's centre of mass below the
bed's initial free surface. A run whose intruder reached the bed's floor has a
depth the floor limited (a lower bound): such points are drawn open, counted in
the tables, and kept in the fit (the fit then describes this bed, and says so).

Writes into renders/fig5_depth_vs_n/ (or --out):
- fig5_depth_vs_n.toml, fig5_depth_vs_n.csv (the sweep's table, one row per run);
- fig5_summary.csv: kind, n, runs, yf_mean_m, yf_std_m (population std), yf_sem_m (standard
  error of the mean, sample std / sqrt(runs)), tilt_mean_deg (rods), creep_max_m_s (the largest
  rest_speed_m_s: bead displacement over the last rest window / the window), the counts
  at_rest, reached_floor, reached_wall, and for jets of N >= 2 spread_ratio_mean and
  spread_ratio_sem: the final horizontal over vertical spread of the beads (track.csv's
  spread_x_m / spread_y_m, standard deviations of the bead centres), mean and standard error
  over the runs: > 1 is a jet ended wider than tall (the study's layer), ~0 a standing column;
- fig5_fits.csv: kind, a_m, a_err_m, n_star, n_star_err, rms_m, runs, reached_floor;
- fig5.png: y_F (cm) against N, mean +- standard error, the fits; an inset for the jets.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import study

from pymgran.analysis.track import fit_saturation, saturation

NS = (1, 2, 3, 5, 7, 10, 15, 20, 30)
QUICK_NS = (1, 3, 6)
KINDS = ("rigid", "flexible", "jet")
STYLE = {"rigid": ("tab:blue", "o"), "flexible": ("tab:red", "s"), "jet": ("tab:green", "^")}
SUMMARY_COLUMNS = (
    "kind",
    "n",
    "runs",
    "yf_mean_m",
    "yf_std_m",
    "yf_sem_m",
    "tilt_mean_deg",
    "creep_max_m_s",
    "at_rest",
    "reached_floor",
    "reached_wall",
    "spread_ratio_mean",
    "spread_ratio_sem",
)
FIT_COLUMNS = ("kind", "a_m", "a_err_m", "n_star", "n_star_err", "rms_m", "runs", "reached_floor")


def sweep_spec(ns, seeds, h0):
    """Rods as a grid over kind x N; jets as cases of N x 1 columns (a jet is rows x columns)."""
    grid = {"intruder.kind": list(study.KINDS), "intruder.n": list(ns), "drop.h0_m": [h0], "bed.seed": seeds}
    cases = [
        {"intruder.kind": "jet", "intruder.rows": list(ns), "intruder.columns": 1, "drop.h0_m": h0, "bed.seed": seeds}
    ]
    return grid, cases


def size_of(row) -> int:
    return int(row["rows"]) * int(row["columns"]) if row["intruder"] == "jet" else int(row["n"])


def spread_ratio(row) -> float:
    """A jet's final horizontal / vertical spread of its beads (NaN for one bead or a rod)."""
    if row["intruder"] != "jet" or size_of(row) < 2:
        return np.nan
    track = study.read_track(row["run_dir"])
    return float(track["spread_x_m"][-1] / track["spread_y_m"][-1])


def mean_sem(values) -> tuple[float, float]:
    """The mean and standard error (sample std / sqrt(count)) of the finite values (NaN if none)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return np.nan, np.nan
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else np.nan


def summarise(rows):
    """Per (kind, N): the mean and std over seeds; per kind: the fit. Each row carries
    "run_dir", its kept run folder (for the jets' spreads)."""
    summary, fits = [], []
    for kind in KINDS:
        mine = [r for r in rows if r["intruder"] == kind]
        if not mine:
            continue
        n = np.array([size_of(r) for r in mine])
        y = np.array([float(r["final_depth_m"]) for r in mine])
        floor = np.array([r["reached_floor"] == "true" for r in mine])
        wall = np.array([r.get("reached_wall") == "true" for r in mine])
        rest = np.array([r["at_rest"] == "true" for r in mine])
        # the line's angle from the vertical, 0-90 (older tables held |signed tilt|, 0-180)
        tilt = np.array(
            [
                min(float(r["final_tilt_deg"]), 180 - float(r["final_tilt_deg"]))
                if r["final_tilt_deg"] not in ("", None)
                else np.nan
                for r in mine
            ]
        )
        creep = np.array([float(r["rest_speed_m_s"]) if r.get("rest_speed_m_s") else np.nan for r in mine])
        ratio = np.array([spread_ratio(r) for r in mine])
        for k in sorted(set(n.tolist())):
            sel = n == k
            runs = int(sel.sum())
            sem = y[sel].std(ddof=1) / np.sqrt(runs) if runs > 1 else np.nan
            ratio_mean, ratio_sem = mean_sem(ratio[sel])
            summary.append(
                {
                    "kind": kind,
                    "n": k,
                    "runs": runs,
                    "yf_mean_m": y[sel].mean(),
                    "yf_std_m": y[sel].std(),
                    "yf_sem_m": sem,
                    "tilt_mean_deg": np.nanmean(tilt[sel]) if np.isfinite(tilt[sel]).any() else np.nan,
                    "creep_max_m_s": np.nanmax(creep[sel]) if np.isfinite(creep[sel]).any() else np.nan,
                    "at_rest": int(rest[sel].sum()),
                    "reached_floor": int(floor[sel].sum()),
                    "reached_wall": int(wall[sel].sum()),
                    "spread_ratio_mean": ratio_mean,
                    "spread_ratio_sem": ratio_sem,
                }
            )
        fits.append({"kind": kind, **fit_saturation(n, y), "reached_floor": int(floor.sum())})
    return summary, fits


def draw(ax, summary, fits, kinds, n_max, *, label=True):
    grid_n = np.linspace(0, n_max, 200)
    for kind in kinds:
        colour, marker = STYLE[kind]
        pts = [s for s in summary if s["kind"] == kind]
        if not pts:
            continue
        n = np.array([p["n"] for p in pts])
        m = 100 * np.array([p["yf_mean_m"] for p in pts])
        sd = 100 * np.array([p["yf_sem_m"] for p in pts])
        floored = np.array([p["reached_floor"] > 0 for p in pts])
        ax.errorbar(n, m, yerr=sd, fmt="none", ecolor=colour, capsize=3)
        ax.plot(n[~floored], m[~floored], marker, color=colour, label=kind if label else None)
        ax.plot(
            n[floored],
            m[floored],
            marker,
            mfc="none",
            color=colour,
            label=f"{kind}: a run reached the floor" if label and floored.any() else None,
        )
        fit = next(f for f in fits if f["kind"] == kind)
        if np.isfinite(fit["a_m"]):
            ax.plot(
                grid_n,
                100 * saturation(grid_n, fit["a_m"], fit["n_star"]),
                "-",
                color=colour,
                lw=1,
                label=(
                    f"A = {100 * fit['a_m']:.1f} +- {100 * fit['a_err_m']:.1f} cm, "
                    f"N* = {fit['n_star']:.1f} +- {fit['n_star_err']:.1f}"
                )
                if label
                else None,
            )


def main(argv=None) -> int:
    ap = study.parser(__doc__, dt=True, cell=True, scheduler=True)
    study.add_from_csv(ap)
    study.add_size_options(ap, "sizes N", NS, QUICK_NS, 5, 1)
    a, out, ns, n_seeds, cell, dt, t0 = study.start(ap, argv, __file__)
    seeds = study.seeds(n_seeds)
    if a.from_csv:
        rows, failed = study.rows_from_csvs(a.from_csv), 0
        ns = sorted({size_of(r) for r in rows}) or ns
        seeds = sorted({r["seed"] for r in rows})
    else:
        grid, cases = sweep_spec(ns, seeds, a.h0)
        rows, runs, failed = study.run_sweep(
            out, "fig5_depth_vs_n", a.quick, grid, a.workers, cases=cases, dt_s=dt, cell=cell, scheduler=a.scheduler
        )
        rows = [{**r, "run_dir": runs / r["scene_hash"]} for r in rows]
    summary, fits = summarise(rows)

    # the jets also on their own scale, beside the main panel (the study's inset)
    fig, (ax, inset) = plt.subplots(1, 2, figsize=(9.0, 4.8), gridspec_kw={"width_ratios": [3, 1.3]})
    draw(ax, summary, fits, KINDS, max(ns))
    ax.set(xlabel="N (beads)", ylabel="final depth y_F, centre of mass (cm)", xlim=(0, max(ns) + 1))
    ax.set_ylim(bottom=0)
    ax.invert_yaxis()  # depth grows downward, as in the cell
    ax.set_title(
        f"H0 = {100 * a.h0:g} cm, mean +- standard error over {len(seeds)} bed seed(s)"
        + (f", dt {a.dt:g} s" if a.dt else "")
        + (f"\n{study.QUICK_NOTE}" if a.quick else ""),
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="upper right")
    draw(inset, summary, fits, ("jet",), max(ns), label=False)
    inset.set(xlabel="N (beads in one column)", title="jets")
    inset.set_ylim(bottom=0)
    inset.invert_yaxis()
    png = study.save_figure(fig, out / "fig5.png", dpi=150)
    summary_csv = study.write_csv(out / "fig5_summary.csv", summary, SUMMARY_COLUMNS)
    fits_csv = study.write_csv(out / "fig5_fits.csv", fits, FIT_COLUMNS)
    for r in summary:
        print(
            f"  {r['kind']:8s} N = {r['n']:2d}: y_F = {100 * r['yf_mean_m']:5.2f} +- {100 * r['yf_sem_m']:.2f} cm "
            f"({r['runs']} runs), tilt {r['tilt_mean_deg']:.0f} deg, creep <= {1000 * r['creep_max_m_s']:.3f} mm/s, "
            f"at rest {r['at_rest']}, floor {r['reached_floor']}, wall {r['reached_wall']}"
            + (f", spread x/y {r['spread_ratio_mean']:.2f}" if np.isfinite(r["spread_ratio_mean"]) else "")
        )
    for f in fits:
        print(
            f"  {f['kind']:8s} A = {100 * f['a_m']:.2f} +- {100 * f['a_err_m']:.2f} cm, "
            f"N* = {f['n_star']:.2f} +- {f['n_star_err']:.2f} ({f['runs']} runs, {f['reached_floor']} at the floor)"
        )
    study.done(__file__, t0, ([] if a.from_csv else [out / "fig5_depth_vs_n.csv"]) + [summary_csv, fits_csv, png])
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())

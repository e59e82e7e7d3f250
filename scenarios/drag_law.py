"""Drag laws of the penetration: Katsuragi-Durian and Poncelet fits per intruder kind and N, over seeds.

    python scenarios/drag_law.py [--quick] [--out DIR] [--kinds jet,rigid,flexible] [--ns 1,5,15]
                                 [--seeds 3] [--h0 0.15] [--dt 2.5e-4] [--forces] [--workers 2]

Each (kind, N, seed) is one run on the figure bed (scenarios/study.py), simulated
with ``drag_fit`` on (pymgran/analysis/dragfit.py): the resisting force F = m (g - a) of
the centre of mass, a from a Savitzky-Golay filter of the 1000 Hz track, fitted
over the penetration to F = kappa z + eta v^2 and to F = f0 + eta v^2, with
standard errors. With ``--forces`` the runs also record the forces on the
intruder (observers/forces.py: track.npz's contact, glass_viscous, glass_static
per bead), and the fit's prediction is compared with the measured vertical force:
rms(F_fit - F_measured) / mean(F_measured) over the fit window, the recorded force
passed through the kinematics' own Savitzky-Golay filter (it is impulsive sample to
sample); and, as a check of both, the same for m (g - a) itself.
Runs go through pymgran's executor (map_tasks); a run folder that holds a
result.json is reused (an interrupted script goes on). Writes into
renders/drag_law/ (or --out):

- drag_law_runs.csv: one row per run (kind, n, seed, final depth, the fits'
  constants, standard errors and R^2, the fit window, the force comparison);
- drag_law_summary.csv: per kind and N, the mean +- standard error over seeds
  of every constant, and the mean R^2;
- drag_law.png: left, F / (m g) against time for each kind's largest N (seed
  0) with both fits; right, kappa and eta against N (mean +- sem over seeds);
- runs/<kind><N>_seed<S>/: every run's folder (result.json with drag_fit, track).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import study

KINDS = ("jet", "rigid", "flexible")
NS = (1, 5, 15)
QUICK_NS = (1, 5)
DEFAULT_DT_S = 2.5e-4
LAW_PARAMS = (
    ("katsuragi_durian", "kappa_n_m"),
    ("katsuragi_durian", "eta_kg_m"),
    ("poncelet", "f0_n"),
    ("poncelet", "eta_kg_m"),
)
RUN_COLUMNS = (
    "kind",
    "n",
    "seed",
    "final_depth_m",
    "at_rest",
    "reached_floor",
    "reached_wall",
    "impact_speed_m_s",
    "fit_t0_s",
    "fit_t1_s",
    "samples",
    "kd_kappa_n_m",
    "kd_kappa_err",
    "kd_eta_kg_m",
    "kd_eta_err",
    "kd_r2",
    "kd_rms_n",
    "po_f0_n",
    "po_f0_err",
    "po_eta_kg_m",
    "po_eta_err",
    "po_r2",
    "po_rms_n",
    "kd_vs_measured_rel",
    "po_vs_measured_rel",
    "kin_vs_measured_rel",
    "run_dir",
)
SUMMARY_COLUMNS = (
    "kind",
    "n",
    "runs",
    "final_depth_m",
    "final_depth_sem",
    "kd_kappa_n_m",
    "kd_kappa_sem",
    "kd_eta_kg_m",
    "kd_eta_sem",
    "kd_r2",
    "po_f0_n",
    "po_f0_sem",
    "po_eta_kg_m",
    "po_eta_sem",
    "po_r2",
    "kd_vs_measured_rel",
    "po_vs_measured_rel",
    "kin_vs_measured_rel",
)
_SHORT = {"katsuragi_durian": "kd", "poncelet": "po"}


def scene_for(quick: bool, kind: str, n: int, seed: int, h0: float, dt_s: float):
    sc = (
        study.make_scene(quick, kind=kind, seed=seed, h0_m=h0, rows=n, columns=1)
        if kind == "jet"
        else study.make_scene(quick, kind=kind, seed=seed, h0_m=h0, n=n)
    )
    if not quick:
        import dataclasses

        sc = sc.replace(pymunk=dataclasses.replace(sc.pymunk, dt_s=dt_s))
    return sc


def measured_vertical_force(run_dir: Path, t: np.ndarray):
    """The measured upward force on the intruder (contacts + viscous + static glass, summed over
    its beads, N) at the track's samples, or None when the track holds no forces. Each recorded
    force is the mean over the interval before its sample: it is placed at the interval's middle."""
    with np.load(run_dir / "track.npz") as z:
        if "contact" not in z.files:
            return None
        f = sum(z[name][..., 1].sum(axis=-1) for name in ("contact", "glass_viscous", "glass_static"))
        tf = z["t"]
    ok = np.isfinite(f)
    mid = tf - 0.5 * np.median(np.diff(tf))
    return np.interp(t, mid[ok], f[ok])


def _job(job) -> dict:
    """One run (or its finished folder) -> its row of drag_law_runs.csv."""
    from pymgran.analysis.dragfit import DragFit, com_depth, drag_force, kinematics, smooth
    from pymgran.model.scene import Scene
    from pymgran.run.simulate import simulate

    scene_dict, run_dir, kind, n, seed, forces = job
    run_dir = Path(run_dir)
    scene = Scene.from_dict(scene_dict)
    if (run_dir / "result.json").exists() and "drag_fit" in study.read_result(run_dir):
        res = study.read_result(run_dir)
    else:
        res = simulate(scene, run_dir, progress=False, drag_fit=True, forces=forces)
    fit = res["drag_fit"]
    row = {
        "kind": kind,
        "n": n,
        "seed": seed,
        "run_dir": run_dir.name,
        **{k: res[k] for k in ("final_depth_m", "at_rest", "reached_floor", "reached_wall")},
        **{k: fit[k] for k in ("impact_speed_m_s", "fit_t0_s", "fit_t1_s")},
    }
    with np.load(run_dir / "track.npz") as z:
        t, pos, surface = z["t"], z["pos"], float(z["surface_y"])
    measured = measured_vertical_force(run_dir, t)
    kin = kinematics(t, com_depth(pos, surface), fit["window_s"])
    if measured is not None:  # at the kinematics' resolution (the raw force is impulsive)
        measured = smooth(t, measured, fit["window_s"])
    win = None if fit["fit_t0_s"] is None else (t >= fit["fit_t0_s"] - 1e-9) & (t <= fit["fit_t1_s"] + 1e-9)
    if measured is not None and win is not None and win.any():  # m (g - a) against the recorded force itself
        g = res["scene"]["drop"]["gravity_m_s2"]
        m = measured[win]
        kin_f = drag_force(kin, fit["mass_kg"], g)[win]
        row["kin_vs_measured_rel"] = float(np.sqrt(np.mean((kin_f - m) ** 2)) / abs(np.mean(m)))
    for law, short in _SHORT.items():
        f = fit[law]
        if f is None:
            continue
        for name, value in f["params"].items():  # kappa_n_m -> kd_kappa_n_m, kd_kappa_err
            head = name.split("_")[0]
            row[f"{short}_{name}"], row[f"{short}_{head}_err"] = value, f["errors"][name]
        row[f"{short}_r2"], row[f"{short}_rms_n"], row["samples"] = f["r2"], f["rms_n"], f["samples"]
        if measured is not None and win is not None and win.any():
            pred, m = DragFit(**f).predict(kin.z[win], kin.v[win]), measured[win]
            row[f"{short}_vs_measured_rel"] = float(np.sqrt(np.mean((pred - m) ** 2)) / abs(np.mean(m)))
    return row


def mean_sem(values) -> tuple[float, float]:
    v = np.array([float(x) for x in values if x not in (None, "") and math.isfinite(float(x))])
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else float("nan")


def summarise(rows, kinds, ns) -> list[dict]:
    out = []
    for kind in kinds:
        for n in ns:
            mine = [r for r in rows if r["kind"] == kind and r["n"] == n]
            if not mine:
                continue
            s = {"kind": kind, "n": n, "runs": len(mine)}
            s["final_depth_m"], s["final_depth_sem"] = mean_sem(r["final_depth_m"] for r in mine)
            for key in ("kd_kappa", "kd_eta", "po_f0", "po_eta"):
                unit = {"kd_kappa": "n_m", "kd_eta": "kg_m", "po_f0": "n", "po_eta": "kg_m"}[key]
                s[f"{key}_{unit}"], s[f"{key}_sem"] = mean_sem(r.get(f"{key}_{unit}") for r in mine)
            for key in ("kd_r2", "po_r2", "kd_vs_measured_rel", "po_vs_measured_rel", "kin_vs_measured_rel"):
                s[key] = mean_sem(r.get(key) for r in mine)[0]
            out.append(s)
    return out


def figure(path: Path, rows, summary, out: Path, kinds, ns, quick: bool) -> Path:
    from pymgran.analysis.dragfit import DragFit, com_depth, drag_force, kinematics, smooth

    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(13, 3.8))
    colours = {"jet": "k", "rigid": "tab:blue", "flexible": "tab:orange"}
    for kind in kinds:
        mine = sorted((r for r in rows if r["kind"] == kind), key=lambda r: (-r["n"], r["seed"]))
        if not mine:
            continue
        r = mine[0]
        run = out / "runs" / r["run_dir"]
        res = study.read_result(run)
        fit = res["drag_fit"]
        with np.load(run / "track.npz") as z:
            t, pos, surface = z["t"], z["pos"], float(z["surface_y"])
        kin = kinematics(t, com_depth(pos, surface), fit["window_s"])
        m, g = fit["mass_kg"], res["scene"]["drop"]["gravity_m_s2"]
        sel = (t >= 0) & (t <= 1.3 * fit["fit_t1_s"])
        ax.plot(
            t[sel] * 1e3,
            drag_force(kin, m, g)[sel] / (m * g),
            color=colours[kind],
            lw=1,
            label=f"{kind} {r['n']}: m(g - a)",
        )
        w = (t >= fit["fit_t0_s"]) & (t <= fit["fit_t1_s"])
        for law, ls in (("katsuragi_durian", "--"), ("poncelet", ":")):
            f = DragFit(**fit[law])
            ax.plot(t[w] * 1e3, f.predict(kin.z[w], kin.v[w]) / (m * g), color=colours[kind], ls=ls, lw=1.5)
        measured = measured_vertical_force(run, t)
        if measured is not None:
            measured = smooth(t, measured, fit["window_s"])
            ax.plot(t[sel] * 1e3, measured[sel] / (m * g), color=colours[kind], lw=0.6, alpha=0.5)
        s = [x for x in summary if x["kind"] == kind]
        nn = [x["n"] for x in s]
        bx.errorbar(
            nn,
            [x["kd_kappa_n_m"] for x in s],
            [x["kd_kappa_sem"] for x in s],
            color=colours[kind],
            marker="o",
            capsize=3,
            label=kind,
        )
        cx.errorbar(
            nn,
            [x["kd_eta_kg_m"] for x in s],
            [x["kd_eta_sem"] for x in s],
            color=colours[kind],
            marker="o",
            capsize=3,
            label=f"{kind} (K-D)",
        )
        cx.errorbar(
            nn,
            [x["po_eta_kg_m"] for x in s],
            [x["po_eta_sem"] for x in s],
            color=colours[kind],
            marker="s",
            mfc="none",
            ls=":",
            capsize=3,
            label=f"{kind} (Poncelet)",
        )
    ax.set_xlabel("t after impact (ms)")
    ax.set_ylabel("F / (m g)")
    ax.set_title("resisting force; -- K-D fit, : Poncelet", fontsize=9)
    ax.legend(fontsize=7)
    bx.set_xlabel("N")
    bx.set_ylabel("kappa (N/m)")
    bx.set_title("F = kappa z + eta v^2: kappa", fontsize=9)
    bx.legend(fontsize=7)
    cx.set_xlabel("N")
    cx.set_ylabel("eta (kg/m)")
    cx.set_title("eta: Katsuragi-Durian and Poncelet", fontsize=9)
    cx.legend(fontsize=6)
    for a_ in (bx, cx):
        a_.set_xticks(list(ns))
    return study.save_figure(fig, path, dpi=90, quick=quick)


def main(argv=None) -> int:
    ap = study.parser(__doc__, dt=True)
    study.add_size_options(ap, "intruder sizes N (rod beads, jet rows)", NS, QUICK_NS, 3, 1)
    ap.add_argument("--kinds", default=",".join(KINDS), help="intruder kinds, comma-separated")
    ap.add_argument(
        "--from-runs",
        action="store_true",
        help="simulate nothing: summarise the runs of the grid "
        "that have finished (their folders under OUT/runs/), leave the others out",
    )
    ap.add_argument(
        "--forces",
        action="store_true",
        help="also record the forces on the intruder and compare the fits with the measured force",
    )
    a, out, ns, n_seeds, _, dt_s, t0 = study.start(ap, argv, __file__)
    dt_s = dt_s or DEFAULT_DT_S
    kinds = [k.strip() for k in a.kinds.split(",") if k.strip()]
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise SystemExit(f"--kinds: unknown {', '.join(bad)}; known: {', '.join(KINDS)}")
    jobs = []
    for kind in kinds:
        for n in ns:
            for seed in study.seeds(n_seeds):
                sc = scene_for(a.quick, kind, n, seed, a.h0, dt_s)
                jobs.append((sc.to_dict(), str(out / "runs" / f"{kind}{n}_seed{seed}"), kind, n, seed, a.forces))
    if a.from_runs:
        done = [j for j in jobs if (Path(j[1]) / "result.json").exists()]
        print(f"--from-runs: {len(done)} of {len(jobs)} runs have finished; the others are left out", flush=True)
        jobs = done
    from pymgran.study.executor import map_tasks

    def say(i, row):
        print(
            f"  {row['kind']} {row['n']} seed {row['seed']}: y_F {row['final_depth_m'] * 100:.2f} cm, "
            f"kappa {row.get('kd_kappa_n_m', float('nan')):.3g} N/m, eta {row.get('kd_eta_kg_m', float('nan')):.3g} "
            f"kg/m (R^2 {row.get('kd_r2', float('nan')):.3f})",
            flush=True,
        )

    rows = map_tasks(_job, jobs, workers=a.workers, each=say)
    summary = summarise(rows, kinds, ns)
    paths = [
        study.write_csv(out / "drag_law_runs.csv", rows, RUN_COLUMNS),
        study.write_csv(out / "drag_law_summary.csv", summary, SUMMARY_COLUMNS),
        figure(out / "drag_law.png", rows, summary, out, kinds, ns, a.quick),
    ]
    study.done(__file__, t0, paths)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

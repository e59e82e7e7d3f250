"""The study's F1 / F2 test over rod lengths and bed seeds: how often, and when, the tip half of a tilted rod is pushed harder than its tail half, and whether the torque turns the rod.

    python scenarios/forces_f1f2.py [--quick] [--out DIR] [--ns 5,10,15] [--seeds 4] [--dt 2.5e-4] [--workers 2]

Every (kind, N, seed) is one run of the figure bed (study.py) with the forces on the
intruder recorded (simulate(..., forces=True)), through pymgran's executor
(map_tasks, --workers processes); each run's folder (runs/<scene name>/: track.npz
with the per-bead forces, track.csv, result.json) is kept, and a run whose
result.json exists is not run again, so an interrupted script resumes. The test
itself is pymgran.analysis.f1f2.analyse on each track (its docstring: F1, F2, the torque,
what counts as tilted and moving). Writes into renders/forces_f1f2/ (or --out):

- forces_f1f2_runs.csv: one row per run: kind, n, seed, final_depth_m,
  final_tilt_deg, and analyse's numbers (samples, f1_gt_f2, f1_gt_f2_early,
  f1_gt_f2_late, first_s, last_s, tilt_deg_when, torque_with_rotation, torque_tilts,
  lead_s);
- forces_f1f2_summary.csv: per kind and N the mean and standard error over the
  seeds of f1_gt_f2, f1_gt_f2_early, f1_gt_f2_late, torque_with_rotation,
  torque_tilts, lead_s, and how many runs had F1 > F2 in most of their samples;
- forces_f1f2.png: an example run's |F1|, |F2| and tilt over time (the longest rigid
  rod, first seed), and the fractions against N for both kinds.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import study

NS = (5, 10, 15)
QUICK_NS = (5,)
NUMBERS = (
    "samples",
    "f1_gt_f2",
    "f1_gt_f2_early",
    "f1_gt_f2_late",
    "first_s",
    "last_s",
    "tilt_deg_when",
    "torque_with_rotation",
    "torque_tilts",
    "lead_s",
)
RUN_COLUMNS = ("kind", "n", "seed", "final_depth_m", "final_tilt_deg", *NUMBERS)
MEANS = ("f1_gt_f2", "f1_gt_f2_early", "f1_gt_f2_late", "torque_with_rotation", "torque_tilts", "lead_s")
SUMMARY_COLUMNS = ("kind", "n", "runs", "runs_mostly_f1_gt_f2", *[f"{m}_{s}" for m in MEANS for s in ("mean", "sem")])


def _run_job(job):
    """simulate one scene with forces into run_dir (unless it is done already)."""
    from pymgran.model.scene import Scene
    from pymgran.run.simulate import simulate

    scene_dict, run_dir = job
    if not (Path(run_dir) / "result.json").exists():
        simulate(Scene.from_dict(scene_dict), run_dir, progress=False, forces=True)
    return run_dir


def analyse_run(run_dir: Path) -> dict:
    from pymgran.analysis.f1f2 import analyse

    d = np.load(run_dir / "track.npz")
    return analyse(d["t"], d["pos"], d["contact"], d["contact_moment"])


def mean_sem(values) -> tuple[float, float]:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], float)
    if len(v) == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else math.nan


def main(argv=None) -> int:
    ap = study.parser(__doc__, dt=True)
    study.add_size_options(ap, "rod lengths N", NS, QUICK_NS, 4, 1)
    a, out, ns, n_seeds, _, dt, t0 = study.start(ap, argv, __file__)
    from pymgran.model.naming import run_name
    from pymgran.study.executor import map_tasks

    jobs, keys = [], []
    for kind in study.KINDS:
        for n in ns:
            for seed in study.seeds(n_seeds):
                scene = study.make_scene(a.quick, kind=kind, seed=seed, h0_m=a.h0, n=n)
                if dt:
                    scene = scene.replace(pymunk=dataclasses.replace(scene.pymunk, dt_s=dt))
                jobs.append((scene.to_dict(), str(out / "runs" / run_name(scene))))
                keys.append((kind, n, seed))

    def said(i, _):
        print(f"  done {keys[i][0]} N = {keys[i][1]} seed {keys[i][2]}", flush=True)

    map_tasks(_run_job, jobs, workers=a.workers, each=said)
    rows = []
    for (kind, n, seed), (_, run_dir) in zip(keys, jobs):
        res = study.read_result(run_dir)
        rows.append(
            {
                "kind": kind,
                "n": n,
                "seed": seed,
                "final_depth_m": res["final_depth_m"],
                "final_tilt_deg": res["final_tilt_deg"],
                **analyse_run(Path(run_dir)),
            }
        )
    summary = []
    for kind in study.KINDS:
        for n in ns:
            mine = [r for r in rows if r["kind"] == kind and r["n"] == n]
            s = {
                "kind": kind,
                "n": n,
                "runs": len(mine),
                "runs_mostly_f1_gt_f2": sum(r["f1_gt_f2"] > 0.5 for r in mine if math.isfinite(r["f1_gt_f2"])),
            }
            for m in MEANS:
                s[f"{m}_mean"], s[f"{m}_sem"] = mean_sem(r[m] for r in mine)
            summary.append(s)
            print(
                f"{kind:8s} N = {n:2d}: |F1| > |F2| in {s['f1_gt_f2_mean']:.0%} +- {s['f1_gt_f2_sem']:.0%} of the "
                f"tilted moving samples (early {s['f1_gt_f2_early_mean']:.0%}, late {s['f1_gt_f2_late_mean']:.0%}), "
                f"{s['runs_mostly_f1_gt_f2']} of {len(mine)} runs mostly; torque with the rotation "
                f"{s['torque_with_rotation_mean']:.0%}, away from the vertical {s['torque_tilts_mean']:.0%}, "
                f"leads the tilt rate by {s['lead_s_mean'] * 1e3:.1f} ms"
            )
    paths = [
        study.write_csv(out / "forces_f1f2_runs.csv", rows, RUN_COLUMNS),
        study.write_csv(out / "forces_f1f2_summary.csv", summary, SUMMARY_COLUMNS),
        plot(out / "forces_f1f2.png", rows, summary, jobs, keys, ns, a.quick),
    ]
    study.done(__file__, t0, paths)
    return 0


def plot(path: Path, rows, summary, jobs, keys, ns, quick: bool) -> Path:
    from pymgran.analysis.f1f2 import series

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.0))
    example = keys.index(("rigid", max(ns), 0))
    d = np.load(Path(jobs[example][1]) / "track.npz")
    s = series(d["t"], d["pos"], d["contact"], d["contact_moment"])
    ms = 1e3 * s["t_s"]
    ax = axes[0]
    ax.plot(ms, 1e3 * np.abs(s["f1_n"]), label="|F1| tip half", lw=0.9)
    ax.plot(ms, 1e3 * np.abs(s["f2_n"]), label="|F2| tail half", lw=0.9)
    ax.set(xlabel="t (ms)", ylabel="normal force (mN, 5 ms mean)", title=f"rigid N = {max(ns)}, seed 0")
    tw = ax.twinx()
    tw.plot(ms, np.degrees(np.unwrap(np.radians(s["tilt_deg"]))), color="k", lw=0.8, label="tilt")
    tw.set_ylabel("tilt (deg, unwrapped; black)")
    ax.legend(fontsize=8, loc="upper right", frameon=False)
    for ax, keys_, title in (
        (axes[1], ("f1_gt_f2", "f1_gt_f2_early", "f1_gt_f2_late"), "|F1| > |F2| (tilted, moving)"),
        (axes[2], ("torque_tilts", "torque_with_rotation"), "torque's sense"),
    ):
        for kind, ls, marker in zip(study.KINDS, ("-", "--"), ("o", "s")):
            mine = [x for x in summary if x["kind"] == kind]
            for m, colour in zip(keys_, ("tab:blue", "tab:orange", "tab:green")):
                label = {
                    "f1_gt_f2": "all",
                    "f1_gt_f2_early": "first half",
                    "f1_gt_f2_late": "second half",
                    "torque_tilts": "away from vertical",
                    "torque_with_rotation": "with the rotation",
                }[m]
                ax.errorbar(
                    [x["n"] for x in mine],
                    [x[f"{m}_mean"] for x in mine],
                    yerr=[0 if math.isnan(x[f"{m}_sem"]) else x[f"{m}_sem"] for x in mine],
                    marker=marker,
                    ls=ls,
                    color=colour,
                    capsize=2,
                    label=f"{kind}, {label}",
                )
        ax.axhline(0.5, color="0.6", lw=0.6)
        ax.set(xlabel="N", ylabel="fraction of samples", ylim=(0, 1), title=title)
        ax.legend(fontsize=7, frameon=False)
    return study.save_figure(fig, path, dpi=110, quick=quick)


if __name__ == "__main__":
    raise SystemExit(main())

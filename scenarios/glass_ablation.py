"""Glass-friction ablation: which glass model shows which of the study's claims.

Two stages, both through pymgran's sweep executor (local processes or Dask):

    python scenarios/glass_ablation.py calibrate [--variants ...] [--seeds 6]
    python scenarios/glass_ablation.py screen    [--variants ...] [--seeds 6]
    python scenarios/glass_ablation.py report    (the summary of every screen run in OUT)

calibrate: for each variant, the single steel bead from 0.15 m on a grid of beta
(--betas, or the variant's own grid) and bed seeds; beta is interpolated where the
seed mean of y_F crosses 5.0 cm (linear in log beta, scenarios/calibrate.py's rule)
and stored in OUT/calibration.json. Nothing but beta is fitted.
screen: each calibrated variant on the bead, a rigid and a flexible rod of 15 and a
15 x 1 jet (--scenes), the same seeds; OUT/screen.csv (one row per run with its creep
speed), OUT/summary.csv and summary.md (per variant and scene: mean +- standard error
of y_F, final tilt, creep speed over the last 0.5 s, floor / wall / not-at-rest
counts) and OUT/screen.png.

The bed (0.25 m x 0.25 m) and the numerics (pymunk 2.5e-4 s, 60 iterations: the
screening numerics of the study's figures) are the same for every variant; rest means no
bead moved more than 50 um in 0.5 s (<= 0.1 mm/s); t_max 2.5 s. --quick is a smoke
test (small bed, two seeds, short runs): not a result.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import study  # noqa: E402
from calibrate import crossing  # noqa: E402  (beta where the seed mean crosses the target, log-linear)

VARIANTS = {
    "viscous": {"glass.law": "none"},
    "constant0.5": {"glass.law": "constant", "glass.weight_fraction": 0.5},
    "constant1": {"glass.law": "constant", "glass.weight_fraction": 1.0},
    "janssen": {"glass.law": "janssen"},
    # the mean contact tilt instead of the largest: two spheres' offsets uniform across the
    # 0.3 mm clearance differ by 0.1 mm on average, sin(theta) = 0.1 / 4.7
    "janssen_mean": {"glass.law": "janssen", "glass.tilt_sine": 0.1 / 4.7},
}
#: each variant's beta grid (kg/s): bracketing 5 cm, from one-seed probes
BETAS = {
    "viscous": (1.2e-3, 1.664e-3, 2.4e-3),
    "constant0.5": (1.2e-3, 1.664e-3, 2.4e-3),
    "constant1": (1.2e-3, 1.664e-3, 2.4e-3),
    "janssen": (1e-5,),  # y_F falls with beta: beta -> 0 is the deepest it can go
    "janssen_mean": (1e-5, 1e-3),
}
SCENES = {
    "bead": {"intruder.kind": "jet", "intruder.rows": 1, "intruder.columns": 1},
    "rigid15": {"intruder.kind": "rigid", "intruder.n": 15},
    "flexible15": {"intruder.kind": "flexible", "intruder.n": 15},
    "jet15x1": {"intruder.kind": "jet", "intruder.rows": 15, "intruder.columns": 1},
    "jet15x1_gapped": {
        "intruder.kind": "jet",
        "intruder.rows": 15,
        "intruder.columns": 1,
        "intruder.jet_release": "gapped",
    },
}
TARGET_M = 0.05
CREEP_WINDOW_S = 0.5
BASE = {
    "cell": {"width_m": 0.25},
    "bed": {"depth_m": 0.25},
    "pymunk": {"dt_s": 2.5e-4, "iterations": 60},
    "run": {"t_max_s": 2.5, "rest_window_s": CREEP_WINDOW_S, "rest_displacement_m": 5e-5},
}
QUICK_BASE = {
    "cell": {"width_m": 0.10},
    "bed": {"depth_m": 0.08},
    "pymunk": {"dt_s": 2.5e-4, "iterations": 60},
    "run": {"t_max_s": 0.6, "rest_window_s": 0.2, "rest_displacement_m": 5e-5},
}


def beta_fields(beta: float) -> dict:
    return {f"materials.{m}.wall_damping_kg_s": float(beta) for m in ("eps", "steel", "magnet")}


def sweep(out: Path, name: str, quick: bool, cases: list, workers: int, dt_s=None, base=None) -> list[dict]:
    """Run the cases with pymgran's sweep (resumable); ok rows with their run folders.
    dt_s: the pymunk step instead of the base's (the table's name says it); base: the sweep's
    base sections (default BASE, or QUICK_BASE if quick)."""
    import tomli_w

    from pymgran.study.sweep import load_sweep, run_sweep

    base = json.loads(json.dumps(base if base is not None else QUICK_BASE if quick else BASE))
    if dt_s is not None:
        base["pymunk"]["dt_s"] = dt_s
        name += f"_dt{dt_s:g}"
    spec_path, csv_path = out / f"{name}.toml", out / f"{name}_runs.csv"
    spec = {"base": base, "cases": cases}
    spec_path.write_text(
        f"# written by scenarios/{Path(sys.argv[0]).name}; the same runs: pymgran sweep "
        f"{spec_path.name} --out {csv_path.name} --keep-runs\n" + tomli_w.dumps(spec)
    )
    sw = load_sweep(spec_path)
    s = run_sweep(sw, csv_path, workers=workers, keep_runs=True)
    print(f"{spec_path.name}: {s.ran} run ({s.ok} ok, {s.errors} failed), {s.skipped} already done", flush=True)
    return read_runs(csv_path, {t.hash for t in sw.tasks})


def read_runs(csv_path: Path, want=None) -> list[dict]:
    """result.json of every ok run of a sweep table (of the scene hashes in want, if given),
    with its creep speed and wall flag."""
    import csv

    runs = csv_path.with_name(csv_path.stem + "_runs")
    rows = []
    with open(csv_path, newline="") as f:
        table = list(csv.DictReader(f))
    for r in table:
        if want is not None and r["scene_hash"] not in want:
            continue
        if r["status"] != "ok":
            print(f"  failed: {r['scene_name']}: {r['error']}")
            continue
        res = study.read_result(runs / r["scene_hash"])
        res["creep_m_s"] = creep_speed(runs / r["scene_hash"], res["scene"]["run"]["rest_window_s"])
        if "reached_wall" not in res:  # runs made before result.json had the flag: its intruder half
            res["reached_wall"] = near_wall(runs / r["scene_hash"], res["scene"])
        res["run_dir"] = str(runs / r["scene_hash"])
        rows.append(res)
    return rows


def creep_speed(run_dir: Path, window_s: float) -> float | None:
    """Speed of the intruder's centre of mass over the last window_s of its track, m/s
    (a run ended at rest: over its rest window)."""
    with np.load(Path(run_dir) / "track.npz") as z:
        t, pos = z["t"], z["pos"]
    if t[-1] - t[0] < window_s:
        return None
    k = int(np.searchsorted(t, t[-1] - window_s))
    com = pos.mean(axis=1)
    return float(np.linalg.norm(com[-1] - com[k]) / (t[-1] - t[k]))


def near_wall(run_dir: Path, scene: dict) -> bool:
    """An intruder bead within 2 of its diameters of a side wall at any sample (track.npz)."""
    with np.load(Path(run_dir) / "track.npz") as z:
        x, r = z["pos"][..., 0], float(z["radius"])
    return bool(min(x.min() - r, scene["cell"]["width_m"] - x.max() - r) < 4 * r)


def variant_of(res: dict) -> str:
    glass = res["scene"]["glass"]
    for name, f in VARIANTS.items():
        if all(
            glass[k.split(".")[1]] == f.get(k, default)
            for k, default in (("glass.law", None), ("glass.weight_fraction", 0.0), ("glass.tilt_sine", 0.3 / 4.7))
        ):
            return name
    return "?"


def mean_sem(x):
    x = np.asarray([v for v in x if v is not None], float)
    if len(x) == 0:
        return float("nan"), float("nan")
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else float("nan")


def calibrate(a, out: Path) -> int:
    seeds = study.seeds(a.seeds)
    cases = []
    for v in a.variants:
        for b in a.betas or BETAS[v]:
            cases.append({**VARIANTS[v], **SCENES["bead"], **beta_fields(b), "bed.seed": seeds})
    rows = sweep(out, "calibrate_" + "_".join(a.variants), a.quick, cases, a.workers, a.dt)
    path = out / "calibration.json"
    cal = json.loads(path.read_text()) if path.exists() else {}
    for v in a.variants:
        betas = sorted(a.betas or BETAS[v])
        table = {
            b: [
                r["final_depth_m"]
                for r in rows
                if variant_of(r) == v and abs(r["scene"]["materials"]["steel"]["wall_damping_kg_s"] - b) < 1e-12
            ]
            for b in betas
        }
        means = [float(np.mean(table[b])) if table[b] else float("nan") for b in betas]
        beta = crossing(betas, means, TARGET_M)
        for b, m in zip(betas, means):
            _, sem = mean_sem(table[b])
            print(f"{v}: beta {b:.4g} kg/s: y_F = {m * 100:.2f} +- {sem * 100:.2f} cm ({len(table[b])} seeds)")
        print(f"{v}: calibrated beta = {beta if beta is None else f'{beta:.4g}'} kg/s")
        cal[v] = {
            "beta_kg_s": beta,
            "seeds": seeds,
            "scan": {f"{b:g}": m for b, m in zip(betas, means)},
            "bracketed": beta is not None,
        }
    path.write_text(json.dumps(cal, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


def screen(a, out: Path) -> int:
    cal = read_calibration(out)
    seeds = study.seeds(a.seeds)
    cases = []
    for v in a.variants:
        beta = beta_for_screen(v, cal)
        if beta is None:
            print(f"{v}: not calibrated: run 'calibrate --variants {v}' first")
            continue
        for s in a.scenes:
            cases.append({**VARIANTS[v], **SCENES[s], **beta_fields(float(f"{beta:.4g}")), "bed.seed": seeds})
    sweep(out, "screen_" + "_".join(a.variants + a.scenes), a.quick, cases, a.workers, a.dt)
    return report(a, out, cal)


def report(a, out: Path, cal: dict | None = None) -> int:
    """The summary of every screen table in OUT (screen_*_runs.csv) for --variants and --scenes."""
    if cal is None:
        cal = read_calibration(out)
        for v in a.variants:
            beta_for_screen(v, cal)
    rows = [r for p in sorted(out.glob("screen_*_runs.csv")) for r in read_runs(p)]
    for r in rows:
        r["variant"] = variant_of(r)
        r["scene_kind"] = scene_name(r)
    study.write_csv(
        out / "screen.csv",
        rows,
        [
            "variant",
            "scene_kind",
            "seed",
            "final_depth_m",
            "final_tilt_deg",
            "creep_m_s",
            "at_rest",
            "reached_floor",
            "reached_wall",
            "stop_time_s",
            "steps",
            "wall_time_s",
            "run_dir",
        ],
    )
    summary = []
    for v in a.variants:
        for s in a.scenes:
            sel = [r for r in rows if r["variant"] == v and r["scene_kind"] == s]
            if not sel:
                continue
            clean = [r for r in sel if not r.get("reached_floor") and not r.get("reached_wall")]
            y, ye = mean_sem([r["final_depth_m"] for r in sel])
            tilt, tilte = mean_sem([r["final_tilt_deg"] for r in sel])
            creep, _ = mean_sem([r["creep_m_s"] for r in sel])
            summary.append(
                dict(
                    variant=v,
                    scene=s,
                    runs=len(sel),
                    y_f_cm=round(y * 100, 2),
                    y_f_sem_cm=round(ye * 100, 2),
                    tilt_deg=round(tilt, 1),
                    tilt_sem_deg=round(tilte, 1),
                    creep_mm_s=round(creep * 1000, 3),
                    at_rest=sum(bool(r["at_rest"]) for r in sel),
                    floor=sum(bool(r.get("reached_floor")) for r in sel),
                    wall=sum(bool(r.get("reached_wall")) for r in sel),
                    clean=len(clean),
                    beta_kg_s=sel[0]["scene"]["materials"]["steel"]["wall_damping_kg_s"],
                    note=cal.get(v, {}).get("note", "calibrated"),
                )
            )
    cols = list(summary[0]) if summary else []
    study.write_csv(out / "summary.csv", summary, cols)
    md = [
        "| variant | beta kg/s | scene | runs | y_F cm (mean +- sem) | tilt deg | creep mm/s | at rest | floor | wall |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        md.append(
            f"| {r['variant']} | {r['beta_kg_s']:.3g} | {r['scene']} | {r['runs']} | {r['y_f_cm']:.2f} +- "
            f"{r['y_f_sem_cm']:.2f} | {r['tilt_deg']} | {r['creep_mm_s']} | {r['at_rest']} | {r['floor']} | {r['wall']} |"
        )
    (out / "summary.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    plot(summary, out / "screen.png", a.quick)
    return 0


def read_calibration(out: Path) -> dict:
    path = out / "calibration.json"
    if not path.exists():
        raise SystemExit(f"glass_ablation: {path} does not exist: run the calibrate stage first")
    return json.loads(path.read_text())


def beta_for_screen(v: str, cal: dict) -> float | None:
    """The variant's calibrated beta; where 5 cm was not bracketed, the scanned beta whose
    mean came closest (cal[v]["note"] says so); for the viscous variant without a
    calibration of its own, the package's (pymgran/model/data/calibration.json)."""
    c = cal.get(v)
    if c is None and v == "viscous":
        from pymgran.model.materials import default_materials

        beta = default_materials().steel.wall_damping_kg_s
        cal[v] = {"beta_kg_s": beta, "note": "the package's calibration (pymunk 1e-4 s, 0.25 x 0.15 m bed)"}
        return beta
    if c is None:
        return None
    if c["beta_kg_s"] is None:
        scan = {float(b): m for b, m in c["scan"].items()}
        beta = min(scan, key=lambda b: abs(scan[b] - TARGET_M))
        c["note"] = f"5 cm not reached: the closest scanned beta ({scan[beta] * 100:.2f} cm)"
        c["beta_kg_s"] = beta
    return c["beta_kg_s"]


def scene_name(res: dict) -> str:
    it = res["scene"]["intruder"]
    if it["kind"] != "jet":
        return f"{it['kind']}{it['n']}"
    gapped = "_gapped" if it.get("jet_release") == "gapped" else ""
    return "bead" if it["n"] == 1 else f"jet{it['rows']}x{it['columns']}{gapped}"


def plot(summary, path: Path, quick: bool) -> None:
    import matplotlib.pyplot as plt

    variants = list(dict.fromkeys(r["variant"] for r in summary))
    scenes = list(dict.fromkeys(r["scene"] for r in summary))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    w = 0.8 / max(1, len(variants))
    for k, v in enumerate(variants):
        rs = {r["scene"]: r for r in summary if r["variant"] == v}
        x = np.arange(len(scenes)) + (k - (len(variants) - 1) / 2) * w
        axes[0].bar(
            x,
            [rs[s]["y_f_cm"] if s in rs else np.nan for s in scenes],
            w,
            yerr=[2 * rs[s]["y_f_sem_cm"] if s in rs else 0 for s in scenes],
            label=v,
            capsize=2,
        )
        axes[1].bar(x, [rs[s]["tilt_deg"] if s in rs else np.nan for s in scenes], w, label=v)
    for ax, lab in zip(axes, ("final depth y_F, cm (bars: 2 sem)", "final tilt, deg")):
        ax.set_xticks(np.arange(len(scenes)), scenes)
        ax.tick_params(axis="x", labelrotation=20)
        ax.set_ylabel(lab)
    axes[0].axhline(TARGET_M * 100, color="k", lw=0.8, ls=":")
    axes[0].legend(fontsize=8)
    study.save_figure(fig, path, dpi=110, quick=quick, title="glass-friction ablation", fontsize=None)


def main(argv=None) -> int:
    ap = study.parser(__doc__)
    ap.add_argument("stage", choices=["calibrate", "screen", "report"])
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated, of " + ", ".join(VARIANTS))
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma-separated, of " + ", ".join(SCENES))
    ap.add_argument("--betas", help="calibrate: this beta grid (kg/s, comma-separated) for every variant")
    ap.add_argument("--seeds", type=int, help="bed seeds 0, 1, ... (default 6; --quick 2)")
    ap.add_argument(
        "--dt",
        type=float,
        help="pymunk time step, s (default 2.5e-4: screening numerics; 1e-4 s checks a result at the accurate default)",
    )
    a = ap.parse_args(argv)
    a.variants = study.names(ap, "--variants", a.variants, VARIANTS)
    a.scenes = study.names(ap, "--scenes", a.scenes, SCENES)
    a.betas = [float(b) for b in a.betas.split(",")] if a.betas else None
    a.seeds = a.seeds if a.seeds is not None else (2 if a.quick else 6)
    out = study.out_dir(a, __file__)
    t0 = time.perf_counter()
    rc = {"calibrate": calibrate, "screen": screen, "report": report}[a.stage](a, out)
    study.done(__file__, t0, [out])
    return rc


if __name__ == "__main__":
    raise SystemExit(main())

"""Bed screening: which bed (pour and packing) shows which of the study's claims.

    python scenarios/bed_screening.py beds      [--variants ...] [--seeds 8] [--engine reference]
    python scenarios/bed_screening.py calibrate [--variants ...] [--seeds 8] [--engine reference]
    python scenarios/bed_screening.py screen    [--variants ...] [--seeds 8] [--engine reference]
    python scenarios/bed_screening.py report    [--variants ...]              (from what OUT holds)

Each variant is a bed (VARIANTS: poured plain; poured with the glass acting, bed.pour_glass,
the package's default; and that at the lowest packing it reaches, deposition friction 2), every one
with the rigid rod's glass friction on each bead (glass.rigid_friction "per_bead"), and the
plain bed with the rod's friction at its centre (plain_centre: only its rigid rods run; the
other scenes and the calibration are plain's).
beds: pours each variant's beds (bed seeds 0, 1, ...) and prepares them for the engine, two
at a time, so that the sweeps never pour one bed twice.
calibrate: the single steel bead from 0.15 m on each variant's beds, on a grid of the
engine's calibration constant (the reference engine: beta, kg/s, every material alike; pymunk:
the spheres' glass friction coefficient: docs/glass_friction.md, "One calibration per
engine"); the constant where the seed mean of y_F crosses 5.0 cm (log-linear,
scenarios/calibrate.py's rule) goes to OUT/calibration.json. Nothing else is fitted.
screen: each calibrated variant on the six scenes (SCENES) on the same seeds; the summary
per variant and scene (y_F, final tilt, a jet's final width / height, at rest, floor, wall)
and the claims of ../shared/PAPER.md scored per variant (CLAIMS) go to OUT/summary.md and
OUT/claims.md; runs in OUT/*_runs.csv and their folders.

The bed is 0.25 x 0.25 m; pymunk runs at 5e-5 s / 60 iterations (the step at which the
rigid rod's tilt converges within its standard error, docs/study.md), the reference engine
at its own adaptive step; the run control is the package's (rest: no bead moved 5 um in 0.05 s;
t_max 2 s).
--quick is a smoke test (8 x 6 cm beds, two seeds, short runs): not a result.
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
from calibrate import crossing  # noqa: E402
from glass_ablation import SCENES as ABLATION_SCENES  # noqa: E402
from glass_ablation import mean_sem, scene_name, sweep  # noqa: E402

VARIANTS = {
    "plain": {"bed.pour_glass": False},
    "pourglass": {"bed.pour_glass": True},
    "pourglass_mu2": {"bed.pour_glass": True, "bed.deposition_friction": 2.0},
    # the plain bed with the rigid rod's friction at its centre
    "plain_centre": {"bed.pour_glass": False, "glass.rigid_friction": "centre"},
}
COMMON = {"glass.rigid_friction": "per_bead"}
#: a variant that differs from another only in the rigid rod's glass friction: calibrated and
#: run as that one, but for its rigid scenes (the bead, jets and flexible rods are the same runs)
SAME_BED = {"plain_centre": "plain"}
SCENES = {
    **{k: ABLATION_SCENES[k] for k in ("bead", "jet15x1", "rigid15", "flexible15")},
    "rigid5": {"intruder.kind": "rigid", "intruder.n": 5},
    "flexible5": {"intruder.kind": "flexible", "intruder.n": 5},
}
#: per engine: the calibrated field (set on every material) and its grid
KNOBS = {
    "reference": ("wall_damping_kg_s", (1e-5, 1e-4, 4e-4)),
    "pymunk": ("glass_friction", (0.35, 0.5, 0.7)),
}
TARGET_M = 0.05
BASE = {
    "cell": {"width_m": 0.25},
    "bed": {"depth_m": 0.25},
    "pymunk": {"dt_s": 5e-5, "iterations": 60},
}
QUICK_BASE = {
    "cell": {"width_m": 0.08},
    "bed": {"depth_m": 0.06},
    "drop": {"h0_m": 0.05},
    "pymunk": {"dt_s": 1e-4, "iterations": 30},
    "run": {"t_max_s": 0.4},
}
#: a rod "ends horizontal" at a mean final tilt from the vertical of at least this, deg
HORIZONTAL_DEG = 60.0


def knob_fields(engine: str, value: float) -> dict:
    field, _ = KNOBS[engine]
    return {f"materials.{m}.{field}": float(value) for m in ("eps", "steel", "magnet")}


def base(a) -> dict:
    b = json.loads(json.dumps(QUICK_BASE if a.quick else BASE))
    b["engine"] = a.engine
    return b


def variant_of(res: dict) -> str:
    bed, rod = res["scene"]["bed"], res["scene"]["glass"]["rigid_friction"]
    for name, f in VARIANTS.items():
        if (
            bed["pour_glass"] == f["bed.pour_glass"]
            and bed["deposition_friction"] == f.get("bed.deposition_friction", 0.5)
            and rod == f.get("glass.rigid_friction", COMMON["glass.rigid_friction"])
        ):
            return name
    return "?"


def with_borrowed(rows: list[dict]) -> list[dict]:
    """rows plus, for each SAME_BED variant, its twin's runs of the scenes without a rigid rod."""
    out = list(rows)
    for v, twin in SAME_BED.items():
        if any(r["variant"] == v for r in rows):
            out += [
                {**r, "variant": v} for r in rows if r["variant"] == twin and not r["scene_kind"].startswith("rigid")
            ]
    return out


def _prepare(job):
    """Pour one bed and prepare it for the engine (get_bed caches both); (variant, seed, phi, s)."""
    variant, seed, spec = job
    from pymgran.api import scene as make_scene
    from pymgran.engines.pour import get_bed

    sections: dict = json.loads(json.dumps(spec))
    for path, value in {**VARIANTS[variant], **SCENES["bead"], "bed.seed": seed}.items():
        sec, key = path.split(".")
        sections.setdefault(sec, {})[key] = value
    t = time.perf_counter()
    bed = get_bed(make_scene(**sections))
    return variant, seed, bed.phi, time.perf_counter() - t


def beds(a, out: Path) -> int:
    from pymgran.study.executor import map_tasks

    jobs = [(v, s, base(a)) for v in a.variants if v not in SAME_BED for s in study.seeds(a.seeds)]

    def report(_, r):
        print(f"{r[0]} seed {r[1]}: phi {r[2]:.4f} ({r[3]:.0f} s)", flush=True)

    for _ in map_tasks(_prepare, jobs, workers=a.workers, each=report):
        pass
    return 0


def calibrate(a, out: Path) -> int:
    seeds = study.seeds(a.seeds)
    field, grid = KNOBS[a.engine]
    variants = [v for v in a.variants if v not in SAME_BED]  # calibrated as their twin
    cases = [
        {**COMMON, **VARIANTS[v], **SCENES["bead"], **knob_fields(a.engine, x), "bed.seed": seeds}
        for v in variants
        for x in grid
    ]
    rows = sweep(out, f"calibrate_{a.engine}_" + "_".join(variants), a.quick, cases, a.workers, base=base(a))
    path = out / "calibration.json"
    cal = json.loads(path.read_text()) if path.exists() else {}
    for v in variants:
        table = {x: [r["final_depth_m"] for r in rows if variant_of(r) == v and _knob(r, field) == x] for x in grid}
        means = [float(np.mean(table[x])) if table[x] else float("nan") for x in grid]
        value = crossing(list(grid), means, TARGET_M)
        for x, m in zip(grid, means):
            _, sem = mean_sem(table[x])
            print(f"{v}: {field} {x:.4g}: bead y_F = {m * 100:.2f} +- {sem * 100:.2f} cm ({len(table[x])} seeds)")
        if value is None:  # not bracketed: the closest, said so
            value = grid[int(np.nanargmin([abs(m - TARGET_M) for m in means]))]
            note = "5 cm not bracketed: the closest of the grid"
        else:
            note = "bracketed"
        print(f"{v}: {field} = {value:.4g} ({note})")
        cal.setdefault(a.engine, {})[v] = {
            "field": field,
            "value": float(f"{value:.4g}"),
            "note": note,
            "seeds": seeds,
            "scan": {f"{x:g}": m for x, m in zip(grid, means)},
        }
    path.write_text(json.dumps(cal, indent=2) + "\n")
    print(f"wrote {path}")
    return 0


def _knob(res: dict, field: str) -> float:
    return res["scene"]["materials"]["steel"][field]


def screen(a, out: Path) -> int:
    cal = _calibration(out).get(a.engine, {})
    cases = []
    for v in a.variants:
        own = SAME_BED.get(v, v)
        if own not in cal:
            print(f"{v}: not calibrated on {a.engine}: run 'calibrate --variants {own}' first")
            continue
        fields = knob_fields(a.engine, cal[own]["value"])
        for s in a.scenes:
            if v in SAME_BED and not s.startswith("rigid"):
                continue  # the twin's run (with_borrowed)
            cases.append({**COMMON, **VARIANTS[v], **SCENES[s], **fields, "bed.seed": study.seeds(a.seeds)})
    sweep(out, f"screen_{a.engine}_" + "_".join(a.variants), a.quick, cases, a.workers, base=base(a))
    return report(a, out)


def _calibration(out: Path) -> dict:
    path = out / "calibration.json"
    return json.loads(path.read_text()) if path.exists() else {}


def jet_aspect(run_dir: str) -> float:
    """A jet's final width over its height (bead centres' extents plus one diameter)."""
    with np.load(Path(run_dir) / "track.npz") as z:
        p, d = z["pos"][-1], 2 * float(z["radius"])
    return float((np.ptp(p[:, 0]) + d) / (np.ptp(p[:, 1]) + d))


def paired(rows, v, s1, s2):
    """(mean, sem) of y_F(s1) - y_F(s2) over the seeds both have, m."""
    a = {r["seed"]: r["final_depth_m"] for r in rows if r["variant"] == v and r["scene_kind"] == s1}
    b = {r["seed"]: r["final_depth_m"] for r in rows if r["variant"] == v and r["scene_kind"] == s2}
    return mean_sem([a[k] - b[k] for k in sorted(set(a) & set(b))])


def claims(rows, v) -> list[tuple[str, str, str]]:
    """The claims of ../shared/PAPER.md on the screening scenes: (claim, measured, holds?)."""

    def sel(s):
        return [r for r in rows if r["variant"] == v and r["scene_kind"] == s]

    def diff(s1, s2):
        d, e = paired(rows, v, s1, s2)
        return d, e, f"{100 * d:+.2f} +- {100 * e:.2f} cm"

    out = []
    d1, e1, t1 = diff("rigid15", "jet15x1")
    d2, e2, t2 = diff("flexible15", "jet15x1")
    out.append(
        ("rods sink deeper than jets (N = 15)", f"rigid - jet {t1}; flexible - jet {t2}", d1 > 2 * e1 and d2 > 2 * e2)
    )
    d, e, t = diff("rigid5", "flexible5")
    out.append(("short rods alike (N = 5)", f"rigid - flexible {t}", abs(d) < 2 * e))
    d, e, t = diff("rigid15", "flexible15")
    out.append(("long rigid rods deeper than flexible (N = 15)", f"rigid - flexible {t}", d > 2 * e))
    tilts = {s: mean_sem([r["final_tilt_deg"] for r in sel(s)]) for s in ("rigid15", "flexible15")}
    text = "; ".join(f"{s} {m:.0f} +- {e:.0f} deg" for s, (m, e) in tilts.items())
    out.append(
        (
            f"rods end horizontal (tilt >= {HORIZONTAL_DEG:.0f} deg)",
            text,
            all(m >= HORIZONTAL_DEG for m, _ in tilts.values()),
        )
    )
    asp = mean_sem([jet_aspect(r["run_dir"]) for r in sel("jet15x1")])
    out.append(("jets end as layers (width / height > 1)", f"15 x 1 jet: {asp[0]:.2f} +- {asp[1]:.2f}", asp[0] > 1))
    n_rest = sum(bool(r["at_rest"]) for r in rows if r["variant"] == v)
    n = sum(r["variant"] == v for r in rows)
    out.append(("every intruder comes to rest", f"{n_rest} of {n} runs", n_rest == n))
    scenes = {
        "rods sink deeper": ("rigid15", "flexible15", "jet15x1"),
        "short rods": ("rigid5", "flexible5"),
        "long rigid": ("rigid15", "flexible15"),
        "rods end": ("rigid15", "flexible15"),
        "jets end": ("jet15x1",),
        "every intruder": tuple(SCENES),
    }
    verdicts = []
    for c, m, ok in out:
        used = next(v for k, v in scenes.items() if c.startswith(k))
        floor = sum(bool(r.get("reached_floor")) for s in used for r in sel(s))
        note = f" ({floor} run(s) floor-limited: their depth is a lower bound)" if floor else ""
        verdicts.append((c, m + note, "holds" if ok else "fails"))
    return verdicts


def report(a, out: Path) -> int:
    from glass_ablation import read_runs

    cal = _calibration(out).get(a.engine, {})
    rows = [r for p in sorted(out.glob(f"screen_{a.engine}_*_runs.csv")) for r in read_runs(p)]
    rows = list({r["run_dir"]: r for r in rows}.values())  # a run in two tables counts once
    for r in rows:
        r["variant"], r["scene_kind"] = variant_of(r), scene_name(r)
    rows = with_borrowed(rows)
    study.write_csv(
        out / f"screen_{a.engine}.csv",
        rows,
        [
            "variant",
            "scene_kind",
            "seed",
            "phi",
            "final_depth_m",
            "final_tilt_deg",
            "at_rest",
            "reached_floor",
            "reached_wall",
            "stop_time_s",
            "wall_time_s",
            "run_dir",
        ],
    )
    md = [
        f"engine {a.engine}; the rigid rod's glass friction per bead (plain_centre: at its centre)",
        "",
        "| bed | phi | calibrated | scene | runs | y_F cm | tilt deg | at rest | floor | wall |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    cl = [f"engine {a.engine}", "", "| bed | phi | claim | measured | holds? |", "|---|---|---|---|---|"]
    for v in a.variants:
        mine = [r for r in rows if r["variant"] == v]
        if not mine:
            continue
        phi, phie = mean_sem([r["phi"] for r in mine if r["scene_kind"] == "bead"] or [r["phi"] for r in mine])
        c = cal.get(SAME_BED.get(v, v), {})
        knob = f"{c.get('field', '?')} {c.get('value', float('nan')):.3g}"
        for s in a.scenes:
            sel = [r for r in mine if r["scene_kind"] == s]
            if not sel:
                continue
            y, ye = mean_sem([r["final_depth_m"] for r in sel])
            t, te = (
                mean_sem([r["final_tilt_deg"] for r in sel])
                if s != "bead" and not s.startswith("jet")
                else (None, None)
            )
            tilt = "-" if t is None or math.isnan(t) else f"{t:.1f} +- {te:.1f}"
            md.append(
                f"| {v} | {phi:.3f} | {knob} | {s} | {len(sel)} | {100 * y:.2f} +- {100 * ye:.2f} | {tilt} | "
                f"{sum(bool(r['at_rest']) for r in sel)} | {sum(bool(r.get('reached_floor')) for r in sel)} | "
                f"{sum(bool(r.get('reached_wall')) for r in sel)} |"
            )
        if all(any(r["scene_kind"] == s for r in mine) for s in SCENES):
            for claim, measured, verdict in claims(rows, v):
                cl.append(f"| {v} | {phi:.3f} | {claim} | {measured} | {verdict} |")
    (out / f"summary_{a.engine}.md").write_text("\n".join(md) + "\n")
    (out / f"claims_{a.engine}.md").write_text("\n".join(cl) + "\n")
    print("\n".join(md + [""] + cl))
    return 0


def main(argv=None) -> int:
    ap = study.parser(__doc__)
    ap.add_argument("stage", choices=["beds", "calibrate", "screen", "report"])
    ap.add_argument("--variants", default=",".join(VARIANTS), help="comma-separated, of " + ", ".join(VARIANTS))
    ap.add_argument("--scenes", default=",".join(SCENES), help="comma-separated, of " + ", ".join(SCENES))
    ap.add_argument("--engine", default="reference", choices=list(KNOBS))
    ap.add_argument("--seeds", type=int, help="bed seeds 0, 1, ... (default 8; --quick 2)")
    a = ap.parse_args(argv)
    a.variants = study.names(ap, "--variants", a.variants, VARIANTS)
    a.scenes = study.names(ap, "--scenes", a.scenes, SCENES)
    a.seeds = a.seeds if a.seeds is not None else (2 if a.quick else 8)
    out = study.out_dir(a, __file__)
    t0 = time.perf_counter()
    rc = {"beds": beds, "calibrate": calibrate, "screen": screen, "report": report}[a.stage](a, out)
    study.done(__file__, t0, [out])
    return rc


if __name__ == "__main__":
    raise SystemExit(main())

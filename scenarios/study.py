"""Shared settings and helpers of the study's figure scripts (scenarios/fig*.py, rotation_stats.py).

The figure bed is the package's default one (Cell.width_m x Bed.depth_m).
Everything else is the package's default Scene: calibrated materials, accurate pymunk numerics,
t_max 2 s with stop at rest. Nothing here is tuned to any figure.

``--quick`` is a smoke test of a script, not a result: a 0.10 m x 0.08 m bed,
cheap pymunk numerics (dt 2.5e-4 s, 60 iterations), t_max 0.5 s, fewer seeds
and parameter values (why 60 iterations and not the --fast preview's 30:
docs/stability.md). Many runs go through pymgran's sweep and executor.

The scripts run as ``python scenarios/NAME.py``, so this folder is on sys.path
and ``import study`` works; they write into renders/NAME/ unless --out is given.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")  # files only, no display

import numpy as np  # noqa: E402
import tomli_w  # noqa: E402  (the standard library reads TOML but cannot write it)

from pymgran.model.scene import Bed, Cell  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RENDERS = ROOT / "renders"

#: the figure bed: the default one
CELL_WIDTH_M = Cell.width_m
BED_DEPTH_M = Bed.depth_m
QUICK_CELL_WIDTH_M = 0.10
QUICK_BED_DEPTH_M = 0.08
QUICK_T_MAX_S = 0.5
QUICK_DT_S = 2.5e-4  # PymunkNumerics.fast().dt_s
QUICK_ITERATIONS = 60  # PymunkNumerics().iterations, see above
#: the study's drop height for rods (final depth versus N)
ROD_H0_M = 0.15
KINDS = ("rigid", "flexible")
#: what a --quick figure says of itself
QUICK_NOTE = "--quick: small bed, cheap numerics, not a result"


# -- command line ----------------------------------------------------------------


def parser(
    doc: str, *, workers: bool = True, dt: bool = False, cell: bool = False, scheduler: bool = False
) -> argparse.ArgumentParser:
    """The scripts' common options; scheduler: --scheduler, for the scripts whose runs go
    through run_sweep."""
    ap = argparse.ArgumentParser(
        description=doc.strip().splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    ap.add_argument(
        "--quick", action="store_true", help="smoke test: small bed, cheap numerics, few runs (not a result)"
    )
    ap.add_argument("--out", metavar="DIR", help="output folder (default: renders/<script name>)")
    if workers:
        ap.add_argument("--workers", type=int, default=2, help="simulation processes")
    if scheduler:
        ap.add_argument(
            "--scheduler",
            metavar="ADDRESS",
            help="run the sweep on this dask.distributed scheduler (tcp://HOST:PORT) instead of local processes",
        )
    if dt:
        ap.add_argument(
            "--dt", type=float, help="pymunk time step, s (default: the Scene's; 2.5e-4 s is the cheap screening step)"
        )
    if cell:
        ap.add_argument(
            "--width",
            type=float,
            default=CELL_WIDTH_M,
            help="cell (bed) width, m; 1.0 with --depth 0.5 is the study's scale",
        )
        ap.add_argument("--depth", type=float, default=BED_DEPTH_M, help="bed depth, m")
    return ap


def cell_size(args) -> tuple[float, float] | None:
    """(width, depth) in m the --width / --depth options ask, None at the figure bed's;
    they do not go with --quick (its bed is the smoke test's)."""
    size = (getattr(args, "width", CELL_WIDTH_M), getattr(args, "depth", BED_DEPTH_M))
    if size == (CELL_WIDTH_M, BED_DEPTH_M):
        return None
    if args.quick:
        raise SystemExit("--width and --depth do not go with --quick (its bed is the smoke test's 0.10 x 0.08 m)")
    return size


def step(args) -> float | None:
    """The --dt option, s (None: the Scene's step); it does not go with --quick (whose
    numerics are the smoke test's: it would be ignored)."""
    dt = getattr(args, "dt", None)
    if dt is not None and args.quick:
        raise SystemExit(f"--dt does not go with --quick (its step is the smoke test's {QUICK_DT_S:g} s)")
    return dt


def out_dir(args, script_file: str) -> Path:
    out = Path(args.out) if args.out else RENDERS / Path(script_file).stem
    out.mkdir(parents=True, exist_ok=True)
    return out


def save_figure(
    fig, path, *, dpi: int, quick: bool = False, title: str | None = None, fontsize: float | None = 9
) -> Path:
    """Title fig (``title``, with QUICK_NOTE after it in quick mode; neither: no title;
    fontsize None: matplotlib's), lay it out, write it to path at dpi and close it; returns path."""
    import matplotlib.pyplot as plt

    note = QUICK_NOTE if quick else None
    text = f"{title} ({note})" if title and note else title or note
    if text:
        fig.suptitle(text, **({} if fontsize is None else {"fontsize": fontsize}))
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def done(script_file: str, t0: float, paths) -> None:
    print(f"{Path(script_file).stem}: wrote " + ", ".join(str(p) for p in paths))
    print(f"{Path(script_file).stem}: wall time {time.perf_counter() - t0:.1f} s", flush=True)


# -- scenes ----------------------------------------------------------------------


def base_overrides(quick: bool, dt_s: float | None = None, cell: tuple[float, float] | None = None) -> dict:
    """The figure bed, or cell = (width, depth) m (and in quick mode the cheap numerics;
    dt_s a pymunk step), in the Scene's JSON layout."""
    if not quick:
        width, depth = cell or (CELL_WIDTH_M, BED_DEPTH_M)
        return {"cell": {"width_m": width}, "bed": {"depth_m": depth}, **({"pymunk": {"dt_s": dt_s}} if dt_s else {})}
    return {
        "cell": {"width_m": QUICK_CELL_WIDTH_M},
        "bed": {"depth_m": QUICK_BED_DEPTH_M},
        "pymunk": {"dt_s": QUICK_DT_S, "iterations": QUICK_ITERATIONS},
        "run": {"t_max_s": QUICK_T_MAX_S},
    }


def intruder_fields(kind: str, n: int | None = None, rows: int | None = None, columns: int | None = None) -> dict:
    if kind == "jet":
        return {"kind": "jet", "rows": rows, "columns": columns}
    return {"kind": kind, "n": n}


def make_scene(quick: bool, *, kind: str, seed: int, h0_m: float, n=None, rows=None, columns=None):
    """A Scene on the figure bed (the default Scene otherwise)."""
    from pymgran.model.scene import Scene

    d = Scene().to_dict()
    for section, values in base_overrides(quick).items():
        d[section].update(values)
    d["intruder"].update(intruder_fields(kind, n, rows, columns), material=None)
    d["drop"]["h0_m"] = h0_m
    d["bed"]["seed"] = seed
    return Scene.from_dict(d)


def _simulate_job(job):
    from pymgran.model.scene import Scene
    from pymgran.run.simulate import simulate

    scene_dict, run_dir, capture_hz = job
    return simulate(Scene.from_dict(scene_dict), run_dir, progress=False, capture_hz=capture_hz)


def simulate_many(scenes_and_dirs, workers: int, capture_hz=None) -> list[dict]:
    """simulate() each (scene, run_dir) with frame capture, on ``workers`` processes
    (pymgran's executor); results in the given order."""
    from pymgran.study.executor import map_tasks

    jobs = [(s.to_dict(), str(d), capture_hz) for s, d in scenes_and_dirs]
    return map_tasks(_simulate_job, jobs, workers=workers)


# -- sweeps ----------------------------------------------------------------------


def run_sweep(
    out: Path,
    name: str,
    quick: bool,
    grid: dict | None,
    workers: int,
    cases=(),
    dt_s: float | None = None,
    cell: tuple[float, float] | None = None,
    scheduler: str | None = None,
) -> tuple[list[dict], Path, int]:
    """Write out/NAME.toml (figure bed or cell = (width, depth) m, + grid and/or cases), run
    it with pymgran's sweep (local processes, or the dask scheduler at ``scheduler``) into
    out/NAME.csv keeping every run's folder (out/NAME_runs/<scene hash>/, with
    track.csv), and return (this sweep's ok rows, the runs folder, the number of
    failed runs; they are printed and left out of the figures). Rows of other
    scenes a resumed CSV may hold (another --quick setting) are left out."""
    from pymgran.model.errors import SceneError
    from pymgran.study.sweep import load_sweep, read_rows
    from pymgran.study.sweep import run_sweep as sweep_run

    spec_path, csv_path = out / f"{name}.toml", out / f"{name}.csv"
    spec = {
        "base": base_overrides(quick, dt_s, cell),
        **({"grid": grid} if grid else {}),
        **({"cases": list(cases)} if cases else {}),
    }
    spec_path.write_text(
        f"# written by scenarios/{name}.py; the same runs: pymgran sweep {spec_path.name} "
        f"--out {csv_path.name} --keep-runs\n" + tomli_w.dumps(spec)
    )
    try:
        sweep = load_sweep(spec_path)
    except SceneError as exc:  # a bad option value (e.g. --width out of range): one line, exit 1
        raise SystemExit(f"{name}: {exc}") from None
    s = sweep_run(sweep, csv_path, workers=workers, keep_runs=True, scheduler=scheduler)
    print(f"sweep {spec_path}: {s.ran} run ({s.ok} ok, {s.errors} failed), {s.skipped} already done", flush=True)
    want = {t.hash for t in sweep.tasks}
    rows = [r for r in read_rows(csv_path) if r["scene_hash"] in want]
    bad = [r for r in rows if r["status"] != "ok"]
    for r in bad:
        print(f"  failed: {r['scene_name']}: {r['error']}")
    floor = sum(r["reached_floor"] == "true" for r in rows)
    if floor:
        print(
            f"  {floor} of {len(rows)} runs reached the bed's floor: their depth is a lower bound "
            f"(reached_floor in {csv_path.name})"
        )
    return [r for r in rows if r["status"] == "ok"], csv_path.with_name(csv_path.stem + "_runs"), len(bad)


def add_from_csv(ap) -> None:
    """--from-csv: draw from sweep tables already made (repeatable) instead of running."""
    ap.add_argument(
        "--from-csv",
        metavar="CSV",
        action="append",
        help="summarise and draw the ok rows of this sweep table (its runs beside it in CSV_runs/); "
        "repeat it to combine tables (e.g. two beds); run nothing",
    )


def rows_from_csvs(paths) -> list[dict]:
    """The ok rows of the sweep tables at paths, each with "run_dir": its kept run folder
    (<table>_runs/<scene hash>); a scene in two tables counts once (the first)."""
    from pymgran.study.sweep import read_rows

    rows, seen = [], set()
    for path in map(Path, paths):
        if not path.is_file():
            raise SystemExit(f"--from-csv: no sweep table at {path}")
        runs = path.with_name(path.stem + "_runs")
        for r in read_rows(path):
            if r["status"] == "ok" and r["scene_hash"] not in seen:
                seen.add(r["scene_hash"])
                rows.append({**r, "run_dir": runs / r["scene_hash"]})
    return rows


def read_track(run_dir) -> dict:
    """track.csv of a run as name -> float array."""
    with open(Path(run_dir) / "track.csv", newline="") as f:
        rows = list(csv.reader(f))
    names, data = rows[0], np.array(rows[1:], dtype=float).reshape(-1, len(rows[0]))
    return {n: data[:, i] for i, n in enumerate(names)}


def read_result(run_dir) -> dict:
    return json.loads((Path(run_dir) / "result.json").read_text())


def write_csv(path, rows, columns) -> Path:
    """rows (dicts; keys not in columns left out) as a CSV table (pymgran.run.tables' cells)."""
    from pymgran.run.tables import write_csv as write_table

    return write_table(path, rows, list(columns))


def add_size_options(ap, what: str, ns, quick_ns, n_seeds: int, quick_seeds: int) -> None:
    """The options of a script that varies the intruder size N over bed seeds at one H0."""
    ap.add_argument(
        "--ns",
        help=f"{what}, comma-separated (default {','.join(map(str, ns))}; --quick: {','.join(map(str, quick_ns))})",
    )
    ap.add_argument(
        "--seeds", type=int, help=f"bed seeds per point: 0, 1, ... (default {n_seeds}; --quick: {quick_seeds})"
    )
    ap.add_argument("--h0", type=float, default=ROD_H0_M, help="drop height, m")
    ap.set_defaults(_sizes=(tuple(ns), tuple(quick_ns), n_seeds, quick_seeds))


def sizes_and_seed_count(a) -> tuple[list[int], int]:
    """(N values, seeds per point) from the options add_size_options made."""
    ns, quick_ns, n_seeds, quick_seeds = a._sizes
    sizes = [int(x) for x in a.ns.split(",")] if a.ns else list(quick_ns if a.quick else ns)
    return sizes, a.seeds if a.seeds is not None else (quick_seeds if a.quick else n_seeds)


class Start(NamedTuple):
    """What a script that varies N over bed seeds (add_size_options) starts from."""

    args: argparse.Namespace
    out: Path  # the output folder (out_dir)
    ns: list  # the N values (sizes_and_seed_count)
    n_seeds: int  # bed seeds per point
    cell: tuple[float, float] | None  # --width / --depth, m (cell_size; None: the figure bed)
    dt: float | None  # --dt, s (step; None: the Scene's)
    t0: float  # the wall clock at the start (for done)


def start(ap, argv, script_file: str) -> Start:
    """Parse argv with ap (parser + add_size_options), refuse --width / --depth / --dt with
    --quick, start the wall clock and make the output folder."""
    a = ap.parse_args(argv)
    cell, dt = cell_size(a), step(a)
    t0 = time.perf_counter()
    out = out_dir(a, script_file)
    ns, n_seeds = sizes_and_seed_count(a)
    return Start(a, out, ns, n_seeds, cell, dt, t0)


def names(ap, option: str, text: str, allowed) -> list[str]:
    """The comma-separated names of an option's text, each one of allowed (else ap.error
    naming the option and the allowed names)."""
    out = [v for v in text.split(",") if v]
    for v in out:
        if v not in allowed:
            ap.error(f"{option}: unknown name {v!r}; allowed: {', '.join(allowed)}")
    return out


def seeds(count: int, start: int = 0) -> list[int]:
    if count < 1:
        raise SystemExit("--seeds must be at least 1")
    return list(range(start, start + count))

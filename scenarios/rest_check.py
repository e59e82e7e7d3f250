"""Is a short rest window as safe as a long one? Each run goes on past its stop.

For each screening scene (bead, rigid15, flexible15, jet15x1 of pymgran/study/paired.py;
H0 = 0.15 m, the default glass and bed) and bed seed, the run is made with
``run.stop_at_rest`` off up to ``--t-max`` (s after the impact), and the recorded
track is fed to the rest detector (observers/rest.py, ``RestDetector.scan``) with
the criterion under test (``--window`` s, ``--displacement`` m: the run would have
stopped at the first sample at which no bead had moved more than that over the
window). Per run the CSV gives that stop time, y_F and the tilt there and at the end
of the track, and the largest displacement of any bead from where it stood at the
stop, over the rest of the track: how much a run stopped there would have missed.
The summary gives per scene the largest later displacement, the mean and largest
|y_F(end) - y_F(stop)| and the mean stop time over the runs that came to rest within
the track; those that did not, and those that touched the floor or a wall, are counted.

Writes OUT/rest_check.csv (appended as runs finish; run again, it runs only what is
missing) and OUT/summary.txt.
Run:  python scenarios/rest_check.py --seeds 16 --dt 2.5e-4 --out renders/rest_check
      python scenarios/rest_check.py --engine reference --bed small --scenes bead,jet15x1 --out renders/rest_check_ref
      python scenarios/rest_check.py --quick --out /tmp/rc   (smoke test: seed 0, the bead, 8 x 6 cm bed)
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

from pymgran.study import paired as pairs  # noqa: E402

H0_M = 0.15
COLUMNS = (
    "scene",
    "seed",
    "engine",
    "dt_s",
    "window_s",
    "displacement_m",
    "t_end_s",
    "stop_s",
    "y_stop_m",
    "y_end_m",
    "tilt_stop_deg",
    "tilt_end_deg",
    "later_displacement_m",
    "limited",
    "cpu_time_s",
)


BEDS = {"default": None, "small": (0.08, 0.08), "quick": (0.08, 0.06)}  # (width, depth) m; None: the Scene's


def make_scene(label: str, seed: int, engine: str, dt: float | None, t_max: float, bed: str):
    from pymgran.model.numerics import PymunkNumerics, ReferenceNumerics
    from pymgran.model.scene import Bed, Cell, Drop, Intruder, RunControl, Scene

    size = BEDS[bed]
    kw = (
        dict(bed=Bed(seed=seed))
        if size is None
        else dict(cell=Cell(width_m=size[0]), bed=Bed(depth_m=size[1], seed=seed))
    )
    if dt is not None:
        kw.update(pymunk=PymunkNumerics(dt_s=dt)) if engine == "pymunk" else kw.update(
            reference=ReferenceNumerics(dt_s=dt)
        )
    return Scene(
        intruder=Intruder(**pairs.SCENES[label]),
        drop=Drop(h0_m=H0_M),
        engine=engine,
        run=RunControl(t_max_s=t_max, stop_at_rest=False),
        **kw,
    )


def later_check(kind: str, t, pos, radius: float, surface_y: float, window_s: float, displacement_m: float) -> dict:
    """Where the criterion stops the recorded track and what the track does after it."""
    import numpy as np

    from pymgran.analysis.track import final_numbers
    from pymgran.run.observers import RestDetector

    i = RestDetector(window_s, displacement_m, float(t[1] - t[0])).scan(t, pos)
    end = final_numbers(kind, pos[-1], radius, surface_y)
    row = dict(t_end_s=float(t[-1]), y_end_m=end["final_depth_m"], tilt_end_deg=end["final_tilt_deg"])
    if i is None:
        return dict(row, stop_s=math.nan, y_stop_m=math.nan, tilt_stop_deg=math.nan, later_displacement_m=math.nan)
    at = final_numbers(kind, pos[i], radius, surface_y)
    later = float(np.max(np.linalg.norm(pos[i:] - pos[i], axis=-1)))
    return dict(
        row,
        stop_s=float(t[i]),
        y_stop_m=at["final_depth_m"],
        tilt_stop_deg=at["final_tilt_deg"],
        later_displacement_m=later,
    )


def run_one(task) -> dict:
    label, seed, engine, dt, t_max, window_s, displacement_m, bed_kind, out = task
    import numpy as np

    from pymgran.engines.pour import get_bed
    from pymgran.run.observers import TrackRecorder
    from pymgran.run.simulate import simulate

    scene = make_scene(label, seed, engine, dt, t_max, bed_kind)
    bed = get_bed(scene)
    rec = TrackRecorder()
    c = time.process_time()
    res = simulate(scene, None, bed=bed, observers=[rec], progress=False)
    cpu = time.process_time() - c
    radius = float(scene.intruder_material.radius_m)
    os.makedirs(os.path.join(out, "tracks"), exist_ok=True)  # to test another window without running again
    np.savez_compressed(
        os.path.join(out, "tracks", f"{label}_seed{seed}.npz"),
        t=rec.t,
        pos=rec.pos,
        radius=radius,
        surface_y=bed.surface_y,
    )
    row = later_check(scene.intruder.kind, rec.t, rec.pos, radius, bed.surface_y, window_s, displacement_m)
    return dict(
        scene=label,
        seed=seed,
        engine=engine,
        dt_s=res["dt_s"],
        window_s=window_s,
        displacement_m=displacement_m,
        limited=int(res["reached_floor"] or res["reached_wall"]),
        cpu_time_s=cpu,
        **row,
    )


def mean_sem(x, scale: float) -> str:
    """'mean +- standard error' of x x scale (the error blank for one value)."""
    import numpy as np

    sem = np.std(x, ddof=1) / math.sqrt(len(x)) if len(x) > 1 else math.nan
    return f"{np.mean(x) * scale:7.2f} +- {sem * scale:4.2f}"


def summary(rows) -> list[str]:
    import numpy as np

    lines = [
        "scene        runs  never  limited  stop (s) mean  later disp. max (um)  |dy_F| mean / max (um)"
        "  |dtilt| max (deg)  y_F at stop (cm)  y_F(end) - y_F(stop), mean (um)"
    ]
    for label in dict.fromkeys(r["scene"] for r in rows):
        mine = [r for r in rows if r["scene"] == label]
        ok = [r for r in mine if math.isfinite(r["stop_s"])]  # a wall-limited run's stop is a stop all the same
        never = sum(not math.isfinite(r["stop_s"]) for r in mine)
        lim = sum(bool(r["limited"]) for r in mine)
        if not ok:
            lines.append(f"{label:11s} {len(mine):5d} {never:6d} {lim:8d}  (no run at rest)")
            continue
        shift = np.array([r["y_end_m"] - r["y_stop_m"] for r in ok])
        dy = np.abs(shift) * 1e6
        y_stop = np.array([r["y_stop_m"] for r in ok])
        later = max(r["later_displacement_m"] for r in ok) * 1e6
        tilt = [
            abs(r["tilt_end_deg"] - r["tilt_stop_deg"])
            for r in ok
            if r["tilt_end_deg"] not in (None, "") and math.isfinite(r["tilt_end_deg"])
        ]
        lines.append(
            f"{label:11s} {len(mine):5d} {never:6d} {lim:8d}  {np.mean([r['stop_s'] for r in ok]):13.3f}"
            f"  {later:20.2f}  {dy.mean():10.2f} / {dy.max():8.2f}"
            f"  {max(tilt) if tilt else math.nan:17.3f}  {mean_sem(y_stop, 100)}"
            f"  {np.mean(shift) * 1e6:+9.2f}"
        )
    return lines


def read(path) -> list[dict]:
    def num(v):
        return math.nan if v in ("", "None", "nan") else float(v)

    with open(path, newline="") as f:
        return [
            dict(
                r,
                seed=int(r["seed"]),
                limited=int(r["limited"]),
                **{k: num(r[k]) for k in COLUMNS[3:] if k != "limited"},
            )
            for r in csv.DictReader(f)
        ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=16, help="bed seeds 0..N-1")
    ap.add_argument("--scenes", default=",".join(pairs.SCENES), help=f"comma-separated, of {', '.join(pairs.SCENES)}")
    ap.add_argument("--engine", choices=("pymunk", "reference"), default="pymunk")
    ap.add_argument("--dt", type=float, default=None, help="time step, s (default: the engine's own)")
    ap.add_argument("--t-max", type=float, default=0.5, help="simulated time after the impact, s")
    ap.add_argument("--window", type=float, default=0.05, help="rest window under test, s")
    ap.add_argument("--displacement", type=float, default=5e-6, help="rest displacement under test, m")
    ap.add_argument(
        "--bed",
        choices=("default", "small"),
        default="default",
        help="default: the Scene's default bed; small: the cross-check's 8 x 8 cm bed",
    )
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="renders/rest_check", help="output folder")
    ap.add_argument("--quick", action="store_true", help="smoke test: seed 0, the bead, 8 x 6 cm bed")
    args = ap.parse_args(argv)
    from pymgran.engines.pour import get_bed
    from pymgran.study.executor import map_tasks

    scenes = ["bead"] if args.quick else [s.strip() for s in args.scenes.split(",") if s.strip()]
    bad = [s for s in scenes if s not in pairs.SCENES]
    if bad:
        ap.error(f"--scenes: unknown {', '.join(bad)}; allowed: {', '.join(pairs.SCENES)}")
    if not 0 < args.window < args.t_max:
        ap.error(f"--window must be in (0, --t-max = {args.t_max:g}) s, got {args.window:g}")
    seeds = [0] if args.quick else list(range(args.seeds))
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "rest_check.csv")
    done = read(path) if os.path.exists(path) else []
    have = {(r["scene"], r["seed"]) for r in done}
    bed = "quick" if args.quick else args.bed
    tasks = [
        (label, seed, args.engine, args.dt, args.t_max, args.window, args.displacement, bed, args.out)
        for label in scenes
        for seed in seeds
        if (label, seed) not in have
    ]
    for seed in dict.fromkeys(t[1] for t in tasks):  # settle each bed once, before the workers share the cache
        get_bed(make_scene(scenes[0], seed, args.engine, args.dt, args.t_max, bed))
    t0 = time.perf_counter()
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, COLUMNS)
        if not done:
            writer.writeheader()

        def each(i, row):
            print(
                f"{row['scene']} seed {row['seed']}: stop {row['stop_s']:.3f} s, later "
                f"{row['later_displacement_m'] * 1e6:.2f} um, {row['cpu_time_s']:.0f} s",
                flush=True,
            )
            writer.writerow(row)
            f.flush()

        new = map_tasks(run_one, tasks, workers=args.workers, each=each)
    pairs.report("rest_check", summary(done + list(new)), args.out, t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Run time against bed size: the default scene (a rigid rod of 15
from H0 = 0.15 m, the default glass law) on beds of several widths and depths, one
process, one seed, the same numerics: CPU seconds per simulated second over the first
``--t`` s after release, the bed's settling time, and how many grains move (faster than
``--moving`` m/s) at the end of that time - the work a run does that the far bed does
not need. Freezing off (as the default) is the baseline freezing must beat;
``--freeze`` runs every bed a second time with ``skip.freeze_bed`` on (the same bed,
the same process) and records the awake (not frozen) grains over time.

    python scenarios/bed_size_cost.py --out renders/bed_size_cost [--quick] [--freeze] [--engine E]
    python scenarios/bed_size_cost.py --out DIR --plot A/awake.csv,B/awake.csv   (draw only)

The measurement is pymgran/study/bench_size.py (also ``pymgran bench``'s size series).
Writes OUT/bed_size_cost.csv (one row per bed and freezing), OUT/awake.csv (t, awake
grains per frozen run, every 10 ms), OUT/awake.png (the awake fraction over time) and
OUT/cost.png (CPU s per simulated s against the bed's grains), and prints the table.
``--plot`` draws both from the given awake.csv files and the bed_size_cost.csv beside each.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from pymgran.study.bench_size import FULL_SIZES, QUICK_SIZES, plot_awake, plot_cost, ratios, series  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--quick", action="store_true", help="two small beds, 0.02 s (smoke test)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--t", type=float, default=None, help="simulated time per bed, s (default 0.2; quick 0.02)")
    ap.add_argument("--dt", type=float, default=2.5e-4, help="pymunk step, s (default: the screening step)")
    ap.add_argument("--moving", type=float, default=1e-3, help="speed above which a grain counts as moving, m/s")
    ap.add_argument(
        "--engine",
        choices=("pymunk", "reference"),
        default="pymunk",
        help="engine (default pymunk; --dt is pymunk's, the reference takes its own)",
    )
    ap.add_argument("--freeze", action="store_true", help="also run every bed with the frozen far bed")
    ap.add_argument(
        "--plot",
        default=None,
        help="only draw OUT/awake.png and OUT/cost.png from these awake.csv "
        "files and the bed_size_cost.csv beside each (comma-separated)",
    )
    ap.add_argument("--labels", default=None, help="with --plot: a label per file (comma-separated), e.g. the engines")
    ap.add_argument("--sizes", default=None, help="WxD,WxD,... in m (default: 0.25x0.15 .. 1x0.15, 0.25x0.6)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
    if a.sizes:
        try:
            sizes = [tuple(float(v) for v in s.split("x")) for s in a.sizes.split(",")]
        except ValueError:
            ap.error(f"--sizes must be WxD,WxD,... in metres, got {a.sizes!r}")
    else:
        sizes = QUICK_SIZES if a.quick else FULL_SIZES
    t_s = a.t if a.t is not None else (0.02 if a.quick else 0.2)
    import study

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.plot:
        csvs = a.plot.split(",")
        labels = a.labels.split(",") if a.labels else None
        if labels is not None and len(labels) != len(csvs):
            ap.error(f"--labels needs one label per --plot file ({len(csvs)}), got {len(labels)}")
        costs = [str(Path(c).with_name("bed_size_cost.csv")) for c in csvs]
        missing = [c for c in csvs + costs if not Path(c).is_file()]
        if missing:
            ap.error(f"--plot: no such file: {', '.join(missing)}")
        plot_awake(csvs, out / "awake.png", labels)
        plot_cost(costs, out / "cost.png", labels)
        study.done(__file__, t0, [out / "awake.png", out / "cost.png"])
        return 0
    rows, awake_rows = series(
        sizes,
        engine=a.engine,
        freeze=(False, True) if a.freeze else (False,),
        seed=a.seed,
        t_s=t_s,
        dt=a.dt,
        moving=a.moving,
        out=out,
        log=lambda m: print(m, flush=True),
    )
    for line in ratios(rows):
        print(line)
    plot_cost([out / "bed_size_cost.csv"], out / "cost.png")
    written = [out / "bed_size_cost.csv", out / "cost.png"]
    if awake_rows:
        plot_awake([out / "awake.csv"], out / "awake.png")
        written += [out / "awake.csv", out / "awake.png"]
    study.done(__file__, t0, written)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The reference engine's adaptive step against its fixed default step: y_F and cost.

    python scenarios/reference_adaptive_dt.py [--seeds 0 1] [--width 0.1] [--depth 0.08]

A single steel bead (1 x 1 jet) and a rigid rod of 5 from H0 = 0.15 m onto small beds,
each run to rest (or t_max) twice: reference.adaptive_dt off (the fixed step of the
stiffest pair of the scene) and on (the default). Prints per run the final depth y_F,
clock and integrator steps, the step range and the CPU time, and y_F's difference.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

from conftest import small_scene  # noqa: E402

from pymgran.engines.pour import get_bed  # noqa: E402
from pymgran.model.scene import Drop, ReferenceNumerics  # noqa: E402
from pymgran.run.simulate import simulate  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--width", type=float, default=0.1)
    ap.add_argument("--depth", type=float, default=0.08)
    args = ap.parse_args(argv)
    print("scene | seed | adaptive | y_F cm | steps | integrator steps | dt range us | CPU s | dy_F cm")
    for kind, n in (("jet", 1), ("rigid", 5)):
        for seed in args.seeds:
            base = small_scene(kind, n=n, seed=seed, width=args.width, depth=args.depth)
            base = base.replace(engine="reference", drop=Drop(h0_m=0.15))
            bed = get_bed(base)
            y = {}
            for adaptive in (False, True):
                sc = base.replace(reference=ReferenceNumerics(adaptive_dt=adaptive))
                cpu = time.process_time()
                r = simulate(sc, None, bed=bed, progress=False)
                cpu = time.process_time() - cpu
                y[adaptive] = r["final_depth_m"]
                lo, hi = r["dt_range_s"]
                d = f"{100 * (y[True] - y[False]):+.3f}" if adaptive else ""
                print(
                    f"{kind} {n} | {seed} | {adaptive} | {100 * y[adaptive]:.3f} | {r['steps']} | "
                    f"{r['integrator_steps']} | {1e6 * lo:.3f}-{1e6 * hi:.3f} | {cpu:.1f} | {d}  "
                    f"({r['stop_reason']} at {r['stop_time_s']:.3f} s)",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

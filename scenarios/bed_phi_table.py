"""Measure the bulk area fraction phi that deposition with each friction gives, poured
plain or with the glass acting (bed.pour_glass), and write its rows of
pymgran/model/data/bed_phi.json (read by bed.friction_for_phi for --phi; the other pour's
rows are kept).

    python scenarios/bed_phi_table.py [--pour-glass] [--seeds 3] [--width 0.15] [--depth 0.10]

Prints one line per (friction, seed) and the table; about 1-4 minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import json
import time
from datetime import date
from pathlib import Path

import numpy as np

from pymgran.engines.pour import generate_bed, pour_glass_scene
from pymgran.model.scene import Bed, Cell, Scene
from pymgran.study.executor import map_tasks

FRICTIONS = {
    False: [0.0, 0.1, 0.25, 0.5, 1.0, 2.0],
    True: [0.5, 0.75, 1.0, 1.5, 2.0],
}  # by pour_glass (above 2 it saturates)
OUT = Path(__file__).resolve().parents[1] / "pymgran" / "model" / "data" / "bed_phi.json"


def one(args):
    mu, seed, width, depth, glass = args
    bed = Bed(depth_m=depth, seed=seed, deposition_friction=mu, pour_glass=glass)
    scene = Scene(cell=Cell(width_m=width), bed=bed)
    t = time.perf_counter()
    bed = generate_bed(scene)
    return mu, seed, bed.phi, len(bed), time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--width", type=float, default=0.15)
    ap.add_argument("--depth", type=float, default=0.10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pour-glass", action="store_true", help="pour with the glass acting (bed.pour_glass)")
    a = ap.parse_args()
    glass = a.pour_glass
    jobs = [(mu, s, a.width, a.depth, glass) for mu in FRICTIONS[glass] for s in range(a.seeds)]

    def report(_, res):
        mu, seed, phi, n, wall = res
        print(f"friction {mu:5.2f} seed {seed}: phi {phi:.4f} ({n} grains, {wall:.1f} s)", flush=True)

    rows = {}
    for mu, seed, phi, n, wall in map_tasks(one, jobs, workers=a.workers, each=report):  # in job order
        rows.setdefault(mu, []).append(phi)
    old = json.loads(OUT.read_text()) if OUT.exists() else {"rows": []}
    kept = [r for r in old["rows"] if r.get("pour_glass", False) != glass]
    # a glass pour's rows name the glass constant it poured with (pymunk's calibrated one)
    poured_with = {"pour_glass_friction": pour_glass_scene(Scene()).materials.eps.glass_friction} if glass else {}
    new = [
        {
            "pour_glass": glass,
            "deposition_friction": mu,
            "phi_mean": float(np.mean(v)),
            "phi_std": float(np.std(v)),
            **poured_with,
        }
        for mu, v in sorted(rows.items())
    ]
    for r in kept:
        r.setdefault("pour_glass", False)
    table = {
        "comment": "bulk phi of beds poured with each deposition friction, plain or with the glass "
        "acting (pour_glass) (scenarios/bed_phi_table.py)",
        "measured": {**old.get("measured", {}), ("glass" if glass else "plain"): date.today().isoformat()},
        "width_m": a.width,
        "depth_m": a.depth,
        "seeds": a.seeds,
        "rows": sorted(kept + new, key=lambda r: (r["pour_glass"], r["deposition_friction"])),
    }
    OUT.write_text(json.dumps(table, indent=2) + "\n")
    for r in new:
        print(f"{r['deposition_friction']:5.2f}  phi = {r['phi_mean']:.4f} +- {r['phi_std']:.4f}")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()

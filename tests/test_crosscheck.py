"""Cross-check: the reference engine against the pymunk engine on identical beds.

Four scenes (a single steel bead = jet 1 x 1, a 5 x 1 jet, a rigid and a
flexible rod of N = 5) from H0 = 0.15 m onto the same small beds (cell 8 cm
wide, bed 8 cm deep, ~290 grains: 2 cm deeper than tests/conftest.py's
small_scene, so that a single bead, which goes ~5 cm deep, does not stop on
the floor; each glass law on its own pour: the glass pour under janssen, the
plain one under none), five bed seeds each. The reference runs with its optional Coulomb
friction on (reference.friction): the pymunk engine has friction (pair
coefficients EPS 0.5, steel 0.3, walls 0.5, geometric mean for mixed pairs)
and its beds were settled with friction, so a frictionless reference bed would
flow under the intruder. Restitution: the reference's dashpots are mapped from
pymunk's pair elasticities at 1 m/s (material_map.py).

Tolerance: the mean over the five seeds of the final depth of the intruder's
centre of mass, per scene, TOL_MEAN_M = 0.75 cm: a systematic difference
(material mapping, friction, restitution, solver, wall damping) shows here, as
it did when pymunk's wall damping sat outside the contact solver (1.1-2.4 cm).
Single seeds are not compared: the paths are chaotic (a rod's tilt side and a
jet's scattering hang on single grain contacts), and on the format-5 beds the
per-seed differences scatter by ~1.1 cm, up to 2.6 cm. Measured numbers:
docs/crosscheck.md.

Run ``python tests/test_crosscheck.py [none|janssen]`` for the table of measured differences;
``--help`` lists the variants the measurements of docs/glass_friction.md used (bed depth,
EPS stiffness, pymunk's step, one engine only).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
from conftest import small_scene  # noqa: E402

SEEDS = (0, 1, 2, 3, 4)
SCENES = {
    "bead (jet 1x1)": dict(kind="jet", n=1),
    "jet 5x1": dict(kind="jet", n=5),
    "rigid N=5": dict(kind="rigid", n=5),
    "flexible N=5": dict(kind="flexible", n=5),
}
DEPTH_M = 0.08
H0_M = 0.15
TOL_MEAN_M = 0.0075
#: t_max of these runs (with the calibrated beta the intruders come to rest within ~0.2-1.2 s)
T_MAX_S = 2.0
#: the reference's default: 20 steps per Hertz contact of the stiffest pair (why not 10:
#: docs/performance.md)
STEPS_PER_CONTACT = 20


#: pymunk at a converged setting: the cross-check compares the two physics at convergence
#: (the measurements that chose it: docs/performance.md; what the default costs in
#: accuracy is the benchmark's business, scenarios/bench_time_vs_error.py)
PYMUNK_DT_S = 1e-4
PYMUNK_ITERATIONS = 60


#: glass laws cross-checked, each engine with its own calibrated constants (calibration.json):
#: the viscous glass, and the default janssen glass, whose engines were calibrated apart to the
#: single bead's 5 cm on the default bed (docs/glass_friction.md); uncalibrated, the reference's
#: bead went 1.29 +- 0.24 cm deeper on these beds under janssen (docs/crosscheck.md)
GLASS_LAWS = ("none", "janssen")


def scene_for(label, seed, engine, glass="none", depth=DEPTH_M, eps_youngs_factor=1.0, pymunk_dt=PYMUNK_DT_S):
    """The cross-check scene; depth (m), EPS Young's modulus x eps_youngs_factor (the
    reference's contact stiffness; pymunk's contacts are rigid) and pymunk's dt (s) are
    the measurement variants of docs/glass_friction.md (the asserted test uses the defaults)."""
    import dataclasses

    from pymgran.model.scene import Glass, PymunkNumerics, ReferenceNumerics, RunControl

    # each law's own pour (the default model's: the glass pour under janssen, the plain one under none)
    sc = small_scene(seed=seed, depth=depth, h0=H0_M, pour_glass=glass != "none", **SCENES[label])
    if eps_youngs_factor != 1.0:
        m = sc.materials
        sc = sc.replace(
            materials=dataclasses.replace(
                m, eps=dataclasses.replace(m.eps, youngs_pa=m.eps.youngs_pa * eps_youngs_factor)
            )
        )
    # the rest these tolerances were measured with (the default before the janssen glass, 0.5 mm over 0.1 s): under
    # 1e-4 m/s over 0.5 s (a former default window) the jet 5x1 on seed 3 still creeps at t_max (both engines' beds creep)
    # each glass law and engine with its own calibrated constants (data/calibration.json)
    return sc.replace(
        engine=engine,
        run=RunControl(t_max_s=T_MAX_S, rest_window_s=0.1, rest_displacement_m=5e-4),
        glass=Glass(law=glass),
        pymunk=PymunkNumerics(dt_s=pymunk_dt, iterations=PYMUNK_ITERATIONS),
        reference=ReferenceNumerics(friction=True, steps_per_contact=STEPS_PER_CONTACT),
    ).with_glass_calibration(sc.glass.law, sc.engine)


def run_one(args):
    label, seed, engine, glass, *variant = args
    from pymgran.engines.pour import get_bed
    from pymgran.run.simulate import simulate

    sc = scene_for(label, seed, engine, glass, **dict(variant))
    t = time.perf_counter()
    res = simulate(sc, None, bed=get_bed(sc), progress=False)
    return dict(
        label=label,
        seed=seed,
        engine=engine,
        depth=res["final_depth_m"],
        depth_max=res["final_depth_max_m"],
        tilt=res["final_tilt_deg"],
        reason=res["stop_reason"],
        stop=res["stop_time_s"],
        wall=time.perf_counter() - t,
        steps=res["steps"],
        dt=res["dt_s"],
    )


def run_matrix(workers=2, glass="none", scenes=tuple(SCENES), seeds=SEEDS, engines=("reference", "pymunk"), **variant):
    from pymgran.engines.pour import get_bed

    for seed in seeds:  # settle the beds once, before the workers share the cache
        get_bed(scene_for("bead (jet 1x1)", seed, "pymunk", glass, depth=variant.get("depth", DEPTH_M)))
    from pymgran.study.executor import map_tasks

    jobs = [(label, seed, eng, glass, *variant.items()) for label in scenes for seed in seeds for eng in engines]
    rows = map_tasks(run_one, jobs, workers=workers)
    table = {}
    for r in rows:
        table.setdefault((r["label"], r["seed"]), {})[r["engine"]] = r
    return table


@pytest.fixture(scope="module", params=GLASS_LAWS)
def matrix(request):
    return run_matrix(glass=request.param)


@pytest.mark.slow
def test_final_depths_agree(matrix):
    lines, failures = [], []
    for label in SCENES:
        diffs = []
        for seed in SEEDS:
            ref, pm = matrix[(label, seed)]["reference"], matrix[(label, seed)]["pymunk"]
            diff = ref["depth"] - pm["depth"]
            diffs.append(diff)
            lines.append(
                f"{label:15s} seed {seed}: reference {ref['depth'] * 100:5.2f} cm, "
                f"pymunk {pm['depth'] * 100:5.2f} cm, diff {diff * 100:+5.2f} cm"
            )
            assert ref["reason"] == "rest" and pm["reason"] == "rest", (label, seed)
        if abs(np.mean(diffs)) > TOL_MEAN_M:
            failures.append(f"{label}: mean difference {np.mean(diffs) * 100:+.2f} cm")
    print("\n".join(lines))
    assert not failures, "\n".join(failures)


def _print_table(table, engines):
    diffs = {}
    for (label, seed), r in table.items():
        line = " | ".join(
            f"{e} {r[e]['depth'] * 100:5.2f} cm (max {r[e]['depth_max'] * 100:5.2f}, tilt {r[e]['tilt']}, "
            f"stop {r[e]['stop']:.3f} s, {r[e]['wall']:.1f} s wall, "
            f"dt {'varied' if r[e]['dt'] is None else format(r[e]['dt'], '.3g')})"
            for e in engines
        )
        if len(engines) == 2:
            d = r[engines[0]]["depth"] - r[engines[1]]["depth"]
            diffs.setdefault(label, []).append(d)
            line += f" | diff {d * 100:+.2f} cm"
        print(f"{label:15s} seed {seed}: {line}")
    for label, d in diffs.items():
        print(
            f"{label:15s} mean {engines[0]} - {engines[1]}: {np.mean(d) * 100:+.2f} +- "
            f"{np.std(d, ddof=1) / np.sqrt(len(d)) * 100:.2f} cm over {len(d)} seeds"
        )


if __name__ == "__main__":
    import argparse

    os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")
    ap = argparse.ArgumentParser(description="The engine cross-check's table (docs/crosscheck.md).")
    from pymgran.model.glass import GLASS_LAWS as LAWS

    ap.add_argument("glass", nargs="?", default="none", choices=list(LAWS))
    ap.add_argument("--scenes", default=",".join(SCENES), help=f"comma-separated, of: {', '.join(SCENES)}")
    ap.add_argument("--seeds", type=int, default=len(SEEDS), help="bed seeds 0..n-1")
    ap.add_argument("--engines", default="reference,pymunk")
    ap.add_argument("--depth", type=float, default=DEPTH_M, help="bed depth, m")
    ap.add_argument("--eps-youngs-factor", type=float, default=1.0, help="EPS Young's modulus x this")
    ap.add_argument("--pymunk-dt", type=float, default=PYMUNK_DT_S, help="pymunk's step, s")
    a = ap.parse_args()
    engines = tuple(a.engines.split(","))
    t0 = time.perf_counter()
    table = run_matrix(
        glass=a.glass,
        scenes=a.scenes.split(","),
        seeds=tuple(range(a.seeds)),
        engines=engines,
        depth=a.depth,
        eps_youngs_factor=a.eps_youngs_factor,
        pymunk_dt=a.pymunk_dt,
    )
    _print_table(table, engines)
    print(f"total {time.perf_counter() - t0:.1f} s")

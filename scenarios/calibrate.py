"""Calibrate the glass-wall friction beta to the study's one calibration point, for one glass law.

A single steel bead dropped from H0 = 0.15 m stops at y_F ~ 5.0 cm (the study).
One beta (kg/s) is used for every 4.7 mm sphere, EPS, steel and magnet alike:
the drag of the glass and the air film on a sphere in the 5 mm gap depends on
the sphere's size and the gap, not on its density. Everything else (EPS
restitution 0.5, friction 0.5, the Hertz constants) stays at its physical value.
pymunk runs at a converged setting (dt 1e-4 s, 60 iterations; --dt, --iterations);
the reference engine with its Coulomb friction on, as in the cross-check.

    python scenarios/calibrate.py [--glass janssen] [--engine pymunk] [--seeds 5]
                                  [--betas 1e-4,3e-4,1e-3,3e-3] [--write] [--workers 2]
    python scenarios/calibrate.py --mu-glass 0.3,0.4,0.5 --seeds 8     # at the betas calibrated

--mu-glass scans the spheres' glass friction coefficient (Material.glass_friction, every
material alike) instead of beta, at the calibrated betas: the constant where beta cannot reach
5 cm (under the janssen glass a bead at beta ~ 0 may still stop short of it). --write stores
the fitted constant as the engine's own (calibration.json: the law's ``engines`` entry).

For each beta it runs the bead on every seed (a new bed per seed), prints the mean
and standard deviation of y_F, interpolates the beta at which the mean crosses
5.0 cm (linear in log beta between the bracketing values), checks it on the same
seeds, and with --write stores it in pymgran/model/data/calibration.json with its
provenance (date, engine, seeds, per-seed depths, residual) as that engine's own constant
under the glass law (glass_laws[law].engines[engine]: each engine is calibrated on its own). If 5.0 cm is not bracketed it says so and names
the closest beta; that beta is accepted (status "closest, not bracketed") only
when its mean is within the tolerance of 5.0 cm, else it exits with code 1
without writing. (Under the Janssen glass the bead stops near 5 cm with beta ~ 0:
more beta only makes it shallower.)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from datetime import date

import numpy as np

TARGET_M = 0.050
TOLERANCE_M = 0.003


#: pymunk numerics of the calibration: converged, not the fast default (the
#: cross-check, tests/test_crosscheck.py, shows the default under-resolves the
#: heavy-on-light impact); a material constant is fitted to converged physics
CALIBRATION_DT_S = 1e-4
CALIBRATION_ITERATIONS = 60


def bead_scene(
    engine: str,
    beta: float | None,
    seed: int,
    dt=CALIBRATION_DT_S,
    iterations=CALIBRATION_ITERATIONS,
    glass=None,
    mu_glass: float | None = None,
):
    """The calibration bead's scene; beta None keeps the calibrated betas, mu_glass None the
    materials' glass friction."""
    from pymgran.model.scene import Bed, Drop, Glass, Intruder, PymunkNumerics, ReferenceNumerics, Scene

    base = Scene(
        engine=engine,
        intruder=Intruder(kind="jet", rows=1, columns=1),
        drop=Drop(h0_m=0.15),
        bed=Bed(seed=seed),
        pymunk=PymunkNumerics(dt_s=dt, iterations=iterations),
        reference=ReferenceNumerics(friction=True),
        glass=Glass(law=glass or Glass.law),
    )
    m = base.materials
    change = {} if beta is None else {"wall_damping_kg_s": beta}
    if mu_glass is not None:
        change["glass_friction"] = mu_glass
    mats = dataclasses.replace(
        m, **{k: dataclasses.replace(getattr(m, k), **change) for k in ("eps", "steel", "magnet")}
    )
    return base.replace(materials=mats)


def run_one(args):
    """One bead run; value is beta (kg/s), or the glass friction coefficient if mu."""
    engine, value, seed, dt, iterations, glass, mu = args
    from pymgran.run.simulate import simulate

    scene = bead_scene(engine, None if mu else value, seed, dt, iterations, glass, value if mu else None)
    res = simulate(scene, None, progress=False)
    return value, seed, res["final_depth_m"], res["stop_time_s"], res["wall_time_s"], res["at_rest"]


def depths(engine, betas, seeds, workers, dt=CALIBRATION_DT_S, iterations=CALIBRATION_ITERATIONS, glass=None, mu=False):
    """{value: {seed: y_F}} for each beta (kg/s), or each glass friction coefficient if mu."""
    from pymgran.study.executor import map_tasks

    def report(_, res):
        beta, seed, yf, stop, wall, at_rest = res
        flag = "" if at_rest else "  (not at rest at t_max)"
        print(
            f"{'mu_glass' if mu else 'beta'} {beta:.3g}{'' if mu else ' kg/s'} seed {seed}: y_F = {yf * 100:.2f} cm, stop {stop * 1000:.0f} ms, "
            f"{wall:.1f} s wall{flag}",
            flush=True,
        )

    jobs = [(engine, b, s, dt, iterations, glass, mu) for b in betas for s in seeds]
    table = {b: {} for b in betas}
    for beta, seed, yf, *_ in map_tasks(run_one, jobs, workers=workers, each=report):  # in job order
        table[beta][seed] = yf
    return table


def crossing(betas, means, target):
    """beta where the mean depth crosses target, linear in log beta; None if not bracketed."""
    for (b0, m0), (b1, m1) in zip(zip(betas, means), zip(betas[1:], means[1:])):
        if (m0 - target) * (m1 - target) <= 0 and m0 != m1:
            f = (target - m0) / (m1 - m0)
            return math.exp(math.log(b0) + f * (math.log(b1) - math.log(b0)))
    return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    from pymgran.model.scene import GLASS_LAWS, Glass

    ap.add_argument("--glass", default=Glass.law, choices=GLASS_LAWS, help="the glass law calibrated")
    ap.add_argument("--engine", default="pymunk", choices=["pymunk", "reference"])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--betas", default="1e-4,3e-4,1e-3,3e-3")
    ap.add_argument("--mu-glass", default=None, help="scan these glass friction coefficients instead of beta")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dt", type=float, default=CALIBRATION_DT_S, help="pymunk time step, s")
    ap.add_argument("--iterations", type=int, default=CALIBRATION_ITERATIONS, help="pymunk solver iterations")
    ap.add_argument(
        "--write", action="store_true", help="store the fitted constant in pymgran/model/data/calibration.json"
    )
    a = ap.parse_args(argv)
    seeds = list(range(a.seeds))
    t0 = time.perf_counter()
    mu = a.mu_glass is not None
    name, field, unit = ("mu_glass", "glass_friction", "") if mu else ("beta", "wall_damping_kg_s", " kg/s")
    values = sorted(float(b) for b in (a.mu_glass if mu else a.betas).split(","))
    table = depths(a.engine, values, seeds, a.workers, a.dt, a.iterations, a.glass, mu=mu)
    means = [float(np.mean(list(table[b].values()))) for b in values]
    sems = [
        float(np.std(list(table[b].values()), ddof=1) / math.sqrt(len(seeds))) if len(seeds) > 1 else math.nan
        for b in values
    ]
    for b, m, e in zip(values, means, sems):
        print(f"{name} {b:.3g}: mean y_F = {m * 100:.2f} +- {e * 100:.2f} cm (sem)")
    value = crossing(values, means, TARGET_M)
    status = "calibrated: bracketed, interpolated and checked"
    if value is None:
        k = int(np.argmin([abs(m - TARGET_M) for m in means]))
        print(
            f"calibration point not bracketed with {a.engine}, glass {a.glass}: the mean y_F spans "
            f"{min(means) * 100:.2f}-{max(means) * 100:.2f} cm over {name} {values[0]:g}-{values[-1]:g}{unit}; "
            f"closest {name} {values[k]:g} gives {means[k] * 100:.2f} cm (target 5.0 +- 0.3 cm)"
        )
        if abs(means[k] - TARGET_M) > TOLERANCE_M:
            return 1
        value, check, status = values[k], table[values[k]], "closest, not bracketed"
    else:
        value = float(f"{value:.3g}")
        check = depths(a.engine, [value], seeds, a.workers, a.dt, a.iterations, a.glass, mu=mu)[value]
    mean = float(np.mean(list(check.values())))
    residual = mean - TARGET_M
    print(
        f"fitted {name} = {value:.4g}{unit}: mean y_F = {mean * 100:.2f} cm over seeds {seeds} "
        f"(residual {residual * 100:+.2f} cm) in {time.perf_counter() - t0:.0f} s"
    )
    if abs(residual) > TOLERANCE_M:
        print("residual outside +-0.3 cm: not written")
        return 1
    if a.write:
        write(a, argv, field, value, status, seeds, check, values, means, sems)
    return 0


def write(a, argv, field, value, status, seeds, check, values, means, sems) -> None:
    """Store the engine's own constant under its glass law (calibration.json: glass_laws[law]
    .engines[engine], over the law's shared materials), with its provenance."""
    from pymgran.model.materials import calibration_path

    path = calibration_path()
    data = json.loads(path.read_text())
    law = data["glass_laws"].setdefault(a.glass, {"materials": {}})
    entry = law.setdefault("engines", {}).setdefault(a.engine, {})
    mats = entry.setdefault("materials", {})
    for k in ("eps", "steel", "magnet"):
        mats.setdefault(k, {})[field] = float(f"{value:.4g}")
    sem = float(np.std(list(check.values()), ddof=1) / math.sqrt(len(check))) if len(check) > 1 else None
    entry["provenance"] = {
        "status": status,
        "date": date.today().isoformat(),
        "engine": a.engine,
        "constant": field,
        "seeds": seeds,
        "numerics": (
            {"pymunk_dt_s": a.dt, "pymunk_iterations": a.iterations}
            if a.engine == "pymunk"
            else {"reference": "default (adaptive) dt, Coulomb friction on"}
        ),
        "bed": bed_description(a),
        "target_m": TARGET_M,
        "mean_final_depth_m": mean_of(check),
        "residual_m": mean_of(check) - TARGET_M,
        "sem_final_depth_m": sem,
        "per_seed_final_depth_m": {str(s): v for s, v in check.items()},
        "scan": {f"{b:g}": {"mean_final_depth_m": m, "sem_m": e} for b, m, e in zip(values, means, sems)},
        "command": "python scenarios/calibrate.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    path.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {path}")


def bed_description(a) -> str:
    """The calibration's beds in words: size, pour and, for a glass pour, the glass constants
    it was poured with (pymunk's calibrated ones at the time: engines/pour.py, pour_glass_scene)."""
    from pymgran.engines.pour import pour_glass_scene

    scene = bead_scene(a.engine, None, 0, glass=a.glass)
    text = f"the default bed ({scene.cell.width_m:g} x {scene.bed.depth_m:g} m"
    if scene.bed.pour_glass:
        eps = pour_glass_scene(scene).materials.eps
        text += (
            f", glass pour at EPS glass_friction {eps.glass_friction:g}, wall_damping_kg_s {eps.wall_damping_kg_s:g}"
        )
    return text + "), one per seed"


def mean_of(check: dict) -> float:
    return float(np.mean(list(check.values())))


if __name__ == "__main__":
    raise SystemExit(main())

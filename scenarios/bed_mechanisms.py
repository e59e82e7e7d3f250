"""The bulk area fraction phi of beds poured under each mechanism that can leave a loose
monolayer, and whether each bed stays at rest under the run's own model.

    python scenarios/bed_mechanisms.py [--seeds 3] [--width 0.15] [--depth 0.10] [--workers 2]
    python scenarios/bed_mechanisms.py --built     # the beds pymgran makes, under both engines

Each bed is poured like bed/bed.py's (engines/pour.py: a jittered lattice, random velocities,
a mild global drag, 5e-4 s, 20 iterations, at rest below 0.5 mm/s over 0.25 s) with, during
the pour only:
  mu      the grains' Coulomb friction (the EPS value is 0.5),
  janssen glass friction F_max = c x contact load (the run's janssen law has
          c = mu_glass tilt_sine = 0.5 x 0.3 / 4.7 = 0.032), with the viscous glass,
  weight  glass friction F_max = e m g whatever the load (glass law "constant"),
  roll    rolling resistance, a torque limit mu_r r x contact load against each grain's spin
          (a SimpleMotor to the static body: not in the run's model).
Then the settled bed runs 0.3 s under the default scene's own model (PymunkEngine: EPS friction
0.5, janssen glass, the calibrated beta, 1e-4 s, 60 iterations; the intruder 1 m above the bed,
out of reach): phi after, and the largest grain displacement. A mechanism the run does not carry
leaves a bed that is not at rest under it. --built: the beds pymgran itself pours (bed.pour_glass,
bed.target_phi: engines/pour.py), each as the engine starts from it (the reference engine's
relaxed and settled under its own Hertz contacts), then 0.3 s under that engine's run model; the
move is counted from the pymunk-poured bed. Prints one line per bed and a table (mean +- sd).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

os.environ.setdefault("PYMGRAN_NO_PROGRESS", "1")

import numpy as np  # noqa: E402

#: (label, pour mechanism): mu, janssen c, weight e, roll mu_r
MECHANISMS = [
    ("plain pour (bed.py's)", dict()),
    ("janssen glass, the run's c = 0.032", dict(janssen=0.5 * 0.3 / 4.7)),
    ("janssen glass, c = 0.3", dict(janssen=0.3)),
    ("janssen glass, c = 1", dict(janssen=1.0)),
    ("glass weight, e = 0.5", dict(weight=0.5)),
    ("glass weight, e = 0.9", dict(weight=0.9)),
    ("rolling, mu_r = 0.1", dict(roll=0.1)),
    ("rolling, mu_r = 0.5", dict(roll=0.5)),
    ("rolling, mu_r = 2", dict(roll=2.0)),
    ("mu 2", dict(mu=2.0)),
    ("mu 2 + janssen 0.032", dict(mu=2.0, janssen=0.5 * 0.3 / 4.7)),
    ("mu 2 + rolling 0.5", dict(mu=2.0, roll=0.5)),
    ("mu 2 + rolling 2", dict(mu=2.0, roll=2.0)),
    ("janssen 0.032 + rolling 0.1", dict(janssen=0.5 * 0.3 / 4.7, roll=0.1)),
]

#: (label, (bed.pour_glass, bed.target_phi, engine)): the beds pymgran makes, --built
BUILT = [
    ("plain, default friction, pymunk", (False, None, "pymunk")),
    ("plain, default friction, reference", (False, None, "reference")),
    ("pour_glass, default friction, pymunk", (True, None, "pymunk")),
    ("pour_glass, default friction, reference", (True, None, "reference")),
    ("pour_glass, phi 0.785, pymunk", (True, 0.785, "pymunk")),
    ("pour_glass, phi 0.785, reference", (True, 0.785, "reference")),
]


def pour(scene, seed: int, mu=0.5, janssen=0.0, weight=0.0, roll=0.0):
    """A bed poured with the given mechanisms (see the module docstring); (pos, radius, mass)."""
    import pymunk
    import pymunk.batch as pb

    from pymgran.bed.bed import SETTLE_DT_S, SETTLE_ITERATIONS, SETTLE_REST_SPEED_M_S, SETTLE_REST_WINDOW_S
    from pymgran.engines.chipmunk import BodyBatch, add_discs, add_walls, make_space, use_spatial_hash
    from pymgran.engines.pour import _initial_column

    eps, g = scene.materials.eps, scene.drop.gravity_m_s2
    rng = np.random.default_rng(seed)
    width, depth = scene.cell.width_m, scene.bed.depth_m
    n = int(math.ceil(width * (depth + 3 * eps.diameter_m) * 0.80 / (math.pi * eps.radius_m**2)))
    pos, radius, mass = _initial_column(scene, rng, n)
    space = make_space(dataclasses.replace(scene.pymunk, iterations=SETTLE_ITERATIONS), g)
    space.damping = 0.5  # as the pour
    add_walls(space, scene.cell, eps.diameter_m)
    bodies = add_discs(space, pos, radius, mass, mu, 0.0)
    use_spatial_hash(space, 2.4 * float(radius.max()))
    for b, v in zip(bodies, rng.normal(0.0, 0.05, (n, 2))):
        b.velocity = (float(v[0]), float(v[1]))
    sb, pivots, motors = space.static_body, [], []
    for b in bodies:
        if janssen > 0 or weight > 0:
            pivots.append(pymunk.PivotJoint(sb, b, tuple(b.position), (0.0, 0.0)))
        if roll > 0:
            motors.append(pymunk.SimpleMotor(sb, b, 0.0))
    for j in pivots + motors:
        j.max_bias, j.max_force = 0.0, 0.0
        space.add(j)
    beta = eps.wall_damping_kg_s * mass / eps.mass_kg if janssen > 0 else None  # the viscous glass with it
    batch, dt = BodyBatch(space, bodies), SETTLE_DT_S
    check, lag = 50, int(round(SETTLE_REST_WINDOW_S / (50 * SETTLE_DT_S)))
    ring = [batch.get(pb.BodyFields.POSITION).copy()]
    for k in range(int(6.0 / dt)):
        if pivots or motors:
            load = batch.contacts(True)[1] / dt
            for i, j in enumerate(pivots):
                j.max_force = weight * mass[i] * g + janssen * load[i]
            for i, m in enumerate(motors):
                m.max_force = roll * radius[i] * load[i]
        if beta is not None:
            for i, b in enumerate(bodies):
                b.force = (-beta[i] * b.velocity.x, -beta[i] * b.velocity.y)
        space.step(dt)
        if (k + 1) % check == 0:
            ring.append(batch.get(pb.BodyFields.POSITION).copy())
            if len(ring) > lag:
                old = ring.pop(0)
                speed = float(np.max(np.hypot(*(ring[-1] - old).T))) / (lag * check * dt)
                if (k + 1) * dt >= 0.2 and speed < SETTLE_REST_SPEED_M_S:
                    break
    p = ring[-1]
    keep = p[:, 1] <= depth - radius
    return p[keep], radius[keep], mass[keep]


def under_the_run(scene, pos, radius, mass, seconds=0.3, bed=None, origin=None):
    """(phi, largest displacement m from origin, default the start) of the bed after `seconds`
    under the scene's model (its engine); bed: the BedState the engine starts from (default:
    one made of pos, radius, mass)."""
    from pymgran.bed.bed import BedState, bulk_phi, free_surface
    from pymgran.engines import make_engine
    from pymgran.physics.intruder import layout_intruder

    width = scene.cell.width_m
    if bed is None:
        surface = free_surface(pos, radius, width)
        phi = bulk_phi(pos, radius, width, surface)
        bed = BedState(pos, radius, mass, surface, phi, (0.0, width, 0.0), 0, "", 0.0)
    lay = layout_intruder(scene, bed)
    lay = dataclasses.replace(lay, pos=lay.pos + np.array([0.0, 1.0]), velocity=np.zeros(2))  # out of reach
    eng = make_engine(scene, bed, lay)
    eng.step(int(round(seconds / eng.dt)))
    after = eng.state(bed=True).bed_pos
    s2 = free_surface(after, bed.radius, width)
    origin = bed.pos if origin is None else origin
    return bulk_phi(after, bed.radius, width, s2), float(np.max(np.hypot(*(after - origin).T)))


def built(job):
    """A bed made by pymgran's own pour (bed.pour_glass, bed.target_phi) as the engine starts from
    it (get_bed: the reference engine's relaxed and settled under its own contacts), then 0.3 s
    under that engine's run model: (label, seed, phi poured, phi after, largest move from the
    poured bed m, CPU s)."""
    label, (glass, target, engine), seed, width, depth = job
    from pymgran.api import scene as make_scene
    from pymgran.engines.pour import _settled_bed, get_bed

    bed = {"depth_m": depth, "seed": seed, "pour_glass": glass, "target_phi": target}
    scene = make_scene(cell={"width_m": width, "height_m": depth + 1.2}, bed=bed, engine=engine)
    t = time.process_time()
    poured = _settled_bed(scene, use_cache=True)
    phi_run, move = under_the_run(scene, None, None, None, bed=get_bed(scene), origin=poured.pos)
    return label, seed, poured.phi, phi_run, move, time.process_time() - t


def one(job):
    label, mech, seed, width, depth = job
    from pymgran.api import scene as make_scene
    from pymgran.bed.bed import bulk_phi, free_surface

    scene = make_scene(cell={"width_m": width, "height_m": depth + 1.2}, bed={"depth_m": depth, "seed": seed})
    t = time.process_time()
    pos, radius, mass = pour(scene, seed, **mech)
    phi = bulk_phi(pos, radius, scene.cell.width_m, free_surface(pos, radius, scene.cell.width_m))
    phi_run, move = under_the_run(scene, pos, radius, mass)
    return label, seed, phi, phi_run, move, time.process_time() - t


def main(argv=None) -> int:
    from pymgran.study.executor import map_tasks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--width", type=float, default=0.15)
    ap.add_argument("--depth", type=float, default=0.10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--only", default=None, help="comma-separated row numbers of the list (default: all)")
    ap.add_argument(
        "--built",
        action="store_true",
        help="the beds pymgran itself makes (BUILT: bed.pour_glass, --phi), both engines",
    )
    a = ap.parse_args(argv)
    table = BUILT if a.built else MECHANISMS
    rows = table if a.only is None else [table[int(k)] for k in a.only.split(",")]
    jobs = [(label, mech, s, a.width, a.depth) for label, mech in rows for s in range(a.seeds)]

    def report(_, r):
        print(
            f"{r[0]:32s} seed {r[1]}: phi {r[2]:.4f}, under the run {r[3]:.4f}, moved {1e3 * r[4]:.2f} mm, "
            f"{r[5]:.1f} s CPU",
            flush=True,
        )

    out: dict = {}
    for label, _, phi, phi_run, move, _ in map_tasks(built if a.built else one, jobs, workers=a.workers, each=report):
        out.setdefault(label, []).append((phi, phi_run, move))
    print(f"\n{a.width:g} x {a.depth:g} m beds, {a.seeds} seeds; 0.3 s under the run's model\n")
    print("| pour mechanism | phi poured | phi after 0.3 s under the run | largest grain move (mm) |")
    print("|---|---|---|---|")
    for label, v in out.items():
        v = np.array(v)
        print(
            f"| {label} | {v[:, 0].mean():.3f} +- {v[:, 0].std(ddof=1) if len(v) > 1 else 0:.3f} | "
            f"{v[:, 1].mean():.3f} | {1e3 * v[:, 2].min():.1f}-{1e3 * v[:, 2].max():.1f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

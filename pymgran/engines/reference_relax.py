"""A pymunk-settled bed brought to rest under the reference engine's own dynamics, cached.

A pymunk bed overlaps by up to ~1 % of a diameter (Chipmunk's slop and bias), tens of
times the Hertz overlap of a grain's weight, so it would pop. Two steps:
1. relax_bed: gravity, a drag -m k v and no rotation until every grain but a few is in
   force equilibrium (99th percentile of |F + m g| / (m g) below RELAX_TOL, checked every
   RELAX_CHUNK_S, at most RELAX_MAX_S). k = RELAX_RATE_M_S / H (H the bed's height): the
   slowest mode, the column's compression, has omega ~ pi c / (2 H); this rate relaxed
   the 0.25 and 0.5 m beds fastest of those tried (docs/model.md). Grains move by about
   the overlaps (tens of micrometres).
2. settle_bed: the engine itself (glass law, rotation, tangential springs) until no
   grain is faster than SETTLE_SPEED_M_S; its positions and contact history (the
   tangential springs, without which a frictional bed is not at rest) cached together.
Caches: $PYMGRAN_CACHE/beds/relaxed_*.npz and settled_*.npz, keyed by the bed and every
constant used."""

from __future__ import annotations

import dataclasses
import hashlib
import os
from collections import namedtuple

import numpy as np

from ..physics.contact import stiffness
from .neighbours import PairTables, build_verlet_list, empty_pair_list
from .reference_kernel import Numerics, Particles, Walls, forces, half_kick_factors, new_tally, no_rod, not_frozen, run

#: drag rate times the bed's height, m/s (k = RELAX_RATE_M_S / H), and its cap, 1/s
RELAX_RATE_M_S = 125.0
RELAX_RATE_MAX = 2000.0
#: equilibrium test: 99th percentile of |F + m g| / (m g)
RELAX_TOL = 1e-3
RELAX_CHUNK_S = 0.01
RELAX_MAX_S = 0.3
#: the relaxation's step: the EPS contact time at this speed / RELAX_STEPS_PER_CONTACT
RELAX_SPEED_M_S = 3.0
RELAX_STEPS_PER_CONTACT = 20
#: bump when the relaxation changes (the cache key holds it)
RELAX_VERSION = 3


def _digest(arrays, parts) -> str:
    """A cache key: the arrays' bytes and the parts' repr."""
    h = hashlib.sha1()
    for a in arrays:
        h.update(np.ascontiguousarray(a, float).tobytes())
    h.update(repr(tuple(parts)).encode())
    return h.hexdigest()[:16]


def _key(pos, radius, mass, pairs, width, g, friction, skin) -> str:
    consts = [getattr(pairs[name], a) for name in ("eps-eps", "eps-wall") for a in ("E_star", "alpha", "mu")]
    return _digest(
        (pos, radius, mass),
        consts
        + [
            width,
            g,
            bool(friction),
            skin,
            RELAX_RATE_M_S,
            RELAX_RATE_MAX,
            RELAX_TOL,
            RELAX_CHUNK_S,
            RELAX_MAX_S,
            RELAX_SPEED_M_S,
            RELAX_STEPS_PER_CONTACT,
            RELAX_VERSION,
        ],
    )


def imbalance(p, mass, g) -> np.ndarray:
    """|F + m g| / (m g) per grain: its net force in units of its weight."""
    return np.hypot(p.force[:, 0], p.force[:, 1] - mass * g) / (mass * g)


def _relax(pos, radius, mass, pairs, width, g, friction, skin) -> tuple[np.ndarray, int]:
    n = len(radius)
    pe, pw = pairs["eps-eps"], pairs["eps-wall"]
    dt = min(pe.contact_time(RELAX_SPEED_M_S), pw.contact_time(RELAX_SPEED_M_S)) / RELAX_STEPS_PER_CONTACT
    x = np.array(pos, float)
    height = float(np.max(x[:, 1] + radius))
    decay, kick = half_kick_factors(np.full(n, min(RELAX_RATE_MAX, RELAX_RATE_M_S / height)), 0.5 * dt)
    p = Particles(
        pos=x,
        vel=np.zeros((n, 2)),
        angle=np.zeros(n),
        omega=np.zeros(n),
        force=np.zeros((n, 2)),
        torque=np.zeros(n),
        inv_mass=1.0 / mass,
        inv_inertia=np.zeros(n),
        radius=radius,
        material=np.zeros(n, np.int64),
        group=np.zeros(n, np.int64),
        moves=np.ones(n, np.bool_),
        decay=decay,
        kick=kick,
        pos_at_build=x.copy(),
        glass_const=np.zeros(n),
        glass_per_load=np.zeros(n),
        load=np.zeros(n),
        **not_frozen(n),
    )
    tables = PairTables(*[np.full((2, 2), getattr(pe, a)) for a in ("E_star", "alpha", "mu")])
    walls = Walls(
        np.array([stiffness(pw.E_star, r) for r in radius]),
        np.full(n, pw.alpha),
        np.full(n, pw.mu),
        np.zeros((n, 3)),
        float(width),
    )
    pl = build_verlet_list(x, radius, p.group, p.material, skin, tables, empty_pair_list())
    rigid, chain = no_rod()
    num = Numerics(dt, g, bool(friction), float(skin))
    forces(p, walls, pl, rigid, chain, bool(friction), 0.0)
    chunk = max(1, int(round(RELAX_CHUNK_S / dt)))
    steps = 0
    while steps * dt < RELAX_MAX_S - 0.5 * dt and np.percentile(imbalance(p, mass, g), 99) > RELAX_TOL:
        pl, _ = run(chunk, p, walls, pl, tables, rigid, chain, num, new_tally(0))
        steps += chunk
    return x, steps


def relax_bed(pos, radius, mass, pairs, width, g, friction, skin, use_cache: bool = True) -> np.ndarray:
    """The bed's positions (n, 2) m at rest under the pairs' eps-eps / eps-wall Hertz
    contacts (material_map.pair_models) in a cell of this width (m), gravity g (m/s^2);
    from the cache when it holds them (a bed already at rest is returned as it is, not cached)."""
    from ..bed.bed import cache_dir

    pos, radius, mass = (np.asarray(a, float) for a in (pos, radius, mass))
    if len(radius) == 0:
        return pos.reshape(0, 2).copy()
    path = cache_dir() / f"relaxed_{_key(pos, radius, mass, pairs, width, g, friction, skin)}.npz"
    if use_cache and path.exists():
        try:
            with np.load(path) as f:
                x = f["pos"]
            if x.shape == pos.shape and np.isfinite(x).all():
                return x
        except (OSError, ValueError, KeyError):
            pass
        path.unlink(missing_ok=True)  # a damaged entry is made again
    x, steps = _relax(pos, radius, mass, pairs, width, g, friction, skin)
    if use_cache and steps:
        _save(path, pos=x)
    return x


def _save(path, **arrays) -> None:
    """Write a cache entry atomically (a crash never leaves half a file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.part.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


# -- the bed settled under the full reference dynamics, with its contact history ------------
#: settling: checked every SETTLE_CHUNK_S, done when no grain is faster than SETTLE_SPEED_M_S
#: (skip.rest_speed_m_s's default), given up after SETTLE_MAX_S (the bed is then returned as it is)
SETTLE_CHUNK_S = 0.005
SETTLE_SPEED_M_S = 1e-5
SETTLE_MAX_S = 0.3
#: the intruder is held this far above the bed while the bed settles (it falls SETTLE_MAX_S)
SETTLE_LIFT_M = 1.0

#: a settled bed's contact history: the Verlet list's rows (start, nbr) with the tangential
#: springs ft (N) of its pairs, and the wall springs wall_ft (n, 3) N
Contacts = namedtuple("Contacts", "start nbr ft wall_ft")


def _scene_key(scene, pos, radius, mass) -> str:
    return _digest(
        (pos, radius, mass),
        (
            scene.materials,
            scene.glass,
            scene.reference,
            scene.cell,
            scene.drop.gravity_m_s2,
            RELAX_VERSION,
            SETTLE_CHUNK_S,
            SETTLE_SPEED_M_S,
            SETTLE_MAX_S,
            SETTLE_LIFT_M,
        ),
    )


def _settled_path(key: str):
    from ..bed.bed import cache_dir

    return cache_dir() / f"settled_{key}.npz"


def settling_scene(scene):
    """The scene the bed settles in: one EPS bead as the intruder (held away: the step is
    the bed's own, the EPS-wall contact's), the default step, fixed."""
    from ..model.scene import Intruder

    return scene.replace(
        intruder=Intruder(kind="jet", rows=1, columns=1, material="eps"),
        reference=dataclasses.replace(scene.reference, dt_s=None, adaptive_dt=False),
    )


def settled_contacts(scene, pos, radius, mass) -> Contacts | None:
    """The contact history of a bed settle_bed made (keyed by its settled positions), or None."""
    path = _settled_path(_scene_key(settling_scene(scene), pos, radius, mass))
    try:
        with np.load(path) as f:
            return Contacts(f["start"], f["nbr"], f["ft"], f["wall_ft"])
    except (OSError, ValueError, KeyError):
        return None


def settle_bed(scene, bed, engine_class, use_cache: bool = True) -> np.ndarray:
    """The bed's positions (n, 2) m at rest under the reference engine's full dynamics (the
    scene's glass law, rotation, tangential springs): relax_bed first, then the engine run
    with a single EPS bead held SETTLE_LIFT_M above (whatever the scene drops: the bed
    is the same for every intruder) until no grain moves faster than
    SETTLE_SPEED_M_S (the glass's static friction stops them exactly). The contact history
    is cached with the positions, so an engine built on them starts at rest
    (settled_contacts). engine_class: the reference engine's class; the engine runs at its
    default step (the bed does not depend on the scene's reference.dt_s or intruder)."""
    from ..model.errors import StabilityError
    from ..physics.intruder import layout_intruder

    pos, radius, mass = (np.asarray(a, float) for a in (bed.pos, bed.radius, bed.mass))
    probe = settling_scene(scene)
    path = _settled_path(_scene_key(probe, pos, radius, mass))
    if use_cache and path.exists():
        try:
            with np.load(path) as f:
                return f["pos"]
        except (OSError, ValueError, KeyError):
            path.unlink(missing_ok=True)
    layout = layout_intruder(probe, bed)
    lifted = dataclasses.replace(
        layout, pos=layout.pos + np.array([0.0, SETTLE_LIFT_M]), velocity=np.zeros((len(layout.pos), 2))
    )
    eng = engine_class(probe, bed, lifted)
    nb, p = eng.bed_count, eng.particles
    chunk = max(1, int(round(SETTLE_CHUNK_S / eng.dt)))
    while True:  # at least one chunk: the bed starts at rest, not in equilibrium
        eng.step(chunk)
        if eng.time >= SETTLE_MAX_S - 0.5 * eng.dt or np.hypot(*p.vel[:nb].T).max() <= SETTLE_SPEED_M_S:
            break
    x = p.pos[:nb].copy()
    if not (np.isfinite(x).all() and np.isfinite(p.vel[:nb]).all()):
        raise StabilityError(
            "settling the bed under the reference engine went unstable (a non-finite "
            "position or velocity): check reference.steps_per_contact and the materials"
        )
    if use_cache:
        pl = eng._list
        rows = pl.start[: nb + 1]
        c = dict(pos=x, start=rows, nbr=pl.nbr[: rows[-1]], ft=pl.ft[: rows[-1]], wall_ft=eng.walls.ft[:nb])
        for key in (_scene_key(probe, pos, radius, mass), _scene_key(probe, x, radius, mass)):
            _save(_settled_path(key), **c)
    return x

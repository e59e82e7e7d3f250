"""Pouring beds with pymunk, and the bed a scene starts from (get_bed: its file, else the
cache, else a new pour). The method, rest criterion and constants: bed/bed.py's docstring;
the cache key hashes these definitions' source text (bed.POUR_CODE)."""

from __future__ import annotations

import math

import numpy as np

from ..bed.bed import (
    LAYER_M,
    LAYER_SKIN_D,
    SETTLE_ACCEPT_SPEED_M_S,
    SETTLE_DT_S,
    SETTLE_FINAL_MAX_S,
    SETTLE_ITERATIONS,
    SETTLE_MAX_S,
    SETTLE_REF_DEPTH_M,
    SETTLE_REST_SPEED_M_S,
    SETTLE_REST_WINDOW_S,
    BedState,
    bed_key,
    bulk_phi,
    cache_dir,
    free_surface,
    friction_for_phi,
    layered,
    load_bed,
    save_bed,
)
from ..model.errors import BedError, SceneError
from ..model.progress import LogTicker, progress_bar


def _initial_column(scene, rng, n, base_y: float = 0.0):
    """n discs on a jittered lattice (no overlaps) in a column above height base_y (m)."""
    eps = scene.materials.eps
    d = eps.diameter_m
    disp = scene.bed.dispersity
    diam = d * (1 + disp * np.clip(rng.standard_normal(n), -3, 3))
    spacing = 1.25 * diam.max()
    width = scene.cell.width_m
    nx = max(1, int(width // spacing) - 1)
    ny = int(math.ceil(n / nx))
    jitter = 0.45 * (spacing - diam.max())  # keeps every pair apart and inside the walls
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    shift = rng.uniform(0.0, width - nx * spacing, ny)[iy]  # each row shifted at random
    x = ((ix + 0.5) * spacing + shift).ravel()[:n] + rng.uniform(-jitter, jitter, n)
    y = base_y + ((iy + 1.0) * spacing).ravel()[:n] + rng.uniform(-jitter, jitter, n)
    pos = np.column_stack([x, y])
    radius = 0.5 * diam
    q = diam / d
    mass = eps.mass_kg * q * q * q  # not q ** 3: numpy's power calls libm's pow, which rounds by CPU
    return pos, radius, mass


def settle_limits(scene, column_top_m: float) -> tuple[float, float]:
    """(pour, final) settle time limits, s: the pour SETTLE_MAX_S + sqrt(2 h / g) for a
    column top at h; the final settle SETTLE_FINAL_MAX_S x max(1, depth / SETTLE_REF_DEPTH_M)."""
    g = scene.drop.gravity_m_s2
    pour = SETTLE_MAX_S + math.sqrt(2 * max(column_top_m, 0.0) / g)
    final = SETTLE_FINAL_MAX_S * max(1.0, scene.bed.depth_m / SETTLE_REF_DEPTH_M)
    return pour, final


def pour_glass_scene(scene):
    """The scene whose glass acts during a glass pour (bed.pour_glass): the scene on pymunk
    with pymunk's calibrated materials for its glass law, whatever the scene's engine and
    materials, so that both engines, and a scan of a calibration constant, start from the
    same beds (the pour is pymunk's)."""
    import dataclasses

    return dataclasses.replace(scene, engine="pymunk", materials=None)


class _PourGlass:
    """The glass on the grains of a pour (bed.pour_glass), as PymunkEngine applies it in a run:
    a PivotJoint per grain to a static body of its own, max_bias 0, max_force F_max phi from
    the last step's contact loads (glass.particle_limits), and the viscous glass's exact force
    m [g (phi - 1) - v (1 - D) / dt] (chipmunk.py's docstring; D = exp(-k dt), k = beta / m,
    phi = (1 - D) / (k dt)), before every step. Constants: pour_glass_scene."""

    def __init__(self, scene, space, bodies, batch, mass, dt):
        import pymunk

        from ..model.glass import particle_limits
        from ..physics.freefall import expm1, relax_factor
        from .chipmunk import _addresses

        glass = pour_glass_scene(scene)
        eps, g = glass.materials.eps, glass.drop.gravity_m_s2
        self.const, self.coeff = particle_limits(glass, mass, np.zeros(0))
        k = np.full(len(bodies), eps.wall_damping_kg_s / eps.mass_kg)  # beta scales with the mass
        self.phi = relax_factor(k, dt)
        self.batch, self.dt = batch, dt
        self.pivots = []
        for b in bodies:
            anchor = pymunk.Body(body_type=pymunk.Body.STATIC)
            pivot = pymunk.PivotJoint(anchor, b, tuple(b.position), (0.0, 0.0))
            pivot.max_bias, pivot.max_force = 0.0, 0.0
            space.add(anchor, pivot)
            self.pivots.append(pivot)
        self.addr = _addresses(p._constraint for p in self.pivots)
        self.body_addr = _addresses(b._body for b in bodies)
        masses = np.asarray(mass, float)
        moments = np.array([b.moment for b in bodies])
        self.inertia = np.column_stack([masses, masses, moments])
        lose = -expm1(-k * dt) / dt
        self.lose = np.column_stack([lose, lose, np.zeros(len(bodies))])
        self.gterm = np.zeros((len(bodies), 3))
        self.gterm[:, 1] = -g * (self.phi - 1.0)
        self.live = np.ones(len(bodies), dtype=bool)
        self.still = np.zeros(len(bodies), dtype=bool)
        self.none_i, self.none_f = np.zeros(0, dtype=np.int64), np.zeros(0)
        self.none_a = np.zeros(0, dtype=np.uint64)

    def before_step(self) -> None:
        from .chipmunk_kernel import damping_forces, set_limits

        touching, impulse = self.batch.contacts(True)
        limits = (self.const + self.coeff * impulse / self.dt) * self.phi
        set_limits(self.addr, self.live, limits, self.none_i, self.none_a, self.none_f, self.none_a, self.none_f)
        n = len(self.body_addr)
        v, f = np.empty((n, 3)), np.empty((n, 3))
        damping_forces(self.body_addr, self.inertia, self.gterm, self.lose, touching, self.still, v, f)


def _settle(scene, pos, radius, mass, friction, vel, max_s, label, fixed=None):
    """Let discs fall and settle in the cell, at most max_s; returns (positions, at
    rest, rest speed). Rest speed: max over grains of |x(t) - x(t - W)| / W, m/s, with
    W = SETTLE_REST_WINDOW_S (inf before a window has passed); at rest below
    SETTLE_REST_SPEED_M_S, judged from 0.2 s on. fixed: (positions, radii) of static
    discs the others settle on (a layer's support), or None. bed.pour_glass: the glass
    acts on the discs before every step (_PourGlass)."""
    import dataclasses

    import pymunk
    import pymunk.batch as pb

    from .chipmunk import BodyBatch, add_discs, add_walls, make_space, use_spatial_hash

    numerics = dataclasses.replace(scene.pymunk, iterations=SETTLE_ITERATIONS)  # the scene's slop and bias
    space = make_space(numerics, scene.drop.gravity_m_s2)
    space.damping = 0.5  # preparation only: a mild global drag speeds up settling
    add_walls(space, scene.cell, 2 * float(np.median(radius)))
    bodies = add_discs(space, pos, radius, mass, friction, 0.0)
    if fixed is not None:
        for (x, y), r in zip(*fixed):
            c = pymunk.Circle(space.static_body, float(r), offset=(float(x), float(y)))
            c.friction = math.sqrt(friction)
            space.add(c)
    use_spatial_hash(space, 2.4 * float(radius.max()))
    for b, v in zip(bodies, vel):
        b.velocity = (float(v[0]), float(v[1]))
    batch = BodyBatch(space, bodies)
    glass = _PourGlass(scene, space, bodies, batch, mass, SETTLE_DT_S) if scene.bed.pour_glass else None
    steps = int(round(max_s / SETTLE_DT_S))
    check = 50
    lag = max(1, int(round(SETTLE_REST_WINDOW_S / (check * SETTLE_DT_S))))  # checks per window
    window_s = lag * check * SETTLE_DT_S
    ring = [batch.get(pb.BodyFields.POSITION).copy()]
    settled = False
    speed = math.inf
    ticker = LogTicker()
    with progress_bar(total=steps, desc=label, unit="step") as bar:
        for k in range(0, steps, check):
            for _ in range(check):
                if glass is not None:
                    glass.before_step()
                space.step(SETTLE_DT_S)
            bar.update(check)
            if ticker.due():  # in a log (stderr not a terminal): a line every few seconds
                ticker.write(
                    f"{label}: {len(bodies)} grains, {(k + check) * SETTLE_DT_S:.2f} s of at most "
                    f"{max_s:g} s settled, fastest grain {speed * 1000:.1f} mm/s (rest below "
                    f"{SETTLE_REST_SPEED_M_S * 1000:g}), {ticker.wall_s:.1f} s wall"
                )
            p = batch.get(pb.BodyFields.POSITION).copy()
            if not np.all(np.isfinite(p)):
                raise BedError(f"bed settling went unstable (NaN positions) after {(k + check) * SETTLE_DT_S:.2f} s")
            ring.append(p)
            if len(ring) <= lag:
                continue
            old = ring.pop(0)
            speed = float(np.max(np.hypot(*(p - old).T))) / window_s
            if (k + check) * SETTLE_DT_S >= 0.2 and speed < SETTLE_REST_SPEED_M_S:
                settled = True
                break
    return ring[-1], settled, speed


def _pour_layers(scene, rng, n, friction):
    """Pour n grains in layers of about LAYER_M (see LAYERED_ABOVE_M); returns their
    (positions, radii, masses) after the last layer has settled."""
    eps = scene.materials.eps
    per_layer = max(1, int(math.ceil(scene.cell.width_m * LAYER_M * 0.80 / (math.pi * eps.radius_m**2))))
    skin = LAYER_SKIN_D * eps.diameter_m
    pos, radius, mass = np.zeros((0, 2)), np.zeros(0), np.zeros(0)
    layers = int(math.ceil(n / per_layer))
    for k in range(layers):
        top = float(np.max(pos[:, 1] + radius)) if len(pos) else 0.0
        p, r, m = _initial_column(scene, rng, min(per_layer, n - len(pos)), base_y=top)
        move = pos[:, 1] > top - skin
        support = ~move & (pos[:, 1] > top - skin - 3 * eps.diameter_m)
        dyn = (np.vstack([pos[move], p]), np.concatenate([radius[move], r]), np.concatenate([mass[move], m]))
        vel = np.vstack([np.zeros((int(move.sum()), 2)), rng.normal(0.0, 0.05, (len(p), 2))])
        pour_s, _ = settle_limits(scene, float(p[:, 1].max()) - top)
        out, _, _ = _settle(
            scene,
            *dyn,
            friction,
            vel,
            pour_s,
            f"pouring bed, layer {k + 1} of {layers}",
            fixed=(pos[support], radius[support]),
        )
        nm = int(move.sum())
        pos[move] = out[:nm]
        pos, radius, mass = np.vstack([pos, out[nm:]]), np.concatenate([radius, r]), np.concatenate([mass, m])
    return pos, radius, mass


def generate_bed(scene, friction: float | None = None) -> BedState:
    """Pour and settle a new bed (no cache); a bed that does not come to rest within
    the depth's settle limits (``settle_limits``) is a BedError. Beds deeper than
    LAYERED_ABOVE_M are poured in layers (``_pour_layers``), the others at once. The pour
    runs at the deposition friction; a glass pour's last settle (bed.pour_glass) at the
    EPS grains' own friction, so that a bed poured looser than the run's model holds
    relaxes to what it holds before the run starts (docs/study.md)."""
    b = scene.bed
    friction = b.deposition_friction if friction is None else friction
    eps = scene.materials.eps
    rng = np.random.default_rng(b.seed)
    width = scene.cell.width_m
    # a little more than fills the depth at the loosest packing; the excess is cut off
    n = int(math.ceil(width * (b.depth_m + 3 * eps.diameter_m) * 0.80 / (math.pi * eps.radius_m**2)))
    if layered(scene):
        pos, radius, mass = _pour_layers(scene, rng, n, friction)
    else:
        pos, radius, mass = _initial_column(scene, rng, n)
        vel = rng.normal(0.0, 0.05, (n, 2))
        pour_s, _ = settle_limits(scene, float(pos[:, 1].max()))
        pos, _, _ = _settle(scene, pos, radius, mass, friction, vel, pour_s, "pouring bed")
    _, final_s = settle_limits(scene, 0.0)
    keep = pos[:, 1] <= b.depth_m - radius
    if keep.sum() < 10:
        raise SceneError("bed.depth_m too small: the bed would hold fewer than 10 grains")
    pos, radius, mass = pos[keep], radius[keep], mass[keep]
    # a glass pour settles at last at the grains' own friction: at rest under the run's model
    last = pour_glass_scene(scene).materials.eps.friction if b.pour_glass else friction
    pos, ok, speed = _settle(scene, pos, radius, mass, last, np.zeros_like(pos), final_s, "settling bed")
    if not ok and not speed < SETTLE_ACCEPT_SPEED_M_S:
        raise BedError(
            f"bed ({width:g} m x {b.depth_m:g} m, seed {b.seed}) did not come to rest within "
            f"{final_s:g} s of settling: fastest grain {speed * 1000:.2f} mm/s over the last "
            f"{SETTLE_REST_WINDOW_S:g} s (needs < {SETTLE_ACCEPT_SPEED_M_S * 1000:g} mm/s)"
        )
    surface = free_surface(pos, radius, width)
    phi = bulk_phi(pos, radius, width, surface)
    return BedState(pos, radius, mass, surface, phi, (0.0, width, 0.0), b.seed, bed_key(scene, friction), speed)


def get_bed(scene, use_cache: bool = True) -> BedState:
    """The bed of a scene: its file, else the cache, else a newly settled one (then
    cached); as scene.engine starts from it (Engine.prepare_bed: the reference engine's
    is relaxed under its Hertz contacts)."""
    from . import engine_class

    return engine_class(scene.engine).prepare_bed(scene, _settled_bed(scene, use_cache), use_cache=use_cache)


def _settled_bed(scene, use_cache: bool) -> BedState:
    if scene.bed.file is not None:
        bed = load_bed(scene.bed.file)
        if abs(bed.walls[1] - scene.cell.width_m) > 1e-9:
            raise SceneError(
                f"cell.width_m ({scene.cell.width_m:g} m) must equal the bed file's width ({bed.walls[1]:g} m)"
            )
        return bed
    friction = None
    if scene.bed.target_phi is not None:
        friction = friction_for_phi(scene.bed.target_phi, scene.bed.pour_glass)
    key = bed_key(scene, friction)
    path = cache_dir() / f"bed_{key}.npz"
    if use_cache and path.exists():
        try:
            return load_bed(path)
        except SceneError:
            path.unlink(missing_ok=True)  # a damaged cache entry is made again
    bed = generate_bed(scene, friction)
    if use_cache:
        save_bed(path, bed)
    return bed

"""Making, measuring, saving and caching settled beds of EPS spheres.

Deposition: discs of diameter d (1 + dispersity x N(0, 1), clipped at 3 sigma)
fall from a jittered lattice with random velocities, Coulomb friction
``bed.deposition_friction``, no restitution, and settle; the grains above the
requested depth are removed and the rest settles again (one flat surface level
per depth, a new packing per seed). Beds deeper than LAYERED_ABOVE_M are poured
in layers on static supports (``_pour_layers``), then settle once as a whole.
Rest: max over grains of |x(t) - x(t - W)| / W < SETTLE_REST_SPEED_M_S (m/s),
W = SETTLE_REST_WINDOW_S; the final settle runs up to SETTLE_FINAL_MAX_S x
max(1, depth / SETTLE_REF_DEPTH_M), and a bed still faster than
SETTLE_ACCEPT_SPEED_M_S then is a BedError.
phi: bulk area fraction, 3 diameters from the walls, floor and surface, from
160 000 random points (error ~0.001); reachable 0.79-0.88 (data/bed_phi.json).
Why friction, why the window speed, measured settling times: docs/performance.md.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import math
import os
import zipfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..model.errors import BedError, SceneError
from ..model.progress import LogTicker, progress_bar

#: bump when a bed made from the same scene would change for a reason the key does not see
#: (it holds this, and the source text of POUR_CODE: pour_code_hash; history: docs/performance.md)
BED_FORMAT_VERSION = 6
SETTLE_DT_S = 5e-4
SETTLE_ITERATIONS = 20
SETTLE_MAX_S = 4.0
#: rest: max over grains of |x(t) - x(t - window)| / window below this, m/s
SETTLE_REST_SPEED_M_S = 5e-4
SETTLE_REST_WINDOW_S = 0.25
#: the final settle runs up to SETTLE_FINAL_MAX_S x max(1, depth / SETTLE_REF_DEPTH_M);
#: a bed whose window-mean speed is still above SETTLE_REST_SPEED_M_S then is accepted
#: below SETTLE_ACCEPT_SPEED_M_S (a deep column creeps slowly for a long time), refused above it
SETTLE_FINAL_MAX_S = 2.0
SETTLE_REF_DEPTH_M = 0.15
SETTLE_ACCEPT_SPEED_M_S = 2e-3
#: beds deeper than LAYERED_ABOVE_M are poured in layers of about LAYER_M each, every
#: layer settling on the bed below, of which only the top LAYER_SKIN_D diameters move
#: (the grains under them are static discs): each grain is then in motion for about one
#: layer's settling, not for the whole column's (measured: docs/performance.md)
LAYERED_ABOVE_M = 0.25
LAYER_M = 0.10
LAYER_SKIN_D = 6.0
CACHE_ENV = "PYMGRAN_CACHE"
#: how far (in radii) a grain of a bed file may press into a wall or the floor
WALL_OVERLAP_TOLERANCE = 0.05
#: the code that pours, settles and measures a bed, whose source text the cache key hashes
#: (pour_code_hash): per file (relative to the package), its top-level definitions or class
#: methods ("Class.method"). Definitions, not whole files: an edit to the run's code in
#: engines/chipmunk.py does not throw away beds that took minutes to pour. A new helper of
#: these goes in this list (tests/bed/test_bed.py checks that every one they name is listed).
POUR_CODE = (
    ("bed/bed.py", ("layered", "_initial_column", "settle_limits", "_settle", "_pour_layers", "generate_bed",
                "free_surface", "bulk_phi")),
    ("engines/chipmunk.py", ("WALL_RADIUS_FACTOR", "make_space", "use_spatial_hash", "add_walls", "add_discs",
                             "_STRIDES", "_stride", "BodyBatch.__init__", "BodyBatch.refresh", "BodyBatch.get",
                             "BodyBatch.who", "BodyBatch._ours")),
    ("engines/chipmunk_kernel.py", ("_GOLD", "_slot", "id_table", "_fill", "body_index")),
)


@dataclass(frozen=True)
class BedState:
    pos: np.ndarray        # (n, 2) m
    radius: np.ndarray     # (n,) m
    mass: np.ndarray       # (n,) kg
    surface_y: float       # free-surface height, m
    phi: float             # bulk area fraction
    walls: tuple           # (x_left, x_right, y_floor) m
    seed: int = -1
    key: str = ""
    #: window-mean speed of the fastest grain at the end of settling, m/s (nan: unknown)
    rest_speed_m_s: float = math.nan

    def __len__(self):
        return len(self.radius)

    @classmethod
    def empty(cls, width_m: float, surface_y: float = 0.0) -> "BedState":
        """No grains: an empty cell whose 'surface' is at surface_y (free-fall and wall tests)."""
        return cls(np.zeros((0, 2)), np.zeros(0), np.zeros(0), surface_y, 0.0, (0.0, width_m, 0.0))

    def top_between(self, x_lo: float, x_hi: float) -> float:
        """Highest bed point over [x_lo, x_hi] (grains overlapping the interval count)."""
        sel = (self.pos[:, 0] + self.radius >= x_lo) & (self.pos[:, 0] - self.radius <= x_hi)
        if not sel.any():
            return self.walls[2]
        return float(np.max(self.pos[sel, 1] + self.radius[sel]))


# -- measuring -----------------------------------------------------------------
def free_surface(pos, radius, width) -> float:
    """Mean height of the top of the bed over bins of three diameters, walls excluded."""
    d = 2 * float(np.median(radius))
    edges = np.arange(3 * d, width - 3 * d + 1e-12, 3 * d)
    tops = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (pos[:, 0] >= lo) & (pos[:, 0] < hi)
        if sel.any():
            tops.append(np.max(pos[sel, 1] + radius[sel]))
    if not tops:
        return float(np.max(pos[:, 1] + radius))
    return float(np.mean(tops))


def bulk_phi(pos, radius, width, surface_y, margin_d: float = 3.0, samples: int = 400) -> float:
    """Area fraction in the bulk, by the share of sample points that fall inside a disc."""
    d = 2 * float(np.median(radius))
    x0, x1 = margin_d * d, width - margin_d * d
    y0, y1 = margin_d * d, surface_y - margin_d * d
    if x1 <= x0 or y1 <= y0:
        raise SceneError("bed is too small to measure phi: it needs at least 7 diameters of width and depth")
    # random points (fixed seed) rather than a grid, which would alias with ordered packings;
    # the statistical error is sqrt(phi (1 - phi) / samples^2) ~ 0.001
    rng = np.random.default_rng(12345)
    pts = np.column_stack([rng.uniform(x0, x1, samples * samples), rng.uniform(y0, y1, samples * samples)])
    dist, idx = cKDTree(pos).query(pts)
    return float(np.mean(dist < radius[idx]))


def max_overlap(pos, radius) -> float:
    """Largest overlap between two discs relative to the smaller diameter (0 if none)."""
    tree = cKDTree(pos)
    pairs = tree.query_pairs(2 * float(radius.max()), output_type="ndarray")
    if len(pairs) == 0:
        return 0.0
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.linalg.norm(pos[i] - pos[j], axis=1) - radius[i] - radius[j]
    return float(max(0.0, -np.min(gap / (2 * np.minimum(radius[i], radius[j])))))


# -- the cache key ---------------------------------------------------------------
def _definitions(text: str, names, where: str) -> list[str]:
    """The source text of the named top-level definitions (or "Class.method") of a module's text."""
    tree = ast.parse(text)
    top = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            top[node.name] = node
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                if isinstance(t, ast.Name):
                    top[t.id] = node
    out = []
    for name in names:
        head, _, method = name.partition(".")
        node = top.get(head)
        if node is not None and method:
            node = next((n for n in node.body if isinstance(n, ast.FunctionDef) and n.name == method), None)
        if node is None:
            raise RuntimeError(f"bed.POUR_CODE names {name!r}, which {where} does not define")
        decorators = [ast.get_source_segment(text, d) for d in getattr(node, "decorator_list", ())]
        out.append("\n".join(["@" + d for d in decorators] + [ast.get_source_segment(text, node)]))
    return out


def _pour_sources() -> list[tuple[str, str]]:
    """(file, text) of each source file of POUR_CODE."""
    root = Path(__file__).parent.parent
    return [(rel, (root / rel).read_text(encoding="utf-8")) for rel, _ in POUR_CODE]


@functools.cache
def pour_code_hash() -> str:
    """sha256 (16 hex digits) of the source text of POUR_CODE's definitions and of pymunk's
    version: the code that pours a bed. Computed once per process."""
    import pymunk

    names = dict(POUR_CODE)
    h = hashlib.sha256(f"pymunk {pymunk.version}".encode())
    for rel, text in _pour_sources():
        for name, src in zip(names[rel], _definitions(text, names[rel], rel)):
            h.update(f"\0{rel}:{name}\0{src}".encode())
    return h.hexdigest()[:16]


def bed_key(scene, deposition_friction: float | None = None) -> str:
    """Hash of everything that shapes a bed: the scene's settings, the settling constants
    and the pouring code's source text (pour_code_hash)."""
    eps = scene.materials.eps
    b = scene.bed
    shaping = dict(version=BED_FORMAT_VERSION, width=scene.cell.width_m, depth=b.depth_m, seed=b.seed,
                   dispersity=b.dispersity,
                   friction=b.deposition_friction if deposition_friction is None else deposition_friction,
                   d=eps.diameter_m, m=eps.mass_kg, g=scene.drop.gravity_m_s2,
                   wall_friction=scene.cell.wall_friction,
                   settle=(SETTLE_DT_S, SETTLE_ITERATIONS, SETTLE_MAX_S, SETTLE_REST_SPEED_M_S, SETTLE_FINAL_MAX_S,
                           SETTLE_REST_WINDOW_S, SETTLE_REF_DEPTH_M, SETTLE_ACCEPT_SPEED_M_S),
                   slop=scene.pymunk.collision_slop_m, code=pour_code_hash())
    if layered(scene):
        shaping["layers"] = (LAYERED_ABOVE_M, LAYER_M, LAYER_SKIN_D)
    return hashlib.sha256(json.dumps(shaping, sort_keys=True).encode()).hexdigest()[:16]


def cache_dir() -> Path:
    """Where settled beds are cached: ``$PYMGRAN_CACHE/beds/`` (default ``~/.cache/pymgran/beds/``)."""
    env = os.environ.get(CACHE_ENV)
    base = Path(env) if env else Path.home() / ".cache" / "pymgran"
    return base / "beds"


# -- saving and loading ------------------------------------------------------------
def save_bed(path, bed: BedState) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part.npz")
    np.savez_compressed(tmp, pos=bed.pos, radius=bed.radius, mass=bed.mass,
                        surface_y=bed.surface_y, phi=bed.phi, walls=np.asarray(bed.walls, float),
                        seed=bed.seed, key=bed.key, version=BED_FORMAT_VERSION, rest_speed_m_s=bed.rest_speed_m_s)
    os.replace(tmp, path)  # atomic: a crash never leaves half a bed in the cache
    return path


def load_bed(path) -> BedState:
    """Read and check a bed npz file; any defect is a one-line SceneError."""
    path = Path(path)
    if path.is_file() and not zipfile.is_zipfile(path):  # np.load would try it as a .npy, then a pickle
        raise SceneError(f"bed file {path} is not an npz bed file (not a zip archive); make one with 'pymgran bed'")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise SceneError(f"bed file {path} does not exist") from None
    except Exception as exc:  # zipfile, pickle and format errors of a malformed file
        raise SceneError(f"bed file {path} is not a valid npz file: {type(exc).__name__}: {exc}") from None
    missing = [k for k in ("pos", "radius", "mass", "surface_y", "phi", "walls") if k not in data]
    if missing:
        raise SceneError(f"bed file {path} lacks array(s) {', '.join(missing)}")
    try:
        pos = np.asarray(data["pos"], dtype=float)
        radius = np.asarray(data["radius"], dtype=float)
        mass = np.asarray(data["mass"], dtype=float)
        walls = tuple(float(w) for w in np.asarray(data["walls"], dtype=float).ravel())
        surface_y, phi = float(data["surface_y"]), float(data["phi"])
    except (TypeError, ValueError) as exc:
        raise SceneError(f"bed file {path} has non-numeric data: {exc}") from None
    n = len(radius) if radius.ndim == 1 else -1
    if pos.shape != (n, 2) or mass.shape != (n,) or n <= 0:
        raise SceneError(f"bed file {path}: pos must be (n, 2), radius and mass (n,), n >= 1; "
                         f"got pos {pos.shape}, radius {radius.shape}, mass {mass.shape}")
    if len(walls) != 3:
        raise SceneError(f"bed file {path}: walls must be (x_left, x_right, y_floor)")
    for name, arr in (("pos", pos), ("radius", radius), ("mass", mass), ("walls", np.array(walls)),
                      ("surface_y", np.array(surface_y)), ("phi", np.array(phi))):
        if not np.all(np.isfinite(arr)):
            raise SceneError(f"bed file {path}: {name} has NaN or infinite values")
    if np.any(radius <= 0) or np.any(mass <= 0):
        raise SceneError(f"bed file {path}: radius and mass must be > 0")
    xl, xr, yf = walls
    if xl != 0.0 or yf != 0.0 or xr <= xl:
        raise SceneError(f"bed file {path}: walls must be (0, width > 0, 0), got {walls}")
    tol = WALL_OVERLAP_TOLERANCE * radius  # a settled grain may press slightly into a wall
    inside = (pos[:, 0] - radius >= xl - tol) & (pos[:, 0] + radius <= xr + tol) & (pos[:, 1] - radius >= yf - tol)
    if not inside.all():
        raise SceneError(f"bed file {path}: {int((~inside).sum())} grain(s) lie outside the walls "
                         f"(by more than {WALL_OVERLAP_TOLERANCE:g} radius)")
    seed = int(data["seed"]) if "seed" in data else -1
    key = str(data["key"]) if "key" in data else ""
    rest = float(data["rest_speed_m_s"]) if "rest_speed_m_s" in data else math.nan
    return BedState(pos, radius, mass, surface_y, phi, walls, seed, key, rest)


# -- making ----------------------------------------------------------------------
def layered(scene) -> bool:
    """Whether the scene's bed is poured in layers (deeper than LAYERED_ABOVE_M)."""
    return scene.bed.depth_m > LAYERED_ABOVE_M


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
    mass = eps.mass_kg * q * q * q   # not q ** 3: numpy's power calls libm's pow, which rounds by CPU
    return pos, radius, mass


def settle_limits(scene, column_top_m: float) -> tuple[float, float]:
    """(pour, final) settle time limits, s: the pour SETTLE_MAX_S + sqrt(2 h / g) for a
    column top at h; the final settle SETTLE_FINAL_MAX_S x max(1, depth / SETTLE_REF_DEPTH_M)."""
    g = scene.drop.gravity_m_s2
    pour = SETTLE_MAX_S + math.sqrt(2 * max(column_top_m, 0.0) / g)
    final = SETTLE_FINAL_MAX_S * max(1.0, scene.bed.depth_m / SETTLE_REF_DEPTH_M)
    return pour, final


def _settle(scene, pos, radius, mass, friction, vel, max_s, label, fixed=None):
    """Let discs fall and settle in the cell, at most max_s; returns (positions, at
    rest, rest speed). Rest speed: max over grains of |x(t) - x(t - W)| / W, m/s, with
    W = SETTLE_REST_WINDOW_S (inf before a window has passed); at rest below
    SETTLE_REST_SPEED_M_S, judged from 0.2 s on. fixed: (positions, radii) of static
    discs the others settle on (a layer's support), or None."""
    import dataclasses

    import pymunk
    import pymunk.batch as pb

    from ..engines.chipmunk import BodyBatch, add_discs, add_walls, make_space, use_spatial_hash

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
                space.step(SETTLE_DT_S)
            bar.update(check)
            if ticker.due():  # in a log (stderr not a terminal): a line every few seconds
                ticker.write(f"{label}: {len(bodies)} grains, {(k + check) * SETTLE_DT_S:.2f} s of at most "
                             f"{max_s:g} s settled, fastest grain {speed * 1000:.1f} mm/s (rest below "
                             f"{SETTLE_REST_SPEED_M_S * 1000:g}), {ticker.wall_s:.1f} s wall")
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
    per_layer = max(1, int(math.ceil(scene.cell.width_m * LAYER_M * 0.80 / (math.pi * eps.radius_m ** 2))))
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
        out, _, _ = _settle(scene, *dyn, friction, vel, pour_s, f"pouring bed, layer {k + 1} of {layers}",
                            fixed=(pos[support], radius[support]))
        nm = int(move.sum())
        pos[move] = out[:nm]
        pos, radius, mass = np.vstack([pos, out[nm:]]), np.concatenate([radius, r]), np.concatenate([mass, m])
    return pos, radius, mass


def generate_bed(scene, friction: float | None = None) -> BedState:
    """Pour and settle a new bed (no cache); a bed that does not come to rest within
    the depth's settle limits (``settle_limits``) is a BedError. Beds deeper than
    LAYERED_ABOVE_M are poured in layers (``_pour_layers``), the others at once."""
    b = scene.bed
    friction = b.deposition_friction if friction is None else friction
    eps = scene.materials.eps
    rng = np.random.default_rng(b.seed)
    width = scene.cell.width_m
    # a little more than fills the depth at the loosest packing; the excess is cut off
    n = int(math.ceil(width * (b.depth_m + 3 * eps.diameter_m) * 0.80 / (math.pi * eps.radius_m ** 2)))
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
    pos, ok, speed = _settle(scene, pos, radius, mass, friction, np.zeros_like(pos), final_s, "settling bed")
    if not ok and not speed < SETTLE_ACCEPT_SPEED_M_S:
        raise BedError(f"bed ({width:g} m x {b.depth_m:g} m, seed {b.seed}) did not come to rest within "
                       f"{final_s:g} s of settling: fastest grain {speed * 1000:.2f} mm/s over the last "
                       f"{SETTLE_REST_WINDOW_S:g} s (needs < {SETTLE_ACCEPT_SPEED_M_S * 1000:g} mm/s)")
    surface = free_surface(pos, radius, width)
    phi = bulk_phi(pos, radius, width, surface)
    return BedState(pos, radius, mass, surface, phi, (0.0, width, 0.0), b.seed, bed_key(scene, friction), speed)


def phi_table() -> dict:
    path = Path(str(resources.files("pymgran.model") / "data" / "bed_phi.json"))
    return json.loads(path.read_text())


def friction_for_phi(target: float) -> float:
    """Deposition friction for a target phi, interpolated in the measured table;
    a target outside the measured range is refused."""
    table = phi_table()
    mu = np.array([row["deposition_friction"] for row in table["rows"]])
    phi = np.array([row["phi_mean"] for row in table["rows"]])
    order = np.argsort(phi)
    lo, hi = phi.min(), phi.max()
    if not lo <= target <= hi:
        raise SceneError(f"bed.target_phi must be in [{lo:.3f}, {hi:.3f}] (what deposition with friction "
                         f"{mu.min():g} to {mu.max():g} reaches; see pymgran/bed/bed.py), got {target!r}")
    return float(np.interp(target, phi[order], mu[order]))


def get_bed(scene, use_cache: bool = True) -> BedState:
    """The bed of a scene: its file, else the cache, else a newly settled one (then
    cached); as scene.engine starts from it (Engine.prepare_bed: the reference engine's
    is relaxed under its Hertz contacts)."""
    from ..engines import engine_class

    return engine_class(scene.engine).prepare_bed(scene, _settled_bed(scene, use_cache), use_cache=use_cache)


def _settled_bed(scene, use_cache: bool) -> BedState:
    if scene.bed.file is not None:
        bed = load_bed(scene.bed.file)
        if abs(bed.walls[1] - scene.cell.width_m) > 1e-9:
            raise SceneError(f"cell.width_m ({scene.cell.width_m:g} m) must equal the bed file's width "
                             f"({bed.walls[1]:g} m)")
        return bed
    friction = None
    if scene.bed.target_phi is not None:
        friction = friction_for_phi(scene.bed.target_phi)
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

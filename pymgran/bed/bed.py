"""Settled beds of EPS spheres as data: measuring, saving, caching, the cache key
(the pour that makes them, and get_bed: engines/pour.py).

Deposition: discs of diameter d (1 + dispersity x N(0, 1), clipped at 3 sigma)
fall from a jittered lattice with random velocities, Coulomb friction
``bed.deposition_friction``, no restitution, and settle; the grains above the
requested depth are removed and the rest settles again (one flat surface level
per depth, a new packing per seed). Beds deeper than LAYERED_ABOVE_M are poured
in layers on static supports (``engines.pour._pour_layers``), then settle once as a whole.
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
import dataclasses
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

from ..model.errors import SceneError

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
    ("bed/bed.py", ("layered", "free_surface", "bulk_phi")),
    (
        "model/glass.py",
        ("GlassLaw", "particle_limits", "glass_law", "_zeros", "_none", "_constant", "_janssen", "GLASS_LAWS"),
    ),
    ("physics/freefall.py", ("EXPM1_SERIES_MAX", "_INV_FACTORIALS", "expm1", "relax_factor")),
    (
        "engines/pour.py",
        (
            "_initial_column",
            "settle_limits",
            "pour_glass_scene",
            "_PourGlass",
            "_settle",
            "_pour_layers",
            "generate_bed",
        ),
    ),
    (
        "engines/chipmunk.py",
        (
            "WALL_RADIUS_FACTOR",
            "make_space",
            "use_spatial_hash",
            "add_walls",
            "add_discs",
            "_STRIDES",
            "_stride",
            "BodyBatch.__init__",
            "BodyBatch.refresh",
            "BodyBatch.get",
            "BodyBatch.who",
            "BodyBatch._ours",
            "BodyBatch.arbiters",
            "BodyBatch.contacts",
            "_addresses",
            "_PAIR",
            "_PAIR_IMPULSE",
            "_NO_REC",
        ),
    ),
    (
        "engines/chipmunk_kernel.py",
        (
            "_GOLD",
            "_slot",
            "id_table",
            "_fill",
            "body_index",
            "_doubles",
            "CONSTRAINT_MAX_FORCE",
            "contact_loads",
            "set_limits",
            "damping_forces",
        ),
    ),
)


@dataclass(frozen=True)
class BedState:
    pos: np.ndarray  # (n, 2) m
    radius: np.ndarray  # (n,) m
    mass: np.ndarray  # (n,) kg
    surface_y: float  # free-surface height, m
    phi: float  # bulk area fraction
    walls: tuple  # (x_left, x_right, y_floor) m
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
            for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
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
    shaping = dict(
        version=BED_FORMAT_VERSION,
        width=scene.cell.width_m,
        depth=b.depth_m,
        seed=b.seed,
        dispersity=b.dispersity,
        friction=b.deposition_friction if deposition_friction is None else deposition_friction,
        d=eps.diameter_m,
        m=eps.mass_kg,
        g=scene.drop.gravity_m_s2,
        wall_friction=scene.cell.wall_friction,
        settle=(
            SETTLE_DT_S,
            SETTLE_ITERATIONS,
            SETTLE_MAX_S,
            SETTLE_REST_SPEED_M_S,
            SETTLE_FINAL_MAX_S,
            SETTLE_REST_WINDOW_S,
            SETTLE_REF_DEPTH_M,
            SETTLE_ACCEPT_SPEED_M_S,
        ),
        slop=scene.pymunk.collision_slop_m,
        code=pour_code_hash(),
    )
    if b.pour_glass:  # the glass that acts during the pour: engines/pour.py's pour_glass_scene
        glass = dataclasses.replace(scene, engine="pymunk", materials=None)
        shaping["pour_glass"] = dict(
            law=glass.glass.law,
            weight_fraction=glass.glass.weight_fraction,
            tilt_sine=glass.glass.tilt_sine,
            eps=dataclasses.asdict(glass.materials.eps),
        )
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
    np.savez_compressed(
        tmp,
        pos=bed.pos,
        radius=bed.radius,
        mass=bed.mass,
        surface_y=bed.surface_y,
        phi=bed.phi,
        walls=np.asarray(bed.walls, float),
        seed=bed.seed,
        key=bed.key,
        version=BED_FORMAT_VERSION,
        rest_speed_m_s=bed.rest_speed_m_s,
    )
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
        raise SceneError(
            f"bed file {path}: pos must be (n, 2), radius and mass (n,), n >= 1; "
            f"got pos {pos.shape}, radius {radius.shape}, mass {mass.shape}"
        )
    if len(walls) != 3:
        raise SceneError(f"bed file {path}: walls must be (x_left, x_right, y_floor)")
    for name, arr in (
        ("pos", pos),
        ("radius", radius),
        ("mass", mass),
        ("walls", np.array(walls)),
        ("surface_y", np.array(surface_y)),
        ("phi", np.array(phi)),
    ):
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
        raise SceneError(
            f"bed file {path}: {int((~inside).sum())} grain(s) lie outside the walls "
            f"(by more than {WALL_OVERLAP_TOLERANCE:g} radius)"
        )
    seed = int(data["seed"]) if "seed" in data else -1
    key = str(data["key"]) if "key" in data else ""
    rest = float(data["rest_speed_m_s"]) if "rest_speed_m_s" in data else math.nan
    return BedState(pos, radius, mass, surface_y, phi, walls, seed, key, rest)


# -- what the pour reads (the pour itself: engines/pour.py) --------------------
def layered(scene) -> bool:
    """Whether the scene's bed is poured in layers (deeper than LAYERED_ABOVE_M)."""
    return scene.bed.depth_m > LAYERED_ABOVE_M


def phi_table() -> dict:
    path = Path(str(resources.files("pymgran.model") / "data" / "bed_phi.json"))
    return json.loads(path.read_text())


def friction_for_phi(target: float, pour_glass: bool = False) -> float:
    """Deposition friction for a target phi, interpolated in the measured table of the pour
    (plain, or with the glass acting: pour_glass); a target outside its range is refused."""
    table = phi_table()
    rows = [row for row in table["rows"] if row.get("pour_glass", False) == pour_glass]
    mu = np.array([row["deposition_friction"] for row in rows])
    phi = np.array([row["phi_mean"] for row in rows])
    order = np.argsort(phi)
    lo, hi = phi.min(), phi.max()
    if not lo <= target <= hi:
        other = [row["phi_mean"] for row in table["rows"] if row.get("pour_glass", False) != pour_glass]
        hint = (
            f"; with bed.pour_glass {str(not pour_glass).lower()} it is [{min(other):.3f}, {max(other):.3f}]"
            if other
            else ""
        )
        raise SceneError(
            f"bed.target_phi must be in [{lo:.3f}, {hi:.3f}] with bed.pour_glass {str(pour_glass).lower()} "
            f"(what deposition with friction {mu.min():g} to {mu.max():g} reaches; docs/study.md){hint}, "
            f"got {target!r}"
        )
    return float(np.interp(target, phi[order], mu[order]))

"""The Scene: everything one run needs, as validated, frozen, JSON-round-trippable data.

Both engines read the same Scene; the only engine-specific parts are the
clearly named ``pymunk`` and ``reference`` numerics sections. SI units in every
field name. Defaults are the study's values, except the bed size (0.25 m wide,
0.40 m deep, smaller than the study's 1 m cell so that a run takes a minute). The
numerics sections live in numerics.py.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from .engine_registry import REGISTRY as ENGINES  # noqa: F401 (re-exported: the engine names, live)
from .errors import SceneError, check_int, check_range
from .glass import GLASS_LAWS, glass_law  # noqa: F401 (GLASS_LAWS re-exported: the law names, live)
from .materials import Material, Materials, default_materials, load_calibration
from .numerics import PYMUNK_DT_MAX_S, PymunkNumerics, ReferenceNumerics, Skipping  # noqa: F401 (re-exported)

INTRUDER_KINDS = ("rigid", "flexible", "jet")
DEFAULT_MATERIAL = {"rigid": "steel", "flexible": "magnet", "jet": "steel"}


@dataclass(frozen=True)
class Cell:
    """The Hele-Shaw cell seen face on: walls at x = 0 and x = width, floor at y = 0."""

    width_m: float = 0.25
    height_m: float = 1.0
    #: the walls and floor are glass: Hertz constants for the reference engine,
    #: Chipmunk's pairwise-multiplied coefficients for the pymunk engine
    wall_youngs_pa: float = 70e9
    wall_poisson: float = 0.22
    wall_friction: float = 0.5
    wall_elasticity: float = 0.5

    def __post_init__(self):
        check_range("cell.width_m", self.width_m, 0.02, 5.0, lo_open=False)
        check_range("cell.height_m", self.height_m, 0.02, 5.0, lo_open=False)
        check_range("cell.wall_youngs_pa", self.wall_youngs_pa, 0.0, 1e13)
        check_range("cell.wall_poisson", self.wall_poisson, -1.0, 0.5, hi_open=True)
        check_range("cell.wall_friction", self.wall_friction, 0.0, 10.0, lo_open=False)
        check_range("cell.wall_elasticity", self.wall_elasticity, 0.0, 1.0, lo_open=False)


@dataclass(frozen=True)
class Glass:
    """Static (Coulomb) friction of the spheres on the two glass plates, added to the
    viscous -beta v of every material, inside the solver of both engines (glass.py).

    A body does not move while the in-plane force on it is below F_max and slides
    with (F - F_max) / m above it. The laws (glass.GLASS_LAWS, one entry each):
    - none: F_max = 0, the viscous glass alone (the study's model);
    - constant: F_max = weight_fraction m g on every EPS sphere (EPS's charge and
      adhesion on glass; the steel and magnet beads get none);
    - janssen: F_max = mu_glass tilt_sine sum_c |f_c| on every body: the out-of-plane
      part of its contact forces f_c presses it on the glass (mu_glass =
      Material.glass_friction; tilt_sine = (gap - d) / d = (5.0 - 4.7) / 4.7, the
      largest tilt of a contact between the study's spheres in its 5.0 mm gap).
    A rigid rod (``rigid_friction``, RIGID_FRICTIONS): "per_bead" (default) puts each
    bead's own F_max at the bead, against that bead's velocity v + omega x r_i (docs/model.md,
    "Per-bead glass friction on a rigid rod"); "centre" holds the rod's translation below
    the sum of its beads' F_max at its centre and its rotation below that sum times the
    beads' mean distance from the centre of mass, however fast it slides;
    a jet's or a flexible rod's beads are bodies of their own, each with its own limit either way.
    A disc's spin is free (its glass contact is a point).
    Default janssen: the ablation of docs/glass_friction.md chose it."""

    law: str = "janssen"
    weight_fraction: float = 0.0
    tilt_sine: float = 0.3 / 4.7
    rigid_friction: str = "per_bead"
    RIGID_FRICTIONS = ("centre", "per_bead")  # not a field (no annotation)

    def __post_init__(self):
        law = glass_law(self.law)
        check_range("glass.weight_fraction", self.weight_fraction, 0.0, 100.0, lo_open=False)
        check_range("glass.tilt_sine", self.tilt_sine, 0.0, 1.0, lo_open=False)
        if self.rigid_friction not in self.RIGID_FRICTIONS:
            raise SceneError(
                f"glass.rigid_friction must be one of {', '.join(self.RIGID_FRICTIONS)}, got {self.rigid_friction!r}"
            )
        if not law.uses_weight_fraction and self.weight_fraction != 0.0:
            users = " or ".join(repr(n) for n, g in GLASS_LAWS.items() if g.uses_weight_fraction)
            raise SceneError(
                f"glass.weight_fraction is for glass.law = {users}, not {self.law!r}; got {self.weight_fraction!r}"
            )


@dataclass(frozen=True)
class Bed:
    """How the bed is made. A bed is fully determined by these fields, the cell
    width and the EPS material; the cache key is their hash.

    ``target_phi``: None keeps the deposition friction as given; a number picks
    the deposition friction that gives this bulk area fraction with the pour's
    mechanism (bed.py's measured tables; the reachable range and why the study's
    image value 0.66 is below it: docs/study.md).
    ``pour_glass``: the glass's static friction (the scene's glass law, with pymunk's
    calibrated EPS constants) and the viscous glass act on the grains while they are
    poured and settle, as they do in a cell filled by pouring (engines/pour.py); the
    grains come to rest against the glass, looser than without it. None (default): true
    for a glass law with static friction, false for glass.law "none" (the Scene resolves it).
    """

    #: deep enough that a rigid N = 15 rod from H0 = 0.15 m stops above the floor and its
    #: wake does not reach it (docs/study.md, "The default model")
    depth_m: float = 0.40
    seed: int = 0
    #: relative standard deviation of the EPS diameter (study: 0.1 mm / 4.7 mm)
    dispersity: float = 0.02
    #: Coulomb friction between EPS spheres while the bed is poured and settles
    deposition_friction: float = 0.5
    target_phi: float | None = None
    pour_glass: bool | None = None
    #: an npz bed file to use instead of generating one ("pymgran run --bed")
    file: str | None = None

    def __post_init__(self):
        check_range("bed.depth_m", self.depth_m, 0.01, 5.0, lo_open=False)
        check_int("bed.seed", self.seed, 0, 2**32 - 1)
        check_range("bed.dispersity", self.dispersity, 0.0, 0.2, lo_open=False)
        check_range("bed.deposition_friction", self.deposition_friction, 0.0, 5.0, lo_open=False)
        if self.target_phi is not None:
            check_range("bed.target_phi", self.target_phi, 0.0, 0.9069)
        if self.pour_glass is not None and not isinstance(self.pour_glass, bool):
            raise SceneError(f"bed.pour_glass must be true, false or null, got {self.pour_glass!r}")
        if self.file is not None and not isinstance(self.file, str):
            raise SceneError(f"bed.file must be a path string, got {self.file!r}")


@dataclass(frozen=True)
class Intruder:
    """What is dropped. A jet is rows x columns loose beads; ``n`` is then
    rows * columns, and a jet given only ``n`` is an n x 1 column."""

    kind: str = "rigid"
    n: int = 15
    rows: int | None = None
    columns: int | None = None
    #: eps | steel | magnet; None takes the study's (rigid, jet: steel; flexible: magnet)
    material: str | None = None
    #: the rigid rod's mass per bead, steel plus epoxy putty: the study doses the
    #: putty so that the rod weighs the flexible rod of the same N (0.48 g per bead)
    rigid_bead_mass_kg: float = 0.48e-3
    #: initial tilt from the vertical, degrees (positive: tip to the right)
    tilt_deg: float = 0.0
    #: lateral offset of the release point from the cell's centre line, m
    offset_m: float = 0.0
    #: flexible rods: damping of each rotary spring as a fraction of critical.
    #: No measured value exists for magnet chains; 0.3 damps a bent rod's
    #: spring-back within a few oscillations, as the study's films suggest.
    joint_damping_ratio: float = 0.3
    #: jets: how the beads leave the rail. "touching": one collinear block, every bead
    #: with the same velocity; "gapped": every bead with its own glass damping falls
    #: from the rail, so gaps open in the fall (intruder.gapped_jet_release)
    jet_release: str = "touching"
    #: gapped: relative spread s of the per-bead glass damping, beta_i = beta (1 + s xi_i),
    #: xi_i ~ N(0, 1) clipped at 3 sigma; source: 0.1 mm diameter tolerance / 0.3 mm glass
    #: clearance (the study), beta taken inversely proportional to the clearance (an assumption)
    jet_beta_spread: float = 0.33
    #: gapped: full width of each bead's lateral jitter, uniform in +-jitter/2, m; source: the
    #: cell's 0.3 mm clearance (5.0 mm gap - 4.7 mm beads) taken as the rail's play (an assumption)
    jet_lateral_jitter_m: float = 0.3e-3
    #: gapped: seed of the damping spread and the jitter; None takes bed.seed
    release_seed: int | None = None
    JET_RELEASES = ("touching", "gapped")  # not a field (no annotation)

    def __post_init__(self):
        if self.kind not in INTRUDER_KINDS:
            raise SceneError(f"intruder.kind must be one of {', '.join(INTRUDER_KINDS)}, got {self.kind!r}")
        set_ = lambda k, v: object.__setattr__(self, k, v)  # normalise the frozen record
        if self.kind == "jet":
            if self.rows is None and self.columns is None:
                set_("rows", check_int("intruder.n", self.n, 1, 10000))
                set_("columns", 1)
            rows = check_int("intruder.rows", 1 if self.rows is None else self.rows, 1, 1000)
            cols = check_int("intruder.columns", 1 if self.columns is None else self.columns, 1, 100)
            set_("rows", rows)
            set_("columns", cols)
            set_("n", rows * cols)
        else:
            set_("n", check_int("intruder.n", self.n, 1, 1000))
            if self.rows is not None or self.columns is not None:
                raise SceneError(f"intruder.rows and intruder.columns are for jets only, not for {self.kind!r} rods")
        if self.material is None:
            set_("material", DEFAULT_MATERIAL[self.kind])
        if self.material not in ("eps", "steel", "magnet"):
            raise SceneError(f"intruder.material must be one of eps, steel, magnet, got {self.material!r}")
        check_range("intruder.rigid_bead_mass_kg", self.rigid_bead_mass_kg, 0.0, 1.0)
        check_range("intruder.tilt_deg", self.tilt_deg, -90.0, 90.0, lo_open=False)
        check_range("intruder.offset_m", self.offset_m, -5.0, 5.0, lo_open=False)
        check_range("intruder.joint_damping_ratio", self.joint_damping_ratio, 0.0, 10.0, lo_open=False)
        if self.jet_release not in self.JET_RELEASES:
            raise SceneError(
                f"intruder.jet_release must be one of {', '.join(self.JET_RELEASES)}, got {self.jet_release!r}"
            )
        # s <= 1/3 keeps every beta_i = beta (1 + s xi_i) >= 0 at the 3 sigma clip
        check_range("intruder.jet_beta_spread", self.jet_beta_spread, 0.0, 1.0 / 3.0, lo_open=False)
        check_range("intruder.jet_lateral_jitter_m", self.jet_lateral_jitter_m, 0.0, 1e-3, lo_open=False)
        if self.release_seed is not None:
            check_int("intruder.release_seed", self.release_seed, 0, 2**32 - 1)
        if self.kind != "jet":
            defaults = type(self).__dataclass_fields__
            for name in ("jet_release", "jet_beta_spread", "jet_lateral_jitter_m", "release_seed"):
                if getattr(self, name) != defaults[name].default:
                    raise SceneError(
                        f"intruder.{name} is for jets only (kind 'jet'), not for {self.kind!r} rods; "
                        f"leave it at {defaults[name].default!r}"
                    )


@dataclass(frozen=True)
class Drop:
    #: release height of the intruder's lowest point above the bed's free surface, m
    h0_m: float = 0.15
    gravity_m_s2: float = 9.81

    def __post_init__(self):
        check_range("drop.h0_m", self.h0_m, 0.0, 10.0, lo_open=False)
        check_range("drop.gravity_m_s2", self.gravity_m_s2, 0.0, 100.0)


@dataclass(frozen=True)
class RunControl:
    """When a run stops and how often it is sampled.

    Rest: the bed rings and a stopped bead jiggles at mm/s for a long time, so
    rest is judged by displacement over a window, not by a speed threshold: the
    intruder is at rest when no bead of it has moved more than
    ``rest_displacement_m`` over the last ``rest_window_s``, i.e. its mean speed
    over the window is below rest_displacement_m / rest_window_s (default
    5e-6 m / 0.05 s = 1e-4 m/s: a bead creeping at 0.3 mm/s is not at rest). The
    window is short because the glass's static friction holds a stopped intruder:
    runs continued past such a stop move on by micrometres (docs/performance.md,
    "Rest without waiting").
    """

    t_max_s: float = 2.0
    sample_hz: float = 1000.0
    stop_at_rest: bool = True
    rest_window_s: float = 0.05
    rest_displacement_m: float = 5e-6

    def __post_init__(self):
        check_range("run.t_max_s", self.t_max_s, 0.0, 1000.0)
        check_range("run.sample_hz", self.sample_hz, 0.0, 1e6)
        check_range("run.rest_window_s", self.rest_window_s, 0.0, 100.0)
        check_range("run.rest_displacement_m", self.rest_displacement_m, 0.0, 1.0)
        if not isinstance(self.stop_at_rest, bool):
            raise SceneError(f"run.stop_at_rest must be true or false, got {self.stop_at_rest!r}")


@dataclass(frozen=True)
class Scene:
    #: None: the materials calibrated for the scene's glass law (the default law's if it has
    #: none) and its engine (default_materials): each engine has its own calibration
    materials: Materials | None = None
    cell: Cell = field(default_factory=Cell)
    glass: Glass = field(default_factory=Glass)
    bed: Bed = field(default_factory=Bed)
    intruder: Intruder = field(default_factory=Intruder)
    drop: Drop = field(default_factory=Drop)
    run: RunControl = field(default_factory=RunControl)
    engine: str = "pymunk"
    pymunk: PymunkNumerics = field(default_factory=PymunkNumerics)
    reference: ReferenceNumerics = field(default_factory=ReferenceNumerics)
    skip: Skipping = field(default_factory=Skipping)

    def __post_init__(self):
        if not isinstance(self.engine, str) or self.engine not in ENGINES:  # engines.REGISTRY: names only
            raise SceneError(f"engine must be one of {', '.join(ENGINES)}, got {self.engine!r}")
        if self.materials is None:
            object.__setattr__(self, "materials", default_materials(_calibrated_law(self.glass.law), self.engine))
        if self.bed.depth_m + self.drop.h0_m + self.intruder_height_m() > self.cell.height_m:
            raise SceneError(
                f"bed.depth_m + drop.h0_m + intruder height must fit in cell.height_m = "
                f"{self.cell.height_m:g} m, got {self.bed.depth_m:g} + {self.drop.h0_m:g} + "
                f"{self.intruder_height_m():.3g} m"
            )
        half = 0.5 * self.cell.width_m - self.intruder_width_m() / 2 - self.materials.eps.diameter_m
        if abs(self.intruder.offset_m) > half:
            raise SceneError(
                f"intruder.offset_m must be in [{-half:.4g}, {half:.4g}] m for this cell and "
                f"intruder, got {self.intruder.offset_m!r}"
            )
        if self.cell.width_m < 4 * self.materials.eps.diameter_m:
            raise SceneError("cell.width_m must be at least 4 EPS diameters")
        if self.bed.pour_glass is None:
            object.__setattr__(self, "bed", dataclasses.replace(self.bed, pour_glass=default_pour(self.glass.law)))
        if self.bed.pour_glass and self.glass.law == "none":
            static = " or ".join(repr(n) for n in GLASS_LAWS if n != "none")
            raise SceneError(f"bed.pour_glass needs a glass law with static friction ({static}), got glass.law 'none'")

    # -- derived, engine-neutral -------------------------------------------
    @property
    def intruder_material(self) -> Material:
        return self.materials.by_name(self.intruder.material)

    def intruder_width_m(self) -> float:
        d = self.intruder_material.diameter_m
        if self.intruder.kind == "jet":
            return self.intruder.columns * d
        tilt = math.radians(abs(self.intruder.tilt_deg))
        return d + (self.intruder.n - 1) * d * math.sin(tilt)

    def intruder_height_m(self) -> float:
        d = self.intruder_material.diameter_m
        if self.intruder.kind == "jet":
            return self.intruder.rows * d
        return d + (self.intruder.n - 1) * d * math.cos(math.radians(self.intruder.tilt_deg))

    @property
    def name(self) -> str:
        i = self.intruder
        what = f"jet{i.rows}x{i.columns}" if i.kind == "jet" else f"{i.kind}{i.n}"
        return f"{what}_h{self.drop.h0_m * 100:g}cm_seed{self.bed.seed}_{self.engine}"

    # -- JSON ------------------------------------------------------------------
    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    def hash(self) -> str:
        return hashlib.sha256(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, data: Any) -> "Scene":
        return _build(cls, data, "scene")

    @classmethod
    def from_json(cls, text: str) -> "Scene":
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise SceneError(f"scene file is not valid JSON: {exc}") from None
        return cls.from_dict(data)

    @classmethod
    def load(cls, path) -> "Scene":
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise SceneError(f"scene file {path}: {exc.strerror or exc}") from None
        except UnicodeDecodeError:
            raise SceneError(f"scene file {path} is not UTF-8 text") from None
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise SceneError(f"scene file {path} is not valid JSON: {exc}") from None
        try:
            return cls.from_dict(data)
        except SceneError as exc:
            raise SceneError(f"scene file {path}: {exc}") from None

    def replace(self, **sections) -> "Scene":
        """This scene with whole sections replaced; a new glass law without a new bed, on a bed
        poured as the old law's default, takes the new law's own pour (Bed.pour_glass None)."""
        if "glass" in sections and "bed" not in sections:
            pour = law_pour(self.bed.pour_glass, self.glass.law, sections["glass"].law)
            sections["bed"] = dataclasses.replace(self.bed, pour_glass=pour)
        return dataclasses.replace(self, **sections)

    def with_glass_calibration(self, old_law: str, old_engine: str | None = None) -> "Scene":
        """This scene with the constants calibrated for its glass law and engine, if its
        materials still hold the ones calibrated for ``old_law`` and ``old_engine`` (None: for
        ``old_law`` and whichever engine's constants they hold, its own engine's first); a
        user's own constants, or a law without a calibration, are kept."""
        new = load_calibration(self.glass.law, engine=self.engine)
        if new is None or load_calibration(old_law) is None:
            return self
        names = ("eps", "steel", "magnet")

        def held(engine):
            old = load_calibration(old_law, engine=engine)
            return all(getattr(getattr(self.materials, m), f) == v for m in names for f, v in old.get(m, {}).items())

        engines = [old_engine] if old_engine is not None else [self.engine, *(e for e in ENGINES if e != self.engine)]
        old_engine = next((e for e in engines if held(e)), None)
        if old_engine is None or (old_law, old_engine) == (self.glass.law, self.engine):
            return self
        old = load_calibration(old_law, engine=old_engine)
        calibrated = default_materials(self.glass.law, self.engine)
        mats = {}
        for m in names:
            keys = set(old.get(m, {})) | set(new.get(m, {}))
            mats[m] = dataclasses.replace(
                getattr(self.materials, m), **{f: getattr(getattr(calibrated, m), f) for f in keys}
            )
        return self.replace(materials=Materials(**mats))


def _build(cls, data, where: str):
    """Build a (nested) dataclass from plain data, refusing unknown keys."""
    if not isinstance(data, dict):
        raise SceneError(f"{where} must be a JSON object, got {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise SceneError(f"{where} has unknown field(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(known)}")
    kwargs = {}
    for name, f in known.items():
        if name not in data:
            continue
        value = data[name]
        sub = _SECTIONS.get((cls, name))
        if sub is Materials:
            glass = data.get("glass")
            law = _calibrated_law(glass.get("law", Glass.law) if isinstance(glass, dict) else Glass.law)
            value = _build_materials(
                value, f"{where}.{name}", default_materials(law, str(data.get("engine", "pymunk")))
            )
        elif sub is not None:
            value = _build(sub, value, f"{where}.{name}")
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except TypeError as exc:
        raise SceneError(f"{where}: {exc}") from None


def default_pour(law: str) -> bool:
    """The pour a glass law takes when bed.pour_glass is None: the glass pour under a law with
    static friction, the plain one under "none" (whose glass has none to act in the pour)."""
    return law != "none"


def law_pour(pour_glass: bool | None, old_law: str, new_law: str) -> bool | None:
    """bed.pour_glass once the glass law goes from old_law to new_law: a bed poured as the old
    law's default takes the new law's own (None, which the Scene resolves); a chosen pour stays.
    Shared by Scene.replace, the CLI's --glass, api.scene and a sweep's glass.law axis."""
    return None if new_law != old_law and pour_glass == default_pour(old_law) else pour_glass


def _calibrated_law(law) -> str:
    """law if it is a glass law with calibrated constants, else the default law (whose
    constants a scene of an uncalibrated law starts from; a bad law is Glass's to refuse)."""
    try:
        return law if load_calibration(law) is not None else Glass.law
    except SceneError:
        return Glass.law


def _build_materials(data, where, defaults: Materials):
    """Materials from a scene file's section: each material's given fields over defaults'."""
    if not isinstance(data, dict):
        raise SceneError(f"{where} must be a JSON object")
    mats = {}
    for name in ("eps", "steel", "magnet"):
        base = dataclasses.asdict(getattr(defaults, name))
        given = data.get(name, {})
        if not isinstance(given, dict):
            raise SceneError(f"{where}.{name} must be a JSON object")
        unknown = sorted(set(given) - set(base))
        if unknown:
            raise SceneError(f"{where}.{name} has unknown field(s) {', '.join(map(repr, unknown))}")
        if given.get("name", name) != name:
            raise SceneError(f"{where}.{name}.name must be {name!r}, got {given['name']!r}")
        base.update(given)
        mats[name] = Material(**base)
    unknown = sorted(set(data) - {"eps", "steel", "magnet"})
    if unknown:
        raise SceneError(f"{where} has unknown material(s) {', '.join(map(repr, unknown))}")
    return Materials(**mats)


_SECTIONS = {
    (Scene, "materials"): Materials,
    (Scene, "cell"): Cell,
    (Scene, "glass"): Glass,
    (Scene, "bed"): Bed,
    (Scene, "intruder"): Intruder,
    (Scene, "drop"): Drop,
    (Scene, "run"): RunControl,
    (Scene, "pymunk"): PymunkNumerics,
    (Scene, "reference"): ReferenceNumerics,
    (Scene, "skip"): Skipping,
}

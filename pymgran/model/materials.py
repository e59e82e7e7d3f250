"""The three materials of the study, in SI units.

Numbers are those of the study:
- EPS spheres: d = 4.7 mm, density 31 kg/m^3 -> 1.69 mg, E = 5 MPa.
- Steel beads: d = 4.7 mm, 0.44 g, E = 200 GPa.
- NdFeB sphere magnets: d = 4.7 mm, 0.48 g; E = 160 GPa, Poisson 0.24, remanence 1.3 T.
Contact coefficients are typical values (the study gives none): restitution 0.5
(EPS) and 0.9 (steel, NdFeB), friction 0.5 and 0.3, 0.5 on glass; their sources
in docs/model.md.

The wall-damping coefficients beta (glass-wall friction, f = -beta v) are the
only constants fitted to the study; they are read from ``data/calibration.json``
(written by ``scenarios/calibrate.py``) so that no fitted number is pasted here.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, fields, replace
from importlib import resources
from pathlib import Path

from .errors import SceneError
from .errors import check_range as _check
from .glass import glass_law as _glass_law

#: Environment variable naming an alternative calibration file (tests use it).
CALIBRATION_ENV = "PYMGRAN_CALIBRATION"


@dataclass(frozen=True)
class Material:
    """One sphere material. Mass is per sphere. Contact coefficients are those of
    two spheres of this material; a mixed pair takes the geometric mean
    (mu_ab = sqrt(mu_a mu_b), e_ab = sqrt(e_a e_b)), which is what Chipmunk's
    product rule gives when each shape carries the square root."""

    name: str
    diameter_m: float
    mass_kg: float
    youngs_pa: float
    poisson: float
    #: coefficient of restitution of two spheres of this material (pymunk's elasticity)
    elasticity: float
    #: Coulomb friction coefficient between two spheres of this material
    friction: float
    #: glass-wall friction beta in f = -beta v, kg/s, per sphere
    wall_damping_kg_s: float
    #: Coulomb coefficient of this material on the glass plates (the Janssen glass law, scene.Glass)
    glass_friction: float = 0.5
    #: magnet remanence B_r in tesla (0 for non-magnetic materials)
    remanence_t: float = 0.0

    def __post_init__(self):
        p = f"materials.{self.name}"
        _check(f"{p}.diameter_m", self.diameter_m, 0, 1)
        _check(f"{p}.mass_kg", self.mass_kg, 0, 10)
        _check(f"{p}.youngs_pa", self.youngs_pa, 0, 1e13)
        _check(f"{p}.poisson", self.poisson, -1, 0.5, hi_open=True)
        _check(f"{p}.elasticity", self.elasticity, 0, 1, lo_open=False)
        _check(f"{p}.friction", self.friction, 0, 10, lo_open=False)
        _check(f"{p}.wall_damping_kg_s", self.wall_damping_kg_s, 0, 1e3, lo_open=False)
        _check(f"{p}.glass_friction", self.glass_friction, 0, 10, lo_open=False)
        _check(f"{p}.remanence_t", self.remanence_t, 0, 2, lo_open=False)

    @property
    def radius_m(self) -> float:
        return 0.5 * self.diameter_m


@dataclass(frozen=True)
class Materials:
    eps: Material
    steel: Material
    magnet: Material

    def by_name(self, name: str) -> Material:
        if name not in ("eps", "steel", "magnet"):
            raise SceneError(f"material must be one of eps, steel, magnet, got {name!r}")
        return getattr(self, name)


def calibration_path() -> Path:
    env = os.environ.get(CALIBRATION_ENV)
    if env:
        return Path(env)
    return Path(str(resources.files("pymgran.model") / "data" / "calibration.json"))


def load_calibration(glass_law: str, path: Path | None = None, engine: str | None = None) -> dict | None:
    """The calibrated material overrides for one glass law ({material: {field: value}}),
    or None when the calibration file has none for that law. The law must be one of
    glass.GLASS_LAWS (SceneError naming them otherwise). engine: with that engine's own
    constants (the law's ``engines`` entry, e.g. the reference engine's beta) over the law's."""
    _glass_law(glass_law)
    path = calibration_path() if path is None else Path(path)
    try:
        laws = json.loads(Path(path).read_text())["glass_laws"]
        entry = laws.get(glass_law)
        if entry is None:
            return None
        out = {k: dict(v) for k, v in entry["materials"].items()}
        own = entry.get("engines", {}).get(engine, {}) if engine is not None else {}
        for k, v in own.get("materials", {}).items():
            out.setdefault(k, {}).update(v)
        return out
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SceneError(f"calibration file {path} is missing or malformed: {exc}") from None


def default_materials(glass_law: str = "janssen", engine: str = "pymunk") -> Materials:
    """The study's materials with the constants calibrated for ``glass_law`` and ``engine``
    applied (load_calibration; SceneError if that law has no calibration)."""
    base = dict(
        eps=Material("eps", 4.7e-3, 1.69e-6, 5.0e6, 0.3, elasticity=0.5, friction=0.5, wall_damping_kg_s=0.0),
        steel=Material("steel", 4.7e-3, 0.44e-3, 200e9, 0.3, elasticity=0.9, friction=0.3, wall_damping_kg_s=0.0),
        magnet=Material(
            "magnet", 4.7e-3, 0.48e-3, 160e9, 0.24, elasticity=0.9, friction=0.3, wall_damping_kg_s=0.0, remanence_t=1.3
        ),
    )
    known = {f.name for f in fields(Material)}
    calibrated = load_calibration(glass_law, engine=engine)
    if calibrated is None:
        raise SceneError(f"calibration file {calibration_path()} has no constants for glass law {glass_law!r}")
    for name, overrides in calibrated.items():
        if name not in base:
            raise SceneError(f"calibration names unknown material {name!r}")
        bad = set(overrides) - known
        if bad:
            raise SceneError(f"calibration for {name} has unknown fields {sorted(bad)}")
        base[name] = replace(base[name], **overrides)
    return Materials(**base)

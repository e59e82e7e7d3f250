"""How the engines step a Scene: pymunk's and the reference's numerics, and the
work a scene skips. Engine settings only: what is simulated is in scene.py."""

from __future__ import annotations

from dataclasses import dataclass, field

from .errors import SceneError, check_int, check_range


@dataclass(frozen=True)
class PymunkNumerics:
    """Chipmunk settings, scaled to a world of millimetre beads in metres.

    Chipmunk's defaults were made for pixel worlds: collision_slop = 0.1 would
    be 20 bead radii here. The slop is set to a small fraction of the bead
    radius.

    dt and iterations: the default (60, 1e-4 s) is the accurate setting for a
    0.44 g bead driving 1.7 mg grains; ``fast()`` (30, 2.5e-4 s) is for previews
    (docs/model.md has the measurements).

    dt_s = None (default): dt = min(1e-4 s, step_travel x R / v_impact), so that the
    intruder moves at most ``step_travel`` (7.5 %) of its bead radius per step.
    """

    dt_s: float | None = None
    step_travel: float = 0.075
    iterations: int = 60
    collision_slop_m: float = 2e-5
    #: fraction of overlap left uncorrected after one second (Chipmunk's collision_bias)
    collision_bias: float = 1e-3
    #: fraction of a flexible rod's joint error left after one second (Chipmunk's
    #: error_bias). Its default 0.0018 lets a pivot's two anchors open to 3.6 % of a
    #: bead diameter in a 2 m drop at 1e-4 s; 1e-150 (the error corrected as fast as
    #: Chipmunk allows): 2.0 % (map bed, guard.chain_drift at every step)
    joint_error_bias: float = 1e-150
    #: broad phase: Chipmunk's spatial hash (faster for many equal discs) or its AABB tree
    spatial_hash: bool = True

    def __post_init__(self):
        if self.dt_s is not None:
            check_range("pymunk.dt_s", self.dt_s, 0.0, 0.01)
        check_range("pymunk.step_travel", self.step_travel, 0.0, 1.0)
        check_int("pymunk.iterations", self.iterations, 1, 10000)
        check_range("pymunk.collision_slop_m", self.collision_slop_m, 0.0, 1e-3, lo_open=False)
        check_range("pymunk.collision_bias", self.collision_bias, 0.0, 1.0, hi_open=True)
        check_range("pymunk.joint_error_bias", self.joint_error_bias, 0.0, 1.0, hi_open=True)
        if not isinstance(self.spatial_hash, bool):
            raise SceneError(f"pymunk.spatial_hash must be true or false, got {self.spatial_hash!r}")

    @classmethod
    def fast(cls) -> "PymunkNumerics":
        """The preview setting: 2.5e-4 s, 30 iterations (about 5x cheaper; a single
        bead goes ~40 % deeper than the converged answer)."""
        return cls(dt_s=2.5e-4, iterations=30)

    @classmethod
    def parse(cls, text: str) -> "PymunkNumerics":
        """'DT/ITERATIONS' (e.g. '2.5e-4/60': the step in s, Chipmunk's iterations); the
        range checks name the bad part."""
        try:
            dt, it = str(text).split("/")
            dt, it = float(dt), int(it)
        except ValueError:
            raise SceneError(f"numerics must be DT/ITERATIONS (e.g. 2.5e-4/60), got {text!r}") from None
        return cls(dt_s=dt, iterations=it)

    def resolved_dt(self, bead_radius_m: float, impact_speed_m_s: float) -> float:
        """The time step a run uses (see the class docstring for dt_s = None)."""
        if self.dt_s is not None:
            return float(self.dt_s)
        v = abs(float(impact_speed_m_s))
        return PYMUNK_DT_MAX_S if v == 0 else min(PYMUNK_DT_MAX_S, self.step_travel * bead_radius_m / v)


#: the longest pymunk step of the automatic choice (PymunkNumerics.dt_s = None)
PYMUNK_DT_MAX_S = 1e-4


@dataclass(frozen=True)
class ReferenceNumerics:
    """Hertz / velocity-Verlet settings (engines/reference.py, material_map.py).

    dt_s = None picks dt from the contact pairs (each pair's Hertz contact time at its
    largest expected impact speed / steps_per_contact): with adaptive_dt, the stiffest
    pair that can come into contact within the next stretch of steps (a bead near a
    wall, two intruder beads near each other; engines/reference.py), else the stiffest
    the scene can produce. A dt_s is used as given, fixed; above the stability bound it
    is run with a warning.

    alpha_kg_s = None: the normal dashpot of each material pair is chosen so that
    a head-on binary collision at ``restitution_speed_m_s`` has the restitution
    the pymunk engine uses for that pair (one material description for both
    engines, see material_map.py); a number: this one alpha for every pair (the
    study's fitted-constant form).

    friction: Coulomb tangential friction (incremental tangential spring capped
    at mu F_n, mu the pair coefficient pymunk uses) with rotation of every disc.
    On by default, so that both engines run the same physics from one Scene (and
    a bed settled with friction stays put); false is a deliberate difference:
    the study's frictionless MD (no rotation, no tangential force), whose bed
    then relaxes from the frictional packing it was settled in.

    skin_m: Verlet-list skin; the list is rebuilt when a particle has moved
    skin_m / 2 since the last build.
    """

    dt_s: float | None = None
    steps_per_contact: int = 20
    alpha_kg_s: float | None = None
    restitution_speed_m_s: float = 1.0
    friction: bool = True
    skin_m: float = 5e-4
    #: (repr=False: the settled bed's cache key is the repr of these settings, and the bed
    #: settles at the fixed step whatever this says, reference_relax.settling_scene)
    adaptive_dt: bool = field(default=True, repr=False)

    def __post_init__(self):
        if self.dt_s is not None:
            check_range("reference.dt_s", self.dt_s, 0.0, 0.01)
        if not isinstance(self.adaptive_dt, bool):
            raise SceneError(f"reference.adaptive_dt must be true or false, got {self.adaptive_dt!r}")
        check_int("reference.steps_per_contact", self.steps_per_contact, 5, 10000)
        if self.alpha_kg_s is not None:
            check_range("reference.alpha_kg_s", self.alpha_kg_s, 0.0, 100.0, lo_open=False)
        check_range("reference.restitution_speed_m_s", self.restitution_speed_m_s, 0.0, 100.0)
        if not isinstance(self.friction, bool):
            raise SceneError(f"reference.friction must be true or false, got {self.friction!r}")
        check_range("reference.skin_m", self.skin_m, 0.0, 0.01)


@dataclass(frozen=True)
class Skipping:
    """Work a scene does not need, skipped (``pymgran run --no-skip`` turns it off).

    freeze_bed: bed grains the glass holds still are frozen (freezing.py): a grain
    slower than ``rest_speed_m_s`` whose contact and weight forces are below its
    glass friction limit by ``margin`` (|F + m g| <= (1 - margin) F_max; None: the
    engine's Engine.freeze_margin, pymunk 0.02, reference 0), with no body
    faster than ``mover_speed_m_s`` within ``skin_m`` of its surface, for
    ``freeze_after_s``, is made static (pymunk: a static body; reference: not
    integrated); it wakes when its load (held contacts plus live ones) exceeds F_max
    by ``wake_allowance`` L (its contact load) or a mover comes within the skin.
    Checked every ``check_interval_s`` (at least every step; the reference kernel
    also wakes a grain at F_max exactly, in the step its glass lets go). Under glass
    "none" nothing freezes.

    Off by default: the paired bias measurement (scenarios/freeze_bias.py) misses the
    criterion (|bias| within one standard error and below 2 %) for the single bead,
    and pymunk runs slower with it (docs/performance.md, "Bed freezing").

    static_far_bed: the far bed is static until reached (far_bed.py): every grain
    farther than ``far_reach_m`` from the intruder starts static, and wakes for good
    when an intruder bead or an awake grain faster than ``mover_speed_m_s`` comes
    within ``far_reach_m`` of it; checked every ``check_interval_s``. Excludes
    freeze_bed. Off by default: on the default bed the impact wakes the whole bed
    within 10 ms, so it saves nothing there, and the bead, flexible rod and jet stop
    ~3 % shallower (docs/performance.md, "The static far bed").
    """

    freeze_bed: bool = False
    rest_speed_m_s: float = 1e-5
    margin: float | None = None
    #: a frozen grain wakes when |F + m g| exceeds F_max by this fraction of its contact load L
    wake_allowance: float = 0.25
    #: a grain freezes after being a candidate for this long (s)
    freeze_after_s: float = 0.002
    #: bodies faster than this (m/s) wake the frozen grains within skin_m of them
    mover_speed_m_s: float = 1e-3
    skin_m: float = 0.0047
    check_interval_s: float = 1e-4
    static_far_bed: bool = False
    #: static_far_bed: a static grain wakes when a mover's surface comes this close to its own (m)
    far_reach_m: float = 0.02

    def __post_init__(self):
        for name in ("freeze_bed", "static_far_bed"):
            if not isinstance(getattr(self, name), bool):
                raise SceneError(f"skip.{name} must be true or false, got {getattr(self, name)!r}")
        if self.freeze_bed and self.static_far_bed:
            raise SceneError("skip.freeze_bed and skip.static_far_bed are two rules for one bed: turn one off")
        check_range("skip.far_reach_m", self.far_reach_m, 0.0, 1.0)
        check_range("skip.rest_speed_m_s", self.rest_speed_m_s, 0.0, 10.0, lo_open=False)
        if self.margin is not None:
            check_range("skip.margin", self.margin, 0.0, 1.0, lo_open=False, hi_open=True)
        check_range("skip.wake_allowance", self.wake_allowance, 0.0, 100.0, lo_open=False)
        check_range("skip.freeze_after_s", self.freeze_after_s, 0.0, 100.0, lo_open=False)
        check_range("skip.mover_speed_m_s", self.mover_speed_m_s, 0.0, 10.0, lo_open=False)
        check_range("skip.skin_m", self.skin_m, 0.0, 1.0, lo_open=False)
        check_range("skip.check_interval_s", self.check_interval_s, 0.0, 1.0)

    def check_steps(self, dt: float) -> int:
        """Steps of dt (s) between two freeze checks: check_interval_s / dt, at least 1."""
        return max(1, int(self.check_interval_s / dt + 1e-9))

    def freeze_after_checks(self, dt: float) -> int:
        """Consecutive checks a candidate waits before it freezes: freeze_after_s / the
        check interval, at least 1."""
        return max(1, int(round(self.freeze_after_s / (self.check_steps(dt) * dt))))

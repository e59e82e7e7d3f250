"""The one small interface both engines implement, and the engine-neutral State.

An engine turns a Scene (plus its settled bed) into its own world, advances it
by whole steps, and returns a State read in one batch call. Nothing outside
the engines touches pymunk or the reference integrator's arrays. The concrete
engines subclass Engine and are registered in engines/__init__.py; this module
imports none of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class State:
    """A snapshot. Intruder arrays are per bead (bead 0 = a rod's tip)."""

    t: float
    step: int
    intruder_pos: np.ndarray  # (k, 2) m
    intruder_vel: np.ndarray  # (k, 2) m/s
    bed_pos: np.ndarray | None = None  # (n, 2) m, only when asked for
    bed_vel: np.ndarray | None = None  # (n, 2) m/s, only when asked for
    #: (k,) rad, each intruder bead's body angle (a rigid rod's beads share one); the
    #: flexible-rod joint check needs it: a pivot sits at the beads' rim, not between centres
    intruder_angle: np.ndarray | None = None


@dataclass(frozen=True)
class IntruderForces:
    """The forces on the intruder's beads (bead 0 = a rod's tip), each the mean over the
    ``elapsed_s`` since the last read (total impulse / elapsed time), N.

    contact: (k, 2) N, what the bed grains, the walls and the other beads of a jet push
      each bead with (normal + tangential); a flexible rod's bonds are internal, not in it.
    contact_moment: (k,) N m, the moment of those contact forces about each bead's centre
      (tangential friction at its rim); a rod's torque about its centre of mass is
      sum_i (x_i - x_c) x contact_i + sum_i contact_moment_i (forces.torque_about).
    glass_viscous: (k, 2) N, the viscous glass friction -beta_i <v_i>, <v_i> the bead's mean
      velocity over the interval (its displacement / elapsed_s).
    glass_static: (k, 2) N, the static (Coulomb) glass friction. A rigid rod feels it as one
      body (a force and a torque, glass.py); they are shared over its beads as a rigid
      body's (forces.rigid_share): the beads' sum is the force, their torque the torque.
    With elapsed_s = 0 (no step since the last read) every array is NaN.
    """

    elapsed_s: float
    contact: np.ndarray
    contact_moment: np.ndarray
    glass_viscous: np.ndarray
    glass_static: np.ndarray

    @classmethod
    def from_impulses(cls, elapsed_s: float, contact_j, moment_j, static_j, beta, displacement) -> "IntruderForces":
        """From the impulses summed since the last read (N s, N m s), the beads' glass damping
        beta (k,) kg/s and their displacements (k, 2) m over the same time."""
        e = float(elapsed_s) if elapsed_s > 0 else math.nan
        return cls(
            float(elapsed_s),
            np.asarray(contact_j, float) / e,
            np.asarray(moment_j, float) / e,
            -np.asarray(beta, float)[:, None] * np.asarray(displacement, float) / e,
            np.asarray(static_j, float) / e,
        )


class Engine:
    """What every engine offers; the optional parts are declared here, off by default.

    Required: name, dt (s), time (s), steps, bed_count, step(n), state(bed); prepare_bed
    (the bed at rest under the engine's contacts, default as it is). dt is the clock
    step (time = steps dt); an engine may split a step into shorter ones (dt_range,
    integrator_steps).
    Optional: a known stability bound of dt (stability_bound, s; inf when the
    engine knows none); freezing bed grains (supports_freezing), for the rule of
    freezing.py: set_frozen, frozen, the bulk reads of the last step's contact
    forces (bed_loads, or contact_pairs when the engine does not compute the
    contacts between frozen grains), and a FreezeRule the engine calls every
    freeze_check_steps steps (attach_freezer); the forces on the intruder
    (supports_forces, record_forces, read_forces: off until record_forces(True),
    then summed every step, costless when off); the energy ledger
    (supports_energy_ledger, enable_energy_ledger, energy_ledger: off until
    enabled, then each step also books the energy the glass and the contacts
    remove)."""

    name: str = "engine"
    dt: float
    time: float
    steps: int
    bed_count: int
    #: True if the freezing part of this interface is implemented
    supports_freezing: bool = False
    #: True if the engine computes the contacts between two frozen grains (bed_loads is
    #: then complete); False: they are skipped, and contact_pairs gives the live ones
    computes_frozen_contacts: bool = False
    #: the freeze rule's margin below F_max when skip.margin is None: pymunk's frozen grains
    #: are checked only every check interval and its resting forces scatter, so they need one
    freeze_margin: float = 0.02
    #: True if the bed starts at rest, settled under this engine's own dynamics (the reference
    #: on a bed of reference_relax.settle_bed): its grains have been still since it settled,
    #: so the freeze rule may freeze the held ones at its first check
    bed_at_rest: bool = False
    #: largest stable dt, s (the reference engine's Hertz / bond bound; inf: none known)
    stability_bound: float = math.inf
    #: True if record_forces / read_forces are implemented (the ForceRecorder observer needs it)
    supports_forces: bool = False
    #: True if enable_energy_ledger / energy_ledger are implemented (observers/ledger.py)
    supports_energy_ledger: bool = False

    @property
    def dt_range(self) -> tuple[float, float]:
        """(shortest, longest) integrator step taken so far, s (an engine with a fixed step: (dt, dt))."""
        return (self.dt, self.dt)

    @property
    def integrator_steps(self) -> int:
        """The integrator's own steps so far (an engine that splits its steps: more than steps)."""
        return self.steps

    @classmethod
    def prepare_bed(cls, scene, bed, use_cache: bool = True):
        """The bed (bed.BedState) as this engine starts from it: at rest under its own
        contact law (engines.pour.get_bed returns it; default: the bed as it is)."""
        return bed

    def step(self, n: int = 1) -> None:
        """Advance n fixed steps of dt."""
        raise NotImplementedError

    def state(self, bed: bool = False) -> State:
        """Read the intruder (and, if asked, the bed) in one batch call."""
        raise NotImplementedError

    def _no_freezing(self):
        return NotImplementedError(f"the {self.name} engine cannot freeze bed grains (supports_freezing is False)")

    def set_frozen(self, mask: np.ndarray) -> None:
        """Freeze the bed grains where mask (bed_count,) is True (static: not moved, at
        rest), wake the others (dynamic, from rest)."""
        raise self._no_freezing()

    @property
    def frozen(self) -> np.ndarray:
        """(bed_count,) bool: the bed grains frozen now."""
        raise self._no_freezing()

    def bed_loads(self) -> tuple[np.ndarray, np.ndarray]:
        """(F (bed_count, 2) N, L (bed_count,) N): per bed grain the vector sum and the
        magnitude sum of the contact forces of the last step."""
        raise self._no_freezing()

    def contact_pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The last step's contacts as directed rows (i, j, f): f (k, 2) N the force on
        body i from body j; bed grains 0..bed_count-1, intruder bodies from bed_count
        on, j = -1 the walls."""
        raise self._no_freezing()

    _freezer = None
    _freeze_every = 1
    _since_check = 0

    def attach_freezer(self, rule, every_steps: int) -> None:
        """Call rule.check(self) after every every_steps steps (a freezing.FreezeRule;
        None detaches it). The engines' step(n) runs through freeze_chunks."""
        if not self.supports_freezing:
            raise self._no_freezing()
        self._freezer, self._freeze_every, self._since_check = rule, max(1, int(every_steps)), 0

    def freeze_chunks(self, n: int):
        """The chunk sizes step(n) advances by: n at once without a freeze rule, else
        pieces that end where the rule is due, which runs after each such piece."""
        if self._freezer is None:
            yield n
            return
        while n > 0:
            k = min(n, self._freeze_every - self._since_check)
            yield k
            n -= k
            self._since_check += k
            if self._since_check >= self._freeze_every:
                self._since_check = 0
                self._freezer.check(self)

    def record_forces(self, on: bool = True) -> None:
        """Start (on, from zero and the current time) or stop summing the intruder's forces every step."""
        raise NotImplementedError(f"the {self.name} engine cannot record forces (supports_forces is False)")

    def read_forces(self) -> IntruderForces:
        """The intruder's mean forces since the last read (or since record_forces(True)); restarts the sums."""
        raise NotImplementedError(f"the {self.name} engine cannot record forces (supports_forces is False)")

    def enable_energy_ledger(self) -> None:
        """From the next step on, book per step the energy the glass removes (viscous and
        static, bed and intruder apart) and what the contacts dissipate (costs nothing before)."""
        raise NotImplementedError(f"the {self.name} engine keeps no energy ledger (supports_energy_ledger is False)")

    def energy_ledger(self) -> dict:
        """The ledger since enable_energy_ledger, J: the sums glass_viscous_bed,
        glass_viscous_intruder, glass_static_bed, glass_static_intruder, contacts (dissipated);
        and at this instant spin_bed, spin_intruder (rotational kinetic energy that State's
        bead velocities do not carry) and elastic (energy stored in contacts and bonds; None
        where the engine has none to count)."""
        raise NotImplementedError(f"the {self.name} engine keeps no energy ledger (supports_energy_ledger is False)")

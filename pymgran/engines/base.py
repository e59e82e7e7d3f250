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
    intruder_pos: np.ndarray          # (k, 2) m
    intruder_vel: np.ndarray          # (k, 2) m/s
    bed_pos: np.ndarray | None = None  # (n, 2) m, only when asked for
    bed_vel: np.ndarray | None = None  # (n, 2) m/s, only when asked for
    #: (k,) rad, each intruder bead's body angle (a rigid rod's beads share one); the
    #: flexible-rod joint check needs it: a pivot sits at the beads' rim, not between centres
    intruder_angle: np.ndarray | None = None


class Engine:
    """What every engine offers; the optional parts are declared here, off by default.

    Required: name, dt (s), time (s), steps, bed_count, step(n), state(bed).
    Optional: a known stability bound of dt (stability_bound, s; inf when the
    engine knows none); freezing bed grains (supports_freezing), for the rule of
    freezing.py: set_frozen, frozen, the bulk reads of the last step's contact
    forces (bed_loads, or contact_pairs when the engine does not compute the
    contacts between frozen grains), and a FreezeRule the engine calls every
    freeze_check_steps steps (attach_freezer)."""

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
    #: largest stable dt, s (the reference engine's Hertz / bond bound; inf: none known)
    stability_bound: float = math.inf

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

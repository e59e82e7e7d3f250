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
    Optional: freezing bed grains (supports_freezing, set_frozen); a known
    stability bound of dt (stability_bound, s; inf when the engine knows none)."""

    name: str = "engine"
    dt: float
    time: float
    steps: int
    bed_count: int
    #: True if set_frozen is implemented (the BedFreezer observer is attached only then)
    supports_freezing: bool = False
    #: largest stable dt, s (the reference engine's Hertz / bond bound; inf: none known)
    stability_bound: float = math.inf

    def step(self, n: int = 1) -> None:
        """Advance n fixed steps of dt."""
        raise NotImplementedError

    def state(self, bed: bool = False) -> State:
        """Read the intruder (and, if asked, the bed) in one batch call."""
        raise NotImplementedError

    def set_frozen(self, mask: np.ndarray) -> None:
        """Freeze the bed grains where mask (bed_count,) is True, wake the others."""
        raise NotImplementedError(f"the {self.name} engine cannot freeze bed grains (supports_freezing is False)")

"""The one small interface both engines implement, and the engine-neutral State.

An engine turns a Scene (plus its settled bed) into its own world, advances it
by whole steps, and returns a State read in one batch call. Nothing outside
the engines touches pymunk or the reference integrator's arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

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


class Engine(Protocol):
    name: str
    dt: float
    time: float
    steps: int
    bed_count: int

    def step(self, n: int = 1) -> None:
        """Advance n fixed steps of dt."""

    def state(self, bed: bool = False) -> State:
        """Read the intruder (and, if asked, the bed) in one batch call."""


def make_engine(scene, bed, layout):
    """Build the engine the scene names (imported lazily: each pulls its own deps)."""
    if scene.engine == "pymunk":
        from .chipmunk import PymunkEngine
        return PymunkEngine(scene, bed, layout)
    if scene.engine == "reference":
        from .reference import ReferenceEngine
        return ReferenceEngine(scene, bed, layout)
    raise ValueError(f"unknown engine {scene.engine!r}")

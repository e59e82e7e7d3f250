"""Whether the disturbed bed reached the side walls or the floor (the cell, not the
bed, limited the result).

Reads the bed twice: at the run's first sample (t = 0, after any relaxation the
engine does before it) and once more at the end. A grain is *disturbed* when it
moved more than ``move_d`` (0.5) grain diameters between the two; the wall zone
is the grains whose surface starts within ``zone_d`` (2) diameters of a side
wall, the floor zone those within 2 diameters of the floor. d = the median
grain diameter.
"""

from __future__ import annotations

import numpy as np

from .base import Observer

#: every this many samples: never after the first (the runner samples every observer at t = 0)
_ONLY_AT_START = 2**62


class BedReach(Observer):
    needs_bed = True
    interval = _ONLY_AT_START

    def __init__(self, bed, zone_d: float = 2.0, move_d: float = 0.5):
        self.bed = bed
        self.zone_d = zone_d
        self.move_d = move_d
        self._engine = None
        self.start_pos: np.ndarray | None = None
        #: after finish: disturbed grains in the wall zone / the floor zone
        self.wall_moved = 0
        self.floor_moved = 0

    def start(self, engine, scene, layout):
        self._engine = engine

    def observe(self, state):
        if self.start_pos is None and state.bed_pos is not None:
            self.start_pos = np.array(state.bed_pos, dtype=float)
        return None

    def finish(self, state):
        if self.start_pos is None or not len(self.start_pos):
            return
        end = state.bed_pos if state.bed_pos is not None else self._engine.state(bed=True).bed_pos
        r = self.bed.radius
        d = 2 * float(np.median(r))
        xl, xr, yf = self.bed.walls
        p0 = self.start_pos
        moved = np.hypot(*(np.asarray(end) - p0).T) > self.move_d * d
        near_wall = (p0[:, 0] - r - xl < self.zone_d * d) | (xr - p0[:, 0] - r < self.zone_d * d)
        near_floor = p0[:, 1] - r - yf < self.zone_d * d
        self.wall_moved = int(np.sum(moved & near_wall))
        self.floor_moved = int(np.sum(moved & near_floor))

"""Whether the disturbed bed reached the side walls or the floor (the cell, not the
bed, limited the result).

Reads the bed twice: at the run's first sample (t = 0, after any relaxation the
engine does before it) and once more at the end. A grain *moved* when it moved more
than ``move_d`` (0.5) grain diameters between the two; the intruder's *disturbance*
is the moved grains joined to the intruder: those within one diameter of an intruder
bead's final surface, and every moved grain whose start lies within ``link_d`` (2.5)
diameters of one already in it (a chain of moved grains, single still grains bridged).
A moved grain the chain does not reach (a grain creeping at a wall far from the
intruder, as a bed settles further under a run's numerics) is not the intruder's. The
wall zone is the grains whose surface starts within ``zone_d`` (2) diameters of a side
wall, the floor zone those within 2 diameters of the floor; wall_moved / floor_moved
count the disturbance's grains in them. d = the median grain diameter.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from .base import Observer

#: every this many samples: never after the first (the runner samples every observer at t = 0)
_ONLY_AT_START = 2**62


class BedReach(Observer):
    needs_bed = True
    interval = _ONLY_AT_START

    def __init__(self, bed, zone_d: float = 2.0, move_d: float = 0.5, link_d: float = 2.5):
        self.bed = bed
        self.zone_d = zone_d
        self.move_d = move_d
        self.link_d = link_d
        self._engine = None
        self._intruder_radius = 0.0
        self.start_pos: np.ndarray | None = None
        #: after finish: disturbed grains in the wall zone / the floor zone
        self.wall_moved = 0
        self.floor_moved = 0

    def start(self, engine, scene, layout):
        self._engine = engine
        self._intruder_radius = float(np.max(layout.radius))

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
        moved &= disturbance(p0, np.asarray(end), moved, state.intruder_pos, self._intruder_radius + r, d, self.link_d)
        near_wall = (p0[:, 0] - r - xl < self.zone_d * d) | (xr - p0[:, 0] - r < self.zone_d * d)
        near_floor = p0[:, 1] - r - yf < self.zone_d * d
        self.wall_moved = int(np.sum(moved & near_wall))
        self.floor_moved = int(np.sum(moved & near_floor))


def disturbance(start, end, moved, intruder_pos, reach, d, link_d) -> np.ndarray:
    """The moved grains joined to the intruder (the module's docstring): seeds are the moved
    grains whose end position lies within reach + d of an intruder bead (reach: the intruder
    bead's plus the grain's radius, m); links join moved grains whose starts lie within
    link_d * d. Returns a mask over all grains."""
    idx = np.flatnonzero(moved)
    out = np.zeros(len(moved), dtype=bool)
    beads = np.reshape(np.asarray(intruder_pos, float), (-1, 2))
    if not len(idx) or not len(beads):
        return out
    gap = np.min(np.hypot(*(end[idx, None, :] - beads[None, :, :]).transpose(2, 0, 1)), axis=1)
    seed = gap <= np.broadcast_to(reach, moved.shape)[idx] + d
    if not seed.any():
        return out
    pairs = cKDTree(start[idx]).query_pairs(link_d * d, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(idx), len(idx)))
    _, label = connected_components(graph, directed=False)
    out[idx] = np.isin(label, label[seed])
    return out

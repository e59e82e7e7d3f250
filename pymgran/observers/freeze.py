"""Freeze the bed far from the intruder, wake it before the disturbance arrives.

Engine-neutral: this observer decides which grains are frozen and the engine's
``set_frozen(mask)`` carries it out (pymunk: static bodies; reference: grains
skipped by the force and integration kernels). The rule (Scene.skip):
- a moving grain is never frozen; a grain is frozen when it is slower than
  rest_speed and farther than 1.25 x active_radius from every intruder bead
  (the 1.25 is hysteresis, so that a grain does not flicker at the edge);
- a frozen grain wakes when an intruder bead is within active_radius of it, or
  when a grain moving faster than rest_speed is within 1.5 grain diameters.
Checked every check_interval_s; the intruder moves at most a few mm in that
time, far less than active_radius.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .base import Observer

HYSTERESIS = 1.25
TOUCH_DIAMETERS = 1.5


def freeze_decision(frozen, bed_pos, bed_vel, intruder_pos, active_radius, rest_speed, diameter):
    """New frozen mask from the current one and the state (pure function)."""
    dist, _ = cKDTree(intruder_pos).query(bed_pos)
    speed = np.hypot(bed_vel[:, 0], bed_vel[:, 1])
    moving = speed > rest_speed
    touched = np.zeros(len(bed_pos), dtype=bool)
    if moving.any():
        d, _ = cKDTree(bed_pos[moving]).query(bed_pos, distance_upper_bound=TOUCH_DIAMETERS * diameter)
        touched = np.isfinite(d)
    new = frozen & ~touched & (dist >= active_radius)
    new |= ~touched & (dist > HYSTERESIS * active_radius)
    return new


class BedFreezer(Observer):
    needs_bed = True

    def __init__(self, scene):
        sk = scene.skip
        self.active_radius = sk.active_radius_m
        self.rest_speed = sk.rest_speed_m_s
        self.diameter = scene.materials.eps.diameter_m
        self.interval = max(1, int(round(sk.check_interval_s * scene.run.sample_hz)))
        self.frozen = None
        self.engine = None
        #: largest number of active grains seen, and the frozen fraction over samples
        self.max_active = 0
        self._fractions = []

    def start(self, engine, scene, layout):
        self.engine = engine
        self.frozen = np.zeros(engine.bed_count, dtype=bool)

    def observe(self, state):
        if state.bed_pos is None or len(state.bed_pos) == 0:
            return None
        new = freeze_decision(self.frozen, state.bed_pos, state.bed_vel, state.intruder_pos,
                              self.active_radius, self.rest_speed, self.diameter)
        if not np.array_equal(new, self.frozen):
            self.engine.set_frozen(new)
            self.frozen = new
        self.max_active = max(self.max_active, int((~new).sum()))
        self._fractions.append(float(new.mean()))
        return None

    @property
    def mean_frozen_fraction(self) -> float:
        return float(np.mean(self._fractions)) if self._fractions else 0.0

"""Bed freezing in a run: attaches the scene's freeze rule to the engine and records it.

The rule (freezing.FreezeRule for skip.freeze_bed, far_bed.FarBedRule for
skip.static_far_bed) runs inside the engine's step loop, every
Scene.skip.check_interval_s (engines/base.py Engine.attach_freezer); this
observer only builds it at the start and, at every sample, records the number of
awake (not frozen) grains, for the frozen fraction of result.json and the
awake-grain count over time.
"""

from __future__ import annotations

import numpy as np

from ...model.glass import particle_limits
from ...physics.far_bed import FarBedRule
from ...physics.freezing import FreezeRule
from .base import Observer


class BedFreezer(Observer):
    needs_bed = False
    changes_engine = True  # frozen grains: the engine's motion is not the unfrozen run's

    def __init__(self, scene, bed):
        self.scene = scene
        self.bed_mass, self.bed_radius = np.asarray(bed.mass, float), np.asarray(bed.radius, float)
        self.interval = 1
        self.engine = None
        self.rule = None
        #: (t s, awake grains) at every sample, and the largest awake count
        self.awake = []
        self.max_active = 0

    def start(self, engine, scene, layout):
        self.engine = engine
        skip = self.scene.skip
        if skip.static_far_bed:
            self.rule = FarBedRule(skip, self.bed_radius, float(np.max(layout.radius)))
            self.rule.start(engine)
        else:
            const, coeff = particle_limits(self.scene, self.bed_mass, layout.bead_mass)
            nb = engine.bed_count
            self.rule = FreezeRule(
                skip,
                const[:nb],
                coeff[:nb],
                self.bed_mass,
                self.bed_radius,
                float(np.max(layout.radius)),
                self.scene.drop.gravity_m_s2,
                engine.dt,
            )
        engine.attach_freezer(self.rule, skip.check_steps(engine.dt))

    def observe(self, state):
        n = int((~self.engine.frozen).sum())
        self.awake.append((state.t, n))
        self.max_active = max(self.max_active, n)
        return None

    def finish(self, state):
        self.engine.attach_freezer(None, 1)

    @property
    def mean_frozen_fraction(self) -> float:
        nb = self.engine.bed_count if self.engine is not None else 0
        if not self.awake or nb == 0:
            return 0.0
        return float(1.0 - np.mean([a for _, a in self.awake]) / nb)

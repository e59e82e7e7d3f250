"""Records the forces on the intruder at every sample (engine.read_forces: the means
over the steps since the previous sample), for track.npz and track.csv's force columns."""

from __future__ import annotations

import numpy as np

from ...model.errors import SceneError
from .base import Observer

#: the IntruderForces arrays kept per sample, as named in track.npz
FIELDS = ("contact", "contact_moment", "glass_viscous", "glass_static")


class ForceRecorder(Observer):
    """Turns the engine's force tally on at the start and reads it at every sample; the
    first sample (t = 0, no step yet) is NaN. ``arrays()``: name -> (samples, k, ...) arrays."""

    def __init__(self):
        self._rows: dict[str, list] = {name: [] for name in FIELDS}

    def start(self, engine, scene, layout) -> None:
        if not engine.supports_forces:
            raise SceneError(f"forces: the {engine.name} engine cannot record them")
        self.engine = engine
        engine.record_forces(True)

    def observe(self, state):
        f = self.engine.read_forces()
        for name in FIELDS:
            self._rows[name].append(getattr(f, name))
        return None

    def arrays(self) -> dict:
        """contact, glass_viscous, glass_static (samples, k, 2) N; contact_moment (samples, k) N m."""
        return {name: np.stack(rows) for name, rows in self._rows.items()}

    def __len__(self) -> int:
        return len(self._rows["contact"])

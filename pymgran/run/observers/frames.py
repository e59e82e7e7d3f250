"""Frame capture: records the bed and the intruder at the camera rate for rendering.

Attached only when a video, montage or snapshots are asked for. Each frame is
the bead positions, streamed to ``RUN_DIR/states.npz`` (format, writer and
reader: :mod:`pymgran.run.states`); memory is one chunk of frames however long the
run, plus the full-rate intruder (8 bytes per bead and sample: 2 MB for a
125-bead jet over 2 s at 1000 Hz). The capture rate is ``sample_hz /
round(sample_hz / capture_hz)``, a whole fraction of the run's sample clock
(``scene.run.sample_hz``): a frame (bed and intruder) every that many samples,
the intruder alone at every sample (``intruder_t`` / ``intruder_delta_um``).
The observer is due at every sample and asks for the bed only at frame samples
(``needs_bed``). A run stopped by
an error or an interrupt still writes its frames, marked ``complete = False``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ...model.errors import SceneError
from ..states import KIND_CODES, StatesBuffer, StatesWriter
from .base import Observer

DEFAULT_CAPTURE_HZ = 1000.0


def capture_interval(sample_hz: float, capture_hz: float) -> int:
    """Samples of the run's clock between two frames."""
    if not capture_hz > 0:
        raise SceneError(f"capture rate must be > 0 Hz, got {capture_hz!r}")
    if capture_hz > sample_hz * (1 + 1e-9):
        raise SceneError(
            f"capture rate {capture_hz:g} Hz is above the run's sample rate {sample_hz:g} Hz; "
            f"raise the sample rate (--sample-hz) to capture faster"
        )
    return max(1, int(round(sample_hz / capture_hz)))


class FrameCapture(Observer):
    """Records frames for rendering (see module doc).

    path: the states file to stream to (``RUN_DIR/states.npz``), or None to
    keep the frames in memory (``record()``; small runs and tests only).
    bed: the run's BedState (grain radii, walls, free surface).
    """

    def __init__(self, path, bed, capture_hz: float = DEFAULT_CAPTURE_HZ):
        self.path = path
        self.bed = bed
        self.capture_hz = float(capture_hz)
        capture_interval(self.capture_hz, self.capture_hz)  # validates > 0
        self.interval = 1
        self.frame_every = 1
        self._calls = 0
        self.effective_hz = self.capture_hz
        self.writer = None
        self.wall_s = 0.0
        self.states_file = None

    def start(self, engine, scene, layout):
        sample_hz = scene.run.sample_hz
        self.frame_every = capture_interval(sample_hz, self.capture_hz)
        self.effective_hz = sample_hz / self.frame_every
        n_bed = len(self.bed)
        radius = np.concatenate([np.asarray(self.bed.radius, np.float32), np.asarray(layout.radius, np.float32)])
        kind = np.concatenate(
            [np.full(n_bed, KIND_CODES["bed"], np.uint8), np.full(layout.count, KIND_CODES[layout.kind], np.uint8)]
        )
        static = dict(
            radius=radius,
            kind=kind,
            n_bed=n_bed,
            intruder_kind=layout.kind,
            cell=tuple(self.bed.walls),
            surface_y=float(self.bed.surface_y),
            capture_hz=self.effective_hz,
            name=scene.name,
            seed=scene.bed.seed,
            scene_json=scene.to_json(),
        )
        self.writer = StatesBuffer(**static) if self.path is None else StatesWriter(self.path, **static)

    @property
    def needs_bed(self) -> bool:
        """The bed is read only for frames (the runner asks before each observe)."""
        return self._calls % self.frame_every == 0

    def observe(self, state):
        t0 = time.perf_counter()
        frame = self._calls % self.frame_every == 0
        self._calls += 1
        self.writer.append_intruder(state.t, state.intruder_pos)
        if not frame:
            self.wall_s += time.perf_counter() - t0
            return None
        bed_pos = state.bed_pos if state.bed_pos is not None else np.zeros((0, 2))
        self.writer.append(state.t, bed_pos, state.intruder_pos)
        self.wall_s += time.perf_counter() - t0
        return None

    @property
    def n_frames(self) -> int:
        return self.writer.n_frames if self.writer is not None else 0

    def finish(self, state):
        # finish runs in the runner's ``finally``: an exception on its way out
        # (StabilityError, KeyboardInterrupt) is visible here.
        exc = sys.exc_info()[0]
        if isinstance(self.writer, StatesWriter):
            t0 = time.perf_counter()
            self.states_file = self.writer.close(complete=exc is None, stopped_by="" if exc is None else exc.__name__)
            self.wall_s += time.perf_counter() - t0

    def record(self):
        """The captured frames as a renderable :class:`~pymgran.run.states.Record` (in-memory capture only)."""
        if isinstance(self.writer, StatesWriter):
            raise RuntimeError("frames were streamed to a file: load it with pymgran.run.states.load_states")
        if self.writer is None:
            raise RuntimeError("no frame was captured yet")
        return self.writer.record()

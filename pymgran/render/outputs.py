"""The rendered products of one run: MP4, frame-difference montage, snapshot strip.

From a recorded run only (a states file, :mod:`pymgran.run.states`, or anything
:func:`~.record.as_record` accepts); ``pymgran run`` and ``pymgran render RUN_DIR``
both end in :func:`render_outputs`.  One pass over the frames: in the fixed view
each frame is drawn over the last, redrawn only in the tiles where a bead moved
(:class:`~.raster.FixedFrames`), the montage's difference taken over those tiles
of the bare frame (fixed view only: subtracting frames of a moving window is
meaningless), the overlay drawn into the frame (its tiles redrawn next frame),
the frame converted to yuv420p where it changed and streamed to the encoder
(H.264, CRF 20, x264 preset ``ultrafast``), which encodes while the next frame
is drawn.  Every frame sent equals the straightforward drawing
(tests/render/test_render_fixed_frames.py).  Views: :mod:`.camera`; the snapshot
strip uses a fixed window around the intruder's path.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..run.states import States, load_states
from .camera import DEFAULT_PX_PER_MM, follow_views, impact_view, intruder_positions, snapshot_view
from .look import DEFAULT_LOOK, Look
from .montage import diff_step, difference_accumulate, montage_image, save_png, snapshot_strip
from .raster import FixedFrames, render_frame
from .record import as_record
from .text import draw_overlay
from .video import H264Stream, yuv420
from .view import view_at

__all__ = [
    "RenderOptions",
    "RenderReport",
    "render_outputs",
    "motion_end_index",
    "default_snapshot_times",
    "parse_times",
    "DEFAULT_PRESET",
    "DEFAULT_CRF",
    "DEFAULT_PX_PER_MM",
]

DEFAULT_PRESET = "ultrafast"
DEFAULT_CRF = 20


@dataclass
class RenderOptions:
    """How a run is rendered (the CLI's rendering flags)."""

    view: str = "fixed"  # "fixed" | "follow"
    px_per_mm: float = DEFAULT_PX_PER_MM
    fps: float = 30.0  # playback rate: 1000 Hz captured at 30 fps is ~33x slow motion
    crf: int = DEFAULT_CRF
    preset: str = DEFAULT_PRESET
    markers: bool = True  # tip grey / centre blue / tail red
    overlay: bool = True  # time stamp (ms) and 10 cm scale bar
    every: int = 1  # render every this many recorded frames
    snapshot_times: Sequence[float] | None = None  # s; None: evenly spread over the intruder's motion
    snapshot_count: int = 6
    #: montage: a change of a pixel between consecutive frames under this many
    #: grey levels (0-255) is not counted; it drops the sub-pixel jiggle of the
    #: resting bed so that the path and the flowing region stand out (0: count all)
    montage_threshold: float = 16.0
    look: Look = field(default_factory=lambda: DEFAULT_LOOK)

    def __post_init__(self):
        if self.view not in ("fixed", "follow"):
            raise ValueError(f"view must be 'fixed' or 'follow', got {self.view!r}")
        if not (math.isfinite(self.px_per_mm) and 0.05 <= self.px_per_mm <= 50):
            raise ValueError(f"px_per_mm must be in [0.05, 50], got {self.px_per_mm!r}")
        if not self.fps > 0:
            raise ValueError(f"fps must be > 0, got {self.fps!r}")
        if not 0 <= int(self.crf) <= 51:
            raise ValueError(f"crf must be in [0, 51], got {self.crf!r}")
        if int(self.every) < 1:
            raise ValueError(f"every must be >= 1, got {self.every!r}")
        if not 0 <= self.montage_threshold <= 255:
            raise ValueError(f"montage_threshold must be in [0, 255], got {self.montage_threshold!r}")
        if int(self.snapshot_count) < 1:
            raise ValueError(f"snapshot_count must be >= 1, got {self.snapshot_count!r}")


@dataclass
class RenderReport:
    """What :func:`render_outputs` wrote, and how long it took."""

    frames: int = 0
    width_px: int = 0
    height_px: int = 0
    video: str | None = None
    video_bytes: int = 0
    montage: str | None = None
    snapshots: str | None = None
    snapshot_times_s: list = field(default_factory=list)
    raster_s: float = 0.0  # drawing, montage step, overlay, yuv conversion, all frames
    encode_s: float = 0.0  # waiting on the encoder (pipe, ffmpeg's start and last frames)
    montage_s: float = 0.0  # the montage PNG after the frames (normalising, writing)
    snapshots_s: float = 0.0  # the snapshot strip (rendering its panels, writing)
    total_s: float = 0.0  # everything, from reading the record to the last PNG
    #: per-frame stages summed over the frames, s: bare frame, montage step, overlay, yuv, pipe
    frame_stages_s: dict = field(default_factory=dict)

    @property
    def ms_per_frame(self) -> float:
        """Rasterise + encode per video frame, ms."""
        return 1e3 * (self.raster_s + self.encode_s) / self.frames if self.frames else float("nan")

    def as_dict(self) -> dict:
        d = asdict(self)
        d["ms_per_frame"] = self.ms_per_frame
        return d

    def summary(self) -> str:
        parts = []
        if self.video:
            parts.append(
                f"video {self.video} ({self.frames} frames, {self.width_px}x{self.height_px}, "
                f"{self.video_bytes / 1e6:.2f} MB; {self.ms_per_frame:.2f} ms/frame: raster "
                f"{1e3 * self.raster_s / self.frames:.2f} + encode {1e3 * self.encode_s / self.frames:.2f})"
            )
        if self.montage:
            parts.append(f"montage {self.montage}")
        if self.snapshots:
            parts.append(f"snapshots {self.snapshots}")
        return "rendered " + ("; ".join(parts) if parts else "nothing") + f" in {self.total_s:.2f} s"


# --------------------------------------------------------------------------
# Snapshot times
# --------------------------------------------------------------------------


def motion_end_index(record, tol_m: float = 5e-4) -> int:
    """The first frame from which no intruder bead strays more than ``tol_m``
    from its final position (the last frame if it never settles)."""
    rec = as_record(record)
    ip = intruder_positions(rec)
    dev = np.max(np.linalg.norm(ip - ip[-1], axis=-1), axis=-1)
    moving = np.flatnonzero(~(dev <= tol_m))
    return int(min(moving[-1] + 1, rec.n_frames - 1)) if moving.size else 0


def default_snapshot_times(record, k: int = 6) -> list[float]:
    """``k`` times evenly spread from the first frame to the end of the intruder's motion."""
    rec = as_record(record)
    t0, t1 = float(rec.t[0]), float(rec.t[motion_end_index(rec)])
    if k == 1 or t1 <= t0:
        return [t1]
    return [float(x) for x in np.linspace(t0, t1, int(k))]


def parse_times(text: str) -> list[float]:
    """'0,0.05,0.1' (seconds) -> [0.0, 0.05, 0.1]."""
    try:
        times = [float(x) for x in str(text).replace(";", ",").split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"snapshot times must be comma-separated seconds like 0,0.05,0.1; got {text!r}") from None
    if not times or not all(math.isfinite(t) and t >= 0 for t in times):
        raise ValueError(f"snapshot times must be comma-separated seconds >= 0, got {text!r}")
    return times


# --------------------------------------------------------------------------
# The products
# --------------------------------------------------------------------------


def render_outputs(
    record, *, video=None, montage=None, snapshots=None, options: RenderOptions | None = None
) -> RenderReport:
    """Write the asked-for products of a recorded run; returns a :class:`RenderReport`.

    ``record``: a :class:`~pymgran.run.states.States`, a run folder or
    states file (memory-mapped), or anything ``as_record`` accepts.
    ``video``, ``montage``, ``snapshots``: output paths, or None to skip.
    """
    wall0 = time.perf_counter()
    opt = RenderOptions() if options is None else options
    look = opt.look
    if isinstance(record, (str, os.PathLike)) and (Path(record).is_dir() or str(record).endswith(".npz")):
        try:
            record = load_states(record)
        except ValueError:
            pass  # a plain record npz: as_record reads it
    rec = as_record(record.record if isinstance(record, States) else record)
    if rec.n_frames == 0:
        raise ValueError("the record has no frame")
    rep = RenderReport()
    fixed = impact_view(rec, opt.px_per_mm) if (video or montage) else None
    acc = None
    if video:
        views = follow_views(rec, opt.px_per_mm) if opt.view == "follow" else fixed
        vw0 = view_at(views, 0)
        H, W = vw0.height_px, vw0.width_px
        still = FixedFrames(rec, fixed, look) if opt.view == "fixed" else None
        acc = np.zeros((H, W), np.float32) if (montage is not None and still is not None) else None
        prev = np.zeros((H, W), np.float32)
        buf = np.empty(vw0.shape, np.uint8)
        yuv = np.empty(H * W * 3 // 2, np.uint8)
        clock = dict.fromkeys(("bare", "montage_step", "overlay", "yuv", "pipe"), 0.0)
        t_start = time.perf_counter()
        with H264Stream(video, W, H, opt.fps, crf=opt.crf, preset=opt.preset) as stream:
            for i in range(0, rec.n_frames, int(opt.every)):
                t0 = time.perf_counter()
                vw = view_at(views, i)
                touched = [] if still is not None else None
                if still is not None:  # redrawn where beads moved only; equal to render_frame's
                    img = still.frame(i)
                else:
                    img = render_frame(rec, i, vw, look, markers=False, overlay=False, out=buf)
                t1 = time.perf_counter()
                if acc is not None:  # the study's frame subtraction, on the bare frame
                    diff_step(img, prev, acc, i == 0, opt.montage_threshold, still.dirty, still.tile_px)
                t2 = time.perf_counter()
                if opt.overlay or opt.markers:  # drawn into the frame, redrawn under next time
                    mk = rec.markers_at(i) if (opt.markers and rec.markers) else None
                    draw_overlay(
                        img, vw, rec.t[i] if opt.overlay else None, mk, look, scalebar=opt.overlay, touched=touched
                    )
                t3 = time.perf_counter()
                if still is not None:
                    for rect in touched:
                        still.touch(*rect)
                    yuv420(img, yuv, still.changed(), still.tile_px)  # only where this frame differs
                else:
                    yuv420(img, yuv)
                t4 = time.perf_counter()
                stream.write(yuv)
                t5 = time.perf_counter()
                for k, dt in zip(clock, (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4)):
                    clock[k] += dt
        t_total = time.perf_counter() - t_start
        rep.frames, rep.width_px, rep.height_px = stream.frames, W, H
        rep.frame_stages_s = clock
        rep.raster_s = sum(v for k, v in clock.items() if k != "pipe")
        rep.encode_s = t_total - rep.raster_s  # the pipe, opening ffmpeg, its last frames at closing
        rep.video = os.fspath(video)
        rep.video_bytes = os.path.getsize(video)
    t_montage = time.perf_counter()
    if montage:
        if acc is None:
            acc = difference_accumulate(rec, fixed, look, capture_every=int(opt.every), threshold=opt.montage_threshold)
        rep.montage = save_png(montage, montage_image(acc, fixed, look))
    t_snap = time.perf_counter()
    rep.montage_s = t_snap - t_montage
    if snapshots:
        times = list(opt.snapshot_times) if opt.snapshot_times else default_snapshot_times(rec, opt.snapshot_count)
        t_max = float(rec.t[-1])
        half_frame = 0.5 * float(rec.t[1] - rec.t[0]) if rec.n_frames > 1 else 0.0
        late = [t for t in times if t > t_max + half_frame + 1e-12]
        if late:
            raise ValueError(
                f"snapshot time(s) {', '.join(f'{t:g}' for t in late)} s are after the last "
                f"recorded frame ({t_max:g} s)"
            )
        strip = snapshot_strip(rec, times, snapshot_view(rec, opt.px_per_mm), look, markers=opt.markers)
        rep.snapshots = save_png(snapshots, strip)
        rep.snapshot_times_s = [float(rec.t[rec.frame_index(t)]) for t in times]
    rep.total_s = time.perf_counter() - wall0
    rep.snapshots_s = rep.total_s - (t_snap - wall0)
    return rep

"""MP4 output of recorded runs (H.264, yuv420p) and probing, through imageio's ffmpeg plugin.

Frames are streamed one at a time to the ffmpeg process shipped with
``imageio-ffmpeg`` (memory bounded whatever the run length); :func:`probe`
reads a video's metadata and frame count through the same plugin's reader.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from .look import DEFAULT_LOOK, Look
from .camera import default_view
from .raster import render_frame
from .record import as_record
from .view import View, view_at

__all__ = ["write_mp4", "render_video", "iter_frames", "probe", "VideoInfo"]


def _prepare(frame, odd: str) -> np.ndarray:
    """uint8 (H, W, 3) C-contiguous with even H and W."""
    a = np.asarray(frame)
    if a.dtype != np.uint8:
        raise ValueError(f"frames must be uint8 images, got dtype {a.dtype}")
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"frames must have shape (H, W, 3), (H, W, 4) or (H, W), got {a.shape}")
    if a.shape[2] == 4:
        a = a[..., :3]
    h, w = a.shape[:2]
    if h < 2 or w < 2:
        raise ValueError(f"frames must be at least 2 x 2 pixels, got {h} x {w}")
    if h % 2 or w % 2:
        if odd == "pad":
            a = np.pad(a, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        else:
            a = a[: h - h % 2, : w - w % 2]
    return np.ascontiguousarray(a)


def write_mp4(
    path,
    frames: Iterable[np.ndarray],
    fps: float = 30,
    *,
    crf: int = 18,
    preset: str = "medium",
    odd: str = "pad",
) -> int:
    """Stream uint8 (H, W, 3) frames into an H.264 / yuv420p MP4; returns the frame count.

    Every frame must have the size of the first.  Odd sizes are made even by
    repeating the last row/column (``odd="pad"``) or dropping it
    (``odd="crop"``).  Grey (H, W) frames are expanded to RGB, an alpha
    channel is dropped.  ``crf`` is x264's constant rate factor (lower =
    better; 18 is visually lossless for these scenes).  Frames are consumed
    one at a time; nothing is opened until the first frame arrives, and an
    empty iterable raises ``ValueError``.
    """
    import imageio.v2 as iio2

    if odd not in ("pad", "crop"):
        raise ValueError(f"odd must be 'pad' or 'crop', got {odd!r}")
    fps = float(fps)
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    path = os.fspath(path)
    parent = os.path.dirname(os.path.abspath(path))
    os.makedirs(parent, exist_ok=True)
    writer = None
    shape0 = None
    n = 0
    try:
        for frame in frames:
            raw_shape = np.shape(frame)
            if shape0 is None:
                shape0 = raw_shape
            elif raw_shape != shape0:
                raise ValueError(f"frame {n} has shape {raw_shape}, the first frame had {shape0}")
            img = _prepare(frame, odd)
            if writer is None:
                writer = iio2.get_writer(
                    path,
                    format="FFMPEG",
                    mode="I",
                    fps=fps,
                    codec="libx264",
                    pixelformat="yuv420p",
                    macro_block_size=1,  # sizes are made even here; no rescaling
                    quality=None,
                    ffmpeg_params=["-crf", str(int(crf)), "-preset", str(preset)],
                    ffmpeg_log_level="error",
                )
            writer.append_data(img)
            n += 1
    finally:
        if writer is not None:
            writer.close()
    if n == 0:
        raise ValueError("write_mp4 got no frames")
    return n


def iter_frames(
    record,
    view=None,
    *,
    capture_every: int = 1,
    start: int = 0,
    stop: int | None = None,
    markers: bool = True,
    overlay: bool = True,
    look: Look | None = None,
    t0_s: float = 0.0,
    reuse_buffer: bool = False,
) -> Iterator[np.ndarray]:
    """Yield rendered frames ``start, start + capture_every, ...`` of a record.

    With ``reuse_buffer=True`` every yielded array is the same buffer,
    overwritten by the next frame (consume it before advancing).
    """
    rec = as_record(record)
    look = DEFAULT_LOOK if look is None else look
    step = int(capture_every)
    if step < 1:
        raise ValueError(f"capture_every must be >= 1, got {capture_every}")
    if view is None:
        view = default_view(rec)
    elif not isinstance(view, View):
        if not isinstance(view, Sequence) or len(view) != rec.n_frames:
            raise ValueError("view must be a View or one View per recorded frame")
    buf = None
    for i in range(int(start), rec.n_frames if stop is None else min(int(stop), rec.n_frames), step):
        vw = view_at(view, i)
        out = buf if (reuse_buffer and buf is not None and buf.shape == vw.shape) else None
        img = render_frame(rec, i, vw, look, markers=markers, overlay=overlay, t0_s=t0_s, out=out)
        if reuse_buffer:
            buf = img
        yield img


def render_video(
    record,
    path,
    view=None,
    capture_every: int = 1,
    fps: float = 30,
    markers: bool = True,
    look: Look | None = None,
    *,
    overlay: bool = True,
    t0_s: float = 0.0,
    start: int = 0,
    stop: int | None = None,
    crf: int = 18,
    preset: str = "medium",
) -> int:
    """Render every ``capture_every``-th recorded frame into an MP4; returns the frame count.

    ``record``: anything :func:`pymgran.render.record.as_record` accepts (a
    FrameRecord-like object, a dict, an ``.npz`` path).  ``view``: a fixed
    :class:`View`, one View per recorded frame (e.g. from
    :func:`pymgran.render.camera.follow`), or ``None`` for the whole cell.
    ``overlay``: time stamp (``t - t0_s`` in ms) and 10 cm scale bar;
    ``markers``: tip/centre/tail dots when the record has them.  At 1000
    recorded frames/s, ``fps=30`` plays ~33x slower than real time.
    """
    frames = iter_frames(
        record, view, capture_every=capture_every, start=start, stop=stop, markers=markers,
        overlay=overlay, look=look, t0_s=t0_s, reuse_buffer=True,
    )
    return write_mp4(path, frames, fps=fps, crf=crf, preset=preset)


@dataclass(frozen=True)
class VideoInfo:
    """What :func:`probe` reads from a video file."""

    duration_s: float | None
    n_frames: int | None
    codec: str | None
    width: int | None
    height: int | None
    fps: float | None
    pix_fmt: str | None

    def as_dict(self) -> dict:
        return asdict(self)


def probe(path) -> VideoInfo:
    """Duration (s), frame count, codec, size (px), fps and pixel format of a video file.

    From the ffmpeg plugin's reader: ``get_meta_data()`` (the stream header)
    and ``count_frames()`` (ffmpeg counts the packets; nothing is decoded).
    """
    import imageio.v2 as iio2

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(path)
    try:
        with iio2.get_reader(path, format="FFMPEG") as reader:
            meta = reader.get_meta_data()
            n_frames = reader.count_frames()
    except (OSError, RuntimeError, ValueError, IndexError) as exc:
        raise ValueError(f"ffmpeg could not read a video stream from {path}: {exc}") from None
    size = meta.get("size")
    width, height = (int(size[0]), int(size[1])) if size else (None, None)
    pix_fmt = meta.get("pix_fmt")
    return VideoInfo(duration_s=meta.get("duration"), n_frames=int(n_frames), codec=meta.get("codec"),
                     width=width, height=height, fps=meta.get("fps"),
                     pix_fmt=pix_fmt.split("(")[0] if pix_fmt else None)

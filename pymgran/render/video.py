"""MP4 output of recorded runs (H.264, yuv420p) and probing, through imageio's ffmpeg plugin.

Frames are streamed one at a time to the ffmpeg process shipped with
``imageio-ffmpeg`` (memory bounded whatever the run length); :func:`probe`
reads a video's metadata and frame count through the same plugin's reader.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass

import numba
import numpy as np

from .camera import default_view
from .look import DEFAULT_LOOK, Look
from .raster import render_frame
from .record import as_record
from .view import View, view_at

__all__ = ["write_mp4", "H264Stream", "yuv420", "render_video", "iter_frames", "probe", "VideoInfo"]


def _bt601(weights, scale: float, div: int) -> tuple[int, int, int]:
    return tuple(int(round(w * scale / 255 * 65536 / div)) for w in weights)


#: ITU-R BT.601 limited range ("TV"): Y = 16 + 219 (0.299 R + 0.587 G + 0.114 B) / 255, U and V
#: 128 + 224 (B - Y') / (1.772 255) and 128 + 224 (R - Y') / (1.402 255), in 16-bit fixed point
#: (U and V from the sums of 2 x 2 pixels), as ffmpeg's default RGB -> yuv420p conversion
_KY = _bt601((0.299, 0.587, 0.114), 219, 1)
_KU = _bt601((-0.168736, -0.331264, 0.5), 224, 4)
_KV = _bt601((0.5, -0.418688, -0.081312), 224, 4)


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _yuv420_nb(img2, out, tiles, tile, ky0, ky1, ky2, ku0, ku1, ku2, kv0, kv1, kv2):  # pragma: no cover
    H, W = img2.shape[0], img2.shape[1] // 3
    cw = W // 2
    uo = H * W
    vo = uo + (H // 2) * cw
    for ty in range(tiles.shape[0]):
        for tx in range(tiles.shape[1]):
            if not tiles[ty, tx]:
                continue
            c0, c1 = tx * tile, min((tx + 1) * tile, W)
            for r in range(ty * tile, min((ty + 1) * tile, H)):
                row = img2[r]
                o = r * W
                for c in range(c0, c1):
                    out[o + c] = np.uint8(
                        (
                            1081344
                            + np.int32(row[3 * c]) * ky0
                            + np.int32(row[3 * c + 1]) * ky1
                            + np.int32(row[3 * c + 2]) * ky2
                        )
                        >> 16
                    )
            for r in range(ty * tile, min((ty + 1) * tile, H), 2):
                a = img2[r]
                b = img2[r + 1]
                o = (r // 2) * cw
                for c in range(c0 // 2, c1 // 2):
                    j = 6 * c
                    sr = np.int32(a[j]) + np.int32(a[j + 3]) + np.int32(b[j]) + np.int32(b[j + 3])
                    sg = np.int32(a[j + 1]) + np.int32(a[j + 4]) + np.int32(b[j + 1]) + np.int32(b[j + 4])
                    sb = np.int32(a[j + 2]) + np.int32(a[j + 5]) + np.int32(b[j + 2]) + np.int32(b[j + 5])
                    out[uo + o + c] = np.uint8((8421376 + sr * ku0 + sg * ku1 + sb * ku2) >> 16)
                    out[vo + o + c] = np.uint8((8421376 + sr * kv0 + sg * kv1 + sb * kv2) >> 16)


def yuv420(
    img: np.ndarray, out: np.ndarray | None = None, tiles: np.ndarray | None = None, tile_px: int = 0
) -> np.ndarray:
    """A uint8 (H, W, 3) RGB image (even H and W) as planar yuv420p bytes (flat, H W 3 / 2):
    BT.601 limited range, chroma the mean of each 2 x 2 block.  With ``tiles`` (a mask of
    even ``tile_px`` square tiles) only those tiles of ``out`` are brought up to date."""
    H, W = img.shape[:2]
    if H % 2 or W % 2:
        raise ValueError(f"yuv420 needs even sizes, got {H} x {W}")
    if out is None:
        out = np.empty(H * W * 3 // 2, np.uint8)
    if tiles is None:
        tiles, tile_px = np.ones((1, 1), np.bool_), max(H, W)
    elif int(tile_px) < 2 or int(tile_px) % 2:
        raise ValueError(f"tile_px must be even and >= 2, got {tile_px!r}")
    _yuv420_nb(img.reshape(H, W * 3), out, tiles, int(tile_px), *_KY, *_KU, *_KV)
    return out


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


class H264Stream:
    """An H.264 / yuv420p MP4 fed planar yuv420p frames (:func:`yuv420`) through a pipe to the
    ffmpeg of ``imageio-ffmpeg`` (libx264 at ``crf`` and ``preset``), which encodes while the
    caller draws the next frame.  ``width_px`` and ``height_px`` must be even."""

    def __init__(
        self, path, width_px: int, height_px: int, fps: float = 30, *, crf: int = 18, preset: str = "medium"
    ) -> None:
        import imageio_ffmpeg

        fps = float(fps)
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        if width_px % 2 or height_px % 2 or width_px < 2 or height_px < 2:
            raise ValueError(f"width_px and height_px must be even and >= 2, got {width_px} x {height_px}")
        path = os.fspath(path)
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self.size = int(width_px) * int(height_px) * 3 // 2
        self.frames = 0
        self._gen = imageio_ffmpeg.write_frames(
            path,
            (int(width_px), int(height_px)),
            pix_fmt_in="yuv420p",
            pix_fmt_out="yuv420p",
            fps=fps,
            quality=None,
            codec="libx264",
            macro_block_size=1,
            ffmpeg_log_level="error",
            output_params=["-crf", str(int(crf)), "-preset", str(preset)],
        )
        self._gen.send(None)

    def write(self, yuv: np.ndarray) -> None:
        """One frame: flat uint8 yuv420p (``width_px height_px 3 / 2`` bytes), written before returning."""
        if yuv.dtype != np.uint8 or yuv.size != self.size or not yuv.flags.c_contiguous:
            raise ValueError(f"a frame must be {self.size} contiguous uint8 (yuv420p), got {yuv.dtype} {yuv.shape}")
        self._gen.send(yuv)
        self.frames += 1

    def close(self) -> None:
        self._gen.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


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
    one at a time (converted by :func:`yuv420`, sent to :class:`H264Stream`);
    nothing is opened until the first frame arrives, and an empty iterable
    raises ``ValueError``.
    """
    if odd not in ("pad", "crop"):
        raise ValueError(f"odd must be 'pad' or 'crop', got {odd!r}")
    if not float(fps) > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    stream = None
    shape0 = None
    buf = None
    try:
        for frame in frames:
            raw_shape = np.shape(frame)
            if shape0 is None:
                shape0 = raw_shape
            elif raw_shape != shape0:
                raise ValueError(f"frame {stream.frames} has shape {raw_shape}, the first frame had {shape0}")
            img = _prepare(frame, odd)
            if stream is None:
                stream = H264Stream(path, img.shape[1], img.shape[0], fps, crf=crf, preset=preset)
            buf = yuv420(img, buf)
            stream.write(buf)
    finally:
        if stream is not None:
            stream.close()
    if stream is None:
        raise ValueError("write_mp4 got no frames")
    return stream.frames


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
        record,
        view,
        capture_every=capture_every,
        start=start,
        stop=stop,
        markers=markers,
        overlay=overlay,
        look=look,
        t0_s=t0_s,
        reuse_buffer=True,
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
    return VideoInfo(
        duration_s=meta.get("duration"),
        n_frames=int(n_frames),
        codec=meta.get("codec"),
        width=width,
        height=height,
        fps=meta.get("fps"),
        pix_fmt=pix_fmt.split("(")[0] if pix_fmt else None,
    )

"""Still images of a recorded run: the frame-difference montage and the snapshot strip.

The montage is the study's frame subtraction: over consecutive rendered frames
``k`` it sums ``|g_k - g_(k-1)|`` per pixel, ``g`` the luma ``(77 R + 150 G +
29 B) >> 8`` (ITU-R 601 weights, grey levels 0..255), counting a change only if
it is at least ``threshold`` grey levels (render_outputs uses 16, which drops
the sub-pixel jiggle of the resting bed).  Shown dark = much change on white
(like the backlit frames), scaled by the 99.5th percentile and a gamma of 0.5.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numba
import numpy as np

from .camera import default_view
from .look import DEFAULT_LOOK, Look
from .raster import FixedFrames, render_frame
from .record import as_record
from .text import draw_overlay
from .view import View, view_at

__all__ = [
    "diff_step",
    "difference_accumulate",
    "normalise_montage",
    "montage_image",
    "difference_montage",
    "snapshot_strip",
    "save_png",
]


@numba.njit(cache=True, nogil=True, boundscheck=False)
def _diff_step_nb(img, prev, acc, first, thr, dirty, tile):  # pragma: no cover - jitted
    H, W = acc.shape
    for ty in range(dirty.shape[0]):
        for tx in range(dirty.shape[1]):
            if not dirty[ty, tx]:
                continue
            for r in range(ty * tile, min((ty + 1) * tile, H)):
                for c in range(tx * tile, min((tx + 1) * tile, W)):
                    g = np.float32(
                        (np.uint32(img[r, c, 0]) * 77 + np.uint32(img[r, c, 1]) * 150 + np.uint32(img[r, c, 2]) * 29)
                        >> 8
                    )
                    if not first:
                        d = abs(g - prev[r, c])
                        if d >= thr:
                            acc[r, c] += d
                    prev[r, c] = g


def diff_step(
    img: np.ndarray,
    prev: np.ndarray,
    acc: np.ndarray,
    first: bool,
    threshold: float = 0.0,
    dirty: np.ndarray | None = None,
    tile_px: int = 0,
) -> None:
    """One frame of the montage: ``acc += |g - prev|`` where that is ``>= threshold`` (not
    for the ``first`` frame), then ``prev = g``; ``img`` (H, W, 3) uint8, ``prev``/``acc`` (H, W) float32.
    ``dirty``: only the ``tile_px`` square tiles marked there (the others are unchanged since the last frame)."""
    if dirty is None or first:
        dirty, tile_px = np.ones((1, 1), np.bool_), max(acc.shape)
    _diff_step_nb(img, prev, acc, bool(first), np.float32(threshold), dirty, int(tile_px))


def _fixed_view(rec, view) -> View:
    if view is None:
        return default_view(rec)
    if not isinstance(view, View):
        raise ValueError(
            "difference_montage needs one fixed View (frame subtraction of a moving window is "
            "meaningless); got a sequence"
        )
    return view


def difference_accumulate(
    record,
    view: View | None = None,
    look: Look | None = None,
    *,
    capture_every: int = 1,
    start: int = 0,
    stop: int | None = None,
    threshold: float = 0.0,
) -> np.ndarray:
    """The montage's sum (grey levels, float32 (H, W)) over frames ``start, start +
    capture_every, ...`` rendered bare (beads and cell) in one fixed ``view``."""
    rec = as_record(record)
    look = DEFAULT_LOOK if look is None else look
    vw = _fixed_view(rec, view)
    step = int(capture_every)
    if step < 1:
        raise ValueError(f"capture_every must be >= 1, got {capture_every}")
    acc = np.zeros((vw.height_px, vw.width_px), np.float32)
    prev = np.zeros_like(acc)
    frames = FixedFrames(rec, vw, look)
    stop = rec.n_frames if stop is None else min(int(stop), rec.n_frames)
    for k, i in enumerate(range(int(start), stop, step)):
        diff_step(frames.frame(i), prev, acc, k == 0, threshold, frames.dirty, frames.tile_px)
    return acc


def normalise_montage(
    acc: np.ndarray,
    *,
    percentile: float = 99.5,
    gamma: float = 0.5,
    dark_on_light: bool = True,
) -> np.ndarray:
    """Map an accumulated difference to a uint8 RGB image for display.

    Values are divided by the ``percentile``-th percentile of the non-zero
    values (so a few saturated pixels do not wash out the faint fluidised
    region), clipped to 1 and raised to ``gamma`` (< 1 lifts faint changes).
    ``dark_on_light``: 0 change -> white, strong change -> black (default);
    else the reverse.  An all-zero input gives a blank image.
    """
    acc = np.asarray(acc, dtype=np.float32)
    if acc.ndim != 2:
        raise ValueError(f"acc must be 2-D, got shape {acc.shape}")
    nz = acc[acc > 0]
    if nz.size:
        scale = float(np.percentile(nz, percentile))
        norm = np.clip(acc / max(scale, 1e-12), 0.0, 1.0) ** float(gamma)
    else:
        norm = np.zeros_like(acc)
    val = 1.0 - norm if dark_on_light else norm
    g = np.rint(val * 255.0).astype(np.uint8)
    return np.repeat(g[..., None], 3, axis=2)


def montage_image(
    acc: np.ndarray,
    view: View,
    look: Look | None = None,
    *,
    percentile: float = 99.5,
    gamma: float = 0.5,
    dark_on_light: bool = True,
    scalebar: bool = True,
) -> np.ndarray:
    """:func:`normalise_montage` of ``acc``, with the scale bar of ``view`` (boxed in the background colour)."""
    img = normalise_montage(acc, percentile=percentile, gamma=gamma, dark_on_light=dark_on_light)
    if scalebar:
        look = DEFAULT_LOOK if look is None else look
        if not dark_on_light:
            look = look.with_(text=(235, 235, 235), text_box=(0, 0, 0))
        else:
            look = look.with_(text_box=(255, 255, 255))
        draw_overlay(img, view, None, None, look)
    return img


def difference_montage(
    record,
    view: View | None = None,
    look: Look | None = None,
    *,
    capture_every: int = 1,
    start: int = 0,
    stop: int | None = None,
    threshold: float = 0.0,
    percentile: float = 99.5,
    gamma: float = 0.5,
    dark_on_light: bool = True,
    scalebar: bool = False,
) -> np.ndarray:
    """The montage of a run as a uint8 (H, W, 3) image (:func:`difference_accumulate`
    then :func:`montage_image`); ``scalebar`` adds the 10 cm bar."""
    rec = as_record(record)
    vw = _fixed_view(rec, view)
    acc = difference_accumulate(rec, vw, look, capture_every=capture_every, start=start, stop=stop, threshold=threshold)
    return montage_image(
        acc, vw, look, percentile=percentile, gamma=gamma, dark_on_light=dark_on_light, scalebar=scalebar
    )


def snapshot_strip(
    record,
    times_s: Sequence[float],
    view=None,
    look: Look | None = None,
    *,
    markers: bool = True,
    t0_s: float = 0.0,
    gap_px: int = 4,
    gap_rgb=(255, 255, 255),
) -> np.ndarray:
    """Frames at the chosen times side by side, each with its time stamp.

    Each time picks the nearest recorded frame; the stamp shows that frame's
    ``t - t0_s``.  ``view``: a fixed View, one View per recorded frame (e.g.
    :func:`pymgran.render.camera.follow`) or ``None`` (the whole cell).  The
    scale bar is drawn on the first panel only.  Panels are separated by
    ``gap_px`` columns of ``gap_rgb``; panels of unequal height are padded at
    the bottom.
    """
    rec = as_record(record)
    look = DEFAULT_LOOK if look is None else look
    times = [float(t) for t in np.atleast_1d(np.asarray(times_s, dtype=np.float64))]
    if not times:
        raise ValueError("times_s is empty")
    if view is None:
        view = default_view(rec)
    panels = []
    for j, t in enumerate(times):
        i = rec.frame_index(t)
        vw = view_at(view, i)
        img = render_frame(rec, i, vw, look, markers=markers, overlay=False)  # beads + markers
        draw_overlay(img, vw, rec.t[i] - t0_s, None, look, scalebar=(j == 0))
        panels.append(img)
    H = max(p.shape[0] for p in panels)
    gap = max(int(gap_px), 0)
    W = sum(p.shape[1] for p in panels) + gap * (len(panels) - 1)
    out = np.empty((H, W, 3), np.uint8)
    out[...] = np.asarray(gap_rgb, np.uint8)
    c = 0
    for p in panels:
        out[: p.shape[0], c : c + p.shape[1]] = p
        c += p.shape[1] + gap
    return out


def save_png(path, img: np.ndarray) -> str:
    """Write a uint8 image (H, W), (H, W, 3) or (H, W, 4) as PNG; returns the path."""
    import imageio.v3 as iio

    a = np.asarray(img)
    if a.dtype != np.uint8:
        raise ValueError(f"img must be uint8, got {a.dtype}")
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] in (3, 4))):
        raise ValueError(f"img must have shape (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    path = os.fspath(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    iio.imwrite(path, a, extension=".png")
    return path

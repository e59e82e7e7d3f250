"""Where the camera looks: fixed views of a record and a window following the intruder.

All lengths in metres, scales in px/m (``px_per_mm`` in px/mm); the images stay
within the study's camera, 1280 x 1024 px.  :func:`impact_view` is the default
fixed view of a run (the cell's width, floor to 5 cm above the free surface,
plus strips for the overlay); :func:`follow_views` a 16 x 12.8 cm window (the
camera's 5:4) on the intruder's centre, smoothed over 9 frames, kept in the cell.
"""

from __future__ import annotations

import math

import numpy as np

from ..run.states import KIND_BED, Record
from .record import as_record
from .text import overlay_bands
from .view import View

__all__ = [
    "follow",
    "intruder_track",
    "intruder_positions",
    "default_view",
    "impact_view",
    "follow_views",
    "snapshot_view",
    "DEFAULT_PX_PER_MM",
    "CAMERA_PX",
]

DEFAULT_PX_PER_MM = 2.5
CAMERA_PX = (1280, 1024)


def _fill_nan_track(track: np.ndarray) -> np.ndarray:
    """Forward- then backward-fill NaN rows of an (F, 2) track."""
    tr = np.array(track, dtype=np.float64)
    ok = np.all(np.isfinite(tr), axis=1)
    if not ok.any():
        raise ValueError("track has no finite point")
    idx = np.where(ok, np.arange(len(tr)), -1)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(ok))
    idx[idx < 0] = first
    return tr[idx]


def follow(
    track,
    width_m: float,
    height_m: float,
    px_per_m: float,
    *,
    smooth_frames: int = 1,
    bounds=None,
    snap: bool = True,
) -> list[View]:
    """Views of a fixed size following the intruder, one per recorded frame.

    Parameters
    ----------
    track:
        (F, 2) window centres in metres, or a record (anything
        :func:`as_record` accepts), in which case :func:`intruder_track` is
        used.  NaN rows hold the previous centre.
    smooth_frames:
        Width of a centred moving average over the track (1 = none), which
        keeps the camera from shaking.
    bounds:
        ``(x_min, x_max, y_min, y_max)`` the window is kept inside where it
        can be (a side shorter than the window is centred), ``None`` for no
        limit, or ``"cell"`` for the record's cell walls and floor.
    snap:
        Snap the window origin to whole pixels so that the static bed does not
        shimmer from sub-pixel resampling as the camera moves.
    """
    rec = None
    if not (isinstance(track, np.ndarray) and track.ndim == 2):
        try:
            arr = np.asarray(track, dtype=np.float64)
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise ValueError
            track = arr
        except (ValueError, TypeError):
            rec = as_record(track)
            track = intruder_track(rec)
    tr = _fill_nan_track(np.asarray(track, dtype=np.float64))
    if tr.ndim != 2 or tr.shape[1] != 2:
        raise ValueError(f"track must have shape (F, 2), got {tr.shape}")
    k = int(smooth_frames)
    if k < 1:
        raise ValueError(f"smooth_frames must be >= 1, got {smooth_frames}")
    if k > 1 and len(tr) > 1:
        pad = k // 2
        padded = np.concatenate([np.repeat(tr[:1], pad, 0), tr, np.repeat(tr[-1:], k - 1 - pad, 0)])
        c = np.cumsum(np.concatenate([np.zeros((1, 2)), padded]), axis=0)
        tr = (c[k:] - c[:-k]) / k
    base = View.fixed((0.0, 0.0), width_m, height_m, px_per_m)
    w, h, s = base.width_m, base.height_m, base.px_per_m
    if isinstance(bounds, str):
        if bounds != "cell":
            raise ValueError(f"bounds must be None, 'cell' or a 4-tuple, got {bounds!r}")
        if rec is None or rec.cell is None:
            raise ValueError("bounds='cell' needs a record with a cell")
        xl, xr, yf = rec.cell
        bounds = (xl, xr, yf, math.inf)
    views = []
    for cx, cy in tr:
        x0, y0 = cx - w / 2, cy - h / 2
        if bounds is not None:
            bx0, bx1, by0, by1 = (float(b) for b in bounds)
            x0 = _clamp_window(x0, w, bx0, bx1)
            y0 = _clamp_window(y0, h, by0, by1)
        if snap:
            x0 = math.floor(x0 * s + 0.5) / s
            y0 = math.floor(y0 * s + 0.5) / s
        views.append(View(x0, y0, w, h, base.width_px, base.height_px))
    return views


def _clamp_window(a0: float, size: float, lo: float, hi: float) -> float:
    if math.isfinite(lo) and math.isfinite(hi) and hi - lo <= size:
        return (lo + hi) / 2 - size / 2
    if math.isfinite(hi) and a0 + size > hi:
        a0 = hi - size
    if math.isfinite(lo) and a0 < lo:
        a0 = lo
    return a0


def intruder_track(record) -> np.ndarray:
    """(F, 2) centre of the intruder per frame.

    The 'centre' marker if the record has one, else the mean position of the
    non-bed beads (kind != 0), else of all beads.
    """
    rec = as_record(record)
    if "centre" in rec.markers:
        return np.asarray(rec.markers["centre"], dtype=np.float64)
    mask = rec.kind != KIND_BED
    if not mask.any():
        mask = np.ones(rec.n, bool)
    sub = np.asarray(rec.pos[:, mask, :], dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return np.nanmean(sub, axis=1) if np.isnan(sub).any() else sub.mean(axis=1)


def default_view(record, *, max_px: tuple[int, int] = (1280, 1024), margin_m: float = 0.005) -> View:
    """A fixed view of the whole scene, fitted into ``max_px``.

    The cell (walls and floor) when known, extended upwards to the highest
    point any bead reaches during the run; otherwise the bounding box of all
    beads over all frames.
    """
    rec = as_record(record)
    pos = np.asarray(rec.pos)
    rmax = float(rec.radius.max()) if rec.n else 0.0
    with np.errstate(invalid="ignore"):
        xs = pos[..., 0]
        ys = pos[..., 1]
        xmin, xmax = float(np.nanmin(xs)) - rmax, float(np.nanmax(xs)) + rmax
        ymin, ymax = float(np.nanmin(ys)) - rmax, float(np.nanmax(ys)) + rmax
    if rec.cell is not None:
        xl, xr, yf = rec.cell
        xmin, xmax, ymin = xl, xr, yf
        ymax = max(ymax, yf + 1e-3)
    if rec.surface_y is not None:
        ymax = max(ymax, rec.surface_y)
    return View.fit(xmin, xmax, ymin, ymax, max_px=max_px, margin_m=margin_m)


def intruder_positions(rec: Record) -> np.ndarray:
    """(F, k, 2) float64 positions of the non-bed beads (the bed's if there are none)."""
    mask = rec.kind != KIND_BED
    if not mask.any():
        mask = np.ones(rec.n, bool)
    idx = np.flatnonzero(mask)
    if idx.size and idx[-1] - idx[0] + 1 == idx.size:  # contiguous (a states file): a strided view
        sub = rec.pos[:, idx[0] : idx[-1] + 1]
    else:
        sub = rec.pos[:, idx]
    return np.asarray(sub, dtype=np.float64)


def _fit(xmin, xmax, ymin, ymax, px_per_m, max_px=CAMERA_PX, *, bands: bool = True) -> View:
    """The box at ``px_per_m`` (less if it would exceed ``max_px``); with ``bands``
    extended by a strip above and below for the overlay's time stamp and
    scale bar, so that they cover nothing of the box."""
    w, h = xmax - xmin, ymax - ymin
    s = min(px_per_m, max_px[0] / w, max_px[1] / h)
    if bands:
        for _ in range(2):  # the bands depend on the height, a little
            top, bot = overlay_bands(int(h * s + 40))
            s = min(s, max_px[1] / (h + (top + bot) / s))
        ymin, ymax = ymin - bot / s, ymax + top / s
    return View.fit(xmin, xmax, ymin, ymax, px_per_m=s)


def impact_view(
    record, px_per_mm: float = DEFAULT_PX_PER_MM, *, above_m: float = 0.05, margin_m: float = 0.003, max_px=CAMERA_PX
) -> View:
    """The fixed default view: the cell's width, floor to ``above_m`` over the surface.

    Raised to include the intruder's highest point over the run (a rod taller
    than ``above_m`` at its start). Without cell or surface in the record, the
    bounding box of all beads over the run.
    """
    rec = as_record(record)
    ip = intruder_positions(rec)
    rmax = float(rec.radius.max()) if rec.n else 0.0
    with np.errstate(invalid="ignore"):
        top_intruder = float(np.nanmax(ip[..., 1])) + rmax
    if rec.cell is not None:
        xl, xr, yf = rec.cell
    else:
        first = np.asarray(rec.pos[0], dtype=np.float64)
        xl, xr, yf = (
            float(np.nanmin(first[:, 0])) - rmax,
            float(np.nanmax(first[:, 0])) + rmax,
            float(np.nanmin(first[:, 1])) - rmax,
        )
    surface = rec.surface_y if rec.surface_y is not None else top_intruder
    top = max(surface + above_m, top_intruder + margin_m)
    return _fit(xl - margin_m, xr + margin_m, yf - margin_m, top, px_per_mm * 1e3, max_px)


def follow_views(
    record,
    px_per_mm: float = DEFAULT_PX_PER_MM,
    *,
    width_m: float = 0.16,
    height_m: float | None = None,
    smooth_frames: int = 9,
) -> list[View]:
    """Views of a fixed size following the intruder's centre, one per recorded frame."""
    rec = as_record(record)
    if rec.cell is not None:
        width_m = min(width_m, rec.cell[1] - rec.cell[0] + 0.006)
    height_m = 0.8 * width_m if height_m is None else height_m
    track = rec.markers.get("centre")
    track = intruder_positions(rec).mean(axis=1) if track is None else np.asarray(track, np.float64)
    s = px_per_mm * 1e3
    s = min(s, CAMERA_PX[0] / width_m, CAMERA_PX[1] / height_m)
    bounds = None
    if rec.cell is not None:
        xl, xr, yf = rec.cell
        bounds = (xl - 0.003, xr + 0.003, yf - 0.003, math.inf)
    return follow(track, width_m, height_m, s, smooth_frames=smooth_frames, bounds=bounds)


def snapshot_view(record, px_per_mm: float = DEFAULT_PX_PER_MM, *, margin_m: float = 0.02) -> View:
    """A fixed window around everywhere the intruder goes (plus ``margin_m``), inside the cell."""
    rec = as_record(record)
    ip = intruder_positions(rec)
    r = float(rec.radius[rec.kind != KIND_BED].max()) if np.any(rec.kind != KIND_BED) else float(rec.radius.max())
    with np.errstate(invalid="ignore"):
        xmin, xmax = float(np.nanmin(ip[..., 0])) - r - margin_m, float(np.nanmax(ip[..., 0])) + r + margin_m
        ymin, ymax = float(np.nanmin(ip[..., 1])) - r - margin_m, float(np.nanmax(ip[..., 1])) + r + 0.005
    if rec.cell is not None:
        xl, xr, yf = rec.cell
        xmin, xmax, ymin = max(xmin, xl - 0.002), min(xmax, xr + 0.002), max(ymin, yf - 0.002)
    if rec.surface_y is not None:
        ymax = max(ymax, rec.surface_y + 0.01)
    return _fit(xmin, xmax, ymin, ymax, px_per_mm * 1e3)

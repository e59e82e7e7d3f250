"""Rasterising one recorded frame: the cell, then the beads by layer, then the overlay.

Positions in metres (y up) are mapped to pixels by a :class:`~.view.View`; the
look (colours) comes from :class:`~.look.Look`; the discs are drawn by
:mod:`.discs`, the cell by :mod:`.cells`, the overlay by :mod:`.text`.
Rendering works from recorded arrays only, never from a live engine.
"""

from __future__ import annotations

import numpy as np

from .camera import default_view
from .cells import draw_cell, paint
from .discs import draw_discs
from .look import DEFAULT_LOOK, Look
from .record import as_record
from .text import draw_overlay
from .view import View, view_at

__all__ = ["rasterize", "render_frame"]


def rasterize(
    pos,
    radius,
    kind,
    view: View,
    look: Look | None = None,
    out: np.ndarray | None = None,
    *,
    cell=None,
    surface_y: float | None = None,
    clear: bool = True,
    backend: str = "numba",
) -> np.ndarray:
    """Draw one frame of beads; returns a uint8 image of shape ``view.shape``.

    Parameters
    ----------
    pos, radius, kind:
        (n, 2) positions in metres (y up), (n,) radii in metres (or a scalar)
        and (n,) kind codes styled by ``look``.  Beads with NaN positions or
        radius <= 0 are skipped; beads outside the view are culled.  Beads
        are drawn by layer (bed first), in record order within a layer.
    view, look:
        Window and look (``None``: :data:`~pymgran.render.look.DEFAULT_LOOK`).
    out:
        Optional C-contiguous uint8 (H, W, 3) buffer to draw into (reused
        across frames to avoid allocation).
    cell, surface_y:
        Optional cell geometry ``(x_left, x_right, y_floor)``: the outside of
        the cell is shaded and the walls drawn; optional surface line (only if
        ``look.surface`` is set).
    clear:
        Fill with the background first (default).  With ``clear=False`` beads
        are composited over what ``out`` holds.
    backend:
        ``"numba"`` (the fast kernel) or ``"numpy"`` (the slow exact
        reference); see :mod:`pymgran.render.discs`.
    """
    look = DEFAULT_LOOK if look is None else look
    if not isinstance(view, View):
        raise TypeError(f"view must be a View, got {type(view).__name__}")
    H, W = view.height_px, view.width_px
    if out is None:
        out = np.empty((H, W, 3), np.uint8)
        clear = True
    else:
        if out.shape != (H, W, 3) or out.dtype != np.uint8 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous uint8 array of shape {(H, W, 3)}")
    if clear:
        paint(out, look.background)
        if cell is not None or surface_y is not None:
            draw_cell(out, view, cell, surface_y, look)

    pos = np.asarray(pos)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"pos must have shape (n, 2), got {pos.shape}")
    n = pos.shape[0]
    if n == 0:
        return out
    radius = np.asarray(radius, dtype=np.float64)
    if radius.ndim == 0:
        radius = np.full(n, float(radius))
    if radius.shape != (n,):
        raise ValueError(f"radius must have shape ({n},), got {radius.shape}")
    kind = np.asarray(kind)
    if kind.shape != (n,):
        raise ValueError(f"kind must have shape ({n},), got {kind.shape}")
    tab = look.tables
    if kind.min() < 0 or int(kind.max()) >= len(tab["defined"]) or not tab["defined"][kind].all():
        bad = sorted(set(np.unique(kind).tolist()) - set(look.styles))
        raise ValueError(f"kind codes {bad} have no style in the look")
    kind = np.ascontiguousarray(kind, dtype=np.uint8)

    s = view.px_per_m
    u = (pos[:, 0].astype(np.float64) - view.x0_m) * s
    v = (view.y0_m + view.height_m - pos[:, 1].astype(np.float64)) * s
    rpx = radius * s
    layer = tab["layer"][kind]
    if layer.min() == layer.max():
        order = np.arange(n, dtype=np.int64)
    else:
        order = np.argsort(layer, kind="stable").astype(np.int64, copy=False)
    draw_discs(out, u, v, rpx, kind, order, look, backend)
    return out


def render_frame(
    record,
    i: int,
    view=None,
    look: Look | None = None,
    *,
    markers: bool = True,
    overlay: bool = True,
    t0_s: float = 0.0,
    out: np.ndarray | None = None,
    backend: str = "numba",
) -> np.ndarray:
    """Render recorded frame ``i`` (beads, cell, and optionally the overlay).

    ``view``: a :class:`View`, a sequence of Views (one per recorded frame,
    e.g. from :func:`follow`) or ``None`` for :func:`default_view`.  The stamp
    shows ``t[i] - t0_s``.
    """
    rec = as_record(record)
    look = DEFAULT_LOOK if look is None else look
    if view is None:
        view = default_view(rec)
    vw = view_at(view, i)
    img = rasterize(rec.pos[i], rec.radius, rec.kind, vw, look, out,
                    cell=rec.cell, surface_y=rec.surface_y, backend=backend)
    if overlay or markers:
        mk = rec.markers_at(i) if (markers and rec.markers) else None
        draw_overlay(img, vw, (rec.t[i] - t0_s) if overlay else None, mk, look, scalebar=overlay)
    return img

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
from .discs import TileRedraw, draw_discs
from .look import DEFAULT_LOOK, Look
from .record import as_record
from .text import draw_overlay
from .view import View, view_at

__all__ = ["rasterize", "render_frame", "FixedFrames", "bead_px", "layer_order"]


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
        _paint_ground(out, view, look, cell, surface_y)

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
    kind = _styled_kinds(kind, look)

    u, v = bead_px(pos, view)
    draw_discs(out, u, v, radius * view.px_per_m, kind, layer_order(kind, look), look, backend)
    return out


def bead_px(pos, view: View) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (float64 columns ``u``, rows ``v``) of (n, 2) positions in metres."""
    s = view.px_per_m
    return (
        (pos[:, 0].astype(np.float64) - view.x0_m) * s,
        (view.y0_m + view.height_m - pos[:, 1].astype(np.float64)) * s,
    )


def layer_order(kind: np.ndarray, look: Look) -> np.ndarray:
    """Drawing order: by layer (bed first), record order within a layer."""
    layer = look.tables["layer"][kind]
    if layer.min() == layer.max():
        return np.arange(kind.shape[0], dtype=np.int64)
    return np.argsort(layer, kind="stable").astype(np.int64, copy=False)


def _styled_kinds(kind: np.ndarray, look: Look) -> np.ndarray:
    """``kind`` as uint8, checked to have a style in ``look``."""
    tab = look.tables
    if kind.min() < 0 or int(kind.max()) >= len(tab["defined"]) or not tab["defined"][kind].all():
        bad = sorted(set(np.unique(kind).tolist()) - set(look.styles))
        raise ValueError(f"kind codes {bad} have no style in the look")
    return np.ascontiguousarray(kind, dtype=np.uint8)


def _paint_ground(out, view: View, look: Look, cell, surface_y) -> np.ndarray:
    """The image behind the beads: background, and the cell if given."""
    paint(out, look.background)
    if cell is not None or surface_y is not None:
        draw_cell(out, view, cell, surface_y, look)
    return out


class FixedFrames:
    """Bare frames (cell and beads, no overlay) of one record in one fixed view, each drawn
    over the last, redrawn only in the tiles where a bead moved (:class:`~.discs.TileRedraw`):
    every frame equals :func:`rasterize` of it exactly.  ``dirty`` (tiles of ``tile_px``)
    holds where the last :meth:`frame` redrew."""

    def __init__(self, record, view: View, look: Look | None = None, *, tile_px: int = 16) -> None:
        self.rec = as_record(record)
        self.look = DEFAULT_LOOK if look is None else look
        self.view = view
        rec = self.rec
        kind = _styled_kinds(np.asarray(rec.kind), self.look)
        rpx = np.asarray(rec.radius, np.float64) * view.px_per_m
        under = _paint_ground(np.empty(view.shape, np.uint8), view, self.look, rec.cell, rec.surface_y)
        self.redraw = TileRedraw(under, rpx, kind, layer_order(kind, self.look), self.look, tile_px)

    @property
    def dirty(self) -> np.ndarray:
        return self.redraw.dirty

    @property
    def tile_px(self) -> int:
        return self.redraw.tile

    def frame(self, i: int) -> np.ndarray:
        """Frame ``i`` (the internal buffer: copy it or draw on it and :meth:`touch` what you drew)."""
        return self.redraw.draw(*bead_px(self.rec.pos[i], self.view))

    def touch(self, r0: int, r1: int, c0: int, c1: int) -> None:
        """Rows [r0, r1) x columns [c0, c1) were drawn over: redraw them next frame."""
        self.redraw.touch(r0, r1, c0, c1)

    def changed(self) -> np.ndarray:
        """The tiles that differ from the last frame's image, if everything drawn over either
        was :meth:`touch`-ed: those redrawn and those touched since."""
        return self.redraw.dirty | self.redraw.pending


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
    img = rasterize(
        rec.pos[i], rec.radius, rec.kind, vw, look, out, cell=rec.cell, surface_y=rec.surface_y, backend=backend
    )
    if overlay or markers:
        mk = rec.markers_at(i) if (markers and rec.markers) else None
        draw_overlay(img, vw, (rec.t[i] - t0_s) if overlay else None, mk, look, scalebar=overlay)
    return img

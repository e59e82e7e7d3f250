"""The cell drawn behind the beads: outside shaded, walls and floor, surface line.

Whole pixels only: a metric rectangle covers the pixels whose edges round to
its bounds (``round((x - x0_m) s)``), so walls stay sharp as the camera moves.
"""

from __future__ import annotations

import math

import numpy as np

from .look import Look
from .view import View

__all__ = ["paint", "fill_rect_m", "draw_cell"]


def paint(region: np.ndarray, rgb) -> None:
    """Fill an (h, w, 3) region with one colour (fast: one row, then copied)."""
    if region.size == 0:
        return
    row = np.empty(region.shape[1:], np.uint8)
    row[...] = rgb
    region[...] = row


def fill_rect_m(img, view: View, x0, x1, y0, y1, rgb) -> None:
    """Fill the metric rectangle [x0, x1] x [y0, y1] (clipped), whole pixels."""
    s = view.px_per_m
    c0 = int(round((x0 - view.x0_m) * s)) if math.isfinite(x0) else 0
    c1 = int(round((x1 - view.x0_m) * s)) if math.isfinite(x1) else view.width_px
    r0 = int(round((view.y0_m + view.height_m - y1) * s)) if math.isfinite(y1) else 0
    r1 = int(round((view.y0_m + view.height_m - y0) * s)) if math.isfinite(y0) else view.height_px
    c0, c1 = max(c0, 0), min(c1, view.width_px)
    r0, r1 = max(r0, 0), min(r1, view.height_px)
    if c0 < c1 and r0 < r1:
        paint(img[r0:r1, c0:c1], rgb)


def draw_cell(img, view: View, cell, surface_y, look: Look) -> None:
    """Shade outside the cell ``(x_left, x_right, y_floor)`` m, draw its walls and floor
    ``look.wall_px`` thick, and the surface line at ``surface_y`` m if ``look.surface`` is set."""
    inf = math.inf
    if cell is not None:
        xl, xr, yf = cell
        fill_rect_m(img, view, -inf, xl, -inf, inf, look.outside)
        fill_rect_m(img, view, xr, inf, -inf, inf, look.outside)
        fill_rect_m(img, view, xl, xr, -inf, yf, look.outside)
        t = max(int(look.wall_px), 0) / view.px_per_m
        if t > 0:
            fill_rect_m(img, view, xl - t, xl, yf - t, inf, look.wall)
            fill_rect_m(img, view, xr, xr + t, yf - t, inf, look.wall)
            fill_rect_m(img, view, xl - t, xr + t, yf - t, yf, look.wall)
    if surface_y is not None and look.surface is not None:
        x_lo, x_hi = (cell[0], cell[1]) if cell is not None else (-inf, inf)
        fill_rect_m(
            img, view, x_lo, x_hi, surface_y - 0.5 / view.px_per_m, surface_y + 0.5 / view.px_per_m, look.surface
        )

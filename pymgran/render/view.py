"""A window of the cell mapped onto an image: :class:`View`.

The rectangle ``[x0_m, x0_m + width_m] x [y0_m, y0_m + height_m]`` (m, y up)
maps onto ``height_px`` rows and ``width_px`` columns at one scale ``s`` px/m:
``u = (x - x0_m) s`` (column), ``v = (y0_m + height_m - y) s`` (row, counted
downwards); pixel ``(row, col)`` covers ``u in [col, col + 1)``, ``v in [row,
row + 1)``.  Pixel sizes are even (H.264 with yuv420p needs even sizes).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["View", "view_at"]


def _even_px(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        else:
            raise ValueError(f"{name} must be a positive even integer, got {value!r}")
    value = int(value)
    if value <= 0:
        raise ValueError(f"{name} must be a positive even integer, got {value}")
    if value % 2:
        raise ValueError(f"{name} must be even (H.264/yuv420p needs even sizes), got {value}")
    return value


def _pos_m(name: str, value) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a positive finite length in metres, got {value!r}")
    return v


def _round_even(x: float) -> int:
    n = int(round(x / 2.0)) * 2
    return max(2, n)


@dataclass(frozen=True)
class View:
    """A window of the cell mapped onto an image (see module docstring).

    ``(x0_m, y0_m)`` is the lower-left corner in metres (y up); pixel sizes
    must be positive and even (H.264 with yuv420p needs even sizes) and the
    scale must be the same along x and y (within 1 %), so discs stay round.
    """

    x0_m: float
    y0_m: float
    width_m: float
    height_m: float
    width_px: int
    height_px: int

    def __post_init__(self) -> None:
        for name in ("x0_m", "y0_m"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v}")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "width_m", _pos_m("width_m", self.width_m))
        object.__setattr__(self, "height_m", _pos_m("height_m", self.height_m))
        object.__setattr__(self, "width_px", _even_px("width_px", self.width_px))
        object.__setattr__(self, "height_px", _even_px("height_px", self.height_px))
        sx = self.width_px / self.width_m
        sy = self.height_px / self.height_m
        if abs(sx - sy) > 0.01 * max(sx, sy):
            raise ValueError(
                f"height_m: scale along y ({sy:.6g} px/m) differs from scale along x "
                f"({sx:.6g} px/m); a View must be isotropic"
            )

    # -- constructors -----------------------------------------------------
    @classmethod
    def fixed(cls, center_xy, width_m: float, height_m: float, px_per_m: float) -> "View":
        """A window of about ``width_m x height_m`` centred on ``center_xy``.

        Pixel sizes are rounded to the nearest even number and the metric size
        adjusted so that the scale is exactly ``px_per_m``.
        """
        width_m = _pos_m("width_m", width_m)
        height_m = _pos_m("height_m", height_m)
        s = _pos_m("px_per_m", px_per_m)
        wpx = _round_even(width_m * s)
        hpx = _round_even(height_m * s)
        return cls.from_pixels(center_xy, wpx, hpx, s)

    @classmethod
    def from_pixels(cls, center_xy, width_px: int, height_px: int, px_per_m: float) -> "View":
        """A ``width_px x height_px`` window at ``px_per_m`` centred on ``center_xy``."""
        s = _pos_m("px_per_m", px_per_m)
        wpx = _even_px("width_px", width_px)
        hpx = _even_px("height_px", height_px)
        cx, cy = (float(c) for c in center_xy)
        w, h = wpx / s, hpx / s
        return cls(cx - w / 2, cy - h / 2, w, h, wpx, hpx)

    @classmethod
    def camera(cls, center_xy, px_per_m: float = 1000.0, width_px: int = 1280, height_px: int = 1024) -> "View":
        """The study's camera: 1280 x 1024 px at about 1 px/mm."""
        return cls.from_pixels(center_xy, width_px, height_px, px_per_m)

    @classmethod
    def fit(
        cls,
        xmin: float,
        xmax: float,
        ymin: float,
        ymax: float,
        *,
        px_per_m: float | None = None,
        max_px: tuple[int, int] = (1280, 1024),
        margin_m: float = 0.0,
    ) -> "View":
        """The smallest window containing a box (plus ``margin_m`` on each side).

        With ``px_per_m=None`` the largest scale is chosen at which the box fits
        in ``max_px = (width_px, height_px)``.
        """
        xmin, xmax = float(xmin) - margin_m, float(xmax) + margin_m
        ymin, ymax = float(ymin) - margin_m, float(ymax) + margin_m
        w = _pos_m("xmax - xmin", xmax - xmin)
        h = _pos_m("ymax - ymin", ymax - ymin)
        if px_per_m is None:
            mw, mh = int(max_px[0]), int(max_px[1])
            s = min(mw / w, mh / h)
            wpx = min(_round_even(w * s), mw - mw % 2)
            hpx = min(_round_even(h * s), mh - mh % 2)
        else:
            s = _pos_m("px_per_m", px_per_m)
            wpx = _round_even(math.ceil(w * s))
            hpx = _round_even(math.ceil(h * s))
        return cls.from_pixels(((xmin + xmax) / 2, (ymin + ymax) / 2), wpx, hpx, s)

    # -- geometry ---------------------------------------------------------
    @property
    def px_per_m(self) -> float:
        return self.width_px / self.width_m

    @property
    def shape(self) -> tuple[int, int, int]:
        """Image shape ``(height_px, width_px, 3)``."""
        return (self.height_px, self.width_px, 3)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` in metres."""
        return (self.x0_m, self.x0_m + self.width_m, self.y0_m, self.y0_m + self.height_m)

    @property
    def center(self) -> tuple[float, float]:
        return (self.x0_m + self.width_m / 2, self.y0_m + self.height_m / 2)

    def to_px(self, xy) -> np.ndarray:
        """Metres (..., 2) -> continuous pixel coordinates (..., 2) as (u=col, v=row).

        The pixel ``(row, col)`` has its centre at ``(col + 0.5, row + 0.5)``.
        """
        xy = np.asarray(xy, dtype=np.float64)
        s = self.px_per_m
        out = np.empty(xy.shape, np.float64)
        out[..., 0] = (xy[..., 0] - self.x0_m) * s
        out[..., 1] = (self.y0_m + self.height_m - xy[..., 1]) * s
        return out

    def to_m(self, uv) -> np.ndarray:
        """Inverse of :meth:`to_px`."""
        uv = np.asarray(uv, dtype=np.float64)
        s = self.px_per_m
        out = np.empty(uv.shape, np.float64)
        out[..., 0] = self.x0_m + uv[..., 0] / s
        out[..., 1] = self.y0_m + self.height_m - uv[..., 1] / s
        return out

    def pixel_of(self, xy) -> tuple[int, int]:
        """``(row, col)`` of the pixel containing the point ``xy`` (may be outside)."""
        u, v = self.to_px(xy)
        return (int(math.floor(v)), int(math.floor(u)))

    def moved_to(self, center_xy) -> "View":
        """The same window size, centred on ``center_xy``."""
        return View.from_pixels(center_xy, self.width_px, self.height_px, self.px_per_m)


def view_at(view, i: int) -> View:
    """The view of frame ``i``: ``view`` itself, or ``view[i]`` for a sequence."""
    if isinstance(view, View):
        return view
    if isinstance(view, Sequence):
        return view[i]
    raise TypeError(f"view must be a View or a sequence of Views, got {type(view).__name__}")

"""The look of rendered frames: the one place that owns colours and styles.

Reproduces the study's backlit Hele-Shaw cell (docs/rendering.md): a light
background; EPS beads (kind 0) translucent pale grey-blue with a darker rim;
rigid-rod beads (1) dark grey; flexible-rod magnets (2) dark blue-ish; jet
beads (3) near black; tracked points tip grey, centre blue, tail red.
Colours are RGB ints in 0..255, alphas floats in 0..1; no other module of
:mod:`pymgran.render` hard-codes a colour.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ..run.states import KIND_BED, KIND_FLEXIBLE, KIND_JET, KIND_RIGID

__all__ = [
    "BeadStyle",
    "Look",
    "DEFAULT_LOOK",
    "KIND_BED",
    "KIND_RIGID",
    "KIND_FLEXIBLE",
    "KIND_JET",
]


RGB = tuple[int, int, int]


def _check_rgb(name: str, value) -> RGB:
    try:
        r, g, b = (int(v) for v in value)
    except Exception as exc:  # noqa: BLE001 - re-raised with context
        raise ValueError(f"{name} must be an (r, g, b) triple, got {value!r}") from exc
    for v in (r, g, b):
        if not 0 <= v <= 255:
            raise ValueError(f"{name} components must be in 0..255, got {value!r}")
    return (r, g, b)


@dataclass(frozen=True)
class BeadStyle:
    """How one kind of bead is drawn.

    The disc is shaded radially: from the centre out to ``1 - rim_frac`` of the
    radius it has colour ``fill`` with opacity ``fill_alpha``; over the outer
    ``rim_frac`` of the radius it blends smoothly into ``rim`` /
    ``rim_alpha``.  The edge is anti-aliased over one pixel.  ``layer`` orders
    drawing: lower layers first (the bed under the intruders).
    """

    fill: RGB
    rim: RGB
    fill_alpha: float = 1.0
    rim_alpha: float = 1.0
    rim_frac: float = 0.3
    layer: int = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "fill", _check_rgb("fill", self.fill))
        object.__setattr__(self, "rim", _check_rgb("rim", self.rim))
        for name in ("fill_alpha", "rim_alpha"):
            a = float(getattr(self, name))
            if not 0.0 <= a <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {a}")
            object.__setattr__(self, name, a)
        rf = float(self.rim_frac)
        if not 0.0 <= rf <= 1.0:
            raise ValueError(f"rim_frac must be in [0, 1], got {rf}")
        object.__setattr__(self, "rim_frac", rf)


def _default_styles() -> dict[int, BeadStyle]:
    return {
        # EPS: pale, translucent; the rim is darker and denser (light is
        # refracted away at the sphere's edge), which separates neighbours.
        KIND_BED: BeadStyle(
            fill=(206, 216, 228),
            rim=(128, 140, 160),
            fill_alpha=0.45,
            rim_alpha=0.85,
            rim_frac=0.38,
            layer=0,
        ),
        # Glued steel beads of a rigid rod: dark grey.
        KIND_RIGID: BeadStyle(
            fill=(72, 72, 74),
            rim=(34, 34, 36),
            rim_frac=0.35,
            layer=1,
        ),
        # Magnets of a flexible rod: dark, a blue-ish tint.
        KIND_FLEXIBLE: BeadStyle(
            fill=(44, 54, 92),
            rim=(20, 24, 46),
            rim_frac=0.35,
            layer=1,
        ),
        # Loose steel beads of a jet: near black.
        KIND_JET: BeadStyle(
            fill=(26, 26, 28),
            rim=(10, 10, 12),
            rim_frac=0.35,
            layer=1,
        ),
    }


def _default_markers() -> dict[str, RGB]:
    return {"tip": (150, 150, 150), "centre": (30, 90, 235), "tail": (225, 35, 35)}


@dataclass(frozen=True)
class Look:
    """Colours and styles of rendered frames (see module docstring).

    Attributes
    ----------
    background:
        The backlight, seen wherever there is no bead.
    outside:
        Fill of the region outside the cell (beyond the side walls and below
        the floor), when the cell geometry is known.
    wall:
        Colour of the wall lines themselves; ``wall_px`` their thickness.
    surface:
        Colour of a thin line at the initial bed surface, or ``None`` (the
        default) for no line.
    styles:
        Kind code -> :class:`BeadStyle`.  A record holding a kind code missing
        here is rejected by :func:`pymgran.render.raster.rasterize`.
    markers:
        Marker name -> colour ('tip' grey, 'centre' blue, 'tail' red).  Unknown
        marker names are drawn in ``marker_default``.
    marker_radius_px, marker_ring:
        Marker dot radius in pixels and the colour of the thin ring around it.
    text, text_box:
        Overlay text colour and the colour of the box behind it (``None``: no
        box).  ``font_scale``: integer text scale, digits ``7 font_scale`` px
        tall; 0 means "choose from the image height" (see :mod:`.text`).
    scalebar_m:
        Length of the scale bar (10 cm as in the study); if that does not fit
        in 60 % of the image width a shorter one (5, 2, 1 cm...) is drawn.
    """

    background: RGB = (238, 240, 236)
    outside: RGB = (120, 122, 126)
    wall: RGB = (60, 62, 66)
    wall_px: int = 2
    surface: RGB | None = None
    styles: dict[int, BeadStyle] = field(default_factory=_default_styles)
    markers: dict[str, RGB] = field(default_factory=_default_markers)
    marker_default: RGB = (20, 160, 60)
    marker_radius_px: float = 2.5
    marker_ring: RGB = (255, 255, 255)
    text: RGB = (16, 16, 16)
    text_box: RGB | None = (238, 240, 236)
    font_scale: int = 0
    scalebar_m: float = 0.10

    def __post_init__(self) -> None:
        for name in ("background", "outside", "wall", "marker_default", "marker_ring", "text"):
            object.__setattr__(self, name, _check_rgb(name, getattr(self, name)))
        for name in ("surface", "text_box"):
            v = getattr(self, name)
            if v is not None:
                object.__setattr__(self, name, _check_rgb(name, v))
        styles = {}
        for k, s in dict(self.styles).items():
            k = int(k)
            if not 0 <= k <= 255:
                raise ValueError(f"styles: kind code must be in 0..255, got {k}")
            if not isinstance(s, BeadStyle):
                raise ValueError(f"styles[{k}] must be a BeadStyle")
            styles[k] = s
        if not styles:
            raise ValueError("styles must define at least one kind")
        object.__setattr__(self, "styles", styles)
        object.__setattr__(
            self, "markers", {str(k): _check_rgb(f"markers[{k!r}]", v) for k, v in dict(self.markers).items()}
        )
        if self.scalebar_m <= 0:
            raise ValueError(f"scalebar_m must be > 0, got {self.scalebar_m}")
        if int(self.font_scale) < 0:
            raise ValueError(f"font_scale must be >= 0, got {self.font_scale}")

    # Looks are frozen but hold dicts, so they hash by identity; the tables
    # below are cached per instance.
    __hash__ = object.__hash__

    def with_(self, **changes) -> "Look":
        """A copy with some fields changed (``dataclasses.replace``)."""
        return replace(self, **changes)

    def marker_colour(self, name: str) -> RGB:
        return self.markers.get(name, self.marker_default)

    @cached_property
    def tables(self) -> dict[str, np.ndarray]:
        """Per-kind lookup tables for the raster kernel, indexed by kind code.

        Keys: ``fill`` / ``rim`` (K, 3) float32, ``fill_alpha`` / ``rim_alpha``
        / ``rim_frac`` (K,) float32, ``layer`` (K,) int64, ``defined`` (K,)
        bool.  K = 1 + the largest kind code styled.
        """
        k_max = max(self.styles)
        n = k_max + 1
        fill = np.zeros((n, 3), np.float32)
        rim = np.zeros((n, 3), np.float32)
        fa = np.zeros(n, np.float32)
        ra = np.zeros(n, np.float32)
        rf = np.zeros(n, np.float32)
        layer = np.zeros(n, np.int64)
        defined = np.zeros(n, bool)
        for k, s in self.styles.items():
            fill[k] = s.fill
            rim[k] = s.rim
            fa[k] = s.fill_alpha
            ra[k] = s.rim_alpha
            rf[k] = s.rim_frac
            layer[k] = s.layer
            defined[k] = True
        return {
            "fill": fill,
            "rim": rim,
            "fill_alpha": fa,
            "rim_alpha": ra,
            "rim_frac": rf,
            "layer": layer,
            "defined": defined,
        }


DEFAULT_LOOK = Look()

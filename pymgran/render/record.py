"""Adapting recorded runs to the :class:`~pymgran.run.states.Record` the renderer reads.

:func:`as_record` accepts a Record, an object or mapping with ``t``, ``pos``,
``radius``, ``kind`` (optional ``markers`` / ``markers_<name>`` keys, ``cell``
or ``walls``, ``surface_y``), an opened ``.npz`` or a path to one, and checks
the shapes (format: :mod:`pymgran.run.states`; metres, seconds, y up).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from ..run.states import Record

__all__ = ["Record", "as_record"]

_MARKER_PREFIXES = ("markers_", "marker_", "markers/", "marker/")


def _get(obj, key, default=None):
    if isinstance(obj, Mapping) or hasattr(obj, "files"):
        try:
            return obj[key]
        except KeyError:
            return default
    return getattr(obj, key, default)


def _markers(obj, n_frames: int) -> dict[str, np.ndarray]:
    raw = _get(obj, "markers")
    markers: dict[str, np.ndarray] = {}
    if isinstance(raw, Mapping):
        markers.update(raw)
    keys = list(obj.keys()) if isinstance(obj, Mapping) else list(getattr(obj, "files", []))
    for k in keys:
        for p in _MARKER_PREFIXES:
            if isinstance(k, str) and k.startswith(p) and len(k) > len(p):
                markers[k[len(p) :]] = obj[k]
    clean = {}
    for name, m in markers.items():
        if m is None:
            continue
        m = np.asarray(m)
        if m.shape != (n_frames, 2):
            raise ValueError(f"markers[{name!r}] must have shape ({n_frames}, 2), got {m.shape}")
        clean[str(name)] = m
    return clean


def _cell(obj):
    cell = _get(obj, "cell")
    if cell is None:
        cell = _get(obj, "walls")  # the bed module's name for the same triple
    if cell is None:
        return None
    cell = tuple(float(c) for c in np.asarray(cell, dtype=np.float64).reshape(-1))
    if len(cell) != 3:
        raise ValueError(f"cell must be (x_left, x_right, y_floor), got {cell}")
    if not cell[0] < cell[1]:
        raise ValueError(f"cell: x_left must be < x_right, got {cell}")
    return cell


def as_record(obj) -> Record:
    """Normalise a recorded run into a :class:`Record` (arrays are not copied; see module doc)."""
    if isinstance(obj, Record):
        return obj
    if isinstance(obj, (str, os.PathLike)):
        with np.load(os.fspath(obj), allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        return as_record(data)
    missing = [k for k in ("t", "pos", "radius", "kind") if _get(obj, k) is None]
    if missing:
        raise ValueError(f"record lacks {', '.join(missing)}")
    t = np.asarray(_get(obj, "t"), dtype=np.float64).reshape(-1)
    pos = np.asarray(_get(obj, "pos"))
    if pos.ndim == 2 and pos.shape[-1] == 2:
        pos = pos[None]
    if pos.ndim != 3 or pos.shape[2] != 2:
        raise ValueError(f"pos must have shape (F, n, 2), got {pos.shape}")
    if pos.shape[0] != t.shape[0]:
        raise ValueError(f"pos has {pos.shape[0]} frames but t has {t.shape[0]}")
    n = pos.shape[1]
    radius = np.asarray(_get(obj, "radius"), dtype=np.float32)
    if radius.ndim == 0:
        radius = np.full(n, float(radius), np.float32)
    if radius.shape != (n,):
        raise ValueError(f"radius must have shape ({n},), got {radius.shape}")
    kind = np.asarray(_get(obj, "kind"))
    if kind.shape != (n,):
        raise ValueError(f"kind must have shape ({n},), got {kind.shape}")
    if kind.size and (kind.min() < 0 or kind.max() > 255):
        raise ValueError("kind codes must be in 0..255")
    kind = kind.astype(np.uint8, copy=False)
    sy = _get(obj, "surface_y")
    if sy is not None:
        sy = float(np.asarray(sy).reshape(-1)[0]) if np.size(sy) else None
    return Record(
        t=t, pos=pos, radius=radius, kind=kind, markers=_markers(obj, t.shape[0]), cell=_cell(obj), surface_y=sy
    )

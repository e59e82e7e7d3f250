"""The engines, by name: ``make_engine(scene, bed, layout)`` builds the one the scene names.

Each engine module is imported only when it is used (each pulls its own
dependencies: pymunk, numba).
"""

from __future__ import annotations

from importlib import import_module

from ..model.engine_registry import REGISTRY
from .base import Engine, State


def engine_class(name: str) -> type[Engine]:
    """The Engine subclass registered under name."""
    if name not in REGISTRY:
        raise ValueError(f"engine must be one of {', '.join(REGISTRY)} (got {name!r})")
    module, cls = REGISTRY[name]
    return getattr(import_module(module, __name__), cls)


def make_engine(scene, bed, layout) -> Engine:
    """Build the engine scene.engine names, on bed with the intruder layout."""
    return engine_class(scene.engine)(scene, bed, layout)


__all__ = ["REGISTRY", "Engine", "State", "engine_class", "make_engine"]

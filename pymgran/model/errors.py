"""Errors a user sees, and the one-line range check every input goes through."""

from __future__ import annotations

import math


class PymgranError(Exception):
    """Base class: the CLI prints these as one line, without a traceback."""

    exit_code = 1


class SceneError(PymgranError, ValueError):
    """A bad input value or file: names the parameter and the allowed range."""

    exit_code = 2


class BedError(SceneError):
    """A bed that cannot be made as asked (it did not come to rest, or settling went unstable)."""


class StabilityError(PymgranError, RuntimeError):
    """The simulation went unstable; the run stopped without returning its numbers."""

    exit_code = 3


def check_range(
    name: str, value, lo: float = 0.0, hi: float = math.inf, *, lo_open: bool = True, hi_open: bool = False
) -> float:
    """Return float(value) if lo < value <= hi (brackets set by *_open), else raise
    SceneError with a one-line message naming the parameter and the range."""
    if isinstance(value, (bool, str, bytes)):  # float("0.1") would pass and keep the string
        raise SceneError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise SceneError(f"{name} must be a number, got {value!r}") from None
    ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not ok:
        lb = "(" if lo_open else "["
        rb = ")" if (hi_open or hi == math.inf) else "]"
        raise SceneError(f"{name} must be in {lb}{lo:g}, {hi:g}{rb}, got {value!r}")
    return v


def check_int(name: str, value, lo: int = 1, hi: int = 10**9) -> int:
    """Return value if it is an integer with lo <= value <= hi, else raise SceneError."""
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise SceneError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    if not lo <= value <= hi:
        raise SceneError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}")
    return value

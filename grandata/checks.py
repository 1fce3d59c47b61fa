"""The argument checks every stage shares: a number > 0 (or >= 0), a whole number >= 0.

Light on purpose (numpy only): :mod:`grandata.models.spec` checks a scene's model tables
with them without importing xarray or pandas.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["check_positive", "check_nonneg_int"]


def check_positive(value: Any, name: str, *, strict: bool = True) -> float:
    """``value`` as a float, raising unless it is finite and > 0 (``strict=False``: >= 0).

    Raises
    ------
    TypeError
        If ``value`` is not a real number.
    ValueError
        If it is not finite, or not > 0 (>= 0).
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(v) or (v <= 0 if strict else v < 0):
        raise ValueError(f"{name}: must be finite and {'>' if strict else '>='} 0, got {value!r}")
    return v


def check_nonneg_int(value: Any, name: str) -> int:
    """``value`` as an int, raising unless it is an integer >= 0."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected an integer, got {value!r}")
    if value < 0:
        raise ValueError(f"{name}: must be >= 0, got {value}")
    return int(value)

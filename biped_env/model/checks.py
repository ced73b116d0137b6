"""Checks of the numbers a user passes in, one place for the rules and the messages: every
error names the parameter and comes before any work is done."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["finite_number"]


def finite_number(name: str, value: object, *, positive: bool = False, nonneg: bool = False) -> float:
    """``value`` as a float: a real number (not a bool), finite, and > 0 (``positive``) or ≥ 0
    (``nonneg``) when asked; else TypeError / ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and number <= 0:
        raise ValueError(f"{name} must be positive, got {value!r}")
    if nonneg and number < 0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")
    return number

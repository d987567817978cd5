"""Validation of numbers and vectors read from a model description."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ModelError


def number(value: Any, name: str, *, minimum: float | None = 0.0, strict: bool = False,
            maximum: float | None = None) -> float:
    """Return ``value`` as a finite float or raise a ModelError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ModelError(f"{name}: must be a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ModelError(f"{name}: must be a finite number, got {x!r}")
    if minimum is not None:
        if strict and not x > minimum:
            raise ModelError(f"{name}: must be a finite number > {minimum:g}, got {x!r}")
        if not strict and not x >= minimum:
            raise ModelError(f"{name}: must be a finite number >= {minimum:g}, got {x!r}")
    if maximum is not None and x > maximum:
        if minimum is None:
            raise ModelError(f"{name}: must be a finite number <= {maximum:g}, got {x!r}")
        raise ModelError(f"{name}: must be between {minimum:g} and {maximum:g}, got {x!r}")
    return x


def vector(value: Any, name: str, size: int = 3) -> np.ndarray:
    """Return ``value`` as a finite float vector of ``size`` entries or raise."""
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple, np.ndarray)):
        raise ModelError(f"{name}: must be a list of {size} numbers, got {value!r}")
    if len(value) != size:
        raise ModelError(f"{name}: must be a list of {size} numbers, got {len(value)} entries")
    return np.array([number(v, f"{name}[{i}]", minimum=None) for i, v in enumerate(value)])

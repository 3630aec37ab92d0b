"""Checks of user-supplied numbers, shared by every entry point (private)."""

import math
from numbers import Real

import numpy as np

__all__ = ["LIMITS", "real_number", "real_vector"]


#: Largest magnitudes accepted: far beyond anything physical for this arm,
#: well inside what double precision integrates without overflow.
LIMITS = {"disturbance": 1e6, "t_final": 1e6, "payload": 1e4}


def real_number(name, value, *, positive=False, nonneg=False, limit=None):
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if positive and value <= 0:
        raise ValueError(f"{name} must be positive, got {value}")
    if nonneg and value < 0:
        raise ValueError(f"{name} must be non-negative, got {value}")
    if limit is not None and abs(value) > limit:
        raise ValueError(f"{name} = {value:g} is too large: at most {limit:g}")
    return value


def real_vector(name, value, n):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be {n} real numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise ValueError(
            f"{name} must have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr

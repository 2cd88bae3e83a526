"""Argument checks shared by the public entry points, and the command line's argument types.

Each raises ``TypeError`` for a wrong type and ``ValueError`` for a wrong
value, naming the parameter and what is allowed.
"""
from __future__ import annotations

import math
import numbers

import numpy as np


def real(name: str, value) -> float:
    """A finite real number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def positive(name: str, value) -> float:
    """A finite number > 0."""
    value = real(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return value


def non_negative(name: str, value) -> float:
    """A finite number >= 0 (zero switches a term off)."""
    value = real(name, value)
    if value < 0.0:
        raise ValueError(f"{name} must be >= 0 (0 switches the term off), got {value!r}")
    return value


def count(name: str, value) -> int:
    """An integer >= 0."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return int(value)


def finite_vector(name: str, value) -> tuple:
    """A length-3 sequence of finite reals, returned as a tuple of floats."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of 3 real numbers, got {value!r}") from None
    if arr.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return tuple(float(c) for c in arr)


def unit_vector(name: str, value) -> tuple:
    """A non-zero length-3 vector, returned normalised."""
    vec = np.array(finite_vector(name, value))
    norm = float(np.linalg.norm(vec))
    if norm == 0.0:
        raise ValueError(f"{name} must be a non-zero vector, got {value!r}")
    return tuple(float(c) for c in vec / norm)


def points(name: str, value, n: int | None = None) -> np.ndarray:
    """An (N, 3) array of finite reals (N = n when given)."""
    if value is None:
        raise TypeError(f"{name} must be an (N, 3) array of real numbers, got None")
    arr = np.asarray(value)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating)
                                   or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name} must be an (N, 3) array of real numbers, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ValueError(f"{name} must have shape ({n}, 3) to match position, got {arr.shape}")
    arr = arr.astype(np.float64)
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0][0])
        raise ValueError(f"{name} must be finite; row {bad} is {arr[bad].tolist()}")
    return arr


def choice(name: str, value, allowed) -> object:
    """One of a fixed set of values."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {tuple(allowed)}, got {value!r}")
    return value


def radii(name: str, radius, n: int, default: float) -> np.ndarray:
    """``radius`` as (n,) float64 radii [m]: a real scalar or an (n,) array, each finite and
    > 0; ``None`` gives ``default`` for every grain."""
    if radius is None:
        return np.full(n, default)
    arr = np.asarray(radius)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise TypeError(f"{name} must be a real scalar or an (N,) array, got dtype {arr.dtype}")
    arr = np.broadcast_to(arr.astype(np.float64), (n,)) if arr.ndim == 0 else arr.astype(np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} must be finite and > 0 [m] for every grain")
    return arr.copy()


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    import argparse
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value

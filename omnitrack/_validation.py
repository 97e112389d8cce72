"""Small input checks shared by the public functions.

Every check raises :class:`ValueError` (or :class:`TypeError`) whose message names the argument
in backticks and says what was expected, in the manner of :func:`scipy.integrate.solve_ivp`.
"""
from __future__ import annotations

import math

import numpy as np


def finite_float(value, name: str) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    if isinstance(value, bool):
        raise TypeError(f"`{name}` must be a real number, got a bool ({value!r}).")
    if isinstance(value, (str, bytes)):
        raise TypeError(f"`{name}` must be a real number, got the string {value!r}.")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be a real number, got {value!r}.") from None
    if not math.isfinite(number):
        raise ValueError(f"`{name}` must be finite, got {number!r}.")
    return number


def positive_float(value, name: str) -> float:
    """Return ``value`` as a float, or raise if it is not finite and strictly positive."""
    number = finite_float(value, name)
    if number <= 0.0:
        raise ValueError(f"`{name}` must be positive, got {number!r}.")
    return number


def nonnegative_float(value, name: str) -> float:
    """Return ``value`` as a float, or raise if it is not finite and non-negative."""
    number = finite_float(value, name)
    if number < 0.0:
        raise ValueError(f"`{name}` must be non-negative, got {number!r}.")
    return number


def integer(value, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an int ``>= minimum``; bools and non-integers are refused."""
    if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < minimum:
        expected = {1: "a positive integer", 0: "a non-negative integer"}.get(minimum, f"an integer >= {minimum}")
        raise ValueError(f"`{name}` must be {expected}, got {value!r}.")
    return int(value)


def vector3(value, name: str, *, nonnegative: bool = False, positive: bool = False) -> tuple:
    """Return ``value`` as a tuple of three finite floats, or raise naming ``name``."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be three real numbers, got {value!r}.") from None
    if array.shape != (3,):
        raise ValueError(f"`{name}` must have exactly three components, got shape {array.shape}.")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"`{name}` must be finite, got {array.tolist()}.")
    if positive and np.any(array <= 0.0):
        raise ValueError(f"`{name}` must be positive in every component, got {array.tolist()}.")
    if nonnegative and np.any(array < 0.0):
        raise ValueError(f"`{name}` must be non-negative in every component, got {array.tolist()}.")
    return tuple(float(v) for v in array)


def states(value, name: str) -> np.ndarray:
    """Return ``value`` as an array of shape ``(3,)`` or ``(N, 3)`` of finite floats."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be an array of real numbers of shape (3,) or (N, 3).") from None
    if array.ndim not in (1, 2) or array.shape[-1] != 3 or (array.ndim == 2 and array.shape[0] == 0):
        raise ValueError(f"`{name}` must have shape (3,) or (N, 3) with N >= 1, got shape {array.shape}.")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"`{name}` must be finite; it contains NaN or infinite values.")
    return array

"""Small input checks shared by the public functions.

Every check raises :class:`ValueError` (or :class:`TypeError`) whose message names the argument
in backticks and says what was expected, in the manner of :func:`scipy.integrate.solve_ivp`.
"""
from __future__ import annotations

import math

import numpy as np


def finite_float(value, name: str) -> float:
    """Return ``value`` as a float, or raise if it is not a finite real number."""
    if isinstance(value, (bool, np.bool_)):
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


#: The share of the machine's physical memory an output grid may take by default.
DEFAULT_MEMORY_SHARE = 0.5


def memory_share(value) -> float:
    """Return ``value`` as a share of memory in ``(0, 1]``, or raise naming `memory_share`."""
    share = positive_float(value, "memory_share")
    if share > 1.0:
        raise ValueError(f"`memory_share` must be in (0, 1] (a share of the machine's memory), got {share!r}.")
    return share


def physical_memory() -> int | None:
    """The machine's physical memory in bytes (``None`` where the system does not say)."""
    import os

    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def _gib(n_bytes: float) -> str:
    return f"{n_bytes / 2**30:.3g} GiB"


def check_memory(n_bytes: float, share: float, what: str, remedy: str) -> None:
    """Refuse, before it is allocated, an output estimated at ``n_bytes`` that exceeds ``share`` of
    the machine's memory: ``what`` names the argument and its size, ``remedy`` what to change."""
    total = physical_memory()
    if total is None or n_bytes <= share * total:
        return
    raise ValueError(f"{what} would need about {_gib(n_bytes)} of memory, more than `memory_share` = {share:g} "
                     f"of this machine's {_gib(total)}; {remedy}, or raise `memory_share`.")

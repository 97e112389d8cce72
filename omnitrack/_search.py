r"""Bisection of thresholds, many independent brackets at once.

Every threshold search of the package is the same search: a predicate of ``x`` that fails at the
lower end ``lo`` of a bracket and holds at its upper end ``hi`` (for a monotone predicate, it
holds exactly above some threshold), and a bracket narrowed by evaluating the predicate inside
it and keeping the sub-bracket across which it switches. :func:`bisect_brackets` does this for
many brackets together: each round it calls the predicate *once* with the interior points of all
brackets still active, so a batch of simulations behind the predicate runs in one call.

Options:

* midpoints arithmetic, :math:`(lo + hi)/2`, or geometric, :math:`\sqrt{lo\,hi}` (for a
  threshold known only to its order of magnitude);
* several points per round (a multisection, ``points`` equally spaced interior points, for a
  predicate whose cost hardly grows with the batch);
* an expansion phase first, which grows ``hi`` geometrically until the predicate holds there;
* a stopping rule: absolute width ``hi - lo <= xtol``, relative width ``hi/lo <= 1 + rel_tol``,
  or a fixed number of rounds.

:func:`least_holding` is the scalar case with expansion: the least ``x >= lo`` where a monotone
predicate holds, to the resolution of floating point. The module uses numpy only.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from ._validation import finite_float, integer, nonnegative_float, positive_float

__all__ = ["Brackets", "bisect_brackets", "least_holding", "MIDPOINTS"]

#: The kinds of interior points :func:`bisect_brackets` knows.
MIDPOINTS = ("arithmetic", "geometric")


@dataclasses.dataclass(frozen=True)
class Brackets:
    """What :func:`bisect_brackets` found: one final bracket per initial one.

    Attributes
    ----------
    lo, hi : ndarray of float, shape (n,)
        The final brackets: the predicate was found (or given) to fail at ``lo`` and to hold at
        ``hi``. ``hi`` is ``inf`` where the expansion phase reached ``expand_limit`` without the
        predicate holding (``lo`` is then the last point where it failed).
    evaluations : ndarray of int, shape (n,)
        Points at which each bracket had the predicate evaluated (expansion included).
    rounds : int
        Calls of the predicate.
    """

    lo: np.ndarray
    hi: np.ndarray
    evaluations: np.ndarray
    rounds: int

    @property
    def unbounded(self) -> np.ndarray:
        """Brackets whose expansion found no point where the predicate holds (``hi = inf``)."""
        return np.isinf(self.hi)


def _ends(lo, hi):
    try:
        lo = np.atleast_1d(np.asarray(lo, dtype=float))
        hi = np.atleast_1d(np.asarray(hi, dtype=float))
    except (TypeError, ValueError):
        raise TypeError(f"`lo` and `hi` must be real numbers or sequences of them, got {lo!r} and {hi!r}.") from None
    try:
        lo, hi = np.broadcast_arrays(lo, hi)
    except ValueError:
        raise ValueError(f"`lo` and `hi` must have one length, got shapes {lo.shape} and {hi.shape}.") from None
    if lo.ndim != 1:
        raise ValueError(f"`lo` and `hi` must be scalars or one-dimensional, got shape {lo.shape}.")
    for name, value in (("lo", lo), ("hi", hi)):
        if not np.all(np.isfinite(value)):
            raise ValueError(f"`{name}` must be finite, got {value.tolist()}.")
    if np.any(lo >= hi):
        raise ValueError(f"every bracket needs lo < hi; `lo` = {lo.tolist()}, `hi` = {hi.tolist()}.")
    return lo.copy(), hi.copy()


def _stopping_rule(xtol, rel_tol, iterations):
    given = [name for name, value in (("xtol", xtol), ("rel_tol", rel_tol), ("iterations", iterations))
             if value is not None]
    if len(given) != 1:
        raise ValueError("give exactly one stopping rule of `xtol`, `rel_tol` and `iterations`, "
                         f"got {', '.join(f'`{g}`' for g in given) or 'none'}.")
    if xtol is not None:
        return "xtol", nonnegative_float(xtol, "xtol")
    if rel_tol is not None:
        return "rel_tol", positive_float(rel_tol, "rel_tol")
    return "iterations", integer(iterations, "iterations", 0)


def _interior(lo, hi, points, geometric):
    """``points`` interior points of each bracket, shape (n, points), increasing along a row."""
    if points == 1:  # the exact midpoints
        mid = np.sqrt(lo * hi) if geometric else 0.5 * (lo + hi)
        return mid[:, None]
    j = np.arange(1, points + 1)
    if geometric:
        return lo[:, None] * (hi / lo)[:, None] ** (j / (points + 1))
    # numpy.linspace(lo, hi, points + 2)[1:-1] of each bracket, to the last bit
    return lo[:, None] + j * ((hi - lo) / (points + 1))[:, None]


def _verdicts(holds, x, index):
    out = holds(x, index)
    out = np.asarray(out)
    if out.shape != x.shape:
        raise ValueError(f"`holds` returned shape {out.shape} for {x.size} points; "
                         "it must return one bool per point, shape (n,).")
    if out.dtype != bool:
        raise ValueError(f"`holds` must return a bool array, got dtype {out.dtype}.")
    return out


def bisect_brackets(holds: Callable[[np.ndarray, np.ndarray], np.ndarray], lo, hi, *,
                    midpoint: str = "arithmetic", xtol: float | None = None,
                    rel_tol: float | None = None, iterations: int | None = None, points: int = 1,
                    expand: float | None = None, expand_limit: float = math.inf,
                    max_rounds: int = 2000) -> Brackets:
    r"""Narrow many brackets ``[lo, hi]`` of a threshold together, one call of ``holds`` per round.

    For each bracket the predicate is taken to fail at ``lo`` and hold at ``hi`` (not checked:
    evaluate the ends first if they are not known). Each round evaluates ``points`` interior
    points of every active bracket in one call and keeps, per bracket, the sub-bracket between
    the least point where the predicate holds and the point before it. A bracket stops when its
    stopping rule is met or when floating point leaves no room for its interior points (so
    ``xtol=0`` narrows to adjacent floats). If the predicate is not monotone the result is *a*
    switching point. The verdicts of a call are applied as soon as it returns, so ``holds`` may
    keep per-bracket records of its own (indexed by ``index``).

    Parameters
    ----------
    holds : callable
        ``holds(x, index)``: ``x`` a 1-D float array of points, ``index`` the int array (same
        length) of the bracket each belongs to (the ``points`` of a bracket are consecutive and
        increasing); returns a bool array of the shape of ``x``, True where the predicate holds.
        Never called with no points.
    lo, hi : float or 1-D array_like
        The brackets, ``lo < hi``, finite (broadcast against each other).
    midpoint : {"arithmetic", "geometric"}
        Interior points equally spaced in ``x`` (``(lo + hi) / 2`` for one point) or in
        ``log x`` (``sqrt(lo * hi)``; needs ``lo > 0``).
    xtol : float, optional
        Stop a bracket when ``hi - lo <= xtol`` (>= 0).
    rel_tol : float, optional
        Stop a bracket when ``hi / lo <= 1 + rel_tol`` (> 0; needs ``lo > 0``).
    iterations : int, optional
        Narrow every bracket exactly this many rounds (>= 0). Exactly one of ``xtol``,
        ``rel_tol``, ``iterations`` must be given; they are checked before each round, so a
        bracket already narrow enough costs no evaluation.
    points : int
        Interior points per bracket and round (>= 1); each round shrinks a bracket by
        ``points + 1``.
    expand : float, optional
        First grow each bracket: while the predicate fails at ``hi``, ``lo`` becomes ``hi`` and
        ``hi`` is multiplied by ``expand`` (> 1; needs ``hi > 0``), all brackets in one call per
        step. Without it the predicate is not evaluated at the ends.
    expand_limit : float
        A bracket whose ``hi`` would exceed this is given up: ``hi = inf``, no bisection.
    max_rounds : int
        Upper limit on the rounds of the narrowing (not of the expansion), for any rule (>= 0).

    Returns
    -------
    Brackets

    Examples
    --------
    Three thresholds found to 1e-6 in one batch per round:

    >>> found = bisect_brackets(lambda x, i: x >= np.array([0.1, 0.5, 0.9])[i], [0.0] * 3, 1.0, xtol=1e-6)
    >>> found.hi.round(5).tolist(), found.rounds
    ([0.1, 0.5, 0.9], 20)

    Geometric, with the bracket grown from [1, 2] until it holds:

    >>> found = bisect_brackets(lambda x, i: x >= 300.0, 1.0, 2.0, midpoint="geometric",
    ...                         rel_tol=1e-3, expand=2.0)
    >>> bool(found.lo[0] < 300.0 <= found.hi[0] <= 1.001 * found.lo[0]), found.evaluations.tolist()
    (True, [19])
    """
    if not callable(holds):
        raise TypeError(f"`holds` must be callable, got {holds!r}.")
    lo, hi = _ends(lo, hi)
    if midpoint not in MIDPOINTS:
        raise ValueError(f"`midpoint` must be one of {', '.join(map(repr, MIDPOINTS))}, got {midpoint!r}.")
    geometric = midpoint == "geometric"
    rule, tol = _stopping_rule(xtol, rel_tol, iterations)
    if (geometric or rule == "rel_tol") and np.any(lo <= 0):
        why = "geometric midpoints" if geometric else "a relative width"
        raise ValueError(f"`lo` must be positive for {why}, got {lo.tolist()}.")
    points = integer(points, "points", 1)
    max_rounds = integer(max_rounds, "max_rounds", 0)
    n = lo.size
    evaluations = np.zeros(n, dtype=int)
    rounds = 0
    open_ = np.ones(n, dtype=bool)  # still to be narrowed

    if expand is not None:
        expand = finite_float(expand, "expand")
        if expand <= 1.0:
            raise ValueError(f"`expand` must exceed 1, got {expand!r}.")
        if np.any(hi <= 0):
            raise ValueError(f"`hi` must be positive to be expanded, got {hi.tolist()}.")
        if expand_limit != math.inf:
            expand_limit = positive_float(expand_limit, "expand_limit")
        growing = np.arange(n)
        while growing.size:
            verdict = _verdicts(holds, hi[growing], growing)
            rounds += 1
            evaluations[growing] += 1
            growing = growing[~verdict]
            lo[growing] = hi[growing]
            with np.errstate(over="ignore"):  # an overflow to inf is beyond any limit
                hi[growing] *= expand
            beyond = ~(hi[growing] <= expand_limit) | np.isinf(hi[growing])
            hi[growing[beyond]] = math.inf
            open_[growing[beyond]] = False
            growing = growing[~beyond]

    done_rounds = 0
    while done_rounds < max_rounds:
        if rule == "xtol":
            open_ &= hi - lo > tol
        elif rule == "rel_tol":
            open_ &= hi / lo > 1.0 + tol
        elif done_rounds >= tol:
            break
        active = np.flatnonzero(open_)
        if active.size == 0:
            break
        inner = _interior(lo[active], hi[active], points, geometric)
        grid = np.concatenate([lo[active, None], inner, hi[active, None]], axis=1)
        room = np.all(np.diff(grid, axis=1) > 0, axis=1)
        open_[active[~room]] = False
        active, inner, grid = active[room], inner[room], grid[room]
        if active.size == 0:
            break
        verdict = _verdicts(holds, inner.ravel(), np.repeat(active, points)).reshape(inner.shape)
        rounds += 1
        done_rounds += 1
        evaluations[active] += points
        full = np.concatenate([np.zeros((active.size, 1), bool), verdict,
                               np.ones((active.size, 1), bool)], axis=1)
        k = np.argmax(full, axis=1)  # the least point where it holds (>= 1)
        rows = np.arange(active.size)
        lo[active] = grid[rows, k - 1]
        hi[active] = grid[rows, k]
    return Brackets(lo=lo, hi=hi, evaluations=evaluations, rounds=rounds)


def least_holding(holds: Callable[[float], bool], lo: float, hi: float, *, expand: float = 2.0,
                  expand_limit: float = math.inf) -> float:
    """The least ``x >= lo`` at which a predicate increasing in ``x`` holds, to float resolution.

    ``lo`` if it holds there; else :func:`bisect_brackets` from ``[lo, hi]`` with ``hi`` first
    expanded by the factor ``expand`` until it holds, arithmetic midpoints, ``xtol=0``: the
    result is a float at which ``holds`` is True next to one at which it is False. ``inf`` if
    ``hi`` would exceed ``expand_limit`` first.

    Parameters
    ----------
    holds : callable
        ``holds(x)`` for a float ``x`` returns a bool.
    lo, hi : float
        ``lo < hi``, ``hi > 0``.
    expand, expand_limit : float
        See :func:`bisect_brackets`.

    Examples
    --------
    >>> x = least_holding(lambda x: x * x >= 2.0, 0.0, 1.0)
    >>> bool(x * x >= 2.0 and np.nextafter(x, 0.0) ** 2 < 2.0), round(x, 12)
    (True, 1.414213562373)
    >>> least_holding(lambda x: x >= -1.0, 0.0, 1.0), least_holding(lambda x: False, 0.0, 1.0, expand_limit=1e3)
    (0.0, inf)
    """
    if not callable(holds):
        raise TypeError(f"`holds` must be callable, got {holds!r}.")
    lo = finite_float(lo, "lo")
    if holds(lo):
        return lo

    def each(x, index):
        return np.array([bool(holds(float(v))) for v in x])

    return float(bisect_brackets(each, lo, hi, xtol=0.0, expand=expand, expand_limit=expand_limit).hi[0])

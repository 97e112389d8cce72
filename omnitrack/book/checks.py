"""Named checks for the book: each prints what it verified and raises when it does not hold.

A chapter states a claim with one of these functions; the returned :class:`Check` displays as one
line (``holds: ...``), and a failed check raises :class:`CheckFailed`, so the notebook, nbval and
the book build all fail with it.

Examples
--------
>>> check("1 + 1 = 2", 1 + 1 == 2)
holds: 1 + 1 = 2
>>> check_close("pi", 3.14159, 3.14159265, rtol=1e-6)
holds: pi: 3.14159 vs 3.141593 (relative difference at most 1e-06)
>>> import sympy as sp
>>> x = sp.Symbol("x")
>>> check_identity("a matrix identity", sp.Matrix([[sp.sin(x)**2 + sp.cos(x)**2 - 1]]))
holds: a matrix identity: difference simplifies to 0
"""
from __future__ import annotations

import dataclasses
import math

__all__ = ["Check", "CheckFailed", "check", "check_close", "check_identity"]


class CheckFailed(AssertionError):
    """A claim the book makes did not hold."""


@dataclasses.dataclass(frozen=True)
class Check:
    """The outcome of a check that held (a failed one raises instead)."""

    name: str
    detail: str = ""

    def __repr__(self) -> str:
        return f"holds: {self.name}" + (f": {self.detail}" if self.detail else "")


def check(name: str, holds, detail: str = "") -> Check:
    """Require ``holds`` to be true; return a :class:`Check` or raise :class:`CheckFailed`."""
    if not bool(holds):
        raise CheckFailed(f"does not hold: {name}" + (f": {detail}" if detail else ""))
    return Check(name, detail)


def _digits_within(tolerance: float, scale: float) -> int:
    """Significant digits that a tolerance ``tolerance`` on a value of size ``scale`` leaves
    meaningful: one more than the decades between them, from 2 to 8."""
    if not (tolerance > 0 and scale > 0):
        return 8
    return max(2, min(8, math.ceil(math.log10(scale / tolerance)) + 1))


def check_close(name: str, value: float, expected: float, *, rtol: float = 1e-9,
                atol: float = 0.0) -> Check:
    """Require ``|value - expected| <= atol + rtol |expected|`` (both finite).

    A check that holds shows both numbers to the digits its tolerance leaves meaningful and the
    bound it verified, not the difference itself: a difference far below the tolerance is
    rounding noise, which another machine would print otherwise. A check that fails shows the
    difference.
    """
    value, expected = float(value), float(expected)
    if not (math.isfinite(value) and math.isfinite(expected)):
        raise CheckFailed(f"does not hold: {name}: non-finite value {value!r} vs {expected!r}")
    diff = abs(value - expected)
    bound = atol + rtol * abs(expected)
    ok = diff <= bound
    if not ok:
        rel = diff / abs(expected) if expected else math.inf
        detail = (f"{value:.10g} vs {expected:.10g} (relative difference {rel:.2g} > {rtol:g})" if rtol and expected
                  and not atol else f"{value:.10g} vs {expected:.10g} (difference {diff:.2g} > {bound:g})")
        return check(name, False, detail)
    d = _digits_within(bound, max(abs(value), abs(expected)))
    within = (f"relative difference at most {rtol:g}" if rtol and expected and not atol
              else f"difference at most {bound:.2g}")
    return check(name, True, f"{value:.{d}g} vs {expected:.{d}g} ({within})")


def check_identity(name: str, lhs, rhs=0, *, simplify=None) -> Check:
    """Require the sympy expressions (or matrices) ``lhs`` and ``rhs`` to be identical.

    The difference is simplified (``sympy.simplify`` after ``trigsimp``/``expand``, or the given
    ``simplify`` function) and must be exactly zero; sampling is never used. For large
    trigonometric expressions pass ``simplify=omnitrack.book.trig.trig_reduce``: ``simplify`` and
    ``trigsimp`` on a large sum can take minutes under one Python hash seed and a second under
    another.
    """
    import sympy as sp

    lhs, rhs = sp.sympify(lhs), sp.sympify(rhs)
    if isinstance(lhs, sp.MatrixBase) and rhs == 0:
        rhs = sp.zeros(*lhs.shape)
    diff = lhs - rhs
    if simplify is None:
        def simplify(expr):
            return sp.simplify(sp.trigsimp(sp.expand(expr)))
    if isinstance(diff, sp.MatrixBase):
        reduced = diff.applyfunc(simplify)
        zero = reduced == sp.zeros(*diff.shape)
    else:
        reduced = simplify(diff)
        zero = reduced == 0
    return check(name, zero, "difference simplifies to 0" if zero else f"difference is {reduced}")


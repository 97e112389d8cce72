r"""Exact trigonometric normal forms for the book's symbolic computations.

The derivation of the model (chapter 02, equations (2.1)-(2.6), :mod:`omnitrack.book.derivation`),
the second derivation by Kane's method (``omnitrack.book.multibody``) and the proof steps of
Theorems 1 and 2 (chapters 03 and 04, :mod:`omnitrack.book.lyapunov`) decide every identity with
:func:`trig_reduce` and show their results with :func:`trig_compact`.

Simplification is kept cheap and deterministic: :func:`trig_reduce` (``expand_trig``, ``expand``
and a polynomial normal form) decides identities, and ``trigsimp`` only ever sees the small
groups that :func:`trig_compact` folds for display -- never ``simplify`` or ``trigsimp`` on a
large expression, whose running time and result change with Python's hash seed.

Importing this module imports sympy; ``import omnitrack`` does not.
"""
from __future__ import annotations

import sympy as sp

__all__ = ["trig_reduce", "trig_compact"]


def _reduce_circle(expr, sine, cosine):
    """Replace every power sine**k, k >= 2, by sine**(k mod 2) (1 - cosine**2)**(k // 2)."""
    if not expr.has(sine):
        return expr
    poly = sp.Poly(expr, sine)
    return sp.expand(sum(coeff * sine**(k % 2) * (1 - cosine**2)**(k // 2) for (k,), coeff in poly.terms()))


def trig_reduce(expr):
    r"""Exact canonical form of a polynomial in sines and cosines of independent angles.

    Every :math:`\sin, \cos` of a sum such as :math:`q_3 + 2\pi/3` or :math:`\alpha + q_3` is
    expanded (``expand_trig``) into sines and cosines of single symbols (:math:`q_3, \alpha`, or
    any other angle symbol); each pair :math:`\sin\beta, \cos\beta` is then treated as two
    polynomial variables and every :math:`\sin^2\beta` replaced by :math:`1 - \cos^2\beta`. The
    relations :math:`\sin^2\beta + \cos^2\beta = 1` of distinct angles form a Groebner basis, so
    this normal form is unique: an expression is identically zero iff ``trig_reduce`` returns 0.
    Works entry-wise on matrices; much cheaper than ``simplify``. :func:`trig_compact`
    rewrites a result for display.

    Raises
    ------
    ValueError
        If a sine or cosine has an argument that does not expand into single symbols
        (e.g. :math:`\sin q_3^2`).

    Examples
    --------
    >>> q3 = sp.Symbol("q3", real=True)
    >>> trig_reduce(sum(sp.sin(q3 + 2 * sp.pi * j / 3)**2 for j in range(3)))
    3/2
    """
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(trig_reduce)
    expr = sp.expand_trig(sp.sympify(expr))
    numer, denom = sp.fraction(sp.together(expr))
    if any(isinstance(x, sp.Add) for x in sp.preorder_traversal(denom)):
        # a rational function with a non-monomial denominator: reduce numerator and denominator
        return sp.cancel(_reduce_polynomial(numer) / _reduce_polynomial(denom))
    return sp.expand(_reduce_polynomial(numer) / denom)


def _reduce_polynomial(expr):
    """The normal form of :func:`trig_reduce` for an expression whose denominators are monomials."""
    expr = sp.expand(expr)
    trig = expr.atoms(sp.sin, sp.cos)
    bad = [t for t in trig if not t.args[0].is_Symbol]
    if bad:
        raise ValueError(f"`expr` has sines or cosines of non-symbols: {sorted(map(str, bad))}")
    angles = sorted({t.args[0] for t in trig}, key=str)
    pairs = [(sp.Dummy(f"s_{b}"), sp.Dummy(f"c_{b}")) for b in angles]
    forward = {}
    for b, (sb, cb) in zip(angles, pairs):
        forward[sp.sin(b)] = sb
        forward[sp.cos(b)] = cb
    expr = sp.expand(expr.xreplace(forward))
    for sb, cb in pairs:
        expr = _reduce_circle(expr, sb, cb)
    return sp.expand(expr.xreplace({v: k for k, v in forward.items()}))


def trig_compact(expr):
    r"""For display: the normal form of :func:`trig_reduce`, with sums of angles folded back.

    The expression is brought to the normal form of :func:`trig_reduce`, its terms are grouped by
    the part that holds no sine or cosine, each group's (small) trigonometric coefficient is
    folded by ``trigsimp`` -- so :math:`\sin\alpha\cos q_3 + \cos\alpha\sin q_3` becomes
    :math:`\sin(\alpha + q_3)` -- and common factors are pulled out (``factor_terms``). Works
    entry-wise on matrices.

    ``trigsimp`` is never applied to the whole expression: on a large sum its running time and
    its result depend on the order of sympy's internal sets, which changes with Python's hash seed
    (on the first row of the body-frame equations (2.4) it took 0.5 s under one seed and 81 s
    under another; on all three rows, more than 15 minutes under a third). The groups it sees
    here have a handful of terms in at most a few angles: the whole of (2.4) is folded in about
    half a second, with the same result under every seed tried.

    Examples
    --------
    >>> alpha, q3 = sp.symbols("alpha q3", real=True)
    >>> m0, d = sp.symbols("m0 d", positive=True)
    >>> trig_compact(m0 * d * (sp.sin(alpha) * sp.cos(q3) + sp.cos(alpha) * sp.sin(q3)) + m0)
    m0*(d*sin(alpha + q3) + 1)
    """
    if isinstance(expr, sp.MatrixBase):
        return expr.applyfunc(trig_compact)
    expr = sp.expand_trig(sp.sympify(expr))
    numer, denom = sp.fraction(sp.together(expr))
    if any(isinstance(x, sp.Add) for x in sp.preorder_traversal(denom)):
        return sp.factor_terms(_compact_polynomial(_reduce_polynomial(numer))
                               / _compact_polynomial(_reduce_polynomial(denom)))
    return sp.factor_terms(_compact_polynomial(sp.expand(_reduce_polynomial(numer) / denom)))


def _compact_polynomial(expr):
    """Group the terms of an expanded expression by their part free of sines and cosines and fold
    each group's trigonometric coefficient with ``trigsimp``."""
    groups: dict = {}
    for term in sp.Add.make_args(sp.expand(expr)):
        trig, rest = [], []
        for factor in sp.Mul.make_args(term):
            base = factor.base if factor.is_Pow else factor
            (trig if isinstance(base, (sp.sin, sp.cos)) or factor.is_Number else rest).append(factor)
        key = sp.Mul(*rest)
        groups[key] = groups.get(key, sp.S.Zero) + sp.Mul(*trig)
    # sorted by a printed key, so the order in which the groups are folded never depends on hashing
    return sp.Add(*(key * sp.trigsimp(coefficient)
                    for key, coefficient in sorted(groups.items(), key=lambda kv: sp.srepr(kv[0]))))

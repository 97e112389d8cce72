r"""The sufficient conditions of Theorems 1 and 2, evaluated for given parameters and gains.

Both come from bounding the cross terms of the Lyapunov derivative (3.12) with (2.7),

.. math::

    |c(q_3)\dot q^{(0)}_3 - m_2 \dot q^{(0)}_2| + \ldots \le K := m_0 d\, \eta_2 + m_2 \eta_1,

and asking the quadratic form in :math:`(|\dot e_1|, |\dot e_2|, |\dot e_3|)` left after subtracting
:math:`\varepsilon(\dot e_1^2 + \dot e_2^2 + 2a^2 \dot e_3^2)` to be negative semidefinite.
"""
from __future__ import annotations

import dataclasses
import math

from ._search import least_holding
from ._validation import positive_float, vector3
from .parameters import RobotParameters
from .reference import CallableReference, HarmonicReference, ReferenceBounds, SampledReference

__all__ = ["ConditionReport", "theorem1_condition", "theorem2_condition", "cross_term_bound"]


@dataclasses.dataclass(frozen=True)
class ConditionReport:
    """Whether a theorem's condition holds, by what margin, and what would make it hold.

    Attributes
    ----------
    theorem : str
        ``"Theorem 1, (3.3)"`` or ``"Theorem 2, (3.19)"``.
    holds : bool
    lhs, rhs : float
        The two sides of the decisive inequality (``lhs >= rhs`` resp. ``lhs > rhs``).
    margin : float
        ``lhs - rhs``.
    ratio : float
        ``lhs / rhs`` (above 1 when the inequality holds).
    h_min : float
        Least damping h for which the condition holds (infimum for a strict inequality), other
        quantities fixed.
    mu3_min : float or None
        Least angular velocity gain mu3 for which (3.3) holds (Theorem 1 only).
    eps : float
        The epsilon used.
    eps_max : float
        Largest epsilon for which the condition holds (0 if none does).
    K : float
        The cross-term bound :math:`m_0 d \\eta_2 + m_2 \\eta_1`.
    bounds_from : str
        Where the bounds (2.7) behind ``K`` came from: ``"bounds"`` or ``"reference"`` (given by
        the caller), or ``"the paper's ellipse (4.2), assumed"`` when neither was given.
    """

    theorem: str
    holds: bool
    lhs: float
    rhs: float
    margin: float
    ratio: float
    h_min: float
    mu3_min: float | None
    eps: float
    eps_max: float
    K: float
    bounds_from: str = "bounds"

    def __str__(self) -> str:
        verdict = "holds" if self.holds else "does not hold"
        extra = f", least mu3 {self.mu3_min:.6g}" if self.mu3_min is not None else ""
        assumed = f"; bounds (2.7) of {self.bounds_from}" if self.bounds_from == PAPER_ELLIPSE else ""
        return (f"{self.theorem} {verdict}: {self.lhs:.6g} vs {self.rhs:.6g} (margin {self.margin:.6g}, "
                f"ratio {self.ratio:.4g}); least h {self.h_min:.6g}{extra}; eps = {self.eps:g}, "
                f"largest eps {self.eps_max:.6g}{assumed}")


def cross_term_bound(params: RobotParameters, bounds: ReferenceBounds) -> float:
    r"""The bound :math:`K = m_0 d \eta_2 + m_2 \eta_1` of the cross terms in (3.13)."""
    return params.m0d * bounds.eta2 + params.m2 * bounds.eta1


#: What a condition check says it assumed when given neither ``bounds`` nor ``reference``.
PAPER_ELLIPSE = "the paper's ellipse (4.2), assumed"


def _defaults(params, bounds, reference, eps):
    params = RobotParameters.paper() if params is None else params
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {params!r}.")
    if bounds is not None and reference is not None:
        raise TypeError("give the bounds (2.7) as `bounds` or through `reference`, not both.")
    if reference is not None:
        if not isinstance(reference, (HarmonicReference, SampledReference, CallableReference)):
            raise TypeError("`reference` must be a HarmonicReference, a SampledReference or a CallableReference, "
                            f"got {reference!r}.")
        bounds, source = reference.bounds(), "reference"
    elif bounds is None:
        bounds, source = HarmonicReference.paper().bounds(), PAPER_ELLIPSE
    else:
        source = "bounds"
    if not isinstance(bounds, ReferenceBounds):
        raise TypeError(f"`bounds` must be a ReferenceBounds, got {bounds!r}.")
    return params, bounds, source, positive_float(eps, "eps")


def _theorem1_sides(h, mu, a, K, eps):
    a1, a2 = h + mu[0] - eps, h + mu[1] - eps
    lhs = 4.0 * (2.0 * a * a * (h - eps) + mu[2])
    if a1 <= 0 or a2 <= 0:
        return lhs, math.inf, False
    rhs = K * K * (1.0 / a1 + 1.0 / a2)
    return lhs, rhs, lhs >= rhs


def theorem1_condition(mu, *, params: RobotParameters | None = None,
                       bounds: ReferenceBounds | None = None, reference=None,
                       eps: float = 1e-3) -> ConditionReport:
    r"""Evaluate condition (3.3) of Theorem 1 (the unbounded controller (3.1)-(3.2)).

    .. math::

        h + \mu_j > \varepsilon \;(j=1,2), \qquad
        4\big(2a^2(h-\varepsilon) + \mu_3\big) \ge
        (m_0 d\,\eta_2 + m_2\eta_1)^2 \Big(\frac{1}{h-\varepsilon+\mu_1} + \frac{1}{h-\varepsilon+\mu_2}\Big)

    (the paper prints the first part as ``>=``; equality would leave the second undefined).

    Parameters
    ----------
    mu : sequence of 3 floats
        Velocity gains of (3.2).
    params : RobotParameters, optional
        The paper's (4.1) by default.
    bounds : ReferenceBounds, optional
        Bounds (2.7) of the reference.
    reference : HarmonicReference or CallableReference, optional
        The reference, whose bounds (2.7) are used instead (``reference.bounds()``). With neither
        ``bounds`` nor ``reference`` the check assumes the paper's ellipse (4.2) and says so
        (``bounds_from``, and the report's text).
    eps : float
        The epsilon of (3.3), > 0.

    Examples
    --------
    >>> report = theorem1_condition((35, 35, 20))
    >>> report.holds, round(report.ratio, 3)
    (True, 1.81)
    """
    params, bounds, source, eps = _defaults(params, bounds, reference, eps)
    mu = vector3(mu, "mu")
    a, K, h = params.a, cross_term_bound(params, bounds), params.h
    lhs, rhs, holds = _theorem1_sides(h, mu, a, K, eps)

    def gap_h(hh):
        l, r, _ = _theorem1_sides(hh, mu, a, K, eps)
        return l - r if math.isfinite(r) else -1.0

    h_lo = max(0.0, eps - min(mu[0], mu[1]) + 1e-12)
    # least h with gap_h(h) >= 0, to float resolution (gap_h increases with h); inf beyond 1e12
    h_min = least_holding(lambda hh: gap_h(hh) >= 0, h_lo, max(1.0, 2 * h_lo), expand=2.0,
                          expand_limit=1e12)
    a1, a2 = h + mu[0] - eps, h + mu[1] - eps
    mu3_min = (max(0.0, K * K * (1 / a1 + 1 / a2) / 4.0 - 2 * a * a * (h - eps))
               if a1 > 0 and a2 > 0 else math.inf)

    def gap_eps(ee):
        l, r, _ = _theorem1_sides(h, mu, a, K, ee)
        return l - r if math.isfinite(r) else -1.0

    eps_max = _largest(gap_eps, min(h + min(mu[0], mu[1]), h + mu[2] / (2 * a * a)))
    return ConditionReport("Theorem 1, (3.3)", bool(holds), lhs, rhs, lhs - rhs,
                           lhs / rhs if rhs else math.inf, h_min, mu3_min, eps, eps_max, K, source)


def _largest(fun, hi):
    """Largest x in (0, hi) with fun(x) >= 0 for a fun decreasing in x; 0 if none."""
    from scipy.optimize import brentq

    lo = 1e-300
    if hi <= lo or fun(lo) < 0:
        return 0.0
    hi = hi * (1 - 1e-12)
    if fun(hi) >= 0:
        return hi
    return brentq(fun, lo, hi, xtol=1e-14, rtol=1e-14)


def theorem2_condition(*, params: RobotParameters | None = None, bounds: ReferenceBounds | None = None,
                       reference=None, eps: float = 1e-3) -> ConditionReport:
    r"""Evaluate condition (3.19) of Theorem 2 (the bounded controller (3.16)-(3.17)).

    .. math::

        h > \varepsilon + \frac{m_0 d\,\eta_2 + m_2 \eta_1}{2a}

    It is exactly the condition for the quadratic form (3.24) to be negative semidefinite; it
    does not involve the gains gamma. ``params``, ``bounds``, ``reference`` and ``eps`` are as in
    :func:`theorem1_condition`: with neither ``bounds`` nor ``reference`` it assumes the paper's
    ellipse (4.2), and says so.

    Examples
    --------
    >>> report = theorem2_condition()
    >>> report.holds, round(report.h_min, 3)
    (False, 64.101)
    """
    params, bounds, source, eps = _defaults(params, bounds, reference, eps)
    K = cross_term_bound(params, bounds)
    h = params.h
    rhs = eps + K / (2.0 * params.a)
    return ConditionReport("Theorem 2, (3.19)", bool(h > rhs), h, rhs, h - rhs, h / rhs, rhs, None,
                           eps, max(0.0, h - K / (2.0 * params.a)), K, source)

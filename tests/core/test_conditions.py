"""The sufficient conditions (3.3) of Theorem 1 and (3.19) of Theorem 2, the quadratic forms they
make negative semidefinite, and the Lyapunov derivative (3.12) they bound."""
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from omnitrack import (BoundedController, ReferenceBounds, UnboundedController, forward_dynamics,
                       mass_matrix, theorem1_condition, theorem2_condition)
from omnitrack.conditions import cross_term_bound

EPS = 1e-3          # the default epsilon of both conditions
K_PAPER = 32.05     # m0 d eta2 + m2 eta1 = 20 * 0.05 * 10 + 0.735 * 30 = 10 + 22.05
A_PAPER = 0.25
H_PAPER = 9.0

components = st.floats(-1e3, 1e3, allow_nan=False)


def theorem1_sides(h, mu, eps=EPS, K=K_PAPER, a=A_PAPER):
    """Closed form of (3.3): lhs = 4 (2 a^2 (h - eps) + mu3), rhs = K^2 (1/(h - eps + mu1) + 1/(h - eps + mu2))."""
    return 4 * (2 * a * a * (h - eps) + mu[2]), K * K * (1 / (h - eps + mu[0]) + 1 / (h - eps + mu[1]))


def quadratic_form_33(x, y, z, h, mu, eps=EPS, K=K_PAPER, a=A_PAPER):
    """The bound of (3.12) minus eps (x^2 + y^2 + 2 a^2 z^2), with the cross coefficients replaced by
    their bound K (x, y, z stand for e1', e2', e3'); (3.3) makes it negative semidefinite.
    With mu = 0 it is the form (3.24) of Theorem 2."""
    return (-(h + mu[0] - eps) * x * x - (h + mu[1] - eps) * y * y - (2 * a * a * (h - eps) + mu[2]) * z * z
            + K * abs(x) * abs(z) + K * abs(y) * abs(z))


def maximizer(h, mu, eps=EPS, K=K_PAPER):
    """(x, y, z) maximizing the form on z = 1: x = K / (2 (h - eps + mu1)), y likewise."""
    return K / (2 * (h - eps + mu[0])), K / (2 * (h - eps + mu[1])), 1.0


def test_cross_term_bound_paper(params, reference):
    """Reference: K = m0 d eta2 + m2 eta1 = 1 * 10 + 0.735 * 30 = 32.05 (closed form, (3.13))."""
    assert cross_term_bound(params, reference.bounds()) == pytest.approx(K_PAPER, rel=1e-14)


def test_theorem1_paper_gains_hold():
    """Reference: (3.3) in closed form for (4.1), (4.2), mu = (35, 35, 20), eps = 1e-3:
    lhs = 4 (2 * 0.0625 * 8.999 + 20) = 84.4995, rhs = 32.05^2 * 2 / 43.999 = 46.69..., ratio 1.81."""
    report = theorem1_condition((35, 35, 20))
    lhs, rhs = theorem1_sides(H_PAPER, (35, 35, 20))
    assert lhs == pytest.approx(84.4995, rel=1e-14)
    assert report.lhs == pytest.approx(lhs, rel=1e-13)
    assert report.rhs == pytest.approx(rhs, rel=1e-13)
    assert report.holds and report.margin == pytest.approx(lhs - rhs, rel=1e-12)
    assert report.ratio == pytest.approx(lhs / rhs, rel=1e-12) and round(report.ratio, 2) == 1.81
    assert report.K == pytest.approx(K_PAPER, rel=1e-14)
    assert report.eps == EPS and report.theorem == "Theorem 1, (3.3)"
    assert "holds" in str(report) and "Theorem 1" in str(report)


def test_theorem1_paper_gains_need_no_damping():
    """Closed form: at h = 0, lhs = 4 (20 - 2 a^2 eps) = 79.9995 > rhs = 2 K^2 / (35 - eps) = 58.70,
    so the least damping for mu = (35, 35, 20) is h_min = 0."""
    lhs, rhs = theorem1_sides(0.0, (35, 35, 20))
    assert lhs > rhs
    assert theorem1_condition((35, 35, 20)).h_min == 0.0


def test_theorem1_h_min_without_velocity_gains(params):
    """Closed form: with mu = 0, (3.3) reads 8 a^2 (h - eps) >= 2 K^2 / (h - eps), i.e.
    h >= eps + K / (2 a) = eps + 64.1 -- the same threshold as (3.19) of Theorem 2."""
    report = theorem1_condition((0, 0, 0))
    assert not report.holds
    assert report.h_min == pytest.approx(EPS + K_PAPER / (2 * A_PAPER), rel=1e-12)
    assert report.h_min == pytest.approx(theorem2_condition().h_min, rel=1e-12)
    at_min = theorem1_condition((0, 0, 0), params=params.with_damping(report.h_min))
    assert at_min.margin == pytest.approx(0.0, abs=1e-10 * at_min.lhs)
    assert theorem1_condition((0, 0, 0), params=params.with_damping(report.h_min * (1 + 1e-9))).holds
    assert not theorem1_condition((0, 0, 0), params=params.with_damping(report.h_min * (1 - 1e-9))).holds


@pytest.mark.parametrize("mu", [(1.0, 1.0, 0.1), (5.0, 2.0, 0.5), (0.0, 30.0, 1.0), (100.0, 0.0, 0.0)])
def test_theorem1_h_min_makes_the_margin_zero(params, mu):
    """Independent computation: the closed-form margin of (3.3) vanishes at the reported h_min
    (evaluated with params.with_damping(h_min)), is negative just below and positive just above."""
    report = theorem1_condition(mu)
    assert not report.holds
    lhs, rhs = theorem1_sides(report.h_min, mu)
    assert lhs - rhs == pytest.approx(0.0, abs=1e-10 * lhs)
    at_min = theorem1_condition(mu, params=params.with_damping(report.h_min))
    assert at_min.margin == pytest.approx(0.0, abs=1e-10 * at_min.lhs)
    below = theorem1_sides(report.h_min * (1 - 1e-7), mu)
    above = theorem1_sides(report.h_min * (1 + 1e-7), mu)
    assert below[0] < below[1] and above[0] > above[1]


@pytest.mark.parametrize("mu", [(35.0, 35.0, 20.0), (1.0, 1.0, 0.1), (5.0, 2.0, 0.5)])
def test_theorem1_mu3_min_makes_the_margin_zero(mu):
    """Closed form: mu3_min = K^2 (1/(h-eps+mu1) + 1/(h-eps+mu2)) / 4 - 2 a^2 (h - eps), clipped at 0;
    with mu3 = mu3_min the margin of (3.3) is zero."""
    report = theorem1_condition(mu)
    expected = K_PAPER**2 * (1 / (H_PAPER - EPS + mu[0]) + 1 / (H_PAPER - EPS + mu[1])) / 4 - 2 * A_PAPER**2 * (H_PAPER - EPS)
    assert report.mu3_min == pytest.approx(max(0.0, expected), rel=1e-12)
    at_min = theorem1_condition((mu[0], mu[1], report.mu3_min))
    assert at_min.holds or at_min.margin > -1e-12 * at_min.lhs
    assert at_min.margin == pytest.approx(0.0, abs=1e-12 * at_min.lhs)


@pytest.mark.parametrize("mu", [(35.0, 35.0, 20.0), (50.0, 20.0, 30.0)])
def test_theorem1_eps_max_makes_the_margin_zero(mu):
    """Independent computation: the largest epsilon for which (3.3) holds zeroes its closed-form margin."""
    report = theorem1_condition(mu)
    assert report.holds and report.eps_max > EPS
    lhs, rhs = theorem1_sides(H_PAPER, mu, eps=report.eps_max)
    assert lhs - rhs == pytest.approx(0.0, abs=1e-9 * lhs)
    assert not theorem1_condition(mu, eps=report.eps_max * (1 + 1e-6)).holds


def test_theorem2_paper_does_not_hold(params):
    """Reference: (3.19) for (4.1), (4.2): h = 9 < eps + K / (2a) = 0.001 + 32.05 / 0.5 = 64.101."""
    report = theorem2_condition()
    assert not report.holds
    assert report.lhs == pytest.approx(H_PAPER, rel=1e-14)
    assert report.rhs == pytest.approx(EPS + 64.1, rel=1e-14)
    assert report.h_min == pytest.approx(EPS + K_PAPER / (2 * A_PAPER), rel=1e-14)
    assert report.mu3_min is None and report.K == pytest.approx(K_PAPER)
    assert report.eps_max == 0.0 and "does not hold" in str(report)
    at_min = theorem2_condition(params=params.with_damping(report.h_min))
    assert at_min.margin == pytest.approx(0.0, abs=1e-12)


def test_theorem2_holds_with_damping_70(params):
    """Reference: 70 > 64.101, margin 5.899, largest eps 70 - 64.1 = 5.9 (closed form)."""
    report = theorem2_condition(params=params.with_damping(70.0))
    assert report.holds
    assert report.margin == pytest.approx(70.0 - 64.101, rel=1e-12)
    assert report.eps_max == pytest.approx(5.9, rel=1e-12)


def test_conditions_take_other_bounds_and_eps(params):
    """Closed form with user bounds: eta1 = 0, eta2 = 2 gives K = m0 d * 2 = 2; h_min = eps + 2 / 0.5."""
    bounds = ReferenceBounds(eta1=0.0, eta2=2.0, zeta1=0.0, zeta2=0.0)
    report = theorem2_condition(bounds=bounds, eps=0.5)
    assert report.K == pytest.approx(2.0) and report.h_min == pytest.approx(4.5) and report.holds
    lhs, rhs = theorem1_sides(H_PAPER, (1.0, 2.0, 3.0), eps=0.5, K=2.0)
    r1 = theorem1_condition((1.0, 2.0, 3.0), bounds=bounds, eps=0.5)
    assert (r1.lhs, r1.rhs) == pytest.approx((lhs, rhs), rel=1e-13)


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(eps=0.0), ValueError, r"`eps` must be positive"), (dict(eps=-1.0), ValueError, r"`eps`"),
    (dict(eps=math.nan), ValueError, r"`eps` must be finite"),
    (dict(params="paper"), TypeError, r"`params` must be a RobotParameters"),
    (dict(bounds=(30, 10, 30, 0)), TypeError, r"`bounds` must be a ReferenceBounds")])
def test_conditions_validate(kwargs, error, match):
    """Bad eps, params or bounds raise errors naming the argument."""
    with pytest.raises(error, match=match):
        theorem1_condition((35, 35, 20), **kwargs)
    with pytest.raises(error, match=match):
        theorem2_condition(**kwargs)
    with pytest.raises(ValueError, match=r"`mu` must have exactly three components"):
        theorem1_condition((35, 35))


# ----------------------------------------------------------------------------- the quadratic forms
@given(components, components, components)
def test_form_33_nonpositive_when_condition_holds(x, y, z):
    """(3.3) holds for mu = (35, 35, 20), so the form is <= 0 everywhere (random points)."""
    mu = (35.0, 35.0, 20.0)
    assert theorem1_condition(mu).holds
    scale = 1e-12 * (x * x + y * y + z * z) * 100
    assert quadratic_form_33(x, y, z, H_PAPER, mu) <= scale


@pytest.mark.parametrize("mu", [(1.0, 1.0, 0.1), (0.0, 0.0, 0.0), (35.0, 35.0, 0.0)])
def test_form_33_positive_somewhere_when_condition_fails(mu):
    """Closed form: when (3.3) fails the form is positive at its maximizer on z = 1,
    where it equals K^2/(4(h-eps+mu1)) + K^2/(4(h-eps+mu2)) - (2 a^2 (h-eps) + mu3) > 0."""
    assert not theorem1_condition(mu).holds
    x, y, z = maximizer(H_PAPER, mu)
    value = quadratic_form_33(x, y, z, H_PAPER, mu)
    lhs, rhs = theorem1_sides(H_PAPER, mu)
    assert value == pytest.approx((rhs - lhs) / 4, rel=1e-12)
    assert value > 0


@given(components, components, components)
def test_form_324_sign_follows_theorem2(x, y, z):
    """(3.24) (the form with mu = 0) is <= 0 everywhere for h = 70, where (3.19) holds."""
    zero = (0.0, 0.0, 0.0)
    assert quadratic_form_33(x, y, z, 70.0, zero) <= 1e-10 * (x * x + y * y + z * z)
    # (positive at the maximizer for h = 9: test_form_33_positive_somewhere_when_condition_fails)


def test_form_33_on_a_grid_at_the_threshold(params):
    """At h = h_min of (3.19) the form with mu = 0 is <= 0 on a grid and touches 0 at the maximizer;
    slightly below h_min it is positive there."""
    h_min = theorem2_condition().h_min
    g = np.linspace(-3, 3, 61)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    form = np.vectorize(lambda x, y, z: quadratic_form_33(x, y, z, h_min, (0, 0, 0)))(X, Y, Z)
    assert form.max() <= 1e-9
    assert quadratic_form_33(*maximizer(h_min, (0, 0, 0)), h_min, (0, 0, 0)) == pytest.approx(0.0, abs=1e-9)
    h_low = h_min - 1e-3
    assert quadratic_form_33(*maximizer(h_low, (0, 0, 0)), h_low, (0, 0, 0)) > 0


# ----------------------------------------------------------------------------- the derivative (3.12)
def derivative_312(t, q3, de, params, reference, mu):
    """(3.12): V' = -(h+mu1) e1'^2 - (h+mu2) e2'^2 - (2a^2 h + mu3) e3'^2
    + (m0 d q30' cos(alpha+q3) - m2 q20') e1' e3' + (m2 q10' + m0 d q30' sin(alpha+q3)) e2' e3'."""
    _, dq0, _ = reference.evaluate(t)
    h, a, m2 = params.h, params.a, params.m2
    return (-(h + mu[0]) * de[0]**2 - (h + mu[1]) * de[1]**2 - (2 * a * a * h + mu[2]) * de[2]**2
            + (params.c(q3) * dq0[2] - m2 * dq0[1]) * de[0] * de[2]
            + (m2 * dq0[0] + params.s(q3) * dq0[2]) * de[1] * de[2])


def lyapunov_derivative(t, e, de, controller, params, reference):
    """Independent computation: dV/dt of (3.7) / (3.20) along (2.6) under the controller, with
    q'' from forward_dynamics: de^T A e'' + 1/2 de^T (dA/dq3 q3') de + sum gamma_j phi(e_j) e_j',
    phi(e) = e for (3.7) and arctan e for (3.20)."""
    q0, dq0, ddq0 = reference.evaluate(t)
    q, dq = q0 + e, dq0 + de
    ddq = forward_dynamics(q, dq, controller(t, q, dq, params, reference), params)
    A = mass_matrix(q[2], params)
    s, c = params.s(q[2]), params.c(q[2])
    dA = np.array([[0.0, 0.0, -c], [0.0, 0.0, -s], [-c, -s, 0.0]]) * dq[2]
    phi = e if isinstance(controller, UnboundedController) else np.arctan(e)
    return de @ A @ (ddq - ddq0) + 0.5 * de @ dA @ de + np.array(controller.gamma) @ (phi * de)


@pytest.mark.parametrize("controller", [UnboundedController((25, 25, 20), (35, 35, 20)),
                                        BoundedController((32, 32, 1.5))], ids=["(3.7)", "(3.20)"])
@given(t=st.floats(0, 100), e=st.tuples(*[st.floats(-20, 20)] * 3).map(np.array),
       de=st.tuples(*[st.floats(-20, 20)] * 3).map(np.array))
def test_lyapunov_derivative_is_312(params, reference, controller, t, e, de):
    """The closed-loop derivative of V equals (3.12) (mu = 0 for the bounded controller): the
    gyroscopic terms, the m2 terms and the position feedback all cancel."""
    mu = getattr(controller, "mu", (0.0, 0.0, 0.0))
    got = lyapunov_derivative(t, e, de, controller, params, reference)
    q3 = reference.evaluate(t)[0][2] + e[2]
    expected = derivative_312(t, q3, de, params, reference, mu)
    scale = 1e-9 * (1 + np.abs(de).max()) * (1 + np.abs(de).max() + np.abs(e).max()) * 1e3
    assert got == pytest.approx(expected, abs=scale)


@given(t=st.floats(0, 100), q3=st.floats(-50, 50), de=st.tuples(*[components] * 3).map(np.array))
def test_312_below_minus_eps_when_33_holds(params, reference, t, q3, de):
    """Under (3.3) the derivative (3.12) satisfies V' <= -eps (e1'^2 + e2'^2 + 2 a^2 e3'^2) at any
    time, angle and velocity error (the bound |cross coefficients| <= K used by the theorem)."""
    mu = (35.0, 35.0, 20.0)
    value = derivative_312(t, q3, de, params, reference, mu)
    assert value + EPS * (de[0]**2 + de[1]**2 + 2 * A_PAPER**2 * de[2]**2) <= 1e-10 * (de @ de)


def test_conditions_take_the_bounds_from_a_reference_and_say_when_they_assume_the_ellipse():
    """A slow ellipse (1 m/s, 1 rad/s) has eta1 = 1, eta2 = 1; (3.19) then needs
    h > eps + (m0 d + m2)/(2 a), which the paper's h = 9 N s/m meets."""
    from omnitrack import CallableReference, HarmonicReference, RobotParameters, theorem1_condition, theorem2_condition
    from omnitrack.conditions import PAPER_ELLIPSE
    p = RobotParameters.paper()
    slow = HarmonicReference.ellipse(semi_axes=(1.0, 1.0), angular_rate=1.0)
    report = theorem2_condition(reference=slow)
    assert report.bounds_from == "reference" and report.holds
    assert report.K == pytest.approx(p.m0d * 1.0 + p.m2 * 1.0, rel=1e-14)
    assert report.rhs == pytest.approx(1e-3 + (p.m0d + p.m2) / (2 * p.a), rel=1e-14)
    assert theorem1_condition((35, 35, 20), reference=slow).K == report.K
    assumed = theorem2_condition()
    assert assumed.bounds_from == PAPER_ELLIPSE and "bounds (2.7) of the paper's ellipse (4.2), assumed" in str(assumed)
    assert "assumed" not in str(report) and "assumed" not in str(theorem2_condition(bounds=slow.bounds()))
    with pytest.raises(TypeError, match="as `bounds` or through `reference`, not both"):
        theorem2_condition(bounds=slow.bounds(), reference=slow)
    with pytest.raises(TypeError, match="`reference` must be a HarmonicReference, a SampledReference or a CallableReference"):
        theorem1_condition((35, 35, 20), reference="ellipse")
    with pytest.raises(ValueError, match="no `known_bounds`"):
        theorem2_condition(reference=CallableReference(slow.evaluate))


def test_conditions_take_a_sampled_reference():
    """The ellipse (4.2) sampled every 10 ms gives the conditions the bounds (2.7) of the ellipse
    itself to 1e-6 (its rates peak between samples, and the bounds are the interpolant's maxima)."""
    from omnitrack import HarmonicReference, SampledReference

    ellipse = HarmonicReference.paper()
    sampled = SampledReference.from_function(ellipse, 2 * math.pi, step=0.01)
    for check in (theorem1_condition, theorem2_condition):
        kwargs = {"mu": (35.0, 35.0, 20.0)} if check is theorem1_condition else {}
        a, b = check(reference=sampled, **kwargs), check(reference=ellipse, **kwargs)
        assert a.bounds_from == b.bounds_from == "reference"
        assert a.margin == pytest.approx(b.margin, rel=1e-6, abs=1e-6)

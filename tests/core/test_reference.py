"""Reference trajectories: the ellipse (4.2), its derivatives and bounds (2.7), user references."""
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from omnitrack import CallableReference, HarmonicReference, ReferenceBounds, estimate_bounds

times = st.floats(-1e3, 1e3, allow_nan=False)


@given(times)
def test_paper_reference_is_4_2(reference, t):
    """Reference: (4.2) in closed form, q0 = (1 + 20 cos t, 2 + 30 sin t, pi/4 + 10 t), and its
    derivatives (-20 sin t, 30 cos t, 10), (-20 cos t, -30 sin t, 0) by hand."""
    q0, dq0, ddq0 = reference.evaluate(t)
    scale = 1e-13 * (1.0 + abs(t))  # phase -pi/2 of the y-component carries the rounding of pi/2
    np.testing.assert_allclose(q0, [1 + 20 * math.cos(t), 2 + 30 * math.sin(t), math.pi / 4 + 10 * t],
                               rtol=1e-14, atol=30 * scale)
    np.testing.assert_allclose(dq0, [-20 * math.sin(t), 30 * math.cos(t), 10.0], rtol=1e-14, atol=30 * scale)
    np.testing.assert_allclose(ddq0, [-20 * math.cos(t), -30 * math.sin(t), 0.0], rtol=1e-14, atol=30 * scale)


def test_paper_reference_at_zero(reference):
    """Reference: (4.2) at t = 0: q0 = (21, 2, pi/4), q0' = (0, 30, 10), q0'' = (-20, 0, 0)."""
    q0, dq0, ddq0 = reference.evaluate(0.0)
    np.testing.assert_allclose(q0, [21.0, 2.0, math.pi / 4], atol=1e-14)
    np.testing.assert_allclose(dq0, [0.0, 30.0, 10.0], atol=1e-14)
    np.testing.assert_allclose(ddq0, [-20.0, 0.0, 0.0], atol=1e-14)


harmonics = st.builds(
    HarmonicReference,
    offset=st.tuples(*[st.floats(-10, 10)] * 3), rate=st.tuples(*[st.floats(-5, 5)] * 3),
    amplitude=st.tuples(*[st.floats(-20, 20)] * 3), frequency=st.tuples(*[st.floats(-3, 3)] * 3),
    phase=st.tuples(*[st.floats(-4, 4)] * 3))


@given(harmonics, st.floats(-20.0, 20.0))
def test_derivatives_match_finite_differences(ref, t):
    """Independent computation: 4th-order central differences of q0 and q0' give q0' and q0''."""
    h = 1e-3
    stencil = np.array([t - 2 * h, t - h, t + h, t + 2 * h])
    weights = np.array([1.0, -8.0, 8.0, -1.0]) / (12 * h)
    q0, dq0, ddq0 = ref.evaluate(t)
    qs, dqs, _ = ref.evaluate(stencil)
    scale = 1.0 + np.abs(ref.amplitude).max() * (1 + np.abs(ref.frequency).max()) ** 5
    np.testing.assert_allclose(weights @ qs, dq0, atol=1e-8 * scale)
    np.testing.assert_allclose(weights @ dqs, ddq0, atol=1e-8 * scale)


def test_paper_bounds(reference):
    """Reference: (2.7) for (4.2) by hand: eta1 = max(20, 30) = 30, eta2 = 10, zeta1 = 30, zeta2 = 0."""
    assert reference.bounds() == ReferenceBounds(eta1=30.0, eta2=10.0, zeta1=30.0, zeta2=0.0)


@given(harmonics)
def test_harmonic_bounds_are_suprema(ref):
    """Independent computation: sampled maxima over a fine grid never exceed bounds() and reach it
    to within the grid's resolution (closed-form suprema |v| + |A w| and |A| w^2)."""
    b = ref.bounds()
    period = 2 * math.pi / max(1e-3, max(abs(w) for w in ref.frequency))
    sampled = estimate_bounds(ref, min(period, 50.0) * 1.0001 + 1e-3, n=4001)
    for name in ("eta1", "eta2", "zeta1", "zeta2"):
        exact, seen = getattr(b, name), getattr(sampled, name)
        assert seen <= exact * (1 + 1e-12) + 1e-12
    # Periodic components (|w| >= 0.1) are sampled over a full period, so the maxima are reached.
    if min(abs(w) for w in ref.frequency) >= 0.1 and max(abs(w) for w in ref.frequency) <= 3.0:
        tmax = 2 * math.pi / min(abs(w) for w in ref.frequency)
        dense = estimate_bounds(ref, tmax * 1.0001, n=20001)
        for name in ("eta1", "eta2", "zeta1", "zeta2"):
            exact = getattr(b, name)
            assert getattr(dense, name) == pytest.approx(exact, rel=1e-5, abs=1e-6 * (1 + exact))


def test_estimate_bounds_exact_on_grid_hitting_extrema(reference):
    """Reference: (2.7) of (4.2); over [0, 2 pi] with 20001 points the extrema t = 0, pi/2, ... are samples."""
    b = estimate_bounds(reference, 2 * math.pi, n=20001)
    for name, value in (("eta1", 30.0), ("eta2", 10.0), ("zeta1", 30.0), ("zeta2", 0.0)):
        assert getattr(b, name) == pytest.approx(value, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("t_final, n, match", [(0.0, 10, "`t_final`"), (-1.0, 10, "`t_final`"),
                                               (math.nan, 10, "`t_final`"), (1.0, 1, "`n`"),
                                               (1.0, 2.5, "`n`"), (1.0, True, "`n`")])
def test_estimate_bounds_validates(reference, t_final, n, match):
    """Bad horizons or sample counts raise ValueError naming the argument."""
    with pytest.raises(ValueError, match=match):
        estimate_bounds(reference, t_final, n=n)


def test_evaluate_shapes(reference):
    """Scalar t gives (3,) arrays; t of any shape gives t.shape + (3,)."""
    assert all(v.shape == (3,) for v in reference.evaluate(1.0))
    assert all(v.shape == (5, 3) for v in reference.evaluate(np.linspace(0, 1, 5)))
    assert all(v.shape == (2, 4, 3) for v in reference.evaluate(np.zeros((2, 4))))
    np.testing.assert_allclose(reference.evaluate(np.full((2, 4), 0.3))[1][1, 2], reference.evaluate(0.3)[1])


@pytest.mark.parametrize("field, value, error", [("offset", (1.0, 2.0), ValueError),
                                                 ("rate", (0.0, math.nan, 0.0), ValueError),
                                                 ("amplitude", (0.0, 0.0, math.inf), ValueError),
                                                 ("phase", "abc", TypeError)])
def test_harmonic_reference_validates(field, value, error):
    """Each field must be three finite numbers; the message names the field."""
    with pytest.raises(error, match=rf"`{field}`"):
        HarmonicReference(**{field: value})


def test_ellipse_validates_frequency():
    """The ellipse's frequency must be positive."""
    with pytest.raises(ValueError, match=r"`frequency` must be positive"):
        HarmonicReference.ellipse(frequency=0.0)
    assert HarmonicReference.ellipse() == HarmonicReference.paper()


# ----------------------------------------------------------------------------- CallableReference
def _line(t):
    return [t, 2 * t, 0.5], [1.0, 2.0, 0.0], [0.0, 0.0, 0.0]


def test_callable_reference_evaluates_and_vectorizes():
    """Closed form: the straight line (t, 2t, 0.5); array t gives t.shape + (3,)."""
    ref = CallableReference(_line)
    q0, dq0, ddq0 = ref.evaluate(2.0)
    np.testing.assert_array_equal(q0, [2.0, 4.0, 0.5])
    qs, dqs, ddqs = ref.evaluate(np.array([[0.0, 1.0], [2.0, 3.0]]))
    assert qs.shape == dqs.shape == ddqs.shape == (2, 2, 3)
    np.testing.assert_array_equal(qs[1, 1], [3.0, 6.0, 0.5])


def test_callable_reference_wrapping_harmonic_agrees(reference):
    """A CallableReference around HarmonicReference.evaluate returns the same values."""
    wrapped = CallableReference(reference.evaluate)
    t = np.linspace(0, 7, 9)
    for a, b in zip(wrapped.evaluate(t), reference.evaluate(t)):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("function, match", [
    (lambda t: ([0, 0], [0, 0, 0], [0, 0, 0]), r"returned `q0` of shape \(2,\) at t=1.5; expected \(3,\)"),
    (lambda t: ([0, 0, 0], [[0, 0, 0]], [0, 0, 0]), r"returned `dq0` of shape \(1, 3\)"),
    (lambda t: ([0, 0, 0], [0, 0, 0], 0.0), r"returned `ddq0` of shape \(\)"),
    (lambda t: ([0, math.nan, 0], [0, 0, 0], [0, 0, 0]), r"returned a non-finite `q0` at t=1.5"),
    (lambda t: ([0, 0, 0], [0, 0, math.inf], [0, 0, 0]), r"returned a non-finite `dq0`"),
    (lambda t: ([0, 0, 0], [0, 0, 0]), r"must return \(q0, dq0, ddq0\) at t=1.5"),
    (lambda t: 3.0, r"must return \(q0, dq0, ddq0\)"),
    (lambda t: (["a", 0, 0], [0, 0, 0], [0, 0, 0]), r"returned a non-numeric `q0` at t=1.5"),
    (lambda t: ([0, 0, 0], [0, 0, 0], [[0, 0], [0]]), r"returned a non-numeric `ddq0` at t=1.5"),
])
def test_callable_reference_validates_returns(function, match):
    """Bad return shapes, NaN/inf and wrong arity raise ValueError saying what and at which t."""
    ref = CallableReference(function)
    with pytest.raises(ValueError, match=match):
        ref.evaluate(1.5)


def test_callable_reference_needs_callable_and_bounds():
    """`function` must be callable; bounds() needs `known_bounds` and points to estimate_bounds."""
    with pytest.raises(TypeError, match=r"`function` must be callable"):
        CallableReference(3.0)
    with pytest.raises(ValueError, match=r"`known_bounds`.*estimate_bounds"):
        CallableReference(_line).bounds()
    known = ReferenceBounds(eta1=2.0, eta2=0.0, zeta1=0.0, zeta2=0.0)
    assert CallableReference(_line, known_bounds=known).bounds() is known
    b = estimate_bounds(CallableReference(_line), 3.0, n=7)
    assert (b.eta1, b.eta2, b.zeta1, b.zeta2) == (2.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("field", ["eta1", "eta2", "zeta1", "zeta2"])
@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf, "1"])
def test_reference_bounds_validate(field, value):
    """Each bound (2.7) must be a finite non-negative number; the message names it."""
    values = dict(eta1=1.0, eta2=1.0, zeta1=1.0, zeta2=1.0)
    values[field] = value
    with pytest.raises((ValueError, TypeError), match=rf"`{field}` must be"):
        ReferenceBounds(**values)

"""Reference trajectories: the ellipse (4.2), its derivatives and bounds (2.7), user references."""
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from omnitrack import CallableReference, HarmonicReference, ReferenceBounds, SampledReference, estimate_bounds

times = st.floats(-1e3, 1e3, allow_nan=False)


@given(times)
def test_paper_reference_is_4_2(reference, t):
    """Reference: (4.2) in closed form, q0 = (1 + 20 cos t, 2 + 30 sin t, pi/4 + 10 t), and its
    derivatives (-20 sin t, 30 cos t, 10), (-20 cos t, -30 sin t, 0) by hand."""
    q0, dq0, ddq0 = reference.evaluate(t)
    scale = 8 * 32 * np.finfo(float).eps  # a few ulp of 2 + 30, at every t (see the test below)
    np.testing.assert_allclose(q0, [1 + 20 * math.cos(t), 2 + 30 * math.sin(t), math.pi / 4 + 10 * t],
                               rtol=1e-14, atol=scale)
    np.testing.assert_allclose(dq0, [-20 * math.sin(t), 30 * math.cos(t), 10.0], rtol=1e-14, atol=scale)
    np.testing.assert_allclose(ddq0, [-20 * math.cos(t), -30 * math.sin(t), 0.0], rtol=1e-14, atol=scale)


@pytest.mark.parametrize("t", [0.5, 7.0, 123.456, 1000.0, 2400.0, 1e4])
def test_paper_reference_error_does_not_grow_with_time(reference, t):
    """Reference: each harmonic is cos(w t), sin(w t) turned by its phase, so the y-component of
    (4.2), 30 cos(t + phase) with the float phase -pi/2, is within a few units in the last place
    of its exact value at every t (40-digit mpmath). Evaluating cos(t + phase) directly would first
    round t + phase, an error that grows with t (about 1e-11 m at t = 1e4)."""
    import mpmath

    q0, dq0, ddq0 = reference.evaluate(t)
    with mpmath.workdps(40):
        arg = mpmath.mpf(t) + mpmath.mpf(-math.pi / 2)  # both floats, added exactly
        exact = (2 + 30 * mpmath.cos(arg), -30 * mpmath.sin(arg), -30 * mpmath.cos(arg))
    bound = 4 * 32 * np.finfo(float).eps  # a few ulp of the largest term, 2 + 30
    for got, want in zip((q0[1], dq0[1], ddq0[1]), exact):
        assert abs(got - float(want)) <= bound, (t, got, float(want))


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


# ----------------------------------------------------------------------------- several harmonics
two_harmonics = st.builds(
    HarmonicReference,
    offset=st.tuples(*[st.floats(-10, 10)] * 3), rate=st.tuples(*[st.floats(-5, 5)] * 3),
    amplitude=st.lists(st.tuples(st.floats(-20, 20), st.floats(-5, 5)), min_size=3, max_size=3),
    frequency=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=3, max_size=3),
    phase=st.lists(st.tuples(st.floats(-4, 4), st.floats(-4, 4)), min_size=3, max_size=3))


@given(two_harmonics, st.floats(-20.0, 20.0))
def test_two_harmonics_are_the_sum_of_two_single_ones(ref, t):
    """Independent computation: a reference with two harmonics per axis equals the sum of two
    one-harmonic references (the second without offset and rate), in value and both derivatives."""
    first = HarmonicReference(ref.offset, ref.rate, *(tuple(row[0] for row in getattr(ref, f))
                                                      for f in ("amplitude", "frequency", "phase")))
    second = HarmonicReference((0, 0, 0), (0, 0, 0), *(tuple(row[1] for row in getattr(ref, f))
                                                        for f in ("amplitude", "frequency", "phase")))
    for total, a, b in zip(ref.evaluate(t), first.evaluate(t), second.evaluate(t)):
        np.testing.assert_allclose(total, a + b, rtol=1e-13, atol=1e-11 * (1 + abs(t)))
    assert ref.harmonics == 2


@given(two_harmonics)
def test_bounds_of_several_harmonics_are_upper_bounds(ref):
    """Sampled maxima over [0, 60] never exceed bounds() (an upper bound for K > 1)."""
    sampled = estimate_bounds(ref, 60.0, n=6001)
    bounds = ref.bounds()
    for name in ("eta1", "eta2", "zeta1", "zeta2"):
        assert getattr(sampled, name) <= getattr(bounds, name) * (1 + 1e-12) + 1e-12


def test_harmonic_fields_must_share_one_shape():
    with pytest.raises(ValueError, match="must have one shape"):
        HarmonicReference(amplitude=[(1, 2), (0, 0), (0, 0)], frequency=(1, 1, 1), phase=(0, 0, 0))
    with pytest.raises(ValueError, match=r"`amplitude` must have shape \(3,\) or \(3, K\)"):
        HarmonicReference(amplitude=[(1, 2), (0, 0)])
    with pytest.raises(ValueError, match="`phase` must be finite"):
        HarmonicReference(amplitude=[(1, 2)] * 3, frequency=[(1, 2)] * 3, phase=[(0, math.nan)] * 3)


# ----------------------------------------------------------------------------- SampledReference
def _quintic(t):
    """A polynomial of degree 5 per axis and its two derivatives, written out."""
    c = np.array([[1.0, -2.0, 0.5, 0.3, -0.02, 0.001], [0.0, 1.0, -1.0, 0.1, 0.0, -0.002], [2.0, 0.0, 0.0, 0.0, 0.01, 0.0]])
    powers = np.array([t ** k for k in range(6)])
    d1 = np.array([k * t ** (k - 1) if k else 0.0 * t for k in range(6)])
    d2 = np.array([k * (k - 1) * t ** (k - 2) if k > 1 else 0.0 * t for k in range(6)])
    return c @ powers, c @ d1, c @ d2


def test_sampled_reference_reproduces_a_quintic_exactly():
    """Closed form: the interpolant is exact for a polynomial of degree 5 (to rounding), between
    the samples too, from the function's derivatives and from its positions alone."""
    ref = SampledReference.from_function(_quintic, t_final=4.0, step=0.5)
    t = np.linspace(0.0, 4.0, 77)
    exact = [np.array(v) for v in zip(*[_quintic(tk) for tk in t])]
    for got, want in zip(ref.evaluate(t), exact):
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10)
    grid = np.linspace(0.0, 4.0, 9)
    from_positions = SampledReference.from_samples(grid, np.array([_quintic(tk)[0] for tk in grid]))
    for got, want in zip(from_positions.evaluate(t), exact):
        np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8)


def test_sampled_reference_converges_at_its_order(reference):
    """Halving the step divides the error of the value by about 2^6 and of the acceleration by
    about 2^4 (measured ratios between 2^5 and 2^7, and 2^3.5 and 2^4.5), against the ellipse (4.2)."""
    t = np.linspace(0.0, 10.0, 1001) + 0.0123
    want = reference.evaluate(t)
    errors = []
    for step in (0.2, 0.1):
        got = SampledReference.from_function(reference, 10.1, step=step).evaluate(t)
        errors.append([np.abs(g - w).max() for g, w in zip(got, want)])
    ratio = np.log2(np.array(errors[0]) / np.array(errors[1]))
    assert 5.0 < ratio[0] < 7.0 and 3.5 < ratio[2] < 4.5


def test_sampled_reference_shapes_and_span():
    ref = SampledReference.from_function(_quintic, t_final=1.05, step=0.1)
    assert ref.span == (0.0, pytest.approx(1.1)) and ref.n == 11
    assert all(v.shape == (3,) for v in ref.evaluate(0.3))
    assert all(v.shape == (2, 5, 3) for v in ref.evaluate(np.zeros((2, 5))))
    assert "SampledReference(span=" in repr(ref)


def test_sampled_reference_samples_a_scalar_only_function_point_by_point():
    """A function that works only on floats (math.sin) is sampled time by time, with the same result."""
    def scalar(t):
        return (math.sin(t), 0.0, 0.0), (math.cos(t), 0.0, 0.0), (-math.sin(t), 0.0, 0.0)

    def vector(t):
        return (np.sin(t), 0.0, 0.0), (np.cos(t), 0.0, 0.0), (-np.sin(t), 0.0, 0.0)

    a = SampledReference.from_function(scalar, 2.0, 0.1).kernel_vector()
    b = SampledReference.from_function(vector, 2.0, 0.1).kernel_vector()
    np.testing.assert_allclose(a, b, rtol=1e-15, atol=1e-15)


@pytest.mark.parametrize("call, error, match", [
    (lambda: SampledReference.from_samples(np.array([0, 1, 2, 3, 4, 6.0]), np.zeros((6, 3))), ValueError, "uniformly spaced"),
    (lambda: SampledReference.from_samples(np.arange(5.0), np.zeros((5, 3))), ValueError, "at least 6 samples"),
    (lambda: SampledReference.from_samples(np.arange(6.0), np.zeros((6, 2))), ValueError, r"`q` must have shape \(6, 3\)"),
    (lambda: SampledReference.from_samples(np.arange(6.0), np.full((6, 3), np.nan)), ValueError, "`q` must be finite"),
    (lambda: SampledReference.from_function(_quintic, 1.0, step=0.0), ValueError, "`step` must be positive"),
    (lambda: SampledReference.from_function(_quintic, 0.0), ValueError, "`t_final` must be after `t0`"),
    (lambda: SampledReference.from_function(_quintic, 1e9, step=1e-3), ValueError, "at most 1e7"),
    (lambda: SampledReference(0.1, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((2, 3))), ValueError, "one shape"),
    (lambda: SampledReference(0.1, np.zeros(3), np.zeros(3), np.zeros(3)), ValueError, r"`q` must have shape \(n \+ 1, 3\)"),
])
def test_sampled_reference_refuses_bad_input(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_simulate_refuses_a_horizon_beyond_the_samples():
    from omnitrack import BoundedController, simulate

    ref = SampledReference.from_function(HarmonicReference.paper(), 5.0, step=0.05)
    with pytest.raises(ValueError, match=r"`t_final` 6.0 lies beyond the sampled reference's span"):
        simulate(BoundedController((32, 32, 1.5)), (0, 0, 0), (0, 0, 0), 6.0, reference=ref)


def test_figure_eight_sampled_runs_as_the_function_does():
    """Independent computation: the figure-eight as a SampledReference (compiled integrator) and
    as a CallableReference (scipy's DOP853) give the same ISI and RMSE(e) to 1e-8 over 10 s."""
    from omnitrack import BoundedController, CallableReference, simulate

    def eight(t):
        return ((20 * math.sin(t), 10 * math.sin(2 * t), math.pi / 4 + 2 * t),
                (20 * math.cos(t), 20 * math.cos(2 * t), 2.0), (-20 * math.sin(t), -40 * math.sin(2 * t), 0.0))

    c = BoundedController((32, 32, 1.5))
    sampled = simulate(c, (5, -5, 0), (0, 0, 0), 10.0, reference=SampledReference.from_function(eight, 10.0, 0.01))
    direct = simulate(c, (5, -5, 0), (0, 0, 0), 10.0, reference=CallableReference(eight))
    assert sampled.stats.backend == "compiled DOP853" and direct.stats.backend == "scipy DOP853"
    assert sampled.isi == pytest.approx(direct.isi, rel=1e-8)
    assert sampled.rmse_e == pytest.approx(direct.rmse_e, rel=1e-8)


def test_span_of_samples_ends_at_the_last_sample():
    """np.linspace(0, 2, 50) has step 2/49, and 49 * step rounds to 1.9999999999999998: the span
    still ends at the last sample, 2.0, so a horizon of 2 s is accepted."""
    t = np.linspace(0.0, 2.0, 50)
    ref = SampledReference.from_samples(t, np.column_stack([t, t, t]))
    assert ref.span == (0.0, 2.0)
    with pytest.raises(ValueError, match="is not the grid's end"):
        SampledReference(0.1, np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), t_end=0.3)

"""The digital-controller study of chapter 20: late errors, the lowest tracking rate, the realistic
reference."""
import math

import numpy as np
import pytest

from omnitrack import HarmonicReference, simulate_sampled
from omnitrack.book.studies import digital as D


def test_start_on_reference_is_the_reference_at_zero():
    """The ellipse (4.2) at t = 0: q0 = (21, 2, pi/4), q0' = (0, 30, 10)."""
    q0, dq0 = D.start_on_reference()
    np.testing.assert_allclose(q0, (21.0, 2.0, math.pi / 4), atol=1e-12)
    np.testing.assert_allclose(dq0, (0.0, 30.0, 10.0), atol=1e-12)


def test_realistic_reference_speeds():
    """Closed form: semi-axes 1 and 1.5 m at 1 rad/s give speeds up to 1.5 m/s; the heading turns at 1 rad/s."""
    bounds = D.realistic_reference().bounds()
    assert bounds.eta1 == pytest.approx(1.5) and bounds.eta2 == pytest.approx(1.0)


def test_late_error_is_the_largest_norm_in_the_window():
    q0, dq0 = D.start_on_reference()
    run = simulate_sampled(D.CONTROLLERS["bounded"], q0, dq0, 2.0, rate=100.0, velocity="exact")
    late = np.linalg.norm(run.e[run.t >= 1.0], axis=1).max()
    assert D.late_error(run, 1.0) == late
    with pytest.raises(ValueError, match="`window` must be positive"):
        D.late_error(run, 0.0)


def test_steady_errors_fall_with_the_rate_and_match_single_runs():
    """Each row is the late error of the run simulate_sampled gives for that rate; a faster sampler
    tracks better (about in proportion to the period)."""
    frame = D.steady_errors([400, 100], [0.0], names=["bounded"], t_final=4.0, window=2.0,
                            reference=D.realistic_reference())
    q0, dq0 = D.start_on_reference(D.realistic_reference())
    run = simulate_sampled(D.CONTROLLERS["bounded"], q0, dq0, 4.0, rate=100.0, velocity="exact",
                           reference=D.realistic_reference(), seed=13)
    slow = frame[frame.rate == 100].late_error.iloc[0]
    fast = frame[frame.rate == 400].late_error.iloc[0]
    assert slow == pytest.approx(D.late_error(run, 2.0), rel=1e-12)
    assert 2.5 < slow / fast < 6
    with pytest.raises(ValueError, match="`names` must be among"):
        D.steady_errors([100], [0.0], names=["pid"])


def test_lowest_tracking_rate_brackets_the_threshold():
    """At the rate found the late error is below the threshold, and at 5 % less it is not."""
    ref = D.realistic_reference()
    rate = D.lowest_tracking_rate("bounded", 0.02, t_final=4.0, window=2.0, reference=ref, low=5.0, high=400.0)
    q0, dq0 = D.start_on_reference(ref)

    def error(r):
        r = max(1, round(r * 4.0)) / 4.0
        run = simulate_sampled(D.CONTROLLERS["bounded"], q0, dq0, 4.0, rate=r, velocity="exact", reference=ref)
        return D.late_error(run, 2.0)

    assert error(rate) < 0.02 <= error(rate * 0.95)
    assert D.lowest_tracking_rate("bounded", 1e-9, t_final=2.0, window=1.0, reference=ref, high=50.0) == math.inf
    with pytest.raises(ValueError, match="`name` must be one of"):
        D.lowest_tracking_rate("pid", 0.1)

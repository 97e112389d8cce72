"""The digital-controller study of chapter 20: late errors, the horizon rule, the lowest tracking rate,
the breakdown of the unbounded controller and the noise study."""
import math

import numpy as np
import pytest

from omnitrack import RobotParameters, simulate_sampled
from omnitrack.book.studies import digital as D
from omnitrack.book.studies import units

REAL = units.realistic_reference()


def test_start_on_reference_is_the_reference_at_zero():
    """The ellipse (4.2) at t = 0: q0 = (21, 2, pi/4), q0' = (0, 30, 10)."""
    q0, dq0 = D.start_on_reference()
    np.testing.assert_allclose(q0, (21.0, 2.0, math.pi / 4), atol=1e-12)
    np.testing.assert_allclose(dq0, (0.0, 30.0, 10.0), atol=1e-12)


def test_late_error_is_the_largest_norm_in_the_window():
    q0, dq0 = D.start_on_reference()
    run = simulate_sampled(D.CONTROLLERS["bounded"], q0, dq0, 2.0, rate=100.0, velocity="exact")
    late = np.linalg.norm(run.e[run.t >= 1.0], axis=1).max()
    assert D.late_error(run, 1.0) == late
    with pytest.raises(ValueError, match="`window` must be positive"):
        D.late_error(run, 0.0)


def test_the_horizon_is_five_time_constants_before_the_window():
    """The time constant is one over the Floquet decay rate (computed torque with Kp = 4, Kd = 4 on the
    exact model: a double pole at -2, so 0.5 s); the horizon rounds 10 + 5 tau up to whole 10 s, at
    least 20 s; a loop that is not stable near the reference is refused."""
    from omnitrack import ComputedTorqueController, UnboundedController
    assert D.time_constant(ComputedTorqueController((4, 4, 4), (4, 4, 4))) == pytest.approx(0.5, rel=1e-6)
    assert D.horizon(ComputedTorqueController((4, 4, 4), (4, 4, 4))) == 20.0
    tau = D.time_constant(D.CONTROLLERS["pdplus"])
    assert D.horizon(D.CONTROLLERS["pdplus"]) == 10.0 * math.ceil((D.WINDOW + D.TIME_CONSTANTS * tau) / 10.0)
    with pytest.raises(ValueError, match="not stable near the reference"):
        D.time_constant(UnboundedController((25, 25, 20), (0, 0, 0)), params=RobotParameters.paper(h=0.0))


def test_the_builds_hand_simulate_sampled_their_prediction():
    """'hold' predicts nothing, 'pose' to mid-hold along the measured rate, 'reference' along the reference;
    an unknown build is refused."""
    runs = {k: D.sampled_run(D.CONTROLLERS["bounded"], 50.0, 2.0, implementation=k, delay_samples=1, reference=REAL)
            for k in D.IMPLEMENTATIONS}
    assert runs["hold"].lead == 0.0 and runs["hold"].predict is None
    assert runs["pose"].predict_rate == "measured" and runs["reference"].predict_rate == "reference"
    assert runs["reference"].lead == pytest.approx(1.5 / 50.0)
    with pytest.raises(ValueError, match="`implementation` must be one of"):
        D.sampled_run(D.CONTROLLERS["bounded"], 50.0, 2.0, implementation="kalman")


def test_the_needed_rate_brackets_the_threshold():
    """At the rate found the late error is below the threshold, and at 4 % less it is not; a threshold
    nothing meets gives inf, one the lowest rate meets gives that rate."""
    options = dict(reference=REAL, t_final=8.0, window=2.0)
    rate = D.needed_rate(D.CONTROLLERS["bounded"], 0.02, guess=10.0, rel_tol=0.02, **options)

    def error(r):
        return D.late_error(D.sampled_run(D.CONTROLLERS["bounded"], r, 8.0, reference=REAL), 2.0)

    assert error(rate) < 0.02 <= error(rate * 0.96)
    assert D.needed_rate(D.CONTROLLERS["bounded"], 1e-9, high=50.0, **options) == math.inf
    assert D.needed_rate(D.CONTROLLERS["bounded"], 10.0, low=2.0, **options) == 2.0


def test_a_delay_in_seconds_is_a_delay_in_samples_at_its_rate():
    a = D.sampled_run(D.CONTROLLERS["pdplus"], 40.0, 2.0, delay=0.025, reference=REAL)
    b = D.sampled_run(D.CONTROLLERS["pdplus"], 40.0, 2.0, delay_samples=1.0, reference=REAL)
    np.testing.assert_array_equal(a.q, b.q)


def test_the_breakdown_runs_both_velocities_and_reports_the_sampled_damping():
    """mu_3 T / I_s: the unbounded controller's heading gain over the rate and the platform's inertia."""
    frame = D.breakdown([10.0, 20.0], reference=REAL, t_final=40.0, window=10.0)
    assert list(frame.velocity) == ["exact", "difference", "exact", "difference"]
    want = D.CONTROLLERS["unbounded"].mu[2] / (10.0 * RobotParameters.paper().Is)
    assert frame.damping_ratio.iloc[0] == pytest.approx(want, rel=1e-12)
    assert not np.isfinite(frame.late_error.iloc[0]) and frame.late_error.iloc[2] < 0.1


def test_the_noise_study_reports_each_run():
    """One row per controller, noise, seed and start; the reference start is always there; the share of
    samples at the bound is what the run's inputs say."""
    frame = D.noise_study({"bounded": D.CONTROLLERS["bounded"]}, 50.0, {"1 cm": (0.01, 0.01, 0.0)}, [1, 2],
                          t_final={"bounded": 4.0}, window=2.0, reference=REAL, input_limit=20.0,
                          starts={"off": ((1.0, 0.0, 1.0), (0.0, 0.0, 0.0))})
    assert len(frame) == 4 and set(frame.start) == {"on the reference", "off"}
    run = D.sampled_run(D.CONTROLLERS["bounded"], 50.0, 4.0, noise=(0.01, 0.01, 0.0), seed=2,
                        q_initial=(1.0, 0.0, 1.0), dq_initial=(0.0, 0.0, 0.0), reference=REAL, input_limit=20.0)
    row = frame[(frame.seed == 2) & (frame.start == "off")].iloc[0]
    want = D.late_measures(run, 2.0, 20.0)
    assert all(row[k] == pytest.approx(v, rel=1e-12) for k, v in want.items())


def test_late_measures_on_a_run_with_known_values():
    """A made-up run of six sample times, the last three in the window (t >= 3 s): the errors (3, 4, 0),
    (0, 0, 2) and (0, 1, 0) give the largest norm 5, position 5 and heading 2; the inputs computed at
    the late samples t = 3 and 4, (0, 0, 0) then (3, 0, 0), change by 3 in one of three components, an
    RMS of sqrt(3); the peak (40) is over the whole run; one of the two late inputs exceeds a bound of 2."""
    from types import SimpleNamespace
    t = np.arange(6.0)
    e = np.array([[9.0, 9.0, 9.0]] * 3 + [[3.0, 4.0, 0.0], [0.0, 0.0, 2.0], [0.0, 1.0, 0.0]])
    U = np.array([[40.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [3.0, 0.0, 0.0]])
    run = SimpleNamespace(t=t, e=e, U=U)
    got = D.late_measures(run, 2.0, 2.0)
    assert got["late_error"] == 5.0 and got["late_position"] == 5.0 and got["late_heading"] == 2.0
    assert got["input_noise"] == pytest.approx(math.sqrt(3.0)) and got["peak_input"] == 40.0
    assert got["at_bound"] == 0.5 and D.late_measures(run, 2.0)["at_bound"] == 0.0

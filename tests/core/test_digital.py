"""Sampled-data control: the hold, the measurements, the velocity estimates, and the approach to the
continuous closed loop as the sampling rate grows."""
import numpy as np
import pytest

from omnitrack import (BoundedController, CylindricalController, HarmonicReference, RobotParameters,
                       SimulationError, UnboundedController, simulate, simulate_sampled)
from section4 import SETUPS

TABLE1 = SETUPS["fig5-7"]
FIG2 = SETUPS["fig2-4"]
P = RobotParameters.paper()
REF = HarmonicReference.paper()


def sampled(setup, t_final=10.0, **options):
    return simulate_sampled(setup.controller, setup.q_initial, setup.dq_initial, t_final, **options)


@pytest.mark.parametrize("setup", [TABLE1, FIG2], ids=["bounded", "unbounded"])
def test_sampled_runs_approach_the_continuous_one_at_first_order(setup):
    """Independent computation: simulate (continuous law, compiled DOP853) against the sampled
    controller with exact velocities at 1 kHz and 10 kHz: the relative differences in ISI and
    RMSE(e) shrink about tenfold per decade of rate (a zero-order hold errs by O(1/rate)), and
    are below 1e-3 at 10 kHz."""
    continuous = simulate(setup.controller, setup.q_initial, setup.dq_initial, 10.0, n_points=0)
    gaps = []
    for rate in (1000.0, 10000.0):
        run = sampled(setup, rate=rate, velocity="exact")
        gaps.append([abs(run.isi / continuous.isi - 1), abs(run.rmse_e / continuous.rmse_e - 1)])
    gaps = np.array(gaps)
    assert np.all(gaps[1] < 1e-3)
    assert np.all((gaps[0] / gaps[1] > 5) & (gaps[0] / gaps[1] < 20))


def test_isi_of_held_inputs_is_their_sum():
    """Closed form: the inputs are constant over each hold interval, so ISI = sum_k ||U_k||^2 / rate;
    the Runge-Kutta integral matches it to 1e-12."""
    run = sampled(TABLE1, rate=50.0, velocity="exact")
    assert run.isi == pytest.approx(np.sum(run.U ** 2) / 50.0, rel=1e-12)


def test_runge_kutta_steps_are_converged():
    """Halving the longest step inside a hold interval changes ISI and RMSE(e) by less than 1e-9."""
    a = sampled(TABLE1, rate=20.0, velocity="exact")
    b = sampled(TABLE1, rate=20.0, velocity="exact", max_step=5e-4)
    assert a.isi == pytest.approx(b.isi, rel=1e-9) and a.rmse_e == pytest.approx(b.rmse_e, rel=1e-9)


def test_held_inputs_are_the_law_at_the_measurements():
    """Independent computation: each held input is the controller's law (numpy, through P^-1 of
    omnitrack.model) at the sample time, the measured pose and the estimated velocity."""
    run = sampled(FIG2, 2.0, rate=100.0, pose_noise=0.05, seed=3)
    for k in (0, 1, 57, 199):
        want = FIG2.controller(run.t[k], run.q_measured[k], run.dq_estimated[k], P, REF)
        np.testing.assert_allclose(run.U[k], want, rtol=1e-10, atol=1e-9)


def test_velocity_estimates_follow_their_definitions():
    """difference: (q~_k - q~_{k-1}) * rate; filtered: v_k = v_{k-1} + Ts/(tau + Ts) (d_k - v_{k-1});
    both start from the true initial rate; exact: the true rate."""
    rate, tau = 100.0, 0.05
    diff = sampled(FIG2, 1.0, rate=rate, pose_noise=0.01, seed=1)
    np.testing.assert_allclose(diff.dq_estimated[0], FIG2.dq_initial)
    np.testing.assert_allclose(diff.dq_estimated[1:], np.diff(diff.q_measured, axis=0) * rate, rtol=1e-12, atol=1e-9)
    filt = sampled(FIG2, 1.0, rate=rate, pose_noise=0.01, seed=1, velocity="filtered", filter_time=tau)
    gain = (1 / rate) / (tau + 1 / rate)
    v = np.array(FIG2.dq_initial, dtype=float)
    for k in range(1, 20):
        v = v + gain * ((filt.q_measured[k] - filt.q_measured[k - 1]) * rate - v)
        np.testing.assert_allclose(filt.dq_estimated[k], v, rtol=1e-12, atol=1e-9)
    exact = sampled(FIG2, 1.0, rate=rate, velocity="exact")
    np.testing.assert_allclose(exact.dq_estimated, exact.dq[:-1], rtol=0, atol=0)


def test_pose_noise_has_the_stated_spread():
    """With pose_noise = 0.02 m the measured x and y scatter about the true pose with a standard
    deviation of 0.02 m (within 5 % over 20,000 samples) and the angle is read exactly; with
    three values each axis gets its own; a seed makes the noise repeatable."""
    run = sampled(TABLE1, 20.0, rate=1000.0, pose_noise=0.02, seed=7, velocity="exact")
    error = run.q_measured - run.q[:-1]
    assert np.allclose(error[:, :2].std(axis=0), 0.02, rtol=0.05) and np.all(error[:, 2] == 0.0)
    three = sampled(TABLE1, 20.0, rate=1000.0, pose_noise=(0.0, 0.01, 0.003), seed=7, velocity="exact")
    spread = (three.q_measured - three.q[:-1]).std(axis=0)
    assert spread[0] == 0.0 and spread[1] == pytest.approx(0.01, rel=0.05) and spread[2] == pytest.approx(0.003, rel=0.05)
    again = sampled(TABLE1, 20.0, rate=1000.0, pose_noise=0.02, seed=7, velocity="exact")
    np.testing.assert_array_equal(again.q_measured, run.q_measured)


def test_settling_and_sample_grid():
    run = sampled(FIG2, 20.0, rate=1000.0, velocity="exact", settle_tol=0.1)
    assert run.t.shape == (20001,) and run.t[-1] == pytest.approx(20.0) and np.isfinite(run.t_settle)
    norms = np.linalg.norm(run.e, axis=1)
    k = int(round(run.t_settle * 1000))
    assert np.all(norms[k:] < run.settle_tol) and norms[k - 1] >= run.settle_tol


def test_a_slow_sampler_can_destabilize_the_unbounded_controller():
    """Stiff gains sampled at 20 Hz: the discrete loop is unstable and the run fails with the blow-up
    status; the same gains at 2 kHz track."""
    stiff = UnboundedController((4000.0, 4000.0, 400.0), (1000.0, 1000.0, 100.0))
    with pytest.raises(SimulationError, match="blow-up bound"):
        simulate_sampled(stiff, FIG2.q_initial, FIG2.dq_initial, 5.0, rate=20.0, velocity="exact", blowup=1e6)
    ok = simulate_sampled(stiff, FIG2.q_initial, FIG2.dq_initial, 5.0, rate=2000.0, velocity="exact")
    assert np.linalg.norm(ok.e[-1]) < 1e-2


@pytest.mark.parametrize("options, error, match", [
    (dict(controller=lambda t, q, dq, ref: np.zeros(3)), TypeError, "`controller` must be a built-in controller"),
    (dict(rate=30.0, t_final=0.05), ValueError, "whole number of samples"),
    (dict(rate=0.0), ValueError, "`rate` must be positive"),
    (dict(velocity="kalman"), ValueError, "`velocity` must be one of exact, difference, filtered"),
    (dict(velocity="filtered"), ValueError, "`filter_time` must be positive with velocity='filtered'"),
    (dict(filter_time=0.1), ValueError, "`filter_time` must be positive with velocity='filtered' and 0 otherwise"),
    (dict(pose_noise=-0.1), ValueError, "`pose_noise` must be non-negative"),
    (dict(pose_noise=(0.1, 0.1)), ValueError, "`pose_noise` must be a non-negative number"),
    (dict(q_initial=(1e13, 0.0, 0.0)), ValueError, "beyond the blow-up bound"),
    (dict(q_initial=np.zeros((2, 3))), ValueError, "one run at a time"),
    (dict(reference="ellipse"), TypeError, "`reference` must be a HarmonicReference or a SampledReference"),
    (dict(input_limit=0.0), ValueError, "`input_limit` must be positive"),
    (dict(max_step=-1.0), ValueError, "`max_step` must be positive"),
])
def test_bad_input_is_refused(options, error, match):
    args = dict(controller=CylindricalController((32, 32, 1.5)), q_initial=(0, 0, 0), dq_initial=(0, 0, 0),
                t_final=1.0, rate=100.0)
    args.update(options)
    with pytest.raises(error, match=match):
        simulate_sampled(args.pop("controller"), args.pop("q_initial"), args.pop("dq_initial"), args.pop("t_final"),
                         **args)


def test_input_limit_bounds_the_applied_inputs():
    """Under input_limit the ISI is that of the clipped held inputs."""
    run = sampled(TABLE1, 5.0, rate=100.0, velocity="exact", input_limit=200.0)
    assert np.abs(run.U).max() > 200.0
    assert run.isi == pytest.approx(np.sum(np.clip(run.U, -200.0, 200.0) ** 2) / 100.0, rel=1e-12)


def test_controller_with_the_bounded_law_ignores_the_velocity_estimate():
    """The bounded controller's law has no velocity term: the exact and differenced estimates give
    the same run."""
    a = sampled(TABLE1, 5.0, rate=100.0, velocity="exact")
    b = sampled(TABLE1, 5.0, rate=100.0, velocity="difference")
    assert a.isi == b.isi

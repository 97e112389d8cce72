"""Sampled-data control: the hold, the measurements, the velocity estimates, and the approach to the
continuous closed loop as the sampling rate grows."""
import math
import time

import numba
import numpy as np
import pytest

from omnitrack import (BoundedController, ComputedTorqueController, ControlLaw, CylindricalController,
                       HarmonicReference, RobotParameters, SimulationError, UnboundedController, lawkit, simulate,
                       simulate_sampled)
import laws_by_hand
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
    (dict(controller="bounded"), TypeError, "`controller` must be a built-in controller .* or a law"),
    (dict(controller=[CylindricalController((32, 32, 1.5))]), TypeError, "`controller` must be a built-in controller"),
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
    (dict(delay=-0.01), ValueError, "`delay` must be non-negative"),
    (dict(delay=float("nan")), ValueError, "`delay` must be"),
    (dict(delay_samples=float("inf")), ValueError, "`delay_samples` must be"),
    (dict(delay=0.01, delay_samples=1), ValueError, "give the delay once"),
    (dict(delay=1.0), ValueError, r"the delay \(1 s\) must be shorter than `t_final`"),
    (dict(delay_samples=100), ValueError, r"must be shorter than `t_final`"),
    (dict(predict="ahead"), ValueError, "`predict` must be None or one of 'apply', 'mid-hold'"),
    (dict(predict_rate="reference"), ValueError, "`predict_rate` = 'reference' needs a prediction"),
    (dict(predict="apply", predict_rate="kalman"), ValueError, "`predict_rate` must be one of 'measured', 'reference'"),
    (dict(max_step=1e-9, t_final=100.0), ValueError, "more than the 2e\\+09 a run may take"),
    (dict(seed="abc"), ValueError, "`seed` must be"),
    (dict(seed=True), ValueError, "`seed` must be"),
    (dict(controller=BoundedController), TypeError, "not its class"),
    (dict(params=[P, P]), TypeError, "`params` must be one RobotParameters"),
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


# ----------------------------------------------------------------------------- a user's law, sampled
PAR = P.kernel_vector()
KP, KD = 4.0, 4.0


computed_torque = laws_by_hand.computed_torque(KP, KD)  # written from lawkit's pieces


computed_torque_compiled = numba.njit(computed_torque)
CT = ComputedTorqueController((KP,) * 3, (KD,) * 3)
NOISY = dict(rate=100.0, pose_noise=0.01, seed=4)


def sampled_law(law, t_final=3.0, **options):
    return simulate_sampled(law, TABLE1.q_initial, TABLE1.dq_initial, t_final, **options)


def assert_runs_close(a, b, rtol):
    for name in ("q", "dq", "q_measured", "dq_estimated", "U"):
        x, y = getattr(a, name), getattr(b, name)
        np.testing.assert_allclose(x, y, rtol=rtol, atol=rtol * np.abs(y).max(), err_msg=name)
    for name in ("isi", "rmse_e", "rmse_de", "t_settle"):
        assert getattr(a, name) == pytest.approx(getattr(b, name), rel=rtol), name


@pytest.mark.parametrize("velocity", ["exact", "difference"])
def test_a_compiled_computed_torque_law_sampled_equals_the_builtin(velocity):
    """Independent computation: computed torque written by hand with lawkit (compiled) and the
    built-in ComputedTorqueController (its own kernel), both sampled at 100 Hz from noisy poses:
    the states, measurements, estimates, held inputs and indices agree to 1e-12."""
    law = sampled_law(computed_torque_compiled, velocity=velocity, **NOISY)
    builtin = sampled_law(CT, velocity=velocity, **NOISY)
    assert law.controller == ControlLaw(computed_torque_compiled) and law.controller.compiled
    assert_runs_close(law, builtin, 1e-12)


@pytest.mark.parametrize("velocity", ["exact", "difference"])
def test_the_same_law_in_python_gives_the_compiled_run(velocity):
    """The law as a plain Python function (evaluated from Python at each sample) against its
    compilation (inside the compiled loop): the same run to 1e-12, under a named ControlLaw."""
    python = sampled_law(ControlLaw(computed_torque, name="ct by hand"), velocity=velocity, **NOISY)
    compiled = sampled_law(computed_torque_compiled, velocity=velocity, **NOISY)
    assert python.controller.name == "ct by hand" and not python.controller.compiled
    assert_runs_close(python, compiled, 1e-12)


def test_a_law_is_handed_the_measured_pose_the_estimate_and_the_reference_at_each_sample():
    """What a Python law receives, recorded by the law itself: at t_k = k / rate, the measured pose
    and the filtered estimate the run reports, and the reference (numpy's evaluation) at t_k."""
    seen = []

    def recording(t, q, dq, ref):
        seen.append((t, q.copy(), dq.copy(), [r.copy() for r in ref]))
        return computed_torque(t, q, dq, ref)

    run = sampled_law(recording, 0.5, velocity="filtered", filter_time=0.05, **NOISY)
    # one call per sample: the first, the check at t_0 before the run, gives the first sample's inputs
    assert len(seen) == 50 and [s[0] for s in seen] == pytest.approx(run.t[:-1], rel=0, abs=0)
    np.testing.assert_array_equal(np.array([s[1] for s in seen]), run.q_measured)
    np.testing.assert_array_equal(np.array([s[2] for s in seen]), run.dq_estimated)
    for (t, _, _, ref) in seen[::7]:
        for got, want in zip(ref, REF.evaluate(t)):
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)
    np.testing.assert_array_equal(run.U, np.array([computed_torque(t, q, dq, ref) for t, q, dq, ref in seen]))


def test_a_sampled_law_approaches_its_continuous_run_at_first_order():
    """Independent computation: the compiled law under simulate (continuous, DOP853) against the same
    law sampled with exact velocities at 1 kHz and 10 kHz: the relative differences in ISI and
    RMSE(e) shrink about tenfold per decade of rate and are below 1e-3 at 10 kHz."""
    continuous = simulate(computed_torque_compiled, TABLE1.q_initial, TABLE1.dq_initial, 5.0, n_points=0)
    gaps = []
    for rate in (1000.0, 10000.0):
        run = sampled_law(computed_torque_compiled, 5.0, rate=rate, velocity="exact")
        gaps.append([abs(run.isi / continuous.isi - 1), abs(run.rmse_e / continuous.rmse_e - 1)])
    gaps = np.array(gaps)
    assert np.all(gaps[1] < 1e-3)
    assert np.all((gaps[0] / gaps[1] > 5) & (gaps[0] / gaps[1] < 20))


def nan_after_half_a_second(t, q, dq, ref):
    return np.array([np.nan if t > 0.5 else 0.0, 0.0, 0.0])


def two_inputs_after_half_a_second(t, q, dq, ref):
    return np.zeros(2 if t > 0.5 else 3)


def two_inputs(t, q, dq, ref):
    return np.zeros(2)


def raises_after_half_a_second(t, q, dq, ref):
    if t > 0.5:
        raise ZeroDivisionError("no gain left")
    return np.zeros(3)


# the first sample after 0.5 s at 100 Hz, and the law's arguments there as the message gives them
AT_SAMPLE = r"at t = 0\.51 s \(q = \[[-0-9.e, ]+\], dq = \[[-0-9.e, ]+\]\)"


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "compiled"])
@pytest.mark.parametrize("law, error, message", [
    (nan_after_half_a_second, SimulationError,
     r"simulation failed: the control law `nan_after_half_a_second` returned U = \[nan, 0\.0, 0\.0\] " + AT_SAMPLE),
    (raises_after_half_a_second, SimulationError,
     r"simulation failed: the control law `raises_after_half_a_second` raised ZeroDivisionError: no gain left "
     + AT_SAMPLE),
    (two_inputs_after_half_a_second, TypeError, r"`controller` two_inputs_after_half_a_second must return the three "
                                                r"wheel inputs U \(shape \(3,\)\), got shape \(2,\) at t = 0\.51 s"),
    (two_inputs, TypeError, r"`controller` two_inputs must return the three wheel inputs U \(shape \(3,\)\), got "
                            r"shape \(2,\) at t = 0 s"),
], ids=["nan", "raises", "shape-later", "shape-at-t0"])
def test_a_failing_law_stops_the_run_at_its_sample_with_what_it_did(law, error, message, compiled):
    """A law's failure at a sample, as simulate reports a law's failure: a non-finite output or an
    exception (the cause) with the law's name, the sample time, and the q and dq it was handed; an
    output of another shape with that shape. A compiled law fails exactly as its Python form."""
    raises = law is raises_after_half_a_second
    if compiled:
        law = numba.njit(law)
    start = time.perf_counter()
    with pytest.raises(error, match=message) as info:
        simulate_sampled(law, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 2.0, rate=100.0, pose_noise=0.01, seed=1)
    assert time.perf_counter() - start < 10.0  # a new compiled law costs its adapter's compilation
    if raises:
        assert isinstance(info.value.__cause__, ZeroDivisionError)


def test_a_python_law_that_writes_into_its_arguments_is_refused():
    """The arrays a Python law receives at a sample are read-only, as simulate hands them over."""
    def writes(t, q, dq, ref):
        if t > 0.1:
            q[0] = 0.0
        return np.zeros(3)

    with pytest.raises(ValueError, match="`controller` writes must not modify its arguments q, dq or ref"):
        simulate_sampled(writes, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 1.0, rate=100.0)


def test_a_run_too_large_for_the_memory_is_refused_before_any_work():
    with pytest.raises(ValueError, match=r"samples would need about .* `memory_share`"):
        simulate_sampled(BoundedController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 100.0, rate=1e5,
                         memory_share=1e-6)


# ----------------------------------------------------------------------------- delay and prediction
CENTRED = P.replace(d=0.0)  # no displaced mass: along x at a fixed heading the robot is m x'' = F - c x'
K_LINEAR = (40.0, 6.0)
CENTRED_PAR = CENTRED.kernel_vector()


def push_along_x(t, q, dq, ref):
    """A linear law on x alone, F = -kp x - kd x', as wheel inputs (no force along y, no torque)."""
    kp, kd = K_LINEAR
    return lawkit.wheel_inputs(q[2], -kp * q[0] - kd * dq[0], 0.0, 0.0, CENTRED_PAR)


def delayed_linear_samples(rate, periods, n_samples, z0):
    """Closed form (matrix exponentials, scipy): the sampled states of m x'' = F - c x' under the
    linear law F_k = -K z_k computed at t_k and applied from t_k + D, D = (n + f) / rate, no force
    before the first applies. Over [t_k, t_k+1) the force is F_{k-n-1} until t_k + f T, F_{k-n}
    after it: z_{k+1} = e^{AT} z_k + e^{A(1-f)T} G(fT) F_{k-n-1} + G((1-f)T) F_{k-n}, with
    G(s) = integral_0^s e^{Ar} dr B. The mass and the damping come from omnitrack.model."""
    from scipy.linalg import expm

    from omnitrack import model
    m = model.mass_matrix(0.0, CENTRED)[0, 0]
    c = model.gyro_damping_matrix(0.0, 0.0, CENTRED)[0, 0]
    A = np.array([[0.0, 1.0], [0.0, -c / m]])
    B = np.array([0.0, 1.0 / m])

    def flow(s):  # (e^{As}, G(s))
        big = np.zeros((3, 3))
        big[:2, :2], big[:2, 2] = A * s, B * s
        E = expm(big)
        return E[:2, :2], E[:2, 2]

    T = 1.0 / rate
    n, f = int(np.floor(periods)), periods - np.floor(periods)
    Phi, G_T = flow(T)
    Phi_after, G_after = flow((1 - f) * T)
    _, G_before = flow(f * T)
    K = np.array(K_LINEAR)
    z = np.array(z0, dtype=float)
    Z, F = [z], []
    for k in range(n_samples):
        F.append(-K @ z)
        force = (lambda j: F[j] if j >= 0 else 0.0)
        if f == 0.0:
            z = Phi @ z + G_T * force(k - n)
        else:
            z = Phi @ z + Phi_after @ G_before * force(k - n - 1) + G_after * force(k - n)
        Z.append(z)
    return np.array(Z)


@pytest.mark.parametrize("periods", [0.0, 1.0, 0.4, 2.7])
@pytest.mark.parametrize("compiled", [False, True], ids=["python", "compiled"])
def test_a_delayed_hold_matches_the_closed_form_on_a_linear_plant(periods, compiled):
    """Closed form: the centred robot pushed along x at a fixed heading is the linear plant
    m x'' = F - c x'; sampled at 20 Hz with a delay of 0, 1, 0.4 and 2.7 periods, its sampled states
    agree with the exact discretization (matrix exponentials) to 1e-9, and it never leaves the x-axis
    nor turns."""
    law = numba.njit(push_along_x) if compiled else push_along_x
    run = simulate_sampled(law, (0.5, 0.0, 0.0), (0.2, 0.0, 0.0), 3.0, rate=20.0, velocity="exact",
                           delay_samples=periods, params=CENTRED, max_step=1e-3)
    want = delayed_linear_samples(20.0, periods, 60, (0.5, 0.2))
    np.testing.assert_allclose(run.q[:, 0], want[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.dq[:, 0], want[:, 1], rtol=0, atol=1e-9)
    assert np.abs(run.q[:, 1:]).max() < 1e-12 and np.abs(run.dq[:, 1:]).max() < 1e-12
    assert run.delay == pytest.approx(periods / 20.0, rel=1e-15) and run.lead == 0.0


def test_a_delay_changes_the_run_as_a_delay_does():
    """Without the closed form: the delayed plant differs from the undelayed one (the delay is not
    ignored), and a delay given in seconds is the same run as the same delay in sample periods."""
    seconds = simulate_sampled(push_along_x, (0.5, 0, 0), (0.2, 0, 0), 3.0, rate=20.0, velocity="exact",
                               delay=0.135, params=CENTRED)
    periods = simulate_sampled(push_along_x, (0.5, 0, 0), (0.2, 0, 0), 3.0, rate=20.0, velocity="exact",
                               delay_samples=2.7, params=CENTRED)
    none = simulate_sampled(push_along_x, (0.5, 0, 0), (0.2, 0, 0), 3.0, rate=20.0, velocity="exact",
                            params=CENTRED)
    np.testing.assert_allclose(seconds.q, periods.q, rtol=0, atol=1e-13)
    assert np.abs(none.q[:, 0] - seconds.q[:, 0]).max() > 0.05
    # before the first inputs apply (2.7 periods), the robot coasts: the same as with no law at all
    np.testing.assert_array_equal(seconds.U[0], push_along_x(0.0, seconds.q_measured[0], seconds.dq[0], None))
    coast = simulate_sampled(lambda t, q, dq, ref: np.zeros(3), (0.5, 0, 0), (0.2, 0, 0), 0.15, rate=20.0,
                             velocity="exact", params=CENTRED)
    np.testing.assert_allclose(seconds.q[:3], coast.q[:3], rtol=0, atol=1e-15)


LINE_VELOCITY = np.array([1.5, -0.5, 0.0])


def line(t):
    """A straight line at constant velocity, the heading fixed: (q0, dq0, ddq0) at t, each of shape
    t.shape + (3,)."""
    t = np.asarray(t, dtype=float)
    q = np.array([0.2, 1.0, 0.3]) + LINE_VELOCITY * t[..., None]
    return q, np.broadcast_to(LINE_VELOCITY, q.shape).copy(), np.zeros_like(q)


@pytest.mark.parametrize("predict, predict_rate, velocity", [
    ("apply", "measured", "exact"), ("mid-hold", "measured", "exact"), ("mid-hold", "measured", "difference"),
    ("apply", "reference", "difference"), ("mid-hold", "reference", "exact"),
])
def test_a_prediction_is_exact_for_a_known_uniform_motion(predict, predict_rate, velocity):
    """Closed form: without damping (h = 0) and without input, a robot that does not turn moves on a
    straight line at constant velocity, q(t) = q(0) + v t. Predicting along the measured rate (true or
    differenced: both are v on a line) or along the reference's rate (a reference on the same line)
    then gives the pose at t_k + lead exactly (to 1e-12 m), and the law is called at that time with
    the reference there."""
    frictionless = P.replace(cv=0.0)
    assert frictionless.h == 0.0
    from omnitrack import SampledReference
    reference = SampledReference.from_function(line, 1.0, step=0.01)
    seen = []

    def coasting(t, q, dq, ref):
        seen.append((t, ref[0].copy()))
        return np.zeros(3)

    q_start = line(0.0)[0]
    run = simulate_sampled(coasting, q_start, LINE_VELOCITY, 0.5, rate=40.0, velocity=velocity, delay_samples=1.3,
                           predict=predict, predict_rate=predict_rate, params=frictionless, reference=reference)
    lead = 1.3 / 40.0 + (0.5 / 40.0 if predict == "mid-hold" else 0.0)
    assert run.lead == pytest.approx(lead, rel=1e-15) and run.predict == predict
    assert run.predict_rate == predict_rate
    t_law = run.t[:-1] + lead
    truth = line(t_law)[0]
    np.testing.assert_allclose(run.q, line(run.t)[0], rtol=0, atol=1e-12)  # it does move on the line
    np.testing.assert_allclose(run.q_predicted, truth, rtol=0, atol=1e-12)
    assert np.abs(run.q_measured - truth).max() > 0.04  # what the prediction corrects
    np.testing.assert_allclose(run.dq_predicted[1:], np.broadcast_to(LINE_VELOCITY, (19, 3)), rtol=0, atol=1e-12)
    np.testing.assert_allclose([s[0] for s in seen], t_law, rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.array([s[1] for s in seen]), truth, rtol=0, atol=1e-12)


PUSH = 2.0  # N along x


PUSHED = P.replace(d=0.0, cv=0.0)  # centred, no damping: a constant force accelerates it uniformly
PUSHED_PAR = PUSHED.kernel_vector()
X0, V0 = np.array([0.5, -1.0, 0.2]), np.array([0.3, 0.0, 0.0])


def parabola(t):
    """The uniformly accelerated motion under PUSH along x (the acceleration from omnitrack.model): q0, dq0,
    ddq0 at t, each of shape t.shape + (3,)."""
    from omnitrack import model
    a = np.array([PUSH / model.mass_matrix(0.0, PUSHED)[0, 0], 0.0, 0.0])
    t = np.asarray(t, dtype=float)[..., None]
    return X0 + V0 * t + 0.5 * a * t ** 2, V0 + a * t, np.broadcast_to(a, t.shape[:-1] + (3,)).copy()


def pushing(t, q, dq, ref):
    return lawkit.wheel_inputs(q[2], PUSH, 0.0, 0.0, PUSHED_PAR)


def pushed_run(rate=40.0, **options):
    from omnitrack import SampledReference
    return simulate_sampled(pushing, X0, V0, 0.5, rate=rate, params=PUSHED, predict_rate="reference",
                            reference=SampledReference.from_function(parabola, 1.0, step=0.01), **options)


@pytest.mark.parametrize("velocity", ["exact", "difference"])
def test_the_velocity_predicted_along_the_reference_is_exact_for_a_uniform_acceleration(velocity):
    """Closed form: the centred robot without damping under a constant force F along x at a fixed
    heading accelerates uniformly, x(t) = x0 + v0 t + F t^2 / (2m) (m from omnitrack.model), as does
    a reference on the same parabola. Predicted to mid-hold along the reference, the velocity handed
    to the law is the true velocity at t_k + T/2 to 1e-12 (the backward difference is the velocity
    half a period back, and that lag is carried as well); the pose, predicted to first order, is off
    by exactly F (T/2)^2 / (2m) along x."""
    run = pushed_run(velocity=velocity, predict="mid-hold")
    lead = 0.5 / 40.0
    np.testing.assert_allclose(run.q, parabola(run.t)[0], rtol=0, atol=1e-12)  # it does move on the parabola
    t_law = run.t[1:-1] + lead
    np.testing.assert_allclose(run.dq_predicted[1:], parabola(t_law)[1], rtol=0, atol=1e-12)
    a = parabola(0.0)[2]
    np.testing.assert_allclose(parabola(t_law)[0] - run.q_predicted[1:], np.broadcast_to(0.5 * a * lead ** 2, (19, 3)),
                               rtol=0, atol=1e-12)


def test_a_prediction_to_the_apply_time_without_delay_still_carries_the_differenced_velocity():
    """Lead 0 (predict="apply", no delay): the pose is the measured one, and along the reference the
    differenced velocity is still carried by its own lag of half a period: the true velocity at t_k."""
    run = pushed_run(velocity="difference", predict="apply")
    assert run.lead == 0.0
    np.testing.assert_array_equal(run.q_predicted, run.q_measured)
    np.testing.assert_allclose(run.dq_predicted[1:], parabola(run.t[1:-1])[1], rtol=0, atol=1e-12)
    assert np.abs(run.dq_estimated[1:] - run.dq_predicted[1:]).max() > 1e-4  # what it corrects


def test_the_filtered_velocity_is_carried_by_its_lag_once_its_start_has_died_out():
    """A first-order filter with time constant tau on a ramp lags it by tau in its steady state, and the
    difference by half a period more: predicted along the reference, the filtered velocity is the true
    velocity at t_k + T/2 once the filter's start (a factor (tau / (tau + T))^k) has died out."""
    tau = 0.01
    run = pushed_run(rate=200.0, velocity="filtered", filter_time=tau, predict="mid-hold")
    late = np.arange(60, 100)  # (tau / (tau + T))^60 = (2/3)^60, below 1e-10
    np.testing.assert_allclose(run.dq_predicted[late], parabola(run.t[late] + 0.5 / 200.0)[1], rtol=0, atol=1e-10)


def test_predicting_half_a_hold_ahead_shrinks_the_hold_error():
    """The purpose of the prediction: on Table 1's set-up at 100 Hz with a one-sample delay, the
    bounded controller's RMSE(e) over 20 s with the pose predicted to mid-hold along the reference's
    rate is within 2 % of the undelayed run at 1 kHz, and the uncompensated run's is at least 5 %
    above it."""
    setup = dict(rate=100.0, velocity="exact", delay_samples=1)
    plain = sampled(TABLE1, 20.0, **setup)
    predicted = sampled(TABLE1, 20.0, predict="mid-hold", predict_rate="reference", **setup)
    fine = sampled(TABLE1, 20.0, rate=1000.0, velocity="exact")
    assert abs(predicted.rmse_e / fine.rmse_e - 1) < 0.02
    assert plain.rmse_e / fine.rmse_e > 1.05


def test_a_delayed_predicted_law_approaches_its_continuous_run_at_first_order():
    """Independent computation: the compiled computed-torque law under simulate (continuous) against
    the same law sampled with a one-sample delay and the pose predicted to mid-hold, at 1 kHz and
    10 kHz: the relative differences in ISI and RMSE(e) shrink about tenfold per decade of rate."""
    continuous = simulate(computed_torque_compiled, TABLE1.q_initial, TABLE1.dq_initial, 5.0, n_points=0)
    gaps = []
    for rate in (1000.0, 10000.0):
        run = sampled_law(computed_torque_compiled, 5.0, rate=rate, velocity="exact", delay_samples=1,
                          predict="mid-hold")
        gaps.append([abs(run.isi / continuous.isi - 1), abs(run.rmse_e / continuous.rmse_e - 1)])
    gaps = np.array(gaps)
    assert np.all(gaps[1] < 1e-3)
    assert np.all((gaps[0] / gaps[1] > 5) & (gaps[0] / gaps[1] < 20))


@pytest.mark.parametrize("velocity", ["exact", "difference"])
def test_delay_and_prediction_are_the_same_for_a_law_and_the_builtin(velocity):
    """Independent computation: computed torque written with lawkit (Python, paused at each sample;
    compiled, inside the loop) and the built-in controller's kernel, with a delay of 1.5 periods and
    the pose predicted to mid-hold along the reference's rate: the same run to 1e-12."""
    options = dict(delay_samples=1.5, predict="mid-hold", predict_rate="reference", velocity=velocity, **NOISY)
    builtin = sampled_law(CT, **options)
    assert_runs_close(sampled_law(computed_torque_compiled, **options), builtin, 1e-12)
    assert_runs_close(sampled_law(computed_torque, **options), builtin, 1e-12)
    rate = REF.evaluate(builtin.t[:-1])[1]  # numpy's reference, at the sample times
    np.testing.assert_allclose(builtin.q_predicted, builtin.q_measured + builtin.lead * rate, rtol=1e-13, atol=1e-12)


def test_heading_noise_reaches_only_the_heading():
    """Pose noise (0, 0, 0.02 rad): the measured x and y are exact, the heading has the stated spread."""
    run = sampled(TABLE1, 10.0, rate=400.0, pose_noise=(0.0, 0.0, 0.02), seed=9, velocity="exact")
    error = run.q_measured - run.q[:-1]
    assert np.abs(error[:, :2]).max() == 0.0
    assert 0.019 < error[:, 2].std() < 0.021


def test_a_python_law_with_a_state_is_called_once_per_sample():
    """A digital PI law keeps its integral in a closure: called once per sample, its first input is
    its gain on the first error alone and the integral after n samples is the sum of n errors."""
    calls = []

    def pi(t, q, dq, ref):
        calls.append(t)
        e = q - ref[0]
        pi.integral = getattr(pi, "integral", 0.0) + e / 100.0
        return -40.0 * e - 10.0 * pi.integral

    run = simulate_sampled(pi, (1.0, -2.0, 0.3), (0.0, 0.0, 0.0), 1.0, rate=100.0, velocity="exact")
    assert len(calls) == 100 and calls == pytest.approx(run.t[:-1], rel=0, abs=1e-15)
    e0 = run.q_measured[0] - REF.evaluate(0.0)[0]
    np.testing.assert_allclose(run.U[0], -40.0 * e0 - 10.0 * e0 / 100.0, rtol=1e-14)


def test_a_long_compiled_run_returns_to_the_interpreter_between_chunks(monkeypatch):
    """A run is cut into calls into compiled code of a bounded work (so that Ctrl-C can stop it):
    with a tiny chunk the run is the same, sample for sample, as in one call."""
    import omnitrack.digital as digital
    whole = sampled(TABLE1, 2.0, rate=100.0, velocity="exact", delay_samples=0.5)
    monkeypatch.setattr(digital, "_STEPS_PER_CALL", 7)
    chunked = sampled(TABLE1, 2.0, rate=100.0, velocity="exact", delay_samples=0.5)
    np.testing.assert_array_equal(chunked.q, whole.q)
    np.testing.assert_array_equal(chunked.U, whole.U)


def test_no_bound_may_be_given_as_inf_and_a_zero_dimensional_noise_as_a_number():
    a = sampled(TABLE1, 1.0, rate=100.0, input_limit=float("inf"), pose_noise=np.array(0.01), seed=3)
    b = sampled(TABLE1, 1.0, rate=100.0, pose_noise=0.01, seed=3)
    assert a.input_limit == math.inf and a.noise == b.noise == (0.01, 0.01, 0.0)
    np.testing.assert_array_equal(a.q, b.q)


def test_a_sampled_reference_needs_to_span_the_run_and_the_last_prediction_only():
    """The law's last time is the last sample's plus the lead: a reference that ends at t_final serves a
    run predicted half a period ahead, and one that ends before the last prediction is refused by name."""
    from omnitrack import SampledReference
    ref = SampledReference.from_function(REF, 1.0, step=0.01)
    sampled(TABLE1, 1.0, rate=100.0, reference=ref, predict="mid-hold")  # last law time 0.995 s
    with pytest.raises(ValueError, match="the law's last time, 1.04 s"):
        sampled(TABLE1, 1.0, rate=100.0, reference=ref, delay_samples=5, predict="apply")

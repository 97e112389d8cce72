"""``omnitrack.book.studies.linear`` against cases with known answers: computed torque on the exact model,
a rotating-frame system with a closed-form monodromy matrix, the held double integrator, the margins of
the double integrator under PD feedback; and its predicted decay rates against simulated ones."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from omnitrack import ComputedTorqueController, HarmonicReference
from omnitrack.book.studies import laws, linear
from omnitrack.book.studies.linear import paper_controllers


def axis_exponents(kp, kd):
    """The roots of s^2 + kd s + kp, axis by axis."""
    return np.concatenate([np.roots([1.0, d, p]) for p, d in zip(kp, kd)])


def test_computed_torque_multipliers_are_those_of_its_error_equation():
    kp, kd = (4.0, 9.0, 1.0), (5.0, 2.0, 1.0)   # roots -1, -4; -1 ± 2.83i; -0.5 ± 0.87i
    result = linear.floquet(linear.closed_loop(ComputedTorqueController(kp, kd)), steps=1024, pieces=8)
    T = 2 * math.pi
    expected = np.exp(axis_exponents(kp, kd) * T)
    assert result.lti
    assert result.period == pytest.approx(T, rel=1e-12)
    # each multiplier of the error equation is one of the loop's and back, to 1e-7 (and 1e-14 absolute,
    # eigenvalues far below the matrix's norm carry rounding of that size)
    distance = np.abs(result.multipliers[:, None] - expected[None, :])
    assert np.all(distance.min(axis=0) <= 1e-7 * np.abs(expected) + 1e-14)
    assert np.all(distance.min(axis=1) <= 1e-7 * np.abs(result.multipliers) + 1e-14)
    assert result.decay_rate == pytest.approx(0.5, rel=1e-8)   # the slowest root, -0.5 ± 0.87i
    modes = linear.floquet_modes(result).set_index("axis")
    assert modes.loc["heading", "omega_n"] == pytest.approx(1.0, rel=1e-7)
    assert modes.loc["heading", "zeta"] == pytest.approx(0.5, rel=1e-7)
    assert modes.loc["y", "omega_n"] == pytest.approx(3.0, rel=1e-7)   # the branch 2.83 rad/s, not 2.83 - 3


def rotating(A0, w):
    """xi' = R(t) A0 R(t)^T xi with R(t) = expm(Omega t), Omega the rotation at w rad/s in the first two
    coordinates; with eta = R^T xi, eta' = (A0 - Omega) eta, so Phi(T) = R(T) expm((A0 - Omega) T)."""
    n = A0.shape[0]
    omega = np.zeros((n, n))
    omega[0, 1], omega[1, 0] = -w, w

    def a_of_t(t):
        R = np.array([expm(omega * s) for s in t])
        return R @ A0 @ np.swapaxes(R, 1, 2)

    return omega, a_of_t


def test_rotating_frame_monodromy_is_closed_form():
    A0 = np.array([[-0.3, 1.0, 0.0], [-2.0, -0.1, 0.5], [0.2, 0.0, -1.0]])
    w = 3.0
    T = 2 * math.pi / w        # R(T) = I: the system is T-periodic
    omega, a_of_t = rotating(A0, w)
    expected = expm(omega * T) @ expm((A0 - omega) * T)
    phi = linear.monodromy(a_of_t, T, steps=400)
    np.testing.assert_allclose(phi, expected, rtol=0, atol=1e-8)
    # the QR method's exponents are the real parts of log(mu)/T, for the same maps in pieces
    maps = linear.transition_maps(a_of_t, 0.0, T, 400, 8)
    real = np.sort(np.log(np.abs(np.linalg.eigvals(expected))) / T)[::-1]
    np.testing.assert_allclose(linear.qr_exponents(maps, T, repeats=60), real, atol=2e-3)
    # and A(t) is not constant: the closed form is not that of the averaged system
    assert not np.allclose(expm(a_of_t(np.linspace(0, T, 200)).mean(axis=0) * T), expected, atol=1e-3)


def held_double_integrator(T, k1, k2, samples=1):
    F = lambda t: np.broadcast_to([[0.0, 1.0], [0.0, 0.0]], np.shape(t) + (2, 2))   # noqa: E731
    G = lambda t: np.broadcast_to([[0.0], [1.0]], np.shape(t) + (2, 1))              # noqa: E731
    Phi, Gam = linear.zoh_maps(F, G, np.arange(samples) * T, T, 3)
    K = np.broadcast_to([[-k1, -k2]], (samples, 1, 2))
    return Phi, Gam, K


def test_held_double_integrator_matches_c2d_and_its_closed_form():
    import control

    T, k1, k2 = 0.3, 4.0, 1.0
    Phi, Gam, K = held_double_integrator(T, k1, k2)
    held = control.c2d(control.ss([[0, 1], [0, 0]], [[0], [1]], np.eye(2), 0), T, method="zoh")
    np.testing.assert_allclose(Phi[0], held.A, atol=1e-14)
    np.testing.assert_allclose(Gam[0], held.B, atol=1e-14)
    M = linear.sampled_matrix(Phi[0], Gam[0], K[0], T)
    closed = np.array([[1 - k1 * T * T / 2, T - k2 * T * T / 2], [-k1 * T, 1 - k2 * T]])
    np.testing.assert_allclose(M, closed, atol=1e-14)
    trace, det = 2 - k2 * T - k1 * T * T / 2, 1 - k2 * T + k1 * T * T / 2
    rho = max(abs(np.roots([1.0, -trace, det])))
    assert max(abs(np.linalg.eigvals(M))) == pytest.approx(rho, rel=1e-12)
    # one sample of delay: the state gains u_{k-1}, and xi' = Phi xi + Gam u_{k-1}, u_k = K xi
    delayed = linear.sampled_matrix(Phi[0], Gam[0], K[0], T, delay=1)
    np.testing.assert_allclose(delayed, np.block([[Phi[0], Gam[0]], [K[0], np.zeros((1, 1))]]), atol=1e-14)


def test_held_double_integrator_critical_rate_is_closed_form():
    k1, k2 = 4.0, 1.0
    critical = 1.0 / min(2.0 / k2, 2.0 * k2 / k1)   # Jury: T < 2/k2 and T < 2 k2/k1 (here 2 Hz)

    def stable(rate):
        Phi, Gam, K = held_double_integrator(1.0 / rate, k1, k2)
        return max(abs(np.linalg.eigvals(linear.sampled_matrix(Phi[0], Gam[0], K[0], 1.0 / rate)))) < 1.0

    assert linear.lowest_stable_rate(stable, 0.1, 100.0, rel_tol=1e-6) == pytest.approx(critical, rel=1e-6)
    # the Lyapunov exponent by QR of the same samples agrees with the spectral radius
    T = 0.4
    Phi, Gam, K = held_double_integrator(T, k1, k2, samples=600)
    rho = max(abs(np.linalg.eigvals(linear.sampled_matrix(Phi[0], Gam[0], K[0], T))))
    assert linear.sampled_exponent(Phi, Gam, K, T, discard=100) == pytest.approx(math.log(rho) / T, abs=0.02)


def test_margins_of_the_double_integrator_are_the_known_ones():
    w = 2.0
    known_crossover = w * math.sqrt(2 + math.sqrt(5))
    known_pm = math.atan(2 * math.sqrt(2 + math.sqrt(5)))
    m = linear.lti_margins(w * w, 2 * w)
    assert m["crossover"] == pytest.approx(known_crossover, rel=1e-8)
    assert math.radians(m["phase_margin"]) == pytest.approx(known_pm, rel=1e-8)
    assert m["delay_margin"] == pytest.approx(known_pm / known_crossover, rel=1e-8)
    # sampled at 100 Hz: the whole-sample delay margin of the augmented state lies within one sample
    # of python-control's (which counts the delay beyond the hold)
    rate = 100.0
    sampled = linear.lti_margins(w * w, 2 * w, rate)
    Phi, Gam, K = held_double_integrator(1 / rate, w * w, 2 * w, samples=1)

    def rho(d):
        return max(abs(np.linalg.eigvals(linear.sampled_matrix(Phi[0], Gam[0], K[0], 1 / rate, delay=d))))

    largest = max(d for d in range(60) if rho(d) < 1)
    assert largest / rate <= sampled["delay_margin"] < (largest + 1) / rate


@pytest.mark.parametrize("name", ["unbounded", "bounded"])
def test_predicted_decay_rate_matches_simulation(name):
    loop = linear.closed_loop(paper_controllers()[name])
    predicted = linear.floquet(loop).decay_rate
    measured = linear.measured_decay(loop, predicted=predicted)
    assert measured["rate"] == pytest.approx(predicted, rel=0.01)
    assert measured["e_end"] > 1e-8   # the window stays above the integrator's error


def test_sampled_period_map_and_lyapunov_exponent_agree():
    loop = linear.closed_loop(paper_controllers()["unbounded"])
    exact = linear.sampled_stability(loop, 75 / (2 * math.pi), max_step=0.02)
    near = linear.sampled_stability(loop, 75 / (2 * math.pi) * (1 + 1e-6), max_step=0.02)
    assert (exact.method, near.method) == ("period map", "Lyapunov (QR)")
    assert near.exponent == pytest.approx(exact.exponent, abs=0.05)


def test_sliding_mode_inside_its_layer_linearizes_as_slotine_li():
    t = np.linspace(0.0, 2 * math.pi, 7)
    gains = [linear.input_gains(linear.closed_loop(laws.family(name, 2.0)), t)
             for name in ("slotine_li", "sliding_mode")]
    np.testing.assert_allclose(gains[0], gains[1], rtol=1e-9, atol=1e-9)


def test_refusals_name_the_argument():
    loop = linear.closed_loop(paper_controllers()["bounded"])
    with pytest.raises(ValueError, match="`rate` must be positive"):
        linear.sampled_stability(loop, 0.0)
    with pytest.raises(ValueError, match="`rate` must be finite"):
        linear.delay_margin(loop, math.inf)
    with pytest.raises(ValueError, match="`reference` has no common period"):
        linear.closed_loop(paper_controllers()["bounded"],
                           reference=HarmonicReference.ellipse(angular_rate=math.sqrt(2)))
    with pytest.raises(ValueError, match="`reference` has no common period of at most 10 s"):
        linear.common_period(HarmonicReference.ellipse(frequency=1.0, angular_rate=0.1), max_period=10.0)
    with pytest.raises(TypeError, match="`reference` must be a HarmonicReference"):
        linear.common_period("ellipse")
    with pytest.raises(ValueError, match="`velocity` must be one of"):
        linear.sampled_stability(loop, 10.0, velocity="filtered")
    with pytest.raises(ValueError, match="`delay` must be a non-negative integer"):
        linear.sampled_stability(loop, 10.0, delay=1.5)
    with pytest.raises(TypeError, match="`controller` must be a built-in controller"):
        linear.simulated_breakdown("slotine_li")
    with pytest.raises(ValueError, match="`error` must not be zero"):
        linear.measured_decay(loop, error=(0, 0, 0), predicted=1.0)

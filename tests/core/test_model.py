"""The world-frame model (2.6): its matrices, their structure, forward dynamics, and the power
balance it implies along closed-loop trajectories."""
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st
from scipy.integrate import simpson

from omnitrack import (RobotParameters, forward_dynamics, gyro_damping_matrix, input_matrix,
                       input_matrix_inverse, kinetic_energy, mass_matrix, simulate, wheel_rate_matrix)
from omnitrack import _kernels
from section4 import SETUPS

angles = st.floats(-50.0, 50.0, allow_nan=False)
rates = st.floats(-100.0, 100.0, allow_nan=False)
vectors = st.tuples(rates, rates, rates).map(np.array)


@st.composite
def robot_parameters(draw):
    """Random valid parameter sets spanning an order of magnitude or more around (4.1); d and cv
    are either exactly 0 (centered mass, no back-EMF) or physical (no subnormal values)."""
    f = lambda lo, hi: draw(st.floats(lo, hi, allow_nan=False))  # noqa: E731
    zero_or = lambda lo, hi: draw(st.one_of(st.just(0.0), st.floats(lo, hi)))  # noqa: E731
    return RobotParameters(m0=f(1.0, 100.0), m1=f(0.05, 5.0), r=f(0.02, 0.5), a=f(0.05, 1.0),
                           d=zero_or(1e-4, 0.3), alpha=f(-math.pi, math.pi), rho0=f(0.01, 0.5),
                           rho1=f(0.01, 0.2), rho3=f(0.01, 0.2), cv=zero_or(1e-5, 1.0), cu=f(0.1, 10.0))


def dA_dq3(q3, params):
    """Closed form of dA/dq3 from the entries of A: d(-s)/dq3 = -c, d(c)/dq3 = -s."""
    s, c = params.s(q3), params.c(q3)
    return np.array([[0.0, 0.0, -c], [0.0, 0.0, -s], [-c, -s, 0.0]])


def dissipation_matrix(params):
    """D = diag(h, h, 2 a^2 h): the symmetric part of B left after the gyroscopic terms."""
    return np.diag([params.h, params.h, 2.0 * params.a**2 * params.h])


# ----------------------------------------------------------------------------- the matrices
def test_matrices_closed_form(params):
    """The matrices A, B, P of (2.6) entry by entry, as the paper prints them (m = 23.735 kg,
    Is = 0.914875 kg m^2, m2 = 0.735 kg, h = 9 N s/m, a = 0.25 m for the parameters (4.1))."""
    q3, w = 0.7, -2.3
    s, c = math.sin(math.pi / 6 + q3), math.cos(math.pi / 6 + q3)  # m0 d = 1
    m, Is, m2, h, a = 23.735, 0.914875, 0.735, 9.0, 0.25
    np.testing.assert_allclose(mass_matrix(q3, params),
                               [[m, 0, -s], [0, m, c], [-s, c, Is]], rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(gyro_damping_matrix(q3, w, params),
                               [[h, m2 * w, -c * w], [-m2 * w, h, -s * w], [0, 0, 2 * a * a * h]],
                               rtol=1e-14, atol=1e-15)
    th = q3 + np.array([0.0, 2 * math.pi / 3, 4 * math.pi / 3])
    np.testing.assert_allclose(input_matrix(q3, params),
                               [np.sin(th), -np.cos(th), [-a, -a, -a]], rtol=1e-14, atol=1e-15)


@given(robot_parameters(), angles)
def test_input_matrix_inverse(p, q3):
    """P P^-1 = E and P P^T = diag(3/2, 3/2, 3 a^2): the closed form P^-1 = P^T diag(2/3, 2/3, 1/(3 a^2)) of (2.6)."""
    P = input_matrix(q3, p)
    np.testing.assert_allclose(P @ input_matrix_inverse(q3, p), np.eye(3), atol=1e-12)
    np.testing.assert_allclose(input_matrix_inverse(q3, p) @ P, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(P @ P.T, np.diag([1.5, 1.5, 3 * p.a**2]), atol=1e-12)


finite_inputs = st.floats(-1e4, 1e4, allow_nan=False)


@given(robot_parameters(), angles, finite_inputs, finite_inputs, finite_inputs)
def test_compiled_inverse_input_inverts_P(p, q3, v1, v2, v3):
    """The kernel both simulation paths use for U = P^-1 v: P(q3) U must give v back.

    P comes from ``input_matrix`` (the closed form of (2.6), built independently of the kernel's
    sines and scale factors), so a kernel with a wrong scale in any column fails here.
    """
    U = np.array(_kernels.inverse_input(q3, v1, v2, v3, p.a), dtype=float)
    v = np.array([v1, v2, v3])
    scale = 1e-12 * (np.abs(v).max() / min(p.a, 1.0) + 1.0)
    np.testing.assert_allclose(input_matrix(q3, p) @ U, v, rtol=0, atol=scale)


@given(robot_parameters(), angles)
def test_mass_matrix_symmetric_positive_definite(p, q3):
    """A(q3) is symmetric positive definite; its Schur pivot Is - (m0 d)^2 / m is positive (closed form)."""
    A = mass_matrix(q3, p)
    np.testing.assert_array_equal(A, A.T)
    assert np.linalg.eigvalsh(A).min() > 0.0
    np.linalg.cholesky(A)
    assert p.Is - p.m0d**2 / p.m > 0.0
    assert np.linalg.det(A) == pytest.approx(p.m * (p.m * p.Is - p.m0d**2), rel=1e-9)


@given(robot_parameters(), angles, vectors)
def test_wheel_rate_matrix_matches_kinematics_2_1_to_2_3(p, q3, dq):
    """Independent computation: phi_j' = (Vx sin th_j - Vy cos th_j - a Omega) / r with the body
    velocities (2.3) Vx = x' cos q3 + y' sin q3, Vy = -x' sin q3 + y' cos q3, Omega = q3'."""
    vx = dq[0] * math.cos(q3) + dq[1] * math.sin(q3)
    vy = -dq[0] * math.sin(q3) + dq[1] * math.cos(q3)
    th = np.array([0.0, 2 * math.pi / 3, 4 * math.pi / 3])
    expected = (vx * np.sin(th) - vy * np.cos(th) - p.a * dq[2]) / p.r
    np.testing.assert_allclose(wheel_rate_matrix(q3, p) @ dq, expected, rtol=1e-10,
                               atol=1e-10 * (1 + np.abs(dq).max()) / p.r)


@given(robot_parameters(), angles)
def test_damping_part_of_B_is_cv_JT_J(p, q3):
    """Independent computation: the h-part of B(q3, 0) is the motor's back-EMF (2.5), cv J^T J
    (generalized force P (-cv phi') / r with P = r J^T, phi' = J q'), i.e. D = diag(h, h, 2 a^2 h)."""
    J = wheel_rate_matrix(q3, p)
    np.testing.assert_allclose(gyro_damping_matrix(q3, 0.0, p), p.cv * J.T @ J, rtol=1e-12,
                               atol=1e-12 * p.h)
    np.testing.assert_allclose(gyro_damping_matrix(q3, 0.0, p), dissipation_matrix(p), rtol=1e-12,
                               atol=1e-12 * p.h)


# ----------------------------------------------------------------------------- structure
@given(robot_parameters(), angles, vectors)
def test_gyroscopic_part_does_no_work(p, q3, dq):
    """Closed form: dq^T B(q3, dq3) dq = h (dq1^2 + dq2^2) + 2 a^2 h dq3^2 + dq3 (-c dq1 dq3 - s dq2 dq3);
    the m2 terms cancel, and with h = 0 only the displaced-mass term dq3 (...) is left."""
    c, s = p.c(q3), p.s(q3)
    B = gyro_damping_matrix(q3, dq[2], p)
    expected = (p.h * (dq[0]**2 + dq[1]**2) + 2 * p.a**2 * p.h * dq[2]**2
                + dq[2] * (-c * dq[0] * dq[2] - s * dq[1] * dq[2]))
    scale = (p.h + p.m2 + p.m0d + 1.0) * (1.0 + np.abs(dq).max()) ** 3
    assert dq @ B @ dq == pytest.approx(expected, rel=1e-10, abs=1e-12 * scale)
    B0 = gyro_damping_matrix(q3, dq[2], p.with_damping(0.0))
    assert dq @ B0 @ dq == pytest.approx(dq[2] * (-c * dq[0] * dq[2] - s * dq[1] * dq[2]), rel=1e-10,
                                         abs=1e-12 * scale)


@given(robot_parameters(), angles)
def test_dA_dq3_closed_form_against_finite_differences(p, q3):
    """Independent computation: central differences of mass_matrix agree with dA/dq3."""
    step = 1e-5
    fd = (mass_matrix(q3 + step, p) - mass_matrix(q3 - step, p)) / (2 * step)
    np.testing.assert_allclose(fd, dA_dq3(q3, p), atol=1e-8 * (1 + p.m0d))


@given(robot_parameters(), angles, vectors)
def test_B_minus_half_dA_dt_is_dissipation(p, q3, dq):
    """Closed form: dq^T (B - dA/dt / 2) dq = dq^T D dq with D = diag(h, h, 2 a^2 h) and
    dA/dt = dA/dq3 * dq3 -- the identity behind the power balance d/dt (1/2 dq^T A dq) = dq^T (P U - D dq)."""
    B = gyro_damping_matrix(q3, dq[2], p)
    dA_dt = dA_dq3(q3, p) * dq[2]
    scale = (p.h + p.m2 + p.m0d + 1.0) * (1.0 + np.abs(dq).max()) ** 3
    assert dq @ (B - 0.5 * dA_dt) @ dq == pytest.approx(dq @ dissipation_matrix(p) @ dq, rel=1e-10,
                                                        abs=1e-12 * scale)


# ----------------------------------------------------------------------------- forward dynamics
@given(robot_parameters(), vectors, vectors, vectors)
def test_forward_dynamics_equals_linear_solve(p, q, dq, U):
    """Independent computation: numpy.linalg.solve(A, P U - B dq) with the matrices of (2.6)."""
    expected = np.linalg.solve(mass_matrix(q[2], p),
                               input_matrix(q[2], p) @ U - gyro_damping_matrix(q[2], dq[2], p) @ dq)
    got = forward_dynamics(q, dq, U, p)
    assert got.shape == (3,)
    scale = np.linalg.norm(np.linalg.inv(mass_matrix(q[2], p)), 2) * (
        np.abs(input_matrix(q[2], p) @ U).max() + np.abs(gyro_damping_matrix(q[2], dq[2], p) @ dq).max() + 1e-300)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-11 * scale)


def test_forward_dynamics_closed_forms(params):
    """Closed forms: at rest under U = 0, q'' = 0; with a centered mass (d = 0) A = diag(m, m, Is), so
    q'' = (P U - B q') / (m, m, Is) component-wise."""
    np.testing.assert_array_equal(forward_dynamics(np.zeros(3), np.zeros(3), np.zeros(3), params), 0.0)
    centered = dataclasses.replace(params, d=0.0)
    q, dq, U = np.array([1.0, 2.0, 0.3]), np.array([-1.0, 0.5, 2.0]), np.array([3.0, -1.0, 2.0])
    th = 0.3 + np.array([0.0, 2 * math.pi / 3, 4 * math.pi / 3])
    force = np.array([np.sin(th) @ U, -np.cos(th) @ U, -0.25 * U.sum()])
    m, m2, h = 23.735, 0.735, 9.0
    Bdq = np.array([h * dq[0] + m2 * dq[2] * dq[1], -m2 * dq[2] * dq[0] + h * dq[1], 2 * 0.25**2 * h * dq[2]])
    Is = centered.Is
    assert Is == pytest.approx(20 * 0.17**2 + 3 * (0.05**2 + 0.25**2) + 3 * 0.07**2 * 0.25**2 / 0.1**2)
    np.testing.assert_allclose(forward_dynamics(q, dq, U, centered), (force - Bdq) / [m, m, Is], rtol=1e-13)


def test_forward_dynamics_batches_and_broadcasts(params, rng):
    """(N, 3) inputs give row-by-row results; (3,) and (1, 3) partners broadcast; (2, N, 3) works."""
    n = 7
    q, dq, U = (rng.normal(scale=5.0, size=(n, 3)) for _ in range(3))
    rows = np.array([forward_dynamics(q[k], dq[k], U[k], params) for k in range(n)])
    batch = forward_dynamics(q, dq, U, params)
    assert batch.shape == (n, 3)
    np.testing.assert_allclose(batch, rows, rtol=1e-14, atol=1e-14)
    partial = forward_dynamics(q, dq[0], U[:1], params)
    assert partial.shape == (n, 3)
    np.testing.assert_allclose(partial, [forward_dynamics(q[k], dq[0], U[0], params) for k in range(n)],
                               rtol=1e-14, atol=1e-14)
    single_q = forward_dynamics(q[0], dq, U, params)
    assert single_q.shape == (n, 3)
    cube = forward_dynamics(q.reshape(1, n, 3).repeat(2, 0), dq, U, params)
    assert cube.shape == (2, n, 3)
    np.testing.assert_allclose(cube[1], batch, rtol=1e-14, atol=1e-14)


def test_matrix_functions_batch_shapes(params, rng):
    """Angles of any shape give matrices of shape q3.shape + (3, 3)."""
    q3 = rng.normal(size=(2, 4))
    for matrix in (mass_matrix(q3, params), gyro_damping_matrix(q3, 1.5, params),
                   input_matrix(q3, params), input_matrix_inverse(q3, params), wheel_rate_matrix(q3, params)):
        assert matrix.shape == (2, 4, 3, 3)
    np.testing.assert_allclose(mass_matrix(q3, params)[1, 2], mass_matrix(q3[1, 2], params), rtol=1e-15)
    np.testing.assert_allclose(gyro_damping_matrix(q3, 1.5, params)[0, 3],
                               gyro_damping_matrix(q3[0, 3], 1.5, params), rtol=1e-15)


@pytest.mark.parametrize("bad", ["q", "dq", "U"])
@pytest.mark.parametrize("shape", [(2,), (4,), (3, 2), ()])
def test_forward_dynamics_bad_shapes_name_the_argument(params, bad, shape):
    """A trailing axis other than 3 raises ValueError naming the argument in backticks."""
    args = {"q": np.zeros(3), "dq": np.zeros(3), "U": np.zeros(3)}
    args[bad] = np.zeros(shape)
    with pytest.raises(ValueError, match=rf"`{bad}` must have a trailing axis of length 3"):
        forward_dynamics(args["q"], args["dq"], args["U"], params)


def test_forward_dynamics_incompatible_batches_raise(params):
    """Batch shapes that do not broadcast raise ValueError naming `q`, `dq` and `U`."""
    with pytest.raises(ValueError, match=r"`q`, `dq` and `U` have incompatible batch shapes"):
        forward_dynamics(np.zeros((4, 3)), np.zeros((5, 3)), np.zeros(3), params)


@given(robot_parameters(), angles, vectors)
def test_kinetic_energy_is_half_dq_A_dq(p, q3, dq):
    """Closed form, written out: T = 1/2 (m (x'^2 + y'^2) + Is q3'^2) - s x' q3' + c y' q3', with
    c = m0 d cos(alpha + q3), s = m0 d sin(alpha + q3); non-negative."""
    T = kinetic_energy(q3, dq, p)
    c, s = p.m0d * math.cos(p.alpha + q3), p.m0d * math.sin(p.alpha + q3)
    expected = 0.5 * (p.m * (dq[0]**2 + dq[1]**2) + p.Is * dq[2]**2) - s * dq[0] * dq[2] + c * dq[1] * dq[2]
    assert T == pytest.approx(expected, rel=1e-9, abs=1e-12 * p.m * float(dq @ dq))
    assert T >= 0.0
    with pytest.raises(ValueError, match=r"`dq`"):
        kinetic_energy(q3, dq[:2], p)


# ----------------------------------------------------------------------------- power balance
@pytest.mark.parametrize("key, t_final", [("fig2-4", 5.0), ("fig5-7", 6.0)])
def test_power_balance_along_closed_loop(params, key, t_final):
    """Independent computation: T(t_final) - T(0) = int_0^T dq^T (P U - D dq) dt, the power balance
    that follows from (2.6) and dq^T (B - dA/dt / 2) dq = dq^T D dq. The right side is integrated
    by Simpson's rule over 20001 points of the dense output; the force P U is the controller's
    U0 + U1 + U2 recomputed on the grid."""
    setup = SETUPS[key]
    res = simulate(setup.controller, setup.q_initial, setup.dq_initial, t_final, n_points=20001, rtol=1e-12, atol=1e-12)
    energy = kinetic_energy(res.q[:, 2], res.dq, params)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", input_matrix(res.q[:, 2], params), res.U),
                               res.controls.force, rtol=1e-10, atol=1e-8)
    power_in = np.einsum("ni,ni->n", res.dq, res.controls.force)
    dissipated = np.einsum("ni,ij,nj->n", res.dq, dissipation_matrix(params), res.dq)
    balance = simpson(power_in - dissipated, x=res.t)
    scale = np.trapezoid(np.abs(power_in) + dissipated, res.t)
    assert energy[-1] - energy[0] == pytest.approx(balance, abs=1e-10 * scale)
    assert abs(energy[-1] - energy[0]) > 1e-3 * scale  # the balance is not trivially 0 = 0

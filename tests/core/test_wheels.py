"""The wheel-level model (2.2), (2.4), (2.5) of omnitrack.wheels against the world-frame model (2.6).

The two are written independently (body-frame velocities and motor torques on one side, the
matrices A, B, P on the other); driving both with the same voltages must give one trajectory.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from omnitrack import WheelLevelModel, forward_dynamics, mass_matrix, simulate
from section4 import SETUPS, TABLE2_CONTROLLERS, TABLE2_INITIAL

T_OPEN = 5.0
T_EVAL = np.linspace(0.0, T_OPEN, 101)


def voltages(t):
    """A few sinusoids, different on every wheel (volts)."""
    return np.array([3.0 * np.sin(1.3 * t), 2.0 * np.cos(0.7 * t) + 1.0, -1.5 * np.sin(2.1 * t + 0.3)])


def world_rates(state):
    """(2.2): x' = Vx cos psi - Vy sin psi, y' = Vx sin psi + Vy cos psi, psi' = Omega."""
    psi, vx, vy, om = state[2], state[3], state[4], state[5]
    return np.array([vx * np.cos(psi) - vy * np.sin(psi), vx * np.sin(psi) + vy * np.cos(psi), om])


@pytest.mark.parametrize("damping", [9.0, 0.0])
def test_world_model_matches_wheel_model_under_same_voltages(params, damping):
    """Independent computation: (2.6) with U = cu u / r integrated by scipy DOP853 through
    forward_dynamics, against WheelLevelModel.simulate; body velocities mapped to world rates by (2.2)."""
    p = params.with_damping(damping)
    wheels = WheelLevelModel(p)
    q0, dq0 = np.array([1.0, -2.0, 0.4]), np.array([0.5, -0.3, 1.2])

    def world(t, y):
        return np.r_[y[3:], forward_dynamics(y[:3], y[3:], p.cu * voltages(t) / p.r, p)]

    ref = solve_ivp(world, (0.0, T_OPEN), np.r_[q0, dq0], method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=T_EVAL)
    sol = wheels.simulate(voltages, q0, wheels.body_velocity(q0[2], dq0), T_OPEN, rtol=1e-12, atol=1e-12,
                          t_eval=T_EVAL)
    assert ref.success and sol.success
    np.testing.assert_allclose(sol.y[:3].T, ref.y[:3].T, rtol=0, atol=1e-8)
    rates = np.array([world_rates(sol.y[:, k]) for k in range(T_EVAL.size)])
    np.testing.assert_allclose(rates, ref.y[3:].T, rtol=0, atol=1e-8)
    assert np.abs(ref.y[:2, -1] - q0[:2]).max() > 0.1  # the robot did move


def test_cu_only_scales_the_voltages(params):
    """(2.5): M_j = cu u_j - cv phi_j'; doubling cu and halving u leaves the torques unchanged."""
    import dataclasses
    strong = WheelLevelModel(dataclasses.replace(params, cu=2.0))
    weak = WheelLevelModel(params)
    v = (0.3, -0.2, 1.1)
    u = np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(strong.torques(u / 2, v), weak.torques(u, v), rtol=1e-15)
    np.testing.assert_allclose(weak.torques(np.zeros(3), v), -params.cv * weak.wheel_rates(v), rtol=1e-15)


@pytest.mark.parametrize("key", ["fig2-4", "fig5-7"])
def test_wheel_model_under_controller_voltages_reproduces_simulate(params, reference, key):
    """Independent computation: the closed loop built from the wheel model, with the voltages
    u = r U / cu of ``controller(t, q, dq, params, reference)``, integrated by scipy DOP853,
    against :func:`omnitrack.simulate` (compiled DOP853 on (2.6)) for 1.5 s."""
    setup = SETUPS[key]
    wheels = WheelLevelModel(params)
    t_final = 1.5
    t_eval = np.linspace(0.0, t_final, 31)

    def closed_loop(t, state):
        U = setup.controller(t, state[:3], world_rates(state), params, reference)
        return wheels.derivative(t, state, params.r * U / params.cu)

    y0 = np.r_[setup.q_initial, wheels.body_velocity(setup.q_initial[2], setup.dq_initial)]
    sol = solve_ivp(closed_loop, (0.0, t_final), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t_eval)
    res = simulate(setup.controller, setup.q_initial, setup.dq_initial, t_final, t_eval=t_eval, rtol=1e-12, atol=1e-12)
    assert sol.success
    np.testing.assert_allclose(sol.y[:3].T, res.q, rtol=0, atol=1e-8)
    rates = np.array([world_rates(sol.y[:, k]) for k in range(t_eval.size)])
    np.testing.assert_allclose(rates, res.dq, rtol=0, atol=1e-8)


def test_body_mass_matrix_is_A_in_body_coordinates(params, rng):
    """Independent computation: A(q3) = T^T M T with T the map (2.3) from world rates to body velocities."""
    wheels = WheelLevelModel(params)
    for q3 in rng.uniform(-10, 10, size=5):
        T = np.array([[math.cos(q3), math.sin(q3), 0.0], [-math.sin(q3), math.cos(q3), 0.0], [0, 0, 1.0]])
        np.testing.assert_allclose(T.T @ wheels.body_mass_matrix() @ T, mass_matrix(q3, params),
                                   rtol=1e-13, atol=1e-14)
        dq = rng.normal(size=3)
        np.testing.assert_allclose(wheels.body_velocity(q3, dq), T @ dq, rtol=1e-14, atol=1e-15)


def test_energy_is_conserved_without_damping_and_input(params):
    """Closed form: with cv = 0 and u = 0 the wheel model is conservative, so the kinetic energy
    1/2 V^T M V stays at its initial value (the Coriolis terms of (2.4) do no work)."""
    wheels = WheelLevelModel(params.with_damping(0.0))
    v0 = np.array([1.0, -0.5, 3.0])
    sol = wheels.simulate(lambda t: np.zeros(3), (0.0, 0.0, 0.2), v0, 4.0, t_eval=np.linspace(0, 4, 41))
    M = wheels.body_mass_matrix()
    energy = 0.5 * np.einsum("in,ij,jn->n", sol.y[3:], M, sol.y[3:])
    np.testing.assert_allclose(energy, 0.5 * v0 @ M @ v0, rtol=1e-9)


def test_simulate_validates_inputs(params):
    """Bad horizons and initial data raise errors naming the argument in backticks."""
    wheels = WheelLevelModel(params)
    zero = lambda t: np.zeros(3)  # noqa: E731
    with pytest.raises(ValueError, match=r"`t_final` must be positive"):
        wheels.simulate(zero, (0, 0, 0), (0, 0, 0), 0.0)
    with pytest.raises(ValueError, match=r"`pose0` must have exactly three components"):
        wheels.simulate(zero, (0, 0), (0, 0, 0), 1.0)
    with pytest.raises(ValueError, match=r"`body_velocity0` must be finite"):
        wheels.simulate(zero, (0, 0, 0), (0, math.nan, 0), 1.0)

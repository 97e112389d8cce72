"""The baselines of ``omnitrack.book.studies.laws``: each law against an independent statement of what it
does on the model (the built-in computed torque, and the closed-form error equation of PD+ and
Slotine-Li checked along a simulated run)."""
from __future__ import annotations

import numpy as np
import pytest

from omnitrack import ComputedTorqueController, RobotParameters, simulate
from omnitrack.book.studies import laws
from omnitrack.model import gyro_damping_matrix, mass_matrix

P = RobotParameters.paper()
Q0, DQ0 = (101.0, -98.0, -2.21), (25.0, -15.0, 20.0)
NEAR = (1.0, -0.5, 0.3), (0.5, 0.2, -0.4)  # a moderate error from the ellipse (4.2)


def test_computed_torque_law_is_the_builtin_computed_torque():
    kp, kd = (4.0, 4.0, 4.0), (4.0, 4.0, 4.0)
    law = simulate(laws.computed_torque(kp, kd, P), Q0, DQ0, 20.0, n_points=2)
    builtin = simulate(ComputedTorqueController(kp, kd), Q0, DQ0, 20.0, n_points=2)
    assert law.isi == pytest.approx(builtin.isi, rel=1e-9)
    np.testing.assert_allclose(law.q_final, builtin.q_final, rtol=1e-9, atol=1e-9)


def residual(run, A_times_rate, rest):
    """max over the grid's interior of |A x' + rest|, x' by central differences, relative to the
    largest |rest| of the run (the terms decay by orders of magnitude, down to the solver's error)."""
    t = run.t
    dt = t[1] - t[0]
    sums = [np.linalg.norm(A_times_rate(k, dt) + rest(k)) for k in range(1, t.size - 1)]
    scale = max(np.linalg.norm(rest(k)) for k in range(1, t.size - 1))
    return max(sums) / scale


@pytest.mark.parametrize("start", [NEAR, (Q0, DQ0)], ids=["near", "table1"])
def test_pd_plus_obeys_its_error_equation(start):
    """On the model, A e'' + (B(q3, q3') + Kd) e' + Kp e = 0."""
    kp, kd = np.array([200.0, 200.0, 20.0]), np.array([150.0, 150.0, 10.0])
    run = simulate(laws.pd_plus(kp, kd, P), *start, 5.0, n_points=5001)
    q, dq, e, de = run.q, run.dq, run.e, run.de

    def a_times_rate(k, dt):
        return mass_matrix(q[k, 2], P) @ ((de[k + 1] - de[k - 1]) / (2 * dt))

    def rest(k):
        return (gyro_damping_matrix(q[k, 2], dq[k, 2], P) + np.diag(kd)) @ de[k] + kp * e[k]

    assert residual(run, a_times_rate, rest) < 1e-4


@pytest.mark.parametrize("start", [NEAR, (Q0, DQ0)], ids=["near", "table1"])
def test_slotine_li_obeys_its_sliding_equation(start):
    """On the model, A s' + (B(q3, q3') + K) s = 0 with s = e' + Lambda e."""
    lam, gain = np.array([1.0, 1.0, 2.0]), np.array([100.0, 100.0, 10.0])
    run = simulate(laws.slotine_li(lam, gain, P), *start, 5.0, n_points=5001)
    q, dq = run.q, run.dq
    s = run.de + lam * run.e

    def a_times_rate(k, dt):
        return mass_matrix(q[k, 2], P) @ ((s[k + 1] - s[k - 1]) / (2 * dt))

    def rest(k):
        return (gyro_damping_matrix(q[k, 2], dq[k, 2], P) + np.diag(gain)) @ s[k]

    assert residual(run, a_times_rate, rest) < 1e-4


def test_sliding_mode_inside_its_layer_is_slotine_li_with_gains_over_the_layer():
    lam, gain, phi = (1.0, 1.0, 2.0), np.array([100.0, 100.0, 10.0]), 1e6  # a layer no run leaves
    wide = simulate(laws.sliding_mode(lam, gain, phi, P), *NEAR, 5.0, n_points=2)
    linear = simulate(laws.slotine_li(lam, gain / phi, P), *NEAR, 5.0, n_points=2)
    assert wide.isi == pytest.approx(linear.isi, rel=1e-12)
    narrow = simulate(laws.sliding_mode(lam, gain, 0.01, P), *NEAR, 5.0, n_points=2)
    assert narrow.isi != pytest.approx(wide.isi, rel=1e-3)


def test_the_laws_refuse_bad_gains_and_robots():
    with pytest.raises(ValueError, match="kp"):
        laws.computed_torque((1.0, -1.0, 1.0), (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="phi"):
        laws.sliding_mode((1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 0.0)
    with pytest.raises(TypeError, match="params"):
        laws.pd_plus((1.0, 1.0, 1.0), (1.0, 1.0, 1.0), params="paper")
    assert laws.slotine_li((1, 1, 1), (1, 1, 1)).name == "slotine_li"
    with pytest.raises(ValueError, match="omega"):
        laws.family("pd_plus", -1.0)


def test_family_computed_torque_follows_the_critically_damped_closed_form():
    """On the model, e_j(t) = (e_j(0) + (e_j'(0) + omega e_j(0)) t) exp(-omega t) on every axis."""
    omega = 1.7
    run = simulate(laws.family("computed_torque", omega, P), *NEAR, 4.0, n_points=41)
    e0, de0 = run.e[0], run.de[0]
    t = run.t[:, None]
    closed = (e0 + (de0 + omega * e0) * t) * np.exp(-omega * t)
    np.testing.assert_allclose(run.e, closed, rtol=0, atol=1e-8)


def test_one_compiled_function_serves_every_gain_and_robot():
    light = RobotParameters.paper().with_damping(3.0)
    simulate(laws.family("slotine_li", 1.5, P), *NEAR, 1.0, n_points=2)
    compiled = len(laws._passivity.signatures)
    for omega, params in ((0.5, P), (2.0, P), (1.0, light)):
        simulate(laws.family("slotine_li", omega, params), *NEAR, 1.0, n_points=2)
        simulate(laws.family("sliding_mode", omega, params), *NEAR, 1.0, n_points=2)
    assert len(laws._passivity.signatures) == compiled  # new gains and robots compiled nothing

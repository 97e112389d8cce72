"""The plant as python-control sees it: ``omnitrack.rhs`` and ``omnitrack.to_iosystem``.

python-control is an optional dependency of the core; these tests skip without it.
"""
import math

import numpy as np
import pytest

from omnitrack import (BoundedController, HarmonicReference, RobotParameters, forward_dynamics, rhs, simulate,
                       to_iosystem)

ct = pytest.importorskip("control")


def test_rhs_is_forward_dynamics_as_a_first_order_system(params, rng):
    x, u = rng.normal(size=6), rng.normal(size=3)
    np.testing.assert_array_equal(rhs(0.3, x, u, params), np.r_[x[3:], forward_dynamics(x[:3], x[3:], u, params)])
    with pytest.raises(ValueError, match=r"`x` must have shape \(6,\)"):
        rhs(0.0, np.zeros(3), np.zeros(3), params)
    with pytest.raises(TypeError, match="`params` must be a RobotParameters"):
        rhs(0.0, np.zeros(6), np.zeros(3), {"h": 9.0})
    with pytest.raises(TypeError, match="`params` must be a RobotParameters"):
        to_iosystem("paper")


def test_closed_loop_built_with_interconnect_agrees_with_simulate(params):
    """The bounded controller as a static python-control system, wired to the plant with
    ct.interconnect and integrated by input_output_response, against omnitrack.simulate."""
    reference = HarmonicReference.paper()
    ctrl = BoundedController((32.0, 32.0, 1.5))
    law = ct.nlsys(None, lambda t, x, u, _: ctrl(t, u[:3], u[3:], params, reference),
                   inputs=["q1", "q2", "q3", "dq1", "dq2", "dq3"], outputs=["U1", "U2", "U3"], name="law")
    loop = ct.interconnect([to_iosystem(params), law], inplist=[], outlist=["robot.q1", "robot.q2", "robot.q3"])
    q0, dq0 = np.array([101.0, -98.0, -2.21]), np.array([25.0, -15.0, 20.0])
    t = np.linspace(0.0, 3.0, 31)
    response = ct.input_output_response(loop, t, 0, X0=np.r_[q0, dq0], solve_ivp_method="DOP853",
                                        solve_ivp_kwargs=dict(rtol=1e-11, atol=1e-11))
    ours = simulate(ctrl, q0, dq0, 3.0, t_eval=t, params=params)
    np.testing.assert_allclose(response.outputs.T, ours.q, rtol=0, atol=1e-6)


def test_linearization_at_rest_has_the_eigenvalues_derived_by_hand(params):
    """At rest (q' = 0, U = 0) the gyroscopic terms vanish and B = D = diag(h, h, 2 a^2 h). The
    linearization is x' = [[0, I], [0, -A^-1 D]] x: eigenvalues 0 (three times) and -sigma for
    D v = sigma A v. With A = [[m, 0, -s], [0, m, c], [-s, c, Is]]: v = (c, s, 0) gives
    sigma = h/m; on (-s a, c a, b) the problem reduces to
    (m Is - (m0 d)^2) sigma^2 - (h Is + k m) sigma + h k = 0 with k = 2 a^2 h."""
    lin = ct.linearize(to_iosystem(params), np.zeros(6), np.zeros(3))
    eig = np.sort(np.linalg.eigvals(lin.A).real)
    m, Is, m0d, h = params.m, params.Is, params.m0d, params.h
    k = 2 * params.a**2 * h
    a2, a1, a0 = m * Is - m0d**2, -(h * Is + k * m), h * k
    roots = [(-a1 + sign * math.sqrt(a1 * a1 - 4 * a2 * a0)) / (2 * a2) for sign in (1, -1)]
    expected = np.sort([0.0, 0.0, 0.0, -h / m, -roots[0], -roots[1]])
    np.testing.assert_allclose(eig, expected, rtol=1e-6, atol=1e-6)
    assert np.allclose(lin.B[:3], 0.0)

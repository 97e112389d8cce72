"""The four controllers: feedforward (3.2), stabilizing terms (3.2), (3.17), (4.7), (4.10), and the
validation of their gains."""
import math
import re

import numpy as np
import pytest
from hypothesis import given, strategies as st

from omnitrack import (CONTROLLERS, BoundedController, CallableReference, CylindricalController,
                       PDPlusController, UnboundedController, gyro_damping_matrix, input_matrix,
                       input_matrix_inverse, make_controller, mass_matrix)

GAMMA = (25.0, 25.0, 20.0)
MU = (35.0, 35.0, 20.0)
ALL = [UnboundedController(GAMMA, MU), BoundedController((32.0, 32.0, 1.5)), PDPlusController((1.0, 1.0, 0.4)),
       CylindricalController((32.0, 32.0, 1.5)), CylindricalController((32.0, 32.0, 1.5), third="sin_half"),
       CylindricalController((32.0, 32.0, 1.5), third="two_sin_half")]
IDS = ["unbounded", "bounded", "pdplus", "cyl-sin", "cyl-sin_half", "cyl-two_sin_half"]

times = st.floats(0.0, 200.0, allow_nan=False)
errors = st.tuples(*[st.floats(-50.0, 50.0, allow_nan=False)] * 3).map(np.array)
gains = st.tuples(*[st.floats(0.01, 100.0)] * 3)


def feedforward_by_matrices(t, q3, params, reference):
    """Independent computation of (3.2): U0 = A(q3) q0''(t) + B(q3, q0_3'(t)) q0'(t) from omnitrack.model."""
    _, dq0, ddq0 = reference.evaluate(t)
    return mass_matrix(q3, params) @ ddq0 + gyro_damping_matrix(q3, dq0[2], params) @ dq0


@pytest.mark.parametrize("controller", ALL, ids=IDS)
@given(t=times, dq3_offset=st.floats(-5, 5))
def test_zero_error_gives_feedforward_only(params, reference, controller, t, dq3_offset):
    """At zero error U1 = U2 = 0 and U = P^-1 U0 with U0 of (3.2) (independent computation).

    The feedforward uses the actual angle q3 = q0_3(t) and the reference rate q0_3'(t)."""
    q0, dq0, _ = reference.evaluate(t)
    parts = controller.parts(t, q0, dq0, params, reference)
    np.testing.assert_array_equal(parts.U1, 0.0)
    np.testing.assert_array_equal(parts.U2, 0.0)
    U0 = feedforward_by_matrices(t, q0[2], params, reference)
    np.testing.assert_allclose(parts.U0, U0, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(controller(t, q0, dq0, params, reference),
                               input_matrix_inverse(q0[2], params) @ U0, rtol=1e-12, atol=1e-10)
    # a wrong angular rate changes the stabilizing terms, not the feedforward (reference rate)
    moved = controller.parts(t, q0, dq0 + np.array([0.0, 0.0, dq3_offset]), params, reference)
    np.testing.assert_allclose(moved.U0, U0, rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("controller", ALL, ids=IDS)
@given(t=times, e=errors, de=errors)
def test_stabilizing_terms_exact_formulas(params, reference, controller, t, e, de):
    """Reference: the tables of (3.2), (3.17), (4.7), (4.10) (closed forms):

    unbounded U1 = -mu e', U2 = -gamma e; bounded U1 = 0, U2 = -gamma arctan e; pdplus U1 = 0,
    U2 = -gamma e; cylindrical U1 = 0, U2 = -gamma (arctan e1, arctan e2, f(e3)) with
    f = sin e3, sin(e3/2) or 2 sin(e3/2). The feedforward is taken at the actual angle q3, and
    U = P^-1 (U0 + U1 + U2)."""
    q0, dq0, _ = reference.evaluate(t)
    q, dq = q0 + e, dq0 + de
    e, de = q - q0, dq - dq0  # the errors as represented after rounding (q3 reaches ~2000 rad)
    parts = controller.parts(t, q, dq, params, reference)
    g = np.array(controller.gamma)
    if isinstance(controller, UnboundedController):
        U1, U2 = -np.array(controller.mu) * de, -g * e
    elif isinstance(controller, BoundedController):
        U1, U2 = np.zeros(3), -g * np.arctan(e)
    elif isinstance(controller, PDPlusController):
        U1, U2 = np.zeros(3), -g * e
    else:
        third = {"sin": math.sin(e[2]), "sin_half": math.sin(e[2] / 2),
                 "two_sin_half": 2 * math.sin(e[2] / 2)}[controller.third]
        U1, U2 = np.zeros(3), -g * np.array([math.atan(e[0]), math.atan(e[1]), third])
    np.testing.assert_allclose(parts.U1, U1, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(parts.U2, U2, rtol=1e-13, atol=1e-12)
    U0 = feedforward_by_matrices(t, q[2], params, reference)
    np.testing.assert_allclose(parts.U0, U0, rtol=1e-12, atol=1e-10)
    U = np.linalg.solve(input_matrix(q[2], params), U0 + U1 + U2)
    np.testing.assert_allclose(parts.U, U, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(parts.U_feedforward + parts.U_stabilizing, parts.U, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(parts.force, U0 + U1 + U2, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(parts.stabilizing, U1 + U2, rtol=1e-13, atol=1e-12)


@given(gamma=gains, e=st.tuples(*[st.floats(-1e12, 1e12, allow_nan=False)] * 3).map(np.array), t=times)
def test_bounded_controller_terms_are_bounded(params, reference, gamma, e, t):
    """Closed form: |U2_j| = gamma_j |arctan e_j| < gamma_j pi / 2 for any error (3.17)."""
    q0, dq0, _ = reference.evaluate(t)
    parts = BoundedController(gamma).parts(t, q0 + e, dq0, params, reference)
    assert np.all(np.abs(parts.U2) < np.array(gamma) * math.pi / 2)
    np.testing.assert_array_equal(parts.U1, 0.0)


def test_cylindrical_third_component_readings(params, reference):
    """Reference: the three readings of (4.10)'s garbled third component, at e3 = pi:
    -gamma3 sin(pi) = 0, -gamma3 sin(pi/2) = -gamma3, -2 gamma3 sin(pi/2) = -2 gamma3; 2 pi periodicity
    of 'sin'."""
    q0, dq0, _ = reference.evaluate(0.0)
    values = {}
    for third in ("sin", "sin_half", "two_sin_half"):
        ctrl = CylindricalController((32.0, 32.0, 1.5), third=third)
        values[third] = ctrl.parts(0.0, q0 + [0.0, 0.0, math.pi], dq0, params, reference).U2[2]
    assert values["sin"] == pytest.approx(0.0, abs=1e-14)
    assert values["sin_half"] == pytest.approx(-1.5, rel=1e-15)
    assert values["two_sin_half"] == pytest.approx(-3.0, rel=1e-15)
    sin = CylindricalController((32.0, 32.0, 1.5), third="sin")
    assert sin.third == "sin"
    a = sin.parts(0.0, q0 + [0, 0, 0.4], dq0, params, reference).U2
    b = sin.parts(0.0, q0 + [0, 0, 0.4 + 2 * math.pi], dq0, params, reference).U2
    np.testing.assert_allclose(a, b, atol=1e-13)


@pytest.mark.parametrize("third", ["cos", "", "SIN", None, 1])
def test_cylindrical_bad_third_raises(third):
    """An unknown reading raises ValueError naming `third` and listing the readings."""
    with pytest.raises(ValueError, match=r"`third` must be one of \['sin', 'sin_half', 'two_sin_half'\]"):
        CylindricalController((1.0, 1.0, 1.0), third=third)


def test_batch_evaluation_matches_pointwise(params, reference, rng):
    """t of shape (n,) with states (n, 3) gives the pointwise values row by row."""
    ctrl = UnboundedController(GAMMA, MU)
    t = np.linspace(0.0, 3.0, 6)
    q0, dq0, _ = reference.evaluate(t)
    q, dq = q0 + rng.normal(size=(6, 3)), dq0 + rng.normal(size=(6, 3))
    batch = ctrl.parts(t, q, dq, params, reference)
    assert batch.U.shape == batch.U0.shape == batch.P_inverse.shape[:-1] == (6, 3)
    for k in range(6):
        np.testing.assert_allclose(batch.U[k], ctrl(t[k], q[k], dq[k], params, reference), rtol=1e-14)
    # one time, several states
    many = ctrl.parts(1.0, q, dq, params, reference)
    assert many.U.shape == (6, 3)
    np.testing.assert_allclose(many.U[2], ctrl(1.0, q[2], dq[2], params, reference), rtol=1e-14)


def test_callable_reference_gives_same_control(params, reference):
    """A CallableReference wrapping the ellipse gives the same inputs as the HarmonicReference."""
    ctrl = BoundedController((32.0, 32.0, 1.5))
    wrapped = CallableReference(reference.evaluate)
    q, dq = np.array([10.0, -3.0, 1.0]), np.array([2.0, 3.0, -1.0])
    np.testing.assert_array_equal(ctrl(2.5, q, dq, params, wrapped), ctrl(2.5, q, dq, params, reference))


# ----------------------------------------------------------------------------- make_controller
def test_make_controller_builds_each():
    """make_controller returns the class of CONTROLLERS for each name."""
    assert set(CONTROLLERS) == {"unbounded", "bounded", "pdplus", "cylindrical", "computed_torque"}
    assert make_controller("unbounded", GAMMA, MU) == UnboundedController(GAMMA, MU)
    assert make_controller("bounded", GAMMA) == BoundedController(GAMMA)
    assert make_controller("pdplus", GAMMA) == PDPlusController(GAMMA)
    assert make_controller("cylindrical", GAMMA, third="sin_half") == CylindricalController(GAMMA, "sin_half")
    for name, cls in CONTROLLERS.items():
        assert cls.name == name


@pytest.mark.parametrize("name", ["PD+", "Unbounded", "", "arctan"])
def test_make_controller_unknown_name(name):
    """An unknown name raises ValueError quoting it and listing the known ones."""
    with pytest.raises(ValueError, match=re.escape(f"unknown controller {name!r}; expected one of unbounded, "
                                                   "bounded, pdplus, cylindrical, computed_torque.")):
        make_controller(name, GAMMA)


def test_make_controller_mu_rules():
    """`mu` is required by the unbounded controller and refused by the others."""
    with pytest.raises(ValueError, match=r"`unbounded` controller needs velocity gains `mu`"):
        make_controller("unbounded", GAMMA)
    for name in ("bounded", "pdplus", "cylindrical"):
        with pytest.raises(ValueError, match=rf"the `{name}` controller has no velocity gains; `mu`"):
            make_controller(name, GAMMA, mu=MU)
    with pytest.raises(ValueError, match=r"`third`"):
        make_controller("cylindrical", GAMMA, third="tan")


# ----------------------------------------------------------------------------- gains validation
BAD_GAMMAS = [((0.0, 1.0, 1.0), ValueError, "must be positive"), ((1.0, -1.0, 1.0), ValueError, "must be positive"),
              ((1.0, 1.0), ValueError, "must have exactly three components"),
              ((1.0, 1.0, 1.0, 1.0), ValueError, "must have exactly three components"),
              ((1.0, math.nan, 1.0), ValueError, "must be finite"), ((math.inf, 1.0, 1.0), ValueError, "must be finite"),
              (("a", 1.0, 1.0), TypeError, "must be three real numbers"), (3.0, ValueError, "must have exactly three components")]


@pytest.mark.parametrize("make", [BoundedController, PDPlusController, CylindricalController,
                                  lambda gamma: UnboundedController(gamma, MU)],
                         ids=["bounded", "pdplus", "cylindrical", "unbounded"])
@pytest.mark.parametrize("gamma, error, match", BAD_GAMMAS)
def test_bad_gamma_raises(make, gamma, error, match):
    """gamma must be three finite positive numbers (ValueError naming `gamma`), for every controller."""
    with pytest.raises(error, match=rf"`gamma` {match}"):
        make(gamma)


@pytest.mark.parametrize("mu, error, match", [((-1.0, 1.0, 1.0), ValueError, "must be non-negative"),
                                              ((1.0, 1.0), ValueError, "must have exactly three components"),
                                              ((1.0, 1.0, math.nan), ValueError, "must be finite"),
                                              ((None, 1.0, 1.0), ValueError, "must be finite")])
def test_bad_mu_raises(mu, error, match):
    """mu must be three finite non-negative numbers (ValueError naming `mu`); mu = 0 is allowed."""
    with pytest.raises(error, match=rf"`mu` {match}"):
        UnboundedController(GAMMA, mu)
    assert UnboundedController(GAMMA, (0.0, 0.0, 0.0)).mu == (0.0, 0.0, 0.0)


def test_describe_and_frozen():
    """describe() records name, equation and gains; controllers are frozen dataclasses."""
    import dataclasses
    d = UnboundedController(GAMMA, MU).describe()
    assert d == {"controller": "unbounded", "equation": "(3.1)-(3.2)", "gamma": list(GAMMA), "mu": list(MU)}
    with pytest.raises(dataclasses.FrozenInstanceError):
        BoundedController(GAMMA).gamma = (1.0, 1.0, 1.0)


def test_cylindrical_default_is_the_ledgers_reading():
    """The default reading of (4.10)'s angle term is the one the reproduction ledger supports."""
    assert CylindricalController((32.0, 32.0, 1.5)).third == "sin_half"
    assert make_controller("cylindrical", (32.0, 32.0, 1.5)).third == "sin_half"


# ----------------------------------------------------------------------------- computed torque
def _linear_error(t, e0, de0, kp, kd):
    """Closed-form solution of e'' + kd e' + kp e = 0 (under-, critically or over-damped)."""
    disc = kd * kd - 4.0 * kp
    if abs(disc) < 1e-12:
        lam = -kd / 2.0
        return (e0 + (de0 - lam * e0) * t) * np.exp(lam * t)
    if disc < 0:
        sigma, omega = -kd / 2.0, math.sqrt(-disc) / 2.0
        return np.exp(sigma * t) * (e0 * np.cos(omega * t) + (de0 - sigma * e0) / omega * np.sin(omega * t))
    l1, l2 = (-kd + math.sqrt(disc)) / 2.0, (-kd - math.sqrt(disc)) / 2.0
    c1 = (de0 - l2 * e0) / (l1 - l2)
    return c1 * np.exp(l1 * t) + (e0 - c1) * np.exp(l2 * t)


def test_computed_torque_error_obeys_the_linear_error_equation(params, reference):
    """Computed torque on the plant it models: each error component solves e'' + Kd e' + Kp e = 0.
    One run covers the three cases: under-damped (x), critically damped (y), over-damped (angle)."""
    from omnitrack import ComputedTorqueController, simulate
    kp, kd = (4.0, 4.0, 1.0), (1.0, 4.0, 5.0)
    q_ref, dq_ref, _ = reference.evaluate(0.0)
    e0, de0 = np.array([3.0, -2.0, 0.5]), np.array([-1.0, 4.0, 2.0])
    res = simulate(ComputedTorqueController(kp, kd), q_ref + e0, dq_ref + de0, 8.0, n_points=161,
                   rtol=1e-12, atol=1e-12)
    for j in range(3):
        expected = _linear_error(res.t, e0[j], de0[j], kp[j], kd[j])
        np.testing.assert_allclose(res.e[:, j], expected, rtol=0, atol=1e-8)


def test_computed_torque_force_from_the_model_matrices(params, reference, rng):
    """Independent computation: P U = A(q3)(q0'' - Kd e' - Kp e) + B(q3, q3') q' from omnitrack.model."""
    from omnitrack import ComputedTorqueController, gyro_damping_matrix
    ctrl = ComputedTorqueController(kp=(2.0, 3.0, 5.0), kd=(1.0, 0.5, 2.0))
    t = 1.3
    q0, dq0, ddq0 = reference.evaluate(t)
    q, dq = q0 + rng.normal(size=3), dq0 + rng.normal(size=3)
    e, de = q - q0, dq - dq0
    expected = (mass_matrix(q[2], params) @ (ddq0 - np.array(ctrl.kd) * de - np.array(ctrl.kp) * e)
                + gyro_damping_matrix(q[2], dq[2], params) @ dq)
    parts = ctrl.parts(t, q, dq, params, reference)
    np.testing.assert_allclose(parts.force, expected, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(parts.U0, feedforward_by_matrices(t, q[2], params, reference), rtol=1e-12, atol=1e-9)


def test_computed_torque_inputs_checked_and_made_by_name():
    from omnitrack import ComputedTorqueController, make_controller
    assert make_controller("computed_torque", (1, 2, 3), (4, 5, 6)) == ComputedTorqueController((1, 2, 3), (4, 5, 6))
    with pytest.raises(ValueError, match="`kp` must be positive"):
        ComputedTorqueController((1.0, -1.0, 1.0), (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="`kd` must be non-negative"):
        ComputedTorqueController((1.0, 1.0, 1.0), (1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match="needs velocity gains `mu`"):
        make_controller("computed_torque", (1, 1, 1))

"""The reproduction ledger (omnitrack.book.ledger): the readings of Table 2's initial data, the
ledger-only model against the package's, and the variants and conventions of the ledger."""
import math

import numpy as np
import pytest

from omnitrack import (BoundedController, CylindricalController, PDPlusController, UnboundedController,
                       forward_dynamics, input_matrix_inverse, simulate)
from omnitrack.book import ledger, paper, tables

SHORT = 10.0  # s: horizon of the quick comparisons


# ----------------------------------------------------------------------------- readings
def test_initial_state_readings(reference):
    """Deviation reading: q(0) = q0(0) + e(0); the mixed readings take one half from each."""
    q_ref, dq_ref, _ = reference.evaluate(0.0)
    e0, de0 = (np.array(paper.TABLE2_INITIAL_DATA[k]) for k in ("e0", "de0"))
    q, dq = ledger.table2_initial_state("deviation")
    np.testing.assert_allclose(q, q_ref + e0)
    np.testing.assert_allclose(dq, dq_ref + de0)
    q, dq = ledger.table2_initial_state("absolute")
    np.testing.assert_array_equal(q, e0)
    np.testing.assert_array_equal(dq, de0)
    q, dq = ledger.table2_initial_state("absolute_velocity")
    np.testing.assert_allclose(q, q_ref + e0)
    np.testing.assert_array_equal(dq, de0)


# ----------------------------------------------------------------------------- ledger-only model
CONTROLLERS = [UnboundedController((25.0, 25.0, 20.0), (35.0, 35.0, 20.0)), BoundedController((32.0, 32.0, 1.5)),
               PDPlusController((1.0, 1.0, 0.4)), CylindricalController((32.0, 32.0, 1.5), third="sin"),
               CylindricalController((32.0, 32.0, 1.5), third="sin_half"),
               CylindricalController((32.0, 32.0, 1.5), third="two_sin_half")]


@pytest.mark.parametrize("controller", CONTROLLERS, ids=lambda c: f"{c.name}")
def test_ledger_model_agrees_with_the_package(controller):
    """Independent right-hand side vs the compiled kernels: same ISI and RMSE to 1e-7."""
    q0, dq0 = (101.0, -98.0, -2.21), (25.0, -15.0, 20.0)
    ours = simulate(controller, q0, dq0, SHORT, n_points=2)
    independent = ledger.ledger_simulate(controller, q0, dq0, SHORT, rtol=1e-10, atol=1e-10, t_eval=[SHORT])
    assert independent.isi == pytest.approx(ours.isi, rel=1e-7)
    assert independent.rmse_e == pytest.approx(ours.rmse_e, rel=1e-7)
    assert independent.rmse_de == pytest.approx(ours.rmse_de, rel=1e-7)
    np.testing.assert_allclose(independent.y[-1, :6], np.r_[ours.q_final, ours.dq_final], rtol=1e-6, atol=1e-6)


def test_ledger_accelerations_match_forward_dynamics(params, reference, rng):
    """The ledger RHS's accelerations equal omnitrack.model.forward_dynamics under the
    controller's own inputs, and its ||U||^2 the norm of those inputs, at random states."""
    ctrl = BoundedController((32.0, 32.0, 1.5))
    rhs, _ = ledger.ledger_rhs(ctrl, params, reference, "actual", None, None)
    for _ in range(20):
        t = float(rng.uniform(0, 100))
        q, dq = rng.normal(0, 20, 3), rng.normal(0, 10, 3)
        d = rhs(t, list(np.r_[q, dq, np.zeros(4)]))
        U = ctrl(t, q, dq, params, reference)
        np.testing.assert_allclose(d[3:6], forward_dynamics(q, dq, U, params), rtol=1e-10, atol=1e-9)
        assert d[6] == pytest.approx(float(U @ U), rel=1e-10)
        force = np.linalg.solve(input_matrix_inverse(q[2], params), U)
        assert d[9] == pytest.approx(float(force @ force), rel=1e-9)


def test_reference_angle_feedforward_agrees_on_the_reference_angle(params, reference):
    """The two feedforwards coincide when q3 = q0_3(t) (and when e3 is a multiple of 2 pi)."""
    ctrl = PDPlusController((1.0, 1.0, 0.4))
    actual, _ = ledger.ledger_rhs(ctrl, params, reference, "actual", None, None)
    ref_angle, _ = ledger.ledger_rhs(ctrl, params, reference, "reference", None, None)
    t = 1.3
    q0, dq0, _ = reference.evaluate(t)
    for shift in (0.0, 2 * math.pi):
        y = list(np.r_[q0 + [1.0, -2.0, shift], dq0 + 0.5, np.zeros(4)])
        a, b = actual(t, y), ref_angle(t, y)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-10)
    y = list(np.r_[q0 + [0.0, 0.0, 0.5], dq0, np.zeros(4)])
    assert not np.allclose(actual(t, y)[3:6], ref_angle(t, y)[3:6])


def test_fixed_step_rk4_converges_at_fourth_order():
    s = paper.SETUPS["fig5-7"]
    exact = simulate(s.controller, s.q_initial, s.dq_initial, 2.0, n_points=2).q_final
    err = [np.abs(ledger.fixed_step_simulate(s.controller, s.q_initial, s.dq_initial, 2.0, dt).y[-1, :3] - exact).max()
           for dt in (0.02, 0.01)]
    assert 10 < err[0] / err[1] < 25


def test_ode45_like_output_is_refined():
    s = paper.SETUPS["fig5-7"]
    run = ledger.ledger_simulate(s.controller, s.q_initial, s.dq_initial, 5.0, method="RK45", rtol=1e-3, atol=1e-6,
                                 refine=4)
    steps = (run.t.size - 1) // 4
    assert run.t.size == 4 * steps + 1
    assert run.t[-1] == 5.0
    assert np.all(np.diff(run.t) > 0)


@pytest.mark.parametrize("kwargs, word", [({"feedforward": "desired"}, "`feedforward`"),
                                          ({"third": "cos"}, "`third`"), ({"Is": 0.01}, "`Is`")])
def test_ledger_rejects_bad_variants(kwargs, word):
    ctrl = CylindricalController((32.0, 32.0, 1.5), third="sin")
    with pytest.raises(ValueError, match=word):
        ledger.ledger_simulate(ctrl, (0, 0, 0), (0, 0, 0), 1.0, **kwargs)


def test_ledger_third_only_for_cylindrical():
    with pytest.raises(ValueError, match="`third`"):
        ledger.ledger_simulate(BoundedController((1.0, 1.0, 1.0)), (0, 0, 0), (0, 0, 0), 1.0, third="sin")


def test_fixed_step_rejects_unknown_method():
    with pytest.raises(ValueError, match="`method`"):
        ledger.fixed_step_simulate(BoundedController((1.0, 1.0, 1.0)), (0, 0, 0), (0, 0, 0), 1.0, 0.1, method="RK2")


# ----------------------------------------------------------------------------- variants and conventions
def test_damping_candidates_only_minus_two_gives_h9():
    frame = ledger.damping_candidates(exponents=(-2,))
    assert frame.loc[0, "h"] == pytest.approx(9.0, rel=1e-12)
    assert frame.loc[0, "bounded"] == pytest.approx(tables.table1().loc[0, "ours"], rel=1e-9)


def test_sign_conventions_leave_the_input_norm_unchanged():
    """Each change of convention in P leaves ||P^-1 v|| unchanged to rounding (at 1,000 samples)."""
    table = ledger.sign_convention_check(samples=1000, seed=3)
    assert list(table["change"]) == ["sign of the third row of P", "positive direction of wheel 2",
                                     "order of the wheels (2, 3, 1)"]
    assert table["input_norm_change"].max() < 1e-14

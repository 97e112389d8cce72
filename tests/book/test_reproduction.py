"""Tables 1 and 2 regenerated (omnitrack.book.reproduction): the frames, the candidate search over
Table 2's readings, the coarse quadratures, and the ledger-only model against the package's."""
import math

import numpy as np
import pytest

from omnitrack import (BoundedController, CylindricalController, PDPlusController, RobotParameters,
                       HarmonicReference, UnboundedController, forward_dynamics, input_matrix_inverse,
                       simulate)
from omnitrack.book import paper
from omnitrack.book import reproduction as R

SHORT = 10.0  # s: horizon of the quick comparisons


# ----------------------------------------------------------------------------- the tables
def test_table1_frame_has_the_published_values():
    """Source of the expected values: Table 1 of the paper (omnitrack.book.paper.TABLE1_PUBLISHED)."""
    t1 = R.table1()
    assert list(t1.columns[:2]) == ["quantity", "controller"]
    assert {"quantity", "controller", "paper", "ours", "relative_deviation"} <= set(t1.columns)
    assert t1["paper"].tolist() == [20682479.0, 20744258.0]
    assert t1["controller"].tolist() == ["bounded", "pdplus"]
    np.testing.assert_allclose(t1["relative_deviation"], (t1["ours"] - t1["paper"]) / t1["paper"], rtol=0, atol=0)


def test_table1_ours_is_the_simulated_isi():
    """The bounded entry is the ISI of set-up fig5-7 (the simulation module's doctest value)."""
    t1 = R.table1()
    assert t1.loc[0, "ours"] == pytest.approx(paper.SETUPS["fig5-7"].simulate(n_points=2).isi, rel=1e-12)
    assert t1.loc[0, "ours"] == pytest.approx(2.076628e+07, rel=1e-6)


def test_table2_frame_has_the_published_values():
    """Source: Table 2 of the paper (omnitrack.book.paper.TABLE2_PUBLISHED), in display order."""
    t2 = R.table2()
    expected = [paper.TABLE2_PUBLISHED[c][q] for c, q in R.TABLE2_ENTRIES]
    assert t2["paper"].tolist() == expected
    assert t2["quantity"].tolist() == ["ISI", "RMSE(e)", "RMSE(e')"] * 2
    np.testing.assert_allclose(t2["relative_deviation"], t2["ours"] / t2["paper"] - 1.0, rtol=1e-12, atol=1e-15)


def test_table2_reading_is_applied():
    """Under the absolute reading at T = 50 s the indices equal a direct simulation's."""
    q0, dq0 = R.table2_initial_state("absolute")
    direct = simulate(CylindricalController((32.0, 32.0, 1.5), third="sin"), q0, dq0, 50.0, n_points=2)
    t2 = R.table2(initial="absolute", t_final=50.0, third="sin")
    assert t2["ours"].iloc[3:].tolist() == pytest.approx([direct.isi, direct.rmse_e, direct.rmse_de], rel=1e-12)


def test_table2_positions_rmse_is_smaller():
    """Dropping the angle component can only lower RMSE(e); ISI is unchanged."""
    full = R.table2(t_final=20.0)
    pos = R.table2(t_final=20.0, rmse="positions")
    assert pos["ours"].iloc[0] == pytest.approx(full["ours"].iloc[0], rel=1e-12)
    assert pos["ours"].iloc[1] < full["ours"].iloc[1]


@pytest.mark.parametrize("kwargs, word", [({"rmse": "mean"}, "`rmse`"), ({"initial": "relative"}, "`reading`")])
def test_table2_rejects_unknown_readings(kwargs, word):
    with pytest.raises(ValueError, match=word):
        R.table2(**kwargs)


def test_initial_state_readings(reference):
    """Deviation reading: q(0) = q0(0) + e(0); the mixed readings take one half from each."""
    q_ref, dq_ref, _ = reference.evaluate(0.0)
    e0, de0 = (np.array(paper.TABLE2_INITIAL_DATA[k]) for k in ("e0", "de0"))
    q, dq = R.table2_initial_state("deviation")
    np.testing.assert_allclose(q, q_ref + e0)
    np.testing.assert_allclose(dq, dq_ref + de0)
    q, dq = R.table2_initial_state("absolute")
    np.testing.assert_array_equal(q, e0)
    np.testing.assert_array_equal(dq, de0)
    q, dq = R.table2_initial_state("absolute_velocity")
    np.testing.assert_allclose(q, q_ref + e0)
    np.testing.assert_array_equal(dq, de0)


# ----------------------------------------------------------------------------- digits, quadrature
@pytest.mark.parametrize("a, b, n", [(1.0, 1.0, 16), (123456.0, 123457.0, 5), (1.0, 2.0, 0),
                                     (9.99, 10.0, 0), (-1.5, 1.5, 0), (20766275.56, 20766275.57, 9)])
def test_agreeing_digits(a, b, n):
    assert R.agreeing_digits(a, b) == n


def test_trapezoid_isi_converges_to_the_integrated_isi():
    """The trapezoid rule over sampled inputs converges to the solver-integrated ISI as dt -> 0
    (second order: the error drops by ~25x from dt = 0.05 to dt = 0.01)."""
    s = paper.SETUPS["fig5-7"]
    exact = simulate(s.controller, s.q_initial, s.dq_initial, SHORT, n_points=2).isi
    errors = [abs(R.isi_trapezoid(s.controller, s.q_initial, s.dq_initial, SHORT, dt) - exact) / exact
              for dt in (0.1, 0.05, 0.01, 0.001)]
    assert errors == sorted(errors, reverse=True)
    assert errors[-1] < 1e-6
    assert errors[1] / errors[2] > 10


def test_trapezoid_rejects_a_grid_that_does_not_fit():
    s = paper.SETUPS["fig5-7"]
    with pytest.raises(ValueError, match="`t_final / dt`"):
        R.isi_trapezoid(s.controller, s.q_initial, s.dq_initial, 1.0, 0.3)
    with pytest.raises(ValueError, match="`dt`"):
        R.isi_trapezoid(s.controller, s.q_initial, s.dq_initial, 1.0, -0.1)


# ----------------------------------------------------------------------------- candidate search
@pytest.fixture(scope="module")
def small_runs():
    return R.table2_runs(initial=("absolute", "deviation"), thirds=("sin", "sin_half"), t_max=20.0, dt=0.05)


def test_candidate_search_finds_an_injected_optimum(small_runs):
    """Inject the values of one candidate as the 'published' ones: the search must rank it first
    with zero deviation on all six entries."""
    horizons = np.arange(10.0, 20.0 + 1e-9, 0.5)
    frame = R.table2_candidates(small_runs, horizons=horizons, rmse=("integral", "sampled"))
    target = frame[(frame.initial == "deviation") & (frame.third == "sin_half") & (frame["T"] == 15.0)
                   & (frame.rmse == "sampled")].iloc[0]
    injected = {c: {q: float(target[f"{c}_{q}"]) for q in ("isi", "rmse_e", "rmse_de")}
                for c in ("bounded", "cylindrical")}
    found = R.table2_candidates(small_runs, horizons=horizons, rmse=("integral", "sampled"), published=injected)
    best = found.iloc[0]
    assert (best.initial, best.third, best["T"], best.rmse) == ("deviation", "sin_half", 15.0, "sampled")
    assert best.worst == 0.0
    assert len(found) == 2 * 2 * 2 * horizons.size
    per_entry = R.best_per_entry(found)
    assert per_entry["deviation"].abs().max() == 0.0


def test_candidate_indices_match_direct_simulations(small_runs):
    """A candidate's integral indices equal those of a simulation to its horizon."""
    frame = R.table2_candidates(small_runs, horizons=[12.5], rmse=("integral",))
    row = frame[(frame.initial == "absolute") & (frame.third == "sin")].iloc[0]
    q0, dq0 = R.table2_initial_state("absolute")
    direct = simulate(CylindricalController((32.0, 32.0, 1.5), third="sin"), q0, dq0, 12.5, n_points=2)
    assert row.cylindrical_isi == pytest.approx(direct.isi, rel=1e-7)
    assert row.cylindrical_rmse_e == pytest.approx(direct.rmse_e, rel=1e-7)
    assert row.cylindrical_rmse_de == pytest.approx(direct.rmse_de, rel=1e-7)


def test_sampled_rmse_is_the_mean_over_samples(small_runs):
    """The 'sampled' variant is sqrt(mean ||e||^2) over t = 0, 0.1, ..., T (both ends included)."""
    frame = R.table2_candidates(small_runs, horizons=[11.0], rmse=("sampled",))
    row = frame[(frame.initial == "absolute") & (frame.third == "sin")].iloc[0]
    res = small_runs[("absolute", "bounded", None)]
    idx = np.flatnonzero(np.isclose(np.round(res.t / 0.1, 9) % 1, 0) & (res.t <= 11.0 + 1e-9))
    assert idx.size == 111
    expected = math.sqrt(np.mean(np.sum(res.e[idx] ** 2, axis=1)))
    assert row.bounded_rmse_e == pytest.approx(expected, rel=1e-12)


def test_candidates_reject_unknown_rmse(small_runs):
    with pytest.raises(ValueError, match="`rmse`"):
        R.table2_candidates(small_runs, rmse=("median",))


def test_order_fractions(small_runs):
    frame = R.table2_candidates(small_runs, horizons=[10.0, 20.0], rmse=("integral",))
    order = R.table2_order(frame)
    assert order["candidates"].sum() == len(frame)
    assert ((order[["isi_lower", "rmse_e_lower", "rmse_de_lower", "all_lower"]] >= 0)
            & (order[["isi_lower", "rmse_e_lower", "rmse_de_lower", "all_lower"]] <= 1)).all().all()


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
    ledger = R.ledger_simulate(controller, q0, dq0, SHORT, rtol=1e-10, atol=1e-10, t_eval=[SHORT])
    assert ledger.isi == pytest.approx(ours.isi, rel=1e-7)
    assert ledger.rmse_e == pytest.approx(ours.rmse_e, rel=1e-7)
    assert ledger.rmse_de == pytest.approx(ours.rmse_de, rel=1e-7)
    np.testing.assert_allclose(ledger.y[-1, :6], np.r_[ours.q_final, ours.dq_final], rtol=1e-6, atol=1e-6)


def test_ledger_accelerations_match_forward_dynamics(params, reference, rng):
    """The ledger RHS's accelerations equal omnitrack.model.forward_dynamics under the
    controller's own inputs, and its ||U||^2 the norm of those inputs, at random states."""
    ctrl = BoundedController((32.0, 32.0, 1.5))
    rhs, _ = R._ledger_rhs(ctrl, params, reference, "actual", None, None)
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
    actual, _ = R._ledger_rhs(ctrl, params, reference, "actual", None, None)
    ref_angle, _ = R._ledger_rhs(ctrl, params, reference, "reference", None, None)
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
    err = [np.abs(R.fixed_step_simulate(s.controller, s.q_initial, s.dq_initial, 2.0, dt).y[-1, :3] - exact).max()
           for dt in (0.02, 0.01)]
    assert 10 < err[0] / err[1] < 25


def test_ode45_like_output_is_refined():
    s = paper.SETUPS["fig5-7"]
    run = R.ledger_simulate(s.controller, s.q_initial, s.dq_initial, 5.0, method="RK45", rtol=1e-3, atol=1e-6, refine=4)
    steps = (run.t.size - 1) // 4
    assert run.t.size == 4 * steps + 1
    assert run.t[-1] == 5.0
    assert np.all(np.diff(run.t) > 0)


@pytest.mark.parametrize("kwargs, word", [({"feedforward": "desired"}, "`feedforward`"),
                                          ({"third": "cos"}, "`third`"), ({"Is": 0.01}, "`Is`")])
def test_ledger_rejects_bad_variants(kwargs, word):
    ctrl = CylindricalController((32.0, 32.0, 1.5), third="sin")
    with pytest.raises(ValueError, match=word):
        R.ledger_simulate(ctrl, (0, 0, 0), (0, 0, 0), 1.0, **kwargs)


def test_ledger_third_only_for_cylindrical():
    with pytest.raises(ValueError, match="`third`"):
        R.ledger_simulate(BoundedController((1.0, 1.0, 1.0)), (0, 0, 0), (0, 0, 0), 1.0, third="sin")


def test_fixed_step_rejects_unknown_method():
    with pytest.raises(ValueError, match="`method`"):
        R.fixed_step_simulate(BoundedController((1.0, 1.0, 1.0)), (0, 0, 0), (0, 0, 0), 1.0, 0.1, method="RK2")


# ----------------------------------------------------------------------------- variants and claims
def test_damping_candidates_only_minus_two_gives_h9():
    frame = R.damping_candidates(exponents=(-2,))
    assert frame.loc[0, "h"] == pytest.approx(9.0, rel=1e-12)
    assert frame.loc[0, "bounded"] == pytest.approx(R.table1().loc[0, "ours"], rel=1e-9)


def test_energy_split_adds_up():
    split = R.energy_split()
    np.testing.assert_allclose(split.isi, [R.table1().loc[0, "ours"], R.table1().loc[1, "ours"]], rtol=1e-9)
    assert (split.stabilizing > 0).all() and (split.feedforward > 0).all()


def test_tracking_summary_rejects_unknown_setup():
    with pytest.raises(ValueError, match="`setup`"):
        R.tracking_summary("fig99")


def test_sign_conventions_leave_the_input_norm_unchanged():
    """Each change of convention in P leaves ||P^-1 v|| unchanged to rounding (at 1,000 samples)."""
    table = R.sign_convention_check(samples=1000, seed=3)
    assert list(table["change"]) == ["sign of the third row of P", "positive direction of wheel 2",
                                     "order of the wheels (2, 3, 1)"]
    assert table["input_norm_change"].max() < 1e-14


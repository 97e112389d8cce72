"""omnitrack.book.studies.saturation: the feedforward floor, the input bounds of the bounded controllers,
saturated runs and the reach bisection.

Reference values: the feedforward solved from the model's matrices (omnitrack.model), dense
sampling, the closed form of the arctan box's largest wheel input, and direct simulations.
"""
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, strategies as st

from omnitrack import BoundedController, CylindricalController, PDPlusController, UnboundedController, gyro_damping_matrix, input_matrix, input_matrix_inverse, mass_matrix, simulate
from omnitrack.book import paper
from omnitrack import feedforward_at, input_matrix_inverse
from omnitrack.book.studies import mismatch, saturation

times = st.floats(0.0, 100.0, allow_nan=False)


@given(t=times)
def test_feedforward_inputs_are_the_controllers_output_on_the_reference(params, reference, t):
    """Independent computation: P^-1 U0 with U0 = A q0'' + B q0' of (3.2), solved from the model's
    matrices (the controllers' kernel is not used)."""
    q0, dq0, ddq0 = reference.evaluate(t)
    U0 = mass_matrix(q0[2], params) @ ddq0 + gyro_damping_matrix(q0[2], dq0[2], params) @ dq0
    expected = np.linalg.solve(input_matrix(q0[2], params), U0)
    np.testing.assert_allclose(saturation.feedforward_inputs(t, params, reference), expected, rtol=1e-12, atol=1e-9)


def test_feedforward_inputs_shape(params):
    assert saturation.feedforward_inputs(np.zeros((4, 5)), params).shape == (4, 5, 3)


@pytest.fixture(scope="module")
def peak():
    return saturation.feedforward_peak()


def test_feedforward_peak_against_dense_sampling(params, peak):
    t = np.linspace(0.0, 2 * np.pi, 400001)
    U = np.abs(saturation.feedforward_inputs(t, params))
    np.testing.assert_allclose(peak.per_wheel, U.max(axis=0), rtol=1e-8)  # sampling error ~ (dt w)^2 / 8
    assert peak.limit >= U.max() and peak.limit == max(peak.per_wheel)
    assert peak.wheel == 2 and round(peak.limit, 3) == 488.329
    for j, when in enumerate(peak.per_wheel_time):
        assert abs(saturation.feedforward_inputs(when, params)[j]) == pytest.approx(peak.per_wheel[j], rel=1e-12)
    assert 0 <= peak.time < peak.period


def test_feedforward_peak_rejects_bad_input():
    with pytest.raises(ValueError, match="`n`"):
        saturation.feedforward_peak(n=4)
    with pytest.raises(ValueError, match="`period`"):
        saturation.feedforward_peak(period=-1.0)
    with pytest.raises(TypeError, match="`params`"):
        saturation.feedforward_peak("paper")


def _feedforward_inputs(t, q3, params, reference):
    """P^-1(q3) U0 through the public model and feedforward functions."""
    U0 = feedforward_at(t, q3, params, reference)
    return np.einsum("...ij,...j->...i", input_matrix_inverse(np.broadcast_to(q3, U0.shape[:-1]), params), U0)


def test_feedforward_bound_covers_every_angle(params, reference, peak):
    bound = saturation.feedforward_bound(params)
    assert bound.limit >= peak.limit
    t, q3 = np.meshgrid(np.linspace(0, 2 * np.pi, 700), np.linspace(0, 2 * np.pi, 300), indexing="ij")
    dense = np.abs(_feedforward_inputs(t, q3, params, reference)).max()
    assert bound.limit >= dense and bound.limit == pytest.approx(dense, rel=1e-4)
    at = _feedforward_inputs(bound.time, bound.angle, params, reference)
    assert abs(at[bound.wheel - 1]) == pytest.approx(bound.limit, rel=1e-12)


def test_stabilizing_bound_closed_form_and_sampling(params, rng):
    """(pi/3) sqrt(g1^2 + g2^2) + pi g3 / (6 a); approached at large errors, never exceeded."""
    ctrl = BoundedController((32.0, 20.0, 1.5))
    bound = saturation.stabilizing_bound(ctrl, params)
    assert bound == pytest.approx(math.pi / 3 * math.hypot(32, 20) + math.pi * 1.5 / (6 * 0.25))
    e = rng.normal(scale=50.0, size=(20000, 3))
    q3 = rng.uniform(0, 2 * np.pi, 20000)
    U2 = -np.array(ctrl.gamma) * np.arctan(e)
    wheel = np.abs(np.einsum("nij,nj->ni", input_matrix_inverse(q3, params), U2))
    assert wheel.max() < bound
    # the corner: e -> (+inf, -inf, +inf) at the angle where wheel 1 is most sensitive
    theta = math.atan2(32.0, 20.0)
    corner = np.array([-32.0, 20.0, -1.5]) * (math.pi / 2) * np.array([-1.0, -1.0, 1.0])
    best = np.abs(input_matrix_inverse(theta, params) @ corner)[0]
    assert best == pytest.approx(bound, rel=1e-12)


def test_stabilizing_bound_of_the_cylindrical_readings(params):
    g = (32.0, 32.0, 1.5)
    base = math.pi / 3 * math.hypot(32, 32)
    assert saturation.stabilizing_bound(CylindricalController(g), params) == pytest.approx(base + 1.5 / 0.75)
    assert saturation.stabilizing_bound(CylindricalController(g, third="two_sin_half"), params) == \
        pytest.approx(base + 3.0 / 0.75)
    with pytest.raises(TypeError, match="bounded"):
        saturation.stabilizing_bound(UnboundedController(g, g), params)
    with pytest.raises(TypeError, match="bounded"):
        saturation.stabilizing_bound(PDPlusController(g), params)


def test_offset_starts(reference):
    q0, dq0 = saturation.offset_starts([0.0, 5.0], [0.0, np.pi / 2], reference)
    ref_q, ref_dq, _ = reference.evaluate(0.0)
    np.testing.assert_allclose(q0 - ref_q, [[0, 0, 0], [0, 0, 0], [5, 0, 0], [0, 5, 0]], atol=1e-12)
    np.testing.assert_array_equal(dq0, np.tile(ref_dq, (4, 1)))
    with pytest.raises(ValueError, match="`distances`"):
        saturation.offset_starts([-1.0])
    with pytest.raises(ValueError, match="`directions`"):
        saturation.offset_starts([1.0], [np.nan])


def test_saturated_runs_without_a_bound_match_simulate(params):
    ctrls = {"bounded": BoundedController(paper.GAMMA_BOUNDED)}
    runs = saturation.saturated_runs(ctrls, [math.inf, 300.0], paper.Q_INITIAL_FIG5, paper.DQ_INITIAL_FIG5, 20.0, params=params)
    free = simulate(ctrls["bounded"], paper.Q_INITIAL_FIG5, paper.DQ_INITIAL_FIG5, 20.0, rtol=1e-8, atol=1e-8, n_points=2)
    assert list(runs.columns) == ["controller", "limit", "settled", "t_settle", "e_final", "isi",
                                  "isi_feedforward", "ok"]
    assert runs.loc[0, "isi"] == pytest.approx(free.isi, rel=1e-12)
    assert runs.loc[1, "isi"] < runs.loc[0, "isi"]  # the clipped inputs are smaller
    with pytest.raises(TypeError, match="`controllers`"):
        saturation.saturated_runs({}, [1.0], paper.Q_INITIAL_FIG5, paper.DQ_INITIAL_FIG5, 1.0)
    with pytest.raises(ValueError, match="`limits`"):
        saturation.saturated_runs(ctrls, [0.0], paper.Q_INITIAL_FIG5, paper.DQ_INITIAL_FIG5, 1.0)
    with pytest.raises(ValueError, match="`q_initial`"):
        saturation.saturated_runs(ctrls, [1.0], [0.0, 0.0], paper.DQ_INITIAL_FIG5, 1.0)


def test_compare_isi():
    runs = pd.DataFrame({"controller": ["a", "a", "b", "b"], "limit": [1.0, math.inf] * 2,
                         "isi": [100.0, 110.0, 99.0, 121.0], "settled": [True, True, False, True]})
    out = saturation.compare_isi(runs, "a", "b")
    np.testing.assert_allclose(out["difference"], [-0.01, 0.1])
    assert out["settled_b"].tolist() == [False, True]
    with pytest.raises(ValueError, match="'c'"):
        saturation.compare_isi(runs, "a", "c")
    with pytest.raises(TypeError, match="`runs`"):
        saturation.compare_isi(runs.drop(columns="isi"))


def test_least_limit_brackets_the_threshold(params, peak):
    ctrl = mismatch.section4_controllers()["unbounded"]
    options = dict(t_final=8 * np.pi, window=2 * np.pi, n_window=128)
    found = saturation.least_limit(ctrl, 0.1, lo=0.5 * peak.limit, hi=1.001 * peak.limit, rel_tol=0.01,
                                   params=params, **options)
    assert found["limit"] / found["fails_at"] <= 1.01
    assert found["max_e_at_limit"] <= 0.1 < found["max_e_at_fail"]
    check = mismatch.residual_errors(ctrl, params, input_limit=[found["fails_at"], found["limit"]], **options)
    assert check["max_e"][0] > 0.1 >= check["max_e"][1]
    with pytest.raises(ValueError, match="`lo`"):
        saturation.least_limit(ctrl, 0.1, lo=peak.limit, hi=2 * peak.limit, params=params, **options)
    with pytest.raises(ValueError, match="`hi`"):
        saturation.least_limit(ctrl, 0.1, lo=0.3 * peak.limit, hi=0.5 * peak.limit, params=params, **options)


def test_reach_brackets_the_settling_distance(params, reference):
    ctrl = BoundedController(paper.GAMMA_BOUNDED)
    table = saturation.reach(ctrl, [math.inf], [0.0, np.pi], t_final=40.0, r_min=1.0, r_max=300.0,
                             rel_tol=0.1, params=params)
    assert list(table.columns) == ["limit", "direction", "reach", "fails_at", "t_settle_at_reach", "runs"]
    for _, row in table.iterrows():
        assert 1.0 < row["reach"] < row["fails_at"] <= 1.1 * row["reach"]
        for r, settles in ((row["reach"], True), (row["fails_at"], False)):
            q0, dq0 = saturation.offset_starts([r], [row["direction"]], reference)
            res = simulate(ctrl, q0, dq0, 40.0, rtol=1e-8, atol=1e-8, on_failure="record")
            assert bool(res.settled[0]) == settles
    summary = saturation.reach_summary({"bounded": table}, floor=100.0)
    assert list(summary.columns) == ["no bound"] and summary.loc["bounded", "no bound"] == table["reach"].min()


def test_reach_at_the_ends_of_the_interval(params):
    ctrl = UnboundedController(paper.GAMMA_UNBOUNDED, paper.MU_UNBOUNDED)
    table = saturation.reach(ctrl, [math.inf], [0.0], t_final=30.0, r_min=1.0, r_max=50.0, params=params)
    assert table["reach"][0] == 50.0 and math.isnan(table["fails_at"][0]) and table["runs"][0] == 1
    short = saturation.reach(ctrl, [math.inf], [0.0], t_final=0.5, r_min=1.0, r_max=50.0, params=params)
    assert short["reach"][0] == 0.0 and short["fails_at"][0] == 1.0
    with pytest.raises(ValueError, match="`r_max`"):
        saturation.reach(ctrl, [math.inf], r_min=10.0, r_max=5.0)
    with pytest.raises(TypeError, match="`controller`"):
        saturation.reach("unbounded", [math.inf])


def test_saturation_figures_are_figures(params, reference, peak):
    from matplotlib.figure import Figure

    from omnitrack.book.plotting import robustness

    t = np.linspace(0.0, 2 * np.pi, 300)
    fig = robustness.plot_feedforward_inputs(t, saturation.feedforward_inputs(t, params), peak)
    assert isinstance(fig, Figure) and len(fig.axes) == 1
    with pytest.raises(ValueError, match="`inputs`"):
        robustness.plot_feedforward_inputs(t, np.zeros((3, 3)), peak)
    q0, dq0, _ = reference.evaluate(0.0)
    run = simulate(BoundedController(paper.GAMMA_BOUNDED), q0, dq0, 5.0, input_limit=0.5 * peak.limit, n_points=501,
                   rtol=1e-8, atol=1e-8)
    assert len(robustness.plot_saturated_run(run, title="x", input_window=1.0).axes) == 3
    with pytest.raises(TypeError, match="`result`"):
        robustness.plot_saturated_run("run")
    table = pd.DataFrame({"limit": [peak.limit, math.inf], "direction": [0.0, 0.0], "reach": [100.0, 200.0]})
    assert len(robustness.plot_reach({"bounded": table}, floor=peak.limit, r_max=1e4).axes) == 1
    with pytest.raises(ValueError, match="`floor`"):
        robustness.plot_reach({"bounded": table}, floor=0.0)

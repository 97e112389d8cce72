"""Tests of omnitrack.book.figure_runs (what the paper's figures show, and the evidence computations) and of
the plotting functions of omnitrack.book.plotting.results.

Reference values: the surviving ticks are the OCR's (omnitrack.book.paper.FIGURE_AXES); the decay rate
of the linearized planar error is checked against the closed-form root of the complex quadratic
m s^2 + (h - i m2 w) s + gamma = 0 (equal gains gamma1 = gamma2).
"""
import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from omnitrack import (BoundedController, HarmonicReference, PDPlusController, RobotParameters,
                       UnboundedController, input_matrix, simulate)
from omnitrack.book import figure_runs as F
from omnitrack.book.paper import FIGURE_AXES, SETUPS, TABLE2_INITIAL_DATA


@pytest.fixture(scope="module")
def runs():
    """The four figure set-ups on a 0.05 s grid (coarser than the book's, for speed)."""
    return F.figure_simulations(time_step=0.05)


# --------------------------------------------------------------------------- figure specs
def test_figures_cover_2_to_12_with_known_setups():
    assert sorted(F.FIGURES) == list(range(2, 13))
    for number, spec in F.FIGURES.items():
        assert spec.number == number
        assert spec.setup in SETUPS
        assert spec.kind in ("path", "angle", "stabilizing")
        t0, t1 = spec.time_window(SETUPS[spec.setup].t_final)
        assert 0.0 <= t0 < t1 <= SETUPS[spec.setup].t_final
    kinds = {n: F.FIGURES[n].kind for n in F.FIGURES}
    assert [n for n, k in kinds.items() if k == "stabilizing"] == [4, 7, 10, 11]
    assert [n for n, k in kinds.items() if k == "angle"] == [3, 6, 9]


def test_angle_windows_are_the_papers():
    assert F.FIGURES[3].window == (0.0, 3.0)
    assert F.FIGURES[6].window == (0.0, 6.0)
    assert F.FIGURES[9].window == (0.0, 6.0)


def test_tick_steps_match_the_surviving_ticks():
    assert set(F.TICK_STEPS) == set(FIGURE_AXES)
    for key, axes in FIGURE_AXES.items():
        for axis in ("x", "y"):
            step = F.TICK_STEPS[key][axis]
            for tick in axes[axis]:
                if tick is not None:
                    assert tick / step == pytest.approx(round(tick / step), abs=1e-12), (key, axis, tick)


def test_figure_simulations_grid_and_bad_keys():
    run = F.figure_simulations(["fig2-4"], time_step=0.25)["fig2-4"]
    assert run.t.size == 201 and run.t[-1] == 50.0
    with pytest.raises(ValueError, match="`keys`"):
        F.figure_simulations(["fig1"])
    with pytest.raises(ValueError, match="`time_step`"):
        F.figure_simulations(time_step=0.0)


def test_figure_result_names_the_missing_run():
    with pytest.raises(ValueError, match="Fig. 8"):
        F.figure_result(8, {})
    with pytest.raises(ValueError, match="`number`"):
        F.figure_result(1, {})
    with pytest.raises(ValueError, match="`number`"):
        F.figure_result(True, {})


def test_window_mask():
    t = np.linspace(0.0, 10.0, 11)
    assert F.window_mask(t, None).all()
    assert F.window_mask(t, (2.0, 4.0)).sum() == 3
    with pytest.raises(ValueError, match="t0 < t1"):
        F.window_mask(t, (4.0, 2.0))
    with pytest.raises(TypeError, match="`window`"):
        F.window_mask(t, 3.0)
    with pytest.raises(ValueError, match="no output time"):
        F.window_mask(t, (20.0, 30.0))


# --------------------------------------------------------------------------- extents and limits
def test_path_extent_contains_response_and_reference(runs):
    run = runs["fig2-4"]
    ext = F.path_extent(run)
    only = F.path_extent(run, include_reference=False)
    assert ext.x[0] <= only.x[0] and ext.x[1] >= only.x[1]
    # The ellipse (4.2): x in [-19, 21], y in [-28, 32].
    assert ext.x[0] <= -19.0 + 1e-6 and ext.y[1] >= 32.0 - 1e-3
    assert only.x[1] == pytest.approx(run.q[:, 0].max())


def test_angle_extent_window(runs):
    run = runs["fig2-4"]
    lo, hi = F.angle_extent(run, (0.0, 3.0))
    assert lo == pytest.approx(-2.21)
    assert hi == pytest.approx(math.pi / 4 + 30.0)  # the reference at 3 s is the largest
    lo_r, hi_r = F.angle_extent(run, (0.0, 3.0), include_reference=False)
    assert hi_r < hi


@pytest.mark.parametrize("low, high, step, expected", [
    (-19.2, 55.1, 10.0, (-20.0, 60.0)),
    (-20.0, 60.0, 10.0, (-20.0, 60.0)),
    (0.0, 3.0, 0.5, (0.0, 3.0)),
    (-2.21, 30.79, 5.0, (-5.0, 35.0)),
    (0.1, 0.2, 1.0, (0.0, 1.0)),
])
def test_limits_at_step(low, high, step, expected):
    assert F.limits_at_step(low, high, step) == expected


def test_limits_at_step_rejects_bad_input():
    with pytest.raises(ValueError, match="`step`"):
        F.limits_at_step(0.0, 1.0, -1.0)
    with pytest.raises(ValueError, match="low <= high"):
        F.limits_at_step(2.0, 1.0, 1.0)


def test_compare_axis_verdicts():
    fits = F.compare_axis((-68.7, 32.2), (-80.0, 40.0), 20.0)
    assert fits.fits and fits.verdict == "fits" and fits.lost_ticks == () and fits.unexplained == ()
    lost = F.compare_axis((-171.3, 34.9), (-150.0, None), 50.0)
    assert lost.lost_ticks == (-200.0,) and "lost -200" in lost.verdict
    wide = F.compare_axis((-21.6, 40.9), (-50.0, 150.0), 50.0)
    assert wide.unexplained == (100.0, 150.0)
    assert "reaches 150" in wide.verdict and "need 50" in wide.verdict
    both = F.compare_axis((-43.1, 32.5), (-150.0, 0.0), 50.0)
    assert both.lost_ticks == (50.0,) and both.unexplained == (-150.0, -100.0)
    assert F.compare_axis((1.0, 2.0), (None, None), 1.0).verdict == "no end tick survives"
    with pytest.raises(ValueError, match="`paper`"):
        F.compare_axis((1.0, 2.0), (0.0, 1.0, 2.0), 1.0)


def test_axes_comparison_table(runs):
    table = F.axes_comparison(runs)
    assert list(table.columns) == ["figure", "axis", "quantity", "paper ticks", "tick step",
                                   "data min", "data max", "our limits", "verdict"]
    assert len(table) == 2 * len(FIGURE_AXES)
    verdicts = table.set_index(["figure", "axis"])["verdict"]
    for fig in ("Fig. 3", "Fig. 6"):
        assert verdicts[(fig, "x")] == "fits" and verdicts[(fig, "y")] == "fits"
    assert verdicts[("Fig. 2", "y")] == "fits"
    assert "reaches -30" in verdicts[("Fig. 2", "x")]
    assert "lost 200" in verdicts[("Fig. 8", "x")]
    assert "lost 5, 6" in verdicts[("Fig. 9", "x")]
    assert F.axes_comparison(runs, figures=[9])["figure"].tolist() == ["Fig. 9", "Fig. 9"]
    with pytest.raises(ValueError, match="no surviving ticks"):
        F.axes_comparison(runs, figures=[4])


def test_angle_window_comparison_prefers_six_seconds(runs):
    table = F.angle_window_comparison(runs["fig8-10"], [(0.0, 4.0), (0.0, 6.0)])
    assert table["verdict"].tolist()[1] == "fits"
    assert "reaches 70" in table["verdict"].tolist()[0]
    with pytest.raises(ValueError, match="`figure`"):
        F.angle_window_comparison(runs["fig8-10"], [(0.0, 4.0)], figure=8)


# --------------------------------------------------------------------------- (4.11)
def test_initial_condition_candidates():
    cands = F.initial_condition_candidates()
    ref_q, ref_dq, _ = HarmonicReference.paper().evaluate(0.0)
    q0, dq0 = cands["Table 2, deviations"]
    assert np.allclose(np.array(q0) - ref_q, TABLE2_INITIAL_DATA["e0"])
    assert np.allclose(np.array(dq0) - ref_dq, TABLE2_INITIAL_DATA["de0"])
    assert cands["Table 2, absolute"] == (TABLE2_INITIAL_DATA["e0"], TABLE2_INITIAL_DATA["de0"])
    assert cands["(4.6)"] == (SETUPS["fig5-7"].q_initial, SETUPS["fig5-7"].dq_initial)
    assert cands["(4.4)"] == (SETUPS["fig2-4"].q_initial, SETUPS["fig2-4"].dq_initial)


def test_initial_condition_evidence_rules_out_table2_readings():
    table = F.initial_condition_evidence(time_step=0.05).set_index("reading")
    assert table.loc["(4.6)", "unexplained ticks"] == 0
    assert table.loc["(4.4)", "unexplained ticks"] == 0
    assert table.loc["Table 2, deviations", "unexplained ticks"] > 0
    assert table.loc["Table 2, absolute", "unexplained ticks"] > 0
    assert table.loc["(4.6)", "lost ticks"] > table.loc["(4.4)", "lost ticks"]


def test_pdplus_isi_by_start_matches_table1_for_46():
    table = F.pdplus_isi_by_start().set_index("reading")
    assert abs(table.loc["(4.6)", "relative deviation"]) < 0.005
    assert bool(table.loc["(4.6)", "above bounded"])


# --------------------------------------------------------------------------- stabilizing terms
def test_stabilizing_series_readings(runs, params):
    run = runs["fig2-4"]
    force = F.stabilizing_series(run, "force")
    assert np.allclose(force, run.controls.U1 + run.controls.U2)
    wheel = F.stabilizing_series(run, "wheel")
    P = input_matrix(run.q[:, 2], params)
    assert np.allclose(np.einsum("nij,nj->ni", P, wheel), force, atol=1e-9)
    with pytest.raises(ValueError, match="`quantity`"):
        F.stabilizing_series(run, "torque")


def test_stabilizing_terms_at_start_of_unbounded_run(runs):
    run = runs["fig2-4"]
    e0 = np.array(SETUPS["fig2-4"].q_initial) - run.reference.evaluate(0.0)[0]
    de0 = np.array(SETUPS["fig2-4"].dq_initial) - run.reference.evaluate(0.0)[1]
    expected = -np.array([25, 25, 20]) * e0 - np.array([35, 35, 20]) * de0
    assert np.allclose(F.stabilizing_series(run, "force")[0], expected)


def test_stabilizing_candidates_bounded_terms_are_bounded(runs):
    table = F.stabilizing_candidates(runs["fig5-7"])
    assert list(table["units"]) == ["N, N, N·m", "N, N, N·m", "N"]
    bound = np.array([32.0, 32.0, 1.5]) * math.pi / 2
    assert (table.loc[0, ["peak 1", "peak 2", "peak 3"]].to_numpy(float) <= bound + 0.01).all()


# --------------------------------------------------------------------------- convergence
def test_tracking_summary(runs):
    s = F.tracking_summary(runs["fig8-10"])
    assert s.late_window == (100.0, 120.0)
    assert s.final_error == pytest.approx(np.linalg.norm(runs["fig8-10"].e_final))
    assert s.late_max_error >= s.final_error
    assert math.isinf(s.t_settle)
    assert F.tracking_summary(runs["fig2-4"]).final_error < 1e-9


def test_settling_times_are_monotone_in_the_tolerance():
    times = F.settling_times(SETUPS["fig11-12"], [1.0, 0.1, 0.01], t_final=300.0)
    assert times[1.0] < times[0.1] < times[0.01] < 300.0
    assert math.isinf(F.settling_times(SETUPS["fig11-12"], [0.01])[0.01])
    with pytest.raises(TypeError, match="`setup`"):
        F.settling_times("fig11-12", [1.0])
    with pytest.raises(ValueError, match="`tolerances`"):
        F.settling_times(SETUPS["fig11-12"], [-1.0])


@pytest.mark.parametrize("gamma", [0.5, 1.0, 2.0])
def test_linear_decay_rate_matches_the_complex_root(gamma, params):
    b = params.m2 * 10.0
    roots = np.roots([params.m, params.h - 1j * b, gamma])
    expected = -roots.real.max()
    assert F.linear_xy_decay_rate(PDPlusController((gamma, gamma, 0.4))) == pytest.approx(expected, rel=1e-10)
    assert F.linear_xy_decay_rate(BoundedController((gamma, gamma, 0.4))) == pytest.approx(expected, rel=1e-10)


def test_linear_decay_rate_with_velocity_gains(params):
    b = params.m2 * 10.0
    roots = np.roots([params.m, params.h + 35.0 - 1j * b, 25.0])
    rate = F.linear_xy_decay_rate(UnboundedController((25, 25, 20), (35, 35, 20)))
    assert rate == pytest.approx(-roots.real.max(), rel=1e-10)


def test_linear_decay_rate_rejects_bad_input():
    with pytest.raises(TypeError, match="`controller`"):
        F.linear_xy_decay_rate("pdplus")
    wobbly = HarmonicReference(amplitude=(20.0, 30.0, 1.0), frequency=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="`reference`"):
        F.linear_xy_decay_rate(PDPlusController((1, 1, 1)), reference=wobbly)
    with pytest.raises(TypeError, match="`params`"):
        F.linear_xy_decay_rate(PDPlusController((1, 1, 1)), params=(1, 2))


def test_fitted_decay_rates_follow_the_linear_prediction(runs):
    for key, window in (("fig8-10", (80.0, 120.0)), ("fig11-12", (80.0, 120.0))):
        fitted = F.decay_rate(runs[key], window)
        predicted = F.linear_xy_decay_rate(SETUPS[key].controller)
        assert fitted == pytest.approx(predicted, rel=0.02)


def test_decay_rate_rejects_a_vanishing_error():
    run = simulate(PDPlusController((1, 1, 1)), *[v for v in HarmonicReference.paper().evaluate(0.0)[:2]],
                   5.0, n_points=11)
    with pytest.raises(ValueError, match="vanishes"):
        F.decay_rate(run, (0.0, 5.0))


# --------------------------------------------------------------------------- plotting
plots = pytest.importorskip("omnitrack.book.plotting.results")


def _legend(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_plot_path(runs):
    from matplotlib.figure import Figure

    fig = plots.plot_path(runs["fig2-4"], tick_steps=(10, 20))
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "$x$, m" and ax.get_ylabel() == "$y$, m"
    assert _legend(ax) == ["reference", "response", "start", "end"]
    # time marks along the path: dots at round times, each labelled
    assert any(t.get_text().endswith(" s") for t in ax.texts)
    ticks = ax.get_xticks()
    assert np.allclose(ticks / 10.0, np.round(ticks / 10.0))
    with pytest.raises(TypeError, match="`tick_steps`"):
        plots.plot_path(runs["fig2-4"], tick_steps=5)
    with pytest.raises(TypeError, match="`result`"):
        plots.plot_path("run")


def test_plot_angle_window(runs):
    fig = plots.plot_angle(runs["fig5-7"], (0.0, 6.0))
    ax = fig.axes[0]
    assert tuple(ax.get_xlim()) == (0.0, 6.0)
    assert ax.get_xlabel() == "time, s" and "rad" in ax.get_ylabel()
    assert [s.split()[0] for s in _legend(ax)] == ["reference", "response"]


@pytest.mark.parametrize("quantity, n_axes", [("force", 2), ("position", 2), ("wheel", 2)])
def test_plot_stabilizing_terms(runs, quantity, n_axes):
    fig = plots.plot_stabilizing_terms(runs["fig2-4"], quantity)
    assert len(fig.axes) == n_axes
    assert fig.axes[-1].get_xlabel() == "time, s"
    labels = sum((_legend(ax) for ax in fig.axes), [])
    assert len(labels) == (6 if quantity == "wheel" else 3)
    if quantity == "force":
        assert "U^{(1)}" in labels[0] and fig.axes[0].get_ylabel() == "force, N"
    with pytest.raises(ValueError, match="`quantity`"):
        plots.plot_stabilizing_terms(runs["fig2-4"], "all")


def test_plot_stabilizing_terms_labels_without_velocity_feedback(runs):
    fig = plots.plot_stabilizing_terms(runs["fig8-10"])
    assert "U^{(1)}" not in _legend(fig.axes[0])[0]
    wheel = plots.plot_stabilizing_terms(runs["fig5-7"], "wheel")
    assert all("U^{(1)}" not in label for ax in wheel.axes for label in _legend(ax))
    assert "U^{(1)}" in _legend(plots.plot_stabilizing_terms(runs["fig2-4"], "wheel").axes[1])[0]


def test_plot_error_norms(runs):
    fig = plots.plot_error_norms({"a": runs["fig5-7"], "b": runs["fig8-10"]}, tolerances=[1.0, 0.01])
    ax = fig.axes[0]
    assert ax.get_yscale() == "log" and len(ax.get_lines()) == 4
    with pytest.raises(TypeError, match="`results`"):
        plots.plot_error_norms({})


@pytest.mark.parametrize("number", range(2, 13))
def test_paper_figure_draws_every_figure(runs, number):
    fig = plots.paper_figure(number, runs, title=True)
    assert fig.get_suptitle().startswith(f"Fig. {number}. ")
    if F.FIGURES[number].key in F.TICK_STEPS and F.FIGURES[number].kind == "path":
        step = F.TICK_STEPS[F.FIGURES[number].key]["x"]
        ticks = fig.axes[0].get_xticks()
        assert np.allclose(ticks / step, np.round(ticks / step))


def test_figures_render_as_png_without_pyplot(runs):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    fig = plots.paper_figure(3, runs)
    png = fig._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert plt.get_fignums() == before  # no figure was registered with pyplot


def test_plotting_builds_figures_without_pyplot():
    """The plotting helpers return InlineFigure objects and never touch pyplot's global state."""
    code = ("import sys, omnitrack.book.plotting; print('matplotlib.pyplot' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False", out


def test_plots_take_the_run_of_a_users_law():
    """A run of a law of the user's (here the bounded law with tanh, on scipy's DOP853) is a
    SimulationResult like any other: the path, angle and stabilizing-term plots draw it, and the
    stabilizing inputs they show are the law's U minus the feedforward's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from omnitrack import gyro_damping_matrix, input_matrix_inverse, mass_matrix
    from omnitrack.book.plotting.results import plot_angle, plot_path, plot_stabilizing_terms

    p = RobotParameters.paper()

    def tanh_law(t, q, dq, ref):
        q0, dq0, ddq0 = ref
        U0 = mass_matrix(q[2], p) @ ddq0 + gyro_damping_matrix(q[2], dq0[2], p) @ dq0
        return input_matrix_inverse(q[2], p) @ (U0 - np.array([32.0, 32.0, 1.5]) * np.tanh(q - q0))

    res = simulate(tanh_law, (101, -98, -2.21), (25, -15, 20), 5.0, n_points=101)
    for plot in (plot_path, plot_angle, plot_stabilizing_terms):
        fig = plot(res)
        assert fig.axes and any(ax.lines for ax in fig.axes)
        plt.close(fig)
    np.testing.assert_allclose(res.controls.U_stabilizing, res.U - res.controls.U_feedforward, atol=1e-9)

"""The energy study (omnitrack.book.studies.energy): the ISI split of Table 1, the peak input, gain
sweeps, and the tuning behind the fair comparisons."""
import math

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import simpson

from omnitrack import simulate
from omnitrack.book import paper
from omnitrack.book.studies import energy

# Table 1 as computed by the book at the default tolerances (see omnitrack.book.paper and the notes).
ISI_BOUNDED = 20766275.56
ISI_PDPLUS = 20778837.9


@pytest.fixture(scope="module")
def table1():
    return energy.table1_decomposition()


def test_isi_parts_single_and_batch():
    setup = paper.SETUPS["fig5-7"]
    one = simulate(setup.controller, setup.q_initial, setup.dq_initial, 20.0, n_points=2)
    parts = energy.isi_parts(one)
    assert parts["isi"] == one.isi and parts["feedforward"] == one.isi_feedforward
    # the cross part against 2 int U_ff . U_stab from a dense output (not the remainder it is built as)
    dense = simulate(setup.controller, setup.q_initial, setup.dq_initial, 20.0, n_points=20001, rtol=1e-12, atol=1e-12)
    cross = 2.0 * simpson(np.sum(dense.controls.U_feedforward * dense.controls.U_stabilizing, axis=1), x=dense.t)
    assert parts["cross"] == pytest.approx(cross, abs=1e-8 * one.isi)
    assert parts["stabilizing_share"] == pytest.approx(one.isi_stabilizing / one.isi)
    batch = simulate(setup.controller, np.array([setup.q_initial, setup.q_initial]), setup.dq_initial, 20.0)
    parts_b = energy.isi_parts(batch)
    assert parts_b["isi"].shape == (2,)
    np.testing.assert_allclose(parts_b["cross"], batch.isi - batch.isi_feedforward - batch.isi_stabilizing)
    with pytest.raises(TypeError, match="`result`"):
        energy.isi_parts(object())


def test_table1_decomposition_reproduces_table1(table1):
    bounded, pdplus = table1.iloc[0], table1.iloc[1]
    assert bounded.ISI == pytest.approx(ISI_BOUNDED, rel=1e-9)
    assert pdplus.ISI == pytest.approx(ISI_PDPLUS, rel=1e-8)
    assert bounded["ISI (paper)"] == paper.TABLE1_PUBLISHED["bounded"]
    assert bounded["relative difference"] == pytest.approx(ISI_BOUNDED / 20682479.0 - 1, rel=1e-6)
    for row in (bounded, pdplus):
        assert row["stabilizing share (%)"] == pytest.approx(100 * row.stabilizing / row.ISI)
    # the bounded controller has settled (at 93.71 s, see the Figs 5-7 chapter); PD+ (4.8) has not
    assert bounded["t_settle (s)"] == pytest.approx(93.714, abs=0.001)
    assert math.isinf(pdplus["t_settle (s)"]) and pdplus["|e(T)| (m)"] == pytest.approx(0.2686, abs=1e-3)


def test_difference_attribution_adds_up(table1):
    att = energy.difference_attribution(table1)
    diff = att["PD+ minus bounded"]
    assert diff["total (ISI)"] == pytest.approx(table1.ISI.iloc[1] - table1.ISI.iloc[0])
    assert diff["stabilizing"] == pytest.approx(table1.stabilizing.iloc[1] - table1.stabilizing.iloc[0])
    with pytest.raises(TypeError, match="`table`"):
        energy.difference_attribution(table1.iloc[:1])


# --------------------------------------------------------------------------- peak input
def test_peak_input_is_exact_for_a_parabola():
    t = np.linspace(0.0, 2.0, 21)
    U = np.column_stack([np.zeros_like(t), -(3.0 - 0.5 * (t - 1.234) ** 2)])   # peak |U| = 3 off the grid
    assert energy.peak_input(t, U) == pytest.approx(3.0, rel=1e-13)


def test_peak_input_refines_a_fast_sinusoid():
    """At 10 rad/s on a 5 ms grid the refined peak is within 1e-6 of the true one."""
    t = np.linspace(0.0, 3.0, 601)
    U = 500.0 * np.sin(10.0 * t + 0.3)[:, None]
    raw = np.abs(U).max()
    refined = energy.peak_input(t, U)
    assert abs(refined - 500.0) < 1e-6 * 500.0 < abs(raw - 500.0)


def test_peak_input_edges_and_errors():
    t = np.linspace(0.0, 1.0, 5)
    assert energy.peak_input(t, t) == 1.0           # maximum at the end: no refinement
    with pytest.raises(ValueError, match="shape"):
        energy.peak_input(t, np.ones((4, 3)))
    with pytest.raises(ValueError, match="finite"):
        energy.peak_input(t, np.full(5, np.nan))


# --------------------------------------------------------------------------- runs, sweeps, tuning
def test_run_metrics_matches_simulate():
    df = energy.run_metrics("pdplus", [1.0, 2.0], t_final=15.0, peak=True)
    assert list(df.columns) == ["scale", "ISI", "feedforward", "stabilizing", "cross", "stabilizing share (%)",
                                "t_settle", "|e(T)|", "peak |U|"]
    direct = simulate(paper.SETUPS["fig11-12"].controller, paper.Q_INITIAL_FIG5, paper.DQ_INITIAL_FIG5, 15.0, n_points=3001)
    assert df.ISI.iloc[0] == pytest.approx(direct.isi, rel=1e-12)
    assert df["peak |U|"].iloc[0] == pytest.approx(energy.peak_input(direct.t, direct.U), rel=1e-6)
    assert df["peak |U|"].iloc[1] > df["peak |U|"].iloc[0]
    assert "peak |U|" not in energy.run_metrics("bounded", [1.0], t_final=5.0).columns


@pytest.mark.parametrize("kind, scales", [("unbounded", [1.0]), ("bounded", []), ("bounded", [0.0]),
                                          ("bounded", [np.nan])])
def test_run_metrics_rejects_bad_input(kind, scales):
    with pytest.raises(ValueError):
        energy.run_metrics(kind, scales, t_final=5.0)


def test_tune_gain_scale_peak():
    tuned = energy.tune_gain_scale("pdplus", "peak", 600.0, scales=[1.0, 2.0], t_final=10.0)
    assert tuned.achieved == pytest.approx(600.0, rel=1e-5)
    assert 1.0 < tuned.scale < 2.0 and tuned.evaluations > 3
    assert tuned.run["scale"] == tuned.scale


def test_tune_gain_scale_settling_time_and_coarse_table():
    coarse = energy.run_metrics("bounded", np.geomspace(0.5, 4.0, 7), t_final=120.0)
    direct = energy.tune_gain_scale("bounded", "t_settle", 80.0, scales=np.geomspace(0.5, 4.0, 7), xtol=1e-4)
    reused = energy.tune_gain_scale("bounded", "t_settle", 80.0, coarse=coarse, xtol=1e-4)
    assert direct.scale == pytest.approx(reused.scale, rel=1e-12)
    assert reused.evaluations < direct.evaluations
    assert abs(reused.achieved - 80.0) < 0.2


def test_tune_gain_scale_rejects():
    with pytest.raises(ValueError, match="`metric`"):
        energy.tune_gain_scale("bounded", "isi", 1.0)
    with pytest.raises(ValueError, match="below the horizon"):
        energy.tune_gain_scale("bounded", "t_settle", 130.0)
    with pytest.raises(ValueError, match="does not reach"):
        energy.tune_gain_scale("pdplus", "peak", 1e6, scales=[1.0, 2.0], t_final=5.0)
    with pytest.raises(TypeError, match="`coarse`"):
        energy.tune_gain_scale("pdplus", "peak", 600.0, coarse=pd.DataFrame({"scale": [1.0]}), t_final=5.0)


def test_equal_peak_comparison_matches_peaks():
    table = energy.equal_peak_comparison(t_final=10.0, scales=np.geomspace(0.2, 5.0, 9))
    assert len(table) == 2
    np.testing.assert_allclose(table["bounded peak |U|"], table["PD+ peak |U|"], rtol=1e-5)
    assert table["bounded scale"].iloc[0] == 1.0 and table["PD+ scale"].iloc[1] == 1.0
    np.testing.assert_allclose(table["ISI: PD+ / bounded - 1 (%)"], 100 * (table["PD+ ISI"] / table["bounded ISI"] - 1))


def test_equal_settling_comparison_row():
    table = energy.equal_settling_comparison([100.0], scales=np.geomspace(0.5, 5.0, 9), xtol=1e-4)
    row = table.iloc[0]
    assert abs(row["bounded t_settle"] - 100.0) < 0.2 and abs(row["PD+ t_settle"] - 100.0) < 0.2
    assert row["stabilizing ISI: PD+ / bounded"] == pytest.approx(row["PD+ stabilizing ISI"] / row["bounded stabilizing ISI"])
    assert 0 < row["bounded feedforward share (%)"] <= 100


def test_energy_figures():
    from matplotlib.figure import Figure
    from omnitrack.book.plotting import sweeps as plots

    sweep = {kind: energy.gain_sweep(kind, [0.5, 1.0, 4.0], t_final=100.0) for kind in ("bounded", "pdplus")}
    fig = plots.isi_sweep_figure(sweep)
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    fig = plots.fair_comparison_figure(sweep, settle_targets=[80.0], peak_targets=[520.0], peak_range=(480.0, 700.0))
    assert isinstance(fig, Figure) and len(fig.axes) == 2 and fig.axes[1].get_xlim() == (480.0, 700.0)
    with pytest.raises(ValueError, match="`sweeps`"):
        plots.isi_sweep_figure({})
    with pytest.raises(ValueError, match="`sweeps`"):
        plots.fair_comparison_figure({})


def test_isi_to_digits_rounds_only_the_isi_columns():
    """Six significant digits of every column named "... ISI"; other columns, inf and 0 untouched."""
    frame = pd.DataFrame({"PD+ ISI": [21540225.5, 20778837.9046], "bounded stabilizing ISI": [85433.8955, 0.0],
                          "PD+ scale": [4.5027172, 1.0], "PD+ t_settle": [math.inf, 64.63216]})
    out = energy.isi_to_digits(frame)
    assert out["PD+ ISI"].tolist() == [21540200.0, 20778800.0]
    assert out["bounded stabilizing ISI"].tolist() == pytest.approx([85433.9, 0.0], rel=1e-15)
    assert out["PD+ scale"].tolist() == frame["PD+ scale"].tolist()
    assert out["PD+ t_settle"].tolist() == frame["PD+ t_settle"].tolist()
    assert frame["PD+ ISI"].iloc[0] == 21540225.5  # a copy
    assert energy.isi_to_digits(frame, 3)["PD+ ISI"].tolist() == [21500000.0, 20800000.0]
    with pytest.raises(ValueError, match="`digits`"):
        energy.isi_to_digits(frame, 0)

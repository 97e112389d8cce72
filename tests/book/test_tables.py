"""Tables 1 and 2 regenerated (omnitrack.book.tables): the frames, the readings they apply, the digits
and quadratures of the accuracy study, and the claims of section 4 on the tables."""
import numpy as np
import pandas as pd
import pytest

from omnitrack import CylindricalController, simulate
from omnitrack.book import ledger, paper, tables

SHORT = 10.0  # s: horizon of the quick comparisons


# ----------------------------------------------------------------------------- the tables
def test_table1_frame_has_the_published_values():
    """Source of the expected values: Table 1 of the paper (omnitrack.book.paper.TABLE1_PUBLISHED)."""
    t1 = tables.table1()
    assert list(t1.columns[:2]) == ["quantity", "controller"]
    assert {"quantity", "controller", "paper", "ours", "relative_deviation"} <= set(t1.columns)
    assert t1["paper"].tolist() == [20682479.0, 20744258.0]
    assert t1["controller"].tolist() == ["bounded", "pdplus"]
    np.testing.assert_allclose(t1["relative_deviation"], (t1["ours"] - t1["paper"]) / t1["paper"], rtol=0, atol=0)


def test_table1_ours_is_the_simulated_isi():
    """The bounded entry is the ISI of set-up fig5-7 (the simulation module's doctest value)."""
    t1 = tables.table1()
    assert t1.loc[0, "ours"] == pytest.approx(paper.SETUPS["fig5-7"].simulate(n_points=2).isi, rel=1e-12)
    assert t1.loc[0, "ours"] == pytest.approx(2.076628e+07, rel=1e-6)


def test_table2_frame_has_the_published_values():
    """Source: Table 2 of the paper (omnitrack.book.paper.TABLE2_PUBLISHED), in display order."""
    t2 = tables.table2()
    expected = [paper.TABLE2_PUBLISHED[c][q] for c, q in ledger.TABLE2_ENTRIES]
    assert t2["paper"].tolist() == expected
    assert t2["quantity"].tolist() == ["ISI", "RMSE(e)", "RMSE(e')"] * 2
    np.testing.assert_allclose(t2["relative_deviation"], t2["ours"] / t2["paper"] - 1.0, rtol=1e-12, atol=1e-15)


def test_table2_reading_is_applied():
    """Under the absolute reading at T = 50 s the indices equal a direct simulation's."""
    q0, dq0 = ledger.table2_initial_state("absolute")
    direct = simulate(CylindricalController((32.0, 32.0, 1.5), third="sin"), q0, dq0, 50.0, n_points=2)
    t2 = tables.table2(initial="absolute", t_final=50.0, third="sin")
    assert t2["ours"].iloc[3:].tolist() == pytest.approx([direct.isi, direct.rmse_e, direct.rmse_de], rel=1e-12)


def test_table2_positions_rmse_is_smaller():
    """Dropping the angle component can only lower RMSE(e); ISI is unchanged."""
    full = tables.table2(t_final=20.0)
    pos = tables.table2(t_final=20.0, rmse="positions")
    assert pos["ours"].iloc[0] == pytest.approx(full["ours"].iloc[0], rel=1e-12)
    assert pos["ours"].iloc[1] < full["ours"].iloc[1]


@pytest.mark.parametrize("kwargs, word", [({"rmse": "mean"}, "`rmse`"), ({"initial": "relative"}, "`reading`")])
def test_table2_rejects_unknown_readings(kwargs, word):
    with pytest.raises(ValueError, match=word):
        tables.table2(**kwargs)


# ----------------------------------------------------------------------------- digits, quadrature
@pytest.mark.parametrize("a, b, n", [(1.0, 1.0, 16), (123456.0, 123457.0, 5), (1.0, 2.0, 0),
                                     (9.99, 10.0, 0), (-1.5, 1.5, 0), (20766275.56, 20766275.57, 9)])
def test_agreeing_digits(a, b, n):
    assert tables.agreeing_digits(a, b) == n


def test_trapezoid_isi_converges_to_the_integrated_isi():
    """The trapezoid rule over sampled inputs converges to the solver-integrated ISI as dt -> 0
    (second order: the error drops by ~25x from dt = 0.05 to dt = 0.01)."""
    s = paper.SETUPS["fig5-7"]
    exact = simulate(s.controller, s.q_initial, s.dq_initial, SHORT, n_points=2).isi
    errors = [abs(tables.isi_trapezoid(s.controller, s.q_initial, s.dq_initial, SHORT, dt) - exact) / exact
              for dt in (0.1, 0.05, 0.01, 0.001)]
    assert errors == sorted(errors, reverse=True)
    assert errors[-1] < 1e-6
    assert errors[1] / errors[2] > 10


def test_trapezoid_rejects_a_grid_that_does_not_fit():
    s = paper.SETUPS["fig5-7"]
    with pytest.raises(ValueError, match="`t_final / dt`"):
        tables.isi_trapezoid(s.controller, s.q_initial, s.dq_initial, 1.0, 0.3)
    with pytest.raises(ValueError, match="`dt`"):
        tables.isi_trapezoid(s.controller, s.q_initial, s.dq_initial, 1.0, -0.1)


# ----------------------------------------------------------------------------- claims
def test_energy_split_adds_up():
    split = tables.energy_split()
    np.testing.assert_allclose(split.isi, [tables.table1().loc[0, "ours"], tables.table1().loc[1, "ours"]], rtol=1e-9)
    assert (split.stabilizing > 0).all() and (split.feedforward > 0).all()


def test_tracking_summary_rejects_unknown_setup():
    with pytest.raises(ValueError, match="`setup`"):
        tables.tracking_summary("fig99")


# ----------------------------------------------------------------------------- what the accuracy study supports
def test_convergence_text_prints_the_supported_digits():
    """Values to the agreeing digits, at most 10; agreement and changes beyond that as bounds."""
    frame = pd.DataFrame({"ours": [20766275.5620149, 8673578.70027558],
                          "ours_tight": [20766275.5746124, 8673578.70027837],
                          "agreeing_digits": [9, 12], "change": [-6.066e-10, -3.2e-13]})
    out = tables.convergence_text(frame)
    assert out["ours"].tolist() == ["20766275.6", "8673578.700"]
    assert out["ours_tight"].tolist() == ["20766275.6", "8673578.700"]
    assert out["agreeing_digits"].tolist() == ["9", "10 or more"]
    assert out["change"].tolist() == ["-6e-10", "below 1e-10"]
    assert frame["agreeing_digits"].tolist() == [9, 12]  # a copy
    with pytest.raises(ValueError, match="`max_digits`"):
        tables.convergence_text(frame, max_digits=0)


@pytest.fixture(scope="module")
def small_coarse():
    """The coarse study with few runs of the loose methods and one grid step (fast)."""
    return tables.coarse_study(dts=(0.1,), repeats=(6, 2))


def test_coarse_study_runs_the_loose_methods_several_times(small_coarse):
    c = small_coarse
    loose = c.method.isin(tables.LOOSE_METHODS)
    assert c[loose].runs.tolist() == [6, 2] * 4
    assert (c[~loose].runs == 1).all() and (c[~loose].sd_vs_paper == 0).all() and (c[~loose].se_distance == 0).all()
    np.testing.assert_allclose(c[~loose].distance, c[~loose].vs_paper.abs(), rtol=1e-12)
    # at rtol = 1e-3 the runs differ (the step sequence changes with rtol), by far less than 1 %
    dop = c[c.method == tables.LOOSE_METHODS[0]]
    assert (dop.sd_vs_converged > 0).any() and (dop.sd_vs_converged < 1e-2).all()
    # the mean distance from the paper is at least the distance of the mean
    assert (c[loose].distance >= c[loose].vs_paper.abs() - 1e-15).all()
    with pytest.raises(ValueError, match="`repeats`"):
        tables.coarse_study(repeats=(1, 2))


def test_coarse_text_shows_loose_methods_as_mean_and_spread(small_coarse):
    text = tables.coarse_text(small_coarse, "vs_converged")
    assert text.method.tolist()[:3] == ["converged", *tables.LOOSE_METHODS]
    assert text.iloc[0, 1] == "0.000"
    assert " ± " in text.iloc[1, 1] and len(text.iloc[1, 1].split(" ± ")[1].split(".")[1]) == 2
    with pytest.raises(ValueError, match="`column`"):
        tables.coarse_text(small_coarse, "value")


def _entry(rows):
    """A one-entry frame in the shape of coarse_study: (method, vs_paper, sd, distance, se, runs)."""
    return pd.DataFrame([("Table 1", "bounded", 1.0, m, v, s, d, e, n) for m, v, s, d, e, n in rows],
                        columns=["table", "controller", "paper", "method", "vs_paper", "sd_vs_paper", "distance",
                                 "se_distance", "runs"])


def test_closest_methods_decides_only_what_the_errors_separate():
    separated = _entry([("converged", 0.004, 0.0, 0.004, 0.0, 1), ("loose", 0.003, 0.001, 0.003, 1e-4, 300),
                        ("sampled", 0.0041, 0.0, 0.0041, 0.0, 1)])
    row = tables.closest_methods(separated).iloc[0]
    assert row.decided and row.methods == ("loose",) and row["vs_paper (%)"] == "0.30 ± 0.10"
    # within three standard errors: a tie, nearest first; a method another beats for certain is out
    tied = _entry([("converged", 0.00090, 0.0, 0.00090, 0.0, 1), ("loose", -0.0009, 0.0003, 0.00088, 1.6e-5, 300),
                   ("sampled", 0.00092, 0.0, 0.00092, 0.0, 1)])
    row = tables.closest_methods(tied).iloc[0]
    assert not row.decided and row.methods == ("loose", "converged")
    assert row.method == "loose or converged" and row["vs_paper (%)"] == "-0.09 ± 0.03; 0.090"
    with pytest.raises(ValueError, match="`errors`"):
        tables.closest_methods(tied, errors=0)

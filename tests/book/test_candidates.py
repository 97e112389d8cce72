"""The candidate search over Table 2's readings (omnitrack.book.candidates): an injected optimum is
found, the indices on the grid equal direct simulations, the order fractions are fractions."""
import math

import numpy as np
import pytest

from omnitrack import CylindricalController, simulate
from omnitrack.book import candidates, ledger


# ----------------------------------------------------------------------------- candidate search
@pytest.fixture(scope="module")
def small_runs():
    return candidates.table2_runs(initial=("absolute", "deviation"), thirds=("sin", "sin_half"), t_max=20.0, dt=0.05)


def test_candidate_search_finds_an_injected_optimum(small_runs):
    """Inject the values of one candidate as the 'published' ones: the search must rank it first
    with zero deviation on all six entries."""
    horizons = np.arange(10.0, 20.0 + 1e-9, 0.5)
    frame = candidates.table2_candidates(small_runs, horizons=horizons, rmse=("integral", "sampled"))
    target = frame[(frame.initial == "deviation") & (frame.third == "sin_half") & (frame["T"] == 15.0)
                   & (frame.rmse == "sampled")].iloc[0]
    injected = {c: {q: float(target[f"{c}_{q}"]) for q in ("isi", "rmse_e", "rmse_de")}
                for c in ("bounded", "cylindrical")}
    found = candidates.table2_candidates(small_runs, horizons=horizons, rmse=("integral", "sampled"),
                                         published=injected)
    best = found.iloc[0]
    assert (best.initial, best.third, best["T"], best.rmse) == ("deviation", "sin_half", 15.0, "sampled")
    assert best.worst == 0.0
    assert len(found) == 2 * 2 * 2 * horizons.size
    per_entry = candidates.best_per_entry(found)
    assert per_entry["deviation"].abs().max() == 0.0


def test_candidate_indices_match_direct_simulations(small_runs):
    """A candidate's integral indices equal those of a simulation to its horizon."""
    frame = candidates.table2_candidates(small_runs, horizons=[12.5], rmse=("integral",))
    row = frame[(frame.initial == "absolute") & (frame.third == "sin")].iloc[0]
    q0, dq0 = ledger.table2_initial_state("absolute")
    direct = simulate(CylindricalController((32.0, 32.0, 1.5), third="sin"), q0, dq0, 12.5, n_points=2)
    assert row.cylindrical_isi == pytest.approx(direct.isi, rel=1e-7)
    assert row.cylindrical_rmse_e == pytest.approx(direct.rmse_e, rel=1e-7)
    assert row.cylindrical_rmse_de == pytest.approx(direct.rmse_de, rel=1e-7)


def test_sampled_rmse_is_the_mean_over_samples(small_runs):
    """The 'sampled' variant is sqrt(mean ||e||^2) over t = 0, 0.1, ..., T (both ends included)."""
    frame = candidates.table2_candidates(small_runs, horizons=[11.0], rmse=("sampled",))
    row = frame[(frame.initial == "absolute") & (frame.third == "sin")].iloc[0]
    res = small_runs[("absolute", "bounded", None)]
    idx = np.flatnonzero(np.isclose(np.round(res.t / 0.1, 9) % 1, 0) & (res.t <= 11.0 + 1e-9))
    assert idx.size == 111
    expected = math.sqrt(np.mean(np.sum(res.e[idx] ** 2, axis=1)))
    assert row.bounded_rmse_e == pytest.approx(expected, rel=1e-12)


def test_candidates_reject_unknown_rmse(small_runs):
    with pytest.raises(ValueError, match="`rmse`"):
        candidates.table2_candidates(small_runs, rmse=("median",))


def test_order_fractions(small_runs):
    frame = candidates.table2_candidates(small_runs, horizons=[10.0, 20.0], rmse=("integral",))
    order = candidates.table2_order(frame)
    assert order["candidates"].sum() == len(frame)
    assert ((order[["isi_lower", "rmse_e_lower", "rmse_de_lower", "all_lower"]] >= 0)
            & (order[["isi_lower", "rmse_e_lower", "rmse_de_lower", "all_lower"]] <= 1)).all().all()

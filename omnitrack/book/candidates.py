r"""The candidate search over the readings of Table 2's set-up (chapter 10; its order fractions in chapter 09).

The paper prints Table 2's initial data but neither the horizon nor, readably, the angle term of
(4.10) nor the normalization of its RMSE. A candidate is a reading of the initial data
(:data:`omnitrack.book.ledger.INITIAL_READINGS`), a reading of the third component of (4.10), a
horizon T and an RMSE variant:

- :func:`table2_runs` simulates each controller once per reading on a dense grid, with running
  integrals, so that one run gives the indices at every horizon of the grid;
- :func:`table2_candidates` computes the six entries of Table 2 for every candidate and ranks the
  candidates by their deviation from the published values; :func:`best_per_entry` and
  :func:`matching_horizon` look at the entries one by one;
- :func:`table2_order`: how often the bounded controller beats the cylindrical one, per group of
  candidates (the paper's claim on Table 2, chapter 09).

The search settles :data:`omnitrack.book.ledger.TABLE2_READING`.

This module imports pandas; it is imported explicitly (``from omnitrack.book import candidates``),
never by ``import omnitrack``.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from . import paper
from ..simulation import simulate
from .ledger import INITIAL_READINGS, QUANTITY_LABELS, TABLE2_ENTRIES, grid_intervals, table2_initial_state

__all__ = ["table2_runs", "table2_candidates", "best_per_entry", "matching_horizon", "table2_order"]

_RMSE_VARIANTS = ("integral", "positions", "sampled", "sampled_positions")


def table2_runs(initial: Sequence[str] = ("absolute", "deviation"),
                thirds: Sequence[str] = ("sin", "sin_half", "two_sin_half"),
                t_max: float = 120.0, dt: float = 0.01):
    """Simulate every controller of Table 2 once per reading, on a dense grid up to ``t_max``.

    One run with running integrals (:attr:`omnitrack.simulation.SimulationResult.running`) on a
    grid of step ``dt`` gives the indices at every horizon of the grid at once.

    Returns
    -------
    dict
        ``{(initial, controller, third): SimulationResult}`` with ``third = None`` for the bounded
        controller (it has no third-component reading).
    """
    n = grid_intervals(t_max, dt)
    t_eval = np.linspace(0.0, t_max, n + 1)
    runs = {}
    for reading in initial:
        q_initial, dq_initial = table2_initial_state(reading)
        runs[(reading, "bounded", None)] = simulate(paper.table2_controllers("sin")["bounded"], q_initial, dq_initial,
                                                    t_max, t_eval=t_eval)
        for third in thirds:
            controller = paper.table2_controllers(third)["cylindrical"]
            runs[(reading, "cylindrical", third)] = simulate(controller, q_initial, dq_initial, t_max, t_eval=t_eval)
    return runs


def _indices_on_grid(result, horizons, rmse, sample_dt) -> dict:
    """ISI, RMSE(e), RMSE(e') at each horizon (on the result's grid) under an RMSE variant."""
    t = result.t
    index = np.searchsorted(t, np.asarray(horizons) - 1e-9 * t[-1])
    if np.any(np.abs(t[np.minimum(index, t.size - 1)] - horizons) > 1e-9 * t[-1]):
        raise ValueError("every horizon must lie on the grid of the runs.")
    T = t[index]
    out = {"isi": result.running[index, 0]}
    if rmse == "integral":
        out["rmse_e"] = np.sqrt(result.running[index, 1] / T)
        out["rmse_de"] = np.sqrt(result.running[index, 2] / T)
        return out
    comps = slice(0, 2) if rmse.endswith("positions") else slice(0, 3)
    e2 = np.sum(result.e[:, comps] ** 2, axis=1)
    de2 = np.sum(result.de[:, comps] ** 2, axis=1)
    if rmse == "positions":
        from scipy.integrate import cumulative_trapezoid
        ce = cumulative_trapezoid(e2, t, initial=0.0)
        cde = cumulative_trapezoid(de2, t, initial=0.0)
        out["rmse_e"] = np.sqrt(ce[index] / T)
        out["rmse_de"] = np.sqrt(cde[index] / T)
        return out
    # sampled means: every sample_dt from 0 to T inclusive, mean over the samples
    stride = grid_intervals(sample_dt, t[1] - t[0]) if t.size > 1 else 1
    ce = np.cumsum(e2[::stride])
    cde = np.cumsum(de2[::stride])
    k = index // stride
    out["rmse_e"] = np.sqrt(ce[k] / (k + 1))
    out["rmse_de"] = np.sqrt(cde[k] / (k + 1))
    return out


def table2_candidates(runs: dict | None = None, horizons=None,
                      rmse: Sequence[str] = _RMSE_VARIANTS, sample_dt: float = 0.1,
                      published: dict | None = None) -> pd.DataFrame:
    r"""Every candidate reading of Table 2's set-up against every published entry.

    A candidate is a reading of the initial data, a reading of the third component of (4.10),
    a horizon T and an RMSE variant. For each, the six entries of Table 2 are computed and
    compared with the published ones.

    RMSE variants: ``"integral"`` (:math:`\sqrt{\frac1T\int_0^T\|x\|^2}`, all three
    components, integrated by the solver), ``"positions"`` (the same over the two position
    components, trapezoid rule on the runs' grid), ``"sampled"`` and ``"sampled_positions"``
    (the mean of :math:`\|x\|^2` over samples every ``sample_dt`` from 0 to T inclusive, then the
    root).

    Parameters
    ----------
    runs : dict, optional
        The output of :func:`table2_runs` (computed with its defaults if not given).
    horizons : array_like, optional
        Horizons T, on the runs' grid; default every 0.5 s from 10 to the runs' end.
    rmse : sequence of str
        RMSE variants to include.
    sample_dt : float
        Sampling step of the ``"sampled"`` variants (a multiple of the runs' grid step).
    published : dict, optional
        Values to compare with, shaped like :data:`omnitrack.book.paper.TABLE2_PUBLISHED` (the
        default); the tests inject known values here.

    Returns
    -------
    pandas.DataFrame
        One row per candidate: ``initial, third, T, rmse``, the six values (columns
        ``bounded_isi`` ... ``cylindrical_rmse_de``), their relative deviations (``dev_`` +
        the same names), ``worst`` (the largest absolute relative deviation), ``rms`` (root mean
        square of the six) and ``order_ok`` (the bounded controller lower than the cylindrical
        one in all three indices, as in the paper's table), sorted by ``worst``.
    """
    if runs is None:
        runs = table2_runs()
    published = paper.TABLE2_PUBLISHED if published is None else published
    for variant in rmse:
        if variant not in _RMSE_VARIANTS:
            raise ValueError(f"`rmse` entries must be among {', '.join(_RMSE_VARIANTS)}, got {variant!r}.")
    t_end = min(r.t[-1] for r in runs.values())
    if horizons is None:
        horizons = np.arange(10.0, t_end + 1e-9, 0.5)
    horizons = np.asarray(horizons, dtype=float)
    if horizons.ndim != 1 or horizons.size == 0 or not np.all(np.isfinite(horizons) & (horizons > 0)):
        raise ValueError(f"`horizons` must be a non-empty sequence of positive finite times, got {horizons!r}.")
    readings = sorted({k[0] for k in runs}, key=INITIAL_READINGS.index)
    thirds = [k[2] for k in runs if k[1] == "cylindrical" and k[0] == readings[0]]
    frames = []
    for reading in readings:
        for variant in rmse:
            bounded = _indices_on_grid(runs[(reading, "bounded", None)], horizons, variant, sample_dt)
            for third in thirds:
                cyl = _indices_on_grid(runs[(reading, "cylindrical", third)], horizons, variant, sample_dt)
                data = {"initial": reading, "third": third, "T": horizons, "rmse": variant}
                for controller, values in (("bounded", bounded), ("cylindrical", cyl)):
                    for quantity in ("isi", "rmse_e", "rmse_de"):
                        data[f"{controller}_{quantity}"] = values[quantity]
                frames.append(pd.DataFrame(data))
    frame = pd.concat(frames, ignore_index=True)
    devs = []
    for controller, quantity in TABLE2_ENTRIES:
        name = f"{controller}_{quantity}"
        target = published[controller][quantity]
        frame[f"dev_{name}"] = (frame[name] - target) / target
        devs.append(f"dev_{name}")
    frame["worst"] = frame[devs].abs().max(axis=1)
    frame["rms"] = np.sqrt((frame[devs] ** 2).mean(axis=1))
    frame["order_ok"] = np.all([frame[f"bounded_{q}"] < frame[f"cylindrical_{q}"]
                                for q in ("isi", "rmse_e", "rmse_de")], axis=0)
    return frame.sort_values(["worst", "rms"], kind="stable").reset_index(drop=True)


def best_per_entry(candidates: pd.DataFrame) -> pd.DataFrame:
    """For each published entry of Table 2, the candidate that comes closest to it alone.

    Returns
    -------
    pandas.DataFrame
        One row per entry: ``controller, quantity, paper, closest`` (the value), ``deviation``
        and the candidate (``initial, third, T, rmse``).
    """
    rows = []
    for controller, quantity in TABLE2_ENTRIES:
        dev = f"dev_{controller}_{quantity}"
        k = candidates[dev].abs().idxmin()
        row = candidates.loc[k]
        rows.append((controller, QUANTITY_LABELS[quantity], paper.TABLE2_PUBLISHED[controller][quantity],
                     row[f"{controller}_{quantity}"], row[dev], row["initial"], row["third"], row["T"],
                     row["rmse"]))
    return pd.DataFrame(rows, columns=["controller", "quantity", "paper", "closest", "deviation",
                                       "initial", "third", "T", "rmse"])


def matching_horizon(result, value: float, column: int = 0) -> float:
    """The horizon at which a running integral of ``result`` reaches ``value``.

    Parameters
    ----------
    result : SimulationResult
        A run with a dense output grid (see :func:`table2_runs`).
    value : float
        Target, e.g. a published ISI.
    column : int
        Column of :attr:`omnitrack.simulation.SimulationResult.running` (0: ISI).

    Returns
    -------
    float
        Linear interpolation on the grid (the running integral is increasing); NaN if the
        target is not reached.

    Examples
    --------
    >>> runs = table2_runs(initial=("absolute",), thirds=(), t_max=60.0, dt=0.5)
    >>> round(matching_horizon(runs[("absolute", "bounded", None)], 8655024.7), 1)
    49.9
    """
    running = result.running[:, column]
    if value > running[-1] or value < running[0]:
        return math.nan
    return float(np.interp(value, running, result.t))


def table2_order(candidates: pd.DataFrame, by: Sequence[str] = ("initial", "third")) -> pd.DataFrame:
    """How often the bounded controller beats the cylindrical one on each index of Table 2.

    Parameters
    ----------
    candidates : pandas.DataFrame
        The output of :func:`table2_candidates` (or a selection of its rows).
    by : sequence of str
        Columns to group the candidates by.

    Returns
    -------
    pandas.DataFrame
        Per group: the number of candidates and the fraction of them in which the bounded
        controller's ISI, RMSE(e), RMSE(e') are lower (``isi_lower``, ``rmse_e_lower``,
        ``rmse_de_lower``) and in which all three are (``all_lower``).
    """
    frame = candidates.copy()
    for q in ("isi", "rmse_e", "rmse_de"):
        frame[f"{q}_lower"] = frame[f"bounded_{q}"] < frame[f"cylindrical_{q}"]
    frame["all_lower"] = frame[["isi_lower", "rmse_e_lower", "rmse_de_lower"]].all(axis=1)
    grouped = frame.groupby(list(by), sort=True)
    out = grouped[["isi_lower", "rmse_e_lower", "rmse_de_lower", "all_lower"]].mean()
    out.insert(0, "candidates", grouped.size())
    return out.reset_index()

r"""Tables 1 and 2 of the paper regenerated, and the computations of the reproduction ledger.

The performance indices of section 4 are

.. math::

    \mathrm{ISI} = \int_0^T \|U(t)\|^2\,dt, \qquad
    \mathrm{RMSE}(x) = \Big(\frac1T \int_0^T \|x(t)\|^2\,dt\Big)^{1/2},

with :math:`U = P^{-1}(q_3)\,(U^{(0)} + U^{(2)})` the wheel inputs of (3.16)-(3.17), (4.7) or
(4.9)-(4.10). :func:`table1` and :func:`table2` put the published values beside omnitrack's
(default, converged tolerances). The other functions are the studies behind the book's chapters
on the tables, the claims of section 4 and the reproduction ledger:

- :func:`convergence_study` and :func:`coarse_study`: how accurate our numbers are, and what
  coarse computations (loose tolerances, trapezoid rules on sampled inputs, fixed-step solvers)
  give instead;
- :func:`table2_candidates`: the systematic search over the readings of Table 2's set-up;
- :func:`ledger_simulate` and :func:`fixed_step_simulate`: a small, independent, **ledger-only**
  right-hand side of the closed loop written from the public parameters and the reference, used
  for variants the package does not offer (the feedforward with the reference angle, another
  inertia :math:`I_s`, readings of (4.10) beyond the package's) and for solvers other than the
  compiled DOP853 (an ode45-like Dormand-Prince 5(4), fixed-step RK4 and Euler).

This module imports pandas; it is imported explicitly (``import omnitrack.book.reproduction``), never
by ``import omnitrack``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from . import figure_runs, paper
from .._validation import positive_float
from ..controllers import (BoundedController, CylindricalController, PDPlusController,
                          UnboundedController)
from ..parameters import RobotParameters
from ..reference import HarmonicReference
from ..simulation import simulate

__all__ = ["table1", "table2", "TABLE2_READING", "TABLE2_ENTRIES", "agreeing_digits",
           "convergence_study", "coarse_study", "isi_trapezoid", "table2_initial_state",
           "table2_runs", "table2_candidates", "best_per_entry", "LEDGER_THIRD_READINGS",
           "LedgerRun", "ledger_simulate", "fixed_step_simulate", "table1_variant",
           "table2_variant", "generalized_force_isi", "damping_candidates", "inertia_candidates",
           "tracking_summary", "energy_split", "table2_order", "matching_horizon",
           "table2_rmse_components", "rmse_normalizations", "pdplus_initial_candidates",
           "sign_convention_check", "presentable", "coarse_pivot", "closest_methods",
           "compare_controllers", "third_readings_table"]

#: The book's reading of the set-up behind Table 2, settled by the ledger's candidate search
#: (:func:`table2_candidates`): the printed initial data are the initial state itself, the
#: horizon is 50 s, the third component of (4.10) is :math:`-\gamma_3 \sin(e_3/2)`, and RMSE is
#: the integral over all three components with ``1/T``.
TABLE2_READING = {"initial": "absolute", "t_final": 50.0, "third": "sin_half", "rmse": "integral"}

#: The six published entries of Table 2 in display order: (controller, quantity).
TABLE2_ENTRIES = tuple((c, k) for c in ("bounded", "cylindrical") for k in ("isi", "rmse_e", "rmse_de"))

_TABLE1_LABELS = {"bounded": "bounded (3.16)-(3.17), gains (4.5)",
                  "pdplus": "PD+ (4.7), gains (4.8)"}
_TABLE1_SETUPS = {"bounded": "fig5-7", "pdplus": "fig11-12"}
_TABLE2_LABELS = {"bounded": "bounded (3.16)-(3.17), gains (4.5)",
                  "cylindrical": "cylindrical (4.9)-(4.10), gains (4.5)"}
_QUANTITY_LABELS = {"isi": "ISI", "rmse_e": "RMSE(e)", "rmse_de": "RMSE(e')"}
_INITIAL_READINGS = ("absolute", "deviation", "absolute_position", "absolute_velocity")
_RMSE_VARIANTS = ("integral", "positions", "sampled", "sampled_positions")


# =========================================================================== the tables
def _frame(rows) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=["quantity", "controller", "description", "paper", "ours"])
    frame["relative_deviation"] = (frame["ours"] - frame["paper"]) / frame["paper"]
    return frame


def table1(**options) -> pd.DataFrame:
    r"""Table 1 of the paper: the ISI of the bounded controller and of PD+ over T = 120 s.

    Both runs start from the initial state (4.6), :math:`q(0) = (101, -98, -2.21)`,
    :math:`\dot q(0) = (25, -15, 20)`: the bounded controller (3.16)-(3.17) with the gains (4.5)
    (set-up ``"fig5-7"`` of :data:`omnitrack.book.paper.SETUPS`) and PD+ (4.7) with the gains (4.8)
    (set-up ``"fig11-12"``; the paper does not print which initial state it used).

    Parameters
    ----------
    **options
        Passed on to :func:`omnitrack.simulation.simulate` (e.g. ``rtol``, ``atol``); by default
        omnitrack's converged tolerances.

    Returns
    -------
    pandas.DataFrame
        One row per published entry, columns ``quantity, controller, description, paper, ours,
        relative_deviation`` with ``relative_deviation = (ours - paper) / paper``.

    Examples
    --------
    >>> t1 = table1()
    >>> t1[["controller", "paper"]].values.tolist()
    [['bounded', 20682479.0], ['pdplus', 20744258.0]]
    >>> t1["relative_deviation"].round(4).tolist()
    [0.0041, 0.0017]
    """
    options.setdefault("n_points", 2)
    rows = []
    for key, setup in _TABLE1_SETUPS.items():
        result = paper.SETUPS[setup].simulate(**options)
        rows.append(("ISI", key, _TABLE1_LABELS[key], paper.TABLE1_PUBLISHED[key], result.isi))
    return _frame(rows)


def _reading(initial, t_final, third, rmse) -> dict:
    reading = dict(TABLE2_READING)
    for name, value in (("initial", initial), ("t_final", t_final), ("third", third), ("rmse", rmse)):
        if value is not None:
            reading[name] = value
    if reading["rmse"] not in ("integral", "positions"):
        raise ValueError(f"`rmse` must be 'integral' or 'positions', got {reading['rmse']!r}.")
    return reading


def table2(initial: str | None = None, t_final: float | None = None, third: str | None = None,
           rmse: str | None = None, **options) -> pd.DataFrame:
    r"""Table 2 of the paper: ISI, RMSE(e), RMSE(e') of the bounded and the cylindrical controller.

    Both controllers use the gains (4.5). The paper prints the initial data
    :math:`(10, -10, -3)`, :math:`(5, -5, 3)` but neither the horizon nor, readably, the
    argument of the sine in (4.10); the defaults are the book's reading :data:`TABLE2_READING`,
    which the reproduction ledger settles.

    Parameters
    ----------
    initial : str, optional
        What the printed data are, see :func:`table2_initial_state`.
    t_final : float, optional
        Horizon T, s.
    third : {"sin", "sin_half", "two_sin_half"}, optional
        Reading of the third component of (4.10) (see
        :class:`omnitrack.controllers.CylindricalController`).
    rmse : {"integral", "positions"}, optional
        ``"integral"``: :math:`(\frac1T\int_0^T\|x\|^2dt)^{1/2}` over all three components;
        ``"positions"``: the same over the two position components only (trapezoid rule on a
        grid of 2 ms).
    **options
        Passed on to :func:`omnitrack.simulation.simulate`.

    Returns
    -------
    pandas.DataFrame
        Six rows (three quantities for each controller), columns ``quantity, controller,
        description, paper, ours, relative_deviation``.

    Examples
    --------
    >>> t2 = table2()
    >>> t2[["quantity", "controller", "paper"]].values.tolist()[:3]
    [['ISI', 'bounded', 8655024.7], ['RMSE(e)', 'bounded', 28.72], ["RMSE(e')", 'bounded', 6.48]]
    """
    reading = _reading(initial, t_final, third, rmse)
    q_initial, dq_initial = table2_initial_state(reading["initial"])
    T = float(reading["t_final"])
    rows = []
    for key, controller in paper.table2_controllers(reading["third"]).items():
        if reading["rmse"] == "integral":
            result = simulate(controller, q_initial, dq_initial, T, n_points=2, **options)
            values = {"isi": result.isi, "rmse_e": result.rmse_e, "rmse_de": result.rmse_de}
        else:
            result = simulate(controller, q_initial, dq_initial, T, n_points=int(round(T / 0.002)) + 1, **options)
            values = {"isi": result.isi,
                      "rmse_e": math.sqrt(np.trapezoid(np.sum(result.e[:, :2] ** 2, axis=1), result.t) / T),
                      "rmse_de": math.sqrt(np.trapezoid(np.sum(result.de[:, :2] ** 2, axis=1), result.t) / T)}
        for quantity in ("isi", "rmse_e", "rmse_de"):
            rows.append((_QUANTITY_LABELS[quantity], key, _TABLE2_LABELS[key],
                         paper.TABLE2_PUBLISHED[key][quantity], values[quantity]))
    return _frame(rows)


def table2_initial_state(reading: str = "absolute"):
    r"""Initial ``(q_initial, dq_initial)`` of Table 2 under a reading of its printed "initial deviations".

    The paper prints :math:`e(0) = (10, -10, -3)`, :math:`\dot e(0) = (5, -5, 3)`
    (:data:`omnitrack.book.paper.TABLE2_INITIAL_DATA`).

    Parameters
    ----------
    reading : {"absolute", "deviation", "absolute_position", "absolute_velocity"}
        ``"absolute"``: the printed numbers are :math:`q(0)`, :math:`\dot q(0)` themselves;
        ``"deviation"``: :math:`q(0) = q^{(0)}(0) + e(0)`, :math:`\dot q(0) = \dot q^{(0)}(0) + \dot e(0)`
        (what the words say); ``"absolute_position"``: :math:`q(0)` absolute, the rate a
        deviation; ``"absolute_velocity"``: the converse.

    Returns
    -------
    tuple of two ndarrays of shape (3,)

    Examples
    --------
    >>> q_initial, dq_initial = table2_initial_state("absolute_position")
    >>> q_initial.tolist(), dq_initial.tolist()
    ([10.0, -10.0, -3.0], [5.0, 25.0, 13.0])
    """
    if reading not in _INITIAL_READINGS:
        raise ValueError(f"`reading` must be one of {', '.join(_INITIAL_READINGS)}, got {reading!r}.")
    if reading in ("absolute", "deviation"):
        q_initial, dq_initial = paper.table2_initial_state(reading)
        return np.array(q_initial, dtype=float), np.array(dq_initial, dtype=float)
    q_abs, dq_abs = paper.table2_initial_state("absolute")
    q_dev, dq_dev = paper.table2_initial_state("deviation")
    if reading == "absolute_position":
        return np.array(q_abs, dtype=float), np.array(dq_dev, dtype=float)
    return np.array(q_dev, dtype=float), np.array(dq_abs, dtype=float)


# =========================================================================== accuracy of the numbers
def agreeing_digits(value: float, reference: float) -> int:
    """Number of leading significant decimal digits in which ``value`` and ``reference`` agree.

    Both are written in scientific notation with 16 significant digits and compared digit by
    digit; a differing exponent gives 0.

    Examples
    --------
    >>> agreeing_digits(20766275.56, 20766275.57)
    9
    >>> agreeing_digits(1.0, 2.0)
    0
    """
    a, b = f"{abs(float(value)):.15e}", f"{abs(float(reference)):.15e}"
    if (value < 0) != (reference < 0) or a[-4:] != b[-4:]:
        return 0
    digits_a, digits_b = a[:17].replace(".", ""), b[:17].replace(".", "")
    count = 0
    for x, y in zip(digits_a, digits_b):
        if x != y:
            break
        count += 1
    return count


def _table_values(rtol, atol) -> list:
    """Every published entry of Tables 1 and 2 at the given tolerances: (table, controller, quantity, paper, ours)."""
    out = []
    for row in table1(rtol=rtol, atol=atol).itertuples():
        out.append(("Table 1", row.controller, row.quantity, row.paper, row.ours))
    for row in table2(rtol=rtol, atol=atol).itertuples():
        out.append(("Table 2", row.controller, row.quantity, row.paper, row.ours))
    return out


def convergence_study(tight: float = 1e-12) -> pd.DataFrame:
    """Every published entry at omnitrack's default tolerances and at ``rtol = atol = tight``.

    Parameters
    ----------
    tight : float
        The tighter tolerance (both ``rtol`` and ``atol``).

    Returns
    -------
    pandas.DataFrame
        Columns ``table, controller, quantity, paper, ours, ours_tight, agreeing_digits,
        change`` where ``change = (ours - ours_tight) / ours_tight``.
    """
    from ..simulation import DEFAULT_ATOL, DEFAULT_RTOL

    base = _table_values(DEFAULT_RTOL, DEFAULT_ATOL)
    fine = _table_values(tight, tight)
    rows = [(t, c, k, p, v, w, agreeing_digits(v, w), (v - w) / w)
            for (t, c, k, p, v), (_, _, _, _, w) in zip(base, fine)]
    return pd.DataFrame(rows, columns=["table", "controller", "quantity", "paper", "ours", "ours_tight",
                                       "agreeing_digits", "change"])


def isi_trapezoid(controller, q_initial, dq_initial, t_final: float, dt: float, **options) -> float:
    r"""ISI as a trapezoid rule over :math:`\|U\|^2` sampled every ``dt`` from a converged solution.

    The solution is omnitrack's (:func:`omnitrack.simulation.simulate`, dense output at the
    grid); only the quadrature is coarse.

    Parameters
    ----------
    controller : controller
    q_initial, dq_initial : array_like, shape (3,)
    t_final : float
    dt : float
        Sampling step; ``t_final / dt`` must be an integer (to 1e-9).
    **options
        Passed on to :func:`omnitrack.simulation.simulate`.

    Examples
    --------
    >>> from omnitrack.book.paper import SETUPS
    >>> s = SETUPS["fig5-7"]
    >>> exact = s.simulate(n_points=2).isi
    >>> coarse = isi_trapezoid(s.controller, s.q_initial, s.dq_initial, 120.0, 0.001)
    >>> bool(abs(coarse - exact) < 1e-5 * exact)
    True
    """
    n = _grid_intervals(t_final, dt)
    result = simulate(controller, q_initial, dq_initial, t_final, n_points=n + 1, **options)
    return float(np.trapezoid(np.sum(result.U ** 2, axis=1), result.t))


def _grid_intervals(t_final, dt) -> int:
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"`dt` must be a positive number, got {dt!r}.")
    n = t_final / dt
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise ValueError(f"`t_final / dt` must be an integer, got {t_final!r} / {dt!r}.")
    return int(round(n))


def _isi_entries(third: str | None = None, initial: str | None = None, t_final: float | None = None):
    """(table, controller key, controller, q_initial, dq_initial, T, published ISI) of the four ISI entries."""
    reading = _reading(initial, t_final, third, None)
    out = []
    for key, setup in _TABLE1_SETUPS.items():
        s = paper.SETUPS[setup]
        out.append(("Table 1", key, s.controller, np.array(s.q_initial), np.array(s.dq_initial), s.t_final,
                    paper.TABLE1_PUBLISHED[key]))
    q_initial, dq_initial = table2_initial_state(reading["initial"])
    for key, controller in paper.table2_controllers(reading["third"]).items():
        out.append(("Table 2", key, controller, q_initial, dq_initial, float(reading["t_final"]),
                    paper.TABLE2_PUBLISHED[key]["isi"]))
    return out


def coarse_study(dts: Sequence[float] = (0.01, 0.05, 0.1)) -> pd.DataFrame:
    r"""The four published ISI values against coarse ways of computing them.

    Methods (one row each, for every ISI entry of Tables 1 and 2, the latter under
    :data:`TABLE2_READING`):

    - ``converged``: omnitrack at its default tolerances (integrated index);
    - ``DOP853 rtol=1e-3 atol=1e-6``: :func:`omnitrack.simulation.simulate` at scipy
      ``solve_ivp``'s default tolerances (integrated index);
    - ``ode45-like``: a Dormand-Prince 5(4) solution (scipy's ``RK45``, the method of MATLAB's
      ode45) at ode45's default tolerances rtol = 1e-3, atol = 1e-6, output refined 4 times per
      step as ode45 does, ISI by the trapezoid rule over that output (:func:`ledger_simulate`);
    - ``trapezoid dt``: :math:`\|U\|^2` of the converged solution sampled every ``dt``
      (:func:`isi_trapezoid`);
    - ``RK4 dt`` and ``Euler dt``: a fixed-step solution with step ``dt`` and the trapezoid rule
      over its grid (:func:`fixed_step_simulate`).

    Parameters
    ----------
    dts : sequence of float
        Grid steps of the sampled and fixed-step methods, s.

    Returns
    -------
    pandas.DataFrame
        Columns ``method, table, controller, paper, converged, value, vs_converged, vs_paper``
        (relative deviations of ``value`` from the converged value and from the paper's).
    """
    rows = []
    for table, key, controller, q_initial, dq_initial, T, published in _isi_entries():
        exact = simulate(controller, q_initial, dq_initial, T, n_points=2).isi

        def add(method, value):
            rows.append((method, table, key, published, exact, value, (value - exact) / exact,
                         (value - published) / published))

        add("converged", exact)
        add("DOP853 rtol=1e-3 atol=1e-6", simulate(controller, q_initial, dq_initial, T, n_points=2,
                                                   rtol=1e-3, atol=1e-6).isi)
        add("ode45-like (RK45 rtol=1e-3 atol=1e-6, refine 4)",
            ledger_simulate(controller, q_initial, dq_initial, T, method="RK45", rtol=1e-3, atol=1e-6,
                            refine=4).isi_trapezoid)
        for dt in dts:
            add(f"trapezoid of sampled U, dt={dt:g}", isi_trapezoid(controller, q_initial, dq_initial, T, dt))
        for dt in dts:
            add(f"RK4 dt={dt:g}, trapezoid", fixed_step_simulate(controller, q_initial, dq_initial, T, dt).isi_trapezoid)
        for dt in dts:
            try:
                value = fixed_step_simulate(controller, q_initial, dq_initial, T, dt, method="Euler").isi_trapezoid
            except FloatingPointError:
                value = math.inf
            add(f"Euler dt={dt:g}, trapezoid", value)
    return pd.DataFrame(rows, columns=["method", "table", "controller", "paper", "converged", "value",
                                       "vs_converged", "vs_paper"])


# =========================================================================== Table 2: candidates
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
    n = _grid_intervals(t_max, dt)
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
    stride = _grid_intervals(sample_dt, t[1] - t[0]) if t.size > 1 else 1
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
    readings = sorted({k[0] for k in runs}, key=_INITIAL_READINGS.index)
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
        rows.append((controller, _QUANTITY_LABELS[quantity], paper.TABLE2_PUBLISHED[controller][quantity],
                     row[f"{controller}_{quantity}"], row[dev], row["initial"], row["third"], row["T"],
                     row["rmse"]))
    return pd.DataFrame(rows, columns=["controller", "quantity", "paper", "closest", "deviation",
                                       "initial", "third", "T", "rmse"])


# =========================================================================== ledger-only model
#: Readings of the third component of (4.10) available to the ledger-only model: the package's
#: three and ``"half_sin"``, :math:`\tfrac12 \sin e_3` (the "2" of the OCR as a denominator of
#: the whole term).
LEDGER_THIRD_READINGS = {
    "sin": lambda e: math.sin(e),
    "sin_half": lambda e: math.sin(0.5 * e),
    "two_sin_half": lambda e: 2.0 * math.sin(0.5 * e),
    "half_sin": lambda e: 0.5 * math.sin(e),
}


@dataclasses.dataclass(frozen=True)
class LedgerRun:
    """A run of the ledger-only model (:func:`ledger_simulate`, :func:`fixed_step_simulate`).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Output times (for ``refine``, the ode45-like output; for a fixed step, the grid).
    y : ndarray, shape (n, 10)
        ``q, q'`` and the running integrals of ``||U||^2, ||e||^2, ||e'||^2, ||U0 + U1 + U2||^2``.
    integrands : ndarray, shape (n, 4)
        The four integrands at the output times.
    e, de : ndarray, shape (n, 3)
        Tracking errors at the output times.
    method : str
    nfev : int
    """

    t: np.ndarray
    y: np.ndarray
    integrands: np.ndarray
    e: np.ndarray
    de: np.ndarray
    method: str
    nfev: int

    @property
    def t_final(self) -> float:
        return float(self.t[-1])

    @property
    def isi(self) -> float:
        """ISI integrated with the solution (the solver's own quadrature)."""
        return float(self.y[-1, 6])

    @property
    def rmse_e(self) -> float:
        return math.sqrt(self.y[-1, 7] / self.t_final)

    @property
    def rmse_de(self) -> float:
        return math.sqrt(self.y[-1, 8] / self.t_final)

    @property
    def isi_force(self) -> float:
        r""":math:`\int_0^T \|U^{(0)} + U^{(1)} + U^{(2)}\|^2 dt`, the generalized force instead of the wheel inputs."""
        return float(self.y[-1, 9])

    @property
    def isi_trapezoid(self) -> float:
        """ISI as the trapezoid rule over the output times."""
        return float(np.trapezoid(self.integrands[:, 0], self.t))

    @property
    def rmse_e_sampled(self) -> float:
        """RMSE(e) as the root of the mean of ``||e||^2`` over the output times."""
        return math.sqrt(float(np.mean(self.integrands[:, 1])))

    @property
    def rmse_de_sampled(self) -> float:
        """RMSE(e') as the root of the mean of ``||e'||^2`` over the output times."""
        return math.sqrt(float(np.mean(self.integrands[:, 2])))


def _ledger_rhs(controller, params: RobotParameters, reference: HarmonicReference,
                feedforward: str, third: str | None, Is: float | None):
    """The closed loop (2.6) with its controller, as a scalar Python right-hand side.

    Written from the public parameters (:class:`omnitrack.parameters.RobotParameters`) and the
    fields of :class:`omnitrack.reference.HarmonicReference`, independently of the package's
    kernels. ``feedforward="reference"`` evaluates A and B of (3.2) at the reference angle.
    """
    if feedforward not in ("actual", "reference"):
        raise ValueError(f"`feedforward` must be 'actual' or 'reference', got {feedforward!r}.")
    if not isinstance(reference, HarmonicReference):
        raise TypeError(f"`reference` must be a HarmonicReference, got {reference!r}.")
    m, m2, m0d, alpha, h, a = params.m, params.m2, params.m0d, params.alpha, params.h, params.a
    Is = params.Is if Is is None else float(Is)
    if not (math.isfinite(Is) and Is > m0d * m0d / m):
        raise ValueError(f"`Is` must exceed (m0 d)^2 / m = {m0d * m0d / m:.6g} (A positive definite), got {Is!r}.")
    pivot = Is - m0d * m0d / m
    ref = [tuple(getattr(reference, f)[i] for f in ("offset", "rate", "amplitude", "frequency", "phase"))
           for i in range(3)]
    gamma = controller.gamma
    mu = controller.mu if isinstance(controller, UnboundedController) else (0.0, 0.0, 0.0)
    if isinstance(controller, (PDPlusController, UnboundedController)):
        pos = (lambda e: e,) * 3
    elif isinstance(controller, BoundedController):
        pos = (math.atan,) * 3
    elif isinstance(controller, CylindricalController):
        key = controller.third if third is None else third
        if key not in LEDGER_THIRD_READINGS:
            raise ValueError(f"`third` must be one of {', '.join(LEDGER_THIRD_READINGS)}, got {key!r}.")
        pos = (math.atan, math.atan, LEDGER_THIRD_READINGS[key])
    else:
        raise TypeError(f"`controller` must be one of omnitrack's controllers, got {controller!r}.")
    if third is not None and not isinstance(controller, CylindricalController):
        raise ValueError("`third` applies to a CylindricalController only.")
    g1, g2, g3 = gamma
    mu1, mu2, mu3 = mu
    p1, p2, p3 = pos
    two_a2h = 2.0 * a * a * h
    three_a2 = 3.0 * a * a
    sin, cos = math.sin, math.cos
    use_reference_angle = feedforward == "reference"

    def rhs(t, y):
        rq = []
        for off, rate, amp, freq, phase in ref:
            arg = freq * t + phase
            cs, sn = cos(arg), sin(arg)
            rq.append((off + rate * t + amp * cs, rate - amp * freq * sn, -amp * freq * freq * cs))
        (r1, dr1, ddr1), (r2, dr2, ddr2), (r3, dr3, ddr3) = rq
        q1, q2, q3, dq1, dq2, dq3 = y.tolist()[:6] if isinstance(y, np.ndarray) else y[:6]
        e1, e2, e3 = q1 - r1, q2 - r2, q3 - r3
        de1, de2, de3 = dq1 - dr1, dq2 - dr2, dq3 - dr3
        s, c = m0d * sin(alpha + q3), m0d * cos(alpha + q3)
        if use_reference_angle:
            sf, cf = m0d * sin(alpha + r3), m0d * cos(alpha + r3)
        else:
            sf, cf = s, c
        # U0 = A(angle) q0'' + B(angle, q0_3') q0', Eq. (3.2)
        u01 = m * ddr1 - sf * ddr3 + h * dr1 + m2 * dr3 * dr2 - cf * dr3 * dr3
        u02 = m * ddr2 + cf * ddr3 - m2 * dr3 * dr1 + h * dr2 - sf * dr3 * dr3
        u03 = -sf * ddr1 + cf * ddr2 + Is * ddr3 + two_a2h * dr3
        v1 = u01 - mu1 * de1 - g1 * p1(e1)
        v2 = u02 - mu2 * de2 - g2 * p2(e2)
        v3 = u03 - mu3 * de3 - g3 * p3(e3)
        # A(q3) q'' = v - B(q3, q3') q', solved in closed form
        f1 = v1 - (h * dq1 + m2 * dq3 * dq2 - c * dq3 * dq3)
        f2 = v2 - (-m2 * dq3 * dq1 + h * dq2 - s * dq3 * dq3)
        f3 = v3 - two_a2h * dq3
        x3 = (f3 + (s * f1 - c * f2) / m) / pivot
        return [dq1, dq2, dq3, (f1 + s * x3) / m, (f2 - c * x3) / m, x3,
                (2.0 / 3.0) * (v1 * v1 + v2 * v2) + v3 * v3 / three_a2,
                e1 * e1 + e2 * e2 + e3 * e3, de1 * de1 + de2 * de2 + de3 * de3,
                v1 * v1 + v2 * v2 + v3 * v3]

    def errors(t, q, dq):
        q_ref, dq_ref, _ = reference.evaluate(t)
        return q - q_ref, dq - dq_ref

    return rhs, errors


def _initial(q_initial, dq_initial):
    y0 = np.zeros(10)
    y0[:3] = np.asarray(q_initial, dtype=float)
    y0[3:6] = np.asarray(dq_initial, dtype=float)
    if y0[:6].shape != (6,) or not np.all(np.isfinite(y0)):
        raise ValueError("`q_initial` and `dq_initial` must be three finite numbers each.")
    return y0


def ledger_simulate(controller, q_initial, dq_initial, t_final: float, *, feedforward: str = "actual",
                    third: str | None = None, Is: float | None = None, method: str = "DOP853",
                    rtol: float = 1e-10, atol: float = 1e-10, t_eval=None, refine: int | None = None,
                    params: RobotParameters | None = None,
                    reference: HarmonicReference | None = None) -> LedgerRun:
    r"""Integrate the ledger-only closed loop with scipy's ``solve_ivp``.

    **Ledger-only.** The right-hand side is written here from the public parameters and the
    reference, independently of the package's compiled kernels (the tests check that the two
    agree). It offers variants the package does not:

    - ``feedforward="reference"``: the feedforward of (3.2) with the reference angle inside
      :math:`A` and :math:`B`,

      .. math::

          U^{(0)} = A\big(q^{(0)}_3\big)\,\ddot q^{(0)} + B\big(q^{(0)}_3, \dot q^{(0)}_3\big)\,\dot q^{(0)}

      instead of the actual angle :math:`q_3`;
    - ``Is``: another rotational inertia in :math:`A` (both in the robot and in the feedforward);
    - ``third``: a reading of the third component of (4.10) from :data:`LEDGER_THIRD_READINGS`.

    Parameters
    ----------
    controller : controller
        One of omnitrack's four controllers.
    q_initial, dq_initial : array_like, shape (3,)
    t_final : float
    feedforward : {"actual", "reference"}
    third : str, optional
        For a :class:`omnitrack.controllers.CylindricalController` only (default: its own).
    Is : float, optional
        Rotational inertia, kg m^2 (default: the parameters').
    method : str
        A ``solve_ivp`` method (``"DOP853"``, ``"RK45"``, ...).
    rtol, atol : float
    t_eval : array_like, optional
        Output times; by default the solver's steps (refined, see ``refine``).
    refine : int, optional
        Output ``refine`` equally spaced points inside each step, as MATLAB's ode45 does with
        its default ``Refine = 4``.
    params : RobotParameters, optional
    reference : HarmonicReference, optional

    Returns
    -------
    LedgerRun

    Examples
    --------
    >>> from omnitrack.book.paper import SETUPS
    >>> s = SETUPS["fig5-7"]
    >>> run = ledger_simulate(s.controller, s.q_initial, s.dq_initial, 10.0, rtol=1e-9, atol=1e-9)
    >>> exact = simulate(s.controller, s.q_initial, s.dq_initial, 10.0, n_points=2).isi
    >>> bool(abs(run.isi - exact) < 1e-7 * exact)
    True
    """
    params = RobotParameters.paper() if params is None else params
    reference = HarmonicReference.paper() if reference is None else reference
    rhs, errors = _ledger_rhs(controller, params, reference, feedforward, third, Is)
    y0 = _initial(q_initial, dq_initial)
    if t_eval is not None and refine is not None:
        raise ValueError("give either `t_eval` or `refine`, not both.")
    sol = solve_ivp(rhs, (0.0, float(t_final)), y0, method=method, rtol=rtol, atol=atol,
                    t_eval=t_eval, dense_output=refine is not None)
    if sol.status != 0:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    if refine is not None:
        if not isinstance(refine, int) or refine < 1:
            raise ValueError(f"`refine` must be a positive integer, got {refine!r}.")
        steps = sol.t
        inner = [steps[:-1] + (steps[1:] - steps[:-1]) * k / refine for k in range(1, refine)]
        t_out = np.sort(np.concatenate([steps] + inner))
        y_out = sol.sol(t_out).T
        y_out[-1] = sol.y[:, -1]
    else:
        t_out, y_out = sol.t, sol.y.T
    return _ledger_run(rhs, errors, t_out, y_out, f"solve_ivp {method}", sol.nfev)


def _ledger_run(rhs, errors, t, y, method, nfev) -> LedgerRun:
    integrands = np.array([rhs(tk, yk)[6:] for tk, yk in zip(np.asarray(t).tolist(), np.asarray(y).tolist())])
    e, de = errors(t, y[:, :3], y[:, 3:6])
    return LedgerRun(t=np.asarray(t), y=np.asarray(y), integrands=integrands, e=e, de=de,
                     method=method, nfev=int(nfev))


def fixed_step_simulate(controller, q_initial, dq_initial, t_final: float, dt: float, *, method: str = "RK4",
                        feedforward: str = "actual", third: str | None = None,
                        params: RobotParameters | None = None,
                        reference: HarmonicReference | None = None) -> LedgerRun:
    """Integrate the ledger-only closed loop with a fixed step (classical RK4 or forward Euler).

    **Ledger-only**, like :func:`ledger_simulate`: what a coarse fixed-grid simulation (as in a
    fixed-step Simulink model) would give. The running integrals are integrated by the same
    method; :attr:`LedgerRun.isi_trapezoid` is the trapezoid rule over the grid.

    Parameters
    ----------
    controller, q_initial, dq_initial, t_final
        As for :func:`ledger_simulate`.
    dt : float
        Step, s; ``t_final / dt`` must be an integer.
    method : {"RK4", "Euler"}
    feedforward, third, params, reference
        As for :func:`ledger_simulate`.

    Raises
    ------
    FloatingPointError
        When the fixed-step solution blows up (non-finite state).

    Examples
    --------
    >>> from omnitrack.book.paper import SETUPS
    >>> s = SETUPS["fig5-7"]
    >>> run = fixed_step_simulate(s.controller, s.q_initial, s.dq_initial, 1.0, 0.01)
    >>> run.t.size
    101
    """
    if method not in ("RK4", "Euler"):
        raise ValueError(f"`method` must be 'RK4' or 'Euler', got {method!r}.")
    n = _grid_intervals(t_final, dt)
    params = RobotParameters.paper() if params is None else params
    reference = HarmonicReference.paper() if reference is None else reference
    rhs, errors = _ledger_rhs(controller, params, reference, feedforward, third, None)
    t = np.linspace(0.0, float(t_final), n + 1)
    y = np.empty((n + 1, 10))
    y[0] = _initial(q_initial, dq_initial)
    h = float(t_final) / n
    half, sixth = 0.5 * h, h / 6.0
    yk = y[0].tolist()
    for k in range(n):
        tk = float(t[k])
        k1 = rhs(tk, yk)
        if method == "Euler":
            yk = [a + h * b for a, b in zip(yk, k1)]
        else:
            k2 = rhs(tk + half, [a + half * b for a, b in zip(yk, k1)])
            k3 = rhs(tk + half, [a + half * b for a, b in zip(yk, k2)])
            k4 = rhs(tk + h, [a + h * b for a, b in zip(yk, k3)])
            yk = [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                  for a, b1, b2, b3, b4 in zip(yk, k1, k2, k3, k4)]
        y[k + 1] = yk
        if not all(abs(v) < 1e12 for v in yk[:6]):  # also false for NaN
            raise FloatingPointError(f"the {method} solution with dt = {dt:g} blew up at t = {t[k + 1]:.6g} s.")
    return _ledger_run(rhs, errors, t, y, f"{method} dt={dt:g}", n * (1 if method == "Euler" else 4))


# =========================================================================== ledger variants
def table1_variant(*, feedforward: str = "actual", Is: float | None = None,
                   params: RobotParameters | None = None, rtol: float = 1e-10,
                   atol: float = 1e-10) -> pd.DataFrame:
    """Table 1 under a variant of the model, computed with the ledger-only :func:`ledger_simulate`.

    Parameters
    ----------
    feedforward : {"actual", "reference"}
        Angle inside A and B of the feedforward (3.2).
    Is : float, optional
        Rotational inertia.
    params : RobotParameters, optional
        Parameters (e.g. another damping h).
    rtol, atol : float

    Returns
    -------
    pandas.DataFrame
        Like :func:`table1`.
    """
    rows = []
    for key, setup in _TABLE1_SETUPS.items():
        s = paper.SETUPS[setup]
        run = ledger_simulate(s.controller, s.q_initial, s.dq_initial, s.t_final, feedforward=feedforward, Is=Is,
                              params=params, rtol=rtol, atol=atol, t_eval=[s.t_final])
        rows.append(("ISI", key, _TABLE1_LABELS[key], paper.TABLE1_PUBLISHED[key], run.isi))
    return _frame(rows)


def table2_variant(*, feedforward: str = "actual", third: str | None = None,
                   initial: str | None = None, t_final: float | None = None,
                   rtol: float = 1e-10, atol: float = 1e-10) -> pd.DataFrame:
    """Table 2 under a variant, computed with the ledger-only :func:`ledger_simulate`.

    ``third`` may be any of :data:`LEDGER_THIRD_READINGS`; the other readings default to
    :data:`TABLE2_READING` (RMSE as the integral over all three components).

    Returns
    -------
    pandas.DataFrame
        Like :func:`table2`.
    """
    reading = _reading(initial, t_final, third, None)
    q_initial, dq_initial = table2_initial_state(reading["initial"])
    T = float(reading["t_final"])
    rows = []
    controllers = {"bounded": paper.table2_controllers("sin")["bounded"],
                   "cylindrical": paper.table2_controllers("sin")["cylindrical"]}
    for key, controller in controllers.items():
        run = ledger_simulate(controller, q_initial, dq_initial, T, feedforward=feedforward,
                              third=reading["third"] if key == "cylindrical" else None,
                              rtol=rtol, atol=atol, t_eval=[T])
        values = {"isi": run.isi, "rmse_e": run.rmse_e, "rmse_de": run.rmse_de}
        for quantity in ("isi", "rmse_e", "rmse_de"):
            rows.append((_QUANTITY_LABELS[quantity], key, _TABLE2_LABELS[key],
                         paper.TABLE2_PUBLISHED[key][quantity], values[quantity]))
    return _frame(rows)


def generalized_force_isi(dt: float = 0.001) -> pd.DataFrame:
    r"""Table 1 with the ISI of the generalized force :math:`\|U^{(0)} + U^{(2)}\|^2` instead of :math:`\|P^{-1}(\ldots)\|^2`.

    Trapezoid rule on a converged solution sampled every ``dt`` (the generalized force is
    ``controls.force`` of :class:`omnitrack.simulation.SimulationResult`).

    Returns
    -------
    pandas.DataFrame
        Like :func:`table1`, ``ours`` being the generalized-force integral.
    """
    rows = []
    for key, setup in _TABLE1_SETUPS.items():
        s = paper.SETUPS[setup]
        result = s.simulate(n_points=_grid_intervals(s.t_final, dt) + 1)
        value = float(np.trapezoid(np.sum(result.controls.force ** 2, axis=1), result.t))
        rows.append(("ISI of U0 + U2", key, _TABLE1_LABELS[key], paper.TABLE1_PUBLISHED[key], value))
    return _frame(rows)


def damping_candidates(exponents: Sequence[int] = (-3, -2, -1)) -> pd.DataFrame:
    r"""Table 1 under each candidate exponent of :math:`c_v = 6\cdot 10^k` N·m·s.

    :math:`h = 3 c_v / (2 r^2)`; only :math:`k = -2` gives the :math:`h = 9` N·s/m stated in
    section 4.

    Returns
    -------
    pandas.DataFrame
        Columns ``exponent, cv, h, bounded, pdplus`` (ISI) and their relative deviations from
        Table 1 (``dev_bounded``, ``dev_pdplus``).
    """
    rows = []
    base = RobotParameters.paper()
    for k in exponents:
        cv = 6.0 * 10.0 ** k
        params = dataclasses.replace(base, cv=cv)
        values = {}
        for key, setup in _TABLE1_SETUPS.items():
            s = paper.SETUPS[setup]
            values[key] = simulate(s.controller, s.q_initial, s.dq_initial, s.t_final, params=params, n_points=2).isi
        rows.append((k, cv, params.h, values["bounded"], values["pdplus"],
                     values["bounded"] / paper.TABLE1_PUBLISHED["bounded"] - 1.0,
                     values["pdplus"] / paper.TABLE1_PUBLISHED["pdplus"] - 1.0))
    return pd.DataFrame(rows, columns=["exponent", "cv", "h", "bounded", "pdplus", "dev_bounded", "dev_pdplus"])


def inertia_candidates(rtol: float = 1e-10, atol: float = 1e-10) -> pd.DataFrame:
    r"""Table 1 under candidate readings of the garbled formula for :math:`I_s`.

    ``derived`` is the model chapter's
    :math:`I_s = m_0(d^2+\rho_0^2) + 3m_1(\rho_1^2+a^2) + 3m_1\rho_3^2a^2/r^2`; ``no wheel spin``
    drops the last term; ``no d^2`` drops :math:`m_0 d^2`. Computed with the ledger-only model.

    Returns
    -------
    pandas.DataFrame
        Columns ``reading, Is, bounded, pdplus, dev_bounded, dev_pdplus``.
    """
    p = RobotParameters.paper()
    spin = 3.0 * p.m1 * p.rho3**2 * p.a**2 / p.r**2
    readings = {"derived": p.Is, "no wheel spin": p.Is - spin, "no d^2": p.Is - p.m0 * p.d**2}
    rows = []
    for name, Is in readings.items():
        t1 = table1_variant(Is=Is, rtol=rtol, atol=atol)
        rows.append((name, Is, *t1["ours"].tolist(), *t1["relative_deviation"].tolist()))
    return pd.DataFrame(rows, columns=["reading", "Is", "bounded", "pdplus", "dev_bounded", "dev_pdplus"])


# =========================================================================== claims of section 4
def tracking_summary(setup: str, *, late: float = 20.0, settle_tol: float = 0.01,
                     t_long: float | None = None) -> dict:
    r"""How well a set-up of :data:`omnitrack.book.paper.SETUPS` tracks: final and late errors, settling.

    Parameters
    ----------
    setup : str
        Key of :data:`omnitrack.book.paper.SETUPS`.
    late : float
        Length of the final window over which the largest error is taken, s.
    settle_tol : float
        Tolerance of :math:`\|e\|` for the settling time, m (the position and angle errors
        together, as :attr:`omnitrack.simulation.SimulationResult.t_settle`).
    t_long : float, optional
        If given, a second run to this horizon gives the settling time when the set-up's own
        horizon is too short for it.

    Returns
    -------
    dict
        ``e_final`` (norm of the error at the horizon), ``e_final_vector``, ``e_late_max``
        (largest :math:`\|e\|` over the last ``late`` seconds), ``e_initial``, ``t_settle``
        (``inf`` if not reached by the horizon), ``decay_rate`` (rate of the exponential fitted
        to :math:`\|e\|` over the second half of the horizon, 1/s), ``t_settle_long`` (with
        ``t_long``).
    """
    if setup not in paper.SETUPS:
        raise ValueError(f"`setup` must be one of {', '.join(paper.SETUPS)}, got {setup!r}.")
    s = paper.SETUPS[setup]
    late = positive_float(late, "late")
    result = s.simulate(n_points=int(round(s.t_final * 10)) + 1, settle_tol=settle_tol)
    norm = np.linalg.norm(result.e, axis=1)
    window = figure_runs.window_mask(result.t, (max(0.0, s.t_final - late), s.t_final))
    out = {"e_initial": float(norm[0]), "e_final": float(np.linalg.norm(result.e_final)),
           "e_final_vector": result.e_final, "e_late_max": float(norm[window].max()),
           "t_settle": result.t_settle, "decay_rate": figure_runs.decay_rate(result, (s.t_final / 2, s.t_final)),
           "t_final": s.t_final}
    if t_long is not None:
        longer = simulate(s.controller, s.q_initial, s.dq_initial, t_long, n_points=2, settle_tol=settle_tol)
        out["t_settle_long"] = longer.t_settle
    return out


def energy_split() -> pd.DataFrame:
    r"""Table 1's ISI split into the feedforward part, the stabilizing part and their cross term.

    .. math::

        \mathrm{ISI} = \int\|P^{-1}U^{(0)}\|^2 + \int\|P^{-1}U^{(2)}\|^2
        + 2\int (P^{-1}U^{(0)})^T P^{-1}U^{(2)} .

    Returns
    -------
    pandas.DataFrame
        One row per controller of Table 1: ``isi, feedforward, stabilizing, cross`` (the cross
        term is the remainder ``isi - feedforward - stabilizing``).
    """
    rows = []
    for key, setup in _TABLE1_SETUPS.items():
        r = paper.SETUPS[setup].simulate(n_points=2)
        rows.append((key, r.isi, r.isi_feedforward, r.isi_stabilizing,
                     r.isi - r.isi_feedforward - r.isi_stabilizing))
    return pd.DataFrame(rows, columns=["controller", "isi", "feedforward", "stabilizing", "cross"])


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


# =========================================================================== ledger helpers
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


def _table2_grid_runs(reading: dict | None, dt: float):
    """Both Table 2 runs under ``reading`` (the book's by default) on a uniform grid of step ``dt``."""
    reading = dict(TABLE2_READING if reading is None else reading)
    q_initial, dq_initial = table2_initial_state(reading["initial"])
    T = float(reading["t_final"])
    runs = {key: simulate(controller, q_initial, dq_initial, T, n_points=_grid_intervals(T, dt) + 1)
            for key, controller in paper.table2_controllers(reading["third"]).items()}
    return T, runs


def table2_rmse_components(reading: dict | None = None, dt: float = 0.002) -> pd.DataFrame:
    r"""RMSE of each error component of Table 2's runs under a reading (default :data:`TABLE2_READING`).

    The squares add up: :math:`\mathrm{RMSE}(e)^2 = \sum_j \mathrm{RMSE}(e_j)^2`.

    Returns
    -------
    pandas.DataFrame
        One row per controller: ``rmse_e1, rmse_e2, rmse_e3, rmse_de1, rmse_de2, rmse_de3``,
        the final angle error ``e3_final`` and its multiple of :math:`2\pi`, ``e3_final_turns``.
    """
    T, runs = _table2_grid_runs(reading, dt)
    rows = []
    for key, r in runs.items():
        comp = [math.sqrt(np.trapezoid(x ** 2, r.t) / T) for x in (*r.e.T, *r.de.T)]
        rows.append((key, *comp, float(r.e_final[2]), float(r.e_final[2] / (2 * math.pi))))
    return pd.DataFrame(rows, columns=["controller", "rmse_e1", "rmse_e2", "rmse_e3", "rmse_de1",
                                       "rmse_de2", "rmse_de3", "e3_final", "e3_final_turns"])


def rmse_normalizations(reading: dict | None = None, dt: float = 0.002) -> pd.DataFrame:
    r"""Candidate normalizations of the RMSE of Table 2, for both controllers.

    ``root of mean`` :math:`\sqrt{\frac1T\int\|x\|^2}` (the paper's formula, the book's reading);
    ``no 1/T`` :math:`\sqrt{\int\|x\|^2}`; ``1/T outside`` :math:`\frac1T\sqrt{\int\|x\|^2}`;
    ``mean norm`` :math:`\frac1T\int\|x\|`; ``sum of component RMSEs``
    :math:`\sum_j \sqrt{\frac1T\int x_j^2}`.

    Returns
    -------
    pandas.DataFrame
        Columns ``normalization, controller, quantity, paper, ours, relative_deviation``.
    """
    T, runs = _table2_grid_runs(reading, dt)
    rows = []
    for key, r in runs.items():
        for quantity, x in (("rmse_e", r.e), ("rmse_de", r.de)):
            sq = np.trapezoid(np.sum(x ** 2, axis=1), r.t)
            values = {"root of mean": math.sqrt(sq / T), "no 1/T": math.sqrt(sq),
                      "1/T outside": math.sqrt(sq) / T,
                      "mean norm": float(np.trapezoid(np.linalg.norm(x, axis=1), r.t) / T),
                      "sum of component RMSEs": sum(math.sqrt(np.trapezoid(c ** 2, r.t) / T) for c in x.T)}
            published = paper.TABLE2_PUBLISHED[key][quantity]
            for name, v in values.items():
                rows.append((name, key, _QUANTITY_LABELS[quantity], published, v, (v - published) / published))
    return pd.DataFrame(rows, columns=["normalization", "controller", "quantity", "paper", "ours",
                                       "relative_deviation"])


def pdplus_initial_candidates() -> pd.DataFrame:
    """Table 1's PD+ (4.8) entry from each initial state printed in section 4, (4.4) and (4.6).

    Returns
    -------
    pandas.DataFrame
        Columns ``initial_state, q_initial, dq_initial, paper, ours, relative_deviation``.
    """
    pd_setup = paper.SETUPS["fig11-12"]
    rows = []
    for name, key in (("(4.6)", "fig5-7"), ("(4.4)", "fig2-4")):
        q_initial, dq_initial = paper.SETUPS[key].q_initial, paper.SETUPS[key].dq_initial
        isi = simulate(pd_setup.controller, q_initial, dq_initial, pd_setup.t_final, n_points=2).isi
        published = paper.TABLE1_PUBLISHED["pdplus"]
        rows.append((name, str(tuple(q_initial)), str(tuple(dq_initial)), published, isi, (isi - published) / published))
    return pd.DataFrame(rows, columns=["initial_state", "q_initial", "dq_initial", "paper", "ours", "relative_deviation"])


def sign_convention_check(samples: int = 1000, seed: int = 0) -> pd.DataFrame:
    r"""The sign and numbering conventions of the wheels do not change the ISI.

    Three changes of convention are applied to :math:`P` of (2.6): the sign of its third row,
    :math:`P' = \operatorname{diag}(1, 1, -1)\,P`; the positive direction of wheel 2,
    :math:`P' = P \operatorname{diag}(1, -1, 1)`; the order of the wheels, a permutation of the
    columns. Each controller computes its inputs as :math:`U' = P'^{-1} v` from the same
    generalized force :math:`v = U^{(0)} + U^{(1)} + U^{(2)}`, so the force on the robot,
    :math:`P'U' = v`, is the same under every convention by construction (there is nothing to
    measure). What is measured is the input norm :math:`\|U'\|`, and with it the ISI: each
    :math:`U'` is found by a linear solve with :math:`P'`, independently of :math:`U`, at random
    angles and forces.

    Returns
    -------
    pandas.DataFrame
        One row per change: ``change`` and ``input_norm_change``, the largest relative change of
        :math:`\|U\|` over the samples.
    """
    from ..model import input_matrix

    rng = np.random.default_rng(seed)
    p = RobotParameters.paper()
    q3 = rng.uniform(-10, 10, samples)
    v = rng.normal(0, 100, (samples, 3))
    P = input_matrix(q3, p)
    U = np.linalg.solve(P, v[..., None])[..., 0]
    changes = {"sign of the third row of P": P * np.array([1.0, 1.0, -1.0])[:, None],
               "positive direction of wheel 2": P * np.array([1.0, -1.0, 1.0]),
               "order of the wheels (2, 3, 1)": P[..., [1, 2, 0]]}
    rows = []
    for name, Pc in changes.items():
        Uc = np.linalg.solve(Pc, v[..., None])[..., 0]
        rows.append((name, float(np.max(np.abs(np.linalg.norm(Uc, axis=1) / np.linalg.norm(U, axis=1) - 1)))))
    return pd.DataFrame(rows, columns=["change", "input_norm_change"])


def presentable(frame: pd.DataFrame, percent: Sequence[str] = ("relative_deviation",),
                significant: dict | None = None) -> pd.DataFrame:
    """A copy of a result frame for display: chosen columns as percentages, numbers as text.

    Parameters
    ----------
    frame : pandas.DataFrame
    percent : sequence of str
        Columns holding relative deviations; shown as percentages rounded to three decimals (the
        column is renamed ``<name> (%)``).
    significant : dict, optional
        ``{column: digits}``: write these columns as text with that many significant digits
        (so that values of different magnitudes in one column are not forced into one format).

    Examples
    --------
    >>> f = pd.DataFrame({"ours": [20766275.56, 5.8904371], "relative_deviation": [0.0040516, -0.09]})
    >>> presentable(f, significant={"ours": 10}).to_dict("list")
    {'ours': ['20766275.56', '5.8904371'], 'relative_deviation (%)': [0.405, -9.0]}
    """
    out = frame.copy()
    for column, digits in (significant or {}).items():
        out[column] = [f"{v:.{digits}g}" for v in out[column]]
    for column in percent:
        out[column] = (100.0 * out[column]).round(3)
        out = out.rename(columns={column: f"{column} (%)"})
    return out


def coarse_pivot(frame: pd.DataFrame, column: str = "vs_paper") -> pd.DataFrame:
    """The output of :func:`coarse_study` as one row per method and one column per ISI entry.

    Parameters
    ----------
    frame : pandas.DataFrame
        The output of :func:`coarse_study`.
    column : {"vs_paper", "vs_converged", "value"}
        What to show; relative deviations are shown in percent (three decimals).

    Returns
    -------
    pandas.DataFrame
        Methods in the order of the study.
    """
    if column not in ("vs_paper", "vs_converged", "value"):
        raise ValueError(f"`column` must be 'vs_paper', 'vs_converged' or 'value', got {column!r}.")
    entries = (frame["table"] + ", " + frame["controller"]).tolist()
    methods = list(dict.fromkeys(frame["method"]))
    columns = list(dict.fromkeys(entries))
    data = pd.DataFrame(index=pd.Index(methods, name="method"), columns=columns, dtype=float)
    for method, entry, v in zip(frame["method"], entries, frame[column]):
        data.loc[method, entry] = v
    return data.round(1) if column == "value" else (100.0 * data).round(3)


def closest_methods(frame: pd.DataFrame) -> pd.DataFrame:
    """For each ISI entry of :func:`coarse_study`, the method whose value is closest to the paper's.

    Returns
    -------
    pandas.DataFrame
        Columns ``table, controller, paper, method, value, vs_paper (%)`` and, for comparison,
        ``converged vs_paper (%)``.
    """
    rows = []
    for (table, controller), group in frame.groupby(["table", "controller"], sort=False):
        best = group.loc[group["vs_paper"].abs().idxmin()]
        conv = group[group["method"] == "converged"].iloc[0]
        rows.append((table, controller, best["paper"], best["method"], best["value"],
                     round(100 * best["vs_paper"], 3), round(100 * conv["vs_paper"], 3)))
    return pd.DataFrame(rows, columns=["table", "controller", "paper", "method", "value", "vs_paper (%)",
                                       "converged vs_paper (%)"])


def compare_controllers(t2: pd.DataFrame) -> pd.DataFrame:
    """Table 2 rearranged as the paper's comparison: per index, both controllers, ours and the paper's.

    Parameters
    ----------
    t2 : pandas.DataFrame
        The output of :func:`table2` (or :func:`table2_variant`).

    Returns
    -------
    pandas.DataFrame
        One row per index: ``quantity``, ``ours_bounded``, ``ours_cylindrical``,
        ``ours_difference`` (relative, (bounded − cylindrical) / cylindrical), ``ours_bounded_lower``
        and the same four for the paper.
    """
    rows = []
    for quantity in _QUANTITY_LABELS.values():
        sel = t2[t2["quantity"] == quantity].set_index("controller")
        ob, oc = sel.loc["bounded", "ours"], sel.loc["cylindrical", "ours"]
        pb, pc = sel.loc["bounded", "paper"], sel.loc["cylindrical", "paper"]
        rows.append((quantity, ob, oc, (ob - oc) / oc, bool(ob < oc), pb, pc, (pb - pc) / pc, bool(pb < pc)))
    return pd.DataFrame(rows, columns=["quantity", "ours_bounded", "ours_cylindrical", "ours_difference",
                                       "ours_bounded_lower", "paper_bounded", "paper_cylindrical",
                                       "paper_difference", "paper_bounded_lower"])


def third_readings_table(feedforward: str = "actual", rtol: float = 1e-10, atol: float = 1e-10) -> pd.DataFrame:
    r"""The cylindrical entries of Table 2 under each reading of the third component of (4.10).

    Every reading of :data:`LEDGER_THIRD_READINGS`, with the other readings of
    :data:`TABLE2_READING`, computed with the ledger-only :func:`ledger_simulate` (which agrees
    with the package for the package's three readings).

    Parameters
    ----------
    feedforward : {"actual", "reference"}
        Angle inside the feedforward, see :func:`ledger_simulate`.
    rtol, atol : float

    Returns
    -------
    pandas.DataFrame
        One row per reading: ``third``, ``isi``, ``rmse_e``, ``rmse_de``, their relative
        deviations from the paper (``dev_`` + name), ``worst`` (largest absolute deviation of
        the three) and the final angle error in turns, ``e3_final_turns`` (:math:`e_3(T)/2\pi`).
    """
    q_initial, dq_initial = table2_initial_state(TABLE2_READING["initial"])
    T = float(TABLE2_READING["t_final"])
    controller = paper.table2_controllers("sin")["cylindrical"]
    published = paper.TABLE2_PUBLISHED["cylindrical"]
    rows = []
    for third in LEDGER_THIRD_READINGS:
        run = ledger_simulate(controller, q_initial, dq_initial, T, third=third, feedforward=feedforward,
                              rtol=rtol, atol=atol, t_eval=[0.0, T])
        values = {"isi": run.isi, "rmse_e": run.rmse_e, "rmse_de": run.rmse_de}
        devs = {f"dev_{k}": (v - published[k]) / published[k] for k, v in values.items()}
        rows.append({"third": third, **values, **devs, "worst": max(abs(d) for d in devs.values()),
                     "e3_final_turns": float(run.e[-1, 2] / (2 * math.pi))})
    return pd.DataFrame(rows)

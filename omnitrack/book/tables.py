r"""Tables 1 and 2 of the paper regenerated (chapter 08), and the claims of section 4 on them (chapter 09).

The performance indices of section 4 are

.. math::

    \mathrm{ISI} = \int_0^T \|U(t)\|^2\,dt, \qquad
    \mathrm{RMSE}(x) = \Big(\frac1T \int_0^T \|x(t)\|^2\,dt\Big)^{1/2},

with :math:`U = P^{-1}(q_3)\,(U^{(0)} + U^{(2)})` the wheel inputs of (3.16)-(3.17), (4.7) or
(4.9)-(4.10). :func:`table1` and :func:`table2` put the published values beside omnitrack's
(default, converged tolerances; Table 2 under the reading
:data:`omnitrack.book.ledger.TABLE2_READING`). The other functions serve chapter 08 on the tables
and chapter 09 on the claims of section 4:

- :func:`convergence_study` and :func:`coarse_study`: how accurate our numbers are, and what
  coarse computations (loose tolerances, trapezoid rules on sampled inputs, fixed-step solvers of
  the ledger-only model :func:`omnitrack.book.ledger.ledger_simulate`) give instead;
  :func:`convergence_text`, :func:`coarse_pivot`, :func:`coarse_text` and :func:`closest_methods`
  arrange them for display, to the digits the computations support;
- :func:`tracking_summary`, :func:`energy_split` and :func:`compare_controllers`: the claims of
  section 4 on tracking, on Table 1's ISI and on the comparison of Table 2;
- :func:`presentable`: a result frame formatted for display.

This module imports pandas; it is imported explicitly (``from omnitrack.book import tables``),
never by ``import omnitrack``.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from . import figure_runs, paper
from .._validation import positive_float
from ..simulation import simulate
from .ledger import (QUANTITY_LABELS, TABLE1_SETUPS, fixed_step_simulate, grid_intervals, ledger_simulate,
                     table1_frame, table2_frame, table2_initial_state, table2_reading)

__all__ = ["table1", "table2", "agreeing_digits", "convergence_study", "convergence_text", "LOOSE_METHODS",
           "coarse_study", "isi_trapezoid", "coarse_pivot", "coarse_text", "closest_methods", "tracking_summary",
           "energy_split", "compare_controllers", "presentable"]


# =========================================================================== the tables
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
    return table1_frame({key: paper.SETUPS[setup].simulate(**options).isi for key, setup in TABLE1_SETUPS.items()})


def table2(initial: str | None = None, t_final: float | None = None, third: str | None = None,
           rmse: str | None = None, **options) -> pd.DataFrame:
    r"""Table 2 of the paper: ISI, RMSE(e), RMSE(e') of the bounded and the cylindrical controller.

    Both controllers use the gains (4.5). The paper prints the initial data
    :math:`(10, -10, -3)`, :math:`(5, -5, 3)` but neither the horizon nor, readably, the
    argument of the sine in (4.10); the defaults are the book's reading
    :data:`omnitrack.book.ledger.TABLE2_READING`, which the reproduction ledger settles.

    Parameters
    ----------
    initial : str, optional
        What the printed data are, see :func:`omnitrack.book.ledger.table2_initial_state`.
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
    reading = table2_reading(initial, t_final, third, rmse)
    q_initial, dq_initial = table2_initial_state(reading["initial"])
    T = float(reading["t_final"])
    values = {}
    for key, controller in paper.table2_controllers(reading["third"]).items():
        if reading["rmse"] == "integral":
            result = simulate(controller, q_initial, dq_initial, T, n_points=2, **options)
            values[key] = {"isi": result.isi, "rmse_e": result.rmse_e, "rmse_de": result.rmse_de}
        else:
            result = simulate(controller, q_initial, dq_initial, T, n_points=int(round(T / 0.002)) + 1, **options)
            values[key] = {"isi": result.isi,
                           "rmse_e": math.sqrt(np.trapezoid(np.sum(result.e[:, :2] ** 2, axis=1), result.t) / T),
                           "rmse_de": math.sqrt(np.trapezoid(np.sum(result.de[:, :2] ** 2, axis=1), result.t) / T)}
    return table2_frame(values)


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


def convergence_text(frame: pd.DataFrame, *, max_digits: int = 10, change_floor: float = 1e-10) -> pd.DataFrame:
    """The output of :func:`convergence_study` as text, to the digits the two computations support.

    Each value is written to the significant digits in which the two tolerances agree, but to
    at most ``max_digits``: beyond that the comparison decides nothing, because a change of
    the reference at the level of its rounding (about 1e-13 m) moves both numbers by parts in
    1e12. For the same reason agreement in more digits is written ``"10 or more"``
    and a relative change below ``change_floor`` as ``"below 1e-10"``.

    Parameters
    ----------
    frame : pandas.DataFrame
        The output of :func:`convergence_study`.
    max_digits : int
        Most significant digits shown.
    change_floor : float
        Relative changes below this are shown as a bound.

    Returns
    -------
    pandas.DataFrame
        The columns of ``frame``; ``ours``, ``ours_tight``, ``agreeing_digits`` and ``change``
        as text.

    Examples
    --------
    >>> f = pd.DataFrame({"ours": [20766275.562, 26.50923438686], "ours_tight": [20766275.5746, 26.5092343872],
    ...                   "agreeing_digits": [9, 10], "change": [-6.1e-10, -1.3e-11]})
    >>> convergence_text(f)[["ours", "agreeing_digits", "change"]].values.tolist()
    [['20766275.6', '9', '-6e-10'], ['26.50923439', '10 or more', 'below 1e-10']]
    """
    from .display import significant

    if not (isinstance(max_digits, int) and max_digits >= 1):
        raise ValueError(f"`max_digits` must be a positive integer, got {max_digits!r}.")
    change_floor = positive_float(change_floor, "change_floor")
    out = frame.copy()
    digits = [min(int(d), max_digits) for d in frame["agreeing_digits"]]
    for column in ("ours", "ours_tight"):
        out[column] = [significant(v, max(d, 1)) for v, d in zip(frame[column], digits)]
    out["agreeing_digits"] = [f"{max_digits} or more" if int(d) >= max_digits else str(int(d))
                              for d in frame["agreeing_digits"]]
    out["change"] = [f"{c:.0e}" if abs(c) >= change_floor else f"below {change_floor:.0e}" for c in frame["change"]]
    return out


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
    n = grid_intervals(t_final, dt)
    result = simulate(controller, q_initial, dq_initial, t_final, n_points=n + 1, **options)
    return float(np.trapezoid(np.sum(result.U ** 2, axis=1), result.t))


def _isi_entries(third: str | None = None, initial: str | None = None, t_final: float | None = None):
    """(table, controller key, controller, q_initial, dq_initial, T, published ISI) of the four ISI entries."""
    reading = table2_reading(initial, t_final, third)
    out = []
    for key, setup in TABLE1_SETUPS.items():
        s = paper.SETUPS[setup]
        out.append(("Table 1", key, s.controller, np.array(s.q_initial), np.array(s.dq_initial), s.t_final,
                    paper.TABLE1_PUBLISHED[key]))
    q_initial, dq_initial = table2_initial_state(reading["initial"])
    for key, controller in paper.table2_controllers(reading["third"]).items():
        out.append(("Table 2", key, controller, q_initial, dq_initial, float(reading["t_final"]),
                    paper.TABLE2_PUBLISHED[key]["isi"]))
    return out


#: The loose adaptive methods of :func:`coarse_study`. Their ISI depends on the step sequence, so
#: each is run several times with its relative tolerance changed by parts in ten thousand.
LOOSE_METHODS = ("DOP853 rtol=1e-3 atol=1e-6", "ode45-like (RK45 rtol=1e-3 atol=1e-6, refine 4)")


def _loose_isi(method: str, controller, q_initial, dq_initial, t_final: float, rtol: float) -> float:
    """ISI of one loose adaptive run of :data:`LOOSE_METHODS` (atol = 1e-6)."""
    if method == LOOSE_METHODS[0]:
        return simulate(controller, q_initial, dq_initial, t_final, n_points=2, rtol=rtol, atol=1e-6).isi
    return ledger_simulate(controller, q_initial, dq_initial, t_final, method="RK45", rtol=rtol, atol=1e-6,
                           refine=4).isi_trapezoid


def coarse_study(dts: Sequence[float] = (0.01, 0.05, 0.1), *, repeats: Sequence[int] = (300, 8),
                 rtol_spread: float = 3e-4) -> pd.DataFrame:
    r"""The four published ISI values against coarse ways of computing them.

    Methods (one row each, for every ISI entry of Tables 1 and 2, the latter under
    :data:`omnitrack.book.ledger.TABLE2_READING`):

    - ``converged``: omnitrack at its default tolerances (integrated index);
    - ``DOP853 rtol=1e-3 atol=1e-6``: :func:`omnitrack.simulation.simulate` at scipy
      ``solve_ivp``'s default tolerances (integrated index);
    - ``ode45-like``: a Dormand-Prince 5(4) solution (scipy's ``RK45``, the method of MATLAB's
      ode45) at ode45's default tolerances rtol = 1e-3, atol = 1e-6, output refined 4 times per
      step as ode45 does, ISI by the trapezoid rule over that output
      (:func:`omnitrack.book.ledger.ledger_simulate`);
    - ``trapezoid dt``: :math:`\|U\|^2` of the converged solution sampled every ``dt``
      (:func:`isi_trapezoid`);
    - ``RK4 dt`` and ``Euler dt``: a fixed-step solution with step ``dt`` and the trapezoid rule
      over its grid (:func:`omnitrack.book.ledger.fixed_step_simulate`).

    At rtol = 1e-3 the two loose adaptive methods (:data:`LOOSE_METHODS`) do not give one value:
    whether a step is accepted can turn on the last bits of the rounding, and one step more or
    less moves the whole run's ISI by a few tenths of a percent. Each loose method is therefore
    run ``n`` times with ``rtol = 1e-3 (1 + rtol_spread j / n)``, ``j = 0, ..., n - 1`` (by
    default 300 DOP853 runs, which are cheap, and 8 of the slower ode45-like ones, both spread
    over rtol = 1e-3 to 1.0003e-3); its row
    gives the mean over the runs (``value``, ``vs_converged``, ``vs_paper``) and their standard
    deviation (``sd_vs_converged``, ``sd_vs_paper``). The other methods are run once (standard
    deviation 0).

    Parameters
    ----------
    dts : sequence of float
        Grid steps of the sampled and fixed-step methods, s.
    repeats : sequence of two int
        Runs of each loose method (DOP853, ode45-like), at least 2.
    rtol_spread : float
        Relative width of the range of rtol over which the runs of a loose method are spread.

    Returns
    -------
    pandas.DataFrame
        Columns ``method, table, controller, paper, converged, value, vs_converged, vs_paper,
        sd_vs_converged, sd_vs_paper, distance, se_distance, runs``: the relative deviations of
        ``value`` from the converged value and from the paper's, the standard deviations of the
        runs' deviations, the mean over the runs of ``|run - paper| / paper`` and its standard
        error, and the number of runs.
    """
    repeats = tuple(int(n) for n in repeats)
    if len(repeats) != len(LOOSE_METHODS) or min(repeats) < 2:
        raise ValueError(f"`repeats` must be two integers of at least 2, got {repeats!r}.")
    rtol_spread = positive_float(rtol_spread, "rtol_spread")
    rows = []
    for table, key, controller, q_initial, dq_initial, T, published in _isi_entries():
        exact = simulate(controller, q_initial, dq_initial, T, n_points=2).isi

        def add(method, values):
            values = np.asarray(values, dtype=float)
            value = float(values.mean())
            sd = float(values.std()) if values.size > 1 else 0.0
            distance = np.abs(values - published) / published
            se = float(distance.std() / math.sqrt(values.size)) if values.size > 1 else 0.0
            rows.append((method, table, key, published, exact, value, (value - exact) / exact,
                         (value - published) / published, sd / exact, sd / published,
                         float(distance.mean()), se, values.size))

        add("converged", [exact])
        for method, n in zip(LOOSE_METHODS, repeats):
            rtols = 1e-3 * (1.0 + rtol_spread * np.arange(n) / n)
            add(method, [_loose_isi(method, controller, q_initial, dq_initial, T, float(r)) for r in rtols])
        for dt in dts:
            add(f"trapezoid of sampled U, dt={dt:g}", [isi_trapezoid(controller, q_initial, dq_initial, T, dt)])
        for dt in dts:
            add(f"RK4 dt={dt:g}, trapezoid",
                [fixed_step_simulate(controller, q_initial, dq_initial, T, dt).isi_trapezoid])
        for dt in dts:
            try:
                value = fixed_step_simulate(controller, q_initial, dq_initial, T, dt, method="Euler").isi_trapezoid
            except FloatingPointError:
                value = math.inf
            add(f"Euler dt={dt:g}, trapezoid", [value])
    return pd.DataFrame(rows, columns=["method", "table", "controller", "paper", "converged", "value",
                                       "vs_converged", "vs_paper", "sd_vs_converged", "sd_vs_paper",
                                       "distance", "se_distance", "runs"])


def coarse_pivot(frame: pd.DataFrame, column: str = "vs_paper") -> pd.DataFrame:
    """The output of :func:`coarse_study` as one row per method and one column per ISI entry.

    Parameters
    ----------
    frame : pandas.DataFrame
        The output of :func:`coarse_study`.
    column : {"vs_paper", "vs_converged", "value"}
        What to show; relative deviations are shown in percent (three decimals). For the loose
        methods this is the mean over their runs; :func:`coarse_text` shows their spread too.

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


def _percent_text(value: float, sd: float, runs: int) -> str:
    """A relative deviation in percent: 3 decimals for one run, ``mean ± sd`` to 2 decimals for several."""
    if not math.isfinite(value):
        return "∞" if value > 0 else "−∞"
    if runs > 1:
        return f"{100 * value:.2f} ± {100 * sd:.2f}"
    return f"{100 * value:.3f}"


def coarse_text(frame: pd.DataFrame, column: str = "vs_paper") -> pd.DataFrame:
    """:func:`coarse_pivot` as text: a loose method's entry as ``mean ± standard deviation`` (%).

    Parameters
    ----------
    frame : pandas.DataFrame
        The output of :func:`coarse_study`.
    column : {"vs_paper", "vs_converged"}

    Returns
    -------
    pandas.DataFrame
        One row per method (column ``method``) and one text column per ISI entry, in percent:
        three decimals for a method run once, two decimals of mean and standard deviation for a
        loose method (a number that its runs do not share beyond the second decimal).
    """
    if column not in ("vs_paper", "vs_converged"):
        raise ValueError(f"`column` must be 'vs_paper' or 'vs_converged', got {column!r}.")
    entries = (frame["table"] + ", " + frame["controller"]).tolist()
    methods = list(dict.fromkeys(frame["method"]))
    columns = list(dict.fromkeys(entries))
    data = pd.DataFrame(index=pd.Index(methods, name="method"), columns=columns, dtype=object)
    for method, entry, v, sd, n in zip(frame["method"], entries, frame[column], frame["sd_" + column],
                                       frame["runs"]):
        data.loc[method, entry] = _percent_text(v, sd, n)
    # numbers written as text: the "string" dtype keeps them out of the id that
    # omnitrack.book.display.table derives from the text columns (a mean of loose runs may vary)
    return data.astype("string").reset_index()


def closest_methods(frame: pd.DataFrame, *, errors: float = 3.0, resolution: float = 1e-8) -> pd.DataFrame:
    """For each ISI entry of :func:`coarse_study`, the method or methods closest to the paper's value.

    A method's distance from the paper is ``|value - paper| / paper``; for a loose method run
    several times, the mean of that distance over its runs (the distance a single run lands at
    on average), known to its standard error. A method is ruled out when another is closer by
    more than ``errors`` standard errors (of the two combined) plus ``resolution`` (our
    converged values are reproducible to 1e-9). The closest method is decided when one method
    remains; otherwise the remaining methods are tied.

    Parameters
    ----------
    frame : pandas.DataFrame
        The output of :func:`coarse_study`.
    errors : float
        Margin in standard errors.
    resolution : float
        Relative differences of distance below this are not told apart.

    Returns
    -------
    pandas.DataFrame
        One row per entry: ``table, controller, paper``, ``method`` (the closest method, or the
        tied methods joined by " or ", nearest first), ``decided`` (one method only),
        ``vs_paper (%)`` (the deviation of each, as text: a loose method's as ``mean ± sd`` of its
        runs, joined by "; "), ``methods`` (the tuple of methods) and ``converged vs_paper (%)``.
    """
    errors = positive_float(errors, "errors")
    resolution = positive_float(resolution, "resolution")
    rows = []
    for (table, controller), group in frame.groupby(["table", "controller"], sort=False):
        distance, se = group["distance"].to_numpy(), group["se_distance"].to_numpy()
        # a method is out if another is closer by more than the margin of the two
        gap = distance[:, None] - distance[None, :]
        beaten = (gap > errors * np.hypot(se[:, None], se[None, :]) + resolution).any(axis=1)
        tied = [int(i) for i in np.argsort(distance, kind="stable") if not beaten[i]]
        picked = group.iloc[tied]
        conv = group[group["method"] == "converged"].iloc[0]
        texts = [_percent_text(v, sd, n) for v, sd, n in zip(picked["vs_paper"], picked["sd_vs_paper"], picked["runs"])]
        rows.append((table, controller, float(group["paper"].iloc[0]), " or ".join(picked["method"]),
                     len(tied) == 1, "; ".join(texts), tuple(picked["method"]), round(100 * conv["vs_paper"], 3)))
    out = pd.DataFrame(rows, columns=["table", "controller", "paper", "method", "decided", "vs_paper (%)",
                                      "methods", "converged vs_paper (%)"])
    out["vs_paper (%)"] = out["vs_paper (%)"].astype("string")  # numbers as text, see coarse_text
    return out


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
    for key, setup in TABLE1_SETUPS.items():
        r = paper.SETUPS[setup].simulate(n_points=2)
        rows.append((key, r.isi, r.isi_feedforward, r.isi_stabilizing,
                     r.isi - r.isi_feedforward - r.isi_stabilizing))
    return pd.DataFrame(rows, columns=["controller", "isi", "feedforward", "stabilizing", "cross"])


def compare_controllers(t2: pd.DataFrame) -> pd.DataFrame:
    """Table 2 rearranged as the paper's comparison: per index, both controllers, ours and the paper's.

    Parameters
    ----------
    t2 : pandas.DataFrame
        The output of :func:`table2` (or :func:`omnitrack.book.ledger.table2_variant`).

    Returns
    -------
    pandas.DataFrame
        One row per index: ``quantity``, ``ours_bounded``, ``ours_cylindrical``,
        ``ours_difference`` (relative, (bounded − cylindrical) / cylindrical), ``ours_bounded_lower``
        and the same four for the paper.
    """
    rows = []
    for quantity in QUANTITY_LABELS.values():
        sel = t2[t2["quantity"] == quantity].set_index("controller")
        ob, oc = sel.loc["bounded", "ours"], sel.loc["cylindrical", "ours"]
        pb, pc = sel.loc["bounded", "paper"], sel.loc["cylindrical", "paper"]
        rows.append((quantity, ob, oc, (ob - oc) / oc, bool(ob < oc), pb, pc, (pb - pc) / pc, bool(pb < pc)))
    return pd.DataFrame(rows, columns=["quantity", "ours_bounded", "ours_cylindrical", "ours_difference",
                                       "ours_bounded_lower", "paper_bounded", "paper_cylindrical",
                                       "paper_difference", "paper_bounded_lower"])


# =========================================================================== display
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

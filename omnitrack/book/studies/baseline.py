r"""The paper's four controllers against computed torque, the textbook baseline.

Computed torque (:class:`omnitrack.controllers.ComputedTorqueController`) cancels the model (2.6), so that on
the model every error component obeys :math:`\ddot e_j + K_{d,j}\dot e_j + K_{p,j} e_j = 0`.
Here it is always critically damped and isotropic, :math:`K_p = k\,(1, 1, 1)`,
:math:`K_d = 2\sqrt{k}\,(1, 1, 1)` (:func:`critically_damped`), which leaves one gain :math:`k`
(1/s²) to choose. Two rules choose it against the bounded controller (3.16)-(3.17) with the
gains (4.5) on the same start:

* equal settling time: the :math:`k` whose run enters the band :math:`\|e\| \le` 1 cm at the
  same time as the bounded controller's (:func:`match_settling`, a bracketed root search on
  :math:`\log k` with ``scipy.optimize.brentq``);
* equal peak wheel input: the largest :math:`k` whose :math:`\max_t \max_j |U_j|` equals the
  bounded controller's, i.e. the stiffest computed torque within the bounded controller's peak
  input (:func:`match_peak`). The peak is not monotone in :math:`k` and need not come down to
  the bounded controller's at all: :func:`least_peak` finds the least peak computed torque can
  have, and the rule can be met only where that is below the target.

The starts are Table 1's and Table 2's (:data:`STARTS`); :func:`comparison` tabulates the
indices of every controller on one start, :func:`tradeoff` the peak input against the settling
time as :math:`k` varies. The module imports pandas and is imported explicitly
(``from omnitrack.book.studies import baseline``).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
import pandas as pd

from ..._validation import integer, positive_float
from ...controllers import ComputedTorqueController
from ...simulation import simulate
from .. import paper

__all__ = ["Start", "STARTS", "SETTLE_TOL", "SETTLE_HORIZON", "GRID_STEP", "paper_controllers",
           "critically_damped", "peak_input", "measure", "settling_time", "match_settling",
           "LeastPeak", "least_peak", "match_peak", "tradeoff", "comparison", "CONTROLLER_LABELS"]

#: Settling band: the time after which ``||e|| <= SETTLE_TOL`` (m and rad together).
SETTLE_TOL = 0.01
#: Horizon of the run that measures the settling time, s (longer than either table's horizon,
#: so that a controller which settles after T still gets a time).
SETTLE_HORIZON = 300.0
#: Spacing of the output grid on which the peak wheel input is taken, s (the feedforward turns
#: at 10 rad/s, so the grid misses a peak by at most about 3e-4 of it).
GRID_STEP = 0.005

#: How the book names the controllers.
CONTROLLER_LABELS = {"unbounded": "unbounded (3.1)-(3.2)", "bounded": "bounded (3.16)-(3.17)",
                     "pdplus": "PD+ (4.7)", "cylindrical": "cylindrical (4.9)-(4.10)",
                     "ct_settle": "computed torque, equal settling time",
                     "ct_peak": "computed torque, equal peak input",
                     "ct_least": "computed torque, least peak input"}


@dataclasses.dataclass(frozen=True)
class Start:
    """An initial state and horizon of the comparison.

    Attributes
    ----------
    key : str
    q_initial, dq_initial : tuple of 3 floats
        ``q(0)`` (m, m, rad) and ``q'(0)`` (m/s, m/s, rad/s).
    t_final : float
        Horizon of the indices, s.
    source : str
        Where the paper (or the book's reading of it) sets it.
    """

    key: str
    q_initial: tuple
    dq_initial: tuple
    t_final: float
    source: str


#: Table 1's start (4.6) with T = 120 s, and Table 2's as the book reads it, with T = 50 s.
STARTS = {
    "table1": Start("table1", paper.Q_INITIAL_FIG5, paper.DQ_INITIAL_FIG5, 120.0,
                    "(4.6), T = 120 s (Table 1)"),
    "table2": Start("table2", *paper.table2_initial_state(), 50.0,
                    "Table 2's initial data read as q(0), q'(0); T = 50 s"),
}


def _start(start) -> Start:
    if isinstance(start, Start):
        return start
    if isinstance(start, str) and start in STARTS:
        return STARTS[start]
    raise ValueError(f"`start` must be a Start or one of {sorted(STARTS)}, got {start!r}.")


def paper_controllers() -> dict:
    """The paper's four controllers with the paper's gains, by name.

    Unbounded (3.1)-(3.2) with the gains before (4.4), bounded (3.16)-(3.17) with (4.5), PD+
    (4.7) with (4.8), and cylindrical (4.9)-(4.10) with (4.5) (Table 2's, the ledger's reading).

    Examples
    --------
    >>> sorted(paper_controllers())
    ['bounded', 'cylindrical', 'pdplus', 'unbounded']
    """
    return {"unbounded": paper.SETUPS["fig2-4"].controller,
            "bounded": paper.SETUPS["fig5-7"].controller,
            "pdplus": paper.SETUPS["fig11-12"].controller,
            "cylindrical": paper.table2_controllers()["cylindrical"]}


def critically_damped(kp: float) -> ComputedTorqueController:
    r"""Computed torque with :math:`K_p = k(1, 1, 1)` and :math:`K_d = 2\sqrt{k}(1, 1, 1)`.

    Parameters
    ----------
    kp : float
        :math:`k > 0`, 1/s².

    Examples
    --------
    >>> critically_damped(4.0).kd
    (4.0, 4.0, 4.0)
    >>> critically_damped(0.0)
    Traceback (most recent call last):
    ...
    ValueError: `kp` must be positive, got 0.0.
    """
    kp = positive_float(kp, "kp")
    return ComputedTorqueController((kp,) * 3, (2.0 * math.sqrt(kp),) * 3)


def peak_input(result) -> float:
    r""":math:`\max_t \max_j |U_j(t)|` over a run's output grid, N.

    Examples
    --------
    >>> from omnitrack import simulate
    >>> run = simulate(critically_damped(1.0), (1, 0, 0), (0, 0, 0), 1.0, n_points=11)
    >>> peak_input(run) == float(abs(run.U).max())
    True
    """
    U = getattr(result, "U", None)
    if U is None or np.ndim(U) != 2:
        raise TypeError(f"`result` must be a SimulationResult with wheel inputs on a grid, got "
                        f"{type(result).__name__}.")
    return float(np.max(np.abs(U)))


def _grid(t_final: float) -> int:
    return int(round(t_final / GRID_STEP)) + 1


def settling_time(controller, start="table1") -> float:
    """When ``||e||`` enters the band :data:`SETTLE_TOL` for good, on a run of :data:`SETTLE_HORIZON`.

    ``inf`` if it is outside the band at the end of that run.

    Examples
    --------
    >>> round(settling_time(critically_damped(4.0), "table2"), 1)
    5.2
    """
    s = _start(start)
    run = simulate(controller, s.q_initial, s.dq_initial, SETTLE_HORIZON, n_points=2,
                   settle_tol=SETTLE_TOL)
    return float(run.t_settle)


def measure(controller, start="table1") -> dict:
    """The indices of one controller on one start.

    Returns
    -------
    dict
        ``isi`` (N²·s), ``rmse_e``, ``rmse_de`` over ``[0, T]``; ``peak`` (N, :func:`peak_input`
        on a grid of :data:`GRID_STEP`); ``peak_stabilizing`` (N), the same peak of the wheel
        inputs beyond the feedforward, :math:`U - P^{-1}(q_3)U^{(0)}` with :math:`U^{(0)}` of
        (3.2), which is the same function of the state for every controller; ``t_settle``
        (s, :func:`settling_time`).

    Examples
    --------
    >>> m = measure(critically_damped(4.0), "table2")
    >>> sorted(m), round(m["peak"])
    (['isi', 'peak', 'peak_stabilizing', 'rmse_de', 'rmse_e', 't_settle'], 3011)
    """
    s = _start(start)
    run = simulate(controller, s.q_initial, s.dq_initial, s.t_final, n_points=_grid(s.t_final))
    return {"isi": float(run.isi), "rmse_e": float(run.rmse_e), "rmse_de": float(run.rmse_de),
            "peak": peak_input(run),
            "peak_stabilizing": float(np.max(np.abs(run.U - run.controls._inputs(run.controls.U0)))),
            "t_settle": settling_time(controller, s)}


def _bracket(bracket, name="bracket") -> tuple:
    try:
        lo, hi = (positive_float(v, name) for v in bracket)
    except TypeError:
        raise TypeError(f"`{name}` must be two positive gains (lo, hi), got {bracket!r}.") from None
    if not lo < hi:
        raise ValueError(f"`{name}` must have lo < hi, got {bracket!r}.")
    return lo, hi


def match_settling(target: float, start="table1", bracket: Sequence = (1e-3, 10.0), *,
                   xtol: float = 1e-7) -> float:
    r"""The gain :math:`k` of :func:`critically_damped` whose settling time is ``target``.

    The settling time falls as :math:`k` grows; :func:`settling_time` minus ``target`` must
    change sign across ``bracket``, and ``scipy.optimize.brentq`` finds the switch in
    :math:`\log k` (to ``xtol``). The settling time is judged at the integrator's steps, so it
    is a fine staircase in :math:`k`; the gain returned is where it crosses ``target``.

    Parameters
    ----------
    target : float
        Settling time to match, s (below :data:`SETTLE_HORIZON`).
    start : Start or str
    bracket : (lo, hi)
        Gains, 1/s², with the settling time above ``target`` at ``lo`` and below it at ``hi``.
    xtol : float
        Tolerance on :math:`\log k`.

    Returns
    -------
    float

    Examples
    --------
    >>> k = match_settling(10.0, "table2")
    >>> round(k, 2), round(settling_time(critically_damped(k), "table2"), 1)
    (1.18, 10.0)
    >>> match_settling(1000.0)
    Traceback (most recent call last):
    ...
    ValueError: `target` must be below the settling horizon 300.0 s, got 1000.0.
    """
    from scipy.optimize import brentq

    target = positive_float(target, "target")
    if target >= SETTLE_HORIZON:
        raise ValueError(f"`target` must be below the settling horizon {SETTLE_HORIZON} s, "
                         f"got {target!r}.")
    lo, hi = _bracket(bracket)
    xtol = positive_float(xtol, "xtol")
    s = _start(start)

    def excess(log_k):
        return min(settling_time(critically_damped(math.exp(log_k)), s), 2 * SETTLE_HORIZON) - target

    f_lo, f_hi = excess(math.log(lo)), excess(math.log(hi))
    if not (f_lo > 0 > f_hi):
        raise ValueError(f"`bracket` {bracket!r} does not bracket the settling time {target} s: "
                         f"it is {f_lo + target:.4g} s at lo and {f_hi + target:.4g} s at hi.")
    return math.exp(brentq(excess, math.log(lo), math.log(hi), xtol=xtol))


@dataclasses.dataclass(frozen=True)
class LeastPeak:
    """The least peak wheel input of critically damped computed torque (:func:`least_peak`).

    Attributes
    ----------
    kp : float
        The gain :math:`k` that attains it, 1/s².
    peak : float
        The peak :math:`\\max_t\\max_j|U_j|` there, N.
    interior : bool
        Whether the minimum lies inside the searched range (not at one of its ends).
    """

    kp: float
    peak: float
    interior: bool


def least_peak(start="table1", bracket: Sequence = (1e-3, 10.0), *, n: int = 41) -> LeastPeak:
    r"""The least :math:`\max_t\max_j |U_j|` over the gains :math:`k` of :func:`critically_damped`.

    The peak is scanned at ``n`` gains spaced evenly in :math:`\log k` across ``bracket``; the
    least sample is refined by ``scipy.optimize.minimize_scalar`` (bounded, in :math:`\log k`)
    between its neighbours. The peak is a maximum over time of several humps, so it has kinks
    and may have several local minima; the scan picks the basin.

    Examples
    --------
    >>> best = least_peak("table1", (0.003, 0.3), n=9)
    >>> round(best.peak), best.interior
    (769, True)
    """
    from scipy.optimize import minimize_scalar

    lo, hi = _bracket(bracket)
    n = integer(n, "n", 3)
    s = _start(start)
    memo = {}

    def peak(log_k):
        if log_k not in memo:
            run = simulate(critically_damped(math.exp(log_k)), s.q_initial, s.dq_initial, s.t_final,
                           n_points=_grid(s.t_final))
            memo[log_k] = peak_input(run)
        return memo[log_k]

    grid = np.linspace(math.log(lo), math.log(hi), n)
    values = [peak(float(x)) for x in grid]
    i = int(np.argmin(values))
    a, b = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, n - 1)])
    found = minimize_scalar(peak, bounds=(a, b), method="bounded", options={"xatol": 1e-4})
    best_x, best = (float(found.x), float(found.fun)) if found.fun < values[i] else (float(grid[i]), values[i])
    return LeastPeak(kp=math.exp(best_x), peak=best, interior=0 < i < n - 1)


def match_peak(target: float, start="table1", bracket: Sequence = (1e-3, 10.0), *,
               xtol: float = 1e-7, n: int = 41, least: "LeastPeak | None" = None):
    r"""The largest gain :math:`k` of :func:`critically_damped` whose peak wheel input is ``target``.

    :func:`least_peak` (with ``bracket`` and ``n``) finds the least peak; above its gain the
    peak rises with :math:`k` (the error at the start dominates), and ``scipy.optimize.brentq``
    finds where it crosses ``target`` between that gain and ``bracket[1]``, in :math:`\log k`.
    ``least``, if given, is that least peak, already found.

    Returns
    -------
    float or None
        The gain, 1/s²; ``None`` if even the least peak is above ``target`` (no critically
        damped computed torque is that gentle on this start).

    Examples
    --------
    >>> match_peak(500.0, "table1", (0.003, 0.3), n=9) is None
    True
    >>> k = match_peak(1000.0, "table2", (0.01, 3.0), n=9)
    >>> round(k, 3), round(measure(critically_damped(k), "table2")["peak"], 3)
    (0.572, 1000.0)
    """
    from scipy.optimize import brentq

    target = positive_float(target, "target")
    lo, hi = _bracket(bracket)
    xtol = positive_float(xtol, "xtol")
    s = _start(start)
    if least is None:
        least = least_peak(s, (lo, hi), n=n)
    elif not isinstance(least, LeastPeak):
        raise TypeError(f"`least` must be a LeastPeak or None, got {type(least).__name__}.")
    if least.peak >= target:
        return None

    def excess(log_k):
        run = simulate(critically_damped(math.exp(log_k)), s.q_initial, s.dq_initial, s.t_final,
                       n_points=_grid(s.t_final))
        return peak_input(run) - target

    if excess(math.log(hi)) <= 0:
        raise ValueError(f"`bracket` {bracket!r}: the peak is still below {target} N at hi.")
    return math.exp(brentq(excess, math.log(least.kp), math.log(hi), xtol=xtol))


def tradeoff(start="table1", kp: Sequence = tuple(np.geomspace(0.01, 3.0, 13))) -> pd.DataFrame:
    """Peak wheel input and settling time of critically damped computed torque, gain by gain.

    Returns
    -------
    pandas.DataFrame
        Columns ``kp`` (1/s²) and those of :func:`measure`.

    Examples
    --------
    >>> frame = tradeoff("table2", [0.3, 3.0])
    >>> bool(frame.peak.is_monotonic_increasing and frame.t_settle.is_monotonic_decreasing)
    True
    """
    gains = [positive_float(k, "kp") for k in np.atleast_1d(np.asarray(kp, dtype=float))]
    return pd.DataFrame([{"kp": k, **measure(critically_damped(k), start)} for k in gains])


def _gains_text(name, controller) -> str:
    def vec(v):
        return "(" + ", ".join(f"{x:g}" for x in v) + ")"
    if name in ("unbounded",):
        return f"γ = {vec(controller.gamma)}, μ = {vec(controller.mu)}"
    if isinstance(controller, ComputedTorqueController):
        return f"K_p = {controller.kp[0]:.3g} s⁻², K_d = 2√K_p"
    return f"γ = {vec(controller.gamma)}"


def comparison(start="table1", *, settle_bracket=(1e-3, 10.0), peak_bracket=(1e-3, 10.0)) -> pd.DataFrame:
    """The paper's four controllers and computed torque under both rules, on one start.

    Returns
    -------
    pandas.DataFrame
        One row per controller, the paper's four, then computed torque with equal settling
        time (if the bounded controller settles within :data:`SETTLE_HORIZON`) and with equal
        peak input (or, where no gain reaches it, with the least peak input):
        ``name`` (a key of :data:`CONTROLLER_LABELS`), ``controller``
        (its label), ``gains`` (text), ``kp`` (computed torque's :math:`k`, else nan), the
        columns of :func:`measure`, and ``isi_paper`` (the published ISI where a table of the
        paper has one for this start, else nan).

    Examples
    --------
    On Table 2's start, computed torque tuned to settle when the bounded controller does:

    >>> frame = comparison("table2")
    >>> frame["name"].tolist()
    ['unbounded', 'bounded', 'pdplus', 'cylindrical', 'ct_settle', 'ct_peak']
    >>> t = frame.set_index("name")["t_settle"]
    >>> bool(abs(t["ct_settle"] - t["bounded"]) < 1.0)
    True
    """
    s = _start(start)
    rows = []
    controllers = dict(paper_controllers())
    bounded = measure(controllers["bounded"], s)
    if math.isfinite(bounded["t_settle"]):
        controllers["ct_settle"] = critically_damped(match_settling(bounded["t_settle"], s, settle_bracket))
    least = least_peak(s, peak_bracket)
    k_peak = match_peak(bounded["peak"], s, peak_bracket, least=least)
    if k_peak is not None:
        controllers["ct_peak"] = critically_damped(k_peak)
    else:
        controllers["ct_least"] = critically_damped(least.kp)
    published = {"table1": {k: v for k, v in paper.TABLE1_PUBLISHED.items()},
                 "table2": {k: v["isi"] for k, v in paper.TABLE2_PUBLISHED.items()}}.get(s.key, {})
    for name, controller in controllers.items():
        m = bounded if name == "bounded" else measure(controller, s)
        rows.append({"name": name, "controller": CONTROLLER_LABELS[name],
                     "gains": _gains_text(name, controller),
                     "kp": controller.kp[0] if isinstance(controller, ComputedTorqueController) else math.nan,
                     **m, "isi_paper": published.get(name, math.nan)})
    return pd.DataFrame(rows)

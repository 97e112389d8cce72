r"""What each of the paper's figures 2-12 shows, and the evidence the figure chapters compute.

The paper's figures survive only as captions and stray tick labels in the OCR. This module says,
for every figure, which set-up of ``omnitrack.book.paper.SETUPS`` it shows, which quantity and over
which time window (:data:`FIGURES`), runs each set-up once on a fine output grid
(:func:`figure_simulations`), and computes what the book needs to judge the regenerated figures
against the surviving ticks:

- the data range of a path or angle plot (:func:`path_extent`, :func:`angle_extent`);
- the axis limits an auto-scaling plot program would choose for our data at the paper's tick
  spacing, and a verdict against the surviving ticks (:func:`compare_axis`,
  :func:`axes_comparison`);
- the candidate readings of the unprinted initial conditions "(4.11)" of Figs 8-10
  (:func:`initial_condition_candidates`, :func:`initial_condition_evidence`);
- the candidate meanings of "stabilizing terms of control inputs" (:func:`stabilizing_series`,
  :func:`stabilizing_candidates`);
- convergence numbers: final and late-time tracking errors, settling times, the late decay rate
  and its prediction by the linearized planar error equation (:func:`tracking_summary`,
  :func:`settling_times`, :func:`decay_rate`, :func:`linear_xy_decay_rate`).

Drawing is done by :mod:`omnitrack.book.plotting.results`; this module does not import matplotlib.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Iterable, Mapping

import numpy as np
import pandas as pd

from .._validation import positive_float
from ..controllers import (BoundedController, CylindricalController, PDPlusController,
                          UnboundedController)
from .paper import (DQ_INITIAL_FIG2, DQ_INITIAL_FIG5, FIGURE_AXES, GAMMA_BOUNDED, GAMMA_PDPLUS,
                    GAMMA_PDPLUS_LOW, Q_INITIAL_FIG2, Q_INITIAL_FIG5, SETUPS, TABLE1_PUBLISHED, Setup,
                    table2_initial_state)
from ..parameters import RobotParameters
from ..reference import HarmonicReference
from ..simulation import SimulationResult, simulate

__all__ = ["FigureSpec", "FIGURES", "figure_spec", "FIGURE_TIME_STEP", "TICK_STEPS", "figure_simulations",
           "figure_result", "window_mask", "Extent", "path_extent", "angle_extent",
           "limits_at_step", "AxisComparison", "compare_axis", "axes_comparison",
           "angle_window_comparison", "initial_condition_candidates",
           "initial_condition_evidence", "pdplus_isi_by_start", "STABILIZING_QUANTITIES",
           "stabilizing_series", "stabilizing_candidates", "TrackingSummary", "tracking_summary",
           "settling_times", "decay_rate", "linear_xy_decay_rate"]

#: Output step of the figure simulations, s (the extents below are read on this grid).
FIGURE_TIME_STEP = 0.01


@dataclasses.dataclass(frozen=True)
class FigureSpec:
    """What one of the paper's figures shows.

    Attributes
    ----------
    number : int
        The paper's figure number, 2-12.
    setup : str
        Key of ``omnitrack.book.paper.SETUPS``.
    kind : {"path", "angle", "stabilizing"}
        The x-y path with the reference ellipse, the angle :math:`q_3` with its reference against
        time, or the stabilizing terms against time.
    window : tuple of 2 floats or None
        Time window shown, s; ``None`` for the whole horizon of the set-up.
    controller : str
        The controller's equation numbers as the caption prints them.
    caption : str
        The paper's caption (from the OCR).
    """

    number: int
    setup: str
    kind: str
    window: tuple | None
    controller: str
    caption: str

    @property
    def key(self) -> str:
        """The key of this figure in :data:`omnitrack.book.paper.FIGURE_AXES` (``"fig2"``...)."""
        return f"fig{self.number}"

    def time_window(self, t_final: float) -> tuple:
        """The window as a pair of numbers, the whole horizon ``(0, t_final)`` when unset."""
        return (0.0, float(t_final)) if self.window is None else self.window


_PATH = "The robot's trajectory tracking using the controller {}."
_ANGLE = "Evolution of the robot's angular position using the controller {}."
_STAB = "Stabilizing terms of control inputs {}."

#: The eleven figures of section 4. The angle figures show the windows of their surviving time
#: ticks (0-3 s, 0-6 s); for Fig. 9, whose time ticks survive only up to 4 s, the window is 0-6 s,
#: the one whose data explain its angle ticks -10..70 (see :func:`angle_window_comparison`).
#: The path and stabilizing-terms figures show the whole horizon (no time ticks survive).
FIGURES = {
    2: FigureSpec(2, "fig2-4", "path", None, "(3.1)-(3.2)", _PATH.format("(3.1)-(3.2)")),
    3: FigureSpec(3, "fig2-4", "angle", (0.0, 3.0), "(3.1)-(3.2)", _ANGLE.format("(3.1)-(3.2)")),
    4: FigureSpec(4, "fig2-4", "stabilizing", None, "(3.1), (3.2)", _STAB.format("(3.1), (3.2)")),
    5: FigureSpec(5, "fig5-7", "path", None, "(3.16)-(3.17)", _PATH.format("(3.16)-(3.17)")),
    6: FigureSpec(6, "fig5-7", "angle", (0.0, 6.0), "(3.16)-(3.17)", _ANGLE.format("(3.16)-(3.17)")),
    7: FigureSpec(7, "fig5-7", "stabilizing", None, "(3.16), (3.17)", _STAB.format("(3.16), (3.17)")),
    8: FigureSpec(8, "fig8-10", "path", None, "(4.7)", _PATH.format("(4.7)")),
    9: FigureSpec(9, "fig8-10", "angle", (0.0, 6.0), "(4.7)", _ANGLE.format("(4.7)")),
    10: FigureSpec(10, "fig8-10", "stabilizing", None, "(4.7)", _STAB.format("(4.7)")),
    11: FigureSpec(11, "fig11-12", "stabilizing", None, "(4.7), (4.8)", _STAB.format("(4.7), (4.8)")),
    12: FigureSpec(12, "fig11-12", "path", None, "(4.7)-(4.8)", _PATH.format("(4.7)-(4.8)")),
}

#: Spacing of the surviving ticks of each figure axis, read from the OCR lines around the
#: captions: Fig. 2 ``-30 -20 ... 60`` (x) and ``40 20 0 -40 -60 -80`` (y); Fig. 3
#: ``0 0.5 ... 3`` and ``35 30 ... -5``; Fig. 5 ``50 100`` and ``-50 -100 -150``; Fig. 6
#: ``0 1 ... 6`` and ``70 ... 30 20 10 0 -10``; Fig. 8 ``-50 50 100 150`` and
#: ``0 (-)50 -100 -150``; Fig. 9 ``2 3 4`` and ``70 ... -10``. Only 70 and -10 survive on the angle
#: axis of Fig. 9: its spacing of 10 is assumed from Fig. 6, which has the same end ticks.
TICK_STEPS = {
    "fig2": {"x": 10.0, "y": 20.0},
    "fig3": {"x": 0.5, "y": 5.0},
    "fig5": {"x": 50.0, "y": 50.0},
    "fig6": {"x": 1.0, "y": 10.0},
    "fig8": {"x": 50.0, "y": 50.0},
    "fig9": {"x": 1.0, "y": 10.0},
}


# --------------------------------------------------------------------------- simulations
def _grid(t_final: float, time_step: float) -> np.ndarray:
    n = int(round(t_final / time_step)) + 1
    return np.linspace(0.0, t_final, n)


def figure_simulations(keys: Iterable[str] | None = None, *,
                       time_step: float = FIGURE_TIME_STEP) -> dict:
    """Run the set-ups behind the figures, each once, on an output grid of step ``time_step``.

    Parameters
    ----------
    keys : iterable of str, optional
        Keys of ``omnitrack.book.paper.SETUPS``; by default the four the figures use
        (``"fig2-4"``, ``"fig5-7"``, ``"fig8-10"``, ``"fig11-12"``).
    time_step : float
        Spacing of the output grid, s.

    Returns
    -------
    dict of str to SimulationResult
        One :class:`omnitrack.simulation.SimulationResult` per key.

    Examples
    --------
    >>> runs = figure_simulations(["fig2-4"], time_step=0.5)
    >>> run = runs["fig2-4"]
    >>> run.t.size, float(run.t[-1])
    (101, 50.0)
    """
    time_step = positive_float(time_step, "time_step")
    if keys is None:
        keys = sorted({spec.setup for spec in FIGURES.values()})
    keys = list(keys)
    unknown = [k for k in keys if k not in SETUPS]
    if unknown:
        raise ValueError(f"`keys` must be keys of omnitrack.book.paper.SETUPS ({', '.join(SETUPS)}), "
                         f"got {unknown!r}.")
    return {k: SETUPS[k].simulate(t_eval=_grid(SETUPS[k].t_final, time_step)) for k in keys}


def figure_spec(number) -> FigureSpec:
    """The :class:`FigureSpec` of the paper's figure ``number`` (2 to 12); any other value is refused.

    Examples
    --------
    >>> figure_spec(5).setup
    'fig5-7'
    """
    if isinstance(number, bool) or not isinstance(number, (int, np.integer)) or int(number) not in FIGURES:
        raise ValueError(f"`number` must be a figure number of the paper, 2 to 12, got {number!r}.")
    return FIGURES[int(number)]


def figure_result(number: int, results: Mapping[str, SimulationResult]) -> SimulationResult:
    """The simulation a figure shows, taken from ``results`` (as returned by :func:`figure_simulations`).

    Examples
    --------
    >>> figure_result(12, {"fig11-12": "the run"})
    'the run'
    """
    spec = figure_spec(number)
    if spec.setup not in results:
        raise ValueError(f"`results` has no run {spec.setup!r}, which Fig. {spec.number} shows.")
    return results[spec.setup]


def window_mask(t, window) -> np.ndarray:
    """Boolean mask of the times ``t`` inside the closed window ``(t0, t1)`` (all if ``None``).

    Examples
    --------
    >>> window_mask([0.0, 1.0, 2.0, 3.0], (1.0, 2.0)).tolist()
    [False, True, True, False]
    """
    t = np.asarray(t, dtype=float)
    if window is None:
        return np.ones(t.shape, dtype=bool)
    try:
        t0, t1 = (float(w) for w in window)
    except (TypeError, ValueError):
        raise TypeError(f"`window` must be a pair of numbers (t0, t1) or None, got {window!r}.") from None
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise ValueError(f"`window` must be finite with t0 < t1, got {window!r}.")
    mask = (t >= t0 - 1e-12) & (t <= t1 + 1e-12)
    if not mask.any():
        raise ValueError(f"`window` {window!r} contains no output time of the run.")
    return mask


# --------------------------------------------------------------------------- extents
@dataclasses.dataclass(frozen=True)
class Extent:
    """The data range of a plot: ``x = (min, max)`` and ``y = (min, max)``."""

    x: tuple
    y: tuple


def path_extent(result: SimulationResult, *, include_reference: bool = True) -> Extent:
    """The x-y range of a path figure: the response and (by default) the reference curve.

    Parameters
    ----------
    result : SimulationResult
        The run; its output grid is used.
    include_reference : bool
        Take the reference ellipse, which the figure draws too, into the range.

    Returns
    -------
    Extent
        ``x`` and ``y`` ranges, m.

    Examples
    --------
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> ext = path_extent(run)
    >>> [round(v, 1) for v in ext.x + ext.y]
    [-19.2, 55.1, -68.7, 32.2]
    """
    x, y = result.q[:, 0], result.q[:, 1]
    if include_reference:
        ref = result.reference.evaluate(result.t)[0]
        x, y = np.concatenate([x, ref[:, 0]]), np.concatenate([y, ref[:, 1]])
    return Extent((float(x.min()), float(x.max())), (float(y.min()), float(y.max())))


def angle_extent(result: SimulationResult, window=None, *, include_reference: bool = True) -> tuple:
    """The range of an angle figure: ``q3`` (and its reference) over the time ``window``.

    Parameters
    ----------
    result : SimulationResult
    window : tuple of 2 floats, optional
        Time window, s; the whole run by default.
    include_reference : bool
        Take the reference angle, which the figure draws too, into the range.

    Returns
    -------
    tuple of 2 floats
        ``(min, max)``, rad.

    Examples
    --------
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> [round(v, 2) for v in angle_extent(run, (0.0, 3.0))]
    [-2.21, 30.79]
    """
    mask = window_mask(result.t, window)
    values = result.q[mask, 2]
    if include_reference:
        values = np.concatenate([values, result.reference.evaluate(result.t[mask])[0][:, 2]])
    return float(values.min()), float(values.max())


def limits_at_step(low: float, high: float, step: float) -> tuple:
    """The smallest interval with ends on multiples of ``step`` that contains ``[low, high]``.

    This is what an auto-scaling plot program does when it puts the axis ends on ticks.

    Examples
    --------
    >>> limits_at_step(-19.2, 55.1, 10.0)
    (-20.0, 60.0)
    >>> limits_at_step(0.0, 3.0, 0.5)
    (0.0, 3.0)
    """
    step = positive_float(step, "step")
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise ValueError(f"`low` and `high` must be finite with low <= high, got {low!r}, {high!r}.")
    lo = math.floor(low / step + 1e-9) * step
    hi = math.ceil(high / step - 1e-9) * step
    return float(lo) + 0.0, float(hi) + 0.0


# --------------------------------------------------------------------------- axes against ticks
@dataclasses.dataclass(frozen=True)
class AxisComparison:
    """One axis of a regenerated figure against the paper's surviving ticks.

    Attributes
    ----------
    paper : tuple
        The outermost surviving ticks ``(low, high)``; ``None`` where no end tick survives.
    step : float
        Spacing of the paper's ticks.
    data : tuple
        Range of our data on this axis.
    limits : tuple
        Our data range widened to multiples of ``step`` (:func:`limits_at_step`).
    lost_ticks : tuple of float
        Ticks beyond the surviving ones that our data need: they must be missing from the OCR
        if the paper's figure showed our data.
    unexplained : tuple of float
        Surviving ticks (the end tick and those between it and our limit) beyond the limits of
        our data: there the paper's axis is wider than our data need.
    """

    paper: tuple
    step: float
    data: tuple
    limits: tuple

    @property
    def lost_ticks(self) -> tuple:
        lo, hi = self.paper
        out = []
        if lo is not None:
            out += [v for v in self._ticks(self.limits[0], lo) if v < lo - 1e-9]
        if hi is not None:
            out += [v for v in self._ticks(hi, self.limits[1]) if v > hi + 1e-9]
        return tuple(out)

    @property
    def unexplained(self) -> tuple:
        lo, hi = self.paper
        out = []
        if lo is not None:
            out += [v for v in self._ticks(lo, self.limits[0]) if v < self.limits[0] - 1e-9]
        if hi is not None:
            out += [v for v in self._ticks(self.limits[1], hi) if v > self.limits[1] + 1e-9]
        return tuple(out)

    def _ticks(self, low, high) -> list:
        """Multiples of ``step`` from ``low`` to ``high`` (empty if ``high < low``)."""
        n = int(round((high - low) / self.step))
        return [float(low + k * self.step) + 0.0 for k in range(n + 1)] if high >= low - 1e-9 else []

    @property
    def fits(self) -> bool:
        """Our limits coincide with the surviving end ticks (where any survive)."""
        return not self.lost_ticks and not self.unexplained

    @property
    def verdict(self) -> str:
        """One line: ``"fits"``, or what does not fit."""
        if self.paper == (None, None):
            return "no end tick survives"
        if self.fits:
            return "fits"
        parts = []
        if self.lost_ticks:
            ticks = ", ".join(f"{v:g}" for v in self.lost_ticks)
            parts.append(f"our data pass the last surviving tick: fits only if the OCR lost {ticks}")
        lo, hi = self.paper
        if lo is not None and lo < self.limits[0] - 1e-9:
            parts.append(f"the paper's axis reaches {lo:g}, our data only need {self.limits[0]:g}")
        if hi is not None and hi > self.limits[1] + 1e-9:
            parts.append(f"the paper's axis reaches {hi:g}, our data only need {self.limits[1]:g}")
        return "; ".join(parts)


def compare_axis(data: tuple, paper: tuple, step: float) -> AxisComparison:
    """Compare a data range with the surviving end ticks ``paper`` at tick spacing ``step``.

    Examples
    --------
    >>> c = compare_axis((-19.2, 55.1), (-30.0, 60.0), 10.0)
    >>> c.limits, c.verdict
    ((-20.0, 60.0), "the paper's axis reaches -30, our data only need -20")
    >>> compare_axis((-43.0, 165.5), (-50.0, 150.0), 50.0).verdict
    'our data pass the last surviving tick: fits only if the OCR lost 200'
    """
    lo, hi = (float(v) for v in data)
    paper = tuple(None if v is None else float(v) for v in paper)
    if len(paper) != 2:
        raise ValueError(f"`paper` must be a pair (low, high), got {paper!r}.")
    return AxisComparison(paper, float(step), (lo, hi), limits_at_step(lo, hi, step))


def _figure_axis_ranges(spec: FigureSpec, result: SimulationResult, window=None) -> dict:
    if spec.kind == "path":
        ext = path_extent(result)
        return {"x": ("x, m", ext.x), "y": ("y, m", ext.y)}
    if spec.kind == "angle":
        window = spec.time_window(result.t_final) if window is None else window
        return {"x": ("time, s", (float(window[0]), float(window[1]))),
                "y": ("q3, rad", angle_extent(result, window))}
    raise ValueError(f"Fig. {spec.number} has no surviving axis ticks to compare with.")


def _fmt_range(pair) -> str:
    lo, hi = pair
    return f"{'?' if lo is None else f'{lo:g}'} .. {'?' if hi is None else f'{hi:g}'}"


def axes_comparison(results: Mapping[str, SimulationResult] | None = None,
                    figures: Iterable[int] | None = None) -> pd.DataFrame:
    """The regenerated figures' data ranges against the paper's surviving ticks.

    One row per axis of every figure listed in :data:`omnitrack.book.paper.FIGURE_AXES` (Figs 2, 3,
    5, 6, 8, 9): the outermost surviving ticks, their spacing (:data:`TICK_STEPS`), our data
    range (response and reference, over the figure's window), that range widened to the tick
    spacing, and the verdict of :class:`AxisComparison`.

    Parameters
    ----------
    results : mapping of str to SimulationResult, optional
        Runs from :func:`figure_simulations` (run here if not given).
    figures : iterable of int, optional
        Restrict to these figure numbers.

    Returns
    -------
    pandas.DataFrame
        Columns ``figure, axis, quantity, paper ticks, tick step, data min, data max,
        our limits, verdict``; data rounded to 0.01.

    Examples
    --------
    >>> table = axes_comparison(figures=[3])
    >>> table[["axis", "paper ticks", "our limits", "verdict"]].values.tolist()
    [['x', '0 .. 3', '0 .. 3', 'fits'], ['y', '-5 .. 35', '-5 .. 35', 'fits']]
    """
    numbers = [n for n in FIGURES if FIGURES[n].key in FIGURE_AXES]
    if figures is not None:
        wanted = [int(figure_spec(n).number) for n in figures]
        missing = [n for n in wanted if n not in numbers]
        if missing:
            raise ValueError(f"`figures` {missing} have no surviving ticks; figures with ticks: {numbers}.")
        numbers = [n for n in numbers if n in wanted]
    if results is None:
        results = figure_simulations({FIGURES[n].setup for n in numbers})
    rows = []
    for n in numbers:
        spec = FIGURES[n]
        ranges = _figure_axis_ranges(spec, figure_result(n, results))
        for axis in ("x", "y"):
            quantity, data = ranges[axis]
            cmp = compare_axis(data, FIGURE_AXES[spec.key][axis], TICK_STEPS[spec.key][axis])
            rows.append({"figure": f"Fig. {n}", "axis": axis, "quantity": quantity,
                         "paper ticks": _fmt_range(cmp.paper), "tick step": cmp.step,
                         "data min": round(data[0], 2), "data max": round(data[1], 2),
                         "our limits": _fmt_range(cmp.limits), "verdict": cmp.verdict})
    return pd.DataFrame(rows)


def angle_window_comparison(result: SimulationResult, windows: Iterable[tuple],
                            figure: int = 9) -> pd.DataFrame:
    """Which time window explains the surviving angle ticks of an angle figure.

    For each candidate ``window``, the angle range over it against the figure's surviving angle
    ticks (at the spacing of :data:`TICK_STEPS`).

    Examples
    --------
    >>> run = figure_simulations(["fig8-10"])["fig8-10"]
    >>> table = angle_window_comparison(run, [(0.0, 4.0), (0.0, 6.0)])
    >>> table[["window", "our limits", "verdict"]].values.tolist()[1]
    ['0 .. 6 s', '-10 .. 70', 'fits']
    """
    spec = figure_spec(figure)
    if spec.kind != "angle" or spec.key not in FIGURE_AXES:
        raise ValueError(f"`figure` must be an angle figure with surviving ticks (3, 6, 9), got {figure!r}.")
    rows = []
    for window in windows:
        data = angle_extent(result, window)
        cmp = compare_axis(data, FIGURE_AXES[spec.key]["y"], TICK_STEPS[spec.key]["y"])
        rows.append({"window": f"{window[0]:g} .. {window[1]:g} s", "q3 min": round(data[0], 2),
                     "q3 max": round(data[1], 2), "paper ticks": _fmt_range(cmp.paper),
                     "our limits": _fmt_range(cmp.limits), "verdict": cmp.verdict})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- "(4.11)"
def initial_condition_candidates() -> dict:
    """The readings of the unprinted initial conditions "(4.11)" of Figs 8-10.

    Returns
    -------
    dict of str to tuple
        ``reading -> (q_initial, dq_initial)`` for: ``"(4.6)"`` (the start of the bounded controller's
        Figs 5-7), ``"(4.4)"`` (the start of Figs 2-4), ``"Table 2, deviations"``
        (:math:`q(0) = q^{(0)}(0) + e(0)`, :math:`\\dot q(0) = \\dot q^{(0)}(0) + \\dot e(0)`)
        and ``"Table 2, absolute"`` (the printed numbers taken as :math:`q(0), \\dot q(0)`).

    Examples
    --------
    >>> list(initial_condition_candidates())
    ['(4.6)', '(4.4)', 'Table 2, deviations', 'Table 2, absolute']
    """
    return {"(4.6)": (tuple(Q_INITIAL_FIG5), tuple(DQ_INITIAL_FIG5)),
            "(4.4)": (tuple(Q_INITIAL_FIG2), tuple(DQ_INITIAL_FIG2)),
            "Table 2, deviations": table2_initial_state("deviation"),
            "Table 2, absolute": table2_initial_state("absolute")}


def _vec(values) -> str:
    return "(" + ", ".join(f"{float(v):.4g}" for v in values) + ")"


def initial_condition_evidence(gamma=GAMMA_PDPLUS_LOW, t_final: float = 120.0, *,
                               time_step: float = FIGURE_TIME_STEP) -> pd.DataFrame:
    """Each reading of "(4.11)" simulated with PD+ (4.7) and judged against Figs 8 and 9.

    For each candidate of :func:`initial_condition_candidates`, the x-y range of the path figure
    (response and reference) against the surviving ticks of Fig. 8, and the angle range over the
    window of Fig. 9 against its angle ticks.

    Parameters
    ----------
    gamma : sequence of 3 floats
        Gains of (4.7); those of Figs 8-10 by default.
    t_final : float
        Horizon, s.
    time_step : float
        Output grid spacing, s.

    Returns
    -------
    pandas.DataFrame
        One row per reading: ``q(0), q'(0)``, the x and y ranges and their verdicts, the number
        of end ticks that would have to be missing from the OCR (``lost ticks``) and of surviving
        end ticks our data do not explain (``unexplained ticks``), the angle range and its verdict.

    Examples
    --------
    >>> table = initial_condition_evidence()
    >>> table.set_index("reading")["unexplained ticks"].to_dict()
    {'(4.6)': 0, '(4.4)': 0, 'Table 2, deviations': 4, 'Table 2, absolute': 2}
    """
    ctrl = PDPlusController(gamma)
    angle_spec = FIGURES[9]
    rows = []
    for reading, (q_initial, dq_initial) in initial_condition_candidates().items():
        run = simulate(ctrl, q_initial, dq_initial, t_final, t_eval=_grid(t_final, time_step))
        ext = path_extent(run)
        cx = compare_axis(ext.x, FIGURE_AXES["fig8"]["x"], TICK_STEPS["fig8"]["x"])
        cy = compare_axis(ext.y, FIGURE_AXES["fig8"]["y"], TICK_STEPS["fig8"]["y"])
        window = angle_spec.time_window(t_final)
        ang = angle_extent(run, window)
        ca = compare_axis(ang, FIGURE_AXES["fig9"]["y"], TICK_STEPS["fig9"]["y"])
        rows.append({"reading": reading, "q(0)": _vec(q_initial), "q'(0)": _vec(dq_initial),
                     "x range": _fmt_range((round(ext.x[0], 1), round(ext.x[1], 1))),
                     "y range": _fmt_range((round(ext.y[0], 1), round(ext.y[1], 1))),
                     "Fig. 8 x": cx.verdict, "Fig. 8 y": cy.verdict,
                     "lost ticks": len(cx.lost_ticks) + len(cy.lost_ticks),
                     "unexplained ticks": len(cx.unexplained) + len(cy.unexplained),
                     f"q3 range {window[0]:g}-{window[1]:g} s": _fmt_range((round(ang[0], 2), round(ang[1], 2))),
                     "Fig. 9 q3": ca.verdict})
    return pd.DataFrame(rows)


def pdplus_isi_by_start(gamma=GAMMA_PDPLUS, t_final: float = 120.0) -> pd.DataFrame:
    """ISI of PD+ (4.7) with the gains (4.8) from each reading of "(4.11)", against Table 1.

    Table 1 ranks the bounded controller (3.16)-(3.17), (4.5), started from (4.6), below PD+
    (4.7), (4.8). The table gives, for each start of PD+, its ISI, the relative deviation from
    Table 1's value, and whether it still exceeds the bounded controller's ISI from (4.6).

    Examples
    --------
    >>> table = pdplus_isi_by_start()
    >>> table.set_index("reading")["above bounded"].to_dict()
    {'(4.6)': True, '(4.4)': False, 'Table 2, deviations': False, 'Table 2, absolute': False}
    """
    bounded = simulate(BoundedController(GAMMA_BOUNDED), Q_INITIAL_FIG5, DQ_INITIAL_FIG5, t_final, n_points=2).isi
    ctrl = PDPlusController(gamma)
    rows = []
    for reading, (q_initial, dq_initial) in initial_condition_candidates().items():
        isi = simulate(ctrl, q_initial, dq_initial, t_final, n_points=2).isi
        rows.append({"reading": reading, "ISI (4.7), (4.8)": round(isi, 1),
                     "Table 1": TABLE1_PUBLISHED["pdplus"],
                     "relative deviation": round(isi / TABLE1_PUBLISHED["pdplus"] - 1.0, 5),
                     "bounded from (4.6)": round(bounded, 1), "above bounded": bool(isi > bounded)})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- stabilizing terms
#: The candidate meanings of "stabilizing terms of control inputs": key -> (label, unit note).
STABILIZING_QUANTITIES = {
    "force": ("generalized stabilizing forces U(1) + U(2)", "N, N, N·m"),
    "position": ("position terms U(2) alone", "N, N, N·m"),
    "wheel": ("wheel inputs of the stabilizing terms P^-1 (U(1) + U(2))", "N"),
}


def stabilizing_series(result: SimulationResult, quantity: str = "force") -> np.ndarray:
    r"""The stabilizing terms of a run on its grid, under one reading of the figures 4, 7, 10, 11.

    Parameters
    ----------
    result : SimulationResult
    quantity : {"force", "position", "wheel"}
        ``"force"``: :math:`U^{(1)} + U^{(2)}` of (3.1), (3.16) or (4.7), components in N, N, N·m;
        ``"position"``: :math:`U^{(2)}` alone; ``"wheel"``: the wheel inputs
        :math:`P^{-1}(q_3)\,(U^{(1)} + U^{(2)})`, N.

    Returns
    -------
    ndarray, shape (n, 3)

    Examples
    --------
    >>> run = figure_simulations(["fig2-4"], time_step=1.0)["fig2-4"]
    >>> [round(v) for v in stabilizing_series(run, "position")[0]]
    [-750, 1750, 60]
    """
    parts = result.controls
    if quantity == "force":
        return parts.stabilizing
    if quantity == "position":
        return parts.U2
    if quantity == "wheel":
        return parts.U_stabilizing
    raise ValueError(f"`quantity` must be one of {', '.join(STABILIZING_QUANTITIES)}, got {quantity!r}.")


def stabilizing_candidates(result: SimulationResult) -> pd.DataFrame:
    """Peak magnitudes of the three candidate quantities of the stabilizing-terms figures.

    Returns
    -------
    pandas.DataFrame
        One row per reading of :data:`STABILIZING_QUANTITIES`: its units and the largest
        ``|component|`` of each of the three components over the run, rounded to 0.01.

    Examples
    --------
    >>> run = figure_simulations(["fig5-7"], time_step=1.0)["fig5-7"]
    >>> table = stabilizing_candidates(run)
    >>> bool((table.loc[0, ["peak 1", "peak 2"]] <= 32 * 3.1416 / 2).all())
    True
    """
    rows = []
    for key, (label, unit) in STABILIZING_QUANTITIES.items():
        peak = np.abs(stabilizing_series(result, key)).max(axis=0)
        rows.append({"reading": label, "units": unit, "peak 1": round(float(peak[0]), 2),
                     "peak 2": round(float(peak[1]), 2), "peak 3": round(float(peak[2]), 2)})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- convergence
@dataclasses.dataclass(frozen=True)
class TrackingSummary:
    """How close a run ends to the reference.

    Attributes
    ----------
    final_error : float
        :math:`\\|e(T)\\|` over all three components (m and rad together, as in RMSE(e)).
    final_position_error : float
        :math:`\\|(e_1, e_2)(T)\\|`, m.
    late_max_error : float
        Largest :math:`\\|e\\|` over the late window, on the output grid.
    late_window : tuple
    t_settle : float
        The run's settling time (``inf`` if not settled), for tolerance ``settle_tol``.
    settle_tol : float
    """

    final_error: float
    final_position_error: float
    late_max_error: float
    late_window: tuple
    t_settle: float
    settle_tol: float


def tracking_summary(result: SimulationResult, late_window: tuple | None = None) -> TrackingSummary:
    """Final and late-time tracking error of a run, and its settling time.

    Parameters
    ----------
    result : SimulationResult
    late_window : tuple of 2 floats, optional
        The window of the late-time error; by default the last sixth of the horizon
        (100-120 s for T = 120 s).

    Examples
    --------
    >>> run = figure_simulations(["fig2-4"], time_step=0.5)["fig2-4"]
    >>> s = tracking_summary(run, late_window=(40.0, 50.0))
    >>> bool(s.final_error < 1e-9), bool(s.late_max_error < 1e-6), round(s.t_settle, 2)
    (True, True, 14.3)
    """
    if late_window is None:
        late_window = (result.t_final * 5.0 / 6.0, result.t_final)
    mask = window_mask(result.t, late_window)
    err = np.linalg.norm(result.e, axis=1)
    return TrackingSummary(float(np.linalg.norm(result.e_final)),
                           float(np.linalg.norm(result.e_final[:2])), float(err[mask].max()),
                           tuple(float(w) for w in late_window), float(result.t_settle),
                           float(result.settle_tol))


def settling_times(setup: Setup, tolerances: Iterable[float], t_final: float | None = None) -> dict:
    """Settling times of a set-up for several tolerances of :math:`\\|e\\|`.

    Each tolerance is one (cheap) run of :func:`omnitrack.simulation.simulate` with
    ``settle_tol`` set (see ``SimulationResult.t_settle``: the last fall below the tolerance, located
    on the dense output).

    Parameters
    ----------
    setup : Setup
        A set-up of ``omnitrack.book.paper.SETUPS``.
    tolerances : iterable of float
        Tolerances of :math:`\\|e\\|`.
    t_final : float, optional
        Horizon, s; the set-up's own by default (a longer one shows when a slow run settles).

    Returns
    -------
    dict of float to float
        ``tolerance -> t_settle`` (``inf`` if still above the tolerance at the horizon).

    Examples
    --------
    >>> times = settling_times(SETUPS["fig5-7"], [1.0, 0.01])
    >>> {tol: round(t, 2) for tol, t in times.items()}
    {1.0: 65.05, 0.01: 93.71}
    """
    if not isinstance(setup, Setup):
        raise TypeError(f"`setup` must be an omnitrack.book.paper.Setup, got {setup!r}.")
    horizon = setup.t_final if t_final is None else positive_float(t_final, "t_final")
    out = {}
    for tol in tolerances:
        tol = positive_float(tol, "tolerances")
        run = simulate(setup.controller, setup.q_initial, setup.dq_initial, horizon, n_points=2, settle_tol=tol)
        out[tol] = float(run.t_settle)
    return out


def decay_rate(result: SimulationResult, window: tuple) -> float:
    """Exponential decay rate of :math:`\\|e(t)\\|` over a window: minus the least-squares slope
    of :math:`\\log\\|e\\|` against t, 1/s.

    Examples
    --------
    >>> run = figure_simulations(["fig11-12"], time_step=0.1)["fig11-12"]
    >>> round(decay_rate(run, (80.0, 120.0)), 3)
    0.055
    """
    mask = window_mask(result.t, window)
    err = np.linalg.norm(result.e[mask], axis=1)
    if np.any(err <= 0):
        raise ValueError("the tracking error vanishes inside `window`; no decay rate can be fitted.")
    slope = np.polyfit(result.t[mask], np.log(err), 1)[0]
    return float(-slope)


def linear_xy_decay_rate(controller, params: RobotParameters | None = None,
                         reference: HarmonicReference | None = None) -> float:
    r"""Slowest decay rate of the planar tracking error, linearized with the angle on its reference.

    With :math:`e_3 = 0` the first two rows of the error equation (3.5) close on themselves:

    .. math::

        m\,\ddot e + \begin{pmatrix} h + \mu_1 & m_2 \omega \\ -m_2 \omega & h + \mu_2 \end{pmatrix} \dot e
        + \begin{pmatrix} \gamma_1 & 0 \\ 0 & \gamma_2 \end{pmatrix} e = 0,
        \qquad \omega = \dot q^{(0)}_3,

    (the arctangent of (3.17) linearizes to its argument; :math:`\mu = 0` for the controllers
    without velocity feedback). The rate returned is :math:`-\max \operatorname{Re}\lambda` over
    the four eigenvalues. The gyroscopic term :math:`m_2 \omega` of the wheels' spin slows the
    slow mode down.

    Parameters
    ----------
    controller : UnboundedController, BoundedController, PDPlusController or CylindricalController
    params : RobotParameters, optional
        The paper's (4.1) by default.
    reference : HarmonicReference, optional
        The ellipse (4.2) by default; its angle must turn at a constant rate.

    Returns
    -------
    float
        The decay rate, 1/s.

    Examples
    --------
    >>> round(linear_xy_decay_rate(PDPlusController((1.0, 1.0, 0.4))), 4)
    0.0557
    """
    params = RobotParameters.paper() if params is None else params
    reference = HarmonicReference.paper() if reference is None else reference
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {params!r}.")
    if not isinstance(reference, HarmonicReference) or reference.amplitude[2] != 0.0:
        raise ValueError("`reference` must be a HarmonicReference whose angle turns at a constant rate.")
    if isinstance(controller, UnboundedController):
        mu = controller.mu
    elif isinstance(controller, (BoundedController, PDPlusController, CylindricalController)):
        mu = (0.0, 0.0, 0.0)
    else:
        raise TypeError(f"`controller` must be one of the four controllers, got {controller!r}.")
    omega = reference.rate[2]
    m, h, b = params.m, params.h, params.m2 * omega
    damping = np.array([[h + mu[0], b], [-b, h + mu[1]]])
    stiffness = np.diag(controller.gamma[:2])
    system = np.block([[np.zeros((2, 2)), np.eye(2)], [-stiffness / m, -damping / m]])
    return float(-np.linalg.eigvals(system).real.max())

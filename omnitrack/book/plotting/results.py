r"""The paper's figures 2-12, regenerated.

Every function takes a :class:`omnitrack.simulation.SimulationResult` (or several) and options and
returns a new :class:`matplotlib.figure.Figure`. No pyplot state is used: the figures are built
as ``Figure`` objects, so they can be saved with ``fig.savefig`` from a script (as
:func:`omnitrack.book.export.run` does) or shown in a notebook as a cell's last expression. For
the latter the figures carry a ``_repr_png_`` method, so they render inline even before pyplot
has been imported in the kernel.

What each paper figure shows (set-up, quantity, window) is decided in :mod:`omnitrack.book.figure_runs`;
:func:`paper_figure` draws figure ``n`` from it.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from .. import figure_runs as _figure_runs
from ...controllers import UnboundedController
from . import style as _style
from .inline import new_figure as _new_figure

__all__ = ["plot_path", "plot_angle", "plot_stabilizing_terms", "plot_error_norms", "paper_figure"]

# The reference is drawn above the response so that it stays visible where they coincide.
_REFERENCE_STYLE = {"color": "black", "linestyle": "-", "linewidth": 0.9, "zorder": 3}
_RESPONSE_STYLE = {"color": "tab:blue", "linestyle": "--", "linewidth": 1.5, "zorder": 2}
_COMPONENT_COLORS = ("tab:blue", "tab:orange", "tab:green")


def _set_tick_steps(ax, tick_steps):
    """Put the ticks of ``ax`` at multiples of ``tick_steps = (x step, y step)`` (None: automatic)."""
    from matplotlib.ticker import MultipleLocator

    if tick_steps is None:
        return
    try:
        x_step, y_step = tick_steps
    except (TypeError, ValueError):
        raise TypeError(f"`tick_steps` must be a pair (x step, y step), got {tick_steps!r}.") from None
    for axis, step in ((ax.xaxis, x_step), (ax.yaxis, y_step)):
        if step is not None:
            if not float(step) > 0:
                raise ValueError(f"`tick_steps` must be positive, got {tick_steps!r}.")
            axis.set_major_locator(MultipleLocator(float(step)))


def _check_result(result, name="result"):
    from ...simulation import SimulationResult

    if not isinstance(result, SimulationResult):
        raise TypeError(f"`{name}` must be a SimulationResult, got {type(result).__name__}.")
    return result


def plot_path(result, *, title: str | None = None, figsize: tuple = (5.6, 5.0),
              mark_start: bool = True, tick_steps: tuple | None = None) -> Figure:
    """The robot's path in the x-y plane with the reference curve (Figs 2, 5, 8, 12).

    Parameters
    ----------
    result : SimulationResult
        The run; its whole output grid is drawn.
    title : str, optional
        A title above the axes (none by default: the book captions the figure).
    figsize : tuple of 2 floats
        Width and height, inches.
    mark_start : bool
        Mark where the run starts (a circle) and ends (a square), and its position at round
        times along the way (dots labelled with the time), so that overlapping loops can be told
        apart.
    tick_steps : tuple of 2 floats, optional
        Tick spacing ``(x, y)``, m (e.g. the paper's, :data:`omnitrack.book.figure_runs.TICK_STEPS`);
        automatic by default.

    Returns
    -------
    matplotlib.figure.Figure
        One axes, equal scales, legend "reference" / "response" (and the marks).

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.5)["fig2-4"]
    >>> fig = plot_path(run)
    >>> [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    ['reference', 'response', 'start', 'end']
    """
    result = _check_result(result)
    ref = result.reference.evaluate(result.t)[0]
    fig = _new_figure(figsize, title)
    ax = fig.add_subplot()
    ax.plot(ref[:, 0], ref[:, 1], label="reference", **_REFERENCE_STYLE)
    ax.plot(result.q[:, 0], result.q[:, 1], label="response", **_RESPONSE_STYLE)
    if mark_start:
        _style.mark_path(ax, result.t, result.q[:, 0], result.q[:, 1], color=_RESPONSE_STYLE["color"])
    ax.set_xlabel(_style.X)
    ax.set_ylabel(_style.Y)
    ax.set_aspect("equal", adjustable="box")
    _set_tick_steps(ax, tick_steps)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(loc="best", fontsize="small")
    return fig


def plot_angle(result, window: tuple | None = None, *, title: str | None = None,
               figsize: tuple = (6.0, 3.6), tick_steps: tuple | None = None) -> Figure:
    r"""The platform angle :math:`q_3` and its reference against time (Figs 3, 6, 9).

    Parameters
    ----------
    result : SimulationResult
    window : tuple of 2 floats, optional
        Time window, s; the whole run by default.
    title : str, optional
    figsize : tuple of 2 floats
    tick_steps : tuple of 2 floats, optional
        Tick spacing ``(time, angle)``; automatic by default.

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> fig = plot_angle(run, (0.0, 3.0))
    >>> tuple(float(v) for v in fig.axes[0].get_xlim())
    (0.0, 3.0)
    """
    result = _check_result(result)
    mask = _figure_runs.window_mask(result.t, window)
    t = result.t[mask]
    ref = result.reference.evaluate(t)[0][:, 2]
    fig = _new_figure(figsize, title)
    ax = fig.add_subplot()
    ax.plot(t, ref, label=r"reference $q_3^{(0)}(t)$", **_REFERENCE_STYLE)
    ax.plot(t, result.q[mask, 2], label=r"response $q_3(t)$", **_RESPONSE_STYLE)
    ax.set_xlim(t[0], t[-1])
    ax.set_xlabel(_style.TIME)
    ax.set_ylabel(_style.ANGLE)
    _set_tick_steps(ax, tick_steps)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(loc="upper left", fontsize="small")
    return fig


def _term_labels(result, quantity):
    velocity = isinstance(result.controller, UnboundedController)
    if quantity == "position" or (quantity == "force" and not velocity):
        return [rf"$U^{{(2)}}_{j}$" for j in (1, 2, 3)]
    if quantity == "force":
        return [rf"$U^{{(1)}}_{j} + U^{{(2)}}_{j}$" for j in (1, 2, 3)]
    if not velocity:  # no velocity term: the wheel inputs of the position terms alone
        return [rf"$[P^{{-1}}U^{{(2)}}]_{j}$" for j in (1, 2, 3)]
    return [rf"$[P^{{-1}}(U^{{(1)}} + U^{{(2)}})]_{j}$" for j in (1, 2, 3)]


def plot_stabilizing_terms(result, quantity: str = "force", window: tuple | None = None, *,
                           title: str | None = None, figsize: tuple | None = None) -> Figure:
    r"""The stabilizing terms of the control against time (Figs 4, 7, 10, 11).

    Parameters
    ----------
    result : SimulationResult
    quantity : {"force", "position", "wheel"}
        What to draw (see :func:`omnitrack.book.figure_runs.stabilizing_series`): the generalized
        stabilizing forces :math:`U^{(1)} + U^{(2)}` (two panels: the forces along x and y in N,
        the torque in N·m), the position terms :math:`U^{(2)}` alone (same layout), or the wheel
        inputs :math:`P^{-1}(U^{(1)} + U^{(2)})` (N; two panels: each input's range over about
        one turn of the platform across the window, and the inputs themselves over its first 2 s).
    window : tuple of 2 floats, optional
        Time window, s; the whole run by default.
    title : str, optional
    figsize : tuple of 2 floats, optional

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig5-7"], time_step=0.5)["fig5-7"]
    >>> len(plot_stabilizing_terms(run).axes), len(plot_stabilizing_terms(run, "wheel").axes)
    (2, 2)
    """
    result = _check_result(result)
    values = _figure_runs.stabilizing_series(result, quantity)
    mask = _figure_runs.window_mask(result.t, window)
    t, values = result.t[mask], values[mask]
    labels = _term_labels(result, quantity)
    if quantity == "wheel":
        # The wheel inputs oscillate with the platform's spin (10 rad/s on the paper's reference),
        # so over a long run their curves fill a band: the top panel draws each one's envelope
        # (its range over bins of about one turn), the bottom one the curves over a short window.
        fig = _new_figure(figsize or (6.4, 5.0), title)
        top, bottom = fig.subplots(2, 1, height_ratios=(3, 2))
        edges = np.linspace(t[0], t[-1], max(2, min(400, int((t[-1] - t[0]) / 0.6) + 1)))
        which = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, edges.size - 2)
        centers = 0.5 * (edges[:-1] + edges[1:])
        for j in range(3):
            low = np.array([values[which == k, j].min() if np.any(which == k) else np.nan for k in range(centers.size)])
            high = np.array([values[which == k, j].max() if np.any(which == k) else np.nan for k in range(centers.size)])
            top.fill_between(centers, low, high, color=_COMPONENT_COLORS[j], alpha=0.35, linewidth=0,
                             label=labels[j] + " (range)")
        zoom = t <= t[0] + min(2.0, t[-1] - t[0])
        for j in range(3):
            bottom.plot(t[zoom], values[zoom, j], color=_COMPONENT_COLORS[j], linewidth=1.1, label=labels[j])
        top.set_ylabel(_style.WHEEL_INPUT)
        bottom.set_ylabel(_style.WHEEL_INPUT)
        bottom.set_xlabel(_style.TIME)
        for ax in (top, bottom):
            ax.legend(loc="upper right", fontsize="small")
        top.set_xlim(t[0], t[-1])
        bottom.set_xlim(t[0], t[zoom][-1])
        top.set_title("range over each turn, whole run", fontsize="medium")
        bottom.set_title(f"the first {t[zoom][-1] - t[0]:g} s", fontsize="medium")
        return fig
    else:
        fig = _new_figure(figsize or (6.4, 4.6), title)
        top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
        for j in range(2):
            top.plot(t, values[:, j], color=_COMPONENT_COLORS[j], linewidth=1.1, label=labels[j])
        bottom.plot(t, values[:, 2], color=_COMPONENT_COLORS[2], linewidth=1.1, label=labels[2])
        top.set_ylabel("force, N")
        bottom.set_ylabel("torque, N·m")
        axes = [top, bottom]
    for ax in axes:
        ax.grid(True, linewidth=0.4, alpha=0.5)
        ax.legend(loc="upper right", fontsize="small")
        ax.set_xlim(t[0], t[-1])
    axes[-1].set_xlabel(_style.TIME)
    return fig


def plot_error_norms(results: Mapping[str, object], *, tolerances: Sequence[float] = (),
                     title: str | None = None, figsize: tuple = (6.4, 3.8)) -> Figure:
    r"""The tracking error :math:`\|e(t)\|` of several runs on a logarithmic scale.

    Parameters
    ----------
    results : mapping of str to SimulationResult
        Legend label -> run.
    tolerances : sequence of float
        Draw these levels as dotted horizontal lines (e.g. settling tolerances).
    title : str, optional
    figsize : tuple of 2 floats

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> runs = figure_simulations(["fig5-7", "fig8-10"], time_step=1.0)
    >>> fig = plot_error_norms({"bounded": runs["fig5-7"], "PD+": runs["fig8-10"]}, tolerances=[0.01])
    >>> len(fig.axes[0].get_lines())
    3
    """
    if not isinstance(results, Mapping) or not results:
        raise TypeError("`results` must be a non-empty mapping of labels to SimulationResult.")
    fig = _new_figure(figsize, title)
    ax = fig.add_subplot()
    for label, result in results.items():
        result = _check_result(result, f"results[{label!r}]")
        ax.semilogy(result.t, np.linalg.norm(result.e, axis=1), linewidth=1.2, label=str(label))
    for tol in tolerances:
        ax.axhline(float(tol), color="0.4", linestyle=":", linewidth=1.0)
    ax.set_xlabel(_style.TIME)
    ax.set_ylabel(_style.ERROR_NORM)
    ax.grid(True, which="both", linewidth=0.3, alpha=0.5)
    ax.legend(loc="upper right", fontsize="small")
    return fig


_KIND_TITLE = {"path": "Path in the x-y plane", "angle": "Platform angle q3 against time",
               "stabilizing": "Stabilizing terms of the control"}


def paper_figure(number: int, results: Mapping[str, object], *, title: bool = False) -> Figure:
    """Draw the paper's figure ``number`` (2-12) as :data:`omnitrack.book.figure_runs.FIGURES` describes it.

    Parameters
    ----------
    number : int
        The paper's figure number.
    results : mapping of str to SimulationResult
        Runs keyed as ``omnitrack.book.paper.SETUPS`` (from
        :func:`omnitrack.book.figure_runs.figure_simulations`).
    title : bool
        Put a short title with the figure number above it (for stand-alone image files).

    Returns
    -------
    matplotlib.figure.Figure

    Notes
    -----
    The path and angle figures get the tick spacing of the paper's surviving ticks
    (:data:`omnitrack.book.figure_runs.TICK_STEPS`) where any survive.

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> runs = figure_simulations(["fig2-4"], time_step=0.5)
    >>> paper_figure(3, runs, title=True).get_suptitle()
    'Fig. 3. Platform angle q3 against time, controller (3.1)-(3.2)'
    """
    spec = _figure_runs.figure_spec(number)
    result = _figure_runs.figure_result(number, results)
    text = f"Fig. {spec.number}. {_KIND_TITLE[spec.kind]}, controller {spec.controller}" if title else None
    steps = _figure_runs.TICK_STEPS.get(spec.key)
    steps = None if steps is None else (steps["x"], steps["y"])
    if spec.kind == "path":
        return plot_path(result, title=text, tick_steps=steps)
    if spec.kind == "angle":
        return plot_angle(result, spec.window, title=text, tick_steps=steps)
    return plot_stabilizing_terms(result, "force", spec.window, title=text)

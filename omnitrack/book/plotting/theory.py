"""Figures of the model and proof chapters.

Each function returns its :class:`matplotlib.figure.Figure` already closed in pyplot, so a
notebook shows it exactly once, where the cell returns it (not again when the cell ends).
"""
from __future__ import annotations

from typing import Sequence

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure

from .inline import new_figure

__all__ = ["plot_lyapunov", "plot_rate_form_eigenvalue"]


def _as_list(values, labels):
    from ..lyapunov import LyapunovValues

    items = [values] if isinstance(values, LyapunovValues) else list(values)
    if not items or not all(isinstance(v, LyapunovValues) for v in items):
        raise TypeError("`values` must be a LyapunovValues or a non-empty sequence of them "
                        "(from omnitrack.book.lyapunov.lyapunov_values).")
    if labels is None:
        labels = [None] * len(items)
    labels = list(labels)
    if len(labels) != len(items):
        raise ValueError(f"`labels` has {len(labels)} entries for {len(items)} curves.")
    return items, labels


def _shade_increase(ax, vals, color):
    for t0, t1 in vals.increasing_intervals():
        ax.axvspan(t0, t1, color=color, alpha=0.18, lw=0)


def plot_lyapunov(values, *, eps=None, labels: Sequence[str] | None = None,
                  t_max: float | None = None, normalize: bool = False) -> Figure:
    r"""Plot V(t) and its derivative along trajectories: the Lyapunov functions (3.7)/(3.20).

    Left: :math:`V(t)` (log scale). Right: :math:`-\dot V(t)` from (3.12) where it is positive,
    on a log scale, and, if ``eps`` is given, the bound :math:`\varepsilon W(t)` of (3.14)/(3.23),
    :math:`W = \dot e_1^2 + \dot e_2^2 + 2a^2\dot e_3^2`: the bound holds where the solid curve
    lies above the dashed one. Intervals where :math:`\dot V > 0` are shaded in both panels.

    Parameters
    ----------
    values : LyapunovValues or sequence of LyapunovValues
        From :func:`omnitrack.book.lyapunov.lyapunov_values`.
    eps : float or sequence of (float or None), optional
        The epsilon of (3.14)/(3.23) to draw :math:`\varepsilon W` with: one value for all
        curves, or one per curve (``None`` draws no bound for that curve).
    labels : sequence of str, optional
        One legend entry per curve.
    t_max : float, optional
        Right end of the time axis.
    normalize : bool
        Plot :math:`V/V(0)` and :math:`\dot V / V(0)` instead of the values.

    Returns
    -------
    matplotlib.figure.Figure
    """
    items, labels = _as_list(values, labels)
    if eps is None or isinstance(eps, (int, float)):
        eps_list = [eps] * len(items)
    else:
        eps_list = list(eps)
        if len(eps_list) != len(items):
            raise ValueError(f"`eps` has {len(eps_list)} entries for {len(items)} curves.")
    fig = new_figure((10.0, 3.8))
    ax_v, ax_d = fig.subplots(1, 2)
    colors = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (vals, label, eps_k) in enumerate(zip(items, labels, eps_list)):
        color = colors[k % len(colors)]
        scale = vals.V[0] if normalize and vals.V[0] > 0 else 1.0
        ax_v.semilogy(vals.t, vals.V / scale, color=color, label=label)
        rate = np.where(vals.dV < 0, -vals.dV / scale, np.nan)
        ax_d.semilogy(vals.t, rate, color=color,
                      label=(r"$-\dot V$" if label is None else rf"$-\dot V$, {label}"))
        if eps_k is not None:
            ax_d.semilogy(vals.t, eps_k * vals.dissipation / scale, color=color, ls="--", lw=1.0,
                          label=rf"$\varepsilon W$, $\varepsilon$ = {eps_k:.4g}"
                          + ("" if label is None else f", {label}"))
        _shade_increase(ax_v, vals, color)
        _shade_increase(ax_d, vals, color)
    ax_v.set_xlabel("time, s")
    ax_d.set_xlabel("time, s")
    ax_v.set_ylabel(r"$V / V(0)$" if normalize else r"$V$")
    ax_d.set_ylabel(r"$-\dot V / V(0)$" if normalize else r"$-\dot V$")
    if any(lab is not None for lab in labels):
        ax_v.legend(loc="best", fontsize="small")
    if any(lab is not None for lab in labels) or any(x is not None for x in eps_list):
        ax_d.legend(loc="best", fontsize="small")
    for ax in (ax_v, ax_d):
        ax.set_xlim(0.0, t_max if t_max is not None else max(v.t[-1] for v in items))
        ax.grid(True, which="major", alpha=0.3)
    return fig


def plot_rate_form_eigenvalue(t, largest, *, labels: Sequence[str] | None = None) -> Figure:
    r"""Plot the largest eigenvalue of the matrix S of the form (3.12) over time
    (:func:`omnitrack.book.lyapunov.derivative_form_matrix`): where it is positive, some error rate
    makes :math:`\dot V > 0`.

    Parameters
    ----------
    t : array_like, shape (n,)
    largest : array_like, shape (n,) or (m, n)
        The largest eigenvalue at each time, one row per curve.
    labels : sequence of str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    t = np.asarray(t, dtype=float)
    rows = np.atleast_2d(np.asarray(largest, dtype=float))
    if rows.shape[1] != t.size:
        raise ValueError(f"`largest` must have {t.size} columns (one per time), got shape {rows.shape}.")
    labels = [None] * rows.shape[0] if labels is None else list(labels)
    if len(labels) != rows.shape[0]:
        raise ValueError(f"`labels` has {len(labels)} entries for {rows.shape[0]} curves.")
    fig = new_figure((7.0, 3.2))
    ax = fig.subplots()
    for row, label in zip(rows, labels):
        ax.plot(t, row, label=label)
    ax.axhline(0.0, color="black", lw=0.8)
    ax.set_xlabel("time, s")
    ax.set_ylabel(r"largest eigenvalue of $S$")
    ax.set_xlim(t[0], t[-1])
    ax.grid(True, alpha=0.3)
    if any(lab is not None for lab in labels):
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    return fig

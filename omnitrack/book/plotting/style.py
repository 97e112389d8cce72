r"""The book's one figure style: sizes, lines, grid, and the words and units of the axes.

Importing :mod:`omnitrack.book.plotting` applies :data:`RC` to matplotlib (every figure of the
book is drawn by that package). The axis labels the figures share are spelled here once, in
lower case with their unit after a comma and the symbols in mathtext ("time, s",
":math:`e_3`, rad"); :func:`controller_label` and :func:`controller_color` name and colour the
controllers the same way in every figure; :func:`mark_path` puts start, end and time marks on a
path in the plane.
"""
from __future__ import annotations

import numpy as np

__all__ = ["RC", "apply", "TIME", "X", "Y", "ANGLE", "ERROR_NORM", "POSITION_ERROR", "ANGLE_ERROR",
           "WHEEL_INPUT", "ISI_1E7", "controller_label", "controller_color", "mark_path"]

#: The rcParams of the book's figures.
RC = {
    "font.size": 10.0,
    "axes.titlesize": 10.5,
    "axes.labelsize": 10.0,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 9.0,
    "ytick.labelsize": 9.0,
    "lines.linewidth": 1.3,
    "axes.grid": True,
    "grid.linewidth": 0.4,
    "grid.alpha": 0.5,
    "legend.framealpha": 0.85,
    "mathtext.fontset": "dejavusans",
    "axes.formatter.use_mathtext": True,
}

TIME = "time, s"
X = "$x$, m"
Y = "$y$, m"
ANGLE = r"$q_3$, rad"
ERROR_NORM = r"$\|e\|$, m and rad"
POSITION_ERROR = r"$\|(e_1, e_2)\|$, m"
ANGLE_ERROR = r"$e_3$, rad"
WHEEL_INPUT = r"wheel input $U_j$, N"
ISI_1E7 = r"ISI, $10^7$ N$^2\cdot$s"

_LABELS = {"unbounded": "unbounded (3.1)-(3.2)", "bounded": "bounded (3.16)-(3.17)", "pdplus": "PD+ (4.7)",
           "cylindrical": "cylindrical (4.9)-(4.10)", "computed_torque": "computed torque"}
_COLORS = {"unbounded": "tab:blue", "bounded": "tab:orange", "pdplus": "tab:green", "cylindrical": "tab:red",
           "computed_torque": "tab:purple"}


def apply() -> None:
    """Set :data:`RC` in matplotlib's rcParams."""
    import matplotlib

    matplotlib.rcParams.update(RC)


def controller_label(name: str) -> str:
    """The legend label of a controller by its name (``"bounded"``, ...), with its equations.

    >>> controller_label("pdplus")
    'PD+ (4.7)'
    """
    if name not in _LABELS:
        raise ValueError(f"`name` must be one of {', '.join(_LABELS)}, got {name!r}.")
    return _LABELS[name]


def controller_color(name: str) -> str:
    """The colour of a controller by its name, the same in every figure.

    >>> controller_color("bounded")
    'tab:orange'
    """
    if name not in _COLORS:
        raise ValueError(f"`name` must be one of {', '.join(_COLORS)}, got {name!r}.")
    return _COLORS[name]


def mark_path(ax, t, x, y, *, every: float | None = None, color: str = "tab:blue", label_times: bool = True):
    """Start, end and time marks on the path ``(x(t), y(t))`` drawn on ``ax``.

    A circle at the start, a square at the end, and small dots every ``every`` seconds (by
    default about eight marks over the run, at a round step), each labelled with its time when
    ``label_times``. Returns the step used, s (0 when there is none).

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> from matplotlib.figure import Figure
    >>> ax = Figure().add_subplot()
    >>> t = np.linspace(0, 50, 501)
    >>> mark_path(ax, t, np.cos(t), np.sin(t))
    5.0
    """
    t, x, y = (np.asarray(v, dtype=float) for v in (t, x, y))
    if not (t.shape == x.shape == y.shape) or t.ndim != 1 or t.size < 2:
        raise ValueError("`t`, `x` and `y` must be one-dimensional of one length >= 2.")
    ax.plot(x[0], y[0], "o", color=color, markersize=6, markeredgecolor="black", zorder=5, label="start")
    ax.plot(x[-1], y[-1], "s", color=color, markersize=6, markeredgecolor="black", zorder=5, label="end")
    span = t[-1] - t[0]
    if every is None:
        raw = span / 8.0
        power = 10.0 ** np.floor(np.log10(raw)) if raw > 0 else 0.0
        every = 0.0 if power == 0.0 else float(min((1, 2, 5, 10), key=lambda m: abs(m * power - raw)) * power)
    if every and every > 0:
        marks = np.arange(t[0] + every, t[-1], every)
        xm, ym = np.interp(marks, t, x), np.interp(marks, t, y)
        ax.plot(xm, ym, ".", color="black", markersize=4, zorder=5)
        if label_times:
            for tm, a, b in zip(marks, xm, ym):
                ax.annotate(f"{tm:g} s", (a, b), textcoords="offset points", xytext=(3, 3), fontsize=7,
                            color="0.25")
    return float(every or 0.0)

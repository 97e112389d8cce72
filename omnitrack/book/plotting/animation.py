r"""The robot, moving: an animation of the platform on its reference with its wheel inputs, its errors
and a phase portrait.

The platform is drawn as in :mod:`omnitrack.model`: wheel :math:`j` at distance :math:`a` from the
center C, at the angle :math:`q_3 + \theta_j`, :math:`\theta_j = 2\pi(j-1)/3`, rolling along
:math:`(\sin(q_3+\theta_j), -\cos(q_3+\theta_j))`; the mass center :math:`C_0` lies at distance
:math:`d` from C at the angle :math:`q_3 + \alpha` (:func:`platform_outline`).

:func:`motion_animation` builds a :class:`MotionAnimation` of one run: at the top the whole path
with the reference curve, and a window of a few metres that follows the robot, with the platform
and the reference pose drawn to scale and turned back by the reference angle, so that the robot
shows its heading error; below, the wheel inputs against time with a cursor, and a bound on them
with the intervals above it (:func:`above_bound`). Its frames are at the times of
:func:`heading_clock`, which slows down while the heading error moves (:func:`heading_travel`
measures how far it moves between frames). :func:`animation_html` turns it into
self-contained HTML (matplotlib's JavaScript player, as ``FuncAnimation.to_jshtml`` writes it,
with the frames embedded as palette PNGs and the buttons as text, so that nothing is fetched from
the network), with an element id that does not change from run to run; :func:`write_animation`
writes it as an HTML page or as a GIF. :meth:`MotionAnimation.to_funcanimation` gives the same
frames as a :class:`matplotlib.animation.FuncAnimation` for an interactive backend.

:func:`plot_error_components` draws :math:`e_1, e_2` (m), :math:`e_3` (rad) and :math:`\|e\|`
against time for several runs, with each run's settling time
:attr:`~omnitrack.simulation.SimulationResult.t_settle`, and :func:`plot_phase_portrait` the angle
error in the plane :math:`(e_3, \dot e_3)` with the equilibria of the angle term marked.
"""
from __future__ import annotations

import hashlib
import math
import os
import re
from typing import Mapping

import numpy as np
from matplotlib.figure import Figure

from ...cli import files as _files
from ..._validation import finite_float, integer, positive_float
from ...parameters import RobotParameters
from .inline import new_figure as _new_figure
from .inline import nonempty_mapping

__all__ = ["MOTION_RUNS", "FRAME_DPI", "FRAME_COLORS", "platform_outline", "frame_times", "heading_clock",
           "heading_travel", "above_bound", "MotionAnimation", "motion_animation", "animation_html",
           "write_animation", "plot_error_components", "plot_phase_portrait"]

#: The runs the book animates: key of ``omnitrack.book.paper.SETUPS`` -> (title, last time shown, s).
#: The unbounded controller settles (within 1 cm) in about 14 s of its 50 s, so its animation stops at 20 s;
#: the two others are shown over the paper's 120 s.
MOTION_RUNS = {
    "fig2-4": ("unbounded (3.1)-(3.2), the run of Figs 2-4", 20.0),
    "fig5-7": ("bounded (3.16)-(3.17), the run of Figs 5-7", 120.0),
    "fig11-12": ("PD+ (4.7) with the gains (4.8), the run of Figs 11-12", 120.0),
}

_THETA = 2.0 * np.pi * np.arange(3) / 3.0
# The styles of omnitrack.book.plotting.results: reference black, response blue.
_ROBOT = {"edge": "tab:blue", "face": "#c6dbef", "wheel": "#08306b", "mass": "tab:red", "trail": "tab:blue"}
_REF = {"edge": "0.45", "face": "0.92", "wheel": "0.55", "mass": "#f4a6a6", "curve": "black"}
_COMPONENT_COLORS = ("tab:blue", "tab:orange", "tab:green")
_WHEEL_COLORS = ("#1b9e77", "#d95f02", "#7570b3")
_BOUND = "tab:red"


def _check_result(result, name="result"):
    from ...simulation import SimulationResult

    if not isinstance(result, SimulationResult):
        raise TypeError(f"`{name}` must be a SimulationResult, got {type(result).__name__}.")
    return result


def platform_outline(pose, params: RobotParameters | None = None) -> dict:
    r"""The points of the platform in the pose :math:`(x, y, q_3)`, in the world frame (m).

    Parameters
    ----------
    pose : sequence of 3 floats, or array of shape (n, 3)
        :math:`(x, y, q_3)` of the center C (m) and the heading (rad); several poses at once as rows.
    params : RobotParameters, optional
        The robot (default: the paper's (4.1)); its ``a``, ``r``, ``d`` and ``alpha`` are used.

    Returns
    -------
    dict of numpy arrays
        ``"center"`` (..., 2): C; ``"wheels"`` (..., 3, 2): the wheel centers, the corners of the
        triangle; ``"rolling"`` (..., 3, 2, 2): a segment of length :math:`2r` along each wheel's
        rolling direction, centered on the wheel; ``"mass_center"`` (..., 2): :math:`C_0`.

    Examples
    --------
    >>> g = platform_outline((0.0, 0.0, 0.0))
    >>> g["wheels"][0].tolist(), g["rolling"][0].round(3).tolist()   # wheel 1 on the x1 axis
    ([0.25, 0.0], [[0.25, -0.1], [0.25, 0.1]])
    >>> g["mass_center"].round(4).tolist()   # d = 0.05 m at alpha = pi/6 in (4.1)
    [0.0433, 0.025]
    >>> platform_outline((0.0, 0.0, float("nan")))
    Traceback (most recent call last):
    ...
    ValueError: `pose` must be finite (x, y, q3) rows, got shape (3,) with a non-finite entry.
    """
    params = RobotParameters.paper() if params is None else params
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {type(params).__name__}.")
    try:
        pose = np.asarray(pose, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"`pose` must be numbers (x, y, q3), got {pose!r}.") from None
    if pose.ndim not in (1, 2) or pose.shape[-1] != 3:
        raise ValueError(f"`pose` must have shape (3,) or (n, 3), got {pose.shape}.")
    if not np.isfinite(pose).all():
        raise ValueError(f"`pose` must be finite (x, y, q3) rows, got shape {pose.shape} with a "
                         f"non-finite entry.")
    center = pose[..., :2]
    beta = pose[..., 2:3] + _THETA                                  # (..., 3)
    wheels = center[..., None, :] + params.a * np.stack([np.cos(beta), np.sin(beta)], axis=-1)
    rolling = np.stack([np.sin(beta), -np.cos(beta)], axis=-1)       # (..., 3, 2)
    ends = np.stack([wheels + params.r * rolling, wheels - params.r * rolling], axis=-2)
    heading = pose[..., 2] + params.alpha
    mass = center + params.d * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    return {"center": center, "wheels": wheels, "rolling": ends, "mass_center": mass}


def frame_times(t_end: float, n_frames: int, power: float = 2.0) -> np.ndarray:
    r"""A clock that does not look at the run: :math:`t_k = t_\mathrm{end}\,(k/(n-1))^p`, :math:`k = 0, \dots, n-1`.

    With ``power`` above 1 the clock runs slowly at the start and faster later; ``power = 1``
    spaces the frames evenly. :func:`motion_animation` uses :func:`heading_clock` unless it is
    given these times.

    Examples
    --------
    >>> frame_times(8.0, 5).tolist()
    [0.0, 0.5, 2.0, 4.5, 8.0]
    >>> frame_times(8.0, 1)
    Traceback (most recent call last):
    ...
    ValueError: `n_frames` must be an integer >= 2, got 1.
    """
    t_end = positive_float(t_end, "t_end")
    n_frames = integer(n_frames, "n_frames", minimum=2)
    power = positive_float(power, "power")
    return t_end * np.linspace(0.0, 1.0, n_frames) ** power


def _t_end(result, t_end):
    t_end = float(result.t[-1]) if t_end is None else positive_float(t_end, "t_end")
    if t_end > result.t[-1] + 1e-9:
        raise ValueError(f"`t_end` must not exceed the run's last output time {result.t[-1]:g} s, got {t_end!r}.")
    return min(t_end, float(result.t[-1]))


def _heading_travel_curve(result, t_end):
    """The output times up to ``t_end`` (``t_end`` included) and the distance the heading error
    :math:`e_3` has travelled by each, :math:`\\int_0^t |\\dot e_3|`, on the grid (rad)."""
    inside = result.t < t_end
    t = np.append(result.t[inside], t_end)
    e3 = np.append(result.e[inside, 2], np.interp(t_end, result.t, result.e[:, 2]))
    return t, np.concatenate([[0.0], np.cumsum(np.abs(np.diff(e3)))])


def heading_clock(result, t_end: float | None = None, n_frames: int = 72, share: float = 0.5) -> np.ndarray:
    r"""Frame times that slow down while the heading error :math:`e_3` moves.

    A step from one frame to the next spends a share of its budget on time and a share on the
    distance the heading error travels, :math:`\int |\dot e_3|\,dt`: frame :math:`k` is at the
    time :math:`t_k` where

    .. math:: \frac{1}{\theta}\int_0^{t_k} |\dot e_3|\,dt + \frac{t_k}{\Delta} = k,
       \qquad \theta = \frac{\int_0^{T} |\dot e_3|\,dt}{s\,(n-1)}, \quad \Delta = \frac{T}{(1-s)\,(n-1)},

    with :math:`T` = ``t_end``, :math:`n` = ``n_frames`` and :math:`s` = ``share``. So between
    two frames the heading error travels at most :math:`\theta` (rad) and the clock advances at
    most :math:`\Delta` (s); a share :math:`s` of the steps goes to the heading, the rest to time
    (:func:`heading_travel` measures what each step got). The travel is summed on the run's
    output grid, which must be fine enough to follow :math:`e_3` (0.01 s for the book's runs).

    Parameters
    ----------
    result : SimulationResult
    t_end : float, optional
        Last frame's time, s (default: the run's last output time).
    n_frames : int
    share : float
        Between 0 and 1 (exclusive).

    Returns
    -------
    numpy.ndarray
        ``n_frames`` increasing times from 0 to ``t_end``, s.

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> t = heading_clock(run, 20.0, 72)
    >>> float(t[-1]), bool(t[1] < 0.02), bool(t[-1] - t[-2] < 20.0 / 35)
    (20.0, True, True)
    """
    result = _check_result(result)
    t_end = _t_end(result, t_end)
    n_frames = integer(n_frames, "n_frames", minimum=2)
    share = positive_float(share, "share")
    if share >= 1.0:
        raise ValueError(f"`share` must lie between 0 and 1, got {share!r}.")
    t, travel = _heading_travel_curve(result, t_end)
    steps = n_frames - 1
    if travel[-1] <= 0.0:                 # the heading error never moves: an even clock
        return np.linspace(0.0, t_end, n_frames)
    theta, delta = travel[-1] / (share * steps), t_end / ((1.0 - share) * steps)
    budget = travel / theta + (t - t[0]) / delta            # increasing, from 0 to `steps`
    times = np.interp(np.arange(n_frames, dtype=float), budget, t)
    times[0], times[-1] = 0.0, t_end
    return times


def heading_travel(result, times) -> np.ndarray:
    r"""How far the heading error :math:`e_3` travels between consecutive frame times, rad.

    :math:`\int_{t_k}^{t_{k+1}} |\dot e_3|\,dt` on the run's output grid (linear between grid
    points, as the frames interpolate the poses): a bound on how much the robot turns relative to
    its reference from one frame to the next.

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> round(float(heading_travel(run, frame_times(20.0, 72)).max()), 2)    # the squared clock
    0.49
    >>> round(float(heading_travel(run, heading_clock(run, 20.0, 72)).max()), 2)
    0.13
    """
    result = _check_result(result)
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size < 2 or not np.all(np.diff(times) > 0) or times[0] < result.t[0] - 1e-9:
        raise ValueError("`times` must be at least two increasing times within the run.")
    t, travel = _heading_travel_curve(result, _t_end(result, float(times[-1])))
    return np.diff(np.interp(times, t, travel))


def above_bound(result, bound: float, t_end: float | None = None, rtol: float = 1e-9) -> np.ndarray:
    r"""The time intervals in which the largest wheel input :math:`\max_j |U_j(t)|` is above ``bound``.

    The inputs are the commanded ones (``SimulationResult.U``) on the run's output grid; each
    crossing is placed by linear interpolation between the two grid points around it. A value
    within ``rtol`` of the bound (relatively) counts as on it, not above: a run whose peak *is*
    the bound (the bounded controller's own run, for the bound taken from it) is never above it,
    whatever the last bits of the arithmetic.

    Parameters
    ----------
    result : SimulationResult
    bound : float
        N.
    t_end : float, optional
        Only up to this time, s (default: the whole run).
    rtol : float
        Relative margin, 0 or more.

    Returns
    -------
    numpy.ndarray, shape (k, 2)
        Start and end of each interval, s; their total length is ``np.ptp(.., axis=1).sum()``.

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> above_bound(run, 1000.0).round(2).tolist()
    [[0.0, 0.64]]
    >>> above_bound(run, 1e4).shape
    (0, 2)
    """
    result = _check_result(result)
    bound = positive_float(bound, "bound")
    rtol = finite_float(rtol, "rtol")
    if rtol < 0:
        raise ValueError(f"`rtol` must be 0 or more, got {rtol!r}.")
    t_end = _t_end(result, t_end)
    shown = result.t <= t_end
    t = result.t[shown]
    excess = np.abs(result.U[shown]).max(axis=1) - bound * (1.0 + rtol)
    if t[-1] < t_end:                                     # the last stretch, to t_end itself
        t = np.append(t, t_end)
        excess = np.append(excess, np.interp(t_end, result.t, np.abs(result.U).max(axis=1)) - bound * (1.0 + rtol))
    above = excess > 0
    flips = np.flatnonzero(above[1:] != above[:-1])      # a crossing between flips[i] and flips[i] + 1
    crossings = t[flips] + (t[flips + 1] - t[flips]) * excess[flips] / (excess[flips] - excess[flips + 1])
    edges = list(crossings)
    if above[0]:
        edges.insert(0, float(t[0]))
    if above[-1]:
        edges.append(float(t[-1]))
    return np.asarray(edges, dtype=float).reshape(-1, 2)


def _draw_platform(ax, style, zorder, label=None):
    """Animated artists for one platform: triangle, three wheel bars, center, mass center."""
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Polygon

    triangle = Polygon(np.zeros((3, 2)), closed=True, facecolor=style["face"], edgecolor=style["edge"],
                       lw=1.2, zorder=zorder, label=label)
    ax.add_patch(triangle)
    wheels = LineCollection(np.zeros((3, 2, 2)), colors=style["wheel"], linewidths=3.0, zorder=zorder + 0.1,
                            capstyle="butt")
    ax.add_collection(wheels)
    center, = ax.plot([], [], "+", color=style["edge"], ms=6, mew=1.2, zorder=zorder + 0.2)
    mass, = ax.plot([], [], "o", color=style["mass"], ms=5, zorder=zorder + 0.3)
    return [triangle, wheels, center, mass]


def _update_platform(artists, outline, k, origin):
    triangle, wheels, center, mass = artists
    triangle.set_xy(outline["wheels"][k] - origin)
    wheels.set_segments(outline["rolling"][k] - origin)
    center.set_data([outline["center"][k, 0] - origin[0]], [outline["center"][k, 1] - origin[1]])
    mass.set_data([outline["mass_center"][k, 0] - origin[0]], [outline["mass_center"][k, 1] - origin[1]])


class MotionAnimation:
    r"""An animation of one run, made by :func:`motion_animation`; render it with :meth:`html`.

    The figure's static part (axes, reference curve, legends) is drawn once; each frame redraws
    only what moves (the artists in :attr:`animated`), which keeps a frame to a few milliseconds.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
        A plain figure (no pyplot state): a notebook does not display it by itself.
    times : numpy.ndarray
        The time of each frame, s.
    interval : int
        Delay between frames when played, ms.
    animated : list of matplotlib.artist.Artist
        What :meth:`update` changes.
    """

    def __init__(self, figure, times, update, animated, interval):
        self.figure, self.times, self._update = figure, np.asarray(times), update
        self.animated, self.interval = list(animated), int(interval)

    def __len__(self) -> int:
        return int(self.times.size)

    def __repr__(self) -> str:
        return f"<MotionAnimation: {len(self)} frames, t = 0 to {self.times[-1]:g} s>"

    def update(self, k: int) -> list:
        """Set the animated artists to frame ``k``; return them."""
        k = integer(k, "k", minimum=0)
        if k >= len(self):
            raise ValueError(f"`k` must be a frame index below {len(self)}, got {k!r}.")
        self._update(k)
        return self.animated

    def frames(self, dpi: int = 80):
        """The frames as RGB :class:`PIL.Image.Image` objects, rendered at ``dpi``, one by one."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from PIL import Image

        dpi = integer(dpi, "dpi")
        fig = self.figure
        saved_dpi = fig.dpi
        fig.set_dpi(dpi)
        try:
            canvas = FigureCanvasAgg(fig)
            for artist in self.animated:
                artist.set_animated(True)
            canvas.draw()                    # the static part, animated artists left out
            background = canvas.copy_from_bbox(fig.bbox)
            for k in range(len(self)):
                self._update(k)
                canvas.restore_region(background)
                for artist in self.animated:
                    (artist.axes or fig).draw_artist(artist)
                yield Image.fromarray(np.asarray(canvas.buffer_rgba())).convert("RGB")
        finally:
            fig.set_dpi(saved_dpi)

    def to_funcanimation(self):
        """A :class:`matplotlib.animation.FuncAnimation` of the same frames, for interactive backends."""
        from matplotlib.animation import FuncAnimation

        return FuncAnimation(self.figure, self.update, frames=len(self), interval=self.interval,
                             repeat=False)

    def html(self, name: str = "motion", **options) -> str:
        """The animation as self-contained HTML; see :func:`animation_html`."""
        return animation_html(self, name=name, **options)

    def _repr_html_(self) -> str:
        return self.html()


def motion_animation(result, *, t_end: float | None = None, n_frames: int = 72, times=None, share: float = 0.5,
                     heading: str = "error", input_bound: float | None = None, window: float = 3.0,
                     title: str | None = None, figsize=(7.2, 5.4), interval: int = 100) -> MotionAnimation:
    r"""An animation of one run: the whole path, a window that follows the robot, and the wheel inputs.

    Top left: the reference curve over ``[0, t_end]`` (black), the path of C so far (blue,
    dashed), the robot's center (blue dot) and the reference point (black ring), and the time
    above it.
    Top right: a square window of side ``window`` centred on C, in coordinates relative to C,
    with the platform (the triangle through the wheel centers, the wheels as short bars along
    their rolling directions, C as a cross, the mass center :math:`C_0` as a red dot) and the
    reference pose drawn the same way in grey; while the reference is outside the window an arrow
    points to it, with its distance. With ``heading="error"`` both platforms are drawn turned
    back by the reference angle :math:`q_3^{(0)}(t)`: the reference always points the same way,
    and the robot is turned from it by the heading error :math:`e_3`, printed in the corner
    (the positions stay in the plane's axes). With ``heading="world"`` both are drawn as they
    are, and at the reference's 10 rad/s a frame step of more than a few hundredths of a second
    makes the orientation jump. Bottom: the wheel inputs :math:`U_1, U_2, U_3` (N, the commanded
    ones, ``SimulationResult.U``) against time, with a cursor at the frame's time; with
    ``input_bound`` also the lines :math:`\pm` bound and a red mark above each interval in which
    an input is above it (:func:`above_bound`).

    Parameters
    ----------
    result : SimulationResult
        The run (the platform's geometry is taken from ``result.params``); its output grid should
        be fine (0.01 s or less), since the poses are interpolated linearly between grid points.
    t_end : float, optional
        Last time shown, s (default: the run's last output time).
    n_frames : int
        Number of frames, at the times :func:`heading_clock` ``(result, t_end, n_frames, share)``.
    times : array of floats, optional
        The frame times instead (e.g. :func:`frame_times`), increasing, from 0 to ``t_end``;
        ``n_frames`` and ``share`` are then not used.
    share : float
        The share of the clock's steps spent on the heading error's travel (:func:`heading_clock`).
    heading : {"error", "world"}
        How the window draws the platforms' orientation (see above).
    input_bound : float, optional
        A bound on the wheel inputs to draw, N.
    window : float
        Side of the following window, m.
    title : str, optional
        A title above the panels.
    figsize : tuple of 2 floats
        Inches; at the book's 80 dpi the default is 576 px wide, as the page shows it.
    interval : int
        Delay between frames when played, ms.

    Returns
    -------
    MotionAnimation

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> anim = motion_animation(run, t_end=10.0, n_frames=3, input_bound=500.0)
    >>> anim, [ax.get_xlabel() for ax in anim.figure.axes]
    (<MotionAnimation: 3 frames, t = 0 to 10 s>, ['x, m', '$x - x_C$, m', 'time, s'])
    """
    result = _check_result(result)
    t_end = _t_end(result, t_end)
    window = positive_float(window, "window")
    interval = integer(interval, "interval")
    if heading not in ("error", "world"):
        raise ValueError(f"`heading` must be 'error' or 'world', got {heading!r}.")
    if times is None:
        times = heading_clock(result, t_end, n_frames, share)
    else:
        try:
            times = np.asarray(times, dtype=float)
        except (TypeError, ValueError):
            raise TypeError(f"`times` must be numbers, got {times!r}.") from None
        if (times.ndim != 1 or times.size < 2 or not np.all(np.isfinite(times)) or not np.all(np.diff(times) > 0)
                or times[0] < 0.0 or times[-1] > t_end + 1e-9):
            raise ValueError(f"`times` must be at least two increasing times from 0 to `t_end` = {t_end:g} s.")
    if input_bound is not None:
        input_bound = positive_float(input_bound, "input_bound")
    params = result.params
    pose = np.stack([np.interp(times, result.t, result.q[:, i]) for i in range(3)], axis=-1)
    ref_pose = result.reference.evaluate(times)[0]
    e3 = pose[:, 2] - ref_pose[:, 2]
    if heading == "error":
        pose, ref_pose = pose.copy(), ref_pose.copy()
        pose[:, 2], ref_pose[:, 2] = e3, 0.0
    robot, ref = platform_outline(pose, params), platform_outline(ref_pose, params)

    fig = Figure(figsize=figsize, layout="constrained")
    if title:
        fig.suptitle(title, fontsize=10)
    top, bottom = fig.subfigures(2, 1, height_ratios=(3.3, 1.9))
    whole, near = top.subplots(1, 2)
    curve_t = np.linspace(0.0, t_end, max(400, int(t_end * 40)))
    curve = result.reference.evaluate(curve_t)[0]
    whole.plot(curve[:, 0], curve[:, 1], color=_REF["curve"], lw=0.8, label="reference $q^{(0)}$")
    trail, = whole.plot([], [], color=_ROBOT["trail"], lw=1.0, ls="--", label="path of C")
    dot, = whole.plot([], [], "o", color=_ROBOT["edge"], ms=5, zorder=5)
    ring, = whole.plot([], [], "o", mfc="none", mec="black", ms=7, zorder=5)
    clock = whole.text(0.5, 1.02, "", transform=whole.transAxes, ha="center", va="bottom", fontsize=9.5)
    shown = result.t <= t_end + 1e-9
    everything = np.concatenate([curve[:, :2], result.q[shown, :2]])
    low, high = everything.min(axis=0), everything.max(axis=0)
    pad = 0.06 * (high - low).max()
    whole.set_xlim(low[0] - pad, high[0] + pad)
    whole.set_ylim(low[1] - pad, high[1] + pad)
    whole.set_aspect("equal")
    whole.set_xlabel("x, m")
    whole.set_ylabel("y, m")

    half = 0.5 * window
    ref_artists = _draw_platform(near, _REF, 2, label="reference pose")
    robot_artists = _draw_platform(near, _ROBOT, 3, label="robot")
    near.set_xlim(-half, half)
    near.set_ylim(-half, half)
    near.set_aspect("equal")
    near.set_xlabel("$x - x_C$, m")
    near.set_ylabel("$y - y_C$, m")
    if heading == "error":
        near.set_title(f"{window:g} m around C, turned back by $q_3^{{(0)}}(t)$", fontsize=9.5)
    else:
        near.set_title(f"{window:g} m window following the robot", fontsize=9.5)
    readout = near.text(0.03, 0.97, "", transform=near.transAxes, ha="left", va="top", fontsize=9.5, zorder=6,
                        bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=1.5))
    from matplotlib.lines import Line2D

    handles = [whole.lines[0], trail,
               Line2D([], [], ls="none", marker="o", mfc="none", mec="black", ms=7, label="reference point"),
               robot_artists[0], ref_artists[0],
               Line2D([], [], ls="none", marker="o", color=_ROBOT["mass"], ms=5, label="mass center $C_0$")]
    top.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8.5, frameon=False)
    pointer = near.annotate("", xy=(0, 0), xytext=(0, 0), fontsize=8.5, color="0.3", ha="center", va="center",
                            arrowprops=dict(arrowstyle="->", color="0.3"))
    k_trail = np.searchsorted(result.t, times, side="right")

    inputs = bottom.subplots()
    U = result.U[shown]
    U_frames = np.stack([np.interp(times, result.t, result.U[:, j]) for j in range(3)], axis=-1)
    for j in range(3):
        inputs.plot(result.t[shown], U[:, j], color=_WHEEL_COLORS[j], lw=0.6, label=f"$U_{j + 1}$")
    handles = [Line2D([], [], color=_WHEEL_COLORS[j], lw=1.5, label=f"$U_{j + 1}$") for j in range(3)]
    peak = float(np.abs(U).max())
    scale = 1.1 * max(peak, input_bound or 0.0)
    if input_bound is not None:
        for sign in (1.0, -1.0):
            bound_line = inputs.axhline(sign * input_bound, color=_BOUND, ls="--", lw=0.9,
                                        label=f"bound $\\pm${input_bound:.0f} N")
        handles.append(bound_line)
        spans = above_bound(result, input_bound, t_end)
        if spans.size:
            from matplotlib.transforms import blended_transform_factory

            marks, = inputs.plot(spans.mean(axis=1), np.full(len(spans), 0.97), "v", color=_BOUND, ms=5,
                                 transform=blended_transform_factory(inputs.transData, inputs.transAxes),
                                 label=f"above it ({np.ptp(spans, axis=1).sum():.2f} s in all)")
            handles.append(marks)
            scale *= 1.08                 # room for the marks above the curves
    cursor = inputs.axvline(0.0, color="0.2", lw=0.9)
    values = inputs.scatter(np.full(3, times[0]), U_frames[0], s=18, c=list(_WHEEL_COLORS), edgecolors="black",
                            linewidths=0.6, zorder=5)
    inputs.set_xlim(0.0, t_end)
    inputs.set_ylim(-scale, scale)
    inputs.set_xlabel("time, s")
    inputs.set_ylabel("wheel input, N")
    bottom.legend(handles=handles, loc="outside upper center", ncols=len(handles), fontsize=8.5, frameon=False,
                  handlelength=1.5, columnspacing=1.2)

    def update(k):
        trail.set_data(result.q[:k_trail[k], 0], result.q[:k_trail[k], 1])
        dot.set_data([pose[k, 0]], [pose[k, 1]])
        ring.set_data([ref_pose[k, 0]], [ref_pose[k, 1]])
        clock.set_text(f"whole path, t = {times[k]:.2f} s")
        shown = round(float(e3[k]), 3) + 0.0  # no "-0.000": a rounded zero has no sign
        readout.set_text(f"$e_3$ = {shown:+.3f} rad".replace("-", "\u2212") if heading == "error" else "")
        origin = pose[k, :2]
        _update_platform(robot_artists, robot, k, origin)
        _update_platform(ref_artists, ref, k, origin)
        offset = ref_pose[k, :2] - origin
        distance = float(np.hypot(*offset))
        if distance > 0.45 * window:
            direction = offset / distance
            pointer.xy = tuple(0.45 * window * direction)
            pointer.set_position(tuple(0.28 * window * direction))
            pointer.set_text(f"reference\n{distance:.1f} m")
            pointer.set_visible(True)
        else:
            pointer.set_visible(False)
        cursor.set_xdata([times[k], times[k]])
        values.set_offsets(np.column_stack([np.full(3, times[k]), U_frames[k]]))

    update(0)
    # Lay the figure out once, with the first frame in place, and keep that layout.
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    fig.set_layout_engine("none")
    animated = [trail, dot, ring, clock, readout, *ref_artists, *robot_artists, pointer, cursor, values]
    return MotionAnimation(fig, times, update, animated, interval)


_ID = re.compile(r"_anim_img([0-9a-f]{32})")
# matplotlib's player draws its buttons with Font Awesome, fetched from a CDN; the book is read
# offline, so the stylesheet link goes and each icon becomes plain text.
_ICON_LINK = re.compile(r'<link rel="stylesheet"\s+href="https?://[^"]*font-awesome[^"]*">\s*')
_ICON = re.compile(r'<i class="fa (fa-[a-z-]+)( fa-flip-horizontal)?"></i>')
_ICON_TEXT = {"fa-minus": "\u2212", "fa-plus": "+", "fa-fast-backward": "|\u25c0\u25c0",
              "fa-step-backward": "|\u25c0", "fa-pause": "\u275a\u275a", "fa-step-forward": "\u25b6|",
              "fa-fast-forward": "\u25b6\u25b6|"}


def _offline_player(html: str) -> str:
    """matplotlib's player HTML without the Font Awesome stylesheet, its icons as text."""
    html = _ICON_LINK.sub("", html)

    def text(match):
        if match.group(1) == "fa-play":
            return "\u25c0" if match.group(2) else "\u25b6"
        return _ICON_TEXT.get(match.group(1), match.group(1))

    return _ICON.sub(text, html)

#: Resolution (dots per inch) and palette size of the embedded frames.
FRAME_DPI = 80
FRAME_COLORS = 128


def _palette_png(image, colors: int, unchanged=None) -> bytes:
    """``image`` as a PNG with a palette of ``colors`` colours, without dithering.

    With ``unchanged`` (a boolean array of the image's height and width), those pixels are made
    transparent: the PNG is then an overlay, to be shown over the image it was compared with.
    """
    import io

    from PIL import Image

    if unchanged is None:
        image = image.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        options = {}
    else:
        quantized = image.quantize(colors=colors - 1, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        palette = quantized.getpalette()[:3 * (colors - 1)]
        palette += [255, 255, 255] * (colors - len(palette) // 3)      # the last entry: transparent
        indices = np.asarray(quantized).copy()
        indices[unchanged] = colors - 1
        image = Image.fromarray(indices, mode="P")
        image.putpalette(palette)
        options = {"transparency": colors - 1}
    buffer = io.BytesIO()
    image.save(buffer, format="png", optimize=True, **options)
    return buffer.getvalue()


def _overlay_frames(animation, dpi: int, colors: int):
    """The frames as PNGs: the first whole, each later one an overlay of what differs from the first."""
    first = None
    for image in animation.frames(dpi):
        pixels = np.asarray(image)
        if first is None:
            first = pixels
            yield _palette_png(image, colors)
        else:
            yield _palette_png(image, colors, unchanged=np.all(pixels == first, axis=-1))


# The player shows the first frame as the background of its image, under the overlays.
_BACKGROUND = ('    document.getElementById(img_id).style.background =\n'
               '        "url(" + frames[0] + ") 0 0 / 100% 100% no-repeat";\n')
_TIMEOUT = "    /* set a timeout to make sure all the above elements are created before"


def _check_animation(animation):
    if not isinstance(animation, MotionAnimation):
        raise TypeError(f"`animation` must be a MotionAnimation (from motion_animation), "
                        f"got {type(animation).__name__}.")
    return animation


def animation_html(animation, *, name: str = "motion", embed_limit: float = 3.0,
                   default_mode: str = "once", dpi: int = FRAME_DPI, colors: int = FRAME_COLORS) -> str:
    """The animation as self-contained HTML: matplotlib's JavaScript player with the frames embedded.

    The player is matplotlib's (:class:`matplotlib.animation.HTMLWriter`, as in
    ``FuncAnimation.to_jshtml``); each frame is a PNG at ``dpi`` with a palette of ``colors``
    colours (no dithering). Only the first frame is whole: every later one is an overlay, its
    pixels transparent where they equal the first frame's, and the player shows the first frame
    as the background of its image, set once by a line added to its script. Most of a frame (the
    axes, the reference, the wheel inputs) does not move, so an overlay is a few kilobytes.

    Parameters
    ----------
    animation : MotionAnimation
    name : str
        Seeds the element id, so that the same animation gives the same HTML on every run
        (matplotlib draws the id at random); give each animation of a page its own name.
    embed_limit : float
        Largest size of the embedded frames, MB. An animation whose frames exceed it is refused
        (matplotlib's own writer would drop the remaining frames with a warning).
    default_mode : {"once", "loop", "reflect"}
        What the player does at the last frame.
    dpi : int
        Resolution of the frames.
    colors : int
        Palette size of the frames, 2 to 256 (an overlay uses one of them for its transparent pixels).

    Returns
    -------
    str
        HTML with a ``<script>``; it needs no network. Display it in a notebook with
        ``IPython.display.HTML``.

    Raises
    ------
    ValueError
        When the frames do not fit within ``embed_limit``.

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.05)["fig2-4"]
    >>> html = animation_html(motion_animation(run, t_end=5.0, n_frames=3), name="doctest")
    >>> html.count("data:image/png;base64"), "://" in html, "fa-play" in html
    (3, False, False)
    >>> html == animation_html(motion_animation(run, t_end=5.0, n_frames=3), name="doctest")
    True
    """
    import base64
    import tempfile
    from pathlib import Path

    from matplotlib.animation import HTMLWriter

    animation = _check_animation(animation)
    if not isinstance(name, str) or not name:
        raise TypeError(f"`name` must be a non-empty string, got {name!r}.")
    embed_limit = positive_float(embed_limit, "embed_limit")
    if default_mode not in ("once", "loop", "reflect"):
        raise ValueError(f"`default_mode` must be 'once', 'loop' or 'reflect', got {default_mode!r}.")
    dpi = integer(dpi, "dpi")
    colors = integer(colors, "colors", minimum=2)
    if colors > 256:
        raise ValueError(f"`colors` must be at most 256, got {colors!r}.")
    limit = embed_limit * 1024 * 1024
    frames, total = [], 0
    for png in _overlay_frames(animation, dpi, colors):
        data = base64.encodebytes(png).decode("ascii")
        total += len(data)
        if total >= limit:
            raise ValueError(f"the frames exceed `embed_limit` = {embed_limit:g} MB after {len(frames)} of "
                             f"{len(animation)}; use fewer frames, a smaller figure or a larger limit.")
        frames.append(data)

    class _EmbeddedFrames(HTMLWriter):
        """matplotlib's player around frames rendered already."""

        def grab_frame(self, **savefig_kwargs):
            self._saved_frames.append(frames[len(self._saved_frames)])

    writer = _EmbeddedFrames(fps=max(1, round(1000 / animation.interval)), embed_frames=True,
                             default_mode=default_mode, embed_limit=embed_limit * 1.01)
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory, "animation.html")
        with writer.saving(animation.figure, str(path), dpi):
            for _ in frames:
                writer.grab_frame()
        html = path.read_text()
    html = _offline_player(html)
    if html.count(_TIMEOUT) != 1:
        raise RuntimeError("matplotlib's player has changed: the first frame cannot be set as the background.")
    html = html.replace(_TIMEOUT, _BACKGROUND + _TIMEOUT)
    found = _ID.search(html)
    if found:
        html = html.replace(found.group(1), hashlib.md5(name.encode()).hexdigest())
    return html


def write_animation(animation, path, *, name: str = "motion", embed_limit: float = 10.0,
                    dpi: int = FRAME_DPI, title: str = "omnitrack: the robot, moving") -> str:
    """Write the animation to ``path``: a self-contained HTML page (``.html``) or a GIF (``.gif``).

    Parameters
    ----------
    animation : MotionAnimation
    path : str or os.PathLike
        Ends in ``.html``/``.htm`` (matplotlib's JavaScript player, see :func:`animation_html`) or
        ``.gif`` (written with pillow, which matplotlib installs).
    name, embed_limit, dpi
        As for :func:`animation_html` (``name`` and ``embed_limit``: HTML only).
    title : str
        The page's title (HTML only).

    Returns
    -------
    str
        The path written.

    Notes
    -----
    The file is written atomically (:class:`omnitrack.cli.files.AtomicFile`): the frames are rendered
    first, then written to a hidden temporary file beside ``path`` and renamed onto it, so an
    error or an interruption leaves an existing file as it was. A ``path`` that exists and is
    not a regular file (``/dev/null``, a directory) is refused with
    :class:`omnitrack.cli.files.TargetError` before any frame is rendered.

    Examples
    --------
    >>> import os, tempfile
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.05)["fig2-4"]
    >>> anim = motion_animation(run, t_end=5.0, n_frames=2)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     os.path.basename(write_animation(anim, os.path.join(d, "run.gif")))
    'run.gif'
    >>> write_animation(anim, "run.mp4")
    Traceback (most recent call last):
    ...
    ValueError: `path` must end in .html, .htm or .gif, got 'run.mp4'.
    """
    animation = _check_animation(animation)
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"`path` must be a path, got {path!r}.")
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in (".html", ".htm", ".gif"):
        raise ValueError(f"`path` must end in .html, .htm or .gif, got {path!r}.")
    _files.check_target(path, "`path`")   # before the frames are rendered
    if suffix == ".gif":
        from PIL import Image

        images = [image.quantize(colors=FRAME_COLORS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
                  for image in animation.frames(dpi)]
        # The temporary file's name ends in .tmp: the format is given.
        with _files.AtomicFile(path, "wb") as handle:
            images[0].save(handle, format="GIF", save_all=True, append_images=images[1:],
                           duration=animation.interval, loop=0)
    else:
        body = animation_html(animation, name=name, embed_limit=embed_limit, dpi=dpi)
        with _files.AtomicFile(path, "w", encoding="utf-8") as handle:
            handle.write(f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
                         f"<title>{title}</title>\n</head>\n<body>\n{body}\n</body>\n</html>\n")
    return path


def plot_error_components(runs: Mapping, *, figsize=None) -> Figure:
    r"""The errors :math:`e_1, e_2` (m), :math:`e_3` (rad) and :math:`\|e\|` against time, one column per run.

    The bottom row draws :math:`\|e\|` (m and rad together) on a logarithmic scale with each
    run's settling tolerance ``settle_tol`` as a dashed line; a dotted line in every row marks its
    settling time :attr:`~omnitrack.simulation.SimulationResult.t_settle`, after which :math:`\|e\|` stays below the
    tolerance (none where the run has not settled by its end).

    Parameters
    ----------
    runs : mapping of str to SimulationResult
        Column title to run.
    figsize : tuple of 2 floats, optional
        Inches (default: 3.1 per column by 6.2).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.05)["fig2-4"]
    >>> fig = plot_error_components({"unbounded": run})
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['$e_1$, $e_2$, m', '$e_3$, rad', '$\\|e\\|$, m and rad']
    """
    runs = nonempty_mapping(runs, "runs", "column titles to runs")
    for label, result in runs.items():
        _check_result(result, f"runs[{label!r}]")
    tolerances = {float(result.settle_tol) for result in runs.values()}
    n = len(runs)
    fig = _new_figure(figsize or (3.1 * n, 6.2))
    axes = fig.subplots(3, n, squeeze=False, sharex="col")
    for j, (label, result) in enumerate(runs.items()):
        top, middle, bottom = axes[:, j]
        for i in range(2):
            top.plot(result.t, result.e[:, i], color=_COMPONENT_COLORS[i], lw=1.0, label=f"$e_{i + 1}$")
        middle.plot(result.t, result.e[:, 2], color=_COMPONENT_COLORS[2], lw=1.0, label="$e_3$")
        norm = np.linalg.norm(result.e, axis=1)
        bottom.semilogy(result.t, np.maximum(norm, 1e-12), color="black", lw=1.0)
        bottom.axhline(result.settle_tol, color="0.3", ls="--", lw=0.9)
        for ax in (top, middle):
            ax.axhline(0.0, color="0.5", lw=0.5)
        for ax in (top, middle, bottom):
            if math.isfinite(result.t_settle):
                ax.axvline(result.t_settle, color="0.3", ls=":", lw=1.2)
            ax.set_xlim(0.0, result.t[-1])
        bottom.set_ylim(max(1e-12, 0.3 * float(norm.min())), 3.0 * float(norm.max()))
        top.set_title(label, fontsize=9.5)
        bottom.set_xlabel("time, s")
        if j == 0:
            top.set_ylabel("$e_1$, $e_2$, m")
            middle.set_ylabel("$e_3$, rad")
            bottom.set_ylabel(r"$\|e\|$, m and rad")
    from matplotlib.lines import Line2D

    tol = (f"{tolerances.pop():g}" if len(tolerances) == 1 else "settle_tol")
    handles = [Line2D([], [], color=_COMPONENT_COLORS[0], label="$e_1$"),
               Line2D([], [], color=_COMPONENT_COLORS[1], label="$e_2$"),
               Line2D([], [], color=_COMPONENT_COLORS[2], label="$e_3$"),
               Line2D([], [], color="black", label=r"$\|e\|$"),
               Line2D([], [], color="0.3", ls="--", label=rf"$\|e\|$ = {tol}, the settling tolerance"),
               Line2D([], [], color="0.3", ls=":", label="settled: below it from here on")]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=8.5, frameon=False)
    return fig


def plot_phase_portrait(runs: Mapping, *, figsize=None) -> Figure:
    r"""The angle error in the phase plane :math:`(e_3/\pi, \dot e_3)`, one panel per run.

    The equilibria :math:`e = (0, 0, e_3^*)` of each run's controller within the range drawn are
    marked on the axis :math:`\dot e_3 = 0` (from :func:`omnitrack.book.studies.angles.equilibria`):
    filled where the angle term restores (stable), open where it repels; the start is a square and
    the end a star.

    Parameters
    ----------
    runs : mapping of str to SimulationResult
        Panel title to run.
    figsize : tuple of 2 floats, optional
        Inches (default: 3.6 per panel by 3.4).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from omnitrack import CylindricalController, simulate
    >>> run = simulate(CylindricalController((32, 32, 1.5), third="sin"), (10, -10, -3), (5, -5, 3), 20.0,
    ...                n_points=401)
    >>> fig = plot_phase_portrait({"sin e3": run})
    >>> fig.axes[0].get_xlabel(), fig.axes[0].get_ylabel()
    ('$e_3/\\pi$', '$\\dot e_3$, rad/s')
    """
    from ..studies import angles

    runs = nonempty_mapping(runs, "runs", "panel titles to runs")
    for label, result in runs.items():
        _check_result(result, f"runs[{label!r}]")
    n = len(runs)
    fig = _new_figure(figsize or (3.6 * n, 3.4))
    axes = fig.subplots(1, n, squeeze=False, sharey=True)[0]
    for ax, (label, result) in zip(axes, runs.items()):
        e3, de3 = result.e[:, 2], result.de[:, 2]
        ax.plot(e3 / np.pi, de3, color=_COMPONENT_COLORS[2], lw=1.0, label="$(e_3, \\dot e_3)$")
        ax.plot(e3[0] / np.pi, de3[0], "s", color="black", ms=5, label="start")
        ax.plot(e3[-1] / np.pi, de3[-1], "*", color="black", ms=9, label="end")
        eq = angles.equilibria(result.controller, float(e3.min()) - 0.5, float(e3.max()) + 0.5)
        stable, unstable = eq[eq["stable"]], eq[~eq["stable"]]
        ax.plot(stable["e3 / pi"], np.zeros(len(stable)), "o", color="tab:red", ms=6, zorder=4,
                label="stable equilibrium")
        ax.plot(unstable["e3 / pi"], np.zeros(len(unstable)), "o", mfc="white", mec="tab:red", ms=6, zorder=4,
                label="unstable equilibrium")
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("$e_3/\\pi$")
    axes[0].set_ylabel("$\\dot e_3$, rad/s")
    axes[0].legend(fontsize=7, loc="lower left")
    return fig

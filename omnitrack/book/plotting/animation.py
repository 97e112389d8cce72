r"""The robot, moving: an animation of the platform on its reference, its errors and a phase portrait.

The platform is drawn as in :mod:`omnitrack.model`: wheel :math:`j` at distance :math:`a` from the
center C, at the angle :math:`q_3 + \theta_j`, :math:`\theta_j = 2\pi(j-1)/3`, rolling along
:math:`(\sin(q_3+\theta_j), -\cos(q_3+\theta_j))`; the mass center :math:`C_0` lies at distance
:math:`d` from C at the angle :math:`q_3 + \alpha` (:func:`platform_outline`).

:func:`motion_animation` builds a :class:`MotionAnimation` of one run: on the left the whole path
with the reference curve, on the right a window of a few metres that follows the robot, with the
platform and the reference pose drawn to scale. :func:`animation_html` turns it into
self-contained HTML (matplotlib's JavaScript player, as ``FuncAnimation.to_jshtml`` writes it,
with the frames embedded as palette PNGs and the buttons as text, so that nothing is fetched from
the network), with an element id that does not change from run to run; :func:`write_animation`
writes it as an HTML page or as a GIF. :meth:`MotionAnimation.to_funcanimation` gives the same
frames as a :class:`matplotlib.animation.FuncAnimation` for an interactive backend.

:func:`plot_error_components` draws :math:`e_1, e_2` (m) and :math:`e_3` (rad) against time for
several runs, :func:`plot_phase_portrait` the angle error in the plane :math:`(e_3, \dot e_3)` with
the equilibria of the angle term marked, and :func:`entry_time` is the time after which a run
stays within a position and an angle tolerance.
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

__all__ = ["MOTION_RUNS", "FRAME_DPI", "FRAME_COLORS", "platform_outline", "frame_times", "entry_time", "MotionAnimation",
           "motion_animation", "animation_html",
           "write_animation", "plot_error_components", "plot_phase_portrait"]

#: The runs the book animates: key of ``omnitrack.book.paper.SETUPS`` -> (title, last time shown, s).
#: The unbounded controller is on its reference within 8 s of its 50 s, so its animation stops at 12 s.
MOTION_RUNS = {
    "fig2-4": ("unbounded (3.1)-(3.2), the run of Figs 2-4", 12.0),
    "fig5-7": ("bounded (3.16)-(3.17), the run of Figs 5-7", 120.0),
    "fig11-12": ("PD+ (4.7) with the gains (4.8), the run of Figs 11-12", 120.0),
}

_THETA = 2.0 * np.pi * np.arange(3) / 3.0
# The styles of omnitrack.book.plotting.results: reference black, response blue.
_ROBOT = {"edge": "tab:blue", "face": "#c6dbef", "wheel": "#08306b", "mass": "tab:red", "trail": "tab:blue"}
_REF = {"edge": "0.45", "face": "0.92", "wheel": "0.55", "mass": "#f4a6a6", "curve": "black"}
_COMPONENT_COLORS = ("tab:blue", "tab:orange", "tab:green")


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
    r"""The times of the frames: :math:`t_k = t_\mathrm{end}\,(k/(n-1))^p`, :math:`k = 0, \dots, n-1`.

    With ``power`` above 1 the clock runs slowly at the start, where the transient is, and faster
    later; ``power = 1`` spaces the frames evenly.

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


def entry_time(result, position_tol: float = 1.0, angle_tol: float = 0.1) -> float:
    r"""The first output time from which on :math:`\|(e_1, e_2)\| <` ``position_tol`` and
    :math:`|e_3| <` ``angle_tol`` at every later output time.

    Parameters
    ----------
    result : SimulationResult
    position_tol : float
        m.
    angle_tol : float
        rad.

    Returns
    -------
    float
        s, on the run's output grid; ``inf`` if the run is outside at its last output time.

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> entry_time(run)
    7.37
    """
    result = _check_result(result)
    position_tol = positive_float(position_tol, "position_tol")
    angle_tol = positive_float(angle_tol, "angle_tol")
    outside = (np.hypot(result.e[:, 0], result.e[:, 1]) >= position_tol) | (np.abs(result.e[:, 2]) >= angle_tol)
    if not outside.any():
        return float(result.t[0])
    last = int(np.nonzero(outside)[0][-1])
    return float(result.t[last + 1]) if last + 1 < result.t.size else math.inf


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


def motion_animation(result, *, t_end: float | None = None, n_frames: int = 80, power: float = 2.0,
                     window: float = 3.0, title: str | None = None, figsize=(7.2, 3.5),
                     interval: int = 100) -> MotionAnimation:
    r"""An animation of one run: the whole path (left) and a window that follows the robot (right).

    Left: the reference curve over ``[0, t_end]`` (black), the path of C so far (blue, dashed),
    the robot's center (blue dot) and the reference point (black ring), and the time. Right: a
    square window of side ``window`` centred on C, in coordinates relative to C, with the platform
    (the triangle through the wheel centers, the wheels as short bars along their rolling
    directions, C as a cross, the mass center :math:`C_0` as a red dot) and the reference pose
    drawn the same way in grey; while the reference is outside the window an arrow points to it,
    with its distance.

    Parameters
    ----------
    result : SimulationResult
        The run (the platform's geometry is taken from ``result.params``); its output grid should
        be fine (0.01 s or less), since the poses are interpolated linearly between grid points.
    t_end : float, optional
        Last time shown, s (default: the run's ``t_final``).
    n_frames : int
        Number of frames, at the times :func:`frame_times` ``(t_end, n_frames, power)``.
    power : float
        Exponent of the clock (1: even spacing; 2: slow at the start, faster later).
    window : float
        Side of the following window, m.
    title : str, optional
        A title above the two panels.
    figsize : tuple of 2 floats
        Inches.
    interval : int
        Delay between frames when played, ms.

    Returns
    -------
    MotionAnimation

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.01)["fig2-4"]
    >>> anim = motion_animation(run, t_end=10.0, n_frames=3)
    >>> anim, anim.figure.axes[1].get_xlabel()
    (<MotionAnimation: 3 frames, t = 0 to 10 s>, '$x - x_C$, m')
    """
    result = _check_result(result)
    t_end = result.t_final if t_end is None else positive_float(t_end, "t_end")
    if t_end > result.t[-1] + 1e-9:
        raise ValueError(f"`t_end` must not exceed the run's last output time {result.t[-1]:g} s, got {t_end!r}.")
    window = positive_float(window, "window")
    interval = integer(interval, "interval")
    times = frame_times(t_end, n_frames, power)
    params = result.params
    pose = np.stack([np.interp(times, result.t, result.q[:, i]) for i in range(3)], axis=-1)
    ref_pose = result.reference.evaluate(times)[0]
    robot, ref = platform_outline(pose, params), platform_outline(ref_pose, params)

    fig = Figure(figsize=figsize, layout="constrained")
    if title:
        fig.suptitle(title, fontsize=10)
    whole, near = fig.subplots(1, 2)
    curve_t = np.linspace(0.0, t_end, max(400, int(t_end * 40)))
    curve = result.reference.evaluate(curve_t)[0]
    whole.plot(curve[:, 0], curve[:, 1], color=_REF["curve"], lw=0.8, label="reference $q^{(0)}$")
    trail, = whole.plot([], [], color=_ROBOT["trail"], lw=1.0, ls="--", label="path of the robot's center C")
    dot, = whole.plot([], [], "o", color=_ROBOT["edge"], ms=5, zorder=5)
    ring, = whole.plot([], [], "o", mfc="none", mec="black", ms=7, zorder=5)
    clock = whole.text(0.98, 0.02, "", transform=whole.transAxes, ha="right", va="bottom", fontsize=9)
    shown = result.t <= t_end + 1e-9
    everything = np.concatenate([curve[:, :2], result.q[shown, :2]])
    low, high = everything.min(axis=0), everything.max(axis=0)
    pad = 0.06 * (high - low).max()
    whole.set_xlim(low[0] - pad, high[0] + pad)
    whole.set_ylim(low[1] - pad, high[1] + pad)
    whole.set_aspect("equal")
    whole.set_xlabel("x, m")
    whole.set_ylabel("y, m")
    whole.set_title("whole path", fontsize=9)

    half = 0.5 * window
    ref_artists = _draw_platform(near, _REF, 2, label="reference pose")
    robot_artists = _draw_platform(near, _ROBOT, 3, label="robot")
    near.set_xlim(-half, half)
    near.set_ylim(-half, half)
    near.set_aspect("equal")
    near.set_xlabel("$x - x_C$, m")
    near.set_ylabel("$y - y_C$, m")
    near.set_title(f"{window:g} m window following the robot", fontsize=9)
    from matplotlib.lines import Line2D

    handles = [whole.lines[0], trail,
               Line2D([], [], ls="none", marker="o", mfc="none", mec="black", ms=7, label="reference point"),
               robot_artists[0], ref_artists[0],
               Line2D([], [], ls="none", marker="o", color=_ROBOT["mass"], ms=5, label="mass center $C_0$")]
    fig.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=7, frameon=False)
    pointer = near.annotate("", xy=(0, 0), xytext=(0, 0), fontsize=7, color="0.3", ha="center", va="center",
                            arrowprops=dict(arrowstyle="->", color="0.3"))
    k_trail = np.searchsorted(result.t, times, side="right")

    def update(k):
        trail.set_data(result.q[:k_trail[k], 0], result.q[:k_trail[k], 1])
        dot.set_data([pose[k, 0]], [pose[k, 1]])
        ring.set_data([ref_pose[k, 0]], [ref_pose[k, 1]])
        clock.set_text(f"t = {times[k]:.2f} s")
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

    update(0)
    # Lay the figure out once, with the first frame in place, and keep that layout.
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig).draw()
    fig.set_layout_engine("none")
    animated = [trail, dot, ring, clock, *ref_artists, *robot_artists, pointer]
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
FRAME_COLORS = 32


def _palette_png(image, colors: int) -> bytes:
    """``image`` as a PNG with a palette of ``colors`` colours, without dithering."""
    import io

    from PIL import Image

    image = image.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    buffer = io.BytesIO()
    image.save(buffer, format="png", optimize=True)
    return buffer.getvalue()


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
    colours (no dithering), about a quarter of the size of a full-colour PNG of a line drawing.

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
        Palette size of the frames, 2 to 256.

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
    for image in animation.frames(dpi):
        data = base64.encodebytes(_palette_png(image, colors)).decode("ascii")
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


def plot_error_components(runs: Mapping, *, tolerances=(1.0, 0.1), figsize=None) -> Figure:
    r"""The errors :math:`e_1, e_2` (m, top row) and :math:`e_3` (rad, bottom row) against time.

    One column per run; the bands :math:`|e_i| <` ``tolerances`` (position, angle) are shaded and
    the :func:`entry_time` into them (both at once, :math:`\|(e_1, e_2)\|` for the position) is
    marked by a dotted line.

    Parameters
    ----------
    runs : mapping of str to SimulationResult
        Column title to run.
    tolerances : pair of floats
        Position (m) and angle (rad) tolerance.
    figsize : tuple of 2 floats, optional
        Inches (default: 3.1 per column by 4.4).

    Returns
    -------
    matplotlib.figure.Figure

    Examples
    --------
    >>> from omnitrack.book.figure_runs import figure_simulations
    >>> run = figure_simulations(["fig2-4"], time_step=0.05)["fig2-4"]
    >>> fig = plot_error_components({"unbounded": run})
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['$e_1$, $e_2$, m', '$e_3$, rad']
    """
    runs = nonempty_mapping(runs, "runs", "column titles to runs")
    for label, result in runs.items():
        _check_result(result, f"runs[{label!r}]")
    try:
        position_tol, angle_tol = (positive_float(v, "tolerances") for v in tolerances)
    except TypeError:
        raise TypeError(f"`tolerances` must be a pair (m, rad), got {tolerances!r}.") from None
    n = len(runs)
    fig = _new_figure(figsize or (3.1 * n, 4.4))
    axes = fig.subplots(2, n, squeeze=False, sharex="col")
    for j, (label, result) in enumerate(runs.items()):
        top, bottom = axes[0, j], axes[1, j]
        for i in range(2):
            top.plot(result.t, result.e[:, i], color=_COMPONENT_COLORS[i], lw=1.0, label=f"$e_{i + 1}$")
        bottom.plot(result.t, result.e[:, 2], color=_COMPONENT_COLORS[2], lw=1.0, label="$e_3$")
        top.axhspan(-position_tol, position_tol, color="0.85", zorder=0)
        bottom.axhspan(-angle_tol, angle_tol, color="0.85", zorder=0)
        t_in = entry_time(result, position_tol, angle_tol)
        for ax in (top, bottom):
            ax.axhline(0.0, color="0.5", lw=0.5)
            if math.isfinite(t_in):
                ax.axvline(t_in, color="0.3", ls=":", lw=1.0)
            ax.set_xlim(0.0, result.t[-1])
        top.set_title(label, fontsize=9)
        bottom.set_xlabel("time, s")
        if j == 0:
            top.set_ylabel("$e_1$, $e_2$, m")
            bottom.set_ylabel("$e_3$, rad")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Line2D([], [], color=_COMPONENT_COLORS[0], label="$e_1$"),
               Line2D([], [], color=_COMPONENT_COLORS[1], label="$e_2$"),
               Line2D([], [], color=_COMPONENT_COLORS[2], label="$e_3$"),
               Patch(color="0.85", label=f"band $\\pm${position_tol:g} m, $\\pm${angle_tol:g} rad"),
               Line2D([], [], color="0.3", ls=":", label="inside both from here on")]
    fig.legend(handles=handles, loc="outside lower center", ncols=5, fontsize=8, frameon=False)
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

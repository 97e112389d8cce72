r"""A schematic of the robot: platform, wheels, center C and mass center C0 (the book's Fig. 1).

The geometry is the one of :func:`omnitrack.book.derivation.geometry` and :mod:`omnitrack.model`:
wheel :math:`j` sits at body angle :math:`\theta_j = 2\pi(j-1)/3`, distance :math:`a` from C,
its axle radial with the outward unit vector :math:`n_j`; a positive wheel rate
:math:`\dot\varphi_j > 0` alone moves the wheel center along :math:`n_j \times e_z =
(\sin\vartheta_j, -\cos\vartheta_j)`, :math:`\vartheta_j = q_3 + \theta_j` (the first two entries
of row j of :math:`J = P^T/r`).
"""
from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..._validation import finite_float, positive_float, vector3
from ...parameters import RobotParameters
from .inline import new_figure as _new_figure

__all__ = ["schematic_geometry", "robot_schematic"]

_THETA = np.array([0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0])


def schematic_geometry(params: RobotParameters | None = None, pose=(0.5, 0.42, 0.35)) -> dict:
    r"""Points and directions of the schematic, in the world frame (m).

    Parameters
    ----------
    params : RobotParameters, optional
        The robot (default: the paper's (4.1)).
    pose : sequence of 3 floats
        :math:`(x, y, \psi)` of the platform center C and the platform angle.

    Returns
    -------
    dict of numpy arrays
        ``"C"``, ``"C0"`` (2,); ``"centers"``, ``"axles"`` (outward :math:`n_j`), ``"drive"``
        (motion of :math:`C_j` under :math:`\dot\varphi_j > 0`), ``"body_x"``, ``"body_y"``.

    Examples
    --------
    >>> g = schematic_geometry(pose=(0.0, 0.0, 0.0))
    >>> g["drive"][0].round(12).tolist()   # wheel 1 on Cx1 drives along -y1
    [0.0, -1.0]
    """
    params = RobotParameters.paper() if params is None else params
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {type(params).__name__}.")
    x, y, psi = vector3(pose, "pose")
    beta = psi + _THETA
    C = np.array([x, y])
    axles = np.stack([np.cos(beta), np.sin(beta)], axis=-1)
    drive = np.stack([np.sin(beta), -np.cos(beta)], axis=-1)
    return {"C": C, "C0": C + params.d * np.array([math.cos(psi + params.alpha), math.sin(psi + params.alpha)]),
            "centers": C + params.a * axles, "axles": axles, "drive": drive,
            "body_x": np.array([math.cos(psi), math.sin(psi)]),
            "body_y": np.array([-math.sin(psi), math.cos(psi)])}


def _arc(ax, center, radius, start, stop, label, label_radius, **kw):
    t = np.linspace(start, stop, 40)
    ax.plot(center[0] + radius * np.cos(t), center[1] + radius * np.sin(t), lw=0.9, color="0.2", **kw)
    mid = 0.5 * (start + stop)
    ax.text(center[0] + label_radius * math.cos(mid), center[1] + label_radius * math.sin(mid), label,
            ha="center", va="center", fontsize=11)


def _arrow(ax, start, vector, color="0.1", lw=1.2, ls="-", head=0.018):
    ax.annotate("", xy=(start[0] + vector[0], start[1] + vector[1]), xytext=(start[0], start[1]),
                arrowprops=dict(arrowstyle=f"-|>,head_length={head * 30:.2f},head_width={head * 12:.2f}",
                                color=color, lw=lw, linestyle=ls, shrinkA=0, shrinkB=0))


def robot_schematic(params: RobotParameters | None = None, pose=(0.5, 0.42, 0.35), *,
                    wheel_width: float = 0.035, figsize=(6.4, 5.6)) -> Figure:
    r"""Draw the robot in the world frame OXY: the book's redrawn Fig. 1.

    Shows the platform triangle :math:`C_1C_2C_3`, the three wheels (top view, long side
    :math:`2r` along the rolling direction) with their outward axle vectors :math:`n_j` and
    their drive directions (the motion of :math:`C_j` when :math:`\dot\varphi_j > 0`), the
    platform center C at :math:`(x, y)`, the body axes :math:`Cx_1, Cy_1` at angle :math:`\psi`,
    the body angle :math:`\theta_2` of wheel 2, and the platform's mass center :math:`C_0` at
    distance :math:`d` and angle :math:`\alpha` from :math:`Cx_1`. Drawn to scale for ``params``.

    Parameters
    ----------
    params : RobotParameters, optional
        The robot (default: the paper's (4.1)).
    pose : sequence of 3 floats
        :math:`(x, y, \psi)`, m and rad.
    wheel_width : float
        Drawn width of a wheel, m.
    figsize : tuple of 2 floats
        Figure size, inches.

    Returns
    -------
    matplotlib.figure.Figure
        A new figure (no pyplot state is used; it renders inline as a cell's last expression).

    Examples
    --------
    >>> fig = robot_schematic()
    >>> len(fig.axes)
    1
    """
    from matplotlib.patches import Polygon

    params = RobotParameters.paper() if params is None else params
    wheel_width = positive_float(wheel_width, "wheel_width")
    g = schematic_geometry(params, pose)
    C, C0, centers = g["C"], g["C0"], g["centers"]
    psi = finite_float(pose[2], "pose[2]")
    a, r = params.a, params.r

    fig = _new_figure(figsize)
    ax = fig.subplots()
    # world frame
    span = np.max(np.abs(np.concatenate([centers, C[None, :]]))) + a + 0.05
    _arrow(ax, (0.0, 0.0), (span * 0.98, 0.0), head=0.02)
    _arrow(ax, (0.0, 0.0), (0.0, span * 0.9), head=0.02)
    ax.text(span * 0.99, -0.035, "$X$", fontsize=12, ha="right")
    ax.text(-0.035, span * 0.9, "$Y$", fontsize=12, va="top")
    ax.text(-0.03, -0.035, "$O$", fontsize=12)
    ax.plot([C[0], C[0]], [0.0, C[1]], ls=":", color="0.5", lw=0.8)
    ax.plot([0.0, C[0]], [C[1], C[1]], ls=":", color="0.5", lw=0.8)
    ax.text(C[0], -0.035, "$x$", ha="center", fontsize=11)
    ax.text(-0.035, C[1], "$y$", va="center", fontsize=11)

    # platform and wheels
    ax.add_patch(Polygon(centers, closed=True, facecolor="#dfe7f1", edgecolor="#4a6c94", lw=1.2, zorder=1))
    for j in range(3):
        n, tau = g["axles"][j], -g["drive"][j]
        corners = [centers[j] + sn * wheel_width / 2 * n + st * r * tau for sn, st in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
        ax.add_patch(Polygon(corners, closed=True, facecolor="0.35", edgecolor="0.1", lw=1.0, zorder=3))
        for k in np.linspace(-0.75, 0.75, 6):   # rollers across the rim
            p0 = centers[j] + k * r * tau - wheel_width / 2 * n
            p1 = centers[j] + k * r * tau + wheel_width / 2 * n
            ax.plot([p0[0], p1[0]], [p0[1], p1[1]], color="0.85", lw=0.8, zorder=4)
        _arrow(ax, centers[j] + wheel_width / 2 * n, 0.075 * n, color="#1f77b4", head=0.012)
        ax.text(*(centers[j] + 0.1 * n + 0.028 * tau), f"$n_{j + 1}$", color="#1f77b4", fontsize=11,
                ha="center", va="center")
        _arrow(ax, centers[j] + 1.02 * r * g["drive"][j], 0.3 * r * g["drive"][j], color="#d62728", head=0.012)
        ax.text(*(centers[j] + 1.3 * r * g["drive"][j] + 0.06 * n), fr"$\dot\varphi_{j + 1}>0$", color="#d62728",
                fontsize=10, ha="center", va="center")
        ax.text(*(centers[j] - 0.05 * n - 0.05 * tau), f"$C_{j + 1}$", fontsize=10, ha="center", va="center", zorder=5)

    # body axes, psi, theta_2
    _arrow(ax, C, 1.55 * a * g["body_x"], color="0.25", ls="--", head=0.015)
    _arrow(ax, C, 1.0 * a * g["body_y"], color="0.25", ls="--", head=0.015)
    ax.text(*(C + 1.62 * a * g["body_x"]), "$x_1$", fontsize=11, ha="center", va="center")
    ax.text(*(C + 1.1 * a * g["body_y"]), "$y_1$", fontsize=11, ha="center", va="center")
    ax.plot([C[0], C[0] + 1.6 * a], [C[1], C[1]], color="0.5", lw=0.8, ls=":")
    _arc(ax, C, 1.45 * a, 0.0, psi, r"$\psi$", 1.45 * a + 0.03)
    ax.plot(*np.array([C, centers[1]]).T, color="0.5", lw=0.8, ls=":")
    _arc(ax, C, 0.45 * a, psi, psi + _THETA[1], r"$\theta_2$", 0.45 * a + 0.035)

    # C and C0
    ax.plot(*np.array([C, C0]).T, color="#2ca02c", lw=2.0, zorder=6)
    ax.plot(*C, "o", color="k", ms=4.5, zorder=7)
    ax.plot(*C0, "o", color="#2ca02c", ms=5.5, zorder=7)
    ax.text(C[0] - 0.035, C[1] - 0.035, "$C$", fontsize=12, zorder=8)
    ax.text(*(C0 + np.array([-0.024, 0.026])), "$C_0$", fontsize=12,
            color="#2ca02c", ha="center", va="center", zorder=8)
    if params.d > 0:
        ray = np.array([math.cos(psi + params.alpha), math.sin(psi + params.alpha)])
        ax.plot(*np.array([C0, C + 0.7 * a * ray]).T, color="#2ca02c", lw=0.8, ls=":")
        _arc(ax, C, 0.65 * a, psi, psi + params.alpha, r"$\alpha$", 0.65 * a + 0.03)
        mid = 0.5 * (C + C0)
        normal = np.array([-ray[1], ray[0]])
        ax.text(*(mid - 0.024 * normal), "$d$", fontsize=11, color="#2ca02c", ha="center", va="center", zorder=8,
                bbox=dict(facecolor="white", edgecolor="none", pad=0.3, alpha=0.85))

    ax.set_aspect("equal")
    ax.set_xlim(-0.08, span + 0.02)
    ax.set_ylim(-0.08, span * 0.92)
    ax.axis("off")
    return fig

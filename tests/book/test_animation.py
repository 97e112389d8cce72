"""Tests of ``omnitrack.book.plotting.animation``: the platform's geometry, the frame clock, the
entry time, the HTML player and the two static plots.

Reference values: the paper's parameters (4.1) (a = 0.25 m, r = 0.1 m, d = 0.05 m, alpha = pi/6);
the wheel directions of ``omnitrack.wheel_rate_matrix`` (the kinematics (2.1)-(2.3), J = P^T / r,
whose row j is the rolling direction of wheel j over r) and the schematic of
``omnitrack.book.plotting.robot.schematic_geometry`` (the book's Fig. 1).
"""
import gc
import math

import numpy as np
import pytest

from omnitrack import CylindricalController, RobotParameters, simulate, wheel_rate_matrix
from omnitrack.book.figure_runs import figure_simulations
from omnitrack.book.plotting import animation as an
from omnitrack.book.plotting.robot import schematic_geometry

PARAMS = RobotParameters.paper()


@pytest.fixture(scope="module")
def run():
    """The run of Figs 2-4 (unbounded controller) on a grid of 0.05 s."""
    return figure_simulations(["fig2-4"], time_step=0.05)["fig2-4"]


@pytest.mark.parametrize("pose", [(0.0, 0.0, 0.0), (3.0, -2.0, 1.234), (-40.0, 7.5, -9.0)])
def test_platform_outline_geometry(pose):
    g = an.platform_outline(pose)
    center = np.array(pose[:2])
    assert np.allclose(np.linalg.norm(g["wheels"] - center, axis=-1), PARAMS.a)
    # an equilateral triangle of side a*sqrt(3)
    sides = np.linalg.norm(g["wheels"] - np.roll(g["wheels"], 1, axis=0), axis=-1)
    assert np.allclose(sides, PARAMS.a * math.sqrt(3))
    # wheel 1 at the heading, wheels 2 and 3 at +120 and +240 degrees
    angles = np.arctan2(*(g["wheels"] - center)[:, ::-1].T)
    assert np.allclose(np.angle(np.exp(1j * (angles - pose[2] - 2 * np.pi * np.arange(3) / 3))), 0.0)
    # the wheel bars: length 2r, centered on the wheels, along the rolling directions of J = P^T / r
    bars = g["rolling"]
    assert np.allclose(np.linalg.norm(bars[:, 0] - bars[:, 1], axis=-1), 2 * PARAMS.r)
    assert np.allclose(bars.mean(axis=1), g["wheels"])
    rolling = wheel_rate_matrix(pose[2], PARAMS)[:, :2] * PARAMS.r
    assert np.allclose((bars[:, 0] - bars[:, 1]) / (2 * PARAMS.r), rolling)
    # and as in the schematic of Fig. 1
    schematic = schematic_geometry(PARAMS, pose)
    assert np.allclose(g["wheels"], schematic["centers"])
    assert np.allclose(g["mass_center"], schematic["C0"])
    assert math.isclose(np.linalg.norm(g["mass_center"] - center), PARAMS.d)


def test_platform_outline_many_poses_and_bad_input():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    g = an.platform_outline(poses)
    assert g["wheels"].shape == (2, 3, 2) and g["rolling"].shape == (2, 3, 2, 2)
    assert np.allclose(g["wheels"][1], an.platform_outline(poses[1])["wheels"])
    with pytest.raises(ValueError, match="`pose`"):
        an.platform_outline((1.0, 2.0))
    with pytest.raises(TypeError, match="`params`"):
        an.platform_outline((0, 0, 0), params="paper")


def test_frame_times():
    t = an.frame_times(120.0, 81)
    assert t[0] == 0.0 and t[-1] == 120.0 and np.all(np.diff(t) > 0)
    assert math.isclose(t[40], 30.0)             # half the frames, a quarter of the time
    assert np.allclose(np.diff(an.frame_times(2.0, 5, power=1.0)), 0.5)
    for bad in (dict(t_end=0.0, n_frames=3), dict(t_end=1.0, n_frames=2.5), dict(t_end=1.0, n_frames=3, power=-1)):
        with pytest.raises((TypeError, ValueError)):
            an.frame_times(**bad)


def test_entry_time(run):
    t_in = an.entry_time(run, 1.0, 0.1)
    after = run.t >= t_in
    assert np.all(np.hypot(run.e[after, 0], run.e[after, 1]) < 1.0) and np.all(np.abs(run.e[after, 2]) < 0.1)
    before = run.t[~after][-1] == run.t[run.t < t_in][-1]
    k = np.searchsorted(run.t, t_in) - 1
    assert before and (math.hypot(*run.e[k, :2]) >= 1.0 or abs(run.e[k, 2]) >= 0.1)
    assert 5.0 < t_in < 10.0                      # the book's chapter: 7.37 s on the grid of 0.01 s
    assert an.entry_time(run, 1e-30, 0.1) == math.inf
    assert an.entry_time(run, 1e6, 1e6) == 0.0
    with pytest.raises(ValueError, match="`angle_tol`"):
        an.entry_time(run, 1.0, 0.0)
    with pytest.raises(TypeError, match="`result`"):
        an.entry_time("run")


def test_motion_animation_frames(run):
    anim = an.motion_animation(run, t_end=4.0, n_frames=4, title="unbounded")
    assert len(anim) == 4 and anim.times[-1] == 4.0
    images = list(anim.frames(dpi=40))
    assert len(images) == 4 and images[0].size == (round(7.2 * 40), round(3.5 * 40))
    assert images[0].tobytes() != images[-1].tobytes()
    whole, near = anim.figure.axes
    assert (whole.get_xlabel(), whole.get_ylabel()) == ("x, m", "y, m")
    assert near.get_xlim() == (-1.5, 1.5)         # a 3 m window centred on C
    # the robot's triangle in the window is the outline relative to C
    anim.update(2)
    triangle = [p for p in near.patches if p.get_label() == "robot"][0]
    pose = np.array([np.interp(anim.times[2], run.t, run.q[:, i]) for i in range(3)])
    assert np.allclose(triangle.get_xy()[:3], an.platform_outline(pose)["wheels"] - pose[:2])
    with pytest.raises(ValueError, match="`t_end`"):
        an.motion_animation(run, t_end=60.0)
    with pytest.raises(ValueError, match="`k`"):
        anim.update(4)
    with pytest.warns(UserWarning, match="Animation was deleted"):   # never rendered, then dropped
        funcanimation = anim.to_funcanimation()
        assert type(funcanimation).__name__ == "FuncAnimation"
        del funcanimation
        gc.collect()


def test_animation_html(run, tmp_path):
    anim = an.motion_animation(run, t_end=4.0, n_frames=3)
    html = an.animation_html(anim, name="test", dpi=40)
    assert html.count("data:image/png;base64,") == 3
    assert "://" not in html and "font-awesome" not in html and 'class="fa ' not in html
    assert "\u25b6" in html                       # the play button, as text
    assert html == an.animation_html(anim, name="test", dpi=40)    # byte-stable
    assert html != an.animation_html(anim, name="other", dpi=40)   # ids differ per name
    with pytest.raises(ValueError, match="`embed_limit`"):
        an.animation_html(anim, embed_limit=0.001)
    with pytest.raises(TypeError, match="`animation`"):
        an.animation_html("anim")
    path = an.write_animation(anim, tmp_path / "a.html", dpi=40)
    assert open(path, encoding="utf-8").read().startswith("<!DOCTYPE html>")


def test_plot_error_components(run):
    fig = an.plot_error_components({"unbounded": run, "again": run})
    assert len(fig.axes) == 4
    assert [ax.get_xlabel() for ax in fig.axes] == ["", "", "time, s", "time, s"]
    assert fig.axes[0].get_ylabel() == "$e_1$, $e_2$, m"
    with pytest.raises(TypeError, match="`runs`"):
        an.plot_error_components({})


def test_plot_phase_portrait_marks_the_wells():
    # Table 2's start read as the absolute state (omnitrack.book.ledger.TABLE2_READING), 20 s
    res = simulate(CylindricalController((32, 32, 1.5), third="sin_half"), (10, -10, -3), (5, -5, 3), 20.0,
                   n_points=401)
    fig = an.plot_phase_portrait({"sin(e3/2)": res})
    ax = fig.axes[0]
    stable = [line for line in ax.lines if line.get_label() == "stable equilibrium"][0]
    unstable = [line for line in ax.lines if line.get_label() == "unstable equilibrium"][0]
    # sin(e3/2) is stable at multiples of 4 pi and unstable at odd multiples of 2 pi
    assert np.allclose(np.asarray(stable.get_xdata()) % 4, 0.0)
    assert np.allclose(np.asarray(unstable.get_xdata()) % 4, 2.0)
    assert len(stable.get_xdata()) >= 1 and len(unstable.get_xdata()) >= 1

"""Tests of ``omnitrack.book.plotting.animation``: the platform's geometry, the frame clocks, the
intervals above an input bound, the entry time, the animation's panels, the HTML player with its
overlay frames and the two static plots.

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


def _step_run(times):
    """The run of Figs 2-4 on a coarse grid, its heading error replaced by a test signal."""
    res = figure_simulations(["fig2-4"], time_step=0.05)["fig2-4"]
    e = res.e.copy()
    e[:, 2] = np.interp(res.t, *times)
    object.__setattr__(res, "e", e)
    return res


def test_heading_clock_spends_its_budget_where_the_heading_moves():
    # e3 moves by 2 rad between 10 and 11 s and rests elsewhere, over 50 s
    res = _step_run(([0.0, 10.0, 11.0, 50.0], [0.0, 0.0, 2.0, 2.0]))
    t = an.heading_clock(res, 50.0, 41, share=0.5)
    assert t[0] == 0.0 and t[-1] == 50.0 and np.all(np.diff(t) > 0)
    travel = an.heading_travel(res, t)
    assert math.isclose(travel.sum(), 2.0, rel_tol=1e-9)
    theta, delta = 2.0 / (0.5 * 40), 50.0 / (0.5 * 40)          # 0.1 rad and 2.5 s a step
    assert travel.max() <= theta + 1e-9 and np.diff(t).max() <= delta + 1e-9
    # each step spends exactly one unit of budget: travel/theta + dt/delta = 1
    assert np.allclose(travel / theta + np.diff(t) / delta, 1.0)
    inside = (t >= 10.0) & (t <= 11.0)
    assert inside.sum() >= 19                  # half of the 40 steps within the one second that moves
    # share near 1: almost every step for the heading; a resting heading gives an even clock
    assert (an.heading_travel(res, an.heading_clock(res, 50.0, 41, share=0.9)).max()
            < an.heading_travel(res, t).max())
    still = _step_run(([0.0, 50.0], [1.0, 1.0]))
    assert np.allclose(an.heading_clock(still, 50.0, 6), [0, 10, 20, 30, 40, 50])
    for bad in (dict(share=0.0), dict(share=1.0), dict(n_frames=1), dict(t_end=60.0)):
        with pytest.raises((TypeError, ValueError)):
            an.heading_clock(res, **{"t_end": 50.0, **bad})
    with pytest.raises(ValueError, match="`times`"):
        an.heading_travel(res, [3.0, 1.0])


def test_heading_clock_on_the_book_run(run):
    squared = an.heading_travel(run, an.frame_times(20.0, 72))
    heading = an.heading_travel(run, an.heading_clock(run, 20.0, 72))
    assert math.isclose(heading.sum(), squared.sum(), rel_tol=1e-12)   # the same path, cut differently
    assert heading.max() < 0.5 * squared.max()


def test_above_bound_places_the_crossings():
    res = figure_simulations(["fig2-4"], time_step=0.05)["fig2-4"]
    peak = np.abs(res.U).max(axis=1)
    bound = 600.0
    spans = an.above_bound(res, bound)
    assert spans.ndim == 2 and spans.shape[1] == 2 and len(spans) >= 1
    assert np.all(np.diff(spans.ravel()) >= 0)
    for start, end in spans:
        # just inside: above the bound; the grid points just outside: at or below it
        mid = np.interp(0.5 * (start + end), res.t, peak)
        assert mid > bound or end - start < 0.05
        before = res.t[res.t < start]
        if before.size:
            assert peak[res.t == before[-1]][0] <= bound
        assert peak[res.t > end][0] <= bound
        # the crossing is where the linear interpolation of the peak meets the bound (and its rtol)
        if start > res.t[0]:
            assert math.isclose(np.interp(start, res.t, peak), bound * (1 + 1e-9), rel_tol=1e-12)
        assert math.isclose(np.interp(end, res.t, peak), bound * (1 + 1e-9), rel_tol=1e-12)
    # the grid time above the bound brackets the interpolated total
    step = res.t[1] - res.t[0]
    total = np.ptp(spans, axis=1).sum()
    assert abs(total - step * (peak > bound).sum()) <= step * len(spans) * 2
    # a bound equal to the run's own peak: never above, whatever rtol's last bits
    assert an.above_bound(res, float(peak.max())).shape == (0, 2)
    assert an.above_bound(res, float(peak.max()) * (1 - 1e-6), rtol=0.0).shape == (1, 2)
    assert an.above_bound(res, 1.0).tolist() == [[0.0, 50.0]]
    assert an.above_bound(res, 1.0, t_end=7.5).tolist() == [[0.0, 7.5]]
    with pytest.raises(ValueError, match="`rtol`"):
        an.above_bound(res, 1.0, rtol=-1.0)


def test_motion_animation_frames(run):
    anim = an.motion_animation(run, t_end=4.0, n_frames=4, title="unbounded", input_bound=600.0)
    assert len(anim) == 4 and anim.times[-1] == 4.0
    assert np.array_equal(anim.times, an.heading_clock(run, 4.0, 4))
    images = list(anim.frames(dpi=40))
    assert len(images) == 4 and images[0].size == (round(7.2 * 40), round(5.4 * 40))
    assert images[0].tobytes() != images[-1].tobytes()
    whole, near, inputs = anim.figure.axes
    assert (whole.get_xlabel(), whole.get_ylabel()) == ("x, m", "y, m")
    assert near.get_xlim() == (-1.5, 1.5)         # a 3 m window centred on C
    assert (inputs.get_xlabel(), inputs.get_xlim()) == ("time, s", (0.0, 4.0))
    # the window: the robot turned by its heading error, the reference by none, both relative to C
    anim.update(2)
    triangle = [p for p in near.patches if p.get_label() == "robot"][0]
    reference = [p for p in near.patches if p.get_label() == "reference pose"][0]
    t = anim.times[2]
    pose = np.array([np.interp(t, run.t, run.q[:, i]) for i in range(3)])
    ref = run.reference.evaluate(t)[0]
    e3 = pose[2] - ref[2]
    assert np.allclose(triangle.get_xy()[:3], an.platform_outline((*pose[:2], e3))["wheels"] - pose[:2])
    assert np.allclose(reference.get_xy()[:3], an.platform_outline((*ref[:2], 0.0))["wheels"] - pose[:2])
    readout = [text for text in near.texts if text.get_text().startswith("$e_3$")][0]
    assert readout.get_text() == f"$e_3$ = {e3:+.3f} rad".replace("-", "\u2212")
    # the inputs panel: three wheels, the bound at +-600 N, the cursor at the frame's time
    wheels = [line for line in inputs.lines if line.get_label() in ("$U_1$", "$U_2$", "$U_3$")]
    assert len(wheels) == 3 and np.allclose(wheels[1].get_ydata(), run.U[run.t <= 4.0, 1])
    bounds = sorted(float(line.get_ydata()[0]) for line in inputs.lines if line.get_label().startswith("bound"))
    assert bounds == [-600.0, 600.0]
    cursor = [a for a in anim.animated if a.axes is inputs and hasattr(a, "get_xdata")]
    assert len(cursor) == 1 and list(cursor[0].get_xdata()) == [t, t]
    dots = [a for a in anim.animated if a.axes is inputs and hasattr(a, "get_offsets")][0]
    assert np.allclose(dots.get_offsets(), [[t, np.interp(t, run.t, run.U[:, j])] for j in range(3)])
    marks = [line for line in inputs.lines if line.get_label().startswith("above it")]
    spans = an.above_bound(run, 600.0, 4.0)
    assert len(marks) == 1 and np.allclose(marks[0].get_xdata(), spans.mean(axis=1))
    assert f"{np.ptp(spans, axis=1).sum():.2f} s" in marks[0].get_label()
    # no bound: no bound lines, no marks; world headings: the robot as it is turned
    plain = an.motion_animation(run, t_end=4.0, n_frames=3, heading="world")
    assert not [line for line in plain.figure.axes[2].lines if line.get_label().startswith(("bound", "above"))]
    plain.update(1)
    world = [p for p in plain.figure.axes[1].patches if p.get_label() == "robot"][0]
    pose = np.array([np.interp(plain.times[1], run.t, run.q[:, i]) for i in range(3)])
    assert np.allclose(world.get_xy()[:3], an.platform_outline(pose)["wheels"] - pose[:2])
    # frame times of one's own
    own = an.motion_animation(run, t_end=4.0, times=an.frame_times(4.0, 3))
    assert own.times.tolist() == [0.0, 1.0, 4.0]
    with pytest.raises(ValueError, match="`times`"):
        an.motion_animation(run, t_end=4.0, times=[0.0, 5.0])
    with pytest.raises(ValueError, match="`heading`"):
        an.motion_animation(run, t_end=4.0, n_frames=2, heading="body")
    with pytest.raises(ValueError, match="`t_end`"):
        an.motion_animation(run, t_end=60.0)
    with pytest.raises(ValueError, match="`k`"):
        anim.update(4)
    with pytest.warns(UserWarning, match="Animation was deleted"):   # never rendered, then dropped
        funcanimation = anim.to_funcanimation()
        assert type(funcanimation).__name__ == "FuncAnimation"
        del funcanimation
        gc.collect()


def _decoded_frames(html):
    import base64
    import io
    import re

    from PIL import Image

    data = re.findall(r'data:image/png;base64,([^"]*)"', html)
    return [Image.open(io.BytesIO(base64.b64decode(d.replace("\\\n", "")))).convert("RGBA") for d in data]


def test_animation_html(run, tmp_path):
    anim = an.motion_animation(run, t_end=4.0, n_frames=3)
    html = an.animation_html(anim, name="test", dpi=40)
    assert html.count("data:image/png;base64,") == 3
    assert "://" not in html and "font-awesome" not in html and 'class="fa ' not in html
    assert "\u25b6" in html                       # the play button, as text
    assert html == an.animation_html(anim, name="test", dpi=40)    # byte-stable
    assert html != an.animation_html(anim, name="other", dpi=40)   # ids differ per name
    # the first frame is the image's background, set once, before the player starts
    assert html.count("style.background") == 1
    assert html.index("style.background") < html.index("new Animation(")
    with pytest.raises(ValueError, match="`embed_limit`"):
        an.animation_html(anim, embed_limit=0.001)
    with pytest.raises(TypeError, match="`animation`"):
        an.animation_html("anim")
    path = an.write_animation(anim, tmp_path / "a.html", dpi=40)
    assert open(path, encoding="utf-8").read().startswith("<!DOCTYPE html>")


def test_overlay_frames_compose_to_the_frames(run):
    from PIL import Image

    anim = an.motion_animation(run, t_end=4.0, n_frames=4, input_bound=600.0)
    html = an.animation_html(anim, name="overlay", dpi=40, colors=64)
    first, *later = _decoded_frames(html)
    assert np.asarray(first)[..., 3].min() == 255              # the first frame is whole
    rendered = [np.asarray(image).astype(int) for image in anim.frames(40)]
    for k, overlay in enumerate(later, start=1):
        alpha = np.asarray(overlay)[..., 3]
        assert set(np.unique(alpha)) <= {0, 255}
        assert 0 < (alpha == 255).mean() < 0.5                  # only what moved is drawn
        changed = np.any(rendered[k] != rendered[0], axis=-1)
        assert np.array_equal(alpha == 255, changed)            # exactly the pixels that differ
        composite = np.asarray(Image.alpha_composite(first, overlay).convert("RGB")).astype(int)
        whole = np.asarray(Image.fromarray(rendered[k].astype(np.uint8)).quantize(
            colors=64, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).convert("RGB")).astype(int)
        # as close to the frame as a whole palette frame is, up to the palettes' own rounding
        assert np.abs(composite - rendered[k]).mean() <= np.abs(whole - rendered[k]).mean() + 2.0


def test_plot_error_components(run):
    fig = an.plot_error_components({"unbounded": run, "again": run})
    assert len(fig.axes) == 6
    assert [ax.get_xlabel() for ax in fig.axes] == ["", "", "", "", "time, s", "time, s"]
    assert [fig.axes[i].get_ylabel() for i in (0, 2, 4)] == ["$e_1$, $e_2$, m", "$e_3$, rad", r"$\|e\|$, m and rad"]
    norm_axes = fig.axes[4]
    assert norm_axes.get_yscale() == "log"
    # the tolerance line at settle_tol and the settling time t_settle, in every row
    assert [line.get_ydata()[0] for line in norm_axes.lines if line.get_linestyle() == "--"] == [run.settle_tol]
    for ax in fig.axes:
        marks = [line.get_xdata()[0] for line in ax.lines if line.get_linestyle() == ":"]
        assert marks == [run.t_settle]
    labels = [text.get_text() for text in fig.legends[0].get_texts()]
    assert "$\\|e\\|$ = 0.01, the settling tolerance" in labels
    unsettled = figure_simulations(["fig11-12"], time_step=0.5)["fig11-12"]   # not settled in 120 s
    assert not math.isfinite(unsettled.t_settle)
    fig = an.plot_error_components({"PD+": unsettled})
    assert all(line.get_linestyle() != ":" for ax in fig.axes for line in ax.lines)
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

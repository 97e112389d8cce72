"""omnitrack.book.studies.mismatch: mismatched parameters, the missing feedforward, spectra, residual
measures and the tolerance bisection.

Reference values: closed forms (the missing feedforward of a centered design along (4.2); exact
FFT amplitudes of harmonics that fit the window; the linearized angle loop), and independent
computations through omnitrack.model and omnitrack.simulation.
"""
import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, strategies as st

from omnitrack import BoundedController, PDPlusController, RobotParameters, UnboundedController, gyro_damping_matrix, mass_matrix, simulate
from omnitrack.book import paper
from omnitrack.book.studies import mismatch

times = st.floats(0.0, 100.0, allow_nan=False)
offsets = st.floats(0.0, 0.25)
angles = st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False)


# --------------------------------------------------------------------------- parameters
def test_section4_controllers_have_the_papers_gains():
    ctrls = mismatch.section4_controllers()
    assert ctrls["unbounded"] == UnboundedController(paper.GAMMA_UNBOUNDED, paper.MU_UNBOUNDED)
    assert ctrls["bounded"] == BoundedController(paper.GAMMA_BOUNDED)
    assert ctrls["pdplus"] == PDPlusController(paper.GAMMA_PDPLUS)
    assert ctrls["cylindrical"].gamma == paper.GAMMA_BOUNDED and ctrls["cylindrical"].third == "sin"


def test_centered_design_only_moves_the_mass_center(params):
    design = mismatch.centered_design(params)
    assert design.d == 0.0
    assert dataclasses.replace(design, d=params.d) == params
    with pytest.raises(TypeError, match="`params`"):
        mismatch.centered_design("paper")


def test_load_parameters(params):
    p = mismatch.load_parameters(params, d=0.2, alpha=1.0, m0=30.0)
    assert (p.d, p.alpha, p.m0) == (0.2, 1.0, 30.0)
    assert p.Is == pytest.approx(30.0 * (0.2**2 + p.rho0**2) + 3 * p.m1 * (p.rho1**2 + p.a**2)
                                 + 3 * p.m1 * p.rho3**2 * p.a**2 / p.r**2)
    assert mismatch.load_parameters(params, d=0.1, alpha=0.0).m0 == params.m0
    with pytest.raises(ValueError, match="`d`"):
        mismatch.load_parameters(params, d=-0.1, alpha=0.0)
    with pytest.raises(ValueError, match="`m0`"):
        mismatch.load_parameters(params, d=0.1, alpha=0.0, m0=0.0)


def test_offset_grid_is_d_major(params):
    plants, grid = mismatch.offset_grid([0.0, 0.1, 0.2], [0.0, 2.0], params)
    assert len(plants) == 6 and list(grid.columns) == ["d", "alpha"]
    assert [(p.d, p.alpha) for p in plants] == list(zip(grid["d"], grid["alpha"]))
    assert grid["d"].tolist() == [0.0, 0.0, 0.1, 0.1, 0.2, 0.2]
    with pytest.raises(ValueError, match="`d_values`"):
        mismatch.offset_grid([-0.1], [0.0])
    with pytest.raises(ValueError, match="`alpha_values`"):
        mismatch.offset_grid([0.1], [])


@given(d1=offsets, a1=angles, d2=offsets, a2=angles)
def test_first_moment_mismatch_closed_form(params, d1, a1, d2, a2):
    """|m0 d1 e^{i a1} - m0 d2 e^{i a2}| = m0 sqrt((d1 - d2)^2 + 4 d1 d2 sin^2((a1 - a2)/2)).

    This form of the law of cosines has no cancellation when the two offsets nearly coincide
    (d1^2 + d2^2 - 2 d1 d2 cos(a1 - a2) loses all its digits there). abs: the rounding of the
    complex first moments themselves, m0 d eps with m0 d <= 5 kg m."""
    p1 = mismatch.load_parameters(params, d=d1, alpha=a1)
    p2 = mismatch.load_parameters(params, d=d2, alpha=a2)
    expected = params.m0 * math.sqrt((d1 - d2)**2 + 4 * d1 * d2 * math.sin((a1 - a2) / 2)**2)
    assert mismatch.first_moment_mismatch(p1, p2) == pytest.approx(expected, rel=1e-9, abs=1e-13)
    assert mismatch.first_moment_mismatch(p1, p1) == 0.0


# --------------------------------------------------------------------------- missing feedforward
@given(t=times)
def test_missing_feedforward_of_the_centered_design(params, reference, t):
    """Eq. (eq-15-missing): (-c w^2, -s w^2, -s q1'' + c q2'') along (4.2), w = 10 rad/s."""
    q0, dq0, ddq0 = reference.evaluate(t)
    c, s = params.c(q0[2]), params.s(q0[2])
    expected = [-c * dq0[2] ** 2, -s * dq0[2] ** 2, -s * ddq0[0] + c * ddq0[1]]
    got = mismatch.missing_feedforward(t, params, mismatch.centered_design(params), reference)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)


@given(t=times, d=offsets, alpha=angles)
def test_missing_feedforward_against_the_model_matrices(params, reference, t, d, alpha):
    """Independent computation: (A_p - A_m) q0'' + (B_p - B_m) q0' from omnitrack.model."""
    plant = mismatch.load_parameters(params, d=d, alpha=alpha)
    _, dq0, ddq0 = reference.evaluate(t)
    q3 = reference.evaluate(t)[0][2]
    expected = ((mass_matrix(q3, plant) - mass_matrix(q3, params)) @ ddq0
                + (gyro_damping_matrix(q3, dq0[2], plant) - gyro_damping_matrix(q3, dq0[2], params)) @ dq0)
    got = mismatch.missing_feedforward(t, plant, params, reference)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-9)


def test_missing_feedforward_vanishes_without_mismatch(params):
    got = mismatch.missing_feedforward(np.linspace(0, 10, 50), params, params)
    assert got.shape == (50, 3) and np.all(got == 0.0)


def test_missing_feedforward_lines(params):
    """The centered design leaves 100 N at 10 rad/s (rows 1-2) and 25, 5 N m at 9, 11 rad/s."""
    t = 2 * np.pi * np.arange(256) / 256
    omega, amp = mismatch.spectrum(t, mismatch.missing_feedforward(t, params, mismatch.centered_design(params)))
    np.testing.assert_allclose(amp[10, :2], params.m0d * 100.0, rtol=1e-12)
    np.testing.assert_allclose(amp[[9, 11], 2], [25.0 * params.m0d, 5.0 * params.m0d], rtol=1e-12)
    amp[10, :2] = amp[9, 2] = amp[11, 2] = 0.0
    assert amp.max() < 1e-9


# --------------------------------------------------------------------------- spectra
@given(a=st.floats(0.01, 10.0), k=st.integers(1, 40), phase=st.floats(-3.0, 3.0), mean=st.floats(-5, 5))
def test_spectrum_is_exact_for_harmonics_that_fit(a, k, phase, mean):
    t = 4 * np.pi * np.arange(200) / 200  # window 4 pi: bins at multiples of 0.5 rad/s
    omega, amp = mismatch.spectrum(t, mean + a * np.cos(0.5 * k * t + phase))
    assert omega[k] == pytest.approx(0.5 * k)
    assert amp[k] == pytest.approx(a, rel=1e-10)
    assert amp[0] == pytest.approx(abs(mean), abs=1e-10)
    assert np.delete(amp, [0, k]).max() < 1e-9 * max(a, 1.0)


def test_spectrum_nyquist_bin_is_not_doubled():
    t = np.arange(8) * 0.5
    _, amp = mismatch.spectrum(t, np.cos(np.pi * t / 0.5))  # (-1)^k: the Nyquist frequency
    assert amp[-1] == pytest.approx(1.0)


def test_spectrum_of_several_signals():
    t = 2 * np.pi * np.arange(64) / 64
    x = np.stack([np.sin(3 * t), 2 * np.cos(5 * t)], axis=1)
    _, amp = mismatch.spectrum(t, x)
    assert amp.shape == (33, 2)
    np.testing.assert_allclose([amp[3, 0], amp[5, 1]], [1.0, 2.0])


def test_spectrum_and_dominant_frequency_reject_bad_input():
    t = np.linspace(0, 1, 10)
    with pytest.raises(ValueError, match="uniformly spaced"):
        mismatch.spectrum(t ** 2, t)
    with pytest.raises(ValueError, match="`x`"):
        mismatch.spectrum(t, t[:5])
    with pytest.raises(ValueError, match="`t`"):
        mismatch.spectrum(t[:2], t[:2])
    with pytest.raises(ValueError, match="one signal"):
        mismatch.dominant_frequency(t, np.stack([t, t], axis=1))


def test_dominant_frequency_ignores_the_mean():
    t = 2 * np.pi * np.arange(128) / 128
    assert mismatch.dominant_frequency(t, 100.0 + 0.1 * np.sin(9 * t) + 0.05 * np.sin(t)) == pytest.approx(9.0)


@given(a=st.floats(0.1, 5.0), b=st.floats(0.1, 5.0))
def test_harmonic_amplitude_separates_lines(a, b):
    t = 2 * np.pi * np.arange(300) / 300
    x = a * np.sin(9 * t + 0.3) + b * np.cos(11 * t) + 2.0
    assert mismatch.harmonic_amplitude(t, x, 9.0) == pytest.approx(a, rel=1e-9)
    assert mismatch.harmonic_amplitude(t, x, 11.0) == pytest.approx(b, rel=1e-9)
    with pytest.raises(ValueError, match="`omega`"):
        mismatch.harmonic_amplitude(t, x, 0.0)


def test_linear_angle_amplitude_closed_form(params):
    """tau / |gamma3 - J w^2 + i w (2 a^2 h + mu3)| with J = Is - (m0 d)^2 / m."""
    J = params.Is - params.m0d**2 / params.m
    ctrl = UnboundedController((25, 25, 20), (35, 35, 20))
    expected = 25.0 / abs(20 - J * 81 + 9j * (2 * 0.25**2 * 9 + 20))
    assert mismatch.linear_angle_amplitude(ctrl, params, torque=25.0, omega=9.0) == pytest.approx(expected)
    bounded = BoundedController((32, 32, 1.5))
    expected = 2.0 / abs(1.5 - J * 121 + 11j * (2 * 0.25**2 * 9))
    assert mismatch.linear_angle_amplitude(bounded, params, torque=2.0, omega=11.0) == pytest.approx(expected)
    with pytest.raises(TypeError, match="`controller`"):
        mismatch.linear_angle_amplitude("bounded", params, torque=1.0, omega=1.0)


# --------------------------------------------------------------------------- residual measures
def test_residual_grid():
    g = mismatch.residual_grid(40.0, 10.0, 5)
    np.testing.assert_allclose(g, [10.0, 20.0, 30.0, 32.0, 34.0, 36.0, 38.0, 40.0])
    with pytest.raises(ValueError, match="`window`"):
        mismatch.residual_grid(10.0, 6.0)
    with pytest.raises(ValueError, match="`n_window`"):
        mismatch.residual_grid(10.0, 2.0, 3)


def test_residual_measures_of_a_known_error():
    t = mismatch.residual_grid(8 * np.pi, 2 * np.pi, 128)
    e = np.zeros((t.size, 3))
    e[:, 0] = 0.03 * np.cos(10 * t)
    e[:, 1] = 0.03 * np.sin(10 * t)
    e[:, 2] = -0.1 + 0.2 * np.sin(9 * t)
    norm2 = 0.03**2 + 0.1**2 + 0.02  # mean of ||e||^2
    m = mismatch.residual_measures(t, e, running=norm2 * t)
    assert m["rms_e"] == pytest.approx(math.sqrt(norm2), rel=1e-9)
    assert m["max_e_xy"] == pytest.approx(0.03)
    assert m["max_abs_e3"] == pytest.approx(0.3, rel=1e-3)
    assert m["mean_e3"] == pytest.approx(-0.1)
    assert (m["omega_e1"], m["omega_e3"]) == (10.0, 9.0)
    assert m["growth"] == pytest.approx(1.0) and m["bounded"]


def test_residual_measures_flag_a_growing_error():
    t = mismatch.residual_grid(40.0, 5.0, 64)
    e = np.zeros((t.size, 3))
    e[:, 2] = -9.0 * t  # the platform turns 9 rad/s slower than its reference
    m = mismatch.residual_measures(t, e, running=81.0 * t**3 / 3)
    assert m["growth"] >= 2.0 and not m["bounded"]
    tiny = mismatch.residual_measures(t, 1e-6 * e / 400, running=1e-20 * t**3)
    assert tiny["bounded"], "an error below the noise floor counts as bounded"
    assert math.isnan(mismatch.residual_measures(t, e)["growth"])
    with pytest.raises(ValueError, match="`running`"):
        mismatch.residual_measures(t, e, running=t[:-1])
    with pytest.raises(ValueError, match="`e`"):
        mismatch.residual_measures(t, e[:, :2])


def test_residual_errors_on_the_nominal_plant_is_zero(params):
    table = mismatch.residual_errors(mismatch.section4_controllers()["bounded"], [params, params],
                                     t_final=8 * np.pi)
    assert list(table.columns) == ["rms_e", "max_e", "max_e_xy", "max_abs_e3", "mean_e3", "omega_e1",
                                   "omega_e3", "growth", "bounded", "ok"]
    assert len(table) == 2 and (table["max_e"] < 1e-5).all() and table["bounded"].all() and table["ok"].all()


def test_residual_errors_against_a_direct_simulation(params, reference):
    """The measures equal those computed from simulate's own output on the window."""
    ctrl = mismatch.section4_controllers()["unbounded"]
    design = mismatch.centered_design(params)
    T, w = 8 * np.pi, 2 * np.pi
    row = mismatch.residual_errors(ctrl, params, controller_params=design, t_final=T, window=w,
                                   n_window=256).iloc[0]
    grid = T - w + w * np.arange(257) / 256
    q0, dq0, _ = reference.evaluate(0.0)
    run = simulate(ctrl, q0, dq0, T, controller_params=design, t_eval=grid, rtol=1e-8, atol=1e-8)
    norm = np.linalg.norm(run.e, axis=1)
    assert row["max_e"] == pytest.approx(norm.max(), rel=1e-9)
    assert row["rms_e"] == pytest.approx(math.sqrt(np.mean(norm[:-1] ** 2)), rel=1e-9)
    assert row["omega_e1"] == 10.0 and row["omega_e3"] == 9.0


def test_residual_errors_broadcasts_and_checks_lengths(params):
    ctrl = mismatch.section4_controllers()["pdplus"]
    table = mismatch.residual_errors(ctrl, params, input_limit=[np.inf, 1e4, 1e5], t_final=4 * np.pi,
                                     window=np.pi, n_window=16)
    assert len(table) == 3
    with pytest.raises(ValueError, match="one length"):
        mismatch.residual_errors(ctrl, [params, params], input_limit=[1e4, 1e4, 1e4])
    with pytest.raises(TypeError, match="`controller`"):
        mismatch.residual_errors("pdplus", params)
    with pytest.raises(ValueError, match="`chunk`"):
        mismatch.residual_errors(ctrl, params, chunk=0)
    # initial states of shape (N, 3) set the batch size too (they used to fail in np.broadcast_to)
    q0 = [[21.0, 2.0, 0.78], [21.5, 2.0, 0.78]]
    starts = mismatch.residual_errors(ctrl, params, q_initial=q0, t_final=4 * np.pi, window=np.pi, n_window=16)
    assert len(starts) == 2 and starts["max_e"].iloc[0] != starts["max_e"].iloc[1]
    with pytest.raises(ValueError, match=r"`params` \(3\), `q_initial` \(2\) must have one length"):
        mismatch.residual_errors(ctrl, [params] * 3, q_initial=q0)
    with pytest.raises(ValueError, match="`dq_initial` must have shape"):
        mismatch.residual_errors(ctrl, params, dq_initial=[1.0, 2.0])


def test_residual_errors_in_chunks_equal_one_batch(params):
    ctrl = mismatch.section4_controllers()["unbounded"]
    plants, _ = mismatch.offset_grid([0.0, 0.1], [0.0, 1.0, 2.0], params)
    options = dict(controller_params=params, t_final=4 * np.pi, window=np.pi, n_window=32)
    pd.testing.assert_frame_equal(mismatch.residual_errors(ctrl, plants, chunk=4, **options),
                                  mismatch.residual_errors(ctrl, plants, **options))


def test_offset_summary(params):
    table = pd.DataFrame({"controller": ["a"] * 4 + ["b"] * 4,
                          "d": [0.05, 0.1, 0.2, 0.25] * 2, "alpha": [params.alpha] * 8,
                          "max_e": [0.0, 1.0, 3.0, 2.0, 0.0, 1.0, 50.0, 60.0],
                          "bounded": [True] * 4 + [True, True, False, False]})
    out = mismatch.offset_summary(table, model=params)
    assert out.loc["a", "bounded"] == 4 and math.isnan(out.loc["a", "smallest delta growing"])
    assert out.loc["b", "smallest delta growing"] == pytest.approx(0.15)
    assert out.loc["a", "rank correlation"] == pytest.approx(0.5)
    assert out.loc["b", "largest max_e bounded"] == 1.0
    with pytest.raises(TypeError, match="`table`"):
        mismatch.offset_summary(table.drop(columns="bounded"))


# --------------------------------------------------------------------------- tolerance
def test_tolerated_offset_brackets_the_threshold(params):
    ctrl = mismatch.section4_controllers()["unbounded"]
    options = dict(t_final=8 * np.pi, window=2 * np.pi, n_window=128)
    result = mismatch.tolerated_offset(ctrl, thresholds=(0.01,), bounded=True, params=params, n_alpha=2,
                                       d_min=1e-3, d_max=0.02, n_scan=3, rel_tol=0.05, **options)
    row = result.table.iloc[0]
    assert row["criterion"] == "max_e <= 0.01"
    assert row["fails_at"] / row["tolerated"] <= 1.05
    design = mismatch.centered_design(params)
    for d, passes in ((row["tolerated"], True), (row["fails_at"], False)):
        plants = [mismatch.load_parameters(params, d=d, alpha=a) for a in (0.0, np.pi)]
        worst = mismatch.residual_errors(ctrl, plants, controller_params=design, **options)["max_e"].max()
        assert (worst <= 0.01) == passes
    bounded = result.table.iloc[1]
    assert bounded["tolerated"] == 0.02 and math.isnan(bounded["fails_at"])
    assert list(result.scan["d"]) == pytest.approx([1e-3, math.sqrt(2e-5), 0.02])
    assert result.runs == 6 + sum(result.table["evaluations"])


def test_tolerated_offset_rejects_bad_input():
    ctrl = mismatch.section4_controllers()["unbounded"]
    with pytest.raises(ValueError, match="no criterion"):
        mismatch.tolerated_offset(ctrl, thresholds=(), bounded=False)
    with pytest.raises(ValueError, match="`d_max`"):
        mismatch.tolerated_offset(ctrl, d_min=0.1, d_max=0.05)
    with pytest.raises(ValueError, match="`n_alpha`"):
        mismatch.tolerated_offset(ctrl, n_alpha=0)
    with pytest.raises(ValueError, match="`n_scan`"):
        mismatch.tolerated_offset(ctrl, n_scan=1)
    with pytest.raises(ValueError, match="`thresholds`"):
        mismatch.tolerated_offset(ctrl, thresholds=(-1.0,))


def test_tolerance_summary_formats():
    table = pd.DataFrame({"criterion": ["max_e <= 0.01", "bounded", "max_e <= 0.1"],
                          "tolerated": [0.003113, 0.25, 0.0], "fails_at": [0.00316, math.nan, 1e-4],
                          "worst_alpha": [0.0, math.nan, 0.0], "evaluations": [8, 0, 0]})
    result = mismatch.ToleranceResult(table=table, scan=pd.DataFrame(), runs=8)
    out = mismatch.tolerance_summary({"x": result})
    assert out.loc["x"].tolist() == ["3.11", ">= 250", "< 0.1"]
    with pytest.raises(TypeError, match="ToleranceResult"):
        mismatch.tolerance_summary({"x": table})


# --------------------------------------------------------------------------- figures
def test_mismatch_figures_are_figures(params, reference):
    from matplotlib.figure import Figure

    from omnitrack.book.plotting import robustness

    ctrl = mismatch.section4_controllers()["unbounded"]
    q0, dq0, _ = reference.evaluate(0.0)
    grid = np.linspace(2 * np.pi, 4 * np.pi, 129)
    run = simulate(ctrl, q0, dq0, 4 * np.pi, controller_params=mismatch.centered_design(params), t_eval=grid,
                   rtol=1e-8, atol=1e-8)
    fig = robustness.plot_residual_errors({"unbounded": run, "other": run})
    assert isinstance(fig, Figure) and len(fig.axes) == 4
    assert fig._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n" and repr(fig).startswith("<Figure")
    table = pd.DataFrame({"controller": ["a"] * 4, "d": [0.0, 0.0, 0.1, 0.1], "alpha": [0.0, np.pi] * 2,
                          "max_e": [0.0, 0.1, 1.0, 10.0], "bounded": [True, True, True, False]})
    fig = robustness.plot_offset_maps(table, nominal=(0.05, 0.5))
    assert len(fig.axes) == 2  # one map and its colour bar
    with pytest.raises(TypeError, match="`table`"):
        robustness.plot_offset_maps(table.drop(columns="bounded"))
    scan = pd.DataFrame({"d": [1e-3, 1e-2, 1e-1], "max_e": [0.003, 0.03, 500.0], "bounded": [True, True, False]})
    assert len(robustness.plot_tolerance_scan({"bounded": scan}).axes) == 1
    with pytest.raises(TypeError, match="`scans`"):
        robustness.plot_tolerance_scan({})
    with pytest.raises(TypeError, match="`results`"):
        robustness.plot_residual_errors([run])

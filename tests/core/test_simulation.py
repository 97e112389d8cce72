"""The closed-loop simulator: accuracy of the indices, backends, batch mode, Lyapunov functions,
convergence of the tracking error, failures and input checking."""
import math
import os
import pathlib
import time

import numpy as np
import pytest
from scipy.integrate import simpson

from omnitrack import (BatchResult, BoundedController, CallableReference, CylindricalController,
                       HarmonicReference, PDPlusController, RobotParameters, SimulationError,
                       SimulationResult, UnboundedController, mass_matrix, simulate,
                       theorem1_condition, theorem2_condition)
from section4 import SETUPS, TABLE2_CONTROLLERS, TABLE2_INITIAL
from omnitrack.simulation import DEFAULT_ATOL, DEFAULT_RTOL

INDICES = ("isi", "rmse_e", "rmse_de")


def _table_runs():
    """The set-ups of Table 1 (T = 120 s) and Table 2 (absolute reading of the initial data, T = 50 s)."""
    runs = {key: (SETUPS[key].controller, SETUPS[key].q_initial, SETUPS[key].dq_initial,
                  SETUPS[key].t_final) for key in ("fig5-7", "fig11-12")}
    q0, dq0 = TABLE2_INITIAL
    for name, controller in TABLE2_CONTROLLERS.items():
        runs[f"table2-{name}"] = (controller, q0, dq0, 50.0)
    return runs


TABLE_RUNS = _table_runs()


# ----------------------------------------------------------------------------- (a) accuracy
@pytest.mark.parametrize("key", list(TABLE_RUNS))
def test_indices_converged_at_default_tolerances(key):
    """Independent computation: the same run at rtol = atol = 1e-12. ISI, RMSE(e) and RMSE(e') at
    the defaults (1e-10) agree with it to at least 6 significant digits (relative difference
    < 5e-7) -- the default accuracy requirement. Measured: about 9 digits or better."""
    controller, q0, dq0, t_final = TABLE_RUNS[key]
    default = simulate(controller, q0, dq0, t_final, n_points=0)
    fine = simulate(controller, q0, dq0, t_final, n_points=0, rtol=1e-12, atol=1e-12)
    assert (default.stats.rtol, default.stats.atol) == (DEFAULT_RTOL, DEFAULT_ATOL) == (1e-10, 1e-10)
    for name in INDICES:
        a, b = getattr(default, name), getattr(fine, name)
        assert abs(a - b) < 5e-7 * abs(b), (name, a, b)
    assert fine.stats.nfev > default.stats.nfev


def test_indices_match_quadrature_of_dense_output(reference):
    """Independent computation: ISI = int ||U||^2 and RMSE from Simpson's rule over the dense output
    (U recomputed on the grid by the controller) agree with the integrated indices; the running
    integrals end at the indices."""
    setup = SETUPS["fig2-4"]
    res = simulate(setup.controller, setup.q_initial, setup.dq_initial, 10.0, n_points=20001, rtol=1e-12, atol=1e-12)
    isi = simpson(np.sum(res.U**2, axis=1), x=res.t)
    rmse_e = math.sqrt(simpson(np.sum(res.e**2, axis=1), x=res.t) / 10.0)
    rmse_de = math.sqrt(simpson(np.sum(res.de**2, axis=1), x=res.t) / 10.0)
    assert res.isi == pytest.approx(isi, rel=1e-8)
    assert res.rmse_e == pytest.approx(rmse_e, rel=1e-8)
    assert res.rmse_de == pytest.approx(rmse_de, rel=1e-8)
    np.testing.assert_allclose(res.running[-1, :3], [res.isi, res.rmse_e**2 * 10, res.rmse_de**2 * 10], rtol=1e-13)
    np.testing.assert_array_equal(res.running[0], 0.0)
    assert res.isi_feedforward == pytest.approx(simpson(np.sum(res.controls.U_feedforward**2, axis=1), x=res.t), rel=1e-8)
    assert res.isi_stabilizing == pytest.approx(simpson(np.sum(res.controls.U_stabilizing**2, axis=1), x=res.t), rel=1e-8)
    # the cross term, which omnitrack.book.studies.energy reports as ISI minus the two integrated parts,
    # equals 2 int U_ff . U_stab computed from the dense output
    cross = 2.0 * simpson(np.sum(res.controls.U_feedforward * res.controls.U_stabilizing, axis=1), x=res.t)
    assert res.isi - res.isi_feedforward - res.isi_stabilizing == pytest.approx(cross, abs=1e-8 * res.isi)


# ----------------------------------------------------------------------------- (b) backends
@pytest.mark.parametrize("key, t_final", [("fig2-4", 3.0), ("fig5-7", 3.0)])
def test_compiled_path_agrees_with_scipy_path(reference, key, t_final):
    """Independent computation: scipy's DOP853 on the same equations, through a CallableReference
    wrapping HarmonicReference.paper().evaluate; ISI and final state agree to 1e-7 relative."""
    setup = SETUPS[key]
    compiled = simulate(setup.controller, setup.q_initial, setup.dq_initial, t_final, n_points=11)
    scipy_run = simulate(setup.controller, setup.q_initial, setup.dq_initial, t_final, n_points=11,
                         reference=CallableReference(reference.evaluate))
    assert compiled.stats.backend == "compiled DOP853" and scipy_run.stats.backend == "scipy DOP853"
    assert compiled.isi == pytest.approx(scipy_run.isi, rel=1e-7)
    for name in ("rmse_e", "rmse_de"):
        assert getattr(compiled, name) == pytest.approx(getattr(scipy_run, name), rel=1e-7)
    scale = np.abs(scipy_run.q_final).max()
    np.testing.assert_allclose(compiled.q_final, scipy_run.q_final, rtol=1e-7, atol=1e-7 * scale)
    np.testing.assert_allclose(compiled.dq_final, scipy_run.dq_final, rtol=1e-7,
                               atol=1e-7 * np.abs(scipy_run.dq_final).max())
    np.testing.assert_allclose(compiled.q, scipy_run.q, rtol=1e-7, atol=1e-7 * scale)


def test_scipy_path_batch_with_cylindrical_controller(reference):
    """The scipy path runs a batch of cylindrical controllers (the reading of (4.10) is one branch
    for the vectorized right-hand side) and agrees with the compiled path."""
    ctrl = CylindricalController((32.0, 32.0, 1.5), third="sin_half")
    q0 = np.array([[101.0, -98.0, -2.21], [21.0, 2.0, 0.0]])
    compiled = simulate(ctrl, q0, (25.0, -15.0, 20.0), 1.0)
    scipy_run = simulate(ctrl, q0, (25.0, -15.0, 20.0), 1.0, reference=CallableReference(reference.evaluate))
    np.testing.assert_allclose(compiled.isi, scipy_run.isi, rtol=1e-7)
    np.testing.assert_allclose(compiled.q_final, scipy_run.q_final, rtol=1e-7)
    with pytest.raises(ValueError, match=r"same `third` reading"):
        simulate([ctrl, CylindricalController((32.0, 32.0, 1.5), third="sin")], q0, (25.0, -15.0, 20.0), 1.0,
                 reference=CallableReference(reference.evaluate))


# ----------------------------------------------------------------------------- (c) batch mode
def test_batch_equals_single_runs():
    """Independent computation: each run of a compiled batch equals the same run made alone
    (every trajectory has its own adaptive step), to rounding."""
    setup = SETUPS["fig5-7"]
    q0 = np.array([setup.q_initial, (51.0, -68.0, -2.21), (0.0, 0.0, 0.0)])
    dq0 = np.array([setup.dq_initial, (25.0, -15.0, 20.0), (1.0, 2.0, 3.0)])
    batch = simulate(setup.controller, q0, dq0, 20.0)
    assert isinstance(batch, BatchResult) and len(batch) == 3 and batch.y is None
    assert batch.ok.all() and batch.backend == "compiled DOP853"
    for k in range(3):
        single = simulate(setup.controller, q0[k], dq0[k], 20.0, n_points=0)
        for name in INDICES + ("isi_feedforward", "isi_stabilizing", "t_settle"):
            assert getattr(batch, name)[k] == pytest.approx(getattr(single, name), rel=1e-13)
        for name in ("q_final", "dq_final", "e_final", "de_final"):
            np.testing.assert_allclose(getattr(batch, name)[k], getattr(single, name), rtol=1e-13, atol=1e-12)
        assert batch.nfev[k] == single.stats.nfev and batch.nsteps[k] == single.stats.nsteps


def test_batch_broadcasts_and_returns_grid():
    """q0 of shape (N, 3) with a (3,) dq0 is broadcast; a requested grid fills ``y`` per run."""
    setup = SETUPS["fig2-4"]
    q0 = np.array([setup.q_initial, (60.0, -60.0, 0.0)])
    t_eval = np.linspace(0.0, 3.0, 7)
    batch = simulate(setup.controller, q0, setup.dq_initial, 3.0, t_eval=t_eval)
    assert batch.y.shape == (2, 7, 11)
    np.testing.assert_array_equal(batch.dq_initial, [setup.dq_initial, setup.dq_initial])
    single = simulate(setup.controller, q0[1], setup.dq_initial, 3.0, t_eval=t_eval)
    np.testing.assert_allclose(batch.y[1, :, :3], single.q, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(batch.y[1, :, 6:], single.running, rtol=1e-13, atol=1e-12)


def test_batch_with_per_run_params_and_controllers(params):
    """Sequences of N params (a damping sweep) and of N controllers (a gain sweep) give each run
    its own; each equals the single run with that params/controller."""
    setup = SETUPS["fig5-7"]
    dampings = [params, params.with_damping(30.0), params.with_damping(70.0)]
    gains = [BoundedController((32.0, 32.0, 1.5)), BoundedController((10.0, 10.0, 1.0)),
             BoundedController((50.0, 40.0, 3.0))]
    q0 = np.tile(setup.q_initial, (3, 1))
    batch = simulate(gains, q0, setup.dq_initial, 10.0, params=dampings)
    assert batch.params == dampings and batch.controller == gains
    for k in range(3):
        single = simulate(gains[k], setup.q_initial, setup.dq_initial, 10.0, params=dampings[k], n_points=0)
        assert batch.isi[k] == pytest.approx(single.isi, rel=1e-13)
        np.testing.assert_allclose(batch.q_final[k], single.q_final, rtol=1e-13)
    assert len(set(np.round(batch.isi, 3))) == 3  # the runs did differ


def test_scipy_batch_agrees_with_single_runs(reference):
    """The scipy batch shares one step sequence across runs, so it agrees with single runs to the
    tolerance, not to rounding."""
    wrapped = CallableReference(reference.evaluate)
    setup = SETUPS["fig2-4"]
    q0 = np.array([setup.q_initial, (30.0, 0.0, 1.0)])
    batch = simulate(setup.controller, q0, setup.dq_initial, 1.0, reference=wrapped)
    assert batch.backend == "scipy DOP853"
    for k in range(2):
        single = simulate(setup.controller, q0[k], setup.dq_initial, 1.0, reference=wrapped, n_points=0)
        assert batch.isi[k] == pytest.approx(single.isi, rel=1e-8)
        np.testing.assert_allclose(batch.q_final[k], single.q_final, rtol=1e-8)


# ----------------------------------------------------------------------------- (d) Lyapunov functions
def _kinetic_part(res):
    return 0.5 * np.einsum("ni,nij,nj->n", res.de, mass_matrix(res.q[:, 2], res.params), res.de)


def _check_non_increasing(V):
    """V non-increasing up to 1e-9 of V(0) (dense-output interpolation); returns the worst rise / V(0)."""
    rise = np.diff(V).max() / V[0]
    assert rise <= 1e-9, rise
    return rise


def test_lyapunov_37_non_increasing_for_unbounded_controller():
    """Theorem 1: (3.3) holds for the Figs 2-4 set-up, so V = 1/2 e'^T A(q3) e' + 1/2 sum gamma_j e_j^2
    of (3.7) is non-increasing along the trajectory (checked on 20001 points of the dense output)."""
    setup = SETUPS["fig2-4"]
    assert theorem1_condition(setup.controller.mu).holds
    res = simulate(setup.controller, setup.q_initial, setup.dq_initial, setup.t_final, n_points=20001)
    V = _kinetic_part(res) + 0.5 * np.sum(np.array(setup.controller.gamma) * res.e**2, axis=1)
    _check_non_increasing(V)
    assert V[-1] < 1e-15 * V[0]
    # While V is not yet at rounding level it decreases strictly, relative to its current value.
    alive = V[:-1] > 1e-8 * V[0]
    assert np.all(np.diff(V)[alive] < 0)


def test_lyapunov_320_non_increasing_for_bounded_controller_with_damping_70(params):
    """Theorem 2: (3.19) holds with h = 70, so V = 1/2 e'^T A e' + sum gamma_j (e_j arctan e_j -
    1/2 ln(1 + e_j^2)) of (3.20) is non-increasing along the Figs 5-7 trajectory."""
    setup = SETUPS["fig5-7"]
    damped = params.with_damping(70.0)
    assert theorem2_condition(params=damped).holds
    res = simulate(setup.controller, setup.q_initial, setup.dq_initial, setup.t_final, params=damped, n_points=20001)
    e = res.e
    potential = np.sum(np.array(setup.controller.gamma) * (e * np.arctan(e) - 0.5 * np.log1p(e**2)), axis=1)
    V = _kinetic_part(res) + potential
    _check_non_increasing(V)
    assert np.all(np.diff(V) < 0)
    assert V[-1] < 0.1 * V[0]


# ----------------------------------------------------------------------------- (e) convergence
@pytest.mark.parametrize("key, e_bound, de_bound", [("fig2-4", 1e-9, 1e-8), ("fig5-7", 2e-3, 2e-3)])
def test_tracking_error_goes_to_zero(key, e_bound, de_bound):
    """Figs 2-4 (Theorem 1) and Figs 5-7 (bounded controller at h = 9): the error at T is small.
    Measured: |e(50)| ~ 2e-12, |e'(50)| ~ 1e-11 (Figs 2-4); |e(120)| ~ 1.3e-4, |e'(120)| ~ 1.2e-4
    (Figs 5-7). Bounds carry a margin of ~10x or more."""
    setup = SETUPS[key]
    res = simulate(setup.controller, setup.q_initial, setup.dq_initial, setup.t_final, n_points=0)
    assert np.abs(res.e_final).max() < e_bound
    assert np.abs(res.de_final).max() < de_bound
    assert np.isfinite(res.t_settle) and res.t_settle < setup.t_final
    assert np.linalg.norm(res.e_final) < res.settle_tol


def test_settling_time_is_the_last_crossing_of_the_tolerance():
    """t_settle is where ||e|| last falls to settle_tol, located on the dense output: on a grid of
    1 ms the error is above the tolerance just before it and below it from it on, and the dense
    output at t_settle has ||e|| = settle_tol to the bisection's resolution. The compiled steps do
    not depend on the output grid. Measured (Figs 2-4 set-up): t_settle = 14.3035 s; the last
    step point above 0.01 is at 14.2567 s, which is what t_settle was before the crossing was
    located."""
    setup = SETUPS["fig2-4"]
    res = simulate(setup.controller, setup.q_initial, setup.dq_initial, 30.0, n_points=30001)
    t_s = res.t_settle
    norms = np.linalg.norm(res.e, axis=1)
    last_above = res.t[np.flatnonzero(norms >= res.settle_tol)[-1]]
    assert last_above < t_s <= last_above + 1e-3
    assert 14.25 < t_s < 14.35
    at = simulate(setup.controller, setup.q_initial, setup.dq_initial, 30.0, t_eval=[t_s])
    assert np.linalg.norm(at.e[0]) == pytest.approx(res.settle_tol, rel=1e-9)
    never = simulate(setup.controller, setup.q_initial, setup.dq_initial, 1.0, n_points=0)
    assert never.t_settle == math.inf
    q0, dq0, _ = HarmonicReference.paper().evaluate(0.0)
    on_track = simulate(setup.controller, q0, dq0, 1.0, n_points=0)
    assert on_track.t_settle == 0.0 and np.abs(on_track.e_final).max() < 1e-9
    assert res.t_settle_modulo is None and res.settle_period is None


def _cylindrical_starts(turns):
    """Starts 0.5 m, 1 m/s off the ellipse with angle errors 0.4 + 2 pi k, k in ``turns``."""
    q0, dq0, _ = HarmonicReference.paper().evaluate(0.0)
    q = np.array([q0 + (0.5, 0.0, 0.4 + 2 * math.pi * k) for k in turns])
    return q, dq0 + (1.0, 2.0, 0.0)


@pytest.mark.parametrize("reference", ["harmonic", "callable"])
def test_settling_modulo_a_period_is_settling_of_the_shifted_run(reference):
    """With settle_period = 2 pi the cylindrical controller's runs from angle errors 0.4 + 2 pi k
    settle modulo 2 pi when the run from 0.4 settles onto 0 (they end k turns off, so their plain
    t_settle is inf): the time agrees with the unshifted run's to the tolerance, on the compiled
    path and on scipy's (a CallableReference)."""
    ellipse = HarmonicReference.paper()
    ref = ellipse if reference == "harmonic" else CallableReference(ellipse.evaluate)
    q, dq = _cylindrical_starts([0, 1, -2])
    ctrl = CylindricalController((32.0, 32.0, 1.5), third="sin")
    batch = simulate(ctrl, q, dq, 60.0, reference=ref, rtol=1e-10, atol=1e-10, settle_period=2 * math.pi)
    assert batch.settle_period == 2 * math.pi
    assert batch.t_settle[0] == pytest.approx(30.0, abs=0.1) and np.isinf(batch.t_settle[1:]).all()
    np.testing.assert_allclose(batch.t_settle_modulo, batch.t_settle[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(batch.e_final[:, 2], 2 * math.pi * np.array([0, 1, -2]), atol=1e-6)
    assert "t_settle_modulo" in batch.to_frame().columns
    one = simulate(ctrl, q[1], dq, 60.0, reference=ref, rtol=1e-10, atol=1e-10, n_points=0,
                   settle_period=2 * math.pi)
    assert one.t_settle_modulo == pytest.approx(batch.t_settle[0], abs=1e-6)
    # a period of 4 pi does not see the run one turn off as settled
    half = simulate(ctrl, q[1], dq, 60.0, reference=ref, n_points=0, settle_period=4 * math.pi)
    assert half.t_settle_modulo == math.inf


# ----------------------------------------------------------------------------- (f) failures
def test_blowup_raises_with_what_and_when():
    """A state beyond ``blowup`` raises SimulationError naming the bound and the time."""
    setup = SETUPS["fig2-4"]
    with pytest.raises(SimulationError, match=r"exceeded the blow-up bound `blowup` in magnitude at t = [0-9.e+-]+ s"):
        simulate(setup.controller, setup.q_initial, setup.dq_initial, 5.0, blowup=10.0)


def test_step_limit_raises_with_what_and_when():
    """Huge gains make the loop stiff; with a short ``max_steps`` the step limit is reached."""
    huge = UnboundedController((1e9, 1e9, 1e9), (1e9, 1e9, 1e9))
    setup = SETUPS["fig2-4"]
    with pytest.raises(SimulationError, match=r"the step limit `max_steps` was reached at t = [0-9.e+-]+ s"):
        simulate(huge, setup.q_initial, setup.dq_initial, 5.0, max_steps=1000)


@pytest.mark.parametrize("blowup, when", [(10.0, r"0"), (68.5, r"0\.0[0-9]+")])
def test_scipy_path_blowup_raises(reference, blowup, when):
    """The scipy path also stops at the bound: at once when the initial state is already beyond it,
    later when the state grows past it (|q2| starts at 68 and peaks at 68.73 near t = 0.1 s)."""
    setup = SETUPS["fig2-4"]
    with pytest.raises(SimulationError, match=rf"blow-up bound `blowup` in magnitude at t = {when} s"):
        simulate(setup.controller, setup.q_initial, setup.dq_initial, 1.0, blowup=blowup,
                 reference=CallableReference(reference.evaluate))
    # the compiled path checks after each step, so it reports the end of the first step past the bound
    with pytest.raises(SimulationError, match=r"blow-up bound `blowup` in magnitude at t = [0-9.e+-]+ s"):
        simulate(setup.controller, setup.q_initial, setup.dq_initial, 1.0, blowup=blowup)


def test_batch_records_failures():
    """on_failure='record': the failed run has its status, NaN indices and states past the
    failure, and a message; the other runs are untouched. 'raise' names the run."""
    setup = SETUPS["fig2-4"]
    huge = UnboundedController((1e9, 1e9, 1e9), (1e9, 1e9, 1e9))
    controllers = [setup.controller, huge, setup.controller]
    q0 = np.tile(setup.q_initial, (3, 1))
    batch = simulate(controllers, q0, setup.dq_initial, 2.0, max_steps=2000, on_failure="record", n_points=5)
    np.testing.assert_array_equal(batch.ok, [True, False, True])
    assert batch.status[1] == 4 and batch.t_end[1] < 2.0 and batch.t_end[0] == 2.0
    assert batch.messages[0] == "ok" and batch.messages[2] == "ok"
    assert batch.messages[1].startswith("the step limit `max_steps` was reached at t = ")
    for name in INDICES + ("q_final", "e_final"):
        assert np.all(np.isnan(getattr(batch, name)[1]))
        assert np.all(np.isfinite(getattr(batch, name)[[0, 2]]))
    assert np.all(np.isnan(batch.y[1, 1:])) and np.all(np.isfinite(batch.y[[0, 2]]))
    assert batch.isi[0] == batch.isi[2]
    assert not batch.settled[1]
    with pytest.raises(SimulationError, match=r"run 1 of 3 .*1 runs failed.*`max_steps` was reached at t ="):
        simulate(controllers, q0, setup.dq_initial, 2.0, max_steps=2000)


def test_scipy_batch_records_failures_and_the_other_runs_go_on(reference):
    """The scipy path (a CallableReference) keeps the step limit per run and isolates failures:
    a run that needs too many steps, and one that blows up, fail alone; the others equal single
    runs."""
    wrapped = CallableReference(reference.evaluate)
    setup = SETUPS["fig2-4"]
    huge = UnboundedController((1e9, 1e9, 1e9), (1e9, 1e9, 1e9))
    controllers = [setup.controller, huge, setup.controller, setup.controller]
    q0 = np.array([setup.q_initial, setup.q_initial, (9990.0, 0.0, 0.0), (30.0, 0.0, 1.0)])
    dq0 = np.array([setup.dq_initial, setup.dq_initial, (2000.0, 0.0, 0.0), setup.dq_initial])
    batch = simulate(controllers, q0, dq0, 2.0, reference=wrapped, max_steps=400,
                     blowup=1.01e4, on_failure="record", n_points=5)
    assert batch.backend == "scipy DOP853"
    np.testing.assert_array_equal(batch.status, [0, 4, 3, 0])
    assert batch.messages[1].startswith("the step limit `max_steps` was reached at t = ")
    assert batch.nsteps[1] == 400 and 0.0 < batch.t_end[1] < 2.0
    # the third run starts 10 km off the ellipse, moving away at 2 km/s: x peaks at 10143.7 near
    # t = 0.16 s (compiled path, 1 ms output), so it crosses 1.01e4 before that
    assert batch.messages[2].startswith("the state exceeded the blow-up bound") and 0.0 < batch.t_end[2] < 0.161
    crossing = simulate(setup.controller, q0[2], dq0[2], batch.t_end[2], reference=wrapped, n_points=0)
    assert np.abs(np.hstack([crossing.q_final, crossing.dq_final])).max() == pytest.approx(1.01e4, rel=1e-7)
    assert np.all(np.isnan(batch.y[1, 1:])) and np.all(np.isnan(batch.isi[[1, 2]]))
    for k in (0, 3):
        single = simulate(setup.controller, q0[k], dq0[k], 2.0, reference=wrapped, n_points=5)
        assert batch.isi[k] == pytest.approx(single.isi, rel=1e-8)
        np.testing.assert_allclose(batch.y[k, :, :6], np.hstack([single.q, single.dq]), rtol=1e-7, atol=1e-9)
        assert batch.nsteps[k] < 400
    with pytest.raises(SimulationError, match=r"`max_steps` was reached at t = "):
        simulate(huge, setup.q_initial, setup.dq_initial, 2.0, reference=wrapped, max_steps=400)


@pytest.mark.parametrize("path", ["compiled", "scipy"])
def test_overflowing_run_fails_alone_with_a_status(reference, path):
    """A run 1e160 m off the ellipse: its squared errors overflow at the first evaluation. Both
    paths record a failure for it (the compiled one used to raise ZeroDivisionError from inside
    its parallel loop, as a SystemError) and the other runs equal single runs."""
    setup = SETUPS["fig2-4"]
    extra = {} if path == "compiled" else dict(reference=CallableReference(reference.evaluate))
    q0 = np.array([setup.q_initial, (1e160, 0.0, 0.0), (30.0, 0.0, 1.0)])
    batch = simulate(setup.controller, q0, setup.dq_initial, 1.0, blowup=1e300, on_failure="record", **extra)
    np.testing.assert_array_equal(batch.ok, [True, False, True])
    assert batch.messages[1].startswith("the step size fell below 10 ulp of t")
    for k in (0, 2):
        single = simulate(setup.controller, q0[k], setup.dq_initial, 1.0, n_points=0, **extra)
        assert batch.isi[k] == pytest.approx(single.isi, rel=1e-8)
    with pytest.raises(SimulationError, match="the step size fell below 10 ulp of t"):
        simulate(setup.controller, q0[1], setup.dq_initial, 1.0, blowup=1e300, **extra)


def test_single_run_always_raises():
    """A single run raises even with on_failure='record'."""
    setup = SETUPS["fig2-4"]
    with pytest.raises(SimulationError):
        simulate(setup.controller, setup.q_initial, setup.dq_initial, 1.0, blowup=10.0, on_failure="record")


# ----------------------------------------------------------------------------- (g) bad inputs
CTRL = BoundedController((32.0, 32.0, 1.5))
Q0, DQ0 = (101.0, -98.0, -2.21), (25.0, -15.0, 20.0)
BAD_INPUTS = [
    (dict(t_final=0.0), ValueError, r"`t_final` must be positive"),
    (dict(t_final=-1.0), ValueError, r"`t_final` must be positive"),
    (dict(t_final=math.nan), ValueError, r"`t_final` must be finite"),
    (dict(t_final=None), TypeError, r"`t_final` must be a real number"),
    (dict(q_initial=(1.0, math.nan, 0.0)), ValueError, r"`q_initial` must be finite"),
    (dict(dq_initial=(1.0, 0.0, math.inf)), ValueError, r"`dq_initial` must be finite"),
    (dict(q_initial=(1.0, 2.0)), ValueError, r"`q_initial` must have shape \(3,\) or \(N, 3\)"),
    (dict(dq_initial=np.zeros((2, 2))), ValueError, r"`dq_initial` must have shape"),
    (dict(q_initial=np.zeros((0, 3))), ValueError, r"`q_initial` must have shape"),
    (dict(q_initial=np.zeros((2, 3, 3))), ValueError, r"`q_initial` must have shape"),
    (dict(q_initial=np.zeros((2, 3)), dq_initial=np.zeros((3, 3))), ValueError, r"`q_initial` and `dq_initial` have incompatible batch shapes"),
    (dict(t_eval=[0.0, 5.0, 11.0]), ValueError, r"Values in `t_eval` are not within \[0, `t_final`\]"),
    (dict(t_eval=[-1.0, 5.0]), ValueError, r"Values in `t_eval` are not within"),
    (dict(t_eval=[0.0, 5.0, 2.0]), ValueError, r"Values in `t_eval` must be sorted"),
    (dict(t_eval=[[0.0, 1.0]]), ValueError, r"`t_eval` must be one-dimensional"),
    (dict(t_eval=[0.0, math.nan]), ValueError, r"`t_eval` must be finite"),
    (dict(t_eval=[0.0, 1.0], n_points=5), ValueError, r"either `t_eval` or `n_points`"),
    (dict(n_points=-1), ValueError, r"`n_points` must be a non-negative integer"),
    (dict(n_points=2.5), ValueError, r"`n_points`"),
    (dict(n_points=True), ValueError, r"`n_points`"),
    (dict(rtol=1e-15), ValueError, r"`rtol` must be at least 100 \* machine epsilon"),
    (dict(rtol=0.0), ValueError, r"`rtol` must be positive"),
    (dict(atol=-1e-10), ValueError, r"`atol` must be positive"),
    (dict(atol=math.nan), ValueError, r"`atol` must be finite"),
    (dict(max_step=0.0), ValueError, r"`max_step` must be positive"),
    (dict(max_step=math.nan), ValueError, r"`max_step` must be finite"),
    (dict(max_step=-math.inf), ValueError, r"`max_step` must be finite"),
    (dict(settle_tol=0.0), ValueError, r"`settle_tol` must be positive"),
    (dict(settle_period=0.0), ValueError, r"`settle_period` must be positive"),
    (dict(settle_period=math.nan), ValueError, r"`settle_period` must be finite"),
    (dict(blowup=-1.0), ValueError, r"`blowup` must be positive"),
    (dict(max_steps=0), ValueError, r"`max_steps` must be a positive integer"),
    (dict(max_steps=10.5), ValueError, r"`max_steps`"),
    (dict(max_steps=True), ValueError, r"`max_steps`"),
    (dict(on_failure="ignore"), ValueError, r"`on_failure` must be 'raise' or 'record'"),
    (dict(params="paper"), TypeError, r"`params` must be a RobotParameters or a sequence"),
    (dict(params=[RobotParameters.paper()]), ValueError, r"a sequence of `params` needs q_initial of shape \(N, 3\)"),
    (dict(controller=[CTRL]), ValueError, r"a sequence of controllers needs q_initial of shape \(N, 3\)"),
    (dict(controller="bounded"), TypeError, r"`controller` must be a BuiltinController or a sequence"),
    (dict(reference=lambda t: t), TypeError, r"`reference` must be a HarmonicReference, a SampledReference or a CallableReference"),
]


@pytest.mark.parametrize("change, error, match", BAD_INPUTS,
                         ids=[f"{next(iter(c))}-{i}" for i, (c, _, _) in enumerate(BAD_INPUTS)])
def test_bad_inputs_name_the_argument(change, error, match):
    """Each bad argument raises ValueError/TypeError whose message names it in backticks."""
    kwargs = dict(controller=CTRL, q_initial=Q0, dq_initial=DQ0, t_final=10.0)
    kwargs.update(change)
    with pytest.raises(error, match=match):
        simulate(kwargs.pop("controller"), kwargs.pop("q_initial"), kwargs.pop("dq_initial"), kwargs.pop("t_final"), **kwargs)


@pytest.mark.parametrize("change, match", [
    (dict(params=[RobotParameters.paper()] * 2), r"`params` has 2 entries but there are 3 initial conditions"),
    (dict(controller=[CTRL] * 4), r"`controller` has 4 entries but there are 3 initial conditions"),
    (dict(controller=[CTRL, PDPlusController((1, 1, 1)), CTRL]), r"all entries of `controller` must be of one controller type"),
])
def test_mismatched_sequences_raise(change, match):
    """Per-run sequences must have one entry per initial condition, and controllers one type."""
    kwargs = dict(controller=CTRL, params=None)
    kwargs.update(change)
    with pytest.raises(ValueError, match=match):
        simulate(kwargs["controller"], np.tile(Q0, (3, 1)), DQ0, 1.0, params=kwargs["params"])
    with pytest.raises(TypeError, match=r"every entry of `params` must be a RobotParameters"):
        simulate(CTRL, np.tile(Q0, (3, 1)), DQ0, 1.0, params=[RobotParameters.paper(), None, None])


# ----------------------------------------------------------------------------- (h) records
def test_result_records_what_it_ran_with(params, reference):
    """The result records params, controller, reference, solver statistics and t_settle."""
    damped = params.with_damping(30.0)
    res = simulate(CTRL, Q0, DQ0, 5.0, params=damped, n_points=51)
    assert isinstance(res, SimulationResult)
    assert res.params is damped and res.controller is CTRL and res.reference == reference
    assert res.stats.backend == "compiled DOP853" and res.stats.nfev > 0 and res.stats.nsteps > 0
    assert res.stats.nrejected >= 0 and (res.stats.rtol, res.stats.atol) == (DEFAULT_RTOL, DEFAULT_ATOL)
    assert "successfully" in res.stats.message
    assert res.t_final == 5.0 and res.t.shape == (51,) and res.t[-1] == 5.0
    assert res.q.shape == res.dq.shape == res.e.shape == res.de.shape == res.U.shape == (51, 3)
    assert res.running.shape == (51, 5)
    assert isinstance(res.t_settle, float) and res.settle_tol == 0.01
    np.testing.assert_array_equal(res.q[-1], res.q_final)
    np.testing.assert_array_equal(res.q[0], Q0)
    summary = res.summary()
    assert summary["controller"]["controller"] == "bounded" and summary["h"] == pytest.approx(30.0)
    assert summary["isi"] == res.isi and summary["solver"]["nfev"] == res.stats.nfev
    default = simulate(CTRL, Q0, DQ0, 1.0)
    assert default.t.shape == (2001,) and default.params == RobotParameters.paper()


def test_batch_records_what_it_ran_with():
    """A batch records the tolerances, backend, per-run statistics and what it ran with."""
    batch = simulate(CTRL, np.tile(Q0, (2, 1)), DQ0, 1.0, rtol=1e-9, atol=1e-9)
    assert batch.rtol == 1e-9 and batch.atol == 1e-9 and batch.controller is CTRL
    assert batch.params == RobotParameters.paper() and batch.reference == HarmonicReference.paper()
    assert np.all(batch.nfev > 0) and np.all(batch.nsteps > 0) and batch.t.shape == (0,)
    assert batch.t_final == 1.0 and batch.t_settle.shape == (2,)


def test_compiled_cache_follows_every_compiled_source(tmp_path):
    """numba's cache checks only the file that defines a function; the package keeps its compiled code
    in a folder named by a hash of every compiled source, so an edit of any of them (here
    ``_kernels.py``, which the integrators only call into) compiles afresh, and removes the folders
    of older sources but the two newest. Run on a copy of the package, in fresh processes."""
    import shutil
    import subprocess
    import sys

    import omnitrack

    package = tmp_path / "omnitrack"
    shutil.copytree(pathlib.Path(omnitrack.__file__).parent, package,
                    ignore=shutil.ignore_patterns("__pycache__", "book"))
    for k, age in enumerate((3000, 2000, 1000)):  # three folders of older sources, the oldest first
        older = package / "__pycache__" / f"omnitrack-{k:016x}"
        older.mkdir(parents=True)
        os.utime(older, (time.time() - age, time.time() - age))
    probe = ("import pathlib, numpy as np\n"
             "from omnitrack import _compiled\n"
             "@_compiled.jit\n"
             "def twice(x):\n    return 2.0 * x\n"
             "assert twice(np.float64(1.5)) == 3.0\n"
             "print(_compiled._FOLDER, len(list(pathlib.Path(_compiled._FOLDER).rglob('*.nbi'))))\n")
    (tmp_path / "probe.py").write_text(probe)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}

    def folder():
        out = subprocess.run([sys.executable, "probe.py"], cwd=tmp_path, env=env, capture_output=True,
                             text=True, check=True).stdout.split()
        return pathlib.Path(out[0]), int(out[1])

    first, cached = folder()
    assert first.parent == package / "__pycache__" and cached == 1
    kept = sorted(f.name for f in first.parent.glob("omnitrack-*"))
    assert kept == sorted([f"omnitrack-{1:016x}", f"omnitrack-{2:016x}", first.name])  # the oldest removed
    assert folder() == (first, 1)  # unchanged sources: the same folder, its cache kept
    kernels = package / "_kernels.py"
    kernels.write_text(kernels.read_text() + "\n# an edit\n")
    second, cached = folder()
    assert second != first and second.parent == first.parent and cached == 1 and first.exists()
    assert sorted(f.name for f in first.parent.glob("omnitrack-*")) == sorted([f"omnitrack-{2:016x}", first.name,
                                                                              second.name])


def test_a_subclass_that_changes_the_law_is_refused_not_replaced():
    """A BoundedController subclass with a tanh law would be integrated as the arctan law of its
    kind; simulate refuses it with a TypeError that names what it overrides."""
    class TanhController(BoundedController):
        def parts(self, t, q, dq, params, reference):
            return super().parts(t, np.tanh(q), dq, params, reference)

    class OwnKind(BoundedController):
        kind = 99

    class Documented(BoundedController):
        def describe(self):  # adds to the record, does not change the law
            return dict(super().describe(), note="documented")

    with pytest.raises(TypeError, match=r"`controller` TanhController overrides parts of BoundedController"):
        simulate(TanhController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 1.0)
    with pytest.raises(TypeError, match=r"`controller` OwnKind changes the kind of BoundedController"):
        simulate(OwnKind((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 1.0)
    plain = simulate(BoundedController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 1.0, n_points=2)
    kept = simulate(Documented((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 1.0, n_points=2)
    assert kept.isi == plain.isi


def test_to_frame_of_a_run_and_of_a_batch():
    """Tables for pandas users: a run's time series and a batch's one row per run (pandas is an
    optional dependency of the core, needed by to_frame only)."""
    pytest.importorskip("pandas")
    ctrl = BoundedController((32.0, 32.0, 1.5))
    res = simulate(ctrl, (101.0, -98.0, -2.21), (25.0, -15.0, 20.0), 2.0, n_points=5, input_limit=50.0)
    frame = res.to_frame()
    assert frame.shape == (5, 19)
    np.testing.assert_array_equal(frame["t"], res.t)
    np.testing.assert_array_equal(frame[["e1", "e2", "e3"]], res.e)
    np.testing.assert_array_equal(frame[["U1_applied", "U2_applied", "U3_applied"]], res.U_applied)
    starts = np.array([[101.0, -98.0, -2.21], [1e6, 0.0, 0.0]])
    batch = simulate(ctrl, starts, (25.0, -15.0, 20.0), 2.0, blowup=1e5, on_failure="record")
    table = batch.to_frame()
    assert list(table["status"]) == [0, 3] and table["message"][0] == "ok"
    assert table["message"][1].startswith("the state exceeded the blow-up bound")
    np.testing.assert_array_equal(table[["q1_initial", "q2_initial", "q3_initial"]], starts)
    assert table["isi"][0] == batch.isi[0] and np.isnan(table["isi"][1])


def test_a_run_that_starts_past_the_blowup_bound_fails_at_once_on_both_paths(reference):
    """Such a run is a blow-up at t = 0 (it used to reach the compiled integrator and fail there on
    its first step); the other runs of the batch go on."""
    ctrl = BoundedController((32.0, 32.0, 1.5))
    starts = np.array([[101.0, -98.0, -2.21], [1e300, 0.0, 0.0]])
    for ref in (reference, CallableReference(reference.evaluate)):
        batch = simulate(ctrl, starts, (25.0, -15.0, 20.0), 1.0, reference=ref, on_failure="record")
        assert batch.status.tolist() == [0, 3] and batch.t_end[1] == 0.0 and batch.nsteps[1] == 0
    with pytest.raises(SimulationError, match="blow-up bound `blowup` in magnitude at t = 0 s"):
        simulate(ctrl, (1e300, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0)



def test_a_controller_that_believes_another_wheel_distance_drives_the_plant_through_the_plants_wheels():
    """With ``controller_params`` of another wheel distance a, the controller computes its inputs
    U = P^-1 v with its own a and the plant receives P U with the plant's: as the same law written
    as a user's law, which the plant always receives through its own wheels."""
    ellipse = HarmonicReference.paper()
    believed = RobotParameters.paper().replace(a=0.3)

    def law(t, q, dq, ref):
        return CTRL(t, q, dq, believed, ellipse)

    want = simulate(law, Q0, DQ0, 3.0, n_points=2)
    for reference in (ellipse, CallableReference(ellipse.evaluate)):
        got = simulate(CTRL, Q0, DQ0, 3.0, controller_params=believed, reference=reference, n_points=2)
        np.testing.assert_allclose(got.q_final, want.q_final, rtol=1e-7, atol=1e-7)
        assert got.isi == pytest.approx(want.isi, rel=1e-7)
    saturated = simulate(CTRL, Q0, DQ0, 3.0, controller_params=believed, input_limit=200.0, n_points=2)
    assert saturated.isi < want.isi


def test_a_callable_reference_batch_of_robots_with_several_wheel_distances_runs_as_its_runs_alone():
    """scipy's vectorized path groups the runs by their wheel distances (a branch of the kernel):
    a batch of robots with two values of a gives each run what it gives alone."""
    ellipse = HarmonicReference.paper()
    reference = CallableReference(ellipse.evaluate)
    robots = [RobotParameters.paper().replace(a=a) for a in (0.2, 0.25, 0.2)]
    believed = [RobotParameters.paper().replace(a=a) for a in (0.2, 0.2, 0.3)]
    batch = simulate(CTRL, np.tile(Q0, (3, 1)), DQ0, 2.0, params=robots, controller_params=believed,
                     reference=reference, rtol=1e-9, atol=1e-9)
    for k in range(3):
        alone = simulate(CTRL, Q0, DQ0, 2.0, params=robots[k], controller_params=believed[k], reference=reference,
                         rtol=1e-9, atol=1e-9, n_points=2)
        np.testing.assert_allclose(batch.q_final[k], alone.q_final, rtol=1e-6, atol=1e-6)

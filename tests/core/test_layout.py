"""The layout of the kernels' vectors (``omnitrack/_layout.py``): the Python side fills each slot with
what its name says, and the compiled kernels read it as that.

Each test builds a vector the way the package does (``kernel_vector``, ``gains_vector``, the
simulation's problem), checks a named slot against the quantity of that name, and checks that a
compiled kernel or integrator given the vector behaves as that quantity requires.
"""
from __future__ import annotations


import numba
import numpy as np
import pytest

import omnitrack
from omnitrack import _compiled, _compiled_law, _kernels, _layout as L, model
from omnitrack.simulation import _problem, simulate

ROBOT = omnitrack.RobotParameters.paper().replace(d=0.07, alpha=0.4, m0=21.0, h=0.3)
ARGS = dict(params=None, reference=None, rtol=1e-10, atol=1e-10, t_eval=None, n_points=None, max_step=np.inf,
            settle_tol=0.01, settle_period=None, max_steps=None, blowup=1e12, on_failure="raise",
            controller_params=None, input_limit=None, progress=False, memory_share=0.5)


def problem(controller, q, dq, t_final, **given):
    return _problem(controller=controller, q_initial=q, dq_initial=dq, t_final=t_final, **{**ARGS, **given})


@numba.njit(error_model="numpy")
def compiled_solve(q3, f1, f2, f3, par):
    return _kernels.solve_mass_matrix(q3, f1, f2, f3, par)


def test_parameter_slots_hold_the_named_parameters_and_the_kernels_read_them_so():
    vec = ROBOT.kernel_vector()
    assert vec.shape == (L.N_PARAMETERS,) and len(L.PARAMETER_FIELDS) == L.N_PARAMETERS
    for name in L.PARAMETER_FIELDS:
        assert vec[getattr(L, "P_" + name.upper())] == getattr(ROBOT, name), name
    # the compiled mass-matrix solve on that vector is numpy's solve of (2.6)'s A(q3)
    q3, f = 0.8, np.array([3.0, -2.0, 0.5])
    want = np.linalg.solve(model.mass_matrix(q3, ROBOT), f)
    np.testing.assert_allclose(compiled_solve(q3, *f, vec), want, rtol=1e-13)


def test_loop_slots_hold_the_plant_the_model_and_the_bound():
    believed = ROBOT.replace(d=0.0)
    p = problem(omnitrack.BoundedController((32, 32, 1.5)), (1.0, 2.0, 0.3), (0.0, 0.0, 0.0), 1.0,
                params=ROBOT, controller_params=believed, input_limit=250.0)
    loop = p.loop
    assert loop.shape == (1, L.N_LOOP)
    np.testing.assert_array_equal(loop[0, L.LOOP_PLANT:L.LOOP_MODEL], ROBOT.kernel_vector())
    np.testing.assert_array_equal(loop[0, L.LOOP_MODEL:L.LOOP_BOUND], believed.kernel_vector())
    assert loop[0, L.LOOP_BOUND] == 250.0
    # and the compiled integrator applies that bound: the applied inputs never pass it
    res = simulate(omnitrack.BoundedController((320, 320, 15)), (101, -98, -2.21), (25, -15, 20), 5.0,
                   params=ROBOT, input_limit=250.0)
    assert np.abs(res.U).max() > 250.0 and np.abs(res.U_applied).max() == 250.0
    applied = np.sum(res.U_applied ** 2, axis=1)
    isi = np.sum(0.5 * (applied[1:] + applied[:-1]) * np.diff(res.t))
    assert res.isi == pytest.approx(isi, rel=1e-3)  # the integral of the applied, not the commanded, inputs


@pytest.mark.parametrize("controller", [omnitrack.UnboundedController((1, 2, 3), (4, 5, 6)),
                                        omnitrack.CylindricalController((1, 2, 3), third="sin_half"),
                                        omnitrack.ComputedTorqueController((1, 2, 3), (4, 5, 6))],
                         ids=["unbounded", "cylindrical", "computed_torque"])
def test_gain_slots_hold_gamma_mu_and_the_reading(controller):
    g = controller.gains_vector()
    assert g.shape == (L.N_GAINS,)
    position = getattr(controller, "gamma", getattr(controller, "kp", None))
    velocity = getattr(controller, "mu", getattr(controller, "kd", (0.0, 0.0, 0.0)))
    np.testing.assert_array_equal(g[L.G_GAMMA:L.G_GAMMA + 3], position)
    np.testing.assert_array_equal(g[L.G_MU:L.G_MU + 3], velocity)
    if isinstance(controller, omnitrack.CylindricalController):
        assert g[L.G_VARIANT] == _kernels.CYL_SIN_HALF
    # the kernels read gamma and mu from those slots: the velocity terms are -mu e' (unbounded)
    e, de = np.array([0.1, -0.2, 0.3]), np.array([1.0, 2.0, -3.0])
    terms = _kernels.stabilizing_terms(controller.kind, *e, *de, g)
    if isinstance(controller, omnitrack.UnboundedController):
        np.testing.assert_array_equal(terms[:3], -np.array(velocity) * de)
        np.testing.assert_array_equal(terms[3:], -np.array(position) * e)
    if isinstance(controller, omnitrack.CylindricalController):
        assert terms[5] == -3.0 * np.sin(0.5 * e[2])


def test_harmonic_reference_slots_hold_offsets_rates_and_the_grouped_harmonics():
    ref = omnitrack.HarmonicReference(offset=(1.0, -2.0, 0.3), rate=(0.5, 0.0, 1.5),
                                      amplitude=[(20.0, 0.5), (30.0, 0.0), (0.7, 0.2)],
                                      frequency=[(1.0, 5.0), (1.0, 2.0), (3.0, 2.0)],
                                      phase=[(0.0, 0.4), (-np.pi / 2, 1.0), (2.0, -0.3)])
    v = ref.kernel_vector()
    assert v[L.R_KIND] == L.HARMONIC
    np.testing.assert_array_equal(v[L.RH_OFFSET:L.RH_OFFSET + 3], ref.offset)
    np.testing.assert_array_equal(v[L.RH_RATE:L.RH_RATE + 3], ref.rate)
    # walk the groups by the layout and rebuild q0(t) from them
    t = 0.77
    q = np.array(ref.offset) + np.array(ref.rate) * t
    j = L.RH_FIRST_GROUP
    for _ in range(int(v[L.RH_GROUPS])):
        w, count = v[j + L.GROUP_FREQUENCY], int(v[j + L.GROUP_COUNT])
        j += L.GROUP_HEAD
        for _ in range(count):
            phase = np.arctan2(v[j + L.H_SIN_PHASE], v[j + L.H_COS_PHASE])
            q[int(v[j + L.H_AXIS])] += v[j + L.H_AMPLITUDE] * np.cos(w * t + phase)
            j += L.HARMONIC_SIZE
    assert j == v.size and int(v[L.RH_GROUPS]) == 4  # frequencies 1, 5, 2, 3: the zero amplitude left out
    np.testing.assert_allclose(ref.evaluate(t)[0], q, rtol=1e-14)


def test_sampled_reference_slots_hold_the_grid_and_one_quintic_per_interval_and_axis():
    t = np.linspace(2.0, 5.0, 31)
    q = np.column_stack([np.sin(t), t ** 2, np.cos(3 * t)])
    ref = omnitrack.SampledReference.from_samples(t, q)
    v = ref.kernel_vector()
    assert v[L.R_KIND] == L.SAMPLED and v[L.RS_INTERVALS] == 30 and v[L.RS_T0] == 2.0
    assert v[L.RS_STEP] == pytest.approx(0.1, rel=1e-12)
    assert v.size == L.RS_COEFFICIENTS + 30 * L.INTERVAL_SIZE
    for k in (0, 7, 29):  # each quintic's constant term is the sample at its interval's start
        for i in range(3):
            assert v[L.RS_COEFFICIENTS + k * L.INTERVAL_SIZE + i * L.QUINTIC_SIZE] == pytest.approx(q[k, i], abs=1e-12)


def run_compiled(p, settings=None):
    """``p``'s single run through the compiled entry point, with the Python side's vectors."""
    y = p.initial_states()[0]
    stats = np.zeros(L.N_STATS)
    t_eval = np.ascontiguousarray(p.t_eval)
    y_eval = np.zeros((t_eval.size, L.N_AUG))
    _compiled.integrate_one((p.loop[0], np.array(p.reference.kernel_vector()), p.kind, p.gains[0], np.zeros(0)),
                            y, t_eval, y_eval, p.settings() if settings is None else settings, stats)
    return y, stats


def test_settings_and_statistics_slots_as_the_integrator_reads_and_writes_them():
    ctrl = omnitrack.BoundedController((32, 32, 1.5))
    p = problem(ctrl, (101, -98, -2.21), (25, -15, 20), 120.0, settle_period=2 * np.pi, n_points=2)
    s = p.settings()
    assert s.shape == (L.N_SETTINGS,)
    for slot, value in ((L.S_T0, 0.0), (L.S_T_FINAL, 120.0), (L.S_RTOL, 1e-10), (L.S_ATOL, 1e-10),
                        (L.S_MAX_STEP, np.inf), (L.S_SETTLE_TOL, 0.01), (L.S_SETTLE_PERIOD, 2 * np.pi),
                        (L.S_MAX_STEPS, p.max_steps), (L.S_BLOWUP, 1e12)):
        assert s[slot] == value, slot
    y, stats = run_compiled(p)
    res = simulate(ctrl, (101, -98, -2.21), (25, -15, 20), 120.0, settle_period=2 * np.pi, n_points=2)
    assert stats[L.ST_STATUS] == L.OK and stats[L.ST_T_END] == 120.0
    assert (stats[L.ST_NFEV], stats[L.ST_NSTEPS], stats[L.ST_NREJECTED]) == (res.stats.nfev, res.stats.nsteps,
                                                                               res.stats.nrejected)
    assert 0 < stats[L.ST_T_SETTLE_MODULO] == res.t_settle_modulo < 120.0 and stats[L.ST_T_SETTLE] == res.t_settle
    # the running integrals sit where their names say
    assert y[L.Y_ISI] == res.isi and y[L.Y_FEEDFORWARD] == res.isi_feedforward
    assert y[L.Y_STABILIZING] == res.isi_stabilizing
    assert np.sqrt(y[L.Y_E2] / 120.0) == res.rmse_e and np.sqrt(y[L.Y_DE2] / 120.0) == res.rmse_de
    np.testing.assert_array_equal(y[L.Y_Q:L.Y_Q + 3], res.q_final)
    np.testing.assert_array_equal(y[L.Y_DQ:L.Y_DQ + 3], res.dq_final)
    # the step limit and the blow-up bound are read from their slots
    limited = s.copy()
    limited[L.S_MAX_STEPS] = 7
    assert run_compiled(p, limited)[1][L.ST_STATUS] == L.MAX_STEPS
    assert run_compiled(p, limited)[1][L.ST_NSTEPS] == 7
    bounded = s.copy()
    bounded[L.S_BLOWUP] = 150.0  # the pose reaches |x| = 101 + ..., the rates are below
    assert run_compiled(p, bounded)[1][L.ST_STATUS] == L.BLOWUP


@numba.njit(error_model="numpy")
def nan_after_half_a_second(t, q, dq, ref):
    return (np.nan if t > 0.5 else 0.0, t, q[0])


def test_the_work_row_records_a_laws_first_non_finite_output_in_its_slots():
    p = problem(nan_after_half_a_second, (1.0, 2.0, 0.3), (0.5, 0.0, 0.0), 2.0, n_points=2)
    work = np.zeros(L.N_WORK)
    y = p.initial_states()[0]
    stats = np.zeros(L.N_STATS)
    system = (p.loop[0], np.array(p.reference.kernel_vector()), p.kind, p.gains[0], work)
    _compiled_law.entry(_compiled_law.integrate_one)(_compiled_law.law_function(p.law.law), system, y,
                                                     np.zeros(0), np.zeros((0, L.N_AUG)), p.settings(), stats)
    assert work[L.W_FAILED] == 1.0 and 0.5 < work[L.W_T] < 0.6
    assert np.isnan(work[L.W_AT_U]) and work[L.W_AT_U + 1] == work[L.W_T]  # the law returned (nan, t, q1)
    assert work[L.W_AT_U + 2] == work[L.W_AT_Q]
    assert np.all(np.isfinite(work[L.W_AT_Q:L.W_AT_Q + 3])) and np.all(np.isfinite(work[L.W_AT_DQ:L.W_AT_DQ + 3]))
    # the reference the law was last handed, in its slots
    q0, dq0, ddq0 = p.reference.evaluate(work[L.W_T])
    np.testing.assert_array_equal(work[L.W_REF:L.W_REF + 3], q0)
    np.testing.assert_array_equal(work[L.W_REF_DQ:L.W_REF_DQ + 3], dq0)
    np.testing.assert_array_equal(work[L.W_REF_DDQ:L.W_REF_DDQ + 3], ddq0)
    # and the simulator reads the record from the same slots
    with pytest.raises(omnitrack.SimulationError, match=r"returned U = \[nan, 0\.5"):
        simulate(nan_after_half_a_second, (1.0, 2.0, 0.3), (0.5, 0.0, 0.0), 2.0, n_points=2)


def test_every_failure_status_has_a_text_and_the_statuses_are_distinct():
    from omnitrack._results import STATUS_TEXT

    statuses = (L.OK, L.STEP_TOO_SMALL, L.NONFINITE, L.BLOWUP, L.MAX_STEPS, L.LAW_OUTPUT)
    assert len(set(statuses)) == len(statuses)
    assert set(STATUS_TEXT) == set(statuses) - {L.OK}


def test_the_slots_of_each_vector_are_distinct_and_inside_it():
    def slots(prefix, exclude=()):
        return sorted(v for k, v in vars(L).items() if k.startswith(prefix) and isinstance(v, int) and k not in exclude)

    assert slots("P_") == list(range(L.N_PARAMETERS))
    assert slots("S_") == list(range(L.N_SETTINGS))
    assert slots("ST_") == list(range(L.N_STATS))
    assert slots("SD_") == list(range(L.N_SAMPLED_STATS))
    assert slots("Y_") == [L.Y_Q, L.Y_DQ] + list(range(L.N_STATE, L.N_AUG))  # q and q' three each, five integrals
    assert L.STATE == slice(L.Y_Q, L.Y_DQ + 3) and L.Y_DQ == L.Y_Q + 3
    assert slots("G_") == [L.G_GAMMA, L.G_MU, L.G_VARIANT] == [0, 3, 6] and L.N_GAINS == 7
    assert slots("LOOP_") == [L.LOOP_PLANT, L.LOOP_MODEL, L.LOOP_BOUND] and L.LOOP_MODEL == L.N_PARAMETERS
    assert L.LOOP_BOUND == L.N_LOOP - 1 == 2 * L.N_PARAMETERS
    # the work row: q0, q0', q0'', q, q', U, the flag, t, and q, q', U at the failure, three each
    work = [(L.W_REF, 3), (L.W_REF_DQ, 3), (L.W_REF_DDQ, 3), (L.W_Q, 3), (L.W_DQ, 3), (L.W_U, 3), (L.W_FAILED, 1),
            (L.W_T, 1), (L.W_AT_Q, 3), (L.W_AT_DQ, 3), (L.W_AT_U, 3), (L.W_GAINS, 0)]
    assert [w for w, _ in work] == slots("W_")
    assert all(a + n == b for (a, n), (b, _) in zip(work[:-1], work[1:-1])) and L.W_AT_U + 3 == L.N_WORK
    assert work[-1] == (L.W_GAINS, 0) and L.W_GAINS == L.N_WORK  # then the law's gains, as many as it has
    assert slots("RH_") == [L.R_KIND + 1, L.RH_OFFSET, L.RH_RATE, L.RH_FIRST_GROUP] == [1, 2, 5, 8]
    assert slots("RS_") == [1, 2, 3, 4] and L.INTERVAL_SIZE == 3 * L.QUINTIC_SIZE == 18
    assert sorted(L.VELOCITY.values()) == [0, 1, 2]
    # a sampled run: its settings row, its records and the phases of a sample
    assert slots("SA_") == list(range(L.N_SAMPLING))
    assert slots("REC_") == list(range(L.N_RECORDS))
    assert slots("PHASE_") == [0, 1, 2]
    assert sorted(L.LEAD_RATE.values()) == [L.LEAD_MEASURED, L.LEAD_REFERENCE] == [0, 1] and L.LEAD_NONE == -1
    assert len({L.OK, L.AWAITING_INPUTS, L.UNFINISHED, L.LAW_OUTPUT}) == 4 and L.AWAITING_INPUTS < 0 and L.UNFINISHED < 0

"""Compiled closed-loop integrator: Dormand-Prince 8(5,3) on the augmented state.

This module imports numba and is imported only when a simulation first needs it, so that
``import omnitrack`` stays light. The method, its coefficients (those of
:class:`scipy.integrate.DOP853`, written out in ``_tableau.py``), the error norm and the
step-size control are scipy's, and the dense output is its 7th-order interpolant.

One integrator, :func:`integrate`, runs every closed loop: it takes the right-hand side ``rhs`` as
its first argument, ``rhs(t, y, loop, ref, kind, gains, work, law, out)``. Here that is
:func:`builtin_rhs`, a built-in controller on a harmonic or sampled reference; ``_compiled_law.py``
passes its own, under a compiled law of the user's (``law``, which the built-in right-hand side
ignores). The closed loop's vectors (``_layout.py`` lays out each) travel between the functions as
``system = (loop, ref, kind, gains, work)``, but reach the right-hand side one by one: a tuple
unpacked at every evaluation costs atomic reference counts on its arrays, which measured 15 %
slower on a single run. In the batch entry point every trajectory has its own adaptive step, so
each one meets ``rtol``/``atol`` on its own, exactly as if integrated alone.

Every function compiles with ``error_model="numpy"``: a division by zero gives inf or NaN, which
the step control turns into a failure status, instead of raising inside a parallel loop.
"""
from __future__ import annotations

import collections
import hashlib
import os
import pathlib
import shutil

import numba
import numpy as np
from numba.extending import register_jitable

from . import _kernels
from ._layout import (BLOWUP, LOOP_BOUND, LOOP_MODEL, LOOP_PLANT, MAX_STEPS, N_AUG, N_STATE, NONFINITE, OK, P_ALPHA,
                      LEAD_NONE, LEAD_REFERENCE, P_M0D, PHASE_INPUTS, PHASE_MEASURE, REC_ESTIMATE, REC_INPUTS, REC_MEASURED,
                      REC_PREDICTED, REC_PREDICTED_RATE, REC_STATE, S_ATOL, S_BLOWUP, S_MAX_STEP, S_MAX_STEPS, S_RTOL, S_SETTLE_PERIOD,
                      S_SETTLE_TOL, S_T0, S_T_FINAL, SA_BLOWUP, SA_DELAY_FRACTION, SA_DELAY_PERIODS, SA_LEAD,
                      SA_LEAD_SOURCE, SA_PERIOD, SA_VELOCITY_LEAD, SA_SAMPLES, SA_SMOOTHING, SA_STEPS_AFTER, SA_STEPS_BEFORE,
                      SA_STOP, SA_SUBSTEPS, SA_VELOCITY, SD_PHASE, SD_SAMPLES, SD_STATUS, SD_T_END, ST_NFEV, ST_NREJECTED,
                      ST_NSTEPS, ST_STATUS, ST_T_END, ST_T_SETTLE, ST_T_SETTLE_MODULO, STEP_TOO_SMALL,
                      VELOCITY_EXACT, VELOCITY_FILTERED, Y_DQ, Y_E2, Y_Q)
from ._stages import dense_coefficients, error_norm, extra_stage_state, solution, stage_state
from ._tableau import C, C_EXTRA, N_STAGES

# Rows of the stage derivatives K: the stages (0 to N_STAGES - 1), the derivative at the step's end
# (K_END), and the dense output's three extra stages (K_EXTRA on).
K_END = N_STAGES
K_EXTRA = N_STAGES + 1
N_K = N_STAGES + 4
N_DENSE = 7  # rows of the step's dense-output coefficients F (DOP853's 7th-order interpolant)
PLAIN, MODULO = 0, 1  # the settling flags: of the error, and of the error modulo the settling period
Scratch = collections.namedtuple("Scratch", "K y_new ytmp scale F")

# The sources of every compiled function of the package: numba's cache checks the file that defines
# a function, not the files it calls into or takes constants from.
_SOURCES = ("_kernels.py", "_stages.py", "_tableau.py", "_layout.py", "_compiled.py", "_compiled_law.py", "lawkit.py")


def _code_folder() -> str:
    """The folder of the package's compiled code, named by a hash of :data:`_SOURCES`, so that an edit
    of any of them compiles afresh. It lies in ``NUMBA_CACHE_DIR`` when that is set, else in the
    package's ``__pycache__`` when that is writable (where all but the two newest folders of older
    sources are removed: a process still running older sources keeps its own), else in the user's
    cache folder, which several installations may share (nothing is removed there)."""
    here = pathlib.Path(__file__).parent
    name = "omnitrack-" + hashlib.sha256(b"".join((here / f).read_bytes() for f in _SOURCES)).hexdigest()[:16]
    if numba.config.CACHE_DIR:
        return str(pathlib.Path(numba.config.CACHE_DIR) / name)
    base = here / "__pycache__"
    if not os.access(base if base.exists() else here, os.W_OK):
        return str(pathlib.Path(os.environ.get("XDG_CACHE_HOME") or pathlib.Path.home() / ".cache") / "omnitrack" / name)
    older = sorted((f for f in base.glob("omnitrack-*") if f.name != name), key=lambda f: f.stat().st_mtime)
    for folder in older[:-2]:
        shutil.rmtree(folder, ignore_errors=True)
    return str(base / name)


_FOLDER = _code_folder()


def jit(function=None, **options):
    """``numba.njit(cache=True, error_model="numpy", **options)``, cached in :func:`_code_folder`
    (numba reads ``numba.config.CACHE_DIR`` when a function is decorated; it is restored after)."""
    def decorate(f):
        previous = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = _FOLDER
        try:
            return numba.njit(cache=True, error_model="numpy", **options)(f)
        finally:
            numba.config.CACHE_DIR = previous

    return decorate if function is None else decorate(function)


# The reference and the closed loop are inlined into the right-hand side in numba's IR: a call
# between compiled functions passes its tuples through memory and checks a status on return,
# which made up about a third of an evaluation. Their own callees stay calls: inlining the
# feedforward too measured no faster, and inlining every kernel tripled the compile time.
_INLINED = (_kernels.reference_at, _kernels.harmonic_reference,
            _kernels.closed_loop_derivative_sc, _kernels.stabilizing_forces_sc)
for _function in _kernels.KERNELS:
    register_jitable(inline="always" if _function in _INLINED else "never")(_function)
for _function in (stage_state, solution, error_norm, extra_stage_state, dense_coefficients):
    register_jitable(_function)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0


@register_jitable(error_model="numpy")
def builtin_rhs(t, y, loop, ref, kind, gains, work, law, out):
    """The closed loop of a built-in controller (``work`` and ``law`` are unused)."""
    r1, r2, r3 = _kernels.reference_at(t, ref)
    # The displaced mass terms of the controller's parameters, and of the plant's: one sine and
    # one cosine for both when the two agree on m0 d and alpha (the same floats either way).
    sm, cm = _kernels.displaced_mass_terms(y[Y_Q + 2], loop[LOOP_MODEL + P_M0D], loop[LOOP_MODEL + P_ALPHA])
    if loop[LOOP_PLANT + P_M0D] == loop[LOOP_MODEL + P_M0D] and loop[LOOP_PLANT + P_ALPHA] == loop[LOOP_MODEL + P_ALPHA]:
        sp, cp = sm, cm
    else:
        sp, cp = _kernels.displaced_mass_terms(y[Y_Q + 2], loop[LOOP_PLANT + P_M0D], loop[LOOP_PLANT + P_ALPHA])
    d = _kernels.closed_loop_derivative_sc(y[Y_Q], y[Y_Q + 1], y[Y_Q + 2], y[Y_DQ], y[Y_DQ + 1], y[Y_DQ + 2], r1, r2, r3,
                                           loop, kind, gains, sm, cm, sp, cp)
    for i in range(N_AUG):
        out[i] = d[i]


@register_jitable(error_model="numpy")
def error_norm2(t, q1, q2, q3, ref, period):
    """``||e||^2`` at time ``t`` for the pose ``(q1, q2, q3)`` (``_kernels.settle_error_norm2``)."""
    r1, r2, r3 = _kernels.reference_at(t, ref)
    return _kernels.settle_error_norm2(q1 - r1[0], q2 - r2[0], q3 - r3[0], period)


@register_jitable(error_model="numpy")
def _initial_step(rhs, law, system, settings, y, f, scratch):
    """The first step size, as ``scipy.integrate._ivp.common.select_initial_step`` (order 7), capped
    by the interval and ``max_step``; evaluates ``rhs`` once (into the second stage row)."""
    K, ytmp, scale = scratch.K, scratch.ytmp, scratch.scale
    loop, ref, kind, gains, work = system
    n = y.size
    rtol = settings[S_RTOL]
    atol = settings[S_ATOL]
    t = settings[S_T0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        scale[i] = atol + abs(y[i]) * rtol
        d0 += (y[i] / scale[i]) ** 2
        d1 += (f[i] / scale[i]) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    interval = settings[S_T_FINAL] - t
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(n):
        ytmp[i] = y[i] + h0 * f[i]
    rhs(t + h0, ytmp, loop, ref, kind, gains, work, law, K[1])
    d2 = 0.0
    for i in range(n):
        d2 += ((K[1, i] - f[i]) / scale[i]) ** 2
    d2 = np.sqrt(d2 / n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, interval, settings[S_MAX_STEP])


@register_jitable(inline="always", error_model="numpy")
def _accepted_step(rhs, law, system, settings, t, h_abs, y, f, scratch, stats):
    """Try steps from ``(t, y)`` until one meets the tolerances; its end state is left in the
    scratch's ``y_new`` and its stages in ``K``. Returns ``(t_new, h_abs)``: the step's end and the
    next step size to try, or ``t_new = t`` when the step size fell below 10 ulp of t."""
    K, y_new, ytmp, scale = scratch.K, scratch.y_new, scratch.ytmp, scratch.scale
    loop, ref, kind, gains, work = system
    n = y.size
    tf = settings[S_T_FINAL]
    rtol = settings[S_RTOL]
    atol = settings[S_ATOL]
    max_step = settings[S_MAX_STEP]
    min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
    if h_abs > max_step:
        h_abs = max_step
    elif h_abs < min_step:
        h_abs = min_step
    rejected = False
    while True:
        if not h_abs >= min_step:  # also a NaN step size
            return t, h_abs
        t_new = t + h_abs
        if t_new > tf:
            t_new = tf
        h = t_new - t
        h_abs = abs(h)
        for i in range(n):
            K[0, i] = f[i]
        for s in range(1, N_STAGES):
            stage_state(s, y, h, K, ytmp)
            rhs(t + C[s] * h, ytmp, loop, ref, kind, gains, work, law, K[s])
        solution(y, h, K, y_new)
        rhs(t_new, y_new, loop, ref, kind, gains, work, law, K[K_END])
        stats[ST_NFEV] += N_STAGES
        for i in range(n):
            scale[i] = atol + max(abs(y[i]), abs(y_new[i])) * rtol
        err = error_norm(K, h, scale)
        if err < 1.0:
            factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
            if rejected:
                factor = min(1.0, factor)
            return t_new, h_abs * factor
        # A step that produced NaN or inf is rejected like one with a large error.
        if err != err:
            h_abs *= MIN_FACTOR
        else:
            h_abs *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
        rejected = True
        stats[ST_NREJECTED] += 1


@register_jitable(error_model="numpy")
def _above(ref, tol, period, t, y, f_e2):
    """Whether ``||e||`` is at or above the settling tolerance ``tol`` at ``(t, y)``: plainly (from
    ``f_e2``, the derivative of the running integral of ``||e||^2`` there, the same floats as
    evaluating e afresh) and modulo ``period`` (both False without a tolerance)."""
    if not tol > 0.0:
        return False, False
    above_m = period > 0.0 and error_norm2(t, y[Y_Q], y[Y_Q + 1], y[Y_Q + 2], ref, period) >= tol * tol
    return np.sqrt(f_e2) >= tol, above_m


@register_jitable(error_model="numpy")
def _dense_output(rhs, law, system, t, h, y, f, scratch):
    """The step's dense-output coefficients (into the scratch's ``F``): three more evaluations."""
    K, y_new, ytmp, F = scratch.K, scratch.y_new, scratch.ytmp, scratch.F
    loop, ref, kind, gains, work = system
    for s in range(3):
        extra_stage_state(s, y, h, K, ytmp)
        rhs(t + C_EXTRA[s] * h, ytmp, loop, ref, kind, gains, work, law, K[K_EXTRA + s])
    dense_coefficients(y, y_new, f, h, K, F)


@register_jitable(error_model="numpy")
def _crossings(ref, tol, period, t, t_new, y, F, was, now, stats):
    """The settling times of the step ``(t, t_new]`` whose error falls below the tolerance ``tol``
    (above at ``t``, below at ``t_new``; plainly and modulo ``period``, as the flags ``was`` and
    ``now`` say), located on the step's dense output ``F``."""
    tol2 = tol * tol
    if was[PLAIN] and not now[PLAIN]:
        stats[ST_T_SETTLE] = _kernels.settling_crossing(error_norm2, t, t_new - t, y, F, ref, 0.0, tol2)
    if was[MODULO] and not now[MODULO]:
        stats[ST_T_SETTLE_MODULO] = _kernels.settling_crossing(error_norm2, t, t_new - t, y, F, ref, period, tol2)


@register_jitable(error_model="numpy")
def _check_state(y, blowup):
    """The status of an accepted state from its pose and rate: NONFINITE if one is NaN or inf, else
    BLOWUP if one exceeds ``blowup`` in magnitude, else OK."""
    status = OK
    for i in range(Y_Q, Y_Q + N_STATE):
        if not np.isfinite(y[i]):
            return NONFINITE
        if abs(y[i]) > blowup:
            status = BLOWUP
    return status


@register_jitable(error_model="numpy")
def integrate(rhs, law, system, y, t_eval, y_eval, settings, stats):
    """Integrate one trajectory from ``settings[S_T0]`` to ``settings[S_T_FINAL]`` with the right-hand
    side ``rhs``; ``y`` (the initial state) is overwritten with the final one, ``y_eval`` gets the
    states at ``t_eval`` and ``stats`` the run's statistics.

    Settling (a tolerance in ``settings``): after each step, ``||e||`` at its end is compared with
    the tolerance; when it is below and was not at the step's start, the crossing is located on the
    step's dense output. ``ST_T_SETTLE`` is the last such crossing, or the end time while the error
    is above (-1: never above). With a settling period the same is done for the error whose angle
    is reduced modulo the period (``ST_T_SETTLE_MODULO``).
    """
    n = y.size
    scratch = Scratch(np.empty((N_K, n)), np.empty(n), np.empty(n), np.empty(n), np.empty((N_DENSE, n)))
    K, y_new = scratch.K, scratch.y_new
    f = np.empty(n)
    t = settings[S_T0]
    loop, ref, kind, gains, work = system
    tol = settings[S_SETTLE_TOL]
    period = settings[S_SETTLE_PERIOD]
    rhs(t, y, loop, ref, kind, gains, work, law, f)
    stats[ST_NFEV] = 1
    stats[ST_NSTEPS] = 0
    stats[ST_NREJECTED] = 0
    was = _above(ref, tol, period, t, y, f[Y_E2])
    stats[ST_T_SETTLE] = t if was[PLAIN] else -1.0
    stats[ST_T_SETTLE_MODULO] = t if was[MODULO] else -1.0
    i_eval = 0
    while i_eval < t_eval.size and t_eval[i_eval] <= t:
        for i in range(n):
            y_eval[i_eval, i] = y[i]
        i_eval += 1
    h_abs = _initial_step(rhs, law, system, settings, y, f, scratch)
    stats[ST_NFEV] += 1
    status = OK
    if not (h_abs > 0.0 and h_abs < np.inf):
        # an initial state whose derivative overflows leaves no first step to take
        status = NONFINITE if _check_state(y, np.inf) == NONFINITE else STEP_TOO_SMALL
    while t < settings[S_T_FINAL] and status == OK:
        t_new, h_abs = _accepted_step(rhs, law, system, settings, t, h_abs, y, f, scratch, stats)
        if t_new == t:
            status = STEP_TOO_SMALL
            break
        h = t_new - t
        now = _above(ref, tol, period, t_new, y_new, K[K_END, Y_E2])
        crossing = (was[PLAIN] and not now[PLAIN]) or (was[MODULO] and not now[MODULO])
        if crossing or (i_eval < t_eval.size and t_eval[i_eval] <= t_new):
            _dense_output(rhs, law, system, t, h, y, f, scratch)
            stats[ST_NFEV] += 3
        if crossing:
            _crossings(ref, tol, period, t, t_new, y, scratch.F, was, now, stats)
        if now[PLAIN]:  # above the tolerance at the step's end: not settled before it
            stats[ST_T_SETTLE] = t_new
        if now[MODULO]:
            stats[ST_T_SETTLE_MODULO] = t_new
        was = now
        while i_eval < t_eval.size and t_eval[i_eval] <= t_new:
            x = (t_eval[i_eval] - t) / h
            for i in range(n):
                y_eval[i_eval, i] = _kernels.dense_value(x, y, scratch.F, i)
            i_eval += 1
        t = t_new
        for i in range(n):
            y[i] = y_new[i]
            f[i] = K[K_END, i]
        stats[ST_NSTEPS] += 1
        status = _check_state(y, settings[S_BLOWUP])
        if status == OK and stats[ST_NSTEPS] >= settings[S_MAX_STEPS] and t < settings[S_T_FINAL]:
            status = MAX_STEPS
    stats[ST_STATUS] = status
    stats[ST_T_END] = t


@jit
def integrate_one(system, y, t_eval, y_eval, settings, stats):
    """One trajectory of a built-in controller (:func:`integrate` with :func:`builtin_rhs`)."""
    integrate(builtin_rhs, 0, system, y, t_eval, y_eval, settings, stats)


@jit(parallel=True)
def integrate_batch(systems, Y, t_eval, Y_eval, settings, STATS):
    """Every row of ``Y`` (overwritten with the final states), in parallel; ``systems`` holds the
    runs' ``loop``, ``gains`` and ``work`` rows (one reference and kind for all)."""
    LOOP, ref, kind, GAINS, WORK = systems
    for k in numba.prange(Y.shape[0]):
        integrate(builtin_rhs, 0, (LOOP[k], ref, kind, GAINS[k], WORK[k]), Y[k], t_eval, Y_eval[k],
                  settings, STATS[k])


# --------------------------------------------------------------------------- sampled-data control
# One loop, sampled_loop, runs every sampled controller: it takes the inputs at a sample as a
# function, as integrate takes its right-hand side (a built-in's here, a user law's in
# _compiled_law.py), and integrates each hold interval with classical Runge-Kutta steps.
@jit
def _held_rhs(t, y, loop, ref, u, out):
    r1, r2, r3 = _kernels.reference_at(t, ref)
    d = _kernels.driven_derivative(y[Y_Q], y[Y_Q + 1], y[Y_Q + 2], y[Y_DQ], y[Y_DQ + 1], y[Y_DQ + 2], r1, r2, r3, u[0], u[1], u[2], loop)
    for i in range(N_AUG):
        out[i] = d[i]


@register_jitable(error_model="numpy")
def _rk4_hold(t, y, h, substeps, loop, ref, u, blowup):
    """``substeps`` classical Runge-Kutta steps of size ``h`` from ``(t, y)`` under the held inputs
    ``u``; returns the status and the time reached (the first step past the bound ends it)."""
    n = y.size
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    ytmp = np.empty(n)
    status = OK
    for _ in range(substeps):
        _held_rhs(t, y, loop, ref, u, k1)
        for i in range(n):
            ytmp[i] = y[i] + 0.5 * h * k1[i]
        _held_rhs(t + 0.5 * h, ytmp, loop, ref, u, k2)
        for i in range(n):
            ytmp[i] = y[i] + 0.5 * h * k2[i]
        _held_rhs(t + 0.5 * h, ytmp, loop, ref, u, k3)
        for i in range(n):
            ytmp[i] = y[i] + h * k3[i]
        _held_rhs(t + h, ytmp, loop, ref, u, k4)
        for i in range(n):
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        t += h
        status = _check_state(y, blowup)
        if status != OK:
            break
    return status, t


@register_jitable(error_model="numpy")
def _measure(y, noise, period, velocity, smoothing, first, q_prev, v):
    """What the controller sees at a sample: the pose plus ``noise`` (into ``q_prev``, the previous
    measurement until then) and the velocity estimate ``v`` (see :func:`sampled_loop`)."""
    qm1 = y[Y_Q] + noise[0]
    qm2 = y[Y_Q + 1] + noise[1]
    qm3 = y[Y_Q + 2] + noise[2]
    if first or velocity == VELOCITY_EXACT:
        for i in range(3):
            v[i] = y[Y_DQ + i]
    else:
        d1 = (qm1 - q_prev[0]) / period
        d2 = (qm2 - q_prev[1]) / period
        d3 = (qm3 - q_prev[2]) / period
        if velocity == VELOCITY_FILTERED:
            v[0] += smoothing * (d1 - v[0])
            v[1] += smoothing * (d2 - v[1])
            v[2] += smoothing * (d3 - v[2])
        else:
            v[0] = d1
            v[1] = d2
            v[2] = d3
    q_prev[0] = qm1
    q_prev[1] = qm2
    q_prev[2] = qm3


@register_jitable(inline="always", error_model="numpy")
def builtin_sample_inputs(t, q, v, loop, ref, kind, gains, work, law, u):
    """A built-in controller's wheel inputs at the sample time ``t`` from the measured pose ``q`` and
    the velocity estimate ``v``, into ``u``; returns OK (``work`` and ``law`` are unused)."""
    r1, r2, r3 = _kernels.reference_at(t, ref)
    w = _kernels.builtin_inputs(kind, q[0], q[1], q[2], v[0], v[1], v[2], r1, r2, r3, loop[LOOP_MODEL:LOOP_BOUND],
                                gains)
    for i in range(3):
        u[i] = w[i]
    return OK


@register_jitable(error_model="numpy")
def _predict(q, v, t, ref, sampling, p, w):
    """The state handed to the law, ``sampling[SA_LEAD]`` seconds ahead of the sample time ``t``, into
    ``p, w``: as measured (LEAD_NONE); the measured pose ``q`` carried along the velocity estimate
    ``v``, which is handed over as it is (LEAD_MEASURED); or the pose carried along the reference's
    rate at ``t`` and ``v`` along its acceleration by ``sampling[SA_VELOCITY_LEAD]``, the lead plus
    the estimate's own lag (LEAD_REFERENCE)."""
    source = int(sampling[SA_LEAD_SOURCE])
    lead = sampling[SA_LEAD]
    if source == LEAD_REFERENCE:
        velocity_lead = sampling[SA_VELOCITY_LEAD]
        r = _kernels.reference_at(t, ref)
        for i in range(3):
            _, rate, acceleration = r[i]
            p[i] = q[i] + lead * rate
            w[i] = v[i] + velocity_lead * acceleration
        return
    for i in range(3):
        p[i] = q[i] if source == LEAD_NONE else q[i] + lead * v[i]
        w[i] = v[i]


@register_jitable(error_model="numpy")
def _applied(inputs, k, zero):
    """The inputs computed at sample ``k`` (``zero`` before the first: none computed yet)."""
    return inputs[k] if k >= 0 else zero


@register_jitable(error_model="numpy")
def _hold_interval(t, y, sampling, k, loop, ref, U, blowup):
    """The robot over ``[t_k, t_k+1)`` under what applies there: with a delay of ``n + f`` periods, the
    inputs of sample ``k - n - 1`` until ``t_k + f T`` and those of sample ``k - n`` after it (none
    before the first sample's apply). Returns the status and the time reached."""
    period = sampling[SA_PERIOD]
    fraction = sampling[SA_DELAY_FRACTION]
    j = k - int(sampling[SA_DELAY_PERIODS])
    zero = np.zeros(3)
    if fraction == 0.0:
        steps = int(sampling[SA_SUBSTEPS])
        return _rk4_hold(t, y, period / steps, steps, loop, ref, _applied(U, j, zero), blowup)
    before = int(sampling[SA_STEPS_BEFORE])
    status, t = _rk4_hold(t, y, fraction * period / before, before, loop, ref, _applied(U, j - 1, zero), blowup)
    if status != OK:
        return status, t
    after = int(sampling[SA_STEPS_AFTER])
    return _rk4_hold(t, y, (1.0 - fraction) * period / after, after, loop, ref, _applied(U, j, zero), blowup)


@register_jitable(error_model="numpy")
def sampled_loop(inputs, law, system, y, sampling, noise, records, stats):
    """A controller sampled every period with a zero-order hold on its inputs, ``inputs`` giving
    them: ``inputs(t, q, v, loop, ref, kind, gains, work, law, u)`` writes the wheel inputs for the
    time ``t`` from the pose ``q`` and the velocity estimate ``v`` into ``u`` and returns OK,
    LAW_OUTPUT (a law's output was not finite: the run stops) or AWAITING_INPUTS (the caller gives
    them: the run pauses). Here :func:`builtin_sample_inputs` is a built-in controller;
    ``_compiled_law.py`` passes a compiled law's, and the pause for a Python law's.

    ``system = (loop, ref, kind, gains, work)``; ``sampling`` is the row of settings ``SA_*``;
    ``records`` the arrays ``REC_*``. At each sample time ``t_k = k T`` the controller measures the
    pose plus ``noise[k]`` and a velocity: the true one (``VELOCITY_EXACT``), the backward difference
    of the last two measured poses (``VELOCITY_DIFFERENCE``), or that difference through the
    first-order filter ``v <- v + smoothing (difference - v)`` (``VELOCITY_FILTERED``); at ``t_0``
    the estimate is the true initial rate. The law is evaluated at ``t_k + lead`` on the measured
    state carried ``lead`` ahead (:func:`_predict`; ``lead = 0``: as measured at ``t_k``), and
    its inputs apply from ``t_k`` plus the delay to the next sample's apply (:func:`_hold_interval`);
    the robot (2.6) and the running integrals are integrated under them by classical Runge-Kutta
    steps. Fills the records (the true augmented state at each sample time, n + 1 rows, the first
    the caller's; per sample the measurement, the estimate, the state handed to the law and the
    inputs) and ``stats``. The run starts at sample ``stats[SD_SAMPLES]`` in the phase
    ``stats[SD_PHASE]``, so a paused run resumes: a caller that writes the inputs into the sample's
    row of ``records[REC_INPUTS]`` and sets the phase to PHASE_GIVEN calls again with the same arguments.
    A call stops at the sample ``sampling[SA_STOP]`` (status OK), and the next goes on from there.
    """
    loop, ref, kind, gains, work = system
    period = sampling[SA_PERIOD]
    n_samples = int(sampling[SA_SAMPLES])
    blowup = sampling[SA_BLOWUP]
    velocity = int(sampling[SA_VELOCITY])
    smoothing = sampling[SA_SMOOTHING]
    lead = sampling[SA_LEAD]
    Y, measured, estimate = records[REC_STATE], records[REC_MEASURED], records[REC_ESTIMATE]
    predicted, predicted_rate, computed = records[REC_PREDICTED], records[REC_PREDICTED_RATE], records[REC_INPUTS]
    u = np.empty(3)
    q = np.empty(3)  # the measured pose and the velocity estimate, and what is handed to the law:
    v = np.empty(3)  # the last sample's until measured
    p = np.empty(3)
    w = np.empty(3)
    status = OK
    k = int(stats[SD_SAMPLES])
    phase = stats[SD_PHASE]
    last = k if phase != PHASE_MEASURE else k - 1  # the row of the last measurement
    if last >= 0:
        for i in range(3):
            q[i] = measured[last, i]
            v[i] = estimate[last, i]
            p[i] = predicted[last, i]
            w[i] = predicted_rate[last, i]
    stop = min(n_samples, int(sampling[SA_STOP]))
    t = k * period  # the time reached, also when the loop does not run (numba needs it bound on every path)
    while k < stop:
        t = k * period
        if phase == PHASE_MEASURE:
            _measure(y, noise[k], period, velocity, smoothing, k == 0, q, v)
            _predict(q, v, t, ref, sampling, p, w)
            for i in range(3):
                measured[k, i] = q[i]
                estimate[k, i] = v[i]
                predicted[k, i] = p[i]
                predicted_rate[k, i] = w[i]
            phase = PHASE_INPUTS
        if phase == PHASE_INPUTS:
            status = inputs(t + lead, p, w, loop, ref, kind, gains, work, law, u)
            for i in range(3):
                computed[k, i] = u[i]
            if status != OK:
                break
        phase = PHASE_MEASURE  # PHASE_GIVEN: the caller's inputs are in their row already
        status, t = _hold_interval(t, y, sampling, k, loop, ref, computed, blowup)
        k += 1
        stats[SD_SAMPLES] = k  # also where a law that raised was
        Y[k, :] = y
        if status != OK:
            break
    stats[SD_PHASE] = phase
    stats[SD_STATUS] = status
    stats[SD_T_END] = t if status != OK else k * period


@jit
def integrate_sampled(system, y, sampling, noise, records, stats):
    """A built-in controller sampled (:func:`sampled_loop` with :func:`builtin_sample_inputs`)."""
    sampled_loop(builtin_sample_inputs, 0, system, y, sampling, noise, records, stats)

"""Compiled closed-loop integrator: Dormand-Prince 8(5,3) on the augmented state.

This module imports numba and is imported only when a simulation first needs it, so that
``import omnitrack`` stays light. The method, its coefficients (those of
:class:`scipy.integrate.DOP853`, written out in ``_tableau.py``), the error norm and the
step-size control are scipy's, and the dense output is its 7th-order interpolant; the
right-hand side is ``_kernels.closed_loop_derivative`` with a harmonic or sampled reference
(``_kernels.reference_at``); ``_compiled_law.py`` runs the same core (:func:`integrator_core`)
with ``_kernels.driven_derivative`` under a compiled law of the user's. In the batch entry point every trajectory has its own adaptive
step, so each one meets ``rtol``/``atol`` on its own, exactly as if integrated alone.

Every function compiles with ``error_model="numpy"``: a division by zero gives inf or NaN, which
the step control turns into a failure status, instead of raising inside a parallel loop.
"""
from __future__ import annotations

import numba
import numpy as np
from numba.extending import register_jitable

from . import _kernels, _stages, _tableau
from ._stages import dense_coefficients, error_norm, extra_stage_state, solution, stage_state
from ._tableau import C, C_EXTRA, N_STAGES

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

OK, STEP_TOO_SMALL, NONFINITE, BLOWUP, MAX_STEPS = (_kernels.OK, _kernels.STEP_TOO_SMALL, _kernels.NONFINITE,
                                                   _kernels.BLOWUP, _kernels.MAX_STEPS)

# Columns of the per-trajectory statistics array.
STAT_STATUS, STAT_T_END, STAT_NFEV, STAT_NSTEPS, STAT_NREJECTED, STAT_T_SETTLE, STAT_T_SETTLE_MODULO = range(7)
N_STATS = 7


@numba.njit(cache=True, error_model="numpy")
def _rhs(t, y, loop, ref, kind, gains, out, law):
    """The closed loop of a built-in controller (``law`` is unused: the integrator's core passes
    every right-hand side the law it runs, see :func:`integrator_core`)."""
    r1, r2, r3 = _kernels.reference_at(t, ref)
    # The displaced mass terms of the controller's parameters, and of the plant's: one sine and
    # one cosine for both when the two agree on m0 d and alpha (the same floats either way).
    sm, cm = _kernels.displaced_mass_terms(y[2], loop[10], loop[11])
    if loop[3] == loop[10] and loop[4] == loop[11]:
        sp, cp = sm, cm
    else:
        sp, cp = _kernels.displaced_mass_terms(y[2], loop[3], loop[4])
    d = _kernels.closed_loop_derivative_sc(y[0], y[1], y[2], y[3], y[4], y[5], r1, r2, r3,
                                           loop, kind, gains, sm, cm, sp, cp)
    for i in range(_kernels.N_AUG):
        out[i] = d[i]


@numba.njit(cache=True, error_model="numpy")
def _error_norm2(t, q1, q2, q3, ref, period):
    """``||e||^2`` at time ``t`` for the pose ``(q1, q2, q3)`` (``_kernels.settle_error_norm2``)."""
    r1, r2, r3 = _kernels.reference_at(t, ref)
    return _kernels.settle_error_norm2(q1 - r1[0], q2 - r2[0], q3 - r3[0], period)


@numba.njit(cache=True, error_model="numpy")
def _dense_value(x, y, F, i):
    """Component ``i`` of the state at the fraction ``x`` of a step, from its dense-output
    coefficients ``F`` (scipy's DOP853 interpolant)."""
    acc = 0.0
    for p in range(7):
        acc += F[6 - p, i]
        if p % 2 == 0:
            acc *= x
        else:
            acc *= 1.0 - x
    return y[i] + acc


@numba.njit(cache=True, error_model="numpy")
def _settling_crossing(t, h, y, F, ref, period, tol2):
    """The time in ``(t, t + h]`` at which ``||e||^2`` falls to ``tol2`` on the step's dense output,
    by bisection: the error is at or above the tolerance at ``t`` and below it at ``t + h``."""
    lo = 0.0
    hi = 1.0
    for _ in range(_kernels.SETTLE_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if _error_norm2(t + mid * h, _dense_value(mid, y, F, 0), _dense_value(mid, y, F, 1),
                        _dense_value(mid, y, F, 2), ref, period) >= tol2:
            lo = mid
        else:
            hi = mid
    return t + hi * h


@numba.njit(cache=True, error_model="numpy")
def integrate_one(y0, t0, tf, rtol, atol, max_step, t_eval, y_eval, par, ref, kind, gains,
                  settle_tol, settle_period, max_steps, blowup, stats):
    """Integrate one trajectory of a built-in controller from ``t0`` to ``tf``; fills ``y_eval``
    and ``stats`` (see :func:`integrator_core`)."""
    _builtin_core(0, y0, t0, tf, rtol, atol, max_step, t_eval, y_eval, par, ref, kind, gains,
                  settle_tol, settle_period, max_steps, blowup, stats)


def integrator_core(rhs):
    """The integrator of one trajectory with the right-hand side ``rhs(t, y, par, ref, kind, gains,
    out, law)``: ``core(law, y0, t0, tf, rtol, atol, max_step, t_eval, y_eval, par, ref, kind, gains,
    settle_tol, settle_period, max_steps, blowup, stats)``, a function numba compiles into its callers.

    ``rhs`` is bound here, a constant of the compiled code, rather than passed as an argument: numba
    cannot cache a function that receives another compiled function as an argument value. ``law``
    is passed on to ``rhs`` (the built-in controllers' ignores it).
    """
    @register_jitable
    def core(law, y0, t0, tf, rtol, atol, max_step, t_eval, y_eval, par, ref, kind, gains,
             settle_tol, settle_period, max_steps, blowup, stats):
        """Integrate one trajectory from ``t0`` to ``tf`` with the right-hand side
        ``rhs(t, y, par, ref, kind, gains, out, law)``; fills ``y_eval`` and ``stats``.

        Settling (``settle_tol > 0``): after each step, ``||e||`` at its end is compared with the
        tolerance. When it is below and was not at the step's start, the crossing is located on the
        step's dense output (:func:`_settling_crossing`); ``t_settle`` is the last such crossing, or
        the end time while the error is above. With ``settle_period > 0`` the same is done for the
        error whose angle is reduced modulo ``settle_period`` (``t_settle_modulo``).
        """
        n = y0.size
        K = np.empty((N_STAGES + 4, n))
        y = y0.copy()
        y_new = np.empty(n)
        ytmp = np.empty(n)
        scale = np.empty(n)
        F = np.empty((7, n))
        f = np.empty(n)
        t = t0
        rhs(t, y, par, ref, kind, gains, f, law)
        nfev = 1
        nsteps = 0
        nrejected = 0
        status = OK
        # ||e(t)||: the square root of the derivative of the running integral of ||e||^2, which the
        # right-hand side has just computed at (t, y) (the same floats as evaluating e afresh)
        tol2 = settle_tol * settle_tol
        above = settle_tol > 0.0 and np.sqrt(f[7]) >= settle_tol
        t_settle = t0 if above else -1.0  # -1: never above the tolerance so far (the caller reports t0)
        modulo = settle_tol > 0.0 and settle_period > 0.0
        above_m = modulo and _error_norm2(t, y[0], y[1], y[2], ref, settle_period) >= tol2
        t_settle_m = t0 if above_m else -1.0

        n_eval = t_eval.size
        i_eval = 0
        while i_eval < n_eval and t_eval[i_eval] <= t0:
            for i in range(n):
                y_eval[i_eval, i] = y[i]
            i_eval += 1

        # Initial step, as scipy.integrate._ivp.common.select_initial_step (order 7).
        d0 = 0.0
        d1 = 0.0
        for i in range(n):
            scale[i] = atol + abs(y[i]) * rtol
            d0 += (y[i] / scale[i]) ** 2
            d1 += (f[i] / scale[i]) ** 2
        d0 = np.sqrt(d0 / n)
        d1 = np.sqrt(d1 / n)
        interval = tf - t0
        if d0 < 1e-5 or d1 < 1e-5:
            h0 = 1e-6
        else:
            h0 = 0.01 * d0 / d1
        h0 = min(h0, interval)
        for i in range(n):
            ytmp[i] = y[i] + h0 * f[i]
        rhs(t + h0, ytmp, par, ref, kind, gains, K[1], law)
        nfev += 1
        d2 = 0.0
        for i in range(n):
            d2 += ((K[1, i] - f[i]) / scale[i]) ** 2
        d2 = np.sqrt(d2 / n) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
        h_abs = min(100.0 * h0, h1, interval, max_step)
        if not (h_abs > 0.0 and h_abs < np.inf):
            # an initial state whose derivative overflows leaves no first step to take
            status = STEP_TOO_SMALL
            for i in range(6):
                if not np.isfinite(y[i]):
                    status = NONFINITE

        while t < tf and status == OK:
            min_step = 10.0 * abs(np.nextafter(t, np.inf) - t)
            if h_abs > max_step:
                h_abs = max_step
            elif h_abs < min_step:
                h_abs = min_step
            rejected = False
            while True:
                if not h_abs >= min_step:  # also a NaN step size
                    status = STEP_TOO_SMALL
                    break
                t_new = t + h_abs
                if t_new > tf:
                    t_new = tf
                h = t_new - t
                h_abs = abs(h)
                for i in range(n):
                    K[0, i] = f[i]
                for s in range(1, N_STAGES):
                    stage_state(s, y, h, K, ytmp)
                    rhs(t + C[s] * h, ytmp, par, ref, kind, gains, K[s], law)
                solution(y, h, K, y_new)
                rhs(t_new, y_new, par, ref, kind, gains, K[N_STAGES], law)
                nfev += N_STAGES
                for i in range(n):
                    scale[i] = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                err = error_norm(K, h, scale)
                if err < 1.0:
                    if err == 0.0:
                        factor = MAX_FACTOR
                    else:
                        factor = min(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                    if rejected:
                        factor = min(1.0, factor)
                    h_abs *= factor
                    break
                # A step that produced NaN or inf is rejected like one with a large error.
                if err != err:
                    h_abs *= MIN_FACTOR
                else:
                    h_abs *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                rejected = True
                nrejected += 1
            if status != OK:
                break

            # Settling: is ||e|| at or above the tolerance at t_new (plain, and modulo the period)?
            if settle_tol > 0.0:
                above_new = np.sqrt(K[N_STAGES, 7]) >= settle_tol  # the derivative at (t_new, y_new)
                above_m_new = modulo and _error_norm2(t_new, y_new[0], y_new[1], y_new[2], ref,
                                                      settle_period) >= tol2
            else:
                above_new = False
                above_m_new = False
            crossing = (above and not above_new) or (above_m and not above_m_new)

            # Dense output for the requested times inside (t, t_new], and for a settling crossing.
            if crossing or (i_eval < n_eval and t_eval[i_eval] <= t_new):
                for s in range(3):
                    stage = N_STAGES + 1 + s
                    extra_stage_state(s, y, h, K, ytmp)
                    rhs(t + C_EXTRA[s] * h, ytmp, par, ref, kind, gains, K[stage], law)
                nfev += 3
                dense_coefficients(y, y_new, f, h, K, F)
            if crossing:
                if above and not above_new:
                    t_settle = _settling_crossing(t, h, y, F, ref, 0.0, tol2)
                if above_m and not above_m_new:
                    t_settle_m = _settling_crossing(t, h, y, F, ref, settle_period, tol2)
            if above_new:
                t_settle = t_new
            if above_m_new:
                t_settle_m = t_new
            above = above_new
            above_m = above_m_new
            while i_eval < n_eval and t_eval[i_eval] <= t_new:
                x = (t_eval[i_eval] - t) / h
                for i in range(n):
                    y_eval[i_eval, i] = _dense_value(x, y, F, i)
                i_eval += 1

            t = t_new
            for i in range(n):
                y[i] = y_new[i]
                f[i] = K[N_STAGES, i]
            nsteps += 1
            for i in range(6):
                if not np.isfinite(y[i]):
                    status = NONFINITE
                elif abs(y[i]) > blowup:
                    status = BLOWUP
            if status == OK and nsteps >= max_steps and t < tf:
                status = MAX_STEPS

        stats[STAT_STATUS] = status
        stats[STAT_T_END] = t
        stats[STAT_NFEV] = nfev
        stats[STAT_NSTEPS] = nsteps
        stats[STAT_NREJECTED] = nrejected
        stats[STAT_T_SETTLE] = t_settle
        stats[STAT_T_SETTLE_MODULO] = t_settle_m
        for i in range(n):
            y0[i] = y[i]

    return core


_builtin_core = integrator_core(_rhs)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def integrate_batch(Y, t0, tf, rtol, atol, max_step, t_eval, Y_eval, PAR, ref, kind, GAINS,
                    settle_tol, settle_period, max_steps, blowup, STATS):
    """Integrate every row of ``Y`` (overwritten with the final states), in parallel."""
    for k in numba.prange(Y.shape[0]):
        integrate_one(Y[k], t0, tf, rtol, atol, max_step, t_eval, Y_eval[k], PAR[k], ref, kind,
                      GAINS[k], settle_tol, settle_period, max_steps, blowup, STATS[k])


# --------------------------------------------------------------------------- sampled-data control
VELOCITY_EXACT, VELOCITY_DIFFERENCE, VELOCITY_FILTERED = 0, 1, 2


@numba.njit(cache=True, error_model="numpy")
def _held_rhs(t, y, loop, ref, u, out):
    r1, r2, r3 = _kernels.reference_at(t, ref)
    d = _kernels.driven_derivative(y[0], y[1], y[2], y[3], y[4], y[5], r1, r2, r3, u[0], u[1], u[2], loop)
    for i in range(_kernels.N_AUG):
        out[i] = d[i]


@numba.njit(cache=True, error_model="numpy")
def integrate_sampled(y, period, n_samples, substeps, loop, ref, kind, gains, noise, velocity, smoothing,
                      blowup, Y, Q_MEAS, DQ_EST, U_HELD, stats):
    """A built-in controller sampled every ``period`` s with a zero-order hold on its inputs.

    At each sample time ``t_k = k period`` the controller sees the pose plus ``noise[k]`` and a
    velocity: the true one (``VELOCITY_EXACT``), the backward difference of the last two measured
    poses (``VELOCITY_DIFFERENCE``), or that difference through the first-order filter
    ``v <- v + smoothing (difference - v)`` (``VELOCITY_FILTERED``); at ``t_0`` the estimate is
    the true initial rate. Its wheel inputs are held until ``t_{k+1}``, over which the robot (2.6)
    and the running integrals are integrated by ``substeps`` classical Runge-Kutta steps. Fills
    ``Y`` (true augmented state at each sample time, n_samples + 1 rows), the measurements, the
    held inputs and ``stats`` (status, time reached, samples done).
    """
    n = y.size
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    ytmp = np.empty(n)
    u = np.empty(3)
    q_prev = np.empty(3)
    v = np.empty(3)
    model = loop[7:14]
    h = period / substeps
    status = OK
    done = 0
    t = 0.0
    for i in range(n):
        Y[0, i] = y[i]
    for k in range(n_samples):
        t = k * period
        qm1 = y[0] + noise[k, 0]
        qm2 = y[1] + noise[k, 1]
        qm3 = y[2] + noise[k, 2]
        if k == 0 or velocity == VELOCITY_EXACT:
            for i in range(3):
                v[i] = y[3 + i]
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
        r1, r2, r3 = _kernels.reference_at(t, ref)
        w = _kernels.builtin_inputs(kind, qm1, qm2, qm3, v[0], v[1], v[2], r1, r2, r3, model, gains)
        for i in range(3):
            u[i] = w[i]
            Q_MEAS[k, i] = q_prev[i]
            DQ_EST[k, i] = v[i]
            U_HELD[k, i] = w[i]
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
            for i in range(6):
                if not np.isfinite(y[i]):
                    status = NONFINITE
                elif abs(y[i]) > blowup and status == OK:
                    status = BLOWUP
            if status != OK:
                break
        done = k + 1
        for i in range(n):
            Y[k + 1, i] = y[i]
        if status != OK:
            break
    stats[0] = status
    stats[1] = t if status != OK else done * period
    stats[2] = done


def _drop_cache_of_older_kernels(namespace=None, sources=(), stamp_name: str = "omnitrack-kernels") -> None:
    """Forget the cached machine code of the compiled functions in ``namespace`` (this module's by
    default) when ``_kernels.py``, ``_stages.py``, ``_tableau.py`` or one of ``sources`` (modules)
    has changed since it was compiled.

    numba's cache checks the time stamp of the file that defines each compiled function, not of
    the files it calls into or takes constants from, so an edit of those alone would otherwise
    keep running the old code. The hash of those files is kept beside the cache (in
    ``stamp_name.sha256``); when it differs, the caches of the namespace's functions are flushed
    and they compile afresh.
    """
    import hashlib
    import pathlib

    digest = hashlib.sha256(b"".join(pathlib.Path(m.__file__).read_bytes()
                                     for m in (_kernels, _stages, _tableau) + tuple(sources))).hexdigest()
    # every cached function of the namespace: each inlines or calls kernels
    dispatchers = [f for f in (globals() if namespace is None else namespace).values()
                   if isinstance(f, numba.core.dispatcher.Dispatcher)
                   and getattr(f, "_cache", None) is not None and getattr(f._cache, "cache_path", None)]
    if not dispatchers:
        return
    stamp = pathlib.Path(dispatchers[0]._cache.cache_path) / f"{stamp_name}.sha256"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    for f in dispatchers:
        f._cache.flush()
    try:
        stamp.write_text(digest)
    except OSError:
        pass


_drop_cache_of_older_kernels()

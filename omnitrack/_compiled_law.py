"""The compiled integrator under a user's law, compiled once for every law.

A law ``law(t, q, dq, (q0, dq0, ddq0)) -> U`` compiled with ``numba.njit`` reaches the integrator
as a first-class function: :func:`law_function` compiles a small adapter for it with the fixed
signature :data:`LAW_SIGNATURE` (the law's three inputs written into ``out``; a law with gains
gets them, the run's ``gains`` row, as its fifth argument), and the entry points
here take that function as their first argument, typed :data:`LAW_TYPE`. Their explicit signatures
make numba compile them once, into its cache, for every law: a new law costs the compilation of
its adapter (the law itself inlined into it), not of the integrator.

Every run has a work row of its own (``_layout.W_*``): the reference handed to the law, copies of
q and dq (a write into them cannot reach the integrator's state), the law's output, and the record
of its first non-finite output. Once that record is set the right-hand side is NaN, so the run stops
within a few rejected steps, and ``simulation.py`` reports it as ``LAW_OUTPUT``.

The sampled loop (``_compiled.sampled_loop``) takes the law the same way: :func:`integrate_sampled`
is its entry point for a compiled law (one signature, like the others), which stops at the first
sample whose output is not finite (``LAW_OUTPUT``, recorded in the work row). A Python law runs
through :func:`integrate_sampled_awaiting`, which hands the law's arguments over in the work row
and pauses at every sample for ``digital.py`` to evaluate it.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import register_jitable

from . import _kernels
from ._compiled import integrate, jit, sampled_loop
from ._layout import (AWAITING_INPUTS, LAW_OUTPUT, N_AUG, N_RECORDS, OK, W_AT_DQ, W_AT_Q, W_AT_U, W_DQ, W_FAILED, W_GAINS, W_Q,
                      W_REF, W_REF_DDQ, W_REF_DQ, W_T, W_U, Y_DQ, Y_Q)

_VECTOR = types.Array(types.float64, 1, "A")
#: ``adapter(t, q, dq, q0, dq0, ddq0, gains, out)``: the law at ``t``, writing its inputs into ``out``.
LAW_SIGNATURE = types.void(types.float64, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR)
LAW_TYPE = types.FunctionType(LAW_SIGNATURE)

_C1 = types.Array(types.float64, 1, "C")
_C2 = types.Array(types.float64, 2, "C")
_C3 = types.Array(types.float64, 3, "C")
_SYSTEM = types.Tuple((_C1, _C1, types.int64, _C1, _C1))
_SYSTEMS = types.Tuple((_C2, _C1, types.int64, _C2, _C2))
_RECORDS = types.UniTuple(_C2, N_RECORDS)  # a sampled run's records (``_layout.REC_*``)


@register_jitable(error_model="numpy")
def _hand_over(work, q1, q2, q3, dq1, dq2, dq3, r1, r2, r3):
    """The law's arguments into the work row: the reference ``r1, r2, r3`` at its time, and copies of
    the state it reads ``q, dq``."""
    q = (q1, q2, q3)
    dq = (dq1, dq2, dq3)
    for i in range(3):
        r = (r1, r2, r3)[i]
        work[W_REF + i] = r[0]
        work[W_REF_DQ + i] = r[1]
        work[W_REF_DDQ + i] = r[2]
        work[W_Q + i] = q[i]
        work[W_DQ + i] = dq[i]


@register_jitable(inline="always", error_model="numpy")
def _law_output(law, t, q1, q2, q3, dq1, dq2, dq3, r1, r2, r3, gains, work):
    """The law at ``t`` on the state ``q, dq`` with the run's ``gains`` (its output into the work row's
    ``W_U``); whether it is three finite numbers. The first output that is not is recorded in the row
    (``W_FAILED`` on). The law gets a fresh copy of its gains (from ``W_GAINS``), so that a write into
    them cannot reach its next evaluation."""
    _hand_over(work, q1, q2, q3, dq1, dq2, dq3, r1, r2, r3)
    for i in range(gains.size):
        work[W_GAINS + i] = gains[i]
    law(t, work[W_Q:W_Q + 3], work[W_DQ:W_DQ + 3], work[W_REF:W_REF + 3], work[W_REF_DQ:W_REF_DQ + 3],
        work[W_REF_DDQ:W_REF_DDQ + 3], work[W_GAINS:W_GAINS + gains.size], work[W_U:W_U + 3])
    if np.isfinite(work[W_U]) and np.isfinite(work[W_U + 1]) and np.isfinite(work[W_U + 2]):
        return True
    work[W_FAILED] = 1.0
    work[W_T] = t
    q = (q1, q2, q3)
    dq = (dq1, dq2, dq3)
    for i in range(3):
        work[W_AT_Q + i] = q[i]
        work[W_AT_DQ + i] = dq[i]
        work[W_AT_U + i] = work[W_U + i]
    return False


@register_jitable(error_model="numpy")
def law_rhs(t, y, loop, ref, kind, gains, work, law, out):
    """The closed loop under the law ``law`` (an adapter of :data:`LAW_TYPE`) with the run's ``gains``
    (the law's own; ``kind`` is unused), its output checked."""
    if work[W_FAILED] != 0.0:
        for i in range(N_AUG):
            out[i] = np.nan
        return
    r1, r2, r3 = _kernels.reference_at(t, ref)
    if not _law_output(law, t, y[Y_Q], y[Y_Q + 1], y[Y_Q + 2], y[Y_DQ], y[Y_DQ + 1], y[Y_DQ + 2], r1, r2, r3, gains,
                       work):
        for i in range(N_AUG):
            out[i] = np.nan
        return
    d = _kernels.driven_derivative(y[Y_Q], y[Y_Q + 1], y[Y_Q + 2], y[Y_DQ], y[Y_DQ + 1], y[Y_DQ + 2], r1, r2, r3,
                                   work[W_U], work[W_U + 1], work[W_U + 2], loop)
    for i in range(N_AUG):
        out[i] = d[i]


@register_jitable(error_model="numpy")
def law_sample_inputs(t, q, v, loop, ref, kind, gains, work, law, u):
    """The inputs of the law ``law`` at a sample (``_compiled.sampled_loop``'s ``inputs``): OK, or
    LAW_OUTPUT when they are not three finite numbers (recorded in the work row)."""
    r1, r2, r3 = _kernels.reference_at(t, ref)
    finite = _law_output(law, t, q[0], q[1], q[2], v[0], v[1], v[2], r1, r2, r3, gains, work)
    for i in range(3):
        u[i] = work[W_U + i]
    return OK if finite else LAW_OUTPUT


@register_jitable(error_model="numpy")
def awaited_sample_inputs(t, q, v, loop, ref, kind, gains, work, law, u):
    """A Python law's arguments at a sample, handed over in the work row: the loop pauses
    (AWAITING_INPUTS) for the caller to evaluate the law there."""
    r1, r2, r3 = _kernels.reference_at(t, ref)
    _hand_over(work, q[0], q[1], q[2], v[0], v[1], v[2], r1, r2, r3)
    return AWAITING_INPUTS


@jit
def integrate_one(law, system, y, t_eval, y_eval, settings, stats):
    """One trajectory under ``law`` (``_compiled.integrate`` with :func:`law_rhs`)."""
    integrate(law_rhs, law, system, y, t_eval, y_eval, settings, stats)


@jit(parallel=True)
def integrate_batch(law, systems, Y, t_eval, Y_eval, settings, STATS):
    """Every row of ``Y`` under ``law``, in parallel (``_compiled.integrate_batch``)."""
    LOOP, ref, kind, GAINS, WORK = systems
    for k in numba.prange(Y.shape[0]):
        integrate(law_rhs, law, (LOOP[k], ref, kind, GAINS[k], WORK[k]), Y[k], t_eval, Y_eval[k],
                  settings, STATS[k])


@jit
def integrate_sampled(law, system, y, sampling, noise, records, stats):
    """A compiled law sampled (``_compiled.sampled_loop`` with :func:`law_sample_inputs`)."""
    sampled_loop(law_sample_inputs, law, system, y, sampling, noise, records, stats)


@jit
def integrate_sampled_awaiting(system, y, sampling, noise, records, stats):
    """A Python law sampled: ``_compiled.sampled_loop`` up to the next sample whose inputs the caller
    gives (:func:`awaited_sample_inputs`); called again once it has, it goes on from there."""
    sampled_loop(awaited_sample_inputs, 0, system, y, sampling, noise, records, stats)


@jit
def on_grid(law, t, q, dq, q0, dq0, ddq0, gains, out):
    """``law`` at every row: ``out[k] = U(t[k], q[k], dq[k], (q0[k], dq0[k], ddq0[k]))`` (with ``gains``)."""
    for k in range(t.size):
        law(t[k], q[k], dq[k], q0[k], dq0[k], ddq0[k], gains, out[k])


# Each entry point has one signature, with the law as a LAW_TYPE: compiled (or loaded from the
# cache) when first used and then closed to further compilation, so that every law is converted
# to that type instead of compiling anew.
_SIGNATURES = {
    integrate_one: types.void(LAW_TYPE, _SYSTEM, _C1, _C1, _C2, _C1, _C1),
    integrate_batch: types.void(LAW_TYPE, _SYSTEMS, _C2, _C1, _C3, _C1, _C2),
    on_grid: types.void(LAW_TYPE, _C1, _C2, _C2, _C2, _C2, _C2, _C1, _C2),
    integrate_sampled: types.void(LAW_TYPE, _SYSTEM, _C1, _C1, _C2, _RECORDS, _C1),
}


def entry(function):
    """The entry point ``function`` (one of :data:`_SIGNATURES`), compiled for its signature."""
    if not function.signatures:
        function.compile(_SIGNATURES[function])
        function.disable_compile()
    return function


_ADAPTERS: dict = {}


def law_function(law, with_gains: bool = False):
    """The adapter of the compiled law ``law`` (a numba dispatcher), of :data:`LAW_TYPE`, for a law
    that takes its gains as a fifth argument (``with_gains``) or not: compiled once per law and
    process (the law inlined into it) and kept for the process's life: the adapter holds its law,
    so a law redefined in a notebook keeps the older one's adapter too."""
    key = (id(law), bool(with_gains))
    found = _ADAPTERS.get(key)
    if found is not None and found[0] is law:
        return found[1]

    if with_gains:
        def adapter(t, q, dq, q0, dq0, ddq0, gains, out):
            u = law(t, q, dq, (q0, dq0, ddq0), gains)
            if len(u) != 3:  # an array of another length (a tuple's length is checked when compiled)
                raise TypeError("the control law returned other than three wheel inputs")
            out[0] = u[0]
            out[1] = u[1]
            out[2] = u[2]
    else:
        def adapter(t, q, dq, q0, dq0, ddq0, gains, out):
            u = law(t, q, dq, (q0, dq0, ddq0))
            if len(u) != 3:  # an array of another length (a tuple's length is checked when compiled)
                raise TypeError("the control law returned other than three wheel inputs")
            out[0] = u[0]
            out[1] = u[1]
            out[2] = u[2]

    function = numba.njit(LAW_SIGNATURE, error_model="numpy")(adapter)
    _ADAPTERS[key] = (law, function)
    return function

"""The compiled integrator under a user's law, compiled once for every law.

A law ``law(t, q, dq, (q0, dq0, ddq0)) -> U`` compiled with ``numba.njit`` reaches the integrator
as a first-class function: :func:`law_function` compiles a small adapter for it with the fixed
signature :data:`LAW_SIGNATURE` (the law's three inputs written into ``out``), and the entry points
here take that function as their first argument, typed :data:`LAW_TYPE`. Their explicit signatures
make numba compile them once, into its cache, for every law: a new law costs the compilation of
its adapter (the law itself inlined into it), not of the integrator.

Every run has a ``gains`` row of ``LAW_SLOTS`` floats of its own: the reference handed to the law
(``LAW_REF``: q0, dq0, ddq0), copies of q and dq (``LAW_Q``, ``LAW_DQ``: a write into them cannot
reach the integrator's state), the law's output (``LAW_U``), and the record of its first non-finite
output (a flag ``LAW_FAILED``, the time ``LAW_T``, the state ``LAW_AT_Q``, ``LAW_AT_DQ`` and what it
returned, ``LAW_AT_U``). Once the flag is set the right-hand side is NaN, so the run stops within a
few rejected steps, and ``simulation.py`` reports it as ``LAW_OUTPUT``.
"""
from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import register_jitable

from . import _kernels
from . import _compiled
from ._compiled import integrator_core

LAW_REF, LAW_Q, LAW_DQ, LAW_U = 0, 9, 12, 15
LAW_FAILED, LAW_T, LAW_AT_Q, LAW_AT_DQ, LAW_AT_U = 18, 19, 20, 23, 26
LAW_SLOTS = 29

_VECTOR = types.Array(types.float64, 1, "A")
#: ``adapter(t, q, dq, q0, dq0, ddq0, out)``: the law at ``t``, writing its inputs into ``out``.
LAW_SIGNATURE = types.void(types.float64, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR, _VECTOR)
LAW_TYPE = types.FunctionType(LAW_SIGNATURE)

_C1 = types.Array(types.float64, 1, "C")
_C2 = types.Array(types.float64, 2, "C")
_C3 = types.Array(types.float64, 3, "C")
_F = types.float64
_I = types.int64


@register_jitable
def _law_rhs(t, y, loop, ref, kind, gains, out, law):
    """The closed loop under the law ``law`` (an adapter of :data:`LAW_TYPE`), checked."""
    if gains[LAW_FAILED] != 0.0:
        for i in range(_kernels.N_AUG):
            out[i] = np.nan
        return
    r1, r2, r3 = _kernels.reference_at(t, ref)
    gains[LAW_REF] = r1[0]
    gains[LAW_REF + 1] = r2[0]
    gains[LAW_REF + 2] = r3[0]
    gains[LAW_REF + 3] = r1[1]
    gains[LAW_REF + 4] = r2[1]
    gains[LAW_REF + 5] = r3[1]
    gains[LAW_REF + 6] = r1[2]
    gains[LAW_REF + 7] = r2[2]
    gains[LAW_REF + 8] = r3[2]
    for i in range(3):
        gains[LAW_Q + i] = y[i]
        gains[LAW_DQ + i] = y[3 + i]
    law(t, gains[LAW_Q:LAW_Q + 3], gains[LAW_DQ:LAW_DQ + 3], gains[LAW_REF:LAW_REF + 3],
        gains[LAW_REF + 3:LAW_REF + 6], gains[LAW_REF + 6:LAW_REF + 9], gains[LAW_U:LAW_U + 3])
    u1 = gains[LAW_U]
    u2 = gains[LAW_U + 1]
    u3 = gains[LAW_U + 2]
    if not (np.isfinite(u1) and np.isfinite(u2) and np.isfinite(u3)):
        gains[LAW_FAILED] = 1.0
        gains[LAW_T] = t
        for i in range(3):
            gains[LAW_AT_Q + i] = y[i]
            gains[LAW_AT_DQ + i] = y[3 + i]
            gains[LAW_AT_U + i] = gains[LAW_U + i]
        for i in range(_kernels.N_AUG):
            out[i] = np.nan
        return
    d = _kernels.driven_derivative(y[0], y[1], y[2], y[3], y[4], y[5], r1, r2, r3, u1, u2, u3, loop)
    for i in range(_kernels.N_AUG):
        out[i] = d[i]


_law_core = integrator_core(_law_rhs)


@numba.njit(cache=True, error_model="numpy")
def integrate_one(law, y0, t0, tf, rtol, atol, max_step, t_eval, y_eval, par, ref, kind, gains,
                  settle_tol, settle_period, max_steps, blowup, stats):
    """One trajectory under ``law`` (``_compiled.integrate_one`` with its right-hand side)."""
    _law_core(law, y0, t0, tf, rtol, atol, max_step, t_eval, y_eval, par, ref, kind, gains,
                    settle_tol, settle_period, max_steps, blowup, stats)


@numba.njit(cache=True, parallel=True, error_model="numpy")
def integrate_batch(law, Y, t0, tf, rtol, atol, max_step, t_eval, Y_eval, PAR, ref, kind, GAINS,
                    settle_tol, settle_period, max_steps, blowup, STATS):
    """Every row of ``Y`` under ``law``, in parallel (``_compiled.integrate_batch``)."""
    for k in numba.prange(Y.shape[0]):
        _law_core(law, Y[k], t0, tf, rtol, atol, max_step, t_eval, Y_eval[k], PAR[k], ref,
                        kind, GAINS[k], settle_tol, settle_period, max_steps, blowup, STATS[k])


@numba.njit(cache=True, error_model="numpy")
def on_grid(law, t, q, dq, q0, dq0, ddq0, out):
    """``law`` at every row: ``out[k] = U(t[k], q[k], dq[k], (q0[k], dq0[k], ddq0[k]))``."""
    for k in range(t.size):
        law(t[k], q[k], dq[k], q0[k], dq0[k], ddq0[k], out[k])


# Each entry point has one signature, with the law as a LAW_TYPE: compiled (or loaded from the
# cache) when first used, after the cache of an older integrator was dropped, and then closed to
# further compilation, so that every law is converted to that type instead of compiling anew.
_SIGNATURES = {
    integrate_one: types.void(LAW_TYPE, _C1, _F, _F, _F, _F, _F, _C1, _C2, _C1, _C1, _I, _C1, _F, _F, _I, _F, _C1),
    integrate_batch: types.void(LAW_TYPE, _C2, _F, _F, _F, _F, _F, _C1, _C3, _C2, _C1, _I, _C2, _F, _F, _I, _F, _C2),
    on_grid: types.void(LAW_TYPE, _C1, _C2, _C2, _C2, _C2, _C2, _C2),
}
_compiled._drop_cache_of_older_kernels(globals(), sources=(_compiled,), stamp_name="omnitrack-law-kernels")


def entry(function):
    """The entry point ``function`` (one of :data:`_SIGNATURES`), compiled for its signature."""
    if not function.signatures:
        function.compile(_SIGNATURES[function])
        function.disable_compile()
    return function


_ADAPTERS: dict = {}


def law_function(law):
    """The adapter of the compiled law ``law`` (a numba dispatcher), of :data:`LAW_TYPE`: compiled
    once per law and process (the law inlined into it), kept while the law lives."""
    found = _ADAPTERS.get(id(law))
    if found is not None and found[0] is law:
        return found[1]

    def adapter(t, q, dq, q0, dq0, ddq0, out):
        u = law(t, q, dq, (q0, dq0, ddq0))
        out[0] = u[0]
        out[1] = u[1]
        out[2] = u[2]

    function = numba.njit(LAW_SIGNATURE, error_model="numpy")(adapter)
    _ADAPTERS[id(law)] = (law, function)
    return function

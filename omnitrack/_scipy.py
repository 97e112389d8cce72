"""scipy's DOP853 for the runs the compiled integrator does not take: a CallableReference or a Python law.

The runs are stepped here, so that the step limit holds and a failing run does not stop the others.
The runs still going share one step sequence (one vectorized right-hand side). When a step leaves
some runs non-finite or past the blow-up bound, those runs stop there and the rest go on from that
time; when scipy cannot take a step at all, the runs go on one by one from the last accepted step;
when the group reaches the step limit (a limit per run), each run starts over alone. So only the
runs at fault fail. The statuses and the settling times follow the compiled integrator's rules
(``_compiled.integrate``), the settling crossing found by the same search
(``_kernels.settling_crossing``) on scipy's dense output, whose interpolant is the same. Two things
differ: scipy does not report rejected steps (``ST_NREJECTED`` stays 0), and a blow-up is dated where
the state crosses the bound inside the step (the compiled integrator dates it at the step's end).
"""
from __future__ import annotations

import numpy as np

from . import _kernels
from ._layout import (BLOWUP, G_VARIANT, LAW_OUTPUT, LOOP_BOUND, LOOP_MODEL, LOOP_PLANT, MAX_STEPS, N_AUG, N_GAINS,
                      N_STATE, NONFINITE, OK, P_A, ST_NFEV, ST_NSTEPS, ST_STATUS, ST_T_END, ST_T_SETTLE,
                      ST_T_SETTLE_MODULO, STATE, STEP_TOO_SMALL, Y_DQ, Y_Q)
from .controllers import LawFailure, read_only

_SETTLE_SLOTS = (ST_T_SETTLE, ST_T_SETTLE_MODULO)


def reference_error2(t, q1, q2, q3, reference, period):
    """``||e||^2`` of the pose ``(q1, q2, q3)`` (floats or arrays) at time ``t`` against ``reference``
    (``_kernels.settle_error_norm2``; ``_compiled.error_norm2`` on a reference vector)."""
    r = reference.evaluate(t)[0]
    return _kernels.settle_error_norm2(q1 - r[0], q2 - r[1], q3 - r[2], period)


def closed_loop_rhs(loop, gains, reference, kind):
    """The vectorized closed-loop right-hand side of built-in controllers, one run per row of
    ``loop`` and ``gains`` (one input bound, one reading of (4.10) and one wheel distance of the
    plant and of the controller for all: they select branches of the kernel; see
    :meth:`ScipyRuns._alike`)."""
    n = loop.shape[0]
    loop_t = [loop[:, i] for i in range(LOOP_BOUND)] + [float(loop[0, LOOP_BOUND])]
    for slot in (LOOP_PLANT + P_A, LOOP_MODEL + P_A):  # a branch of the kernel compares them
        loop_t[slot] = float(loop[0, slot])
    gains_t = [gains[:, i] for i in range(N_GAINS)]
    gains_t[G_VARIANT] = gains[0, G_VARIANT]

    def rhs(t, flat):
        s = flat.reshape(n, N_AUG)
        rows = _kernels.axis_triples(*reference.evaluate(t))
        d = _kernels.closed_loop_derivative(*(s[:, i] for i in range(Y_Q, Y_Q + N_STATE)), *rows, loop_t, kind, gains_t)
        return np.stack(np.broadcast_arrays(*d), axis=-1).ravel()

    return rhs


def law_rhs(loop, reference, laws):
    """The closed-loop right-hand side of the runs of ``loop`` under the user's ``laws`` (one per run,
    one law or one function with each run's gains; called once per
    run and evaluation, on read-only copies of the state and the reference, so that not even a law
    that makes them writable again reaches the integrator's state; a
    :class:`~omnitrack.controllers.LawFailure` it raises carries the run's place in the group as
    ``run``)."""
    n = loop.shape[0]

    def inputs(t, s):
        ref = tuple(read_only(v) for v in reference.evaluate(t))
        U = np.empty((s.shape[0], 3))
        for k in range(s.shape[0]):
            try:
                U[k] = laws[k].evaluate(t, read_only(s[k, Y_Q:Y_Q + 3]), read_only(s[k, Y_DQ:Y_DQ + 3]), ref)
            except LawFailure as exc:
                exc.run = k
                raise
        return ref, U

    if n == 1:  # one run: plain floats, several times faster than arrays of one element
        loop_1 = [float(v) for v in loop[0]]

        def rhs_one(t, y):
            ref, U = inputs(t, y[None, :])
            rows = tuple((float(ref[0][i]), float(ref[1][i]), float(ref[2][i])) for i in range(3))
            return np.array(_kernels.driven_derivative(*(float(v) for v in y[STATE]), *rows,
                                                       float(U[0, 0]), float(U[0, 1]), float(U[0, 2]), loop_1))

        return rhs_one
    loop_t = [loop[:, i] for i in range(LOOP_BOUND)] + [float(loop[0, LOOP_BOUND])]

    def rhs(t, flat):
        s = flat.reshape(n, N_AUG)
        ref, U = inputs(t, s)
        rows = _kernels.axis_triples(*ref)
        d = _kernels.driven_derivative(*(s[:, i] for i in range(Y_Q, Y_Q + N_STATE)), *rows, U[:, 0], U[:, 1], U[:, 2], loop_t)
        return np.stack(np.broadcast_arrays(*d), axis=-1).ravel()

    return rhs


class ScipyRuns:
    """The runs of one ``simulate`` call on scipy's DOP853 (see the module docstring).

    ``problem`` is the call's ``simulation._Problem``; ``y`` (N, 11) holds the initial states and
    gets the final ones, ``y_eval`` (N, n_eval, 11, NaN-filled) the states on the output grid and
    ``stats`` (N, 7) the runs' statistics, laid out as the compiled integrator's.
    """

    def __init__(self, problem, y, y_eval, stats):
        self.problem = problem
        self.y, self.y_eval, self.stats = y, y_eval, stats
        self.y_start = y.copy()
        self.above = np.zeros((y.shape[0], 2), bool)  # ||e|| at or above the tolerance (plain, modulo)
        self.details: dict = {}  # run -> what its law returned where, for the runs it stopped

    def run(self) -> dict:
        """Integrate every run to the end or to its failure; returns :attr:`details`."""
        p, stats = self.problem, self.stats
        everyone = np.arange(self.y.shape[0])
        stats[:] = 0.0
        with np.errstate(over="ignore", invalid="ignore"):  # a start past the bound fails below
            self._start(everyone)
        stats[np.max(np.abs(self.y[:, STATE]), axis=1) > p.blowup, ST_STATUS] = BLOWUP
        going = np.flatnonzero(stats[:, ST_STATUS] == OK)
        pending = [(group, 0.0) for group in self._alike(going)] if going.size and p.t_final > 0.0 else []
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # failures get a status
            while pending:
                group, t0 = pending.pop()
                pending += self._integrate(group, t0)
        return self.details

    def _alike(self, runs):
        """``runs`` in groups that one vectorized right-hand side can take: for built-in controllers,
        one group per pair of wheel distances (the plant's and the controller's), which select a
        branch of the kernel; under a law, all of them."""
        if self.problem.law is not None:
            return [runs]
        loop = self.problem.loop
        pairs = loop[runs][:, [LOOP_PLANT + P_A, LOOP_MODEL + P_A]]
        return [runs[np.all(pairs == pair, axis=1)] for pair in np.unique(pairs, axis=0)]

    def _start(self, group):
        """Put the runs ``group`` at their initial states at t = 0, with nothing recorded after it."""
        p = self.problem
        self.y[group] = self.y_start[group]
        self.stats[group, ST_NSTEPS] = 0
        self.y_eval[np.ix_(group, np.flatnonzero(p.t_eval > 0.0))] = np.nan
        self.y_eval[np.ix_(group, np.flatnonzero(p.t_eval == 0.0))] = self.y[group, None, :]
        self.above[group] = self._flags(0.0, self.y[group])
        self.stats[group, ST_T_SETTLE] = np.where(self.above[group, 0], 0.0, -1.0)
        self.stats[group, ST_T_SETTLE_MODULO] = np.where(self.above[group, 1], 0.0, -1.0)

    def _flags(self, t, states):
        """Whether ``||e||`` of each of ``states`` is at or above the tolerance at ``t``: (N, 2), plain
        and modulo the settling period (False without one)."""
        p = self.problem
        q = states[:, Y_Q:Y_Q + 3]
        tol2 = p.settle_tol * p.settle_tol
        flags = np.zeros((q.shape[0], 2), bool)
        flags[:, 0] = reference_error2(t, q[:, 0], q[:, 1], q[:, 2], p.reference, 0.0) >= tol2
        if p.period > 0.0:
            flags[:, 1] = reference_error2(t, q[:, 0], q[:, 1], q[:, 2], p.reference, p.period) >= tol2
        return flags

    def _integrate(self, group, t0):
        """Integrate the runs ``group`` from ``t0`` (None: each starts over from t = 0); returns the
        groups still to integrate, with their start times."""
        from scipy.integrate import DOP853

        p = self.problem
        if t0 is None:
            t0 = 0.0
            self._start(group)
        if p.law is None:
            rhs = closed_loop_rhs(p.loop[group], p.gains[group], p.reference, p.kind)
        else:
            rhs = law_rhs(p.loop[group], p.reference, [p.controllers[k] for k in np.arange(len(p.controllers))[group]])
        try:  # the solver evaluates the right-hand side at t0 to choose its first step
            solver = DOP853(rhs, t0, self.y[group].ravel(), p.t_final, rtol=p.rtol, atol=p.atol,
                            max_step=p.max_step)
        except LawFailure as failure:
            return self._law_failed(failure, group, t0)
        rest = self._advance(solver, group)
        self.stats[group, ST_NFEV] += solver.nfev
        return rest

    def _advance(self, solver, group):
        """Step ``solver`` (the runs ``group``) until it finishes or some run fails."""
        stats = self.stats
        while solver.status == "running":
            if stats[group[0], ST_NSTEPS] >= self.problem.max_steps:
                if group.size > 1:
                    # the limit is per run, and the runs of a group share the steps the most demanding
                    # of them needs: each starts over alone, so only a run that needs more fails
                    return [(np.array([k]), None) for k in group[::-1]]
                stats[group, ST_STATUS] = MAX_STEPS
                return []
            t_old = solver.t
            try:
                solver.step()
            except LawFailure as failure:
                return self._law_failed(failure, group, t_old)
            if solver.status == "failed":
                if group.size > 1:  # find the run at fault: go on one by one from the last good step
                    return [(np.array([k]), t_old) for k in group[::-1]]
                stats[group, ST_STATUS] = NONFINITE if not np.all(np.isfinite(solver.y)) else STEP_TOO_SMALL
                return []
            stats[group, ST_NSTEPS] += 1
            good = self._record(solver, group, t_old)
            if not good.all():
                rest = group[good]
                return [(rest, solver.t)] if rest.size and solver.t < self.problem.t_final else []
        return []

    def _record(self, solver, group, t_old):
        """Record the step ``(t_old, solver.t]`` of the runs ``group``: their states, outputs, settling
        and failures; returns which of them are still good (finite and within the bound)."""
        p, stats = self.problem, self.stats
        state = solver.y.reshape(-1, N_AUG)
        non_finite = ~np.all(np.isfinite(state[:, STATE]), axis=1)
        past_bound = ~non_finite & (np.max(np.abs(state[:, STATE]), axis=1) > p.blowup)
        good = ~(non_finite | past_bound)
        dense = solver.dense_output()
        inside = np.flatnonzero((p.t_eval > t_old) & (p.t_eval <= solver.t))
        if inside.size and good.any():
            values = dense(p.t_eval[inside]).T.reshape(inside.size, group.size, N_AUG)
            self.y_eval[np.ix_(group[good], inside)] = values[:, good, :].transpose(1, 0, 2)
        self._settle(dense, group, good, state)
        self.y[group[good]] = state[good]
        stats[group, ST_T_END] = solver.t
        stats[group[non_finite], ST_STATUS] = NONFINITE
        stats[group[past_bound], ST_STATUS] = BLOWUP
        for k in np.flatnonzero(past_bound):
            stats[group[k], ST_T_END] = _bound_crossing(dense, k, p.blowup)
        return good

    def _settle(self, dense, group, good, state):
        """Update the settling times of the good runs of ``group`` after the step of ``dense``: a
        crossing below the tolerance is located on the dense output, a step that ends above it moves
        the settling time to its end (as ``_compiled.integrate`` and ``_compiled._crossings`` do)."""
        p = self.problem
        now = self._flags(dense.t, state)
        tol2 = p.settle_tol * p.settle_tol
        for j, (slot, period) in enumerate(zip(_SETTLE_SLOTS, (0.0, p.period))):
            for k in np.flatnonzero(good & self.above[group, j] & ~now[:, j]):
                columns = slice(k * N_AUG, (k + 1) * N_AUG)
                self.stats[group[k], slot] = _kernels.settling_crossing(
                    reference_error2, dense.t_old, dense.h, dense.y_old[columns], dense.F[:, columns],
                    p.reference, period, tol2)
            self.stats[group[good & now[:, j]], slot] = dense.t
        self.above[group[good]] = now[good]

    def _law_failed(self, failure, group, t_restart):
        """Record the run of ``group`` whose law returned non-finite inputs (``failure.run``) as failed;
        the others go on from ``t_restart``. A law that raised is not a run's failure: it propagates."""
        if not failure.output:
            raise failure
        k = group[failure.run]
        self.stats[k, ST_STATUS] = LAW_OUTPUT
        self.stats[k, ST_T_END] = failure.t
        self.details[int(k)] = failure.text
        rest = group[group != k]
        return [(rest, t_restart)] if rest.size else []


def _bound_crossing(dense, k, blowup):
    """The time in the step of ``dense`` at which run ``k`` reaches ``blowup`` in magnitude."""
    from scipy.optimize import brentq

    def excess(t):
        return np.max(np.abs(dense(t).reshape(-1, N_AUG)[k, STATE])) - blowup

    return float(brentq(excess, dense.t_old, dense.t, xtol=1e-12)) if excess(dense.t_old) < 0 else float(dense.t_old)

r"""Closed-loop simulation of the robot (2.6) under one of the controllers.

:func:`simulate` is the one entry point. It integrates the augmented state

.. math::

    \big(q,\; \dot q,\; \textstyle\int_0^t \|U\|^2,\; \int_0^t \|e\|^2,\; \int_0^t \|\dot e\|^2,\;
    \int_0^t \|P^{-1}U^{(0)}\|^2,\; \int_0^t \|P^{-1}(U^{(1)}+U^{(2)})\|^2\big),

so the performance indices of section 4,

.. math::

    \mathrm{ISI} = \int_0^T \|U(t)\|^2 dt, \qquad
    \mathrm{RMSE}(x) = \Big(\frac1T \int_0^T \|x(t)\|^2 dt\Big)^{1/2},

are integrated to the solver's tolerance rather than summed afterwards. With a
:class:`~omnitrack.reference.HarmonicReference` (the paper's ellipse among them) or a
:class:`~omnitrack.reference.SampledReference`, and a built-in controller or a law compiled with
numba, the compiled DOP853 of ``_compiled.py`` runs; with a
:class:`~omnitrack.reference.CallableReference` or a Python law, scipy's DOP853 runs the same
equations. Both keep ``max_steps`` per run and, in a batch, let a run fail without stopping
the others; the compiled path gives every run its own steps, the scipy path lets the runs share
one step sequence (one vectorized right-hand side) and splits them up when one fails.
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

import sys

from . import _kernels
from ._validation import DEFAULT_MEMORY_SHARE, check_memory, integer, memory_share as _memory_share, positive_float, states
from .controllers import ControlLaw, ControlParts, LawFailure, read_only
from .parameters import RobotParameters
from .reference import CallableReference, HarmonicReference, SampledReference

__all__ = ["simulate", "SimulationResult", "BatchResult", "SolverStats", "SimulationError",
           "DEFAULT_RTOL", "DEFAULT_ATOL", "DEFAULT_BLOWUP", "DEFAULT_MAX_STEPS", "DEFAULT_MAX_STEPS_SCIPY"]

#: Default tolerances. They converge ISI, RMSE(e) and RMSE(e') of the paper's set-ups to about
#: 9 significant digits (``tests/core/test_simulation.py`` checks at least 6 against 1e-12).
DEFAULT_RTOL = 1e-10
DEFAULT_ATOL = 1e-10
#: Default blow-up bound: a state component past it in magnitude ends the run.
DEFAULT_BLOWUP = 1e12
#: Default step limits per run: in the compiled integrator, and in scipy's DOP853 (a Python law or a
#: CallableReference), whose steps under a Python law take about a millisecond each.
DEFAULT_MAX_STEPS = 10_000_000
DEFAULT_MAX_STEPS_SCIPY = 10_000

_OK, _STEP_TOO_SMALL, _NONFINITE, _BLOWUP, _MAX_STEPS = (_kernels.OK, _kernels.STEP_TOO_SMALL, _kernels.NONFINITE,
                                                        _kernels.BLOWUP, _kernels.MAX_STEPS)
_LAW_OUTPUT = _kernels.LAW_OUTPUT
_STATUS_TEXT = {
    _STEP_TOO_SMALL: "the step size fell below 10 ulp of t (the solution varies too fast to follow)",
    _NONFINITE: "the state became non-finite (NaN or inf)",
    _BLOWUP: "the state exceeded the blow-up bound `blowup` in magnitude",
    _MAX_STEPS: "the step limit `max_steps` was reached",
    _LAW_OUTPUT: "the control law returned non-finite inputs (NaN or inf)",
}
_I_ISI, _I_E, _I_DE, _I_FF, _I_STAB = range(6, 11)
# Bytes an output time costs: in a batch, its augmented state; in one run also the reference on
# the grid (9 floats), the errors (6) and, when read, the inputs U0, U1, U2, U and P^-1 (21).
_GRID_BYTES = 8 * _kernels.N_AUG
_GRID_BYTES_ONE = _GRID_BYTES + 8 * (9 + 6 + 21)


class SimulationError(RuntimeError):
    """The integration failed: the message says what happened and at which time."""


@dataclasses.dataclass(frozen=True)
class SolverStats:
    """What the integrator did: backend, tolerances, evaluations, steps and its final message."""

    backend: str
    rtol: float
    atol: float
    nfev: int
    nsteps: int
    nrejected: int
    message: str


def _pandas(method: str):
    """pandas, which ``to_frame`` needs and the core does not depend on."""
    try:
        import pandas
    except ModuleNotFoundError:
        raise ModuleNotFoundError(f"`{method}` needs pandas (pip install pandas, or omnitrack[book]).") from None
    return pandas


def _summary(result, **extra) -> dict:
    """The final values and indices of a run (a :class:`SimulationResult` or a sampled run) as plain
    Python numbers, in the order the CLI prints them, with ``extra`` after the indices."""
    head = {
        "controller": result.controller.describe(),
        "t_final": result.t_final,
        "q_final": result.q_final.tolist(), "dq_final": result.dq_final.tolist(),
        "e_final": result.e_final.tolist(), "de_final": result.de_final.tolist(),
        "isi": result.isi, "rmse_e": result.rmse_e, "rmse_de": result.rmse_de,
    }
    keys = [k for k in extra if k in ("isi_feedforward", "isi_stabilizing")]
    head.update({k: extra.pop(k) for k in keys})
    head.update({
        "t_settle": result.t_settle if np.isfinite(result.t_settle) else None,
        "settle_tol": result.settle_tol,
        "h": result.params.h,
        "input_limit": result.input_limit if np.isfinite(result.input_limit) else None,
    })
    head.update(extra)
    return head


def _same(a, b) -> bool:
    """Whether two values of a result are the same: arrays of one shape and dtype, element by element
    (NaN equal to NaN), floats likewise, sequences and dicts item by item, anything else by ``==``."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape
                and a.dtype == b.dtype and bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    return bool(a == b)


class _Value:
    """Results are values: equal when every field is the same (:func:`_same`), and pickled whole."""

    __hash__ = None  # they hold arrays

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self)
                   if f.compare)


@dataclasses.dataclass(frozen=True, eq=False)
class SimulationResult(_Value):
    """One closed-loop run, on the output grid ``t`` (dense output of the integrator).

    The indices (``isi``, ``rmse_e``, ``rmse_de``, ...) and the final values come from the
    integrated state at ``t_final``; the inputs ``controls`` are recomputed on the grid from the
    controller, as python-control does, when first read (a run read only for its indices or
    states does not pay for them).

    Attributes
    ----------
    controller_params : RobotParameters
        The parameters the controller's feedforward used (the plant's unless told otherwise).
    input_limit : float
        Bound on each wheel input (``inf``: none); see :attr:`U_applied`.
    t : ndarray, shape (n,)
    q, dq, e, de : ndarray, shape (n, 3)
        State, its rate, and the tracking errors ``q - q0(t)``, ``q' - q0'(t)``.
    running : ndarray, shape (n, 5)
        Running integrals of ``||U||^2, ||e||^2, ||e'||^2, ||P^-1 U0||^2, ||P^-1 (U1+U2)||^2``.
    q_final, dq_final, e_final, de_final : ndarray, shape (3,)
    isi, rmse_e, rmse_de : float
        The indices of section 4 over ``[0, t_final]``.
    isi_feedforward, isi_stabilizing : float
        ISI of the feedforward inputs alone and of the stabilizing inputs alone (the ISI of
        their sum is not the sum of these: a cross term remains).
    t_settle : float
        Time after which ``||e||`` stays below ``settle_tol``: the last time it falls below,
        located on the step's dense output (``0`` if it never was above, ``inf`` if it is above at
        ``t_final``). ``||e||`` is compared with the tolerance at the integrator's steps, so an
        excursion above it between two steps goes unseen.
    t_settle_modulo : float or None
        With ``settle_period``: the same for the error whose angle is reduced to
        ``[-P/2, P/2)`` modulo ``P = settle_period``, the settling onto the nearest
        ``e = (0, 0, kP)``. ``None`` without it.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    e: np.ndarray
    de: np.ndarray
    _controls: object = dataclasses.field(repr=False, compare=False)  # ControlParts, or how to compute them
    running: np.ndarray
    q_final: np.ndarray
    dq_final: np.ndarray
    e_final: np.ndarray
    de_final: np.ndarray
    isi: float
    rmse_e: float
    rmse_de: float
    isi_feedforward: float
    isi_stabilizing: float
    t_settle: float
    settle_tol: float
    t_settle_modulo: float | None
    settle_period: float | None
    t_final: float
    params: RobotParameters
    controller_params: RobotParameters
    input_limit: float
    controller: object
    reference: object
    stats: SolverStats

    def __eq__(self, other):
        same = _Value.__eq__(self, other)
        return same if same is not True else _same(self.controls, other.controls)

    def __getstate__(self):
        """The run with its inputs computed, so that an unpickled result does not evaluate its law
        again (a user's law is pickled by reference, as functions are: one defined with ``def`` at
        the top level of a module)."""
        return dict(self.__dict__, _controls=self.controls)

    @property
    def controls(self) -> ControlParts:
        """``U0``, ``U1``, ``U2`` and the wheel inputs ``controls.U`` on the grid, a
        :class:`~omnitrack.controllers.ControlParts` computed on first access and then kept."""
        parts = self._controls
        if not isinstance(parts, ControlParts):
            parts = parts()
            object.__setattr__(self, "_controls", parts)
        return parts

    @property
    def U(self) -> np.ndarray:
        """Wheel inputs the controller commands, :math:`U = P^{-1}(U^{(0)}+U^{(1)}+U^{(2)})`, shape (n, 3)."""
        return self.controls.U

    @property
    def U_applied(self) -> np.ndarray:
        """Wheel inputs the plant receives: ``U`` limited to ``input_limit`` (equal to ``U`` without one)."""
        return np.clip(self.controls.U, -self.input_limit, self.input_limit)

    def to_frame(self):
        """The run on its output grid as a pandas DataFrame, one row per time.

        Columns: ``t`` (s); ``q1, q2, q3`` (m, m, rad) and their rates ``dq1, dq2, dq3``; the
        errors ``e1, e2, e3`` and ``de1, de2, de3``; the commanded wheel inputs ``U1, U2, U3``
        (N) and, under an input bound, the applied ones ``U1_applied, ...``.

        Examples
        --------
        >>> from omnitrack import BoundedController, simulate
        >>> res = simulate(BoundedController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 1.0, n_points=3)
        >>> list(res.to_frame().columns[:4]), len(res.to_frame())
        (['t', 'q1', 'q2', 'q3'], 3)
        """
        pd = _pandas("to_frame")
        columns = {"t": self.t}
        for name, values in (("q", self.q), ("dq", self.dq), ("e", self.e), ("de", self.de), ("U", self.U)):
            columns.update({f"{name}{j + 1}": values[:, j] for j in range(3)})
        if np.isfinite(self.input_limit):
            columns.update({f"U{j + 1}_applied": self.U_applied[:, j] for j in range(3)})
        return pd.DataFrame(columns)

    def summary(self) -> dict:
        """The final values and indices as plain Python numbers (what the CLI prints)."""
        return _summary(self, isi_feedforward=self.isi_feedforward, isi_stabilizing=self.isi_stabilizing,
                        solver=dataclasses.asdict(self.stats))


@dataclasses.dataclass(frozen=True, eq=False)
class BatchResult(_Value):
    """N closed-loop runs from N initial conditions, integrated in one call.

    Every array has the batch as its first axis. A run that failed (``status != 0``, see
    ``messages``) has NaN in its indices and final values; ``ok`` masks the runs that reached
    ``t_final``. ``y`` holds the augmented states on the grid ``t`` when one was requested.
    ``t_settle`` and ``t_settle_modulo`` are those of :class:`SimulationResult`, one per run.
    """

    q_initial: np.ndarray
    dq_initial: np.ndarray
    q_final: np.ndarray
    dq_final: np.ndarray
    e_final: np.ndarray
    de_final: np.ndarray
    isi: np.ndarray
    rmse_e: np.ndarray
    rmse_de: np.ndarray
    isi_feedforward: np.ndarray
    isi_stabilizing: np.ndarray
    t_settle: np.ndarray
    settle_tol: float
    t_settle_modulo: np.ndarray | None
    settle_period: float | None
    status: np.ndarray
    t_end: np.ndarray
    nfev: np.ndarray
    nsteps: np.ndarray
    nrejected: np.ndarray
    t: np.ndarray
    y: np.ndarray | None
    t_final: float
    params: object
    controller_params: object
    input_limit: np.ndarray
    controller: object
    reference: object
    backend: str
    rtol: float
    atol: float

    @property
    def ok(self) -> np.ndarray:
        """Runs that reached ``t_final`` without a solver failure."""
        return self.status == _OK

    @property
    def settled(self) -> np.ndarray:
        """Runs whose error stays below ``settle_tol`` from some time on (``t_settle`` finite)."""
        return self.ok & np.isfinite(self.t_settle)

    @property
    def messages(self) -> list:
        """One line per run: ``"ok"`` or what failed and when."""
        return ["ok" if s == _OK else f"{_STATUS_TEXT[int(s)]} at t = {te:.6g} s"
                for s, te in zip(self.status, self.t_end)]

    def __len__(self) -> int:
        return self.q_initial.shape[0]

    def to_frame(self):
        """The batch as a pandas DataFrame, one row per run.

        Columns: the initial state ``q1_initial, q2_initial, q3_initial, dq1_initial, ...``; the
        indices ``isi, rmse_e, rmse_de, isi_feedforward, isi_stabilizing``; ``t_settle`` (s,
        ``inf`` if not settled; with ``settle_period`` also ``t_settle_modulo``); ``status`` (0 for
        a run that reached ``t_final``) and ``message``
        (``"ok"`` or what failed and when). A failed run has NaN indices.

        Examples
        --------
        >>> import numpy as np
        >>> from omnitrack import BoundedController, simulate
        >>> batch = simulate(BoundedController((32, 32, 1.5)), np.array([[101, -98, -2.21], [50, 50, 0.0]]),
        ...                  (0, 0, 0), 5.0)
        >>> frame = batch.to_frame()
        >>> frame.shape, list(frame["message"])
        ((2, 14), ['ok', 'ok'])
        """
        pd = _pandas("to_frame")
        columns = {}
        for name, values in (("q", self.q_initial), ("dq", self.dq_initial)):
            columns.update({f"{name}{j + 1}_initial": values[:, j] for j in range(3)})
        for name in ("isi", "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing", "t_settle", "status"):
            columns[name] = getattr(self, name)
        if self.t_settle_modulo is not None:
            columns["t_settle_modulo"] = self.t_settle_modulo
        columns["message"] = self.messages
        return pd.DataFrame(columns)


# --------------------------------------------------------------------------- input checking
def _check_tolerances(rtol, atol):
    rtol = positive_float(rtol, "rtol")
    atol = positive_float(atol, "atol")
    if rtol < 100 * np.finfo(float).eps:
        raise ValueError(f"`rtol` must be at least 100 * machine epsilon (2.2e-14), got {rtol!r}.")
    if rtol >= 1.0:
        raise ValueError(f"`rtol` must be below 1 (a relative error of 100 % or more accepts any step), got {rtol!r}.")
    return rtol, atol


def _check_t_eval(t_eval, n_points, t_final, default_points, n_runs, bytes_per_time, share):
    """The output grid, refused before it is allocated when ``n_runs * bytes_per_time`` times its
    size exceeds ``share`` of the machine's memory."""
    if t_eval is not None and n_points is not None:
        raise ValueError("give either `t_eval` or `n_points`, not both.")
    bytes_per_time *= n_runs
    runs = f" for {n_runs:,} runs" if n_runs > 1 else ""
    if t_eval is None:
        n = default_points if n_points is None else n_points
        n = integer(n, "n_points", 0)
        check_memory(n * bytes_per_time, share, f"`n_points` = {n:,} output times{runs}",
                     "ask for fewer output times")
        return np.linspace(0.0, t_final, int(n)) if n >= 2 else np.array([t_final] * int(n))
    try:
        t_eval = np.asarray(t_eval, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"`t_eval` must be a sequence of real numbers, got {t_eval!r}.") from None
    check_memory(t_eval.size * bytes_per_time, share, f"`t_eval` of {t_eval.size:,} output times{runs}",
                 "ask for fewer output times")
    if t_eval.ndim != 1:
        raise ValueError(f"`t_eval` must be one-dimensional, got shape {t_eval.shape}.")
    if not np.all(np.isfinite(t_eval)):
        raise ValueError("`t_eval` must be finite.")
    if np.any(np.diff(t_eval) < 0):
        raise ValueError("Values in `t_eval` must be sorted in increasing order.")
    if t_eval.size and (t_eval[0] < 0 or t_eval[-1] > t_final):
        raise ValueError("Values in `t_eval` are not within [0, `t_final`].")
    return t_eval


def _as_list(value, n, name, types):
    if isinstance(value, types):
        return [value] * n, False
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != n:
            raise ValueError(f"`{name}` has {len(value)} entries but there are {n} initial conditions.")
        for item in value:
            if not isinstance(item, types):
                raise TypeError(f"every entry of `{name}` must be a {types[0].__name__}, got {item!r}.")
        return list(value), True
    raise TypeError(f"`{name}` must be a {types[0].__name__} or a sequence of them, got {value!r}.")


def _check_limits(input_limit, n, batch):
    if input_limit is None:
        return np.full(n, np.inf)
    try:
        values = np.atleast_1d(np.asarray(input_limit, dtype=float)) if not isinstance(input_limit, str) else None
    except (TypeError, ValueError):
        values = None
    if values is None or values.ndim != 1 or values.size not in (1, n):
        raise ValueError(f"`input_limit` must be a positive number or a sequence of {n}, got {input_limit!r}.")
    if values.size > 1 and not batch:
        raise ValueError("a sequence of `input_limit` needs q_initial of shape (N, 3).")
    if np.any(~(values > 0)) or np.any(np.isnan(values)):
        raise ValueError(f"`input_limit` must be positive (inf for none), got {values.tolist()}.")
    return np.broadcast_to(values, (n,)).astype(float)


def _check_controllers(controller, n):
    from .controllers import CONTROLLERS, BuiltinController, ControlLaw
    if isinstance(controller, ControlLaw):
        return [controller] * n, False
    if callable(controller) and not isinstance(controller, BuiltinController):
        return [ControlLaw(controller)] * n, False
    if (isinstance(controller, Sequence) and not isinstance(controller, str)
            and any(isinstance(c, ControlLaw) or (callable(c) and not isinstance(c, BuiltinController))
                    for c in controller)):
        raise TypeError("`controller` may be a sequence of built-in controllers (a gain sweep), not of laws: "
                        "a batch runs one law from every initial condition; call simulate once per law.")
    items, many = _as_list(controller, n, "controller", (BuiltinController,))
    builtin = tuple(CONTROLLERS.values())
    for c in items:
        # The integrators run the law that `kind` names, never a subclass's Python methods: a
        # subclass that changes the law, or names a kind of its own, would be silently replaced.
        base = next((b for b in type(c).__mro__ if b in builtin), None)
        changed = [m for m in ("parts", "__call__", "gains_vector")
                   if base is not None and getattr(type(c), m) is not getattr(base, m)]
        if base is None or changed or type(c).kind != base.kind:
            what = (f"overrides {', '.join(changed)} of {base.__name__}" if changed
                    else f"is not one of the built-in controllers ({', '.join(b.__name__ for b in builtin)})"
                    if base is None else f"changes the kind of {base.__name__}")
            raise TypeError(f"`controller` {type(c).__name__} {what}; simulate integrates the built-in "
                            "laws exactly as written and would not run a changed one. Pass your law as a "
                            "function law(t, q, dq, ref) -> U (or omnitrack.ControlLaw(law)), compiled with "
                            "numba.njit for speed; a subclass of a built-in may add methods, not change the law.")
    kinds = {type(c) for c in items}
    if len(kinds) > 1:
        raise ValueError("all entries of `controller` must be of one controller type, got "
                         + ", ".join(sorted(k.__name__ for k in kinds)) + ".")
    return items, many


# --------------------------------------------------------------------------- integration
def _integrate(y0, t_final, t_eval, par, ref_vec, reference, kind, gains, rtol, atol, max_step,
               settle_tol, settle_period, max_steps, blowup, progress=False, law=None):
    """Integrate N augmented states; the one place that calls an integrator.

    ``law`` is a :class:`~omnitrack.controllers.ControlLaw` (with ``kind`` LAW), else None.
    Returns the final states (N, 11), states on ``t_eval`` (N, n_eval, 11), the statistics
    (N, 7: status, t_end, nfev, nsteps, nrejected, t_settle, t_settle_modulo), the backend name
    and, for the runs whose law returned non-finite inputs, what it returned where (run -> text).
    ``settle_period`` is 0 for no modulo settling.
    """
    n = y0.shape[0]
    t_eval = np.ascontiguousarray(t_eval)  # the compiled entry points take contiguous arrays
    y = np.ascontiguousarray(y0, dtype=float).copy()
    y_eval = np.full((n, t_eval.size, _kernels.N_AUG), np.nan)  # NaN past a failure
    stats = np.zeros((n, 7))
    if ref_vec is not None and (law is None or law.compiled):
        if law is None:
            from ._compiled import integrate_batch, integrate_one
        else:
            from . import _compiled_law
            function = _compiled_law.law_function(law.law)

            def integrate_one(*arguments):  # the entry points are loaded when first used
                _compiled_law.entry(_compiled_law.integrate_one)(function, *arguments)

            def integrate_batch(*arguments):
                _compiled_law.entry(_compiled_law.integrate_batch)(function, *arguments)
        if n == 1:  # one run: the serial integrator (the parallel one need not even be loaded)
            if np.max(np.abs(y[0, :6])) <= blowup:
                y_row = y[0].copy()
                integrate_one(y_row, 0.0, t_final, rtol, atol, max_step, t_eval, y_eval[0], par[0], ref_vec,
                              kind, gains[0], settle_tol, settle_period, max_steps, blowup, stats[0])
                y[0] = y_row
            else:
                stats[0, 0] = _BLOWUP
            return y, y_eval, stats, "compiled DOP853", _compiled_law_failures(law, gains, stats)
        # A run that starts past the bound has blown up at t = 0 (as on the scipy path); the
        # integrator would otherwise fail on its first step, or take the step at all.
        go = np.flatnonzero(np.max(np.abs(y[:, :6]), axis=1) <= blowup)
        stats[:, 0] = _BLOWUP
        chunk = max(1, -(-go.size // 20)) if progress else max(go.size, 1)
        for start in range(0, go.size, chunk):
            # slices (views, no copy) unless some runs were left out
            part = slice(start, start + chunk) if go.size == n else go[start:start + chunk]
            y_part, e_part, s_part = y[part], y_eval[part], stats[part]
            try:
                integrate_batch(y_part, 0.0, t_final, rtol, atol, max_step, t_eval, e_part,
                                par[part], ref_vec, kind, gains[part], settle_tol, settle_period,
                                max_steps, blowup, s_part)
            except Exception:
                if law is None:
                    raise
                # an exception of the law in numba's parallel loop arrives as a SystemError without
                # the law's own: the runs of this part again, one by one, raise the law's own
                rows = np.arange(n)[part]
                for k in rows:
                    integrate_one(y[k].copy(), 0.0, t_final, rtol, atol, max_step, t_eval, y_eval[k].copy(),
                                  par[k], ref_vec, kind, gains[k].copy(), settle_tol, settle_period, max_steps,
                                  blowup, stats[k].copy())
                raise
            y[part], y_eval[part], stats[part] = y_part, e_part, s_part
            if progress:
                done = min(start + chunk, go.size)
                print(f"\rsimulate: {done}/{go.size} runs ({100 * done // go.size}%)",
                      end="" if done < go.size else "\n", file=sys.stderr, flush=True)
        return y, y_eval, stats, "compiled DOP853", _compiled_law_failures(law, gains, stats)
    return _integrate_scipy(y, t_final, t_eval, par, reference, kind, gains, rtol, atol, max_step,
                            settle_tol, settle_period, max_steps, blowup, y_eval, stats, law)


def _compiled_law_failures(law, gains, stats):
    """The runs of the compiled integrator whose law returned non-finite inputs (the record in their
    ``gains`` rows, see ``_compiled_law``): their status becomes LAW_OUTPUT, their end time that
    of the evaluation; returns run -> what the law returned where."""
    if law is None:
        return {}
    from . import _compiled_law as c

    details = {}
    for k in np.flatnonzero(gains[:, c.LAW_FAILED] != 0.0):
        row = gains[k]
        stats[k, 0] = _LAW_OUTPUT
        stats[k, 1] = row[c.LAW_T]
        details[int(k)] = (f"the control law `{law.name}` returned U = {row[c.LAW_AT_U:c.LAW_AT_U + 3].tolist()} "
                           f"at t = {row[c.LAW_T]:.6g} s (q = {row[c.LAW_AT_Q:c.LAW_AT_Q + 3].tolist()}, "
                           f"dq = {row[c.LAW_AT_DQ:c.LAW_AT_DQ + 3].tolist()})")
    return details


def _integrate_scipy(y, t_final, t_eval, par, reference, kind, gains, rtol, atol, max_step,
                     settle_tol, settle_period, max_steps, blowup, y_eval, stats, law=None):
    """scipy's DOP853 for a :class:`CallableReference` or a Python law, stepped here so that ``max_steps`` holds and
    a failing run does not stop the others.

    The runs still going share one step sequence (one vectorized right-hand side). When a step
    leaves some runs non-finite or past ``blowup``, those runs stop there and the rest go on from
    that time; when scipy cannot take a step at all, the runs go on one by one from the last
    accepted step; when the group reaches ``max_steps`` (a limit per run), each run starts over
    alone. So only the runs at fault fail.
    """
    # The input bound and the reading of (4.10)'s third component select branches of the
    # kernel, so each must be one number for the whole vectorized right-hand side.
    if np.unique(par[:, 14]).size > 1:
        raise ValueError("with a CallableReference, every run of a batch must use the same `input_limit`.")
    if np.unique(gains[:, 6]).size > 1:
        raise ValueError("with a CallableReference, every controller of a batch must use the same "
                         "`third` reading.")
    n = y.shape[0]
    tally = dict(status=np.full(n, _OK), t_end=np.zeros(n), nfev=np.zeros(n), nsteps=np.zeros(n),
                 t_settle=np.full(n, -1.0), t_settle_modulo=np.full(n, -1.0), details={})
    # Settling as in the compiled integrator: which runs are at or above the tolerance now, and
    # when they last fell below it
    with np.errstate(over="ignore"):  # a start past the bound (a failure with a status below)
        tally["above"], tally["above_modulo"] = _settle_flags(0.0, y[:, :3], reference, settle_tol, settle_period)
    tally["t_settle"][tally["above"]] = 0.0
    tally["t_settle_modulo"][tally["above_modulo"]] = 0.0
    y_eval[:, t_eval == 0.0, :] = y[:, None, :]  # every output time at the start (t_eval is sorted)
    tally["status"][np.max(np.abs(y[:, :6]), axis=1) > blowup] = _BLOWUP  # past the bound at t = 0
    going = np.flatnonzero(tally["status"] == _OK)
    pending = [(going, 0.0)] if going.size and t_final > 0.0 else []
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # failures get a status
        _scipy_groups(y, t_final, t_eval, par, reference, kind, gains, rtol, atol, max_step,
                      settle_tol, settle_period, max_steps, blowup, y_eval, tally, pending, law)
    stats[:, 0] = tally["status"]
    stats[:, 1] = tally["t_end"]
    stats[:, 2] = tally["nfev"]
    stats[:, 3] = tally["nsteps"]
    stats[:, 4] = 0
    stats[:, 5] = tally["t_settle"]
    stats[:, 6] = tally["t_settle_modulo"]
    return y, y_eval, stats, "scipy DOP853", tally["details"]


def _settle_errors2(t, q, reference, period):
    """``||e||^2`` of the poses ``q`` (N, 3) at time ``t`` (``_kernels.settle_error_norm2``)."""
    e = q - reference.evaluate(t)[0]
    return _kernels.settle_error_norm2(e[:, 0], e[:, 1], e[:, 2], period)


def _settle_flags(t, q, reference, settle_tol, settle_period):
    """Which poses ``q`` (N, 3) have ``||e||`` at or above ``settle_tol`` at ``t``: plain, and modulo
    ``settle_period`` (all False without one)."""
    tol2 = settle_tol * settle_tol
    above = _settle_errors2(t, q, reference, 0.0) >= tol2
    above_m = (_settle_errors2(t, q, reference, settle_period) >= tol2 if settle_period > 0.0
               else np.zeros(q.shape[0], bool))
    return above, above_m


def _settle_crossing(dense, t_old, t_new, k, width, reference, period, tol2):
    """The time in ``(t_old, t_new]`` at which ``||e||^2`` of run ``k`` falls to ``tol2`` on the step's
    dense output, by bisection (as ``_compiled._settling_crossing``)."""
    lo, hi = 0.0, 1.0
    h = t_new - t_old
    for _ in range(_kernels.SETTLE_BISECTIONS):
        mid = 0.5 * (lo + hi)
        t = t_old + mid * h
        q = dense(t)[k * width:k * width + 3][None, :]
        if _settle_errors2(t, q, reference, period)[0] >= tol2:
            lo = mid
        else:
            hi = mid
    return t_old + hi * h


def _scipy_groups(y, t_final, t_eval, par, reference, kind, gains, rtol, atol, max_step, settle_tol,
                  settle_period, max_steps, blowup, y_eval, tally, pending, law=None):
    """Integrate the groups of runs in ``pending`` (and the groups their failures leave) to the end."""
    from scipy.integrate import DOP853

    y_start = y.copy()
    while pending:
        group, t0 = pending.pop()
        if t0 is None:  # a run that starts over, alone, from t = 0
            t0 = 0.0
            y[group] = y_start[group]
            tally["nsteps"][group] = 0
            tally["above"][group], tally["above_modulo"][group] = _settle_flags(
                0.0, y_start[group, :3], reference, settle_tol, settle_period)
            tally["t_settle"][group] = np.where(tally["above"][group], 0.0, -1.0)
            tally["t_settle_modulo"][group] = np.where(tally["above_modulo"][group], 0.0, -1.0)
            y_eval[group, t_eval > 0.0, :] = np.nan
        rhs = (_scipy_rhs(par[group], gains[group], reference, kind) if law is None
               else _scipy_law_rhs(par[group], reference, law))
        try:  # the solver evaluates the right-hand side at t0 to choose its first step
            solver = DOP853(rhs, t0, y[group].ravel(), t_final, rtol=rtol, atol=atol, max_step=max_step)
        except LawFailure as failure:
            pending += _law_failed(failure, group, t0, tally)
            continue
        pending += _scipy_advance(solver, group, y, t_final, t_eval, reference, settle_tol, settle_period,
                                  max_steps, blowup, y_eval, tally)


def _scipy_rhs(par, gains, reference, kind):
    """The vectorized closed-loop right-hand side of the runs with parameters ``par`` and gains ``gains``."""
    n = par.shape[0]
    par_t = [par[:, i] for i in range(14)] + [float(par[0, 14])]
    gains_t = [gains[:, i] for i in range(6)] + [gains[0, 6]]

    def rhs(t, flat):
        s = flat.reshape(n, _kernels.N_AUG)
        rows = _kernels.axis_triples(*reference.evaluate(t))
        d = _kernels.closed_loop_derivative(*(s[:, i] for i in range(6)), *rows, par_t, kind, gains_t)
        return np.stack(np.broadcast_arrays(*d), axis=-1).ravel()

    return rhs


def _scipy_law_rhs(par, reference, law):
    """The closed-loop right-hand side of the runs with parameters ``par`` under a user's ``law``
    (called once per run and evaluation, on read-only copies of the state and the reference, so
    that not even a law that makes them writable again reaches the integrator's state; a
    :class:`~omnitrack.controllers.LawFailure` it raises carries the run's place in the group as
    ``run``)."""
    n = par.shape[0]
    par_t = [par[:, i] for i in range(14)] + [float(par[0, 14])]
    if n == 1:  # one run: plain floats, several times faster than arrays of one element
        par_1 = [float(v) for v in par[0]]

        def rhs_one(t, y):
            ref = tuple(read_only(v) for v in reference.evaluate(t))
            try:
                U = law.evaluate(t, read_only(y[0:3]), read_only(y[3:6]), ref)
            except LawFailure as exc:
                exc.run = 0
                raise
            rows = tuple((float(ref[0][i]), float(ref[1][i]), float(ref[2][i])) for i in range(3))
            return np.array(_kernels.driven_derivative(*(float(v) for v in y[:6]), *rows,
                                                       float(U[0]), float(U[1]), float(U[2]), par_1))

        return rhs_one

    def rhs(t, flat):
        s = flat.reshape(n, _kernels.N_AUG)
        ref = tuple(read_only(v) for v in reference.evaluate(t))
        U = np.empty((n, 3))
        for k in range(n):
            try:
                U[k] = law.evaluate(t, read_only(s[k, 0:3]), read_only(s[k, 3:6]), ref)
            except LawFailure as exc:
                exc.run = k
                raise
        rows = _kernels.axis_triples(*ref)
        d = _kernels.driven_derivative(*(s[:, i] for i in range(6)), *rows, U[:, 0], U[:, 1], U[:, 2], par_t)
        return np.stack(np.broadcast_arrays(*d), axis=-1).ravel()

    return rhs


def _scipy_advance(solver, group, y, t_final, t_eval, reference, settle_tol, settle_period, max_steps,
                   blowup, y_eval, tally):
    """Step ``solver`` (the runs ``group``) until it finishes or some run fails; record each step
    in ``y``, ``y_eval`` and ``tally``. Returns the groups still to integrate, with their start times."""
    width = _kernels.N_AUG
    while solver.status == "running":
        if tally["nsteps"][group[0]] >= max_steps:
            tally["nfev"][group] += solver.nfev
            if group.size > 1:
                # the limit is per run, and the runs of a group share the steps the most demanding
                # of them needs: each starts over alone, so only a run that needs more fails
                return [(np.array([k]), None) for k in group[::-1]]
            tally["status"][group] = _MAX_STEPS
            return []
        t_old = solver.t
        try:
            solver.step()
        except LawFailure as failure:
            tally["nfev"][group] += solver.nfev
            return _law_failed(failure, group, t_old, tally)
        if solver.status == "failed":
            tally["nfev"][group] += solver.nfev
            if group.size > 1:  # find the run at fault: go on one by one from the last good step
                return [(np.array([k]), t_old) for k in group[::-1]]
            tally["status"][group] = _NONFINITE if not np.all(np.isfinite(solver.y)) else _STEP_TOO_SMALL
            return []
        tally["nsteps"][group] += 1
        state = solver.y.reshape(-1, width)
        non_finite = ~np.all(np.isfinite(state[:, :6]), axis=1)
        past_bound = ~non_finite & (np.max(np.abs(state[:, :6]), axis=1) > blowup)
        good = ~(non_finite | past_bound)
        dense = solver.dense_output()
        inside = np.flatnonzero((t_eval > t_old) & (t_eval <= solver.t))
        if inside.size and good.any():
            values = dense(t_eval[inside]).T.reshape(inside.size, group.size, width)
            y_eval[np.ix_(group[good], inside)] = values[:, good, :].transpose(1, 0, 2)
        if settle_tol > 0.0:
            now = _settle_flags(solver.t, state[:, :3], reference, settle_tol, settle_period)
            for key, period, above_now in (("", 0.0, now[0]), ("_modulo", settle_period, now[1])):
                was = tally["above" + key][group]
                for k in np.flatnonzero(good & was & ~above_now):
                    tally["t_settle" + key][group[k]] = _settle_crossing(
                        dense, t_old, solver.t, k, width, reference, period, settle_tol * settle_tol)
                tally["t_settle" + key][group[good & above_now]] = solver.t
                tally["above" + key][group[good]] = above_now[good]
        y[group[good]] = state[good]
        tally["t_end"][group] = solver.t
        if not good.all():
            tally["status"][group[non_finite]] = _NONFINITE
            tally["status"][group[past_bound]] = _BLOWUP
            for k in np.flatnonzero(past_bound):
                tally["t_end"][group[k]] = _bound_crossing(dense, t_old, solver.t, k, width, blowup)
            tally["nfev"][group] += solver.nfev
            rest = group[good]
            return [(rest, solver.t)] if rest.size and solver.t < t_final else []
    tally["nfev"][group] += solver.nfev
    return []


def _law_failed(failure, group, t_restart, tally):
    """Record the run of ``group`` whose law returned non-finite inputs (``failure.run``) as failed;
    the others go on from ``t_restart``. A law that raised is not a run's failure: it propagates."""
    if not failure.output:
        raise failure
    k = group[failure.run]
    tally["status"][k] = _LAW_OUTPUT
    tally["t_end"][k] = failure.t
    tally["details"][int(k)] = failure.text
    rest = group[group != k]
    return [(rest, t_restart)] if rest.size else []


def _bound_crossing(dense, t_old, t_new, k, width, blowup):
    """The time in ``[t_old, t_new]`` at which run ``k`` of a step's dense output reaches ``blowup``."""
    from scipy.optimize import brentq

    def excess(t):
        return np.max(np.abs(dense(t)[k * width:k * width + 6])) - blowup

    return float(brentq(excess, t_old, t_new, xtol=1e-12)) if excess(t_old) < 0 else float(t_old)


def simulate(controller, q_initial, dq_initial, t_final: float, *, params: RobotParameters | Sequence | None = None,
             reference=None, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL, t_eval=None,
             n_points: int | None = None, max_step: float = np.inf, settle_tol: float = 0.01,
             settle_period: float | None = None, max_steps: int | None = None,
             blowup: float = DEFAULT_BLOWUP, on_failure: str = "raise",
             controller_params: RobotParameters | Sequence | None = None,
             input_limit: float | Sequence | None = None, progress: bool = False,
             memory_share: float = DEFAULT_MEMORY_SHARE):
    r"""Simulate the closed loop (2.6) from ``(q_initial, dq_initial)`` at ``t = 0`` until ``t_final``.

    Parameters
    ----------
    controller : controller, sequence of controllers, or a law
        A built-in controller: :class:`~omnitrack.controllers.UnboundedController`,
        :class:`~omnitrack.controllers.BoundedController`, :class:`~omnitrack.controllers.PDPlusController`,
        :class:`~omnitrack.controllers.CylindricalController` or
        :class:`~omnitrack.controllers.ComputedTorqueController`; in the batch mode, a sequence of N
        controllers of one type (for gain sweeps). Or a law of your own, ``law(t, q, dq, ref) -> U``
        (a function or a :class:`~omnitrack.controllers.ControlLaw`; ``ref = (q0, dq0, ddq0)``):
        compiled with ``numba.njit`` it runs in the compiled integrator, otherwise in scipy's DOP853.
    q_initial, dq_initial : array_like, shape (3,) or (N, 3)
        Initial configuration ``(x, y, psi)`` and its rate (absolute, not errors). Shape (N, 3)
        selects the batch mode; a (3,) partner is broadcast.
    t_final : float
        Horizon T > 0, s.
    params : RobotParameters or sequence of them, optional
        The paper's (4.1) by default; in the batch mode a sequence of N gives each run its own.
    reference : HarmonicReference, SampledReference or CallableReference, optional
        The ellipse (4.2) by default. A harmonic or sampled reference runs in the compiled
        integrator (with a built-in controller or a compiled law); a sampled one must cover
        ``[0, t_final]``.
    rtol, atol : float
        Tolerances of the DOP853 error control (every run of a batch meets them on its own).
    t_eval : array_like, optional
        Output times in ``[0, t_final]``. Default: 2001 equally spaced points for one run, none
        for a batch.
    n_points : int, optional
        Number of equally spaced output points instead of ``t_eval``.
    max_step : float
        Largest step the integrator may take.
    settle_tol : float
        Tolerance of ``||e||`` for the settling time ``t_settle``.
    settle_period : float, optional
        Also report ``t_settle_modulo``, the settling time of the error whose angle is reduced
        modulo this period (e.g. ``2 * np.pi``): the settling onto the nearest equilibrium
        ``e = (0, 0, k settle_period)`` of a controller whose angle term has that period.
    max_steps : int, optional
        Step limit per run. By default 10,000,000 in the compiled integrator and
        ``DEFAULT_MAX_STEPS_SCIPY`` (10,000, some 7 times what Table 1's 120 s take) in scipy's
        DOP853, whose steps under a Python law cost a millisecond or more: a law that spins the
        robot ever faster (its steps shrink with the spin) then fails within about half a minute
        instead of running for hours. Give it to integrate longer.
    blowup : float
        A state component larger than this in magnitude counts as a blow-up.
    on_failure : {"raise", "record"}
        For a batch: raise on any failed run, or record failures in ``status``.
        A single run always raises.
    controller_params : RobotParameters or sequence of them, optional
        The parameters the controller's feedforward :math:`U^{(0)}` believes (by default the
        plant's ``params``): e.g. ``d = 0`` for the centered-mass design of [24] of the paper
        run on the displaced plant, or a wrong load offset.
    input_limit : float or sequence of floats, optional
        Saturation of every wheel input, :math:`|U_j| \le` ``input_limit`` (the voltages are
        :math:`u_j = r U_j / c_u`). ``None``: no saturation. ISI then integrates the applied inputs.
    progress : bool
        For a batch, report progress on standard error while it runs (in chunks of about 5%).
    memory_share : float
        The largest share, in ``(0, 1]``, of the machine's physical memory that the output grid
        (the states on ``t_eval`` and, for one run, the errors and inputs derived from them) may
        take. A grid estimated above it is refused before any work, with the estimate.

    Returns
    -------
    SimulationResult or BatchResult

    Raises
    ------
    SimulationError
        When the solver fails, the state becomes non-finite or blows up; the message says
        which and at what time.

    Examples
    --------
    >>> from omnitrack import BoundedController, simulate
    >>> res = simulate(BoundedController(gamma=(32, 32, 1.5)), q_initial=(101, -98, -2.21),
    ...                dq_initial=(25, -15, 20), t_final=120.0)
    >>> f"{res.isi:.6e}"
    '2.076628e+07'
    >>> bool(abs(res.e_final).max() < 1e-3)
    True
    """
    t_final = positive_float(t_final, "t_final")
    rtol, atol = _check_tolerances(rtol, atol)
    max_step = np.inf if max_step == np.inf else positive_float(max_step, "max_step")
    settle_tol = positive_float(settle_tol, "settle_tol")
    settle_period = None if settle_period is None else positive_float(settle_period, "settle_period")
    blowup = positive_float(blowup, "blowup")
    max_steps = None if max_steps is None else integer(max_steps, "max_steps", 1)
    if not isinstance(on_failure, str) or on_failure not in ("raise", "record"):
        raise ValueError(f"`on_failure` must be 'raise' or 'record', got {on_failure!r}.")
    q_initial = states(q_initial, "q_initial")
    dq_initial = states(dq_initial, "dq_initial")
    batch = q_initial.ndim == 2 or dq_initial.ndim == 2
    if batch:
        try:
            q_initial, dq_initial = (np.array(a) for a in np.broadcast_arrays(np.atleast_2d(q_initial), np.atleast_2d(dq_initial)))
        except ValueError:
            raise ValueError(f"`q_initial` and `dq_initial` have incompatible batch shapes {q_initial.shape} and {dq_initial.shape}.") from None
    else:
        q_initial, dq_initial = q_initial[None, :], dq_initial[None, :]
    n = q_initial.shape[0]

    if params is None:
        params = RobotParameters.paper()
    param_list, many_params = _as_list(params, n, "params", (RobotParameters,))
    if not batch and many_params:
        raise ValueError("a sequence of `params` needs q_initial of shape (N, 3).")
    controllers, many_ctrl = _check_controllers(controller, n)
    if not batch and many_ctrl:
        raise ValueError("a sequence of controllers needs q_initial of shape (N, 3).")
    if reference is None:
        reference = HarmonicReference.paper()
    if not isinstance(reference, (HarmonicReference, SampledReference, CallableReference)):
        raise TypeError("`reference` must be a HarmonicReference, a SampledReference or a CallableReference, "
                        f"got {reference!r}.")
    if isinstance(reference, SampledReference) and not (reference.span[0] <= 0.0 and t_final <= reference.span[1]):
        raise ValueError(f"`t_final` {t_final!r} lies beyond the sampled reference's span {reference.span}; "
                         "sample it over [0, t_final] (SampledReference.from_function(..., t_final)).")
    memory_share = _memory_share(memory_share)
    t_eval = _check_t_eval(t_eval, n_points, t_final, 0 if batch else 2001, n,
                           _GRID_BYTES if batch else _GRID_BYTES_ONE, memory_share)

    if controller_params is None:
        model_list = param_list
    else:
        model_list, many_model = _as_list(controller_params, n, "controller_params", (RobotParameters,))
        if not batch and many_model:
            raise ValueError("a sequence of `controller_params` needs q_initial of shape (N, 3).")
    limits = _check_limits(input_limit, n, batch)
    par = np.concatenate([np.array([p.kernel_vector() for p in param_list]),
                          np.array([p.kernel_vector() for p in model_list]), limits[:, None]], axis=1)
    law = controllers[0] if isinstance(controllers[0], ControlLaw) else None
    if law is not None:
        if controller_params is not None:
            raise TypeError("`controller_params` sets the model of a built-in controller; a law of your own "
                            "carries its own model (leave `controller_params` out).")
        # its signature, its output and (compiled) what plain Python catches, before any work
        law.precheck(0.0, q_initial[0], dq_initial[0], reference)
        try:
            law.inputs(0.0, q_initial[0], dq_initial[0], reference)
        except LawFailure as failure:
            if not failure.output or not batch or on_failure == "raise":
                raise SimulationError(f"simulation failed: {failure.text}.") from failure.__cause__
        if law.compiled:
            from ._compiled_law import LAW_SLOTS
            gains = np.zeros((n, LAW_SLOTS))  # scratch space of the compiled law's right-hand side
        else:
            gains = np.zeros((n, 9))  # unused by a Python law's right-hand side
        kind = _kernels.LAW
    else:
        gains = np.array([c.gains_vector() for c in controllers])
        kind = controllers[0].kind
    y0 = np.zeros((n, _kernels.N_AUG))
    y0[:, :3] = q_initial
    y0[:, 3:6] = dq_initial
    ref_vec = (np.array(reference.kernel_vector()) if isinstance(reference, (HarmonicReference, SampledReference))
               else None)
    scipy_path = ref_vec is None or (law is not None and not law.compiled)
    default_steps = DEFAULT_MAX_STEPS_SCIPY if scipy_path else DEFAULT_MAX_STEPS
    if t_final / max_step > (default_steps if max_steps is None else max_steps):
        raise ValueError(f"`max_step` = {max_step:g} s needs at least {t_final / max_step:.3g} steps to reach "
                         f"`t_final` = {t_final:g} s, more than the step limit `max_steps` = "
                         f"{default_steps if max_steps is None else max_steps:,}; raise one of them.")
    try:
        y_final, y_eval, stats, backend, details = _integrate(
            y0, t_final, t_eval, par, ref_vec, reference, kind, gains, rtol, atol, max_step, settle_tol,
            settle_period or 0.0, default_steps if max_steps is None else max_steps, blowup,
            bool(progress) and batch, law)
    except LawFailure as failure:  # the law raised: its own exception is the cause
        raise SimulationError(f"simulation failed: {failure.text}.") from failure.__cause__
    except Exception as exc:
        if law is None or not law.compiled:
            raise
        # raised inside the compiled integrator, which cannot say when: the law's exception is the cause
        raise SimulationError(f"simulation failed: the control law `{law.name}` raised {type(exc).__name__}: "
                              f"{exc} during the run (inside the compiled integrator, which does not "
                              "report the time).") from exc
    status = stats[:, 0].astype(int)
    failed = np.flatnonzero(status != _OK)
    if failed.size and (not batch or on_failure == "raise"):
        k = failed[0]
        where = "" if not batch else f"run {k} of {n} (q_initial={q_initial[k].tolist()}, dq_initial={dq_initial[k].tolist()}; {failed.size} runs failed): "
        what = details.get(int(k), f"{_STATUS_TEXT[status[k]]} at t = {stats[k, 1]:.6g} s")
        if status[k] == _MAX_STEPS and max_steps is None:
            what += (f" ({default_steps:,} steps, the default of {backend}"
                     + ("; a Python law's steps are slow: compile it with numba.njit, or" if scipy_path else ";")
                     + " give max_steps to go on; a law that spins the robot up needs ever more steps)")
        raise SimulationError(f"simulation failed: {where}{what}.")

    q0_T, dq0_T, _ = reference.evaluate(t_final)
    # -1: never above the tolerance (settled from t = 0); t_final: above it at the end
    t_settle, t_settle_modulo = (np.where(c < 0, 0.0, np.where(c >= t_final * (1 - 1e-15), np.inf, c))
                                 for c in (stats[:, 5], stats[:, 6]))
    if settle_period is None:
        t_settle_modulo = None
    finals = dict(q_final=y_final[:, :3], dq_final=y_final[:, 3:6],
                  e_final=y_final[:, :3] - q0_T, de_final=y_final[:, 3:6] - dq0_T,
                  isi=y_final[:, _I_ISI], rmse_e=np.sqrt(y_final[:, _I_E] / t_final),
                  rmse_de=np.sqrt(y_final[:, _I_DE] / t_final), isi_feedforward=y_final[:, _I_FF],
                  isi_stabilizing=y_final[:, _I_STAB])

    if batch:
        if failed.size:
            for key, value in finals.items():
                value[failed] = np.nan
        return BatchResult(q_initial=q_initial, dq_initial=dq_initial, **finals, t_settle=t_settle, settle_tol=settle_tol,
                           t_settle_modulo=t_settle_modulo, settle_period=settle_period,
                           status=status, t_end=stats[:, 1], nfev=stats[:, 2].astype(int),
                           nsteps=stats[:, 3].astype(int), nrejected=stats[:, 4].astype(int),
                           t=t_eval, y=y_eval if t_eval.size else None, t_final=t_final,
                           params=params, controller_params=controller_params if controller_params is not None else params,
                           input_limit=limits, controller=controller, reference=reference,
                           backend=backend, rtol=rtol, atol=atol)

    yk = y_eval[0]
    q, dq = yk[:, :3], yk[:, 3:6]
    q_ref, dq_ref, ddq_ref = reference.evaluate(t_eval)
    controller, model = controllers[0], model_list[0]
    if law is not None:
        def controls():
            return controller.parts(t_eval, q, dq, model, reference)
    else:
        def controls():
            return controller._parts_on(q, dq, model, q_ref, dq_ref, ddq_ref)
    solver = SolverStats(backend=backend, rtol=rtol, atol=atol, nfev=int(stats[0, 2]),
                         nsteps=int(stats[0, 3]), nrejected=int(stats[0, 4]),
                         message="The solver successfully reached the end of the integration interval.")
    return SimulationResult(t=t_eval, q=q, dq=dq, e=q - q_ref, de=dq - dq_ref, _controls=controls,
                            running=yk[:, 6:], **{k: (v[0] if v.ndim == 2 else float(v[0])) for k, v in finals.items()},
                            t_settle=float(t_settle[0]), settle_tol=settle_tol,
                            t_settle_modulo=None if t_settle_modulo is None else float(t_settle_modulo[0]),
                            settle_period=settle_period, t_final=t_final,
                            params=param_list[0], controller_params=model_list[0],
                            input_limit=float(limits[0]), controller=controllers[0], reference=reference,
                            stats=solver)



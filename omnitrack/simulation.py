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
the others. The compiled path gives every run its own steps, so each meets the tolerances on its
own; the scipy path lets the runs of a batch share one step sequence (one vectorized right-hand
side, one error norm over all of them), so a run's error there depends on the runs beside it, and
splits them up when one fails. scipy's path does not count rejected steps (``nrejected`` is 0
there), and dates a blow-up where the state crosses the bound inside the step, where the compiled
integrator dates it at the end of the step that crossed it.
"""
from __future__ import annotations

import dataclasses
import functools
import sys
from typing import Sequence

import numpy as np

from . import _kernels
from ._layout import (BLOWUP, G_VARIANT, LAW_OUTPUT, LOOP_BOUND, LOOP_MODEL, LOOP_PLANT, MAX_STEPS, N_AUG, N_LOOP,
                      N_SETTINGS, N_STATS, N_WORK, OK, S_ATOL, S_BLOWUP, S_MAX_STEP, S_MAX_STEPS, S_RTOL,
                      S_SETTLE_PERIOD, S_SETTLE_TOL, S_T0, S_T_FINAL, ST_NFEV, ST_NREJECTED, ST_NSTEPS, ST_STATUS,
                      ST_T_END, ST_T_SETTLE, ST_T_SETTLE_MODULO, STATE, UNFINISHED, W_AT_DQ, W_AT_Q, W_AT_U,
                      W_FAILED, W_T, Y_DE2, Y_DQ, Y_E2, Y_FEEDFORWARD, Y_ISI, Y_Q, Y_STABILIZING)
from ._results import STATUS_TEXT, Value, pandas_for, same, summary
from ._validation import DEFAULT_MEMORY_SHARE, check_memory, integer, memory_share as _memory_share, positive_float, states
from .controllers import ControlLaw, ControlParts, LawFailure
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

# Bytes an output time costs: in a batch, its augmented state; in one run also the reference on
# the grid (q0, q0', q0''), the errors (e, e') and, when read, the inputs U0, U1, U2, U and P^-1.
_GRID_BYTES = 8 * N_AUG
_GRID_BYTES_ONE = _GRID_BYTES + 8 * (3 * 3 + 2 * 3 + (4 * 3 + 9))


class SimulationError(RuntimeError):
    """The integration failed: the message says what happened and at which time."""


@dataclasses.dataclass(frozen=True)
class SolverStats:
    """What the integrator did: backend, tolerances, evaluations, steps (accepted; rejected, which
    scipy's path does not count and reports as 0) and its final message."""

    backend: str
    rtol: float
    atol: float
    nfev: int
    nsteps: int
    nrejected: int
    message: str


@dataclasses.dataclass(frozen=True, eq=False)
class SimulationResult(Value):
    """One closed-loop run, on the output grid ``t`` (dense output of the integrator).

    The indices (``isi``, ``rmse_e``, ``rmse_de``, ...) and the final values come from the
    integrated state at ``t_final``; the inputs ``controls`` are recomputed on the grid from the
    controller, as python-control does, when first read (a run read only for its indices or
    states does not pay for them).

    Attributes
    ----------
    controller_params : RobotParameters
        The parameters the controller believed (the plant's unless told otherwise).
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
        equal = Value.__eq__(self, other)
        return equal if equal is not True else same(self.controls, other.controls)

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
        pd = pandas_for("to_frame")
        columns = {"t": self.t}
        for name, values in (("q", self.q), ("dq", self.dq), ("e", self.e), ("de", self.de), ("U", self.U)):
            columns.update({f"{name}{j + 1}": values[:, j] for j in range(3)})
        if np.isfinite(self.input_limit):
            columns.update({f"U{j + 1}_applied": self.U_applied[:, j] for j in range(3)})
        return pd.DataFrame(columns)

    def summary(self) -> dict:
        """The final values and indices as plain Python numbers (what the CLI prints)."""
        return summary(self, isi_feedforward=self.isi_feedforward, isi_stabilizing=self.isi_stabilizing,
                        solver=dataclasses.asdict(self.stats))


@dataclasses.dataclass(frozen=True, eq=False)
class BatchResult(Value):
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
        return self.status == OK

    @property
    def settled(self) -> np.ndarray:
        """Runs whose error stays below ``settle_tol`` from some time on (``t_settle`` finite)."""
        return self.ok & np.isfinite(self.t_settle)

    @property
    def messages(self) -> list:
        """One line per run: ``"ok"`` or what failed and when."""
        return ["ok" if s == OK else f"{STATUS_TEXT[int(s)]} at t = {te:.6g} s"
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
        pd = pandas_for("to_frame")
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
        return _check_law_sweep(controller, n), True
    items, many = _as_list(controller, n, "controller", (BuiltinController,))
    builtin = tuple(CONTROLLERS.values())
    for c in items:
        # The integrators run the law that `kind` names, never a subclass's Python methods: a
        # subclass that changes the law, or names a kind of its own, would be silently replaced.
        base = next((b for b in type(c).__mro__ if b in builtin), None)
        changed = [m for m in ("parts", "parts_on", "__call__", "gains_vector")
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


def _check_law_sweep(controller, n) -> list:
    """A sequence of laws as a batch: one function with gains, each run with its own."""
    laws = list(controller)
    if len(laws) != n:
        raise ValueError(f"`controller` has {len(laws)} entries but there are {n} initial conditions.")
    first = laws[0]
    if not (all(isinstance(c, ControlLaw) for c in laws) and first.gains is not None
            and all(c.law is first.law and c.gains is not None for c in laws)):
        raise TypeError("`controller` may be a sequence of built-in controllers of one type, or of one law "
                        "with different gains (ControlLaw(law, gains=...).with_gains(...)): a batch runs one "
                        "law; call simulate once per law.")
    sizes = sorted({c.gains.size for c in laws})
    if len(sizes) > 1:
        raise ValueError(f"every law of `controller` must have gains of one length, got lengths {sizes}.")
    return laws


# --------------------------------------------------------------------------- the problem
@dataclasses.dataclass(frozen=True, eq=False)
class _Problem:
    """One ``simulate`` call, checked: N runs of one closed loop, what they run on and how.

    Every per-run list and array has N entries; ``given`` keeps the caller's own ``controller``,
    ``params`` and ``controller_params`` for the batch result."""

    controllers: list  # N built-in controllers, or N laws (one law, or one function with N gains)
    law: ControlLaw | None
    q_initial: np.ndarray  # (N, 3)
    dq_initial: np.ndarray
    batch: bool
    params: list  # N RobotParameters: the plants
    models: list  # N RobotParameters: what the controllers believe
    limits: np.ndarray  # (N,) bounds on |U_j|, inf for none
    reference: object
    t_final: float
    t_eval: np.ndarray
    rtol: float
    atol: float
    max_step: float
    settle_tol: float
    settle_period: float | None
    max_steps: int
    default_steps: bool  # max_steps is the path's default
    blowup: float
    on_failure: str
    progress: bool
    given: dict

    @property
    def compiled(self) -> bool:
        """Whether the compiled integrator runs it: a harmonic or sampled reference, and a built-in
        controller or a compiled law (else scipy's DOP853)."""
        return (isinstance(self.reference, (HarmonicReference, SampledReference))
                and (self.law is None or self.law.compiled))

    @property
    def period(self) -> float:
        """The settling period, 0 for none (as the integrators take it)."""
        return self.settle_period or 0.0

    @property
    def kind(self) -> int:
        return _kernels.LAW if self.law is not None else self.controllers[0].kind

    @functools.cached_property
    def loop(self) -> np.ndarray:
        """(N, N_LOOP): each run's plant, the parameters its controller believes, its input bound."""
        loop = np.empty((len(self.params), N_LOOP))
        loop[:, LOOP_PLANT:LOOP_MODEL] = [p.kernel_vector() for p in self.params]
        loop[:, LOOP_MODEL:LOOP_BOUND] = [p.kernel_vector() for p in self.models]
        loop[:, LOOP_BOUND] = self.limits
        return loop

    @functools.cached_property
    def gains(self) -> np.ndarray:
        """(N, N_GAINS): each built-in controller's gains; under a law, each run's law's gains
        ((N, 0) for a law without)."""
        if self.law is not None:
            if self.law.gains is None:
                return np.zeros((len(self.controllers), 0))
            return np.array([c.gains for c in self.controllers])
        return np.array([c.gains_vector() for c in self.controllers])

    def settings(self) -> np.ndarray:
        """The integrators' settings vector (``_layout.S_*``)."""
        settings = np.empty(N_SETTINGS)
        settings[[S_T0, S_T_FINAL, S_RTOL, S_ATOL, S_MAX_STEP]] = 0.0, self.t_final, self.rtol, self.atol, self.max_step
        settings[[S_SETTLE_TOL, S_SETTLE_PERIOD, S_MAX_STEPS, S_BLOWUP]] = (self.settle_tol, self.period,
                                                                             self.max_steps, self.blowup)
        return settings

    def initial_states(self) -> np.ndarray:
        """(N, N_AUG): the initial poses and rates, running integrals 0."""
        y0 = np.zeros((self.q_initial.shape[0], N_AUG))
        y0[:, Y_Q:Y_Q + 3] = self.q_initial
        y0[:, Y_DQ:Y_DQ + 3] = self.dq_initial
        return y0


def _initial_conditions(q_initial, dq_initial):
    """``(q_initial, dq_initial, batch)``: both (N, 3), broadcast against each other."""
    q_initial = states(q_initial, "q_initial")
    dq_initial = states(dq_initial, "dq_initial")
    batch = q_initial.ndim == 2 or dq_initial.ndim == 2
    if not batch:
        return q_initial[None, :], dq_initial[None, :], False
    try:
        q_initial, dq_initial = (np.array(a) for a in np.broadcast_arrays(np.atleast_2d(q_initial),
                                                                          np.atleast_2d(dq_initial)))
    except ValueError:
        raise ValueError(f"`q_initial` and `dq_initial` have incompatible batch shapes {q_initial.shape} "
                         f"and {dq_initial.shape}.") from None
    return q_initial, dq_initial, True


def _check_reference(reference, t_final):
    if reference is None:
        return HarmonicReference.paper()
    if not isinstance(reference, (HarmonicReference, SampledReference, CallableReference)):
        raise TypeError("`reference` must be a HarmonicReference, a SampledReference or a CallableReference, "
                        f"got {reference!r}.")
    if isinstance(reference, SampledReference) and not (reference.span[0] <= 0.0 and t_final <= reference.span[1]):
        raise ValueError(f"`t_final` {t_final!r} lies beyond the sampled reference's span {reference.span}; "
                         "sample it over [0, t_final] (SampledReference.from_function(..., t_final)).")
    return reference


def _per_run(value, n, name, batch, default):
    """``value`` (one RobotParameters or a sequence of N) as a list of N; ``default`` when None."""
    if value is None:
        return default
    items, many = _as_list(value, n, name, (RobotParameters,))
    if many and not batch:
        raise ValueError(f"a sequence of `{name}` needs q_initial of shape (N, 3).")
    return items


def _check_law(law, controller_params, problem_start, reference, batch, on_failure, t=0.0):
    """Refuse what a law cannot run with, and what it does wrong at its first time ``t`` (0, or a
    sampled run's first sample time plus its prediction's lead), before any work: its signature,
    its output and (compiled) what plain Python catches."""
    if controller_params is not None:
        raise TypeError("`controller_params` sets the model of a built-in controller; a law of your own "
                        "carries its own model (leave `controller_params` out).")
    q, dq = problem_start
    law.precheck(t, q, dq, reference)
    try:
        return law.inputs(t, q, dq, reference)
    except LawFailure as failure:
        # a batch that records failures records a non-finite output as the run's failure
        if not failure.output or not batch or on_failure == "raise":
            raise SimulationError(f"simulation failed: {failure.text}.") from failure.__cause__
    return None


def _check_steps(max_steps, max_step, t_final, scipy_path):
    """``(max_steps, default)``: the step limit, the path's default when None, and whether it was."""
    default = DEFAULT_MAX_STEPS_SCIPY if scipy_path else DEFAULT_MAX_STEPS
    limit = default if max_steps is None else integer(max_steps, "max_steps", 1)
    if t_final / max_step > limit:
        raise ValueError(f"`max_step` = {max_step:g} s needs at least {t_final / max_step:.3g} steps to reach "
                         f"`t_final` = {t_final:g} s, more than the step limit `max_steps` = "
                         f"{limit:,}; raise one of them.")
    return limit, max_steps is None


def _problem(*, controller, q_initial, dq_initial, t_final, params, reference, rtol, atol, t_eval, n_points,
             max_step, settle_tol, settle_period, max_steps, blowup, on_failure, controller_params,
             input_limit, progress, memory_share) -> _Problem:
    """Check every argument of :func:`simulate` and describe the run (the numbers first, then the
    initial states, the robots, the controller, the reference, the grid, the limits and the law)."""
    t_final = positive_float(t_final, "t_final")
    rtol, atol = _check_tolerances(rtol, atol)
    max_step = np.inf if max_step == np.inf else positive_float(max_step, "max_step")
    settle_tol = positive_float(settle_tol, "settle_tol")
    settle_period = None if settle_period is None else positive_float(settle_period, "settle_period")
    blowup = positive_float(blowup, "blowup")
    if max_steps is not None:
        integer(max_steps, "max_steps", 1)
    if not isinstance(on_failure, str) or on_failure not in ("raise", "record"):
        raise ValueError(f"`on_failure` must be 'raise' or 'record', got {on_failure!r}.")
    q_initial, dq_initial, batch = _initial_conditions(q_initial, dq_initial)
    n = q_initial.shape[0]
    params = RobotParameters.paper() if params is None else params
    param_list = _per_run(params, n, "params", batch, None)
    controllers, many_ctrl = _check_controllers(controller, n)
    if not batch and many_ctrl:
        raise ValueError("a sequence of controllers needs q_initial of shape (N, 3).")
    reference = _check_reference(reference, t_final)
    share = _memory_share(memory_share)
    t_eval = _check_t_eval(t_eval, n_points, t_final, 0 if batch else 2001, n,
                           _GRID_BYTES if batch else _GRID_BYTES_ONE, share)
    model_list = _per_run(controller_params, n, "controller_params", batch, param_list)
    limits = _check_limits(input_limit, n, batch)
    law = controllers[0] if isinstance(controllers[0], ControlLaw) else None
    if law is not None:
        _check_law(law, controller_params, (q_initial[0], dq_initial[0]), reference, batch, on_failure)
    scipy_path = not isinstance(reference, (HarmonicReference, SampledReference)) or (law is not None and not law.compiled)
    max_steps, default_steps = _check_steps(max_steps, max_step, t_final, scipy_path)
    given = dict(controller=controller, params=params, controller_params=controller_params)
    return _Problem(controllers=controllers, law=law, q_initial=q_initial, dq_initial=dq_initial, batch=batch,
                    params=param_list, models=model_list, limits=limits, reference=reference, t_final=t_final,
                    t_eval=t_eval, rtol=rtol, atol=atol, max_step=max_step, settle_tol=settle_tol,
                    settle_period=settle_period, max_steps=max_steps, default_steps=default_steps,
                    blowup=blowup, on_failure=on_failure, progress=bool(progress) and batch, given=given)


# --------------------------------------------------------------------------- running it
@dataclasses.dataclass
class _Outcome:
    """What the integrator returned: final states (N, 11), states on the grid (N, n_eval, 11), the
    statistics (N, N_STATS), its name, and what the law returned where for the runs it stopped."""

    y: np.ndarray
    y_eval: np.ndarray
    stats: np.ndarray
    backend: str
    details: dict


def _run(problem: _Problem) -> _Outcome:
    """Integrate the problem's runs on the path that takes them; the one place that calls an integrator."""
    n = problem.q_initial.shape[0]
    outcome = _Outcome(y=problem.initial_states(), y_eval=np.full((n, problem.t_eval.size, N_AUG), np.nan),
                       stats=np.zeros((n, N_STATS)), backend="compiled DOP853" if problem.compiled else "scipy DOP853",
                       details={})
    law = problem.law
    try:
        if problem.compiled:
            _run_compiled(problem, outcome)
        else:
            from ._scipy import ScipyRuns

            _check_scipy_batch(problem)
            outcome.details = ScipyRuns(problem, outcome.y, outcome.y_eval, outcome.stats).run()
    except LawFailure as failure:  # the law raised: its own exception is the cause
        raise SimulationError(f"simulation failed: {failure.text}.") from failure.__cause__
    except Exception as exc:
        if law is None or not law.compiled:
            raise
        # raised inside the compiled integrator, which cannot say when: the law's exception is the cause
        raise SimulationError(f"simulation failed: the control law `{law.name}` raised {type(exc).__name__}: "
                              f"{exc} during the run (inside the compiled integrator, which does not "
                              "report the time).") from exc
    return outcome


def _check_scipy_batch(problem: _Problem) -> None:
    """The input bound and the reading of (4.10)'s third component select branches of the kernel,
    so each must be one number for the whole vectorized right-hand side of scipy's path."""
    if np.unique(problem.limits).size > 1:
        raise ValueError("on scipy's path (a CallableReference or a Python law), every run of a batch must use "
                         "the same `input_limit`.")
    if problem.law is not None:
        return
    if np.unique(problem.gains[:, G_VARIANT]).size > 1:
        raise ValueError("with a CallableReference, every controller of a batch must use the same "
                         "`third` reading.")


def _compiled_entries(problem: _Problem):
    """The compiled integrator's two entry points for the problem's law, as ``(one, batch)``, each
    called with ``(system, y, t_eval, y_eval, settings, stats)`` (loaded when first used)."""
    if problem.law is None:
        from ._compiled import integrate_batch, integrate_one
        return integrate_one, integrate_batch
    from . import _compiled_law

    function = _compiled_law.law_function(problem.law.law, problem.law.gains is not None)

    def one(*arguments):
        _compiled_law.entry(_compiled_law.integrate_one)(function, *arguments)

    def batch(*arguments):
        _compiled_law.entry(_compiled_law.integrate_batch)(function, *arguments)

    return one, batch


def _run_compiled(problem: _Problem, out: _Outcome) -> None:
    """The compiled integrator: one run serially, a batch in parallel (in chunks of about 5 % with
    ``progress``). A run that starts past the bound has blown up at t = 0 (as on the scipy path)."""
    one, batch = _compiled_entries(problem)
    n = out.y.shape[0]
    t_eval = np.ascontiguousarray(problem.t_eval)
    ref = np.array(problem.reference.kernel_vector())  # a writable copy: the entry points take writable arrays
    loop, gains, settings = problem.loop, problem.gains, problem.settings()
    work = np.zeros((n, N_WORK + gains.shape[1] if problem.law is not None else 0))
    go = np.flatnonzero(np.max(np.abs(out.y[:, STATE]), axis=1) <= problem.blowup)
    out.stats[:, ST_STATUS] = BLOWUP
    out.stats[go, ST_STATUS] = UNFINISHED
    y0 = out.y.copy()
    if n == 1:  # one run: the serial integrator (the parallel one need not even be loaded)
        if go.size:
            one((loop[0], ref, problem.kind, gains[0], work[0]), out.y[0], t_eval, out.y_eval[0], settings,
                out.stats[0])
        _law_failures(problem, work, out)
        return
    chunk = max(1, -(-go.size // 20)) if problem.progress else max(go.size, 1)
    for start in range(0, go.size, chunk):
        # rows as a slice (views: the runs write into the outcome's arrays) unless some runs were left out
        rows = slice(start, start + chunk) if go.size == n else go[start:start + chunk]
        loop_p, gains_p, work_p, y_p, y_eval_p, stats_p = (a[rows] for a in
                                                           (loop, gains, work, out.y, out.y_eval, out.stats))
        try:
            batch((loop_p, ref, problem.kind, gains_p, work_p), y_p, t_eval, y_eval_p, settings, stats_p)
        except Exception:
            if problem.law is not None:
                # an exception of the law in numba's parallel loop arrives as a SystemError without
                # the law's own: the runs of this part again, one by one, raise the law's own
                for k in np.arange(n)[rows]:
                    one((loop[k], ref, problem.kind, gains[k], np.zeros_like(work[k])), y0[k].copy(), t_eval,
                        out.y_eval[k].copy(), settings, out.stats[k].copy())
            raise
        if not isinstance(rows, slice):
            work[rows], out.y[rows], out.y_eval[rows], out.stats[rows] = work_p, y_p, y_eval_p, stats_p
        # numba's parallel loop can also return normally after a law's exception, leaving the runs
        # it stopped unfinished: each of them again, alone, from its start (the law's own exception
        # then propagates; a run that now finishes keeps its result)
        for k in np.arange(n)[rows][out.stats[np.arange(n)[rows], ST_STATUS] == UNFINISHED]:
            work[k], out.y[k], out.stats[k] = 0.0, y0[k], 0.0
            one((loop[k], ref, problem.kind, gains[k], work[k]), out.y[k], t_eval, out.y_eval[k], settings,
                out.stats[k])
        if problem.progress:
            done = min(start + chunk, go.size)
            print(f"\rsimulate: {done}/{go.size} runs ({100 * done // go.size}%)",
                  end="" if done < go.size else "\n", file=sys.stderr, flush=True)
    _law_failures(problem, work, out)


def _law_failures(problem: _Problem, work, out: _Outcome) -> None:
    """The runs whose compiled law returned non-finite inputs (the record in their work rows): their
    status becomes LAW_OUTPUT and their end time that of the evaluation, and ``out.details`` says
    what the law returned where."""
    if problem.law is None:
        return
    for k in np.flatnonzero(work[:, W_FAILED] != 0.0):
        row = work[k]
        out.stats[k, ST_STATUS] = LAW_OUTPUT
        out.stats[k, ST_T_END] = row[W_T]
        out.details[int(k)] = (f"the control law `{problem.law.name}` returned U = {row[W_AT_U:W_AT_U + 3].tolist()} "
                               f"at t = {row[W_T]:.6g} s (q = {row[W_AT_Q:W_AT_Q + 3].tolist()}, "
                               f"dq = {row[W_AT_DQ:W_AT_DQ + 3].tolist()})")


def _raise_failure(problem: _Problem, out: _Outcome) -> np.ndarray:
    """The failed runs; the first raises a SimulationError, unless a batch records failures."""
    status = out.stats[:, ST_STATUS].astype(int)
    failed = np.flatnonzero(status != OK)
    if not failed.size or (problem.batch and problem.on_failure == "record"):
        return failed
    k = failed[0]
    where = ""
    if problem.batch:
        where = (f"run {k} of {status.size} (q_initial={problem.q_initial[k].tolist()}, "
                 f"dq_initial={problem.dq_initial[k].tolist()}; {failed.size} runs failed): ")
    what = out.details.get(int(k), f"{STATUS_TEXT[status[k]]} at t = {out.stats[k, ST_T_END]:.6g} s")
    if status[k] == MAX_STEPS and problem.default_steps:
        what += (f" ({problem.max_steps:,} steps, the default of {out.backend}"
                 + (";" if problem.compiled else "; a Python law's steps are slow: compile it with numba.njit, or")
                 + " give max_steps to go on; a law that spins the robot up needs ever more steps)")
    raise SimulationError(f"simulation failed: {where}{what}.")


def _finals(problem: _Problem, out: _Outcome) -> dict:
    """The final values and indices of every run, and its settling times (``t_settle``: 0 when never
    above the tolerance, inf when above it at the end)."""
    t_final, y = problem.t_final, out.y
    q0_T, dq0_T, _ = problem.reference.evaluate(t_final)
    settle = [np.where(c < 0, 0.0, np.where(c >= t_final * (1 - 1e-15), np.inf, c))
              for c in (out.stats[:, ST_T_SETTLE], out.stats[:, ST_T_SETTLE_MODULO])]
    return dict(q_final=y[:, Y_Q:Y_Q + 3], dq_final=y[:, Y_DQ:Y_DQ + 3],
                e_final=y[:, Y_Q:Y_Q + 3] - q0_T, de_final=y[:, Y_DQ:Y_DQ + 3] - dq0_T,
                isi=y[:, Y_ISI], rmse_e=np.sqrt(y[:, Y_E2] / t_final), rmse_de=np.sqrt(y[:, Y_DE2] / t_final),
                isi_feedforward=y[:, Y_FEEDFORWARD], isi_stabilizing=y[:, Y_STABILIZING],
                t_settle=settle[0], t_settle_modulo=settle[1] if problem.settle_period is not None else None)


def _batch_result(problem: _Problem, out: _Outcome, failed) -> BatchResult:
    finals = _finals(problem, out)
    for key in ("q_final", "dq_final", "e_final", "de_final", "isi", "rmse_e", "rmse_de", "isi_feedforward",
                "isi_stabilizing"):
        finals[key][failed] = np.nan
    stats, given = out.stats, problem.given
    return BatchResult(q_initial=problem.q_initial, dq_initial=problem.dq_initial, **finals,
                       settle_tol=problem.settle_tol, settle_period=problem.settle_period,
                       status=stats[:, ST_STATUS].astype(int), t_end=stats[:, ST_T_END],
                       nfev=stats[:, ST_NFEV].astype(int), nsteps=stats[:, ST_NSTEPS].astype(int),
                       nrejected=stats[:, ST_NREJECTED].astype(int), t=problem.t_eval,
                       y=out.y_eval if problem.t_eval.size else None, t_final=problem.t_final,
                       params=given["params"], controller_params=(given["controller_params"]
                                                                  if given["controller_params"] is not None
                                                                  else given["params"]),
                       input_limit=problem.limits, controller=given["controller"], reference=problem.reference,
                       backend=out.backend, rtol=problem.rtol, atol=problem.atol)


def _single_result(problem: _Problem, out: _Outcome) -> SimulationResult:
    finals = {k: (v[0] if v.ndim == 2 else float(v[0])) for k, v in _finals(problem, out).items() if v is not None}
    t_eval, reference = problem.t_eval, problem.reference
    yk = out.y_eval[0]
    q, dq = yk[:, Y_Q:Y_Q + 3], yk[:, Y_DQ:Y_DQ + 3]
    q_ref, dq_ref, ddq_ref = reference.evaluate(t_eval)
    controller, model = problem.controllers[0], problem.models[0]
    if problem.law is not None:
        def controls():
            return controller.parts(t_eval, q, dq, model, reference)
    else:
        def controls():
            return controller.parts_on(q, dq, model, q_ref, dq_ref, ddq_ref)
    stats = out.stats[0]
    solver = SolverStats(backend=out.backend, rtol=problem.rtol, atol=problem.atol, nfev=int(stats[ST_NFEV]),
                         nsteps=int(stats[ST_NSTEPS]), nrejected=int(stats[ST_NREJECTED]),
                         message="The solver successfully reached the end of the integration interval.")
    finals.setdefault("t_settle_modulo", None)
    return SimulationResult(t=t_eval, q=q, dq=dq, e=q - q_ref, de=dq - dq_ref, _controls=controls,
                            running=yk[:, Y_ISI:], **finals, settle_tol=problem.settle_tol,
                            settle_period=problem.settle_period, t_final=problem.t_final,
                            params=problem.params[0], controller_params=model,
                            input_limit=float(problem.limits[0]), controller=controller, reference=reference,
                            stats=solver)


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
        Tolerances of the DOP853 error control. In the compiled integrator every run of a batch
        meets them on its own; on scipy's path the runs of a batch share their steps and one error
        norm (see the module's description).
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
        The parameters the controller believes (by default the plant's ``params``): those of its
        feedforward :math:`U^{(0)}`, of computed torque's model, and the wheel distance of its
        :math:`P^{-1}` (the plant receives :math:`P U` through its own wheels). E.g. ``d = 0`` for
        the centered-mass design of [24] of the paper run on the displaced plant, or a wrong load
        offset.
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
    problem = _problem(controller=controller, q_initial=q_initial, dq_initial=dq_initial, t_final=t_final,
                       params=params, reference=reference, rtol=rtol, atol=atol, t_eval=t_eval, n_points=n_points,
                       max_step=max_step, settle_tol=settle_tol, settle_period=settle_period,
                       max_steps=max_steps, blowup=blowup, on_failure=on_failure,
                       controller_params=controller_params, input_limit=input_limit, progress=progress,
                       memory_share=memory_share)
    outcome = _run(problem)
    failed = _raise_failure(problem, outcome)
    return _batch_result(problem, outcome, failed) if problem.batch else _single_result(problem, outcome)

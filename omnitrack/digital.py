r"""The controllers, and laws of your own, as a digital controller runs them: sampled, with a zero-order
hold, from noisy poses.

:func:`simulate` treats a controller as a continuous function of the exact state. A real one
samples: every :math:`T_s = 1/f_s` seconds it reads the pose :math:`q(t_k) + n_k` (with
measurement noise :math:`n_k`), estimates the velocity where its law needs it, computes the wheel
inputs and holds them until the next sample,

.. math::

    U(t) = U_k = \kappa\big(t_k,\; q(t_k) + n_k,\; \hat{\dot q}_k\big), \qquad t_k \le t < t_{k+1},

while the robot (2.6) moves on in continuous time. :func:`simulate_sampled` integrates exactly
that: the hold intervals one after another, each with classical Runge-Kutta steps of at most
``max_step`` seconds (the inputs are constant inside an interval, so the robot's motion is smooth
there), with the same running integrals as :func:`simulate` (ISI of the held, applied inputs;
:math:`\|e\|^2` and :math:`\|\dot e\|^2` of the true state). As the rate grows the result tends to the
continuous one (``tests/core/test_digital.py`` measures the first-order approach).

The velocity estimate :math:`\hat{\dot q}_k` is one of

- ``"exact"``: the true rate (a perfect velocity sensor);
- ``"difference"``: the backward difference :math:`(\tilde q_k - \tilde q_{k-1})/T_s` of the
  measured poses;
- ``"filtered"``: that difference through the first-order low-pass filter with time constant
  ``filter_time`` (discretized as :math:`\hat v_k = \hat v_{k-1} + \frac{T_s}{\tau + T_s}(d_k - \hat v_{k-1})`).

At :math:`t_0 = 0` every estimate starts from the true initial rate. Only the unbounded controller
(3.1) and computed torque use the velocity; the bounded, PD+ and cylindrical controllers use the
measured pose and the reference alone.

A real controller also needs time to compute: with a computation ``delay`` :math:`D` the inputs of
the sample :math:`t_k` apply from :math:`t_k + D` to :math:`t_{k+1} + D` (a delay need not be a
whole number of periods; before the first inputs apply the wheels get none, :math:`U = 0`). The
hold and the delay make the inputs act on a state older than the one they are applied to; a
controller can compensate by predicting it, ``predict="apply"`` to the moment its inputs apply
(:math:`\tau = D`) or ``predict="mid-hold"`` to the middle of their hold
(:math:`\tau = D + T_s/2`), along the velocity estimate (``predict_rate="measured"``) or along the
reference (``"reference"``):

.. math::

    \hat q_k = \tilde q_k + \tau\, \hat{\dot q}_k \quad\text{or}\quad
    \hat q_k = \tilde q_k + \tau\, \dot q^{(0)}(t_k),\;\;
    \hat v_k = \hat{\dot q}_k + (\tau + \lambda)\, \ddot q^{(0)}(t_k),
    \qquad U_k = \kappa\big(t_k + \tau,\; \hat q_k,\; \hat v_k\big),

the law then evaluated at :math:`t_k + \tau`, with the reference there. Along the measured rate the
velocity is handed over as estimated (:math:`\hat v_k = \hat{\dot q}_k`: there is no measured
acceleration); along the reference it is carried by the reference's acceleration over the lead
plus the estimate's own lag :math:`\lambda` (0 for the exact velocity, :math:`T_s/2` for the
backward difference, :math:`T_s/2` plus the time constant when filtered). The reference's
prediction needs no velocity at all.

A law of your own, :math:`\kappa(t, q, \dot q, \text{ref})` as
:func:`~omnitrack.simulation.simulate` takes it, is sampled the same way: at :math:`t_k` it receives
the measured pose, the velocity estimate and the reference :math:`(q_0, \dot q_0, \ddot q_0)(t_k)`
(with a prediction, the predicted state at :math:`t_k + \tau` and the reference there). A Python law
is called exactly once per sample, so it may keep a state (an integral, a filter); a compiled law is
also run once as plain Python at the first sample, as a check.
Compiled with ``numba.njit`` it runs inside the compiled sampled loop (the loop is compiled once,
into the cache, for every law; a new law costs its adapter's compilation); a Python law is called
from Python at each sample while compiled code integrates the hold intervals. Its output is checked
at every sample as :func:`~omnitrack.simulation.simulate` checks it.
"""
from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from . import _kernels
from ._layout import (AWAITING_INPUTS, LAW_OUTPUT, LEAD_NONE, LEAD_RATE, LOOP_BOUND, LOOP_MODEL, LOOP_PLANT, N_AUG, N_LOOP,
                      N_RECORDS, N_SAMPLED_STATS, N_SAMPLING, N_WORK, OK, PHASE_GIVEN, REC_ESTIMATE, REC_INPUTS,
                      REC_MEASURED, REC_PREDICTED, REC_PREDICTED_RATE, REC_STATE, SA_BLOWUP, SA_DELAY_FRACTION, SA_DELAY_PERIODS, SA_LEAD,
                      SA_LEAD_SOURCE, SA_PERIOD, SA_VELOCITY_LEAD, SA_SAMPLES, SA_SMOOTHING, SA_STEPS_AFTER, SA_STEPS_BEFORE, SA_STOP,
                      SA_SUBSTEPS, SA_VELOCITY, SD_PHASE, SD_SAMPLES, SD_STATUS, SD_T_END, VELOCITY, W_AT_DQ,
                      W_AT_Q, W_AT_U, W_DQ, W_Q, W_REF, W_REF_DDQ, W_REF_DQ, W_T, Y_DE2, Y_DQ, Y_E2, Y_ISI, Y_Q)
from ._results import STATUS_TEXT, Value, pandas_for, summary
from ._validation import DEFAULT_MEMORY_SHARE, check_memory, nonnegative_float, positive_float, states
from ._validation import memory_share as memory_share_checked
from .controllers import BuiltinController, ControlLaw, LawFailure, _strided, read_only
from .parameters import RobotParameters
from .reference import HarmonicReference, SampledReference
from .simulation import DEFAULT_BLOWUP, SimulationError, _check_controllers

__all__ = ["SampledRun", "simulate_sampled", "VELOCITY_ESTIMATES", "PREDICTIONS", "PREDICTION_RATES"]

#: The velocity estimates :func:`simulate_sampled` offers.
VELOCITY_ESTIMATES = tuple(VELOCITY)  # "exact", "difference", "filtered"
#: How far ahead it can predict the pose: to the moment the inputs apply, or to the middle of their hold.
PREDICTIONS = ("apply", "mid-hold")
#: The rates it can predict along: the velocity estimate, or the reference's rate.
PREDICTION_RATES = tuple(LEAD_RATE)  # "measured", "reference"


@dataclasses.dataclass(frozen=True, eq=False)
class SampledRun(Value):
    """One run of a sampled controller, at its sample times ``t`` (s).

    Attributes
    ----------
    t : ndarray, shape (n + 1,)
        The sample times ``k / rate``, from 0 to ``t_final``.
    q, dq, e, de : ndarray, shape (n + 1, 3)
        The true state, its rate and the tracking errors at the sample times.
    q_measured, dq_estimated, U : ndarray, shape (n, 3)
        What the controller read at ``t[k]``, the velocity it estimated, and the wheel inputs
        (N) it computed there (before any ``input_limit``), held over ``[t[k], t[k+1])`` shifted
        by the ``delay``.
    q_predicted, dq_predicted : ndarray, shape (n, 3)
        The pose and the velocity the law was given: without a prediction ``q_measured`` and
        ``dq_estimated``; along the measured rate the pose carried ``lead`` seconds along the
        estimate and the estimate itself; along the reference the pose carried ``lead`` seconds along
        its rate and the estimate along its acceleration, over the lead plus the estimate's own lag.
    delay, lead : float
        The computation delay and how far ahead the pose was predicted (0 without), s.
    predict, predict_rate : str or None
        The prediction asked for (``"apply"`` or ``"mid-hold"``) and its rate (``"measured"`` or
        ``"reference"``); None without one.
    isi, rmse_e, rmse_de : float
        The indices of section 4 over ``[0, t_final]``, integrated in continuous time.
    t_settle : float
        The first sample time after which ``||e||`` stays below ``settle_tol`` at every sample
        (``inf`` if it is above at ``t_final``).
    controller : BuiltinController or ControlLaw
        What ran: the built-in controller, or the law (a bare function wrapped in a
        :class:`~omnitrack.controllers.ControlLaw`).
    q_final, dq_final, e_final, de_final : ndarray, shape (3,)
        The true state and the errors at ``t_final`` (properties), as in
        :class:`~omnitrack.simulation.SimulationResult`.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    e: np.ndarray
    de: np.ndarray
    q_measured: np.ndarray
    dq_estimated: np.ndarray
    U: np.ndarray
    q_predicted: np.ndarray
    dq_predicted: np.ndarray
    isi: float
    rmse_e: float
    rmse_de: float
    t_settle: float
    settle_tol: float
    rate: float
    noise: tuple
    velocity: str
    delay: float
    lead: float
    predict: str | None
    predict_rate: str | None
    controller: BuiltinController | ControlLaw
    params: RobotParameters
    input_limit: float

    @property
    def t_final(self) -> float:
        """The horizon, s (the last sample time)."""
        return float(self.t[-1])

    @property
    def q_final(self) -> np.ndarray:
        return self.q[-1]

    @property
    def dq_final(self) -> np.ndarray:
        return self.dq[-1]

    @property
    def e_final(self) -> np.ndarray:
        return self.e[-1]

    @property
    def de_final(self) -> np.ndarray:
        return self.de[-1]

    def to_frame(self):
        """The run at its sample times as a pandas DataFrame, one row per sample time.

        Columns: ``t`` (s); ``q1, q2, q3`` (m, m, rad), ``dq1, ...``, ``e1, ...``, ``de1, ...`` of the
        true state; ``q1_measured, ...`` and ``dq1_estimated, ...``, what the controller read at that
        sample and its velocity estimate; ``q1_predicted, ...`` and ``dq1_predicted, ...``, what its
        law was given;
        ``U1, U2, U3`` (N), the inputs it computed there. No sample is taken at ``t_final``, so the
        last row has NaN in those columns.

        Examples
        --------
        >>> from omnitrack import BoundedController
        >>> run = simulate_sampled(BoundedController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 0.1,
        ...                        rate=100.0)
        >>> frame = run.to_frame()
        >>> frame.shape, list(frame.columns[-3:])
        ((11, 28), ['U1', 'U2', 'U3'])
        """
        pd = pandas_for("to_frame")
        last = np.full((1, 3), np.nan)
        columns = {"t": self.t}
        for name, values in (("q", self.q), ("dq", self.dq), ("e", self.e), ("de", self.de),
                             ("q_measured", self.q_measured), ("dq_estimated", self.dq_estimated),
                             ("q_predicted", self.q_predicted), ("dq_predicted", self.dq_predicted), ("U", self.U)):
            if values.shape[0] < self.t.size:
                values = np.concatenate([values, last])
            if "_" in name:
                base, suffix = name.split("_")
                columns.update({f"{base}{j + 1}_{suffix}": values[:, j] for j in range(3)})
            else:
                columns.update({f"{name}{j + 1}": values[:, j] for j in range(3)})
        return pd.DataFrame(columns)

    def summary(self) -> dict:
        """The final values and indices as plain Python numbers, as
        :meth:`~omnitrack.simulation.SimulationResult.summary` gives them, with the sampling."""
        return summary(self, rate=self.rate, velocity=self.velocity, pose_noise=list(self.noise), delay=self.delay,
                       predict=self.predict, predict_rate=self.predict_rate, lead=self.lead)


def _noise(pose_noise, n_samples: int, seed) -> tuple:
    """``(noise, sigma)``: the measurement noise of every sample, shape (n_samples, 3), and its standard
    deviations (m, m, rad), from ``pose_noise`` (one number for x and y, or three) and ``seed``."""
    try:
        sigma = np.asarray(pose_noise, dtype=float) if np.ndim(pose_noise) else None
    except (TypeError, ValueError):
        sigma = np.full(1, np.nan)  # refused below, with the argument's name
    if sigma is None:
        value = nonnegative_float(pose_noise[()] if isinstance(pose_noise, np.ndarray) else pose_noise, "pose_noise")
        sigma = np.array([value, value, 0.0])
    elif sigma.shape != (3,) or not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
        raise ValueError("`pose_noise` must be a non-negative number (m, on x and y) or three "
                         f"non-negative standard deviations (m, m, rad), got {pose_noise!r}.")
    try:  # checked with or without noise: a seed that means nothing is refused as well
        if isinstance(seed, bool):
            raise TypeError("a bool is not a seed")
        generator = np.random.default_rng(seed)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"`seed` must be a non-negative integer, a sequence of them or a numpy Generator, "
                         f"got {seed!r} ({exc}).") from None
    if not np.any(sigma > 0):
        return np.zeros((n_samples, 3)), tuple(float(v) for v in sigma)
    return generator.normal(0.0, 1.0, (n_samples, 3)) * sigma, tuple(float(v) for v in sigma)


def simulate_sampled(controller, q_initial, dq_initial, t_final: float, *, rate: float,
                     pose_noise=0.0, velocity: str = "difference", filter_time: float = 0.0, seed=None,
                     delay: float = 0.0, delay_samples: float | None = None, predict: str | None = None,
                     predict_rate: str | None = None, params: RobotParameters | None = None, reference=None,
                     input_limit: float | None = None, max_step: float = 1e-3, settle_tol: float = 0.01,
                     blowup: float = DEFAULT_BLOWUP, memory_share: float = DEFAULT_MEMORY_SHARE) -> SampledRun:
    r"""Simulate a controller run digitally: sampled at ``rate`` Hz with a zero-order hold.

    Parameters
    ----------
    controller : BuiltinController, ControlLaw or callable
        One of the built-in controllers, or a law of your own ``law(t, q, dq, ref) -> U`` as
        :func:`~omnitrack.simulation.simulate` takes it (a function or a
        :class:`~omnitrack.controllers.ControlLaw`). Either is evaluated once per sample ``t_k``,
        on what the controller sees there: ``q`` the measured pose (with its noise), ``dq`` the
        velocity estimate, and ``ref = (q0, dq0, ddq0)`` the reference at ``t_k`` (with ``predict``,
        the predicted state, at ``t_k`` plus the prediction's lead, with the reference there). A law
        compiled with ``numba.njit`` runs inside the compiled sampled integrator, at about the
        built-in controllers' speed; any other is called from Python once per sample (the hold
        intervals still integrated by compiled code).
    q_initial, dq_initial : array_like, shape (3,)
        The true initial state.
    t_final : float
        Horizon, s; a whole number of sample periods (``t_final * rate`` an integer to a relative
        1e-9).
    rate : float
        Sampling rate, Hz.
    pose_noise : float or sequence of 3 floats
        Standard deviation of the white Gaussian noise on each measured pose: one number for x
        and y (m, the angle exact) or three (m, m, rad).
    velocity : {"exact", "difference", "filtered"}
        The velocity estimate (see the module's description).
    filter_time : float
        Time constant of the ``"filtered"`` estimate, s (``> 0`` for it, ``0`` otherwise).
    seed : int or numpy.random.Generator seed, optional
        Seed of the measurement noise.
    delay : float
        The computation delay, s: the inputs of the sample ``t_k`` apply from ``t_k + delay`` to
        ``t_{k+1} + delay`` (no input before the first applies). Less than ``t_final``.
    delay_samples : float, optional
        The delay in sample periods instead (``delay = delay_samples / rate``; give one of the two).
        A delay within 1e-9 of a period of a whole number of periods is that number.
    predict : {"apply", "mid-hold"}, optional
        Compensate the hold and the delay: the law gets the measured state predicted to the moment
        its inputs apply (``t_k + delay``) or to the middle of their hold (``t_k + delay + T_s/2``)
        and is evaluated at that time, with the reference there (see the module's description).
    predict_rate : {"measured", "reference"}, optional
        What the prediction follows: the velocity estimate (the default with ``predict``; the
        velocity itself handed over as estimated) or the reference's rate and acceleration at
        ``t_k`` (the pose predicted without any velocity). Only with ``predict``.
    params, reference, input_limit, settle_tol, blowup
        As in :func:`omnitrack.simulation.simulate`, for one run: one robot, a harmonic or a
        sampled reference, one bound (None or ``inf`` for none).
    max_step : float
        Longest Runge-Kutta step inside a hold interval, s.
    memory_share : float
        The largest share, in ``(0, 1]``, of the machine's physical memory that the records of the
        samples (about 400 bytes a sample) may take; a run estimated above it is refused before
        any work, with the estimate.

    Returns
    -------
    SampledRun

    Raises
    ------
    SimulationError
        When the state becomes non-finite or passes ``blowup``, or a law fails at a sample: it
        returns anything but three finite numbers or raises. The message names the law, the time it
        was called at (the sample's, plus the prediction's lead with ``predict``), what it returned
        (or raised) and the ``q`` and ``dq`` it was given there (the measured pose and the velocity
        estimate, or their predictions); a law's exception is the error's cause. A law is called at
        every sample, also at those whose inputs would apply only after ``t_final``.
    TypeError, ValueError
        A law of the wrong signature, one whose output is not of shape (3,), one that writes into
        its arguments or (compiled) reads past them, as :func:`~omnitrack.simulation.simulate`
        refuses them.

    Examples
    --------
    The bounded controller (4.5) on Table 1's set-up, run at 100 Hz from exact poses:

    >>> from omnitrack import BoundedController
    >>> run = simulate_sampled(BoundedController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 20.0,
    ...                        rate=100.0, velocity="exact")
    >>> run.t.shape, run.U.shape
    ((2001,), (2000, 3))

    A law of your own compiled with numba, here the bounded controller's form written with
    :mod:`omnitrack.lawkit`, sampled at 100 Hz from noisy poses: it runs as the built-in does.

    >>> import numba, numpy as np
    >>> from omnitrack import RobotParameters, lawkit
    >>> PAR = RobotParameters.paper().kernel_vector()
    >>> @numba.njit
    ... def bounded_law(t, q, dq, ref):
    ...     q0, dq0, ddq0 = ref
    ...     f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
    ...     return lawkit.wheel_inputs(q[2], f[0] - 32.0 * np.arctan(q[0] - q0[0]),
    ...                                f[1] - 32.0 * np.arctan(q[1] - q0[1]),
    ...                                f[2] - 1.5 * np.arctan(q[2] - q0[2]), PAR)
    >>> setup = dict(q_initial=(101, -98, -2.21), dq_initial=(25, -15, 20), t_final=20.0, rate=100.0,
    ...              pose_noise=0.01, seed=1)
    >>> law = simulate_sampled(bounded_law, **setup)
    >>> builtin = simulate_sampled(BoundedController((32, 32, 1.5)), **setup)
    >>> law.controller
    ControlLaw('bounded_law', compiled=True)
    >>> bool(abs(law.isi / builtin.isi - 1) < 1e-12)
    True
    """
    controller, law = _controller(controller)
    t_final, n_samples, period, substeps = _timing(t_final, rate, max_step)
    check_memory(n_samples * _BYTES_PER_SAMPLE, memory_share_checked(memory_share),
                 f"`t_final` * `rate` = {n_samples:,} samples", "sample at a lower `rate` or over a shorter `t_final`")
    rate = float(rate)  # checked by _timing
    smoothing = _smoothing(velocity, filter_time, period)
    settle_tol = positive_float(settle_tol, "settle_tol")
    blowup = positive_float(blowup, "blowup")
    sampling = np.zeros(N_SAMPLING)
    sampling[SA_PERIOD], sampling[SA_SAMPLES], sampling[SA_SUBSTEPS] = period, n_samples, substeps
    sampling[SA_BLOWUP], sampling[SA_VELOCITY], sampling[SA_SMOOTHING] = blowup, VELOCITY[velocity], smoothing
    delay = _delay(delay, delay_samples, period, max_step, t_final, sampling)
    predict, predict_rate = _prediction(predict, predict_rate, delay, period, velocity, filter_time, sampling)
    lead = float(sampling[SA_LEAD])
    q_initial = states(q_initial, "q_initial")
    dq_initial = states(dq_initial, "dq_initial")
    if q_initial.shape != (3,) or dq_initial.shape != (3,):
        raise ValueError("`q_initial` and `dq_initial` must have shape (3,): one run at a time.")
    params, reference = _plant(params, reference, t_final, (n_samples - 1) * period + lead)
    limit = math.inf if input_limit is None or _is_inf(input_limit) else positive_float(input_limit, "input_limit")
    if max(np.max(np.abs(q_initial)), np.max(np.abs(dq_initial))) > blowup:
        raise ValueError(f"the initial state lies beyond the blow-up bound `blowup` = {blowup:g}.")
    noise, sigma = _noise(pose_noise, n_samples, seed)
    from . import _compiled

    loop = np.empty(N_LOOP)
    loop[LOOP_PLANT:LOOP_MODEL] = loop[LOOP_MODEL:LOOP_BOUND] = params.kernel_vector()
    loop[LOOP_BOUND] = limit
    y = np.zeros(N_AUG)
    y[Y_Q:Y_Q + 3], y[Y_DQ:Y_DQ + 3] = q_initial, dq_initial
    records = [np.full((n_samples + 1 if r == REC_STATE else n_samples, N_AUG if r == REC_STATE else 3), np.nan)
               for r in range(N_RECORDS)]
    records[REC_STATE][0] = y
    stats = np.zeros(N_SAMPLED_STATS)
    work = np.zeros(N_WORK + (0 if law is None or law.gains is None else law.gains.size))
    system = (loop, np.array(reference.kernel_vector()), _kernels.LAW if law is not None else controller.kind,
              (np.zeros(0) if law.gains is None else np.array(law.gains)) if law is not None
              else controller.gains_vector(), work)
    run = _Run(system, y, sampling, noise, tuple(records), stats)
    if law is None:
        _run_in_chunks(_compiled.integrate_sampled, run)
    else:
        _first_sample(law, run, reference, lead)
        if law.compiled:
            _run_compiled_law(law, run, period, lead)
        else:
            _run_python_law(law, run, period, lead)
    status = int(stats[SD_STATUS])
    if status == LAW_OUTPUT:
        failure = LawFailure(law, work[W_T], work[W_AT_Q:W_AT_Q + 3], work[W_AT_DQ:W_AT_DQ + 3],
                             f"returned U = {work[W_AT_U:W_AT_U + 3].tolist()}", output=True)
        raise SimulationError(f"simulation failed: {failure.text}.")
    if status != OK:
        raise SimulationError(f"simulation failed: {STATUS_TEXT[status]} at t = {stats[SD_T_END]:.6g} s.")
    Y = records[REC_STATE]
    t = np.arange(n_samples + 1) * period
    q0, dq0, _ = reference.evaluate(t)
    e = Y[:, Y_Q:Y_Q + 3] - q0
    above = np.flatnonzero(np.linalg.norm(e, axis=1) >= settle_tol)
    t_settle = 0.0 if above.size == 0 else (math.inf if above[-1] == n_samples else float(t[above[-1] + 1]))
    final = Y[-1]
    return SampledRun(t=t, q=Y[:, Y_Q:Y_Q + 3], dq=Y[:, Y_DQ:Y_DQ + 3], e=e, de=Y[:, Y_DQ:Y_DQ + 3] - dq0,
                      q_measured=records[REC_MEASURED], dq_estimated=records[REC_ESTIMATE], U=records[REC_INPUTS],
                      q_predicted=records[REC_PREDICTED], dq_predicted=records[REC_PREDICTED_RATE],
                      isi=float(final[Y_ISI]),
                      rmse_e=float(np.sqrt(final[Y_E2] / t_final)), rmse_de=float(np.sqrt(final[Y_DE2] / t_final)),
                      t_settle=t_settle, settle_tol=settle_tol, rate=rate, noise=sigma, velocity=velocity,
                      delay=delay, lead=lead, predict=predict, predict_rate=predict_rate,
                      controller=controller if law is None else law, params=params, input_limit=limit)


def _is_inf(value) -> bool:
    """Whether ``value`` is the number +inf (no bound, as :func:`~omnitrack.simulation.simulate` takes it)."""
    try:
        return not isinstance(value, (str, bool)) and float(value) == math.inf
    except (TypeError, ValueError):
        return False


def _controller(controller):
    """``(controller, law)``: a built-in controller and None, or the law as a ControlLaw (checked as
    :func:`~omnitrack.simulation.simulate` checks them)."""
    if isinstance(controller, type) and issubclass(controller, BuiltinController):
        raise TypeError(f"`controller` must be a controller, not its class: got {controller.__name__}; build one "
                        f"with its gains, e.g. {controller.__name__}(gamma=...).")
    if isinstance(controller, (str, bytes)) or not (isinstance(controller, BuiltinController) or callable(controller)):
        raise TypeError("`controller` must be a built-in controller (UnboundedController, BoundedController, "
                        "PDPlusController, CylindricalController or ComputedTorqueController) or a law "
                        f"law(t, q, dq, ref) -> U, got {controller!r}.")
    (checked,), _ = _check_controllers(controller, 1)
    return (checked, None) if isinstance(checked, BuiltinController) else (checked, checked)


def _law_arguments(work, compiled: bool):
    """The arguments a law was handed at a sample, from the work row: ``(q, dq, ref)``, copies it
    cannot write into, as :meth:`~omnitrack.controllers.ControlLaw.inputs` hands them over (for a
    Python law, views of one read-only copy of the row: one copy a sample instead of five)."""
    if compiled:
        row, cut = work, _strided
    else:
        row, cut = read_only(work), lambda v: v
    q, dq = cut(row[W_Q:W_Q + 3]), cut(row[W_DQ:W_DQ + 3])
    return q, dq, tuple(cut(row[s:s + 3]) for s in (W_REF, W_REF_DQ, W_REF_DDQ))


class _Run(NamedTuple):
    """The arrays of one sampled run, as the compiled loop takes them (``_compiled.sampled_loop``):
    ``system = (loop, ref, kind, gains, work)``, the augmented state, the settings (``SA_*``), the
    noise of each sample, the records (``REC_*``) and the statistics (``SD_*``)."""

    system: tuple
    y: np.ndarray
    sampling: np.ndarray
    noise: np.ndarray
    records: tuple
    stats: np.ndarray

    @property
    def work(self) -> np.ndarray:
        return self.system[-1]


def _first_sample(law, run: _Run, reference, lead):
    """Run the loop to its first sample (measured and predicted, no step taken), and check the law there
    on what it is handed, as :func:`~omnitrack.simulation.simulate` checks a law before any work: its
    signature, its output, and (compiled) what plain Python catches. Its inputs there become the
    sample's, so that the law is called once per sample (a law that keeps a state counts each once)."""
    from . import _compiled_law

    _run_in_chunks(_compiled_law.integrate_sampled_awaiting, run)  # pauses at sample 0 for its inputs
    q, dq, ref = _law_arguments(run.work, law.compiled)
    law.precheck(lead, q, dq, reference)
    gains = None if law.gains is None or not law.compiled else _strided(law.gains)  # as the loop hands them over
    try:
        run.records[REC_INPUTS][0] = law.evaluate(lead, q, dq, ref, gains)
    except LawFailure as failure:
        raise SimulationError(f"simulation failed: {failure.text}.") from failure.__cause__
    run.stats[SD_PHASE] = PHASE_GIVEN


def _run_python_law(law, run: _Run, period, lead):
    """The sampled loop of a Python law, from its first sample's given inputs on: at each sample the
    compiled loop pauses with the law's arguments in the work row, the law gives the inputs (checked by
    ControlLaw.evaluate) for the time ``lead`` after the sample, and the loop goes on from there."""
    from . import _compiled_law

    held, stats = run.records[REC_INPUTS], run.stats
    _run_in_chunks(_compiled_law.integrate_sampled_awaiting, run)
    while stats[SD_STATUS] == AWAITING_INPUTS:
        k = int(stats[SD_SAMPLES])
        try:
            held[k] = law.evaluate(k * period + lead, *_law_arguments(run.work, False))
        except LawFailure as failure:
            raise SimulationError(f"simulation failed: {failure.text}.") from failure.__cause__
        stats[SD_PHASE] = PHASE_GIVEN
        _run_in_chunks(_compiled_law.integrate_sampled_awaiting, run)


def _run_compiled_law(law, run: _Run, period, lead):
    """The compiled sampled integrator under a compiled law. An exception the law raises leaves the
    sample it was at in the statistics: the law is run once more there from Python, which reports
    it as for a Python law (or, if the law does not raise again, the exception with the time)."""
    from . import _compiled_law

    function = _compiled_law.law_function(law.law, law.gains is not None)
    try:
        _run_in_chunks(_compiled_law.entry(_compiled_law.integrate_sampled), run, function)
    except Exception as exc:
        t = int(run.stats[SD_SAMPLES]) * period + lead
        try:
            # the law's gains as the loop handed them over (a strided copy: the compiled law's own type)
            law.evaluate(t, *_law_arguments(run.work, True), None if law.gains is None else _strided(law.gains))
        except LawFailure as failure:
            raise SimulationError(f"simulation failed: {failure.text}.") from failure.__cause__
        when = f"at t = {t:.6g} s" + (f" (its sample's time plus the prediction's lead, {lead:g} s)" if lead else "")
        raise SimulationError(f"simulation failed: the control law `{law.name}` raised {type(exc).__name__}: "
                              f"{exc} {when}.") from exc


#: The Runge-Kutta steps of one call into compiled code (about a second's work): between calls the
#: interpreter runs, so that an interrupt (Ctrl-C) stops a long run.
_STEPS_PER_CALL = 1_000_000
#: The most Runge-Kutta steps a run may take (hours of work): a run beyond it is refused before any work.
_MAX_STEPS = 2_000_000_000


def _run_in_chunks(entry, run: _Run, *law):
    """``entry(*law, *run)``, the sampled loop, run up to :data:`_STEPS_PER_CALL` steps at a time:
    each call goes on from where the last stopped (``SA_STOP`` moved on), until the run ends or
    pauses for a Python law's inputs."""
    sampling, stats = run.sampling, run.stats
    n_samples = int(sampling[SA_SAMPLES])
    split = sampling[SA_DELAY_FRACTION] > 0.0
    steps = sampling[SA_STEPS_BEFORE] + sampling[SA_STEPS_AFTER] if split else sampling[SA_SUBSTEPS]
    per_call = max(1, _STEPS_PER_CALL // int(steps))
    while True:
        sampling[SA_STOP] = min(n_samples, int(stats[SD_SAMPLES]) + per_call)
        entry(*law, *run)
        if stats[SD_STATUS] != OK or int(stats[SD_SAMPLES]) >= n_samples:
            return


#: What the records of one sample take (the augmented state, the measured pose and the estimate, the
#: predicted pose and velocity, the inputs, the noise, and the result's arrays derived from them), bytes.
_BYTES_PER_SAMPLE = 400


#: The most samples, and Runge-Kutta steps in one sample's hold, a run may have.
_MAX_SAMPLES = 50_000_000
_MAX_STEPS_PER_SAMPLE = 50_000_000


def _timing(t_final, rate, max_step):
    """``(t_final, n_samples, period, substeps)``: a whole number of sample periods, each of
    ``substeps`` Runge-Kutta steps of at most ``max_step``."""
    t_final = positive_float(t_final, "t_final")
    rate = positive_float(rate, "rate")
    samples = t_final * rate
    n_samples = int(round(samples))
    if n_samples < 1 or abs(samples - n_samples) > 1e-9 * max(1.0, samples):
        raise ValueError(f"`t_final` * `rate` must be a whole number of samples, got {t_final!r} s at {rate!r} Hz.")
    if n_samples > _MAX_SAMPLES:
        raise ValueError(f"{n_samples} samples are more than {_MAX_SAMPLES:.0e}; lower `rate` or `t_final`.")
    max_step = positive_float(max_step, "max_step")
    period = 1.0 / rate
    if period / max_step > _MAX_STEPS_PER_SAMPLE:
        raise ValueError(f"a sample period of {period:g} s in steps of at most `max_step` = {max_step:g} s takes "
                         f"{period / max_step:.3g} steps; at most {_MAX_STEPS_PER_SAMPLE:.0e} are allowed (raise "
                         "`rate` or `max_step`).")
    substeps = max(1, math.ceil(period / max_step - 1e-9))
    if n_samples * substeps > _MAX_STEPS:
        raise ValueError(f"{n_samples:,} samples of {substeps:,} Runge-Kutta steps each (`t_final` * `rate` samples, "
                         f"steps of at most `max_step` = {max_step:g} s) are {n_samples * substeps:.3g} steps, more "
                         f"than the {_MAX_STEPS:.0e} a run may take (hours of work); raise `max_step` or lower "
                         "`t_final`.")
    return t_final, n_samples, period, substeps


def _delay(delay, delay_samples, period, max_step, t_final, sampling) -> float:
    """The computation delay in s, checked, and as whole periods, the fraction of one that remains
    and the Runge-Kutta steps on either side of it in an interval, into ``sampling``."""
    delay = nonnegative_float(delay, "delay")
    if delay_samples is not None:
        if delay != 0.0:
            raise ValueError(f"give the delay once: `delay` = {delay!r} s or `delay_samples` = {delay_samples!r}, "
                             "not both.")
        periods = nonnegative_float(delay_samples, "delay_samples")
    else:
        periods = delay / period
    whole = math.floor(periods)
    fraction = periods - whole
    if fraction < 1e-9 or fraction > 1.0 - 1e-9:
        whole, fraction = round(periods), 0.0
        delay = whole * period
    elif delay_samples is not None:
        delay = periods * period
    if delay >= t_final:
        raise ValueError(f"the delay ({delay:g} s) must be shorter than `t_final` ({t_final:g} s): no input "
                         "would apply within the run.")
    sampling[SA_DELAY_PERIODS], sampling[SA_DELAY_FRACTION] = whole, fraction
    if fraction > 0.0:
        sampling[SA_STEPS_BEFORE] = max(1, math.ceil(fraction * period / max_step - 1e-9))
        sampling[SA_STEPS_AFTER] = max(1, math.ceil((1.0 - fraction) * period / max_step - 1e-9))
    return delay


def _prediction(predict, predict_rate, delay, period, velocity, filter_time, sampling):
    """``(predict, predict_rate)`` checked (the rate ``"measured"`` by default with a prediction), and
    how far ahead the pose is predicted and along which rate, into ``sampling``; along the reference,
    the velocity estimate is carried by the lead plus its own lag (0 for the exact velocity, half a
    period for the backward difference, and the filter's time constant beside it when filtered)."""
    if predict is None:
        if predict_rate is not None:
            raise ValueError(f"`predict_rate` = {predict_rate!r} needs a prediction: give `predict` "
                             f"({' or '.join(map(repr, PREDICTIONS))}).")
        sampling[SA_LEAD_SOURCE] = LEAD_NONE
        return None, None
    if predict not in PREDICTIONS:
        raise ValueError(f"`predict` must be None or one of {', '.join(map(repr, PREDICTIONS))}, got {predict!r}.")
    predict_rate = "measured" if predict_rate is None else predict_rate
    if predict_rate not in PREDICTION_RATES:
        raise ValueError(f"`predict_rate` must be one of {', '.join(map(repr, PREDICTION_RATES))}, "
                         f"got {predict_rate!r}.")
    sampling[SA_LEAD] = delay + (0.5 * period if predict == "mid-hold" else 0.0)
    sampling[SA_LEAD_SOURCE] = LEAD_RATE[predict_rate]
    lag = 0.0 if velocity == "exact" else 0.5 * period + filter_time
    sampling[SA_VELOCITY_LEAD] = sampling[SA_LEAD] + lag
    return predict, predict_rate


def _smoothing(velocity, filter_time, period) -> float:
    """The gain of the ``"filtered"`` estimate's first-order filter per sample (checked with ``velocity``)."""
    if velocity not in VELOCITY_ESTIMATES:
        raise ValueError(f"`velocity` must be one of {', '.join(VELOCITY_ESTIMATES)}, got {velocity!r}.")
    filter_time = nonnegative_float(filter_time, "filter_time")
    if (velocity == "filtered") != (filter_time > 0.0):
        raise ValueError("`filter_time` must be positive with velocity='filtered' and 0 otherwise, "
                         f"got {filter_time!r} with velocity={velocity!r}.")
    return period / (filter_time + period)


def _plant(params, reference, t_final, last_law_time):
    """The robot's parameters and the reference (the paper's by default), checked: a sampled
    reference must span the run and the law's last time (its last sample's plus the prediction's lead)."""
    if params is None:
        params = RobotParameters.paper()
    if not isinstance(params, RobotParameters):
        raise TypeError("`params` must be one RobotParameters (a sampled run is one robot; run a batch as one "
                        f"call per robot), got {type(params).__name__}.")
    if reference is None:
        reference = HarmonicReference.paper()
    if not isinstance(reference, (HarmonicReference, SampledReference)):
        raise TypeError(f"`reference` must be a HarmonicReference or a SampledReference, got {reference!r}.")
    if isinstance(reference, SampledReference):
        start, end = reference.span
        if start > 0.0 or t_final > end:
            raise ValueError(f"`t_final` {t_final!r} lies beyond the sampled reference's span {reference.span}.")
        if last_law_time > end:
            raise ValueError(f"the law's last time, {last_law_time:g} s (the last sample's time plus the "
                             f"prediction's lead), lies beyond the sampled reference's span {reference.span}.")
    return params, reference

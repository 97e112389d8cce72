r"""The controllers as a digital controller runs them: sampled, with a zero-order hold, from noisy poses.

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
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._layout import (LOOP_BOUND, LOOP_MODEL, LOOP_PLANT, N_AUG, N_LOOP, N_SAMPLED_STATS, N_WORK, OK, SD_STATUS, SD_T_END,
                      VELOCITY, Y_DE2, Y_DQ, Y_E2, Y_ISI, Y_Q)
from ._results import STATUS_TEXT, Value, pandas_for, summary
from ._validation import nonnegative_float, positive_float, states
from .controllers import BuiltinController
from .parameters import RobotParameters
from .reference import HarmonicReference, SampledReference
from .simulation import DEFAULT_BLOWUP, SimulationError

__all__ = ["SampledRun", "simulate_sampled", "VELOCITY_ESTIMATES"]

#: The velocity estimates :func:`simulate_sampled` offers.
VELOCITY_ESTIMATES = tuple(VELOCITY)  # "exact", "difference", "filtered"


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
        (N) it held over ``[t[k], t[k+1])`` (before any ``input_limit``).
    isi, rmse_e, rmse_de : float
        The indices of section 4 over ``[0, t_final]``, integrated in continuous time.
    t_settle : float
        The first sample time after which ``||e||`` stays below ``settle_tol`` at every sample
        (``inf`` if it is above at ``t_final``).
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
    isi: float
    rmse_e: float
    rmse_de: float
    t_settle: float
    settle_tol: float
    rate: float
    noise: tuple
    velocity: str
    controller: BuiltinController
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
        sample; ``U1, U2, U3`` (N), the inputs it held from that sample to the next. No sample is
        taken at ``t_final``, so the last row has NaN in those columns.

        Examples
        --------
        >>> from omnitrack import BoundedController
        >>> run = simulate_sampled(BoundedController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 0.1,
        ...                        rate=100.0)
        >>> frame = run.to_frame()
        >>> frame.shape, list(frame.columns[-3:])
        ((11, 22), ['U1', 'U2', 'U3'])
        """
        pd = pandas_for("to_frame")
        last = np.full((1, 3), np.nan)
        columns = {"t": self.t}
        for name, values in (("q", self.q), ("dq", self.dq), ("e", self.e), ("de", self.de),
                             ("q_measured", self.q_measured), ("dq_estimated", self.dq_estimated), ("U", self.U)):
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
        return summary(self, rate=self.rate, velocity=self.velocity, pose_noise=list(self.noise))


def _noise(pose_noise, n_samples: int, seed) -> np.ndarray:
    try:
        sigma = np.asarray(pose_noise, dtype=float) if not np.isscalar(pose_noise) else None
    except (TypeError, ValueError):
        sigma = np.full(1, np.nan)  # refused below, with the argument's name
    if sigma is None:
        value = nonnegative_float(pose_noise, "pose_noise")
        sigma = np.array([value, value, 0.0])
    elif sigma.shape != (3,) or not np.all(np.isfinite(sigma)) or np.any(sigma < 0):
        raise ValueError("`pose_noise` must be a non-negative number (m, on x and y) or three "
                         f"non-negative standard deviations (m, m, rad), got {pose_noise!r}.")
    if not np.any(sigma > 0):
        return np.zeros((n_samples, 3))
    try:
        generator = np.random.default_rng(seed)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"`seed` must be a non-negative integer, a sequence of them or a numpy Generator, "
                         f"got {seed!r} ({exc}).") from None
    return generator.normal(0.0, 1.0, (n_samples, 3)) * sigma


def simulate_sampled(controller: BuiltinController, q_initial, dq_initial, t_final: float, *, rate: float,
                     pose_noise=0.0, velocity: str = "difference", filter_time: float = 0.0, seed=None,
                     params: RobotParameters | None = None, reference=None, input_limit: float | None = None,
                     max_step: float = 1e-3, settle_tol: float = 0.01, blowup: float = DEFAULT_BLOWUP) -> SampledRun:
    r"""Simulate a built-in controller run digitally: sampled at ``rate`` Hz with a zero-order hold.

    Parameters
    ----------
    controller : BuiltinController
        One of the built-in controllers (their laws are evaluated at the sample times).
    q_initial, dq_initial : array_like, shape (3,)
        The true initial state.
    t_final : float
        Horizon, s; a whole number of sample periods (``t_final * rate`` an integer to 1e-9).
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
    params, reference, input_limit, settle_tol, blowup
        As in :func:`omnitrack.simulation.simulate` (the reference harmonic or sampled).
    max_step : float
        Longest Runge-Kutta step inside a hold interval, s.

    Returns
    -------
    SampledRun

    Raises
    ------
    SimulationError
        When the state becomes non-finite or passes ``blowup``.

    Examples
    --------
    The bounded controller (4.5) on Table 1's set-up, run at 100 Hz from exact poses:

    >>> from omnitrack import BoundedController
    >>> run = simulate_sampled(BoundedController((32, 32, 1.5)), (101, -98, -2.21), (25, -15, 20), 20.0,
    ...                        rate=100.0, velocity="exact")
    >>> run.t.shape, run.U.shape
    ((2001,), (2000, 3))
    """
    if not isinstance(controller, BuiltinController):
        raise TypeError("`controller` must be a built-in controller (UnboundedController, BoundedController, "
                        f"PDPlusController, CylindricalController or ComputedTorqueController), got {controller!r}.")
    t_final, n_samples, period, substeps = _timing(t_final, rate, max_step)
    rate = positive_float(rate, "rate")
    smoothing = _smoothing(velocity, filter_time, period)
    settle_tol = positive_float(settle_tol, "settle_tol")
    blowup = positive_float(blowup, "blowup")
    q_initial = states(q_initial, "q_initial")
    dq_initial = states(dq_initial, "dq_initial")
    if q_initial.shape != (3,) or dq_initial.shape != (3,):
        raise ValueError("`q_initial` and `dq_initial` must have shape (3,): one run at a time.")
    params, reference = _plant(params, reference, t_final)
    limit = math.inf if input_limit is None else positive_float(input_limit, "input_limit")
    if max(np.max(np.abs(q_initial)), np.max(np.abs(dq_initial))) > blowup:
        raise ValueError(f"the initial state lies beyond the blow-up bound `blowup` = {blowup:g}.")
    from . import _compiled

    noise = _noise(pose_noise, n_samples, seed)
    loop = np.empty(N_LOOP)
    loop[LOOP_PLANT:LOOP_MODEL] = loop[LOOP_MODEL:LOOP_BOUND] = params.kernel_vector()
    loop[LOOP_BOUND] = limit
    y = np.zeros(N_AUG)
    y[Y_Q:Y_Q + 3], y[Y_DQ:Y_DQ + 3] = q_initial, dq_initial
    Y = np.full((n_samples + 1, N_AUG), np.nan)
    q_meas, dq_est, held = (np.full((n_samples, 3), np.nan) for _ in range(3))
    stats = np.zeros(N_SAMPLED_STATS)
    Y[0] = y
    system = (loop, np.array(reference.kernel_vector()), controller.kind, controller.gains_vector(), np.zeros(N_WORK))
    _compiled.integrate_sampled(system, y, (period, n_samples, substeps, blowup), noise,
                                (VELOCITY[velocity], smoothing), (Y, q_meas, dq_est, held), stats)
    status = int(stats[SD_STATUS])
    if status != OK:
        raise SimulationError(f"simulation failed: {STATUS_TEXT[status]} at t = {stats[SD_T_END]:.6g} s.")
    t = np.arange(n_samples + 1) * period
    q0, dq0, _ = reference.evaluate(t)
    e = Y[:, Y_Q:Y_Q + 3] - q0
    above = np.flatnonzero(np.linalg.norm(e, axis=1) >= settle_tol)
    t_settle = 0.0 if above.size == 0 else (math.inf if above[-1] == n_samples else float(t[above[-1] + 1]))
    final = Y[-1]
    sigma = tuple(float(v) for v in (np.full(3, pose_noise) * [1, 1, 0] if np.isscalar(pose_noise) else pose_noise))
    return SampledRun(t=t, q=Y[:, Y_Q:Y_Q + 3], dq=Y[:, Y_DQ:Y_DQ + 3], e=e, de=Y[:, Y_DQ:Y_DQ + 3] - dq0,
                      q_measured=q_meas, dq_estimated=dq_est, U=held, isi=float(final[Y_ISI]),
                      rmse_e=float(np.sqrt(final[Y_E2] / t_final)), rmse_de=float(np.sqrt(final[Y_DE2] / t_final)),
                      t_settle=t_settle, settle_tol=settle_tol, rate=rate, noise=sigma, velocity=velocity,
                      controller=controller, params=params, input_limit=limit)


def _timing(t_final, rate, max_step):
    """``(t_final, n_samples, period, substeps)``: a whole number of sample periods, each of
    ``substeps`` Runge-Kutta steps of at most ``max_step``."""
    t_final = positive_float(t_final, "t_final")
    rate = positive_float(rate, "rate")
    samples = t_final * rate
    n_samples = int(round(samples))
    if n_samples < 1 or abs(samples - n_samples) > 1e-9 * max(1.0, samples):
        raise ValueError(f"`t_final` * `rate` must be a whole number of samples, got {t_final!r} s at {rate!r} Hz.")
    if n_samples > 50_000_000:
        raise ValueError(f"{n_samples} samples are more than 5e7; lower `rate` or `t_final`.")
    max_step = positive_float(max_step, "max_step")
    period = 1.0 / rate
    if period / max_step > 50_000_000:
        raise ValueError(f"a sample period of {period:g} s in steps of at most `max_step` = {max_step:g} s takes "
                         f"{period / max_step:.3g} steps; at most 5e7 are allowed (raise `rate` or `max_step`).")
    return t_final, n_samples, period, max(1, math.ceil(period / max_step - 1e-9))


def _smoothing(velocity, filter_time, period) -> float:
    """The gain of the ``"filtered"`` estimate's first-order filter per sample (checked with ``velocity``)."""
    if velocity not in VELOCITY_ESTIMATES:
        raise ValueError(f"`velocity` must be one of {', '.join(VELOCITY_ESTIMATES)}, got {velocity!r}.")
    filter_time = nonnegative_float(filter_time, "filter_time")
    if (velocity == "filtered") != (filter_time > 0.0):
        raise ValueError("`filter_time` must be positive with velocity='filtered' and 0 otherwise, "
                         f"got {filter_time!r} with velocity={velocity!r}.")
    return period / (filter_time + period)


def _plant(params, reference, t_final):
    """The robot's parameters and the reference (the paper's by default), checked."""
    if params is None:
        params = RobotParameters.paper()
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {params!r}.")
    if reference is None:
        reference = HarmonicReference.paper()
    if not isinstance(reference, (HarmonicReference, SampledReference)):
        raise TypeError(f"`reference` must be a HarmonicReference or a SampledReference, got {reference!r}.")
    if isinstance(reference, SampledReference) and not (reference.span[0] <= 0.0 and t_final <= reference.span[1]):
        raise ValueError(f"`t_final` {t_final!r} lies beyond the sampled reference's span {reference.span}.")
    return params, reference

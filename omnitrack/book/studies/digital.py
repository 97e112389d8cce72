r"""The paper's controllers run digitally: what the hold, a computation delay, its compensation and the
measurements cost.

Every run here is :func:`omnitrack.digital.simulate_sampled`. The studies of the rate start on the
reference, so that what remains of the tracking error is what the sampling, the delay and the
measurements cost, not a start's transient. A run lasts long enough for the start-up of the hold's
own error to die out: :func:`horizon` takes :data:`TIME_CONSTANTS` closed-loop time constants
(from the slowest Floquet exponent of the loop linearized along the reference,
:func:`omnitrack.book.studies.linear.floquet`) before the late window of :data:`WINDOW` seconds over
which :func:`late_error` takes the largest :math:`\|e\|`.

A digital controller is built one of three ways (:data:`IMPLEMENTATIONS`): ``"hold"``, the law at
each sample on the pose just measured; ``"pose"``, the pose predicted to the middle of the hold
along the differenced velocity; ``"reference"``, the state predicted to the middle of the hold along
the reference (needing no velocity). Every law sees the backward difference of the measured poses
as its velocity (:data:`ESTIMATE`), as a controller without a velocity sensor does; the bounded, PD+
and cylindrical controllers do not use it.

:func:`late_errors` tabulates the late error against the rate, :func:`needed_rate` finds the lowest
rate at which it stays below a threshold, :func:`breakdown` runs the unbounded controller about its
lowest stable rate with the exact and the differenced velocity, and :func:`noise_study` repeats runs
over seeds of the pose noise.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import pandas as pd

from omnitrack import HarmonicReference, RobotParameters, SimulationError, simulate_sampled
from omnitrack._validation import positive_float

from .linear import paper_controllers

__all__ = ["CONTROLLERS", "ESTIMATE", "IMPLEMENTATIONS", "WINDOW", "TIME_CONSTANTS", "start_on_reference",
           "late_error", "time_constant", "horizon", "sampled_run", "late_errors", "needed_rate", "breakdown",
           "noise_study"]

#: The paper's four controllers with the paper's gains (the cylindrical one under the book's default reading).
CONTROLLERS = paper_controllers()
#: The velocity every law is given: the backward difference of the measured poses.
ESTIMATE = "difference"
#: How the controller is built: ``key -> (label, predict, predict_rate)`` of :func:`~omnitrack.digital.simulate_sampled`.
IMPLEMENTATIONS = {
    "hold": ("the law on the pose just measured", None, None),
    "pose": ("the pose predicted to mid-hold along the differenced velocity", "mid-hold", "measured"),
    "reference": ("the state predicted to mid-hold along the reference", "mid-hold", "reference"),
}
#: The late window, s: the last part of a run, over which the largest error is taken.
WINDOW = 10.0
#: How many of the loop's slowest time constants a run lasts before its late window.
TIME_CONSTANTS = 5.0


def start_on_reference(reference=None) -> tuple:
    """``q0(0), q0'(0)`` of the reference (the ellipse (4.2) by default), as the initial state."""
    reference = HarmonicReference.paper() if reference is None else reference
    q0, dq0, _ = reference.evaluate(0.0)
    return tuple(float(v) for v in q0), tuple(float(v) for v in dq0)


def late_error(run, window: float = WINDOW) -> float:
    """The largest ``||e||`` (m and rad together) over the last ``window`` seconds of a run."""
    window = positive_float(window, "window")
    late = run.t >= run.t[-1] - window
    return float(np.linalg.norm(run.e[late], axis=1).max())


def time_constant(controller, reference=None, params: RobotParameters | None = None) -> float:
    """The slowest closed-loop time constant near the reference, s: one over the decay rate of the
    loop linearized along ``reference`` (:func:`omnitrack.book.studies.linear.floquet`)."""
    from . import linear

    rate = linear.floquet(linear.closed_loop(controller, params, reference)).decay_rate
    if not rate > 0:
        raise ValueError(f"the loop of {controller!r} is not stable near the reference (decay rate {rate:.3g} 1/s).")
    return 1.0 / rate


def horizon(controller, reference=None, params: RobotParameters | None = None, *, window: float = WINDOW) -> float:
    """The length of a run from the reference: :data:`TIME_CONSTANTS` of :func:`time_constant` before
    the late ``window``, rounded up to whole 10 s (at least 20 s)."""
    length = window + TIME_CONSTANTS * time_constant(controller, reference, params)
    return max(20.0, 10.0 * math.ceil(length / 10.0 - 1e-9))


def _whole(rate: float, t_final: float) -> float:
    """The rate nearest ``rate`` with a whole number of samples over ``t_final``."""
    return max(1, round(rate * t_final)) / t_final


def sampled_run(controller, rate: float, t_final: float, *, implementation: str = "hold",
                delay_samples: float | None = None, delay: float = 0.0, reference=None,
                params: RobotParameters | None = None, input_limit: float | None = None, velocity: str = ESTIMATE,
                filter_time: float = 0.0, noise=0.0, seed=None, q_initial=None, dq_initial=None,
                max_step: float = 1e-3):
    """One sampled run of ``controller`` built as ``implementation`` (:data:`IMPLEMENTATIONS`), from the
    reference (or ``q_initial, dq_initial``), ``t_final`` s long, at the rate nearest ``rate`` with a
    whole number of samples; the delay in samples or in seconds (``delay``)."""
    if implementation not in IMPLEMENTATIONS:
        raise ValueError(f"`implementation` must be one of {', '.join(IMPLEMENTATIONS)}, got {implementation!r}.")
    _, predict, predict_rate = IMPLEMENTATIONS[implementation]
    if q_initial is None:
        q_initial, dq_initial = start_on_reference(reference)
    return simulate_sampled(controller, q_initial, dq_initial, t_final, rate=_whole(rate, t_final), velocity=velocity,
                            filter_time=filter_time, pose_noise=noise, seed=seed, delay=delay,
                            delay_samples=delay_samples, predict=predict,
                            predict_rate=predict_rate, params=params, reference=reference, input_limit=input_limit,
                            max_step=max_step)


def _late_or_inf(controller, rate, t_final, window, **options) -> float:
    try:
        return late_error(sampled_run(controller, rate, t_final, **options), window)
    except SimulationError:
        return math.inf


def late_errors(controllers: dict, rates: Sequence[float], *, t_final: dict, window: float = WINDOW,
                **options) -> pd.DataFrame:
    """The late error of each controller (a dict ``name -> controller``) at each rate, from the
    reference, over its own horizon ``t_final[name]``: one row per controller and rate, ``controller,
    rate, late_error`` (``inf`` for a run that blew up). ``options`` go to :func:`sampled_run`."""
    rows = [dict(controller=name, rate=_whole(rate, t_final[name]),
                 late_error=_late_or_inf(c, rate, t_final[name], window, **options))
            for name, c in controllers.items() for rate in rates]
    return pd.DataFrame(rows)


def needed_rate(controller, threshold: float, *, t_final: float, guess: float = 100.0, window: float = WINDOW,
                rel_tol: float = 0.02, low: float = 1.0, high: float = 1e5, **options) -> float:
    """The lowest rate (Hz) at which the late error from the reference stays below ``threshold``,
    assuming a faster sampler does not track worse: from ``guess`` the rate is doubled or halved until
    the bracket holds, then bisected in its logarithm to ``rel_tol``. ``inf`` if even ``high`` does not
    track; ``low`` if ``low`` does. ``options`` go to :func:`sampled_run`."""
    threshold = positive_float(threshold, "threshold")

    def good(rate):
        return _late_or_inf(controller, rate, t_final, window, **options) < threshold

    lo = hi = min(max(positive_float(guess, "guess"), low), high)
    if good(hi):
        while lo > low and good(lo / 2):
            lo /= 2
        if lo <= low:
            return float(low)
        hi, lo = lo, max(lo / 2, low)
    else:
        while hi < high and not good(hi * 2):
            hi *= 2
        if hi >= high:
            return math.inf
        lo, hi = hi, hi * 2
    while hi / lo > 1 + rel_tol:
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if good(mid) else (mid, hi)
    return _whole(hi, t_final)


def breakdown(rates: Sequence[float], *, reference, t_final: float = 400.0, window: float = 40.0,
              error=(1e-3, 1e-3, 1e-3), max_step: float = 0.01) -> pd.DataFrame:
    """The unbounded controller (3.1) with the paper's gains sampled at each rate, the velocity exact
    and differenced, from the reference plus ``error`` (m, m, rad), ``t_final`` s long: ``rate,
    velocity, late_error`` (the largest ``||e||`` over the last ``window`` s; ``inf`` past the blow-up
    bound) and ``damping_ratio``, the heading's sampled damping :math:`\\mu_3 T_s / I_s`."""
    q0, dq0 = start_on_reference(reference)
    q_start = np.asarray(q0) + np.asarray(error, dtype=float)
    controller = CONTROLLERS["unbounded"]
    inertia = RobotParameters.paper().Is
    rows = []
    for rate in rates:
        for velocity in ("exact", "difference"):
            late = _late_or_inf(controller, rate, t_final, window, velocity=velocity, reference=reference,
                                q_initial=q_start, dq_initial=dq0, max_step=max_step)
            rows.append(dict(rate=float(rate), velocity=velocity, late_error=late,
                             damping_ratio=controller.mu[2] / (rate * inertia)))
    return pd.DataFrame(rows)


def noise_study(controllers: dict, rate: float, noises: dict, seeds: Sequence[int], *, t_final: dict,
                window: float = WINDOW, starts: dict | None = None, **options) -> pd.DataFrame:
    """Each controller sampled at ``rate`` with each pose noise (``noises``: ``label -> (m, m, rad)``)
    and each seed, from the reference and from each of ``starts`` (``label -> (q, dq)``): one row per
    run, ``controller, noise, seed, start, late_error, late_position, late_heading, peak_input`` (N,
    the largest computed input), ``at_bound`` (the share of samples at which an input exceeds
    ``input_limit``, if given) and ``input_noise`` (N, the RMS change of the inputs from one sample to
    the next over the late window). ``options`` go to :func:`sampled_run`."""
    starts = {"on the reference": (None, None), **(starts or {})}
    limit = options.get("input_limit")
    rows = []
    for name, controller in controllers.items():
        for noise_label, noise in noises.items():
            for seed in seeds:
                for start_label, (q, dq) in starts.items():
                    run = sampled_run(controller, rate, t_final[name], noise=noise, seed=seed, q_initial=q,
                                      dq_initial=dq, **options)
                    late = run.t[:-1] >= run.t[-1] - window
                    e = run.e[np.r_[late, True]]
                    rows.append(dict(controller=name, noise=noise_label, seed=int(seed), start=start_label,
                                     late_error=float(np.linalg.norm(e, axis=1).max()),
                                     late_position=float(np.linalg.norm(e[:, :2], axis=1).max()),
                                     late_heading=float(np.abs(e[:, 2]).max()),
                                     peak_input=float(np.abs(run.U).max()),
                                     at_bound=(float(np.mean(np.any(np.abs(run.U) > limit, axis=1)))
                                               if limit is not None else 0.0),
                                     input_noise=float(np.sqrt(np.mean(np.diff(run.U[late], axis=0) ** 2)))))
    return pd.DataFrame(rows)

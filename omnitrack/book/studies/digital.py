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
along the velocity estimate; ``"reference"``, the state predicted to the middle of the hold along
the reference (needing no velocity). By default every law sees the backward difference of the
measured poses as its velocity (:data:`ESTIMATE`), as a controller without a velocity sensor does;
the bounded, PD+ and cylindrical controllers do not use it.

:func:`late_errors` tabulates the late error against the rate, :func:`needed_rate` finds the lowest
rate at which it stays below a threshold, :func:`breakdown` runs the unbounded controller about its
lowest stable rate with the exact and the differenced velocity, :func:`noise_study` repeats runs
over seeds of the pose noise, and :func:`late_measures` is what every one of them measures at the
end of a run (:func:`omnitrack.book.studies.protocol.digital` as well).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
import pandas as pd

from omnitrack import HarmonicReference, RobotParameters, SimulationError, simulate_sampled
from omnitrack._search import bisect_brackets
from omnitrack._validation import positive_float

from . import linear

__all__ = ["CONTROLLERS", "ESTIMATE", "Build", "IMPLEMENTATIONS", "WINDOW", "TIME_CONSTANTS", "start_on_reference",
           "late_error", "late_measures", "time_constant", "horizon", "sampled_run", "late_errors", "needed_rate",
           "breakdown", "noise_study"]

#: The paper's four controllers with the paper's gains (the cylindrical one under the book's default reading).
CONTROLLERS = linear.paper_controllers()
#: The velocity every law is given by default: the backward difference of the measured poses.
ESTIMATE = "difference"


@dataclasses.dataclass(frozen=True)
class Build:
    """How a digital controller is built: its label, and the ``predict`` and ``predict_rate`` of
    :func:`~omnitrack.digital.simulate_sampled`."""

    label: str
    predict: str | None
    predict_rate: str | None


#: The builds, by key.
IMPLEMENTATIONS = {
    "hold": Build("plain hold", None, None),
    "pose": Build("pose predicted", "mid-hold", "measured"),
    "reference": Build("state predicted", "mid-hold", "reference"),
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
    return late_measures(run, window)["late_error"]


def late_measures(run, window: float = WINDOW, input_limit: float | None = None) -> dict:
    r"""What a sampled run ends with, over its last ``window`` seconds (its sample times from
    ``t_final - window`` on): the largest ``late_error`` :math:`\|e\|` (m and rad together),
    ``late_position`` :math:`\|(e_1, e_2)\|` (m) and ``late_heading`` :math:`|e_3|` (rad), the
    ``input_noise`` (N), the RMS change of a computed input from one sample to the next, and, with
    ``input_limit``, the share of samples ``at_bound`` at which some computed input exceeds it (0
    without); over the whole run, the ``peak_input`` (N)."""
    window = positive_float(window, "window")
    late = run.t >= run.t[-1] - window
    e = run.e[late]
    inputs = run.U[late[:-1]]  # the inputs computed at the late samples (none at t_final)
    exceeds = 0.0 if input_limit is None else float(np.mean(np.any(np.abs(inputs) > input_limit, axis=1)))
    return {"late_error": float(np.linalg.norm(e, axis=1).max()),
            "late_position": float(np.linalg.norm(e[:, :2], axis=1).max()),
            "late_heading": float(np.abs(e[:, 2]).max()),
            "input_noise": float(np.sqrt(np.mean(np.diff(inputs, axis=0) ** 2))),
            "peak_input": float(np.abs(run.U).max()), "at_bound": exceeds}


def time_constant(controller, reference=None, params: RobotParameters | None = None) -> float:
    """The slowest closed-loop time constant near the reference, s: one over the decay rate of the
    loop linearized along ``reference`` (:func:`omnitrack.book.studies.linear.floquet`)."""
    rate = linear.floquet(linear.closed_loop(controller, params, reference)).decay_rate
    if not rate > 0:
        raise ValueError(f"the loop of {controller!r} is not stable near the reference (decay rate {rate:.3g} 1/s).")
    return 1.0 / rate


def horizon(controller, reference=None, params: RobotParameters | None = None, *, window: float = WINDOW) -> float:
    """The length of a run from the reference: :data:`TIME_CONSTANTS` of :func:`time_constant` before
    the late ``window``, rounded up to whole 10 s (at least 20 s)."""
    length = window + TIME_CONSTANTS * time_constant(controller, reference, params)
    return max(20.0, 10.0 * math.ceil(length / 10.0 - 1e-9))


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
    build = IMPLEMENTATIONS[implementation]
    if q_initial is None:
        q_initial, dq_initial = start_on_reference(reference)
    return simulate_sampled(controller, q_initial, dq_initial, t_final, rate=linear.whole_rate(rate, t_final),
                            velocity=velocity, filter_time=filter_time, pose_noise=noise, seed=seed, delay=delay,
                            delay_samples=delay_samples, predict=build.predict, predict_rate=build.predict_rate,
                            params=params, reference=reference, input_limit=input_limit,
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
    rows = [dict(controller=name, rate=linear.whole_rate(rate, t_final[name]),
                 late_error=_late_or_inf(c, rate, t_final[name], window, **options))
            for name, c in controllers.items() for rate in rates]
    return pd.DataFrame(rows)


def needed_rate(controller, threshold: float, *, t_final: float, guess: float = 100.0, window: float = WINDOW,
                rel_tol: float = 0.02, low: float = 1.0, high: float = 1e5, **options) -> float:
    """The lowest rate (Hz) at which the late error from the reference stays below ``threshold``,
    assuming a faster sampler does not track worse: from ``guess`` the rate is doubled or halved until
    the bracket holds, then bisected in its logarithm to ``rel_tol`` (``omnitrack._search``). ``inf`` if
    even ``high`` does not track; ``low`` if ``low`` does. ``options`` go to :func:`sampled_run`."""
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
    found = bisect_brackets(lambda rates, index: np.array([good(float(r)) for r in rates]), lo, hi,
                            midpoint="geometric", rel_tol=rel_tol)
    return linear.whole_rate(float(found.hi[0]), t_final)


def breakdown(rates: Sequence[float], *, reference, delay_samples: float = 0.0, t_final: float = 400.0,
              window: float = 40.0, error=(1e-3, 1e-3, 1e-3), max_step: float = 0.01) -> pd.DataFrame:
    """The unbounded controller (3.1) with the paper's gains sampled at each rate with the plain hold, the
    velocity exact and differenced, its inputs ``delay_samples`` late, from the reference plus ``error``
    (m, m, rad), ``t_final`` s long: ``rate, delay, velocity, late_error`` (the largest ``||e||`` over
    the last ``window`` s; ``inf`` past the blow-up bound) and ``damping_ratio``, the heading's sampled
    damping :math:`\\mu_3 T_s / I_s`."""
    q0, dq0 = start_on_reference(reference)
    q_start = np.asarray(q0) + np.asarray(error, dtype=float)
    controller = CONTROLLERS["unbounded"]
    inertia = RobotParameters.paper().Is
    rows = []
    for rate in rates:
        for velocity in ("exact", "difference"):
            late = _late_or_inf(controller, rate, t_final, window, velocity=velocity, reference=reference,
                                delay_samples=delay_samples, q_initial=q_start, dq_initial=dq0, max_step=max_step)
            rows.append(dict(rate=float(rate), delay=float(delay_samples), velocity=velocity, late_error=late,
                             damping_ratio=controller.mu[2] / (rate * inertia)))
    return pd.DataFrame(rows)


def noise_study(controllers: dict, rate: float, noises: dict, seeds: Sequence[int], *, t_final: dict,
                window: float = WINDOW, starts: dict | None = None, **options) -> pd.DataFrame:
    """Each controller sampled at ``rate`` with each pose noise (``noises``: ``label -> (m, m, rad)``)
    and each seed, from the reference and from each of ``starts`` (``label -> (q, dq)``): one row per
    run, ``controller, noise, seed, start`` and the columns of :func:`late_measures`. ``options`` go
    to :func:`sampled_run`."""
    starts = {"on the reference": (None, None), **(starts or {})}
    rows = []
    for name, controller in controllers.items():
        for noise_label, noise in noises.items():
            for seed in seeds:
                for start_label, (q, dq) in starts.items():
                    run = sampled_run(controller, rate, t_final[name], noise=noise, seed=seed, q_initial=q,
                                      dq_initial=dq, **options)
                    rows.append(dict(controller=name, noise=noise_label, seed=int(seed), start=start_label,
                                     **late_measures(run, window, options.get("input_limit"))))
    return pd.DataFrame(rows)

r"""The paper's controllers run digitally: how tracking degrades with the sampling rate and the noise.

The runs start on the reference (4.2), so that what remains of the tracking error is what the
sampling, the hold and the measurements cost, not a transient: for each controller, rate and noise
level :func:`steady_errors` reports the largest error over the last part of the horizon and the
ISI, and :func:`lowest_tracking_rate` finds by bisection (on the logarithm of the rate) the lowest
rate at which the largest late error stays below a threshold. Built on
:func:`omnitrack.digital.simulate_sampled`.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from omnitrack import (BoundedController, CylindricalController, HarmonicReference, PDPlusController,
                       SimulationError, UnboundedController, simulate, simulate_sampled)
from omnitrack._search import bisect_brackets
from omnitrack._validation import positive_float

from ..paper import GAMMA_BOUNDED, GAMMA_PDPLUS, GAMMA_UNBOUNDED, MU_UNBOUNDED

__all__ = ["CONTROLLERS", "VELOCITY", "start_on_reference", "realistic_reference", "late_error", "steady_errors",
           "lowest_tracking_rate", "summary"]

#: The paper's four controllers with the paper's gains (the cylindrical one under the book's default reading).
CONTROLLERS = {
    "unbounded": UnboundedController(GAMMA_UNBOUNDED, MU_UNBOUNDED),
    "bounded": BoundedController(GAMMA_BOUNDED),
    "pdplus": PDPlusController(GAMMA_PDPLUS),
    "cylindrical": CylindricalController(GAMMA_BOUNDED),
}
#: How each estimates the velocity it needs: only the unbounded controller (3.1) uses one.
VELOCITY = {"unbounded": "difference", "bounded": "exact", "pdplus": "exact", "cylindrical": "exact"}


def start_on_reference(reference=None) -> tuple:
    """``q0(0), q0'(0)`` of the reference (the ellipse (4.2) by default), as the initial state."""
    reference = HarmonicReference.paper() if reference is None else reference
    q0, dq0, _ = reference.evaluate(0.0)  # noqa: the reference's own start
    return tuple(float(v) for v in q0), tuple(float(v) for v in dq0)


def late_error(run, window: float) -> float:
    """The largest ``||e||`` over the last ``window`` seconds of a run (at its sample times, or its grid)."""
    window = positive_float(window, "window")
    t = run.t
    late = t >= t[-1] - window
    return float(np.linalg.norm(run.e[late], axis=1).max())


def realistic_reference() -> HarmonicReference:
    """An ellipse a real platform could follow: semi-axes 1 m and 1.5 m at 1 rad/s (speeds up to
    1.5 m/s), the heading turning at 1 rad/s."""
    return HarmonicReference.ellipse(center=(0.0, 0.0), semi_axes=(1.0, 1.5), angle0=math.pi / 4,
                                     angular_rate=1.0, frequency=1.0)


def _sampled_run(name, rate, noise, t_final, seed, filter_time, reference):
    velocity = VELOCITY[name]
    options = {}
    if velocity == "difference" and filter_time > 0.0:
        velocity, options = "filtered", {"filter_time": filter_time}
    q0, dq0 = start_on_reference(reference)
    return simulate_sampled(CONTROLLERS[name], q0, dq0, t_final, rate=rate, pose_noise=noise,
                            velocity=velocity, seed=seed, reference=reference, **options)


def steady_errors(rates: Sequence[float], noises: Sequence[float], *, names: Sequence[str] | None = None,
                  t_final: float = 20.0, window: float = 10.0, seed: int = 13, filter_time: float = 0.0,
                  reference=None) -> pd.DataFrame:
    """Late error and ISI of each controller started on the reference, sampled at each rate with
    each pose noise (standard deviation on x and y, m), against the continuous run.

    Returns one row per controller, rate and noise: ``controller, rate, noise, late_error`` (m and
    rad together, the largest ``||e||`` over the last ``window`` s; ``inf`` if the run blew up),
    ``isi`` and ``isi_continuous``, ``tracks`` (the run stayed finite). ``reference``: the
    ellipse (4.2) by default; ``filter_time`` > 0 filters the unbounded controller's velocity.
    """
    names = list(CONTROLLERS) if names is None else list(names)
    rows = []
    reference = HarmonicReference.paper() if reference is None else reference
    q0, dq0 = start_on_reference(reference)
    for name in names:
        if name not in CONTROLLERS:
            raise ValueError(f"`names` must be among {', '.join(CONTROLLERS)}, got {name!r}.")
        continuous = simulate(CONTROLLERS[name], q0, dq0, t_final, n_points=0, reference=reference)
        for rate in rates:
            for noise in noises:
                try:
                    run = _sampled_run(name, rate, noise, t_final, seed, filter_time, reference)
                    err, isi, ok = late_error(run, window), run.isi, True
                except SimulationError:
                    err, isi, ok = math.inf, math.nan, False
                rows.append(dict(controller=name, rate=float(rate), noise=float(noise), late_error=err, isi=isi,
                                 isi_continuous=continuous.isi, tracks=ok))
    return pd.DataFrame(rows)


def lowest_tracking_rate(name: str, threshold: float, *, noise: float = 0.0, low: float = 2.0,
                         high: float = 5000.0, t_final: float = 20.0, window: float = 10.0, seed: int = 13,
                         filter_time: float = 0.0, rel_tol: float = 0.02, reference=None) -> float:
    """The lowest sampling rate (Hz) in ``[low, high]`` at which controller ``name``, started on
    the reference, keeps its late error below ``threshold``; found by bisection on ``log(rate)``
    to ``rel_tol``, assuming that a faster sampler does not track worse. ``inf`` if even ``high``
    does not; ``low`` if ``low`` already does.
    """
    threshold = positive_float(threshold, "threshold")
    if name not in CONTROLLERS:
        raise ValueError(f"`name` must be one of {', '.join(CONTROLLERS)}, got {name!r}.")
    if not 0 < low < high:
        raise ValueError(f"need 0 < `low` < `high`, got {low!r} and {high!r}.")

    def good(rate):
        # a whole number of samples over the horizon
        rate = max(1, round(rate * t_final)) / t_final
        try:
            run = _sampled_run(name, rate, noise, t_final, seed, filter_time, reference)
            return late_error(run, window) < threshold
        except SimulationError:
            return False

    if not good(high):
        return math.inf
    if good(low):
        return float(low)
    found = bisect_brackets(lambda rates, index: np.array([good(float(r)) for r in rates]), low, high,
                            midpoint="geometric", rel_tol=rel_tol)
    return float(max(1, round(found.hi[0] * t_final)) / t_final)


def summary(frame: pd.DataFrame, names: Mapping[str, str] | None = None) -> pd.DataFrame:
    """``steady_errors`` as a wide table: one row per controller and noise, one column per rate."""
    out = frame.pivot_table(index=["controller", "noise"], columns="rate", values="late_error", sort=False)
    out.columns = [f"{r:g} Hz" for r in out.columns]
    out = out.reset_index()
    if names:
        out["controller"] = out["controller"].map(lambda k: names.get(k, k))
    return out

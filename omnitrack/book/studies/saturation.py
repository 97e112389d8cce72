r"""Bounded wheel inputs :math:`|U_j| \le U_{\max}`, which the paper does not consider.

The inputs of (2.6) are :math:`U_j = (c_u/r)\,u_j`, the motor voltages scaled by the torque
constant :math:`c_u` and the wheel radius. The paper gives neither :math:`c_u` nor a voltage
limit, so every bound here is a bound on :math:`U_j` in the units of (2.6) (newtons: the driving
force of wheel j at its rim, the back-EMF part being in :math:`B`); a voltage limit
:math:`\bar u` is :math:`U_{\max} = c_u \bar u / r` once :math:`c_u` is known.

Along the reference every controller applies only its feedforward,
:math:`U = P^{-1}(q_3)\,U^{(0)}`, and since :math:`A`, :math:`B` and :math:`P` are invertible
that is the only input that keeps the robot exactly on the reference. Its peak
(:func:`feedforward_peak`) is therefore the least bound for which exact tracking is possible at
all. The module also finds how far from the reference a saturated run still settles
(:func:`reach`) and tabulates saturated runs (:func:`saturated_runs`). It imports pandas and is
imported explicitly (``from omnitrack.book.studies import saturation``).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
import pandas as pd

from ..._search import bisect_brackets
from ..._validation import integer, positive_float
from ...controllers import BoundedController, BuiltinController, CylindricalController, feedforward_at
from ...model import input_matrix_inverse
from ...parameters import RobotParameters
from ...reference import HarmonicReference
from ...simulation import simulate
from .mismatch import DEFAULT_TOLERANCES, residual_errors, robot_parameters

__all__ = ["feedforward_inputs", "FeedforwardPeak", "feedforward_peak", "FeedforwardBound",
           "feedforward_bound", "stabilizing_bound", "offset_starts",
           "saturated_runs", "compare_isi", "least_limit", "reach", "reach_summary",
           "DEFAULT_DIRECTIONS"]

#: Directions of the initial position error in :func:`reach`: +x, +y, -x, -y (rad).
DEFAULT_DIRECTIONS = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)


def feedforward_inputs(t, params: RobotParameters | None = None, reference=None) -> np.ndarray:
    r"""Wheel inputs of the feedforward alone along the reference, :math:`P^{-1}(q^{(0)}_3)\,U^{(0)}(t)`.

    .. math::

        U^{(0)}(t) = A(q^{(0)}_3)\,\ddot q^{(0)} + B(q^{(0)}_3, \dot q^{(0)}_3)\,\dot q^{(0)}
        \qquad \text{(3.2) at } q = q^{(0)}(t).

    Parameters
    ----------
    t : array_like
        Times, s.
    params : RobotParameters, optional
        The paper's (4.1) by default.
    reference : HarmonicReference or CallableReference, optional
        The ellipse (4.2) by default.

    Returns
    -------
    ndarray, shape ``np.shape(t) + (3,)``
        :math:`U_j`, in the units of (2.6).

    Examples
    --------
    >>> U = feedforward_inputs(0.0)
    >>> U.shape, bool(abs(U).max() < 500)
    ((3,), True)
    """
    params = robot_parameters(params, "params")
    reference = HarmonicReference.paper() if reference is None else reference
    t = np.asarray(t, dtype=float)
    return _feedforward_inputs_at(t, reference.evaluate(t)[0][..., 2], params, reference)


@dataclasses.dataclass(frozen=True)
class FeedforwardPeak:
    """The peak of the feedforward wheel inputs along the reference (:func:`feedforward_peak`).

    Attributes
    ----------
    limit : float
        :math:`\\max_t \\max_j |U_j(t)|`: the least bound on the wheel inputs that allows exact
        tracking (units of (2.6)).
    wheel : int
        The wheel (1, 2 or 3) that reaches it.
    time : float
        When it does first, within ``[0, period)``, s.
    per_wheel : tuple of 3 floats
        Each wheel's own peak :math:`\\max_t |U_j(t)|`.
    per_wheel_time : tuple of 3 floats
        When each is reached.
    period : float
        The period searched.
    """

    limit: float
    wheel: int
    time: float
    per_wheel: tuple
    per_wheel_time: tuple
    period: float


def feedforward_peak(params: RobotParameters | None = None, reference=None, *,
                     period: float = 2.0 * math.pi, n: int = 4096) -> FeedforwardPeak:
    r"""The least input bound for which exact tracking is possible: the feedforward's peak.

    .. math::

        U_{\text{floor}} = \max_{t}\, \max_{j}\, \big|\big(P^{-1}(q^{(0)}_3)\,U^{(0)}(t)\big)_j\big|

    over one period of the reference (the ellipse (4.2) turns at 1 rad/s and its angle at
    10 rad/s, so the feedforward has the period :math:`2\pi`). Each wheel's :math:`|U_j|` is
    sampled at ``n`` points and its largest sample refined by a bounded scalar search
    (``scipy.optimize.minimize_scalar``, to 1e-12 s).

    Parameters
    ----------
    params : RobotParameters, optional
        The paper's (4.1) by default.
    reference : optional
        The ellipse (4.2) by default.
    period : float
        Length of the time interval ``[0, period)`` searched, s.
    n : int
        Samples before refinement (at least 16).

    Returns
    -------
    FeedforwardPeak

    Examples
    --------
    >>> peak = feedforward_peak()
    >>> round(peak.limit, 3), peak.wheel
    (488.329, 2)
    """
    from scipy.optimize import minimize_scalar

    params = robot_parameters(params, "params")
    period = positive_float(period, "period")
    n = integer(n, "n", 16)
    t = period * np.arange(int(n)) / int(n)
    U = np.abs(feedforward_inputs(t, params, reference))
    dt = period / int(n)
    peaks, times = [], []
    for j in range(3):
        k = int(np.argmax(U[:, j]))
        best = minimize_scalar(lambda s: -abs(float(feedforward_inputs(s, params, reference)[j])),
                               bounds=(t[k] - dt, t[k] + dt), method="bounded",
                               options={"xatol": 1e-12})
        value, when = -float(best.fun), float(best.x)
        if value < U[k, j]:  # the search cannot do worse than the sample it started from
            value, when = float(U[k, j]), float(t[k])
        peaks.append(value)
        times.append(when % period)
    j = int(np.argmax(peaks))
    return FeedforwardPeak(limit=peaks[j], wheel=j + 1, time=times[j], per_wheel=tuple(peaks),
                           per_wheel_time=tuple(times), period=period)


@dataclasses.dataclass(frozen=True)
class FeedforwardBound:
    r"""The largest feedforward wheel input at any platform angle (:func:`feedforward_bound`).

    Attributes
    ----------
    limit : float
        :math:`\sup_{t, q_3} \max_j |(P^{-1}(q_3)\,U^{(0)}(t, q_3))_j|` (units of (2.6)).
    wheel : int
        The wheel (1, 2 or 3) that reaches it.
    time, angle : float
        Where: time in ``[0, period)`` (s) and platform angle in ``[0, 2 pi)`` (rad).
    """

    limit: float
    wheel: int
    time: float
    angle: float


def _feedforward_inputs_at(t, q3, params, reference):
    """The wheel inputs of the feedforward alone, P^-1(q3) U0, at times ``t`` and angles ``q3``."""
    U0 = feedforward_at(t, q3, params, reference)
    q3 = np.broadcast_to(np.asarray(q3, dtype=float), U0.shape[:-1])
    return np.einsum("...ij,...j->...i", input_matrix_inverse(q3, params), U0)


def feedforward_bound(params: RobotParameters | None = None, reference=None, *,
                      period: float = 2.0 * math.pi, n_t: int = 1024,
                      n_angle: int = 256) -> FeedforwardBound:
    r"""The largest feedforward wheel input at any platform angle, not only the reference's.

    The feedforward (3.2) takes the actual angle :math:`q_3` (in :math:`A`, :math:`B` and
    :math:`P^{-1}`) and only reference quantities otherwise, so over all states

    .. math::

        \sup_{t,\, q_3}\, \max_j \big|\big(P^{-1}(q_3)\,U^{(0)}(t, q_3)\big)_j\big|

    bounds it. The supremum is taken over a grid of ``n_t`` times in ``[0, period)`` by
    ``n_angle`` angles, each wheel's best grid point refined by Nelder-Mead. With
    :func:`stabilizing_bound` it gives a bound above which a bounded controller never saturates.

    Returns
    -------
    FeedforwardBound

    Examples
    --------
    >>> b = feedforward_bound()
    >>> round(b.limit, 2), b.limit >= feedforward_peak().limit
    (488.54, True)
    """
    from scipy.optimize import minimize

    params = robot_parameters(params, "params")
    reference = HarmonicReference.paper() if reference is None else reference
    period = positive_float(period, "period")
    for name, value in (("n_t", n_t), ("n_angle", n_angle)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 8:
            raise ValueError(f"`{name}` must be an integer >= 8, got {value!r}.")
    t = period * np.arange(int(n_t)) / int(n_t)
    q3 = 2.0 * math.pi * np.arange(int(n_angle)) / int(n_angle)
    grid_t, grid_q3 = np.meshgrid(t, q3, indexing="ij")
    U = np.abs(_feedforward_inputs_at(grid_t, grid_q3, params, reference))
    best = None
    for j in range(3):
        k = np.unravel_index(int(np.argmax(U[..., j])), grid_t.shape)
        found = minimize(lambda x: -abs(float(_feedforward_inputs_at(x[0], x[1], params, reference)[j])),
                         x0=[grid_t[k], grid_q3[k]], method="Nelder-Mead",
                         options={"xatol": 1e-10, "fatol": 1e-10, "maxiter": 2000})
        value, x = -float(found.fun), found.x
        if value < U[k + (j,)]:
            value, x = float(U[k + (j,)]), (grid_t[k], grid_q3[k])
        if best is None or value > best.limit:
            best = FeedforwardBound(limit=value, wheel=j + 1, time=float(x[0]) % period,
                                    angle=float(x[1]) % (2.0 * math.pi))
    return best


def stabilizing_bound(controller, params: RobotParameters | None = None) -> float:
    r"""Supremum over all errors of the stabilizing wheel inputs :math:`|(P^{-1} U^{(2)})_j|`.

    For (3.17), :math:`|U^{(2)}_k| < \gamma_k \pi/2`; the wheel input
    :math:`(P^{-1}v)_j = \tfrac23(\sin\vartheta_j v_1 - \cos\vartheta_j v_2) - v_3/(3a)` is largest
    at a corner of that box, which gives

    .. math::

        \sup_{e} \max_j |(P^{-1} U^{(2)})_j| = \frac{\pi}{3}\sqrt{\gamma_1^2 + \gamma_2^2}
        + \frac{\pi\,\gamma_3}{6a}.

    For (4.10) the angle term is bounded by :math:`\gamma_3` (``"sin"``, ``"sin_half"``) or
    :math:`2\gamma_3` (``"two_sin_half"``) instead of :math:`\gamma_3\pi/2`. The unbounded
    controller and (4.7) have no such bound (``TypeError``).

    Examples
    --------
    >>> round(stabilizing_bound(BoundedController((32, 32, 1.5))), 4)
    50.5323
    """
    params = robot_parameters(params, "params")
    if isinstance(controller, BoundedController):
        third = controller.gamma[2] * math.pi / 2
    elif isinstance(controller, CylindricalController):
        third = controller.gamma[2] * (2.0 if controller.third == "two_sin_half" else 1.0)
    else:
        raise TypeError("only the bounded controllers (3.16)-(3.17) and (4.9)-(4.10) have bounded "
                        f"stabilizing inputs; got {controller!r}.")
    g1, g2 = controller.gamma[0], controller.gamma[1]
    return (2.0 / 3.0) * (math.pi / 2) * math.hypot(g1, g2) + third / (3.0 * params.a)


def offset_starts(distances, directions=DEFAULT_DIRECTIONS, reference=None):
    """Initial states displaced from the reference's by ``distance`` along ``direction`` in (x, y).

    The angle and all rates are the reference's at t = 0 (``e(0) = (r cos a, r sin a, 0)``,
    ``e'(0) = 0``). Every distance is paired with every direction (distance-major order).

    Returns
    -------
    q_initial, dq_initial : ndarray, shape (len(distances) * len(directions), 3)

    Examples
    --------
    >>> q_initial, dq_initial = offset_starts([10.0], [0.0, np.pi / 2])
    >>> (q_initial[:, :2] - q_initial[0, :2]).round(9).tolist()
    [[0.0, 0.0], [-10.0, 10.0]]
    """
    distances = np.atleast_1d(np.asarray(distances, dtype=float))
    directions = np.atleast_1d(np.asarray(directions, dtype=float))
    if distances.ndim != 1 or not np.all(np.isfinite(distances)) or np.any(distances < 0):
        raise ValueError("`distances` must be a one-dimensional sequence of finite non-negative numbers.")
    if directions.ndim != 1 or not np.all(np.isfinite(directions)):
        raise ValueError("`directions` must be a one-dimensional sequence of finite angles (rad).")
    reference = HarmonicReference.paper() if reference is None else reference
    ref_q, ref_dq, _ = reference.evaluate(0.0)
    r, a = (g.ravel() for g in np.meshgrid(distances, directions, indexing="ij"))
    q_initial = np.tile(ref_q, (r.size, 1))
    q_initial[:, 0] += r * np.cos(a)
    q_initial[:, 1] += r * np.sin(a)
    return q_initial, np.tile(ref_dq, (r.size, 1))


def _limits(limits, name="limits"):
    values = np.atleast_1d(np.asarray(limits, dtype=float))
    if values.ndim != 1 or values.size == 0 or np.any(np.isnan(values)) or np.any(values <= 0):
        raise ValueError(f"`{name}` must be a non-empty sequence of positive numbers (inf: no bound).")
    return values


def saturated_runs(controllers: dict, limits, q_initial, dq_initial, t_final: float, *,
                   params: RobotParameters | None = None, rtol: float = DEFAULT_TOLERANCES,
                   atol: float = DEFAULT_TOLERANCES, settle_tol: float = 0.01) -> pd.DataFrame:
    """One run per controller and input bound from the same initial state.

    Parameters
    ----------
    controllers : dict
        Name -> controller (e.g. :func:`omnitrack.book.studies.mismatch.section4_controllers`).
    limits : sequence of float
        Bounds on every :math:`|U_j|` (``inf``: none).
    q_initial, dq_initial : array_like, shape (3,)
        Initial state.
    t_final : float
        Horizon, s.
    params : RobotParameters, optional
    rtol, atol, settle_tol : float
        Integrator tolerances and the settling tolerance of ``||e||``.

    Returns
    -------
    pandas.DataFrame
        One row per (controller, limit): ``controller``, ``limit``, ``settled`` (``||e||`` below
        ``settle_tol`` from some time on), ``t_settle`` (s, inf if not), ``e_final`` (``||e(T)||``),
        ``isi`` (of the applied inputs), ``isi_feedforward`` (of :math:`P^{-1}U^{(0)}` alone,
        unsaturated), ``ok``.
    """
    if not isinstance(controllers, dict) or not controllers:
        raise TypeError("`controllers` must be a non-empty dict of name -> controller.")
    limits = _limits(limits)
    q_initial = np.asarray(q_initial, dtype=float)
    dq_initial = np.asarray(dq_initial, dtype=float)
    if q_initial.shape != (3,) or dq_initial.shape != (3,):
        raise ValueError(f"`q_initial` and `dq_initial` must have shape (3,), got {q_initial.shape} and {dq_initial.shape}.")
    params = robot_parameters(params, "params")
    frames = []
    for name, controller in controllers.items():
        if not isinstance(controller, BuiltinController):
            raise TypeError(f"`controllers[{name!r}]` must be a controller, got {controller!r}.")
        res = simulate(controller, np.tile(q_initial, (limits.size, 1)), dq_initial, t_final, params=params,
                       input_limit=list(limits), rtol=rtol, atol=atol, settle_tol=settle_tol,
                       on_failure="record")
        frames.append(pd.DataFrame({"controller": name, "limit": limits, "settled": res.settled,
                                    "t_settle": res.t_settle,
                                    "e_final": np.linalg.norm(res.e_final, axis=1), "isi": res.isi,
                                    "isi_feedforward": res.isi_feedforward, "ok": res.ok}))
    return pd.concat(frames, ignore_index=True)


def compare_isi(runs: pd.DataFrame, first: str = "bounded", second: str = "pdplus") -> pd.DataFrame:
    """ISI of two controllers of :func:`saturated_runs` side by side, per input bound.

    Returns
    -------
    pandas.DataFrame
        Index ``limit``; columns ``isi_<first>``, ``isi_<second>``, ``difference`` (relative,
        ``isi_second / isi_first - 1``: positive when ``first`` spends less), ``settled_<first>``,
        ``settled_<second>``.
    """
    if not isinstance(runs, pd.DataFrame) or not {"controller", "limit", "isi", "settled"} <= set(runs):
        raise TypeError("`runs` must be the DataFrame of saturated_runs.")
    a = runs[runs["controller"] == first].set_index("limit")
    b = runs[runs["controller"] == second].set_index("limit")
    if a.empty or b.empty:
        raise ValueError(f"`runs` must contain the controllers {first!r} and {second!r}.")
    out = pd.DataFrame({f"isi_{first}": a["isi"], f"isi_{second}": b["isi"]})
    out["difference"] = out[f"isi_{second}"] / out[f"isi_{first}"] - 1.0
    out[f"settled_{first}"] = a["settled"]
    out[f"settled_{second}"] = b["settled"]
    return out


def least_limit(controller, threshold: float, *, lo: float, hi: float, rel_tol: float = 1e-3,
                params: RobotParameters | None = None, **options) -> dict:
    r"""The least input bound for which the residual error from the reference stays below ``threshold``.

    Runs start on the reference (:func:`omnitrack.book.studies.mismatch.residual_errors`); the bound
    is bisected in ``[lo, hi]`` until ``hi / lo <= 1 + rel_tol``, assuming that a larger bound
    never does worse.

    Parameters
    ----------
    controller : controller
    threshold : float
        Bound on the late-window maximum of :math:`\|e\|`.
    lo, hi : float
        Bracket: ``lo`` must fail and ``hi`` must pass (checked first).
    rel_tol : float
    params : RobotParameters, optional
    **options
        Passed to :func:`omnitrack.book.studies.mismatch.residual_errors`.

    Returns
    -------
    dict
        ``limit`` (the smallest bound found to pass), ``fails_at`` (the largest found to fail),
        ``max_e`` at each, ``runs``.
    """
    threshold = positive_float(threshold, "threshold")
    lo = positive_float(lo, "lo")
    hi = positive_float(hi, "hi")
    rel_tol = positive_float(rel_tol, "rel_tol")
    if hi <= lo:
        raise ValueError(f"`hi` must exceed `lo` ({lo!r}), got {hi!r}.")
    params = robot_parameters(params, "params")
    ends = residual_errors(controller, params, input_limit=[lo, hi], **options)
    if ends["ok"][0] and ends["max_e"][0] <= threshold:
        raise ValueError(f"`lo` = {lo!r} already keeps the error below the threshold; lower it.")
    if not (ends["ok"][1] and ends["max_e"][1] <= threshold):
        raise ValueError(f"`hi` = {hi!r} does not keep the error below the threshold; raise it.")
    max_e = {lo: float(ends["max_e"][0]), hi: float(ends["max_e"][1])}

    def passes(limits, index):
        table = residual_errors(controller, params, input_limit=limits.tolist(), **options)
        max_e.update(zip(limits.tolist(), table["max_e"].astype(float)))
        return table["ok"].to_numpy(dtype=bool) & (table["max_e"].to_numpy() <= threshold)

    found = bisect_brackets(passes, lo, hi, midpoint="geometric", rel_tol=rel_tol)
    lo, hi = float(found.lo[0]), float(found.hi[0])
    return {"limit": hi, "fails_at": lo, "max_e_at_limit": max_e[hi], "max_e_at_fail": max_e[lo],
            "runs": 2 + int(found.evaluations[0])}


def reach(controller, limits, directions=DEFAULT_DIRECTIONS, *, t_final: float = 120.0,
          r_min: float = 1.0, r_max: float = 1e4, rel_tol: float = 0.02,
          params: RobotParameters | None = None, reference=None, settle_tol: float = 0.01,
          rtol: float = DEFAULT_TOLERANCES, atol: float = DEFAULT_TOLERANCES) -> pd.DataFrame:
    r"""How far from the reference a run under each input bound still settles, per direction.

    The run starts at the position error ``r (cos a, sin a)`` with the reference's angle and
    rates (:func:`offset_starts`) and counts as settled when :math:`\|e\|` stays below
    ``settle_tol`` from some time before ``t_final`` on. For every (bound, direction) the
    largest settling distance in ``[r_min, r_max]`` is found by geometric bisection (until
    ``fails_at / reach <= 1 + rel_tol``), all pairs advancing together in one batch per step.
    Bisection assumes that a run which settles from ``r`` also settles from every smaller
    distance; the result is a distance that settles next to one that does not.

    Parameters
    ----------
    controller : controller
    limits : sequence of float
        Bounds on :math:`|U_j|` (``inf``: none).
    directions : sequence of float
        Directions of the initial position error, rad.
    t_final : float
        Horizon, s.
    r_min, r_max : float
        Search interval, m.
    rel_tol : float
    params, reference : optional
        Plant (4.1) and reference (4.2) by default.
    settle_tol, rtol, atol : float

    Returns
    -------
    pandas.DataFrame
        One row per (limit, direction): ``limit``, ``direction``, ``reach`` (largest distance
        found to settle, m; ``r_max`` if it settles from ``r_max``; 0 if not even from
        ``r_min``), ``fails_at`` (smallest found not to settle; NaN if none), ``t_settle_at_reach``
        (s), ``runs``.
    """
    if not isinstance(controller, BuiltinController):
        raise TypeError(f"`controller` must be a controller, got {controller!r}.")
    limits = _limits(limits)
    directions = np.atleast_1d(np.asarray(directions, dtype=float))
    if directions.ndim != 1 or directions.size == 0 or not np.all(np.isfinite(directions)):
        raise ValueError("`directions` must be a non-empty sequence of finite angles (rad).")
    r_min = positive_float(r_min, "r_min")
    r_max = positive_float(r_max, "r_max")
    if r_max <= r_min:
        raise ValueError(f"`r_max` must exceed `r_min` ({r_min!r}), got {r_max!r}.")
    rel_tol = positive_float(rel_tol, "rel_tol")
    params = robot_parameters(params, "params")
    reference = HarmonicReference.paper() if reference is None else reference
    lim, ang = (g.ravel() for g in np.meshgrid(limits, directions, indexing="ij"))
    m = lim.size
    runs = np.zeros(m, dtype=int)

    def settles(idx, dist):
        q_initial = np.empty((len(idx), 3))
        dq_initial = np.empty((len(idx), 3))
        for row, (k, r) in enumerate(zip(idx, dist)):
            q, dq = offset_starts([r], [ang[k]], reference)
            q_initial[row], dq_initial[row] = q[0], dq[0]
        res = simulate(controller, q_initial, dq_initial, t_final, params=params, reference=reference,
                       input_limit=list(lim[idx]), rtol=rtol, atol=atol, settle_tol=settle_tol,
                       on_failure="record")
        runs[idx] += 1
        return res.settled, res.t_settle

    every = np.arange(m)
    ok_max, ts_max = settles(np.concatenate([every, every]), np.r_[np.full(m, r_max), np.full(m, r_min)])
    lo = np.where(ok_max[:m], r_max, np.where(ok_max[m:], r_min, 0.0))
    hi = np.where(ok_max[:m], np.nan, np.where(ok_max[m:], r_max, r_min))
    t_lo = np.where(ok_max[:m], ts_max[:m], np.where(ok_max[m:], ts_max[m:], np.nan))
    inside = np.flatnonzero((lo > 0) & np.isfinite(hi))

    def fails(dist, index):
        k = inside[index]
        ok, ts = settles(k, dist)
        ok = np.asarray(ok, dtype=bool)
        t_lo[k] = np.where(ok, ts, t_lo[k])
        return ~ok

    found = bisect_brackets(fails, lo[inside], hi[inside], midpoint="geometric", rel_tol=rel_tol)
    lo[inside], hi[inside] = found.lo, found.hi
    return pd.DataFrame({"limit": lim, "direction": ang, "reach": lo, "fails_at": hi,
                         "t_settle_at_reach": t_lo, "runs": runs})


def reach_summary(tables: dict, *, floor: float | None = None) -> pd.DataFrame:
    """The worst reach over the directions, per controller and input bound.

    Parameters
    ----------
    tables : dict
        Name -> DataFrame of :func:`reach`.
    floor : float, optional
        If given, the bounds are labelled as multiples of it (``"1x"``, ``"none"``).

    Returns
    -------
    pandas.DataFrame
        Index: controller; one column per bound; entries in m (the smallest reach over the
        directions).
    """
    if not isinstance(tables, dict) or not tables:
        raise TypeError("`tables` must be a non-empty dict of name -> reach DataFrame.")
    rows = {}
    for name, table in tables.items():
        if not isinstance(table, pd.DataFrame) or not {"limit", "reach"} <= set(table.columns):
            raise TypeError(f"`tables[{name!r}]` must be a DataFrame of reach().")
        rows[name] = table.groupby("limit")["reach"].min()
    out = pd.DataFrame(rows).T
    if floor is not None:
        floor = positive_float(floor, "floor")
        out.columns = [f"{c / floor:g} x floor" if math.isfinite(c) else "no bound" for c in out.columns]
    out.index.name = "controller"
    return out

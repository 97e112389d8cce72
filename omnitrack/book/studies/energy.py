r"""What the energy comparison of Table 1 shows: ISI split into its parts, and fair comparisons.

The paper measures control energy by the integral of the squared input,

.. math::

    \mathrm{ISI} = \int_0^T \|U(t)\|^2\,dt, \qquad
    U = P^{-1}(q_3)\big(U^{(0)} + U^{(1)} + U^{(2)}\big),

and compares the bounded controller (3.16)-(3.17) with gains (4.5) against the "PD+" controller
(4.7) with gains (4.8) from the initial state (4.6) over T = 120 s (Table 1). With
:math:`U_{\mathrm{ff}} = P^{-1}U^{(0)}` and :math:`U_{\mathrm{st}} = P^{-1}(U^{(1)}+U^{(2)})`,

.. math::

    \mathrm{ISI} = \underbrace{\int_0^T \|U_{\mathrm{ff}}\|^2 dt}_{\text{feedforward}}
    + \underbrace{\int_0^T \|U_{\mathrm{st}}\|^2 dt}_{\text{stabilizing}}
    + \underbrace{2\int_0^T U_{\mathrm{ff}}^{\mathsf T} U_{\mathrm{st}}\, dt}_{\text{cross}},

the first two integrated by the simulator (``isi_feedforward`` and ``isi_stabilizing`` of
:func:`omnitrack.simulation.simulate`), the cross term the remainder. The
feedforward depends on the controller only through the angle :math:`q_3(t)` the robot actually
has, so a comparison of controllers is a comparison of the small stabilizing and cross terms.

A *fair* comparison fixes what the controllers achieve before comparing what they spend: equal
convergence time (both settle below 1 cm at the same time) or equal peak input
:math:`\max_t \max_j |U_j(t)|`. :func:`tune_gain_scale` finds the gain scale (the factor on the
gains (4.5) resp. (4.8)) that achieves a target with ``scipy.optimize.brentq``.
"""
from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np
import pandas as pd

from .. import paper
from ..._validation import positive_float
from ...parameters import RobotParameters
from ...reference import HarmonicReference
from ...simulation import DEFAULT_ATOL, DEFAULT_RTOL, simulate
from .sweeps import scaled_controller

__all__ = ["CONTROLLER_LABELS", "isi_parts", "table1_decomposition", "difference_attribution",
           "peak_input", "run_metrics", "gain_sweep", "TunedGain", "tune_gain_scale",
           "equal_settling_comparison", "equal_peak_comparison", "isi_to_digits"]

#: The two controllers of Table 1, by the ``kind`` of :func:`omnitrack.book.studies.sweeps.scaled_controller`.
CONTROLLER_LABELS = {"bounded": "bounded (3.16)-(3.17)", "pdplus": "PD+ (4.7)"}

_TABLE1 = {"bounded": ("fig5-7", "bounded"), "pdplus": ("fig11-12", "pdplus")}


def _check_kind(kind) -> str:
    if kind not in CONTROLLER_LABELS:
        raise ValueError(f"`kind` must be 'bounded' or 'pdplus', got {kind!r}.")
    return kind


def isi_parts(result) -> dict:
    r"""ISI and its feedforward, stabilizing and cross parts, from a simulation result.

    Parameters
    ----------
    result : SimulationResult or BatchResult
        Anything with ``isi``, ``isi_feedforward`` and ``isi_stabilizing``.

    Returns
    -------
    dict
        ``isi``, ``feedforward``, ``stabilizing``, ``cross`` (``isi - feedforward -
        stabilizing``), ``stabilizing_share`` (``stabilizing / isi``) — floats for one run,
        arrays for a batch.

    Examples
    --------
    >>> from omnitrack.book import paper
    >>> parts = isi_parts(paper.SETUPS["fig5-7"].simulate(n_points=2))
    >>> f"{parts['feedforward']:.5e}", f"{parts['stabilizing_share']:.4f}"
    ('2.06194e+07', '0.0086')
    """
    try:
        isi, ff, st = result.isi, result.isi_feedforward, result.isi_stabilizing
    except AttributeError:
        raise TypeError(f"`result` must be a SimulationResult or BatchResult, got {result!r}.") from None
    return {"isi": isi, "feedforward": ff, "stabilizing": st, "cross": isi - ff - st,
            "stabilizing_share": st / isi}


def table1_decomposition(*, rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> pd.DataFrame:
    """Table 1 recomputed and split: one row per controller (bounded (4.5), PD+ (4.8)).

    Columns: our ISI, the paper's, their relative difference, the feedforward, stabilizing and
    cross parts, the stabilizing share (%), the settling time (s; ``inf``: not below 1 cm by
    T = 120 s) and the final error norm (m). Both runs start from (4.6) on the plant (4.1).
    """
    rows = {}
    for kind, (key, published) in _TABLE1.items():
        setup = paper.SETUPS[key]
        res = simulate(setup.controller, np.array([setup.q_initial]), setup.dq_initial, setup.t_final, rtol=rtol,
                       atol=atol)
        parts = {k: float(v[0]) for k, v in isi_parts(res).items()}
        paper_isi = paper.TABLE1_PUBLISHED[published]
        rows[CONTROLLER_LABELS[kind] + (" with (4.5)" if kind == "bounded" else " with (4.8)")] = {
            "ISI": parts["isi"], "ISI (paper)": paper_isi,
            "relative difference": (parts["isi"] - paper_isi) / paper_isi,
            "feedforward": parts["feedforward"], "stabilizing": parts["stabilizing"],
            "cross": parts["cross"], "stabilizing share (%)": 100 * parts["stabilizing_share"],
            "t_settle (s)": float(res.t_settle[0]),
            "|e(T)| (m)": float(np.linalg.norm(res.e_final[0]))}
    return pd.DataFrame.from_dict(rows, orient="index")


def difference_attribution(table: pd.DataFrame) -> pd.DataFrame:
    """How the ISI difference between the two rows of :func:`table1_decomposition` splits.

    One row per part (feedforward, stabilizing, cross, total): second row minus first row
    (PD+ minus bounded), and that difference as a multiple of the total difference.
    """
    if not isinstance(table, pd.DataFrame) or len(table) != 2 or not {
            "ISI", "feedforward", "stabilizing", "cross"} <= set(table.columns):
        raise TypeError("`table` must be the two-row DataFrame of table1_decomposition().")
    diff = table.iloc[1] - table.iloc[0]
    parts = {"feedforward": diff["feedforward"], "stabilizing": diff["stabilizing"],
             "cross": diff["cross"], "total (ISI)": diff["ISI"]}
    return pd.DataFrame({"PD+ minus bounded": pd.Series(parts),
                         "multiple of the total difference": pd.Series(parts) / diff["ISI"]})


# --------------------------------------------------------------------------- peak input
def peak_input(t, U) -> float:
    r"""The peak wheel input :math:`\max_t \max_j |U_j(t)|` from samples on a grid.

    The largest sample is refined by the vertex of the parabola through it and its two
    neighbours, which makes the estimate accurate to :math:`O(\Delta t^4)` for a smooth input
    (at 10 rad/s, a grid step of 5 ms gives about six significant digits).

    Parameters
    ----------
    t : array_like, shape (n,)
        Equally spaced times.
    U : array_like, shape (n, m)
        Inputs on the grid.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> round(peak_input(t, np.column_stack([1 - (t - 0.33) ** 2])), 12)
    1.0
    """
    t = np.asarray(t, dtype=float)
    A = np.abs(np.asarray(U, dtype=float))
    if A.ndim == 1:
        A = A[:, None]
    if t.ndim != 1 or A.ndim != 2 or A.shape[0] != t.size or t.size == 0:
        raise ValueError(f"`t` must have shape (n,) and `U` shape (n, m); got {t.shape} and {np.shape(U)}.")
    if not np.all(np.isfinite(A)):
        raise ValueError("`U` must be finite.")
    i, j = np.unravel_index(int(np.argmax(A)), A.shape)
    peak = float(A[i, j])
    if 0 < i < t.size - 1:
        y0, y1, y2 = A[i - 1, j], A[i, j], A[i + 1, j]
        curvature = y0 - 2.0 * y1 + y2
        if curvature < 0:
            peak = float(y1 - (y2 - y0) ** 2 / (8.0 * curvature))
    return peak


def run_metrics(kind: str, scales, *, q_initial=paper.Q_INITIAL_FIG5, dq_initial=paper.DQ_INITIAL_FIG5, t_final: float = 120.0,
                peak: bool = False, dt_peak: float = 0.005, params: RobotParameters | None = None,
                rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> pd.DataFrame:
    """Simulate ``kind`` at each gain scale (one batch call) and tabulate what each run did.

    One row per scale: ``scale``, ``ISI``, ``feedforward``, ``stabilizing``, ``cross``,
    ``stabilizing share (%)``, ``t_settle`` (s, ``inf`` if not below 1 cm by ``t_final``),
    ``|e(T)|`` (m) and, with ``peak=True``, ``peak |U|`` (:func:`peak_input` on a grid of step
    ``dt_peak``; costs ``len(scales) * t_final / dt_peak * 11`` floats of memory).

    Examples
    --------
    >>> df = run_metrics("pdplus", [1.0], t_final=10.0, peak=True)
    >>> round(float(df["peak |U|"].iloc[0]), 2)
    568.59
    """
    kind = _check_kind(kind)
    scales = np.atleast_1d(np.asarray(scales, dtype=float))
    if scales.ndim != 1 or scales.size == 0 or not np.all(np.isfinite(scales) & (scales > 0)):
        raise ValueError(f"`scales` must be a non-empty sequence of positive numbers, got {scales!r}.")
    t_final = positive_float(t_final, "t_final")
    params = RobotParameters.paper() if params is None else params
    ctrls = [scaled_controller(kind, float(s)) for s in scales]
    t_eval = None
    if peak:
        dt_peak = positive_float(dt_peak, "dt_peak")
        t_eval = np.linspace(0.0, t_final, int(round(t_final / dt_peak)) + 1)
    n = scales.size
    res = simulate(ctrls, np.tile(np.asarray(q_initial, dtype=float), (n, 1)), dq_initial, t_final, params=params,
                   rtol=rtol, atol=atol, t_eval=t_eval)
    parts = isi_parts(res)
    out = pd.DataFrame({"scale": scales, "ISI": parts["isi"], "feedforward": parts["feedforward"],
                        "stabilizing": parts["stabilizing"], "cross": parts["cross"],
                        "stabilizing share (%)": 100 * parts["stabilizing_share"],
                        "t_settle": res.t_settle, "|e(T)|": np.linalg.norm(res.e_final, axis=1)})
    if peak:
        reference = HarmonicReference.paper()
        peaks = []
        for k, ctrl in enumerate(ctrls):
            y = res.y[k]
            U = ctrl(res.t, y[:, :3], y[:, 3:6], params, reference)
            peaks.append(peak_input(res.t, U))
        out["peak |U|"] = peaks
    return out


def gain_sweep(kind: str, scales, **options) -> pd.DataFrame:
    """ISI, its parts, settling time and peak input against the gain scale of ``kind``.

    :func:`run_metrics` with ``peak=True`` (``options`` passed on), from (4.6) over 120 s by
    default.
    """
    options.setdefault("peak", True)
    return run_metrics(kind, scales, **options)


# --------------------------------------------------------------------------- tuning
@dataclasses.dataclass(frozen=True)
class TunedGain:
    """A gain scale tuned so that a run achieves a target.

    Attributes
    ----------
    kind : str
    metric : str
        ``"t_settle"`` or ``"peak"``.
    target : float
    scale : float
        The gain scale found.
    run : dict
        The row of :func:`run_metrics` at ``scale`` (ISI and its parts, ``t_settle``,
        ``|e(T)|``, ``peak |U|``).
    evaluations : int
        Runs simulated by the search.
    """

    kind: str
    metric: str
    target: float
    scale: float
    run: dict
    evaluations: int

    @property
    def achieved(self) -> float:
        """The metric at ``scale``."""
        return self.run["t_settle" if self.metric == "t_settle" else "peak |U|"]


def tune_gain_scale(kind: str, metric: str, target: float, *, scales=None, coarse: pd.DataFrame | None = None,
                    xtol: float = 1e-6, **options) -> TunedGain:
    r"""The gain scale at which the run of ``kind`` reaches ``target`` in ``metric``.

    ``metric="t_settle"``: the settling time below 1 cm (a run not settled by ``t_final``
    counts as settling at ``t_final``); ``metric="peak"``: the peak input
    :math:`\max_t\max_j|U_j|`. A coarse batch over ``scales`` (default 25 values from 0.1 to 10,
    geometric) finds the first bracket where ``metric - target`` changes sign, and
    ``scipy.optimize.brentq`` narrows it to ``xtol`` (relative). The settling time is located on
    the dense output between steps, so it changes continuously with the scale except where the
    error touches the 1 cm level once more (a jump, which brentq then brackets);
    :attr:`TunedGain.achieved` tells how close the run came.
    A ``coarse`` table from :func:`run_metrics` or :func:`gain_sweep` (same ``options``) replaces
    the coarse batch. ``options`` go to :func:`run_metrics`.

    Examples
    --------
    >>> tuned = tune_gain_scale("pdplus", "peak", 600.0, scales=[1.0, 2.0], t_final=10.0)
    >>> round(tuned.achieved, 3), round(tuned.scale, 4)
    (600.0, 1.4947)
    """
    kind = _check_kind(kind)
    if metric not in ("t_settle", "peak"):
        raise ValueError(f"`metric` must be 't_settle' or 'peak', got {metric!r}.")
    target = positive_float(target, "target")
    xtol = positive_float(xtol, "xtol")
    scales = np.geomspace(0.1, 10.0, 25) if scales is None else np.asarray(scales, dtype=float)
    options = dict(options)
    t_final = positive_float(options.get("t_final", 120.0), "t_final")
    if metric == "t_settle" and target >= t_final:
        raise ValueError(f"`target` ({target:g} s) must be below the horizon `t_final` ({t_final:g} s).")
    options["peak"] = metric == "peak"
    column = "t_settle" if metric == "t_settle" else "peak |U|"
    count = 0

    def evaluate(values):
        nonlocal count
        count += len(values)
        table = run_metrics(kind, values, **options)
        value = table[column].to_numpy()
        if metric == "t_settle":
            value = np.minimum(value, t_final)
        return table, value - target

    if coarse is None:
        coarse, f = evaluate(scales)
    else:
        if not isinstance(coarse, pd.DataFrame) or not {"scale", column} <= set(coarse.columns):
            raise TypeError(f"`coarse` must be a run_metrics table with columns 'scale' and {column!r}.")
        coarse = coarse.sort_values("scale").reset_index(drop=True)
        scales = coarse["scale"].to_numpy()
        value = coarse[column].to_numpy()
        f = (np.minimum(value, t_final) if metric == "t_settle" else value) - target
    sign = np.sign(f)
    change = np.flatnonzero(sign[:-1] * sign[1:] <= 0)
    if change.size == 0:
        raise ValueError(f"`{metric}` does not reach {target:g} over the scales "
                         f"{scales.min():g}..{scales.max():g} (values {coarse[column].round(6).tolist()}).")
    k = int(change[0])
    if f[k] == 0 or f[k + 1] == 0:
        best = k if f[k] == 0 else k + 1
        return TunedGain(kind, metric, target, float(scales[best]), coarse.iloc[best].to_dict(), count)
    from scipy.optimize import brentq

    def g(s):
        return float(evaluate([s])[1][0])

    scale = float(brentq(g, scales[k], scales[k + 1], xtol=xtol * scales[k], rtol=xtol))
    table, _ = evaluate([scale])
    return TunedGain(kind, metric, target, scale, table.iloc[0].to_dict(), count)


def _comparison_row(bounded: TunedGain, pdplus: TunedGain, label: str) -> dict:
    b, p = bounded.run, pdplus.run
    row = {"target": label, "bounded scale": bounded.scale, "PD+ scale": pdplus.scale,
           "bounded t_settle": b["t_settle"], "PD+ t_settle": p["t_settle"]}
    if "peak |U|" in b and "peak |U|" in p:
        row.update({"bounded peak |U|": b["peak |U|"], "PD+ peak |U|": p["peak |U|"],
                    "bounded |e(T)|": b["|e(T)|"], "PD+ |e(T)|": p["|e(T)|"]})
    return row | {"bounded ISI": b["ISI"], "PD+ ISI": p["ISI"],
                  "bounded feedforward share (%)": 100 * b["feedforward"] / b["ISI"],
                  "PD+ feedforward share (%)": 100 * p["feedforward"] / p["ISI"],
            "ISI: PD+ / bounded - 1 (%)": 100 * (p["ISI"] / b["ISI"] - 1),
            "bounded stabilizing ISI": b["stabilizing"], "PD+ stabilizing ISI": p["stabilizing"],
            "stabilizing ISI: PD+ / bounded": p["stabilizing"] / b["stabilizing"]}


def equal_settling_comparison(targets: Sequence[float], *, coarse: dict | None = None,
                              **options) -> pd.DataFrame:
    """Both controllers tuned to settle below 1 cm at each target time; their ISI compared.

    One row per target (s): the two gain scales, the settling times achieved, ISI and
    stabilizing ISI of each, and the ratios. ``coarse`` maps ``"bounded"``/``"pdplus"`` to a
    :func:`gain_sweep` table that starts each search; ``options`` go to :func:`tune_gain_scale`.
    """
    coarse = {} if coarse is None else coarse
    rows = []
    for target in targets:
        b = tune_gain_scale("bounded", "t_settle", target, coarse=coarse.get("bounded"), **options)
        p = tune_gain_scale("pdplus", "t_settle", target, coarse=coarse.get("pdplus"), **options)
        rows.append(_comparison_row(b, p, f"t_settle = {target:g} s"))
    return pd.DataFrame(rows).set_index("target")


def equal_peak_comparison(*, coarse: dict | None = None, **options) -> pd.DataFrame:
    """Each controller tuned to the other's peak input at the paper's gains; ISI compared.

    Two rows: the PD+ controller tuned to the peak of the bounded controller with (4.5), and the
    bounded controller tuned to the peak of PD+ with (4.8) (each the other at its paper gains).
    ``coarse`` as in :func:`equal_settling_comparison`; ``options`` go to
    :func:`tune_gain_scale` (and the runs at the paper's gains, :func:`run_metrics`).
    """
    coarse = {} if coarse is None else coarse
    ref_options = {k: v for k, v in options.items() if k not in ("scales", "xtol")}
    ref_options["peak"] = True
    runs = {kind: run_metrics(kind, [1.0], **ref_options).iloc[0].to_dict() for kind in ("bounded", "pdplus")}
    paper_bounded = TunedGain("bounded", "peak", runs["bounded"]["peak |U|"], 1.0, runs["bounded"], 1)
    paper_pdplus = TunedGain("pdplus", "peak", runs["pdplus"]["peak |U|"], 1.0, runs["pdplus"], 1)
    p = tune_gain_scale("pdplus", "peak", paper_bounded.target, coarse=coarse.get("pdplus"), **options)
    b = tune_gain_scale("bounded", "peak", paper_pdplus.target, coarse=coarse.get("bounded"), **options)
    rows = [_comparison_row(paper_bounded, p, f"peak of bounded (4.5) = {paper_bounded.target:.6g}"),
            _comparison_row(b, paper_pdplus, f"peak of PD+ (4.8) = {paper_pdplus.target:.6g}")]
    return pd.DataFrame(rows).set_index("target")


def isi_to_digits(frame: pd.DataFrame, digits: int = 6) -> pd.DataFrame:
    """A copy of a comparison table with its ISI columns rounded to ``digits`` significant digits.

    The ISI of a tuned run follows its gain scale, which :func:`tune_gain_scale` finds to a
    relative ``xtol`` (1e-5 in the chapter): that leaves the ISI good to about seven digits, and
    its integer part (eight digits) partly decided by rounding. The columns rounded are those
    whose name ends in ``"ISI"`` (``"bounded ISI"``, ``"PD+ stabilizing ISI"``, ...).

    Examples
    --------
    >>> f = pd.DataFrame({"PD+ ISI": [21540225.5], "PD+ stabilizing ISI": [85433.8955], "PD+ scale": [4.5027172]})
    >>> isi_to_digits(f).iloc[0].tolist()
    [21540200.0, 85433.9, 4.5027172]
    """
    if not (isinstance(digits, int) and digits >= 1):
        raise ValueError(f"`digits` must be a positive integer, got {digits!r}.")
    out = frame.copy()
    for column in out.columns:
        if str(column).endswith("ISI"):
            values = out[column].to_numpy(dtype=float)
            finite = np.isfinite(values) & (values != 0)
            exponent = np.zeros_like(values)
            exponent[finite] = np.floor(np.log10(np.abs(values[finite])))
            scale = 10.0 ** (digits - 1 - exponent)
            out[column] = np.where(finite, np.round(values * scale) / scale, values)
    return out

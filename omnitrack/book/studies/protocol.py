r"""One protocol for every law: the paper's four controllers and the literature's baselines, compared
under the same input bound, from the same starts, with their gains chosen by one rule.

**The laws** (:data:`LAWS`). The paper's four (unbounded (3.1)-(3.2), bounded (3.16)-(3.17), PD+
(4.7), cylindrical (4.9)-(4.10)) with the paper's gains scaled by one factor :math:`c`
(:math:`\gamma \to c\gamma`; for the unbounded law also :math:`\mu \to \sqrt{c}\,\mu`, so that its
damping ratio is kept), and the baselines of :mod:`omnitrack.book.studies.laws` with their one rate
:math:`\omega` (:func:`~omnitrack.book.studies.laws.family`): computed torque (run with the bound, and
once more without it), the PD+ law of Paden and Panja, Slotine and Li's law and a sliding-mode law
with a boundary layer.

**The scenarios** (:func:`scenario`). ``"paper"``: the robot (4.1) on the ellipse (4.2), every wheel
input bounded by the bounded controller's own peak from Table 1's start (:func:`bounded_peak`), from
four starts: Table 1's (4.6), 128 m off; Table 2's as the book reads it; at rest on the reference's
initial pose; and on the reference with the heading 3 rad off. ``"motor"``: chapter 19's platform,
the 12 V gear motor (a 30 N bound and its back-EMF damping) on the small ellipse of that chapter,
from rest 1 m and 1 rad off in four directions.

**The rule** (:func:`tune`). Each law's one gain is the one that minimizes the mean settling time
into :math:`\|e\| \le` :data:`SETTLE_TOL` over the scenario's starts, under its bound, on runs of
:attr:`Scenario.tune_horizon` (100 s on the paper's scenario); a start that has not settled by then
counts as twice that. The search scans
:data:`SCAN` gains evenly in the logarithm across the law's range, then as many between the best
one's neighbours, twice.

**The digital controller** (:data:`DIGITAL`, :func:`digital`): the motor scenario as a practitioner
would build it, every law sampled at a microcontroller's rate with its inputs applied one sample
late, from poses and headings with noise, its velocity differenced and filtered, and its state
predicted to the middle of the hold along the reference; several seeds of the noise.

**The measures** (:func:`measure`): settling time, peak applied wheel input, the time spent at the
bound, the ISI of the applied input beyond the feedforward,
:math:`\int_0^T \|U - P^{-1}(q_3)U^{(0)}\|^2 dt` (with :math:`U^{(0)}` of (3.2) for the plant, the
same function of the state for every law), and the RMS position and heading errors over the
scenario's horizon, separately. :func:`robustness` reruns each tuned law with the plant or its model
changed (:data:`VARIANTS`), or sampled from exact or noisy poses (:data:`SAMPLED`), and reports the
largest error over a late window; :func:`margins` reruns it with its gain a quarter lower and higher;
:func:`omnitrack.book.studies.saturation.feedforward_peak` says whether a robot can follow the reference
within the bound at all.

The module imports pandas; it is imported explicitly
(``from omnitrack.book.studies import protocol``).
"""
from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from ... import BoundedController, CylindricalController, PDPlusController, UnboundedController, simulate
from ...controllers import BuiltinController, feedforward_at
from ...model import input_matrix_inverse
from ...parameters import RobotParameters
from ...reference import HarmonicReference
from ..._validation import integer, positive_float
from .. import paper
from . import laws, units

__all__ = ["SETTLE_TOL", "SETTLE_HORIZON", "GRID_STEP", "SCAN", "TOLERANCE", "Law", "LAWS", "Scenario", "scenario",
           "bounded_peak", "run", "measure", "tune", "Tuned", "tuned_laws", "comparison", "VARIANTS",
           "robustness", "sampled", "SAMPLED", "SEED", "ROBUST_BLOWUP", "ROBUST_WINDOW", "SAMPLE_WINDOW", "BASELINE_KEYS", "margins", "match_settling", "equal_settling",
           "Digital", "DIGITAL", "digital", "digital_summary", "digital_tune"]

#: The band of "settled": ``||e|| <= SETTLE_TOL``, m and rad together (the book's one definition).
SETTLE_TOL = 0.01
#: Length of the runs that measure the settling time on the paper's scenario, s (the motor
#: scenario's are :attr:`Scenario.settle_horizon` long).
SETTLE_HORIZON = 300.0
#: Spacing of the output grid of the measured runs, s.
GRID_STEP = 0.005
#: Number of gains the search of :func:`tune` scans before it refines.
SCAN = 9
#: The integrator's tolerances in every run of the protocol (the settling times agree with those at
#: the default 1e-10 to about 1e-4 s).
TOLERANCE = 1e-8


@dataclasses.dataclass(frozen=True)
class Law:
    """A law of the protocol with its one gain.

    Attributes
    ----------
    key, label : str
    origin : {"paper", "baseline"}
    gain : str
        What the gain is (``"c"``, a factor on the paper's gains, or ``"ω"``, rad/s).
    bounds : (float, float)
        The range :func:`tune` searches.
    build : callable
        ``build(gain, params)``: the controller or compiled law for a robot believed to be ``params``.
    saturated : bool
        Whether the scenario's bound applies (``False`` only for computed torque without it).
    """

    key: str
    label: str
    origin: str
    gain: str
    bounds: tuple
    build: Callable
    saturated: bool = True

    def controller(self, gain: float, params: RobotParameters):
        """The law with ``gain``, for a robot believed to be ``params``."""
        return self.build(positive_float(gain, "gain"), params)


def _paper_law(cls, gamma, mu=None):
    if mu is None:
        return lambda c, params: cls(tuple(c * g for g in gamma))
    return lambda c, params: cls(tuple(c * g for g in gamma), tuple(math.sqrt(c) * m for m in mu))


def _baseline(name):
    return lambda omega, params: laws.family(name, omega, params)


#: The baselines of the literature among :data:`LAWS` (computed torque saturated).
BASELINE_KEYS = ("computed_torque", "pd_plus", "slotine_li", "sliding_mode")

#: Every law of the protocol, by key.
LAWS = {law.key: law for law in (
    Law("unbounded", "unbounded (3.1)-(3.2)", "paper", "c", (0.01, 100.0),
        _paper_law(UnboundedController, paper.GAMMA_UNBOUNDED, paper.MU_UNBOUNDED)),
    Law("bounded", "bounded (3.16)-(3.17)", "paper", "c", (0.01, 100.0),
        _paper_law(BoundedController, paper.GAMMA_BOUNDED)),
    Law("pdplus", "PD+ (4.7)", "paper", "c", (0.01, 100.0), _paper_law(PDPlusController, paper.GAMMA_PDPLUS)),
    Law("cylindrical", "cylindrical (4.9)-(4.10)", "paper", "c", (0.01, 100.0),
        _paper_law(CylindricalController, paper.GAMMA_BOUNDED)),
    Law("computed_torque", "saturated computed torque", "baseline", "ω", (0.01, 30.0),
        _baseline("computed_torque")),
    Law("computed_torque_free", "computed torque without the bound", "baseline", "ω", (0.01, 30.0),
        _baseline("computed_torque"), saturated=False),
    Law("pd_plus", "PD+ of Paden and Panja", "baseline", "ω", (0.01, 30.0), _baseline("pd_plus")),
    Law("slotine_li", "Slotine-Li", "baseline", "ω", (0.01, 30.0), _baseline("slotine_li")),
    Law("sliding_mode", "sliding mode with a boundary layer", "baseline", "ω", (0.01, 30.0),
        _baseline("sliding_mode")),
)}


def _law(law) -> Law:
    if isinstance(law, Law):
        return law
    if isinstance(law, str) and law in LAWS:
        return LAWS[law]
    raise ValueError(f"`law` must be a Law or one of {list(LAWS)}, got {law!r}.")


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A robot, its reference, its input bound and the starts the laws are compared from.

    Attributes
    ----------
    key, title : str
    params : RobotParameters
    reference : HarmonicReference
    input_limit : float
        The bound on every wheel input, N.
    q_initial, dq_initial : ndarray, shape (n, 3)
    start_labels : tuple of str
    horizon : float
        The horizon of the indices, s.
    settle_horizon : float
        The length of the runs that measure the settling time, s.
    tune_horizon : float
        The length of the runs of :func:`tune`, s (the gains it compares settle well within it).
    sample_rate : float
        The rate of the sampled runs of :func:`robustness` (:data:`SAMPLED`), Hz.
    robust_horizon : float
        The length of the continuous runs of :func:`robustness` (:data:`VARIANTS`), s.
    """

    key: str
    title: str
    params: RobotParameters
    reference: HarmonicReference
    input_limit: float
    q_initial: np.ndarray
    dq_initial: np.ndarray
    start_labels: tuple
    horizon: float
    settle_horizon: float
    tune_horizon: float
    sample_rate: float
    robust_horizon: float

    def start(self, i: int) -> tuple:
        """The ``i``-th start, ``(q_initial, dq_initial)``."""
        return self.q_initial[i], self.dq_initial[i]


@functools.lru_cache(maxsize=None)
def bounded_peak() -> float:
    r"""The bounded controller's (4.5) peak wheel input from Table 1's start over its 120 s,
    :math:`\max_t\max_j|U_j|` on a grid of :data:`GRID_STEP`, N.

    Examples
    --------
    >>> round(bounded_peak(), 1)
    514.3
    """
    run = simulate(BoundedController(paper.GAMMA_BOUNDED), paper.Q_INITIAL_FIG5, paper.DQ_INITIAL_FIG5, 120.0,
                   n_points=int(round(120.0 / GRID_STEP)) + 1)
    return float(np.max(np.abs(run.U)))


@functools.lru_cache(maxsize=None)
def scenario(key: str = "paper") -> Scenario:
    """The scenario ``"paper"`` or ``"motor"`` (see the module's description).

    Examples
    --------
    >>> s = scenario("motor")
    >>> s.input_limit, s.q_initial.shape, round(s.params.h, 6)
    (30.0, (4, 3), 9.0)
    """
    if key == "paper":
        ref = HarmonicReference.paper()
        q0, dq0, _ = ref.evaluate(0.0)
        q = np.array([paper.Q_INITIAL_FIG5, paper.table2_initial_state()[0], q0, q0 + [0.0, 0.0, 3.0]], dtype=float)
        dq = np.array([paper.DQ_INITIAL_FIG5, paper.table2_initial_state()[1], np.zeros(3), dq0], dtype=float)
        labels = ("Table 1's start", "Table 2's start", "at rest on the reference", "heading 3 rad off")
        return Scenario(key="paper", title="the robot (4.1) on the ellipse (4.2)", params=RobotParameters.paper(),
                        reference=ref, input_limit=bounded_peak(), q_initial=q, dq_initial=dq, start_labels=labels,
                        horizon=120.0, settle_horizon=SETTLE_HORIZON, tune_horizon=100.0, sample_rate=1000.0,
                        robust_horizon=300.0)
    if key == "motor":
        motor = units.ASSUMED_MOTOR
        params = motor.parameters(RobotParameters.paper())
        ref = units.realistic_reference()
        q, dq = units.rest_starts(ref, 1.0, 1.0, (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi))
        labels = tuple(f"1 m {d}, at rest" for d in ("east", "north", "west", "south"))
        return Scenario(key="motor", title="chapter 19's platform with a 12 V gear motor", params=params,
                        reference=ref, input_limit=motor.input_limit(params.r), q_initial=q, dq_initial=dq,
                        start_labels=labels, horizon=60.0, settle_horizon=120.0, tune_horizon=120.0,
                        sample_rate=100.0, robust_horizon=120.0)
    raise ValueError(f"`key` must be 'paper' or 'motor', got {key!r}.")


def _scenario(value) -> Scenario:
    return value if isinstance(value, Scenario) else scenario(value)


def run(law, gain: float, where="paper", *, start=None, plant: RobotParameters | None = None,
        believed: RobotParameters | None = None, t_final: float | None = None, **options):
    """One law with one gain in a scenario: every start in one batch (``start=None``) or one start.

    ``plant`` replaces the scenario's robot, ``believed`` the robot the law is designed for (both
    the scenario's by default); ``options`` go to :func:`~omnitrack.simulation.simulate` (among them
    ``input_limit``, the scenario's bound by default).

    Examples
    --------
    >>> batch = run("bounded", 1.0, "motor", t_final=30.0)
    >>> bool(batch.settled.all())
    True
    """
    law, s = _law(law), _scenario(where)
    plant = s.params if plant is None else plant
    believed = plant if believed is None else believed
    controller = law.controller(gain, believed)
    if isinstance(controller, BuiltinController):
        options["controller_params"] = believed
    q, dq = (s.q_initial, s.dq_initial) if start is None else s.start(integer(start, "start", 0))
    options.setdefault("rtol", TOLERANCE)
    options.setdefault("atol", TOLERANCE)
    options.setdefault("input_limit", s.input_limit if law.saturated else None)  # the scenario's, unless given
    return simulate(controller, q, dq, s.settle_horizon if t_final is None else t_final, params=plant,
                    reference=s.reference, settle_tol=SETTLE_TOL, **options)


def _objective(law: Law, s: Scenario, horizon: float | None = None) -> Callable:
    memo = {}
    horizon = s.tune_horizon if horizon is None else horizon

    def mean_settling(log_gain: float) -> float:
        if log_gain not in memo:
            batch = run(law, math.exp(log_gain), s, t_final=horizon, on_failure="record")
            t = np.where(batch.settled, batch.t_settle, 2.0 * horizon)
            memo[log_gain] = float(np.mean(t))
        return memo[log_gain]

    return mean_settling


@dataclasses.dataclass(frozen=True)
class Tuned:
    """A law's gain chosen by the rule of :func:`tune`.

    Attributes
    ----------
    law : str
    gain : float
    mean_settle : float
        The objective there, s (unsettled starts counted as twice the tuning horizon).
    interior : bool
        Whether the best scanned gain lies inside the range (not at one of its ends).
    """

    law: str
    gain: float
    mean_settle: float
    interior: bool


def tune(law, where="paper", *, n: int = SCAN, levels: int = 3) -> Tuned:
    """The gain of ``law`` that settles fastest on average over the scenario's starts, under its bound.

    ``n`` gains evenly spaced in the logarithm across the law's range, then ``levels - 1`` times
    ``n`` gains between the best one's neighbours: the gain is the best of a fixed grid, so that the
    choice does not depend on the last digits of the settling times.

    Examples
    --------
    >>> best = tune("slotine_li", "motor", n=5, levels=2)
    >>> best.interior, 0.1 < best.gain < 10
    (True, True)
    """
    law, s = _law(law), _scenario(where)
    f = _objective(law, s)
    best, interior = _grid_minimum(f, law.bounds, integer(n, "n", 3), integer(levels, "levels", 1))
    return Tuned(law.key, math.exp(best), f(best), interior)


def _grid_minimum(f: Callable, bounds, n: int, levels: int) -> tuple:
    """``(log gain, interior)``: the minimum of ``f`` (of the log gain) over ``n`` points evenly spaced in
    the logarithm across ``bounds``, then ``levels - 1`` times ``n`` points between the best one's
    neighbours; whether the first level's best lies inside the range."""
    lo, hi = math.log(bounds[0]), math.log(bounds[1])
    interior = True
    for level in range(levels):
        grid = np.linspace(lo, hi, n)
        values = [f(float(x)) for x in grid]
        i = int(np.argmin(values))
        if level == 0:
            interior = 0 < i < n - 1
        best = float(grid[i])
        lo, hi = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, n - 1)])
    return best, interior


def tuned_laws(where="paper", keys: Sequence[str] | None = None) -> dict:
    """:func:`tune` for every law (or those of ``keys``), by key. Computed torque without the bound
    keeps the saturated one's gain (without a bound, a stiffer gain always settles sooner)."""
    s = _scenario(where)
    keys = list(LAWS) if keys is None else [_law(k).key for k in keys]
    out = {}
    for key in keys:
        if key == "computed_torque_free":
            continue
        out[key] = tune(key, s)
    if "computed_torque_free" in keys:
        ct = out.get("computed_torque") or tune("computed_torque", s)
        out["computed_torque_free"] = Tuned("computed_torque_free", ct.gain, math.nan, ct.interior)
    return {k: out[k] for k in keys}


def match_settling(law, target: float, where="paper", *, upper: float | None = None, xtol: float = 1e-4) -> float:
    """The gain of ``law`` below ``upper`` (default: its :func:`tune` gain) whose mean settling time over
    the scenario's starts, under its bound, is ``target`` (s): ``scipy.optimize.brentq`` on the
    logarithm of the gain, between the law's lower limit and ``upper``, to ``xtol``.

    Examples
    --------
    >>> g = match_settling("slotine_li", 10.0, "motor", upper=3.0)
    >>> round(g, 3), round(float(run("slotine_li", g, "motor").t_settle.mean()), 3)
    (0.607, 10.0)
    """
    from scipy.optimize import brentq

    law, s = _law(law), _scenario(where)
    target = positive_float(target, "target")
    upper = tune(law, s).gain if upper is None else positive_float(upper, "upper")
    f = _objective(law, s, s.settle_horizon)

    def excess(log_gain):
        return f(log_gain) - target

    lo, hi = math.log(law.bounds[0]), math.log(upper)
    if not excess(lo) > 0 > excess(hi):
        raise ValueError(f"the mean settling time of {law.key} does not cross `target` = {target:g} s between "
                         f"the gains {law.bounds[0]:g} and {upper:g} ({f(lo):.4g} s and {f(hi):.4g} s).")
    return math.exp(brentq(excess, lo, hi, xtol=positive_float(xtol, "xtol")))


def equal_settling(where="paper", target: float | None = None, tuned: dict | None = None) -> pd.DataFrame:
    """Every baseline with the gain whose mean settling time is the bounded controller's with the paper's
    gains (or ``target``, s), and that controller itself: what each law spends to be as fast.

    Returns
    -------
    pandas.DataFrame
        One row per law: ``law``, ``label``, ``gain``, ``mean_settle`` (s), and over the starts the
        mean ``isi_beyond`` (N²·s), the largest ``peak`` (N) and the mean ``at_bound`` (s) of
        :func:`measure`.
    """
    s = _scenario(where)
    if target is None:
        target = float(np.mean(run("bounded", 1.0, s).t_settle))
    tuned = tuned_laws(s, BASELINE_KEYS) if tuned is None else tuned
    gains = {"bounded": 1.0}
    gains.update({key: match_settling(key, target, s, upper=tuned[key].gain) for key in BASELINE_KEYS})
    rows = []
    for key, gain in gains.items():
        m = pd.DataFrame([measure(key, gain, s, i) for i in range(s.q_initial.shape[0])])
        rows.append({"law": key, "label": LAWS[key].label, "gain": gain, "mean_settle": float(m.t_settle.mean()),
                     "isi_beyond": float(m.isi_beyond.mean()), "peak": float(m.peak.max()),
                     "at_bound": float(m.at_bound.mean())})
    return pd.DataFrame(rows)


def _grid(t_final: float) -> int:
    return int(round(t_final / GRID_STEP)) + 1


def measure(law, gain: float, where="paper", start: int = 0) -> dict:
    """The measures of one law with one gain from one start of a scenario.

    Returns
    -------
    dict
        ``t_settle`` (s, ``inf`` if not settled by the scenario's settling horizon), ``peak`` (the largest
        applied :math:`|U_j|`, N), ``at_bound`` (time with some :math:`|U_j|` at the bound, s),
        ``isi_beyond`` (ISI of :math:`U - P^{-1}U^{(0)}`, N²·s), ``rms_position`` (m) and
        ``rms_heading`` (rad), the last four over the scenario's horizon on a grid of
        :data:`GRID_STEP`.

    Examples
    --------
    >>> m = measure("bounded", 1.0)
    >>> round(m["peak"], 1), m["at_bound"] < 0.01   # it touches its own peak, the bound, once
    (514.3, True)
    """
    law, s = _law(law), _scenario(where)
    # one run: settled or not by the settling horizon, on a grid over the scenario's horizon
    grid = run(law, gain, s, start=start, t_eval=np.linspace(0.0, s.horizon, _grid(s.horizon)))
    t, U = grid.t, grid.U_applied
    ff = np.einsum("kij,kj->ki", input_matrix_inverse(grid.q[:, 2], s.params),
                   feedforward_at(t, grid.q[:, 2], s.params, s.reference))
    limit = s.input_limit if law.saturated else math.inf
    at_bound = (np.max(np.abs(U), axis=1) >= limit * (1 - 1e-6)).astype(float)
    return {"t_settle": float(grid.t_settle), "peak": float(np.max(np.abs(U))),
            "at_bound": float(np.trapezoid(at_bound, t)),
            "isi_beyond": float(np.trapezoid(np.sum((U - ff) ** 2, axis=1), t)),
            "rms_position": float(np.sqrt(np.trapezoid(np.sum(grid.e[:, :2] ** 2, axis=1), t) / s.horizon)),
            "rms_heading": float(np.sqrt(np.trapezoid(grid.e[:, 2] ** 2, t) / s.horizon))}


def _gain_settings(tuned: dict) -> list:
    """``(law, "paper" or "tuned", gain)``: the paper's four with the paper's gains (the factor 1), then every
    law of ``tuned`` with its tuned gain."""
    return ([(k, "paper", 1.0) for k, law in LAWS.items() if law.origin == "paper"]
            + [(k, "tuned", t.gain) for k, t in tuned.items()])


def comparison(where="paper", tuned: dict | None = None) -> pd.DataFrame:
    """Every law under the protocol, from every start of the scenario.

    The paper's four appear twice: with the paper's gains (``c = 1``) and tuned; the baselines
    tuned. ``tuned`` is :func:`tuned_laws`'s result, computed here if not given.

    Returns
    -------
    pandas.DataFrame
        One row per law, gain and start: ``law`` (key), ``label``, ``origin``, ``gains``
        (``"paper"`` or ``"tuned"``), ``gain``, ``start`` (index), ``start_label``, and the
        columns of :func:`measure`.
    """
    s = _scenario(where)
    tuned = tuned_laws(s) if tuned is None else tuned
    rows = []
    for key, which, gain in _gain_settings(tuned):
        law = LAWS[key]
        for i, label in enumerate(s.start_labels):
            rows.append({"law": key, "label": law.label, "origin": law.origin, "gains": which, "gain": gain,
                         "start": i, "start_label": label, **measure(law, gain, s, i)})
    return pd.DataFrame(rows)


def margins(where="paper", tuned: dict | None = None, factor: float = 1.25) -> pd.DataFrame:
    """How many starts each tuned law still settles from (by the tuning horizon) with its gain divided
    and multiplied by ``factor``: ``law``, ``gain``, ``settled_low``, ``settled_high``, ``starts``."""
    s = _scenario(where)
    factor = positive_float(factor, "factor")
    tuned = tuned_laws(s) if tuned is None else tuned
    rows = []
    for key, t in tuned.items():
        counts = [int(run(key, t.gain * f, s, t_final=s.tune_horizon, on_failure="record").settled.sum())
                  for f in (1 / factor, factor)]
        rows.append({"law": key, "gain": t.gain, "settled_low": counts[0], "settled_high": counts[1],
                     "starts": s.q_initial.shape[0]})
    return pd.DataFrame(rows)


def _changed(params: RobotParameters, **changes) -> RobotParameters:
    return dataclasses.replace(params, **changes)


#: The robustness runs, ``key -> (label, plant(params), believed(params))``, integrated continuously over the
#: scenario's :attr:`~Scenario.robust_horizon`.
VARIANTS = {
    "nominal": ("the model exact", lambda p: p, lambda p: p),
    "torque_drive": ("a torque-mode drive, no back-EMF (h = 0, known)", lambda p: _changed(p, cv=0.0),
                     lambda p: _changed(p, cv=0.0)),
    "centred": ("designed for a centred mass (d = 0)", lambda p: p, lambda p: _changed(p, d=0.0)),
    "payload": ("a 1 kg payload the law does not know (m0 + 5 %)", lambda p: _changed(p, m0=1.05 * p.m0),
                lambda p: p),
    "damping": ("half the damping the law assumes (h / 2)", lambda p: _changed(p, cv=0.5 * p.cv), lambda p: p),
}
#: The sampled runs, ``key -> (label, pose noise (m, m, rad))``: at the scenario's
#: :attr:`~Scenario.sample_rate`, over its :attr:`~Scenario.horizon`, the velocity the backward difference
#: of the sampled poses; the noise is white and Gaussian, with the seed :data:`SEED`.
SAMPLED = {
    "differenced": ("sampled, the velocity differenced from exact poses", (0.0, 0.0, 0.0)),
    "noisy": ("sampled, the velocity differenced from poses with 1 mm of noise", (1e-3, 1e-3, 0.0)),
}
#: The seed of the pose noise of :data:`SAMPLED`.
SEED = 2020


def sampled(law, gain: float, where="paper", start: int = 0, *, noise=(0.0, 0.0, 0.0), t_final: float | None = None):
    """One law sampled at the scenario's :attr:`~Scenario.sample_rate` with a zero-order hold, its
    velocity the backward difference of the sampled poses, with white Gaussian ``noise`` on them (standard
    deviations, m, m, rad; seed :data:`SEED`) (:func:`omnitrack.digital.simulate_sampled`), under the
    scenario's bound, from one start."""
    from ...digital import simulate_sampled

    law, s = _law(law), _scenario(where)
    q, dq = s.start(integer(start, "start", 0))
    return simulate_sampled(law.controller(gain, s.params), q, dq, s.horizon if t_final is None else t_final,
                            rate=s.sample_rate, velocity="difference", pose_noise=noise, seed=SEED,
                            params=s.params, reference=s.reference,
                            input_limit=s.input_limit if law.saturated else None, settle_tol=SETTLE_TOL)


def robustness(where="paper", tuned: dict | None = None, *,
               variants: Sequence[str] = tuple(VARIANTS) + tuple(SAMPLED)) -> pd.DataFrame:
    r"""Each tuned law with the plant or its model changed (:data:`VARIANTS`), or sampled (:data:`SAMPLED`),
    from every start.

    Returns
    -------
    pandas.DataFrame
        One row per law and variant: ``law``, ``label``, ``variant``, ``variant_label``, ``horizon`` and
        ``window`` (s), ``starts``, ``settled`` (how many of them stay in the band over the whole late
        window), and the largest errors over the horizon's last ``window`` seconds, worst over the
        starts (``inf`` for a run that failed, e.g. past :data:`ROBUST_BLOWUP`): ``late_position`` (m),
        ``late_heading`` (rad) and
        ``late_norm`` (:math:`\|e\|`, m and rad together).
    """
    s = _scenario(where)
    tuned = tuned_laws(s) if tuned is None else tuned
    rows = []
    for key, t in tuned.items():
        for variant in variants:
            if variant in SAMPLED:
                label, noise = SAMPLED[variant]
                horizon, window = s.horizon, SAMPLE_WINDOW
                late = _sampled_late(key, t.gain, s, noise, window)
            elif variant in VARIANTS:
                label, plant, believed = VARIANTS[variant]
                horizon, window = s.robust_horizon, ROBUST_WINDOW
                late = _continuous_late(key, t.gain, s, plant(s.params), believed(s.params), window)
            else:
                raise ValueError(f"`variants` must be among {list(VARIANTS) + list(SAMPLED)}, got {variant!r}.")
            position, heading, norm, settled = late
            rows.append({"law": key, "label": LAWS[key].label, "variant": variant, "variant_label": label,
                         "horizon": horizon, "window": window, "starts": s.q_initial.shape[0], "settled": settled,
                         "late_position": float(np.max(position)), "late_heading": float(np.max(heading)),
                         "late_norm": float(np.max(norm))})
    return pd.DataFrame(rows)


#: The blow-up bound of the robustness runs: a run with a state component beyond it (m, rad, m/s or rad/s)
#: has left the reference for good, and stops there as failed (a law that spins the robot up would
#: otherwise take ever smaller steps to the horizon).
ROBUST_BLOWUP = 1e4
#: The late window of the continuous robustness runs, s (the last part of :attr:`Scenario.robust_horizon`).
ROBUST_WINDOW = 20.0
#: The late window of the sampled runs, s (the last part of :attr:`Scenario.horizon`).
SAMPLE_WINDOW = 10.0


def _late(e, ok):
    """The largest position, heading and whole errors of each run over its late window (inf where a run
    failed), and how many runs stay in the band over all of it."""
    position = np.where(ok, np.max(np.linalg.norm(e[..., :2], axis=-1), axis=-1), np.inf)
    heading = np.where(ok, np.max(np.abs(e[..., 2]), axis=-1), np.inf)
    norm = np.where(ok, np.max(np.linalg.norm(e, axis=-1), axis=-1), np.inf)
    return position, heading, norm, int(np.sum(norm <= SETTLE_TOL))


def _continuous_late(key, gain, s, plant, believed, window):
    t_eval = np.linspace(s.robust_horizon - window, s.robust_horizon, 401)
    batch = run(key, gain, s, plant=plant, believed=believed, t_final=s.robust_horizon, t_eval=t_eval,
                on_failure="record", blowup=ROBUST_BLOWUP)
    e = batch.y[:, :, :3] - s.reference.evaluate(t_eval)[0]
    return _late(e, batch.ok)


def _sampled_late(key, gain, s, noise, window):
    """The late errors of :func:`sampled` runs from every start (inf for a run that failed)."""
    from ...simulation import SimulationError

    errors, ok = [], []
    for i in range(s.q_initial.shape[0]):
        try:
            one = sampled(key, gain, s, i, noise=noise)
        except SimulationError:
            errors.append(np.full((1, 3), np.inf))
            ok.append(False)
            continue
        late = one.t >= s.horizon - window
        errors.append(one.e[late])
        ok.append(True)
    size = max(e.shape[0] for e in errors)
    e = np.stack([np.resize(x, (size, 3)) if x.shape[0] != size else x for x in errors])  # a failed run's inf row
    return _late(e, np.array(ok))


# ------------------------------------------------------------------------------ the digital controller
@dataclasses.dataclass(frozen=True)
class Digital:
    """How the laws run as a digital controller (:func:`omnitrack.digital.simulate_sampled`).

    Attributes
    ----------
    rate : float
        The sampling rate, Hz.
    delay_samples : float
        The computation delay in sample periods.
    pose_noise : tuple
        The standard deviations of the measured pose (m, m, rad).
    predict, predict_rate : str or None
        The hold compensation.
    seeds : tuple of int
        The seeds of the noise, one run each.
    velocity : str
        The velocity estimate.
    filter_time : float
        Its filter's time constant, s (``velocity="filtered"``).
    window : float
        The late window, s (the last part of the scenario's :attr:`~Scenario.horizon`).
    max_step : float
        The longest Runge-Kutta step inside a hold, s.
    """

    rate: float
    delay_samples: float
    pose_noise: tuple
    predict: str | None
    predict_rate: str | None
    seeds: tuple
    velocity: str = "filtered"
    filter_time: float = 0.02
    window: float = SAMPLE_WINDOW
    max_step: float = 0.01

    def uncompensated(self) -> "Digital":
        """The same controller without the hold compensation."""
        return dataclasses.replace(self, predict=None, predict_rate=None)

    def with_velocity_sensor(self) -> "Digital":
        """The same controller given the true velocity (a velocity sensor) instead of the filtered difference."""
        return dataclasses.replace(self, velocity="exact", filter_time=0.0)

    def simulate(self, controller, where, start: int, seed: int, *, input_limit: float | None):
        """One run of ``controller`` as this digital controller in the scenario ``where``, from its start
        ``start``, with the noise's ``seed``, over the scenario's :attr:`~Scenario.settle_horizon` (long
        enough for the slowest law's start to die out) (:func:`omnitrack.digital.simulate_sampled`)."""
        from ...digital import simulate_sampled

        s = _scenario(where)
        return simulate_sampled(controller, *s.start(start), s.settle_horizon, rate=self.rate, velocity=self.velocity,
                                filter_time=self.filter_time, pose_noise=self.pose_noise, seed=seed,
                                delay_samples=self.delay_samples, predict=self.predict,
                                predict_rate=self.predict_rate, params=s.params, reference=s.reference,
                                input_limit=input_limit, max_step=self.max_step, blowup=ROBUST_BLOWUP)


#: The realistic digital controller: 100 Hz, the inputs applied one sample (10 ms) late, 1 mm and
#: 5 mrad (0.29 deg) of noise on the measured pose, the velocity differenced and filtered with a
#: time constant of 20 ms, the state predicted to the middle of the hold along the reference, six
#: seeds; one Runge-Kutta step a hold (its runs agree with four steps a hold to eight digits).
DIGITAL = Digital(rate=100.0, delay_samples=1.0, pose_noise=(1e-3, 1e-3, 5e-3), predict="mid-hold",
                  predict_rate="reference", seeds=tuple(range(2020, 2026)))


def digital(where="motor", tuned: dict | None = None, setting: Digital = DIGITAL, *,
            paper_gains: bool = True) -> pd.DataFrame:
    r"""Every law of :func:`comparison` (the paper's four with the paper's gains and tuned, the baselines
    tuned; the paper's gains left out with ``paper_gains=False``, and only the laws of ``tuned``) run as
    the digital controller ``setting`` from every start of the scenario, once per seed, under the
    scenario's bound (:meth:`Digital.simulate`).

    Returns
    -------
    pandas.DataFrame
        One row per law, gains, start and seed: ``law``, ``label``, ``origin``, ``gains``, ``gain``,
        ``start``, ``seed``, the columns of :func:`omnitrack.book.studies.digital.late_measures` over
        the setting's late window (``at_bound`` against the scenario's bound, also for computed torque
        run without it: how often it asks for more than the motor gives), and ``settled``
        (``late_error`` within :data:`SETTLE_TOL`); ``inf`` errors, ``settled`` False and ``at_bound``
        1 for a run that failed.
    """
    from ...simulation import SimulationError
    from .digital import late_measures

    s = _scenario(where)
    tuned = tuned_laws(s) if tuned is None else tuned
    rows = []
    for key, which, gain in _gain_settings(tuned):
        if which == "paper" and (not paper_gains or key not in tuned):
            continue
        law = LAWS[key]
        controller = law.controller(gain, s.params)
        limit = s.input_limit if law.saturated else None
        for i in range(s.q_initial.shape[0]):
            for seed in setting.seeds:
                row = {"law": key, "label": law.label, "origin": law.origin, "gains": which, "gain": gain, "start": i,
                       "seed": seed}
                try:
                    one = setting.simulate(controller, s, i, seed, input_limit=limit)
                    measured = late_measures(one, setting.window, s.input_limit)
                except SimulationError:
                    measured = dict.fromkeys(("late_error", "late_position", "late_heading", "input_noise",
                                              "peak_input"), math.inf) | {"at_bound": 1.0}
                rows.append({**row, **measured, "settled": measured["late_error"] <= SETTLE_TOL})
    return pd.DataFrame(rows)


def digital_summary(frame: pd.DataFrame) -> pd.DataFrame:
    """:func:`digital`'s runs, one row per law and gains (in the frame's order): ``law, label, origin,
    gains, gain``, ``runs`` and ``settled`` (how many), the late error's ``mean``, ``spread`` (standard
    deviation over the runs) and ``worst`` (m and rad together), the mean ``late_position`` (m) and
    ``late_heading`` (rad), and the means of ``peak_input`` (N), ``at_bound`` and ``input_noise`` (N)."""
    keys = ["law", "label", "origin", "gains", "gain"]
    grouped = frame.groupby(keys, sort=False)
    out = grouped.agg(runs=("settled", "size"), settled=("settled", "sum"), mean=("late_error", "mean"),
                      spread=("late_error", "std"), worst=("late_error", "max"),
                      late_position=("late_position", "mean"), late_heading=("late_heading", "mean"),
                      peak_input=("peak_input", "mean"), at_bound=("at_bound", "mean"),
                      input_noise=("input_noise", "mean"))
    return out.reset_index()


def digital_tune(law, where="motor", setting: Digital = DIGITAL, *, n: int = 5, levels: int = 2,
                 seeds: int = 1) -> Tuned:
    """The gain of ``law`` that ends closest to the reference as the digital controller ``setting``: the
    least mean late error :math:`\\|e\\|` over the scenario's starts and the first ``seeds`` seeds of the
    setting, on the grid of :func:`tune` (``n`` gains across the law's range, refined ``levels - 1``
    times). A run that fails counts as infinitely far off. ``Tuned.mean_settle`` holds that mean
    late error (m and rad)."""
    from ...simulation import SimulationError
    from .digital import late_error

    law, s = _law(law), _scenario(where)
    chosen = setting.seeds[:integer(seeds, "seeds", 1)]
    memo = {}

    def mean_late(log_gain: float) -> float:
        if log_gain not in memo:
            controller = law.controller(math.exp(log_gain), s.params)
            errors = []
            for i in range(s.q_initial.shape[0]):
                for seed in chosen:
                    try:
                        one = setting.simulate(controller, s, i, seed, input_limit=s.input_limit if law.saturated
                                               else None)
                        errors.append(late_error(one, setting.window))
                    except SimulationError:
                        errors.append(math.inf)
            memo[log_gain] = float(np.mean(errors))
        return memo[log_gain]

    best, interior = _grid_minimum(mean_late, law.bounds, integer(n, "n", 3), integer(levels, "levels", 1))
    return Tuned(law.key, math.exp(best), mean_late(best), interior)

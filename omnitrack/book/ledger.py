r"""The reproduction ledger (chapter 10): the computations behind each reading of what section 4 leaves open.

The paper prints some of its set-up garbled or not at all: the exponent of :math:`c_v`, the
formula of :math:`I_s`, the angle term of (4.10), the initial data and the horizon of Table 2,
the normalization of its RMSE. Chapter 10 settles each point with the functions here:

- the readings of Table 2's set-up: :data:`TABLE2_READING` (the book's, settled by the
  candidate search of :mod:`omnitrack.book.candidates`), :func:`table2_reading` and
  :func:`table2_initial_state`;
- :func:`ledger_simulate` and :func:`fixed_step_simulate`: a small, independent, **ledger-only**
  right-hand side of the closed loop (:func:`ledger_rhs`) written from the public parameters
  and the reference, used for variants the package does not offer (the feedforward with the
  reference angle, another inertia :math:`I_s`, readings of (4.10) beyond the package's) and for
  solvers other than the compiled DOP853 (an ode45-like Dormand-Prince 5(4), fixed-step RK4 and
  Euler);
- the variants and candidates computed with it or with the package: :func:`table1_variant`,
  :func:`table2_variant`, :func:`third_readings_table`, :func:`generalized_force_isi`,
  :func:`damping_candidates`, :func:`inertia_candidates`, :func:`sign_convention_check`,
  :func:`pdplus_initial_candidates`, :func:`rmse_normalizations` and
  :func:`table2_rmse_components`.

It is the lowest of the three modules behind the tables: what an entry of Tables 1 and 2 is
(:data:`TABLE1_SETUPS`, :data:`TABLE2_ENTRIES`, :data:`QUANTITY_LABELS`) and the frames of
published against computed values (:func:`table1_frame`, :func:`table2_frame`) are defined here
and shared with :mod:`omnitrack.book.tables` (the tables regenerated, chapter 08) and
:mod:`omnitrack.book.candidates`, which both import this module; it imports neither.

This module imports pandas; it is imported explicitly (``from omnitrack.book import ledger``),
never by ``import omnitrack``.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from . import paper
from ..controllers import (BoundedController, CylindricalController, PDPlusController,
                          UnboundedController)
from ..parameters import RobotParameters
from ..reference import HarmonicReference
from ..simulation import simulate

__all__ = ["TABLE2_READING", "TABLE2_ENTRIES", "TABLE1_SETUPS", "QUANTITY_LABELS", "INITIAL_READINGS",
           "table2_reading", "table2_initial_state", "table1_frame", "table2_frame", "grid_intervals",
           "LEDGER_THIRD_READINGS", "LedgerRun", "ledger_rhs", "ledger_simulate", "fixed_step_simulate",
           "table1_variant", "table2_variant", "third_readings_table", "generalized_force_isi",
           "damping_candidates", "inertia_candidates", "table2_rmse_components", "rmse_normalizations",
           "pdplus_initial_candidates", "sign_convention_check"]


#: The book's reading of the set-up behind Table 2, settled by the ledger's candidate search
#: (:func:`omnitrack.book.candidates.table2_candidates`): the printed initial data are the initial
#: state itself, the horizon is 50 s, the third component of (4.10) is :math:`-\gamma_3 \sin(e_3/2)`,
#: and RMSE is the integral over all three components with ``1/T``.
TABLE2_READING = {"initial": "absolute", "t_final": 50.0, "third": "sin_half", "rmse": "integral"}

#: The six published entries of Table 2 in display order: (controller, quantity).
TABLE2_ENTRIES = tuple((c, k) for c in ("bounded", "cylindrical") for k in ("isi", "rmse_e", "rmse_de"))

#: The set-ups of :data:`omnitrack.book.paper.SETUPS` behind the entries of Table 1: controller -> set-up.
TABLE1_SETUPS = {"bounded": "fig5-7", "pdplus": "fig11-12"}

#: The labels of the indices in the ``quantity`` column of the tables: index -> label.
QUANTITY_LABELS = {"isi": "ISI", "rmse_e": "RMSE(e)", "rmse_de": "RMSE(e')"}

#: The readings of the initial data printed for Table 2, see :func:`table2_initial_state`.
INITIAL_READINGS = ("absolute", "deviation", "absolute_position", "absolute_velocity")

_TABLE1_LABELS = {"bounded": "bounded (3.16)-(3.17), gains (4.5)",
                  "pdplus": "PD+ (4.7), gains (4.8)"}

_TABLE2_LABELS = {"bounded": "bounded (3.16)-(3.17), gains (4.5)",
                  "cylindrical": "cylindrical (4.9)-(4.10), gains (4.5)"}


# =========================================================================== entries and readings of the tables
def table2_reading(initial: str | None = None, t_final: float | None = None, third: str | None = None,
                   rmse: str | None = None) -> dict:
    """The book's reading of Table 2's set-up, :data:`TABLE2_READING`, with some of its parts replaced.

    Parameters
    ----------
    initial, t_final, third, rmse : optional
        As for :func:`omnitrack.book.tables.table2`; ``None`` keeps the book's reading.

    Returns
    -------
    dict
        Keys ``initial, t_final, third, rmse``.

    Raises
    ------
    ValueError
        When ``rmse`` is neither ``"integral"`` nor ``"positions"``.

    Examples
    --------
    >>> table2_reading(t_final=120.0)
    {'initial': 'absolute', 't_final': 120.0, 'third': 'sin_half', 'rmse': 'integral'}
    """
    reading = dict(TABLE2_READING)
    for name, value in (("initial", initial), ("t_final", t_final), ("third", third), ("rmse", rmse)):
        if value is not None:
            reading[name] = value
    if reading["rmse"] not in ("integral", "positions"):
        raise ValueError(f"`rmse` must be 'integral' or 'positions', got {reading['rmse']!r}.")
    return reading


def table2_initial_state(reading: str = "absolute"):
    r"""Initial ``(q_initial, dq_initial)`` of Table 2 under a reading of its printed "initial deviations".

    The paper prints :math:`e(0) = (10, -10, -3)`, :math:`\dot e(0) = (5, -5, 3)`
    (:data:`omnitrack.book.paper.TABLE2_INITIAL_DATA`).

    Parameters
    ----------
    reading : {"absolute", "deviation", "absolute_position", "absolute_velocity"}
        ``"absolute"``: the printed numbers are :math:`q(0)`, :math:`\dot q(0)` themselves;
        ``"deviation"``: :math:`q(0) = q^{(0)}(0) + e(0)`, :math:`\dot q(0) = \dot q^{(0)}(0) + \dot e(0)`
        (what the words say); ``"absolute_position"``: :math:`q(0)` absolute, the rate a
        deviation; ``"absolute_velocity"``: the converse.

    Returns
    -------
    tuple of two ndarrays of shape (3,)

    Examples
    --------
    >>> q_initial, dq_initial = table2_initial_state("absolute_position")
    >>> q_initial.tolist(), dq_initial.tolist()
    ([10.0, -10.0, -3.0], [5.0, 25.0, 13.0])
    """
    if reading not in INITIAL_READINGS:
        raise ValueError(f"`reading` must be one of {', '.join(INITIAL_READINGS)}, got {reading!r}.")
    if reading in ("absolute", "deviation"):
        q_initial, dq_initial = paper.table2_initial_state(reading)
        return np.array(q_initial, dtype=float), np.array(dq_initial, dtype=float)
    q_abs, dq_abs = paper.table2_initial_state("absolute")
    q_dev, dq_dev = paper.table2_initial_state("deviation")
    if reading == "absolute_position":
        return np.array(q_abs, dtype=float), np.array(dq_dev, dtype=float)
    return np.array(q_dev, dtype=float), np.array(dq_abs, dtype=float)


def _frame(rows) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=["quantity", "controller", "description", "paper", "ours"])
    frame["relative_deviation"] = (frame["ours"] - frame["paper"]) / frame["paper"]
    return frame


def table1_frame(values: dict, quantity: str = "ISI") -> pd.DataFrame:
    """The published entries of Table 1 beside computed values, one row per controller.

    Parameters
    ----------
    values : dict
        ``{"bounded": value, "pdplus": value}``, keyed like :data:`TABLE1_SETUPS`.
    quantity : str
        What the values are (the ``quantity`` column).

    Returns
    -------
    pandas.DataFrame
        Columns ``quantity, controller, description, paper, ours, relative_deviation`` with
        ``relative_deviation = (ours - paper) / paper``.
    """
    return _frame([(quantity, key, _TABLE1_LABELS[key], paper.TABLE1_PUBLISHED[key], values[key])
                   for key in TABLE1_SETUPS])


def table2_frame(values: dict) -> pd.DataFrame:
    """The published entries of Table 2 beside computed values, in the order of :data:`TABLE2_ENTRIES`.

    Parameters
    ----------
    values : dict
        ``{controller: {"isi": ..., "rmse_e": ..., "rmse_de": ...}}`` for ``"bounded"`` and
        ``"cylindrical"``.

    Returns
    -------
    pandas.DataFrame
        Six rows, columns ``quantity, controller, description, paper, ours, relative_deviation``.
    """
    return _frame([(QUANTITY_LABELS[quantity], key, _TABLE2_LABELS[key], paper.TABLE2_PUBLISHED[key][quantity],
                    values[key][quantity]) for key, quantity in TABLE2_ENTRIES])


def grid_intervals(t_final: float, dt: float) -> int:
    """The number of steps ``dt`` in ``t_final``, which must be an integer (to 1e-9).

    Raises
    ------
    ValueError
        When ``dt`` is not a positive number or does not divide ``t_final``.

    Examples
    --------
    >>> grid_intervals(120.0, 0.01)
    12000
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"`dt` must be a positive number, got {dt!r}.")
    n = t_final / dt
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise ValueError(f"`t_final / dt` must be an integer, got {t_final!r} / {dt!r}.")
    return int(round(n))


# =========================================================================== ledger-only model
#: Readings of the third component of (4.10) available to the ledger-only model: the package's
#: three and ``"half_sin"``, :math:`\tfrac12 \sin e_3` (the "2" of the OCR as a denominator of
#: the whole term).
LEDGER_THIRD_READINGS = {
    "sin": lambda e: math.sin(e),
    "sin_half": lambda e: math.sin(0.5 * e),
    "two_sin_half": lambda e: 2.0 * math.sin(0.5 * e),
    "half_sin": lambda e: 0.5 * math.sin(e),
}


@dataclasses.dataclass(frozen=True)
class LedgerRun:
    """A run of the ledger-only model (:func:`ledger_simulate`, :func:`fixed_step_simulate`).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Output times (for ``refine``, the ode45-like output; for a fixed step, the grid).
    y : ndarray, shape (n, 10)
        ``q, q'`` and the running integrals of ``||U||^2, ||e||^2, ||e'||^2, ||U0 + U1 + U2||^2``.
    integrands : ndarray, shape (n, 4)
        The four integrands at the output times.
    e, de : ndarray, shape (n, 3)
        Tracking errors at the output times.
    method : str
    nfev : int
    """

    t: np.ndarray
    y: np.ndarray
    integrands: np.ndarray
    e: np.ndarray
    de: np.ndarray
    method: str
    nfev: int

    @property
    def t_final(self) -> float:
        return float(self.t[-1])

    @property
    def isi(self) -> float:
        """ISI integrated with the solution (the solver's own quadrature)."""
        return float(self.y[-1, 6])

    @property
    def rmse_e(self) -> float:
        return math.sqrt(self.y[-1, 7] / self.t_final)

    @property
    def rmse_de(self) -> float:
        return math.sqrt(self.y[-1, 8] / self.t_final)

    @property
    def isi_force(self) -> float:
        r""":math:`\int_0^T \|U^{(0)} + U^{(1)} + U^{(2)}\|^2 dt`, the generalized force instead of the wheel inputs."""
        return float(self.y[-1, 9])

    @property
    def isi_trapezoid(self) -> float:
        """ISI as the trapezoid rule over the output times."""
        return float(np.trapezoid(self.integrands[:, 0], self.t))

    @property
    def rmse_e_sampled(self) -> float:
        """RMSE(e) as the root of the mean of ``||e||^2`` over the output times."""
        return math.sqrt(float(np.mean(self.integrands[:, 1])))

    @property
    def rmse_de_sampled(self) -> float:
        """RMSE(e') as the root of the mean of ``||e'||^2`` over the output times."""
        return math.sqrt(float(np.mean(self.integrands[:, 2])))


def ledger_rhs(controller, params: RobotParameters, reference: HarmonicReference,
               feedforward: str = "actual", third: str | None = None, Is: float | None = None):
    """The closed loop (2.6) with its controller, as a scalar Python right-hand side.

    Written from the public parameters (:class:`omnitrack.parameters.RobotParameters`) and the
    fields of :class:`omnitrack.reference.HarmonicReference`, independently of the package's
    kernels. ``feedforward="reference"`` evaluates A and B of (3.2) at the reference angle.

    Parameters
    ----------
    controller : controller
        One of omnitrack's four controllers.
    params : RobotParameters
    reference : HarmonicReference
    feedforward, third, Is
        As for :func:`ledger_simulate`.

    Returns
    -------
    rhs : callable
        ``rhs(t, y)`` with ``y`` of length 10 (``q, q'`` and the four running integrals of
        :attr:`LedgerRun.y`) returns the list of the ten derivatives.
    errors : callable
        ``errors(t, q, dq)`` returns the tracking errors ``(e, e')`` at the times ``t``.
    """
    if feedforward not in ("actual", "reference"):
        raise ValueError(f"`feedforward` must be 'actual' or 'reference', got {feedforward!r}.")
    if not isinstance(reference, HarmonicReference):
        raise TypeError(f"`reference` must be a HarmonicReference, got {reference!r}.")
    m, m2, m0d, alpha, h, a = params.m, params.m2, params.m0d, params.alpha, params.h, params.a
    Is = params.Is if Is is None else float(Is)
    if not (math.isfinite(Is) and Is > m0d * m0d / m):
        raise ValueError(f"`Is` must exceed (m0 d)^2 / m = {m0d * m0d / m:.6g} (A positive definite), got {Is!r}.")
    pivot = Is - m0d * m0d / m
    ref = [tuple(getattr(reference, f)[i] for f in ("offset", "rate", "amplitude", "frequency", "phase"))
           for i in range(3)]
    gamma = controller.gamma
    mu = controller.mu if isinstance(controller, UnboundedController) else (0.0, 0.0, 0.0)
    if isinstance(controller, (PDPlusController, UnboundedController)):
        pos = (lambda e: e,) * 3
    elif isinstance(controller, BoundedController):
        pos = (math.atan,) * 3
    elif isinstance(controller, CylindricalController):
        key = controller.third if third is None else third
        if key not in LEDGER_THIRD_READINGS:
            raise ValueError(f"`third` must be one of {', '.join(LEDGER_THIRD_READINGS)}, got {key!r}.")
        pos = (math.atan, math.atan, LEDGER_THIRD_READINGS[key])
    else:
        raise TypeError(f"`controller` must be one of omnitrack's controllers, got {controller!r}.")
    if third is not None and not isinstance(controller, CylindricalController):
        raise ValueError("`third` applies to a CylindricalController only.")
    g1, g2, g3 = gamma
    mu1, mu2, mu3 = mu
    p1, p2, p3 = pos
    two_a2h = 2.0 * a * a * h
    three_a2 = 3.0 * a * a
    sin, cos = math.sin, math.cos
    use_reference_angle = feedforward == "reference"

    def rhs(t, y):
        rq = []
        for off, rate, amp, freq, phase in ref:
            arg = freq * t + phase
            cs, sn = cos(arg), sin(arg)
            rq.append((off + rate * t + amp * cs, rate - amp * freq * sn, -amp * freq * freq * cs))
        (r1, dr1, ddr1), (r2, dr2, ddr2), (r3, dr3, ddr3) = rq
        q1, q2, q3, dq1, dq2, dq3 = y.tolist()[:6] if isinstance(y, np.ndarray) else y[:6]
        e1, e2, e3 = q1 - r1, q2 - r2, q3 - r3
        de1, de2, de3 = dq1 - dr1, dq2 - dr2, dq3 - dr3
        s, c = m0d * sin(alpha + q3), m0d * cos(alpha + q3)
        if use_reference_angle:
            sf, cf = m0d * sin(alpha + r3), m0d * cos(alpha + r3)
        else:
            sf, cf = s, c
        # U0 = A(angle) q0'' + B(angle, q0_3') q0', Eq. (3.2)
        u01 = m * ddr1 - sf * ddr3 + h * dr1 + m2 * dr3 * dr2 - cf * dr3 * dr3
        u02 = m * ddr2 + cf * ddr3 - m2 * dr3 * dr1 + h * dr2 - sf * dr3 * dr3
        u03 = -sf * ddr1 + cf * ddr2 + Is * ddr3 + two_a2h * dr3
        v1 = u01 - mu1 * de1 - g1 * p1(e1)
        v2 = u02 - mu2 * de2 - g2 * p2(e2)
        v3 = u03 - mu3 * de3 - g3 * p3(e3)
        # A(q3) q'' = v - B(q3, q3') q', solved in closed form
        f1 = v1 - (h * dq1 + m2 * dq3 * dq2 - c * dq3 * dq3)
        f2 = v2 - (-m2 * dq3 * dq1 + h * dq2 - s * dq3 * dq3)
        f3 = v3 - two_a2h * dq3
        x3 = (f3 + (s * f1 - c * f2) / m) / pivot
        return [dq1, dq2, dq3, (f1 + s * x3) / m, (f2 - c * x3) / m, x3,
                (2.0 / 3.0) * (v1 * v1 + v2 * v2) + v3 * v3 / three_a2,
                e1 * e1 + e2 * e2 + e3 * e3, de1 * de1 + de2 * de2 + de3 * de3,
                v1 * v1 + v2 * v2 + v3 * v3]

    def errors(t, q, dq):
        q_ref, dq_ref, _ = reference.evaluate(t)
        return q - q_ref, dq - dq_ref

    return rhs, errors


def _initial(q_initial, dq_initial):
    y0 = np.zeros(10)
    y0[:3] = np.asarray(q_initial, dtype=float)
    y0[3:6] = np.asarray(dq_initial, dtype=float)
    if y0[:6].shape != (6,) or not np.all(np.isfinite(y0)):
        raise ValueError("`q_initial` and `dq_initial` must be three finite numbers each.")
    return y0


def ledger_simulate(controller, q_initial, dq_initial, t_final: float, *, feedforward: str = "actual",
                    third: str | None = None, Is: float | None = None, method: str = "DOP853",
                    rtol: float = 1e-10, atol: float = 1e-10, t_eval=None, refine: int | None = None,
                    params: RobotParameters | None = None,
                    reference: HarmonicReference | None = None) -> LedgerRun:
    r"""Integrate the ledger-only closed loop with scipy's ``solve_ivp``.

    **Ledger-only.** The right-hand side is written here from the public parameters and the
    reference, independently of the package's compiled kernels (the tests check that the two
    agree). It offers variants the package does not:

    - ``feedforward="reference"``: the feedforward of (3.2) with the reference angle inside
      :math:`A` and :math:`B`,

      .. math::

          U^{(0)} = A\big(q^{(0)}_3\big)\,\ddot q^{(0)} + B\big(q^{(0)}_3, \dot q^{(0)}_3\big)\,\dot q^{(0)}

      instead of the actual angle :math:`q_3`;
    - ``Is``: another rotational inertia in :math:`A` (both in the robot and in the feedforward);
    - ``third``: a reading of the third component of (4.10) from :data:`LEDGER_THIRD_READINGS`.

    Parameters
    ----------
    controller : controller
        One of omnitrack's four controllers.
    q_initial, dq_initial : array_like, shape (3,)
    t_final : float
    feedforward : {"actual", "reference"}
    third : str, optional
        For a :class:`omnitrack.controllers.CylindricalController` only (default: its own).
    Is : float, optional
        Rotational inertia, kg m^2 (default: the parameters').
    method : str
        A ``solve_ivp`` method (``"DOP853"``, ``"RK45"``, ...).
    rtol, atol : float
    t_eval : array_like, optional
        Output times; by default the solver's steps (refined, see ``refine``).
    refine : int, optional
        Output ``refine`` equally spaced points inside each step, as MATLAB's ode45 does with
        its default ``Refine = 4``.
    params : RobotParameters, optional
    reference : HarmonicReference, optional

    Returns
    -------
    LedgerRun

    Examples
    --------
    >>> from omnitrack.book.paper import SETUPS
    >>> s = SETUPS["fig5-7"]
    >>> run = ledger_simulate(s.controller, s.q_initial, s.dq_initial, 10.0, rtol=1e-9, atol=1e-9)
    >>> exact = simulate(s.controller, s.q_initial, s.dq_initial, 10.0, n_points=2).isi
    >>> bool(abs(run.isi - exact) < 1e-7 * exact)
    True
    """
    params = RobotParameters.paper() if params is None else params
    reference = HarmonicReference.paper() if reference is None else reference
    rhs, errors = ledger_rhs(controller, params, reference, feedforward, third, Is)
    y0 = _initial(q_initial, dq_initial)
    if t_eval is not None and refine is not None:
        raise ValueError("give either `t_eval` or `refine`, not both.")
    sol = solve_ivp(rhs, (0.0, float(t_final)), y0, method=method, rtol=rtol, atol=atol,
                    t_eval=t_eval, dense_output=refine is not None)
    if sol.status != 0:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    if refine is not None:
        if not isinstance(refine, int) or refine < 1:
            raise ValueError(f"`refine` must be a positive integer, got {refine!r}.")
        steps = sol.t
        inner = [steps[:-1] + (steps[1:] - steps[:-1]) * k / refine for k in range(1, refine)]
        t_out = np.sort(np.concatenate([steps] + inner))
        y_out = sol.sol(t_out).T
        y_out[-1] = sol.y[:, -1]
    else:
        t_out, y_out = sol.t, sol.y.T
    return _ledger_run(rhs, errors, t_out, y_out, f"solve_ivp {method}", sol.nfev)


def _ledger_run(rhs, errors, t, y, method, nfev) -> LedgerRun:
    integrands = np.array([rhs(tk, yk)[6:] for tk, yk in zip(np.asarray(t).tolist(), np.asarray(y).tolist())])
    e, de = errors(t, y[:, :3], y[:, 3:6])
    return LedgerRun(t=np.asarray(t), y=np.asarray(y), integrands=integrands, e=e, de=de,
                     method=method, nfev=int(nfev))


def fixed_step_simulate(controller, q_initial, dq_initial, t_final: float, dt: float, *, method: str = "RK4",
                        feedforward: str = "actual", third: str | None = None,
                        params: RobotParameters | None = None,
                        reference: HarmonicReference | None = None) -> LedgerRun:
    """Integrate the ledger-only closed loop with a fixed step (classical RK4 or forward Euler).

    **Ledger-only**, like :func:`ledger_simulate`: what a coarse fixed-grid simulation (as in a
    fixed-step Simulink model) would give. The running integrals are integrated by the same
    method; :attr:`LedgerRun.isi_trapezoid` is the trapezoid rule over the grid.

    Parameters
    ----------
    controller, q_initial, dq_initial, t_final
        As for :func:`ledger_simulate`.
    dt : float
        Step, s; ``t_final / dt`` must be an integer.
    method : {"RK4", "Euler"}
    feedforward, third, params, reference
        As for :func:`ledger_simulate`.

    Raises
    ------
    FloatingPointError
        When the fixed-step solution blows up (non-finite state).

    Examples
    --------
    >>> from omnitrack.book.paper import SETUPS
    >>> s = SETUPS["fig5-7"]
    >>> run = fixed_step_simulate(s.controller, s.q_initial, s.dq_initial, 1.0, 0.01)
    >>> run.t.size
    101
    """
    if method not in ("RK4", "Euler"):
        raise ValueError(f"`method` must be 'RK4' or 'Euler', got {method!r}.")
    n = grid_intervals(t_final, dt)
    params = RobotParameters.paper() if params is None else params
    reference = HarmonicReference.paper() if reference is None else reference
    rhs, errors = ledger_rhs(controller, params, reference, feedforward, third, None)
    t = np.linspace(0.0, float(t_final), n + 1)
    y = np.empty((n + 1, 10))
    y[0] = _initial(q_initial, dq_initial)
    h = float(t_final) / n
    half, sixth = 0.5 * h, h / 6.0
    yk = y[0].tolist()
    for k in range(n):
        tk = float(t[k])
        k1 = rhs(tk, yk)
        if method == "Euler":
            yk = [a + h * b for a, b in zip(yk, k1)]
        else:
            k2 = rhs(tk + half, [a + half * b for a, b in zip(yk, k1)])
            k3 = rhs(tk + half, [a + half * b for a, b in zip(yk, k2)])
            k4 = rhs(tk + h, [a + h * b for a, b in zip(yk, k3)])
            yk = [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                  for a, b1, b2, b3, b4 in zip(yk, k1, k2, k3, k4)]
        y[k + 1] = yk
        if not all(abs(v) < 1e12 for v in yk[:6]):  # also false for NaN
            raise FloatingPointError(f"the {method} solution with dt = {dt:g} blew up at t = {t[k + 1]:.6g} s.")
    return _ledger_run(rhs, errors, t, y, f"{method} dt={dt:g}", n * (1 if method == "Euler" else 4))


# =========================================================================== ledger variants
def table1_variant(*, feedforward: str = "actual", Is: float | None = None,
                   params: RobotParameters | None = None, rtol: float = 1e-10,
                   atol: float = 1e-10) -> pd.DataFrame:
    """Table 1 under a variant of the model, computed with the ledger-only :func:`ledger_simulate`.

    Parameters
    ----------
    feedforward : {"actual", "reference"}
        Angle inside A and B of the feedforward (3.2).
    Is : float, optional
        Rotational inertia.
    params : RobotParameters, optional
        Parameters (e.g. another damping h).
    rtol, atol : float

    Returns
    -------
    pandas.DataFrame
        Like :func:`omnitrack.book.tables.table1`.
    """
    values = {}
    for key, setup in TABLE1_SETUPS.items():
        s = paper.SETUPS[setup]
        values[key] = ledger_simulate(s.controller, s.q_initial, s.dq_initial, s.t_final, feedforward=feedforward,
                                      Is=Is, params=params, rtol=rtol, atol=atol, t_eval=[s.t_final]).isi
    return table1_frame(values)


def table2_variant(*, feedforward: str = "actual", third: str | None = None,
                   initial: str | None = None, t_final: float | None = None,
                   rtol: float = 1e-10, atol: float = 1e-10) -> pd.DataFrame:
    """Table 2 under a variant, computed with the ledger-only :func:`ledger_simulate`.

    ``third`` may be any of :data:`LEDGER_THIRD_READINGS`; the other readings default to
    :data:`TABLE2_READING` (RMSE as the integral over all three components).

    Returns
    -------
    pandas.DataFrame
        Like :func:`omnitrack.book.tables.table2`.
    """
    reading = table2_reading(initial, t_final, third)
    q_initial, dq_initial = table2_initial_state(reading["initial"])
    T = float(reading["t_final"])
    values = {}
    controllers = {"bounded": paper.table2_controllers("sin")["bounded"],
                   "cylindrical": paper.table2_controllers("sin")["cylindrical"]}
    for key, controller in controllers.items():
        run = ledger_simulate(controller, q_initial, dq_initial, T, feedforward=feedforward,
                              third=reading["third"] if key == "cylindrical" else None,
                              rtol=rtol, atol=atol, t_eval=[T])
        values[key] = {"isi": run.isi, "rmse_e": run.rmse_e, "rmse_de": run.rmse_de}
    return table2_frame(values)


def third_readings_table(feedforward: str = "actual", rtol: float = 1e-10, atol: float = 1e-10) -> pd.DataFrame:
    r"""The cylindrical entries of Table 2 under each reading of the third component of (4.10).

    Every reading of :data:`LEDGER_THIRD_READINGS`, with the other readings of
    :data:`TABLE2_READING`, computed with the ledger-only :func:`ledger_simulate` (which agrees
    with the package for the package's three readings).

    Parameters
    ----------
    feedforward : {"actual", "reference"}
        Angle inside the feedforward, see :func:`ledger_simulate`.
    rtol, atol : float

    Returns
    -------
    pandas.DataFrame
        One row per reading: ``third``, ``isi``, ``rmse_e``, ``rmse_de``, their relative
        deviations from the paper (``dev_`` + name), ``worst`` (largest absolute deviation of
        the three) and the final angle error in turns, ``e3_final_turns`` (:math:`e_3(T)/2\pi`).
    """
    q_initial, dq_initial = table2_initial_state(TABLE2_READING["initial"])
    T = float(TABLE2_READING["t_final"])
    controller = paper.table2_controllers("sin")["cylindrical"]
    published = paper.TABLE2_PUBLISHED["cylindrical"]
    rows = []
    for third in LEDGER_THIRD_READINGS:
        run = ledger_simulate(controller, q_initial, dq_initial, T, third=third, feedforward=feedforward,
                              rtol=rtol, atol=atol, t_eval=[0.0, T])
        values = {"isi": run.isi, "rmse_e": run.rmse_e, "rmse_de": run.rmse_de}
        devs = {f"dev_{k}": (v - published[k]) / published[k] for k, v in values.items()}
        rows.append({"third": third, **values, **devs, "worst": max(abs(d) for d in devs.values()),
                     "e3_final_turns": float(run.e[-1, 2] / (2 * math.pi))})
    return pd.DataFrame(rows)


def generalized_force_isi(dt: float = 0.001) -> pd.DataFrame:
    r"""Table 1 with the ISI of the generalized force :math:`\|U^{(0)} + U^{(2)}\|^2` instead of :math:`\|P^{-1}(\ldots)\|^2`.

    Trapezoid rule on a converged solution sampled every ``dt`` (the generalized force is
    ``controls.force`` of :class:`omnitrack.simulation.SimulationResult`).

    Returns
    -------
    pandas.DataFrame
        Like :func:`omnitrack.book.tables.table1`, ``ours`` being the generalized-force integral.
    """
    values = {}
    for key, setup in TABLE1_SETUPS.items():
        s = paper.SETUPS[setup]
        result = s.simulate(n_points=grid_intervals(s.t_final, dt) + 1)
        values[key] = float(np.trapezoid(np.sum(result.controls.force ** 2, axis=1), result.t))
    return table1_frame(values, quantity="ISI of U0 + U2")


def damping_candidates(exponents: Sequence[int] = (-3, -2, -1)) -> pd.DataFrame:
    r"""Table 1 under each candidate exponent of :math:`c_v = 6\cdot 10^k` N·m·s.

    :math:`h = 3 c_v / (2 r^2)`; only :math:`k = -2` gives the :math:`h = 9` N·s/m stated in
    section 4.

    Returns
    -------
    pandas.DataFrame
        Columns ``exponent, cv, h, bounded, pdplus`` (ISI) and their relative deviations from
        Table 1 (``dev_bounded``, ``dev_pdplus``).
    """
    rows = []
    base = RobotParameters.paper()
    for k in exponents:
        cv = 6.0 * 10.0 ** k
        params = dataclasses.replace(base, cv=cv)
        values = {}
        for key, setup in TABLE1_SETUPS.items():
            s = paper.SETUPS[setup]
            values[key] = simulate(s.controller, s.q_initial, s.dq_initial, s.t_final, params=params, n_points=2).isi
        rows.append((k, cv, params.h, values["bounded"], values["pdplus"],
                     values["bounded"] / paper.TABLE1_PUBLISHED["bounded"] - 1.0,
                     values["pdplus"] / paper.TABLE1_PUBLISHED["pdplus"] - 1.0))
    return pd.DataFrame(rows, columns=["exponent", "cv", "h", "bounded", "pdplus", "dev_bounded", "dev_pdplus"])


def inertia_candidates(rtol: float = 1e-10, atol: float = 1e-10) -> pd.DataFrame:
    r"""Table 1 under candidate readings of the garbled formula for :math:`I_s`.

    ``derived`` is the model chapter's
    :math:`I_s = m_0(d^2+\rho_0^2) + 3m_1(\rho_1^2+a^2) + 3m_1\rho_3^2a^2/r^2`; ``no wheel spin``
    drops the last term; ``no d^2`` drops :math:`m_0 d^2`. Computed with the ledger-only model.

    Returns
    -------
    pandas.DataFrame
        Columns ``reading, Is, bounded, pdplus, dev_bounded, dev_pdplus``.
    """
    p = RobotParameters.paper()
    spin = 3.0 * p.m1 * p.rho3**2 * p.a**2 / p.r**2
    readings = {"derived": p.Is, "no wheel spin": p.Is - spin, "no d^2": p.Is - p.m0 * p.d**2}
    rows = []
    for name, Is in readings.items():
        t1 = table1_variant(Is=Is, rtol=rtol, atol=atol)
        rows.append((name, Is, *t1["ours"].tolist(), *t1["relative_deviation"].tolist()))
    return pd.DataFrame(rows, columns=["reading", "Is", "bounded", "pdplus", "dev_bounded", "dev_pdplus"])


# =========================================================================== indices and conventions
def _table2_grid_runs(reading: dict | None, dt: float):
    """Both Table 2 runs under ``reading`` (the book's by default) on a uniform grid of step ``dt``."""
    reading = dict(TABLE2_READING if reading is None else reading)
    q_initial, dq_initial = table2_initial_state(reading["initial"])
    T = float(reading["t_final"])
    runs = {key: simulate(controller, q_initial, dq_initial, T, n_points=grid_intervals(T, dt) + 1)
            for key, controller in paper.table2_controllers(reading["third"]).items()}
    return T, runs


def table2_rmse_components(reading: dict | None = None, dt: float = 0.002) -> pd.DataFrame:
    r"""RMSE of each error component of Table 2's runs under a reading (default :data:`TABLE2_READING`).

    The squares add up: :math:`\mathrm{RMSE}(e)^2 = \sum_j \mathrm{RMSE}(e_j)^2`.

    Returns
    -------
    pandas.DataFrame
        One row per controller: ``rmse_e1, rmse_e2, rmse_e3, rmse_de1, rmse_de2, rmse_de3``,
        the final angle error ``e3_final`` and its multiple of :math:`2\pi`, ``e3_final_turns``.
    """
    T, runs = _table2_grid_runs(reading, dt)
    rows = []
    for key, r in runs.items():
        comp = [math.sqrt(np.trapezoid(x ** 2, r.t) / T) for x in (*r.e.T, *r.de.T)]
        rows.append((key, *comp, float(r.e_final[2]), float(r.e_final[2] / (2 * math.pi))))
    return pd.DataFrame(rows, columns=["controller", "rmse_e1", "rmse_e2", "rmse_e3", "rmse_de1",
                                       "rmse_de2", "rmse_de3", "e3_final", "e3_final_turns"])


def rmse_normalizations(reading: dict | None = None, dt: float = 0.002) -> pd.DataFrame:
    r"""Candidate normalizations of the RMSE of Table 2, for both controllers.

    ``root of mean`` :math:`\sqrt{\frac1T\int\|x\|^2}` (the paper's formula, the book's reading);
    ``no 1/T`` :math:`\sqrt{\int\|x\|^2}`; ``1/T outside`` :math:`\frac1T\sqrt{\int\|x\|^2}`;
    ``mean norm`` :math:`\frac1T\int\|x\|`; ``sum of component RMSEs``
    :math:`\sum_j \sqrt{\frac1T\int x_j^2}`.

    Returns
    -------
    pandas.DataFrame
        Columns ``normalization, controller, quantity, paper, ours, relative_deviation``.
    """
    T, runs = _table2_grid_runs(reading, dt)
    rows = []
    for key, r in runs.items():
        for quantity, x in (("rmse_e", r.e), ("rmse_de", r.de)):
            sq = np.trapezoid(np.sum(x ** 2, axis=1), r.t)
            values = {"root of mean": math.sqrt(sq / T), "no 1/T": math.sqrt(sq),
                      "1/T outside": math.sqrt(sq) / T,
                      "mean norm": float(np.trapezoid(np.linalg.norm(x, axis=1), r.t) / T),
                      "sum of component RMSEs": sum(math.sqrt(np.trapezoid(c ** 2, r.t) / T) for c in x.T)}
            published = paper.TABLE2_PUBLISHED[key][quantity]
            for name, v in values.items():
                rows.append((name, key, QUANTITY_LABELS[quantity], published, v, (v - published) / published))
    return pd.DataFrame(rows, columns=["normalization", "controller", "quantity", "paper", "ours",
                                       "relative_deviation"])


def pdplus_initial_candidates() -> pd.DataFrame:
    """Table 1's PD+ (4.8) entry from each initial state printed in section 4, (4.4) and (4.6).

    Returns
    -------
    pandas.DataFrame
        Columns ``initial_state, q_initial, dq_initial, paper, ours, relative_deviation``.
    """
    pd_setup = paper.SETUPS["fig11-12"]
    rows = []
    for name, key in (("(4.6)", "fig5-7"), ("(4.4)", "fig2-4")):
        q_initial, dq_initial = paper.SETUPS[key].q_initial, paper.SETUPS[key].dq_initial
        isi = simulate(pd_setup.controller, q_initial, dq_initial, pd_setup.t_final, n_points=2).isi
        published = paper.TABLE1_PUBLISHED["pdplus"]
        rows.append((name, str(tuple(q_initial)), str(tuple(dq_initial)), published, isi, (isi - published) / published))
    return pd.DataFrame(rows, columns=["initial_state", "q_initial", "dq_initial", "paper", "ours", "relative_deviation"])


def sign_convention_check(samples: int = 1000, seed: int = 0) -> pd.DataFrame:
    r"""The sign and numbering conventions of the wheels do not change the ISI.

    Three changes of convention are applied to :math:`P` of (2.6): the sign of its third row,
    :math:`P' = \operatorname{diag}(1, 1, -1)\,P`; the positive direction of wheel 2,
    :math:`P' = P \operatorname{diag}(1, -1, 1)`; the order of the wheels, a permutation of the
    columns. Each controller computes its inputs as :math:`U' = P'^{-1} v` from the same
    generalized force :math:`v = U^{(0)} + U^{(1)} + U^{(2)}`, so the force on the robot,
    :math:`P'U' = v`, is the same under every convention by construction (there is nothing to
    measure). What is measured is the input norm :math:`\|U'\|`, and with it the ISI: each
    :math:`U'` is found by a linear solve with :math:`P'`, independently of :math:`U`, at random
    angles and forces.

    Returns
    -------
    pandas.DataFrame
        One row per change: ``change`` and ``input_norm_change``, the largest relative change of
        :math:`\|U\|` over the samples.
    """
    from ..model import input_matrix

    rng = np.random.default_rng(seed)
    p = RobotParameters.paper()
    q3 = rng.uniform(-10, 10, samples)
    v = rng.normal(0, 100, (samples, 3))
    P = input_matrix(q3, p)
    U = np.linalg.solve(P, v[..., None])[..., 0]
    changes = {"sign of the third row of P": P * np.array([1.0, 1.0, -1.0])[:, None],
               "positive direction of wheel 2": P * np.array([1.0, -1.0, 1.0]),
               "order of the wheels (2, 3, 1)": P[..., [1, 2, 0]]}
    rows = []
    for name, Pc in changes.items():
        Uc = np.linalg.solve(Pc, v[..., None])[..., 0]
        rows.append((name, float(np.max(np.abs(np.linalg.norm(Uc, axis=1) / np.linalg.norm(U, axis=1) - 1)))))
    return pd.DataFrame(rows, columns=["change", "input_norm_change"])

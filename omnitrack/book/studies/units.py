r"""The paper's runs in the units of a real platform, and a reference at realistic speed.

The inputs of (2.6) are :math:`U_j = (c_u/r)\,u_j`. With the motor law (2.5),
:math:`M_j = c_u u_j - c_v \dot\varphi_j`, the three quantities a motor sees follow from a run:

.. math::

    \dot\varphi = J(q_3)\,\dot q \;\; \text{(wheel rates)}, \qquad
    c_u u_j = r U_j \;\; \text{(the torque the voltage produces)}, \qquad
    M_j = r U_j - c_v \dot\varphi_j \;\; \text{(the net wheel torque)},

and the voltage is :math:`u_j = r U_j / c_u`. The back-EMF part :math:`c_v\dot\varphi_j` is in the
damping :math:`h = 3 c_v / (2 r^2)` of (2.6), so :math:`U` already contains what the voltage must
spend against it. The paper gives :math:`c_v` but not :math:`c_u`; a :class:`Motor` states both,
through the two numbers of a DC gear motor's data sheet (stall torque and no-load speed at a rated
voltage), and its voltage limit :math:`|u_j| \le \bar u` is the bound
:math:`|U_j| \le c_u \bar u / r` that ``simulate(..., input_limit=...)`` applies.

The module tabulates the wheel rates, torques, voltages and generalized forces of runs
(:func:`run_summary`, :func:`units_table`), builds a reference at about 1 m/s
(:func:`realistic_reference`) with starts of the robot at rest about a metre off
(:func:`rest_starts`), and re-runs the paper's comparisons there (:func:`compare_controllers`,
:func:`isi_orderings`, :func:`damping_runs`). It imports pandas and is imported explicitly
(``from omnitrack.book.studies import units``).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from ..._validation import finite_float, nonnegative_float, positive_float
from ...controllers import BoundedController
from ...model import input_matrix, wheel_rate_matrix
from ...parameters import RobotParameters
from ...reference import HarmonicReference
from ...simulation import simulate
from .mismatch import robot_parameters
from .sweeps import outcomes_differ

__all__ = ["Motor", "ASSUMED_MOTOR", "rpm", "wheel_quantities", "run_summary", "motor_summary",
           "units_table", "realistic_reference", "rest_starts", "compare_controllers", "isi_orderings",
           "damping_runs", "irregular_runs", "DEFAULT_DIRECTIONS"]

#: Directions of the initial position error in :func:`rest_starts`: +x, +y, -x, -y (rad).
DEFAULT_DIRECTIONS = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)


def rpm(rate):
    """Revolutions per minute of an angular rate in rad/s.

    Examples
    --------
    >>> rpm(2 * math.pi), round(rpm(50.0), 1)
    (60.0, 477.5)
    """
    out = np.asarray(rate, dtype=float) * (60.0 / (2.0 * math.pi))
    return float(out) if out.ndim == 0 else out


@dataclasses.dataclass(frozen=True)
class Motor:
    r"""A DC gear motor as the motor law (2.5) sees it, given at the wheel (after the gearbox).

    Under (2.5) the torque at a constant voltage :math:`\bar u` falls linearly with the rate, from
    the stall torque :math:`M_s = c_u \bar u` at rest to zero at the no-load speed
    :math:`\omega_0 = c_u \bar u / c_v`. So the two data-sheet numbers fix both constants:
    :math:`c_u = M_s / \bar u` and :math:`c_v = M_s / \omega_0`.

    Parameters
    ----------
    stall_torque : float
        Stall torque at the rated voltage, at the wheel shaft, N·m.
    no_load_speed : float
        No-load speed at the rated voltage, at the wheel shaft, rad/s.
    voltage : float
        Rated voltage, V (taken as the largest voltage the driver applies).

    Examples
    --------
    >>> motor = Motor(stall_torque=3.0, no_load_speed=50.0, voltage=12.0)
    >>> motor.cu, round(motor.cv, 12), round(motor.h(0.1), 9), round(motor.input_limit(0.1), 9)
    (0.25, 0.06, 9.0, 30.0)
    >>> Motor(3.0, -50.0, 12.0)
    Traceback (most recent call last):
    ...
    ValueError: `no_load_speed` must be positive, got -50.0.
    """

    stall_torque: float
    no_load_speed: float
    voltage: float

    def __post_init__(self) -> None:
        for name in ("stall_torque", "no_load_speed", "voltage"):
            object.__setattr__(self, name, positive_float(getattr(self, name), name))

    @property
    def cu(self) -> float:
        """Torque per volt of (2.5), :math:`c_u = M_s / \\bar u`, N·m/V."""
        return self.stall_torque / self.voltage

    @property
    def cv(self) -> float:
        """Back-EMF coefficient of (2.5), :math:`c_v = M_s / \\omega_0`, N·m·s."""
        return self.stall_torque / self.no_load_speed

    @property
    def no_load_rpm(self) -> float:
        """The no-load speed in revolutions per minute."""
        return rpm(self.no_load_speed)

    @property
    def peak_power(self) -> float:
        """Largest mechanical power at the rated voltage, :math:`M_s \\omega_0 / 4` (at half speed), W."""
        return self.stall_torque * self.no_load_speed / 4.0

    def h(self, r: float) -> float:
        """The damping :math:`h = 3 c_v / (2 r^2)` of (2.6) for wheels of radius ``r`` (m), N·s/m."""
        r = positive_float(r, "r")
        return 3.0 * self.cv / (2.0 * r * r)

    def input_limit(self, r: float) -> float:
        """The bound on :math:`|U_j|` that the voltage limit sets, :math:`c_u \\bar u / r = M_s / r`, N."""
        return self.stall_torque / positive_float(r, "r")

    def parameters(self, base: RobotParameters | None = None) -> RobotParameters:
        """``base`` (the paper's (4.1) by default) with this motor's ``cu`` and ``cv``."""
        return robot_parameters(base, "base").replace(cu=self.cu, cv=self.cv)


#: The motor the book assumes: 12 V, 3 N·m stall torque and 50 rad/s (477 rpm) no-load speed at the
#: wheel. Its c_v = 0.06 N·m·s is the paper's, so the robot (4.1) with h = 9 N·s/m stays as it is.
ASSUMED_MOTOR = Motor(stall_torque=3.0, no_load_speed=50.0, voltage=12.0)


def _motor(value) -> Motor:
    if not isinstance(value, Motor):
        raise TypeError(f"`motor` must be a Motor, got {value!r}.")
    return value


def wheel_quantities(q, dq, U, params: RobotParameters | None = None,
                     motor: Motor = ASSUMED_MOTOR) -> dict:
    r"""Wheel rates, torques, voltages and generalized forces along a run.

    Parameters
    ----------
    q, dq : array_like, shape (n, 3)
        Configuration and its rate (m, m, rad and their rates).
    U : array_like, shape (n, 3)
        Wheel inputs :math:`U_j` of (2.6) (the applied ones under a bound), N.
    params : RobotParameters, optional
        The plant (its ``r``, ``a`` and ``cv``); the paper's (4.1) by default.
    motor : Motor
        Sets the torque constant :math:`c_u` of the voltages.

    Returns
    -------
    dict of ndarrays, each of shape (n, 3)
        ``wheel_rate`` :math:`\dot\varphi = J\dot q` (rad/s), ``drive_torque`` :math:`r U_j = c_u u_j`
        (N·m), ``net_torque`` :math:`M_j = r U_j - c_v\dot\varphi_j` (N·m, with the plant's
        :math:`c_v`), ``voltage`` :math:`u_j = r U_j / c_u` (V), ``force`` :math:`P U` (N, N, N·m).

    Examples
    --------
    >>> out = wheel_quantities([[0, 0, 0]], [[1.0, 0, 0]], [[0, 0, 0]])   # 1 m/s along x, q3 = 0
    >>> out["wheel_rate"].round(4).tolist()
    [[0.0, 8.6603, -8.6603]]
    """
    params = robot_parameters(params, "params")
    motor = _motor(motor)
    arrays = {}
    for name, value in (("q", q), ("dq", dq), ("U", U)):
        value = np.asarray(value, dtype=float)
        if value.ndim != 2 or value.shape[1] != 3:
            raise ValueError(f"`{name}` must have shape (n, 3), got {value.shape}.")
        arrays[name] = value
    if not arrays["q"].shape == arrays["dq"].shape == arrays["U"].shape:
        raise ValueError(f"`q`, `dq` and `U` must have one shape, got {arrays['q'].shape}, "
                         f"{arrays['dq'].shape} and {arrays['U'].shape}.")
    q3 = arrays["q"][:, 2]
    rate = np.einsum("nij,nj->ni", wheel_rate_matrix(q3, params), arrays["dq"])
    drive = params.r * arrays["U"]
    return {"wheel_rate": rate, "drive_torque": drive, "net_torque": drive - params.cv * rate,
            "voltage": drive / motor.cu,
            "force": np.einsum("nij,nj->ni", input_matrix(q3, params), arrays["U"])}


def _peak_and_median(values) -> tuple:
    per_time = np.abs(values).max(axis=1)
    return float(per_time.max()), float(np.median(per_time))


def run_summary(result, motor: Motor = ASSUMED_MOTOR) -> dict:
    r"""Peak and median values of a run in a motor's units.

    For each quantity of :func:`wheel_quantities` the largest magnitude over the three wheels is
    taken at every output time; the summary holds its peak over the run and its median over the
    output times (what the run needs most of the time). The inputs are the applied ones.

    Parameters
    ----------
    result : SimulationResult
    motor : Motor

    Returns
    -------
    dict
        ``speed`` (peak :math:`\|(\dot q_1, \dot q_2)\|`, m/s), ``spin`` (peak :math:`|\dot q_3|`,
        rad/s), and ``<name>_peak``, ``<name>_median`` for ``wheel_rate`` (rad/s), ``wheel_rpm``,
        ``U`` (N), ``drive_torque``, ``net_torque`` (N·m), ``voltage`` (V); ``force_peak``
        (:math:`\|(F_1, F_2)\|`, N) and ``moment_peak`` (:math:`|F_3|`, N·m).
    """
    if not all(hasattr(result, k) for k in ("q", "dq", "U_applied", "params")):
        raise TypeError(f"`result` must be a SimulationResult, got {type(result).__name__}.")
    motor = _motor(motor)
    U = result.U_applied
    wq = wheel_quantities(result.q, result.dq, U, result.params, motor)
    out = {"speed": float(np.linalg.norm(result.dq[:, :2], axis=1).max()),
           "spin": float(np.abs(result.dq[:, 2]).max())}
    for name, values in (("wheel_rate", wq["wheel_rate"]), ("U", U), ("drive_torque", wq["drive_torque"]),
                         ("net_torque", wq["net_torque"]), ("voltage", wq["voltage"])):
        out[f"{name}_peak"], out[f"{name}_median"] = _peak_and_median(values)
    out["wheel_rpm_peak"], out["wheel_rpm_median"] = rpm(out["wheel_rate_peak"]), rpm(out["wheel_rate_median"])
    out["force_peak"] = float(np.linalg.norm(wq["force"][:, :2], axis=1).max())
    out["moment_peak"] = float(np.abs(wq["force"][:, 2]).max())
    return out


def motor_summary(motor: Motor = ASSUMED_MOTOR, r: float = 0.1) -> dict:
    """What the motor can give, under the keys of :func:`run_summary` (its peaks), for wheels of radius ``r``.

    The wheel rate is the no-load speed; the input, drive torque and voltage are the stall values
    at the rated voltage; the net torque at stall is the stall torque.

    Examples
    --------
    >>> row = motor_summary()
    >>> row["U_peak"], row["voltage_peak"], round(row["wheel_rpm_peak"], 1)
    (30.0, 12.0, 477.5)
    """
    motor = _motor(motor)
    return {"wheel_rate_peak": motor.no_load_speed, "wheel_rpm_peak": motor.no_load_rpm,
            "U_peak": motor.input_limit(r), "drive_torque_peak": motor.stall_torque,
            "net_torque_peak": motor.stall_torque, "voltage_peak": motor.voltage}


def units_table(runs: Mapping[str, object], motor: Motor = ASSUMED_MOTOR, *, r: float | None = None) -> pd.DataFrame:
    """One row of :func:`run_summary` per run, and a last row, ``"motor"``, of :func:`motor_summary`.

    Parameters
    ----------
    runs : mapping of str to SimulationResult
        Label -> run.
    motor : Motor
    r : float, optional
        Wheel radius of the motor row; the first run's by default.

    Returns
    -------
    pandas.DataFrame
        Column ``run`` and the keys of :func:`run_summary` (the motor row has NaN where a motor has
        no such number).
    """
    if not isinstance(runs, Mapping) or not runs:
        raise TypeError("`runs` must be a non-empty mapping of labels to SimulationResult.")
    motor = _motor(motor)
    rows = [{"run": str(label), **run_summary(result, motor)} for label, result in runs.items()]
    r = next(iter(runs.values())).params.r if r is None else positive_float(r, "r")
    rows.append({"run": "motor", **motor_summary(motor, r)})
    return pd.DataFrame(rows)


def realistic_reference(semi_axes=(0.8, 1.2), angular_rate: float = 1.0, frequency: float = 1.0,
                        center=(0.0, 0.0), angle0: float = math.pi / 4) -> HarmonicReference:
    """The paper's ellipse (4.2) scaled down to a speed a real platform drives.

    The paper's ellipse has semi-axes 20 m and 30 m at 1 rad/s (up to 30 m/s) and turns at 10 rad/s;
    the default here has the same shape and frequency on semi-axes 0.8 m and 1.2 m (up to 1.2 m/s),
    and turns at 1 rad/s.

    Examples
    --------
    >>> b = realistic_reference().bounds()
    >>> b.eta1, b.eta2
    (1.2, 1.0)
    """
    return HarmonicReference.ellipse(center=center, semi_axes=semi_axes, angle0=finite_float(angle0, "angle0"),
                                     angular_rate=finite_float(angular_rate, "angular_rate"),
                                     frequency=frequency)


def rest_starts(reference, position_error: float = 1.0, angle_error: float = 1.0,
                directions: Sequence[float] = DEFAULT_DIRECTIONS) -> tuple:
    """Starts of the robot at rest, ``position_error`` m off the reference at ``t = 0`` in each direction.

    Start k is displaced by ``position_error`` along the angle ``directions[k]`` and by
    ``(-1)**k * angle_error`` in the platform angle; its velocity is zero, so the velocity error is
    the reference's own velocity at ``t = 0``.

    Returns
    -------
    q_initial, dq_initial : ndarray, shape (len(directions), 3)

    Examples
    --------
    >>> q, dq = rest_starts(realistic_reference(), directions=[0.0])
    >>> q.round(4).tolist(), dq.tolist()
    ([[1.8, 0.0, 1.7854]], [[0.0, 0.0, 0.0]])
    """
    position_error = nonnegative_float(position_error, "position_error")
    angle_error = nonnegative_float(angle_error, "angle_error")
    directions = [finite_float(d, "directions") for d in directions]
    if not directions:
        raise ValueError("`directions` must hold at least one angle.")
    q0 = reference.evaluate(0.0)[0]
    q = np.array([q0 + [position_error * math.cos(d), position_error * math.sin(d), (-1) ** k * angle_error]
                  for k, d in enumerate(directions)])
    return q, np.zeros_like(q)


def compare_controllers(controllers: Mapping[str, object], q_initial, dq_initial, t_final: float, *,
                        reference=None, params: RobotParameters | None = None,
                        input_limit: float | None = None, settle_tol: float = 0.01) -> pd.DataFrame:
    """Each controller from each start, in one batch call per controller.

    Parameters
    ----------
    controllers : mapping of str to controller
        Label -> built-in controller.
    q_initial, dq_initial : array_like, shape (N, 3)
    t_final : float
        Horizon, s.
    reference, params, input_limit, settle_tol
        As in :func:`omnitrack.simulation.simulate`.

    Returns
    -------
    pandas.DataFrame
        One row per controller and start: ``controller``, ``start`` (0-based), ``isi``,
        ``isi_feedforward``, ``rmse_e``, ``rmse_de``, ``t_settle`` (s, ``inf`` if not settled) and
        ``e_final`` (:math:`\\|e(T)\\|`).
    """
    if not isinstance(controllers, Mapping) or not controllers:
        raise TypeError("`controllers` must be a non-empty mapping of labels to controllers.")
    q_initial = np.atleast_2d(np.asarray(q_initial, dtype=float))
    rows = []
    for label, controller in controllers.items():
        batch = simulate(controller, q_initial, dq_initial, t_final, reference=reference, params=params,
                         input_limit=input_limit, settle_tol=settle_tol)
        for k in range(len(batch.isi)):
            rows.append({"controller": str(label), "start": k, "isi": float(batch.isi[k]),
                         "isi_feedforward": float(batch.isi_feedforward[k]),
                         "rmse_e": float(batch.rmse_e[k]), "rmse_de": float(batch.rmse_de[k]),
                         "t_settle": float(batch.t_settle[k]),
                         "e_final": float(np.linalg.norm(batch.e_final[k]))})
    return pd.DataFrame(rows)


def isi_orderings(frame: pd.DataFrame, value: str = "isi") -> pd.Series:
    """For each start of :func:`compare_controllers`, the controllers from the lowest ``value`` up.

    Returns
    -------
    pandas.Series of str, indexed by start
        The labels joined by ``" < "``.

    Examples
    --------
    >>> f = pd.DataFrame({"controller": ["a", "b", "a", "b"], "start": [0, 0, 1, 1],
    ...                   "isi": [2.0, 1.0, 1.0, 3.0]})
    >>> isi_orderings(f).tolist()
    ['b < a', 'a < b']
    """
    missing = {"controller", "start", value} - set(frame.columns)
    if missing:
        raise ValueError(f"`frame` lacks the columns {sorted(missing)}.")
    return frame.sort_values(["start", value]).groupby("start")["controller"].agg(" < ".join)


def damping_runs(h_values: Sequence[float], q_initial, dq_initial, t_final: float, *, reference=None,
                 gamma=(32.0, 32.0, 1.5), params: RobotParameters | None = None,
                 input_limit: float | None = None, settle_tol: float = 0.01) -> pd.DataFrame:
    """The bounded controller (3.16)-(3.17) from every start at every damping, in one batch call.

    Parameters
    ----------
    h_values : sequence of float
        Dampings h, N·s/m (the plant and the controller's feedforward both use it).
    q_initial, dq_initial : array_like, shape (N, 3)
    t_final : float
    reference, input_limit, settle_tol
        As in :func:`omnitrack.simulation.simulate`.
    gamma : sequence of 3 floats
        Gains of the controller; the paper's (4.5) by default.
    params : RobotParameters, optional
        The plant before its damping is set; the paper's (4.1) by default.

    Returns
    -------
    pandas.DataFrame
        One row per damping and start: ``h``, ``start``, ``t_settle`` (s, ``inf`` if not settled),
        and ``e_final`` (:math:`\\|e(T)\\|`).
    """
    params = robot_parameters(params, "params")
    h_values = [nonnegative_float(h, "h_values") for h in h_values]
    if not h_values:
        raise ValueError("`h_values` must hold at least one damping.")
    q_initial = np.atleast_2d(np.asarray(q_initial, dtype=float))
    dq_initial = np.broadcast_to(np.asarray(dq_initial, dtype=float), q_initial.shape)
    n = len(q_initial)
    plant = [params.replace(h=h) for h in h_values for _ in range(n)]
    batch = simulate(BoundedController(gamma), np.tile(q_initial, (len(h_values), 1)),
                     np.tile(dq_initial, (len(h_values), 1)), t_final, reference=reference, params=plant,
                     input_limit=input_limit, settle_tol=settle_tol)
    return pd.DataFrame({"h": np.repeat(h_values, n), "start": np.tile(np.arange(n), len(h_values)),
                         "t_settle": batch.t_settle, "e_final": np.linalg.norm(batch.e_final, axis=1)})


def irregular_runs(runs: pd.DataFrame, shifted: pd.DataFrame, *, t_tol: float = 1.0,
                   e_rtol: float = 0.1) -> pd.Series:
    """Which runs of :func:`damping_runs` are irregular: their outcome moves with a tiny change of the start.

    ``shifted`` holds the same runs (all of them or those of some dampings) from starts moved by a
    tiny distance (e.g. 10⁻⁹ m). A run is irregular when the two copies disagree on settling, or
    both settle but more than ``t_tol`` s apart, or neither settles and their final error norms
    differ by more than ``e_rtol`` of the larger. Whether such a run settles within the horizon is
    decided by rounding, not by the closed loop.

    Returns
    -------
    pandas.Series of bool
        Aligned with ``runs``; ``False`` for the runs ``shifted`` does not hold.

    Examples
    --------
    >>> a = pd.DataFrame({"h": [1.0, 1.0], "start": [0, 1], "t_settle": [10.0, np.inf], "e_final": [0.0, 5.0]})
    >>> b = a.assign(t_settle=[10.5, np.inf], e_final=[0.0, 2.0]).iloc[1:]
    >>> irregular_runs(a, b).tolist()
    [False, True]
    """
    t_tol = nonnegative_float(t_tol, "t_tol")
    e_rtol = nonnegative_float(e_rtol, "e_rtol")
    missing = {"h", "start", "t_settle", "e_final"} - set(runs.columns) | ({"h", "start", "t_settle", "e_final"} - set(shifted.columns))
    if missing:
        raise ValueError(f"`runs` and `shifted` need the columns of damping_runs; missing {sorted(missing)}.")
    other = runs[["h", "start"]].merge(shifted[["h", "start", "t_settle", "e_final"]], on=["h", "start"],
                                       how="left", validate="one_to_one")
    checked = other.t_settle.notna().to_numpy()
    t_a, t_b = runs.t_settle.to_numpy(dtype=float), other.t_settle.to_numpy(dtype=float)
    e_a, e_b = runs.e_final.to_numpy(dtype=float), other.e_final.to_numpy(dtype=float)
    irregular = checked & outcomes_differ(np.isfinite(t_a), np.isfinite(t_b), t_a, t_b, e_a, e_b,
                                          t_tol=t_tol, e_rtol=e_rtol)
    return pd.Series(irregular, index=runs.index, name="irregular")

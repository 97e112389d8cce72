r"""The baselines of the control literature, written as a user writes a law: compiled with numba from
:mod:`omnitrack.lawkit`.

Each factory returns a :class:`~omnitrack.controllers.ControlLaw` for
:func:`~omnitrack.simulation.simulate`: one compiled function ``law(t, q, dq, ref, gains) -> U`` with its
gains and the robot it believes (``params``) as its ``gains`` vector, so that it is compiled once for
every gain and robot. With :math:`e = q - q^{(0)}` and the model (2.6),
:math:`A(q_3)\ddot q + B(q_3, \dot q_3)\dot q = v`, :math:`v = P(q_3) U`, each law commands a
generalized force :math:`v` and returns :math:`U = P^{-1}(q_3)\,v`:

* computed torque (:func:`computed_torque`),
  :math:`v = A(q_3)(\ddot q^{(0)} - K_d\dot e - K_p e) + B(q_3, \dot q_3)\dot q`; on the model,
  :math:`\ddot e + K_d \dot e + K_p e = 0`, axis by axis;
* the PD+ law of Paden and Panja (:func:`pd_plus`),
  :math:`v = A(q_3)\ddot q^{(0)} + B(q_3, \dot q_3)\dot q^{(0)} - K_d\dot e - K_p e`; on the model,
  :math:`A\ddot e + (B(q_3, \dot q_3) + K_d)\dot e + K_p e = 0` (the paper's PD+ (4.7) has no
  velocity term);
* the passivity-based law of Slotine and Li (:func:`slotine_li`), with the sliding variable
  :math:`s = \dot e + \Lambda e` and the reference velocity :math:`\dot q_r = \dot q^{(0)} - \Lambda e`,
  :math:`v = A(q_3)\ddot q_r + B(q_3, \dot q_3)\dot q_r - K s`; on the model,
  :math:`A\dot s + (B(q_3, \dot q_3) + K)s = 0`;
* a sliding-mode law with a boundary layer (:func:`sliding_mode`), the same with
  :math:`-K\,\mathrm{sat}(s/\phi)` in place of :math:`-Ks` (componentwise, :math:`\mathrm{sat}`
  clips to :math:`[-1, 1]`): inside the layer :math:`|s_j| < \phi` it is Slotine-Li with the gains
  :math:`K/\phi`.

Saturated computed torque is :func:`computed_torque` run with ``simulate(..., input_limit=...)``:
the integrator clips every wheel input to the bound. The gains are three per axis (x, y, heading).

**One gain per law** (:func:`family`). To compare the laws by one rule, each is reduced to one
number, a rate :math:`\omega` (rad/s), that places the error dynamics on the model at a double
pole :math:`-\omega` on every axis (ignoring the coupling and the damping in :math:`B`), with
:math:`M_j` the diagonal of :math:`A(q_3)` (it does not depend on :math:`q_3`):

* computed torque: :math:`K_p = \omega^2`, :math:`K_d = 2\omega` (critically damped);
* PD+: :math:`K_{p,j} = M_j\omega^2`, :math:`K_{d,j} = 2M_j\omega`;
* Slotine-Li: :math:`\Lambda = \omega`, :math:`K_j = M_j\omega` (so :math:`s` and then
  :math:`e` decay at :math:`\omega`);
* sliding mode: the same, with the layer :data:`LAYER` and the switching gains
  :math:`K_j = M_j\omega\,\phi`, so that inside the layer it is Slotine-Li at :math:`\omega`.
"""
from __future__ import annotations

import numba
import numpy as np

from ... import lawkit
from ..._validation import positive_float, vector3
from ...controllers import ControlLaw
from ...parameters import RobotParameters

__all__ = ["computed_torque", "pd_plus", "slotine_li", "sliding_mode", "LAWS", "LAYER", "family"]

#: The baselines of :func:`family`, by name, with how the book labels them.
LAWS = {"computed_torque": "computed torque", "pd_plus": "PD+ of Paden and Panja",
        "slotine_li": "Slotine-Li", "sliding_mode": "sliding mode with a boundary layer"}
#: The boundary layer of :func:`family`'s sliding-mode law, the width in s: m/s on x and y, rad/s on the heading.
LAYER = 1.0


def _gains(values, name: str) -> np.ndarray:
    return np.array(vector3(values, name, positive=True))


def _robot(params) -> np.ndarray:
    if params is None:
        params = RobotParameters.paper()
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {params!r}.")
    return params.kernel_vector()


# Each law is one compiled function with its gains and its model of the robot as the fifth
# argument (ControlLaw's gains): compiled once, into numba's cache, for every gain and robot.
@numba.njit(cache=True)
def _computed_torque(t, q, dq, ref, g):
    kp, kd, par = g[0:3], g[3:6], g[6:]
    q0, dq0, ddq0 = ref
    a = lawkit.mass_times(q[2], ddq0[0] - kd[0] * (dq[0] - dq0[0]) - kp[0] * (q[0] - q0[0]),
                          ddq0[1] - kd[1] * (dq[1] - dq0[1]) - kp[1] * (q[1] - q0[1]),
                          ddq0[2] - kd[2] * (dq[2] - dq0[2]) - kp[2] * (q[2] - q0[2]), par)
    b = lawkit.gyro_damping_times(q[2], dq[2], dq[0], dq[1], dq[2], par)
    return lawkit.wheel_inputs(q[2], a[0] + b[0], a[1] + b[1], a[2] + b[2], par)


@numba.njit(cache=True)
def _pd_plus(t, q, dq, ref, g):
    kp, kd, par = g[0:3], g[3:6], g[6:]
    q0, dq0, ddq0 = ref
    a = lawkit.mass_times(q[2], ddq0[0], ddq0[1], ddq0[2], par)
    b = lawkit.gyro_damping_times(q[2], dq[2], dq0[0], dq0[1], dq0[2], par)
    return lawkit.wheel_inputs(q[2], a[0] + b[0] - kd[0] * (dq[0] - dq0[0]) - kp[0] * (q[0] - q0[0]),
                               a[1] + b[1] - kd[1] * (dq[1] - dq0[1]) - kp[1] * (q[1] - q0[1]),
                               a[2] + b[2] - kd[2] * (dq[2] - dq0[2]) - kp[2] * (q[2] - q0[2]), par)


@numba.njit(cache=True)
def _passivity(t, q, dq, ref, g):
    lam, k, layer, par = g[0:3], g[3:6], g[6], g[7:]  # layer 0: the linear term -K s (Slotine-Li)
    q0, dq0, ddq0 = ref
    e0, e1, e2 = q[0] - q0[0], q[1] - q0[1], q[2] - q0[2]
    de0, de1, de2 = dq[0] - dq0[0], dq[1] - dq0[1], dq[2] - dq0[2]
    s0, s1, s2 = de0 + lam[0] * e0, de1 + lam[1] * e1, de2 + lam[2] * e2
    if layer > 0.0:
        s0 = min(1.0, max(-1.0, s0 / layer))
        s1 = min(1.0, max(-1.0, s1 / layer))
        s2 = min(1.0, max(-1.0, s2 / layer))
    a = lawkit.mass_times(q[2], ddq0[0] - lam[0] * de0, ddq0[1] - lam[1] * de1, ddq0[2] - lam[2] * de2, par)
    b = lawkit.gyro_damping_times(q[2], dq[2], dq0[0] - lam[0] * e0, dq0[1] - lam[1] * e1,
                                  dq0[2] - lam[2] * e2, par)
    return lawkit.wheel_inputs(q[2], a[0] + b[0] - k[0] * s0, a[1] + b[1] - k[1] * s1,
                               a[2] + b[2] - k[2] * s2, par)


def _law(function, name, *parts, params):
    return ControlLaw(function, name, np.concatenate([np.atleast_1d(np.asarray(v, dtype=float)) for v in parts]
                                                     + [_robot(params)]))


def computed_torque(kp, kd, params: RobotParameters | None = None) -> ControlLaw:
    """Computed torque (feedback linearization) with the gains ``kp``, ``kd`` (1/s², 1/s; per axis)
    for the robot ``params`` (the paper's by default)."""
    return _law(_computed_torque, "computed_torque", _gains(kp, "kp"), _gains(kd, "kd"), params=params)


def pd_plus(kp, kd, params: RobotParameters | None = None) -> ControlLaw:
    """The PD+ law of Paden and Panja with the gains ``kp`` (N/m, N/m, N·m/rad) and ``kd``
    (N·s/m, N·s/m, N·m·s/rad) for the robot ``params``."""
    return _law(_pd_plus, "pd_plus", _gains(kp, "kp"), _gains(kd, "kd"), params=params)


def slotine_li(lam, k, params: RobotParameters | None = None) -> ControlLaw:
    """The passivity-based law of Slotine and Li with the sliding-surface slopes ``lam`` (1/s) and
    the gains ``k`` (N·s/m, N·s/m, N·m·s/rad) for the robot ``params``."""
    return _law(_passivity, "slotine_li", _gains(lam, "lam"), _gains(k, "k"), 0.0, params=params)


def sliding_mode(lam, k, phi: float, params: RobotParameters | None = None) -> ControlLaw:
    """A sliding-mode law with the boundary layer ``phi`` (m/s and rad/s: the width in ``s``), the
    slopes ``lam`` (1/s) and the switching gains ``k`` (N, N, N·m) for the robot ``params``."""
    return _law(_passivity, "sliding_mode", _gains(lam, "lam"), _gains(k, "k"), positive_float(phi, "phi"),
                params=params)


def family(name: str, omega: float, params: RobotParameters | None = None, *, layer: float = LAYER):
    r"""The baseline ``name`` (a key of :data:`LAWS`) with the one gain ``omega`` (rad/s), for the
    robot ``params`` (the paper's by default): the gain rule of the module's description. ``layer``
    is the sliding-mode law's boundary layer (:data:`LAYER` by default; the other laws have none).

    Examples
    --------
    >>> import numpy as np
    >>> from omnitrack import simulate
    >>> run = simulate(family("slotine_li", 2.0), (1.0, 2.0, 0.9), (0.0, 0.0, 10.0), 10.0, n_points=2)
    >>> bool(np.abs(run.e_final).max() < 1e-5)
    True
    >>> family("lqr", 1.0)
    Traceback (most recent call last):
    ...
    ValueError: `name` must be one of ['computed_torque', 'pd_plus', 'slotine_li', 'sliding_mode'], got 'lqr'.
    """
    if name not in LAWS:
        raise ValueError(f"`name` must be one of {list(LAWS)}, got {name!r}.")
    omega = positive_float(omega, "omega")
    par = RobotParameters.paper() if params is None else params
    _robot(par)
    from ...model import mass_matrix

    m = np.diag(mass_matrix(0.0, par))
    if name == "computed_torque":
        return computed_torque((omega ** 2,) * 3, (2.0 * omega,) * 3, par)
    if name == "pd_plus":
        return pd_plus(m * omega ** 2, 2.0 * m * omega, par)
    if name == "slotine_li":
        return slotine_li((omega,) * 3, m * omega, par)
    layer = positive_float(layer, "layer")
    return sliding_mode((omega,) * 3, m * omega * layer, layer, par)

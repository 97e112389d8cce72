r"""The robot at the wheel level: body-frame dynamics (2.4), kinematics (2.2) and the motor law (2.5).

An implementation independent of :mod:`omnitrack.model`: it integrates the platform pose and its
body-frame velocities :math:`V = (V_x, V_y, \Omega)` under the wheel voltages :math:`u_j`,

.. math::

    \dot\varphi_j &= \tfrac1r\big(V_x\sin\theta_j - V_y\cos\theta_j - a\Omega\big), \qquad
    M_j = c_u u_j - c_v \dot\varphi_j, \\
    m\dot V_x - m_0 d\sin\alpha\,\dot\Omega - m_s\Omega V_y - m_0 d\cos\alpha\,\Omega^2
        &= \tfrac1r \textstyle\sum_j M_j \sin\theta_j, \\
    m\dot V_y + m_0 d\cos\alpha\,\dot\Omega + m_s\Omega V_x - m_0 d\sin\alpha\,\Omega^2
        &= -\tfrac1r \textstyle\sum_j M_j \cos\theta_j, \\
    m_0 d(-\sin\alpha\,\dot V_x + \cos\alpha\,\dot V_y) + I_s\dot\Omega + m_0 d(\cos\alpha V_x + \sin\alpha V_y)\Omega
        &= -\tfrac ar \textstyle\sum_j M_j,

with :math:`\theta_j = 2\pi(j-1)/3` (so the right-hand sides are
:math:`\tfrac{\sqrt3}{2r}(M_2 - M_3)`, :math:`-\tfrac1{2r}(2M_1 - M_2 - M_3)`, :math:`-\tfrac ar(M_1+M_2+M_3)`,
the paper's (2.4)), and the pose from (2.2): :math:`\dot x = V_x\cos\psi - V_y\sin\psi`,
:math:`\dot y = V_x\sin\psi + V_y\cos\psi`, :math:`\dot\psi = \Omega`.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from ._validation import positive_float, vector3
from .parameters import RobotParameters

__all__ = ["WheelLevelModel"]

_THETA = np.array([0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0])


@dataclasses.dataclass(frozen=True)
class WheelLevelModel:
    """The wheel-level model of the robot, driven by the motor voltages.

    Examples
    --------
    >>> import numpy as np
    >>> model = WheelLevelModel(RobotParameters.paper())
    >>> sol = model.simulate(lambda t: np.array([0.0, 1.0, -1.0]), pose0=(0, 0, 0),
    ...                      body_velocity0=(0, 0, 0), t_final=1.0)
    >>> bool(sol.y[3, -1] > 0)   # u2 > u3 pushes along +x1 (sqrt(3)/(2r) (M2 - M3) > 0)
    True
    """

    params: RobotParameters

    def wheel_rates(self, body_velocity) -> np.ndarray:
        """Wheel angular rates (2.2) from the body-frame velocity ``(Vx, Vy, Omega)``."""
        vx, vy, om = np.asarray(body_velocity, dtype=float)
        p = self.params
        return (vx * np.sin(_THETA) - vy * np.cos(_THETA) - p.a * om) / p.r

    def torques(self, voltages, body_velocity) -> np.ndarray:
        """Motor law (2.5): ``M_j = cu u_j - cv phi_j'``."""
        return self.params.cu * np.asarray(voltages, dtype=float) - self.params.cv * self.wheel_rates(body_velocity)

    def body_mass_matrix(self) -> np.ndarray:
        """Inertia matrix of the body-frame equations (2.4) (constant)."""
        p = self.params
        sa, ca = p.m0d * np.sin(p.alpha), p.m0d * np.cos(p.alpha)
        return np.array([[p.m, 0.0, -sa], [0.0, p.m, ca], [-sa, ca, p.Is]])

    def derivative(self, t: float, state, voltages) -> np.ndarray:
        """Time derivative of ``(x, y, psi, Vx, Vy, Omega)`` under the voltages ``u``."""
        p = self.params
        x, y, psi, vx, vy, om = state
        M = self.torques(voltages, (vx, vy, om))
        force = np.array([np.sin(_THETA) @ M / p.r, -np.cos(_THETA) @ M / p.r, -p.a * M.sum() / p.r])
        sa, ca = p.m0d * np.sin(p.alpha), p.m0d * np.cos(p.alpha)
        velocity_terms = np.array([-p.ms * om * vy - ca * om**2,
                                   p.ms * om * vx - sa * om**2,
                                   (ca * vx + sa * vy) * om])
        dv = np.linalg.solve(self.body_mass_matrix(), force - velocity_terms)
        c, s = np.cos(psi), np.sin(psi)
        return np.array([vx * c - vy * s, vx * s + vy * c, om, *dv])

    @staticmethod
    def body_velocity(q3, dq) -> np.ndarray:
        """(2.3): ``Vx = x' cos psi + y' sin psi``, ``Vy = -x' sin psi + y' cos psi``, ``Omega = psi'``."""
        dq = np.asarray(dq, dtype=float)
        c, s = np.cos(q3), np.sin(q3)
        return np.stack([dq[..., 0] * c + dq[..., 1] * s, -dq[..., 0] * s + dq[..., 1] * c, dq[..., 2]], axis=-1)

    def simulate(self, voltages: Callable, pose0, body_velocity0, t_final: float, *, rtol: float = 1e-11,
                 atol: float = 1e-11, t_eval=None):
        """Integrate the wheel-level model with scipy's DOP853 under ``voltages(t) -> u (3,)``.

        Returns scipy's ``OdeResult``; ``y`` rows are ``x, y, psi, Vx, Vy, Omega``.
        """
        from scipy.integrate import solve_ivp

        t_final = positive_float(t_final, "t_final")
        y0 = np.array(vector3(pose0, "pose0") + vector3(body_velocity0, "body_velocity0"))
        sol = solve_ivp(lambda t, s: self.derivative(t, s, voltages(t)), (0.0, t_final), y0,
                        method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval, dense_output=True)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        return sol

"""Table 1's bounded run written plainly: numpy matrices, ``np.linalg.solve`` and ``solve_ivp``.

The baseline of the whole-process comparison in ``bench_simulation.py``: what a user would write
without omnitrack. It imports numpy and scipy only, integrates the closed loop (2.6) under the
bounded controller (3.16)-(3.17) with the gains (4.5) from (4.6) for T = 120 s at
``rtol = atol = 1e-10`` (omnitrack's defaults), and prints the ISI.

    python benchmarks/plain_solve_ivp.py
"""
import math

import numpy as np
from scipy.integrate import solve_ivp

# The parameters (4.1), derived as in the paper: m = m0 + 3 m1, m2 = 3 m1 rho1^2 / (2 r^2) ...,
# with their values printed by omnitrack.RobotParameters.paper().kernel_vector().
M, M2, IS, M0D, ALPHA, H, A = 23.735, 0.735, 0.914875, 1.0, math.pi / 6, 9.0, 0.25
GAMMA = np.array([32.0, 32.0, 1.5])
THETA = np.array([0.0, 2.0 * math.pi / 3.0, 4.0 * math.pi / 3.0])
P_INVERSE_SCALE = np.array([2.0 / 3.0, 2.0 / 3.0, 1.0 / (3.0 * A * A)])


def mass(q3):
    s, c = M0D * math.sin(ALPHA + q3), M0D * math.cos(ALPHA + q3)
    return np.array([[M, 0.0, -s], [0.0, M, c], [-s, c, IS]])


def gyro_damping(q3, w):
    s, c = M0D * math.sin(ALPHA + q3), M0D * math.cos(ALPHA + q3)
    return np.array([[H, M2 * w, -c * w], [-M2 * w, H, -s * w], [0.0, 0.0, 2.0 * A * A * H]])


def inputs_matrix(q3):
    th = q3 + THETA
    return np.array([np.sin(th), -np.cos(th), np.full(3, -A)])


def reference(t):
    ct, st = math.cos(t), math.sin(t)
    return (np.array([1.0 + 20.0 * ct, 2.0 + 30.0 * st, math.pi / 4.0 + 10.0 * t]),
            np.array([-20.0 * st, 30.0 * ct, 10.0]), np.array([-20.0 * ct, -30.0 * st, 0.0]))


def rhs(t, y):
    q, dq = y[:3], y[3:6]
    r, dr, ddr = reference(t)
    a, p = mass(q[2]), inputs_matrix(q[2])
    u0 = a @ ddr + gyro_damping(q[2], dr[2]) @ dr
    u = (p.T * P_INVERSE_SCALE) @ (u0 - GAMMA * np.arctan(q - r))
    ddq = np.linalg.solve(a, p @ u - gyro_damping(q[2], dq[2]) @ dq)
    return np.concatenate([dq, ddq, [u @ u]])


if __name__ == "__main__":
    y0 = np.array([101.0, -98.0, -2.21, 25.0, -15.0, 20.0, 0.0])
    sol = solve_ivp(rhs, (0.0, 120.0), y0, method="DOP853", rtol=1e-10, atol=1e-10)
    print(f"ISI = {sol.y[6, -1]:.7e}")

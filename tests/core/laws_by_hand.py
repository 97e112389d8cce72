"""Laws the core tests write by hand from :mod:`omnitrack.lawkit`'s pieces, to compare with the built-in
controllers: one definition for every test module that needs them."""
from omnitrack import RobotParameters, lawkit

PAR = RobotParameters.paper().kernel_vector()


def computed_torque(kp: float, kd: float):
    """Computed torque with the gains ``kp`` and ``kd`` on every axis, as a plain function
    ``law(t, q, dq, ref)``: :math:`P^{-1}[A(\\ddot q_0 - K_d \\dot e - K_p e) + B(q_3, \\dot q_3)\\dot q]`
    (compile it with ``numba.njit`` for the compiled path)."""

    def law(t, q, dq, ref):
        q0, dq0, ddq0 = ref
        a = lawkit.mass_times(q[2], ddq0[0] - kd * (dq[0] - dq0[0]) - kp * (q[0] - q0[0]),
                              ddq0[1] - kd * (dq[1] - dq0[1]) - kp * (q[1] - q0[1]),
                              ddq0[2] - kd * (dq[2] - dq0[2]) - kp * (q[2] - q0[2]), PAR)
        b = lawkit.gyro_damping_times(q[2], dq[2], dq[0], dq[1], dq[2], PAR)
        return lawkit.wheel_inputs(q[2], a[0] + b[0], a[1] + b[1], a[2] + b[2], PAR)

    return law

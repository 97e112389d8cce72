r"""World-frame dynamics (2.6) of the robot and its matrices.

.. math::

    A(q_3)\,\ddot q + B(q_3, \dot q_3)\,\dot q = P(q_3)\,U .

Sign convention (kept everywhere in omnitrack and the book): wheel j sits at body angle
:math:`\theta_j = 2\pi (j-1)/3` and turns at
:math:`\dot\varphi_j = \tfrac{1}{r}\big(\sin(q_3+\theta_j)\dot x - \cos(q_3+\theta_j)\dot y - a\dot q_3\big)`,
so that :math:`P = r J^T` with :math:`\dot\varphi = J \dot q`. Every function accepts a batch:
angles of any shape, vectors with a trailing axis of length 3.
"""
from __future__ import annotations

import numpy as np

from . import _kernels
from .parameters import RobotParameters

__all__ = ["mass_matrix", "gyro_damping_matrix", "input_matrix", "input_matrix_inverse",
           "wheel_rate_matrix", "forward_dynamics", "kinetic_energy", "rhs", "to_iosystem"]

_THETA = np.array([0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0])


def _angles(q3):
    return np.asarray(q3, dtype=float)


def _vectors(x, name):
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (3,):
        raise ValueError(f"`{name}` must have a trailing axis of length 3, got shape {x.shape}.")
    return x


def mass_matrix(q3, params: RobotParameters) -> np.ndarray:
    r"""The inertia matrix of (2.6).

    .. math::

        A(q_3) = \begin{pmatrix} m & 0 & -s(q_3) \\ 0 & m & c(q_3) \\ -s(q_3) & c(q_3) & I_s \end{pmatrix}

    Returns an array of shape ``np.shape(q3) + (3, 3)``.
    """
    q3 = _angles(q3)
    s, c = params.s(q3), params.c(q3)
    out = np.zeros(q3.shape + (3, 3))
    out[..., 0, 0] = out[..., 1, 1] = params.m
    out[..., 2, 2] = params.Is
    out[..., 0, 2] = out[..., 2, 0] = -s
    out[..., 1, 2] = out[..., 2, 1] = c
    return out


def gyro_damping_matrix(q3, dq3, params: RobotParameters) -> np.ndarray:
    r"""The velocity matrix of (2.6): damping, wheel-spin gyroscopic and displaced-mass terms.

    .. math::

        B(q_3, \dot q_3) = \begin{pmatrix} h & m_2 \dot q_3 & -c(q_3)\dot q_3 \\
        -m_2 \dot q_3 & h & -s(q_3)\dot q_3 \\ 0 & 0 & 2a^2 h \end{pmatrix}
    """
    q3, dq3 = np.broadcast_arrays(_angles(q3), np.asarray(dq3, dtype=float))
    s, c = params.s(q3), params.c(q3)
    out = np.zeros(q3.shape + (3, 3))
    out[..., 0, 0] = out[..., 1, 1] = params.h
    out[..., 2, 2] = 2.0 * params.a**2 * params.h
    out[..., 0, 1] = params.m2 * dq3
    out[..., 1, 0] = -params.m2 * dq3
    out[..., 0, 2] = -c * dq3
    out[..., 1, 2] = -s * dq3
    return out


def input_matrix(q3, params: RobotParameters) -> np.ndarray:
    r"""The input matrix of (2.6), :math:`P_{1j} = \sin\vartheta_j`, :math:`P_{2j} = -\cos\vartheta_j`,
    :math:`P_{3j} = -a`, with :math:`\vartheta_j = q_3 + 2\pi(j-1)/3`."""
    th = _angles(q3)[..., None] + _THETA
    return np.stack([np.sin(th), -np.cos(th), np.full(th.shape, -params.a)], axis=-2)


def input_matrix_inverse(q3, params: RobotParameters) -> np.ndarray:
    r""":math:`P^{-1} = P^T \operatorname{diag}(2/3,\, 2/3,\, 1/(3a^2))`, as used in (3.1)."""
    scale = np.array([2.0 / 3.0, 2.0 / 3.0, 1.0 / (3.0 * params.a**2)])
    return np.swapaxes(input_matrix(q3, params), -1, -2) * scale


def wheel_rate_matrix(q3, params: RobotParameters) -> np.ndarray:
    r"""The kinematics (2.1)-(2.3) as :math:`\dot\varphi = J(q_3)\,\dot q` with :math:`J = P^T / r`."""
    return np.swapaxes(input_matrix(q3, params), -1, -2) / params.r


def forward_dynamics(q, dq, U, params: RobotParameters) -> np.ndarray:
    r"""Accelerations :math:`\ddot q = A^{-1}(P U - B \dot q)` of (2.6), solved in closed form.

    Row 3 of :math:`A x = f` reduces, after eliminating rows 1-2, to a scalar equation with the
    constant pivot :math:`I_s - (m_0 d)^2/m > 0`; no linear solver is called.

    Parameters
    ----------
    q, dq : array_like, shape (..., 3)
        Configuration ``(x, y, psi)`` and its rate.
    U : array_like, shape (..., 3)
        Inputs :math:`U_j = (c_u/r) u_j`.
    params : RobotParameters

    Examples
    --------
    >>> import numpy as np
    >>> p = RobotParameters.paper()
    >>> forward_dynamics(np.zeros(3), np.zeros(3), np.zeros(3), p).tolist()
    [0.0, 0.0, 0.0]
    """
    q, dq, U = _vectors(q, "q"), _vectors(dq, "dq"), _vectors(U, "U")
    try:
        np.broadcast_shapes(q.shape, dq.shape, U.shape)
    except ValueError:
        raise ValueError(f"`q`, `dq` and `U` have incompatible batch shapes {q.shape}, {dq.shape} "
                         f"and {U.shape}.") from None
    par = params.kernel_vector()
    P = input_matrix(q[..., 2], params)
    force = np.einsum("...ij,...j->...i", P, U)
    b = _kernels.gyro_damping_times(q[..., 2], dq[..., 2], dq[..., 0], dq[..., 1], dq[..., 2], par)
    acc = _kernels.solve_mass_matrix(q[..., 2], force[..., 0] - b[0], force[..., 1] - b[1],
                                     force[..., 2] - b[2], par)
    return np.stack(np.broadcast_arrays(*acc), axis=-1)


def kinetic_energy(q3, dq, params: RobotParameters) -> np.ndarray:
    r"""Kinetic energy :math:`T = \tfrac12 \dot q^T A(q_3) \dot q` of the robot, wheel spin included."""
    dq = _vectors(dq, "dq")
    return 0.5 * np.einsum("...i,...ij,...j->...", dq, mass_matrix(q3, params), dq)


def rhs(t, x, u, params: RobotParameters) -> np.ndarray:
    r"""The plant (2.6) as a first-order system, with python-control's ``updfcn(t, x, u, params)`` signature.

    Parameters
    ----------
    t : float
        Time, s (the plant is autonomous; ``t`` is accepted for the signature).
    x : array_like, shape (6,)
        State :math:`(q, \dot q) = (x, y, \psi, \dot x, \dot y, \dot\psi)`.
    u : array_like, shape (3,)
        Wheel inputs :math:`U_j = (c_u/r) u_j`, N.
    params : RobotParameters

    Returns
    -------
    numpy.ndarray, shape (6,)
        :math:`(\dot q, \ddot q)` with :math:`\ddot q = A^{-1}(P U - B \dot q)`.

    Examples
    --------
    >>> p = RobotParameters.paper()
    >>> rhs(0.0, [0, 0, 0, 1, 0, 0], [0, 0, 0], p).round(4).tolist()   # coasting along x
    [1.0, 0.0, 0.0, -0.3838, 0.0079, -0.2172]
    """
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {params!r}.")
    x = np.asarray(x, dtype=float)
    if x.shape != (6,):
        raise ValueError(f"`x` must have shape (6,): q and its rate, got shape {x.shape}.")
    return np.concatenate([x[3:], forward_dynamics(x[:3], x[3:], u, params)])


def to_iosystem(params: RobotParameters | None = None, *, name: str = "robot"):
    r"""The plant (2.6) as a python-control ``NonlinearIOSystem``, to interconnect with controllers.

    States ``q1, q2, q3, dq1, dq2, dq3`` (the world-frame pose and its rate), inputs ``U1, U2,
    U3`` (the wheel inputs, N), outputs the whole state. Needs python-control
    (``pip install control``, or ``omnitrack[control]``).

    Parameters
    ----------
    params : RobotParameters, optional
        The paper's (4.1) by default.
    name : str
        The system's name in an interconnection.

    Examples
    --------
    >>> robot = to_iosystem()
    >>> robot.nstates, robot.ninputs, robot.noutputs
    (6, 3, 6)
    """
    try:
        import control
    except ModuleNotFoundError:
        raise ModuleNotFoundError("`to_iosystem` needs python-control (pip install control, "
                                  "or omnitrack[control]).") from None
    params = RobotParameters.paper() if params is None else params
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {params!r}.")
    states = ["q1", "q2", "q3", "dq1", "dq2", "dq3"]
    return control.nlsys(lambda t, x, u, _: rhs(t, x, u, params), lambda t, x, u, _: x,
                         inputs=["U1", "U2", "U3"], outputs=states, states=states, name=name)


r"""Building blocks for control laws of your own, callable from numpy and from ``numba.njit`` code.

A law for :func:`omnitrack.simulation.simulate` is a function ``law(t, q, dq, ref) -> U`` (see
:class:`omnitrack.controllers.ControlLaw`). Compiled with ``numba.njit`` it runs inside omnitrack's compiled
integrator, where numpy's matrix functions (:func:`omnitrack.model.mass_matrix`, ...) are not
available; the functions here are. They work on floats (one state, as a law sees it) and, from
Python, on arrays of one shape. ``par`` is a robot's :meth:`RobotParameters.kernel_vector`
(``m, m2, Is, m0d, alpha, h, a``); a compiled law keeps it as a global array, which numba
freezes into the compiled code.

Importing this module imports numba. Compiled code calls each function's own compilation, kept in
the package's cache (one per set of argument types), so a law that uses them compiles only its own
body (about 0.4 s for the law below, in a fresh process).

Examples
--------
The bounded controller (3.16)-(3.17) with tanh in place of arctan, compiled:

>>> import numba, numpy as np
>>> from omnitrack import RobotParameters, simulate, lawkit
>>> PAR = RobotParameters.paper().kernel_vector()
>>> GAMMA = np.array([32.0, 32.0, 1.5])
>>> @numba.njit
... def tanh_law(t, q, dq, ref):
...     q0, dq0, ddq0 = ref
...     f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
...     return lawkit.wheel_inputs(q[2], f[0] - GAMMA[0] * np.tanh(q[0] - q0[0]),
...                                f[1] - GAMMA[1] * np.tanh(q[1] - q0[1]),
...                                f[2] - GAMMA[2] * np.tanh(q[2] - q0[2]), PAR)
>>> res = simulate(tanh_law, (101, -98, -2.21), (25, -15, 20), 20.0, n_points=3)
>>> res.stats.backend
'compiled DOP853'
"""
from __future__ import annotations

from numba.extending import overload

from . import _compiled  # registers the model's kernels for compiled code
from . import _kernels
from ._layout import P_A

__all__ = ["feedforward", "wheel_inputs", "generalized_force", "mass_times", "gyro_damping_times",
           "accelerations"]


def feedforward(q3, q0, dq0, ddq0, par):
    r"""The feedforward (3.2), :math:`U^{(0)} = A(q_3)\,\ddot q^{(0)} + B(q_3, \dot q^{(0)}_3)\,\dot q^{(0)}`,
    as three floats (N, N, N·m), with the robot's angle ``q3`` and the reference ``q0, dq0, ddq0``
    (three components each)."""
    return _kernels.feedforward(q3, (q0[0], dq0[0], ddq0[0]), (q0[1], dq0[1], ddq0[1]),
                                (q0[2], dq0[2], ddq0[2]), par)


def wheel_inputs(q3, v1, v2, v3, par):
    r"""The wheel inputs :math:`U = P^{-1}(q_3)\,v` that apply the generalized force ``v`` (3.1)."""
    return _kernels.inverse_input(q3, v1, v2, v3, par[P_A])


def generalized_force(q3, u1, u2, u3, par):
    r""":math:`P(q_3)\,U`, the generalized force of the wheel inputs ``u`` (2.6)."""
    return _kernels.input_force(q3, u1, u2, u3, par[P_A])


def mass_times(q3, x1, x2, x3, par):
    r""":math:`A(q_3)\,x` for the mass matrix of (2.6)."""
    return _kernels.mass_matrix_times(q3, x1, x2, x3, par)


def gyro_damping_times(q3, w, x1, x2, x3, par):
    r""":math:`B(q_3, w)\,x` for the matrix :math:`B` of (2.6), ``w`` in the place of the angular rate."""
    return _kernels.gyro_damping_times(q3, w, x1, x2, x3, par)


def accelerations(q3, dq1, dq2, dq3, u1, u2, u3, par):
    r""":math:`\ddot q = A^{-1}(P U - B\dot q)`, the robot's response (2.6) to the wheel inputs ``u``."""
    v1, v2, v3 = _kernels.input_force(q3, u1, u2, u3, par[P_A])
    b1, b2, b3 = _kernels.gyro_damping_times(q3, dq3, dq1, dq2, dq3, par)
    return _kernels.solve_mass_matrix(q3, v1 - b1, v2 - b2, v3 - b3, par)


# Compiled code calls each function's cached compilation (numba compiles the call into a law, not
# the function); plain Python calls the function itself.
_feedforward = _compiled.jit(feedforward)
_wheel_inputs = _compiled.jit(wheel_inputs)
_generalized_force = _compiled.jit(generalized_force)
_mass_times = _compiled.jit(mass_times)
_gyro_damping_times = _compiled.jit(gyro_damping_times)
_accelerations = _compiled.jit(accelerations)


@overload(feedforward)
def _feedforward_call(q3, q0, dq0, ddq0, par):
    return lambda q3, q0, dq0, ddq0, par: _feedforward(q3, q0, dq0, ddq0, par)


@overload(wheel_inputs)
def _wheel_inputs_call(q3, v1, v2, v3, par):
    return lambda q3, v1, v2, v3, par: _wheel_inputs(q3, v1, v2, v3, par)


@overload(generalized_force)
def _generalized_force_call(q3, u1, u2, u3, par):
    return lambda q3, u1, u2, u3, par: _generalized_force(q3, u1, u2, u3, par)


@overload(mass_times)
def _mass_times_call(q3, x1, x2, x3, par):
    return lambda q3, x1, x2, x3, par: _mass_times(q3, x1, x2, x3, par)


@overload(gyro_damping_times)
def _gyro_damping_times_call(q3, w, x1, x2, x3, par):
    return lambda q3, w, x1, x2, x3, par: _gyro_damping_times(q3, w, x1, x2, x3, par)


@overload(accelerations)
def _accelerations_call(q3, dq1, dq2, dq3, u1, u2, u3, par):
    return lambda q3, dq1, dq2, dq3, u1, u2, u3, par: _accelerations(q3, dq1, dq2, dq3, u1, u2, u3, par)

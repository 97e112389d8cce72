"""The compiled closed-loop evaluation against formulas written out here.

The compiled right-hand side shares one sine and cosine of ``w t`` between the reference's axes
(turning it by each phase), shares the displaced-mass terms between the controller and the plant
when their parameters agree, and has its kernels inlined. These tests check what it computes
against the reference written as ``sum A cos(w t + phi)`` in extended precision, and against the
closed loop assembled from the matrices of (2.6) (``model.mass_matrix`` and friends) with
``numpy.linalg.solve``.
"""
from __future__ import annotations

import numba
import numpy as np
import pytest

import omnitrack
from omnitrack import _compiled, _kernels, model
from omnitrack._layout import N_AUG
from section4 import CONTROLLERS

P = omnitrack.RobotParameters.paper()
MIXED = omnitrack.HarmonicReference(  # axis 2 shares axis 1's first frequency, axis 3 the second one's
    offset=(1.0, -2.0, 0.3), rate=(0.5, 0.0, 1.5),
    amplitude=[(20.0, 0.5), (30.0, 0.0), (0.7, 0.2)],
    frequency=[(1.0, 5.0), (1.0, 2.0), (3.0, 2.0)],
    phase=[(0.0, 0.4), (-np.pi / 2, 1.0), (2.0, -0.3)])
STILL_PHASE = omnitrack.HarmonicReference(amplitude=(1.0, 2.0, 0.0), frequency=(0.0, 0.0, 0.0),
                                          phase=(0.3, -2.0, 0.0))
REFERENCES = {"ellipse": omnitrack.HarmonicReference.paper(), "mixed": MIXED, "still_phase": STILL_PHASE}


def direct(reference, t):
    """``q0, q0', q0''`` as ``o + v t + sum A cos(w t + phi)`` in long double."""
    t = np.asarray(t, dtype=np.longdouble)[:, None]
    K = reference.harmonics
    amp, freq, phase = (np.asarray(getattr(reference, n), dtype=np.longdouble).reshape(3, K)
                        for n in ("amplitude", "frequency", "phase"))
    off = np.asarray(reference.offset, dtype=np.longdouble)
    rate = np.asarray(reference.rate, dtype=np.longdouble)
    arg = freq[None] * t[..., None] + phase[None]
    q = off + rate * t + np.sum(amp * np.cos(arg), axis=-1)
    dq = rate - np.sum(amp * freq * np.sin(arg), axis=-1)
    ddq = -np.sum(amp * freq**2 * np.cos(arg), axis=-1)
    # what rounding w t to a double may cost, derivative by derivative
    slack = [np.sum(np.abs(amp) * np.abs(freq) ** k * (np.abs(freq * t[..., None]) + np.abs(phase) + 8.0), axis=-1)
             * 2.3e-16 for k in range(3)]
    return (q, dq, ddq), slack


@pytest.mark.parametrize("name", list(REFERENCES))
def test_harmonic_reference_is_the_sum_of_its_harmonics(name):
    reference = REFERENCES[name]
    t = np.linspace(0.0, 500.0, 5001)
    exact, slack = direct(reference, t)
    for k, (got, want, tol) in enumerate(zip(reference.evaluate(t), exact, slack)):
        err = np.abs(got.astype(np.longdouble) - want)
        scale = np.abs(want) * 2.3e-16 + tol
        assert np.all(err <= 4.0 * scale), (name, k, float(np.max(err / scale)))


@pytest.mark.parametrize("name", list(REFERENCES))
def test_compiled_reference_equals_the_numpy_one(name):
    """The compiled kernel (scalar t) and the numpy one (arrays) compute the same floats."""
    import numba

    @numba.njit
    def at(ts, ref, out):
        for k in range(ts.size):
            r = _kernels.reference_at(ts[k], ref)
            for i in range(3):
                for j in range(3):
                    out[k, j, i] = r[i][j]

    reference = REFERENCES[name]
    t = np.linspace(0.0, 300.0, 997)
    out = np.empty((t.size, 3, 3))
    at(t, np.array(reference.kernel_vector()), out)
    for j, values in enumerate(reference.evaluate(t)):
        np.testing.assert_allclose(out[:, j], values, rtol=1e-15, atol=1e-13)


@numba.njit(error_model="numpy")
def compiled_rhs(t, y, loop, ref, kind, gains, out):
    """The compiled integrator's right-hand side of a built-in controller, at one state."""
    _compiled.builtin_rhs(t, y, loop, ref, kind, gains, np.zeros(0), 0, out)


def closed_loop_by_matrices(t, q, dq, reference, plant, controller_params, controller):
    """q'' of (2.6) under a built-in controller: ``A q'' = P U - B q'`` with U = P^-1 (U0 + U1 + U2)
    from the controller's ``parts`` (numpy), solved by numpy.linalg.solve."""
    U = controller.parts(t, q, dq, controller_params, reference).U
    A = model.mass_matrix(q[2], plant)
    B = model.gyro_damping_matrix(q[2], dq[2], plant)
    Pm = model.input_matrix(q[2], plant)
    return np.linalg.solve(A, Pm @ U - B @ dq), U


@pytest.mark.parametrize("mismatch", [None, {"alpha": 0.9}, {"d": 0.08}, {"d": 0.08, "alpha": 0.9}, {"a": 0.3}],
                         ids=["model=plant", "alpha", "d", "d,alpha", "a"])
@pytest.mark.parametrize("key", list(CONTROLLERS))
def test_compiled_right_hand_side_is_the_closed_loop_of_the_matrices(key, mismatch):
    controller = CONTROLLERS[key]
    reference = MIXED if mismatch else REFERENCES["ellipse"]
    model_params = P.replace(**mismatch) if mismatch else P
    loop = np.concatenate([P.kernel_vector(), model_params.kernel_vector(), [np.inf]])
    ref = np.array(reference.kernel_vector())
    rng = np.random.default_rng(14)
    out = np.empty(N_AUG)
    for _ in range(40):
        t = rng.uniform(0.0, 200.0)
        q0, dq0, _ = reference.evaluate(t)
        y = np.zeros(N_AUG)
        y[:3] = q0 + rng.normal(0.0, 5.0, 3)
        y[3:6] = dq0 + rng.normal(0.0, 5.0, 3)
        compiled_rhs(t, y, loop, ref, controller.kind, controller.gains_vector(), out)
        ddq, U = closed_loop_by_matrices(t, y[:3], y[3:6], reference, P, model_params, controller)
        np.testing.assert_allclose(out[:3], y[3:6], rtol=0, atol=0)
        np.testing.assert_allclose(out[3:6], ddq, rtol=1e-11, atol=1e-11 * np.max(np.abs(ddq)))
        np.testing.assert_allclose(out[6], U @ U, rtol=1e-11)
        e, de = y[:3] - q0, y[3:6] - dq0
        np.testing.assert_allclose(out[7:9], [e @ e, de @ de], rtol=1e-13)


"""Control laws of the user's own: Python functions on scipy's DOP853, numba-compiled functions in the
compiled integrator, both with the indices, batches, failures and input limits of the built-in laws."""
import numba
import numpy as np
import pytest
from scipy.integrate import quad

from omnitrack import (BoundedController, ComputedTorqueController, ControlLaw, HarmonicReference,
                       RobotParameters, SampledReference, SimulationError, SimulationResult, lawkit,
                       gyro_damping_matrix, input_matrix_inverse, mass_matrix, simulate)
import laws_by_hand
from section4 import SETUPS

P = RobotParameters.paper()
PAR = P.kernel_vector()
GAMMA = np.array([32.0, 32.0, 1.5])
TABLE1 = SETUPS["fig5-7"]
SHORT = 20.0


def bounded_numpy(t, q, dq, ref):
    """The bounded controller (3.16)-(3.17) written from the model's matrices (not its kernels)."""
    q0, dq0, ddq0 = ref
    U0 = mass_matrix(q[2], P) @ ddq0 + gyro_damping_matrix(q[2], dq0[2], P) @ dq0
    return input_matrix_inverse(q[2], P) @ (U0 - GAMMA * np.arctan(q - q0))


def tanh_numpy(t, q, dq, ref):
    q0, dq0, ddq0 = ref
    U0 = mass_matrix(q[2], P) @ ddq0 + gyro_damping_matrix(q[2], dq0[2], P) @ dq0
    return input_matrix_inverse(q[2], P) @ (U0 - GAMMA * np.tanh(q - q0))


@numba.njit
def bounded_compiled(t, q, dq, ref):
    q0, dq0, ddq0 = ref
    f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
    return lawkit.wheel_inputs(q[2], f[0] - GAMMA[0] * np.arctan(q[0] - q0[0]),
                               f[1] - GAMMA[1] * np.arctan(q[1] - q0[1]),
                               f[2] - GAMMA[2] * np.arctan(q[2] - q0[2]), PAR)


@numba.njit
def tanh_compiled(t, q, dq, ref):
    q0, dq0, ddq0 = ref
    f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
    out = np.empty(3)
    u = lawkit.wheel_inputs(q[2], f[0] - GAMMA[0] * np.tanh(q[0] - q0[0]),
                            f[1] - GAMMA[1] * np.tanh(q[1] - q0[1]),
                            f[2] - GAMMA[2] * np.tanh(q[2] - q0[2]), PAR)
    for i in range(3):
        out[i] = u[i]
    return out  # an array, where bounded_compiled returns a tuple: both are accepted


def run(law, t_final=SHORT, **options):
    return simulate(law, TABLE1.q_initial, TABLE1.dq_initial, t_final, **options)


def assert_indices_close(a, b, rtol):
    for name in ("isi", "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol, err_msg=name)


# ----------------------------------------------------------------------------- agreement
def test_python_law_of_the_bounded_form_gives_the_builtin_indices():
    """Independent computation: the bounded controller written with numpy matrices and run as a
    Python law (scipy's DOP853, the plant driven through ``driven_derivative``) against the
    built-in bounded controller (compiled integrator, ``closed_loop_derivative``): Table 1's set-up
    over 20 s, ISI, RMSE(e), RMSE(e') and the feedforward/stabilizing split to 1e-8."""
    law = run(bounded_numpy)
    builtin = run(BoundedController(tuple(GAMMA)))
    assert isinstance(law, SimulationResult) and law.stats.backend == "scipy DOP853"
    assert_indices_close(law, builtin, 1e-8)
    np.testing.assert_allclose(law.U, builtin.U, atol=1e-5 * np.abs(builtin.U).max())
    np.testing.assert_allclose(law.controls.U_feedforward, builtin.controls.U_feedforward, rtol=1e-6, atol=1e-6)


def test_compiled_law_of_the_bounded_form_equals_the_builtin_on_table1():
    """Issue target: a compiled law of the bounded controller's form on Table 1's set-up (T = 120 s)
    equals the built-in bounded controller to 1e-9 in ISI (and the other indices)."""
    law = run(bounded_compiled, TABLE1.t_final)
    builtin = run(BoundedController(tuple(GAMMA)), TABLE1.t_final)
    assert law.stats.backend == "compiled DOP853"
    assert abs(law.isi / builtin.isi - 1) < 1e-9
    assert_indices_close(law, builtin, 1e-9)
    assert law.controller.name == "bounded_compiled" and law.summary()["controller"]["equation"] == "user law (compiled)"


def test_override_is_integrated_not_replaced():
    """A tanh law differs from the arctan law it was written from, and its Python and compiled
    forms agree with each other (to 1e-8), not with the built-in arctan controller."""
    python, compiled = run(tanh_numpy), run(tanh_compiled)
    builtin = run(BoundedController(tuple(GAMMA)))
    assert_indices_close(python, compiled, 1e-8)
    assert abs(compiled.isi / builtin.isi - 1) > 1e-3
    # the inputs on the grid are the law's own: recomputed from the state, they match the law
    k = 777
    np.testing.assert_allclose(compiled.U[k], tanh_numpy(compiled.t[k], compiled.q[k], compiled.dq[k],
                                                          HarmonicReference.paper().evaluate(compiled.t[k])),
                               rtol=1e-12, atol=1e-9)


def test_zero_input_leaves_the_robot_at_rest_and_splits_the_isi_by_hand():
    """Closed form: with U = 0 from rest the robot stays where it is, so ISI = 0, e(t) = q(0) - q0(t),
    and the rest of U beyond the feedforward is minus the feedforward, so its ISI equals the
    feedforward's. RMSE(e) against an independent quadrature of ||q(0) - q0(t)||^2."""
    q_start = np.array([3.0, -4.0, 0.5])

    def zero(t, q, dq, ref):
        return np.zeros(3)

    ref = HarmonicReference.paper()
    res = simulate(zero, q_start, (0, 0, 0), 5.0)
    assert res.isi == 0.0
    np.testing.assert_array_equal(res.q, np.broadcast_to(q_start, res.q.shape))
    assert res.isi_stabilizing == pytest.approx(res.isi_feedforward, rel=1e-12)
    expected = quad(lambda t: float(np.sum((q_start - ref.evaluate(t)[0]) ** 2)), 0, 5.0, epsabs=1e-12, limit=200)[0]
    assert res.rmse_e == pytest.approx(np.sqrt(expected / 5.0), rel=1e-9)


def test_computed_torque_as_a_compiled_law_equals_the_builtin():
    """Computed torque written as a compiled law from lawkit's pieces (A, B at the actual rate,
    P^-1) equals the built-in ComputedTorqueController to 1e-9 in its indices."""
    kp, kd = 4.0, 4.0
    ct = numba.njit(laws_by_hand.computed_torque(kp, kd))

    law, builtin = run(ct, 10.0), run(ComputedTorqueController((kp,) * 3, (kd,) * 3), 10.0)
    for name in ("isi", "rmse_e", "rmse_de"):
        assert getattr(law, name) == pytest.approx(getattr(builtin, name), rel=1e-9), name


# ----------------------------------------------------------------------------- batch, limits, failures
@pytest.mark.parametrize("law", [bounded_numpy, bounded_compiled], ids=["python", "compiled"])
def test_batch_of_a_law_equals_its_single_runs(law):
    """A batch of three starts (q_initial of shape (3, 3)) gives each run's single-run indices."""
    starts = np.array([TABLE1.q_initial, (10.0, -10.0, -3.0), (0.0, 0.0, 0.0)])
    batch = simulate(law, starts, TABLE1.dq_initial, 5.0)
    assert batch.ok.all() and batch.to_frame().shape[0] == 3
    for k, start in enumerate(starts):
        single = simulate(law, start, TABLE1.dq_initial, 5.0, n_points=0)
        assert batch.isi[k] == pytest.approx(single.isi, rel=1e-9)
        assert batch.rmse_e[k] == pytest.approx(single.rmse_e, rel=1e-9)


@pytest.mark.parametrize("law", [bounded_numpy, bounded_compiled], ids=["python", "compiled"])
def test_input_limit_applies_to_a_law_as_to_the_builtin(law):
    """Under input_limit = 300 N the law's run saturates as the built-in's does: indices to 1e-8."""
    limited = simulate(law, TABLE1.q_initial, TABLE1.dq_initial, 10.0, input_limit=300.0)
    builtin = simulate(BoundedController(tuple(GAMMA)), TABLE1.q_initial, TABLE1.dq_initial, 10.0, input_limit=300.0)
    assert np.abs(limited.U_applied).max() <= 300.0 < np.abs(limited.U).max()
    assert_indices_close(limited, builtin, 1e-8)


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "compiled"])
def test_a_law_that_drives_the_robot_away_fails_with_a_status(compiled):
    """Positive feedback U = P^-1 (U0 + 100 e) from an error of 1 m drives the robot off: a single run
    raises SimulationError at the blow-up bound; in a batch with on_failure="record" only that run
    fails, with its message, and the run that starts on the reference is ok."""
    def away(t, q, dq, ref):
        q0, dq0, ddq0 = ref
        U0 = mass_matrix(q[2], P) @ ddq0 + gyro_damping_matrix(q[2], dq0[2], P) @ dq0
        return input_matrix_inverse(q[2], P) @ (U0 + 100.0 * (q - q0))

    @numba.njit
    def away_compiled(t, q, dq, ref):
        q0, dq0, ddq0 = ref
        f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
        return lawkit.wheel_inputs(q[2], f[0] + 100.0 * (q[0] - q0[0]), f[1] + 100.0 * (q[1] - q0[1]),
                                   f[2] + 100.0 * (q[2] - q0[2]), PAR)

    law = away_compiled if compiled else away
    ref0 = HarmonicReference.paper().evaluate(0.0)
    with pytest.raises(SimulationError, match="blow-up bound"):
        simulate(law, ref0[0] + 1.0, ref0[1], 10.0, blowup=1e3, n_points=0)
    batch = simulate(law, np.array([ref0[0] + 1.0, ref0[0]]), ref0[1], 1.0, blowup=1e3, on_failure="record")
    assert batch.status.tolist()[0] != 0 and "blow-up" in batch.messages[0]
    assert np.isnan(batch.isi[0]) and batch.messages[1] == "ok"


def test_law_runs_with_a_sampled_reference_in_the_compiled_integrator():
    """A compiled law with a SampledReference stays on the compiled path and agrees with the
    built-in controller on the same reference (1e-9)."""
    ref = SampledReference.from_function(HarmonicReference.paper(), 10.0, step=0.01)
    law = simulate(bounded_compiled, TABLE1.q_initial, TABLE1.dq_initial, 10.0, reference=ref)
    builtin = simulate(BoundedController(tuple(GAMMA)), TABLE1.q_initial, TABLE1.dq_initial, 10.0, reference=ref)
    assert law.stats.backend == "compiled DOP853"
    assert law.isi == pytest.approx(builtin.isi, rel=1e-9)


# ----------------------------------------------------------------------------- refusals
def test_bad_laws_are_refused_before_any_work():
    """Wrong output shape, wrong signature, a law in controller_params' place, sequences of laws:
    a TypeError naming `controller` (or the argument) and what to pass."""
    with pytest.raises(TypeError, match=r"`controller` two must return the three wheel inputs U \(shape \(3,\)\), got shape \(2,\)"):
        run(ControlLaw(lambda t, q, dq, ref: np.zeros(2), name="two"))
    with pytest.raises(TypeError, match=r"must take \(t, q, dq, ref\)"):
        run(lambda t, q: np.zeros(3))
    with pytest.raises(TypeError, match="`controller_params` sets the model of a built-in controller"):
        run(bounded_numpy, controller_params=P)
    with pytest.raises(TypeError, match="one law with different gains"):
        simulate([bounded_numpy, tanh_numpy], np.zeros((2, 3)), (0, 0, 0), 1.0)
    with pytest.raises(TypeError, match="`law` must be a function"):
        ControlLaw(3.0)
    with pytest.raises(TypeError, match="a built-in controller: pass it to simulate directly"):
        ControlLaw(BoundedController((1, 1, 1)))
    with pytest.raises(TypeError, match="`name` must be a string"):
        ControlLaw(bounded_numpy, name=3)


def test_a_subclass_that_overrides_the_law_is_refused_with_what_to_pass():
    """A BoundedController subclass with a tanh __call__ is refused, and the message says to pass the
    law as a function instead."""
    class Tanh(BoundedController):
        def __call__(self, t, q, dq, params, reference):
            return tanh_numpy(t, q, dq, reference.evaluate(t))

    with pytest.raises(TypeError, match=r"overrides __call__ of BoundedController.*law\(t, q, dq, ref\) -> U"):
        run(Tanh((32, 32, 1.5)))


def test_parts_of_a_law_split_feedforward_and_rest():
    """ControlLaw.parts: U0 is the feedforward (3.2) and P (U) = U0 + U1 with U2 = 0, so U is
    recovered from the parts."""
    law = ControlLaw(tanh_numpy)
    ref = HarmonicReference.paper()
    t = np.array([0.0, 1.0, 2.0])
    q = ref.evaluate(t)[0] + 0.3
    parts = law.parts(t, q, ref.evaluate(t)[1], P, ref)
    np.testing.assert_allclose(parts.U, [tanh_numpy(tk, qk, None, ref.evaluate(tk)) for tk, qk in zip(t, q)], atol=1e-9)
    assert np.all(parts.U2 == 0.0)

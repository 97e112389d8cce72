"""A law with gains, ``ControlLaw(law, gains=...)``: the gains reach the law as its fifth argument on both
paths, a compiled law serves every value of them without compiling again, and a sequence of one law with
different gains runs as one batch (a gain sweep), each run as it runs alone."""
import pickle

import numba
import numpy as np
import pytest

from omnitrack import BoundedController, ControlLaw, RobotParameters, SimulationError, lawkit, simulate
from section4 import SETUPS

P = RobotParameters.paper()
PAR = P.kernel_vector()
TABLE1 = SETUPS["fig5-7"]
SHORT = 10.0


@numba.njit
def bounded_with_gains(t, q, dq, ref, gamma):
    """The bounded controller (3.16)-(3.17) with its gains gamma as an argument."""
    q0, dq0, ddq0 = ref
    f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
    return lawkit.wheel_inputs(q[2], f[0] - gamma[0] * np.arctan(q[0] - q0[0]),
                               f[1] - gamma[1] * np.arctan(q[1] - q0[1]),
                               f[2] - gamma[2] * np.arctan(q[2] - q0[2]), PAR)


def bounded_python(t, q, dq, ref, gamma):
    return bounded_with_gains.py_func(t, q, dq, ref, gamma)


def run(law, t_final=SHORT, **options):
    return simulate(law, TABLE1.q_initial, TABLE1.dq_initial, t_final, **options)


@pytest.mark.parametrize("gamma", [(32.0, 32.0, 1.5), (8.0, 12.0, 0.7)])
def test_a_compiled_law_with_gains_is_the_builtin_with_those_gains(gamma):
    law = run(ControlLaw(bounded_with_gains, gains=gamma), n_points=101)
    builtin = run(BoundedController(gamma), n_points=101)
    assert law.isi == pytest.approx(builtin.isi, rel=1e-9)
    np.testing.assert_allclose(law.q, builtin.q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(law.U, builtin.U, rtol=1e-6, atol=1e-6)  # the inputs on the grid, with the gains


def test_new_gains_compile_nothing():
    law = ControlLaw(bounded_with_gains, gains=(32.0, 32.0, 1.5))
    run(law, n_points=2)
    compiled = len(bounded_with_gains.signatures)
    for gamma in ((1.0, 2.0, 3.0), (50.0, 50.0, 5.0)):
        run(law.with_gains(gamma), n_points=2)
    assert len(bounded_with_gains.signatures) == compiled == 1


def test_a_sweep_of_gains_runs_as_one_batch_each_run_as_alone():
    grid = [(8.0, 8.0, 0.5), (32.0, 32.0, 1.5), (64.0, 16.0, 3.0)]
    law = ControlLaw(bounded_with_gains, gains=grid[0])
    batch = simulate([law.with_gains(g) for g in grid], np.tile(TABLE1.q_initial, (3, 1)), TABLE1.dq_initial,
                     SHORT)
    alone = [run(law.with_gains(g), n_points=2) for g in grid]
    np.testing.assert_array_equal(batch.isi, [a.isi for a in alone])
    np.testing.assert_array_equal(batch.q_final, [a.q_final for a in alone])
    assert len(set(batch.isi.tolist())) == 3  # the gains did reach the runs


def test_a_python_law_with_gains_runs_on_scipy_as_the_compiled_one():
    gamma = (20.0, 20.0, 1.0)
    python = run(ControlLaw(bounded_python, gains=gamma), 2.0, n_points=3)
    compiled = run(ControlLaw(bounded_with_gains, gains=gamma), 2.0, n_points=3)
    assert python.stats.backend != compiled.stats.backend
    assert python.isi == pytest.approx(compiled.isi, rel=1e-7)
    sweep = simulate([ControlLaw(bounded_python, gains=g) for g in (gamma, (5.0, 5.0, 0.5))],
                     np.tile(TABLE1.q_initial, (2, 1)), TABLE1.dq_initial, 2.0)
    assert sweep.isi[0] == pytest.approx(python.isi, rel=1e-7) and sweep.isi[1] != pytest.approx(python.isi)


@pytest.mark.parametrize("gains, match", [((), "at least one"), ([[1.0, 2.0]], "1-D"), ((1.0, np.nan), "finite"),
                                          ("abc", "1-D sequence")])
def test_bad_gains_are_refused_naming_the_argument(gains, match):
    with pytest.raises(ValueError, match="`gains`"):
        ControlLaw(bounded_with_gains, gains=gains)


def test_wrong_sweeps_and_signatures_are_refused():
    law = ControlLaw(bounded_with_gains, gains=(1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="3 entries"):
        law.with_gains((1.0, 2.0))
    other = ControlLaw(bounded_python, gains=(1.0, 1.0, 1.0))
    with pytest.raises(TypeError, match="one law with different gains"):
        simulate([law, other], np.tile(TABLE1.q_initial, (2, 1)), TABLE1.dq_initial, SHORT)
    with pytest.raises(ValueError, match="2 entries but there are 3"):
        simulate([law, law], np.tile(TABLE1.q_initial, (3, 1)), TABLE1.dq_initial, SHORT)
    with pytest.raises(TypeError, match=r"must take \(t, q, dq, ref, gains\)"):
        run(ControlLaw(lambda t, q, dq, ref: np.zeros(3), gains=(1.0,)), n_points=2)


def test_gains_are_read_only_to_the_law():
    def writes(t, q, dq, ref, g):
        g[0] = 0.0
        return np.zeros(3)

    with pytest.raises(ValueError, match="must not modify its arguments q, dq, ref or gains"):
        run(ControlLaw(writes, gains=(1.0,)), n_points=2)


def test_a_law_with_gains_pickles_with_them():
    law = ControlLaw(bounded_with_gains, "bounded", gains=(3.0, 4.0, 5.0))
    back = pickle.loads(pickle.dumps(law))
    assert back == law and back.gains.tolist() == [3.0, 4.0, 5.0]
    assert back != law.with_gains((3.0, 4.0, 6.0))
    assert repr(law) == "ControlLaw('bounded', compiled=True, gains=(3.0, 4.0, 5.0))"


def test_non_finite_output_under_some_gains_stops_that_run_only():
    @numba.njit
    def fails_for_negative(t, q, dq, ref, g):
        u = bounded_with_gains(t, q, dq, ref, np.abs(g))
        if g[0] < 0.0 and t > 1.0:
            return (np.nan, 0.0, 0.0)
        return u

    law = ControlLaw(fails_for_negative, gains=(32.0, 32.0, 1.5))
    batch = simulate([law, law.with_gains((-32.0, 32.0, 1.5))], np.tile(TABLE1.q_initial, (2, 1)),
                     TABLE1.dq_initial, 3.0, on_failure="record")
    assert batch.ok.tolist() == [True, False]
    assert "returned U = [nan, 0.0, 0.0]" in batch.messages[1] or "non-finite" in batch.messages[1]
    with pytest.raises(SimulationError, match="returned U"):
        run(law.with_gains((-32.0, 32.0, 1.5)), 3.0, n_points=2)


def test_a_law_with_gains_runs_sampled_with_them():
    from omnitrack import simulate_sampled

    gamma = (32.0, 32.0, 1.5)
    options = dict(rate=200.0, velocity="exact")
    law = simulate_sampled(ControlLaw(bounded_with_gains, gains=gamma), TABLE1.q_initial, TABLE1.dq_initial, 2.0,
                           **options)
    python = simulate_sampled(ControlLaw(bounded_python, gains=gamma), TABLE1.q_initial, TABLE1.dq_initial, 2.0,
                              **options)
    builtin = simulate_sampled(BoundedController(gamma), TABLE1.q_initial, TABLE1.dq_initial, 2.0, **options)
    assert law.isi == pytest.approx(builtin.isi, rel=1e-12) and python.isi == pytest.approx(builtin.isi, rel=1e-12)


def test_a_law_is_fixed_once_made_and_hashes_as_it_compares():
    law = ControlLaw(bounded_with_gains, gains=(1.0, 2.0, 3.0))
    with pytest.raises(AttributeError, match="fixed once made"):
        law.gains = (4.0, 5.0, 6.0)
    with pytest.raises(AttributeError, match="fixed once made"):
        law.name = "other"
    twins = {ControlLaw(bounded_with_gains, gains=(1.0, 2.0, 3.0)), law, law.with_gains((1.0, 2.0, 4.0))}
    assert len(twins) == 2
    with pytest.raises(ValueError, match="`gains`"):
        law.with_gains(None)


@pytest.mark.parametrize("gains", [["32", "32", "1.5"], [True, False, True], [32 + 0j, 32, 1.5]])
def test_gains_that_are_not_real_numbers_are_refused(gains):
    with pytest.raises(ValueError, match="finite real numbers"):
        ControlLaw(bounded_with_gains, gains=gains)


def test_a_write_into_the_gains_does_not_reach_the_next_evaluation():
    @numba.njit
    def writes_late(t, q, dq, ref, g):
        u = bounded_with_gains(t, q, dq, ref, g)
        if 0.5 < t < 0.6:
            g[0] = 0.0  # a write in a short window only
        return u

    @numba.njit
    def switched_off(t, q, dq, ref, g):
        # what a write that persisted would do: the first gain off from t = 0.5 s on
        k = g.copy()
        if t > 0.5:
            k[0] = 0.0
        return bounded_with_gains(t, q, dq, ref, k)

    gamma = (32.0, 32.0, 1.5)
    late = run(ControlLaw(writes_late, gains=gamma), 3.0, n_points=2)
    clean = run(ControlLaw(bounded_with_gains, gains=gamma), 3.0, n_points=2)
    persisted = run(ControlLaw(switched_off, gains=gamma), 3.0, n_points=2)
    assert late.isi == pytest.approx(clean.isi, rel=1e-6)
    assert abs(persisted.isi / clean.isi - 1) > 1e-3  # the test would see a persisting write


def test_a_compiled_law_that_raises_in_one_run_of_a_batch_raises_its_own_error():
    @numba.njit
    def raises_for_large(t, q, dq, ref, g):
        if t >= 1.0 and g[0] > 40.0:
            raise ValueError("gain too large")
        return bounded_with_gains(t, q, dq, ref, g)

    law = ControlLaw(raises_for_large, gains=(32.0, 32.0, 1.5))
    gains = [(32.0, 32.0, 1.5), (32.0, 32.0, 1.5), (64.0, 32.0, 1.5), (32.0, 32.0, 1.5)]
    for order in (gains, gains[::-1]):
        with pytest.raises(SimulationError, match="gain too large"):
            simulate([law.with_gains(g) for g in order], np.tile(TABLE1.q_initial, (4, 1)), TABLE1.dq_initial, 2.0,
                     on_failure="record")

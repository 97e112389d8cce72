"""A careless user's law: what it returns, what it writes and what it reads is checked, on the scipy
path (a Python function) and in the compiled integrator (a function compiled with numba) alike.

Each test reproduces a fault found by trying the library as a new user would; on the code before
these checks the first one hung inside scipy's step, the non-finite outputs were reported as "the
step size fell below 10 ulp of t", the in-place write gave a silently different run and the read
past the array returned whatever lay in memory.
"""
import pickle
import subprocess
import sys
import textwrap
import time

import numba
import numpy as np
import pytest

from omnitrack import (BoundedController, HarmonicReference, RobotParameters, SimulationError, lawkit,
                       simulate)
from omnitrack.digital import simulate_sampled
from section4 import SETUPS

P = RobotParameters.paper()
PAR = P.kernel_vector()
TABLE1 = SETUPS["fig5-7"]
REF0 = HarmonicReference.paper().evaluate(0.0)


def pd_law(t, q, dq, ref):
    """The feedforward (3.2) and a PD term on the error, as wheel inputs (it tracks)."""
    q0, dq0, ddq0 = ref
    f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
    e, de = q - q0, dq - dq0
    return np.array(lawkit.wheel_inputs(q[2], f[0] - 30.0 * e[0] - 10.0 * de[0], f[1] - 30.0 * e[1] - 10.0 * de[1],
                                        f[2] - 30.0 * e[2] - 10.0 * de[2], PAR))


def pd_law_that_writes(t, q, dq, ref):
    """The same law, but it zeroes q[0] first: before, the write reached the integrator's state
    (ISI 751,300 against 800,898 for the law without it)."""
    q[0] = 0.0
    return pd_law(t, q, dq, ref)


def nan_from_one_second(t, q, dq, ref):
    return np.array([np.nan if t > 1.0 else 0.0, 0.0, 0.0])


def inf_from_one_second(t, q, dq, ref):
    return np.array([0.0, -np.inf if t > 1.0 else 0.0, 0.0])


@numba.njit
def nan_from_one_second_compiled(t, q, dq, ref):
    return np.array([np.nan if t > 1.0 else 0.0, 0.0, 0.0])


@numba.njit
def reads_past_q(t, q, dq, ref):
    return np.array([q[5], 0.0, 0.0])


@numba.njit
def writes_q_compiled(t, q, dq, ref):
    q[0] = 0.0
    return np.zeros(3)


pd_compiled = numba.njit(pd_law)


def test_a_law_that_returns_nan_at_t0_fails_at_once_instead_of_hanging():
    """In a fresh process (so that a hang cannot stop the suite): a Python law returning NaN at
    t = 0 ends with a SimulationError naming the law, t, q, dq and U, well under a second after the
    call (before, scipy's step looped for ever, and max_steps=100 did not stop it)."""
    script = textwrap.dedent("""
        import time, numpy as np
        from omnitrack import simulate, SimulationError
        def nan_law(t, q, dq, ref):
            return np.array([np.nan, 0.0, 0.0])
        start = time.perf_counter()
        try:
            simulate(nan_law, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 20.0, max_steps=100)
        except SimulationError as exc:
            print(f"{time.perf_counter() - start:.3f}", exc)
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    seconds, message = done.stdout.split(" ", 1)
    assert float(seconds) < 0.5
    assert "the control law `nan_law` returned U = [nan, 0.0, 0.0] at t = 0 s" in message
    assert "q = [1.0, 1.0, 0.0], dq = [0.0, 0.0, 0.0]" in message


@pytest.mark.parametrize("law", [nan_from_one_second, inf_from_one_second, nan_from_one_second_compiled],
                         ids=["python-nan", "python-inf", "compiled-nan"])
def test_a_non_finite_output_later_stops_the_run_and_names_the_law(law):
    """A law whose output turns non-finite after 1 s: the run stops there with the law's name, the
    time and what it returned, not 'the step size fell below 10 ulp of t'."""
    name = law.__name__ if not hasattr(law, "py_func") else law.py_func.__name__
    start = time.perf_counter()
    with pytest.raises(SimulationError, match=rf"the control law `{name}` returned U = \[.*(nan|inf).*\] at t = 1\.0"):
        simulate(law, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 20.0)
    assert time.perf_counter() - start < 30.0  # a compiled law compiles its integrator first


@pytest.mark.parametrize("law", [nan_from_one_second, nan_from_one_second_compiled], ids=["python", "compiled"])
def test_a_non_finite_output_in_a_recorded_batch_fails_those_runs_only_with_their_status(law):
    """Under on_failure="record" the law's failure is a status of its own with its message; the
    indices of the failed runs are NaN and nothing of a failed run reads as ok."""
    batch = simulate(law, np.array([[1.0, 1.0, 0.0], [2.0, 2.0, 0.0]]), (0.0, 0.0, 0.0), 5.0, on_failure="record")
    assert batch.status.tolist() == [5, 5]
    assert all(m.startswith("the control law returned non-finite inputs (NaN or inf) at t = 1.0") for m in batch.messages)
    assert np.isnan(batch.isi).all() and not batch.ok.any()


def test_a_law_that_raises_mid_run_is_reported_with_its_exception_as_the_cause():
    def breaks(t, q, dq, ref):
        if t > 0.5:
            raise ZeroDivisionError("no gain left")
        return pd_law(t, q, dq, ref)

    with pytest.raises(SimulationError, match=r"the control law `breaks` raised ZeroDivisionError: no gain left "
                                              r"at t = 0\.5") as info:
        simulate(breaks, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 2.0)
    assert isinstance(info.value.__cause__, ZeroDivisionError)


@pytest.mark.parametrize("law", [pd_law_that_writes, writes_q_compiled], ids=["python", "compiled"])
def test_a_law_that_writes_into_its_arguments_is_refused_before_any_work(law):
    """The arrays a law receives are read-only (a Python law), and a compiled law is run once as
    plain Python on read-only arrays first: the write is refused with the law's name."""
    with pytest.raises(ValueError, match="must not modify its arguments q, dq or ref"):
        simulate(law, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 2.0)


def test_a_compiled_law_cannot_reach_the_integrators_state_with_a_write_the_precheck_does_not_see():
    """Where the plain-Python run before the integration cannot see a write (here: it happens only
    after 1 s), the compiled law writes into copies: the run equals the same law without the write,
    bit for bit."""
    @numba.njit
    def writes_late(t, q, dq, ref):
        u = pd_compiled(t, q, dq, ref)
        if t > 1.0:
            q[0] = 0.0
            dq[1] = 0.0
        return u

    a = simulate(writes_late, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 5.0, n_points=11)
    b = simulate(pd_compiled, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 5.0, n_points=11)
    assert a.isi.hex() == b.isi.hex() and np.array_equal(a.q, b.q) and np.array_equal(a.U, b.U)


def test_a_compiled_law_that_reads_past_its_arrays_is_refused():
    with pytest.raises(ValueError, match=r"`controller` reads_past_q reads past its arrays"):
        simulate(reads_past_q, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 2.0)


def away(t, q, dq, ref):
    """Positive feedback on the position error (the heading held): the robot leaves exponentially."""
    q0, dq0, ddq0 = ref
    f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
    return np.array(lawkit.wheel_inputs(q[2], f[0] + 500.0 * (q[0] - q0[0]), f[1] + 500.0 * (q[1] - q0[1]),
                                        f[2] - 50.0 * (q[2] - q0[2]) - 20.0 * (dq[2] - dq0[2]), PAR))


def test_a_python_law_that_drives_the_robot_past_the_bound_fails_with_the_blow_up_status_in_seconds():
    """Both paths stop at the same bound with the same status, within a step of the same time (the
    Python law in seconds; before, such runs were tried only with the bound lowered in the test)."""
    ends = {}
    for key, law in (("compiled", numba.njit(away)), ("python", away)):
        start = time.perf_counter()
        with pytest.raises(SimulationError, match=r"blow-up bound `blowup` in magnitude at t = (\S+) s") as info:
            simulate(law, REF0[0] + 1.0, REF0[1], 600.0, n_points=0, blowup=1e3)
        ends[key] = float(info.value.args[0].split("at t = ")[1].split(" s")[0])
        if key == "python":
            assert time.perf_counter() - start < 10.0
    # the compiled integrator reports the end of the step that passed the bound, the scipy path
    # the crossing on that step's dense output: within a step of each other
    assert ends["python"] <= ends["compiled"] and ends["python"] == pytest.approx(ends["compiled"], rel=1e-2)


def test_a_python_law_has_a_step_limit_of_its_own_so_a_runaway_ends_in_seconds(monkeypatch):
    """A law that spins the robot ever faster shrinks the steps without leaving any bound: in scipy's
    DOP853 a Python law's steps cost a millisecond, so its default limit is DEFAULT_MAX_STEPS_SCIPY
    (10,000 steps) and the message says which default ended the run and what to do. Here the
    default is lowered so that the test takes a moment; an explicit max_steps is honoured as given."""
    import omnitrack.simulation as simulation

    def spins_up(t, q, dq, ref):
        return np.array([0.0, 0.0, 0.0]) + 200.0 * (q[2] - ref[0][2])

    assert simulation.DEFAULT_MAX_STEPS_SCIPY == 10_000
    monkeypatch.setattr(simulation, "DEFAULT_MAX_STEPS_SCIPY", 300)
    with pytest.raises(SimulationError, match=r"the step limit `max_steps` was reached at t = .* \(300 steps, the "
                                              r"default of scipy DOP853; a Python law's steps are slow: compile it"):
        simulate(spins_up, REF0[0], REF0[1] + 1.0, 600.0, n_points=0)
    with pytest.raises(SimulationError, match=r"the step limit `max_steps` was reached at t = \S+ s\.$"):
        simulate(spins_up, REF0[0], REF0[1] + 1.0, 600.0, n_points=0, max_steps=400)


@pytest.mark.parametrize("law", [pd_law, pd_compiled], ids=["python", "compiled"])
def test_results_of_a_law_are_values_that_pickle_with_their_inputs(law):
    """A result of a law pickles before its inputs were read (before: "Can't pickle local object
    'simulate.<locals>.controls'") and compares equal after the round trip, inputs included."""
    run = simulate(law, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 2.0, n_points=21)
    back = pickle.loads(pickle.dumps(run))
    assert back == run and np.array_equal(back.U, run.U)


def test_every_result_pickles_and_compares_equal_after_the_round_trip():
    ctrl = BoundedController((32.0, 32.0, 1.5))
    single = simulate(ctrl, TABLE1.q_initial, TABLE1.dq_initial, 2.0, n_points=21)
    batch = simulate(ctrl, np.array([TABLE1.q_initial, REF0[0]]), TABLE1.dq_initial, 2.0, n_points=5,
                     on_failure="record")
    sampled = simulate_sampled(ctrl, TABLE1.q_initial, TABLE1.dq_initial, 1.0, rate=100.0)
    for result in (single, batch, sampled):
        back = pickle.loads(pickle.dumps(result))
        assert back == result
    other = simulate(ctrl, TABLE1.q_initial, TABLE1.dq_initial, 2.0, n_points=21, rtol=1e-8)
    assert other != single  # equality is not identity of everything: a changed run differs


def test_a_sampled_run_reads_as_every_other_result():
    run = simulate_sampled(BoundedController((32.0, 32.0, 1.5)), TABLE1.q_initial, TABLE1.dq_initial, 1.0,
                           rate=100.0)
    assert np.array_equal(run.e_final, run.e[-1]) and np.array_equal(run.q_final, run.q[-1])
    frame = run.to_frame()
    assert frame.shape == (101, 28) and np.isnan(frame["U1"].iloc[-1]) and frame["U1"].iloc[0] == run.U[0, 0]
    summary = run.summary()
    assert summary["isi"] == run.isi and summary["rate"] == 100.0 and summary["e_final"] == run.e_final.tolist()


@pytest.mark.parametrize("options, argument", [
    (dict(n_points=100_000_000), "`n_points` = 100,000,000 output times"),
    (dict(t_eval=np.linspace(0.0, 1.0, 20_000), memory_share=1e-6), "`t_eval` of 20,000 output times"),
])
def test_an_output_grid_too_large_for_the_machine_is_refused_before_it_is_allocated(options, argument):
    """Before: 10^8 output times used 23 GB and were killed by the kernel's out-of-memory killer."""
    start = time.perf_counter()
    with pytest.raises(ValueError, match=rf"{argument} would need about [0-9.]+ GiB of memory, more than "
                                         r"`memory_share` = "):
        simulate(BoundedController((32.0, 32.0, 1.5)), TABLE1.q_initial, TABLE1.dq_initial, 1.0, **options)
    assert time.perf_counter() - start < 1.0


def test_a_batch_grid_counts_every_run_and_the_share_is_checked():
    with pytest.raises(ValueError, match=r"`n_points` = 10,000 output times for 100,000 runs would need about"):
        simulate(BoundedController((32.0, 32.0, 1.5)), np.zeros((100_000, 3)), (0.0, 0.0, 0.0), 1.0, n_points=10_000)
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="`memory_share` must"):
            simulate(BoundedController((32.0, 32.0, 1.5)), TABLE1.q_initial, TABLE1.dq_initial, 1.0, memory_share=bad)


# ----------------------------------------------------------------------------- found by the outside review
def test_a_law_that_returns_complex_inputs_is_refused_not_truncated():
    """Before: numpy dropped the imaginary part with a ComplexWarning and the run said ok."""
    with pytest.raises(TypeError, match="must return real wheel inputs, got the complex"):
        simulate(lambda t, q, dq, ref: np.zeros(3) + 1j, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 1.0)


def test_a_result_of_a_law_that_cannot_be_pickled_says_why():
    run = simulate(lambda t, q, dq, ref: pd_law(t, q, dq, ref), (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 1.0, n_points=3)
    with pytest.raises(pickle.PicklingError, match=r"the control law `<lambda>` cannot be pickled .*define it with def"):
        pickle.dumps(run)


def test_a_compiled_law_that_raises_mid_run_is_reported_as_the_laws_failure():
    """numba raises the law's exception out of the compiled integrator without a time: it becomes a
    SimulationError naming the law, with the exception as its cause (before: a bare ValueError)."""
    @numba.njit
    def raises_late(t, q, dq, ref):
        if t > 0.5:
            raise ValueError("boom")
        return np.zeros(3)

    with pytest.raises(SimulationError, match=r"the control law `raises_late` raised ValueError: boom during the run") as info:
        simulate(raises_late, (1.0, 1.0, 0.0), (0.0, 0.0, 0.0), 2.0)
    assert isinstance(info.value.__cause__, ValueError)


@pytest.mark.parametrize("options, message", [
    (dict(rtol=10.0), r"`rtol` must be below 1"),
    (dict(max_step=1e-9), r"`max_step` = 1e-09 s needs at least 2e\+09 steps to reach `t_final` = 2 s, more than "
                          r"the step limit `max_steps` = 10,000,000"),
])
def test_settings_that_cannot_succeed_are_refused_before_any_work(options, message):
    """Before: rtol=10 blew up after 31 s and max_step=1e-9 reached the step limit after 44 s."""
    start = time.perf_counter()
    with pytest.raises(ValueError, match=message):
        simulate(BoundedController((32.0, 32.0, 1.5)), TABLE1.q_initial, TABLE1.dq_initial, 2.0, **options)
    assert time.perf_counter() - start < 1.0

"""Speed of omnitrack's simulator, measured as ratios against baselines run in the same process.

Run as a script (it is not a test, and pytest does not collect it)::

    .venv/bin/python benchmarks/bench_simulation.py           # full measurement
    .venv/bin/python benchmarks/bench_simulation.py --quick   # smoke run: fewer repetitions

Cases
-----
(a) single run, the Table 1 set-up: bounded controller (4.5), initial state (4.6), T = 120 s, at
    omnitrack's default tolerances. The baseline is the same closed loop written here from the
    formulas of (2.6), (3.16)-(3.17) with numpy matrices and ``np.linalg.solve`` (the right-hand
    side of ``plain_solve_ivp.py``, beside this script), integrated by
    ``scipy.integrate.solve_ivp(method="DOP853")`` at the same tolerances, with the ISI as an
    extra state. Both ISI values must agree to 1e-6 relative (a correctness cross-check).
    Ratio = baseline time / omnitrack time (best of N each); targets: at most 8 ms, and >= 4x.
(b) batch: 1,000 seeded random initial conditions, T = 50 s, rtol = atol = 1e-8, through one
    ``omnitrack.simulate`` call with q_initial of shape (1000, 3). Reported as ms per trajectory
    (target <= 0.6 ms on a 2-core machine); the ratio is the per-trajectory time of a loop of
    single ``simulate`` calls on the first 20 initial conditions over that of the batch.

(c) laws, Table 1's set-up: the built-in bounded controller against the same law written by a
    user with :mod:`omnitrack.lawkit` and compiled with ``numba.njit`` (target: within 2x the
    built-in's time, ISI equal to 1e-9; the table shows both), and against it as a plain Python
    function (scipy's DOP853; no target, shown for scale).
(d) references: the bounded controller on the paper's ellipse (4.2) against a figure-eight
    ``(20 sin t, 10 sin 2t)`` with the heading turning at 2 rad/s, as a HarmonicReference, as a
    SampledReference (every 10 ms) and as a CallableReference (scipy's DOP853), T = 120 s.
    Target: the sampled figure-eight within 3x the ellipse's time.
(f) growth, only with ``--growth``: the batch of (b) at 10^3, 10^4 and 10^5 runs (fresh seeded
    initial conditions), time per run and the peak resident memory the call adds per run, each size
    in a fresh process (so that one size's memory does not hide the next one's).
(g) the atlas chapter, only with ``--atlas``: ``book/11_atlas.ipynb`` (40,000 runs, and about
    2,000 more in its later sections) executed by ``jupyter nbconvert --execute`` in a fresh
    process, into a temporary directory; target: at most 40 s.
(e) start-up, each in fresh processes (best of 3): the first ``simulate`` of a process beyond
    ``import numba`` and beyond its own integration, and what of that numba itself costs on its
    first use of any cached function (a one-line cached function's first call); and the whole
    process, ``python -m omnitrack simulate`` on Table 1's set-up against
    ``benchmarks/plain_solve_ivp.py``, the same run written with numpy and ``solve_ivp``
    (target: at least 2x faster, imports included).
(h) a new compiled law's first ``simulate`` (T = 1 s, so that the integration, reported beside it,
    is negligible), for the law of (c) and the README's tanh law, each built by a factory here:
    in a fresh process (best of 3; one untimed process first keeps the package's cache warm),
    after ``import numba, omnitrack`` and one built-in ``simulate`` (both reported separately), and
    again with the law first called directly on the arguments the integrator hands it (float,
    strided arrays), which times its own compilation apart from the rest of the first ``simulate``;
    and in this process, the law defined anew (a second call of its factory, as a Jupyter cell
    run again does), best of 3. Targets: at most 1 s each.

Times are ``time.perf_counter`` wall clock, best of N repetitions (25 single runs, 7 batches),
numba compilation (or loading its cache) excluded and reported separately. On a shared machine
whose timings drift within minutes, the best of many short repetitions is the one least disturbed;
compare two versions by running this script for each in turn, several times. The script always
exits with status 0 unless a cross-check fails.
"""
from __future__ import annotations

import argparse
import math
import os
import pathlib
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np
from scipy.integrate import solve_ivp

import omnitrack
from omnitrack.simulation import DEFAULT_ATOL, DEFAULT_RTOL

GAMMA = (32.0, 32.0, 1.5)              # (4.5)
Q0 = (101.0, -98.0, -2.21)             # (4.6)
DQ0 = (25.0, -15.0, 20.0)
T_SINGLE = 120.0
T_BATCH = 50.0
TOL_BATCH = 1e-8
SINGLE_TARGET = 4.0                    # baseline / omnitrack >= 4
SINGLE_TARGET_MS = 8.0                 # and at most 8 ms, output grid included
BATCH_TARGET_MS = 0.6                  # ms per trajectory <= 0.6
ATLAS_TARGET_S = 40.0                  # the atlas chapter's execution
N_LOOP = 20
LAW_TARGET = 2.0                       # compiled user law / built-in <= 2
LAW_ISI_TARGET = 1e-9                  # and its ISI relative to the built-in's
FIRST_LAW_TARGET = 1.0                 # s, a new law's first simulate in a fresh process
REDEFINED_LAW_TARGET = 1.0             # s, and of a law defined anew in the same process
T_FIRST = 1.0                          # the horizon of a law's first simulate
REFERENCE_TARGET = 3.0                 # sampled figure-eight / ellipse <= 3
STARTUP_TARGET = 0.3                   # s beyond import numba and the integration
PROCESS_TARGET = 2.0                   # plain script / CLI >= 2
HERE = pathlib.Path(__file__).resolve().parent
CLI = ["-m", "omnitrack", "simulate", "--controller", "bounded", "--gamma", "32,32,1.5",
       "--q-initial", "101,-98,-2.21", "--dq-initial", "25,-15,20", "--t-final", "120", "--json"]


# --------------------------------------------------------------------------- the baseline
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import plain_solve_ivp as plain  # noqa: E402 - the plain script beside this one is the baseline


def run_baseline(params, rtol, atol):
    """Table 1's run by ``benchmarks/plain_solve_ivp.py``'s right-hand side (numpy matrices and
    ``np.linalg.solve``) in ``solve_ivp(method="DOP853")``; its typed-in parameters must be (4.1)."""
    typed = [plain.M, plain.M2, plain.IS, plain.M0D, plain.ALPHA, plain.H, plain.A]
    if not np.allclose(typed, params.kernel_vector(), rtol=1e-12, atol=0.0):
        raise RuntimeError(f"plain_solve_ivp.py's parameters {typed} are not (4.1): {params.kernel_vector().tolist()}")
    y0 = np.concatenate([Q0, DQ0, [0.0]])
    sol = solve_ivp(plain.rhs, (0.0, T_SINGLE), y0, method="DOP853", rtol=rtol, atol=atol)
    if sol.status != 0:
        raise RuntimeError(f"baseline integration failed: {sol.message}")
    return sol


def best_of(n, function):
    """Best wall-clock time of ``n`` calls of ``function`` and the last result."""
    best = math.inf
    result = None
    for _ in range(n):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


# --------------------------------------------------------------------------- initial conditions
def batch_initial_conditions(n: int, seed: int = 2020):
    """``n`` seeded initial states around the reference at t = 0.

    Positions 2-100 m from ``q0(0)`` in a random direction, headings over four turns either way,
    translational speeds up to 20 m/s in a random direction, angular rates in [-20, 20] rad/s.
    """
    rng = np.random.default_rng(seed)
    ref_q, _, _ = omnitrack.HarmonicReference.paper().evaluate(0.0)
    distance = rng.uniform(2.0, 100.0, n)
    direction = rng.uniform(0.0, 2.0 * np.pi, n)
    speed = rng.uniform(0.0, 20.0, n)
    heading = rng.uniform(0.0, 2.0 * np.pi, n)
    q_initial = np.column_stack([ref_q[0] + distance * np.cos(direction),
                          ref_q[1] + distance * np.sin(direction),
                          rng.uniform(-8.0 * np.pi, 8.0 * np.pi, n)])
    dq_initial = np.column_stack([speed * np.cos(heading), speed * np.sin(heading),
                           rng.uniform(-20.0, 20.0, n)])
    return q_initial, dq_initial


# --------------------------------------------------------------------------- laws, references
def user_laws(params):
    """The bounded controller (3.16)-(3.17) as a user writes it: compiled with lawkit, and in Python."""
    import numba
    from omnitrack import lawkit

    par = params.kernel_vector()
    gamma = np.asarray(GAMMA)

    def python_law(t, q, dq, ref):
        q0, dq0, ddq0 = ref
        f = lawkit.feedforward(q[2], q0, dq0, ddq0, par)
        return lawkit.wheel_inputs(q[2], f[0] - gamma[0] * math.atan(q[0] - q0[0]),
                                   f[1] - gamma[1] * math.atan(q[1] - q0[1]),
                                   f[2] - gamma[2] * math.atan(q[2] - q0[2]), par)

    return numba.njit(python_law), python_law


def tanh_law(params):
    """The README's compiled law: the bounded controller with tanh in place of arctan, with lawkit."""
    import numba
    from omnitrack import lawkit

    par = params.kernel_vector()
    gamma = np.asarray(GAMMA)

    @numba.njit
    def tanh_compiled(t, q, dq, ref):
        q0, dq0, ddq0 = ref
        f = lawkit.feedforward(q[2], q0, dq0, ddq0, par)
        return lawkit.wheel_inputs(q[2], f[0] - gamma[0] * np.tanh(q[0] - q0[0]),
                                   f[1] - gamma[1] * np.tanh(q[1] - q0[1]),
                                   f[2] - gamma[2] * np.tanh(q[2] - q0[2]), par)

    return tanh_compiled


#: The compiled laws of case (h), each a factory ``params -> law`` that defines it anew when called.
LAWS = {"bounded": lambda params: user_laws(params)[0], "tanh": tanh_law}


def figure_eight(t):
    """``(20 sin t, 10 sin 2t, pi/4 + 2t)`` and its two derivatives (floats or arrays)."""
    return ((20.0 * np.sin(t), 10.0 * np.sin(2.0 * t), math.pi / 4 + 2.0 * t),
            (20.0 * np.cos(t), 20.0 * np.cos(2.0 * t), 2.0 + 0.0 * t),
            (-20.0 * np.sin(t), -40.0 * np.sin(2.0 * t), 0.0 * t))


def figure_eight_references():
    harmonic = omnitrack.HarmonicReference(offset=(0.0, 0.0, math.pi / 4), rate=(0.0, 0.0, 2.0),
                                           amplitude=(20.0, 10.0, 0.0), frequency=(1.0, 2.0, 0.0),
                                           phase=(-math.pi / 2, -math.pi / 2, 0.0))
    sampled = omnitrack.SampledReference.from_function(figure_eight, T_SINGLE, step=0.01)
    return harmonic, sampled, omnitrack.CallableReference(lambda t: figure_eight(float(t)))


# --------------------------------------------------------------------------- start-up
FIRST_CALL = textwrap.dedent("""
    import sys, time
    t0 = time.perf_counter()
    import numba
    t1 = time.perf_counter()
    import omnitrack
    c = omnitrack.BoundedController((32.0, 32.0, 1.5))
    omnitrack.simulate(c, (101.0, -98.0, -2.21), (25.0, -15.0, 20.0), 120.0)
    t2 = time.perf_counter()
    omnitrack.simulate(c, (101.0, -98.0, -2.21), (25.0, -15.0, 20.0), 120.0)
    t3 = time.perf_counter()
    print(t1 - t0, t2 - t1, t3 - t2)
""")
NUMBA_FIRST_USE = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[1])
    import numba
    t0 = time.perf_counter()
    import tiny
    tiny.one(1.0)
    print(time.perf_counter() - t0)
""")


def _python(code, *args, env=None):
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, check=True, env=env)
    return [float(v) for v in out.stdout.split()]


def _wall(command):
    start = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, cwd=HERE.parent)
    return time.perf_counter() - start


def start_up(reps):
    """(import numba, first simulate beyond it, one integration, numba's own first use), best of ``reps``."""
    firsts = [_python(FIRST_CALL) for _ in range(reps)]
    best = min(firsts, key=lambda r: r[1] - r[2])
    with tempfile.TemporaryDirectory() as folder:
        pathlib.Path(folder, "tiny.py").write_text("import numba\n@numba.njit(cache=True)\n"
                                                   "def one(x):\n    return x + 1.0\n")
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(folder, "cache"))
        _python(NUMBA_FIRST_USE, folder, env=env)  # compiles and caches
        numba_first = min(_python(NUMBA_FIRST_USE, folder, env=env)[0] for _ in range(reps))
    return best[0], best[1] - best[2], best[2], numba_first


def whole_process(reps, python=sys.executable):
    """Best wall times of the CLI and of the plain script under ``python``, alternated, ``reps`` each."""
    cli, plain = [], []
    for _ in range(reps):
        cli.append(_wall([python, *CLI]))
        plain.append(_wall([python, str(HERE / "plain_solve_ivp.py")]))
    return min(cli), min(plain)


# --------------------------------------------------------------------------- a new law's first call
# argv: this folder, the law's name in LAWS, 1 to call the law directly before simulate (else 0).
# Prints: import numba and omnitrack, the built-in's first simulate, the law's definition and direct
# first call, its first simulate, its second (the integration), numba's compile time of the law
# (its metadata's "timers", not a documented key: NaN without it) and the law's compiled signatures.
LAW_FIRST_CALL = textwrap.dedent("""
    import sys, time
    sys.path.insert(0, sys.argv[1])
    t0 = time.perf_counter()
    import numba, omnitrack
    t1 = time.perf_counter()
    omnitrack.simulate(omnitrack.BoundedController((32.0, 32.0, 1.5)), (101.0, -98.0, -2.21), (25.0, -15.0, 20.0), 1.0)
    t2 = time.perf_counter()
    import numpy as np
    from bench_simulation import DQ0, LAWS, Q0, T_FIRST
    params = omnitrack.RobotParameters.paper()
    t3 = time.perf_counter()
    law = LAWS[sys.argv[2]](params)
    if sys.argv[3] == "1":
        a = np.zeros(6)[::2]  # as the integrator hands them over: strided (numba's layout "A")
        law(0.0, a, a, (a, a, a))
    t4 = time.perf_counter()
    omnitrack.simulate(law, Q0, DQ0, T_FIRST, params=params)
    t5 = time.perf_counter()
    omnitrack.simulate(law, Q0, DQ0, T_FIRST, params=params)
    t6 = time.perf_counter()
    timers = law.get_metadata(law.signatures[0]).get("timers", {})
    print(t1 - t0, t2 - t1, t4 - t3, t5 - t4, t6 - t5, timers.get("compiler_lock", float("nan")), len(law.signatures))
""")


def law_first_calls(reps):
    """Per (law, direct call first): the numbers of ``LAW_FIRST_CALL`` in the fresh process, of
    ``reps`` alternated ones, whose law cost least (definition, direct call and first simulate)."""
    _python(LAW_FIRST_CALL, str(HERE), "bounded", "0")  # untimed: the package's cache is warm
    runs = {}
    for _ in range(reps):
        for name in LAWS:
            for direct in ("0", "1"):
                runs.setdefault((name, direct), []).append(_python(LAW_FIRST_CALL, str(HERE), name, direct))
    return {key: min(found, key=lambda r: r[2] + r[3]) for key, found in runs.items()}


def law_redefinitions(params, reps):
    """Per law: the best of ``reps`` first simulate calls (T_FIRST) of the law defined anew in this
    process (its factory called again; one untimed definition first), its definition included."""
    best = {}
    for name, factory in LAWS.items():
        omnitrack.simulate(factory(params), Q0, DQ0, T_FIRST, params=params)
        best[name], _ = best_of(reps, lambda factory=factory: omnitrack.simulate(factory(params), Q0, DQ0, T_FIRST,
                                                                                  params=params))
    return best


# --------------------------------------------------------------------------- the cases
GROWTH = textwrap.dedent("""
    import resource, sys, time
    sys.path.insert(0, sys.argv[2])
    import omnitrack
    from bench_simulation import batch_initial_conditions
    n = int(sys.argv[1])
    c = omnitrack.BoundedController((32.0, 32.0, 1.5))
    q0s, dq0s = batch_initial_conditions(n, seed=7)
    omnitrack.simulate(c, q0s[:2], dq0s[:2], 1.0, rtol=1e-8, atol=1e-8)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    res = omnitrack.simulate(c, q0s, dq0s, 50.0, rtol=1e-8, atol=1e-8, on_failure="record")
    elapsed = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(elapsed / n, (after - before) * 1024.0 / n, int(res.ok.sum()))
""")


def atlas_chapter() -> float:
    """Wall time (s) of executing the atlas chapter in a fresh process (kernel start included)."""
    notebook = HERE.parent / "book" / "11_atlas.ipynb"
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "jupyter", "nbconvert", "--to", "notebook", "--execute",
                        "--ExecutePreprocessor.timeout=1800", "--output-dir", out, str(notebook)],
                       check=True, capture_output=True, cwd=notebook.parent)
        return time.perf_counter() - start


def growth(sizes=(1_000, 10_000, 100_000)):
    """Time (s) and added peak memory (bytes) per run of a batch of each size, fresh processes."""
    rows = []
    for n in sizes:
        per_run, memory, ok = _python(GROWTH, str(n), str(HERE))
        rows.append((n, per_run, memory, int(ok)))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: fewer repetitions, 200 batch trajectories")
    parser.add_argument("--growth", action="store_true",
                        help="only case (f): batches of 10^3, 10^4 and 10^5 runs (a few minutes)")
    parser.add_argument("--atlas", action="store_true",
                        help="only case (g): execute the atlas chapter in a fresh process (about a minute)")
    parser.add_argument("--python", metavar="PATH", default=sys.executable,
                        help="the interpreter of the whole-process comparison (e), e.g. one of an "
                             "environment with omnitrack's core dependencies only")
    args = parser.parse_args(argv)
    if args.atlas:
        seconds = atlas_chapter()
        print(f"(g) book/11_atlas.ipynb executed in {seconds:.1f} s (target <= {ATLAS_TARGET_S:g} s): "
              + ("PASS" if seconds <= ATLAS_TARGET_S else "FAIL") + f"; numba threads {_numba_threads()}")
        return 0
    if args.growth:
        print("(f) growth: the batch of (b) (T = 50 s, rtol = atol = 1e-8) in fresh processes")
        print(f"{'runs':>8}  {'time per run':>12}  {'added peak memory per run':>26}  ok")
        rows = growth()
        for n, per_run, memory, ok in rows:
            print(f"{n:>8}  {per_run * 1e3:9.3f} ms  {memory / 1024:23.2f} KiB  {ok}")
        n, per_run, _, _ = rows[-1]
        print(f"at {per_run * 1e3:.3f} ms per run, 10^6 runs would take about {per_run * 1e6 / 60:.0f} min "
              f"on this machine ({_numba_threads()} threads)")
        return 0
    reps_omni, reps_base, reps_batch = (3, 1, 1) if args.quick else (25, 3, 7)
    n_batch = 200 if args.quick else 1000

    params = omnitrack.RobotParameters.paper()
    controller = omnitrack.BoundedController(GAMMA)
    from omnitrack import _compiled
    cached = any(pathlib.Path(_compiled._FOLDER).rglob("_compiled.integrate_one-*.nbi"))

    def single():
        return omnitrack.simulate(controller, Q0, DQ0, T_SINGLE, params=params,
                                  rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL)

    print(f"omnitrack {omnitrack.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}")
    print("warming up (numba " + ("cache load" if cached else "compilation") + ") ...", flush=True)
    start = time.perf_counter()
    single()
    first_call = time.perf_counter() - start

    # (a) single run against the numpy/scipy baseline
    t_omni, res = best_of(reps_omni, single)
    one_off = max(first_call - t_omni, 0.0)
    print(f"(a) omnitrack: {t_omni * 1e3:.1f} ms; baseline (numpy + solve_ivp DOP853) ...", flush=True)
    t_base, sol = best_of(reps_base, lambda: run_baseline(params, DEFAULT_RTOL, DEFAULT_ATOL))
    isi_base = float(sol.y[6, -1])
    rel = abs(isi_base - res.isi) / abs(res.isi)
    assert rel < 1e-6, (f"ISI of the baseline ({isi_base!r}) and of omnitrack ({res.isi!r}) differ by "
                        f"{rel:.2e} relative (> 1e-6): the two implementations disagree")
    dq_final = float(np.max(np.abs(sol.y[:6, -1] - np.concatenate([res.q_final, res.dq_final]))))
    ratio_single = t_base / t_omni

    # (b) batch of random initial conditions
    q0s, dq0s = batch_initial_conditions(n_batch)

    def batch():
        return omnitrack.simulate(controller, q0s, dq0s, T_BATCH, params=params,
                                  rtol=TOL_BATCH, atol=TOL_BATCH, on_failure="record")

    omnitrack.simulate(controller, q0s[:2], dq0s[:2], 1.0, rtol=TOL_BATCH, atol=TOL_BATCH)  # warm-up
    print(f"(b) batch of {n_batch} ...", flush=True)
    t_batch, bres = best_of(reps_batch, batch)
    per_batch = t_batch / n_batch

    def loop():
        # n_points=0: no output grid, as in the batch (which computes none by default).
        return [omnitrack.simulate(controller, q0s[k], dq0s[k], T_BATCH, params=params,
                                   rtol=TOL_BATCH, atol=TOL_BATCH, n_points=0) for k in range(N_LOOP)]

    t_loop, singles = best_of(reps_batch, loop)
    per_loop = t_loop / N_LOOP
    for k, r in enumerate(singles):
        assert r.isi == bres.isi[k] or abs(r.isi - bres.isi[k]) <= 1e-12 * abs(r.isi), (
            f"run {k}: batch ISI {bres.isi[k]!r} differs from the single run's {r.isi!r}")
    ratio_batch = per_loop / per_batch

    # (c) laws
    compiled_law, python_law = user_laws(params)
    omnitrack.simulate(compiled_law, Q0, DQ0, 1.0)  # compiles the integrator for this law
    print("(c) laws: built-in, compiled user law, Python user law ...", flush=True)
    t_law, res_law = best_of(reps_omni, lambda: omnitrack.simulate(compiled_law, Q0, DQ0, T_SINGLE, params=params))
    t_py, res_py = best_of(1, lambda: omnitrack.simulate(python_law, Q0, DQ0, T_SINGLE, params=params))
    law_rel = abs(res_law.isi / res.isi - 1)
    assert law_rel < 1e-9, f"compiled law ISI {res_law.isi!r} differs from the built-in's {res.isi!r} by {law_rel:.1e}"
    py_rel = abs(res_py.isi / res.isi - 1)
    assert py_rel < 1e-8, f"Python law ISI {res_py.isi!r} differs from the built-in's {res.isi!r} by {py_rel:.1e}"
    ratio_law = t_law / t_omni

    # (d) references
    harmonic, sampled, callable_ref = figure_eight_references()
    print("(d) references: ellipse, figure-eight harmonic / sampled / callable ...", flush=True)
    t_harm, res_harm = best_of(reps_omni, lambda: omnitrack.simulate(controller, Q0, DQ0, T_SINGLE, reference=harmonic))
    t_samp, res_samp = best_of(reps_omni, lambda: omnitrack.simulate(controller, Q0, DQ0, T_SINGLE, reference=sampled))
    t_call, res_call = best_of(1, lambda: omnitrack.simulate(controller, Q0, DQ0, T_SINGLE, reference=callable_ref))
    samp_rel = abs(res_samp.isi / res_harm.isi - 1)
    assert samp_rel < 1e-7, f"sampled figure-eight ISI differs from the harmonic one's by {samp_rel:.1e}"
    ratio_ref = t_samp / t_omni

    # (e) start-up and the whole process
    print("(e) start-up in fresh processes ...", flush=True)
    reps_proc = 2 if args.quick else 3
    t_numba_import, first_excess, first_run, numba_first = start_up(reps_proc)
    t_cli, t_plain = whole_process(reps_proc, args.python)
    ratio_process = t_plain / t_cli

    # (h) a new law's first simulate
    print("(h) a new law's first simulate: fresh processes, redefinitions ...", flush=True)
    reps_first = 1 if args.quick else 3
    firsts = law_first_calls(reps_first)
    redefined = law_redefinitions(params, reps_first)

    # report
    rows = [
        ("(a) single, Table 1, T=120 s", f"{t_omni * 1e3:9.2f} ms", f"{ratio_single:8.1f}x",
         f"<= {SINGLE_TARGET_MS:g} ms, >= {SINGLE_TARGET:g}x (baseline/omnitrack)",
         t_omni * 1e3 <= SINGLE_TARGET_MS and ratio_single >= SINGLE_TARGET),
        (f"(b) batch {n_batch}, T=50 s, tol 1e-8", f"{per_batch * 1e3:9.3f} ms/traj",
         f"{ratio_batch:8.1f}x", f"<= {BATCH_TARGET_MS:g} ms/traj", per_batch * 1e3 <= BATCH_TARGET_MS),
        ("(c) compiled user law / built-in", f"{t_law * 1e3:9.2f} ms", f"{ratio_law:8.2f}x, ISI {law_rel:.0e}",
         f"<= {LAW_TARGET:g}x, ISI to {LAW_ISI_TARGET:g}", ratio_law <= LAW_TARGET and law_rel <= LAW_ISI_TARGET),
        ("(c) Python user law / built-in", f"{t_py * 1e3:9.0f} ms", f"{t_py / t_omni:8.0f}x", "(for scale)", None),
        ("(d) figure-eight, harmonic / ellipse", f"{t_harm * 1e3:9.2f} ms", f"{t_harm / t_omni:8.2f}x", "(for scale)", None),
        ("(d) figure-eight, sampled / ellipse", f"{t_samp * 1e3:9.2f} ms", f"{ratio_ref:8.2f}x",
         f"<= {REFERENCE_TARGET:g}x", ratio_ref <= REFERENCE_TARGET),
        ("(d) figure-eight, callable / ellipse", f"{t_call * 1e3:9.0f} ms", f"{t_call / t_omni:8.0f}x", "(for scale)", None),
        ("(e) first simulate beyond numba import", f"{first_excess:9.3f} s", "", f"<= {STARTUP_TARGET:g} s",
         first_excess <= STARTUP_TARGET),
        ("(e)   of which omnitrack's share", f"{first_excess - numba_first:9.3f} s", "", f"<= {STARTUP_TARGET:g} s",
         first_excess - numba_first <= STARTUP_TARGET),
        ("(e) whole process: plain script / CLI", f"{t_cli:9.2f} s", f"{ratio_process:8.2f}x",
         f">= {PROCESS_TARGET:g}x", ratio_process >= PROCESS_TARGET),
        *law_first_rows(firsts, redefined),
    ]
    print()
    header = ("case", "time", "ratio", "target", "result")
    widths = [max(len(header[i]), *(len(str(r[i])) for r in rows)) for i in range(4)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths + [6])))
    print("  ".join("-" * w for w in widths + [6]))
    for row in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(row[:4], widths)) + "  "
              + ("" if row[4] is None else "PASS" if row[4] else "FAIL"))
    print()
    print(f"(a) baseline {t_base:.3f} s (best of {reps_base}), omnitrack {t_omni * 1e3:.2f} ms "
          f"(best of {reps_omni}; default 2001-point output grid included); "
          f"tolerances rtol={DEFAULT_RTOL:g}, atol={DEFAULT_ATOL:g}")
    print(f"    ISI omnitrack {res.isi:.10e}, baseline {isi_base:.10e}, relative difference {rel:.1e}; "
          f"max |final state difference| {dq_final:.1e}")
    print(f"    steps: omnitrack {res.stats.nsteps} ({res.stats.nfev} evaluations), "
          f"baseline {sol.t.size - 1} ({sol.nfev} evaluations)")
    print(f"    one-off numba compile/cache load: {one_off:.2f} s (first call {first_call:.2f} s; "
          f"cache files {'present' if cached else 'absent'} before the run)")
    print(f"(b) batch {t_batch:.3f} s for {n_batch} (best of {reps_batch}), {int(bres.ok.sum())} ok, "
          f"mean {bres.nsteps.mean():.0f} steps/traj; loop of {N_LOOP} single calls {per_loop * 1e3:.2f} "
          f"ms/traj (mean {np.mean([r.stats.nsteps for r in singles]):.0f} steps/traj); "
          f"ratio = loop/batch per trajectory; numba threads {_numba_threads()}")
    print(f"(c) built-in {t_omni * 1e3:.2f} ms, compiled law {t_law * 1e3:.2f} ms (ISI differs by {law_rel:.1e}), "
          f"Python law {t_py:.2f} s (ISI differs by {py_rel:.1e}); Table 1, T = 120 s, 2001-point grid")
    print(f"(d) ellipse {t_omni * 1e3:.2f} ms; figure-eight: harmonic {t_harm * 1e3:.2f} ms, sampled every 10 ms "
          f"{t_samp * 1e3:.2f} ms (ISI differs from the harmonic's by {samp_rel:.1e}), callable {t_call:.2f} s")
    print(f"(e) fresh process: import numba {t_numba_import:.3f} s; first simulate {first_excess + first_run:.3f} s of "
          f"which its integration {first_run * 1e3:.1f} ms; numba's own first use of a cached function "
          f"{numba_first:.3f} s (its compiler target: registries, scipy.linalg, cffi); whole process: "
          f"CLI {t_cli:.2f} s, plain script {t_plain:.2f} s (best of {reps_proc}, {args.python})")
    print_law_first_calls(firsts, redefined, reps_first)
    return 0


def law_first_rows(firsts, redefined):
    """The table's rows of case (h), from :func:`law_first_calls` and :func:`law_redefinitions`."""
    rows = []
    for name in LAWS:
        first = firsts[name, "0"][2] + firsts[name, "0"][3]
        direct = firsts[name, "1"]
        compile_share = direct[2] / (direct[2] + direct[3])
        rows += [(f"(h) {name} law, first simulate, fresh process", f"{first:9.3f} s", "",
                  f"<= {FIRST_LAW_TARGET:g} s", first <= FIRST_LAW_TARGET),
                 ("(h)   of which its compilation (called first)", f"{direct[2]:9.3f} s", f"{compile_share:8.0%}",
                  "(for scale)", None),
                 (f"(h) {name} law, first simulate, redefined", f"{redefined[name]:9.3f} s", "",
                  f"<= {REDEFINED_LAW_TARGET:g} s", redefined[name] <= REDEFINED_LAW_TARGET)]
    return rows


def print_law_first_calls(firsts, redefined, reps):
    """The details of case (h)."""
    built_in = min(firsts.values(), key=lambda r: r[1])
    print(f"(h) fresh processes (best of {reps}): import numba and omnitrack {built_in[0]:.3f} s, the built-in's "
          f"first simulate (T = 1 s) {built_in[1]:.3f} s; then the law, T = {T_FIRST:g} s:")
    for name in LAWS:
        plain, direct = firsts[name, "0"], firsts[name, "1"]
        print(f"    {name}: first simulate {plain[2] + plain[3]:.3f} s (its integration, the second call, "
              f"{plain[4] * 1e3:.1f} ms; numba's own record of the law's compilation {plain[5]:.3f} s); "
              f"called directly first: the call {direct[2]:.3f} s, then the first simulate {direct[3]:.3f} s "
              f"(the rest: the adapter's compilation, the law integrator's cache load, the checks, the "
              f"integration); redefined in this process {redefined[name]:.3f} s")
        if direct[6] != 1:
            print(f"    {name}: the law was compiled for {direct[6]:.0f} signatures, not 1: simulate compiled it "
                  "again for other argument types, so its direct call did not time all of its compilation")


def _numba_threads() -> int:
    import numba
    return numba.get_num_threads()


if __name__ == "__main__":
    sys.exit(main())

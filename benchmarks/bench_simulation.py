"""Speed of omnitrack's simulator, measured as ratios against baselines run in the same process.

Run as a script (it is not a test, and pytest does not collect it)::

    .venv/bin/python benchmarks/bench_simulation.py           # full measurement
    .venv/bin/python benchmarks/bench_simulation.py --quick   # smoke run: fewer repetitions

Cases
-----
(a) single run, the Table 1 set-up: bounded controller (4.5), initial state (4.6), T = 120 s, at
    omnitrack's default tolerances. The baseline is the same closed loop written here from the
    formulas of (2.6), (3.16)-(3.17) with numpy matrices and ``np.linalg.solve``, integrated by
    ``scipy.integrate.solve_ivp(method="DOP853")`` at the same tolerances, with the ISI as an
    extra state. Both ISI values must agree to 1e-6 relative (a correctness cross-check).
    Ratio = baseline time / omnitrack time (best of N each); target >= 4x.
(b) batch: 1,000 seeded random initial conditions, T = 50 s, rtol = atol = 1e-8, through one
    ``omnitrack.simulate`` call with q_initial of shape (1000, 3). Reported as ms per trajectory
    (target <= 2 ms on a 2-core machine); the ratio is the per-trajectory time of a loop of
    single ``simulate`` calls on the first 20 initial conditions over that of the batch.

Times are ``time.perf_counter`` wall clock, best of N repetitions, numba compilation (or
loading its cache) excluded and reported separately. The script always exits with status 0
unless a cross-check fails.
"""
from __future__ import annotations

import argparse
import math
import pathlib
import sys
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
BATCH_TARGET_MS = 2.0                  # ms per trajectory <= 2
N_LOOP = 20


# --------------------------------------------------------------------------- the baseline
def baseline_rhs(params: omnitrack.RobotParameters, gamma):
    """Right-hand side of the closed loop (2.6) + (3.16)-(3.17), written out with numpy matrices.

    State ``y = (q, q', ISI)``; the reference is the ellipse (4.2),
    ``q0(t) = (1 + 20 cos t, 2 + 30 sin t, pi/4 + 10 t)``.
    """
    m, m2, Is, m0d, alpha, h, a = (params.m, params.m2, params.Is, params.m0d, params.alpha,
                                   params.h, params.a)
    gamma = np.asarray(gamma, dtype=float)
    theta = np.array([0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0])
    p_inverse_scale = np.array([2.0 / 3.0, 2.0 / 3.0, 1.0 / (3.0 * a * a)])

    def A(q3):
        s, c = m0d * np.sin(alpha + q3), m0d * np.cos(alpha + q3)
        return np.array([[m, 0.0, -s], [0.0, m, c], [-s, c, Is]])

    def B(q3, w):
        s, c = m0d * np.sin(alpha + q3), m0d * np.cos(alpha + q3)
        return np.array([[h, m2 * w, -c * w], [-m2 * w, h, -s * w], [0.0, 0.0, 2.0 * a * a * h]])

    def P(q3):
        th = q3 + theta
        return np.array([np.sin(th), -np.cos(th), np.full(3, -a)])

    def reference(t):
        ct, st = math.cos(t), math.sin(t)
        return (np.array([1.0 + 20.0 * ct, 2.0 + 30.0 * st, math.pi / 4.0 + 10.0 * t]),
                np.array([-20.0 * st, 30.0 * ct, 10.0]),
                np.array([-20.0 * ct, -30.0 * st, 0.0]))

    def rhs(t, y):
        q, dq = y[:3], y[3:6]
        r, dr, ddr = reference(t)
        Aq, Pq = A(q[2]), P(q[2])
        U0 = Aq @ ddr + B(q[2], dr[2]) @ dr          # (3.2): actual angle, reference rate
        U2 = -gamma * np.arctan(q - r)                # (3.17)
        U = (Pq.T * p_inverse_scale) @ (U0 + U2)      # wheel inputs, U = P^-1 (U0 + U2)
        ddq = np.linalg.solve(Aq, Pq @ U - B(q[2], dq[2]) @ dq)
        return np.concatenate([dq, ddq, [U @ U]])

    return rhs


def run_baseline(params, rtol, atol):
    y0 = np.concatenate([Q0, DQ0, [0.0]])
    sol = solve_ivp(baseline_rhs(params, GAMMA), (0.0, T_SINGLE), y0, method="DOP853",
                    rtol=rtol, atol=atol)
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


# --------------------------------------------------------------------------- the cases
def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="smoke run: fewer repetitions, 200 batch trajectories")
    args = parser.parse_args(argv)
    reps_omni, reps_base, reps_batch = (3, 1, 1) if args.quick else (15, 3, 3)
    n_batch = 200 if args.quick else 1000

    params = omnitrack.RobotParameters.paper()
    controller = omnitrack.BoundedController(GAMMA)
    cache_dir = pathlib.Path(omnitrack.__file__).parent / "__pycache__"
    cached = any(cache_dir.glob("_compiled.*.nbi"))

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

    # report
    rows = [
        ("(a) single, Table 1, T=120 s", f"{t_omni * 1e3:9.2f} ms", f"{ratio_single:8.1f}x",
         f">= {SINGLE_TARGET:g}x (baseline/omnitrack)", ratio_single >= SINGLE_TARGET),
        (f"(b) batch {n_batch}, T=50 s, tol 1e-8", f"{per_batch * 1e3:9.3f} ms/traj",
         f"{ratio_batch:8.1f}x", f"<= {BATCH_TARGET_MS:g} ms/traj", per_batch * 1e3 <= BATCH_TARGET_MS),
    ]
    print()
    header = ("case", "time", "ratio", "target", "result")
    widths = [max(len(header[i]), *(len(str(r[i])) for r in rows)) for i in range(4)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths + [6])))
    print("  ".join("-" * w for w in widths + [6]))
    for row in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(row[:4], widths)) + "  "
              + ("PASS" if row[4] else "FAIL"))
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
    return 0


def _numba_threads() -> int:
    import numba
    return numba.get_num_threads()


if __name__ == "__main__":
    sys.exit(main())

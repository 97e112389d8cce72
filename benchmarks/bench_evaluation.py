"""One closed-loop evaluation of the compiled integrator against its arithmetic floor.

Run as a script (not a test)::

    .venv/bin/python benchmarks/bench_evaluation.py [--quick]

Method
------
The closed-loop right-hand side ``_compiled.builtin_rhs`` (the robot (2.6) under one built-in controller,
the reference (4.2), the five running integrals) is called in a compiled loop over 4,096 states
drawn once (seeded) around the reference, cycling through them ``N`` times; the time per call is
the best of 5 such loops divided by their number of calls. Its floor is what the evaluation
cannot avoid, timed the same way in a compiled loop over the same states:

- the transcendental calls it needs: the sine and cosine of :math:`\\alpha + q_3` once (the
  displaced mass terms of A and B, shared by the feedforward and the plant), the sine and cosine
  of :math:`\\omega t` once for every distinct frequency of the reference (one pair for the
  ellipse (4.2), whose two axes share :math:`\\omega = 1`), and the controller's own (three
  arctangents for the bounded controller, two and a sine for the cylindrical one, none for the
  others);
- the arithmetic: the multiply-adds of the fused formulas (feedforward, stabilizing terms,
  gyroscopic and damping terms, the closed-form mass-matrix solve, the five integrands), counted
  by hand below (``ARITHMETIC``) and timed as a chain of that many independent multiply-adds.

The ratio evaluation / floor says how much is left to gain. The script prints one row per
controller and exits 0.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numba
import numpy as np

import omnitrack
from omnitrack import _compiled
from omnitrack._layout import N_AUG
from omnitrack.book import paper

N_STATES = 4096
# Multiply-adds of one evaluation, by hand: errors 6, feedforward A q0'' + B q0' 22, stabilizing
# terms 3-12, plant B q' 14, right-hand side and the mass-matrix solve 14, ISI rate 8,
# integrands 4 x 6; the reference's ramps and harmonics 15.
ARITHMETIC = {"unbounded": 115, "bounded": 106, "pdplus": 106, "cylindrical": 106, "computed_torque": 150}
TRANSCENDENTAL = {"unbounded": 0, "bounded": 3, "pdplus": 0, "cylindrical": 3, "computed_torque": 0}
CONTROLLERS = {  # the gains of section 4 (omnitrack.book.paper); computed torque critically damped
    "unbounded": omnitrack.UnboundedController(paper.GAMMA_UNBOUNDED, paper.MU_UNBOUNDED),
    "bounded": omnitrack.BoundedController(paper.GAMMA_BOUNDED),
    "pdplus": omnitrack.PDPlusController(paper.GAMMA_PDPLUS),
    "cylindrical": omnitrack.CylindricalController(paper.GAMMA_BOUNDED),
    "computed_torque": omnitrack.ComputedTorqueController((4.0, 4.0, 4.0), (4.0, 4.0, 4.0)),
}


@numba.njit(error_model="numpy")
def evaluations(states, times, loop, ref, kind, gains, repeats):
    out = np.empty(N_AUG)
    work = np.zeros(0)
    acc = 0.0
    for _ in range(repeats):
        for k in range(states.shape[0]):
            _compiled.flat_rhs(times[k], states[k], loop, ref, kind, gains, out)
            acc += out[3]
    return acc


@numba.njit(error_model="numpy")
def floor_calls(states, times, controller_calls, multiply_adds, repeats):
    acc = 0.0
    for _ in range(repeats):
        for k in range(states.shape[0]):
            y = states[k]
            t = times[k]
            x = 0.5235987755982988 + y[2]
            acc += math.sin(x) + math.cos(x) + math.sin(t) + math.cos(t)
            for j in range(controller_calls):
                acc += math.atan(y[j] - acc * 1e-300)
            a0, a1, a2, a3 = y[0], y[1], y[3], y[4]
            for _j in range(multiply_adds // 4):
                a0 = a0 * 0.999999 + 1e-9
                a1 = a1 * 0.999999 + 1e-9
                a2 = a2 * 0.999999 + 1e-9
                a3 = a3 * 0.999999 + 1e-9
            acc += a0 + a1 + a2 + a3
    return acc


def best_time(function, *args, reps=5):
    function(*args[:-1], 1)  # compile
    best = math.inf
    for _ in range(reps):
        start = time.perf_counter()
        function(*args)
        best = min(best, time.perf_counter() - start)
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args(argv)
    repeats = 20 if args.quick else 200
    rng = np.random.default_rng(14)
    params = omnitrack.RobotParameters.paper()
    reference = omnitrack.HarmonicReference.paper()
    times = rng.uniform(0.0, 120.0, N_STATES)
    q0, dq0, _ = reference.evaluate(times)
    states = np.zeros((N_STATES, N_AUG))
    states[:, :3] = q0 + rng.normal(0.0, 5.0, (N_STATES, 3))
    states[:, 3:6] = dq0 + rng.normal(0.0, 5.0, (N_STATES, 3))
    loop = np.concatenate([params.kernel_vector(), params.kernel_vector(), [np.inf]])
    ref = np.array(reference.kernel_vector())
    calls = N_STATES * repeats
    print(f"one closed-loop evaluation, {calls:,} calls per timing, best of 5 (numba {numba.__version__})")
    print(f"{'controller':<16} {'evaluation':>11} {'floor':>9} {'ratio':>6}   floor = transcendental + arithmetic")
    for name, controller in CONTROLLERS.items():
        gains = controller.gains_vector()
        t_eval = best_time(evaluations, states, times, loop, ref, controller.kind, gains, repeats) / calls
        t_floor = best_time(floor_calls, states, times, TRANSCENDENTAL[name], ARITHMETIC[name], repeats) / calls
        print(f"{name:<16} {t_eval * 1e9:8.1f} ns {t_floor * 1e9:6.1f} ns {t_eval / t_floor:5.2f}x   "
              f"{4 + TRANSCENDENTAL[name]} calls + {ARITHMETIC[name]} multiply-adds")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Compile the package's cached kernels once, in one process, before the test workers start.

Every compiled function of omnitrack is cached on disk (numba's cache, in the folder
``omnitrack._compiled`` chooses or ``NUMBA_CACHE_DIR``). On a clean clone the cache is empty, and
each test worker would compile the same kernels at the same time; run first, this script compiles
them once and the workers load them. It checks nothing: the tests do.
"""
import numba
import numpy as np

from omnitrack import (BoundedController, ComputedTorqueController, HarmonicReference, RobotParameters,
                       SampledReference, lawkit, simulate, simulate_sampled)

PAR = RobotParameters.paper().kernel_vector()
Q0, DQ0 = np.array([101.0, -98.0, -2.21]), np.array([25.0, -15.0, 20.0])


@numba.njit
def bounded_law(t, q, dq, ref):
    q0, dq0, ddq0 = ref
    f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
    return lawkit.wheel_inputs(q[2], f[0] - 32.0 * np.arctan(q[0] - q0[0]), f[1] - 32.0 * np.arctan(q[1] - q0[1]),
                               f[2] - 1.5 * np.arctan(q[2] - q0[2]), PAR)


def python_law(t, q, dq, ref):
    return np.zeros(3)


def main() -> None:
    bounded, ct = BoundedController((32.0, 32.0, 1.5)), ComputedTorqueController((4.0,) * 3, (4.0,) * 3)
    sampled_ref = SampledReference.from_function(HarmonicReference.paper(), 2.0, step=0.01)
    for controller in (bounded, ct, bounded_law):
        simulate(controller, Q0, DQ0, 0.5, n_points=3)
        simulate(controller, np.array([Q0, Q0 + 1.0]), DQ0, 0.5, n_points=3)
        simulate(controller, Q0, DQ0, 0.5, n_points=3, reference=sampled_ref)
        simulate_sampled(controller, Q0, DQ0, 0.5, rate=100.0, delay_samples=0.5, predict="mid-hold")
    simulate(python_law, Q0, DQ0, 0.05, n_points=2)
    simulate_sampled(python_law, Q0, DQ0, 0.05, rate=100.0)
    print(f"omnitrack's kernels compiled into the cache (numba {numba.__version__})")


if __name__ == "__main__":
    main()

"""omnitrack: the omnidirectional robot with a displaced mass center of Andreev & Peregudova (2020),
its four tracking controllers and a computed-torque baseline, the theorems' conditions and a fast
closed-loop simulator.

Importing omnitrack loads numpy only; scipy and numba are loaded by the first simulation.
"""
from .conditions import ConditionReport, theorem1_condition, theorem2_condition
from .controllers import (CONTROLLERS, BoundedController, BuiltinController, ComputedTorqueController, ControlLaw,
                          ControlParts, CylindricalController, PDPlusController, UnboundedController, feedforward_at,
                          make_controller)
from .model import (forward_dynamics, gyro_damping_matrix, input_matrix, input_matrix_inverse,
                    kinetic_energy, mass_matrix, rhs, to_iosystem, wheel_rate_matrix)
from .parameters import RobotParameters
from .reference import CallableReference, HarmonicReference, ReferenceBounds, SampledReference, estimate_bounds
from .simulation import (BatchResult, SimulationError, SimulationResult, SolverStats, simulate)
from .digital import SampledRun, simulate_sampled
from .wheels import WheelLevelModel

__all__ = [
    "RobotParameters", "HarmonicReference", "SampledReference", "CallableReference", "ReferenceBounds", "estimate_bounds",
    "mass_matrix", "gyro_damping_matrix", "input_matrix", "input_matrix_inverse", "wheel_rate_matrix",
    "forward_dynamics", "kinetic_energy", "rhs", "to_iosystem", "WheelLevelModel",
    "UnboundedController", "BoundedController", "PDPlusController", "CylindricalController",
    "ComputedTorqueController",
    "BuiltinController", "ControlLaw", "ControlParts", "CONTROLLERS", "make_controller", "feedforward_at",
    "ConditionReport", "theorem1_condition", "theorem2_condition",
    "simulate", "SimulationResult", "BatchResult", "SolverStats", "SimulationError",
    "simulate_sampled", "SampledRun",
]
__version__ = "0.1.0"


def __getattr__(name):
    # ``omnitrack.lawkit`` imports numba; it loads on first use, so that ``import omnitrack`` stays light.
    if name == "lawkit":
        import importlib

        return importlib.import_module(".lawkit", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

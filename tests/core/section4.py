"""The runs of the paper's section 4 that the core tests simulate, written out here.

The core tests do not import the book layer (``omnitrack.book.paper`` holds the same set-ups for
the chapters); they state what they run. Gains, initial states and horizons as printed in the
paper: (4.4) and the gains before it for Figs 2-4; (4.5), (4.6) for Figs 5-7 and Table 1; (4.7)
with (4.8) for Figs 11-12; Table 2 with its "initial deviations" read as the initial state itself
(the reading the book's ledger settles on), both controllers with the gains (4.5).
"""
import dataclasses

from omnitrack import (BoundedController, ComputedTorqueController, CylindricalController, PDPlusController,
                       UnboundedController)


@dataclasses.dataclass(frozen=True)
class Run:
    controller: object
    q_initial: tuple
    dq_initial: tuple
    t_final: float


SETUPS = {
    "fig2-4": Run(UnboundedController((25.0, 25.0, 20.0), (35.0, 35.0, 20.0)),
                  (51.0, -68.0, -2.21), (25.0, -15.0, 20.0), 50.0),
    "fig5-7": Run(BoundedController((32.0, 32.0, 1.5)), (101.0, -98.0, -2.21), (25.0, -15.0, 20.0), 120.0),
    "fig11-12": Run(PDPlusController((1.0, 1.0, 0.4)), (101.0, -98.0, -2.21), (25.0, -15.0, 20.0), 120.0),
}

TABLE2_INITIAL = ((10.0, -10.0, -3.0), (5.0, -5.0, 3.0))
TABLE2_CONTROLLERS = {"bounded": BoundedController((32.0, 32.0, 1.5)),
                      "cylindrical": CylindricalController((32.0, 32.0, 1.5), third="sin_half")}

# One controller of each built-in kind with the gains of section 4 (computed torque, which the
# paper does not have, critically damped at Kp = Kd = 4), for tests that go through every kind.
CONTROLLERS = {
    "unbounded": SETUPS["fig2-4"].controller,
    "bounded": SETUPS["fig5-7"].controller,
    "pdplus": SETUPS["fig11-12"].controller,
    "cylindrical": CylindricalController((32.0, 32.0, 1.5)),
    "computed_torque": ComputedTorqueController((4.0, 4.0, 4.0), (4.0, 4.0, 4.0)),
}

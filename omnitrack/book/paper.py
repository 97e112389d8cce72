"""The set-ups of the paper's section 4 and its published numbers, in one place.

Every chapter, test and command that reproduces the paper takes its gains, initial conditions,
horizons and published values from here. Where the paper is silent or garbled the entry says
so; the reproduction ledger of the book settles each such point with evidence.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..controllers import (BoundedController, CylindricalController, PDPlusController,
                          UnboundedController)
from ..reference import HarmonicReference

__all__ = ["Setup", "SETUPS", "TABLE1_PUBLISHED", "TABLE2_PUBLISHED", "TABLE2_INITIAL_DATA", "table2_controllers", "table2_initial_state",
           "FIGURE_AXES"]


@dataclasses.dataclass(frozen=True)
class Setup:
    """A simulation of section 4: controller, initial state, horizon, and where it is used."""

    key: str
    controller: object
    q_initial: tuple
    dq_initial: tuple
    t_final: float
    used_for: str
    source: str

    def simulate(self, **options):
        """Run this set-up with :func:`omnitrack.simulation.simulate` (options passed on)."""
        from ..simulation import simulate
        return simulate(self.controller, self.q_initial, self.dq_initial, self.t_final, **options)


#: Initial conditions (4.4) of Figs 2-4 and (4.6) of Figs 5-7.
Q_INITIAL_FIG2 = (51.0, -68.0, -2.21)
DQ_INITIAL_FIG2 = (25.0, -15.0, 20.0)
Q_INITIAL_FIG5 = (101.0, -98.0, -2.21)
DQ_INITIAL_FIG5 = (25.0, -15.0, 20.0)

GAMMA_UNBOUNDED = (25.0, 25.0, 20.0)   # section 4, before (4.4)
MU_UNBOUNDED = (35.0, 35.0, 20.0)
GAMMA_BOUNDED = (32.0, 32.0, 1.5)      # (4.5)
GAMMA_PDPLUS_LOW = (0.5, 0.5, 0.4)     # Figs 8-10
GAMMA_PDPLUS = (1.0, 1.0, 0.4)         # (4.8)

#: The simulations of section 4 by key: controller, initial state, horizon and where each is used.
SETUPS = {
    "fig2-4": Setup("fig2-4", UnboundedController(GAMMA_UNBOUNDED, MU_UNBOUNDED), Q_INITIAL_FIG2, DQ_INITIAL_FIG2,
                    50.0, "Figs 2-4", "Sect. 4: gains before (4.4), initial state (4.4), T = 50 s"),
    "fig5-7": Setup("fig5-7", BoundedController(GAMMA_BOUNDED), Q_INITIAL_FIG5, DQ_INITIAL_FIG5, 120.0,
                    "Figs 5-7, Table 1", "(4.5), (4.6), h = 9, T = 120 s"),
    # "(4.11)" is cited for Figs 8-10 but never printed; (4.6) is the reading the book checks
    # first (the same start as the bounded controller it is compared with). See the ledger.
    "fig8-10": Setup("fig8-10", PDPlusController(GAMMA_PDPLUS_LOW), Q_INITIAL_FIG5, DQ_INITIAL_FIG5, 120.0,
                     "Figs 8-10", "(4.7) with gamma = (0.5, 0.5, 0.4); initial state '(4.11)' not printed"),
    "fig11-12": Setup("fig11-12", PDPlusController(GAMMA_PDPLUS), Q_INITIAL_FIG5, DQ_INITIAL_FIG5, 120.0,
                      "Figs 11-12, Table 1", "(4.7), (4.8); initial state as Figs 8-10"),
}

#: Table 1 as published: ISI over T = 120 s.
TABLE1_PUBLISHED = {"bounded": 20682479.0, "pdplus": 20744258.0}

#: Table 2 as published (horizon not stated).
TABLE2_PUBLISHED = {
    "bounded": {"isi": 8655024.7, "rmse_e": 28.72, "rmse_de": 6.48},
    "cylindrical": {"isi": 8705235.5, "rmse_e": 46.41, "rmse_de": 6.56},
}

#: The "initial deviations" printed before Table 2: e(0) and e'(0).
TABLE2_INITIAL_DATA = {"e0": (10.0, -10.0, -3.0), "de0": (5.0, -5.0, 3.0)}

#: Axis ticks that survive in the OCR of each figure (x range, y range), for comparison.
FIGURE_AXES = {
    "fig2": {"x": (-30.0, 60.0), "y": (-80.0, 40.0), "xlabel": "x, m"},
    "fig3": {"x": (0.0, 3.0), "y": (-5.0, 35.0), "xlabel": "Time, sec"},
    "fig5": {"x": (None, 100.0), "y": (-150.0, None), "xlabel": "x, m"},
    "fig6": {"x": (0.0, 6.0), "y": (-10.0, 70.0), "xlabel": "Time, sec"},
    "fig8": {"x": (-50.0, 150.0), "y": (-150.0, 0.0), "xlabel": "x, m"},
    "fig9": {"x": (None, 4.0), "y": (-10.0, 70.0), "xlabel": "Time, sec"},
}


def table2_controllers(third: str = "sin_half"):
    """The two controllers of Table 2, both with the gains (4.5); ``third`` reads (4.10) (the ledger's reading by default)."""
    return {"bounded": BoundedController(GAMMA_BOUNDED),
            "cylindrical": CylindricalController(GAMMA_BOUNDED, third=third)}


def table2_initial_state(reading: str = "absolute"):
    """Initial ``(q_initial, dq_initial)`` of Table 2 under a reading of its "initial deviations".

    ``"absolute"`` (the ledger's reading, the default): the printed numbers are ``q(0)`` and
    ``q'(0)`` themselves; ``"deviation"``: ``q(0) = q0(0) + e(0)``, ``q'(0) = q0'(0) + e'(0)``
    (what the text says, which misses RMSE(e) by more than 50 % at every horizon).
    """
    e0 = np.array(TABLE2_INITIAL_DATA["e0"])
    de0 = np.array(TABLE2_INITIAL_DATA["de0"])
    if reading == "absolute":
        return tuple(e0), tuple(de0)
    if reading != "deviation":
        raise ValueError(f"`reading` must be 'deviation' or 'absolute', got {reading!r}.")
    ref_q, ref_dq, _ = HarmonicReference.paper().evaluate(0.0)
    return tuple(ref_q + e0), tuple(ref_dq + de0)



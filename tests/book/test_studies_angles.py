"""Tests of omnitrack.book.studies.angles and of the angle figures in omnitrack.book.plotting.atlas.

Reference values: the zeros and slopes of the angle terms of (3.2), (3.17), (4.7) and the three
readings of (4.10) (closed form); the exact split of the ISI into feedforward, stabilizing and
cross parts (an identity of the integrated indices); short simulations whose outcome follows from
the periodicity of the angle term.
"""
import math

import numpy as np
import pandas as pd
import pytest

from omnitrack import (BoundedController, CylindricalController, PDPlusController, UnboundedController,
                       simulate)
from omnitrack.book.studies import angles

GAMMA = (32.0, 32.0, 1.5)
REST = angles.AngleFamily("rest", (0.0, 0.0), (0.0, 0.0, 0.0))


def test_midpoint_grid_avoids_multiples_of_pi():
    grid = angles.midpoint_grid(-6 * math.pi, 6 * math.pi, 120)
    assert grid.size == 120 and np.allclose(np.diff(grid), math.pi / 10)
    assert grid[0] == pytest.approx(-5.95 * math.pi) and grid[-1] == pytest.approx(5.95 * math.pi)
    assert np.min(np.abs(grid / math.pi - np.round(grid / math.pi))) == pytest.approx(0.05)
    with pytest.raises(ValueError, match="`n`"):
        angles.midpoint_grid(0.0, 1.0, 0)
    with pytest.raises(ValueError, match="`low`"):
        angles.midpoint_grid(1.0, 0.0, 3)


def test_angle_family_validates_and_builds_initial_states():
    fam = angles.AngleFamily("B", (10, -10), (5, -5, 3))
    init = fam.initial([0.0, 1.0])
    assert init.e0[:, :2].tolist() == [[10.0, -10.0], [10.0, -10.0]]
    assert init.de0.tolist() == [[5.0, -5.0, 3.0], [5.0, -5.0, 3.0]]
    with pytest.raises(ValueError, match="`e_xy`"):
        angles.AngleFamily("bad", (1.0,), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="`e_xy`"):
        angles.AngleFamily("bad", (1.0, math.nan), (0.0, 0.0, 0.0))


def test_baseline_is_the_same_for_every_controller():
    values = [angles.baseline_isi(c, 8.0) for c in (
        UnboundedController((25, 25, 20), (35, 35, 20)), BoundedController(GAMMA), PDPlusController((1, 1, 0.4)),
        CylindricalController(GAMMA, third="sin_half"))]
    assert np.ptp(values) < 1e-8 * values[0]
    assert values[0] > 0


@pytest.mark.parametrize("third, spacing, scale", [("sin", math.pi, 1.0), ("sin_half", 2 * math.pi, 0.5),
                                                  ("two_sin_half", 2 * math.pi, 1.0)])
def test_equilibria_of_the_readings(third, spacing, scale):
    from omnitrack import _kernels

    ctrl = CylindricalController(GAMMA, third=third)
    eq = angles.equilibria(ctrl, -6 * math.pi - 0.1, 6 * math.pi + 0.1)
    n = np.arange(-round(6 * math.pi / spacing), round(6 * math.pi / spacing) + 1)
    np.testing.assert_allclose(eq["e3"], n * spacing)
    variant = ctrl.gains_vector()[6]
    # the angle term vanishes at each equilibrium, and its slope there is the stiffness / gamma3
    g = np.array([_kernels.third_cylindrical(x, variant) for x in eq["e3"]])
    np.testing.assert_allclose(g, 0.0, atol=1e-12)
    h = 1e-6
    slope = np.array([(_kernels.third_cylindrical(x + h, variant) - _kernels.third_cylindrical(x - h, variant)) / (2 * h)
                      for x in eq["e3"]])
    np.testing.assert_allclose(eq["stiffness"], GAMMA[2] * slope, rtol=1e-6)
    assert eq["stable"].tolist() == (np.abs(n) % 2 == 0).tolist()
    np.testing.assert_allclose(np.abs(eq["stiffness"]), scale * GAMMA[2])


def test_equilibria_of_the_non_periodic_controllers():
    eq = angles.equilibria(BoundedController(GAMMA), -10.0, 10.0)
    assert eq["e3"].tolist() == [0.0] and eq["stable"].tolist() == [True]
    assert eq["stiffness"].tolist() == [1.5]
    assert len(angles.equilibria(PDPlusController((1, 1, 0.4)), 1.0, 2.0)) == 0
    with pytest.raises(ValueError, match="`low`"):
        angles.equilibria(BoundedController(GAMMA), 2.0, 1.0)


def test_angle_outcomes_columns_and_isi_split():
    ctrl = BoundedController(GAMMA)
    base = angles.baseline_isi(ctrl, 40.0, rtol=1e-10, atol=1e-10)
    df = angles.angle_outcomes(ctrl, REST, [-7.0, 0.5, 7.0], 40.0, baseline=base)
    assert df["family"].tolist() == ["rest"] * 3
    assert df["k"].tolist() == [0, 0, 0]
    np.testing.assert_allclose(df["turns"], np.array([-7.0, 0.5, 7.0]) / (2 * math.pi))
    # (isi_excess = ff_excess + isi_stabilizing + cross holds by construction: cross is the remainder;
    # tests/test_simulation.py checks the cross term against 2 int U_ff . U_stab)
    assert np.all(df["isi_stabilizing"] > 0)
    with pytest.raises(TypeError, match="`family`"):
        angles.angle_outcomes(ctrl, (0.0, 0.0), [0.0], 10.0)


def test_angle_outcomes_zero_error_run_is_the_baseline():
    ctrl = PDPlusController((1, 1, 0.4))
    base = angles.baseline_isi(ctrl, 20.0, rtol=1e-9, atol=1e-9)
    df = angles.angle_outcomes(ctrl, REST, [0.0], 20.0, baseline=base)
    assert df["isi_excess"].iloc[0] == pytest.approx(0.0, abs=1e-9 * base)
    assert df["t_settle"].iloc[0] == 0.0 and df["category"].iloc[0] == "converged"


def test_perturbation_test_separates_stable_from_unstable():
    ctrl = CylindricalController(GAMMA, third="sin")
    out = angles.perturbation_test(ctrl, REST, [0.0, math.pi, 2 * math.pi], 40.0)
    assert out["returns"].tolist() == [True, False, True]
    assert out.loc[1, ["k below", "k above"]].tolist() == [0, 1]
    with pytest.raises(ValueError, match="`offset`"):
        angles.perturbation_test(ctrl, REST, [0.0], 10.0, offset=0.0)


def test_basin_edges_of_sin_from_rest_is_pi():
    ctrl = CylindricalController(GAMMA, third="sin")
    edges = angles.basin_edges(ctrl, REST, [2.8, 3.5], [0, 1], 40.0, iterations=10)
    assert len(edges) == 1 and edges["k below"].tolist() == [0] and edges["k above"].tolist() == [1]
    assert edges["edge"].iloc[0] == pytest.approx(math.pi, abs=0.7 / 2 ** 10 + 2e-3)
    assert edges["half width"].iloc[0] == pytest.approx(0.35 / 2 ** 10)
    none = angles.basin_edges(ctrl, REST, [0.1, 0.2], [0, 0], 10.0)
    assert len(none) == 0
    with pytest.raises(ValueError, match="increasing"):
        angles.basin_edges(ctrl, REST, [0.2, 0.1], [0, 1], 10.0)


def test_outcome_summary():
    df = pd.DataFrame({"category": ["converged", "other_equilibrium", "not_settled"], "k": [0, 2, 0],
                       "turns": [0.1, -0.9, 3.0], "t_settle": [1.0, np.inf, np.inf],
                       "t_settle_equilibrium": [1.0, 4.0, np.inf], "isi_stabilizing": [1.0, 9.0, 3.0],
                       "isi_excess": [-2.0, 5.0, 1.0]})
    s = angles.outcome_summary({("A", "x"): df})
    row = s.loc[("A", "x")]
    assert (row["runs"], row["to k=0"], row["k min"], row["k max"], row["not settled"]) == (3, 1, 0, 2, 1)
    assert row["max |turns|"] == 3.0 and row["max t_s eq"] == 4.0
    assert (row["min ISI excess"], row["max ISI excess"], row["max stab ISI"]) == (-2.0, 5.0, 9.0)


def test_angle_figures_return_figures():
    from matplotlib.figure import Figure

    from omnitrack.book.plotting import atlas as plots

    ctrl = CylindricalController(GAMMA, third="sin")
    df = angles.angle_outcomes(ctrl, REST, [0.5, 5.0], 20.0, baseline=1.0, rtol=1e-7, atol=1e-7)
    fig = plots.plot_angle_outcomes({("rest", "sin"): df, ("other", "sin"): df})
    assert isinstance(fig, Figure) and len(fig.axes) == 6
    init = REST.initial([1.0])
    res = simulate(ctrl, init.q_initial[0], init.dq_initial[0], 5.0, n_points=51)
    fig = plots.plot_angle_histories({"sin": res})
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    with pytest.raises(TypeError, match="mapping"):
        plots.plot_angle_outcomes({})
    with pytest.raises(TypeError, match="SimulationResult"):
        plots.plot_angle_histories({"x": df})

"""omnitrack.book.studies.baseline: computed torque against the paper's controllers.

Reference values: the closed-form solution of the critically damped error equation
e'' + 2w e' + w^2 e = 0 (e(t) = e0 (1 + w t) exp(-w t) from rest), solved for the settling time
with scipy's brentq independently of the module; direct simulations; Table 1 of the paper.
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from omnitrack import BoundedController, HarmonicReference, RobotParameters, input_matrix_inverse, simulate
from omnitrack.book import paper
from omnitrack.book.studies import baseline

E0 = 1.0  # initial error along x, m; the robot starts on the reference's rate


@pytest.fixture(scope="module")
def offset_start():
    q0, dq0, _ = HarmonicReference.paper().evaluate(0.0)
    return baseline.Start("offset", tuple(q0 + np.array([E0, 0.0, 0.0])), tuple(dq0), 20.0,
                          "1 m off the ellipse along x, on its rate")


def closed_form_settling(k, tol=baseline.SETTLE_TOL):
    """The time at which e0 (1 + w t) exp(-w t) falls to tol, w = sqrt(k)."""
    w = math.sqrt(k)
    return brentq(lambda t: E0 * (1 + w * t) * math.exp(-w * t) - tol, 0.0, 1e4 / w)


def test_critically_damped_gains():
    ctrl = baseline.critically_damped(2.25)
    assert ctrl.kp == (2.25,) * 3 and ctrl.kd == (3.0,) * 3  # Kd = 2 sqrt(Kp)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_critically_damped_refuses_bad_gains(bad):
    with pytest.raises(ValueError, match="`kp`"):
        baseline.critically_damped(bad)


def test_error_follows_the_closed_form(offset_start):
    """Independent computation: the critically damped error from rest, e0 (1 + w t) e^(-w t)."""
    k = 1.0
    s = offset_start
    run = simulate(baseline.critically_damped(k), s.q_initial, s.dq_initial, 10.0, n_points=51,
                   rtol=1e-10, atol=1e-10)
    expected = E0 * (1 + run.t) * np.exp(-run.t)
    np.testing.assert_allclose(run.e[:, 0], expected, atol=1e-7)
    np.testing.assert_allclose(run.e[:, 1:], 0.0, atol=1e-7)


@pytest.mark.parametrize("k", [0.5, 2.0])
def test_settling_time_matches_the_closed_form(offset_start, k):
    # judged at the integrator's steps: within a step (well under 0.1 s here)
    assert baseline.settling_time(baseline.critically_damped(k), offset_start) == pytest.approx(
        closed_form_settling(k), abs=0.1)


def test_match_settling_matches_the_closed_form(offset_start):
    """k from the closed form: w t_s is the root c of (1 + c) e^-c = tol / e0, so k = (c / t_s)^2."""
    target = 4.0
    c = closed_form_settling(1.0)  # w = 1
    k = baseline.match_settling(target, offset_start, (0.1, 100.0))
    assert k == pytest.approx((c / target) ** 2, rel=0.05)
    assert baseline.settling_time(baseline.critically_damped(k), offset_start) == pytest.approx(target, abs=0.1)


def test_match_settling_refuses_bad_input(offset_start):
    with pytest.raises(ValueError, match="does not bracket"):
        baseline.match_settling(4.0, offset_start, (10.0, 100.0))
    with pytest.raises(ValueError, match="`target`"):
        baseline.match_settling(400.0, offset_start)
    with pytest.raises(ValueError, match="lo < hi"):
        baseline.match_settling(4.0, offset_start, (10.0, 1.0))
    with pytest.raises(TypeError, match="`bracket`"):
        baseline.match_settling(4.0, offset_start, 5.0)
    with pytest.raises(ValueError, match="`start`"):
        baseline.match_settling(4.0, "table3")


def test_peak_input_is_the_largest_wheel_input(offset_start):
    s = offset_start
    run = simulate(baseline.critically_damped(1.0), s.q_initial, s.dq_initial, 2.0, n_points=101)
    assert baseline.peak_input(run) == np.abs(run.to_frame()[["U1", "U2", "U3"]].to_numpy()).max()
    with pytest.raises(TypeError, match="`result`"):
        baseline.peak_input([1.0, 2.0])


def test_measure_stabilizing_peak_of_the_bounded_controller():
    """Closed form: the bounded controller's input beyond the feedforward is P^-1(q3) (-gamma arctan e),
    so it stays below max over q3 and i of sum_j |P^-1(q3)_ij| gamma_j pi/2."""
    angles = np.linspace(0.0, 2 * math.pi, 721)
    Pinv = np.abs(input_matrix_inverse(angles, RobotParameters.paper()))
    bound = float((Pinv @ (np.array(paper.GAMMA_BOUNDED) * math.pi / 2)).max())
    m = baseline.measure(BoundedController(paper.GAMMA_BOUNDED), "table1")
    assert 0.5 * bound < m["peak_stabilizing"] <= bound * (1 + 1e-9)
    # Table 1 of the paper: ISI 20682479 (ours differs by 0.41 %, see 08_tables)
    assert m["isi"] == pytest.approx(paper.TABLE1_PUBLISHED["bounded"], rel=0.005)


@pytest.fixture(scope="module")
def scan():
    """An independent scan of the peak input of computed torque on Table 1's start."""
    return baseline.tradeoff("table1", np.geomspace(0.005, 0.1, 9))


def test_least_peak_is_below_an_independent_scan(scan):
    best = baseline.least_peak("table1", (0.005, 0.1), n=9)
    assert best.interior
    assert best.peak <= scan.peak.min() + 1e-9
    assert best.peak == pytest.approx(baseline.measure(baseline.critically_damped(best.kp), "table1")["peak"],
                                      rel=1e-12)


def test_match_peak_on_table1_is_unattainable_at_the_bounded_peak(scan):
    """On Table 1's start no critically damped gain comes down to the bounded controller's peak."""
    bounded = baseline.measure(BoundedController(paper.GAMMA_BOUNDED), "table1")["peak"]
    assert scan.peak.min() > bounded
    assert baseline.match_peak(bounded, "table1", (0.005, 0.1), n=9) is None


def test_match_peak_hits_its_target():
    k = baseline.match_peak(1500.0, "table1", (0.005, 1.0), n=9)
    assert baseline.measure(baseline.critically_damped(k), "table1")["peak"] == pytest.approx(1500.0, rel=1e-6)
    with pytest.raises(ValueError, match="still below"):
        baseline.match_peak(1e6, "table1", (0.005, 1.0), n=5)
    with pytest.raises(TypeError, match="`least`"):
        baseline.match_peak(1500.0, "table1", least=3.0)


def test_tradeoff_refuses_bad_gains():
    with pytest.raises(ValueError, match="`kp`"):
        baseline.tradeoff("table2", [1.0, -1.0])


def test_comparison_table2():
    frame = baseline.comparison("table2").set_index("name")
    assert list(frame.index) == ["unbounded", "bounded", "pdplus", "cylindrical", "ct_settle", "ct_peak"]
    # the rules hold: equal settling time (to a step of the integrator), equal peak
    assert frame.t_settle["ct_settle"] == pytest.approx(frame.t_settle["bounded"], abs=0.1)
    assert frame.peak["ct_peak"] == pytest.approx(frame.peak["bounded"], rel=1e-6)
    # Table 2 of the paper: the bounded controller's ISI 8655024.7
    assert frame.isi_paper["bounded"] == paper.TABLE2_PUBLISHED["bounded"]["isi"]
    assert frame.isi["bounded"] == pytest.approx(frame.isi_paper["bounded"], rel=0.005)
    assert math.isnan(frame.isi_paper["ct_peak"]) and math.isnan(frame.kp["bounded"])

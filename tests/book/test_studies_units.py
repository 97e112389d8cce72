"""omnitrack.book.studies.units: the motor, the run in motor units, the realistic reference and the comparisons.

Reference values: the closed forms of a DC motor under (2.5) (stall torque, no-load speed), the
wheel kinematics (2.2) of omnitrack.wheels.WheelLevelModel (an implementation independent of
omnitrack.model), the motor law (2.5) as WheelLevelModel.torques computes it, and direct simulations.
"""
import math

import numpy as np
import pandas as pd
import pytest

from omnitrack import BoundedController, PDPlusController, RobotParameters, WheelLevelModel, simulate
from omnitrack.book import paper
from omnitrack.book.studies import units


# ---------------------------------------------------------------------------------------- the motor
def test_motor_constants_from_the_data_sheet_numbers():
    """Closed form: c_u = M_s / u, c_v = M_s / w0, h = 3 c_v / (2 r^2), bound M_s / r, power M_s w0 / 4."""
    motor = units.Motor(stall_torque=2.0, no_load_speed=40.0, voltage=24.0)
    assert motor.cu == pytest.approx(2.0 / 24.0, rel=1e-15)
    assert motor.cv == pytest.approx(0.05, rel=1e-15)
    assert motor.h(0.1) == pytest.approx(3 * 0.05 / (2 * 0.01), rel=1e-14)
    assert motor.input_limit(0.1) == pytest.approx(20.0, rel=1e-15)
    assert motor.peak_power == pytest.approx(20.0, rel=1e-15)
    assert motor.no_load_rpm == pytest.approx(40.0 * 60 / (2 * math.pi), rel=1e-15)


def test_motor_law_gives_stall_torque_at_rest_and_nothing_at_no_load_speed():
    """(2.5) with the motor's constants, through WheelLevelModel.torques: at the rated voltage the
    torque is M_s at rest and 0 when the wheel turns at the no-load speed."""
    motor = units.ASSUMED_MOTOR
    model = WheelLevelModel(motor.parameters())
    u = np.full(3, motor.voltage)
    np.testing.assert_allclose(model.torques(u, (0.0, 0.0, 0.0)), motor.stall_torque, rtol=1e-14)
    # pure spin Omega: every wheel turns at -a Omega / r; choose Omega so that it is -w0
    omega = motor.no_load_speed * model.params.r / model.params.a
    np.testing.assert_allclose(model.torques(-u, (0.0, 0.0, omega)), 0.0, atol=1e-12)


def test_assumed_motor_keeps_the_papers_damping(params):
    motor = units.ASSUMED_MOTOR
    assert motor.h(params.r) == pytest.approx(params.h, rel=1e-12)
    assert motor.parameters().cv == pytest.approx(params.cv, rel=1e-12)
    assert motor.parameters().cu == motor.cu


@pytest.mark.parametrize("field", ["stall_torque", "no_load_speed", "voltage"])
def test_motor_refuses_nonpositive_numbers(field):
    values = {"stall_torque": 3.0, "no_load_speed": 50.0, "voltage": 12.0, field: 0.0}
    with pytest.raises(ValueError, match=f"`{field}` must be positive"):
        units.Motor(**values)


def test_rpm():
    """Closed form: 2 pi rad/s is 60 rpm; arrays stay arrays."""
    assert units.rpm(2 * math.pi) == pytest.approx(60.0, rel=1e-15)
    np.testing.assert_allclose(units.rpm(np.array([math.pi, 4 * math.pi])), [30.0, 120.0], rtol=1e-15)


# ------------------------------------------------------------------------------ wheel quantities
def test_wheel_rates_match_the_wheel_level_kinematics(params):
    """Independent computation: (2.2) in the body frame (WheelLevelModel.wheel_rates) after (2.3)."""
    rng = np.random.default_rng(19)
    q, dq, U = rng.normal(size=(3, 6, 3))
    out = units.wheel_quantities(q, dq, U, params)
    model = WheelLevelModel(params)
    body = model.body_velocity(q[:, 2], dq)
    expected = np.array([model.wheel_rates(v) for v in body])
    np.testing.assert_allclose(out["wheel_rate"], expected, rtol=1e-12, atol=1e-12)


def test_torques_and_voltages_follow_the_motor_law(params):
    """u = r U / c_u, and the net torque is (2.5) itself, WheelLevelModel.torques(u, V)."""
    rng = np.random.default_rng(5)
    q, dq, U = rng.normal(size=(3, 4, 3))
    motor = units.Motor(2.0, 40.0, 24.0)
    out = units.wheel_quantities(q, dq, U, params, motor)
    np.testing.assert_allclose(out["voltage"], params.r * U / motor.cu, rtol=1e-14)
    model = WheelLevelModel(params.replace(cu=motor.cu))
    body = model.body_velocity(q[:, 2], dq)
    expected = np.array([model.torques(u, v) for u, v in zip(out["voltage"], body)])
    np.testing.assert_allclose(out["net_torque"], expected, rtol=1e-12, atol=1e-12)


def test_pure_rotation_turns_every_wheel_alike(params):
    """Closed form: spinning at w about C turns each wheel at -a w / r; the force P U of equal
    inputs u is (0, 0, -3 a u)."""
    out = units.wheel_quantities([[0.0, 0.0, 0.3]], [[0.0, 0.0, 2.0]], [[1.0, 1.0, 1.0]], params)
    np.testing.assert_allclose(out["wheel_rate"], [[-params.a * 2.0 / params.r] * 3], rtol=1e-14)
    np.testing.assert_allclose(out["force"], [[0.0, 0.0, -3 * params.a]], atol=1e-14)


def test_wheel_quantities_refuse_bad_shapes(params):
    with pytest.raises(ValueError, match="`dq` must have shape"):
        units.wheel_quantities(np.zeros((2, 3)), np.zeros(3), np.zeros((2, 3)), params)
    with pytest.raises(ValueError, match="one shape"):
        units.wheel_quantities(np.zeros((2, 3)), np.zeros((3, 3)), np.zeros((2, 3)), params)
    with pytest.raises(TypeError, match="`motor` must be a Motor"):
        units.wheel_quantities(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)), params, motor=12.0)


@pytest.fixture(scope="module")
def short_run():
    reference = units.realistic_reference()
    q, dq = units.rest_starts(reference, directions=[0.0])
    return simulate(BoundedController(paper.GAMMA_BOUNDED), q[0], dq[0], 2.0, reference=reference,
                    input_limit=20.0, n_points=201)


def test_run_summary_takes_the_applied_inputs(short_run):
    """Direct computation on the run's grid: the peak |U_j| is the applied one (at most the bound)."""
    summary = units.run_summary(short_run)
    assert summary["U_peak"] == pytest.approx(np.abs(short_run.U_applied).max(), rel=1e-15)
    assert summary["U_peak"] <= 20.0
    assert summary["voltage_peak"] == pytest.approx(short_run.params.r * summary["U_peak"] / units.ASSUMED_MOTOR.cu)
    assert summary["wheel_rpm_peak"] == pytest.approx(units.rpm(summary["wheel_rate_peak"]))
    assert summary["speed"] == pytest.approx(np.linalg.norm(short_run.dq[:, :2], axis=1).max())


def test_units_table_ends_with_the_motor(short_run):
    frame = units.units_table({"run": short_run})
    assert frame.run.tolist() == ["run", "motor"]
    assert frame.U_peak.iloc[1] == pytest.approx(units.ASSUMED_MOTOR.input_limit(0.1))
    assert math.isnan(frame.U_median.iloc[1])
    with pytest.raises(TypeError, match="`runs` must be a non-empty mapping"):
        units.units_table({})
    with pytest.raises(TypeError, match="`result` must be a SimulationResult"):
        units.run_summary("run")


# ------------------------------------------------------------------------ the realistic reference
def test_realistic_reference_bounds():
    """Closed form of the ellipse: largest speed max(ax, ay) w, spin as given."""
    b = units.realistic_reference(semi_axes=(0.5, 2.0), angular_rate=-0.5, frequency=0.5).bounds()
    assert (b.eta1, b.eta2) == (1.0, 0.5)


def test_rest_starts_are_at_rest_and_at_the_distance():
    reference = units.realistic_reference()
    q, dq = units.rest_starts(reference, position_error=1.5, angle_error=0.5)
    q0 = reference.evaluate(0.0)[0]
    np.testing.assert_allclose(np.linalg.norm(q[:, :2] - q0[:2], axis=1), 1.5, rtol=1e-14)
    np.testing.assert_allclose(q[:, 2] - q0[2], [0.5, -0.5, 0.5, -0.5], rtol=1e-14)
    assert not dq.any()
    with pytest.raises(ValueError, match="`position_error` must be non-negative"):
        units.rest_starts(reference, position_error=-1.0)


# ------------------------------------------------------------------------------ the comparisons
def test_compare_controllers_rows_are_the_single_runs():
    """Direct simulation: each row is the run of that controller from that start."""
    reference = units.realistic_reference()
    q, dq = units.rest_starts(reference, directions=[0.0, math.pi])
    controllers = {"bounded": BoundedController(paper.GAMMA_BOUNDED), "pd": PDPlusController(paper.GAMMA_PDPLUS)}
    frame = units.compare_controllers(controllers, q, dq, 5.0, reference=reference)
    assert frame[["controller", "start"]].values.tolist() == [["bounded", 0], ["bounded", 1], ["pd", 0], ["pd", 1]]
    single = simulate(controllers["pd"], q[1], dq[1], 5.0, reference=reference)
    row = frame.iloc[3]
    assert row.isi == pytest.approx(single.isi, rel=1e-9)
    assert row.e_final == pytest.approx(np.linalg.norm(single.e_final), rel=1e-6)
    with pytest.raises(TypeError, match="`controllers` must be a non-empty mapping"):
        units.compare_controllers({}, q, dq, 5.0)


def test_isi_orderings_refuses_missing_columns():
    with pytest.raises(ValueError, match="lacks the columns"):
        units.isi_orderings(pd.DataFrame({"controller": ["a"], "isi": [1.0]}))


def test_damping_runs_set_the_damping_of_each_run():
    """Direct simulation at h = 2 from the second start."""
    reference = units.realistic_reference()
    q, dq = units.rest_starts(reference, directions=[0.0, math.pi])
    frame = units.damping_runs([0.0, 2.0], q, dq, 5.0, reference=reference)
    assert frame[["h", "start"]].values.tolist() == [[0.0, 0], [0.0, 1], [2.0, 0], [2.0, 1]]
    single = simulate(BoundedController(paper.GAMMA_BOUNDED), q[1], dq[1], 5.0, reference=reference,
                      params=RobotParameters.paper(h=2.0))
    assert frame.e_final.iloc[3] == pytest.approx(np.linalg.norm(single.e_final), rel=1e-6)
    with pytest.raises(ValueError, match="`h_values` must be non-negative"):
        units.damping_runs([-1.0], q, dq, 5.0, reference=reference)


def test_irregular_runs_of_the_damping_runs():
    """Regular runs do not move under a 1e-9 m shift of the start; a 0.5 m shift moves the settling time."""
    reference = units.realistic_reference()
    q, dq = units.rest_starts(reference, directions=[0.0, math.pi])
    frame = units.damping_runs([2.0, 4.0], q, dq, 200.0, reference=reference)
    assert np.isfinite(frame.t_settle).all()
    tiny = units.damping_runs([2.0], q + [1e-9, 0.0, 0.0], dq, 200.0, reference=reference)
    assert not units.irregular_runs(frame, tiny).any()
    large = units.damping_runs([4.0], q + [0.5, 0.0, 0.0], dq, 200.0, reference=reference)
    flagged = units.irregular_runs(frame, large)
    assert flagged.index.equals(frame.index)
    assert not flagged[frame.h == 2.0].any() and flagged[frame.h == 4.0].any()
    with pytest.raises(ValueError, match="missing"):
        units.irregular_runs(frame.drop(columns="e_final"), tiny)

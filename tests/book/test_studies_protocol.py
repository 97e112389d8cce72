"""The protocol of ``omnitrack.book.studies.protocol`` and the verdicts ``claims.baseline_claims`` draws from
it: the scenarios as chapter 18 states them, the measures against the simulator's own integrals, the gain
rule against its neighbours, and the verdict rules on frames made to decide each way."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from omnitrack import BoundedController, PDPlusController, UnboundedController
from omnitrack.book.claims import BASELINES, CAVEAT, FAILS, HOLDS, INCONCLUSIVE, baseline_claims
from omnitrack.book.studies import protocol, saturation


def test_the_scenarios_are_what_the_chapter_says():
    paper, motor = protocol.scenario("paper"), protocol.scenario("motor")
    assert round(paper.input_limit, 1) == 514.3 and paper.q_initial.shape == (4, 3)
    np.testing.assert_array_equal(paper.q_initial[0], (101.0, -98.0, -2.21))
    q0, dq0, _ = paper.reference.evaluate(0.0)
    np.testing.assert_allclose(paper.q_initial[3] - q0, (0.0, 0.0, 3.0))
    np.testing.assert_array_equal(paper.dq_initial[2], 0.0)
    assert motor.input_limit == pytest.approx(30.0) and motor.params.h == pytest.approx(9.0)
    distances = np.linalg.norm(motor.q_initial[:, :2] - motor.reference.evaluate(0.0)[0][:2], axis=1)
    np.testing.assert_allclose(distances, 1.0)
    with pytest.raises(ValueError, match="'paper' or 'motor'"):
        protocol.scenario("lab")


def test_measures_agree_with_the_simulators_integrals():
    """RMS position and heading errors, on the grid, make up the simulator's RMSE(e) (its integral)."""
    m = protocol.measure("slotine_li", 3.0, "motor", 1)
    run = protocol.run("slotine_li", 3.0, "motor", start=1, t_final=protocol.scenario("motor").horizon, n_points=2)
    assert math.hypot(m["rms_position"], m["rms_heading"]) == pytest.approx(run.rmse_e, rel=1e-4)
    assert m["peak"] <= 30.0 * (1 + 1e-12) and m["at_bound"] > 0


def test_a_law_started_on_the_reference_adds_nothing_to_the_feedforward():
    motor = protocol.scenario("motor")
    q0, dq0, _ = motor.reference.evaluate(0.0)
    on = dataclasses.replace(motor, q_initial=np.array([q0]), dq_initial=np.array([dq0]), start_labels=("on",))
    m = protocol.measure("computed_torque", 2.0, on, 0)
    assert m["isi_beyond"] < 1e-12 and m["rms_position"] < 1e-8 and m["t_settle"] == 0.0


def test_the_tuned_gain_beats_its_neighbours():
    best = protocol.tune("computed_torque", "motor", n=5, levels=2)
    s = protocol.scenario("motor")

    def mean_settle(gain):
        batch = protocol.run("computed_torque", gain, s, t_final=s.tune_horizon)
        return float(np.mean(batch.t_settle))

    here = mean_settle(best.gain)
    assert here == pytest.approx(best.mean_settle, rel=1e-12)
    assert here <= mean_settle(best.gain * 2.0) and here <= mean_settle(best.gain / 2.0)


def test_the_factor_one_is_the_papers_gains_and_scales_as_stated():
    """c = 1 gives the gains of section 4 ((4.5), (4.8) and those before (4.4)); c scales gamma, and the
    unbounded law's mu by sqrt(c)."""
    p = protocol.scenario("paper").params
    assert protocol.LAWS["bounded"].controller(1.0, p) == BoundedController((32.0, 32.0, 1.5))
    assert protocol.LAWS["pdplus"].controller(1.0, p) == PDPlusController((1.0, 1.0, 0.4))
    assert protocol.LAWS["unbounded"].controller(4.0, p) == UnboundedController((100.0, 100.0, 80.0),
                                                                                (70.0, 70.0, 40.0))


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="`law` must be"):
        protocol.run("lqr", 1.0)
    with pytest.raises(ValueError, match="`gain` must be positive"):
        protocol.run("bounded", 0.0)


# --------------------------------------------------------------------------- the verdict rules
def frames(bounded_settle, baseline_settle, bounded_late, baseline_late, torque_settled=0):
    laws = ("bounded", *BASELINES)
    comparison = pd.DataFrame([{"law": law, "gains": "tuned", "start": i,
                                "t_settle": bounded_settle if law == "bounded" else baseline_settle}
                               for law in laws for i in range(4)])
    robust = pd.DataFrame([{"law": law, "variant": v, "starts": 4,
                            "settled": torque_settled if (law, v) == ("bounded", "torque_drive") else 4,
                            "late_position": bounded_late if law == "bounded" else baseline_late,
                            "late_norm": bounded_late if law == "bounded" else baseline_late}
                           for law in laws for v in ("centred", "payload", "damping", "torque_drive", "noisy")])
    return {"paper": comparison, "motor": comparison}, {"paper": robust, "motor": robust}


@pytest.mark.parametrize("settle, late, speed, robustness", [
    ((10.0, 10.0), (0.01, 0.01), HOLDS, HOLDS),
    ((30.0, 10.0), (0.1, 0.01), FAILS, FAILS),
    ((15.0, 10.0), (0.01, 0.02), INCONCLUSIVE, HOLDS),
])
def test_the_verdicts_follow_their_rules(settle, late, speed, robustness):
    claims = baseline_claims(*frames(*settle, *late))
    assert claims["baseline-speed"].verdict == speed
    assert claims["baseline-robustness"].verdict == robustness
    assert claims["baseline-velocity"].verdict == CAVEAT
    # the noisy runs share the frame's late errors here: the bounded controller wins where it is smaller
    assert claims["baseline-noise"].verdict == (HOLDS if late[0] < late[1] else FAILS)
    assert baseline_claims(*frames(*settle, *late, torque_settled=4))["baseline-velocity"].verdict == HOLDS


@pytest.mark.parametrize("paper, motor, verdict", [((1.0, 2.0), (1.0, 2.0), HOLDS), ((3.0, 2.0), (3.0, 2.0), FAILS),
                                                   ((1.0, 2.0), (3.0, 2.0), INCONCLUSIVE)])
def test_the_effort_verdict_follows_its_rule(paper, motor, verdict):
    def frame(bounded, baseline):
        return pd.DataFrame([{"law": law, "mean_settle": 20.0, "isi_beyond": bounded if law == "bounded" else baseline}
                             for law in ("bounded", *BASELINES)])

    claims = baseline_claims(*frames(10.0, 10.0, 0.01, 0.01), {"paper": frame(*paper), "motor": frame(*motor)})
    assert claims["baseline-effort"].verdict == verdict
    assert ("not with" in claims["baseline-effort"].evidence) == (verdict == INCONCLUSIVE)


def test_the_variants_the_chapter_runs_can_be_tracked_within_the_bound():
    """A model error the bound cannot follow at all would measure failure, not robustness."""
    for key in ("paper", "motor"):
        s = protocol.scenario(key)
        for variant, (_, plant, _) in protocol.VARIANTS.items():
            assert saturation.feedforward_peak(plant(s.params), s.reference).limit < s.input_limit, (key, variant)


def test_robustness_reports_each_kind_of_run():
    s = protocol.scenario("motor")
    tuned = {"bounded": protocol.Tuned("bounded", 1.0, math.nan, True)}
    frame = protocol.robustness(s, tuned, variants=("nominal", "noisy")).set_index("variant")
    assert frame.loc["nominal", "horizon"] == s.robust_horizon and frame.loc["noisy", "horizon"] == s.horizon
    assert frame.loc["nominal", "late_norm"] < 1e-3 < frame.loc["noisy", "late_norm"]
    with pytest.raises(ValueError, match="`variants` must be among"):
        protocol.robustness(s, tuned, variants=("windy",))


# --------------------------------------------------------------------------- the digital controller
def test_the_digital_runs_are_simulate_sampled_runs_of_each_law():
    """Every law of the comparison, from every start, once per seed; a row's late error is the late error of
    the run simulate_sampled gives with the setting's options; ``settled`` is that error within 1 cm;
    the summary's mean is the mean over the law's runs."""
    from omnitrack import simulate_sampled
    s = protocol.scenario("motor")
    tuned = {k: protocol.Tuned(k, 1.0, math.nan, True) for k in protocol.LAWS}
    setting = dataclasses.replace(protocol.DIGITAL, seeds=(7,))
    frame = protocol.digital(s, tuned, setting)
    paper_laws = sum(law.origin == "paper" for law in protocol.LAWS.values())
    assert len(frame) == (paper_laws + len(protocol.LAWS)) * s.q_initial.shape[0]
    row = frame[(frame.law == "slotine_li") & (frame.start == 2)].iloc[0]
    run = simulate_sampled(protocol.LAWS["slotine_li"].controller(1.0, s.params), *s.start(2), s.settle_horizon,
                           rate=setting.rate, velocity=setting.velocity, filter_time=setting.filter_time,
                           pose_noise=setting.pose_noise, seed=7, delay_samples=setting.delay_samples,
                           predict=setting.predict, predict_rate=setting.predict_rate, params=s.params,
                           reference=s.reference, input_limit=s.input_limit, max_step=setting.max_step,
                           blowup=protocol.ROBUST_BLOWUP)
    late = run.t >= s.settle_horizon - setting.window
    assert row.late_error == pytest.approx(np.linalg.norm(run.e[late], axis=1).max(), rel=1e-12)
    assert row.at_bound == pytest.approx(np.mean(np.any(np.abs(run.U[late[:-1]]) > s.input_limit, axis=1)))
    assert (frame.settled == (frame.late_error <= protocol.SETTLE_TOL)).all()
    summary = protocol.digital_summary(frame).set_index(["law", "gains"])
    rows = frame[(frame.law == "bounded") & (frame.gains == "tuned")]
    assert summary.loc[("bounded", "tuned"), "mean"] == pytest.approx(rows.late_error.mean())
    assert summary.loc[("bounded", "tuned"), "runs"] == s.q_initial.shape[0]

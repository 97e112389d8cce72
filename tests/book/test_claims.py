"""The introduction's claim table (omnitrack.book.claims): every verdict is computed, and can fail."""
import pytest

from omnitrack.book import claims


@pytest.fixture(scope="module")
def table():
    return claims.claim_table()


def test_every_claim_has_a_verdict_a_place_and_evidence(table):
    assert len(table.claims) == 13
    for c in table.claims:
        assert c.verdict in claims.VERDICTS
        assert c.where.startswith("{") and c.evidence and c.key
    assert len({c.key for c in table.claims}) == len(table.claims)


def test_markdown_has_one_row_per_claim(table):
    rows = table._repr_markdown_().splitlines()
    assert len(rows) == 2 + len(table.claims)
    assert all(row.startswith("|") and row.endswith("|") for row in rows)


def test_the_papers_runs_do_not_show_theorem_2s_recommendation(table):
    """The verdict comes from (3.19): h = 9 is below the 64.1 it needs (omnitrack.conditions)."""
    covered = {c.key: c for c in table.claims}["theorem2-recommendation"]
    assert covered.verdict == claims.FAILS and "64.1" in covered.evidence


def test_a_failed_identity_turns_the_verdict(monkeypatch):
    """If the derivation did not close, the table would say so."""
    monkeypatch.setattr(claims, "_identity", lambda lhs, rhs: False)
    assert claims._model_claim().verdict == claims.FAILS
    assert claims._proof_claim("unbounded").verdict == claims.FAILS


def test_bad_verdict_is_refused():
    with pytest.raises(ValueError, match="`verdict` must be one of"):
        claims.Claim("c", "{doc}`x`", "maybe", "e")


def test_verdicts_follow_the_numbers(table):
    """Table 1 agrees to 0.41 % (between 0.1 % and 5 %: a caveat); both PD+ runs settle, after 120 s."""
    by_start = {c.claim.split(":")[0].split(" (")[0]: c for c in table.claims}
    assert by_start["Table 1"].verdict == claims.CAVEAT and "converged to 9 digits" in by_start["Table 1"].evidence
    low = [c for c in table.claims if "(0.5, 0.5, 0.4)" in c.claim][0]
    assert low.verdict == claims.HOLDS and "below 1 cm from 323" in low.evidence
    gains48 = [c for c in table.claims if "gains (4.8) tracks" in c.claim][0]
    assert gains48.verdict == claims.CAVEAT and "only from 179" in gains48.evidence
    theorem2 = [c for c in table.claims if c.claim.startswith("Theorem 2:")][0]
    assert theorem2.verdict == claims.CAVEAT and "h ≥ K/(2a) + ε" in theorem2.evidence


def test_theorem2_claim_checks_the_damping_set(monkeypatch):
    """If (3.24) were negative semidefinite on another set of h than (3.19) gives, the claim fails."""
    import sympy as sp

    from omnitrack.book import lyapunov

    monkeypatch.setattr(lyapunov, "theorem2_damping_set", lambda: sp.Interval(0, sp.oo))
    assert claims._proof_claim("bounded").verdict == claims.FAILS


def test_section4_claims_are_the_tables_own(table):
    """The claims chapter's four verdicts are those of the introduction's table, claim for claim."""
    by_key = {c.key: c for c in table.claims}
    for key, claim in claims.section4_claims().items():
        assert claim == by_key[key]


def test_garbled_table2_is_not_reproduced_and_the_comparison_inconclusive(table):
    """Table 2's worst entry is off by more than 5 % under the best reading: not reproduced (its set-up
    is garbled), not "does not hold"; and the RMSE(e') reversal is smaller than that miss, so the
    comparison with the cylindrical controller is inconclusive."""
    by_key = {c.key: c for c in table.claims}
    assert by_key["table2"].verdict == claims.NOT_REPRODUCED
    assert by_key["claim-cylindrical"].verdict == claims.INCONCLUSIVE
    assert "RMSE(e') (1.2 %)" in by_key["claim-cylindrical"].evidence
    assert by_key["claim-energy"].verdict == claims.CAVEAT and '"significantly" does not' in by_key["claim-energy"].evidence


def test_cylindrical_rule_decides_each_way():
    """Closed cases of the rule: all indices lower holds; a reversal sharper than the reading's miss
    does not hold; one within it is inconclusive."""
    import pandas as pd

    t2 = pd.DataFrame([(c, q, p) for q in ("ISI", "RMSE(e)", "RMSE(e')") for c, p in (("bounded", 1.0), ("cylindrical", 1.1))],
                      columns=["controller", "quantity", "paper"])
    assert claims._cylindrical_claim(t2, {"ISI": True, "RMSE(e)": True, "RMSE(e')": True}, 0.5).verdict == claims.HOLDS
    assert claims._cylindrical_claim(t2, {"ISI": True, "RMSE(e)": True, "RMSE(e')": False}, 0.05).verdict == claims.FAILS
    assert claims._cylindrical_claim(t2, {"ISI": True, "RMSE(e)": True, "RMSE(e')": False}, 0.5).verdict == claims.INCONCLUSIVE


# --------------------------------------------------------------------------- the digital chapter's verdicts
def _setting():
    import dataclasses
    from omnitrack.book.studies import protocol
    return dataclasses.replace(protocol.DIGITAL, seeds=(1, 2, 3, 4))


DIGITAL_SETTING = _setting()


def _digital_frames(exact_fails_at, difference_fails_at, hold_rate, predicted_rate, bounded_settled, bounded_mean,
                    retuned_baseline=0.003, sensor_baseline=0.003):
    import pandas as pd
    from omnitrack.book.claims import BASELINES
    rates = (10.0, 12.0)
    breakdown = pd.DataFrame([{"rate": r, "delay": 0.0, "velocity": v, "damping_ratio": 22.0 / r,
                               "late_error": float("inf") if r in fails else 0.01}
                              for r in rates for v, fails in (("exact", exact_fails_at),
                                                              ("difference", difference_fails_at))])
    needed = pd.DataFrame([{"scenario": "paper", "law": "bounded", "implementation": i, "delay": d, "rate": rate}
                           for i, rate in (("hold", hold_rate), ("reference", predicted_rate)) for d in (0, 1)])
    realistic = {}
    for key, baseline in (("compensated", 0.003), ("uncompensated", 0.003), ("retuned", retuned_baseline),
                          ("sensor", sensor_baseline)):
        rows = [{"law": "bounded", "gains": g, "runs": 32, "settled": bounded_settled.get(key, 32),
                 "mean": bounded_mean} for g in ("paper", "tuned")]
        rows += [{"law": b, "gains": "tuned", "runs": 32, "settled": 32, "mean": baseline} for b in BASELINES]
        realistic[key] = pd.DataFrame(rows)
    return breakdown, needed, realistic


@pytest.mark.parametrize("exact, difference, verdict", [
    ((10.0,), (10.0,), "does not hold"), ((), (10.0,), "holds"), ((), (), "inconclusive")])
def test_the_breakdown_verdict_follows_its_rule(exact, difference, verdict):
    from omnitrack.book.claims import digital_claims
    frames = _digital_frames(exact, difference, 2000.0, 40.0, {}, 0.001)
    claims = digital_claims(*frames, setting=DIGITAL_SETTING, threshold=0.1)
    assert claims["digital-breakdown"].verdict == verdict
    words = claims["digital-breakdown"].evidence
    assert ("it fails at 10 Hz and tracks from 12 Hz" in words) == bool(exact or difference)


@pytest.mark.parametrize("hold, predicted, verdict", [(2000.0, 40.0, "does not hold"), (2000.0, 1500.0, "holds"),
                                                      (500.0, 40.0, "inconclusive")])
def test_the_kilohertz_verdict_follows_its_rule(hold, predicted, verdict):
    from omnitrack.book.claims import digital_claims
    frames = _digital_frames((10.0,), (10.0,), hold, predicted, {}, 0.001)
    assert digital_claims(*frames, setting=DIGITAL_SETTING, threshold=0.1)["digital-kilohertz"].verdict == verdict


@pytest.mark.parametrize("settled, mean, retuned, sensor, microcontroller, velocity", [
    ({}, 0.001, 0.003, 0.003, "holds", "holds"),
    ({"uncompensated": 20}, 0.001, 0.003, 0.0005, "holds with a caveat", "inconclusive"),
    ({}, 0.002, 0.0019, 0.003, "holds", "inconclusive"),  # within the margin: a tie
    ({"compensated": 30, "uncompensated": 20}, 0.002, 0.001, 0.003, "does not hold", "does not hold"),
])
def test_the_realistic_verdicts_follow_their_rules(settled, mean, retuned, sensor, microcontroller, velocity):
    from omnitrack.book.claims import digital_claims
    frames = _digital_frames((10.0,), (10.0,), 2000.0, 40.0, settled, mean, retuned, sensor)
    claims = digital_claims(*frames, setting=DIGITAL_SETTING, threshold=0.1)
    assert claims["digital-microcontroller"].verdict == microcontroller
    assert claims["digital-velocity"].verdict == velocity
    assert "20 ms" in claims["digital-velocity"].evidence and "8 starts, 4 seeds" in claims["digital-microcontroller"].evidence

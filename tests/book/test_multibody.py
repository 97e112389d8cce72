"""The second derivation of (2.6), by Kane's method in sympy.physics.mechanics (omnitrack.book.multibody).

Kane's method builds the robot from frames, rigid bodies, nonholonomic rolling constraints and
torque pairs; none of it comes from omnitrack.book.derivation's hand-written pipeline. Its A, B, P are
compared exactly (difference reduced by ``trig_reduce`` and ``simplify``, must be 0) with the
closed forms omnitrack implements (``world_frame_matrices``), with the Lagrange-d'Alembert
derivation (``derive_world_frame``) and with matrices written out by hand here. A deliberately
wrong variant, the wheels' spin inertia dropped, must not match.
"""
import os
import subprocess
import sys

import pytest
import sympy as sp

from omnitrack.book import derivation
from omnitrack.book import multibody as MB
from omnitrack.book.trig import trig_reduce

m0, m1, r, a, d, rho0, rho1, rho3, cv, alpha = (
    derivation.SYMBOLS[n] for n in ("m0", "m1", "r", "a", "d", "rho0", "rho1", "rho3", "cv", "alpha"))
q3, dq1, dq2, dq3 = (derivation.SYMBOLS[n] for n in ("q3", "dq1", "dq2", "dq3"))
dq, ddq, U = (sp.Matrix(derivation.VECTORS[n]) for n in ("dq", "ddq", "U"))

# ---- written out by hand: the wheels' spin inertia I3 = m1 rho3^2 enters A as I3 J^T J and B as
# I3 J^T J', with J^T J = diag(3/2, 3/2, 3 a^2) / r^2 and J^T J' = (3 / (2 r^2)) q3' [[0, 1, 0], [-1, 0, 0], [0, 0, 0]]
SPIN_A = sp.diag(3 * m1 * rho3**2 / (2 * r**2), 3 * m1 * rho3**2 / (2 * r**2), 3 * m1 * rho3**2 * a**2 / r**2)
SPIN_B = 3 * m1 * rho3**2 / (2 * r**2) * dq3 * sp.Matrix([[0, 1, 0], [-1, 0, 0], [0, 0, 0]])
J_BY_HAND = sp.Matrix([[sp.sin(q3 + t) / r, -sp.cos(q3 + t) / r, -a / r]
                       for t in (0, 2 * sp.pi / 3, 4 * sp.pi / 3)])


def is_zero(expr) -> bool:
    """pydy's test, ``simplify(M - M_expected) == zeros``, after the exact trigonometric reduction."""
    return sp.simplify(trig_reduce(expr)) == sp.zeros(*expr.shape)


@pytest.fixture(scope="module")
def kane():
    return MB.kane_derivation()


@pytest.fixture(scope="module")
def spinless():
    return MB.kane_derivation(wheel_spin=False)


@pytest.mark.parametrize("name", ["A", "B", "P"])
def test_kane_equals_the_closed_forms_omnitrack_implements(kane, name):
    """(2.6): Kane's A, B, P are world_frame_matrices()' (omnitrack.model's closed forms), entry by entry."""
    assert is_zero(kane.matrices[name] - derivation.world_frame_matrices()[name])


@pytest.mark.parametrize("name", ["A", "B", "P"])
def test_kane_equals_the_lagrange_dalembert_derivation(kane, name):
    """The two derivations (Kane's method, the chapter's Lagrange-d'Alembert pipeline) agree exactly."""
    world = derivation.derive_world_frame()
    assert is_zero(kane.matrices[name] - getattr(world, name))


def test_dropping_the_wheel_spin_inertia_breaks_the_agreement(kane, spinless):
    """The comparison has teeth: without m1 rho3^2 about the axles, A and B differ from (2.6) by
    exactly the hand-written spin terms I3 J^T J and I3 J^T J'; P, which holds no inertia, does not."""
    closed = derivation.world_frame_matrices()
    assert not is_zero(spinless.A - closed["A"])
    assert not is_zero(spinless.B - closed["B"])
    assert is_zero(spinless.P - closed["P"])
    assert is_zero(kane.A - spinless.A - SPIN_A)
    assert is_zero(kane.B - spinless.B - SPIN_B)


def test_rolling_constraints_give_the_kinematics(kane):
    """(2.1)-(2.3): Kane's velocity constraints solve to phi' = J q' with rows (1/r)(sin, -cos, -a), and P = r J^T."""
    assert is_zero(kane.wheel_rates - J_BY_HAND)
    assert is_zero(kane.P - r * J_BY_HAND.T)
    dphi = sp.Matrix(derivation.VECTORS["dphi"])
    # each constraint is r phi_j' + (v_Cj . tau_j): zero exactly when phi' = J q'
    assert is_zero(kane.rolling_constraints.subs(dict(zip(dphi, J_BY_HAND * dq))))
    assert kane.rolling_constraints.jacobian(dphi) == r * sp.eye(3)


def test_the_reduced_equations_are_the_world_frame_form(kane):
    """The reduced Kane equations are A q'' + B q' - P U and do not depend on the wheel angles (axisymmetric wheels)."""
    assert is_zero(kane.equations - (kane.A * ddq + kane.B * dq - kane.P * U))
    assert kane.equations.free_symbols.isdisjoint(derivation.VECTORS["phi"])


def test_mass_matrix_before_the_reduction(kane):
    """KanesMethod's 6 x 6 mass matrix: the rigid bodies' block (m_s, no spin) and the constraint rows (-r J, r E)."""
    ms = m0 + 3 * m1
    rigid = sp.Matrix([[ms, 0, -m0 * d * sp.sin(alpha + q3)], [0, ms, m0 * d * sp.cos(alpha + q3)],
                       [-m0 * d * sp.sin(alpha + q3), m0 * d * sp.cos(alpha + q3),
                        m0 * (d**2 + rho0**2) + 3 * m1 * (rho1**2 + a**2)]])
    assert is_zero(kane.mass_matrix[:3, :3] - rigid)
    assert is_zero(kane.mass_matrix[:3, 3:] - m1 * rho3**2 * J_BY_HAND.T)
    assert is_zero(kane.mass_matrix[3:, :] - sp.Matrix.hstack(-r * J_BY_HAND, r * sp.eye(3)))


def test_paper_parameters_read_off_kane(kane, spinless):
    """m, m2, Is, h, s(q3), c(q3) read off every entry of (2.6) that holds them equal derived_parameters();
    without the spin inertia exactly m, m2 and Is change."""
    rows = MB.parameter_agreement(kane, derivation.derived_parameters(), variant=spinless)
    assert [row["name"] for row in rows] == ["m", "m2", "Is", "h", "s", "c"]
    assert all(row["agrees"] for row in rows)
    assert {row["name"] for row in rows if not row["variant agrees"]} == {"m", "m2", "Is"}
    assert rows[1]["read off as"] == "B₁₂/q̇₃ = −B₂₁/q̇₃"


def test_parameter_agreement_can_fail(kane):
    """A wrong expected value (m without the wheels' spin share) is reported as disagreeing."""
    wrong = {**derivation.derived_parameters(), "m": m0 + 3 * m1}
    rows = {row["name"]: row["agrees"] for row in MB.parameter_agreement(kane, wrong)}
    assert rows == {"m": False, "m2": True, "Is": True, "h": True, "s": True, "c": True}


def test_velocity_matrix_rejects_terms_without_the_form():
    """B(q3, q3') q' has no term in q1'^2, q1' q2', or free of q'."""
    for b in (dq1**2, dq1 * dq2, sp.Integer(1) + dq1):
        with pytest.raises(ValueError, match="not B"):
            MB.velocity_matrix(sp.Matrix([b]))


def test_kane_derivation_checks_its_argument():
    with pytest.raises(TypeError, match="`wheel_spin`"):
        MB.kane_derivation(wheel_spin=1)


def test_result_does_not_depend_on_the_hash_seed():
    """The derivation runs in fresh interpreters under PYTHONHASHSEED 1 and 3: identical A, B, P."""
    code = ("from omnitrack.book.multibody import kane_derivation; import sympy; k = kane_derivation(); "
            "print(sympy.srepr((k.A, k.B, k.P)))")
    runs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                             env={**os.environ, "PYTHONHASHSEED": seed}) for seed in ("1", "3")]
    outputs = [run.communicate(timeout=120)[0] for run in runs]
    assert [run.returncode for run in runs] == [0, 0]
    assert outputs[0] == outputs[1] and outputs[0].startswith("(ImmutableDenseMatrix")


def test_import_omnitrack_does_not_import_multibody():
    code = "import sys, omnitrack; print('omnitrack.book.multibody' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"

"""The Butcher tableau the compiled integrator runs is a consistent 8th-order Dormand-Prince 8(5,3).

The integrator runs scipy's ``scipy.integrate.DOP853`` coefficients, written out in
``omnitrack/_tableau.py``. The first test checks them against scipy's public class attributes,
entry by entry; the others pin what the integrator needs of them by properties that hold for the method (Hairer, Norsett & Wanner, Solving
ODEs I, section II.5) rather than by copying numbers: the quadrature order conditions of an
8th-order method, row sums equal to the nodes, error weights that annihilate constants, and the
dense-output stages inside the step.
"""
import math

import numpy as np
import pytest

from omnitrack import _tableau


@pytest.mark.parametrize("name", ["A", "B", "C", "E3", "E5", "D", "A_EXTRA", "C_EXTRA"])
def test_written_out_tableau_is_scipys_bit_for_bit(name):
    """Every coefficient of _tableau.py equals scipy's DOP853 attribute exactly (no rounding in the copy)."""
    from scipy.integrate import DOP853

    np.testing.assert_array_equal(getattr(_tableau, name), getattr(DOP853, name))
    assert _tableau.N_STAGES == DOP853.n_stages


def test_shapes():
    n = _tableau.N_STAGES
    assert n == 12
    assert _tableau.A.shape == (n, n) and _tableau.B.shape == (n,) and _tableau.C.shape == (n,)
    assert _tableau.E3.shape == (n + 1,) and _tableau.E5.shape == (n + 1,)
    assert _tableau.A_EXTRA.shape == (3, n + 4) and _tableau.C_EXTRA.shape == (3,)
    assert _tableau.D.shape == (4, n + 4)


@pytest.mark.parametrize("k", range(8))
def test_quadrature_order_conditions(k):
    """sum_i b_i c_i^k = 1/(k+1) for k = 0..7: the weights integrate polynomials of degree 7 exactly."""
    assert math.isclose(float(_tableau.B @ _tableau.C**k), 1.0 / (k + 1), rel_tol=1e-13, abs_tol=1e-15)


def test_order_is_not_higher_than_eight():
    """The degree-8 condition fails (the method is of order 8, not 9): the test above can fail."""
    assert abs(float(_tableau.B @ _tableau.C**8) - 1.0 / 9) > 1e-8


def test_row_sums_are_the_nodes():
    np.testing.assert_allclose(_tableau.A.sum(axis=1), _tableau.C, rtol=0, atol=1e-14)
    np.testing.assert_allclose(_tableau.A_EXTRA.sum(axis=1), _tableau.C_EXTRA, rtol=0, atol=1e-14)


def test_explicit_and_error_estimators_vanish_on_constants():
    assert np.all(np.triu(_tableau.A) == 0.0)
    assert abs(_tableau.E5.sum()) < 1e-14 and abs(_tableau.E3.sum()) < 1e-14
    assert np.any(_tableau.E5 != 0.0) and np.any(_tableau.E3 != 0.0)


def test_dense_output_stages_lie_inside_the_step():
    assert np.all((_tableau.C_EXTRA > 0) & (_tableau.C_EXTRA < 1))
    assert _tableau.C[0] == 0.0 and _tableau.C[-1] == 1.0 and np.all((_tableau.C >= 0) & (_tableau.C <= 1))


def test_written_out_sums_are_the_tableaus():
    """``_stages.py`` is what ``_tableau.stage_source()`` writes from the coefficients above."""
    import pathlib

    from omnitrack import _stages

    assert pathlib.Path(_stages.__file__).read_text() == _tableau.stage_source()


def test_written_out_sums_equal_the_loops_over_the_tableau():
    """Each written-out sum equals the loop over the full row of coefficients, zeros included."""
    from omnitrack import _stages

    rng = np.random.default_rng(8)
    n, h = 11, 0.37
    K = rng.normal(size=(_tableau.N_STAGES + 4, n))
    y = rng.normal(size=n)
    out = np.empty(n)
    for s in range(1, _tableau.N_STAGES):
        _stages.stage_state(s, y, h, K, out)
        np.testing.assert_array_equal(out, y + h * sum(_tableau.A[s, j] * K[j] for j in range(s)))
    _stages.solution(y, h, K, out)
    np.testing.assert_array_equal(out, y + h * sum(_tableau.B[j] * K[j] for j in range(_tableau.N_STAGES)))
    for s in range(3):
        stage = _tableau.N_STAGES + 1 + s
        _stages.extra_stage_state(s, y, h, K, out)
        np.testing.assert_array_equal(out, y + h * sum(_tableau.A_EXTRA[s, j] * K[j] for j in range(stage)))
    scale = 1e-6 + np.abs(y) * 1e-6
    e5 = sum(_tableau.E5[j] * K[j] for j in range(_tableau.N_STAGES + 1)) / scale
    e3 = sum(_tableau.E3[j] * K[j] for j in range(_tableau.N_STAGES + 1)) / scale
    err5, err3 = float(np.sum(e5**2)), float(np.sum(e3**2))
    assert math.isclose(_stages.error_norm(K, h, scale), h * err5 / math.sqrt((err5 + 0.01 * err3) * n), rel_tol=1e-14)
    F = np.empty((7, n))
    y_new = rng.normal(size=n)
    _stages.dense_coefficients(y, y_new, K[0], h, K, F)
    for p in range(4):
        np.testing.assert_array_equal(F[3 + p], h * sum(_tableau.D[p, j] * K[j] for j in range(_tableau.N_STAGES + 4)))

"""RobotParameters: the paper's set (4.1), its derived quantities and validation on construction."""
import dataclasses
import math

import numpy as np
import pytest

from omnitrack import RobotParameters
from omnitrack.parameters import KERNEL_FIELDS

PAPER_FIELDS = dict(m0=20.0, m1=1.0, r=0.1, a=0.25, d=0.05, alpha=math.pi / 6,
                    rho0=0.17, rho1=0.05, rho3=0.07, cv=6e-2)
POSITIVE_FIELDS = ("m0", "m1", "r", "a", "rho0", "rho1", "rho3", "cu")
ALL_FIELDS = tuple(PAPER_FIELDS) + ("cu",)


def test_paper_fields_are_the_set_4_1(params):
    """Reference: Eq. (4.1) of the paper, with cv = 6e-2 fixed by h = 3 cv / (2 r^2) = 9 (Sect. 4)."""
    for name, value in PAPER_FIELDS.items():
        assert getattr(params, name) == pytest.approx(value, rel=1e-15)  # cv goes through h = 9
    assert params.cu == 1.0 and params.h == 9.0


def test_paper_derived_parameters_by_hand(params):
    """Reference: closed forms of Sect. 2 evaluated by hand for (4.1).

    ms = 20 + 3 = 23; m2 = 3 * 1 * 0.07^2 / (2 * 0.1^2) = 0.0147 / 0.02 = 0.735;
    m = 23.735; h = 3 * 0.06 / (2 * 0.01) = 9;
    Is = 20 (0.05^2 + 0.17^2) + 3 (0.05^2 + 0.25^2) + 3 * 0.07^2 * 0.25^2 / 0.1^2
       = 0.628 + 0.195 + 0.091875 = 0.914875; m0 d = 1.
    """
    assert params.ms == pytest.approx(23.0, rel=1e-15)
    assert params.m2 == pytest.approx(0.735, rel=1e-14)
    assert params.m == pytest.approx(23.735, rel=1e-14)
    assert params.h == pytest.approx(9.0, rel=1e-14)
    assert params.Is == pytest.approx(0.914875, rel=1e-14)
    assert params.m0d == pytest.approx(1.0, rel=1e-15)


def test_displaced_mass_functions(params):
    """Reference: closed forms c(q3) = m0 d cos(alpha + q3), s(q3) = m0 d sin(alpha + q3) (Sect. 2)."""
    q3 = np.linspace(-7.0, 7.0, 29)
    np.testing.assert_allclose(params.c(q3), np.cos(math.pi / 6 + q3), rtol=0, atol=1e-15)
    np.testing.assert_allclose(params.s(q3), np.sin(math.pi / 6 + q3), rtol=0, atol=1e-15)
    assert params.c(0.0) == pytest.approx(math.sqrt(3) / 2, rel=1e-15)
    assert params.s(0.0) == pytest.approx(0.5, rel=1e-15)


@pytest.mark.parametrize("h", [0.0, 9.0, 30.0, 64.101, 70.0, 1e4])
def test_with_damping_sets_h_and_nothing_else(params, h):
    """Reference: h = 3 cv / (2 r^2) inverted by hand, cv = 2 r^2 h / 3; other fields unchanged."""
    damped = params.with_damping(h)
    assert damped.h == pytest.approx(h, rel=1e-14, abs=1e-300)
    assert damped.cv == pytest.approx(2 * 0.1**2 * h / 3, rel=1e-14, abs=1e-300)
    for name in ALL_FIELDS:
        if name != "cv":
            assert getattr(damped, name) == getattr(params, name)
    assert params.h == pytest.approx(9.0)  # the original is untouched (frozen)
    assert RobotParameters.paper(h=h) == damped


def test_frozen(params):
    """Parameters are a frozen dataclass (STYLE.md item 2)."""
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.m0 = 3.0


def test_kernel_vector_and_as_dict(params):
    """Reference: ``KERNEL_FIELDS`` order m, m2, Is, m0d, alpha, h, a read off the properties."""
    assert KERNEL_FIELDS == ("m", "m2", "Is", "m0d", "alpha", "h", "a")
    np.testing.assert_array_equal(params.kernel_vector(),
                                  [params.m, params.m2, params.Is, params.m0d, params.alpha, params.h,
                                   params.a])
    record = params.as_dict()
    assert record["m0"] == 20.0 and record["h"] == pytest.approx(9.0)
    assert set(record) >= set(ALL_FIELDS) | {"ms", "m2", "m", "Is", "h"}


def test_zero_offset_and_zero_damping_are_valid():
    """d = 0 (centered mass), cv = 0 (no back-EMF) and any finite alpha are admissible values."""
    p = RobotParameters(**{**PAPER_FIELDS, "d": 0.0, "cv": 0.0, "alpha": -4.0})
    assert p.m0d == 0.0 and p.h == 0.0
    assert np.all(p.c(np.linspace(0, 3, 4)) == 0.0)


def _with(**change):
    return RobotParameters(**{**PAPER_FIELDS, **change})


@pytest.mark.parametrize("name", POSITIVE_FIELDS)
@pytest.mark.parametrize("value", [0.0, -1.0, -1e-300])
def test_nonpositive_masses_lengths_radii_raise(name, value):
    """Masses, lengths, radii and radii of inertia must be strictly positive."""
    with pytest.raises(ValueError, match=rf"`{name}` must be positive"):
        _with(**{name: value})


@pytest.mark.parametrize("name", ALL_FIELDS)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float64("nan")])
def test_nonfinite_values_raise(name, value):
    """NaN and infinities are refused in every field, and the message names the field."""
    with pytest.raises(ValueError, match=rf"`{name}` must be finite"):
        _with(**{name: value})


@pytest.mark.parametrize("name, value", [("d", -0.01), ("cv", -1e-3), ("cv", -1.0)])
def test_negative_offset_or_damping_raise(name, value):
    """d (a distance) and cv (damping) may be zero but not negative."""
    with pytest.raises(ValueError, match=rf"`{name}` must be non-negative"):
        _with(**{name: value})


@pytest.mark.parametrize("name", ALL_FIELDS)
@pytest.mark.parametrize("value", [True, False])
def test_bools_raise_type_error(name, value):
    """A bool is not a physical quantity, although Python treats it as an int."""
    with pytest.raises(TypeError, match=rf"`{name}` must be a real number, got a bool"):
        _with(**{name: value})


@pytest.mark.parametrize("name", ["m0", "a", "alpha", "cv"])
@pytest.mark.parametrize("value", [None, [1.0, 2.0], object(), 1j])
def test_non_numbers_raise_type_error(name, value):
    """Values that are not real numbers raise TypeError naming the field."""
    with pytest.raises(TypeError, match=rf"`{name}` must be a real number"):
        _with(**{name: value})


def test_numpy_scalars_are_accepted_as_floats():
    """numpy scalars are stored as plain floats."""
    p = _with(m0=np.float32(20.0), m1=np.int64(1))
    assert type(p.m0) is float and type(p.m1) is float and p.m == pytest.approx(23.735)


@pytest.mark.parametrize("h, error", [(-1.0, ValueError), (-1e-12, ValueError), (math.nan, ValueError),
                                      (math.inf, ValueError), (True, TypeError), (None, TypeError)])
def test_with_damping_rejects_bad_h(params, h, error):
    """with_damping(h) needs a finite h >= 0, and the message names `h`."""
    with pytest.raises(error, match=r"`h`"):
        params.with_damping(h)
    if h is not None:  # paper(h=None) means "the paper's h"
        with pytest.raises(error, match=r"`h`"):
            RobotParameters.paper(h=h)


def test_replace_revalidates(params):
    """Variants made with dataclasses.replace (STYLE.md item 2) are validated as well."""
    with pytest.raises(ValueError, match=r"`rho3`"):
        dataclasses.replace(params, rho3=-0.07)


def test_replace_checks_each_field_and_keeps_h_when_asked():
    p = RobotParameters.paper()
    assert p.replace(d=0.0).m0d == 0.0 and p.replace(d=0.0).Is < p.Is
    moved = p.replace(r=0.12, h=9.0)
    assert moved.r == 0.12 and moved.h == pytest.approx(9.0, rel=1e-15)
    assert p.replace(r=0.12).h != pytest.approx(9.0)        # cv kept, so h changes with r
    assert p.replace() == p
    with pytest.raises(ValueError, match="`m0` must be positive"):
        p.replace(m0=-1.0)
    with pytest.raises(ValueError, match="`alpha` must be finite"):
        p.replace(alpha=float("nan"))
    with pytest.raises(ValueError, match="`h` must be non-negative"):
        p.replace(h=-2.0)
    with pytest.raises(TypeError, match="unknown field 'mass'"):
        p.replace(mass=3.0)
    with pytest.raises(TypeError, match="as `cv` or as `h`, not both"):
        p.replace(cv=0.1, h=9.0)

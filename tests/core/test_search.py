"""The one threshold search of the package: vectorized bisection over many brackets at once."""
import math

import numpy as np
import pytest

from omnitrack._search import Brackets, bisect_brackets, least_holding


class Recorder:
    """A predicate ``x >= thresholds[index]`` that records every call."""

    def __init__(self, thresholds):
        self.thresholds = np.asarray(thresholds, dtype=float)
        self.calls = []

    def __call__(self, x, index):
        self.calls.append((x.copy(), index.copy()))
        return x >= self.thresholds[index]


# --------------------------------------------------------------------------- stopping rules
def test_absolute_width():
    holds = Recorder([0.3141])
    found = bisect_brackets(holds, 0.0, 1.0, xtol=1e-4)
    assert isinstance(found, Brackets)
    assert found.lo[0] < 0.3141 <= found.hi[0] and found.hi[0] - found.lo[0] <= 1e-4
    assert found.rounds == len(holds.calls) == math.ceil(math.log2(1e4)) == found.evaluations[0]
    assert holds.calls[0][0].tolist() == [0.5] and holds.calls[1][0].tolist() == [0.25]


def test_xtol_zero_narrows_to_adjacent_floats():
    found = bisect_brackets(Recorder([1 / 3]), 0.0, 1.0, xtol=0.0)
    lo, hi = found.lo[0], found.hi[0]
    assert lo < 1 / 3 <= hi and np.nextafter(lo, 2.0) == hi
    assert 50 < found.rounds < 60


def test_relative_width_with_geometric_midpoints():
    holds = Recorder([123.0])
    found = bisect_brackets(holds, 1.0, 1e4, midpoint="geometric", rel_tol=1e-3)
    assert found.lo[0] < 123.0 <= found.hi[0] and found.hi[0] / found.lo[0] <= 1 + 1e-3
    assert holds.calls[0][0][0] == math.sqrt(1.0 * 1e4) == 100.0
    # each round halves log(hi/lo): from log 1e4 to at most log 1.001
    assert found.rounds == math.ceil(math.log2(math.log(1e4) / math.log(1.001)))


def test_fixed_number_of_iterations():
    holds = Recorder([0.7, 0.2])
    found = bisect_brackets(holds, [0.0, 0.0], [1.0, 1.0], iterations=6)
    assert found.rounds == 6 and found.evaluations.tolist() == [6, 6]
    assert found.hi - found.lo == pytest.approx(np.full(2, 2.0 ** -6))
    assert np.all(found.lo < [0.7, 0.2]) and np.all([0.7, 0.2] <= found.hi)
    assert all(index.tolist() == [0, 1] for _, index in holds.calls)
    none = Recorder([0.5])
    assert bisect_brackets(none, 0.0, 1.0, iterations=0).hi.tolist() == [1.0] and none.calls == []


def test_arithmetic_midpoint_is_the_exact_mean():
    holds = Recorder([0.0])
    bisect_brackets(holds, 0.1, 0.7, iterations=1)
    assert holds.calls[0][0][0] == 0.5 * (0.1 + 0.7)


def test_max_rounds_caps_the_narrowing():
    found = bisect_brackets(Recorder([0.5]), 0.0, 1.0, xtol=1e-9, max_rounds=3)
    assert found.rounds == 3 and found.hi[0] - found.lo[0] == 0.125


def test_a_bracket_already_narrow_costs_nothing():
    holds = Recorder([0.5])
    found = bisect_brackets(holds, 0.49, 0.51, xtol=0.1)
    assert holds.calls == [] and found.rounds == 0 and (found.lo[0], found.hi[0]) == (0.49, 0.51)


# --------------------------------------------------------------------------- several brackets
def test_several_brackets_advance_together_and_stop_independently():
    holds = Recorder([2.0, 50.0, 700.0])
    found = bisect_brackets(holds, [1.0, 10.0, 1.0], [4.0, 100.0, 1000.0], midpoint="geometric",
                            rel_tol=0.01)
    assert np.all(found.lo < holds.thresholds) and np.all(holds.thresholds <= found.hi)
    assert np.all(found.hi / found.lo <= 1.01)
    assert holds.calls[0][1].tolist() == [0, 1, 2]            # one call per round for all
    assert holds.calls[-1][1].tolist() == [2]                 # the widest bracket finishes last
    assert found.evaluations.tolist() == [sum(0 in i for _, i in holds.calls),
                                          sum(1 in i for _, i in holds.calls), len(holds.calls)]
    assert found.evaluations[0] < found.evaluations[2]


def test_the_predicate_may_keep_per_bracket_records():
    """The verdicts of a call apply as soon as it returns: a record of the value at each bracket's
    lower end, kept by the predicate, stays consistent with the bracket (as basin_edges does)."""
    f = np.floor                              # a step function; the edge of interest is where it changes
    lo, hi = np.array([0.2, 2.5]), np.array([1.3, 3.9])
    below = f(lo)

    def changes(x, index):
        moved = f(x) != below[index]
        below[index] = np.where(moved, below[index], f(x))
        return moved

    found = bisect_brackets(changes, lo, hi, iterations=30)
    assert found.lo == pytest.approx([1.0, 3.0], abs=1e-8) and below.tolist() == [0.0, 2.0]


def test_non_monotone_predicate_gives_a_switch():
    def holds(x, index):
        return (x > 0.7) | ((x > 0.2) & (x < 0.4))

    found = bisect_brackets(holds, 0.0, 1.0, xtol=1e-6)
    i = np.zeros(1, dtype=int)
    assert not holds(found.lo, i)[0] and holds(found.hi, i)[0] and found.hi[0] - found.lo[0] <= 1e-6


def test_no_brackets_no_calls():
    found = bisect_brackets(Recorder([]), [], [], xtol=1e-3)
    assert found.lo.size == 0 and found.rounds == 0


# --------------------------------------------------------------------------- multisection
def test_multisection():
    holds = Recorder([0.3141, 0.9])
    found = bisect_brackets(holds, [0.0, 0.0], [1.0, 1.0], xtol=1e-4, points=4)
    x, index = holds.calls[0]
    assert index.tolist() == [0, 0, 0, 0, 1, 1, 1, 1]
    assert x[:4].tolist() == np.linspace(0.0, 1.0, 6)[1:-1].tolist()
    assert np.all(found.hi - found.lo <= 1e-4) and np.all(found.lo < [0.3141, 0.9])
    assert np.all([0.3141, 0.9] <= found.hi)
    assert found.rounds == math.ceil(math.log(1e4) / math.log(5))
    assert found.evaluations.tolist() == [4 * found.rounds] * 2


def test_geometric_multisection():
    holds = Recorder([5.0])
    bisect_brackets(holds, 1.0, 1000.0, midpoint="geometric", iterations=1, points=2)
    assert holds.calls[0][0] == pytest.approx([10.0, 100.0], rel=1e-12)


# --------------------------------------------------------------------------- expansion
def test_expansion_grows_hi_until_the_predicate_holds():
    holds = Recorder([37.0, 0.5])
    found = bisect_brackets(holds, [0.0, 0.0], [1.0, 1.0], xtol=1e-6, expand=2.0)
    expanded = [x.tolist() for x, _ in holds.calls[:6]]
    assert expanded == [[1.0, 1.0], [2.0], [4.0], [8.0], [16.0], [32.0]]
    assert holds.calls[6][0].tolist() == [64.0]
    assert holds.calls[7][0].tolist() == [48.0, 0.5]         # from [32, 64] and the unexpanded [0, 1]
    assert found.lo == pytest.approx([37.0, 0.5], abs=1e-6) and np.all(found.hi >= [37.0, 0.5])
    assert not found.unbounded.any()


def test_expansion_gives_up_beyond_its_limit():
    holds = Recorder([1e9, 3.0])
    found = bisect_brackets(holds, [0.0, 0.0], [1.0, 1.0], xtol=1e-3, expand=10.0, expand_limit=1e6)
    assert found.unbounded.tolist() == [True, False]
    assert found.hi[0] == math.inf and found.lo[0] == 1e6
    assert max(x.max() for x, _ in holds.calls) == 1e6     # nothing beyond the limit is evaluated
    assert all(0 not in index for _, index in holds.calls[7:])  # the unbounded one is not bisected


def test_expansion_without_limit_stops_at_overflow():
    found = bisect_brackets(lambda x, i: np.zeros(x.shape, bool), 0.0, 1.0, xtol=1e-3, expand=1e100)
    assert found.unbounded.tolist() == [True] and found.rounds == 4   # at 1, 1e100, 1e200, 1e300
    assert found.lo[0] == 1e300


# --------------------------------------------------------------------------- the scalar case
def test_least_holding():
    x = least_holding(lambda v: v * v >= 2.0, 0.0, 1.0)
    assert x * x >= 2.0 and np.nextafter(x, 0.0) ** 2 < 2.0
    assert least_holding(lambda v: v >= -1.0, 0.0, 1.0) == 0.0
    assert least_holding(lambda v: v >= 1e20, 0.0, 1.0, expand_limit=1e12) == math.inf
    assert least_holding(lambda v: v >= 3e5, 1.0, 2.0, expand=4.0) == 3e5


# --------------------------------------------------------------------------- bad input
def always(x, index):
    return np.ones(x.shape, dtype=bool)


@pytest.mark.parametrize("args, kwargs, match", [
    ((0.0, 1.0), {}, r"exactly one stopping rule .* got none"),
    ((0.0, 1.0), dict(xtol=1e-3, iterations=3), r"exactly one stopping rule .* `xtol`, `iterations`"),
    ((1.0, 0.0), dict(xtol=1e-3), r"lo < hi"),
    ((0.5, 0.5), dict(xtol=1e-3), r"lo < hi"),
    ((math.nan, 1.0), dict(xtol=1e-3), r"`lo` must be finite"),
    ((0.0, math.inf), dict(xtol=1e-3), r"`hi` must be finite"),
    (([0.0, 0.0], [1.0, 1.0, 1.0]), dict(xtol=1e-3), r"`lo` and `hi` must have one length"),
    (([[0.0]], [[1.0]]), dict(xtol=1e-3), r"one-dimensional"),
    ((0.0, 1.0), dict(xtol=-1.0), r"`xtol` must be non-negative"),
    ((1.0, 2.0), dict(rel_tol=0.0), r"`rel_tol` must be positive"),
    ((0.0, 1.0), dict(rel_tol=1e-3), r"`lo` must be positive for a relative width"),
    ((0.0, 1.0), dict(xtol=1e-3, midpoint="geometric"), r"`lo` must be positive for geometric"),
    ((0.0, 1.0), dict(xtol=1e-3, midpoint="harmonic"), r"`midpoint` must be one of"),
    ((0.0, 1.0), dict(iterations=-1), r"`iterations` must be a non-negative integer"),
    ((0.0, 1.0), dict(iterations=2.5), r"`iterations`"),
    ((0.0, 1.0), dict(xtol=1e-3, points=0), r"`points` must be a positive integer"),
    ((0.0, 1.0), dict(xtol=1e-3, max_rounds=-1), r"`max_rounds`"),
    ((0.0, 1.0), dict(xtol=1e-3, expand=1.0), r"`expand` must exceed 1"),
    ((-2.0, -1.0), dict(xtol=1e-3, expand=2.0), r"`hi` must be positive to be expanded"),
    ((0.0, 1.0), dict(xtol=1e-3, expand=2.0, expand_limit=-5.0), r"`expand_limit` must be positive"),
])
def test_bad_input_is_refused_naming_the_argument(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        bisect_brackets(always, *args, **kwargs)


def test_bad_types_are_refused():
    with pytest.raises(TypeError, match="`holds` must be callable"):
        bisect_brackets("x >= 0.5", 0.0, 1.0, xtol=1e-3)
    with pytest.raises(TypeError, match="`lo` and `hi` must be real numbers"):
        bisect_brackets(always, "a", 1.0, xtol=1e-3)
    with pytest.raises(TypeError, match="`holds` must be callable"):
        least_holding(None, 0.0, 1.0)


@pytest.mark.parametrize("bad", [
    lambda x, i: np.array([True]),                        # one verdict for several points
    lambda x, i: np.ones((x.size, 1), dtype=bool),        # a column
    lambda x, i: True,                                    # a scalar
])
def test_a_predicate_of_the_wrong_shape_is_refused(bad):
    with pytest.raises(ValueError, match=r"`holds` returned shape .* one bool per point"):
        bisect_brackets(bad, [0.0, 0.0], [1.0, 1.0], xtol=1e-3)


def test_a_predicate_returning_numbers_is_refused():
    with pytest.raises(ValueError, match=r"`holds` must return a bool array, got dtype float64"):
        bisect_brackets(lambda x, i: x - 0.5, 0.0, 1.0, xtol=1e-3)
    with pytest.raises(ValueError, match=r"`holds` returned shape"):  # also in the expansion phase
        bisect_brackets(lambda x, i: np.array([True, False]), 0.0, 1.0, xtol=1e-3, expand=2.0)

"""Property-based tests of the public API: generated states, parameters, gains, references, output
grids and control laws (Python functions and a few compiled ones), valid and invalid.

Every generated case is a :class:`Call`: the call as Python source (hypothesis prints it for a
failing case: it is the reproducer), the function that makes it, whether it is invalid and, if so,
the arguments one of which its refusal must name. The rules every case must satisfy:

- **invalid**: it ends within its time limit in ValueError, TypeError or SimulationError, raised by
  omnitrack's own code (the last frame of its traceback is a file of the package, not of numpy,
  scipy or numba), whose message names the offending argument in backticks (the package's
  convention: "`q_initial` must ..."), or a law by its name (a law's own exception may be chained
  as ``__cause__``);
- **valid**: a finite result (indices, final states, the states on the grid and the inputs), and
  in a batch finite values in every run whose status is ok.

Some properties add what the core's contract promises for laws that misbehave (a NaN, a raise, a
write into an argument: a SimulationError naming the law, or in a batch that records failures a
"non-finite" status for exactly the runs at fault), for the memory of an output grid
(``memory_share``) and for results as values (pickled and compared with ``==``).

Each case runs under ``faulthandler.dump_traceback_later(HANG_SECONDS, exit=True)``, so that a hang
ends the session with a traceback (on the real stderr) instead of hanging CI; the few cases that are
known to be able to run for hours run in a forked child that is killed after its limit. The cases
are counted per property in conftest's ``property_report`` (``OMNITRACK_PROPERTY_REPORT=FILE``
writes it as JSON). In CI the cases are derandomized and their number fixed per property (profile
``properties``); ``OMNITRACK_HYPOTHESIS_PROFILE=thorough`` draws 1000 random ones per property.

The compiled laws are defined once, at module scope, and compiled by the ``warm`` fixture (a
compiled law costs one compilation of the integrator, several seconds), outside the cases' limits.
"""
from __future__ import annotations

import builtins
import faulthandler
import math
import os
import pickle
import re
import select
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Callable

import numba
import numpy as np
import pytest
from hypothesis import event, given, settings, strategies as st
from hypothesis.errors import InvalidArgument

import omnitrack
from omnitrack import (BatchResult, BoundedController, CallableReference, ComputedTorqueController, ControlLaw,
                       CylindricalController, HarmonicReference, PDPlusController, RobotParameters, SampledReference,
                       SampledRun, SimulationError, SimulationResult, UnboundedController, gyro_damping_matrix,
                       input_matrix_inverse, lawkit, make_controller, mass_matrix, simulate, simulate_sampled)

PACKAGE = Path(omnitrack.__file__).resolve().parent
PROFILE = os.environ.get("OMNITRACK_HYPOTHESIS_PROFILE")

#: A case still running after this long ends the session with a traceback (faulthandler).
HANG_SECONDS = 60.0
#: An invalid case is refused, or fails, within this (it is checked before any work, or fails early).
REFUSAL_SECONDS = 2.0
#: A law that returns NaN at t = 0 fails "well under a second".
AT_ONCE_SECONDS = 0.5
#: A valid case (a short run: t_final of 0.5-2 s at rtol 1e-6-1e-8) ends within this.
VALID_SECONDS = 10.0


def examples(n: int, cap: int | None = None, **options):
    """A property's settings: ``n`` derandomized cases under the profile ``properties`` (CI), or the
    profile ``OMNITRACK_HYPOTHESIS_PROFILE`` names (``thorough``: 1000 random cases, at most ``cap``
    for a property whose cases cost seconds each)."""
    if PROFILE is None:
        try:
            profile = settings.get_profile("properties")  # registered by tests/conftest.py
        except InvalidArgument:  # imported outside pytest, e.g. to run a reproducer
            profile = settings(derandomize=True, deadline=None, database=None)
        return settings(profile, max_examples=n, **options)
    profile = settings.get_profile(PROFILE)
    if cap is not None:
        options["max_examples"] = min(profile.max_examples, cap)
    return settings(profile, **options)


# =========================================================================== cases and their rules
class Arg:
    """A generated argument with the Python source it is reported as."""

    def __init__(self, value, text: str):
        self.value, self.text = value, text

    def __repr__(self) -> str:
        return self.text


def src(value) -> str:
    """``value`` as Python source, for the reproducer of a case."""
    if isinstance(value, Arg):
        return value.text
    if isinstance(value, (bool, np.bool_)):
        return repr(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if math.isnan(value):
            return "np.nan"
        if math.isinf(value):
            return "np.inf" if value > 0 else "-np.inf"
        return repr(value)
    if isinstance(value, np.ndarray):
        return f"np.array({src(value.tolist())})"
    if isinstance(value, tuple):
        return "(" + ", ".join(src(v) for v in value) + ("," if len(value) == 1 else "") + ")"
    if isinstance(value, list):
        return "[" + ", ".join(src(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k!r}: {src(v)}" for k, v in value.items()) + "}"
    if hasattr(value, "py_func"):  # a compiled law: the name it has in this module
        return next((k for k, v in globals().items() if v is value), value.__name__)
    if isinstance(value, type) or callable(value) and hasattr(value, "__name__"):
        return value.__name__
    return repr(value)


def unwrap(value):
    if isinstance(value, Arg):
        return value.value
    if isinstance(value, list):
        return [unwrap(v) for v in value]
    return value


class Call:
    """One generated case: the call as source (its repr: what hypothesis prints, a reproducer), how
    to make it, and what its outcome must be."""

    def __init__(self, text: str, run: Callable, invalid: bool = False, names: tuple = (),
                 limit: float | None = None, expect: Callable | None = None):
        self.text, self.run, self.invalid = text, run, invalid
        self.names = names    # an invalid case's refusal names one of these in backticks
        self.limit = limit    # seconds it may take (default: by validity)
        self.expect = expect  # a check of (result, exception) that replaces the default rules

    def __repr__(self) -> str:
        return self.text

    @property
    def seconds(self) -> float:
        return self.limit if self.limit is not None else (REFUSAL_SECONDS if self.invalid else VALID_SECONDS)


def call(function, *args, function_text: str | None = None, **kwargs) -> Call:
    """A valid :class:`Call` of ``function`` (mark it invalid with :func:`refused`)."""
    parts = [src(a) for a in args] + [f"{k}={src(v)}" for k, v in kwargs.items()]
    text = f"{function_text or function.__name__}({', '.join(parts)})"
    values = [unwrap(a) for a in args]
    keywords = {k: unwrap(v) for k, v in kwargs.items()}
    return Call(text, lambda: function(*values, **keywords))


def refused(case: Call, *names: str, limit: float | None = None) -> Call:
    """``case`` as an invalid one whose refusal must name one of ``names``."""
    case.invalid, case.names, case.limit = True, names, limit
    return case


class Tally:
    """The counts of one property for the JSON report: the cases (calls checked; a property that
    compares runs checks several per example), the invalid ones, how they ended (the exception's
    type, or "returned"; the CLI's exit status), the longest case and the time of all of them."""

    def __init__(self, report: dict, name: str):
        self.entry = report.setdefault(name, {"cases": 0, "invalid": 0, "endings": {}, "longest_s": 0.0,
                                              "longest_case": "", "total_s": 0.0})

    def add(self, case: Call, ending: str, seconds: float) -> None:
        entry = self.entry
        entry["cases"] += 1
        entry["invalid"] += bool(case.invalid)
        key = f"{'invalid' if case.invalid else 'valid'}: {ending}"
        entry["endings"][key] = entry["endings"].get(key, 0) + 1
        entry["total_s"] = round(entry["total_s"] + seconds, 4)
        if seconds > entry["longest_s"]:
            entry["longest_s"], entry["longest_case"] = round(seconds, 4), case.text[:400]


@pytest.fixture(scope="module")
def tallies(property_report):
    def tally(name):
        return Tally(property_report, name)
    return tally


def guarded(function, stream, seconds=HANG_SECONDS, text=None):
    """``function()`` under the hang guard; returns (result, exception, seconds taken).

    After ``seconds`` faulthandler dumps every thread's traceback and ends the process; a second
    before, a timer prints ``text`` (the case's reproducer) if the hung code lets Python run."""
    stream = stream if stream is not None else sys.stderr
    warning = None
    if text is not None:
        def say():
            stream.write(f"\n*** a case is still running after {seconds - 1:g} s, and will end the run: {text}\n")
            stream.flush()
        warning = threading.Timer(max(seconds - 1.0, 0.0), say)
        warning.daemon = True
        warning.start()
    faulthandler.dump_traceback_later(seconds, exit=True, file=stream)
    start = time.perf_counter()
    try:
        result, error = function(), None
    except Exception as exc:  # noqa: BLE001 - every ending is judged below
        result, error = None, exc
    finally:
        taken = time.perf_counter() - start
        faulthandler.cancel_dump_traceback_later()
        if warning is not None:
            warning.cancel()
    return result, error, taken


def last_frame(exc: BaseException) -> str:
    tb = exc.__traceback__
    if tb is None:
        return "<no traceback>"
    while tb.tb_next is not None:
        tb = tb.tb_next
    return tb.tb_frame.f_code.co_filename


def in_package(filename: str) -> bool:
    try:
        return Path(filename).resolve().is_relative_to(PACKAGE)
    except (OSError, ValueError):
        return False


def describe(exc) -> str:
    return f"{type(exc).__name__}: {exc}" if exc is not None else "no exception"


def check_refusal(case: Call, error, taken: float, types=(ValueError, TypeError, SimulationError)) -> None:
    """The rules of an invalid case (see the module's docstring)."""
    assert error is not None, "the invalid case returned a result instead of being refused"
    assert isinstance(error, types), f"it ended in {describe(error)}, not in {'/'.join(t.__name__ for t in types)}"
    where = last_frame(error)
    assert in_package(where), f"{type(error).__name__} raised from {where}, not from omnitrack's code: {error}"
    message = str(error)
    assert any(f"`{name}`" in message for name in case.names), \
        f"the message names none of {', '.join(f'`{n}`' for n in case.names)}: {message!r}"
    assert taken < case.seconds, f"it took {taken:.2f} s (limit {case.seconds} s)"


def run_case(case: Call, tally: Tally, stream):
    """Run ``case`` under the hang guard and count it; returns (result, exception, seconds)."""
    result, error, taken = guarded(case.run, stream, text=case.text)
    tally.add(case, "returned" if error is None else type(error).__name__, taken)
    return result, error, taken


def check_case(case: Call, tally: Tally, stream):
    """Run ``case`` and apply its rules; returns its result."""
    result, error, taken = run_case(case, tally, stream)
    if case.expect is not None:
        case.expect(result, error)
        assert taken < case.seconds, f"it took {taken:.2f} s (limit {case.seconds} s)"
    elif case.invalid:
        check_refusal(case, error, taken)
    else:
        assert error is None, f"the valid case raised {describe(error)}"
        assert_finite(result)
        assert taken < case.seconds, f"it took {taken:.2f} s (limit {case.seconds} s)"
    return result


RUN_FIELDS = ("isi", "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing", "q_final", "dq_final",
              "e_final", "de_final")


def assert_finite(result) -> None:
    """A valid result: finite everywhere it says it is ok."""
    if isinstance(result, SimulationResult):
        for name in RUN_FIELDS + ("q", "dq", "e", "de", "running"):
            value = np.asarray(getattr(result, name), dtype=float)
            assert np.all(np.isfinite(value)), f"{name} is not finite: {value}"
        assert not math.isnan(result.t_settle) and (math.isinf(result.t_settle) or 0 <= result.t_settle <= result.t_final)
        assert np.all(np.isfinite(result.U)), "the inputs on the grid are not finite"
    elif isinstance(result, BatchResult):
        ok = result.ok
        assert ok.all(), f"valid runs failed: {[m for m in result.messages if m != 'ok']}"
        for name in RUN_FIELDS:
            value = np.asarray(getattr(result, name), dtype=float)[ok]
            assert np.all(np.isfinite(value)), f"{name} of an ok run is not finite: {value}"
        assert not np.any(np.isnan(result.t_settle[ok]))
        if result.y is not None:
            assert np.all(np.isfinite(result.y[ok])), "the states on the grid of an ok run are not finite"
        assert len(result.messages) == len(result) and all(m == "ok" for m, k in zip(result.messages, ok) if k)
    elif isinstance(result, SampledRun):
        for name in ("isi", "rmse_e", "rmse_de", "q", "dq", "e", "de", "U", "q_measured", "dq_estimated"):
            value = np.asarray(getattr(result, name), dtype=float)
            assert np.all(np.isfinite(value)), f"{name} is not finite: {value}"
    elif isinstance(result, RobotParameters):
        for name in ("m0", "m1", "r", "a", "d", "alpha", "rho0", "rho1", "rho3", "cv", "cu", "m", "m2", "Is", "h"):
            assert math.isfinite(getattr(result, name)), name
        assert result.m > 0 and result.Is > 0 and result.h >= 0
    elif isinstance(result, (np.ndarray, list, tuple, float)):
        assert np.all(np.isfinite(np.asarray(result, dtype=float)))


# =========================================================================== the robot and the laws
P = RobotParameters.paper()
PAR = P.kernel_vector()
GAMMA = np.array([32.0, 32.0, 1.5])
#: A constant reference angle from FAULT_BASE on asks probe_law for a fault (see fault_reference) ...
FAULT_BASE = 1000.0
#: ... in the runs whose x lies beyond FAULTY_X (a start at x in [600, 900] stays there for 2 s).
FAULTY_X = 500.0
FAULT_KINDS = ("nan", "inf", "-inf", "raise")


def probe_law(t, q, dq, ref):
    """The bounded controller with tanh (from ``lawkit``) that misbehaves on request: with a reference
    whose angle is the constant ``FAULT_BASE + 10 k + t_bad``, in a run whose x is beyond
    ``FAULTY_X``, from ``t_bad`` on it returns NaN (k = 0), +inf (k = 1) or -inf (k = 2) in one input,
    or raises ValueError (k = 3). Compiled as ``probe_law_compiled``; this is its plain Python form."""
    q0, dq0, ddq0 = ref
    f = lawkit.feedforward(q[2], q0, dq0, ddq0, PAR)
    u1, u2, u3 = lawkit.wheel_inputs(q[2], f[0] - GAMMA[0] * np.tanh(q[0] - q0[0]),
                                     f[1] - GAMMA[1] * np.tanh(q[1] - q0[1]),
                                     f[2] - GAMMA[2] * np.tanh(q[2] - q0[2]), PAR)
    if q0[2] >= FAULT_BASE and q[0] > FAULTY_X:
        code = q0[2] - FAULT_BASE
        kind = int(code // 10.0)
        if t >= code - 10.0 * kind:
            if kind == 0:
                return (np.nan, u2, u3)
            if kind == 1:
                return (u1, np.inf, u3)
            if kind == 2:
                return (u1, u2, -np.inf)
            raise ValueError("probe_law fails on request")
    return (u1, u2, u3)


probe_law_compiled = numba.njit(probe_law)


@numba.njit
def writes_dq_compiled(t, q, dq, ref):
    dq[2] = 0.0  # "damps" the rate by writing into the state
    return (0.0, 0.0, 0.0)


@numba.njit
def writes_ref_compiled(t, q, dq, ref):
    q0 = ref[0]
    q0[0] = 0.0
    return (0.0, 0.0, 0.0)


@numba.njit
def reads_past_compiled(t, q, dq, ref):
    return (q[5], 0.0, 0.0)  # q has three entries


def fault_reference(kind: str, t_bad: float, cx=1.0, cy=2.0, ax=20.0, ay=30.0, w=1.0) -> Arg:
    """An ellipse in (x, y) whose constant angle asks probe_law for the fault ``kind`` from ``t_bad`` on."""
    angle = FAULT_BASE + 10.0 * FAULT_KINDS.index(kind) + t_bad
    ref = HarmonicReference(offset=(cx, cy, angle), amplitude=(ax, ay, 0.0), frequency=(w, w, 0.0),
                            phase=(0.0, -math.pi / 2, 0.0))
    return Arg(ref, f"fault_reference({kind!r}, t_bad={t_bad!r}, cx={cx!r}, cy={cy!r}, ax={ax!r}, ay={ay!r}, w={w!r})")


def tanh_law(t, q, dq, ref):
    """README's tanh law, with numpy matrices."""
    q0, dq0, ddq0 = ref
    U0 = mass_matrix(q[2], P) @ ddq0 + gyro_damping_matrix(q[2], dq0[2], P) @ dq0
    return input_matrix_inverse(q[2], P) @ (U0 - GAMMA * np.tanh(q - q0))


def pd_law(t, q, dq, ref):
    """PD in the world frame, applied through P^-1 (a tuple of floats)."""
    q0, dq0, _ = ref
    v = -20.0 * (q - q0) - 10.0 * (dq - dq0)
    return lawkit.wheel_inputs(q[2], v[0], v[1], v[2], PAR)


def zero_law(t, q, dq, ref):
    return (0, 0, 0)  # ints, in a tuple


def list_law(t, q, dq, ref):
    return [float(v) for v in tanh_law(t, q, dq, ref)]


def float32_law(t, q, dq, ref):
    return tanh_law(t, q, dq, ref).astype(np.float32)


class GainLaw:
    """A callable object as a law (``ControlLaw`` names it by its type)."""

    def __init__(self, gain):
        self.gain = gain

    def __call__(self, t, q, dq, ref):
        v = -self.gain * (q - ref[0]) - self.gain * (dq - ref[1])
        return input_matrix_inverse(q[2], P) @ v

    def __repr__(self):
        return f"GainLaw({self.gain!r})"


VALID_LAWS = [Arg(tanh_law, "tanh_law"), Arg(pd_law, "pd_law"), Arg(zero_law, "zero_law"),
              Arg(list_law, "list_law"), Arg(float32_law, "float32_law"), Arg(GainLaw(5.0), "GainLaw(5.0)"),
              Arg(ControlLaw(tanh_law, name="named_tanh"), "ControlLaw(tanh_law, name='named_tanh')"),
              Arg(probe_law, "probe_law"), Arg(probe_law_compiled, "probe_law_compiled")]


def faulty_law(kind: str, t_bad: float):
    """tanh_law, returning ``kind`` (nan, inf, -inf or all-nan) from ``t_bad`` on in the runs beyond FAULTY_X."""
    def law(t, q, dq, ref):
        U = np.array(tanh_law(t, q, dq, ref), dtype=float)
        if t >= t_bad and q[0] > FAULTY_X:
            if kind == "nan":
                U[0] = np.nan
            elif kind == "inf":
                U[1] = np.inf
            elif kind == "-inf":
                U[2] = -np.inf
            else:
                U[:] = np.nan
        return U
    law.__name__ = "faulty_" + {"nan": "nan", "inf": "inf", "-inf": "minus_inf", "all-nan": "all_nan"}[kind]
    return law


def _raise(error: str, q):
    if error == "RuntimeError":
        raise RuntimeError("the law gave up")
    if error == "ZeroDivisionError":
        return 1.0 / float(q[0] - q[0])
    if error == "KeyError":
        return {}["gain"]
    if error == "ValueError":
        return math.sqrt(-1.0 - abs(q[0]))
    if error == "TypeError":
        return float(list(q))  # "float() argument must be ...": a TypeError that mentions an argument
    if error == "IndexError":
        return q[3]
    if error == "FloatingPointError":
        with np.errstate(all="raise"):
            return np.log(q[0] - q[0])
    raise AssertionError("the law asserts")


RAISED = ("RuntimeError", "ZeroDivisionError", "KeyError", "ValueError", "TypeError", "IndexError",
          "FloatingPointError", "AssertionError")


def raising_law(error: str, t_bad: float):
    """tanh_law that raises ``error`` (its own code fails) from ``t_bad`` on."""
    def law(t, q, dq, ref):
        if t >= t_bad:
            _raise(error, q)
        return tanh_law(t, q, dq, ref)
    law.__name__ = "raises_" + error.lower()
    return law


WRITES = ("q[0] = 0.0", "dq[:] = 1.0", "q += 1.0", "ref[0][2] = 0.0", "ref[1] *= 2.0", "ref[2].fill(0.0)",
          "np.copyto(dq, 0.0)", "np.add(q, 1.0, out=q)", "q.sort()")


def writing_law(write: str, t_bad: float):
    """zero_law that writes into an argument (``write``) from ``t_bad`` on."""
    def law(t, q, dq, ref):
        if t >= t_bad:
            if write == "q[0] = 0.0":
                q[0] = 0.0
            elif write == "dq[:] = 1.0":
                dq[:] = 1.0
            elif write == "q += 1.0":
                q += 1.0
            elif write == "ref[0][2] = 0.0":
                ref[0][2] = 0.0
            elif write == "ref[1] *= 2.0":
                ref[1][...] *= 2.0
            elif write == "ref[2].fill(0.0)":
                ref[2].fill(0.0)
            elif write == "np.copyto(dq, 0.0)":
                np.copyto(dq, 0.0)
            elif write == "np.add(q, 1.0, out=q)":
                np.add(q, 1.0, out=q)
            else:
                q.sort()
        return np.zeros(3)
    law.__name__ = "writes_" + re.sub(r"\W+", "_", write).strip("_")
    return law


def unlocking_law(t, q, dq, ref):
    """Makes its q writable again and moves the robot by writing into it."""
    q.setflags(write=True)
    q[0] += 1.0
    return np.zeros(3)


def reshaping_law(t_bad: float):
    def law(t, q, dq, ref):
        return np.zeros(4) if t >= t_bad else np.zeros(3)
    law.__name__ = "reshaping"
    return law


def takes_two(t, q):
    return np.zeros(3)


def takes_five(t, q, dq, ref, gain):
    return np.zeros(3)


def returns_two(t, q, dq, ref):
    return (0.0, 0.0)


def returns_four(t, q, dq, ref):
    return np.zeros(4)


def returns_column(t, q, dq, ref):
    return np.zeros((3, 1))


def returns_text(t, q, dq, ref):
    return "abc"


def returns_none(t, q, dq, ref):
    return None


def returns_dict(t, q, dq, ref):
    return {"U": (0.0, 0.0, 0.0)}


def returns_nested(t, q, dq, ref):
    return [[0.0, 0.0, 0.0]]


MISSHAPEN_LAWS = (takes_two, takes_five, returns_two, returns_four, returns_column, returns_text, returns_none,
                  returns_dict, returns_nested)


class TweakedBounded(BoundedController):
    """A subclass of a built-in that changes its law (which simulate would not run)."""

    def parts(self, t, q, dq, params, reference):
        return super().parts(t, q, dq, params, reference)


class Evaluate:
    """A reference function: ``reference.evaluate`` (picklable, with a reproducible repr)."""

    def __init__(self, reference: Arg):
        self.reference, self.text = reference.value, reference.text

    def __call__(self, t):
        return self.reference.evaluate(t)

    def __repr__(self):
        return f"Evaluate({self.text})"


class BadReferenceFunction:
    """A reference function that misbehaves from ``t_bad`` on (``kind``)."""

    KINDS = ("short q0", "nan dq0", "inf ddq0", "raises", "a float", "text", "four parts")

    def __init__(self, kind: str, t_bad: float):
        self.kind, self.t_bad = kind, t_bad

    def __call__(self, t):
        good = HarmonicReference.paper().evaluate(t)
        if t < self.t_bad:
            return good
        q0, dq0, ddq0 = (np.array(v) for v in good)
        if self.kind == "short q0":
            return q0[:2], dq0, ddq0
        if self.kind == "nan dq0":
            dq0[1] = np.nan
            return q0, dq0, ddq0
        if self.kind == "inf ddq0":
            ddq0[2] = np.inf
            return q0, dq0, ddq0
        if self.kind == "raises":
            raise RuntimeError("the reference function failed")
        if self.kind == "a float":
            return 1.0
        if self.kind == "text":
            return ("a", "b", "c"), dq0, ddq0
        return q0, dq0, ddq0, ddq0

    def __repr__(self):
        return f"BadReferenceFunction({self.kind!r}, t_bad={self.t_bad!r})"


# =========================================================================== strategies
def reals(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def triples(lo, hi):
    return st.tuples(reals(lo, hi), reals(lo, hi), reals(lo, hi))


poses = st.tuples(reals(-100, 100), reals(-100, 100), reals(-10, 10))
rates = triples(-20, 20)
horizons = st.sampled_from([0.5, 1.0, 1.5, 2.0]) | reals(0.5, 2.0)
tolerances = st.sampled_from([1e-6, 1e-7, 1e-8])

#: Valid ranges of the parameters (around the paper's (4.1)).
FIELD_RANGES = {"m0": (5.0, 60.0), "m1": (0.2, 5.0), "r": (0.05, 0.3), "a": (0.1, 0.5), "d": (0.0, 0.2),
                "alpha": (-7.0, 7.0), "rho0": (0.05, 0.5), "rho1": (0.01, 0.2), "rho3": (0.01, 0.2),
                "cv": (0.0, 0.5), "h": (0.0, 50.0), "cu": (0.1, 10.0)}
POSITIVE_FIELDS = ("m0", "m1", "r", "a", "rho0", "rho1", "rho3", "cu")
NOT_REAL = ("1.0", b"1", None, 1j, [1.0], {}, True)


@st.composite
def param_changes(draw):
    names = draw(st.sets(st.sampled_from(sorted(FIELD_RANGES)), max_size=5))
    if {"cv", "h"} <= names:
        names.discard(draw(st.sampled_from(["cv", "h"])))
    return {name: draw(reals(*FIELD_RANGES[name])) for name in sorted(names)}


def replaced(changes: dict) -> Arg:
    text = ", ".join(f"{k}={src(v)}" for k, v in changes.items())
    return Arg(P.replace(**changes), f"RobotParameters.paper().replace({text})")


robots = param_changes().map(replaced)


@st.composite
def believed_robots(draw):
    """A controller's model of the robot: the paper's parameters off by at most 20 % (a model that
    is far off can make computed torque wildly unstable, a valid but very long run)."""
    changes = {name: getattr(P, name) * draw(reals(0.8, 1.25))
               for name in sorted(draw(st.sets(st.sampled_from(["m0", "m1", "d", "rho0", "cv"]), max_size=3)))}
    return replaced(changes)


@st.composite
def builtin_controllers(draw, kind=None, sampled=False):
    """A built-in controller with valid gains (``sampled``: gains a 20 Hz digital loop keeps stable)."""
    kind = kind or draw(st.sampled_from(["unbounded", "bounded", "pdplus", "cylindrical", "computed_torque"]))
    gamma = draw(st.tuples(reals(0.5, 30.0), reals(0.5, 30.0), reals(0.1, 3.0)) if sampled else triples(0.5, 200.0))
    if kind == "unbounded":
        mu = draw(st.tuples(reals(0.0, 10.0), reals(0.0, 10.0), reals(0.0, 1.0)) if sampled else triples(0.0, 200.0))
        return Arg(UnboundedController(gamma, mu), f"UnboundedController(gamma={src(gamma)}, mu={src(mu)})")
    if kind == "computed_torque":
        kp, kd = draw(triples(0.5, 25.0 if sampled else 100.0)), draw(triples(0.0, 10.0 if sampled else 50.0))
        return Arg(ComputedTorqueController(kp, kd), f"ComputedTorqueController(kp={src(kp)}, kd={src(kd)})")
    if kind == "cylindrical":
        third = draw(st.sampled_from(["sin", "sin_half", "two_sin_half"]))
        return Arg(CylindricalController(gamma, third), f"CylindricalController(gamma={src(gamma)}, third={third!r})")
    cls = {"bounded": BoundedController, "pdplus": PDPlusController}[kind]
    return Arg(cls(gamma), f"{cls.__name__}(gamma={src(gamma)})")


@st.composite
def harmonic_references(draw):
    k = draw(st.integers(1, 3))
    offset = draw(st.tuples(reals(-50, 50), reals(-50, 50), reals(-10, 10)))
    rate = draw(st.tuples(reals(-5, 5), reals(-5, 5), reals(-10, 10)))

    def table(lo, hi):
        rows = draw(st.lists(st.lists(reals(lo, hi), min_size=k, max_size=k), min_size=3, max_size=3))
        return tuple(r[0] for r in rows) if k == 1 else tuple(tuple(r) for r in rows)

    amplitude, frequency, phase = table(-30, 30), table(0.0, 3.0), table(-math.pi, math.pi)
    text = (f"HarmonicReference(offset={src(offset)}, rate={src(rate)}, amplitude={src(amplitude)}, "
            f"frequency={src(frequency)}, phase={src(phase)})")
    return Arg(HarmonicReference(offset, rate, amplitude, frequency, phase), text)


@st.composite
def references(draw, t_final, compiled_only=False):
    """None (the paper's), a harmonic, a sampled one covering [0, t_final] or a callable one."""
    kinds = ["paper", "harmonic", "ellipse", "sampled", "samples"] + ([] if compiled_only else ["callable"])
    kind = draw(st.sampled_from(kinds))
    if kind == "paper":
        return None
    if kind == "ellipse":
        center, axes = draw(st.tuples(reals(-20, 20), reals(-20, 20))), draw(st.tuples(reals(0, 30), reals(0, 30)))
        angle0, rate, w = draw(reals(-4, 4)), draw(reals(-10, 10)), draw(reals(0.1, 3.0))
        return Arg(HarmonicReference.ellipse(center, axes, angle0, rate, w),
                   f"HarmonicReference.ellipse({src(center)}, {src(axes)}, {angle0!r}, {rate!r}, {w!r})")
    harmonic = draw(harmonic_references())
    if kind == "harmonic":
        return harmonic
    if kind == "callable":
        return Arg(CallableReference(Evaluate(harmonic)), f"CallableReference(Evaluate({harmonic.text}))")
    step = draw(st.sampled_from([0.01, 0.02, 0.05, 0.1]))
    end = t_final + draw(st.sampled_from([0.0, 0.3, 1.0]))
    if kind == "sampled":
        return Arg(SampledReference.from_function(harmonic.value, end, step),
                   f"SampledReference.from_function({harmonic.text}, {end!r}, {step!r})")
    n = int(math.ceil(end / step - 1e-9)) + 1
    t = step * np.arange(max(n, 6))
    return Arg(SampledReference.from_samples(t, harmonic.value.evaluate(t)[0]),
               f"SampledReference.from_samples(t := {step!r} * np.arange({max(n, 6)}), {harmonic.text}.evaluate(t)[0])")


@st.composite
def grids(draw, t_final):
    """Keyword arguments for the output grid: none, ``n_points`` or ``t_eval``."""
    kind = draw(st.sampled_from(["none", "n_points", "t_eval"]))
    if kind == "none":
        return {}
    if kind == "n_points":
        return {"n_points": draw(st.integers(0, 40))}
    fractions = draw(st.lists(st.floats(0.0, 1.0), max_size=20))
    fractions += draw(st.sampled_from([[], [0.0, 0.0], [1.0, 1.0], [0.0, 1.0]]))  # repeated times, both ends
    return {"t_eval": np.array(sorted(t_final * f for f in fractions))}


def state_rows(n, x=reals(-100, 100)):
    return st.lists(st.tuples(x, reals(-100, 100), reals(-10, 10)), min_size=n, max_size=n).map(np.array)


def rate_rows(n):
    return st.lists(rates, min_size=n, max_size=n).map(np.array)


# =========================================================================== fixtures
def _warm():
    """The compiled code every property needs, compiled (or loaded from numba's cache) once."""
    ctrl = BoundedController((32.0, 32.0, 1.5))
    starts = np.array([[0.0, 0.0, 0.0], [700.0, 0.0, 0.0]])
    simulate(ctrl, (0, 0, 0), (0, 0, 0), 0.5, n_points=2)
    simulate(ctrl, starts, (0, 0, 0), 0.5, n_points=2)
    simulate_sampled(ctrl, (0, 0, 0), (0, 0, 0), 0.5, rate=10.0)
    SampledReference.from_samples(np.arange(6.0), np.zeros((6, 3)))
    ok = fault_reference("nan", 1.0).value
    for law in (probe_law_compiled, probe_law):
        simulate(law, (0, 0, 0), (0, 0, 0), 0.5, n_points=2, rtol=1e-6, atol=1e-6)
        simulate(law, starts, (0, 0, 0), 0.5, n_points=2, rtol=1e-6, atol=1e-6, reference=ok)
        simulate(law, starts, (0, 0, 0), 0.5, rtol=1e-6, atol=1e-6, reference=CallableReference(ok.evaluate))


@pytest.fixture(scope="module")
def warm(real_stderr):
    result, error, _ = guarded(_warm, real_stderr, seconds=600.0)
    assert error is None, f"the warm-up failed: {describe(error)}"


# =========================================================================== parameters
@st.composite
def parameter_cases(draw) -> Call:
    """``RobotParameters.paper().replace(...)`` (and ``with_damping``) with valid or invalid fields."""
    changes = draw(param_changes())
    replace = P.replace
    name = "RobotParameters.paper().replace"
    if not draw(st.booleans()):
        return call(replace, function_text=name, **changes)
    kind = draw(st.sampled_from(["value", "value", "value", "unknown", "cv and h", "with_damping"]))
    if kind == "unknown":
        field = draw(st.sampled_from(["mass", "M0", "gamma", "m_0", "H"]))
        return refused(call(replace, function_text=name, **changes, **{field: 1.0}), "replace", field)
    if kind == "cv and h":
        changes.pop("cv", None), changes.pop("h", None)
        return refused(call(replace, function_text=name, **changes, cv=0.06, h=9.0), "replace", "cv", "h")
    if kind == "with_damping":
        h = draw(st.sampled_from([-1.0, -1e-300, math.nan, math.inf, *NOT_REAL, np.True_]))
        return refused(call(P.with_damping, h, function_text="RobotParameters.paper().with_damping"), "h")
    field = draw(st.sampled_from(sorted(FIELD_RANGES)))
    bad = [math.nan, math.inf, -math.inf, *NOT_REAL, np.True_]
    if field in POSITIVE_FIELDS:
        bad += [0.0, -0.0, -1.0, -1e-300]
    elif field != "alpha":
        bad += [-1.0, -1e-300]
    if field == "cv":
        changes.pop("h", None)
    if field == "h":
        changes.pop("cv", None)
    changes[field] = draw(st.sampled_from(bad))
    return refused(call(replace, function_text=name, **changes), field)


@examples(80)
@given(case=parameter_cases())
def test_parameters_replace(case, tallies, real_stderr):
    """Valid fields give parameters with finite derived values (h as given); an invalid field,
    an unknown one or both cv and h are refused naming it."""
    result = check_case(case, tallies("parameters: RobotParameters.replace / with_damping"), real_stderr)
    if not case.invalid:
        assert isinstance(result, RobotParameters)


# =========================================================================== gains
BAD_VECTORS = [(0.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0, math.nan), (math.inf, 1.0, 1.0), (1.0, 2.0),
               (1.0, 2.0, 3.0, 4.0), "abc", None, [[1.0, 2.0, 3.0]], 3.0, {"a": 1.0}, (1j, 1.0, 1.0),
               ("1", "2", "3x")]
BAD_NONNEGATIVE = [(-1.0, 0.0, 0.0), (0.0, math.nan, 0.0), (0.0, 0.0, -math.inf), (1.0, 2.0), "abc", None,
                   [[0.0, 0.0, 0.0]]]


@st.composite
def gain_cases(draw) -> Call:
    """The built-in controllers and ``make_controller`` with valid or invalid gains and options."""
    kind = draw(st.sampled_from(["unbounded", "bounded", "pdplus", "cylindrical", "computed_torque"]))
    gamma, mu = draw(triples(0.01, 1e4)), draw(triples(0.0, 1e4))
    third = draw(st.sampled_from(["sin", "sin_half", "two_sin_half"]))
    use_factory = draw(st.booleans())
    if not draw(st.booleans()):
        if use_factory:
            return call(make_controller, kind, gamma, mu if kind in ("unbounded", "computed_torque") else None,
                        **({"third": third} if kind == "cylindrical" else {}))
        return {"unbounded": lambda: call(UnboundedController, gamma, mu),
                "computed_torque": lambda: call(ComputedTorqueController, gamma, mu),
                "cylindrical": lambda: call(CylindricalController, gamma, third),
                "bounded": lambda: call(BoundedController, gamma),
                "pdplus": lambda: call(PDPlusController, gamma)}[kind]()
    first = "kp" if kind == "computed_torque" else "gamma"
    second = "kd" if kind == "computed_torque" else "mu"
    what = draw(st.sampled_from(["first", "second", "third", "factory"]))
    if what == "factory":
        how = draw(st.sampled_from(["name", "mu missing", "mu refused", "options"]))
        if how == "name":
            name = draw(st.sampled_from(["pid", "", "Bounded", "bounded ", None, 3]))
            return refused(call(make_controller, name, gamma), "name")
        if how == "mu missing":
            name = draw(st.sampled_from(["unbounded", "computed_torque"]))
            return refused(call(make_controller, name, gamma), "mu")
        if how == "mu refused":
            name = draw(st.sampled_from(["bounded", "pdplus", "cylindrical"]))
            return refused(call(make_controller, name, gamma, mu), "mu")
        option = draw(st.sampled_from([{"third": "sin"}, {"gain": 1.0}]))
        name = draw(st.sampled_from(["bounded", "pdplus", "unbounded"]))
        return refused(call(make_controller, name, gamma, mu if name == "unbounded" else None, **option),
                       "options", *option)
    if what == "third" or (what == "second" and kind not in ("unbounded", "computed_torque")):
        bad = draw(st.sampled_from(["cos", "SIN", "", None, 3, ["sin"]]))
        if use_factory:
            return refused(call(make_controller, "cylindrical", gamma, third=bad), "third")
        return refused(call(CylindricalController, gamma, bad), "third")
    if what == "second":
        bad = draw(st.sampled_from(BAD_NONNEGATIVE))
        if use_factory:
            return refused(call(make_controller, kind, gamma, bad), "mu", second)
        cls = UnboundedController if kind == "unbounded" else ComputedTorqueController
        return refused(call(cls, gamma, bad), second)
    bad = draw(st.sampled_from(BAD_VECTORS))
    if use_factory:
        return refused(call(make_controller, kind, bad, mu if kind in ("unbounded", "computed_torque") else None),
                       "gamma", first)
    cls = {"unbounded": UnboundedController, "computed_torque": ComputedTorqueController,
           "cylindrical": CylindricalController, "bounded": BoundedController, "pdplus": PDPlusController}[kind]
    extra = (mu,) if kind in ("unbounded", "computed_torque") else ()
    return refused(call(cls, bad, *extra), first)


@examples(80)
@given(case=gain_cases())
def test_controller_gains(case, tallies, real_stderr):
    """Valid gains make a controller whose gains are finite floats; an invalid gain, reading of the
    angle term, name or option is refused naming it."""
    result = check_case(case, tallies("gains: built-in controllers and make_controller"), real_stderr)
    if not case.invalid:
        assert np.all(np.isfinite(result.gains_vector()))
        assert isinstance(result.describe(), dict)


# =========================================================================== references
BAD_HARMONIC_FIELD = [(math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (1.0, 2.0), (1.0, 2.0, 3.0, 4.0), "abc",
                      [[1.0, 2.0], [3.0]], np.zeros((3, 0)), np.zeros((2, 2)), np.zeros((4, 1)), np.zeros((3, 1, 1)),
                      ((1.0, math.nan), (0.0, 0.0), (0.0, 0.0)), (1j, 0.0, 0.0)]


@st.composite
def reference_cases(draw, kinds) -> Call:
    """Constructions of HarmonicReference, SampledReference and CallableReference, valid or not."""
    kind = draw(st.sampled_from(kinds))
    invalid = draw(st.booleans())
    harmonic = draw(harmonic_references())
    h = harmonic.value
    if kind == "harmonic":
        fields = dict(offset=h.offset, rate=h.rate, amplitude=h.amplitude, frequency=h.frequency, phase=h.phase)
        if not invalid:
            return call(HarmonicReference, **fields)
        field = draw(st.sampled_from(sorted(fields)))
        if field in ("amplitude", "frequency", "phase") and draw(st.booleans()):
            fields[field] = np.zeros((3, h.harmonics + 1))  # a shape the other two do not have
            return refused(call(HarmonicReference, **fields), "amplitude", "frequency", "phase")
        fields[field] = draw(st.sampled_from(BAD_HARMONIC_FIELD))
        return refused(call(HarmonicReference, **fields), field)
    if kind == "ellipse":
        args = dict(center=(1.0, 2.0), semi_axes=(20.0, 30.0), angle0=0.5, angular_rate=10.0, frequency=1.0)
        if not invalid:
            return call(HarmonicReference.ellipse, **args, function_text="HarmonicReference.ellipse")
        field = draw(st.sampled_from(sorted(args)))
        args[field] = draw(st.sampled_from({"center": [(math.nan, 0.0), (1.0,), "ab"],
                                            "semi_axes": [(math.inf, 1.0), (1.0, 2.0, 3.0), None],
                                            "angle0": [math.nan, "x", None], "angular_rate": [math.inf, "x"],
                                            "frequency": [0.0, -1.0, math.nan, "x"]}[field]))
        return refused(call(HarmonicReference.ellipse, **args, function_text="HarmonicReference.ellipse"), field)
    step = draw(st.sampled_from([0.01, 0.05, 0.1]))
    n = draw(st.integers(6, 40))
    t = step * np.arange(n)
    q, dq, ddq = (np.asarray(v) for v in h.evaluate(t))
    if kind == "sampled":
        args = dict(step=step, q=q, dq=dq, ddq=ddq)
        if not invalid:
            return call(SampledReference, step, Arg(q, f"{harmonic.text}.evaluate({step!r} * np.arange({n}))[0]"),
                        Arg(dq, "...[1]"), Arg(ddq, "...[2]"))
        field = draw(st.sampled_from(["step", "q", "dq", "ddq", "t_end", "t0"]))
        if field == "step":
            args["step"] = draw(st.sampled_from([0.0, -0.1, math.nan, math.inf, "x", None]))
        elif field == "t_end":
            args["t_end"] = draw(st.sampled_from([step * (n - 1) + step / 2, -1.0, math.nan, "x"]))
        elif field == "t0":
            args["t0"] = draw(st.sampled_from([math.nan, math.inf, "x", None]))
        else:
            bad = draw(st.sampled_from(["nan", "shape", "one row", "text", "mismatch"]))
            array = args[field].copy()
            if bad == "nan":
                array[n // 2, 1] = np.nan
            elif bad == "shape":
                array = array[:, :2]
            elif bad == "one row":
                array = array[:1]
            elif bad == "mismatch":
                array = array[:-1]
            else:
                array = [["a", "b", "c"]] * n
            args[field] = array
            names = (field, "q", "dq", "ddq") if bad == "mismatch" else (field,)
            return refused(call(SampledReference, **args), *names)
        return refused(call(SampledReference, **args), field)
    if kind == "from_function":
        end = step * n
        if not invalid:
            return call(SampledReference.from_function, harmonic, end, step,
                        function_text="SampledReference.from_function")
        what = draw(st.sampled_from(["t_final", "step", "too fine", "function", "function output"]))
        if what == "t_final":
            bad = draw(st.sampled_from([0.0, -1.0, math.nan, math.inf, "x"]))
            return refused(call(SampledReference.from_function, harmonic, bad, step,
                                function_text="SampledReference.from_function"), "t_final")
        if what == "step":
            bad = draw(st.sampled_from([0.0, -0.01, math.nan, "x"]))
            return refused(call(SampledReference.from_function, harmonic, end, bad,
                                function_text="SampledReference.from_function"), "step")
        if what == "too fine":
            return refused(call(SampledReference.from_function, harmonic, 10.0, 1e-7,
                                function_text="SampledReference.from_function"), "step")
        if what == "function":
            bad = draw(st.sampled_from([3, "paper", None]))
            return refused(call(SampledReference.from_function, bad, end, step,
                                function_text="SampledReference.from_function"), "function")
        bad_kind = draw(st.sampled_from(BadReferenceFunction.KINDS))
        function = Arg(BadReferenceFunction(bad_kind, 0.0), repr(BadReferenceFunction(bad_kind, 0.0)))
        return refused(call(SampledReference.from_function, function, end, step,
                            function_text="SampledReference.from_function"),
                       "function", "q0", "dq0", "ddq0", "q", "dq", "ddq")
    if kind == "from_samples":
        t_arg = Arg(t, f"{step!r} * np.arange({n})")
        q_arg = Arg(q, f"{harmonic.text}.evaluate({step!r} * np.arange({n}))[0]")
        if not invalid:
            return call(SampledReference.from_samples, t_arg, q_arg, function_text="SampledReference.from_samples")
        what = draw(st.sampled_from(["few", "uneven", "decreasing", "nan t", "2-D t", "q shape", "nan q", "text"]))
        bad_t, bad_q = t.copy(), q.copy()
        if what == "few":
            bad_t, bad_q = t[:5], q[:5]
        elif what == "uneven":
            bad_t[n // 2] += step / 3
        elif what == "decreasing":
            bad_t = bad_t[::-1].copy()
        elif what == "nan t":
            bad_t[1] = np.nan
        elif what == "2-D t":
            bad_t = bad_t[:, None]
        elif what == "q shape":
            bad_q = bad_q[:-1]
        elif what == "nan q":
            bad_q[2, 0] = np.inf
        else:
            bad_q = [["x", "y", "z"]] * n
        names = ("q",) if what in ("q shape", "nan q", "text") else ("t",)
        return refused(call(SampledReference.from_samples, bad_t, bad_q, function_text="SampledReference.from_samples"),
                       *names)
    if not invalid:
        return call(CallableReference, Arg(Evaluate(harmonic), f"Evaluate({harmonic.text})"))
    if draw(st.booleans()):
        return refused(call(CallableReference, draw(st.sampled_from([3, "f", None, (1, 2)]))), "function")
    return refused(call(CallableReference, Arg(Evaluate(harmonic), f"Evaluate({harmonic.text})"),
                        draw(st.sampled_from([3, "bounds", (1.0, 2.0, 3.0, 4.0)]))), "known_bounds")


@examples(30)
@given(case=reference_cases(("harmonic", "ellipse")))
def test_references_harmonic(case, tallies, real_stderr):
    """HarmonicReference and its ellipse: valid fields evaluate to finite (3,)-arrays; an invalid
    field is refused naming it."""
    check_reference(check_case(case, tallies("references: HarmonicReference, .ellipse"), real_stderr), case)


@examples(40)
@given(case=reference_cases(("sampled", "from_function", "from_samples")))
def test_references_sampled(case, tallies, real_stderr):
    """SampledReference, from_function and from_samples: valid tables evaluate to finite arrays; an
    invalid step, table, grid or function is refused naming it."""
    check_reference(check_case(case, tallies("references: SampledReference"), real_stderr), case)


@examples(12)
@given(case=reference_cases(("callable",)))
def test_references_callable(case, tallies, real_stderr):
    """CallableReference: a function (and optional bounds) is taken; anything else is refused."""
    check_reference(check_case(case, tallies("references: CallableReference"), real_stderr), case)


def check_reference(result, case):
    if case.invalid:
        return
    for t in (0.0, 0.05, 0.37):
        parts = result.evaluate(t)
        assert len(parts) == 3 and all(np.shape(p) == (3,) and np.all(np.isfinite(p)) for p in parts)
    if isinstance(result, SampledReference):
        grid = result.t0 + result.step * np.arange(result.n + 1)
        assert np.all(np.isfinite(result.evaluate(grid)[0]))


# =========================================================================== valid runs
@st.composite
def valid_runs(draw) -> Call:
    """simulate with built-in controllers (single runs and batches, gain and parameter sweeps) on
    every kind of reference and output grid, with parameters, limits and tolerances that are valid."""
    t_final = draw(horizons)
    batch = draw(st.booleans())
    n = draw(st.integers(1, 4)) if batch else 1
    kind = draw(st.sampled_from(["unbounded", "bounded", "pdplus", "cylindrical", "computed_torque"]))
    reference = draw(references(t_final))
    scipy_path = reference is not None and isinstance(reference.value, CallableReference)
    if batch and draw(st.booleans()):
        sweep = [draw(builtin_controllers(kind)) for _ in range(n)]
        if scipy_path and kind == "cylindrical":  # the vectorized scipy path takes one reading of (4.10)
            sweep = [Arg(CylindricalController(c.value.gamma, sweep[0].value.third),
                         f"CylindricalController(gamma={src(c.value.gamma)}, third={sweep[0].value.third!r})")
                     for c in sweep]
        controller = sweep
    else:
        controller = draw(builtin_controllers(kind))
    q = draw(state_rows(n)) if batch else draw(poses)
    dq = draw(st.one_of(rate_rows(n), rates)) if batch else draw(rates)
    kwargs = dict(rtol=draw(tolerances))
    if scipy_path:  # a Python reference function on scipy's DOP853: slow, so short and loose
        t_final, kwargs["rtol"] = min(t_final, 1.0), 1e-6
    kwargs["atol"] = kwargs["rtol"]
    if reference is not None:
        kwargs["reference"] = reference
    if draw(st.booleans()):
        kwargs["params"] = [draw(robots) for _ in range(n)] if batch and draw(st.booleans()) else draw(robots)
    if draw(st.booleans()):
        kwargs["controller_params"] = draw(believed_robots())
    if draw(st.booleans()):
        if batch and not scipy_path and draw(st.booleans()):
            kwargs["input_limit"] = [draw(reals(1.0, 1000.0)) for _ in range(n)]
        else:
            kwargs["input_limit"] = draw(st.sampled_from([math.inf]) | reals(1.0, 1000.0))
    if draw(st.booleans()):
        kwargs["settle_tol"] = draw(reals(1e-4, 10.0))
    if draw(st.booleans()):
        kwargs["settle_period"] = draw(st.sampled_from([2 * math.pi, 4 * math.pi, 1.0]))
    if draw(st.booleans()):
        kwargs["max_step"] = draw(reals(0.05, 1.0))
    if batch:
        kwargs["on_failure"] = draw(st.sampled_from(["raise", "record"]))
    kwargs.update(draw(grids(t_final)))
    return call(simulate, controller, q, dq, t_final, **kwargs)


@examples(30)
@given(case=valid_runs())
def test_valid_runs_are_finite(case, tallies, real_stderr, warm):
    """Valid inputs give a finite result; in a batch every run is ok and finite."""
    check_case(case, tallies("simulate: valid runs of the built-in controllers"), real_stderr)


# =========================================================================== invalid arguments
def _bad_arguments(t_final, batch, n, law):
    """(argument, bad value, names the refusal may give) for simulate: one argument at a time."""
    positive = [0.0, -1.0, -1e-300, math.nan, -math.inf, *NOT_REAL]
    table = []
    for name in ("t_final", "atol", "settle_tol", "blowup"):
        table += [(name, v, (name,)) for v in positive + [math.inf]]
    table += [("rtol", v, ("rtol",)) for v in positive + [math.inf, 1e-20, 1e-15]]
    table += [("max_step", v, ("max_step",)) for v in positive if v is not None]
    table += [("settle_period", v, ("settle_period",)) for v in positive + [math.inf] if v is not None]
    table += [("max_steps", v, ("max_steps",)) for v in (0, -1, 1.5, True, "10", 1e3, np.float64(10.0))]  # None: the default
    table += [("on_failure", v, ("on_failure",)) for v in ("ignore", "RAISE", "", None, 1, ["raise"],
                                                           np.array(["raise", "record"]))]
    table += [("memory_share", v, ("memory_share",)) for v in (0.0, -0.5, math.nan, math.inf, 1.5, "half", True)]
    states = [(1.0, 2.0), (1.0, 2.0, 3.0, 4.0), [[1.0, 2.0, 3.0], [1.0, 2.0]], (math.nan, 0.0, 0.0),
              (0.0, math.inf, 0.0), "abc", None, np.zeros((0, 3)), np.zeros((2, 2, 3)), (1j, 0.0, 0.0), {"x": 1.0}]
    table += [(name, v, (name,)) for name in ("q_initial", "dq_initial") for v in states]
    table += [("q_initial", (1e13, 0.0, 0.0), ("q_initial", "blowup"))]
    table += [("dq_initial", np.zeros((n + 1, 3)), ("q_initial", "dq_initial"))] if batch else []
    table += [("t_eval", v, ("t_eval",)) for v in ([[0.1]], [0.5 * t_final, 0.2 * t_final], [math.nan], [math.inf],
                                                   [-0.1], [t_final + 0.5], ["a"], [1j], "abc", {0.1: 1})]
    table += [("n_points", v, ("n_points",)) for v in (-1, 2.5, True, "10", np.float64(3.0), [3])]
    table += [("t_eval+n_points", ([0.0, t_final], 2), ("t_eval", "n_points"))]
    table += [("params", v, ("params",)) for v in ({}, "paper", 3, RobotParameters)]
    table += [("params", [P] * (n + 1), ("params",)), ("params", [P] * max(n - 1, 1) + ["x"], ("params",))]
    table += [("input_limit", v, ("input_limit",)) for v in (0.0, -1.0, math.nan, -math.inf, "x", ["x"], [[1.0]],
                                                             1j, [1.0] * (n + 1))]
    if not batch:
        table += [("input_limit", [10.0, 20.0], ("input_limit",))]
    short = SampledReference.from_function(HarmonicReference.paper(), t_final / 2, 0.01)
    late = SampledReference.from_function(HarmonicReference.paper(), t_final + 1.0, 0.01, t0=0.25)
    table += [("reference", v, ("reference",)) for v in ((1, 2), "paper", 3, HarmonicReference.paper,
                                                         HarmonicReference)]
    table += [("reference", Arg(short, f"SampledReference.from_function(HarmonicReference.paper(), {t_final / 2!r}, 0.01)"),
               ("t_final", "reference")),
              ("reference", Arg(late, f"SampledReference.from_function(HarmonicReference.paper(), {t_final + 1.0!r}, 0.01, t0=0.25)"),
               ("t_final", "reference"))]
    table += [("reference", Arg(CallableReference(BadReferenceFunction(kind, t_bad)),
                                f"CallableReference({BadReferenceFunction(kind, t_bad)!r})"),
               ("reference", "function", "q0", "dq0", "ddq0"))
              for kind in BadReferenceFunction.KINDS for t_bad in (0.0, t_final / 3)]
    table += [("controller", v, ("controller",)) for v in (3, "bounded", None, [], BoundedController,
                                                           Arg(TweakedBounded((1.0, 1.0, 1.0)), "TweakedBounded((1.0, 1.0, 1.0))"))]
    if batch:
        table += [("controller", [Arg(BoundedController((1.0, 1.0, 1.0)), "BoundedController((1.0, 1.0, 1.0))")] * (n + 1),
                   ("controller",)),
                  ("controller", [Arg(BoundedController((1.0, 1.0, 1.0)), "BoundedController((1.0, 1.0, 1.0))")] * (n - 1)
                   + [Arg(PDPlusController((1.0, 1.0, 1.0)), "PDPlusController((1.0, 1.0, 1.0))")], ("controller",)),
                  ("controller", [tanh_law] * n, ("controller",))]
    if law:
        table += [("controller_params", P, ("controller_params",))]
    else:
        table += [("controller_params", v, ("controller_params",)) for v in ("x", {}, 3)]
    return table


@st.composite
def invalid_arguments(draw) -> Call:
    """simulate with one invalid argument, the others valid (a built-in controller or a Python law)."""
    t_final = draw(horizons)
    batch = draw(st.booleans())
    n = draw(st.integers(2, 3)) if batch else 1
    law = draw(st.booleans())
    controller = Arg(tanh_law, "tanh_law") if law else draw(builtin_controllers())
    q = draw(state_rows(n)) if batch else draw(poses)
    dq = draw(rates)
    kwargs = dict(rtol=1e-6, atol=1e-6, n_points=draw(st.integers(0, 5)))
    name, value, names = draw(st.sampled_from(_bad_arguments(t_final, batch, n, law)))
    args = dict(controller=controller, q_initial=q, dq_initial=dq, t_final=t_final)
    if name == "t_eval+n_points":
        kwargs["t_eval"], kwargs["n_points"] = value
    elif name in args:
        args[name] = value
    else:
        kwargs[name] = value
        if name == "t_eval":
            del kwargs["n_points"]
    return refused(call(simulate, *args.values(), **kwargs), *names)


@examples(120)
@given(case=invalid_arguments())
def test_invalid_arguments_are_refused(case, tallies, real_stderr, warm):
    """One invalid argument of simulate: refused (or failed) at once, by omnitrack, naming it."""
    check_case(case, tallies("simulate: one invalid argument"), real_stderr)


# =========================================================================== control laws
def law_fault_check(name: str, returned: str, runs=None, faulty=None):
    """The outcome of a law that returns ``returned`` (nan, inf, -inf) at some evaluation: for one
    run (or a batch that raises) a SimulationError that names the law (in backticks) and gives t, q,
    dq and what it returned; for a batch with on_failure="record" (``faulty``: which runs are at
    fault) a failure status with a "non-finite" message for exactly those runs, the others ok."""
    def check(result, error):
        if faulty is None:
            assert isinstance(error, SimulationError), f"a non-finite output of the law ended in {describe(error)}"
            assert in_package(last_frame(error)), f"raised from {last_frame(error)}"
            message = str(error)
            assert f"`{name}`" in message, f"the message does not name the law `{name}`: {message!r}"
            assert re.search(r"\bt ?= ?[-+]?\d", message), f"the message gives no time t: {message!r}"
            assert "dq" in message and re.search(r"\bq\b", message), f"the message gives no state q, dq: {message!r}"
            assert returned in message.lower(), f"the message does not say the law returned {returned}: {message!r}"
            return
        assert error is None, f"a batch that records failures raised {describe(error)}"
        assert isinstance(result, BatchResult) and len(result) == len(faulty)
        for k, (bad, ok, message) in enumerate(zip(faulty, result.ok, result.messages)):
            if bad:
                assert not ok, f"run {k}, whose law returned {returned}, has status ok"
                assert "non-finite" in message, f"run {k}'s message does not say non-finite: {message!r}"
                assert np.isnan(result.isi[k])
            else:
                assert ok, f"run {k}, which is not at fault, failed: {message!r}"
                for field in RUN_FIELDS:
                    assert np.all(np.isfinite(np.asarray(getattr(result, field))[k])), f"{field} of ok run {k}"
    return check


def law_raise_check(name: str, raised: type):
    """A law that raises: a SimulationError naming the law, chained from the law's own exception."""
    def check(result, error):
        assert isinstance(error, SimulationError), f"the law's {raised.__name__} ended in {describe(error)}"
        assert in_package(last_frame(error)), f"raised from {last_frame(error)}"
        assert f"`{name}`" in str(error), f"the message does not name the law `{name}`: {error}"
        assert isinstance(error.__cause__, raised), \
            f"not chained from the law's {raised.__name__}: __cause__ is {error.__cause__!r}"
    return check


def unlocking_check(q_initial):
    """A law that makes its arguments writable again and writes: refused, or without effect on the run."""
    def check(result, error):
        if error is not None:
            assert isinstance(error, (ValueError, TypeError, SimulationError)) and in_package(last_frame(error)), \
                f"it ended in {describe(error)}"
            assert "`controller`" in str(error) or "`unlocking_law`" in str(error), \
                f"the run failed without naming the law (its write reached the integrator's state?): {error}"
            return
        # zero inputs from rest: the robot must not move; a write that reached the state moves it
        np.testing.assert_array_equal(np.atleast_2d(result.q_final), np.atleast_2d(q_initial),
                                      err_msg="the law's write into q reached the integrator's state")
    return check


LAW_KINDS = ("valid", "fault", "raise", "write", "shape", "compiled refused", "unlock")


@st.composite
def law_cases(draw, kinds=LAW_KINDS) -> Call:
    """simulate with a law of the user's: valid Python and compiled laws, and laws that misbehave:
    a wrong signature or output shape, non-finite outputs, exceptions, writes into the arguments, and
    compiled laws that write or read past their arrays. Single runs and batches."""
    t_final = draw(horizons)
    batch = draw(st.booleans())
    n = draw(st.integers(2, 4)) if batch else 1
    kwargs = dict(rtol=draw(tolerances))
    kwargs["atol"] = kwargs["rtol"]
    kwargs.update(draw(grids(t_final)))
    if not kwargs.keys() & {"n_points", "t_eval"} and not batch:  # not 2001 Python evaluations of U
        kwargs["n_points"] = draw(st.integers(0, 40))
    q = draw(state_rows(n)) if batch else draw(poses)
    dq = draw(rate_rows(n)) if batch else draw(rates)
    kind = draw(st.sampled_from(kinds))
    event(f"{kind}{' (batch)' if batch else ''}")
    if kind == "valid":
        law = draw(st.sampled_from(VALID_LAWS))
        if law.value is float32_law:  # inputs rounded to float32 defeat tighter tolerances (slowly)
            kwargs["rtol"] = kwargs["atol"] = 1e-6
        reference = draw(references(t_final))
        if reference is not None:
            kwargs["reference"] = reference
        if batch:
            kwargs["on_failure"] = draw(st.sampled_from(["raise", "record"]))
        return call(simulate, law, q, dq, t_final, **kwargs)
    if kind == "fault":
        returned = draw(st.sampled_from(["nan", "inf", "-inf"]))
        t_bad = draw(st.sampled_from([0.0]) | reals(0.0, 0.9 * t_final))
        compiled = draw(st.booleans())
        path = draw(st.sampled_from(["probe", "probe", "closure"]))
        event(f"fault: {'compiled' if compiled and path == 'probe' else 'Python'} law")
        # the runs at fault start beyond FAULTY_X; in a batch some of them do
        faulty = [True] if not batch else draw(st.lists(st.booleans(), min_size=n, max_size=n))
        xs = np.array([draw(reals(600.0, 900.0)) if bad else draw(reals(-100.0, 100.0)) for bad in faulty])
        q = np.array(q, dtype=float)
        if batch:
            q[:, 0] = xs
        else:
            q[0] = xs[0]
        reference = fault_reference(returned, t_bad)
        if path == "closure":
            law = Arg(faulty_law(returned, t_bad), f"faulty_law({returned!r}, {t_bad!r})")
            name = law.value.__name__
            if compiled:
                kwargs["reference"] = reference  # a Python law: the scipy path either way
        else:
            law = Arg(probe_law_compiled, "probe_law_compiled") if compiled else Arg(probe_law, "probe_law")
            name = "probe_law"
            if draw(st.booleans()) and compiled:  # the compiled law on the scipy path
                reference = Arg(CallableReference(Evaluate(reference)), f"CallableReference(Evaluate({reference.text}))")
            kwargs["reference"] = reference
        record = batch and draw(st.booleans())
        if batch:
            kwargs["on_failure"] = "record" if record else "raise"
            event(f"fault: batch, on_failure={kwargs['on_failure']}")
        case = call(simulate, law, q, dq, t_final, **kwargs)
        case.invalid = True
        case.limit = AT_ONCE_SECONDS if t_bad == 0.0 and not batch else REFUSAL_SECONDS
        if not any(faulty):  # no run at fault: a valid batch
            case.expect = None
            case.invalid = False
            case.limit = None
            return case
        case.expect = law_fault_check(name, returned, faulty=faulty if record else None)
        return case
    if kind == "raise":
        t_bad = draw(st.sampled_from([0.0]) | reals(0.0, 0.9 * t_final))
        if batch:
            kwargs["on_failure"] = draw(st.sampled_from(["raise", "record"]))
        if draw(st.booleans()):
            law = Arg(probe_law_compiled, "probe_law_compiled") if draw(st.booleans()) else Arg(probe_law, "probe_law")
            q = np.array(q, dtype=float)
            if batch:
                q[0, 0] = draw(reals(600.0, 900.0))
            else:
                q[0] = draw(reals(600.0, 900.0))
            kwargs["reference"] = fault_reference("raise", t_bad)
            case = call(simulate, law, q, dq, t_final, **kwargs)
            case.invalid, case.expect = True, law_raise_check("probe_law", ValueError)
            return case
        error = draw(st.sampled_from(RAISED))
        law = Arg(raising_law(error, t_bad), f"raising_law({error!r}, {t_bad!r})")
        case = call(simulate, law, q, dq, t_final, **kwargs)
        case.invalid, case.expect = True, law_raise_check(law.value.__name__, getattr(builtins, error))
        return case
    if kind == "write":
        write = draw(st.sampled_from(WRITES))
        t_bad = draw(st.sampled_from([0.0, 0.0]) | reals(0.0, 0.9 * t_final))
        law = Arg(writing_law(write, t_bad), f"writing_law({write!r}, {t_bad!r})")
        case = refused(call(simulate, law, q, dq, t_final, **kwargs), "controller")
        case.expect = lambda result, error: (check_refusal(case, error, 0.0, (ValueError, TypeError)),
                                             _says_must_not_modify(error))
        return case
    if kind == "unlock":  # short: a write that reaches the state makes the solver crawl
        q_rest = draw(state_rows(n)) if batch else draw(poses)
        case = call(simulate, unlocking_law, q_rest, (0.0, 0.0, 0.0), 0.2, rtol=1e-6, atol=1e-6, n_points=3,
                    max_steps=500)  # at rest a handful of steps do; a state the law moves needs ever more
        case.invalid, case.expect = True, unlocking_check(q_rest)
        return case
    if kind == "compiled refused":
        law = draw(st.sampled_from([writes_dq_compiled, writes_ref_compiled, reads_past_compiled]))
        case = refused(call(simulate, law, q, dq, t_final, **kwargs), "controller", law.__name__)
        if law is not reads_past_compiled:
            case.expect = lambda result, error: (check_refusal(case, error, 0.0, (ValueError, TypeError)),
                                                 _says_must_not_modify(error))
        return case
    if draw(st.booleans()):
        law = draw(st.sampled_from(MISSHAPEN_LAWS))
        return refused(call(simulate, law, q, dq, t_final, **kwargs), "controller", law.__name__)
    t_bad = draw(reals(0.01, 0.9 * t_final))
    law = Arg(reshaping_law(t_bad), f"reshaping_law({t_bad!r})")
    return refused(call(simulate, law, q, dq, t_final, **kwargs), "controller", "reshaping")


def _says_must_not_modify(error):
    assert re.search(r"modif|read-only|write", str(error)), \
        f"the refusal does not say the law must not modify its arguments: {error}"


@examples(20)
@given(case=law_cases(("valid",)))
def test_laws_valid(case, tallies, real_stderr, warm):
    """Valid laws (Python functions and objects, tuples, lists, ints, a compiled law; on the
    compiled path and on scipy's) give finite results, single runs and batches."""
    check_case(case, tallies("laws: valid (Python and compiled)"), real_stderr)


@examples(24)
@given(case=law_cases(("fault",)))
def test_laws_non_finite_output(case, tallies, real_stderr, warm):
    """A law that returns NaN or inf (from t = 0 or later; Python and compiled): a SimulationError
    naming the law with t, q, dq and what it returned (at t = 0 within AT_ONCE_SECONDS); in a batch
    with on_failure="record" a "non-finite" status for exactly the runs at fault."""
    check_case(case, tallies("laws: non-finite output"), real_stderr)


@examples(16)
@given(case=law_cases(("raise",)))
def test_laws_that_raise(case, tallies, real_stderr, warm):
    """A law whose code raises (Python and compiled, single runs and batches): a SimulationError
    naming the law, chained from the law's own exception."""
    check_case(case, tallies("laws: exceptions"), real_stderr)


@examples(16)
@given(case=law_cases(("write", "compiled refused")))
def test_laws_that_write_or_read_past(case, tallies, real_stderr, warm):
    """A law that writes into q, dq or ref (from t = 0 or later), and compiled laws that write or
    read past their arrays: refused, naming `controller` (a write: saying it must not modify them)."""
    check_case(case, tallies("laws: writes into the arguments, reads past them"), real_stderr)


@examples(4, cap=50)
@given(case=law_cases(("unlock",)))
def test_laws_writes_never_reach_the_state(case, tallies, real_stderr, warm):
    """A law that makes its q writable again (setflags) and writes: refused, or without effect."""
    check_case(case, tallies("laws: a write after setflags(write=True)"), real_stderr)


@examples(12)
@given(case=law_cases(("shape",)))
def test_laws_of_the_wrong_signature_or_shape(case, tallies, real_stderr, warm):
    """A law with the wrong signature, or an output that is not three numbers (at once or later)."""
    check_case(case, tallies("laws: wrong signature or output shape"), real_stderr)


@st.composite
def agreement_cases(draw):
    t_final = draw(horizons)
    batch = draw(st.booleans())
    n = draw(st.integers(2, 3)) if batch else 1
    q = draw(state_rows(n)) if batch else draw(poses)
    dq = draw(rate_rows(n)) if batch else draw(rates)
    reference = draw(references(t_final, compiled_only=True))
    return q, dq, t_final, reference


@examples(4)
@given(inputs=agreement_cases())
def test_law_paths_agree(inputs, tallies, real_stderr, warm):
    """probe_law as Python (scipy's DOP853) and compiled (omnitrack's) gives the same run."""
    q, dq, t_final, reference = inputs
    options = dict(rtol=1e-8, atol=1e-8, **({} if reference is None else {"reference": reference}))
    tally = tallies("simulate: the Python and compiled forms of a law agree")
    runs = [check_case(call(simulate, law, q, dq, t_final, **options), tally, real_stderr)
            for law in (probe_law, probe_law_compiled)]
    python, compiled = runs
    for name in ("isi", "rmse_e", "rmse_de", "q_final", "dq_final"):
        np.testing.assert_allclose(getattr(python, name), getattr(compiled, name), rtol=1e-6, atol=1e-6, err_msg=name)


# =========================================================================== memory of the output grid
def physical_memory() -> int:
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


#: An output time costs at least q and dq of every run (6 floats); at most, generously, this.
GRID_BYTES_AT_LEAST, GRID_BYTES_AT_MOST = 48, 4096


def estimate_check(case):
    def check(result, error):
        check_refusal(case, error, 0.0, (ValueError,))
        assert re.search(r"\d\s*(bytes|[KMGTPE]i?B|kB)\b", str(error)), f"the refusal gives no estimate: {error}"
    return check


@st.composite
def memory_cases(draw) -> Call:
    """Output grids (n_points, t_eval, a batch with a grid) whose estimate is far above
    ``memory_share`` of the physical memory (refused at once, naming the grid's argument and giving
    the estimate) or far below it (run); and invalid values of ``memory_share``."""
    memory = physical_memory()
    t_final = draw(horizons)
    batch = draw(st.booleans())
    n = draw(st.integers(2, 4)) if batch else 1
    controller = draw(builtin_controllers())
    q = draw(state_rows(n)) if batch else draw(poses)
    kind = draw(st.sampled_from(["over", "over", "over default", "under", "no grid", "bad share"]))
    kwargs = dict(rtol=1e-6, atol=1e-6)
    if kind == "bad share":
        kwargs["memory_share"] = draw(st.sampled_from([0.0, -0.5, math.nan, math.inf, 1.5, "half", True]))
        kwargs["n_points"] = 3
        return refused(call(simulate, controller, q, (0.0, 0.0, 0.0), t_final, **kwargs), "memory_share")
    if kind == "over default":  # the default share (0.5): a grid of terabytes
        kwargs["n_points"] = draw(st.integers(10**11, 10**14))
        case = refused(call(simulate, controller, q, (0.0, 0.0, 0.0), t_final, **kwargs), "n_points",
                       limit=AT_ONCE_SECONDS)
        case.expect = estimate_check(case)
        return case
    if kind == "no grid":  # a batch without a grid needs no grid memory, whatever the share
        kwargs["memory_share"] = draw(st.floats(1e-12, 1e-9))
        return call(simulate, controller, draw(state_rows(max(n, 2))), (0.0, 0.0, 0.0), t_final, **kwargs)
    points = draw(st.integers(2, 200))
    if kind == "under":
        kwargs["memory_share"] = draw(st.sampled_from([0.5, 1.0, 0.1]))
        need = GRID_BYTES_AT_MOST * points * n
        assert need < kwargs["memory_share"] * memory / 10
    else:
        need = GRID_BYTES_AT_LEAST * points * n
        kwargs["memory_share"] = need / memory / draw(st.sampled_from([10.0, 1e3, 1e6]))
    use_t_eval = draw(st.booleans())
    if use_t_eval:
        kwargs["t_eval"] = np.linspace(0.0, t_final, points)
    else:
        kwargs["n_points"] = points
    case = call(simulate, controller, q, (0.0, 0.0, 0.0), t_final, **kwargs)
    if kind == "under":
        return case
    case = refused(case, "t_eval" if use_t_eval else "n_points", limit=AT_ONCE_SECONDS)
    case.expect = estimate_check(case)
    return case


@examples(40)
@given(case=memory_cases())
def test_memory_share(case, tallies, real_stderr, warm):
    """A grid over ``memory_share`` of the memory is refused at once with its estimate; under it, it runs."""
    check_case(case, tallies("simulate: memory_share of the output grid"), real_stderr)


# =========================================================================== results are values
@st.composite
def result_cases(draw):
    """A SimulationResult (built-in, Python or compiled law), a BatchResult (with failed runs
    recorded: NaN in them) or a SampledRun, and a second, different one."""
    kind = draw(st.sampled_from(["run", "law run", "batch", "sampled"]))
    t_final = draw(st.sampled_from([0.5, 1.0]))
    q, dq = draw(poses), draw(rates)
    other_q = (q[0] + 1.0, q[1], q[2])
    if kind == "sampled":
        controller = draw(builtin_controllers(sampled=True))
        rate = draw(st.sampled_from([20.0, 50.0]))
        options = dict(rate=rate, pose_noise=draw(st.sampled_from([0.0, 0.01])), seed=draw(st.integers(0, 2**32)),
                       velocity=draw(st.sampled_from(["exact", "difference"])))
        return (call(simulate_sampled, controller, q, dq, t_final, **options),
                call(simulate_sampled, controller, other_q, dq, t_final, **options))
    options = dict(rtol=1e-6, atol=1e-6, n_points=draw(st.integers(0, 40)))
    if kind == "batch":
        controller = draw(builtin_controllers())
        starts = draw(state_rows(draw(st.integers(1, 3))))
        if draw(st.booleans()):  # a run that fails (past the blow-up bound at t = 0): NaN in its fields
            starts = np.vstack([starts, [[1e13, 0.0, 0.0]]])
        return (call(simulate, controller, starts, dq, t_final, on_failure="record", **options),
                call(simulate, controller, starts + 1.0, dq, t_final, on_failure="record", **options))
    law = draw(st.sampled_from([Arg(tanh_law, "tanh_law"), Arg(probe_law_compiled, "probe_law_compiled")])) \
        if kind == "law run" else draw(builtin_controllers())
    return call(simulate, law, q, dq, t_final, **options), call(simulate, law, other_q, dq, t_final, **options)


@examples(20)
@given(cases=result_cases(), touch_controls=st.booleans())
def test_results_are_values(cases, touch_controls, tallies, real_stderr, warm):
    """SimulationResult, BatchResult and SampledRun are values: the same run made twice compares
    equal (==), a different run unequal; they pickle and unpickle (the controls included) and compare
    equal after the round trip; a SampledRun has e_final, to_frame() and summary() like a
    SimulationResult."""
    tally = tallies("results: pickle round trip and ==")
    case, other_case = cases
    result, error, _ = run_case(case, tally, real_stderr)
    assert error is None, f"the run raised {describe(error)}"
    twin, error, _ = run_case(case, tally, real_stderr)
    assert error is None, f"the same run, again, raised {describe(error)}"
    other, error, _ = run_case(other_case, tally, real_stderr)
    assert error is None, f"the other run raised {describe(error)}"
    assert (result == result) is True
    assert (twin == result) is True, "the same run, made twice, does not compare equal"
    assert (result == other) is False, "two different runs compare equal"
    if isinstance(result, SimulationResult) and touch_controls:
        _ = result.U
    copy = pickle.loads(pickle.dumps(result))
    assert type(copy) is type(result)
    assert (copy == result) is True, "the unpickled result does not compare equal to the original"
    if isinstance(result, SimulationResult):
        for part in ("U0", "U1", "U2", "P_inverse"):
            np.testing.assert_array_equal(getattr(copy.controls, part), getattr(result.controls, part), err_msg=part)
        # U is recomputed (einsum) on every read: the same values laid out differently may round differently
        np.testing.assert_allclose(copy.U, result.U, rtol=1e-14, atol=0.0)
    if isinstance(result, SampledRun):
        np.testing.assert_array_equal(result.e_final, result.e[-1])
        frame = result.to_frame()
        assert len(frame) == result.t.size and "t" in frame.columns
        summary = result.summary()
        assert math.isfinite(summary["isi"]) and math.isfinite(summary["rmse_e"])
        assert np.allclose(summary["e_final"], result.e_final)


# =========================================================================== the digital path
@st.composite
def sampled_cases(draw) -> Call:
    """simulate_sampled, valid (t_final a whole number of samples) or with one invalid argument."""
    controller = draw(builtin_controllers(sampled=True))
    rate = draw(st.sampled_from([20.0, 50.0, 100.0]))
    t_final = draw(st.integers(5, 100)) / rate
    q, dq = draw(poses), draw(rates)
    velocity = draw(st.sampled_from(["exact", "difference", "filtered"]))
    kwargs = dict(rate=rate, velocity=velocity)
    if velocity == "filtered":
        kwargs["filter_time"] = draw(reals(0.01, 0.5))
    if draw(st.booleans()):
        kwargs["pose_noise"] = draw(reals(0.0, 0.1) | triples(0.0, 0.05))
        kwargs["seed"] = draw(st.integers(0, 2**32))
    if draw(st.booleans()):
        kwargs["params"] = draw(robots)
    reference = draw(references(t_final, compiled_only=True))
    if reference is not None:
        kwargs["reference"] = reference
    if draw(st.booleans()):
        kwargs["input_limit"] = draw(reals(1.0, 1000.0))
    if draw(st.booleans()):
        kwargs["max_step"] = draw(reals(1e-3, 1e-2))
    args = dict(controller=controller, q_initial=q, dq_initial=dq, t_final=t_final)
    if not draw(st.booleans()):
        return call(simulate_sampled, *args.values(), **kwargs)
    positive = [0.0, -1.0, math.nan, math.inf, *NOT_REAL]
    table = [("controller", v, ("controller",)) for v in (None, "bounded", 3.0, [tanh_law])]  # a law is valid
    table += [("t_final", v, ("t_final",)) for v in positive] + [("t_final", t_final + 0.5 / rate, ("t_final", "rate"))]
    table += [("rate", v, ("rate",)) for v in positive]
    table += [("rate", 1e9, ("rate", "t_final"))]  # more than 5e7 samples
    table += [("pose_noise", v, ("pose_noise",)) for v in (-0.1, math.nan, math.inf, (1.0, 2.0), ("a", "b", "c"), "x",
                                                           None, (0.1, -0.1, 0.0), [[0.1, 0.1, 0.1]])]
    table += [("velocity", v, ("velocity",)) for v in ("fast", None, ["exact"], "")]
    table += [("filter_time", v, ("filter_time",)) for v in (-1.0, math.nan, math.inf, "x")]
    table += [("filter_time", 0.1 if velocity != "filtered" else 0.0, ("filter_time",))]
    table += [("seed", v, ("seed",)) for v in (-1, "x", 1.5, [-1])]
    table += [("params", v, ("params",)) for v in ("x", {}, [P])]
    table += [("reference", v, ("reference",)) for v in ((1, 2), "paper",
                                                         Arg(CallableReference(Evaluate(Arg(HarmonicReference.paper(), "HarmonicReference.paper()"))),
                                                             "CallableReference(Evaluate(HarmonicReference.paper()))"))]
    table += [("reference", Arg(SampledReference.from_function(HarmonicReference.paper(), t_final / 2, 0.01),
                                f"SampledReference.from_function(HarmonicReference.paper(), {t_final / 2!r}, 0.01)"),
               ("t_final", "reference"))]
    table += [(name, v, (name,)) for name in ("input_limit", "max_step", "settle_tol", "blowup")
              for v in (0.0, -1.0, math.nan, "x")]
    table += [(name, v, (name,)) for name in ("q_initial", "dq_initial")
              for v in ((1.0, 2.0), np.zeros((2, 3)), (math.nan, 0.0, 0.0), "abc", None)]
    table += [("q_initial", (1e13, 0.0, 0.0), ("q_initial", "blowup"))]
    table += [("memory_share", v, ("memory_share",)) for v in (0.0, -1.0, math.nan, 2.0, "x")]
    name, value, names = draw(st.sampled_from(table))
    if name in args:
        args[name] = value
    else:
        kwargs[name] = value
        if name == "seed":  # a seed that is used
            kwargs["pose_noise"] = 0.01
    return refused(call(simulate_sampled, *args.values(), **kwargs), *names)


@examples(60)
@given(case=sampled_cases())
def test_sampled_runs(case, tallies, real_stderr, warm):
    """simulate_sampled: a valid run is finite; an invalid argument is refused naming it."""
    result = check_case(case, tallies("simulate_sampled: valid runs and one invalid argument"), real_stderr)
    if not case.invalid:
        assert isinstance(result, SampledRun)
        np.testing.assert_array_equal(result.e_final, result.e[-1])


def in_child(function, seconds: float):
    """``function()`` in a forked child: its ending as (name, message, raised in the package), or None
    if it still runs after ``seconds`` (the child is then killed)."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: no pytest, no cleanup, just the ending
        os.close(read)
        try:
            try:
                function()
                ending = ("returned", "", True)
            except Exception as exc:  # noqa: BLE001
                ending = (type(exc).__name__, str(exc), in_package(last_frame(exc)))
            os.write(write, pickle.dumps(ending))
        finally:
            os._exit(0)
    os.close(write)
    try:
        ready, _, _ = select.select([read], [], [], seconds)
        if not ready:
            os.kill(pid, signal.SIGKILL)
            return None
        data = b""
        while chunk := os.read(read, 65536):
            data += chunk
        return pickle.loads(data) if data else ("died", "", False)
    finally:
        os.close(read)
        os.waitpid(pid, 0)


@st.composite
def endless_sampled_cases(draw) -> Call:
    """simulate_sampled asked for an absurd number of integration steps (more than 1e10: a tiny
    ``max_step``, or a huge hold interval): it must refuse, not run for hours."""
    controller = draw(builtin_controllers())
    if draw(st.booleans()):
        rate = draw(st.sampled_from([1.0, 2.0, 10.0]))
        t_final = draw(st.integers(1, 10)) / rate
        max_step = draw(st.floats(1e-15, 1e-11))
        return refused(call(simulate_sampled, controller, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), t_final, rate=rate,
                            max_step=max_step), "max_step", "rate", "t_final")
    rate = draw(st.sampled_from([1e-300, 1e-200, 1e-20]))
    return refused(call(simulate_sampled, controller, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0 / rate, rate=rate),
                   "max_step", "rate", "t_final")


@examples(3, cap=10)
@given(case=endless_sampled_cases())
def test_sampled_runs_end(case, tallies, real_stderr, warm):
    """An absurdly long digital run is refused within the limit (run in a forked child, killed after it)."""
    tally = tallies("simulate_sampled: absurdly many steps (in a child process)")
    start = time.perf_counter()
    ending = in_child(case.run, 4 * REFUSAL_SECONDS)
    taken = time.perf_counter() - start
    tally.add(case, "still running, killed" if ending is None else ending[0], taken)
    assert ending is not None, f"still running after {4 * REFUSAL_SECONDS} s (killed)"
    name, message, from_package = ending
    assert name in ("ValueError", "TypeError", "SimulationError"), f"it ended in {name}: {message}"
    assert from_package, f"{name} not raised by omnitrack's code: {message}"
    assert any(f"`{n}`" in message for n in case.names), f"the message names none of {case.names}: {message!r}"

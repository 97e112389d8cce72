"""Property-based tests of the command line ``python -m omnitrack``: generated ``simulate`` and
``batch`` command lines, CSV files of initial states (``batch --initial-states``) and sampled
references (``--reference csv=FILE``), valid and invalid.

The rules every generated command line must satisfy (see ``omnitrack.cli``, "Errors"):

- **invalid** (a bad option or file, or a run that fails): exit status 2 (bad usage) or 1 (a failed
  simulation, an output that cannot be written), and exactly one line on stderr, beginning
  ``omnitrack: error:`` and naming the option at fault; no traceback. It ends within its limit.
- **valid**: exit status 0, nothing on stderr, finite numbers in the JSON summary, in the ``--csv``
  time series and in every ok row of the ``--out`` file of a batch (the rows in the input's order).

The command lines run in-process (``omnitrack.cli.main`` with capsys), each under the hang guard of
``test_properties`` (whose helpers and counting this module shares); a few run as real processes.
"""
from __future__ import annotations

import csv
import json
import math
import os
import shlex
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, strategies as st

from omnitrack import BoundedController, simulate
from omnitrack.cli import main
from test_properties import REFUSAL_SECONDS, VALID_SECONDS, Tally, examples, guarded, reals

# capsys is function-scoped; every case reads (and so resets) what it captured
CLI = dict(suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
SUBPROCESS_SECONDS = 60.0
BATCH_COLUMNS = ["q1_initial", "q2_initial", "q3_initial", "dq1_initial", "dq2_initial", "dq3_initial", "isi",
                 "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing", "t_settle", "status", "message"]
STATE_COLUMNS = ("q1", "q2", "q3", "dq1", "dq2", "dq3")
SUMMARY_NUMBERS = ("isi", "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing", "t_final", "h")
SUMMARY_VECTORS = ("q_final", "dq_final", "e_final", "de_final")


class Command:
    """One generated command line: its arguments (``{dir}`` stands for the case's own directory), the
    files to create there, whether it is invalid and which options its error line may name."""

    def __init__(self, argv, files=None, invalid=False, options=(), check=None, limit=None):
        self.argv, self.files, self.invalid, self.options = list(argv), dict(files or {}), invalid, tuple(options)
        self.check = check    # check(out, directory) of a valid run's output
        self.limit = limit if limit is not None else (REFUSAL_SECONDS if invalid else VALID_SECONDS)

    @property
    def text(self) -> str:
        lines = ["python -m omnitrack " + shlex.join(self.argv)]
        for name, content in self.files.items():
            if content is None:
                lines.append(f"  with {{dir}}/{name} a directory")
                continue
            shown = content if len(content) < 1500 else content[:1500] + b"..."
            lines.append(f"  with {{dir}}/{name} = {shown!r}")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return self.text

    def materialize(self, directory: str) -> list:
        for name, content in self.files.items():
            path = os.path.join(directory, name)
            if content is None:  # a directory of that name
                os.makedirs(path, exist_ok=True)
            else:
                with open(path, "wb") as handle:
                    handle.write(content)
        return [a.replace("{dir}", directory) for a in self.argv]


def tally_of(property_report, name) -> Tally:
    return Tally(property_report, name)


def run_command(command: Command, tally: Tally, capsys, stream):
    """``main(argv)`` in-process under the hang guard; the rules applied, returns (code, out, err)."""
    with tempfile.TemporaryDirectory() as directory:
        argv = command.materialize(directory)
        capsys.readouterr()
        code, error, taken = guarded(lambda: main(argv), stream, text=command.text)
        out, err = capsys.readouterr()
        tally.add(command, f"main raised {type(error).__name__}" if error is not None else f"exit {code}", taken)
        assert error is None, f"main raised {type(error).__name__}: {error} (a traceback)"
        check_ending(command, code, out, err, directory)
        assert taken < command.limit, f"it took {taken:.2f} s (limit {command.limit} s)"
    return code, out, err


def check_ending(command: Command, code, out, err, directory) -> None:
    assert "Traceback" not in out + err, f"a traceback: {err}"
    if command.invalid:
        assert code in (1, 2), f"exit status {code} for an invalid command line (stderr {err!r})"
        lines = err.splitlines()
        assert len(lines) == 1, f"stderr has {len(lines)} lines, not one: {err!r}"
        assert lines[0].startswith("omnitrack: error:"), f"stderr does not begin 'omnitrack: error:': {err!r}"
        if command.options:
            assert any(option in lines[0] for option in command.options), \
                f"the error names none of {', '.join(command.options)}: {lines[0]!r}"
        return
    assert code == 0, f"exit status {code} for a valid command line: {err!r}"
    assert err == "", f"stderr of a valid run: {err!r}"
    if command.check is not None:
        command.check(out, directory)


# =========================================================================== numbers and files
def number_text(value: float, draw) -> str:
    """``value`` written as a user might: repr, %g, exponent form, or with a plus sign."""
    style = draw(st.sampled_from(["repr", "g", "e", "plus"]))
    if style == "g":
        return f"{value:g}"
    if style == "e":
        return f"{value:e}"
    if style == "plus" and math.copysign(1.0, value) > 0:
        return f"+{value!r}"
    return repr(value)


def triple_text(values, draw) -> str:
    sep = draw(st.sampled_from([",", ",", ", "]))
    return sep.join(number_text(v, draw) for v in values)


def triple(lo, hi):
    return st.tuples(reals(lo, hi), reals(lo, hi), reals(lo, hi))


def csv_bytes(header, rows, draw, bom=None, crlf=None, blank_lines=None) -> bytes:
    """A CSV file as a user's tool might write it: optional BOM, CRLF, blank lines, spaces."""
    bom = draw(st.booleans()) if bom is None else bom
    crlf = draw(st.booleans()) if crlf is None else crlf
    blank_lines = draw(st.booleans()) if blank_lines is None else blank_lines
    end = "\r\n" if crlf else "\n"
    spaced = draw(st.booleans())
    lines = [",".join((f" {h} " if spaced else h) for h in header)]
    for row in rows:
        lines.append(",".join(row))
        if blank_lines and draw(st.booleans()):
            lines.append("")
    text = end.join(lines) + (end if draw(st.booleans()) else "")
    return ("\ufeff" if bom else "").encode() + text.encode()


# =========================================================================== options shared by both commands
CONTROLLERS = ("unbounded", "bounded", "pdplus", "cylindrical", "computed_torque")
PARAM_RANGES = {"m0": (5.0, 60.0), "m1": (0.2, 5.0), "r": (0.05, 0.3), "a": (0.1, 0.5), "d": (0.0, 0.2),
                "alpha": (-7.0, 7.0), "rho0": (0.05, 0.5), "rho1": (0.01, 0.2), "rho3": (0.01, 0.2),
                "cv": (0.0, 0.5), "h": (0.0, 50.0), "cu": (0.1, 10.0)}


def put(argv: list, option: str, value: str, draw) -> None:
    """``--option value`` or ``--option=value`` (a value may begin with a minus sign either way)."""
    if draw(st.booleans()):
        argv += [option, value]
    else:
        argv.append(f"{option}={value}")


def reference_csv(t_final, draw, step=None):
    """A valid ``--reference csv=FILE`` table: uniformly spaced t from 0 to at least ``t_final``."""
    step = step or draw(st.sampled_from([0.01, 0.02, 0.05, 0.1, 0.2]))
    n = max(6, int(math.ceil(t_final / step - 1e-9)) + 1 + draw(st.integers(0, 3)))
    cx, cy, ax, ay = draw(reals(-20, 20)), draw(reals(-20, 20)), draw(reals(0, 30)), draw(reals(0, 30))
    w, psi0, rate = draw(reals(0.1, 3.0)), draw(reals(-3, 3)), draw(reals(-10, 10))
    t = [float(tk) for tk in step * np.arange(n)]
    rows = [[repr(tk), repr(cx + ax * math.cos(w * tk)), repr(cy + ay * math.sin(w * tk)),
             repr(psi0 + rate * tk)] for tk in t]
    return ["t", "q1", "q2", "q3"], rows


@st.composite
def run_options(draw, t_final):
    """The options of a valid run (controller, gains, parameters, reference, limits, tolerances),
    as an argv list and the files they read."""
    argv, files = [], {}
    name = draw(st.sampled_from(CONTROLLERS))
    put(argv, "--controller", name, draw)
    put(argv, "--gamma", triple_text(draw(triple(0.5, 100.0)), draw), draw)
    if name in ("unbounded", "computed_torque"):
        put(argv, "--mu", triple_text(draw(triple(0.0, 50.0)), draw), draw)
    if name == "cylindrical" and draw(st.booleans()):
        put(argv, "--third", draw(st.sampled_from(["sin", "sin_half", "two_sin_half"])), draw)
    put(argv, "--t-final", number_text(t_final, draw), draw)
    changes = draw(st.sets(st.sampled_from(sorted(PARAM_RANGES)), max_size=4))
    if {"cv", "h"} <= changes:
        changes.discard("cv")
    damping_by_h = "h" not in changes and "cv" not in changes and draw(st.booleans())
    for param in sorted(changes):
        put(argv, "--param", f"{param}={number_text(draw(reals(*PARAM_RANGES[param])), draw)}", draw)
    if damping_by_h:
        put(argv, "--h", number_text(draw(reals(0.0, 50.0)), draw), draw)
    kind = draw(st.sampled_from(["none", "paper", "ellipse", "csv"]))
    if kind == "paper":
        put(argv, "--reference", "paper", draw)
    elif kind == "ellipse":
        values = [draw(reals(-20, 20)), draw(reals(-20, 20)), draw(reals(0, 30)), draw(reals(0, 30)),
                  draw(reals(-3, 3)), draw(reals(-10, 10))]
        if draw(st.booleans()):
            values.append(draw(reals(0.1, 3.0)))
        put(argv, "--reference", "ellipse=" + ",".join(number_text(v, draw) for v in values), draw)
    elif kind == "csv":
        header, rows = reference_csv(t_final, draw)
        files["reference.csv"] = csv_bytes(header, rows, draw, blank_lines=False)
        put(argv, "--reference", "csv={dir}/reference.csv", draw)
    if draw(st.booleans()):
        put(argv, "--input-limit", number_text(draw(reals(1.0, 1000.0)), draw), draw)
    if draw(st.booleans()):
        tol = draw(st.sampled_from([1e-6, 1e-8, 1e-10]))
        put(argv, "--rtol", number_text(tol, draw), draw)
        put(argv, "--atol", number_text(tol, draw), draw)
    if draw(st.booleans()):
        put(argv, "--max-steps", str(draw(st.integers(10**5, 10**7))), draw)
    return argv, files


def finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_json(out, directory):
    lines = out.strip().splitlines()
    assert len(lines) == 1, f"--json printed {len(lines)} lines"
    summary = json.loads(lines[0])
    for key in SUMMARY_NUMBERS:
        assert finite(summary[key]), f"{key} is not a finite number in the JSON summary: {summary[key]!r}"
    for key in SUMMARY_VECTORS:
        assert len(summary[key]) == 3 and all(finite(v) for v in summary[key]), f"{key}: {summary[key]!r}"
    assert summary["t_settle"] is None or finite(summary["t_settle"])


def check_readable(out, directory):
    assert "ISI" in out and "RMSE(e)" in out
    assert "nan" not in out.lower().replace("nanoseconds", ""), f"NaN in the summary: {out}"


def check_series(n_points):
    def check(out, directory):
        with open(os.path.join(directory, "series.csv"), newline="") as handle:
            rows = list(csv.reader(handle))
        assert rows[0][:4] == ["t", "q1", "q2", "q3"]
        assert len(rows) == n_points + 1, f"{len(rows) - 1} rows for --n-points {n_points}"
        values = np.array(rows[1:], dtype=float)
        assert np.all(np.isfinite(values)), "a non-finite number in the --csv time series"
    return check


def both(*checks):
    def check(out, directory):
        for c in checks:
            c(out, directory)
    return check


# =========================================================================== simulate
@st.composite
def simulate_commands(draw, invalid=None) -> Command:
    """``simulate`` command lines: valid, or with one option (or file) made invalid."""
    t_final = draw(st.sampled_from([0.5, 1.0, 2.0]) | reals(0.5, 2.0))
    argv, files = draw(run_options(t_final))
    argv = ["simulate"] + argv
    put(argv, "--q-initial", triple_text(draw(st.tuples(reals(-100, 100), reals(-100, 100), reals(-10, 10))), draw),
        draw)
    put(argv, "--dq-initial", triple_text(draw(triple(-20, 20)), draw), draw)
    json_out = draw(st.booleans())
    checks = [check_json if json_out else check_readable]
    if json_out:
        argv.append("--json")
    if draw(st.booleans()):
        n_points = draw(st.integers(2, 30))
        argv += ["--csv", "{dir}/series.csv", "--n-points", str(n_points)]
        checks.append(check_series(n_points))
    if not (draw(st.sampled_from([False, True, True])) if invalid is None else invalid):
        return Command(argv, files, check=both(*checks))
    return invalidate(argv, files, draw, t_final)


BAD_OPTIONS = {
    "--controller": ["pid", "", "Bounded", "bounded,pdplus"],
    "--gamma": ["1,2", "a,b,c", "0,1,1", "-1,1,1", "nan,1,1", "inf,1,1", "1,,2", "", " ", "1,2,3,4", "1e400,1,1"],
    "--q-initial": ["1,2", "nan,0,0", "1e13,0,0", "x,y,z", "", "0,0,inf"],
    "--dq-initial": ["1,2,3,4", "-inf,0,0", "1e300,0,0", "one,two,three"],
    "--t-final": ["0", "-1", "nan", "inf", "abc", "1e400", "", "-0"],
    "--h": ["-1", "nan", "x", "inf", ""],
    "--input-limit": ["0", "-1", "inf", "nan", "x", "-inf", ""],
    "--rtol": ["0", "1e-20", "-1", "nan", "x", "inf"],
    "--atol": ["0", "-1", "x", "nan", "inf"],
    "--max-steps": ["0", "-1", "1.5", "x", "1e3", ""],
    "--param": ["mass=3", "m0", "m0=", "m0=abc", "m0=-1", "r=0", "d=-0.1", "h=-1", "=3", "alpha=nan", "m1=inf",
                "cu=0", "rho3=-1e-300"],
    "--reference": ["circle=1", "ellipse=1,2,3", "ellipse=1,2,3,4,5,nan", "ellipse=1,2,3,4,5,6,0", "csv=",
                    "csv={dir}/missing.csv", "ellipse", "ellipse=1,2,3,4,5,6,7,8", "ellipse=a,b,c,d,e,f",
                    "ellipse=1,2,3,4,5,6,-1"],
}
EXTRA_NAMES = {"--reference": ("--reference",), "--param": ("--param",), "--h": ("--h",)}


def invalidate(argv, files, draw, t_final, command="simulate") -> Command:
    """``argv`` with one option made invalid (or a structural mistake); the error must name it."""
    what = draw(st.sampled_from(["value", "value", "value", "structure", "reference file", "output"]))
    if what == "value":
        option = draw(st.sampled_from(sorted(BAD_OPTIONS)))
        if command == "batch" and option in ("--q-initial", "--dq-initial"):
            option = "--t-final"
        bad = draw(st.sampled_from(BAD_OPTIONS[option]))
        argv = drop_option(argv, option) if option not in ("--param",) else argv
        if option == "--h":
            argv = [a for a in argv if not (a.startswith("h=") or a.startswith("--param=h=") or a.startswith("cv=")
                                            or a.startswith("--param=cv="))]
            argv = drop_dangling_param(argv)
        argv = argv + [f"{option}={bad}"] if bad.startswith("-") or bad == "" else argv + [option, bad]
        names = (option,) + EXTRA_NAMES.get(option, ())
        if option == "--param" and "=" in bad and bad.split("=")[0] not in ("", "m0", "mass"):
            names += (f"--param {bad.split('=')[0]}",)
        return Command(argv, files, invalid=True, options=names)
    if what == "reference file":
        header, rows = reference_csv(t_final, draw)
        how = draw(st.sampled_from(["t from 0.1", "uneven", "decreasing", "five rows", "too short", "nan", "no q3",
                                    "extra column", "twice t", "empty", "header only", "text", "not utf-8",
                                    "fields", "quote", "directory"]))
        content = None
        if how == "t from 0.1":
            rows = [[repr(float(r[0]) + 0.1)] + r[1:] for r in rows]
        elif how == "uneven":
            rows[2][0] = repr(float(rows[2][0]) + 0.003)
        elif how == "decreasing":
            rows = [[r[0]] + s[1:] for r, s in zip(rows, rows)][::-1]
        elif how == "five rows":
            rows = rows[:5]
        elif how == "too short":
            step = float(rows[1][0])
            keep = max(6, int(t_final / step) - 2)
            rows = rows[:keep]
            if float(rows[-1][0]) >= t_final:
                rows = [[repr(float(r[0]) / 10)] + r[1:] for r in rows]
        elif how == "nan":
            rows[3][2] = draw(st.sampled_from(["nan", "inf", "-inf", "NaN"]))
        elif how == "no q3":
            header, rows = header[:3], [r[:3] for r in rows]
        elif how == "extra column":
            header, rows = header + ["q4"], [r + ["0"] for r in rows]
        elif how == "twice t":
            header = ["t", "q1", "t", "q3"]
        elif how == "empty":
            content = b""
        elif how == "header only":
            content = b"t,q1,q2,q3\n"
        elif how == "text":
            rows[1][1] = "one"
        elif how == "not utf-8":
            content = b"t,q1,q2,q3\n0,\xff\xfe,0,0\n"
        elif how == "fields":
            rows[2] = rows[2] + ["7"]
        elif how == "quote":
            content = b't,q1,q2,q3\n0,"1,2,3\n'
        if how == "directory":
            files = dict(files, **{"reference.csv": None})
        else:
            files = dict(files, **{"reference.csv": content if content is not None
                                   else csv_bytes(header, rows, draw, blank_lines=False)})
        argv = drop_option(argv, "--reference") + ["--reference", "csv={dir}/reference.csv"]
        names = ("--reference", "--t-final") if how == "too short" else ("--reference",)
        return Command(argv, files, invalid=True, options=names)
    if what == "output":
        if command == "batch":
            how = draw(st.sampled_from(["missing dir", "directory", "same as input", "on-failure"]))
            argv = drop_option(argv, "--out")
            if how == "on-failure":
                return Command(drop_option(argv, "--on-failure") + ["--out", "{dir}/out.csv", "--on-failure",
                                                                     draw(st.sampled_from(["maybe", "", "RAISE"]))],
                               files, invalid=True, options=("--on-failure",))
            target = {"missing dir": "{dir}/nowhere/out.csv", "directory": "{dir}",
                      "same as input": "{dir}/states.csv"}[how]
            return Command(argv + ["--out", target], files, invalid=True, options=("--out",))
        how = draw(st.sampled_from(["missing dir", "directory", "n-points alone", "n-points", "huge n-points",
                                    "same as reference"]))
        argv = drop_option(drop_option(argv, "--csv"), "--n-points")
        if how == "n-points alone":
            return Command(argv + ["--n-points", "10"], files, invalid=True, options=("--n-points", "--csv"))
        if how == "n-points":
            bad = draw(st.sampled_from(["1", "0", "-5", "x", "2.5", ""]))
            return Command(argv + ["--csv", "{dir}/series.csv", f"--n-points={bad}"], files, invalid=True,
                           options=("--n-points",))
        if how == "huge n-points":
            bad = draw(st.sampled_from(["1000000000000", "100000000000000000"]))
            return Command(argv + ["--csv", "{dir}/series.csv", "--n-points", bad], files, invalid=True,
                           options=("--n-points",))
        if how == "same as reference":
            header, rows = reference_csv(t_final, draw)
            files = dict(files, **{"reference.csv": csv_bytes(header, rows, draw, blank_lines=False)})
            argv = drop_option(argv, "--reference") + ["--reference", "csv={dir}/reference.csv"]
            return Command(argv + ["--csv", "{dir}/reference.csv"], files, invalid=True, options=("--csv",))
        target = {"missing dir": "{dir}/nowhere/series.csv", "directory": "{dir}"}[how]
        return Command(argv + ["--csv", target], files, invalid=True, options=("--csv",))
    how = draw(st.sampled_from(["drop required", "unknown option", "positional", "mu missing", "mu refused",
                                "third", "h twice", "param twice", "cv and h", "fails", "abbreviation"]))
    name = option_value(argv, "--controller")
    if how == "drop required":
        option = draw(st.sampled_from(["--controller", "--gamma", "--t-final"] + (
            ["--q-initial", "--dq-initial"] if command == "simulate" else ["--initial-states", "--out"])))
        return Command(drop_option(argv, option), files, invalid=True, options=(option,))
    if how == "unknown option":
        option = draw(st.sampled_from(["--foo", "--gama", "--T", "-x"]))
        return Command(argv + [option, "1"], files, invalid=True, options=(option,))
    if how == "abbreviation":
        return Command(drop_option(argv, "--t-final") + ["--t-fin", "1"], files, invalid=True,
                       options=("--t-fin", "--t-final"))
    if how == "positional":
        return Command(argv + ["extra"], files, invalid=True, options=("extra",))
    if how == "mu missing":
        argv = drop_option(drop_option(drop_option(argv, "--controller"), "--mu"), "--third")
        return Command(argv + ["--controller", draw(st.sampled_from(["unbounded", "computed_torque"]))], files,
                       invalid=True, options=("--mu",))
    if how == "mu refused":
        argv = drop_option(drop_option(drop_option(argv, "--controller"), "--mu"), "--third")
        return Command(argv + ["--controller", draw(st.sampled_from(["bounded", "pdplus", "cylindrical"])),
                               "--mu", "1,1,1"], files, invalid=True, options=("--mu",))
    if how == "third":
        argv = drop_option(argv, "--third")
        if name == "cylindrical":
            return Command(argv + ["--third", draw(st.sampled_from(["cos", "SIN", ""]))], files, invalid=True,
                           options=("--third",))
        return Command(argv + ["--third", "sin"], files, invalid=True, options=("--third",))
    if how == "h twice":
        argv = drop_dangling_param([a for a in argv if not (a.startswith(("h=", "cv=", "--param=h=", "--param=cv=")))])
        argv = drop_option(argv, "--h")
        return Command(argv + ["--h", "5", "--param", "h=3"], files, invalid=True, options=("--h", "--param"))
    if how == "param twice":
        return Command(argv + ["--param", "m0=20", "--param", "m0=21"], files, invalid=True, options=("--param",))
    if how == "cv and h":
        argv = drop_dangling_param([a for a in argv if not (a.startswith(("h=", "cv=", "--param=h=", "--param=cv=")))])
        argv = drop_option(argv, "--h")
        return Command(argv + ["--param", "cv=0.06", draw(st.sampled_from(["--h=9", "--param=h=9"]))], files,
                       invalid=True, options=("--param", "--h"))
    # a valid command line whose run fails (the step limit): status 1, one line
    argv = drop_option(argv, "--max-steps") + ["--max-steps", "1"]
    if command == "batch":
        argv = drop_option(argv, "--on-failure") + ["--on-failure", "raise"]
    return Command(argv, files, invalid=True, options=("--max-steps", "max_steps", "step limit", "simulation failed"))


def option_value(argv, option):
    for i, a in enumerate(argv):
        if a == option and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith(option + "="):
            return a[len(option) + 1:]
    return None


def drop_option(argv, option):
    """``argv`` without ``option`` (and its value) wherever it appears."""
    out, skip = [], False
    for a in argv:
        if skip:
            skip = False
            continue
        if a == option:
            skip = option not in ("--json", "--progress", "--no-progress")
            continue
        if a.startswith(option + "="):
            continue
        out.append(a)
    return out


def drop_dangling_param(argv):
    """``argv`` without a ``--param`` whose value was removed."""
    out = []
    for i, a in enumerate(argv):
        if a == "--param" and (i + 1 >= len(argv) or argv[i + 1].startswith("--")):
            continue
        out.append(a)
    return out


@examples(80, **CLI)
@given(command=simulate_commands())
def test_cli_simulate(command, property_report, capsys, real_stderr, warm_cli):
    """``simulate``: a valid command line prints finite numbers (and a finite --csv); an invalid
    option, reference file or output is refused with status 1 or 2 in one line naming it."""
    run_command(command, tally_of(property_report, "cli: simulate"), capsys, real_stderr)


# =========================================================================== batch
def state_rows(draw, n):
    rows = []
    for _ in range(n):
        values = [draw(reals(-100, 100)), draw(reals(-100, 100)), draw(reals(-10, 10)),
                  draw(reals(-20, 20)), draw(reals(-20, 20)), draw(reals(-20, 20))]
        rows.append(values)
    return rows


def check_batch(states):
    """The --out file of a valid batch: one row per input row, in order, ok rows finite."""
    def check(out, directory):
        lines = out.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("omnitrack: wrote"), f"stdout: {out!r}"
        with open(os.path.join(directory, "out.csv"), newline="") as handle:
            rows = list(csv.reader(handle))
        assert rows[0] == BATCH_COLUMNS, rows[0]
        assert len(rows) == len(states) + 1, f"{len(rows) - 1} rows for {len(states)} initial states"
        for k, (row, state) in enumerate(zip(rows[1:], states)):
            record = dict(zip(BATCH_COLUMNS, row))
            assert [float(record[f"{c}_initial"]) for c in STATE_COLUMNS] == state, f"row {k + 1} is not input row {k + 1}"
            assert record["status"] == "0" and record["message"] == "ok", f"valid run {k + 1} failed: {record}"
            for name in ("isi", "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing"):
                assert math.isfinite(float(record[name])), f"row {k + 1}: {name} = {record[name]!r}"
            assert record["t_settle"] == "" or math.isfinite(float(record["t_settle"]))
    return check


def check_failed_rows(n):
    """--on-failure record with every run failing: exit 0, one row each with a status and a message."""
    def check(out, directory):
        with open(os.path.join(directory, "out.csv"), newline="") as handle:
            rows = list(csv.DictReader(handle))
        assert len(rows) == n
        for row in rows:
            assert row["status"] != "0" and row["message"] != "ok"
            assert all(row[name] == "" for name in ("isi", "rmse_e", "rmse_de")), f"a failed run has indices: {row}"
    return check


@st.composite
def batch_commands(draw, invalid=None) -> Command:
    """``batch`` command lines with a generated CSV of initial states: valid, or one thing invalid
    (an option, the states file, the reference file, the output)."""
    t_final = draw(st.sampled_from([0.5, 1.0]) | reals(0.5, 1.5))
    argv, files = draw(run_options(t_final))
    n = draw(st.integers(1, 8))
    states = state_rows(draw, n)
    order = draw(st.permutations(range(6)))
    header = [STATE_COLUMNS[i] for i in order]
    rows = [[number_text(state[i], draw) for i in order] for state in states]
    states = [[float(r[order.index(j)]) for j in range(6)] for r in rows]  # as the file gives them
    argv = ["batch"] + argv + ["--initial-states", "{dir}/states.csv", "--out", "{dir}/out.csv"]
    if draw(st.booleans()):
        argv += ["--on-failure", draw(st.sampled_from(["record", "raise", " record "]))]
    if draw(st.booleans()):
        argv.append("--no-progress")
    kinds = ["valid", "valid", "states", "states", "options", "options", "all fail"]
    if invalid is not None:
        kinds = ["states", "options"] if invalid else ["valid", "all fail"]
    kind = draw(st.sampled_from(kinds))
    if kind == "valid":
        files["states.csv"] = csv_bytes(header, rows, draw)
        return Command(argv, files, check=check_batch(states))
    if kind == "all fail":
        files["states.csv"] = csv_bytes(header, rows, draw)
        argv = drop_option(drop_option(argv, "--max-steps"), "--on-failure") + ["--max-steps", "1"]
        return Command(argv + ["--on-failure", "record"], files, check=check_failed_rows(n))
    if kind == "options":
        files["states.csv"] = csv_bytes(header, rows, draw)
        return invalidate(argv, files, draw, t_final, command="batch")
    how = draw(st.sampled_from(["missing column", "unknown column", "twice", "text", "nan", "beyond bound",
                                "fields", "empty", "header only", "not utf-8", "quote", "missing file",
                                "directory", "no header"]))
    content = None
    if how == "missing column":
        drop = draw(st.integers(0, 5))
        header, rows = header[:drop] + header[drop + 1:], [r[:drop] + r[drop + 1:] for r in rows]
    elif how == "unknown column":
        header, rows = header + ["q4"], [r + ["0"] for r in rows]
    elif how == "twice":
        header = header[:5] + [header[0]]
    elif how == "text":
        rows[-1][draw(st.integers(0, 5))] = draw(st.sampled_from(["abc", "1,5", "0x10", "1e", "--1", "one"]))
        if rows[-1][0] == "1,5":
            rows[-1] = rows[-1]  # a comma in a field: one field too many
    elif how == "nan":
        rows[0][draw(st.integers(0, 5))] = draw(st.sampled_from(["nan", "inf", "-inf", "NaN", "Infinity"]))
    elif how == "beyond bound":
        rows[0][draw(st.integers(0, 5))] = draw(st.sampled_from(["1e13", "-2e12", "1e308", "1e400"]))
    elif how == "fields":
        rows[-1] = rows[-1][:draw(st.integers(0, 5))] if draw(st.booleans()) else rows[-1] + ["1"]
    elif how == "empty":
        content = b""
    elif how == "header only":
        content = (",".join(header) + "\n").encode()
    elif how == "not utf-8":
        content = (",".join(header) + "\n").encode() + b"\xff\xfe\x00," * 5 + b"0\n"
    elif how == "quote":
        content = (",".join(header) + "\n").encode() + b'"1,2,3,4,5,6\n'
    elif how == "no header":
        content = "\n".join(",".join(r) for r in rows).encode()
    if how == "missing file":
        argv = [a.replace("{dir}/states.csv", "{dir}/missing.csv") for a in argv]
        files["states.csv"] = csv_bytes(header, rows, draw)
    elif how == "directory":
        files["states.csv"] = None
    else:
        files["states.csv"] = content if content is not None else csv_bytes(header, rows, draw, blank_lines=False)
    return Command(argv, files, invalid=True, options=("--initial-states",))


@examples(60, **CLI)
@given(command=batch_commands())
def test_cli_batch(command, property_report, capsys, real_stderr, warm_cli):
    """``batch``: a valid CSV of initial states gives one finite ok row per state, in order; a bad
    file, option or output is refused with status 1 or 2 in one line naming it."""
    run_command(command, tally_of(property_report, "cli: batch"), capsys, real_stderr)


# =========================================================================== as real processes
@st.composite
def any_command(draw) -> Command:
    invalid = draw(st.booleans())
    return draw(simulate_commands(invalid) if draw(st.booleans()) else batch_commands(invalid))


@examples(3, cap=30, **CLI)
@given(command=any_command())
def test_cli_as_a_process(command, property_report, real_stderr, warm_cli):
    """The same rules for ``python -m omnitrack`` run as a process: what a user sees, warnings included."""
    tally = tally_of(property_report, "cli: as a process")
    with tempfile.TemporaryDirectory() as directory:
        argv = command.materialize(directory)
        start = time.perf_counter()
        completed = subprocess.run([sys.executable, "-m", "omnitrack", *argv], capture_output=True, text=True,
                                   timeout=SUBPROCESS_SECONDS, cwd=directory)
        taken = time.perf_counter() - start
        tally.add(command, f"exit {completed.returncode}", taken)
        check_ending(command, completed.returncode, completed.stdout, completed.stderr, directory)


# =========================================================================== fixtures
@pytest.fixture(scope="module")
def warm_cli(real_stderr):
    """The compiled integrators the command line uses (single runs and batches), loaded once,
    outside the cases' time limits."""
    def warm():
        ctrl = BoundedController((32.0, 32.0, 1.5))
        simulate(ctrl, (0, 0, 0), (0, 0, 0), 0.5, n_points=2)
        simulate(ctrl, np.zeros((2, 3)), (0, 0, 0), 0.5)
        main(["simulate", "--controller", "bounded", "--gamma", "1,1,1", "--q-initial", "0,0,0",
              "--dq-initial", "0,0,0", "--t-final", "0.1", "--reference", "ellipse=0,0,1,1,0,1"])
    _, error, _ = guarded(warm, real_stderr, 600.0)
    assert error is None, f"the warm-up failed: {error!r}"

"""Command line of omnitrack: ``python -m omnitrack <command> [options]``.

Commands
--------
``simulate``
    One closed-loop run of the robot (2.6) with the paper's parameters (4.1) (changed with
    ``--param`` or ``--h``) tracking the ellipse (4.2) or another reference (``--reference``),
    under one of the controllers::

        python -m omnitrack simulate --controller {unbounded,bounded,pdplus,cylindrical,computed_torque}
            --gamma G1,G2,G3 [--mu M1,M2,M3] --q-initial X,Y,PSI --dq-initial VX,VY,W --t-final T
            [--h H] [--param NAME=VALUE ...] [--reference SPEC] [--input-limit L]
            [--third {sin,sin_half,two_sin_half}] [--rtol R] [--atol A] [--max-steps N]
            [--memory-share F] [--csv FILE [--n-points N]] [--json]

    ``--mu`` is required by ``unbounded`` and ``computed_torque`` and refused by the others;
    ``--third`` (the reading of the garbled angle term of (4.10)) applies to ``cylindrical``
    only. Without ``--json`` a short readable summary is printed; with it, one JSON object: the
    dict of :meth:`omnitrack.simulation.SimulationResult.summary` (``q_final``, ``dq_final``,
    ``e_final``, ``de_final``, ``isi``, ``rmse_e``, ``rmse_de``, ``input_limit``, ...) plus the
    inputs: ``q_initial``, ``dq_initial``, ``param_changes`` (the ``--param``/``--h`` values,
    ``{}`` for none), ``params`` (every parameter of the run, :meth:`RobotParameters.as_dict <omnitrack.parameters.RobotParameters.as_dict>`),
    ``reference`` (``spec`` as given, and what it describes) and, with ``--csv``, ``csv`` and
    ``n_points``. A settling time that was never reached, and an absent input limit, are ``null``.

``batch``
    One run per row of a CSV file of initial states, the results written to a CSV file::

        python -m omnitrack batch --controller ... --gamma ... [--mu ...] --initial-states FILE.csv
            --t-final T --out FILE.csv [--h H] [--param NAME=VALUE ...] [--reference SPEC]
            [--input-limit L] [--third ...] [--rtol R] [--atol A] [--max-steps N]
            [--memory-share F] [--on-failure {record,raise}] [--progress | --no-progress]

    The controller, gain, parameter, reference, input-limit and solver options are those of
    ``simulate``. ``--initial-states`` has a header row naming the columns ``q1,q2,q3,dq1,dq2,dq3``
    (in any order, no others) and one run per row. ``--out`` gets a header and one row per run,
    in the order of the input: ``q1_initial, q2_initial, q3_initial, dq1_initial, dq2_initial,
    dq3_initial, isi, rmse_e, rmse_de, isi_feedforward, isi_stabilizing, t_settle, status,
    message`` (the columns of :meth:`omnitrack.simulation.BatchResult.to_frame`); ``t_settle`` is
    empty for a run that did not settle, the indices are empty for a failed run, ``status`` is 0
    for a run that reached T and ``message`` is ``ok`` or what failed and when. With
    ``--on-failure record`` (the default) a failed run is such a row and the exit status is 0;
    with ``--on-failure raise`` the first failed run ends the command with status 1 and no file
    is written. The runs are integrated in about 20 chunks; a progress bar
    ``[#####...] 512/1000 runs`` on stderr follows them when stderr is a terminal or with
    ``--progress`` (never with ``--no-progress``). On success one line on stdout says how many
    runs were written and how many failed.

``reproduce``
    Regenerate the paper's figures and tables into a directory (``--out DIR``, ``--quiet``);
    provided by :mod:`omnitrack.book.export`, which needs the ``book`` extra. Every file is
    written as the outputs of the other commands are (below): whole or not at all.

Options of the runs
-------------------
``--param NAME=VALUE`` (repeatable)
    Change one field of the parameters (4.1), through
    :meth:`RobotParameters.paper().replace(NAME=VALUE, ...) <omnitrack.parameters.RobotParameters.replace>`:
    NAME is one of ``m0, m1, r, a, d, alpha, rho0, rho1, rho3, cv, cu, h``. ``--h H`` is the
    same as ``--param h=H``. The damping ``h = 3 cv / (2 r^2)`` follows ``cv`` (``6e-2``): a
    changed ``r`` changes ``h`` unless ``h`` is given too; ``cv`` and ``h`` exclude each other.
    ``cu`` scales only the voltages, not the motion.
``--reference SPEC``
    ``paper`` (default): the ellipse (4.2), :meth:`HarmonicReference.paper <omnitrack.reference.HarmonicReference.paper>`.
    ``ellipse=CX,CY,AX,AY,PSI0,RATE[,FREQ]``: :meth:`HarmonicReference.ellipse <omnitrack.reference.HarmonicReference.ellipse>` with
    ``center=(CX, CY)``, ``semi_axes=(AX, AY)``, ``angle0=PSI0``, ``angular_rate=RATE`` and
    ``frequency=FREQ`` (default 1 rad/s, must be > 0); the paper's is
    ``ellipse=1,2,20,30,0.7853981633974483,10``.
    ``csv=FILE``: positions sampled at uniformly spaced times, a header row naming the columns
    ``t,q1,q2,q3`` (m, m, rad) and at least 6 rows, ``t`` starting at 0 and reaching at least
    ``--t-final`` (a longer horizon is refused); the reference is their quintic spline,
    :meth:`SampledReference.from_samples <omnitrack.reference.SampledReference.from_samples>`.
``--input-limit L``
    Saturate every wheel input, ``|U_j| <= L`` N (L > 0); ISI then integrates the applied inputs.
``--csv FILE``, ``--n-points N`` (``simulate``)
    Also write the run on ``N`` (default 2001, at least 2) equally spaced times in ``[0, T]`` as
    CSV: ``t, q1, q2, q3, dq1, dq2, dq3, e1, e2, e3, de1, de2, de3, U1, U2, U3`` and, with
    ``--input-limit``, ``U1_applied, U2_applied, U3_applied`` (the columns of
    :meth:`omnitrack.simulation.SimulationResult.to_frame`). Numbers are written in full
    precision (they read back as the same floats).
``--memory-share F``
    The largest share ``0 < F <= 1`` of the machine's physical memory an output grid may take
    (``simulate(..., memory_share=F)``, default 0.5): a grid estimated above it (``--n-points``
    too large) is refused before the run, with the estimate, and exit status 2.

Output files
------------
``--csv FILE``, ``--out FILE`` and the files of ``reproduce`` are written atomically
(``omnitrack._files``): into a hidden temporary file ``.FILE.XXXXXXXX.tmp`` in the same
directory, created before the simulation runs (which proves the directory takes a new file),
flushed to the disk and renamed onto ``FILE`` only once complete. Whatever stops the command
before that (a full disk, a file size limit, an error, Ctrl-C, SIGTERM) removes the temporary file
and leaves an existing ``FILE`` byte for byte as it was; a process killed with SIGKILL may leave
the hidden temporary file, never a partial ``FILE``. Only regular files are replaced: an output
that exists as a directory, a device (``/dev/null``, ``/dev/full``), a FIFO or a socket is refused
before any work. A symbolic link to a file is followed (the file is replaced, the link stays); a
replaced file keeps its mode, a new one gets ``0o666 & ~umask`` as from ``open``.

Errors
------
A bad argument prints one line ``omnitrack: error: <what was wrong and what was expected>``
naming the option on stderr and exits with status 2; this includes a CSV input file that is
missing, lacks a column or holds a value that is not a finite number (the message names the row,
its line and the column), and an output that would overwrite one of the command's input files.
Every input is checked before any simulation runs. A failed simulation
(:class:`omnitrack.simulation.SimulationError`), and an output file (``--csv``, ``--out``) that
cannot be written, print one such line and exit with status 1; the output is checked, and its
temporary file created, before the simulation runs, and a write that fails says what was not
written and that the previous file is unchanged (``cannot write --out 'o.csv': File too large;
the previous file is unchanged``).

Ctrl-C (SIGINT) and SIGTERM stop a command the same way: one line on stderr, no traceback, no
temporary file left, and the exit status 130 (SIGINT) or 143 (SIGTERM), ``128 +`` the signal's
number. The line says what was written and what was not, e.g. ``omnitrack: error: interrupted by
SIGTERM after 8 of 20 runs; --out 'o.csv' not written (the previous file is unchanged)``; for
``reproduce``, how many of its files were written (the first ones, in the order figures,
animations, tables) and that the rest were not.

Exit statuses: 0 success; 1 a failed simulation or an output that cannot be written; 2 a bad
command line; 130 Ctrl-C (SIGINT); 143 SIGTERM.

Examples
--------
The Table 1 run of the bounded controller (4.5) from (4.6)::

    $ python -m omnitrack simulate --controller bounded --gamma 32,32,1.5 \\
          --q-initial 101,-98,-2.21 --dq-initial 25,-15,20 --t-final 120 --json

The same with the mass center at C (``d = 0``), wheel inputs limited to 450 N and the time series
written to ``run.csv``::

    $ python -m omnitrack simulate --controller bounded --gamma 32,32,1.5 \\
          --q-initial 101,-98,-2.21 --dq-initial 25,-15,20 --t-final 120 \\
          --param d=0 --input-limit 450 --csv run.csv

A circle of radius 10 m about the origin, traversed at 0.5 rad/s while the robot turns at 1 rad/s,
from the initial states in ``starts.csv``::

    $ python -m omnitrack batch --controller pdplus --gamma 1,1,0.4 --t-final 60 \\
          --reference ellipse=0,0,10,10,0,1,0.5 --initial-states starts.csv --out results.csv

Numbers that begin with a minus sign may follow their option directly
(``--dq-initial -25,15,20``) or be attached with ``=`` (``--dq-initial=-25,15,20``).

>>> import contextlib, sys
>>> with contextlib.redirect_stderr(sys.stdout):
...     status = main(["simulate", "--controller", "bounded", "--gamma", "1,2", "--q-initial", "0,0,0",
...                        "--dq-initial", "0,0,0", "--t-final", "10"])
omnitrack: error: --gamma must be three comma-separated numbers, got '1,2'
>>> status
2
>>> with contextlib.redirect_stderr(sys.stdout):
...     status = main(["simulate", "--controller", "bounded", "--gamma", "32,32,1.5", "--q-initial", "0,0,0",
...                        "--dq-initial", "0,0,0", "--t-final", "10", "--param", "mass=3"])
omnitrack: error: --param got the unknown name 'mass'; expected NAME=VALUE with NAME one of m0, m1, r, a, d, alpha, rho0, rho1, rho3, cv, cu, h
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import json
import math
import os
import re
import signal
import sys
from typing import Sequence

import numpy as np

from . import _files
from . import controllers as _controllers
from ._validation import finite_float, integer, nonnegative_float, positive_float, vector3
from .parameters import RobotParameters

__all__ = ["main", "build_parser", "UsageError"]

PROG = "omnitrack"

# Taken from the controllers module, so the choices and the default never drift from it.
_CONTROLLER_NAMES = tuple(_controllers.CONTROLLERS)
_THIRD_READINGS = tuple(_controllers.THIRD_READINGS)
_THIRD_DEFAULT = _controllers.CylindricalController.third

# The names --param takes: the fields of RobotParameters, and h (the damping), as `replace` takes them.
_PARAM_NAMES = tuple(f.name for f in dataclasses.fields(RobotParameters)) + ("h",)

# Package argument names (as they appear in backticks in its error messages) -> CLI options.
_OPTION_OF = {"gamma": "--gamma", "mu": "--mu", "kp": "--gamma", "kd": "--mu", "q_initial": "--q-initial", "dq_initial": "--dq-initial",
              "t_final": "--t-final", "h": "--h", "rtol": "--rtol", "atol": "--atol",
              "third": "--third", "max_steps": "--max-steps", "input_limit": "--input-limit",
              "n_points": "--n-points", "memory_share": "--memory-share", "out_dir": "--out"}

# Options that take a value; a value that starts with a minus sign is attached to them
# before argparse sees it (argparse would take "-25,15,20" or "-1e-3" for an option).
_VALUE_OPTIONS = ("--controller", "--gamma", "--mu", "--q-initial", "--dq-initial", "--t-final", "--h",
                  "--param", "--reference", "--input-limit", "--third", "--rtol", "--atol", "--max-steps",
                  "--csv", "--n-points", "--initial-states", "--on-failure", "--out", "--memory-share")

# Columns of the CSV files: the initial states of a batch, a sampled reference, and the outputs.
_STATE_COLUMNS = ("q1", "q2", "q3", "dq1", "dq2", "dq3")
_REFERENCE_COLUMNS = ("t", "q1", "q2", "q3")
_SERIES_COLUMNS = ("t",) + tuple(f"{name}{j}" for name in ("q", "dq", "e", "de", "U") for j in (1, 2, 3))
_APPLIED_COLUMNS = ("U1_applied", "U2_applied", "U3_applied")
_INDEX_COLUMNS = ("isi", "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing")
_BATCH_COLUMNS = (tuple(f"{c}_initial" for c in _STATE_COLUMNS) + _INDEX_COLUMNS
                  + ("t_settle", "status", "message"))

# The batch is integrated in about this many chunks, so a progress bar can follow it.
_BATCH_CHUNKS = 20


# The exit statuses, as --help of every command states them.
_EXIT_STATUS = ("Exit status: 0 success; 1 a simulation failed or an output could not be written (an "
                "existing file is then unchanged: outputs are written to a hidden temporary file "
                ".NAME.XXXXXXXX.tmp beside NAME and renamed onto it only when complete); 2 a bad "
                "command line; 130 interrupted by Ctrl-C (SIGINT); 143 terminated by SIGTERM. An "
                "interruption prints one line saying what was written and what was not.")


class UsageError(Exception):
    """A bad command line; its message is the one-line explanation that :func:`main` prints."""


class _OutputError(Exception):
    """An output file that cannot be written; :func:`main` prints its message and exits with 1."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are raised (as :class:`UsageError`) instead of printed.

    argparse prints a usage block and the message on two or more lines and exits; the command
    line of omnitrack prints a single line instead, from :func:`main`.
    """

    def error(self, message: str):  # noqa: D401 - argparse's signature
        raise UsageError(message)


# --------------------------------------------------------------------------- parsing helpers
def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _cli_message(exc: BaseException) -> str:
    """A package exception's message, with its argument names spelled as CLI options."""
    message = _one_line(str(exc)) or type(exc).__name__

    def option(match):
        name = match.group(1)
        return _OPTION_OF.get(name, match.group(0))

    return re.sub(r"`([A-Za-z_][A-Za-z0-9_]*)`", option, message)


def _checked(check, value, name: str, **kwargs):
    """``check(value, name)`` of :mod:`omnitrack._validation`, its error as a :class:`UsageError`
    that names the option."""
    try:
        return check(value, name, **kwargs)
    except (TypeError, ValueError) as exc:
        raise UsageError(_cli_message(exc)) from None


def _number(text: str, name: str, check=finite_float) -> float:
    """Parse the number given to the option of argument ``name`` and check it with ``check``."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise UsageError(f"{_OPTION_OF[name]} must be a number, got {text!r}") from None
    return _checked(check, value, name)


def _triple(text: str, name: str, **kwargs) -> tuple[float, float, float]:
    """Parse ``"a,b,c"`` given to the option of argument ``name`` into three checked floats."""
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3:
        raise UsageError(f"{_OPTION_OF[name]} must be three comma-separated numbers, got {text!r}")
    return _checked(vector3, values, name, **kwargs)


def _count(text: str, name: str, minimum: int = 1) -> int:
    """Parse the integer ``>= minimum`` given to the option of argument ``name``."""
    expected = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise UsageError(f"{_OPTION_OF[name]} must be {expected}, got {text!r}") from None
    return _checked(integer, value, name, minimum=minimum)


def _attach_negative_values(argv: Sequence[str]) -> list[str]:
    """Join ``--opt -value`` into ``--opt=-value`` for the value-taking options.

    Only a following token that starts with a single ``-`` is attached (``--dq-initial -25,15,20``,
    ``--h -1``); one that starts with ``--`` is left alone, so ``--gamma --mu ...`` still
    reports the missing value of ``--gamma``.
    """
    out: list[str] = []
    i = 0
    while i < len(argv):
        token = argv[i]
        if (token in _VALUE_OPTIONS and i + 1 < len(argv) and argv[i + 1].startswith("-")
                and not argv[i + 1].startswith("--") and argv[i + 1] not in ("-h",)):
            out.append(f"{token}={argv[i + 1]}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


# --------------------------------------------------------------------------- CSV files
def _read_table(path: str, columns: tuple, label: str, bound: float | None = None):
    """Read a CSV file with a header naming exactly ``columns`` (in any order) into an array.

    Returns the array (one row per data row, the columns in the order of ``columns``) and the
    file's line number of each row. Every problem is a :class:`UsageError` that starts with
    ``label`` (the option and the file) and names the row and column at fault. Empty lines are
    skipped; ``bound`` (if given) is the largest magnitude a value may have.
    """
    expected = ",".join(columns)
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            reader = csv.reader(handle, strict=True)
            header = next(reader, None)
            if header is None:
                raise UsageError(f"{label} is empty; expected a header row {expected} and one row per "
                                 + ("run" if columns == _STATE_COLUMNS else "sample"))
            names = [name.strip() for name in header]
            for name in names:
                if names.count(name) > 1:
                    raise UsageError(f"{label} has the column {name!r} twice; expected the columns {expected}")
            unknown = [name for name in names if name not in columns]
            if unknown:
                raise UsageError(f"{label} has the unknown column {unknown[0]!r}; expected the columns {expected}")
            missing = [name for name in columns if name not in names]
            if missing:
                raise UsageError(f"{label} lacks the column {missing[0]!r}; expected the columns {expected}")
            order = [names.index(name) for name in columns]
            rows, lines = [], []
            for fields in reader:
                if not fields:
                    continue
                where = f"{label} row {len(rows) + 1} (line {reader.line_num})"
                if len(fields) != len(names):
                    raise UsageError(f"{where} has {len(fields)} fields; expected {len(names)}, one per column of "
                                     f"the header {','.join(names)}")
                values = []
                for name, index in zip(columns, order):
                    text = fields[index].strip()
                    try:
                        value = float(text)
                    except ValueError:
                        raise UsageError(f"{where}, column {name}: expected a number, got {text!r}") from None
                    if not math.isfinite(value):
                        raise UsageError(f"{where}, column {name}: expected a finite number, got {text!r}")
                    if bound is not None and abs(value) > bound:
                        raise UsageError(f"{where}, column {name}: must lie within +-{bound:g} (the simulator's "
                                         f"blow-up bound), got {text!r}")
                    values.append(value)
                rows.append(values)
                lines.append(reader.line_num)
    except OSError as exc:
        raise UsageError(f"{label} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise UsageError(f"{label} is not a text (UTF-8) CSV file") from None
    except csv.Error as exc:
        raise UsageError(f"{label} is not a valid CSV file: {exc}") from None
    if not rows:
        raise UsageError(f"{label} has a header but no rows")
    return np.array(rows, dtype=float), lines


def _unchanged(target) -> str:
    """What became of the file a failed or interrupted write of ``target`` would have replaced."""
    return "the previous file is unchanged" if target.existed else "no file was created"


def _check_output(path: str, option: str, inputs: Sequence[str] = ()) -> _files.AtomicFile:
    """Refuse, before any work, an output file that cannot be created or overwritten.

    Raises :class:`UsageError` for an output that is one of the ``inputs`` files, and
    :class:`_OutputError` (status 1) for a path that is a directory or another file that is not
    a regular one (a device such as ``/dev/full``, a FIFO), in a directory that does not exist or
    takes no new file, or an existing file that is not writable. The proof that the directory takes
    the file is the file itself: the returned ``omnitrack._files.AtomicFile`` has created its
    hidden temporary file ``.NAME.XXXXXXXX.tmp`` beside the target, into which the output is later
    written (:func:`_write_csv`); the caller discards it if the command ends otherwise.
    """
    for source in inputs:
        if os.path.exists(path) and os.path.exists(source) and os.path.samefile(path, source):
            raise UsageError(f"{option} {path!r} is an input file of this command; write the output elsewhere")
    if path == "" or path.endswith(("/", os.sep)) or os.path.isdir(path):
        raise _OutputError(f"cannot write {option} {path!r}: it is a directory, expected a file name")
    directory = os.path.dirname(path) or "."
    if not os.path.isdir(directory):
        raise _OutputError(f"cannot write {option} {path!r}: the directory {directory!r} does not exist")
    try:
        _files.check_target(path, option)
    except OSError as exc:  # not a regular file, not writable, or a path that cannot be looked up
        raise _OutputError(_one_line(exc) if exc.strerror is None
                           else f"cannot write {option} {path!r}: {exc.strerror}") from None
    target = _files.AtomicFile(path, "w", newline="", encoding="utf-8", label=option)
    try:
        target.prepare()
    except OSError as exc:
        if exc.strerror is None:
            raise _OutputError(_one_line(exc)) from None
        where = os.path.dirname(os.path.realpath(path)) if os.path.islink(path) else directory
        previous = "the previous file is unchanged" if os.path.exists(path) else "no file was created"
        raise _OutputError(f"cannot write {option} {path!r}: no file can be created in the directory {where!r} "
                           f"({exc.strerror}); {previous}") from None
    return target


def _cell(value) -> str:
    """A number as a CSV cell: the shortest text that reads back as the same float."""
    return repr(float(value))


def _write_csv(target: _files.AtomicFile, header: Sequence[str], rows) -> None:
    """Write the CSV file into the prepared ``target`` and put it in place (all or nothing)."""
    try:
        with target as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(rows)
    except _files.TargetError as exc:
        raise _OutputError(f"{_one_line(exc)}; {target.label} not written") from None
    except OSError as exc:
        raise _OutputError(f"cannot write {target.name}: {exc.strerror or _one_line(exc)}; "
                           f"{_unchanged(target)}") from None


# --------------------------------------------------------------------------- interruptions
_SIGNAL_NAMES = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}


class _Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM during a command; ``detail`` says what was written and what was not.

    A :class:`KeyboardInterrupt`, so that whatever handles Ctrl-C (the atomic writes among them)
    handles SIGTERM the same way; :func:`main` prints one line and returns ``128 + signum``.
    """

    def __init__(self, signum: int = signal.SIGINT, detail: str | None = None):
        super().__init__(signum, detail)
        self.signum, self.detail = signum, detail


def _interrupted(exc: KeyboardInterrupt, detail: str) -> _Interrupted:
    """``exc`` (Ctrl-C, or SIGTERM) again, with what the command had written when it came."""
    return _Interrupted(getattr(exc, "signum", signal.SIGINT), detail)


def _on_terminate(signum, frame):
    raise _Interrupted(signum)


@contextlib.contextmanager
def _interruptible():
    """SIGTERM raises :class:`_Interrupted` for the duration, as Ctrl-C raises KeyboardInterrupt.

    The handlers of SIGINT and SIGTERM are restored afterwards (the command line also runs
    inside other programs and the tests). Outside the main thread signals cannot be handled;
    nothing changes there.
    """
    saved = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        saved[signum] = signal.getsignal(signum)
    try:
        signal.signal(signal.SIGTERM, _on_terminate)
    except (ValueError, OSError):      # not the main thread
        yield
        return
    try:
        yield
    finally:
        for signum, handler in saved.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)


def _ignore_interruptions() -> None:
    """No second Ctrl-C or SIGTERM while the first one is reported (undone by :func:`_interruptible`)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError, OSError):
            signal.signal(signum, signal.SIG_IGN)


# --------------------------------------------------------------------------- the parser
def _add_controller_options(parser) -> None:
    parser.add_argument("--controller", required=True, metavar="{" + ",".join(_CONTROLLER_NAMES) + "}",
                        help="the controller: unbounded (3.1)-(3.2), bounded (3.16)-(3.17), "
                             "pdplus (4.7), cylindrical (4.9)-(4.10), computed_torque (feedback "
                             "linearization, --gamma = Kp, --mu = Kd)")
    parser.add_argument("--gamma", required=True, metavar="G1,G2,G3",
                        help="position gains, each > 0")
    parser.add_argument("--mu", metavar="M1,M2,M3",
                        help="velocity gains, each >= 0 (required by, and only by, unbounded and "
                             "computed_torque)")
    parser.add_argument("--third", metavar="{" + ",".join(_THIRD_READINGS) + "}",
                        help=f"reading of the angle term of (4.10), cylindrical only (default: {_THIRD_DEFAULT})")


def _add_run_options(parser) -> None:
    parser.add_argument("--t-final", required=True, metavar="T", dest="t_final",
                        help="horizon T > 0, s")
    parser.add_argument("--h", metavar="H", help="damping h >= 0, N s/m (default: 9, as in (4.1)); "
                                                 "the same as --param h=H")
    parser.add_argument("--param", action="append", metavar="NAME=VALUE",
                        help="change one parameter of (4.1), repeatable; NAME is one of "
                             + ", ".join(_PARAM_NAMES) + " (h follows cv unless given; cv and h "
                             "exclude each other)")
    parser.add_argument("--reference", metavar="SPEC",
                        help="the reference: paper (default, the ellipse (4.2)), "
                             "ellipse=CX,CY,AX,AY,PSI0,RATE[,FREQ] (center, semi-axes, initial angle, "
                             "angular rate, frequency > 0, default 1), or csv=FILE (columns t,q1,q2,q3, "
                             "t uniformly spaced from 0 to at least T)")
    parser.add_argument("--input-limit", metavar="L", dest="input_limit",
                        help="saturate every wheel input, |U_j| <= L N, L > 0 (default: no limit)")
    parser.add_argument("--rtol", metavar="R", help="relative tolerance (default: 1e-10)")
    parser.add_argument("--atol", metavar="A", help="absolute tolerance (default: 1e-10)")
    parser.add_argument("--max-steps", metavar="N", dest="max_steps",
                        help="step limit of the integrator, per run (default: 10000000)")
    parser.add_argument("--memory-share", metavar="F", dest="memory_share",
                        help="largest share 0 < F <= 1 of the physical memory an output grid may take; "
                             "a larger estimate is refused before the run (default: 0.5)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m omnitrack``, with its subcommands.

    Returns
    -------
    argparse.ArgumentParser
        A parser whose ``error`` raises :class:`UsageError` (rather than printing a usage block
        and exiting); :func:`main` turns that into one line on stderr and status 2. The values
        of the ``simulate`` and ``batch`` options are kept as strings and checked by
        :func:`main`, which names the offending option in its message.
    """
    from . import __version__

    parser = _Parser(prog=f"python -m {PROG}", allow_abbrev=False,
                     description="Trajectory tracking of an omnidirectional robot with a displaced "
                                 "center of mass (Andreev & Peregudova 2020).",
                     epilog=_EXIT_STATUS)
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                parser_class=_Parser)

    sim = sub.add_parser(
        "simulate", allow_abbrev=False, help="run one closed-loop simulation",
        description="Simulate the robot (2.6) with the parameters (4.1) tracking the ellipse (4.2) "
                    "(or the --reference) under one controller, and print the final errors and the "
                    "indices of Sect. 4.",
        epilog="Vectors are three comma-separated numbers, e.g. --q-initial 101,-98,-2.21. " + _EXIT_STATUS)
    _add_controller_options(sim)
    sim.add_argument("--q-initial", required=True, metavar="X,Y,PSI",
                     help="initial configuration q(0): m, m, rad")
    sim.add_argument("--dq-initial", required=True, metavar="VX,VY,W",
                     help="initial rate q'(0): m/s, m/s, rad/s")
    _add_run_options(sim)
    sim.add_argument("--csv", metavar="FILE",
                     help="also write the time series t, q, dq, e, de, U (and U_applied under "
                          "--input-limit) to FILE")
    sim.add_argument("--n-points", metavar="N", dest="n_points",
                     help="number of equally spaced times of --csv, >= 2 (default: 2001)")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(handler=_run_simulate)

    bat = sub.add_parser(
        "batch", allow_abbrev=False, help="run one simulation per row of a CSV file of initial states",
        description="Simulate the robot from every initial state of a CSV file under one controller "
                    "and write the indices of Sect. 4 of each run to a CSV file.",
        epilog="The controller, gain, parameter, reference and solver options are those of simulate. "
               + _EXIT_STATUS)
    _add_controller_options(bat)
    bat.add_argument("--initial-states", required=True, metavar="FILE.csv", dest="initial_states",
                     help="CSV file with the header q1,q2,q3,dq1,dq2,dq3 and one run per row")
    _add_run_options(bat)
    bat.add_argument("--out", required=True, metavar="FILE.csv",
                     help="CSV file for the results, one row per run: the initial state, "
                          + ", ".join(_INDEX_COLUMNS) + ", t_settle (empty if not settled), status, message")
    bat.add_argument("--on-failure", metavar="{record,raise}", dest="on_failure", default="record",
                     help="record a failed run as a row with its status and message and exit 0 "
                          "(default), or stop at the first failed run and exit 1")
    shown = bat.add_mutually_exclusive_group()
    shown.add_argument("--progress", dest="progress", action="store_true", default=None,
                       help="show a progress bar on stderr (default: when stderr is a terminal)")
    shown.add_argument("--no-progress", dest="progress", action="store_false",
                       help="show no progress bar")
    bat.set_defaults(handler=_run_batch)

    rep = sub.add_parser("reproduce", allow_abbrev=False,
                         help="regenerate the paper's figures and tables",
                         description="Regenerate the figures and tables of section 4 into DIR.",
                         epilog=_EXIT_STATUS)
    rep.add_argument("--out", required=True, metavar="DIR", help="output directory")
    rep.add_argument("--quiet", action="store_true", help="print no progress")
    rep.set_defaults(handler=_run_reproduce)
    return parser


# --------------------------------------------------------------------------- the run's inputs
def _params_inputs(args):
    """The robot parameters of ``--param`` and ``--h``: ``(RobotParameters, {name: value})``."""
    changes = {}
    syntax = f"expected NAME=VALUE with NAME one of {', '.join(_PARAM_NAMES)}"
    for text in args.param or ():
        name, sep, value_text = text.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"--param must be NAME=VALUE, got {text!r}; {syntax}")
        if name not in _PARAM_NAMES:
            raise UsageError(f"--param got the unknown name {name!r}; {syntax}")
        if name in changes:
            raise UsageError(f"--param {name} is given twice; give each NAME once")
        try:
            changes[name] = float(value_text)
        except ValueError:
            raise UsageError(f"--param {name} must be a number, got {value_text!r}") from None
    if args.h is not None:
        h = _number(args.h, "h", nonnegative_float)
        if "h" in changes:
            raise UsageError("--h and --param h both set the damping; give one of them")
        changes["h"] = h
    if "h" in changes and "cv" in changes:
        by = "--h" if args.h is not None else "--param h"
        raise UsageError(f"--param cv and {by} both set the damping h = 3 cv / (2 r^2); give one of them")
    try:
        params = RobotParameters.paper().replace(**changes)
    except (TypeError, ValueError) as exc:
        message = _one_line(str(exc))
        for name in changes:
            message = message.replace(f"`{name}`", "--h" if name == "h" and args.h is not None else f"--param {name}")
        raise UsageError(message) from None
    return params, changes


def _ellipse_reference(text: str, spec: str):
    from .reference import HarmonicReference

    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (6, 7):
        raise UsageError(f"--reference ellipse= takes six or seven comma-separated numbers "
                         f"CX,CY,AX,AY,PSI0,RATE[,FREQ], got {spec!r}")
    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"--reference ellipse= numbers must be finite, got {spec!r}")
    if len(values) == 7 and not values[6] > 0:
        raise UsageError(f"--reference ellipse= FREQ must be positive (rad/s), got {values[6]!r}")
    cx, cy, ax, ay, psi0, rate, *freq = values
    return HarmonicReference.ellipse(center=(cx, cy), semi_axes=(ax, ay), angle0=psi0, angular_rate=rate,
                                     frequency=freq[0] if freq else 1.0)


def _sampled_reference(path: str, t_final: float):
    """The reference of ``--reference csv=FILE`` (checked to cover ``[0, t_final]``) and its record."""
    from . import reference as _reference

    label = f"--reference csv={path}"
    if path == "":
        raise UsageError("--reference csv= needs a file name: csv=FILE with the columns t,q1,q2,q3")
    table, _ = _read_table(path, _REFERENCE_COLUMNS, label)
    t, q = table[:, 0], table[:, 1:]
    if t.size < 6:
        raise UsageError(f"{label} has {t.size} rows; a sampled reference needs at least 6")
    if t[0] != 0.0:
        raise UsageError(f"{label}: column t must start at 0 (the start of the run), got {t[0]!r}")
    try:
        reference = _reference.SampledReference.from_samples(t, q)
    except (TypeError, ValueError) as exc:
        message = _one_line(str(exc)).replace("`t`", "column t").replace("`q`", "columns q1,q2,q3")
        raise UsageError(f"{label}: {message}") from None
    end = reference.span[1]
    if t_final > end:
        raise UsageError(f"--t-final {t_final!r} goes beyond the end of {label}, whose samples end at "
                         f"t = {end!r} s; give samples up to at least T")
    return reference, {"spec": f"csv={path}", "file": path, "samples": int(t.size),
                       "step": reference.step, "span": list(reference.span)}


def _reference_inputs(args, t_final: float):
    """The reference of ``--reference`` and its record for the JSON output."""
    from .reference import HarmonicReference

    spec = "paper" if args.reference is None else args.reference.strip()
    kind, sep, value = spec.partition("=")
    kind = kind.strip()
    if spec == "paper":
        reference = HarmonicReference.paper()
    elif kind == "ellipse" and sep:
        reference = _ellipse_reference(value, spec)
    elif kind == "csv" and sep:
        return _sampled_reference(value.strip(), t_final)
    else:
        raise UsageError(f"--reference must be paper, ellipse=CX,CY,AX,AY,PSI0,RATE[,FREQ] or csv=FILE, "
                         f"got {args.reference!r}")
    return reference, dict({"spec": spec}, **dataclasses.asdict(reference))


def _run_inputs(args) -> dict:
    """Check the options ``simulate`` and ``batch`` share and turn them into the run's objects."""
    from .controllers import make_controller

    name = args.controller.strip()
    if name not in _CONTROLLER_NAMES:
        raise UsageError(f"--controller must be one of {', '.join(_CONTROLLER_NAMES)}, "
                         f"got {args.controller!r}")
    gamma = _triple(args.gamma, "gamma", positive=True)
    if name in ("unbounded", "computed_torque"):
        if args.mu is None:
            raise UsageError(f"--mu is required by --controller {name} "
                             "(three comma-separated velocity gains >= 0)")
        mu = _triple(args.mu, "mu", nonnegative=True)
    else:
        if args.mu is not None:
            raise UsageError(f"--mu must not be given: --controller {name} has no velocity gains")
        mu = None
    options = {}
    if args.third is not None:
        if name != "cylindrical":
            raise UsageError(f"--third applies only to --controller cylindrical, not {name}")
        if args.third not in _THIRD_READINGS:
            raise UsageError(f"--third must be one of {', '.join(_THIRD_READINGS)}, got {args.third!r}")
        options["third"] = args.third
    try:
        controller = make_controller(name, gamma, mu, **options)
    except (TypeError, ValueError) as exc:
        raise UsageError(_cli_message(exc)) from None
    t_final = _number(args.t_final, "t_final", positive_float)
    params, changes = _params_inputs(args)
    solver = {}
    for option in ("rtol", "atol"):
        text = getattr(args, option)
        if text is not None:
            solver[option] = _number(text, option, positive_float)
    if "rtol" in solver and solver["rtol"] < 100 * np.finfo(float).eps:
        raise UsageError(f"--rtol must be at least 100 * machine epsilon (2.2e-14), got {solver['rtol']!r}")
    if args.max_steps is not None:
        solver["max_steps"] = _count(args.max_steps, "max_steps")
    if args.memory_share is not None:
        solver["memory_share"] = _memory_share(args.memory_share)
    input_limit = None
    if args.input_limit is not None:
        if args.input_limit.strip().lstrip("+").lower() in ("inf", "infinity"):
            raise UsageError(f"--input-limit must be a finite number > 0 (leave it out for no limit), "
                             f"got {args.input_limit!r}")
        input_limit = _number(args.input_limit, "input_limit", positive_float)
    reference, reference_record = _reference_inputs(args, t_final)
    return dict(name=name, gamma=gamma, mu=mu, controller=controller, t_final=t_final, params=params,
                param_changes=changes, reference=reference, reference_record=reference_record,
                input_limit=input_limit, solver=solver)


def _memory_share(text: str) -> float:
    """The share ``0 < F <= 1`` of the physical memory given to ``--memory-share``."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise UsageError(f"--memory-share must be a number, got {text!r}") from None
    if not 0.0 < value <= 1.0:   # also refuses nan
        raise UsageError(f"--memory-share must be a share of the physical memory, 0 < F <= 1, got {text!r}")
    return value


def _input_files(inputs: dict) -> list:
    """The files the run's options read (a sampled reference's), which no output may overwrite."""
    record = inputs["reference_record"]
    return [record["file"]] if "file" in record else []


def _simulate_keywords(inputs: dict) -> dict:
    """Keyword arguments of :func:`omnitrack.simulate` for the checked ``inputs``."""
    return dict(params=inputs["params"], reference=inputs["reference"], input_limit=inputs["input_limit"],
                **inputs["solver"])


def _state_option(args, option: str):
    from .simulation import DEFAULT_BLOWUP

    values = _triple(getattr(args, option), option)
    if max(abs(v) for v in values) > DEFAULT_BLOWUP:
        raise UsageError(f"{_OPTION_OF[option]} must lie within +-{DEFAULT_BLOWUP:g} in every component "
                         f"(the simulator's blow-up bound), got {getattr(args, option)!r}")
    return values


# --------------------------------------------------------------------------- simulate
def _simulate_inputs(args) -> dict:
    """Check the ``simulate`` options and turn them into the arguments of the run."""
    q_initial, dq_initial = _state_option(args, "q_initial"), _state_option(args, "dq_initial")
    inputs = _run_inputs(args)
    # Without --csv no time series is needed: the summary comes from the integrated indices.
    inputs.update(q_initial=q_initial, dq_initial=dq_initial, n_points=None)
    if args.n_points is not None:
        if args.csv is None:
            raise UsageError("--n-points sets the times of --csv; give --csv FILE too")
        inputs["n_points"] = _count(args.n_points, "n_points", minimum=2)
    elif args.csv is not None:
        inputs["n_points"] = 2001
    return inputs


def _json_safe(value):
    """``value`` with numpy scalars/arrays as Python numbers/lists and non-finite floats as None."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return _json_safe(value.tolist())
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return str(value)


def _vector_text(values) -> str:
    return "(" + ", ".join(f"{v:.6g}" for v in values) + ")"


def _reference_text(record: dict) -> str:
    spec = record["spec"]
    if spec == "paper":
        return "the ellipse (4.2)"
    if spec.startswith("csv="):
        return (f"sampled from {record['file']} ({record['samples']} samples every {record['step']:g} s, "
                f"quintic spline)")
    return f"ellipse {spec.partition('=')[2]} (CX,CY,AX,AY,PSI0,RATE[,FREQ])"


def _readable_summary(summary: dict, inputs: dict) -> str:
    ctrl = summary["controller"]
    gains = ", ".join(f"{key} = {_vector_text(ctrl[key])}" for key in ("gamma", "mu", "kp", "kd") if key in ctrl)
    if "third" in ctrl:
        gains += f", third = {ctrl['third']}"
    solver = summary["solver"]
    t_settle = summary["t_settle"]
    settle = (f"{t_settle:.6g} s (||e|| < {summary['settle_tol']:g} from then on)" if t_settle is not None
              else f"not settled (||e|| >= {summary['settle_tol']:g} at T)")
    rows = [
        ("controller", f"{ctrl['controller']} {ctrl['equation']}, {gains}"),
        ("horizon", f"T = {summary['t_final']:g} s, h = {summary['h']:.6g} N s/m, "
                    f"q(0) = {_vector_text(inputs['q_initial'])}, q'(0) = {_vector_text(inputs['dq_initial'])}"),
        ("reference", _reference_text(inputs["reference_record"])),
    ]
    changes = {k: v for k, v in inputs["param_changes"].items() if k != "h"}
    if changes:
        rows.append(("parameters", "(4.1) with " + ", ".join(f"{k} = {v:g}" for k, v in changes.items())))
    if inputs["input_limit"] is not None:
        rows.append(("input limit", f"|U_j| <= {inputs['input_limit']:g} N"))
    rows += [
        ("e(T)", _vector_text(summary["e_final"])),
        ("e'(T)", _vector_text(summary["de_final"])),
        ("ISI", f"{summary['isi']:.7e}"),
        ("RMSE(e)", f"{summary['rmse_e']:.7g}"),
        ("RMSE(e')", f"{summary['rmse_de']:.7g}"),
        ("settling time", settle),
        ("solver", f"{solver['backend']}, {solver['nsteps']} steps ({solver['nrejected']} rejected), "
                   f"{solver['nfev']} evaluations, rtol = {solver['rtol']:g}, atol = {solver['atol']:g}"),
    ]
    if inputs["n_points"] is not None:
        rows.append(("time series", f"{inputs['n_points']} times written to {inputs['csv']}"))
    width = max(len(label) for label, _ in rows)
    return "\n".join(f"{label:<{width}}  {text}" for label, text in rows)


def _series_rows(result):
    """The rows of the ``--csv`` time series of ``result``, and its header."""
    blocks = [result.t[:, None], result.q, result.dq, result.e, result.de, result.U]
    header = list(_SERIES_COLUMNS)
    if np.isfinite(result.input_limit):
        blocks.append(result.U_applied)
        header += _APPLIED_COLUMNS
    table = np.concatenate(blocks, axis=1)
    return header, ([_cell(v) for v in row] for row in table)


def _run_simulate(args) -> int:
    from .simulation import SimulationError, simulate

    inputs = _simulate_inputs(args)
    inputs["csv"] = args.csv
    target = _check_output(args.csv, "--csv", _input_files(inputs)) if args.csv is not None else None
    try:
        return _simulate_into(args, inputs, target, simulate, SimulationError)
    except KeyboardInterrupt as exc:
        if target is None:
            raise
        if target.committed:
            raise _interrupted(exc, f"after the run; {target.name} was written") from None
        raise _interrupted(exc, f"during the run; {target.name} not written ({_unchanged(target)})") from None
    finally:
        if target is not None:
            target.discard()


def _simulate_into(args, inputs, target, simulate, SimulationError) -> int:
    """The run of ``simulate``, its ``--csv`` written into the prepared ``target`` (or None)."""
    try:
        result = simulate(inputs["controller"], inputs["q_initial"], inputs["dq_initial"], inputs["t_final"],
                          n_points=inputs["n_points"] if inputs["n_points"] is not None else 0,
                          **_simulate_keywords(inputs))
    except SimulationError as exc:
        unwritten = f" ({target.label} not written; {_unchanged(target)})" if target is not None else ""
        print(f"{PROG}: error: {_cli_message(exc)}{unwritten}", file=sys.stderr)
        return 1
    except (ValueError, TypeError) as exc:
        raise UsageError(_cli_message(exc)) from None
    if target is not None:
        header, rows = _series_rows(result)
        _write_csv(target, header, rows)
    summary = result.summary()
    if args.json:
        record = dict(summary, q_initial=list(inputs["q_initial"]), dq_initial=list(inputs["dq_initial"]),
                      param_changes=inputs["param_changes"], params=result.params.as_dict(),
                      reference=inputs["reference_record"])
        if args.csv is not None:
            record.update(csv=args.csv, n_points=inputs["n_points"])
        print(json.dumps(_json_safe(record), allow_nan=False))
    else:
        print(_readable_summary(summary, inputs))
    return 0


# --------------------------------------------------------------------------- batch
def _progress_bar(done: int, total: int, width: int = 30) -> str:
    """``[#####.....] done/total runs``."""
    filled = width * done // total
    return f"[{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs"


def _batch_rows(states, results, messages):
    """The rows of the ``--out`` file: the initial state, the indices (empty for a failed run),
    ``t_settle`` (empty when not settled), the status and the message."""
    for state, (isi, rmse_e, rmse_de, isi_ff, isi_stab, t_settle, status), message in zip(states, results, messages):
        row = [_cell(v) for v in state]
        failed = status != 0
        row += ["" if failed else _cell(v) for v in (isi, rmse_e, rmse_de, isi_ff, isi_stab)]
        row.append("" if failed or not math.isfinite(t_settle) else _cell(t_settle))
        row += [str(int(status)), message]
        yield row


def _run_batch(args) -> int:
    from .simulation import DEFAULT_BLOWUP

    inputs = _run_inputs(args)
    on_failure = args.on_failure.strip()
    if on_failure not in ("record", "raise"):
        raise UsageError(f"--on-failure must be record or raise, got {args.on_failure!r}")
    label = f"--initial-states {args.initial_states}"
    states, lines = _read_table(args.initial_states, _STATE_COLUMNS, label, bound=DEFAULT_BLOWUP)
    target = _check_output(args.out, "--out", [args.initial_states] + _input_files(inputs))
    n = states.shape[0]
    done = [0]   # runs finished, for the message of an interruption
    try:
        return _batch_into(args, inputs, states, lines, label, on_failure, target, done)
    except KeyboardInterrupt as exc:
        if target.committed:
            raise _interrupted(exc, f"after all {n} runs; {target.name} was written") from None
        when = f"while writing {target.label}, after all {n} runs" if done[0] == n else f"after {done[0]} of {n} runs"
        raise _interrupted(exc, f"{when}; {target.name} not written ({_unchanged(target)})") from None
    finally:
        target.discard()


def _batch_into(args, inputs, states, lines, label, on_failure, target, done) -> int:
    """The runs of ``batch``, written into the prepared ``target``; ``done[0]`` counts the runs."""
    from .simulation import simulate

    stream = sys.stderr
    progress = args.progress
    if progress is None:
        progress = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    n = states.shape[0]
    chunk = max(1, -(-n // _BATCH_CHUNKS))
    keywords = _simulate_keywords(inputs)
    results, messages = [], []
    if progress:
        print("\r" + _progress_bar(0, n), end="", file=stream, flush=True)
    try:
        for start in range(0, n, chunk):
            part = states[start:start + chunk]
            try:
                batch = simulate(inputs["controller"], part[:, :3], part[:, 3:], inputs["t_final"],
                                 on_failure="record", **keywords)
            except (ValueError, TypeError) as exc:
                raise UsageError(_cli_message(exc)) from None
            chunk_messages = [_cli_message(m) for m in batch.messages]
            if on_failure == "raise" and not batch.ok.all():
                k = int(np.flatnonzero(~batch.ok)[0])
                row = start + k
                if progress:
                    print(file=stream)
                    progress = False
                print(f"{PROG}: error: simulation failed: {label} row {row + 1} (line {lines[row]}; "
                      f"q_initial={part[k, :3].tolist()}, dq_initial={part[k, 3:].tolist()}): "
                      f"{chunk_messages[k]} (--on-failure raise: no --out written, {_unchanged(target)})",
                      file=sys.stderr)
                return 1
            results += zip(batch.isi, batch.rmse_e, batch.rmse_de, batch.isi_feedforward,
                           batch.isi_stabilizing, batch.t_settle, batch.status)
            messages += chunk_messages
            done[0] = start + part.shape[0]
            if progress:
                print("\r" + _progress_bar(done[0], n), end="\n" if done[0] == n else "", file=stream, flush=True)
    finally:
        if progress and len(messages) < n:  # interrupted: end the bar's line
            print(file=stream)
    _write_csv(target, _BATCH_COLUMNS, _batch_rows(states, results, messages))
    failed = sum(1 for m in messages if m != "ok")
    print(f"{PROG}: wrote {n} run(s) to {args.out} ({n - failed} ok, {failed} failed)")
    return 0


# --------------------------------------------------------------------------- reproduce
def _files_written(written: list, planned: list, out: str) -> str:
    """``"wrote 4 of 27 files to 'out' (fig02.png to fig03.svg); the other 23 were not written ..."``"""
    names = [os.path.basename(path) for path in written]
    total = max(len(planned), len(names))
    rest = total - len(names)
    if not names:
        return f"none of its {total} files was written to {out!r} (any previous versions are unchanged)"
    span = names[0] if len(names) == 1 else f"{names[0]} to {names[-1]}"
    if not rest:
        return f"wrote all {total} files to {out!r}"
    return (f"wrote {len(names)} of {total} files to {out!r} ({span}); the other {rest} "
            f"were not written (any previous versions are unchanged)")


def _run_reproduce(args) -> int:
    import importlib
    import importlib.util

    # The book layer's dependencies, checked before any work (export imports some of them lazily).
    missing = [name for name in ("pandas", "matplotlib") if importlib.util.find_spec(name) is None]
    if missing:
        print(f"{PROG}: error: reproduce needs the missing module {missing[0]!r} "
              f"(install omnitrack[book])", file=sys.stderr)
        return 1
    try:
        reproduce = importlib.import_module(f"{__package__}.book.export")
    except ModuleNotFoundError as exc:
        if exc.name in (f"{__package__}.book.export", f"{__package__}.book", None):
            print(f"{PROG}: error: reproduce is not available in this installation", file=sys.stderr)
        else:
            print(f"{PROG}: error: reproduce needs the missing module {exc.name!r} "
                  f"(install omnitrack[book])", file=sys.stderr)
        return 1
    from .simulation import SimulationError

    planned = list(reproduce.file_names())
    written: list = []   # filled by run() as each file is put in place
    try:
        reproduce.run(args.out, progress=not args.quiet, written=written)
    except KeyboardInterrupt as exc:
        raise _interrupted(exc, "; " + _files_written(written, planned, args.out)) from None
    except (OSError, SimulationError) as exc:
        # what became of the files, unless --out is no directory at all (refused before any work)
        status = f"; {_files_written(written, planned, args.out)}" if os.path.isdir(args.out) else ""
        print(f"{PROG}: error: {_cli_message(exc)}{status}", file=sys.stderr)
        return 1
    except (ValueError, TypeError) as exc:
        raise UsageError(_cli_message(exc)) from None
    if not args.quiet:
        print(f"{PROG}: wrote {len(written)} file(s) to {args.out}")
    return 0


# --------------------------------------------------------------------------- entry point
def main(argv: list[str] | None = None) -> int:
    """Run the command line of omnitrack.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name; ``sys.argv[1:]`` by default.

    Returns
    -------
    int
        The exit status: 0 on success (and for ``--help``/``--version``), 1 when a simulation
        or a reproduction fails or an output file cannot be written, 2 for a bad command line,
        130 after Ctrl-C (SIGINT) and 143 after SIGTERM (which, while :func:`main` runs, is
        handled as Ctrl-C is). Errors and interruptions are reported as one line
        ``omnitrack: error: ...`` on stderr.

    Examples
    --------
    >>> main(["simulate", "--controller", "bounded", "--gamma", "32,32,1.5", "--q-initial", "101,-98,-2.21",
    ...       "--dq-initial", "25,-15,20", "--t-final", "0"])
    2
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    with _interruptible():
        return _main(parser, argv)


def _main(parser, argv) -> int:
    try:
        args = parser.parse_args(_attach_negative_values(argv))
        return int(args.handler(args))
    except UsageError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except _OutputError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"{PROG}: error: not enough memory for this run (fewer --n-points or rows would need less)",
              file=sys.stderr)
        return 1
    except SystemExit as exc:  # --help, --version
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (_Interrupted): one line, no traceback
        _ignore_interruptions()
        signum = getattr(exc, "signum", signal.SIGINT)
        detail = getattr(exc, "detail", None)
        detail = "" if not detail else (detail if detail.startswith(";") else " " + detail)
        print(f"{PROG}: error: interrupted by {_SIGNAL_NAMES.get(signum, signum)}{detail}", file=sys.stderr)
        return 128 + int(signum)
    except BrokenPipeError:
        # the reader of stdout went away (``... | head``): nothing more to say, and no traceback
        # when Python flushes stdout at exit
        import os

        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):  # stdout without a file descriptor
            pass
        return 1

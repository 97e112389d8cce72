"""Command line of omnitrack: ``python -m omnitrack <command> [options]``.

Commands
--------
``simulate``
    One closed-loop run of the robot with the paper's parameters (4.1) (damping changed with
    ``--h``) tracking the ellipse (4.2), under one of the four controllers::

        python -m omnitrack simulate --controller {unbounded,bounded,pdplus,cylindrical}
            --gamma G1,G2,G3 [--mu M1,M2,M3] --q-initial X,Y,PSI --dq-initial VX,VY,W --t-final T
            [--h H] [--third {sin,sin_half,two_sin_half}] [--rtol R] [--atol A]
            [--max-steps N] [--json]

    ``--mu`` is required by ``unbounded`` and refused by the others; ``--third`` (the reading
    of the garbled angle term of (4.10)) applies to ``cylindrical`` only. Without ``--json`` a
    short readable summary is printed; with it, one JSON object: the dict of
    :meth:`omnitrack.simulation.SimulationResult.summary` (``q_final``, ``dq_final``, ``e_final``,
    ``de_final``, ``isi``, ``rmse_e``, ``rmse_de``, ...) plus the initial state as
    ``q_initial`` and ``dq_initial``. A settling time that was never reached is ``null``.

``reproduce``
    Regenerate the paper's figures and tables into a directory (``--out DIR``, ``--quiet``);
    provided by :mod:`omnitrack.book.export`, which needs the ``book`` extra.

Errors
------
A bad argument prints one line ``omnitrack: error: <what was wrong and what was expected>``
on stderr and exits with status 2; a failed simulation (:class:`omnitrack.simulation.SimulationError`)
prints one such line and exits with status 1.

Examples
--------
The Table 1 run of the bounded controller (4.5) from (4.6)::

    $ python -m omnitrack simulate --controller bounded --gamma 32,32,1.5 \\
          --q-initial 101,-98,-2.21 --dq-initial 25,-15,20 --t-final 120 --json

Numbers that begin with a minus sign may follow their option directly
(``--dq-initial -25,15,20``) or be attached with ``=`` (``--dq-initial=-25,15,20``).

>>> import contextlib, sys
>>> with contextlib.redirect_stderr(sys.stdout):
...     status = main(["simulate", "--controller", "bounded", "--gamma", "1,2", "--q-initial", "0,0,0",
...                        "--dq-initial", "0,0,0", "--t-final", "10"])
omnitrack: error: --gamma must be three comma-separated numbers, got '1,2'
>>> status
2
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
from typing import Sequence

from . import controllers as _controllers
from ._validation import finite_float, integer, nonnegative_float, positive_float, vector3

__all__ = ["main", "build_parser", "UsageError"]

PROG = "omnitrack"

# Taken from the controllers module, so the choices and the default never drift from it.
_CONTROLLER_NAMES = tuple(_controllers.CONTROLLERS)
_THIRD_READINGS = tuple(_controllers.THIRD_READINGS)
_THIRD_DEFAULT = _controllers.CylindricalController.third

# Package argument names (as they appear in backticks in its error messages) -> CLI options.
_OPTION_OF = {"gamma": "--gamma", "mu": "--mu", "kp": "--gamma", "kd": "--mu", "q_initial": "--q-initial", "dq_initial": "--dq-initial",
              "t_final": "--t-final", "h": "--h", "rtol": "--rtol", "atol": "--atol",
              "third": "--third", "max_steps": "--max-steps"}

# Options that take a value; a value that starts with a minus sign is attached to them
# before argparse sees it (argparse would take "-25,15,20" or "-1e-3" for an option).
_VALUE_OPTIONS = ("--controller", "--gamma", "--mu", "--q-initial", "--dq-initial", "--t-final", "--h",
                  "--third", "--rtol", "--atol", "--max-steps", "--out")


class UsageError(Exception):
    """A bad command line; its message is the one-line explanation that :func:`main` prints."""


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


def _count(text: str, name: str) -> int:
    """Parse the positive integer given to the option of argument ``name``."""
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise UsageError(f"{_OPTION_OF[name]} must be a positive integer, got {text!r}") from None
    return _checked(integer, value, name)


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


# --------------------------------------------------------------------------- the parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m omnitrack``, with its subcommands.

    Returns
    -------
    argparse.ArgumentParser
        A parser whose ``error`` raises :class:`UsageError` (rather than printing a usage block
        and exiting); :func:`main` turns that into one line on stderr and status 2. The values
        of the ``simulate`` options are kept as strings and checked by :func:`main`, which
        names the offending option in its message.
    """
    from . import __version__

    parser = _Parser(prog=f"python -m {PROG}", allow_abbrev=False,
                     description="Trajectory tracking of an omnidirectional robot with a displaced "
                                 "center of mass (Andreev & Peregudova 2020).")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                parser_class=_Parser)

    sim = sub.add_parser(
        "simulate", allow_abbrev=False, help="run one closed-loop simulation",
        description="Simulate the robot (2.6) with the parameters (4.1) tracking the ellipse (4.2) "
                    "under one controller, and print the final errors and the indices of Sect. 4.",
        epilog="Vectors are three comma-separated numbers, e.g. --q-initial 101,-98,-2.21.")
    sim.add_argument("--controller", required=True, metavar="{" + ",".join(_CONTROLLER_NAMES) + "}",
                     help="the controller: unbounded (3.1)-(3.2), bounded (3.16)-(3.17), "
                          "pdplus (4.7), cylindrical (4.9)-(4.10), computed_torque (feedback "
                          "linearization, --gamma = Kp, --mu = Kd)")
    sim.add_argument("--gamma", required=True, metavar="G1,G2,G3",
                     help="position gains, each > 0")
    sim.add_argument("--mu", metavar="M1,M2,M3",
                     help="velocity gains, each >= 0 (required by, and only by, unbounded and "
                          "computed_torque)")
    sim.add_argument("--q-initial", required=True, metavar="X,Y,PSI",
                     help="initial configuration q(0): m, m, rad")
    sim.add_argument("--dq-initial", required=True, metavar="VX,VY,W",
                     help="initial rate q'(0): m/s, m/s, rad/s")
    sim.add_argument("--t-final", required=True, metavar="T", dest="t_final",
                     help="horizon T > 0, s")
    sim.add_argument("--h", metavar="H", help="damping h >= 0, N s/m (default: 9, as in (4.1))")
    sim.add_argument("--third", metavar="{" + ",".join(_THIRD_READINGS) + "}",
                     help=f"reading of the angle term of (4.10), cylindrical only (default: {_THIRD_DEFAULT})")
    sim.add_argument("--rtol", metavar="R", help="relative tolerance (default: 1e-10)")
    sim.add_argument("--atol", metavar="A", help="absolute tolerance (default: 1e-10)")
    sim.add_argument("--max-steps", metavar="N", dest="max_steps",
                     help="step limit of the integrator (default: 10000000)")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(handler=_run_simulate)

    rep = sub.add_parser("reproduce", allow_abbrev=False,
                         help="regenerate the paper's figures and tables",
                         description="Regenerate the figures and tables of section 4 into DIR.")
    rep.add_argument("--out", required=True, metavar="DIR", help="output directory")
    rep.add_argument("--quiet", action="store_true", help="print no progress")
    rep.set_defaults(handler=_run_reproduce)
    return parser


# --------------------------------------------------------------------------- simulate
def _simulate_inputs(args) -> dict:
    """Check the ``simulate`` options and turn them into keyword arguments of the run."""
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
    from .simulation import DEFAULT_BLOWUP
    for option in ("q_initial", "dq_initial"):
        values = _triple(getattr(args, option), option)
        if max(abs(v) for v in values) > DEFAULT_BLOWUP:
            raise UsageError(f"{_OPTION_OF[option]} must lie within +-{DEFAULT_BLOWUP:g} in every component "
                             f"(the simulator's blow-up bound), got {getattr(args, option)!r}")
    inputs = dict(name=name, gamma=gamma, mu=mu, options=options,
                  q_initial=_triple(args.q_initial, "q_initial"), dq_initial=_triple(args.dq_initial, "dq_initial"),
                  t_final=_number(args.t_final, "t_final", positive_float),
                  h=None if args.h is None else _number(args.h, "h", nonnegative_float),
                  solver={})
    for option in ("rtol", "atol"):
        text = getattr(args, option)
        if text is not None:
            inputs["solver"][option] = _number(text, option, positive_float)
    if args.max_steps is not None:
        inputs["solver"]["max_steps"] = _count(args.max_steps, "max_steps")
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
        ("e(T)", _vector_text(summary["e_final"])),
        ("e'(T)", _vector_text(summary["de_final"])),
        ("ISI", f"{summary['isi']:.7e}"),
        ("RMSE(e)", f"{summary['rmse_e']:.7g}"),
        ("RMSE(e')", f"{summary['rmse_de']:.7g}"),
        ("settling time", settle),
        ("solver", f"{solver['backend']}, {solver['nsteps']} steps ({solver['nrejected']} rejected), "
                   f"{solver['nfev']} evaluations, rtol = {solver['rtol']:g}, atol = {solver['atol']:g}"),
    ]
    width = max(len(label) for label, _ in rows)
    return "\n".join(f"{label:<{width}}  {text}" for label, text in rows)


def _run_simulate(args) -> int:
    from .controllers import make_controller
    from .parameters import RobotParameters
    from .reference import HarmonicReference
    from .simulation import SimulationError, simulate

    inputs = _simulate_inputs(args)
    try:
        controller = make_controller(inputs["name"], inputs["gamma"], inputs["mu"], **inputs["options"])
        params = RobotParameters.paper()
        if inputs["h"] is not None:
            params = params.with_damping(inputs["h"])
        result = simulate(controller, inputs["q_initial"], inputs["dq_initial"], inputs["t_final"], params=params,
                          reference=HarmonicReference.paper(), **inputs["solver"])
    except SimulationError as exc:
        print(f"{PROG}: error: {_cli_message(exc)}", file=sys.stderr)
        return 1
    except (ValueError, TypeError) as exc:
        raise UsageError(_cli_message(exc)) from None
    summary = result.summary()
    if args.json:
        record = dict(summary, q_initial=list(inputs["q_initial"]), dq_initial=list(inputs["dq_initial"]))
        print(json.dumps(_json_safe(record), allow_nan=False))
    else:
        print(_readable_summary(summary, inputs))
    return 0


# --------------------------------------------------------------------------- reproduce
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

    try:
        written = reproduce.run(args.out, progress=not args.quiet)
    except (OSError, SimulationError) as exc:
        print(f"{PROG}: error: {_cli_message(exc)}", file=sys.stderr)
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
        or a reproduction fails, 2 for a bad command line. Errors are reported as one line
        ``omnitrack: error: ...`` on stderr.

    Examples
    --------
    >>> main(["simulate", "--controller", "bounded", "--gamma", "32,32,1.5", "--q-initial", "101,-98,-2.21",
    ...       "--dq-initial", "25,-15,20", "--t-final", "0"])
    2
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(_attach_negative_values(argv))
        return int(args.handler(args))
    except UsageError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help, --version
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except KeyboardInterrupt:
        print(f"{PROG}: error: interrupted", file=sys.stderr)
        return 130

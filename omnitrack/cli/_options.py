"""The options ``simulate`` and ``batch`` share: declared for argparse, then checked and turned into a run.

The parser keeps every value as the string typed; :func:`run_inputs` checks them (each error a
:class:`UsageError` that names the option) and returns the run's objects: the controller, the
horizon, the robot parameters of ``--param``/``--h``, the reference, the input limit and the
solver's options. :func:`number`, :func:`triple` and :func:`count` parse single option values.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .. import controllers as _controllers
from .._validation import finite_float, integer, nonnegative_float, positive_float, vector3
from ..parameters import RobotParameters
from ._errors import OPTION_OF, UsageError, checked, cli_message, one_line
from ._references import reference_inputs

# Taken from the controllers module, so the choices and the default never drift from it.
_CONTROLLER_NAMES = tuple(_controllers.CONTROLLERS)
_THIRD_READINGS = tuple(_controllers.THIRD_READINGS)
_THIRD_DEFAULT = _controllers.CylindricalController.third

# The names --param takes: the fields of RobotParameters, and h (the damping), as `replace` takes them.
_PARAM_NAMES = tuple(f.name for f in dataclasses.fields(RobotParameters)) + ("h",)


def add_controller_options(parser) -> None:
    """``--controller``, ``--gamma``, ``--mu`` and ``--third``."""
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


def add_run_options(parser) -> None:
    """The horizon, parameter, reference, input-limit and solver options."""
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


def number(text: str, name: str, check=finite_float) -> float:
    """Parse the number given to the option of argument ``name`` and check it with ``check``."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise UsageError(f"{OPTION_OF[name]} must be a number, got {text!r}") from None
    return checked(check, value, name)


def triple(text: str, name: str, **kwargs) -> tuple[float, float, float]:
    """Parse ``"a,b,c"`` given to the option of argument ``name`` into three checked floats.

    >>> triple("32,32,1.5", "gamma", positive=True)
    (32.0, 32.0, 1.5)
    """
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3:
        raise UsageError(f"{OPTION_OF[name]} must be three comma-separated numbers, got {text!r}")
    return checked(vector3, values, name, **kwargs)


def count(text: str, name: str, minimum: int = 1) -> int:
    """Parse the integer ``>= minimum`` given to the option of argument ``name``."""
    expected = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise UsageError(f"{OPTION_OF[name]} must be {expected}, got {text!r}") from None
    return checked(integer, value, name, minimum=minimum)


def run_inputs(args) -> dict:
    """Check the options ``simulate`` and ``batch`` share and turn them into the run's objects."""
    name, gamma, mu, controller = _controller_inputs(args)
    t_final = number(args.t_final, "t_final", positive_float)
    params, changes = _params_inputs(args)
    solver = _solver_inputs(args)
    input_limit = None
    if args.input_limit is not None:
        if args.input_limit.strip().lstrip("+").lower() in ("inf", "infinity"):
            raise UsageError(f"--input-limit must be a finite number > 0 (leave it out for no limit), "
                             f"got {args.input_limit!r}")
        input_limit = number(args.input_limit, "input_limit", positive_float)
    reference, reference_record = reference_inputs(args, t_final)
    return dict(name=name, gamma=gamma, mu=mu, controller=controller, t_final=t_final, params=params,
                param_changes=changes, reference=reference, reference_record=reference_record,
                input_limit=input_limit, solver=solver)


def simulate_keywords(inputs: dict) -> dict:
    """Keyword arguments of :func:`omnitrack.simulate` for the checked ``inputs``."""
    return dict(params=inputs["params"], reference=inputs["reference"], input_limit=inputs["input_limit"],
                **inputs["solver"])


def _controller_inputs(args):
    """``(name, gamma, mu, controller)`` of ``--controller``, ``--gamma``, ``--mu`` and ``--third``."""
    name = args.controller.strip()
    if name not in _CONTROLLER_NAMES:
        raise UsageError(f"--controller must be one of {', '.join(_CONTROLLER_NAMES)}, "
                         f"got {args.controller!r}")
    gamma = triple(args.gamma, "gamma", positive=True)
    if name in ("unbounded", "computed_torque"):
        if args.mu is None:
            raise UsageError(f"--mu is required by --controller {name} "
                             "(three comma-separated velocity gains >= 0)")
        mu = triple(args.mu, "mu", nonnegative=True)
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
        controller = _controllers.make_controller(name, gamma, mu, **options)
    except (TypeError, ValueError) as exc:
        raise UsageError(cli_message(exc)) from None
    return name, gamma, mu, controller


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
        h = number(args.h, "h", nonnegative_float)
        if "h" in changes:
            raise UsageError("--h and --param h both set the damping; give one of them")
        changes["h"] = h
    if "h" in changes and "cv" in changes:
        by = "--h" if args.h is not None else "--param h"
        raise UsageError(f"--param cv and {by} both set the damping h = 3 cv / (2 r^2); give one of them")
    try:
        params = RobotParameters.paper().replace(**changes)
    except (TypeError, ValueError) as exc:
        message = one_line(str(exc))
        for name in changes:
            message = message.replace(f"`{name}`", "--h" if name == "h" and args.h is not None else f"--param {name}")
        raise UsageError(message) from None
    return params, changes


def _solver_inputs(args) -> dict:
    """The solver's keyword arguments of ``--rtol``, ``--atol``, ``--max-steps`` and ``--memory-share``."""
    solver = {}
    for option in ("rtol", "atol"):
        text = getattr(args, option)
        if text is not None:
            solver[option] = number(text, option, positive_float)
    if "rtol" in solver and solver["rtol"] < 100 * np.finfo(float).eps:
        raise UsageError(f"--rtol must be at least 100 * machine epsilon (2.2e-14), got {solver['rtol']!r}")
    if args.max_steps is not None:
        solver["max_steps"] = count(args.max_steps, "max_steps")
    if args.memory_share is not None:
        solver["memory_share"] = _memory_share(args.memory_share)
    return solver


def _memory_share(text: str) -> float:
    """The share ``0 < F <= 1`` of the physical memory given to ``--memory-share``."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise UsageError(f"--memory-share must be a number, got {text!r}") from None
    if not 0.0 < value <= 1.0:   # also refuses nan
        raise UsageError(f"--memory-share must be a share of the physical memory, 0 < F <= 1, got {text!r}")
    return value

"""The command line's errors, and the one line each of them prints.

:class:`UsageError` is a bad command line (exit status 2) and :class:`OutputError` an output file
that cannot be written (status 1); ``omnitrack.cli.main`` prints either as one line
``omnitrack: error: ...`` on stderr (:func:`error_line`). The package's own exceptions name the
arguments at fault in backticks (```t_final```); :func:`cli_message` spells them as the options
that set them (``--t-final``), so every message speaks of the command line the user typed.
"""
from __future__ import annotations

import re
import sys

PROG = "omnitrack"

# The exit statuses, as --help of every command states them.
EXIT_STATUS = ("Exit status: 0 success; 1 a simulation failed or an output could not be written (an "
               "existing file is then unchanged: outputs are written to a hidden temporary file "
               ".NAME.XXXXXXXX.tmp beside NAME and renamed onto it only when complete); 2 a bad "
               "command line; 130 interrupted by Ctrl-C (SIGINT); 143 terminated by SIGTERM. An "
               "interruption prints one line saying what was written and what was not.")

# Package argument names (as they appear in backticks in its error messages) -> CLI options.
OPTION_OF = {"gamma": "--gamma", "mu": "--mu", "kp": "--gamma", "kd": "--mu", "q_initial": "--q-initial",
             "dq_initial": "--dq-initial", "t_final": "--t-final", "h": "--h", "rtol": "--rtol", "atol": "--atol",
             "third": "--third", "max_steps": "--max-steps", "input_limit": "--input-limit",
             "n_points": "--n-points", "memory_share": "--memory-share", "out_dir": "--out"}


class UsageError(Exception):
    """A bad command line; its message is the one-line explanation that :func:`main` prints."""


class OutputError(Exception):
    """An output file that cannot be written; ``main`` prints its message and exits with 1."""


def one_line(text) -> str:
    """``text`` (a message, an exception) on one line, its runs of white space made single spaces."""
    return " ".join(str(text).split())


def error_line(message: str) -> None:
    """Print ``omnitrack: error: <message>`` on stderr, the one line of every error."""
    print(f"{PROG}: error: {message}", file=sys.stderr)


def cli_message(exc: BaseException) -> str:
    """A package exception's message, with its argument names spelled as CLI options.

    >>> cli_message(ValueError("`t_final` must be positive, got 0.0."))
    '--t-final must be positive, got 0.0.'
    """
    message = one_line(str(exc)) or type(exc).__name__

    def option(match):
        name = match.group(1)
        return OPTION_OF.get(name, match.group(0))

    return re.sub(r"`([A-Za-z_][A-Za-z0-9_]*)`", option, message)


def checked(check, value, name: str, **kwargs):
    """``check(value, name)`` of ``omnitrack._validation``, its error as a :class:`UsageError`
    that names the option."""
    try:
        return check(value, name, **kwargs)
    except (TypeError, ValueError) as exc:
        raise UsageError(cli_message(exc)) from None

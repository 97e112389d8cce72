"""The parser of ``python -m omnitrack``, and the command line made ready for it.

:func:`build_parser` assembles the top-level parser; each command (``_simulate``, ``_batch``,
``_reproduce``) adds its own subparser and options. Its parsers raise :class:`UsageError`
instead of printing a usage block, so that every bad command line is reported in one line.
:func:`attach_negative_values` joins ``--opt -value`` into ``--opt=-value`` before argparse sees
it, so that negative numbers may follow their option.
"""
from __future__ import annotations

import argparse
from typing import Sequence

from . import _batch, _reproduce, _simulate
from ._errors import EXIT_STATUS, PROG, UsageError

# Options that take a value; a value that starts with a minus sign is attached to them
# before argparse sees it (argparse would take "-25,15,20" or "-1e-3" for an option).
_VALUE_OPTIONS = ("--controller", "--gamma", "--mu", "--q-initial", "--dq-initial", "--t-final", "--h",
                  "--param", "--reference", "--input-limit", "--third", "--rtol", "--atol", "--max-steps",
                  "--csv", "--n-points", "--initial-states", "--on-failure", "--out", "--memory-share")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are raised (as :class:`UsageError`) instead of printed.

    argparse prints a usage block and the message on two or more lines and exits; the command
    line of omnitrack prints a single line instead, from ``main``.
    """

    def error(self, message: str):  # noqa: D401 - argparse's signature
        raise UsageError(message)


def attach_negative_values(argv: Sequence[str]) -> list[str]:
    """Join ``--opt -value`` into ``--opt=-value`` for the value-taking options.

    Only a following token that starts with a single ``-`` is attached (``--dq-initial -25,15,20``,
    ``--h -1``); one that starts with ``--`` is left alone, so ``--gamma --mu ...`` still
    reports the missing value of ``--gamma``.

    >>> attach_negative_values(["--dq-initial", "-25,15,20", "--gamma", "--mu", "--json"])
    ['--dq-initial=-25,15,20', '--gamma', '--mu', '--json']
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m omnitrack``, with its subcommands.

    Returns
    -------
    argparse.ArgumentParser
        A parser whose ``error`` raises :class:`UsageError` (rather than printing a usage block
        and exiting); :func:`main` turns that into one line on stderr and status 2. The values
        of the ``simulate`` and ``batch`` options are kept as strings and checked by the
        commands (``_options.py``), which name the offending option in their messages.
    """
    from .. import __version__

    parser = _Parser(prog=f"python -m {PROG}", allow_abbrev=False,
                     description="Trajectory tracking of an omnidirectional robot with a displaced "
                                 "center of mass (Andreev & Peregudova 2020).",
                     epilog=EXIT_STATUS)
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                     parser_class=_Parser)
    for command in (_simulate, _batch, _reproduce):
        command.add_parser(commands)
    return parser

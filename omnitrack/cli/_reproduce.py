"""``reproduce``: the paper's figures and tables written into a directory by :mod:`omnitrack.book.export`.

The book layer needs the ``book`` extra (pandas, matplotlib, ...); without it the command says
which module is missing and exits with status 1, and the rest of the command line does not need
it. What an error or an interruption leaves is said in files: how many were written, the first
ones in the order of :func:`omnitrack.book.export.file_names`, and that the others were not.
"""
from __future__ import annotations

import importlib
import importlib.util
import os

from ._errors import EXIT_STATUS, PROG, UsageError, cli_message, error_line
from ._signals import interrupted

# The package the book layer belongs to: ``omnitrack``.
_PACKAGE = __package__.rpartition(".")[0]


def add_parser(commands) -> None:
    """Add ``reproduce`` and its options to ``commands``, the subparsers of the command line."""
    rep = commands.add_parser("reproduce", allow_abbrev=False,
                              help="regenerate the paper's figures and tables",
                              description="Regenerate the figures and tables of section 4 into DIR.",
                              epilog=EXIT_STATUS)
    rep.add_argument("--out", required=True, metavar="DIR", help="output directory")
    rep.add_argument("--quiet", action="store_true", help="print no progress")
    rep.set_defaults(handler=run)


def run(args) -> int:
    """Run ``reproduce`` for the parsed ``args``; returns the exit status."""
    reproduce = _book_export()
    if reproduce is None:
        return 1
    from ..simulation import SimulationError

    planned = list(reproduce.file_names())
    written: list = []   # filled by run() as each file is put in place
    try:
        reproduce.run(args.out, progress=not args.quiet, written=written)
    except KeyboardInterrupt as exc:
        raise interrupted(exc, "; " + _files_written(written, planned, args.out)) from None
    except (OSError, SimulationError) as exc:
        # what became of the files, unless --out is no directory at all (refused before any work)
        status = f"; {_files_written(written, planned, args.out)}" if os.path.isdir(args.out) else ""
        error_line(f"{cli_message(exc)}{status}")
        return 1
    except (ValueError, TypeError) as exc:
        raise UsageError(cli_message(exc)) from None
    if not args.quiet:
        print(f"{PROG}: wrote {len(written)} file(s) to {args.out}")
    return 0


def _book_export():
    """The module ``omnitrack.book.export``, or None once the missing module has been reported."""
    # The book layer's dependencies, checked before any work (export imports some of them lazily).
    missing = [name for name in ("pandas", "matplotlib") if importlib.util.find_spec(name) is None]
    if missing:
        error_line(f"reproduce needs the missing module {missing[0]!r} (install omnitrack[book])")
        return None
    try:
        return importlib.import_module(f"{_PACKAGE}.book.export")
    except ModuleNotFoundError as exc:
        if exc.name in (f"{_PACKAGE}.book.export", f"{_PACKAGE}.book", None):
            error_line("reproduce is not available in this installation")
        else:
            error_line(f"reproduce needs the missing module {exc.name!r} (install omnitrack[book])")
        return None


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

"""Ctrl-C (SIGINT) and SIGTERM: either ends a command with one line and the status ``128 +`` its number.

While a command runs (:func:`interruptible`), SIGTERM raises :class:`Interrupted`, a
:class:`KeyboardInterrupt`, so whatever cleans up after Ctrl-C (the atomic writes of
:mod:`omnitrack.cli.files` among them) cleans up after SIGTERM the same way. A command that
catches the interruption raises it again with what it had written (:func:`interrupted`);
:func:`report` prints the line and gives the exit status.
"""
from __future__ import annotations

import contextlib
import signal

from ._errors import error_line

_SIGNAL_NAMES = {signal.SIGINT: "SIGINT (Ctrl-C)", signal.SIGTERM: "SIGTERM"}


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM during a command; ``detail`` says what was written and what was not.

    A :class:`KeyboardInterrupt`, so that whatever handles Ctrl-C (the atomic writes among them)
    handles SIGTERM the same way; ``main`` prints one line and returns ``128 + signum``.
    """

    def __init__(self, signum: int = signal.SIGINT, detail: str | None = None):
        super().__init__(signum, detail)
        self.signum, self.detail = signum, detail


def interrupted(exc: KeyboardInterrupt, detail: str) -> Interrupted:
    """``exc`` (Ctrl-C, or SIGTERM) again, with what the command had written when it came."""
    return Interrupted(getattr(exc, "signum", signal.SIGINT), detail)


def _on_terminate(signum, frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def interruptible():
    """SIGTERM raises :class:`Interrupted` for the duration, as Ctrl-C raises KeyboardInterrupt.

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
    """No second Ctrl-C or SIGTERM while the first one is reported (undone by :func:`interruptible`)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(ValueError, OSError):
            signal.signal(signum, signal.SIG_IGN)


def report(exc: KeyboardInterrupt) -> int:
    """Print the line of the interruption ``exc`` and return its exit status, ``128 + signum``.

    The line is ``omnitrack: error: interrupted by SIGTERM`` followed by the ``detail`` of an
    :class:`Interrupted` (what was written and what was not); a plain KeyboardInterrupt is Ctrl-C.
    """
    _ignore_interruptions()
    signum = getattr(exc, "signum", signal.SIGINT)
    detail = getattr(exc, "detail", None)
    detail = "" if not detail else (detail if detail.startswith(";") else " " + detail)
    error_line(f"interrupted by {_SIGNAL_NAMES.get(signum, signum)}{detail}")
    return 128 + int(signum)

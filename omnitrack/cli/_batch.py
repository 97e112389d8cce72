"""``batch``: one run per row of a CSV file of initial states, the indices written to a CSV file.

The runs are integrated in about 20 chunks (``_BATCH_CHUNKS``), so that a progress bar on stderr
can follow them and an interruption can say how many were done. ``--out`` is checked and
prepared before the first run and put in place only when every row is written.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from ._errors import EXIT_STATUS, PROG, UsageError, cli_message, error_line
from ._io import cell, check_output, read_table, unchanged, write_csv
from ._options import add_controller_options, add_run_options, run_inputs, simulate_keywords
from ._references import input_files
from ._signals import interrupted

# The columns of --initial-states, and of --out: the initial state, the indices, the outcome.
_STATE_COLUMNS = ("q1", "q2", "q3", "dq1", "dq2", "dq3")
_INDEX_COLUMNS = ("isi", "rmse_e", "rmse_de", "isi_feedforward", "isi_stabilizing")
_BATCH_COLUMNS = (tuple(f"{c}_initial" for c in _STATE_COLUMNS) + _INDEX_COLUMNS
                  + ("t_settle", "status", "message"))

# The batch is integrated in about this many chunks, so a progress bar can follow it.
_BATCH_CHUNKS = 20


def add_parser(commands) -> None:
    """Add ``batch`` and its options to ``commands``, the subparsers of the command line."""
    bat = commands.add_parser(
        "batch", allow_abbrev=False, help="run one simulation per row of a CSV file of initial states",
        description="Simulate the robot from every initial state of a CSV file under one controller "
                    "and write the indices of Sect. 4 of each run to a CSV file.",
        epilog="The controller, gain, parameter, reference and solver options are those of simulate. "
               + EXIT_STATUS)
    add_controller_options(bat)
    bat.add_argument("--initial-states", required=True, metavar="FILE.csv", dest="initial_states",
                     help="CSV file with the header q1,q2,q3,dq1,dq2,dq3 and one run per row")
    add_run_options(bat)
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
    bat.set_defaults(handler=run)


def run(args) -> int:
    """Run ``batch`` for the parsed ``args``; returns the exit status."""
    from ..simulation import DEFAULT_BLOWUP

    inputs = run_inputs(args)
    on_failure = args.on_failure.strip()
    if on_failure not in ("record", "raise"):
        raise UsageError(f"--on-failure must be record or raise, got {args.on_failure!r}")
    label = f"--initial-states {args.initial_states}"
    states, lines = read_table(args.initial_states, _STATE_COLUMNS, label, row_name="run", bound=DEFAULT_BLOWUP)
    target = check_output(args.out, "--out", [args.initial_states] + input_files(inputs))
    n = states.shape[0]
    done = [0]   # runs finished, for the message of an interruption
    try:
        return _batch_into(args, inputs, states, lines, label, on_failure, target, done)
    except KeyboardInterrupt as exc:
        if target.committed:
            raise interrupted(exc, f"after all {n} runs; {target.name} was written") from None
        when = f"while writing {target.label}, after all {n} runs" if done[0] == n else f"after {done[0]} of {n} runs"
        raise interrupted(exc, f"{when}; {target.name} not written ({unchanged(target)})") from None
    finally:
        target.discard()


class _ProgressBar:
    """``[#####.....] done/total runs`` on stderr, redrawn in place; nothing at all when not ``shown``."""

    def __init__(self, total: int, shown: bool | None, width: int = 30):
        self.stream = sys.stderr
        if shown is None:   # by default, when stderr is a terminal
            shown = bool(self.stream is not None and getattr(self.stream, "isatty", lambda: False)())
        self.total, self.shown, self.width = total, shown, width

    def show(self, done: int) -> None:
        """Draw the bar for ``done`` runs; the line ends once all are done."""
        if self.shown:
            filled = self.width * done // self.total
            bar = f"[{'#' * filled}{'.' * (self.width - filled)}] {done}/{self.total} runs"
            print("\r" + bar, end="\n" if done == self.total else "", file=self.stream, flush=True)

    def close(self) -> None:
        """End the bar's line before the runs are all done (an error, an interruption); no more bar."""
        if self.shown:
            print(file=self.stream)
            self.shown = False


def _batch_into(args, inputs, states, lines, label, on_failure, target, done) -> int:
    """The runs of ``batch``, written into the prepared ``target``; ``done[0]`` counts the runs."""
    from ..simulation import simulate

    n = states.shape[0]
    chunk = max(1, -(-n // _BATCH_CHUNKS))
    keywords = simulate_keywords(inputs)
    results, messages = [], []
    bar = _ProgressBar(n, args.progress)
    bar.show(0)
    try:
        for start in range(0, n, chunk):
            part = states[start:start + chunk]
            try:
                batch = simulate(inputs["controller"], part[:, :3], part[:, 3:], inputs["t_final"],
                                 on_failure="record", **keywords)
            except (ValueError, TypeError) as exc:
                raise UsageError(cli_message(exc)) from None
            chunk_messages = [cli_message(m) for m in batch.messages]
            if on_failure == "raise" and not batch.ok.all():
                k = int(np.flatnonzero(~batch.ok)[0])
                row = start + k
                bar.close()
                error_line(f"simulation failed: {label} row {row + 1} (line {lines[row]}; "
                           f"q_initial={part[k, :3].tolist()}, dq_initial={part[k, 3:].tolist()}): "
                           f"{chunk_messages[k]} (--on-failure raise: no --out written, {unchanged(target)})")
                return 1
            results += zip(batch.isi, batch.rmse_e, batch.rmse_de, batch.isi_feedforward,
                           batch.isi_stabilizing, batch.t_settle, batch.status)
            messages += chunk_messages
            done[0] = start + part.shape[0]
            bar.show(done[0])
    finally:
        if len(messages) < n:  # interrupted: end the bar's line
            bar.close()
    write_csv(target, _BATCH_COLUMNS, _batch_rows(states, results, messages))
    failed = sum(1 for m in messages if m != "ok")
    print(f"{PROG}: wrote {n} run(s) to {args.out} ({n - failed} ok, {failed} failed)")
    return 0


def _batch_rows(states, results, messages):
    """The rows of the ``--out`` file: the initial state, the indices (empty for a failed run),
    ``t_settle`` (empty when not settled), the status and the message."""
    for state, (isi, rmse_e, rmse_de, isi_ff, isi_stab, t_settle, status), message in zip(states, results, messages):
        row = [cell(v) for v in state]
        failed = status != 0
        row += ["" if failed else cell(v) for v in (isi, rmse_e, rmse_de, isi_ff, isi_stab)]
        row.append("" if failed or not math.isfinite(t_settle) else cell(t_settle))
        row += [str(int(status)), message]
        yield row

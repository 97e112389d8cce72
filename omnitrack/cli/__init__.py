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
(:mod:`omnitrack.cli.files`): into a hidden temporary file ``.FILE.XXXXXXXX.tmp`` in the same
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

import os
import sys

from ._errors import OutputError, UsageError, error_line, one_line
from ._parser import attach_negative_values, build_parser
from ._signals import interruptible, report

__all__ = ["main", "build_parser", "UsageError"]

# The package, one job per module: _parser (argv and the parser), _options and _references (the
# shared options, checked and turned into a run), _simulate, _batch and _reproduce (the commands),
# _io (CSV inputs, CSV and JSON outputs), files (atomic writes), _errors and _signals (what an
# error or an interruption prints, and its exit status).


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
    with interruptible():
        return _main(parser, argv)


def _main(parser, argv) -> int:
    """Parse ``argv`` and run its command; every error becomes one line on stderr and a status."""
    try:
        args = parser.parse_args(attach_negative_values(argv))
        return int(args.handler(args))
    except UsageError as exc:
        error_line(one_line(exc))
        return 2
    except OutputError as exc:
        error_line(one_line(exc))
        return 1
    except MemoryError:
        error_line("not enough memory for this run (fewer --n-points or rows would need less)")
        return 1
    except SystemExit as exc:  # --help, --version
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (_signals.Interrupted): one line, no traceback
        return report(exc)
    except BrokenPipeError:
        # the reader of stdout went away (``... | head``): nothing more to say, and no traceback
        # when Python flushes stdout at exit
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError, AttributeError):  # stdout without a file descriptor
            pass
        return 1

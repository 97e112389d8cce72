"""``python -m omnitrack reproduce --out DIR``: the paper's figures 2-12 and Tables 1-2 as files.

:func:`run` simulates each set-up of ``omnitrack.book.paper.SETUPS`` behind the figures once,
writes every figure as PNG and SVG (``fig02.png``, ``fig02.svg``, ..., ``fig12.svg``) and both
tables as CSV with the paper's values beside ours (``table1.csv``, ``table2.csv``, from
:func:`omnitrack.book.tables.table1` and :func:`omnitrack.book.tables.table2`), and the animations
of the chapter "The robot, moving" (:data:`omnitrack.book.plotting.animation.MOTION_RUNS`) as
self-contained HTML pages (``motion_fig2-4.html``, ...; matplotlib's JavaScript player, no network)
or, with ``animation_format="gif"``, as GIFs; they draw the wheel inputs against the bound
of the baselines chapter, the bounded controller's peak (:func:`omnitrack.book.studies.protocol.bounded_peak`).

The figures are :class:`matplotlib.figure.Figure` objects saved with ``savefig``: no pyplot
state and no backend switch, so calling :func:`run` from a notebook leaves its inline backend
alone.

Every file is written atomically (:class:`omnitrack.cli.files.AtomicFile`): into a hidden temporary
file beside it, renamed onto the name only once complete, so an interrupted or failed run leaves
each file either new and whole or as it was before. Before any simulation, :func:`run` refuses a
directory or file name that is not a regular file (``/dev/null``, a FIFO, ...) and creates the
first file's temporary file, which proves the directory takes new files.
"""
from __future__ import annotations

import os
import stat
import sys
import time

from ..cli import files as _files

__all__ = ["run", "FIGURE_NUMBERS", "figure_filenames", "TABLE_FILES", "ANIMATION_FRAMES",
           "animation_filename", "file_names"]

#: The paper's figures written by :func:`run`.
FIGURE_NUMBERS = tuple(range(2, 13))

#: The tables written by :func:`run`: file name -> function of :mod:`omnitrack.book.tables`.
TABLE_FILES = {"table1.csv": "table1", "table2.csv": "table2"}

_PNG_DPI = 150

#: Frames of each animation written by :func:`run` (the book's chapter uses as many).
ANIMATION_FRAMES = 72


def animation_filename(key: str, animation_format: str = "html") -> str:
    """The file name of the animation of set-up ``key``.

    Examples
    --------
    >>> animation_filename("fig5-7"), animation_filename("fig2-4", "gif")
    ('motion_fig5-7.html', 'motion_fig2-4.gif')
    """
    if animation_format not in ("html", "gif"):
        raise ValueError(f"`animation_format` must be 'html' or 'gif', got {animation_format!r}.")
    return f"motion_{key}.{animation_format}"


def figure_filenames(number: int) -> tuple:
    """The PNG and SVG file names of figure ``number``.

    Examples
    --------
    >>> figure_filenames(2)
    ('fig02.png', 'fig02.svg')
    """
    return f"fig{number:02d}.png", f"fig{number:02d}.svg"


def file_names(*, tables: bool = True, animations: bool = True, animation_format: str = "html") -> list:
    """The names of the files :func:`run` writes, in the order it writes them.

    Examples
    --------
    >>> names = file_names()
    >>> names[:2], names[22:], len(names)
    (['fig02.png', 'fig02.svg'], ['motion_fig2-4.html', 'motion_fig5-7.html', 'motion_fig11-12.html', 'table1.csv', 'table2.csv'], 27)
    """
    names = [name for number in FIGURE_NUMBERS for name in figure_filenames(number)]
    if animations:
        from .plotting.animation import MOTION_RUNS

        names += [animation_filename(key, animation_format) for key in MOTION_RUNS]
    if tables:
        names += list(TABLE_FILES)
    return names


def _check_out_dir(out_dir: str) -> None:
    """Refuse an ``out_dir`` that exists and is not a directory (``/dev/null``, a file, ...)."""
    try:
        status = os.stat(out_dir)
    except FileNotFoundError:
        return
    if not stat.S_ISDIR(status.st_mode):
        kind = _files.kind_of(status.st_mode) if not stat.S_ISREG(status.st_mode) else "a file"
        raise NotADirectoryError(f"cannot write `out_dir` {os.fspath(out_dir)!r}: it is {kind}, expected a directory")


def _write_error(exc: OSError, name: str, out_dir) -> OSError:
    """``exc`` of writing the file ``name``, as an OSError naming it (and ``out_dir``)."""
    error = OSError(f"cannot write {name} in `out_dir` {os.fspath(out_dir)!r}: {exc.strerror or exc}")
    error.errno = exc.errno
    return error


def run(out_dir: str, progress: bool = True, *, tables: bool = True, animations: bool = True,
        animation_format: str = "html", animation_frames: int | None = None, written: list | None = None) -> list:
    """Write the paper's figures 2-12 (PNG and SVG), the animations and Tables 1-2 (CSV) into ``out_dir``.

    Parameters
    ----------
    out_dir : str
        Output directory; created if missing, existing files of the same names are replaced.
    progress : bool
        Print one line per item written to stderr.
    tables : bool
        Also write the tables (needs :mod:`omnitrack.book.tables`).
    animations : bool
        Also write the animations of :data:`omnitrack.book.plotting.animation.MOTION_RUNS`.
    animation_format : {"html", "gif"}
        A self-contained HTML page (needs nothing beyond matplotlib) or a GIF (pillow, which
        matplotlib installs).
    animation_frames : int, optional
        Frames per animation (default :data:`ANIMATION_FRAMES`).
    written : list, optional
        A list to which each path is appended as soon as its file is in place, so that a caller
        whose run is interrupted or fails knows which files are new (the others are as they were).

    Returns
    -------
    list of str
        The paths written, in order: figures, animations, tables.

    Raises
    ------
    OSError
        When ``out_dir`` is not a directory or cannot be created, a file name in it is taken by
        something that is not a regular file (:class:`omnitrack.cli.files.TargetError`), or a file
        cannot be written; all but the last before any simulation. A file that cannot be written
        is left as it was.
    omnitrack.simulation.SimulationError
        When a simulation fails.

    Notes
    -----
    Each set-up is simulated once (:func:`omnitrack.book.figure_runs.figure_simulations`); the SVG files
    carry no date and fixed element ids, so a rerun writes the same files. Each file is written
    atomically (see the module's docstring).
    """
    if not isinstance(out_dir, (str, os.PathLike)):
        raise TypeError(f"`out_dir` must be a path, got {out_dir!r}.")
    animation_filename("fig2-4", animation_format)   # refuses an unknown format before any work
    from .._validation import integer

    animation_frames = integer(ANIMATION_FRAMES if animation_frames is None else animation_frames,
                               "animation_frames", minimum=2)
    start = time.perf_counter()

    def say(text):
        if progress:
            print(f"omnitrack reproduce: {text}", file=sys.stderr, flush=True)

    import matplotlib

    table_functions = None
    if tables:
        # Imported first so a missing module fails before any work is done.
        from . import tables as table_functions
    from . import figure_runs
    from .plotting import results as plots

    if animations:
        from .plotting import animation as motion

    # Before any work: every name must be free for a regular file, and the directory must take
    # one (the first file's temporary file is created now and written later).
    _check_out_dir(out_dir)
    try:
        os.makedirs(out_dir, exist_ok=True)
    except OSError as exc:
        error = OSError(f"cannot create `out_dir` {os.fspath(out_dir)!r}: {exc.strerror or exc}")
        error.errno = exc.errno
        raise error from None
    names = file_names(tables=table_functions is not None, animations=animations,
                       animation_format=animation_format)
    for name in names:
        try:
            _files.check_target(os.path.join(out_dir, name))
        except _files.TargetError as exc:
            raise _files.TargetError(f"cannot write {name} in `out_dir` {os.fspath(out_dir)!r}: it is {exc.kind}, "
                                     "expected a regular file") from None
        except OSError as exc:
            raise _write_error(exc, name, out_dir) from None
    first = _files.AtomicFile(os.path.join(out_dir, names[0] if names else ".probe"), "wb")
    try:
        first.prepare()
    except OSError as exc:
        raise _write_error(exc, names[0] if names else "a file", out_dir) from None
    written = [] if written is None else written
    start_count = len(written)
    try:
        _write_all(out_dir, first, written, say, figure_runs, plots, matplotlib, table_functions,
                   motion if animations else None, animation_format, animation_frames)
    finally:
        first.discard()
    paths = written[start_count:]
    say(f"done: {len(paths)} files in {time.perf_counter() - start:.1f} s")
    return paths


def _atomic(out_dir, name: str, first, mode: str = "wb", **options):
    """The atomic writer of ``out_dir/name``: ``first`` (prepared before the runs) for its name."""
    path = os.path.join(out_dir, name)
    if first.path == path and first.mode == mode and not first.committed:
        return first
    return _files.AtomicFile(path, mode, **options)


def _write_all(out_dir, first, written, say, figure_runs, plots, matplotlib, table_functions, motion,
               animation_format, animation_frames) -> None:
    """The simulations and the files of :func:`run`, each path appended to ``written`` once in place."""
    keys = sorted({figure_runs.FIGURES[n].setup for n in FIGURE_NUMBERS})
    if motion is not None:
        keys = sorted(set(keys) | set(motion.MOTION_RUNS))
    runs = {}
    for key in keys:
        runs.update(figure_runs.figure_simulations([key]))
        say(f"simulated {key} ({figure_runs.SETUPS[key].used_for}, T = {figure_runs.SETUPS[key].t_final:g} s)")

    for number in FIGURE_NUMBERS:
        fig = plots.paper_figure(number, runs, title=True)
        names = figure_filenames(number)
        for name in names:
            path = os.path.join(out_dir, name)
            # A fixed salt makes the SVG element ids reproducible (rcParams restored afterwards).
            # The temporary file's name ends in .tmp: the format is given.
            try:
                with _atomic(out_dir, name, first) as handle, matplotlib.rc_context({"svg.hashsalt": "omnitrack"}):
                    fig.savefig(handle, format=os.path.splitext(name)[1][1:], dpi=_PNG_DPI,
                                metadata=_metadata(name))
            except OSError as exc:
                raise _write_error(exc, name, out_dir) from None
            written.append(path)
        say(f"wrote {', '.join(names)} (Fig. {number}: {figure_runs.FIGURES[number].kind}, "
            f"{figure_runs.FIGURES[number].controller})")

    if motion is not None:
        from .studies import protocol

        # the wheel-input bound the chapter draws: the bounded controller's peak from Table 1's start
        bound = protocol.scenario("paper").input_limit
        for key, (title, t_end) in motion.MOTION_RUNS.items():
            name = animation_filename(key, animation_format)
            path = os.path.join(out_dir, name)
            anim = motion.motion_animation(runs[key], t_end=t_end, n_frames=animation_frames, title=title,
                                           input_bound=bound)
            try:
                motion.write_animation(anim, path, name=key, title=f"omnitrack: {title}")
            except OSError as exc:
                raise _write_error(exc, name, out_dir) from None
            written.append(path)
            say(f"wrote {name} ({title}, {animation_frames} frames, 0-{t_end:g} s)")

    if table_functions is not None:
        for name, function in TABLE_FILES.items():
            table = getattr(table_functions, function)()
            path = os.path.join(out_dir, name)
            try:
                # newline="": pandas writes its own line ends, as when it opens the file itself
                with _atomic(out_dir, name, first, "w", encoding="utf-8", newline="") as handle:
                    table.to_csv(handle, index=False)
            except OSError as exc:
                raise _write_error(exc, name, out_dir) from None
            written.append(path)
            say(f"wrote {name} ({len(table)} rows)")


def _metadata(name: str) -> dict:
    """Fixed file metadata, so that reruns write identical SVGs (no dates)."""
    if name.endswith(".svg"):
        return {"Date": None, "Creator": "omnitrack"}
    return {"Software": "omnitrack"}

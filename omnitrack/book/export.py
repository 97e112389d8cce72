"""``python -m omnitrack reproduce --out DIR``: the paper's figures 2-12 and Tables 1-2 as files.

:func:`run` simulates each set-up of ``omnitrack.book.paper.SETUPS`` behind the figures once,
writes every figure as PNG and SVG (``fig02.png``, ``fig02.svg``, ..., ``fig12.svg``) and both
tables as CSV with the paper's values beside ours (``table1.csv``, ``table2.csv``, from
:func:`omnitrack.book.tables.table1` and :func:`omnitrack.book.tables.table2`), and the animations
of the chapter "The robot, moving" (:data:`omnitrack.book.plotting.animation.MOTION_RUNS`) as
self-contained HTML pages (``motion_fig2-4.html``, ...; matplotlib's JavaScript player, no network)
or, with ``animation_format="gif"``, as GIFs.

The figures are :class:`matplotlib.figure.Figure` objects saved with ``savefig``: no pyplot
state and no backend switch, so calling :func:`run` from a notebook leaves its inline backend
alone.
"""
from __future__ import annotations

import os
import sys
import time

__all__ = ["run", "FIGURE_NUMBERS", "figure_filenames", "TABLE_FILES", "ANIMATION_FRAMES",
           "animation_filename"]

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


def run(out_dir: str, progress: bool = True, *, tables: bool = True, animations: bool = True,
        animation_format: str = "html", animation_frames: int | None = None) -> list:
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

    Returns
    -------
    list of str
        The paths written, in order: figures, animations, tables.

    Raises
    ------
    OSError
        When the directory cannot be created or a file cannot be written.
    omnitrack.simulation.SimulationError
        When a simulation fails.

    Notes
    -----
    Each set-up is simulated once (:func:`omnitrack.book.figure_runs.figure_simulations`); the SVG files
    carry no date and fixed element ids, so a rerun writes the same files.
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

    os.makedirs(out_dir, exist_ok=True)
    keys = sorted({figure_runs.FIGURES[n].setup for n in FIGURE_NUMBERS})
    if animations:
        from .plotting import animation as motion

        keys = sorted(set(keys) | set(motion.MOTION_RUNS))
    runs = {}
    for key in keys:
        runs.update(figure_runs.figure_simulations([key]))
        say(f"simulated {key} ({figure_runs.SETUPS[key].used_for}, T = {figure_runs.SETUPS[key].t_final:g} s)")

    written = []
    for number in FIGURE_NUMBERS:
        fig = plots.paper_figure(number, runs, title=True)
        names = figure_filenames(number)
        for name in names:
            path = os.path.join(out_dir, name)
            # A fixed salt makes the SVG element ids reproducible (rcParams restored afterwards).
            with matplotlib.rc_context({"svg.hashsalt": "omnitrack"}):
                fig.savefig(path, dpi=_PNG_DPI, metadata=_metadata(name))
            written.append(path)
        say(f"wrote {', '.join(names)} (Fig. {number}: {figure_runs.FIGURES[number].kind}, "
            f"{figure_runs.FIGURES[number].controller})")

    if animations:
        for key, (title, t_end) in motion.MOTION_RUNS.items():
            name = animation_filename(key, animation_format)
            path = os.path.join(out_dir, name)
            anim = motion.motion_animation(runs[key], t_end=t_end, n_frames=animation_frames, title=title)
            motion.write_animation(anim, path, name=key, title=f"omnitrack: {title}")
            written.append(path)
            say(f"wrote {name} ({title}, {animation_frames} frames, 0-{t_end:g} s)")

    if table_functions is not None:
        for name, function in TABLE_FILES.items():
            table = getattr(table_functions, function)()
            path = os.path.join(out_dir, name)
            table.to_csv(path, index=False)
            written.append(path)
            say(f"wrote {name} ({len(table)} rows)")
    say(f"done: {len(written)} files in {time.perf_counter() - start:.1f} s")
    return written


def _metadata(name: str) -> dict:
    """Fixed file metadata, so that reruns write identical SVGs (no dates)."""
    if name.endswith(".svg"):
        return {"Date": None, "Creator": "omnitrack"}
    return {"Software": "omnitrack"}

"""Tests of ``omnitrack.book.export.run`` and ``python -m omnitrack reproduce``.

The run is done once per module into a temporary directory; every expected file must exist, be
non-empty and open (PNG with matplotlib, SVG as XML); the tables must carry the paper's values
(omnitrack.book.paper.TABLE1_PUBLISHED, TABLE2_PUBLISHED) beside ours.
"""
import contextlib
import io
import os
import stat
import xml.etree.ElementTree as ET

import pytest

from omnitrack.book import export as reproduce
from omnitrack.book.paper import TABLE1_PUBLISHED, TABLE2_PUBLISHED

FIGURE_FILES = [name for n in reproduce.FIGURE_NUMBERS for name in reproduce.figure_filenames(n)]
# The animations of the chapter 17_motion (omnitrack.book.plotting.animation.MOTION_RUNS).
ANIMATION_FILES = ["motion_fig2-4.html", "motion_fig5-7.html", "motion_fig11-12.html"]


@pytest.fixture(scope="module")
def output(tmp_path_factory):
    """Run the reproduction once (progress on, captured; animations of 3 frames) and return (dir, paths, stderr)."""
    out = tmp_path_factory.mktemp("repro")
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        paths = reproduce.run(str(out), progress=True, animation_frames=3)
    return out, paths, stderr.getvalue()


def test_file_names():
    assert FIGURE_FILES[:2] == ["fig02.png", "fig02.svg"]
    assert FIGURE_FILES[-1] == "fig12.svg"
    assert len(FIGURE_FILES) == 22


def test_every_figure_file_is_written(output):
    out, paths, _ = output
    names = [os.path.basename(p) for p in paths]
    assert names[:len(FIGURE_FILES)] == FIGURE_FILES
    for name in FIGURE_FILES:
        assert (out / name).stat().st_size > 1000, name


def test_every_file_is_written_whole_and_nothing_else(output):
    """The files are put in place by renaming their temporary files: none of those is left, and the
    directory holds exactly the files run() returned."""
    out, paths, _ = output
    assert sorted(os.listdir(out)) == sorted(os.path.basename(p) for p in paths)
    assert [os.path.basename(p) for p in paths] == reproduce.file_names()


def test_out_dir_that_is_not_a_directory(tmp_path):
    """A file or a device where the directory should be is refused before any simulation."""
    (tmp_path / "file").write_text("x")
    for path, kind in ((tmp_path / "file", "a file"), ("/dev/null", "a character device")):
        with pytest.raises(NotADirectoryError, match=f"it is {kind}, expected a directory"):
            reproduce.run(str(path), progress=False)
    assert (tmp_path / "file").read_text() == "x"


def test_pngs_open(output):
    from matplotlib.image import imread

    out, _, _ = output
    for name in FIGURE_FILES:
        if name.endswith(".png"):
            image = imread(out / name)
            assert image.ndim == 3 and image.shape[0] > 300 and image.shape[1] > 300, name


def test_svgs_are_xml(output):
    out, _, _ = output
    for name in FIGURE_FILES:
        if name.endswith(".svg"):
            root = ET.parse(out / name).getroot()
            assert root.tag.endswith("svg"), name


def test_progress_lines(output):
    _, paths, text = output
    lines = text.strip().splitlines()
    assert all(line.startswith("omnitrack reproduce: ") for line in lines)
    assert sum("simulated" in line for line in lines) == 4  # each set-up once
    assert sum(line.startswith("omnitrack reproduce: wrote fig") for line in lines) == 11
    assert lines[-1].startswith(f"omnitrack reproduce: done: {len(paths)} files")


def test_animations_are_self_contained_pages(output):
    out, paths, text = output
    names = [os.path.basename(p) for p in paths]
    assert names[len(FIGURE_FILES):len(FIGURE_FILES) + 3] == ANIMATION_FILES
    for name in ANIMATION_FILES:
        html = (out / name).read_text()
        assert html.startswith("<!DOCTYPE html>") and html.rstrip().endswith("</html>"), name
        assert html.count("data:image/png;base64,") == 3, name      # the frames, embedded
        assert "<script src" not in html and "://" not in html, name  # nothing fetched
    assert sum("wrote motion_" in line for line in text.splitlines()) == 3


def test_animation_gif(tmp_path, monkeypatch):
    """``animation_format="gif"`` writes GIFs (pillow comes with matplotlib); no figures, no tables."""
    from PIL import Image

    from omnitrack.book import figure_runs

    # reuse nothing but the set-ups: the run of Figs 2-4 only, on a coarse grid
    real = figure_runs.figure_simulations
    monkeypatch.setattr(figure_runs, "figure_simulations", lambda keys: real(keys, time_step=0.05))
    monkeypatch.setattr(reproduce, "FIGURE_NUMBERS", (3,))
    monkeypatch.setattr("omnitrack.book.plotting.animation.MOTION_RUNS", {"fig2-4": ("unbounded", 2.0)})
    paths = reproduce.run(str(tmp_path), progress=False, tables=False, animation_format="gif",
                          animation_frames=2)
    assert [os.path.basename(p) for p in paths] == ["fig03.png", "fig03.svg", "motion_fig2-4.gif"]
    with Image.open(tmp_path / "motion_fig2-4.gif") as gif:
        assert gif.n_frames == 2


def test_bad_animation_arguments(tmp_path):
    with pytest.raises(ValueError, match="`animation_format`"):
        reproduce.run(str(tmp_path), progress=False, animation_format="mp4")
    with pytest.raises(ValueError, match="`animation_frames`"):
        reproduce.run(str(tmp_path), progress=False, animation_frames=1)
    assert os.listdir(tmp_path) == []


def test_tables_have_the_papers_values(output):
    pytest.importorskip("omnitrack.book.tables")
    import pandas as pd

    out, paths, _ = output
    assert [os.path.basename(p) for p in paths[-2:]] == ["table1.csv", "table2.csv"]
    table1 = pd.read_csv(out / "table1.csv")
    table2 = pd.read_csv(out / "table2.csv")
    for table in (table1, table2):
        assert {"quantity", "controller", "paper", "ours", "relative_deviation"} <= set(table.columns)
        assert ((table["ours"] / table["paper"] - 1.0 - table["relative_deviation"]).abs() < 1e-9).all()
    paper1 = set(table1["paper"])
    assert set(TABLE1_PUBLISHED.values()) <= paper1
    paper2 = set(table2["paper"])
    assert {v for row in TABLE2_PUBLISHED.values() for v in row.values()} <= paper2


def test_bad_out_dir():
    with pytest.raises(TypeError, match="`out_dir`"):
        reproduce.run(3, progress=False)


def test_cli_end_to_end_quiet(tmp_path, capsys, monkeypatch):
    """``python -m omnitrack reproduce --out DIR --quiet`` writes the files and prints nothing."""
    import matplotlib

    monkeypatch.setattr(reproduce, "ANIMATION_FRAMES", 2)   # the CLI's default, kept short here
    from omnitrack.cli import main

    backend = matplotlib.get_backend()
    out = tmp_path / "cli"
    status = main(["reproduce", "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert captured.out == "" and captured.err == ""
    assert set(FIGURE_FILES) | set(ANIMATION_FILES) <= set(os.listdir(out))
    assert matplotlib.get_backend() == backend


def test_reproduce_into_a_device_is_refused(capsys, monkeypatch):
    """``reproduce --out /dev/null``: no directory, refused in one line before any simulation (the
    set-ups are watched). Before, os.makedirs failed with the bare "[Errno 17] File exists"."""
    from omnitrack.book import figure_runs

    monkeypatch.setattr(figure_runs, "figure_simulations", lambda *a, **k: pytest.fail("the runs started"))
    from omnitrack.cli import main

    code = main(["reproduce", "--out", "/dev/null", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 1 and out == ""
    assert err.splitlines() == ["omnitrack: error: cannot write --out '/dev/null': it is a character device, "
                                "expected a directory"]
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)

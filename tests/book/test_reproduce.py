"""Tests of ``omnitrack.book.export.run`` and ``python -m omnitrack reproduce``.

The run is done once per module into a temporary directory; every expected file must exist, be
non-empty and open (PNG with matplotlib, SVG as XML); the tables must carry the paper's values
(omnitrack.book.paper.TABLE1_PUBLISHED, TABLE2_PUBLISHED) beside ours.
"""
import contextlib
import io
import os
import xml.etree.ElementTree as ET

import pytest

from omnitrack.book import export as reproduce
from omnitrack.book.paper import TABLE1_PUBLISHED, TABLE2_PUBLISHED

FIGURE_FILES = [name for n in reproduce.FIGURE_NUMBERS for name in reproduce.figure_filenames(n)]


@pytest.fixture(scope="module")
def output(tmp_path_factory):
    """Run the reproduction once (progress on, captured) and return (dir, paths, stderr)."""
    out = tmp_path_factory.mktemp("repro")
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        paths = reproduce.run(str(out), progress=True)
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


def test_cli_end_to_end_quiet(tmp_path, capsys):
    """``python -m omnitrack reproduce --out DIR --quiet`` writes the files and prints nothing."""
    import matplotlib

    from omnitrack.cli import main

    backend = matplotlib.get_backend()
    out = tmp_path / "cli"
    status = main(["reproduce", "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert captured.out == "" and captured.err == ""
    assert set(FIGURE_FILES) <= set(os.listdir(out))
    assert matplotlib.get_backend() == backend

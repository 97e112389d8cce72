"""The stored chapters as a reader gets them: what is shown, and what stays out of sight.

These read the executed notebooks under ``book/`` (the files the book is built from and nbval
checks); the browser test checks the built HTML the same way.
"""
import json
from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parents[2] / "book"
CHAPTERS = [BOOK / "index.ipynb", *sorted(BOOK.glob("[0-9][0-9]_*.ipynb"))]  # the landing page too
HIDDEN_INPUT = {"remove-cell", "remove-input", "hide-input", "remove_cell"}
HIDDEN_OUTPUT = {"remove-cell", "remove-output", "hide-output", "remove_cell"}
LONGEST_LINE = 100


def cells(path):
    return json.loads(path.read_text(encoding="utf-8"))["cells"]


def tags(cell):
    return set(cell.get("metadata", {}).get("tags", []))


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.stem)
def test_visible_code_is_at_most_100_characters_a_line(path):
    """Code a reader sees fits the page: no visible code cell has a line over 100 characters."""
    long = [(i, line) for i, cell in enumerate(cells(path)) if cell["cell_type"] == "code"
            and not (tags(cell) & HIDDEN_INPUT)
            for line in "".join(cell["source"]).splitlines() if len(line) > LONGEST_LINE]
    assert not long, f"{path.name}: " + "; ".join(f"cell {i}: {line[:60]}... ({len(line)} chars)" for i, line in long[:5])


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.stem)
def test_no_visible_output_is_a_raw_repr(path):
    """No output a reader sees is a bare Python list, dict or tuple repr or a "holds: ..." line
    (an output with an HTML or Markdown form is shown in that form)."""
    raw = []
    for i, cell in enumerate(cells(path)):
        if cell["cell_type"] != "code" or tags(cell) & HIDDEN_OUTPUT:
            continue
        for out in cell.get("outputs", []):
            data = out.get("data", {})
            if "text/html" in data or "text/markdown" in data or "image/png" in data:
                continue
            text = "".join(data.get("text/plain", out.get("text", ""))).lstrip()
            if text[:1] in "[{(" and text or text.startswith("holds"):
                raw.append((i, text[:60]))
    assert not raw, f"{path.name}: " + "; ".join(f"cell {i}: {t!r}" for i, t in raw[:5])


@pytest.mark.parametrize("path", CHAPTERS, ids=lambda p: p.stem)
def test_every_code_cell_is_stored_executed(path):
    """nbval compares stored outputs: a cell stored unexecuted would be checked against nothing."""
    unrun = [i for i, cell in enumerate(cells(path)) if cell["cell_type"] == "code"
             and "".join(cell["source"]).strip() and cell.get("execution_count") is None]
    assert not unrun, f"{path.name}: cells {unrun} are stored unexecuted"

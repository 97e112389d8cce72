"""The book's display helpers: what a reader sees of a table, a check and a glued number."""
import math

import pandas as pd
import pytest

from omnitrack.book.checks import CheckFailed, check
from omnitrack.book.display import glue_text, significant, table, verified


@pytest.mark.parametrize(("value", "digits", "text"), [
    (5.41881, 3, "5.42"), (0.26859, 2, "0.27"), (179.3297, 4, "179.3"), (9.996, 3, "10.0"),
    (0.0099996, 3, "0.0100"), (-0.2712, 2, "-0.27"), (12562.3, 3, "12562"), (2.5e-13, 2, "2.5e-13"),
    (3, 5, "3"), (0.0, 2, "0"), (math.inf, 3, "∞"), (-math.inf, 3, "−∞"), (math.nan, 3, "–"),
])
def test_significant(value, digits, text):
    assert significant(value, digits) == text


def test_table_headers_digits_booleans_and_no_index():
    frame = pd.DataFrame({"quantity": ["ISI", "RMSE(e')"], "ours_difference": [-0.27123, 3.7189],
                          "ours_bounded_lower": [True, False]})
    styler = table(frame, {"quantity": "Index", "ours_difference": "Difference (%)",
                           "ours_bounded_lower": "Bounded lower"}, digits={"ours_difference": 2})
    assert styler.data.to_dict("list") == {"Index": ["ISI", "RMSE(e')"],
                                           "Difference (%)": ["-0.27", "3.7"],
                                           "Bounded lower": ["Yes", "No"]}
    html = styler.to_html()
    assert "row_heading" not in html and ">True<" not in html
    assert "Difference (%)" in html


def test_table_keeps_long_text_whole():
    long = "a claim whose wording runs on well past the fifty characters pandas shows by default"
    html = table(pd.DataFrame({"claim": [long]})).to_html()
    assert long in html and "..." not in html


def test_table_html_is_the_same_on_every_run_and_ignores_numbers():
    first = table(pd.DataFrame({"name": ["a"], "x": [1.0]})).to_html()
    assert first == table(pd.DataFrame({"name": ["a"], "x": [1.0]})).to_html()
    other = table(pd.DataFrame({"name": ["a"], "x": [1.00001]}), digits=7).to_html()
    assert first.split("<thead>")[0] == other.split("<thead>")[0]


def test_table_decimals_and_selection_order():
    frame = pd.DataFrame({"a": [1.23456], "b": [2.0], "c": ["dropped"]})
    styler = table(frame, {"b": "B", "a": "A"}, decimals={"a": 1})
    assert list(styler.data.columns) == ["B", "A"]
    assert styler.data.iloc[0].tolist() == ["2.000", "1.2"]


def test_verified_lists_the_names_of_checks_that_held():
    rows = [check("the error shrinks", True), check("it enters the band", 1 < 2)]
    assert verified(rows).data["Verified"].tolist() == ["the error shrinks", "it enters the band"]
    with pytest.raises(CheckFailed):
        verified([check("this does not hold", False)])


def test_glue_text_outside_a_notebook_only_formats():
    assert glue_text("x", 0.06051, ".2f") == "0.06"
    assert glue_text("y", 179.33, ".0f") == "179"

"""Tables and numbers as the book's reader sees them.

The chapters compute with pandas frames whose columns have programmers' names (``ours_bounded``,
``t_settle``) and hold floats at full precision and booleans. :func:`table` turns such a frame into
a rendered table: human headers with units, no index column, a fixed number of significant digits
per column, ``Yes``/``No`` for booleans, and no truncated cells. :func:`verified` renders the
checks a section ran as a "what was verified" table, and :func:`glue_text` hands a computed
number to the prose (myst-nb's ``{glue:text}`` role), so that no number is typed twice.

The HTML of a table is the same on every run (its element id is derived from the headers, not
drawn at random), so the stored chapters compare exactly under nbval.

Examples
--------
>>> import pandas as pd
>>> frame = pd.DataFrame({"quantity": ["ISI", "RMSE(e)"], "ours": [8673578.71, 26.509234],
...                       "lower": [True, False]})
>>> styler = table(frame, columns={"quantity": "Index", "ours": "Ours", "lower": "Bounded lower"},
...                digits=4)
>>> styler.data.to_dict("list")
{'Index': ['ISI', 'RMSE(e)'], 'Ours': ['8673579', '26.51'], 'Bounded lower': ['Yes', 'No']}
>>> "<th" in styler.to_html() and ">0<" not in styler.to_html()
True
"""
from __future__ import annotations

import hashlib
import math
import numbers
from collections.abc import Iterable, Mapping

import pandas as pd
from pandas.io.formats.style import Styler

__all__ = ["significant", "table", "verified", "glue_text"]


def significant(value, digits: int = 4) -> str:
    """``value`` written with ``digits`` significant digits, in positional notation.

    Integers and the integer part of large numbers are written in full (no digit is replaced by
    a zero); numbers below 1e-4 or from 1e9 up are written in scientific notation. ``nan`` is
    written as an en dash and infinities as ``∞``.

    Parameters
    ----------
    value : float or int
    digits : int
        Significant digits, at least 1.

    Returns
    -------
    str

    Examples
    --------
    >>> significant(5.41881, 3), significant(128.0975, 3), significant(0.000169, 2)
    ('5.42', '128', '0.00017')
    >>> significant(20766275.56, 4), significant(3.2e-12, 2), significant(float("inf"))
    ('20766276', '3.2e-12', '∞')
    >>> significant(0.0, 3), significant(7, 3), significant(float("nan"))
    ('0', '7', '–')
    """
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        return str(int(value))
    value = float(value)
    if math.isnan(value):
        return "–"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    if value == 0:
        return "0"
    exponent = math.floor(math.log10(abs(value)))
    if exponent < -4 or exponent >= 9:
        return f"{value:.{max(digits - 1, 0)}e}"
    if exponent >= digits - 1:
        return f"{value:.0f}"
    # round first: 9.996 at 3 digits is 10.0, whose exponent is one more
    rounded = float(f"{value:.{max(digits - 1, 0)}e}")
    exponent = math.floor(math.log10(abs(rounded))) if rounded else exponent
    return f"{rounded:.{max(digits - 1 - exponent, 0)}f}"


def _cell(value, digits: int) -> str:
    if isinstance(value, (bool,)) or type(value).__name__ == "bool_":
        return "Yes" if value else "No"
    if isinstance(value, numbers.Number):
        return significant(value, digits)
    if value is None:
        return "–"
    return str(value)


def table(frame: pd.DataFrame, columns: Mapping[str, str] | None = None,
          digits: int | Mapping[str, int] = 4, *, decimals: Mapping[str, int] | None = None):
    """A frame rendered for the reader: human headers, no index, fixed digits, no truncation.

    Parameters
    ----------
    frame : pandas.DataFrame
        The data; its index is dropped (move anything the reader needs into a column first,
        e.g. with ``frame.reset_index()``).
    columns : mapping of str to str, optional
        ``{column: header}``: the columns to show, in this order, and their headers (with units,
        e.g. ``"Final error (m)"``). All columns, under their own names, if omitted.
    digits : int or mapping of str to int
        Significant digits of the numbers (see :func:`significant`), for every column or per
        column (by the frame's column name; columns not named get 4).
    decimals : mapping of str to int, optional
        ``{column: n}``: write these columns with exactly ``n`` decimals instead.

    Returns
    -------
    pandas.io.formats.style.Styler
        The cells as text (booleans as ``Yes``/``No``), index hidden; it renders as HTML in
        the notebook and the book, and its ``data`` holds the text of each cell.

    Examples
    --------
    >>> import pandas as pd
    >>> f = pd.DataFrame({"dt": [1.0, 0.1], "isi": [7.3612, 10.7719]})
    >>> table(f, {"dt": "Step (s)", "isi": "ISI"}, {"dt": 1}, decimals={"isi": 2}).data.to_dict("list")
    {'Step (s)': ['1', '0.1'], 'ISI': ['7.36', '10.77']}
    """
    columns = dict(columns) if columns is not None else {c: str(c) for c in frame.columns}
    decimals = dict(decimals or {})
    shown = {}
    for name, header in columns.items():
        values = frame[name].tolist()
        if name in decimals:
            shown[header] = [_cell(v, 0) if not isinstance(v, float) or not math.isfinite(v)
                             else f"{v:.{decimals[name]}f}" for v in values]
        else:
            n = digits.get(name, 4) if isinstance(digits, Mapping) else digits
            shown[header] = [_cell(v, n) for v in values]
    text = pd.DataFrame(shown, index=range(len(frame)))
    # the id depends on the headers and the text columns only, not on numbers that may vary
    words = [list(text.columns)] + [shown[columns[c]] for c in columns
                                    if frame[c].dtype == object]
    uuid = hashlib.md5(repr(words).encode()).hexdigest()[:8]
    return Styler(text, uuid=uuid, cell_ids=False).hide(axis="index")


def verified(checks: Iterable, header: str = "Verified") -> object:
    """The checks of a section as a one-column table, one check per row.

    Parameters
    ----------
    checks : iterable of omnitrack.book.checks.Check
        Checks that held (a check that does not hold raises before it can be listed).
    header : str
        The column's header.

    Returns
    -------
    pandas.io.formats.style.Styler

    Examples
    --------
    >>> from omnitrack.book.checks import check
    >>> verified([check("the error shrinks", True)]).data.to_dict("list")
    {'Verified': ['the error shrinks']}
    """
    names = [c.name for c in checks]
    return table(pd.DataFrame({header: names}))


def plain(value: float, digits: int = 3) -> str:
    """``value`` to ``digits`` significant digits in plain notation, thousands separated: what prose
    shows where a format like ``.3g`` would print an exponent.

    Examples
    --------
    >>> plain(78414.47), plain(93.25), plain(0.0123)
    ('78,400', '93.2', '0.0123')
    """
    rounded = float(f"{value:.{digits}g}")
    if abs(rounded) >= 10 ** (digits - 1):
        return f"{rounded:,.0f}"
    return f"{rounded:.{digits}g}"


def glue_text(name: str, value, fmt: str = "") -> str:
    """Format ``value`` and hand the text to the prose as ``{glue:text}`name```; return the text.

    The text is glued without being displayed (myst-nb's ``glue(..., display=False)``), so the
    cell that computes it can be removed from the HTML. Outside a notebook nothing is glued.
    Assign the returned text (or end the cell with another statement): nbval does not honour a
    trailing semicolon, so a bare call on a cell's last line would add an output under nbval.

    Parameters
    ----------
    name : str
        The key the markdown names.
    value : object
        The computed value.
    fmt : str
        A format specification (``".2f"``, ``".3g"``, ``"+.1f"``), applied with :func:`format`.

    Returns
    -------
    str

    Examples
    --------
    >>> glue_text("final_error", 5.41881, ".2f")
    '5.42'
    """
    text = format(value, fmt)
    try:
        from IPython import get_ipython
    except ImportError:  # pragma: no cover - IPython comes with the book extra
        return text
    if get_ipython() is not None:
        from myst_nb import glue

        glue(name, text, display=False)
    return text

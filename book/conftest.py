"""How nbval compares the chapters' outputs: exactly, except where a cell's tags set a tolerance.

Most outputs are printed to digits that do not depend on the CPU (bounds for residuals, rounding
of values away from a rounding edge), and nbval compares them as text, after the regular
expressions of ``tests/nbval_sanitize.cfg``. A few cells show numbers whose last printed digit
is decided by rounding in the floating-point kernels, because the quantity itself is that
sensitive: the index of an adaptive integration at scipy's default tolerances, where one more
or one fewer rejected step moves the result, or a statistic over runs that end near a threshold.
For those cells the tolerance is part of the cell, as tags:

- ``nbval-rtol-R``: two numbers agree if they differ by at most ``R`` times the stored one;
- ``nbval-atol-A``: ... or by at most ``A``.

Integers written without a decimal point or exponent (counts of runs, table sizes) are compared
exactly even in a tagged cell.

With either tag, each output text (plain text, HTML, LaTeX, stream) is split into its numbers and
the text between them. The text between must match exactly and the numbers must agree within the
tolerance; a number that does not agree is left as computed, so nbval reports the difference as
usual. A cell without these tags is compared exactly.

>>> _tolerance(["remove-input", "nbval-rtol-0.05", "nbval-atol-0.01"])
(0.05, 0.01)
>>> _tolerance(["remove-input"]) is None
True
>>> _agree("<td>0.070</td> and 12", "<td>0.075</td> and 12", 0.0, 0.01)
'<td>0.075</td> and 12'
>>> _agree("<td>0.090</td>", "<td>0.075</td>", 0.0, 0.01)
'<td>0.090</td>'
>>> _agree("49 runs", "50 runs", 0.1, 0.0)
'49 runs'
"""
from __future__ import annotations

import re

_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
_INTEGER = re.compile(r"[-+]?\d+")
_TAG = re.compile(r"nbval-(rtol|atol)-([0-9.eE+-]+)$")


def _tolerance(tags):
    """``(rtol, atol)`` from a cell's tags, or None when the cell is compared exactly."""
    found = {}
    for tag in tags or ():
        match = _TAG.match(tag)
        if match:
            found[match.group(1)] = float(match.group(2))
    if not found:
        return None
    return found.get("rtol", 0.0), found.get("atol", 0.0)


def _agree(test: str, ref: str, rtol: float, atol: float) -> str:
    """``test`` with each number replaced by ``ref``'s where the two agree within the tolerance."""
    test_parts, ref_parts = _NUMBER.split(test), _NUMBER.split(ref)
    test_numbers, ref_numbers = _NUMBER.findall(test), _NUMBER.findall(ref)
    if test_parts != ref_parts or len(test_numbers) != len(ref_numbers):
        return test
    merged = []
    for a, b in zip(test_numbers, ref_numbers):
        if _INTEGER.fullmatch(a) and _INTEGER.fullmatch(b):
            close = a == b
        else:
            close = abs(float(a) - float(b)) <= atol + rtol * abs(float(b))
        merged.append(b if close else a)
    out = [test_parts[0]]
    for number, text in zip(merged, test_parts[1:]):
        out += [number, text]
    return "".join(out)


def _text_fields(output):
    """Yield ``(container, key)`` for each text field of a notebook output."""
    if "text" in output:
        yield output, "text"
    for key, value in output.get("data", {}).items():
        if isinstance(value, str) and (key.startswith("text/") or key == "application/json"):
            yield output["data"], key


def _join(value):
    return "".join(value) if isinstance(value, list) else value


def pytest_runtest_setup(item):
    """Give a tagged nbval cell its tolerance (items of other kinds are left alone)."""
    cell = getattr(item, "cell", None)
    if cell is None or not hasattr(item, "compare_outputs"):
        return
    tolerance = _tolerance(cell.get("metadata", {}).get("tags"))
    if tolerance is None:
        return
    exact = item.compare_outputs

    def compare_outputs(test, ref, skip_compare=None):
        # Pair outputs of the same type in order (nbval itself compares per output key, in order).
        refs = {}
        for output in ref:
            for container, key in _text_fields(output):
                refs.setdefault(key, []).append(_join(container[key]))
        seen = {}
        for output in test:
            for container, key in _text_fields(output):
                i = seen.get(key, 0)
                seen[key] = i + 1
                if i < len(refs.get(key, ())):
                    container[key] = _agree(_join(container[key]), refs[key][i], *tolerance)
        return exact(test, ref, skip_compare)

    item.compare_outputs = compare_outputs

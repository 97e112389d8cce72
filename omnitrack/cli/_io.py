"""The command line's files: the CSV inputs read and checked, the CSV outputs written, JSON values.

:func:`read_table` reads a CSV input (the initial states of ``batch``, a sampled reference) with a
header of known columns, and names the row, line and column of any bad value. An output is first
checked and prepared (:func:`check_output`, before any simulation), then written whole or not at
all (:func:`write_csv`, through :class:`omnitrack.cli.files.AtomicFile`); numbers are written in
full precision (:func:`cell`). :func:`json_safe` turns a record into values ``json.dumps`` takes.
"""
from __future__ import annotations

import csv
import math
import os
from typing import Sequence

import numpy as np

from . import files
from ._errors import OutputError, UsageError, one_line


def read_table(path: str, columns: tuple, label: str, row_name: str = "sample", bound: float | None = None):
    """Read a CSV file with a header naming exactly ``columns`` (in any order) into an array.

    Returns the array (one row per data row, the columns in the order of ``columns``) and the
    file's line number of each row. Every problem is a :class:`UsageError` that starts with
    ``label`` (the option and the file) and names the row and column at fault; ``row_name`` says
    what one row is (``"run"``, ``"sample"``) in the message for an empty file. Empty lines are
    skipped; ``bound`` (if given) is the largest magnitude a value may have.
    """
    try:
        with open(path, newline="", encoding="utf-8-sig") as handle:
            reader = csv.reader(handle, strict=True)
            order, names = _header_order(next(reader, None), columns, label, row_name)
            rows, lines = [], []
            for fields in reader:
                if not fields:
                    continue
                where = f"{label} row {len(rows) + 1} (line {reader.line_num})"
                rows.append(_row_values(fields, columns, order, names, where, bound))
                lines.append(reader.line_num)
    except OSError as exc:
        raise UsageError(f"{label} cannot be read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise UsageError(f"{label} is not a text (UTF-8) CSV file") from None
    except csv.Error as exc:
        raise UsageError(f"{label} is not a valid CSV file: {exc}") from None
    if not rows:
        raise UsageError(f"{label} has a header but no rows")
    return np.array(rows, dtype=float), lines


def _header_order(header, columns: tuple, label: str, row_name: str):
    """The position in the file of each of ``columns``, and the header's names; checks the header."""
    expected = ",".join(columns)
    if header is None:
        raise UsageError(f"{label} is empty; expected a header row {expected} and one row per {row_name}")
    names = [name.strip() for name in header]
    for name in names:
        if names.count(name) > 1:
            raise UsageError(f"{label} has the column {name!r} twice; expected the columns {expected}")
    unknown = [name for name in names if name not in columns]
    if unknown:
        raise UsageError(f"{label} has the unknown column {unknown[0]!r}; expected the columns {expected}")
    missing = [name for name in columns if name not in names]
    if missing:
        raise UsageError(f"{label} lacks the column {missing[0]!r}; expected the columns {expected}")
    return [names.index(name) for name in columns], names


def _row_values(fields: list, columns: tuple, order: list, names: list, where: str, bound: float | None) -> list:
    """The checked numbers of one data row, in the order of ``columns``; ``where`` names the row."""
    if len(fields) != len(names):
        raise UsageError(f"{where} has {len(fields)} fields; expected {len(names)}, one per column of "
                         f"the header {','.join(names)}")
    values = []
    for name, index in zip(columns, order):
        text = fields[index].strip()
        try:
            value = float(text)
        except ValueError:
            raise UsageError(f"{where}, column {name}: expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise UsageError(f"{where}, column {name}: expected a finite number, got {text!r}")
        if bound is not None and abs(value) > bound:
            raise UsageError(f"{where}, column {name}: must lie within +-{bound:g} (the simulator's "
                             f"blow-up bound), got {text!r}")
        values.append(value)
    return values


def unchanged(target: files.AtomicFile) -> str:
    """What became of the file a failed or interrupted write of ``target`` would have replaced."""
    return "the previous file is unchanged" if target.existed else "no file was created"


def check_output(path: str, option: str, inputs: Sequence[str] = ()) -> files.AtomicFile:
    """Refuse, before any work, an output file that cannot be created or overwritten.

    Raises :class:`UsageError` for an output that is one of the ``inputs`` files, and
    :class:`OutputError` (status 1) for a path that is a directory or another file that is not
    a regular one (a device such as ``/dev/full``, a FIFO), in a directory that does not exist or
    takes no new file, or an existing file that is not writable. The proof that the directory takes
    the file is the file itself: the returned :class:`omnitrack.cli.files.AtomicFile` has created
    its hidden temporary file ``.NAME.XXXXXXXX.tmp`` beside the target, into which the output is
    later written (:func:`write_csv`); the caller discards it if the command ends otherwise.
    """
    for source in inputs:
        if os.path.exists(path) and os.path.exists(source) and os.path.samefile(path, source):
            raise UsageError(f"{option} {path!r} is an input file of this command; write the output elsewhere")
    if path == "" or path.endswith(("/", os.sep)) or os.path.isdir(path):
        raise OutputError(f"cannot write {option} {path!r}: it is a directory, expected a file name")
    directory = os.path.dirname(path) or "."
    if not os.path.isdir(directory):
        raise OutputError(f"cannot write {option} {path!r}: the directory {directory!r} does not exist")
    try:
        files.check_target(path, option)
    except OSError as exc:  # not a regular file, not writable, or a path that cannot be looked up
        raise OutputError(one_line(exc) if exc.strerror is None
                          else f"cannot write {option} {path!r}: {exc.strerror}") from None
    target = files.AtomicFile(path, "w", newline="", encoding="utf-8", label=option)
    try:
        target.prepare()
    except OSError as exc:
        if exc.strerror is None:
            raise OutputError(one_line(exc)) from None
        where = os.path.dirname(os.path.realpath(path)) if os.path.islink(path) else directory
        previous = "the previous file is unchanged" if os.path.exists(path) else "no file was created"
        raise OutputError(f"cannot write {option} {path!r}: no file can be created in the directory {where!r} "
                          f"({exc.strerror}); {previous}") from None
    return target


def cell(value) -> str:
    """A number as a CSV cell: the shortest text that reads back as the same float.

    >>> cell(0.1), cell(2), cell(float("inf"))
    ('0.1', '2.0', 'inf')
    """
    return repr(float(value))


def write_csv(target: files.AtomicFile, header: Sequence[str], rows) -> None:
    """Write the CSV file into the prepared ``target`` and put it in place (all or nothing)."""
    try:
        with target as handle:
            writer = csv.writer(handle, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(rows)
    except files.TargetError as exc:
        raise OutputError(f"{one_line(exc)}; {target.label} not written") from None
    except OSError as exc:
        raise OutputError(f"cannot write {target.name}: {exc.strerror or one_line(exc)}; "
                          f"{unchanged(target)}") from None


def json_safe(value):
    """``value`` with numpy scalars/arrays as Python numbers/lists and non-finite floats as None.

    >>> json_safe({"e": np.array([1.5, np.inf]), "n": np.int64(3), "t": None})
    {'e': [1.5, None], 'n': 3, 't': None}
    """
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, (str, bytes)):
        return json_safe(value.tolist())
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return str(value)

"""``--reference SPEC``: the reference trajectory of a run, and its record for the JSON output.

``paper`` is the ellipse (4.2); ``ellipse=CX,CY,AX,AY,PSI0,RATE[,FREQ]`` another ellipse
(:meth:`omnitrack.reference.HarmonicReference.ellipse`); ``csv=FILE`` the quintic spline of
positions sampled at uniformly spaced times (:meth:`omnitrack.reference.SampledReference.from_samples`),
which must start at 0 and reach ``--t-final``. The reference module is imported only when a run
needs it.
"""
from __future__ import annotations

import dataclasses
import math

from ._errors import UsageError, one_line
from ._io import read_table

# The columns of a sampled reference's CSV file.
_REFERENCE_COLUMNS = ("t", "q1", "q2", "q3")


def reference_inputs(args, t_final: float):
    """The reference of ``--reference`` and its record for the JSON output."""
    from ..reference import HarmonicReference

    spec = "paper" if args.reference is None else args.reference.strip()
    kind, sep, value = spec.partition("=")
    kind = kind.strip()
    if spec == "paper":
        reference = HarmonicReference.paper()
    elif kind == "ellipse" and sep:
        reference = _ellipse_reference(value, spec)
    elif kind == "csv" and sep:
        return _sampled_reference(value.strip(), t_final)
    else:
        raise UsageError(f"--reference must be paper, ellipse=CX,CY,AX,AY,PSI0,RATE[,FREQ] or csv=FILE, "
                         f"got {args.reference!r}")
    return reference, dict({"spec": spec}, **dataclasses.asdict(reference))


def _ellipse_reference(text: str, spec: str):
    """The ellipse of ``ellipse=CX,CY,AX,AY,PSI0,RATE[,FREQ]`` (``text`` is what follows ``=``)."""
    from ..reference import HarmonicReference

    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) not in (6, 7):
        raise UsageError(f"--reference ellipse= takes six or seven comma-separated numbers "
                         f"CX,CY,AX,AY,PSI0,RATE[,FREQ], got {spec!r}")
    if not all(math.isfinite(v) for v in values):
        raise UsageError(f"--reference ellipse= numbers must be finite, got {spec!r}")
    if len(values) == 7 and not values[6] > 0:
        raise UsageError(f"--reference ellipse= FREQ must be positive (rad/s), got {values[6]!r}")
    cx, cy, ax, ay, psi0, rate, *freq = values
    return HarmonicReference.ellipse(center=(cx, cy), semi_axes=(ax, ay), angle0=psi0, angular_rate=rate,
                                     frequency=freq[0] if freq else 1.0)


def _sampled_reference(path: str, t_final: float):
    """The reference of ``--reference csv=FILE`` (checked to cover ``[0, t_final]``) and its record."""
    from ..reference import SampledReference

    label = f"--reference csv={path}"
    if path == "":
        raise UsageError("--reference csv= needs a file name: csv=FILE with the columns t,q1,q2,q3")
    table, _ = read_table(path, _REFERENCE_COLUMNS, label)
    t, q = table[:, 0], table[:, 1:]
    if t.size < 6:
        raise UsageError(f"{label} has {t.size} rows; a sampled reference needs at least 6")
    if t[0] != 0.0:
        raise UsageError(f"{label}: column t must start at 0 (the start of the run), got {t[0]!r}")
    try:
        reference = SampledReference.from_samples(t, q)
    except (TypeError, ValueError) as exc:
        message = one_line(str(exc)).replace("`t`", "column t").replace("`q`", "columns q1,q2,q3")
        raise UsageError(f"{label}: {message}") from None
    end = reference.span[1]
    if t_final > end:
        raise UsageError(f"--t-final {t_final!r} goes beyond the end of {label}, whose samples end at "
                         f"t = {end!r} s; give samples up to at least T")
    return reference, {"spec": f"csv={path}", "file": path, "samples": int(t.size),
                       "step": reference.step, "span": list(reference.span)}


def input_files(inputs: dict) -> list:
    """The files the run's options read (a sampled reference's), which no output may overwrite."""
    record = inputs["reference_record"]
    return [record["file"]] if "file" in record else []

"""What the result types of ``simulation.py`` and ``digital.py`` share: the run statuses' texts, value
semantics (equality field by field, NaN equal to NaN), the summary the CLI prints, and pandas on demand."""
from __future__ import annotations

import dataclasses

import numpy as np

from ._layout import BLOWUP, LAW_OUTPUT, MAX_STEPS, NONFINITE, STEP_TOO_SMALL

#: What each failure status of a run means (``_layout``: every status but OK).
STATUS_TEXT = {
    STEP_TOO_SMALL: "the step size fell below 10 ulp of t (the solution varies too fast to follow)",
    NONFINITE: "the state became non-finite (NaN or inf)",
    BLOWUP: "the state exceeded the blow-up bound `blowup` in magnitude",
    MAX_STEPS: "the step limit `max_steps` was reached",
    LAW_OUTPUT: "the control law returned non-finite inputs (NaN or inf)",
}


def pandas_for(method: str):
    """pandas, which ``to_frame`` needs and the core does not depend on."""
    try:
        import pandas
    except ModuleNotFoundError:
        raise ModuleNotFoundError(f"`{method}` needs pandas (pip install pandas, or omnitrack[book]).") from None
    return pandas


def summary(result, **extra) -> dict:
    """The final values and indices of a run (a :class:`SimulationResult` or a sampled run) as plain
    Python numbers, in the order the CLI prints them, with ``extra`` after the indices."""
    head = {
        "controller": result.controller.describe(),
        "t_final": result.t_final,
        "q_final": result.q_final.tolist(), "dq_final": result.dq_final.tolist(),
        "e_final": result.e_final.tolist(), "de_final": result.de_final.tolist(),
        "isi": result.isi, "rmse_e": result.rmse_e, "rmse_de": result.rmse_de,
    }
    keys = [k for k in extra if k in ("isi_feedforward", "isi_stabilizing")]
    head.update({k: extra.pop(k) for k in keys})
    head.update({
        "t_settle": result.t_settle if np.isfinite(result.t_settle) else None,
        "settle_tol": result.settle_tol,
        "h": result.params.h,
        "input_limit": result.input_limit if np.isfinite(result.input_limit) else None,
    })
    head.update(extra)
    return head


def same(a, b) -> bool:
    """Whether two values of a result are the same: arrays of one shape and dtype, element by element
    (NaN equal to NaN), floats likewise, sequences and dicts item by item, anything else by ``==``."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape
                and a.dtype == b.dtype and bool(np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return type(a) is type(b) and len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(same(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    return bool(a == b)


class Value:
    """Results are values: equal when every field is the same (:func:`same`), and pickled whole."""

    __hash__ = None  # they hold arrays

    def __eq__(self, other):
        if type(other) is not type(self):
            return NotImplemented
        return all(same(getattr(self, f.name), getattr(other, f.name)) for f in dataclasses.fields(self)
                   if f.compare)

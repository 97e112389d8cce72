"""The Figure class every plotting helper returns (a matplotlib Figure that shows itself inline),
and the small helpers the plotting modules share.

A bare :class:`matplotlib.figure.Figure` built without pyplot renders in IPython only as text until
pyplot has created a figure in the kernel. :class:`InlineFigure` renders itself as PNG, and keeps
the usual ``<Figure size ...>`` text so that the nbval sanitizer treats it like any figure. The
helpers build figures without pyplot state, so they also work in scripts
(:func:`omnitrack.book.export.run` saves them with ``savefig``).
"""
from __future__ import annotations

import io
from typing import Mapping

from matplotlib.figure import Figure

from . import style as _style

_style.apply()

__all__ = ["InlineFigure", "new_figure", "nonempty_mapping"]

#: Resolution of the inline PNG.
INLINE_DPI = 100


class InlineFigure(Figure):
    """A :class:`matplotlib.figure.Figure` that renders itself as PNG in IPython."""

    def __repr__(self) -> str:
        return super().__repr__().replace(type(self).__name__, "Figure", 1)

    def _repr_png_(self) -> bytes:
        buffer = io.BytesIO()
        self.savefig(buffer, format="png", dpi=INLINE_DPI, bbox_inches="tight")
        return buffer.getvalue()


def new_figure(figsize, title=None) -> InlineFigure:
    """An :class:`InlineFigure` with constrained layout and, if given, a title."""
    fig = InlineFigure(figsize=figsize, layout="constrained")
    if title:
        fig.suptitle(title)
    return fig


def nonempty_mapping(value, name: str, what: str = "labels to data"):
    """``value`` itself if it is a non-empty mapping; otherwise a TypeError naming ``name``."""
    if not isinstance(value, Mapping) or not value:
        raise TypeError(f"`{name}` must be a non-empty mapping of {what}, got {type(value).__name__}.")
    return value

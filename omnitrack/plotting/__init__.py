"""Plotting helpers for the book (imports matplotlib; ``import omnitrack`` does not).

One module per part of the book: ``robot`` (the schematic), ``theory`` (model and proofs),
``results`` (the paper's figures 2-12).
"""
from .results import *  # noqa: F401,F403
from .robot import *  # noqa: F401,F403
from .theory import *  # noqa: F401,F403
from .results import __all__ as _results_all
from .robot import __all__ as _robot_all
from .theory import __all__ as _theory_all

__all__ = list(_results_all) + list(_robot_all) + list(_theory_all)

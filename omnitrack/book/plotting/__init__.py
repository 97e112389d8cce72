"""Plotting helpers for the book (imports matplotlib; ``import omnitrack`` does not).

One module per part of the book: ``robot`` (the schematic), ``theory`` (model and proofs),
``results`` (the paper's figures 2-12), and for the studies beyond the paper ``atlas``
(convergence atlas, angles), ``sweeps`` (conditions, energy) and ``robustness`` (mismatch,
saturation); ``animation`` (the robot moving) and ``offline`` (animations that play with no
network) are imported on their own; ``style`` holds the one figure style all of them use, applied
on import.
"""
from . import atlas, results, robot, robustness, style, sweeps, theory

__all__ = [name for module in (results, robot, theory, atlas, sweeps, robustness)
           for name in module.__all__]
globals().update({name: getattr(module, name) for module in (results, robot, theory, atlas, sweeps,
                                                            robustness) for name in module.__all__})

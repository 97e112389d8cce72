"""Figures of the studies beyond the paper (sweeps)."""

__all__: list = []

"""Figures of the studies beyond the paper (robustness)."""

__all__: list = []

"""Figures of the studies beyond the paper (atlas)."""

__all__: list = []

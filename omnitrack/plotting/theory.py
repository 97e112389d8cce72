"""Figures of the model and proof chapters."""

__all__: list = []

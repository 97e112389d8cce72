"""The paper's figures 2-12, regenerated."""

__all__: list = []

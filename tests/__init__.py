"""The test suite: tests/core/ for the library, tests/book/ for the book layer and the chapters.

A package, so that its conftest.py and book/conftest.py (nbval's tolerance tags) import under
different names when pytest collects both.
"""

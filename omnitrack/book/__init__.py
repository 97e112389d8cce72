"""The book's backstage: everything that serves the chapters of ``book/``, over the core package.

It needs the ``book`` extra (``pip install -e .[book]``: sympy, pandas, matplotlib, ipywidgets);
``import omnitrack`` never imports it. One module per concern:

- :mod:`~omnitrack.book.paper`: the paper's set-ups and published numbers (section 4);
- :mod:`~omnitrack.book.symbolic`, :mod:`~omnitrack.book.multibody`: two derivations of the model
  (chapter "The model"); :mod:`~omnitrack.book.lyapunov`: the proof steps (the Theorem chapters);
- :mod:`~omnitrack.book.checks`, :mod:`~omnitrack.book.claims`: the chapters' checks and the
  verdict table;
- :mod:`~omnitrack.book.figure_runs`, :mod:`~omnitrack.book.reproduction`: the runs behind
  Figs 2-12, Tables 1 and 2 and the reproduction ledger; :mod:`~omnitrack.book.export` writes
  them to files (``python -m omnitrack reproduce``);
- :mod:`~omnitrack.book.explore`: live exploration in Jupyter;
- :mod:`omnitrack.book.studies`: the studies beyond the paper; :mod:`omnitrack.book.plotting`:
  the figures.
"""

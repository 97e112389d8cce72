"""The book's backstage: everything that serves the chapters of ``book/``, over the core package.

It needs the ``book`` extra (``pip install -e .[book]``: sympy, pandas, matplotlib, ipywidgets);
``import omnitrack`` never imports it. One module per concern:

- :mod:`~omnitrack.book.paper`: the paper's set-ups and published numbers (section 4);
- :mod:`~omnitrack.book.derivation`, :mod:`~omnitrack.book.multibody`: two derivations of the model
  (chapter "The model"), both deciding identities with :mod:`~omnitrack.book.trig`;
  :mod:`~omnitrack.book.lyapunov`: the proof steps (the Theorem chapters);
- :mod:`~omnitrack.book.checks`, :mod:`~omnitrack.book.claims`: the chapters' checks and the
  verdict table;
- :mod:`~omnitrack.book.figure_runs`: the runs behind Figs 2-12; :mod:`~omnitrack.book.tables`:
  Tables 1 and 2 regenerated; :mod:`~omnitrack.book.ledger`: the reproduction ledger;
  :mod:`~omnitrack.book.candidates`: its search over the readings of Table 2's set-up;
  :mod:`~omnitrack.book.export` writes the figures and tables to files (``python -m omnitrack reproduce``);
- :mod:`~omnitrack.book.explore`: live exploration in Jupyter;
- :mod:`omnitrack.book.studies`: the studies beyond the paper; :mod:`omnitrack.book.plotting`:
  the figures.
"""

"""``python -m omnitrack``: see :mod:`omnitrack.cli`."""
from .cli import main

raise SystemExit(main())

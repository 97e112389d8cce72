"""Studies beyond the paper, one module per chapter of the book's last part.

``atlas`` (global convergence), ``angles`` (angle errors beyond ±pi), ``sweeps`` (the theorems'
conditions against simulation), ``energy`` (what the ISI comparison shows), ``mismatch`` (the
displaced center of mass and unknown loads), ``saturation`` (bounded wheel inputs), ``laws`` (the
literature's baselines as compiled laws: computed torque, Paden-Panja PD+, Slotine-Li, sliding mode),
``protocol`` (those baselines and the paper's controllers under one bound, one set of starts and one
gain rule, with robustness runs), ``units`` (the runs in physical units, and a
realistic reference), ``digital`` (the controllers sampled, with a hold and noisy poses). They are
imported explicitly (``from omnitrack.book.studies import atlas``), never by ``import omnitrack``.
"""

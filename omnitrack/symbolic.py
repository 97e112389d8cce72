"""Symbolic (sympy) forms of the robot's model, for the book's derivations and checks.

Importing this module imports sympy; ``import omnitrack`` does not.

The symbols follow the paper: ``m0, m1, r, a, d, alpha, rho0, rho1, rho3, cv`` and the derived
``m, m2, ms, Is, h``; the configuration ``q1, q2, q3`` (x, y, psi) and rates ``dq1, dq2, dq3``.
"""
from __future__ import annotations

import sympy as sp

__all__ = ["SYMBOLS", "derived_parameters", "world_frame_matrices", "substitute_parameters"]

_names = "m0 m1 r a d rho0 rho1 rho3 cv"
m0, m1, r, a, d, rho0, rho1, rho3, cv = sp.symbols(_names, positive=True)
alpha = sp.Symbol("alpha", real=True)
q1, q2, q3 = sp.symbols("q1 q2 q3", real=True)
dq1, dq2, dq3 = sp.symbols("dq1 dq2 dq3", real=True)

#: Every symbol by name.
SYMBOLS = {s.name: s for s in (m0, m1, r, a, d, rho0, rho1, rho3, cv, alpha, q1, q2, q3, dq1, dq2, dq3)}


def derived_parameters() -> dict:
    """The mass-inertia parameters of Sect. 2 as sympy expressions of the physical ones."""
    ms = m0 + 3 * m1
    m2 = 3 * m1 * rho3**2 / (2 * r**2)
    return {"ms": ms, "m2": m2, "m": ms + m2,
            "Is": m0 * (d**2 + rho0**2) + 3 * m1 * (rho1**2 + a**2) + 3 * m1 * rho3**2 * a**2 / r**2,
            "h": 3 * cv / (2 * r**2),
            "s": m0 * d * sp.sin(alpha + q3), "c": m0 * d * sp.cos(alpha + q3)}


def world_frame_matrices(angle=q3, rate=dq3) -> dict:
    """A(q3), B(q3, q3'), P(q3) of (2.6) exactly as omnitrack implements them (``omnitrack.model``)."""
    p = derived_parameters()
    s = p["s"].subs(q3, angle)
    c = p["c"].subs(q3, angle)
    m, m2, Is, h = p["m"], p["m2"], p["Is"], p["h"]
    A = sp.Matrix([[m, 0, -s], [0, m, c], [-s, c, Is]])
    B = sp.Matrix([[h, m2 * rate, -c * rate], [-m2 * rate, h, -s * rate], [0, 0, 2 * a**2 * h]])
    th = [angle + 2 * sp.pi * j / 3 for j in range(3)]
    P = sp.Matrix([[sp.sin(t) for t in th], [-sp.cos(t) for t in th], [-a, -a, -a]])
    return {"A": A, "B": B, "P": P}


def substitute_parameters(expr, params):
    """Substitute the values of a :class:`~omnitrack.parameters.RobotParameters` into a sympy expression."""
    values = {SYMBOLS[name]: getattr(params, name) for name in
              ("m0", "m1", "r", "a", "d", "rho0", "rho1", "rho3", "cv", "alpha")}
    return expr.subs(values)

r"""A second, independent derivation of the world-frame model (2.6) with ``sympy.physics.mechanics``.

Serves chapter 02 ("The model"), section "A second derivation: Kane's method in
sympy.physics.mechanics", and equations (2.6). It is a book-layer module: importing it imports
sympy, and ``import omnitrack`` does not import it.

:mod:`omnitrack.book.derivation` derives (2.6) by hand: it writes the kinetic energy, the rolling matrix
:math:`J(q_3)` and the Lagrange-d'Alembert equations itself. This module builds the same robot as a
multibody system instead, in the way pydy's tests compare a ``KanesMethod`` mass matrix with a
hand-derived one, and lets :class:`sympy.physics.mechanics.KanesMethod` do every kinematic and
dynamic step:

* frames: the world :math:`N`; the platform :math:`B`, turned by :math:`q_3` about
  :math:`N_z`; for wheel :math:`j` a frame :math:`A_j`, turned by :math:`\theta_j = 2\pi(j-1)/3`
  about :math:`B_z`, whose :math:`x` axis is the outward axle :math:`n_j`, and the wheel's own
  frame :math:`W_j`, turned by :math:`\varphi_j` about :math:`n_j` (positive counterclockwise seen
  from the tip of :math:`n_j`);
* bodies: the platform, mass :math:`m_0` at :math:`C_0 = C + d\,(\cos\alpha B_x + \sin\alpha B_y)`,
  moment of inertia :math:`m_0\rho_0^2` about the vertical through :math:`C_0`; three wheels, mass
  :math:`m_1` at :math:`C_j = C + a n_j`, central inertia :math:`m_1\rho_3^2` about the axle and
  :math:`m_1\rho_1^2` about every diameter (the vertical one, about which the platform's yaw carries
  the wheel, included); the rollers are massless;
* coordinates :math:`q_1, q_2, q_3, \varphi_1, \varphi_2, \varphi_3`, speeds
  :math:`\dot q_1, \dot q_2, \dot q_3` (independent) and :math:`\dot\varphi_1, \dot\varphi_2,
  \dot\varphi_3` (dependent);
* constraints: the contact point :math:`K_j = C_j - r e_z` of wheel :math:`j` (as a point of the
  wheel) does not slip along the drive direction :math:`\tau_j = e_z\times n_j` (the rollers let it
  slide along the axle), three nonholonomic velocity constraints

  .. math::

      v_{K_j}\cdot\tau_j = 0, \qquad j = 1, 2, 3;

* loads: between the platform and each wheel a pair of torques about the axle, the drive torque
  :math:`c_u u_j = rU_j` and the viscous friction :math:`-c_v\dot\varphi_j`, i.e. the motor law
  (2.5) :math:`M_j = c_u u_j - c_v\dot\varphi_j` acting on the wheel and :math:`-M_j` on the platform.
  Gravity and the normal forces do no work in the planar motion and are left out.

``KanesMethod`` eliminates the dependent speeds with the constraints and returns
:math:`M_K\dot u = f_K` (six rows: three dynamic, three the time derivatives of the
constraints). Solving the constraint rows for :math:`\ddot\varphi` and the constraints for
:math:`\dot\varphi` reduces the dynamic rows to (2.6),

.. math::

    A(q_3)\ddot q + B(q_3,\dot q_3)\dot q = P(q_3)U, \qquad U_j = \frac{c_u}{r}u_j,

with :math:`A` and :math:`P` the coefficients of :math:`\ddot q` and :math:`-U` and :math:`B` the
matrix that depends on :math:`q_3, \dot q_3` only (:func:`velocity_matrix`). The result is written
in the symbols of :mod:`omnitrack.book.derivation` (``q1..3, dq1..3, ddq1..3, U1..3`` and the
parameters), so it can be compared, entry by entry, with
:func:`omnitrack.book.derivation.world_frame_matrices` and
:func:`omnitrack.book.derivation.derive_world_frame`; none of the derivation functions of
:mod:`omnitrack.book.derivation` is called here, only its symbols and the exact trigonometric
normal form :func:`omnitrack.book.trig.trig_reduce`.
"""
from __future__ import annotations

import dataclasses
import functools
from types import MappingProxyType

import sympy as sp
from sympy.physics import mechanics as me

from .derivation import DERIVATION_SYMBOLS, SYMBOLS, VECTORS
from .trig import trig_reduce

__all__ = ["KaneDerivation", "kane_derivation", "velocity_matrix", "PARAMETER_ENTRIES",
           "read_off_parameters", "parameter_agreement"]

m0, m1, r, a, d, rho0, rho1, rho3, cv, alpha = (SYMBOLS[n] for n in
                                                ("m0", "m1", "r", "a", "d", "rho0", "rho1", "rho3", "cv", "alpha"))
dq1, dq2, dq3 = (SYMBOLS[n] for n in ("dq1", "dq2", "dq3"))
cu = DERIVATION_SYMBOLS["cu"]
_t = me.dynamicsymbols._t


# --------------------------------------------------------------------------------- the result
@dataclasses.dataclass(frozen=True)
class KaneDerivation:
    r"""The world-frame model (2.6) as Kane's method gives it (:func:`kane_derivation`).

    Every expression is in the symbols of :mod:`omnitrack.book.derivation` and brought to the exact
    normal form of :func:`omnitrack.book.trig.trig_reduce`.

    Attributes
    ----------
    A, B, P : sympy.ImmutableMatrix
        The matrices of :math:`A(q_3)\ddot q + B(q_3,\dot q_3)\dot q = P(q_3)U`, Eq. (2.6).
    equations : sympy.ImmutableMatrix
        The three reduced Kane equations :math:`M_K\dot u - f_K` (dynamic rows, the dependent
        speeds and their rates eliminated), in ``q3, dq, ddq, U``; they equal
        :math:`A\ddot q + B\dot q - PU`.
    rolling_constraints : sympy.ImmutableMatrix
        The three velocity constraints :math:`v_{K_j}\cdot\tau_j` given to ``KanesMethod``, in
        ``q3, dq, dphi``.
    wheel_rates : sympy.ImmutableMatrix
        :math:`J(q_3)` of :math:`\dot\varphi = J\dot q`, solved from the constraints.
    mass_matrix, forcing : sympy.ImmutableMatrix
        ``KanesMethod.mass_matrix`` (6 x 6) and ``KanesMethod.forcing`` (6 x 1) before the
        reduction, in ``q3, dq, dphi, ddq, ddphi, u`` (columns ordered ``ddq1..3, ddphi1..3``).
    wheel_spin : bool
        Whether the wheels' inertia about their axles, :math:`m_1\rho_3^2`, was included.
    """

    A: sp.ImmutableMatrix
    B: sp.ImmutableMatrix
    P: sp.ImmutableMatrix
    equations: sp.ImmutableMatrix
    rolling_constraints: sp.ImmutableMatrix
    wheel_rates: sp.ImmutableMatrix
    mass_matrix: sp.ImmutableMatrix
    forcing: sp.ImmutableMatrix
    wheel_spin: bool

    @property
    def matrices(self) -> MappingProxyType:
        """``{"A": A, "B": B, "P": P}``, keyed like :func:`omnitrack.book.derivation.world_frame_matrices`."""
        return MappingProxyType({"A": self.A, "B": self.B, "P": self.P})


# --------------------------------------------------------------------------------- the derivation
def kane_derivation(*, wheel_spin: bool = True) -> KaneDerivation:
    r"""Derive the world-frame model (2.6) with ``sympy.physics.mechanics.KanesMethod``.

    The frames, bodies, nonholonomic rolling constraints and torque pairs are those of the module
    docstring. Kane's equations :math:`F_r + F_r^* = 0` for the independent speeds
    :math:`\dot q` come as ``KanesMethod.mass_matrix`` and ``forcing``; the dependent rates
    :math:`\dot\varphi` and :math:`\ddot\varphi` are eliminated with the velocity constraints and
    their time derivatives, the voltages with :math:`c_u u_j = rU_j`, and the result is read as
    Eq. (2.6),

    .. math::

        A(q_3)\ddot q + B(q_3,\dot q_3)\dot q = P(q_3)U .

    Runs in a few seconds; the result is cached.

    Parameters
    ----------
    wheel_spin : bool, default True
        Give each wheel its inertia :math:`m_1\rho_3^2` about the axle. ``False`` drops it (a
        deliberately wrong model: it loses :math:`m_2`, the wheels' share
        :math:`3m_1\rho_3^2a^2/r^2` of :math:`I_s` and the gyroscopic terms
        :math:`\pm m_2\dot q_3` of :math:`B`), so a comparison can be seen to fail.

    Returns
    -------
    KaneDerivation

    Raises
    ------
    TypeError
        If ``wheel_spin`` is not a bool.

    Examples
    --------
    >>> kane = kane_derivation()
    >>> kane.wheel_rates[0, :]
    Matrix([[sin(q3)/r, -cos(q3)/r, -a/r]])
    >>> kane.A[0, 0]
    m0 + 3*m1 + 3*m1*rho3**2/(2*r**2)
    """
    if not isinstance(wheel_spin, bool):
        raise TypeError(f"`wheel_spin` must be a bool, got {type(wheel_spin).__name__}.")
    return _kane_derivation(wheel_spin)


@functools.cache
def _kane_derivation(wheel_spin: bool) -> KaneDerivation:
    q = me.dynamicsymbols("q1:4")                  # x, y, psi of the platform center C
    phi = me.dynamicsymbols("phi1:4")              # wheel angles about the outward axles
    qdot = me.dynamicsymbols("qdot1:4")            # independent speeds: q'
    phidot = me.dynamicsymbols("phidot1:4")        # dependent speeds: phi'
    voltages = list(VECTORS["u"])

    N = me.ReferenceFrame("N")
    B = N.orientnew("B", "Axis", (q[2], N.z))
    O = me.Point("O")
    O.set_vel(N, 0)
    C = O.locatenew("C", q[0] * N.x + q[1] * N.y)
    C.set_vel(N, C.pos_from(O).dt(N))
    C0 = C.locatenew("C0", d * (sp.cos(alpha) * B.x + sp.sin(alpha) * B.y))
    C0.v2pt_theory(C, N, B)
    # the platform only turns about the vertical: its inertia about horizontal axes never enters
    bodies = [me.RigidBody("platform", C0, B, m0, (me.inertia(B, 0, 0, m0 * rho0**2), C0))]

    axle_inertia = m1 * rho3**2 if wheel_spin else sp.S.Zero
    loads, constraints = [], []
    for j in range(3):
        A_j = B.orientnew(f"A{j + 1}", "Axis", (2 * sp.pi * j / 3, B.z))   # A_j.x: the axle n_j
        W_j = A_j.orientnew(f"W{j + 1}", "Axis", (phi[j], A_j.x))           # the wheel turns about n_j
        C_j = C.locatenew(f"C{j + 1}", a * A_j.x + r * A_j.z)
        C_j.v2pt_theory(C, N, B)
        bodies.append(me.RigidBody(f"wheel{j + 1}", C_j, W_j, m1,
                                   (me.inertia(W_j, axle_inertia, m1 * rho1**2, m1 * rho1**2), C_j)))
        contact = C_j.locatenew(f"K{j + 1}", -r * A_j.z)                     # the wheel's point on the ground
        contact.v2pt_theory(C_j, N, W_j)
        constraints.append(contact.vel(N).dot(A_j.y))                        # A_j.y = e_z x n_j: drive direction
        drive = cu * voltages[j]
        friction = -cv * phidot[j]
        loads += [(W_j, drive * A_j.x), (B, -drive * A_j.x),
                  (W_j, friction * A_j.x), (B, -friction * A_j.x)]

    kinematics = [c.diff(_t) - s for c, s in zip([*q, *phi], [*qdot, *phidot])]    # q' = qdot, phi' = phidot
    rates = {c.diff(_t): s for c, s in zip([*q, *phi], [*qdot, *phidot])}
    constraints = [sp.expand(c.xreplace(rates)) for c in constraints]
    kane = me.KanesMethod(N, q_ind=[*q, *phi], u_ind=qdot, u_dependent=phidot, kd_eqs=kinematics,
                          velocity_constraints=constraints)
    kane.kanes_equations(bodies, loads)
    mass, forcing = kane.mass_matrix, kane.forcing

    # the dependent speeds from the constraints, their rates from the last three rows of M_K u' = f_K
    rows, rhs = sp.linear_eq_to_matrix(constraints, phidot)
    phidot_value = dict(zip(phidot, rows.LUsolve(rhs)))
    accelerations = sp.Matrix([s.diff(_t) for s in (*qdot, *phidot)])
    dependent = mass[3:, 3:].LUsolve(forcing[3:, :] - mass[3:, :3] * accelerations[:3, :])
    phiddot_value = {s.diff(_t): v.xreplace(phidot_value) for s, v in zip(phidot, dependent)}
    reduced = (mass[:3, :] * accelerations - forcing[:3, :]).xreplace(phiddot_value).xreplace(phidot_value)

    # into the chapter's symbols: q(t) -> q, qdot(t) -> dq, qdot'(t) -> ddq, phi(t) -> phi, ..., u -> r U / cu
    names = {**_chapter_names(q, "q"), **_chapter_names(phi, "phi"), **_chapter_names(qdot, "dq"),
             **_chapter_names(phidot, "dphi"), **_chapter_names([s.diff(_t) for s in qdot], "ddq"),
             **_chapter_names([s.diff(_t) for s in phidot], "ddphi")}
    inputs = {u: r * U / cu for u, U in zip(voltages, VECTORS["U"])}
    equations = trig_reduce(reduced.xreplace(names).xreplace(inputs))
    ddq, U = sp.Matrix(VECTORS["ddq"]), sp.Matrix(VECTORS["U"])
    A = trig_reduce(equations.jacobian(ddq))
    P = trig_reduce(-equations.jacobian(U))
    Bm = velocity_matrix(trig_reduce(equations - A * ddq + P * U))
    J = trig_reduce(sp.Matrix([[sp.diff(phidot_value[s], v) for v in qdot] for s in phidot]).xreplace(names))
    im = sp.ImmutableMatrix
    return KaneDerivation(A=im(A), B=im(Bm), P=im(P), equations=im(equations),
                          rolling_constraints=im(trig_reduce(sp.Matrix(constraints).xreplace(names))),
                          wheel_rates=im(J), mass_matrix=im(trig_reduce(mass.xreplace(names))),
                          forcing=im(trig_reduce(forcing.xreplace(names))), wheel_spin=wheel_spin)


def _chapter_names(functions, vector) -> dict:
    """Map each function of time to the chapter's symbol of the same place in ``VECTORS[vector]``."""
    return dict(zip(functions, VECTORS[vector]))


def velocity_matrix(b) -> sp.Matrix:
    r"""The matrix :math:`B(q_3, \dot q_3)` with :math:`B\dot q = b`, for :math:`b` at most quadratic in :math:`\dot q`.

    :math:`B` may depend on :math:`q_3` and :math:`\dot q_3` only (the paper writes
    :math:`B(q_3, \dot q_3)`), which fixes it monomial by monomial: a term :math:`k\dot q_i` of
    :math:`b_l` goes to :math:`B_{li}` as :math:`k`, a term :math:`k\dot q_i\dot q_3` to
    :math:`B_{li}` as :math:`k\dot q_3` (:math:`i = 1, 2, 3`).

    Raises
    ------
    ValueError
        If a term of ``b`` is free of :math:`\dot q`, of degree above 2 in it, or quadratic
        without :math:`\dot q_3` (it has no such factorization).

    Examples
    --------
    >>> velocity_matrix(sp.Matrix([dq1 * dq3 + 2 * dq3**2, 5 * dq2]))
    Matrix([
    [dq3, 0, 2*dq3],
    [  0, 5,     0]])
    """
    b = sp.Matrix(b)
    rates = (dq1, dq2, dq3)
    out = sp.zeros(b.shape[0], 3)
    for row in range(b.shape[0]):
        for monomial, coefficient in sp.Poly(sp.expand(b[row]), *rates).terms():
            degree = sum(monomial)
            if degree == 1:
                out[row, monomial.index(1)] += coefficient
            elif degree == 2 and monomial[2] >= 1:
                column = 2 if monomial[2] == 2 else monomial.index(1)
                out[row, column] += coefficient * dq3
            else:
                term = coefficient * sp.Mul(*(v**k for v, k in zip(rates, monomial)))
                raise ValueError(f"`b` row {row + 1} has the term {term}, which is not B(q3, dq3) dq.")
    return out


# --------------------------------------------------------------------------------- the paper's parameters
_DIVISORS = {"": sp.S.One, "q̇₃": dq3, "(2a²)": 2 * a**2}

#: Where (2.6) holds each mass-inertia parameter of the paper: name -> (label, readings), each
#: reading ``(matrix, row, column, sign, divisor)`` (0-based) meaning
#: ``parameter = sign * matrix[row, column] / divisor`` with the divisor ``""``, ``"q̇₃"`` or ``"(2a²)"``.
PARAMETER_ENTRIES = MappingProxyType({
    "m": ("m", (("A", 0, 0, 1, ""), ("A", 1, 1, 1, ""))),
    "m2": ("m₂", (("B", 0, 1, 1, "q̇₃"), ("B", 1, 0, -1, "q̇₃"))),
    "Is": ("Iₛ", (("A", 2, 2, 1, ""),)),
    "h": ("h", (("B", 0, 0, 1, ""), ("B", 1, 1, 1, ""), ("B", 2, 2, 1, "(2a²)"))),
    "s": ("s(q₃)", (("A", 0, 2, -1, ""), ("A", 2, 0, -1, ""), ("B", 1, 2, -1, "q̇₃"))),
    "c": ("c(q₃)", (("A", 1, 2, 1, ""), ("A", 2, 1, 1, ""), ("B", 0, 2, -1, "q̇₃"))),
})

_SUBSCRIPTS = str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉")


def _reading_label(matrix, row, column, sign, divisor) -> str:
    """``("B", 1, 0, -1, "q̇₃")`` -> ``"−B₂₁/q̇₃"``."""
    index = f"{row + 1}{column + 1}".translate(_SUBSCRIPTS)
    return f"{'−' if sign < 0 else ''}{matrix}{index}" + (f"/{divisor}" if divisor else "")


def read_off_parameters(matrices) -> dict:
    r"""The paper's parameters :math:`m, m_2, I_s, h, s(q_3), c(q_3)` read off matrices A, B of (2.6).

    Parameters
    ----------
    matrices : mapping
        With keys ``"A"`` and ``"B"`` (e.g. :attr:`KaneDerivation.matrices`).

    Returns
    -------
    dict
        Name (``"m", "m2", "Is", "h", "s", "c"``) -> tuple of the readings of
        :data:`PARAMETER_ENTRIES`, each brought to the normal form of
        :func:`omnitrack.book.trig.trig_reduce`.
    """
    return {name: tuple(trig_reduce(sp.cancel(sign * matrices[matrix][row, column] / _DIVISORS[divisor]))
                        for matrix, row, column, sign, divisor in readings)
            for name, (_, readings) in PARAMETER_ENTRIES.items()}


def parameter_agreement(derivation: KaneDerivation, expected: dict, *, variant: KaneDerivation | None = None) -> list:
    r"""For each parameter of (2.6): where it is read, its value, and whether it equals ``expected``.

    Every reading of :data:`PARAMETER_ENTRIES` must equal the expected expression exactly (their
    difference reduces to 0 by :func:`omnitrack.book.trig.trig_reduce`).

    Parameters
    ----------
    derivation : KaneDerivation
        The matrices to read.
    expected : dict
        Name -> sympy expression, e.g. :func:`omnitrack.book.derivation.derived_parameters`.
    variant : KaneDerivation, optional
        A second derivation (e.g. ``kane_derivation(wheel_spin=False)``) whose readings are
        compared with ``expected`` as well.

    Returns
    -------
    list of dict
        One per parameter: ``"name"``, ``"label"`` (the paper's symbol), ``"read off as"``
        (entries of A and B), ``"value"`` (the first reading), ``"agrees"`` (bool) and, with
        ``variant``, ``"variant agrees"`` (bool).
    """
    def agrees(readings, name):
        return all(trig_reduce(value - expected[name]) == 0 for value in readings)

    ours = read_off_parameters(derivation.matrices)
    theirs = read_off_parameters(variant.matrices) if variant is not None else None
    rows = []
    for name, (label, readings) in PARAMETER_ENTRIES.items():
        row = {"name": name, "label": label, "read off as": " = ".join(_reading_label(*x) for x in readings),
               "value": ours[name][0], "agrees": agrees(ours[name], name)}
        if theirs is not None:
            row["variant agrees"] = agrees(theirs[name], name)
        rows.append(row)
    return rows

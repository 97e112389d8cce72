"""Arithmetic kernels shared by the numpy code and the compiled integrator.

Each function takes and returns plain floats, or numpy arrays of one common shape, and uses only
arithmetic and numpy ufuncs. Called from Python they work element-wise on arrays; the compiled
integrator (``_compiled.py``) registers them with numba, so both paths run the same equations.

The vectors they read (a robot's parameters ``par``, the closed loop ``loop``, a built-in
controller's ``gains``, a reference ``ref``) are laid out in ``_layout.py``. A harmonic reference's
component i is ``off_i + rate_i t + sum_k amp_ik cos(freq_ik t + phase_ik)`` (:func:`harmonic_reference`,
one cosine and one sine per distinct frequency), a sampled one a quintic per axis on each interval
of a uniform grid (:func:`sampled_reference`).
"""
from __future__ import annotations

import numpy as np

from ._layout import (G_GAMMA, G_MU, G_VARIANT, GROUP_COUNT, GROUP_FREQUENCY, GROUP_HEAD, H_AMPLITUDE,
                      H_AXIS, H_COS_PHASE, H_SIN_PHASE, HARMONIC_SIZE, INTERVAL_SIZE, LOOP_BOUND,
                      LOOP_MODEL, LOOP_PLANT, P_A, P_ALPHA, P_H, P_IS, P_M, P_M0D, P_M2, QUINTIC_SIZE,
                      R_KIND, RH_FIRST_GROUP, RH_GROUPS, RH_OFFSET, RH_RATE, RS_COEFFICIENTS, RS_INTERVALS,
                      RS_STEP, RS_T0, SAMPLED, Y_Q)

# Controller kinds, shared with ``controllers.py``.
UNBOUNDED = 0
BOUNDED = 1
PDPLUS = 2
CYLINDRICAL = 3
COMPUTED_TORQUE = 4
LAW = 5  # a user's law U = law(t, q, q', reference), see ``driven_derivative``

# Readings of the garbled third component of (4.10), shared with ``controllers.py``.
CYL_SIN = 0        # -gamma3 sin(e3)
CYL_SIN_HALF = 1   # -gamma3 sin(e3 / 2)
CYL_TWO_SIN_HALF = 2  # -2 gamma3 sin(e3 / 2)


def displaced_mass_terms(q3, m0d, alpha):
    """``s(q3), c(q3) = m0 d sin(alpha + q3), m0 d cos(alpha + q3)``."""
    angle = alpha + q3
    return m0d * np.sin(angle), m0d * np.cos(angle)


def solve_mass_matrix_sc(s, c, f1, f2, f3, par):
    """:func:`solve_mass_matrix` with the displaced mass terms ``s, c`` already computed."""
    m = par[P_M]
    m0d = par[P_M0D]
    x3 = (f3 + (s * f1 - c * f2) / m) / (par[P_IS] - m0d * m0d / m)
    return (f1 + s * x3) / m, (f2 - c * x3) / m, x3


def solve_mass_matrix(q3, f1, f2, f3, par):
    """Closed-form solution of ``A(q3) x = f`` for the mass matrix of (2.6).

    Rows 1-2 give ``x1 = (f1 + s x3)/m`` and ``x2 = (f2 - c x3)/m``; row 3 then gives ``x3``
    with the constant pivot ``Is - (m0 d)^2 / m`` (since ``s^2 + c^2 = (m0 d)^2``).
    """
    s, c = displaced_mass_terms(q3, par[P_M0D], par[P_ALPHA])
    return solve_mass_matrix_sc(s, c, f1, f2, f3, par)


def mass_matrix_times_sc(s, c, x1, x2, x3, par):
    """:func:`mass_matrix_times` with the displaced mass terms ``s, c`` already computed."""
    m = par[P_M]
    return m * x1 - s * x3, m * x2 + c * x3, -s * x1 + c * x2 + par[P_IS] * x3


def mass_matrix_times(q3, x1, x2, x3, par):
    """``A(q3) x`` for the mass matrix of (2.6)."""
    s, c = displaced_mass_terms(q3, par[P_M0D], par[P_ALPHA])
    return mass_matrix_times_sc(s, c, x1, x2, x3, par)


def gyro_damping_times_sc(s, c, w, x1, x2, x3, par):
    """:func:`gyro_damping_times` with the displaced mass terms ``s, c`` already computed."""
    m2 = par[P_M2]
    h = par[P_H]
    a = par[P_A]
    return (h * x1 + m2 * w * x2 - c * w * x3,
            -m2 * w * x1 + h * x2 - s * w * x3,
            2.0 * a * a * h * x3)


def gyro_damping_times(q3, w, x1, x2, x3, par):
    """``B(q3, w) x`` for the matrix B of (2.6), with ``w`` in the place of the angular rate."""
    s, c = displaced_mass_terms(q3, par[P_M0D], par[P_ALPHA])
    return gyro_damping_times_sc(s, c, w, x1, x2, x3, par)


def inverse_input(q3, v1, v2, v3, a):
    """``U = P(q3)^-1 v`` with ``P^-1 = P^T diag(2/3, 2/3, 1/(3 a^2))``, Eq. (3.1)."""
    third = 2.0 * np.pi / 3.0
    common = -v3 / (3.0 * a)
    u1 = (2.0 / 3.0) * (np.sin(q3) * v1 - np.cos(q3) * v2) + common
    u2 = (2.0 / 3.0) * (np.sin(q3 + third) * v1 - np.cos(q3 + third) * v2) + common
    u3 = (2.0 / 3.0) * (np.sin(q3 + 2.0 * third) * v1 - np.cos(q3 + 2.0 * third) * v2) + common
    return u1, u2, u3


# Bisection steps that locate a settling crossing inside a step (both integrators): the step's
# fraction to 2^-48.
SETTLE_BISECTIONS = 48


def dense_value(x, y, F, i):
    """Component ``i`` of the state at the fraction ``x`` of a step from ``y``, from the step's
    dense-output coefficients ``F`` (shape (7, n): scipy's DOP853 interpolant, ``Dop853DenseOutput``)."""
    acc = 0.0
    for p in range(7):
        acc += F[6 - p, i]
        if p % 2 == 0:
            acc *= x
        else:
            acc *= 1.0 - x
    return y[i] + acc


def settling_crossing(error2, t, h, y, F, ref, period, tol2):
    """The time in ``(t, t + h]`` at which ``error2(t, q1, q2, q3, ref, period)`` (``||e||^2``)
    falls to ``tol2`` on the step's dense output, by bisection: the error is at or above the
    tolerance at ``t`` and below it at ``t + h``. ``y`` and ``F`` are the step's start and
    coefficients (:func:`dense_value`); both integrators call this, each with its own ``error2``."""
    lo = 0.0
    hi = 1.0
    for _ in range(SETTLE_BISECTIONS):
        mid = 0.5 * (lo + hi)
        if error2(t + mid * h, dense_value(mid, y, F, Y_Q), dense_value(mid, y, F, Y_Q + 1),
                  dense_value(mid, y, F, Y_Q + 2), ref, period) >= tol2:
            lo = mid
        else:
            hi = mid
    return t + hi * h


def settle_error_norm2(e1, e2, e3, period):
    """``||e||^2`` as the settling time judges it; with ``period > 0`` the angle error is first
    reduced to ``[-period/2, period/2)`` (the settling onto the nearest ``e3 = k period``)."""
    if period > 0.0:
        e3 = e3 - period * np.floor(e3 / period + 0.5)
    return e1 * e1 + e2 * e2 + e3 * e3


def inverse_input_norm2(v1, v2, v3, a):
    """``||P^-1 v||^2 = (2/3)(v1^2 + v2^2) + v3^2 / (3 a^2)``; independent of q3."""
    return (2.0 / 3.0) * (v1 * v1 + v2 * v2) + v3 * v3 / (3.0 * a * a)


def harmonic_reference(t, ref):
    """Values, first and second derivatives of a harmonic reference at time ``t``.

    ``ref`` holds the offsets, the rates and one group per distinct frequency ``w``: its
    harmonics, each an axis, an amplitude ``A`` and the cosine and sine of a phase. Each group takes one cosine and one sine, of ``w t``; a harmonic turns them by its phase,
    ``cos(w t + phase) = cos(w t) cos(phase) - sin(w t) sin(phase)``, and adds
    ``A cos(w t + phase)`` and its derivatives to its axis. A group of frequency 0 needs no call.
    """
    zero = 0.0 * t
    q1 = ref[RH_OFFSET] + ref[RH_RATE] * t
    q2 = ref[RH_OFFSET + 1] + ref[RH_RATE + 1] * t
    q3 = ref[RH_OFFSET + 2] + ref[RH_RATE + 2] * t
    dq1 = ref[RH_RATE] + zero
    dq2 = ref[RH_RATE + 1] + zero
    dq3 = ref[RH_RATE + 2] + zero
    ddq1 = zero
    ddq2 = zero
    ddq3 = zero
    j = RH_FIRST_GROUP
    for _ in range(int(ref[RH_GROUPS])):
        w = ref[j + GROUP_FREQUENCY]
        count = int(ref[j + GROUP_COUNT])
        j += GROUP_HEAD
        if w == 0.0:
            c = 1.0 + zero
            s = zero
        else:
            c = np.cos(w * t)
            s = np.sin(w * t)
        for _ in range(count):
            amp = ref[j + H_AMPLITUDE]
            cs = c * ref[j + H_COS_PHASE] - s * ref[j + H_SIN_PHASE]
            sn = s * ref[j + H_COS_PHASE] + c * ref[j + H_SIN_PHASE]
            value = amp * cs
            rate = -amp * w * sn
            acc = -amp * w * w * cs
            if ref[j + H_AXIS] == 0.0:
                q1 = q1 + value
                dq1 = dq1 + rate
                ddq1 = ddq1 + acc
            elif ref[j + H_AXIS] == 1.0:
                q2 = q2 + value
                dq2 = dq2 + rate
                ddq2 = ddq2 + acc
            else:
                q3 = q3 + value
                dq3 = dq3 + rate
                ddq3 = ddq3 + acc
            j += HARMONIC_SIZE
    return (q1, dq1, ddq1), (q2, dq2, ddq2), (q3, dq3, ddq3)


def quintic_segment(c, b, s):
    """``p(s), p'(s), p''(s)`` of the quintic ``sum_j c[b + j] s^j`` (``b`` an index or an index array)."""
    c0 = c[b]
    c1 = c[b + 1]
    c2 = c[b + 2]
    c3 = c[b + 3]
    c4 = c[b + 4]
    c5 = c[b + 5]
    p = ((((c5 * s + c4) * s + c3) * s + c2) * s + c1) * s + c0
    dp = (((5.0 * c5 * s + 4.0 * c4) * s + 3.0 * c3) * s + 2.0 * c2) * s + c1
    ddp = ((20.0 * c5 * s + 12.0 * c4) * s + 6.0 * c3) * s + 2.0 * c2
    return p, dp, ddp


def sampled_reference(t, ref):
    """Values, first and second derivatives of a sampled reference at a time ``t`` (a float).

    ``ref`` holds ``n`` intervals of length ``step`` from ``t0``; on interval k each axis is a
    quintic in ``s = t - (t0 + k step)``. Times outside the grid use the first or last interval.
    """
    n = int(ref[RS_INTERVALS])
    k = int(np.floor((t - ref[RS_T0]) / ref[RS_STEP]))
    if k < 0:
        k = 0
    elif k > n - 1:
        k = n - 1
    s = t - (ref[RS_T0] + k * ref[RS_STEP])
    b = RS_COEFFICIENTS + INTERVAL_SIZE * k
    return (quintic_segment(ref, b, s), quintic_segment(ref, b + QUINTIC_SIZE, s),
            quintic_segment(ref, b + 2 * QUINTIC_SIZE, s))


def reference_at(t, ref):
    """The reference of vector ``ref`` (harmonic or sampled) at a time ``t`` (a float)."""
    if ref[R_KIND] == SAMPLED:
        return sampled_reference(t, ref)
    return harmonic_reference(t, ref)


def axis_triples(q0, dq0, ddq0):
    """The reference as the kernels take it: ``(q0_i, q0_i', q0_i'')`` for each axis i (last axis of the inputs)."""
    return tuple((q0[..., i], dq0[..., i], ddq0[..., i]) for i in range(3))


def feedforward_sc(s, c, r1, r2, r3, par):
    """:func:`feedforward` with the displaced mass terms ``s, c`` already computed."""
    a1, a2, a3 = mass_matrix_times_sc(s, c, r1[2], r2[2], r3[2], par)
    b1, b2, b3 = gyro_damping_times_sc(s, c, r3[1], r1[1], r2[1], r3[1], par)
    return a1 + b1, a2 + b2, a3 + b3


def feedforward(q3, r1, r2, r3, par):
    """``U0 = A(q3) q0'' + B(q3, q30') q0'``, Eq. (3.2), with ``r_i = (q0_i, q0_i', q0_i'')``."""
    s, c = displaced_mass_terms(q3, par[P_M0D], par[P_ALPHA])
    return feedforward_sc(s, c, r1, r2, r3, par)


def third_cylindrical(e3, variant):
    """The angle term of (4.10) under the selected reading of its garbled argument."""
    if variant == CYL_SIN_HALF:
        return np.sin(0.5 * e3)
    if variant == CYL_TWO_SIN_HALF:
        return 2.0 * np.sin(0.5 * e3)
    return np.sin(e3)


def stabilizing_terms(kind, e1, e2, e3, de1, de2, de3, gains):
    """Velocity terms U1 and position terms U2 of the four controllers, Eqs. (3.2), (3.17), (4.7), (4.10)."""
    g1 = gains[G_GAMMA]
    g2 = gains[G_GAMMA + 1]
    g3 = gains[G_GAMMA + 2]
    zero = 0.0 * e1
    if kind == UNBOUNDED:
        return (-gains[G_MU] * de1, -gains[G_MU + 1] * de2, -gains[G_MU + 2] * de3,
                -g1 * e1, -g2 * e2, -g3 * e3)
    if kind == BOUNDED:
        return zero, zero, zero, -g1 * np.arctan(e1), -g2 * np.arctan(e2), -g3 * np.arctan(e3)
    if kind == PDPLUS:
        return zero, zero, zero, -g1 * e1, -g2 * e2, -g3 * e3
    return (zero, zero, zero, -g1 * np.arctan(e1), -g2 * np.arctan(e2),
            -g3 * third_cylindrical(e3, int(gains[G_VARIANT])))


def stabilizing_forces(kind, q3, dq1, dq2, dq3, r1, r2, r3, e1, e2, e3, de1, de2, de3, gains, model):
    """Velocity terms U1 and position terms U2 of every built-in controller (see :func:`stabilizing_forces_sc`)."""
    s, c = displaced_mass_terms(q3, model[P_M0D], model[P_ALPHA])
    return stabilizing_forces_sc(kind, s, c, dq1, dq2, dq3, r1, r2, r3, e1, e2, e3, de1, de2, de3, gains, model)


def stabilizing_forces_sc(kind, s, c, dq1, dq2, dq3, r1, r2, r3, e1, e2, e3, de1, de2, de3, gains, model):
    """Velocity terms U1 and position terms U2 of every built-in controller, with the displaced
    mass terms ``s, c`` of the controller's parameters ``model`` already computed.

    For the paper's four controllers these are :func:`stabilizing_terms`. For computed torque
    (feedback linearization), ``U0 + U1 + U2 = A(q3) (q0'' - Kd e' - Kp e) + B(q3, q3') q'`` with
    ``Kp`` and ``Kd`` in the gamma and mu slots of ``gains`` and the controller's parameters ``model``: with
    ``U0`` the feedforward (3.2), ``U1 = -A Kd e' + B(q3, q3') q' - B(q3, q30') q0'`` and
    ``U2 = -A Kp e``, so that ``e'' + Kd e' + Kp e = 0`` when the model is the plant.
    """
    if kind == COMPUTED_TORQUE:
        v1, v2, v3 = mass_matrix_times_sc(s, c, -gains[G_MU] * de1, -gains[G_MU + 1] * de2,
                                          -gains[G_MU + 2] * de3, model)
        b1, b2, b3 = gyro_damping_times_sc(s, c, dq3, dq1, dq2, dq3, model)
        f1, f2, f3 = gyro_damping_times_sc(s, c, r3[1], r1[1], r2[1], r3[1], model)
        p1, p2, p3 = mass_matrix_times_sc(s, c, -gains[G_GAMMA] * e1, -gains[G_GAMMA + 1] * e2,
                                          -gains[G_GAMMA + 2] * e3, model)
        return v1 + b1 - f1, v2 + b2 - f2, v3 + b3 - f3, p1, p2, p3
    return stabilizing_terms(kind, e1, e2, e3, de1, de2, de3, gains)


def input_force(q3, u1, u2, u3, a):
    """``P(q3) U``: the generalized force of the wheel inputs, Eq. (2.6)."""
    third = 2.0 * np.pi / 3.0
    s1, s2, s3 = np.sin(q3), np.sin(q3 + third), np.sin(q3 + 2.0 * third)
    c1, c2, c3 = np.cos(q3), np.cos(q3 + third), np.cos(q3 + 2.0 * third)
    return s1 * u1 + s2 * u2 + s3 * u3, -(c1 * u1 + c2 * u2 + c3 * u3), -a * (u1 + u2 + u3)


def saturate(u, bound):
    """``u`` limited to ``[-bound, bound]`` (the modelled input saturation; ``bound = inf``: none)."""
    return np.minimum(np.maximum(u, -bound), bound)


def builtin_inputs(kind, q1, q2, q3, dq1, dq2, dq3, r1, r2, r3, model, gains):
    """The wheel inputs ``U = P^-1(q3) (U0 + U1 + U2)`` a built-in controller commands at the
    state ``q, q'`` (as it measures it), with the controller's parameters ``model``."""
    e1 = q1 - r1[0]
    e2 = q2 - r2[0]
    e3 = q3 - r3[0]
    de1 = dq1 - r1[1]
    de2 = dq2 - r2[1]
    de3 = dq3 - r3[1]
    sm, cm = displaced_mass_terms(q3, model[P_M0D], model[P_ALPHA])
    f1, f2, f3 = feedforward_sc(sm, cm, r1, r2, r3, model)
    u11, u12, u13, u21, u22, u23 = stabilizing_forces_sc(kind, sm, cm, dq1, dq2, dq3, r1, r2, r3,
                                                         e1, e2, e3, de1, de2, de3, gains, model)
    return inverse_input(q3, f1 + u11 + u21, f2 + u12 + u22, f3 + u13 + u23, model[P_A])


def closed_loop_derivative(q1, q2, q3, dq1, dq2, dq3, r1, r2, r3, loop, kind, gains):
    """Time derivative of the augmented closed-loop state.

    The state is ``q, q'`` and five running integrals: ``||U||^2`` (ISI), ``||e||^2``,
    ``||e'||^2``, ``||P^-1 U0||^2`` and ``||P^-1 (U1 + U2)||^2`` (``P^-1`` of the controller's
    wheel distance). ``loop`` holds the plant's parameters, the controller's and the input bound; with the
    controller's parameters equal to the plant's and no bound this is exactly (2.6) under
    (3.1)/(3.16)/(4.7)/(4.9) or computed torque. Under a bound, ISI integrates the applied (saturated) inputs.
    Returns the eleven derivatives.
    """
    sm, cm = displaced_mass_terms(q3, loop[LOOP_MODEL + P_M0D], loop[LOOP_MODEL + P_ALPHA])
    sp, cp = displaced_mass_terms(q3, loop[LOOP_PLANT + P_M0D], loop[LOOP_PLANT + P_ALPHA])
    return closed_loop_derivative_sc(q1, q2, q3, dq1, dq2, dq3, r1, r2, r3, loop, kind, gains, sm, cm, sp, cp)


def closed_loop_derivative_sc(q1, q2, q3, dq1, dq2, dq3, r1, r2, r3, loop, kind, gains, sm, cm, sp, cp):
    """:func:`closed_loop_derivative` with the displaced mass terms already computed: ``sm, cm`` of
    the controller's parameters and ``sp, cp`` of the plant's (the same pair when they agree)."""
    e1 = q1 - r1[0]
    e2 = q2 - r2[0]
    e3 = q3 - r3[0]
    de1 = dq1 - r1[1]
    de2 = dq2 - r2[1]
    de3 = dq3 - r3[1]
    plant = loop[LOOP_PLANT:LOOP_MODEL]
    model = loop[LOOP_MODEL:LOOP_BOUND]
    bound = loop[LOOP_BOUND]
    a = model[P_A]  # the controller's wheel distance: its U = P^-1 v
    f01, f02, f03 = feedforward_sc(sm, cm, r1, r2, r3, model)
    u11, u12, u13, u21, u22, u23 = stabilizing_forces_sc(kind, sm, cm, dq1, dq2, dq3, r1, r2, r3,
                                                         e1, e2, e3, de1, de2, de3, gains, model)
    s1 = u11 + u21
    s2 = u12 + u22
    s3 = u13 + u23
    v1 = f01 + s1
    v2 = f02 + s2
    v3 = f03 + s3
    isi_rate = inverse_input_norm2(v1, v2, v3, a)
    if bound < np.inf or a != plant[P_A]:
        # the wheel inputs, limited, through the plant's wheels (else P_plant P^-1 v = v)
        w1, w2, w3 = inverse_input(q3, v1, v2, v3, a)
        if bound < np.inf:
            w1 = saturate(w1, bound)
            w2 = saturate(w2, bound)
            w3 = saturate(w3, bound)
        v1, v2, v3 = input_force(q3, w1, w2, w3, plant[P_A])
        isi_rate = w1 * w1 + w2 * w2 + w3 * w3
    b1, b2, b3 = gyro_damping_times_sc(sp, cp, dq3, dq1, dq2, dq3, plant)
    dd1, dd2, dd3 = solve_mass_matrix_sc(sp, cp, v1 - b1, v2 - b2, v3 - b3, plant)
    return (dq1, dq2, dq3, dd1, dd2, dd3,
            isi_rate,
            e1 * e1 + e2 * e2 + e3 * e3,
            de1 * de1 + de2 * de2 + de3 * de3,
            inverse_input_norm2(f01, f02, f03, a),
            inverse_input_norm2(s1, s2, s3, a))


def driven_derivative(q1, q2, q3, dq1, dq2, dq3, r1, r2, r3, u1, u2, u3, loop):
    """Time derivative of the augmented closed-loop state under given wheel inputs ``u``.

    The state and ``loop`` are those of :func:`closed_loop_derivative`; the inputs come from a
    user's law instead of a built-in one. The running integrals split ``U`` as the built-in laws
    do: the feedforward (3.2) of the plant's parameters, ``P^-1 U0``, and the rest,
    ``U - P^-1 U0``. Under a bound, ISI integrates the applied (saturated) inputs.
    """
    e1 = q1 - r1[0]
    e2 = q2 - r2[0]
    e3 = q3 - r3[0]
    de1 = dq1 - r1[1]
    de2 = dq2 - r2[1]
    de3 = dq3 - r3[1]
    plant = loop[LOOP_PLANT:LOOP_MODEL]
    bound = loop[LOOP_BOUND]
    a = plant[P_A]
    sp, cp = displaced_mass_terms(q3, plant[P_M0D], plant[P_ALPHA])
    f01, f02, f03 = feedforward_sc(sp, cp, r1, r2, r3, plant)
    w1, w2, w3 = inverse_input(q3, f01, f02, f03, a)
    s1 = u1 - w1
    s2 = u2 - w2
    s3 = u3 - w3
    if bound < np.inf:
        u1 = saturate(u1, bound)
        u2 = saturate(u2, bound)
        u3 = saturate(u3, bound)
    v1, v2, v3 = input_force(q3, u1, u2, u3, a)
    b1, b2, b3 = gyro_damping_times_sc(sp, cp, dq3, dq1, dq2, dq3, plant)
    dd1, dd2, dd3 = solve_mass_matrix_sc(sp, cp, v1 - b1, v2 - b2, v3 - b3, plant)
    return (dq1, dq2, dq3, dd1, dd2, dd3,
            u1 * u1 + u2 * u2 + u3 * u3,
            e1 * e1 + e2 * e2 + e3 * e3,
            de1 * de1 + de2 * de2 + de3 * de3,
            inverse_input_norm2(f01, f02, f03, a),
            s1 * s1 + s2 * s2 + s3 * s3)


KERNELS = (displaced_mass_terms, solve_mass_matrix_sc, solve_mass_matrix, mass_matrix_times_sc, mass_matrix_times,
           gyro_damping_times_sc, gyro_damping_times, feedforward_sc, stabilizing_forces_sc,
           inverse_input, inverse_input_norm2, settle_error_norm2, dense_value, settling_crossing, harmonic_reference, quintic_segment,
           sampled_reference, reference_at, feedforward, third_cylindrical,
           stabilizing_terms, stabilizing_forces, input_force, saturate, closed_loop_derivative_sc, closed_loop_derivative,
           driven_derivative, builtin_inputs)

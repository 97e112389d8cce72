r"""The closed loops linearized along the reference: Floquet multipliers, the sampled loop, delays.

Along a reference :math:`q^{(0)}(t)` every closed loop of the book has the reference itself as a
solution, and its error :math:`\xi = (e, \dot e)`, :math:`e = q - q^{(0)}`, obeys to first order a
linear time-periodic (LTP) system

.. math::

    \dot\xi = A(t)\,\xi, \qquad A(t + T) = A(t),

whose period :math:`T` is the common period of the reference's frequencies and of its heading rate
(:func:`common_period`; :math:`2\pi` s for the ellipse (4.2)). The positions enter the loops only
through the heading's sines and cosines, so a constant drift of x or y keeps the loop periodic.

* :func:`loop_jacobian` gives :math:`A(t)` by central differences of the closed-loop right-hand side,
  the plant :func:`omnitrack.model.rhs` (its batched form :func:`omnitrack.model.forward_dynamics`)
  driven by the law. :func:`floquet` integrates the variational equation over one period (classical
  Runge-Kutta on a uniform grid) to the monodromy matrix :math:`\Phi(T)`; its eigenvalues are the
  Floquet multipliers :math:`\mu`. Multipliers far below the largest are lost to rounding in
  :math:`\Phi(T)` (the unbounded controller's fast heading mode has :math:`|\mu| \approx e^{-147}`), so
  the real parts of the exponents come from the QR method over the period's pieces
  (:func:`qr_exponents`), which resolves every one of them.
* :func:`floquet_modes` turns the characteristic exponents :math:`\lambda = \log(\mu)/T` into an
  equivalent natural frequency and damping ratio per mode (see there for the pairing and its
  ambiguity).
* :func:`measured_decay` measures the decay rate of :math:`\|e\|` on a simulation started near the
  reference, to set beside the prediction :math:`-\max\log|\mu|/T`.
* The sampled loop (:func:`sampled_stability`): the law evaluated at :math:`t_k = k/f` on the measured
  pose, its output held over the period, the velocity exact or the backward difference of the poses,
  as :func:`omnitrack.digital.simulate_sampled` runs it, optionally applied ``delay`` whole samples
  late. Its stability is the spectral radius of the map over one period when :math:`fT` is an
  integer, otherwise the largest Lyapunov exponent of the sampled linear system by QR over many
  samples. :func:`critical_rate` bisects :math:`\log f` for the rate below which the linear sampled
  loop is unstable; :func:`simulated_breakdown` bisects the simulated one.
* :func:`delay_margin`: the longest delay in whole samples each loop tolerates at one rate;
  :func:`lti_margins`: for the time-invariant loop of computed torque on the exact model, the margins
  of python-control on the loop broken at the input, continuous and sampled.

The module imports pandas and python-control and is imported explicitly
(``from omnitrack.book.studies import linear``).
"""
from __future__ import annotations

import dataclasses
import functools
import math
from fractions import Fraction

import numpy as np
import pandas as pd

from ..._search import bisect_brackets
from ..._validation import finite_float, integer, positive_float, vector3
from ...controllers import BuiltinController, ControlLaw, feedforward_at
from ...digital import simulate_sampled
from ...model import forward_dynamics, input_matrix_inverse
from ...parameters import RobotParameters
from ...reference import HarmonicReference
from ...simulation import SimulationError, simulate
from . import laws as _laws
from .protocol import LAWS as _PROTOCOL

__all__ = ["OMEGA", "PAPER_KEYS", "LABELS", "VELOCITIES", "common_period", "paper_controllers", "study_laws", "Loop", "closed_loop",
           "loop_jacobian", "plant_jacobians", "input_gains", "transition_maps", "monodromy",
           "qr_exponents", "Floquet", "floquet", "floquet_modes", "measured_decay", "zoh_maps",
           "sampled_matrix", "sampled_exponent", "SampledStability", "SampledPieces", "sampled_pieces",
           "sampled_stability",
           "lowest_stable_rate", "critical_rate", "whole_rate", "simulated_breakdown", "delay_margin", "lti_margins"]

#: The one rate (rad/s) of the baselines of :func:`omnitrack.book.studies.laws.family` studied here.
OMEGA = 2.0
#: How the chapter names each loop.
PAPER_KEYS = ("unbounded", "bounded", "pdplus", "cylindrical")
LABELS = {**{k: _PROTOCOL[k].label for k in PAPER_KEYS},
          **{k: f"{v} (ω = {OMEGA:g} rad/s)" for k, v in _laws.LAWS.items()}}
#: The velocity estimates of the sampled loop (those of :func:`omnitrack.digital.simulate_sampled`
#: without the filter).
VELOCITIES = ("exact", "difference")
#: Relative variation of A(t) over the period below which a loop counts as time-invariant (the
#: central differences leave about 1e-9 of noise).
LTI_TOLERANCE = 1e-6
#: Multipliers smaller than this times the largest are not resolved by the monodromy matrix.
RESOLUTION = 1e-9
#: The fewest samples a Lyapunov exponent of the sampled loop is computed over.
MIN_SAMPLES = 64


# ----------------------------------------------------------------------------------------- period
def _frequencies(reference: HarmonicReference) -> list:
    amp = np.asarray(reference.amplitude, dtype=float).reshape(3, -1)
    freq = np.abs(np.asarray(reference.frequency, dtype=float).reshape(3, -1))
    out = [float(w) for w in freq[(amp != 0.0) & (freq > 0.0)]]
    if reference.rate[2] != 0.0:
        out.append(abs(float(reference.rate[2])))
    return out


def common_period(reference=None, *, max_period: float = 1000.0, max_denominator: int = 1000) -> float:
    r"""The period of the closed loops along a harmonic reference, s.

    The loops depend on time through the reference's rates and accelerations and through the
    sines and cosines of its heading, so their period is the least common period of the harmonics'
    frequencies and of the heading rate :math:`v_3`: :math:`2\pi/g` with :math:`g` the greatest
    common divisor of those angular frequencies, found from their ratios as fractions with
    denominators up to ``max_denominator`` (to 1e-9). A reference with no frequency at all (a
    constant heading and no harmonic) gives a time-invariant loop; its "period" is then 1 s.

    Parameters
    ----------
    reference : HarmonicReference, optional
        The ellipse (4.2) by default.
    max_period : float
        The longest period accepted, s.
    max_denominator : int
        The largest denominator of a frequency ratio.

    Examples
    --------
    >>> round(common_period(), 12) == round(2 * math.pi, 12)
    True
    >>> round(common_period(HarmonicReference.ellipse(frequency=2.0, angular_rate=3.0)), 6)
    6.283185
    >>> common_period(HarmonicReference.ellipse(angular_rate=math.sqrt(2)))
    Traceback (most recent call last):
    ...
    ValueError: `reference` has no common period of at most 1000 s: its frequencies 1, 1.41421 rad/s are not in a ratio of integers up to 1000.
    """
    reference = HarmonicReference.paper() if reference is None else reference
    if not isinstance(reference, HarmonicReference):
        raise TypeError(f"`reference` must be a HarmonicReference (a periodic loop), got "
                        f"{type(reference).__name__}.")
    max_period = positive_float(max_period, "max_period")
    max_denominator = integer(max_denominator, "max_denominator")
    freqs = sorted(set(_frequencies(reference)))
    if not freqs:
        return 1.0
    base = freqs[0]
    ratios = []
    for w in freqs:
        fraction = Fraction(w / base).limit_denominator(max_denominator)
        if abs(float(fraction) - w / base) > 1e-9 * (w / base):
            ratios = None
            break
        ratios.append(fraction)
    period = math.inf
    if ratios is not None:
        denominator = math.lcm(*(r.denominator for r in ratios))
        numerator = math.gcd(*(int(r * denominator) for r in ratios))
        period = 2.0 * math.pi / (base * numerator / denominator)
    if not period <= max_period * (1.0 + 1e-12):
        shown = ", ".join(f"{w:g}" for w in freqs)
        raise ValueError(f"`reference` has no common period of at most {max_period:g} s: its frequencies "
                         f"{shown} rad/s are not in a ratio of integers up to {max_denominator}.")
    return period


# ------------------------------------------------------------------------------------------ loops
def paper_controllers() -> dict:
    """The paper's four controllers with the paper's gains, by name (those of
    :data:`omnitrack.book.studies.protocol.LAWS` with the factor 1): unbounded (3.1)-(3.2) with the gains
    before (4.4), bounded (3.16)-(3.17) and cylindrical (4.9)-(4.10) with (4.5), PD+ (4.7) with (4.8).

    Examples
    --------
    >>> paper_controllers()["pdplus"]
    PDPlusController(gamma=(1.0, 1.0, 0.4))
    """
    return {k: _PROTOCOL[k].controller(1.0, RobotParameters.paper()) for k in PAPER_KEYS}


def study_laws(omega: float = OMEGA, params: RobotParameters | None = None) -> dict:
    """The eight loops of the chapter by name: the paper's four controllers with the paper's gains
    (:func:`paper_controllers`) and the four baselines of
    :func:`omnitrack.book.studies.laws.family` at the rate ``omega``.

    Examples
    --------
    >>> list(study_laws())[:5]
    ['unbounded', 'bounded', 'pdplus', 'cylindrical', 'computed_torque']
    """
    out = dict(paper_controllers())
    out.update({name: _laws.family(name, omega, params) for name in _laws.LAWS})
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class Loop:
    """A law closed around the robot along a reference: what every function of the module linearizes.

    Attributes
    ----------
    law : BuiltinController, ControlLaw or callable
        A built-in controller, or a law ``law(t, q, dq, (q0, dq0, ddq0)) -> U`` (compiled or not).
    params : RobotParameters
        The robot (the plant and the law's model).
    reference : HarmonicReference
    period : float
        :func:`common_period` of the reference, s.
    """

    law: object
    params: RobotParameters
    reference: HarmonicReference
    period: float

    def inputs(self, t, q, dq) -> np.ndarray:
        """The wheel inputs (N) at times ``t`` (shape (M,)) and states ``q, dq`` (shape (M, p, 3))."""
        t = np.asarray(t, dtype=float)
        if isinstance(self.law, BuiltinController):
            return self.law(t[:, None], q, dq, self.params, self.reference)
        q0, dq0, ddq0 = self.reference.evaluate(t)
        call = self.law.evaluate if isinstance(self.law, ControlLaw) else self.law
        out = np.empty(np.shape(q))
        for i in range(t.size):
            ref = (q0[i], dq0[i], ddq0[i])
            for j in range(out.shape[1]):
                out[i, j] = call(float(t[i]), q[i, j], dq[i, j], ref)
        if not np.all(np.isfinite(out)):
            raise ValueError("the law returned a non-finite input near the reference.")
        return out


def closed_loop(law, params: RobotParameters | None = None, reference=None) -> Loop:
    """The :class:`Loop` of ``law`` on the robot ``params`` (the paper's) along ``reference`` (4.2).

    Examples
    --------
    >>> loop = closed_loop(paper_controllers()["bounded"])
    >>> round(loop.period, 6)
    6.283185
    >>> closed_loop("bounded")
    Traceback (most recent call last):
    ...
    TypeError: `law` must be a built-in controller, a ControlLaw or a callable law(t, q, dq, ref), got 'bounded'.
    """
    if not (isinstance(law, (BuiltinController, ControlLaw)) or callable(law)):
        raise TypeError("`law` must be a built-in controller, a ControlLaw or a callable law(t, q, dq, ref), "
                        f"got {law!r}.")
    params = RobotParameters.paper() if params is None else params
    if not isinstance(params, RobotParameters):
        raise TypeError(f"`params` must be a RobotParameters, got {params!r}.")
    reference = HarmonicReference.paper() if reference is None else reference
    return Loop(law, params, reference, common_period(reference))


def _times(t) -> np.ndarray:
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ValueError("`t` must be a finite time or a one-dimensional array of finite times.")
    return t


def _perturbed(loop: Loop, t, step):
    """The reference at ``t`` and the 12 states displaced by ``±step`` along each axis of ``(q, dq)``."""
    q0, dq0, _ = loop.reference.evaluate(t)
    shift = np.concatenate([np.eye(6), -np.eye(6)]) * step
    return q0[:, None, :] + shift[None, :, :3], dq0[:, None, :] + shift[None, :, 3:]


def loop_jacobian(loop: Loop, t, step: float = 1e-5) -> np.ndarray:
    r""":math:`A(t)` of the error dynamics :math:`\dot\xi = A(t)\xi` of ``loop``, by central differences.

    The closed-loop right-hand side :math:`(\dot q, \ddot q)` with :math:`\ddot q` of
    :func:`omnitrack.model.forward_dynamics` under the law's inputs, differenced at the reference
    by ``±step`` along each of :math:`q_1, q_2, q_3, \dot q_1, \dot q_2, \dot q_3` (m, rad, m/s,
    rad/s); the reference is a solution of the loop, so this is the linearization of the error.

    Returns
    -------
    numpy.ndarray, shape (M, 6, 6)

    Examples
    --------
    Computed torque with :math:`K_p = 4, K_d = 4` on every axis: :math:`\ddot e = -4e - 4\dot e`.

    >>> from omnitrack import ComputedTorqueController
    >>> A = loop_jacobian(closed_loop(ComputedTorqueController((4, 4, 4), (4, 4, 4))), [0.0, 1.0])
    >>> bool(np.allclose(A, [[0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 1, 0], [0, 0, 0, 0, 0, 1],
    ...                      [-4, 0, 0, -4, 0, 0], [0, -4, 0, 0, -4, 0], [0, 0, -4, 0, 0, -4]], atol=1e-7))
    True
    """
    t = _times(t)
    step = positive_float(step, "step")
    q, dq = _perturbed(loop, t, step)
    acc = forward_dynamics(q, dq, loop.inputs(t, q, dq), loop.params)
    f = np.concatenate([dq, acc], axis=-1)          # (M, 12, 6): the right-hand side at each state
    return np.swapaxes((f[:, :6] - f[:, 6:]) / (2.0 * step), 1, 2)


def _nominal_inputs(t, params, reference) -> np.ndarray:
    """The wheel inputs that keep the robot on the reference: :math:`P^{-1}(q^{(0)}_3)U^{(0)}` of (3.2)."""
    q0, _, _ = reference.evaluate(t)
    v = feedforward_at(t, q0[..., 2], params, reference)
    return np.einsum("...ij,...j->...i", input_matrix_inverse(q0[..., 2], params), v)


def plant_jacobians(t, params: RobotParameters | None = None, reference=None, step: float = 1e-5):
    r"""The robot (2.6) linearized along the reference with its nominal inputs:
    :math:`\dot\xi = F(t)\xi + G(t)\,\delta U`, by central differences of
    :func:`omnitrack.model.forward_dynamics` (``step`` in the state's units and in N).

    Returns
    -------
    F : numpy.ndarray, shape (M, 6, 6)
    G : numpy.ndarray, shape (M, 6, 3)

    Examples
    --------
    :math:`G = (0, A^{-1}P)`, so its rows for :math:`\dot q` times :math:`P^{-1}A`... give the identity:

    >>> from omnitrack import mass_matrix, input_matrix_inverse
    >>> p = RobotParameters.paper()
    >>> F, G = plant_jacobians([0.5], p)
    >>> q3 = HarmonicReference.paper().evaluate(0.5)[0][2]
    >>> bool(np.allclose(input_matrix_inverse(q3, p) @ mass_matrix(q3, p) @ G[0, 3:], np.eye(3)))
    True
    """
    t = _times(t)
    step = positive_float(step, "step")
    params = RobotParameters.paper() if params is None else params
    reference = HarmonicReference.paper() if reference is None else reference
    q0, dq0, _ = reference.evaluate(t)
    u0 = _nominal_inputs(t, params, reference)
    shift = np.concatenate([np.eye(9), -np.eye(9)]) * step
    q = q0[:, None, :] + shift[None, :, :3]
    dq = dq0[:, None, :] + shift[None, :, 3:6]
    u = u0[:, None, :] + shift[None, :, 6:]
    f = np.concatenate([dq, forward_dynamics(q, dq, u, params)], axis=-1)   # (M, 18, 6)
    jac = np.swapaxes((f[:, :9] - f[:, 9:]) / (2.0 * step), 1, 2)           # (M, 6, 9)
    return jac[:, :, :6], jac[:, :, 6:]


def input_gains(loop: Loop, t, step: float = 1e-5) -> np.ndarray:
    r""":math:`\partial U/\partial(q, \dot q)` of the law at the reference, by central differences (shape (M, 3, 6)).

    Examples
    --------
    The unbounded controller's velocity gain on the heading is :math:`-P^{-1}\mu`:

    >>> loop = closed_loop(paper_controllers()["unbounded"])
    >>> K = input_gains(loop, [0.0])[0]
    >>> q3 = loop.reference.evaluate(0.0)[0][2]
    >>> bool(np.allclose(K[:, 5], -input_matrix_inverse(q3, loop.params)[:, 2] * 20.0))
    True
    """
    t = _times(t)
    step = positive_float(step, "step")
    q, dq = _perturbed(loop, t, step)
    u = loop.inputs(t, q, dq)
    return np.swapaxes((u[:, :6] - u[:, 6:]) / (2.0 * step), 1, 2)


# -------------------------------------------------------------------------- variational equation
def transition_maps(a_of_t, t0: float, duration: float, steps: int, pieces: int = 1) -> np.ndarray:
    r"""The transition matrices of :math:`\dot\xi = A(t)\xi` over ``pieces`` equal pieces of
    :math:`[t_0, t_0 + \text{duration}]`, by ``steps`` classical Runge-Kutta steps in all.

    ``a_of_t(t)`` takes a 1-D array of times and returns :math:`A` at each, shape (M, n, n); it
    is called once, on the grid of the steps and their midpoints. ``steps`` must be a multiple of
    ``pieces``.

    Returns
    -------
    numpy.ndarray, shape (pieces, n, n)
        :math:`\Phi(t_{j+1}, t_j)`; their product in reverse order is :math:`\Phi(t_0 + \text{duration}, t_0)`.

    Examples
    --------
    >>> from scipy.linalg import expm
    >>> A0 = np.array([[0.0, 1.0], [-2.0, -0.5]])
    >>> maps = transition_maps(lambda t: np.broadcast_to(A0, (t.size, 2, 2)), 0.0, 1.0, 100, 2)
    >>> bool(np.allclose(maps[1] @ maps[0], expm(A0), atol=1e-10))
    True
    """
    t0 = finite_float(t0, "t0")
    duration = positive_float(duration, "duration")
    steps = integer(steps, "steps", 1)
    pieces = integer(pieces, "pieces", 1)
    if steps % pieces:
        raise ValueError(f"`steps` ({steps}) must be a multiple of `pieces` ({pieces}).")
    h = duration / steps
    grid = t0 + 0.5 * h * np.arange(2 * steps + 1)
    A = np.asarray(a_of_t(grid), dtype=float)
    if A.ndim != 3 or A.shape[0] != grid.size or A.shape[1] != A.shape[2]:
        raise ValueError(f"`a_of_t` must return shape ({grid.size}, n, n) for {grid.size} times, got {A.shape}.")
    if not np.all(np.isfinite(A)):
        raise ValueError("`a_of_t` returned non-finite values.")
    n = A.shape[1]
    per = steps // pieces
    out = np.empty((pieces, n, n))
    for j in range(pieces):
        phi = np.eye(n)
        for s in range(j * per, (j + 1) * per):
            a0, a1, a2 = A[2 * s], A[2 * s + 1], A[2 * s + 2]
            k1 = a0 @ phi
            k2 = a1 @ (phi + 0.5 * h * k1)
            k3 = a1 @ (phi + 0.5 * h * k2)
            k4 = a2 @ (phi + h * k3)
            phi = phi + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        out[j] = phi
    return out


def monodromy(a_of_t, period: float, steps: int = 1024) -> np.ndarray:
    r"""The monodromy matrix :math:`\Phi(T, 0)` of :math:`\dot\xi = A(t)\xi`, :math:`A(t + T) = A(t)`
    (see :func:`transition_maps`).

    Examples
    --------
    A scalar system :math:`\dot x = -(1 + \cos t)x` over :math:`2\pi`: :math:`\Phi = e^{-2\pi}`.

    >>> phi = monodromy(lambda t: -(1 + np.cos(t))[:, None, None], 2 * np.pi, 200)
    >>> round(float(phi[0, 0] / np.exp(-2 * np.pi)), 6)
    1.0
    """
    maps = transition_maps(a_of_t, 0.0, period, steps, 1)
    return maps[0]


def qr_exponents(maps, duration: float, *, repeats: int = 1, discard: int = 0) -> np.ndarray:
    r"""The Lyapunov exponents (1/s, largest first) of the products of ``maps`` by the QR method.

    The maps are applied in order, ``repeats`` times over (a periodic system: its maps over one
    period), each product re-orthogonalized by a QR factorization; the exponents are the
    averages of :math:`\log|R_{ii}|` over the time after the first ``discard`` maps. ``duration`` is
    the time the maps span once. For a periodic system the exponents are the real parts of the
    characteristic exponents :math:`\log(\mu)/T`, for the tiny multipliers too.

    Examples
    --------
    >>> maps = np.array([np.diag([np.exp(-1.0), np.exp(-40.0)])] * 4)
    >>> qr_exponents(maps, 4.0).round(9).tolist()
    [-1.0, -40.0]
    """
    maps = np.asarray(maps, dtype=float)
    if maps.ndim != 3 or maps.shape[1] != maps.shape[2] or maps.shape[0] < 1:
        raise ValueError(f"`maps` must have shape (k, n, n) with k >= 1, got {maps.shape}.")
    duration = positive_float(duration, "duration")
    repeats = integer(repeats, "repeats", 1)
    discard = integer(discard, "discard", 0)
    total = repeats * maps.shape[0]
    if discard >= total:
        raise ValueError(f"`discard` ({discard}) must be below the number of maps applied ({total}).")
    n = maps.shape[1]
    q = np.eye(n)
    sums = np.zeros(n)
    for k in range(total):
        q, r = np.linalg.qr(maps[k % maps.shape[0]] @ q)
        if k >= discard:
            sums += np.log(np.abs(np.diag(r)))
    return np.sort(sums / (duration * (total - discard) / maps.shape[0]))[::-1]


@dataclasses.dataclass(frozen=True, eq=False)
class Floquet:
    r"""The Floquet analysis of one loop.

    Attributes
    ----------
    period : float
        T, s.
    multipliers : numpy.ndarray, shape (6,), complex
        The eigenvalues of :attr:`monodromy`, largest modulus first.
    resolved : numpy.ndarray of bool, shape (6,)
        Multipliers above :data:`RESOLUTION` times the largest (the others are rounding).
    real_parts : numpy.ndarray, shape (6,)
        The real parts of the characteristic exponents, 1/s, in the order of the multipliers:
        :math:`\log|\mu|/T` where resolved, from :func:`qr_exponents` where not.
    monodromy : numpy.ndarray, shape (6, 6)
    averaged : numpy.ndarray, shape (6, 6)
        :math:`\bar A`, the mean of :math:`A(t)` over the period.
    variation : float
        :math:`\max_t\|A(t) - \bar A\| / \|\bar A\|` (max norms), 0 for a time-invariant loop.
    """

    period: float
    multipliers: np.ndarray
    resolved: np.ndarray
    real_parts: np.ndarray
    monodromy: np.ndarray
    averaged: np.ndarray
    variation: float

    @property
    def lti(self) -> bool:
        """Whether :math:`A(t)` is constant to :data:`LTI_TOLERANCE` (a time-invariant loop)."""
        return self.variation < LTI_TOLERANCE

    @property
    def decay_rate(self) -> float:
        r"""The decay rate near the reference, :math:`-\max\log|\mu|/T`, 1/s (negative: unstable)."""
        return float(-self.real_parts[0])

    @property
    def spectral_radius(self) -> float:
        return float(np.abs(self.multipliers[0]))


def floquet(loop: Loop, *, steps: int = 1024, pieces: int = 32, repeats: int = 4,
            step: float = 1e-5) -> Floquet:
    r"""The monodromy matrix and the Floquet multipliers of ``loop`` (:class:`Floquet`).

    :math:`A(t)` by :func:`loop_jacobian` on the grid of ``steps`` Runge-Kutta steps over one
    period, in ``pieces`` pieces whose product is the monodromy matrix. The real parts of the
    exponents of the multipliers too small to be resolved come from :func:`qr_exponents` over
    ``repeats`` periods of the pieces (the QR method converges slowly where exponents coincide, as
    for a double pole, so it serves only there, where the exponents are far apart).

    Examples
    --------
    >>> from omnitrack import ComputedTorqueController
    >>> f = floquet(closed_loop(ComputedTorqueController((4, 4, 4), (4, 4, 4))), steps=256, pieces=8)
    >>> f.lti, round(f.decay_rate, 4)          # a double pole at -2 on every axis
    (True, 2.0)
    """
    if not isinstance(loop, Loop):
        raise TypeError(f"`loop` must be a Loop (see closed_loop), got {type(loop).__name__}.")
    steps, pieces = integer(steps, "steps", 1), integer(pieces, "pieces", 1)
    store = {}

    def a_of_t(t):
        store["A"] = loop_jacobian(loop, t, step)
        return store["A"]

    maps = transition_maps(a_of_t, 0.0, loop.period, steps, pieces)
    phi = np.eye(6)
    for m in maps:
        phi = m @ phi
    mu = np.linalg.eigvals(phi)
    mu = mu[np.lexsort((-mu.imag, -np.abs(mu)))]
    A = store["A"][::2]  # the steps' grid, both ends included
    averaged = 0.5 * (A[1:] + A[:-1]).mean(axis=0)
    variation = float(np.abs(A - averaged).max() / np.abs(averaged).max())
    resolved = np.abs(mu) > RESOLUTION * np.abs(mu[0])
    real = np.log(np.abs(mu), where=resolved, out=np.zeros(mu.size)) / loop.period
    if not np.all(resolved):  # the QR method's exponents, in the same order, for the tiny ones
        real[~resolved] = qr_exponents(maps, loop.period, repeats=integer(repeats, "repeats", 1))[~resolved]
    return Floquet(loop.period, mu, resolved, real, phi, averaged, variation)


def floquet_modes(result: Floquet) -> pd.DataFrame:
    r"""The modes of a Floquet analysis, with an equivalent natural frequency and damping ratio.

    The characteristic exponent of a multiplier is :math:`\lambda = \log(\mu)/T`; its real part is
    exact (taken from :attr:`Floquet.real_parts`), its imaginary part only modulo
    :math:`2\pi/T` (the principal logarithm gives :math:`|\operatorname{Im}\lambda| \le \pi/T`).
    The branch :math:`\operatorname{Im}\lambda + 2\pi n/T` is chosen nearest to an eigenvalue of
    the averaged matrix :math:`\bar A` (exact for a time-invariant loop, close for a slowly varying
    one); the row says ``ambiguous`` when the second-nearest branch is less than twice as far.
    A multiplier on the negative real axis has :math:`\operatorname{Im}\lambda = \pi/T`: half the
    loop's frequency, said so in ``kind``.

    Pairing: a complex pair is one mode, with :math:`\omega_n = |\lambda|` and
    :math:`\zeta = -\operatorname{Re}\lambda/|\lambda|`. Real exponents are paired, largest with
    largest, with the other real exponents of the eigenvalues of :math:`\bar A` matched on the
    same axis, and a pair :math:`\lambda_1, \lambda_2` gives :math:`\omega_n = \sqrt{\lambda_1\lambda_2}`,
    :math:`\zeta = -(\lambda_1 + \lambda_2)/(2\omega_n)` (> 1, overdamped). The axis of a mode is the
    largest position component of its eigenvector in :math:`\Phi(T)` (x, y or heading); ``x–y``
    when x and y are within a factor 2 of each other and the heading is not, ``mixed`` otherwise
    (coinciding exponents, as the double poles of computed torque, leave the eigenvectors
    arbitrary within their eigenspace, and the axis is then only one choice). A pair whose
    imaginary part is below 1e-4 of its real part is a ``double real`` exponent. A real exponent
    left without a partner has no :math:`\omega_n`, :math:`\zeta` (written ``None``).

    Returns
    -------
    pandas.DataFrame
        One row per mode: ``kind`` (complex pair, double real, real pair, real, negative real,
        real below resolution), ``axis``,
        ``multiplier`` (its modulus; 0 if below resolution), ``sigma`` (the real part, 1/s),
        ``omega`` (the imaginary part of the branch chosen, rad/s), ``omega_n`` (rad/s),
        ``zeta``, ``ambiguous``.

    Examples
    --------
    >>> from omnitrack import ComputedTorqueController
    >>> f = floquet(closed_loop(ComputedTorqueController((4, 9, 1), (1, 1, 1))), steps=256, pieces=8)
    >>> modes = floquet_modes(f)
    >>> modes[["axis", "omega_n", "zeta"]].round(4).values.tolist()
    [['heading', 1.0, 0.5], ['x', 2.0, 0.25], ['y', 3.0, 0.1667]]
    """
    if not isinstance(result, Floquet):
        raise TypeError(f"`result` must be a Floquet, got {type(result).__name__}.")
    T = result.period
    mu = result.multipliers
    vals, vecs = np.linalg.eig(result.monodromy)
    avg = np.linalg.eigvals(result.averaged)
    axes = ("x", "y", "heading")
    real_parts = list(result.real_parts)   # largest first, as the multipliers

    def axis_of(v):
        w = np.abs(v[:3])
        order = np.argsort(w)[::-1]
        if w[order[1]] <= 0.5 * w[order[0]]:
            return axes[order[0]]
        return "x–y" if w[2] <= 0.5 * max(w[0], w[1]) else "mixed"

    rows, used = [], np.zeros(len(mu), bool)
    for i, m in enumerate(mu):
        if used[i]:
            continue
        used[i] = True
        sigma = real_parts[i]
        if not result.resolved[i]:
            rows.append(dict(kind="real (below resolution)", axis="–", multiplier=0.0, sigma=sigma,
                             omega=0.0, omega_n=None, zeta=None, ambiguous=True))
            continue
        k = int(np.argmin(np.abs(vals - m)))
        axis = axis_of(vecs[:, k])
        principal = np.angle(m) / T
        if abs(m.imag) > 1e-9 * abs(m):
            j = next(j for j in range(i + 1, len(mu)) if not used[j] and abs(mu[j] - np.conj(m)) < 1e-6 * abs(m))
            used[j] = True
            shifts = principal + 2 * math.pi / T * np.arange(-50, 51)
            dist = np.min(np.abs((sigma + 1j * np.abs(shifts))[:, None] - avg[None, :]), axis=1)
            order = np.argsort(dist)
            omega = abs(shifts[order[0]])
            lam = complex(sigma, omega)
            kind = "complex pair" if omega > 1e-4 * abs(sigma) else "double real"
            rows.append(dict(kind=kind, axis=axis, multiplier=abs(m), sigma=sigma, omega=omega,
                             omega_n=abs(lam), zeta=-sigma / abs(lam),
                             ambiguous=bool(dist[order[1]] < 2 * dist[order[0]])))
        else:
            rows.append(dict(kind="negative real" if m.real < 0 else "real", axis=axis, multiplier=abs(m),
                             sigma=sigma, omega=math.pi / T if m.real < 0 else 0.0, omega_n=None, zeta=None,
                             ambiguous=bool(m.real < 0)))
    # pair the real exponents axis by axis, largest with largest
    for axis in axes:
        alone = [r for r in rows if r["kind"] == "real" and r["axis"] == axis]
        for a, b in zip(alone[0::2], alone[1::2]):
            wn = math.sqrt(a["sigma"] * b["sigma"]) if a["sigma"] * b["sigma"] > 0 else None
            a.update(kind="real pair", sigma=max(a["sigma"], b["sigma"]), omega_n=wn,
                     zeta=None if wn is None else -(a["sigma"] + b["sigma"]) / (2 * wn),
                     multiplier=max(a["multiplier"], b["multiplier"]))
            rows.remove(b)
    frame = pd.DataFrame(rows).astype({"omega_n": object, "zeta": object})
    frame["omega_n"] = [None if v is None or v != v else v for v in frame["omega_n"]]
    frame["zeta"] = [None if v is None or v != v else v for v in frame["zeta"]]
    return frame.sort_values(["axis", "sigma"], ascending=[True, False], kind="stable").reset_index(drop=True)


# ----------------------------------------------------------------------------- simulated decay
def measured_decay(loop: Loop, *, error=(1e-2, 1e-2, 1e-2), predicted: float | None = None,
                   start_drop: float = 2.0, window_drop: float = 8.0, max_periods: float = 8.0,
                   points_per_second: float = 50.0) -> dict:
    r"""The decay rate of :math:`\|e\|` on a simulation from a small error, fitted by least squares.

    The run starts at :math:`q^{(0)}(0) + e_0`, :math:`\dot q^{(0)}(0)` (``error`` = :math:`e_0`,
    m, m, rad) with ``rtol = atol = 1e-12``; the slope of :math:`\log\|e\|` is fitted over a window
    that begins when the predicted norm has fallen by :math:`e^{\text{start\_drop}}` (the faster modes
    gone) and lasts while it falls by :math:`e^{\text{window\_drop}}` more (above the integrator's
    error), at most ``max_periods`` periods. ``predicted`` (1/s, by default :func:`floquet`'s)
    places the window.

    Returns
    -------
    dict
        ``rate`` (1/s), ``t_start``, ``t_end`` (s), ``e_start``, ``e_end`` (the norm at both ends).

    Examples
    --------
    Poles at -1 and -4 on every axis:

    >>> from omnitrack import ComputedTorqueController
    >>> m = measured_decay(closed_loop(ComputedTorqueController((4, 4, 4), (5, 5, 5))), predicted=1.0)
    >>> round(m["rate"], 3), m["t_start"], m["t_end"]
    (1.0, 2.0, 10.0)
    """
    if not isinstance(loop, Loop):
        raise TypeError(f"`loop` must be a Loop (see closed_loop), got {type(loop).__name__}.")
    e0 = np.array(vector3(error, "error"))
    if not np.any(e0 != 0):
        raise ValueError("`error` must not be zero: the run would stay on the reference.")
    rate = floquet(loop).decay_rate if predicted is None else positive_float(predicted, "predicted")
    if rate <= 0:
        raise ValueError(f"the loop is not stable near the reference (decay rate {rate:.3g} 1/s); "
                         "there is no decay to measure.")
    t_start = positive_float(start_drop, "start_drop") / rate
    width = min(positive_float(window_drop, "window_drop") / rate,
                positive_float(max_periods, "max_periods") * loop.period)
    t_end = t_start + width
    n = max(200, int(positive_float(points_per_second, "points_per_second") * t_end))
    q0, dq0, _ = loop.reference.evaluate(0.0)
    run = simulate(loop.law, q0 + e0, dq0, t_end, params=loop.params, reference=loop.reference,
                   rtol=1e-12, atol=1e-12, n_points=n)
    norm = np.linalg.norm(run.e, axis=1)
    inside = run.t >= t_start
    slope = np.polyfit(run.t[inside], np.log(norm[inside]), 1)[0]
    return {"rate": float(-slope), "t_start": float(t_start), "t_end": float(t_end),
            "e_start": float(norm[inside][0]), "e_end": float(norm[-1])}


# --------------------------------------------------------------------------------- sampled loop
def zoh_maps(f_of_t, g_of_t, t_samples, period: float, substeps: int):
    r"""The one-sample maps of :math:`\dot\xi = F(t)\xi + G(t)u` with :math:`u` held over each sample.

    For each sample time :math:`t_k` of ``t_samples``: :math:`\xi(t_k + T_s) = \Phi_k\xi(t_k) + \Gamma_k u_k`,
    integrated by ``substeps`` classical Runge-Kutta steps on the augmented system
    :math:`(\xi, u)` with :math:`\dot u = 0`, all samples at once. ``f_of_t`` and ``g_of_t`` take an
    array of times (any shape) and return :math:`F` (..., n, n) and :math:`G` (..., n, m).

    Returns
    -------
    Phi : numpy.ndarray, shape (K, n, n)
    Gamma : numpy.ndarray, shape (K, n, m)

    Examples
    --------
    A double integrator held for 0.5 s: :math:`\Phi = [[1, T], [0, 1]]`, :math:`\Gamma = (T^2/2, T)`.

    >>> F = lambda t: np.broadcast_to([[0.0, 1.0], [0.0, 0.0]], np.shape(t) + (2, 2))
    >>> G = lambda t: np.broadcast_to([[0.0], [1.0]], np.shape(t) + (2, 1))
    >>> Phi, Gam = zoh_maps(F, G, [0.0], 0.5, 4)
    >>> Phi[0].tolist(), Gam[0].ravel().tolist()
    ([[1.0, 0.5], [0.0, 1.0]], [0.125, 0.5])
    """
    t_samples = _times(t_samples)
    period = positive_float(period, "period")
    substeps = integer(substeps, "substeps", 1)
    h = period / substeps
    grid = t_samples[:, None] + 0.5 * h * np.arange(2 * substeps + 1)[None, :]
    F, G = np.asarray(f_of_t(grid), dtype=float), np.asarray(g_of_t(grid), dtype=float)
    n, m = F.shape[-1], G.shape[-1]
    if F.shape != grid.shape + (n, n) or G.shape != grid.shape + (n, m):
        raise ValueError(f"`f_of_t` and `g_of_t` must return shapes {grid.shape + (n, n)} and "
                         f"{grid.shape + (n, m)}, got {F.shape} and {G.shape}.")
    if not (np.all(np.isfinite(F)) and np.all(np.isfinite(G))):
        raise ValueError("`f_of_t` or `g_of_t` returned non-finite values.")
    K = t_samples.size
    X = np.zeros((K, n, n + m))
    X[:, :, :n] = np.eye(n)

    def rate(s, x):
        out = F[:, s] @ x
        out[:, :, n:] += G[:, s]
        return out

    for s in range(substeps):
        k1 = rate(2 * s, X)
        k2 = rate(2 * s + 1, X + 0.5 * h * k1)
        k3 = rate(2 * s + 1, X + 0.5 * h * k2)
        k4 = rate(2 * s + 2, X + h * k3)
        X = X + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return X[:, :, :n], X[:, :, n:]


def _check_velocity(velocity):
    if velocity not in VELOCITIES:
        raise ValueError(f"`velocity` must be one of {', '.join(VELOCITIES)}, got {velocity!r}.")
    return velocity


def _layout(n: int, m: int, velocity: str, delay: int):
    """Sizes of the sampled state ``(xi, e_prev, u_{k-1}, ..., u_{k-delay})``."""
    nq = n // 2
    return nq, n + (nq if velocity == "difference" else 0), delay * m


def _step(z, Phi, Gam, Kq, Kv, period, velocity, delay):
    """One sample of the linear sampled loop on the columns of ``z`` (see :func:`sampled_matrix`)."""
    n, m = Phi.shape[0], Gam.shape[1]
    nq, head, _ = _layout(n, m, velocity, delay)
    e, de = z[:nq], z[nq:n]
    v = de if velocity == "exact" else (e - z[n:head]) / period
    u = Kq @ e + Kv @ v
    out = np.empty_like(z)
    if delay == 0:
        applied = u
    else:
        buffer = z[head:]
        applied = buffer[(delay - 1) * m:]
        out[head + m:] = buffer[:(delay - 1) * m]
        out[head:head + m] = u
    out[:n] = Phi @ z[:n] + Gam @ applied
    if velocity == "difference":
        out[n:head] = e
    return out


def _gain_split(K, n):
    K = np.asarray(K, dtype=float)
    return K[..., : n // 2], K[..., n // 2:]


def sampled_matrix(Phi, Gam, K, period: float, velocity: str = "exact", delay: int = 0) -> np.ndarray:
    r"""The matrix of one sample of the linear sampled loop.

    The state is :math:`\xi = (e, \dot e)` (:math:`n = 2n_q`), the input :math:`u_k = K(e_k, \hat v_k)`
    with :math:`\hat v_k = \dot e_k` (``"exact"``) or :math:`(e_k - e_{k-1})/T_s` (``"difference"``,
    the previous pose added to the state); with ``delay`` :math:`d \ge 1` the input applied over the
    sample is :math:`u_{k-d}`, the last :math:`d` inputs added to the state. So the state is
    :math:`(\xi_k, e_{k-1}, u_{k-1}, \dots, u_{k-d})`, and
    :math:`\xi_{k+1} = \Phi_k\xi_k + \Gamma_k u_{k-d}`. (At :math:`t_0` the digital controller of
    :func:`omnitrack.digital.simulate_sampled` uses the true rate; that sets an initial state of
    this map, not its stability.)

    Examples
    --------
    The double integrator with exact velocity: :math:`\Phi - \Gamma K`.

    >>> T = 0.5
    >>> M = sampled_matrix([[1, T], [0, 1]], [[T * T / 2], [T]], [[-4.0, -1.0]], T)
    >>> M.tolist()
    [[0.5, 0.375], [-2.0, 0.5]]
    """
    Phi, Gam = np.asarray(Phi, dtype=float), np.asarray(Gam, dtype=float)
    n, m = Phi.shape[0], Gam.shape[1]
    velocity = _check_velocity(velocity)
    delay = integer(delay, "delay", 0)
    period = positive_float(period, "period")
    Kq, Kv = _gain_split(K, n)
    _, head, extra = _layout(n, m, velocity, delay)
    return _step(np.eye(head + extra), Phi, Gam, Kq, Kv, period, velocity, delay)


def sampled_exponent(Phi, Gam, K, period: float, velocity: str = "exact", delay: int = 0, *,
                     discard: int = 0, vectors: int = 6, every: int = 8) -> float:
    r"""The largest Lyapunov exponent (1/s) of the linear sampled loop over the samples given.

    ``Phi`` (K, n, n), ``Gam`` (K, n, m) and ``K`` (K, m, n) are the maps and gains of successive
    samples (see :func:`sampled_matrix`). The QR method on ``vectors`` directions (all of them if
    the state is smaller): the directions are carried through ``every`` samples at a time and
    re-orthonormalized by a QR factorization, the exponent is the largest average of
    :math:`\log|R_{ii}|` per second after the first ``discard`` samples (rounded up to a whole
    block).

    Examples
    --------
    >>> T = 0.5
    >>> M = sampled_matrix([[1, T], [0, 1]], [[T * T / 2], [T]], [[-4.0, -1.0]], T)
    >>> rho = max(abs(np.linalg.eigvals(M)))
    >>> lyap = sampled_exponent(np.array([[[1, T], [0, 1]]] * 400), np.array([[[T * T / 2], [T]]] * 400),
    ...                         np.array([[[-4.0, -1.0]]] * 400), T, discard=20)
    >>> bool(abs(lyap - math.log(rho) / T) < 1e-2)
    True
    """
    Phi, Gam, K = (np.asarray(a, dtype=float) for a in (Phi, Gam, K))
    if Phi.ndim != 3 or Gam.ndim != 3 or K.ndim != 3 or not (Phi.shape[0] == Gam.shape[0] == K.shape[0]):
        raise ValueError(f"`Phi`, `Gam` and `K` must be stacks of one length, got {Phi.shape}, {Gam.shape}, {K.shape}.")
    period = positive_float(period, "period")
    velocity = _check_velocity(velocity)
    delay = integer(delay, "delay", 0)
    discard = integer(discard, "discard", 0)
    every = integer(every, "every", 1)
    total = Phi.shape[0]
    first = -(-discard // every) * every   # the first block counted
    if first >= total:
        raise ValueError(f"`discard` ({discard}) leaves no whole block of `every` = {every} of the {total} samples.")
    n, m = Phi.shape[1], Gam.shape[2]
    _, head, extra = _layout(n, m, velocity, delay)
    size = head + extra
    p = min(integer(vectors, "vectors", 1), size)
    z = np.linalg.qr(np.random.default_rng(0).standard_normal((size, p)))[0]
    Kq, Kv = _gain_split(K, n)
    sums = np.zeros(p)
    for start in range(0, total, every):
        for k in range(start, min(start + every, total)):
            z = _step(z, Phi[k], Gam[k], Kq[k], Kv[k], period, velocity, delay)
        z, r = np.linalg.qr(z)
        if start >= first:
            with np.errstate(divide="ignore"):  # a direction the map sends to zero: exponent -inf
                sums += np.log(np.abs(np.diag(r)))
    return float(np.max(sums) / ((total - first) * period))


@dataclasses.dataclass(frozen=True)
class SampledStability:
    """The stability of one sampled loop at one rate.

    Attributes
    ----------
    rate : float
        Hz.
    exponent : float
        The largest Lyapunov exponent, 1/s (``log(spectral radius) / T`` for the period map).
    method : str
        ``"period map"`` (:math:`fT` an integer: the spectral radius of the map over one period) or
        ``"Lyapunov (QR)"``.
    samples : int
        Samples the exponent is computed over.
    """

    rate: float
    exponent: float
    method: str
    samples: int

    @property
    def stable(self) -> bool:
        return self.exponent < 0.0


@functools.lru_cache(maxsize=8)
def _plant_maps(params, reference, rate: float, n_samples: int, max_step: float, step: float):
    """The robot's held-input maps of :func:`zoh_maps` at ``n_samples`` sample times (shared by
    every law on the same robot, reference and rate)."""
    period = 1.0 / rate
    t_k = np.arange(n_samples) * period
    substeps = max(1, math.ceil(period / max_step - 1e-9))
    cache = {}

    def jac(t):
        if "F" not in cache:
            F, G = plant_jacobians(t.ravel(), params, reference, step)
            cache["F"], cache["G"] = F.reshape(t.shape + (6, 6)), G.reshape(t.shape + (6, 3))
        return cache

    Phi, Gam = zoh_maps(lambda t: jac(t)["F"], lambda t: jac(t)["G"], t_k, period, substeps)
    Phi.flags.writeable = Gam.flags.writeable = False
    return Phi, Gam


@dataclasses.dataclass(frozen=True, eq=False)
class SampledPieces:
    """The pieces of one loop sampled at one rate: the held-input maps and the law's gains at each
    sample time (see :func:`sampled_pieces`)."""

    rate: float
    period: float
    method: str
    Phi: np.ndarray
    Gam: np.ndarray
    K: np.ndarray
    discard: int

    def stability(self, velocity: str = "exact", delay: int = 0) -> SampledStability:
        """The :class:`SampledStability` with this velocity estimate and delay (whole samples)."""
        velocity = _check_velocity(velocity)
        delay = integer(delay, "delay", 0)
        if self.method == "period map":
            Kq, Kv = _gain_split(self.K, 6)
            size = sum(_layout(6, 3, velocity, delay)[1:])
            product = np.eye(size)
            for k in range(self.Phi.shape[0]):
                product = _step(product, self.Phi[k], self.Gam[k], Kq[k], Kv[k], 1.0 / self.rate, velocity, delay)
            rho = float(np.max(np.abs(np.linalg.eigvals(product))))
            exponent = math.log(rho) / self.period if rho > 0 else -math.inf
            return SampledStability(self.rate, exponent, self.method, self.Phi.shape[0])
        every = max(1, min(8, (self.Phi.shape[0] - self.discard) // 8))
        exponent = sampled_exponent(self.Phi, self.Gam, self.K, 1.0 / self.rate, velocity, delay,
                                    discard=self.discard, every=every)
        return SampledStability(self.rate, exponent, self.method, self.Phi.shape[0] - self.discard)


def sampled_pieces(loop: Loop, rate: float, *, periods: float = 4.0, discard_periods: float = 1.0,
                   max_step: float = 0.01, step: float = 1e-5) -> SampledPieces:
    r"""``loop`` sampled at ``rate`` Hz, ready for :meth:`SampledPieces.stability`.

    The maps of the held samples by :func:`zoh_maps` (the robot linearized by
    :func:`plant_jacobians`, Runge-Kutta steps of at most ``max_step`` s), the law's gains at the
    sample times by :func:`input_gains`. If ``rate`` times the loop's period is an integer (to
    1e-9), one period of samples: the spectral radius of the map over the period decides (method
    ``"period map"``); otherwise ``periods`` periods of samples (at least :data:`MIN_SAMPLES`)
    for the largest Lyapunov exponent by :func:`sampled_exponent`, the first ``discard_periods``
    left out (method ``"Lyapunov (QR)"``).
    """
    if not isinstance(loop, Loop):
        raise TypeError(f"`loop` must be a Loop (see closed_loop), got {type(loop).__name__}.")
    rate = positive_float(rate, "rate")
    max_step, step = positive_float(max_step, "max_step"), positive_float(step, "step")
    periods = positive_float(periods, "periods")
    discard_periods = finite_float(discard_periods, "discard_periods")
    if not 0 <= discard_periods < periods:
        raise ValueError(f"`discard_periods` must be in [0, `periods`), got {discard_periods!r}.")
    per_period = rate * loop.period
    whole = round(per_period)
    exact = whole >= 1 and abs(per_period - whole) <= 1e-9 * per_period
    n = whole if exact else max(MIN_SAMPLES, math.ceil(periods * per_period))
    if n > 2_000_000:
        raise ValueError(f"{n} samples at `rate` = {rate:g} Hz over {periods:g} periods are too many; "
                         "lower `rate` or `periods`.")
    Phi, Gam = _plant_maps(loop.params, loop.reference, rate, n, max_step, step)
    K = input_gains(loop, np.arange(n) / rate, step)
    discard = 0 if exact else min(n - 1, int(discard_periods * per_period))
    return SampledPieces(rate, loop.period, "period map" if exact else "Lyapunov (QR)", Phi, Gam, K, discard)


def sampled_stability(loop: Loop, rate: float, *, velocity: str = "exact", delay: int = 0,
                      **options) -> SampledStability:
    r"""The stability of ``loop`` sampled at ``rate`` Hz with a zero-order hold (:class:`SampledStability`):
    :func:`sampled_pieces` (``options`` go there), then :meth:`SampledPieces.stability`.

    Examples
    --------
    >>> loop = closed_loop(paper_controllers()["unbounded"])
    >>> s = sampled_stability(loop, 100.0, periods=2)
    >>> s.stable, s.method
    (True, 'Lyapunov (QR)')
    >>> sampled_stability(loop, 50 / math.pi).method      # 100 samples in the period of 2 pi s
    'period map'
    >>> sampled_stability(loop, -5.0)
    Traceback (most recent call last):
    ...
    ValueError: `rate` must be positive, got -5.0.
    """
    return sampled_pieces(loop, rate, **options).stability(velocity, delay)


def lowest_stable_rate(stable, low: float, high: float, rel_tol: float = 0.005) -> float:
    r"""The rate (Hz) at which the predicate ``stable(rate)`` switches from False below to True above:
    bisection in :math:`\log f` between ``low`` and ``high`` to ``rel_tol`` (the geometric mean of
    the final bracket), assuming one switch. ``low`` if ``stable(low)``; ``inf`` if not ``stable(high)``.

    Examples
    --------
    >>> round(lowest_stable_rate(lambda f: f > 3.0, 1.0, 10.0, rel_tol=1e-6), 5)
    3.0
    """
    low, high = positive_float(low, "low"), positive_float(high, "high")
    if not low < high:
        raise ValueError(f"need 0 < `low` < `high`, got {low!r} and {high!r}.")
    if not callable(stable):
        raise TypeError(f"`stable` must be callable, got {stable!r}.")
    if not stable(high):
        return math.inf
    if stable(low):
        return low
    found = bisect_brackets(lambda rates, index: np.array([bool(stable(float(r))) for r in rates]), low, high,
                            midpoint="geometric", rel_tol=positive_float(rel_tol, "rel_tol"))
    return float(math.sqrt(found.lo[0] * found.hi[0]))


def critical_rate(loop: Loop, *, velocity: str = "exact", low: float = 0.1, high: float = 1000.0,
                  rel_tol: float = 0.005, **options) -> float:
    r"""The sampling rate (Hz) below which the linear sampled loop is unstable: :func:`lowest_stable_rate`
    on the sign of :func:`sampled_stability`'s exponent. ``low`` if the loop is stable there
    already; ``inf`` if it is unstable at ``high``. ``options`` go to :func:`sampled_pieces`.

    Examples
    --------
    >>> critical_rate(closed_loop(paper_controllers()["unbounded"]), low=10.0, high=5.0)
    Traceback (most recent call last):
    ...
    ValueError: need 0 < `low` < `high`, got 10.0 and 5.0.
    """
    velocity = _check_velocity(velocity)
    return lowest_stable_rate(lambda rate: sampled_stability(loop, rate, velocity=velocity, **options).stable,
                              low, high, rel_tol)


def whole_rate(rate: float, t_final: float) -> float:
    """The rate nearest ``rate`` (Hz) with a whole number of samples, at least one, over ``t_final`` s."""
    return max(1, round(rate * t_final)) / t_final


def simulated_breakdown(controller, *, reference=None, velocity: str = "exact",
                        low: float = 2.0, high: float = 100.0, t_final: float = 400.0, window: float = 40.0,
                        error=(1e-3, 1e-3, 1e-3), threshold: float = 1.0, growth: float = 1.1,
                        rel_tol: float = 0.01, max_step: float = 0.01) -> tuple:
    r"""The bracket ``(lo, hi)`` (Hz) of the rate below which the simulated sampled loop stops tracking.

    ``controller`` is a built-in controller or a law (as :func:`omnitrack.digital.simulate_sampled`
    takes them). Each run is :func:`omnitrack.digital.simulate_sampled` from the reference plus ``error`` (m, m,
    rad), ``t_final`` s long. It *tracks* if it stays finite and the largest :math:`\|e\|` over
    its last ``window`` s is below ``threshold`` (m and rad together) and at most ``growth`` times
    that over its second ``window`` (after the start's transient): the error settles to the
    hold's periodic offset instead of growing. The rates are whole numbers of samples over the
    horizon. Bisection in :math:`\log f` between ``low`` (taken not to track) and ``high``
    (checked to track), to ``rel_tol``. Near a threshold a loop diverges at a few hundredths per
    second, so the horizon must be hundreds of seconds for a slow divergence to show. ``max_step`` is
    the longest Runge-Kutta step within a hold, s.

    Examples
    --------
    >>> simulated_breakdown(paper_controllers()["bounded"], velocity="filtered")
    Traceback (most recent call last):
    ...
    ValueError: `velocity` must be one of exact, difference, got 'filtered'.
    """
    velocity = _check_velocity(velocity)
    reference = HarmonicReference.paper() if reference is None else reference
    low, high = positive_float(low, "low"), positive_float(high, "high")
    if not low < high:
        raise ValueError(f"need 0 < `low` < `high`, got {low!r} and {high!r}.")
    t_final, window = positive_float(t_final, "t_final"), positive_float(window, "window")
    if 3 * window > t_final:
        raise ValueError(f"`window` ({window!r}) must be at most a third of `t_final` ({t_final!r}).")
    threshold, growth = positive_float(threshold, "threshold"), positive_float(growth, "growth")
    e0 = np.array(vector3(error, "error"))
    q0, dq0, _ = reference.evaluate(0.0)

    def tracks(rate):
        try:
            run = simulate_sampled(controller, q0 + e0, dq0, t_final, rate=whole_rate(rate, t_final), velocity=velocity,
                                   reference=reference, max_step=max_step)
        except SimulationError:
            return False
        norm = np.linalg.norm(run.e, axis=1)
        late = norm[run.t >= t_final - window].max()
        second = norm[(run.t >= window) & (run.t < 2 * window)].max()
        return bool(late < threshold and late <= growth * second)

    if not tracks(high):
        raise ValueError(f"the sampled loop does not track even at `high` = {high:g} Hz.")
    found = bisect_brackets(lambda rates, index: np.array([tracks(float(r)) for r in rates]), low, high,
                            midpoint="geometric", rel_tol=positive_float(rel_tol, "rel_tol"))
    return whole_rate(found.lo[0], t_final), whole_rate(found.hi[0], t_final)


def delay_margin(loop: Loop, rate: float, *, velocity: str = "exact", max_delay: int = 256,
                 **options) -> float:
    r"""The longest computation delay (s) the sampled loop tolerates at ``rate`` Hz.

    The largest whole number of samples :math:`d` for which the loop with its input applied
    :math:`d` samples after its sample (:func:`sampled_matrix`) is stable, times :math:`1/f`:
    :math:`d` doubled from 1 until the loop is unstable, then bisected, assuming that the delays
    shorter than a stable one are stable. A loop unstable without delay raises; one stable at
    ``max_delay`` samples gives ``inf``. ``options`` go to :func:`sampled_pieces` (the maps are
    computed once for all delays).

    Examples
    --------
    >>> delay_margin(closed_loop(paper_controllers()["pdplus"]), 100.0, max_delay=-1)
    Traceback (most recent call last):
    ...
    ValueError: `max_delay` must be a non-negative integer, got -1.
    """
    rate = positive_float(rate, "rate")
    velocity = _check_velocity(velocity)
    max_delay = integer(max_delay, "max_delay", 0)
    pieces = sampled_pieces(loop, rate, **options)

    def stable(d):
        return pieces.stability(velocity, int(d)).stable

    if not stable(0):
        raise ValueError(f"the loop is unstable at {rate:g} Hz without delay; it has no delay margin.")
    lo, hi = 0, 1   # stable at lo; hi to be tried
    while hi <= max_delay and stable(hi):
        lo, hi = hi, 2 * hi
    if hi > max_delay:
        if stable(max_delay):
            return math.inf
        hi = max_delay
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo / rate


def lti_margins(kp: float, kd: float, rate: float | None = None) -> dict:
    r"""The margins of :math:`\ddot e + K_d\dot e + K_p e = 0`, one axis of computed torque on the exact
    model, with python-control, the loop broken at the input :math:`v = \ddot e`.

    The plant :math:`1/s^2` (``control.ss``), the state feedback :math:`u = -(K_p e + K_d\dot e)`;
    the loop transfer function :math:`L = K(sI - A)^{-1}B` continuous, or at ``rate`` Hz with the
    plant held by ``control.c2d`` (zero-order hold) and the exact velocity. ``control.margin`` gives
    the gain and phase margins and the crossover; the delay margin is the phase margin over the
    crossover frequency (for the sampled loop the delay beyond the hold's own).

    Returns
    -------
    dict
        ``phase_margin`` (deg), ``crossover`` (rad/s), ``delay_margin`` (s).

    Examples
    --------
    The known answer for :math:`K_p = \omega^2`, :math:`K_d = 2\omega`: crossover
    :math:`\omega\sqrt{2 + \sqrt5}`, phase margin :math:`\arctan(2\sqrt{2 + \sqrt5})`.

    >>> m = lti_margins(4.0, 4.0)
    >>> round(m["crossover"] / (2 * math.sqrt(2 + math.sqrt(5))), 9), round(m["phase_margin"], 3)
    (1.0, 76.345)
    """
    import control

    kp, kd = positive_float(kp, "kp"), positive_float(kd, "kd")
    plant = control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[kp, kd]], [[0.0]])
    if rate is not None:
        plant = control.c2d(plant, 1.0 / positive_float(rate, "rate"), method="zoh")
    _, pm, _, wc = control.margin(plant)
    if not (math.isfinite(pm) and math.isfinite(wc) and wc > 0):
        raise ValueError(f"the loop with `kp` = {kp:g}, `kd` = {kd:g} has no gain crossover; no delay margin.")
    return {"phase_margin": float(pm), "crossover": float(wc),
            "delay_margin": math.radians(float(pm)) / float(wc)}

r"""The four tracking controllers compared in the paper, and computed torque as the textbook baseline.

All four share the structure :math:`U = P^{-1}(q_3)\,(U^{(0)} + U^{(1)} + U^{(2)})` with the
feedforward of (3.2)

.. math::

    U^{(0)} = A(q_3)\,\ddot q^{(0)}(t) + B\big(q_3, \dot q^{(0)}_3(t)\big)\,\dot q^{(0)}(t)

(the actual angle, the reference angular rate) and differ in the stabilizing terms
:math:`U^{(1)}` (velocity) and :math:`U^{(2)}` (position), with :math:`e = q - q^{(0)}(t)`:

=================================  ==========================  ======================================
controller                         :math:`U^{(1)}_j`           :math:`U^{(2)}_j`
=================================  ==========================  ======================================
``unbounded``, (3.1)-(3.2)         :math:`-\mu_j \dot e_j`     :math:`-\gamma_j e_j`
``bounded``, (3.16)-(3.17)         0                           :math:`-\gamma_j \arctan e_j`
``pdplus``, (4.7), of [24]         0                           :math:`-\gamma_j e_j`
``cylindrical``, (4.9)-(4.10)      0                           :math:`-\gamma_j \arctan e_j` (j=1,2),
                                                               :math:`-\gamma_3 \sin(\cdot)` (j=3)
=================================  ==========================  ======================================

The argument of the sine in (4.10) is garbled in the only copy of the paper; ``third`` selects
the reading (see :class:`CylindricalController`). :class:`ComputedTorqueController` is not in the
paper: it cancels the model instead of relying on its structure, and serves as the baseline a
control engineer would try first.
"""
from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from . import _kernels
from ._layout import G_GAMMA, G_MU, G_VARIANT, N_GAINS
from ._validation import vector3
from .parameters import RobotParameters

__all__ = ["ControlParts", "BuiltinController", "ControlLaw", "UnboundedController", "BoundedController",
           "PDPlusController", "CylindricalController", "ComputedTorqueController", "CONTROLLERS", "make_controller",
           "feedforward_at"]


def feedforward_at(t, q3, params: RobotParameters, reference) -> np.ndarray:
    r"""The feedforward (3.2), :math:`U^{(0)} = A(q_3)\,\ddot q^{(0)}(t) + B(q_3, \dot q^{(0)}_3(t))\,\dot q^{(0)}(t)`.

    The generalized force (before :math:`P^{-1}`) that every controller of the paper applies to
    follow ``reference``, at times ``t`` with the robot's angle ``q3`` (not the reference's).

    Parameters
    ----------
    t : array_like
        Times, s.
    q3 : array_like
        The robot's angle at those times, rad; broadcast against ``t``.
    params : RobotParameters
        The parameters the feedforward is computed with (a controller's model of the robot).
    reference : HarmonicReference or CallableReference
        The reference :math:`q^{(0)}(t)`.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        :math:`U^{(0)}`, N for rows 1-2 and N·m for row 3.

    Examples
    --------
    On the reference of (4.2), with the robot on it at t = 0:

    >>> from omnitrack import HarmonicReference, RobotParameters
    >>> ref, p = HarmonicReference.paper(), RobotParameters.paper()
    >>> U0 = feedforward_at(0.0, ref.evaluate(0.0)[0][2], p, ref)
    >>> U0.shape
    (3,)
    """
    q0, dq0, ddq0 = reference.evaluate(np.asarray(t, dtype=float))
    q3 = np.asarray(q3, dtype=float)
    U0 = _kernels.feedforward(q3, *_kernels.axis_triples(q0, dq0, ddq0), params.kernel_vector())
    shape = np.broadcast_shapes(q3.shape, q0.shape[:-1])
    return np.stack([np.broadcast_to(u, shape) for u in U0], axis=-1)


@dataclasses.dataclass(frozen=True)
class ControlParts:
    """A controller's output at given states, split into its parts.

    ``U0``, ``U1``, ``U2`` are the generalized forces of (3.1) (before :math:`P^{-1}`); the
    properties give their sums and the wheel inputs :math:`U = P^{-1}(\\ldots)`.
    All arrays have shape ``(..., 3)``.
    """

    U0: np.ndarray
    U1: np.ndarray
    U2: np.ndarray
    P_inverse: np.ndarray

    @property
    def force(self) -> np.ndarray:
        """Generalized force ``U0 + U1 + U2 = P U`` applied to (2.6)."""
        return self.U0 + self.U1 + self.U2

    @property
    def stabilizing(self) -> np.ndarray:
        """Generalized stabilizing force ``U1 + U2``."""
        return self.U1 + self.U2

    def _inputs(self, v):
        # written out rather than einsum, whose sums may round differently with the arrays' memory
        # layout (a result unpickled has contiguous copies) or the processor's vector loops
        P = self.P_inverse
        return np.stack([P[..., i, 0] * v[..., 0] + P[..., i, 1] * v[..., 1] + P[..., i, 2] * v[..., 2]
                         for i in range(3)], axis=-1)

    @property
    def U(self) -> np.ndarray:
        """Wheel inputs :math:`U = P^{-1}(U^{(0)} + U^{(1)} + U^{(2)})`."""
        return self._inputs(self.force)

    @property
    def U_feedforward(self) -> np.ndarray:
        """Wheel inputs of the feedforward alone, :math:`P^{-1} U^{(0)}`."""
        return self._inputs(self.U0)

    @property
    def U_stabilizing(self) -> np.ndarray:
        """Wheel inputs of the stabilizing terms alone, :math:`P^{-1}(U^{(1)} + U^{(2)})`."""
        return self._inputs(self.stabilizing)


def _gains(position, velocity=(0.0, 0.0, 0.0), variant: int = 0) -> np.ndarray:
    """A built-in controller's gains vector: position gains (gamma, Kp), velocity gains (mu, Kd), the
    reading of (4.10)'s third component."""
    g = np.zeros(N_GAINS)
    g[G_GAMMA:G_GAMMA + 3] = position
    g[G_MU:G_MU + 3] = velocity
    g[G_VARIANT] = variant
    return g


class BuiltinController:
    """The base of the built-in controllers: the feedforward (3.2) plus stabilizing terms.

    Each subclass names its law by ``kind``, which the compiled integrator evaluates; ``parts``
    evaluates the same law with numpy.
    """

    name: ClassVar[str]
    kind: ClassVar[int]
    equation: ClassVar[str]

    def gains_vector(self) -> np.ndarray:  # pragma: no cover - overridden
        """The gains as the kernels read them (the ``G_*`` slots of ``_layout``)."""
        raise NotImplementedError

    def parts(self, t, q, dq, params: RobotParameters, reference) -> ControlParts:
        """Feedforward and stabilizing terms at times ``t`` and states ``q, dq`` (shape (..., 3))."""
        return self.parts_on(np.asarray(q, dtype=float), np.asarray(dq, dtype=float), params,
                              *reference.evaluate(t))

    def parts_on(self, q, dq, params: RobotParameters, q0, dq0, ddq0) -> ControlParts:
        """:meth:`parts` with the reference ``q0, q0', q0''`` already evaluated at the times (as
        :func:`~omnitrack.simulation.simulate` has it on its output grid)."""
        from .model import input_matrix_inverse

        U0 = _kernels.feedforward(q[..., 2], *_kernels.axis_triples(q0, dq0, ddq0), params.kernel_vector())
        e = q - q0
        de = dq - dq0
        terms = _kernels.stabilizing_forces(self.kind, q[..., 2], dq[..., 0], dq[..., 1], dq[..., 2],
                                            *_kernels.axis_triples(q0, dq0, ddq0),
                                            e[..., 0], e[..., 1], e[..., 2], de[..., 0], de[..., 1], de[..., 2],
                                            self.gains_vector(), params.kernel_vector())
        shape = np.broadcast_shapes(q.shape, q0.shape)

        def stack(values):
            return np.stack([np.broadcast_to(v, shape[:-1]) for v in values], axis=-1)

        return ControlParts(U0=stack(U0), U1=stack(terms[:3]), U2=stack(terms[3:]),
                            P_inverse=input_matrix_inverse(np.broadcast_to(q[..., 2], shape[:-1]), params))

    def __call__(self, t, q, dq, params: RobotParameters, reference) -> np.ndarray:
        """Wheel inputs :math:`U` at ``(t, q, q')``."""
        return self.parts(t, q, dq, params, reference).U

    def describe(self) -> dict:
        """Name, equation and gains as a plain dict (for records and JSON)."""
        out = {"controller": self.name, "equation": self.equation}
        out.update({k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()})
        return out


@dataclasses.dataclass(frozen=True)
class UnboundedController(BuiltinController):
    r"""PD+ with feedforward, Eqs. (3.1)-(3.2): :math:`U^{(1)} = -\mu \dot e`, :math:`U^{(2)} = -\gamma e`.

    Parameters
    ----------
    gamma : sequence of 3 positive floats
        Position gains, N/m (N·m for the angle).
    mu : sequence of 3 non-negative floats
        Velocity gains, N·s/m (N·m·s for the angle).

    Examples
    --------
    >>> from omnitrack import RobotParameters, HarmonicReference
    >>> ctrl = UnboundedController(gamma=(25, 25, 20), mu=(35, 35, 20))
    >>> ref = HarmonicReference.paper()
    >>> q0, dq0, _ = ref.evaluate(0.0)
    >>> parts = ctrl.parts(0.0, q0 + [1.0, 0.0, 0.0], dq0, RobotParameters.paper(), ref)
    >>> parts.U2.tolist()
    [-25.0, -0.0, -0.0]
    """

    gamma: tuple
    mu: tuple
    name: ClassVar[str] = "unbounded"
    kind: ClassVar[int] = _kernels.UNBOUNDED
    equation: ClassVar[str] = "(3.1)-(3.2)"

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", vector3(self.gamma, "gamma", positive=True))
        object.__setattr__(self, "mu", vector3(self.mu, "mu", nonnegative=True))

    def gains_vector(self) -> np.ndarray:
        return _gains(self.gamma, self.mu)


@dataclasses.dataclass(frozen=True)
class _PositionFeedbackController(BuiltinController):
    gamma: tuple

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", vector3(self.gamma, "gamma", positive=True))

    def gains_vector(self) -> np.ndarray:
        return _gains(self.gamma)


@dataclasses.dataclass(frozen=True)
class BoundedController(_PositionFeedbackController):
    r"""Bounded position feedback with feedforward, Eqs. (3.16)-(3.17):
    :math:`U^{(2)}_j = -\gamma_j \arctan e_j`, no velocity feedback."""

    name: ClassVar[str] = "bounded"
    kind: ClassVar[int] = _kernels.BOUNDED
    equation: ClassVar[str] = "(3.16)-(3.17)"


@dataclasses.dataclass(frozen=True)
class PDPlusController(_PositionFeedbackController):
    r"""The "PD+"-like controller (4.7) of [24] of the paper: :math:`U^{(2)}_j = -\gamma_j e_j`,
    no velocity feedback."""

    name: ClassVar[str] = "pdplus"
    kind: ClassVar[int] = _kernels.PDPLUS
    equation: ClassVar[str] = "(4.7)"


#: The readings of the garbled angle term of (4.10) that :class:`CylindricalController` offers.
THIRD_READINGS = {"sin": _kernels.CYL_SIN, "sin_half": _kernels.CYL_SIN_HALF,
                   "two_sin_half": _kernels.CYL_TWO_SIN_HALF}


@dataclasses.dataclass(frozen=True)
class CylindricalController(BuiltinController):
    r"""The controller (4.9)-(4.10) of [6] of the paper, built in a cylindrical phase space.

    :math:`U^{(2)}_j = -\gamma_j \arctan e_j` for j = 1, 2 and, for the angle, one of the
    readings of the garbled third component:

    - ``"sin_half"`` (default): :math:`U^{(2)}_3 = -\gamma_3 \sin(e_3/2)`;
    - ``"sin"``: :math:`-\gamma_3 \sin e_3`, 2π-periodic in the angle;
    - ``"two_sin_half"``: :math:`-2\gamma_3 \sin(e_3/2)`.

    The default is the reading the evidence supports (the book's reproduction ledger): the OCR
    shows a fraction under the sine, and against Table 2 both half-angle readings miss their worst
    entry by about 8 % where ``"sin"`` misses by about 16 %. The evidence is moderate, and it runs
    against structure: a controller built on the cylinder should be 2π-periodic in the angle, which
    only ``"sin"`` is (the book's chapter on the angle shows what each reading does).
    """

    gamma: tuple
    third: str = "sin_half"
    name: ClassVar[str] = "cylindrical"
    kind: ClassVar[int] = _kernels.CYLINDRICAL
    equation: ClassVar[str] = "(4.9)-(4.10)"

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", vector3(self.gamma, "gamma", positive=True))
        if self.third not in THIRD_READINGS:
            raise ValueError(f"`third` must be one of {sorted(THIRD_READINGS)}, got {self.third!r}.")

    def gains_vector(self) -> np.ndarray:
        return _gains(self.gamma, variant=THIRD_READINGS[self.third])


@dataclasses.dataclass(frozen=True)
class ComputedTorqueController(BuiltinController):
    r"""Computed torque (feedback linearization), the textbook baseline:
    :math:`U = P^{-1}(q_3)\,[A(q_3)(\ddot q^{(0)} - K_d\dot e - K_p e) + B(q_3, \dot q_3)\,\dot q]`.

    It cancels the model (2.6) exactly, so that with the controller's parameters equal to the
    plant's and no input bound every error component obeys the linear equation
    :math:`\ddot e_j + K_{d,j}\dot e_j + K_{p,j} e_j = 0`. Unlike the paper's controllers it
    needs the full state and the model's :math:`B` at the actual angular rate.

    Parameters
    ----------
    kp : sequence of 3 positive floats
        Stiffness of the error equation, 1/s².
    kd : sequence of 3 non-negative floats
        Damping of the error equation, 1/s (critical damping: :math:`K_d = 2\sqrt{K_p}`).

    Examples
    --------
    >>> from omnitrack import RobotParameters, HarmonicReference
    >>> ctrl = ComputedTorqueController(kp=(4, 4, 4), kd=(4, 4, 4))
    >>> ref, p = HarmonicReference.paper(), RobotParameters.paper()
    >>> q0, dq0, _ = ref.evaluate(0.0)
    >>> bool(np.allclose(ctrl.parts(0.0, q0, dq0, p, ref).stabilizing, 0.0))  # on the reference
    True
    """

    kp: tuple
    kd: tuple
    name: ClassVar[str] = "computed_torque"
    kind: ClassVar[int] = _kernels.COMPUTED_TORQUE
    equation: ClassVar[str] = "(feedback linearization)"

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", vector3(self.kp, "kp", positive=True))
        object.__setattr__(self, "kd", vector3(self.kd, "kd", nonnegative=True))

    def gains_vector(self) -> np.ndarray:
        return _gains(self.kp, self.kd)


def read_only(values) -> np.ndarray:
    """A read-only float copy of ``values``: a law that writes into it is refused, and one that makes
    it writable again changes only the copy."""
    copy = np.array(values, dtype=float)
    copy.flags.writeable = False
    return copy


def _strided(values) -> np.ndarray:
    """A writable copy of the floats ``values`` (1-D) that is not contiguous (numba's layout "A")."""
    values = np.asarray(values, dtype=float).ravel()
    room = np.zeros(2 * values.size)
    room[::2] = values
    return room[::2]


def _law_gains(gains) -> np.ndarray | None:
    """``gains`` as a read-only 1-D float array of at least one finite number, or None."""
    if gains is None:
        return None
    try:
        values = None if isinstance(gains, str) else np.array(gains, dtype=float)
    except (TypeError, ValueError):
        values = None
    kind = None if values is None else np.asarray(gains).dtype.kind
    if (values is None or kind not in "iuf" or values.ndim != 1 or values.size == 0
            or not np.all(np.isfinite(values))):
        raise ValueError(f"`gains` must be a 1-D sequence of finite real numbers (at least one), got {gains!r}.")
    values.flags.writeable = False
    return values


class LawFailure(Exception):
    """A user's law failed at one evaluation: it raised, or returned non-finite inputs.

    The simulator turns it into a :class:`~omnitrack.simulation.SimulationError` (or, for the
    non-finite output in a batch with ``on_failure="record"``, a failure status).
    """

    def __init__(self, law, t, q, dq, what: str, output: bool = False):
        self.law_name, self.t, self.output = law.name, float(t), output
        self.text = (f"the control law `{law.name}` {what} at t = {float(t):.6g} s "
                     f"(q = {np.asarray(q, dtype=float).tolist()}, dq = {np.asarray(dq, dtype=float).tolist()})")
        super().__init__(self.text)


def _is_compiled(function) -> bool:
    """Whether ``function`` is a numba dispatcher (``numba.njit``), without importing numba."""
    return type(function).__module__.startswith("numba.") and hasattr(function, "py_func")


class ControlLaw:
    r"""A control law of your own, ``U = law(t, q, dq, ref)``, for :func:`~omnitrack.simulation.simulate`.

    ``law`` receives the time ``t`` (s), the configuration ``q`` and its rate ``dq`` (arrays of
    shape (3,)), and ``ref = (q0, dq0, ddq0)``, the reference and its first two derivatives at
    ``t`` (arrays of shape (3,)); it returns the three wheel inputs :math:`U` (N) as an array or a
    sequence of three floats. The plant's parameters are not passed: a law that needs a model of
    the robot carries its own.

    What a law must not do, and what happens if it does:

    - **Return anything but three finite numbers.** Its output is checked at every evaluation, on
      both paths: the run stops with :class:`~omnitrack.simulation.SimulationError` naming the law
      and giving ``t``, ``q``, ``dq`` and what it returned (in a batch with
      ``on_failure="record"``, with the status "the control law returned non-finite inputs").
    - **Modify its arguments.** They are read-only: a write raises :class:`ValueError`. A compiled
      law is first run once as plain Python (its ``py_func``) on read-only arrays, which refuses a
      write there, and inside the integrator it receives copies, so a write it makes later could
      not reach the integrator's state.
    - **Read past its arrays** (``q[5]``). Compiled code does not check indices, so such a read
      would return whatever lies in memory; the plain-Python run above raises :class:`IndexError`
      for it, and :func:`~omnitrack.simulation.simulate` refuses the law with that message. An
      index computed from the state, which that one run may not reach, is not caught: develop a
      law with ``NUMBA_BOUNDSCHECK=1`` in the environment (numba then checks every index).
    - **Raise.** The run stops with a :class:`~omnitrack.simulation.SimulationError` that names the
      law and the time, chained from the law's exception.

    **Gains.** ``ControlLaw(law, gains=g)`` hands the law a fifth argument, the read-only 1-D array
    ``g``: ``law(t, q, dq, ref, gains)``. A compiled law is then compiled once for every value of
    its gains (numbers it captures from a closure are compiled into it, so each new value would
    compile it anew), and a sequence of such laws, one function with different gains, runs as one
    batch (a gain sweep, each run with its own): ``simulate([law.with_gains(g) for g in grid],
    q_initial, ...)`` with ``q_initial`` of shape (N, 3).

    A plain Python function runs in scipy's DOP853; a function compiled with ``numba.njit`` runs
    inside omnitrack's compiled integrator, in about twice the built-in controllers' time (it
    computes its own feedforward, and the integrator the plant's for the split below). The
    integrator is compiled once for every law (``_compiled_law.py``, kept in the package's cache);
    a law costs its own compilation, and a small adapter's, once per process: about 0.5 s for a
    law written with :mod:`omnitrack.lawkit`, whose functions a law calls compiled and cached.
    :func:`~omnitrack.simulation.simulate` wraps a bare function in this class itself; wrap it yourself to
    give it a ``name``.

    For the performance indices the inputs are split as for the built-in controllers: the
    feedforward (3.2) of the plant, :math:`P^{-1}U^{(0)}`, and the rest, :math:`U - P^{-1}U^{(0)}`,
    which :meth:`parts` reports as :math:`U^{(1)}` (with :math:`U^{(2)} = 0`).

    Parameters
    ----------
    law : callable
        ``law(t, q, dq, ref) -> U``.
    name : str, optional
        A name for records (default: the function's ``__name__``).
    gains : sequence of floats, optional
        The law's own numbers (gains, or a model of the robot), passed as its fifth argument;
        ``None`` (the default): the law takes four.

    Examples
    --------
    The bounded controller (3.16)-(3.17) with tanh in place of arctan, written out:

    >>> import numpy as np
    >>> from omnitrack import RobotParameters, gyro_damping_matrix, input_matrix_inverse, mass_matrix
    >>> p = RobotParameters.paper()
    >>> def tanh_law(t, q, dq, ref):
    ...     q0, dq0, ddq0 = ref
    ...     U0 = mass_matrix(q[2], p) @ ddq0 + gyro_damping_matrix(q[2], dq0[2], p) @ dq0
    ...     return input_matrix_inverse(q[2], p) @ (U0 - np.array([32, 32, 1.5]) * np.tanh(q - q0))
    >>> law = ControlLaw(tanh_law)
    >>> law.name, law.compiled
    ('tanh_law', False)

    The same with its gains as an argument:

    >>> def tanh_law_k(t, q, dq, ref, k):
    ...     q0, dq0, ddq0 = ref
    ...     U0 = mass_matrix(q[2], p) @ ddq0 + gyro_damping_matrix(q[2], dq0[2], p) @ dq0
    ...     return input_matrix_inverse(q[2], p) @ (U0 - k * np.tanh(q - q0))
    >>> ControlLaw(tanh_law_k, gains=(32, 32, 1.5)).with_gains((16, 16, 1.0)).gains.tolist()
    [16.0, 16.0, 1.0]
    """

    def __init__(self, law, name: str | None = None, gains=None) -> None:
        if isinstance(law, ControlLaw):
            if gains is None:
                gains = law.gains
            law = law.law
        if isinstance(law, BuiltinController) or not callable(law):
            raise TypeError(f"`law` must be a function law(t, q, dq, ref) -> U, got {law!r}"
                            + (" (a built-in controller: pass it to simulate directly)."
                               if isinstance(law, BuiltinController) else "."))
        if name is not None and not isinstance(name, str):
            raise TypeError(f"`name` must be a string, got {name!r}.")
        fields = dict(law=law, name=name if name is not None else getattr(law, "__name__", type(law).__name__),
                      compiled=_is_compiled(law), gains=_law_gains(gains))
        for key, value in fields.items():
            object.__setattr__(self, key, value)

    def __setattr__(self, key, value):
        # fixed once made: a run's result holds its law, and must keep saying what it ran
        raise AttributeError(f"a ControlLaw is fixed once made (`{key}` cannot be set); make a new one, "
                             "e.g. law.with_gains(...) for other gains.")

    def with_gains(self, gains) -> "ControlLaw":
        """The same law and name with other ``gains`` (of the same length, if it had some)."""
        if gains is None:
            raise ValueError("`gains` must be a 1-D sequence of finite real numbers (at least one), got None.")
        new = ControlLaw(self.law, self.name, gains)
        if self.gains is not None and new.gains.size != self.gains.size:
            raise ValueError(f"`gains` must have {self.gains.size} entries, as the law's, got {new.gains.size}.")
        return new

    def __repr__(self) -> str:
        gains = "" if self.gains is None else f", gains={tuple(self.gains.tolist())}"
        return f"ControlLaw({self.name!r}, compiled={self.compiled}{gains})"

    def __eq__(self, other) -> bool:
        same = (self.gains is None and other.gains is None) if isinstance(other, ControlLaw) else False
        if isinstance(other, ControlLaw) and self.gains is not None and other.gains is not None:
            same = self.gains.shape == other.gains.shape and bool(np.all(self.gains == other.gains))
        return isinstance(other, ControlLaw) and other.law is self.law and other.name == self.name and same

    def __hash__(self) -> int:
        return hash((id(self.law), self.name, None if self.gains is None else tuple(self.gains.tolist())))

    def __reduce__(self):
        import pickle

        try:  # a law that cannot be pickled: say so here rather than deep inside pickle
            pickle.dumps(self.law)
        except Exception as exc:
            raise pickle.PicklingError(f"the control law `{self.name}` cannot be pickled ({exc}); define it "
                                       "with def at the top level of a module to pickle it or its results.") from None
        return (ControlLaw, (self.law, self.name, self.gains))

    def inputs(self, t, q, dq, reference) -> np.ndarray:
        """``U`` at one time ``t`` and state ``q, dq`` (shape (3,)), checked: three finite numbers.

        Raises :class:`TypeError` for a wrong signature or output shape, :class:`ValueError` for a
        write into an argument, and :class:`LawFailure` for a non-finite output (which the simulator
        reports as a failed run, in a batch with ``on_failure="record"`` as that run's status) or any
        other exception of the law's (which stops the whole call: it is a fault of the law, not of a run).
        """
        if self.compiled:
            # writable strided copies: numba types them as the integrator's adapter hands them over
            # (layout "A"), so the law is compiled once for both; the plain-Python run of
            # :meth:`precheck` is what refuses a write
            ref = tuple(_strided(v) for v in reference.evaluate(float(t)))
            gains = None if self.gains is None else _strided(self.gains)
            return self.evaluate(float(t), _strided(q), _strided(dq), ref, gains)
        ref = tuple(read_only(v) for v in reference.evaluate(float(t)))
        return self.evaluate(float(t), read_only(q), read_only(dq), ref)

    def evaluate(self, t: float, q, dq, ref, gains=None) -> np.ndarray:
        """The law at ``(t, q, dq, ref)``, its arguments already arrays of shape (3,) that it may not
        write, checked as :meth:`inputs` says; ``gains`` (default: the law's own, read-only) is the
        fifth argument of a law with gains."""
        try:
            if self.gains is None:
                out = self.law(t, q, dq, ref)
            else:
                out = self.law(t, q, dq, ref, self.gains if gains is None else gains)
        except ValueError as exc:
            if "read-only" in str(exc):
                raise ValueError(f"`controller` {self.name} must not modify its arguments {self._names()} "
                                 f"(they are read-only): {exc}") from None
            raise LawFailure(self, t, q, dq, f"raised {type(exc).__name__}: {exc}") from exc
        except TypeError as exc:
            if not self._takes_arguments():
                what = "(t, q, dq, ref)" if self.gains is None else "(t, q, dq, ref, gains), as it has gains"
                raise TypeError(f"`controller` {self.name} must take {what}: {exc}") from exc
            raise LawFailure(self, t, q, dq, f"raised {type(exc).__name__}: {exc}") from exc
        except Exception as exc:  # the law's own failure, reported with where it happened
            if "Cannot modify readonly array" in str(exc):  # numba, compiling it for read-only arrays
                raise ValueError(f"`controller` {self.name} must not modify its arguments {self._names()} "
                                 "(they are read-only, and numba refuses to compile the law's write "
                                 "into them).") from None
            raise LawFailure(self, t, q, dq, f"raised {type(exc).__name__}: {exc}") from exc
        try:
            U = np.asarray(out)
            if U.dtype.kind == "c":
                raise TypeError(f"`controller` {self.name} must return real wheel inputs, got the complex "
                                f"{U.tolist()!r} at t = {t:g} s.")
            U = U.astype(float)
        except (TypeError, ValueError) as exc:
            if "must return real" in str(exc):
                raise
            U = None
        if U is None or U.shape != (3,):
            raise TypeError(f"`controller` {self.name} must return the three wheel inputs U (shape (3,)), "
                            f"got {'shape ' + str(U.shape) if U is not None else repr(out)} at t = {t:g} s.")
        if not np.all(np.isfinite(U)):
            raise LawFailure(self, t, q, dq, f"returned U = {U.tolist()}", output=True)
        return U

    def _names(self) -> str:
        return "q, dq or ref" if self.gains is None else "q, dq, ref or gains"

    def _takes_arguments(self) -> bool:
        """Whether the law can be called as ``law(t, q, dq, ref)`` (with gains, ``law(t, q, dq, ref,
        gains)``), so that a TypeError it raises is its own, not its signature's; ``True`` where
        Python cannot tell."""
        import inspect

        arguments = (0.0, None, None, None) + (() if self.gains is None else (None,))
        try:
            inspect.signature(getattr(self.law, "py_func", self.law)).bind(*arguments)
        except TypeError:
            return False
        except ValueError:  # no signature to read (some built-in callables)
            return True
        return True

    def precheck(self, t, q, dq, reference) -> None:
        """Run a compiled law once as plain Python (its ``py_func``) on read-only arrays of shape (3,),
        which catches what compiled code would not: a read past an array (:class:`IndexError`) and a
        write into an argument. Any other exception of that run (plain Python may refuse what numba
        compiles) is left to the compiled law's own run."""
        function = getattr(self.law, "py_func", None)
        if not self.compiled or function is None:
            return
        ref = tuple(read_only(v) for v in reference.evaluate(float(t)))
        gains = () if self.gains is None else (self.gains,)
        try:
            function(float(t), read_only(q), read_only(dq), ref, *gains)
        except IndexError as exc:
            raise ValueError(f"`controller` {self.name} reads past its arrays ({exc}); q, dq and each "
                             "array of ref have three entries"
                             + ("" if self.gains is None else f", gains {self.gains.size}")
                             + ", and compiled code would read memory beyond them silently.") from None
        except ValueError as exc:
            if "read-only" in str(exc):
                raise ValueError(f"`controller` {self.name} must not modify its arguments {self._names()} "
                                 f"(they are read-only): {exc}") from None
        except Exception:  # plain Python is stricter than numba about some code: not a finding
            pass

    def __call__(self, t, q, dq, params: RobotParameters, reference) -> np.ndarray:
        """Wheel inputs :math:`U` at times ``t`` and states ``q, dq`` (shape (..., 3)); ``params`` is unused."""
        return self.parts(t, q, dq, params, reference).U

    def parts(self, t, q, dq, params: RobotParameters, reference) -> ControlParts:
        """The law's inputs at times ``t`` and states ``q, dq`` (shape (..., 3)), split into the
        feedforward (3.2) of ``params`` (``U0``) and the rest (``U1``; ``U2`` is zero)."""
        from .model import input_matrix, input_matrix_inverse

        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        shape = np.broadcast_shapes(np.shape(t) + (3,), q.shape, dq.shape)
        t_all = np.broadcast_to(np.asarray(t, dtype=float), shape[:-1]).ravel()
        q_all = np.broadcast_to(q, shape).reshape(-1, 3)
        dq_all = np.broadcast_to(dq, shape).reshape(-1, 3)
        try:
            U = self._on_rows(t_all, q_all, dq_all, reference)
        except LawFailure as failure:
            from .simulation import SimulationError
            raise SimulationError(f"the inputs of the run could not be evaluated: {failure.text}.") from failure.__cause__
        U = U.reshape(shape)
        q3 = np.broadcast_to(q[..., 2], shape[:-1])
        U0 = feedforward_at(t, q3, params, reference)
        U0 = np.broadcast_to(U0, shape)
        force = np.einsum("...ij,...j->...i", input_matrix(q3, params), U)
        return ControlParts(U0=U0, U1=force - U0, U2=np.zeros(shape), P_inverse=input_matrix_inverse(q3, params))

    def _on_rows(self, t_all, q_all, dq_all, reference) -> np.ndarray:
        """The law at every row of ``t_all`` (n,), ``q_all`` and ``dq_all`` (n, 3), checked."""
        if self.compiled and t_all.size > 1:
            from . import _compiled_law

            self.inputs(t_all[0], q_all[0], dq_all[0], reference)  # checks its signature once
            refs = [np.array(np.broadcast_to(v, (t_all.size, 3))) for v in reference.evaluate(t_all)]
            U = np.empty((t_all.size, 3))
            # copies: a law that writes into its arguments cannot reach the caller's arrays
            gains = np.zeros(0) if self.gains is None else np.array(self.gains)
            _compiled_law.entry(_compiled_law.on_grid)(_compiled_law.law_function(self.law, self.gains is not None),
                                                       np.array(t_all), np.array(q_all), np.array(dq_all), *refs,
                                                       gains, U)
            bad = np.flatnonzero(~np.all(np.isfinite(U), axis=1))
            if bad.size:
                k = bad[0]
                raise LawFailure(self, float(t_all[k]), q_all[k], dq_all[k], f"returned U = {U[k].tolist()}",
                                 output=True)
            return U
        return np.array([self.inputs(tk, qk, dqk, reference) for tk, qk, dqk in zip(t_all, q_all, dq_all)]).reshape(-1, 3)

    def describe(self) -> dict:
        """Name and kind, and the gains of a law that has them, as a plain dict (for records and JSON)."""
        out = {"controller": self.name, "equation": "user law (compiled)" if self.compiled else "user law"}
        if self.gains is not None:
            out["gains"] = self.gains.tolist()
        return out


CONTROLLERS = {cls.name: cls for cls in (UnboundedController, BoundedController, PDPlusController,
                                         CylindricalController, ComputedTorqueController)}


def make_controller(name: str, gamma, mu=None, **options):
    """Build a controller by its name (``unbounded``, ``bounded``, ``pdplus``, ``cylindrical``,
    ``computed_torque``).

    ``gamma`` are the position gains (:math:`K_p` for ``computed_torque``) and ``mu`` the velocity
    gains (:math:`K_d`), which ``unbounded`` and ``computed_torque`` require and the others refuse.
    """
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; expected one of {', '.join(CONTROLLERS)}.")
    if name in ("unbounded", "computed_torque"):
        if mu is None:
            raise ValueError(f"the `{name}` controller needs velocity gains `mu`.")
        if options:
            raise ValueError(f"the `{name}` controller takes no options, got {sorted(options)}.")
        if name == "computed_torque":
            return ComputedTorqueController(kp=gamma, kd=mu)
        return UnboundedController(gamma=gamma, mu=mu)
    if mu is not None:
        raise ValueError(f"the `{name}` controller has no velocity gains; `mu` must not be given.")
    return CONTROLLERS[name](gamma=gamma, **options)

"""Reference trajectories q0(t) with their first and second derivatives, and their bounds (2.7)."""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from . import _kernels
from ._validation import integer, nonnegative_float, positive_float, vector3

__all__ = ["ReferenceBounds", "HarmonicReference", "CallableReference", "estimate_bounds"]


@dataclasses.dataclass(frozen=True)
class ReferenceBounds:
    r"""Bounds (2.7) on the reference: :math:`|\dot q^{(0)}_k| \le \eta_1` (k = 1, 2),
    :math:`|\dot q^{(0)}_3| \le \eta_2`, :math:`|\ddot q^{(0)}_k| \le \zeta_1`, :math:`|\ddot q^{(0)}_3| \le \zeta_2`.

    Only ``eta1`` and ``eta2`` enter the conditions (3.3) and (3.19).
    """

    eta1: float
    eta2: float
    zeta1: float
    zeta2: float

    def __post_init__(self) -> None:
        for name in ("eta1", "eta2", "zeta1", "zeta2"):
            object.__setattr__(self, name, nonnegative_float(getattr(self, name), name))


@dataclasses.dataclass(frozen=True)
class HarmonicReference:
    r"""A reference whose components are each a ramp plus one harmonic.

    .. math::

        q^{(0)}_i(t) = o_i + v_i t + A_i \cos(\omega_i t + \phi_i), \qquad i = 1, 2, 3.

    The paper's ellipse (4.2), :math:`q^{(0)} = (1 + 20\cos t,\; 2 + 30 \sin t,\; \pi/4 + 10 t)`,
    is :meth:`paper`. Simulations with this reference run in the compiled integrator.

    Parameters
    ----------
    offset, rate, amplitude, frequency, phase : sequence of 3 floats
        :math:`o, v, A, \omega, \phi` above (m or rad; m/s or rad/s; rad/s for ``frequency``).

    Examples
    --------
    >>> ref = HarmonicReference.paper()
    >>> q0, dq0, ddq0 = ref.evaluate(0.0)
    >>> [(v.round(6) + 0.0).tolist() for v in (q0, dq0, ddq0)]
    [[21.0, 2.0, 0.785398], [0.0, 30.0, 10.0], [-20.0, 0.0, 0.0]]
    >>> ref.bounds()
    ReferenceBounds(eta1=30.0, eta2=10.0, zeta1=30.0, zeta2=0.0)
    """

    offset: tuple = (0.0, 0.0, 0.0)
    rate: tuple = (0.0, 0.0, 0.0)
    amplitude: tuple = (0.0, 0.0, 0.0)
    frequency: tuple = (0.0, 0.0, 0.0)
    phase: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("offset", "rate", "amplitude", "frequency", "phase"):
            object.__setattr__(self, name, vector3(getattr(self, name), name))

    @classmethod
    def ellipse(cls, center=(1.0, 2.0), semi_axes=(20.0, 30.0), angle0: float = math.pi / 4,
                angular_rate: float = 10.0, frequency: float = 1.0) -> "HarmonicReference":
        """Ellipse ``(cx + ax cos wt, cy + ay sin wt)`` with the angle ``angle0 + angular_rate t``."""
        cx, cy = vector3((*center, 0.0), "center")[:2]
        ax, ay = vector3((*semi_axes, 0.0), "semi_axes")[:2]
        frequency = positive_float(frequency, "frequency")
        return cls(offset=(cx, cy, angle0), rate=(0.0, 0.0, angular_rate),
                   amplitude=(ax, ay, 0.0), frequency=(frequency, frequency, 0.0),
                   phase=(0.0, -math.pi / 2, 0.0))

    @classmethod
    def paper(cls) -> "HarmonicReference":
        """The ellipse (4.2) of the paper."""
        return cls.ellipse()

    def kernel_vector(self) -> np.ndarray:
        """The 15 floats the compiled kernels read."""
        return np.array(self.offset + self.rate + self.amplitude + self.frequency + self.phase)

    def evaluate(self, t):
        """``q0(t), q0'(t), q0''(t)``, each of shape ``np.shape(t) + (3,)``."""
        comps = _kernels.harmonic_reference(np.asarray(t, dtype=float), self.kernel_vector())
        return tuple(np.stack([c[k] for c in comps], axis=-1) for k in range(3))

    def bounds(self) -> ReferenceBounds:
        """Exact suprema over all t of the rates and accelerations, the bounds (2.7)."""
        v = [abs(self.rate[i]) + abs(self.amplitude[i] * self.frequency[i]) for i in range(3)]
        acc = [abs(self.amplitude[i]) * self.frequency[i] ** 2 for i in range(3)]
        return ReferenceBounds(eta1=max(v[0], v[1]), eta2=v[2], zeta1=max(acc[0], acc[1]),
                               zeta2=acc[2])


@dataclasses.dataclass(frozen=True)
class CallableReference:
    """A user reference given as a function ``t -> (q0, q0', q0'')``.

    ``function`` must accept a float and return three sequences of three floats. Simulations with
    such a reference use scipy's DOP853 on the same equations (slower than the compiled path).

    Parameters
    ----------
    function : callable
        ``function(t)`` returns ``(q0, dq0, ddq0)``.
    known_bounds : ReferenceBounds, optional
        The bounds (2.7) if known; otherwise :meth:`bounds` raises and
        :func:`estimate_bounds` samples them.

    Examples
    --------
    >>> import numpy as np
    >>> line = CallableReference(lambda t: ([t, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
    ...                          known_bounds=ReferenceBounds(1.0, 0.0, 0.0, 0.0))
    >>> line.evaluate(2.0)[0].tolist()
    [2.0, 0.0, 0.0]
    """

    function: Callable
    known_bounds: ReferenceBounds | None = None

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise TypeError(f"`function` must be callable, got {self.function!r}.")

    def evaluate(self, t):
        """``q0(t), q0'(t), q0''(t)``; for an array ``t`` each has shape ``t.shape + (3,)``."""
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim == 0:
            return self._evaluate_scalar(float(t_arr))
        rows = [self._evaluate_scalar(float(tk)) for tk in t_arr.ravel()]
        return tuple(np.array([r[k] for r in rows]).reshape(t_arr.shape + (3,)) for k in range(3))

    def _evaluate_scalar(self, t: float):
        try:
            q0, dq0, ddq0 = self.function(t)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"the reference function must return (q0, dq0, ddq0) at t={t}: {exc}") from exc
        out = []
        for name, v in zip(("q0", "dq0", "ddq0"), (q0, dq0, ddq0)):
            try:
                out.append(np.asarray(v, dtype=float))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"the reference function returned a non-numeric `{name}` at t={t}: {exc}") from exc
        out = tuple(out)
        for name, v in zip(("q0", "dq0", "ddq0"), out):
            if v.shape != (3,):
                raise ValueError(f"the reference function returned `{name}` of shape {v.shape} at t={t}; expected (3,).")
            if not np.all(np.isfinite(v)):
                raise ValueError(f"the reference function returned a non-finite `{name}` at t={t}: {v.tolist()}.")
        return out

    def bounds(self) -> ReferenceBounds:
        """The bounds given as ``known_bounds``; raises if none were given."""
        if self.known_bounds is None:
            raise ValueError("this CallableReference has no `known_bounds`; pass them, or use "
                             "`estimate_bounds(reference, t_final)` to sample them.")
        return self.known_bounds


def estimate_bounds(reference, t_final: float, n: int = 20001) -> ReferenceBounds:
    """Bounds (2.7) estimated as maxima over ``n`` equally spaced times in ``[0, t_final]``.

    A sampled maximum can fall short of the supremum; it is exact for a harmonic reference
    only when a sample hits the extremum. Prefer known bounds where you have them.
    """
    t_final = positive_float(t_final, "t_final")
    n = integer(n, "n", 2)
    _, dq0, ddq0 = reference.evaluate(np.linspace(0.0, t_final, n))
    return ReferenceBounds(eta1=float(np.abs(dq0[:, :2]).max()), eta2=float(np.abs(dq0[:, 2]).max()),
                           zeta1=float(np.abs(ddq0[:, :2]).max()), zeta2=float(np.abs(ddq0[:, 2]).max()))

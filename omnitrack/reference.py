"""Reference trajectories q0(t) with their first and second derivatives, and their bounds (2.7)."""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from . import _kernels
from ._layout import HARMONIC, INTERVAL_SIZE, QUINTIC_SIZE, RS_COEFFICIENTS, SAMPLED
from ._validation import finite_float, integer, nonnegative_float, positive_float, vector3

__all__ = ["ReferenceBounds", "HarmonicReference", "SampledReference", "CallableReference", "estimate_bounds"]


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


def _harmonic_field(value, name: str):
    """Three floats, or three equal-length sequences of floats (one per axis), checked."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be three real numbers, or three sequences of K real numbers "
                        f"(one per axis), got {value!r}.") from None
    if array.ndim == 1:
        return vector3(array, name)
    if array.ndim != 2 or array.shape[0] != 3 or array.shape[1] < 1:
        raise ValueError(f"`{name}` must have shape (3,) or (3, K) with K >= 1, got shape {array.shape}.")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"`{name}` must be finite, got {array.tolist()}.")
    return tuple(tuple(float(v) for v in row) for row in array)


@dataclasses.dataclass(frozen=True)
class HarmonicReference:
    r"""A reference whose components are each a ramp plus a sum of harmonics.

    .. math::

        q^{(0)}_i(t) = o_i + v_i t + \sum_{k=1}^{K} A_{ik} \cos(\omega_{ik} t + \phi_{ik}), \qquad i = 1, 2, 3.

    The paper's ellipse (4.2), :math:`q^{(0)} = (1 + 20\cos t,\; 2 + 30 \sin t,\; \pi/4 + 10 t)`,
    is :meth:`paper`. Simulations with this reference run in the compiled integrator.

    Parameters
    ----------
    offset, rate : sequence of 3 floats
        :math:`o, v` above (m or rad; m/s or rad/s).
    amplitude, frequency, phase : sequence of 3 floats, or of 3 sequences of K floats
        :math:`A, \omega, \phi` above (m or rad; rad/s; rad): one harmonic per axis, or K per
        axis (row i holds axis i; pad an axis with zero amplitudes). All three must have the
        same shape.

    Examples
    --------
    >>> ref = HarmonicReference.paper()
    >>> q0, dq0, ddq0 = ref.evaluate(0.0)
    >>> [(v.round(6) + 0.0).tolist() for v in (q0, dq0, ddq0)]
    [[21.0, 2.0, 0.785398], [0.0, 30.0, 10.0], [-20.0, 0.0, 0.0]]
    >>> ref.bounds()
    ReferenceBounds(eta1=30.0, eta2=10.0, zeta1=30.0, zeta2=0.0)

    Two harmonics per axis: a figure-eight ``(20 sin t, 10 sin 2t)`` with a wobble of 0.5 m at
    5 rad/s on x, the heading fixed:

    >>> eight = HarmonicReference(amplitude=[(20, 0.5), (10, 0), (0, 0)], frequency=[(1, 5), (2, 0), (0, 0)],
    ...                           phase=[(-np.pi / 2, 0), (-np.pi / 2, 0), (0, 0)])
    >>> eight.harmonics, round(float(eight.evaluate(np.pi / 2)[0][0]), 6)
    (2, 20.0)
    """

    offset: tuple = (0.0, 0.0, 0.0)
    rate: tuple = (0.0, 0.0, 0.0)
    amplitude: tuple = (0.0, 0.0, 0.0)
    frequency: tuple = (0.0, 0.0, 0.0)
    phase: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("offset", "rate"):
            object.__setattr__(self, name, vector3(getattr(self, name), name))
        for name in ("amplitude", "frequency", "phase"):
            object.__setattr__(self, name, _harmonic_field(getattr(self, name), name))
        shapes = {name: np.shape(getattr(self, name)) for name in ("amplitude", "frequency", "phase")}
        if len(set(shapes.values())) > 1:
            raise ValueError("`amplitude`, `frequency` and `phase` must have one shape, got "
                             + ", ".join(f"{k} {v}" for k, v in shapes.items()) + ".")
        vector = self._harmonic_vector()
        vector.flags.writeable = False
        object.__setattr__(self, "_vector", vector)

    def _harmonic_vector(self) -> np.ndarray:
        """The kernels' vector: the harmonics grouped by frequency (see ``_kernels.harmonic_reference``).

        Groups are in the order their frequencies first appear (axis by axis, harmonic by
        harmonic); harmonics of zero amplitude are left out.
        """
        amp, freq, phase = (self._table(name) for name in ("amplitude", "frequency", "phase"))
        groups: dict = {}
        for i in range(3):
            for k in range(self.harmonics):
                if amp[i, k] != 0.0:
                    groups.setdefault(float(freq[i, k]), []).append(
                        (float(i), float(amp[i, k]), math.cos(phase[i, k]), math.sin(phase[i, k])))
        data = [float(HARMONIC), float(len(groups)), *self.offset, *self.rate]  # the RH_* slots of _layout
        for w, members in groups.items():
            data += [w, float(len(members))]
            for member in members:
                data += member
        return np.array(data)

    @property
    def harmonics(self) -> int:
        """K, the number of harmonics per axis."""
        return 1 if np.ndim(self.amplitude) == 1 else len(self.amplitude[0])

    def _table(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self, name), dtype=float).reshape(3, self.harmonics)

    @classmethod
    def ellipse(cls, center=(1.0, 2.0), semi_axes=(20.0, 30.0), angle0: float = math.pi / 4,
                angular_rate: float = 10.0, frequency: float = 1.0) -> "HarmonicReference":
        """Ellipse ``(cx + ax cos wt, cy + ay sin wt)`` with the angle ``angle0 + angular_rate t``."""
        cx, cy = _pair(center, "center")
        ax, ay = _pair(semi_axes, "semi_axes")
        frequency = positive_float(frequency, "frequency")
        angle0 = finite_float(angle0, "angle0")
        angular_rate = finite_float(angular_rate, "angular_rate")
        return cls(offset=(cx, cy, angle0), rate=(0.0, 0.0, angular_rate),
                   amplitude=(ax, ay, 0.0), frequency=(frequency, frequency, 0.0),
                   phase=(0.0, -math.pi / 2, 0.0))

    @classmethod
    def paper(cls) -> "HarmonicReference":
        """The ellipse (4.2) of the paper."""
        return cls.ellipse()

    def kernel_vector(self) -> np.ndarray:
        """The floats the kernels read: kind, the number of distinct frequencies, offsets, rates,
        then the harmonics grouped by frequency (see ``_kernels.harmonic_reference``)."""
        return self._vector

    def evaluate(self, t):
        """``q0(t), q0'(t), q0''(t)``, each of shape ``np.shape(t) + (3,)``."""
        comps = _kernels.harmonic_reference(np.asarray(t, dtype=float), self._vector)
        return tuple(np.stack([c[k] for c in comps], axis=-1) for k in range(3))

    def bounds(self) -> ReferenceBounds:
        r"""Bounds (2.7) on the rates and accelerations over all t.

        With one harmonic per axis these are the exact suprema. With several, each is the sum
        :math:`|v_i| + \sum_k |A_{ik}\omega_{ik}|` (and :math:`\sum_k |A_{ik}|\omega_{ik}^2`), an
        upper bound that is reached only if the harmonics peak together; the conditions (3.3)
        and (3.19) need upper bounds, so they stay valid, and may be conservative.
        """
        amp, freq = np.abs(self._table("amplitude")), np.abs(self._table("frequency"))
        v = np.abs(self.rate) + (amp * freq).sum(axis=1)
        acc = (amp * freq ** 2).sum(axis=1)
        return ReferenceBounds(eta1=float(max(v[0], v[1])), eta2=float(v[2]), zeta1=float(max(acc[0], acc[1])),
                               zeta2=float(acc[2]))


def _floats(values, name: str) -> np.ndarray:
    """``values`` as a float array, or a TypeError naming ``name``."""
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be real numbers, got {values!r}.") from None


def _pair(values, name: str) -> tuple:
    """Two finite numbers, or an error naming ``name``."""
    try:
        first, second = values
    except (TypeError, ValueError):
        raise TypeError(f"`{name}` must be two real numbers, got {values!r}.") from None
    return vector3((first, second, 0.0), name)[:2]


def _hermite_coefficients(step, y, dy, ddy):
    """Coefficients (n, 6) of the quintics in s = t - t_k matching value, rate and acceleration
    at both ends of each interval of length ``step`` (``y, dy, ddy``: shape (n + 1,))."""
    y0, y1, d0, d1, a0, a1 = y[:-1], y[1:], dy[:-1], dy[1:], ddy[:-1], ddy[1:]
    h = step
    c2 = 0.5 * a0
    r0 = y1 - (y0 + d0 * h + c2 * h * h)   # what the cubic and higher terms must add at s = h
    r1 = d1 - (d0 + a0 * h)
    r2 = a1 - a0
    c3 = (10.0 * r0 - 4.0 * r1 * h + 0.5 * r2 * h * h) / h ** 3
    c4 = (-15.0 * r0 + 7.0 * r1 * h - r2 * h * h) / h ** 4
    c5 = (6.0 * r0 - 3.0 * r1 * h + 0.5 * r2 * h * h) / h ** 5
    return np.stack([y0, d0, c2, c3, c4, c5], axis=-1)


def _on_grid(function, grid):
    """``function`` called once on the whole grid, if it works with an array of times (each of
    ``q0, q0', q0''`` three components that broadcast against the grid); otherwise None, and the
    caller samples it time by time."""
    try:
        with np.errstate(all="ignore"):
            out = function(grid)
        tables = [np.stack([np.broadcast_to(np.asarray(c, dtype=float), grid.shape) for c in part], axis=-1)
                  for part in out]
    except Exception:  # noqa: BLE001 - any failure: sample time by time, which reports errors clearly
        return None
    if len(tables) != 3 or any(t.shape != grid.shape + (3,) for t in tables):
        return None
    return tables


class SampledReference:
    r"""A reference sampled once on a uniform grid and interpolated with its two derivatives.

    On each interval of the grid every axis is the quintic that matches the samples' values,
    rates and accelerations at both ends, so the reference, its rate and its acceleration are
    continuous, and the compiled integrator evaluates them as fast as a harmonic. Build one with
    :meth:`from_function` (a reference or a function that gives ``q0, q0', q0''``; the error of
    the interpolant falls as ``step^6`` in the value and ``step^4`` in the acceleration) or with
    :meth:`from_samples` (positions only; the derivatives come from an interpolating quintic
    spline).

    Parameters
    ----------
    step : float
        Grid spacing, s. The grid is ``t0, t0 + step, ..., t0 + n step``.
    q, dq, ddq : array_like, shape (n + 1, 3)
        The reference, its rate and its acceleration at the grid points.
    t0 : float
        Start of the grid, s.
    t_end : float, optional
        The grid's last time as the samples give it (``t0 + n step`` by default); it may differ
        from that by rounding only (at most 1e-9 step), and :attr:`span` ends there.

    Examples
    --------
    A figure-eight given as a function, sampled every 10 ms for 30 s:

    >>> import numpy as np
    >>> def eight(t):
    ...     return ((20 * np.sin(t), 10 * np.sin(2 * t), 0.0), (20 * np.cos(t), 20 * np.cos(2 * t), 0.0),
    ...             (-20 * np.sin(t), -40 * np.sin(2 * t), 0.0))
    >>> ref = SampledReference.from_function(eight, t_final=30.0, step=0.01)
    >>> ref.span, bool(np.allclose(ref.evaluate(1.234)[2], eight(1.234)[2], atol=1e-7))
    ((0.0, 30.0), True)
    """

    def __init__(self, step: float, q, dq, ddq, t0: float = 0.0, t_end: float | None = None) -> None:
        step = positive_float(step, "step")
        t0 = finite_float(t0, "t0")
        tables = []
        for name, value in (("q", q), ("dq", dq), ("ddq", ddq)):
            try:
                array = np.array(value, dtype=float)
            except (TypeError, ValueError):
                raise TypeError(f"`{name}` must be an array of real numbers of shape (n + 1, 3).") from None
            if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < 2:
                raise ValueError(f"`{name}` must have shape (n + 1, 3) with n >= 1, got shape {array.shape}.")
            if not np.all(np.isfinite(array)):
                raise ValueError(f"`{name}` must be finite; it contains NaN or infinite values.")
            tables.append(array)
        if len({a.shape for a in tables}) > 1:
            raise ValueError(f"`q`, `dq` and `ddq` must have one shape, got {[a.shape for a in tables]}.")
        self.step, self.t0 = step, t0
        self.n = tables[0].shape[0] - 1
        grid_end = t0 + self.n * step
        self.t_end = grid_end if t_end is None else finite_float(t_end, "t_end")
        if abs(self.t_end - grid_end) > 1e-9 * step:
            raise ValueError(f"`t_end` {self.t_end!r} is not the grid's end t0 + n step = {grid_end!r}.")
        coeff = np.stack([_hermite_coefficients(step, *(a[:, i] for a in tables)) for i in range(3)], axis=1)
        self._vector = np.concatenate([[SAMPLED, self.n, t0, step], coeff.ravel()])  # the RS_* slots of _layout
        self._vector.flags.writeable = False

    @classmethod
    def from_function(cls, function, t_final: float, step: float = 0.01, t0: float = 0.0) -> "SampledReference":
        r"""Sample ``function`` (a reference with ``evaluate``, or ``t -> (q0, q0', q0'')``) on
        ``[t0, t_final]`` every ``step`` seconds (the last interval ends at or after ``t_final``).

        For a function with frequencies up to :math:`\omega`, ``step`` well below
        :math:`1/\omega` keeps the interpolation error of the acceleration near
        :math:`(\omega\,\mathrm{step})^4/1000` of its amplitude (compare with the function itself
        before trusting digits beyond that).
        """
        t_final = finite_float(t_final, "t_final")
        step = positive_float(step, "step")
        t0 = finite_float(t0, "t0")
        if not t_final > t0:
            raise ValueError(f"`t_final` must be after `t0` ({t0!r}), got {t_final!r}.")
        n = int(math.ceil((t_final - t0) / step - 1e-9))
        if n > 10_000_000:
            raise ValueError(f"`step` {step!r} gives {n} intervals on [{t0}, {t_final}]; at most 1e7 are allowed.")
        grid = t0 + step * np.arange(n + 1)
        if hasattr(function, "evaluate"):
            q, dq, ddq = function.evaluate(grid)
        else:
            values = _on_grid(function, grid)
            q, dq, ddq = values if values is not None else CallableReference(function).evaluate(grid)
        return cls(step, q, dq, ddq, t0=t0)

    @classmethod
    def from_samples(cls, t, q) -> "SampledReference":
        """Interpolate positions ``q`` (shape (n + 1, 3)) given at uniformly spaced times ``t``.

        The rates and accelerations at the samples are those of the not-a-knot quintic spline
        through them (``scipy.interpolate.make_interp_spline(t, q, k=5)``), so the reference is
        that spline; it needs at least 6 samples.
        """
        t = _floats(t, "t")
        if t.ndim != 1 or t.size < 6:
            raise ValueError(f"`t` must be one-dimensional with at least 6 samples, got shape {t.shape}.")
        if not np.all(np.isfinite(t)):
            raise ValueError("`t` must be finite.")
        step = (t[-1] - t[0]) / (t.size - 1)
        if not step > 0 or np.max(np.abs(np.diff(t) - step)) > 1e-9 * max(step, abs(t[-1])):
            raise ValueError("`t` must be uniformly spaced and increasing (one step between all samples).")
        q = _floats(q, "q")
        if q.shape != (t.size, 3):
            raise ValueError(f"`q` must have shape ({t.size}, 3), one row per time, got shape {q.shape}.")
        if not np.all(np.isfinite(q)):
            raise ValueError("`q` must be finite; it contains NaN or infinite values.")
        from scipy.interpolate import make_interp_spline

        spline = make_interp_spline(t, q, k=5)
        return cls(step, q, spline(t, 1), spline(t, 2), t0=float(t[0]), t_end=float(t[-1]))

    @property
    def span(self) -> tuple:
        """``(t0, t_end)``: the times the grid covers, s."""
        return (self.t0, self.t_end)

    def kernel_vector(self) -> np.ndarray:
        """The floats the kernels read: kind, n, t0, step, then 18 coefficients per interval."""
        return self._vector

    def evaluate(self, t):
        """``q0(t), q0'(t), q0''(t)``, each of shape ``np.shape(t) + (3,)``; t outside :attr:`span`
        extends the first or last interval's quintic."""
        t = np.asarray(t, dtype=float)
        k = np.clip(np.floor((t - self.t0) / self.step), 0, self.n - 1).astype(np.int64)
        s = t - (self.t0 + k * self.step)
        b = RS_COEFFICIENTS + INTERVAL_SIZE * k
        comps = [_kernels.quintic_segment(self._vector, b + QUINTIC_SIZE * i, s) for i in range(3)]
        return tuple(np.stack([c[d] for c in comps], axis=-1) for d in range(3))

    def bounds(self, points_per_step: int = 16) -> ReferenceBounds:
        """Bounds (2.7) as maxima over ``points_per_step`` equally spaced times in each interval
        (and the grid points); a maximum between them can exceed these by a little."""
        points_per_step = integer(points_per_step, "points_per_step", 1)
        t = self.t0 + self.step * np.arange(self.n * points_per_step + 1) / points_per_step
        _, dq0, ddq0 = self.evaluate(t)
        return ReferenceBounds(eta1=float(np.abs(dq0[:, :2]).max()), eta2=float(np.abs(dq0[:, 2]).max()),
                               zeta1=float(np.abs(ddq0[:, :2]).max()), zeta2=float(np.abs(ddq0[:, 2]).max()))

    def __repr__(self) -> str:
        return f"SampledReference(span={self.span}, step={self.step!r}, intervals={self.n})"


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
        if self.known_bounds is not None and not isinstance(self.known_bounds, ReferenceBounds):
            raise TypeError(f"`known_bounds` must be a ReferenceBounds or None, got {self.known_bounds!r}.")

    def evaluate(self, t):
        """``q0(t), q0'(t), q0''(t)``; for an array ``t`` each has shape ``t.shape + (3,)``."""
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim == 0:
            return self._evaluate_scalar(float(t_arr))
        rows = [self._evaluate_scalar(float(tk)) for tk in t_arr.ravel()]
        return tuple(np.array([r[k] for r in rows]).reshape(t_arr.shape + (3,)) for k in range(3))

    def _evaluate_scalar(self, t: float):
        try:
            values = self.function(t)
        except Exception as exc:  # the reference's own failure, named with where it happened
            raise ValueError(f"`function` of the reference raised {type(exc).__name__} at t={t}: {exc}") from exc
        try:
            q0, dq0, ddq0 = values
        except (TypeError, ValueError) as exc:
            raise ValueError(f"`function` of the reference must return (q0, dq0, ddq0) at t={t}: {exc}") from exc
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

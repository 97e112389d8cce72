"""Physical parameters of the three-wheeled omnidirectional robot with a displaced mass center.

The numbering of equations follows Andreev & Peregudova (2020); "(4.1)" is the paper's parameter set.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._layout import PARAMETER_FIELDS as KERNEL_FIELDS  # the P_* slots of the kernels' parameter vector
from ._validation import finite_float, nonnegative_float, positive_float

__all__ = ["RobotParameters"]



@dataclasses.dataclass(frozen=True)
class RobotParameters:
    r"""Mass, geometry and motor parameters of the robot (paper, Sect. 2 and Eq. (4.1)).

    Parameters
    ----------
    m0 : float
        Mass of the platform, kg.
    m1 : float
        Mass of one wheel, kg.
    r : float
        Wheel radius, m.
    a : float
        Distance from the platform center C to each wheel center, m.
    d : float
        Distance from C to the platform's mass center C0, m (``d = 0``: centered mass).
    alpha : float
        Angle between the body axis Cx1 and the vector CC0, rad.
    rho0 : float
        Radius of inertia of the platform about the vertical axis through C0, m.
    rho1 : float
        Radius of inertia of a wheel about the vertical axis through its center, m.
    rho3 : float
        Radius of inertia of a wheel about its rotation axis, m.
    cv : float
        Back-EMF coefficient of the motor law (2.5), :math:`M_j = c_u u_j - c_v \dot\varphi_j`,
        N·m·s. It sets the damping :math:`h = 3 c_v / (2 r^2)`.
    cu : float, default 1.0
        Torque per volt of the motor law (2.5), N·m/V. The paper does not give it; it only
        scales the voltages :math:`u_j = r U_j / c_u` and enters nothing else.

    Notes
    -----
    The derived mass-inertia parameters of Sect. 2 are properties:

    .. math::

        m_s = m_0 + 3 m_1, \qquad m_2 = \frac{3 m_1 \rho_3^2}{2 r^2}, \qquad m = m_s + m_2,

        I_s = m_0 (d^2 + \rho_0^2) + 3 m_1 (\rho_1^2 + a^2) + \frac{3 m_1 \rho_3^2 a^2}{r^2},
        \qquad h = \frac{3 c_v}{2 r^2}.

    Examples
    --------
    >>> p = RobotParameters.paper()
    >>> round(p.m, 4), round(p.m2, 4), round(p.Is, 4), round(p.h, 6)
    (23.735, 0.735, 0.9149, 9.0)
    >>> p.with_damping(30.0).h
    30.0
    """

    m0: float
    m1: float
    r: float
    a: float
    d: float
    alpha: float
    rho0: float
    rho1: float
    rho3: float
    cv: float
    cu: float = 1.0

    def __post_init__(self) -> None:
        for name in ("m0", "m1", "r", "a", "rho0", "rho1", "rho3", "cu"):
            object.__setattr__(self, name, positive_float(getattr(self, name), name))
        object.__setattr__(self, "d", nonnegative_float(self.d, "d"))
        object.__setattr__(self, "alpha", finite_float(self.alpha, "alpha"))
        object.__setattr__(self, "cv", nonnegative_float(self.cv, "cv"))

    # ----------------------------------------------------------------- constructors
    @classmethod
    def paper(cls, *, h: float | None = None) -> "RobotParameters":
        """The parameter set (4.1) of the paper.

        The OCR copy prints ``cv = 6 · 10 N·m·s`` with the exponent lost; section 4's
        ``h = 9 N·s/m`` and ``h = 3 cv / (2 r^2)`` fix ``cv = 6e-2``.

        Parameters
        ----------
        h : float, optional
            Damping to use instead of the paper's 9 N·s/m (sets ``cv`` accordingly).
        """
        params = cls(m0=20.0, m1=1.0, r=0.1, a=0.25, d=0.05, alpha=math.pi / 6,
                     rho0=0.17, rho1=0.05, rho3=0.07, cv=6e-2)
        # cv is set through h = 9 so that h comes out as exactly 9.0 in floating point.
        return params.with_damping(9.0 if h is None else h)

    def replace(self, **fields) -> "RobotParameters":
        """A copy with some physical fields changed, each checked as in the constructor.

        Any field of the class may be given (``m0, m1, r, a, d, alpha, rho0, rho1, rho3, cv,
        cu``), and also ``h``, the damping, which sets ``cv = 2 r^2 h / 3`` after the other fields
        (so ``replace(r=0.12, h=9.0)`` keeps h = 9 with the new radius). The derived parameters
        (``m``, ``m2``, ``Is``, ``h``, ...) follow from the fields; give ``cv`` or ``h``, not both.

        Examples
        --------
        >>> p = RobotParameters.paper().replace(d=0.0, m0=30.0)   # a heavier, centered platform
        >>> p.m0d, p.h
        (0.0, 9.0)
        >>> RobotParameters.paper().replace(mass=3.0)
        Traceback (most recent call last):
        ...
        TypeError: `replace` got an unknown field 'mass'; the fields are m0, m1, r, a, d, alpha, rho0, rho1, rho3, cv, cu, and h (the damping).
        """
        names = [f.name for f in dataclasses.fields(self)]
        unknown = [k for k in fields if k not in names and k != "h"]
        if unknown:
            raise TypeError(f"`replace` got an unknown field {unknown[0]!r}; the fields are "
                            f"{', '.join(names)}, and h (the damping).")
        if "h" in fields and "cv" in fields:
            raise TypeError("`replace` takes the damping as `cv` or as `h`, not both.")
        given_h = "h" in fields
        h = fields.pop("h", None)
        out = dataclasses.replace(self, **fields)
        return out.with_damping(h) if given_h else out

    def with_damping(self, h: float) -> "RobotParameters":
        """A copy whose damping is ``h`` (N·s/m), through ``cv = 2 r^2 h / 3``."""
        h = nonnegative_float(h, "h")
        return dataclasses.replace(self, cv=2.0 * self.r**2 * h / 3.0)

    # ----------------------------------------------------------------- derived parameters
    @property
    def ms(self) -> float:
        """Mass of the rigid bodies, :math:`m_s = m_0 + 3 m_1`."""
        return self.m0 + 3.0 * self.m1

    @property
    def m2(self) -> float:
        r"""Wheel spin inertia seen by translation, :math:`m_2 = 3 m_1 \rho_3^2 / (2 r^2)`."""
        return 3.0 * self.m1 * self.rho3**2 / (2.0 * self.r**2)

    @property
    def m(self) -> float:
        """Translational inertia, :math:`m = m_s + m_2`."""
        return self.ms + self.m2

    @property
    def Is(self) -> float:
        """Rotational inertia about the vertical axis through C, wheel spin included."""
        return (self.m0 * (self.d**2 + self.rho0**2) + 3.0 * self.m1 * (self.rho1**2 + self.a**2)
                + 3.0 * self.m1 * self.rho3**2 * self.a**2 / self.r**2)

    @property
    def h(self) -> float:
        """Damping of the world-frame model, :math:`h = 3 c_v / (2 r^2)`, N·s/m."""
        return 3.0 * self.cv / (2.0 * self.r**2)

    @property
    def m0d(self) -> float:
        """First moment of the platform mass about C, :math:`m_0 d`."""
        return self.m0 * self.d

    def c(self, q3):
        r""":math:`c(q_3) = m_0 d \cos(\alpha + q_3)`; accepts arrays."""
        return self.m0d * np.cos(self.alpha + np.asarray(q3, dtype=float))

    def s(self, q3):
        r""":math:`s(q_3) = m_0 d \sin(\alpha + q_3)`; accepts arrays."""
        return self.m0d * np.sin(self.alpha + np.asarray(q3, dtype=float))

    def kernel_vector(self) -> np.ndarray:
        """The parameters the compiled kernels read, in the order of ``KERNEL_FIELDS``."""
        return np.array([getattr(self, name) for name in KERNEL_FIELDS], dtype=float)

    def as_dict(self) -> dict:
        """Physical fields and derived parameters as a plain dict (for records and JSON)."""
        out = dataclasses.asdict(self)
        out.update(ms=self.ms, m2=self.m2, m=self.m, Is=self.Is, h=self.h)
        return out

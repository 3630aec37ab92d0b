"""The 2-link planar elbow arm: parameters and dynamics (paper eq. 1, Table I).

This module is the single source of truth for the arm's dynamics.  The plant
block, each controller's internal model and the fast engines all evaluate the
formulas below (the fast engines compile the very same scalar kernels), so a
formula is written, and fixed, in exactly one place.

The model is Spong's planar elbow in the vertical plane: ``q1`` is measured
from the horizontal, ``q2`` relative to link 1, gravity acts along ``-y``.
With the lumped constants (see :meth:`ArmParams.lumped`)

.. math::

    a_1 = m_1 l_{c1}^2 + m_2 (l_1^2 + l_{c2}^2) + I_1 + I_2,\\quad
    a_2 = m_2 l_1 l_{c2},\\quad a_3 = m_2 l_{c2}^2 + I_2,

    b_1 = (m_1 l_{c1} + m_2 l_1) g,\\quad b_2 = m_2 l_{c2} g,

the terms of :math:`D(q)\\ddot q + C(q,\\dot q)\\dot q + G(q) = u + d` are

.. math::

    D = \\begin{bmatrix} a_1 + 2a_2\\cos q_2 & a_3 + a_2\\cos q_2 \\\\
                         a_3 + a_2\\cos q_2 & a_3 \\end{bmatrix},\\quad
    C = \\begin{bmatrix} h\\dot q_2 & h(\\dot q_1+\\dot q_2) \\\\
                         -h\\dot q_1 & 0 \\end{bmatrix},\\quad
    G = \\begin{bmatrix} b_1\\cos q_1 + b_2\\cos(q_1+q_2) \\\\
                         b_2\\cos(q_1+q_2)\\end{bmatrix},

with :math:`h = -a_2 \\sin q_2`.  ``C`` is the Christoffel form, so
:math:`\\dot D - 2C` is skew-symmetric.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from numbers import Real

import numpy as np

__all__ = [
    "ArmParams",
    "mass_matrix",
    "coriolis_matrix",
    "gravity",
    "kinetic_energy",
    "potential_energy",
    "total_energy",
    "forward_dynamics",
    "inverse_dynamics",
    "forward_kinematics",
]

# Non-physical beyond this (kg, m, kg m^2, m/s^2): refused before it can
# overflow the dynamics.
_PARAM_LIMIT = 1e6

#: Smallest det D / (trace D)^2 accepted over all poses (about a condition
#: number of 1e12: beyond it D^-1 loses most of its digits).
_DET_RATIO_MIN = 1e-12

_FIELDS_POSITIVE = ("m1", "m2", "l1", "l2", "lc1", "lc2")


@dataclasses.dataclass(frozen=True)
class ArmParams:
    """Physical parameters of the planar elbow arm (paper Table I).

    Parameters
    ----------
    m1, m2 : float
        Link masses in kg (default 1.0).
    I1, I2 : float
        Link moments of inertia about their centres of mass in kg m^2
        (default 0.25).
    l1, l2 : float
        Link lengths in m (default 0.5).
    lc1, lc2 : float
        Distance from each joint to its link's centre of mass in m
        (default 0.25); must satisfy ``0 < lc <= l``.
    g : float
        Gravitational acceleration in m/s^2 (default 9.81; 0 gives the arm
        in the horizontal plane).
    payload : float
        Point mass in kg at the tip of link 2 (default 0).  It is folded into
        the effective link-2 constants by :meth:`effective`.

    Raises
    ------
    TypeError
        If a parameter is not a real number.
    ValueError
        If a parameter is not finite or above 1e6, a mass or length is not
        positive, ``lc > l``, an inertia or the payload is negative, or
        ``g < 0``.

    Examples
    --------
    >>> import manipctl as mc
    >>> arm = mc.ArmParams()
    >>> arm.with_payload(0.5).payload
    0.5
    """

    #: The arm family a law can declare it is written for
    #: (:class:`~manipctl.laws.base.ControlLaw` ``arms=``): the planar elbow arm.
    family = "planar"

    m1: float = 1.0
    m2: float = 1.0
    I1: float = 0.25
    I2: float = 0.25
    l1: float = 0.5
    l2: float = 0.5
    lc1: float = 0.25
    lc2: float = 0.25
    g: float = 9.81
    payload: float = 0.0

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, bool) or not isinstance(value, Real):
                raise TypeError(
                    f"arm parameter {field.name} must be a real number, "
                    f"got {type(value).__name__}")
            try:
                value = float(value)
            except OverflowError:   # a huge int: a clear ValueError
                value = math.inf
            if not math.isfinite(value):
                raise ValueError(
                    f"arm parameter {field.name} must be finite, got {value}")
            if abs(value) > _PARAM_LIMIT:
                raise ValueError(
                    f"arm parameter {field.name} = {value:g} is too large: "
                    f"at most {_PARAM_LIMIT:g}")
            object.__setattr__(self, field.name, value)
        for name in _FIELDS_POSITIVE:
            if getattr(self, name) <= 0:
                raise ValueError(
                    f"arm parameter {name} must be positive, "
                    f"got {getattr(self, name)}")
        for name in ("I1", "I2", "payload", "g"):
            if getattr(self, name) < 0:
                raise ValueError(
                    f"arm parameter {name} must be non-negative, "
                    f"got {getattr(self, name)}")
        for lc, l in (("lc1", "l1"), ("lc2", "l2")):
            if getattr(self, lc) > getattr(self, l):
                raise ValueError(
                    f"arm parameter {lc}={getattr(self, lc)} must not exceed "
                    f"{l}={getattr(self, l)} (the centre of mass lies on the "
                    "link)")
        # D(q) must be invertible, with room to spare, in every pose: a
        # link with (almost) no inertia about its joint makes the forward
        # dynamics meaningless, whatever the tolerances.  With the lumped
        # constants, det D = a3 (a1 - a3) - a2^2 cos^2 q2 is smallest at
        # cos q2 = +-1 and trace D largest at cos q2 = sign(a2).
        a1, a2, a3, _, _ = self.lumped()
        det_min = a3 * (a1 - a3) - a2 * a2
        trace_max = a1 + 2.0 * abs(a2) + a3
        if not det_min > _DET_RATIO_MIN * trace_max * trace_max:
            raise ValueError(
                "arm parameters give a mass matrix D(q) that is singular or "
                f"nearly so in some pose (condition number above "
                f"{1 / _DET_RATIO_MIN:.0e}): each link needs inertia about "
                "its joint, m1*lc1^2 + I1 and m2*lc2^2 + I2 not negligible "
                "against the whole arm's")

    def with_payload(self, mass):
        """Return a copy carrying a tip payload of `mass` kg.

        Parameters
        ----------
        mass : float
            Payload mass in kg, non-negative.

        Returns
        -------
        ArmParams
        """
        return dataclasses.replace(self, payload=mass)

    def effective(self):
        """Return the equivalent arm with the payload merged into link 2.

        The tip mass moves link 2's centre of mass outwards and adds to its
        inertia about the new centre (parallel-axis theorem).

        Returns
        -------
        ArmParams
            Parameters with ``payload = 0`` describing the same dynamics.
        """
        if self.payload == 0:
            return self
        mp = self.payload
        m2 = self.m2 + mp
        lc2 = (self.m2 * self.lc2 + mp * self.l2) / m2
        I2 = (self.I2 + self.m2 * (self.lc2 - lc2) ** 2
              + mp * (self.l2 - lc2) ** 2)
        return dataclasses.replace(self, m2=m2, lc2=lc2, I2=I2, payload=0.0)

    # -- the model interface every control law sees (``arm`` argument) ----
    #: Number of joints.
    n = 2

    @functools.cached_property
    def _k(self):
        return self.lumped()

    def constants(self):
        """The lumped constants as a float array (what compiled engines read).

        Returns
        -------
        ndarray, shape (5,)
        """
        return np.array(self._k)

    def mass(self, q):
        """D(q), eq. 1, without argument checks (the control laws' hot path).

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint angles in rad.

        Returns
        -------
        ndarray, shape (2, 2)
        """
        d11, d12, d22 = mass_terms(self._k, q[1])
        return np.array([[d11, d12], [d12, d22]])

    def coriolis(self, q, dq):
        """The matrix C(q, q') of eq. 1 (Christoffel form), without checks.

        Parameters
        ----------
        q, dq : ndarray, shape (2,)
            Joint angles (rad) and velocities (rad/s).

        Returns
        -------
        ndarray, shape (2, 2)
        """
        h = -self._k[1] * math.sin(q[1])
        return np.array([[h * dq[1], h * (dq[0] + dq[1])], [-h * dq[0], 0.0]])

    def gravity(self, q):
        """G(q) of eq. 1, without argument checks.

        Parameters
        ----------
        q : ndarray, shape (2,)
            Joint angles in rad.

        Returns
        -------
        ndarray, shape (2,)
        """
        return np.array(gravity_terms(self._k, q[0], q[1]))

    def computed_torque(self, q, dq, w, v):
        """``D(q) v + C(q, q') w + G(q)``, without checks (one call, no temporaries).

        The model-based torque of computed-torque and Slotine-Li laws:
        ``w = v = ...`` gives inverse dynamics (``w = q'``), ``w = xi'``,
        ``v = xi''`` the Slotine-Li feed-forward of eq. 23.

        Parameters
        ----------
        q, dq : ndarray, shape (2,)
            Joint angles (rad) and velocities (rad/s) in D and C.
        w : ndarray, shape (2,)
            The vector C multiplies.
        v : ndarray, shape (2,)
            The vector D multiplies (an acceleration).

        Returns
        -------
        ndarray, shape (2,)
        """
        k = self._k
        d11, d12, d22 = mass_terms(k, q[1])
        c1, c2 = coriolis_apply_terms(k, q[1], dq[0], dq[1], w[0], w[1])
        g1, g2 = gravity_terms(k, q[0], q[1])
        return np.array([d11 * v[0] + d12 * v[1] + c1 + g1,
                         d12 * v[0] + d22 * v[1] + c2 + g2])

    def acceleration(self, q, dq, f):
        """q'' = D^-1 (f - C q' - G) for total torque `f`, without checks.

        Parameters
        ----------
        q, dq, f : ndarray, shape (2,)
            Joint angles, velocities and the applied torque ``u + d``.

        Returns
        -------
        ndarray, shape (2,)
        """
        return np.array(accel_terms(self._k, q[0], q[1], dq[0], dq[1],
                                    f[0], f[1]))

    # -- the rest of the arm protocol (manipctl.model.protocol) -----------
    #: Joint names.
    joint_names = ("joint1", "joint2")

    @property
    def position_limits(self):
        """No joint position limits: ``[[-inf, -inf], [inf, inf]]``."""
        return _no_limits(2, lower=True)

    @property
    def velocity_limits(self):
        """No joint speed limits: ``[inf, inf]``."""
        return _no_limits(2)

    @property
    def torque_limits(self):
        """No joint torque limits: ``[inf, inf]``."""
        return _no_limits(2)

    def forward_dynamics(self, q, dq, u, d=None):
        """Joint accelerations, :func:`forward_dynamics` of this arm.

        Parameters
        ----------
        q, dq, u : array_like, shape (2,)
            Joint angles (rad), velocities (rad/s) and torques (N m).
        d : array_like, shape (2,), optional
            Disturbance torque in N m (default zero).

        Returns
        -------
        ndarray, shape (2,)
        """
        return forward_dynamics(self, q, dq, u, (0.0, 0.0) if d is None else d)

    def inverse_dynamics(self, q, dq, ddq):
        """Joint torques, :func:`inverse_dynamics` of this arm.

        Parameters
        ----------
        q, dq, ddq : array_like, shape (2,)
            Joint angles, velocities and accelerations.

        Returns
        -------
        ndarray, shape (2,)
        """
        return inverse_dynamics(self, q, dq, ddq)

    def kinetic_energy(self, q, dq):
        """Kinetic energy in J, :func:`kinetic_energy` of this arm.

        Parameters
        ----------
        q, dq : array_like, shape (2,)
            Joint angles and velocities.

        Returns
        -------
        float
        """
        return kinetic_energy(self, q, dq)

    def potential_energy(self, q):
        """Potential energy in J, :func:`potential_energy` of this arm.

        Parameters
        ----------
        q : array_like, shape (2,)
            Joint angles.

        Returns
        -------
        float
        """
        return potential_energy(self, q)

    def total_energy(self, q, dq):
        """Total energy in J, :func:`total_energy` of this arm.

        Parameters
        ----------
        q, dq : array_like, shape (2,)
            Joint angles and velocities.

        Returns
        -------
        float
        """
        return total_energy(self, q, dq)

    def lumped(self):
        """Return the lumped constants ``(a1, a2, a3, b1, b2)`` of the model.

        These five numbers determine D, C and G completely (see the module
        docstring); the payload is included.

        Returns
        -------
        tuple of float
        """
        p = self.effective()
        a1 = p.m1 * p.lc1**2 + p.m2 * (p.l1**2 + p.lc2**2) + p.I1 + p.I2
        a2 = p.m2 * p.l1 * p.lc2
        a3 = p.m2 * p.lc2**2 + p.I2
        b1 = (p.m1 * p.lc1 + p.m2 * p.l1) * p.g
        b2 = p.m2 * p.lc2 * p.g
        return (a1, a2, a3, b1, b2)


def _no_limits(n, lower=False):
    """Read-only infinite limits (shape (2, n) with `lower`, else (n,))."""
    arr = (np.array([[-np.inf] * n, [np.inf] * n]) if lower
           else np.full(n, np.inf))
    arr.setflags(write=False)
    return arr


# ---------------------------------------------------------------------------
# Scalar kernels.  Plain-float arithmetic on purpose: they are the hot path of
# every simulation, numba compiles them unchanged for the fast engine, and
# they never allocate.  Everything else in the package calls these.
# ---------------------------------------------------------------------------

def mass_terms(k, q2):
    """Return ``(D11, D12, D22)`` for lumped constants `k` (kernel)."""
    c2 = math.cos(q2)
    return k[0] + 2.0 * k[1] * c2, k[2] + k[1] * c2, k[2]


def coriolis_vector_terms(k, q2, dq1, dq2):
    """Return ``C(q, dq) @ dq`` as two floats (kernel)."""
    h = -k[1] * math.sin(q2)
    return h * dq2 * dq1 + h * (dq1 + dq2) * dq2, -h * dq1 * dq1


def coriolis_apply_terms(k, q2, dq1, dq2, v1, v2):
    """Return ``C(q, dq) @ v`` as two floats (kernel)."""
    h = -k[1] * math.sin(q2)
    return h * dq2 * v1 + h * (dq1 + dq2) * v2, -h * dq1 * v1


def gravity_terms(k, q1, q2):
    """Return ``G(q)`` as two floats (kernel)."""
    c12 = math.cos(q1 + q2)
    return k[3] * math.cos(q1) + k[4] * c12, k[4] * c12


def accel_terms(k, q1, q2, dq1, dq2, f1, f2):
    """Return ``D(q)^-1 (f - C dq - G)`` as two floats (kernel).

    `f` is the total applied torque ``u + d``.
    """
    d11, d12, d22 = mass_terms(k, q2)
    c1, c2 = coriolis_vector_terms(k, q2, dq1, dq2)
    g1, g2 = gravity_terms(k, q1, q2)
    r1 = f1 - c1 - g1
    r2 = f2 - c2 - g2
    det = d11 * d22 - d12 * d12
    return (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det


def solve_mass_terms(k, q2, r1, r2):
    """Return ``D(q)^-1 r`` as two floats (kernel)."""
    d11, d12, d22 = mass_terms(k, q2)
    det = d11 * d22 - d12 * d12
    return (d22 * r1 - d12 * r2) / det, (d11 * r2 - d12 * r1) / det


# ---------------------------------------------------------------------------
# Array API (validated; for users, tests and analysis)
# ---------------------------------------------------------------------------

def _check_params(params):
    if params is None:
        return ArmParams()
    if not isinstance(params, ArmParams):
        raise TypeError(
            f"params must be an ArmParams, got {type(params).__name__}")
    return params


def _vec2(name, value):
    from .._validate import float_array
    arr = float_array(name, value, "a sequence of 2 real numbers")
    if arr.shape != (2,):
        raise ValueError(
            f"{name} must have shape (2,), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def mass_matrix(params, q):
    """Inertia matrix D(q) of eq. 1.

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,)
        Joint angles in rad.

    Returns
    -------
    ndarray, shape (2, 2)
        Symmetric positive definite inertia matrix in kg m^2.
    """
    k = _check_params(params).lumped()
    q = _vec2("q", q)
    d11, d12, d22 = mass_terms(k, q[1])
    return np.array([[d11, d12], [d12, d22]])


def coriolis_matrix(params, q, dq):
    """Coriolis and centrifugal matrix C(q, q') of eq. 1 (Christoffel form).

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,)
        Joint angles in rad.
    dq : array_like, shape (2,)
        Joint velocities in rad/s.

    Returns
    -------
    ndarray, shape (2, 2)
        The matrix C with ``D' - 2C`` skew-symmetric.
    """
    k = _check_params(params).lumped()
    q = _vec2("q", q)
    dq = _vec2("dq", dq)
    h = -k[1] * math.sin(q[1])
    return np.array([[h * dq[1], h * (dq[0] + dq[1])], [-h * dq[0], 0.0]])


def gravity(params, q):
    """Gravity torque vector G(q) of eq. 1.

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,)
        Joint angles in rad.

    Returns
    -------
    ndarray, shape (2,)
        Gravity torques in N m.
    """
    k = _check_params(params).lumped()
    q = _vec2("q", q)
    return np.array(gravity_terms(k, q[0], q[1]))


def kinetic_energy(params, q, dq):
    """Kinetic energy ``0.5 dq' D(q) dq`` in J.

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,)
        Joint angles in rad.
    dq : array_like, shape (2,)
        Joint velocities in rad/s.

    Returns
    -------
    float
    """
    dq = _vec2("dq", dq)
    return 0.5 * float(dq @ mass_matrix(params, q) @ dq)


def potential_energy(params, q):
    """Gravitational potential energy in J (zero with both links horizontal).

    The gradient of this function is G(q).

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,)
        Joint angles in rad.

    Returns
    -------
    float
    """
    k = _check_params(params).lumped()
    q = _vec2("q", q)
    return k[3] * math.sin(q[0]) + k[4] * math.sin(q[0] + q[1])


def total_energy(params, q, dq):
    """Total mechanical energy (kinetic plus potential) in J.

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,)
        Joint angles in rad.
    dq : array_like, shape (2,)
        Joint velocities in rad/s.

    Returns
    -------
    float
    """
    return kinetic_energy(params, q, dq) + potential_energy(params, q)


def forward_dynamics(params, q, dq, u, d=(0.0, 0.0)):
    """Joint accelerations ``q'' = D^-1 (u + d - C q' - G)`` (eq. 1).

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,)
        Joint angles in rad.
    dq : array_like, shape (2,)
        Joint velocities in rad/s.
    u : array_like, shape (2,)
        Joint torques in N m.
    d : array_like, shape (2,), optional
        Disturbance torque in N m (default zero).

    Returns
    -------
    ndarray, shape (2,)
        Joint accelerations in rad/s^2.
    """
    k = _check_params(params).lumped()
    q, dq, u, d = (_vec2(n, v) for n, v in
                   (("q", q), ("dq", dq), ("u", u), ("d", d)))
    return np.array(accel_terms(k, q[0], q[1], dq[0], dq[1],
                                u[0] + d[0], u[1] + d[1]))


def inverse_dynamics(params, q, dq, ddq):
    """Torques ``D(q) q'' + C(q, q') q' + G(q)`` that produce `ddq` (eq. 1, d = 0).

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,)
        Joint angles in rad.
    dq : array_like, shape (2,)
        Joint velocities in rad/s.
    ddq : array_like, shape (2,)
        Joint accelerations in rad/s^2.

    Returns
    -------
    ndarray, shape (2,)
        Joint torques in N m.
    """
    k = _check_params(params).lumped()
    q, dq, ddq = (_vec2(n, v) for n, v in
                  (("q", q), ("dq", dq), ("ddq", ddq)))
    d11, d12, d22 = mass_terms(k, q[1])
    c1, c2 = coriolis_vector_terms(k, q[1], dq[0], dq[1])
    g1, g2 = gravity_terms(k, q[0], q[1])
    return np.array([d11 * ddq[0] + d12 * ddq[1] + c1 + g1,
                     d12 * ddq[0] + d22 * ddq[1] + c2 + g2])


def forward_kinematics(params, q):
    """Positions of the elbow and the tip in the plane of motion.

    Parameters
    ----------
    params : ArmParams or None
        Arm parameters (None: Table I).
    q : array_like, shape (2,) or (2, N)
        Joint angles in rad; a trajectory may be passed column-wise.

    Returns
    -------
    elbow, tip : ndarray, shape (2,) or (2, N)
        Cartesian ``(x, y)`` positions in m.
    """
    p = _check_params(params)
    try:
        q = np.asarray(q, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"q must be real numbers, got {q!r}") from None
    if q.ndim not in (1, 2) or q.shape[0] != 2:
        raise ValueError(
            f"q must have shape (2,) or (2, N), got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError("q must be finite")
    elbow = np.array([p.l1 * np.cos(q[0]), p.l1 * np.sin(q[0])])
    tip = elbow + np.array([p.l2 * np.cos(q[0] + q[1]),
                            p.l2 * np.sin(q[0] + q[1])])
    return elbow, tip

"""Serial planar arms of n revolute joints, from one symbolic derivation.

:func:`planar_arm` builds a :class:`PlanarArm`: ``n`` links in the vertical
plane, angles as in the paper (``q1`` from the horizontal, joint ``i``
relative to link ``i - 1``), gravity along ``-y``.  Its dynamics

.. math:: D(q)\\ddot q + C(q, \\dot q)\\dot q + G(q) = u + d

come from a sympy Lagrangian (:mod:`manipctl.model._derive`), simplified
with common-subexpression elimination and printed as plain-float Python
kernels: generated once per ``n``, cached in memory and on disk (the
private per-user folder ``planar`` of :func:`manipctl._cachedir.cache_dir`:
``$MANIPCTL_CACHE_DIR/planar``, else ``~/.cache/manipctl/planar``, else the
temp dir; used only when nobody else can write it).  The parameters are arguments of
the kernels (:meth:`PlanarArm.constants`), so one generated module serves
every arm with that many links.

``C`` is the Christoffel form (``D' - 2C`` is skew-symmetric).  With the
defaults (Table I on every link) ``planar_arm(2)`` is the paper's arm
:class:`~manipctl.model.two_link.ArmParams`.

The kernel module (:attr:`PlanarArm.kernels`) is what compiled engines use;
its functions take the constants ``c`` (``PlanarArm.constants()``, length
``4n + 1``: ``m1..mn, l1..ln, lc1..lcn, I1..In, g``), float vectors ``q``,
``dq``, ``f`` of length ``n`` and a preallocated float output ``out``::

    mass_k(c, q, out)                  # out (n, n) <- D(q)
    coriolis_k(c, q, dq, out)          # out (n, n) <- C(q, dq)
    coriolis_vector_k(c, q, dq, out)   # out (n,)   <- C(q, dq) @ dq
    gravity_k(c, q, out)               # out (n,)   <- G(q)
    potential_k(c, q)                  # -> float, potential energy
    acceleration_k(c, q, dq, f, out)   # out (n,)   <- D^-1 (f - C dq - G)

plus the module constants ``N``, ``N_CONSTANTS`` and ``CONSTANTS`` (the
names).  They use only ``math`` and numpy indexing, never sympy, and
compile unchanged with ``numba.njit``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from numbers import Integral, Real

import numpy as np

from . import _derive
from .two_link import _PARAM_LIMIT, ArmParams, _no_limits

__all__ = ["PlanarArm", "planar_arm", "N_MAX"]

#: Most links accepted (the symbolic work grows like n^3; up to this bound a
#: first generation takes seconds, later ones read the cache).
N_MAX = _derive.N_MAX
#: Names of the generated kernels (attributes of :func:`generated_kernels`).
KERNEL_NAMES = _derive.KERNEL_NAMES
#: The file that generates the kernels: compiled code calling them depends
#: on its text (the fast engine's cache key includes it).
KERNELS_SOURCE = _derive.__file__


def generated_kernels(n):
    """The generated kernel module of a planar arm of `n` links.

    What :attr:`PlanarArm.kernels` returns, by number of links: the
    plain-float functions ``mass_k``, ``coriolis_k``, ... (see
    :data:`KERNEL_NAMES`) and ``KEY``, the hash of their text.

    Parameters
    ----------
    n : int
        Number of links (1 to :data:`N_MAX`).

    Returns
    -------
    module
    """
    return _derive.kernels(n)

#: Table I, for every link.
DEFAULTS = {"masses": 1.0, "lengths": 0.5, "com": 0.25, "inertias": 0.25}

_PER_LINK = ("masses", "lengths", "com", "inertias")


def _check_n(n):
    if isinstance(n, bool) or not isinstance(n, Integral):
        raise TypeError(
            f"planar arm n (number of links) must be an integer, got {n!r}")
    n = int(n)
    if not 1 <= n <= N_MAX:
        raise ValueError(
            f"planar arm n (number of links) must be from 1 to {N_MAX}, "
            f"got {n}")
    return n


def _check_real(name, value):
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(
            f"planar arm {name} must be a real number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:
        raise ValueError(f"planar arm {name} is too large: at most "
                         f"{_PARAM_LIMIT:g}") from None
    if not math.isfinite(value):
        raise ValueError(f"planar arm {name} must be finite, got {value}")
    if abs(value) > _PARAM_LIMIT:
        raise ValueError(f"planar arm {name} = {value:g} is too large: at "
                         f"most {_PARAM_LIMIT:g}")
    return value


def _per_link(name, value, n):
    """`value` (None, a number or n numbers) as a tuple of n floats."""
    if value is None:
        value = DEFAULTS[name]
    if isinstance(value, (str, bytes, dict, set)):
        raise TypeError(f"planar arm {name} must be a number or {n} numbers, "
                        f"got {value!r}")
    if isinstance(value, Real) and not isinstance(value, bool):
        return (_check_real(name, value),) * n
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return _per_link(name, value.item(), n)
    try:
        items = list(value)
    except TypeError:
        raise TypeError(f"planar arm {name} must be a number or {n} numbers, "
                        f"got {value!r}") from None
    if len(items) != n:
        raise ValueError(f"planar arm {name} must have n = {n} entries (one "
                         f"per link), got {len(items)}")
    return tuple(_check_real(f"{name}[{i}]",
                             v.item() if isinstance(v, np.generic) else v)
                 for i, v in enumerate(items))


def _vector(name, value, n):
    from .._validate import real_vector
    return real_vector(name, value, n)


@dataclasses.dataclass(frozen=True)
class PlanarArm:
    """A serial planar arm of `n` revolute joints in the vertical plane.

    Use :func:`planar_arm` to build one.  Per-link parameters are tuples of
    `n` floats (a single number is used for every link; None: Table I).
    The object is immutable and hashable; its dynamics run on kernels
    generated from one symbolic derivation (see the module docstring).

    Parameters
    ----------
    n : int
        Number of links, from 1 to :data:`N_MAX`.
    masses : float or sequence of float, optional
        Link masses in kg (default 1.0 each); positive.
    lengths : float or sequence of float, optional
        Link lengths in m (default 0.5 each); positive.
    com : float or sequence of float, optional
        Distance from each joint to its link's centre of mass in m (default
        0.25 each); ``0 < com <= length``.
    inertias : float or sequence of float, optional
        Moments of inertia about each link's centre of mass in kg m^2
        (default 0.25 each); non-negative.
    g : float
        Gravitational acceleration in m/s^2 (default 9.81; 0: the arm moves
        in a horizontal plane); non-negative.
    payload : float
        Point mass in kg at the tip of the last link (default 0); folded
        into the last link by :meth:`effective`.

    Raises
    ------
    TypeError
        If `n` is not an integer or a parameter is not a real number.
    ValueError
        If `n` is out of range, a per-link parameter has the wrong number of
        entries, a value is not finite or above 1e6, a mass or length is not
        positive, a centre of mass lies off its link, or an inertia, the
        payload or `g` is negative.

    Examples
    --------
    >>> import manipctl as mc
    >>> arm = mc.planar_arm(3)
    >>> arm.mass([0.1, 0.2, 0.3]).shape
    (3, 3)
    """

    #: The arm family a law can declare it is written for
    #: (:class:`~manipctl.laws.base.ControlLaw` ``arms=``): links in one vertical plane.
    family = "planar"

    n: int
    masses: tuple = None
    lengths: tuple = None
    com: tuple = None
    inertias: tuple = None
    g: float = 9.81
    payload: float = 0.0

    def __post_init__(self):
        n = _check_n(self.n)
        object.__setattr__(self, "n", n)
        for name in _PER_LINK:
            object.__setattr__(self, name,
                               _per_link(name, getattr(self, name), n))
        for name in ("g", "payload"):
            object.__setattr__(self, name, _check_real(name, getattr(self, name)))
        for name in ("masses", "lengths", "com"):
            for i, v in enumerate(getattr(self, name)):
                if v <= 0:
                    raise ValueError(f"planar arm {name}[{i}] must be "
                                     f"positive, got {v}")
        for i, v in enumerate(self.inertias):
            if v < 0:
                raise ValueError(f"planar arm inertias[{i}] must be "
                                 f"non-negative, got {v}")
        for name in ("g", "payload"):
            if getattr(self, name) < 0:
                raise ValueError(f"planar arm {name} must be non-negative, "
                                 f"got {getattr(self, name)}")
        for i, (lc, l) in enumerate(zip(self.com, self.lengths)):
            if lc > l:
                raise ValueError(
                    f"planar arm com[{i}] = {lc} must not exceed lengths[{i}]"
                    f" = {l} (the centre of mass lies on the link)")

    # -- construction helpers ---------------------------------------------
    @classmethod
    def from_arm_params(cls, params):
        """The 2-link :class:`PlanarArm` with the parameters of `params`.

        Parameters
        ----------
        params : ArmParams
            The paper's 2-link arm description.

        Returns
        -------
        PlanarArm
        """
        if not isinstance(params, ArmParams):
            raise TypeError(f"params must be an ArmParams, got "
                            f"{type(params).__name__}")
        p = params
        return cls(2, (p.m1, p.m2), (p.l1, p.l2), (p.lc1, p.lc2),
                   (p.I1, p.I2), g=p.g, payload=p.payload)

    def with_payload(self, mass):
        """Return a copy carrying a tip payload of `mass` kg.

        Parameters
        ----------
        mass : float
            Payload mass in kg, non-negative.

        Returns
        -------
        PlanarArm
        """
        return dataclasses.replace(self, payload=mass)

    def effective(self):
        """Return the equivalent arm with the payload merged into the last link.

        The tip mass moves the last link's centre of mass outwards and adds
        to its inertia about the new centre (parallel-axis theorem), exactly
        as :meth:`ArmParams.effective` does for link 2.

        Returns
        -------
        PlanarArm
            Parameters with ``payload = 0`` describing the same dynamics.
        """
        if self.payload == 0:
            return self
        mp, m, lc = self.payload, self.masses[-1], self.com[-1]
        length, inertia = self.lengths[-1], self.inertias[-1]
        m_new = m + mp
        lc_new = (m * lc + mp * length) / m_new
        i_new = inertia + m * (lc - lc_new) ** 2 + mp * (length - lc_new) ** 2
        return dataclasses.replace(
            self, masses=self.masses[:-1] + (m_new,),
            com=self.com[:-1] + (lc_new,),
            inertias=self.inertias[:-1] + (i_new,), payload=0.0)

    # -- the generated kernels --------------------------------------------
    @property
    def kernels(self):
        """The generated kernel module for this `n` (see the module docstring)."""
        return _derive.kernels(self.n)

    def jit_kernels(self, **options):
        """The kernels compiled with numba (needs the ``fast`` extra).

        Parameters
        ----------
        **options
            Passed to ``numba.njit`` (e.g. ``cache=True``, ``fastmath``).

        Returns
        -------
        types.SimpleNamespace
            ``mass_k``, ``coriolis_k``, ``coriolis_vector_k``, ``gravity_k``,
            ``potential_k``, ``acceleration_k`` as numba dispatchers (same
            signatures as :attr:`kernels`; compiled at first call) and
            ``N``, ``N_CONSTANTS``, ``CONSTANTS``.  Pass them
            ``np.asarray(arm.constants())`` and float arrays.
        """
        return _derive.jit_kernels(self.n, **options)

    @functools.cached_property
    def _c(self):
        p = self.effective()
        return (p.masses + p.lengths + p.com + p.inertias + (p.g,))

    @functools.cached_property
    def _kern(self):
        return _derive.kernels(self.n)

    def constants(self):
        """The kernels' constants as a float array (payload folded in).

        Returns
        -------
        ndarray, shape (4n + 1,)
            ``m1..mn, l1..ln, lc1..lcn, I1..In, g`` of :meth:`effective`.
        """
        return np.array(self._c, dtype=float)

    # -- the model interface every control law sees (``arm`` argument) ----
    def mass(self, q):
        """D(q), without argument checks (the control laws' hot path).

        Parameters
        ----------
        q : ndarray, shape (n,)
            Joint angles in rad.

        Returns
        -------
        ndarray, shape (n, n)
        """
        out = np.empty((self.n, self.n))
        self._kern.mass_k(self._c, _floats(q), out)
        return out

    def coriolis(self, q, dq):
        """The matrix C(q, q') (Christoffel form), without argument checks.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)
            Joint angles (rad) and velocities (rad/s).

        Returns
        -------
        ndarray, shape (n, n)
        """
        out = np.empty((self.n, self.n))
        self._kern.coriolis_k(self._c, _floats(q), _floats(dq), out)
        return out

    def coriolis_vector(self, q, dq):
        """C(q, q') q' (the Coriolis and centrifugal torques), without checks.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)
            Joint angles (rad) and velocities (rad/s).

        Returns
        -------
        ndarray, shape (n,)
        """
        out = np.empty(self.n)
        self._kern.coriolis_vector_k(self._c, _floats(q), _floats(dq), out)
        return out

    def gravity(self, q):
        """G(q), without argument checks.

        Parameters
        ----------
        q : ndarray, shape (n,)
            Joint angles in rad.

        Returns
        -------
        ndarray, shape (n,)
        """
        out = np.empty(self.n)
        self._kern.gravity_k(self._c, _floats(q), out)
        return out

    def computed_torque(self, q, dq, w, v):
        """``D(q) v + C(q, q') w + G(q)``, without checks.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)
            Joint angles (rad) and velocities (rad/s) in D and C.
        w : ndarray, shape (n,)
            The vector C multiplies.
        v : ndarray, shape (n,)
            The vector D multiplies (an acceleration).

        Returns
        -------
        ndarray, shape (n,)
        """
        return (self.mass(q) @ np.asarray(v, dtype=float)
                + self.coriolis(q, dq) @ np.asarray(w, dtype=float)
                + self.gravity(q))

    def acceleration(self, q, dq, f):
        """q'' = D^-1 (f - C q' - G) for total torque `f`, without checks.

        Parameters
        ----------
        q, dq, f : ndarray, shape (n,)
            Joint angles, velocities and the applied torque ``u + d``.

        Returns
        -------
        ndarray, shape (n,)
        """
        q, dq = _floats(q), _floats(dq)
        kern, c, n = self._kern, self._c, self.n
        d = np.empty((n, n))
        r = np.empty(n)
        h = np.empty(n)
        kern.mass_k(c, q, d)
        kern.coriolis_vector_k(c, q, dq, r)
        kern.gravity_k(c, q, h)
        rhs = np.asarray(f, dtype=float) - r - h
        if n == 1:
            return rhs / d[0, 0]
        if n == 2:   # closed form, cheaper than a LAPACK call
            d11, d12, d22 = d[0, 0], d[0, 1], d[1, 1]
            det = d11 * d22 - d12 * d12
            return np.array([(d22 * rhs[0] - d12 * rhs[1]) / det,
                             (d11 * rhs[1] - d12 * rhs[0]) / det])
        return np.linalg.solve(d, rhs)

    # -- the rest of the arm protocol (manipctl.model.protocol) -----------
    @property
    def joint_names(self):
        """``('joint1', ..., 'jointN')``."""
        return tuple(f"joint{i + 1}" for i in range(self.n))

    @property
    def position_limits(self):
        """No joint position limits: shape (2, n), -inf and inf."""
        return _no_limits(self.n, lower=True)

    @property
    def velocity_limits(self):
        """No joint speed limits: shape (n,), inf."""
        return _no_limits(self.n)

    @property
    def torque_limits(self):
        """No joint torque limits: shape (n,), inf."""
        return _no_limits(self.n)

    # -- validated user API -------------------------------------------------
    def kinetic_energy(self, q, dq):
        """Kinetic energy ``0.5 dq' D(q) dq`` in J.

        Parameters
        ----------
        q, dq : array_like, shape (n,)
            Joint angles (rad) and velocities (rad/s).

        Returns
        -------
        float
        """
        q, dq = _vector("q", q, self.n), _vector("dq", dq, self.n)
        return 0.5 * float(dq @ self.mass(q) @ dq)

    def potential_energy(self, q):
        """Gravitational potential energy in J (zero with every link horizontal).

        Its gradient is G(q).

        Parameters
        ----------
        q : array_like, shape (n,)
            Joint angles in rad.

        Returns
        -------
        float
        """
        q = _vector("q", q, self.n)
        return float(self._kern.potential_k(self._c, _floats(q)))

    def total_energy(self, q, dq):
        """Total mechanical energy (kinetic plus potential) in J.

        Parameters
        ----------
        q, dq : array_like, shape (n,)
            Joint angles (rad) and velocities (rad/s).

        Returns
        -------
        float
        """
        return self.kinetic_energy(q, dq) + self.potential_energy(q)

    def forward_dynamics(self, q, dq, u, d=None):
        """Joint accelerations ``q'' = D^-1 (u + d - C q' - G)``.

        Parameters
        ----------
        q, dq : array_like, shape (n,)
            Joint angles (rad) and velocities (rad/s).
        u : array_like, shape (n,)
            Joint torques in N m.
        d : array_like, shape (n,), optional
            Disturbance torque in N m (default zero).

        Returns
        -------
        ndarray, shape (n,)
            Joint accelerations in rad/s^2.
        """
        n = self.n
        q, dq, u = (_vector(k, v, n) for k, v in
                    (("q", q), ("dq", dq), ("u", u)))
        d = np.zeros(n) if d is None else _vector("d", d, n)
        return self.acceleration(q, dq, u + d)

    def inverse_dynamics(self, q, dq, ddq):
        """Torques ``D(q) q'' + C(q, q') q' + G(q)`` that produce `ddq` (d = 0).

        Parameters
        ----------
        q, dq, ddq : array_like, shape (n,)
            Joint angles (rad), velocities (rad/s), accelerations (rad/s^2).

        Returns
        -------
        ndarray, shape (n,)
            Joint torques in N m.
        """
        n = self.n
        q, dq, ddq = (_vector(k, v, n) for k, v in
                      (("q", q), ("dq", dq), ("ddq", ddq)))
        return self.mass(q) @ ddq + self.coriolis_vector(q, dq) \
            + self.gravity(q)

    def forward_kinematics(self, q):
        """Positions of the base, every joint and the tip in the plane.

        Parameters
        ----------
        q : array_like, shape (n,) or (n, N)
            Joint angles in rad; a trajectory may be passed column-wise.

        Returns
        -------
        ndarray, shape (2, n + 1) or (2, n + 1, N)
            Row 0 is x, row 1 is y (m); column 0 is the base (the origin),
            column ``i`` the end of link ``i`` (the last one is the tip).
            ``plt.plot(*arm.forward_kinematics(q))`` draws the arm.
        """
        n = self.n
        try:
            raw = np.asarray(q)
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError, OverflowError):
            raise TypeError(f"q must be real numbers, got {q!r}") from None
        if np.iscomplexobj(raw) or raw.dtype == bool:
            raise TypeError(f"q must be real numbers, got {q!r}")
        if arr.ndim not in (1, 2) or arr.shape[0] != n:
            raise ValueError(f"q must have shape ({n},) or ({n}, N), got "
                             f"shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError("q must be finite")
        theta = np.cumsum(arr, axis=0)
        lengths = np.array(self.lengths).reshape((n,) + (1,) * (arr.ndim - 1))
        steps = np.stack([lengths * np.cos(theta), lengths * np.sin(theta)])
        zero = np.zeros((2, 1) + arr.shape[1:])
        return np.concatenate([zero, np.cumsum(steps, axis=1)], axis=1)


def _floats(v):
    """Plain Python floats for the generated kernels (fast scalar math)."""
    return v.tolist() if isinstance(v, np.ndarray) else v


def planar_arm(n, masses=None, lengths=None, com=None, inertias=None,
               gravity=9.81, payload=0.0):
    """A serial planar arm of `n` revolute joints in the vertical plane.

    Angles as in the paper: ``q1`` from the horizontal, joint ``i``
    relative to link ``i - 1``; gravity along ``-y``.  The defaults extend
    Table I to every link (1 kg, 0.5 m, centre of mass at 0.25 m,
    0.25 kg m^2), so ``planar_arm(2)`` is the paper's arm.

    Parameters
    ----------
    n : int
        Number of links, from 1 to :data:`N_MAX`.
    masses : float or sequence of float, optional
        Link masses in kg (one number: every link; default 1.0).
    lengths : float or sequence of float, optional
        Link lengths in m (default 0.5).
    com : float or sequence of float, optional
        Joint-to-centre-of-mass distances in m, ``0 < com <= length``
        (default 0.25).
    inertias : float or sequence of float, optional
        Moments of inertia about the centres of mass in kg m^2 (default
        0.25).
    gravity : float
        Gravitational acceleration in m/s^2 (default 9.81).
    payload : float
        Point mass at the tip in kg (default 0), folded into the last link.

    Returns
    -------
    PlanarArm

    Raises
    ------
    TypeError, ValueError
        On invalid parameters (see :class:`PlanarArm`).

    Examples
    --------
    >>> import manipctl as mc
    >>> arm = mc.planar_arm(3, masses=[2.0, 1.0, 0.5])
    >>> arm.gravity([0.0, 0.0, 0.0]).round(3).tolist()
    [18.394, 6.131, 1.226]
    """
    return PlanarArm(n, masses, lengths, com, inertias, g=gravity,
                     payload=payload)

"""Reference trajectories q_d(t) with analytic first and second derivatives.

Every reference is a small immutable object with ``evaluate(t)`` returning
``(qd, dqd, ddqd)`` as three n-tuples of floats (one entry a joint): analytic
derivatives, so the controllers' feed-forward terms carry no differentiation
error.  The paper's reference is eq. 22, :func:`paper_reference`; for n
joints it extends to ``q_d,i(t) = 0.5 sin(t + (i - 1) pi / 2)``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

__all__ = [
    "sinusoid_terms",
    "quintic_terms",
    "Reference",
    "Sinusoid",
    "SetPoint",
    "QuinticMove",
    "paper_reference",
    "as_reference",
]


# Angles (rad) and frequencies (rad/s) beyond these describe no motion the
# arm could follow; refused before they overflow the integrator.
_ANGLE_LIMIT = 1e3
_OMEGA_LIMIT = 1e4
_MIN_DURATION = 1e-6
#: Most joints a reference may describe.
MAX_JOINTS = 64


def _joints(name, value, limit=_ANGLE_LIMIT):
    """One number a joint, as a tuple of floats (1 to MAX_JOINTS entries)."""
    from .._validate import real_vector
    try:
        n = len(value)
    except TypeError:
        raise TypeError(
            f"{name} must be a sequence of real numbers, one a joint, got "
            f"{value!r}") from None
    if not 1 <= n <= MAX_JOINTS:
        raise ValueError(
            f"{name} must have 1 to {MAX_JOINTS} entries (one a joint), got {n}")
    arr = real_vector(name, value, n)
    if np.max(np.abs(arr)) > limit:
        raise ValueError(
            f"{name} {arr.tolist()} is too large: at most {limit:g}")
    return tuple(float(v) for v in arr)


def _same_length(ref, names):
    lengths = {name: len(getattr(ref, name)) for name in names}
    if len(set(lengths.values())) > 1:
        raise ValueError(
            "one entry a joint in each of "
            + ", ".join(f"{k} ({v})" for k, v in lengths.items())
            + ": the lengths must match")


# ---------------------------------------------------------------------------
# The formulas, once.  Plain-float arithmetic on purpose: the references'
# ``evaluate`` calls them, and the compiled engine (manipctl.sim.fast)
# compiles these very functions with numba, so a formula is written, and
# fixed, in one place.
# ---------------------------------------------------------------------------

def sinusoid_terms(a, w, phase, offset, t):
    """One joint of a sinusoid at `t`: ``(q, q', q'')`` as floats (kernel).

    ``q = offset + a sin(w t + phase)``, with its analytic derivatives.

    Parameters
    ----------
    a, w, phase, offset : float
        Amplitude (rad), angular frequency (rad/s), phase (rad), offset
        (rad).
    t : float
        Time in s.

    Returns
    -------
    q, dq, ddq : float
    """
    s = math.sin(w * t + phase)
    c = math.cos(w * t + phase)
    return offset + a * s, a * w * c, -a * w * w * s


def quintic_terms(start, end, duration, t0, t):
    """One joint of a rest-to-rest quintic move at `t`: ``(q, q', q'')`` (kernel).

    ``q = start + (end - start) s(tau)``, ``tau = (t - t0) / duration``
    clipped to [0, 1], ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``: zero slope and
    curvature at both ends, so the held segments join smoothly.

    Parameters
    ----------
    start, end : float
        Initial and final angle in rad.
    duration, t0 : float
        Duration (positive) and start time of the move in s.
    t : float
        Time in s.

    Returns
    -------
    q, dq, ddq : float
    """
    T = duration
    tau = min(max((t - t0) / T, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / T
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / T**2
    e = end - start
    return start + e * s, 0.0 + e * ds, 0.0 + e * dds


#: The plain-float formulas compiled code may call (one source each).
KERNELS = (sinusoid_terms, quintic_terms)


class Reference:
    """Base class of reference trajectories.

    Subclasses implement :meth:`evaluate`.  ``period`` is the smallest period
    in seconds for a periodic reference, else None.
    """

    period = None

    #: Whether each joint's position and speed peak over ``[0, t_final]``
    #: only at the ends or at :meth:`extremum_times` (a claim each class
    #: makes for itself: a subclass inherits it only by declaring it again).
    #: The joint-limit check then looks at those times alone to accept a
    #: reference (:func:`manipctl.model.limits.reference_limit_violation`).
    extrema_complete = False

    @property
    def n(self):
        """Number of joints the reference describes (int)."""
        return len(self.evaluate(0.0)[0])

    def evaluate(self, t):
        """Return ``(qd, dqd, ddqd)`` at time `t`, each an n-tuple of floats.

        Parameters
        ----------
        t : float
            Time in s.

        Returns
        -------
        qd, dqd, ddqd : tuple of float
        """
        raise NotImplementedError

    def extremum_times(self, t_final):
        """Times in ``[0, t_final]`` where a joint's position or speed may peak.

        The analytic extrema a limit check adds to its sampling grid
        (:func:`manipctl.model.limits.check_reference_limits`); the base
        class knows none (the grid alone).

        Parameters
        ----------
        t_final : float
            End of the interval (s).

        Returns
        -------
        ndarray
            Times in s (any order, possibly empty).
        """
        return np.zeros(0)

    def sample(self, t):
        """Evaluate the reference on an array of times.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times in s.

        Returns
        -------
        qd, dqd, ddqd : ndarray, shape (n, N)
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        out = np.array([self.evaluate(ti) for ti in t])  # (N, 3, n)
        if out.size == 0:
            out = np.zeros((0, 3, self.n))
        return tuple(out[:, i, :].T.copy() for i in range(3))


@dataclasses.dataclass(frozen=True)
class Sinusoid(Reference):
    """Per-joint sinusoid ``q_d,i(t) = offset_i + amplitude_i sin(omega_i t + phase_i)``.

    Parameters
    ----------
    amplitude : sequence of n floats
        Amplitudes in rad (one a joint; the default is the paper's 2 joints).
    omega : sequence of n floats
        Angular frequencies in rad/s (non-negative).
    phase : sequence of n floats
        Phases in rad.
    offset : sequence of n floats
        Offsets in rad.
    """

    amplitude: tuple = (0.5, 0.5)
    omega: tuple = (1.0, 1.0)
    phase: tuple = (0.0, math.pi / 2)
    offset: tuple = (0.0, 0.0)

    # every stationary point of a joint's position and speed is among
    # extremum_times (one period of them covers every value)
    extrema_complete = True

    def __post_init__(self):
        for name in ("amplitude", "omega", "phase", "offset"):
            limit = _OMEGA_LIMIT if name == "omega" else _ANGLE_LIMIT
            object.__setattr__(self, name,
                               _joints(name, getattr(self, name), limit))
        _same_length(self, ("amplitude", "omega", "phase", "offset"))
        if min(self.omega) < 0:
            raise ValueError(f"omega must be non-negative, got {self.omega}")

    @property
    def period(self):
        """Common period in s, or None if the joints' frequencies differ."""
        moving = [w for w, a in zip(self.omega, self.amplitude)
                  if w > 0 and a != 0]
        if not moving:
            return None
        if any(not math.isclose(w, moving[0], rel_tol=1e-12) for w in moving):
            return None
        return 2 * math.pi / moving[0]

    def extremum_times(self, t_final):
        """Every stationary point of each joint's position and speed.

        ``omega t + phase = k pi / 2`` (position extrema at odd k, speed
        extrema at even k), within ``[0, min(t_final, 2 pi / omega)]``: a
        sinusoid takes all its values over one period from ``t = 0``.

        Parameters
        ----------
        t_final : float
            End of the interval (s).

        Returns
        -------
        ndarray
        """
        out = []
        for a, w, p in zip(self.amplitude, self.omega, self.phase):
            if w == 0 or a == 0:
                continue
            t_max = min(float(t_final), 2 * math.pi / w)
            k = np.arange(math.ceil(p / (math.pi / 2)),
                          math.floor((w * t_max + p) / (math.pi / 2)) + 1)
            out.append((k * (math.pi / 2) - p) / w)
        return np.concatenate(out) if out else np.zeros(0)

    def evaluate(self, t):
        """Return ``(qd, dqd, ddqd)`` at time `t`.

        Parameters
        ----------
        t : float
            Time in s.

        Returns
        -------
        qd, dqd, ddqd : tuple of float
        """
        qd, dqd, ddqd = [], [], []
        for a, w, p, o in zip(self.amplitude, self.omega, self.phase,
                              self.offset):
            q, dq, ddq = sinusoid_terms(a, w, p, o, t)
            qd.append(q)
            dqd.append(dq)
            ddqd.append(ddq)
        return tuple(qd), tuple(dqd), tuple(ddqd)

    def sample(self, t):
        """Evaluate the reference on an array of times (vectorised).

        Parameters
        ----------
        t : array_like, shape (N,)
            Times in s.

        Returns
        -------
        qd, dqd, ddqd : ndarray, shape (n, N)
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        a = np.array(self.amplitude)[:, None]
        w = np.array(self.omega)[:, None]
        arg = w * t[None, :] + np.array(self.phase)[:, None]
        s, c = np.sin(arg), np.cos(arg)
        return (np.array(self.offset)[:, None] + a * s, a * w * c,
                -a * w * w * s)


def paper_reference(n=2):
    """The reference of eq. 22: ``q_d(t) = 0.5 [sin t, cos t]``, for n joints.

    For n joints eq. 22 extends to ``q_d,i(t) = 0.5 sin(t + (i - 1) pi / 2)``
    (joint 1: sine, joint 2: cosine, then on around the circle).

    Parameters
    ----------
    n : int
        Number of joints (default 2, the paper's arm).

    Returns
    -------
    Sinusoid
        Period 2 pi s.
    """
    if isinstance(n, bool) or not isinstance(n, numbers.Integral) \
            or not 1 <= n <= MAX_JOINTS:
        raise ValueError(
            f"n must be an integer from 1 to {MAX_JOINTS}, got {n!r}")
    n = int(n)
    ref = _PAPER.get(n)
    if ref is None:   # immutable, so one instance serves every run
        ref = _PAPER[n] = Sinusoid(
            amplitude=(0.5,) * n, omega=(1.0,) * n,
            phase=tuple(i * math.pi / 2 for i in range(n)),
            offset=(0.0,) * n)
    return ref


_PAPER = {}


@dataclasses.dataclass(frozen=True)
class SetPoint(Reference):
    """A constant set point ``q_d(t) = target``.

    Parameters
    ----------
    target : sequence of n floats
        Joint angles in rad.
    """

    target: tuple = (0.0, 0.0)

    # constant: its value at t = 0 is its value everywhere
    extrema_complete = True

    def __post_init__(self):
        object.__setattr__(self, "target", _joints("target", self.target))

    def evaluate(self, t):
        """Return ``(qd, dqd, ddqd)`` at time `t`.

        Parameters
        ----------
        t : float
            Time in s.

        Returns
        -------
        qd, dqd, ddqd : tuple of float
        """
        zero = (0.0,) * len(self.target)
        return self.target, zero, zero

    def sample(self, t):
        """Evaluate the reference on an array of times (vectorised).

        Parameters
        ----------
        t : array_like, shape (N,)
            Times in s.

        Returns
        -------
        qd, dqd, ddqd : ndarray, shape (2, N)
        """
        n = np.asarray(t, dtype=float).reshape(-1).size
        qd = np.repeat(np.array(self.target)[:, None], n, axis=1)
        m = len(self.target)
        return qd, np.zeros((m, n)), np.zeros((m, n))


@dataclasses.dataclass(frozen=True)
class QuinticMove(Reference):
    """A rest-to-rest point-to-point move along a quintic polynomial.

    ``q_d`` goes from `start` to `end` between `t0` and `t0 + duration` with
    zero velocity and acceleration at both ends, and holds before and after.

    Parameters
    ----------
    start, end : sequence of n floats
        Initial and final joint angles in rad.
    duration : float
        Duration of the move in s (positive).
    t0 : float
        Start time in s.
    """

    start: tuple = (0.0, 0.0)
    end: tuple = (math.pi / 2, 0.0)
    duration: float = 2.0
    t0: float = 0.0

    # monotone position (its extremes at the ends of any interval) and a
    # speed that rises to its one peak mid-move and falls (its extremes at
    # the ends or at that peak)
    extrema_complete = True

    def __post_init__(self):
        object.__setattr__(self, "start", _joints("start", self.start))
        object.__setattr__(self, "end", _joints("end", self.end))
        _same_length(self, ("start", "end"))
        for name in ("duration", "t0"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise TypeError(f"{name} must be a real number, got {value!r}")
            from .._validate import LIMITS, real_number
            # times beyond the longest horizon mean nothing, and a huge
            # duration overflows duration**2 when the move is evaluated
            object.__setattr__(self, name, real_number(
                name, value, limit=LIMITS["t_final"]))
        if self.duration <= 0:
            raise ValueError(
                f"duration must be positive, got {self.duration}")
        if self.duration < _MIN_DURATION:
            raise ValueError(
                f"duration = {self.duration:g} s is too short: at least "
                f"{_MIN_DURATION:g} s")

    def evaluate(self, t):
        """Return ``(qd, dqd, ddqd)`` at time `t`.

        Parameters
        ----------
        t : float
            Time in s.

        Returns
        -------
        qd, dqd, ddqd : tuple of float
        """
        terms = [quintic_terms(a, b, self.duration, self.t0, t)
                 for a, b in zip(self.start, self.end)]
        return tuple(tuple(x[i] for x in terms) for i in range(3))

    def sample(self, t):
        """Evaluate the reference on an array of times (vectorised).

        The formula of :func:`quintic_terms` on arrays.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times in s.

        Returns
        -------
        qd, dqd, ddqd : ndarray, shape (n, N)
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        T = self.duration
        tau = np.clip((t - self.t0) / T, 0.0, 1.0)[None, :]
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        ds = 30 * tau**2 * (1 - tau) ** 2 / T
        dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / T**2
        a = np.array(self.start)[:, None]
        e = np.array(self.end)[:, None] - a
        return a + e * s, e * ds, e * dds

    def extremum_times(self, t_final):
        """The move's ends (position extremes) and middle (peak speed).

        Parameters
        ----------
        t_final : float
            End of the interval (s).

        Returns
        -------
        ndarray
        """
        return np.array([self.t0, self.t0 + self.duration / 2,
                         self.t0 + self.duration])


def as_reference(reference, n=None):
    """Return `reference`, or eq. 22 for None; refuse anything else.

    Parameters
    ----------
    reference : Reference or None
        A reference trajectory.
    n : int, optional
        Number of joints it must describe (default: any; eq. 22 for 2).

    Returns
    -------
    Reference

    Raises
    ------
    TypeError
        If `reference` is neither None nor a :class:`Reference`.
    ValueError
        If it describes a number of joints other than `n`.
    """
    if reference is None:
        return paper_reference(2 if n is None else n)
    if not isinstance(reference, Reference):
        # a str is most often the command line's 'setpoint:target=...':
        # say which objects the API takes instead
        raise TypeError(
            f"reference must be a Reference, got {type(reference).__name__}: "
            "use mc.paper_reference(n), mc.SetPoint(target), "
            "mc.Sinusoid(amplitude, omega, ...) or mc.QuinticMove(start, "
            "end, duration) (the 'setpoint:target=...' text is the command "
            "line's --reference)")
    if n is not None and reference.n != n:
        raise ValueError(
            f"the reference describes {reference.n} joints, the arm has {n}")
    return reference


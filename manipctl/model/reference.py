"""Reference trajectories q_d(t) with analytic first and second derivatives.

Every reference is a small immutable object with ``evaluate(t)`` returning
``(qd, dqd, ddqd)`` as three 2-tuples of floats: analytic derivatives, so the
controllers' feed-forward terms carry no differentiation error.  The paper's
reference is eq. 22, :func:`paper_reference`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

__all__ = [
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


def _pair(name, value, limit=_ANGLE_LIMIT):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be 2 real numbers, got {value!r}") from None
    if arr.shape != (2,):
        raise ValueError(
            f"{name} must have 2 entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if np.max(np.abs(arr)) > limit:
        raise ValueError(
            f"{name} {arr.tolist()} is too large: at most {limit:g}")
    return (float(arr[0]), float(arr[1]))


class Reference:
    """Base class of reference trajectories.

    Subclasses implement :meth:`evaluate`.  ``period`` is the smallest period
    in seconds for a periodic reference, else None.
    """

    period = None

    def evaluate(self, t):
        """Return ``(qd, dqd, ddqd)`` at time `t`, each a 2-tuple of floats.

        Parameters
        ----------
        t : float
            Time in s.

        Returns
        -------
        qd, dqd, ddqd : tuple of float
        """
        raise NotImplementedError

    def sample(self, t):
        """Evaluate the reference on an array of times.

        Parameters
        ----------
        t : array_like, shape (N,)
            Times in s.

        Returns
        -------
        qd, dqd, ddqd : ndarray, shape (2, N)
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        out = np.array([self.evaluate(ti) for ti in t])  # (N, 3, 2)
        if out.size == 0:
            out = np.zeros((0, 3, 2))
        return tuple(out[:, i, :].T.copy() for i in range(3))


@dataclasses.dataclass(frozen=True)
class Sinusoid(Reference):
    """Per-joint sinusoid ``q_d,i(t) = offset_i + amplitude_i sin(omega_i t + phase_i)``.

    Parameters
    ----------
    amplitude : sequence of 2 floats
        Amplitudes in rad.
    omega : sequence of 2 floats
        Angular frequencies in rad/s (non-negative).
    phase : sequence of 2 floats
        Phases in rad.
    offset : sequence of 2 floats
        Offsets in rad.
    """

    amplitude: tuple = (0.5, 0.5)
    omega: tuple = (1.0, 1.0)
    phase: tuple = (0.0, math.pi / 2)
    offset: tuple = (0.0, 0.0)

    def __post_init__(self):
        for name in ("amplitude", "omega", "phase", "offset"):
            limit = _OMEGA_LIMIT if name == "omega" else _ANGLE_LIMIT
            object.__setattr__(self, name,
                               _pair(name, getattr(self, name), limit))
        if min(self.omega) < 0:
            raise ValueError(f"omega must be non-negative, got {self.omega}")

    @property
    def period(self):
        """Common period in s, or None if the joints' frequencies differ."""
        w1, w2 = self.omega
        moving = [w for w, a in zip(self.omega, self.amplitude)
                  if w > 0 and a != 0]
        if not moving:
            return None
        if len(moving) == 2 and not math.isclose(w1, w2, rel_tol=1e-12):
            return None
        return 2 * math.pi / moving[0]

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
        a1, a2 = self.amplitude
        w1, w2 = self.omega
        s1 = math.sin(w1 * t + self.phase[0])
        s2 = math.sin(w2 * t + self.phase[1])
        c1 = math.cos(w1 * t + self.phase[0])
        c2 = math.cos(w2 * t + self.phase[1])
        return ((self.offset[0] + a1 * s1, self.offset[1] + a2 * s2),
                (a1 * w1 * c1, a2 * w2 * c2),
                (-a1 * w1 * w1 * s1, -a2 * w2 * w2 * s2))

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
        t = np.asarray(t, dtype=float).reshape(-1)
        a = np.array(self.amplitude)[:, None]
        w = np.array(self.omega)[:, None]
        arg = w * t[None, :] + np.array(self.phase)[:, None]
        s, c = np.sin(arg), np.cos(arg)
        return (np.array(self.offset)[:, None] + a * s, a * w * c,
                -a * w * w * s)


def paper_reference():
    """The reference of eq. 22: ``q_d(t) = 0.5 [sin t, cos t]``.

    Returns
    -------
    Sinusoid
        Period 2 pi s.
    """
    return Sinusoid(amplitude=(0.5, 0.5), omega=(1.0, 1.0),
                    phase=(0.0, math.pi / 2), offset=(0.0, 0.0))


@dataclasses.dataclass(frozen=True)
class SetPoint(Reference):
    """A constant set point ``q_d(t) = target``.

    Parameters
    ----------
    target : sequence of 2 floats
        Joint angles in rad.
    """

    target: tuple = (0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "target", _pair("target", self.target))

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
        return self.target, (0.0, 0.0), (0.0, 0.0)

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
        return qd, np.zeros((2, n)), np.zeros((2, n))


@dataclasses.dataclass(frozen=True)
class QuinticMove(Reference):
    """A rest-to-rest point-to-point move along a quintic polynomial.

    ``q_d`` goes from `start` to `end` between `t0` and `t0 + duration` with
    zero velocity and acceleration at both ends, and holds before and after.

    Parameters
    ----------
    start, end : sequence of 2 floats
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

    def __post_init__(self):
        object.__setattr__(self, "start", _pair("start", self.start))
        object.__setattr__(self, "end", _pair("end", self.end))
        for name in ("duration", "t0"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise TypeError(f"{name} must be a real number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
            object.__setattr__(self, name, float(value))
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
        T = self.duration
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        # s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 : zero slope and curvature
        # at both ends, so the held segments join smoothly.
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        ds = 30 * tau**2 * (1 - tau) ** 2 / T
        dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / T**2
        out = []
        for factor in (s, ds, dds):
            out.append(tuple(
                (a if factor is s else 0.0) + (b - a) * factor
                for a, b in zip(self.start, self.end)))
        return tuple(out)


def as_reference(reference):
    """Return `reference`, or eq. 22 for None; refuse anything else.

    Parameters
    ----------
    reference : Reference or None
        A reference trajectory.

    Returns
    -------
    Reference

    Raises
    ------
    TypeError
        If `reference` is neither None nor a :class:`Reference`.
    """
    if reference is None:
        return paper_reference()
    if not isinstance(reference, Reference):
        raise TypeError(
            f"reference must be a Reference, got {type(reference).__name__}")
    return reference


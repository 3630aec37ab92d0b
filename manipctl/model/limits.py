"""References and starting states that respect an arm's joint limits.

Every arm declares ``position_limits`` (2, n) and ``velocity_limits`` (n,)
(infinite: none; see :mod:`manipctl.model.protocol`).  This module holds the
one rule that holds a reference against them and the defaults built from
them:

* :func:`check_reference_limits` -- the reference's position (and speed,
  where the arm has speed limits) over ``[0, t_final]``, sampled on a fine
  grid plus the reference's analytic extrema
  (:meth:`~manipctl.model.reference.Reference.extremum_times`); the first
  joint that leaves its range is refused in one line naming the joint, the
  time and the limit.  :func:`~manipctl.sim.scenario.make_scenario` calls it
  once, so every engine, sweep and command refuses the same references.
* :func:`home_position` -- the arm's *home*: each joint at zero, moved the
  least amount into its range so that the default reference's swing fits.
* :func:`default_reference` -- eq. 22 extended to n joints
  (:func:`~manipctl.model.reference.paper_reference`) about the home, with
  each amplitude shrunk to fit a narrow range or a low speed limit.  For the
  planar arms and the Puma 560 the home is zero and this *is* eq. 22; for
  the Panda (joint 4 lives in ``[-3.07, -0.07]`` rad) it is shifted.
* :func:`rest_state` -- at rest at the home: the default initial state;
  :func:`arm_reference` -- the given reference, or the default one.
"""

from __future__ import annotations

import numpy as np

from .reference import Reference, Sinusoid, as_reference, paper_reference

__all__ = ["check_reference_limits", "reference_limit_violation",
           "home_position", "default_reference", "arm_reference",
           "rest_state", "GRID_POINTS"]

#: Points of the uniform grid a reference is sampled on (extrema added).
GRID_POINTS = 4001

#: eq. 22's amplitude (rad), the default reference's largest.
_AMPLITUDE = 0.5
#: The default reference stays this factor of its amplitude inside a limit.
_MARGIN = 1.2
#: ...and below this fraction of a joint's speed limit.
_SPEED_FRACTION = 0.8

# a limit is crossed only beyond this (relative) slack: a reference that
# touches a limit exactly (a set point on it) is allowed
_SLACK = 1e-12


def _limits(arm):
    # an arm model with only the engine's members (a user's) has no limits
    n = arm.n
    pos = getattr(arm, "position_limits", None)
    speed = getattr(arm, "velocity_limits", None)
    pos = (np.array([[-np.inf] * n, [np.inf] * n]) if pos is None
           else np.asarray(pos, dtype=float))
    speed = np.full(n, np.inf) if speed is None else np.asarray(speed, float)
    return pos[0], pos[1], speed


def _joint_name(arm, i):
    names = getattr(arm, "joint_names", None)
    return str(names[i])[:30] if names is not None else f"joint{i + 1}"


def _amplitudes(arm):
    lower, upper, speed = _limits(arm)
    # a quarter of the range, so that the margin leaves room for the home;
    # omega = 1 rad/s, so the amplitude is also the peak speed
    return np.minimum.reduce([np.full(arm.n, _AMPLITUDE),
                              (upper - lower) / 4, _SPEED_FRACTION * speed])


def home_position(arm):
    """Each joint at zero, moved the least amount inside its range.

    The home keeps ``1.2 a_i`` from either limit, ``a_i`` being the
    amplitude of :func:`default_reference` on that joint, so the default
    reference swings about it inside the limits.

    Parameters
    ----------
    arm : arm model

    Returns
    -------
    ndarray, shape (n,)
        Joint positions (rad or m); zero for an arm without limits.
    """
    lower, upper, _ = _limits(arm)
    margin = _MARGIN * _amplitudes(arm)
    return np.clip(0.0, lower + margin, upper - margin)


def default_reference(arm):
    """The reference a run on `arm` uses when none is given.

    Eq. 22 for n joints, ``q_d,i = h_i + a_i sin(t + (i - 1) pi / 2)``,
    about the :func:`home_position` ``h`` with ``a_i = 0.5`` rad, or less
    where a joint's range (a quarter of it) or its speed limit (80 %) is
    smaller.  An arm whose limits leave eq. 22 alone (the planar arms, the
    Puma 560) gets :func:`~manipctl.model.reference.paper_reference` itself.

    Parameters
    ----------
    arm : arm model

    Returns
    -------
    Reference
    """
    n = arm.n
    home, amp = home_position(arm), _amplitudes(arm)
    paper = paper_reference(n)
    if not np.any(home) and np.all(amp == _AMPLITUDE):
        return paper
    return Sinusoid(amplitude=tuple(float(a) for a in amp), omega=paper.omega,
                    phase=paper.phase, offset=tuple(float(h) for h in home))


def arm_reference(reference, arm, n=None):
    """The reference a run on `arm` uses: `reference` checked, or the default.

    Parameters
    ----------
    reference : Reference or None
        A reference, or None for :func:`default_reference` of `arm`.
    arm : arm model or None
        None: an arm without limits (eq. 22 for `n` joints).
    n : int, optional
        Number of joints the reference must describe (default ``arm.n``).

    Returns
    -------
    Reference

    Raises
    ------
    TypeError, ValueError
        As :func:`~manipctl.model.reference.as_reference`.
    """
    if reference is None and arm is not None:
        return default_reference(arm)
    return as_reference(reference, arm.n if n is None and arm is not None
                        else n)


def rest_state(arm, n=None):
    """At rest at the :func:`home_position`: the default initial state.

    Parameters
    ----------
    arm : arm model or None
        None: an arm without limits (at rest at zero).
    n : int, optional
        Number of joints when `arm` is None.

    Returns
    -------
    ndarray, shape (2 n,)
        ``(q, dq)`` with ``q`` the home and ``dq = 0``.
    """
    if arm is None:
        return np.zeros(2 * n)
    return np.concatenate([home_position(arm), np.zeros(arm.n)])


def _extreme_times(reference, t_final):
    # the ends and the analytic extrema inside [0, t_final]: every time a
    # joint's position or speed can peak, for a reference whose extrema
    # are complete (clipped, not dropped: an extremum a rounding error
    # outside the interval is its end)
    extra = np.asarray(reference.extremum_times(t_final), dtype=float)
    return np.union1d([0.0, t_final], np.clip(extra, 0.0, t_final))


def _sample_times(reference, t_final):
    grid = np.linspace(0.0, t_final, GRID_POINTS)
    extra = np.asarray(reference.extremum_times(t_final), dtype=float)
    extra = extra[(extra >= 0.0) & (extra <= t_final)]
    return np.union1d(grid, extra)


def _extrema_complete(reference):
    # declared by each class for itself: a subclass that changes the
    # trajectory but not extremum_times inherits nothing (grid check)
    return bool(vars(type(reference)).get("extrema_complete", False))


def _unit(arm, i):
    kinds = getattr(arm, "joint_types", None)
    prismatic = kinds is not None and kinds[i] == "prismatic"
    return ("m", "m/s") if prismatic else ("rad", "rad/s")


def reference_limit_violation(reference, arm, t_final):
    """The first place `reference` leaves `arm`'s joint limits, as text.

    Parameters
    ----------
    reference : Reference
        A reference with ``arm.n`` joints.
    arm : arm model
        Its ``position_limits`` and ``velocity_limits`` are held against the
        reference (infinite entries: no limit).
    t_final : float
        The reference is checked over ``[0, t_final]``.

    Returns
    -------
    str or None
        One line naming the joint, the time and the limit; None if the
        reference stays inside every limit.

    Notes
    -----
    The reference is sampled on :data:`GRID_POINTS` uniform times plus the
    times of its analytic extrema in position and speed
    (:meth:`~manipctl.model.reference.Reference.extremum_times`: every
    stationary point of a sinusoid, the peak speed of a quintic move), so a
    built-in reference's true extremes are among the samples.

    A reference whose class declares ``extrema_complete`` (the built-in
    ones: there each joint's position and speed peak over ``[0, t_final]``
    only at the ends or at those extrema) is first held against the limits
    at these few times alone: inside there means inside everywhere, and
    the grid is sampled only to name the *first* time a reference that
    leaves them does so.  Either way the answer is the grid's.
    """
    lower, upper, speed = _limits(arm)
    if not (np.isfinite(lower).any() or np.isfinite(upper).any()
            or np.isfinite(speed).any()):
        return None
    # a limit is crossed only beyond its slack (see _SLACK)
    low = lower - _SLACK * np.maximum(1.0, np.abs(lower))
    high = upper + _SLACK * np.maximum(1.0, np.abs(upper))
    fast = speed + _SLACK * np.maximum(1.0, np.abs(speed))
    if _extrema_complete(reference):
        q, dq, _ = reference.sample(_extreme_times(reference, t_final))
        if (np.all(q >= low[:, None]) and np.all(q <= high[:, None])
                and np.all(np.abs(dq) <= fast[:, None])):
            return None
    t = _sample_times(reference, t_final)
    q, dq, _ = reference.sample(t)
    arm_name = getattr(arm, "name", "the arm")
    worst = None   # (time, message) of the earliest violation
    for i in range(arm.n):
        pos, vel = _unit(arm, i)
        tests = (
            (q[i] < low[i], q[i],
             f"position q_d = {{:.4g}} {pos}, below its lower limit "
             f"{lower[i]:.4g} {pos}"),
            (q[i] > high[i], q[i],
             f"position q_d = {{:.4g}} {pos}, above its upper limit "
             f"{upper[i]:.4g} {pos}"),
            (np.abs(dq[i]) > fast[i], np.abs(dq[i]),
             f"speed |dq_d| = {{:.4g}} {vel}, above its limit "
             f"{speed[i]:.4g} {vel}"))
        for bad, values, text in tests:
            hits = np.flatnonzero(bad)
            if hits.size and (worst is None or t[hits[0]] < worst[0]):
                k = hits[0]
                worst = (t[k], f"the reference leaves the joint limits of "
                               f"{arm_name}: joint {i + 1} "
                               f"({_joint_name(arm, i)}) at t = "
                               f"{t[k]:.4g} s has "
                               + text.format(values[k]))
    return None if worst is None else worst[1]


def check_reference_limits(reference, arm, t_final):
    """Refuse a reference that leaves the arm's joint limits.

    Parameters
    ----------
    reference : Reference
    arm : arm model
    t_final : float
        End of the checked interval ``[0, t_final]`` (s).

    Raises
    ------
    ValueError
        Naming the joint, the time and the limit (see
        :func:`reference_limit_violation`).
    """
    if not isinstance(reference, Reference):
        raise TypeError(f"reference must be a Reference, got "
                        f"{type(reference).__name__}")
    text = reference_limit_violation(reference, arm, float(t_final))
    if text is not None:
        raise ValueError(text + "; pass a reference inside the limits "
                                "(arm.position_limits, arm.velocity_limits)")

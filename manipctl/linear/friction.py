"""Joint friction as a disturbance: its bound, which law rejects it, and hunting.

Friction ``f = -(B q' + (Fc + Fs exp(-(q'/vs)^2)) tanh(q'/w))``
(:class:`manipctl.Friction`) enters the arm exactly where the paper's
disturbance does, ``D q'' + C q' + G = u + d + f``: a bounded disturbance,
but neither constant nor small.

* :func:`friction_bound` -- ``|f_i| <= Fc_i + Fs_i + B_i (max |q_d,i'| +
  margin)`` along the reference.
* :func:`switching_condition` -- the sufficient condition of a law that
  dominates a bounded disturbance (law (c): ``||d + f|| < kd``), evaluated by
  the law's own scenario check (asked of the law object, at the worst
  disturbance ``|d| + f_bound``; the threshold is found by bisection on
  that check, so no gain is named here).
* :func:`reversal_prediction` -- for a law with a linear error model (law
  (a), eq. 6), the hunting at velocity reversals: integral action cancels
  the Coulomb torque while the joint moves one way, and at each reversal
  that torque steps by ``2 Fc``, which the model turns into an error
  transient.
"""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np

from .._validate import real_number

__all__ = ["friction_bound", "SwitchingCondition", "switching_condition",
           "Reversal", "ReversalPrediction", "reversal_prediction"]


def _friction(friction):
    from ..sim.effects import Friction
    if not isinstance(friction, Friction):
        raise TypeError(f"friction must be a manipctl.Friction, got "
                        f"{type(friction).__name__}")
    return friction


def _scenario(controller, gains, arm, reference, t_final, disturbance=None):
    from ..sim.scenario import make_scenario
    return make_scenario(controller, gains, arm=arm, reference=reference,
                         t_final=t_final, disturbance=disturbance)


def _times(t_final, n_points):
    if isinstance(n_points, bool) or not isinstance(n_points, int) \
            or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, got {n_points!r}")
    return np.linspace(0.0, t_final, n_points)


def friction_bound(friction, *, reference=None, arm=None, t_final=10.0,
                   velocity_margin=0.0, n_points=2001):
    """The largest friction torque on each joint along the reference.

    Parameters
    ----------
    friction : Friction
    reference : Reference, optional
        Default: the scenario's.
    arm : arm model or str, optional
        For the joint count (default Table I).
    t_final : float
        The run's length (s).
    velocity_margin : float
        Added to ``max |q_d'|`` (rad/s): the tracking error's velocity, if
        the run may leave the reference (non-negative).
    n_points : int
        Times the reference velocity is sampled at.

    Returns
    -------
    ndarray, shape (n,)
        ``Fc + Fs + B (max_t |q_d,i'| + velocity_margin)`` (N m): every term
        of the friction torque at its largest (``|tanh| <= 1``).

    Notes
    -----
    The velocity is the reference's: a run that leaves the reference moves
    at ``q_d' + e'``, which `velocity_margin` covers.

    Examples
    --------
    >>> import manipctl as mc
    >>> b = mc.linear.friction_bound(mc.Friction(viscous=0.2, coulomb=1.0))
    >>> b.round(6).tolist()           # 1 + 0.2 x 0.5 rad/s
    [1.1, 1.1]
    """
    friction = _friction(friction)
    margin = real_number("velocity_margin", velocity_margin, nonneg=True)
    sc = _scenario("inverse-dynamics", None, arm, reference, t_final)
    t = _times(sc.t_final, n_points)
    _, dqd, _ = sc.reference.sample(t)
    B, Fc, Fs = friction.coefficients(sc.n_joints)
    return Fc + Fs + B * (np.abs(dqd).max(axis=1) + margin)


@dataclasses.dataclass
class SwitchingCondition:
    """A law's own condition on a bounded disturbance, with friction added.

    Attributes
    ----------
    controller : str
    worst : ndarray, shape (n,)
        ``|d| + friction_bound``: the largest disturbance each joint may see.
    norm : float
        ``||worst||`` (N m): a bound on ``||d + f||``.
    threshold : float or None
        The norm from which the law's own check refuses the disturbance
        (law (c): its ``kd``); None if the law declares no such condition.
    holds : bool or None
        ``norm < threshold`` (None without a condition).
    message : str or None
        The law's warning at `worst`, when it fails.
    """

    controller: str
    worst: np.ndarray
    norm: float
    threshold: object
    holds: object
    message: object

    def __repr__(self):
        if self.threshold is None:
            return (f"SwitchingCondition({self.controller}: ||d + f|| <= "
                    f"{self.norm:.4g} N m; the law declares no condition)")
        return (f"SwitchingCondition({self.controller}: ||d + f|| <= "
                f"{self.norm:.4g} {'<' if self.holds else '>='} "
                f"{self.threshold:.4g} N m: "
                f"{'holds' if self.holds else 'fails'})")


#: Largest disturbance norm the bisection for a law's threshold tries (N m).
THRESHOLD_SEARCH_MAX = 1e9


def _threshold(law, sc, direction):
    """Smallest ``s ||direction||`` at which the law's check warns, or None."""
    def warns(s):
        return bool(law.check(dataclasses.replace(sc, disturbance=s * direction)))
    lo, hi = 0.0, 1.0
    while not warns(hi):
        lo, hi = hi, 2.0 * hi
        if hi * np.linalg.norm(direction) > THRESHOLD_SEARCH_MAX:
            return None
    if warns(lo):
        return 0.0
    for _ in range(60):      # relative 1e-18 of the bracket: converged
        mid = 0.5 * (lo + hi)
        if warns(mid):
            hi = mid
        else:
            lo = mid
    return float(hi * np.linalg.norm(direction))


def switching_condition(friction=None, controller="discontinuous", gains=None,
                        *, disturbance=None, reference=None, arm=None,
                        t_final=10.0, velocity_margin=0.0):
    """A law's sufficient condition for a bounded disturbance, friction included.

    Law (c) guarantees that sigma reaches zero when ``||d|| < kd`` (eq. 21);
    with friction the disturbance is ``d + f``, and ``||d + f|| <= || |d| +
    f_bound ||``.  The condition is the law's own: its scenario check
    (:meth:`~manipctl.laws.ControlLaw.check`) is asked at that worst
    disturbance, and its threshold found by bisection on the same check.

    Parameters
    ----------
    friction : Friction, optional
        None: the disturbance alone.
    controller : str or ControlLaw
    gains : dict, optional
    disturbance : array_like, shape (n,), optional
        Constant torque disturbance (N m).
    reference, arm, t_final, velocity_margin
        As for :func:`friction_bound`.

    Returns
    -------
    SwitchingCondition

    Notes
    -----
    The condition is sufficient: it fails where the guarantee fails, not
    necessarily the tracking (friction opposes the motion, so its sign is
    not the worst case at every instant).

    Examples
    --------
    >>> import manipctl as mc
    >>> c = mc.linear.switching_condition(mc.Friction(coulomb=1.0),
    ...                                   gains={"kd": 2.0})
    >>> c.holds, round(c.norm, 4), round(c.threshold, 6)
    (True, 1.4142, 2.0)
    """
    sc = _scenario(controller, gains, arm, reference, t_final, disturbance)
    law = sc.law
    worst = np.abs(sc.disturbance)
    if friction is not None:
        worst = worst + friction_bound(friction, reference=sc.reference,
                                       arm=sc.arm, t_final=sc.t_final,
                                       velocity_margin=velocity_margin)
    norm = float(np.linalg.norm(worst))
    direction = worst if norm > 0 else np.ones(sc.n_joints)
    threshold = _threshold(law, sc, direction)
    if threshold is None:
        return SwitchingCondition(law.name, worst, norm, None, None, None)
    texts = law.check(dataclasses.replace(sc, disturbance=worst))
    holds = norm < threshold
    return SwitchingCondition(law.name, worst, norm, threshold, holds,
                              "; ".join(texts) if texts else None)


@dataclasses.dataclass
class Reversal:
    """One velocity reversal of the reference and the error it predicts.

    Attributes
    ----------
    joint : int
        Index of the joint.
    time : float
        When ``q_d,i'`` changes sign (s).
    dinv : float
        ``(D(q_d)^-1)_ii`` there (1 for a model driven by torque).
    peak : float
        Predicted peak ``|e_i - e_i(t_r)|`` after it (rad):
        ``2 Fc_i |dinv| max|step response|``.
    """

    joint: int
    time: float
    dinv: float
    peak: float


@dataclasses.dataclass
class ReversalPrediction:
    """Hunting at velocity reversals, predicted by a law's linear model.

    Attributes
    ----------
    reversals : list of Reversal
    step_peak : float
        ``max_t |y(t)|`` of the model's unit step response.
    step_settling : float
        When that response last leaves 10 % of its peak (s), the transient
        over: reversals closer than this overlap, and the prediction (one
        isolated step) no longer applies.
    controller : str
    gains : dict
    """

    reversals: list
    step_peak: float
    step_settling: float
    controller: str
    gains: dict

    @property
    def peaks(self):
        """Predicted peaks, one per reversal (ndarray)."""
        return np.array([r.peak for r in self.reversals])

    def isolated(self, t_final):
        """Per reversal: the model's transient fits before the next one and the run's end.

        Parameters
        ----------
        t_final : float

        Returns
        -------
        ndarray of bool
        """
        times = np.array([r.time for r in self.reversals])
        out = []
        for r in self.reversals:
            later = times[(times > r.time)]
            nxt = min(later.min() if later.size else math.inf, t_final)
            earlier = times[times < r.time]
            prev = earlier.max() if earlier.size else 0.0
            out.append(r.time > 0 and nxt - r.time >= self.step_settling
                       and r.time - prev >= self.step_settling)
        return np.array(out, dtype=bool)

    def measure(self, result):
        """The excursion ``max |e_i(t) - e_i(t_r)|`` of a run after each reversal.

        Over ``[t_r, t_r + step_settling]`` (cut at the run's end).

        Parameters
        ----------
        result : SimulationResult
            A run of the same law with this friction, started on the
            reference.

        Returns
        -------
        ndarray
        """
        t = np.asarray(result.t, dtype=float)
        e = np.asarray(result.error, dtype=float)
        out = []
        for r in self.reversals:
            k0 = int(np.searchsorted(t, r.time))
            k0 = min(k0, t.size - 1)
            win = (t >= t[k0]) & (t <= r.time + self.step_settling)
            out.append(float(np.abs(e[r.joint, win] - e[r.joint, k0]).max()))
        return np.array(out)

    def table(self):
        """Plain-text table, one row a reversal.

        Returns
        -------
        str
        """
        rows = [f"{'joint':<6} {'t/s':>7} {'D^-1_ii':>9} {'peak/rad':>10}"]
        for r in self.reversals:
            rows.append(f"{r.joint + 1:<6} {r.time:7.3f} {r.dinv:9.4g} "
                        f"{r.peak:10.4g}")
        return "\n".join(rows)

    def __repr__(self):
        return (f"ReversalPrediction({self.controller}: {len(self.reversals)} "
                f"reversals, peak error up to "
                f"{self.peaks.max() if self.reversals else 0.0:.4g} rad)")


def reversal_prediction(friction, controller="inverse-dynamics", gains=None,
                        *, reference=None, arm=None, t_final=10.0,
                        n_points=20001):
    """The error transient each velocity reversal causes, from the linear model.

    While joint ``i`` moves one way its Coulomb torque ``-Fc_i sign(q_i')``
    is a constant disturbance, which integral action cancels (eq. 7).  At a
    reversal it steps by ``2 Fc_i``; through ``delta = D(q)^-1 d`` that is a
    step of ``2 Fc_i (D^-1)_ii`` in joint ``i``'s acceleration disturbance,
    and eq. 6 turns it into an error transient of peak
    ``2 Fc_i |(D^-1)_ii| max_t |y(t)|``, ``y`` the step response of
    ``s / (s^3 + kd s^2 + kp s + ki)`` (any law's declared single-joint
    model; a model driven by torque takes no ``D^-1``).

    Parameters
    ----------
    friction : Friction
    controller : str or ControlLaw
        A law declaring a single-joint linear error model (law (a)).
    gains : dict, optional
    reference, arm, t_final
        As for :func:`friction_bound`.  Reversals are the sign changes of
        the reference's velocities, and ``t = 0`` for a joint whose
        reference starts at rest (half a step there: the torque rises from
        0 to ``Fc``).
    n_points : int
        Times at which the reference is sampled for its sign changes.

    Returns
    -------
    ReversalPrediction

    Raises
    ------
    ValueError
        If the law has no single-joint linear error model, or it is not
        stable (its step response does not settle).

    Notes
    -----
    First order, on purpose: ``D`` is frozen at the reversal point, only
    its diagonal is kept (the coupling ``(D^-1)_ij`` moves joint ``j`` by
    its own transient, not predicted here), the viscous and Stribeck terms
    are ignored, the ``tanh`` of width ``w`` is a step (valid while
    ``w / |q_d''|`` is short against the transient), and the reversal is
    the reference's, not the arm's (valid while ``|e'|`` is small against
    ``|q_d''|`` times the transient's length).  The transient must also
    end before the next reversal (:meth:`ReversalPrediction.isolated`).
    Beyond these, "hunting" grows into stick-slip, which no linear model
    predicts.

    Examples
    --------
    >>> import manipctl as mc
    >>> p = reversal_prediction(mc.Friction(coulomb=(1.0, 0.0)), t_final=5.0)
    >>> [round(r.time, 3) for r in p.reversals]     # joint 1: 0.5 cos t
    [1.571, 4.712]
    """
    from ..laws import get_law
    friction = _friction(friction)
    law = get_law(controller)
    if law.linear is None:
        raise ValueError(f"law {law.name!r} declares no linear error "
                         "model, so no reversal transient can be predicted")
    sc = _scenario(law, gains, arm, reference, t_final)
    num, den = law.linear.coefficients(law.gains_tuple(sc.gains))
    if (len(num), len(num[0])) != (1, 1):
        raise ValueError(f"the linear model of {law.name!r} is not one "
                         "transfer function per joint")
    G = ct.tf(num[0][0], den[0][0])
    poles = np.roots(den[0][0])
    if not np.all(poles.real < 0):
        raise ValueError(f"the linear model of {law.name!r} is not stable at "
                         "these gains: its step response does not settle")
    slow = float(-poles.real.max())
    T = np.linspace(0.0, 30.0 / slow, 6001)
    y = np.asarray(ct.step_response(G, T=T).outputs).reshape(-1)
    peak = float(np.abs(y).max())
    outside = np.nonzero(np.abs(y) > 0.1 * peak)[0]
    settling = float(T[min(outside[-1] + 1, T.size - 1)])
    t = _times(sc.t_final, n_points)
    qd, dqd, _ = sc.reference.sample(t)
    _, Fc, _ = friction.coefficients(sc.n_joints)
    by_torque = law.linear.input == "d"
    reversals = []
    for i in range(sc.n_joints):
        if Fc[i] == 0:
            continue
        s = np.sign(dqd[i])
        hits = [(0, 1.0)] if s[0] == 0 else []        # starts at rest
        for k in np.nonzero(s[:-1] * s[1:] < 0)[0]:
            # the zero crossing between samples, linearly interpolated
            frac = dqd[i, k] / (dqd[i, k] - dqd[i, k + 1])
            hits.append((k + frac, 2.0))
        for pos, steps in hits:
            k = int(round(pos))
            tr = float(np.interp(pos, np.arange(t.size), t))
            dinv = 1.0 if by_torque else float(
                np.linalg.inv(sc.arm.mass(qd[:, k]))[i, i])
            reversals.append(Reversal(i, tr, dinv,
                                      steps * Fc[i] * abs(dinv) * peak))
    reversals.sort(key=lambda r: (r.time, r.joint))
    return ReversalPrediction(reversals, peak, settling, law.name,
                              dict(sc.gains))

"""Eq. 6 per joint on any arm, and torque demand against the arm's limits.

With a perfect model, law (a) (inverse dynamics with integral action, eq.
2-3) cancels the arm's dynamics exactly, whatever the arm: under a constant
acceleration disturbance delta (eq. 4, ``d(t) = D(q(t)) delta``) every
joint's error is ``delta_i`` times the step response of eq. 6, decoupled
from the others -- on the paper's two links, a planar chain or a Puma 560.
:func:`eq6_per_joint` runs the nonlinear loop and holds each joint against
that prediction (python-control's step response), with a bound derived
from the solver's tolerances; a model error (the true arm carrying a
payload the model ignores, or a ``model`` with a wrong link mass) shows as
the per-joint deviation it causes.  :func:`torque_demand` holds the peak
torque of any run against the arm's ``torque_limits`` (the Panda's and
UR5's come from their URDFs' ``<limit effort>``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["TorqueDemand", "torque_demand", "JointEq6Result",
           "eq6_per_joint"]


@dataclasses.dataclass
class TorqueDemand:
    """Peak joint torques of a run against the arm's torque limits.

    Attributes
    ----------
    joint_names : tuple of str
    peak : ndarray, shape (n,)
        ``max_t |u_i(t)|`` (N m, or N for a prismatic joint).
    time : ndarray, shape (n,)
        When each peak occurs (s).
    limit : ndarray, shape (n,)
        The arm's ``torque_limits`` (inf: none declared).
    """

    joint_names: tuple
    peak: np.ndarray
    time: np.ndarray
    limit: np.ndarray

    @property
    def ratio(self):
        """``peak / limit`` per joint (0 where no limit is declared)."""
        return np.where(np.isfinite(self.limit), self.peak / self.limit, 0.0)

    @property
    def over(self):
        """Names of the joints whose peak exceeds their limit (tuple)."""
        return tuple(name for name, r in zip(self.joint_names, self.ratio)
                     if r > 1.0)

    def as_dict(self):
        """JSON-ready summary (infinite limits as None).

        Returns
        -------
        dict
        """
        return {"joints": list(self.joint_names),
                "peak": self.peak.tolist(), "time": self.time.tolist(),
                "limit": [float(v) if np.isfinite(v) else None
                          for v in self.limit],
                "ratio": self.ratio.tolist(), "over": list(self.over)}

    def table(self):
        """A plain-text table, one row a joint.

        Returns
        -------
        str
        """
        rows = [f"{'joint':<16} {'peak |u|':>10} {'at t/s':>8} "
                f"{'limit':>8} {'ratio':>6}"]
        for name, p, t, lim, r in zip(self.joint_names, self.peak, self.time,
                                      self.limit, self.ratio):
            lim_s = f"{lim:8.4g}" if np.isfinite(lim) else f"{'none':>8}"
            r_s = f"{r:6.2f}" if np.isfinite(lim) else f"{'-':>6}"
            flag = "  OVER" if r > 1.0 else ""
            rows.append(f"{name[:16]:<16} {p:10.4g} {t:8.3g} {lim_s} "
                        f"{r_s}{flag}")
        return "\n".join(rows)


def torque_demand(result, arm=None):
    """The peak torque each joint of a run demands, against its limit.

    Parameters
    ----------
    result : SimulationResult
        A run of :func:`manipctl.simulate` (its ``u``, the controller's
        torque; a disturbance is not the motors' work).
    arm : arm model, optional
        Whose ``torque_limits`` to use (default the run's true arm).

    Returns
    -------
    TorqueDemand

    Raises
    ------
    TypeError
        If `result` has no torques, or no arm is known.
    ValueError
        If the arm's joint count differs from the run's.

    Notes
    -----
    The peak is over the run's output times (``result.t``), so a torque
    spike between two output points is not seen; pass a finer ``t_eval``
    to :func:`~manipctl.simulate` to resolve one.  Limits are magnitudes:
    ``|u_i| <= limit_i``.

    Examples
    --------
    >>> import manipctl as mc
    >>> arm = mc.arm("puma560").with_limits(torque=[100, 100, 50, 10, 10, 10])
    >>> res = mc.simulate("pd-gravity", arm=arm, t_final=0.5)
    >>> demand = mc.linear.torque_demand(res)
    >>> demand.over          # kp x 0.5 rad = 50 N m on the wrist
    ('joint4', 'joint6')
    """
    u = getattr(result, "u", None)
    if u is None or getattr(result, "t", None) is None:
        raise TypeError(f"result must be a SimulationResult, got "
                        f"{type(result).__name__}")
    u = np.asarray(u, dtype=float)
    if arm is None:
        scenario = getattr(result, "scenario", None)
        if scenario is None:
            raise TypeError("this result carries no arm (a loaded result): "
                            "pass arm=")
        arm = scenario.arm
    from ..model import as_arm_model
    arm = as_arm_model(arm)
    if arm.n != u.shape[0]:
        raise ValueError(f"the arm has {arm.n} joints, the run {u.shape[0]}")
    k = np.argmax(np.abs(u), axis=1)
    rows = np.arange(u.shape[0])
    return TorqueDemand(joint_names=tuple(arm.joint_names),
                        peak=np.abs(u[rows, k]),
                        time=np.asarray(result.t, dtype=float)[k],
                        limit=np.asarray(arm.torque_limits, dtype=float).copy())


@dataclasses.dataclass
class JointEq6Result:
    """Law (a) on an arm against eq. 6, joint by joint.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times (s).
    predicted : ndarray, shape (n, N)
        ``delta_i`` times the step response of eq. 6 (rad or m).
    simulated : ndarray, shape (n, N)
        The nonlinear error ``q - q_d``.
    delta : ndarray, shape (n,)
        The constant acceleration disturbance (rad/s^2).
    joint_names : tuple of str
    gains : dict
        Gains of law (a).
    payload : float
        Payload (kg) the true arm carries and the model ignores.
    model_is_arm : bool
        True if the controller's model is the true arm (a perfect model).
    solver_bound : float
        ``nfev (atol + rtol max|x|)``: a bound on the solver's global error
        in the errors (see :func:`eq6_per_joint`, Notes).
    torque : TorqueDemand
        The run's peak torques against the arm's limits.
    rtol, atol : float
        The nonlinear run's tolerances.
    """

    t: np.ndarray
    predicted: np.ndarray
    simulated: np.ndarray
    delta: np.ndarray
    joint_names: tuple
    gains: dict
    payload: float
    model_is_arm: bool
    solver_bound: float
    torque: TorqueDemand
    rtol: float
    atol: float

    @property
    def deviation(self):
        """``max_t |simulated_i - predicted_i|`` per joint, shape (n,)."""
        return np.max(np.abs(self.simulated - self.predicted), axis=1)

    @property
    def scale(self):
        """``max_t |predicted_i|`` per joint, shape (n,)."""
        return np.max(np.abs(self.predicted), axis=1)

    @property
    def exact(self):
        """True if every joint agrees with eq. 6 within :attr:`solver_bound`."""
        return bool(np.all(self.deviation <= self.solver_bound))

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        return {"joints": list(self.joint_names), "delta": self.delta.tolist(),
                "gains": dict(self.gains), "payload": self.payload,
                "perfect_model": self.model_is_arm and not self.payload,
                "max_abs_deviation": self.deviation.tolist(),
                "max_abs_predicted": self.scale.tolist(),
                "solver_bound": self.solver_bound, "exact": self.exact,
                "torque": self.torque.as_dict(),
                "rtol": self.rtol, "atol": self.atol}

    def table(self):
        """A plain-text table, one row a joint.

        Returns
        -------
        str
        """
        rows = [f"{'joint':<16} {'max |e| eq. 6':>14} {'max |dev|':>10}"]
        for name, s, d in zip(self.joint_names, self.scale, self.deviation):
            rows.append(f"{name[:16]:<16} {s:14.4g} {d:10.3g}")
        rows.append(f"solver bound {self.solver_bound:.3g}: "
                    + ("eq. 6 holds on every joint" if self.exact else
                       "eq. 6 does not hold (model error)"))
        return "\n".join(rows)

    def plot(self):
        """Each joint's deviation from eq. 6 over time, one axis.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure
        fig = Figure(figsize=(8.0, 3.5))
        ax = fig.subplots()
        for i, name in enumerate(self.joint_names):
            ax.plot(self.t, self.simulated[i] - self.predicted[i], label=name)
        ax.axhline(self.solver_bound, color="k", lw=0.6, ls=":")
        ax.axhline(-self.solver_bound, color="k", lw=0.6, ls=":")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(r"$e_i - e_i^{\mathrm{eq.\,6}}$")
        ax.legend(fontsize="small", ncol=2)
        fig.tight_layout()
        return fig


def eq6_per_joint(arm, gains=None, *, delta=None, payload=0.0, model=None,
                  reference=None, t_final=4.0, n_points=401, rtol=1e-10,
                  atol=1e-12, engine="block"):
    """Law (a) on `arm` against eq. 6, joint by joint.

    Parameters
    ----------
    arm : arm model or str
        The true arm (anything :func:`manipctl.arm` takes).
    gains : dict, optional
        Gains of law (a) (default the paper's 12, 21, 10).
    delta : array_like, shape (n,), optional
        Constant acceleration disturbance (rad/s^2), applied as
        ``d(t) = D(q(t)) delta`` (default ``0.2, -0.2, ...``).
    payload : float
        Tip mass (kg) on the true arm only: a model error.
    model : arm model, optional
        The controller's model (default `arm` itself, without the payload:
        a perfect model).  An arm with a wrong link mass
        (:meth:`~manipctl.model.serial.SerialArm.with_link_mass`) is the
        other model error.
    reference : Reference, optional
        Default: the arm's default reference (inside its joint limits).
    t_final : float
        Simulated time (s).
    n_points : int
        Output times.
    rtol, atol : float
        Solver tolerances.
    engine : {'block', 'fast'}
        Engine of the run (the block engine integrates with DOP853).

    Returns
    -------
    JointEq6Result

    Raises
    ------
    SimulationError
        If the run fails or diverges (never returned as a result).

    Notes
    -----
    The arm starts on the reference, so eq. 6's prediction is the step
    response times delta.  With a perfect model the loop *is* linear in the
    coordinates ``(z, e, e')`` of each joint (eq. 4, matrix ``A``), and the
    nonlinear error equals the prediction up to the integration error.
    Each step keeps its local error within ``atol + rtol |x|`` in the
    solver's RMS norm, so below ``sqrt(m) (atol + rtol max|x|)`` in each of
    the ``m`` states; a local error made at ``t_k`` reaches ``t`` multiplied
    by ``exp(A (t - t_k))``, at most ``M = max_t ||exp(A t)||_inf``.
    The global error is therefore below
    ``M sqrt(m) steps (atol + rtol max|x|)``, and ``nfev >= steps`` gives
    :attr:`JointEq6Result.solver_bound`.

    Examples
    --------
    >>> import manipctl as mc
    >>> r = mc.linear.eq6_per_joint("planar:3", t_final=1.0, n_points=51)
    >>> r.exact
    True
    """
    from ..errors import SimulationError
    from ..laws import get_law
    from ..model import as_arm_model
    from ..model.robots import arm as arm_from_spec
    from ..sim.engine import ENGINES, simulate
    from .._validate import real_number, real_vector
    from .errortf import error_tf
    import control as ct

    arm = as_arm_model(arm_from_spec(arm))
    g = get_law("inverse-dynamics").validate_gains(gains)
    n = arm.n
    delta = (np.array([0.2 * (-1) ** i for i in range(n)]) if delta is None
             else real_vector("delta", delta, n))
    payload = real_number("payload", payload, nonneg=True)
    from ..sim.scenario import LIMITS, MAX_OUTPUT_POINTS
    t_final = real_number("t_final", t_final, positive=True,
                          limit=LIMITS["t_final"])
    if isinstance(n_points, bool) or not isinstance(n_points, int) \
            or not 2 <= n_points <= MAX_OUTPUT_POINTS:
        raise ValueError(f"n_points must be an integer from 2 to "
                         f"{MAX_OUTPUT_POINTS:g}, got {str(n_points)[:30]}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got "
                         f"{engine!r}")
    model_is_arm = model is None or model == arm
    from ..model.limits import arm_reference
    ref = arm_reference(reference, arm)
    qd0, dqd0, _ = ref.evaluate(0.0)
    t = np.linspace(0.0, t_final, n_points)
    kw = {"method": "DOP853"} if engine == "block" else {}
    res = simulate("inverse-dynamics", g, arm=arm, model=model or arm,
                   payload=payload, reference=ref, disturbance=delta,
                   disturbance_mode="acceleration",
                   initial_state=np.concatenate([qd0, dqd0]),
                   t_final=t_final, t_eval=t, rtol=rtol, atol=atol,
                   engine=engine, **kw)
    if res.diverged:
        raise SimulationError(f"eq. 6 per joint: the run diverged: "
                              f"{res.message}")
    step = ct.step_response(error_tf(g["kd"], g["kp"], g["ki"]), T=res.t)
    predicted = np.outer(delta, np.asarray(step.outputs).reshape(-1))
    x = np.vstack([res.q, res.dq, res.controller_states])
    local = res.scenario.atol + res.scenario.rtol * float(np.max(np.abs(x)))
    bound = (_transient_gain(g, t_final) * np.sqrt(x.shape[0]) * res.nfev
             * local)
    return JointEq6Result(
        t=res.t, predicted=predicted, simulated=res.error, delta=delta,
        joint_names=tuple(arm.joint_names), gains=g, payload=payload,
        model_is_arm=model_is_arm, solver_bound=bound,
        torque=torque_demand(res), rtol=res.scenario.rtol,
        atol=res.scenario.atol)


def _transient_gain(gains, t_final):
    """``max_{0<=t<=t_final} ||exp(A t)||_inf`` of eq. 4 for one joint.

    ``A`` acts on ``(z, e, e')`` with ``z' = e`` and
    ``e'' = -kd e' - kp e - ki z``; the bound of :func:`eq6_per_joint`.
    """
    from scipy.linalg import expm
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                  [-gains["ki"], -gains["kp"], -gains["kd"]]])
    times = np.linspace(0.0, t_final, 201)
    return max(1.0, max(float(np.abs(expm(A * ti)).sum(axis=1).max())
                        for ti in times))

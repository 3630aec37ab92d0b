"""Where eq. 6 holds under a torque limit: the torque the linear model demands.

Eq. 6 (and every linear error model a law declares) assumes the motor
delivers whatever torque the law asks for.  With a torque limit that is
true exactly as long as ``|u_i(t)| < limit_i`` along the run: then the
saturation never acts and the loop with the limit *is* the loop without.
This module predicts that torque from the linear model alone, before any
nonlinear run:

* :func:`predicted_torque` -- the law's linear error model (asked of the law
  object: :attr:`~manipctl.laws.ControlLaw.linear`) gives the error ``e`` for
  the disturbance, hence the motion ``q = q_d + e`` (the package's error is
  ``q - q_d``); the torque that produces that motion on the arm is
  ``u = D(q) q'' + C(q, q') q' + G(q) - d`` -- for law (a) exactly its
  ``D(q) v + C q' + G`` with ``v = q'' - delta`` (eq. 2-4).  Its peak per
  joint is a :class:`~manipctl.linear.TorqueDemand`.
* :func:`saturation_map` -- that peak against the limit over a grid of gain
  scalings ``a`` (the law's default poles times ``a``, placed by
  :func:`manipctl.design.place_gains`: for law (a) the paper's
  ``(s + a)^2 (s + 10 a)``) and disturbance scales: the region where eq. 6
  holds.
* :func:`windup_comparison` -- the other side of the limit: overshoot and
  settling of a run whose limit binds, with and without anti-windup (two
  block-engine runs).
"""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np

from .._validate import real_number, real_vector
from ..sim.metrics import settling_time
from .anyarm import TorqueDemand

__all__ = ["TorquePrediction", "predicted_torque", "scaled_gains",
           "SaturationMap", "saturation_map", "WindupComparison",
           "windup_comparison", "step_metrics"]


def _limits(torque_limit, n):
    from ..sim.effects import Actuator
    act = torque_limit if isinstance(torque_limit, Actuator) else \
        Actuator(torque_limit=torque_limit)
    if act.torque_limit is None:
        raise ValueError("a torque limit is needed (N m, one number or one "
                         "per joint)")
    return act.limits(n)


def _model_law(controller):
    from ..laws import get_law
    law = get_law(controller)
    if law.linear is None:
        raise ValueError(
            f"law {law.name!r} declares no linear error model "
            "(linear=LinearErrorModel(...)), so no torque can be predicted "
            "from it")
    return law


def _responses(law, gains, inputs, t, options):
    """``e, e', e''`` (each n x N) of the law's model driven by `inputs`.

    ``inputs`` (n x N) is the model's declared input signal (delta or d).
    The derivatives are the model times ``s`` and ``s^2`` (proper for any
    model of relative degree >= 2, as eq. 6's); zero initial state: the
    arm starts on the reference.
    """
    num, den = law.linear.coefficients(law.gains_tuple(gains), **options)
    n = inputs.shape[0]
    rows, cols = len(num), len(num[0])
    if (rows, cols) not in ((1, 1), (n, n)):
        raise ValueError(f"the linear model of {law.name!r} is {rows}x{cols}; "
                         f"the arm has {n} joints")
    out = np.zeros((3, n, t.size))
    for i in range(n):
        for j in range(n):
            if (rows, cols) == (1, 1):
                if i != j:
                    continue      # one model for every joint: decoupled
                nij, dij = num[0][0], den[0][0]
            else:
                nij, dij = num[i][j], den[i][j]
            if not np.any(nij) or not np.any(inputs[j]):
                continue
            for k in range(3):
                nk = np.concatenate([nij, np.zeros(k)])
                if np.trim_zeros(nk, "f").size > len(dij):
                    raise ValueError(
                        f"the linear model of {law.name!r} has relative "
                        "degree below 2: its acceleration is not defined")
                resp = ct.forced_response(ct.tf(nk, dij), T=t, U=inputs[j])
                out[k, i] += np.asarray(resp.outputs).reshape(-1)
    return out


@dataclasses.dataclass
class TorquePrediction:
    """The torque a law's linear model demands along the reference.

    Attributes
    ----------
    t : ndarray, shape (N,)
    q, dq, ddq : ndarray, shape (n, N)
        The motion ``q_d + e`` the model predicts (rad, rad/s, rad/s^2).
    e : ndarray, shape (n, N)
        The predicted error ``q - q_d``.
    u : ndarray, shape (n, N)
        The torque producing that motion (N m).
    demand : TorqueDemand
        Its peak per joint, against the limit given (inf: none).
    gains : dict
    disturbance : ndarray, shape (n,)
    disturbance_mode : str
    exact : bool
        True when the prediction is exact (an acceleration disturbance on
        a perfect model with a model from delta: eq. 4 is then linear);
        False when first order (a torque disturbance, ``delta = D(q)^-1 d``
        taken along the reference).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    e: np.ndarray
    u: np.ndarray
    demand: TorqueDemand
    gains: dict
    disturbance: np.ndarray
    disturbance_mode: str
    exact: bool

    @property
    def peak(self):
        """``max_t |u_i|`` per joint (ndarray)."""
        return self.demand.peak

    def __repr__(self):
        peak = ", ".join(f"{p:.4g}" for p in self.peak)
        return (f"TorquePrediction(peak |u| = [{peak}] N m, "
                f"{'exact' if self.exact else 'first order'})")


def _setup(controller, gains, disturbance, disturbance_mode, arm, reference,
           t_final, n_points):
    from ..sim.scenario import make_scenario
    law = _model_law(controller)
    sc = make_scenario(law, gains, arm=arm, reference=reference,
                       t_final=t_final, disturbance=disturbance,
                       disturbance_mode=disturbance_mode)
    if isinstance(n_points, bool) or not isinstance(n_points, int) \
            or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, got {n_points!r}")
    t = np.linspace(0.0, sc.t_final, n_points)
    return law, sc, t


def _torque(law, sc, t, scale_d, gains, options, cache=None, unit=None):
    """The prediction at gains `gains` and disturbance ``scale_d``.

    ``unit = (direction, responses)``: the model's responses to `direction`
    already computed; the error is linear in the disturbance, so those at
    ``scale_d = s * direction`` are ``s`` times them.
    """
    n = sc.n_joints
    qd, dqd, ddqd = sc.reference.sample(t)
    arm = sc.arm
    d = np.asarray(scale_d, dtype=float)
    accel = sc.disturbance_mode == "acceleration"
    # the model's input along the reference: delta = D(q_d)^-1 d (first
    # order in e) or d = D(q_d) delta, whichever the model is driven by
    if cache is None:
        cache = {}
    if "D" not in cache:
        cache["D"] = np.stack([arm.mass(qd[:, k]) for k in range(t.size)])
    D = cache["D"]
    if law.linear.input == "d":
        inputs = (np.einsum("kij,j->ik", D, d) if accel
                  else np.repeat(d[:, None], t.size, axis=1))
    else:
        inputs = (np.repeat(d[:, None], t.size, axis=1) if accel
                  else np.linalg.solve(D, np.repeat(d[None, :], t.size,
                                                    axis=0)[..., None])[..., 0].T)
    if unit is None:
        e, de, dde = _responses(law, gains, inputs, t, options)
    else:
        direction, resp = unit
        e, de, dde = _scale_of(d, direction) * resp
    q, dq, ddq = qd + e, dqd + de, ddqd + dde
    u = np.empty_like(q)
    for k in range(t.size):
        dist = arm.mass(q[:, k]) @ d if accel else d
        # D(q) q'' + C(q, q') q' + G(q) - d: what the arm needs for this motion
        u[:, k] = arm.computed_torque(q[:, k], dq[:, k], dq[:, k],
                                      ddq[:, k]) - dist
    return q, dq, ddq, e, u


def _scale_of(d, direction):
    k = int(np.argmax(np.abs(direction)))
    return d[k] / direction[k]


def _unit(law, sc, t, direction, gains, options, cache):
    """The model's responses to the disturbance `direction`."""
    q, dq, ddq, e, _ = _torque(law, sc, t, direction, gains, options, cache)
    qd, dqd, ddqd = sc.reference.sample(t)
    return direction, np.stack([e, dq - dqd, ddq - ddqd])


def predicted_torque(controller="inverse-dynamics", gains=None, *,
                     disturbance=None, disturbance_mode="torque", arm=None,
                     reference=None, t_final=10.0, n_points=501,
                     torque_limit=None, **options):
    """The torque a law demands along the reference, from its linear model.

    Parameters
    ----------
    controller : str or ControlLaw
        A law declaring a linear error model (law (a): eq. 6).
    gains : dict, optional
        Gains (the law's defaults otherwise).
    disturbance : array_like, shape (n,), optional
        Constant disturbance, as for :func:`manipctl.simulate`.
    disturbance_mode : {'torque', 'acceleration'}
    arm : arm model or str, optional
        The arm (default Table I); the controller's model is assumed
        perfect.
    reference : Reference, optional
        Default: the scenario's.
    t_final : float
    n_points : int
        Prediction times (``linspace(0, t_final, n_points)``).
    torque_limit : float or sequence or Actuator, optional
        Held against the peak in :attr:`TorquePrediction.demand`.
    **options
        Passed to the law's model (e.g. ``q_star`` for law (b)).

    Returns
    -------
    TorquePrediction

    Raises
    ------
    ValueError
        For a law without a linear model, or arguments
        :func:`manipctl.make_scenario` refuses.

    Notes
    -----
    The run is taken to start on the reference (zero initial error): an
    initial error adds a transient of its own, which the model's input does
    not describe.  With an acceleration disturbance and a model from delta
    (law (a)) the loop is exactly linear in the error (eq. 4) and so is the
    prediction; with a torque disturbance ``delta = D(q)^-1 d`` is taken at
    ``q_d`` (first order in ``e``).

    Examples
    --------
    >>> import manipctl as mc
    >>> p = mc.linear.predicted_torque(disturbance=(5, 1), t_final=5.0)
    >>> p.peak.shape
    (2,)
    """
    law, sc, t = _setup(controller, gains, disturbance, disturbance_mode, arm,
                        reference, t_final, n_points)
    q, dq, ddq, e, u = _torque(law, sc, t, sc.disturbance, sc.gains, options)
    limit = (np.full(sc.n_joints, math.inf) if torque_limit is None
             else _limits(torque_limit, sc.n_joints))
    k = np.argmax(np.abs(u), axis=1)
    rows = np.arange(u.shape[0])
    demand = TorqueDemand(joint_names=tuple(sc.arm.joint_names),
                          peak=np.abs(u[rows, k]), time=t[k], limit=limit)
    return TorquePrediction(
        t=t, q=q, dq=dq, ddq=ddq, e=e, u=u, demand=demand,
        gains=dict(sc.gains), disturbance=sc.disturbance.copy(),
        disturbance_mode=sc.disturbance_mode,
        exact=bool(sc.disturbance_mode == "acceleration"
                   and law.linear.input != "d"))


def scaled_gains(controller, scale, gains=None, **options):
    """Gains whose poles are the law's `gains`' poles times `scale`.

    For law (a) with the paper's gains, ``(s + a)^2 (s + 10 a)``:
    ``kd = 12 a, kp = 21 a^2, ki = 10 a^3``.  The poles are the roots of
    the law's characteristic polynomial, placed back by
    :func:`manipctl.design.place_gains` (one placement rule for the
    package).

    Parameters
    ----------
    controller : str or ControlLaw
    scale : float
        Positive: ``a > 1`` is a faster loop.
    gains : dict, optional
        The gains scaled (the law's defaults otherwise).
    **options
        Passed to the law's model and placement.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        If the law's placement cannot put every pole of its model at the
        scaled positions (law (b), whose placement takes three of them).

    Notes
    -----
    Scaling every pole by ``a`` scales time by ``1/a``: the same transient
    shapes, ``a`` times faster, with error peaks ``a^2`` smaller for an
    acceleration disturbance (the step response of eq. 6 scales so) and
    torques that grow with ``a`` wherever the initial error is not zero.

    Examples
    --------
    >>> g = scaled_gains("inverse-dynamics", 2.0)
    >>> {k: round(v, 9) for k, v in g.items()}
    {'kd': 24.0, 'kp': 84.0, 'ki': 80.0}
    """
    from ..design.placement import place_gains
    law = _model_law(controller)
    a = real_number("scale", scale, positive=True)
    g = law.validate_gains(gains)
    poles = np.roots(law.characteristic_polynomial(g, **options))
    try:
        placed = place_gains(law, a * poles, **options)
    except ValueError as exc:
        # law (b)'s placement takes 3 of its 6 poles: scaling all of them is
        # not a placement it offers
        raise ValueError(f"cannot scale the gains of {law.name!r} by placing "
                         f"its {poles.size} poles times {a:g}: {exc}") from None
    # the gains no pole fixes (none for eq. 6) keep their values
    return law.validate_gains({**g, **{k: float(v) for k, v in placed.items()}})


@dataclasses.dataclass
class SaturationMap:
    """Peak predicted torque over gain scale x disturbance scale.

    Attributes
    ----------
    scales : ndarray, shape (A,)
        Gain scalings ``a`` (:func:`scaled_gains`).
    d_scales : ndarray, shape (S,)
        Disturbance scalings: the disturbance is ``s * direction``.
    direction : ndarray, shape (n,)
    ratio : ndarray, shape (S, A)
        ``max_i max_t |u_i| / limit_i`` (below 1: the limit never acts and
        eq. 6 holds).
    limit : ndarray, shape (n,)
    controller : str
    disturbance_mode : str
    """

    scales: np.ndarray
    d_scales: np.ndarray
    direction: np.ndarray
    ratio: np.ndarray
    limit: np.ndarray
    controller: str
    disturbance_mode: str

    @property
    def inside(self):
        """Boolean grid (S, A): True where the predicted torque stays below the limit."""
        return self.ratio < 1.0

    def holds(self, scale, d_scale):
        """Whether the grid point nearest ``(scale, d_scale)`` is inside.

        Parameters
        ----------
        scale, d_scale : float

        Returns
        -------
        bool
        """
        i = int(np.argmin(np.abs(self.d_scales - d_scale)))
        j = int(np.argmin(np.abs(self.scales - scale)))
        return bool(self.inside[i, j])

    def largest_disturbance(self):
        """Per gain scale, the largest disturbance scale of the grid inside (nan: none).

        Returns
        -------
        ndarray, shape (A,)
        """
        out = np.full(self.scales.size, np.nan)
        for j in range(self.scales.size):
            ok = np.nonzero(self.inside[:, j])[0]
            if ok.size:
                out[j] = self.d_scales[ok].max()
        return out

    def __repr__(self):
        lim = ", ".join(f"{v:g}" for v in self.limit)
        return (f"SaturationMap({self.controller}, limit [{lim}] N m, "
                f"a in [{self.scales[0]:g}, {self.scales[-1]:g}], "
                f"d scale in [{self.d_scales[0]:g}, {self.d_scales[-1]:g}] "
                f"({self.disturbance_mode}): {int(self.inside.sum())} of "
                f"{self.inside.size} points inside)")

    def plot(self, ax=None):
        """The ratio as a colour map with the boundary ``ratio = 1``.

        Parameters
        ----------
        ax : matplotlib Axes, optional

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure
        if ax is None:
            fig = Figure(figsize=(6.0, 4.2))
            ax = fig.subplots()
        else:
            fig = ax.figure
        mesh = ax.pcolormesh(self.scales, self.d_scales, self.ratio,
                             shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=r"peak $|u_i|$ / limit")
        if self.ratio.min() < 1.0 < self.ratio.max() and min(self.ratio.shape) > 1:
            ax.contour(self.scales, self.d_scales, self.ratio, levels=[1.0],
                       colors="w", linewidths=1.5)
        ax.set_xlabel("gain scale a (poles times a)")
        ax.set_ylabel("disturbance scale")
        ax.set_title("eq. 6 holds where the ratio is below 1")
        return fig


def _grid(name, values):
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr < 0) \
            or np.any(np.diff(arr) <= 0):
        raise ValueError(f"{name} must be increasing, finite, non-negative "
                         "numbers")
    return arr


def saturation_map(torque_limit, controller="inverse-dynamics", *,
                   scales=(0.5, 0.75, 1.0, 1.5, 2.0, 3.0),
                   d_scales=(0.0, 2.0, 4.0, 6.0, 8.0, 10.0), direction=None,
                   gains=None, disturbance_mode="torque", arm=None,
                   reference=None, t_final=10.0, n_points=401, **options):
    """Where the torque the linear model demands stays below the limit.

    Parameters
    ----------
    torque_limit : float or sequence or Actuator
        The limit (N m).
    controller : str or ControlLaw
        A law with a linear error model.
    scales : sequence of float
        Gain scalings ``a`` (positive, increasing).
    d_scales : sequence of float
        Disturbance scalings (non-negative, increasing).
    direction : array_like, shape (n,), optional
        The disturbance at scale 1 (default ``(1, 1, ...) / sqrt(n)``, a
        unit norm).
    gains : dict, optional
        The gains at ``a = 1`` (the law's defaults).
    disturbance_mode, arm, reference, t_final, n_points, **options
        As for :func:`predicted_torque`.

    Returns
    -------
    SaturationMap

    Notes
    -----
    The error is linear in the disturbance, so the model is run once per
    gain scale at the unit direction and scaled; only the arm's torque is
    computed per point.

    Examples
    --------
    >>> import manipctl as mc
    >>> m = mc.linear.saturation_map(30.0, scales=(1, 2), d_scales=(0, 5),
    ...                              t_final=4.0, n_points=101)
    >>> m.inside.shape
    (2, 2)
    """
    law, sc, t = _setup(controller, gains, None, disturbance_mode, arm,
                        reference, t_final, n_points)
    n = sc.n_joints
    limit = _limits(torque_limit, n)
    scales = _grid("scales", scales)
    if scales[0] <= 0:
        raise ValueError("scales must be positive (a gain scaling)")
    d_scales = _grid("d_scales", d_scales)
    direction = (np.full(n, 1.0 / math.sqrt(n)) if direction is None
                 else real_vector("direction", direction, n))
    ratio = np.empty((d_scales.size, scales.size))
    cache = {}
    for j, a in enumerate(scales):
        g = scaled_gains(law, a, sc.gains, **options)
        unit = _unit(law, sc, t, direction, g, options, cache)
        for i, s in enumerate(d_scales):
            u = _torque(law, sc, t, s * direction, g, options, cache,
                        unit)[4]
            ratio[i, j] = float(np.max(np.abs(u).max(axis=1) / limit))
    return SaturationMap(scales=scales, d_scales=d_scales,
                         direction=direction, ratio=ratio, limit=limit,
                         controller=law.name,
                         disturbance_mode=sc.disturbance_mode)


def step_metrics(result, band=0.02):
    """Overshoot and settling time of each joint's error in a run.

    Parameters
    ----------
    result : SimulationResult
    band : float
        Settling band, a fraction of the initial error ``|e_i(0)|`` (or,
        for a joint starting without error, of its peak error).

    Returns
    -------
    overshoot : ndarray, shape (n,)
        ``max_t (-sign(e_i(0)) e_i(t))``, at least 0 (rad): how far the joint
        passes its target; for a joint starting without error, its peak
        ``|e_i|``.
    settling : ndarray, shape (n,)
        When ``|e_i|`` enters the band for good
        (:func:`manipctl.sim.metrics.settling_time`: the last crossing,
        interpolated; 0 if never outside, the end time if outside at the
        end), s.

    Notes
    -----
    Read off the output samples (``result.t``): a finer ``t_eval`` resolves
    a sharper peak.

    Examples
    --------
    >>> import manipctl as mc
    >>> res = mc.simulate(reference=mc.SetPoint((1.0, 0.5)), t_final=2.0)
    >>> over, settling = step_metrics(res)
    >>> over.shape, settling.shape
    ((2,), (2,))
    """
    band = real_number("band", band, positive=True)
    e = np.asarray(result.error, dtype=float)
    t = np.asarray(result.t, dtype=float)
    e0 = e[:, 0]
    s = np.sign(e0)
    over = np.where(s != 0, np.max(-s[:, None] * e, axis=1),
                    np.max(np.abs(e), axis=1))
    over = np.maximum(over, 0.0)
    size = np.where(e0 != 0, np.abs(e0), np.max(np.abs(e), axis=1))
    return over, settling_time(t, e, band * size)


@dataclasses.dataclass
class WindupComparison:
    """One scenario under a torque limit, with and without anti-windup.

    Attributes
    ----------
    overshoot, overshoot_aw : ndarray, shape (n,)
        Per joint, without and with anti-windup (rad; :func:`step_metrics`).
    settling, settling_aw : ndarray, shape (n,)
        Settling times (s).
    peak_u : ndarray, shape (n,)
        ``max |u_i|`` without anti-windup (the limit binds when it equals
        the limit).
    limit : ndarray, shape (n,)
    anti_windup : AntiWindup
    plain, cured : SimulationResult
        The two runs.
    """

    overshoot: np.ndarray
    overshoot_aw: np.ndarray
    settling: np.ndarray
    settling_aw: np.ndarray
    peak_u: np.ndarray
    limit: np.ndarray
    anti_windup: object
    plain: object
    cured: object

    @property
    def binds(self):
        """True if the limit is reached in the run without anti-windup."""
        return bool(np.any(self.peak_u >= self.limit * (1 - 1e-9)))

    def table(self):
        """Plain-text table, one row a joint.

        Returns
        -------
        str
        """
        rows = [f"{'joint':<8} {'overshoot':>10} {'with AW':>9} "
                f"{'settling/s':>10} {'with AW':>8}"]
        for i in range(self.overshoot.size):
            rows.append(f"{i + 1:<8} {self.overshoot[i]:10.4g} "
                        f"{self.overshoot_aw[i]:9.4g} {self.settling[i]:10.3g} "
                        f"{self.settling_aw[i]:8.3g}")
        return "\n".join(rows)

    def __repr__(self):
        return (f"WindupComparison({self.anti_windup.method}: max overshoot "
                f"{self.overshoot.max():.4g} -> {self.overshoot_aw.max():.4g} "
                f"rad; limit {'binds' if self.binds else 'never reached'})")


def windup_comparison(torque_limit, controller="inverse-dynamics", gains=None,
                      *, anti_windup=None, band=0.02, **simulate_kw):
    """Overshoot and settling under a torque limit, with and without anti-windup.

    Parameters
    ----------
    torque_limit : float or sequence or Actuator
        The limit (N m).
    controller : str or ControlLaw
        A law declaring integral states (``integrates=``).
    gains : dict, optional
    anti_windup : AntiWindup, optional
        Default back-calculation, ``kaw = 1``.
    band : float
        Settling band (:func:`step_metrics`).
    **simulate_kw
        Passed to both runs of :func:`manipctl.simulate` (block engine):
        a ``reference`` (a :class:`~manipctl.SetPoint` makes overshoot the
        usual one), ``t_final``, ...

    Returns
    -------
    WindupComparison

    Raises
    ------
    ValueError
        If the law declares no integral state.
    SimulationError
        If a run diverges (never returned as a result).

    Notes
    -----
    The scenario is the caller's; overshoot and settling are those of
    :func:`step_metrics`.  For law (a) on a step to (1, 0.5) rad under 20 N m
    back-calculation halves the overshoot (``tests/test_effects.py``).

    Examples
    --------
    >>> import manipctl as mc
    >>> w = windup_comparison(20.0, reference=mc.SetPoint((1.0, 0.5)),
    ...                       t_final=8.0)
    >>> w.binds, bool(w.overshoot_aw.max() <= 0.5 * w.overshoot.max())
    (True, True)
    """
    from ..errors import SimulationError
    from ..sim.effects import Actuator, AntiWindup
    from ..sim.engine import simulate
    act = torque_limit if isinstance(torque_limit, Actuator) else \
        Actuator(torque_limit=torque_limit)
    aw = AntiWindup() if anti_windup is None else anti_windup
    simulate_kw.setdefault("engine", "block")
    runs = []
    for a in (None, aw):
        res = simulate(controller, gains, actuator=act, anti_windup=a,
                       **simulate_kw)
        if res.diverged:
            raise SimulationError(f"windup comparison: a run diverged: "
                                  f"{res.message}")
        runs.append(res)
    plain, cured = runs
    o0, s0 = step_metrics(plain, band)
    o1, s1 = step_metrics(cured, band)
    return WindupComparison(
        overshoot=o0, overshoot_aw=o1, settling=s0, settling_aw=s1,
        peak_u=np.abs(plain.u).max(axis=1),
        limit=act.limits(plain.u.shape[0]), anti_windup=aw, plain=plain,
        cured=cured)

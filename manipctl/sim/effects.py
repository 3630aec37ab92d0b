"""Effects between the law and the arm: actuator limits and joint friction.

Each effect is described once, as plain data in the
:class:`~manipctl.sim.scenario.Scenario` (``simulate(..., actuator=...,
friction=...)``), and built as a python-control block that
:func:`~manipctl.sim.block.closed_loop` places in the diagram::

    controller --tau--> actuator --u--> arm --q,dq--+
                                         ^          |
                                 friction <---dq----+
                                  (f)

* :class:`Actuator`: per-joint torque limits, a torque rate limit and a
  first-order torque (current-loop) lag.  The arm receives
  ``u = clip(tau, -limit, limit)`` (block ``actuator``), passed through a
  rate-limited lag with a state per joint when a rate limit or a lag is
  given (block ``actuator_dynamics``, see :class:`Actuator`); the result's
  ``u`` (the CSV's ``u1..``) is the torque the arm receives.
* :class:`Friction`: joint friction in the true arm, a torque
  ``f = -(B q' + (Fc + Fs exp(-(q'/vs)^2)) tanh(q'/w))`` per joint --
  viscous ``B``, Coulomb ``Fc`` with its sign regularised by ``tanh`` over
  the width ``w``, an optional Stribeck excess ``Fs`` decaying over ``vs``.
  Every term has the sign of ``-q'``, so the friction power ``f . q'`` is
  never positive.

* :class:`AntiWindup`: the law's declared integral states
  (``integrates=``) protected under a torque limit, by conditional
  integration or back-calculation -- inside the law's block, since the
  saturation is a static function of its output.

The default (no effect) places no block at all: the diagram, and every
result, is today's.  The formulas (:func:`saturate`, :func:`lag_rate`,
:func:`friction_torque`, :func:`protected_rate`) are written once, on
numbers: the block engine calls them on arrays, and the fast engine
(:mod:`manipctl.sim.fast`) compiles the same functions with numba, fed by
the same per-joint coefficients (:meth:`Actuator.limits`,
:meth:`Friction.coefficients`, :func:`windup_signs`).
"""

from __future__ import annotations

import dataclasses
import math

import control as ct
import numpy as np

from .._validate import per_joint, real_number

__all__ = ["Actuator", "Friction", "AntiWindup", "actuator_system",
           "actuator_dynamics_system", "actuator_blocks", "actuator_states",
           "saturate", "lag_rate", "friction_torque", "protected_rate",
           "windup_signs", "friction_system", "anti_windup_controller", "controller_system",
           "integral_slots", "ANTI_WINDUP_METHODS"]


#: Largest friction coefficient or torque limit accepted (N m, N m s/rad):
#: beyond it the arm's dynamics overflow, far beyond any motor.
EFFECT_LIMIT = 1e6

#: Narrowest tanh width and Stribeck velocity (rad/s): a narrower one is a
#: discontinuity the adaptive solver stalls on.
MIN_WIDTH = 1e-6


def _per_joint(name, value, n, allow_inf=False):
    """One value for every joint, or one per joint: a validated array."""
    def check(v):
        if allow_inf and isinstance(v, float) and math.isinf(v) and v > 0:
            return math.inf
        return real_number(name, v, nonneg=True,
                           limit=None if allow_inf else EFFECT_LIMIT)
    return per_joint(name, value, n, check)


def saturate(tau, limit):
    """The torque limit: ``tau`` clipped to ``[-limit, limit]``.

    The one formula of the saturation, written on numbers so that numba
    compiles it for the fast engine and the block engine calls it on arrays
    (where it is ``np.clip``, operation for operation).

    Parameters
    ----------
    tau, limit : float or ndarray

    Returns
    -------
    float or ndarray
    """
    return np.minimum(np.maximum(tau, -limit), limit)


def lag_rate(command, torque, time_constant, rate_limit):
    """The rate of the actuator's torque state: a first-order lag, rate-limited.

    ``u' = clip((command - u) / time_constant, -rate_limit, rate_limit)``:
    the torque follows the (limited) command with the lag's time constant,
    never faster than the rate limit.  The one formula, on numbers (numba
    compiles it) or arrays (the block engine).

    Parameters
    ----------
    command, torque : float or ndarray
        The limited command and the torque the arm receives (N m).
    time_constant : float
        Of the lag (s).
    rate_limit : float or ndarray
        N m/s (``inf``: none).

    Returns
    -------
    float or ndarray
        N m/s.
    """
    return saturate((command - torque) / time_constant, rate_limit)


def friction_torque(dq, viscous, coulomb, stribeck, width, stribeck_velocity):
    """The friction torque at velocity `dq`: the one formula of both engines.

    ``-(B dq + (Fc + Fs exp(-(dq/vs)^2)) tanh(dq/w))``, on numbers (numba
    compiles it) or arrays (the block engine, :meth:`Friction.torque`).

    Parameters
    ----------
    dq : float or ndarray
        Joint velocity (rad/s).
    viscous : float or ndarray
        ``B``, N m s/rad.
    coulomb : float or ndarray
        ``Fc``, N m.
    stribeck : float or ndarray
        ``Fs``, the Stribeck excess over ``Fc`` at rest, N m.
    width : float
        ``w``, the velocity width of the regularised sign, rad/s.
    stribeck_velocity : float
        ``vs``, the Stribeck velocity, rad/s.

    Returns
    -------
    float or ndarray
        N m.
    """
    level = coulomb + stribeck * np.exp(-(dq / stribeck_velocity) ** 2)
    return -(viscous * dq + level * np.tanh(dq / width))


def protected_rate(rate, tau, excess, sign, kaw, conditional):
    """One integral state's rate under anti-windup (see :class:`AntiWindup`).

    Parameters
    ----------
    rate : float
        The law's own rate ``r_i``.
    tau : float
        The law's torque on the joint.
    excess : float
        ``clip(tau) - tau`` (0 while the joint does not saturate).
    sign : float
        ``s_i``, the sign of ``d tau_i / d z_i``.
    kaw : float
        Back-calculation gain.
    conditional : bool
        Conditional integration instead of back-calculation.

    Returns
    -------
    float
    """
    if conditional:
        if excess != 0.0 and sign * rate * tau > 0.0:
            return 0.0
        return rate
    return rate + sign * kaw * excess


#: Shortest torque lag (s): a faster one makes the loop so stiff that an
#: explicit solver grinds (its steps are bounded by the time constant).
MIN_TORQUE_LAG = 1e-5

#: Time constant (s) with which the rate-limited torque tracks its command
#: when no torque lag is given: fast against the arm (its closed-loop time
#: constants are 0.1 s and more), slow enough for an adaptive solver.
RATE_TRACKING = 1e-3


def _positive_numbers(name, value, unit):
    for v in np.atleast_1d(np.asarray(value, dtype=object)):
        if isinstance(v, bool) or not isinstance(
                v, (int, float, np.integer, np.floating)):
            raise TypeError(f"{name} must be numbers, got {v!r:.40}")
        if not (0 < v < math.inf):
            raise ValueError(f"{name} must be positive and finite ({unit}), "
                             f"got {float(v):g}")


@dataclasses.dataclass(frozen=True)
class Actuator:
    """The joint actuators: torque limits, a rate limit and a torque lag.

    The law's torque ``tau`` becomes the torque ``u`` the arm receives in
    up to three stages, each optional::

        tau --limit--> c = clip(tau, -L, L) --lag, rate limit--> u

    Without a rate limit or a lag ``u = c`` (a static block).  With either
    one, ``u`` is a state per joint (zero at t = 0, the motor at rest),
    realised in continuous time as a first-order lag whose rate saturates::

        u' = clip((c - u) / T, -R, R)

    with ``T`` the torque lag (or :data:`RATE_TRACKING` when only a rate
    limit is given: ``u`` then follows ``c`` closely whenever the rate
    allows) and ``R`` the rate limit (``inf`` without one).  The right-hand
    side is Lipschitz in ``u`` and continuous in ``c``, so the ODE stays
    well posed for an adaptive solver (an ideal rate limiter, ``u' = R
    sign(c - u)``, would chatter).  ``|u| <= L`` holds for the exact
    solution (``c`` stays within the limit and the lag cannot overshoot
    it); the arm receives ``clip(u, -L, L)``, so it holds at every
    computed value too.

    Parameters
    ----------
    torque_limit : float or sequence of float, optional
        Largest torque magnitude in N m, one value for every joint or one per
        joint (positive, finite).  None: no limit.
    rate_limit : float or sequence of float, optional
        Largest torque rate in N m/s, for every joint or one per joint
        (positive, finite).  None: no limit.
    torque_lag : float, optional
        Time constant in s of the first-order torque (current-loop) lag
        (finite, at least :data:`MIN_TORQUE_LAG`).  None: no lag.

    Examples
    --------
    >>> import manipctl as mc
    >>> res = mc.simulate("inverse-dynamics", t_final=1.0,
    ...                   actuator=mc.Actuator(torque_limit=5.0))
    >>> bool(abs(res.u).max() <= 5.0)
    True
    """

    torque_limit: object = None
    rate_limit: object = None
    torque_lag: object = None

    def __post_init__(self):
        if self.torque_limit is not None:
            _positive_numbers("torque_limit", self.torque_limit, "N m")
        if self.rate_limit is not None:
            _positive_numbers("rate_limit", self.rate_limit, "N m/s")
        if self.torque_lag is not None:
            if np.ndim(self.torque_lag) != 0:
                raise TypeError(f"torque_lag must be one number (s), got "
                                f"{self.torque_lag!r:.40}")
            _positive_numbers("torque_lag", self.torque_lag, "s")
            if self.torque_lag < MIN_TORQUE_LAG:
                raise ValueError(
                    f"torque_lag = {float(self.torque_lag):g} s is too short: "
                    f"at least {MIN_TORQUE_LAG:g} s (a faster lag is too stiff "
                    "for the solver; leave it out for an instant torque)")

    @property
    def empty(self):
        """True if the actuator changes nothing (no limit, rate or lag)."""
        return (self.torque_limit is None and self.rate_limit is None
                and self.torque_lag is None)

    @property
    def dynamic(self):
        """True if the torque is a state (a rate limit or a lag is given)."""
        return self.rate_limit is not None or self.torque_lag is not None

    @property
    def time_constant(self):
        """``T`` of the torque state's lag (s; see the class docstring)."""
        return RATE_TRACKING if self.torque_lag is None \
            else float(self.torque_lag)

    def check(self, n):
        """Refuse a per-joint value of the wrong count for `n` joints.

        Parameters
        ----------
        n : int

        Raises
        ------
        ValueError
            As :meth:`limits` and :meth:`rates`.
        """
        self.limits(n)
        self.rates(n)

    def limits(self, n):
        """The torque limit of each of `n` joints (ndarray; inf without a limit).

        Parameters
        ----------
        n : int

        Returns
        -------
        ndarray
        """
        if self.torque_limit is None:
            return np.full(n, math.inf)
        return _per_joint("torque_limit", self.torque_limit, n, allow_inf=True)

    def rates(self, n):
        """The rate limit of each of `n` joints (ndarray; inf without one).

        Parameters
        ----------
        n : int

        Returns
        -------
        ndarray
        """
        if self.rate_limit is None:
            return np.full(n, math.inf)
        return _per_joint("rate_limit", self.rate_limit, n, allow_inf=True)

    def apply(self, tau, limits):
        """The torque the arm receives for a commanded `tau` (the limit).

        Parameters
        ----------
        tau : ndarray
        limits : ndarray
            From :meth:`limits`.

        Returns
        -------
        ndarray
        """
        return saturate(tau, limits)


def actuator_states(scenario):
    """Number of actuator states of a run (0, or one torque per joint).

    The engines append them after the law's states (the block diagram's
    order: arm, controller, actuator); a result reports them as its torque
    ``u``, not as controller states.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    int
    """
    act = scenario.actuator
    return scenario.n_joints if act is not None and act.dynamic else 0


@dataclasses.dataclass(frozen=True)
class Friction:
    """Joint friction of the true arm (viscous, Coulomb, optional Stribeck).

    Parameters
    ----------
    viscous : float or sequence of float
        ``B`` in N m s/rad (non-negative), for every joint or one per joint.
    coulomb : float or sequence of float
        ``Fc`` in N m (non-negative).
    width : float
        Velocity scale ``w`` in rad/s of the ``tanh`` that regularises the
        sign of q' (positive; default 0.01).
    stribeck : float or sequence of float
        Stribeck excess ``Fs`` in N m (non-negative; default 0: none).
    stribeck_velocity : float
        Its velocity scale ``vs`` in rad/s (positive; default 0.1).
    """

    viscous: object = 0.0
    coulomb: object = 0.0
    width: float = 0.01
    stribeck: object = 0.0
    stribeck_velocity: float = 0.1

    def __post_init__(self):
        for name in ("viscous", "coulomb", "stribeck"):
            for v in np.atleast_1d(np.asarray(getattr(self, name), dtype=object)):
                real_number(f"friction {name}", v, nonneg=True,
                            limit=EFFECT_LIMIT)
        for name in ("width", "stribeck_velocity"):
            v = real_number(f"friction {name}", getattr(self, name),
                            positive=True)
            if v < MIN_WIDTH:
                raise ValueError(f"friction {name} = {v:g} rad/s is too narrow: "
                                 f"at least {MIN_WIDTH:g} (a sharper sign is a "
                                 "discontinuity the solver stalls on)")

    def check(self, n):
        """Refuse a per-joint coefficient of the wrong count for `n` joints.

        Parameters
        ----------
        n : int

        Raises
        ------
        ValueError
            As :meth:`coefficients`.
        """
        self.coefficients(n)

    def coefficients(self, n):
        """``(B, Fc, Fs)`` per joint for an arm of `n` joints.

        Parameters
        ----------
        n : int

        Returns
        -------
        tuple of ndarray
        """
        return tuple(_per_joint(f"friction {name}", getattr(self, name), n)
                     for name in ("viscous", "coulomb", "stribeck"))

    def torque(self, dq, coefficients=None):
        """The friction torque at joint velocities `dq` (N m).

        Parameters
        ----------
        dq : array_like, shape (n,) or (n, N)
        coefficients : tuple, optional
            From :meth:`coefficients` (computed when not given).

        Returns
        -------
        ndarray
            ``-(B dq + (Fc + Fs exp(-(dq/vs)^2)) tanh(dq/w))``.
        """
        dq = np.asarray(dq, dtype=float)
        B, Fc, Fs = coefficients or self.coefficients(dq.shape[0])
        if dq.ndim == 2:
            B, Fc, Fs = B[:, None], Fc[:, None], Fs[:, None]
        return friction_torque(dq, B, Fc, Fs, self.width,
                               self.stribeck_velocity)


def _vec(name, n):
    return [f"{name}[{i}]" for i in range(n)]


def actuator_system(actuator, n, name="actuator", output="u"):
    """The actuator's torque limit as a static python-control block.

    =======  ==============================================
    inputs   ``tau[i]``: the law's torque command (N m)
    outputs  ``u[i]``: the torque after the limit (N m); ``c[i]`` (the
             limited command) when a torque state follows
             (:func:`actuator_dynamics_system`)
    =======  ==============================================

    Parameters
    ----------
    actuator : Actuator
    n : int
        Joints.
    name : str
    output : str
        Name of the output signal.

    Returns
    -------
    control.NonlinearIOSystem
    """
    limits = actuator.limits(n)
    apply = actuator.apply

    def outfcn(t, x, u, _params):
        return apply(np.asarray(u, dtype=float), limits)

    return ct.nlsys(None, outfcn, inputs=_vec("tau", n), outputs=_vec(output, n),
                    name=name)


def actuator_dynamics_system(actuator, n, name="actuator_dynamics",
                             command="c"):
    """The actuator's rate limit and torque lag: a block with a state per joint.

    ``u' = clip((c - u) / T, -R, R)``, output ``clip(u, -L, L)`` (see
    :class:`Actuator` for why this realisation).

    =======  ==============================================
    states   ``u1..`` the torque of each joint's motor (N m), 0 at t = 0
    inputs   ``c[i]``: the limited command (N m), or ``tau[i]`` without a
             torque limit (`command`)
    outputs  ``u[i]``: the torque the arm receives (N m)
    =======  ==============================================

    Parameters
    ----------
    actuator : Actuator
        With a rate limit or a torque lag (:attr:`Actuator.dynamic`).
    n : int
    name : str
    command : str
        Name of the input signal.

    Returns
    -------
    control.NonlinearIOSystem
    """
    limits = actuator.limits(n)
    rates = actuator.rates(n)
    tc = actuator.time_constant

    def updfcn(t, x, u, _params):
        return lag_rate(np.asarray(u, dtype=float), np.asarray(x, dtype=float),
                        tc, rates)

    def outfcn(t, x, u, _params):
        return saturate(np.asarray(x, dtype=float), limits)

    return ct.nlsys(updfcn, outfcn, inputs=_vec(command, n),
                    outputs=_vec("u", n), states=[f"u{i + 1}" for i in range(n)],
                    name=name)


def actuator_blocks(actuator, n):
    """The actuator's blocks between the law's ``tau`` and the arm's ``u``.

    The limit (:func:`actuator_system`) when one is given, then the torque
    state (:func:`actuator_dynamics_system`) when a rate limit or a lag is;
    none for an empty actuator.

    Parameters
    ----------
    actuator : Actuator or None
    n : int

    Returns
    -------
    list of control.NonlinearIOSystem
    """
    if actuator is None or actuator.empty:
        return []
    blocks = []
    limited = actuator.torque_limit is not None
    if limited:
        blocks.append(actuator_system(
            actuator, n, output="c" if actuator.dynamic else "u"))
    if actuator.dynamic:
        blocks.append(actuator_dynamics_system(
            actuator, n, command="c" if limited else "tau"))
    return blocks


def friction_system(friction, n, name="friction"):
    """Joint friction as a static python-control block.

    =======  ==============================================
    inputs   ``dq[i]``: joint velocities (rad/s)
    outputs  ``f[i]``: friction torque on each joint (N m)
    =======  ==============================================

    Parameters
    ----------
    friction : Friction
    n : int
    name : str

    Returns
    -------
    control.NonlinearIOSystem
    """
    coefficients = friction.coefficients(n)
    torque = friction.torque

    def outfcn(t, x, u, _params):
        return torque(np.asarray(u, dtype=float), coefficients)

    return ct.nlsys(None, outfcn, inputs=_vec("dq", n), outputs=_vec("f", n),
                    name=name)


#: Anti-windup methods.
ANTI_WINDUP_METHODS = ("back-calculation", "conditional")


@dataclasses.dataclass(frozen=True)
class AntiWindup:
    """Anti-windup of the law's declared integral states under a torque limit.

    Applied to the states the law declares with ``integrates=(...)``
    (:func:`~manipctl.laws.control_law`), one entry per joint, so no law needs
    code of its own.  With ``tau`` the law's torque and ``u = clip(tau)`` the
    torque the arm receives (an :class:`Actuator` limit is needed):

    * ``'back-calculation'``: ``z_i' = r_i + kaw (u_i - tau_i)``, the
      integrator bled by the excess torque (``r`` the law's own rate);
    * ``'conditional'``: ``z_i' = 0`` while joint ``i`` saturates and ``r_i``
      has the sign of ``tau_i`` (integrating would push further into the
      limit), else ``r_i``.

    Which way an integral state moves its joint's torque is asked of the
    law, not assumed: the sign ``s_i`` of ``d tau_i / d z_i`` at the run's
    initial state (``+`` for law (a)'s ``ki z``, ``-`` for law (b)'s
    ``- d_hat``), found by a finite difference of the law's own torque, so
    the rules read ``z_i' = r_i + s_i kaw (u_i - tau_i)`` and "``s_i r_i``
    has the sign of ``tau_i``".  A joint whose torque does not depend on its
    integral state there (``s_i = 0``) is left alone.

    Parameters
    ----------
    method : {'back-calculation', 'conditional'}
    kaw : float
        Back-calculation gain (positive; in state units per N m s; default
        1).
    """

    method: str = "back-calculation"
    kaw: float = 1.0

    def __post_init__(self):
        if self.method not in ANTI_WINDUP_METHODS:
            raise ValueError(f"anti-windup method must be one of "
                             f"{', '.join(ANTI_WINDUP_METHODS)}, got {self.method!r:.40}")
        real_number("kaw", self.kaw, positive=True)


def integral_slots(law, n):
    """Indices in the law's state vector of its declared integral states.

    Parameters
    ----------
    law : ControlLaw
    n : int
        Joints.

    Returns
    -------
    list of ndarray
        One index array of length `n` per declared state (entry ``i``:
        joint ``i``).

    Raises
    ------
    ValueError
        If the law declares none, or one that is not one entry per joint.
    """
    if not law.integrates:
        raise ValueError(f"anti-windup needs integral states, and law "
                         f"{law.name!r} declares none (integrates=(...))")
    out, start = [], 0
    for name, size in zip(law.states, law._sizes):
        m = n if size is None else size
        if name in law.integrates:
            if size is not None:
                raise ValueError(f"anti-windup: state {name!r} of law {law.name!r} "
                                 "has a fixed size, not one entry per joint")
            out.append(np.arange(start, start + m))
        start += m
    return out


def anti_windup_controller(ctrl, scenario):
    """The law's block with its integral states protected against windup.

    The saturation is a static function of the block's own output, so the
    corrected rate needs no signal from outside the block.

    Parameters
    ----------
    ctrl : control.NonlinearIOSystem
        The law's block (:meth:`~manipctl.laws.ControlLaw.system`).
    scenario : Scenario
        With an ``anti_windup`` and an ``actuator``.

    Returns
    -------
    control.NonlinearIOSystem
        Same signals, states and time base.
    """
    from .._compat import bound_functions
    aw = scenario.anti_windup
    n = scenario.n_joints
    limits = scenario.actuator.limits(n)
    slots = integral_slots(scenario.law, n)
    rate, out = bound_functions(ctrl)
    kaw, conditional = float(aw.kaw), aw.method == "conditional"
    signs = _torque_signs(out, scenario, slots)

    def updfcn(t, x, u, _params):
        r = np.array(rate(t, x, u), dtype=float)
        tau = np.asarray(out(t, x, u), dtype=float)
        excess = saturate(tau, limits) - tau
        for idx, s in zip(slots, signs):
            for i, j in enumerate(idx):
                r[j] = protected_rate(r[j], tau[i], excess[i], s[i], kaw,
                                      conditional)
        return r

    def outfcn(t, x, u, _params):
        return out(t, x, u)

    sys_ = ct.nlsys(updfcn, outfcn, inputs=ctrl.input_labels,
                    outputs=ctrl.output_labels, states=ctrl.state_labels,
                    dt=ctrl.dt, name=ctrl.name)
    sys_.control_law = scenario.law
    return sys_


def _torque_signs(out, scenario, slots):
    """Sign of ``d tau_i / d z_i`` per joint and integral state, at t = 0."""
    n = scenario.n_joints
    x0 = np.asarray(scenario.x0, dtype=float)
    # the block's inputs in its order: qd, dqd, ddqd, q, dq
    y = np.concatenate([np.asarray(v, dtype=float).ravel() for v in
                        scenario.reference.evaluate(0.0)] + [x0[:2 * n]])
    xc = x0[2 * n:].copy()
    base = np.asarray(out(0.0, xc, y), dtype=float)
    signs = []
    for idx in slots:
        s = np.zeros(n)
        for i, j in enumerate(idx):
            h = 1e-6 * max(1.0, abs(xc[j]))
            bumped = xc.copy()
            bumped[j] += h
            s[i] = np.sign(np.asarray(out(0.0, bumped, y), dtype=float)[i] - base[i])
        signs.append(s)
    return signs


def windup_signs(scenario):
    """``(slots, signs)`` of the scenario's anti-windup: the one rule's data.

    Both engines read these: the indices of the law's integral states
    (:func:`integral_slots`) and the sign of each one's effect on its
    joint's torque (asked of the law's own block, see :class:`AntiWindup`).

    Parameters
    ----------
    scenario : Scenario
        With an ``anti_windup``.

    Returns
    -------
    slots, signs : list of ndarray
    """
    from .._compat import bound_functions
    ctrl = scenario.law.system(scenario.gains, model=scenario.model,
                               sample_time=scenario.sample_time)
    slots = integral_slots(scenario.law, scenario.n_joints)
    _, out = bound_functions(ctrl)
    return slots, _torque_signs(out, scenario, slots)


def controller_system(scenario):
    """The scenario's law as its block, with anti-windup when asked.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    control.NonlinearIOSystem
    """
    ctrl = scenario.law.system(scenario.gains, model=scenario.model,
                               sample_time=scenario.sample_time)
    if scenario.anti_windup is not None:
        ctrl = anti_windup_controller(ctrl, scenario)
    return ctrl

"""The validated closed-loop run that every engine consumes.

:func:`make_scenario` checks every argument of :func:`manipctl.simulate`
once, against the law's own rules (its gain spec, its checks), and returns a
frozen :class:`Scenario`; the block diagram, the zero-order-hold loop, the
compiled engine and sweeps all read the same object, so they cannot disagree
on what was asked.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import warnings

import numpy as np

from .._validate import LIMITS, disturbance_vector, real_number, real_vector
from ..errors import ManipctlWarning
from ..laws.registry import get_law
from ..model import as_arm_model
from ..model.limits import arm_reference, check_reference_limits, rest_state
from ..model.reference import Reference
from ..model.two_link import ArmParams

__all__ = ["Scenario", "make_scenario", "output_times", "sample_period",
           "MIN_SAMPLE_TIME", "DEFAULT_SAMPLE_TIME", "MAX_OUTPUT_POINTS",
           "SOLVE_IVP_METHODS"]

#: Shortest sampling period of a sampled law (s).
MIN_SAMPLE_TIME = 1e-6

#: Sampling period of a sampled law when none is given (s).
DEFAULT_SAMPLE_TIME = 1e-3

#: Most output points one run may store (memory is a bound too).
MAX_OUTPUT_POINTS = 2_000_000

#: The :func:`scipy.integrate.solve_ivp` methods the block engine may use.
SOLVE_IVP_METHODS = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")

_RTOL_FLOOR = 100 * np.finfo(float).eps



def output_times(t_final, rate=100.0):
    """The output grid: `rate` points per second from 0, plus `t_final`.

    Both numbers are checked as :func:`make_scenario` checks them, and the
    number of points before anything is allocated, so a caller that derives
    a grid from a user's numbers (the command line, a sweep's config) meets
    the API's own refusals.

    Parameters
    ----------
    t_final : float
        Final time in s.
    rate : float
        Points per second (default 100).

    Returns
    -------
    ndarray

    Raises
    ------
    ValueError, TypeError
        For a `t_final` or `rate` that is not a positive finite number, or a
        grid of more than :data:`MAX_OUTPUT_POINTS` points.
    """
    t_final = real_number("t_final", t_final, positive=True,
                          limit=LIMITS["t_final"])
    rate = real_number("output rate", rate, positive=True)
    if t_final * rate > MAX_OUTPUT_POINTS:
        raise ValueError(
            f"an output rate of {rate:g} per s for t_final = {t_final:g} s is "
            f"{t_final * rate:.3g} points: at most {MAX_OUTPUT_POINTS:g}")
    key = (t_final, rate)
    grid = _GRIDS.get(key)
    if grid is None:
        n = int(math.ceil(t_final * rate - 1e-9))
        grid = np.append(np.arange(n) / rate, t_final)
        if len(_GRIDS) < 64:   # the few grids of a session, built once
            _GRIDS[key] = grid
    return grid.copy()


_GRIDS = {}


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A fully validated closed-loop run: everything an engine needs.

    Built by :func:`make_scenario` (which :func:`simulate` calls); every
    engine -- block diagram, zero-order hold, compiled, batch -- consumes the
    same object, so they cannot disagree on what was asked.

    Parameters
    ----------
    law : ControlLaw
        The control law (:mod:`manipctl.laws`).
    gains : dict
        The complete gain set.
    arm : ArmParams
        The true arm, payload included.
    model : ArmParams
        The controller's model of the arm.
    reference : Reference
        The reference trajectory.
    disturbance : ndarray, shape (2,)
        Constant torque d (or delta, see `disturbance_mode`).
    disturbance_mode : {'torque', 'acceleration'}
        How `disturbance` enters the arm.
    x0 : ndarray
        Initial state: the arm's 2 n (q, then dq), then the controller's (zeros).
    t_final : float
        Simulated time in s.
    t_eval : ndarray
        Output times.
    sample_time : float
        Sampling period of a sampled run (the exact discontinuous law, or
        any law when `digital`).
    rtol, atol : float
        Solver tolerances.
    method : str
        ``solve_ivp`` method of the block engine.
    max_rhs_evals : int
        Work bound on right-hand-side evaluations.
    max_wall_time : float
        Work bound on wall-clock seconds.
    state_bound : float
        Divergence bound on every state's magnitude.
    digital : bool
        A sample time was asked for: the law runs as a digital controller
        (zero-order hold, its states updated at the samples), whatever its
        own sampling rule.
    delay : bool
        One-sample computation delay of a sampled run: the torque computed
        from the sample at t_k is applied on [t_k+1, t_k+2).
    actuator : Actuator or None
        Torque limits, rate limit and torque lag between the law and the
        arm (:mod:`.effects`).
    friction : Friction or None
        Joint friction of the true arm (:mod:`.effects`).
    anti_windup : AntiWindup or None
        Anti-windup of the law's declared integral states (:mod:`.effects`).
    sensors : Sensors or None
        What the law reads of the arm: quantisation, noise, an estimated
        velocity (:mod:`.sensors`; None: the exact q and q').
    """

    law: object
    gains: dict
    arm: ArmParams
    model: ArmParams
    reference: Reference
    disturbance: np.ndarray
    disturbance_mode: str
    x0: np.ndarray
    t_final: float
    t_eval: np.ndarray
    sample_time: float
    rtol: float
    atol: float
    method: str
    max_rhs_evals: int
    max_wall_time: float
    state_bound: float
    digital: bool = False
    delay: bool = False
    actuator: object = None
    friction: object = None
    anti_windup: object = None
    sensors: object = None

    @property
    def controller(self):
        """The law's name (str)."""
        return self.law.name

    @property
    def n_joints(self):
        """Number of joints of the arm (int)."""
        return self.arm.n

    @property
    def sampled(self):
        """True if the law runs as a sampled (zero-order-hold) controller.

        Either a sample time was asked for (:attr:`digital`) or the law is
        sampled for its gains by its own rule (the exact discontinuous law).
        """
        return self.digital or self.law.is_sampled(self.gains)


def sample_period(law, gains, sample_time=None):
    """The sampling period of a run of `law` with `gains`: the one rule.

    Any law takes a sample time: given one, it runs as a digital controller
    (zero-order hold, its states stepped at the samples, see
    :mod:`manipctl.sim.zoh`).  Without one, a law sampled by its own rule
    for these gains (:meth:`~manipctl.laws.ControlLaw.is_sampled`, the exact
    discontinuous law) runs at :data:`DEFAULT_SAMPLE_TIME`, and every other
    law continuously.  :func:`make_scenario` and the command line both call
    this function.

    Parameters
    ----------
    law : ControlLaw
        The run's law.
    gains : dict
        Its complete, validated gains.
    sample_time : float or None
        The period the user gave (s), or None for
        :data:`DEFAULT_SAMPLE_TIME`.

    Returns
    -------
    float
        The period in s.

    Raises
    ------
    ValueError, TypeError
        For a period that is not a positive finite number or is shorter
        than :data:`MIN_SAMPLE_TIME`.
    """
    if sample_time is None:
        return DEFAULT_SAMPLE_TIME
    sample_time = real_number("sample_time", sample_time, positive=True)
    if sample_time < MIN_SAMPLE_TIME:
        raise ValueError(
            f"sample_time = {sample_time:g} s is too short: at least "
            f"{MIN_SAMPLE_TIME:g} s")
    return sample_time


_TABLE_I = ArmParams()


def _nominal_arm(n, arm=None):
    from ..model.planar import PlanarArm
    if arm is not None and not isinstance(arm, (ArmParams, PlanarArm)):
        # a robot (a SerialArm, any arm model) is its own nominal model:
        # there is no Table I of a Puma, and never a planar stand-in
        return arm
    if n == 2:
        return _TABLE_I  # frozen, so one instance serves every run
    from ..model.planar import planar_arm
    return planar_arm(n)


def make_scenario(controller="inverse-dynamics", gains=None, *,
                  disturbance=None, t_final=10.0,
                  initial_state=None, payload=0.0, arm=None,
                  model=None, reference=None, disturbance_mode="torque",
                  sample_time=None, rtol=1e-8, atol=1e-10, method="RK45",
                  t_eval=None, max_rhs_evals=2_000_000, max_wall_time=None,
                  state_bound=1e3, delay=False, actuator=None, friction=None,
                  anti_windup=None, sensors=None):
    """Validate the arguments of :func:`simulate` into a :class:`Scenario`.

    Parameters
    ----------
    controller, gains, disturbance, t_final, initial_state, payload, arm, model, reference, disturbance_mode, sample_time, rtol, atol, method, t_eval, max_rhs_evals, max_wall_time, state_bound, delay, actuator, friction, anti_windup, sensors
        As for :func:`simulate`.

    Returns
    -------
    Scenario
    """
    law = get_law(controller)
    gains = law.validate_gains(gains)
    for name, value in (("arm", arm), ("model", model)):
        if value is not None:
            as_arm_model(value, name)
    n = (arm or model or _TABLE_I).n
    # the one place: every engine, command and sweep runs a Scenario
    law.check_arm(n, arms=(arm, model))
    d = disturbance_vector(np.zeros(n) if disturbance is None else disturbance,
                           n)
    t_final = real_number("t_final", t_final, positive=True,
                          limit=LIMITS["t_final"])
    # default: at rest at the arm's home (zero but for a joint whose limits
    # exclude it, manipctl.model.limits)
    x_arm = real_vector("initial_state", rest_state(arm, n)
                        if initial_state is None else initial_state, 2 * n)
    payload = real_number("payload", payload, nonneg=True,
                          limit=LIMITS["payload"])
    digital = sample_time is not None
    sample_time = sample_period(law, gains, sample_time)
    if digital and sample_time > t_final:
        raise ValueError(
            f"sample_time = {sample_time:g} s is longer than the run "
            f"(t_final = {t_final:g} s): at most t_final")
    if not isinstance(delay, (bool, np.bool_)):
        raise TypeError(f"delay must be True or False, got {delay!r:.40}")
    delay = bool(delay)
    if delay and not (digital or law.is_sampled(gains)):
        raise ValueError(
            "delay=True needs a sampled controller: give a sample_time (the "
            "delay is one sample)")
    rtol = real_number("rtol", rtol, positive=True)
    if rtol >= 1:  # the one rule for simulate, the CLI and sweeps
        raise ValueError(f"rtol must be below 1 (a relative error), got "
                         f"{rtol:g}")
    if rtol < _RTOL_FLOOR:
        # solve_ivp raises such an rtol to 100 eps itself; doing it here
        # makes every engine integrate to the same tolerance.
        warnings.warn(f"rtol = {rtol:g} is below 100 eps; using {_RTOL_FLOOR:g}",
                      ManipctlWarning, stacklevel=3)
        rtol = _RTOL_FLOOR
    atol = real_number("atol", atol, positive=True)
    # no wall-clock bound unless asked for: whether a run succeeds must not
    # depend on the machine's load (the work bound is max_rhs_evals)
    max_wall_time = (math.inf if max_wall_time is None else
                     real_number("max_wall_time", max_wall_time, positive=True))
    state_bound = real_number("state_bound", state_bound, positive=True)
    if isinstance(max_rhs_evals, bool) \
            or not isinstance(max_rhs_evals, numbers.Integral) \
            or max_rhs_evals <= 0:
        raise ValueError(
            f"max_rhs_evals must be a positive integer, got {max_rhs_evals!r}")
    max_rhs_evals = int(max_rhs_evals)
    if disturbance_mode not in ("torque", "acceleration"):
        raise ValueError(
            "disturbance_mode must be 'torque' or 'acceleration', got "
            f"{disturbance_mode!r}")
    if not isinstance(method, str):
        raise TypeError(f"method must be a string, got {method!r:.40}")
    if method not in SOLVE_IVP_METHODS:
        # checked here for every engine: the fast engine, which does not use
        # it, accepted any text, and the block engine passed on scipy's
        # message quoting its table of solver classes
        raise ValueError(f"unknown method {method!r:.40}; choose one of "
                         f"{', '.join(SOLVE_IVP_METHODS)}")
    reference = arm_reference(reference, arm, n)
    true_arm = (arm or _nominal_arm(n))
    if payload:
        # added to whatever the given arm already carries
        true_arm = true_arm.with_payload(true_arm.payload + payload)
    # the controller's model defaults to the nominal arm with the true arm's
    # number of joints (Table I, extended to every link): never the payload
    model = model or _nominal_arm(n, arm)
    if model.n != n or true_arm.n != n:
        raise ValueError(
            f"the arm has {true_arm.n} joints and the controller's model "
            f"{model.n}: they must match")
    # the one place a reference is held against the joint limits
    check_reference_limits(reference, true_arm, t_final)
    if t_eval is None:
        if t_final * 100 > MAX_OUTPUT_POINTS:
            raise ValueError(
                f"t_final = {t_final:g} s at 100 output points per second "
                f"exceeds {MAX_OUTPUT_POINTS:g} points: pass a coarser t_eval")
        t_eval = output_times(t_final)
    else:
        from .._validate import float_array
        t_eval = float_array("t_eval", t_eval)
        if t_eval.ndim > 1:
            # a table of times was flattened row by row into one grid
            raise ValueError(f"t_eval must be a 1-D array of times, got shape "
                             f"{t_eval.shape}")
        t_eval = t_eval.reshape(-1)
        if t_eval.size == 0 or not np.all(np.isfinite(t_eval)) \
                or np.any(np.diff(t_eval) <= 0) or t_eval[0] < 0 \
                or t_eval[-1] > t_final:
            raise ValueError(
                "t_eval must be a non-empty increasing array of finite times "
                f"within [0, t_final={t_final}]")
        if t_eval.size > MAX_OUTPUT_POINTS:
            raise ValueError(
                f"t_eval has {t_eval.size} points: at most "
                f"{MAX_OUTPUT_POINTS:g}")
    if np.max(np.abs(x_arm)) >= state_bound:
        raise ValueError(
            f"initial_state {x_arm.tolist()} is outside state_bound={state_bound}")
    sampled = digital or law.is_sampled(gains)
    if sampled and not digital and law.n_states(n):
        raise ValueError(
            f"law {law.name!r} is sampled for these gains and has states "
            f"{law.states}: a sampled law must be static (no states)")
    if sampled and t_final / sample_time > max_rhs_evals:
        raise ValueError(
            f"t_final / sample_time = {t_final / sample_time:.3g} samples of "
            f"the sampled law exceed max_rhs_evals = {max_rhs_evals}: use a "
            "longer sample_time or a shorter t_final")
    from .effects import Actuator, AntiWindup, Friction, integral_slots
    for name, value, cls in (("actuator", actuator, Actuator),
                             ("friction", friction, Friction),
                             ("anti_windup", anti_windup, AntiWindup)):
        if value is not None and not isinstance(value, cls):
            raise TypeError(f"{name} must be a manipctl.{cls.__name__} or None, "
                            f"got {type(value).__name__}")
    if actuator is not None:
        actuator.check(n)  # one value or one per joint
        if actuator.empty:
            actuator = None
    if friction is not None:
        friction.check(n)
    if anti_windup is not None:
        if actuator is None or actuator.torque_limit is None:
            raise ValueError("anti_windup needs a torque limit to act on: give "
                             "actuator=Actuator(torque_limit=...)")
        integral_slots(law, n)  # the law declares its integral states
    from .sensors import Sensors
    if sensors is not None:
        if not isinstance(sensors, Sensors):
            raise TypeError(f"sensors must be a manipctl.Sensors or None, got "
                            f"{type(sensors).__name__}")
        sensors.check(n)
        if sensors.ideal:
            sensors = None   # nothing placed: the run is the ideal one
        elif not sampled:
            # noise drawn once per sample and held (manipctl.sim.sensors)
            raise ValueError(
                "sensors (quantization, noise, an estimated velocity) are read "
                "by a digital controller: give a sample_time")
    x0 = np.concatenate([x_arm, np.zeros(law.n_states(n))])
    scenario = Scenario(law=law, gains=gains, arm=true_arm,
                    model=model, reference=reference, disturbance=d,
                    disturbance_mode=disturbance_mode, x0=x0,
                    t_final=t_final, t_eval=t_eval, sample_time=sample_time,
                    rtol=rtol, atol=atol, method=method,
                    max_rhs_evals=max_rhs_evals,
                    max_wall_time=max_wall_time, state_bound=state_bound,
                    digital=digital, delay=delay, actuator=actuator,
                    friction=friction, anti_windup=anti_windup,
                    sensors=sensors)
    for text in law.check(scenario):
        warnings.warn(text, ManipctlWarning, stacklevel=3)
    return scenario



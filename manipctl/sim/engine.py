"""``simulate()``: one closed-loop run, bounded in work and state.

The default engine integrates the python-control block diagram of
:func:`~manipctl.blocks.closed_loop` with :func:`scipy.integrate.solve_ivp`.
The exact discontinuous law (eq. 21, ``eps = 0``) is a sampled controller:
it is run in a zero-order-hold loop, the arm integrated adaptively between
samples with the torque held.

Every run is bounded:

* **work**: at most `max_rhs_evals` right-hand-side evaluations and
  `max_wall_time` seconds; exceeding either raises :class:`SimulationError`
  (a stall -- stiffness, chattering -- is never returned as a result);
* **state**: if any state leaves ``[-state_bound, state_bound]`` the run stops
  there and returns the trajectory so far with ``diverged = True`` and
  ``diverged_time`` set, so a student can watch an unstable loop.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import warnings

import numpy as np

from ._bounds import Budget, integrate_bounded
from .._validate import LIMITS, real_number, real_vector
from ..model.two_link import ArmParams
from .block import closed_loop
from ..laws.paper_kernels import CONTROLLERS, make_controller, validate_gains
from ..errors import ManipctlWarning, SimulationError
from ..model.reference import Reference, as_reference
from .result import SimulationResult, package_result

__all__ = [
    "simulate",
    "make_scenario",
    "Scenario",
    "SimulationResult",
    "SimulationError",
    "ManipctlWarning",
    "output_times",
    "package_result",
    "ENGINES",
]

#: Shortest sampling period of the exact discontinuous law (s).
MIN_SAMPLE_TIME = 1e-6

#: Most output points one run may store (memory is a bound too).
MAX_OUTPUT_POINTS = 2_000_000

_RTOL_FLOOR = 100 * np.finfo(float).eps

#: Simulation engines selectable by ``simulate(engine=...)``.
ENGINES = ("block", "fast")


def output_times(t_final, rate=100.0):
    """The output grid: `rate` points per second from 0, plus `t_final`.

    Parameters
    ----------
    t_final : float
        Final time in s.
    rate : float
        Points per second (default 100).

    Returns
    -------
    ndarray
    """
    n = int(math.ceil(t_final * rate - 1e-9))
    t = np.arange(n) / rate
    return np.append(t, t_final)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A fully validated closed-loop run: everything an engine needs.

    Built by :func:`make_scenario` (which :func:`simulate` calls); every
    engine -- block diagram, zero-order hold, compiled, batch -- consumes the
    same object, so they cannot disagree on what was asked.

    Parameters
    ----------
    controller : str
        One of :data:`~manipctl.controllers.CONTROLLERS`.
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
        Initial state: the arm's four, then the controller's (zeros).
    t_final : float
        Simulated time in s.
    t_eval : ndarray
        Output times.
    sample_time : float
        Sampling period of the exact discontinuous law.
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
    """

    controller: str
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

    @property
    def sampled(self):
        """True for the exact (zero-order-hold) discontinuous law."""
        return self.controller == "discontinuous" and self.gains["eps"] == 0


def simulate(controller="inverse-dynamics", gains=None, *,
             disturbance=(0.0, 0.0), t_final=10.0,
             initial_state=(0.0, 0.0, 0.0, 0.0), payload=0.0, arm=None,
             model=None, reference=None, disturbance_mode="torque",
             sample_time=1e-3, engine="block", rtol=1e-8, atol=1e-10,
             method="RK45", t_eval=None, max_rhs_evals=2_000_000,
             max_wall_time=120.0, state_bound=1e3):
    """Simulate the arm under one of the paper's controllers.

    Parameters
    ----------
    controller : {'inverse-dynamics', 'lyapunov', 'discontinuous'}
        Law (a) eq. 2-3, (b) eq. 23, or (c) eq. 21.
    gains : dict, optional
        Gains overriding the paper's (``kd, kp, ki``; ``kd, ki, lam``;
        ``kd, lam, eps``).
    disturbance : sequence of 2 floats
        Constant disturbance d of eq. 1 in N m (default zero).
    t_final : float
        Simulated time in s (positive).
    initial_state : sequence of 4 floats
        ``(q1, q2, dq1, dq2)`` of the arm at t = 0 (default: at rest at 0).
        Controller states start at zero (``z(0) = 0``, ``d_hat(0) = 0``).
    payload : float
        Tip mass in kg on the *true* arm only; the controller's model does
        not know it.
    arm : ArmParams, optional
        The true arm before the payload (default Table I).
    model : ArmParams, optional
        The controller's model of the arm (default: Table I, no payload).
    reference : Reference, optional
        Reference trajectory (default eq. 22).
    disturbance_mode : {'torque', 'acceleration'}
        ``'acceleration'`` treats `disturbance` as the constant delta of
        eq. 4 and applies ``d(t) = D(q(t)) delta``.
    sample_time : float
        Sampling period in s of the exact discontinuous law (default 1 ms).
    engine : {'block', 'fast'}
        ``'block'``: the python-control block diagram (teaching default);
        ``'fast'``: the compiled engine of :mod:`manipctl.fast`.
    rtol, atol : float
        Solver tolerances.
    method : str
        :func:`scipy.integrate.solve_ivp` method for the block engine.
    t_eval : array_like, optional
        Output times (default: 100 per second plus `t_final`).
    max_rhs_evals : int
        Work bound: maximum right-hand-side evaluations.
    max_wall_time : float
        Work bound: maximum wall-clock seconds.
    state_bound : float
        Divergence bound on every state's magnitude.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError, TypeError
        For invalid arguments, with what was wrong and what is allowed.
    SimulationError
        If the solver fails or a work bound is exceeded.

    Warns
    -----
    ManipctlWarning
        For the discontinuous law with ``||d|| >= kd`` (no finite-time
        convergence guarantee).

    Examples
    --------
    >>> import manipctl as mc
    >>> res = mc.simulate("lyapunov", disturbance=(1.0, 0.5), t_final=5.0)
    >>> res.error.shape[0]
    2
    """
    scenario = make_scenario(
        controller, gains, disturbance=disturbance, t_final=t_final,
        initial_state=initial_state, payload=payload, arm=arm, model=model,
        reference=reference, disturbance_mode=disturbance_mode,
        sample_time=sample_time, rtol=rtol, atol=atol, method=method,
        t_eval=t_eval, max_rhs_evals=max_rhs_evals,
        max_wall_time=max_wall_time, state_bound=state_bound)
    if engine not in ENGINES:
        raise ValueError(
            f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    if engine == "fast":
        from .fast import run_fast
        return run_fast(scenario)
    if scenario.sampled:
        from .zoh import run_sampled
        return run_sampled(scenario)
    return _run_block(scenario)


def make_scenario(controller="inverse-dynamics", gains=None, *,
                  disturbance=(0.0, 0.0), t_final=10.0,
                  initial_state=(0.0, 0.0, 0.0, 0.0), payload=0.0, arm=None,
                  model=None, reference=None, disturbance_mode="torque",
                  sample_time=1e-3, rtol=1e-8, atol=1e-10, method="RK45",
                  t_eval=None, max_rhs_evals=2_000_000, max_wall_time=120.0,
                  state_bound=1e3):
    """Validate the arguments of :func:`simulate` into a :class:`Scenario`.

    Parameters
    ----------
    controller, gains, disturbance, t_final, initial_state, payload, arm, model, reference, disturbance_mode, sample_time, rtol, atol, method, t_eval, max_rhs_evals, max_wall_time, state_bound
        As for :func:`simulate`.

    Returns
    -------
    Scenario
    """
    if not isinstance(controller, str) or controller not in CONTROLLERS:
        raise ValueError(
            f"unknown controller {controller!r}; choose one of "
            f"{', '.join(CONTROLLERS)}")
    gains = validate_gains(controller, gains)
    d = real_vector("disturbance", disturbance, 2)
    if np.max(np.abs(d)) > LIMITS["disturbance"]:
        raise ValueError(
            f"disturbance {d.tolist()} is too large: at most "
            f"{LIMITS['disturbance']:g} in magnitude")
    t_final = real_number("t_final", t_final, positive=True,
                          limit=LIMITS["t_final"])
    x_arm = real_vector("initial_state", initial_state, 4)
    payload = real_number("payload", payload, nonneg=True,
                          limit=LIMITS["payload"])
    sample_time = real_number("sample_time", sample_time, positive=True)
    if sample_time < MIN_SAMPLE_TIME:
        raise ValueError(
            f"sample_time = {sample_time:g} s is too short: at least "
            f"{MIN_SAMPLE_TIME:g} s")
    rtol = real_number("rtol", rtol, positive=True)
    if rtol < _RTOL_FLOOR:
        # solve_ivp raises such an rtol to 100 eps itself; doing it here
        # makes every engine integrate to the same tolerance.
        warnings.warn(f"rtol = {rtol:g} is below 100 eps; using {_RTOL_FLOOR:g}",
                      ManipctlWarning, stacklevel=3)
        rtol = _RTOL_FLOOR
    atol = real_number("atol", atol, positive=True)
    max_wall_time = real_number("max_wall_time", max_wall_time, positive=True)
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
        raise TypeError(f"method must be a string, got {method!r}")
    for name, value in (("arm", arm), ("model", model)):
        if value is not None and not isinstance(value, ArmParams):
            raise TypeError(
                f"{name} must be an ArmParams, got {type(value).__name__}")
    reference = as_reference(reference)
    true_arm = (arm or ArmParams())
    if payload:
        # added to whatever the given arm already carries
        true_arm = true_arm.with_payload(true_arm.payload + payload)
    model = model or ArmParams()
    if t_eval is None:
        if t_final * 100 > MAX_OUTPUT_POINTS:
            raise ValueError(
                f"t_final = {t_final:g} s at 100 output points per second "
                f"exceeds {MAX_OUTPUT_POINTS:g} points: pass a coarser t_eval")
        t_eval = output_times(t_final)
    else:
        t_eval = np.asarray(t_eval, dtype=float).reshape(-1)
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
    if controller == "discontinuous" and gains["eps"] == 0 \
            and t_final / sample_time > max_rhs_evals:
        raise ValueError(
            f"t_final / sample_time = {t_final / sample_time:.3g} samples of "
            f"the sampled law exceed max_rhs_evals = {max_rhs_evals}: use a "
            "longer sample_time or a shorter t_final")
    if controller == "discontinuous":
        dnorm = float(np.hypot(*d))
        if disturbance_mode == "torque" and dnorm >= gains["kd"]:
            warnings.warn(
                f"||d|| = {dnorm:.4g} >= kd = {gains['kd']:.4g}: the "
                "discontinuous law no longer guarantees that sigma reaches "
                "zero (eq. 21 needs ||d|| < kd)", ManipctlWarning,
                stacklevel=3)
    nctrl = {"inverse-dynamics": 2, "lyapunov": 2}.get(controller, 0)
    x0 = np.concatenate([x_arm, np.zeros(nctrl)])
    return Scenario(controller=controller, gains=gains, arm=true_arm,
                    model=model, reference=reference, disturbance=d,
                    disturbance_mode=disturbance_mode, x0=x0,
                    t_final=t_final, t_eval=t_eval, sample_time=sample_time,
                    rtol=rtol, atol=atol, method=method,
                    max_rhs_evals=max_rhs_evals,
                    max_wall_time=max_wall_time, state_bound=state_bound)


def _run_block(scenario):
    ctrl = make_controller(scenario.controller, scenario.gains,
                           model=scenario.model)
    sys = closed_loop(ctrl, arm=scenario.arm, reference=scenario.reference,
                      disturbance=scenario.disturbance_mode)
    d = scenario.disturbance
    # Parameters are bound once, as input_output_response does, instead of
    # re-merging them at every evaluation through the public dynamics().
    sys._update_params(None)
    rhs = sys._rhs

    def fun(t, x):
        return rhs(t, x, d)

    budget = Budget(scenario.max_rhs_evals, scenario.max_wall_time,
                     scenario.t_final)
    sol = integrate_bounded(fun, (0.0, scenario.t_final), scenario.x0,
                     scenario.t_eval, scenario, budget)
    t, x = sol.t, sol.y
    diverged_time = None
    if sol.status == 1:
        diverged_time = float(sol.t_events[0][0])
        t = np.append(t, diverged_time)
        x = np.hstack([x, sol.y_events[0][0][:, None]])
    out = np.array([sys._out(ti, xi, d) for ti, xi in zip(t, x.T)]).T
    return package_result(scenario, t, x, out[8:10], budget.count, "block",
                          diverged_time, sol.message)

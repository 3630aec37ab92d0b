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
import time as _time
import warnings
from numbers import Real

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

from .arm import ArmParams, mass_terms
from .blocks import arm_system, closed_loop, reference_system
from .controllers import CONTROLLERS, make_controller, validate_gains
from .reference import Reference, as_reference

__all__ = [
    "simulate",
    "SimulationResult",
    "SimulationError",
    "ManipctlWarning",
    "output_times",
    "ENGINES",
]

#: Simulation engines selectable by ``simulate(engine=...)``.
ENGINES = ("block", "fast")


class SimulationError(RuntimeError):
    """A simulation that could not be completed (solver failure or work bound)."""


class ManipctlWarning(UserWarning):
    """A result that is valid but suspect (e.g. no convergence guarantee)."""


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


@dataclasses.dataclass
class SimulationResult:
    """The outcome of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time in s.
    q, dq : ndarray, shape (2, N)
        Joint angles (rad) and velocities (rad/s) of the true arm.
    qd, dqd : ndarray, shape (2, N)
        Reference and its derivative.
    u : ndarray, shape (2, N)
        Joint torque in N m (held value for a sampled controller).
    controller_states : ndarray, shape (k, N)
        The controller's states: ``z`` for (a), ``dhat`` for (b), none for (c).
    controller_state_names : list of str
        Their names, e.g. ``['dhat1', 'dhat2']``.
    controller : str
        The law's name.
    gains : dict
        The complete gain set used.
    disturbance : ndarray, shape (2,)
        The constant disturbance (torque in N m, or delta in rad/s^2 when
        ``disturbance_mode = 'acceleration'``).
    response : control.TimeResponseData
        The same run as python-control's response object.
    diverged : bool
        True if the state bound was hit; the arrays end there.
    diverged_time : float or None
        Time at which the state bound was hit.
    nfev : int
        Right-hand-side evaluations spent.
    engine : str
        The engine that produced the result.
    message : str
        The solver's message, or why the run diverged.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    u: np.ndarray
    controller_states: np.ndarray
    controller_state_names: list
    controller: str
    gains: dict
    disturbance: np.ndarray
    response: object
    diverged: bool = False
    diverged_time: float | None = None
    nfev: int = 0
    engine: str = "block"
    message: str = ""

    @property
    def error(self):
        """Tracking error ``q - q_d`` (rad), shape (2, N)."""
        return self.q - self.qd

    @property
    def derror(self):
        """Velocity error ``q' - q_d'`` (rad/s), shape (2, N)."""
        return self.dq - self.dqd

    @property
    def dhat(self):
        """Disturbance estimate of controller (b), shape (2, N), else None."""
        if self.controller == "lyapunov":
            return self.controller_states
        return None

    def summary(self, last=2.0):
        """Headline numbers of the run.

        Parameters
        ----------
        last : float
            Length in s of the final window for the steady error.

        Returns
        -------
        dict
            ``max_abs_error_last`` (per joint, over the last `last` s),
            ``peak_abs_u`` (per joint), ``diverged``.
        """
        window = self.t >= self.t[-1] - last - 1e-12
        return {
            "max_abs_error_last": np.max(np.abs(self.error[:, window]),
                                         axis=1).tolist(),
            "peak_abs_u": np.max(np.abs(self.u), axis=1).tolist(),
            "diverged": self.diverged,
        }

    def to_csv(self, path):
        """Write the run as CSV.

        Columns ``t,q1,q2,dq1,dq2,q1_des,q2_des,u1,u2`` then the controller's
        states (``z1,z2`` or ``dhat1,dhat2``).

        Parameters
        ----------
        path : str or os.PathLike
            Destination file.

        Returns
        -------
        None
        """
        header = ["t", "q1", "q2", "dq1", "dq2", "q1_des", "q2_des",
                  "u1", "u2"] + list(self.controller_state_names)
        data = np.vstack([self.t, self.q, self.dq, self.qd, self.u,
                          self.controller_states]).T
        np.savetxt(path, data, delimiter=",", header=",".join(header),
                   comments="", fmt="%.10g")

    def plot(self, **kwargs):
        """Paper-style figure of states and errors (see :func:`manipctl.plots.plot_states`).

        Parameters
        ----------
        **kwargs
            Passed to :func:`manipctl.plots.plot_states`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plots import plot_states
        return plot_states(self, **kwargs)

    def plot_inputs(self, **kwargs):
        """Paper-style figure of the control inputs (see :func:`manipctl.plots.plot_inputs`).

        Parameters
        ----------
        **kwargs
            Passed to :func:`manipctl.plots.plot_inputs`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plots import plot_inputs
        return plot_inputs(self, **kwargs)


class _WorkLimit(Exception):
    pass


class _Budget:
    """Counts right-hand-side evaluations, watches the clock, detects stalls.

    A stall (step sizes collapsing on a chattering or stiff loop) is caught
    early: every ``window`` evaluations the rate of progress in simulated
    time is extrapolated, and if finishing at that rate would exceed
    `max_evals` the run stops at once instead of grinding to the bound.
    """

    window = 4096

    def __init__(self, max_evals, max_wall, t_final=None):
        self.max_evals = max_evals
        self.max_wall = max_wall
        self.t_final = t_final
        self.count = 0
        self.start = _time.perf_counter()
        self.t_max = 0.0
        self._t_mark = 0.0
        self._count_mark = 0

    def tick(self, t=None):
        self.count += 1
        if t is not None and t > self.t_max:
            self.t_max = t
        if self.count > self.max_evals:
            raise _WorkLimit(
                f"stopped after {self.max_evals} right-hand-side evaluations "
                f"(max_rhs_evals) at t = {self.t_max:.6g} s")
        if self.count - self._count_mark >= self.window:
            if _time.perf_counter() - self.start > self.max_wall:
                raise _WorkLimit(
                    f"stopped after {self.max_wall:g} s of wall time "
                    f"(max_wall_time) at t = {self.t_max:.6g} s")
            if self.t_final is not None:
                rate = (self.t_max - self._t_mark) / (self.count - self._count_mark)
                remaining = self.t_final - self.t_max
                if remaining > 0 and (rate <= 0 or self.count + remaining / rate
                                      > self.max_evals):
                    raise _WorkLimit(
                        f"stalled at t = {self.t_max:.6g} s: progress of "
                        f"{rate:.3g} s per evaluation would need more than "
                        f"max_rhs_evals = {self.max_evals} evaluations")
            self._t_mark, self._count_mark = self.t_max, self.count


#: Largest magnitudes accepted: far beyond anything physical for this arm,
#: well inside what double precision integrates without overflow.
LIMITS = {"disturbance": 1e6, "t_final": 1e6, "payload": 1e4}


def _real(name, value, *, positive=False, nonneg=False, limit=None):
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if positive and value <= 0:
        raise ValueError(f"{name} must be positive, got {value}")
    if nonneg and value < 0:
        raise ValueError(f"{name} must be non-negative, got {value}")
    if limit is not None and abs(value) > limit:
        raise ValueError(f"{name} = {value:g} is too large: at most {limit:g}")
    return value


def _vector(name, value, n):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be {n} real numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise ValueError(
            f"{name} must have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A fully validated closed-loop run: everything an engine needs.

    Built by :func:`simulate`; the fast engines consume the same object.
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


def _state_names(controller):
    return {"inverse-dynamics": ["z1", "z2"],
            "lyapunov": ["dhat1", "dhat2"]}.get(controller, [])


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
        return _run_sampled(scenario)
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
    d = _vector("disturbance", disturbance, 2)
    if np.max(np.abs(d)) > LIMITS["disturbance"]:
        raise ValueError(
            f"disturbance {d.tolist()} is too large: at most "
            f"{LIMITS['disturbance']:g} in magnitude")
    t_final = _real("t_final", t_final, positive=True,
                    limit=LIMITS["t_final"])
    x_arm = _vector("initial_state", initial_state, 4)
    payload = _real("payload", payload, nonneg=True, limit=LIMITS["payload"])
    sample_time = _real("sample_time", sample_time, positive=True)
    rtol = _real("rtol", rtol, positive=True)
    atol = _real("atol", atol, positive=True)
    max_wall_time = _real("max_wall_time", max_wall_time, positive=True)
    state_bound = _real("state_bound", state_bound, positive=True)
    if isinstance(max_rhs_evals, bool) or not isinstance(max_rhs_evals, int) \
            or max_rhs_evals <= 0:
        raise ValueError(
            f"max_rhs_evals must be a positive integer, got {max_rhs_evals!r}")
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
        true_arm = true_arm.with_payload(payload)
    model = model or ArmParams()
    if t_eval is None:
        t_eval = output_times(t_final)
    else:
        t_eval = np.asarray(t_eval, dtype=float).reshape(-1)
        if t_eval.size == 0 or not np.all(np.isfinite(t_eval)) \
                or np.any(np.diff(t_eval) <= 0) or t_eval[0] < 0 \
                or t_eval[-1] > t_final:
            raise ValueError(
                "t_eval must be a non-empty increasing array of finite times "
                f"within [0, t_final={t_final}]")
    if np.max(np.abs(x_arm)) >= state_bound:
        raise ValueError(
            f"initial_state {x_arm.tolist()} is outside state_bound={state_bound}")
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


def _stability_hint(scenario):
    """Explain a divergence by the linear verdict on the gains, if there is one."""
    if scenario.controller != "inverse-dynamics":
        return ("The linear analysis guarantees stability for any positive "
                "gains of this law; look at the disturbance, the payload or "
                "the initial state.")
    g = scenario.gains
    kd, kp, ki = g["kd"], g["kp"], g["ki"]
    from .design.routh import routh_array
    verdict = routh_array([1.0, kd, kp, ki])
    if verdict.classification == "stable":
        return (f"Routh says s^3 + {kd:g} s^2 + {kp:g} s + {ki:g} is stable, "
                "so the divergence is nonlinear (model mismatch or a large "
                "disturbance).")
    return (f"Routh verdict on eq. 6, s^3 + {kd:g} s^2 + {kp:g} s + {ki:g}: "
            f"{verdict.classification} ({verdict.rhp} right-half-plane roots; "
            f"stability needs kd*kp > ki, here {kd * kp:g} vs {ki:g}).")


def _bound_event(bound):
    def event(t, x):
        return bound - np.max(np.abs(x))
    event.terminal = True
    return event


def package_result(scenario, t, x, u, nfev, engine, diverged_time=None,
                   message=""):
    """Assemble a :class:`SimulationResult` from engine arrays.

    Parameters
    ----------
    scenario : Scenario
        The run that was simulated.
    t : ndarray, shape (N,)
        Output times.
    x : ndarray, shape (4 + k, N)
        Arm states then controller states.
    u : ndarray, shape (2, N)
        Joint torques.
    nfev : int
        Right-hand-side evaluations spent.
    engine : str
        Engine name.
    diverged_time : float, optional
        Time the state bound was hit, if it was.
    message : str
        Solver message.

    Returns
    -------
    SimulationResult
    """
    qd, dqd, _ = scenario.reference.sample(t)
    names = _state_names(scenario.controller)
    if diverged_time is not None:
        message = (f"diverged: a state left +-{scenario.state_bound:g} at "
                   f"t = {diverged_time:.6g} s. {_stability_hint(scenario)}")
    d = scenario.disturbance
    inputs = np.repeat(d[:, None], t.size, axis=1)
    outputs = np.vstack([x[:4], qd, dqd, u])
    labels = ["q[0]", "q[1]", "dq[0]", "dq[1]", "qd[0]", "qd[1]",
              "dqd[0]", "dqd[1]", "tau[0]", "tau[1]"]
    in_labels = (["d[0]", "d[1]"] if scenario.disturbance_mode == "torque"
                 else ["delta[0]", "delta[1]"])
    response = ct.TimeResponseData(
        t, outputs, x, inputs, output_labels=labels,
        state_labels=["q1", "q2", "dq1", "dq2"] + names,
        input_labels=in_labels, title=f"{scenario.controller} closed loop",
        sysname=scenario.controller, success=True, message=message)
    return SimulationResult(
        t=t, q=x[:2], dq=x[2:4], qd=qd, dqd=dqd, u=u,
        controller_states=x[4:], controller_state_names=names,
        controller=scenario.controller, gains=dict(scenario.gains),
        disturbance=d.copy(), response=response,
        diverged=diverged_time is not None, diverged_time=diverged_time,
        nfev=nfev, engine=engine, message=message)


def _integrate(fun, span, x0, t_eval, scenario, budget):
    """solve_ivp with the work and state bounds; returns the solution."""
    def counted(t, x):
        budget.tick(t)
        return fun(t, x)

    try:
        sol = solve_ivp(counted, span, x0, method=scenario.method,
                        t_eval=t_eval, rtol=scenario.rtol, atol=scenario.atol,
                        events=_bound_event(scenario.state_bound))
    except _WorkLimit as exc:
        raise SimulationError(
            f"{scenario.controller} simulation {exc}: the solver is stalling "
            "(a stiff or chattering closed loop). For the discontinuous law "
            "use eps = 0 (sampled) or a wider boundary layer; otherwise "
            "raise the bound or loosen rtol/atol") from None
    if sol.status < 0:
        raise SimulationError(
            f"{scenario.controller} simulation failed at t = {sol.t[-1]:.6g} s: "
            f"{sol.message}")
    return sol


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

    budget = _Budget(scenario.max_rhs_evals, scenario.max_wall_time,
                     scenario.t_final)
    sol = _integrate(fun, (0.0, scenario.t_final), scenario.x0,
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


def _run_sampled(scenario):
    """Zero-order-hold loop for the exact discontinuous law (eq. 21).

    At each sample instant t_k the controller reads the arm and the
    reference and its torque is held on [t_k, t_k+1), over which the arm is
    integrated adaptively.  The torque reported at a time is the one held
    at that time.
    """
    ctrl = make_controller(scenario.controller, scenario.gains,
                           model=scenario.model,
                           sample_time=scenario.sample_time)
    plant = arm_system(scenario.arm)
    ref = reference_system(scenario.reference)
    for block in (ctrl, plant, ref):
        block._update_params(None)
    d = scenario.disturbance
    k_true = scenario.arm.lumped()
    accel_mode = scenario.disturbance_mode == "acceleration"
    T = scenario.sample_time
    n_samples = int(math.ceil(scenario.t_final / T - 1e-9))
    t_eval = scenario.t_eval
    budget = _Budget(scenario.max_rhs_evals, scenario.max_wall_time,
                     scenario.t_final)

    def control(t, x):
        r = ref._out(t, (), ())
        return ctrl._out(t, (), np.concatenate([x[:4], r]))

    x = scenario.x0.copy()
    ts, xs, us = [], [], []
    j = 0  # next output time to record
    diverged_time = None
    for k in range(n_samples):
        tk = k * T
        t_next = min((k + 1) * T, scenario.t_final)
        u = control(tk, x)
        if accel_mode:
            d11, d12, d22 = mass_terms(k_true, x[1])
            d_now = (d11 * d[0] + d12 * d[1], d12 * d[0] + d22 * d[1])
        else:
            d_now = d
        held = np.array([u[0], u[1], d_now[0], d_now[1]])

        def fun(t, xx, held=held):
            return plant._rhs(t, xx, held)

        inside = []
        while j < t_eval.size and t_eval[j] < t_next - 1e-12:
            inside.append(t_eval[j])
            j += 1
        interior_times = [ti for ti in inside if ti > tk + 1e-12]
        sol = _integrate(fun, (tk, t_next), x,
                         interior_times + [t_next] if interior_times else None,
                         scenario, budget)
        interior = iter(sol.y.T) if sol.status == 0 and len(sol.t) else None
        for ti in inside:
            if ti <= tk + 1e-12:
                ts.append(ti)
                xs.append(x.copy())
            elif sol.status == 0:
                ts.append(ti)
                xs.append(next(interior).copy())
            else:
                continue
            us.append(u.copy())
        if sol.status == 1:
            diverged_time = float(sol.t_events[0][0])
            ts.append(diverged_time)
            xs.append(sol.y_events[0][0].copy())
            us.append(u.copy())
            break
        x = sol.y[:, -1].copy()
    if diverged_time is None:
        while j < t_eval.size:
            ts.append(float(t_eval[j]))
            xs.append(x.copy())
            us.append(control(t_eval[j], x))
            j += 1
    return package_result(scenario, np.array(ts), np.array(xs).T,
                          np.array(us).T, budget.count, "block-sampled",
                          diverged_time, "zero-order hold")

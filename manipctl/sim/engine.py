"""``simulate()``: one closed-loop run, bounded in work and state.

The default engine integrates the python-control block diagram of
:func:`~manipctl.sim.block.closed_loop` with :func:`scipy.integrate.solve_ivp`.
The exact discontinuous law (eq. 21, ``eps = 0``) is a sampled controller:
it is run in a zero-order-hold loop, the arm integrated adaptively between
samples with the torque held.

Every run is bounded:

* **work**: at most `max_rhs_evals` right-hand-side evaluations and
  `max_wall_time` seconds; exceeding either raises :class:`SimulationError`
  (a stall -- stiffness, chattering -- is never returned as a result);
* **state**: if any state of the arm (q, dq) leaves ``[-state_bound,
  state_bound]`` the run stops there and returns the trajectory so far with
  ``diverged = True`` and ``diverged_time`` set, so a student can watch an
  unstable loop.
"""

from __future__ import annotations

import warnings

import numpy as np

from ._bounds import Budget, integrate_bounded
from .block import closed_loop
from .result import package_result
from .scenario import make_scenario
from .._compat import bound_functions
from ..errors import LawError, ManipctlWarning, SimulationError

__all__ = ["simulate", "run_block", "run_fast", "choose_engine",
           "predicted_rhs_evals", "EngineChoice", "ENGINES",
           "COMPILE_COST_RHS_EVALS", "INTEGRATOR_COMPILE_COST_RHS_EVALS",
           "SWEEP_COMPILE_COST_RHS_EVALS", "compile_cost"]

#: Simulation engines selectable by ``simulate(engine=...)``: ``'auto'``
#: lets :func:`choose_engine` decide.
ENGINES = ("block", "fast", "auto")

#: What compiling a law for the fast engine costs, in right-hand-side
#: evaluations of the block engine (the unit of :func:`predicted_rhs_evals`),
#: the integrator being compiled already (it is compiled once per
#: installation: ``make setup``, or the first fast run of any law).
#: Measured by ``python benchmarks/compile_time.py`` on the shared 2-core
#: development machine (load 3-4): a user's new law (PID + gravity, 2
#: links, from a file) in a fresh process, the integrator in the disk
#: cache, took 1.61 s while the block engine spent 89 us per
#: right-hand-side evaluation on the same law in the same session: 1.8e4
#: evaluations.  Rounded up, so that a compile is never bought for less
#: work than it costs.  The two times grow alike with the load, so their
#: ratio is kept, as a constant: the choice never reads a clock.
COMPILE_COST_RHS_EVALS = 30_000
#: What compiling the integrator's single-run entry points costs on top, in
#: the same unit, when they are not compiled yet (the first fast run of an
#: installation): 64.4 s for integrator and law in the same measurement,
#: 7.2e5 evaluations, rounded up.
INTEGRATOR_COMPILE_COST_RHS_EVALS = 800_000
#: The same for a batch sweep's kernel, which compiles the integrator inside
#: it and runs it in parallel: +29.9 s after the single run's compile in the
#: same measurement, so about 7.1e5 + 3.4e5 evaluations from nothing,
#: rounded up.
SWEEP_COMPILE_COST_RHS_EVALS = 1_100_000
#: Right-hand-side evaluations per simulated second at ``rtol + atol =
#: 1e-8`` (:func:`predicted_rhs_evals`): the fewest of the paper's
#: continuous laws on their eq. 22 run (law (a): 3308 in 10 s; law (b)
#: 3914; law (c) with eps = 0.05 22484), so the prediction errs low and a
#: compile is never chosen for work the run does not have.
RHS_EVALS_PER_SECOND = 330.0

#: Tolerance at which :data:`RHS_EVALS_PER_SECOND` was counted.
_REFERENCE_TOL = 1e-8

#: Fewest right-hand-side evaluations of one sample of a sampled run (one
#: RK45 step with its initial step selection).
RHS_EVALS_PER_SAMPLE = 8


class EngineChoice(tuple):
    """``(engine, reason)``: what :func:`choose_engine` picked and why.

    Unpacks as a pair (``engine, reason = choose_engine(sc)``).

    Attributes
    ----------
    engine : {'block', 'fast'}
    reason : str
        One line.
    """

    __slots__ = ()

    def __new__(cls, engine, reason):
        return super().__new__(cls, (engine, reason))

    @property
    def engine(self):
        """The engine picked (str)."""
        return self[0]

    @property
    def reason(self):
        """Why, in one line (str)."""
        return self[1]


def predicted_rhs_evals(scenario, runs=1):
    """Right-hand-side evaluations `runs` runs of `scenario` are expected to take.

    A prediction from the numbers of the run alone, never from a clock:
    RK45's step grows as the fifth root of the tolerance, so a continuous
    run takes about ``RHS_EVALS_PER_SECOND * t_final * (tol / 1e-8) **
    (-1/5)`` evaluations with ``tol = rtol + atol``; a sampled run restarts
    the integrator at every sample, at least :data:`RHS_EVALS_PER_SAMPLE`
    evaluations each.  It errs low (a stiff law, a fast reference take
    more), so a compile is chosen only for work that is there.

    Parameters
    ----------
    scenario : Scenario
        A validated run.
    runs : int
        Number of such runs (a sweep's members).

    Returns
    -------
    float
    """
    tol = float(scenario.rtol) + float(scenario.atol)
    per_run = RHS_EVALS_PER_SECOND * float(scenario.t_final) * \
        (tol / _REFERENCE_TOL) ** -0.2
    if scenario.sampled:
        samples = float(scenario.t_final) / float(scenario.sample_time)
        per_run = max(per_run, RHS_EVALS_PER_SAMPLE * samples)
    return per_run * max(1, int(runs))


#: Entry points of the law's compiled module a run calls: one simulation,
#: or a sweep's batch kernel (:func:`manipctl.sim.batch.sweep`).
_ENTRY_POINTS = {False: ("_probe", "_run"), True: ("_probe", "_sweep_kernel")}


def compile_cost(cold, sweep=False):
    """What compiling the parts `cold` costs, in block-engine evaluations.

    Parameters
    ----------
    cold : set of str
        ``'law'`` (the law's own code) and/or ``'loop'`` (the integrator's
        entry points: :func:`manipctl.sim.fast._codegen.cold_parts`).
    sweep : bool
        The integrator's part is a batch sweep's kernel.

    Returns
    -------
    int
        :data:`COMPILE_COST_RHS_EVALS` for the law, plus
        :data:`INTEGRATOR_COMPILE_COST_RHS_EVALS` (a sweep:
        :data:`SWEEP_COMPILE_COST_RHS_EVALS`) for the integrator.
    """
    loop = SWEEP_COMPILE_COST_RHS_EVALS if sweep else \
        INTEGRATOR_COMPILE_COST_RHS_EVALS
    return COMPILE_COST_RHS_EVALS * ("law" in cold) + loop * ("loop" in cold)


def _cold(scenario, sweep):
    """What of the scenario's compiled code is missing (see :func:`compile_cost`).

    Asks the law's generated module (made if need be, nothing compiled)
    whether its entry points have machine code in this process or in the
    disk cache (:func:`manipctl.sim.fast._codegen.cold_parts`); the empty
    set if it has, ``None`` if the module cannot even be made.
    """
    from .fast import _codegen, arm_kinds  # noqa: PLC0415 - numba loads here
    try:
        module = _codegen.kernels(scenario.law, arm_kinds(scenario))
    except Exception:  # noqa: BLE001 - the module cannot even be made:
        return None    # all of it compiles (the run would say why)
    return _codegen.cold_parts(module, _ENTRY_POINTS[bool(sweep)]), module


def _where(module, sweep):
    """Where the (warm) compiled code of a law's module is."""
    in_memory = all(dispatcher.signatures for name in _ENTRY_POINTS[sweep]
                    for dispatcher, _ in getattr(module, name).dispatchers())
    return "in memory" if in_memory else "in the disk cache"


def choose_engine(scenario, runs=1, *, sweep=False, warm=None):
    """The engine ``engine='auto'`` runs `scenario` on, and why.

    The one rule of ``simulate(engine='auto')``, ``manipctl simulate
    --engine auto`` and a sweep grid's ``engine = "auto"``.  It reads the
    scenario and the state of the compile cache only, never a clock or the
    machine's load: the same run with the same cache gets the same answer.

    1. The block engine if the fast engine cannot run the scenario at all (a
       hand-written python-control system, an effect or a reference it
       does not model, numba missing, a `method` other than RK45).
    2. The fast engine if the law's compiled code for these arm kinds and
       the integrator's are warm (in memory, or in the disk cache): it
       costs nothing to start.
    3. The fast engine if the predicted work (:func:`predicted_rhs_evals`)
       exceeds the cost of compiling what is cold (:func:`compile_cost`:
       the law alone, :data:`COMPILE_COST_RHS_EVALS`, once the integrator
       is compiled), the block engine otherwise: a compile is never paid
       for more than it saves (the cost is rounded up, the work predicted
       low).

    Parameters
    ----------
    scenario : Scenario
        A validated run (:func:`manipctl.make_scenario`).
    runs : int
        How many runs of it (a sweep's members).
    sweep : bool
        The runs are a batch sweep (its kernel is what must be warm).
    warm : str or bool, optional
        The cache state, if the caller knows it (a test, a planner that has
        asked already): a true value (where the code is) or False (nothing
        compiled, the integrator included).  Default: asked of the cache,
        without compiling.

    Returns
    -------
    EngineChoice
        ``(engine, reason)``, engine ``'block'`` or ``'fast'``, the reason in
        one line.
    """
    from . import fast  # noqa: PLC0415 - numba loads only for a fast run
    law = scenario.law
    reason = fast.block_only(law)
    if reason is None and not fast.HAVE_NUMBA:
        reason = ("numba is not installed (the fast engine would run as "
                  "plain Python)")
    if reason is None:
        reason = fast.unsupported(scenario, sweep=sweep)
    if reason is None and scenario.method != "RK45":
        reason = (f"method={scenario.method!r} is asked for and only the "
                  "block engine honours it")
    if reason:
        return EngineChoice("block", " ".join(reason.split()))
    everything = {"law", "loop"}
    if warm is None:
        found = _cold(scenario, sweep)
        cold = everything if found is None else found[0]
        warm = not cold and _where(found[1], bool(sweep))
    else:
        cold = set() if warm else everything
    if warm:
        where = warm if isinstance(warm, str) else "warm"
        return EngineChoice("fast", f"law {law.name!r} is compiled already "
                            f"({where}): no compile to pay")
    work = predicted_rhs_evals(scenario, runs)
    cost = compile_cost(cold, sweep)
    loop = ("the sweep kernel" if sweep else "the integrator") + \
        " (once per installation)"
    compiling = {frozenset(everything): f"law {law.name!r} and {loop}",
                 frozenset({"law"}): f"law {law.name!r}"}.get(
                     frozenset(cold), loop)
    what = (f"{int(runs)} runs need" if runs > 1 else "this run needs") + \
        f" about {work:.3g} right-hand-side evaluations"
    if work > cost:
        return EngineChoice(
            "fast", f"{what}, more than compiling {compiling} costs "
            f"(about {cost:.3g} block-engine evaluations)")
    return EngineChoice(
        "block", f"compiling {compiling} for the fast engine would cost "
        f"about {cost:.3g} block-engine evaluations and {what}")

def simulate(controller="inverse-dynamics", gains=None, *,
             disturbance=None, t_final=10.0,
             initial_state=None, payload=0.0, arm=None,
             model=None, reference=None, disturbance_mode="torque",
             sample_time=None, engine="block", rtol=1e-8, atol=1e-10,
             method="RK45", t_eval=None, max_rhs_evals=2_000_000,
             max_wall_time=None, state_bound=1e3, delay=False,
             actuator=None, friction=None, anti_windup=None, sensors=None):
    """Simulate the arm under one of the paper's controllers.

    Parameters
    ----------
    controller : str, ControlLaw or control.NonlinearIOSystem
        A law object (:func:`manipctl.control_law`), a registered name
        (``'inverse-dynamics'`` (a) eq. 2-3, ``'lyapunov'`` (b) eq. 23,
        ``'discontinuous'`` (c) eq. 21, ... see
        :func:`manipctl.available_laws`), ``'FILE.py:NAME'`` or
        ``'package.module:NAME'``, or a hand-written controller system with
        inputs ``qd, dqd, ddqd, q, dq`` and output ``tau`` (block engine).
    gains : dict, optional
        Gains overriding the law's defaults (the paper's for its laws:
        ``kd, kp, ki``; ``kd, ki, lam``; ``kd, lam, eps``).
    disturbance : sequence of n floats, optional
        Constant disturbance d of eq. 1 in N m (default zero).
    t_final : float
        Simulated time in s (positive).
    initial_state : sequence of 2n floats, optional
        ``(q1, q2, dq1, dq2)`` of the arm at t = 0 (default: at rest at 0).
        Controller states start at zero (``z(0) = 0``, ``d_hat(0) = 0``).
    payload : float
        Tip mass in kg on the *true* arm only; the controller's model does
        not know it.
    arm : ArmParams or PlanarArm, optional
        The true arm before the payload (default Table I); its number of
        joints n sets the length of every vector argument.
    model : ArmParams or PlanarArm, optional
        The controller's model of the arm (default: the nominal arm with n
        joints, Table I extended to every link, no payload).
    reference : Reference, optional
        Reference trajectory (default eq. 22, extended to n joints).
    disturbance_mode : {'torque', 'acceleration'}
        ``'acceleration'`` treats `disturbance` as the constant delta of
        eq. 4 and applies ``d(t) = D(q(t)) delta``.
    sample_time : float, optional
        Run the law as a digital controller with this sampling period in s:
        the law reads the arm at every sample, its torque is held (zero-order
        hold) and its states are updated at the samples by forward Euler
        (:mod:`manipctl.sim.zoh`).  Any law; at most `t_final`.  Default:
        none (continuous), except for a law sampled by its own rule (the
        exact discontinuous law, ``eps = 0``), which runs at 1 ms.
    engine : {'block', 'fast', 'auto'}
        ``'block'``: the python-control block diagram (teaching default);
        ``'fast'``: the compiled engine of :mod:`manipctl.sim.fast`;
        ``'auto'``: the fast engine when its compiled code is warm or the
        run's work outweighs the compile, else the block engine
        (:func:`choose_engine`; the result's ``engine_reason`` says why).
    rtol, atol : float
        Solver tolerances.
    method : str
        :func:`scipy.integrate.solve_ivp` method for the block engine.
    t_eval : array_like, optional
        Output times (default: 100 per second plus `t_final`).
    max_rhs_evals : int
        Work bound: maximum right-hand-side evaluations.
    max_wall_time : float, optional
        Wall-clock bound in s (default None: none, so that a run's outcome
        never depends on the machine's load; the work bound is
        `max_rhs_evals`).
    state_bound : float
        Divergence bound on every state's magnitude.
    delay : bool
        One-sample computation delay of a sampled run (needs a sample
        time): the torque computed from the sample at t_k is applied on
        [t_k+1, t_k+2); zero before the first one is ready.
    actuator : Actuator, optional
        Per-joint torque limits between the law and the arm
        (:class:`manipctl.Actuator`); the result's ``u`` is the torque the
        arm receives, after the limit.
    friction : Friction, optional
        Viscous, Coulomb and Stribeck friction in the true arm
        (:class:`manipctl.Friction`).
    anti_windup : AntiWindup, optional
        Anti-windup of the law's declared integral states under the
        actuator's torque limit (:class:`manipctl.AntiWindup`; default none,
        the paper's laws unchanged).
    sensors : Sensors, optional
        What the law reads of the arm (:class:`manipctl.Sensors`): encoder
        quantisation, measurement noise with a seed, an estimated velocity.
        Needs a sample time (the noise is drawn once per sample and held).
        Default: the exact q and q'.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ValueError, TypeError
        For invalid arguments, with what was wrong and what is allowed.
    LawError
        If the law's own code raises (or calls ``sys.exit``) while it is
        evaluated: a ``ValueError`` naming the law and the simulated time,
        the law's exception chained.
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
        max_wall_time=max_wall_time, state_bound=state_bound, delay=delay,
        actuator=actuator, friction=friction, anti_windup=anti_windup,
        sensors=sensors)
    if engine not in ENGINES:
        raise ValueError(
            f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")
    ran = [engine]   # the engine really running, for the error path
    try:
        if engine == "auto":
            return _run_auto(scenario, ran)
        if engine == "fast":
            return run_fast(scenario)
        return run_block(scenario)
    except (Exception, SystemExit) as exc:
        # the law's own code raised: the user's error, named as such
        err = None if isinstance(exc, LawError) else \
            LawError.find(scenario.law, exc)
        if err is None and ran[0] == "fast" and not isinstance(
                exc, (ValueError, TypeError, SimulationError, OSError,
                      MemoryError)):
            # compiled code keeps no frames: the block engine tells
            # whether (and when) the law raised
            err = _law_error_on_block(scenario)
        if err is None:
            raise
        raise err from exc


def _run_auto(scenario, ran):
    """``engine='auto'``: the engine of :func:`choose_engine`, and why."""
    engine, reason = choose_engine(scenario)
    ran[0] = engine
    if engine == "fast":
        from .fast import LawCompileError  # noqa: PLC0415 - numba's side
        try:
            res = run_fast(scenario)
        except LawCompileError as exc:
            # auto never fails where the block engine runs: numba's refusal
            # is the reason
            ran[0] = "block"
            res = run_block(scenario)
            reason = (f"the fast engine cannot compile the law: "
                      f"{' '.join(str(exc).split())}")
    else:
        res = run_block(scenario)
    res.engine_reason = reason
    return res


def _law_error_on_block(scenario):
    """The law's error when `scenario` runs on the block engine, or None."""
    try:
        run_block(scenario)
    except (Exception, SystemExit) as exc:
        return LawError.find(scenario.law, exc)
    return None


def run_fast(scenario):
    """Simulate a :class:`~manipctl.sim.scenario.Scenario` on the fast engine.

    The dispatch of ``engine='fast'``: the compiled engine
    (:func:`manipctl.sim.fast.run_compiled`) runs what it can evaluate;
    a scenario it cannot (:func:`manipctl.sim.fast.unsupported`: a
    reference or an arm model without a compiled form, an effect it does
    not model) runs on the block engine, with a warning saying why.  The
    fallback lives here, in the module that owns both engines, so neither
    engine imports the other.

    Parameters
    ----------
    scenario : Scenario
        A validated run.

    Returns
    -------
    SimulationResult
        Engine ``'fast'`` or ``'fast-sampled'``, or the block engine's result
        for a scenario the compiled engine cannot evaluate.

    Raises
    ------
    ValueError
        In one line, for a law the fast engine cannot compile (a
        hand-written python-control system, a law numba cannot type).
    SimulationError
        On a work bound or a solver failure.

    Warns
    -----
    ManipctlWarning
        For a scenario run on the block engine instead, a `method` other
        than RK45 (the fast engine always uses its compiled RK45), or, once,
        when numba is missing.
    """
    from . import fast  # noqa: PLC0415 - numba loads only for a fast run
    reason = fast.block_only(scenario.law)
    if reason:
        raise ValueError(reason)
    reason = fast.unsupported(scenario)
    if reason:
        warnings.warn(f"{reason}; using the block engine", ManipctlWarning,
                      stacklevel=3)
        res = run_block(scenario)
        res.engine_reason = reason
        return res
    if scenario.method != "RK45":
        warnings.warn(
            f"the fast engine integrates with its compiled RK45; "
            f"method={scenario.method!r} is ignored", ManipctlWarning,
            stacklevel=3)
    return fast.run_compiled(scenario)


def run_block(scenario):
    """Simulate a :class:`~manipctl.sim.scenario.Scenario` on the block engine.

    A continuous law runs as the python-control block diagram of
    :func:`~manipctl.sim.block.closed_loop`, integrated by ``solve_ivp``; a
    sampled law runs in the zero-order-hold loop of :mod:`manipctl.sim.zoh`.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    SimulationResult
    """
    if scenario.sampled:
        from .zoh import run_sampled
        return run_sampled(scenario)
    from .effects import actuator_states, controller_system
    ctrl = controller_system(scenario)
    sys = closed_loop(ctrl, arm=scenario.arm, reference=scenario.reference,
                      disturbance=scenario.disturbance_mode,
                      actuator=scenario.actuator, friction=scenario.friction)
    d = scenario.disturbance
    n = scenario.n_joints
    rhs, out_fn = bound_functions(sys)

    def fun(t, x):
        return rhs(t, x, d)

    budget = Budget(scenario.max_rhs_evals, scenario.max_wall_time,
                    scenario.t_final)
    # the actuator's torque states (a rate limit or a lag) follow the
    # controller's, from rest; the result reports them as its torque u
    na = actuator_states(scenario)
    x0 = np.concatenate([scenario.x0, np.zeros(na)]) if na else scenario.x0
    sol = integrate_bounded(fun, (0.0, scenario.t_final), x0,
                            scenario.t_eval, scenario, budget)
    t, x = sol.t, sol.y
    diverged_time = None
    if sol.status == 1:
        diverged_time = float(sol.t_events[0][0])
        t = np.append(t, diverged_time)
        x = np.hstack([x, sol.y_events[0][0][:, None]])
    out = np.array([out_fn(ti, xi, d) for ti, xi in zip(t, x.T)]).T
    return package_result(scenario, t, x[:scenario.x0.size], out[4 * n:5 * n],
                          budget.count, "block", diverged_time, sol.message)

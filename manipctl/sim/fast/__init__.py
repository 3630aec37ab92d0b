"""The fast engine: the same closed loop, compiled with numba, for any law.

``simulate(law, engine='fast')`` and :func:`manipctl.sim.batch.sweep` run
here: the law's own ``torque`` and ``rate`` compiled by numba (:mod:`._codegen`,
the integrator once per installation, each law on its own), called from a
compiled port of SciPy's ``RK45``, the run's numbers packed in one row
(:class:`Layout`).  What it cannot run (:func:`unsupported`,
:func:`block_only`) is the block engine's.  The speed guide
(``docs/guide/speed.md``, "How the fast engine works") gives the whole account.
"""

from __future__ import annotations

import functools
import threading
import time as _time
import weakref

import numpy as np

from ..._cachedir import warn_once
from ...errors import SimulationError
from ...laws.base import check_output, evaluate, readonly, write_error
from ...laws.registry import SystemLaw
from ...model.reference import QuinticMove, SetPoint, Sinusoid
from .._bounds import in_worker, work_bound_advice
from ..effects import actuator_states, integral_slots, windup_signs
from ..result import package_result
from ..sensors import noise_draws
from . import _codegen
from ._arm import arm_kind
from ._codegen import LawCompileError, scalar_form
from ._kernels import (DIVERGED, DONE, FAIL_EVALS, FAIL_STEP,  # noqa: F401
                       HAVE_NUMBA, REF_QUINTIC, REF_SETPOINT, REF_SINUSOID,
                       RUNNING)  # DONE: the sweep's status codes
from ._numba_compat import first_line, readonly_write, typing_errors

__all__ = ["run_compiled", "block_only", "HAVE_NUMBA", "supports",
           "unsupported", "Layout", "compile_law", "solve_packed",
           "LawCompileError", "arm_kinds", "scalar_form",
           # the loop's run status codes (read by the sweep)
           "RUNNING", "DONE", "DIVERGED", "FAIL_STEP", "FAIL_EVALS"]

#: The references the compiled kernel evaluates (exact classes: a subclass
#: may override ``evaluate``), with their code and numeric parameters.
_REFERENCES = {
    Sinusoid: (REF_SINUSOID, lambda r: (*r.amplitude, *r.omega, *r.phase,
                                        *r.offset)),
    SetPoint: (REF_SETPOINT, lambda r: tuple(r.target)),
    QuinticMove: (REF_QUINTIC, lambda r: (*r.start, *r.end,
                                          float(r.duration), float(r.t0))),
}


def supports(reference):
    """Whether the compiled engine can evaluate `reference`.

    Parameters
    ----------
    reference : Reference
        A reference trajectory.

    Returns
    -------
    bool
        True for :class:`Sinusoid`, :class:`SetPoint` and :class:`QuinticMove`
        (exact classes: a subclass may override ``evaluate``).
    """
    return type(reference) in _REFERENCES


def _reference_params(reference):
    """Reference code and numeric parameters of a supported reference."""
    code, params = _REFERENCES[type(reference)]
    return code, params(reference)


def unsupported(scenario, sweep=False):
    """Why the compiled engine cannot run `scenario` (None if it can).

    The reference, the arm models and, for a sweep, the effects and the
    sampling are asked here (a single run takes every effect, sensor and
    digital control); whether the law compiles is :func:`compile_law`'s.

    Parameters
    ----------
    scenario : Scenario
        A validated run.
    sweep : bool
        Asked for :func:`manipctl.sim.batch.sweep`.

    Returns
    -------
    str or None
    """
    single = "(a single run does: simulate(..., engine='fast'))"
    if sweep and scenario.sensors is not None:
        # a sweep's kernel gets no per-run noise array
        return ("a sweep runs no sensors (quantization, noise, velocity "
                f"estimate) yet {single}")
    if sweep and actuator_states(scenario):
        return f"a sweep runs no actuator rate limit or torque lag yet {single}"
    if sweep and scenario.sampled and (
            scenario.delay or getattr(scenario.law, "_sampled", None) is None
            or scenario.x0.size > 2 * scenario.n_joints):
        # a sweep holds, undelayed, the torque of a static law with a
        # sampling rule (what its packing in manipctl.sim.batch covers)
        return ("a sweep samples only a static law with its own sampling "
                "rule, without delay (a single run samples any law: "
                "simulate(..., engine='fast'))")
    if not supports(scenario.reference):
        return (f"the fast engine cannot evaluate a "
                f"{type(scenario.reference).__name__} reference (supported: "
                f"{', '.join(cls.__name__ for cls in _REFERENCES)})")
    for name, arm in (("arm", scenario.arm), ("model", scenario.model)):
        if arm_kind(arm) is None:
            return (f"the fast engine has no compiled form of the {name} "
                    f"model {type(arm).__name__} (supported: ArmParams, "
                    "PlanarArm, SerialArm)")
    return None


def block_only(law):
    """Why `law` runs on the block engine only (None if it can compile).

    Parameters
    ----------
    law : ControlLaw or SystemLaw
        A resolved law.

    Returns
    -------
    str or None
        One line saying what to do, or None.
    """
    if isinstance(law, SystemLaw):
        return (f"controller {law.name!r} is a hand-written python-control "
                "system: the fast engine compiles a law's torque function "
                "(@mc.control_law); use engine='block'")
    if law.n_states(2) and law.rate_function is None:
        return (f"law {law.name!r} has states {law.states} but no rate "
                "function: add one with @law.rate")
    return None


def arm_kinds(scenario):
    """The compiled arm kinds ``(controller's model, true arm)`` of a run.

    Parameters
    ----------
    scenario : Scenario
        A validated run the engine supports (see :func:`unsupported`).

    Returns
    -------
    tuple of str
        E.g. ``('two_link', 'two_link')`` or ``('planar3', 'planar3')``.
    """
    return arm_kind(scenario.model), arm_kind(scenario.arm)


#: The integer row ``L`` in the order ``_template`` reads it: the name of a
#: slice of ``P`` stands for its offset, any other for a value of the run.
_L_ORDER = ("n nx m rk dmode model plant disturbance hold hold_d reference "
            "mp limit limit_on actuator friction_on aw_mode ns delay rate "
            "lag friction windup register sensors_on estimated sensor").split()


class Layout:
    """Where each quantity of a run sits in its packed parameter row ``P``.

    Laid out from the law's gain names, the lengths of the arms'
    ``constants()`` and the number of joints, in the order of the slices
    below; the integer row ``L`` tells the compiled code the sizes, offsets
    and which effects are on.

    Parameters
    ----------
    scenario : Scenario
        A validated run (its law, arms, reference, disturbance mode).

    Attributes
    ----------
    gains, model, plant, disturbance, hold, hold_d, reference : slice
        Slices of ``P``.
    limit, rate, lag, friction, windup, register, sensor : slice
        The effects' and the sensors' slices of ``P``.
    L : ndarray of int64
        The entries of ``_L_ORDER`` (``m``, ``mp``: the lengths of the
        model's and the true arm's constants), then the anti-windup's
        integral slots.
    size : int
        Length of ``P``.
    """

    def __init__(self, scenario):
        law = scenario.law
        n = scenario.n_joints
        self.gain_names = law.gain_names
        m = len(scenario.model.constants())
        mp = len(scenario.arm.constants())
        self.rk, rp = _reference_params(scenario.reference)
        self.ref_params = np.asarray(rp, dtype=float)
        aw = scenario.anti_windup
        self.slots = integral_slots(law, n) if aw is not None else []
        ns = len(self.slots)
        sizes = (("gains", len(self.gain_names)), ("model", m), ("plant", mp),
                 ("disturbance", n), ("hold", n), ("hold_d", n),
                 ("reference", self.ref_params.size),
                 # the effects (manipctl.sim.effects): see _template
                 ("limit", n), ("rate", n), ("lag", 1),
                 ("friction", 3 * n + 2), ("windup", 1 + ns * n),
                 ("register", n),
                 # the sensors (manipctl.sim.sensors): step, pole, state
                 ("sensor", 3 * n + 2))
        start = 0
        for name, size in sizes:
            setattr(self, name, slice(start, start + size))
            start += size
        self.size = start
        act, sensors = scenario.actuator, scenario.sensors
        values = dict(
            n=n, nx=law.n_states(n), m=m, rk=self.rk, mp=mp, ns=ns,
            dmode=int(scenario.disturbance_mode == "acceleration"),
            limit_on=int(act is not None and act.torque_limit is not None),
            actuator=actuator_states(scenario),
            friction_on=int(scenario.friction is not None),
            aw_mode=0 if aw is None else (2 if aw.method == "conditional" else 1),
            delay=int(scenario.delay), sensors_on=int(sensors is not None),
            estimated=int(sensors is not None
                          and sensors.velocity == "estimated"))
        self.L = np.array([values[k] if k in values else getattr(self, k).start
                           for k in _L_ORDER]
                          + [int(j) for idx in self.slots for j in idx],
                          dtype=np.int64)

    def pack(self, scenario, gains=None, arm=None, disturbance=None):
        """The packed row of `scenario`, with optional per-run overrides.

        Parameters
        ----------
        scenario : Scenario
            The run.
        gains : dict, optional
            A complete gain set (default the scenario's).
        arm : ArmParams, optional
            The true arm (default the scenario's).
        disturbance : array_like, optional
            The disturbance (default the scenario's).

        Returns
        -------
        ndarray, shape (size,)
        """
        gains = scenario.gains if gains is None else gains
        P = np.zeros(self.size)
        P[self.gains] = [gains[g] for g in self.gain_names]
        P[self.model] = scenario.model.constants()
        P[self.plant] = (scenario.arm if arm is None else arm).constants()
        P[self.disturbance] = (scenario.disturbance if disturbance is None
                               else disturbance)
        P[self.reference] = self.ref_params
        # the effects' per-joint coefficients, as the block engine reads them
        n = scenario.n_joints
        act = scenario.actuator
        P[self.limit], P[self.rate], P[self.lag] = (np.inf, np.inf, 1.0) \
            if act is None else (act.limits(n), act.rates(n), act.time_constant)
        fr = scenario.friction
        if fr is not None:
            P[self.friction] = np.concatenate(
                fr.coefficients(n) + ([fr.width, fr.stribeck_velocity],))
        if scenario.anti_windup is not None:
            _, signs = windup_signs(scenario)
            P[self.windup] = np.concatenate([[scenario.anti_windup.kaw],
                                             *signs])
        sensors = scenario.sensors
        if sensors is not None:
            # the reader's coefficients (one source: SensorReader); its
            # state (last reading, estimate) starts at zero, unread
            reader = sensors.reader(n, scenario.sample_time)
            P[self.sensor.start:self.sensor.start + n] = reader.delta
            P[self.sensor.start + n] = reader.a
        return P



_CHECKED = weakref.WeakKeyDictionary()


def compile_law(scenario):
    """The compiled closed loop of the scenario's law, checked on its data.

    The law is called once as plain Python at the initial state
    (:func:`_python_probe`), then compiled (or loaded from the disk cache)
    and evaluated there, in a worker thread so that Ctrl-C interrupts it:
    numba must compile it, and it must return a torque per joint and a rate
    per state.  Once per law, arm kinds and number of joints in a process.

    Parameters
    ----------
    scenario : Scenario
        A validated run.

    Returns
    -------
    module
        The law's kernels.

    Raises
    ------
    ValueError
        In one line, if the law is block-only or numba cannot compile it
        (:class:`LawCompileError`), if it returns the wrong number of
        entries or writes into an argument.
    SimulationError
        If the plain-Python call outlasts `max_wall_time`.
    """
    law = scenario.law
    kinds = arm_kinds(scenario)
    n = scenario.n_joints
    module = _CHECKED.get(law, {}).get((kinds, n))
    if module is not None:
        return module
    reason = block_only(law)
    if reason:
        raise ValueError(reason)
    _python_probe(scenario)
    layout = Layout(scenario)
    P = layout.pack(scenario)
    nx = law.n_states(n)
    tau = np.zeros(n)
    dx = np.zeros(nx)
    x0 = np.array(scenario.x0, dtype=float)
    # outside the try: a failure of the cache machinery is not the law's
    module = _codegen.kernels(law, kinds)
    try:
        arms = "" if kinds == _codegen.DEFAULT_KINDS else \
            f" on arms {kinds[0]}/{kinds[1]}"
        _codegen.announce(module, ("_probe", "_run"),
                          f"law {law.name!r}{arms}")
        # compiled in a worker thread: Ctrl-C during numba's compile is a
        # KeyboardInterrupt here at once (numba's code cannot swallow it),
        # and the compile is left to finish or die with the process (its
        # cache files are written whole, by rename, or not at all)
        probe = functools.partial(in_worker, module._probe, P, layout.L, 0.0,
                                  x0, tau, dx)
        try:
            nu, nr = probe()
        except Exception as exc:
            if not _codegen.cache_failure(exc, module):
                raise
            nu, nr = probe()  # numba's files were unreadable (now removed)
    except typing_errors() as exc:
        if module._SCALAR_REASON is None:
            # numba refused the scalar form: the law's own code decides
            _codegen.use_plain(law, kinds)
            return compile_law(scenario)
        write = readonly_write(exc)
        if write:
            # the arguments are typed read-only (see _template): numba found
            # no setitem (fill, sort, ...) for one, a write on a path the
            # probe at the initial state did not take
            raise ValueError(f"{write_error(law)} (numba: no {write} for "
                             "a read-only array)") from None
        raise LawCompileError(
            f"law {law.name!r} cannot be compiled by numba: "
            f"{first_line(exc)}; use plain numpy arithmetic on the "
            "arguments and the arm methods, or engine='block'") from None
    except Exception as exc:  # the law itself failed when evaluated
        text = str(exc).splitlines()[0] if str(exc) else ""
        raise LawCompileError(
            f"law {law.name!r} failed in the fast engine at the initial "
            f"state: {type(exc).__name__}: {text}; engine='block' shows the "
            "plain Python error") from None
    # the compiled form (its traced scalar form) answers to the same rule
    check_output(law, "torque", tau if nu == n else np.zeros(nu), n)
    if nx:
        check_output(law, "rate", dx if nr == nx else np.zeros(nr), nx)
    _CHECKED.setdefault(law, {})[(kinds, n)] = module
    return module


def _python_probe(scenario):
    """The law called once as plain Python at the initial state, before anything compiles.

    Under the contract of every engine (:func:`manipctl.laws.base.evaluate`):
    a write into an argument, an index out of range (which compiled code
    would read from beyond the array) or any other error surfaces as the
    law's own Python error, and a law that never returns is bounded by
    `max_wall_time` (a SimulationError) and Ctrl-C.
    """
    law = scenario.law
    n = scenario.n_joints
    nx = law.n_states(n)
    x0 = scenario.x0
    qd, dqd, ddqd = scenario.reference.evaluate(0.0)
    signals = tuple(map(readonly, (qd, dqd, ddqd, x0[:n], x0[n:2 * n])))
    xc = readonly(x0[2 * n:])
    k = law.gains_tuple(scenario.gains)

    def call():
        evaluate(law, "torque", 0.0, xc, signals, k, scenario.model, n)
        if nx:
            evaluate(law, "rate", 0.0, xc, signals, k, scenario.model, nx)

    timeout = functools.partial(
        _wall_error, scenario.controller, scenario.max_wall_time,
        "the law did not return at the initial state (t = 0 s)")
    in_worker(call, max_wall=scenario.max_wall_time, on_timeout=timeout)


def _wall_error(label, max_wall_time, why):
    """The error of a run of `label` stopped by `max_wall_time`, saying `why`."""
    return SimulationError(f"{label} simulation stopped after {max_wall_time:g} "
                           f"s of wall time (max_wall_time): {why}")


def _chunk_steps():
    return 20000 if HAVE_NUMBA else 500


def solve_packed(module, held, P, L, x0, t_final, sample_time, t_out, rtol,
                 atol, state_bound, max_rhs_evals, max_wall_time,
                 label="closed loop", advice="raise the bound or loosen "
                 "rtol/atol", with_reference=False, noise=None):
    """Run the compiled loop for one packed scenario (in a worker thread).

    Parameters
    ----------
    module : module
        The law's kernels (:func:`compile_law`).
    held : bool
        Run the zero-order-hold loop (a sampled law).
    P, L : ndarray
        Packed parameters and the integer row (:class:`Layout`; `P` is
        modified: the sampled loop keeps its held torque in it).
    x0 : ndarray, shape (k,)
        Initial state (arm, then controller states).
    t_final, sample_time : float
        Final time and sampling period (ignored if not `held`) in s.
    t_out : ndarray, shape (N,)
    rtol, atol, state_bound : float
        Tolerances (``solve_ivp``'s meaning), divergence bound on the arm.
    max_rhs_evals, max_wall_time : int, float
        Work bounds: evaluations, seconds (``inf``: none).
    label, advice : str
        Name used in error messages; what to try, after a work-bound error.
    with_reference : bool
        Also return the reference and its velocity at the output times, as
        the law saw them (views into the engine's buffers, not copies).
    noise : ndarray, shape (rows, n), optional
        The sensors' noise of a sampled run, one row per reading
        (:func:`manipctl.sim.sensors.noise_draws`); default none.

    Returns
    -------
    t : ndarray, shape (M,)
        Output times (ending at the event time if diverged).
    x : ndarray, shape (k, M)
    u : ndarray, shape (n, M)
    nfev : int
    diverged_time : float or None
    qd, dqd : ndarray, shape (n, M)
        Only with `with_reference`.

    Raises
    ------
    SimulationError
        On a work bound or a step-size underflow.
    """
    if not HAVE_NUMBA:
        warn_once("numba is not installed: the fast engine runs its "
                  "integrator as plain Python (correct, but much slower). "
                  "Install the 'fast' extra (pip install manipctl[fast]) for "
                  "the compiled engine.")
    n = x0.size
    nj = int(L[0])
    nt = t_out.size
    y = np.array(x0, dtype=float)
    X = np.full((n, nt + 1), np.nan)
    U = np.full((nj, nt + 1), np.nan)
    R = np.full((2 * nj, nt + 1), np.nan)
    st = np.zeros(8)
    work = np.zeros((11, n))
    Q = np.zeros((n, 4))
    ist = np.zeros(4, np.int64)
    # a copy: a read-only or strided t_eval would be another numba type
    t_out = np.array(t_out, dtype=float, order="C")
    noise = np.zeros((0, nj)) if noise is None else \
        np.array(noise, dtype=float, order="C")
    chunk = _chunk_steps()
    held = bool(held)
    steps = max(1, chunk // 8) if held else chunk
    run = module._run  # one entry point for both loops and every law
    # one numba specialisation whatever number types the caller used (an
    # int tolerance or bound would otherwise compile the loop again)
    rtol, atol, state_bound = float(rtol), float(atol), float(state_bound)
    max_rhs_evals, steps = int(max_rhs_evals), int(steps)
    t_final, sample_time = float(t_final), float(sample_time)
    cancel = threading.Event()
    start = _time.perf_counter()
    timeout = functools.partial(_wall_error, label, max_wall_time, advice)
    args = (P, L, y, t_final, sample_time, t_out, X, U, R, rtol, atol,
            state_bound, max_rhs_evals, steps, st, work, Q, ist, noise)

    def chunks():
        # back in Python every `steps` steps: the clock is read there too
        # (a run of many short chunks is bounded exactly as before), and an
        # abandoned run stops (a law that never returns cannot be stopped)
        while True:
            status = run(held, *args)
            if status != RUNNING or cancel.is_set():
                return status
            if _time.perf_counter() - start > max_wall_time:
                return None

    # in a worker thread (the compiled loop releases the GIL): this thread
    # waits in short intervals, so Ctrl-C and max_wall_time act even on a
    # law that never returns
    status = in_worker(chunks, max_wall=max_wall_time, on_timeout=timeout,
                       cancel=cancel)
    if status is None:
        raise timeout()
    nfev = int(ist[2]) if held else int(st[6])
    if status == FAIL_EVALS:
        raise SimulationError(
            f"{label} simulation stopped after {max_rhs_evals} "
            f"right-hand-side evaluations (max_rhs_evals): {advice}")
    if status == FAIL_STEP:
        raise SimulationError(
            f"{label} simulation failed at t = {st[0]:.6g} s: Required step "
            "size is less than spacing between numbers.")
    ncol = int(ist[1]) if held else int(st[4])
    diverged_time = None
    if status == DIVERGED:
        diverged_time = float(st[3])
        t = np.append(t_out[:ncol - 1], diverged_time)
    else:
        t = t_out[:ncol].copy()
    if with_reference:
        return (t, X[:, :ncol], U[:, :ncol], nfev, diverged_time,
                R[:nj, :ncol], R[nj:, :ncol])
    return t, X[:, :ncol].copy(), U[:, :ncol].copy(), nfev, diverged_time


def run_compiled(scenario):
    """Simulate a :class:`~manipctl.sim.scenario.Scenario` with the compiled engine.

    Without a fallback (that is :func:`manipctl.sim.engine.run_fast`'s).

    Parameters
    ----------
    scenario : Scenario
        A validated run (from :func:`manipctl.make_scenario`) the engine
        supports (:func:`unsupported` is None).

    Returns
    -------
    SimulationResult
        Engine ``'fast'`` (``'fast-sampled'`` for a sampled law).

    Raises
    ------
    ValueError
        In one line, for a law the fast engine cannot compile (see
        :func:`compile_law`) or a scenario it cannot evaluate.
    SimulationError
        On a work bound or a solver failure.

    Warns
    -----
    ManipctlWarning
        Once, when numba is missing.
    """
    reason = block_only(scenario.law) or unsupported(scenario)
    if reason:
        raise ValueError(reason)
    module = compile_law(scenario)
    layout = Layout(scenario)
    P = layout.pack(scenario)
    held = scenario.sampled
    # the actuator's torque states (rate limit, lag) after the law's, from
    # rest, as in the block diagram; reported as the torque u
    x0 = np.concatenate([scenario.x0, np.zeros(actuator_states(scenario))])
    t, x, u, nfev, diverged_time, qd, dqd = solve_packed(
        module, held, P, layout.L, x0, scenario.t_final,
        scenario.sample_time, scenario.t_eval, scenario.rtol, scenario.atol,
        scenario.state_bound, scenario.max_rhs_evals, scenario.max_wall_time,
        label=scenario.controller, advice=_Advice(scenario),
        with_reference=True, noise=_noise(scenario))
    message = ("A termination event occurred." if diverged_time is not None
               else "zero-order hold" if held else "The solver successfully "
               "reached the end of the integration interval.")
    return package_result(scenario, t, x[:scenario.x0.size], u, nfev,
                          "fast-sampled" if held else "fast", diverged_time,
                          message, qd=qd, dqd=dqd)


def _noise(scenario):
    """The sensors' noise of a run, one row per reading (None: no sensors).

    A reading at every sample and at each output time after the last
    sample (the block engine's torque there), so the rows are bounded by
    the run's samples and output times.
    """
    sensors = scenario.sensors
    if sensors is None:
        return None
    T = scenario.sample_time
    n_samples = max(1, int(np.ceil(scenario.t_final / T - 1e-9)))
    t_last = min(n_samples * T, scenario.t_final)
    tail = int(np.count_nonzero(np.asarray(scenario.t_eval)
                                >= t_last - 1e-12))
    return noise_draws(sensors, scenario.n_joints, n_samples + tail)


class _Advice:
    """The work-bound advice of a run, worked out only if an error needs it."""

    def __init__(self, scenario):
        self.scenario = scenario

    def __str__(self):
        return work_bound_advice(self.scenario)

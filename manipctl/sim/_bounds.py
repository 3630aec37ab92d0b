"""Work bounds of a simulation: evaluation count, wall clock, stall detection.

Private: the engines share it; users meet it as the ``max_rhs_evals`` and
``max_wall_time`` arguments of :func:`manipctl.simulate` and as
:class:`~manipctl.errors.SimulationError`.
"""

import queue
import threading
import time as _time

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import SimulationError

__all__ = ["Budget", "WorkLimit", "bound_event", "integrate_bounded",
           "work_bound_advice", "in_worker"]

#: How often (s) a caller waiting for a worker wakes up to watch the clock.
POLL = 0.05


class WorkLimit(Exception):
    pass


class Budget:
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
            raise WorkLimit(
                f"stopped after {self.max_evals} right-hand-side evaluations "
                f"(max_rhs_evals) at t = {self.t_max:.6g} s")
        if self.count - self._count_mark >= self.window:
            if _time.perf_counter() - self.start > self.max_wall:
                raise WorkLimit(
                    f"stopped after {self.max_wall:g} s of wall time "
                    f"(max_wall_time) at t = {self.t_max:.6g} s")
            if self.t_final is not None:
                rate = (self.t_max - self._t_mark) / (self.count - self._count_mark)
                remaining = self.t_final - self.t_max
                if remaining > 0 and (rate <= 0 or self.count + remaining / rate
                                      > self.max_evals):
                    raise WorkLimit(
                        f"stalled at t = {self.t_max:.6g} s: progress of "
                        f"{rate:.3g} s per evaluation would need more than "
                        f"max_rhs_evals = {self.max_evals} evaluations")
            self._t_mark, self._count_mark = self.t_max, self.count


def bound_event(bound, n_arm_states):
    """Terminal ``solve_ivp`` event: an arm state leaves ``[-bound, bound]``.

    Only the arm's `n_arm_states` states (``2 n``: rad, rad/s) are bounded:
    the controller's states (an integral, a torque estimate) carry other
    units and follow the arm.  The fast engine's event is the same
    (``bound_gap`` in ``manipctl.sim.fast._kernels``).
    """
    def event(t, x):
        return bound - np.max(np.abs(x[:n_arm_states]))
    event.terminal = True
    return event


def integrate_bounded(fun, span, x0, t_eval, scenario, budget):
    """``solve_ivp`` under the work bounds of `budget` and the state bound.

    Returns the solution (``status == 1``: the state bound was hit).  A work
    bound or a solver failure raises :class:`SimulationError`.
    """
    def counted(t, x):
        budget.tick(t)
        return fun(t, x)

    try:
        sol = solve_ivp(counted, span, x0, method=scenario.method,
                        t_eval=t_eval, rtol=scenario.rtol, atol=scenario.atol,
                        events=bound_event(scenario.state_bound,
                                           2 * scenario.n_joints))
    except WorkLimit as exc:
        raise SimulationError(
            f"{scenario.controller} simulation {exc}: "
            f"{work_bound_advice(scenario)}") from None
    if sol.status < 0:
        t_fail = sol.t[-1] if len(sol.t) else budget.t_max
        raise SimulationError(
            f"{scenario.controller} simulation failed at t = {t_fail:.6g} s: "
            f"{sol.message}")
    return sol


def work_bound_advice(scenario):
    """What to try when a run exceeds its work bound (asked of its law).

    Parameters
    ----------
    scenario : Scenario
        The run that hit the bound.

    Returns
    -------
    str
    """
    return scenario.law.advice(scenario)


class _Worker:
    """One daemon thread running jobs handed to it, one at a time.

    Kept between calls: starting a thread costs about as much as a short
    compiled run (0.1 ms); handing a job to a waiting thread costs a tenth.
    A worker whose job was abandoned (Ctrl-C, timeout) may never return, so
    the next job gets a new one; if the abandoned job does end, its worker
    offers itself again.
    """

    def __init__(self):
        self.jobs = queue.SimpleQueue()
        threading.Thread(target=self._loop, name="manipctl-worker",
                         daemon=True).start()

    def _loop(self):
        while True:
            fn, args, box, done = self.jobs.get()
            try:
                box["value"] = fn(*args)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                box["error"] = exc
            finally:
                done.release()
            if box.get("abandoned"):
                _offer(self)
            del fn, args, box, done  # hold nothing of a finished job


_worker = None
_worker_lock = threading.Lock()


def _offer(worker):
    """Keep `worker` for the next job, unless one is kept already."""
    global _worker
    with _worker_lock:
        if _worker is None:
            _worker = worker


def in_worker(fn, *args, max_wall=None, on_timeout=None, cancel=None):
    """``fn(*args)`` in a daemon thread, waited for in short intervals.

    Compiled code (numba, the GIL released) never returns to the
    interpreter until it is done, so in the calling thread a law that loops
    forever would ignore Ctrl-C and any wall-clock bound.  Here the calling
    thread only waits, waking every :data:`POLL` seconds: Ctrl-C raises
    :class:`KeyboardInterrupt` at once and `max_wall` is honoured.  A thread
    cannot be killed: on an interrupt or a timeout the worker is abandoned
    (`cancel` is set, for code that checks it between chunks); as a daemon
    it never keeps the process from exiting.

    Parameters
    ----------
    fn : callable
        The work.
    *args
        Its arguments.
    max_wall : float, optional
        Seconds to wait (None or inf: no bound).
    on_timeout : callable, optional
        Returns the exception raised when `max_wall` passes (default
        :class:`WorkLimit`).
    cancel : threading.Event, optional
        Set when the wait is given up.

    Returns
    -------
    object
        What `fn` returned; an exception it raised is raised here.
    """
    global _worker
    box = {}
    done = threading.Lock()
    done.acquire()  # released by the worker when the job is finished
    with _worker_lock:  # one job a worker: a second caller takes another
        worker, _worker = _worker, None
    if worker is None:
        worker = _Worker()
    start = _time.perf_counter()
    limit = np.inf if max_wall is None else float(max_wall)
    try:
        worker.jobs.put((fn, args, box, done))
        # a lock's timed acquire is interrupted by a signal (POSIX), so
        # Ctrl-C is a KeyboardInterrupt here within one interval
        while not done.acquire(timeout=POLL):
            if _time.perf_counter() - start > limit:
                raise (on_timeout() if on_timeout is not None else
                       WorkLimit(f"stopped after {limit:g} s of wall time "
                                 "(max_wall_time)"))
    except BaseException:
        box["abandoned"] = True
        if cancel is not None:
            cancel.set()
        raise  # the worker is not given back: its job may never end
    _offer(worker)
    if "error" in box:
        raise box.pop("error")
    return box["value"]

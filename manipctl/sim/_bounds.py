"""Work bounds of a simulation: evaluation count, wall clock, stall detection.

Private: the engines share it; users meet it as the ``max_rhs_evals`` and
``max_wall_time`` arguments of :func:`manipctl.simulate` and as
:class:`~manipctl.errors.SimulationError`.
"""

import time as _time

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import SimulationError

__all__ = ["Budget", "WorkLimit", "bound_event", "integrate_bounded",
           "work_bound_advice"]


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


def bound_event(bound):
    """Terminal ``solve_ivp`` event: an arm state leaves ``[-bound, bound]``.

    Only the arm's four states (rad, rad/s) are bounded: the controller's
    states (an integral, a torque estimate) carry other units and follow the
    arm.
    """
    def event(t, x):
        return bound - np.max(np.abs(x[:4]))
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
                        events=bound_event(scenario.state_bound))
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

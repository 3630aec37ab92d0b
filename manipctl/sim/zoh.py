"""The zero-order-hold loop of the exact discontinuous law (eq. 21, eps = 0).

Adaptive ODE solvers stall on the unit-vector law: it switches on every
crossing of sigma = 0.  Sampled, it is well posed: the controller reads the
arm at each sample instant, its torque is held, and the arm -- smooth under a
held torque -- is integrated adaptively between samples.
"""

from __future__ import annotations

import math

import numpy as np

from .._compat import bound_functions
from ._bounds import Budget, integrate_bounded
from .block import arm_system, reference_system
from .result import package_result

__all__ = ["run_sampled"]


def run_sampled(scenario):
    """Zero-order-hold loop of a sampled law (the exact eq. 21, ``eps = 0``).

    At each sample instant t_k the controller reads the arm and the
    reference and its torque is held on [t_k, t_k+1), over which the arm is
    integrated adaptively.  The torque reported at a time is the one held
    at that time.

    Parameters
    ----------
    scenario : Scenario
        A validated run of a law that is sampled for its gains (see
        :func:`manipctl.make_scenario`).

    Returns
    -------
    SimulationResult
        Engine name ``'block-sampled'``.

    Raises
    ------
    SimulationError
        If the solver fails between samples or a work bound is exceeded.
    """
    ctrl = scenario.law.system(scenario.gains, model=scenario.model,
                               sample_time=scenario.sample_time)
    _, ctrl_out = bound_functions(ctrl)
    plant_rhs, _ = bound_functions(arm_system(scenario.arm))
    _, ref_out = bound_functions(reference_system(scenario.reference))
    d = scenario.disturbance
    n = scenario.n_joints
    accel_mode = scenario.disturbance_mode == "acceleration"
    T = scenario.sample_time
    n_samples = max(1, int(math.ceil(scenario.t_final / T - 1e-9)))
    t_eval = scenario.t_eval
    budget = Budget(scenario.max_rhs_evals, scenario.max_wall_time,
                     scenario.t_final)

    def control(t, x):
        # the controller's inputs in its order: qd, dqd, ddqd, q, dq
        return np.asarray(ctrl_out(t, (), np.concatenate(
            [ref_out(t, (), ()), x[:2 * n]])), dtype=float)

    x = scenario.x0.copy()
    ts, xs, us = [], [], []
    j = 0  # next output time to record
    diverged_time = None
    for k in range(n_samples):
        tk = k * T
        t_next = min((k + 1) * T, scenario.t_final)
        u = control(tk, x)
        d_now = scenario.arm.mass(x[:n]) @ d if accel_mode else d
        held = np.concatenate([u, d_now])

        def fun(t, xx, held=held):
            return plant_rhs(t, xx, held)

        inside = []
        while j < t_eval.size and t_eval[j] < t_next - 1e-12:
            inside.append(t_eval[j])
            j += 1
        interior_times = [ti for ti in inside if ti > tk + 1e-12]
        sol = integrate_bounded(fun, (tk, t_next), x,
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

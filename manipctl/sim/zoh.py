"""The zero-order-hold loop of the exact discontinuous law (eq. 21, eps = 0).

Adaptive ODE solvers stall on the unit-vector law: it switches on every
crossing of sigma = 0.  Sampled, it is well posed: the controller reads the
arm at each sample instant, its torque is held, and the arm -- smooth under a
held torque -- is integrated adaptively between samples.
"""

from __future__ import annotations

import math

import numpy as np

from ._bounds import Budget, integrate_bounded
from ..model.two_link import mass_terms
from .block import arm_system, reference_system
from ..laws.paper_kernels import make_controller
from .result import package_result

__all__ = ["run_sampled"]


def run_sampled(scenario):
    """Zero-order-hold loop for the exact discontinuous law (eq. 21).

    At each sample instant t_k the controller reads the arm and the
    reference and its torque is held on [t_k, t_k+1), over which the arm is
    integrated adaptively.  The torque reported at a time is the one held
    at that time.

    Parameters
    ----------
    scenario : Scenario
        A validated run with ``controller = 'discontinuous'`` and ``eps = 0``
        (see :func:`manipctl.simulate.make_scenario`).

    Returns
    -------
    SimulationResult
        Engine name ``'block-sampled'``.

    Raises
    ------
    SimulationError
        If the solver fails between samples or a work bound is exceeded.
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
    n_samples = max(1, int(math.ceil(scenario.t_final / T - 1e-9)))
    t_eval = scenario.t_eval
    budget = Budget(scenario.max_rhs_evals, scenario.max_wall_time,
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

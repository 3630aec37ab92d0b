"""The zero-order-hold loop: any law as a digital controller.

Adaptive ODE solvers stall on the unit-vector law (eq. 21, eps = 0): it
switches on every crossing of sigma = 0.  Sampled, it is well posed: the
controller reads the arm at each sample instant, its torque is held, and the
arm -- smooth under a held torque -- is integrated adaptively between
samples.  The same loop runs any law as a digital controller
(``simulate(..., sample_time=T)``):

* the law is a discrete-time python-control block (:func:`digital_controller`,
  ``dt = T``): at ``t_k`` it reads ``q_k, q'_k`` and the reference, outputs
  its torque from its state ``x_k``, and steps its state by forward Euler of
  its rate, ``x_k+1 = x_k + T f(t_k, x_k, ...)`` -- the usual digital
  implementation of an integrator (and what :mod:`manipctl.linear.sampled`
  analyses);
* with sensors (:mod:`.sensors`) the law reads the arm through them: the
  encoder's quantised, noisy q and the measured or estimated q', once per
  sample;
* the torque is held on ``[t_k, t_k+1)``; with ``delay=True`` the torque
  computed at ``t_k`` is applied on ``[t_k+1, t_k+2)`` (a one-sample
  computation delay; the register starts at zero torque).

The states and torque reported at an output time are those the controller
holds at that time.
"""

from __future__ import annotations

import math

import numpy as np

import control as ct

from .._compat import bound_functions
from ._bounds import Budget, integrate_bounded
from .block import arm_system, reference_system
from .result import package_result

__all__ = ["run_sampled", "digital_controller", "plant_system"]


def plant_system(scenario):
    """The true arm under a held torque: inputs ``tau``, ``d``; outputs ``q, dq``.

    With friction or an actuator's torque state (:mod:`.effects`), the arm
    and those blocks joined by ``ct.interconnect`` (inputs ``c``, the held
    limited command, and ``d``; states the arm's then the actuator's); else
    the arm alone.

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    control.NonlinearIOSystem
    """
    from .effects import actuator_dynamics_system, actuator_states
    dynamic = actuator_states(scenario)
    if scenario.friction is None and not dynamic:
        return arm_system(scenario.arm)
    from .block import lean_interconnect
    from .effects import friction_system
    n = scenario.n_joints
    arm = arm_system(scenario.arm, torque="u" if dynamic else "tau",
                     friction=scenario.friction is not None)
    systems = [arm]
    inputs = arm.input_labels[:2 * n]
    if dynamic:
        # the held (limited) command drives the actuator's torque state
        systems.append(actuator_dynamics_system(scenario.actuator, n,
                                                command="c"))
        inputs = [f"c[{i}]" for i in range(n)] + inputs[n:]
    if scenario.friction is not None:
        systems.append(friction_system(scenario.friction, n))
    return lean_interconnect(ct.interconnect(
        systems, inputs=inputs, outputs=arm.output_labels,
        name="arm_with_effects"))


def digital_controller(scenario):
    """The scenario's law as a discrete-time python-control block.

    Parameters
    ----------
    scenario : Scenario
        A validated sampled run (``scenario.sampled``).

    Returns
    -------
    control.NonlinearIOSystem
        ``dt = scenario.sample_time``; the law's inputs, outputs and states.
        A static law sampled by its own rule is its own block
        (:meth:`~manipctl.laws.ControlLaw.system`); a law with states steps
        them by forward Euler of its rate, ``x + T f(t, x, u)``.
    """
    T = scenario.sample_time
    from .effects import controller_system
    ctrl = controller_system(scenario)  # with its anti-windup, if asked
    if not ctrl.nstates and ctrl.dt == T:
        return ctrl
    rate, out = bound_functions(ctrl)

    def updfcn(t, x, u, _params):
        # forward Euler over one sample: the digital integrator
        return np.asarray(x, dtype=float) + T * np.asarray(rate(t, x, u),
                                                           dtype=float)

    def outfcn(t, x, u, _params):
        return out(t, x, u)

    sys_ = ct.nlsys(updfcn if ctrl.nstates else None, outfcn,
                    inputs=ctrl.input_labels, outputs=ctrl.output_labels,
                    states=ctrl.state_labels if ctrl.nstates else None,
                    dt=T, name=f"{ctrl.name}_digital")
    sys_.control_law = scenario.law
    return sys_


def run_sampled(scenario):
    """Zero-order-hold loop of a sampled run (any law, see the module docstring).

    At each sample instant t_k the controller reads the arm and the
    reference, its torque is held on [t_k, t_k+1) (with the delay: on
    [t_k+1, t_k+2)), over which the arm is integrated adaptively, and its
    states step to their value at t_k+1.  The torque and states reported at
    a time are the ones held at that time.

    Parameters
    ----------
    scenario : Scenario
        A validated sampled run (``scenario.sampled``: a sample time was
        given, or the law is sampled for its gains).

    Returns
    -------
    SimulationResult
        Engine name ``'block-sampled'``.

    Raises
    ------
    SimulationError
        If the solver fails between samples or a work bound is exceeded.
    """
    ctrl = digital_controller(scenario)
    ctrl_step, ctrl_out = bound_functions(ctrl)
    stateful = bool(ctrl.nstates)
    plant_rhs, _ = bound_functions(plant_system(scenario))
    actuator = scenario.actuator
    limits = actuator.limits(scenario.n_joints) if actuator else None
    _, ref_out = bound_functions(reference_system(scenario.reference))
    d = scenario.disturbance
    n = scenario.n_joints
    accel_mode = scenario.disturbance_mode == "acceleration"
    T = scenario.sample_time
    n_samples = max(1, int(math.ceil(scenario.t_final / T - 1e-9)))
    t_eval = scenario.t_eval
    budget = Budget(scenario.max_rhs_evals, scenario.max_wall_time,
                     scenario.t_final)

    # the sensors between the arm and the law (manipctl.sim.sensors): read
    # once per sample, in order, so the noise is drawn once and held
    reader = (scenario.sensors.reader(n, T) if scenario.sensors is not None
              else None)

    def inputs(t, x):
        # the controller's inputs in its order: qd, dqd, ddqd, q, dq
        if reader is None:
            return np.concatenate([ref_out(t, (), ()), x[:2 * n]])
        return np.concatenate([ref_out(t, (), ()), *reader.read(x[:n],
                                                               x[n:2 * n])])

    def control(t, x, y):
        return np.asarray(ctrl_out(t, x[2 * n:2 * n + nx], y), dtype=float)

    from .effects import actuator_states
    nx = scenario.x0.size - 2 * n
    na = actuator_states(scenario)
    # the state: the arm's, the controller's, the actuator's (a torque state
    # per joint with a rate limit or a lag, from rest); the plant integrates
    # the arm's and the actuator's, the controller's are held
    x = np.concatenate([scenario.x0, np.zeros(na)])

    def plant_state(x):
        return np.concatenate([x[:2 * n], x[2 * n + nx:]]) if na else x[:2 * n]

    def full_state(p, xc):
        return np.concatenate([p[:2 * n], xc, p[2 * n:]])
    # the torque register of the one-sample delay: nothing computed yet
    register = np.zeros(n) if scenario.delay else None
    ts, xs, us = [], [], []
    j = 0  # next output time to record
    diverged_time = None
    for k in range(n_samples):
        tk = k * T
        t_next = min((k + 1) * T, scenario.t_final)
        y = inputs(tk, x)
        u = control(tk, x, y)
        if stateful:
            xc_next = np.asarray(ctrl_step(tk, x[2 * n:2 * n + nx], y),
                                 dtype=float)
        if register is not None:
            u, register = register, u
        if actuator is not None:
            u = actuator.apply(u, limits)  # the torque the arm receives
        d_now = scenario.arm.mass(x[:n]) @ d if accel_mode else d
        held = np.concatenate([u, d_now])

        def fun(t, xx, held=held):
            return plant_rhs(t, xx, held)

        xc = x[2 * n:2 * n + nx]  # held over the sample

        inside = []
        while j < t_eval.size and t_eval[j] < t_next - 1e-12:
            inside.append(t_eval[j])
            j += 1
        interior_times = [ti for ti in inside if ti > tk + 1e-12]
        sol = integrate_bounded(fun, (tk, t_next), plant_state(x),
                         interior_times + [t_next] if interior_times else None,
                         scenario, budget)
        interior = iter(sol.y.T) if sol.status == 0 and len(sol.t) else None
        for ti in inside:
            if ti <= tk + 1e-12:
                ts.append(ti)
                xs.append(x.copy())
            elif sol.status == 0:
                ts.append(ti)
                xs.append(full_state(next(interior), xc))
            else:
                continue
            us.append(u.copy())
        if sol.status == 1:
            diverged_time = float(sol.t_events[0][0])
            ts.append(diverged_time)
            xs.append(full_state(sol.y_events[0][0], xc))
            us.append(u.copy())
            break
        x = full_state(sol.y[:, -1], xc_next if stateful else xc)
        if stateful and not np.all(np.abs(xc_next) < scenario.state_bound):
            # the solver's event watches the arm; the controller's states
            # step here, so their bound is checked here
            diverged_time = float(t_next)
            ts.append(diverged_time)
            xs.append(x.copy())
            us.append(u.copy())
            break
    if diverged_time is None:
        while j < t_eval.size:
            ts.append(float(t_eval[j]))
            xs.append(x.copy())
            u = control(t_eval[j], x, inputs(t_eval[j], x))
            u = u if register is None else register.copy()
            us.append(u if actuator is None else actuator.apply(u, limits))
            j += 1
    xs = np.array(xs).T
    if na:
        # the arm receives the actuator's torque state, limited
        us = actuator.apply(xs[2 * n + nx:].T, limits)
    return package_result(scenario, np.array(ts), xs[:2 * n + nx],
                          np.array(us).T, budget.count, "block-sampled",
                          diverged_time, "zero-order hold")

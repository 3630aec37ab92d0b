"""The arm, the reference and the disturbance as python-control systems, and
the closed loop joined through named signals.

The block diagram in code reads like the one on paper::

    reference --qd,dqd,ddqd--> controller --tau--> arm --q,dq--+
                                  ^                 ^          |
                                  +------q,dq-------|----------+
                                          d (external input)

``ct.interconnect`` connects the blocks by matching signal names, so the
connection table (:func:`connection_table`) lists exactly these arrows.

**Why the closed loop is a** :class:`LeanInterconnect`.
python-control 0.10.2 evaluates an ``InterconnectedSystem`` generically: every
right-hand-side call runs ``_compute_static_io``, which sweeps *all*
subsystems' output functions up to ``len(syslist) + 1`` times (until the
signals stop changing, three sweeps for this loop), routes the signals with
dense matrix products (``connect_map @ ylist``) and wraps every block's
return value in a fresh array; the outputs at each of the ~1000 output times
then cost another full fixed-point solve each.  That made the teaching block
diagram 4-9 times slower than a hand-written right-hand side.

:func:`closed_loop` still builds the diagram with ``ct.interconnect`` (same
blocks, signal names, connection table and python-control object), then turns
it into a :class:`LeanInterconnect`, which evaluates the *same* block
functions in a single pass:

* the blocks are ordered once, at construction: first those whose outputs do
  not depend on their inputs (the arm, whose outputs are its states, and the
  reference, which has no inputs), then the others in dependency order
  (controller, disturbance shaping), so one sweep gives the fixed point the
  generic loop converges to -- an algebraic loop is still refused;
* the 0/1 routing matrices are turned into index lists: a block's inputs are
  picked from one flat list of float signals, no matrix products;
* blocks marked ``scalar_io`` (all of this package's) get plain float lists
  and return tuples; any other block still receives and returns arrays.

The arithmetic on every signal is the same (the routing gains are 1), so the
trajectory equals that of the generic interconnect to round-off (a test
checks 1e-8).  A diagram the lean path cannot represent (routing gains other
than 1, summing junctions) silently keeps python-control's generic
evaluation.
"""

from __future__ import annotations

import control as ct
import numpy as np

from .._compat import LeanInterconnect, lean_interconnect
from ..model import as_arm_model
from ..model.reference import as_reference
from ..model.two_link import ArmParams, accel_terms

__all__ = [
    "arm_system",
    "reference_system",
    "acceleration_disturbance",
    "closed_loop",
    "connection_table",
    "LeanInterconnect",
    "lean_interconnect",
]



def _vec(name, n):
    return [f"{name}[{i}]" for i in range(n)]


def arm_system(params=None, name="arm", torque="tau", friction=False):
    """The full nonlinear arm of eq. 1 as a ``ct.NonlinearIOSystem``.

    =======  ===============================================
    states   ``q1, q2, dq1, dq2`` (rad, rad/s)
    inputs   ``tau[0..1]`` joint torque, ``d[0..1]`` disturbance (N m),
             with `friction` also ``f[0..1]`` (N m)
    outputs  ``q[0..1]``, ``dq[0..1]``
    =======  ===============================================

    Parameters
    ----------
    params : ArmParams, optional
        The true arm (default Table I).  Bound in a closure, so no
        controller parameter can override it.
    name : str
        System name.
    torque : str
        Name of the joint-torque input (``'u'`` behind an actuator block,
        see :mod:`manipctl.sim.effects`).
    friction : bool
        Add the inputs ``f[i]``, a friction torque summed with the others.

    Returns
    -------
    control.NonlinearIOSystem
    """
    params = as_arm_model(params, "params")
    n = params.n
    if friction:
        acceleration = params.acceleration

        def updfcn(t, x, u, _params):
            x = np.asarray(x, dtype=float)
            u = np.asarray(u, dtype=float)
            return np.concatenate([x[n:], acceleration(
                x[:n], x[n:], u[:n] + u[n:2 * n] + u[2 * n:])])
        scalar = False
    elif isinstance(params, ArmParams):
        k = params.lumped()

        def updfcn(t, x, u, _params):
            a1, a2 = accel_terms(k, x[0], x[1], x[2], x[3],
                                 u[0] + u[2], u[1] + u[3])
            return (x[2], x[3], a1, a2)
        scalar = True
    else:
        acceleration = params.acceleration

        def updfcn(t, x, u, _params):
            x = np.asarray(x, dtype=float)
            u = np.asarray(u, dtype=float)
            return np.concatenate(
                [x[n:], acceleration(x[:n], x[n:], u[:n] + u[n:])])
        scalar = False

    # No output function: the outputs are the states, so they do not depend
    # on the inputs (no feedthrough), which lets the lean interconnect
    # evaluate the loop in one pass.
    sys = ct.nlsys(updfcn, None,
                   states=[f"{s}{i + 1}" for s in ("q", "dq") for i in range(n)],
                   inputs=_vec(torque, n) + _vec("d", n)
                   + (_vec("f", n) if friction else []),
                   outputs=_vec("q", n) + _vec("dq", n), name=name)
    sys.scalar_io = scalar
    sys.arm_params = params
    return sys


def reference_system(reference=None, name="reference"):
    """A reference trajectory as a static, time-varying system.

    =======  ===============================================
    inputs   none
    outputs  ``qd[0..1]``, ``dqd[0..1]``, ``ddqd[0..1]``
    =======  ===============================================

    Parameters
    ----------
    reference : Reference, optional
        Default: eq. 22, :func:`~manipctl.model.reference.paper_reference`.
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
    """
    reference = as_reference(reference)
    evaluate = reference.evaluate
    n = len(evaluate(0.0)[0])

    def outfcn(t, x, u, _params):
        qd, dqd, ddqd = evaluate(t)
        return (*qd, *dqd, *ddqd)

    sys = ct.nlsys(None, outfcn, inputs=0,
                   outputs=_vec("qd", n) + _vec("dqd", n) + _vec("ddqd", n),
                   name=name)
    sys.scalar_io = True
    sys.reference = reference
    return sys


def acceleration_disturbance(params=None, name="disturbance"):
    """Shape a constant *acceleration* disturbance delta into a torque.

    Outputs ``d = D(q) delta`` so that ``delta = D(q)^-1 d`` of eq. 4 is
    exactly the constant input: with a perfect model the error then obeys
    the linear eq. 4 exactly (the exactness check of the linear analysis).

    =======  ===============================================
    inputs   ``delta[0..1]`` (rad/s^2), ``q[0..1]``
    outputs  ``d[0..1]`` (N m)
    =======  ===============================================

    Parameters
    ----------
    params : ArmParams, optional
        The true arm whose inertia scales delta (default Table I).
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
    """
    params = as_arm_model(params, "params")
    n = params.n
    mass = params.mass

    def outfcn(t, x, u, _params):
        u = np.asarray(u, dtype=float)
        return mass(u[n:]) @ u[:n]

    sys = ct.nlsys(None, outfcn, inputs=_vec("delta", n) + _vec("q", n),
                   outputs=_vec("d", n), name=name)
    return sys


def closed_loop(controller, arm=None, reference=None,
                disturbance="torque", name="closed_loop", actuator=None,
                friction=None):
    """Join reference, controller and arm with ``ct.interconnect``.

    Parameters
    ----------
    controller : control.NonlinearIOSystem
        A continuous-time controller from :mod:`manipctl.laws`.
    arm : ArmParams or control.NonlinearIOSystem, optional
        The true arm (default: Table I).
    reference : Reference, optional
        Default: eq. 22.
    disturbance : {'torque', 'acceleration'}
        ``'torque'``: the external inputs ``d[0..1]`` are the torque d of
        eq. 1.  ``'acceleration'``: the external inputs are ``delta[0..1]``
        and the arm receives ``D(q) delta`` (see
        :func:`acceleration_disturbance`).
    name : str
        System name.
    actuator : Actuator, optional
        Torque limits, rate limit and torque lag
        (:mod:`manipctl.sim.effects`): an ``actuator`` block (the limit)
        and an ``actuator_dynamics`` block (the rate-limited lag, a state
        per joint) between the controller's ``tau`` and the arm, whose
        input is then ``u``, the torque it receives.
    friction : Friction, optional
        Joint friction of the true arm: a ``friction`` block from ``dq`` to
        the arm's extra input ``f``.

    Returns
    -------
    LeanInterconnect
        A ``control.InterconnectedSystem`` (evaluated in one pass, see the
        module docstring).  Inputs ``d[0..1]`` (or ``delta[0..1]``); outputs
        ``q``, ``dq``, ``qd``, ``dqd``, ``tau`` (``u``, the torque the arm
        receives, behind an actuator); states: the arm's, the
        controller's, then the actuator's (with a rate limit or a lag).
    """
    if not isinstance(controller, ct.NonlinearIOSystem):
        raise TypeError(
            "controller must be a control.NonlinearIOSystem, got "
            f"{type(controller).__name__}")
    if not ct.isctime(controller, strict=False) or controller.dt not in (0, None):
        raise ValueError(
            "closed_loop needs a continuous-time controller; a sampled "
            "controller (discontinuous law with eps = 0) is simulated by "
            "manipctl.simulate's zero-order-hold loop")
    if disturbance not in ("torque", "acceleration"):
        raise ValueError(
            f"disturbance must be 'torque' or 'acceleration', got {disturbance!r}")
    effects = [e for e in (actuator, friction) if e is not None]
    if effects and isinstance(arm, ct.NonlinearIOSystem):
        raise ValueError("actuator and friction blocks need the arm as an arm "
                         "model (ArmParams, PlanarArm, ...), not a system")
    blocks = []
    if effects:
        from .effects import actuator_blocks, friction_system
        # the actuator's blocks in the diagram's order: the limit, then the
        # torque state (its states follow the controller's)
        blocks = actuator_blocks(actuator, as_arm_model(arm, "arm").n)
        plant = arm_system(arm, torque="u" if blocks else "tau",
                           friction=friction is not None)
    else:
        plant = arm if isinstance(arm, ct.NonlinearIOSystem) else arm_system(arm)
    ref = reference_system(reference)
    systems = [ref, plant, controller] + blocks
    n = plant.noutputs // 2
    if friction is not None:
        systems.append(friction_system(friction, n))
    if disturbance == "torque":
        inputs = _vec("d", n)
    else:
        arm_params = getattr(plant, "arm_params", None)
        if arm_params is None:
            raise ValueError(
                "disturbance='acceleration' needs the arm's inertia: give arm "
                "as an ArmParams (or a system from arm_system)")
        systems.append(acceleration_disturbance(arm_params))
        inputs = _vec("delta", n)
    applied = "u" if blocks else "tau"
    outputs = [f"{s}[{i}]" for s in ("q", "dq", "qd", "dqd", applied)
               for i in range(n)]
    sys = lean_interconnect(
        ct.interconnect(systems, inputs=inputs, outputs=outputs, name=name))
    sys.arm_params = getattr(plant, "arm_params", None)
    sys.reference = ref.reference
    return sys


def connection_table(sys, show_names=True):
    """Print the signal connections of a closed loop (python-control's table).

    Parameters
    ----------
    sys : control.InterconnectedSystem
        A closed loop from :func:`closed_loop`.
    show_names : bool
        Show the subsystem names (default True).

    Returns
    -------
    None
    """
    if not isinstance(sys, ct.InterconnectedSystem):
        raise TypeError(
            "connection_table needs an interconnected system (from "
            f"closed_loop), got {type(sys).__name__}")
    sys.connection_table(show_names=show_names)

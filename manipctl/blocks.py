"""The arm, the reference and the disturbance as python-control systems, and
the closed loop joined through named signals.

The block diagram in code reads like the one on paper::

    reference --qd,dqd,ddqd--> controller --tau--> arm --q,dq--+
                                  ^                 ^          |
                                  +------q,dq-------|----------+
                                          d (external input)

``ct.interconnect`` connects the blocks by matching signal names, so the
connection table (:func:`connection_table`) lists exactly these arrows.
"""

from __future__ import annotations

import control as ct

from .arm import ArmParams, accel_terms, mass_terms
from .reference import Reference, paper_reference

__all__ = [
    "arm_system",
    "reference_system",
    "acceleration_disturbance",
    "closed_loop",
    "connection_table",
]

_Q = ["q[0]", "q[1]"]
_DQ = ["dq[0]", "dq[1]"]


def arm_system(params=None, name="arm"):
    """The full nonlinear arm of eq. 1 as a ``ct.NonlinearIOSystem``.

    =======  ===============================================
    states   ``q1, q2, dq1, dq2`` (rad, rad/s)
    inputs   ``tau[0..1]`` joint torque, ``d[0..1]`` disturbance (N m)
    outputs  ``q[0..1]``, ``dq[0..1]``
    =======  ===============================================

    Parameters
    ----------
    params : ArmParams, optional
        The true arm (default Table I).  Bound in a closure, so no
        controller parameter can override it.
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
    """
    if params is None:
        params = ArmParams()
    if not isinstance(params, ArmParams):
        raise TypeError(
            f"params must be an ArmParams, got {type(params).__name__}")
    k = params.lumped()

    def updfcn(t, x, u, _params):
        a1, a2 = accel_terms(k, x[0], x[1], x[2], x[3],
                             u[0] + u[2], u[1] + u[3])
        return (x[2], x[3], a1, a2)

    def outfcn(t, x, u, _params):
        return x

    sys = ct.nlsys(updfcn, outfcn, states=["q1", "q2", "dq1", "dq2"],
                   inputs=["tau[0]", "tau[1]", "d[0]", "d[1]"],
                   outputs=_Q + _DQ, name=name)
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
        Default: eq. 22, :func:`~manipctl.reference.paper_reference`.
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
    """
    if reference is None:
        reference = paper_reference()
    if not isinstance(reference, Reference):
        raise TypeError(
            f"reference must be a Reference, got {type(reference).__name__}")
    evaluate = reference.evaluate

    def outfcn(t, x, u, _params):
        qd, dqd, ddqd = evaluate(t)
        return (*qd, *dqd, *ddqd)

    sys = ct.nlsys(None, outfcn, inputs=0,
                   outputs=["qd[0]", "qd[1]", "dqd[0]", "dqd[1]",
                            "ddqd[0]", "ddqd[1]"], name=name)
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
    k = (params or ArmParams()).lumped()

    def outfcn(t, x, u, _params):
        d11, d12, d22 = mass_terms(k, u[3])
        return (d11 * u[0] + d12 * u[1], d12 * u[0] + d22 * u[1])

    return ct.nlsys(None, outfcn, inputs=["delta[0]", "delta[1]"] + _Q,
                    outputs=["d[0]", "d[1]"], name=name)


def closed_loop(controller, arm=None, reference=None,
                disturbance="torque", name="closed_loop"):
    """Join reference, controller and arm with ``ct.interconnect``.

    Parameters
    ----------
    controller : control.NonlinearIOSystem
        A continuous-time controller from :mod:`manipctl.controllers`.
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

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``d[0..1]`` (or ``delta[0..1]``); outputs ``q``, ``dq``,
        ``qd``, ``dqd``, ``tau``; states: the arm's, then the controller's.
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
    plant = arm if isinstance(arm, ct.NonlinearIOSystem) else arm_system(arm)
    ref = reference_system(reference)
    systems = [ref, plant, controller]
    if disturbance == "torque":
        inputs = ["d[0]", "d[1]"]
    else:
        systems.append(acceleration_disturbance(plant.arm_params))
        inputs = ["delta[0]", "delta[1]"]
    outputs = (_Q + _DQ + ["qd[0]", "qd[1]", "dqd[0]", "dqd[1]",
                           "tau[0]", "tau[1]"])
    sys = ct.interconnect(systems, inputs=inputs, outputs=outputs,
                          name=name)
    sys.arm_params = plant.arm_params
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
    sys.connection_table(show_names=show_names)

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

from operator import itemgetter

import control as ct
import numpy as np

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
    params = as_arm_model(params, "params")
    n = params.n
    if isinstance(params, ArmParams):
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
                   inputs=_vec("tau", n) + _vec("d", n),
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
        Default: eq. 22, :func:`~manipctl.reference.paper_reference`.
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
    LeanInterconnect
        A ``control.InterconnectedSystem`` (evaluated in one pass, see the
        module docstring).  Inputs ``d[0..1]`` (or ``delta[0..1]``); outputs
        ``q``, ``dq``, ``qd``, ``dqd``, ``tau``; states: the arm's, then the
        controller's.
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
    n = plant.noutputs // 2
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
    outputs = [f"{s}[{i}]" for s in ("q", "dq", "qd", "dqd", "tau")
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


# ---------------------------------------------------------------------------
# The lean interconnect
# ---------------------------------------------------------------------------

def _getter(indices):
    """An itemgetter that always returns a tuple (also for 0 or 1 index)."""
    if len(indices) == 0:
        return lambda seq: ()
    if len(indices) == 1:
        i = indices[0]
        return lambda seq: (seq[i],)
    return itemgetter(*indices)


def _routing(matrix_rows, offset):
    """Source index of each row of a 0/1 routing matrix, or None.

    Returns None if a row has a gain other than 1 or more than one source;
    an empty row gets the index of the constant-zero slot (-1).
    """
    sources = []
    for row in matrix_rows:
        nz = np.flatnonzero(row)
        if nz.size == 0:
            sources.append(-1)
        elif nz.size == 1 and row[nz[0]] == 1:
            sources.append(int(nz[0]) + offset)
        else:
            return None
    return sources


class LeanInterconnect(ct.InterconnectedSystem):
    """An ``InterconnectedSystem`` evaluated in one pass over its blocks.

    Built from a python-control interconnect by :func:`lean_interconnect`;
    it has the same blocks, signals, parameters and connection table, and
    computes the same right-hand side and outputs as the generic
    implementation, without its repeated fixed-point sweeps, matrix products
    and per-block array allocations (see the module docstring).

    A block is evaluated before the blocks it feeds, except blocks whose
    outputs do not depend on their inputs: those with no output function
    (outputs = states), no inputs, or the attribute ``feedthrough = False``.
    Blocks with the attribute ``scalar_io = True`` receive ``x`` and ``u`` as
    lists of floats; the others receive arrays, as in python-control.
    """

    def _build_plan(self):
        """Precompute evaluation order and signal routing; None if impossible."""
        self._plan = None
        self._out_plan = None
        n_in, n_out = self.connect_map.shape
        ext = n_out                      # external inputs follow the outputs
        zero = n_out + self.ninputs      # constant 0.0 slot
        rows = np.hstack([self.connect_map, self.input_map])
        src = _routing(rows, 0)
        if src is None:
            return
        src = [zero if s < 0 else s for s in src]
        blocks = []
        owner = {}
        for i, sys in enumerate(self.syslist):
            xo, io, oo = (self.state_offset[i], self.input_offset[i],
                          self.output_offset[i])
            for j in range(oo, oo + sys.noutputs):
                owner[j] = i
            feed = (sys.outfcn is not None and sys.ninputs > 0
                    and getattr(sys, "feedthrough", True))
            blocks.append(dict(
                sys=sys, xs=xo, xe=xo + sys.nstates, os=oo,
                oe=oo + sys.noutputs, srcs=src[io:io + sys.ninputs],
                feed=bool(feed), scalar=bool(getattr(sys, "scalar_io", False))))
        # Order: no-feedthrough blocks first, then Kahn's topological sort
        # of the feedthrough blocks on the signals they exchange.
        order = [i for i, b in enumerate(blocks) if not b["feed"]]
        pending = [i for i, b in enumerate(blocks) if b["feed"]]
        done = set(order)
        while pending:
            ready = [i for i in pending
                     if all(owner.get(s, -1) in done or
                            owner.get(s, -1) == -1 or
                            not blocks[owner[s]]["feed"]
                            for s in blocks[i]["srcs"])]
            if not ready:
                return  # algebraic loop: keep the generic evaluation
            for i in ready:
                order.append(i)
                done.add(i)
                pending.remove(i)
        plan = []
        for i in order:
            b = blocks[i]
            sys = b["sys"]
            plan.append((sys, b["xs"], b["xe"], b["os"], b["oe"],
                         _getter(b["srcs"]), b["feed"], b["scalar"],
                         tuple([0.0] * sys.ninputs)))
        self._plan = plan
        self._n_buf = zero + 1
        self._ext = ext
        # Outputs: columns < n_out are block outputs, the others block inputs.
        out_src = _routing(self.output_map, 0)
        if out_src is not None:
            full = []
            for s in out_src:
                if s < 0:
                    full.append(zero)
                elif s < n_out:
                    full.append(s)
                else:
                    full.append(src[s - n_out])
            self._out_plan = _getter(full)

    def _signals(self, t, x, u):
        """Evaluate every block output once; return (signals, x, x as list)."""
        buf = [0.0] * self._n_buf
        ne = self.ninputs
        if ne:
            buf[self._ext:self._ext + ne] = np.asarray(u, float).reshape(-1).tolist()
        x = np.asarray(x, float).reshape(-1)
        xl = x.tolist()
        for (sys, xs, xe, os, oe, get, feed, scalar, zeros) in self._plan:
            ui = get(buf) if feed else zeros
            if sys.outfcn is None:
                y = xl[xs:xe]
            elif scalar:
                y = sys.outfcn(t, xl[xs:xe], ui, sys._current_params)
            else:
                y = np.asarray(sys.outfcn(t, x[xs:xe], np.array(ui),
                                          sys._current_params)
                               ).reshape(-1).tolist()
            buf[os:oe] = y
        return buf, x, xl

    def _rhs(self, t, x, u):
        if self._plan is None:
            return super()._rhs(t, x, u)
        buf, x, xl = self._signals(t, x, u)
        xdot = [0.0] * self.nstates
        for (sys, xs, xe, os, oe, get, feed, scalar, zeros) in self._plan:
            if xe == xs:
                continue
            if scalar:
                dx = sys.updfcn(t, xl[xs:xe], get(buf), sys._current_params)
            else:
                dx = np.asarray(sys.updfcn(t, x[xs:xe], np.array(get(buf)),
                                           sys._current_params)
                                ).reshape(-1).tolist()
            xdot[xs:xe] = dx
        return np.array(xdot)

    def _out(self, t, x, u):
        if self._plan is None or self._out_plan is None:
            return super()._out(t, x, u)
        buf = self._signals(t, x, u)[0]
        return np.array(self._out_plan(buf))


def lean_interconnect(sys):
    """Turn a python-control interconnect into a :class:`LeanInterconnect`.

    The object is converted in place (its class changes; blocks, signals,
    parameters and maps stay as python-control built them) and returned.

    Parameters
    ----------
    sys : control.InterconnectedSystem
        A continuous-time interconnect from ``ct.interconnect``.

    Returns
    -------
    LeanInterconnect
        The same object.  If its routing cannot be done in one pass (gains
        other than 1, summing junctions or an algebraic loop) it keeps
        python-control's generic evaluation.
    """
    if not isinstance(sys, ct.InterconnectedSystem):
        raise TypeError(
            "sys must be a control.InterconnectedSystem, got "
            f"{type(sys).__name__}")
    sys.__class__ = LeanInterconnect
    sys._build_plan()
    return sys

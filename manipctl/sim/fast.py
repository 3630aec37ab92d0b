"""The fast engine: the same closed loop, compiled with numba.

``simulate(..., engine='fast')`` and :func:`manipctl.batch.sweep` run here.
Nothing about the physics or the control laws is re-typed: the right-hand
side calls the plain-float kernels of :mod:`manipctl.arm` (``accel_terms``,
``mass_terms``, ...) and of :mod:`manipctl.controllers`
(``inverse_dynamics_law``, ``lyapunov_law``, ``discontinuous_law``, ...),
which numba compiles unchanged (``numba.extending.register_jitable``: the
Python functions stay what they are, compiled code calls their compiled
twins).  The references (:class:`~manipctl.reference.Sinusoid`,
:class:`~manipctl.reference.SetPoint`, :class:`~manipctl.reference.QuinticMove`)
are evaluated by a compiled kernel from their numeric parameters; any other
reference falls back to the block engine with a :class:`ManipctlWarning`.

The integrator is a compiled port of SciPy's ``RK45`` (Dormand-Prince 5(4)):
the same tableau, initial step selection, error norm (RMS of
``err / (atol + rtol max(|y|, |y_new|))``), step-size control and quartic
dense output at the output times, and the same terminal state-bound event.
It is *adaptive*: `rtol` and `atol` mean exactly what they mean for
``solve_ivp``, and the trajectory agrees with the block engine to round-off
amplified by the tolerance (tests check 1e-8 at tight tolerances).  The
exact discontinuous law (``eps = 0``) runs the same zero-order-hold loop as
the block engine, one adaptive integration per sample.

Work bounds are honoured: ``max_rhs_evals`` is counted inside the kernel,
and the kernel returns to Python every few thousand steps so that
``max_wall_time`` is checked; either raises
:class:`~manipctl.errors.SimulationError`, as does a step-size underflow.

Compiled code is cached on disk (``cache=True``), so only the very first run
on a machine pays the compile time (about 10-30 s); the cache is invalidated
when this module, :mod:`manipctl.arm` or :mod:`manipctl.controllers` change.
Without numba the same integrator runs as plain Python (slower, correct) and
a one-time warning says so.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import time as _time
import warnings

import numpy as np

from ..model import two_link as _arm
from ..laws import paper_kernels as _ctl
from ..model.two_link import accel_terms, mass_terms
from ..laws.paper_kernels import (discontinuous_law, inverse_dynamics_law,
                          lyapunov_estimate_rate, lyapunov_law)
from ._bounds import work_bound_advice
from ..model.reference import QuinticMove, SetPoint, Sinusoid

__all__ = [
    "run_fast",
    "HAVE_NUMBA",
    "supports",
    "scenario_arrays",
    "warmup",
]

try:  # pragma: no cover - exercised by the environment
    if os.environ.get("MANIPCTL_DISABLE_NUMBA"):
        raise ImportError("disabled by MANIPCTL_DISABLE_NUMBA")
    import numba
    from numba.extending import register_jitable
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

if HAVE_NUMBA:
    # Let compiled code call the package's scalar kernels: one source each.
    for _f in (_arm.mass_terms, _arm.coriolis_vector_terms,
               _arm.coriolis_apply_terms, _arm.gravity_terms,
               _arm.accel_terms, _arm.solve_mass_terms,
               _ctl._slotine_li_feedforward, _ctl.unit_vector,
               _ctl.inverse_dynamics_law, _ctl.lyapunov_law,
               _ctl.lyapunov_estimate_rate, _ctl.discontinuous_law):
        register_jitable(_f)
    prange = numba.prange
else:  # pragma: no cover
    prange = range


def _sources_hash():
    h = hashlib.sha256()
    for mod in (_arm, _ctl, sys.modules[__name__]):
        try:
            with open(mod.__file__, "rb") as fh:
                h.update(fh.read())
        except OSError:  # pragma: no cover
            h.update(mod.__name__.encode())
    return h.hexdigest()


_DEPS = _sources_hash()


def _jit(parallel=False, nogil=False, inline=False):
    """``numba.njit(cache=True)``, or the identity without numba."""
    def deco(fn):
        if not HAVE_NUMBA:
            return fn
        disp = numba.njit(cache=True, parallel=parallel, nogil=nogil,
                          error_model="numpy",
                          inline="always" if inline else "never")(fn)
        # numba invalidates a cached function only when its own file
        # changes; the kernels inline arm.py's and controllers.py's code, so
        # bind the cache to those files too (private API: best effort).
        try:
            cf = disp._cache._cache_file
            cf._source_stamp = (cf._source_stamp, _DEPS)
        except AttributeError:  # pragma: no cover
            pass
        return disp
    return deco


# ---------------------------------------------------------------------------
# Packed parameters of one run (a float row P and three integer codes)
# ---------------------------------------------------------------------------
#   P[0:5]   lumped constants of the controller's model
#   P[5:10]  lumped constants of the true arm
#   P[10:13] gains: (a) kd, kp, ki   (b) kd, ki, lam   (c) kd, lam, eps
#   P[14:16] disturbance (torque, or delta in acceleration mode)
#   P[16:24] reference parameters (see _reference_params)
#   P[24:28] held torque and disturbance of the sampled loop (scratch)
NP = 28
CTL_ID, CTL_LYAP, CTL_DISC, CTL_SAMPLED = 0, 1, 2, 3
REF_SINUSOID, REF_SETPOINT, REF_QUINTIC = 0, 1, 2

_CTL_CODE = {"inverse-dynamics": CTL_ID, "lyapunov": CTL_LYAP,
             "discontinuous": CTL_DISC}
_GAIN_ORDER = {"inverse-dynamics": ("kd", "kp", "ki"),
               "lyapunov": ("kd", "ki", "lam"),
               "discontinuous": ("kd", "lam", "eps")}

# Status codes of the kernels.
RUNNING, DONE, DIVERGED = 0, 1, 2
FAIL_STEP, FAIL_EVALS = -1, -2


def supports(reference):
    """Whether the compiled engine can evaluate `reference`.

    Parameters
    ----------
    reference : Reference
        A reference trajectory.

    Returns
    -------
    bool
        True for :class:`Sinusoid`, :class:`SetPoint` and
        :class:`QuinticMove` (exact classes, not subclasses that may
        override ``evaluate``).
    """
    return type(reference) in (Sinusoid, SetPoint, QuinticMove)


def _reference_params(reference):
    """Integer code and 8 numeric parameters of a supported reference."""
    if type(reference) is Sinusoid:
        return REF_SINUSOID, (*reference.amplitude, *reference.omega,
                              *reference.phase, *reference.offset)
    if type(reference) is SetPoint:
        return REF_SETPOINT, (*reference.target, 0, 0, 0, 0, 0, 0)
    if type(reference) is QuinticMove:
        return REF_QUINTIC, (*reference.start, *reference.end,
                             float(reference.duration), float(reference.t0),
                             0, 0)
    raise ValueError(f"unsupported reference {type(reference).__name__}")


def scenario_arrays(scenario):
    """Pack a :class:`~manipctl.simulate.Scenario` for the kernels.

    Parameters
    ----------
    scenario : Scenario
        A validated run (see :func:`manipctl.simulate.make_scenario`).

    Returns
    -------
    ctl, rk, dmode : int
        Controller code (3 = sampled discontinuous law), reference code,
        disturbance mode (0 torque, 1 acceleration).
    P : ndarray, shape (28,)
        Packed parameters (see the module source for the layout).
    """
    rk, rp = _reference_params(scenario.reference)
    P = np.zeros(NP)
    P[0:5] = scenario.model.lumped()
    P[5:10] = scenario.arm.lumped()
    P[10:13] = [scenario.gains[name]
                for name in _GAIN_ORDER[scenario.controller]]
    P[14:16] = scenario.disturbance
    P[16:24] = rp
    ctl = CTL_SAMPLED if scenario.sampled else _CTL_CODE[scenario.controller]
    dmode = 1 if scenario.disturbance_mode == "acceleration" else 0
    return ctl, rk, dmode, P


# ---------------------------------------------------------------------------
# Compiled kernels
# ---------------------------------------------------------------------------

@_jit(inline=True)
def _reference(rk, P, t):
    """``(qd1, qd2, dqd1, dqd2, ddqd1, ddqd2)`` of a packed reference."""
    if rk == 0:  # Sinusoid: offset + a sin(w t + phase)
        a1, a2, w1, w2 = P[16], P[17], P[18], P[19]
        s1 = math.sin(w1 * t + P[20])
        s2 = math.sin(w2 * t + P[21])
        c1 = math.cos(w1 * t + P[20])
        c2 = math.cos(w2 * t + P[21])
        return (P[22] + a1 * s1, P[23] + a2 * s2, a1 * w1 * c1, a2 * w2 * c2,
                -a1 * w1 * w1 * s1, -a2 * w2 * w2 * s2)
    if rk == 1:  # SetPoint
        return (P[16], P[17], 0.0, 0.0, 0.0, 0.0)
    # QuinticMove from (P16, P17) to (P18, P19), duration P20, start P21
    T = P[20]
    tau = min(max((t - P[21]) / T, 0.0), 1.0)
    s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    ds = 30 * tau**2 * (1 - tau) ** 2 / T
    dds = 60 * tau * (1 - tau) * (1 - 2 * tau) / T**2
    e1 = P[18] - P[16]
    e2 = P[19] - P[17]
    return (P[16] + e1 * s, P[17] + e2 * s, 0.0 + e1 * ds, 0.0 + e2 * ds,
            0.0 + e1 * dds, 0.0 + e2 * dds)


@_jit()
def _torque(ctl, rk, P, t, y):
    """Controller torque at (t, y): the law for ctl 0-2, the held value for 3."""
    if ctl == 3:
        return P[24], P[25]
    qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 = _reference(rk, P, t)
    km = P[0:5]
    if ctl == 0:
        return inverse_dynamics_law(km, P[10], P[11], P[12], y[0], y[1],
                                    y[2], y[3], qd1, qd2, dqd1, dqd2, ddqd1,
                                    ddqd2, y[4], y[5])
    if ctl == 1:
        return lyapunov_law(km, P[10], P[12], y[0], y[1], y[2], y[3], qd1,
                            qd2, dqd1, dqd2, ddqd1, ddqd2, y[4], y[5])
    return discontinuous_law(km, P[10], P[11], P[12], y[0], y[1], y[2], y[3],
                             qd1, qd2, dqd1, dqd2, ddqd1, ddqd2)


@_jit()
def _sampled_torque(rk, P, t, y):
    """The exact law (c) (eps = 0 in P) evaluated at a sample instant."""
    qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 = _reference(rk, P, t)
    return discontinuous_law(P[0:5], P[10], P[11], P[12], y[0], y[1], y[2],
                             y[3], qd1, qd2, dqd1, dqd2, ddqd1, ddqd2)


@_jit(inline=True)
def _rhs(ctl, rk, dmode, P, t, y, out):
    """Closed-loop right-hand side (arm, then controller states) into `out`."""
    q1, q2, dq1, dq2 = y[0], y[1], y[2], y[3]
    kt = P[5:10]
    if ctl == 3:  # sampled: torque and disturbance held
        f1 = P[24] + P[26]
        f2 = P[25] + P[27]
    else:
        qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 = _reference(rk, P, t)
        km = P[0:5]
        if ctl == 0:
            tau1, tau2 = inverse_dynamics_law(
                km, P[10], P[11], P[12], q1, q2, dq1, dq2, qd1, qd2, dqd1,
                dqd2, ddqd1, ddqd2, y[4], y[5])
            out[4] = qd1 - q1
            out[5] = qd2 - q2
        elif ctl == 1:
            tau1, tau2 = lyapunov_law(km, P[10], P[12], q1, q2, dq1, dq2,
                                      qd1, qd2, dqd1, dqd2, ddqd1, ddqd2,
                                      y[4], y[5])
            r1, r2 = lyapunov_estimate_rate(P[11], P[12], q1, q2, dq1, dq2,
                                            qd1, qd2, dqd1, dqd2)
            out[4] = r1
            out[5] = r2
        else:
            tau1, tau2 = discontinuous_law(km, P[10], P[11], P[12], q1, q2,
                                           dq1, dq2, qd1, qd2, dqd1, dqd2,
                                           ddqd1, ddqd2)
        if dmode == 1:
            d11, d12, d22 = mass_terms(kt, q2)
            f1 = tau1 + (d11 * P[14] + d12 * P[15])
            f2 = tau2 + (d12 * P[14] + d22 * P[15])
        else:
            f1 = tau1 + P[14]
            f2 = tau2 + P[15]
    a1, a2 = accel_terms(kt, q1, q2, dq1, dq2, f1, f2)
    out[0] = dq1
    out[1] = dq2
    out[2] = a1
    out[3] = a2


# Dormand-Prince 5(4) exactly as scipy.integrate.RK45.
_C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1])
_A = np.array([
    [0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
_E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200,
               -22 / 525, 1 / 40])
_P = np.array([
    [1, -8048581381 / 2820520608, 8663915743 / 2820520608,
     -12715105075 / 11282082432],
    [0, 0, 0, 0],
    [0, 131558114200 / 32700410799, -68118460800 / 10900136933,
     87487479700 / 32700410799],
    [0, -1754552775 / 470086768, 14199869525 / 1410260304,
     -10690763975 / 1880347072],
    [0, 127303824393 / 49829197408, -318862633887 / 49829197408,
     701980252875 / 199316789632],
    [0, -282668133 / 205662961, 2019193451 / 616988883,
     -1453857185 / 822651844],
    [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_EPS = np.finfo(float).eps


@_jit(inline=True)
def _rms(v, n):
    s = 0.0
    for i in range(n):
        s += v[i] * v[i]
    return math.sqrt(s / n)


@_jit(inline=True)
def _bound_gap(bound, y, n):
    """The state-bound event ``bound - max|y[:4]|`` (as the block engine's).

    Only the arm's states are bounded; the controller's follow them.
    """
    m = 0.0
    for i in range(min(n, 4)):
        a = abs(y[i])
        if a > m or a != a:
            m = a
    return bound - m


@_jit(inline=True)
def _dense(t, t_old, h, y_old, Q, n, out):
    """SciPy's quartic RK45 interpolant at `t` into `out`."""
    x = (t - t_old) / h
    p1 = x
    p2 = p1 * x
    p3 = p2 * x
    p4 = p3 * x
    for i in range(n):
        out[i] = y_old[i] + h * (Q[i, 0] * p1 + Q[i, 1] * p2 + Q[i, 2] * p3
                                 + Q[i, 3] * p4)


@_jit()
def _initial_step(ctl, rk, dmode, P, t0, y0, f0, t_bound, rtol, atol, n,
                  tmp, f1):
    """``scipy.integrate._ivp.common.select_initial_step`` (order 4)."""
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    for i in range(n):
        tmp[i] = y0[i] / (atol + abs(y0[i]) * rtol)
    d0 = _rms(tmp, n)
    for i in range(n):
        tmp[i] = f0[i] / (atol + abs(y0[i]) * rtol)
    d1 = _rms(tmp, n)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(n):
        tmp[i] = y0[i] + h0 * f0[i]
    _rhs(ctl, rk, dmode, P, t0 + h0, tmp, f1)
    for i in range(n):
        tmp[i] = (f1[i] - f0[i]) / (atol + abs(y0[i]) * rtol)
    d2 = _rms(tmp, n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1 / 5)
    return min(100 * h0, h1, interval)


@_jit()
def _integrate(ctl, rk, dmode, P, t0, t1, y, n, t_out, j0, j1, X, rtol,
               atol, bound, max_evals, nfev, max_steps, st, work, Q,
               end_dense):
    """RK45 from (t0, y) to t1 (or the state bound), like ``solve_ivp``.

    Fills ``X[:, j]`` for the output times ``t_out[j0:j1]`` (all in
    ``[t0, t1]``) by dense output.  Resumable: ``st`` carries
    ``[t, h_abs, g, t_event, j, status, nfev, initialised]`` between calls,
    so the caller can watch the clock every `max_steps` steps.  On return
    `y` is the state at ``st[0]`` (at the event for a diverged run); with
    `end_dense` the final state is the last step's interpolant at `t1`, as
    ``solve_ivp`` returns it when `t1` is an output time.  ``work`` holds
    11 rows of scratch (stages, f, ...), ``Q`` (n, 4) the interpolant.

    Returns
    -------
    status : int
        RUNNING (call again), DONE, DIVERGED, FAIL_STEP or FAIL_EVALS.
    """
    K = work[0:7]
    f = work[7]
    y_new = work[8]
    tmp = work[9]
    y_old = work[10]
    if st[7] == 0.0:  # initialise: f0, initial step, event value
        _rhs(ctl, rk, dmode, P, t0, y, f)
        h_abs = _initial_step(ctl, rk, dmode, P, t0, y, f, t1, rtol, atol,
                              n, tmp, y_new)
        nfev += 2
        st[0] = t0
        st[1] = h_abs
        st[2] = _bound_gap(bound, y, n)
        st[4] = j0
        st[7] = 1.0
    t = st[0]
    h_abs = st[1]
    g = st[2]
    j = int(st[4])
    steps = 0
    while t < t1:
        if steps >= max_steps:
            st[0] = t
            st[1] = h_abs
            st[2] = g
            st[4] = j
            st[6] = nfev
            return 0
        steps += 1
        min_step = 10 * abs(np.nextafter(t, np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                st[0] = t
                st[6] = nfev
                return -1
            if nfev > max_evals:
                st[0] = t
                st[6] = nfev
                return -2
            h = h_abs
            t_new = t + h
            if t_new - t1 > 0:
                t_new = t1
            h = t_new - t
            h_abs = abs(h)
            # stages
            for i in range(n):
                K[0, i] = f[i]
            for s in range(1, 6):
                for i in range(n):
                    acc = 0.0
                    for r in range(s):
                        acc += K[r, i] * _A[s, r]
                    tmp[i] = y[i] + acc * h
                _rhs(ctl, rk, dmode, P, t + _C[s] * h, tmp, K[s])
            for i in range(n):
                acc = 0.0
                for r in range(6):
                    acc += K[r, i] * _B[r]
                y_new[i] = y[i] + h * acc
            _rhs(ctl, rk, dmode, P, t + h, y_new, K[6])
            nfev += 6
            for i in range(n):
                acc = 0.0
                for r in range(7):
                    acc += K[r, i] * _E[r]
                scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                tmp[i] = acc * h / scale
            err = _rms(tmp, n)
            if err < 1:
                if err == 0:
                    factor = _MAX_FACTOR
                else:
                    factor = min(_MAX_FACTOR, _SAFETY * err ** -0.2)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                if err == err:
                    h_abs *= max(_MIN_FACTOR, _SAFETY * err ** -0.2)
                else:
                    h_abs *= _MIN_FACTOR
                rejected = True
        # accepted step [t, t_new]: dense output coefficients Q = K^T P
        for i in range(n):
            y_old[i] = y[i]
            for m in range(4):
                acc = 0.0
                for r in range(7):
                    acc += K[r, i] * _P[r, m]
                Q[i, m] = acc
        t_old = t
        t_end = t_new
        status = 0
        g_new = _bound_gap(bound, y_new, n)
        if (g <= 0 and g_new >= 0) or (g >= 0 and g_new <= 0):
            # bisect the event on the interpolant (brentq-like tolerance)
            a = t_old
            b = t_new
            ga = g
            for _ in range(200):
                if b - a <= 4 * _EPS * max(abs(a), abs(b)) + 4 * _EPS:
                    break
                mid = 0.5 * (a + b)
                _dense(mid, t_old, h, y_old, Q, n, tmp)
                gm = _bound_gap(bound, tmp, n)
                if (ga <= 0 and gm >= 0) or (ga >= 0 and gm <= 0):
                    b = mid
                else:
                    a = mid
                    ga = gm
            t_end = b
            status = 2
        while j < j1 and t_out[j] <= t_end:
            _dense(t_out[j], t_old, h, y_old, Q, n, tmp)
            for i in range(n):
                X[i, j] = tmp[i]
            j += 1
        if status == 2:
            _dense(t_end, t_old, h, y_old, Q, n, y)
            st[0] = t_end
            st[3] = t_end
            st[4] = j
            st[6] = nfev
            return 2
        if end_dense and t_new == t1:
            _dense(t1, t_old, h, y_old, Q, n, y)
        else:
            for i in range(n):
                y[i] = y_new[i]
        for i in range(n):
            f[i] = K[6, i]
        t = t_new
        g = g_new
    st[0] = t
    st[1] = h_abs
    st[2] = g
    st[4] = j
    st[6] = nfev
    return 1


@_jit()
def _run_continuous(ctl, rk, dmode, P, y, n, t_final, t_out, X, U, rtol,
                    atol, bound, max_evals, max_steps, st, work, Q):
    """Continuous closed loop on [0, t_final]; then the torque at outputs.

    ``X`` and ``U`` have ``t_out.size + 1`` columns: a diverged run ends
    with the state at the event time ``st[3]``.  On completion ``st[4]`` is
    the number of filled columns.
    """
    status = _integrate(ctl, rk, dmode, P, 0.0, t_final, y, n, t_out, 0,
                        t_out.size, X, rtol, atol, bound, max_evals,
                        int(st[6]), max_steps, st, work, Q, False)
    if status == 1 or status == 2:
        ncol = int(st[4])
        if status == 2:
            for i in range(n):
                X[i, ncol] = y[i]
            ncol += 1
            st[4] = ncol
        for j in range(ncol):
            tj = t_out[j] if j < t_out.size and (status == 1 or j < ncol - 1) \
                else st[3]
            u1, u2 = _torque(ctl, rk, P, tj, X[:, j])
            U[0, j] = u1
            U[1, j] = u2
    return status


@_jit()
def _run_sampled(rk, dmode, P, y, n, t_final, T, t_out, X, U, rtol, atol,
                 bound, max_evals, max_steps, st, work, Q, ist):
    """The zero-order-hold loop of the block engine's ``_run_sampled``.

    ``ist`` carries ``[k (next sample), j (next output), nfev, status]``
    between calls; ``st`` is scratch for :func:`_integrate` (``st[3]``:
    event time).  A diverged run ends with the state at the event time in
    column ``ist[1] - 1``.
    """
    n_samples = max(1, int(math.ceil(t_final / T - 1e-9)))
    nt = t_out.size
    k = ist[0]
    j = ist[1]
    nfev = ist[2]
    steps = 0
    while k < n_samples:
        if steps >= max_steps:
            ist[0] = k
            ist[1] = j
            ist[2] = nfev
            return 0
        tk = k * T
        t_next = min((k + 1) * T, t_final)
        u1, u2 = _sampled_torque(rk, P, tk, y)
        if dmode == 1:
            d11, d12, d22 = mass_terms(P[5:10], y[1])
            dn1 = d11 * P[14] + d12 * P[15]
            dn2 = d12 * P[14] + d22 * P[15]
        else:
            dn1 = P[14]
            dn2 = P[15]
        P[24] = u1
        P[25] = u2
        P[26] = dn1
        P[27] = dn2
        # outputs in [tk, t_next): those at tk take the state before the
        # step, the interior ones the dense output (like solve_ivp t_eval)
        ja = j
        while j < nt and t_out[j] < t_next - 1e-12:
            j += 1
        jb = j
        ji = ja
        while ji < jb and t_out[ji] <= tk + 1e-12:
            for i in range(n):
                X[i, ji] = y[i]
            ji += 1
        for i in range(8):
            st[i] = 0.0
        status = _integrate(3, rk, dmode, P, tk, t_next, y, n, t_out, ji, jb,
                            X, rtol, atol, bound, max_evals, nfev, 1 << 60,
                            st, work, Q, jb > ji)
        nfev = int(st[6])
        steps += 1
        if status < 0:
            ist[0] = k
            ist[1] = ja
            ist[2] = nfev
            return status
        if status == 2:
            # like the block engine: no interior output of this sample, then
            # the state at the event
            for i in range(n):
                X[i, ji] = y[i]
            for jx in range(ja, ji + 1):
                U[0, jx] = u1
                U[1, jx] = u2
            ist[0] = k
            ist[1] = ji + 1
            ist[2] = nfev
            ist[3] = 2
            return 2
        for jx in range(ja, jb):
            U[0, jx] = u1
            U[1, jx] = u2
        k += 1
    while j < nt:
        for i in range(n):
            X[i, j] = y[i]
        u1, u2 = _sampled_torque(rk, P, t_out[j], y)
        U[0, j] = u1
        U[1, j] = u2
        j += 1
    ist[0] = k
    ist[1] = j
    ist[2] = nfev
    ist[3] = 1
    return 1


@_jit()
def _sweep_one(r, ctl, rk, dmode, Pm, X0, t_final, T, t_out, rtol, atol,
               bound, max_evals, Xall, Uall, status, nfev, ncol, tev, qd, jw,
               M):
    """Run `r` of a sweep, then its metrics (see :func:`_sweep_kernel`)."""
    n = X0.shape[1]
    nt = t_out.size
    y = X0[r].copy()
    P = Pm[r].copy()
    st = np.zeros(8)
    work = np.zeros((11, n))
    Q = np.zeros((n, 4))
    X = Xall[r]
    U = Uall[r]
    c = ctl[r]
    if c == 3:
        ist = np.zeros(4, np.int64)
        s = _run_sampled(rk, dmode, P, y, n, t_final, T, t_out, X, U, rtol,
                         atol, bound, max_evals, 1 << 60, st, work, Q, ist)
        m = ist[1] if s > 0 else 0
        nfev[r] = ist[2]
    else:
        s = _run_continuous(c, rk, dmode, P, y, n, t_final, t_out, X, U,
                            rtol, atol, bound, max_evals, 1 << 60, st, work,
                            Q)
        m = int(st[4]) if s > 0 else 0
        nfev[r] = int(st[6])
    status[r] = s
    ncol[r] = m
    tev[r] = st[3] if s == 2 else np.nan
    # metrics over the valid grid columns (the event column excluded)
    mg = m - 1 if s == 2 else m
    for i in range(n):
        for j in range(m, nt + 1):
            X[i, j] = np.nan
    for i in range(2):
        for j in range(m, nt + 1):
            U[i, j] = np.nan
    for i in range(2):
        sq = 0.0
        peak = 0.0
        last = 0.0
        for j in range(mg):
            e = X[i, j] - qd[i, j]
            sq += e * e
            if abs(U[i, j]) > peak:
                peak = abs(U[i, j])
            if j >= jw and abs(e) > last:
                last = abs(e)
        if mg > 0:
            M[r, i] = X[i, mg - 1] - qd[i, mg - 1]
            M[r, 4 + i] = math.sqrt(sq / mg)
            M[r, 6 + i] = peak
        else:
            M[r, i] = np.nan
            M[r, 4 + i] = np.nan
            M[r, 6 + i] = np.nan
        M[r, 2 + i] = last if s == 1 else np.nan


@_jit(parallel=True)
def _sweep_kernel(ctl, rk, dmode, Pm, X0, t_final, T, t_out, rtol, atol,
                  bound, max_evals, Xall, Uall, status, nfev, ncol, tev, qd,
                  jw, M):
    """Many runs at once: numba ``prange`` over the rows of `Pm`.

    Run ``r`` uses controller code ``ctl[r]``, parameters ``Pm[r]`` and
    initial state ``X0[r]``, and fills ``Xall[r]``, ``Uall[r]``
    (``t_out.size + 1`` columns, NaN after the last valid one),
    ``status[r]``, ``nfev[r]``, ``ncol[r]`` (filled columns, the last one at
    the event time for a diverged run), ``tev[r]`` (event time) and the
    metrics ``M[r]`` = final error (2), max error from output ``jw`` on
    (2), RMS error (2) and peak torque (2), with ``qd`` the reference on the
    output grid.
    """
    for r in prange(Pm.shape[0]):
        _sweep_one(r, ctl, rk, dmode, Pm, X0, t_final, T, t_out, rtol, atol,
                   bound, max_evals, Xall, Uall, status, nfev, ncol, tev, qd,
                   jw, M)


@_jit(nogil=True)
def _sweep_serial(ctl, rk, dmode, Pm, X0, t_final, T, t_out, rtol, atol,
                  bound, max_evals, Xall, Uall, status, nfev, ncol, tev, qd,
                  jw, M):
    """As :func:`_sweep_kernel`, one thread, GIL released (for executors)."""
    for r in range(Pm.shape[0]):
        _sweep_one(r, ctl, rk, dmode, Pm, X0, t_final, T, t_out, rtol, atol,
                   bound, max_evals, Xall, Uall, status, nfev, ncol, tev, qd,
                   jw, M)


# ---------------------------------------------------------------------------
# Python side
# ---------------------------------------------------------------------------

_fallback_warned = False


def _note_fallback():
    global _fallback_warned
    if not HAVE_NUMBA and not _fallback_warned:
        from ..errors import ManipctlWarning
        warnings.warn(
            "numba is not installed: the fast engine runs its integrator as "
            "plain Python (correct, but much slower). Install the 'fast' "
            "extra (pip install manipctl[fast]) for the compiled engine.",
            ManipctlWarning, stacklevel=3)
        _fallback_warned = True


def _simulate_module():
    return sys.modules["manipctl.sim.engine"]


def _chunk_steps():
    return 20000 if HAVE_NUMBA else 500


def solve_packed(ctl, rk, dmode, P, x0, t_final, sample_time, t_out, rtol,
                 atol, state_bound, max_rhs_evals, max_wall_time,
                 label="closed loop", advice="raise the bound or loosen "
                 "rtol/atol"):
    """Run the compiled loop for one packed scenario.

    Parameters
    ----------
    ctl, rk, dmode : int
        Codes from :func:`scenario_arrays`.
    P : ndarray, shape (28,)
        Packed parameters (modified: the sampled loop keeps its held torque
        in it).
    x0 : ndarray, shape (n,)
        Initial state (arm, then controller states).
    t_final : float
        Final time in s.
    sample_time : float
        Sampling period of the sampled loop (ignored otherwise).
    t_out : ndarray, shape (N,)
        Output times.
    rtol, atol : float
        Tolerances, with ``solve_ivp``'s meaning.
    state_bound : float
        Divergence bound on every state's magnitude.
    max_rhs_evals : int
        Work bound on right-hand-side evaluations.
    max_wall_time : float
        Work bound in seconds.
    label : str
        Name used in error messages.
    advice : str
        What to try, appended to a work-bound error.

    Returns
    -------
    t : ndarray, shape (M,)
        Output times (ending at the event time if diverged).
    x : ndarray, shape (n, M)
    u : ndarray, shape (2, M)
    nfev : int
    diverged_time : float or None

    Raises
    ------
    SimulationError
        On a work bound or a step-size underflow.
    """
    _note_fallback()
    S = _simulate_module()
    n = x0.size
    nt = t_out.size
    y = np.array(x0, dtype=float)
    X = np.full((n, nt + 1), np.nan)
    U = np.full((2, nt + 1), np.nan)
    st = np.zeros(8)
    work = np.zeros((11, n))
    Q = np.zeros((n, 4))
    ist = np.zeros(4, np.int64)
    t_out = np.ascontiguousarray(t_out, dtype=float)
    chunk = _chunk_steps()
    start = _time.perf_counter()
    while True:
        if ctl == CTL_SAMPLED:
            status = _run_sampled(rk, dmode, P, y, n, float(t_final),
                                  float(sample_time), t_out, X, U, rtol,
                                  atol, state_bound, max_rhs_evals,
                                  max(1, chunk // 8), st, work, Q, ist)
            nfev = int(ist[2])
        else:
            status = _run_continuous(ctl, rk, dmode, P, y, n, float(t_final),
                                     t_out, X, U, rtol, atol, state_bound,
                                     max_rhs_evals, chunk, st, work, Q)
            nfev = int(st[6])
        if status != RUNNING:
            break
        if _time.perf_counter() - start > max_wall_time:
            raise S.SimulationError(
                f"{label} simulation stopped after {max_wall_time:g} s of "
                f"wall time (max_wall_time): {advice}")
    if status == FAIL_EVALS:
        raise S.SimulationError(
            f"{label} simulation stopped after {max_rhs_evals} "
            f"right-hand-side evaluations (max_rhs_evals): {advice}")
    if status == FAIL_STEP:
        raise S.SimulationError(
            f"{label} simulation failed at t = {st[0]:.6g} s: Required step "
            "size is less than spacing between numbers.")
    ncol = int(ist[1]) if ctl == CTL_SAMPLED else int(st[4])
    diverged_time = None
    if status == DIVERGED:
        diverged_time = float(st[3])
        t = np.append(t_out[:ncol - 1], diverged_time)
    else:
        t = t_out[:ncol].copy()
    return t, X[:, :ncol].copy(), U[:, :ncol].copy(), nfev, diverged_time


def run_fast(scenario):
    """Simulate a :class:`~manipctl.simulate.Scenario` with the compiled engine.

    Parameters
    ----------
    scenario : Scenario
        A validated run (from :func:`manipctl.simulate.make_scenario`).

    Returns
    -------
    SimulationResult
        Engine ``'fast'`` (``'fast-sampled'`` for the exact discontinuous
        law), or the block engine's result, with a warning, for a reference
        the compiled engine cannot evaluate.

    Raises
    ------
    SimulationError
        On a work bound or a solver failure.

    Warns
    -----
    ManipctlWarning
        For an unsupported reference (block engine used instead), a
        `method` other than RK45 (the fast engine always uses its compiled
        RK45), or, once, when numba is missing.
    """
    S = _simulate_module()
    if not supports(scenario.reference):
        warnings.warn(
            f"the fast engine cannot evaluate a "
            f"{type(scenario.reference).__name__} reference (supported: "
            "Sinusoid, SetPoint, QuinticMove); using the block engine",
            S.ManipctlWarning, stacklevel=3)
        if scenario.sampled:
            from .zoh import run_sampled
            return run_sampled(scenario)
        return S._run_block(scenario)
    if scenario.method != "RK45":
        warnings.warn(
            f"the fast engine integrates with its compiled RK45; "
            f"method={scenario.method!r} is ignored", S.ManipctlWarning,
            stacklevel=3)
    ctl, rk, dmode, P = scenario_arrays(scenario)
    t, x, u, nfev, diverged_time = solve_packed(
        ctl, rk, dmode, P, scenario.x0, scenario.t_final,
        scenario.sample_time, scenario.t_eval, scenario.rtol, scenario.atol,
        scenario.state_bound, scenario.max_rhs_evals, scenario.max_wall_time,
        label=scenario.controller, advice=work_bound_advice(scenario))
    engine = "fast-sampled" if ctl == CTL_SAMPLED else "fast"
    if diverged_time is not None:
        message = "A termination event occurred."
    elif ctl == CTL_SAMPLED:
        message = "zero-order hold"
    else:
        message = "The solver successfully reached the end of the integration interval."
    return S.package_result(scenario, t, x, u, nfev, engine, diverged_time,
                            message)


def warmup():
    """Compile (or load from the on-disk cache) every kernel now.

    Useful at the top of a notebook; the first ever call compiles for about
    10-30 s, later sessions load the cache in well under a second.

    Returns
    -------
    float
        Seconds spent.
    """
    start = _time.perf_counter()
    S = _simulate_module()
    for controller, gains in (("inverse-dynamics", None), ("lyapunov", None),
                              ("discontinuous", {"eps": 0.05}),
                              ("discontinuous", None)):
        S.simulate(controller, gains, t_final=0.01, engine="fast")
    from .batch import sweep
    sweep("inverse-dynamics", gains={"kp": [21.0]}, t_final=0.01,
          progress=False)
    return _time.perf_counter() - start

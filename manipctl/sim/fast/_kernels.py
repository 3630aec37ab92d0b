"""Law-independent compiled pieces of the fast engine.

The RK45 tableau (Dormand-Prince 5(4), exactly as ``scipy.integrate.RK45``),
the reference kernel, the error norm, the state-bound event and the dense
output.  The generated per-law modules (see :mod:`._codegen`) import them.
"""

from __future__ import annotations

import math

import numpy as np

from ...model.reference import KERNELS as _reference_kernels
from ...model.reference import quintic_terms, sinusoid_terms

# numba itself, the engine's jit and the intrinsics over numba's lowering
# API: the one adapter (re-exported here for the generated modules)
from ._numba_compat import HAVE_NUMBA, jit, numba, readonly, unowned

prange = numba.prange if HAVE_NUMBA else range


# Reference codes (references are physics, not laws: a closed set of classes
# with numeric parameters); status codes of the kernels.
REF_SINUSOID, REF_SETPOINT, REF_QUINTIC = 0, 1, 2
RUNNING, DONE, DIVERGED, FAIL_STEP, FAIL_EVALS = 0, 1, 2, -1, -2

#: A law's compiled evaluation returns ``nu * LENGTHS + nr + 1``: the
#: lengths of its torque (nu) and rate (nr, -1 if not evaluated), which the
#: engine checks once (see ``_template._probe``).
LENGTHS = 1 << 20


if HAVE_NUMBA:  # the model's formulas, compiled where they are called
    from numba.extending import register_jitable as _register_jitable
    for _f in _reference_kernels:
        _register_jitable(inline="always")(_f)


@jit(cache=False)
def reference(rk, P, r0, n, t, qd, dqd, ddqd):
    """Reference, velocity and acceleration at `t` into `qd`, `dqd`, `ddqd`.

    Parameters (packed from ``P[r0:]``): a sinusoid has amplitude, omega,
    phase and offset (n each); a set point its target (n); a quintic move
    its start (n), end (n), duration and start time.  The formulas are the
    model's (:func:`~manipctl.model.reference.sinusoid_terms`,
    :func:`~manipctl.model.reference.quintic_terms`), compiled.
    """
    if rk == REF_SINUSOID:
        for i in range(n):
            qd[i], dqd[i], ddqd[i] = sinusoid_terms(
                P[r0 + i], P[r0 + n + i], P[r0 + 2 * n + i],
                P[r0 + 3 * n + i], t)
    elif rk == REF_SETPOINT:
        for i in range(n):
            qd[i], dqd[i], ddqd[i] = P[r0 + i], 0.0, 0.0
    else:
        for i in range(n):
            qd[i], dqd[i], ddqd[i] = quintic_terms(
                P[r0 + i], P[r0 + n + i], P[r0 + 2 * n], P[r0 + 2 * n + 1], t)


# Dormand-Prince 5(4) exactly as scipy.integrate.RK45.
C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1])
A = np.array([
    [0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]])
B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
E = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200,
              -22 / 525, 1 / 40])
PD = np.array([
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
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
EPS = float(np.finfo(float).eps)


@jit()
def rms(v, n):
    """RMS of ``v[:n]``."""
    s = 0.0
    for i in range(n):
        s += v[i] * v[i]
    return math.sqrt(s / n)


@jit()
def bound_gap(bound, y, na):
    """The state-bound event ``bound - max|y[:na]|`` (the arm's states only)."""
    m = 0.0
    for i in range(na):
        a = abs(y[i])
        if a > m or a != a:
            m = a
    return bound - m


@jit()
def dense(t, t_old, h, y_old, Q, n, out):
    """SciPy's quartic RK45 interpolant at `t` into `out`."""
    x = (t - t_old) / h
    x2 = x * x
    x3 = x2 * x
    x4 = x3 * x
    for i in range(n):
        out[i] = y_old[i] + h * (Q[i, 0] * x + Q[i, 1] * x2 + Q[i, 2] * x3
                                 + Q[i, 3] * x4)


@jit(cache=False)
def no_rate(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    """The rate function of a law without states: nothing."""
    return np.empty(0)

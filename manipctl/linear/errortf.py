"""Eq. 6 as python-control objects: the error dynamics of controller (a).

With a perfect model, the inverse-dynamics law with integral action (eq. 2-3)
turns the arm into the decoupled linear error dynamics of eq. 4,

.. math::

    \\ddot{\\tilde q} + K_D \\dot{\\tilde q} + K_P \\tilde q
    + K_I \\int_0^t \\tilde q\\, ds = \\delta, \\qquad
    \\delta = D(q)^{-1} d,

and, per joint with ``K = k I`` (eq. 5), the transfer function of eq. 6,

.. math::

    E_i(s) = \\frac{s}{s^3 + k_d s^2 + k_p s + k_i}\\, \\Delta_i(s).

This module builds that transfer function (SISO and the 2x2 MIMO diagonal),
a third-order state-space realization of eq. 4, the poles and a damping
table, the step response to a step in delta with its peak and settling time,
the frequency response, and a final-value helper that applies the final value
theorem (eq. 7) only when it is valid.
"""

from __future__ import annotations

import cmath
import dataclasses
import math
import warnings
from fractions import Fraction
from numbers import Real

import control as ct
import numpy as np

from ..laws.inverse_dynamics import inverse_dynamics as _LAW_A

__all__ = [
    "PAPER_GAINS",
    "FinalValue",
    "DampingRow",
    "error_polynomial",
    "error_tf",
    "error_tf_mimo",
    "error_ss",
    "error_poles",
    "hurwitz_stable",
    "damping_table",
    "format_damping_table",
    "error_step_response",
    "error_step_info",
    "STEP_GRID_MAX",
    "error_frequency_response",
    "final_value",
    "error_final_value",
    "analyze_error_tf",
    "bode_figure",
]

#: The paper's gains for controller (a) (section 4): poles (s+1)^2 (s+10).
PAPER_GAINS = {"kd": 12.0, "kp": 21.0, "ki": 10.0}


def _gain(name, value, limit=None):
    from .._validate import real_number
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"gain {name} must be a real number, got {value!r}")
    value = real_number(f"gain {name}", value)  # huge ints: ValueError
    if not math.isfinite(value):
        raise ValueError(f"gain {name} must be finite, got {value}")
    if limit is not None and abs(value) > limit:
        raise ValueError(f"gain {name} = {value:g} is too large: at most "
                         f"{limit:g} in magnitude")
    return value


def _gains(kd, kp, ki):
    # The laws' limit (manipctl.laws.base.GAIN_LIMIT): beyond it products
    # of gains overflow and the cubic is numerically meaningless.
    from ..laws.base import GAIN_LIMIT
    return (_gain("kd", kd, GAIN_LIMIT), _gain("kp", kp, GAIN_LIMIT),
            _gain("ki", ki, GAIN_LIMIT))


def _exact(x):
    """The decimal the user typed, as an exact rational (``Fraction(repr(x))``).

    The convention of :mod:`manipctl.design.routh`: ``0.1`` is 1/10, not the
    binary double nearest to it.
    """
    return Fraction(repr(float(x)))


def _n_joints(n):
    """`n` checked as a number of joints: an integer from 1 to the
    package's joint limit (unbounded, ``n = 10**6`` built a 10^12-entry
    transfer matrix until memory ran out)."""
    from numbers import Integral

    from ..model.reference import MAX_JOINTS
    if isinstance(n, bool) or not isinstance(n, Integral) \
            or not 1 <= n <= MAX_JOINTS:
        raise ValueError(f"n must be an integer from 1 to {MAX_JOINTS} "
                         f"(joints), got {n!r:.40}")
    return int(n)


def _eq6(kd, kp, ki):
    """Eq. 6's numerator and denominator, as law (a) declares them.

    The one source of the coefficients is the law's declaration
    (:mod:`manipctl.laws.inverse_dynamics`); here they are evaluated at any
    finite gains (zero or negative ones included, for analysis), not only
    at the positive gains a run accepts.
    """
    kd, kp, ki = _gains(kd, kp, ki)
    num, den = _LAW_A.linear.coefficients(_LAW_A.Gains(kd=kd, kp=kp, ki=ki))
    return np.array(num[0][0], dtype=float), np.array(den[0][0], dtype=float)


def error_polynomial(kd=12.0, kp=21.0, ki=10.0):
    """Characteristic polynomial ``s^3 + kd s^2 + kp s + ki`` of eq. 4 / eq. 6.

    Parameters
    ----------
    kd, kp, ki : float
        Derivative, proportional and integral gains (``K = k I``, eq. 5).

    Returns
    -------
    ndarray, shape (4,)
        Coefficients, highest power first: ``[1, kd, kp, ki]``.

    Notes
    -----
    It is the denominator of eq. 6 and the characteristic polynomial of the
    third-order realization :func:`error_ss`.  The paper's gains give
    ``(s + 1)^2 (s + 10) = s^3 + 12 s^2 + 21 s + 10``.

    Examples
    --------
    >>> from manipctl.linear import error_polynomial
    >>> error_polynomial(12, 21, 10).tolist()
    [1.0, 12.0, 21.0, 10.0]
    """
    return _eq6(kd, kp, ki)[1]


def error_tf(kd=12.0, kp=21.0, ki=10.0):
    """Eq. 6 for one joint: ``E(s) / Delta(s) = s / (s^3 + kd s^2 + kp s + ki)``.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).

    Returns
    -------
    control.TransferFunction
        SISO, input ``delta``, output ``e``.  The factor ``s`` is kept in the
        numerator and never cancelled against the denominator, so ``ki = 0``
        still shows its pole at the origin.

    Notes
    -----
    Derived from eq. 4 with zero initial conditions: ``(s^2 + kd s + kp +
    ki/s) E = Delta``.  The zero at ``s = 0`` is the integral action: a
    constant delta gives zero steady error (eq. 7).

    Examples
    --------
    >>> from manipctl.linear import error_tf
    >>> G = error_tf()
    >>> round(float(abs(G(1j))), 4)
    0.0498
    """
    num, den = _eq6(kd, kp, ki)
    return ct.tf(num, den, inputs="delta", outputs="e", name="eq6")


def error_tf_mimo(kd=12.0, kp=21.0, ki=10.0, n=2):
    """Eq. 6 for all joints: the ``n x n`` diagonal transfer matrix.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).
    n : int
        Number of joints (default 2).

    Returns
    -------
    control.TransferFunction
        MIMO, inputs ``delta[0..n-1]``, outputs ``e[0..n-1]``; off-diagonal
        entries are zero (eq. 5 decouples the joints).

    Notes
    -----
    python-control without Slycot cannot convert a MIMO transfer function to
    state space; use :func:`error_ss` (the same system, realised directly)
    for time responses.

    Examples
    --------
    >>> from manipctl.linear import error_tf_mimo
    >>> error_tf_mimo().ninputs
    2
    """
    n = _n_joints(n)
    one, den = (c.tolist() for c in _eq6(kd, kp, ki))
    num = [[one if i == j else [0.0] for j in range(n)]
           for i in range(n)]
    dens = [[den if i == j else [1.0] for j in range(n)] for i in range(n)]
    return ct.tf(num, dens, inputs=[f"delta[{i}]" for i in range(n)],
                 outputs=[f"e[{i}]" for i in range(n)], name="eq6_mimo")


def error_ss(kd=12.0, kp=21.0, ki=10.0, n=2):
    """Third-order-per-joint state-space realization of eq. 4.

    States per joint ``i``: ``w[i] = integral of e_i``, ``e[i]``, ``de[i]``:

    .. math::

        \\dot w = e, \\quad \\dot e = \\dot e, \\quad
        \\ddot e = -k_i w - k_p e - k_d \\dot e + \\delta.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).
    n : int
        Number of joints (default 2; ``n = 1`` gives a SISO system).

    Returns
    -------
    control.StateSpace
        Inputs ``delta[i]``, outputs ``e[i]``, states ``w[i], e[i], de[i]``
        (joint-major order).

    Notes
    -----
    The integrator state of controller (a) is ``z = -w`` (``z' = q_d - q``),
    so a simulation with ``z(0) = 0`` starts this model at ``w(0) = 0``.  Use
    it with :func:`control.initial_response` or
    :func:`control.forced_response` for nonzero initial errors.

    Examples
    --------
    >>> from manipctl.linear import error_ss
    >>> error_ss().nstates
    6
    """
    kd, kp, ki = _gains(kd, kp, ki)
    n = _n_joints(n)
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-ki, -kp, -kd]])
    b = np.array([[0.0], [0.0], [1.0]])
    c = np.array([[0.0, 1.0, 0.0]])
    A = np.kron(np.eye(n), a)
    B = np.kron(np.eye(n), b)
    C = np.kron(np.eye(n), c)
    D = np.zeros((n, n))
    states = [f"{s}[{i}]" for i in range(n) for s in ("w", "e", "de")]
    if n == 1:
        return ct.ss(A, B, C, D, inputs="delta", outputs="e",
                     states=["w", "e", "de"], name="eq4")
    return ct.ss(A, B, C, D, inputs=[f"delta[{i}]" for i in range(n)],
                 outputs=[f"e[{i}]" for i in range(n)], states=states,
                 name="eq4")


def error_poles(kd=12.0, kp=21.0, ki=10.0):
    """Poles of eq. 6: the roots of ``s^3 + kd s^2 + kp s + ki``.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).

    Returns
    -------
    ndarray of complex, shape (3,)
        Sorted by real part, then imaginary part.

    Notes
    -----
    A repeated root is ill-conditioned: ``numpy.roots`` returns the paper's
    double pole at -1 as ``-1 +- 7e-9j`` (an error of order ``sqrt(eps)``).
    A cluster of ``m`` roots closer than ``1e-4`` (relative) is therefore
    polished: a root of multiplicity ``m`` of ``p`` is a simple root of the
    derivative ``p^(m-1)`` (``3 (s + 1)(s + 7)`` here), which is accepted
    only if ``p`` vanishes there to rounding.  Compare polynomials
    (:func:`error_polynomial`) when exactness matters.

    Examples
    --------
    >>> from manipctl.linear import error_poles
    >>> [round(float(p.real), 6) for p in error_poles(12, 21, 10)]
    [-10.0, -1.0, -1.0]
    """
    poly = error_polynomial(kd, kp, ki)
    roots = _polish_multiple_roots(poly, np.roots(poly).astype(complex))
    return np.array(sorted(roots, key=lambda p: (p.real, p.imag)))


def _polish_multiple_roots(poly, roots, cluster_tol=1e-4):
    """Replace a cluster of ``m`` nearly equal roots by one root of p^(m-1).

    A root of multiplicity ``m`` of ``p`` is a *simple* (well-conditioned)
    root of the derivative ``p^(m-1)``; it is accepted only if ``p`` vanishes
    there to rounding.
    """
    roots = list(roots)
    out, used = [], [False] * len(roots)
    scale = np.sum(np.abs(poly))
    for i, r in enumerate(roots):
        if used[i]:
            continue
        tol = cluster_tol * max(1.0, abs(r))
        members = [j for j in range(len(roots))
                   if not used[j] and abs(roots[j] - r) < tol]
        for j in members:
            used[j] = True
        m = len(members)
        if m > 1:
            centre = np.mean([roots[j] for j in members])
            deriv = np.polyder(poly, m - 1)
            cands = np.roots(deriv).astype(complex) if deriv.size > 1 \
                else np.array([centre])
            best = complex(cands[np.argmin(np.abs(cands - centre))])
            if abs(best.imag) < tol:
                best = complex(best.real, 0.0)
            mag = max(1.0, abs(best)) ** (len(poly) - 1)
            if abs(np.polyval(poly, best)) <= 1e-12 * scale * mag:
                out += [best] * m
                continue
        out += [roots[j] for j in members]
    return np.array(out, dtype=complex)


def hurwitz_stable(kd=12.0, kp=21.0, ki=10.0):
    """Routh-Hurwitz test of ``s^3 + kd s^2 + kp s + ki``, exact in the gains.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).

    Returns
    -------
    stable : bool
        True iff every root lies in the open left half-plane.
    reason : str
        The Routh condition that holds or fails, e.g. ``"kd*kp = 12 <= ki =
        20"``; on the boundary ``kd*kp = ki`` it says "marginal".

    Raises
    ------
    ValueError
        If a gain is not finite or exceeds
        :data:`manipctl.laws.base.GAIN_LIMIT` in magnitude.

    Notes
    -----
    For a monic cubic the conditions are ``kd > 0``, ``ki > 0`` and
    ``kd kp > ki`` (which together imply ``kp > 0``).  On the boundary
    ``kd kp = ki`` two poles sit on the imaginary axis at
    ``+- j sqrt(kp)``; with ``ki = 0`` one pole sits at the origin.

    The decision is :func:`manipctl.design.routh.routh_verdict`'s, the
    one exact verdict that ``manipctl routh``, the divergence hint and
    sweeps use too: each gain is read as the decimal it prints as,
    ``Fraction(repr(x))``,
    so ``hurwitz_stable(3, 0.1, 0.3)`` is marginal (``3 * 1/10 = 3/10``)
    although ``3 * 0.1 > 0.3`` in binary floating point.

    Examples
    --------
    >>> from manipctl.linear import hurwitz_stable
    >>> hurwitz_stable(12, 21, 10)[0]
    True
    >>> hurwitz_stable(1, 1, 2)
    (False, 'kd*kp = 1 <= ki = 2')
    >>> hurwitz_stable(3, 0.1, 0.3)[0]
    False
    """
    return _routh(kd, kp, ki)[:2]


def _routh(kd, kp, ki):
    """``(stable, reason, marginal)``: :func:`hurwitz_stable` plus a flag
    for a marginal verdict (simple imaginary-axis poles: ``kd kp = ki``,
    poles ``+- j sqrt(kp)``, or ``ki = 0``, a pole at the origin).

    The verdict is :func:`manipctl.design.routh.routh_verdict`'s, the one
    every caller uses; the reason names the cubic's condition that fails.
    """
    from ..design.routh import routh_verdict
    kd, kp, ki = _gains(kd, kp, ki)
    verdict = routh_verdict([1.0, kd, kp, ki])
    stable, marginal = verdict == "stable", verdict == "marginal"
    xd, xp, xi = _exact(kd), _exact(kp), _exact(ki)
    prod = xd * xp
    if stable:
        return (True, f"kd = {kd:.12g} > 0, ki = {ki:.12g} > 0, kd*kp = "
                f"{float(prod):.12g} > ki", False)
    if xd <= 0:
        why = f"kd = {kd:.12g} <= 0"
    elif xi <= 0:
        why = f"ki = {ki:.12g} <= 0"
    elif prod == xi:
        why = (f"kd*kp = {float(prod):.12g} = ki exactly: marginal, two "
               f"poles on the imaginary axis at +-j sqrt(kp) = "
               f"+-{math.sqrt(kp):.6g}j")
    else:
        why = f"kd*kp = {float(prod):.12g} <= ki = {ki:.12g}"
    return False, why, marginal


@dataclasses.dataclass(frozen=True)
class DampingRow:
    """One pole with its natural frequency and damping ratio.

    Attributes
    ----------
    pole : complex
        The pole.
    wn : float
        Natural frequency ``|p|`` in rad/s.
    zeta : float
        Damping ratio ``-Re(p) / |p|`` (1 for a stable real pole, negative
        for an unstable one).
    """

    pole: complex
    wn: float
    zeta: float

    def as_dict(self):
        """Return the row as JSON-ready floats.

        Returns
        -------
        dict
            ``{"pole": [re, im], "wn": wn, "zeta": zeta}`` (``zeta`` None
            for a pole at the origin).
        """
        zeta = None if math.isnan(self.zeta) else float(self.zeta)
        return {"pole": [float(self.pole.real), float(self.pole.imag)],
                "wn": float(self.wn), "zeta": zeta}


def damping_table(sys):
    """Natural frequency and damping of every pole (``ct.damp`` without printing).

    Parameters
    ----------
    sys : control.LTI
        A continuous-time system, e.g. :func:`error_tf` or :func:`error_ss`.

    Returns
    -------
    list of DampingRow
        Sorted by natural frequency, then imaginary part.

    Notes
    -----
    Uses :func:`control.damp` (``doprint=False``).  A pole at the origin has
    ``wn = 0`` and an undefined damping ratio, reported as ``nan``.

    Examples
    --------
    >>> from manipctl.linear import damping_table, error_tf
    >>> [round(r.zeta, 3) for r in damping_table(error_tf())]
    [1.0, 1.0, 1.0]
    """
    if not isinstance(sys, ct.LTI):
        raise TypeError(f"sys must be a control LTI system, got "
                        f"{type(sys).__name__}")
    with np.errstate(invalid="ignore", divide="ignore"):
        wn, zeta, poles = ct.damp(sys, doprint=False)
    rows = []
    for w, z, p in zip(wn, zeta, poles):
        p = complex(p)
        w = float(abs(p))
        z = float(-p.real / w) if w > 0 else float("nan")
        rows.append(DampingRow(p, w, z))
    return sorted(rows, key=lambda r: (r.wn, r.pole.imag))


def format_damping_table(rows):
    """Format a damping table as fixed-width text.

    Parameters
    ----------
    rows : list of DampingRow
        From :func:`damping_table`.

    Returns
    -------
    str
        One header line and one line per pole.

    Notes
    -----
    The rows of :func:`damping_table` for eq. 6; ``manipctl errortf``
    prints this table.

    Examples
    --------
    >>> from manipctl.linear import damping_table, error_tf, format_damping_table
    >>> print(format_damping_table(damping_table(error_tf())).splitlines()[0])
                  pole          wn (rad/s)     zeta
    """
    lines = [f"{'pole':>18}  {'wn (rad/s)':>18} {'zeta':>8}"]
    for r in rows:
        p = r.pole
        sign = "+" if p.imag >= 0 else "-"
        lines.append(f"{p.real:>10.5g} {sign}{abs(p.imag):>6.4g}j  "
                     f"{r.wn:>18.6g} {r.zeta:>8.4g}")
    return "\n".join(lines)


def error_step_response(kd=12.0, kp=21.0, ki=10.0, T=None, delta=1.0):
    """Error response of eq. 6 to a step of size `delta` in delta.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).
    T : array_like, optional
        Time points in s (default: chosen by python-control).
    delta : float
        Step size in rad/s^2 (default 1).

    Returns
    -------
    control.TimeResponseData
        Output ``e`` in rad.

    Notes
    -----
    The Laplace transform is ``delta / (s^3 + kd s^2 + kp s + ki)``; for the
    paper's gains, by partial fractions,
    ``e(t) = delta (-e^{-t}/81 + t e^{-t}/9 + e^{-10 t}/81)``.

    Examples
    --------
    >>> import numpy as np
    >>> from manipctl.linear import error_step_response
    >>> r = error_step_response(T=np.linspace(0, 30, 301))
    >>> abs(float(r.outputs[-1])) < 1e-10
    True
    """
    delta = _gain("delta", delta)
    G = error_tf(kd, kp, ki)
    if T is not None:
        T = np.asarray(T, dtype=float)
    resp = ct.step_response(G * delta if delta != 1.0 else G, T=T)
    return resp


#: Most time samples of the step-response grid of :func:`error_step_info`
#: (bounds its work: a few tenths of a second).
STEP_GRID_MAX = 100_001
_STEP_POINTS = 6001       # the uniform grid, when it resolves the response
_STEP_RESOLUTION = 0.05   # |p| dt of the fastest mode that still matters
_STEP_CHUNK = 2000        # samples between re-decisions of the step size


def _augmented(sys):
    """``[[A, B], [0, 0]]``: its exponential holds the step-input transition."""
    A, B = (np.asarray(m, dtype=float) for m in (sys.A, sys.B))
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n:] = B
    return M


def _step_eval(sys, t, z0=None, t0=0.0):
    """Step response of a SISO state-space `sys` at times `t` (exact, expm).

    From the augmented state `z0` (state and the constant input 1) at time
    `t0`; default at rest at t = 0.
    """
    from scipy.linalg import expm
    M = _augmented(sys)
    n = M.shape[0] - 1
    C, D = (np.asarray(m, dtype=float) for m in (sys.C, sys.D))
    if z0 is None:
        z0 = np.zeros(n + 1)
        z0[n] = 1.0
    t = np.atleast_1d(np.asarray(t, dtype=float))
    out = np.empty(t.shape)
    for k, tk in enumerate(t):
        x = (expm(M * (tk - t0)) @ z0)[:n]
        out[k] = (C @ x + D[:, 0])[0]
    return out


def _residues(poles):
    """Residues ``r_i`` of ``1 / prod (s - p_i)``, or None.

    The step response of eq. 6 is ``sum_i r_i e^{p_i t}`` for distinct
    poles; None when two poles (nearly) coincide, where the residues lose
    their meaning.
    """
    p = np.asarray(poles, dtype=complex)
    scale = float(np.max(np.abs(p))) if p.size else 0.0
    if not scale > 0:
        return None
    r = []
    with np.errstate(all="ignore"):
        for i in range(p.size):
            diff = p[i] - np.delete(p, i)
            near = 1e-6 * np.maximum(abs(p[i]), np.abs(np.delete(p, i)))
            if np.any(np.abs(diff) <= near):
                return None
            r.append(1.0 / np.prod(diff))
    r = np.array(r)
    return r if np.all(np.isfinite(r)) else None


def _envelope(poles, res, t):
    """``sum |r_i| e^{Re p_i t} >= |e(t)|`` (all poles stable)."""
    with np.errstate(all="ignore"):
        return float(np.sum(np.abs(res) * np.exp(np.real(poles) * t)))


def _step_multirate(sys, poles, res, t_end, thr, budget):
    """Step response on a bounded grid whose step follows the live modes.

    The step is ``_STEP_RESOLUTION / |p|`` for the fastest pole whose modal
    envelope is still above ``1e-6 * thr * peak`` (but at most ``t_end /
    (_STEP_POINTS - 1)``, the uniform grid's step); a mode below it is
    dropped (it can no longer alias into the band test).  Stops at `t_end`,
    when every mode is below the tolerance (``decayed``), or after `budget`
    samples (``truncated``).  Exact at the samples (transition matrices).

    Returns ``t, y, z, truncated, decayed`` (``z``: augmented states).
    """
    from scipy.linalg import expm
    M = _augmented(sys)
    n = M.shape[0] - 1
    C, D = (np.asarray(m, dtype=float) for m in (sys.C, sys.D))
    c, d0 = C[0], float(D[0, 0])
    z = np.zeros(n + 1)
    z[n] = 1.0
    ts, ys, zs = [0.0], [d0], [z.copy()]
    T, peak, decayed = 0.0, 0.0, False
    poles = np.asarray(poles, dtype=complex)
    while T < t_end and len(ts) < budget:
        if res is None:
            live = np.ones(poles.size, dtype=bool)
        else:
            with np.errstate(all="ignore"):
                env = np.abs(res) * np.exp(poles.real * T)
            live = env > 1e-6 * thr * peak
            if not live.any():
                decayed = True
                break
        # never coarser than the uniform grid would be
        dt = min(_STEP_RESOLUTION / float(np.max(np.abs(poles[live]))),
                 t_end / (_STEP_POINTS - 1))
        m = min(_STEP_CHUNK, budget - len(ts))
        if T + m * dt >= t_end:
            m = max(1, int(math.ceil((t_end - T) / dt)))
            dt = (t_end - T) / m
        Phi = expm(M * dt)
        for k in range(1, m + 1):
            z = Phi @ z
            ts.append(T + k * dt)
            ys.append(float(c @ z[:n]) + d0)
            zs.append(z)
        T = ts[-1]
        peak = max(peak, float(np.max(np.abs(ys[-m:]))))
        if not math.isfinite(peak):
            break
    truncated = not decayed and T < t_end
    return np.array(ts), np.array(ys), zs, truncated, decayed


def _tracking_step_info(kd, kp, ki):
    """:func:`control.step_info` of the tracking loop, or ``(None, reason)``."""
    tracking = ct.tf([kd, kp, ki], error_polynomial(kd, kp, ki))
    try:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            info = ct.step_info(tracking)
    except (ArithmeticError, IndexError, ValueError,
            np.linalg.LinAlgError) as exc:
        return None, (f"control.step_info failed on the tracking loop "
                      f"({type(exc).__name__}: {exc})")
    if not all(math.isfinite(float(v)) for v in info.values()):
        return None, "control.step_info returned non-finite figures"
    return info, None


def error_step_info(kd=12.0, kp=21.0, ki=10.0, settling_threshold=0.02,
                    delta=1.0, tracking=True):
    """Peak, peak time and settling time of the error after a step in delta.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5); must be stable.
    settling_threshold : float
        Settling band as a fraction of the peak (default 2 %).
    delta : float
        Step size in rad/s^2 (default 1); the results scale with it.
    tracking : bool
        Also compute ``ct_step_info`` (default True); False skips it.

    Returns
    -------
    dict
        ``Peak`` (rad, signed), ``PeakTime`` (s), ``SettlingTime`` (s, last
        time ``|e|`` leaves ``settling_threshold * |Peak|``), ``SteadyStateValue``
        (0 by eq. 7), ``IAE`` (integral of ``|e|``, rad s), ``reason``
        (None, or why some of these are None: a figure the bounded time grid
        cannot resolve is reported as None, never guessed), and, with
        `tracking`, ``ct_step_info``: :func:`control.step_info` of the
        tracking loop (None if python-control fails on it, with
        ``ct_step_info_reason``).

    Raises
    ------
    ValueError
        If the gains are not Hurwitz (the response does not settle), or a
        gain exceeds :data:`manipctl.laws.base.GAIN_LIMIT`.

    Notes
    -----
    :func:`control.step_info` measures rise time and overshoot relative to
    the final value, which is 0 here (eq. 7), so its figures are undefined
    for eq. 6; this function measures relative to the peak instead.  The peak
    is located on a grid and polished with a bounded scalar search on
    the exact (matrix-exponential) step response.  ``ct_step_info`` is what
    ``step_info`` is meant for: the tracking loop
    ``(kd s^2 + kp s + ki) / (s^3 + kd s^2 + kp s + ki)`` from q_d to q.

    The grid runs to ``t_end = 12 / |Re p_slow| + 10 / |p_fast|``: 6001
    uniform samples when they resolve the fastest pole, otherwise a grid
    whose step follows the fastest mode still alive (by its modal
    envelope), at most :data:`STEP_GRID_MAX` samples.  When the budget ends
    first (time scales too far apart, e.g. a pole at ``-ki/kp`` close to
    0), the peak is kept only if the modal envelope proves nothing larger
    follows, and the settling time and IAE are None ("not settled within
    the resolved window").

    Examples
    --------
    >>> from manipctl.linear import error_step_info
    >>> info = error_step_info()
    >>> round(info["PeakTime"], 4), round(info["Peak"], 5)
    (1.1111, 0.03658)
    """
    from scipy.optimize import minimize_scalar
    kd, kp, ki = _gains(kd, kp, ki)
    delta = _gain("delta", delta)
    thr = _gain("settling_threshold", settling_threshold)
    if not isinstance(tracking, (bool, np.bool_)):
        raise TypeError(f"tracking must be a bool, got {tracking!r}")
    if not 0 < thr < 1:
        raise ValueError(
            f"settling_threshold must be in (0, 1), got {settling_threshold}")
    stable, why = hurwitz_stable(kd, kp, ki)
    if not stable:
        raise ValueError(f"eq. 6 is unstable for these gains ({why}): the "
                         "step response does not settle")
    out = {"Peak": None, "PeakTime": None, "SettlingTime": None,
           "SteadyStateValue": 0.0, "IAE": None, "reason": None}
    if tracking:
        out["ct_step_info"], out["ct_step_info_reason"] = \
            _tracking_step_info(kd, kp, ki)
    notes = []
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        _step_figures(kd, kp, ki, thr, out, notes, minimize_scalar)
    if out["Peak"] is not None:
        out["Peak"] *= delta
    if out["IAE"] is not None:
        out["IAE"] *= abs(delta)
    out["reason"] = "; ".join(notes) if notes else None
    return out


def _step_figures(kd, kp, ki, thr, out, notes, minimize_scalar):
    """Fill ``Peak``, ``PeakTime``, ``SettlingTime``, ``IAE`` of a unit step."""
    sys = ct.ss(error_tf(kd, kp, ki))
    poles = error_poles(kd, kp, ki)
    sigma = -max(p.real for p in poles)
    wmax = max(abs(p) for p in poles)
    t_end = 12.0 / sigma + 10.0 / wmax if sigma > 0 else math.inf
    if not (sigma > 0 and math.isfinite(t_end)):
        notes.append(f"the slowest pole is on the imaginary axis in floating "
                     f"point (Re p = {-sigma:.3g}): too close to the "
                     "stability boundary to resolve the step response")
        return
    res = _residues(poles)
    z_at = None
    truncated = False
    if wmax * t_end / (_STEP_POINTS - 1) <= 0.1:
        t = np.linspace(0.0, t_end, _STEP_POINTS)
        y = np.asarray(ct.step_response(sys, T=t).outputs, dtype=float)
    else:
        t, y, z_at, truncated, _ = _step_multirate(
            sys, poles, res, t_end, thr, STEP_GRID_MAX)
    if not np.all(np.isfinite(y)) or not np.any(y):
        notes.append("the step response is not finite (or identically 0) "
                     "in floating point: not resolved")
        return
    i = int(np.argmax(np.abs(y)))
    t_peak, peak = float(t[i]), float(y[i])
    lo_i, hi_i = max(i - 1, 0), min(i + 1, t.size - 1)
    lo, hi = float(t[lo_i]), float(t[hi_i])
    if hi > lo:
        sgn = 1.0 if y[i] >= 0 else -1.0
        z0 = None if z_at is None else z_at[lo_i]
        t0 = 0.0 if z_at is None else lo

        def f(s):
            return float(_step_eval(sys, s, z0, t0)[0])

        opt = minimize_scalar(lambda s: -sgn * f(s), bounds=(lo, hi),
                              method="bounded", options={"xatol": 1e-12})
        tp = float(opt.x)
        pp = f(tp)
        if math.isfinite(pp) and abs(pp) >= abs(peak):
            t_peak, peak = tp, pp
    if truncated and (res is None or _envelope(poles, res, t[-1]) > abs(peak)):
        notes.append(f"the response is not resolved within "
                     f"{STEP_GRID_MAX} samples (t <= {t[-1]:.4g} s, time "
                     f"scales {1 / wmax:.3g} s to {1 / sigma:.3g} s): a "
                     "larger excursion later cannot be excluded, so no peak, "
                     "settling time or IAE")
        return
    out["Peak"], out["PeakTime"] = peak, t_peak
    band = thr * abs(peak)
    outside = np.nonzero(np.abs(y) > band)[0]
    if outside.size and outside[-1] == t.size - 1:
        where = (f"within the resolved window t <= {t[-1]:.4g} s "
                 f"({STEP_GRID_MAX} samples)" if truncated
                 else f"by t = {t[-1]:.4g} s")
        note = f"not settled {where}"
        if res is not None:
            bound = max(math.log(3 * abs(r) / band) / -p.real
                        for r, p in zip(res, poles) if 3 * abs(r) > band) \
                if any(3 * abs(r) > band for r in res) else 0.0
            note += (f"; the modal envelope is inside the band after "
                     f"t = {bound:.4g} s")
        notes.append(note)
    elif truncated and (res is None
                        or _envelope(poles, res, t[-1]) > band):
        notes.append(f"inside the band at t = {t[-1]:.4g} s (end of the "
                     "resolved window) but it may leave it again: settling "
                     "time not resolved")
    else:
        out["SettlingTime"] = float(t[outside[-1] + 1]) if outside.size \
            else 0.0
    if truncated:
        notes.append("IAE not computed: the response is not resolved to "
                     "its end")
    else:
        absy = np.abs(y)
        out["IAE"] = float(np.trapezoid(absy, t)) if hasattr(np, "trapezoid") \
            else float(np.trapz(absy, t))


def error_frequency_response(kd=12.0, kp=21.0, ki=10.0, omega=None):
    """Frequency response of eq. 6 (the data of a Bode plot).

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).
    omega : array_like, optional
        Frequencies in rad/s (default: 400 points from 0.01 to 100).

    Returns
    -------
    control.FrequencyResponseData
        ``G(j omega)``; ``.magnitude``, ``.phase`` and ``.complex`` as usual.

    Notes
    -----
    The zero at the origin makes ``|G(j omega)| -> 0`` as ``omega -> 0``:
    eq. 6 rejects constant disturbances (eq. 7) but passes a periodic delta
    at the reference's harmonics, which is what
    :func:`manipctl.linear.harmonic_residual_check` uses.

    Examples
    --------
    >>> from manipctl.linear import error_frequency_response
    >>> fr = error_frequency_response(omega=[0.5, 1.0, 2.0])
    >>> fr.magnitude.shape
    (3,)
    """
    if omega is None:
        omega = np.logspace(-2, 2, 400)
    from .._validate import float_array
    omega = float_array("omega", omega).reshape(-1)
    if omega.size == 0 or not np.all(np.isfinite(omega)) or np.any(omega < 0):
        raise ValueError("omega must be a non-empty array of finite, "
                         "non-negative frequencies")
    G = error_tf(kd, kp, ki)
    # Built explicitly: ct.frequency_response reads a 2-element list as
    # frequency *limits*.
    resp = np.array([complex(G(1j * w)) for w in omega])
    return ct.frd(resp, omega, inputs="delta", outputs="e", name="eq6")


@dataclasses.dataclass(frozen=True)
class FinalValue:
    """Outcome of the final value theorem.

    Attributes
    ----------
    value : float, ndarray or None
        The final value, or None when the theorem does not apply.
    valid : bool
        True iff every pole of ``s Y(s)`` lies in the open left half-plane.
    reason : str
        Why the theorem applies or not.
    """

    value: object
    valid: bool
    reason: str

    def as_dict(self):
        """Return a JSON-ready dict.

        Returns
        -------
        dict
            ``{"final_value": ..., "final_value_valid": ..., "final_value_reason": ...}``.
        """
        v = self.value
        if isinstance(v, np.ndarray):
            v = v.tolist()
        return {"final_value": v, "final_value_valid": bool(self.valid),
                "final_value_reason": self.reason}


def _fmt_pole(p):
    p = complex(p)
    scale = 1e-9 * max(1.0, abs(p))
    re = 0.0 if abs(p.real) < scale else p.real
    if abs(p.imag) < scale:
        return f"{re:.6g}"
    p = complex(re, p.imag)
    sign = "+" if p.imag >= 0 else "-"
    return f"{p.real:.6g}{sign}{abs(p.imag):.6g}j"


def _invalid(reason):
    """An inapplicable final value: returned, and said aloud as a warning."""
    from ..errors import ManipctlWarning
    warnings.warn(f"final value requested on an unstable system: {reason}",
                  ManipctlWarning, stacklevel=3)
    return FinalValue(None, False, reason)


def final_value(sys, amplitude=1.0, tol=1e-9):
    """Final value of the step response of `sys`, when the theorem applies.

    For a step input of size ``c``, ``y(inf) = lim_{s->0} s G(s) c / s =
    G(0) c``, valid only if every pole of ``s Y(s) = G(s) c`` is in the open
    left half-plane.

    Parameters
    ----------
    sys : control.LTI
        Continuous-time system; for a transfer function, its poles are the
        roots of its denominators as given (no cancellation).
    amplitude : float or array_like
        Step size ``c`` (a vector for a MIMO system, one entry per input).
    tol : float
        Finite, ``>= 0``.  A pole counts as in the closed right half-plane if
        ``Re(p) >= -tol * max(1, |p|)`` (so a numerically perturbed
        imaginary-axis pole is not mistaken for a stable one).

    Returns
    -------
    FinalValue
        ``value`` is ``G(0) c`` (float for SISO, ndarray otherwise) or None.

    Notes
    -----
    Eq. 7 of the paper applies this to eq. 6 with ``c = delta_i``.  See
    :func:`error_final_value`, which decides stability exactly (Routh).

    Examples
    --------
    >>> import control as ct
    >>> from manipctl.linear import final_value
    >>> final_value(ct.tf([1], [1, 2])).value
    0.5
    >>> final_value(ct.tf([1], [1, -2])).valid
    False
    """
    if not isinstance(sys, ct.LTI):
        raise TypeError(f"sys must be a control LTI system, got "
                        f"{type(sys).__name__}")
    if not ct.isctime(sys, strict=False):
        raise ValueError("final_value needs a continuous-time system")
    # a negative or NaN tolerance counted a pole at 0 (an integrator, whose
    # step response ramps) as stable and returned a "valid" final value
    from .._validate import real_number
    tol = real_number("tol", tol, nonneg=True)
    c = np.asarray(amplitude, dtype=float).reshape(-1)
    if not np.all(np.isfinite(c)):
        raise ValueError(f"amplitude must be finite, got {amplitude!r}")
    if c.size == 1 and sys.ninputs > 1:
        c = np.repeat(c, sys.ninputs)
    if c.size != sys.ninputs:
        raise ValueError(f"amplitude must have {sys.ninputs} entries, "
                         f"got {c.size}")
    poles = np.asarray(ct.poles(sys), dtype=complex)
    bad = [p for p in poles if p.real >= -tol * max(1.0, abs(p))]
    if bad:
        worst = max(bad, key=lambda p: p.real)
        return _invalid(f"pole at {_fmt_pole(worst)} in the closed right "
                        "half-plane: the response does not settle, the "
                        "final value theorem does not apply")
    gain = np.asarray(ct.dcgain(sys), dtype=float).reshape(sys.noutputs,
                                                            sys.ninputs)
    value = gain @ c
    if sys.noutputs == 1 and sys.ninputs == 1:
        value = float(value[0])
    slowest = max(poles, key=lambda p: p.real) if poles.size else None
    reason = (f"all {poles.size} poles of s*Y(s) in the open left half-plane"
              + (f" (slowest {_fmt_pole(slowest)})" if slowest is not None
                 else ""))
    return FinalValue(value, True, reason)


def error_final_value(kd=12.0, kp=21.0, ki=10.0, delta=1.0):
    """Eq. 7: final tracking error after a step ``delta`` in delta, if it exists.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).
    delta : float
        Step size in rad/s^2 (default 1).

    Returns
    -------
    FinalValue
        ``value = 0.0`` (the zero of eq. 6 at the origin) when the gains are
        Hurwitz; ``value = delta / kp`` when ``ki = 0`` and ``kd, kp > 0``
        (valid: see Notes); otherwise ``value = None``, ``valid = False``
        and a reason naming the offending pole, e.g. ``"pole at 0 in the
        closed right half-plane (ki = 0, kp = 0 <= 0) ..."``.

    Notes
    -----
    ``s E(s) = delta s / (s^3 + kd s^2 + kp s + ki)``: the theorem applies
    iff every pole of ``s E(s)`` is in the open left half-plane.  For
    ``ki > 0`` that is the cubic being Hurwitz, decided exactly by
    :func:`hurwitz_stable` (``kd > 0``, ``ki > 0``, ``kd kp > ki``) rather
    than from floating-point roots, and the value is 0.

    With ``ki = 0`` the cubic is ``s (s^2 + kd s + kp)``: its pole at the
    origin cancels the zero of eq. 6 at ``s = 0``, so ``s E(s) = delta /
    (s^2 + kd s + kp)`` and the theorem applies iff ``kd > 0`` and
    ``kp > 0``; the error settles at ``e(inf) = delta / kp`` (the PD loop's
    offset).  The cancelled pole belongs to the integrator state
    ``z = integral of e``, which is no longer fed back: it grows without
    bound, ``z(t) ~ delta t / kp``, although the error itself settles.

    Examples
    --------
    >>> from manipctl.linear import error_final_value
    >>> error_final_value(12, 21, 10).value
    0.0
    >>> error_final_value(1, 1, 2).valid
    False
    >>> error_final_value(12, 20, 0).value
    0.05
    """
    kd, kp, ki = _gains(kd, kp, ki)
    delta = _gain("delta", delta)
    if ki == 0:
        return _final_value_pd(kd, kp, delta)
    stable, why, marginal = _routh(kd, kp, ki)
    if stable:
        return FinalValue(0.0 * delta, True,
                          "all poles of s*E(s) in the open left half-plane "
                          f"(Routh: {why}); e(inf) = G(0) delta = 0 by the "
                          "zero of eq. 6 at s = 0")
    poles = error_poles(kd, kp, ki)
    worst = max(poles, key=lambda p: p.real)
    if marginal:
        worst = complex(0.0, math.sqrt(kp))  # exact: +-j sqrt(kp)
    return _invalid(f"pole at {_fmt_pole(worst)} in the closed right "
                    f"half-plane ({why}): the error does not settle, the "
                    "final value theorem does not apply")


def _final_value_pd(kd, kp, delta):
    """Eq. 7 for ``ki = 0``: ``s E(s) = delta / (s^2 + kd s + kp)`` once the
    integrator pole has cancelled the zero at the origin."""
    # The quadratic is Hurwitz iff kd > 0 and kp > 0 (exact: plain signs).
    if kd > 0 and kp > 0:
        return FinalValue(
            delta / kp, True,
            f"ki = 0: the pole at s = 0 cancels the zero of eq. 6, s*E(s) = "
            f"delta/(s^2 + kd s + kp) has both poles in the open left "
            f"half-plane (kd = {kd:.12g} > 0, kp = {kp:.12g} > 0); "
            f"e(inf) = delta/kp = {delta / kp:.12g}. Note: the integrator "
            f"state z = integral of e is not fed back and grows without "
            f"bound (z(t) ~ delta t/kp)")
    roots = np.roots([1.0, kd, kp])
    worst = max(roots, key=lambda p: p.real)
    if kp == 0:
        worst, why = 0j, f"ki = 0, kp = {kp:.12g} <= 0"
    elif kp < 0:
        why = f"ki = 0, kp = {kp:.12g} <= 0"
    else:
        why = f"ki = 0, kd = {kd:.12g} <= 0"
        if kd == 0:
            worst = complex(0.0, math.sqrt(kp))
    return _invalid(f"pole at {_fmt_pole(worst)} in the closed right "
                    f"half-plane ({why}): the error does not settle, the "
                    "final value theorem does not apply")


def analyze_error_tf(kd=12.0, kp=21.0, ki=10.0):
    """Everything about eq. 6 for one gain set, as JSON-ready data.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).

    Returns
    -------
    dict
        ``gains``, ``numerator``, ``denominator``, ``poles`` (``[[re, im],
        ...]``), ``zeros``, ``stable``, ``stability_reason``, ``marginal``
        (True when the one Routh verdict,
        :func:`manipctl.design.routh.routh_verdict`, is ``'marginal'``: the
        exact boundary ``kd kp = ki``, or ``ki = 0``), ``damping`` (rows of
        :class:`DampingRow`), ``step_info`` (None if unstable or marginal;
        otherwise :func:`error_step_info` without ``ct_step_info``, fields
        None where the bounded grid cannot resolve them), ``step_info_reason``
        (None, or why step info is missing or partial), ``final_value``,
        ``final_value_valid``, ``final_value_reason``.

    Raises
    ------
    ValueError
        If a gain is not finite or exceeds
        :data:`manipctl.laws.base.GAIN_LIMIT` in magnitude.

    Notes
    -----
    This is what ``manipctl errortf`` prints (eq. 6 and eq. 7).

    Examples
    --------
    >>> from manipctl.linear import analyze_error_tf
    >>> out = analyze_error_tf()
    >>> out["final_value"], out["final_value_valid"]
    (0.0, True)
    """
    kd, kp, ki = _gains(kd, kp, ki)
    G = error_tf(kd, kp, ki)
    stable, why, marginal = _routh(kd, kp, ki)
    info = None
    if stable:
        try:
            info = error_step_info(kd, kp, ki, tracking=False)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
            info_reason = (f"step response not computed ({type(exc).__name__}"
                           f": {exc})")
        else:
            info = {k: (v if v is None or isinstance(v, str) else float(v))
                    for k, v in info.items()}
            info_reason = info["reason"]
    elif ki == 0 and kd > 0 and kp > 0:
        # The error settles (at delta/kp, eq. 7 below) but the cubic keeps
        # the integrator's pole at the origin, so no step info is claimed.
        info_reason = (f"marginal ({why}): the pole at the origin is the "
                       "integrator state's, which ramps; the error itself "
                       "settles at delta/kp (see final_value), but step "
                       "info is computed only for Hurwitz gains")
    else:
        info_reason = (f"{'marginal' if marginal else 'unstable'} ({why}): "
                       "the error does not settle, so there is no peak, "
                       "settling time or IAE")
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        damping = [r.as_dict() for r in damping_table(G)]
    out = {
        "gains": {"kd": kd, "kp": kp, "ki": ki},
        "numerator": [1.0, 0.0],
        "denominator": error_polynomial(kd, kp, ki).tolist(),
        "poles": [[float(p.real), float(p.imag)]
                  for p in error_poles(kd, kp, ki)],
        "zeros": [[float(complex(z).real), float(complex(z).imag)]
                  for z in ct.zeros(G)],
        "stable": stable,
        "stability_reason": why,
        "marginal": marginal,
        "damping": damping,
        "step_info": info,
        "step_info_reason": info_reason,
    }
    out.update(error_final_value(kd, kp, ki).as_dict())
    return out


def bode_figure(kd=12.0, kp=21.0, ki=10.0, omega=None, harmonics=None):
    """Bode plot of eq. 6 on a :class:`matplotlib.figure.Figure`.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 5).
    omega : array_like, optional
        Frequencies in rad/s (default 0.01 to 100).
    harmonics : array_like, optional
        Frequencies in rad/s to mark and label (e.g. the harmonics ``k
        omega_0`` present in delta; for the default reference only the
        even ones, ``2, 4, 6, ...``, see lesson 4).

    Returns
    -------
    matplotlib.figure.Figure
        Magnitude (dB) and phase (deg) axes.

    Notes
    -----
    Drawn without pyplot, so it is safe in threads and in tests.

    Examples
    --------
    >>> from manipctl.linear import bode_figure
    >>> len(bode_figure().axes)
    2
    """
    from matplotlib.figure import Figure
    fr = error_frequency_response(kd, kp, ki, omega)
    w = fr.omega
    g = np.asarray(fr.complex).reshape(-1)
    fig = Figure(figsize=(6.4, 5.0))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    phase = np.degrees(np.unwrap(np.angle(g)))
    ax1.semilogx(w, 20 * np.log10(np.abs(g)))
    ax2.semilogx(w, phase)
    if harmonics is not None:
        G = error_tf(kd, kp, ki)
        marked = [h for h in np.asarray(harmonics, dtype=float).reshape(-1)
                  if h > 0]
        for j, h in enumerate(marked):
            gh = complex(G(1j * h))
            mag = 20 * np.log10(abs(gh))
            ph = math.degrees(cmath.phase(gh))
            # on the unwrapped branch of the curve, not the principal value
            ref = np.interp(math.log(h), np.log(w), phase)
            ph += 360.0 * round((ref - ph) / 360.0)
            ax1.plot(h, mag, "o", color="C3",
                     label="marked frequencies" if j == 0 else None)
            ax2.plot(h, ph, "o", color="C3")
            ax1.annotate(f"{h:g}", (h, mag), textcoords="offset points",
                         xytext=(4, 4), fontsize=8, color="C3")
        if marked:
            ax1.legend(loc="lower center", fontsize=8)
    ax1.set_ylabel(r"$|\tilde Q_i / \Delta_i|$ (dB)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel(r"$\omega$ (rad/s)")
    ax1.set_title(f"eq. 6: $s/(s^3 + {kd:g}\\,s^2 + {kp:g}\\,s + {ki:g})$")
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig

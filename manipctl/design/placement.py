"""Pole placement for the paper's two integral-action loops, with verification.

Controller (a), inverse dynamics with integral action (eq. 2-3), has per joint
the error transfer function of eq. 6,

.. math:: \\tilde q_i(s) = \\frac{s}{s^3 + k_D s^2 + k_P s + k_I}\\,\\delta_i(s),

so desired poles :math:`p_1, p_2, p_3` give the gains by matching
coefficients of :math:`(s-p_1)(s-p_2)(s-p_3)`:
:math:`k_D = -(p_1+p_2+p_3)`, :math:`k_P = p_1p_2 + p_1p_3 + p_2p_3`,
:math:`k_I = -p_1p_2p_3` (:func:`gains_from_poles`).

Controller (b), the Lyapunov law with integral disturbance estimate (eq. 23),
closes the loop of eq. 10, :math:`D\\dot\\sigma + C\\sigma + K_D\\sigma = d -
\\hat d`, :math:`\\dot{\\hat d} = K_I\\sigma`, :math:`\\sigma = \\dot{\\tilde q}
+ \\Lambda\\tilde q`.  Frozen at a configuration :math:`q^*` (``D* = D(q*)``,
at rest so :math:`C\\sigma` is second order) with :math:`K_D = k_D I`,
:math:`K_I = k_I I`, :math:`\\Lambda = \\lambda I`:

.. math:: (D^* s + k_D I + k_I I / s)\\,\\sigma(s) = d(s),\\qquad
          \\tilde q(s) = \\sigma(s) / (s + \\lambda),

whose characteristic polynomial (six poles) is

.. math:: \\det(D^* s^2 + k_D s + k_I I)\\,(s + \\lambda)^2
          = \\prod_{j=1,2} (m_j s^2 + k_D s + k_I)\\,(s+\\lambda)^2,

with :math:`m_j` the eigenvalues of the symmetric positive definite
:math:`D^*` (diagonalise :math:`D^* = V M V^T`; the scalar gains commute with
:math:`V`).  Three scalar gains cannot place six poles: one pair is placed
exactly for a chosen eigenvalue and :math:`-\\lambda` (double) is placed
exactly; the other pair follows (:func:`lyapunov_gains_from_poles`).
"""

from __future__ import annotations

import cmath
import dataclasses
import math
import numbers

import numpy as np

from ..laws.lyapunov import frozen_characteristic, frozen_mass_matrix, frozen_pairs

__all__ = [
    "gains_from_poles",
    "poles_from_gains",
    "poles_from_spec",
    "lyapunov_gains_from_poles",
    "lyapunov_characteristic_polynomial",
    "lyapunov_closed_loop_poles",
    "verify_gains",
    "place_gains",
    "verify_law_gains",
    "GainReport",
    "VERIFY_MAX_RHS_EVALS",
    "VERIFY_MAX_WALL_TIME",
]

_REL_TOL = 1e-9

#: Default work bound (right-hand-side evaluations) of a verification run:
#: far below :func:`manipctl.simulate`'s, since the run is a short check.
VERIFY_MAX_RHS_EVALS = 400_000
#: Default work bound (wall-clock seconds) of a verification run.
VERIFY_MAX_WALL_TIME = 30.0


# ----------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------
def _as_complex_list(poles, name="poles"):
    if isinstance(poles, (str, bytes)):
        raise TypeError(f"{name} must be a sequence of numbers, not a string "
                        "(use manipctl.design.parse_complex for text)")
    try:
        items = list(np.atleast_1d(np.asarray(poles, dtype=object)).ravel())
    except Exception as exc:  # pragma: no cover - exotic containers
        raise TypeError(f"{name} must be a sequence of numbers") from exc
    out = []
    for k, p in enumerate(items):
        from .._validate import complex_number
        z = complex_number(f"pole {k + 1}", p)
        if not (math.isfinite(z.real) and math.isfinite(z.imag)):
            raise ValueError(f"pole {k + 1} ({p}) is not finite")
        out.append(z)
    return out


def _check_conjugate_closed(poles):
    """Return the poles with tiny imaginary parts zeroed; raise if not conjugate-closed."""
    scale = max(1.0, max(abs(p) for p in poles))
    tol = 1e-9 * scale
    cleaned = [complex(p.real, 0.0) if abs(p.imag) <= tol else p for p in poles]
    unmatched = [p for p in cleaned if p.imag != 0]
    while unmatched:
        p = unmatched.pop(0)
        match = next((k for k, q in enumerate(unmatched)
                      if abs(q - p.conjugate()) <= tol), None)
        if match is None:
            raise ValueError(f"pole {_fmt(p)} has no complex-conjugate partner: complex "
                             "poles must come in pairs like -1+2j -1-2j (real gains)")
        unmatched.pop(match)
    return cleaned


def _check_left_half_plane(poles):
    for p in poles:
        if p.real >= 0:
            where = "on the imaginary axis" if p.real == 0 else "in the right half-plane"
            raise ValueError(f"pole {_fmt(p)} is {where}: every designed pole must have a "
                             "negative real part")


def _fmt(z):
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:g}"
    return f"{z.real:g}{z.imag:+g}j"


def _real(x):
    return float(np.real_if_close(x, tol=1e6).real)


# ----------------------------------------------------------------------------
# controller (a): eq. 6
# ----------------------------------------------------------------------------
def gains_from_poles(poles):
    """Gains of controller (a) that put the poles of eq. 6 at `poles`.

    Matches :math:`s^3 + k_D s^2 + k_P s + k_I = (s-p_1)(s-p_2)(s-p_3)`.

    Parameters
    ----------
    poles : sequence of 3 complex
        Desired closed-loop poles of eq. 6; complex poles must come in
        conjugate pairs and all must have negative real parts.

    Returns
    -------
    dict
        ``{'kd': float, 'kp': float, 'ki': float}`` (``K = k I`` per joint).

    Raises
    ------
    ValueError
        If there are not exactly 3 poles, a pole is not finite, a complex pole
        has no conjugate partner, a pole is on the imaginary axis or in the
        right half-plane, or a gain overflows (is not finite) or underflows
        to zero.
    TypeError
        If a pole is not a number.

    See Also
    --------
    poles_from_gains, poles_from_spec, verify_gains

    Examples
    --------
    >>> gains_from_poles([-1, -1, -10])      # the paper's gains
    {'kd': 12.0, 'kp': 21.0, 'ki': 10.0}
    >>> gains_from_poles([-1 + 2j, -1 - 2j, -4])
    {'kd': 6.0, 'kp': 13.0, 'ki': 20.0}
    """
    p = _as_complex_list(poles)
    if len(p) != 3:
        raise ValueError(f"eq. 6 has exactly 3 poles, got {len(p)}: give three poles "
                         "such as -1 -1 -10")
    p = _check_conjugate_closed(p)
    _check_left_half_plane(p)
    p1, p2, p3 = p
    kd = -(p1 + p2 + p3)
    kp = p1 * p2 + p1 * p3 + p2 * p3
    ki = -(p1 * p2 * p3)
    gains = {"kd": _real(kd), "kp": _real(kp), "ki": _real(ki)}
    for name, value in gains.items():
        if not math.isfinite(value):
            raise ValueError(f"gain {name} is not finite ({value}): the poles are too large "
                             "in magnitude (the gains overflow)")
        if value <= 0:
            # left-half-plane poles give positive gains; 0 means floating-point underflow
            raise ValueError(f"gain {name} underflows to {value:g}: the poles are too small "
                             "in magnitude")
    return gains


def poles_from_gains(kd, kp, ki):
    """Poles of eq. 6, the roots of :math:`s^3 + k_D s^2 + k_P s + k_I`.

    Parameters
    ----------
    kd, kp, ki : float
        Derivative, proportional and integral gains of controller (a).

    Returns
    -------
    ndarray of complex, shape (3,)
        The roots, sorted by real part then imaginary part.

    Raises
    ------
    ValueError
        If a gain is not finite.

    Examples
    --------
    >>> np.round(poles_from_gains(12, 21, 10).real, 6)
    array([-10.,  -1.,  -1.])
    """
    from .._validate import real_number
    coeffs = [1.0] + [real_number(n, v) if not isinstance(v, float) else v
                      for n, v in (("kd", kd), ("kp", kp), ("ki", ki))]
    if not all(math.isfinite(c) for c in coeffs):
        raise ValueError(f"gains must be finite, got kd={kd}, kp={kp}, ki={ki}")
    roots = np.roots(coeffs).astype(complex)
    return roots[np.lexsort((roots.imag, roots.real))]


def _pair_from_zeta_wn(zeta, wn):
    if zeta < 1:
        wd = wn * math.sqrt(1 - zeta * zeta)
        return [complex(-zeta * wn, wd), complex(-zeta * wn, -wd)]
    if zeta == 1:
        return [complex(-wn), complex(-wn)]
    r = math.sqrt(zeta * zeta - 1)
    return [complex(-wn * (zeta - r)), complex(-wn * (zeta + r))]


def _positive(name, value):
    from .._validate import real_number
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    try:
        value = real_number(name, value)
    except ValueError:
        value = math.nan   # not finite: the message below
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite positive number, got {value}")
    return value


def poles_from_spec(zeta=None, wn=None, *, third_pole_ratio=5.0, settling_time=None,
                    overshoot=None, prototype=None):
    """Desired poles of eq. 6 from a specification.

    Exactly one way of specifying must be used:

    * ``zeta`` and ``wn``: a dominant pair with damping ratio ``zeta`` and
      natural frequency ``wn``, and a real third pole at
      ``-third_pole_ratio * zeta * wn`` (far enough left to be negligible for
      ratios of 5 or more);
    * ``settling_time`` and ``overshoot``: ``zeta = -ln(OS) / sqrt(pi^2 +
      ln^2 OS)`` and ``wn = 4 / (zeta * Ts)`` (2 % settling time of the
      dominant pair), then as above;
    * ``prototype`` with ``wn``: ``'butterworth'`` (``s^3 + 2 w s^2 + 2 w^2 s
      + w^3``), ``'itae'`` (``s^3 + 1.75 w s^2 + 2.15 w^2 s + w^3``, the
      normalised third-order ITAE polynomial for a step) or ``'binomial'``
      (``(s + w)^3``).

    Parameters
    ----------
    zeta : float, optional
        Damping ratio of the dominant pair (> 0).
    wn : float, optional
        Natural frequency in rad/s (> 0); with ``prototype`` the prototype's
        frequency scale.
    third_pole_ratio : float, optional
        Third pole at ``third_pole_ratio`` times the dominant real part
        (default 5, must be > 0).
    settling_time : float, optional
        2 % settling time in s (> 0), with ``overshoot``.
    overshoot : float, optional
        Peak overshoot as a fraction in ``[0, 1)`` (``0.05`` is 5 %); 0 means
        critically damped.
    prototype : {'butterworth', 'itae', 'binomial'}, optional
        Prototype polynomial, with ``wn``.

    Returns
    -------
    ndarray of complex, shape (3,)
        The poles (conjugate pairs exact), ready for :func:`gains_from_poles`.

    Raises
    ------
    ValueError
        If the specification is incomplete, mixes methods, or a value is out
        of range (e.g. ``overshoot >= 1``).
    TypeError
        If a value is not a real number.

    Examples
    --------
    >>> p = poles_from_spec(zeta=1.0, wn=1.0, third_pole_ratio=10)
    >>> gains_from_poles(p)
    {'kd': 12.0, 'kp': 21.0, 'ki': 10.0}
    >>> g = gains_from_poles(poles_from_spec(prototype="itae", wn=2.0))
    >>> [round(g[k], 6) for k in ("kd", "kp", "ki")]
    [3.5, 8.6, 8.0]
    """
    ways = [zeta is not None or (wn is not None and prototype is None),
            settling_time is not None or overshoot is not None,
            prototype is not None]
    if sum(ways) != 1:
        raise ValueError("give exactly one specification: zeta= and wn=, or "
                         "settling_time= and overshoot=, or prototype= and wn=")
    if prototype is not None:
        if zeta is not None:
            raise ValueError("zeta cannot be combined with a prototype")
        if wn is None:
            raise ValueError(f"prototype {prototype!r} needs wn= (its frequency scale)")
        w = _positive("wn", wn)
        name = str(prototype).lower()
        if name == "butterworth":
            poles = [w * cmath.exp(1j * math.pi * (0.5 + (2 * k + 1) / 6)) for k in range(3)]
            poles = [complex(-w), poles[0], poles[0].conjugate()]
        elif name == "itae":
            roots = np.roots([1.0, 1.75 * w, 2.15 * w * w, w ** 3])
            real = min(roots, key=lambda z: abs(z.imag))
            pair = max(roots, key=lambda z: z.imag)
            poles = [complex(real.real), complex(pair), complex(pair).conjugate()]
        elif name == "binomial":
            poles = [complex(-w)] * 3
        else:
            raise ValueError(f"unknown prototype {prototype!r}: allowed are "
                             "'butterworth', 'itae', 'binomial'")
        return np.array(poles, dtype=complex)
    ratio = _positive("third_pole_ratio", third_pole_ratio)
    if settling_time is not None or overshoot is not None:
        if settling_time is None or overshoot is None:
            raise ValueError("settling_time= and overshoot= must be given together")
        if zeta is not None or wn is not None:
            raise ValueError("settling_time/overshoot cannot be combined with zeta/wn")
        ts = _positive("settling_time", settling_time)
        if isinstance(overshoot, bool) or not isinstance(overshoot, numbers.Real):
            raise TypeError(f"overshoot must be a real number, got {overshoot!r}")
        os_ = float(overshoot)
        if not (0 <= os_ < 1) or not math.isfinite(os_):
            raise ValueError(f"overshoot must be a fraction in [0, 1) (0.05 for 5 %), "
                             f"got {overshoot}")
        if os_ == 0:
            zeta = 1.0
        else:
            ln = math.log(os_)
            zeta = -ln / math.sqrt(math.pi ** 2 + ln ** 2)
        wn = 4.0 / (zeta * ts)
    else:
        if zeta is None or wn is None:
            raise ValueError("zeta= and wn= must be given together")
        zeta = _positive("zeta", zeta)
        wn = _positive("wn", wn)
    pair = _pair_from_zeta_wn(zeta, wn)
    third = complex(-ratio * zeta * wn)
    return np.array(pair + [third], dtype=complex)


# ----------------------------------------------------------------------------
# controller (b): frozen linear model at q*
# ----------------------------------------------------------------------------
# The one frozen model of (b) is law (b)'s declaration (manipctl.laws.lyapunov):
# D(q*), its determinant polynomial and its pole pairs are read from there.


def lyapunov_characteristic_polynomial(kd, ki, lam, q_star=None, model=None):
    """Characteristic polynomial of controller (b)'s loop frozen at ``q*``.

    Computes :math:`\\det(D^* s^2 + k_D s + k_I I)\\,(s+\\lambda)^2` directly
    from the entries of ``D*`` (no eigen-decomposition).

    Parameters
    ----------
    kd, ki, lam : float
        Gains ``K_D = kd I``, ``K_I = ki I``, ``Lambda = lam I`` of eq. 23.
    q_star : array_like of 2 float, optional
        Configuration at which ``D`` is frozen (default ``q_d(0) = (0, 0.5)``,
        the start of eq. 22, as in :func:`manipctl.linear.default_q_star`).
    model : ArmParams or array_like (2, 2), optional
        Arm parameters (default Table I) or ``D(q*)`` itself.

    Returns
    -------
    ndarray, shape (7,)
        Coefficients, highest power first.

    Raises
    ------
    ValueError
        If the model is not a symmetric positive definite 2x2 matrix, or a
        gain is not finite.

    Examples
    --------
    >>> c = lyapunov_characteristic_polynomial(2, 1, 2, model=np.eye(2))
    >>> np.allclose(c, np.polymul(np.polymul([1, 2, 1], [1, 2, 1]), [1, 4, 4]))
    True
    """
    for name, v in (("kd", kd), ("ki", ki), ("lam", lam)):
        if not math.isfinite(float(v)):
            raise ValueError(f"{name} must be finite, got {v}")
    return frozen_characteristic(frozen_mass_matrix(q_star, model), float(kd),
                                 float(ki), float(lam))


def lyapunov_closed_loop_poles(kd, ki, lam, q_star=None, model=None):
    """The six poles of controller (b)'s loop frozen at ``q*``.

    Parameters
    ----------
    kd, ki, lam : float
        Gains of eq. 23 (``K_D = kd I``, ``K_I = ki I``, ``Lambda = lam I``).
    q_star : array_like of 2 float, optional
        Frozen configuration (default ``q_d(0) = (0, 0.5)``).
    model : ArmParams or array_like (2, 2), optional
        Arm parameters (default Table I) or ``D(q*)``.

    Returns
    -------
    dict
        ``'eigenvalues'``: the eigenvalues ``m_1 <= m_2`` of ``D*``;
        ``'pairs'``: a list of two arrays, the roots of
        ``m_j s^2 + kd s + ki``; ``'lambda'``: ``[-lam, -lam]``;
        ``'all'``: all six poles.

    Raises
    ------
    ValueError
        If the model is invalid.

    Examples
    --------
    >>> out = lyapunov_closed_loop_poles(2, 1, 2, model=np.eye(2))
    >>> np.round(out["pairs"][0].real, 6)
    array([-1., -1.])
    """
    m, pairs = frozen_pairs(frozen_mass_matrix(q_star, model), float(kd), float(ki))
    lam_poles = np.array([-lam, -lam], dtype=complex)
    return {"eigenvalues": m, "pairs": pairs, "lambda": lam_poles,
            "all": np.concatenate(pairs + [lam_poles])}


def lyapunov_gains_from_poles(poles, q_star=None, model=None, *, eigenvalue="max",
                              simulate=False, t_final=10.0, disturbance=(0.0, 0.0),
                              error_tol=1e-3, engine="block",
                              max_rhs_evals=VERIFY_MAX_RHS_EVALS,
                              max_wall_time=VERIFY_MAX_WALL_TIME):
    """Gains ``kd, ki, lam`` of controller (b) from poles of its frozen linear model.

    The frozen loop has six poles: the roots of ``m_j s^2 + kd s + ki`` for
    the two eigenvalues ``m_j`` of ``D* = D(q*)``, and ``-lam`` twice (see the
    module docstring).  With three scalar gains exactly these can be placed:

    * the pair ``poles[0], poles[1]`` for the chosen eigenvalue ``m``:
      ``kd = -m (p1 + p2)``, ``ki = m p1 p2``;
    * the double pole ``poles[2] = -lam``.

    The other pair is then ``m' s^2 + kd s + ki = 0``: natural frequency
    ``sqrt(ki / m')`` and damping ``kd / (2 sqrt(ki m'))``.  With
    ``eigenvalue='mean'`` (or a number that is not an eigenvalue) the pair
    is placed for that *nominal* inertia and neither actual pair is exactly
    the requested one: the actual pairs bracket it (one faster, one slower);
    only ``-lam`` is then exact.  Use :func:`lyapunov_closed_loop_poles` to
    see all six poles.  With the default
    ``eigenvalue='max'`` the other direction is lighter (``m' <= m``), so its
    pair is at least as fast and at least as damped as the designed one.
    Any positive gains make all six frozen poles stable.

    Parameters
    ----------
    poles : sequence of 3 complex
        ``[p1, p2, p3]``: ``p1, p2`` a conjugate pair or two real poles,
        ``p3`` real; all with negative real parts.
    q_star : array_like of 2 float, optional
        Configuration at which ``D`` is frozen (default ``q_d(0) = (0, 0.5)``).
    model : ArmParams or array_like (2, 2), optional
        Arm parameters (default Table I) or ``D(q*)`` itself.
    eigenvalue : {'max', 'min', 'mean'} or float, optional
        Which inertia the pair is placed for: the largest or smallest
        eigenvalue of ``D*``, their mean (``trace / 2``), or a given positive
        value.  Default ``'max'``.
    simulate : bool, optional
        Also verify by simulating the *nonlinear* closed loop of controller
        (b) (``manipctl.simulate('lyapunov', ...)`` on the arm ``model``,
        default Table I) for ``t_final`` seconds under the work bounds, and
        raise if the tracking error does not decay.  Default False, because
        it costs a simulation and needs an ``ArmParams`` model (not a bare
        matrix); the Routh check of the frozen loop is always done.
    t_final : float, optional
        Simulated time in s when ``simulate`` (default 10).
    disturbance : sequence of 2 float, optional
        Constant disturbance in N m for the simulation (default zero).
    error_tol : float, optional
        Error (rad) over the last quarter below which the run counts as
        decayed (default 1e-3); otherwise the error must be below its peak
        over the first quarter.
    engine : {'block', 'fast'}, optional
        Simulation engine (default 'block').
    max_rhs_evals : int, optional
        Work bound of the simulation (default :data:`VERIFY_MAX_RHS_EVALS`).
    max_wall_time : float, optional
        Work bound of the simulation in s (default
        :data:`VERIFY_MAX_WALL_TIME`).

    Returns
    -------
    dict
        ``{'kd': float, 'ki': float, 'lam': float}``, verified: the frozen
        polynomial's roots contain the requested poles (the pair only when
        placed for an actual eigenvalue), its Routh array says stable and,
        with ``simulate=True``, the simulated error decays.

    Raises
    ------
    ValueError
        If there are not 3 poles, ``p1, p2`` are not conjugate, ``p3`` is not
        real, a pole is not in the open left half-plane, the eigenvalue choice
        is unknown, ``simulate`` is asked for with a matrix ``model``, or the
        verification fails (message ``verification failed: ...``).
    TypeError
        If a pole is not a number.

    Examples
    --------
    >>> g = lyapunov_gains_from_poles([-1, -1, -2], model=np.eye(2))
    >>> g                                        # the paper's gains with D* = I
    {'kd': 2.0, 'ki': 1.0, 'lam': 2.0}
    >>> g = lyapunov_gains_from_poles([-1.5, -1.5, -2], simulate=True)
    """
    if simulate and model is not None and not hasattr(model, "lumped"):
        raise ValueError("simulate=True needs an ArmParams model (or None for Table I), "
                         "not a mass matrix: the nonlinear arm cannot be simulated from D(q*)")
    p = _as_complex_list(poles)
    if len(p) != 3:
        raise ValueError(f"give 3 poles [p1, p2, -lam] (a pair and a real pole), got {len(p)}")
    pair = _check_conjugate_closed(p[:2])
    third = _check_conjugate_closed(p[2:])[0]
    if third.imag != 0:
        raise ValueError(f"the third pole (-lam) must be real, got {_fmt(third)}")
    _check_left_half_plane(pair + [third])
    d = frozen_mass_matrix(q_star, model)
    eig = np.linalg.eigvalsh(d)
    if isinstance(eigenvalue, str):
        choice = {"max": eig.max(), "min": eig.min(), "mean": eig.mean()}.get(eigenvalue)
        if choice is None:
            raise ValueError(f"eigenvalue must be 'max', 'min', 'mean' or a positive number, "
                             f"got {eigenvalue!r}")
        m = float(choice)
    else:
        m = _positive("eigenvalue", eigenvalue)
    kd = _real(-m * (pair[0] + pair[1]))
    ki = _real(m * pair[0] * pair[1])
    lam = -third.real
    gains = {"kd": kd, "ki": ki, "lam": lam}
    # verification: the requested poles are roots, and Routh says stable
    from .routh import routh_array
    coeffs = lyapunov_characteristic_polynomial(kd, ki, lam, model=d)
    scale = max(1.0, max(abs(z) for z in pair + [third]))
    placed = [third]
    if np.min(np.abs(eig - m)) <= 1e-12 * max(1.0, m):
        placed = pair + [third]
    for z in placed:
        val = np.polyval(coeffs, z)
        norm = np.polyval(np.abs(coeffs), abs(z))
        if abs(val) > 1e-8 * max(norm, 1.0) * scale:
            raise ValueError(f"verification failed: {_fmt(z)} is not a pole of the frozen "
                             f"loop (residual {abs(val):.3g})")
    r = routh_array(list(coeffs), tol=1e-12)
    if r.classification != "stable":
        raise ValueError(f"verification failed: the frozen loop is {r.classification}")
    if simulate:
        outcome = _simulate_and_classify(
            "lyapunov", gains, disturbance=disturbance, t_final=t_final, engine=engine,
            error_tol=error_tol, max_rhs_evals=max_rhs_evals, max_wall_time=max_wall_time,
            arm=model)
        if not outcome["decays"]:
            raise ValueError(f"verification failed: kd={kd:g}, ki={ki:g}, lam={lam:g}: "
                             f"{outcome['text']}; lengthen t_final for slow poles")
    return gains


# ----------------------------------------------------------------------------
# verification by simulation
# ----------------------------------------------------------------------------
def _simulate_and_classify(controller, gains, *, disturbance, t_final, engine, error_tol,
                           max_rhs_evals, max_wall_time, arm=None):
    """Simulate the nonlinear loop under work bounds; say whether the error decays."""
    from ..sim.engine import simulate as _simulate
    from ..errors import SimulationError
    kwargs = {} if arm is None else {"arm": arm, "model": arm}
    try:
        res = _simulate(controller, gains=gains, disturbance=tuple(disturbance),
                        t_final=t_final, engine=engine, max_rhs_evals=max_rhs_evals,
                        max_wall_time=max_wall_time, **kwargs)
    except SimulationError as exc:
        msg = " ".join(str(exc).split())
        return {"decays": False, "final_error": None, "peak_error": None, "diverged": None,
                "sim_error": msg, "text": f"simulation stopped ({msg})"}
    stable, last, peak = _classify_error(res.t, res.error, res.diverged, error_tol)
    text = (f"simulated error over {float(t_final):g} s "
            f"{'decays' if stable else 'does not decay'} "
            f"(final |e| {last:.3g} rad, peak {peak:.3g} rad"
            f"{', diverged' if res.diverged else ''})")
    return {"decays": bool(stable), "final_error": last, "peak_error": peak,
            "diverged": bool(res.diverged), "sim_error": None, "text": text}


# ----------------------------------------------------------------------------
# verification of a gain set for controller (a)
# ----------------------------------------------------------------------------
@dataclasses.dataclass
class GainReport:
    """Result of :func:`verify_gains`.

    Parameters
    ----------
    gains : dict
        ``{'kd', 'kp', 'ki'}`` checked.
    routh : RouthArray
        Routh array of ``s^3 + kd s^2 + kp s + ki`` (eq. 6).
    poles : ndarray
        Roots of that polynomial.
    simulated : bool
        Whether the nonlinear closed loop was simulated.
    final_error : float or None
        ``max |q_d - q|`` over the last quarter of the simulation.
    peak_error : float or None
        ``max |q_d - q|`` over the whole simulation.
    diverged : bool or None
        The simulation's divergence flag.
    sim_stable : bool or None
        The simulated tracking error *decays*: not diverged and the error
        over the last quarter is below ``error_tol`` or below its peak over
        the first quarter.  False also when the run was stopped
        (``sim_error``).  This is a finite-time check, not a proof: very slow
        (but stable) poles may not decay within ``t_final``.
    ok : bool
        Routh says stable and (if simulated) the simulated error decays.
    message : str
        One-line summary.
    t_final : float or None
        Simulated time in s (None if not simulated).
    sim_error : str or None
        Why the simulation stopped early (a work bound or solver failure,
        :class:`manipctl.errors.SimulationError`), else None.
    """

    gains: dict
    routh: object
    poles: np.ndarray
    simulated: bool = False
    final_error: float | None = None
    peak_error: float | None = None
    diverged: bool | None = None
    sim_stable: bool | None = None
    ok: bool = False
    message: str = ""
    t_final: float | None = None
    sim_error: str | None = None

    def __repr__(self):
        # a summary: the Routh array and the poles are attributes
        gains = ", ".join(f"{k}={v:g}" for k, v in self.gains.items())
        poles = ", ".join(f"{complex(p):.4g}".strip("()") for p in
                          np.asarray(self.poles).ravel()[:6])
        if not self.simulated:
            sim = "not run"
        elif self.sim_error is not None:
            sim = f"stopped ({self.sim_error})"
        else:
            sim = (f"{'decays' if self.sim_stable else 'does not decay'} over "
                   f"{self.t_final:g} s: final |e| {self.final_error:.3g}, "
                   f"peak {self.peak_error:.3g} rad")
        return "\n".join([
            f"<manipctl.GainReport {gains}: {'ok' if self.ok else 'not ok'}>",
            f"Routh:     {self.routh.classification}; poles {poles}",
            f"Simulated: {sim}"])

    def __str__(self):
        return self.message

    def verdict(self):
        """Return the verification verdict as a JSON-serialisable dict.

        Returns
        -------
        dict
            ``'routh'``: the Routh classification (``'stable'``, ...);
            ``'simulated'``: ``'decays'``, ``'does not decay'``,
            ``'stopped'`` (work bound or solver failure, see
            ``'sim_error'``) or ``'not run'``; when simulated also
            ``'t_final'`` (s), ``'final_error'`` and ``'peak_error'``
            (rad, None if stopped) and ``'diverged'``; ``'ok'``: bool.

        Examples
        --------
        >>> verify_gains(12, 21, 10, simulate=False).verdict()
        {'routh': 'stable', 'simulated': 'not run', 'ok': True}
        """
        out = {"routh": self.routh.classification}
        if not self.simulated:
            out["simulated"] = "not run"
        else:
            if self.sim_error is not None:
                out["simulated"] = "stopped"
                out["sim_error"] = self.sim_error
            else:
                out["simulated"] = "decays" if self.sim_stable else "does not decay"
            out["t_final"] = self.t_final

            def finite(x):
                return None if x is None or not math.isfinite(x) else float(x)
            out["final_error"] = finite(self.final_error)
            out["peak_error"] = finite(self.peak_error)
            out["diverged"] = self.diverged
        out["ok"] = bool(self.ok)
        return out


def _classify_error(t, err, diverged, error_tol):
    """Stable / unstable from an error history (2, N).

    Stable: not diverged, and the error over the last quarter of the run is
    below ``error_tol`` or below its peak over the first quarter (the loop
    forgets its initial error rather than amplifying it).  Comparing late
    windows with each other instead misjudges slow, lightly damped modes whose
    period exceeds the window.
    """
    err = np.abs(np.asarray(err, dtype=float))
    if diverged or not np.all(np.isfinite(err)):
        return False, float("inf"), float("inf")
    n = err.shape[-1]
    q1 = err[..., : max(1, n // 4)]
    q4 = err[..., 3 * n // 4:]
    last = float(q4.max()) if q4.size else float(err.max())
    first = float(q1.max())
    stable = last <= error_tol or last < first
    return stable, last, float(err.max())


def verify_gains(kd, kp, ki, *, simulate=True, t_final=10.0, disturbance=(0.0, 0.0),
                 error_tol=1e-3, engine="block", max_rhs_evals=VERIFY_MAX_RHS_EVALS,
                 max_wall_time=VERIFY_MAX_WALL_TIME):
    """Check a gain set of controller (a): Routh on eq. 6 and a nonlinear simulation.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of controller (a) (eq. 2-3, ``K = k I``).
    simulate : bool, optional
        Also simulate the nonlinear closed loop with
        ``manipctl.simulate('inverse-dynamics', ...)`` (default True).
    t_final : float, optional
        Simulated time in s (default 10).
    disturbance : sequence of 2 float, optional
        Constant disturbance ``d`` in N m (default zero: the error dynamics
        are then exactly those of eq. 6, driven by the initial error).
    error_tol : float, optional
        An error below this (rad) over the last quarter counts as decayed
        (default 1e-3).
    engine : {'block', 'fast'}, optional
        Simulation engine passed to ``manipctl.simulate`` (default 'block').
    max_rhs_evals : int, optional
        Work bound of the simulation: right-hand-side evaluations (default
        :data:`VERIFY_MAX_RHS_EVALS`).  A run that hits a work bound is
        reported (``sim_error``, verdict ``'stopped'``, ``ok`` False), not
        raised.
    max_wall_time : float, optional
        Work bound of the simulation: wall-clock seconds (default
        :data:`VERIFY_MAX_WALL_TIME`).

    Returns
    -------
    GainReport
        With the Routh array, poles, simulation summary, ``ok`` and
        :meth:`GainReport.verdict`.

    Raises
    ------
    ValueError
        If a gain is not finite, or (when simulating) is refused by the
        controller (e.g. above :data:`manipctl.laws.base.GAIN_LIMIT`).

    Examples
    --------
    >>> rep = verify_gains(12, 21, 10, simulate=False)
    >>> rep.ok, rep.routh.classification
    (True, 'stable')
    """
    from .routh import routh_array
    from .._validate import real_number
    try:
        vals = [real_number(n, v) for n, v in (("kd", kd), ("kp", kp), ("ki", ki))]
    except ValueError:
        vals = [math.nan]
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"gains must be finite, got kd={kd}, kp={kp}, ki={ki}")
    gains = {"kd": vals[0], "kp": vals[1], "ki": vals[2]}
    r = routh_array([1.0] + vals)
    poles = poles_from_gains(*vals)
    rep = GainReport(gains=gains, routh=r, poles=poles)
    routh_ok = r.classification == "stable"
    text = f"kd={vals[0]:g}, kp={vals[1]:g}, ki={vals[2]:g}: Routh says {r.classification}"
    if simulate:
        outcome = _simulate_and_classify(
            "inverse-dynamics", gains, disturbance=disturbance, t_final=t_final,
            engine=engine, error_tol=error_tol, max_rhs_evals=max_rhs_evals,
            max_wall_time=max_wall_time)
        rep.simulated = True
        rep.t_final = float(t_final)
        rep.final_error, rep.peak_error = outcome["final_error"], outcome["peak_error"]
        rep.diverged, rep.sim_stable = outcome["diverged"], outcome["decays"]
        rep.sim_error = outcome["sim_error"]
        text += "; " + outcome["text"]
        rep.ok = routh_ok and outcome["decays"]
    else:
        rep.ok = routh_ok
    rep.message = text
    return rep


# ----------------------------------------------------------------------------
# any law with a linear error model
# ----------------------------------------------------------------------------
def _lyapunov_rule(poles, **options):
    return lyapunov_gains_from_poles(poles, **options)


def _placement_rule(law):
    """The closed-form placement of one of the paper's laws, found by the object."""
    from ..laws import get_law
    rules = {get_law("inverse-dynamics"): lambda poles, **o: gains_from_poles(poles),
             get_law("lyapunov"): _lyapunov_rule}
    return rules.get(law)


def _affine_placement(law, poles, **options):
    """Match a characteristic polynomial that is affine in the gains.

    ``c(g) = c0 + M g`` is measured at the defaults and one step per gain,
    checked at a second point, and solved for the monic polynomial with
    roots `poles` (its leading coefficient must not depend on the gains,
    and its degree must equal the number of gains).
    """
    names = law.gain_names
    n = len(names)
    p = _check_conjugate_closed(_as_complex_list(poles))
    if len(p) != n:
        raise ValueError(f"law {law.name!r} has {n} gains ({', '.join(names)}): "
                         f"give {n} poles, got {len(p)}")
    _check_left_half_plane(p)
    g0 = dict(law.default_gains)

    def cp(g):
        c = np.asarray(law.characteristic_polynomial(g, **options), dtype=float)
        return c

    c0 = cp(g0)
    if c0.size - 1 != n:
        raise ValueError(
            f"law {law.name!r}: its characteristic polynomial has degree "
            f"{c0.size - 1} but the law has {n} gains, so coefficient matching cannot "
            "place its poles (and no closed-form placement is known for it)")
    cols = []
    for k, name in enumerate(names):
        g = dict(g0)
        step = max(1.0, abs(g0[name]))
        g[name] = g0[name] + step
        ck = cp(g)
        if ck.size != c0.size:
            raise ValueError(f"law {law.name!r}: the degree of its characteristic "
                             "polynomial depends on the gains; cannot place its poles")
        cols.append((ck - c0) / step)
    M = np.column_stack(cols)
    g1 = {k: v * 1.7 + 0.3 for k, v in g0.items()}
    c1 = cp(g1)
    pred = c0 + M @ np.array([g1[k] - g0[k] for k in names])
    scale = max(1.0, float(np.max(np.abs(c1))))
    if c1.size != c0.size or np.max(np.abs(c1 - pred)) > 1e-9 * scale \
            or np.max(np.abs(M[0])) > 1e-12 * max(1.0, abs(c0[0])):
        raise ValueError(
            f"law {law.name!r}: its characteristic polynomial is not affine in "
            "its gains with a fixed leading coefficient, so coefficient matching "
            "cannot place its poles (and no closed-form placement is known for it)")
    lead = c0[0]
    target = lead * np.real_if_close(np.poly(p), tol=1e6).real
    A = M[1:]
    if abs(np.linalg.det(A)) < 1e-14 * max(1.0, float(np.max(np.abs(A)))) ** n:
        raise ValueError(f"law {law.name!r}: its gains do not set the "
                         "coefficients of its characteristic polynomial independently")
    x = np.linalg.solve(A, target[1:] - c0[1:])
    gains = {name: float(g0[name] + x[k]) for k, name in enumerate(names)}
    for name, value in gains.items():
        if not math.isfinite(value):
            raise ValueError(f"gain {name} is not finite ({value}): the poles are too "
                             "large in magnitude")
    return gains


def place_gains(controller, poles, **options):
    """Gains of a law that put the poles of its linear error model at `poles`.

    Parameters
    ----------
    controller : str or ControlLaw
        A law with a linear error model (a name, ``FILE.py:NAME`` or
        ``pkg.mod:NAME``, resolved by :func:`manipctl.laws.get_law`).
    poles : sequence of complex
        Desired poles (conjugate pairs, open left half-plane).
    **options
        Passed to the placement (law (b): ``q_star``, ``model``,
        ``eigenvalue``; any other law: to its linear model).

    Returns
    -------
    dict
        The gains by name (not validated by the law: the caller checks
        them, e.g. against :data:`manipctl.laws.base.GAIN_LIMIT`).

    Raises
    ------
    ValueError
        If the law has no linear model, the poles are malformed, or no
        placement applies.

    Notes
    -----
    The paper's laws use their closed forms: (a) :func:`gains_from_poles`
    (eq. 6), (b) :func:`lyapunov_gains_from_poles` (the frozen model).  Any
    other law is placed by matching coefficients, which needs a
    characteristic polynomial
    (:meth:`manipctl.laws.ControlLaw.characteristic_polynomial`) of degree
    equal to the number of gains, affine in them, with a leading
    coefficient that does not depend on them (as for eq. 6).

    Examples
    --------
    >>> place_gains("inverse-dynamics", [-1, -1, -10])
    {'kd': 12.0, 'kp': 21.0, 'ki': 10.0}
    >>> g = place_gains("lyapunov", [-1, -1, -2], model=np.eye(2))
    >>> g
    {'kd': 2.0, 'ki': 1.0, 'lam': 2.0}
    """
    from ..laws import get_law
    law = get_law(controller)
    if not law.has_linear_model:
        raise ValueError(f"law {law.name!r} has no linear error model (a law "
                         "declares one with linear=LinearErrorModel(...)), so no poles to place")
    rule = _placement_rule(law)
    if rule is not None:
        return rule(poles, **options)
    return _affine_placement(law, poles, **options)


def verify_law_gains(controller, gains, *, simulate=True, t_final=10.0,
                     disturbance=(0.0, 0.0), error_tol=1e-3, engine="block",
                     max_rhs_evals=VERIFY_MAX_RHS_EVALS,
                     max_wall_time=VERIFY_MAX_WALL_TIME, **options):
    """Check a law's gain set: Routh on its characteristic polynomial, then a simulation.

    Parameters
    ----------
    controller : str or ControlLaw
        A law with a linear error model.
    gains : dict
        Gains (overriding the law's defaults; validated by the law).
    simulate : bool, optional
        Also simulate the nonlinear closed loop (default True).
    t_final : float, optional
        Simulated time in s (default 10).
    disturbance : sequence of 2 float, optional
        Constant disturbance in N m (default zero).
    error_tol : float, optional
        Error (rad) over the last quarter below which the run counts as
        decayed (default 1e-3).
    engine : {'block', 'fast'}, optional
        Simulation engine (default 'block').
    max_rhs_evals : int, optional
        Work bound of the simulation (default :data:`VERIFY_MAX_RHS_EVALS`).
    max_wall_time : float, optional
        Work bound of the simulation in s (default
        :data:`VERIFY_MAX_WALL_TIME`).
    **options
        Passed to the law's linear model.

    Returns
    -------
    GainReport
        As :func:`verify_gains`; ``routh`` is the Routh array of the law's
        characteristic polynomial (its classification is
        :func:`manipctl.design.routh.routh_verdict`'s).

    Raises
    ------
    ValueError
        If the law has no linear model or refuses the gains.

    Examples
    --------
    >>> verify_law_gains("lyapunov", {"kd": 2, "ki": 1, "lam": 2},
    ...                  simulate=False).verdict()
    {'routh': 'stable', 'simulated': 'not run', 'ok': True}
    """
    from ..laws import get_law
    from .routh import routh_array
    law = get_law(controller)
    if not law.has_linear_model:
        raise ValueError(f"law {law.name!r} has no linear error model (a law "
                         "declares one with linear=LinearErrorModel(...))")
    g = law.validate_gains(gains)
    cp = np.asarray(law.characteristic_polynomial(g, **options), dtype=float)
    r = routh_array(list(cp))
    roots = np.roots(cp).astype(complex) if cp.size > 1 else np.array([], complex)
    rep = GainReport(gains=g, routh=r, poles=roots[np.lexsort((roots.imag, roots.real))])
    routh_ok = r.classification == "stable"
    text = (", ".join(f"{k}={v:g}" for k, v in g.items())
            + f": Routh says {r.classification}")
    if simulate:
        outcome = _simulate_and_classify(
            law, g, disturbance=disturbance, t_final=t_final, engine=engine,
            error_tol=error_tol, max_rhs_evals=max_rhs_evals,
            max_wall_time=max_wall_time)
        rep.simulated = True
        rep.t_final = float(t_final)
        rep.final_error, rep.peak_error = outcome["final_error"], outcome["peak_error"]
        rep.diverged, rep.sim_stable = outcome["diverged"], outcome["decays"]
        rep.sim_error = outcome["sim_error"]
        text += "; " + outcome["text"]
        rep.ok = routh_ok and outcome["decays"]
    else:
        rep.ok = routh_ok
    rep.message = text
    return rep

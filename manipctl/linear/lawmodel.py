"""The linear error model any control law may declare, analysed and checked.

A law declares its model in its own file as plain data,
``linear=LinearErrorModel(...)`` (:mod:`manipctl.laws.linear`): the
coefficients of the per-joint transfer function from a disturbance to the
tracking error in terms of its gains -- eq. 6 for law (a), the frozen model
of eq. 10 for (b) -- and the stability conditions of its characteristic
polynomial (or, the older form, a function returning the transfer function,
``@law.linear_model``).  This module builds python-control objects from that
declaration when asked; it changes no law.  Everything here asks the law
object, never its name:

* :func:`law_error_model` -- the law, its validated gains and its model;
* :func:`analyze_law_error_model` -- poles, zeros, the exact Routh verdict
  of the characteristic polynomial (the model's denominator,
  :meth:`~manipctl.laws.ControlLaw.characteristic_polynomial`), damping,
  DC gain and final value, as JSON-ready data (``manipctl errortf
  --law NAME``);
* :func:`law_linearization_check` -- the linear model against the nonlinear
  loop: ``ct.linearize`` of the closed loop held at a set point must have
  every root of the model's characteristic polynomial among its poles
  (``manipctl compare --law NAME``).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import control as ct
import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = [
    "law_error_model",
    "analyze_law_error_model",
    "LawLinearizationCheck",
    "law_linearization_check",
    "law_checks",
    "model_accepts",
]


def _law(controller):
    from ..laws import get_law
    law = get_law(controller)
    if not law.has_linear_model:
        raise ValueError(
            f"law {law.name!r} has no linear error model (a law declares "
            "one with linear=LinearErrorModel(...), see manipctl.laws.linear)")
    return law


def law_error_model(controller, gains=None, **options):
    """A law, its complete gains and its linear error model.

    Parameters
    ----------
    controller : str or ControlLaw
        A law, its registered name, ``FILE.py:NAME`` or ``pkg.mod:NAME``
        (resolved by :func:`manipctl.laws.get_law`).
    gains : dict, optional
        Gains overriding the law's defaults (validated by the law).
    **options
        Passed to the law's model (e.g. ``q_star`` for law (b)).

    Returns
    -------
    law : ControlLaw
    gains : dict
        The complete, validated gain set.
    model : control.TransferFunction
        The model, as the law's hook returns it.

    Raises
    ------
    ValueError
        If the law declares no linear model (one line naming the law), the
        gains are refused, or the model is not a continuous-time
        ``control.TransferFunction``.

    Notes
    -----
    Law (a)'s model is eq. 6, ``s / (s^3 + kd s^2 + kp s + ki)``
    (:func:`manipctl.linear.error_tf`); law (b)'s is the frozen 2x2 model
    from d to e (:func:`manipctl.linear.lyapunov_tf`).

    Examples
    --------
    >>> from manipctl.linear import law_error_model
    >>> law, g, G = law_error_model("inverse-dynamics")
    >>> G.den[0][0].tolist()
    [1.0, 12.0, 21.0, 10.0]
    """
    law = _law(controller)
    gains = law.validate_gains(gains)
    model = law.error_tf(gains, **options)
    if not isinstance(model, ct.TransferFunction):
        raise ValueError(
            f"the linear model of {law.name!r} must return a "
            f"control.TransferFunction, got {type(model).__name__}")
    if not ct.isctime(model, strict=False):
        raise ValueError(f"the linear model of {law.name!r} must be continuous-time")
    return law, gains, model


def _pair(z):
    z = complex(z)
    return [float(z.real), float(z.imag)]


def _roots(poly):
    from .errortf import _polish_multiple_roots
    poly = np.asarray(poly, dtype=float)
    if poly.size < 2:
        return np.array([], dtype=complex)
    roots = _polish_multiple_roots(poly, np.roots(poly).astype(complex))
    return np.array(sorted(roots, key=lambda p: (p.real, p.imag)))


def _coeffs(c):
    return [float(x) for x in np.atleast_1d(np.asarray(c, dtype=float))]


def analyze_law_error_model(controller, gains=None, **options):
    """Everything about a law's linear error model, as JSON-ready data.

    Parameters
    ----------
    controller : str or ControlLaw
        A law with a linear model (see :func:`law_error_model`).
    gains : dict, optional
        Gains overriding the law's defaults.
    **options
        Passed to the law's model.

    Returns
    -------
    dict
        ``law``, ``gains``, ``inputs``, ``outputs``, ``entries``
        (``[[{"numerator": [...], "denominator": [...]}, ...], ...]`` per
        output and input), ``characteristic_polynomial`` (highest power
        first), ``poles`` (its roots, ``[[re, im], ...]``), ``zeros`` (of a
        SISO model; None for a matrix), ``routh`` (the verdict
        ``'stable'``, ``'marginal'`` or ``'unstable'``), ``stable``,
        ``marginal``, ``damping`` (rows of :class:`DampingRow`),
        ``dc_gain`` (``G(0)``, rows per output; None unless stable),
        ``final_value_valid`` and ``final_value_reason`` (the final value
        theorem for a step disturbance: ``e(inf) = G(0) d``).

    Raises
    ------
    ValueError
        As :func:`law_error_model`.

    Notes
    -----
    Stability is the exact verdict of
    :func:`manipctl.design.routh.routh_verdict` on the characteristic
    polynomial, the one every entry point uses; the roots are only
    reported.  So for law (a) with ``kd = 3, kp = 0.1, ki = 0.3`` the
    verdict is ``'marginal'`` (``3 * 1/10 = 3/10``), whatever the
    floating-point roots say.

    Examples
    --------
    >>> from manipctl.linear import analyze_law_error_model
    >>> out = analyze_law_error_model("inverse-dynamics", {"kd": 3, "kp": 0.1, "ki": 0.3})
    >>> out["routh"], out["final_value_valid"]
    ('marginal', False)
    >>> analyze_law_error_model("lyapunov")["routh"]
    'stable'
    """
    from ..design.routh import routh_verdict
    from .errortf import damping_table
    law, gains, G = law_error_model(controller, gains, **options)
    cp = law.characteristic_polynomial(gains, **options)
    verdict = routh_verdict(list(cp)) if cp.size > 1 else "stable"
    stable = verdict == "stable"
    entries = [[{"numerator": _coeffs(G.num[i][j]),
                 "denominator": _coeffs(G.den[i][j])}
                for j in range(G.ninputs)] for i in range(G.noutputs)]
    siso = G.ninputs == 1 and G.noutputs == 1
    zeros = None
    if siso:
        zeros = [_pair(z) for z in ct.zeros(G)]
    poles = _roots(cp)
    rows = []
    if poles.size:
        for p in poles:
            w = float(abs(p))
            z = -p.real / w if w > 0 else float("nan")
            rows.append({"pole": _pair(p), "wn": w,
                         "zeta": None if math.isnan(z) else float(z)})
        rows.sort(key=lambda r: (r["wn"], r["pole"][1]))
    if siso:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            rows = [r.as_dict() for r in damping_table(G)] or rows
    if stable:
        gain = np.asarray(ct.dcgain(G), dtype=float).reshape(G.noutputs, G.ninputs)
        dc = gain.tolist()
        why = ("Routh: every root of the characteristic polynomial in the open left "
               "half-plane; e(inf) = G(0) d")
    else:
        dc = None
        why = (f"Routh verdict {verdict}: the error does not settle, the final value "
               "theorem does not apply")
    return {
        "law": law.name,
        "gains": gains,
        "inputs": list(G.input_labels),
        "outputs": list(G.output_labels),
        "entries": entries,
        "characteristic_polynomial": _coeffs(cp),
        "poles": [_pair(p) for p in poles],
        "zeros": zeros,
        "routh": verdict,
        "stable": stable,
        "marginal": verdict == "marginal",
        "damping": rows,
        "dc_gain": dc,
        "final_value_valid": stable,
        "final_value_reason": why,
    }


@dataclasses.dataclass
class LawLinearizationCheck:
    """A law's linear model against ``ct.linearize`` of its nonlinear loop.

    Attributes
    ----------
    controller : str
        Law name.
    gains : dict
        The gains.
    q_star : ndarray
        The set point the loop is held at.
    x_eq : ndarray
        The state linearized about: ``(q*, 0, law states 0)``.
    equilibrium_residual : float
        ``max |f(x_eq, 0)|`` (0 for a true rest state).
    poles : ndarray of complex
        Eigenvalues of the linearization.
    model_poles : ndarray of complex
        Roots of the model's characteristic polynomial.
    pole_errors : ndarray
        Distance of each model pole to its partner among `poles` (pairing
        one to one, minimising the total distance).
    routh : str
        The exact Routh verdict on the model's characteristic polynomial.
    """

    controller: str
    gains: dict
    q_star: np.ndarray
    x_eq: np.ndarray
    equilibrium_residual: float
    poles: np.ndarray
    model_poles: np.ndarray
    pole_errors: np.ndarray
    routh: str

    @property
    def max_pole_error(self):
        """Largest relative pole distance ``|p - p_lin| / max(1, |p|)``."""
        if not self.pole_errors.size:
            return 0.0
        scale = np.maximum(1.0, np.abs(self.model_poles))
        return float(np.max(self.pole_errors / scale))

    def passed(self, tol=1e-4, residual_tol=1e-8):
        """True if the loop rests at ``x_eq`` and has every model pole.

        Parameters
        ----------
        tol : float
            Tolerance on :attr:`max_pole_error` (loose enough for repeated
            roots, which move by ``~ sqrt(rounding)``).
        residual_tol : float
            Largest :attr:`equilibrium_residual` accepted.

        Returns
        -------
        bool
        """
        return bool(self.equilibrium_residual <= residual_tol
                    and self.max_pole_error <= tol)

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        return {
            "law": self.controller,
            "gains": dict(self.gains),
            "q_star": [float(x) for x in self.q_star],
            "poles": [_pair(p) for p in self.poles],
            "model_poles": [_pair(p) for p in self.model_poles],
            "max_pole_error": self.max_pole_error,
            "equilibrium_residual": float(self.equilibrium_residual),
            "routh": self.routh,
            "passed": self.passed(),
        }


def law_linearization_check(controller, gains=None, q_star=None, arm=None,
                            eps=1e-6, **options):
    """Does the nonlinear loop of a law have the poles of its linear model?

    The law's block closes the loop with the arm (a perfect model), held at
    the set point ``q*`` with ``d = 0``; ``ct.linearize`` about the rest
    state ``(q*, 0, law states 0)`` gives the poles of the nonlinear loop
    there.  Every root of the model's characteristic polynomial must be one
    of them (a per-joint model's roots once per joint; the loop may have
    more poles than the model, which then is a factor).

    Parameters
    ----------
    controller : str or ControlLaw
        A law with a linear model (see :func:`law_error_model`).
    gains : dict, optional
        Gains overriding the law's defaults.
    q_star : array_like, optional
        Set point (default ``q_d(0)`` of eq. 22).
    arm : ArmParams, optional
        True arm and controller model (default Table I).
    eps : float
        Finite-difference step of :func:`control.linearize`.
    **options
        Passed to the law's model besides ``q_star`` (law (b) takes
        ``q_star`` and ``arm`` too, and gets them).

    Returns
    -------
    LawLinearizationCheck

    Raises
    ------
    ValueError
        As :func:`law_error_model`, or for a law whose block is sampled.

    Notes
    -----
    A model that is right only for some arm (say eq. 6 written for a law
    that compensates gravity but not inertia) fails this check: that is
    what it is for.  A rest state that is not an equilibrium (a law whose
    states must be nonzero at rest) is reported by
    :attr:`~LawLinearizationCheck.equilibrium_residual` and fails too.

    Examples
    --------
    >>> from manipctl.linear import law_linearization_check
    >>> law_linearization_check("lyapunov").passed()
    True
    """
    from ..model.reference import SetPoint
    from ..model.two_link import ArmParams
    from ..sim.block import closed_loop
    from ..design.routh import routh_verdict
    from .frozen import _arm, _q_star
    law, gains, _ = law_error_model(controller, gains)
    arm = _arm(arm)
    q = _q_star(q_star)
    takes = set(law.model_options)
    opts = dict(options)
    if "q_star" in takes:
        opts.setdefault("q_star", q)
    if "arm" in takes and isinstance(arm, ArmParams):
        opts.setdefault("arm", arm)
    opts = {k: v for k, v in opts.items() if k in takes}
    cp = law.characteristic_polynomial(gains, **opts)
    if law.is_sampled(gains):
        raise ValueError(
            f"law {law.name!r} is sampled for these gains: a discrete "
            "block cannot be linearized against a continuous model")
    ctrl = law.system(gains, model=arm)
    sys = closed_loop(ctrl, arm=arm, reference=SetPoint(tuple(q)))
    n = arm.n
    x_eq = np.concatenate([q, np.zeros(n), np.zeros(law.n_states(n))])
    u_eq = np.zeros(sys.ninputs)
    resid = float(np.max(np.abs(sys.dynamics(0.0, x_eq, u_eq))))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lin = ct.linearize(sys, x_eq, u_eq, eps=eps)
    poles = np.linalg.eigvals(np.asarray(lin.A, dtype=float))
    poles = np.array(sorted(poles, key=lambda z: (z.real, z.imag)))
    model_poles = _roots(cp)
    if model_poles.size:
        cost = np.abs(model_poles[:, None] - poles[None, :])
        rows, cols = linear_sum_assignment(cost)
        errors = np.full(model_poles.size, np.inf)
        errors[rows] = cost[rows, cols]
    else:
        errors = np.zeros(0)
    verdict = routh_verdict(list(cp)) if cp.size > 1 else "stable"
    return LawLinearizationCheck(
        controller=law.name, gains=gains, q_star=q, x_eq=x_eq,
        equilibrium_residual=resid, poles=poles, model_poles=model_poles,
        pole_errors=errors, routh=verdict)


def law_checks(controller):
    """The linear-vs-nonlinear checks that apply to a law.

    Parameters
    ----------
    controller : str or ControlLaw
        A law with a linear model (see :func:`law_error_model`).

    Returns
    -------
    tuple of str
        Names of checks, in the order ``manipctl compare`` runs them:
        ``'exactness'`` (:func:`exactness_check`), ``'residual'``
        (:func:`harmonic_residual_check`), ``'lyapunov'``
        (:func:`lyapunov_check`), ``'linearization'``
        (:func:`linearization_check`, against the closed-form poles) and
        ``'model_linearization'`` (:func:`law_linearization_check`, any
        law).

    Raises
    ------
    ValueError
        If the law declares no linear model.

    Notes
    -----
    The paper's laws (a) and (b) have closed-form checks derived in
    :mod:`manipctl.linear.checks` (eq. 6 exact under a constant delta; the
    harmonic residual; the frozen model of eq. 10 with ``d_hat -> d``);
    they are found by the law *object* (the registered one), so a user law
    named like them does not inherit them.  Every other law with a model
    gets the generic check.

    Examples
    --------
    >>> from manipctl.linear import law_checks
    >>> law_checks("inverse-dynamics")
    ('exactness', 'residual', 'linearization')
    >>> law_checks("lyapunov")
    ('lyapunov', 'linearization')
    """
    from ..laws import get_law
    law = _law(controller)
    closed_form = {get_law("inverse-dynamics"): ("exactness", "residual", "linearization"),
                   get_law("lyapunov"): ("lyapunov", "linearization")}
    return closed_form.get(law, ("model_linearization",))


def model_accepts(controller, option):
    """Whether a law's linear model names the keyword `option` (e.g. ``q_star``).

    Parameters
    ----------
    controller : str or ControlLaw
        A law with a linear model (see :func:`law_error_model`).
    option : str
        Keyword name.

    Returns
    -------
    bool
        True only if the model's hook has a parameter of that name (a
        catch-all ``**options`` does not count: it would ignore it).

    Raises
    ------
    ValueError
        If the law declares no linear model.

    Notes
    -----
    The command line uses it to refuse ``--q-star`` for a model that does
    not depend on a configuration (eq. 6) rather than ignore it.

    Examples
    --------
    >>> from manipctl.linear import model_accepts
    >>> model_accepts("lyapunov", "q_star"), model_accepts("inverse-dynamics", "q_star")
    (True, False)
    """
    return option in _law(controller).model_options

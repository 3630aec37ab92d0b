"""Linear models about a configuration: controller (b) frozen at q*, and
``ct.linearize`` of the full nonlinear closed loop about an equilibrium.

Controller (b) (eq. 23) with a perfect model gives eq. 10,
``D(q) sigma' + C(q, q') sigma + K_D sigma = d - d_hat``, with
``d_hat' = K_I sigma`` and ``e' = -Lambda e + sigma``.  Frozen at a
configuration ``q*`` and dropping the ``C sigma`` term (``C`` is linear in
``q'``, so ``C sigma`` is second order near rest), the Laplace transform with
zero initial conditions is

.. math::

    \\left(D(q^*) s + K_D + \\frac{K_I}{s}\\right) \\Sigma(s) = d(s),\\qquad
    E(s) = \\frac{\\Sigma(s)}{s + \\lambda},\\qquad
    \\hat d(s) = \\frac{K_I}{s}\\Sigma(s).

With ``D* = V diag(mu) V'`` the loop decouples in the eigenbasis of ``D*``,
so its poles are, in closed form, the roots of ``mu_j s^2 + kd s + ki`` and
``-lambda`` (twice).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import control as ct
import numpy as np

from scipy.optimize import linear_sum_assignment

from .._validate import float_array
from ..model.two_link import ArmParams, mass_matrix
from ..sim.block import closed_loop
from ..laws import get_law
from ..laws.lyapunov import (frozen_characteristic, frozen_configuration, frozen_pairs,
                             frozen_quartic, frozen_transfer)
from ..model.reference import SetPoint
from .errortf import _polish_multiple_roots

__all__ = [
    "default_q_star",
    "lyapunov_linear_model",
    "lyapunov_tf",
    "lyapunov_poles",
    "lyapunov_polynomial",
    "closed_loop_equilibrium",
    "linearize_closed_loop",
    "linearize_checked",
    "analytic_closed_loop_poles",
    "LinearizationCheck",
    "linearization_check",
    "match_poles",
]


def default_q_star():
    """The default freezing configuration: the start of eq. 22, ``q_d(0) = (0, 0.5)``.

    Returns
    -------
    ndarray, shape (2,)

    Notes
    -----
    Eq. 22: ``q_d(t) = 0.5 [sin t, cos t]``, so ``q_d(0) = (0, 0.5)``.

    Examples
    --------
    >>> from manipctl.linear import default_q_star
    >>> default_q_star().tolist()
    [0.0, 0.5]
    """
    return frozen_configuration(None)


def _arm(arm):
    if arm is None:
        return ArmParams()
    if not isinstance(arm, ArmParams):
        raise TypeError(f"arm must be an ArmParams, got {type(arm).__name__}")
    return arm


def _q_star(q_star):
    return frozen_configuration(q_star)


def _vec2(name, value):
    try:
        v = float_array(name, value).reshape(-1)
    except TypeError:
        raise TypeError(f"{name} must be 2 real numbers, got {value!r}") \
            from None
    if v.shape != (2,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be 2 finite numbers, got {value!r}")
    return v


# The one frozen model of (b) -- D(q*), its determinant polynomial, its pole
# pairs, its transfer matrices -- is law (b)'s declaration
# (manipctl.laws.lyapunov); this module builds python-control objects from it.


def lyapunov_linear_model(kd=2.0, ki=1.0, lam=2.0, q_star=None, arm=None):
    """State-space model of controller (b) frozen at ``q*`` (eq. 10 and 23).

    ==========  =====================================================
    states      ``sigma[0..1]``, ``dhat[0..1]``, ``e[0..1]``
    inputs      ``d[0..1]`` (torque disturbance, N m)
    outputs     ``e[0..1]`` (rad), ``dhat[0..1]`` (N m), ``sigma[0..1]``
    ==========  =====================================================

    Parameters
    ----------
    kd, ki, lam : float
        Gains of controller (b): ``K_D = kd I``, ``K_I = ki I``,
        ``Lambda = lam I`` (paper: 2, 1, 2).
    q_star : array_like, shape (2,), optional
        Configuration at which ``D(q)`` is frozen (default ``q_d(0)`` of
        eq. 22, :func:`default_q_star`).
    arm : ArmParams, optional
        The arm (default Table I); the controller's model is assumed perfect.

    Returns
    -------
    control.StateSpace

    Notes
    -----
    ``D* sigma' = -kd sigma - dhat + d`` (eq. 10 with ``d~ = d - dhat``, eq. 9),
    ``dhat' = ki sigma`` (eq. 23), ``e' = -lam e + sigma`` (definition of
    sigma in eq. 23).  It is the linearization of the closed loop about rest
    at ``q*`` with ``dhat = d``: see :func:`linearization_check`.

    Examples
    --------
    >>> from manipctl.linear import lyapunov_linear_model
    >>> lyapunov_linear_model().nstates
    6
    """
    g = get_law("lyapunov").validate_gains({"kd": kd, "ki": ki, "lam": lam})
    D = mass_matrix(_arm(arm), _q_star(q_star))
    Di = np.linalg.inv(D)
    I2, Z = np.eye(2), np.zeros((2, 2))
    A = np.block([[-g["kd"] * Di, -Di, Z],
                  [g["ki"] * I2, Z, Z],
                  [I2, Z, -g["lam"] * I2]])
    B = np.vstack([Di, Z, Z])
    C = np.block([[Z, Z, I2], [Z, I2, Z], [I2, Z, Z]])
    Dm = np.zeros((6, 2))
    return ct.ss(A, B, C, Dm, inputs=["d[0]", "d[1]"],
                 outputs=["e[0]", "e[1]", "dhat[0]", "dhat[1]",
                          "sigma[0]", "sigma[1]"],
                 states=["sigma[0]", "sigma[1]", "dhat[0]", "dhat[1]",
                         "e[0]", "e[1]"], name="lyapunov_frozen")


def lyapunov_polynomial(kd=2.0, ki=1.0, q_star=None, arm=None):
    """``det(D(q*) s^2 + kd s + ki)``, the sigma/d_hat part of the poles of (b).

    Parameters
    ----------
    kd, ki : float
        Gains of controller (b).
    q_star : array_like, shape (2,), optional
        Freezing configuration (default ``q_d(0)``).
    arm : ArmParams, optional
        The arm (default Table I).

    Returns
    -------
    ndarray, shape (5,)
        Quartic coefficients, highest power first.

    Notes
    -----
    ``(D11 s^2 + kd s + ki)(D22 s^2 + kd s + ki) - D12^2 s^4``: the
    determinant of the 2x2 polynomial matrix of eq. 10 multiplied by ``s``.

    Examples
    --------
    >>> from manipctl.linear import lyapunov_polynomial
    >>> lyapunov_polynomial().shape
    (5,)
    """
    g = get_law("lyapunov").validate_gains({"kd": kd, "ki": ki})
    D = mass_matrix(_arm(arm), _q_star(q_star))
    return frozen_quartic(D, g["kd"], g["ki"])


def lyapunov_poles(kd=2.0, ki=1.0, lam=2.0, q_star=None, arm=None):
    """Closed-form poles of the frozen controller-(b) model.

    Parameters
    ----------
    kd, ki, lam : float
        Gains of controller (b).
    q_star : array_like, shape (2,), optional
        Freezing configuration (default ``q_d(0)``).
    arm : ArmParams, optional
        The arm (default Table I).

    Returns
    -------
    ndarray of complex, shape (6,)
        ``(-kd +- sqrt(kd^2 - 4 mu_j ki)) / (2 mu_j)`` for the two eigenvalues
        ``mu_j`` of ``D(q*)``, then ``-lam`` twice; sorted by real part.

    Notes
    -----
    Because ``K_D`` and ``K_I`` are multiples of the identity, ``D* s^2 +
    kd s + ki = V (diag(mu) s^2 + kd s + ki) V'`` with ``V`` orthogonal: the
    quartic :func:`lyapunov_polynomial` factors into two quadratics.

    Examples
    --------
    >>> from manipctl.linear import lyapunov_poles
    >>> int((abs(lyapunov_poles() + 2) < 1e-12).sum())
    2
    """
    g = get_law("lyapunov").validate_gains({"kd": kd, "ki": ki, "lam": lam})
    _, pairs = frozen_pairs(mass_matrix(_arm(arm), _q_star(q_star)),
                             g["kd"], g["ki"])
    poles = [complex(p) for pair in pairs for p in pair]
    poles += [complex(-g["lam"]), complex(-g["lam"])]
    return np.array(sorted(poles, key=lambda p: (p.real, p.imag)))


def lyapunov_tf(kd=2.0, ki=1.0, lam=2.0, q_star=None, arm=None,
                output="e"):
    """2x2 transfer matrix of the frozen controller-(b) model, from d.

    Parameters
    ----------
    kd, ki, lam : float
        Gains of controller (b).
    q_star : array_like, shape (2,), optional
        Freezing configuration (default ``q_d(0)``).
    arm : ArmParams, optional
        The arm (default Table I).
    output : {'e', 'dhat', 'sigma'}
        Which signal: tracking error ``e = s P(s)^-1 / (s + lam)``,
        estimate ``dhat = ki P(s)^-1`` or ``sigma = s P(s)^-1``, with
        ``P(s) = D* s^2 + kd s + ki``.

    Returns
    -------
    control.TransferFunction
        MIMO, inputs ``d[0..1]``; each entry over ``det P(s)`` (times
        ``s + lam`` for ``e``), built from the adjugate of ``P`` -- an
        independent derivation of :func:`lyapunov_linear_model`.

    Notes
    -----
    From ``(D* s + K_D + K_I / s) Sigma = d`` (eq. 10 frozen):
    ``Sigma = s P(s)^-1 d``.  ``dhat(s) = K_I Sigma / s`` has DC gain
    ``ki P(0)^-1 = I``: the estimate converges to d.

    Examples
    --------
    >>> import numpy as np
    >>> from manipctl.linear import lyapunov_tf
    >>> np.allclose(lyapunov_tf(output="dhat")(0), np.eye(2))
    True
    """
    g = get_law("lyapunov").validate_gains({"kd": kd, "ki": ki, "lam": lam})
    if output not in ("e", "dhat", "sigma"):
        raise ValueError(
            f"output must be 'e', 'dhat' or 'sigma', got {output!r}")
    law = get_law("lyapunov")
    num, dens = frozen_transfer(law.gains_tuple(g), q_star=q_star, arm=_arm(arm),
                                output=output)
    return ct.tf(num, dens, inputs=["d[0]", "d[1]"],
                 outputs=[f"{output}[0]", f"{output}[1]"],
                 name=f"lyapunov_frozen_{output}")


def closed_loop_equilibrium(controller="inverse-dynamics", gains=None,
                            q_star=None, disturbance=(0.0, 0.0), arm=None):
    """Equilibrium of the nonlinear closed loop held at a set point ``q*``.

    Parameters
    ----------
    controller : {'inverse-dynamics', 'lyapunov'}
        Law (a) or (b).
    gains : dict, optional
        Gains overriding the paper's.
    q_star : array_like, shape (2,), optional
        Set point (default ``q_d(0)`` of eq. 22).
    disturbance : array_like, shape (2,)
        Constant torque disturbance d in N m.
    arm : ArmParams, optional
        True arm and controller model (perfect model; default Table I).

    Returns
    -------
    x_eq : ndarray, shape (6,)
        ``(q*, 0, 0, controller states)``: for (a) the integrator state
        ``z = -D(q*)^-1 d / ki`` (so that ``ki z + delta = 0``); for (b)
        ``dhat = d``.
    u_eq : ndarray, shape (2,)
        The input, ``d``.

    Notes
    -----
    From eq. 4 at rest: ``K_I * integral(q~) = delta`` (a), and eq. 10 at
    ``sigma = 0``: ``d~ = 0`` (b).

    Examples
    --------
    >>> from manipctl.linear import closed_loop_equilibrium
    >>> x, u = closed_loop_equilibrium("lyapunov", disturbance=(1.0, 0.5))
    >>> x[4:].tolist()
    [1.0, 0.5]
    """
    arm = _arm(arm)
    q = _q_star(q_star)
    d = _vec2("disturbance", disturbance)
    if controller == "inverse-dynamics":
        g = get_law(controller).validate_gains(gains)
        z = -np.linalg.solve(mass_matrix(arm, q), d) / g["ki"]
    elif controller == "lyapunov":
        get_law(controller).validate_gains(gains)
        z = d.copy()
    else:
        raise ValueError(
            "closed_loop_equilibrium supports 'inverse-dynamics' and "
            f"'lyapunov', got {controller!r}")
    return np.concatenate([q, [0.0, 0.0], z]), d


def linearize_closed_loop(controller="inverse-dynamics", gains=None,
                          q_star=None, disturbance=(0.0, 0.0), arm=None,
                          eps=1e-6):
    """``ct.linearize`` of the full nonlinear closed loop about its equilibrium.

    Parameters
    ----------
    controller : {'inverse-dynamics', 'lyapunov'}
        Law (a) or (b).
    gains : dict, optional
        Gains overriding the paper's.
    q_star : array_like, shape (2,), optional
        Set point (default ``q_d(0)``).
    disturbance : array_like, shape (2,)
        Constant torque disturbance d in N m (the input of the loop).
    arm : ArmParams, optional
        True arm and controller model (default Table I).
    eps : float
        Finite-difference step of :func:`control.linearize`.

    Returns
    -------
    linsys : control.StateSpace
        Inputs ``d[0..1]``, outputs those of
        :func:`manipctl.sim.block.closed_loop`, states arm then controller.
    x_eq : ndarray, shape (6,)
        The equilibrium (:func:`closed_loop_equilibrium`).

    Notes
    -----
    The loop is :func:`manipctl.sim.block.closed_loop` with a
    :class:`~manipctl.model.reference.SetPoint` reference at ``q*`` and the torque
    disturbance as input.  python-control differentiates it by forward
    differences of step `eps`.

    Examples
    --------
    >>> from manipctl.linear import linearize_closed_loop
    >>> lin, x = linearize_closed_loop()
    >>> lin.nstates
    6
    """
    arm = _arm(arm)
    g = get_law(controller).validate_gains(gains)
    x_eq, u_eq = closed_loop_equilibrium(controller, g, q_star, disturbance,
                                         arm)
    ctrl = get_law(controller).system(g, model=arm)
    sys = closed_loop(ctrl, arm=arm, reference=SetPoint(tuple(x_eq[:2])),
                      disturbance="torque")
    lin = linearize_checked(sys, x_eq, u_eq, eps=eps)
    return lin, x_eq


def linearize_checked(sys, xeq, ueq=None, tol=1e-8, eps=1e-6):
    """``ct.linearize`` that warns when the point is not an equilibrium.

    A linearization about a point where ``f(x, u) != 0`` describes the
    motion through that point, not small deviations from a rest state; its
    poles then say nothing about stability.

    Parameters
    ----------
    sys : control.NonlinearIOSystem
        A continuous-time system, e.g. :func:`manipctl.sim.block.closed_loop`.
    xeq : array_like
        State to linearize about.
    ueq : array_like, optional
        Input (default zero).
    tol : float
        Largest ``||f(xeq, ueq)||`` accepted as an equilibrium.
    eps : float
        Finite-difference step of :func:`control.linearize`.

    Returns
    -------
    control.StateSpace

    Warns
    -----
    ManipctlWarning
        If ``||f(xeq, ueq)|| > tol``.

    Notes
    -----
    The check evaluates the system's own right-hand side at the point, so it
    holds for any block diagram, not only the paper's loops.

    Examples
    --------
    >>> import manipctl as mc
    >>> from manipctl.linear import linearize_checked
    >>> loop = mc.closed_loop(mc.make_controller("lyapunov"),
    ...                       reference=mc.SetPoint((0.0, 0.5)))
    >>> x_eq, _ = closed_loop_equilibrium("lyapunov", q_star=(0.0, 0.5))
    >>> linearize_checked(loop, x_eq).nstates
    6
    """
    from ..errors import ManipctlWarning
    if not isinstance(sys, ct.NonlinearIOSystem):
        raise TypeError(
            f"sys must be a control.NonlinearIOSystem, got {type(sys).__name__}")
    xeq = np.asarray(xeq, dtype=float).reshape(-1)
    if xeq.size != sys.nstates:
        raise ValueError(
            f"xeq must have {sys.nstates} entries, got {xeq.size}")
    ueq = np.zeros(sys.ninputs) if ueq is None else \
        np.asarray(ueq, dtype=float).reshape(-1)
    if ueq.size != sys.ninputs:
        raise ValueError(
            f"ueq must have {sys.ninputs} entries, got {ueq.size}")
    if not (np.all(np.isfinite(xeq)) and np.all(np.isfinite(ueq))):
        raise ValueError("xeq and ueq must be finite")
    residual = float(np.linalg.norm(sys.dynamics(0.0, xeq, ueq)))
    if residual > tol:
        warnings.warn(
            f"linearizing about a non-equilibrium: ||f(x, u)|| = "
            f"{residual:.3g} > {tol:g}; the poles do not describe the "
            "stability of a rest state", ManipctlWarning, stacklevel=2)
    return ct.linearize(sys, xeq, ueq, eps=eps, copy_names=True)


def analytic_closed_loop_poles(controller="inverse-dynamics", gains=None,
                               q_star=None, disturbance=(0.0, 0.0), arm=None):
    """The poles the linearized closed loop must have, derived by hand.

    Parameters
    ----------
    controller : {'inverse-dynamics', 'lyapunov'}
        Law (a) or (b).
    gains : dict, optional
        Gains overriding the paper's.
    q_star : array_like, shape (2,), optional
        Set point (default ``q_d(0)``).
    disturbance : array_like, shape (2,)
        Constant torque disturbance d in N m.
    arm : ArmParams, optional
        The arm (default Table I).

    Returns
    -------
    poles : ndarray of complex, shape (6,)
        Sorted by real part.
    charpoly : ndarray, shape (7,)
        The characteristic polynomial, highest power first.

    Notes
    -----
    (a): eq. 4 about rest with ``delta(q) = D(q)^-1 d`` expanded to first
    order, ``delta ~ delta* + J e`` with ``J = d delta / d q``.  Only
    ``q2`` enters ``D``, so ``J`` has one nonzero column
    ``J[:, 1] = -D^-1 (dD/dq2) D^-1 d`` and the characteristic polynomial
    is ``p(s) (p(s) - J22 s)`` with ``p = s^3 + kd s^2 + kp s + ki``
    (eq. 6): for ``d = 0`` each joint's ``(s+1)^2 (s+10)`` at the paper's
    gains.  (b): ``det(D* s^2 + kd s + ki) (s + lam)^2``
    (:func:`lyapunov_poles`), independent of d.

    Examples
    --------
    >>> from manipctl.linear import analytic_closed_loop_poles
    >>> poles, cp = analytic_closed_loop_poles()
    >>> [round(c) for c in cp]
    [1, 24, 186, 524, 681, 420, 100]
    """
    arm = _arm(arm)
    q = _q_star(q_star)
    d = _vec2("disturbance", disturbance)
    g = get_law(controller).validate_gains(gains)
    if controller == "inverse-dynamics":
        p = np.array([1.0, g["kd"], g["kp"], g["ki"]])
        a2 = arm.lumped()[1]
        D = mass_matrix(arm, q)
        dD = -a2 * math.sin(q[1]) * np.array([[2.0, 1.0], [1.0, 0.0]])
        Di_d = np.linalg.solve(D, d)
        J22 = -np.linalg.solve(D, dD @ Di_d)[1]
        p2 = np.polysub(p, [0.0, 0.0, J22, 0.0])
        charpoly = np.polymul(p, p2)
        poles = np.concatenate([_polish_multiple_roots(p, np.roots(p)),
                                _polish_multiple_roots(p2, np.roots(p2))])
    elif controller == "lyapunov":
        charpoly = frozen_characteristic(mass_matrix(arm, q), g["kd"], g["ki"],
                                         g["lam"])
        charpoly = charpoly / charpoly[0]
        poles = lyapunov_poles(g["kd"], g["ki"], g["lam"], q, arm)
    else:
        raise ValueError(
            "analytic_closed_loop_poles supports 'inverse-dynamics' and "
            f"'lyapunov', got {controller!r}")
    poles = np.array(sorted(np.asarray(poles, dtype=complex),
                            key=lambda z: (z.real, z.imag)))
    return poles, charpoly


def match_poles(a, b):
    """Pair two pole sets one to one, minimising the total distance.

    Parameters
    ----------
    a, b : array_like of complex
        Pole sets of equal size.

    Returns
    -------
    errors : ndarray, shape (n,)
        ``|a_i - b_pi(i)|`` for the optimal pairing ``pi``.

    Notes
    -----
    Uses :func:`scipy.optimize.linear_sum_assignment`; sorting alone can
    mis-pair near-repeated roots split in different directions.

    Examples
    --------
    >>> from manipctl.linear import match_poles
    >>> match_poles([-1, -2], [-2.0, -1.1]).round(3).tolist()
    [0.1, 0.0]
    """
    a = np.asarray(a, dtype=complex).reshape(-1)
    b = np.asarray(b, dtype=complex).reshape(-1)
    if a.size != b.size:
        raise ValueError(f"pole sets differ in size: {a.size} vs {b.size}")
    cost = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(cost)
    return cost[rows, cols]


@dataclasses.dataclass
class LinearizationCheck:
    """``ct.linearize`` of the closed loop against the analytic poles.

    Attributes
    ----------
    controller : str
        Law name.
    linsys : control.StateSpace
        The linearization.
    x_eq : ndarray
        The equilibrium.
    equilibrium_residual : float
        ``max |f(x_eq, d)|``: how exactly ``x_eq`` is an equilibrium.
    poles : ndarray of complex
        Eigenvalues of ``linsys.A``.
    analytic_poles : ndarray of complex
        From :func:`analytic_closed_loop_poles`.
    pole_errors : ndarray
        Paired distances (:func:`match_poles`).
    charpoly, analytic_charpoly : ndarray
        Characteristic polynomials (monic, highest power first).
    charpoly_error : float
        ``max |c_k - c_k^analytic| / max(1, |c_k^analytic|)``.
    multiplicity : int
        Largest multiplicity among the analytic poles (a root of
        multiplicity ``m`` moves by ``~ err^(1/m)``).
    """

    controller: str
    linsys: object
    x_eq: np.ndarray
    equilibrium_residual: float
    poles: np.ndarray
    analytic_poles: np.ndarray
    pole_errors: np.ndarray
    charpoly: np.ndarray
    analytic_charpoly: np.ndarray
    charpoly_error: float
    multiplicity: int

    @property
    def max_pole_error(self):
        """Largest paired pole distance."""
        return float(np.max(self.pole_errors))

    def passed(self, charpoly_tol=1e-6, pole_tol=None):
        """True if the linearization reproduces the analytic poles.

        Parameters
        ----------
        charpoly_tol : float
            Tolerance on :attr:`charpoly_error` (relative, per coefficient).
        pole_tol : float, optional
            Tolerance on :attr:`max_pole_error`; default
            ``10 * charpoly_tol ** (1 / multiplicity)``, the perturbation
            a root of that multiplicity can suffer.

        Returns
        -------
        bool
        """
        if pole_tol is None:
            pole_tol = 10 * charpoly_tol ** (1.0 / self.multiplicity)
        return bool(self.charpoly_error <= charpoly_tol
                    and self.max_pole_error <= pole_tol)

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        return {
            "law": self.controller,
            "poles": [[float(p.real), float(p.imag)] for p in self.poles],
            "analytic_poles": [[float(p.real), float(p.imag)]
                               for p in self.analytic_poles],
            "max_pole_error": self.max_pole_error,
            "charpoly_error": float(self.charpoly_error),
            "equilibrium_residual": float(self.equilibrium_residual),
            "passed": self.passed(),
        }


def _multiplicity(poles, tol=1e-6):
    best = 1
    for p in poles:
        best = max(best, int(np.sum(np.abs(poles - p) < tol * max(1, abs(p)))))
    return best


def linearization_check(controller="inverse-dynamics", gains=None,
                        q_star=None, disturbance=(0.0, 0.0), arm=None,
                        eps=1e-6):
    """Linearize the closed loop and compare its poles with the analytic ones.

    Parameters
    ----------
    controller : {'inverse-dynamics', 'lyapunov'}
        Law (a) or (b).
    gains : dict, optional
        Gains overriding the paper's.
    q_star : array_like, shape (2,), optional
        Set point (default ``q_d(0)``).
    disturbance : array_like, shape (2,)
        Constant torque disturbance d in N m.
    arm : ArmParams, optional
        The arm (default Table I).
    eps : float
        Finite-difference step of :func:`control.linearize`.

    Returns
    -------
    LinearizationCheck

    Notes
    -----
    For (a) at the paper's gains and ``d = 0`` the loop is exactly linear
    (``q'' = v``), the Jacobian exact to rounding, and the analytic poles are
    eq. 6's ``-1, -1, -10`` per joint.  The pole ``-1`` then has
    multiplicity 4 (two Jordan blocks of size 2), so its computed
    eigenvalues scatter by ``~ sqrt(rounding)``; the characteristic
    polynomial is compared too, which is well conditioned.

    Examples
    --------
    >>> from manipctl.linear import linearization_check
    >>> linearization_check("lyapunov").passed()
    True
    """
    lin, x_eq = linearize_closed_loop(controller, gains, q_star, disturbance,
                                      arm, eps)
    arm_ = _arm(arm)
    g = get_law(controller).validate_gains(gains)
    ctrl = get_law(controller).system(g, model=arm_)
    sys = closed_loop(ctrl, arm=arm_, reference=SetPoint(tuple(x_eq[:2])))
    resid = float(np.max(np.abs(sys.dynamics(0.0, x_eq,
                                             _vec2("d", disturbance)))))
    A = np.asarray(lin.A, dtype=float)
    poles = np.linalg.eigvals(A)
    poles = np.array(sorted(poles, key=lambda z: (z.real, z.imag)))
    apoles, acp = analytic_closed_loop_poles(controller, g, x_eq[:2],
                                             disturbance, arm_)
    cp = np.real(np.poly(A))
    cp_err = float(np.max(np.abs(cp - acp) / np.maximum(1.0, np.abs(acp))))
    return LinearizationCheck(
        controller=controller, linsys=lin, x_eq=x_eq,
        equilibrium_residual=resid, poles=poles, analytic_poles=apoles,
        pole_errors=match_poles(poles, apoles), charpoly=cp,
        analytic_charpoly=acp, charpoly_error=cp_err,
        multiplicity=_multiplicity(apoles))

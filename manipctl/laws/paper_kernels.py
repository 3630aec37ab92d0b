"""The paper's three control laws, each as its own python-control system.

Every controller reads the measured joint state and the reference through
named signals and writes the joint torque ``tau``:

============  ==========================================================
inputs        ``q[0..1]``, ``dq[0..1]``, ``qd[0..1]``, ``dqd[0..1]``,
              ``ddqd[0..1]``
outputs       ``tau[0..1]``
states        (a) ``z[0..1]``; (b) ``dhat[0..1]``; (c) none
params        the gains, under the law's own names (``kd``, ``kp``, ...)
============  ==========================================================

Each controller carries its *own* model of the arm, bound in a closure and
never exposed through ``params``: python-control merges the ``params`` of
every subsystem of an interconnect into one flat dict, so a model parameter
named like the plant's would silently be replaced by the true value and a
payload on the true arm could never be unknown to the controller.
"""

from __future__ import annotations

import math
from numbers import Real

import control as ct

from ..model.two_link import (ArmParams, coriolis_apply_terms, gravity_terms,
                  mass_terms)

__all__ = [
    "CONTROLLERS",
    "DEFAULT_GAINS",
    "inverse_dynamics_controller",
    "lyapunov_controller",
    "discontinuous_controller",
    "make_controller",
    "validate_gains",
]

#: Names of the three laws, as used by :func:`make_controller` and the CLI.
CONTROLLERS = ("inverse-dynamics", "lyapunov", "discontinuous")

#: The paper's gains (section 4); for (c), which the paper leaves open, those
#: of (b), and ``eps = 0`` (the exact, sampled unit-vector law).
DEFAULT_GAINS = {
    "inverse-dynamics": {"kd": 12.0, "kp": 21.0, "ki": 10.0},
    "lyapunov": {"kd": 2.0, "ki": 1.0, "lam": 2.0},
    "discontinuous": {"kd": 2.0, "lam": 2.0, "eps": 0.0},
}

#: Largest gain accepted (beyond it the closed loop is numerically stiff
#: beyond any use, and products of gains overflow).
GAIN_LIMIT = 1e8

_SIGNALS_IN = ["q[0]", "q[1]", "dq[0]", "dq[1]", "qd[0]", "qd[1]",
               "dqd[0]", "dqd[1]", "ddqd[0]", "ddqd[1]"]
_SIGNALS_OUT = ["tau[0]", "tau[1]"]


def validate_gains(controller, gains=None):
    """Merge `gains` into the controller's defaults and check them.

    Parameters
    ----------
    controller : str
        One of :data:`CONTROLLERS`.
    gains : dict, optional
        Gains to override, by name (see :data:`DEFAULT_GAINS`).

    Returns
    -------
    dict
        The complete gain set as floats.

    Raises
    ------
    ValueError
        If the controller or a gain name is unknown, or a gain is not finite,
        not positive (``eps`` may be zero) or above :data:`GAIN_LIMIT`.
    TypeError
        If a gain is not a real number.
    """
    if controller not in DEFAULT_GAINS:
        raise ValueError(
            f"unknown controller {controller!r}; choose one of "
            f"{', '.join(CONTROLLERS)}")
    merged = dict(DEFAULT_GAINS[controller])
    if gains is None:
        gains = {}
    if not isinstance(gains, dict):
        raise TypeError(
            f"gains must be a dict of name -> number, got {type(gains).__name__}")
    for name, value in gains.items():
        if name not in merged:
            raise ValueError(
                f"unknown gain {name!r} for controller {controller!r}; "
                f"allowed: {', '.join(merged)}")
        if isinstance(value, bool) or not isinstance(value, Real):
            raise TypeError(
                f"gain {name} must be a real number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"gain {name} must be finite, got {value}")
        if abs(value) > GAIN_LIMIT:
            raise ValueError(
                f"gain {name} = {value:g} is too large: at most {GAIN_LIMIT:g}")
        if name == "eps":
            if value < 0:
                raise ValueError(
                    f"gain eps must be >= 0 (0 = exact sampled law), got {value}")
        elif value <= 0:
            raise ValueError(f"gain {name} must be positive, got {value}")
        merged[name] = value
    return merged


def _scalar_io(sys):
    """Mark `sys` as taking plain float sequences (see manipctl.blocks).

    Its ``updfcn``/``outfcn`` only index ``x`` and ``u`` and return tuples of
    floats, so the lean interconnect may pass them lists instead of arrays.
    """
    sys.scalar_io = True
    return sys


def _model_constants(model):
    if model is None:
        model = ArmParams()
    if not isinstance(model, ArmParams):
        raise TypeError(
            f"model must be an ArmParams, got {type(model).__name__}")
    return model.lumped()


def _slotine_li_feedforward(k, q1, q2, dq1, dq2, e1, e2, de1, de2,
                            dqd1, dqd2, ddqd1, ddqd2, lam):
    """Common part of laws (b) and (c): ``D xi'' + C xi' + G`` and sigma.

    xi' = q_d' - lam q~ and sigma = q' - xi' (eq. 23).
    """
    dxi1 = dqd1 - lam * e1
    dxi2 = dqd2 - lam * e2
    ddxi1 = ddqd1 - lam * de1
    ddxi2 = ddqd2 - lam * de2
    d11, d12, d22 = mass_terms(k, q2)
    c1, c2 = coriolis_apply_terms(k, q2, dq1, dq2, dxi1, dxi2)
    g1, g2 = gravity_terms(k, q1, q2)
    return (d11 * ddxi1 + d12 * ddxi2 + c1 + g1,
            d12 * ddxi1 + d22 * ddxi2 + c2 + g2,
            de1 + lam * e1, de2 + lam * e2)


# ---------------------------------------------------------------------------
# Control-law kernels.  Plain-float arithmetic, like the arm kernels: the
# python-control blocks below call them, and manipctl.fast compiles the very
# same functions with numba, so each law is written once.
# ---------------------------------------------------------------------------

def inverse_dynamics_law(k, kd, kp, ki, q1, q2, dq1, dq2, qd1, qd2,
                         dqd1, dqd2, ddqd1, ddqd2, z1, z2):
    """Torque of law (a), eq. 2-3, as two floats (kernel).

    ``u = D v + C q' + G`` with ``v = q_d'' + kd (q_d' - q') + kp (q_d - q)
    + ki z``.

    Parameters
    ----------
    k : sequence of 5 floats
        Lumped constants of the controller's model (:meth:`ArmParams.lumped`).
    kd, kp, ki : float
        Gains of eq. 3.
    q1, q2, dq1, dq2 : float
        Measured joint angles (rad) and velocities (rad/s).
    qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 : float
        Reference, its velocity and its acceleration.
    z1, z2 : float
        Integral states ``z``.

    Returns
    -------
    tuple of 2 floats
        Joint torque in N m.
    """
    v1 = ddqd1 + kd * (dqd1 - dq1) + kp * (qd1 - q1) + ki * z1
    v2 = ddqd2 + kd * (dqd2 - dq2) + kp * (qd2 - q2) + ki * z2
    d11, d12, d22 = mass_terms(k, q2)
    c1, c2 = coriolis_apply_terms(k, q2, dq1, dq2, dq1, dq2)
    g1, g2 = gravity_terms(k, q1, q2)
    return (d11 * v1 + d12 * v2 + c1 + g1,
            d12 * v1 + d22 * v2 + c2 + g2)


def lyapunov_law(k, kd, lam, q1, q2, dq1, dq2, qd1, qd2, dqd1, dqd2,
                 ddqd1, ddqd2, dhat1, dhat2):
    """Torque of law (b), eq. 23, as two floats (kernel).

    Parameters
    ----------
    k : sequence of 5 floats
        Lumped constants of the controller's model (:meth:`ArmParams.lumped`).
    kd, lam : float
        Damping gain and ``Lambda``.
    q1, q2, dq1, dq2 : float
        Measured joint angles (rad) and velocities (rad/s).
    qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 : float
        Reference, its velocity and its acceleration.
    dhat1, dhat2 : float
        Disturbance estimate in N m.

    Returns
    -------
    tuple of 2 floats
        Joint torque in N m.
    """
    w1, w2, s1, s2 = _slotine_li_feedforward(
        k, q1, q2, dq1, dq2, q1 - qd1, q2 - qd2, dq1 - dqd1, dq2 - dqd2,
        dqd1, dqd2, ddqd1, ddqd2, lam)
    return (w1 - kd * s1 - dhat1, w2 - kd * s2 - dhat2)


def lyapunov_estimate_rate(ki, lam, q1, q2, dq1, dq2, qd1, qd2, dqd1, dqd2):
    """``d_hat' = ki sigma`` of law (b), eq. 23, as two floats (kernel).

    Parameters
    ----------
    ki, lam : float
        Estimator gain and ``Lambda``.
    q1, q2, dq1, dq2 : float
        Measured joint angles (rad) and velocities (rad/s).
    qd1, qd2, dqd1, dqd2 : float
        Reference and its velocity.

    Returns
    -------
    tuple of 2 floats
        The estimate's rate in N m/s.
    """
    return (ki * ((dq1 - dqd1) + lam * (q1 - qd1)),
            ki * ((dq2 - dqd2) + lam * (q2 - qd2)))


def discontinuous_law(k, kd, lam, eps, q1, q2, dq1, dq2, qd1, qd2, dqd1,
                      dqd2, ddqd1, ddqd2):
    """Torque of law (c), eq. 21 (boundary layer `eps`), as two floats (kernel).

    Parameters
    ----------
    k : sequence of 5 floats
        Lumped constants of the controller's model (:meth:`ArmParams.lumped`).
    kd, lam, eps : float
        Switching gain, ``Lambda`` and boundary layer (0: exact law).
    q1, q2, dq1, dq2 : float
        Measured joint angles (rad) and velocities (rad/s).
    qd1, qd2, dqd1, dqd2, ddqd1, ddqd2 : float
        Reference, its velocity and its acceleration.

    Returns
    -------
    tuple of 2 floats
        Joint torque in N m.
    """
    w1, w2, s1, s2 = _slotine_li_feedforward(
        k, q1, q2, dq1, dq2, q1 - qd1, q2 - qd2, dq1 - dqd1, dq2 - dqd2,
        dqd1, dqd2, ddqd1, ddqd2, lam)
    n1, n2 = unit_vector(s1, s2, eps)
    return (w1 - kd * n1, w2 - kd * n2)


def inverse_dynamics_controller(kd=12.0, kp=21.0, ki=10.0, model=None,
                                name="controller"):
    """Inverse dynamics (computed torque) with integral action, eq. 2-3.

    ``u = D(q) v + C(q, q') q' + G(q)`` with
    ``v = q_d'' + kd (q_d' - q') + kp (q_d - q) + ki z`` and ``z' = q_d - q``.

    Parameters
    ----------
    kd, kp, ki : float
        Derivative, proportional and integral gains (eq. 5: ``K = k I``).
        Defaults are the paper's, giving poles -1, -1, -10.
    model : ArmParams, optional
        The controller's model of the arm (default: the nominal Table I arm).
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
        States ``z[0..1]`` (integral of ``q_d - q``); see the module docstring
        for the signals.
    """
    gains = validate_gains("inverse-dynamics", {"kd": kd, "kp": kp, "ki": ki})
    k = _model_constants(model)

    def updfcn(t, x, u, params):
        return (u[4] - u[0], u[5] - u[1])

    def outfcn(t, x, u, params):
        return inverse_dynamics_law(
            k, params["kd"], params["kp"], params["ki"], u[0], u[1], u[2],
            u[3], u[4], u[5], u[6], u[7], u[8], u[9], x[0], x[1])

    return _scalar_io(ct.nlsys(
        updfcn, outfcn, inputs=_SIGNALS_IN, outputs=_SIGNALS_OUT,
        states=["z[0]", "z[1]"], params=gains, name=name))


def lyapunov_controller(kd=2.0, ki=1.0, lam=2.0, model=None,
                        name="controller"):
    """Lyapunov (Slotine-Li) law with integral disturbance estimate, eq. 23.

    ``u = D(q) xi'' + C(q, q') xi' + G(q) - kd sigma - d_hat`` with
    ``xi' = q_d' - lam q~``, ``sigma = q~' + lam q~`` and
    ``d_hat' = +ki sigma``, ``d_hat(0) = 0``.  Eq. 8 as printed has
    ``C xi`` and eq. 14 the opposite sign; both are corrected here (see the
    errata).

    Parameters
    ----------
    kd, ki, lam : float
        Damping gain ``K_D = kd I``, estimator gain ``K_I = ki I`` and
        ``Lambda = lam I``.  Defaults are the paper's (2, 1, 2).
    model : ArmParams, optional
        The controller's model of the arm (default: the nominal Table I arm).
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
        States ``dhat[0..1]``, the disturbance estimate in N m.
    """
    gains = validate_gains("lyapunov", {"kd": kd, "ki": ki, "lam": lam})
    k = _model_constants(model)

    def updfcn(t, x, u, params):
        return lyapunov_estimate_rate(params["ki"], params["lam"], u[0], u[1],
                                      u[2], u[3], u[4], u[5], u[6], u[7])

    def outfcn(t, x, u, params):
        return lyapunov_law(k, params["kd"], params["lam"], u[0], u[1], u[2],
                            u[3], u[4], u[5], u[6], u[7], u[8], u[9], x[0],
                            x[1])

    return _scalar_io(ct.nlsys(
        updfcn, outfcn, inputs=_SIGNALS_IN, outputs=_SIGNALS_OUT,
        states=["dhat[0]", "dhat[1]"], params=gains, name=name))


def unit_vector(s1, s2, eps):
    """Return ``s / ||s||`` (``eps = 0``, zero at ``s = 0``) or ``s / (||s|| + eps)``."""
    norm = math.hypot(s1, s2)
    denom = norm + eps
    if denom == 0.0:
        return 0.0, 0.0
    return s1 / denom, s2 / denom


def discontinuous_controller(kd=2.0, lam=2.0, eps=0.0, model=None,
                             sample_time=1e-3, name="controller"):
    """Discontinuous unit-vector Lyapunov law, eq. 21.

    ``u = D(q) xi'' + C(q, q') xi' + G(q) - kd sigma / ||sigma||``, with
    ``xi'`` and ``sigma`` as in eq. 23.  With ``V = sigma' D sigma / 2``,
    ``V' = -kd ||sigma|| + sigma' d``: sigma reaches zero in finite time only
    if ``||d|| < kd``.

    Parameters
    ----------
    kd, lam : float
        Switching gain and ``Lambda = lam I`` (defaults 2, 2: those of (b),
        since the paper gives none).
    eps : float
        Boundary-layer width in rad/s.  ``eps = 0`` is the exact law, which
        adaptive ODE solvers cannot integrate (it chatters): it is returned
        as a *sampled* controller with period `sample_time` whose torque is
        held between samples (zero-order hold).  ``eps > 0`` gives the smooth
        continuous-time law ``sigma / (||sigma|| + eps)``.
    model : ArmParams, optional
        The controller's model of the arm (default: the nominal Table I arm).
    sample_time : float
        Sampling period in s of the exact law (default 1 ms); ignored when
        ``eps > 0``.
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
        A static system; discrete-time (``dt = sample_time``) when
        ``eps = 0``, continuous-time otherwise.
    """
    gains = validate_gains("discontinuous", {"kd": kd, "lam": lam, "eps": eps})
    if isinstance(sample_time, bool) or not isinstance(sample_time, Real):
        raise TypeError(
            f"sample_time must be a real number, got {sample_time!r}")
    if not (math.isfinite(sample_time) and sample_time > 0):
        raise ValueError(
            f"sample_time must be positive and finite, got {sample_time}")
    k = _model_constants(model)

    def outfcn(t, x, u, params):
        return discontinuous_law(k, params["kd"], params["lam"],
                                 params["eps"], u[0], u[1], u[2], u[3], u[4],
                                 u[5], u[6], u[7], u[8], u[9])

    dt = float(sample_time) if gains["eps"] == 0 else 0
    return _scalar_io(ct.nlsys(None, outfcn, inputs=_SIGNALS_IN,
                               outputs=_SIGNALS_OUT, params=gains, dt=dt,
                               name=name))


def make_controller(controller, gains=None, model=None, sample_time=1e-3,
                    name="controller"):
    """Build one of the three controllers by name.

    Parameters
    ----------
    controller : str
        ``'inverse-dynamics'``, ``'lyapunov'`` or ``'discontinuous'``.
    gains : dict, optional
        Gains overriding the defaults (:data:`DEFAULT_GAINS`).
    model : ArmParams, optional
        The controller's model of the arm (default: nominal).
    sample_time : float
        Sampling period of the exact discontinuous law (s).
    name : str
        System name.

    Returns
    -------
    control.NonlinearIOSystem
    """
    g = validate_gains(controller, gains)
    if controller == "inverse-dynamics":
        return inverse_dynamics_controller(model=model, name=name, **g)
    if controller == "lyapunov":
        return lyapunov_controller(model=model, name=name, **g)
    return discontinuous_controller(model=model, sample_time=sample_time,
                                    name=name, **g)

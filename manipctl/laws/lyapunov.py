"""Law (b): Lyapunov (Slotine-Li) control with an integral disturbance estimate, eq. 23.

``u = D(q) xi'' + C(q, q') xi' + G(q) - kd sigma - d_hat`` with
``xi' = q_d' - lam q~``, ``sigma = q~' + lam q~`` and ``d_hat' = ki sigma``,
``d_hat(0) = 0``.  Eq. 8 as printed has ``C xi`` and eq. 14 the opposite
sign of the estimate's rate; both are corrected here (see the errata).
Its linear error model (the frozen model) is declared on this law by
:mod:`manipctl.linear.frozen`.
"""

from __future__ import annotations

from .base import control_law

__all__ = ["lyapunov", "slotine_li_terms"]


def slotine_li_terms(q, dq, qd, dqd, ddqd, lam, arm):
    """``D xi'' + C xi' + G`` and sigma, shared by laws (b) and (c).

    Parameters
    ----------
    q, dq, qd, dqd, ddqd : ndarray
        Measured state and reference.
    lam : float
        ``Lambda = lam I``.
    arm : arm model
        The controller's model.

    Returns
    -------
    w : ndarray
        The model-based feedforward torque.
    sigma : ndarray
        The sliding variable ``q~' + lam q~``.
    """
    # one expression each, so that compiled code makes one array per line
    dxi = dqd - lam * (q - qd)
    ddxi = ddqd - lam * (dq - dqd)
    sigma = (dq - dqd) + lam * (q - qd)
    # D(q) xi'' + C(q, q') xi' + G(q), in one call of the model
    return arm.computed_torque(q, dq, dxi, ddxi), sigma


@control_law(name="lyapunov", gains={"kd": 2.0, "ki": 1.0, "lam": 2.0},
             states=("dhat",), label="(b) Lyapunov + integral estimate",
             description="Slotine-Li law with an integral disturbance estimate, eq. 23",
             units={"kd": "N m s/rad", "ki": "N m/rad", "lam": "1/s"})
def lyapunov(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    """Torque of law (b), eq. 23."""
    w, sigma = slotine_li_terms(q, dq, qd, dqd, ddqd, k.lam, arm)
    return w - k.kd * sigma - xc


@lyapunov.rate
def _estimate(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return k.ki * ((dq - dqd) + k.lam * (q - qd))


@lyapunov.divergence_hint
def _hint(scenario):
    from .._validate import describe_causes, divergence_causes
    causes = [c for c in divergence_causes(scenario)
              if not c.startswith("the disturbance")]  # a constant d is covered
    return ("The Lyapunov analysis guarantees convergence for any positive "
            "gains of this law with a constant d; " + describe_causes(causes) + ".")

"""The Slotine-Li adaptive controller with a disturbance estimate, for the 2-link arm.

D, C and G of the elbow arm are linear in its lumped parameters
``a = (a1, a2, a3, b1, b2)`` (see :mod:`manipctl.model.two_link`):
``D(q) v + C(q, q') w + G(q) = Y(q, q', w, v) a`` with the regressor ``Y``
below.  The law is (b) with the model's parameters adapted on line::

    u      = Y (a_model + a~)  - kd sigma - d_hat
    a~'    = -gamma Y' sigma,          a~(0) = 0
    d_hat' = ki sigma,                 d_hat(0) = 0

with ``w = xi' = q_d' - lam q~``, ``v = xi''`` and ``sigma = q~' + lam q~``
as in eq. 23.  The state ``ahat`` is the *correction* ``a~`` to the model's
parameters, so the estimate starts at the controller's model.  With
``V = sigma' D sigma / 2 + a~' a~ / (2 gamma) + |d~|^2 / (2 ki)``,
``V' = -kd |sigma|^2``: sigma, hence the tracking error, goes to zero with
an unknown payload and a constant d.  The parameters converge to the true
ones only under persistent excitation (the paper's sinusoid provides it).
"""

from __future__ import annotations

import numpy as np

from .base import control_law
from .lyapunov import slotine_li_terms

__all__ = ["slotine_li_adaptive", "regressor"]


def regressor(q, dq, w, v):
    """The 2-link regressor: ``D(q) v + C(q, dq) w + G(q) = Y @ a``.

    Parameters
    ----------
    q, dq, w, v : ndarray, shape (2,)

    Returns
    -------
    ndarray, shape (2, 5)
        Columns for ``a1, a2, a3, b1, b2`` (:meth:`ArmParams.lumped`).
    """
    c1 = np.cos(q[0])
    c2 = np.cos(q[1])
    s2 = np.sin(q[1])
    c12 = np.cos(q[0] + q[1])
    Y = np.zeros((2, 5))
    Y[0, 0] = v[0]
    Y[0, 1] = (2.0 * c2 * v[0] + c2 * v[1]
               - s2 * (dq[1] * w[0] + (dq[0] + dq[1]) * w[1]))
    Y[0, 2] = v[1]
    Y[0, 3] = c1
    Y[0, 4] = c12
    Y[1, 1] = c2 * v[0] + s2 * dq[0] * w[0]
    Y[1, 2] = v[0] + v[1]
    Y[1, 4] = c12
    return Y


def _signals(q, dq, qd, dqd, ddqd, lam):
    e = q - qd
    de = dq - dqd
    return dqd - lam * e, ddqd - lam * de, de + lam * e


@control_law(name="slotine-li-adaptive",
             gains={"kd": 2.0, "lam": 2.0, "ki": 1.0, "gamma": 1.0},
             states=("dhat", ("ahat", 5)), label="Slotine-Li adaptive",
             description="Slotine-Li adaptive law (2-link regressor) with a "
                         "disturbance estimate")
def slotine_li_adaptive(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    """Torque of the adaptive Slotine-Li law."""
    n = q.shape[0]
    w0, sigma = slotine_li_terms(q, dq, qd, dqd, ddqd, k.lam, arm)
    w, v, _ = _signals(q, dq, qd, dqd, ddqd, k.lam)
    Y = regressor(q, dq, w, v)
    return w0 + Y @ xc[n:] - k.kd * sigma - xc[:n]


@slotine_li_adaptive.rate
def _adapt(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    n = q.shape[0]
    w, v, sigma = _signals(q, dq, qd, dqd, ddqd, k.lam)
    Y = regressor(q, dq, w, v)
    out = np.empty(xc.shape[0])
    out[:n] = k.ki * sigma
    out[n:] = -k.gamma * (Y.T @ sigma)
    return out

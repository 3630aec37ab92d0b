"""The Slotine-Li adaptive controller with a disturbance estimate, for the 2-link arm.

D, C and G of the elbow arm are linear in its lumped parameters
``a = (a1, a2, a3, b1, b2)`` (see :meth:`ArmParams.lumped`):
``D(q) v + C(q, q') w + G(q) = Y(q, q', w, v) a`` with the regressor ``Y``
of :func:`regressor`.  The law is (b) with the model's parameters adapted on
line::

    u      = Y (a_model + a~) - kd sigma - d_hat
    a~'    = -gamma Y^T sigma,         a~(0) = 0
    d_hat' = ki sigma,                 d_hat(0) = 0

with ``w = xi' = q_d' - lam q~``, ``v = xi''`` and ``sigma = q~' + lam q~``
as in eq. 23.  The state ``ahat`` is the *correction* ``a~`` to the model's
parameters, so the estimate ``a_model + ahat`` starts at the controller's
model.  With ``a_err = a_model + ahat - a_true``, ``d_err = d_hat - d``,

    D sigma' + (C + kd) sigma = Y a_err - d_err,

and ``V = sigma^T D sigma / 2 + |a_err|^2 / (2 gamma) + |d_err|^2 / (2 ki)``
has ``V' = -kd |sigma|^2``: sigma, hence the tracking error, goes to zero
with an unknown payload and a constant d, and so does the torque mismatch
``Y a_err - d_err`` along the trajectory.  That is all the theory promises.

The parameters themselves converge only as far as the motion excites them.
On the paper's sinusoid (0.5 rad amplitude) ``cos q1`` varies by only 12 %,
so the gravity constant ``b1`` of link 1 and a constant disturbance on
joint 1 are nearly indistinguishable (likewise ``b2`` and ``d2``): the
excitation matrix ``mean [Y, -I]^T [Y, -I]`` along the reference has
eigenvalues from 1e-3 to 3.1.  Its four well-excited combinations converge
within three periods (about 20 s, the error in them falls fiftyfold); the
weak ones decay with time constants of roughly ``kd / (gamma eig)``, i.e.
hundreds to thousands of seconds.  With a 0.5 kg payload and d = (1, 0.5)
the tracking error settles at about 0.025 rad within 30 s, 45 times below
(c)'s 1.1 rad and 2.6 times below (b)'s 0.065 rad, but not at zero within
any practical horizon.  A richer motion (amplitude 1.5 rad, started on the
reference) excites every parameter: the seven estimates reach the true
values within 3 % in 120 s and the error keeps shrinking (3e-3 rad).  The
tests in ``tests/test_laws.py`` check each of these numbers.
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
    q, dq : ndarray, shape (2,)
        Joint angles (rad) and velocities (rad/s).
    w, v : ndarray, shape (2,)
        The vectors ``C`` and ``D`` multiply (in the law ``xi'`` and
        ``xi''``).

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
                         "disturbance estimate",
             # gamma scales estimates of unlike units (masses, lengths): none
             units={"kd": "N m s/rad", "lam": "1/s", "ki": "N m/rad"},
             integrates=("dhat",),
             # the regressor Y is the 2-link elbow arm's (5 lumped parameters)
             joints=(2,),
             # ... and of the planar elbow's structure: on a 2-joint spatial
             # chain it would adapt a model the arm does not have
             arms=("planar",))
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

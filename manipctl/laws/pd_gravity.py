"""PD plus gravity compensation (Takegaki-Arimoto), with and without integral action.

``u = G(q) + kp (q_d - q) + kd (q_d' - q')`` needs no model but gravity.  For
a set point and ``d = 0`` it is globally asymptotically stable for any
positive gains (Takegaki and Arimoto, 1981: the energy ``q~' D q~ / 2 +
kp |q~|^2 / 2`` is a Lyapunov function).  Tracking a moving reference and a
constant disturbance leave an error of order ``d / kp``; the integral version
``+ ki z``, ``z' = q_d - q`` removes the constant part (locally, for gains
that keep the loop stable).
"""

from __future__ import annotations

from .base import control_law

__all__ = ["pd_gravity", "pid_gravity"]


@control_law(name="pd-gravity", gains={"kp": 100.0, "kd": 20.0},
             label="PD + gravity",
             description="PD plus gravity compensation (Takegaki-Arimoto)")
def pd_gravity(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    """Torque of PD plus gravity compensation."""
    return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)


@control_law(name="pid-gravity", gains={"kp": 100.0, "kd": 20.0, "ki": 5.0},
             states=("z",), label="PID + gravity",
             description="PD plus gravity compensation with integral action")
def pid_gravity(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    """Torque of PID plus gravity compensation."""
    return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) + k.ki * xc


@pid_gravity.rate
def _integral(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return qd - q

"""Law (a): inverse dynamics (computed torque) with integral action, eq. 2-3.

``u = D(q) v + C(q, q') q' + G(q)`` with
``v = q_d'' + kd (q_d' - q') + kp (q_d - q) + ki z`` and ``z' = q_d - q``.
With a perfect model each joint's error obeys eq. 4; its transfer function
from the acceleration disturbance is eq. 6, ``s / (s^3 + kd s^2 + kp s + ki)``.
The paper's gains (12, 21, 10) put the poles at -1, -1, -10.
"""

from __future__ import annotations

from .base import control_law

__all__ = ["inverse_dynamics"]


@control_law(name="inverse-dynamics", gains={"kd": 12.0, "kp": 21.0, "ki": 10.0},
             states=("z",), label="(a) inverse dynamics",
             description="computed torque with integral action, eq. 2-3")
def inverse_dynamics(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    """Torque of law (a), eq. 2-3."""
    v = ddqd + k.kd * (dqd - dq) + k.kp * (qd - q) + k.ki * xc
    return arm.mass(q) @ v + arm.coriolis(q, dq) @ dq + arm.gravity(q)


@inverse_dynamics.rate
def _integral(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return qd - q


@inverse_dynamics.linear_model
def _eq6(gains, **options):
    from ..linear.errortf import error_tf  # noqa: PLC0415 - analysis layer
    return error_tf(gains["kd"], gains["kp"], gains["ki"])


@inverse_dynamics.divergence_hint
def _routh_hint(scenario):
    # the one exact verdict (manipctl.design.routh.routh_verdict) on the
    # characteristic polynomial derived from the law's own linear model
    from ..design.routh import routh_verdict  # noqa: PLC0415 - analysis layer
    g = scenario.gains
    kd, kp, ki = g["kd"], g["kp"], g["ki"]
    verdict = routh_verdict(inverse_dynamics.characteristic_polynomial(g))
    if verdict == "stable":
        return (f"Routh says s^3 + {kd:g} s^2 + {kp:g} s + {ki:g} is stable, "
                "so the divergence is nonlinear (model mismatch or a large "
                "disturbance).")
    return (f"Routh verdict on eq. 6, s^3 + {kd:g} s^2 + {kp:g} s + {ki:g}: "
            f"{verdict} (stability needs kd*kp > ki, here {kd * kp:g} vs "
            f"{ki:g}).")

"""Linear analysis of the control laws, held against the nonlinear simulation.

* :mod:`.errortf` -- eq. 6 (controller (a)) as python-control objects:
  transfer functions, poles, damping, step response, frequency response and
  the final value theorem (eq. 7) with its validity.
* :mod:`.frozen` -- controller (b) frozen at a configuration (eq. 10), and
  ``ct.linearize`` of the full nonlinear closed loop with a pole check.
* :mod:`.checks` -- three linear-vs-nonlinear checks: exactness with a
  constant delta, the harmonic residual under a constant torque, and the
  frozen model of (b) with ``d_hat -> d``.
* :mod:`.lawmodel` -- the linear error model *any* law may declare
  (``linear=LinearErrorModel(...)`` in its own file): its analysis with the
  exact Routh verdict of its characteristic polynomial, and ``ct.linearize``
  of its nonlinear loop against it.
* :mod:`.saturation` -- the torque a law's linear model demands, the map of
  gains x disturbances where it stays below a torque limit (so eq. 6
  holds), and windup with and without anti-windup.
* :mod:`.friction` -- joint friction as a disturbance: its bound along the
  reference, a law's own condition on it (law (c): ``||d + f|| < kd``),
  and law (a)'s hunting at velocity reversals.

Nothing here changes a law: each function reads the law's declaration
(:mod:`manipctl.laws.linear`) when called, so it behaves the same whatever
was imported before it.
"""
from .errortf import *  # noqa: F401,F403
from .errortf import __all__ as _errortf_all
from .frozen import *  # noqa: F401,F403
from .frozen import __all__ as _frozen_all
from .checks import *  # noqa: F401,F403
from .checks import __all__ as _checks_all
from .lawmodel import *  # noqa: F401,F403
from .lawmodel import __all__ as _lawmodel_all
from .anyarm import *  # noqa: F401,F403
from .anyarm import __all__ as _anyarm_all
from .sampled import *  # noqa: F401,F403
from .sampled import __all__ as _sampled_all
from .saturation import *  # noqa: F401,F403
from .saturation import __all__ as _saturation_all
from .friction import *  # noqa: F401,F403
from .friction import __all__ as _friction_all

__all__ = (list(_errortf_all) + list(_frozen_all) + list(_checks_all)
           + list(_lawmodel_all) + list(_anyarm_all) + list(_sampled_all)
           + list(_saturation_all) + list(_friction_all))

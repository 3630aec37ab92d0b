"""Linear analysis of the paper's controllers, held against the nonlinear simulation.

* :mod:`.errortf` -- eq. 6 (controller (a)) as python-control objects:
  transfer functions, poles, damping, step response, frequency response and
  the final value theorem (eq. 7) with its validity.
* :mod:`.frozen` -- controller (b) frozen at a configuration (eq. 10), and
  ``ct.linearize`` of the full nonlinear closed loop with a pole check.
* :mod:`.checks` -- three linear-vs-nonlinear checks: exactness with a
  constant delta, the harmonic residual under a constant torque, and the
  frozen model of (b) with ``d_hat -> d``.
"""
from .errortf import *  # noqa: F401,F403
from .errortf import __all__ as _errortf_all
from .frozen import *  # noqa: F401,F403
from .frozen import __all__ as _frozen_all
from .checks import *  # noqa: F401,F403
from .checks import __all__ as _checks_all

__all__ = list(_errortf_all) + list(_frozen_all) + list(_checks_all)

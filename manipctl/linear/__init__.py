"""Linear analysis of the paper's controllers, held against the nonlinear simulation."""
from .errortf import *  # noqa: F401,F403
from .errortf import __all__ as _errortf_all
from .frozen import *  # noqa: F401,F403
from .frozen import __all__ as _frozen_all

__all__ = list(_errortf_all) + list(_frozen_all)

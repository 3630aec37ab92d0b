"""The one place that touches python-control internals.

python-control's public ``dynamics``/``output`` re-merge the parameters of
every subsystem at each call; simulations bind them once, as
``ct.input_output_response`` does, and then call the private evaluation
functions.  Everything version-dependent about that lives here, and
``tests/test_compat.py`` checks it against ``ct.input_output_response`` on
the same loop, so a python-control upgrade fails one test, not the package.
"""

from __future__ import annotations

__all__ = ["bound_functions"]


def bound_functions(sys):
    """Bind `sys`'s parameters once and return its raw ``(rhs, out)``.

    Parameters
    ----------
    sys : control.NonlinearIOSystem
        Any python-control I/O system.

    Returns
    -------
    rhs, out : callable
        ``rhs(t, x, u)`` and ``out(t, x, u)`` with the parameters bound.
    """
    sys._update_params(None)
    return sys._rhs, sys._out

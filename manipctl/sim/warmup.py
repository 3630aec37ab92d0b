"""Compile ahead of time what the first fast runs need (``make setup``).

The warm-up sits above both compiled paths it exercises -- the single run
of :mod:`manipctl.sim.fast` and the sweep of :mod:`manipctl.sim.batch` --
so neither of them imports the other's caller.
"""

from __future__ import annotations

import time as _time
import warnings

from ..laws import PAPER_LAWS
from ..laws.registry import available_laws, get_law
from . import batch, fast
from .fast import _codegen
from .scenario import make_scenario

__all__ = ["warmup"]


def warmup(laws=None, sweeps=False, announce=False):
    """Compile (or load from the on-disk cache) what the first fast runs need.

    By default the paper's three laws, each for the loop its default gains
    run (continuous, or the zero-order hold of the exact discontinuous
    law, whose kernel serves both), on the 2-link arm: what the first
    ``simulate(engine='fast')`` and ``manipctl reproduce`` call.  Sweep
    kernels and other laws compile on their first use (announced once on
    stderr).  The first ever call compiles the integrator (about a minute
    of CPU time, once per installation) and each law alone (a second or
    two); later sessions load the cache in well under a second.

    Parameters
    ----------
    laws : iterable of ControlLaw or str, optional
        The laws (default: the paper's three,
        :data:`manipctl.laws.PAPER_LAWS`; ``'all'``: every registered law,
        see :func:`manipctl.available_laws`).
    sweeps : bool
        Compile the sweep kernels too (default False: on first use).
    announce : bool
        Say on stderr what compiles (default False).

    Returns
    -------
    float
        Seconds spent.
    """
    start = _time.perf_counter()
    if laws is None:
        laws = PAPER_LAWS
    elif isinstance(laws, str) and laws == "all":
        laws = available_laws()
    hook = _codegen.announce_hook
    if not announce:
        _codegen.announce_hook = lambda text: None
    try:
        for law in laws:
            law = get_law(law)
            if fast.block_only(law):
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                sc = make_scenario(law, t_final=0.01)
            try:
                module = fast.compile_law(sc)
            except ValueError:
                continue
            layout = fast.Layout(sc)
            fast.solve_packed(module, sc.sampled, layout.pack(sc), layout.L,
                              sc.x0, 0.002, 1e-3, sc.t_eval[:1], 1e-6, 1e-8,
                              1e3, 10_000, float("inf"))
            if sweeps:
                batch.sweep(law, t_final=0.01, progress=False)
    finally:
        _codegen.announce_hook = hook
    return _time.perf_counter() - start

"""Where a result came from: versions, commit, command line and scenario.

Every saved result, CSV and report carries this record, so a number can be
traced to the code and the inputs that produced it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import subprocess
import sys

import numpy as np

__all__ = ["provenance", "scenario_record"]

_PACKAGES = ("control", "numpy", "scipy", "matplotlib", "sympy", "numba")


@functools.lru_cache(maxsize=None)
def _version(name):
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(name)
    except PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def _commit():  # once a process: simulations call provenance() often
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    # .git is a folder in a clone, a file in a worktree or a submodule
    if not os.path.exists(os.path.join(here, ".git")):
        return None
    try:
        out = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"],
                             capture_output=True, text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", here, "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    return out.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def provenance(command=None):
    """The versions, commit and command line behind a result.

    The law that produced a result is named by its caller, which adds
    ``law`` (:func:`manipctl.laws.fingerprint.law_record`): this module is
    below the laws' layer.

    Parameters
    ----------
    command : list of str, optional
        The command line (default ``sys.argv``).

    Returns
    -------
    dict
        ``manipctl`` (version), ``python``, ``packages`` (name -> version,
        None if absent), ``commit`` (git commit of the source tree with
        ``+dirty`` for local changes, or None outside a checkout) and
        ``command``.
    """
    from . import __version__
    rec = {
        "manipctl": __version__,
        "python": sys.version.split()[0],
        "packages": {name: _version(name) for name in _PACKAGES},
        "commit": _commit(),
        "command": list(sys.argv if command is None else command),
    }
    return rec


def _plain(value):
    """JSON-ready form of a value (floats kept exactly via repr-able floats)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {"type": type(value).__name__}
        out.update({f.name: _plain(getattr(value, f.name))
                    for f in dataclasses.fields(value)})
        return out
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else str(v)
    if isinstance(value, (np.integer, int)) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, (str, bool)) or value is None:
        return value
    return repr(value)


def scenario_record(scenario, engine=None):
    """The full scenario of a run as a JSON-ready dict.

    Parameters
    ----------
    scenario : Scenario
        A validated run.
    engine : str, optional
        The engine that ran it.

    Returns
    -------
    dict
        Law name, gains, arm, model, reference, disturbance and its mode,
        initial state, horizon, sampling, tolerances, work bounds, engine.
    """
    rec = {
        "law": scenario.law.name,
        "gains": _plain(scenario.gains),
        "states": list(scenario.law.column_names(scenario.n_joints)),
        "n_joints": scenario.n_joints,
        "arm": _plain(scenario.arm),
        "model": _plain(scenario.model),
        "reference": _plain(scenario.reference),
        "disturbance": _plain(scenario.disturbance),
        "disturbance_mode": scenario.disturbance_mode,
        "initial_state": _plain(scenario.x0[:2 * scenario.n_joints]),
        "t_final": scenario.t_final,
        "sample_time": scenario.sample_time,
        "sampled": scenario.sampled,
        "rtol": scenario.rtol,
        "atol": scenario.atol,
        "method": scenario.method,
        "max_rhs_evals": scenario.max_rhs_evals,
        "max_wall_time": _plain(scenario.max_wall_time),
        "state_bound": scenario.state_bound,
    }
    # the effects of issue 25, only when asked (a default run's record is
    # unchanged)
    for key in ("delay", "actuator", "friction", "anti_windup", "sensors"):
        value = getattr(scenario, key, None)
        if value:
            rec[key] = _plain(value)
    if engine is not None:
        rec["engine"] = engine
    return rec

"""The records of a sweep's members: statuses, metrics and empty rows.

The lowest module of :mod:`manipctl.grid`: the runner fills these records,
the part store validates them and the Dataset is built from them, so all
three share one definition of a record without importing each other.
"""

from __future__ import annotations

import numpy as np

from ..sim.metrics import error_metrics, window_start

__all__ = ["STATUSES", "member_record", "empty_records", "trajectory_times"]

#: Status of a member: finished, diverged (state bound hit, trajectory up
#: to there), work bound (max_rhs_evals), the solver failed (step size), or
#: anything else failed (the message says what).
STATUSES = ("ok", "diverged", "work-bound", "solver-failure", "failed")


# ---------------------------------------------------------------------------
# One member: the metrics of a trajectory
# ---------------------------------------------------------------------------

def trajectory_times(config):
    """Times of the trajectories a sweep keeps (``[output] trajectory_rate``).

    Parameters
    ----------
    config : GridConfig
        The sweep's configuration.

    Returns
    -------
    ndarray or None
        ``0, 1/rate, ...`` up to the longest ``t_final`` of the grid, or
        None when no trajectory is kept.
    """
    if config.trajectory_rate is None:
        return None
    tfs = config.grid.get("t_final", (config.fixed.get("t_final", 10.0),))
    rate = config.trajectory_rate
    k = int(np.floor(max(tfs) * rate + 1e-9))
    return np.arange(k + 1) / rate


def member_record(t, q, qd, u, xc, diverged, last, traj_times=None):
    """The per-member variables of a sweep from one run's arrays.

    The same function serves the compiled and the block engine, and a test
    applies it to individual :func:`~manipctl.simulate` runs.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Output times (ending at the divergence time if the run diverged).
    q, qd : ndarray, shape (n, N)
        Joint angles and reference.
    u : ndarray, shape (n, N)
        Torques.
    xc : ndarray, shape (k, N)
        Controller states.
    diverged : bool
        The run hit the state bound (its last column is the event).
    last : float
        Window in s of ``max_abs_error_last``.
    traj_times : ndarray, optional
        Times at which to keep ``q`` and ``u`` (on the output grid); NaN
        past the end of the run.

    Returns
    -------
    dict
        ``max_abs_error_last`` (max ``|q - q_d|`` over the last `last` s, as
        :meth:`SimulationResult.summary`; NaN for a diverged run),
        ``rms_error``, ``peak_abs_u``, ``final_error`` (per joint),
        ``final_state`` (controller states at the end) and, with
        `traj_times`, ``traj_q`` and ``traj_u``.
    """
    e = q - qd
    n = q.shape[0]
    rec = error_metrics(e, u, window_start(t, last), done=not diverged)
    rec["final_state"] = xc[:, -1].copy()
    if traj_times is not None:
        tq = np.full((n, traj_times.size), np.nan)
        tu = np.full((n, traj_times.size), np.nan)
        grid_t = t[:-1] if diverged else t
        cols = np.searchsorted(grid_t, traj_times - 1e-9)
        ok = cols < grid_t.size
        ok[ok] = np.abs(grid_t[cols[ok]] - traj_times[ok]) < 1e-9
        tq[:, ok] = q[:, cols[ok]]
        tu[:, ok] = u[:, cols[ok]]
        rec["traj_q"] = tq
        rec["traj_u"] = tu
    return rec


def empty_records(config, m, nxc, ntraj):
    """The records of `m` members before any has run (NaN, status "failed").

    Parameters
    ----------
    config : GridConfig
        The sweep's configuration (its joint count).
    m : int
        Number of members.
    nxc : int
        Number of controller states.
    ntraj : int or None
        Number of kept trajectory times, or None.

    Returns
    -------
    dict of ndarray
        One row a member: see :func:`member_record`.
    """
    n = config.links
    out = {
        "index": np.zeros(m, np.int64),
        "max_abs_error_last": np.full((m, n), np.nan),
        "rms_error": np.full((m, n), np.nan),
        "peak_abs_u": np.full((m, n), np.nan),
        "final_error": np.full((m, n), np.nan),
        "final_state": np.full((m, nxc), np.nan),
        "diverged": np.zeros(m, bool),
        "diverged_time": np.full(m, np.nan),
        "nfev": np.zeros(m, np.int64),
        "status": np.full(m, "failed", dtype="U16"),
        "message": np.full(m, "", dtype=object),
    }
    if ntraj is not None:
        out["traj_q"] = np.full((m, n, ntraj), np.nan)
        out["traj_u"] = np.full((m, n, ntraj), np.nan)
    return out

"""Performance measures of one closed-loop run (the comparison table's columns).

All integrals use the trapezoid rule on the run's output grid (1 kHz in
``manipctl reproduce``); nothing is resampled.
"""

from __future__ import annotations

import numpy as np

from ..sim.result import SimulationResult

__all__ = [
    "trapezoid",
    "max_error_last",
    "rms_error",
    "peak_input",
    "control_energy",
    "chattering",
    "final_estimate",
    "compute_metrics",
    "METRIC_COLUMNS",
]

#: Columns of :func:`compute_metrics`, in table order, with units.
METRIC_COLUMNS = (
    ("max_err_last2_q1", "rad"),
    ("max_err_last2_q2", "rad"),
    ("rms_error", "rad"),
    ("peak_u1", "N m"),
    ("peak_u2", "N m"),
    ("control_energy", "N^2 m^2 s"),
    ("chattering", "N m/s"),
    ("dhat1_final", "N m"),
    ("dhat2_final", "N m"),
    ("dhat_error", "N m"),
)


def _check(result):
    if not isinstance(result, SimulationResult):
        raise TypeError(
            f"expected a SimulationResult, got {type(result).__name__}")
    if result.t.size < 2:
        raise ValueError("a run needs at least two output times")


def trapezoid(y, t):
    """Trapezoid-rule integral of samples `y` over times `t`.

    Parameters
    ----------
    y : array_like, shape (..., N)
        Samples; the last axis is time.
    t : array_like, shape (N,)
        Increasing times.

    Returns
    -------
    float or ndarray
        The integral over the last axis.
    """
    y = np.asarray(y, dtype=float)
    t = np.asarray(t, dtype=float)
    dt = np.diff(t)
    return np.sum(0.5 * (y[..., 1:] + y[..., :-1]) * dt, axis=-1)


def max_error_last(result, window=2.0):
    """Largest ``|q_i - q_d,i|`` over the last `window` seconds, per joint.

    Parameters
    ----------
    result : SimulationResult
        A run.
    window : float
        Length of the final window in s.

    Returns
    -------
    ndarray, shape (2,)
        In rad.
    """
    _check(result)
    return np.asarray(result.summary(last=window)["max_abs_error_last"])


def rms_error(result):
    """Root-mean-square tracking error ``sqrt(1/T int ||q - q_d||^2 dt)``.

    Parameters
    ----------
    result : SimulationResult
        A run.

    Returns
    -------
    float
        In rad.
    """
    _check(result)
    e2 = np.sum(result.error ** 2, axis=0)
    span = result.t[-1] - result.t[0]
    return float(np.sqrt(trapezoid(e2, result.t) / span))


def peak_input(result):
    """Largest ``|u_i|`` over the run, per joint.

    Parameters
    ----------
    result : SimulationResult
        A run.

    Returns
    -------
    ndarray, shape (2,)
        In N m.
    """
    _check(result)
    return np.max(np.abs(result.u), axis=1)


def control_energy(result):
    """Control energy ``int ||u||^2 dt``.

    Parameters
    ----------
    result : SimulationResult
        A run.

    Returns
    -------
    float
        In N^2 m^2 s.
    """
    _check(result)
    return float(trapezoid(np.sum(result.u ** 2, axis=0), result.t))


def chattering(result):
    """Chattering measure: total variation of u per second.

    ``(sum_i sum_k |u_i(t_k+1) - u_i(t_k)|) / T`` over the output grid.  A
    smooth law scores about its torque's mean rate of change; a switching
    law scores the size of its jumps times their rate.

    Parameters
    ----------
    result : SimulationResult
        A run.

    Returns
    -------
    float
        In N m / s.
    """
    _check(result)
    tv = np.sum(np.abs(np.diff(result.u, axis=1)))
    return float(tv / (result.t[-1] - result.t[0]))


def final_estimate(result):
    """Final disturbance estimate ``d_hat(T)`` of controller (b).

    Parameters
    ----------
    result : SimulationResult
        A run.

    Returns
    -------
    ndarray, shape (2,) or None
        In N m; None for controllers without an estimate.
    """
    _check(result)
    if result.dhat is None:
        return None
    return np.asarray(result.dhat[:, -1], dtype=float)


def compute_metrics(result, window=2.0, compare_dhat=True):
    """Every column of the comparison table for one run.

    Parameters
    ----------
    result : SimulationResult
        A run.
    window : float
        Final window of the steady error, in s.
    compare_dhat : bool
        Report ``dhat_error`` against the run's disturbance.  Pass False
        when the run has no single true d (a payload: the mismatch torque
        varies with the configuration).

    Returns
    -------
    dict
        Keys of :data:`METRIC_COLUMNS` (floats; the ``dhat`` entries are
        None except for controller (b)); ``dhat_error`` is
        ``max_i |d_hat_i(T) - d_i|`` (None unless `compare_dhat`) and
        ``diverged`` a bool, ``t_diverged`` the time (s) the run left the
        state bound (None if it did not).
    """
    err = max_error_last(result, window)
    peak = peak_input(result)
    out = {
        "max_err_last2_q1": float(err[0]),
        "max_err_last2_q2": float(err[1]),
        "rms_error": rms_error(result),
        "peak_u1": float(peak[0]),
        "peak_u2": float(peak[1]),
        "control_energy": control_energy(result),
        "chattering": chattering(result),
        "dhat1_final": None,
        "dhat2_final": None,
        "dhat_error": None,
    }
    dhat = final_estimate(result)
    if dhat is not None:
        out["dhat1_final"] = float(dhat[0])
        out["dhat2_final"] = float(dhat[1])
        if compare_dhat:
            out["dhat_error"] = float(
                np.max(np.abs(dhat - result.disturbance)))
    out["diverged"] = bool(result.diverged)
    out["t_diverged"] = (float(result.diverged_time) if result.diverged
                         and result.diverged_time is not None else None)
    return out

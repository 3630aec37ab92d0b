"""The headline numbers of a run, defined once.

A single run's summary, a sweep's metrics, a grid member's record and the
tuner's settling objective all read them here, so one run gives the same
numbers whichever of them reports it:

* :func:`window_start` -- where the final window of `last` seconds starts;
* :func:`error_metrics` -- per joint: the final error, the largest error in
  the final window, the RMS error and the peak torque;
* :func:`settling_time` -- when an error enters a band and stays in it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["WINDOW_SLACK", "window_start", "error_metrics", "settling_time"]

#: An output time within this many seconds of ``t[-1] - last`` belongs to
#: the final window (the grid's times are sums of steps, off by round-off).
WINDOW_SLACK = 1e-12


def window_start(t, last):
    """Index of the first output time in the final `last` seconds of `t`.

    Parameters
    ----------
    t : array_like, shape (N,)
        Output times, increasing.
    last : float
        Length of the window in s.

    Returns
    -------
    int

    Examples
    --------
    >>> window_start([0.0, 1.0, 2.0, 3.0], 2.0)
    1
    """
    t = np.asarray(t, dtype=float)
    return int(np.searchsorted(t, t[-1] - last - WINDOW_SLACK, side="left"))


def error_metrics(e, u, start, count=None, done=True):
    """Per joint: final error, largest error in the final window, RMS error, peak torque.

    Parameters
    ----------
    e : array_like, shape (..., n, N)
        Tracking errors ``q - q_d`` at the output times (one run, or runs
        along the leading axes).
    u : array_like, shape (..., n, N)
        Torques at the same times.
    start : int
        First output of the final window (:func:`window_start`).
    count : array_like of int, shape (...), optional
        Columns that belong to each run (default all); the rest are ignored.
    done : bool or array_like of bool, shape (...)
        Whether each run reached its final time; the window's error of a run
        that did not (it diverged) is NaN: its last seconds are not the
        final ones.

    Returns
    -------
    dict of ndarray, shape (..., n)
        ``final_error`` (the error in the last column), ``max_abs_error_last``,
        ``rms_error`` (``sqrt(mean(e**2))`` over the run's columns) and
        ``peak_abs_u``; all NaN for a run of no column.

    Examples
    --------
    >>> import numpy as np
    >>> m = error_metrics(np.array([[3.0, -4.0, 1.0]]), np.array([[1.0, -2.0, 0.5]]), 1)
    >>> [float(m[k][0]) for k in ("final_error", "max_abs_error_last", "peak_abs_u")]
    [1.0, 4.0, 2.0]
    >>> float(m["rms_error"][0] ** 2)      # (9 + 16 + 1) / 3
    8.666666666666666
    """
    e = np.asarray(e, dtype=float)
    u = np.asarray(u, dtype=float)
    lead, (n, N) = e.shape[:-2], e.shape[-2:]
    E = e.reshape(-1, n, N)
    U = u.reshape(-1, u.shape[-2], N)
    runs = E.shape[0]
    m = np.full(runs, N) if count is None else \
        np.broadcast_to(np.asarray(count, dtype=np.int64), lead).reshape(-1)
    finished = np.broadcast_to(np.asarray(done, dtype=bool), lead).reshape(-1)
    valid = (np.arange(N) < m[:, None])[:, None, :]
    last = np.maximum(m - 1, 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = {
            "final_error": E[np.arange(runs), :, last],
            "max_abs_error_last": np.where(
                finished[:, None],
                np.max(np.abs(E[:, :, start:]), axis=2,
                       where=valid[:, :, start:], initial=0.0), np.nan),
            "rms_error": np.sqrt(np.sum(E * E, axis=2, where=valid)
                                 / m[:, None]),
            "peak_abs_u": np.max(np.abs(U), axis=2, where=valid,
                                 initial=0.0),
        }
    for value in out.values():
        value[m == 0] = np.nan
    return {k: v.reshape(*lead, -1) for k, v in out.items()}


def settling_time(t, err, band):
    """Time after which ``|err|`` stays within `band`, per row.

    The last crossing out of the band, interpolated linearly between the
    samples around it: ``0`` when ``|err| <= band`` throughout, ``t[-1]``
    when it is still outside at the end (the run is too short to tell).

    Parameters
    ----------
    t : array_like, shape (nt,)
        Sample times (s), increasing.
    err : array_like, shape (..., nt)
        Errors at those times.
    band : float or array_like, shape (...)
        Half-width of the band (the units of `err`), one per row or one for
        all.

    Returns
    -------
    ndarray, shape (...)

    Examples
    --------
    >>> t = np.linspace(0.0, 5.0, 5001)
    >>> float(np.round(settling_time(t, np.exp(-t), 0.05), 4))   # ln 20
    2.9957
    """
    t = np.asarray(t, dtype=float)
    a = np.abs(np.asarray(err, dtype=float))
    band = np.broadcast_to(np.asarray(band, dtype=float), a.shape[:-1])
    out = a > band[..., None]
    # index of the last sample outside the band (-1: none)
    k = np.where(out.any(axis=-1),
                 a.shape[-1] - 1 - np.argmax(out[..., ::-1], axis=-1), -1)
    ts = np.zeros(a.shape[:-1])
    inside = k < 0
    at_end = k == a.shape[-1] - 1
    mid = ~inside & ~at_end
    ts[at_end] = t[-1]
    if np.any(mid):
        kk = k[mid]
        b = band[mid]
        a0 = np.take_along_axis(a[mid], kk[:, None], -1)[:, 0]
        a1 = np.take_along_axis(a[mid], kk[:, None] + 1, -1)[:, 0]
        # a0 > band >= a1: the crossing lies between t[k] and t[k + 1]
        ts[mid] = t[kk] + (a0 - b) / (a0 - a1) * (t[kk + 1] - t[kk])
    return ts

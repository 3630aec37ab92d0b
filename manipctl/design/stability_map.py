"""The stability map of law (a): simulated verdicts against the exact Routh boundary.

A grid of (kp, ki) gains for a fixed kd is simulated in one sweep
(:func:`manipctl.sweep`), each run classified by whether its tracking error
decays, and compared with the exact Routh verdict on eq. 6,
``s^3 + kd s^2 + kp s + ki`` (stable iff ``kd kp > ki``).  It lives in the
design layer because it joins a sweep (engines) with Routh (design).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from .._validate import real_number
from ..sim.batch import sweep
from ..sim.scenario import output_times
from .routh import routh_array

__all__ = ["stability_map", "StabilityMap", "plot_stability_map",
           "routh_boundary", "routh_stable"]


# ---------------------------------------------------------------------------
# Stability map of controller (a)
# ---------------------------------------------------------------------------

def routh_boundary(kd, kp):
    """The Routh boundary ``ki = kd kp`` of ``s^3 + kd s^2 + kp s + ki``.

    The error dynamics of eq. 6 are stable exactly when ``kd > 0``,
    ``ki > 0`` and ``kd kp > ki``.

    Parameters
    ----------
    kd : float
        Derivative gain.
    kp : array_like
        Proportional gains.

    Returns
    -------
    ndarray
        The integral gain on the boundary for each `kp`.
    """
    return float(kd) * np.asarray(kp, dtype=float)


def routh_stable(kd, kp, ki):
    """The exact Routh verdict on ``s^3 + kd s^2 + kp s + ki``, per point.

    Every entry point of the package asks :func:`manipctl.design.routh_array`
    (exact arithmetic on the decimal values), so the sweep's map, ``errortf``
    and ``routh`` agree: ``kd kp = ki`` is *marginal*, not stable (with
    floats, ``3 * 0.1 > 0.3``).

    Parameters
    ----------
    kd : float
        Derivative gain.
    kp, ki : array_like
        Proportional and integral gains (broadcast together).

    Returns
    -------
    ndarray of bool
        True where the classification is ``'stable'``.
    """
    KP, KI = np.broadcast_arrays(np.asarray(kp, dtype=float),
                                 np.asarray(ki, dtype=float))
    out = np.empty(KP.shape, dtype=bool)
    verdicts = {}
    for idx in np.ndindex(KP.shape):
        key = (float(kd), float(KP[idx]), float(KI[idx]))
        if key not in verdicts:
            verdicts[key] = routh_array(
                [1.0, *key]).classification == "stable"
        out[idx] = verdicts[key]
    return out


def _routh_verdict(kd, KP, KI):
    """The exact Routh verdict on a grid, and the condition text."""
    text = str(routh_array("s^3 + kd*s^2 + kp*s + ki").conditions)
    return routh_stable(kd, KP, KI), text


@dataclasses.dataclass
class StabilityMap:
    """A (kp, ki) stability map of controller (a) at fixed kd.

    Attributes
    ----------
    kd : float
        Derivative gain.
    kp, ki : ndarray, shape (n_kp,), (n_ki,)
        Grid axes.
    stable : ndarray of bool, shape (n_ki, n_kp)
        Verdict by simulation (rows: ki, columns: kp).
    routh_stable : ndarray of bool, shape (n_ki, n_kp)
        Verdict of the Routh criterion.
    growth : ndarray, shape (n_ki, n_kp)
        Ratio of the error envelope over the last quarter of the run to that
        over the quarter before (inf if the run diverged).
    routh_condition : str
        The Routh stability conditions.
    sweep : SweepResult
        The underlying sweep (trajectories not kept).
    """

    kd: float
    kp: np.ndarray
    ki: np.ndarray
    stable: np.ndarray
    routh_stable: np.ndarray
    growth: np.ndarray
    routh_condition: str
    sweep: SweepResult

    @property
    def agreement(self):
        """Fraction of grid points where simulation and Routh agree."""
        return float(np.mean(self.stable == self.routh_stable))

    def plot(self, **kwargs):
        """Draw the map (see :func:`plot_stability_map`).

        Parameters
        ----------
        **kwargs
            Passed to :func:`plot_stability_map`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        return plot_stability_map(self, **kwargs)


def stability_map(kd=12.0, kp_range=(1.0, 40.0), ki_range=(1.0, 600.0), n=25,
                  *, t_final=20.0, rtol=1e-6, atol=1e-8, state_bound=1e3,
                  progress=True, executor=None):
    """Classify ``(kp, ki)`` of controller (a) by simulation.

    Each grid point is simulated (perfect model, no disturbance, eq. 22
    reference from rest) and called stable if it did not diverge and its
    tracking-error envelope over the last quarter of the run is not larger
    than over the quarter before (or has decayed below 1e-7 rad).  With a
    perfect model the error obeys eq. 4-6 exactly, so the verdict should
    match the Routh condition ``kd kp > ki`` except within the slowly
    varying band next to the boundary.

    Parameters
    ----------
    kd : float
        Derivative gain (default the paper's 12).
    kp_range, ki_range : tuple of 2 floats
        Ranges of the proportional and integral gains (positive).
    n : int or tuple of 2 int
        Grid points per axis, or ``(n_kp, n_ki)``.
    t_final : float
        Simulated time per point in s.
    rtol, atol : float
        Solver tolerances.
    state_bound : float
        Divergence bound on the states.
    progress : bool
        Show a progress bar.
    executor : concurrent.futures.Executor, optional
        Passed to :func:`sweep`.

    Returns
    -------
    StabilityMap
    """
    n_kp, n_ki = (n, n) if isinstance(n, (int, np.integer)) else n
    for v in (n_kp, n_ki):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise TypeError(f"n must be an int or a pair of ints, got {n!r}")
    if int(n_kp) < 2 or int(n_ki) < 2:
        raise ValueError(f"n must be at least 2 per axis, got {n!r}")
    if int(n_kp) * int(n_ki) > 10 ** 7:
        raise ValueError(f"n = {n!r} is more than 1e7 grid points: at most 1e7 "
                         "(the memory bound of a stability map)")
    kd = real_number("kd", kd)
    for name, rng in (("kp_range", kp_range), ("ki_range", ki_range)):
        if len(rng) != 2 or not 0 < rng[0] < rng[1]:
            raise ValueError(
                f"{name} must be (low, high) with 0 < low < high, got {rng!r}")
    kp = np.linspace(kp_range[0], kp_range[1], int(n_kp))
    ki = np.linspace(ki_range[0], ki_range[1], int(n_ki))
    KP, KI = np.meshgrid(kp, ki)

    nt_est = output_times(real_number("t_final", t_final, positive=True)).size
    res = sweep("inverse-dynamics",
                gains={"kd": float(kd), "kp": KP.ravel(), "ki": KI.ravel()},
                t_final=t_final, rtol=rtol, atol=atol,
                state_bound=state_bound, progress=progress,
                executor=executor, keep_trajectories=True,
                _extra_bytes_per_run=(nt_est + 1) * 8)  # err below
    # the tracking error, a block of runs at a time (no full-size temporaries)
    ref = res.scenario(0).reference.sample(res.t)[0][None]
    err = np.empty((res.x.shape[0], res.t.size))
    for k in range(0, err.shape[0], 1024):
        blk = slice(k, k + 1024)
        err[blk] = np.max(np.abs(res.x[blk, :2, :] - ref), axis=1)
    nt = res.t.size
    q3, q4 = slice(nt // 2, 3 * nt // 4), slice(3 * nt // 4, nt)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        late = np.nanmax(err[:, q4], axis=1)
        mid = np.nanmax(err[:, q3], axis=1)
        growth = late / mid
    growth[res.diverged | (res.status != "ok")] = np.inf
    stable = (np.isfinite(growth) & ((growth <= 1.0) | (late < 1e-7)))
    routh, text = _routh_verdict(float(kd), KP, KI)
    res.x = None  # the map keeps only the verdicts
    res.u = None
    return StabilityMap(kd=float(kd), kp=kp, ki=ki,
                        stable=stable.reshape(KP.shape), routh_stable=routh,
                        growth=growth.reshape(KP.shape),
                        routh_condition=text, sweep=res)


def plot_stability_map(smap, ax=None, show_routh=True):
    """Plot a :class:`StabilityMap` with the Routh boundary ``ki = kd kp``.

    Parameters
    ----------
    smap : StabilityMap
        From :func:`stability_map`.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (default: a new :class:`matplotlib.figure.Figure`).
    show_routh : bool
        Overlay the boundary line (default True).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure

    if ax is None:
        fig = Figure(figsize=(6.0, 4.5), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    cmap = ListedColormap(["#d9534f", "#5cb85c"])
    ax.pcolormesh(smap.kp, smap.ki, smap.stable.astype(float), cmap=cmap,
                  vmin=0, vmax=1, shading="nearest", alpha=0.75)
    if show_routh:
        kp_line = np.linspace(smap.kp[0], smap.kp[-1], 200)
        ax.plot(kp_line, routh_boundary(smap.kd, kp_line), "k-", lw=2,
                label=f"Routh boundary $k_i = k_d k_p$ ($k_d$ = {smap.kd:g})")
        ax.legend(loc="upper left")
    ax.set_xlim(smap.kp[0], smap.kp[-1])
    ax.set_ylim(smap.ki[0], smap.ki[-1])
    ax.set_xlabel("$k_p$")
    ax.set_ylabel("$k_i$")
    ax.set_title(f"Controller (a), $k_d$ = {smap.kd:g}, by simulation: "
                 "green stable, red unstable\n"
                 f"{100 * smap.agreement:.0f}% of the grid agrees with Routh",
                 fontsize="medium")
    return fig

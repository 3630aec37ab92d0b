"""Paper-style figures of simulation results (figs. 2-7 of the paper).

Every function returns a :class:`matplotlib.figure.Figure` built with the
object-oriented API (no global pyplot state), so it works in notebooks,
scripts and headless runs alike.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["plot_states", "plot_inputs", "plot_overview", "plot_overlay"]

_JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red",
                  "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def _colour(i):
    return _JOINT_COLOURS[i % len(_JOINT_COLOURS)]


def _width(n):
    """Figure width for one column a joint (the paper's 2 joints: 9 in)."""
    return min(4.5 * max(n, 2), 22.0)


def _vector(v):
    return "(" + ", ".join(f"{x:g}" for x in np.asarray(v).ravel()) + ")"


def _check_result(result):
    from .sim.result import SimulationResult
    if not isinstance(result, SimulationResult):
        raise TypeError(
            f"expected a SimulationResult, got {type(result).__name__}")


def _title(result):
    d = result.disturbance
    return (f"{result.controller}: "
            + ", ".join(f"{k}={v:g}" for k, v in result.gains.items())
            + f"; d = {_vector(d)}")


def plot_states(result, title=None):
    """States of every joint with their references, and the tracking error.

    The layout of the paper's figs. 2, 4 and 6: one column a joint; top row
    ``q_i`` and ``q_d,i``, bottom row ``q_i - q_d,i``.

    Parameters
    ----------
    result : SimulationResult
        A run from :func:`manipctl.simulate`.
    title : str, optional
        Figure title (default: controller, gains and disturbance).

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check_result(result)
    n = result.n_joints
    fig = Figure(figsize=(_width(n), 5.5), layout="constrained")
    axes = fig.subplots(2, n, sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[0, i]
        ax.plot(result.t, result.q[i], color=_colour(i),
                label=f"$q_{i + 1}$")
        ax.plot(result.t, result.qd[i], "k--", lw=1,
                label=f"$q_{{d,{i + 1}}}$")
        ax.set_ylabel(f"joint {i + 1} angle (rad)")
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, alpha=0.3)
        ax = axes[1, i]
        ax.plot(result.t, result.error[i], color=_colour(i),
                label=rf"$\tilde q_{i + 1} = q_{i + 1} - q_{{d,{i + 1}}}$")
        ax.set_ylabel(f"error {i + 1} (rad)")
        ax.set_xlabel("time (s)")
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or _title(result))
    return fig


def plot_inputs(result, title=None):
    """Control torques of every joint (the paper's figs. 3, 5 and 7).

    Parameters
    ----------
    result : SimulationResult
        A run from :func:`manipctl.simulate`.
    title : str, optional
        Figure title (default: controller, gains and disturbance).

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check_result(result)
    n = result.n_joints
    fig = Figure(figsize=(_width(n), 3.2), layout="constrained")
    axes = fig.subplots(1, n, sharex=True, squeeze=False)[0]
    for i, ax in enumerate(axes):
        ax.plot(result.t, result.u[i], color=_colour(i),
                label=f"$u_{i + 1}$")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"torque $u_{i + 1}$ (N m)")
        ax.legend(loc="best", fontsize="small")
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or _title(result))
    return fig


def plot_overview(result, title=None):
    """States, errors and control inputs in one figure.

    Parameters
    ----------
    result : SimulationResult
        A run from :func:`manipctl.simulate`.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check_result(result)
    n = result.n_joints
    fig = Figure(figsize=(_width(n), 7.5), layout="constrained")
    axes = fig.subplots(3, n, sharex=True, squeeze=False)
    for i in range(n):
        c = _colour(i)
        axes[0, i].plot(result.t, result.q[i], color=c, label=f"$q_{i + 1}$")
        axes[0, i].plot(result.t, result.qd[i], "k--", lw=1,
                        label=f"$q_{{d,{i + 1}}}$")
        axes[0, i].set_ylabel("angle (rad)")
        axes[1, i].plot(result.t, result.error[i], color=c,
                        label=rf"$\tilde q_{i + 1}$")
        axes[1, i].set_ylabel("error (rad)")
        axes[2, i].plot(result.t, result.u[i], color=c, label=f"$u_{i + 1}$")
        axes[2, i].set_ylabel("torque (N m)")
        axes[2, i].set_xlabel("time (s)")
        for ax in axes[:, i]:
            ax.legend(loc="best", fontsize="small")
            ax.grid(True, alpha=0.3)
    fig.suptitle(title or _title(result))
    return fig


def plot_overlay(results, labels=None, quantity="error", title=None):
    """Overlay one quantity of several runs, one panel a joint.

    Parameters
    ----------
    results : sequence of SimulationResult
        Runs to compare (e.g. d = 0, d != 0 and a payload).
    labels : sequence of str, optional
        Legend entries (default: each run's disturbance).
    quantity : {'error', 'q', 'u', 'dhat'}
        What to plot.
    title : str, optional
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    results = list(results)
    if not results:
        raise ValueError("plot_overlay needs at least one result")
    for r in results:
        _check_result(r)
    units = {"error": "rad", "q": "rad", "u": "N m", "dhat": "N m"}
    if quantity not in units:
        raise ValueError(
            f"quantity must be one of {', '.join(units)}, got {quantity!r}")
    if labels is None:
        labels = [f"d = {_vector(r.disturbance)}" for r in results]
    if len(labels) != len(results):
        raise ValueError("labels and results must have the same length")
    n = results[0].n_joints
    if any(r.n_joints != n for r in results):
        raise ValueError("plot_overlay needs runs with the same number of joints")
    fig = Figure(figsize=(_width(n), 3.5), layout="constrained")
    axes = fig.subplots(1, n, sharex=True, squeeze=False)[0]
    for r, lab in zip(results, labels):
        data = r.dhat if quantity == "dhat" else getattr(r, quantity)
        if data is None:
            raise ValueError(f"{r.controller} has no {quantity}")
        for i, ax in enumerate(axes):
            ax.plot(r.t, np.asarray(data)[i], label=lab)
    for i, ax in enumerate(axes):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{quantity} {i + 1} ({units[quantity]})")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    fig.suptitle(title or f"{results[0].controller}: {quantity}")
    return fig

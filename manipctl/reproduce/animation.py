"""A GIF of the arm following the reference under one controller.

Drawn on a pyplot-free figure and written frame by frame with
:class:`matplotlib.animation.PillowWriter` (one draw per frame, no layout
engine, so a frame costs a few tens of ms): about 10 frames per second,
subsampled from the run, small enough (well under 2 MB) to embed in a page.
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..model.two_link import ArmParams, forward_kinematics
from ..sim.result import SimulationResult

__all__ = ["animate_arm", "frame_indices"]


def frame_indices(t, max_frames=100, fps=10.0):
    """Indices of the output samples shown as frames.

    Frames are evenly spaced in time: real time (1 s of motion per second of
    GIF) when the run fits in `max_frames` frames at `fps`, otherwise sped up
    so that the whole run fits.

    Parameters
    ----------
    t : array_like, shape (N,)
        Output times of the run.
    max_frames : int
        Largest number of frames.
    fps : float
        Frames per second of the GIF.

    Returns
    -------
    ndarray of int
        Increasing sample indices, the first 0 and the last ``N - 1``.
    """
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        raise ValueError("t must not be empty")
    if not isinstance(max_frames, (int, np.integer)) or max_frames < 2:
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    span = t[-1] - t[0]
    n = int(min(max_frames, max(2, round(span * fps) + 1)))
    targets = np.linspace(t[0], t[-1], n)
    idx = np.searchsorted(t, targets - 1e-12)
    return np.unique(np.clip(idx, 0, t.size - 1))


def animate_arm(result, path, *, arm=None, max_frames=100, fps=10.0,
                dpi=80, title=None):
    """Write a GIF of the arm and its reference pose under one run.

    The arm is drawn solid, the reference pose ``q_d(t)`` dashed, and the
    tip's path as a trace.

    Parameters
    ----------
    result : SimulationResult
        The run to animate.
    path : str or os.PathLike
        Destination ``.gif``.
    arm : ArmParams, optional
        Link lengths to draw (default Table I).
    max_frames : int
        Largest number of frames (the run is subsampled to fit).
    fps : float
        Frames per second.
    dpi : float
        Resolution (the figure is 4.5 x 4.5 in).
    title : str, optional
        Title (default: the controller and the disturbance).

    Returns
    -------
    str
        The path written.
    """
    if not isinstance(result, SimulationResult):
        raise TypeError(
            f"expected a SimulationResult, got {type(result).__name__}")
    arm = arm or ArmParams()
    idx = frame_indices(result.t, max_frames=max_frames, fps=fps)
    elbow, tip = forward_kinematics(arm, result.q[:, idx])
    elbow_d, tip_d = forward_kinematics(arm, result.qd[:, idx])
    t = result.t[idx]
    speed = (result.t[-1] - result.t[0]) / max(len(idx) - 1, 1) * fps

    fig = Figure(figsize=(4.5, 4.5))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.15, 0.11, 0.8, 0.8))
    reach = arm.l1 + arm.l2
    ax.set_xlim(-1.1 * reach, 1.1 * reach)
    ax.set_ylim(-1.1 * reach, 1.1 * reach)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    d = result.disturbance
    ax.set_title(title or f"{result.controller}, d = ({d[0]:g}, {d[1]:g}) N m",
                 fontsize=9)
    ref_line, = ax.plot([], [], "k--", lw=1.5, label="reference $q_d$")
    arm_line, = ax.plot([], [], "o-", color="tab:blue", lw=3, ms=5,
                        label="arm $q$")
    trace, = ax.plot([], [], color="tab:orange", lw=1, label="tip path")
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top",
                    fontsize=9)
    ax.legend(loc="lower right", fontsize=8)

    def draw(k):
        ref_line.set_data([0, elbow_d[0, k], tip_d[0, k]],
                          [0, elbow_d[1, k], tip_d[1, k]])
        arm_line.set_data([0, elbow[0, k], tip[0, k]],
                          [0, elbow[1, k], tip[1, k]])
        trace.set_data(tip[0, :k + 1], tip[1, :k + 1])
        clock.set_text(f"t = {t[k]:5.1f} s" +
                       (f"  ({speed:.3g}x)" if abs(speed - 1) > 1e-6 else ""))
        return ref_line, arm_line, trace, clock

    path = os.fspath(path)
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, path, dpi):
        for k in range(len(idx)):
            draw(k)
            writer.grab_frame()
    return path

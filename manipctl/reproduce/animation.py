"""A GIF of the arm following the reference under one controller.

Drawn on a pyplot-free figure (it is never shown, only written): the static
parts (axes, grid, labels, legend) are rendered once and every frame only
blits the moving artists onto that background (a few ms a frame); the clock
is written on each frame by Pillow in Matplotlib's font (a Matplotlib text
costs more to lay out than the rest of the frame to draw); frames share one
palette and are written by Pillow.  About 10 frames per second,
subsampled from the run, small enough (well under 2 MB) to embed in a page.
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..model.two_link import ArmParams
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
                dpi=80, title=None, root=None):
    """Write a GIF of the arm and its reference pose under one run.

    The arm is drawn solid, the reference pose ``q_d(t)`` dashed, and the
    tip's path as a trace.

    Parameters
    ----------
    result : SimulationResult
        The run to animate.
    path : str or os.PathLike
        Destination ``.gif``.
    arm : ArmParams or PlanarArm, optional
        Link lengths to draw (default: Table I, for every joint of the run).
    max_frames : int
        Largest number of frames (the run is subsampled to fit).
    fps : float
        Frames per second.
    dpi : float
        Resolution (the figure is 4.5 x 4.5 in).
    title : str, optional
        Title (default: the controller and the disturbance).
    root : str or os.PathLike, optional
        The output folder the GIF must stay inside (a symlinked folder
        leading out of it is refused).  The GIF is written atomically (a
        temporary file in the same folder, then renamed).

    Returns
    -------
    str
        The path written.
    """
    if not isinstance(result, SimulationResult):
        raise TypeError(
            f"expected a SimulationResult, got {type(result).__name__}")
    n = result.n_joints
    if arm is None:
        from ..model.planar import planar_arm
        arm = ArmParams() if n == 2 else planar_arm(n)
    idx = frame_indices(result.t, max_frames=max_frames, fps=fps)
    pts = _joint_positions(arm, result.q[:, idx])      # (2, n + 1, frames)
    pts_d = _joint_positions(arm, result.qd[:, idx])
    t = result.t[idx]
    speed = (result.t[-1] - result.t[0]) / max(len(idx) - 1, 1) * fps

    fig = Figure(figsize=(4.5, 4.9), dpi=dpi)
    FigureCanvasAgg(fig)
    # room above the axes for a two-line title and below for the clock
    ax = fig.add_axes((0.17, 0.15, 0.78, 0.69))
    reach = float(np.sum(_lengths(arm)))
    ax.set_xlim(-1.1 * reach, 1.1 * reach)
    ax.set_ylim(-1.1 * reach, 1.1 * reach)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    d = result.disturbance
    ax.set_title(title or f"{result.law_name}, d = ("
                 + ", ".join(f"{v:g}" for v in d) + ") N m", fontsize=9)
    ref_line, = ax.plot([], [], "k--", lw=1.5, label="reference $q_d$")
    arm_line, = ax.plot([], [], "o-", color="tab:blue", lw=3, ms=5,
                        label="arm $q$")
    trace, = ax.plot([], [], color="tab:orange", lw=1, label="tip path")
    if abs(speed - 1) > 1e-6:
        # say what the speed factor is, once, rather than an unexplained "3x"
        fig.text(0.5, 0.01, f"played at {speed:.3g}x real time "
                 f"({len(idx)} frames at {fps:g} frames/s)",
                 ha="center", va="bottom", fontsize=8, color="0.3")
    ax.legend(loc="lower right", fontsize=8)

    def draw(k):
        ref_line.set_data(pts_d[0, :, k], pts_d[1, :, k])
        arm_line.set_data(pts[0, :, k], pts[1, :, k])
        trace.set_data(pts[0, -1, :k + 1], pts[1, -1, :k + 1])
        return ref_line, arm_line, trace

    path = os.fspath(path)
    artists = (ref_line, arm_line, trace)
    for a in artists:
        a.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    clock = _Clock(fig, ax, (0.02, 0.97), fontsize=9)
    frames = []
    for k in range(len(idx)):
        canvas.restore_region(background)
        for a in draw(k):
            ax.draw_artist(a)
        frames.append(clock.write(_rgb(canvas), f"t = {t[k]:5.1f} s"))
    _write_gif(frames, path, fps, root)
    return path


class _Clock:
    """A text at axes position `xy` (top-left anchored), written on frames by
    Pillow in the font, size and colour Matplotlib would use (the figure is
    drawn: the axes' position, set by its equal aspect, is final)."""

    def __init__(self, fig, ax, xy, fontsize):
        from matplotlib import font_manager
        from PIL import ImageFont
        import matplotlib
        path = font_manager.findfont(font_manager.FontProperties(
            size=fontsize))
        self.font = ImageFont.truetype(path, max(1, round(
            fontsize * fig.dpi / 72.0)))
        x0, y0, w, h = ax.bbox.bounds
        # Pillow's y runs down from the top of the image
        self.xy = (x0 + xy[0] * w, fig.bbox.height - (y0 + xy[1] * h))
        rgb = matplotlib.colors.to_rgb(matplotlib.rcParams["text.color"])
        self.fill = tuple(int(round(255 * c)) for c in rgb)

    def write(self, image, text):
        from PIL import ImageDraw
        ImageDraw.Draw(image).text(self.xy, text, font=self.font,
                                   fill=self.fill, anchor="la")
        return image


def _rgb(canvas):
    from PIL import Image
    w, h = canvas.get_width_height()
    return Image.frombuffer("RGBA", (w, h), bytes(canvas.buffer_rgba()),
                            "raw", "RGBA", 0, 1).convert("RGB")


def _write_gif(frames, path, fps, root=None):
    """Write RGB frames as a looping GIF, all with the last frame's palette
    (atomically: never a truncated GIF after an interruption)."""
    from PIL import Image

    from .._io import atomic_write
    palette = frames[-1].quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    images = [f.quantize(palette=palette, dither=Image.Dither.NONE)
              for f in frames]
    atomic_write(path, lambda fh: images[0].save(
        fh, format="GIF", save_all=True, append_images=images[1:],
        duration=int(round(1000 / fps)), loop=0, optimize=False,
        disposal=1), mode="wb", root=root)


def _lengths(arm):
    if hasattr(arm, "lengths"):
        return np.asarray(arm.lengths, dtype=float)
    return np.array([arm.l1, arm.l2])


def _joint_positions(arm, q):
    """Base, joints and tip, shape ``(2, n + 1, K)``, for angles ``(n, K)``."""
    q = np.asarray(q, dtype=float)
    if hasattr(arm, "forward_kinematics"):
        pts = np.asarray(arm.forward_kinematics(q))
        if pts.shape[:2] == (2, q.shape[0] + 1):
            return pts.reshape(2, q.shape[0] + 1, -1)
    # the same kinematics, written out (angles relative, q1 from horizontal)
    lengths = _lengths(arm)[:, None]
    angles = np.cumsum(q, axis=0)
    x = np.cumsum(lengths * np.cos(angles), axis=0)
    y = np.cumsum(lengths * np.sin(angles), axis=0)
    zero = np.zeros((1, q.shape[1]))
    return np.stack([np.vstack([zero, x]), np.vstack([zero, y])])

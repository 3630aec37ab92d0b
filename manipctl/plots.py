"""Paper-style figures of simulation results (figs. 2-7 of the paper).

Every function returns a :class:`matplotlib.figure.Figure` created through
:mod:`matplotlib.pyplot`, so ``plt.show()`` shows it in a script and a bare
``fig`` at the end of a Jupyter cell displays it; code that only saves
figures (``manipctl reproduce``, ``simulate --plot``) closes them after
saving.  Gains appear with their symbols (λ, ε, ...), legends sit above the
axes so that they never hide a curve, and a chattering signal (a sampled
switching law) is drawn as its envelope and mean, with the raw samples of a
short window zoomed in an inset.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plot_states", "plot_inputs", "plot_overview", "plot_overlay",
           "gain_text", "is_chattering"]

#: How gain names are written in titles and legends.
GAIN_SYMBOLS = {"lam": "λ", "lambda": "λ", "eps": "ε", "epsilon": "ε",
                "gamma": "γ",
                "alpha": "α", "beta": "β", "mu": "μ", "sigma": "σ",
                "theta": "θ", "omega": "ω", "delta": "δ"}


def gain_text(gains, sep=", "):
    """Gains as ``k_d = 2, λ = 2, ε = 0`` for titles (symbols, not ``lam``).

    Parameters
    ----------
    gains : dict
        Gain name -> value.
    sep : str
        Separator between gains.

    Returns
    -------
    str
    """
    return sep.join(f"{GAIN_SYMBOLS.get(k, k)} = {v:g}"
                    for k, v in gains.items())


def _figure(**kwargs):
    """A new figure managed by pyplot (shown by plt.show() and Jupyter)."""
    import matplotlib.pyplot as plt
    return plt.figure(**kwargs)


def _legend(ax, **kwargs):
    """A legend above the axes, outside the data area: it hides no curve."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    # one row if the labels fit across the axes, else one a row
    ncol = len(handles) if sum(len(t) for t in labels) <= 40 else 1
    return ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.01, 1.0, 0.1),
                     ncol=ncol, mode="expand",
                     borderaxespad=0.0, fontsize="small", frameon=False,
                     **kwargs)


def is_chattering(t, y):
    """Whether `y(t)` switches much faster than it moves (chattering).

    True when the total variation of `y` is more than ten times that of its
    50 ms moving average, on a grid of at least 5 samples per window.

    Parameters
    ----------
    t, y : array_like, shape (N,)
        Times and values.

    Returns
    -------
    bool
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size < 20:
        return False
    dt = np.median(np.diff(t))
    w = int(round(0.05 / dt)) if dt > 0 else 0
    if w < 5 or w >= t.size:
        return False
    smooth = np.convolve(y, np.ones(w) / w, mode="valid")
    tv, tv_smooth = np.abs(np.diff(y)).sum(), np.abs(np.diff(smooth)).sum()
    return bool(tv > 10 * tv_smooth + 1e-12)


def _envelope(t, y, window=0.05):
    """Moving min, max and mean of `y` over `window` seconds."""
    dt = np.median(np.diff(t))
    w = max(int(round(window / dt)), 1)
    k = (t.size // w) * w
    if k == 0:
        return t, y, y, y
    blocks = y[:k].reshape(-1, w)
    tc = t[:k].reshape(-1, w).mean(axis=1)
    return tc, blocks.min(axis=1), blocks.max(axis=1), blocks.mean(axis=1)


def _emptiest_corner(t, lo, hi, size=(0.36, 0.32)):
    """The axes-fraction box (a corner) that the band ``[lo, hi]`` covers least."""
    span_t = (t[-1] - t[0]) or 1.0
    y0, y1 = float(np.min(lo)), float(np.max(hi))
    margin = 0.05 * ((y1 - y0) or 1.0)   # matplotlib's default y margin
    y0, y1 = y0 - margin, y1 + margin
    x = (t - t[0]) / span_t
    best, box = None, None
    for bx in (0.62, 0.04):
        for by in (0.06, 0.62):
            sel = (x >= bx) & (x <= bx + size[0])
            if not sel.any():
                continue
            a = (lo[sel] - y0) / (y1 - y0)
            b = (hi[sel] - y0) / (y1 - y0)
            overlap = np.clip(np.minimum(b, by + size[1])
                              - np.maximum(a, by), 0, None).sum()
            if best is None or overlap < best:
                best, box = overlap, (bx, by, size[0], size[1])
    return box or (0.62, 0.06, size[0], size[1])


#: Most points drawn of a smooth curve (a 1 kHz record of 30 s is thinned to
#: this many: the same picture, a fraction of the drawing time).
MAX_POINTS = 3000


def _thin(t, y):
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size <= MAX_POINTS:
        return t, y
    idx = np.unique(np.append(np.arange(0, t.size, -(-t.size // MAX_POINTS)),
                              t.size - 1))
    return t[idx], y[idx]


def _line(ax, t, y, *args, **kwargs):
    """``ax.plot`` of a smooth curve, thinned to :data:`MAX_POINTS`."""
    return ax.plot(*_thin(t, y), *args, **kwargs)[0]


def _plot_signal(ax, t, y, colour=None, label=None, zoom=True):
    """Plot `y(t)`; a chattering signal as envelope + mean + zoomed inset."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    if not is_chattering(t, y):
        return _line(ax, t, y, color=colour, label=label)
    tc, lo, hi, mean = _envelope(t, y)
    line = ax.plot(tc, mean, color=colour, lw=1.2,
                   label=(label + ": mean, band = switching range")
                   if label else "mean, band = switching range")[0]
    ax.fill_between(tc, lo, hi, color=line.get_color(), alpha=0.25, lw=0)
    if zoom:
        t0 = t[0] + 0.5 * (t[-1] - t[0])
        sel = (t >= t0) & (t <= t0 + 0.02)
        if sel.sum() >= 3:
            ins = ax.inset_axes(_emptiest_corner(tc, lo, hi))
            ins.step(t[sel], y[sel], where="post", color=line.get_color(),
                     lw=0.8)
            ins.set_title(f"zoom: {1000 * (t[sel][-1] - t[sel][0]):.0f} ms",
                          fontsize=7, pad=2)
            ins.tick_params(labelsize=6)
            ins.grid(True, alpha=0.3)
    return line

_JOINT_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red",
                  "tab:purple", "tab:brown", "tab:pink", "tab:gray")


def _colour(i):
    return _JOINT_COLOURS[i % len(_JOINT_COLOURS)]


def _width(n):
    """Figure width for one column a joint (the paper's 2 joints: 9 in)."""
    return min(4.5 * max(n, 2), 22.0)


def _vector(v):
    return "(" + ", ".join(f"{x:g}" for x in np.asarray(v).ravel()) + ")"


#: What the figures read of a run.  A :class:`~manipctl.sim.result.SimulationResult`
#: has all of it; the check is by these names, not by the class, so the
#: figures never import the simulator (which imports them for its ``plot``).
_RESULT_FIELDS = ("t", "q", "qd", "u", "error", "n_joints", "law_name",
                 "gains", "disturbance")


def _check_result(result):
    missing = [f for f in _RESULT_FIELDS if not hasattr(result, f)]
    if missing:
        shown = ", ".join(missing[:3]) + (", ..." if len(missing) > 3 else "")
        raise TypeError(
            f"expected a SimulationResult (or an object with its fields "
            f"{', '.join(_RESULT_FIELDS)}), got {type(result).__name__} "
            f"without {shown}")


def _title(result):
    d = result.disturbance
    return (f"{result.law_name}: " + gain_text(result.gains)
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
    fig = _figure(figsize=(_width(n), 5.5), layout="constrained")
    axes = fig.subplots(2, n, sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[0, i]
        _line(ax, result.t, result.q[i], color=_colour(i),
              label=f"$q_{i + 1}$")
        _line(ax, result.t, result.qd[i], "k--", lw=1,
              label=f"$q_{{d,{i + 1}}}$")
        ax.set_ylabel(f"joint {i + 1} angle (rad)")
        _legend(ax)
        ax.grid(True, alpha=0.3)
        ax = axes[1, i]
        _line(ax, result.t, result.error[i], color=_colour(i),
              label=rf"$\tilde q_{i + 1} = q_{i + 1} - q_{{d,{i + 1}}}$")
        ax.set_ylabel(f"error {i + 1} (rad)")
        ax.set_xlabel("time (s)")
        _legend(ax)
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
    fig = _figure(figsize=(_width(n), 3.2), layout="constrained")
    axes = fig.subplots(1, n, sharex=True, squeeze=False)[0]
    for i, ax in enumerate(axes):
        _plot_signal(ax, result.t, result.u[i], _colour(i), f"$u_{i + 1}$")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"torque $u_{i + 1}$ (N m)")
        _legend(ax)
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
    fig = _figure(figsize=(_width(n), 7.5), layout="constrained")
    axes = fig.subplots(3, n, sharex=True, squeeze=False)
    for i in range(n):
        c = _colour(i)
        _line(axes[0, i], result.t, result.q[i], color=c,
              label=f"$q_{i + 1}$")
        _line(axes[0, i], result.t, result.qd[i], "k--", lw=1,
              label=f"$q_{{d,{i + 1}}}$")
        axes[0, i].set_ylabel("angle (rad)")
        _line(axes[1, i], result.t, result.error[i], color=c,
              label=rf"$\tilde q_{i + 1}$")
        axes[1, i].set_ylabel("error (rad)")
        _plot_signal(axes[2, i], result.t, result.u[i], c, f"$u_{i + 1}$")
        axes[2, i].set_ylabel("torque (N m)")
        axes[2, i].set_xlabel("time (s)")
        for ax in axes[:, i]:
            _legend(ax)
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
    fig = _figure(figsize=(_width(n), 3.5), layout="constrained")
    axes = fig.subplots(1, n, sharex=True, squeeze=False)[0]
    for r, lab in zip(results, labels):
        data = getattr(r, "dhat", None) if quantity == "dhat" \
            else getattr(r, quantity)
        if data is None:
            raise ValueError(f"{r.law_name} has no {quantity}")
        for i, ax in enumerate(axes):
            _plot_signal(ax, r.t, np.asarray(data)[i], None, lab, zoom=False)
    for i, ax in enumerate(axes):
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{quantity} {i + 1} ({units[quantity]})")
        ax.grid(True, alpha=0.3)
        _legend(ax)
    fig.suptitle(title or f"{results[0].law_name}: {quantity}")
    return fig

"""Stability regions in a plane of two gains, checked against simulations.

The region is where the Routh conditions of a characteristic polynomial
(default: eq. 6, ``s^3 + kd s^2 + kp s + ki``, giving ``kd > 0, ki > 0,
kd*kp > ki``) hold, with the other gains fixed.  Overlaid points come from
simulating the *nonlinear* closed loop of controller (a) with
``manipctl.simulate`` and classifying each finite run by whether its tracking
error *decays* or *does not decay* (a finite-time check of the simulated
error, not a stability proof: it says neither "converged" nor "diverged").
"""

from __future__ import annotations

import numbers

import numpy as np
import sympy

__all__ = ["stability_region_grid", "classify_gain_points", "plot_stability_region"]

_EQ6 = "s^3 + kd*s^2 + kp*s + ki"
_DEFAULT_RANGES = {"kd": (0.0, 30.0), "kp": (0.0, 60.0), "ki": (0.0, 60.0)}


def _resolve(polynomial, x, y, fixed):
    from .routh import routh_array
    r = routh_array(_EQ6 if polynomial is None else polynomial)
    if not r.symbolic:
        raise ValueError("the polynomial has no symbolic gains to plot a region over")
    names = {sym.name: sym for sym in r.free_symbols}
    for axis, name in (("x", x), ("y", y)):
        if name not in names:
            raise ValueError(f"{axis}={name!r} is not a gain of {r.polynomial.as_expr()} "
                             f"(gains: {', '.join(sorted(names))})")
    if x == y:
        raise ValueError("x and y must be different gains")
    fixed = dict(fixed or {})
    for key, val in fixed.items():
        if key not in names:
            raise ValueError(f"fixed gain {key!r} is not in {r.polynomial.as_expr()}")
        if key in (x, y):
            raise ValueError(f"{key!r} cannot be both an axis and fixed")
        if isinstance(val, bool) or not isinstance(val, numbers.Real) or not np.isfinite(val):
            raise ValueError(f"fixed gain {key}={val!r} must be a finite number")
    missing = set(names) - {x, y} - set(fixed)
    if missing:
        raise ValueError(f"give a value for every other gain in fixed= (missing: "
                         f"{', '.join(sorted(missing))})")
    return r, names, fixed


def _range_for(ranges, name, index):
    if ranges is None:
        rng = _DEFAULT_RANGES.get(name, (0.0, 50.0))
    elif isinstance(ranges, dict):
        rng = ranges.get(name, _DEFAULT_RANGES.get(name, (0.0, 50.0)))
    else:
        rng = ranges[index]
    lo, hi = (float(v) for v in rng)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ValueError(f"range for {name} must be (low, high) with low < high, got {rng}")
    return lo, hi


def stability_region_grid(x="kp", y="ki", fixed=None, ranges=None, *, resolution=201,
                          polynomial=None):
    """Evaluate the Routh stability conditions on a grid of two gains.

    Parameters
    ----------
    x, y : str, optional
        Names of the gains on the horizontal and vertical axes (default
        ``'kp'`` and ``'ki'``).
    fixed : dict, optional
        Values of every other gain, e.g. ``{'kd': 12}`` (default for eq. 6).
    ranges : dict or pair of (float, float), optional
        ``{'kp': (0, 60), 'ki': (0, 60)}`` or ``((x_lo, x_hi), (y_lo, y_hi))``.
    resolution : int, optional
        Grid points per axis (default 201).
    polynomial : str or sympy.Expr, optional
        Characteristic polynomial in ``s`` with symbolic gains (default
        eq. 6: ``s^3 + kd*s^2 + kp*s + ki``).

    Returns
    -------
    dict
        ``'x'``, ``'y'`` (1-D grids), ``'stable'`` (bool array of shape
        ``(len(y), len(x))``), ``'conditions'`` (with ``fixed`` substituted)
        and ``'routh'`` (the symbolic :class:`RouthArray`).

    Raises
    ------
    ValueError
        If a gain name is unknown, a gain is neither on an axis nor fixed, or a
        range is invalid.

    Examples
    --------
    >>> g = stability_region_grid(fixed={"kd": 12}, ranges=((0, 10), (0, 200)),
    ...                           resolution=11)
    >>> bool(g["stable"][1, 5])             # kp = 5, ki = 20 < 12 * 5
    True
    """
    if isinstance(resolution, bool) or not isinstance(resolution, numbers.Integral) \
            or resolution < 2:
        raise ValueError(f"resolution must be an integer >= 2, got {resolution!r}")
    if fixed is None and polynomial is None:
        fixed = {"kd": 12.0}
    r, names, fixed = _resolve(polynomial, x, y, fixed)
    fixed_subs = {names[k]: sympy.nsimplify(v, rational=True) for k, v in fixed.items()}
    conds = [c.subs(fixed_subs) for c in r.conditions]
    xs = np.linspace(*_range_for(ranges, x, 0), int(resolution))
    ys = np.linspace(*_range_for(ranges, y, 1), int(resolution))
    xx, yy = np.meshgrid(xs, ys)
    stable = np.ones_like(xx, dtype=bool)
    near = np.zeros_like(xx, dtype=bool)
    for c in conds:
        if c is sympy.true:
            continue
        if c is sympy.false:
            stable[:] = False
            continue
        f = sympy.lambdify((names[x], names[y]), c, modules="numpy")
        stable &= np.broadcast_to(np.asarray(f(xx, yy), dtype=bool), xx.shape)
        near |= _near_boundary(c, names[x], names[y], xx, yy)
    # The conditions were evaluated in floating point; where a point sits on
    # (or within rounding of) a boundary, the one exact verdict decides, so
    # the grid agrees with routh_verdict / errortf (kd=3: kp=0.1, ki=0.3 is
    # marginal, not stable, although 3 * 0.1 > 0.3 in binary).
    if near.any():
        from .routh import routh_verdict
        expr = r.polynomial.as_expr().subs(fixed_subs)
        for i, j in zip(*np.nonzero(near)):
            coeffs = sympy.Poly(expr.subs({names[x]: sympy.Rational(repr(float(xx[i, j]))),
                                           names[y]: sympy.Rational(repr(float(yy[i, j])))}),
                                r.variable).all_coeffs()
            try:
                stable[i, j] = routh_verdict(coeffs) == "stable"
            except ValueError:  # the zero polynomial: not stable
                stable[i, j] = False
    return {"x": xs, "y": ys, "stable": stable, "conditions": conds, "routh": r}


def _near_boundary(cond, sx, sy, xx, yy, rel=1e-9):
    """Grid points where ``lhs - rhs`` of `cond` is zero to rounding."""
    lhs, rhs = getattr(cond, "lhs", None), getattr(cond, "rhs", None)
    if lhs is None:
        return np.zeros(xx.shape, dtype=bool)
    f = sympy.lambdify((sx, sy), [lhs, rhs], modules="numpy")
    with np.errstate(all="ignore"):
        a, b = (np.broadcast_to(np.asarray(v, dtype=float), xx.shape) for v in f(xx, yy))
        return np.abs(a - b) <= rel * (np.abs(a) + np.abs(b))


def classify_gain_points(points, x="kp", y="ki", fixed=None, *, t_final=10.0,
                         disturbance=(0.0, 0.0), error_tol=1e-3, engine="block"):
    """Simulate the nonlinear loop of controller (a) at gain points: does the error decay?

    A run is classified as *decays* if it did not diverge and its tracking
    error over the last quarter of the run is below ``error_tol`` or below
    its peak over the first quarter (the initial error is forgotten, not
    amplified); otherwise as *does not decay*.  This classifies a finite
    simulation, not the loop's asymptotic stability: points very close to the
    Routh boundary have slow modes that a finite run cannot judge; lengthen
    ``t_final`` there.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        ``(x, y)`` gain values.
    x, y : str, optional
        Gain names of the two columns (default ``'kp'``, ``'ki'``).
    fixed : dict, optional
        The remaining gains of ``kd, kp, ki`` (default ``{'kd': 12}``).
    t_final : float, optional
        Simulated time in s (default 10).
    disturbance : sequence of 2 float, optional
        Constant disturbance in N m (default zero).
    error_tol : float, optional
        Error (rad) over the last quarter below which a run counts as
        decayed (default 1e-3).
    engine : {'block', 'fast'}, optional
        Engine for ``manipctl.simulate`` (default 'block').

    Returns
    -------
    ndarray of bool, shape (N,)
        True where the simulated tracking error decays, False where it does
        not decay.

    Raises
    ------
    ValueError
        If ``points`` is not an (N, 2) array or the gains do not make a full
        ``kd, kp, ki`` set.

    Examples
    --------
    >>> classify_gain_points([[21, 10], [1, 20]], fixed={"kd": 12})  # doctest: +SKIP
    array([ True, False])
    """
    from ..sim.engine import simulate
    from .placement import _classify_error
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2), got {pts.shape}")
    fixed = {"kd": 12.0} if fixed is None else dict(fixed)
    out = np.zeros(len(pts), dtype=bool)
    for k, (a, b) in enumerate(pts):
        gains = dict(fixed)
        gains[x], gains[y] = float(a), float(b)
        if set(gains) != {"kd", "kp", "ki"}:
            raise ValueError(f"x, y and fixed must give exactly kd, kp, ki (got "
                             f"{', '.join(sorted(gains))})")
        res = simulate("inverse-dynamics", gains=gains, disturbance=tuple(disturbance),
                       t_final=t_final, engine=engine)
        out[k] = _classify_error(res.t, res.error, res.diverged, error_tol)[0]
    return out


def plot_stability_region(x="kp", y="ki", fixed=None, ranges=None, simulate_points=0, *,
                          resolution=201, polynomial=None, seed=0, t_final=10.0,
                          disturbance=(0.0, 0.0), engine="block", ax=None):
    """Plot the Routh stability region of two gains, with simulated points.

    The shading is where the Routh conditions hold ("Routh: stable"); the
    markers say whether a finite simulation's tracking error decays, which
    is evidence for, not a proof of, the region.

    Parameters
    ----------
    x, y : str, optional
        Gains on the horizontal and vertical axes (default ``'kp'``, ``'ki'``).
    fixed : dict, optional
        Values of the other gains (default ``{'kd': 12}`` for eq. 6).
    ranges : dict or pair of (float, float), optional
        Axis ranges, e.g. ``{'kp': (0, 60), 'ki': (0, 60)}``.
    simulate_points : int, optional
        Number of random gain points (seeded) at which the nonlinear loop of
        controller (a) is simulated and drawn as "simulated T s: error
        decays" (o) or "... error does not decay" (x) markers, classified by
        :func:`classify_gain_points`; 0 (default) draws none.  Only for eq. 6.
    resolution : int, optional
        Grid points per axis for the shading (default 201).
    polynomial : str or sympy.Expr, optional
        Characteristic polynomial with symbolic gains (default eq. 6).
    seed : int, optional
        Seed of the random points (default 0).
    t_final : float, optional
        Simulated time per point in s (default 10).
    disturbance : sequence of 2 float, optional
        Constant disturbance for the simulations (default zero).
    engine : {'block', 'fast'}, optional
        Simulation engine (default 'block').
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (default: a new figure).

    Returns
    -------
    matplotlib.figure.Figure
        The figure; ``fig.stability_region`` holds the grid dict of
        :func:`stability_region_grid` plus ``'points'`` and
        ``'points_stable'`` (True where the simulated error decays; both
        None without simulated points).

    Raises
    ------
    ValueError
        For unknown gains or invalid ranges, or ``simulate_points`` with a
        polynomial other than eq. 6.

    Examples
    --------
    >>> fig = plot_stability_region("kp", "ki", fixed={"kd": 12},
    ...                             ranges={"kp": (0, 40), "ki": (0, 400)})
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if fixed is None and polynomial is None:
        fixed = {"kd": 12.0}
    grid = stability_region_grid(x, y, fixed, ranges, resolution=resolution,
                                 polynomial=polynomial)
    if isinstance(simulate_points, bool) or not isinstance(simulate_points, numbers.Integral) \
            or simulate_points < 0:
        raise ValueError(f"simulate_points must be an integer >= 0, got {simulate_points!r}")
    if ax is None:
        fig, ax = plt.subplots(figsize=(6, 4.5))
    else:
        fig = ax.figure
    xs, ys, st = grid["x"], grid["y"], grid["stable"]
    ax.contourf(xs, ys, st.astype(float), levels=[0.5, 1.5], colors=["#cfe8cf"])
    if st.any() and not st.all():
        ax.contour(xs, ys, st.astype(float), levels=[0.5], colors=["#2b7a2b"],
                   linewidths=1.5)
    handles = [Patch(facecolor="#cfe8cf", edgecolor="#2b7a2b", label="Routh: stable")]
    pts = pts_stable = None
    if simulate_points:
        if polynomial is not None:
            raise ValueError("simulate_points needs the eq. 6 polynomial (controller (a))")
        rng = np.random.default_rng(seed)
        pts = np.column_stack([rng.uniform(xs[0], xs[-1], simulate_points),
                               rng.uniform(ys[0], ys[-1], simulate_points)])
        pts_stable = classify_gain_points(pts, x, y, fixed, t_final=t_final,
                                          disturbance=disturbance, engine=engine)
        ax.plot(pts[pts_stable, 0], pts[pts_stable, 1], "o", color="#1f5fbf", ms=5)
        ax.plot(pts[~pts_stable, 0], pts[~pts_stable, 1], "x", color="#c0392b", ms=6)
        handles += [Line2D([], [], marker="o", ls="", color="#1f5fbf",
                           label=f"simulated {t_final:g} s: error decays"),
                    Line2D([], [], marker="x", ls="", color="#c0392b",
                           label=f"simulated {t_final:g} s: error does not decay")]
    fixed_txt = ", ".join(f"{k} = {v:g}" for k, v in (fixed or {}).items())
    conds = ", ".join(str(c) for c in grid["routh"].conditions)
    if polynomial is None:      # eq. 6: the gains of law (a), with their units
        from ..laws import get_law
        law = get_law("inverse-dynamics")
        ax.set_xlabel(law.gain_label(x))
        ax.set_ylabel(law.gain_label(y))
    else:                       # a polynomial of the user's: names only
        ax.set_xlabel(x)
        ax.set_ylabel(y)
    ax.set_xlim(xs[0], xs[-1])
    ax.set_ylim(ys[0], ys[-1])
    ax.set_title(f"Stability region ({conds})" + (f"\n{fixed_txt}" if fixed_txt else ""),
                 fontsize=9)
    ax.legend(handles=handles, loc="best", fontsize=8)
    grid["points"], grid["points_stable"] = pts, pts_stable
    fig.stability_region = grid
    return fig

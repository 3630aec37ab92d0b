"""MIMO margins of any law over the reference, the workspace and the payload.

:func:`margin_map` linearises the closed loop -- the law's python-control
system and the arm (:func:`manipctl.sim.block.arm_system`), cut at the
arm's torque input on every joint at once -- with ``ct.linearize`` at a
set of operating points, and reports at each the MIMO loop
``L = -d tau_out / d tau_in``, its balanced disk margin
(:func:`~manipctl.design.margins.mimo_disk_margin`) and the singular values
of the sensitivity ``S = (I + L)^-1`` and the complementary sensitivity
``T = L (I + L)^-1`` (each formed by ``ct.feedback``, so ``S + T = I`` is a
check, not a definition).

The operating points are either

* **along the reference** (`times`): the arm exactly on the reference,
  ``q = q_d(t)``, ``dq = dq_d(t)``, accelerating as ``ddq_d(t)``, or
* **over the workspace** (`configurations`): at rest at ``q*`` (the
  reference held constant at ``q*``),

for each payload the controller does not know (its model is the arm
without the payload).  The law's states there are solved for: they must
make the controller ask exactly for the torque that keeps the arm on the
reference, and stay still (an integrator holding the payload's gravity,
say).  A point where no such states exist (a law that cannot hold the arm
there) is refused with the point named.  The linearisation at a moving
point is a frozen-time one: a local picture of the loop, not a proof of
stability of the time-varying loop.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from .._validate import quote
from ..laws import get_law
from ..model import as_arm_model
from .margins import loop_diagram

__all__ = ["margin_map", "MarginMap", "operating_loop", "MAX_POINTS"]

#: Operating points (points times payloads) a map may hold.
MAX_POINTS = 2000
#: Frequencies of the default grid of a map (log-spaced).
MAP_GRID_POINTS = 1500


def operating_loop(law, gains=None, *, qd, dqd=None, ddqd=None, arm=None,
                   model=None):
    """The MIMO loop linearised with the arm exactly on a reference point.

    Parameters
    ----------
    law : str or ControlLaw
        Any law with a continuous-time python-control system.
    gains : dict, optional
    qd, dqd, ddqd : array_like
        The reference at the point (``dqd``, ``ddqd`` default 0: at rest).
    arm : arm model, optional
        The true arm, payload included (default Table I).
    model : arm model, optional
        The controller's model (default `arm`: a perfect model).

    Returns
    -------
    L : control.StateSpace
        ``-d tau_out / d tau_in`` (negative feedback), inputs ``tau_in[i]``,
        outputs ``tau_out[i]``.
    states : ndarray
        The law's states at the point.

    Raises
    ------
    ValueError
        If no law states keep the arm on the reference there.
    """
    from scipy.optimize import least_squares

    law = get_law(law)
    g = law.validate_gains(gains)
    arm = as_arm_model(arm, "arm")
    model = arm if model is None else as_arm_model(model, "model")
    n = arm.n

    def vec(name, v):
        v = np.zeros(n) if v is None else np.asarray(v, dtype=float).reshape(-1)
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{name} must be {n} finite numbers")
        return v
    qd, dqd, ddqd = vec("qd", qd), vec("dqd", dqd), vec("ddqd", ddqd)
    sys = loop_diagram(law, g, arm, model=model)
    nz = sys.nstates - 2 * n
    ref = np.concatenate([qd, dqd, ddqd, np.zeros(n)])

    def point(z):
        x = np.concatenate([qd, dqd, z])
        u = np.concatenate([np.zeros(n), ref])
        tau = np.asarray(sys.output(0.0, x, u), dtype=float)  # no feedthrough
        u[:n] = tau
        return x, u

    def residual(z):
        # on the reference (dq, ddq as the reference's) and the law still
        x, u = point(z)
        want = np.concatenate([dqd, ddqd, np.zeros(nz)])
        return np.asarray(sys._rhs(0.0, x, u), dtype=float) - want

    z = np.zeros(nz)
    if nz:
        sol = least_squares(residual, z, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                            method="lm")
        z = sol.x
    x0, u0 = point(z)
    scale = 1.0 + float(np.max(np.abs(u0[:n]), initial=0.0))
    if np.max(np.abs(residual(z)), initial=0.0) > 1e-8 * scale:
        raise ValueError(
            f"law {law.name!r} cannot hold the arm on the reference at "
            f"q = {np.round(qd, 4).tolist()} (no law states give the torque "
            "it needs): no operating point to linearise about")
    lin = ct.linearize(sys, x0, u0)
    L = -ct.ss(lin.A, lin.B[:, :n], lin.C, lin.D[:, :n],
               inputs=[f"tau_in[{i}]" for i in range(n)],
               outputs=[f"tau_out[{i}]" for i in range(n)], name="L")
    return L, z


def _response(sys, omega):
    """``C (jw I - A)^-1 B + D`` at every frequency, shape (len(omega), p, m).

    One batched solve (python-control's ``sys(s)`` solves frequency by
    frequency, a hundred times slower for a map).
    """
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    if not A.size:
        return np.broadcast_to(D, (len(omega),) + D.shape).astype(complex)
    M = 1j * np.asarray(omega)[:, None, None] * np.eye(A.shape[0]) - A
    return C @ np.linalg.solve(M, np.broadcast_to(B, (len(omega),) + B.shape)) + D


def _sensitivities(L, omega):
    """S and T by ``ct.feedback``, their singular values on `omega`, stability."""
    n = L.ninputs
    eye = ct.ss([], [], [], np.eye(n))
    S = ct.feedback(eye, L)          # (I + L)^-1
    T = ct.feedback(L, eye)          # L (I + L)^-1
    rs, rt = _response(S, omega), _response(T, omega)
    sv_s = np.linalg.svd(rs, compute_uv=False)
    sv_t = np.linalg.svd(rt, compute_uv=False)
    stable = bool(np.all(np.real(ct.poles(S)) < 0))
    # the balanced disk margin from S - I/2 (mimo_disk_margin's rule)
    worst = np.linalg.svd(rs - np.eye(n) / 2, compute_uv=False)[:, 0].max()
    dm = (1.0 / worst if worst > 0 else math.inf) if stable else 0.0
    return S, T, sv_s, sv_t, stable, dm


def _times_or_configurations(times, configurations, n):
    if times is not None and configurations is not None:
        raise ValueError("give times (points along the reference) or "
                         "configurations (rest points), not both")
    if configurations is not None:
        q = np.asarray(configurations, dtype=float)
        if q.ndim != 2 or q.shape[1] != n or not q.size or \
                not np.all(np.isfinite(q)):
            raise ValueError(f"configurations must be a list of {n}-vectors of "
                             f"finite joint angles, got {quote(configurations)}")
        return "workspace", q
    t = np.asarray(np.linspace(0.0, 10.0, 11) if times is None else times,
                   dtype=float).reshape(-1)
    if not t.size or not np.all(np.isfinite(t)) or np.any(t < 0):
        raise ValueError(f"times must be finite times >= 0, got {quote(times)}")
    return "reference", t


def margin_map(law, gains=None, *, times=None, configurations=None,
               payloads=(0.0,), arm=None, model=None, reference=None,
               omega=None):
    """MIMO disk margin and singular values of S and T over operating points.

    See the module docstring.  The points are ``len(times)`` (or
    ``len(configurations)``) times ``len(payloads)``, at most
    :data:`MAX_POINTS`.

    Parameters
    ----------
    law : str or ControlLaw
        Any law with a continuous-time python-control system.
    gains : dict, optional
        Gains overriding the law's defaults.
    times : array_like, optional
        Times (s) of the points along the reference (default 0, 1, ..., 10).
    configurations : array_like, optional
        Rest configurations ``q*`` instead (one row a point).
    payloads : sequence of float
        Payloads (kg) on the true arm, unknown to the controller.
    arm : arm model, optional
        The arm (default Table I); without the payload, the controller's
        model too unless `model` is given.
    model : arm model, optional
        The controller's model (default `arm`).
    reference : optional
        The reference (default the paper's; anything ``simulate`` takes).
    omega : array_like, optional
        Frequencies (rad/s) (default :data:`MAP_GRID_POINTS` log-spaced,
        two decades beyond the poles and zeros of the first point's loop).

    Returns
    -------
    MarginMap

    Raises
    ------
    ValueError
        For bad points or payloads, too many points, or a point where the
        law cannot hold the arm on the reference.

    Examples
    --------
    >>> m = margin_map("inverse-dynamics", times=[0.0, 2.0], payloads=[0.0, 1.0])
    >>> m.disk_margin.shape
    (2, 2)
    """
    from ..model.reference import as_reference, paper_reference
    from .margins import _grid
    law = get_law(law)
    g = law.validate_gains(gains)
    arm = as_arm_model(arm, "arm")
    model = arm if model is None else as_arm_model(model, "model")
    n = arm.n
    kind, points = _times_or_configurations(times, configurations, n)
    pay = np.asarray(payloads, dtype=float).reshape(-1)
    if not pay.size or not np.all(np.isfinite(pay)) or np.any(pay < 0):
        raise ValueError(f"payloads must be finite masses >= 0 (kg), got "
                         f"{quote(payloads)}")
    if len(points) * pay.size > MAX_POINTS:
        raise ValueError(f"{len(points)} points x {pay.size} payloads = "
                         f"{len(points) * pay.size} operating points: at most "
                         f"{MAX_POINTS}")
    if kind == "reference":
        ref = paper_reference(n) if reference is None else \
            as_reference(reference, n)
        refs = [tuple(np.asarray(v, dtype=float) for v in ref.evaluate(float(t)))
                for t in points]
    else:
        refs = [(q, np.zeros(n), np.zeros(n)) for q in points]
    shape = (len(points), pay.size)
    loops = np.empty(shape, dtype=object)
    w = None
    disk = np.zeros(shape)
    stable = np.zeros(shape, dtype=bool)
    sv_s = sv_t = None
    for i, (qd, dqd, ddqd) in enumerate(refs):
        for k, p in enumerate(pay):
            true = arm.with_payload(arm.payload + p) if p else arm
            try:
                L, _ = operating_loop(law, g, qd=qd, dqd=dqd, ddqd=ddqd,
                                      arm=true, model=model)
            except ValueError as exc:
                where = (f"t = {points[i]:g} s" if kind == "reference"
                         else f"q* = {np.round(points[i], 4).tolist()}")
                raise ValueError(f"{where}, payload {p:g} kg: {exc}") from None
            if w is None:
                w = _grid(L, omega) if omega is not None else _map_grid(L)
                sv_s = np.zeros(shape + (w.size, n))
                sv_t = np.zeros(shape + (w.size, n))
            _, _, s_s, s_t, ok, dm = _sensitivities(L, w)
            loops[i, k] = L
            sv_s[i, k], sv_t[i, k] = s_s, s_t
            stable[i, k], disk[i, k] = ok, dm
    return MarginMap(law=law, gains=g, kind=kind, points=points, payloads=pay,
                     omega=w, disk_margin=disk, stable=stable,
                     sigma_s=sv_s, sigma_t=sv_t, loops=loops)


def _map_grid(L):
    """Two decades beyond every pole of the loop and of the closed loop."""
    eye = ct.ss([], [], [], np.eye(L.ninputs))
    roots = np.concatenate([ct.poles(L), ct.poles(ct.feedback(L, eye))])
    mags = np.abs(roots[np.isfinite(roots)])
    mags = mags[mags > 1e-9]
    lo, hi = (mags.min(), mags.max()) if mags.size else (1.0, 1.0)
    return np.logspace(math.log10(lo) - 2, math.log10(hi) + 2, MAP_GRID_POINTS)


class MarginMap:
    """MIMO margins over operating points (from :func:`margin_map`).

    Parameters
    ----------
    **kw
        The attributes below, by name.

    Attributes
    ----------
    law : ControlLaw
    gains : dict
    kind : {'reference', 'workspace'}
        Points along the reference (``points``: times) or at rest
        (``points``: configurations, one row each).
    points : ndarray
    payloads : ndarray
        Payloads (kg), unknown to the controller.
    omega : ndarray
        Frequencies (rad/s).
    disk_margin : ndarray, shape (points, payloads)
        Balanced MIMO disk margin (0 where the frozen closed loop is
        unstable).
    stable : ndarray of bool, shape (points, payloads)
        Whether the linearised closed loop (the poles of S) is stable.
    sigma_s, sigma_t : ndarray, shape (points, payloads, omega, joints)
        Singular values of S and T, largest first.
    loops : ndarray of control.StateSpace, shape (points, payloads)
        The loops ``L``.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)

    @property
    def sensitivity_peak(self):
        """``max_w sigma_max(S)`` per point (ndarray, shape (points, payloads))."""
        return self.sigma_s[..., 0].max(axis=-1)

    @property
    def complementary_peak(self):
        """``max_w sigma_max(T)`` per point (ndarray, shape (points, payloads))."""
        return self.sigma_t[..., 0].max(axis=-1)

    def _label(self, i):
        if self.kind == "reference":
            return f"t={self.points[i]:g} s"
        return "q*=(" + ", ".join(f"{x:.3g}" for x in self.points[i]) + ")"

    def worst(self):
        """The point and payload of the smallest disk margin.

        Returns
        -------
        (int, int)
        """
        i, k = np.unravel_index(int(np.argmin(self.disk_margin)),
                                self.disk_margin.shape)
        return int(i), int(k)

    def __repr__(self):
        i, k = self.worst()
        where = "along the reference" if self.kind == "reference" \
            else "over the workspace"
        return (f"<MarginMap {self.law.name}: {len(self.points)} points x "
                f"{len(self.payloads)} payloads {where}; disk margin "
                f"{self.disk_margin.min():.3g} to {self.disk_margin.max():.3g} "
                f"(worst at {self._label(i)}, payload {self.payloads[k]:g} kg); "
                f"{int((~self.stable).sum())} unstable>")

    def table(self):
        """Disk margin, peak ``sigma_max(S)`` and ``(T)`` per point, as text.

        Returns
        -------
        str
        """
        rows = [f"MIMO margins of {self.law.name} ("
                + ", ".join(f"{k}={v:g}" for k, v in self.gains.items())
                + "), loop broken at the arm's input, linearised",
                f"{'point':24s} {'payload':>8s} {'disk_margin':>12s} "
                f"{'max sv(S)':>10s} {'max sv(T)':>10s} {'stable':>7s}"]
        ps, pt = self.sensitivity_peak, self.complementary_peak
        for i in range(len(self.points)):
            for k, p in enumerate(self.payloads):
                rows.append(f"{self._label(i):24s} {p:8g} "
                            f"{self.disk_margin[i, k]:12.4g} {ps[i, k]:10.4g} "
                            f"{pt[i, k]:10.4g} {str(bool(self.stable[i, k])):>7s}")
        return "\n".join(rows)

    def to_dict(self):
        """JSON-ready: the points, payloads and the margins (no curves).

        Returns
        -------
        dict
        """
        def num(x):
            return float(x) if math.isfinite(x) else None
        return {"law": self.law.name, "gains": dict(self.gains),
                "kind": self.kind, "points": np.asarray(self.points).tolist(),
                "payloads": self.payloads.tolist(),
                "disk_margin": [[num(x) for x in r] for r in self.disk_margin],
                "sensitivity_peak": self.sensitivity_peak.tolist(),
                "complementary_peak": self.complementary_peak.tolist(),
                "stable": self.stable.tolist()}

    def plot(self):
        """Disk margin over the points (one line a payload) and the singular
        values of S and T at the worst point.

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt
        fig, (a, b) = plt.subplots(1, 2, figsize=(10.0, 3.8),
                                   layout="constrained")
        x = self.points if self.kind == "reference" else \
            np.arange(len(self.points))
        for k, p in enumerate(self.payloads):
            a.plot(x, self.disk_margin[:, k], "o-", ms=3, label=f"payload {p:g} kg")
        a.set_xlabel("t (s) along the reference" if self.kind == "reference"
                     else "configuration")
        if self.kind != "reference":
            a.set_xticks(x, [self._label(i)[3:] for i in range(len(x))],
                         rotation=30, fontsize=7)
        a.set_ylabel("MIMO disk margin")
        a.set_ylim(bottom=0)
        a.set_title(f"{self.law.name}: disk margin")
        a.legend(fontsize=8)
        i, k = self.worst()
        for j in range(self.sigma_s.shape[-1]):
            b.loglog(self.omega, self.sigma_s[i, k, :, j], "C0",
                     lw=1.5 if j == 0 else 0.8,
                     label="singular values of S" if j == 0 else None)
            b.loglog(self.omega, self.sigma_t[i, k, :, j], "C3--",
                     lw=1.5 if j == 0 else 0.8,
                     label="singular values of T" if j == 0 else None)
        b.set_xlabel("frequency (rad/s)")
        b.set_title(f"worst point: {self._label(i)}, payload "
                    f"{self.payloads[k]:g} kg"
                    + ("" if self.stable[i, k] else " (unstable)"), fontsize=9)
        b.legend(fontsize=8)
        return fig

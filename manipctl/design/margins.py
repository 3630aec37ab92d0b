"""Stability margins of a law, per joint, with the loop broken at the arm's input.

Two sources of the per-joint loop transfer function ``L(s)``, one rule each:

* **a declared per-joint model with an acceleration input** (law (a), eq. 6):
  with a perfect model the arm seen from the acceleration ``v`` at its input
  is the double integrator ``1/s^2`` per joint, and the declared error model
  ``E/Delta = N(s)/D(s)`` is that plant times the input sensitivity, so
  ``S = s^2 N / D`` and ``L = 1/S - 1 = (D - s^2 N) / (s^2 N)``.  For eq. 6,
  ``N = s`` and ``D = s^3 + kd s^2 + kp s + ki`` give
  ``L = (kd s^2 + kp s + ki) / s^3`` (and ``1 + L = D / s^3``);
* **any other law with a linear model** (law (b)'s frozen model is a
  transfer *matrix* from a torque): the nonlinear diagram -- the law's
  python-control system and the arm -- is linearised with ``ct.linearize``
  at rest at ``q*``, with joint ``i``'s torque cut between the controller
  and the arm and every other joint closed (the loop-at-a-time margin):
  ``L_i = -tau_out[i] / tau_in[i]``.

:func:`loop_transfer` gives that linearised loop for any law (all joints cut
at once: the MIMO loop whose disk margin :func:`margins` reports too).  An
``arm`` or ``q_star`` given to :func:`margins` asks for that arm's loop, so
law (a) is then linearised too (``source='linearised'``): with gravity the
torque loop is ``(D K - G') (D s^2 + G')^-1``, whose margins differ from
eq. 6's by the gravity stiffness ``G' = dG/dq`` at ``q*``.

The margins are python-control's: ``ct.stability_margins`` (gain and phase
margins, crossover frequencies) and ``ct.disk_margins`` (balanced disk
margin, skew 0); the delay margin is the phase margin over its gain
crossover frequency (the smallest over all crossovers) and the sensitivity
peak ``max |1/(1 + L(jw))|`` on the same frequency grid as the disk margin.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from ..laws import get_law
from ..model import as_arm_model

__all__ = ["margins", "MarginsResult", "loop_transfer", "loop_diagram", "joint_loop",
           "mimo_disk_margin", "KEYS"]

#: Result keys, named as python-control names the quantities.
KEYS = ("gain_margin", "phase_margin", "delay_margin", "disk_margin",
        "disk_gain_margin", "disk_phase_margin", "gain_crossover_frequency",
        "phase_crossover_frequency", "sensitivity_peak",
        "sensitivity_peak_frequency")
#: Points of the default frequency grid (log-spaced).
GRID_POINTS = 4000


def _siso_declared(law):
    """Whether the law declares a per-joint model with an acceleration input."""
    lin = law.linear
    return lin is not None and lin.transfer is None and lin.input == "delta"


_SOURCES = ("auto", "declared", "linearised")


def _source(law, source, arm, q_star):
    """'declared' or 'linearised' for a `source` request (see :func:`margins`)."""
    if source not in _SOURCES:
        raise ValueError(f"source must be one of {', '.join(_SOURCES)}, got "
                         f"{str(source)[:40]!r}")
    if source == "declared" and not _siso_declared(law):
        raise ValueError(f"law {law.name!r} declares no per-joint model "
                         "with an acceleration input: use source='linearised'")
    if source == "auto":
        # an arm or a rest point asks for the loop of that arm, linearised
        return "declared" if _siso_declared(law) and arm is None \
            and q_star is None else "linearised"
    return source


def joint_loop(law, gains=None, joint=0, *, arm=None, q_star=None,
               source="auto"):
    """The loop transfer function of one joint, broken at the arm's input.

    Parameters
    ----------
    law : str or ControlLaw
        A law with a linear error model (``law.has_linear_model``).
    gains : dict, optional
        Gains overriding the law's defaults.
    joint : int
        Joint index (for a declared per-joint model every joint has the
        same loop).
    arm : arm model, optional
        The arm of the linearised loop (default Table I); unused for a
        declared per-joint model.
    q_star : array_like, optional
        Rest configuration of the linearisation (default the reference's
        start, ``(0, 0.5)``).
    source : {'auto', 'declared', 'linearised'}
        Where the loop comes from: the declared per-joint model, or the
        linearised diagram; ``'auto'`` takes the declared model when the law
        has one and neither `arm` nor `q_star` is given.

    Returns
    -------
    control.TransferFunction
        SISO ``L(s)`` in negative feedback (``1 + L`` is the return
        difference).

    Raises
    ------
    ValueError
        For a law without a linear model, or a joint the arm lacks.

    Examples
    --------
    >>> print(joint_loop("inverse-dynamics"))  # doctest: +NORMALIZE_WHITESPACE
    <TransferFunction>: L
    Inputs (1): ['u']
    Outputs (1): ['y']
    <BLANKLINE>
      12 s^2 + 21 s + 10
      ------------------
             s^3
    """
    law = get_law(law)
    if not law.has_linear_model:
        raise ValueError(f"law {law.name!r} declares no linear error "
                         "model, so no loop to take margins of")
    g = law.validate_gains(gains)
    if _source(law, source, arm, q_star) == "declared":
        (num,), (den,) = law.error_coefficients(g)
        num, den = num[0], den[0]
        s2n = np.polymul([1.0, 0.0, 0.0], num)
        diff = np.polysub(den, s2n)
        return ct.tf(np.trim_zeros(diff, "f"), np.trim_zeros(s2n, "f"),
                     inputs="u", outputs="y", name="L")
    arm = as_arm_model(arm, "arm")
    joint = int(joint)
    if not 0 <= joint < arm.n:
        raise ValueError(f"joint must be 0 to {arm.n - 1}, got {joint}")
    lin = loop_transfer(law, g, arm=arm, q_star=q_star, joints=(joint,))
    # (python-control's state-space minreal needs slycot; the transfer
    # function's cancels the pole-zero pairs of the closed joints' modes)
    tf = ct.tf(lin).minreal(tol=1e-7)
    return ct.tf(tf.num[0][0], tf.den[0][0], inputs="u", outputs="y", name="L")


def loop_diagram(law, gains, arm, *, model=None, cut=None):
    """The law's closed loop on `arm` with the torque of the `cut` joints broken.

    The law's python-control system (:meth:`~manipctl.laws.ControlLaw.system`
    on the controller's `model`) and the arm
    (:func:`manipctl.sim.block.arm_system`) joined by signal names, except
    at the joints in `cut`, whose torque goes out (``tau_out[i]``) and comes
    in (``tau_in[i]``) separately: what :func:`loop_transfer` and
    :func:`~manipctl.design.margin_map.operating_loop` linearise.

    Parameters
    ----------
    law : ControlLaw
        A resolved law.
    gains : dict
        Its validated gains.
    arm : arm model
        The true arm.
    model : arm model, optional
        The controller's model (default: the law's nominal one for `arm`).
    cut : sequence of int, optional
        The joints cut (default all: the MIMO loop).

    Returns
    -------
    control.InterconnectedSystem
        Inputs ``tau_in[i]`` (the cut joints), ``qd[i]``, ``dqd[i]``,
        ``ddqd[i]``, ``d[i]``; outputs ``tau_out[i]``; the arm's states lead.

    Raises
    ------
    ValueError
        For a law sampled at these gains (no continuous-time loop).
    """
    from ..sim.block import arm_system

    n = arm.n
    cut = tuple(range(n)) if cut is None else tuple(cut)
    ctrl = law.system(gains, model=model, name="controller")
    if ctrl.dt not in (0, None):
        raise ValueError(f"law {law.name!r} is sampled at these gains: "
                         "no continuous-time loop to linearise")
    plant = arm_system(arm, name="arm")
    conn = [[f"controller.{s}[{i}]", f"arm.{s}[{i}]"]
            for s in ("q", "dq") for i in range(n)]
    conn += [[f"arm.tau[{i}]", f"controller.tau[{i}]"]
             for i in range(n) if i not in cut]
    inplist = ([f"arm.tau[{i}]" for i in cut]
               + [f"controller.{s}[{i}]" for s in ("qd", "dqd", "ddqd")
                  for i in range(n)] + [f"arm.d[{i}]" for i in range(n)])
    inputs = ([f"tau_in[{i}]" for i in cut]
              + [f"{s}[{i}]" for s in ("qd", "dqd", "ddqd") for i in range(n)]
              + [f"d[{i}]" for i in range(n)])
    # the arm first: its states lead, as the callers' operating points assume
    return ct.interconnect([plant, ctrl], connections=conn, inplist=inplist,
                           inputs=inputs,
                           outlist=[f"controller.tau[{i}]" for i in cut],
                           outputs=[f"tau_out[{i}]" for i in cut],
                           check_unused=False)


def loop_transfer(law, gains=None, *, arm=None, q_star=None, joints=None):
    """The law and the arm linearised at rest, cut at the arm's torque input.

    The diagram is the law's python-control system
    (:meth:`~manipctl.laws.ControlLaw.system`, with a perfect model) and the
    arm (:func:`manipctl.sim.block.arm_system`), joined by signal names
    except at the joints in `joints`, whose torque goes out
    (``tau_out[i]``) and comes in (``tau_in[i]``) separately.  It is
    linearised with ``ct.linearize`` at ``q = qd = q*``, at rest, with the
    law's states zero and ``tau_in = G(q*)`` (the equilibrium of a law that
    compensates gravity; checked).

    Parameters
    ----------
    law : str or ControlLaw
    gains : dict, optional
    arm : arm model, optional
        Default Table I.
    q_star : array_like, optional
        Default the start of the arm's default reference
        (:func:`~manipctl.model.limits.default_reference`; ``(0, 0.5)`` on
        the 2-link arm).
    joints : sequence of int, optional
        The joints cut (default all: the MIMO loop).

    Returns
    -------
    control.StateSpace
        ``L`` in negative feedback: ``-tau_out / tau_in``, inputs
        ``tau_in[i]``, outputs ``tau_out[i]`` for the cut joints.

    Raises
    ------
    ValueError
        If the rest point is not an equilibrium of the loop (a law that
        does not hold the arm at rest there), or for a sampled law.
    """
    law = get_law(law)
    g = law.validate_gains(gains)
    arm = as_arm_model(arm, "arm")
    n = arm.n
    if q_star is None:
        # the start of the arm's own default reference, as a run starts:
        # eq. 22's (0, 0.5) was given to every arm and refused as "q_star
        # must be n numbers" on any arm but a 2-joint one
        from ..model.limits import default_reference
        q_star = default_reference(arm).evaluate(0.0)[0]
    q_star = np.asarray(q_star, dtype=float).reshape(-1)
    if q_star.shape != (n,) or not np.all(np.isfinite(q_star)):
        raise ValueError(f"q_star must be {n} finite numbers")
    cut = tuple(range(n)) if joints is None else tuple(int(j) for j in joints)
    sys = loop_diagram(law, g, arm, model=arm, cut=cut)
    grav = np.asarray(arm.gravity(q_star), dtype=float)
    x0 = np.concatenate([q_star, np.zeros(n), np.zeros(sys.nstates - 2 * n)])
    u0 = np.concatenate([grav[list(cut)], q_star, np.zeros(2 * n), np.zeros(n)])
    # the rest point must be an equilibrium with the cut closed: no drift,
    # and the controller asks for the torque the arm receives
    drift = np.asarray(sys._rhs(0.0, x0, u0), dtype=float)
    out = np.asarray(sys.output(0.0, x0, u0), dtype=float)
    scale = 1.0 + float(np.max(np.abs(grav), initial=0.0))
    if np.max(np.abs(drift), initial=0.0) > 1e-9 * scale or \
            np.max(np.abs(out - u0[:len(cut)]), initial=0.0) > 1e-9 * scale:
        raise ValueError(f"law {law.name!r} does not hold the arm at "
                         f"rest at q* = {np.round(q_star, 6).tolist()} with its "
                         "states zero: no equilibrium to linearise about")
    lin = ct.linearize(sys, x0, u0)
    return -ct.ss(lin.A, lin.B[:, :len(cut)], lin.C, lin.D[:, :len(cut)],
                  inputs=[f"tau_in[{i}]" for i in cut],
                  outputs=[f"tau_out[{i}]" for i in cut], name="L")


def _grid(L, omega):
    if omega is not None:
        w = np.asarray(omega, dtype=float).ravel()
        if w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise ValueError("omega must be at least 2 positive finite frequencies")
        return np.sort(w)
    # two decades beyond every pole and zero of the loop and the closed loop
    sys = ct.ss(L)
    roots = np.concatenate([np.linalg.eigvals(sys.A) if sys.nstates else [],
                            ct.zeros(L), ct.poles(ct.feedback(L, 1))])
    mags = np.abs(roots[np.isfinite(roots)])
    mags = mags[mags > 1e-9]
    lo, hi = (mags.min(), mags.max()) if mags.size else (1.0, 1.0)
    return np.logspace(math.log10(lo) - 2, math.log10(hi) + 2, GRID_POINTS)


def _closed_loop_stable(L):
    """Routh's verdict (the package's one) on the closed loop ``num + den`` of L."""
    from .routh import routh_verdict
    num = np.atleast_1d(np.asarray(L.num[0][0], dtype=float))
    den = np.atleast_1d(np.asarray(L.den[0][0], dtype=float))
    return routh_verdict(list(np.polyadd(num, den))) == "stable"


def _joint_margins(L, omega):
    w = _grid(L, omega)
    if not _closed_loop_stable(L):
        # the margins of an unstable closed loop measure nothing (disk_margins
        # does not check stability): no margin, and say why
        return {**dict.fromkeys(KEYS, math.nan), "disk_margin": 0.0,
                "closed_loop_stable": False}
    gm, pm, _sm, wpc, wgc, _wms = ct.stability_margins(L)
    # the delay margin: smallest phase margin (rad) over its crossover
    _, pms, _, _, wgcs, _ = ct.stability_margins(L, returnall=True)
    delays = [math.radians(p) / f for p, f in zip(np.atleast_1d(pms),
                                                  np.atleast_1d(wgcs))
              if np.isfinite(p) and f > 0]
    delay = min(delays) if delays else math.inf
    dm, dgm, dpm = ct.disk_margins(L, w, skew=0.0)
    resp = np.asarray(L(1j * w)).reshape(-1)
    sens = np.abs(1.0 / (1.0 + resp))
    k = int(np.argmax(sens))
    peak, where = float(sens[k]), float(w[k])
    # a proper loop tends to its feedthrough: |S(j inf)| may be the supremum
    # (law (a): S -> 1 from below), which no finite grid point reaches
    at_inf = abs(1.0 / (1.0 + float(np.real(ct.ss(L).D[0, 0]))))
    if at_inf >= peak:
        peak, where = at_inf, math.inf
    return {"gain_margin": float(gm), "phase_margin": float(pm),
            "delay_margin": float(delay), "disk_margin": float(dm),
            "disk_gain_margin": float(dgm), "disk_phase_margin": float(dpm),
            "gain_crossover_frequency": float(wgc),
            "phase_crossover_frequency": float(wpc),
            "sensitivity_peak": peak, "sensitivity_peak_frequency": where,
            "closed_loop_stable": True}


def mimo_disk_margin(L, omega):
    """Balanced (skew 0) disk margin of a MIMO loop, from the largest singular value.

    ``1 / max_w sigma_max(S(jw) - I/2)`` with ``S = (I + L)^-1`` -- the
    definition ``ct.disk_margins`` uses, with the largest singular value in
    place of the structured singular value, which python-control computes
    only with slycot (not installed here).  sigma_max bounds mu from above,
    so this margin is a lower bound of the multi-loop disk margin, equal to
    it when ``S`` is a scalar times the identity (law (a) with a perfect
    model and no gravity stiffness).

    Parameters
    ----------
    L : control.StateSpace or TransferFunction
        Square loop transfer matrix (negative feedback).
    omega : array_like
        Frequencies (rad/s).

    Returns
    -------
    float
    """
    w = np.asarray(omega, dtype=float)
    resp = np.asarray(L(1j * w))            # (p, m, len(w))
    if resp.ndim == 1:
        resp = resp.reshape(1, 1, -1)
    eye = np.eye(resp.shape[0])
    worst = 0.0
    for k in range(w.size):
        S = np.linalg.inv(eye + resp[:, :, k])
        worst = max(worst, float(np.linalg.svd(S - eye / 2, compute_uv=False)[0]))
    return 1.0 / worst if worst > 0 else math.inf


class MarginsResult:
    """Per-joint stability margins of a law (from :func:`margins`).

    Parameters
    ----------
    law : ControlLaw
    gains : dict
        The law's gains.
    loops : list of control.TransferFunction
        ``L(s)`` of each joint.
    joints : list of dict
        Each joint's margins, keys :data:`KEYS` (gains as ratios, phases in
        degrees, frequencies in rad/s, delays in s; ``inf`` where a margin
        does not exist) and ``closed_loop_stable`` (Routh on ``1 + L``; when
        False the disk margin is 0 and the others NaN).
    source : str
        ``'declared'`` (from the law's per-joint model) or ``'linearised'``.
    mimo_disk_margin : float or None
        The disk margin of the MIMO linearised loop (``'linearised'`` only;
        :func:`mimo_disk_margin`).
    omega : ndarray, optional
        The frequency grid of the disk margin and the sensitivity peak.

    Attributes
    ----------
    law, gains, loops, joints, source, mimo_disk_margin, omega
        As given.
    """

    def __init__(self, law, gains, loops, joints, source, mimo_disk_margin=None,
                 omega=None):
        self.law, self.gains, self.loops = law, gains, loops
        self.joints, self.source = joints, source
        self.mimo_disk_margin = mimo_disk_margin
        self.omega = omega

    def __repr__(self):
        j = self.joints[0]
        return (f"<MarginsResult {self.law.name}: {len(self.joints)} joint(s), "
                f"joint 1 gm={j['gain_margin']:.4g} pm={j['phase_margin']:.4g} deg "
                f"disk={j['disk_margin']:.4g} ({self.source})>")

    def to_dict(self):
        """JSON-ready: law, gains, source and the margins of each joint.

        Returns
        -------
        dict
            Non-finite numbers as ``None`` (JSON has no Infinity).
        """
        def num(x):
            return x if math.isfinite(x) else None
        return {"law": self.law.name, "gains": dict(self.gains),
                "source": self.source,
                "joints": [{k: (v if isinstance(v, bool) else num(v))
                            for k, v in j.items()} for j in self.joints],
                **({"mimo_disk_margin": num(self.mimo_disk_margin)}
                   if self.mimo_disk_margin is not None else {})}

    def table(self):
        """The margins as text, one row per quantity, one column per joint.

        Returns
        -------
        str
        """
        head = f"{'':28s}" + "".join(f"{'joint ' + str(i + 1):>14s}"
                                     for i in range(len(self.joints)))
        rows = [f"margins of {self.law.name} ("
                + ", ".join(f"{k}={v:g}" for k, v in self.gains.items())
                + f"), loop broken at the arm's input ({self.source})", head]
        for key in KEYS:
            rows.append(f"{key:28s}" + "".join(f"{j[key]:>14.6g}" for j in self.joints))
        for i, j in enumerate(self.joints):
            if not j["closed_loop_stable"]:
                rows.append(f"joint {i + 1}: the closed loop is unstable at these "
                            "gains: no margin")
        if self.mimo_disk_margin is not None:
            rows.append(f"{'MIMO disk_margin':28s}{self.mimo_disk_margin:>14.6g}")
        return "\n".join(rows)

    def plot(self, joint=0, kind="bode"):
        """Bode (``ct.bode_plot``, with margins) or Nyquist plot of a joint's loop.

        Parameters
        ----------
        joint : int
        kind : {'bode', 'nyquist'}

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt
        if kind not in ("bode", "nyquist"):
            raise ValueError(f"kind must be 'bode' or 'nyquist', got {kind!r}")
        if not 0 <= int(joint) < len(self.loops):
            raise ValueError(f"joint must be 0 to {len(self.loops) - 1}")
        fig = plt.figure(figsize=(6.0, 5.0), layout="constrained")
        L = self.loops[int(joint)]
        with plt.rc_context():
            plt.figure(fig.number)
            if kind == "bode":
                ct.bode_plot(L, self.omega, display_margins=True,
                             title=f"{self.law.name}: joint {int(joint) + 1}")
            else:
                ct.nyquist_plot(L, title=f"{self.law.name}: joint {int(joint) + 1}")
        return fig


def margins(law, gains=None, *, arm=None, q_star=None, omega=None,
            source="auto"):
    """Gain, phase, delay and disk margins of a law, per joint.

    See the module docstring for the loop: from the law's declared
    per-joint model when it has an acceleration input (law (a):
    ``L = (kd s^2 + kp s + ki) / s^3``), else the nonlinear loop linearised
    at rest at `q_star`, cut one joint at a time.

    Parameters
    ----------
    law : str or ControlLaw
        A law with a linear error model.
    gains : dict, optional
        Gains overriding the defaults.
    arm : arm model, optional
        Arm of a linearised loop (default Table I).
    q_star : array_like, optional
        Rest point of a linearised loop (default the start of the arm's
        default reference, ``(0, 0.5)`` on the 2-link arm).
    omega : array_like, optional
        Frequencies (rad/s) of the disk margin and the sensitivity peak
        (default :data:`GRID_POINTS` log-spaced, two decades beyond the
        loop's poles and zeros).
    source : {'auto', 'declared', 'linearised'}
        The loop: the law's declared per-joint model, or the nonlinear
        diagram linearised on `arm` at `q_star`; ``'auto'`` (default) takes
        the declared model when the law has one and neither `arm` nor
        `q_star` is given (an arm or a rest point asks for that arm's loop,
        gravity stiffness and all).

    Returns
    -------
    MarginsResult

    Raises
    ------
    ValueError
        For a law without a linear model, bad gains or a bad grid.

    Examples
    --------
    >>> m = margins("inverse-dynamics")
    >>> round(m.joints[0]["gain_margin"], 6)       # ki / (kd kp) = 10 / 252
    0.039683
    """
    law = get_law(law)
    if not law.has_linear_model:
        raise ValueError(f"law {law.name!r} declares no linear error "
                         "model, so no loop to take margins of; laws with one: "
                         "see 'manipctl laws'")
    g = law.validate_gains(gains)
    source = _source(law, source, arm, q_star)
    arm_model = as_arm_model(arm, "arm")
    mimo = None
    if source == "declared":
        L = joint_loop(law, g, source="declared")
        loops = [L] * arm_model.n
    else:
        loops = [joint_loop(law, g, j, arm=arm_model, q_star=q_star,
                            source="linearised")
                 for j in range(arm_model.n)]
        full = loop_transfer(law, g, arm=arm_model, q_star=q_star)
        mimo = mimo_disk_margin(full, _grid(loops[0], omega))
    first = _joint_margins(loops[0], omega)
    joints = [first if L is loops[0] else _joint_margins(L, omega) for L in loops]
    return MarginsResult(law, g, loops, joints, source, mimo,
                         omega=_grid(loops[0], omega))

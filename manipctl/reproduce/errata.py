"""The errata page: the paper's typos and gaps, each backed by a computed number.

The numbers come from the reproduce run itself (its simulations and the
linear-analysis and design results) plus a few small computations here:
eq. 13 evaluated at a state, a simulation of the update law with the sign of
eq. 14 as printed, a simulation of eq. 20 (an explicit integral of sigma)
compared with the package's eq. 23, the extra torque eq. 8's ``C xi`` would
leave in eq. 10, and the mismatch torque a tip payload causes along the
reference.  The page's comparison words are chosen from these numbers.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..model.two_link import ArmParams, gravity, inverse_dynamics, mass_matrix
from ..laws import DEFAULT_GAINS
from ..model.reference import paper_reference
from ..sim.scenario import output_times

__all__ = [
    "eq13_vdot",
    "simulate_printed_eq14",
    "eq8_extra_torque",
    "simulate_eq20",
    "eq20_consistency",
    "payload_mismatch_torque",
    "delta_range",
    "gravity_at_rest",
    "errata_numbers",
    "errata_markdown",
]


def eq13_vdot(sigma, dtilde, kd=2.0, ki=1.0, sign=1.0):
    """``V'`` of eq. 13 for the update ``d~' = sign K_I sigma``.

    Eq. 13 gives ``V' = -sigma' K_D sigma + d~' (sigma + K_I^-1 d~')``.  With
    eq. 14 as printed (``sign = +1``) this is ``-kd |sigma|^2 +
    2 d~ . sigma``; with the corrected sign (``-1``, i.e. ``d_hat' = +K_I
    sigma``) it is ``-kd |sigma|^2``.

    Parameters
    ----------
    sigma : array_like, shape (2,)
        Sliding variable ``sigma = q~' + Lambda q~`` (rad/s).
    dtilde : array_like, shape (2,)
        Estimation error ``d~ = d - d_hat`` (N m).
    kd, ki : float
        ``K_D = kd I``, ``K_I = ki I``.
    sign : float
        +1 for eq. 14 as printed, -1 for the corrected law.

    Returns
    -------
    float
        ``V'`` in W (J/s).
    """
    s = np.asarray(sigma, dtype=float)
    dt = np.asarray(dtilde, dtype=float)
    ddt = sign * ki * s
    return float(-kd * s @ s + dt @ (s + ddt / ki))


def _checkpoints(t_final, checkpoints):
    """Checkpoint times within ``(0, t_final]``: given, or thirds of the run."""
    if checkpoints is None:
        return [t_final / 3.0, 2.0 * t_final / 3.0, t_final]
    pts = sorted(float(c) for c in checkpoints)
    if not pts or pts[0] <= 0 or pts[-1] > t_final:
        raise ValueError(f"checkpoints must lie in (0, {t_final:g}], got "
                         f"{list(checkpoints)!r}")
    return pts


def simulate_printed_eq14(disturbance=(1.0, 0.5), t_final=30.0, gains=None,
                          bound=1e3, checkpoints=None):
    """Controller (b) with the estimator sign of eq. 14 as printed.

    ``d~' = +K_I sigma`` means ``d_hat' = -K_I sigma``; everything else is
    eq. 23.  A small self-contained closed loop (the package's controller
    refuses ``ki <= 0`` on purpose), integrated until `t_final` or until a
    state leaves ``[-bound, bound]``.

    Parameters
    ----------
    disturbance : sequence of 2 floats
        Constant torque disturbance (N m).
    t_final : float
        Horizon (s).
    gains : dict, optional
        ``kd``, ``ki``, ``lam`` (default the paper's 2, 1, 2).
    bound : float
        Divergence bound on every state.
    checkpoints : sequence of float, optional
        Times (s, in ``(0, t_final]``) at which the error is reported;
        default a third, two thirds and all of `t_final`, so a short
        (``--quick``) run is described by its own horizon.

    Returns
    -------
    dict
        ``t_final`` and ``t_end`` (s), ``diverged`` (bool), ``bound``,
        ``initial_error`` (max ``|q~(0)|``, rad), ``final_error`` (max
        ``|q~(t_end)|``, rad), ``max_abs_error`` (rad, over the run),
        ``max_abs_dhat`` (N m), ``min_error`` and ``t_min`` (the smallest
        max ``|q~|`` of the run and when) and ``error_at``: a list of ``[t, max_i
        |q~_i(t)|]`` for each checkpoint reached before the run ended.
    """
    g = dict(DEFAULT_GAINS["lyapunov"])
    g.update(gains or {})
    kd, ki, lam = g["kd"], g["ki"], g["lam"]
    t_final = float(t_final)
    points = _checkpoints(t_final, checkpoints)
    arm = ArmParams()
    ref = paper_reference()
    d = np.asarray(disturbance, dtype=float)

    def rhs(t, x):
        q, dq, dhat = x[:2], x[2:4], x[4:]
        qd, dqd, ddqd = (np.asarray(v) for v in ref.evaluate(t))
        e, de = q - qd, dq - dqd
        dxi, ddxi = dqd - lam * e, ddqd - lam * de
        s = de + lam * e
        # the arm's unchecked kernels: the same closed form as the checked
        # functions, without their argument validation on every call
        u = (arm.mass(q) @ ddxi + arm.coriolis(q, dq) @ dxi
             + arm.gravity(q) - kd * s - dhat)
        return np.concatenate([dq, arm.acceleration(q, dq, u + d),
                               -ki * s])

    def event(t, x):
        return bound - np.max(np.abs(x))
    event.terminal = True

    t_eval = np.union1d(output_times(t_final, 100.0), points)
    sol = solve_ivp(rhs, (0.0, t_final), np.zeros(6), t_eval=t_eval,
                    rtol=1e-8, atol=1e-10, events=event)
    qd = np.array([ref.evaluate(t)[0] for t in sol.t]).T
    err = np.abs(sol.y[:2] - qd).max(axis=0)
    out = {
        "t_final": t_final,
        "t_end": float(sol.t_events[0][0]) if sol.status == 1 else float(sol.t[-1]),
        "diverged": bool(sol.status == 1),
        "bound": float(bound),
        "initial_error": float(err[0]),
        "final_error": float(err[-1]),
        "max_abs_error": float(err.max()),
        "max_abs_dhat": float(np.abs(sol.y[4:]).max()),
        "min_error": float(err.min()),
        "t_min": float(sol.t[int(np.argmin(err))]),
        "error_at": [],
    }
    for T in points:
        k = np.nonzero(np.isclose(sol.t, T, rtol=0, atol=1e-9))[0]
        if k.size:
            out["error_at"].append([float(T), float(err[k[0]])])
    return out


def simulate_eq20(disturbance=(1.0, 0.5), t_final=30.0, gains=None,
                  initial_state=(0.0, 0.0, 0.0, 0.0), t_eval=None):
    """Controller (b) written as eq. 20: an explicit integral of sigma.

    ``u = D xi'' + C xi' + G - K_D sigma - K_I z`` with ``z' = sigma``,
    ``z(0) = 0`` -- eq. 20 with the ``zeta`` and ``C xi`` typos corrected --
    integrated by its own small closed loop (``solve_ivp``, DOP853, tight
    tolerances), independently of the package's eq.-23 controller, whose
    state is ``d_hat`` with ``d_hat' = K_I sigma``.  If the two forms are
    the same law the trajectories coincide; :func:`eq20_consistency`
    compares them.

    Parameters
    ----------
    disturbance : sequence of 2 floats
        Constant torque disturbance (N m).
    t_final : float
        Horizon (s).
    gains : dict, optional
        ``kd``, ``ki``, ``lam`` (default the paper's 2, 1, 2).
    initial_state : sequence of 4 floats
        ``(q1, q2, dq1, dq2)`` at t = 0.
    t_eval : array_like, optional
        Output times (default 100 Hz).

    Returns
    -------
    dict
        ``t`` (s), ``q`` (rad, shape (2, N)) and ``integral`` (``z = int
        sigma dt`` in rad, shape (2, N)) as arrays, ``ki`` and ``success``.
    """
    g = dict(DEFAULT_GAINS["lyapunov"])
    g.update(gains or {})
    kd, ki, lam = g["kd"], g["ki"], g["lam"]
    arm = ArmParams()
    ref = paper_reference()
    d = np.asarray(disturbance, dtype=float)

    def rhs(t, x):
        q, dq, z = x[:2], x[2:4], x[4:]
        qd, dqd, ddqd = (np.asarray(v) for v in ref.evaluate(t))
        e, de = q - qd, dq - dqd
        dxi, ddxi = dqd - lam * e, ddqd - lam * de
        s = de + lam * e
        # the arm's unchecked kernels: the same closed form as the checked
        # functions, without their argument validation on every call
        u = (arm.mass(q) @ ddxi + arm.coriolis(q, dq) @ dxi
             + arm.gravity(q) - kd * s - ki * z)
        return np.concatenate([dq, arm.acceleration(q, dq, u + d), s])

    t_eval = (output_times(t_final, 100.0) if t_eval is None
              else np.asarray(t_eval, dtype=float))
    x0 = np.concatenate([np.asarray(initial_state, dtype=float), np.zeros(2)])
    sol = solve_ivp(rhs, (0.0, float(t_final)), x0, t_eval=t_eval,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    return {"t": sol.t, "q": sol.y[:2], "integral": sol.y[4:],
            "ki": float(ki), "success": bool(sol.success)}


def _xi_and_dxi(result, lam):
    """``xi' = q_d' - lam q~`` and ``xi = q_d - lam int q~`` (``xi(0) = q_d(0)``)."""
    e = result.error
    dt = np.diff(result.t)
    integral = np.concatenate(
        [np.zeros((2, 1)),
         np.cumsum(0.5 * (e[:, 1:] + e[:, :-1]) * dt, axis=1)], axis=1)
    return result.qd - lam * integral, result.dqd - lam * e


def eq8_extra_torque(result):
    """Peak torque ``||C(q, q') (xi - xi')||`` that eq. 8 as printed leaves in eq. 10.

    With ``C xi`` instead of ``C xi'`` the closed loop is ``D sigma' +
    C sigma + K_D sigma = d~ + C (xi - xi')``, not eq. 10.  Evaluated along
    a controller-(b) run, with ``xi(0) = q_d(0)`` (the paper does not say).

    Parameters
    ----------
    result : SimulationResult
        A run of controller (b).

    Returns
    -------
    dict
        ``peak`` (N m) and ``t_peak`` (s).
    """
    xi, dxi = _xi_and_dxi(result, result.gains["lam"])
    arm = ArmParams()
    norms = np.array([np.linalg.norm(arm.coriolis(result.q[:, k],
                                                  result.dq[:, k])
                                     @ (xi[:, k] - dxi[:, k]))
                      for k in range(result.t.size)])
    k = int(np.argmax(norms))
    return {"peak": float(norms[k]), "t_peak": float(result.t[k])}


def eq20_consistency(result, eq20=None, tol=1e-6):
    """Whether eq. 20 (explicit ``K_I int sigma``) and eq. 23 (state ``d_hat``) are one law.

    Re-simulates the run with :func:`simulate_eq20` (same disturbance,
    gains, initial state and output grid) and compares its joint
    trajectory and ``K_I z`` with the package's eq.-23 run.  This can fail:
    a sign, a missing term or a different estimator in either
    implementation separates the trajectories.

    Parameters
    ----------
    result : SimulationResult
        A run of controller (b) (no payload).
    eq20 : dict, optional
        A precomputed :func:`simulate_eq20` of the same run (default:
        computed here).
    tol : float
        Largest ``max |q_eq20 - q_eq23|`` (rad) still called "the same
        trajectory" (the two solvers' tolerances are far below it).

    Returns
    -------
    dict
        ``t_final`` (s), ``max_q_difference`` (rad),
        ``max_estimate_difference`` (``max |K_I
        z - d_hat|``, N m), ``max_abs_error`` (max ``|q~|`` of the run, rad,
        for scale), ``max_dhat`` (N m), ``tol`` and ``same`` (bool).
    """
    if eq20 is None:
        eq20 = simulate_eq20(result.disturbance, float(result.t[-1]),
                             result.gains, result.q[:, 0].tolist()
                             + result.dq[:, 0].tolist(), result.t)
    n = min(result.t.size, np.asarray(eq20["t"]).size)
    if n < 2 or not np.allclose(result.t[:n], eq20["t"][:n]):
        raise ValueError("the eq. 20 run must use the result's output grid")
    dq = np.abs(np.asarray(eq20["q"])[:, :n] - result.q[:, :n]).max()
    dd = np.abs(eq20["ki"] * np.asarray(eq20["integral"])[:, :n]
                - result.dhat[:, :n]).max()
    same = bool(eq20.get("success", True) and n == result.t.size and dq <= tol)
    return {"t_final": float(result.t[-1]),
            "max_q_difference": float(dq), "max_estimate_difference": float(dd),
            "max_abs_error": float(np.abs(result.error).max()),
            "max_dhat": float(np.abs(result.dhat).max()), "tol": float(tol),
            "same": same}


def payload_mismatch_torque(payload, t_final=2 * np.pi, n=629):
    """The torque a tip payload adds along the reference, as the controllers see it.

    ``tau_true(q_d, q_d', q_d'') - tau_model(q_d, q_d', q_d'')`` over one
    period of eq. 22: the (configuration-dependent) disturbance an unknown
    payload amounts to.

    Parameters
    ----------
    payload : float
        Tip mass in kg.
    t_final : float
        Time span sampled (default one period).
    n : int
        Number of samples.

    Returns
    -------
    dict
        ``max_norm`` and ``min_norm`` (N m) of the mismatch torque.
    """
    model = ArmParams()
    true = model.with_payload(payload)
    ref = paper_reference()
    norms = []
    for t in np.linspace(0.0, t_final, n):
        qd, dqd, ddqd = ref.evaluate(t)
        norms.append(np.linalg.norm(inverse_dynamics(true, qd, dqd, ddqd)
                                    - inverse_dynamics(model, qd, dqd, ddqd)))
    return {"max_norm": float(max(norms)), "min_norm": float(min(norms))}


def delta_range(disturbance, n=629):
    """Range of ``delta = D(q_d(t))^-1 d`` (eq. 4) over one period of eq. 22.

    Parameters
    ----------
    disturbance : sequence of 2 floats
        Constant torque disturbance (N m).
    n : int
        Number of samples over the period.

    Returns
    -------
    dict
        ``min`` and ``max`` (lists per joint, rad/s^2).
    """
    arm = ArmParams()
    ref = paper_reference()
    d = np.asarray(disturbance, dtype=float)
    vals = np.array([np.linalg.solve(mass_matrix(arm, ref.evaluate(t)[0]), d)
                     for t in np.linspace(0.0, 2 * np.pi, n)]).T
    return {"min": vals.min(axis=1).tolist(), "max": vals.max(axis=1).tolist()}


def gravity_at_rest():
    """Gravity torque ``G(0)`` of the Table I arm in the vertical plane.

    Returns
    -------
    list of float
        N m per joint.
    """
    return gravity(ArmParams(), (0.0, 0.0)).tolist()


def _fmt(x, digits=4):
    """A number for the page: ``digits`` significant digits, or 'n/a'."""
    if x is None:
        return "n/a"
    return f"{float(x):.{digits}g}"


def _vec(v, digits=4):
    return "(" + ", ".join(_fmt(x, digits) for x in v) + ")"


def errata_numbers(results, rows, analysis, printed_eq14, disturbance,
                   payload):
    """Every number the errata page cites, computed from the run.

    Parameters
    ----------
    results : dict
        Run key (``'<controller>-<scenario>'``) -> SimulationResult, for the
        nine matrix runs and the three ``on-reference`` runs.
    rows : list of dict
        The comparison table (one dict a run, from
        :func:`manipctl.reproduce.report.metric_rows`); the (a) /
        ``disturbance`` row's ``steady_*`` columns are cited for eq. 7.
    analysis : dict
        Linear-analysis and design results
        (:func:`manipctl.reproduce.analysis.run_analysis`).
    printed_eq14 : dict
        :func:`simulate_printed_eq14` of the run's disturbance.
    disturbance : sequence of 2 floats
        The ``disturbance`` scenario's d (N m).
    payload : float
        The ``payload`` scenario's mass (kg).

    Returns
    -------
    dict
        JSON-ready numbers, one entry an erratum.
    """
    by_key = {f"{r['law']}-{r['scenario']}": r for r in rows}
    d = np.asarray(disturbance, dtype=float)
    gb = DEFAULT_GAINS["lyapunov"]
    gc = DEFAULT_GAINS["discontinuous"]
    # V' of the printed law at d~ = d (d_hat = 0) and sigma = d~ / (2 kd):
    # -kd |sigma|^2 + 2 d~.sigma = 3 |d~|^2 / (4 kd).  With d = 0 there is no
    # d~ at t = 0, so an illustrative d~ is used (and the page says so).
    dtilde_is_d = bool(np.any(d != 0))
    dtilde = d if dtilde_is_d else np.array([1.0, 0.5])
    sigma_demo = dtilde / (2.0 * gb["kd"])
    out = {}
    out["eq14"] = {
        "sigma": sigma_demo.tolist(), "dtilde": dtilde.tolist(),
        "dtilde_is_d": dtilde_is_d,
        "vdot_printed": eq13_vdot(sigma_demo, dtilde, gb["kd"], gb["ki"], +1.0),
        "vdot_corrected": eq13_vdot(sigma_demo, dtilde, gb["kd"], gb["ki"], -1.0),
        "printed_run": printed_eq14,
        "corrected_t_final": by_key["lyapunov-disturbance"]["t_final"],
        "corrected_dhat_error": by_key["lyapunov-disturbance"]["dhat_error"],
        "corrected_max_err_last2": max(
            by_key["lyapunov-disturbance"]["max_err_last2_q1"],
            by_key["lyapunov-disturbance"]["max_err_last2_q2"]),
    }
    out["eq8"] = eq8_extra_torque(results["lyapunov-paper"])
    out["eq8"]["peak_u"] = max(by_key["lyapunov-paper"]["peak_u1"],
                               by_key["lyapunov-paper"]["peak_u2"])
    out["eq20"] = eq20_consistency(results["lyapunov-disturbance"])
    ra, r0 = results["inverse-dynamics-disturbance"], results["inverse-dynamics-paper"]
    # a diverged run stops early: compare over the time both runs cover
    k = min(ra.t.size, r0.t.size)
    window = ra.t[:k] >= ra.t[k - 1] - 2.0 - 1e-12
    row_a = by_key["inverse-dynamics-disturbance"]
    out["eq7"] = {
        "d_zero": not dtilde_is_d,
        "delta_range": delta_range(d),
        "residual_last2": np.max(np.abs(ra.error[:, :k] - r0.error[:, :k])
                                 [:, window], axis=1).tolist(),
        "t_final": float(ra.t[-1]),
        "final_value": analysis.get("final_value"),
        "linear_check": analysis.get("residual_check"),
        "steady": {k: row_a.get(k) for k in (
            "steady_run_t_final", "steady_residual_sim_q1",
            "steady_residual_sim_q2", "steady_residual_pred_q1",
            "steady_residual_pred_q2", "steady_residual_rel_q1",
            "steady_residual_rel_q2")},
    }
    out["initial_state"] = {}
    for ctrl in DEFAULT_GAINS:
        a, b = by_key[f"{ctrl}-paper"], by_key[f"{ctrl}-on-reference"]
        out["initial_state"][ctrl] = {
            "peak_u_rest": max(a["peak_u1"], a["peak_u2"]),
            "peak_u_on_reference": max(b["peak_u1"], b["peak_u2"]),
            "rms_rest": a["rms_error"], "rms_on_reference": b["rms_error"],
        }
    d_norm = float(np.hypot(*d))
    out["gains_c"] = {
        "kd": gc["kd"], "lam": gc["lam"], "d_norm": d_norm,
        "finite_time": bool(d_norm < gc["kd"]),
        "max_err_last2": max(by_key["discontinuous-disturbance"]["max_err_last2_q1"],
                             by_key["discontinuous-disturbance"]["max_err_last2_q2"]),
        "chattering_c": by_key["discontinuous-paper"]["chattering"],
        "chattering_b": by_key["lyapunov-paper"]["chattering"],
    }
    mismatch = payload_mismatch_torque(payload)
    out["payload"] = {
        "payload": float(payload), **mismatch, "kd_c": gc["kd"],
        "max_err_last2": {
            ctrl: max(by_key[f"{ctrl}-payload"]["max_err_last2_q1"],
                      by_key[f"{ctrl}-payload"]["max_err_last2_q2"])
            for ctrl in DEFAULT_GAINS},
    }
    G0 = gravity_at_rest()
    out["gravity"] = {"G0": G0, "G0_norm": float(np.hypot(*G0)),
                      "d": d.tolist(), "d_norm": d_norm}
    return out


def _linear_check_text(check):
    if not check or not check.get("available", False):
        note = (check or {}).get("note", "not available: manipctl.linear missing")
        return f"linear-analysis check: {note}."
    if check.get("diverged"):
        return ("linear-analysis check (manipctl.linear."
                "harmonic_residual_check): the nonlinear loop started on the "
                f"reference diverged at t = {check['t_diverged']:.4g} s "
                f"(Routh on the linear model: {check['routh']}), so there "
                "is no steady residual to compare.")
    rel = check.get("relative_difference")
    return ("eq. 6's frequency response applied to the harmonics of delta "
            "along the reference (manipctl.linear.harmonic_residual_check) "
            f"predicts a residual amplitude {_vec(check['predicted'])} rad; "
            "the nonlinear loop started on the reference shows "
            f"{_vec(check['simulated'])} rad over its last period"
            + (f" (relative difference {_vec(rel, 2)})" if rel else "")
            + ".")


def _cmp(a, b):
    """The relation between two numbers as a symbol: '<', '>' or '='."""
    return "<" if a < b else (">" if a > b else "=")


def _sign_word(x):
    """'positive', 'negative' or 'zero'."""
    return "positive" if x > 0 else ("negative" if x < 0 else "zero")


def _size_word(a, b, rtol=0.05):
    """'larger than', 'smaller than' or 'about equal to' (within `rtol`)."""
    if abs(a - b) <= rtol * max(abs(a), abs(b)):
        return "about equal to"
    return "larger than" if a > b else "smaller than"


def _printed_eq14_text(pr, d):
    """What the simulation of eq. 14 as printed shows, worded from its numbers."""
    T = pr.get("t_final", pr["t_end"])
    at = "; ".join(f"{_fmt(e)} rad at t = {_fmt(t, 3)} s"
                   for t, e in pr["error_at"])
    head = (f"Simulated with the printed sign and d = {d} N m over "
            f"{_fmt(T, 3)} s, starting from max_i |q~_i(0)| = "
            f"{_fmt(pr['initial_error'])} rad, the loop ")
    if pr["diverged"]:
        body = (f"diverges: a state leaves +-{_fmt(pr['bound'])} at t = "
                f"{_fmt(pr['t_end'], 3)} s (max_i |q~_i| = "
                f"{_fmt(pr['max_abs_error'])} rad by then")
        body += f"; {at})" if at else ")"
        return head + body + "."
    grows = (pr["final_error"] > 1.01 * pr["min_error"]
             and pr["t_min"] < pr["t_end"])
    if grows:
        body = (f"does not diverge within this {_fmt(T, 3)}-s run but does "
                f"not settle either: max_i |q~_i| falls to "
                f"{_fmt(pr['min_error'])} rad at t = {_fmt(pr['t_min'], 3)} s "
                f"and grows again to {_fmt(pr['final_error'])} rad by "
                f"t = {_fmt(pr['t_end'], 3)} s")
    else:
        body = (f"stays bounded within this {_fmt(T, 3)}-s run (max_i "
                f"|q~_i| = {_fmt(pr['final_error'])} rad at the end, "
                f"{_fmt(pr['min_error'])} rad at least): the run is too "
                "short to show the instability")
    return head + body + (f" ({at})." if at else ".")


def errata_markdown(numbers, disturbance, payload, quick=False):
    """Render the errata page.

    Every comparison word on the page (``<``/``>=``, larger/smaller,
    diverges/stays bounded, agrees/differs) is chosen from the numbers, not
    written in advance.

    Parameters
    ----------
    numbers : dict
        From :func:`errata_numbers`.
    disturbance : sequence of 2 floats
        The ``disturbance`` scenario's d (N m).
    payload : float
        The ``payload`` scenario's mass (kg).
    quick : bool
        Whether the run used the short ``--quick`` horizons (noted on the page).

    Returns
    -------
    str
        Markdown.
    """
    n = numbers
    d = _vec(disturbance, 3)
    e14, e8, e20, e7 = n["eq14"], n["eq8"], n["eq20"], n["eq7"]
    pr = e14["printed_run"]
    lines = [
        "# Errata: the paper's typos and gaps, and what manipctl chose",
        "",
        "Every claim below is backed by a number this run computed "
        "(the tables are in [results.md](results.md)).",
    ]
    if quick:
        lines += ["", "> **Quick run** (`--quick`): short horizons; the "
                  "numbers show the effects but not their settled values."]
    fv = e7.get("final_value") or {}
    fv_text = (f"the package's final-value helper gives e(inf) = "
               f"{_fmt(fv.get('value'))} for a constant delta "
               f"({fv.get('reason', '')})" if fv.get("available", True)
               and fv else "final-value helper: not available")

    # eq. 14
    vp, vc = e14["vdot_printed"], e14["vdot_corrected"]
    eq14_evidence = (
        f"At sigma = {_vec(e14['sigma'])} rad/s, d~ = {_vec(e14['dtilde'])} "
        "N m ("
        + ("d_hat = 0, as at t = 0" if e14["dtilde_is_d"] else
           "an illustrative d~: this run has d = 0")
        + f"): V' = {_fmt(vp)} W ({_sign_word(vp)}) as printed, "
        f"{_fmt(vc)} W ({_sign_word(vc)}) corrected. "
        + _printed_eq14_text(pr, d)
        + " With the corrected sign max |q~| over the last 2 s of the "
        f"{_fmt(e14['corrected_t_final'], 3)}-s run is "
        f"{_fmt(e14['corrected_max_err_last2'])} rad and |d_hat - d| = "
        f"{_fmt(e14['corrected_dhat_error'])} N m.")

    # eq. 20
    if e20["same"]:
        eq20_verdict = (f"at most {_fmt(e20['tol'], 2)} rad: the same "
                        "trajectory, so eq. 20 (with xi'') and eq. 23 are one "
                        "law")
    else:
        eq20_verdict = (f"more than {_fmt(e20['tol'], 2)} rad: the "
                        "trajectories differ, so the package's eq. 23 is not "
                        "the law eq. 20 writes")
    eq20_evidence = (
        "Eq. 20 (xi'', C xi') simulated as written, with its own integrator "
        "z = int sigma dt as the controller state and u = ... - K_I z, "
        "independently of the package's eq.-23 controller (state d_hat, "
        f"d_hat' = K_I sigma), with d = {d} N m over "
        f"{_fmt(e20['t_final'], 3)} s: max |q(eq. 20) - q(eq. 23)| = "
        f"{_fmt(e20['max_q_difference'], 2)} rad (max |q~| of the run "
        f"{_fmt(e20['max_abs_error'])} rad), max |K_I z - d_hat| = "
        f"{_fmt(e20['max_estimate_difference'], 2)} N m (|d_hat| up to "
        f"{_fmt(e20['max_dhat'])} N m); the difference is {eq20_verdict}.")

    # eq. 7
    st = e7.get("steady") or {}
    dr = e7["delta_range"]
    if e7.get("d_zero"):
        eq7_evidence = (f"{fv_text}. This run has d = {d} N m: delta = 0, "
                        "so there is no residual to show.")
    else:
        spread = [hi - lo for lo, hi in zip(dr["min"], dr["max"])]
        varies = max(spread) > 1e-12 * max(1.0, *map(abs, dr["max"]))
        eq7_evidence = (
            f"{fv_text}. Along eq. 22, delta_1 ranges over "
            f"[{_fmt(dr['min'][0])}, {_fmt(dr['max'][0])}] and delta_2 over "
            f"[{_fmt(dr['min'][1])}, {_fmt(dr['max'][1])}] rad/s^2 for "
            f"d = {d} N m" + ("" if varies else " (constant)") + ". ")
        sim = [st.get("steady_residual_sim_q1"), st.get("steady_residual_sim_q2")]
        if None in sim:
            eq7_evidence += ("Steady state: "
                             + _linear_check_text(e7.get("linear_check")))
        else:
            pred = [st["steady_residual_pred_q1"], st["steady_residual_pred_q2"]]
            rel = [st.get("steady_residual_rel_q1"),
                   st.get("steady_residual_rel_q2")]
            last2 = e7["residual_last2"]
            ratio = [a / b if b else float("inf") for a, b in zip(last2, sim)]
            words = [_size_word(a, b) for a, b in zip(last2, sim)]
            per_joint = "; ".join(f"joint {i + 1}: {_fmt(r, 3)} times, {w} it"
                                  for i, (r, w) in enumerate(zip(ratio, words)))
            eq7_evidence += (
                "Steady residual (results table; a run started on the "
                f"reference, {_fmt(st['steady_run_t_final'], 3)} s long, "
                "amplitude over its last period): simulated "
                f"{_vec(sim)} rad, linear prediction {_vec(pred)} rad, "
                f"relative difference {_vec(rel, 2)}; "
                + ("not eq. 7's zero" if max(sim) > 0 else "zero, as eq. 7 says")
                + ". The figure runs from rest give "
                "max |q~(d) - q~(d = 0)| over the last 2 s of the "
                f"{_fmt(e7['t_final'], 3)}-s runs = {_vec(last2)} rad against "
                f"the steady amplitude ({per_joint})"
                + ("; where larger, they still hold the decaying response to "
                   "the step in d." if "larger than" in words else "."))

    # (c)
    gcn = n["gains_c"]
    if gcn["finite_time"]:
        c_cond = (f"||d|| = {_fmt(gcn['d_norm'])} N m < kd = "
                  f"{_fmt(gcn['kd'])}: eq. 21's condition holds (V' <= "
                  "-(kd - ||d||) ||sigma||, sigma reaches 0 in finite time)")
    else:
        c_cond = (f"||d|| = {_fmt(gcn['d_norm'])} N m >= kd = "
                  f"{_fmt(gcn['kd'])}: no finite-time guarantee (V' = -kd "
                  "||sigma|| + sigma'd can be positive)")
    cc, cb = gcn["chattering_c"], gcn["chattering_b"]
    if cc > cb:
        chat = (f"(c) chatters more than (b): {_fmt(cc)} N m/s against "
                f"{_fmt(cb)} N m/s ({_fmt(cc / cb, 3) if cb else 'inf'} "
                "times), which does not support the paper's 'smoother control "
                "action' for (c)")
    else:
        chat = (f"(c) chatters {'less than' if cc < cb else 'as much as'} "
                f"(b): {_fmt(cc)} N m/s against {_fmt(cb)} N m/s")
    c_evidence = (f"{c_cond}; max |q~| over the last 2 s with d = {d} N m is "
                  f"{_fmt(gcn['max_err_last2'])} rad. Chattering (total "
                  f"variation of u per second, d = 0): {chat}.")

    # payload
    pl = n["payload"]
    kdc = pl["kd_c"]
    if pl["min_norm"] >= kdc:
        pl_word = f"at or above kd of (c) = {_fmt(kdc)} all along the motion"
    elif pl["max_norm"] >= kdc:
        pl_word = (f"reaching kd of (c) = {_fmt(kdc)} or more over part of "
                   "the motion")
    else:
        pl_word = f"below kd of (c) = {_fmt(kdc)} all along the motion"
    pl_evidence = (
        f"Along eq. 22 the payload's mismatch torque ||tau_true - tau_model|| "
        f"is between {_fmt(pl['min_norm'])} and {_fmt(pl['max_norm'])} N m, "
        f"{pl_word}. Max |q~| over the last 2 s with the payload: "
        + "; ".join(f"{c} {_fmt(v)} rad"
                    for c, v in pl["max_err_last2"].items()) + ".")

    # gravity
    gr = n["gravity"]
    g_rel = "; ".join(
        f"|G_{i + 1}(0)| = {_fmt(abs(g))} {_cmp(abs(g), abs(di))} "
        f"|d_{i + 1}| = {_fmt(abs(di))}"
        for i, (g, di) in enumerate(zip(gr["G0"], gr["d"])))
    g_evidence = (f"G(0) = {_vec(gr['G0'])} N m: ||G(0)|| = "
                  f"{_fmt(gr['G0_norm'])} N m, "
                  f"{_size_word(gr['G0_norm'], gr['d_norm'])} the "
                  f"disturbance's ||d|| = {_fmt(gr['d_norm'])} N m ({g_rel} "
                  "N m).")

    items = [
        ("Eq. 14: sign of the estimator",
         "d~' = K_I sigma.",
         "With d~ = d - d_hat, eq. 13 then gives V' = -sigma'K_D sigma + "
         "2 d~'sigma, which is positive for some states (e.g. sigma = "
         "d~ / (2 kd) gives 3 ||d~||^2 / (4 kd)), so eq. 15 does not follow.",
         "d~' = -K_I sigma, i.e. d_hat' = +K_I sigma, as eq. 23 has it.",
         eq14_evidence),
        ("Eq. 8: C(q,q') xi instead of C(q,q') xi'",
         "u = D xi'' + C xi + G - K_D sigma - d_hat (eq. 23 repeats C xi).",
         "Eq. 10 (D sigma' + C sigma + K_D sigma = d~) needs C xi'; with "
         "C xi the closed loop keeps an extra torque C (xi - xi') (and xi is "
         "in rad where xi' is in rad/s). xi is defined only implicitly, by "
         "xi' = q_d' - Lambda q~, so xi = q_d - Lambda int q~ dt up to a "
         "constant the paper does not fix.",
         "C(q,q') xi', as the derivation of eq. 10 requires.",
         f"Along the paper's (b) run, taking xi(0) = q_d(0), ||C (xi - xi')|| "
         f"reaches {_fmt(e8['peak'])} N m at t = {_fmt(e8['t_peak'], 3)} s, "
         f"against a peak |u| of {_fmt(e8['peak_u'])} N m."),
        ("Eq. 20 and 21: zeta'' for xi''",
         "u = D(q) zeta'' + C xi + ... - K_I int sigma; zeta is never defined.",
         "A typo for xi''. Eq. 20 says it is eq. 8 rewritten with d_hat = "
         "K_I int sigma, which holds only with the corrected estimator "
         "d_hat' = +K_I sigma.",
         "xi'' (and C xi') in both laws; eq. 20 is not a separate "
         "controller.",
         eq20_evidence),
        ("Eq. 7: zero final error for (a) with constant d",
         "q~_i(inf) = lim s->0 s/(s^3+kd s^2+kp s+ki) delta_i = 0.",
         "delta = D(q)^-1 d is constant only if q is; along the moving "
         "reference eq. 22 it oscillates (along the reference, even "
         "harmonics of its frequency, D depending on cos q2; the arm's own "
         "error adds odd ones of relative size |q~|), and eq. 6 passes that "
         "oscillation to the error: a periodic residual, not zero.",
         "Eq. 6/7 are kept as the linear prediction; the reproduction "
         "reports the steady residual and its linear-analysis prediction.",
         eq7_evidence),
        ("No initial state",
         "Not given.",
         "The transient, the peak torque and the figures depend on it.",
         "The arm at rest at q = (0, 0); z(0) = 0, d_hat(0) = 0. Since "
         "q_d(0) = (0, 0.5) rad, the runs start with q~(0) = (0, -0.5) rad.",
         "Peak |u| (N m) at rest vs started on the reference: "
         + "; ".join(
             f"{c} {_fmt(v['peak_u_rest'])} vs {_fmt(v['peak_u_on_reference'])}"
             for c, v in n["initial_state"].items())
         + ". RMS error (rad): "
         + "; ".join(
             f"{c} {_fmt(v['rms_rest'])} vs {_fmt(v['rms_on_reference'])}"
             for c, v in n["initial_state"].items()) + "."),
        ("No gains for (c)",
         "Eq. 21 and figs. 6-7 give no kd, lambda.",
         "The law cannot be reproduced without them; and only with "
         "||d|| < kd does the Lyapunov argument show that sigma reaches zero "
         "in finite time (a sufficient condition the paper does not state).",
         f"Those of (b): kd = {_fmt(gcn['kd'])}, lambda = "
         f"{_fmt(gcn['lam'])}; the exact law sampled at 1 kHz "
         "(zero-order hold).",
         c_evidence),
        ("'Large payload and fast maneuver' not quantified",
         "No payload or speed is given; all runs use d = 0.",
         "A payload is model mismatch, seen by the controllers as a "
         "configuration-dependent disturbance; a large enough one exceeds "
         "what (c) tolerates (||d|| < kd).",
         f"A tip payload of {_fmt(payload)} kg on the true arm only.",
         pl_evidence),
        ("Gravity and the plane of motion not stated",
         "Table I only.",
         "Whether the arm moves in a vertical plane changes every torque.",
         "The planar elbow of Spong, Hutchinson and Vidyasagar's textbook "
         "(the paper names no model and prints no D, C, G), in the vertical "
         "plane, g = 9.81 m/s^2, q1 from the horizontal.",
         g_evidence),
    ]
    for i, (title, paper, problem, choice, evidence) in enumerate(items, 1):
        lines += ["", f"## {i}. {title}", "",
                  f"- **Paper:** {paper}",
                  f"- **Problem:** {problem}",
                  f"- **manipctl:** {choice}",
                  f"- **Evidence (this run):** {evidence}"]
    return "\n".join(lines) + "\n"

"""The errata page: the paper's typos and gaps, each backed by a computed number.

The numbers come from the reproduce run itself (its simulations and the
linear-analysis and design results) plus a few small computations here:
eq. 13 evaluated at a state, a simulation of the update law with the sign of
eq. 14 as printed, the extra torque eq. 8's ``C xi`` would leave in eq. 10,
and the mismatch torque a tip payload causes along the reference.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..arm import (ArmParams, coriolis_matrix, forward_dynamics, gravity,
                   inverse_dynamics, mass_matrix)
from ..controllers import DEFAULT_GAINS
from ..reference import paper_reference
from ..simulate import output_times

__all__ = [
    "eq13_vdot",
    "simulate_printed_eq14",
    "eq8_extra_torque",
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


def simulate_printed_eq14(disturbance=(1.0, 0.5), t_final=30.0, gains=None,
                          bound=1e3):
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

    Returns
    -------
    dict
        ``t_end`` (s), ``diverged`` (bool), ``max_abs_error`` (rad, over the
        run), ``max_abs_dhat`` (N m) and ``error_at`` (max ``|q~|`` up to 5,
        10 and 15 s).
    """
    g = dict(DEFAULT_GAINS["lyapunov"])
    g.update(gains or {})
    kd, ki, lam = g["kd"], g["ki"], g["lam"]
    arm = ArmParams()
    ref = paper_reference()
    d = np.asarray(disturbance, dtype=float)

    def rhs(t, x):
        q, dq, dhat = x[:2], x[2:4], x[4:]
        qd, dqd, ddqd = (np.asarray(v) for v in ref.evaluate(t))
        e, de = q - qd, dq - dqd
        dxi, ddxi = dqd - lam * e, ddqd - lam * de
        s = de + lam * e
        u = (mass_matrix(arm, q) @ ddxi + coriolis_matrix(arm, q, dq) @ dxi
             + gravity(arm, q) - kd * s - dhat)
        return np.concatenate([dq, forward_dynamics(arm, q, dq, u, d),
                               -ki * s])

    def event(t, x):
        return bound - np.max(np.abs(x))
    event.terminal = True

    t_eval = output_times(t_final, 100.0)
    sol = solve_ivp(rhs, (0.0, t_final), np.zeros(6), t_eval=t_eval,
                    rtol=1e-8, atol=1e-10, events=event)
    qd = np.array([ref.evaluate(t)[0] for t in sol.t]).T
    err = np.abs(sol.y[:2] - qd)
    out = {
        "t_end": float(sol.t_events[0][0]) if sol.status == 1 else float(sol.t[-1]),
        "diverged": bool(sol.status == 1),
        "max_abs_error": float(err.max()),
        "max_abs_dhat": float(np.abs(sol.y[4:]).max()),
        "error_at": {},
    }
    for T in (5.0, 10.0, 15.0):
        mask = sol.t <= T + 1e-12
        out["error_at"][f"{T:g}"] = float(err[:, mask].max())
    return out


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
    norms = np.array([np.linalg.norm(coriolis_matrix(arm, result.q[:, k],
                                                     result.dq[:, k])
                                     @ (xi[:, k] - dxi[:, k]))
                      for k in range(result.t.size)])
    k = int(np.argmax(norms))
    return {"peak": float(norms[k]), "t_peak": float(result.t[k])}


def eq20_consistency(result):
    """How closely eq. 20's ``K_I int sigma`` equals the run's ``d_hat``.

    Parameters
    ----------
    result : SimulationResult
        A run of controller (b).

    Returns
    -------
    dict
        ``max_difference`` (N m, trapezoid integral on the output grid) and
        ``max_dhat`` (N m).
    """
    lam, ki = result.gains["lam"], result.gains["ki"]
    sigma = result.derror + lam * result.error
    dt = np.diff(result.t)
    integral = np.concatenate(
        [np.zeros((2, 1)),
         np.cumsum(0.5 * (sigma[:, 1:] + sigma[:, :-1]) * dt, axis=1)], axis=1)
    diff = np.abs(ki * integral - result.dhat)
    return {"max_difference": float(diff.max()),
            "max_dhat": float(np.abs(result.dhat).max())}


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
        :func:`manipctl.reproduce.report.metric_rows`).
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
    by_key = {f"{r['controller']}-{r['scenario']}": r for r in rows}
    d = np.asarray(disturbance, dtype=float)
    gb = DEFAULT_GAINS["lyapunov"]
    gc = DEFAULT_GAINS["discontinuous"]
    sigma_demo = (0.1, 0.05)
    out = {}
    out["eq14"] = {
        "sigma": list(sigma_demo), "dtilde": d.tolist(),
        "vdot_printed": eq13_vdot(sigma_demo, d, gb["kd"], gb["ki"], +1.0),
        "vdot_corrected": eq13_vdot(sigma_demo, d, gb["kd"], gb["ki"], -1.0),
        "printed_run": printed_eq14,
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
    window = ra.t >= ra.t[-1] - 2.0 - 1e-12
    out["eq7"] = {
        "delta_range": delta_range(d),
        "residual_last2": np.max(np.abs(ra.error - r0.error)[:, window],
                                 axis=1).tolist(),
        "t_final": float(ra.t[-1]),
        "final_value": analysis.get("final_value"),
        "linear_check": analysis.get("residual_check"),
    }
    out["initial_state"] = {}
    for ctrl in DEFAULT_GAINS:
        a, b = by_key[f"{ctrl}-paper"], by_key[f"{ctrl}-on-reference"]
        out["initial_state"][ctrl] = {
            "peak_u_rest": max(a["peak_u1"], a["peak_u2"]),
            "peak_u_on_reference": max(b["peak_u1"], b["peak_u2"]),
            "rms_rest": a["rms_error"], "rms_on_reference": b["rms_error"],
        }
    out["gains_c"] = {
        "kd": gc["kd"], "lam": gc["lam"], "d_norm": float(np.hypot(*d)),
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
    out["gravity"] = {"G0": gravity_at_rest()}
    return out


def _linear_check_text(check):
    if not check or not check.get("available", False):
        note = (check or {}).get("note", "not available: manipctl.linear missing")
        return f"linear-analysis check: {note}."
    rel = check.get("relative_difference")
    return ("eq. 6's frequency response applied to the harmonics of delta "
            "along the reference (manipctl.linear.harmonic_residual_check) "
            f"predicts a residual amplitude {_vec(check['predicted'])} rad; "
            "the nonlinear loop started on the reference shows "
            f"{_vec(check['simulated'])} rad over its last period"
            + (f" (relative difference {_vec(rel, 2)})" if rel else "")
            + ".")


def errata_markdown(numbers, disturbance, payload, quick=False):
    """Render the errata page.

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
    items = [
        ("Eq. 14: sign of the estimator",
         "d~' = K_I sigma.",
         "With d~ = d - d_hat, eq. 13 then gives V' = -sigma'K_D sigma + "
         "2 d~'sigma, which is positive for some states, so eq. 15 does "
         "not follow.",
         "d~' = -K_I sigma, i.e. d_hat' = +K_I sigma, as eq. 23 has it.",
         f"At sigma = {_vec(e14['sigma'])} rad/s, d~ = {_vec(e14['dtilde'])} "
         f"N m (d_hat = 0, as at t = 0): V' = {_fmt(e14['vdot_printed'])} W "
         f"as printed, {_fmt(e14['vdot_corrected'])} W corrected. Simulated "
         f"with the printed sign and d = {d} N m, the loop "
         + (f"diverges: a state leaves +-1000 at t = {_fmt(pr['t_end'])} s, "
            if pr["diverged"] else
            f"does not converge within {_fmt(pr['t_end'])} s: ")
         + f"max |q~| = {_fmt(pr['error_at']['5'])} rad by 5 s, "
         f"{_fmt(pr['error_at']['10'])} rad by 10 s, "
         f"{_fmt(pr['max_abs_error'])} rad in all. With the corrected sign "
         f"max |q~| over the last 2 s is {_fmt(e14['corrected_max_err_last2'])} "
         f"rad and |d_hat - d| = {_fmt(e14['corrected_dhat_error'])} N m."),
        ("Eq. 8: C(q,q') xi instead of C(q,q') xi'",
         "u = D xi'' + C xi + G - K_D sigma - d_hat.",
         "Eq. 10 (D sigma' + C sigma + K_D sigma = d~) needs C xi'; with "
         "C xi the closed loop keeps an extra torque C (xi - xi') (and xi is "
         "in rad where xi' is in rad/s).",
         "C(q,q') xi', as eq. 23 has it.",
         f"Along the paper's (b) run (xi(0) = q_d(0)), ||C (xi - xi')|| "
         f"reaches {_fmt(e8['peak'])} N m at t = {_fmt(e8['t_peak'], 3)} s, "
         f"against a peak |u| of {_fmt(e8['peak_u'])} N m."),
        ("Eq. 20 and 21: zeta'' for xi''",
         "u = D(q) zeta'' + C xi + ...; zeta is never defined.",
         "A typo for xi''; eq. 20 is eq. 8 with d_hat = K_I int sigma.",
         "xi'' in both laws (eq. 20 is not a separate controller).",
         f"Along the (b) run with d = {d} N m, K_I int sigma dt (trapezoid "
         f"on the output grid) matches the simulated d_hat to "
         f"{_fmt(e20['max_difference'], 2)} N m (|d_hat| up to "
         f"{_fmt(e20['max_dhat'])} N m): eq. 20 with xi'' is the law that "
         "was simulated."),
        ("Eq. 7: zero final error for (a) with constant d",
         "q~_i(inf) = lim s->0 s/(s^3+kd s^2+kp s+ki) delta_i = 0.",
         "delta = D(q)^-1 d is constant only if q is; along the moving "
         "reference eq. 22 it oscillates, and eq. 6 passes that oscillation "
         "to the error: a periodic residual, not zero.",
         "Eq. 6/7 are kept as the linear prediction; the reproduction "
         "reports the residual and its linear-analysis prediction.",
         f"{fv_text}. Along eq. 22, delta_1 ranges over "
         f"[{_fmt(e7['delta_range']['min'][0])}, "
         f"{_fmt(e7['delta_range']['max'][0])}] and delta_2 over "
         f"[{_fmt(e7['delta_range']['min'][1])}, "
         f"{_fmt(e7['delta_range']['max'][1])}] rad/s^2 for d = {d} N m. "
         f"Simulated: max |q~(d) - q~(d = 0)| over the last 2 s of the "
         f"{_fmt(e7['t_final'], 3)}-s runs = {_vec(e7['residual_last2'])} rad "
         "(this still holds the decaying response to the step in d, "
         "t e^-t from eq. 6's double pole at -1). Steady state: "
         + _linear_check_text(e7.get("linear_check"))),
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
         "The law cannot be reproduced without them; eq. 21 also needs "
         "||d|| < kd for sigma to reach zero.",
         f"Those of (b): kd = {_fmt(n['gains_c']['kd'])}, lambda = "
         f"{_fmt(n['gains_c']['lam'])}; the exact law sampled at 1 kHz "
         "(zero-order hold).",
         f"||d|| = {_fmt(n['gains_c']['d_norm'])} N m < kd = "
         f"{_fmt(n['gains_c']['kd'])}: max |q~| over the last 2 s with d = "
         f"{d} N m is {_fmt(n['gains_c']['max_err_last2'])} rad. The paper's "
         "'smoother control action': chattering (total variation of u per "
         f"second, d = 0) is {_fmt(n['gains_c']['chattering_c'])} N m/s for "
         f"(c) against {_fmt(n['gains_c']['chattering_b'])} N m/s for (b)."),
        ("'Large payload and fast maneuver' not quantified",
         "No payload or speed is given; all runs use d = 0.",
         "A payload is model mismatch, seen by the controllers as a "
         "configuration-dependent disturbance; it can exceed what (c) "
         "tolerates.",
         f"A tip payload of {_fmt(payload)} kg on the true arm only.",
         f"Along eq. 22 the payload's mismatch torque ||tau_true - tau_model|| "
         f"is between {_fmt(n['payload']['min_norm'])} and "
         f"{_fmt(n['payload']['max_norm'])} N m (kd of (c) = "
         f"{_fmt(n['payload']['kd_c'])}). Max |q~| over the last 2 s with the "
         "payload: "
         + "; ".join(f"{c} {_fmt(v)} rad"
                     for c, v in n["payload"]["max_err_last2"].items()) + "."),
        ("Gravity and the plane of motion not stated",
         "Table I only.",
         "Whether the arm moves in a vertical plane changes every torque.",
         "Spong's elbow in the vertical plane, g = 9.81 m/s^2, q1 from the "
         "horizontal.",
         f"G(0) = {_vec(n['gravity']['G0'])} N m, larger than the "
         f"disturbance {d} N m the controllers are to reject."),
    ]
    for i, (title, paper, problem, choice, evidence) in enumerate(items, 1):
        lines += ["", f"## {i}. {title}", "",
                  f"- **Paper:** {paper}",
                  f"- **Problem:** {problem}",
                  f"- **manipctl:** {choice}",
                  f"- **Evidence (this run):** {evidence}"]
    return "\n".join(lines) + "\n"

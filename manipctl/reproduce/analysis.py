"""Linear-analysis and design results for the reproduction, by calling their APIs.

Nothing here re-derives a result: the checks are those of
:mod:`manipctl.linear` (eq. 6 against the nonlinear loop, the harmonic
residual of (a) under a constant d, the frozen model of (b) and its
``d_hat -> d``) and the stability verdicts are :mod:`manipctl.design`'s
Routh arrays of (a)'s cubic ``s^3 + kd s^2 + kp s + ki`` and of (b)'s
frozen-linear-model polynomial, with the pole-placement round trip.  When a module is missing the section is
returned as ``{"available": False, "note": "not available: <module> missing"}``
and the page says so.
"""

from __future__ import annotations

import importlib

import numpy as np

from ..laws import PAPER_LAWS, get_law

__all__ = [
    "missing",
    "linear_checks",
    "stability_verdicts",
    "law_stability",
    "final_value_eq7",
    "run_analysis",
    "ANALYSIS_TASKS",
]


def missing(module, what=None):
    """The placeholder of a section whose module is not installed.

    Parameters
    ----------
    module : str
        Dotted module name.
    what : str, optional
        The missing attribute, if the module exists but lacks it.

    Returns
    -------
    dict
        ``{"available": False, "note": "not available: ... missing"}``.
    """
    name = f"{module}.{what}" if what else module
    return {"available": False, "note": f"not available: {name} missing"}


def _load(module, *names):
    """Import `names` from `module`, or return a :func:`missing` placeholder."""
    try:
        mod = importlib.import_module(module)
    except ImportError:
        return None, missing(module)
    out = []
    for n in names:
        if not hasattr(mod, n):
            return None, missing(module, n)
        out.append(getattr(mod, n))
    return out, None


def _paper_gains(name):
    """The default gains of one of the paper's laws (the paper's section 4)."""
    return dict(get_law(name).default_gains)


def _floats(x):
    return [float(v) for v in np.asarray(x, dtype=float).reshape(-1)]


def linear_checks(disturbance=(1.0, 0.5), engine="block"):
    """The three linear-vs-nonlinear checks of :mod:`manipctl.linear`.

    Parameters
    ----------
    disturbance : sequence of 2 floats
        Constant torque disturbance (N m) for the residual and (b) checks.
    engine : {'block', 'fast'}
        Engine of the checks' nonlinear runs (the same numbers to 1e-8).

    Returns
    -------
    list of dict
        One row a check: ``name``, ``law``, ``quantity``,
        ``predicted``, ``simulated``, ``difference`` (lists per joint or a
        single float), ``agreement`` (text) and ``available``; the harmonic
        residual row also has ``relative_difference``, ``final_value_eq7``
        and ``t_final`` (its run's length, s).  A missing module gives one
        placeholder row.  A check whose nonlinear run diverged (valid
        input, e.g. a large disturbance) gets a row with ``diverged`` True,
        ``t_diverged`` (s), ``routh`` (the exact verdict on the linear
        model) and None for the numbers; the other checks still run.
    """
    funcs, gap = _load("manipctl.linear", "exactness_check",
                       "harmonic_residual_check", "lyapunov_check")
    if gap:
        return [dict(gap, name="linear checks")]
    exactness_check, harmonic_residual_check, lyapunov_check = funcs
    d = tuple(float(v) for v in disturbance)
    rows = []
    ex = _or_diverged(lambda: exactness_check(engine=engine), rows,
                      "exactness", "inverse-dynamics",
                      "max |q~| with the default constant delta (rad)")
    if ex is not None:
        _exactness_row(ex, rows)
    hr = _or_diverged(lambda: harmonic_residual_check(d, engine=engine), rows,
                      "harmonic residual", "inverse-dynamics",
                      f"steady residual amplitude, d = {list(d)} N m (rad)")
    if hr is not None:
        _residual_row(hr, d, rows)
    ly = _or_diverged(lambda: lyapunov_check(d, engine=engine), rows,
                      "frozen model of (b)", "lyapunov",
                      "max |e| at q* under step d (rad)")
    if ly is not None:
        _lyapunov_rows(ly, d, rows)
    return rows


def _or_diverged(check, rows, name, law, quantity):
    """Run `check`; if its nonlinear run diverged, append a row saying so
    (time, Routh verdict) and return None: valid input that makes a run
    diverge is a result, and the other checks still run (issue 15, class 2)."""
    from ..linear import CheckDiverged
    try:
        return check()
    except CheckDiverged as exc:
        rows.append({
            "available": True, "name": name, "law": law,
            "quantity": quantity, "predicted": None, "simulated": None,
            "difference": None, "diverged": True,
            "t_diverged": exc.t_diverged, "routh": exc.routh,
            "agreement": f"DIVERGED: the nonlinear run left the state bound "
                         f"at t = {exc.t_diverged:.4g} s (Routh on the "
                         f"linear model: {exc.routh}); no comparison",
            "note": " ".join(str(exc.detail).split()),
        })
        return None


def _exactness_row(ex, rows):
    rows.append({
        "available": True, "name": "exactness", "law": "inverse-dynamics",
        "quantity": "max |q~| with constant delta = "
                    f"{_floats(ex.delta)} rad/s^2 (rad)",
        "predicted": float(np.max(np.abs(ex.predicted))),
        "simulated": ex.scale, "difference": ex.difference,
        "agreement": f"max |nonlinear - eq. 6| = {ex.difference:.3g} rad",
    })


def _residual_row(hr, d, rows):
    rows.append({
        "available": True, "name": "harmonic residual",
        "law": "inverse-dynamics",
        "quantity": f"steady residual amplitude, d = {list(d)} N m (rad)",
        "predicted": _floats(hr.predicted), "simulated": _floats(hr.simulated),
        "difference": _floats(np.asarray(hr.predicted) - hr.simulated),
        "relative_difference": _floats(hr.difference),
        "final_value_eq7": hr.final_value.value,
        "t_final": float(hr.t_final),
        "agreement": "relative difference "
                     + ", ".join(f"{v:+.2e}" for v in hr.difference)
                     + f" (eq. 7 predicts {hr.final_value.value:g})",
    })


def _lyapunov_rows(ly, d, rows):
    rows.append({
        "available": True, "name": "frozen model of (b)",
        "law": "lyapunov",
        "quantity": f"max |e| at q* = {_floats(ly.q_star)} under step d (rad)",
        "predicted": float(np.max(np.abs(ly.predicted))),
        "simulated": float(np.max(np.abs(ly.simulated))),
        "difference": ly.difference,
        "relative_difference": ly.relative_difference,
        "agreement": f"relative difference {ly.relative_difference:.3g}; "
                     f"d_hat difference {ly.dhat_difference:.3g} N m",
    })
    if ly.paper_dhat is not None:
        rows.append({
            "available": True, "name": "d_hat -> d on eq. 22",
            "law": "lyapunov",
            "quantity": f"d_hat(T = {float(ly.paper_t[-1]):g} s) (N m)",
            "predicted": list(d), "simulated": _floats(ly.paper_dhat[:, -1]),
            "difference": _floats(ly.paper_dhat[:, -1] - np.asarray(d)),
            "agreement": "max |d_hat - d| = "
                         f"{float(np.max(ly.paper_dhat_error)):.3g} N m",
        })


def _pole_list(poles):
    """``[re, im]`` pairs; an imaginary part below 1e-6 |p| (the rounding
    noise of a repeated real root) is shown as 0."""
    out = []
    for p in poles:
        p = complex(p)
        im = 0.0 if abs(p.imag) <= 1e-6 * max(1.0, abs(p)) else p.imag
        out.append([float(p.real), float(im)])
    return out


def _pole_text(poles, digits=4):
    out = []
    for p in poles:
        p = complex(p)
        if abs(p.imag) <= 1e-6 * max(1.0, abs(p)):
            out.append(f"{p.real:.{digits}g}")
        else:
            out.append(f"{p.real:.{digits}g}{'+' if p.imag > 0 else '-'}"
                       f"{abs(p.imag):.{digits}g}j")
    return " ".join(out)


def _same_gains(a, b, rtol=1e-9):
    return all(abs(a[k] - b[k]) <= rtol * max(1.0, abs(b[k])) for k in b)


def stability_verdicts(extra=()):
    """Routh and pole-placement verdict of each controller's default gain set.

    All from :mod:`manipctl.design`.  (a): the Routh array of eq. 6's cubic
    ``s^3 + kd s^2 + kp s + ki``, its poles, and whether
    ``gains_from_poles`` of those poles gives back the gains.  (b): the
    Routh array of the frozen-linear-model polynomial
    ``det(D(q*) s^2 + kd s + ki) (s + lambda)^2`` at design's default
    ``q* = q_d(0) = (0, 0.5)`` (the start of eq. 22), its six poles, and the same
    round trip through ``lyapunov_gains_from_poles`` (pair placed for the
    largest eigenvalue of ``D*``).  (c) is discontinuous and has no
    characteristic polynomial: its verdict is the finite-time condition
    ``||d|| < kd``.  Each law of `extra` gets the exact Routh verdict of its
    linear error model's characteristic polynomial
    (:meth:`~manipctl.laws.ControlLaw.characteristic_polynomial` of its
    default gains), or a row saying it declares no model.

    Parameters
    ----------
    extra : sequence of (str or ControlLaw)
        Further laws (specs or objects), after the paper's three.

    Returns
    -------
    list of dict
        One row per law (key ``law``) with ``polynomial``, ``coefficients``,
        ``first_column``, ``sign_changes``, ``classification``, ``poles``
        (``[re, im]`` pairs), ``placement`` (text), ``placement_ok`` and
        ``available``; placeholders where :mod:`manipctl.design` is missing.
    """
    funcs, gap = _load("manipctl.design", "routh_array", "poles_from_gains",
                       "gains_from_poles", "lyapunov_characteristic_polynomial",
                       "lyapunov_closed_loop_poles", "lyapunov_gains_from_poles")
    rows = []
    if gap:
        rows += [dict(gap, law=c) for c in PAPER_LAWS
                 if get_law(c).has_linear_model]
    else:
        (routh_array, poles_from_gains, gains_from_poles, lyap_poly,
         lyap_poles, lyap_gains) = funcs
        ga, gb = _paper_gains("inverse-dynamics"), _paper_gains("lyapunov")
        coeffs = [1.0, ga["kd"], ga["kp"], ga["ki"]]
        r = routh_array(coeffs)
        poles = poles_from_gains(ga["kd"], ga["kp"], ga["ki"])
        back = gains_from_poles(poles)
        rows.append({
            "available": True, "law": "inverse-dynamics",
            "polynomial": "s^3 + kd s^2 + kp s + ki (eq. 6)",
            "coefficients": coeffs,
            "first_column": [float(x) for x in r.first_column],
            "sign_changes": int(r.sign_changes),
            "classification": r.classification, "poles": _pole_list(poles),
            "placement": f"poles {_pole_text(poles)}; gains_from_poles -> "
                         + ", ".join(f"{k} = {v:.6g}" for k, v in back.items()),
            "placement_ok": _same_gains(back, ga, 1e-6),
        })
        coeffs = lyap_poly(gb["kd"], gb["ki"], gb["lam"])
        r = routh_array([float(c) for c in coeffs])
        info = lyap_poles(gb["kd"], gb["ki"], gb["lam"])
        heavy = int(np.argmax(info["eigenvalues"]))
        back = lyap_gains(list(info["pairs"][heavy]) + [-gb["lam"]])
        rows.append({
            "available": True, "law": "lyapunov",
            "polynomial": "det(D(q*) s^2 + kd s + ki) (s + lam)^2, q* = q_d(0) = (0, 0.5)",
            "coefficients": _floats(coeffs),
            "first_column": [float(x) for x in r.first_column],
            "sign_changes": int(r.sign_changes),
            "classification": r.classification,
            "poles": _pole_list(info["all"]),
            "placement": f"poles {_pole_text(info['all'])}; "
                         "lyapunov_gains_from_poles -> "
                         + ", ".join(f"{k} = {v:.6g}" for k, v in back.items()),
            "placement_ok": _same_gains(back, gb, 1e-6),
        })
    gc = _paper_gains("discontinuous")
    rows.append({
        "available": True, "law": "discontinuous",
        "polynomial": "none (discontinuous law)", "coefficients": None,
        "first_column": None, "sign_changes": None,
        "classification": f"finite-time if ||d|| < kd = {gc['kd']:g}",
        "poles": None, "placement": "not applicable", "placement_ok": None,
    })
    for spec in extra:
        rows.append(law_stability(get_law(spec),
                                  None if gap else funcs[0]))
    return rows


def law_stability(law, routh_array=None):
    """The stability row of any law, from its own linear error model.

    Parameters
    ----------
    law : ControlLaw
        The law, at its default gains.
    routh_array : callable, optional
        :func:`manipctl.design.routh_array` (None: the module is missing).

    Returns
    -------
    dict
        The columns of :func:`stability_verdicts`; without a linear model
        (or without :mod:`manipctl.design`) ``available`` is False and
        ``note`` says why.
    """
    name = law.name
    if not law.has_linear_model:
        what = ("a sampled law" if law.is_sampled(law.default_gains)
                else "no linear error model declared")
        return {"available": False, "law": name,
                "note": f"no characteristic polynomial ({what})"}
    if routh_array is None:
        return dict(missing("manipctl.design"), law=name)
    coeffs = _floats(law.characteristic_polynomial(law.default_gains))
    r = routh_array(coeffs)
    poles = np.roots(coeffs)
    return {
        "available": True, "law": name,
        "polynomial": "characteristic polynomial of its linear error model",
        "coefficients": coeffs,
        "first_column": [float(x) for x in r.first_column],
        "sign_changes": int(r.sign_changes),
        "classification": r.classification, "poles": _pole_list(poles),
        "placement": f"poles {_pole_text(poles)}", "placement_ok": None,
    }


def final_value_eq7():
    """Eq. 7 by the package's final-value helper, for (a)'s default gains.

    Returns
    -------
    dict
        ``value``, ``valid``, ``reason`` and ``available``.
    """
    funcs, gap = _load("manipctl.linear", "error_final_value")
    if gap:
        return gap
    g = _paper_gains("inverse-dynamics")
    fv = funcs[0](g["kd"], g["kp"], g["ki"])
    return {"available": True, "value": fv.value, "valid": bool(fv.valid),
            "reason": fv.reason}


#: The analysis sections, by name (each a picklable top-level function).
ANALYSIS_TASKS = ("linear_checks", "stability_verdicts", "final_value_eq7")


def run_analysis(name, disturbance=(1.0, 0.5), extra=(), engine="block"):
    """Run one analysis section by name (a worker entry point).

    Parameters
    ----------
    name : str
        One of :data:`ANALYSIS_TASKS`.
    disturbance : sequence of 2 floats
        Disturbance for :func:`linear_checks`.
    extra : sequence of (str or ControlLaw)
        Laws besides the paper's, for :func:`stability_verdicts`.
    engine : {'block', 'fast'}
        Engine of :func:`linear_checks`' nonlinear runs.

    Returns
    -------
    object
        The section's result.
    """
    if name == "linear_checks":
        return linear_checks(disturbance, engine)
    if name == "stability_verdicts":
        return stability_verdicts(extra)
    if name == "final_value_eq7":
        return final_value_eq7()
    raise ValueError(f"unknown analysis section {name!r}")

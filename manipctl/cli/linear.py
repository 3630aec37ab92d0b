"""``manipctl errortf`` and ``manipctl compare``: the linear analysis from the shell.

``errortf`` prints eq. 6 for a gain set (poles, damping, step info, final
value with its validity); ``compare`` runs the linear-vs-nonlinear checks of
:mod:`manipctl.linear.checks` and prints predicted against simulated.
"""

from __future__ import annotations

import json
import os

from .simulate import parse_float, parse_gains
from ..laws.paper_kernels import DEFAULT_GAINS

__all__ = ["add_parser", "run_errortf", "run_compare"]


def _nonnegative(text, name):
    value = parse_float(text, name)
    if value < 0:
        raise ValueError(f"{name} must be non-negative, got {text!r}")
    return value


def add_parser(subparsers):
    """Add the ``errortf`` and ``compare`` sub-commands.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the main parser.

    Returns
    -------
    tuple of argparse.ArgumentParser
        The ``errortf`` and ``compare`` parsers.
    """
    pa = DEFAULT_GAINS["inverse-dynamics"]
    e = subparsers.add_parser(
        "errortf", help="eq. 6: poles, damping, step info, final value",
        description="Analyse the error transfer function of eq. 6, "
                    "s/(s^3 + kd s^2 + kp s + ki), of the inverse-dynamics "
                    "controller: poles, damping, step response of the error "
                    "to a unit step in delta, and the final value theorem "
                    "(eq. 7) with its validity.")
    e.add_argument("--kd", default=str(pa["kd"]), metavar="KD",
                   help=f"derivative gain (default {pa['kd']:g})")
    e.add_argument("--kp", default=str(pa["kp"]), metavar="KP",
                   help=f"proportional gain (default {pa['kp']:g})")
    e.add_argument("--ki", default=str(pa["ki"]), metavar="KI",
                   help=f"integral gain (default {pa['ki']:g})")
    e.add_argument("--json", action="store_true",
                   help="print one JSON object instead of text")
    e.set_defaults(func=run_errortf)

    c = subparsers.add_parser(
        "compare", help="linear predictions vs the nonlinear simulation",
        description="Hold the linear analysis against the nonlinear "
                    "simulation. inverse-dynamics: exactness check with a "
                    "constant delta, steady residual under a constant torque "
                    "predicted from eq. 6's frequency response, and the "
                    "linearized closed loop's poles. lyapunov: the frozen "
                    "linear model of eq. 10 against the loop held at q*, "
                    "d_hat -> d on eq. 22, and the linearization's poles.")
    c.add_argument("--controller", choices=("inverse-dynamics", "lyapunov"),
                   default="inverse-dynamics",
                   help="control law (default inverse-dynamics)")
    c.add_argument("--gains", metavar="k=v[,k=v...]",
                   help="gains: inverse-dynamics kd,kp,ki; lyapunov kd,ki,lam")
    c.add_argument("--disturbance", nargs=2, metavar=("D1", "D2"),
                   default=["1", "0.5"],
                   help="constant torque disturbance in N m (default 1 0.5)")
    c.add_argument("--delta", nargs=2, metavar=("A1", "A2"),
                   default=["0.2", "-0.1"],
                   help="constant acceleration disturbance of the exactness "
                        "check in rad/s^2 (inverse-dynamics; default 0.2 -0.1)")
    c.add_argument("--plot", metavar="FILE",
                   help="write the main comparison figure (PNG, PDF or SVG)")
    c.add_argument("--json", action="store_true",
                   help="print one JSON object instead of text")
    c.set_defaults(func=run_compare)
    return e, c


def _fmt_complex(re, im):
    if abs(im) < 1e-9 * max(1.0, abs(re)):
        return f"{re:.6g}"
    return f"{re:.6g} {'+' if im >= 0 else '-'} {abs(im):.6g}j"


def run_errortf(args):
    """Run ``manipctl errortf`` with parsed `args`.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments (``kd``, ``kp``, ``ki``, ``json``).

    Returns
    -------
    int
        Exit status (0).

    Raises
    ------
    ValueError
        If a gain is not a finite, non-negative number, or exceeds
        :data:`manipctl.controllers.GAIN_LIMIT`.
    """
    from ..linear import (analyze_error_tf, damping_table, error_tf,
                         format_damping_table)
    kd = _nonnegative(args.kd, "--kd")
    kp = _nonnegative(args.kp, "--kp")
    ki = _nonnegative(args.ki, "--ki")
    out = analyze_error_tf(kd, kp, ki)
    if args.json:
        print(json.dumps(out, allow_nan=False))
        return 0
    print(f"eq. 6: E(s)/Delta(s) = s / (s^3 + {kd:g} s^2 + {kp:g} s + {ki:g})")
    print("poles: " + ", ".join(_fmt_complex(*p) for p in out["poles"]))
    print("zeros: " + ", ".join(_fmt_complex(*z) for z in out["zeros"]))
    print(f"stable: {'yes' if out['stable'] else 'no'} "
          f"({out['stability_reason']})")
    print(format_damping_table(damping_table(error_tf(kd, kp, ki))))
    si = out["step_info"]
    if si is None:
        print(f"step info: none ({out['step_info_reason']})")
    else:
        peak = ("peak n/a" if si["Peak"] is None else
                f"peak {si['Peak']:.6g} rad at {si['PeakTime']:.4g} s")
        settle = ("not settled" if si["SettlingTime"] is None else
                  f"settles (2% of peak) by {si['SettlingTime']:.4g} s")
        print(f"error after a unit step in delta: {peak}, {settle}, "
              f"steady state {si['SteadyStateValue']:g}")
        if si.get("reason"):
            print(f"  (step info: {si['reason']})")
    if out["final_value_valid"]:
        print(f"final value (eq. 7): {out['final_value']:g}  [valid: "
              f"{out['final_value_reason']}]")
    else:
        print(f"final value (eq. 7): not defined  [invalid: "
              f"{out['final_value_reason']}]")
    return 0


def _vec(pair, name):
    return [parse_float(v, name) for v in pair]


def _check_plot(path):
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if ext not in ("png", "pdf", "svg"):
        raise ValueError(f"cannot write {path!r}: extension must be .png, "
                         ".pdf or .svg")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
        raise ValueError(f"cannot write {path!r}: folder {folder} does not "
                         "exist or is not writable")


def run_compare(args):
    """Run ``manipctl compare`` with parsed `args`.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments (``controller``, ``gains``, ``disturbance``,
        ``delta``, ``plot``, ``json``).

    Returns
    -------
    int
        Exit status (0).

    Raises
    ------
    ValueError
        On bad gains, disturbances or plot path.
    """
    from ..laws.paper_kernels import validate_gains
    from ..linear import (exactness_check, harmonic_residual_check,
                         linearization_check, lyapunov_check)
    gains = validate_gains(args.controller,
                           parse_gains(args.gains, args.controller))
    d = _vec(args.disturbance, "disturbance")
    delta = _vec(args.delta, "delta")
    if args.plot:
        _check_plot(args.plot)
    lin = linearization_check(args.controller, gains, disturbance=d)
    out = {"controller": args.controller, "gains": gains, "disturbance": d}
    if args.controller == "inverse-dynamics":
        ex = exactness_check(delta, gains)
        res = harmonic_residual_check(d, gains)
        out["exactness"] = ex.as_dict()
        out["residual_amplitude"] = res.as_dict()
        fig = res.plot
    else:
        ly = lyapunov_check(d, gains)
        out["lyapunov"] = ly.as_dict()
        fig = ly.plot
    out["linearization"] = lin.as_dict()
    if args.plot:
        fig().savefig(args.plot)
    if args.json:
        print(json.dumps(out, allow_nan=False))
        return 0
    print(f"controller {args.controller}  gains "
          + ", ".join(f"{k}={v:g}" for k, v in gains.items())
          + f"  d = {d[0]:g} {d[1]:g} N m")
    if args.controller == "inverse-dynamics":
        e = out["exactness"]
        print(f"exactness (d = D(q) delta, delta = {delta[0]:g} {delta[1]:g}): "
              f"max |nonlinear - eq. 6 step response| = "
              f"{e['max_abs_difference']:.3e} rad (error up to "
              f"{e['max_abs_error']:.3e} rad)")
        r = out["residual_amplitude"]
        print(f"steady residual over [{r['window'][0]:.4g}, "
              f"{r['window'][1]:.4g}] s; eq. 7 (FVT) predicts "
              f"{r['final_value_theorem']:g}")
        if not r["transient_decayed"]:
            print(f"  warning: the run ({r['t_final']:.4g} s) is capped: the "
                  "transient of eq. 6 may not have decayed, so the simulated "
                  "residual may still contain it")
        for i in range(2):
            rel, reb = (r["relative_difference"][i],
                        r["refined_relative_difference"][i])
            tail = ("relative difference n/a (no residual)" if rel is None
                    else f"relative difference {rel:+.3e} (harmonic "
                         f"balance {reb:+.1e})")
            print(f"  joint {i + 1}: predicted {r['predicted'][i]:.6e} rad, "
                  f"simulated {r['simulated'][i]:.6e} rad, {tail}")
    else:
        ly_ = out["lyapunov"]
        rel = ly_["relative_error_difference"]
        rel = "n/a, no error" if rel is None else f"{rel:.2%}"
        print(f"frozen model at q* = {ly_['q_star']}: max |e| "
              f"{ly_['max_abs_error_simulated']:.3e} rad, max |linear - "
              f"nonlinear| {ly_['max_abs_error_difference']:.3e} rad "
              f"({rel}); max |dhat diff| "
              f"{ly_['max_abs_dhat_difference']:.3e} N m")
        p = ly_["paper_reference"]
        print(f"on eq. 22: d_hat({p['t_final']:g} s) = "
              f"{p['dhat_final'][0]:.6g} {p['dhat_final'][1]:.6g} N m, "
              f"|d_hat - d| = {max(p['dhat_error']):.2e}")
    li = out["linearization"]
    print(f"ct.linearize at the set point: max pole error "
          f"{li['max_pole_error']:.2e}, characteristic polynomial error "
          f"{li['charpoly_error']:.2e}: {'match' if li['passed'] else 'MISMATCH'}")
    print("  poles: " + ", ".join(_fmt_complex(*p)
                                  for p in li["analytic_poles"]))
    if args.controller == "inverse-dynamics" and any(d):
        print("  (with d != 0, delta = D(q)^-1 d depends on q: one cubic of "
              "eq. 6 becomes s^3 + kd s^2 + (kp - J22) s + ki)")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0

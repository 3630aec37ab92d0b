"""``manipctl errortf`` and ``manipctl compare``: the linear analysis from the shell.

``errortf`` prints eq. 6 for a gain set (poles, damping, step info, final
value with its validity), or, with ``--law NAME``, the linear error
model that law declares (its characteristic polynomial with the exact Routh
verdict, poles, damping, final value); ``compare`` runs the
linear-vs-nonlinear checks that apply to the law
(:func:`manipctl.linear.law_checks`) and prints predicted against
simulated.  A law without a linear model gets one line saying so (exit 2).
"""

from __future__ import annotations

import contextlib
import json
import sys
import warnings

from .args import (add_law_argument, atomic_savefig, check_output_path,
                   parse_float, parse_gains)
from ..laws import get_law

#: The law whose eq. 6 ``errortf`` analyses without ``--law``.
DEFAULT_LAW = "inverse-dynamics"

__all__ = ["add_parser", "run_errortf", "run_compare", "model_options"]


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
    pa = get_law(DEFAULT_LAW).default_gains
    e = subparsers.add_parser(
        "errortf", help="eq. 6 (or a law's linear model): poles, damping, final value",
        description="Analyse the error transfer function of eq. 6, "
                    "s/(s^3 + kd s^2 + kp s + ki), of the inverse-dynamics "
                    "controller: poles, damping, step response of the error "
                    "to a unit step in delta, and the final value theorem "
                    "(eq. 7) with its validity. With --law NAME, the "
                    "linear error model that law declares (linear=LinearErrorModel): "
                    "its characteristic polynomial with the exact Routh verdict, "
                    "poles, damping and final value.")
    e.add_argument("--kd", default=None, metavar="KD",
                   help=f"derivative gain (default {pa['kd']:g})")
    e.add_argument("--kp", default=None, metavar="KP",
                   help=f"proportional gain (default {pa['kp']:g})")
    e.add_argument("--ki", default=None, metavar="KI",
                   help=f"integral gain (default {pa['ki']:g})")
    add_law_argument(e, default=None).help = (
                   "analyse the linear error model of this law: a registered "
                        "name (see 'manipctl laws'), FILE.py:NAME or "
                        "package.module:NAME")
    e.add_argument("--gains", metavar="k=v[,k=v...]",
                   help="gains of the --law law, by its gain names")
    e.add_argument("--q-star", nargs=2, metavar=("Q1", "Q2"), default=None,
                   help="configuration (rad) a --law model is frozen at, "
                        "for a model that depends on one (lyapunov; default "
                        "q_d(0) = 0 0.5)")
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
                    "d_hat -> d on eq. 22, and the linearization's poles. Any "
                    "other law with a linear model: ct.linearize of its loop "
                    "held at q_d(0) must have the model's poles. With --arm "
                    "NAME (any arm, law (a)): eq. 6 per joint against the "
                    "solver's bound, a model error per joint (--payload, "
                    "--model-link-mass) and the run's torque demand against "
                    "the arm's torque limits.")
    add_law_argument(c, default=DEFAULT_LAW).help = (
                   "control law with a linear model: a registered name, "
                        "FILE.py:NAME or package.module:NAME (default "
                        f"{DEFAULT_LAW})")
    c.add_argument("--gains", metavar="k=v[,k=v...]",
                   help="gains, by the law's names (inverse-dynamics kd,kp,ki; "
                        "lyapunov kd,ki,lam)")
    c.add_argument("--disturbance", nargs=2, metavar=("D1", "D2"),
                   default=None,
                   help="constant torque disturbance in N m (default 1 0.5)")
    c.add_argument("--delta", nargs="+", metavar="A", default=None,
                   help="constant acceleration disturbance of the exactness "
                        "check in rad/s^2, one a joint (inverse-dynamics; "
                        "default 0.2 -0.1; with --arm 0.2 -0.2 0.2 ...)")
    from .options import add_arm_argument
    add_arm_argument(c).help = (
        "run the per-joint check of eq. 6 on this arm instead: puma560, "
        "panda, ur5, planar:N or FILE.urdf (see 'manipctl arms'); law (a) "
        "only. Prints each joint's deviation from eq. 6 and the run's peak "
        "torques against the arm's torque limits")
    c.add_argument("--payload", metavar="KG", default=None,
                   help="with --arm: a tip payload on the true arm that the "
                        "controller's model ignores (a model error)")
    c.add_argument("--model-link-mass", metavar="LINK=KG", default=None,
                   help="with --arm: the controller's model has this link's "
                        "mass wrong (LINK a joint index 1..n or name; a "
                        "model error; serial arms)")
    c.add_argument("--t-final", metavar="T", default=None,
                   help="with --arm: simulated time in s (default 4)")
    c.add_argument("--sample-time", metavar="TS", default=None,
                   help="also the sampling check (inverse-dynamics): the "
                        "discrete error loop's poles at TS, its Jury verdict "
                        "and largest stable sample time, next to the "
                        "nonlinear arm run digitally at TS (300 samples)")
    c.add_argument("--delay", action="store_true", default=None,
                   help="with a one-sample computation delay (needs "
                        "--sample-time)")
    c.add_argument("--onset", action="store_true", default=None,
                   help="with --sample-time: also find the simulated onset of "
                        "instability by bisection on T (a dozen nonlinear "
                        "runs) against the predicted largest stable T")
    c.add_argument("--plot", metavar="FILE",
                   help="write the main comparison figure (PNG, PDF or SVG)")
    c.add_argument("--json", action="store_true",
                   help="print one JSON object instead of text")
    from .options import add_engine_argument
    add_engine_argument(c, default="block")
    c.set_defaults(func=run_compare)
    return e, c


def _fmt_complex(re, im):
    if abs(im) < 1e-9 * max(1.0, abs(re)):
        return f"{re:.6g}"
    return f"{re:.6g} {'+' if im >= 0 else '-'} {abs(im):.6g}j"


def _law_with_model(spec, command):
    """The law `spec` names, if it declares a linear model (else ValueError)."""
    law = get_law(spec)
    if not law.has_linear_model:
        raise ValueError(
            f"{command}: invalid choice: law {law.name!r} has no linear "
            "error model (a law declares one with linear=LinearErrorModel(...))")
    return law


def _law_gains(law, args):
    """``--gains`` plus any of ``--kd/--kp/--ki``, as the law's gain overrides."""
    gains = parse_gains(getattr(args, "gains", None), law)
    for name in ("kd", "kp", "ki"):
        text = getattr(args, name, None)
        if text is None:
            continue
        if name not in law.gain_names:
            raise ValueError(
                f"--{name}: law {law.name!r} has no gain {name!r}; its gains "
                f"are {', '.join(law.gain_names)} (use --gains)")
        if name in gains:
            raise ValueError(f"gain {name!r} given twice (--{name} and --gains)")
        gains[name] = parse_float(text, f"--{name}")
    return law.validate_gains(gains)


def _poly_text(coeffs, var="s"):
    """``s^3 + 12 s^2 + 21 s + 10`` from coefficients, highest power first."""
    coeffs = [float(c) for c in coeffs]
    n = len(coeffs) - 1
    terms = []
    for k, c in enumerate(coeffs):
        p = n - k
        if c == 0 and len(coeffs) > 1:
            continue
        mag = abs(c)
        body = f"{mag:.6g}" if (mag != 1 or p == 0) else ""
        if p >= 1:
            body = (body + " " if body else "") + (var if p == 1 else f"{var}^{p}")
        sign = "-" if c < 0 else "+"
        terms.append((sign, body))
    if not terms:
        return "0"
    first = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    return " ".join([first] + [f"{sg} {b}" for sg, b in terms[1:]])


def model_options(law, args):
    """Options of a law's linear model from the command line (``--q-star``).

    Parameters
    ----------
    law : ControlLaw
        A law with a linear model.
    args : argparse.Namespace
        Parsed arguments; ``q_star`` (two strings) is read if present.

    Returns
    -------
    dict
        ``{"q_star": [q1, q2]}`` or ``{}``.

    Raises
    ------
    ValueError
        If ``--q-star`` is not two finite numbers, or the law's model does
        not depend on a configuration.
    """
    from ..linear import model_accepts
    text = getattr(args, "q_star", None)
    if text is None:
        return {}
    if not model_accepts(law, "q_star"):
        raise ValueError(
            f"--q-star: the linear model of {law.name!r} does not depend on a "
            "configuration (its hook takes no q_star)")
    return {"q_star": [parse_float(v, "--q-star") for v in text]}


@contextlib.contextmanager
def _final_value_said_in_text():
    """Silence the final value's "unstable system" warning for ``errortf``.

    The command prints the verdict and its reason itself (``final value:
    not defined [invalid: ...]``; ``final_value_reason`` in ``--json``), so
    the API's warning would say the same long line again on stderr.
    """
    from ..errors import ManipctlWarning
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="final value requested",
                                category=ManipctlWarning)
        yield


def _run_law_errortf(law, args):
    from ..linear import analyze_law_error_model
    gains = _law_gains(law, args)
    with _final_value_said_in_text():
        out = analyze_law_error_model(law, gains, **model_options(law, args))
    if args.json:
        print(json.dumps(out, allow_nan=False))
        return 0
    print(f"law {law.name}  gains "
          + ", ".join(f"{k}={v:g}" for k, v in gains.items()))
    print(f"linear error model: {', '.join(out['inputs'])} -> "
          f"{', '.join(out['outputs'])}")
    for i, row in enumerate(out["entries"]):
        for j, entry in enumerate(row):
            if not any(entry["numerator"]):
                continue
            print(f"  {out['outputs'][i]} / {out['inputs'][j]} = "
                  f"({_poly_text(entry['numerator'])}) / "
                  f"({_poly_text(entry['denominator'])})")
    print(f"characteristic polynomial: {_poly_text(out['characteristic_polynomial'])}")
    print(f"Routh (exact): {out['routh']}")
    print("poles: " + ", ".join(_fmt_complex(*p) for p in out["poles"]))
    if out["zeros"] is not None:
        print("zeros: " + (", ".join(_fmt_complex(*z) for z in out["zeros"])
                           or "none"))
    for r in out["damping"]:
        zeta = "n/a" if r["zeta"] is None else f"{r['zeta']:.4g}"
        print(f"  pole {_fmt_complex(*r['pole']):>24}  wn {r['wn']:10.6g} rad/s  "
              f"zeta {zeta}")
    if out["final_value_valid"]:
        dc = out["dc_gain"]
        flat = ", ".join(f"{v:g}" for row in dc for v in row)
        print(f"final value of a step disturbance: e(inf) = G(0) d, G(0) = [{flat}]"
              f"  [valid: {out['final_value_reason']}]")
    else:
        print(f"final value: not defined  [invalid: {out['final_value_reason']}]")
    return 0


def run_errortf(args):
    """Run ``manipctl errortf`` with parsed `args`.

    Without ``--law`` (and ``--gains``) it analyses eq. 6 with
    ``--kd/--kp/--ki`` (gains >= 0 allowed, to study unstable ones); with
    ``--law NAME`` it analyses the linear error model that law
    declares (:func:`manipctl.linear.analyze_law_error_model`), with the
    gains the law accepts.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments (``kd``, ``kp``, ``ki``, ``json``, and optionally
        ``controller``, ``gains`` and ``q_star``).

    Returns
    -------
    int
        Exit status (0).

    Raises
    ------
    ValueError
        If a gain is not a finite, non-negative number, or exceeds
        :data:`manipctl.laws.base.GAIN_LIMIT`; if the law declares no
        linear model, or refuses the gains.
    """
    from ..linear import (analyze_error_tf, damping_table, error_tf,
                         format_damping_table)
    spec = getattr(args, "law", None)
    if spec is not None or getattr(args, "gains", None) is not None \
            or getattr(args, "q_star", None) is not None:
        return _run_law_errortf(_law_with_model(spec or DEFAULT_LAW, "errortf"),
                                args)
    pa = get_law(DEFAULT_LAW).default_gains
    kd = _nonnegative(pa["kd"] if args.kd is None else args.kd, "--kd")
    kp = _nonnegative(pa["kp"] if args.kp is None else args.kp, "--kp")
    ki = _nonnegative(pa["ki"] if args.ki is None else args.ki, "--ki")
    with _final_value_said_in_text():
        out = analyze_error_tf(kd, kp, ki)
    if args.json:
        print(json.dumps(out, allow_nan=False))
        return 0
    print(f"eq. 6: E(s)/Delta(s) = s / ({_poly_text([1.0, kd, kp, ki])})")
    print("poles: " + ", ".join(_fmt_complex(*p) for p in out["poles"]))
    print("zeros: " + ", ".join(_fmt_complex(*z) for z in out["zeros"]))
    print(f"stable: {'yes' if out['stable'] else 'no'} "
          f"({out['stability_reason']})")
    verdict = ("stable" if out["stable"] else
               "marginal" if out["marginal"] else "unstable")
    print(f"Routh (exact): {verdict}")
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


def run_compare(args):
    """Run ``manipctl compare`` with parsed `args`.

    The checks are those that apply to the law
    (:func:`manipctl.linear.law_checks`): the closed-form checks of the
    paper's laws (a) and (b), or, for any other law with a linear model,
    :func:`manipctl.linear.law_linearization_check`.  With ``--arm`` the
    check is eq. 6 per joint on that arm (:func:`_run_compare_arm`).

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
        On bad gains, disturbances or plot path, or a law without a linear
        model (one line naming it).
    """
    from ..linear import (CheckDiverged, exactness_check, harmonic_residual_check,
                         law_checks, law_linearization_check,
                         linearization_check, lyapunov_check)
    law = _law_with_model(args.law, "compare")
    if getattr(args, "arm", None) is not None:
        return _run_compare_arm(law, args)
    for flag in ("payload", "model_link_mass", "t_final"):
        if getattr(args, flag, None) is not None:
            raise ValueError(f"compare --{flag.replace('_', '-')} needs --arm "
                             "(the per-joint check on an arm)")
    gains = law.validate_gains(parse_gains(args.gains, law))
    d = _vec(args.disturbance or ["1", "0.5"], "disturbance")
    from .options import parse_vector
    delta = parse_vector(args.delta or ["0.2", "-0.1"], 2, "--delta")
    if args.plot is not None:
        check_output_path(args.plot, ("png", "pdf", "svg"), "--plot")
    checks = law_checks(law)
    sample_time = _sampling_options(args, law)
    out = {"law": law.name, "gains": gains, "disturbance": d}
    fig = None
    diverged = []

    def attempt(key, run):
        # A diverged nonlinear run is a result of valid input: reported
        # (time, Routh verdict), the other checks still run, exit status 1.
        try:
            return run()
        except CheckDiverged as exc:
            out[key] = exc.as_dict()
            diverged.append(exc)
            return None

    from .options import engine_kwargs
    kw = engine_kwargs(getattr(args, "engine", "block"), exactness_check,
                       harmonic_residual_check, lyapunov_check)
    if "exactness" in checks:
        ex = attempt("exactness", lambda: exactness_check(delta, gains, **kw))
        if ex is not None:
            out["exactness"] = ex.as_dict()
    if "residual" in checks:
        res = attempt("residual_amplitude", lambda: harmonic_residual_check(d, gains, **kw))
        if res is not None:
            out["residual_amplitude"] = res.as_dict()
            fig = res.plot
    if "lyapunov" in checks:
        ly = attempt("lyapunov", lambda: lyapunov_check(d, gains, **kw))
        if ly is not None:
            out["lyapunov"] = ly.as_dict()
            fig = ly.plot
    if "linearization" in checks:
        out["linearization"] = linearization_check(
            law.name, gains, disturbance=d).as_dict()
    if "model_linearization" in checks:
        out["model_linearization"] = law_linearization_check(law, gains).as_dict()
    if sample_time is not None:
        out["sampling"] = _sampling(law, gains, sample_time, args, kw)
    wrote = False
    if args.plot is not None:
        if fig is None and not diverged:
            raise ValueError(
                f"compare --plot: no comparison figure for law {law.name!r} "
                "(its check is a pole comparison); drop --plot")
        if fig is not None:
            atomic_savefig(fig(), args.plot)
            wrote = True
    status = _report_divergence(diverged, args.plot if args.plot and not wrote else None)
    if args.json:
        print(json.dumps(out, allow_nan=False))
        return status
    print(f"law {law.name}  gains "
          + ", ".join(f"{k}={v:g}" for k, v in gains.items())
          + f"  d = {d[0]:g} {d[1]:g} N m")
    for exc in diverged:
        print(f"DIVERGED: {exc}")
    if "exactness" in out and not out["exactness"].get("diverged"):
        e = out["exactness"]
        print(f"exactness (d = D(q) delta, delta = {delta[0]:g} {delta[1]:g}): "
              f"max |nonlinear - eq. 6 step response| = "
              f"{e['max_abs_difference']:.3e} rad (error up to "
              f"{e['max_abs_error']:.3e} rad)")
    if "residual_amplitude" in out and not out["residual_amplitude"].get("diverged"):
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
    if "lyapunov" in out and not out["lyapunov"].get("diverged"):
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
    if "linearization" in out:
        li = out["linearization"]
        print(f"ct.linearize at the set point: max pole error "
              f"{li['max_pole_error']:.2e}, characteristic polynomial error "
              f"{li['charpoly_error']:.2e}: {'match' if li['passed'] else 'MISMATCH'}")
        print("  poles: " + ", ".join(_fmt_complex(*p)
                                      for p in li["analytic_poles"]))
        if "exactness" in out and any(d):
            print("  (with d != 0, delta = D(q)^-1 d depends on q: one cubic of "
                  "eq. 6 becomes s^3 + kd s^2 + (kp - J22) s + ki)")
    if "model_linearization" in out:
        m = out["model_linearization"]
        print(f"linear model vs ct.linearize of the loop held at q* = "
              f"{m['q_star']} (d = 0): max relative pole distance "
              f"{m['max_pole_error']:.2e}, rest-state residual "
              f"{m['equilibrium_residual']:.2e}: "
              f"{'match' if m['passed'] else 'MISMATCH'}")
        print(f"  model poles (Routh: {m['routh']}): "
              + ", ".join(_fmt_complex(*p) for p in m["model_poles"]))
        print("  loop poles: " + ", ".join(_fmt_complex(*p) for p in m["poles"]))
        if any(d):
            print("  (the disturbance is not used by this check)")
    if "sampling" in out:
        for line in _sampling_lines(out["sampling"]):
            print(line)
    if wrote:
        print(f"wrote {args.plot}")
    return status


#: Options of the 2-link checks that the per-joint check (``--arm``) has no
#: use for, refused with --arm rather than silently ignored.
_TWO_LINK_ONLY = ("disturbance", "sample_time", "delay", "onset")


def _run_compare_arm(law, args):
    """``compare --arm NAME``: eq. 6 per joint and the torque demand.

    Law (a) under a perfect model cancels any arm's dynamics, so each
    joint's error is eq. 6's (:func:`manipctl.linear.eq6_per_joint`); a
    payload or a wrong link mass shows as the per-joint deviation it
    causes.  The law is asked (:func:`manipctl.linear.law_checks`, by the
    law object) whether eq. 6 is its model, and whether it runs on the arm.
    """
    from ..linear import law_checks
    from ..linear.anyarm import eq6_per_joint
    from .options import parse_vector, resolve_arm
    for flag in _TWO_LINK_ONLY:
        if getattr(args, flag, None) not in (None, False):
            raise ValueError(f"compare --{flag.replace('_', '-')} is a check "
                             "of the 2-link arm; with --arm the check is eq. 6 "
                             "per joint (drop one of them)")
    arm, n = resolve_arm(args.arm, None)
    if arm is None:
        from ..model.two_link import ArmParams
        arm = ArmParams()
    law.check_arm(n, arms=(arm,))
    if "exactness" not in law_checks(law):
        raise ValueError(
            f"compare --arm: law {law.name!r} has no per-joint linear check "
            "(eq. 6 per joint is the model of inverse-dynamics, law (a)); "
            f"run it on the arm with simulate --law {law.name[:30]} --arm")
    gains = law.validate_gains(parse_gains(args.gains, law))
    delta = (None if args.delta is None
             else parse_vector(args.delta, n, "--delta"))
    payload = (0.0 if args.payload is None
               else _nonnegative(args.payload, "--payload"))
    model, link_mass = _wrong_link_mass(arm, args.model_link_mass)
    t_final = (4.0 if args.t_final is None
               else parse_float(args.t_final, "--t-final"))
    from ..sim.scenario import output_times
    # 100 points a second, checked (t_final's limit, the output bound) by
    # the grid the simulator itself would build, before anything is run
    n_points = output_times(t_final).size
    if args.plot is not None:
        check_output_path(args.plot, ("png", "pdf", "svg"), "--plot")
    r = eq6_per_joint(arm, gains, delta=delta, payload=payload, model=model,
                      t_final=t_final, n_points=n_points,
                      engine=getattr(args, "engine", "block"))
    out = {"law": law.name, "arm": args.arm, "n_joints": n,
           "t_final": t_final, "model_link_mass": link_mass, **r.as_dict()}
    if args.plot is not None:
        atomic_savefig(r.plot(), args.plot)
    if args.json:
        print(json.dumps(out, allow_nan=False))
        return 0
    for line in _arm_lines(law, args.arm, r, link_mass, t_final):
        print(line)
    if args.plot is not None:
        print(f"wrote {args.plot}")
    return 0


def _wrong_link_mass(arm, text):
    """The controller's model for ``--model-link-mass LINK=KG`` (or None).

    Returns
    -------
    model : arm model or None
        None: the true arm itself (a perfect model, up to the payload).
    link_mass : dict or None
        ``{"link": LINK, "mass": KG}`` for the report.
    """
    if text is None:
        return None, None
    link, sep, kg = text.partition("=")
    link = link.strip()
    if not sep or not link:
        raise ValueError(f"--model-link-mass takes LINK=KG (a joint index "
                         f"or name, and a mass), got {text[:40]!r}")
    mass = _nonnegative(kg.strip(), "--model-link-mass")
    if not hasattr(arm, "with_link_mass"):
        raise ValueError(f"--model-link-mass: this arm "
                         f"({type(arm).__name__}) has no per-link mass to "
                         "change (serial arms: puma560, panda, ur5, "
                         "FILE.urdf); use --payload")
    key = int(link) if link.isdigit() else link
    return arm.with_link_mass(key, mass), {"link": key, "mass": mass}


def _arm_lines(law, name, r, link_mass, t_final):
    """Text lines of ``compare --arm``."""
    yield (f"law {law.name} on arm {name[:40]} ({len(r.joint_names)} "
           "joints)  gains " + ", ".join(f"{k}={v:g}" for k, v in r.gains.items()))
    errors = []
    if r.payload:
        errors.append(f"payload {r.payload:g} kg on the true arm")
    if link_mass is not None:
        errors.append(f"model's link {link_mass['link']} mass "
                      f"{link_mass['mass']:g} kg")
    yield ("eq. 6 per joint, d = D(q) delta, delta = "
           + " ".join(f"{v:g}" for v in r.delta) + f" rad/s^2, {t_final:g} s; "
           + ("model error: " + ", ".join(errors) if errors
              else "perfect model"))
    yield r.table()
    yield "torque demand (peak |u| over the run against the arm's limits):"
    yield r.torque.table()
    if r.torque.over:
        yield "OVER the torque limit: " + ", ".join(r.torque.over)
    elif not _any_finite(r.torque.limit):
        yield "the arm declares no torque limits"
    else:
        yield "every joint within its torque limit"


def _any_finite(values):
    """Whether any of `values` is finite (a declared limit)."""
    import numpy as np
    return bool(np.any(np.isfinite(np.asarray(values, dtype=float))))


def _sampling_options(args, law):
    """The --sample-time of compare (None without), its companions checked."""
    from ..linear.sampled import has_sampled_model
    text = getattr(args, "sample_time", None)
    if text is None:
        for flag in ("delay", "onset"):
            if getattr(args, flag, None):
                raise ValueError(f"compare --{flag} needs --sample-time (the "
                                 "sampling check)")
        return None
    if not has_sampled_model(law):
        raise ValueError(f"compare --sample-time: law {law.name!r} has no "
                         "discrete-time error model (the sampling check is "
                         "inverse-dynamics')")
    from ..sim.scenario import sample_period
    return sample_period(law, law.validate_gains(parse_gains(args.gains, law)),
                         parse_float(text, "--sample-time"))


def _sampling(law, gains, sample_time, args, kw):
    """The sampling check of compare: prediction at T, the run, the onset."""
    from ..linear.sampled import sampled_prediction, sampling_check
    delay = bool(getattr(args, "delay", None))
    out = sampled_prediction(law, gains, sample_time=sample_time, delay=delay,
                             **kw).as_dict()
    if getattr(args, "onset", None):
        out["onset"] = sampling_check(gains["kd"], gains["kp"], gains["ki"],
                                      delay=delay, **kw).as_dict()
    return out


def _sampling_lines(s):
    """Text lines of the sampling check."""
    verdict = "stable" if s["predicted_stable"] else "UNSTABLE"
    run = ("diverged" if s["diverged"] else
           "grows" if s["simulated_grows"] else "decays")
    yield (f"sampling at T = {s['sample_time']:g} s"
           f"{' with a one-sample delay' if s['delay'] else ''}: discrete "
           f"error loop {verdict} (Jury; max |z| = {s['max_abs_pole']:.6g}), "
           f"largest stable T = {s['max_stable_sample_time']:.6g} s; "
           f"nonlinear run ({s['samples']} samples) {run}: "
           f"{'match' if s['agree'] else 'MISMATCH'}")
    yield "  poles: " + ", ".join(_fmt_complex(*p) for p in s["poles"])
    if "onset" in s:
        o = s["onset"]
        yield (f"  simulated onset of instability {o['simulated_onset']:.6g} s "
               f"(bracket {o['bracket'][0]:.6g} .. {o['bracket'][1]:.6g}) vs "
               f"predicted {o['predicted_max_sample_time']:.6g} s: "
               f"{o['relative_error']:+.2%}")


def _report_divergence(diverged, unwritten_plot):
    """One stderr line for diverged checks; the exit status (1 if any)."""
    if not diverged:
        return 0
    names = ", ".join(exc.check for exc in diverged)
    tail = (f"; {unwritten_plot} not written (its run diverged)"
            if unwritten_plot else "")
    print(f"manipctl compare: the nonlinear run of the {names} check diverged "
          f"(reported above; everything else written{tail}; exit 1)", file=sys.stderr)
    return 1

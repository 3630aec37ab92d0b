"""``manipctl simulate``: one closed-loop run from the command line."""

from __future__ import annotations

import sys

from .args import add_law_argument, parse_float, parse_gains, parse_int, parse_law
from .options import (add_engine_argument, add_run_arguments,
                      apply_config,
                      csv_with_provenance, output_rate,
                      parse_reference, parse_vector, resolve_arm)

__all__ = ["add_parser", "parse_gains", "parse_float", "run"]


def add_parser(subparsers):
    """Add the ``simulate`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the main parser.

    Returns
    -------
    argparse.ArgumentParser
    """
    p = subparsers.add_parser(
        "simulate", help="simulate the arm under one control law",
        description="Simulate the planar arm (2 links by default, --links N) "
                    "tracking eq. 22 (or --reference) under one "
                    "control law -- the paper's, a built-in extension or "
                    "your own (FILE.py:NAME, package.module:NAME) -- and "
                    "print a short summary.")
    action = add_law_argument(p, default=None)
    action.help = action.help.replace("(default None)",
                                      "(default inverse-dynamics)")
    p.add_argument("--gains", metavar="k=v[,k=v...]",
                   help="the law's gains by name ('manipctl laws' lists "
                        "them with their defaults), e.g. inverse-dynamics "
                        "kd,kp,ki; lyapunov kd,ki,lam; discontinuous "
                        "kd,lam,eps (eps=0: exact sampled law)")
    add_engine_argument(p, default=None, auto=True)
    p.add_argument("--disturbance", nargs="+", metavar="D", default=None,
                   help="constant disturbance in N m, one number a joint "
                        "(default 0)")
    p.add_argument("--t-final", metavar="T", default=None,
                   help="simulated time in s (default 10)")
    p.add_argument("--initial-state", nargs="+", metavar="X", default=None,
                   help="initial arm state q1..qN dq1..dqN, 2N numbers "
                        "(default the arm's own: at rest at 0 for a planar "
                        "arm, its nominal pose inside the joint limits for a "
                        "spatial one)")
    p.add_argument("--payload", metavar="M", default=None,
                   help="tip payload in kg on the true arm only")
    p.add_argument("--sample-time", metavar="TS", default=None,
                   help="run the law as a digital controller with this "
                        "sample period (s; zero-order hold, states stepped "
                        "at the samples; any law); a sampled law (the exact "
                        "discontinuous law) runs at 0.001 without it")
    p.add_argument("--delay", action="store_true", default=None,
                   help="one-sample computation delay (needs --sample-time)")
    p.add_argument("--torque-limit", nargs="+", metavar="L", default=None,
                   help="actuator torque limit in N m: one value for every "
                        "joint or one per joint (u is the torque after it)")
    p.add_argument("--rate-limit", nargs="+", metavar="R", default=None,
                   help="actuator torque rate limit in N m/s: one value for "
                        "every joint or one per joint (the torque becomes a "
                        "state per joint, a lag with saturated rate)")
    p.add_argument("--torque-lag", metavar="TAU", default=None,
                   help="time constant in s of a first-order torque "
                        "(current-loop) lag between the law and the arm")
    p.add_argument("--friction", metavar="k=v[,k=v...]", default=None,
                   help="joint friction of the true arm: viscous=B,coulomb=F"
                        "[,width=W,stribeck=S,stribeck_velocity=V]")
    p.add_argument("--anti-windup", nargs="?", const="back-calculation",
                   default=None, metavar="METHOD",
                   help="anti-windup of the law's integral states under "
                        "--torque-limit: back-calculation (default) or "
                        "conditional")
    p.add_argument("--noise", nargs="+", metavar="STD", default=None,
                   help="encoder noise std in rad, one value or one per "
                        "joint, drawn once per sample (needs --sample-time)")
    p.add_argument("--seed", metavar="N", default=None,
                   help="seed of the noise (default 0: the same run every time)")
    p.add_argument("--quantization", nargs="+", metavar="COUNTS", default=None,
                   help="encoder counts per revolution, one value or one per "
                        "joint (needs --sample-time)")
    p.add_argument("--velocity", metavar="MODE", default=None,
                   help="velocity the law reads: measured (default), "
                        "estimated (backward difference of the readings) or "
                        "estimated:TAU (through a first-order filter, TAU in "
                        "s; needs --sample-time)")
    add_run_arguments(p)
    p.add_argument("--csv", metavar="FILE",
                   help="write t,q1..qN,dq1..dqN,qd1..qdN,dqd1..dqdN,u1..uN then "
                        "the law's states (z1,z2 / dhat1,dhat2 / ...), after "
                        "'# ' lines with the versions, command line and "
                        "scenario")
    p.add_argument("--plot", metavar="FILE",
                   help="write the states and inputs figure (PNG, PDF, SVG)")
    p.add_argument("--save", metavar="FILE.npz",
                   help="save the whole run to FILE.npz, exactly that name "
                        "(FILE alone writes FILE.npz); manipctl.load_result "
                        "reads it back exactly under the same name")
    p.set_defaults(func=run)
    return p


def _check_outputs(args):
    """Refuse bad --csv/--plot/--save paths before the simulation runs."""
    from .args import check_distinct_outputs, check_output_path
    paths = {}
    for option, path, kinds in (("--csv", args.csv, ()),
                                ("--plot", args.plot, ("png", "pdf", "svg")),
                                ("--save", args.save, ("npz",))):
        if path is None:
            continue
        if option == "--save":
            from ..sim.result import result_file
            check_output_path(path, (), option)   # '', '-', a directory
            path = result_file(path)   # the file SimulationResult.save writes
        check_output_path(path, kinds, option)
        paths[option] = path
    check_distinct_outputs(paths)


#: Keys of --friction (the fields of manipctl.Friction).
_FRICTION_KEYS = ("viscous", "coulomb", "width", "stribeck", "stribeck_velocity")


def _many(value):
    """The texts of a one-or-per-joint option (a config file may give one)."""
    return [value] if isinstance(value, str) else value


def _effects(args):
    """The effect keywords of ``simulate``: --delay, --torque-limit,
    --rate-limit, --torque-lag, --friction, --anti-windup and the sensors
    (--noise, --seed, --quantization, --velocity).

    Only the text is read here; every rule on the values is the API's.
    """
    from ..sim.effects import ANTI_WINDUP_METHODS, Actuator, AntiWindup, Friction
    out = {}
    if getattr(args, "delay", None):
        out["delay"] = True
    actuator = {}
    for option, key in (("--torque-limit", "torque_limit"),
                        ("--rate-limit", "rate_limit")):
        values = getattr(args, key, None)
        if values is not None:
            actuator[key] = [parse_float(v, option) for v in _many(values)]
    if getattr(args, "torque_lag", None) is not None:
        actuator["torque_lag"] = parse_float(args.torque_lag, "--torque-lag")
    if actuator:
        out["actuator"] = Actuator(**actuator)
    text = getattr(args, "friction", None)
    if text is not None:
        kw = {}
        for item in str(text).split(","):
            key, sep, value = item.partition("=")
            key = key.strip()
            if not sep or key not in _FRICTION_KEYS:
                raise ValueError(
                    f"--friction takes k=v pairs with k one of "
                    f"{', '.join(_FRICTION_KEYS)}; got {item[:40]!r}")
            kw[key] = parse_float(value, f"--friction {key}")
        out["friction"] = Friction(**kw)
    method = getattr(args, "anti_windup", None)
    if method is not None:
        if method not in ANTI_WINDUP_METHODS:
            raise ValueError(f"--anti-windup takes {' or '.join(ANTI_WINDUP_METHODS)}, "
                             f"got {method[:40]!r}")
        out["anti_windup"] = AntiWindup(method)
    sensors = {}
    if getattr(args, "noise", None) is not None:
        sensors["noise"] = [parse_float(v, "--noise")
                             for v in _many(args.noise)]
    if getattr(args, "seed", None) is not None:
        sensors["seed"] = parse_int(args.seed, "--seed", minimum=0,
                                    maximum=2 ** 63 - 1)
    if getattr(args, "quantization", None) is not None:
        from ..sim.sensors import MAX_COUNTS
        sensors["quantization"] = [
            parse_int(v, "--quantization", minimum=1, maximum=MAX_COUNTS)
            for v in _many(args.quantization)]
    if getattr(args, "velocity", None) is not None:
        sensors["velocity"] = args.velocity
    if sensors:
        from ..sim.effectkeys import effect_kwargs
        out.update(effect_kwargs(sensors))
    return out


def run(args):
    """Run ``manipctl simulate`` with parsed `args`.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.

    Returns
    -------
    int
        Exit status.
    """
    apply_config(args, "simulate", _DEFAULTS)
    law = parse_law(args.law)
    gains = law.validate_gains(parse_gains(args.gains, law))
    arm, n = resolve_arm(args.arm, args.links)
    d = parse_vector(args.disturbance or ["0"] * n, n, "--disturbance")
    # None: the arm's own initial state (a spatial arm's is inside its limits)
    x0 = None if args.initial_state is None else parse_vector(
        args.initial_state, 2 * n, "--initial-state")
    t_final = parse_float(args.t_final, "--t-final")
    payload = parse_float(args.payload, "--payload")
    sample_time = (None if args.sample_time is None
                   else parse_float(args.sample_time, "--sample-time"))
    effects = _effects(args)
    rtol = parse_float(args.rtol, "--rtol")
    atol = parse_float(args.atol, "--atol")
    # Only the number grammar is the command line's: every rule on the
    # values is the API's.  The two numbers derived here (the output rate
    # from the sample period, the output grid from t_final) go through the
    # API's own checks first, so nothing is computed from a refused value.
    from ..sim.scenario import output_times, sample_period
    period = sample_period(law, gains, sample_time)
    rate = output_rate(args.output_rate, law, gains, period)
    t_eval = output_times(t_final, rate)
    kind, ref_params = parse_reference(args.reference, n)
    _check_outputs(args)

    from ..model.spec import build_reference
    from ..sim.engine import simulate
    reference = build_reference(kind, ref_params, n)
    res = simulate(law, gains, disturbance=d, t_final=t_final,
                   initial_state=x0, payload=payload, arm=arm,
                   reference=reference, sample_time=sample_time, **effects,
                   engine=args.engine, rtol=rtol, atol=atol, t_eval=t_eval,
                   **args.config_extra)
    if args.engine == "auto":  # the choice and why: one line, on stderr
        print(f"manipctl: engine auto -> {res.engine}: {res.engine_reason}",
              file=sys.stderr)
    s = res.summary()
    print(f"law {res.law_name}  gains "
          + (", ".join(f"{k}={v:g}" for k, v in res.gains.items())
             or "none"))
    print(f"{_arm_name(arm, n)}, disturbance {' '.join(f'{v:g}' for v in d)} N m, "
          f"payload {payload:g} kg, t_final {t_final:g} s, "
          f"engine {res.engine}")
    if res.diverged:
        print(res.message.replace("diverged:", "DIVERGED:", 1))
    print("max |error| over the last 2 s: " + ", ".join(
        f"q{i + 1} {v:.3e} rad" for i, v in enumerate(s["max_abs_error_last"])))
    print("peak |u|: " + ", ".join(
        f"u{i + 1} {v:.4g} N m" for i, v in enumerate(s["peak_abs_u"])))
    for line in _final_states(res):
        print(line)
    if args.csv is not None:
        csv_with_provenance(res.to_csv, args.csv, res.record,
                            getattr(args, "command_line", None))
        print(f"wrote {args.csv}")
    if args.plot is not None:
        import matplotlib.pyplot as plt

        from ..plots import plot_overview
        from .._io import savefig
        fig = plot_overview(res)
        try:
            savefig(fig, args.plot)
        finally:
            plt.close(fig)
        print(f"wrote {args.plot}")
    if args.save is not None:
        print(f"wrote {res.save(args.save)}")
    return 1 if res.diverged else 0


def _arm_name(arm, n):
    """How the summary names the arm: ``2 links`` (planar) or ``panda, 7
    joints``."""
    name = getattr(arm, "name", None)
    return f"{name}, {n} joints" if name else f"{n} links"


#: Defaults of the options a config file may also set.
_DEFAULTS = {"law": "inverse-dynamics", "engine": "block", "t_final": "10", "payload": "0",
             "rtol": "1e-8", "atol": "1e-10"}


def _final_states(res):
    """One line a state vector of the law: its final values."""
    names = res.controller_state_names
    groups = {}
    for i, c in enumerate(names):
        groups.setdefault(c.rstrip("0123456789"), []).append(i)
    for group, rows in groups.items():
        values = " ".join(f"{res.controller_states[i, -1]:.6g}" for i in rows)
        yield f"final {group}: {values}"

"""``manipctl simulate``: one closed-loop run from the command line."""

from __future__ import annotations

import math
import os

from ..laws.paper_kernels import CONTROLLERS, DEFAULT_GAINS

__all__ = ["add_parser", "parse_gains", "parse_float", "run"]


def parse_float(text, name="value"):
    """Parse a finite real number written by a user (never evaluated).

    Parameters
    ----------
    text : str
        The text, e.g. ``"12"`` or ``"1e-3"``.
    name : str
        What the number is, for the error message.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If the text is not a plain finite decimal number.
    """
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {text!r}")
    return value


def parse_gains(text, controller):
    """Parse ``k=v[,k=v...]`` into a gain dict for `controller`.

    Parameters
    ----------
    text : str or None
        The option's text; None or empty gives no overrides.
    controller : str
        Controller name, to check the gain names.

    Returns
    -------
    dict

    Raises
    ------
    ValueError
        On a malformed pair, an unknown or repeated name, or a bad number.
    """
    if text is None:
        return {}
    allowed = DEFAULT_GAINS[controller]
    gains = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise ValueError(
                f"--gains has an empty entry in {text!r}; use k=v[,k=v...]")
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(
                f"--gains entry {item!r} is not of the form name=value")
        if name not in allowed:
            raise ValueError(
                f"unknown gain {name!r} for {controller}; allowed: "
                f"{', '.join(allowed)}")
        if name in gains:
            raise ValueError(f"gain {name!r} given twice in --gains")
        gains[name] = parse_float(value.strip(), f"gain {name}")
    return gains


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
        "simulate", help="simulate the arm under one controller",
        description="Simulate the 2-link arm tracking eq. 22 under one of the "
                    "paper's controllers and print a short summary.")
    p.add_argument("--controller", choices=CONTROLLERS,
                   default="inverse-dynamics",
                   help="control law (default inverse-dynamics)")
    p.add_argument("--gains", metavar="k=v[,k=v...]",
                   help="gains: inverse-dynamics kd,kp,ki; lyapunov kd,ki,lam; "
                        "discontinuous kd,lam,eps (eps=0: exact sampled law)")
    p.add_argument("--disturbance", nargs=2, metavar=("D1", "D2"),
                   default=["0", "0"], help="constant disturbance in N m")
    p.add_argument("--t-final", metavar="T", default="10",
                   help="simulated time in s (default 10)")
    p.add_argument("--initial-state", nargs=4,
                   metavar=("q1", "q2", "dq1", "dq2"),
                   default=["0", "0", "0", "0"],
                   help="initial arm state (default at rest at 0 0)")
    p.add_argument("--payload", metavar="M", default="0",
                   help="tip payload in kg on the true arm only")
    p.add_argument("--sample-time", metavar="TS", default="0.001",
                   help="sample period of the exact discontinuous law (s)")
    p.add_argument("--csv", metavar="FILE",
                   help="write t,q1,q2,dq1,dq2,q1_des,q2_des,u1,u2,<states>")
    p.add_argument("--plot", metavar="FILE",
                   help="write the states and inputs figure (PNG or PDF)")
    p.set_defaults(func=run)
    return p


def _check_output(path, kinds):
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if kinds and ext not in kinds:
        raise ValueError(
            f"cannot write {path!r}: extension must be one of "
            f"{', '.join('.' + k for k in kinds)}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"cannot write {path!r}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"cannot write {path!r}: folder {folder} is not writable")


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
    from ..sim.engine import simulate
    gains = parse_gains(args.gains, args.controller)
    d = [parse_float(v, "disturbance") for v in args.disturbance]
    x0 = [parse_float(v, "initial state") for v in args.initial_state]
    t_final = parse_float(args.t_final, "--t-final")
    payload = parse_float(args.payload, "--payload")
    sample_time = parse_float(args.sample_time, "--sample-time")
    if args.csv:
        _check_output(args.csv, ())
    if args.plot:
        _check_output(args.plot, ("png", "pdf", "svg"))
    res = simulate(args.controller, gains, disturbance=d, t_final=t_final,
                   initial_state=x0, payload=payload,
                   sample_time=sample_time)
    s = res.summary()
    print(f"controller {res.controller}  gains "
          + ", ".join(f"{k}={v:g}" for k, v in res.gains.items()))
    print(f"disturbance {d[0]:g} {d[1]:g} N m, payload {payload:g} kg, "
          f"t_final {t_final:g} s")
    if res.diverged:
        print(res.message.replace("diverged:", "DIVERGED:", 1))
    print("max |error| over the last 2 s: "
          f"q1 {s['max_abs_error_last'][0]:.3e} rad, "
          f"q2 {s['max_abs_error_last'][1]:.3e} rad")
    print(f"peak |u|: u1 {s['peak_abs_u'][0]:.4g} N m, "
          f"u2 {s['peak_abs_u'][1]:.4g} N m")
    if res.dhat is not None:
        print(f"final d_hat: {res.dhat[0, -1]:.6g} {res.dhat[1, -1]:.6g} N m")
    if args.csv:
        res.to_csv(args.csv)
        print(f"wrote {args.csv}")
    if args.plot:
        from ..plots import plot_overview
        fig = plot_overview(res)
        fig.savefig(args.plot)
        print(f"wrote {args.plot}")
    return 1 if res.diverged else 0

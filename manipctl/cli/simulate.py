"""``manipctl simulate``: one closed-loop run from the command line."""

from __future__ import annotations

import os

from .args import (add_controller_argument, parse_float, parse_gains,
                   parse_law)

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
        "simulate", help="simulate the arm under one controller",
        description="Simulate the 2-link arm tracking eq. 22 under one "
                    "control law -- the paper's, a built-in extension or "
                    "your own (FILE.py:NAME, package.module:NAME) -- and "
                    "print a short summary.")
    add_controller_argument(p)
    p.add_argument("--gains", metavar="k=v[,k=v...]",
                   help="the law's gains by name ('manipctl laws' lists "
                        "them with their defaults), e.g. inverse-dynamics "
                        "kd,kp,ki; lyapunov kd,ki,lam; discontinuous "
                        "kd,lam,eps (eps=0: exact sampled law)")
    p.add_argument("--engine", choices=("block", "fast"), default="block",
                   help="block: the python-control block diagram (default); "
                        "fast: the numba-compiled engine")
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
                   help="sample period of a sampled law, e.g. the exact "
                        "discontinuous law (s)")
    p.add_argument("--csv", metavar="FILE",
                   help="write t,q1,q2,dq1,dq2,q1_des,q2_des,u1,u2 then the "
                        "law's states (z1,z2 / dhat1,dhat2 / ...)")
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
    law = parse_law(args.controller)
    gains = law.validate_gains(parse_gains(args.gains, law))
    d = [parse_float(v, "disturbance") for v in args.disturbance]
    x0 = [parse_float(v, "initial state") for v in args.initial_state]
    t_final = parse_float(args.t_final, "--t-final")
    payload = parse_float(args.payload, "--payload")
    sample_time = parse_float(args.sample_time, "--sample-time")
    if args.csv:
        _check_output(args.csv, ())
    if args.plot:
        _check_output(args.plot, ("png", "pdf", "svg"))
    res = simulate(law, gains, disturbance=d, t_final=t_final,
                   initial_state=x0, payload=payload,
                   sample_time=sample_time, engine=args.engine)
    s = res.summary()
    print(f"controller {res.controller}  gains "
          + (", ".join(f"{k}={v:g}" for k, v in res.gains.items())
             or "none"))
    print(f"disturbance {d[0]:g} {d[1]:g} N m, payload {payload:g} kg, "
          f"t_final {t_final:g} s")
    if res.diverged:
        print(res.message.replace("diverged:", "DIVERGED:", 1))
    print("max |error| over the last 2 s: "
          f"q1 {s['max_abs_error_last'][0]:.3e} rad, "
          f"q2 {s['max_abs_error_last'][1]:.3e} rad")
    print(f"peak |u|: u1 {s['peak_abs_u'][0]:.4g} N m, "
          f"u2 {s['peak_abs_u'][1]:.4g} N m")
    for line in _final_states(res):
        print(line)
    if args.csv:
        res.to_csv(args.csv)
        print(f"wrote {args.csv}")
    if args.plot:
        from ..plots import plot_overview
        fig = plot_overview(res)
        fig.savefig(args.plot)
        print(f"wrote {args.plot}")
    return 1 if res.diverged else 0


def _final_states(res):
    """One line a state vector of the law: its final values."""
    names = res.controller_state_names
    groups = {}
    for i, c in enumerate(names):
        groups.setdefault(c.rstrip("0123456789"), []).append(i)
    for group, rows in groups.items():
        values = " ".join(f"{res.controller_states[i, -1]:.6g}" for i in rows)
        yield f"final {group}: {values}"

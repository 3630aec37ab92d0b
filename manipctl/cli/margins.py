"""``manipctl margins``: gain, phase, delay and disk margins of a law, per joint."""

from __future__ import annotations

import json

from .args import (add_law_argument, check_output_path, parse_float,
                   parse_gains, parse_law)

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    """Add the ``margins`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the main parser.

    Returns
    -------
    argparse.ArgumentParser
    """
    p = subparsers.add_parser(
        "margins", help="stability margins of a law, per joint",
        description="Gain, phase, delay and disk margins, crossover "
                    "frequencies and the sensitivity peak of each joint's "
                    "loop, broken at the arm's input (python-control's "
                    "stability_margins and disk_margins), for a law with a "
                    "linear error model.")
    add_law_argument(p)
    p.add_argument("--gains", metavar="k=v[,k=v...]",
                   help="gains of the law, by its gain names")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object (keys as python-control "
                        "names them; null for a margin that does not exist)")
    p.add_argument("--map", action="store_true",
                   help="MIMO margins of any law instead: the loop linearised "
                        "along the reference (--times) for each --payloads, "
                        "all joints cut at the arm's input (mc.margin_map): "
                        "the disk margin and the peaks of the singular values "
                        "of S and T at each point")
    p.add_argument("--times", metavar="T[,T...]", default=None,
                   help="with --map: times (s) along the reference (default "
                        "0, 1, ..., 10)")
    p.add_argument("--payloads", metavar="KG[,KG...]", default=None,
                   help="with --map: payloads (kg) the controller does not "
                        "know (default 0)")
    p.add_argument("--figure", metavar="FILE", default=None,
                   help="with --map: write its figure (PNG, PDF or SVG)")
    p.set_defaults(func=run)
    return p


def run(args):
    """Run ``manipctl margins`` with parsed `args`.

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    int
        Exit status.
    """
    from ..design.margins import margins
    law = parse_law(args.law)
    if not args.map:
        for option in ("times", "payloads", "figure"):
            if getattr(args, option) is not None:
                raise ValueError(f"--{option} is an option of --map: not without it")
    else:
        return _run_map(args, law)
    result = margins(law, parse_gains(args.gains, law))
    if args.json:
        print(json.dumps(result.to_dict(), allow_nan=False))
    else:
        print(result.table())
    return 0


def _floats(text, option):
    return [parse_float(part.strip(), option) for part in text.split(",")]


def _run_map(args, law):
    """``manipctl margins --map``: a :func:`~manipctl.design.margin_map`."""
    from ..design.margin_map import margin_map
    if args.figure is not None:
        check_output_path(args.figure, ("png", "pdf", "svg"), "--figure")
    kw = {}
    if args.times is not None:
        kw["times"] = _floats(args.times, "--times")
    if args.payloads is not None:
        kw["payloads"] = _floats(args.payloads, "--payloads")
    result = margin_map(law, parse_gains(args.gains, law), **kw)
    if args.json:
        print(json.dumps(result.to_dict(), allow_nan=False))
    else:
        print(result.table())
    if args.figure:
        import matplotlib.pyplot as plt

        from .._io import savefig
        fig = result.plot()
        try:
            savefig(fig, args.figure, dpi=110)
        finally:
            plt.close(fig)
        if not args.json:
            print(f"wrote {args.figure}")
    return 0

"""``manipctl reproduce``: the paper's evaluation, regenerated and extended."""

from __future__ import annotations

import sys

from .args import add_law_argument, parse_float, parse_int, parse_laws
from .options import (add_arm_argument, add_engine_argument, apply_config,
                      is_named_arm, parse_links, parse_vector)

#: Default output folder (= manipctl.reproduce.run.DEFAULT_OUT, kept here so
#: that ``--help`` imports nothing heavy; a test checks they agree).
DEFAULT_OUT = "manipctl-output"

__all__ = ["add_parser", "parse_jobs", "run"]


#: Most worker processes (= manipctl.reproduce.run.MAX_JOBS; a test checks
#: they agree).
MAX_JOBS = 256


def parse_jobs(text):
    """Parse the ``--jobs`` value: an integer from 1 to :data:`MAX_JOBS`.

    Parameters
    ----------
    text : str
        The option's text.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If the text is not an integer in range (one line naming the range).
    """
    return parse_int(text, "--jobs", minimum=1, maximum=MAX_JOBS)


def _spec(value):
    """One ``--law`` value as a list of specs (a comma list)."""
    parts = [p.strip() for p in value.split(",")]
    if not all(parts):
        raise ValueError(f"--law has an empty entry in {value!r}; use "
                         "NAME[,NAME...]")
    return parts


def _arm(args):
    """The joint count and the spatial arm's name (or None) from
    ``--links`` / ``--arm``."""
    text = getattr(args, "arm", None)
    if text is None:
        return parse_links(args.links), None
    if not is_named_arm(text):
        raise ValueError("reproduce --arm takes a robot name, planar:N or "
                         f"FILE.urdf, got {text[:40]!r}")
    from .options import resolve_arm
    from ..model.planar import PlanarArm
    from ..model.two_link import ArmParams
    model, n = resolve_arm(text, args.links)
    spatial = not isinstance(model, (PlanarArm, ArmParams))
    return n, (text if spatial else None)


def add_parser(subparsers):
    """Add the ``reproduce`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the main parser.

    Returns
    -------
    argparse.ArgumentParser
    """
    p = subparsers.add_parser(
        "reproduce", help="regenerate the paper's evaluation into a folder",
        description="Run the paper's three controllers, and any law named "
                    "with --law, under the paper's case "
                    "(d = 0), a constant disturbance and an unknown payload; "
                    "write the paper's figures 2-7 and overlay figures "
                    "(PNG; --pdf adds PDFs), comparison tables (Markdown, "
                    "CSV, JSON), the linear-analysis checks, Routh "
                    "verdicts, an errata page, arm animations and an "
                    "index.md. An existing folder is "
                    "updated in place; nothing in it is deleted.")
    p.add_argument("--out", metavar="DIR", default=None,
                   help=f"output folder (default {DEFAULT_OUT}/)")
    p.add_argument("--quick", action="store_true", default=None,
                   help="short horizons, for smoke tests")
    p.add_argument("--jobs", metavar="N", default=None,
                   help="parallel worker processes (default 1; the output "
                        "does not depend on it)")
    add_engine_argument(p, default=None).help = (
        "fast (default where numba is installed): the compiled engine, "
        "every run it supports (the same numbers as block to 1e-8), "
        "compiled once per installation; block: the python-control block "
        "diagram for every run")
    p.add_argument("--links", metavar="N", default=None,
                   help="number of links of the planar arm (default 2: the "
                        "paper's evaluation; N != 2 writes the overlay "
                        "figures, tables and animations of the N-link arm)")
    p.add_argument("--disturbance", nargs="+", metavar="D", default=None,
                   help="constant disturbance of the disturbance scenario "
                        "in N m, one a joint (default 1 0.5; for N links "
                        "1 0.5 0.2 0 ...)")
    p.add_argument("--payload", metavar="M", default=None,
                   help="tip payload of the payload scenario in kg "
                        "(default 0.5)")
    p.add_argument("--config", metavar="FILE.toml", default=None,
                   help="read any of these options from a TOML file; an "
                        "option on the command line overrides the file")
    p.add_argument("--pdf", action="store_true",
                   help="write every figure as PDF too (PNG always; the "
                        "PDFs add about a fifth to the run time)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar on stderr")
    add_arm_argument(p).help = (
        "the arm: planar:N (the same as --links N), or a spatial arm -- "
        "puma560, panda, ur5, FILE.urdf: the laws with their default gains "
        "on it, at rest at its home, tracking eq. 22 about the home inside "
        "its joint limits, the disturbance scaled per joint to its inertia "
        "(default); tables and overlay figures, no animations")
    action = add_law_argument(p, default=None, many=True)
    action.help = ("a law to evaluate besides the paper's three (its table "
                   "rows, overlay figures, animation and stability row): a "
                   "registered name (see 'manipctl laws'), FILE.py:NAME or "
                   "package.module:NAME; repeatable or a comma list")
    p.set_defaults(func=run)
    return p


def run(args):
    """Run ``manipctl reproduce`` with parsed `args`.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.

    Returns
    -------
    int
        Exit status: 0, or 1 if any run of the comparison table, or the
        nonlinear run of a linear check, diverged (a state left the
        simulator's bound).  Every file is written either
        way, and the diverged runs are named on stderr.  Losing track
        without diverging (e.g. (c) with a payload beyond what ``kd``
        tolerates) is a result, not a failure: exit 0.
    """
    args._many_controller = True
    apply_config(args, "reproduce", {"out": DEFAULT_OUT, "jobs": "1",
                                     "payload": "0.5", "quick": False})
    jobs = parse_jobs(args.jobs)
    n, spatial = _arm(args)
    default_d = (["1", "0.5", "0.2"] + ["0"] * n)[:n] if n != 2 \
        else ["1", "0.5"]
    if spatial is not None and args.disturbance is None:
        # scaled per joint to the arm's inertia (reproduce.scenarios.
        # arm_disturbance): the planar default would be nothing or a blow
        from ..reproduce.scenarios import DEFAULT_DISTURBANCE
        d = DEFAULT_DISTURBANCE
    else:
        d = parse_vector(args.disturbance or default_d, n, "--disturbance")
    payload = parse_float(args.payload, "--payload")
    controllers = [c for v in args.law or () for c in _spec(v)]
    parse_laws(controllers)  # every spec loads, before any work
    from ..reproduce.run import check_output, reproduce
    from ..reproduce.scenarios import default_engine
    # a folder it cannot write: say so first (nothing is created until the
    # first file is written, so a refusal leaves no empty folder)
    check_output(args.out)
    engine = args.engine or default_engine()
    result = reproduce(args.out, quick=bool(args.quick), jobs=jobs,
                       disturbance=d, payload=payload,
                       progress=not args.no_progress,
                       controllers=controllers, engine=engine, links=n,
                       command=getattr(args, "command_line", None),
                       pdf=bool(args.pdf), arm=spatial)
    sys.stdout.write(result.summary)
    diverged = [f"{r['law']}/{r['scenario']}"
                + (f" at t = {r['t_diverged']:.4g} s"
                   if r.get("t_diverged") is not None else "")
                for r in result.rows if r.get("diverged")]
    diverged += [f"the {c['name']} check at t = {c['t_diverged']:.4g} s "
                 f"(Routh: {c['routh']})"
                 for c in result.checks if c.get("diverged")]
    if diverged:
        sys.stderr.write(f"manipctl reproduce: {len(diverged)} run"
                         f"{'s' if len(diverged) > 1 else ''} diverged: "
                         f"{', '.join(diverged)} (files written; exit 1)\n")
        return 1
    return 0

"""``manipctl tune``: a law's gains tuned against nonlinear simulations."""

from __future__ import annotations

import os

from .args import check_distinct_outputs, check_output_path, parse_int

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    """Add the ``tune`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the main parser.

    Returns
    -------
    argparse.ArgumentParser
    """
    p = subparsers.add_parser(
        "tune", help="tune a law's gains against nonlinear simulations",
        description="Search a law's gains (seeded differential evolution, "
                    "each generation one batch on the fast engine, then a "
                    "Nelder-Mead polish) for the least worst-case (or mean) "
                    "cost over the scenarios of a tuning file: the sweep's "
                    "schema (law, [fixed], [grid] over disturbance, payload, "
                    "initial_state, t_final) plus a [tune] table (gains = "
                    "bounds, objective, aggregate, peak_u, seed, maxiter, "
                    "popsize, max_evaluations, polish, polish_evaluations, "
                    "scale). Gain sets Routh rejects are never simulated. "
                    "Ctrl-C keeps the best gains so far.")
    p.add_argument("--config", metavar="TUNE.toml", required=True,
                   help="the tuning file")
    p.add_argument("--out", metavar="TUNED.toml", default=None,
                   help="write the tuned gains as a file 'simulate --config' "
                        "reads (law and a [fixed.gains] table)")
    p.add_argument("--save", metavar="RESULT.json", default=None,
                   help="write the whole result (history, every scenario, "
                        "provenance) as JSON")
    p.add_argument("--figure", metavar="FILE", default=None,
                   help="write the search history, the per-scenario costs and "
                        "the responses of the start and tuned gains in the "
                        "worst scenario (PNG, PDF or SVG)")
    p.add_argument("--scheduler", metavar="ADDRESS|processes|threads|synchronous",
                   default=None,
                   help="evaluate each generation on Dask, split into tasks, "
                        "as 'manipctl sweep' runs a grid: the address of a "
                        "running scheduler (tcp://host:port), a local cluster "
                        "of processes or threads, or Dask's synchronous "
                        "scheduler (debugging); the gains are the same as "
                        "without it (default: one batch in this process)")
    p.add_argument("--workers", metavar="N", default=None,
                   help="workers of a local cluster (processes, threads) and "
                        "tasks a generation is split into (default one a "
                        "core; 1 for synchronous)")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress line per generation on stderr")
    p.set_defaults(func=run)
    return p


def run(args):
    """Run ``manipctl tune`` with parsed `args`.

    Parameters
    ----------
    args : argparse.Namespace

    Returns
    -------
    int
        Exit status (0; 1 when interrupted, after writing the best so far).
    """
    outputs = {"--out": args.out, "--save": args.save, "--figure": args.figure}
    for option, kinds in (("--out", ("toml",)), ("--save", ("json",)),
                          ("--figure", ("png", "pdf", "svg"))):
        if outputs[option] is not None:
            check_output_path(outputs[option], kinds, option)
    check_distinct_outputs(outputs)
    from ..design.tune import SCHEDULERS, check_scheduler, tune_config
    dask = {}
    if args.scheduler is not None:
        from ..grid.run import MissingExtra, require_extra
        try:  # first: before the file is read or any law compiled
            require_extra()
        except MissingExtra as exc:
            raise ValueError(str(exc)) from None
        dask["scheduler"] = args.scheduler
    if args.workers is not None:
        if args.scheduler not in SCHEDULERS:
            raise ValueError("--workers sizes a local cluster: give it with "
                             "--scheduler processes, threads or synchronous")
        dask["n_workers"] = parse_int(args.workers, "--workers", minimum=1,
                                      maximum=256)
    check_scheduler(**dask)  # before the file is read or any law compiled
    result = tune_config(args.config, progress=not args.no_progress, **dask)
    print(result.table())
    from .._io import savefig, write_text
    if args.out:
        write_text(args.out, result.to_toml())
        print(f"wrote {os.fspath(args.out)}")
    if args.save:
        result.save(args.save, command=getattr(args, "command_line", None))
        print(f"wrote {os.fspath(args.save)}")
    if args.figure:
        import matplotlib.pyplot as plt
        fig = result.plot(responses=True)
        try:
            savefig(fig, args.figure, dpi=110)
        finally:
            plt.close(fig)
        print(f"wrote {os.fspath(args.figure)}")
    return 1 if result.stopped == "interrupted" else 0

"""``manipctl sweep``: a grid of closed loops on Dask, results as NetCDF."""

from __future__ import annotations

import math
import sys

from .args import parse_int

__all__ = ["add_parser", "run"]


def add_parser(subparsers):
    """Add the ``sweep`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the main parser.

    Returns
    -------
    argparse.ArgumentParser
    """
    p = subparsers.add_parser(
        "sweep", help="run a grid of closed loops on Dask (NetCDF results)",
        description="Run every member of a grid (gains x disturbances x "
                    "payloads x initial states x horizons of one law, read "
                    "from a TOML file) on a Dask cluster -- a local one "
                    "sized to this machine, or a running 'dask scheduler' "
                    "with --scheduler -- and write the results as an "
                    "xarray Dataset in NetCDF.  Finished chunks are kept "
                    "next to --out until it is written, so an interrupted "
                    "sweep resumes when run again.")
    p.add_argument("--config", metavar="GRID.toml", required=True,
                   help="the grid: law, [fixed] settings, [grid] lists, "
                        "optional [output] and [run] (see docs/cli.md)")
    p.add_argument("--out", metavar="RESULTS.nc", required=True,
                   help="the NetCDF file to write (atomically)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="address of a running Dask scheduler, e.g. "
                        "tcp://127.0.0.1:8786 (default: start a local "
                        "cluster, one worker a core)")
    p.add_argument("--engine", choices=("auto", "fast", "block"),
                   default=None,
                   help="auto: the compiled engine where it can run the "
                        "grid, else the block engine; fast: refuse a grid "
                        "it cannot run; block: the python-control diagram "
                        "(default: the file's, else auto)")
    p.add_argument("--arm", metavar="NAME", default=None,
                   help="the true arm of every member: puma560, panda, ur5, "
                        "planar:N or FILE.urdf (default: the file's "
                        "fixed.arm, else the paper's 2-link arm)")
    p.add_argument("--workers", metavar="N", default=None,
                   help="workers of the local cluster (default: one a core)")
    p.add_argument("--chunk-size", metavar="N", default=None,
                   help="members a chunk (default: the file's, else sized to "
                        "memory)")
    p.add_argument("--connect-timeout", metavar="S", default=None,
                   help="seconds connecting to --scheduler may take "
                        "(default 30); it bounds the connection only, "
                        "never the work")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args):
    """Run ``manipctl sweep`` with parsed `args`.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.

    Returns
    -------
    int
        Exit status (0: every member ran, even if some diverged -- that is
        a result; 1: some member failed).
    """
    from ..grid.run import CONNECT_TIMEOUT, MissingExtra, require_extra
    try:  # first: before the grid is read or any law compiled
        require_extra()
    except MissingExtra as exc:
        raise ValueError(str(exc)) from None
    from ..grid.config import load_config
    from ..grid.dataset import check_output
    from ..grid.run import run_grid
    from .args import parse_float
    workers = None if args.workers is None else parse_int(
        args.workers, "--workers", minimum=1, maximum=256)
    chunk = None if args.chunk_size is None else parse_int(
        args.chunk_size, "--chunk-size", minimum=1, maximum=10**7)
    if args.scheduler is not None and workers is not None:
        raise ValueError("--workers sizes the local cluster: not with "
                         "--scheduler")
    timeout = CONNECT_TIMEOUT
    if args.connect_timeout is not None:
        if args.scheduler is None:
            raise ValueError("--connect-timeout bounds connecting to "
                             "--scheduler: not without it")
        timeout = parse_float(args.connect_timeout, "--connect-timeout")
        if not 0 < timeout <= 86400:
            raise ValueError(f"--connect-timeout must be in (0, 86400] s, "
                             f"got {args.connect_timeout}")
    if args.arm is not None and "=" in args.arm:
        raise ValueError("sweep --arm takes an arm name (puma560, panda, ur5, "
                         "planar:N, FILE.urdf); planar parameters go in the "
                         "file's [fixed] arm table")
    arm = args.arm
    if arm is not None and arm.strip().lower().endswith(".urdf"):
        import os
        arm = os.path.abspath(arm.strip())   # the shell's folder, not the file's
    cfg = load_config(args.config, arm=arm)
    if args.engine is not None and args.engine != cfg.engine:
        cfg = cfg.replace(engine=args.engine)
    check_output(args.out)
    print(f"sweep {cfg.law_name}: {cfg.size} members over "
          + " x ".join(f"{k} ({len(v)})" for k, v in cfg.grid.items())
          + (f" on {args.scheduler}" if args.scheduler else ""),
          flush=True)
    progress = not args.no_progress and sys.stderr.isatty()
    from ..grid.config import SCENARIO_KEYS
    from ..grid.plan import PROGRESS_FROM
    n_sets = math.prod(len(v) for k, v in cfg.grid.items()
                       if k not in SCENARIO_KEYS)
    if n_sets > PROGRESS_FROM and not progress:
        # no bar on a pipe or a log: say what the first minutes are spent on
        print(f"checking {n_sets:,} gain sets before the run", flush=True)
    ds = run_grid(cfg, args.out, scheduler=args.scheduler,
                  n_workers=workers, chunk_size=chunk,
                  progress=progress,
                  command=getattr(args, "command_line", None),
                  connect_timeout=timeout,
                  report=lambda line: print(line, flush=True))
    status = ds["status"].values.ravel()
    counts = {s: int((status == s).sum()) for s in sorted(set(status))}
    print(f"engine {ds.attrs['engine']}"
          + (f" ({ds.attrs['engine_reason']})"
             if ds.attrs["engine_reason"] else "")
          + ": " + ", ".join(f"{v} {k}" for k, v in counts.items()))
    print(f"wrote {args.out}")
    failed = sum(v for k, v in counts.items() if k not in ("ok", "diverged"))
    return 1 if failed else 0

"""Benchmark: sweeps on Dask (``manipctl.grid``, issue 16) against ``mc.sweep``.

Run from the repository root::

    python benchmarks/dask_bench.py                  # 10,000 members, t_final 2 s
    python benchmarks/dask_bench.py --members 2000   # a quicker look

One grid of law (a), ``kp x ki x payload x disturbance`` (at least 10,000
members by default, metrics only -- no trajectories kept), is run

* by :func:`manipctl.sim.batch.sweep` in this process, its compiled kernel
  on one thread and on every core (the single-machine path);
* by :func:`manipctl.grid.run_grid` on a local Dask cluster of 1 and of 2
  worker processes (one thread each), chunks sized by the plan.

Times are wall clock of the run alone: the cluster is started, and every
worker has loaded the compiled law from numba's disk cache, before the
clock starts (the startup is printed on its own line).  Printed: members
per second for each path and the ratios -- the distributed path's overhead
against ``mc.sweep`` on the same number of threads, and the speed-up of 2
workers over 1.  On a machine shared with other work the ratios, not the
absolute numbers, are what to read.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)


def grid_for(members):
    """A grid of law (a) with at least `members` members (dict)."""
    n_pay, n_dist = 4, 5
    rest = math.ceil(members / (n_pay * n_dist))
    n_kp = math.ceil(math.sqrt(rest))
    n_ki = math.ceil(rest / n_kp)
    return {
        "law": "inverse-dynamics",
        "fixed": {"t_final": ARGS.t_final, "gains": {"kd": 20.0}},
        "grid": {
            "kp": np.linspace(50.0, 150.0, n_kp).tolist(),
            "ki": np.linspace(1.0, 30.0, n_ki).tolist(),
            "payload": [0.0, 0.25, 0.5, 1.0],
            "disturbance": [[0.0, 0.0], [1.0, 0.5], [2.0, 1.0], [-1.0, 2.0],
                            [3.0, -1.0]],
        },
    }


def _warm(cfg):
    """What a worker loads once: the package, the law's compiled kernels."""
    from manipctl.grid.run import run_chunk
    run_chunk(cfg, "fast", np.array([0]))
    return os.getpid()


def time_sweep(cfg, threads):
    """Seconds of ``mc.sweep`` over the grid's members, kernel on `threads`."""
    import numba

    from manipctl.sim.batch import sweep
    members = [cfg.member_values(np.unravel_index(m, cfg.shape))
               for m in range(cfg.size)]
    gains = [{"kd": 20.0, "kp": v["kp"], "ki": v["ki"]} for v in members]
    dists = [v["disturbance"] for v in members]
    pays = [v["payload"] for v in members]
    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        start = time.perf_counter()
        res = sweep("inverse-dynamics", gains, disturbances=dists,
                    payloads=pays, t_final=ARGS.t_final, progress=False,
                    keep_trajectories=False)
        elapsed = time.perf_counter() - start
    finally:
        numba.set_num_threads(old)
    return elapsed, res


def time_dask(cfg, n_workers):
    """(startup s, run s, Dataset) of run_grid on a local cluster."""
    import logging

    from distributed import Client, LocalCluster

    from manipctl.grid.run import run_grid
    t0 = time.perf_counter()
    with LocalCluster(n_workers=n_workers, threads_per_worker=1,
                      processes=True, host="127.0.0.1",
                      dashboard_address=None,
                      silence_logs=logging.ERROR) as lc, Client(lc) as client:
        client.run(_warm, cfg)
        startup = time.perf_counter() - t0
        start = time.perf_counter()
        ds = run_grid(cfg, client=client)
        elapsed = time.perf_counter() - start
    return startup, elapsed, ds


def main():
    from manipctl.grid.config import parse_config
    cfg = parse_config(grid_for(ARGS.members), source="benchmark")
    n = cfg.size
    print(f"grid: {n} members ({' x '.join(f'{k} {len(v)}' for k, v in cfg.grid.items())}), "
          f"law (a), t_final {ARGS.t_final:g} s, metrics only")
    _warm(cfg)
    # and what the driver loads once (xarray, the provenance's git calls)
    import xarray  # noqa: F401

    from manipctl.provenance import provenance
    provenance()
    rows = []
    t1, res = time_sweep(cfg, 1)
    rows.append(("mc.sweep, 1 thread", t1))
    import numba
    tall, _ = time_sweep(cfg, numba.config.NUMBA_NUM_THREADS)
    rows.append((f"mc.sweep, {numba.config.NUMBA_NUM_THREADS} threads", tall))
    results = {}
    for w in (1, 2):
        startup, elapsed, ds = time_dask(cfg, w)
        print(f"dask, {w} worker{'s' if w > 1 else ''}: cluster startup and "
              f"warm-up {startup:.1f} s (not counted)")
        rows.append((f"run_grid, {w} worker{'s' if w > 1 else ''}", elapsed))
        results[w] = ds
    print()
    print(f"{'path':<24} {'time s':>8} {'members/s':>10}")
    for name, t in rows:
        print(f"{name:<24} {t:8.2f} {n / t:10.0f}")
    d1 = dict(rows)["run_grid, 1 worker"]
    d2 = dict(rows)["run_grid, 2 workers"]
    print()
    print(f"overhead of the distributed path, 1 worker vs mc.sweep on 1 "
          f"thread: {d1 / t1:.2f} x")
    print(f"2 workers vs mc.sweep on {numba.config.NUMBA_NUM_THREADS} "
          f"threads: {d2 / tall:.2f} x")
    print(f"speed-up of 2 workers over 1: {d1 / d2:.2f} x")
    # the same numbers, whichever path: the grid's max |error| equals the sweep's
    ds = results[2]
    same = bool(np.array_equal(results[1]["rms_error"].values,
                               ds["rms_error"].values))
    print(f"1 and 2 workers give the same Dataset values: {same}; "
          f"statuses: {dict(zip(*np.unique(ds['status'].values, return_counts=True)))}")
    ok = res.status == "ok"
    print(f"max |grid - sweep| of peak |u| over {int(ok.sum())} ok members: "
          f"{np.nanmax(np.abs(ds['peak_abs_u'].values.reshape(n, -1)[ok] - res.peak_abs_u[ok])):.1e}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=10_000,
                        help="at least this many members (default 10000)")
    parser.add_argument("--t-final", type=float, default=2.0,
                        help="simulated seconds a member (default 2)")
    ARGS = parser.parse_args()
    main()

"""Command-line timings of issue 13, measured in one run on this machine.

Every number is the wall time of a fresh process (what a user waits for),
the median of ``--repeat`` runs, against ``python -c "import control"``
measured in the same run (the simulate and reproduce runs alternate, so
that both meet the same load):

* ``manipctl --help`` <= 0.2 x ``import control`` (lazy imports);
* the full ``manipctl reproduce`` (warm: the fast engine already compiled;
  PNG figures, its default) <= 5 x one block-engine ``manipctl simulate``
  of controller (a) for 10 s (the target is on wall time; the CPU-time
  ratio is printed too: on a shared, loaded machine wall times follow the
  load, CPU times much less).  ``reproduce --pdf`` and ``--engine block``
  are timed once each, for information;
* the first fast run in a new process after ``make setup`` pays no compile
  (``manipctl simulate --engine fast`` does not announce a compilation and
  takes about as long as a second one).

Usage::

    python benchmarks/cli_bench.py [--repeat 3] [--skip-reproduce] [--json FILE]

Exit status 0 when every target holds, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

PY = sys.executable
MANIPCTL = [PY, "-m", "manipctl"]


#: CPU seconds (user + sys, the process and its children) of the last
#: :func:`wall` call's runs, by command: on a shared machine the wall time
#: depends on the load, the CPU time much less, so both are reported.
CPU = {}


def _children_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def wall(cmd, repeat=1, env=None):
    """Median wall time (s) of `cmd` over `repeat` runs, and the last stderr.

    The median CPU time of the same runs is left in ``CPU[tuple(cmd)]``.
    """
    times, cpu, err = [], [], ""
    for _ in range(repeat):
        c0 = _children_cpu()
        t0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, env=env)
        times.append(time.perf_counter() - t0)
        cpu.append(_children_cpu() - c0)
        if p.returncode not in (0, 1):
            raise RuntimeError(f"{' '.join(cmd)} failed: {p.stderr[-500:]}")
        err = p.stderr
    CPU[tuple(cmd)] = statistics.median(cpu)
    return statistics.median(times), err


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-reproduce", action="store_true")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    rows, ok = {}, True

    t_control, _ = wall([PY, "-c", "import control"], args.repeat)
    t_help, _ = wall(MANIPCTL + ["--help"], args.repeat)
    rows["import control (s)"] = t_control
    rows["manipctl --help (s)"] = t_help
    rows["help / import control"] = t_help / t_control
    ok &= t_help <= 0.2 * t_control

    sim_cmd = MANIPCTL + ["simulate", "--t-final", "10"]
    tmp = tempfile.TemporaryDirectory()
    rep_cmd = MANIPCTL + ["reproduce", "--out", os.path.join(tmp.name, "out"),
                          "--no-progress"]
    if not args.skip_reproduce:
        wall(rep_cmd, 1)                    # warm the cache if it was cold
    # simulate and reproduce alternate, so that both meet the same load
    sims, reps = [], []
    for _ in range(args.repeat):
        sims.append((wall(sim_cmd, 1)[0], CPU[tuple(sim_cmd)]))
        if not args.skip_reproduce:
            reps.append((wall(rep_cmd, 1)[0], CPU[tuple(rep_cmd)]))
    t_sim = statistics.median(t for t, _ in sims)
    cpu_sim = statistics.median(c for _, c in sims)
    rows["manipctl simulate (a) 10 s, block (s)"] = t_sim
    rows["manipctl simulate (a) 10 s, block (CPU s)"] = cpu_sim

    # the first fast run in a fresh process, then a second one
    fast = MANIPCTL + ["simulate", "--engine", "fast", "--law",
                       "lyapunov", "--t-final", "10"]
    t_fast1, err1 = wall(fast, 1)
    t_fast2, _ = wall(fast, 1)
    compiled = "compiling the fast engine" in err1
    rows["first fast simulate (s)"] = t_fast1
    rows["second fast simulate (s)"] = t_fast2
    rows["first fast run compiled"] = compiled
    ok &= not compiled

    if not args.skip_reproduce:
        t_rep = statistics.median(t for t, _ in reps)
        cpu_rep = statistics.median(c for _, c in reps)
        t_pdf, _ = wall(rep_cmd + ["--pdf"], 1)
        cpu_pdf = CPU[tuple(rep_cmd + ["--pdf"])]
        t_block, _ = wall(rep_cmd + ["--engine", "block"], 1)
        cpu_block = CPU[tuple(rep_cmd + ["--engine", "block"])]
        rows["manipctl reproduce, warm (s)"] = t_rep
        rows["manipctl reproduce, warm (CPU s)"] = cpu_rep
        rows["manipctl reproduce --pdf, warm (s)"] = t_pdf
        rows["manipctl reproduce --pdf, warm (CPU s)"] = cpu_pdf
        rows["manipctl reproduce --engine block (s)"] = t_block
        rows["manipctl reproduce --engine block (CPU s)"] = cpu_block
        rows["reproduce / simulate (a)"] = t_rep / t_sim
        rows["reproduce / simulate (a), CPU time"] = cpu_rep / cpu_sim
        ok &= t_rep <= 5 * t_sim
    tmp.cleanup()

    width = max(len(k) for k in rows)
    for k, v in rows.items():
        text = f"{v:.3g}" if isinstance(v, float) else str(v)
        print(f"{k:<{width}}  {text}")
    print("targets: help <= 0.2 x import control; reproduce <= 5 x simulate "
          "(a); first fast run compiles nothing:",
          "met" if ok else "NOT met")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

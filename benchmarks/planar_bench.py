"""Benchmark: the planar n-link arm's generated kernels (issue 12).

Run from the repository root::

    python benchmarks/planar_bench.py            # n = 1..6, numba included
    python benchmarks/planar_bench.py --no-jit   # pure Python kernels only
    python benchmarks/planar_bench.py --n-max 8 --gen-n 8

It times

* generation for ``--gen-n`` links (default 6): *cold* -- a fresh process
  with an empty cache folder (sympy derivation, cse, code printing, atomic
  write) -- and *warm* -- a fresh process reading the file the cold run
  wrote -- each as the ``_derive.kernels(n)`` call alone (imports excluded);
* per n, one evaluation of ``mass``, ``coriolis``, ``gravity`` and
  ``acceleration``: through the :class:`~manipctl.model.planar.PlanarArm`
  methods (array out, what the control laws call), the raw Python kernels
  with preallocated outputs, and the numba-compiled kernels
  (``PlanarArm.jit_kernels``), in microseconds (minimum over repeats);
* per n (``--fast-n``, default 2 3 4 6), one 10 s simulation of law (a) on
  the fast engine (the compiled loop calling the same generated kernels,
  its first compile reported separately), and for n = 3 the ratio to a
  numpy + ``solve_ivp`` baseline written for the 3-link arm
  (:func:`baseline.run_planar_baseline`; target at most 0.05).

:func:`generation_times`, :func:`evaluation_table` and :func:`fast_table`
are importable, so ``benchmarks/run.py`` can print the same numbers.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import timeit

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

from manipctl.model import planar_arm  # noqa: E402

_CHILD = """
import json, sys, time
from manipctl.model import _derive
t = time.perf_counter()
_derive.kernels({n})
print(json.dumps(time.perf_counter() - t))
"""


def _child_time(n, cache):
    env = dict(os.environ, MANIPCTL_CACHE_DIR=cache)
    out = subprocess.run([sys.executable, "-c", _CHILD.format(n=n)], env=env,
                         cwd=ROOT, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def generation_times(n=6):
    """Cold and warm ``kernels(n)`` times in seconds, each in a fresh process.

    Parameters
    ----------
    n : int
        Number of links.

    Returns
    -------
    dict
        ``{"cold": seconds, "warm": seconds}``.
    """
    with tempfile.TemporaryDirectory(prefix="manipctl-bench-") as cache:
        cold = _child_time(n, cache)
        warm = _child_time(n, cache)
    return {"cold": cold, "warm": warm}


def _best_us(fn, number):
    return 1e6 * min(timeit.repeat(fn, number=number, repeat=5)) / number


def evaluation_table(ns=range(1, 7), jit=True, number=2000):
    """Per-call cost (microseconds) of the dynamics terms for each n.

    Parameters
    ----------
    ns : iterable of int
        Numbers of links.
    jit : bool
        Also time the numba-compiled kernels (skipped without numba).
    number : int
        Calls per timing repeat.

    Returns
    -------
    list of dict
        One row per n: ``{"n": n, "method": {...}, "kernel": {...},
        "jit": {...} or None}`` with keys mass, coriolis, gravity,
        acceleration.
    """
    try:
        import numba  # noqa: F401
    except ImportError:
        jit = False
    rows = []
    rng = np.random.default_rng(1)
    for n in ns:
        arm = planar_arm(n)
        q, dq, f = (rng.uniform(-1, 1, n) for _ in range(3))
        c = arm.constants()
        ct = tuple(c.tolist())
        k = arm.kernels
        mat, vec = np.empty((n, n)), np.empty(n)
        ql, dql = q.tolist(), dq.tolist()
        row = {"n": n}
        row["method"] = {
            "mass": _best_us(lambda: arm.mass(q), number),
            "coriolis": _best_us(lambda: arm.coriolis(q, dq), number),
            "gravity": _best_us(lambda: arm.gravity(q), number),
            "acceleration": _best_us(lambda: arm.acceleration(q, dq, f), number),
        }
        row["kernel"] = {
            "mass": _best_us(lambda: k.mass_k(ct, ql, mat), number),
            "coriolis": _best_us(lambda: k.coriolis_k(ct, ql, dql, mat), number),
            "gravity": _best_us(lambda: k.gravity_k(ct, ql, vec), number),
            "acceleration": _best_us(
                lambda: k.acceleration_k(ct, ql, dql, f, vec), number),
        }
        if jit:
            j = arm.jit_kernels(cache=True)
            j.mass_k(c, q, mat)
            j.coriolis_k(c, q, dq, mat)
            j.gravity_k(c, q, vec)
            j.acceleration_k(c, q, dq, f, vec)   # compile outside the timing
            row["jit"] = {
                "mass": _best_us(lambda: j.mass_k(c, q, mat), number),
                "coriolis": _best_us(lambda: j.coriolis_k(c, q, dq, mat), number),
                "gravity": _best_us(lambda: j.gravity_k(c, q, vec), number),
                "acceleration": _best_us(
                    lambda: j.acceleration_k(c, q, dq, f, vec), number),
            }
        else:
            row["jit"] = None
        rows.append(row)
    return rows


def _best_s(fn, repeats):
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def fast_table(ns=(2, 3, 4, 6), repeats=10, baseline_repeats=3):
    """Fast-engine cost of a 10 s run of law (a) per number of links.

    Parameters
    ----------
    ns : iterable of int
        Numbers of links.
    repeats : int
        Timed repeats of each fast run (minimum kept).
    baseline_repeats : int
        Timed repeats of the 3-link baseline.

    Returns
    -------
    list of dict
        ``{"n", "compile_s" (first run, CPU seconds: compile or cache
        load), "fast_ms", "nfev", "baseline_ms", "ratio", "dx"}``; the
        baseline entries are set for n = 3 only.
    """
    import manipctl as mc
    from baseline import run_planar_baseline
    rows = []
    for n in ns:
        arm = planar_arm(n)
        c0 = time.process_time()
        mc.simulate("inverse-dynamics", arm=arm, engine="fast", t_final=0.05)
        compile_s = time.process_time() - c0
        res = mc.simulate("inverse-dynamics", arm=arm, engine="fast")
        fast_s = _best_s(lambda: mc.simulate("inverse-dynamics", arm=arm,
                                             engine="fast"), repeats)
        row = {"n": n, "compile_s": compile_s, "fast_ms": 1e3 * fast_s,
               "nfev": res.nfev, "baseline_ms": None, "ratio": None,
               "dx": None}
        if n == 3:
            tb = _best_s(lambda: run_planar_baseline(3), baseline_repeats)
            _, xb, _ = run_planar_baseline(3)
            x = np.vstack([res.q, res.dq, res.controller_states])
            row.update(baseline_ms=1e3 * tb, ratio=fast_s / tb,
                       dx=float(np.max(np.abs(x - xb))))
        rows.append(row)
    return rows


def main(argv=None):
    """Print the generation times and the per-n evaluation table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n-max", type=int, default=6)
    parser.add_argument("--gen-n", type=int, default=6)
    parser.add_argument("--no-jit", action="store_true")
    parser.add_argument("--fast-n", type=int, nargs="*", default=[2, 3, 4, 6],
                        help="links of the fast-engine runs (default 2 3 4 "
                        "6; none: skip)")
    parser.add_argument("--no-eval", action="store_true",
                        help="skip the per-term evaluation table")
    args = parser.parse_args(argv)

    gen = generation_times(args.gen_n)
    print(f"generation n={args.gen_n}: cold {gen['cold']:.2f} s "
          f"(derivation + cse + write), warm {1e3 * gen['warm']:.1f} ms "
          "(read from the disk cache)")
    if args.fast_n:
        print("fast engine, law (a), 10 s, eq. 22 extended, from rest "
              "(ms: minimum over repeats)")
        print(f"{'n':>3} {'first run cpu s':>16} {'fast ms':>9} {'nfev':>6} "
              f"{'baseline ms':>12} {'ratio':>7}  {'dx':>8}")
        for row in fast_table(args.fast_n):
            extra = (f"{row['baseline_ms']:12.1f} {row['ratio']:7.4f}  "
                     f"{row['dx']:8.1e}" if row["ratio"] is not None else "")
            print(f"{row['n']:3d} {row['compile_s']:16.1f} "
                  f"{row['fast_ms']:9.3f} {row['nfev']:6d} {extra}")
            if row["ratio"] is not None:
                verdict = "ok" if row["ratio"] <= 0.05 else "ABOVE TARGET"
                print(f"    n = 3: fast / numpy + solve_ivp baseline = "
                      f"{row['ratio']:.4f} (target <= 0.05) {verdict}")
    if args.no_eval:
        return 0
    rows = evaluation_table(range(1, args.n_max + 1), jit=not args.no_jit)
    terms = ("mass", "coriolis", "gravity", "acceleration")
    header = "  n  " + "  ".join(f"{'py ' + t[:5]:>9}" for t in terms)
    header += "  " + "  ".join(f"{'kern ' + t[:5]:>10}" for t in terms)
    if not args.no_jit and rows[0]["jit"] is not None:
        header += "  " + "  ".join(f"{'jit ' + t[:5]:>9}" for t in terms)
    print("one evaluation, microseconds (py: PlanarArm method; kern: Python "
          "kernel, preallocated; jit: numba kernel)")
    print(header)
    for row in rows:
        line = f"{row['n']:3d}  " + "  ".join(
            f"{row['method'][t]:9.2f}" for t in terms)
        line += "  " + "  ".join(f"{row['kernel'][t]:10.2f}" for t in terms)
        if row["jit"] is not None:
            line += "  " + "  ".join(f"{row['jit'][t]:9.3f}" for t in terms)
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())

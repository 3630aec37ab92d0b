"""Cold and warm compile time of a user's law on the fast engine.

Run from the repository root (``benchmarks/run.py`` prints the same rows)::

    python benchmarks/compile_time.py

A user's law (PID plus gravity compensation, the contract example of
``run.py``) is written to a file in a fresh private cache folder
(``MANIPCTL_CACHE_DIR``, so the cache is empty and nothing else on the
machine is touched) and run as ``FILE.py:NAME``, each time in a new Python
process, so that nothing compiled stays in memory between them:

* **first ever**: the first ``simulate(law, engine='fast')`` with the cache
  empty: numba compiles the integrator (once per installation, what ``make
  setup``'s warm-up does ahead of time) and the law, both written to the
  disk cache;
* **new law**: a second law (another file, other gains and name, so a
  module of its own) in a new process: the integrator is loaded from the
  disk cache and only the law compiles -- what a user's new law costs;
* **warm**: the first law again in a third process, everything loaded
  from the disk cache.

Each time is the ``simulate`` call alone: the interpreter's start-up,
``import manipctl`` with its public API, the import of numba and numba's
start-up (its JIT's first use, timed on a trivial cached function: paid
once per process by any numba program, whatever the law) are printed
apart.  In
the first process the same law's 10 s run on the block engine is timed
too: a compile time divided by the block engine's time per right-hand-side
evaluation is its cost in block evaluations, the constants of
``engine='auto'`` (:data:`manipctl.sim.engine.COMPILE_COST_RHS_EVALS`, the
law alone, and ``SWEEP_COMPILE_COST_RHS_EVALS``) (both times scale alike
with the machine's load, their ratio much less).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap

from manipctl.sim.engine import (COMPILE_COST_RHS_EVALS,
                                 INTEGRATOR_COMPILE_COST_RHS_EVALS,
                                 SWEEP_COMPILE_COST_RHS_EVALS)

LAW_FILE = textwrap.dedent('''
    import manipctl as mc


    @mc.control_law(name="user-pid-gravity-file",
                    gains={"kp": 100.0, "kd": 20.0, "ki": 5.0}, states=("z",))
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        """PID plus gravity compensation."""
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) + k.ki * xc


    @law.rate
    def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return qd - q
''')

CHILD = textwrap.dedent('''
    import json, sys, time
    t0 = time.perf_counter()
    import manipctl as mc
    from manipctl.sim import batch
    mc.simulate  # the public API's modules (python-control), loaded lazily
    t1 = time.perf_counter()
    import manipctl.sim.fast  # numba
    t2 = time.perf_counter()
    # numba's start-up: the first call of any compiled function in a
    # process (a trivial one, cached beside this script) starts numba's JIT
    import nbstart
    nbstart.one(1.0)
    t3 = time.perf_counter()
    law = sys.argv[1]
    mc.simulate(law, engine="fast", t_final=0.05)
    t4 = time.perf_counter()
    out = {"import": t1 - t0, "numba": t2 - t1, "start": t3 - t2,
           "fast": t4 - t3}
    if sys.argv[2] == "cold":
        batch.sweep(law, gains={"kp": [90.0, 110.0]}, t_final=0.05,
                    progress=False)
        out["sweep"] = time.perf_counter() - t4
        best = None
        for _ in range(3):
            t5 = time.perf_counter()
            res = mc.simulate(law, t_final=10.0)
            dt = time.perf_counter() - t5
            best = dt if best is None else min(best, dt)
        out["block"] = best
        out["block_nfev"] = int(res.nfev)
    print(json.dumps(out))
''')


NBSTART = """from numba import njit


@njit(cache=True)
def one(x):
    return x + 1.0
"""


def _child(law, phase, env):
    proc = subprocess.run([sys.executable, "-c", CHILD, law, phase],
                          env=env, capture_output=True, text=True,
                          check=False, cwd=env["BENCH_DIR"])
    if proc.returncode:
        raise RuntimeError(f"{phase} run failed: {proc.stderr.strip()[-500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compile_times():
    """First-ever, new-law and warm first-run time of a user law, in fresh processes.

    Returns
    -------
    dict
        ``cold`` (s, the first fast ``simulate`` call with the cache empty:
        integrator and law), ``new_law`` (s, another law's first call, the
        integrator cached), ``warm`` (s, the first law again),
        ``sweep`` (s, the sweep kernel's compile after the cold run),
        ``import`` (s, ``import manipctl`` and its API, warm process),
        ``numba`` (s, the import of numba, warm process), ``start`` (s,
        numba's start-up in that process: the first call of a trivial
        cached function),
        ``block_per_eval`` (s per right-hand-side evaluation of the block
        engine on the same law), ``cost_rhs_evals`` (new_law / that),
        ``cold_cost_rhs_evals`` (cold / that) and ``sweep_cost_rhs_evals``
        (new_law and sweep / that).
    """
    with tempfile.TemporaryDirectory(prefix="manipctl-bench-") as tmp:
        env = dict(os.environ, MANIPCTL_CACHE_DIR=os.path.join(tmp, "cache"),
                   BENCH_DIR=tmp,
                   PYTHONPATH=os.pathsep.join(
                       [tmp, os.getcwd(), os.environ.get("PYTHONPATH", "")]))
        with open(os.path.join(tmp, "nbstart.py"), "w") as fh:
            fh.write(NBSTART)
        laws = []
        for i, (name, kp) in enumerate((("user-pid-gravity-file", 100.0),
                                        ("user-pid-gravity-other", 80.0))):
            path = os.path.join(tmp, f"user_law_{i}.py")
            with open(path, "w") as fh:
                fh.write(LAW_FILE.replace("user-pid-gravity-file", name)
                         .replace('"kp": 100.0', f'"kp": {kp}'))
            laws.append(f"{path}:law")
        cold = _child(laws[0], "cold", env)
        new = _child(laws[1], "new", env)
        warm = _child(laws[0], "warm", env)
    per_eval = cold["block"] / cold["block_nfev"]
    return {"cold": cold["fast"], "new_law": new["fast"], "warm": warm["fast"],
            "sweep": cold["sweep"], "import": warm["import"],
            "numba": warm["numba"], "start": warm["start"],
            "block_per_eval": per_eval,
            "cost_rhs_evals": new["fast"] / per_eval,
            "cold_cost_rhs_evals": cold["fast"] / per_eval,
            "sweep_cost_rhs_evals": (new["fast"] + cold["sweep"]) / per_eval}


def report(times):
    """The benchmark's lines for `times` (:func:`compile_times`).

    Returns
    -------
    list of str
    """
    verdict = {True: "met", False: "NOT met"}
    return [
        f"user law compile (fresh processes, private cache): a new law "
        f"{times['new_law']:.2f} s (integrator cached; target <= 3 s: "
        f"{verdict[times['new_law'] <= 3.0]}), warm {times['warm']:.2f} s "
        f"(target <= 0.3 s: {verdict[times['warm'] <= 0.3]}); first ever "
        f"(empty cache: integrator and law) {times['cold']:.1f} s; sweep "
        f"kernel +{times['sweep']:.1f} s cold; apart: import manipctl "
        f"{times['import']:.2f} s, import numba {times['numba']:.2f} s, "
        f"numba's start-up {times['start']:.2f} s (once per process)",
        f"block engine {1e6 * times['block_per_eval']:.0f} us per "
        f"right-hand-side evaluation: a new law's compile costs "
        f"{times['cost_rhs_evals']:.3g} block evaluations (first ever "
        f"{times['cold_cost_rhs_evals']:.3g}), with the sweep kernel "
        f"{times['sweep_cost_rhs_evals']:.3g} (engine='auto' assumes "
        f"{COMPILE_COST_RHS_EVALS:.3g} for a law, "
        f"{INTEGRATOR_COMPILE_COST_RHS_EVALS:.3g} more for the integrator, "
        f"{SWEEP_COMPILE_COST_RHS_EVALS:.3g} for a sweep kernel)",
    ]


if __name__ == "__main__":
    for line in report(compile_times()):
        print(line)

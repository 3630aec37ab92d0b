"""Cold and warm compile time of a user's law on the fast engine.

Run from the repository root (``benchmarks/run.py`` prints the same rows)::

    python benchmarks/compile_time.py

A user's law (PID plus gravity compensation, the contract example of
``run.py``) is written to a file in a fresh private cache folder
(``MANIPCTL_CACHE_DIR``, so the cache is empty and nothing else on the
machine is touched) and run as ``FILE.py:NAME``, each time in a new Python
process, so that nothing compiled stays in memory between them:

* **cold**: the first ``simulate(law, engine='fast')`` with the cache
  empty: the law's rewrite, numba's compile of the law and the integrator,
  written to the disk cache;
* **warm**: the same call in a second process, loading the machine code
  from the disk cache.

Each time is the ``simulate`` call alone (the interpreter's start-up and
``import manipctl`` are printed apart).  In the cold process the same
law's 10 s run on the block engine is timed too: the compile time divided
by the block engine's time per right-hand-side evaluation is the compile
cost in block evaluations, the constant
:data:`manipctl.sim.engine.COMPILE_COST_RHS_EVALS` of ``engine='auto'``
(with the sweep kernel's: ``SWEEP_COMPILE_COST_RHS_EVALS``)
(both times scale alike with the machine's load, their ratio much less).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap

from manipctl.sim.engine import (COMPILE_COST_RHS_EVALS,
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
    t1 = time.perf_counter()
    law = sys.argv[1]
    mc.simulate(law, engine="fast", t_final=0.05)
    t2 = time.perf_counter()
    out = {"import": t1 - t0, "fast": t2 - t1}
    if sys.argv[2] == "cold":
        batch.sweep(law, gains={"kp": [90.0, 110.0]}, t_final=0.05,
                    progress=False)
        out["sweep"] = time.perf_counter() - t2
        best = None
        for _ in range(3):
            t3 = time.perf_counter()
            res = mc.simulate(law, t_final=10.0)
            dt = time.perf_counter() - t3
            best = dt if best is None else min(best, dt)
        out["block"] = best
        out["block_nfev"] = int(res.nfev)
    print(json.dumps(out))
''')


def _child(law, phase, env):
    proc = subprocess.run([sys.executable, "-c", CHILD, law, phase],
                          env=env, capture_output=True, text=True,
                          check=False)
    if proc.returncode:
        raise RuntimeError(f"{phase} run failed: {proc.stderr.strip()[-500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def compile_times():
    """Cold and warm first-run time of a user law, in fresh processes.

    Returns
    -------
    dict
        ``cold``, ``warm`` (s, the first fast ``simulate`` call),
        ``sweep`` (s, the sweep kernel's compile after it, cold),
        ``import`` (s, ``import manipctl`` in the warm process),
        ``block_per_eval`` (s per right-hand-side evaluation of the block
        engine on the same law), ``cost_rhs_evals`` (cold / that) and
        ``sweep_cost_rhs_evals`` (cold and sweep / that).
    """
    with tempfile.TemporaryDirectory(prefix="manipctl-bench-") as tmp:
        env = dict(os.environ, MANIPCTL_CACHE_DIR=os.path.join(tmp, "cache"))
        path = os.path.join(tmp, "user_law.py")
        with open(path, "w") as fh:
            fh.write(LAW_FILE)
        law = f"{path}:law"
        cold = _child(law, "cold", env)
        warm = _child(law, "warm", env)
    per_eval = cold["block"] / cold["block_nfev"]
    return {"cold": cold["fast"], "warm": warm["fast"],
            "sweep": cold["sweep"], "import": warm["import"],
            "block_per_eval": per_eval,
            "cost_rhs_evals": cold["fast"] / per_eval,
            "sweep_cost_rhs_evals": (cold["fast"] + cold["sweep"]) / per_eval}


def report(times):
    """The benchmark's lines for `times` (:func:`compile_times`).

    Returns
    -------
    list of str
    """
    verdict = {True: "met", False: "NOT met"}
    return [
        f"user law compile (fresh process, empty private cache): cold "
        f"{times['cold']:.1f} s (target <= 3 s: "
        f"{verdict[times['cold'] <= 3.0]}), warm {times['warm']:.2f} s "
        f"(target <= 0.3 s: {verdict[times['warm'] <= 0.3]}); sweep kernel "
        f"+{times['sweep']:.1f} s cold; import manipctl {times['import']:.2f} s",
        f"block engine {1e6 * times['block_per_eval']:.0f} us per "
        f"right-hand-side evaluation: the cold compile costs "
        f"{times['cost_rhs_evals']:.3g} block evaluations, with the sweep "
        f"kernel {times['sweep_cost_rhs_evals']:.3g} (engine='auto' assumes "
        f"{COMPILE_COST_RHS_EVALS:.3g} and {SWEEP_COMPILE_COST_RHS_EVALS:.3g})",
    ]


if __name__ == "__main__":
    for line in report(compile_times()):
        print(line)

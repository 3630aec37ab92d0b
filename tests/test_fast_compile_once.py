"""The integrator compiles once; a new law compiles only its own code (issue 23).

The fast engine's loop (:func:`manipctl.sim.fast._codegen.loop`) takes the
law as a compiled first-class function: these tests read numba's own
records (a dispatcher's compiled signatures, its cache hits and misses),
never a clock.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import manipctl as mc
from manipctl.laws.base import evaluate
from manipctl.sim import fast
from manipctl.sim.fast import _codegen

needs_numba = pytest.mark.skipif(not fast.HAVE_NUMBA,
                                 reason="numba's dispatchers")


def _pid(name, kp):
    @mc.control_law(name=name, gains={"kp": kp, "kd": 20.0, "ki": 5.0},
                    states=("z",))
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) \
            + k.ki * xc

    @law.rate
    def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return qd - q

    return law


@needs_numba
def test_a_new_law_reuses_the_compiled_loop():
    # two laws of this process: one loop dispatcher, compiled for one
    # signature (the law's function type), each law its own _law_eval
    a = _pid("compile-once-a", 100.0)
    b = _pid("compile-once-b", 80.0)
    ra = mc.simulate(a, engine="fast", t_final=0.2)
    ma = _codegen.kernels(a)
    before = list(ma._run.dispatcher.signatures)
    rb = mc.simulate(b, engine="fast", t_final=0.2)
    mb = _codegen.kernels(b)
    assert mb._run.dispatcher is ma._run.dispatcher
    assert mb._probe.dispatcher is ma._probe.dispatcher
    assert list(mb._run.dispatcher.signatures) == before
    # the loop's signature types the law as a function, not as law a's
    # own dispatcher (which numba would compile again for every law)
    assert all(str(sig[0]).startswith("FunctionType") for sig in before)
    assert len(ma._law_eval.signatures) == len(mb._law_eval.signatures) == 1
    assert ma._law_eval is not mb._law_eval
    # and each run is its own law's: kp 100 vs 80 differ
    assert np.max(np.abs(ra.u - rb.u)) > 1e-3


@needs_numba
@pytest.mark.parametrize("law", ["inverse-dynamics", "lyapunov",
                                 "slotine-li-adaptive"])
def test_torque_through_the_pointer_is_the_laws_own(law):
    # the loop hands the law its arguments through a function pointer in
    # its own order (t, qd, dqd, ddqd, q, dq, xc): at the engine's own
    # states, the torque it reports is the law's, evaluated in Python, to
    # round-off (the compiled and the Python law do the same operations;
    # 1e-12 relative covers a different summation order of numba's sums)
    res = mc.simulate(law, engine="fast", t_final=0.3)
    law = mc.get_law(law)
    sc = mc.make_scenario(law, t_final=0.3)
    n = 2
    k = law.gains_tuple(sc.gains)
    for j in (0, res.t.size // 2, res.t.size - 1):
        qd, dqd, ddqd = sc.reference.evaluate(res.t[j])
        x = np.concatenate([res.q[:, j], res.dq[:, j],
                            res.controller_states[:, j]])
        signals = (qd, dqd, ddqd, x[:n], x[n:2 * n])
        tau = evaluate(law, "torque", res.t[j], x[2 * n:], signals, k,
                       sc.model, n)
        np.testing.assert_allclose(res.u[:, j], tau, rtol=1e-12,
                                   atol=1e-12 * np.max(np.abs(tau)))


LAW_FILE = '''
import manipctl as mc


@mc.control_law(name="{name}", gains={{"kp": {kp}, "kd": 20.0}})
def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)
'''

CHILD = textwrap.dedent('''
    import json, sys
    import manipctl as mc
    from manipctl.laws.registry import load_law
    from manipctl.sim.fast import _codegen
    law = load_law(sys.argv[1])
    res = mc.simulate(law, engine="fast", t_final=0.1)
    k = _codegen.kernels(law)
    stats = {name: getattr(k, name).stats for name in ("_probe", "_run")}
    stats["_law_eval"] = k._law_eval.stats
    print(json.dumps({name: [sum(s.cache_hits.values()),
                             sum(s.cache_misses.values())]
                      for name, s in stats.items()}
                     | {"loop": k._LOOP.__name__, "cached": k._CACHE,
                        "q": res.q[:, -1].tolist()}))
''')


@needs_numba
@pytest.mark.slow   # the loop compiles cold once, in a fresh process
def test_a_new_law_in_a_new_process_loads_the_loop_from_disk(tmp_path):
    env = dict(os.environ, MANIPCTL_CACHE_DIR=str(tmp_path / "cache"))
    outs = []
    for i, kp in enumerate((100.0, 70.0)):
        path = tmp_path / f"user_law_{i}.py"
        path.write_text(LAW_FILE.format(name=f"user-law-{i}", kp=kp))
        proc = subprocess.run([sys.executable, "-c", CHILD, f"{path}:law"],
                              env=env, capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        outs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    first, second = outs
    assert first["cached"] and second["cached"]
    assert first["loop"] == second["loop"]          # one loop module
    # [hits, misses]: the first process compiles the loop and its law ...
    assert first["_run"] == [0, 1] and first["_probe"] == [0, 1]
    assert first["_law_eval"] == [0, 1]
    # ... the second, a law never seen, compiles only that law
    assert second["_run"] == [1, 0] and second["_probe"] == [1, 0]
    assert second["_law_eval"] == [0, 1]
    assert first["q"] != second["q"]                 # kp 100 vs 70

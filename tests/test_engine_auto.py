"""``engine='auto'``: one rule (:func:`manipctl.sim.engine.choose_engine`).

The rule is tested on its inputs (the cache state given, or the cold check
answered) without compiling; the slow tests compile a small user law once in
a private cache (``MANIPCTL_CACHE_DIR``) and check that the same run then
goes to the fast engine, in this process and in a fresh one.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import pytest

import manipctl as mc
from manipctl.grid.config import parse_config
from manipctl.grid.plan import make_plan
from manipctl.model.reference import Sinusoid
from manipctl.sim import engine as eng
from manipctl.sim import fast
from manipctl.sim.fast import _codegen

pytestmark = pytest.mark.skipif(not fast.HAVE_NUMBA,
                                reason="the choice needs numba to pick fast")

LAW_FILE = textwrap.dedent('''
    import manipctl as mc


    @mc.control_law(name="auto-pd", gains={"kp": 30.0, "kd": 10.0})
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)
''')


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """An empty private cache folder, and a user law in a file."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(cache))
    path = tmp_path / "auto_law.py"
    path.write_text(LAW_FILE)
    return f"{path}:law"


def test_cold_short_run_picks_block_and_names_the_compile():
    sc = mc.make_scenario("lyapunov", t_final=1.0)
    engine, reason = eng.choose_engine(sc, warm=False)
    assert engine == "block"
    assert "compiling law 'lyapunov' and the integrator" in reason
    everything = eng.compile_cost({"law", "loop"})
    assert f"{everything:.3g}" in reason
    assert "\n" not in reason


def test_warm_code_picks_fast_whatever_the_work():
    sc = mc.make_scenario("lyapunov", t_final=0.01)
    choice = eng.choose_engine(sc, warm="in the disk cache")
    assert choice.engine == "fast"
    assert "compiled already (in the disk cache)" in choice.reason


def test_large_batch_picks_fast_even_cold():
    sc = mc.make_scenario("lyapunov", t_final=1.0)
    one = eng.predicted_rhs_evals(sc)
    cost = eng.compile_cost({"law", "loop"})      # nothing compiled yet
    runs = int(cost / one) + 1                       # just over the cost
    engine, reason = eng.choose_engine(sc, runs=runs, warm=False)
    assert engine == "fast" and f"{runs} runs need" in reason
    # one run fewer than that does not pay for the compile
    assert eng.choose_engine(sc, runs=runs - 1, warm=False).engine == "block"
    # a sweep compiles its batch kernel (the whole loop, run in parallel):
    # it needs more runs to pay
    sweep = eng.compile_cost({"law", "loop"}, sweep=True)
    assert sweep > cost
    assert eng.choose_engine(sc, runs=runs, sweep=True,
                             warm=False).engine == "block"
    runs = int(sweep / one) + 1
    assert eng.choose_engine(sc, runs=runs, sweep=True,
                             warm=False).engine == "fast"


def test_threshold_is_the_compile_cost_in_one_long_run():
    # the prediction is linear in t_final: the break-even t_final is
    # cost / (evaluations per second at the scenario's tolerance)
    sc = mc.make_scenario("inverse-dynamics", t_final=1.0)
    per_second = eng.predicted_rhs_evals(sc)
    t_even = eng.compile_cost({"law", "loop"}) / per_second
    for factor, expect in ((0.9, "block"), (1.1, "fast")):
        long = mc.make_scenario("inverse-dynamics", t_final=factor * t_even)
        assert eng.choose_engine(long, warm=False).engine == expect


@pytest.mark.parametrize("law,gains", [("inverse-dynamics", None),
                                       ("lyapunov", None)])
@pytest.mark.parametrize("rtol,atol", [(1e-8, 1e-10), (1e-6, 1e-8),
                                       (1e-3, 1e-6)])
def test_prediction_errs_low_against_real_runs(law, gains, rtol, atol):
    # the evaluations the block engine really spends on the paper's run:
    # the prediction is a lower bound (a compile is never bought for work
    # that is not there) and within 2.5 x (RK45's fifth-root step law holds
    # to that over five decades of tolerance; counted on this machine:
    # law (a) 1.16-1.76 x, law (b) 1.3-2.1 x at t_final = 2 s)
    res = mc.simulate(law, gains, t_final=2.0, rtol=rtol, atol=atol)
    pred = eng.predicted_rhs_evals(res.scenario)
    assert pred <= res.nfev <= 2.5 * pred, (pred, res.nfev)


def test_prediction_of_a_sampled_run():
    # the exact discontinuous law samples every 1 ms: one restart of the
    # integrator per sample, at least RHS_EVALS_PER_SAMPLE evaluations each
    res = mc.simulate("discontinuous", t_final=0.5)
    assert res.engine == "block-sampled"
    pred = eng.predicted_rhs_evals(res.scenario)
    assert pred == pytest.approx(eng.RHS_EVALS_PER_SAMPLE * 500)
    assert pred <= res.nfev <= 1.5 * pred


class ShiftedSinusoid(Sinusoid):
    """A subclass: it may override evaluate, so the compiled engine refuses."""


def test_unsupported_scenario_picks_block_with_its_reason():
    sc = mc.make_scenario("lyapunov", t_final=0.5,
                          reference=ShiftedSinusoid())
    why = fast.unsupported(sc)
    assert why and "ShiftedSinusoid" in why
    # whatever the cache state or the work: the fast engine cannot run it
    for warm, runs in ((False, 1), ("in memory", 10**6)):
        assert eng.choose_engine(sc, runs=runs, warm=warm) == ("block", why)
    res = mc.simulate("lyapunov", t_final=0.5, reference=ShiftedSinusoid(),
                      engine="auto")
    assert res.engine == "block" and res.engine_reason == why


def test_block_only_law_and_other_method_pick_block():
    import control as ct
    sys_ = mc.get_law("inverse-dynamics").system()
    sc = mc.make_scenario(sys_, t_final=0.1)
    engine, reason = eng.choose_engine(sc, runs=10**6, warm="in memory")
    assert engine == "block" and "hand-written python-control" in reason
    assert isinstance(sys_, ct.NonlinearIOSystem)
    sc = mc.make_scenario("lyapunov", t_final=100.0, method="LSODA")
    engine, reason = eng.choose_engine(sc, runs=100, warm="in memory")
    assert engine == "block" and "method='LSODA'" in reason


def test_cold_check_is_asked_of_the_cache(monkeypatch):
    # without `warm`, the rule asks the law's compiled module what of its
    # entry points is compiled (cold_parts): the answer decides a short run
    # and, cold, what its compile costs
    sc = mc.make_scenario("lyapunov", t_final=0.5)
    asked = []

    def cold(module, names):
        asked.append(tuple(names))
        return answer

    monkeypatch.setattr(_codegen, "cold_parts", cold)
    answer = {"law", "loop"}
    engine, reason = eng.choose_engine(sc)
    assert engine == "block" and \
        f"{eng.compile_cost(answer):.3g} block-engine" in reason
    answer = set()
    assert eng.choose_engine(sc).engine == "fast"
    assert eng.choose_engine(sc, runs=10, sweep=True).engine == "fast"
    assert asked == [("_probe", "_run")] * 2 + [("_probe", "_sweep_kernel")]
    # the integrator compiled (after make setup), a new law alone: it
    # costs the law's compile only
    answer = {"law"}
    cost = eng.compile_cost(answer)
    assert cost == eng.COMPILE_COST_RHS_EVALS < eng.compile_cost(
        {"law", "loop"})
    runs = int(cost / eng.predicted_rhs_evals(sc)) + 1
    engine, reason = eng.choose_engine(sc, runs=runs)
    assert engine == "fast" and "compiling law 'lyapunov' costs" in reason


def test_same_inputs_same_choice_and_no_clock(private_cache, monkeypatch):
    sc = mc.make_scenario(private_cache, t_final=2.0)
    first = eng.choose_engine(sc)
    # the rule reads no clock and no load: with every clock broken it
    # answers, and the same as before (twice)
    def broken():
        raise AssertionError("choose_engine read a clock")
    # (undone alone: the fixture's private cache folder stays)
    with monkeypatch.context() as clocks:
        for name in ("perf_counter", "monotonic", "time", "process_time"):
            clocks.setattr(time, name, broken)
        clocks.setattr(os, "getloadavg", broken, raising=False)
        again = [eng.choose_engine(sc) for _ in range(2)]
    assert again == [first, first]
    assert first.engine == "block"   # nothing compiled in the empty cache
    # an equal scenario built afresh: the same choice
    assert eng.choose_engine(mc.make_scenario(private_cache,
                                              t_final=2.0)) == first


def test_simulate_auto_records_the_choice(tmp_path):
    # the choice as it stands before the run (after it, code loaded from
    # the disk cache is in memory, and the reason says so)
    expect = eng.choose_engine(mc.make_scenario("lyapunov", t_final=0.5))
    res = mc.simulate("lyapunov", t_final=0.5, engine="auto")
    assert (res.engine, res.engine_reason) == tuple(expect)
    # the reason is kept with a saved result
    loaded = mc.load_result(res.save(tmp_path / "r.npz"))
    assert loaded.engine_reason == res.engine_reason != ""
    # asked for by name: no reason to give
    assert mc.simulate("lyapunov", t_final=0.1).engine_reason == ""


def test_simulate_refuses_unknown_engine():
    with pytest.raises(ValueError, match="block, fast, auto"):
        mc.simulate("lyapunov", t_final=0.1, engine="quick")


def test_sweep_auto_is_the_same_rule(private_cache, monkeypatch):
    grid = {"law": private_cache, "fixed": {"t_final": 0.5},
            "grid": {"kp": [20.0, 30.0], "kd": [5.0, 10.0]}}
    cfg = parse_config(grid)
    plan = make_plan(cfg)
    sc = mc.make_scenario(private_cache, t_final=0.5)
    expect = eng.choose_engine(sc, runs=cfg.size, sweep=True)
    assert expect.engine == "block" and "4 runs need" in expect.reason
    assert (plan.engine, plan.engine_reason) == tuple(expect)
    # the grid reads the rule's constant: a different compile cost changes
    # its reason as it changes simulate's
    # (the law is new to the empty cache: its compile is counted; the
    # integrator's may be warm in this process, so it is set to nothing)
    monkeypatch.setattr(eng, "COMPILE_COST_RHS_EVALS", 123_000)
    monkeypatch.setattr(eng, "SWEEP_COMPILE_COST_RHS_EVALS", 0)
    plan = make_plan(cfg)
    assert "1.23e+05 block-engine evaluations" in plan.engine_reason
    assert plan.engine_reason == eng.choose_engine(sc, runs=4,
                                                   sweep=True).reason


def test_cli_prints_the_choice_on_stderr(tmp_path):
    env = dict(os.environ, MANIPCTL_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.run(
        [sys.executable, "-m", "manipctl", "simulate", "--controller",
         "lyapunov", "--t-final", "0.5", "--engine", "auto"],
        capture_output=True, text=True, env=env, check=False)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "engine auto" in ln]
    assert len(lines) == 1
    assert lines[0].startswith("manipctl: engine auto -> block: compiling "
                               "law 'lyapunov'")
    assert "engine block" in proc.stdout


# -- with a real compile (tens of seconds on a loaded 2-core machine) ----------

@pytest.mark.slow
def test_same_run_after_a_warm_compile_picks_fast(private_cache, tmp_path,
                                                  seed_loop):
    # the integrator (law independent) compiled already, as after make
    # setup: what compiles here is the user's law alone
    seed_loop(tmp_path / "cache")
    sc = mc.make_scenario(private_cache, t_final=0.5)
    engine, reason = eng.choose_engine(sc)
    assert engine == "block"                  # cold: the law never compiled
    # ... and only the law (the seeded integrator is found warm)
    assert reason.startswith("compiling law 'auto-pd' for the fast engine")
    mc.simulate(private_cache, t_final=0.05, engine="fast")   # compiles
    engine, reason = eng.choose_engine(sc)
    assert engine == "fast" and "compiled already (in memory)" in reason
    res = mc.simulate(private_cache, t_final=0.5, engine="auto")
    assert res.engine == "fast" and res.engine_reason == reason
    # a fresh process finds it in the disk cache, and says so
    code = ("import manipctl as mc; r = mc.simulate(%r, t_final=0.5, "
            "engine='auto'); print(r.engine); print(r.engine_reason)"
            % private_cache)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True,
                          text=True, env=dict(os.environ), check=False)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.splitlines()
    assert out[-2] == "fast" and "(in the disk cache)" in out[-1]
    assert "compiling the fast engine" not in proc.stderr

"""The compiled engine agrees with the block diagram (not timed)."""

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import manipctl as mc
from manipctl.sim import fast
from manipctl.sim.fast import _codegen, _kernels, _numba_compat
from manipctl.model.reference import QuinticMove, Reference, SetPoint, Sinusoid

SimulationError = mc.SimulationError
TIGHT = dict(rtol=1e-11, atol=1e-12)


def states(res):
    return np.vstack([res.q, res.dq, res.controller_states])


def assert_same(a, b, tol=1e-8):
    assert a.t.shape == b.t.shape
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-12)
    assert np.max(np.abs(states(a) - states(b))) < tol
    assert np.max(np.abs(a.u - b.u)) < 100 * tol
    assert a.diverged == b.diverged
    # the reference as the compiled loop saw it = the reference's own values
    np.testing.assert_allclose(b.qd, a.qd, rtol=0, atol=tol)
    np.testing.assert_allclose(b.dqd, a.dqd, rtol=0, atol=tol)


@pytest.mark.parametrize("controller, gains", [
    ("inverse-dynamics", None), ("lyapunov", None),
    ("discontinuous", {"eps": 0.05})])
def test_fast_matches_block_tight(controller, gains):
    kw = dict(disturbance=(1.0, 0.5), t_final=3.0, **TIGHT)
    a = mc.simulate(controller, gains, **kw)
    b = mc.simulate(controller, gains, engine="fast", **kw)
    assert b.engine == "fast"
    assert_same(a, b)
    assert a.nfev == b.nfev  # the same RK45, step for step


@pytest.mark.parametrize("reference", [
    SetPoint((1.0, -0.5)), QuinticMove((0.1, 0.0), (1.2, -0.7), 1.5, 0.3),
    Sinusoid((0.3, 0.2), (2.0, 0.5), (0.1, 0.4), (0.2, -0.1))])
def test_fast_references_payload_and_modes(reference):
    for controller, mode in (("inverse-dynamics", "acceleration"),
                             ("lyapunov", "torque")):
        kw = dict(reference=reference, payload=0.7, disturbance=(0.4, -0.3),
                  disturbance_mode=mode, t_final=2.0,
                  initial_state=(0.1, -0.2, 0.0, 0.3), **TIGHT)
        assert_same(mc.simulate(controller, **kw),
                    mc.simulate(controller, engine="fast", **kw))


def test_reference_kernel_equals_evaluate(rng):
    for ref in (mc.paper_reference(), SetPoint((0.3, -1.0)),
                QuinticMove((0.1, 0.2), (1.0, -1.0), 2.5, 0.5),
                Sinusoid((0.3, 0.2), (2.0, 0.5), (0.1, 0.4), (0.2, -0.1))):
        sc = mc.make_scenario(reference=ref)
        layout = fast.Layout(sc)
        P = layout.pack(sc)
        out = np.zeros((3, 2))
        for t in np.concatenate([rng.uniform(0, 5, 20), [0.0, 0.5, 3.0]]):
            qd, dqd, ddqd = ref.evaluate(t)
            _kernels.reference(layout.rk, P, layout.reference.start, 2, t,
                               out[0], out[1], out[2])
            np.testing.assert_allclose(out.ravel(), (*qd, *dqd, *ddqd),
                                       rtol=1e-13, atol=1e-13)


def test_layout_follows_the_gain_spec():
    """P = [gains in the law's order | model | arm | d | hold | hold_d | ref]."""
    law = mc.get_law("pid-gravity")
    sc = mc.make_scenario(law, {"ki": 7.0}, disturbance=(0.3, -0.2),
                          payload=0.5)
    layout = fast.Layout(sc)
    P = layout.pack(sc)
    assert law.gain_names == ("kp", "kd", "ki")
    assert P[layout.gains].tolist() == [100.0, 20.0, 7.0]
    np.testing.assert_array_equal(P[layout.model], mc.ArmParams().constants())
    np.testing.assert_array_equal(
        P[layout.plant], mc.ArmParams(payload=0.5).constants())
    assert P[layout.disturbance].tolist() == [0.3, -0.2]
    m = len(mc.ArmParams().constants())
    # then the effects: limits, rate limits (2 each), the lag (1),
    # friction (3 per joint + 2), anti-windup (kaw; no integral vector
    # without it), the delay register (2), the sensors (step, pole and a
    # state of 3 per joint: 3 n + 2)
    assert layout.size == 3 + 2 * m + 3 * 2 + 8 + (2 + 2 + 1 + 8 + 1 + 2) \
        + (3 * 2 + 2)
    assert layout.register.stop == layout.sensor.start and layout.sensor.stop == layout.size
    assert layout.L[:3].tolist() == [2, 2, m]
    lay2 = fast.Layout(mc.make_scenario("slotine-li-adaptive"))
    assert lay2.L[1] == 2 + 5 and lay2.gains == slice(0, 4)
    assert layout.L[11] == m
    # a planar true arm under the closed-form model: each its own constants
    sc3 = mc.make_scenario(arm=mc.planar_arm(2), payload=0.3)
    lay3 = fast.Layout(sc3)
    assert fast.arm_kinds(sc3) == ("two_link", "planar2")
    assert (lay3.L[2], lay3.L[11]) == (m, 4 * 2 + 1)
    np.testing.assert_array_equal(lay3.pack(sc3)[lay3.plant],
                                  sc3.arm.constants())
    assert fast.unsupported(sc3) is None


def test_sampled_discontinuous_matches_block():
    kw = dict(disturbance=(1.0, 0.5), t_final=0.6)
    a = mc.simulate("discontinuous", **kw)
    b = mc.simulate("discontinuous", engine="fast", **kw)
    assert a.engine == "block-sampled" and b.engine == "fast-sampled"
    assert_same(a, b)
    assert a.nfev == b.nfev


def test_sampled_switching_amplifies_round_off_by_itself():
    """Why the sampled law (c) agrees block vs fast only to ~1e-7 once sigma reaches 0.

    The zero-order-hold map of the unit-vector law (eq. 21) has, per sample,
    a sensitivity of about T kd / (m |sigma|) to its state: far above 1
    when sigma passes near 0, where sigma / |sigma| is discontinuous.  On
    the first arrival at the surface (t = 1.24 s here; the smallest
    |sigma| at a sample is about 1e-4) a difference of one rounding in the
    state grows to ~1e-7 within a few samples, then decays as the sliding
    contracts.  The fast engine alone shows it: its own run from an
    initial state changed by 1e-16 opens the same gap that the block
    engine's different rounding (scipy's RK45 sums its stages with BLAS)
    opens (tests/test_laws.py::test_block_and_fast_agree: < 1e-8 before
    t = 1 s, < 1e-6 overall, on this scenario).
    """
    kw = dict(payload=0.2, disturbance=(1.0, 0.5), t_final=3.0, rtol=1e-11,
              atol=1e-12, engine="fast")
    a = mc.simulate("discontinuous", **kw)
    b = mc.simulate("discontinuous", initial_state=(0.0, 0.0, 1e-16, 0.0),
                    **kw)
    assert a.engine == b.engine == "fast-sampled"
    gap = np.max(np.abs(states(a) - states(b)), axis=0)
    lam = a.gains["lam"]
    sigma = np.linalg.norm((a.dq - a.dqd) + lam * (a.q - a.qd), axis=0)
    arrival = a.t[np.argmax(sigma < 0.05)]      # first approach to sigma = 0
    assert 0.5 < arrival < 2.5
    assert gap[a.t < arrival].max() < 1e-14     # not amplified on the way
    assert 1e-9 < gap.max() < 1e-6              # amplified there, bounded
    assert a.t[np.argmax(gap)] >= arrival
    assert gap[-1] < 1e-2 * gap.max()           # then damped by the sliding


def test_sampled_acceleration_mode_and_output_grid():
    kw = dict(disturbance=(0.5, 0.2), disturbance_mode="acceleration",
              t_final=0.3, sample_time=0.0025,
              t_eval=np.linspace(0, 0.3, 37))
    assert_same(mc.simulate("discontinuous", **kw),
                mc.simulate("discontinuous", engine="fast", **kw))


def test_divergence_matches_block():
    kw = dict(gains={"kd": 1.0, "kp": 1.0, "ki": 20.0}, t_final=30.0,
              state_bound=50.0)
    a = mc.simulate("inverse-dynamics", **kw)
    b = mc.simulate("inverse-dynamics", engine="fast", **kw)
    assert a.diverged and b.diverged
    assert abs(a.diverged_time - b.diverged_time) < 1e-8
    assert_same(a, b, tol=1e-6)
    assert np.max(np.abs(b.q[:, -1])) == pytest.approx(50.0, abs=1e-6) or \
        np.max(np.abs(b.dq[:, -1])) == pytest.approx(50.0, abs=1e-6) or \
        np.max(np.abs(b.controller_states[:, -1])) == pytest.approx(50.0)


def test_sampled_divergence_matches_block():
    kw = dict(gains={"kd": 2.0}, disturbance=(5.0, 0.0), t_final=5.0,
              state_bound=3.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.ManipctlWarning)
        a = mc.simulate("discontinuous", **kw)
        b = mc.simulate("discontinuous", engine="fast", **kw)
    assert a.diverged and b.diverged
    assert abs(a.diverged_time - b.diverged_time) < 1e-8
    assert_same(a, b, tol=1e-6)


def test_work_bounds_raise():
    with pytest.raises(SimulationError, match="max_rhs_evals"):
        mc.simulate(engine="fast", max_rhs_evals=100)
    # 1e4 samples pass the up-front check, but need ~8 evaluations each
    with pytest.raises(SimulationError, match="max_rhs_evals"):
        mc.simulate("discontinuous", engine="fast", max_rhs_evals=20000)
    # fewer evaluations than samples is refused before any work is done
    with pytest.raises(ValueError, match="exceed max_rhs_evals"):
        mc.simulate("discontinuous", engine="fast", max_rhs_evals=100)


def test_wall_time_bound_raises(monkeypatch):
    monkeypatch.setattr(fast, "_chunk_steps", lambda: 5)
    with pytest.raises(SimulationError, match="max_wall_time"):
        mc.simulate(engine="fast", max_wall_time=1e-9)


def test_unsupported_reference_falls_back():
    class Ramp(Reference):
        def evaluate(self, t):
            return (0.1 * t, 0.0), (0.1, 0.0), (0.0, 0.0)

    with pytest.warns(mc.ManipctlWarning, match="block engine"):
        res = mc.simulate(reference=Ramp(), t_final=0.5, engine="fast")
    assert res.engine == "block"


def test_other_method_warns():
    with pytest.warns(mc.ManipctlWarning, match="RK45"):
        mc.simulate(engine="fast", method="DOP853", t_final=0.2)


@pytest.mark.slow
def test_kernels_are_cached_across_processes(tmp_path, seed_loop):
    """A registered law's compiled module is loaded from disk by a new process.

    Both processes use a cache folder of their own: the shared per-user one
    is written by the other test workers at the same time (numba's index
    files are read-modify-write, so a concurrent writer can drop an entry),
    which made the count of cache hits depend on what ran alongside.  The
    folder holds the integrator (law independent) compiled already, as
    after ``make setup``; that the integrator itself compiled into an empty
    folder is loaded by the next process is
    test_fast_compile_once.py::test_a_new_law_in_a_new_process_loads_the_loop_from_disk.
    """
    if not fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    code = (
        "import manipctl as mc\n"
        "from manipctl.sim.fast import _codegen\n"
        "mc.simulate(engine='fast', t_final=0.05)\n"
        "k = _codegen.kernels(mc.get_law('inverse-dynamics'))\n"
        "print(sum(k._law_eval.stats.cache_hits.values()),"
        " sum(k._law_eval.stats.cache_misses.values()),"
        " sum(k._run.stats.cache_hits.values()),"
        " sum(k._run.stats.cache_misses.values()),"
        " k.__file__.startswith(_codegen.cache_dir()))\n")
    env = dict(os.environ,
               MANIPCTL_CACHE_DIR=str(seed_loop(tmp_path / "cache")))
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True,
                           text=True, env=env) for _ in range(2)]
    for out in runs:
        assert out.returncode == 0, out.stderr
    # [law hits, misses, loop hits, misses]: the first process compiles the
    # law into the folder, the second loads it; both load the integrator
    assert runs[0].stdout.split() == ["0", "1", "1", "0", "True"]
    assert runs[1].stdout.split() == ["1", "0", "1", "0", "True"]


def test_pure_python_fallback():
    """Without numba the same integrator runs in Python, with a warning."""
    code = (
        "import warnings, numpy as np, manipctl as mc\n"
        "with warnings.catch_warnings(record=True) as w:\n"
        "    warnings.simplefilter('always')\n"
        "    b = mc.simulate('lyapunov', engine='fast', t_final=0.3,"
        " disturbance=(1, 0.5))\n"
        "    mc.simulate('lyapunov', engine='fast', t_final=0.1)\n"
        "import manipctl.sim.fast as f\n"
        "assert not f.HAVE_NUMBA\n"
        "assert sum('numba is not installed' in str(x.message) for x in w) == 1\n"
        "a = mc.simulate('lyapunov', t_final=0.3, disturbance=(1, 0.5))\n"
        "print(np.max(np.abs(a.q - b.q)), a.nfev == b.nfev)\n")
    env = dict(os.environ, MANIPCTL_DISABLE_NUMBA="1")
    out = subprocess.run([sys.executable, "-c", code], env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    diff, same = out.stdout.split()
    assert float(diff) < 1e-10 and same == "True"


# ---------------------------------------------------------------------------
# Any law: registered extensions, user laws, laws that cannot compile
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["pd-gravity", "pid-gravity",
                                  "slotine-li-adaptive"])
def test_other_registered_laws_match_block(name):
    kw = dict(disturbance=(1.0, 0.5), payload=0.5, t_final=2.0, **TIGHT)
    a = mc.simulate(name, **kw)
    b = mc.simulate(name, engine="fast", **kw)
    assert b.engine == "fast"
    assert_same(a, b)
    assert a.nfev == b.nfev


@pytest.mark.slow   # compiled in memory on every run: no disk cache for it
def test_law_defined_in_a_function_compiles_in_memory():
    """Not importable (a notebook cell, a closure): compiled without cache."""
    @mc.control_law(name="pd-cell", gains={"kp": 60.0, "kd": 15.0},
                    states=("z",))
    def pd_cell(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        e = qd - q
        return arm.gravity(q) + arm.mass(q) @ (k.kp * e + k.kd * (dqd - dq)) \
            + 0.5 * xc

    @pd_cell.rate
    def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return -xc + (qd - q)

    kw = dict(disturbance=(0.5, -0.2), t_final=1.5, **TIGHT)
    a = mc.simulate(pd_cell, **kw)
    b = mc.simulate(pd_cell, engine="fast", **kw)
    assert_same(a, b)
    assert _codegen.kernels(pd_cell).__name__.endswith("_inmemory")


def _bad_law(body, name):
    ns = {"mc": mc, "np": np}
    exec(f"@mc.control_law(name={name!r}, gains={{'kp': 10.0}})\n"
         f"def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):\n    {body}\n", ns)
    return ns["law"]


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba's refusal is the subject")
def test_law_numba_cannot_compile_says_why_in_one_line():
    # float() stops the trace (the scalar form); numba has no .tolist()
    law = _bad_law("return k.kp * np.array(q.tolist()) * float(t) - qd",
                   "uses-strings")
    with pytest.raises(ValueError) as info:
        mc.simulate(law, engine="fast", t_final=0.1)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("law 'uses-strings' cannot be compiled by numba: ")
    assert msg.endswith("use plain numpy arithmetic on the arguments and "
                        "the arm methods, or engine='block'")
    # the block engine still runs it
    res = mc.simulate(law, t_final=0.1)
    assert res.engine == "block" and np.all(np.isfinite(res.q))
    with pytest.raises(ValueError, match="cannot be compiled by numba"):
        mc.sweep(law, t_final=0.1, progress=False)


def test_law_with_the_wrong_torque_length_is_refused():
    law = _bad_law("return k.kp * (qd[:1] - q[:1])", "one-entry")
    # the contract's one rule (manipctl.laws.base.check_output), as on the
    # block engine
    with pytest.raises(ValueError, match=r"returned shape \(1,\), expected "
                       r"shape \(2,\): one number per joint"):
        mc.simulate(law, engine="fast", t_final=0.1)


def test_hand_written_system_is_block_only():
    import control as ct
    ins = [f"{s}[{i}]" for s in ("qd", "dqd", "ddqd", "q", "dq")
           for i in range(2)]

    def out(t, x, u, params):
        return 50.0 * (u[0:2] - u[6:8]) - 10.0 * u[8:10]

    sys_ = ct.nlsys(None, out, inputs=ins, outputs=["tau[0]", "tau[1]"],
                    name="mine")
    # a law without gains (the bug a skip here once hid) is built
    assert mc.get_law(sys_).gain_names == ()
    assert mc.simulate(sys_, t_final=0.1).engine == "block"
    with pytest.raises(ValueError) as info:
        mc.simulate(sys_, engine="fast", t_final=0.1)
    assert "\n" not in str(info.value)
    assert "hand-written python-control system" in str(info.value)
    assert "engine='block'" in str(info.value)


def test_first_line_of_a_numba_error():
    exc = RuntimeError("Failed in nopython mode pipeline (step: x)\n"
                       "\x1b[1mUnknown attribute 'foo' of type array\x1b[0m\n"
                       "\nFile \"a.py\", line 3:\n")
    assert _numba_compat.first_line(exc) == "Unknown attribute 'foo' of type array"


# ---------------------------------------------------------------------------
# Compilation: what warm-up compiles, what compiles lazily, said once
# ---------------------------------------------------------------------------

def test_warmup_compiles_only_what_the_paper_laws_first_runs_need(monkeypatch):
    """make setup: the paper's laws, the loop their default gains run, no sweep."""
    calls = []

    def fake_compile(sc):
        calls.append(("compile", sc.law.name, fast.arm_kinds(sc)))
        return sc.law.name

    def fake_solve(module, held, *args, **kwargs):
        calls.append(("run", module, bool(held)))

    def no_sweep(*args, **kwargs):  # pragma: no cover - must not be called
        raise AssertionError("warmup compiled a sweep kernel")

    monkeypatch.setattr(fast, "compile_law", fake_compile)
    monkeypatch.setattr(fast, "solve_packed", fake_solve)
    # imported here: the attribute exists only once something imported it
    from manipctl.sim import batch
    monkeypatch.setattr(batch, "sweep", no_sweep)
    from manipctl.sim.warmup import warmup
    warmup()
    paper = list(mc.laws.PAPER_LAWS)
    kinds = ("two_link", "two_link")
    assert calls[0::2] == [("compile", name, kinds) for name in paper]
    held = {name: mc.get_law(name).is_sampled(mc.get_law(name).default_gains)
            for name in paper}
    assert calls[1::2] == [("run", name, held[name]) for name in paper]
    assert held["discontinuous"] and not held["inverse-dynamics"]


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba's compiled signatures are the subject")
def test_one_kernel_serves_held_and_continuous_runs():
    """A law that may be sampled: one entry point for both loops."""
    law = mc.get_law("discontinuous")
    module = _codegen.kernels(law)
    # one loop for every law: the same entry point as law (a)'s
    assert module._run.dispatcher is _codegen.kernels(
        mc.get_law("inverse-dynamics"))._run.dispatcher
    assert not hasattr(module, "_run_continuous")
    assert not hasattr(module, "_run_sampled")
    a = mc.simulate("discontinuous", {"eps": 0.05}, engine="fast",
                    t_final=0.2)
    # counted from here: earlier tests of the same process may have run
    # this law with other argument types
    after_continuous = len(module._run.signatures)
    b = mc.simulate("discontinuous", engine="fast", t_final=0.2)
    assert (a.engine, b.engine) == ("fast", "fast-sampled")
    if fast.HAVE_NUMBA:
        # the held run reuses the continuous run's specialisation
        assert len(module._run.signatures) == after_continuous


@pytest.mark.slow   # compiled in memory on every run: no disk cache for it
def test_a_compile_is_announced_once(monkeypatch):
    """A cold entry point is announced (once) before it compiles."""
    if not fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    said = []
    monkeypatch.setattr(_codegen, "announce_hook", said.append)

    @mc.control_law(name="announced-pd", gains={"kp": 30.0, "kd": 8.0})
    def announced_pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)

    module = _codegen.kernels(announced_pd)
    assert _codegen.cold_parts(module, ("_probe", "_run"))
    mc.simulate(announced_pd, engine="fast", t_final=0.1)
    mc.simulate(announced_pd, engine="fast", t_final=0.1)
    assert len(said) == 1
    assert said[0].startswith("manipctl: compiling the fast engine for law "
                              "'announced-pd' (in memory")
    assert not _codegen.cold_parts(module, ("_probe", "_run"))
    # the sweep kernel is the integrator's (a lazy compile, once per
    # installation, with its own message): the law's own code, compiled
    # now, does not compile again for it
    assert "law" not in _codegen.cold_parts(module, ("_sweep_kernel",))
    assert not _codegen.announce(module, ("_probe", "_run"), "again")


@pytest.mark.skipif(not fast.HAVE_NUMBA, reason="numba's specialisations")
def test_read_only_or_strided_output_times_reuse_the_compiled_loop():
    # a read-only t_eval (a view of someone else's array) is another numba
    # type: without the engine's copy it compiled the whole loop again
    law = mc.get_law("inverse-dynamics")
    module = _codegen.kernels(law)
    ref = mc.simulate(law, engine="fast", t_final=0.2)
    before = len(module._run.signatures)
    frozen = np.linspace(0.0, 0.2, 21)
    frozen.setflags(write=False)
    strided = np.linspace(0.0, 0.2, 41)[::2]
    for t_eval in (frozen, strided):
        res = mc.simulate(law, engine="fast", t_final=0.2, t_eval=t_eval)
        np.testing.assert_array_equal(res.t, np.linspace(0.0, 0.2, 21))
    assert len(module._run.signatures) == before
    # the same run on the default grid, where the grids share points
    np.testing.assert_allclose(res.q[:, -1], ref.q[:, -1], rtol=0, atol=1e-12)

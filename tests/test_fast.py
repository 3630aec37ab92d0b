"""The compiled engine agrees with the block diagram (not timed)."""

import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import manipctl as mc
from manipctl.sim import fast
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
        _, rk, _, P = fast.scenario_arrays(sc)
        for t in np.concatenate([rng.uniform(0, 5, 20), [0.0, 0.5, 3.0]]):
            qd, dqd, ddqd = ref.evaluate(t)
            np.testing.assert_allclose(fast._reference(rk, P, t),
                                       (*qd, *dqd, *ddqd), rtol=1e-13,
                                       atol=1e-13)


def test_sampled_discontinuous_matches_block():
    kw = dict(disturbance=(1.0, 0.5), t_final=0.6)
    a = mc.simulate("discontinuous", **kw)
    b = mc.simulate("discontinuous", engine="fast", **kw)
    assert a.engine == "block-sampled" and b.engine == "fast-sampled"
    assert_same(a, b)
    assert a.nfev == b.nfev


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


def test_kernels_are_cached():
    if not fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    for kernel in (fast._run_continuous, fast._run_sampled,
                   fast._sweep_kernel):
        assert kernel._cache is not None
        assert kernel._cache._cache_file._source_stamp[1] == fast._DEPS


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

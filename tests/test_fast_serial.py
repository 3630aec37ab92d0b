"""The fast engine on spatial serial arms: compiled kernels, not a fallback.

Both engines integrate with the same RK45 (the fast engine's is a port of
SciPy's: same tableau, error norm, step control and dense output) and both
evaluate the arm through the same Newton--Euler / CRBA functions of
:mod:`manipctl.model.serial` (the block engine through ``SerialArm``'s
methods, the fast engine through their ``_w`` forms compiled into the law's
loop).  What differs is only the order of floating-point operations in the
law's own arithmetic (numpy and BLAS in the block engine, compiled loops in
the fast one): a few ulp per evaluation.  At rtol 1e-10 / atol 1e-12 such
differences stay orders of magnitude below the solver's own tolerance and
do not change an accepted step (the engines take the same number of
evaluations), so the trajectories agree to 1e-8 (measured: about 1e-14).

The first test of a law compiles its loop for serial arms (10-60 s on a
loaded machine, once per installation: the kind ``'serial'`` serves every
chain, whatever its joint count, so the Panda and the Puma share it).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

import manipctl as mc
from manipctl.model import serial
from manipctl.sim import fast
from manipctl.sim.fast import _arm

needs_numba = pytest.mark.skipif(not fast.HAVE_NUMBA,
                                 reason="the compiled engine needs numba")

# tight tolerances: see the module docstring for why 1e-8 then holds
TIGHT = dict(rtol=1e-10, atol=1e-12)


def _panda():
    return mc.arm("panda")


def _run_both(law, **kw):
    """The same run on the block and the fast engine (the fast one must not
    fall back: any warning is an error)."""
    block = mc.simulate(law, engine="block", **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quick = mc.simulate(law, engine="fast", **kw)
    return block, quick


def _assert_agree(block, quick):
    assert quick.engine == "fast" and block.engine == "block"
    # the same accepted steps: round-off never tipped a step decision
    assert quick.nfev == block.nfev
    assert quick.t.shape == block.t.shape
    xb = np.vstack([block.q, block.dq, block.controller_states])
    xf = np.vstack([quick.q, quick.dq, quick.controller_states])
    np.testing.assert_allclose(xf, xb, rtol=0, atol=1e-8)
    # torques are 1-90 N m: 1e-8 relative to their scale
    scale = np.abs(block.u).max()
    np.testing.assert_allclose(quick.u, block.u, rtol=0, atol=1e-8 * scale)


# -- no second copy of the dynamics, no fallback -----------------------------

def test_compiled_serial_arm_calls_the_model_kernels():
    """The compiled arm's methods call serial.py's kernels (no second copy)
    and, run as plain Python, compute what SerialArm computes."""
    kernels = {serial.rnea_w, serial.crba_w, serial.coriolis_w,
               serial.acceleration_w}
    for fn in _arm._SERIAL_METHODS.values():
        cells = dict(zip(fn.__code__.co_freevars,
                         (c.cell_contents for c in fn.__closure__ or ())))
        used = [v for v in cells.values() if callable(v)]
        assert used and all(f in kernels for f in used)
    assert _arm.kind_class("serial") is _arm.SerialChain
    panda = _panda().with_payload(1.2)
    obj = type("A", (), {"k": panda.constants(), "n": panda.n,
                         "ws": serial.workspace(panda.n)})()
    m = _arm._SERIAL_METHODS
    rng = np.random.default_rng(24)
    for _ in range(3):
        # the same workspace reused across calls, as in the inner loop
        q, dq, w, v = (rng.uniform(-1, 1, 7) for _ in range(4))
        np.testing.assert_allclose(m["mass"](obj, q), panda.mass(q),
                                   rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(m["coriolis"](obj, q, dq),
                                   panda.coriolis(q, dq), rtol=1e-13,
                                   atol=1e-13)
        np.testing.assert_allclose(m["gravity"](obj, q), panda.gravity(q),
                                   rtol=1e-14, atol=1e-13)
        np.testing.assert_allclose(m["computed_torque"](obj, q, dq, w, v),
                                   panda.computed_torque(q, dq, w, v),
                                   rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(m["acceleration"](obj, q, dq, v),
                                   panda.acceleration(q, dq, v), rtol=1e-11,
                                   atol=1e-11)
        out = np.empty(7)
        m["acceleration_into"](obj, q, dq, v, out)
        np.testing.assert_allclose(out, panda.acceleration(q, dq, v),
                                   rtol=1e-11, atol=1e-11)
    # the workspace's zero vectors are left zero for the next call
    assert not obj.ws[10].any() and not obj.ws[11].any()


def test_a_serial_arm_is_supported_by_the_fast_engine():
    sc = mc.make_scenario("inverse-dynamics", arm=_panda())
    assert fast.unsupported(sc) is None
    assert fast.arm_kinds(sc) == ("serial", "serial")


@needs_numba
def test_law_a_on_the_panda_agrees_with_the_block_engine():
    """Law (a) with a constant acceleration disturbance (the compiled loop
    then also calls the true arm's D): no fallback, agreement to 1e-8."""
    panda = _panda()
    delta = np.array([0.3, -0.2, 0.25, 0.4, -0.5, 0.6, -0.1])
    block, quick = _run_both("inverse-dynamics", arm=panda, t_final=3.0,
                             disturbance=delta,
                             disturbance_mode="acceleration", **TIGHT)
    _assert_agree(block, quick)
    assert np.abs(block.error).max() > 1e-2   # the disturbance shows


@needs_numba
def test_model_mismatch_payload_runs_on_the_fast_engine():
    """Controller model without the payload, true arm with it: each its own
    constants in the packed row; the payload makes a tracking error."""
    panda = _panda()
    sc = mc.make_scenario("inverse-dynamics", arm=panda, payload=2.0)
    assert sc.model is panda and sc.arm == panda.with_payload(2.0)
    ref = sc.reference
    qd0, dqd0, _ = ref.evaluate(0.0)
    # started on the reference: only the model error makes a tracking error
    kw = dict(arm=panda, reference=ref, t_final=3.0,
              initial_state=np.concatenate([qd0, dqd0]), **TIGHT)
    block, quick = _run_both("inverse-dynamics", payload=2.0, **kw)
    _assert_agree(block, quick)
    exact = mc.simulate("inverse-dynamics", engine="fast", **kw)
    # a perfect model tracks to solver tolerance; the payload does not
    assert np.abs(exact.error).max() < 1e-6
    assert np.abs(quick.error).max() > 1e-3


@needs_numba
def test_two_arms_with_the_same_joints_get_their_own_results():
    """The Puma 560 and the UR5 (six joints each) share one compiled loop
    (warm after the first run): each run still gets its own arm."""
    puma, ur5 = mc.arm("puma560"), mc.arm("ur5")
    ref = mc.Sinusoid(amplitude=[0.3] * 6, omega=[1.0] * 6, phase=[0.0] * 6,
                      offset=(0.1, 0.5, -0.6, 0.2, 0.5, 0.0))
    kw = dict(reference=ref, t_final=2.0, disturbance=[1.0] * 6, **TIGHT)
    runs = {}
    for name, arm in (("puma", puma), ("ur5", ur5), ("puma again", puma)):
        block, quick = _run_both("inverse-dynamics", arm=arm, **kw)
        _assert_agree(block, quick)
        runs[name] = quick
    # not the same trajectory for two different arms...
    assert np.abs(runs["puma"].u - runs["ur5"].u).max() > 1.0
    # ...and the first arm's again after the second
    np.testing.assert_array_equal(runs["puma again"].u, runs["puma"].u)


def test_the_adaptive_law_is_refused_on_a_spatial_arm_in_one_line():
    """Its regressor is the 2-link arm's: the law declares joints=(2,), and
    every engine refuses another arm before anything runs or compiles."""
    for engine in ("fast", "block"):
        with pytest.raises(ValueError) as info:
            mc.simulate("slotine-li-adaptive", arm=_panda(), t_final=0.1,
                        engine=engine)
        text = str(info.value)
        assert "\n" not in text
        assert text == ("law 'slotine-li-adaptive' supports 2-joint planar arms "
                        "only, not a 7-joint arm")


# -- the other laws: one compile each (slow) ---------------------------------

@needs_numba
@pytest.mark.slow
@pytest.mark.parametrize("law", ["lyapunov", "pd-gravity"])
def test_laws_on_the_panda_agree_with_the_block_engine(law):
    panda = _panda()
    d = np.array([2.0, -3.0, 1.5, 0.3, -0.2, 0.1, 0.05])
    block, quick = _run_both(law, arm=panda, t_final=3.0, disturbance=d,
                             **TIGHT)
    _assert_agree(block, quick)


@needs_numba
@pytest.mark.slow
def test_law_b_dhat_converges_to_d_on_the_puma560_on_the_fast_engine():
    """Law (b)'s estimate d-hat tends to the true constant torque d.

    The Lyapunov argument (skew-symmetric D' - 2C, exact for the
    Christoffel C of the bilinear Newton--Euler pass) gives convergence, not
    a rate; the block engine's run of the same set point (tests/
    test_serial_sim.py) shrinks the estimate's error by about 0.2 per second
    after the transient.  So from 30 s to 60 s it must fall at least
    tenfold and end below 1e-3 N m (d is 0.1 to 3 N m: at least 100 times
    the solver's tolerance of the states, 1e-6 relative here).
    """
    puma = mc.arm("puma560")
    d = np.array([2.0, -3.0, 1.5, 0.3, -0.2, 0.1])
    t = np.linspace(0.0, 60.0, 61)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = mc.simulate("lyapunov", arm=puma, model=puma, disturbance=d,
                          reference=mc.SetPoint((0.3, 0.5, -0.4, 0.2, 0.4,
                                                 0.1)),
                          t_final=60.0, t_eval=t, engine="fast")
    assert res.engine == "fast"
    miss = np.abs(res.dhat - d[:, None]).max(axis=0)
    assert miss[0] > 0.1            # it starts at zero, far from d
    assert miss[60] < 1e-3
    assert miss[60] < 0.1 * miss[30]
    assert np.abs(res.error[:, -1]).max() < 1e-3


_CHILD = textwrap.dedent("""
    import json, sys, warnings
    import numpy as np
    import manipctl as mc
    from manipctl.sim.fast import _codegen, compile_law, arm_kinds
    arm = mc.arm(sys.argv[1])
    kw = dict(arm=arm, t_final=1.0, disturbance=[1.0] * 6, rtol=1e-10,
              atol=1e-12)
    sc = mc.make_scenario("inverse-dynamics", **kw)
    module = _codegen.kernels(sc.law, arm_kinds(sc))
    cold = bool(_codegen.cold_parts(module, ("_probe", "_run")))
    parts = sorted(_codegen.cold_parts(module, ("_probe", "_run")))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        quick = mc.simulate("inverse-dynamics", engine="fast", **kw)
    block = mc.simulate("inverse-dynamics", engine="block", **kw)
    print(json.dumps({"cold": cold, "parts": parts,
                      "module": module.__name__,
                      "diff": float(np.abs(quick.q - block.q).max()),
                      "u": quick.u[:, -1].tolist()}))
""")


@needs_numba
@pytest.mark.slow
def test_a_warm_disk_cache_never_serves_a_stale_arm(tmp_path, seed_loop):
    """A fresh process compiles the law for the Puma into a cache that holds
    only the integrator of serial arms, compiled in a process that ran the
    Panda (seven joints); a second process runs the UR5 (six joints too)
    from that warm cache: the same module, loaded, not compiled, and the
    UR5's own results (equal to the block engine's, unlike the Puma's)."""
    import json
    cache = seed_loop(tmp_path / "cache", arm="panda")
    env = dict(os.environ, MANIPCTL_CACHE_DIR=str(cache))

    def child(name):
        out = subprocess.run([sys.executable, "-c", _CHILD, name], env=env,
                             capture_output=True, text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    first, second = child("puma560"), child("ur5")
    assert first["cold"] and not second["cold"]
    assert first["parts"] == ["law"]      # the seeded integrator: loaded
    assert first["module"] == second["module"]
    for run in (first, second):
        assert run["diff"] < 1e-8
    assert np.abs(np.subtract(first["u"], second["u"])).max() > 1.0


@needs_numba
@pytest.mark.slow
def test_a_sweep_over_payloads_on_the_panda_runs_compiled():
    """A sweep's runs differ only in the true arm's constants (the payload
    folded into the last link, packed per run): each run's RMS error is the
    block engine's for that payload."""
    panda = _panda()
    payloads = [0.0, 1.0, 2.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = mc.sweep("inverse-dynamics", payloads=payloads, arm=panda,
                       t_final=1.0, progress=False)
    rms = np.asarray(res.rms_error)
    for i, payload in enumerate(payloads):
        ref = mc.simulate("inverse-dynamics", arm=panda, payload=payload,
                          t_final=1.0, engine="block")
        # the same RK45 at the default tolerances (rtol 1e-6): the RMS
        # errors (0.02-0.5 rad) agree far below that tolerance's effect
        np.testing.assert_allclose(rms[i], np.sqrt(np.mean(ref.error ** 2,
                                                           axis=1)),
                                   rtol=1e-6)
    assert np.abs(rms[2] - rms[0]).max() > 1e-2   # the payload shows

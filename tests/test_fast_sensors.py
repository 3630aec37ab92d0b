"""The sensors on the fast engine (issue 25): block and fast agree.

Oracle: the block engine's zero-order-hold loop (manipctl.sim.zoh), which
reads the arm through :class:`manipctl.sim.sensors.SensorReader`.  Both
engines call the same quantisation and velocity-estimate formulas
(manipctl.sim.sensors.quantize, estimate_velocity) and the fast engine
reads the noise the block engine's reader draws (noise_draws: the same
generator, the same sequence), so the readings are the same numbers as
long as the arm's state is.

Why 1e-8 holds: between samples both engines integrate the same smooth
right-hand side under a held torque with the same RK45 (the fast engine is
a port of SciPy's), so the states differ by round-off amplified by the
tolerance (tests/test_fast_effects.py: 1e-13 for sampled runs at
rtol = 1e-12, atol = 1e-14).  A quantised reading is a step function of q:
a state differing by 1e-13 could in principle round to the other count,
a jump of 2 pi / counts; the test would then fail, and it does not over
these runs -- which is the claim (the same counts on both engines).
"""

from __future__ import annotations

import numpy as np
import pytest

import manipctl as mc
from manipctl.sim.sensors import noise_draws

#: Tight tolerances (see the module docstring).
TIGHT = dict(rtol=1e-12, atol=1e-14)

T = 0.005

#: One run per sensor setting (law (a), the paper's reference, a
#: disturbance, sampled at T).
CASES = {
    "quantisation": dict(sensors=mc.Sensors(quantization=(4096, 1024))),
    "noise": dict(sensors=mc.Sensors(noise=(1e-3, 5e-4), seed=7)),
    "estimated velocity": dict(sensors=mc.Sensors(velocity="estimated")),
    "estimated velocity, filtered": dict(
        sensors=mc.Sensors(velocity="estimated", velocity_filter=0.01)),
    "everything with a torque limit and delay": dict(
        delay=True, actuator=mc.Actuator(torque_limit=(30.0, 10.0)),
        sensors=mc.Sensors(quantization=4096, noise=2e-4, seed=3,
                           velocity="estimated", velocity_filter=0.005)),
}


def _pair(law="inverse-dynamics", gains=None, **kw):
    kw = dict(dict(t_final=1.0, disturbance=(1.0, 0.5), sample_time=T), **kw)
    return (mc.simulate(law, gains, engine="block", **kw),
            mc.simulate(law, gains, engine="fast", **kw))


def _agree(block, fast):
    assert fast.engine == "fast-sampled"          # no fallback
    assert block.engine == "block-sampled"
    assert block.t.shape == fast.t.shape
    for field in ("q", "dq", "u", "controller_states"):
        a, b = getattr(block, field), getattr(fast, field)
        assert a.shape == b.shape
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-8, err_msg=field)


@pytest.mark.parametrize("name", list(CASES))
def test_block_and_fast_agree_with_sensors(name):
    _agree(*_pair(**CASES[name], **TIGHT))


def test_the_sensors_change_the_run():
    # the agreement above is not two engines ignoring the sensors alike
    plain = mc.simulate("inverse-dynamics", engine="fast", t_final=1.0,
                        disturbance=(1.0, 0.5), sample_time=T)
    for name, kw in CASES.items():
        res = mc.simulate("inverse-dynamics", engine="fast", t_final=1.0,
                          disturbance=(1.0, 0.5), sample_time=T, **kw)
        assert np.max(np.abs(res.u - plain.u)) > 1e-3, name


def test_a_law_sampled_by_its_own_rule_reads_the_sensors_on_both_engines():
    # the exact discontinuous law holds in its own loop (_run, not _run_held)
    kw = dict(t_final=0.2, disturbance=(1.0, 0.5),
              sensors=mc.Sensors(noise=1e-3, quantization=8192,
                                 velocity="estimated"), **TIGHT)
    block = mc.simulate("discontinuous", {"eps": 0.0}, engine="block", **kw)
    fast = mc.simulate("discontinuous", {"eps": 0.0}, engine="fast", **kw)
    _agree(block, fast)


def test_another_seed_is_another_run_and_the_same_seed_the_same():
    def run(seed):
        return mc.simulate("inverse-dynamics", engine="fast", t_final=0.5,
                           sample_time=T,
                           sensors=mc.Sensors(noise=1e-3, seed=seed))
    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a.u, b.u)
    assert np.max(np.abs(a.u - c.u)) > 1e-3


def test_the_noise_rows_are_the_readers_draws():
    # the fast engine's noise array is the block reader's sequence
    s = mc.Sensors(noise=(1e-3, 2e-3), seed=11)
    reader = s.reader(2, T)
    rows = noise_draws(s, 2, 5)
    for k in range(5):
        np.testing.assert_array_equal(reader.position(np.zeros(2)), rows[k])
    assert noise_draws(mc.Sensors(quantization=64), 2, 5).shape == (0, 2)


def test_a_sweep_refuses_sensors_on_the_fast_engine():
    with pytest.raises(ValueError, match="a sweep runs no sensors"):
        mc.sweep("inverse-dynamics", {"kp": [100.0, 200.0]}, t_final=0.2,
                 sample_time=T, sensors=mc.Sensors(noise=1e-4))

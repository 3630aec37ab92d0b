"""The actuator effects and digital control on the fast engine (issue 25).

Oracles: the block engine (python-control blocks integrated by SciPy's
RK45), the torque limit itself, the windup scenario of tests/test_effects.py
and the arm's energy function.

Why 1e-8 holds between the engines: both integrate the same right-hand side
with the same RK45 (the fast engine is a port of SciPy's: same tableau,
initial step, error norm and step control), so they differ only by the
round-off of evaluating the right-hand side in another order (numba's
arithmetic, the arm's compiled kernels), amplified where a step is accepted
in one engine and rejected in the other.  Without a kink in the right-hand
side (friction, sampled runs) that stays at round-off (1e-13).  At a kink
(the clip of a torque or rate limit) the amplification is a tolerance
effect: the difference shrinks with the tolerance, for the rate limit
1.4e-6 at rtol = 1e-10, 8e-9 at 1e-12 and 2.1e-9 at 1e-13.  So the runs use
rtol = 1e-13 (atol = 1e-15, still above SciPy's floor of 100 eps): the
largest difference, 2.1e-9, is then a factor of 5 below 1e-8, room for
another CPU's round-off picking other steps at the kinks (at 1e-12 the
margin was 1.25, which a different machine exceeded).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson

import manipctl as mc
from manipctl.model.reference import SetPoint

#: Tight tolerances of the agreement runs (see the module docstring).
TIGHT = dict(rtol=1e-13, atol=1e-15)

FRICTION = mc.Friction(viscous=0.3, coulomb=0.8, width=0.05, stribeck=0.4,
                       stribeck_velocity=0.2)

#: The windup scenario of tests/test_effects.py: law (a), paper gains, a set
#: point step to (1.0, 0.5) rad from rest, both joints limited to 20 N m.
WINDUP = dict(reference=SetPoint((1.0, 0.5)), t_final=8.0,
              actuator=mc.Actuator(torque_limit=20.0))

#: One run per effect (law (a), the paper's reference, a disturbance).
EFFECTS = {
    "torque limit": dict(actuator=mc.Actuator(torque_limit=(8.0, 3.0))),
    "friction": dict(friction=FRICTION),
    "anti-windup back-calculation": dict(
        reference=SetPoint((1.0, 0.5)), actuator=mc.Actuator(torque_limit=20.0),
        anti_windup=mc.AntiWindup("back-calculation", kaw=2.0)),
    "anti-windup conditional": dict(
        reference=SetPoint((1.0, 0.5)), actuator=mc.Actuator(torque_limit=20.0),
        anti_windup=mc.AntiWindup("conditional")),
    "rate limit": dict(actuator=mc.Actuator(rate_limit=50.0)),
    "torque lag": dict(actuator=mc.Actuator(torque_lag=0.02, torque_limit=10.0)),
    "rate limit and lag": dict(actuator=mc.Actuator(rate_limit=(80.0, 40.0),
                                                    torque_lag=0.01)),
    "sample time": dict(sample_time=0.005),
    "sample time with delay": dict(sample_time=0.005, delay=True),
    "everything, sampled": dict(
        sample_time=0.005, delay=True, friction=FRICTION,
        actuator=mc.Actuator(torque_limit=20.0, rate_limit=200.0,
                             torque_lag=0.01),
        anti_windup=mc.AntiWindup()),
}


def _pair(law="inverse-dynamics", **kw):
    kw = dict(dict(t_final=2.0, disturbance=(1.0, 0.5)), **kw)
    return (mc.simulate(law, engine="block", **kw),
            mc.simulate(law, engine="fast", **kw))


@pytest.mark.parametrize("name", list(EFFECTS))
def test_block_and_fast_agree_for_every_effect(name):
    block, fast = _pair(**EFFECTS[name], **TIGHT)
    assert fast.engine.startswith("fast")        # no fallback
    assert block.engine.startswith("block")
    assert block.t.shape == fast.t.shape
    for field in ("q", "dq", "u", "controller_states"):
        a, b = getattr(block, field), getattr(fast, field)
        assert a.shape == b.shape
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-8, err_msg=field)


def test_the_effects_change_the_run():
    # the agreement above is not two engines ignoring the effect alike
    plain = mc.simulate("inverse-dynamics", engine="fast", t_final=2.0,
                        disturbance=(1.0, 0.5))
    for name in ("torque limit", "friction", "rate limit", "torque lag",
                 "sample time with delay"):
        res = mc.simulate("inverse-dynamics", engine="fast", t_final=2.0,
                          disturbance=(1.0, 0.5), **EFFECTS[name])
        assert np.max(np.abs(res.q - plain.q)) > 1e-4, name


@pytest.mark.parametrize("engine", ["block", "fast"])
@pytest.mark.parametrize("extra", [
    {}, {"sample_time": 0.005}, {"sample_time": 0.005, "delay": True},
    {"actuator": mc.Actuator(torque_limit=(8.0, 3.0), torque_lag=0.01,
                             rate_limit=300.0)},
])
def test_torque_limit_holds_at_every_output_sample(engine, extra):
    limit = np.array([8.0, 3.0])
    kw = dict(dict(actuator=mc.Actuator(torque_limit=limit)), **extra)
    res = mc.simulate("inverse-dynamics", engine=engine, t_final=2.0,
                      disturbance=(1.0, 0.5), **kw)
    assert res.engine.startswith(engine)
    assert np.all(np.abs(res.u) <= limit[:, None])
    # the limit binds on both joints (else the check proves nothing)
    np.testing.assert_allclose(np.abs(res.u).max(axis=1), limit, rtol=1e-6)


def _overshoot(res):
    target = np.array([1.0, 0.5])[:, None]
    return float(np.max((res.q - target) * np.sign(target)))


@pytest.mark.parametrize("engine", ["block", "fast"])
def test_anti_windup_halves_the_overshoot_of_law_a_on_both_engines(engine):
    # the named scenario WINDUP: the limit binds, law (a)'s integral winds
    # up; back-calculation removes at least half the overshoot
    wound = mc.simulate("inverse-dynamics", engine=engine, **WINDUP)
    cured = mc.simulate("inverse-dynamics", engine=engine, **WINDUP,
                        anti_windup=mc.AntiWindup("back-calculation", kaw=1.0))
    assert cured.engine.startswith(engine)
    assert np.abs(wound.u).max() == pytest.approx(20.0)
    assert _overshoot(wound) > 0.1
    assert _overshoot(cured) <= 0.5 * _overshoot(wound)


def test_friction_energy_balance_on_the_fast_engine():
    # E(t) - E(0) = int (u + d) . q' dt + int f . q' dt on the true arm;
    # Simpson on a fine output grid (error ~ h^4, about 1e-8 J here; the
    # solver's ~ rtol), held to 1e-6 of the work done, as on the block
    # engine (tests/test_effects.py)
    d = np.array([1.0, 0.5])
    t = np.linspace(0.0, 2.0, 32001)
    res = mc.simulate("pd-gravity", engine="fast", t_final=2.0, disturbance=d,
                      friction=FRICTION, t_eval=t, rtol=1e-11, atol=1e-13)
    assert res.engine == "fast"
    arm = res.scenario.arm
    E0 = arm.total_energy(res.q[:, 0], res.dq[:, 0])
    E1 = arm.total_energy(res.q[:, -1], res.dq[:, -1])
    p_in = np.sum((res.u + d[:, None]) * res.dq, axis=0)
    p_f = np.sum(FRICTION.torque(res.dq) * res.dq, axis=0)
    assert np.all(p_f <= 0.0)               # friction power is never positive
    work, loss = simpson(p_in, x=t), simpson(p_f, x=t)
    scale = simpson(np.abs(p_in) + np.abs(p_f), x=t)
    assert loss < -0.1
    assert abs(E1 - E0 - work - loss) < 1e-6 * scale


def test_the_rate_limit_bounds_the_torque_rate():
    # u' = clip((c - u)/T, -R, R): between two output samples the torque
    # moves at most R dt (a sampled run: between samples the dense output
    # is of the exact rate-limited state)
    R = np.array([80.0, 40.0])
    res = mc.simulate("inverse-dynamics", engine="fast", t_final=2.0,
                      disturbance=(1.0, 0.5), sample_time=0.005,
                      actuator=mc.Actuator(rate_limit=R))
    dt = np.diff(res.t)
    rate = np.abs(np.diff(res.u, axis=1)) / dt
    assert np.all(rate <= R[:, None] * (1 + 1e-6))
    # it binds: the law asks for more at the start
    assert np.all(rate.max(axis=1) > 0.99 * R)
    assert np.all(res.u[:, 0] == 0.0)       # the motor starts at rest


def test_the_torque_lag_is_a_first_order_lag():
    # a held command c from rest: u(t) = c (1 - exp(-t/T)) at the samples'
    # ends, exactly, for the linear lag (no rate limit); the law is static
    # and sampled, so within one sample c is constant
    T, Ts = 0.02, 0.01
    res = mc.simulate("pd-gravity", engine="fast", t_final=0.01,
                      sample_time=Ts, t_eval=np.linspace(0, 0.01, 11),
                      disturbance=(1.0, 0.5), initial_state=(0.3, -0.2, 0, 0),
                      actuator=mc.Actuator(torque_lag=T), **TIGHT)
    sc = res.scenario
    k = sc.law.gains_tuple(sc.gains)
    qd, dqd, ddqd = sc.reference.evaluate(0.0)
    c = sc.law.torque(0.0, res.q[:, 0], res.dq[:, 0], qd, dqd, ddqd,
                      np.zeros(0), k, sc.model)
    expected = np.outer(c, 1.0 - np.exp(-res.t / T))
    np.testing.assert_allclose(res.u, expected, rtol=1e-9, atol=1e-12)


def test_digital_control_of_a_law_with_states_steps_them_by_euler():
    # law (a)'s integral z' = e: at the sample instants z_k+1 = z_k + T e_k
    T = 0.01
    t = np.arange(0, 21) * T
    res = mc.simulate("inverse-dynamics", engine="fast", t_final=0.2,
                      sample_time=T, t_eval=t, disturbance=(1.0, 0.5),
                      initial_state=(0.2, -0.1, 0, 0))
    assert res.engine == "fast-sampled"
    z = res.controller_states
    e = res.qd - res.q
    sc = res.scenario
    rate = np.array([sc.law.rate_function(
        ti, res.q[:, i], res.dq[:, i], res.qd[:, i], res.dqd[:, i],
        sc.reference.evaluate(ti)[2], z[:, i], sc.law.gains_tuple(sc.gains),
        sc.model) for i, ti in enumerate(t)]).T
    np.testing.assert_allclose(z[:, 1:], z[:, :-1] + T * rate[:, :-1],
                               rtol=1e-13, atol=1e-15)
    assert np.max(np.abs(e)) > 1e-3


def test_the_delay_applies_the_previous_samples_torque():
    T = 0.01
    t = np.arange(0, 21) * T
    kw = dict(t_final=0.2, sample_time=T, t_eval=t, disturbance=(1.0, 0.5),
              initial_state=(0.2, -0.1, 0, 0))
    res = mc.simulate("pd-gravity", engine="fast", delay=True, **kw)
    assert np.all(res.u[:, 0] == 0.0)     # the register starts empty
    sc = res.scenario
    k = sc.law.gains_tuple(sc.gains)
    for i in range(1, t.size - 1):
        qd, dqd, ddqd = sc.reference.evaluate(t[i - 1])
        tau = sc.law.torque(t[i - 1], res.q[:, i - 1], res.dq[:, i - 1], qd,
                            dqd, ddqd, np.zeros(0), k, sc.model)
        np.testing.assert_allclose(res.u[:, i], tau, rtol=1e-13, atol=1e-13)


def test_a_sweep_refuses_what_only_a_single_run_has():
    with pytest.raises(ValueError, match="rate limit or torque lag"):
        mc.sweep("inverse-dynamics", [{}], t_final=0.05,
                 actuator=mc.Actuator(rate_limit=10.0))


def test_a_limit_that_never_binds_changes_no_bit():
    # the effect paths do the same arithmetic when the effect is idle: a
    # limit far above the torque clips nothing (min/max of an in-range
    # float is that float), so the run is today's bit for bit
    plain = mc.simulate("inverse-dynamics", engine="fast", t_final=1.0,
                        disturbance=(1.0, 0.5))
    idle = mc.simulate("inverse-dynamics", engine="fast", t_final=1.0,
                       disturbance=(1.0, 0.5),
                       actuator=mc.Actuator(torque_limit=1e6))
    assert idle.scenario.actuator is not None
    assert np.array_equal(plain.q, idle.q) and np.array_equal(plain.u, idle.u)


def test_a_sweep_runs_the_torque_limit_friction_and_anti_windup():
    # the sweep kernel reads the same packed effects as a single run
    kw = dict(t_final=1.0, disturbance=(1.0, 0.5),
              actuator=mc.Actuator(torque_limit=(8.0, 3.0)), friction=FRICTION,
              anti_windup=mc.AntiWindup())
    gains = [{"kp": 21.0}, {"kp": 30.0}]
    sw = mc.sweep("inverse-dynamics", gains, progress=False, **kw)
    for i, g in enumerate(gains):
        one = mc.simulate("inverse-dynamics", g, engine="fast", **kw)
        got = sw.result(i)
        assert np.all(np.abs(got.u) <= np.array([[8.0], [3.0]]))
        # the same compiled arithmetic in another kernel: round-off only
        np.testing.assert_allclose(got.q, one.q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.u, one.u, rtol=0, atol=1e-10)

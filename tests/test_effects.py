"""Actuator torque limits and joint friction as blocks of the loop (issue 25, part 2).

Oracles: the limit itself (|u| <= limit at every output, and the law's own
torque clipped), the sign of every friction term (hypothesis), the energy
balance of the true arm computed from the recorded trajectory with the
package's energy function, and the run without the effect.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import simpson

import manipctl as mc
from manipctl.errors import ManipctlWarning


def test_no_effect_places_no_block_and_changes_nothing():
    # the defaults are today's diagram: same blocks, same numbers, bit for bit
    ctrl = mc.make_controller("inverse-dynamics")
    loop = mc.closed_loop(ctrl)
    assert [s.name for s in loop.syslist] == ["reference", "arm", "controller"]
    a = mc.simulate("inverse-dynamics", t_final=1.0, disturbance=(1, 0.5))
    b = mc.simulate("inverse-dynamics", t_final=1.0, disturbance=(1, 0.5),
                    actuator=mc.Actuator(), friction=None)
    assert b.scenario.actuator is None
    assert np.array_equal(a.q, b.q) and np.array_equal(a.u, b.u)


@pytest.mark.parametrize("sample_time", [None, 0.005])
def test_torque_limit_holds_at_every_output(sample_time):
    limit = np.array([8.0, 3.0])
    free = mc.simulate("inverse-dynamics", t_final=2.0, disturbance=(1, 0.5),
                       sample_time=sample_time)
    res = mc.simulate("inverse-dynamics", t_final=2.0, disturbance=(1, 0.5),
                      sample_time=sample_time,
                      actuator=mc.Actuator(torque_limit=limit))
    assert np.all(np.abs(free.u).max(axis=1) > limit)   # the limit binds
    assert np.all(np.abs(res.u) <= limit[:, None])
    assert np.allclose(np.abs(res.u).max(axis=1), limit)
    # the arm received the law's torque, clipped (the law's own function)
    sc = res.scenario
    k = sc.law.gains_tuple(sc.gains)
    qd, dqd, ddqd = sc.reference.sample(res.t)
    # (every output time, 100 per s, is a sample instant of the 5 ms loop)
    for i in range(0, res.t.size, 20):
        tau = sc.law.torque(res.t[i], res.q[:, i], res.dq[:, i], qd[:, i],
                            dqd[:, i], ddqd[:, i], res.controller_states[:, i],
                            k, sc.model)
        np.testing.assert_allclose(res.u[:, i], np.clip(tau, -limit, limit),
                                   rtol=1e-9, atol=1e-9)


def test_one_limit_for_every_joint():
    res = mc.simulate("lyapunov", t_final=1.0, disturbance=(1, 0.5),
                      actuator=mc.Actuator(torque_limit=2.5))
    assert np.abs(res.u).max() <= 2.5


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=2),
       st.floats(0, 10), st.floats(0, 10), st.floats(0, 10),
       st.floats(1e-4, 1.0), st.floats(1e-3, 1.0))
def test_friction_power_is_never_positive(dq, b, fc, fs, w, vs):
    fr = mc.Friction(viscous=b, coulomb=fc, stribeck=fs, width=w,
                     stribeck_velocity=vs)
    dq = np.array(dq)
    f = fr.torque(dq)
    assert np.all(f * dq <= 0.0)


def test_friction_torque_closed_form():
    fr = mc.Friction(viscous=(0.5, 0.2), coulomb=(1.0, 2.0), width=0.1,
                     stribeck=0.3, stribeck_velocity=0.5)
    dq = np.array([0.2, -1.0])
    expected = -(np.array([0.5, 0.2]) * dq
                 + (np.array([1.0, 2.0]) + 0.3 * np.exp(-(dq / 0.5) ** 2))
                 * np.tanh(dq / 0.1))
    np.testing.assert_allclose(fr.torque(dq), expected, rtol=1e-15)


def test_energy_balance_with_friction():
    # E(t) - E(0) = int (u + d) . q' dt + int f . q' dt on the true arm;
    # the integrals by Simpson on a fine output grid (its error ~ h^4, about
    # 1e-8 J here; the solver's is ~rtol), held to 1e-6 of the work done
    fr = mc.Friction(viscous=0.3, coulomb=0.8, width=0.05, stribeck=0.4,
                     stribeck_velocity=0.2)
    d = np.array([1.0, 0.5])
    t = np.linspace(0.0, 2.0, 32001)
    res = mc.simulate("pd-gravity", t_final=2.0, disturbance=d, friction=fr,
                      t_eval=t, rtol=1e-11, atol=1e-13)
    arm = res.scenario.arm
    E = np.array([arm.total_energy(res.q[:, i], res.dq[:, i])
                  for i in (0, t.size - 1)])
    p_in = np.sum((res.u + d[:, None]) * res.dq, axis=0)
    p_f = np.sum(fr.torque(res.dq) * res.dq, axis=0)
    work, loss = simpson(p_in, x=t), simpson(p_f, x=t)
    scale = simpson(np.abs(p_in) + np.abs(p_f), x=t)
    assert loss < -0.1                      # friction did dissipate
    assert abs(E[1] - E[0] - work - loss) < 1e-6 * scale


def test_zero_friction_is_the_frictionless_arm():
    # the friction path integrates the arm through its generic acceleration
    # (not the scalar kernel): the same dynamics to round-off
    a = mc.simulate("inverse-dynamics", t_final=1.0, rtol=1e-11, atol=1e-13)
    b = mc.simulate("inverse-dynamics", t_final=1.0, rtol=1e-11, atol=1e-13,
                    friction=mc.Friction())
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)


def test_friction_in_the_sampled_loop():
    fr = mc.Friction(viscous=2.0)
    a = mc.simulate("pd-gravity", t_final=1.0, sample_time=0.002)
    b = mc.simulate("pd-gravity", t_final=1.0, sample_time=0.002, friction=fr)
    assert b.engine == "block-sampled"
    assert np.max(np.abs(a.q - b.q)) > 1e-4    # the friction acted


def test_fast_engine_runs_the_effects_without_falling_back():
    # the fast engine used to warn and run the block engine; it now runs
    # every effect itself (their agreement: tests/test_fast_effects.py)
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", ManipctlWarning)
        res = mc.simulate("inverse-dynamics", t_final=0.2, engine="fast",
                          actuator=mc.Actuator(torque_limit=5.0),
                          friction=mc.Friction(coulomb=0.5))
    assert res.engine == "fast"
    assert np.abs(res.u).max() <= 5.0


@pytest.mark.parametrize("make, exc, phrase", [
    (lambda: mc.Actuator(torque_limit=-1.0), ValueError, "must be positive"),
    (lambda: mc.Actuator(torque_limit=math.nan), ValueError, "must be positive"),
    (lambda: mc.Actuator(torque_limit="5"), TypeError, "must be numbers"),
    (lambda: mc.Friction(viscous=-0.1), ValueError, "non-negative"),
    (lambda: mc.Friction(width=0.0), ValueError, "must be positive"),
    (lambda: mc.simulate(t_final=0.05, actuator=mc.Actuator(torque_limit=(1, 2, 3))),
     ValueError, "one number or 2"),
    (lambda: mc.simulate(t_final=0.05, actuator=5.0), TypeError, "manipctl.Actuator"),
])
def test_bad_effects_are_refused_in_one_line(make, exc, phrase):
    with pytest.raises(exc, match=phrase):
        make()


# --- anti-windup (part 3) -----------------------------------------------------

from manipctl.model.reference import SetPoint  # noqa: E402

#: The windup scenario: law (a) with the paper's gains on the Table I arm, a
#: step of the set point to (1.0, 0.5) rad from rest, both joints limited to
#: 20 N m (the computed torque asks for far more at the start), 8 s.
WINDUP = dict(reference=SetPoint((1.0, 0.5)), t_final=8.0,
              actuator=mc.Actuator(torque_limit=20.0))


def _overshoot(res):
    target = np.array([1.0, 0.5])[:, None]
    return float(np.max((res.q - target) * np.sign(target)))


def test_back_calculation_halves_the_windup_overshoot_of_law_a():
    wound = mc.simulate("inverse-dynamics", **WINDUP)
    assert np.abs(wound.u).max() == pytest.approx(20.0)  # the limit binds
    cured = mc.simulate("inverse-dynamics", **WINDUP,
                        anti_windup=mc.AntiWindup("back-calculation", kaw=1.0))
    assert _overshoot(wound) > 0.1
    assert _overshoot(cured) <= 0.5 * _overshoot(wound)
    # conditional integration helps too, less (it only stops the growth)
    cond = mc.simulate("inverse-dynamics", **WINDUP,
                       anti_windup=mc.AntiWindup("conditional"))
    assert _overshoot(cond) < _overshoot(wound)


def test_a_user_law_that_declares_its_integral_state_gets_anti_windup():
    @mc.control_law(name="user-pid", gains={"kp": 100.0, "kd": 20.0, "ki": 50.0},
                    states=("z",), integrates=("z",))
    def user_pid(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) + k.ki * xc

    @user_pid.rate
    def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return qd - q

    t = np.linspace(0.0, 3.0, 3001)
    kw = dict(reference=SetPoint((1.0, 0.5)), t_final=3.0, t_eval=t,
              actuator=mc.Actuator(torque_limit=15.0), rtol=1e-10, atol=1e-12)
    plain = mc.simulate(user_pid, **kw)
    res = mc.simulate(user_pid, **kw, anti_windup=mc.AntiWindup("conditional"))
    qd = np.array([1.0, 0.5])[:, None]

    def frozen_steps(r):
        # steps where joint i saturates, pushing (rate qd - q of the sign
        # of the torque), at both ends
        push = (np.abs(r.u) >= 15.0 - 1e-12) & ((qd - r.q) * r.u > 0)
        return push[:, :-1] & push[:, 1:]

    steps = frozen_steps(res)
    assert steps.sum() > 50                       # the rule had work to do
    dz = np.diff(res.controller_states, axis=1)
    # there the integral state stands still (the rate is exactly zero);
    # elsewhere it moves by about (qd - q) dt, here at least 1e-4
    assert np.max(np.abs(dz[steps])) < 1e-9
    steps_plain = frozen_steps(plain)
    assert np.min(np.abs(np.diff(plain.controller_states, axis=1)[steps_plain])) > 1e-5


def test_anti_windup_is_refused_without_what_it_needs():
    with pytest.raises(ValueError, match="needs a torque limit"):
        mc.simulate(t_final=0.05, anti_windup=mc.AntiWindup())
    with pytest.raises(ValueError, match="declares none"):
        mc.simulate("pd-gravity", t_final=0.05, anti_windup=mc.AntiWindup(),
                    actuator=mc.Actuator(torque_limit=5.0))
    with pytest.raises(ValueError, match="anti-windup method"):
        mc.AntiWindup("clamp")
    with pytest.raises(ValueError, match="kaw must be positive"):
        mc.AntiWindup(kaw=-1.0)


def test_anti_windup_in_the_sampled_loop():
    res = mc.simulate("inverse-dynamics", **WINDUP, sample_time=0.005,
                      anti_windup=mc.AntiWindup())
    wound = mc.simulate("inverse-dynamics", **WINDUP, sample_time=0.005)
    assert res.engine == "block-sampled"
    assert _overshoot(res) <= 0.5 * _overshoot(wound)


def test_anti_windup_asks_the_law_which_way_its_integral_pushes():
    # law (b)'s estimate enters its torque as -d_hat: the rule's sign is the
    # law's (a fixed +1 would feed the windup back); 10 N m on both joints
    kw = dict(reference=SetPoint((1.0, 0.5)), t_final=8.0,
              actuator=mc.Actuator(torque_limit=10.0))
    wound = mc.simulate("lyapunov", **kw)
    cured = mc.simulate("lyapunov", **kw, anti_windup=mc.AntiWindup())
    assert _overshoot(wound) > 0.1
    assert _overshoot(cured) <= 0.5 * _overshoot(wound)


def test_the_record_of_a_run_names_its_effects():
    from manipctl.provenance import scenario_record
    plain = scenario_record(mc.make_scenario(t_final=1.0))
    assert not {"delay", "actuator", "friction", "anti_windup"} & set(plain)
    rec = scenario_record(mc.make_scenario(
        t_final=1.0, sample_time=0.01, delay=True,
        actuator=mc.Actuator(torque_limit=(5.0, 6.0)),
        friction=mc.Friction(coulomb=1.0), anti_windup=mc.AntiWindup()))
    assert rec["delay"] is True and rec["sampled"] is True
    assert rec["actuator"]["torque_limit"] == [5.0, 6.0]
    assert rec["friction"]["coulomb"] == 1.0
    assert rec["anti_windup"]["method"] == "back-calculation"


def test_cli_flags_are_the_api_keywords(tmp_path, capsys):
    from manipctl.cli import main
    out = tmp_path / "run.csv"
    argv = ["simulate", "--t-final", "1", "--sample-time", "0.01", "--delay",
            "--torque-limit", "20", "10", "--friction",
            "viscous=0.2,coulomb=0.5", "--anti-windup", "conditional",
            "--csv", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    import csv
    with open(out) as fh:
        rows = [r for r in csv.reader(fh) if not r[0].startswith("#")]
    u = np.array([[float(r[rows[0].index(c)]) for c in ("u1", "u2")]
                  for r in rows[1:]]).T
    res = mc.simulate(t_final=1.0, sample_time=0.01, delay=True,
                      actuator=mc.Actuator(torque_limit=(20.0, 10.0)),
                      friction=mc.Friction(viscous=0.2, coulomb=0.5),
                      anti_windup=mc.AntiWindup("conditional"))
    # the CSV's u is the torque after the limit, and the API's numbers
    assert np.all(np.abs(u) <= np.array([[20.0], [10.0]]))
    np.testing.assert_allclose(u, res.u[:, :u.shape[1]], rtol=1e-8, atol=1e-10)


# --- rate limit and torque lag -------------------------------------------------

def test_rate_limit_and_lag_are_a_named_block_with_a_state_per_joint():
    act = mc.Actuator(torque_limit=20.0, rate_limit=100.0, torque_lag=0.02)
    loop = mc.closed_loop(mc.make_controller("inverse-dynamics"), actuator=act)
    names = [s.name for s in loop.syslist]
    assert names == ["reference", "arm", "controller", "actuator",
                     "actuator_dynamics"]
    # the arm's 4, the law's 2, the actuator's 2 (after the law's)
    assert loop.nstates == 8
    assert loop.state_labels[-2:] == ["actuator_dynamics_u1",
                                      "actuator_dynamics_u2"] \
        or loop.state_labels[-2:] == ["u1", "u2"]
    res = mc.simulate("inverse-dynamics", t_final=1.0, actuator=act)
    # the result's controller states are the law's only; u is the state
    assert res.controller_states.shape == (2, res.t.size)
    assert np.all(res.u[:, 0] == 0.0)
    assert np.all(np.abs(np.diff(res.u, axis=1)) <= 100.0 * 0.01 * (1 + 1e-6))


def test_the_lag_alone_is_the_linear_lag_of_the_limited_command():
    # u' = (c - u)/T with c the law's torque: integrated along the recorded
    # run from its own c (trapezoid on a fine grid, error ~ 1e-7 N m)
    T = 0.05
    t = np.linspace(0.0, 1.0, 20001)
    res = mc.simulate("pd-gravity", t_final=1.0, t_eval=t,
                      disturbance=(1.0, 0.5), rtol=1e-11, atol=1e-13,
                      actuator=mc.Actuator(torque_limit=(30.0, 5.0),
                                           torque_lag=T))
    sc = res.scenario
    k = sc.law.gains_tuple(sc.gains)
    qd, dqd, ddqd = sc.reference.sample(t)
    c = np.array([np.clip(sc.law.torque(
        ti, res.q[:, i], res.dq[:, i], qd[:, i], dqd[:, i], ddqd[:, i],
        np.zeros(0), k, sc.model), -np.array([30.0, 5.0]), [30.0, 5.0])
        for i, ti in enumerate(t)]).T
    du = np.gradient(res.u, t, axis=1)
    np.testing.assert_allclose(du[:, 5:-5], ((c - res.u) / T)[:, 5:-5],
                               rtol=0, atol=2e-3 * np.abs(c).max())


def test_cli_rate_limit_and_lag_are_the_api_keywords(tmp_path, capsys):
    from manipctl.cli import main
    out = tmp_path / "run.csv"
    argv = ["simulate", "--t-final", "1", "--torque-limit", "20",
            "--rate-limit", "150", "80", "--torque-lag", "0.02",
            "--csv", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    import csv
    with open(out) as fh:
        rows = [r for r in csv.reader(fh) if not r[0].startswith("#")]
    u = np.array([[float(r[rows[0].index(c)]) for c in ("u1", "u2")]
                  for r in rows[1:]]).T
    res = mc.simulate(t_final=1.0, actuator=mc.Actuator(
        torque_limit=20.0, rate_limit=(150.0, 80.0), torque_lag=0.02))
    np.testing.assert_allclose(u, res.u[:, :u.shape[1]], rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("value, message", [
    ([], "one number or one per joint"),
    ([1e-4, 2e-4, 3e-4], "one number or 2 (one per joint), got 3")])
def test_actuator_friction_and_sensors_share_one_per_joint_rule(value, message):
    # one rule (manipctl._validate.per_joint) for every effect's per-joint
    # setting: the same value is refused the same way by each of them
    makers = [lambda v: mc.Actuator(torque_limit=v).limits(2),
              lambda v: mc.Friction(viscous=v).coefficients(2),
              lambda v: mc.Sensors(noise=v).stds(2)]
    for make in makers:
        with pytest.raises(ValueError, match=re.escape(message)):
            make(value)

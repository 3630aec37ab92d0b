"""Sensors between the arm and the law (issue 25): quantisation, noise, velocity.

What the law reads is made visible by probe laws whose torque *is* the
reading (``tau = qm`` or ``tau = dqm``): the result's ``u`` at a sample is
then exactly what the sensors gave the law there, and ``q`` the true arm.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import signal

import manipctl as mc
from manipctl.errors import ManipctlWarning
from manipctl.sim.sensors import SensorReader


@mc.control_law(name="probe-position", gains={"c": 1.0})
def probe_position(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    # tau = c qm: with c = 1 the torque is the reading, bit for bit
    return k.c * q


@mc.control_law(name="probe-velocity", gains={"c": 1.0})
def probe_velocity(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return k.c * dq


T = 0.002


def _run(law, sensors, t_final=0.4, per_sample=1, **kw):
    # output times on the samples (per_sample = 1) or between them
    n = int(round(t_final / T)) * per_sample
    t_eval = np.arange(n) * (T / per_sample)
    return mc.simulate(law, t_final=t_final, sample_time=T, t_eval=t_eval,
                       sensors=sensors, **kw)


def test_quantisation_error_is_at_most_half_a_count_at_every_sample():
    counts = 1024
    res = _run(probe_position, mc.Sensors(quantization=counts))
    step = 2 * math.pi / counts
    qm, q = res.u, res.q
    # the arm falls under gravity through many counts (so the test sees
    # many quantisation steps), and every reading is a whole count from q
    # by at most half a count: rounding to the nearest count (a floor
    # quantiser errs by up to a whole count)
    assert np.ptp(q[0]) > 20 * step
    assert np.all(np.abs(qm - q) <= step / 2 * (1 + 1e-12))
    counts_read = qm / step
    assert np.allclose(counts_read, np.round(counts_read), atol=1e-9, rtol=0)
    assert np.max(np.abs(qm - q)) > 0.3 * step   # the error is there


def test_per_joint_counts():
    res = _run(probe_position, mc.Sensors(quantization=(256, 4096)))
    for i, c in enumerate((256, 4096)):
        assert np.all(np.abs(res.u[i] - res.q[i]) <= math.pi / c * (1 + 1e-12))


def test_noise_is_drawn_once_per_sample_and_held():
    std = (1e-3, 2e-3)
    seed = 7
    res = _run(probe_position, mc.Sensors(noise=std, seed=seed), per_sample=4)
    u = res.u.reshape(2, -1, 4)
    # piecewise constant between samples: the four outputs within a sample
    # hold the reading taken at its start
    assert np.array_equal(u, np.repeat(u[:, :, :1], 4, axis=2))
    # the noise of sample k is row k of default_rng(seed) normal draws,
    # scaled per joint (the documented sequence: same seed, same run on
    # any engine that draws it so)
    noise = res.u[:, ::4] - res.q[:, ::4]
    draws = np.random.default_rng(seed).standard_normal((noise.shape[1], 2))
    assert np.allclose(noise, (draws * std).T, rtol=0, atol=1e-15)


def test_same_seed_same_run_bit_for_bit_and_another_seed_differs():
    kw = dict(quantization=2048, noise=5e-4, velocity="estimated",
              velocity_filter=0.01)
    a = mc.simulate("inverse-dynamics", t_final=0.5, sample_time=T,
                    sensors=mc.Sensors(seed=3, **kw))
    b = mc.simulate("inverse-dynamics", t_final=0.5, sample_time=T,
                    sensors=mc.Sensors(seed=3, **kw))
    c = mc.simulate("inverse-dynamics", t_final=0.5, sample_time=T,
                    sensors=mc.Sensors(seed=4, **kw))
    for name in ("q", "dq", "u", "controller_states"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.u, c.u)
    assert a.record["scenario"]["sensors"]["seed"] == 3


def test_ideal_sensors_place_nothing():
    plain = mc.simulate("inverse-dynamics", t_final=0.3, sample_time=T)
    ideal = mc.simulate("inverse-dynamics", t_final=0.3, sample_time=T,
                        sensors=mc.Sensors())
    assert np.array_equal(plain.q, ideal.q) and np.array_equal(plain.u, ideal.u)
    assert "sensors" not in ideal.record["scenario"]


@pytest.mark.parametrize("tau", [0.0, 0.01])
def test_velocity_estimate_of_a_sinusoid_is_the_closed_form(tau):
    # the estimator (backward difference, then the filter) on q_k = A sin(w
    # k T): past the start-up transient (which decays as a^k) its output is
    # the sampled sinusoid times H(e^{jwT}), H(z) = (1-a)(1-z^-1) /
    # (T (1 - a z^-1)) -- the frequency response, not the recursion
    A, w, n = 0.3, 7.0, 4000
    reader = SensorReader(mc.Sensors(velocity="estimated", velocity_filter=tau),
                          1, T)
    k = np.arange(n)
    q = A * np.sin(w * k * T)
    est = np.array([reader.read(q[i:i + 1], np.zeros(1))[1][0] for i in k])
    a = math.exp(-T / tau) if tau else 0.0
    z = np.exp(1j * w * T)
    H = (1 - a) * (1 - 1 / z) / (T * (1 - a / z))
    closed = np.imag(H * A * np.exp(1j * w * k * T))
    # the transient: at most (max |v| + |closed|) a^k; skip until a^k < 1e-13
    start = 1 if a == 0 else int(math.ceil(math.log(1e-13) / math.log(a)))
    assert np.allclose(est[start:], closed[start:], rtol=0, atol=1e-11)
    # and H is a differentiator through the filter: |H| / w -> 1/sqrt(1 +
    # (w tau)^2) for w T << 1 (here w T = 0.014)
    assert abs(abs(H) / w - 1 / math.hypot(1, w * tau)) < 0.01


def test_estimated_velocity_in_the_loop_filters_the_readings():
    # in the loop: the law's dq at each sample is the recursion applied to
    # the arm's own sampled q (scipy's lfilter of the backward difference,
    # an independent implementation of the same filter)
    tau = 0.02
    res = _run(probe_velocity, mc.Sensors(velocity="estimated",
                                          velocity_filter=tau))
    a = math.exp(-T / tau)
    for i in range(2):
        q = res.q[i]
        raw = np.diff(q, prepend=q[0]) / T
        expected = signal.lfilter([1 - a], [1, -a], raw)
        assert np.allclose(res.u[i], expected, rtol=1e-12, atol=1e-12)
    # the velocity the law reads lags the true one: not the measured q'
    assert np.max(np.abs(res.u - res.dq)) > 1e-3


def test_measured_velocity_is_exact():
    res = _run(probe_velocity, mc.Sensors(quantization=512))
    assert np.array_equal(res.u, res.dq)


def test_noise_reaches_the_tracking_error_of_law_a():
    # law (a) with a noisy encoder leaves the clean run, and more so through
    # the estimated velocity: the backward difference turns a reading's
    # noise std s into kd * sqrt(2) s / T of torque per unit inertia (here
    # 8.5 rad/s^2), against kp s = 0.02 rad/s^2 through the position term
    kw = dict(t_final=1.0, sample_time=T)
    clean = mc.simulate("inverse-dynamics", **kw)
    noisy = mc.simulate("inverse-dynamics", sensors=mc.Sensors(noise=1e-3),
                        **kw)
    est = mc.simulate("inverse-dynamics", sensors=mc.Sensors(
        noise=1e-3, velocity="estimated"), **kw)

    def rms(r):
        return float(np.sqrt(np.mean((r.q - clean.q) ** 2)))
    assert 0 < rms(noisy) < 0.2 * rms(est)


def test_sensors_with_delay_and_a_torque_limit():
    res = mc.simulate("inverse-dynamics", t_final=0.5, sample_time=T,
                      delay=True, actuator=mc.Actuator(torque_limit=30.0),
                      sensors=mc.Sensors(quantization=4096, noise=1e-4))
    assert np.all(np.abs(res.u) <= 30.0) and not res.diverged


def test_the_fast_engine_runs_sensors_itself():
    # no fallback any more (agreement: tests/test_fast_sensors.py)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ManipctlWarning)
        res = mc.simulate("discontinuous", {"eps": 0.0}, t_final=0.1,
                          sensors=mc.Sensors(noise=1e-4), engine="fast")
    assert res.engine == "fast-sampled"


def test_a_law_sampled_by_its_own_rule_reads_the_sensors():
    # the exact discontinuous law has its own sample time: no sample_time
    # needed, and the noise changes the run
    a = mc.simulate("discontinuous", {"eps": 0.0}, t_final=0.2)
    b = mc.simulate("discontinuous", {"eps": 0.0}, t_final=0.2,
                    sensors=mc.Sensors(noise=1e-3))
    assert not np.array_equal(a.u, b.u)


@pytest.mark.parametrize("kw, exc, phrase", [
    (dict(quantization=0), ValueError, "positive counts"),
    (dict(quantization=-5), ValueError, "positive counts"),
    (dict(quantization=10.5), TypeError, "whole counts"),
    (dict(noise=math.nan), ValueError, "must be finite"),
    (dict(noise=-1e-3), ValueError, "non-negative"),
    (dict(seed=-1), ValueError, "seed must be from 0"),
    (dict(seed=1.5), TypeError, "seed must be a whole number"),
    (dict(velocity="guessed"), ValueError, "velocity must be one of"),
    (dict(velocity_filter=0.01), ValueError, "velocity='estimated'"),
    (dict(velocity="estimated", velocity_filter=-1.0), ValueError,
     "non-negative"),
])
def test_bad_sensor_settings(kw, exc, phrase):
    with pytest.raises(exc, match=phrase):
        mc.Sensors(**kw)


def test_sensors_need_a_sample_time_and_the_right_length():
    with pytest.raises(ValueError, match="give a sample_time"):
        mc.simulate("inverse-dynamics", t_final=0.1,
                    sensors=mc.Sensors(noise=1e-3))
    with pytest.raises(ValueError, match="one per joint"):
        mc.simulate("inverse-dynamics", t_final=0.1, sample_time=T,
                    sensors=mc.Sensors(noise=(1e-3, 1e-3, 1e-3)))
    with pytest.raises(TypeError, match="manipctl.Sensors"):
        mc.simulate("inverse-dynamics", t_final=0.1, sample_time=T,
                    sensors={"noise": 1e-3})

"""Digital control of any law and the sampled analysis of law (a) (issue 25, part 1).

Oracles: the hand-derived closed form of the sampled loop (``p(-1) = 4 T kd
- 8``, so ``T* = 2 / kd`` for the paper's gains), numpy's roots against the
exact Jury verdict, python-control's ZOH discretisation against the exact
rational matrices, the linear discrete model against the nonlinear arm at
small errors, and the law's own functions against the torques and states
the zero-order-hold loop records.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import control as ct
import manipctl as mc
from manipctl.errors import ManipctlWarning
from manipctl.linear import (jury_stable, max_stable_sample_time,
                             sampled_characteristic_polynomial,
                             sampled_error_ss, sampled_poles, sampled_stable,
                             sampling_check)
from manipctl.model.reference import SetPoint

PAPER = {"kd": 12.0, "kp": 21.0, "ki": 10.0}


# --- the analysis -------------------------------------------------------------

@pytest.mark.parametrize("delay", [False, True])
@pytest.mark.parametrize("T", [0.01, 0.05, 0.12, 0.3])
def test_python_control_poles_are_the_exact_polynomial_roots(T, delay):
    # two derivations: ct.sample_system + ct.interconnect, and the
    # hand-written loop matrix in rationals (Faddeev-LeVerrier)
    p = sampled_poles(**PAPER, sample_time=T, delay=delay)
    c = [float(x) for x in sampled_characteristic_polynomial(
        **PAPER, sample_time=T, delay=delay)]
    roots = np.roots(c)
    assert len(p) == (4 if delay else 3)
    # roots of a well-separated polynomial: round-off level (eps * cond)
    for r in roots:
        assert np.min(np.abs(p - r)) < 1e-9


def test_sampled_model_is_discrete_with_the_named_signals():
    sys = sampled_error_ss(**PAPER, sample_time=0.02, delay=True)
    assert isinstance(sys, ct.StateSpace) and sys.dt == 0.02
    assert sys.input_labels == ["delta"] and sys.output_labels == ["e"]
    assert sys.state_labels == ["e", "de", "w", "a_prev"]


@pytest.mark.parametrize("delay", [False, True])
def test_fast_sampling_recovers_the_continuous_poles(delay):
    # z = exp(s T) + o(T): the continuous poles of eq. 6 are -1, -1, -10;
    # the discretisation (ZOH, Euler integrator, delay) perturbs them at
    # O(T^2), the double pole by its square root, O(T^1.5): ten times
    # shorter T, at least 25 times closer
    def gaps(T):
        p = sampled_poles(**PAPER, sample_time=T, delay=delay)
        expected = np.exp(np.array([-1.0, -1.0, -10.0]) * T)
        slow = sorted(p, key=lambda z: -abs(z))[:3]
        return np.array([np.min(np.abs(expected - z)) for z in slow]), p

    g3, p3 = gaps(1e-3)
    g4, p4 = gaps(1e-4)
    assert np.all(g3 < 1e-3)           # well inside the poles' 1e-2 spread
    assert np.all(g4 < g3 / 25)
    if delay:
        # the register's pole: near z = 0 (a one-sample delay), O(T)
        assert abs(min(p4, key=abs)) < abs(min(p3, key=abs)) / 5 < 0.01


def test_paper_gains_closed_form_limit():
    # p(z) = z^3 + (T^2 kp/2 + T kd - 3) z^2 + (T^3 ki/2 - 2 T kd + 3) z
    #        + (T^3 ki/2 - T^2 kp/2 + T kd - 1), derived by hand:
    # p(-1) = 4 T kd - 8 vanishes at T = 2/kd = 1/6 for the paper's gains
    T = 0.1
    c = sampled_characteristic_polynomial(**PAPER, sample_time=T)
    kd, kp, ki = 12, 21, 10
    expected = [1, T**2 * kp / 2 + T * kd - 3, T**3 * ki / 2 - 2 * T * kd + 3,
                T**3 * ki / 2 - T**2 * kp / 2 + T * kd - 1]
    assert [float(x) for x in c] == pytest.approx(expected, rel=1e-14, abs=1e-14)
    assert max_stable_sample_time(**PAPER) == pytest.approx(2 / 12, rel=1e-10)


@pytest.mark.parametrize("delay", [False, True])
@pytest.mark.parametrize("gains", [PAPER, {"kd": 20.0, "kp": 100.0, "ki": 50.0},
                                   {"kd": 3.0, "kp": 4.0, "ki": 2.0}])
def test_max_stable_sample_time_is_where_a_pole_crosses_the_circle(gains, delay):
    Ts = max_stable_sample_time(**gains, delay=delay)
    below = np.max(np.abs(sampled_poles(**gains, sample_time=Ts * (1 - 1e-6),
                                        delay=delay)))
    above = np.max(np.abs(sampled_poles(**gains, sample_time=Ts * (1 + 1e-6),
                                        delay=delay)))
    assert below < 1 < above
    assert sampled_stable(**gains, sample_time=Ts * 0.999, delay=delay)
    assert not sampled_stable(**gains, sample_time=Ts * 1.001, delay=delay)
    # and no instability before it (the first stable interval)
    for T in np.linspace(Ts / 50, Ts * 0.99, 25):
        assert np.max(np.abs(sampled_poles(**gains, sample_time=T,
                                           delay=delay))) < 1


def test_delay_shortens_the_stable_sample_time():
    assert max_stable_sample_time(**PAPER, delay=True) < \
        0.5 * max_stable_sample_time(**PAPER)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-3, 3, allow_nan=False), min_size=1, max_size=5))
def test_jury_matches_numpy_roots(tail):
    c = [1.0] + tail
    rmax = np.max(np.abs(np.roots(c))) if len(c) > 1 else 0.0
    if abs(rmax - 1) < 1e-6:
        return  # on the circle: float roots cannot decide it
    assert jury_stable(c) == (rmax < 1)


def test_unstable_continuous_loop_has_no_stable_sample_time():
    with pytest.raises(ValueError, match="no sample time is stable"):
        max_stable_sample_time(kd=1.0, kp=1.0, ki=5.0)


# --- the digital controller in the nonlinear loop -----------------------------

def _horizontal():
    return mc.ArmParams(g=0.0)


@pytest.mark.parametrize("delay", [False, True])
def test_nonlinear_samples_follow_the_discrete_model(delay):
    # a gravity-free arm, a set point and a small initial error: the error
    # at the samples is the linear discrete model's, up to the quadratic
    # terms (C q' q', D(q) varying over a sample): O(e0^2) relative
    T, e0 = 0.05, 1e-4
    arm = _horizontal()
    n_s = 60
    res = mc.simulate("inverse-dynamics", PAPER, arm=arm, model=arm,
                      reference=SetPoint((0.3, -0.2)),
                      initial_state=(0.3 + e0, -0.2 - e0, 0.0, 0.0),
                      t_final=n_s * T, sample_time=T, delay=delay,
                      t_eval=np.arange(n_s) * T, rtol=1e-11, atol=1e-14)
    sys = sampled_error_ss(**PAPER, sample_time=T, delay=delay)
    for j, sign in ((0, 1.0), (1, -1.0)):
        x0 = [sign * e0, 0.0, 0.0] + ([0.0] if delay else [])
        lin = ct.initial_response(sys, T=np.arange(n_s) * T, X0=x0).outputs
        assert np.max(np.abs(res.error[j] - lin)) < 1e-3 * e0


@pytest.mark.parametrize("law", ["inverse-dynamics", "pid-gravity"])
@pytest.mark.parametrize("delay", [False, True])
def test_held_torque_and_euler_states_are_the_laws(law, delay):
    # the torque applied on [t_k, t_k+1) is the law's torque from the sample
    # at t_k (at t_k-1 with the delay), and z_k+1 = z_k + T (qd - q)_k
    T, n_s = 0.005, 40
    res = mc.simulate(law, t_final=n_s * T, sample_time=T, delay=delay,
                      t_eval=np.arange(n_s) * T)
    assert not res.diverged and res.t.size == n_s
    sc = res.scenario
    lw = sc.law
    k = lw.gains_tuple(sc.gains)
    qd, dqd, ddqd = sc.reference.sample(res.t)
    z = res.controller_states
    for i in range(n_s - 1):
        tau = lw.torque(res.t[i], res.q[:, i], res.dq[:, i], qd[:, i],
                        dqd[:, i], ddqd[:, i], z[:, i], k, sc.model)
        applied = res.u[:, i + 1] if delay else res.u[:, i]
        np.testing.assert_allclose(applied, tau, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(z[:, i + 1],
                                   z[:, i] + T * (qd[:, i] - res.q[:, i]),
                                   rtol=1e-12, atol=1e-15)
    if delay:
        assert np.all(res.u[:, 0] == 0.0)  # nothing computed before t_0


def test_fine_sampling_approaches_the_continuous_run():
    # forward Euler and ZOH are first order in T: the gap shrinks ~ T
    base = mc.simulate("inverse-dynamics", t_final=2.0)
    gaps = [np.max(np.abs(mc.simulate("inverse-dynamics", t_final=2.0,
                                      sample_time=T).error - base.error))
            for T in (4e-3, 2e-3)]
    assert 1.6 < gaps[0] / gaps[1] < 2.4


def test_fast_engine_runs_a_digital_law_itself():
    # it used to fall back to the block engine with a warning; the
    # agreement of the two: tests/test_fast_effects.py
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", ManipctlWarning)
        res = mc.simulate("inverse-dynamics", t_final=0.2, sample_time=0.01,
                          engine="fast")
    assert res.engine == "fast-sampled"


def test_sweep_refuses_a_digital_run_it_cannot_sample():
    with pytest.raises(ValueError, match="a sweep samples only a static law"):
        mc.sweep("pd-gravity", gains={"kp": [90.0, 100.0]}, t_final=0.2,
                       sample_time=0.01, progress=False)


def test_no_sample_time_is_the_continuous_engine():
    assert mc.simulate("inverse-dynamics", t_final=0.1).engine == "block"
    assert mc.simulate("inverse-dynamics", t_final=0.1,
                       sample_time=0.01).engine == "block-sampled"


@pytest.mark.slow
@pytest.mark.parametrize("delay", [False, True])
def test_predicted_stability_limit_matches_the_nonlinear_onset(delay):
    # bisection on T (6 steps from [0.8, 1.2] T*: a bracket 0.6 % wide) on
    # the nonlinear arm with gravity, eq. 22's reference and the paper's
    # gains; the prediction neglects the gravity and reference variation
    # within a sample
    chk = sampling_check(**PAPER, delay=delay)
    assert chk.stable_time < chk.unstable_time
    assert abs(chk.relative_error) < 0.05
    assert chk.predicted == pytest.approx(
        max_stable_sample_time(**PAPER, delay=delay))

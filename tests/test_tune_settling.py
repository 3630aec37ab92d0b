"""The settling-time objective of the tuner (issue 26): time to enter and stay in a band."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import manipctl as mc
from manipctl.design.tune import OBJECTIVES, settling_time
from manipctl.model.reference import paper_reference


@pytest.mark.parametrize("tau, band", [(0.5, 0.02), (2.0, 0.1), (1.0, 1e-3)])
def test_first_order_decay_enters_the_band_at_tau_ln_1_over_b(tau, band):
    # e^{-t/tau} = b at t = tau ln(1/b); the crossing is interpolated on a
    # chord of a convex curve, off by at most dt^2/8 |e''| / |e'| = dt^2 / (8 tau)
    t = np.linspace(0.0, 12.0 * tau, 1201)
    dt = t[1] - t[0]
    got = settling_time(t, np.exp(-t / tau), band)
    assert got == pytest.approx(tau * math.log(1.0 / band), abs=dt**2 / (8 * tau) + 1e-12)
    # the sign of the error does not matter, rows are independent
    two = settling_time(t, np.stack([-np.exp(-t / tau), np.exp(-2 * t / tau)]), band)
    assert two[0] == pytest.approx(got, abs=1e-12)
    assert two[1] == pytest.approx(tau / 2 * math.log(1.0 / band), abs=dt**2 / (4 * tau))


def test_leaving_the_band_again_counts_the_last_crossing():
    # enters the band 0.5 at t = 1, leaves it on [2, 3], stays from t = 3 on:
    t = np.linspace(0.0, 5.0, 501)
    e = np.where(t < 1, 1 - 0.5 * t, 0.5 * np.exp(-(t - 1)))
    e = np.where((t > 2) & (t < 3), 0.8, e)
    assert settling_time(t, e, 0.5) == pytest.approx(3.0, abs=0.011)
    assert settling_time(t, 0.1 * np.ones_like(t), 0.5) == 0.0         # always inside
    assert settling_time(t, np.ones_like(t), 0.5) == t[-1]             # never settles


def test_settling_time_of_law_a_on_a_perfect_model_is_the_linear_one():
    # law (a) with a perfect model and no disturbance: e = qd - q obeys
    # e''' + kd e'' + kp e' + ki e = 0 with e(0), e'(0) given and
    # e''(0) = -(kd e'(0) + kp e(0)) (the integral starts at 0).  Gains of
    # the triple pole -a: e = (c0 + c1 t + c2 t^2) e^{-a t}; its last
    # crossing of the band, by a root finder, is the settling time.
    assert "settling_time" in OBJECTIVES
    a, e0, de0, band = 4.0, 0.2, 0.0, 0.01
    kd, kp, ki = 3 * a, 3 * a**2, a**3
    dde0 = -(kd * de0 + kp * e0)
    c0, c1, c2 = e0, de0 + a * e0, (dde0 + 2 * a * de0 + a**2 * e0) / 2

    def e(t):
        return (c0 + c1 * t + c2 * t**2) * np.exp(-a * t)

    t = np.linspace(0.0, 6.0, 60001)
    outside = np.nonzero(np.abs(e(t)) > band)[0][-1]
    t_s = brentq(lambda s: abs(e(s)) - band, t[outside], t[outside + 1], xtol=1e-12)
    qd0, dqd0, _ = (np.asarray(v) for v in paper_reference().evaluate(0.0))
    x0 = np.concatenate([qd0 - e0, dqd0 - de0])
    r = mc.tune("inverse-dynamics", {"kd": [kd * 0.99, kd * 1.01]},
                gains={"kp": kp, "ki": ki}, objective="settling_time",
                band=band, disturbance=(0.0, 0.0), initial_state=x0,
                t_final=6.0, seed=0, maxiter=1, popsize=5, polish=False)
    # the start is the law's default kd = 12 = 3a: the cost "before" is the
    # settling time of these gains.  Output every 0.01 s: the chord error
    # dt^2/8 |e''| / |e'| at the crossing, plus the solver's rtol
    dt = 0.01
    d1 = (e(t_s + 1e-6) - e(t_s - 1e-6)) / 2e-6
    d2 = (e(t_s + 1e-4) - 2 * e(t_s) + e(t_s - 1e-4)) / 1e-8
    assert r.start["kd"] == kd
    assert r.before[0] == pytest.approx(t_s, abs=dt**2 / 8 * abs(d2 / d1) + 1e-5)
    assert r.band == band


def test_band_is_checked():
    with pytest.raises(ValueError, match="band must be a positive number"):
        mc.tune("inverse-dynamics", {"kd": [1.0, 2.0]}, band=0.0)
    from manipctl.design.tune import parse_tune
    with pytest.raises(ValueError, match="tune: band must be a positive"):
        parse_tune('law = "inverse-dynamics"\n[fixed]\nt_final = 1.0\n[grid]\npayload = [0.0]\n'
                   '[tune]\ngains = {kd = [1.0, 2.0]}\nband = -1.0\n')


def test_a_band_per_row_is_each_rows_own():
    # e^{-t} enters the band b at ln(1/b): one band per row (what
    # manipctl.linear.step_metrics passes: a fraction of each joint's
    # initial error); interpolation error as in the first test
    t = np.linspace(0.0, 8.0, 801)
    dt = t[1] - t[0]
    got = settling_time(t, np.stack([np.exp(-t), 2 * np.exp(-t)]), [0.1, 0.01])
    np.testing.assert_allclose(got, [math.log(10.0), math.log(200.0)],
                               atol=dt**2 / 8 + 1e-12)


def test_step_metrics_settle_where_the_linear_error_does():
    # law (a) on a perfect model, from rest at q = 0 to a set point: the
    # error dynamics are exactly linear (eq. 6 with d = 0),
    # e(3) + kd e(2) + kp e(1) + ki e = 0 with e(0) = e0, de(0) = 0, z(0) = 0,
    # so E(s) = e0 s (s + kd) / p(s), p = (s + 1)^2 (s + 10) at the paper's
    # gains: each joint enters its band (2 % of |e0|) when the closed form's
    # |e / e0| last crosses 0.02
    import control as ct

    from manipctl.linear import step_metrics
    res = mc.simulate(reference=mc.SetPoint((1.0, 0.5)), t_final=12.0,
                      initial_state=(0.0, 0.0, 0.0, 0.0),
                      t_eval=np.linspace(0.0, 12.0, 12001), rtol=1e-10,
                      atol=1e-12)
    _, settling = step_metrics(res, band=0.02)
    tt = np.linspace(0.0, 12.0, 120001)
    g = ct.impulse_response(ct.tf([1.0, 12.0, 0.0], [1.0, 12.0, 21.0, 10.0]),
                            tt).outputs
    expect = settling_time(tt, g, 0.02)
    assert 3.0 < expect < 10.0                     # a crossing inside the run
    # the run's samples are 1 ms apart (the crossing interpolated on them)
    np.testing.assert_allclose(settling, [expect, expect], atol=1e-4)

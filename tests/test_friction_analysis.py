"""Friction as a disturbance: its bound, law (c)'s condition, law (a)'s hunting.

Oracles: the friction torque's closed form (the bound is its supremum),
law (c)'s own scenario check (the threshold the bisection finds is its kd),
and nonlinear runs with Coulomb friction: the error excursion after an
isolated velocity reversal against eq. 6's first-order prediction, and
sigma with kd above and below the friction bound.
"""

from __future__ import annotations

import numpy as np
import pytest

import manipctl as mc
from manipctl.linear import (friction_bound, reversal_prediction,
                             scaled_gains, switching_condition)


def _on_reference(t_final):
    sc = mc.make_scenario(t_final=t_final)
    qd0, dqd0, _ = sc.reference.evaluate(0.0)
    return sc, np.concatenate([qd0, dqd0])


def test_bound_is_the_supremum_of_the_friction_torque():
    fr = mc.Friction(viscous=(0.2, 0.4), coulomb=(1.0, 2.0), stribeck=0.5)
    sc, _ = _on_reference(10.0)
    bound = friction_bound(fr, velocity_margin=0.1)
    _, dqd, _ = sc.reference.sample(np.linspace(0, 10, 2001))
    vmax = np.abs(dqd).max(axis=1)
    np.testing.assert_allclose(bound, [1.5, 2.5] + np.array([0.2, 0.4])
                               * (vmax + 0.1))
    # no velocity within max|dqd| + margin gives more (|tanh| < 1)
    v = np.linspace(-1, 1, 4001)[None, :] * (vmax + 0.1)[:, None]
    assert np.all(np.abs(fr.torque(v)) <= bound[:, None])


def test_law_c_threshold_is_its_kd_and_friction_counts():
    free = switching_condition(None, gains={"kd": 3.0}, disturbance=(1.0, 1.0))
    assert free.threshold == pytest.approx(3.0, rel=1e-12)
    assert free.holds and free.norm == pytest.approx(np.sqrt(2))
    with_f = switching_condition(mc.Friction(coulomb=1.0), gains={"kd": 3.0},
                                 disturbance=(1.0, 1.0))
    # |d| + Fc = 2 per joint: 2 sqrt(2) < 3 holds; with Fc = 2, 3 sqrt(2) fails
    assert with_f.holds and with_f.norm == pytest.approx(2 * np.sqrt(2))
    worse = switching_condition(mc.Friction(coulomb=2.0), gains={"kd": 3.0},
                                disturbance=(1.0, 1.0))
    assert not worse.holds and "kd = 3" in worse.message
    # a law without such a condition says so rather than inventing one
    assert switching_condition(mc.Friction(coulomb=1.0),
                               "inverse-dynamics").threshold is None
    with pytest.raises(TypeError, match="manipctl.Friction"):
        friction_bound({"coulomb": 1.0})


def test_hunting_after_a_reversal_matches_eq6_to_first_order():
    # law (a) with the paper's poles times 2 (transient ~2.5 s, shorter than
    # the pi s between reversals of joint 1), Coulomb friction on joint 1
    # only (so the D^-1 coupling from joint 2's reversals plays no part)
    t_final = 12.0
    g = scaled_gains("inverse-dynamics", 2.0)
    fr = mc.Friction(coulomb=(1.0, 0.0), width=1e-3)
    pred = reversal_prediction(fr, gains=g, t_final=t_final)
    ok = pred.isolated(t_final)
    assert ok.sum() >= 2
    sc, x0 = _on_reference(t_final)
    res = mc.simulate("inverse-dynamics", g, t_final=t_final, initial_state=x0,
                      friction=fr, t_eval=np.linspace(0, t_final, 6001),
                      rtol=1e-9, atol=1e-11)
    sim = pred.measure(res)[ok]
    # first order: D frozen at the reversal (it moves by a few % over the
    # transient, q moving ~0.5 rad), the tanh a step (w / |qd''| = 2 ms
    # against a ~0.5 s peak time), the tail of the previous transient
    # (< 10 % of the peak by isolation): 20 % covers these (measured: 2 %)
    np.testing.assert_allclose(sim, pred.peaks[ok], rtol=0.2)
    # and the friction is what causes it: without it the error stays 0
    free = mc.simulate("inverse-dynamics", g, t_final=t_final,
                       initial_state=x0, t_eval=res.t, rtol=1e-9, atol=1e-11)
    assert np.abs(free.error).max() < 1e-3 * pred.peaks.max()


@pytest.mark.slow
def test_law_c_rejects_friction_exactly_when_kd_dominates_it():
    t_final = 4.0
    sc, x0 = _on_reference(t_final)
    fr = mc.Friction(coulomb=1.0, width=1e-3)     # bound sqrt(2) N m
    sigma = {}
    for kd in (4.0, 0.5):
        cond = switching_condition(fr, gains={"kd": kd}, t_final=t_final)
        assert cond.holds == (kd > np.sqrt(2))
        res = mc.simulate("discontinuous", {"kd": kd}, t_final=t_final,
                          initial_state=x0, friction=fr)
        qd, dqd, _ = sc.reference.sample(res.t)
        lam = res.scenario.gains["lam"]
        s = np.linalg.norm((res.dq - dqd) + lam * (res.q - qd), axis=0)
        sigma[kd] = s
    # above the bound sigma stays at the sampled law's chattering level
    # (kd T / m ~ 1e-2 for the default sample time), below it grows
    assert sigma[4.0].max() < 0.05
    assert sigma[0.5][-1] > 10 * sigma[4.0].max()

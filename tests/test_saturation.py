"""The torque the linear model demands, and where a torque limit leaves eq. 6 alone.

Oracles: the nonlinear loop itself.  With an acceleration disturbance law
(a)'s loop is exactly linear in the error (eq. 4), so the predicted torque
must equal the simulated one to the solver's tolerance; a map point inside
must give a run with the limit that *is* the run without it (the clip never
acts: equal to round-off), one well outside a run where the limit binds.
"""

from __future__ import annotations

import numpy as np
import pytest

import manipctl as mc
from manipctl.linear import (predicted_torque, saturation_map, scaled_gains,
                             windup_comparison)
from tests.test_effects import WINDUP, _overshoot

T_FINAL = 5.0


def _on_reference():
    # the prediction is for a run starting on the reference (zero error)
    sc = mc.make_scenario(t_final=T_FINAL)
    qd0, dqd0, _ = sc.reference.evaluate(0.0)
    return np.concatenate([qd0, dqd0])


def test_scaled_gains_are_the_papers_poles_times_a():
    # (s + a)^2 (s + 10 a) = s^3 + 12 a s^2 + 21 a^2 s + 10 a^3
    for a in (0.5, 2.0, 3.0):
        g = scaled_gains("inverse-dynamics", a)
        assert g == pytest.approx({"kd": 12 * a, "kp": 21 * a ** 2,
                                   "ki": 10 * a ** 3}, rel=1e-12)


def test_predicted_torque_is_the_nonlinear_torque_of_law_a():
    p = predicted_torque(disturbance=(5.0, 1.0), disturbance_mode="acceleration",
                         t_final=T_FINAL, n_points=501)
    assert p.exact
    res = mc.simulate("inverse-dynamics", disturbance=(5.0, 1.0),
                      disturbance_mode="acceleration", t_final=T_FINAL,
                      t_eval=p.t, initial_state=_on_reference(), rtol=1e-10,
                      atol=1e-12)
    # the loop is linear in (z, e, e') (eq. 4): both sides differ by the
    # solver's error, ~1e-10 in the states at these tolerances; the torque
    # multiplies it by the gains and D (< 1e3)
    np.testing.assert_allclose(res.error, p.e, atol=1e-8)
    np.testing.assert_allclose(res.u, p.u, atol=1e-6)
    np.testing.assert_allclose(mc.linear.torque_demand(res).peak, p.peak,
                               atol=1e-6)


def test_torque_disturbance_prediction_is_first_order():
    # delta = D(q)^-1 d taken along the reference: the torque is off by a
    # term of the order of e (here max|e| ~ 0.25 rad) times the variation
    # of D, far below the torque itself
    p = predicted_torque(disturbance=(5.0, 1.0), t_final=T_FINAL,
                         n_points=501)
    assert not p.exact
    res = mc.simulate("inverse-dynamics", disturbance=(5.0, 1.0),
                      t_final=T_FINAL, t_eval=p.t,
                      initial_state=_on_reference(), rtol=1e-10, atol=1e-12)
    err = np.abs(res.u - p.u).max()
    assert err < 0.05 * np.abs(res.u).max()
    assert err > 1e-6        # it is an approximation, not exact


def test_the_map_point_inside_leaves_the_run_alone_and_outside_it_binds():
    limit = 20.0
    m = saturation_map(limit, scales=(1.0, 2.0), d_scales=(0, 5, 10, 30, 60),
                       t_final=T_FINAL, n_points=301)
    assert "SaturationMap(inverse-dynamics" in repr(m)
    assert m.inside.any() and not m.inside.all()
    i_in, j_in = np.argwhere(m.ratio < 0.9)[-1]       # well inside
    i_out, j_out = np.argwhere(m.ratio > 1.5)[0]      # well outside
    x0 = _on_reference()
    for i, j, inside in ((i_in, j_in, True), (i_out, j_out, False)):
        kw = dict(disturbance=m.d_scales[i] * m.direction, t_final=T_FINAL,
                  initial_state=x0)
        g = scaled_gains("inverse-dynamics", m.scales[j])
        free = mc.simulate("inverse-dynamics", g, **kw)
        lim = mc.simulate("inverse-dynamics", g, **kw,
                          actuator=mc.Actuator(torque_limit=limit))
        if inside:
            # the clip never acts: the same right-hand side, the same run
            np.testing.assert_allclose(lim.q, free.q, rtol=0, atol=1e-12)
            np.testing.assert_allclose(lim.u, free.u, rtol=0, atol=1e-12)
        else:
            assert np.abs(lim.u).max() == pytest.approx(limit)
            assert np.abs(lim.q - free.q).max() > 1e-3


def test_map_plot_and_refusals():
    m = saturation_map(20.0, scales=(1.0, 2.0), d_scales=(0, 30),
                       t_final=2.0, n_points=101)
    fig = m.plot()
    assert fig.axes
    with pytest.raises(ValueError, match="increasing"):
        saturation_map(20.0, d_scales=(5, 1), t_final=1.0)
    with pytest.raises(ValueError, match="positive"):
        saturation_map(20.0, scales=(0, 1), t_final=1.0)
    with pytest.raises(ValueError, match="no linear error model"):
        predicted_torque("discontinuous", t_final=1.0)
    with pytest.raises(ValueError, match="torque_limit must be positive"):
        saturation_map(-1.0, t_final=1.0)


def test_windup_comparison_is_the_two_runs_of_the_effects_test():
    # the scenario of tests/test_effects.py (law (a), 20 N m, a step to
    # (1, 0.5) rad): its overshoot is the one that test measures, and the
    # cure halves it
    cmp_ = windup_comparison(WINDUP["actuator"], reference=WINDUP["reference"],
                             t_final=WINDUP["t_final"])
    assert cmp_.binds
    assert cmp_.overshoot.max() == pytest.approx(_overshoot(cmp_.plain))
    assert cmp_.overshoot_aw.max() == pytest.approx(_overshoot(cmp_.cured))
    assert cmp_.overshoot.max() > 0.1
    assert cmp_.overshoot_aw.max() <= 0.5 * cmp_.overshoot.max()
    assert "overshoot" in cmp_.table()


def test_law_b_through_its_declared_frozen_model():
    # law (b) declares a 2x2 model from d (frozen at a configuration): the
    # same code path, no branch on the law; first order (D frozen), so the
    # torque and error agree to a few % of their size, not to round-off
    p = predicted_torque("lyapunov", disturbance=(5.0, 1.0), t_final=T_FINAL,
                         n_points=201)
    assert not p.exact
    res = mc.simulate("lyapunov", disturbance=(5.0, 1.0), t_final=T_FINAL,
                      t_eval=p.t, initial_state=_on_reference())
    assert np.abs(res.u - p.u).max() < 0.02 * np.abs(res.u).max()
    assert np.abs(res.error - p.e).max() < 0.05 * np.abs(res.error).max()
    # its placement takes 3 of the model's poles: scaling them all is refused
    with pytest.raises(ValueError, match="cannot scale the gains of 'lyapunov'"):
        scaled_gains("lyapunov", 2.0)

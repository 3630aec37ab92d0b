"""`manipctl compare --arm NAME`: eq. 6 per joint on a spatial arm (issue 24).

The CLI's numbers are held against independent paths: the API
(:func:`manipctl.linear.eq6_per_joint`) for the per-joint deviations, and a
run of :func:`manipctl.simulate` built here, with :func:`torque_demand`,
for the torque report.  Runs are 2 s of simulated time on the block engine.
"""

import json

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main
from manipctl.linear.anyarm import eq6_per_joint, torque_demand

T_FINAL = 2.0
N_POINTS = 201          # the CLI's grid: 100 points a second, plus t_final


def compare_json(capsys, *extra):
    status = main(["compare", "--arm", "puma560", "--t-final", str(T_FINAL),
                   "--json", *extra])
    out, err = capsys.readouterr()
    assert status == 0, err
    return json.loads(out)


def test_perfect_model_eq6_holds_per_joint(capsys):
    data = compare_json(capsys)
    dev = np.array(data["max_abs_deviation"])
    assert data["joints"] == [f"joint{i}" for i in range(1, 7)]
    assert data["perfect_model"] is True and data["exact"] is True
    # Tolerance from the solver's, not chosen: solver_bound is
    # nfev * sqrt(m) * max||exp(A t)|| * (atol + rtol max|x|) (eq6_per_joint,
    # Notes), a bound on DOP853's global error at rtol 1e-10, atol 1e-12.
    assert np.all(dev <= data["solver_bound"])
    # ... and the bound itself is small against the error it tests: the
    # prediction (0.2 times eq. 6's peak step response, ~7e-3 rad) is at
    # least 1e4 times the bound, so the check is not vacuous.
    pred = np.array(data["max_abs_predicted"])
    assert np.all(pred > 1e4 * data["solver_bound"])
    # the same numbers as the API's own run (deterministic: same solver,
    # same steps), to round-off
    api = eq6_per_joint("puma560", t_final=T_FINAL, n_points=N_POINTS)
    np.testing.assert_allclose(pred, api.scale, rtol=1e-12)
    np.testing.assert_allclose(dev, api.deviation, rtol=1e-6, atol=1e-15)


def test_payload_deviation_is_largest_on_the_joints_that_carry_it(capsys):
    data = compare_json(capsys, "--payload", "2")
    dev = np.array(data["max_abs_deviation"])
    assert data["perfect_model"] is False and data["exact"] is False
    # the API, called directly, gives the same deviations
    api = eq6_per_joint("puma560", payload=2.0, t_final=T_FINAL,
                        n_points=N_POINTS)
    np.testing.assert_allclose(dev, api.deviation, rtol=1e-9)
    # The unmodelled tip mass loads the shoulder and elbow (joints 2, 3:
    # horizontal axes, the payload's weight acts about them, on the longest
    # levers); joint 1's axis is vertical (gravity has no moment about it)
    # and the wrist joints are close to the mass (short levers).  So the
    # two largest deviations are those of joints 2 and 3, each far above
    # the solver's bound (the error is the model's, not the integrator's).
    assert set(np.argsort(dev)[-2:]) == {1, 2}
    assert np.all(dev[1:3] > 1e4 * data["solver_bound"])
    perfect = eq6_per_joint("puma560", t_final=T_FINAL, n_points=N_POINTS)
    assert np.all(dev > perfect.deviation)


def test_wrong_link_mass_model_error(capsys):
    data = compare_json(capsys, "--model-link-mass", "3=7")
    api = eq6_per_joint("puma560", model=mc.arm("puma560").with_link_mass(3, 7.0),
                        t_final=T_FINAL, n_points=N_POINTS)
    np.testing.assert_allclose(data["max_abs_deviation"], api.deviation,
                               rtol=1e-9)
    assert data["model_link_mass"] == {"link": 3, "mass": 7.0}
    assert data["exact"] is False


def test_torque_report_equals_torque_demand_of_the_same_run(capsys):
    data = compare_json(capsys)["torque"]
    # the same run rebuilt here from the public API (eq6_per_joint's
    # scenario: default reference, started on it, delta = 0.2, -0.2, ...)
    from manipctl.model.limits import arm_reference
    arm = mc.arm("puma560")
    ref = arm_reference(None, arm)
    qd0, dqd0, _ = ref.evaluate(0.0)
    res = mc.simulate("inverse-dynamics", arm=arm, model=arm, reference=ref,
                      disturbance=[0.2 * (-1) ** i for i in range(6)],
                      disturbance_mode="acceleration",
                      initial_state=np.concatenate([qd0, dqd0]),
                      t_final=T_FINAL, t_eval=np.linspace(0, T_FINAL, N_POINTS),
                      rtol=1e-10, atol=1e-12, method="DOP853")
    want = torque_demand(res)
    np.testing.assert_allclose(data["peak"], want.peak, rtol=1e-9)
    np.testing.assert_allclose(data["time"], want.time)
    assert data["limit"] == [None] * 6          # puma560 declares none
    assert data["over"] == []


def test_text_report_names_joints_over_their_limit(capsys, monkeypatch):
    # Limits below the run's peaks on joints 2 and 3 (44 and 6 N m for the
    # default run): the text report must flag exactly those.
    arm = mc.arm("puma560").with_limits(torque=[100, 10, 5, 100, 100, 100])
    import manipctl.model.robots as robots
    real = robots.arm
    monkeypatch.setattr(robots, "arm",
                        lambda spec: arm if spec == "puma560" else real(spec))
    status = main(["compare", "--arm", "puma560", "--t-final", str(T_FINAL)])
    out, err = capsys.readouterr()
    assert status == 0, err
    assert "OVER the torque limit: joint2, joint3" in out
    assert "eq. 6 holds on every joint" in out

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
    # the vocabulary's name for what --law selects: "law", not "controller"
    assert out.splitlines()[0].startswith("law inverse-dynamics on arm puma560")


# --- reproduce --arm (a spatial arm) ------------------------------------------

@pytest.fixture(scope="module")
def puma_reproduce(tmp_path_factory):
    """One quick ``reproduce --arm puma560`` on the block engine (about 40 s)."""
    import subprocess
    import sys
    out = tmp_path_factory.mktemp("rp") / "out"
    p = subprocess.run([sys.executable, "-m", "manipctl", "reproduce", "--arm",
                        "puma560", "--quick", "--engine", "block",
                        "--no-progress", "--out", str(out)],
                       capture_output=True, text=True)
    return p, out


@pytest.mark.slow
def test_reproduce_spatial_arm_writes_what_its_index_links(puma_reproduce):
    import re
    p, out = puma_reproduce
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("manipctl reproduce --arm puma560: 3 laws x 3 scenarios")
    index = (out / "index.md").read_text()
    links = re.findall(r"\]\(([^)]+)\)", index)
    assert any(link.startswith("figures/overlay-") for link in links)
    # regression: the n-link index listed the paper's 2-link figures 2-7,
    # which that evaluation never writes
    missing = [link for link in links if not (out / link).is_file()]
    assert not missing


@pytest.mark.slow
def test_reproduce_spatial_arm_scenarios(puma_reproduce):
    """The settings of the spatial evaluation, and law (a)'s row against
    the closed form: with a perfect model and d = 0 each joint's error obeys
    eq. 4's homogeneous cubic, e''' + kd e'' + kp e' + ki e = 0, from the
    arm's rest at its home against the reference's start."""
    from scipy.linalg import expm

    from manipctl.model.limits import default_reference, home_position
    p, out = puma_reproduce
    assert p.returncode == 0, p.stderr
    doc = json.loads((out / "results.json").read_text())
    arm = mc.arm("puma560")
    home = home_position(arm)
    s = doc["settings"]
    assert s["arm"] == "puma560" and s["links"] == 6
    assert s["initial_state"] == [0.0] * 12 and np.allclose(home, 0.0)
    # the disturbance: 0.2 rad/s^2 on each joint's own inertia at the home,
    # alternating signs (the paper's d is sized for two links)
    want = [0.2 * (-1) ** i * v for i, v in enumerate(np.diag(arm.mass(home)))]
    np.testing.assert_allclose(s["disturbance"], want, rtol=1e-5)
    row = next(r for r in doc["metrics"] if r["law"] ==
               "inverse-dynamics" and r["scenario"] == "paper")
    g = mc.get_law("inverse-dynamics").default_gains
    qd0, dqd0, _ = default_reference(arm).evaluate(0.0)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0],
                  [-g["ki"], -g["kp"], -g["kd"]]])
    t_final = row["t_final"]
    times = np.linspace(t_final - 2.0, t_final, 2001)  # the table's window
    for i in range(6):
        x0 = np.array([0.0, home[i] - qd0[i], -dqd0[i]])
        e = [(expm(A * t) @ x0)[1] for t in times]
        # 6 significant digits in the table; the run at the default rtol
        assert row[f"max_err_last2_q{i + 1}"] == pytest.approx(
            np.max(np.abs(e)), rel=1e-4)
    pay = next(r for r in doc["metrics"] if r["law"] ==
               "inverse-dynamics" and r["scenario"] == "payload")
    # the unmodelled payload loads the elbow (joint 3) most
    assert pay["max_err_last2_q3"] > 2 * row["max_err_last2_q3"]

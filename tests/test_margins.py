"""Stability margins (manipctl.design.margins) against closed forms and python-control."""

from __future__ import annotations

import json
from fractions import Fraction

import control as ct
import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main
from manipctl.design import routh_verdict
from manipctl.design.margins import (KEYS, joint_loop, loop_transfer, margins,
                                     mimo_disk_margin)

PAPER = {"kd": 12.0, "kp": 21.0, "ki": 10.0}
OTHER = {"kd": 7.5, "kp": 40.0, "ki": 90.0}
W = np.logspace(-3, 3, 3000)


@pytest.mark.parametrize("gains", [PAPER, OTHER])
def test_loop_of_a_is_eq6_broken_at_the_arm_input(gains):
    # 1 + L must be eq. 6's denominator over s^3: L = (kd s^2 + kp s + ki)/s^3
    L = joint_loop("inverse-dynamics", gains)
    num, den = np.asarray(L.num[0][0], float), np.asarray(L.den[0][0], float)
    np.testing.assert_array_equal(num, [gains["kd"], gains["kp"], gains["ki"]])
    np.testing.assert_array_equal(den, [1, 0, 0, 0])
    np.testing.assert_array_equal(np.polyadd(num, den),
                                  [1, gains["kd"], gains["kp"], gains["ki"]])


@pytest.mark.parametrize("gains", [PAPER, OTHER])
def test_margins_of_a_equal_stability_margins_and_routh(gains):
    kd, kp, ki = gains["kd"], gains["kp"], gains["ki"]
    m = margins("inverse-dynamics", gains).joints[0]
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(ct.tf([kd, kp, ki], [1, 0, 0, 0]))
    assert m["gain_margin"] == pytest.approx(gm, rel=1e-12)
    assert m["phase_margin"] == pytest.approx(pm, rel=1e-12)
    assert m["phase_crossover_frequency"] == pytest.approx(wpc, rel=1e-12)
    assert m["gain_crossover_frequency"] == pytest.approx(wgc, rel=1e-12)
    # hand value: Routh on s^3 + k (kd s^2 + kp s + ki) has first column
    # 1, k kd, k kp - ki/kd, k ki, so it is marginal at k* = ki / (kd kp)
    k_star = Fraction(ki) / (Fraction(kd) * Fraction(kp))
    assert m["gain_margin"] == pytest.approx(float(k_star), rel=1e-9)
    for k, verdict in ((k_star * Fraction(999, 1000), "unstable"),
                       (k_star * Fraction(1001, 1000), "stable")):
        assert routh_verdict([1, k * Fraction(kd), k * Fraction(kp),
                              k * Fraction(ki)]) == verdict
    # delay margin: phase margin (rad) over the gain crossover (one crossover)
    assert m["delay_margin"] == pytest.approx(np.radians(pm) / wgc, rel=1e-12)


def test_disk_margin_matches_its_definition():
    # balanced disk margin: 1 / max_w |S - T| / 2 = 1 / max_w |S - 1/2|
    m = margins("inverse-dynamics", OTHER, omega=W).joints[0]
    L = joint_loop("inverse-dynamics", OTHER)
    S = 1.0 / (1.0 + np.asarray(L(1j * W)).ravel())
    assert m["disk_margin"] == pytest.approx(1.0 / np.max(np.abs(S - 0.5)), rel=1e-12)
    assert m["sensitivity_peak"] >= np.max(np.abs(S)) - 1e-12
    assert mimo_disk_margin(L, W) == pytest.approx(m["disk_margin"], rel=1e-12)


@pytest.mark.parametrize("arm, q_star", [(mc.ArmParams(g=0.0), (0.0, 0.5)),
                                         (mc.ArmParams(), (0.0, 0.0))])
def test_linearised_loop_of_a_equals_the_per_joint_one(arm, q_star):
    # With a perfect model, no gravity stiffness (g = 0, or q* = 0 where
    # dG/dq = 0) and at rest, the torque loop is D K D^-1 / s^2 = K / s^2 I;
    # ct.linearize differentiates numerically (step ~1e-6), hence rel 1e-4
    ref = margins("inverse-dynamics", PAPER, omega=W).joints[0]
    full = loop_transfer("inverse-dynamics", PAPER, arm=arm, q_star=q_star)
    assert mimo_disk_margin(full, W) == pytest.approx(ref["disk_margin"], rel=1e-4)
    for j in range(2):
        Lj = joint_loop("inverse-dynamics", PAPER, j)
        lin = ct.tf(loop_transfer("inverse-dynamics", PAPER, arm=arm,
                                  q_star=q_star, joints=(j,)))
        for w in (0.3, 1.0, 12.0):
            assert complex(lin(1j * w)) == pytest.approx(complex(Lj(1j * w)), rel=1e-4)


def test_linearised_loop_of_b_matches_the_frozen_closed_form():
    # law (b) at rest on a gravity-free arm: u = -D* lam s e - (kd + ki/s)(s + lam) e
    # and D* s^2 e = u, so L = lam/s I + (kd s + ki)(s + lam)/s^3 D*^-1
    arm = mc.ArmParams(g=0.0)
    k = {"kd": 3.0, "ki": 2.0, "lam": 1.5}
    q_star = np.array([0.0, 0.5])
    D = np.asarray(arm.mass(q_star))
    full = loop_transfer("lyapunov", k, arm=arm, q_star=q_star)
    for w in (0.2, 1.0, 7.0):
        s = 1j * w
        expect = k["lam"] / s * np.eye(2) + (k["kd"] * s + k["ki"]) * (s + k["lam"]) \
            / s ** 3 * np.linalg.inv(D)
        np.testing.assert_allclose(np.asarray(full(s)), expect, rtol=1e-4)
    m = margins("lyapunov", k, arm=arm, q_star=q_star)
    assert m.source == "linearised" and all(j["closed_loop_stable"] for j in m.joints)
    assert 0 < m.mimo_disk_margin <= min(j["disk_margin"] for j in m.joints) + 1e-9


def test_unstable_gains_have_no_margin():
    m = margins("inverse-dynamics", {"kd": 1.0, "kp": 1.0, "ki": 5.0})
    assert not m.joints[0]["closed_loop_stable"]
    assert m.joints[0]["disk_margin"] == 0.0
    assert "unstable" in m.table()


def test_law_without_linear_model_is_refused():
    with pytest.raises(ValueError, match="declares no linear error model"):
        margins("pd-gravity")


def test_plot_and_repr():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    m = margins("inverse-dynamics")
    assert "gm=0.03968" in repr(m)
    for kind in ("bode", "nyquist"):
        fig = m.plot(kind=kind)
        assert isinstance(fig, matplotlib.figure.Figure) and fig.axes
        plt.close(fig)


def test_cli_json_keys(capsys):
    assert main(["margins", "--law", "inverse-dynamics", "--gains",
                 "kd=7.5,kp=40,ki=90", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["joints"][0]) == set(KEYS) | {"closed_loop_stable"}
    ref = margins("inverse-dynamics", OTHER).joints[0]
    assert out["joints"][0]["gain_margin"] == pytest.approx(ref["gain_margin"])


def test_cli_refuses_law_without_model(capsys):
    assert main(["margins", "--law", "pd-gravity"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no linear error model" in err[0]


def test_an_arm_asks_for_the_linearised_loop():
    # without gravity stiffness the linearised loop of (a) is eq. 6's ...
    ref = margins("inverse-dynamics", PAPER).joints[0]
    flat = margins("inverse-dynamics", PAPER, arm=mc.ArmParams(g=0.0))
    assert flat.source == "linearised"
    for j in flat.joints:
        for key in ("gain_margin", "phase_margin", "disk_margin"):
            assert j[key] == pytest.approx(ref[key], rel=1e-4)   # finite differences
    # ... with gravity at q* = (0, 0.5) the stiffness G'(q*) != 0 changes it
    grav = margins("inverse-dynamics", PAPER, q_star=(0.0, 0.5))
    assert abs(grav.joints[0]["gain_margin"] / ref["gain_margin"] - 1) > 1e-2
    with pytest.raises(ValueError, match="no per-joint model"):
        margins("lyapunov", source="declared")
    with pytest.raises(ValueError, match="source must be one of"):
        margins("inverse-dynamics", source="exact")


def test_default_rest_point_fits_any_arm():
    # Without q_star the rest point is the start of the arm's own default
    # reference; it was eq. 22's 2-vector for every arm, so any arm but a
    # 2-joint one was refused ("q_star must be 3 finite numbers").  Closed
    # form: on a 3-link arm without gravity the loop of (a) at rest is
    # K / s^2 per joint (as in the 2-link test above), so every joint has
    # eq. 6's margins (finite differences of ct.linearize: rel 1e-4).
    ref = margins("inverse-dynamics", PAPER).joints[0]
    flat = margins("inverse-dynamics", PAPER, arm=mc.planar_arm(3, gravity=0.0))
    assert len(flat.joints) == 3
    for j in flat.joints:
        for key in ("gain_margin", "phase_margin", "disk_margin"):
            assert j[key] == pytest.approx(ref[key], rel=1e-4)
    # with gravity the default is that reference's start, (0, 0.5, 0) here
    arm3 = mc.planar_arm(3)
    assert repr(margins("inverse-dynamics", arm=arm3)) == repr(
        margins("inverse-dynamics", arm=arm3, q_star=(0.0, 0.5, 0.0)))

"""MIMO margins of any law over operating points (mc.margin_map, issue 26).

The linearised loops are held against closed forms derived by hand for law
(a) (inverse dynamics with integral action): with the arm exactly on the
reference and a perfect model, the torque loop cut at the arm's input is
``L = (M K - N) (M s^2 + N)^-1`` with ``K = (kd s + kp + ki / s) I`` and
``N(s) = dh/dq + s dh/ddq`` for ``h(q, dq) = M(q) ddq_d + C(q, dq) dq + G(q)``,
so ``S = (M s^2 + N) M^-1 / (s^2 + kd s + kp + ki / s)``.  ``ct.linearize``
differentiates numerically (steps ~1e-6): hence the relative tolerance 1e-4
the other linearisation tests use.
"""

from __future__ import annotations

import json

import control as ct
import matplotlib
import numpy as np
import pytest

import manipctl as mc
from manipctl.design.margin_map import _sensitivities, margin_map, operating_loop
from manipctl.design.margins import margins
from manipctl.model.reference import paper_reference

PAPER = {"kd": 12.0, "kp": 21.0, "ki": 10.0}
W = np.logspace(-2, 3, 400)
OMEGA = np.array([0.3, 1.0, 4.0, 12.0, 40.0])


def _k(s, g=PAPER):
    return g["kd"] * s + g["kp"] + g["ki"] / s


def _jac(f, x, h=1e-6):
    # central differences of a smooth function: error O(h^2) ~ 1e-12
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * h))
    return np.stack(cols, axis=1)


def _sv(S):
    return np.linalg.svd(S, compute_uv=False)


def test_mimo_margin_of_a_with_a_perfect_model_equals_the_per_joint_one():
    # at rest without gravity stiffness N = 0: S = s^2 / (s^2 + k) I exactly,
    # so the MIMO disk margin is the per-joint one, over the whole workspace
    ref = margins("inverse-dynamics", PAPER, omega=W).joints[0]["disk_margin"]
    flat = mc.ArmParams(g=0.0)
    qs = [[0.0, 0.5], [1.0, -1.2], [-2.0, 2.5], [0.3, 0.0]]
    m = margin_map("inverse-dynamics", PAPER, configurations=qs, arm=flat, omega=W)
    np.testing.assert_allclose(m.disk_margin[:, 0], ref, rtol=1e-4)
    assert m.stable.all()
    # with gravity, where dG/dq = 0 (every link horizontal or vertical)
    g = margin_map("inverse-dynamics", PAPER, configurations=[[0.0, 0.0], [np.pi, 0.0]],
                   omega=W)
    np.testing.assert_allclose(g.disk_margin[:, 0], ref, rtol=1e-4)
    # elsewhere the gravity stiffness makes it differ
    off = margin_map("inverse-dynamics", PAPER, configurations=[[0.0, 0.5]], omega=W)
    assert abs(off.disk_margin[0, 0] / ref - 1) > 1e-2


@pytest.mark.parametrize("t", [0.0, 1.0, 2.7])
def test_along_the_reference_s_is_the_closed_form(t):
    arm = mc.ArmParams()
    qd, dqd, ddqd = (np.asarray(v) for v in paper_reference().evaluate(t))
    M = np.asarray(arm.mass(qd))

    def h_q(q):
        return arm.computed_torque(q, dqd, dqd, ddqd)

    def h_dq(dq):
        return arm.computed_torque(qd, dq, dq, ddqd)
    Nq, Ndq = _jac(h_q, qd), _jac(h_dq, dqd)
    m = margin_map("inverse-dynamics", PAPER, times=[t], omega=OMEGA)
    for j, w in enumerate(OMEGA):
        s = 1j * w
        S = (M * s**2 + Ndq * s + Nq) @ np.linalg.inv(M) / (s**2 + _k(s))
        np.testing.assert_allclose(m.sigma_s[0, 0, j], _sv(S), rtol=1e-4)
        np.testing.assert_allclose(m.sigma_t[0, 0, j], _sv(np.eye(2) - S), rtol=1e-4)


def test_an_unknown_payload_at_rest_is_the_closed_form():
    # payload p on the true arm, the model without it: the integral holds
    # v* = M^-1 (G_true - G) at rest, and
    # S = (Mt s^2 + Gt') (Mt s^2 + Gt' + M K - P)^-1, P = d/dq (M(q) v* + G(q))
    model, q = mc.ArmParams(), np.array([0.4, 0.9])
    true = model.with_payload(1.0)
    Mt, M = np.asarray(true.mass(q)), np.asarray(model.mass(q))
    v = np.linalg.solve(M, np.asarray(true.gravity(q)) - np.asarray(model.gravity(q)))
    Gt = _jac(true.gravity, q)
    P = _jac(lambda x: np.asarray(model.mass(x)) @ v + np.asarray(model.gravity(x)), q)
    m = margin_map("inverse-dynamics", PAPER, configurations=[q], payloads=[1.0],
                   omega=OMEGA)
    L, z = operating_loop("inverse-dynamics", PAPER, qd=q, arm=true, model=model)
    np.testing.assert_allclose(PAPER["ki"] * z, v, rtol=1e-8)   # the integral's state
    for j, w in enumerate(OMEGA):
        s = 1j * w
        A = Mt * s**2 + Gt
        S = A @ np.linalg.inv(A + M * _k(s) - P)
        np.testing.assert_allclose(m.sigma_s[0, 0, j], _sv(S), rtol=1e-4)


def test_s_plus_t_is_the_identity():
    # S and T are formed independently by ct.feedback (I/(I + L), L/(I + L))
    L, _ = operating_loop("inverse-dynamics", {"kd": 5.0, "kp": 8.0, "ki": 2.0},
                          qd=[0.3, 1.1], dqd=[0.5, -0.2], ddqd=[1.0, 0.3],
                          arm=mc.ArmParams().with_payload(0.7), model=mc.ArmParams())
    S, T, *_ = _sensitivities(L, OMEGA)
    for w in (0.05, 0.7, 3.0, 25.0, 300.0):
        total = np.asarray(S(1j * w)) + np.asarray(T(1j * w))
        np.testing.assert_allclose(total, np.eye(2), atol=1e-10)
        # and S really is (I + L)^-1
        np.testing.assert_allclose(np.asarray(S(1j * w)) @ (np.eye(2) + np.asarray(L(1j * w))),
                                   np.eye(2), atol=1e-10)


def test_any_law_and_an_unstable_point():
    # law (b) holding an unknown 1 kg payload at rest at (0, 0.5): the
    # linearisation is unstable (disk margin 0) -- and the nonlinear loop
    # indeed never settles there (checked by simulation)
    from manipctl.model.spec import build_reference
    m = margin_map("lyapunov", configurations=[[0.0, 0.5]], payloads=[0.0, 1.0])
    assert m.stable.tolist() == [[True, False]]
    assert m.disk_margin[0, 0] > 0 and m.disk_margin[0, 1] == 0
    ref = build_reference("setpoint", {"target": [0.0, 0.5]}, 2)
    r = mc.simulate("lyapunov", payload=1.0, t_final=40.0, reference=ref,
                    initial_state=[0.01, 0.5, 0.0, 0.0], disturbance=(0.0, 0.0))
    assert np.abs(r.error[:, -300:]).max() > 0.01
    ok = mc.simulate("lyapunov", payload=0.0, t_final=40.0, reference=ref,
                     initial_state=[0.01, 0.5, 0.0, 0.0], disturbance=(0.0, 0.0))
    assert np.abs(ok.error[:, -300:]).max() < 1e-6


def test_repr_table_json_plot():
    m = margin_map("inverse-dynamics", times=[0.0, 1.0, 3.0], payloads=[0.0, 1.0])
    text = repr(m)
    assert text.startswith("<MarginMap inverse-dynamics: 3 points x 2 payloads "
                           "along the reference") and len(text) < 200
    i, k = m.worst()
    assert m.disk_margin[i, k] == m.disk_margin.min() and m.payloads[k] == 1.0
    assert "disk_margin" in m.table() and len(m.table().splitlines()) == 2 + 6
    d = json.loads(json.dumps(m.to_dict(), allow_nan=False))
    assert d["disk_margin"][i][k] == pytest.approx(m.disk_margin.min())
    # L is strictly proper, |L| ~ kd / w at high frequency: S -> I, T -> 0
    bound = 1.5 * PAPER["kd"] / m.omega[-1]
    np.testing.assert_allclose(m.sigma_s[:, :, -1, :], 1.0, atol=bound)
    assert m.sigma_t[:, :, -1, :].max() < bound
    assert (m.sensitivity_peak >= m.sigma_s[:, :, -1, 0]).all()
    fig = m.plot()
    assert isinstance(fig, matplotlib.figure.Figure) and len(fig.axes) == 2
    import matplotlib.pyplot as plt
    plt.close(fig)


@pytest.mark.parametrize("kw, match", [
    ({"times": [0.0], "configurations": [[0.0, 0.0]]}, "not both"),
    ({"configurations": [[0.0, 0.0, 1.0]]}, "configurations must be a list of 2-vectors"),
    ({"times": [-1.0]}, "times must be finite times >= 0"),
    ({"payloads": [-0.5]}, "payloads must be finite masses >= 0"),
    ({"times": np.linspace(0, 10, 1001), "payloads": [0.0, 1.0]}, "at most 2000"),
])
def test_bad_points(kw, match):
    with pytest.raises(ValueError, match=match):
        margin_map("inverse-dynamics", **kw)


def test_a_law_that_cannot_hold_the_arm_is_refused_naming_the_point():
    # PD plus the model's gravity, no integral: with an unknown payload no
    # state gives the torque at zero error
    with pytest.raises(ValueError, match=r"q\* = \[0.0, 0.5\], payload 1 kg: .*cannot hold"):
        margin_map("pd-gravity", configurations=[[0.0, 0.5]], payloads=[1.0])
    m = margin_map("pd-gravity", configurations=[[0.0, 0.5]])
    assert m.stable.all() and ct.ss(m.loops[0, 0]).ninputs == 2


def test_cli_map_json_is_the_api_map(capsys, tmp_path):
    from manipctl.cli import main
    fig = tmp_path / "map.png"
    assert main(["margins", "--law", "lyapunov", "--map", "--times", "0,2",
                 "--payloads", "0,1", "--json", "--figure", str(fig)]) == 0
    out = json.loads(capsys.readouterr().out)
    ref = margin_map("lyapunov", times=[0.0, 2.0], payloads=[0.0, 1.0]).to_dict()
    assert out == json.loads(json.dumps(ref))
    assert fig.stat().st_size > 0


@pytest.mark.parametrize("argv, says", [
    (["margins", "--times", "0,1"], "--times is an option of --map"),
    (["margins", "--map", "--times", "0,x"], "--times must be a number"),
    (["margins", "--map", "--law", "pd-gravity", "--payloads", "1"],
     "cannot hold the arm"),
])
def test_cli_map_refusals_are_one_line(argv, says, capsys):
    from manipctl.cli import main
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err

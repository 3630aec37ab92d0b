"""Gain tuning against the nonlinear loop (manipctl.design.tune)."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main
from manipctl.design.tune import load_tune, parse_tune, tune_config
from manipctl.sim.batch import sweep

BOUNDS = {"kd": [1.0, 100.0], "kp": [1.0, 1000.0], "ki": [0.1, 2000.0]}
PAYLOADS = [{"payload": p} for p in (0.0, 0.5, 1.0)]


def _routh_exact(g):
    # eq. 6, s^3 + kd s^2 + kp s + ki, with positive gains: stable iff
    # kd kp > ki -- held here in exact rationals, apart from the package's test
    kd, kp, ki = (Fraction(repr(float(g[k]))) for k in ("kd", "kp", "ki"))
    return kd > 0 and kp > 0 and ki > 0 and kd * kp > ki


def _worst(gains_list, t_final=30.0):
    """Worst case over the payloads of max |e| (last 2 s) and peak |u|, by sweep."""
    runs = [g for g in gains_list for _ in PAYLOADS]
    res = sweep("inverse-dynamics", gains=runs,
                payloads=[s["payload"] for _ in gains_list for s in PAYLOADS],
                disturbance=(1.0, 0.5), t_final=t_final, progress=False,
                keep_trajectories=False)
    ok = (res.status == "ok").reshape(len(gains_list), -1).all(axis=1)
    err = res.max_abs_error_last.max(axis=1).reshape(len(gains_list), -1).max(axis=1)
    peak = res.peak_abs_u.max(axis=1).reshape(len(gains_list), -1).max(axis=1)
    return np.where(ok, err, np.inf), np.where(ok, peak, np.inf)


@pytest.mark.slow
def test_tuning_a_beats_the_paper_gains_3x_within_the_torque_limit():
    r = mc.tune("inverse-dynamics", BOUNDS, scenarios=PAYLOADS,
                disturbance=(1.0, 0.5), t_final=30.0, peak_u=60.0, seed=1,
                maxiter=15, popsize=6, polish_evaluations=60)
    # the result's own numbers, checked by independent sweeps
    (paper_err,), _ = _worst([{}])
    (err,), (peak,) = _worst([r.gains])
    assert paper_err == pytest.approx(0.0937, abs=5e-4)    # the issue's 0.094 rad
    assert r.worst_before == pytest.approx(paper_err, rel=1e-12)
    assert r.worst_after == pytest.approx(err, rel=1e-12)
    assert err <= paper_err / 3
    assert peak <= 60.0
    # every simulated gain set passed Routh; some proposals were rejected
    assert r.evaluated and all(_routh_exact(g) for g in r.evaluated)
    assert r.routh_rejected > 0
    # no worse than the best scaling of the paper's poles (s + a)^2 (s + 10 a),
    # i.e. kd = 12 a, kp = 21 a^2, ki = 10 a^3, within the same limit
    a = np.linspace(1.0, 6.0, 26)
    scaled = [{"kd": 12 * x, "kp": 21 * x**2, "ki": 10 * x**3} for x in a]
    e, p = _worst(scaled)
    best_scaled = np.min(np.where(p <= 60.0, e, np.inf))
    assert np.isfinite(best_scaled) and err <= best_scaled


def _small(seed):
    return mc.tune("inverse-dynamics", {"kp": [5.0, 200.0], "ki": [1.0, 500.0]},
                   scenarios=[{"payload": 0.0}, {"payload": 1.0}],
                   disturbance=(1.0, 0.5), t_final=4.0, seed=seed, maxiter=2,
                   popsize=3, polish_evaluations=8, last=1.0)


def test_same_seed_same_gains():
    a, b = _small(7), _small(7)
    assert a.gains == b.gains
    assert a.evaluated == b.evaluated
    assert [g["kd"] for g in a.evaluated] == [12.0] * len(a.evaluated)  # not tuned


def test_routh_rejected_sets_are_never_simulated():
    # kd = 1: stable only where kp > ki; most of this box is not
    r = mc.tune("inverse-dynamics", {"kp": [1.0, 5.0], "ki": [1.0, 50.0]},
                gains={"kd": 1.0}, t_final=3.0, disturbance=(1.0, 0.5), seed=3,
                maxiter=2, popsize=4, polish=False)
    assert r.routh_rejected > len(r.evaluated) > 0
    assert all(_routh_exact(g) for g in r.evaluated)
    assert r.gains["kp"] > r.gains["ki"] and r.gains["kd"] == 1.0


def test_budget_stops_with_the_best_so_far():
    r = mc.tune("inverse-dynamics", {"kp": [5.0, 200.0]}, t_final=3.0,
                disturbance=(1.0, 0.5), seed=0, maxiter=50, popsize=5,
                max_evaluations=7)
    assert r.stopped == "budget" and len(r.evaluated) <= 7
    # the reported gains are the best of those simulated (by their own costs)
    best = min(r.history[-1][1], r.worst_after)
    assert r.worst_after == pytest.approx(best)


def test_over_the_limit_everywhere_is_refused():
    with pytest.raises(ValueError, match="no gain set within the bounds met"):
        mc.tune("inverse-dynamics", {"kp": [100.0, 200.0]}, t_final=2.0,
                peak_u=1.0, seed=0, maxiter=1, popsize=2, polish=False)


def test_config_cli_writes_gains_simulate_reads(tmp_path, capsys):
    cfg = tmp_path / "t.toml"
    cfg.write_text('law = "inverse-dynamics"\n[fixed]\nt_final = 3.0\n'
                   'disturbance = [1.0, 0.5]\n[grid]\npayload = [0.0, 1.0]\n'
                   '[tune]\ngains = {kp = [5.0, 200.0], ki = [1.0, 500.0]}\n'
                   'aggregate = "mean"\nseed = 2\nmaxiter = 2\npopsize = 3\n'
                   'polish_evaluations = 5\n')
    out, saved = tmp_path / "tuned.toml", tmp_path / "r.json"
    assert main(["tune", "--config", str(cfg), "--out", str(out), "--save",
                 str(saved), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "payload=1" in text and "mean over scenarios" in text
    back = load_tune(saved)
    assert back.provenance["law"]["name"] == "inverse-dynamics"
    # the written file (the schema: law, [fixed.gains]): simulate --config
    # reads it, without a deprecation warning, and runs the tuned gains
    capsys.readouterr()
    assert main(["simulate", "--config", str(out), "--t-final", "0.5"]) == 0
    run = capsys.readouterr()
    assert "deprecated" not in run.err
    assert f"kp={back.gains['kp']:g}" in run.out
    from manipctl import _toml
    data = _toml.loads(out.read_text())
    assert data["law"] == "inverse-dynamics"
    assert data["fixed"]["gains"] == pytest.approx(back.gains)
    # the API on the same file: the same seed, the same gains
    assert tune_config(str(cfg)).gains == back.gains
    assert json.loads(saved.read_text())["tune"]["aggregate"] == "mean"


def test_parse_tune_reads_the_issue_example():
    cfg, opts = parse_tune(
        'law = "inverse-dynamics"\n[fixed]\nt_final = 30.0\n'
        'disturbance = [1.0, 0.5]\n[grid]\npayload = [0.0, 0.5, 1.0]\n'
        '[tune]\ngains = {kd = [1.0, 100.0], kp = [1.0, 1000.0], ki = [0.1, 2000.0]}\n'
        'objective = "max_abs_error_last"\naggregate = "max"\npeak_u = 60.0\nseed = 1\n')
    assert cfg.grid == {"payload": (0.0, 0.5, 1.0)}
    assert opts["bounds"] == BOUNDS and opts["peak_u"] == 60.0


def test_weighted_and_trajectory_objectives():
    # itae and integral of u^2 from the trajectories, against a direct simulation
    from manipctl.design.tune import _Problem, _groups_api
    prob = _Problem(mc.get_law("inverse-dynamics"),
                    _groups_api([{}], {"t_final": 2.0, "disturbance": (1.0, 0.5)}, 2),
                    ["default"], {"itae": 1.0, "integral_u2": 2.0}, "max", None, 2.0, {})
    cost, _ = prob.scenario_costs([{"kp": 30.0}])
    res = mc.simulate("inverse-dynamics", {"kp": 30.0}, disturbance=(1.0, 0.5),
                      t_final=2.0, engine="fast")
    itae = max(np.trapezoid(res.t * np.abs(e), res.t) for e in res.error)
    u2 = np.trapezoid(res.u ** 2, res.t, axis=1).sum()
    assert cost[0, 0] == pytest.approx(itae + 2 * u2, rel=1e-9)


def test_repr_plot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    r = _small(1)
    assert repr(r).startswith("<TuneResult inverse-dynamics: kd=12")
    fig = r.plot()
    assert len(fig.axes) == 2
    plt.close(fig)
    fig = r.plot(responses=True)
    assert len(fig.axes) == 3 and len(fig.axes[2].lines) == 2
    plt.close(fig)


def test_a_diverging_scenario_costs_inf_and_is_reported():
    # d = (1000, 500) N m drives the state past state_bound = 20 for every gain
    # set of this box: that scenario diverges, the other does not
    # no gain set then serves every scenario: one line counting the diverged
    with pytest.raises(ValueError, match=r"\d+ diverged"):
        mc.tune("inverse-dynamics", {"kp": [10.0, 30.0]},
                scenarios=[{"disturbance": (1.0, 0.5)},
                           {"disturbance": (1000.0, 500.0)}],
                t_final=3.0, state_bound=20.0, seed=0, maxiter=1, popsize=2,
                polish=False)
    from manipctl.design.tune import _groups_api, _Problem
    prob = _Problem(mc.get_law("inverse-dynamics"),
                    _groups_api([{"disturbance": (1.0, 0.5)},
                                 {"disturbance": (1000.0, 500.0)}],
                                {"t_final": 3.0, "state_bound": 20.0}, 2),
                    ["small", "huge"], {"max_abs_error_last": 1.0}, "max", None,
                    2.0, {})
    cost, peak = prob.scenario_costs([{"kp": 21.0}])
    assert np.isfinite(cost[0, 0]) and cost[0, 1] == np.inf and peak[0, 1] == np.inf


def test_ctrl_c_returns_the_best_so_far():
    # a user objective interrupted once, during the second generation (as a
    # Ctrl-C arrives once); the before/after runs then complete
    calls = {"n": 0}

    def cost(res):
        calls["n"] += 1
        if calls["n"] == 9:
            raise KeyboardInterrupt
        return max(res.summary()["max_abs_error_last"])

    r = mc.tune("inverse-dynamics", {"kp": [5.0, 200.0]}, objective=cost,
                t_final=2.0, disturbance=(1.0, 0.5), seed=0, maxiter=20, popsize=5)
    assert r.stopped == "interrupted"
    assert 0 < len(r.evaluated) < 20 * 5
    # the gains returned are one simulated set, the best search cost so far
    assert r.gains["kp"] in [g["kp"] for g in r.evaluated]
    assert r.history[-1][1] == pytest.approx(r.worst_after, rel=1e-12)

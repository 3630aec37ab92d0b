"""The effect keys (issue 25) in config files and sweep grids.

One table (:mod:`manipctl.sim.effectkeys`) for ``simulate --config``, a
sweep's ``[fixed]`` and its ``[grid]``: each member must be the run the API
gives for the same objects, and a grid over the sample time maps where the
sampled loop of law (a) turns unstable -- held against the exact Jury
verdict of :mod:`manipctl.linear.sampled`.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main
from manipctl.grid import run as grid_run
from manipctl.grid.config import parse_config
from manipctl.grid.plan import make_plan
from manipctl.linear.sampled import sampled_stable
from manipctl.sim.effectkeys import effect_kwargs


def _members(cfg):
    return [cfg.member_values(np.unravel_index(m, cfg.shape))
            for m in range(cfg.size)]


def test_a_grid_over_sample_time_and_kd_finds_the_unstable_members():
    # law (a), kd x T: the sampled loop is unstable where the Jury test
    # says so (T* = 2/kd for these gains: 0.25 s at kd = 8, 0.125 s at
    # kd = 16); 20 s is 100+ samples, enough for the |z| > 1 member to leave
    # the state bound and for the others to decay
    cfg = parse_config("""
        law = "inverse-dynamics"
        engine = "auto"
        [fixed]
        t_final = 20.0
        output_rate = 10.0
        [grid]
        kd = [8.0, 16.0]
        sample_time = [0.1, 0.2]
    """)
    plan = make_plan(cfg)
    assert plan.engine == "block"   # a digital law runs on the block engine
    rec = grid_run.run_chunk(cfg, plan.engine, np.arange(cfg.size))
    verdicts = [sampled_stable(v["kd"], 21.0, 10.0,
                               sample_time=v["sample_time"])
                for v in _members(cfg)]
    assert verdicts == [True, True, True, False]   # the grid spans the limit
    assert [s == "ok" for s in rec["status"]] == verdicts
    assert [s == "diverged" for s in rec["status"]] == [not v for v in verdicts]


def test_a_grid_member_with_effects_is_the_api_run():
    cfg = parse_config("""
        law = "inverse-dynamics"
        [fixed]
        t_final = 0.4
        sample_time = 0.004
        delay = true
        torque_limit = [40.0, 20.0]
        anti_windup = "conditional"
        friction = {viscous = 0.1, coulomb = 0.2}
        quantization = 2048
        velocity = "estimated:0.01"
        [grid]
        noise = [0.0, 1e-3]
        seed = [1, 2]
    """)
    rec = grid_run.run_chunk(cfg, "block", np.arange(cfg.size))
    for m, v in enumerate(_members(cfg)):
        res = mc.simulate(
            "inverse-dynamics", t_final=0.4, sample_time=0.004, delay=True,
            actuator=mc.Actuator(torque_limit=(40.0, 20.0)),
            anti_windup=mc.AntiWindup("conditional"),
            friction=mc.Friction(viscous=0.1, coulomb=0.2),
            sensors=mc.Sensors(quantization=2048, noise=v["noise"],
                               seed=v["seed"], velocity="estimated",
                               velocity_filter=0.01),
            t_eval=np.append(np.arange(40) / 100.0, 0.4))
        assert rec["status"][m] == "ok"
        last = res.t >= 0.4 - 2.0
        assert np.allclose(rec["max_abs_error_last"][m],
                           np.max(np.abs(res.error[:, last]), axis=1),
                           rtol=1e-12, atol=0)
    # the seed matters only with noise
    e = rec["max_abs_error_last"]
    assert np.array_equal(e[0], e[1]) and not np.array_equal(e[2], e[3])


@pytest.mark.parametrize("table, phrase", [
    ("[fixed]\nnoise = -1.0\n[grid]\nkd = [12.0]", "fixed.noise: noise"),
    ("[fixed]\nquantization = 0\n[grid]\nkd = [12.0]", "positive counts"),
    ("[fixed]\nvelocity = 'guess'\n[grid]\nkd = [12.0]", "velocity takes"),
    ("[fixed]\nfriction = {visc = 1.0}\n[grid]\nkd = [12.0]",
     "friction: unknown key"),
    ("[fixed]\ntorque_limit = [1.0, 2.0, 3.0]\n[grid]\nkd = [12.0]",
     "one number or 2"),
    ("[fixed]\ndelay = 1\n[grid]\nkd = [12.0]", "delay must be true or false"),
    ("[grid]\nsample_time = [0.01, -0.01]", "must be positive"),
    ("[grid]\nquantization = [100, 0]", "positive counts"),
    ("[grid]\ntorque_limit = [[1.0, 2.0]]", "give per-joint values in"),
    ("[fixed]\nnoise = 1e-3\n[grid]\nnoise = [0.0]", "is also a grid key"),
    ("[fixed]\nnoise = 1e-3\n[grid]\nkd = [12.0]", "give a sample_time"),
])
def test_bad_effect_keys_are_one_line(table, phrase):
    text = 'law = "inverse-dynamics"\n' + table + "\n"
    with pytest.raises((TypeError, ValueError), match=phrase) as info:
        make_plan(parse_config(text))
    assert "\n" not in str(info.value)


def test_simulate_config_takes_the_effect_keys(tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text('t-final = 0.3\nsample-time = 0.005\ndelay = true\n'
                   'torque-limit = 30\nnoise = 1e-3\nseed = 5\n'
                   'quantization = 4096\nvelocity = "estimated:0.02"\n'
                   'friction = {viscous = 0.5}\n')
    out = tmp_path / "run.csv"
    status = main(["simulate", "--config", str(cfg), "--csv", str(out)])
    err = capsys.readouterr().err
    assert status == 0, err
    lines = out.read_text().splitlines()
    scen = json.loads(next(c for c in lines if c.startswith("# scenario: "))
                      [len("# scenario: "):])
    assert scen["delay"] is True
    assert scen["sensors"] == {"type": "Sensors", "quantization": [4096],
                               "noise": [0.001], "seed": 5,
                               "velocity": "estimated",
                               "velocity_filter": 0.02}
    assert scen["friction"]["viscous"] == 0.5
    # the CSV is the API's run with the same objects
    res = mc.simulate("inverse-dynamics", t_final=0.3, sample_time=0.005,
                      delay=True, **effect_kwargs(
                          {"torque_limit": [30.0], "noise": [1e-3], "seed": 5,
                           "quantization": [4096],
                           "velocity": "estimated:0.02",
                           "friction": {"viscous": 0.5}}),
                      t_eval=np.append(np.arange(30) / 100.0, 0.3))
    rows = np.array([[float(x) for x in ln.split(",")] for ln in lines
                     if ln and not ln.startswith("#") and not ln.startswith("t")])
    # the CSV's 10 significant digits
    assert np.allclose(rows[:, 1:3], res.q.T, rtol=1e-9, atol=1e-12)


def test_effect_kwargs_refuses_an_unknown_key():
    with pytest.raises(ValueError, match="unknown effect key 'colour'"):
        effect_kwargs({"colour": 1})


def test_every_actuator_key_in_a_config_is_the_api_run(tmp_path, capsys):
    # rate_limit and torque_lag build the one Actuator with torque_limit,
    # in simulate --config as in a sweep's [fixed]
    cfg = tmp_path / "run.toml"
    cfg.write_text('law = "inverse-dynamics"\n[fixed]\nt_final = 0.3\n'
                   'disturbance = [1.0, 0.5]\ntorque_limit = [30.0, 10.0]\n'
                   'rate_limit = [400.0, 200.0]\ntorque_lag = 0.01\n')
    out = tmp_path / "run.csv"
    status = main(["simulate", "--config", str(cfg), "--csv", str(out)])
    assert status == 0, capsys.readouterr().err
    lines = out.read_text().splitlines()
    scen = json.loads(next(c for c in lines if c.startswith("# scenario: "))
                      [len("# scenario: "):])
    assert scen["actuator"] == {"type": "Actuator", "torque_limit": [30.0, 10.0],
                                "rate_limit": [400.0, 200.0],
                                "torque_lag": 0.01}
    res = mc.simulate("inverse-dynamics", t_final=0.3, disturbance=(1.0, 0.5),
                      actuator=mc.Actuator(torque_limit=(30.0, 10.0),
                                           rate_limit=(400.0, 200.0),
                                           torque_lag=0.01),
                      t_eval=np.append(np.arange(30) / 100.0, 0.3))
    rows = np.array([[float(x) for x in ln.split(",")] for ln in lines
                     if ln and not ln.startswith("#") and not ln.startswith("t")])
    # the CSV's 10 significant digits; the lag and the rate limit bind
    # (else a run without them would pass too)
    assert np.allclose(rows[:, 1:3], res.q.T, rtol=1e-9, atol=1e-12)
    plain = mc.simulate("inverse-dynamics", t_final=0.3,
                        disturbance=(1.0, 0.5),
                        actuator=mc.Actuator(torque_limit=(30.0, 10.0)),
                        t_eval=res.t)
    assert np.max(np.abs(plain.q - res.q)) > 1e-4


def test_a_grid_over_the_actuator_keys_is_the_api_run():
    cfg = parse_config("""
        law = "inverse-dynamics"
        [fixed]
        t_final = 0.4
        torque_limit = 30.0
        [grid]
        rate_limit = [100.0, 400.0]
        torque_lag = [0.005, 0.02]
    """)
    plan = make_plan(cfg)
    rec = grid_run.run_chunk(cfg, plan.engine, np.arange(cfg.size))
    errors = []
    for m, v in enumerate(_members(cfg)):
        res = mc.simulate(
            "inverse-dynamics", t_final=0.4, engine=plan.engine,
            actuator=mc.Actuator(torque_limit=30.0, rate_limit=v["rate_limit"],
                                 torque_lag=v["torque_lag"]),
            t_eval=np.append(np.arange(40) / 100.0, 0.4))
        assert rec["status"][m] == "ok"
        np.testing.assert_allclose(rec["max_abs_error_last"][m],
                                   np.max(np.abs(res.error), axis=1),
                                   rtol=1e-12, atol=0)
        errors.append(tuple(rec["max_abs_error_last"][m]))
    assert len(set(errors)) == 4   # each key changes the run


def test_a_grid_over_noise_on_the_fast_engine_is_refused_in_one_line():
    # a sweep's compiled kernel gets no per-run noise array: engine = fast
    # is refused, engine = auto runs such a grid on the block engine
    text = """
        law = "inverse-dynamics"
        engine = "{engine}"
        [fixed]
        t_final = 0.2
        sample_time = 0.005
        [grid]
        noise = [1e-4, 1e-3]
    """
    with pytest.raises(ValueError, match="a sweep runs no sensors") as info:
        make_plan(parse_config(text.format(engine="fast")))
    assert "\n" not in str(info.value)
    assert make_plan(parse_config(text.format(engine="auto"))).engine == "block"

"""Every option of the command line reaches the API's validator (issues 21, 22).

The command line owns only the number grammar; every rule on a value is
the API's.  The walk below takes each numeric option of ``simulate`` and a
battery of values at the edges (zero, negative zero, negative, NaN,
infinities, overflow, the tiniest and a huge number) and holds the command
line to the API: the command refuses a value (exit 2, one line on stderr,
no traceback) exactly when the API refuses it, and never ends in an
internal error.  Other commands' numeric options are walked with values
that no option accepts.
"""

import argparse
import csv
import math
import warnings

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import build_parser, main
from manipctl.model.spec import build_reference
from manipctl.sim.scenario import output_times

#: Values at the edges of every numeric rule.
EDGES = ("0", "-0", "-1", "nan", "inf", "-inf", "1e400", "1e-300", "1e300")

T = 0.05   # the horizon of every run the walk starts (s)


def _whole(x):
    """A whole float as the int the command line's integer grammar reads."""
    return int(x) if math.isfinite(x) and x == int(x) else x


def _scenario(**kw):
    kw.setdefault("t_final", T)
    return lambda: mc.make_scenario(kw.pop("controller", "inverse-dynamics"),
                                    kw.pop("gains", None), **kw)


#: simulate's numeric options: argv for a value, and the API call that
#: validates the same value.  Each option of the parser is here or in
#: NOT_NUMERIC, so a new option cannot escape the walk.
NUMERIC = {
    "--t-final": (lambda v: ["--t-final", v],
                  lambda x: _scenario(t_final=x)),
    "--payload": (lambda v: ["--payload", v], lambda x: _scenario(payload=x)),
    "--sample-time": (
        lambda v: ["--law", "discontinuous", "--sample-time", v],
        lambda x: _scenario(controller="discontinuous", sample_time=x)),
    "--rtol": (lambda v: ["--rtol", v], lambda x: _scenario(rtol=x)),
    "--atol": (lambda v: ["--atol", v], lambda x: _scenario(atol=x)),
    "--disturbance": (lambda v: ["--disturbance", v, "0"],
                      lambda x: _scenario(disturbance=(x, 0.0))),
    "--initial-state": (lambda v: ["--initial-state", v, "0", "0", "0"],
                        lambda x: _scenario(initial_state=(x, 0, 0, 0))),
    # the API's output grid is t_eval; the command derives it from the rate
    "--output-rate": (lambda v: ["--output-rate", v],
                      lambda x: lambda: output_times(T, x)),
    # issue 25: the effects (the API's objects validate them)
    "--torque-limit": (lambda v: ["--torque-limit", v],
                       lambda x: lambda: _scenario(
                           actuator=mc.Actuator(torque_limit=x))()),
    # the sensors (they need a sample time, given here)
    "--noise": (lambda v: ["--sample-time", "0.01", "--noise", v],
                lambda x: lambda: _scenario(sample_time=0.01,
                                            sensors=mc.Sensors(noise=x))()),
    "--seed": (lambda v: ["--sample-time", "0.01", "--noise", "1e-3",
                          "--seed", v],
               lambda x: lambda: _scenario(sample_time=0.01, sensors=mc.Sensors(
                   noise=1e-3, seed=_whole(x)))()),
    "--quantization": (lambda v: ["--sample-time", "0.01",
                                  "--quantization", v],
                       lambda x: lambda: _scenario(
                           sample_time=0.01,
                           sensors=mc.Sensors(quantization=_whole(x)))()),
    "--velocity": (lambda v: ["--sample-time", "0.01", "--velocity",
                              f"estimated:{v}"],
                   lambda x: lambda: _scenario(
                       sample_time=0.01, sensors=mc.Sensors(
                           velocity="estimated", velocity_filter=x))()),
    "--rate-limit": (lambda v: ["--rate-limit", v],
                     lambda x: lambda: _scenario(
                         actuator=mc.Actuator(rate_limit=x))()),
    "--torque-lag": (lambda v: ["--torque-lag", v],
                     lambda x: lambda: _scenario(
                         actuator=mc.Actuator(torque_lag=x))()),
}
for _k in ("viscous", "coulomb", "width", "stribeck", "stribeck_velocity"):
    NUMERIC[f"--friction {_k}"] = (
        lambda v, k=_k: ["--friction", f"{k}={v}"],
        lambda x, k=_k: lambda: _scenario(friction=mc.Friction(**{k: x}))())
for _g in ("kd", "kp", "ki"):
    NUMERIC[f"--gains {_g}"] = (
        lambda v, g=_g: ["--gains", f"{g}={v}"],
        lambda x, g=_g: _scenario(gains={g: x}))
for _k, _field in (("m2", "m2"), ("l1", "l1"), ("lc2", "lc2"), ("I1", "I1"),
                   ("g", "g")):
    NUMERIC[f"--arm {_k}"] = (
        lambda v, k=_k: ["--arm", f"{k}={v}"],
        lambda x, f=_field: lambda: _scenario(arm=mc.ArmParams(**{f: x}))())
for _kind, _p, _vector in (("setpoint", "target", True),
                           ("sinusoid", "omega", True),
                           ("sinusoid", "amplitude", True),
                           ("quintic", "duration", False),
                           ("quintic", "t0", False)):
    NUMERIC[f"--reference {_kind} {_p}"] = (
        lambda v, kind=_kind, p=_p: ["--reference", f"{kind}:{p}={v}"],
        lambda x, kind=_kind, p=_p, vec=_vector: lambda: _scenario(
            reference=build_reference(kind, {p: [x, x] if vec else x}, 2))())

#: simulate's options that take no number (each checked elsewhere).
NOT_NUMERIC = {"--law", "--controller", "--engine", "--links", "--config", "--csv",
               "--plot", "--save", "--help", "--delay", "--anti-windup"}


def _options(command):
    parser = build_parser()
    sub = next(a for a in parser._actions
               if isinstance(a, argparse._SubParsersAction))
    return sub.choices[command]._actions


def test_every_simulate_option_is_walked():
    seen = {a.option_strings[-1] for a in _options("simulate")
            if a.option_strings}
    walked = {k.split()[0] for k in NUMERIC}
    assert seen == walked | NOT_NUMERIC, seen ^ (walked | NOT_NUMERIC)


def _api_refuses(call):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            call()
    except (ValueError, TypeError) as exc:
        return str(exc)
    return None


@pytest.mark.parametrize("value", EDGES)
@pytest.mark.parametrize("option", sorted(NUMERIC))
def test_simulate_refuses_exactly_what_the_api_refuses(option, value, capsys):
    argv_of, api_of = NUMERIC[option]
    refusal = _api_refuses(api_of(float(value)))
    argv = ["simulate", *argv_of(value)]
    if option != "--t-final":
        argv += ["--t-final", str(T)]
    status = main(argv)
    out, err = capsys.readouterr()
    assert "internal error" not in err and "Traceback" not in err, err
    if refusal is not None:
        lines = err.strip().splitlines()
        assert status == 2, (argv, refusal, out, err)
        assert len(lines) == 1 and lines[0].startswith("manipctl"), err
    else:
        # accepted by the API: the command runs it (exit 1 only if the
        # run diverged, which it reports on stdout)
        assert status in (0, 1), (argv, err)
        assert status == 0 or "DIVERGED" in out, (argv, out, err)


def test_sample_time_zero_was_a_zero_division(capsys):
    # issue 21: '--controller discontinuous --sample-time 0' ended in
    # "internal error (ZeroDivisionError)"; it is the API's refusal now
    status = main(["simulate", "--law", "discontinuous",
                   "--sample-time", "0", "--t-final", str(T)])
    err = capsys.readouterr().err
    assert status == 2
    assert err.strip() == ("manipctl: error: sample_time must be positive, "
                           "got 0.0")
    with pytest.raises(ValueError, match="sample_time must be positive"):
        mc.simulate("discontinuous", sample_time=0, t_final=T)


#: Numeric options of the other commands (argv of a bad value), each
#: checked to exist in its parser so that the table cannot rot.
OTHER = {
    ("errortf", "--kd"): lambda v: ["errortf", "--kd", v],
    ("errortf", "--kp"): lambda v: ["errortf", "--kp", v],
    ("errortf", "--ki"): lambda v: ["errortf", "--ki", v],
    ("errortf", "--gains"): lambda v: ["errortf", "--law", "lyapunov",
                                      "--gains", f"kd={v}"],
    ("errortf", "--q-star"): lambda v: ["errortf", "--law", "lyapunov",
                                       "--q-star", v, "0"],
    ("compare", "--disturbance"): lambda v: ["compare", "--disturbance", v, "0"],
    ("compare", "--delta"): lambda v: ["compare", "--delta", v, "0"],
    ("compare", "--gains"): lambda v: ["compare", "--gains", f"kp={v}"],
    ("routh", "--gains"): lambda v: ["routh", "--law",
                                     "inverse-dynamics", "--gains", f"kp={v}"],
    ("place", "--poles"): lambda v: ["place", "--poles", v, "-2", "-3"],
    ("place", "--t-final"): lambda v: ["place", "--poles", "-1", "-2", "-3",
                                       "--t-final", v],
    ("region", "--points"): lambda v: ["region", "--points", v],
    ("region", "--grid"): lambda v: ["region", "--grid", v],
    ("region", "--t-final"): lambda v: ["region", "--points", "1",
                                        "--t-final", v],
    ("region", "--fixed"): lambda v: ["region", "--fixed", f"kd={v}"],
    ("region", "--range"): lambda v: ["region", "--range", f"kp={v}:40"],
    ("reproduce", "--jobs"): lambda v: ["reproduce", "--jobs", v],
    ("reproduce", "--links"): lambda v: ["reproduce", "--links", v],
    ("reproduce", "--payload"): lambda v: ["reproduce", "--payload", v],
    ("reproduce", "--disturbance"): lambda v: ["reproduce", "--disturbance",
                                               v, "0"],
    ("simulate", "--links"): lambda v: ["simulate", "--links", v],
}

#: Values no numeric option accepts: refused before any work is done.
NEVER = ("nan", "-inf", "1e400", "abc", "1_0", "")


def test_other_table_names_real_options():
    for command, option in OTHER:
        names = {s for a in _options(command) for s in a.option_strings}
        assert option in names, (command, option)


@pytest.mark.parametrize("value", NEVER)
@pytest.mark.parametrize("key", sorted(OTHER), ids="-".join)
def test_other_commands_refuse_bad_numbers_in_one_line(key, value, capsys,
                                                       tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)   # reproduce writes nothing here, but if
    status = main(OTHER[key](value))
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert status == 2, (key, value, out, err)
    assert len(lines) == 1 and "Traceback" not in err, err
    assert "internal error" not in err, err
    assert not list(tmp_path.iterdir()), "a refused command wrote files"


def test_region_t_final_without_simulation_has_no_effect(capsys, tmp_path,
                                                         monkeypatch):
    # '--t-final' only sets the horizon of simulated points: without
    # --points or --grid it did nothing, silently (and '' read as the default)
    monkeypatch.chdir(tmp_path)
    status = main(["region", "--t-final", "5"])
    err = capsys.readouterr().err
    assert status == 2 and "--t-final has no effect" in err
    assert not list(tmp_path.iterdir())


# -- a sample time given to a law that is not sampled (issue 21) -------------
# It was silently ignored (issue 21), then refused; since issue 25 it runs the
# law as a digital controller (zero-order hold at that period).

@pytest.mark.parametrize("argv", [
    ["--law", "inverse-dynamics", "--sample-time", "0.025"],
    ["--law", "discontinuous", "--gains", "eps=0.1",
     "--sample-time", "0.01"],
])
def test_cli_runs_any_law_at_the_sample_time_given(argv, capsys, tmp_path):
    out = tmp_path / "run.csv"
    status = main(["simulate", *argv, "--t-final", str(T), "--output-rate",
                   "1000", "--csv", str(out)])
    _, err = capsys.readouterr()
    assert status == 0, err
    with open(out) as fh:
        rows = [r for r in csv.reader(fh) if not r[0].startswith("#")]
    t = np.array([float(r[0]) for r in rows[1:]])
    u1 = np.array([float(r[rows[0].index("u1")]) for r in rows[1:]])
    period = float(argv[-1])
    # the torque is held over each sample interval [k T, (k+1) T)
    k = np.floor(t / period + 1e-9)
    for sample in np.unique(k):
        assert np.all(u1[k == sample] == u1[k == sample][0])
    assert np.unique(u1).size > 1


def test_api_runs_any_law_at_the_sample_time_given():
    assert mc.simulate("lyapunov", sample_time=0.01, t_final=T).engine == \
        "block-sampled"
    assert mc.make_scenario("discontinuous", {"eps": 0.2}, sample_time=0.01).sampled
    assert not mc.make_scenario("discontinuous", {"eps": 0.2}).sampled
    # not given: the default period, used only by a sampled law
    assert mc.make_scenario("discontinuous").sample_time == 1e-3
    assert mc.make_scenario("inverse-dynamics").sample_time == 1e-3
    assert not mc.make_scenario("inverse-dynamics").sampled


def test_the_law_object_decides_not_its_name():
    # a user law that declares itself sampled is sampled without a sample
    # time given, whatever its name; one that does not is continuous, even
    # if named like (c)
    @mc.control_law(name="my-sampled-pd", gains={"kp": 20.0, "kd": 8.0},
                    sampled=lambda k: True)
    def sampled_pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)

    @mc.control_law(name="discontinuous-look-alike", gains={"kp": 20.0})
    def look_alike(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return k.kp * (qd - q)

    ts = 0.01
    res = mc.simulate(sampled_pd, sample_time=ts, t_final=0.1,
                      t_eval=[0.0, 0.004, 0.008, 0.012, 0.016, 0.02])
    assert res.engine == "block-sampled"
    # zero-order hold at the period given: the torque is held over each
    # sample interval [k ts, (k+1) ts) and changes from one to the next
    assert (res.u[:, 0] == res.u[:, 1]).all() and (res.u[:, 1] == res.u[:, 2]).all()
    assert (res.u[:, 3] == res.u[:, 4]).all() and (res.u[:, 2] != res.u[:, 3]).any()
    assert mc.simulate(sampled_pd, t_final=0.02).engine == "block-sampled"
    assert mc.simulate(look_alike, t_final=0.02).engine == "block"


def test_a_sampled_law_runs_at_the_period_the_cli_gives(tmp_path, capsys):
    out = tmp_path / "run.csv"
    status = main(["simulate", "--law", "discontinuous", "--sample-time",
                   "0.02", "--t-final", "0.1", "--csv", str(out)])
    assert status == 0, capsys.readouterr().err
    rows = [ln.split(",") for ln in out.read_text().splitlines()
            if not ln.startswith("#")][1:]
    # the default output rate of a sampled law is its sample rate, 1/Ts
    times = [float(r[0]) for r in rows]
    assert times == pytest.approx([0.0, 0.02, 0.04, 0.06, 0.08, 0.1])

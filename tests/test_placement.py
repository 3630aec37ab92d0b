"""Tests of manipctl.design.placement: pole placement for controllers (a) and (b)."""

import argparse
import json

import control as ct
import numpy as np
import pytest

import manipctl as mc
from manipctl.cli.design import add_place_parser
from manipctl.design import (gains_from_poles, lyapunov_characteristic_polynomial,
                             lyapunov_closed_loop_poles, lyapunov_gains_from_poles,
                             poles_from_gains, poles_from_spec, verify_gains)


def sorted_poles(p):
    p = np.asarray(p, dtype=complex)
    return p[np.lexsort((p.imag.round(8), p.real.round(8)))]


def test_paper_gains():
    assert gains_from_poles([-1, -1, -10]) == {"kd": 12.0, "kp": 21.0, "ki": 10.0}


def random_stable_sets(n, seed):
    rng = np.random.default_rng(seed)
    sets = []
    for k in range(n):
        if k % 2:
            a, b, c = -rng.uniform(0.1, 20, 3)
            sets.append([a, b, c])
        else:
            re, im, c = -rng.uniform(0.1, 20), rng.uniform(0.1, 20), -rng.uniform(0.1, 20)
            sets.append([complex(re, im), complex(re, -im), c])
    return sets


@pytest.mark.parametrize("poles", random_stable_sets(20, 1))
def test_round_trip_random_stable_sets(poles):
    g = gains_from_poles(poles)
    # independent: numpy's polynomial from roots
    assert np.allclose([g["kd"], g["kp"], g["ki"]], np.real(np.poly(poles))[1:], rtol=1e-12)
    assert np.allclose(sorted_poles(poles_from_gains(**g)), sorted_poles(poles), atol=1e-6)
    assert mc.design.routh_array([1, g["kd"], g["kp"], g["ki"]]).is_stable


@pytest.mark.parametrize("poles,match", [
    ([-1, -1], "exactly 3"), ([-1, -1, -1, -1], "exactly 3"),
    ([-1 + 2j, -1 - 1j, -3], "conjugate"), ([-1 + 2j, -2, -3], "conjugate"),
    ([1, -1, -1], "right half-plane"), ([2j, -2j, -1], "imaginary axis"),
    ([0, -1, -1], "imaginary axis"), ([np.nan, -1, -1], "not finite"),
    ([np.inf, -1, -1], "not finite")])
def test_invalid_pole_sets(poles, match):
    with pytest.raises(ValueError, match=match):
        gains_from_poles(poles)


@pytest.mark.parametrize("bad", ["-1 -1 -10", [None, -1, -1], [True, -1, -1]])
def test_pole_types(bad):
    with pytest.raises(TypeError):
        gains_from_poles(bad)


@pytest.mark.parametrize("zeta,wn", [(0.3, 2.0), (0.7, 1.0), (1.0, 3.0), (1.5, 2.0)])
def test_spec_zeta_wn(zeta, wn):
    p = poles_from_spec(zeta=zeta, wn=wn, third_pole_ratio=6)
    pair, third = p[:2], p[2]
    assert np.isclose(np.prod(pair).real, wn**2) and np.isclose(-np.sum(pair).real, 2 * zeta * wn)
    assert np.isclose(third.real, -6 * zeta * wn)
    assert gains_from_poles(p)["ki"] > 0


@pytest.mark.parametrize("ts,os_", [(2.0, 0.05), (4.0, 0.2), (1.0, 0.0)])
def test_spec_settling_overshoot_against_step_response(ts, os_):
    p = poles_from_spec(settling_time=ts, overshoot=os_, third_pole_ratio=5)
    pair = p[:2]
    wn2, two_zw = np.prod(pair).real, -np.sum(pair).real
    info = ct.step_info(ct.tf([wn2], [1, two_zw, wn2]), SettlingTimeThreshold=0.02)
    assert info["Overshoot"] == pytest.approx(100 * os_, abs=0.3)
    zeta = two_zw / (2 * np.sqrt(wn2))
    assert 4 / (zeta * np.sqrt(wn2)) == pytest.approx(ts)


def test_prototypes():
    w = 2.0
    g = gains_from_poles(poles_from_spec(prototype="itae", wn=w))
    assert np.allclose([g["kd"], g["kp"], g["ki"]], [1.75 * w, 2.15 * w**2, w**3])
    g = gains_from_poles(poles_from_spec(prototype="butterworth", wn=w))
    assert np.allclose([g["kd"], g["kp"], g["ki"]], [2 * w, 2 * w**2, w**3])
    assert np.allclose(np.abs(poles_from_spec(prototype="butterworth", wn=w)), w)
    assert np.allclose(poles_from_spec(prototype="binomial", wn=w), -w)


@pytest.mark.parametrize("kwargs", [{}, {"zeta": 0.5}, {"zeta": 0.5, "wn": 1, "prototype": "itae"},
                                    {"settling_time": 1.0}, {"settling_time": 1, "overshoot": 1.2},
                                    {"prototype": "itae"}, {"prototype": "nope", "wn": 1},
                                    {"zeta": -1, "wn": 1}, {"zeta": 0.5, "wn": float("inf")}])
def test_spec_errors(kwargs):
    with pytest.raises(ValueError):
        poles_from_spec(**kwargs)


# --- controller (b) ---------------------------------------------------------
def local_mass_matrix(q2, m1=1.0, m2=1.0, l1=0.5, lc1=0.25, lc2=0.25, I1=0.25, I2=0.25):
    a1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2) + I1 + I2
    a2 = m2 * l1 * lc2
    a3 = m2 * lc2**2 + I2
    return np.array([[a1 + 2 * a2 * np.cos(q2), a3 + a2 * np.cos(q2)],
                     [a3 + a2 * np.cos(q2), a3]])


def frozen_state_matrix(d, kd, ki, lam):
    """Independent 6-state model: e' = -lam e + sigma, D sigma' = -kd sigma - ki z, z' = sigma."""
    dinv = np.linalg.inv(d)
    z2, i2 = np.zeros((2, 2)), np.eye(2)
    return np.block([[-lam * i2, i2, z2], [z2, -kd * dinv, -ki * dinv], [z2, i2, z2]])


def test_lyapunov_paper_gains_identity_model():
    assert lyapunov_gains_from_poles([-1, -1, -2], model=np.eye(2)) == \
        {"kd": 2.0, "ki": 1.0, "lam": 2.0}


@pytest.mark.parametrize("q2", [0.0, 0.5, 1.3, np.pi / 2])
@pytest.mark.parametrize("choice", ["max", "min", "mean"])
def test_lyapunov_design_places_the_pair_and_lambda(q2, choice):
    poles = [-1 + 1j, -1 - 1j, -3.0]
    g = lyapunov_gains_from_poles(poles, q_star=(0.0, q2), eigenvalue=choice)
    d = local_mass_matrix(q2)
    eig = np.linalg.eigvals(frozen_state_matrix(d, g["kd"], g["ki"], g["lam"]))
    # the pair is exact only when designed for an actual eigenvalue of D*
    for p in (poles if choice != "mean" else poles[2:]):
        assert np.min(np.abs(eig - p)) < 1e-6
    assert np.all(eig.real < 0)
    # the polynomial form det(D s^2 + kd s + ki) (s + lam)^2 has the same roots
    c = lyapunov_characteristic_polynomial(g["kd"], g["ki"], g["lam"], q_star=(0.0, q2))
    assert np.allclose(sorted_poles(np.roots(c)), sorted_poles(eig), atol=1e-5)
    out = lyapunov_closed_loop_poles(g["kd"], g["ki"], g["lam"], q_star=(0.0, q2))
    assert np.allclose(sorted_poles(out["all"]), sorted_poles(eig), atol=1e-5)
    m = {"max": max, "min": min, "mean": np.mean}[choice](np.linalg.eigvalsh(d))
    assert g["kd"] == pytest.approx(2 * m) and g["ki"] == pytest.approx(2 * m)


def test_lyapunov_mass_matrix_matches_table_one():
    for q2 in (0.0, 0.7):
        assert np.allclose(mc.mass_matrix(mc.ArmParams(), (0.0, q2)), local_mass_matrix(q2))


@pytest.mark.parametrize("poles,kw", [([-1, -1], {}), ([-1 + 1j, -1 - 1j, -2 + 1j], {}),
                                      ([-1, 1, -2], {}), ([-1, -1, -2], {"eigenvalue": "x"}),
                                      ([-1, -1, -2], {"model": [[1, 2], [2, 1]]}),
                                      ([-1, -1, -2], {"model": [[1, 0], [1, 1]]})])
def test_lyapunov_errors(poles, kw):
    with pytest.raises(ValueError):
        lyapunov_gains_from_poles(poles, **kw)


def test_lyapunov_design_simulates_stable():
    g = lyapunov_gains_from_poles([-1.5, -1.5, -2.0])
    res = mc.simulate("lyapunov", gains=g, disturbance=(1.0, 0.5), t_final=15.0)
    assert not res.diverged
    e = np.abs(res.error)
    assert e[:, -100:].max() < 0.05 < e.max()


# --- verification -------------------------------------------------------------
def test_verify_paper_gains():
    rep = verify_gains(12, 21, 10)
    assert rep.ok and rep.simulated and rep.sim_stable and rep.routh.is_stable
    assert rep.final_error < 1e-2 and "stable" in str(rep)


def test_verify_unstable_gains():
    rep = verify_gains(1, 1, 5)          # ki > kd kp: Routh unstable
    assert not rep.ok and rep.routh.rhp == 2 and rep.sim_stable is False


def test_verify_without_simulation():
    rep = verify_gains(12, 21, 10, simulate=False)
    assert rep.ok and not rep.simulated and rep.final_error is None
    with pytest.raises(ValueError):
        verify_gains(np.nan, 1, 1)


# --- CLI handler ----------------------------------------------------------
def _place(capsys, *argv):
    p = argparse.ArgumentParser()
    add_place_parser(p.add_subparsers())
    args = p.parse_args(["place", *argv])
    assert args.func(args) == 0
    return capsys.readouterr().out


def _gains(out):
    return {k: out[k] for k in ("kd", "kp", "ki")}


def _strict_json(text):
    """json.loads that refuses NaN / Infinity (not JSON)."""
    def refuse(name):
        raise ValueError(f"{name} is not valid JSON")
    return json.loads(text, parse_constant=refuse)


def test_cli_place_paper(capsys):
    out = _strict_json(_place(capsys, "--poles", "-1", "-1", "-10", "--json"))
    assert _gains(out) == {"kd": 12, "kp": 21, "ki": 10}
    text = _place(capsys, "--poles", "-1", "-1", "-10")
    assert "kd = 12" in text and "verified: Routh says stable" in text and "decays" in text


def test_cli_place_complex(capsys):
    out = json.loads(_place(capsys, "--poles", "-1+2j", "-1-2j", "-4", "--json"))
    assert _gains(out) == {"kd": 6, "kp": 13, "ki": 20}
    out = json.loads(_place(capsys, "--poles", "-1+2j,-1-2j,-4", "--json"))
    assert _gains(out) == {"kd": 6, "kp": 13, "ki": 20}


# --- regression: place verifies (Routh + simulation) and prints the verdict ----
def test_cli_place_runs_verification(capsys, monkeypatch):
    import manipctl.design.placement as placement
    calls = []
    real = placement.verify_law_gains

    def spy(*args, **kwargs):
        calls.append((args, kwargs))
        return real(*args, **kwargs)
    monkeypatch.setattr(placement, "verify_law_gains", spy)
    out = _strict_json(_place(capsys, "--poles", "-1", "-1", "-10", "--json"))
    assert any(kw.get("simulate", True) for _, kw in calls)       # a simulation ran
    assert calls and all(args[1] == {"kd": 12.0, "kp": 21.0, "ki": 10.0}
                         for args, _ in calls)                    # on the printed gains
    v = out["verified"]
    assert v["routh"] == "stable" and v["simulated"] == "decays" and v["ok"] is True
    assert v["t_final"] == 10.0 and v["diverged"] is False
    assert 0 <= v["final_error"] < 1e-2 and v["peak_error"] == pytest.approx(0.5)


def test_cli_place_t_final(capsys):
    out = _strict_json(_place(capsys, "--poles", "-1", "-1", "-10", "--json",
                              "--t-final", "3"))
    assert out["verified"]["t_final"] == 3.0
    p = argparse.ArgumentParser()
    add_place_parser(p.add_subparsers())
    for bad in ("0", "-1", "nan"):
        args = p.parse_args(["place", "--poles", "-1", "-1", "-10", "--t-final", bad])
        with pytest.raises(ValueError, match="t-final"):
            args.func(args)


def test_cli_place_rounds_to_significant_digits(capsys):
    # round(v, 12) printed ki = 0 here (an unstable set); 12 significant digits keep it
    p = argparse.ArgumentParser()
    add_place_parser(p.add_subparsers())
    args = p.parse_args(["place", "--poles", "-1e-5", "-1e-5", "-1e-5", "--json"])
    assert args.func(args) == 0
    captured = capsys.readouterr()
    out = _strict_json(captured.out)
    assert _gains(out) == {"kd": 3e-05, "kp": 3e-10, "ki": 1e-15}
    assert out["verified"]["routh"] == "stable"
    # 10 s cannot show poles at -1e-5 converging: reported, with a warning, not hidden
    assert out["verified"]["simulated"] == "does not decay" and out["verified"]["ok"] is False
    assert captured.err.startswith("warning:") and "--t-final" in captured.err
    text = _place(capsys, "--poles", "-1e-5", "-1e-5", "-1e-5")
    assert "ki = 1e-15" in text


@pytest.mark.parametrize("poles", random_stable_sets(6, 7))
def test_cli_place_printed_gains_have_12_significant_digits(capsys, poles):
    argv = ["--poles", *[repr(complex(p)).strip("()") if complex(p).imag else repr(float(
        complex(p).real)) for p in poles], "--json"]
    out = _strict_json(_place(capsys, *argv))
    exact = gains_from_poles(poles)
    for k in ("kd", "kp", "ki"):
        assert out[k] == pytest.approx(exact[k], rel=1e-11)
        assert out[k] == float(f"{exact[k]:.12g}")
    assert out["verified"]["routh"] == "stable"


@pytest.mark.parametrize("poles,fragment", [
    (["-1e200", "-1e200", "-1e200"], "not finite"),
    (["-1000", "-1000", "-1000"], "gain limit"),
    (["-1e-300", "-1e-300", "-1e-300"], "underflows"),
])
def test_cli_place_refuses_unusable_gains(capsys, monkeypatch, poles, fragment):
    from manipctl import cli
    if "manipctl.cli.design" not in cli._COMMAND_MODULES:
        monkeypatch.setattr(cli, "_COMMAND_MODULES",
                            tuple(cli._COMMAND_MODULES) + ("manipctl.cli.design",))
    assert cli.main(["place", "--poles", *poles, "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and fragment in captured.err
    assert len(captured.err.strip().splitlines()) == 1


def test_gains_from_poles_overflow_and_underflow():
    with pytest.raises(ValueError, match="not finite"):
        gains_from_poles([-1e200, -1e200, -1e200])
    with pytest.raises(ValueError, match="underflows"):
        gains_from_poles([-1e-300, -1e-300, -1e-300])
    assert mc.laws.base.GAIN_LIMIT == 1e8


@pytest.mark.parametrize("poles", [["-1+2j", "-1-1j", "-4"], ["1", "-1", "-1"],
                                   ["-1", "-1"], ["-1", "-1", "kd"], ["-1", "-1", "__import__"]])
def test_cli_place_errors(poles):
    p = argparse.ArgumentParser()
    add_place_parser(p.add_subparsers())
    args = p.parse_args(["place", "--poles", *poles])
    with pytest.raises(ValueError):
        args.func(args)


# --- verification details ---------------------------------------------------
def test_verify_verdict_and_work_bounds():
    assert verify_gains(12, 21, 10, simulate=False).verdict() == \
        {"routh": "stable", "simulated": "not run", "ok": True}
    rep = verify_gains(12, 21, 10, max_rhs_evals=100)     # work bound hit: reported
    v = rep.verdict()
    assert not rep.ok and rep.sim_error and v["simulated"] == "stopped"
    assert "max_rhs_evals" in v["sim_error"] and v["final_error"] is None
    json.dumps(v, allow_nan=False)
    v = verify_gains(1, 1, 5).verdict()                   # Routh unstable
    assert v["routh"] == "unstable" and v["simulated"] == "does not decay" and not v["ok"]
    json.dumps(v, allow_nan=False)


def test_lyapunov_design_can_simulate_verify():
    g = lyapunov_gains_from_poles([-1.5, -1.5, -2.0], simulate=True)
    assert g == lyapunov_gains_from_poles([-1.5, -1.5, -2.0])      # default: no simulation
    arm = mc.ArmParams()
    assert lyapunov_gains_from_poles([-1.5, -1.5, -2.0], model=arm, simulate=True) == g
    with pytest.raises(ValueError, match="verification failed.*does not decay"):
        lyapunov_gains_from_poles([-0.01, -0.01, -0.02], simulate=True)
    with pytest.raises(ValueError, match="ArmParams"):
        lyapunov_gains_from_poles([-1, -1, -2], model=np.eye(2), simulate=True)

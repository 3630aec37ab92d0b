"""Regression tests for reviewer-found bugs in manipctl.linear and ``manipctl errortf/compare``."""

import json
import math
import warnings

import control as ct
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import manipctl.linear.checks as checks_mod
from manipctl.cli import main
from manipctl.laws.base import GAIN_LIMIT
from manipctl.errors import ManipctlWarning
from manipctl.linear import (analyze_error_tf, error_final_value, error_poles,
                             error_step_info, error_tf,
                             harmonic_residual_check, hurwitz_stable,
                             lyapunov_check, residual_run_length)
from manipctl.linear.errortf import _residues


def run_main(capsys, *args):
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def closed_form_step(gains, t):
    """Step response of eq. 6 = sum_i r_i e^{p_i t} (distinct poles)."""
    p = np.roots([1.0, *gains]).astype(complex)
    r = [1.0 / np.prod(p[i] - np.delete(p, i)) for i in range(3)]
    return np.real(sum(ri * np.exp(pi * t) for ri, pi in zip(r, p)))


def closed_form_peak(gains, t, i):
    """The extremum of the closed form between samples ``t[i - 1]`` and
    ``t[i + 1]`` around the sampled extremum ``t[i]``.

    The sampled maximum alone is low by up to ``|e''| (dt/2)^2 / 2`` (1.1e-7
    relative for (1, 1, 0.99) on a 1e-3 grid): the root of e' = sum r_i p_i
    e^{p_i t} (brentq, full precision) is the exact peak.
    """
    from scipy.optimize import brentq
    p = np.roots([1.0, *gains]).astype(complex)
    r = [1.0 / np.prod(p[k] - np.delete(p, k)) for k in range(3)]

    def de(s):
        return float(np.real(sum(rk * pk * np.exp(pk * s)
                                 for rk, pk in zip(r, p))))

    lo, hi = t[i - 1], t[i + 1]
    if de(lo) * de(hi) > 0:       # flat to rounding: the sample is the peak
        return float(closed_form_step(gains, t[i]))
    return float(closed_form_step(gains, brentq(de, lo, hi, xtol=1e-15)))


# -- 1. compare --controller lyapunov --disturbance 0 0 ---------------------

def test_lyapunov_relative_difference_without_disturbance_is_nan():
    r = lyapunov_check((0.0, 0.0), t_final=2.0, n_points=41,
                       paper_t_final=None)
    assert math.isnan(r.relative_difference)
    assert r.as_dict()["relative_error_difference"] is None
    json.dumps(r.as_dict(), allow_nan=False)
    # a real disturbance still gives a number
    r = lyapunov_check((0.2, 0.1), t_final=2.0, n_points=41,
                       paper_t_final=None)
    assert 0 < r.relative_difference < 0.05


@pytest.mark.slow
def test_cli_compare_lyapunov_zero_disturbance(capsys):
    status, out, err = run_main(capsys, "compare", "--law", "lyapunov",
                                "--disturbance", "0", "0", "--json")
    assert status == 0, err
    assert json.loads(out)["lyapunov"]["relative_error_difference"] is None
    status, out, err = run_main(capsys, "compare", "--law", "lyapunov",
                                "--disturbance", "0", "0")
    assert status == 0, err
    assert "n/a" in out


# -- 2. the last grid sample still outside the settling band ------------------

def test_step_info_not_settled_is_none_not_index_error():
    info = error_step_info(1, 1e6, 1e-6)
    assert info["SettlingTime"] is None and info["IAE"] is None
    assert "not settled" in info["reason"]
    # the peak is resolved: s^2 + s + 1e6 overshoots its DC value 1e-6
    zeta = 0.5 / 1e3
    expected = 1e-6 * (1 + math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)))
    assert info["Peak"] == pytest.approx(expected, rel=1e-4)


@pytest.mark.slow
def test_cli_errortf_not_settled(capsys):
    status, out, err = run_main(capsys, "errortf", "--kd", "1", "--kp", "1e6",
                                "--ki", "1e-6", "--json")
    assert status == 0, err
    si = json.loads(out)["step_info"]
    assert si["SettlingTime"] is None and "not settled" in si["reason"]
    status, out, err = run_main(capsys, "errortf", "--kd", "1", "--kp", "1e6",
                                "--ki", "1e-6")
    assert status == 0, err
    assert "not settled" in out


def test_multirate_grid_matches_closed_form():
    # stiff (poles -1e8 and -0.5 +- 0.87j): not resolvable by 6001 uniform
    # samples, resolved by the grid that follows the live modes
    gains = (1e8, 1e8, 1e8)
    info = error_step_info(*gains, tracking=False)
    assert info["reason"] is None
    t = np.linspace(0, 20, 200001)
    y = closed_form_step(gains, t)
    i = int(np.argmax(np.abs(y)))
    # rel 1e-8: the closed form's own rounding here (residues of poles -1e8
    # and -0.5 +- 0.87j from np.roots) is 8e-10; elsewhere 1e-15
    assert info["Peak"] == pytest.approx(closed_form_peak(gains, t, i),
                                         rel=1e-8)
    assert info["PeakTime"] == pytest.approx(t[i], abs=1e-3)
    last_out = t[np.nonzero(np.abs(y) > 0.02 * abs(y[i]))[0][-1]]
    assert info["SettlingTime"] == pytest.approx(last_out, abs=0.06)
    assert info["IAE"] == pytest.approx(np.trapezoid(np.abs(y), t)
                                        if hasattr(np, "trapezoid")
                                        else np.trapz(np.abs(y), t), rel=1e-4)


def _paper_e(t, k=0):
    """k-th derivative of eq. 6's unit-step error at the paper's gains.

    The poles are -1 (double) and -10 (s^3 + 12 s^2 + 21 s + 10 =
    (s + 1)^2 (s + 10)), so e(t) = (e^-10t - e^-t) / 81 + t e^-t / 9.
    """
    return (((-10.0) ** k * math.exp(-10 * t) - (-1.0) ** k * math.exp(-t))
            / 81 + (-1.0) ** k * (t - k) * math.exp(-t) / 9)


def _paper_e_integral(t):
    """int_0^t e(s) ds, closed form (-> 1/10 = E(0) as t -> inf)."""
    return ((1 - math.exp(-10 * t)) / 10 - (1 - math.exp(-t))) / 81 \
        + (1 - (1 + t) * math.exp(-t)) / 9


def test_paper_step_info_unchanged():
    from scipy.optimize import brentq
    info = error_step_info()
    assert info["reason"] is None
    eps = np.finfo(float).eps
    # Peak time: the root of e'(t) = 0, i.e. of 10 - 9t - 10 e^-9t = 0
    # (t* = 1.11106064382739...), solved independently to full precision.
    t_star = brentq(lambda t: 10 - 9 * t - 10 * math.exp(-9 * t), 0.5, 2.0,
                    xtol=1e-15)
    peak = _paper_e(t_star)
    # The package polishes the peak with minimize_scalar(method="bounded",
    # xatol=1e-12), which stops once its bracket is within tol2 = 2 (sqrt(eps)
    # |t| + xatol/3) of the iterate (scipy's Brent), about 3.3e-8 here.  On
    # top of that, a peak is flat: expm evaluations carrying an error delta
    # (measured 6 ulp of the peak; allow 32 ulp) cannot tell apart points
    # within sqrt(4 delta / |e''(t*)|) (about 2.4e-7) of t*.  Pinning the old
    # golden 1.1110606477303153 to 1e-9 was pinning rounding noise: it is
    # 3.9e-9 off t* and other CPUs/numpy versions land elsewhere.
    delta = 32 * np.spacing(peak)
    brent_tol = 2 * (math.sqrt(2.2e-16) * t_star + 1e-12 / 3)
    flat = math.sqrt(4 * delta / abs(_paper_e(t_star, 2)))
    assert info["PeakTime"] == pytest.approx(t_star, abs=brent_tol + flat)
    # the peak value itself is not flat-limited: the evaluation error plus
    # the second-order drop over the time tolerance
    assert info["Peak"] == pytest.approx(
        peak, abs=delta + 0.5 * abs(_paper_e(t_star, 2))
        * (brent_tol + flat) ** 2)
    # Settling time: the last time |e| = 2 % of the peak, from the closed
    # form.  The package reports the first sample of its uniform grid (6001
    # points on [0, t_end], t_end = 12/|Re p_slow| + 10/|p_fast| = 13 s)
    # after the last sample outside the band, so it lies in [t_s, t_s + dt).
    # Samples (ct.step_response, measured error 1.4e-15) are allowed 1e-13;
    # that moves a band crossing by 1e-13 / |e'(t_s)| (slack).
    t_end, n = 12.0 / 1.0 + 10.0 / 10.0, 6001
    dt = t_end / (n - 1)
    t_s = brentq(lambda t: _paper_e(t) - 0.02 * peak, t_star, t_end,
                 xtol=1e-14)
    slack = 1e-13 / abs(_paper_e(t_s, 1)) + 4 * eps * t_end
    assert t_s - slack <= info["SettlingTime"] < t_s + dt + slack
    # IAE: the trapezoid rule over the same grid (e >= 0, so |e| = e).  By
    # Euler-Maclaurin, trapezoid = int_0^t_end e + dt^2/12 (e'(t_end) -
    # e'(0)) - t_end dt^4/720 e''''(xi); |e''''| <= |e''''(0)| = 123 on
    # [0, t_end] (every term decays).  Sample errors (1e-13 each) add at
    # most t_end * 1e-13.
    exact = _paper_e_integral(t_end) + dt ** 2 / 12 * (
        _paper_e(t_end, 1) - _paper_e(0.0, 1))
    remainder = t_end * dt ** 4 / 720 * abs(_paper_e(0.0, 4))
    assert info["IAE"] == pytest.approx(exact, abs=remainder + t_end * 1e-13)


@pytest.mark.slow
@pytest.mark.parametrize("gains", [(50, 3, 0.1), (1, 1, 0.99)])
def test_coarse_uniform_cases_now_resolved(gains):
    # 6001 samples under-resolved these; the new grid is never coarser
    t = np.linspace(0, 3000, 3000001)
    y = closed_form_step(gains, t)
    i = int(np.argmax(np.abs(y)))
    last_out = t[np.nonzero(np.abs(y) > 0.02 * abs(y[i]))[0][-1]]
    info = error_step_info(*gains, tracking=False)
    assert info["Peak"] == pytest.approx(closed_form_peak(gains, t, i),
                                         rel=1e-8)
    assert info["SettlingTime"] == pytest.approx(last_out, abs=0.1)


# -- 3. ct.step_info only where used, guarded; the gain limit -----------------

def test_analyze_does_not_call_ct_step_info(monkeypatch):
    def boom(*args, **kwargs):
        raise IndexError("index 0 is out of bounds")

    monkeypatch.setattr(ct, "step_info", boom)
    out = analyze_error_tf(12, 21, 10)
    assert out["step_info"]["Peak"] == pytest.approx(0.0365772, rel=1e-5)
    assert "ct_step_info" not in out["step_info"]
    # where it is used, a failure is reported, not raised
    info = error_step_info(12, 21, 10)
    assert info["ct_step_info"] is None
    assert "IndexError" in info["ct_step_info_reason"]


def test_ct_step_info_still_there_by_default():
    info = error_step_info()
    assert info["ct_step_info"]["SteadyStateValue"] == pytest.approx(1.0)
    assert info["ct_step_info_reason"] is None


@pytest.mark.parametrize("gains", [(1e200, 1, 1e-200), (12, 21, 1.5e8),
                                   (12, -2e8, 10)])
def test_gain_limit(gains):
    with pytest.raises(ValueError, match="too large"):
        analyze_error_tf(*gains)
    with pytest.raises(ValueError, match="too large"):
        hurwitz_stable(*gains)


def test_gain_limit_boundary_and_ki_zero():
    assert analyze_error_tf(GAIN_LIMIT, GAIN_LIMIT, GAIN_LIMIT)["stable"]
    out = analyze_error_tf(12, 21, 0)
    # the pole at 0 cancels eq. 6's zero: e(inf) = delta/kp, z ramps
    assert out["final_value_valid"] is True and "ki = 0" in \
        out["final_value_reason"]
    assert out["final_value"] == pytest.approx(1 / 21)
    assert out["stable"] is False and out["marginal"] is True
    assert "delta/kp" in out["step_info_reason"]


def test_cli_errortf_absurd_gain_exit_2(capsys):
    status, out, err = run_main(capsys, "errortf", "--kd", "1e200", "--kp",
                                "1", "--ki", "1e-200")
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and "too large" in err
    assert "internal error" not in err


# -- 4. harmonic_residual_check chooses t_final from the slowest pole ---------

def test_run_length_from_slowest_pole():
    assert residual_run_length() == (40.0, True)  # paper gains: unchanged
    t, ok = residual_run_length({"kd": 2, "kp": 1, "ki": 1})
    slow = -max(p.real for p in error_poles(2, 1, 1))
    assert ok and t == pytest.approx(2 * math.pi + 30 / slow)
    assert t > 200
    assert residual_run_length({"kd": 0.02, "kp": 1, "ki": 0.01}) == \
        (2000.0, False)


def test_slow_gains_residual_agrees(monkeypatch):
    seen = {}
    real = checks_mod.simulate

    def spy(*args, **kwargs):
        seen.update(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(checks_mod, "simulate", spy)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ManipctlWarning)
        r = harmonic_residual_check((1.0, 0.5), {"kd": 2, "kp": 1, "ki": 1})
    assert r.transient_decayed and r.t_final > 200
    assert np.max(np.abs(r.difference)) < 0.05       # was -59 % / -74 %
    assert np.max(np.abs(r.refined_difference)) < 1e-4
    assert seen["max_rhs_evals"] >= int(2_000_000 * r.t_final / 40) - 1
    assert r.as_dict()["transient_decayed"] is True


def test_default_residual_run_still_40_s():
    r = harmonic_residual_check((1.0, 0.5))
    assert r.t_final == 40.0 and r.transient_decayed
    assert np.max(np.abs(r.difference)) < 0.01


@pytest.mark.slow
def test_capped_run_warns():
    with pytest.warns(ManipctlWarning, match="may not have decayed"):
        r = harmonic_residual_check((1.0, 0.5),
                                    {"kd": 0.02, "kp": 1, "ki": 0.01})
    assert r.t_final == 2000.0 and not r.transient_decayed
    assert r.as_dict()["transient_decayed"] is False


# -- 5. exact Routh decision, marginal and very slow systems -----------------

@pytest.mark.parametrize("gains, omega", [((3, 0.1, 0.3), math.sqrt(0.1)),
                                          ((1e-4, 0.01, 1e-6), 0.1),
                                          ((0.1, 0.7, 0.07), math.sqrt(0.7))])
def test_marginal_is_exact(gains, omega):
    stable, why = hurwitz_stable(*gains)
    assert not stable and "marginal" in why
    with pytest.warns(ManipctlWarning):
        fv = error_final_value(*gains)
    assert not fv.valid and fv.value is None
    assert f"pole at 0+{omega:.6g}j" in fv.reason
    with pytest.raises(ValueError, match="unstable"):
        error_step_info(*gains)
    with pytest.warns(ManipctlWarning):
        out = analyze_error_tf(*gains)
    assert out["marginal"] and out["step_info"] is None
    assert "marginal" in out["step_info_reason"]
    assert len(out["poles"]) == 3 and len(out["damping"]) == 3


def test_just_inside_the_boundary_is_stable():
    assert hurwitz_stable(3, 0.1, 0.29999999)[0]
    assert not hurwitz_stable(3, 0.1, 0.30000001)[0]


def test_cli_errortf_marginal(capsys):
    status, out, err = run_main(capsys, "errortf", "--kd", "3", "--kp", "0.1",
                                "--ki", "0.3", "--json")
    assert status == 0, err
    data = json.loads(out)
    assert data["stable"] is False and data["marginal"] is True
    assert data["final_value"] is None and data["final_value_valid"] is False
    assert data["step_info"] is None and data["step_info_reason"]
    status, out, err = run_main(capsys, "errortf", "--kd", "3", "--kp", "0.1",
                                "--ki", "0.3")
    assert status == 0, err
    assert "marginal" in out and "lower bound" not in err


def test_very_slow_stable_system_has_a_sane_peak():
    gains = (1e-4, 0.01, 0.99e-6)  # poles -9.9e-5 and -5e-7 +- 0.1j
    info = error_step_info(*gains, tracking=False)
    t = np.linspace(0, 200, 200001)
    y = closed_form_step(gains, t)
    i = int(np.argmax(np.abs(y)))
    assert info["Peak"] == pytest.approx(closed_form_peak(gains, t, i),
                                         rel=1e-8)
    assert info["PeakTime"] == pytest.approx(t[i], abs=1e-3)
    assert info["SettlingTime"] is None and "not settled" in info["reason"]


def test_cli_errortf_slow_peak_is_sane(capsys):
    status, out, err = run_main(capsys, "errortf", "--kd", "1e-4", "--kp",
                                "0.01", "--ki", "0.99e-6", "--json")
    assert status == 0, err
    si = json.loads(out)["step_info"]
    assert abs(si["Peak"]) < 300 and 0 < si["PeakTime"] < 100


gain = st.one_of(
    st.floats(0.0, GAIN_LIMIT),
    st.sampled_from([0.0, 5e-324, 1e-300, 1e-8, 1e-4, 0.1, 0.3, 1.0, 3.0,
                     1e6, GAIN_LIMIT]),
)


@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@pytest.mark.slow
@given(kd=gain, kp=gain, ki=gain, as_json=st.booleans())
def test_fuzz_errortf_never_crashes(kd, kp, ki, as_json, capsys):
    argv = ["errortf", "--kd", repr(kd), "--kp", repr(kp), "--ki", repr(ki)]
    status, out, err = run_main(capsys, *(argv + ["--json"] * as_json))
    assert status in (0, 2), err
    assert "internal error" not in err and "Traceback" not in err
    if status == 2:
        assert len(err.strip().splitlines()) == 1
        return
    if as_json:
        data = json.loads(out)
        si = data["step_info"]
        if si is not None:
            for key in ("Peak", "PeakTime", "SettlingTime", "IAE"):
                assert si[key] is None or math.isfinite(si[key])
            if si["Peak"] is not None:
                assert si["PeakTime"] >= 0
                # |e(t)| <= sum |r_i| e^{Re p_i t} <= sum |r_i|: no
                # astronomically large peak from an unresolved grid
                res = _residues(error_poles(kd, kp, ki))
                if res is not None:
                    assert abs(si["Peak"]) <= 1.001 * np.sum(np.abs(res))


def test_error_tf_still_accepts_small_and_zero_gains():
    assert error_tf(0, 0, 0).ninputs == 1
    assert error_tf(5e-324, 1e-300, 0).ninputs == 1

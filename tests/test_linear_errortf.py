"""Eq. 6 as python-control objects, against closed forms derived by hand."""

import json
import math

import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from manipctl.errors import ManipctlWarning
from manipctl.linear import (analyze_error_tf, bode_figure, damping_table,
                             error_final_value, error_frequency_response,
                             error_polynomial, error_poles, error_ss,
                             error_step_info, error_step_response, error_tf,
                             error_tf_mimo, final_value, format_damping_table,
                             hurwitz_stable)

# These tests ask for final values of unstable gain sets on purpose; the
# warning that request raises is itself tested in test_linear_frozen.py.
pytestmark = pytest.mark.filterwarnings(
    "ignore:final value requested on an unstable system")

EPS = np.finfo(float).eps

# (a, b, c): the gains that place the poles at -a, -b, -c.
FACTORED = [(1.0, 1.0, 10.0), (2.0, 2.0, 2.0), (1.0, 2.0, 3.0),
            (0.5, 4.0, 4.0), (3.0, 5.0, 7.0)]


def gains_for(a, b, c):
    return a + b + c, a * b + b * c + c * a, a * b * c


def paper_step(t):
    """Step response of 1/((s+1)^2 (s+10)) by partial fractions.

    1/((s+1)^2 (s+10)) = -1/81/(s+1) + 1/9/(s+1)^2 + 1/81/(s+10).
    """
    return -np.exp(-t) / 81 + t * np.exp(-t) / 9 + np.exp(-10 * t) / 81


def test_paper_polynomial_factors_exactly():
    expected = np.polymul(np.polymul([1, 1], [1, 1]), [1, 10])
    assert error_polynomial(12, 21, 10).tolist() == expected.tolist()


@pytest.mark.parametrize("abc", FACTORED)
def test_poles_at_the_factored_roots(abc):
    poles = error_poles(*gains_for(*abc))
    expected = np.sort(-np.array(abc))
    mult = max(abc.count(x) for x in abc)
    # A root of multiplicity m is perturbed by ~eps^(1/m) relative.
    tol = 100 * EPS ** (1.0 / mult) * max(abc)
    assert np.max(np.abs(np.sort(poles.real) - expected)) < tol
    assert np.max(np.abs(poles.imag)) < tol


def test_paper_poles_double_root():
    poles = error_poles(12, 21, 10)
    assert np.allclose(poles, [-10, -1, -1], rtol=0, atol=10 * math.sqrt(EPS))
    # and the TF's own poles (no polishing) within sqrt(eps) as well
    p = np.sort_complex(ct.poles(error_tf()))
    assert np.allclose(p, [-10, -1, -1], rtol=0, atol=10 * math.sqrt(EPS))


def test_tf_structure():
    G = error_tf(12, 21, 10)
    assert isinstance(G, ct.TransferFunction)
    num, den = G.num[0][0], G.den[0][0]
    assert np.allclose(num, [1, 0]) and np.allclose(den, [1, 12, 21, 10])
    assert np.allclose(ct.zeros(G), [0])
    for s in (0.3j, 1j, 2 + 1j, -0.5):
        assert complex(G(s)) == pytest.approx(s / (s**3 + 12 * s**2 + 21 * s
                                                    + 10), rel=1e-13)


@pytest.mark.parametrize("gains", [(12, 21, 10), (6, 12, 8), (2, 5, 1)])
def test_mimo_tf_and_state_space_agree(gains):
    G, M, S = error_tf(*gains), error_tf_mimo(*gains), error_ss(*gains)
    assert M.ninputs == M.noutputs == 2 and S.nstates == 6
    for w in (0.1, 1.0, 3.0, 20.0):
        g = complex(G(1j * w))
        m = np.asarray(M(1j * w))
        s = np.asarray(S(1j * w))
        assert np.allclose(m, np.diag([g, g]), rtol=1e-12, atol=1e-15)
        assert np.allclose(s, m, rtol=1e-10, atol=1e-14)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(S.A)),
                       np.sort_complex(np.concatenate(
                           [np.roots([1, *gains])] * 2)), atol=1e-6)


def test_step_response_paper_closed_form():
    t = np.linspace(0, 15, 301)
    r = error_step_response(T=t)
    assert isinstance(r, ct.TimeResponseData)
    assert np.max(np.abs(np.asarray(r.outputs) - paper_step(t))) < 1e-12
    r2 = error_step_response(T=t, delta=-0.3)
    assert np.max(np.abs(np.asarray(r2.outputs) + 0.3 * paper_step(t))) \
        < 1e-12


@pytest.mark.parametrize("abc", [(1.0, 2.0, 3.0), (0.5, 4.0, 6.0),
                                 (3.0, 5.0, 7.0)])
def test_step_response_distinct_roots_partial_fractions(abc):
    a, b, c = abc
    t = np.linspace(0, 10, 201)
    expected = (np.exp(-a * t) / ((b - a) * (c - a))
                + np.exp(-b * t) / ((a - b) * (c - b))
                + np.exp(-c * t) / ((a - c) * (b - c)))
    r = error_step_response(*gains_for(*abc), T=t)
    assert np.max(np.abs(np.asarray(r.outputs) - expected)) < 1e-12


def test_initial_response_of_state_space():
    # Zero input, e(0) = 1, e'(0) = 0, w(0) = 0 at the paper's gains.
    # Laplace of eq. 4: E (s^2 + kd s + kp + ki/s) = s e0 + e0' + kd e0, so
    # E = s (s + 12) / ((s+1)^2 (s+10)) = A/(s+1) + B/(s+1)^2 + C/(s+10):
    # C = (100 - 120)/81 = -20/81, B = (1 - 12)/9 = -11/9, A = 1 - C = 101/81.
    S = error_ss(n=1)
    t = np.linspace(0, 10, 201)
    r = ct.initial_response(S, T=t, X0=[0, 1, 0])
    expected = (101 / 81 * np.exp(-t) - 11 / 9 * t * np.exp(-t)
                - 20 / 81 * np.exp(-10 * t))
    assert np.max(np.abs(np.asarray(r.outputs) - expected)) < 1e-12


def test_step_info_against_closed_form():
    info = error_step_info()
    # peak: d/dt paper_step = ((10 - 9 t) e^-t - 10 e^-10t) / 81 = 0
    tp = brentq(lambda t: (10 - 9 * t) * np.exp(-t) - 10 * np.exp(-10 * t),
                0.5, 2.0, xtol=1e-14)
    assert info["PeakTime"] == pytest.approx(tp, abs=1e-6)
    assert info["Peak"] == pytest.approx(paper_step(tp), rel=1e-10)
    ts = brentq(lambda t: paper_step(t) - 0.02 * paper_step(tp), 3.0, 15.0)
    assert info["SettlingTime"] == pytest.approx(ts, abs=0.01)
    # integral of the step response = (1/p)(0) = 1/ki (the response is >= 0)
    assert info["IAE"] == pytest.approx(0.1, abs=1e-4)
    assert info["SteadyStateValue"] == 0.0
    assert info["ct_step_info"]["SteadyStateValue"] == pytest.approx(1.0)


def test_step_info_rejects_unstable():
    with pytest.raises(ValueError, match="unstable"):
        error_step_info(1, 1, 2)


def test_frequency_response():
    w = np.array([0.5, 1.0, 2.0, 7.0])
    fr = error_frequency_response(omega=w)
    assert isinstance(fr, ct.FrequencyResponseData)
    s = 1j * w
    expected = s / (s**3 + 12 * s**2 + 21 * s + 10)
    assert np.allclose(np.asarray(fr.complex).reshape(-1), expected,
                       rtol=1e-13)
    assert float(np.asarray(fr.magnitude).reshape(-1)[1]) == \
        pytest.approx(1 / math.sqrt(404))
    # two frequencies are frequencies, not limits (a python-control pitfall)
    fr2 = error_frequency_response(omega=[1.0, 2.0])
    assert np.allclose(fr2.omega, [1.0, 2.0])
    with pytest.raises(ValueError):
        error_frequency_response(omega=[-1.0, 1.0, 2.0])


def test_damping_table():
    rows = damping_table(error_tf())
    assert [round(r.wn, 6) for r in rows] == [1.0, 1.0, 10.0]
    assert all(abs(r.zeta - 1) < 1e-9 for r in rows)
    # (s + 1)(s^2 + 2 zeta wn s + wn^2) with zeta = 0.3, wn = 2
    p = np.polymul([1, 1], [1, 1.2, 4.0])
    rows = damping_table(error_tf(*p[1:]))
    pair = [r for r in rows if abs(r.pole.imag) > 1e-9]
    assert len(pair) == 2
    assert all(r.wn == pytest.approx(2.0) and r.zeta == pytest.approx(0.3)
               for r in pair)
    assert "zeta" in format_damping_table(rows).splitlines()[0]
    with pytest.raises(TypeError):
        damping_table("not a system")


@pytest.mark.parametrize("gains, stable", [
    ((12, 21, 10), True), ((1, 1, 0.99), True), ((1, 1, 1), False),
    ((1, 1, 2), False), ((12, 21, -1), False),
    ((-1, 21, 10), False), ((2, -1, 1), False)])
def test_hurwitz_and_final_value(gains, stable):
    ok, why = hurwitz_stable(*gains)
    assert ok is stable
    fv = error_final_value(*gains, delta=0.7)
    assert fv.valid is stable
    if stable:
        assert fv.value == 0.0
        assert "open left half-plane" in fv.reason
    else:
        assert fv.value is None
        assert "closed right half-plane" in fv.reason
        assert "pole at" in fv.reason
        # the pole named really is in the closed right half-plane
        assert max(error_poles(*gains).real) > -1e-9


@pytest.mark.parametrize("kd, kp, delta", [(12, 21, 0.7), (3, 2, -1.5),
                                            (0.5, 40, 2.0)])
def test_final_value_without_integrator_is_delta_over_kp(kd, kp, delta):
    # ki = 0: the cubic's pole at s = 0 cancels eq. 6's zero at s = 0, so
    # s E(s) = delta / (s^2 + kd s + kp) and e(inf) = delta / kp.
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")       # a valid value warns nothing
        fv = error_final_value(kd, kp, 0, delta=delta)
    assert fv.valid is True
    assert fv.value == pytest.approx(delta / kp, rel=1e-15)
    assert "grows without bound" in fv.reason and "ki = 0" in fv.reason
    # An independent simulation of eq. 4 (not python-control): e'' + kd e'
    # + kp e + ki z = delta, z' = e, with ki = 0 and zero initial state.
    from scipy.integrate import solve_ivp
    tau = 1.0 / min(abs(np.roots([1, kd, kp]).real))   # slowest time constant
    t_end = 40 * tau
    sol = solve_ivp(lambda t, x: [x[1], delta - kd * x[1] - kp * x[0], x[0]],
                    (0, t_end), [0.0, 0.0, 0.0], rtol=1e-10, atol=1e-12)
    e_end, z_end = sol.y[0, -1], sol.y[2, -1]
    assert e_end == pytest.approx(fv.value, rel=1e-6)
    # ... while the integrator state keeps growing: z(t) ~ delta t / kp
    assert z_end == pytest.approx(delta * t_end / kp, rel=0.1)
    # and python-control's step response of error_tf agrees
    r = error_step_response(kd, kp, 0, T=np.linspace(0, t_end, 2001),
                            delta=delta)
    assert float(r.outputs[-1]) == pytest.approx(fv.value, rel=1e-6)


@pytest.mark.parametrize("kd, kp, named", [(12, 0, "pole at 0 "),
                                           (12, -1, "kp = -1 <= 0"),
                                           (0, 5, "kd = 0 <= 0"),
                                           (-1, 5, "kd = -1 <= 0")])
def test_final_value_without_integrator_needs_pd_stable(kd, kp, named):
    with pytest.warns(ManipctlWarning):
        fv = error_final_value(kd, kp, 0)
    assert fv.valid is False and fv.value is None
    assert named in fv.reason and "ki = 0" in fv.reason
    assert "closed right half-plane" in fv.reason


@settings(max_examples=60, deadline=None)
@given(st.floats(0.05, 50), st.floats(0.05, 50), st.floats(0.05, 50))
def test_routh_matches_numerical_roots(kd, kp, ki):
    if abs(kd * kp - ki) < 1e-6 * max(1.0, ki):
        return  # on the boundary the numerical roots decide nothing
    ok, _ = hurwitz_stable(kd, kp, ki)
    assert ok == bool(np.all(np.roots([1, kd, kp, ki]).real < 0))
    assert error_final_value(kd, kp, ki).valid == ok


def test_generic_final_value():
    assert final_value(ct.tf([1], [1, 2]), 3.0).value == pytest.approx(1.5)
    fv = final_value(ct.tf([1], [1, 0]))
    assert not fv.valid and fv.value is None and "pole at 0" in fv.reason
    fv = final_value(ct.tf([1], [1, 0, 1]))  # imaginary-axis poles
    assert not fv.valid
    fv = final_value(error_ss(), [1.0, -2.0])
    assert fv.valid and np.allclose(fv.value, [0.0, 0.0])
    # the tracking loop from q_d to q has DC gain 1
    T = ct.tf([12, 21, 10], [1, 12, 21, 10])
    assert final_value(T).value == pytest.approx(1.0)
    with pytest.raises(ValueError):
        final_value(error_ss(), [1.0, 2.0, 3.0])
    with pytest.raises(TypeError):
        final_value([1, 2])


@pytest.mark.parametrize("gains", [(12, 21, 10), (1, 1, 2), (12, 21, 0)])
def test_analyze_is_json_ready(gains):
    out = analyze_error_tf(*gains)
    text = json.dumps(out, allow_nan=False)
    back = json.loads(text)
    assert len(back["poles"]) == 3
    # valid iff Hurwitz, or ki = 0 with the PD quadratic Hurwitz (delta/kp)
    assert back["final_value_valid"] == (hurwitz_stable(*gains)[0]
                                         or gains == (12, 21, 0))


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_gains_rejected(bad):
    with pytest.raises(ValueError):
        error_tf(bad, 21, 10)
    with pytest.raises(TypeError):
        error_tf("12", 21, 10)


def test_bode_figure():
    from matplotlib.figure import Figure
    fig = bode_figure(harmonics=[1, 2, 4])
    assert isinstance(fig, Figure) and len(fig.axes) == 2

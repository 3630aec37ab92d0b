"""Frozen model of controller (b) and ct.linearize of the closed loop."""

import control as ct
import numpy as np
import pytest

import manipctl as mc
from manipctl.linear import (analytic_closed_loop_poles,
                             closed_loop_equilibrium, default_q_star,
                             error_poles, linearization_check,
                             linearize_closed_loop, lyapunov_linear_model,
                             lyapunov_poles, lyapunov_polynomial, lyapunov_tf,
                             match_poles)

Q_STARS = [None, (0.3, -1.2), (1.0, 2.5)]
LYAP_GAINS = [(2.0, 1.0, 2.0), (5.0, 3.0, 1.5), (0.5, 4.0, 3.0)]


def central_jacobian(f, x, h=1e-6):
    """Central-difference Jacobian: an independent check of ct.linearize."""
    n = x.size
    J = np.empty((n, n))
    for i in range(n):
        dx = np.zeros(n)
        dx[i] = h
        J[:, i] = (f(x + dx) - f(x - dx)) / (2 * h)
    return J


def test_default_q_star_is_start_of_eq22():
    assert default_q_star().tolist() == [0.0, 0.5]


@pytest.mark.parametrize("q_star", Q_STARS)
@pytest.mark.parametrize("gains", LYAP_GAINS)
def test_state_space_poles_equal_closed_form(q_star, gains):
    sys = lyapunov_linear_model(*gains, q_star=q_star)
    eig = np.linalg.eigvals(sys.A)
    closed = lyapunov_poles(*gains, q_star=q_star)
    assert np.max(match_poles(eig, closed)) < 1e-9 * max(1, np.max(abs(closed)))
    # and the quartic det(D s^2 + kd s + ki) has the quadratics' roots
    kd, ki, lam = gains
    q = q_star if q_star is not None else (0.0, 0.5)
    D = mc.mass_matrix(None, q)
    quartic = lyapunov_polynomial(kd, ki, q_star)
    assert quartic[0] == pytest.approx(np.linalg.det(D))
    quad = np.concatenate([np.roots([m, kd, ki])
                           for m in np.linalg.eigvalsh(D)])
    assert np.max(match_poles(np.roots(quartic), quad)) < 1e-7
    assert np.max(match_poles(np.concatenate([quad, [-lam, -lam]]),
                              closed)) < 1e-9


def test_paper_poles_of_b():
    poles = lyapunov_poles()
    assert np.sum(np.abs(poles + 2.0) < 1e-14) == 2
    assert np.all(poles.real < 0)
    # sum of the quadratics' roots = -kd (1/mu1 + 1/mu2) = -kd tr(D^-1)
    Di = np.linalg.inv(mc.mass_matrix(None, (0.0, 0.5)))
    assert np.sum(poles).real == pytest.approx(-2 * np.trace(Di) - 4.0)


@pytest.mark.parametrize("output, rows", [("e", slice(0, 2)),
                                          ("dhat", slice(2, 4)),
                                          ("sigma", slice(4, 6))])
@pytest.mark.parametrize("q_star", Q_STARS[:2])
def test_adjugate_tf_equals_state_space(output, rows, q_star):
    ss = lyapunov_linear_model(q_star=q_star)
    tf = lyapunov_tf(q_star=q_star, output=output)
    assert isinstance(tf, ct.TransferFunction)
    for w in (0.05, 0.4, 1.0, 3.0, 30.0):
        a = np.asarray(ss(1j * w))[rows, :]
        b = np.asarray(tf(1j * w))
        assert np.allclose(a, b, rtol=1e-10, atol=1e-14)


def test_dc_gains():
    assert np.allclose(lyapunov_tf(output="dhat")(0), np.eye(2))
    assert np.allclose(lyapunov_tf(output="e")(0), 0.0)
    assert np.allclose(ct.dcgain(lyapunov_linear_model())[2:4], np.eye(2))


@pytest.mark.parametrize("controller, d", [
    ("inverse-dynamics", (0.0, 0.0)), ("inverse-dynamics", (1.0, 0.5)),
    ("lyapunov", (0.0, 0.0)), ("lyapunov", (2.0, -1.0))])
def test_equilibrium_is_an_equilibrium(controller, d):
    x, u = closed_loop_equilibrium(controller, disturbance=d)
    ctrl = mc.make_controller(controller)
    sys = mc.closed_loop(ctrl, reference=mc.SetPoint(tuple(x[:2])))
    assert np.max(np.abs(sys.dynamics(0.0, x, u))) < 1e-12


@pytest.mark.parametrize("controller", ["inverse-dynamics", "lyapunov"])
@pytest.mark.parametrize("d", [(0.0, 0.0), (1.0, 0.5), (-3.0, 2.0)])
@pytest.mark.parametrize("q_star", [None, (0.7, -0.9)])
def test_linearization_matches_analytic_poles(controller, d, q_star):
    chk = linearization_check(controller, disturbance=d, q_star=q_star)
    assert chk.equilibrium_residual < 1e-10
    assert chk.charpoly_error < 1e-6
    assert chk.passed()
    assert len(chk.poles) == 6


def test_paper_gains_a_linearization_is_eq6_twice():
    chk = linearization_check("inverse-dynamics")
    # (s+1)^2 (s+10) per joint: polynomial compared exactly-ish ...
    expected = np.polymul(np.polymul([1, 1], [1, 1]), [1, 10])
    assert np.allclose(chk.charpoly, np.polymul(expected, expected),
                       rtol=1e-8, atol=1e-8)
    # ... and poles with a tolerance suited to a quadruple eigenvalue with
    # two Jordan blocks of size 2 (~sqrt of the Jacobian's rounding).
    assert chk.max_pole_error < 1e-4
    assert chk.multiplicity == 4


def test_jacobian_of_b_by_central_differences():
    """Verify the derivation of the frozen model without ct.linearize."""
    d = np.array([1.0, 0.5])
    x, _ = closed_loop_equilibrium("lyapunov", disturbance=d)
    sys = mc.closed_loop(mc.make_controller("lyapunov"),
                         reference=mc.SetPoint(tuple(x[:2])))
    J = central_jacobian(lambda xx: sys.dynamics(0.0, xx, d), x)
    assert np.max(match_poles(np.linalg.eigvals(J), lyapunov_poles())) < 1e-6
    # the frozen model is the same system in coordinates (sigma, dhat, e):
    # e = q - q*, sigma = dq + lam e
    lam = 2.0
    T = np.zeros((6, 6))
    T[0:2, 0:2] = lam * np.eye(2)
    T[0:2, 2:4] = np.eye(2)
    T[2:4, 4:6] = np.eye(2)
    T[4:6, 0:2] = np.eye(2)
    A_frozen = lyapunov_linear_model().A
    assert np.allclose(T @ J @ np.linalg.inv(T), A_frozen, atol=1e-6)


def test_disturbance_shifts_a_poles_through_ddelta_dq():
    """With d != 0, delta = D(q)^-1 d depends on q: eq. 6's poles move."""
    d = (3.0, -2.0)
    chk = linearization_check("inverse-dynamics", disturbance=d)
    naive = np.concatenate([error_poles(12, 21, 10)] * 2)
    assert np.max(match_poles(chk.poles, naive)) > 1e-2  # eq. 6 alone is off
    assert chk.passed()                                  # the J term fixes it
    poles, cp = analytic_closed_loop_poles("inverse-dynamics", disturbance=d)
    assert cp[0] == 1.0 and cp.size == 7


def test_linearize_returns_statespace():
    lin, x = linearize_closed_loop("lyapunov", disturbance=(1.0, 0.5))
    assert isinstance(lin, ct.StateSpace)
    assert lin.ninputs == 2 and lin.nstates == 6
    assert x[4:].tolist() == [1.0, 0.5]


def test_match_poles_pairs_optimally():
    err = match_poles([-1 + 1e-3, -1 - 1e-3, -5], [-5, -1, -1])
    assert np.allclose(np.sort(err), [0, 1e-3, 1e-3])
    with pytest.raises(ValueError):
        match_poles([1, 2], [1])


@pytest.mark.parametrize("kwargs, exc", [
    ({"controller": "discontinuous"}, ValueError),
    ({"q_star": (1.0, 2.0, 3.0)}, ValueError),
    ({"q_star": (np.nan, 0.0)}, ValueError),
    ({"disturbance": (1.0,)}, ValueError),
    ({"gains": {"kd": -1.0}}, ValueError)])
def test_bad_input(kwargs, exc):
    args = {"controller": "inverse-dynamics"}
    args.update(kwargs)
    with pytest.raises(exc):
        linearization_check(**args)


def test_linearize_about_non_equilibrium_warns():
    import manipctl as mc
    from manipctl.linear import closed_loop_equilibrium, linearize_checked
    loop = mc.closed_loop(mc.make_controller("lyapunov"),
                          reference=mc.SetPoint((0.0, 0.5)))
    x_eq, _ = closed_loop_equilibrium("lyapunov", q_star=(0.0, 0.5))
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        linearize_checked(loop, x_eq)
    moved = x_eq.copy()
    moved[2] = 0.3  # moving arm: not a rest state
    with pytest.warns(mc.ManipctlWarning, match="non-equilibrium"):
        linearize_checked(loop, moved)


def test_final_value_on_unstable_system_warns():
    import manipctl as mc
    with pytest.warns(mc.ManipctlWarning, match="unstable"):
        fv = mc.error_final_value(1.0, 1.0, 5.0)
    assert fv.value is None and not fv.valid

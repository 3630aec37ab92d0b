"""Tests of the arm model (eq. 1, Table I) against independent derivations.

In Drake's spirit: the closed-form model is checked against a general
symbolic Lagrangian derivation, and energy and power are tested at general
configurations (never only q = 0).
"""

import dataclasses
import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import manipctl as mc
from manipctl.model.two_link import accel_terms

from .conftest import general_states

angles = st.floats(-math.pi, math.pi, allow_nan=False)
rates = st.floats(-5.0, 5.0, allow_nan=False)


# ---------------------------------------------------------------------------
# An independent derivation: positions of the centres of mass -> Lagrangian
# -> Euler-Lagrange equations, by sympy, for a general arm with a tip mass.
# ---------------------------------------------------------------------------

def _lagrangian_model():
    t = sp.symbols("t")
    m1, m2, I1, I2, l1, lc1, lc2, l2, g, mp = sp.symbols(
        "m1 m2 I1 I2 l1 lc1 lc2 l2 g mp", positive=True)
    q1, q2 = sp.Function("q1")(t), sp.Function("q2")(t)
    p1 = sp.Matrix([lc1 * sp.cos(q1), lc1 * sp.sin(q1)])
    p2 = sp.Matrix([l1 * sp.cos(q1) + lc2 * sp.cos(q1 + q2),
                    l1 * sp.sin(q1) + lc2 * sp.sin(q1 + q2)])
    tip = sp.Matrix([l1 * sp.cos(q1) + l2 * sp.cos(q1 + q2),
                     l1 * sp.sin(q1) + l2 * sp.sin(q1 + q2)])
    v1, v2, vt = p1.diff(t), p2.diff(t), tip.diff(t)
    w1, w2 = q1.diff(t), q1.diff(t) + q2.diff(t)
    T = (m1 * v1.dot(v1) / 2 + m2 * v2.dot(v2) / 2 + mp * vt.dot(vt) / 2
         + I1 * w1**2 / 2 + I2 * w2**2 / 2)
    V = g * (m1 * p1[1] + m2 * p2[1] + mp * tip[1])
    L = T - V
    qs = [q1, q2]
    eqs = [sp.diff(L.diff(qi.diff(t)), t) - L.diff(qi) for qi in qs]
    a = sp.symbols("a1 a2")
    v = sp.symbols("v1 v2")
    x = sp.symbols("x1 x2")
    subs = {}
    for i, qi in enumerate(qs):
        subs[qi.diff(t, 2)] = a[i]
    eqs = [e.subs(subs) for e in eqs]
    subs = {qi.diff(t): v[i] for i, qi in enumerate(qs)}
    eqs = [e.subs(subs) for e in eqs]
    subs = {qi: x[i] for i, qi in enumerate(qs)}
    eqs = [sp.expand(e.subs(subs)) for e in eqs]
    D = sp.Matrix(2, 2, lambda i, j: eqs[i].coeff(a[j]))
    rest = [sp.expand(eqs[i] - D[i, 0] * a[0] - D[i, 1] * a[1])
            for i in range(2)]
    G = sp.Matrix([r.subs({v[0]: 0, v[1]: 0}) for r in rest])
    Cdq = sp.Matrix([sp.expand(r - G[i]) for i, r in enumerate(rest)])
    syms = (m1, m2, I1, I2, l1, l2, lc1, lc2, g, mp)
    fD = sp.lambdify((syms, x), D, "numpy")
    fG = sp.lambdify((syms, x), G, "numpy")
    fC = sp.lambdify((syms, x, v), Cdq, "numpy")
    return fD, fC, fG


@pytest.fixture(scope="module")
def lagrange():
    return _lagrangian_model()


def _syms(p):
    return (p.m1, p.m2, p.I1, p.I2, p.l1, p.l2, p.lc1, p.lc2, p.g, p.payload)


ARMS = [
    mc.ArmParams(),
    mc.ArmParams(m1=2.3, m2=0.7, I1=0.1, I2=0.05, l1=0.8, l2=0.6, lc1=0.3,
                 lc2=0.45, g=9.81),
    mc.ArmParams(payload=0.5),
    mc.ArmParams(m2=1.5, lc2=0.1, payload=1.7, g=3.7),
]


@pytest.mark.parametrize("arm", ARMS, ids=["tableI", "general", "payload",
                                           "payload-general"])
@pytest.mark.parametrize("state", general_states(6), ids=lambda s: "")
def test_matches_lagrangian_derivation(lagrange, arm, state):
    fD, fC, fG = lagrange
    q, dq = state
    np.testing.assert_allclose(mc.mass_matrix(arm, q),
                               np.array(fD(_syms(arm), q), dtype=float),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(mc.gravity(arm, q),
                               np.array(fG(_syms(arm), q), dtype=float).ravel(),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        mc.coriolis_matrix(arm, q, dq) @ dq,
        np.array(fC(_syms(arm), q, dq), dtype=float).ravel(),
        rtol=1e-12, atol=1e-12)


def test_table_one_lumped_constants():
    # Hand-computed from Table I: a1 = 1*0.0625 + 1*(0.25 + 0.0625) + 0.5
    a1, a2, a3, b1, b2 = mc.ArmParams().lumped()
    assert a1 == pytest.approx(0.875)
    assert a2 == pytest.approx(0.125)
    assert a3 == pytest.approx(0.3125)
    assert b1 == pytest.approx(0.75 * 9.81)
    assert b2 == pytest.approx(0.25 * 9.81)


@settings(max_examples=60, deadline=None)
@given(q1=angles, q2=angles)
def test_mass_matrix_symmetric_positive_definite(q1, q2):
    D = mc.mass_matrix(None, (q1, q2))
    np.testing.assert_array_equal(D, D.T)
    assert np.all(np.linalg.eigvalsh(D) > 0)


@settings(max_examples=60, deadline=None)
@given(q1=angles, q2=angles, dq1=rates, dq2=rates)
def test_skew_symmetry_of_Ddot_minus_2C(q1, q2, dq1, dq2):
    q, dq = np.array([q1, q2]), np.array([dq1, dq2])
    # D' along the motion by central differences (D depends on q only).
    h = 1e-6
    Ddot = (mc.mass_matrix(None, q + h * dq)
            - mc.mass_matrix(None, q - h * dq)) / (2 * h)
    N = Ddot - 2 * mc.coriolis_matrix(None, q, dq)
    np.testing.assert_allclose(N + N.T, 0, atol=1e-7)


@pytest.mark.parametrize("arm", ARMS[:3], ids=["tableI", "general", "payload"])
@pytest.mark.parametrize("state", general_states(4, seed=11), ids=lambda s: "")
def test_power_balance(arm, state, rng):
    # dE/dt = dq . (u + d) for any applied torque, at general states.
    q, dq = state
    u, d = rng.normal(size=2), rng.normal(size=2)
    ddq = mc.forward_dynamics(arm, q, dq, u, d)
    h = 1e-6
    e_plus = mc.total_energy(arm, q + h * dq + 0.5 * h * h * ddq, dq + h * ddq)
    e_minus = mc.total_energy(arm, q - h * dq + 0.5 * h * h * ddq, dq - h * ddq)
    assert (e_plus - e_minus) / (2 * h) == pytest.approx(dq @ (u + d),
                                                         rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("arm", ARMS, ids=["tableI", "general", "payload",
                                           "payload-general"])
def test_energy_conserved_unforced(arm):
    k = arm.lumped()

    def f(t, x):
        a1, a2 = accel_terms(k, x[0], x[1], x[2], x[3], 0.0, 0.0)
        return [x[2], x[3], a1, a2]

    x0 = [0.7, -1.1, 1.5, -2.0]
    sol = solve_ivp(f, (0, 5), x0, rtol=1e-11, atol=1e-12,
                    t_eval=np.linspace(0, 5, 51))
    E = [mc.total_energy(arm, x[:2], x[2:]) for x in sol.y.T]
    E0 = E[0]
    assert np.max(np.abs(np.array(E) - E0)) < 1e-8 * max(1.0, abs(E0))
    # and the motion is far from trivial (a swinging arm)
    assert np.ptp(sol.y[0]) > 0.5


@pytest.mark.parametrize("state", general_states(5, seed=3), ids=lambda s: "")
def test_inverse_dynamics_inverts_forward(state, rng):
    q, dq = state
    u = rng.normal(size=2) * 5
    ddq = mc.forward_dynamics(None, q, dq, u)
    np.testing.assert_allclose(mc.inverse_dynamics(None, q, dq, ddq), u,
                               rtol=1e-12, atol=1e-12)


def test_gravity_is_gradient_of_potential():
    q = np.array([0.4, -1.3])
    h = 1e-6
    grad = [(mc.potential_energy(None, q + h * e)
             - mc.potential_energy(None, q - h * e)) / (2 * h)
            for e in np.eye(2)]
    np.testing.assert_allclose(mc.gravity(None, q), grad, rtol=1e-8)


def test_payload_equals_point_mass_at_tip(lagrange):
    # effective() folds the tip mass into link 2; compare with the
    # derivation that carries the point mass explicitly.
    fD, fC, fG = lagrange
    arm = mc.ArmParams(payload=0.8)
    eff = arm.effective()
    assert eff.payload == 0.0 and eff.m2 == pytest.approx(1.8)
    q, dq = np.array([0.3, 1.2]), np.array([-0.4, 0.9])
    np.testing.assert_allclose(mc.mass_matrix(eff, q),
                               np.array(fD(_syms(arm), q), dtype=float),
                               rtol=1e-12)
    np.testing.assert_allclose(mc.coriolis_matrix(eff, q, dq) @ dq,
                               np.array(fC(_syms(arm), q, dq), dtype=float).ravel(),
                               rtol=1e-12)


def test_forward_kinematics_at_general_configuration():
    elbow, tip = mc.forward_kinematics(None, [0.3, 0.5])
    np.testing.assert_allclose(elbow, [0.5 * math.cos(0.3), 0.5 * math.sin(0.3)])
    np.testing.assert_allclose(tip, elbow + [0.5 * math.cos(0.8),
                                             0.5 * math.sin(0.8)])


# ---------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, exc, phrase", [
    ({"m1": 0.0}, ValueError, "m1 must be positive"),
    ({"m2": -1.0}, ValueError, "m2 must be positive"),
    ({"l1": 0.0}, ValueError, "l1 must be positive"),
    ({"lc2": 0.6}, ValueError, "must not exceed"),
    ({"I1": -0.1}, ValueError, "I1 must be non-negative"),
    ({"payload": -0.5}, ValueError, "payload must be non-negative"),
    ({"g": float("nan")}, ValueError, "must be finite"),
    ({"m1": float("inf")}, ValueError, "must be finite"),
    ({"m1": "1"}, TypeError, "must be a real number"),
    ({"m1": True}, TypeError, "must be a real number"),
])
def test_bad_parameters(kwargs, exc, phrase):
    with pytest.raises(exc, match=phrase):
        mc.ArmParams(**kwargs)


def test_params_immutable():
    arm = mc.ArmParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        arm.m1 = 2.0


@pytest.mark.parametrize("func, args, exc, phrase", [
    (mc.mass_matrix, (None, [0.0]), ValueError, "shape"),
    (mc.mass_matrix, (None, [0.0, float("nan")]), ValueError, "finite"),
    (mc.mass_matrix, (None, "ab"), TypeError, "2 real numbers"),
    (mc.coriolis_matrix, (None, [0, 0], [0, 0, 0]), ValueError, "shape"),
    (mc.forward_dynamics, (None, [0, 0], [0, 0], [1, float("inf")]),
     ValueError, "finite"),
    (mc.gravity, ({"m1": 1}, [0, 0]), TypeError, "ArmParams"),
])
def test_bad_arrays(func, args, exc, phrase):
    with pytest.raises(exc, match=phrase):
        func(*args)


def test_free_motion_conserves_energy_and_warns_when_loose():
    import warnings as _w

    from manipctl.sim.free_motion import simulate_free
    with _w.catch_warnings():
        _w.simplefilter("error")
        resp = simulate_free(initial_state=(0.9, -0.4, 1.0, -0.5), t_final=4.0)
    assert resp.energy_drift < 1e-6
    assert np.ptp(resp.states[0]) > 0.5
    # Loose tolerances drift: the health check must say so.
    with pytest.warns(mc.ManipctlWarning, match="energy drift"):
        loose = simulate_free(initial_state=(0.9, -0.4, 1.0, -0.5),
                              t_final=4.0, rtol=1e-2, atol=1e-2)
    assert loose.energy_drift > 1e-6


def test_free_motion_is_work_bounded():
    from manipctl.sim.free_motion import simulate_free
    with pytest.raises(mc.SimulationError, match="max_rhs_evals"):
        simulate_free(t_final=50.0, max_rhs_evals=300)


def test_an_arm_whose_mass_matrix_is_singular_in_some_pose_is_refused():
    # link 1 with no inertia about its joint: det D = 0 when the arm is
    # stretched out (q2 = 0), so D^-1 does not exist there
    with pytest.raises(ValueError, match="singular or nearly so"):
        mc.ArmParams(I1=0.0, I2=0.0, lc1=1e-9)
    # the fuzzer's example: vanishing masses, no link-1 inertia
    with pytest.raises(ValueError, match="each link needs inertia"):
        mc.ArmParams(m1=2.1e-133, m2=2.1e-133, I1=0.0)
    # a light but well-posed arm is accepted, and its D is well conditioned
    arm = mc.ArmParams(m1=1e-3, I1=0.0)
    for q2 in np.linspace(-np.pi, np.pi, 73):
        assert np.linalg.cond(mc.mass_matrix(arm, (0.0, q2))) < 1e3


def test_singularity_bound_uses_the_worst_pose():
    # det D(q2) = a3 (a1 - a3) - a2^2 cos^2 q2 and the trace, scanned over
    # q2 numerically, against the closed forms the check relies on
    rng = np.random.default_rng(7)
    for _ in range(20):
        l1, l2 = rng.uniform(0.2, 1.0, 2)
        arm = mc.ArmParams(m1=rng.uniform(0.1, 3), m2=rng.uniform(0.1, 3),
                           l1=l1, l2=l2, lc1=l1 * rng.uniform(0.1, 1),
                           lc2=l2 * rng.uniform(0.1, 1), I1=rng.uniform(0, .5),
                           I2=rng.uniform(0, .5), payload=rng.uniform(0, 1))
        a1, a2, a3, _, _ = arm.lumped()
        Ds = [mc.mass_matrix(arm, (0.0, q2)) for q2 in np.linspace(-np.pi, np.pi, 721)]
        assert min(np.linalg.det(D) for D in Ds) == pytest.approx(
            a3 * (a1 - a3) - a2 * a2, rel=1e-9)
        assert max(np.trace(D) for D in Ds) == pytest.approx(
            a1 + 2 * abs(a2) + a3, rel=1e-12)

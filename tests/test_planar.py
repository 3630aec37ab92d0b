"""The planar n-link arm (issue 12): generated dynamics against independent physics.

Nothing here reuses the symbolic derivation: D, C and G are checked against a
recursive Newton-Euler inverse dynamics (:func:`rnea`) and a Jacobian
construction of D and its exact time derivative (:func:`jacobian_mass`),
both written below from the mechanics of a serial planar chain, with the tip
payload as a separate point mass (not folded in by the parallel-axis rule).
"""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import manipctl as mc
from manipctl.model import _derive
from manipctl.model.planar import N_MAX, PlanarArm, planar_arm


# ---------------------------------------------------------------------------
# Independent physics (plain numpy, absolute angles)
# ---------------------------------------------------------------------------

def _params(arm):
    return (np.array(arm.masses), np.array(arm.lengths), np.array(arm.com),
            np.array(arm.inertias), arm.g, arm.payload)


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def rnea(arm, q, dq, ddq):
    """Joint torques of the planar chain by recursive Newton-Euler.

    Forward pass: link angular velocity/acceleration and the linear
    acceleration of every joint and centre of mass (gravity as an upward
    base acceleration).  Backward pass: force and moment balance of each
    link about its joint, the payload a point mass at the tip.
    """
    m, l, lc, inertia, g, mp = _params(arm)
    n = len(m)
    theta = np.cumsum(q)
    w = np.cumsum(dq)
    al = np.cumsum(ddq)
    a_joint = np.array([0.0, g])   # fictitious upward acceleration = gravity
    a_com, a_end = [], []
    for i in range(n):
        e = np.array([math.cos(theta[i]), math.sin(theta[i])])
        e_perp = np.array([-e[1], e[0]])
        # a_P = a_O + alpha x r - w^2 r for a point at r = rho e from joint O
        a_com.append(a_joint + lc[i] * (al[i] * e_perp - w[i] ** 2 * e))
        a_joint = a_joint + l[i] * (al[i] * e_perp - w[i] ** 2 * e)
        a_end.append(a_joint)
    force = mp * a_end[-1]          # the payload, carried by the last link
    moment = 0.0
    tau = np.zeros(n)
    for i in reversed(range(n)):
        e = np.array([math.cos(theta[i]), math.sin(theta[i])])
        f_com = m[i] * a_com[i]
        # moment about joint i: own inertia, own mass, what it carries
        moment = (inertia[i] * al[i] + _cross(lc[i] * e, f_com)
                  + _cross(l[i] * e, force) + moment)
        force = force + f_com
        tau[i] = moment
    return tau


def jacobian_mass(arm, q, dq=None):
    """D(q) from the centre-of-mass Jacobians, and D'(q, dq) exactly.

    ``J_i[:, j] = sum_{p=j}^{i} r_p (-sin, cos)(theta_p)`` with ``r_p = l_p``
    (``p < i``) or ``lc_i``; the payload is a point at the tip of link n.
    """
    m, l, lc, inertia, g, mp = _params(arm)
    n = len(m)
    theta = np.cumsum(q)
    w = np.cumsum(dq) if dq is not None else np.zeros(n)
    D = np.zeros((n, n))
    Ddot = np.zeros((n, n))
    bodies = [(m[i], i, lc[i]) for i in range(n)] + [(mp, n - 1, l[n - 1])]
    for mass, i, r_last in bodies:
        J = np.zeros((2, n))
        Jd = np.zeros((2, n))
        for j in range(i + 1):
            for p in range(j, i + 1):
                r = r_last if p == i else l[p]
                c, s = math.cos(theta[p]), math.sin(theta[p])
                J[:, j] += r * np.array([-s, c])
                Jd[:, j] += r * np.array([-c, -s]) * w[p]
        D += mass * J.T @ J
        Ddot += mass * (Jd.T @ J + J.T @ Jd)
    for i in range(n):
        a = np.array([1.0] * (i + 1) + [0.0] * (n - i - 1))
        D += inertia[i] * np.outer(a, a)
    return D, Ddot


def potential(arm, q):
    m, l, lc, inertia, g, mp = _params(arm)
    theta = np.cumsum(q)
    y = 0.0
    total = 0.0
    for i in range(len(m)):
        total += m[i] * g * (y + lc[i] * math.sin(theta[i]))
        y += l[i] * math.sin(theta[i])
    return total + mp * g * y


def random_arm(rng, n, payload=0.0):
    lengths = rng.uniform(0.3, 1.2, n)
    return planar_arm(n, masses=rng.uniform(0.5, 3.0, n), lengths=lengths,
                      com=lengths * rng.uniform(0.2, 1.0, n),
                      inertias=rng.uniform(0.01, 0.5, n),
                      gravity=rng.uniform(5.0, 12.0), payload=payload)


def random_state(rng, n):
    """A general configuration: no angle near 0 or pi (no special symmetry)."""
    q = rng.uniform(0.3, 2.8, n) * rng.choice([-1.0, 1.0], n)
    return q, rng.uniform(-2.0, 2.0, n), rng.uniform(-3.0, 3.0, n)


# ---------------------------------------------------------------------------
# n = 2 is the closed-form Table I arm
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("payload", [0.0, 0.8])
def test_two_links_equal_the_closed_form_table_I_arm(rng, payload):
    closed = mc.ArmParams(payload=payload)
    arm = planar_arm(2, payload=payload)
    assert arm.n == 2 and arm.constants().shape == (9,)
    for _ in range(20):
        q, dq, f = random_state(rng, 2)
        np.testing.assert_allclose(arm.mass(q), closed.mass(q),
                                   rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(arm.coriolis(q, dq), closed.coriolis(q, dq),
                                   rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(arm.gravity(q), closed.gravity(q),
                                   rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(arm.acceleration(q, dq, f),
                                   closed.acceleration(q, dq, f),
                                   rtol=1e-12, atol=1e-12)
        assert arm.potential_energy(q) == pytest.approx(
            mc.potential_energy(closed, q), rel=1e-14, abs=1e-14)
        assert arm.kinetic_energy(q, dq) == pytest.approx(
            mc.kinetic_energy(closed, q, dq), rel=1e-14, abs=1e-14)


def test_two_links_from_random_arm_params(rng):
    for _ in range(5):
        p = mc.ArmParams(m1=rng.uniform(0.5, 3), m2=rng.uniform(0.5, 3),
                         I1=rng.uniform(0, 1), I2=rng.uniform(0, 1),
                         l1=0.8, l2=0.6, lc1=rng.uniform(0.1, 0.8),
                         lc2=rng.uniform(0.1, 0.6), g=rng.uniform(0, 12),
                         payload=rng.uniform(0, 2))
        arm = PlanarArm.from_arm_params(p)
        q, dq, _ = random_state(rng, 2)
        np.testing.assert_allclose(arm.mass(q), p.mass(q), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(arm.coriolis(q, dq), p.coriolis(q, dq),
                                   rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(arm.gravity(q), p.gravity(q),
                                   rtol=1e-14, atol=1e-14)
        elbow, tip = mc.forward_kinematics(p, q)
        pos = arm.forward_kinematics(q)
        np.testing.assert_allclose(pos[:, 1], elbow, atol=1e-15)
        np.testing.assert_allclose(pos[:, 2], tip, atol=1e-15)


def test_symbolic_two_link_terms_are_the_closed_form_exactly():
    import sympy as sp
    d = _derive.derive(2)
    m1, m2, l1, l2, lc1, lc2, I1, I2, g = d["c"]
    q1, q2 = d["q"]
    dq1, dq2 = d["dq"]
    a1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2) + I1 + I2
    a2, a3 = m2 * l1 * lc2, m2 * lc2**2 + I2
    b1, b2 = (m1 * lc1 + m2 * l1) * g, m2 * lc2 * g
    h = -a2 * sp.sin(q2)
    D = sp.Matrix([[a1 + 2 * a2 * sp.cos(q2), a3 + a2 * sp.cos(q2)],
                   [a3 + a2 * sp.cos(q2), a3]])
    C = sp.Matrix([[h * dq2, h * (dq1 + dq2)], [-h * dq1, 0]])
    G = sp.Matrix([b1 * sp.cos(q1) + b2 * sp.cos(q1 + q2), b2 * sp.cos(q1 + q2)])
    w = dict(d["w"])
    assert sp.expand(d["D"] - D) == sp.zeros(2, 2)
    assert sp.expand(d["C"].xreplace(w) - C) == sp.zeros(2, 2)
    assert sp.expand(d["G"] - G) == sp.zeros(2, 1)


def test_arm_params_stays_the_two_link_arm():
    assert mc.ArmParams().n == 2 and not isinstance(mc.ArmParams(), PlanarArm)
    assert mc.planar_arm is planar_arm and mc.PlanarArm is PlanarArm


# ---------------------------------------------------------------------------
# Against recursive Newton-Euler (independent of the derivation)
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("n", [3, 5])
@pytest.mark.parametrize("payload", [0.0, 0.6])
def test_D_C_G_against_recursive_newton_euler(rng, n, payload):
    arm = random_arm(rng, n, payload)
    for _ in range(10):
        q, dq, ddq = random_state(rng, n)
        G = rnea(arm, q, np.zeros(n), np.zeros(n))
        np.testing.assert_allclose(arm.gravity(q), G, rtol=1e-10, atol=1e-10)
        cols = np.column_stack([rnea(arm, q, np.zeros(n), e) - G
                                for e in np.eye(n)])
        np.testing.assert_allclose(arm.mass(q), cols, rtol=1e-10, atol=1e-10)
        tau = rnea(arm, q, dq, ddq)
        mine = arm.mass(q) @ ddq + arm.coriolis(q, dq) @ dq + arm.gravity(q)
        np.testing.assert_allclose(mine, tau, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(arm.inverse_dynamics(q, dq, ddq), tau,
                                   rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(arm.coriolis_vector(q, dq),
                                   arm.coriolis(q, dq) @ dq,
                                   rtol=1e-12, atol=1e-12)
        # forward dynamics inverts the independent inverse dynamics
        np.testing.assert_allclose(arm.acceleration(q, dq, tau), ddq,
                                   rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau - 0.5, [0.5] * n),
                                   ddq, rtol=1e-9, atol=1e-9)


def test_the_reference_physics_is_itself_consistent(rng):
    """The two test-side constructions agree with each other (guards the guard)."""
    arm = random_arm(rng, 4, payload=0.3)
    q, dq, _ = random_state(rng, 4)
    G = rnea(arm, q, np.zeros(4), np.zeros(4))
    cols = np.column_stack([rnea(arm, q, np.zeros(4), e) - G for e in np.eye(4)])
    D, Ddot = jacobian_mass(arm, q, dq)
    np.testing.assert_allclose(cols, D, atol=1e-12)
    h = 1e-6
    Dp, _ = jacobian_mass(arm, q + h * dq)
    Dm, _ = jacobian_mass(arm, q - h * dq)
    np.testing.assert_allclose(Ddot, (Dp - Dm) / (2 * h), atol=1e-7)
    grad = np.array([(potential(arm, q + h * e) - potential(arm, q - h * e))
                     / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(grad, G, atol=1e-7)


# ---------------------------------------------------------------------------
# Structure: D SPD, D' - 2C skew, energy
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_mass_is_symmetric_positive_definite_and_skew_property(rng, n):
    arm = random_arm(rng, n, payload=0.4)
    for _ in range(10):
        q, dq, _ = random_state(rng, n)
        D = arm.mass(q)
        np.testing.assert_array_equal(D, D.T)
        assert np.linalg.eigvalsh(D).min() > 0
        D_ref, Ddot = jacobian_mass(arm, q, dq)
        np.testing.assert_allclose(D, D_ref, rtol=1e-12, atol=1e-12)
        N = Ddot - 2 * arm.coriolis(q, dq)
        assert np.abs(N + N.T).max() < 1e-11 * max(1.0, np.abs(N).max())
        # and C is the Christoffel form, not just any C with C dq right:
        # D' = C + C^T holds for it alone
        C = arm.coriolis(q, dq)
        np.testing.assert_allclose(C + C.T, Ddot, rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_energy_balance_pointwise(rng, n):
    """dE/dt = dq . (u + d), with D' and G from the independent physics."""
    arm = random_arm(rng, n, payload=0.2)
    for _ in range(5):
        q, dq, f = random_state(rng, n)
        ddq = arm.acceleration(q, dq, f)
        D, Ddot = jacobian_mass(arm, q, dq)
        G = rnea(arm, q, np.zeros(n), np.zeros(n))
        dE = dq @ D @ ddq + 0.5 * dq @ Ddot @ dq + G @ dq
        assert dE == pytest.approx(dq @ f, rel=1e-10, abs=1e-10)
        assert arm.potential_energy(q) == pytest.approx(potential(arm, q),
                                                        rel=1e-12, abs=1e-12)
        assert arm.kinetic_energy(q, dq) == pytest.approx(0.5 * dq @ D @ dq,
                                                          rel=1e-12)


def _integrate(arm, x0, f, t_final):
    n = arm.n

    def rhs(t, x):
        return np.concatenate([x[n:], arm.acceleration(x[:n], x[n:], f)])

    sol = solve_ivp(rhs, (0.0, t_final), x0, method="DOP853", rtol=1e-12,
                    atol=1e-12, dense_output=False,
                    t_eval=np.linspace(0, t_final, 21))
    assert sol.success
    return sol.y


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6])
def test_energy_is_conserved_without_torque(rng, n):
    arm = random_arm(rng, n, payload=0.3)
    q, dq, _ = random_state(rng, n)
    y = _integrate(arm, np.concatenate([q, dq]), np.zeros(n), 1.5)
    E = np.array([arm.total_energy(x[:n], x[n:]) for x in y.T])
    scale = max(abs(E[0]), arm.kinetic_energy(q, dq))
    assert np.abs(E - E[0]).max() / scale < 1e-8
    assert np.abs(y[:n, -1] - q).max() > 0.1      # it did move


@pytest.mark.parametrize("n", [2, 4, 6])
def test_work_of_a_constant_torque(rng, n):
    """With constant u + d = f, E - f . q is conserved (dE/dt = dq . f)."""
    arm = random_arm(rng, n)
    q, dq, f = random_state(rng, n)
    y = _integrate(arm, np.concatenate([q, dq]), f, 1.0)
    H = np.array([arm.total_energy(x[:n], x[n:]) - f @ x[:n] for x in y.T])
    E = np.array([arm.total_energy(x[:n], x[n:]) for x in y.T])
    assert np.abs(E - E[0]).max() > 1e-3           # the torque did work
    assert np.abs(H - H[0]).max() / max(1.0, abs(H[0])) < 1e-8


def test_potential_gradient_is_gravity(rng):
    arm = random_arm(rng, 5)
    q, _, _ = random_state(rng, 5)
    h = 1e-6
    grad = [(arm.potential_energy(q + h * e) - arm.potential_energy(q - h * e))
            / (2 * h) for e in np.eye(5)]
    np.testing.assert_allclose(grad, arm.gravity(q), atol=1e-7)


# ---------------------------------------------------------------------------
# Parameters, payload, kinematics
# ---------------------------------------------------------------------------

def test_defaults_extend_table_I_and_scalars_broadcast():
    arm = planar_arm(4)
    assert arm.masses == (1.0,) * 4 and arm.lengths == (0.5,) * 4
    assert arm.com == (0.25,) * 4 and arm.inertias == (0.25,) * 4
    assert arm.g == 9.81 and arm.payload == 0.0
    assert planar_arm(3, masses=2) == planar_arm(3, masses=[2.0, 2.0, 2.0])
    assert hash(planar_arm(3)) == hash(planar_arm(3))
    assert planar_arm(3).constants().tolist() == (
        [1.0] * 3 + [0.5] * 3 + [0.25] * 3 + [0.25] * 3 + [9.81])
    with pytest.raises(dataclasses_frozen_error()):
        arm.n = 3


def dataclasses_frozen_error():
    import dataclasses
    return dataclasses.FrozenInstanceError


def test_payload_is_folded_into_the_last_link():
    arm = planar_arm(3, payload=0.5)
    eff = arm.effective()
    assert eff.payload == 0 and eff.masses == (1.0, 1.0, 1.5)
    assert eff.com[-1] == pytest.approx((0.25 + 0.5 * 0.5) / 1.5)
    # parallel axis: inertia about the new centre of mass
    c = eff.com[-1]
    assert eff.inertias[-1] == pytest.approx(0.25 + 1.0 * (0.25 - c) ** 2
                                             + 0.5 * (0.5 - c) ** 2)
    assert arm.with_payload(0.5) == arm
    np.testing.assert_array_equal(arm.constants(), eff.constants())
    assert planar_arm(3).effective() == planar_arm(3)


def test_forward_kinematics_positions_and_trajectories():
    arm = planar_arm(3, lengths=[1.0, 0.5, 0.25])
    pos = arm.forward_kinematics([0.0, math.pi / 2, math.pi / 2])
    np.testing.assert_allclose(pos, [[0, 1, 1, 0.75], [0, 0, 0.5, 0.5]],
                               atol=1e-15)
    traj = np.array([[0.0, 0.1, 0.2], [0.0, 0.0, 0.3], [0.1, 0.2, 0.0]])
    many = arm.forward_kinematics(traj)
    assert many.shape == (2, 4, 3)
    for k in range(3):
        np.testing.assert_allclose(many[:, :, k], arm.forward_kinematics(traj[:, k]))


def test_one_link_is_a_pendulum():
    arm = planar_arm(1, masses=2.0, lengths=1.0, com=0.5, inertias=0.1)
    assert arm.mass([0.7])[0, 0] == pytest.approx(0.1 + 2.0 * 0.25)
    assert arm.coriolis([0.7], [3.0])[0, 0] == 0.0
    assert arm.gravity([0.7])[0] == pytest.approx(2.0 * 9.81 * 0.5 * math.cos(0.7))


# ---------------------------------------------------------------------------
# Kernels: plain floats, cached, compilable
# ---------------------------------------------------------------------------

def test_kernel_module_interface():
    k = planar_arm(3).kernels
    assert (k.N, k.N_CONSTANTS) == (3, 13)
    assert k.CONSTANTS[:3] == ("m1", "m2", "m3") and k.CONSTANTS[-1] == "g"
    with open(k.__file__ if os.path.isfile(k.__file__) else os.devnull) as fh:
        source = fh.read()
    assert "sympy" not in source.split('"""', 2)[-1]
    arm = planar_arm(3)
    out = np.empty((3, 3))
    k.mass_k(arm.constants(), np.array([0.1, 0.2, 0.3]), out)
    np.testing.assert_array_equal(out, arm.mass([0.1, 0.2, 0.3]))
    vec = np.empty(3)
    q, dq, f = np.array([0.1, 0.2, 0.3]), np.array([1.0, -1.0, 2.0]), np.ones(3)
    k.acceleration_k(arm.constants(), q, dq, f, vec)   # the pure-loop solve
    np.testing.assert_allclose(vec, arm.acceleration(q, dq, f), rtol=1e-12)


def test_parameters_are_arguments_not_baked_in():
    a, b = planar_arm(3), planar_arm(3, masses=[3.0, 2.0, 1.0], gravity=1.0)
    assert a.kernels is b.kernels
    assert not np.allclose(a.gravity([0.1, 0.2, 0.3]), b.gravity([0.1, 0.2, 0.3]))


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(_derive, "_MEMORY", {})
    return tmp_path


def test_disk_cache_is_written_and_read(fresh_cache, monkeypatch):
    first = _derive.kernels(2)
    files = list((fresh_cache / "planar").glob("planar_n2_*.py"))
    assert len(files) == 1 and _derive.cache_key() in files[0].name
    assert first.__file__ == str(files[0])
    assert not list((fresh_cache / "planar").glob("*.tmp"))   # atomic write

    def no_generation(*args, **kwargs):
        raise AssertionError("regenerated although cached")

    monkeypatch.setattr(_derive, "_MEMORY", {})
    monkeypatch.setattr(_derive, "kernel_source", no_generation)
    again = _derive.kernels(2)
    assert again is not first and again.KEY == first.KEY
    assert _derive.kernels(2) is again                      # memory cache


def test_damaged_cache_file_is_regenerated(fresh_cache, monkeypatch):
    _derive.kernels(1)
    path, = (fresh_cache / "planar").glob("planar_n1_*.py")
    path.write_text("# garbage\ndef mass_k(:\n")
    monkeypatch.setattr(_derive, "_MEMORY", {})
    module = _derive.kernels(1)
    assert module.N == 1 and "def mass_k(c, q, out)" in path.read_text()


def test_unusable_cache_folder_falls_back(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(blocker / "sub"))
    folder = _derive.cache_dir()
    assert folder is not None and not folder.startswith(str(blocker))


def test_no_cache_folder_at_all_still_works(monkeypatch):
    monkeypatch.setattr(_derive, "_MEMORY", {})
    monkeypatch.setattr(_derive, "_JIT", {})
    monkeypatch.setattr(_derive, "cache_dir", lambda: None)
    module = _derive.kernels(1)
    assert module.__file__.startswith("<") and module.N == 1
    out = np.empty((1, 1))
    module.mass_k([1.0, 0.5, 0.25, 0.25, 9.81], [0.3], out)
    assert out[0, 0] == pytest.approx(0.25 + 0.25 ** 2)


def test_cache_folder_others_can_write_is_not_used(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    (shared / "planar").mkdir(parents=True)
    os.chmod(shared / "planar", 0o777)
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(shared))
    folder = _derive.cache_dir()
    assert folder is None or not folder.startswith(str(shared))


def test_stale_derivations_are_pruned(fresh_cache):
    folder = fresh_cache / "planar"
    folder.mkdir(mode=0o700)
    stale = folder / "planar_n1_0000000000000000.py"
    stale.write_text("# old")
    other_n = folder / "planar_n2_0000000000000000.py"
    other_n.write_text("# old, other n")
    _derive.kernels(1)
    assert not stale.exists() and other_n.exists()


def test_numba_compiles_the_kernels():
    pytest.importorskip("numba")
    arm = planar_arm(2)
    jit = arm.jit_kernels()
    c = arm.constants()
    q, dq, f = np.array([0.3, -0.4]), np.array([1.0, 2.0]), np.array([0.5, 1.0])
    out = np.empty((2, 2))
    jit.coriolis_k(c, q, dq, out)
    np.testing.assert_allclose(out, arm.coriolis(q, dq), rtol=1e-14, atol=1e-15)
    vec = np.empty(2)
    jit.acceleration_k(c, q, dq, f, vec)
    np.testing.assert_allclose(vec, mc.ArmParams().acceleration(q, dq, f),
                               rtol=1e-12)
    assert jit.potential_k(c, q) == pytest.approx(arm.potential_energy(q))


# ---------------------------------------------------------------------------
# Bad input: one clear error each
# ---------------------------------------------------------------------------

BAD = [
    ("n zero", lambda: planar_arm(0), ValueError, f"from 1 to {N_MAX}"),
    ("n too many", lambda: planar_arm(N_MAX + 1), ValueError, f"from 1 to {N_MAX}"),
    ("n float", lambda: planar_arm(3.0), TypeError, "must be an integer"),
    ("n bool", lambda: planar_arm(True), TypeError, "must be an integer"),
    ("n string", lambda: planar_arm("3"), TypeError, "must be an integer"),
    ("masses count", lambda: planar_arm(3, masses=[1, 2]), ValueError,
     "masses must have n = 3 entries"),
    ("masses negative", lambda: planar_arm(2, masses=[1, -1]), ValueError,
     "masses[1] must be positive"),
    ("masses nan", lambda: planar_arm(2, masses=[1, math.nan]), ValueError,
     "masses[1] must be finite"),
    ("masses string", lambda: planar_arm(2, masses="12"), TypeError,
     "masses must be a number or 2 numbers"),
    ("masses complex", lambda: planar_arm(2, masses=[1, 1j]), TypeError,
     "masses[1] must be a real number"),
    ("masses bool", lambda: planar_arm(2, masses=[1, True]), TypeError,
     "masses[1] must be a real number"),
    ("masses huge", lambda: planar_arm(2, masses=1e7), ValueError,
     "too large: at most 1e+06"),
    ("lengths zero", lambda: planar_arm(2, lengths=[0.5, 0]), ValueError,
     "lengths[1] must be positive"),
    ("lengths inf", lambda: planar_arm(2, lengths=math.inf), ValueError,
     "must be finite"),
    ("com off link", lambda: planar_arm(2, com=[0.25, 0.6]), ValueError,
     "com[1] = 0.6 must not exceed lengths[1] = 0.5"),
    ("com zero", lambda: planar_arm(2, com=0.0), ValueError,
     "com[0] must be positive"),
    ("inertia negative", lambda: planar_arm(2, inertias=[0.1, -0.1]),
     ValueError, "inertias[1] must be non-negative"),
    ("gravity negative", lambda: planar_arm(2, gravity=-9.81), ValueError,
     "g must be non-negative"),
    ("gravity string", lambda: planar_arm(2, gravity="9.81"), TypeError,
     "g must be a real number"),
    ("payload negative", lambda: planar_arm(2, payload=-1), ValueError,
     "payload must be non-negative"),
    ("payload nan", lambda: planar_arm(2, payload=math.nan), ValueError,
     "payload must be finite"),
    ("energy q count", lambda: planar_arm(3).kinetic_energy([0, 0], [0, 0, 0]),
     ValueError, "q must have 3 entries"),
    ("dynamics d count",
     lambda: planar_arm(3).forward_dynamics([0] * 3, [0] * 3, [0] * 3, [1, 2]),
     ValueError, "d must have 3 entries"),
    ("inverse complex",
     lambda: planar_arm(2).inverse_dynamics([0, 1j], [0, 0], [0, 0]),
     TypeError, "q must be 2 real numbers"),
    ("kinematics shape", lambda: planar_arm(3).forward_kinematics([0, 0]),
     ValueError, "q must have shape (3,) or (3, N)"),
    ("kinematics nan",
     lambda: planar_arm(2).forward_kinematics([0, math.nan]), ValueError,
     "q must be finite"),
    ("from_arm_params type", lambda: PlanarArm.from_arm_params(planar_arm(2)),
     TypeError, "params must be an ArmParams"),
]


@pytest.mark.parametrize("what, call, exc, phrase", BAD,
                         ids=[row[0] for row in BAD])
def test_bad_input_is_refused_clearly(what, call, exc, phrase):
    with pytest.raises(exc) as info:
        call()
    assert phrase in str(info.value)

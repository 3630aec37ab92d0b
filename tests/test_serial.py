"""Spatial serial arms (issue 24): the arm protocol, DH, URDF, built-in robots.

The oracle is pinocchio (PyPI ``pin``), an independent C++ implementation
of the same algorithms: its ``crba``, ``computeCoriolisMatrix``,
``computeGeneralizedGravity`` and ``rnea`` on models that this file builds
itself (from the URDF files through pinocchio's own parser, or from a DH
table through the few lines of :func:`_dh_placements` below, which share no
code with :mod:`manipctl.model.dh`).  Without pinocchio those tests skip,
except under ``CI=true`` where they fail.  The rest checks identities that
hold for any correct model: the closed-form 2-link arm, the sympy-derived
planar arms, skew-symmetry of ``dD/dt - 2C`` by finite differences, energy
conservation of the free arm, ``G`` as the gradient of the potential.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import typing

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import manipctl as mc
from manipctl.model import protocol, serial
from manipctl.model.robots import BUILTIN

IN_CI = os.environ.get("CI", "").lower() == "true"

#: Relative agreement with pinocchio (the issue's bound).  Both sides are
#: double-precision evaluations of the same quantities by different
#: algorithms; their round-off is of the order of 1e-15 relative (seen:
#: below 1e-13), so 1e-9 leaves a wide margin and still catches any wrong
#: term, which changes results at the 1e-3 level or more.
REL = 1e-9

N_CONFIGS = 200


def _need(module):
    """Import `module`, or skip (fail under CI=true) saying how to get it."""
    try:
        return __import__(module)
    except ImportError:
        if IN_CI:
            raise
        pytest.skip(f"{module} is not installed (pip install "
                    "'manipctl[robots]'); the cross-check against pinocchio "
                    "needs it")


@pytest.fixture(scope="module")
def pin():
    return _need("pinocchio")


def _robots_dir():
    try:
        return mc.model.robots.robots_dir()
    except ValueError:
        if IN_CI:
            raise
        pytest.skip("example-robot-data is not installed (pip install "
                    "'manipctl[robots]')")


# ---------------------------------------------------------------------------
# Independent pinocchio models
# ---------------------------------------------------------------------------

def _dh_placements(rows, convention):
    """Per joint: (fixed SE3 before the joint as 4x4, SE3 of DH frame i in
    the moving frame as 4x4), written from the DH definitions directly."""
    def rz(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])

    def rx(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])

    def trans(x, z):
        T = np.eye(4)
        T[0, 3], T[2, 3] = x, z
        return T

    out, carry = [], np.eye(4)
    for theta, d, a, alpha, kind in rows:
        if convention == "standard":
            # T = Rz(theta + q) Tz(d) Tx(a) Rx(alpha)  (revolute), or
            # T = Rz(theta) Tz(d + q) Tx(a) Rx(alpha)  (prismatic)
            if kind == "R":
                before, after = carry @ rz(theta), trans(0, d) @ trans(a, 0) @ rx(alpha)
            else:
                before, after = carry @ rz(theta) @ trans(0, d), trans(a, 0) @ rx(alpha)
            carry = after
        else:
            # T = Rx(alpha) Tx(a) Rz(theta + q) Tz(d): Tz(d) and Rz commute
            before = rx(alpha) @ trans(a, 0) @ rz(theta) @ trans(0, d)
            after = np.eye(4)
        out.append((before, after))
    return out, carry


def pin_from_dh(pin, rows, masses, com, inertias, armature, convention,
                gravity=(0, 0, -9.81)):
    """A pinocchio model of a DH arm: joint about/along z, bodies placed at
    DH frame i relative to the moving frame."""
    model = pin.Model()
    model.gravity = pin.Motion(np.array(gravity, dtype=float), np.zeros(3))
    placements, _ = _dh_placements(rows, convention)
    parent = 0
    for i, ((before, after), row) in enumerate(zip(placements, rows)):
        joint = pin.JointModelRZ() if row[4] == "R" else pin.JointModelPZ()
        parent = model.addJoint(parent, joint,
                                pin.SE3(before[:3, :3], before[:3, 3]), f"j{i}")
        inertia = pin.Inertia(masses[i], np.asarray(com[i], float),
                              np.asarray(inertias[i], float))
        model.appendBodyToJoint(parent, inertia,
                                pin.SE3(after[:3, :3], after[:3, 3]))
    model.armature = np.asarray(armature, dtype=float)
    return model


PUMA_ROWS = None


def _puma_pin(pin):
    """Pinocchio's Puma 560 from the same published numbers (typed again)."""
    inch = 0.0254
    pi = np.pi
    rows = [(0, 26.45 * inch, 0, pi / 2, "R"), (0, 0, 0.4318, 0, "R"),
            (0, 0.15005, 0.0203, -pi / 2, "R"), (0, 0.4318, 0, pi / 2, "R"),
            (0, 0, 0, -pi / 2, "R"), (0, 0, 0, 0, "R")]
    masses = [0, 17.4, 4.8, 0.82, 0.34, 0.09]
    com = [[0, 0, 0], [-0.3638, 0.006, 0.2275], [-0.0203, -0.0141, 0.070],
           [0, 0.019, 0], [0, 0, 0], [0, 0, 0.032]]
    inertias = [np.diag(d) for d in
                ([0, 0.35, 0], [0.13, 0.524, 0.539], [0.066, 0.086, 0.0125],
                 [1.8e-3, 1.3e-3, 1.8e-3], [0.3e-3, 0.4e-3, 0.3e-3],
                 [0.15e-3, 0.15e-3, 0.04e-3])]
    jm = np.array([200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6])
    gear = np.array([-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686])
    return pin_from_dh(pin, rows, masses, com, inertias, gear ** 2 * jm,
                       "standard")


def _pin_urdf(pin, path, lock=()):
    model = pin.buildModelFromUrdf(str(path))
    if lock:
        ids = [model.getJointId(name) for name in lock]
        model = pin.buildReducedModel(model, ids, pin.neutral(model))
    return model


def random_urdf(path, seed, n=7):
    """A random fixed-base chain of `n` moving joints, written as URDF.

    Revolute and prismatic joints with random origins (xyz and rpy) and
    unit axes, links with random inertial origins and positive definite
    tensors; a fixed joint carrying a link with its own mass inside the
    chain, a fixed side branch, and a massless tool link at the end.
    """
    r = np.random.default_rng(seed)

    def vec(v):
        return " ".join(f"{x:.17g}" for x in v)

    def inertial(mass):
        A = r.normal(size=(3, 3))
        inertia = A @ A.T * 0.02 + 0.005 * np.eye(3)
        return (f'<inertial><origin xyz="{vec(r.normal(size=3) * 0.1)}" '
                f'rpy="{vec(r.uniform(-3, 3, 3))}"/><mass value="{mass:.17g}"/>'
                f'<inertia ixx="{inertia[0, 0]:.17g}" ixy="{inertia[0, 1]:.17g}" '
                f'ixz="{inertia[0, 2]:.17g}" iyy="{inertia[1, 1]:.17g}" '
                f'iyz="{inertia[1, 2]:.17g}" izz="{inertia[2, 2]:.17g}"/>'
                '</inertial>')

    parts = ['<?xml version="1.0"?>', '<robot name="random7">',
             f'<link name="base">{inertial(2.0)}</link>']
    kinds = ["revolute"] * n
    for i in r.choice(n, 2, replace=False):
        kinds[i] = "prismatic"
    parent = "base"
    for i in range(n):
        child = f"link{i + 1}"
        axis = r.normal(size=3)
        axis /= np.linalg.norm(axis)
        parts.append(f'<link name="{child}">{inertial(r.uniform(0.3, 3))}</link>')
        parts.append(
            f'<joint name="j{i + 1}" type="{kinds[i]}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{vec(r.normal(size=3) * 0.2)}" '
            f'rpy="{vec(r.uniform(-3, 3, 3))}"/><axis xyz="{vec(axis)}"/>'
            f'<limit lower="-2" upper="2" effort="50" velocity="3"/></joint>')
        parent = child
        if i == 3:   # a rigidly attached mass inside the chain
            parts.append(f'<link name="bracket">{inertial(0.7)}</link>')
            parts.append(
                '<joint name="bracket_fixed" type="fixed"><parent link="link4"/>'
                '<child link="bracket"/><origin xyz="0.1 0.05 -0.02" '
                'rpy="0.3 -0.2 1.1"/></joint>')
            parent = "bracket"
        if i == 5:   # a fixed side branch (a camera, say)
            parts.append(f'<link name="camera">{inertial(0.2)}</link>')
            parts.append(
                '<joint name="camera_fixed" type="fixed"><parent link="link6"/>'
                '<child link="camera"/><origin xyz="0 0.1 0" rpy="0 0 0.5"/>'
                '</joint>')
    parts.append('<link name="tool"/>')
    parts.append(f'<joint name="tool_fixed" type="fixed"><parent link="{parent}"/>'
                 '<child link="tool"/><origin xyz="0 0 0.12" rpy="0 0 0"/></joint>')
    parts.append('</robot>')
    path.write_text("\n".join(parts))
    return path


def _configs(arm, seed, count=N_CONFIGS):
    """`count` random (q, dq, ddq) inside the arm's position limits."""
    r = np.random.default_rng(seed)
    lo, hi = arm.position_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    for _ in range(count):
        yield (r.uniform(lo, hi), r.uniform(-2, 2, arm.n),
               r.uniform(-5, 5, arm.n))


def _rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def assert_matches_pinocchio(pin, arm, model, seed):
    data = model.createData()
    assert model.nv == arm.n
    worst = dict.fromkeys(("D", "C", "C dq", "G", "rnea"), 0.0)
    for q, dq, ddq in _configs(arm, seed):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T   # pinocchio fills the upper half
        C = pin.computeCoriolisMatrix(model, data, q, dq).copy()
        G = pin.computeGeneralizedGravity(model, data, q).copy()
        tau = pin.rnea(model, data, q, dq, ddq).copy()
        for key, ours, theirs in (
                ("D", arm.mass(q), M), ("C", arm.coriolis(q, dq), C),
                ("C dq", arm.coriolis_vector(q, dq), C @ dq),
                ("G", arm.gravity(q), G),
                ("rnea", arm.inverse_dynamics(q, dq, ddq), tau)):
            worst[key] = max(worst[key], _rel(ours, theirs))
    assert max(worst.values()) < REL, worst


# ---------------------------------------------------------------------------
# The protocol
# ---------------------------------------------------------------------------

def _small_dh_arm(convention="standard"):
    """A 4-joint arm with a prismatic joint, motors and off-diagonal inertia."""
    r = np.random.default_rng(4)
    inertias = []
    for _ in range(4):
        A = r.normal(size=(3, 3))
        inertias.append(A @ A.T * 0.05 + 0.01 * np.eye(3))
    return mc.serial_arm(
        [[0.1, 0.3, 0.05, np.pi / 2], [0.2, 0.0, 0.4, 0.0],
         [0.0, 0.1, 0.02, -np.pi / 2], [-0.3, 0.2, 0.0, 0.4]],
        joints="RRPR", masses=[2.0, 3.0, 1.5, 0.5],
        com=r.normal(size=(4, 3)) * 0.1, inertias=inertias,
        motor_inertia=[1e-4] * 4, gear_ratio=[50, 80, 1, 30],
        convention=convention)


ARMS = {
    "two_link": lambda: mc.ArmParams(m2=1.4, lc2=0.3).with_payload(0.2),
    "planar3": lambda: mc.planar_arm(3, masses=[2, 1, 0.5]),
    "puma560": lambda: mc.arm("puma560"),
    "dh_standard": _small_dh_arm,
    "dh_modified": lambda: _small_dh_arm("modified"),
}


def test_members_list_is_the_protocol():
    # the tuple the checks use is exactly the Protocol's members
    attrs = typing._get_protocol_attrs(protocol.ArmModel) \
        if hasattr(typing, "_get_protocol_attrs") \
        else protocol.ArmModel.__protocol_attrs__
    assert set(protocol.MEMBERS) == set(attrs)
    assert set(protocol.ENGINE_MEMBERS) <= set(protocol.MEMBERS)


def test_the_protocol_tables_list_exactly_its_members():
    # the docstring's table and the guide's (docs/guide/model.md) name the
    # members of ArmModel, no more, no fewer
    import pathlib
    import re
    guide = (pathlib.Path(__file__).parent.parent / "docs" / "guide"
             / "model.md").read_text(encoding="utf-8")
    table = guide.split("## The arm protocol")[1].split("\n\n")[2]
    in_guide = {re.match(r"\| `(\w+)", row).group(1)
                for row in table.splitlines()[2:]}
    in_doc = set(re.findall(r"^``(\w+)", protocol.__doc__, re.M))
    assert in_guide == in_doc == set(protocol.MEMBERS)


@pytest.mark.parametrize("name", ARMS)
def test_arms_satisfy_the_protocol(name, rng):
    arm = ARMS[name]()
    assert isinstance(arm, mc.ArmModel)
    assert protocol.missing_members(arm) == []
    n = arm.n
    assert len(arm.joint_names) == n == len(set(arm.joint_names))
    assert np.shape(arm.position_limits) == (2, n)
    assert np.shape(arm.velocity_limits) == (n,)
    assert np.shape(arm.torque_limits) == (n,)
    assert np.all(np.asarray(arm.position_limits)[0]
                  < np.asarray(arm.position_limits)[1])
    for _ in range(5):
        q, dq, w, v = (rng.uniform(-1.5, 1.5, n) for _ in range(4))
        D, C, G = arm.mass(q), arm.coriolis(q, dq), arm.gravity(q)
        # one-call computed torque = its definition from the three terms
        np.testing.assert_allclose(arm.computed_torque(q, dq, w, v),
                                   D @ v + C @ w + G, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(arm.inverse_dynamics(q, dq, v),
                                   D @ v + C @ dq + G, rtol=1e-12, atol=1e-12)
        # forward dynamics inverts inverse dynamics (cond(D) < 1e4 here)
        tau = arm.inverse_dynamics(q, dq, v)
        np.testing.assert_allclose(arm.forward_dynamics(q, dq, tau), v,
                                   rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(arm.acceleration(q, dq, tau), v,
                                   rtol=1e-9, atol=1e-9)
        assert np.all(np.linalg.eigvalsh(D) > 0)
        np.testing.assert_allclose(D, D.T, rtol=0, atol=1e-14 * abs(D).max())
        assert arm.kinetic_energy(q, dq) == pytest.approx(0.5 * dq @ D @ dq,
                                                           rel=1e-12)
        assert arm.total_energy(q, dq) == pytest.approx(
            arm.kinetic_energy(q, dq) + arm.potential_energy(q), rel=1e-12)
        # G is the gradient of the potential: central differences, step
        # 1e-6 (truncation ~ h^2 |V'''| ~ 1e-11, round-off ~ eps |V| / h ~
        # 1e-9 for |V| ~ 10 J): 1e-6 absolute is far above both
        h = 1e-6
        grad = [(arm.potential_energy(q + h * e) - arm.potential_energy(q - h * e))
                / (2 * h) for e in np.eye(n)]
        np.testing.assert_allclose(G, grad, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("name", ARMS)
def test_skew_symmetry_by_finite_differences(name, rng):
    """dD/dt - 2C is skew-symmetric (the Slotine-Li laws rest on it).

    dD/dt = (D(q + h dq) - D(q - h dq)) / 2h: truncation error about
    h^2 |d3D| |dq|^3 / 6, round-off about eps |D| / h; with h = 1e-5 both
    are below 1e-9 |D| for these arms, so |N + N^T| <= 1e-7 |D| |dq| is
    tight.  A C that is right along dq but not Christoffel (e.g. C dq put
    in one column) breaks it by order |D| |dq|.
    """
    arm = ARMS[name]()
    n = arm.n
    for _ in range(10):
        q, dq = rng.uniform(-1.5, 1.5, n), rng.uniform(-2, 2, n)
        h = 1e-5
        Ddot = (arm.mass(q + h * dq) - arm.mass(q - h * dq)) / (2 * h)
        N = Ddot - 2 * arm.coriolis(q, dq)
        scale = np.abs(arm.mass(q)).max() * np.abs(dq).max()
        assert np.abs(N + N.T).max() <= 1e-7 * scale
        # and it is a real check: the asymmetric factorisation fails it
        wrong = np.zeros((n, n))
        wrong[:, 0] = arm.coriolis(q, dq) @ dq / dq[0]
        W = Ddot - 2 * wrong
        assert np.abs(W + W.T).max() > 1e-3 * scale


def test_coriolis_matrix_is_christoffel_of_D(rng):
    """C_ij = sum_k Gamma_ijk dq_k with Gamma from finite differences of D."""
    arm = _small_dh_arm()
    n = arm.n
    q, dq = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    h = 1e-5
    dD = [(arm.mass(q + h * e) - arm.mass(q - h * e)) / (2 * h) for e in np.eye(n)]
    C = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            C[i, j] = sum(0.5 * (dD[k][i, j] + dD[j][i, k] - dD[i][j, k]) * dq[k]
                          for k in range(n))
    # central differences of D at h = 1e-5: error ~1e-10 |D|
    np.testing.assert_allclose(arm.coriolis(q, dq), C, rtol=0,
                               atol=1e-7 * np.abs(arm.mass(q)).max())


# ---------------------------------------------------------------------------
# DH against the closed forms
# ---------------------------------------------------------------------------

def _planar_dh(masses, lengths, com, inertias, g):
    """The planar chain as a standard DH table (z out of the plane, gravity -y)."""
    n = len(masses)
    return mc.serial_arm(
        [[0, 0, length, 0] for length in lengths], masses=masses,
        # DH frame i sits at the far end of link i, x along the link
        com=[[c - length, 0, 0] for c, length in zip(com, lengths)],
        # only Izz acts in the plane; the others are arbitrary
        inertias=[[0.7 * i + 0.1, 0.3 * i + 0.05, i] for i in inertias],
        gravity=[0, -g, 0], joint_names=[f"q{i + 1}" for i in range(n)])


def test_two_link_by_dh_is_the_closed_form(rng):
    for _ in range(20):
        lengths = rng.uniform(0.2, 1.0, 2)
        p = mc.ArmParams(m1=rng.uniform(0.5, 3), m2=rng.uniform(0.5, 3),
                         I1=rng.uniform(0.01, 0.5), I2=rng.uniform(0.01, 0.5),
                         l1=lengths[0], l2=lengths[1],
                         lc1=rng.uniform(0.05, 1) * lengths[0],
                         lc2=rng.uniform(0.05, 1) * lengths[1])
        arm = _planar_dh([p.m1, p.m2], [p.l1, p.l2], [p.lc1, p.lc2],
                         [p.I1, p.I2], p.g)
        q, dq, v = (rng.uniform(-3, 3, 2) for _ in range(3))
        for ours, closed in ((arm.mass(q), p.mass(q)),
                             (arm.coriolis(q, dq), p.coriolis(q, dq)),
                             (arm.gravity(q), p.gravity(q)),
                             (arm.computed_torque(q, dq, dq, v),
                              p.computed_torque(q, dq, dq, v))):
            np.testing.assert_allclose(ours, closed, rtol=1e-12, atol=1e-12)
        # the potential differs by a constant only (the zero level)
        q2 = rng.uniform(-3, 3, 2)
        assert (arm.potential_energy(q) - arm.potential_energy(q2)) == \
            pytest.approx(p.potential_energy(q) - p.potential_energy(q2),
                          abs=1e-12)
        # the payload at the tool point = the closed form's tip mass
        heavy = arm.with_payload(0.4)
        np.testing.assert_allclose(heavy.mass(q), p.with_payload(0.4).mass(q),
                                   rtol=1e-12)
        np.testing.assert_allclose(heavy.gravity(q),
                                   p.with_payload(0.4).gravity(q), rtol=1e-12)


def test_three_link_by_dh_is_the_symbolic_planar_arm(rng):
    p = mc.planar_arm(3, masses=[2, 1.2, 0.5], lengths=[0.6, 0.5, 0.3],
                      com=[0.3, 0.2, 0.15], inertias=[0.1, 0.05, 0.02])
    arm = _planar_dh(p.masses, p.lengths, p.com, p.inertias, p.g)
    for _ in range(10):
        q, dq = rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        np.testing.assert_allclose(arm.mass(q), p.mass(q), rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(arm.coriolis(q, dq), p.coriolis(q, dq),
                                   rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(arm.gravity(q), p.gravity(q), rtol=1e-12)


def test_reflected_motor_inertia_is_on_the_diagonal(rng):
    base = dict(masses=[1, 1], com=[[-0.2, 0, 0]] * 2,
                inertias=[[0.1, 0.1, 0.1]] * 2)
    table = [[0, 0, 0.5, np.pi / 3], [0, 0.1, 0.4, 0]]
    bare = mc.serial_arm(table, **base)
    geared = mc.serial_arm(table, **base, motor_inertia=[2e-4, 5e-5],
                           gear_ratio=[-100, 60])
    q, dq, v = (rng.uniform(-2, 2, 2) for _ in range(3))
    np.testing.assert_allclose(geared.mass(q) - bare.mass(q),
                               np.diag([100 ** 2 * 2e-4, 60 ** 2 * 5e-5]),
                               atol=1e-14)
    # the rotor spins with its joint: no Coriolis or gravity change
    np.testing.assert_allclose(geared.coriolis(q, dq), bare.coriolis(q, dq))
    np.testing.assert_allclose(geared.gravity(q), bare.gravity(q))


def test_numba_kernels_equal_the_python_ones(rng):
    pytest.importorskip("numba")
    if os.environ.get("MANIPCTL_DISABLE_NUMBA"):
        pytest.skip("numba disabled by MANIPCTL_DISABLE_NUMBA")
    arm = _small_dh_arm()
    k = serial.KERNELS.get()
    assert k.compiled
    c = arm.constants()
    n = arm.n
    q, dq, w, a = (rng.uniform(-1, 1, n) for _ in range(4))
    for name, args, shape in (("crba_k", (q,), (n, n)),
                              ("coriolis_k", (q, dq), (n, n)),
                              ("rnea_k", (q, dq, w, a, 1.0), (n,)),
                              ("acceleration_k", (q, dq, w), (n,))):
        jit_out, py_out = np.empty(shape), np.empty(shape)
        getattr(k, name)(c, *args, jit_out)
        getattr(serial, name)(c, *args, py_out)
        # same operations, but LLVM may contract a*b+c into one FMA
        np.testing.assert_allclose(jit_out, py_out, rtol=1e-13, atol=1e-14)
    assert k.potential_k(c, q) == pytest.approx(serial.potential_k(c, q),
                                                rel=1e-13)


# ---------------------------------------------------------------------------
# Against pinocchio
# ---------------------------------------------------------------------------

def test_puma560_matches_pinocchio(pin):
    assert_matches_pinocchio(pin, mc.arm("puma560"), _puma_pin(pin), seed=1)


@pytest.mark.parametrize("convention", ["standard", "modified"])
def test_dh_with_prismatic_joints_matches_pinocchio(pin, convention):
    arm = _small_dh_arm(convention)
    # rebuild the same arm in pinocchio from the same numbers
    r = np.random.default_rng(4)
    inertias = []
    for _ in range(4):
        A = r.normal(size=(3, 3))
        inertias.append(A @ A.T * 0.05 + 0.01 * np.eye(3))
    com = r.normal(size=(4, 3)) * 0.1
    rows = [(0.1, 0.3, 0.05, np.pi / 2, "R"), (0.2, 0.0, 0.4, 0.0, "R"),
            (0.0, 0.1, 0.02, -np.pi / 2, "P"), (-0.3, 0.2, 0.0, 0.4, "R")]
    armature = np.array([50, 80, 1, 30]) ** 2 * 1e-4
    model = pin_from_dh(pin, rows, [2.0, 3.0, 1.5, 0.5], com, inertias,
                        armature, convention)
    assert_matches_pinocchio(pin, arm, model, seed=2)


def test_panda_matches_pinocchio(pin):
    path = os.path.join(_robots_dir(), "panda_description", "urdf", "panda.urdf")
    model = _pin_urdf(pin, path, lock=("panda_finger_joint1",
                                       "panda_finger_joint2"))
    arm = mc.arm("panda")
    assert arm.n == 7
    assert arm.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert_matches_pinocchio(pin, arm, model, seed=3)


def test_ur5_matches_pinocchio(pin):
    path = os.path.join(_robots_dir(), "ur_description", "urdf",
                        "ur5_robot.urdf")
    arm = mc.arm("ur5")
    assert arm.n == 6
    assert_matches_pinocchio(pin, arm, _pin_urdf(pin, path), seed=4)


def test_random_seven_joint_urdf_matches_pinocchio(pin, tmp_path):
    path = random_urdf(tmp_path / "random7.urdf", seed=24)
    arm = mc.arm_from_urdf(path, tip="tool")
    assert arm.n == 7 and arm.joint_types.count("prismatic") == 2
    assert_matches_pinocchio(pin, arm, _pin_urdf(pin, path), seed=5)
    np.testing.assert_allclose(arm.position_limits, [[-2] * 7, [2] * 7])
    np.testing.assert_allclose(arm.torque_limits, [50] * 7)
    np.testing.assert_allclose(arm.velocity_limits, [3] * 7)


def test_payload_matches_a_point_mass_in_pinocchio(pin, tmp_path):
    path = random_urdf(tmp_path / "random7.urdf", seed=25)
    arm = mc.arm_from_urdf(path, tip="tool").with_payload(1.3)
    model = _pin_urdf(pin, path)
    # the tool link sits 0.12 m along z of link 7's frame
    model.appendBodyToJoint(model.njoints - 1,
                            pin.Inertia(1.3, np.array([0, 0, 0.12]),
                                        np.zeros((3, 3))), pin.SE3.Identity())
    assert_matches_pinocchio(pin, arm, model, seed=6)


# ---------------------------------------------------------------------------
# The free arm conserves energy
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["puma560", "dh_standard"])
def test_free_arm_conserves_energy(name):
    """No torque, no friction: E(t) = E(0) to the integrator's accuracy.

    DOP853 at rtol 1e-11, atol 1e-12 over 1.5 s keeps the state's global
    error near 1e-9; E is Lipschitz in the state with a constant of the
    order of |G| + |D dq| ~ 100, so the drift should stay near 1e-7 J.  The
    bound 1e-6 relative to the energy scale is tight enough that a force
    term off by 1e-4 (e.g. the armature missing from the acceleration but
    kept in D) fails it.
    """
    arm = ARMS[name]()
    n = arm.n
    r = np.random.default_rng(11)
    x0 = np.concatenate([r.uniform(-1, 1, n), r.uniform(-1.5, 1.5, n)])
    zero = np.zeros(n)

    def rhs(t, x):
        return np.concatenate([x[n:], arm.acceleration(x[:n], x[n:], zero)])

    sol = solve_ivp(rhs, (0, 1.5), x0, method="DOP853", rtol=1e-11,
                    atol=1e-12, dense_output=True)
    assert sol.success
    energy = [arm.total_energy(x[:n], x[n:]) for x in sol.y.T]
    scale = arm.kinetic_energy(x0[:n], x0[n:]) + abs(arm.potential_energy(x0[:n]))
    drift = np.max(np.abs(np.array(energy) - energy[0]))
    assert drift <= 1e-6 * scale, (drift, scale)
    # the motion is not trivial: energy moved between kinetic and potential
    kinetic = [arm.kinetic_energy(x[:n], x[n:]) for x in sol.y.T]
    assert np.ptp(kinetic) > 1e-2 * scale


# ---------------------------------------------------------------------------
# Bad URDF files: one line each, naming what is wrong
# ---------------------------------------------------------------------------

_LINK = ('<link name="{}"><inertial><mass value="1"/>'
         '<inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>'
         '</inertial></link>')


def _joint(name, kind, parent, child, extra=""):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><axis xyz="0 0 1"/>{extra}</joint>')


def _robot(*parts, head=""):
    return head + '<robot name="bad">' + "".join(parts) + "</robot>"


_OK = [_LINK.format("base"), _LINK.format("a"), _LINK.format("b"),
       _joint("j1", "revolute", "base", "a"), _joint("j2", "revolute", "a", "b")]

BAD_URDF = {
    "closed loop": (_robot(*_OK, _LINK.format("c"),
                           _joint("j3", "revolute", "a", "c"),
                           _joint("j4", "revolute", "b", "c")),
                    "closed loop: link 'c' is the child of joints 'j3' and 'j4'"),
    "floating base": (_robot(_LINK.format("world"), *_OK,
                             _joint("free", "floating", "world", "base")),
                      "joint 'free' is floating"),
    "missing inertia": (_robot(*_OK, '<link name="c"/>',
                               _joint("j3", "prismatic", "b", "c")),
                        "link 'c' (moved by joint 'j3') has no <inertial>"),
    "inertia element missing": (
        _robot(*_OK, '<link name="c"><inertial><mass value="1"/></inertial></link>',
               _joint("j3", "revolute", "b", "c")),
        "link 'c': <inertial> without <inertia>"),
    "non-positive-definite inertia": (
        _robot(*_OK, '<link name="c"><inertial><mass value="1"/><inertia '
               'ixx="0.1" ixy="0.5" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>'
               '</inertial></link>', _joint("j3", "revolute", "b", "c")),
        "link 'c': inertia tensor is not positive definite"),
    "negative mass": (
        _robot(*_OK, '<link name="c"><inertial><mass value="-1"/><inertia '
               'ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>'
               '</inertial></link>', _joint("j3", "revolute", "b", "c")),
        "link 'c': mass must be finite and non-negative"),
    "unknown joint type": (_robot(*_OK, _LINK.format("c"),
                                  _joint("j3", "hinge", "b", "c")),
                           "joint 'j3' has unknown type 'hinge'"),
    "planar joint": (_robot(*_OK, _LINK.format("c"),
                            _joint("j3", "planar", "b", "c")),
                     "joint 'j3' is planar"),
    "joint back to an earlier link": (
        _robot(*_OK, _joint("j3", "revolute", "b", "a")),
        "closed loop: link 'a' is the child of joints 'j1' and 'j3'"),
    "link-name cycle": (_robot(_LINK.format("base"), _LINK.format("a"),
                               _LINK.format("b"), _LINK.format("c"),
                               _joint("j1", "revolute", "a", "b"),
                               _joint("j2", "revolute", "b", "c"),
                               _joint("j3", "revolute", "c", "a")),
                        "link-name cycle: a -> b -> c -> a"),
    "branching chain": (_robot(*_OK, _LINK.format("c"),
                               _joint("j3", "revolute", "a", "c")),
                        "not a serial chain: joints 'j2' and 'j3'"),
    "undefined link": (_robot(*_OK, _joint("j3", "revolute", "b", "ghost")),
                       "joint 'j3': child link 'ghost' is not defined"),
    "unlocked mimic joint": (
        _robot(*_OK, _LINK.format("c"),
               _joint("j3", "revolute", "b", "c", '<mimic joint="j2"/>')),
        "joint 'j3' mimics another joint"),
    "bad number": (_robot(*_OK, _LINK.format("c"),
                          _joint("j3", "revolute", "b", "c",
                                 '<origin xyz="0 0 __import__"/>')),
                   "joint 'j3': origin xyz must be 3 finite numbers"),
    "DTD with entities": (
        _robot(*_OK, head='<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY a '
               '"aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>'),
        "has a DTD"),
    "not XML": ("<robot><link name='a'></robot>", "is not well-formed XML"),
    "not a robot": ("<sdf/>", "the root element is <sdf>, not <robot>"),
    "no moving joint": (_robot(_LINK.format("base"), _LINK.format("a"),
                               _joint("f", "fixed", "base", "a")),
                        "has no revolute, continuous or prismatic joint"),
    "joint moving nothing": (
        _robot(*_OK, '<link name="c"><inertial><mass value="0"/><inertia ixx="0" '
               'ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>',
               _joint("j3", "revolute", "b", "c")),
        "singular at q = 0: joint 'j3' moves no mass"),
}


@pytest.mark.parametrize("case", BAD_URDF)
def test_bad_urdf_is_refused_in_one_line(case, tmp_path):
    text, phrase = BAD_URDF[case]
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        mc.arm_from_urdf(path)
    message = str(info.value)
    assert phrase in message
    assert "\n" not in message and len(message) < 300


#: Issue 24's bad URDF files, each refused by the command line as well
CLI_BAD_URDF = ("closed loop", "floating base", "missing inertia",
                "non-positive-definite inertia", "unknown joint type",
                "link-name cycle")


@pytest.mark.parametrize("case", CLI_BAD_URDF)
def test_bad_urdf_on_the_command_line_exits_2_and_runs_nothing(
        case, tmp_path, capsys, monkeypatch):
    from manipctl.cli import main
    from manipctl.sim import engine
    text, phrase = BAD_URDF[case]
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    ran = []
    # nothing run: neither engine is reached, no output file is written
    monkeypatch.setattr(engine, "run_block", lambda sc: ran.append(sc))
    monkeypatch.setattr(engine, "run_fast", lambda sc: ran.append(sc))
    csv, saved = tmp_path / "run.csv", tmp_path / "run.npz"
    status = main(["simulate", "--arm", str(path), "--t-final", "0.05",
                   "--csv", str(csv), "--save", str(saved)])
    err = capsys.readouterr().err
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and phrase in lines[0], err
    assert "Traceback" not in err
    assert not ran and not csv.exists() and not saved.exists()


def test_the_well_formed_base_of_the_bad_cases_loads(tmp_path):
    # the bad cases differ from this file only in what they break
    path = tmp_path / "ok.urdf"
    path.write_text(_robot(*_OK))
    arm = mc.arm_from_urdf(path)
    assert arm.n == 2 and arm.joint_names == ("j1", "j2")


def test_urdf_lock_merges_and_refuses_unknown(tmp_path):
    path = tmp_path / "three.urdf"
    path.write_text(_robot(*_OK, _LINK.format("c"),
                           _joint("j3", "revolute", "b", "c",
                                  '<origin xyz="0.3 0 0"/>')))
    full = mc.arm_from_urdf(path)
    locked = mc.arm_from_urdf(path, lock={"j3": 0.4})
    assert (full.n, locked.n) == (3, 2)
    q = np.array([0.2, -0.7])
    # holding j3 at 0.4 is the 3-joint arm at q3 = 0.4 with q3'' = 0
    np.testing.assert_allclose(locked.mass(q), full.mass([*q, 0.4])[:2, :2],
                               rtol=1e-12)
    with pytest.raises(ValueError, match="lock names no joint of this file: jx"):
        mc.arm_from_urdf(path, lock={"jx": 0.0})


# ---------------------------------------------------------------------------
# mc.arm and the CLI listing
# ---------------------------------------------------------------------------

def test_arm_from_a_name(tmp_path):
    assert isinstance(mc.arm("planar:2"), mc.ArmParams)
    three = mc.arm("planar:3")
    assert isinstance(three, mc.PlanarArm) and three.n == 3
    assert mc.arm("Puma560") is mc.arm("puma560")     # built once
    path = tmp_path / "ok.urdf"
    path.write_text(_robot(*_OK))
    assert mc.arm(str(path)).n == 2 and mc.arm(path).n == 2
    arm = mc.planar_arm(4)
    assert mc.arm(arm) is arm
    with pytest.raises(ValueError, match="unknown arm 'kuka'; choose from "
                                         "puma560, panda, ur5, planar:N"):
        mc.arm("kuka")
    with pytest.raises(TypeError, match="arm must be a robot name"):
        mc.arm(3)
    with pytest.raises(ValueError, match="no such file"):
        mc.arm(str(tmp_path / "missing.urdf"))


def test_serial_arm_pickles_and_compares(rng):
    import pickle
    arm = _small_dh_arm().with_payload(0.3)
    q = rng.uniform(-1, 1, arm.n)
    arm.mass(q)                      # the kernels attached
    copy = pickle.loads(pickle.dumps(arm))
    assert copy == arm and hash(copy) == hash(arm)
    np.testing.assert_array_equal(copy.mass(q), arm.mass(q))
    assert copy != arm.with_payload(0.4)


def test_continuous_joint_is_revolute_without_position_limits(tmp_path):
    limited = tmp_path / "revolute.urdf"
    limited.write_text(_robot(*_OK[:3], _OK[3].replace(
        "</joint>", '<limit lower="-1" upper="1" effort="5" velocity="2"/></joint>'),
        _OK[4]))
    free = tmp_path / "continuous.urdf"
    free.write_text(limited.read_text().replace('name="j1" type="revolute"',
                                                'name="j1" type="continuous"'))
    a, b = mc.arm_from_urdf(limited), mc.arm_from_urdf(free)
    q = np.array([0.4, -1.2])
    np.testing.assert_array_equal(a.mass(q), b.mass(q))
    np.testing.assert_array_equal(a.position_limits[:, 0], [-1, 1])
    np.testing.assert_array_equal(b.position_limits[:, 0], [-np.inf, np.inf])
    assert a.torque_limits[0] == b.torque_limits[0] == 5


def test_puma560_published_numbers():
    arm = mc.arm("puma560")
    assert arm.n == 6 and arm.joint_types == ("revolute",) * 6
    assert arm.total_mass == pytest.approx(17.4 + 4.8 + 0.82 + 0.34 + 0.09)
    # the reflected motor inertia G^2 Jm of joint 2 is part of D22
    assert "Armstrong" in mc.model.robots.puma560.__doc__
    np.testing.assert_allclose(np.degrees(arm.position_limits[:, 1]), [-45, 225])


def _cli(*argv):
    env = dict(os.environ)
    return subprocess.run([sys.executable, "-m", "manipctl", *argv],
                          capture_output=True, text=True, env=env)


def test_cli_arms_lists_the_builtin_robots():
    out = _cli("arms", "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["name"]: r for r in json.loads(out.stdout)}
    assert set(rows) == set(BUILTIN)
    puma = rows["puma560"]
    assert puma["joints"] == 6
    assert puma["mass"] == pytest.approx(mc.arm("puma560").total_mass)
    assert "Armstrong" in puma["source"]
    text = _cli("arms")
    assert text.returncode == 0 and "puma560" in text.stdout
    assert "6" in text.stdout.split("puma560")[1].splitlines()[0]

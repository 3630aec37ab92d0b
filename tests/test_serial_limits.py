"""Joint limits (issue 24): references held against them, defaults inside them,
and gravity along -z for the spatial arms.

The oracles: the published limits (Corke's toolbox for the Puma 560, the
URDFs' ``<limit>`` tags for the Panda and UR5, read here with ElementTree
independently of :mod:`manipctl.model.urdf`), a dense resampling of each
reference (1e6 points, independent of the checker's grid), and for gravity
the arm's own kinematics (potential energy against ``sum m g z``, a released
arm falls) and pinocchio's default gravity.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import manipctl as mc
from manipctl.model import limits
from manipctl.model.robots import BUILTIN

from .test_serial import _need, _puma_pin, _robots_dir, assert_matches_pinocchio


def _two_joint_arm(**kw):
    """A small 2-joint DH arm (shoulder about z, elbow about a horizontal axis)."""
    return mc.serial_arm([[0, 0.3, 0, math.pi / 2], [0, 0, 0.4, 0]],
                         masses=[1.0, 2.0], com=[[0, 0, 0], [-0.2, 0, 0]],
                         inertias=[[0.01, 0.01, 0.01], [0.01, 0.02, 0.02]],
                         name="two", **kw)


def _builtin(name):
    if BUILTIN[name][1]:
        _robots_dir()          # skip without example-robot-data
    return mc.arm(name)


def _dense_inside(ref, arm, t_final, points=1_000_000):
    """Whether `ref` stays inside the limits on a dense grid (the oracle)."""
    t = np.linspace(0.0, t_final, points)
    q, dq, _ = ref.sample(t)
    lo, hi = arm.position_limits
    return (np.all(q >= lo[:, None]) and np.all(q <= hi[:, None])
            and np.all(np.abs(dq) <= arm.velocity_limits[:, None]))


# ---------------------------------------------------------------------------
# Published limits
# ---------------------------------------------------------------------------

def test_puma560_limits_are_corkes():
    # roboticstoolbox-python models/DH/Puma560.py (qlim, after Wang & Chen
    # 1991), in degrees
    deg = np.array([[-160, 160], [-45, 225], [-225, 45], [-110, 170],
                    [-100, 100], [-266, 266]], dtype=float).T
    np.testing.assert_allclose(mc.arm("puma560").position_limits,
                               np.radians(deg), rtol=1e-15)
    assert "Wang" in mc.model.robots.puma560.__doc__


@pytest.mark.parametrize("name, path", [
    ("panda", ("panda_description", "urdf", "panda.urdf")),
    ("ur5", ("ur_description", "urdf", "ur5_robot.urdf"))])
def test_urdf_robots_carry_their_files_limits(name, path):
    arm = _builtin(name)
    root = ET.parse(os.path.join(_robots_dir(), *path)).getroot()
    tags = {j.get("name"): j.find("limit") for j in root.findall("joint")}
    for i, joint in enumerate(arm.joint_names):
        tag = tags[joint]
        assert arm.position_limits[0, i] == float(tag.get("lower"))
        assert arm.position_limits[1, i] == float(tag.get("upper"))
        assert arm.velocity_limits[i] == float(tag.get("velocity"))
        assert arm.torque_limits[i] == float(tag.get("effort"))


# ---------------------------------------------------------------------------
# Defaults inside the limits
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["puma560", "panda", "ur5"])
def test_default_reference_and_start_are_inside_the_limits(name):
    arm = _builtin(name)
    ref = limits.default_reference(arm)
    assert ref.n == arm.n
    assert _dense_inside(ref, arm, 2 * math.pi)   # one period: every value
    home = limits.home_position(arm)
    lo, hi = arm.position_limits
    assert np.all((home > lo) & (home < hi))
    scenario = mc.make_scenario("inverse-dynamics", arm=arm)
    assert scenario.reference == ref
    np.testing.assert_array_equal(scenario.x0[:2 * arm.n],
                                  np.concatenate([home, np.zeros(arm.n)]))


def test_eq22_is_the_default_where_it_fits():
    # the planar arms and the Puma 560: unchanged, eq. 22 from rest at zero
    for arm in (mc.arm("puma560"), mc.arm("planar:3"), mc.ArmParams()):
        assert limits.default_reference(arm) is mc.paper_reference(arm.n)
        np.testing.assert_array_equal(limits.rest_state(arm),
                                      np.zeros(2 * arm.n))


def test_panda_default_moves_only_the_joints_whose_range_excludes_zero():
    panda = _builtin("panda")
    home = limits.home_position(panda)
    lo, hi = panda.position_limits
    excluded = (lo > -0.6) | (hi < 0.6)     # zero +- 1.2 x 0.5 rad leaves them
    assert excluded.tolist() == [False] * 3 + [True, False, True, False]
    np.testing.assert_array_equal(home[~excluded], 0.0)
    # moved the least: exactly the margin 1.2 a = 0.6 rad from the near limit
    np.testing.assert_allclose(home[3], hi[3] - 0.6)
    np.testing.assert_allclose(home[5], lo[5] + 0.6)


def test_narrow_range_and_slow_joint_shrink_the_default_swing():
    arm = _two_joint_arm(position_limits=[[0.2, -1.0], [0.6, 1.0]],
                         velocity_limits=[5.0, 0.25])
    ref = limits.default_reference(arm)
    # a quarter of the 0.4 rad range; 80 % of the 0.25 rad/s speed limit
    np.testing.assert_allclose(ref.amplitude, [0.1, 0.2])
    assert _dense_inside(ref, arm, 2 * math.pi)


def test_the_puma_runs_out_of_the_box():
    res = mc.simulate("inverse-dynamics", arm=mc.arm("puma560"), t_final=0.5)
    assert res.n_joints == 6 and not res.diverged
    # perfect model, started off the reference at rest at 0 (as on the
    # paper's arm): eq. 6 from the initial error, a bounded transient
    assert np.abs(res.error).max() <= 0.5 + 1e-9


# ---------------------------------------------------------------------------
# A reference that leaves the limits is refused before the run
# ---------------------------------------------------------------------------

def test_a_set_point_beyond_a_limit_is_refused_naming_joint_time_and_limit():
    puma = mc.arm("puma560")
    with pytest.raises(ValueError) as info:
        mc.simulate("inverse-dynamics", arm=puma,
                    reference=mc.SetPoint((0, 0, 1.0, 0, 0, 0)))
    text = str(info.value)
    assert "\n" not in text
    assert "joint 3" in text and "t = 0 s" in text
    assert "upper limit 0.7854 rad" in text       # 45 degrees


def test_the_paper_reference_leaves_the_pandas_joint_4():
    panda = _builtin("panda")
    ref = mc.paper_reference(7)
    with pytest.raises(ValueError, match=r"joint 4 \(panda_joint4\)") as info:
        mc.make_scenario("inverse-dynamics", arm=panda, reference=ref)
    # joint 4: 0.5 sin(t + 3 pi / 2) = -0.5 cos t crosses the upper limit
    # -0.0698 rad first at t = arccos(0.1396) = 1.4307 s; the message gives
    # the first sample beyond it (grid spacing 10 s / 4000)
    t_cross = math.acos(-panda.position_limits[1, 3] / 0.5)
    t_msg = float(str(info.value).split("t = ")[1].split(" s")[0])
    assert t_cross <= t_msg <= t_cross + 10.0 / 4000 + 1e-3
    # a shorter run ends before the crossing: accepted
    mc.make_scenario("inverse-dynamics", arm=panda, reference=ref,
                     t_final=1.4)


def test_a_peak_between_grid_points_is_found_analytically():
    """The checker's grid alone would miss this peak: it exceeds the limit
    by 1e-9 rad, while the best grid sample (over six periods) is ~1e-7 rad
    lower.  The sinusoid's analytic extrema are what catch it (regression
    guard on Reference.extremum_times)."""
    t_final = 40.0   # grid spacing 0.01 s: a sample is up to 0.005 s off the peak
    omega = 1.0
    # first peak of 0.5 sin(t + phase) at t = pi/2 - phase; put it between
    # two grid points
    phase = math.pi / 2 - (0.5 + 0.0047)
    ref = mc.Sinusoid(amplitude=(0.5, 0.0), omega=(omega, 0.0),
                      phase=(phase, 0.0), offset=(0.0, 0.0))
    grid = np.linspace(0.0, t_final, limits.GRID_POINTS)
    on_grid = ref.sample(grid)[0][0].max()
    assert on_grid < 0.5 - 1e-8            # the grid alone would pass it
    arm = _two_joint_arm(position_limits=[[-1, -1], [0.5 - 1e-9, 1]])
    assert limits.reference_limit_violation(ref, arm, t_final) is not None
    assert "above its upper limit" in limits.reference_limit_violation(
        ref, arm, t_final)
    ok = _two_joint_arm(position_limits=[[-1, -1], [0.5 + 1e-9, 1]])
    assert limits.reference_limit_violation(ref, ok, t_final) is None


def test_a_quintic_moves_peak_speed_is_checked():
    # peak speed of a quintic move: 15/8 |end - start| / duration
    ref = mc.QuinticMove(start=(0.0, 0.0), end=(1.0, 0.0), duration=2.0,
                         t0=0.123)
    peak = 15 / 8 * 1.0 / 2.0
    fast = _two_joint_arm(velocity_limits=[peak * (1 - 1e-9), 1.0])
    slow = _two_joint_arm(velocity_limits=[peak * (1 + 1e-9), 1.0])
    text = limits.reference_limit_violation(ref, fast, 7.3)
    assert text and "speed" in text and "joint 1" in text
    assert "t = 1.123 s" in text       # the move's middle
    assert limits.reference_limit_violation(ref, slow, 7.3) is None


def _counting_samples(monkeypatch, cls):
    """Record the number of times each ``cls.sample`` call evaluates."""
    sizes = []
    real = cls.sample

    def sample(self, t):
        sizes.append(np.asarray(t).size)
        return real(self, t)
    monkeypatch.setattr(cls, "sample", sample)
    return sizes


def test_a_reference_inside_the_limits_is_accepted_on_its_extrema(
        monkeypatch):
    """Accepting a built-in reference looks at its ends and analytic extrema
    only (a few dozen times), not the 4001-point grid: what `simulate` pays
    for the check on every run (issue 24's Panda benchmark)."""
    panda = _builtin("panda")
    ref = limits.default_reference(panda)
    sizes = _counting_samples(monkeypatch, mc.Sinusoid)
    assert limits.reference_limit_violation(ref, panda, 10.0) is None
    # 7 joints x at most 5 stationary points over one period, plus the ends
    assert sizes and max(sizes) <= 2 + 5 * panda.n
    # a reference that leaves them is still named at the grid's first sample
    # beyond the limit (test_the_paper_reference_leaves_the_pandas_joint_4)
    sizes.clear()
    assert limits.reference_limit_violation(mc.paper_reference(7), panda,
                                            10.0) is not None
    assert max(sizes) >= limits.GRID_POINTS


def test_a_subclass_is_checked_on_the_grid_unless_it_says_so(monkeypatch):
    # extrema_complete is each class's own claim: a subclass that bends the
    # trajectory must not inherit it
    class Bent(mc.Sinusoid):
        def sample(self, t):
            # a 0.05 rad bump on joint 1 at t = 1.3 s, between the
            # sinusoid's own extrema (0, pi/2, pi, ...), where it is nil
            q, dq, ddq = super().sample(t)
            q = q.copy()
            q[0] += 0.05 * np.exp(-((np.asarray(t) - 1.3) / 0.05) ** 2)
            return q, dq, ddq
    ref = Bent(amplitude=(0.5, 0.5), omega=(1.0, 1.0), phase=(0.0, 0.0),
               offset=(0.0, 0.0))
    sizes = _counting_samples(monkeypatch, Bent)
    arm = _two_joint_arm(position_limits=[[-1, -1], [0.505, 1]])
    # 0.5 sin(1.3) + 0.05 = 0.53 rad: beyond the limit only at the bump
    text = limits.reference_limit_violation(ref, arm, 10.0)
    assert text is not None and "joint 1" in text
    assert max(sizes) >= limits.GRID_POINTS


@pytest.mark.parametrize("seed", range(4))
def test_the_extrema_alone_accept_exactly_what_the_grid_accepts(seed,
                                                                 monkeypatch):
    """Random sinusoids and quintic moves against limits just inside or just
    outside their true range: the quick acceptance on the extrema gives the
    grid's answer, and what it accepts stays inside on a 1e6-point
    resampling (the oracle)."""
    r = np.random.default_rng(seed)
    arm = _two_joint_arm()
    for _ in range(25):
        if r.random() < 0.5:
            ref = mc.Sinusoid(amplitude=tuple(r.uniform(0, 1, 2)),
                              omega=tuple(r.uniform(0, 3, 2)),
                              phase=tuple(r.uniform(-4, 4, 2)),
                              offset=tuple(r.uniform(-1, 1, 2)))
        else:
            ref = mc.QuinticMove(start=tuple(r.uniform(-1, 1, 2)),
                                 end=tuple(r.uniform(-1, 1, 2)),
                                 duration=float(r.uniform(0.5, 4)),
                                 t0=float(r.uniform(-3, 6)))
        t_final = float(r.uniform(0.5, 12))
        q, dq, _ = ref.sample(np.linspace(0.0, t_final, 200_001))
        # the range on the dense grid, widened or narrowed by 1e-6: limits
        # either side of the true extremes
        widen = r.choice([-1e-6, 1e-6], size=3)
        lo, hi = q.min(axis=1) - widen[0], q.max(axis=1) + widen[1]
        hi = np.maximum(hi, lo + 1e-6)      # a joint that hardly moves
        top = np.maximum(np.abs(dq).max(axis=1) + widen[2], 1e-3)
        test = arm.with_limits(position=[lo, hi], velocity=top)
        got = limits.reference_limit_violation(ref, test, t_final)
        with monkeypatch.context() as m:
            m.setattr(limits, "_extrema_complete", lambda ref: False)
            assert got == limits.reference_limit_violation(ref, test,
                                                           t_final)
        if got is None:
            assert _dense_inside(ref, test, t_final)


def test_a_speed_beyond_the_limit_is_refused():
    panda = _builtin("panda")
    home = limits.home_position(panda)
    ref = mc.Sinusoid(amplitude=(0.1,) * 7, omega=(30.0,) * 7,
                      phase=(0.0,) * 7, offset=tuple(home))
    with pytest.raises(ValueError, match=r"speed \|dq_d\| = 3 rad/s, above "
                                         r"its limit 2\.175 rad/s"):
        mc.simulate("inverse-dynamics", arm=panda, reference=ref)


def test_quintic_vectorised_sample_is_the_kernel():
    ref = mc.QuinticMove(start=(0.1, -0.4), end=(1.0, 0.3), duration=1.5,
                         t0=0.25)
    t = np.linspace(-0.5, 3.0, 301)
    fast = ref.sample(t)
    slow = [np.array([ref.evaluate(ti)[k] for ti in t]).T for k in range(3)]
    for a, b in zip(fast, slow):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-15)


def test_a_model_without_limits_never_constrains():
    # the true arm's limits count; a planar arm has none
    ref = mc.SetPoint((50.0, -50.0))
    mc.make_scenario("inverse-dynamics", reference=ref, t_final=0.1)


# ---------------------------------------------------------------------------
# Gravity along -z
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["puma560", "panda", "ur5"])
def test_gravity_points_down_z(name, rng):
    arm = _builtin(name)
    np.testing.assert_array_equal(arm.gravity_vector, [0.0, 0.0, -9.81])
    # potential energy = sum m_i g z_i, z up, from the arm's own poses
    masses, com = arm.arrays["masses"], arm.arrays["com"]
    for _ in range(5):
        q = rng.uniform(*arm.position_limits.clip(-3, 3))
        R, p = arm.link_poses(q)
        z = p[:, 2] + np.einsum("nj,nj->n", R[:, 2, :], com)
        assert arm.potential_energy(q) == pytest.approx(
            9.81 * float(masses @ z), rel=1e-12, abs=1e-12)


def test_a_released_puma_falls():
    """Zero torque at rest: the tool point's first motion is downwards."""
    puma = mc.arm("puma560")
    q = np.array([0.0, 0.3, -0.5, 0.0, 0.4, 0.0])   # arm reaching out
    ddq = puma.forward_dynamics(q, np.zeros(6), np.zeros(6))
    h = 1e-4
    z = [puma.forward_kinematics(q + s * h * h / 2 * ddq)[2, -1]
         for s in (0.0, 1.0)]
    assert z[1] < z[0]


def test_gravity_is_pinocchios_default():
    pin = _need("pinocchio")
    # pinocchio's default gravity is -9.81 along z of the base
    np.testing.assert_array_equal(pin.Model().gravity.linear, [0, 0, -9.81])
    model = _puma_pin(pin)
    model.gravity = pin.Model().gravity
    assert_matches_pinocchio(pin, mc.arm("puma560"), model, seed=11)


def test_with_limits_replaces_only_what_is_given():
    puma = mc.arm("puma560")
    limited = puma.with_limits(torque=[100, 100, 50, 10, 10, 10])
    np.testing.assert_array_equal(limited.torque_limits, [100, 100, 50, 10, 10, 10])
    np.testing.assert_array_equal(limited.position_limits, puma.position_limits)
    np.testing.assert_array_equal(limited.mass(np.ones(6)), puma.mass(np.ones(6)))
    with pytest.raises(ValueError, match=r"torque_limits\[3\] must be positive"):
        puma.with_limits(torque=[100, 100, 50, 0, 10, 10])


def test_an_arm_model_without_limit_members_has_no_limits():
    """A user's arm model need only offer the engine's members."""
    class Minimal:
        _arm = mc.ArmParams()
        n = 2

        def __getattr__(self, name):
            if name in mc.model.protocol.ENGINE_MEMBERS:
                return getattr(self._arm, name)
            raise AttributeError(name)

    arm = Minimal()
    assert not hasattr(arm, "position_limits")
    assert limits.default_reference(arm) is mc.paper_reference(2)
    assert limits.reference_limit_violation(mc.SetPoint((9.0, -9.0)), arm,
                                            1.0) is None
    scenario = mc.make_scenario("inverse-dynamics", arm=arm, model=arm,
                                t_final=0.1)
    assert scenario.reference is mc.paper_reference(2)

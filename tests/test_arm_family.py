"""Laws declare the arm families their own terms are written for (``arms=``).

The adaptive law's regressor is the planar elbow arm's (five lumped
parameters): on a 2-joint *spatial* chain its joint count fits, but its
adaptation would estimate a model the arm does not have.  The law declares
``arms=("planar",)`` and every face refuses such an arm in one line, while
the planar arms it is written for still run.
"""

import numpy as np
import pytest

import manipctl as mc
from manipctl.laws.base import control_law


def _two_joint_chain():
    # two revolute joints about z then y: a spatial chain, not the elbow
    return mc.serial_arm([[0, 0, 0, np.pi / 2], [0, 0, 0.5, 0]],
                         masses=[1.0, 1.0], com=[[0, 0, 0], [-0.25, 0, 0]],
                         inertias=[[0.01, 0.01, 0.01], [0.01, 0.02, 0.02]])


def test_families_of_the_built_in_arms():
    assert mc.ArmParams().family == "planar"
    assert mc.arm("planar:3").family == "planar"
    assert _two_joint_chain().family == "serial"


def test_adaptive_law_refuses_a_two_joint_spatial_chain():
    law = mc.get_law("slotine-li-adaptive")
    chain = _two_joint_chain()
    assert law.supports(2) and not law.supports(2, chain)
    with pytest.raises(ValueError, match="2-joint planar arms only.*SerialArm"):
        mc.make_scenario("slotine-li-adaptive", arm=chain, t_final=0.1)
    # the controller's model counts too: a planar arm driven by a law whose
    # model is the spatial chain is refused as well
    with pytest.raises(ValueError, match="SerialArm"):
        mc.make_scenario("slotine-li-adaptive", model=chain, t_final=0.1)


def test_adaptive_law_runs_on_the_planar_arms_it_is_written_for():
    law = mc.get_law("slotine-li-adaptive")
    assert law.supports(2, mc.ArmParams())
    assert law.supports(2, mc.arm("planar:2"))
    res = mc.simulate("slotine-li-adaptive", t_final=0.2,
                      arm=mc.arm("planar:2"))
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.u))


def test_a_law_without_a_family_runs_on_a_spatial_chain():
    # pd-gravity declares none: it asks only the arm protocol
    assert mc.get_law("pd-gravity").arms is None
    sc = mc.make_scenario("pd-gravity", arm=_two_joint_chain(), t_final=0.1)
    assert sc.n_joints == 2


def test_a_user_law_declares_families_and_they_are_validated():
    def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return -k.kp * (q - qd)

    law = control_law(name="planar-only", gains={"kp": 1.0},
                      arms=("planar",))(torque)
    assert law.joints_text() == "planar arms only"
    with pytest.raises(ValueError, match="arm family names"):
        control_law(name="bad-family", gains={"kp": 1.0}, arms=(1,))(torque)


def test_laws_listing_names_the_family():
    from manipctl.cli import main
    import io, contextlib
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["laws"]) == 0
    text = buf.getvalue()
    block = text[text.index("slotine-li-adaptive"):]
    assert "arms     2-joint planar arms only" in block.split("\n\n")[0]

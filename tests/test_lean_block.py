"""The lean block diagram equals python-control's generic interconnect."""

import control as ct
import numpy as np
import pytest

import manipctl as mc
from manipctl.sim.block import LeanInterconnect, lean_interconnect

OUTPUTS = ["q[0]", "q[1]", "dq[0]", "dq[1]", "qd[0]", "qd[1]", "dqd[0]",
           "dqd[1]", "tau[0]", "tau[1]"]
CASES = [("inverse-dynamics", None), ("lyapunov", None),
         ("discontinuous", {"eps": 0.05})]


def naive_loop(controller, gains, disturbance="torque"):
    systems = [mc.reference_system(), mc.arm_system(),
               mc.make_controller(controller, gains)]
    inputs = ["d[0]", "d[1]"]
    if disturbance == "acceleration":
        systems.append(mc.acceleration_disturbance())
        inputs = ["delta[0]", "delta[1]"]
    sys = ct.interconnect(systems, inputs=inputs, outputs=OUTPUTS)
    assert type(sys) is ct.InterconnectedSystem
    return sys


@pytest.mark.parametrize("controller, gains", CASES)
@pytest.mark.parametrize("mode", ["torque", "acceleration"])
def test_rhs_and_outputs_equal_generic(controller, gains, mode, rng):
    lean = mc.closed_loop(mc.make_controller(controller, gains),
                          disturbance=mode)
    naive = naive_loop(controller, gains, mode)
    assert isinstance(lean, LeanInterconnect)
    assert isinstance(lean, ct.InterconnectedSystem)
    assert lean._plan is not None and lean._out_plan is not None
    assert lean.output_labels == naive.output_labels
    assert lean.state_labels == naive.state_labels
    for sys in (lean, naive):
        sys._update_params(None)
    for _ in range(20):
        x = rng.uniform(-2, 2, lean.nstates)
        u = rng.uniform(-1, 1, 2)
        t = rng.uniform(0, 10)
        np.testing.assert_allclose(lean._rhs(t, x, u), naive._rhs(t, x, u),
                                   rtol=1e-14, atol=1e-13)
        np.testing.assert_allclose(lean._out(t, x, u), naive._out(t, x, u),
                                   rtol=1e-14, atol=1e-13)


@pytest.mark.parametrize("controller, gains", CASES)
def test_trajectory_matches_generic_interconnect(controller, gains):
    """simulate(engine='block') equals the naive interconnect to 1e-8."""
    from scipy.integrate import solve_ivp
    res = mc.simulate(controller, gains, disturbance=(1.0, 0.5), t_final=3.0)
    naive = naive_loop(controller, gains)
    naive._update_params(None)
    d = np.array([1.0, 0.5])
    sol = solve_ivp(lambda t, x: naive._rhs(t, x, d), (0, 3.0),
                    np.zeros(naive.nstates), t_eval=res.t, rtol=1e-8,
                    atol=1e-10)
    x = np.vstack([res.q, res.dq, res.controller_states])
    assert np.max(np.abs(x - sol.y)) < 1e-8
    out = np.array([naive._out(t, xi, d) for t, xi in zip(sol.t, sol.y.T)]).T
    assert np.max(np.abs(res.u - out[8:10])) < 1e-8


def test_params_update_is_honoured():
    lean = mc.closed_loop(mc.make_controller("inverse-dynamics"))
    naive = naive_loop("inverse-dynamics", None)
    x = np.array([0.1, -0.2, 0.3, 0.4, 0.01, -0.02])
    for sys in (lean, naive):
        sys._update_params({"kp": 40.0})
    np.testing.assert_allclose(lean._rhs(0.3, x, [0, 0]),
                               naive._rhs(0.3, x, [0, 0]), rtol=1e-14)
    # the public API path
    np.testing.assert_allclose(
        lean.dynamics(0.3, x, [0, 0], params={"kd": 3.0}),
        naive.dynamics(0.3, x, [0, 0], params={"kd": 3.0}), rtol=1e-14)


def test_array_blocks_and_generic_fallback():
    """A user block that needs arrays, and a diagram with a gain of -1."""
    arm = mc.arm_system()

    def pd(t, x, u, params):  # numpy-only code: u @ K fails on tuples
        K = np.array([[-20.0, 0, -5.0, 0], [0, -20.0, 0, -5.0]])
        return K @ u

    def make_pd():
        return ct.nlsys(None, pd, inputs=["q[0]", "q[1]", "dq[0]", "dq[1]"],
                        outputs=["tau[0]", "tau[1]"], name="pd")

    ctrl = make_pd()
    lean = lean_interconnect(ct.interconnect(
        [arm, ctrl], inputs=["d[0]", "d[1]"], outputs=["q[0]", "q[1]"]))
    naive = ct.interconnect([mc.arm_system(), make_pd()],
                            inputs=["d[0]", "d[1]"],
                            outputs=["q[0]", "q[1]"])
    assert lean._plan is not None
    for sys in (lean, naive):
        sys._update_params(None)
    x = np.array([0.3, -0.1, 0.2, 0.5])
    np.testing.assert_allclose(lean._rhs(0, x, [0.1, 0.2]),
                               naive._rhs(0, x, [0.1, 0.2]), rtol=1e-14)
    np.testing.assert_allclose(lean._out(0, x, [0.1, 0.2]),
                               naive._out(0, x, [0.1, 0.2]), rtol=1e-14)
    # a negative-feedback gain cannot be routed by index: generic evaluation
    sub = lean_interconnect(ct.interconnect(
        [mc.arm_system(), make_pd()],
        connections=[["arm.tau[0]", "-pd.tau[0]"],
                     ["arm.tau[1]", "-pd.tau[1]"],
                     ["pd.q[0]", "arm.q[0]"], ["pd.q[1]", "arm.q[1]"],
                     ["pd.dq[0]", "arm.dq[0]"], ["pd.dq[1]", "arm.dq[1]"]],
        inplist=["arm.d[0]", "arm.d[1]"], outlist=["arm.q[0]", "arm.q[1]"]))
    assert sub._plan is None
    sub._update_params(None)
    assert np.all(np.isfinite(sub._rhs(0, x, [0, 0])))


def test_connection_table_unchanged(capsys):
    sys = mc.closed_loop(mc.make_controller("lyapunov"))
    mc.connection_table(sys)
    text = capsys.readouterr().out
    assert "tau[0]" in text and "controller" in text

"""The controllers, the closed loop and simulate(), against closed forms and
a published cross-engine number."""

import math
import warnings

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm

import manipctl as mc

TIGHT = {"rtol": 1e-10, "atol": 1e-12}


def test_cross_engine_reference_number():
    # Drake's InverseDynamicsController and bdsim + Robotics Toolbox agree
    # on q_d - q at t = 6 s = (-0.00557, +0.00375) rad (paper notes).
    res = mc.simulate("inverse-dynamics", {"kp": 30, "kd": 10, "ki": 20},
                      disturbance=(2.0, -1.0), t_final=6.0,
                      reference=mc.SetPoint((math.pi / 2, 0.0)), **TIGHT)
    miss = res.qd[:, -1] - res.q[:, -1]
    np.testing.assert_allclose(miss, [-0.00557, 0.00375], atol=5e-6)


@pytest.mark.parametrize("gains", [None, {"kd": 5.0, "kp": 9.0, "ki": 4.0}])
def test_inverse_dynamics_follows_eq4_exactly(gains):
    # d = 0, perfect model: the error obeys e'' + kd e' + kp e + ki int e = 0
    # from e(0) = q(0) - q_d(0), e'(0) = q'(0) - q_d'(0).  Closed form via
    # the matrix exponential of the third-order companion system.
    res = mc.simulate("inverse-dynamics", gains, t_final=6.0,
                      initial_state=(0.3, -0.2, 0.1, 0.4), **TIGHT)
    kd, kp, ki = (res.gains[k] for k in ("kd", "kp", "ki"))
    A = np.array([[0, 1, 0], [0, 0, 1], [-ki, -kp, -kd]], dtype=float)
    qd0, dqd0, _ = mc.paper_reference().evaluate(0.0)
    for j in range(2):
        x0 = np.array([0.0, (0.3, -0.2)[j] - qd0[j],
                       (0.1, 0.4)[j] - dqd0[j]])
        expected = np.array([(expm(A * t) @ x0)[1] for t in res.t])
        np.testing.assert_allclose(res.error[j], expected, atol=1e-7)
    # the integrator state is z = int (q_d - q) = -w
    w_end = (expm(A * res.t[-1]) @ np.array(
        [0.0, 0.3 - qd0[0], 0.1 - dqd0[0]]))[0]
    assert res.controller_states[0, -1] == pytest.approx(-w_end, abs=1e-7)


@pytest.mark.parametrize("controller, t_final, tol", [
    ("inverse-dynamics", 10.0, 5e-3),
    ("lyapunov", 30.0, 1e-6),
    ("discontinuous", 10.0, 5e-3),
])
@pytest.mark.parametrize("d", [(0.0, 0.0), (1.0, 0.5)])
def test_paper_gains_track_eq22(controller, t_final, tol, d):
    res = mc.simulate(controller, disturbance=d, t_final=t_final)
    assert not res.diverged
    s = res.summary()
    assert max(s["max_abs_error_last"]) < tol
    # and the run really started off the reference (q_d(0) = (0, 0.5))
    assert np.max(np.abs(res.error[:, 0])) == pytest.approx(0.5)


@pytest.mark.parametrize("d", [(1.0, 0.5), (-2.0, 1.5)])
def test_lyapunov_estimate_converges_to_d(d):
    res = mc.simulate("lyapunov", disturbance=d, t_final=30.0)
    np.testing.assert_allclose(res.dhat[:, -1], d, atol=1e-3)
    assert res.controller_state_names == ["dhat1", "dhat2"]


def test_lyapunov_closed_loop_is_eq10():
    # D sigma' + C sigma + kd sigma = d - d_hat along the simulated run,
    # checked by differentiating sigma numerically (independent of the law).
    res = mc.simulate("lyapunov", disturbance=(1.0, -0.5), t_final=3.0,
                      t_eval=np.linspace(0, 3, 3001), **TIGHT)
    lam, kd = res.gains["lam"], res.gains["kd"]
    sigma = res.derror + lam * res.error
    dsigma = np.gradient(sigma, res.t, axis=1, edge_order=2)
    for i in range(200, 2800, 250):
        q, dq = res.q[:, i], res.dq[:, i]
        lhs = (mc.mass_matrix(None, q) @ dsigma[:, i]
               + mc.coriolis_matrix(None, q, dq) @ sigma[:, i]
               + kd * sigma[:, i])
        np.testing.assert_allclose(lhs, np.array([1.0, -0.5]) - res.dhat[:, i],
                                   atol=2e-5)


def test_payload_is_unknown_to_the_controller():
    # With a payload on the true arm only, the controller must still use the
    # nominal model.  If python-control's flat params merged the plant's
    # parameters into the controller's, u(0) would be the payload-model value.
    res = mc.simulate("inverse-dynamics", t_final=0.5, payload=0.5)
    qd, dqd, ddqd = (np.array(v) for v in mc.paper_reference().evaluate(0.0))
    kd, kp = 12.0, 21.0
    q0, dq0 = np.zeros(2), np.zeros(2)
    v = ddqd + kd * (dqd - dq0) + kp * (qd - q0)
    nominal = mc.inverse_dynamics(mc.ArmParams(), q0, dq0, v)
    heavy = mc.inverse_dynamics(mc.ArmParams(payload=0.5), q0, dq0, v)
    np.testing.assert_allclose(res.u[:, 0], nominal, rtol=1e-12)
    assert np.max(np.abs(nominal - heavy)) > 0.5
    # ... and the true arm does carry the payload: the run differs from the
    # nominal one.
    base = mc.simulate("inverse-dynamics", t_final=0.5)
    assert np.max(np.abs(res.q - base.q)) > 1e-3


def test_payload_seen_as_disturbance_by_lyapunov():
    # Mismatch acts like a configuration-dependent disturbance: with d = 0
    # the estimate d_hat moves away from zero; a constant estimate cannot
    # cancel a varying disturbance, so a bounded residual error remains.
    res = mc.simulate("lyapunov", t_final=30.0, payload=0.5)
    nominal = mc.simulate("lyapunov", t_final=30.0)
    assert np.max(np.abs(res.dhat[:, -1])) > 0.1
    assert not res.diverged
    err, err0 = (max(r.summary()["max_abs_error_last"]) for r in (res, nominal))
    assert 100 * err0 < err < 0.2


def test_controller_model_distinct_from_plant_in_interconnect():
    heavy = mc.ArmParams(payload=2.0)
    ctrl = mc.make_controller("lyapunov")
    loop = mc.closed_loop(ctrl, arm=heavy)
    assert loop.arm_params == heavy
    # No physical parameter leaks into the flat params of the interconnect.
    assert set(loop.params) <= {"kd", "ki", "lam"}


@pytest.mark.parametrize("eps", [0.0, 0.05])
def test_discontinuous_both_modes_finish(eps):
    # Bounded by the work budget (not a timing assertion): a stall raises.
    res = mc.simulate("discontinuous", {"eps": eps}, disturbance=(1.0, 0.5),
                      t_final=10.0, max_wall_time=60.0)
    assert res.t[-1] == pytest.approx(10.0)
    # Inside the boundary layer kd sigma / (||sigma|| + eps) balances d, so
    # ||sigma|| -> eps ||d|| / (kd - ||d||) and ||e|| <= ||sigma|| / lam.
    dn, kd, lam = math.hypot(1.0, 0.5), 2.0, 2.0
    bound = eps * dn / (kd - dn) / lam if eps else 2.5e-3
    last = res.t >= 8.0
    err = np.max(np.hypot(*res.error[:, last]))
    assert err < 1.2 * bound
    if eps:
        assert err > 0.5 * bound
    assert res.engine == ("block-sampled" if eps == 0 else "block")


def test_sampled_law_holds_torque_between_samples():
    T = 0.01
    res = mc.simulate("discontinuous", t_final=0.2, sample_time=T,
                      t_eval=np.arange(0, 0.2, 0.0025))
    # four output points per sample share one torque
    u = res.u[0]
    for k in range(0, u.size - 4, 4):
        assert np.all(u[k:k + 4] == u[k])
    assert np.any(u[4:] != u[0])


def test_discontinuous_warns_when_d_exceeds_kd():
    with pytest.warns(mc.ManipctlWarning, match="kd"):
        mc.simulate("discontinuous", {"eps": 0.05}, disturbance=(2.0, 1.0),
                    t_final=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mc.simulate("discontinuous", {"eps": 0.05}, disturbance=(1.0, 0.5),
                    t_final=0.1)


def test_acceleration_disturbance_mode_is_constant_delta():
    # d(t) = D(q(t)) delta: the arm's acceleration offset is delta exactly,
    # so (a)'s error is the eq. 6 step response even on the moving reference.
    delta = np.array([0.4, -0.3])
    ref = mc.paper_reference()
    qd0, dqd0, _ = ref.evaluate(0.0)
    res = mc.simulate("inverse-dynamics", disturbance=delta,
                      disturbance_mode="acceleration", t_final=8.0,
                      initial_state=(*qd0, *dqd0), **TIGHT)
    G = ct.tf([1, 0], [1, 12, 21, 10])
    for j in range(2):
        step = ct.step_response(G, res.t)
        np.testing.assert_allclose(res.error[j], delta[j] * step.outputs,
                                   atol=1e-7)


def test_result_carries_time_response_data():
    res = mc.simulate("lyapunov", t_final=1.0)
    assert isinstance(res.response, ct.TimeResponseData)
    np.testing.assert_array_equal(res.response.time, res.t)
    assert res.response.output_labels[-2:] == ["tau[0]", "tau[1]"]
    assert res.t.size == 101
    np.testing.assert_allclose(res.error, res.q - res.qd)


def test_signal_names_of_blocks():
    arm = mc.arm_system()
    assert arm.input_labels == ["tau[0]", "tau[1]", "d[0]", "d[1]"]
    assert arm.output_labels == ["q[0]", "q[1]", "dq[0]", "dq[1]"]
    assert arm.state_labels == ["q1", "q2", "dq1", "dq2"]
    ctrl = mc.make_controller("inverse-dynamics")
    assert ctrl.state_labels == ["z[0]", "z[1]"]
    assert ctrl.input_labels == ["qd[0]", "qd[1]", "dqd[0]", "dqd[1]",
                                 "ddqd[0]", "ddqd[1]", "q[0]", "q[1]",
                                 "dq[0]", "dq[1]"]
    assert ctrl.output_labels == ["tau[0]", "tau[1]"]
    assert mc.make_controller("lyapunov").state_labels == ["dhat[0]", "dhat[1]"]
    assert mc.make_controller("discontinuous").dt == pytest.approx(1e-3)
    assert mc.make_controller("discontinuous", {"eps": 0.1}).dt == 0


def test_connection_table_prints(capsys):
    loop = mc.closed_loop(mc.make_controller("inverse-dynamics"))
    mc.connection_table(loop)
    out = capsys.readouterr().out
    assert "tau[0]" in out and "controller" in out and "arm" in out


def test_unstable_gains_diverge_and_are_flagged():
    # kd*kp < ki: the eq. 6 cubic has right-half-plane roots.
    res = mc.simulate("inverse-dynamics", {"kd": 1.0, "kp": 1.0, "ki": 5.0},
                      t_final=60.0, state_bound=50.0)
    assert res.diverged
    assert 0 < res.diverged_time < 60.0
    assert "Routh" in res.message and "unstable" in res.message
    assert np.max(np.abs(np.vstack([res.q, res.dq]))[:, -1]) == \
        pytest.approx(50.0, rel=1e-6)


def test_chattering_stall_is_caught_early():
    # A vanishing boundary layer makes the adaptive solver's steps collapse;
    # the stall detector stops it long before max_rhs_evals is spent.
    with pytest.raises(mc.SimulationError, match="stalled"):
        mc.simulate("discontinuous", {"eps": 1e-9}, disturbance=(1.0, 0.5),
                    t_final=10.0)


def test_work_bound_raises_simulation_error():
    with pytest.raises(mc.SimulationError, match="max_rhs_evals"):
        mc.simulate("lyapunov", t_final=10.0, max_rhs_evals=500)


@pytest.mark.parametrize("kwargs, exc, phrase", [
    ({"controller": "pid"}, ValueError, "unknown law"),
    ({"gains": {"kx": 1.0}}, ValueError, "unknown gain"),
    ({"gains": {"kd": -1.0}}, ValueError, "must be positive"),
    ({"gains": {"kd": float("nan")}}, ValueError, "finite"),
    ({"gains": {"kd": "2"}}, TypeError, "real number"),
    ({"gains": [1, 2]}, TypeError, "dict"),
    ({"t_final": 0.0}, ValueError, "t_final must be positive"),
    ({"t_final": -1.0}, ValueError, "t_final must be positive"),
    ({"disturbance": (1.0,)}, ValueError, "disturbance must have 2"),
    ({"disturbance": (1.0, float("inf"))}, ValueError, "finite"),
    ({"initial_state": (0, 0)}, ValueError, "4 entries"),
    ({"payload": -1.0}, ValueError, "non-negative"),
    ({"sample_time": -1e-3}, ValueError, "sample_time must be positive"),
    ({"engine": "gpu"}, ValueError, "unknown engine"),
    ({"disturbance_mode": "force"}, ValueError, "disturbance_mode"),
    ({"arm": {"m1": 1}}, TypeError, "ArmParams"),
    ({"reference": lambda t: t}, TypeError, "Reference"),
])
def test_bad_simulate_arguments(kwargs, exc, phrase):
    kwargs = dict(kwargs)
    controller = kwargs.pop("controller", "inverse-dynamics")
    with pytest.raises(exc, match=phrase):
        mc.simulate(controller, t_final=kwargs.pop("t_final", 0.1), **kwargs)


def test_discontinuous_eps_negative_rejected():
    with pytest.raises(ValueError, match="eps must be >= 0"):
        mc.make_controller("discontinuous", {"eps": -0.1})


def test_state_bound_watches_the_arm_not_the_estimate():
    # d_hat (N m) may legitimately exceed the bound on angles and rates.
    res = mc.simulate("lyapunov", {"kd": 200.0, "ki": 400.0, "lam": 5.0},
                      disturbance=(1500.0, 0.0), t_final=5.0)
    assert not res.diverged
    assert res.dhat[0, -1] == pytest.approx(1500.0, rel=1e-3)


@pytest.mark.parametrize("engine", ["block", "fast"])
def test_sample_time_longer_than_horizon_is_refused(engine):
    # issue 25: a sample time longer than the run samples nothing after
    # t = 0; refused in one line, before any engine runs
    with pytest.raises(ValueError, match="is longer than the run"):
        mc.simulate("discontinuous", sample_time=5.0, t_final=1.0,
                    initial_state=(0.3, 0.0, 0.0, 0.0), engine=engine)


def test_sample_time_equal_to_the_horizon_still_samples():
    res = mc.simulate("discontinuous", sample_time=1.0, t_final=1.0,
                      initial_state=(0.3, 0.0, 0.0, 0.0))
    assert res.nfev > 0
    assert abs(res.q[0, -1] - 0.3) > 1e-3   # the arm moved under the held torque


def test_payload_adds_to_an_arm_that_carries_one():
    a = mc.simulate("lyapunov", t_final=1.0,
                    arm=mc.ArmParams(payload=0.2), payload=0.3)
    b = mc.simulate("lyapunov", t_final=1.0, arm=mc.ArmParams(payload=0.5))
    np.testing.assert_allclose(a.q, b.q, rtol=1e-12, atol=1e-14)


def test_closed_loop_accepts_a_custom_arm_system():
    plant = mc.arm_system(mc.ArmParams(payload=0.1))
    custom = ct.nlsys(plant.updfcn, None, states=plant.state_labels,
                      inputs=plant.input_labels, outputs=plant.output_labels,
                      name="arm")
    loop = mc.closed_loop(mc.make_controller("lyapunov"), arm=custom)
    assert loop.arm_params is None and loop.nstates == 6
    with pytest.raises(ValueError, match="needs the arm's inertia"):
        mc.closed_loop(mc.make_controller("lyapunov"), arm=custom,
                       disturbance="acceleration")


def test_rtol_below_machine_precision_is_raised_with_a_warning():
    with pytest.warns(mc.ManipctlWarning, match="below 100 eps"):
        res = mc.simulate("lyapunov", t_final=0.05, rtol=1e-20)
    assert res.t[-1] == pytest.approx(0.05)

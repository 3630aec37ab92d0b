"""The control-law contract of issue 11, checked against the snippet itself.

The law below is the issue's snippet, character for character.  Each test
compares what the package does with it against an independent computation:
the torque against the textbook formula evaluated by hand, the closed loop
against a plain ``solve_ivp`` integration of eq. 1 under that torque, and a
hand-written python-control controller against the law it mirrors.
"""

import math

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

# ---- the contract snippet (issue 11), unchanged ---------------------------
import manipctl as mc


@mc.control_law(name="pid-gravity", gains={"kp": 100.0, "kd": 20.0, "ki": 5.0}, states=("z",))
def pid_gravity(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) + k.ki * xc


@pid_gravity.rate
def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return qd - q
# ---------------------------------------------------------------------------

GAINS = {"kp": 80.0, "kd": 15.0, "ki": 4.0}
TIGHT = dict(rtol=1e-10, atol=1e-12)


def gravity_by_hand(q, m1=1.0, m2=1.0, l1=0.5, lc1=0.25, lc2=0.25, g=9.81):
    """G(q) of the planar elbow from the potential energy, Table I values."""
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    return np.array([(m1 * lc1 + m2 * l1) * g * c1 + m2 * lc2 * g * c12,
                     m2 * lc2 * g * c12])


def test_the_snippet_is_a_law():
    assert isinstance(pid_gravity, mc.ControlLaw)
    assert pid_gravity.name == "pid-gravity"
    assert pid_gravity.gain_names == ("kp", "kd", "ki")
    assert pid_gravity.default_gains == {"kp": 100.0, "kd": 20.0, "ki": 5.0}
    assert pid_gravity.states == ("z",)
    assert pid_gravity.rate_function is _
    # defining a law does not register it: the package's own pid-gravity stays
    assert mc.get_law("pid-gravity") is not pid_gravity


def test_simulate_block_runs_the_snippet():
    res = mc.simulate(pid_gravity, gains=GAINS, engine="block", t_final=2.0,
                      disturbance=(1.0, 0.5))
    assert res.engine == "block"
    assert res.law_name == "pid-gravity"
    assert res.gains == GAINS
    assert res.t[-1] == 2.0 and not res.diverged
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.u))


def test_torque_is_the_formula_at_random_states(rng):
    model = mc.ArmParams()
    k = pid_gravity.gains_tuple(pid_gravity.validate_gains(GAINS))
    assert (k.kp, k.kd, k.ki) == (80.0, 15.0, 4.0)
    for _ in range(20):
        q, dq, qd, dqd, ddqd, xc = rng.uniform(-2, 2, size=(6, 2))
        t = rng.uniform(0, 10)
        tau = pid_gravity.torque(t, q, dq, qd, dqd, ddqd, xc, k, model)
        by_hand = (gravity_by_hand(q) + 80.0 * (qd - q) + 15.0 * (dqd - dq)
                   + 4.0 * xc)
        np.testing.assert_allclose(tau, by_hand, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(mc.gravity(model, q), gravity_by_hand(q),
                                   rtol=1e-14)
        np.testing.assert_array_equal(
            pid_gravity.rate_function(t, q, dq, qd, dqd, ddqd, xc, k, model),
            qd - q)


def test_torque_in_the_block_is_the_formula(rng):
    """The ``nlsys`` the block engine builds outputs the same formula."""
    sys_ = pid_gravity.system(GAINS)
    assert sys_.ninputs == 10 and sys_.noutputs == 2 and sys_.nstates == 2
    q, dq, qd, dqd, ddqd, xc = rng.uniform(-2, 2, size=(6, 2))
    u = np.concatenate([qd, dqd, ddqd, q, dq])
    tau = sys_.output(0.3, xc, u)
    np.testing.assert_allclose(
        tau, gravity_by_hand(q) + 80 * (qd - q) + 15 * (dqd - dq) + 4 * xc,
        rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(sys_.dynamics(0.3, xc, u), qd - q, rtol=1e-15)


def test_states_are_named_z_one_per_joint():
    assert pid_gravity.n_states(2) == 2
    assert pid_gravity.state_labels(2) == ["z[0]", "z[1]"]
    assert pid_gravity.column_names(2) == ["z1", "z2"]
    sys_ = pid_gravity.system()
    assert sys_.state_labels == ["z[0]", "z[1]"]
    assert sys_.input_labels == [f"{s}[{i}]" for s in
                                 ("qd", "dqd", "ddqd", "q", "dq")
                                 for i in range(2)]
    assert sys_.output_labels == ["tau[0]", "tau[1]"]
    res = mc.simulate(pid_gravity, t_final=0.5)
    assert res.controller_state_names == ["z1", "z2"]
    assert res.state("z").shape == (2, res.t.size)


def test_xc_has_one_entry_per_joint_and_two_names_stack():
    seen = []

    @mc.control_law(name="two-states", gains={"kp": 50.0}, states=("z", "w"))
    def two(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        seen.append(xc.shape)
        z, w = xc[:2], xc[2:]
        return arm.gravity(q) + k.kp * (qd - q) - 10.0 * dq + z + 0 * w

    @two.rate
    def _rate(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return np.concatenate([qd - q, -xc[2:]])

    res = mc.simulate(pid_gravity, t_final=0.2)
    assert res.controller_states.shape == (2, res.t.size)
    res = mc.simulate(two, t_final=0.2, t_eval=np.linspace(0, 0.2, 2001),
                      **TIGHT)
    assert set(seen) == {(4,)}
    assert res.controller_state_names == ["z1", "z2", "w1", "w2"]
    # z integrates qd - q: its first entries equal the integral of the error
    z = res.state("z")
    err = -res.error
    integral = np.concatenate([[0.0], np.cumsum(
        0.5 * (err[0, 1:] + err[0, :-1]) * np.diff(res.t))])
    np.testing.assert_allclose(z[0], integral, atol=1e-8)
    np.testing.assert_allclose(res.state("w"), 0.0, atol=1e-15)


def test_a_law_without_states_has_no_rate():
    @mc.control_law(name="pd-only", gains={"kp": 10.0, "kd": 5.0})
    def pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)

    assert pd.states == () and pd.n_states(2) == 0
    with pytest.raises(ValueError, match="has no states"):
        @pd.rate
        def _nope(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return qd - q
    assert pd.rate_function is None


def test_a_law_with_states_but_no_rate_is_refused():
    @mc.control_law(name="forgot-rate", gains={"kp": 10.0}, states=("z",))
    def forgot(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return k.kp * (qd - q)

    with pytest.raises(ValueError, match="no rate function"):
        mc.simulate(forgot, t_final=0.1)


@pytest.mark.parametrize("gains, exc, phrase", [
    ({"kp": -1.0}, ValueError, "gain kp must be positive, got -1.0"),
    ({"kd": 0.0}, ValueError, "gain kd must be positive"),
    ({"ki": float("nan")}, ValueError, "gain ki must be finite"),
    ({"ki": float("inf")}, ValueError, "gain ki must be finite"),
    ({"kp": 1e9}, ValueError, "too large"),
    ({"lam": 2.0}, ValueError,
     "unknown gain 'lam' for law 'pid-gravity'; allowed: kp, kd, ki"),
    ({"kp": "100"}, TypeError, "gain kp must be a real number"),
    ({"kp": True}, TypeError, "gain kp must be a real number"),
    ([("kp", 1.0)], TypeError, "gains must be a dict"),
])
def test_bad_gains_are_refused_clearly(gains, exc, phrase):
    with pytest.raises(exc) as info:
        mc.simulate(pid_gravity, gains=gains, t_final=0.1)
    assert phrase in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_default_gains_fail_at_definition():
    with pytest.raises(ValueError, match="gain kp must be positive"):
        @mc.control_law(name="bad-default", gains={"kp": -1.0})
        def bad(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return q


def closed_loop_by_hand(gains, d, t_final, t_eval):
    """Eq. 1 under the snippet's torque, integrated by plain solve_ivp."""
    arm = mc.ArmParams()
    ref = mc.paper_reference()
    kp, kd, ki = gains["kp"], gains["kd"], gains["ki"]

    def f(t, x):
        q, dq, z = x[0:2], x[2:4], x[4:6]
        qd, dqd, _ = (np.asarray(v) for v in ref.evaluate(t))
        u = gravity_by_hand(q) + kp * (qd - q) + kd * (dqd - dq) + ki * z
        return np.concatenate([dq, mc.forward_dynamics(arm, q, dq, u, d),
                               qd - q])

    sol = solve_ivp(f, (0, t_final), np.zeros(6), t_eval=t_eval, **TIGHT)
    return sol.y


@pytest.mark.slow
def test_closed_loop_equals_an_independent_integration():
    d = (1.0, 0.5)
    res = mc.simulate(pid_gravity, gains=GAINS, disturbance=d, t_final=3.0,
                      **TIGHT)
    x = closed_loop_by_hand(GAINS, d, 3.0, res.t)
    np.testing.assert_allclose(res.q, x[0:2], atol=1e-8)
    np.testing.assert_allclose(res.dq, x[2:4], atol=1e-8)
    np.testing.assert_allclose(res.state("z"), x[4:6], atol=1e-8)


def test_the_registered_pid_gravity_is_the_same_law():
    a = mc.simulate(pid_gravity, gains=GAINS, disturbance=(1, 0.5),
                    t_final=2.0, **TIGHT)
    b = mc.simulate("pid-gravity", gains=GAINS, disturbance=(1, 0.5),
                    t_final=2.0, **TIGHT)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-10)


def hand_written_pid(kp, kd, ki):
    """The snippet's law as a python-control system, written by hand."""
    arm = mc.ArmParams()

    def updfcn(t, x, u, params):
        qd, q = u[0:2], u[6:8]
        return qd - q

    def outfcn(t, x, u, params):
        qd, dqd, q, dq = u[0:2], u[2:4], u[6:8], u[8:10]
        return (mc.gravity(arm, q) + kp * (qd - q) + kd * (dqd - dq)
                + ki * np.asarray(x))

    return ct.nlsys(updfcn, outfcn, name="my-pid",
                    inputs=["qd[0]", "qd[1]", "dqd[0]", "dqd[1]", "ddqd[0]",
                            "ddqd[1]", "q[0]", "q[1]", "dq[0]", "dq[1]"],
                    outputs=["tau[0]", "tau[1]"], states=["z[0]", "z[1]"])


def test_a_hand_written_nlsys_is_accepted_and_matches_the_law():
    sys_ = hand_written_pid(**GAINS)
    kw = dict(disturbance=(1.0, 0.5), t_final=3.0, payload=0.2, **TIGHT)
    a = mc.simulate(sys_, engine="block", **kw)
    b = mc.simulate(pid_gravity, gains=GAINS, **kw)
    assert a.controller_state_names == ["z1", "z2"]
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.dq, b.dq, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-7)
    np.testing.assert_allclose(a.controller_states, b.controller_states,
                               rtol=0, atol=1e-9)


def test_a_hand_written_nlsys_with_wrong_signals_is_refused():
    bad = ct.nlsys(None, lambda t, x, u, p: u[:2], inputs=["a", "b"],
                   outputs=["torque[0]", "torque[1]"], name="bad")
    with pytest.raises(ValueError, match="must have outputs tau"):
        mc.simulate(bad, t_final=0.1)

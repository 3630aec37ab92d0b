"""Laws on the 3-link arm (issue 12): tracking, disturbance estimate, CSV.

The laws are written in vector form against the arm model, so the same
functions run the n-link arm; the reference is eq. 22 extended,
q_d,i(t) = 0.5 sin(t + (i - 1) pi / 2).
"""

import numpy as np
import pytest

import manipctl as mc

D3 = (1.0, 0.5, 0.2)


@pytest.fixture(scope="module")
def arm3():
    return mc.planar_arm(3)


# (a) rejects a constant *acceleration* delta exactly; a constant torque d
# enters as delta(t) = D(q(t))^-1 d, which moves with q: a small periodic
# residual remains (as on the 2-link arm, see the linear checks), ~2e-3 here.
@pytest.mark.parametrize("law, bound", [("inverse-dynamics", 5e-3),
                                        ("lyapunov", 2e-3),
                                        ("pd-gravity", 5e-2)])
def test_laws_track_the_extended_reference_on_three_links(arm3, law, bound):
    res = mc.simulate(law, arm=arm3, disturbance=D3, t_final=30.0)
    assert res.n_joints == 3 and not res.diverged
    err = np.max(np.abs(res.error[:, res.t >= 28.0]), axis=1)
    assert np.all(err < bound), err
    qd = res.qd
    np.testing.assert_allclose(
        qd, 0.5 * np.sin(res.t[None, :] + np.arange(3)[:, None] * np.pi / 2),
        atol=1e-15)


def test_pd_gravity_offset_is_d_over_kp_at_a_set_point(arm3):
    # at a set point PD + gravity settles where kp e = d (closed form)
    kp = 100.0
    target = (0.3, -0.2, 0.1)
    res = mc.simulate("pd-gravity", {"kp": kp}, arm=arm3, disturbance=D3,
                      reference=mc.SetPoint(target), t_final=20.0)
    np.testing.assert_allclose(res.q[:, -1] - np.array(target),
                               np.array(D3) / kp, atol=1e-6)


def test_lyapunov_estimate_converges_to_d_on_three_links(arm3):
    res = mc.simulate("lyapunov", arm=arm3, disturbance=D3, t_final=40.0)
    np.testing.assert_allclose(res.dhat[:, -1], D3, atol=5e-3)
    assert res.controller_state_names == ["dhat1", "dhat2", "dhat3"]


def test_three_link_csv_header(arm3, tmp_path):
    res = mc.simulate("inverse-dynamics", arm=arm3, t_final=0.1)
    path = tmp_path / "run.csv"
    res.to_csv(path)
    header = [line for line in path.read_text().splitlines()
              if not line.startswith("#")][0]
    assert header == ("t,q1,q2,q3,dq1,dq2,dq3,qd1,qd2,qd3,dqd1,dqd2,dqd3,"
                      "u1,u2,u3,z1,z2,z3")


def test_vectors_must_match_the_joints(arm3):
    with pytest.raises(ValueError, match="disturbance must have 3 entries"):
        mc.simulate("lyapunov", arm=arm3, disturbance=(1.0, 0.5), t_final=0.1)
    with pytest.raises(ValueError, match="initial_state must have 6 entries"):
        mc.simulate("lyapunov", arm=arm3, initial_state=(0, 0, 0, 0),
                    t_final=0.1)
    with pytest.raises(ValueError, match="joints"):
        mc.simulate("lyapunov", arm=arm3, model=mc.ArmParams(), t_final=0.1)


# -- the fast engine on the n-link arm (issue 12) --------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("law", ["inverse-dynamics", "lyapunov", "pd-gravity"])
def test_fast_engine_matches_block_on_three_links(arm3, law):
    """The compiled loop runs the generated kernels: the block engine's numbers."""
    from manipctl.sim import fast
    if not fast.HAVE_NUMBA:
        pytest.skip("numba not installed")
    kw = dict(arm=arm3, disturbance=D3, t_final=2.0,
              initial_state=(0.1, -0.2, 0.3, 0.0, 0.2, -0.1),
              rtol=1e-11, atol=1e-12)
    a = mc.simulate(law, **kw)
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("error", mc.ManipctlWarning)
        b = mc.simulate(law, engine="fast", **kw)   # no fallback warning
    assert b.engine == "fast" and a.nfev == b.nfev
    assert a.t.shape == b.t.shape
    xa = np.vstack([a.q, a.dq, a.controller_states])
    xb = np.vstack([b.q, b.dq, b.controller_states])
    assert np.max(np.abs(xa - xb)) < 1e-8
    assert np.max(np.abs(a.u - b.u)) < 1e-6


def test_fast_engine_has_no_copy_of_the_planar_dynamics():
    """The compiled arm calls the generated kernels, not a second derivation."""
    from manipctl.model import _derive
    from manipctl.sim.fast import _arm
    cls = _arm.kind_class("planar3")
    assert cls is _arm.planar_class(3) and cls.__name__ == "PlanarArm3"
    assert getattr(_arm, "PlanarArm3") is cls        # found again by name
    methods = _arm._planar_methods(_derive.kernels(3))
    kernels = {name: getattr(_derive.kernels(3), name)
               for name in _derive.KERNEL_NAMES}
    for fn in methods.values():
        called = set(fn.__code__.co_freevars)
        cells = dict(zip(fn.__code__.co_freevars,
                         (c.cell_contents for c in fn.__closure__)))
        used = [cells[v] for v in called if callable(cells[v])]
        assert used and all(f in kernels.values() for f in used)
    # and they compute what the model computes
    rng = np.random.default_rng(3)
    arm = mc.planar_arm(3, masses=[1.0, 2.0, 0.5])
    q, dq, f = (rng.uniform(-1, 1, 3) for _ in range(3))
    obj = type("A", (), {"k": arm.constants(), "n": 3})()
    np.testing.assert_allclose(methods["mass"](obj, q), arm.mass(q),
                               rtol=1e-15)
    np.testing.assert_allclose(methods["acceleration"](obj, q, dq, f),
                               arm.acceleration(q, dq, f), rtol=1e-12)
    np.testing.assert_allclose(methods["computed_torque"](obj, q, dq, f, q),
                               arm.computed_torque(q, dq, f, q), rtol=1e-13)


#: A 3-link run whose third joint's velocity leaves the state bound long
#: before any angle does: a large torque on joint 3, weak gains.
RUNAWAY = dict(t_final=3.0, state_bound=2.0, disturbance=(0.0, 0.0, 30.0),
               gains=dict(kp=1.0, kd=0.1))


@pytest.mark.parametrize("engine", ["block", pytest.param("fast", marks=pytest.mark.slow)])
def test_state_bound_watches_every_joint_velocity(arm3, engine):
    # The bound's definition is the oracle: the run stops when the largest
    # |arm state| (all 2 n of them) reaches state_bound.  Here that is dq3,
    # at about 0.009 s; the block engine used to watch x[:4] (q1..q3, dq1)
    # only, missed dq3 and ran on to 0.149 s, when q3 reached the bound
    # with dq3 at 21.7 rad/s.
    r = mc.simulate("pd-gravity", arm=arm3, engine=engine, **RUNAWAY)
    assert r.diverged
    x_event = np.concatenate([r.q[:, -1], r.dq[:, -1]])
    # the event is located to the solver's root tolerance (brentq's 4 eps
    # on the time; the state follows by the interpolant)
    assert np.argmax(np.abs(x_event)) == 5                 # dq3
    np.testing.assert_allclose(np.max(np.abs(x_event)), 2.0, rtol=1e-9)
    # every sample before the event is inside the bound
    inside = np.max(np.abs(np.concatenate([r.q[:, :-1], r.dq[:, :-1]])))
    assert inside < 2.0
    assert r.diverged_time < 0.02

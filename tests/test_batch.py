"""Batch sweeps equal individual runs; the stability map matches Routh."""

import csv
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import manipctl as mc
from manipctl.design import stability_map
from manipctl.sim import batch, fast


def states(res):
    return np.vstack([res.q, res.dq, res.controller_states])


def test_sweep_equals_individual_runs():
    kp = [15.0, 21.0, 30.0]
    res = batch.sweep("inverse-dynamics", gains={"kp": kp, "ki": 8.0},
                      disturbances=[(1.0, 0.5), (0.0, 0.0), (-0.5, 0.2)],
                      payloads=[0.0, 0.5, 1.0], t_final=2.0, progress=False)
    assert len(res) == 3 and list(res.status) == ["ok"] * 3
    for i in range(3):
        single = mc.simulate("inverse-dynamics", {"kp": kp[i], "ki": 8.0},
                             disturbance=res.disturbance[i],
                             payload=res.payload[i], t_final=2.0,
                             engine="fast")
        np.testing.assert_array_equal(states(single), res.x[i])
        np.testing.assert_array_equal(single.u, res.u[i])
        assert res.nfev[i] == single.nfev
        again = res.result(i)
        np.testing.assert_array_equal(again.q, single.q)
        assert res.max_abs_error_last[i].tolist() == pytest.approx(
            single.summary()["max_abs_error_last"], abs=1e-15)
        assert res.peak_abs_u[i].tolist() == pytest.approx(
            single.summary()["peak_abs_u"], abs=1e-15)


def test_sweep_matches_block_engine_tight():
    res = batch.sweep("lyapunov", gains=[{"kd": 1.5}, {"kd": 3.0}],
                      disturbances=(1.0, 0.5), t_final=2.0, rtol=1e-11,
                      atol=1e-12, progress=False)
    for i, kd in enumerate((1.5, 3.0)):
        block = mc.simulate("lyapunov", {"kd": kd}, disturbance=(1.0, 0.5),
                            t_final=2.0, rtol=1e-11, atol=1e-12)
        assert np.max(np.abs(states(block) - res.x[i])) < 1e-8


def test_sweep_discontinuous_sampled_and_layer():
    res = batch.sweep("discontinuous", gains={"eps": [0.0, 0.05]},
                      t_final=0.3, progress=False)
    for i, eps in enumerate((0.0, 0.05)):
        block = mc.simulate("discontinuous", {"eps": eps}, t_final=0.3)
        assert np.max(np.abs(states(block) - res.x[i])) < 1e-8
        assert np.max(np.abs(block.u - res.u[i])) < 1e-6


def test_product_and_validation():
    res = batch.sweep(gains={"kp": [20.0, 25.0]}, payloads=[0.0, 0.5, 1.0],
                      product=True, t_final=0.2, progress=False,
                      keep_trajectories=False)
    assert len(res) == 6 and res.x is None
    assert sorted(set(res.payload.tolist())) == [0.0, 0.5, 1.0]
    with pytest.raises(ValueError, match="equal"):
        batch.sweep(gains={"kp": [1.0, 2.0]}, payloads=[0.0, 0.1, 0.2],
                    t_final=0.1, progress=False)
    with pytest.raises(ValueError, match="positive"):
        batch.sweep(gains={"kp": [1.0, -2.0]}, t_final=0.1, progress=False)
    with pytest.raises(ValueError, match="unknown gain"):
        batch.sweep(gains={"lam": [1.0]}, t_final=0.1, progress=False)
    with pytest.raises(TypeError):
        batch.sweep(gains=3.0, t_final=0.1, progress=False)


def test_diverged_runs_and_table(tmp_path):
    res = batch.sweep(gains={"kd": 1.0, "kp": [1.0, 21.0], "ki": 20.0},
                      t_final=30.0, state_bound=50.0, progress=False)
    assert res.diverged.tolist() == [True, False]
    assert res.status.tolist() == ["diverged", "ok"]
    single = mc.simulate(gains={"kd": 1.0, "kp": 1.0, "ki": 20.0},
                         t_final=30.0, state_bound=50.0, engine="fast")
    again = res.result(0)
    assert again.diverged and again.diverged_time == single.diverged_time
    np.testing.assert_array_equal(again.t, single.t)
    np.testing.assert_array_equal(states(again), states(single))
    assert np.isnan(res.max_abs_error_last[0]).all()
    rows = res.table()
    assert rows[0]["status"] == "diverged" and rows[1]["diverged_time"] is None
    path = tmp_path / "sweep.csv"
    res.to_csv(path)
    with open(path) as fh:
        back = list(csv.DictReader(fh))
    assert len(back) == 2 and float(back[1]["kp"]) == 21.0


def test_work_bound_is_recorded():
    res = batch.sweep(gains={"kp": [21.0, 22.0]}, max_rhs_evals=50,
                      t_final=1.0, progress=False)
    assert res.status.tolist() == ["work-bound"] * 2
    with pytest.raises(ValueError, match="did not complete"):
        res.result(0)


def test_executor_and_progress(capsys):
    gains = {"kp": np.linspace(15, 25, 6)}
    ref = batch.sweep(gains=gains, t_final=0.5, progress=False)
    with ThreadPoolExecutor(2) as ex:
        res = batch.sweep(gains=gains, t_final=0.5, executor=ex,
                          chunk_size=2, progress=True)
    np.testing.assert_array_equal(res.x, ref.x)
    np.testing.assert_array_equal(res.nfev, ref.nfev)
    assert "sweep" in capsys.readouterr().err


def test_discontinuous_norm_warning():
    with pytest.warns(mc.ManipctlWarning, match="1 of 2"):
        batch.sweep("discontinuous", gains={"eps": 0.05},
                    disturbances=[(0.5, 0.0), (3.0, 0.0)], t_final=0.1,
                    progress=False)


def test_stability_map_agrees_with_routh():
    smap = stability_map.stability_map(kd=12.0, kp_range=(1.0, 40.0),
                               ki_range=(10.0, 600.0), n=(5, 5),
                               t_final=15.0, progress=False)
    assert smap.stable.shape == (5, 5)
    # away from the boundary the simulation must agree with Routh
    KP, KI = np.meshgrid(smap.kp, smap.ki)
    far = np.abs(KI - 12.0 * KP) > 0.3 * KI
    assert np.all(smap.stable[far] == smap.routh_stable[far])
    assert smap.routh_stable.any() and (~smap.routh_stable).any()
    from matplotlib.figure import Figure
    fig = smap.plot()
    assert isinstance(fig, Figure)
    line = fig.axes[0].lines[0]
    np.testing.assert_allclose(line.get_ydata(), 12.0 * line.get_xdata())
    np.testing.assert_allclose(stability_map.routh_boundary(12.0, [1.0, 2.0]),
                               [12.0, 24.0])


def test_sweep_adds_payloads_to_the_arm_payload_as_simulate_does():
    """Regression: sweep used to replace arm.payload by `payloads`."""
    arm = mc.ArmParams(payload=0.2)
    res = batch.sweep(arm=arm, payloads=[0.5], t_final=1.0, progress=False)
    single = mc.simulate(arm=arm, payload=0.5, t_final=1.0, engine="fast")
    assert res.scenario(0).arm.payload == pytest.approx(0.7)
    np.testing.assert_array_equal(states(single), res.x[0])
    # and differs from a run carrying only 0.5 kg
    only = mc.simulate(payload=0.5, t_final=1.0, engine="fast")
    assert np.max(np.abs(states(only) - res.x[0])) > 1e-6


def test_routh_verdict_is_exact_marginal_not_stable():
    """Regression: (3, 0.1, 0.3) has kd kp = ki exactly: marginal."""
    assert 3.0 * 0.1 > 0.3  # what the float verdict saw
    assert not stability_map.routh_stable(3.0, 0.1, 0.3)
    from manipctl.design.routh import routh_array
    assert routh_array([1.0, 3.0, 0.1, 0.3]).classification == "marginal"
    np.testing.assert_array_equal(
        stability_map.routh_stable(12.0, [21.0, 1.0, 1.0], [10.0, 12.0, 13.0]),
        [True, False, False])
    smap = stability_map.stability_map(kd=3.0, kp_range=(0.1, 0.2),
                               ki_range=(0.3, 0.9), n=2, t_final=2.0,
                               progress=False)
    assert smap.routh_stable.tolist() == [[False, True], [False, False]]


def test_sweep_any_registered_law_by_its_gain_names():
    res = batch.sweep("pid-gravity", gains={"ki": [2.0, 8.0]},
                      disturbances=(0.5, -0.3), t_final=1.0, progress=False)
    assert set(res.gains) == {"kp", "kd", "ki"}
    assert res.table()[0]["kp"] == 100.0
    for i, ki in enumerate((2.0, 8.0)):
        single = mc.simulate("pid-gravity", {"ki": ki},
                             disturbance=(0.5, -0.3), t_final=1.0,
                             engine="fast")
        np.testing.assert_array_equal(states(single), res.x[i])
        np.testing.assert_array_equal(single.u, res.u[i])
    with pytest.raises(ValueError, match="unknown gain"):
        batch.sweep("pid-gravity", gains={"lam": [1.0]}, t_final=0.1,
                    progress=False)


@pytest.mark.slow   # compiled in memory on every run: no disk cache for it
def test_sweep_an_unregistered_user_law():
    @mc.control_law(name="sweep-user-pd", gains={"kp": 80.0, "kd": 18.0})
    def user_pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)

    res = batch.sweep(user_pd, gains={"kp": [60.0, 90.0]}, t_final=0.5,
                      progress=False)
    assert res.law_name == "sweep-user-pd" and res.law is user_pd
    one = mc.simulate(user_pd, {"kp": 90.0}, t_final=0.5, engine="fast")
    np.testing.assert_array_equal(states(one), res.x[1])
    # the sweep's runs and the single run share one compiled loop (a bare
    # constant argument inside the sweep was a literal type: a second one)
    from manipctl.sim.fast import _codegen
    if fast.HAVE_NUMBA:
        assert len(_codegen.kernels(user_pd)._run.signatures) == 1
    assert res.scenario(1).gains == {"kp": 90.0, "kd": 18.0}


@pytest.mark.parametrize("kw", [
    # continuous: a run diverges (state bound), one finishes
    dict(gains={"kd": 1.0, "kp": [1.0, 21.0], "ki": 20.0}, t_final=30.0,
         state_bound=50.0),
    # the zero-order-hold loop (law (c) with eps = 0 is sampled): the same
    dict(controller="discontinuous", gains={"eps": 0.0},
         disturbances=[(400.0, 400.0), (1.0, 0.5)], state_bound=3.0,
         t_final=1.5),
], ids=["continuous", "sampled"])
@pytest.mark.filterwarnings("ignore:.*no longer guarantees")  # the 400 N m run
def test_sweep_metrics_are_the_single_runs(kw):
    """The sweep's metrics (numpy, per chunk, in batch) are a single run's
    (grid.records.member_record, both manipctl.sim.metrics) on the same
    run's columns: a diverged run's event column included, as its
    SimulationResult has it, and its last-window error NaN."""
    from manipctl.grid.records import member_record
    kw = dict(kw)
    law = kw.pop("controller", "inverse-dynamics")
    gains = kw.pop("gains", None)
    dists = kw.pop("disturbances", None)
    res = batch.sweep(law, gains, disturbances=dists, progress=False, **kw)
    assert res.diverged.tolist() == [True, False]
    for i in range(2):
        one = mc.simulate(law, {k: v[i] for k, v in res.gains.items()},
                          disturbance=res.disturbance[i], engine="fast",
                          **kw)
        m = one.t.size
        rec = member_record(one.t, one.q, one.qd, one.u,
                            one.controller_states, one.diverged, 2.0)
        # max, the last column: the same floats
        np.testing.assert_array_equal(res.final_error[i], rec["final_error"])
        np.testing.assert_array_equal(res.peak_abs_u[i], rec["peak_abs_u"])
        np.testing.assert_array_equal(res.max_abs_error_last[i],
                                      rec["max_abs_error_last"])
        # a sum of m squares in another order: m eps relative at most
        np.testing.assert_allclose(res.rms_error[i], rec["rms_error"],
                                   rtol=m * np.finfo(float).eps, atol=0)
    # without the trajectories: the same metrics, chunk by chunk
    lean = batch.sweep(law, gains, disturbances=dists, progress=False,
                       keep_trajectories=False, chunk_size=1, **kw)
    assert lean.x is None and lean.u is None
    for name in ("final_error", "max_abs_error_last", "rms_error",
                 "peak_abs_u", "x_event", "u_event"):
        np.testing.assert_array_equal(getattr(lean, name), getattr(res, name))

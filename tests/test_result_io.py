"""SimulationResult.save / load_result round-trip a run exactly, with provenance."""

import json

import numpy as np
import pytest

import manipctl as mc


@pytest.mark.parametrize("law, gains", [("lyapunov", None),
                                        ("discontinuous", None),
                                        ("pd-gravity", {"kp": 50.0})])
def test_save_load_round_trip(tmp_path, law, gains):
    res = mc.simulate(law, gains, disturbance=(0.4, -0.2), t_final=0.5,
                      payload=0.1)
    path = res.save(tmp_path / "run")
    assert path.endswith("run.npz")
    back = mc.load_result(path)
    for name in ("t", "q", "dq", "qd", "dqd", "u", "controller_states",
                 "disturbance"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name))
    np.testing.assert_array_equal(back.response.outputs, res.response.outputs)
    np.testing.assert_array_equal(back.response.states, res.response.states)
    assert back.response.output_labels == res.response.output_labels
    for name in ("controller", "gains", "controller_state_names", "diverged",
                 "diverged_time", "nfev", "engine", "message"):
        assert getattr(back, name) == getattr(res, name)
    assert back.record == json.loads(json.dumps(res.record))
    assert back.summary() == res.summary()
    assert not list(tmp_path.glob(".tmp-*"))


def test_record_carries_the_full_scenario():
    res = mc.simulate("inverse-dynamics", {"kp": 30.0}, disturbance=(1.0, 0.5),
                      t_final=0.2, payload=0.3, initial_state=(0.1, 0, 0, 0))
    sc = res.record["scenario"]
    assert sc["controller"] == "inverse-dynamics"
    assert sc["gains"] == {"kd": 12.0, "kp": 30.0, "ki": 10.0}
    assert sc["arm"]["payload"] == 0.3 and sc["model"]["payload"] == 0.0
    assert sc["disturbance"] == [1.0, 0.5]
    assert sc["initial_state"] == [0.1, 0.0, 0.0, 0.0]
    assert sc["reference"]["type"] == "Sinusoid"
    assert sc["engine"] == "block" and sc["rtol"] == 1e-8
    prov = res.record["provenance"]
    assert prov["manipctl"] == mc.__version__
    assert prov["packages"]["control"] and prov["packages"]["numpy"]
    json.dumps(res.record)  # JSON-ready


def test_load_refuses_other_files(tmp_path):
    bad = tmp_path / "x.npz"
    np.savez(bad, a=np.zeros(3))
    with pytest.raises(ValueError, match="not a saved manipctl result"):
        mc.load_result(bad)
    with pytest.raises(ValueError, match="not a saved manipctl result"):
        mc.load_result(tmp_path / "missing.npz")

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
    for name in ("law_name", "gains", "controller_state_names", "diverged",
                 "diverged_time", "nfev", "engine", "message"):
        assert getattr(back, name) == getattr(res, name)
    assert back.record == json.loads(json.dumps(res.record))
    assert back.summary() == res.summary()
    assert not list(tmp_path.glob(".tmp-*"))


def test_record_carries_the_full_scenario():
    res = mc.simulate("inverse-dynamics", {"kp": 30.0}, disturbance=(1.0, 0.5),
                      t_final=0.2, payload=0.3, initial_state=(0.1, 0, 0, 0))
    sc = res.record["scenario"]
    assert sc["law"] == "inverse-dynamics"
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


# -- a result saved under a name loads back under it (issue 21) ---------------

@pytest.fixture(scope="module")
def small_run():
    return mc.simulate("lyapunov", disturbance=(0.4, -0.2), t_final=0.05)


@pytest.mark.parametrize("name, written", [
    ("run.res", "run.res"),          # was run.res.npz, then "no such file"
    ("run.npz", "run.npz"),
    ("run", "run.npz"),              # no suffix: .npz, by both save and load
    ("a.b/run", "a.b/run.npz"),      # the suffix is the file's, not the folder's
])
def test_saved_under_a_name_loads_under_it(tmp_path, small_run, name, written):
    (tmp_path / "a.b").mkdir()
    path = tmp_path / name
    assert small_run.save(path) == str(tmp_path / written)
    files = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")
                   if p.is_file())
    assert files == [written]
    back = mc.load_result(path)
    np.testing.assert_array_equal(back.q, small_run.q)


def test_cli_save_writes_the_name_given(tmp_path, capsys):
    from manipctl.cli import main
    for name, written in (("one.npz", "one.npz"), ("two", "two.npz")):
        status = main(["simulate", "--t-final", "0.05", "--save",
                       str(tmp_path / name)])
        out = capsys.readouterr().out
        assert status == 0 and f"wrote {tmp_path / written}" in out
        assert mc.load_result(tmp_path / name).t[-1] == pytest.approx(0.05)


# -- a damaged file is one ValueError naming it (issue 22, class 6) -----------

def _entries(run, tmp_path):
    """The saved file's entries as arrays (to rebuild damaged variants)."""
    path = run.save(tmp_path / "good.npz")
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def _write(path, entries):
    np.savez(path, **entries)
    return path


def _load_or_value_error(path):
    """load_result's only outcomes: a result, or a ValueError naming `path`."""
    try:
        return mc.load_result(path)
    except ValueError as exc:
        text = str(exc)
        assert text.startswith(f"{path} is not a saved manipctl result: "), text
        assert "\n" not in text and len(text) < len(str(path)) + 300, text
        return None


def test_damage_that_escaped_as_other_exceptions(tmp_path, small_run):
    # each of these raised KeyError, EOFError, RecursionError, ...
    good = _entries(small_run, tmp_path)
    meta = json.loads(str(good["meta"]))
    cases = {
        "empty file": b"",
        "text": b"not a result\n",
        "pickle": b"\x80\x04\x95\x00",
    }
    for what, content in cases.items():
        p = tmp_path / f"{what}.npz"
        p.write_bytes(content)
        assert _load_or_value_error(p) is None, what
    variants = {
        "no meta": {k: v for k, v in good.items() if k != "meta"},
        "no t": {k: v for k, v in good.items() if k != "t"},
        "meta a number": dict(good, meta=np.array(3.0)),
        "meta not JSON": dict(good, meta=np.array("{")),
        "meta nested 100000 deep": dict(good, meta=np.array("[" * 100000 + "]" * 100000)),
        "meta a list": dict(good, meta=np.array("[]")),
        "field missing": dict(good, meta=np.array(json.dumps(
            {k: v for k, v in meta.items() if k != "response"}))),
        "field of wrong type": dict(good, meta=np.array(json.dumps(
            dict(meta, controller_state_names=3)))),
        "labels of wrong type": dict(good, meta=np.array(json.dumps(
            dict(meta, response=dict(meta["response"], state_labels="x"))))),
        "q of ints": dict(good, q=good["q"].astype(np.int64)),
        "q complex": dict(good, q=good["q"].astype(complex)),
        "q of objects": dict(good, q=good["q"].astype(object)),
        "q too short": dict(good, q=good["q"][:, :-1]),
        "t 2-D": dict(good, t=good["t"][None, :]),
        "extra entry": dict(good, extra=np.zeros(2)),
    }
    for what, entries in variants.items():
        p = tmp_path / "variant.npz"
        if what == "q of objects":
            np.savez(p, **entries)   # pickled inside: never unpickled
        else:
            _write(p, entries)
        assert _load_or_value_error(p) is None, what
    assert _load_or_value_error(tmp_path / "missing.npz") is None
    # the untouched entries still load
    assert _load_or_value_error(_write(tmp_path / "same.npz", good)) is not None


from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402


@pytest.fixture(scope="module")
def good_bytes(tmp_path_factory, small_run):
    path = small_run.save(tmp_path_factory.mktemp("good") / "good.npz")
    with open(path, "rb") as fh:
        return fh.read()


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_damage_is_a_value_error(tmp_path, good_bytes, data):
    # random overwrites, truncation, or both, anywhere in the file (the zip
    # directory at the end, the .npy headers, the JSON, the arrays)
    raw = bytearray(good_bytes)
    for _ in range(data.draw(st.integers(0, 4), label="writes")):
        at = data.draw(st.integers(0, len(raw) - 1), label="at")
        raw[at] = data.draw(st.integers(0, 255), label="byte")
    cut = data.draw(st.one_of(st.none(), st.integers(0, len(raw))), label="cut")
    if cut is not None:
        raw = raw[:cut]
    path = tmp_path / "damaged.npz"
    path.write_bytes(bytes(raw))
    back = _load_or_value_error(path)
    if back is not None:
        # accepted: then it is the saved run itself (the zip CRC guards the
        # data, so a damage that loads touched only bytes the reader ignores)
        with np.load(path) as data_:
            assert set(data_.files) >= {"meta", "t", "q"}


_ARRAY_NAMES = ("t", "q", "dq", "qd", "dqd", "u", "controller_states",
                "disturbance", "response_outputs", "response_states",
                "response_inputs")


@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_wrong_entries_are_a_value_error(tmp_path, small_run, data):
    # well-formed archives with entries dropped, of another dtype or shape,
    # or metadata fields removed or replaced
    good = _entries(small_run, tmp_path)
    entries = dict(good)
    meta = json.loads(str(good["meta"]))
    for name in data.draw(st.lists(st.sampled_from(_ARRAY_NAMES), max_size=3,
                                   unique=True), label="arrays"):
        how = data.draw(st.sampled_from(["drop", "dtype", "shape", "empty"]),
                        label=name)
        if how == "drop":
            del entries[name]
        elif how == "dtype":
            entries[name] = entries[name].astype(data.draw(
                st.sampled_from(["f4", "i8", "U3", "?"]), label="dtype"))
        elif how == "shape":
            entries[name] = np.zeros(data.draw(
                st.lists(st.integers(0, 4), max_size=3), label="shape"))
        else:
            entries[name] = np.zeros((0,))
    for key in data.draw(st.lists(st.sampled_from(sorted(meta)), max_size=2,
                                  unique=True), label="fields"):
        value = data.draw(st.one_of(
            st.none(), st.booleans(), st.integers(), st.text(max_size=5),
            st.lists(st.integers(), max_size=2),
            st.dictionaries(st.text(max_size=3), st.integers(), max_size=2)),
            label=key)
        if data.draw(st.booleans(), label="remove"):
            meta.pop(key)
        else:
            meta[key] = value
    entries["meta"] = np.array(json.dumps(meta))
    back = _load_or_value_error(_write(tmp_path / "wrong.npz", entries))
    if back is not None:
        # accepted: every array has the shape of the saved run's
        for name in ("t", "q", "u", "controller_states"):
            assert getattr(back, name).shape == getattr(small_run, name).shape

def test_provenance_names_the_laws_fingerprint(tmp_path, monkeypatch):
    # issue 22: "a result's provenance names the law's hash that produced
    # it", as the sweep's Dataset does; a saved result keeps it
    from manipctl.laws.fingerprint import law_fingerprint
    (tmp_path / "prov_helper_io.py").write_text("FACTOR = 1.0\n")
    (tmp_path / "prov_law_io.py").write_text(
        "import manipctl as mc\nimport prov_helper_io\n\n"
        "@mc.control_law(name='prov-law', gains={'kp': 30.0, 'kd': 8.0})\n"
        "def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):\n"
        "    return arm.gravity(q) + prov_helper_io.FACTOR * ("
        "k.kp * (qd - q) + k.kd * (dqd - dq))\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(__import__("sys").modules, "prov_helper_io",
                        raising=False)
    law = mc.get_law(f"{tmp_path / 'prov_law_io.py'}:law")
    res = mc.simulate(law, t_final=0.1)
    rec = res.record["provenance"]["law"]
    fp = law_fingerprint(law)
    assert rec["name"] == "prov-law" and rec["fingerprint"] == fp.digest
    assert rec["parts"] == fp.parts
    back = mc.load_result(res.save(tmp_path / "run"))
    assert back.record["provenance"]["law"] == json.loads(json.dumps(rec))
    # the helper's value is part of it: a run after the change names another
    __import__("sys").modules["prov_helper_io"].FACTOR = 2.0
    other = mc.simulate(law, t_final=0.1)
    assert other.record["provenance"]["law"]["fingerprint"] != fp.digest
    # a built-in law's results name its fingerprint too
    built_in = mc.simulate("pd-gravity", t_final=0.1)
    assert built_in.record["provenance"]["law"]["fingerprint"] == \
        law_fingerprint(mc.get_law("pd-gravity")).digest


# -- the result field 'controller' is now 'law_name' (issue 23) ---------------

def test_file_saved_with_the_old_field_name_loads(tmp_path, small_run):
    """A file written before the rename (meta key 'controller', no
    'law_name') loads, its law's name in law_name, with the package's
    deprecation warning: the rename breaks no saved result.  Rebuilt from a
    good file with only that key changed."""
    from manipctl.vocabulary import ManipctlDeprecationWarning
    entries = _entries(small_run, tmp_path)
    meta = json.loads(str(entries["meta"]))
    assert meta["law_name"] == "lyapunov"      # what save writes now
    meta["controller"] = meta.pop("law_name")
    entries["meta"] = np.array(json.dumps(meta))
    with pytest.warns(ManipctlDeprecationWarning,
                      match="'controller' is deprecated.*write 'law_name'"):
        back = mc.load_result(_write(tmp_path / "old.npz", entries))
    assert back.law_name == "lyapunov"
    np.testing.assert_array_equal(back.q, small_run.q)
    # neither key: still refused, naming the current one
    del meta["controller"]
    entries["meta"] = np.array(json.dumps(meta))
    with pytest.raises(ValueError, match="'law_name' is missing"):
        mc.load_result(_write(tmp_path / "none.npz", entries))


def test_old_field_name_reads_with_a_deprecation_warning(small_run):
    from manipctl.sim.batch import SweepResult
    from manipctl.vocabulary import ManipctlDeprecationWarning
    with pytest.warns(ManipctlDeprecationWarning,
                      match="SimulationResult.controller .*law_name"):
        assert small_run.controller == small_run.law_name == "lyapunov"
    with pytest.raises(AttributeError):        # read-only
        small_run.controller = "pd-gravity"
    z = np.zeros((1, 2))
    sw = SweepResult(law_name="pd-gravity", gains={"kp": np.ones(1)},
                     disturbance=z, payload=np.zeros(1), t=np.zeros(1),
                     x=None, u=None, x_event=z, u_event=z,
                     status=np.array(["ok"]), diverged=np.zeros(1, bool),
                     diverged_time=np.full(1, np.nan), nfev=np.ones(1, int),
                     final_error=z, max_abs_error_last=z, rms_error=z,
                     peak_abs_u=z)
    with pytest.warns(ManipctlDeprecationWarning,
                      match="SweepResult.controller .*law_name"):
        assert sw.controller == "pd-gravity"

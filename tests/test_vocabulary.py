"""One vocabulary, one TOML schema, --arm on the command line (issues 23, 24).

The vocabulary's one source is :data:`manipctl.vocabulary.VOCABULARY` (and
the schema rows of :data:`manipctl.grid.config.SCHEMA`); the docs page is
generated from it.  These tests hold the faces of the package -- the CLI
help, the CSV header, the Dataset's variables, the result fields, the files
of reproduce and the JSON of tune and margins -- to it.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import os
import re
import warnings

import numpy as np
import pytest

from manipctl import vocabulary as voc
from manipctl.cli import build_parser, main
from manipctl.grid.config import SCHEMA, parse_config, schema_keys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _csv(path):
    lines = [ln for ln in open(path, encoding="utf-8")
             if not ln.startswith("#")]
    header = lines[0].strip().split(",")
    return header, np.loadtxt(lines[1:], delimiter=",", ndmin=2)


def _subparser(name):
    parser = build_parser()
    sub = next(a for a in parser._actions
               if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


# -- the table and its page -----------------------------------------------------

def test_docs_page_is_the_generated_table():
    with open(os.path.join(ROOT, "docs", "guide", "vocabulary.md"),
              encoding="utf-8") as fh:
        page = fh.read()
    assert voc.markdown() in page, (
        "docs/guide/vocabulary.md is out of date: paste the output of "
        "'python -m manipctl.vocabulary'")
    with open(os.path.join(ROOT, "docs", "guide", "index.md"),
              encoding="utf-8") as fh:
        assert "vocabulary" in fh.read()


def test_one_name_per_thing():
    # an old spelling is never also a current name
    olds = voc.old_spellings()
    current = voc.names()
    assert olds, "the table records the renamed spellings"
    assert not set(olds) & current, set(olds) & current


def test_result_field_controller_is_renamed():
    assert "controller" not in voc.names("result")
    # and every config key is a row of the schema
    assert {n for n in voc.names("config")} == {
        f"{t}.{k}" if t else k for t, k in SCHEMA}


@pytest.mark.parametrize("command", ["simulate", "sweep", "reproduce"])
def test_cli_help_uses_only_the_vocabulary(command):
    """Every long option of the command is a name of the table: an option
    row (``--law``) or a schema key (``--t-final`` is ``fixed.t_final``);
    no old spelling appears in the help."""
    p = _subparser(command)
    schema = {k for (_t, k) in SCHEMA}
    options = voc.names("option")
    shown = [o for a in p._actions if a.help != argparse.SUPPRESS
             for o in a.option_strings if o.startswith("--")]
    own = {"--help", "--config", "--no-progress", "--scheduler", "--workers",
           "--connect-timeout", "--out", "--quick", "--pdf", "--jobs",
           "--chunk-size"}   # run controls of the command itself (--help)
    for opt in shown:
        key = opt[2:].replace("-", "_")
        assert (opt in options or key in schema or opt in own), (
            f"{command} {opt}: not in the vocabulary")
    text = p.format_help()
    for old in voc.old_spellings():
        if old.startswith("--"):
            assert re.search(re.escape(old) + r"\b", text) is None, old
    assert "_des" not in text


def test_old_option_spelling_warns_and_means_the_same(tmp_path, capsys):
    new, old = tmp_path / "new.csv", tmp_path / "old.csv"
    assert main(["simulate", "--law", "lyapunov", "--t-final", "0.2",
                 "--csv", str(new)]) == 0
    assert "deprecated" not in capsys.readouterr().err
    assert main(["simulate", "--controller", "lyapunov", "--t-final", "0.2",
                 "--csv", str(old)]) == 0
    err = capsys.readouterr().err
    assert "--controller is deprecated" in err and "--law" in err
    h1, d1 = _csv(new)
    h2, d2 = _csv(old)
    assert h1 == h2 and np.array_equal(d1, d2)


def test_deprecated_warns_with_the_package_category():
    with pytest.warns(voc.ManipctlDeprecationWarning, match="write --law"):
        voc.deprecated("--controller", "--law")


# -- the CSV header, the result fields, the Dataset ----------------------------

def test_csv_header_uses_only_the_vocabulary(tmp_path):
    """The 3-joint header: t, then q, dq, qd, dqd, u and the law's states,
    every column a flat name of the table -- and qd/dqd hold the reference."""
    out = tmp_path / "run.csv"
    assert main(["simulate", "--law", "lyapunov", "--arm", "planar:3",
                 "--t-final", "0.3", "--csv", str(out)]) == 0
    header, data = _csv(out)
    pattern = voc.flat_name_pattern("csv")
    assert header[0] == "t"
    for col in header[1:]:
        assert pattern.fullmatch(col), col
    n = 3
    assert header[1:1 + 5 * n] == [f"{s}{i}" for s in
                                   ("q", "dq", "qd", "dqd", "u")
                                   for i in range(1, n + 1)]
    # the reference columns against the paper's reference itself
    import manipctl as mc
    ref = mc.model.reference.paper_reference(n)
    t = data[:, 0]
    qd, dqd = header.index("qd1"), header.index("dqd1")
    expect = np.array([ref.evaluate(ti)[0] for ti in t])
    expect_d = np.array([ref.evaluate(ti)[1] for ti in t])
    np.testing.assert_allclose(data[:, qd:qd + n], expect, atol=1e-9)
    np.testing.assert_allclose(data[:, dqd:dqd + n], expect_d, atol=1e-9)


def test_result_fields_use_only_the_vocabulary():
    from manipctl.sim.batch import SweepResult
    from manipctl.sim.result import SimulationResult
    names = voc.names()
    for cls in (SimulationResult, SweepResult):
        for f in dataclasses.fields(cls):
            if f.name.startswith("_"):
                continue
            assert f.name in names, f"{cls.__name__}.{f.name}"


def test_dataset_variables_use_only_the_vocabulary():
    from manipctl.grid import dataset
    names = voc.names()
    for key, dims in dataset.VARIABLES.items():
        assert key in names, key
        for d in dims:
            assert d in names, d
    for key in dataset._UNITS:
        assert key in names, key


# -- the output files: reproduce's tables, the JSON of tune and margins -------

def _names_the_law_law(keys, where):
    """`keys` (a header, a row's keys) hold no old spelling of the table and
    name the law ``law``."""
    keys = list(keys)
    old = sorted(set(keys) & set(voc.old_spellings()))
    assert not old, f"{where}: old spellings {old}"
    assert "law" in keys, f"{where}: no column 'law' in {keys}"


def test_reproduce_table_columns_use_the_vocabulary():
    """The columns metrics.csv, linear-checks.csv and stability.csv are
    written with (the writers take their header from these tuples), and the
    Routh rows as the run computes them."""
    from manipctl.reproduce import analysis, report
    _names_the_law_law([n for n, _ in report.TABLE_COLUMNS], "metrics.csv")
    _names_the_law_law(report._CHECK_COLUMNS, "linear-checks.csv")
    _names_the_law_law(report._STABILITY_COLUMNS, "stability.csv")
    rows = analysis.stability_verdicts()
    assert [r["law"] for r in rows] == ["inverse-dynamics", "lyapunov",
                                        "discontinuous"]
    for row in rows:
        _names_the_law_law(row, f"stability row {row['law']}")


@pytest.mark.slow
def test_reproduce_output_files_use_the_vocabulary(tmp_path, capsys):
    """The files themselves, of the smallest reproduce there is: --links 3
    --quick on the block engine (about 10 s).  The 2-link run's files are
    checked the same way on tests/test_reproduce.py's shared run."""
    import manipctl as mc
    out = tmp_path / "out"
    assert main(["reproduce", "--links", "3", "--quick", "--engine", "block",
                 "--jobs", "1", "--no-progress", "--out", str(out)]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[1].split()[:2] == ["law", "scenario"], printed[:2]
    lines = [ln for ln in open(out / "metrics.csv", encoding="utf-8")
             if not ln.startswith("#")]
    header = lines[0].strip().split(",")
    _names_the_law_law(header, "metrics.csv")
    doc = json.loads((out / "results.json").read_text(encoding="utf-8"))
    assert [r["law"] for r in doc["metrics"]] == [
        c for c in mc.CONTROLLERS for _ in range(3)]
    for row in doc["metrics"]:
        _names_the_law_law(row, "results.json metrics")
    for key, rec in doc["runs"].items():   # each run's scenario record
        _names_the_law_law(rec, f"results.json runs/{key}")
        assert rec["law"] == key.rsplit("-", 1)[0]


def test_tune_and_margins_json_use_the_vocabulary(tmp_path):
    """The JSON of margins, the margin map and a saved tuning result name
    the law ``law``; a tuning file saved with the old key ``controller``
    still reads, with the package's deprecation warning, to the same
    result."""
    import manipctl as mc
    from manipctl.design.tune import load_tune
    m = mc.margins("inverse-dynamics").to_dict()
    _names_the_law_law(m, "margins --json")
    assert m["law"] == "inverse-dynamics"
    mm = mc.margin_map("lyapunov", times=[0.0], payloads=[0.0]).to_dict()
    _names_the_law_law(mm, "margins --map --json")
    assert mm["law"] == "lyapunov"
    r = mc.tune("inverse-dynamics", {"kp": [5.0, 200.0]}, t_final=2.0,
                seed=0, maxiter=1, popsize=2, polish=False, progress=False)
    saved = tmp_path / "tuned.json"
    r.save(saved)
    doc = json.loads(saved.read_text(encoding="utf-8"))
    _names_the_law_law(doc["tune"], "tune --save")
    with warnings.catch_warnings():
        warnings.simplefilter("error", voc.ManipctlDeprecationWarning)
        assert load_tune(saved).gains == r.gains
    doc["tune"]["controller"] = doc["tune"].pop("law")
    old = tmp_path / "old.json"
    old.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.warns(voc.ManipctlDeprecationWarning,
                      match="'controller' is deprecated.*write 'law'"):
        back = load_tune(old)
    assert back.law.name == "inverse-dynamics" and back.gains == r.gains
    assert back.to_dict() == load_tune(saved).to_dict()


def test_linear_json_uses_the_vocabulary(capsys):
    """errortf --json and the linearisation checks of compare --json name
    the law ``law`` too."""
    from manipctl.linear import law_linearization_check, linearization_check
    for law in ("inverse-dynamics", "lyapunov"):
        assert main(["errortf", "--law", law, "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        _names_the_law_law(out, f"errortf --law {law} --json")
        assert out["law"] == law
    for check in (linearization_check("inverse-dynamics"),
                  law_linearization_check("inverse-dynamics")):
        d = check.as_dict()
        _names_the_law_law(d, type(check).__name__)
        assert d["law"] == "inverse-dynamics"


# -- one TOML schema ------------------------------------------------------------

def _write(path, text):
    path.write_text(text, encoding="utf-8")
    return str(path)


def test_schema_and_flat_dialect_give_the_same_run(tmp_path, capsys):
    new = _write(tmp_path / "new.toml", f'''
law = "lyapunov"
[fixed]
gains = {{kd = 3.0}}
t_final = 0.4
disturbance = [1.0, 0.5]
arm = {{m = [1.0, 1.5]}}
reference = {{kind = "setpoint", target = [0.3, -0.2]}}
[output]
csv = "{tmp_path / 'new.csv'}"
''')
    old = _write(tmp_path / "old.toml", f'''
controller = "lyapunov"
gains = {{kd = 3.0}}
t-final = 0.4
disturbance = [1.0, 0.5]
arm = {{m = [1.0, 1.5]}}
reference = {{kind = "setpoint", target = [0.3, -0.2]}}
csv = "{tmp_path / 'old.csv'}"
''')
    assert main(["simulate", "--config", new]) == 0
    assert "deprecated" not in capsys.readouterr().err
    assert main(["simulate", "--config", old]) == 0
    err = capsys.readouterr().err
    # the warning names the schema's spelling of each key
    assert "flat simulate dialect is deprecated" in err
    assert "controller -> law" in err and "t-final -> fixed.t_final" in err
    h1, d1 = _csv(tmp_path / "new.csv")
    h2, d2 = _csv(tmp_path / "old.csv")
    assert h1 == h2 and np.array_equal(d1, d2)
    # the file's arm and reference took effect: the set point is reached
    # differently from the paper's default run
    assert np.allclose(d1[0, h1.index("qd1")], 0.3)


def test_schema_settings_without_an_option_reach_the_run(tmp_path, capsys):
    """fixed.disturbance_mode has no simulate option: the file still sets it
    (a run with the acceleration mode differs from the torque mode)."""
    outs = []
    for mode in ("torque", "acceleration"):
        out = tmp_path / f"{mode}.csv"
        cfg = _write(tmp_path / f"{mode}.toml", f'''
law = "inverse-dynamics"
[fixed]
t_final = 0.3
disturbance = [2.0, 1.0]
disturbance_mode = "{mode}"
[output]
csv = "{out}"
''')
        assert main(["simulate", "--config", cfg]) == 0
        outs.append(_csv(out)[1])
    assert not np.allclose(outs[0], outs[1])


def test_command_line_overrides_the_schema_file(tmp_path, capsys):
    cfg = _write(tmp_path / "c.toml", 'law = "lyapunov"\n[fixed]\n'
                 't_final = 5.0\n')
    assert main(["simulate", "--config", cfg, "--t-final", "0.2"]) == 0
    assert "t_final 0.2 s" in capsys.readouterr().out


@pytest.mark.parametrize("text, phrase", [
    ('law = "lyapunov"\n[fixed]\nt-final = 1\n',
     "fixed.t-final: unknown key; allowed: gains, links, arm"),
    ('law = "lyapunov"\n[grid]\nkd = [1.0]\n',
     "grid: unknown key; allowed: law, engine, fixed, output"),
    ('law = "lyapunov"\n[output]\nlast = 2\n',
     "output.last: unknown key; allowed: csv, plot, save"),
    ('law = "lyapunov"\nengine = "warp"\n', "must be one of block, fast, auto"),
    ('law = "lyapunov"\n[fixed]\ngains = {kp = 1}\n', "unknown key"),
    ('controler = "lyapunov"\n', "unknown key 'controler'"),
])
def test_schema_refusals_are_one_line(tmp_path, capsys, text, phrase):
    cfg = _write(tmp_path / "bad.toml", text)
    assert main(["simulate", "--config", cfg]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and phrase in err[0], err


def test_schema_keys_are_one_table():
    # the sweep's tables are derived from the table, and simulate's differ
    # exactly where the table says
    assert schema_keys("", "sweep") == ("law", "engine", "fixed", "grid",
                                        "output", "run")
    assert "grid" not in schema_keys("", "simulate")
    assert "csv" in schema_keys("output", "simulate")
    assert "csv" not in schema_keys("output", "sweep")


# -- --arm and the grid key arm -------------------------------------------------

def test_grid_fixed_arm_name_sets_the_joints():
    cfg = parse_config({"law": "inverse-dynamics",
                        "fixed": {"arm": "planar:3", "t_final": 1.0},
                        "grid": {"kp": [10.0]}})
    assert cfg.links == 3
    kw = cfg.scenario_kwargs(cfg.member_values((0,)))
    assert kw["arm"].n == 3
    # the controller's model of a named arm is that arm (model=None), not
    # the planar arm of as many links (which the grid built before)
    assert kw["model"] is None
    with pytest.raises(ValueError, match="has 3 joints"):
        parse_config({"law": "inverse-dynamics",
                      "fixed": {"arm": "planar:3", "links": 2},
                      "grid": {"kp": [10.0]}})
    with pytest.raises(ValueError, match="fixed.arm: unknown arm"):
        parse_config({"law": "inverse-dynamics", "fixed": {"arm": "nope"},
                      "grid": {"kp": [10.0]}})


def test_simulate_planar3_equals_the_api(tmp_path):
    """--arm planar:3 is mc.arm('planar:3') with its own initial state."""
    import manipctl as mc
    out = tmp_path / "p3.csv"
    assert main(["simulate", "--arm", "planar:3", "--t-final", "0.3",
                 "--csv", str(out)]) == 0
    header, data = _csv(out)
    res = mc.simulate("inverse-dynamics", arm=mc.arm("planar:3"),
                      t_final=0.3, t_eval=data[:, 0])
    np.testing.assert_allclose(data[:, 1:4], res.q.T, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(data[:, header.index("u1"):
                                    header.index("u1") + 3],
                               res.u.T, rtol=1e-8, atol=1e-8)


def _spatial_arm():
    """panda when example-robot-data is installed, else the built-in Puma
    560 (no extra needed): never a skip."""
    if importlib.util.find_spec("example_robot_data") is not None:
        return "panda"
    try:
        from manipctl.model.robots import robots_dir
        robots_dir()
        return "panda"
    except Exception:  # noqa: BLE001 -- the extra is missing
        return "puma560"


def test_simulate_spatial_arm_starts_inside_its_limits(tmp_path, capsys):
    import manipctl as mc
    name = _spatial_arm()
    arm = mc.arm(name)
    out = tmp_path / "s.csv"
    assert main(["simulate", "--arm", name, "--law", "pd-gravity",
                 "--t-final", "0.05", "--csv", str(out)]) == 0
    assert f"{name}, {arm.n} joints" in capsys.readouterr().out
    header, data = _csv(out)
    assert header[1:arm.n + 1] == [f"q{i}" for i in range(1, arm.n + 1)]
    assert f"u{arm.n}" in header and f"u{arm.n + 1}" not in header
    q0 = data[0, 1:arm.n + 1]
    lo, hi = (np.asarray(v) for v in arm.position_limits)
    assert np.all(q0 >= lo) and np.all(q0 <= hi), (q0, lo, hi)
    # the arm's own default state, not zeros (the old CLI passed zeros)
    from manipctl.model.limits import rest_state
    np.testing.assert_allclose(q0, np.asarray(rest_state(arm))[:arm.n],
                               atol=1e-9)


def _three_joint_urdf(path):
    """A 3-joint chain (z axes, links 0.4 m apart along x): a second 3-joint
    arm besides planar:3, written here so the test needs no extra."""
    links = "".join(
        f'<link name="{n}"><inertial><origin xyz="0.2 0 0"/><mass '
        f'value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" '
        'izz="0.02"/></inertial></link>' for n in ("base", "a", "b", "c"))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="{p}"/><child '
        f'link="{c}"/><origin xyz="{0 if i == 1 else 0.4} 0 0"/>'
        '<axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="100" '
        'velocity="10"/></joint>'
        for i, (p, c) in enumerate((("base", "a"), ("a", "b"), ("b", "c")), 1))
    path.write_text(f'<robot name="three">{links}{joints}</robot>',
                    encoding="utf-8")
    return str(path)


def test_grid_arm_list_checks_one_joint_count(tmp_path):
    urdf = _three_joint_urdf(tmp_path / "three.urdf")
    cfg = parse_config({"law": "inverse-dynamics",
                        "grid": {"arm": ["planar:3", "three.urdf"],
                                 "kp": [21.0]}}, base=str(tmp_path))
    assert cfg.links == 3 and cfg.grid["arm"] == ("planar:3", urdf)
    with pytest.raises(ValueError, match="grid.arm: the arms of one grid "
                       "have one joint count"):
        parse_config({"law": "inverse-dynamics",
                      "grid": {"arm": ["planar:2", "planar:3"]}})
    with pytest.raises(ValueError, match="fixed.arm: is also a grid key"):
        parse_config({"law": "inverse-dynamics",
                      "fixed": {"arm": "planar:3"},
                      "grid": {"arm": ["planar:3"]}})
    with pytest.raises(ValueError, match="grid.arm: unknown key"):
        parse_config({"law": "inverse-dynamics",
                      "grid": {"arm": ["planar:3"]}}, command="tune")


def test_sweep_over_arms_matches_simulate(tmp_path):
    """A grid over two 3-joint arms: every member equals its own simulate
    run on that arm (same engine: the same computation), and the Dataset's
    arm coordinate names them."""
    pytest.importorskip("distributed")   # the sweep's own extra
    import manipctl as mc
    from distributed import Client, LocalCluster
    from manipctl.grid.run import run_grid
    urdf = _three_joint_urdf(tmp_path / "three.urdf")
    cfg = parse_config({"law": "inverse-dynamics", "engine": "block",
                        "fixed": {"t_final": 0.5},
                        "grid": {"arm": ["planar:3", urdf],
                                 "kp": [21.0, 30.0]}})
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as lc, Client(lc) as client:
        ds = run_grid(cfg, client=client, chunk_size=2)
    assert list(ds["arm"].values) == ["planar:3", urdf]
    assert set(ds["status"].values.ravel()) == {"ok"}
    for i, spec in enumerate(("planar:3", urdf)):
        for j, kp in enumerate((21.0, 30.0)):
            res = mc.simulate("inverse-dynamics", {"kp": kp},
                              arm=mc.arm(spec), t_final=0.5)
            np.testing.assert_allclose(
                ds["max_abs_error_last"].values[i, j],
                res.summary()["max_abs_error_last"], rtol=1e-9, atol=1e-12)
    # the two arms are different plants: their results differ
    assert not np.allclose(ds["peak_abs_u"].values[0],
                           ds["peak_abs_u"].values[1])


def test_reproduce_reads_the_schema(tmp_path, capsys):
    """reproduce --config in the schema: its [fixed] arm reaches --arm (a
    2-joint disturbance for the 6-joint arm is refused before any work, one
    line), its [run] flags are checked as flags."""
    cfg = _write(tmp_path / "r.toml", 'law = ["pid-gravity"]\n[fixed]\n'
                 'arm = "puma560"\ndisturbance = [1, 0.5]\n'
                 '[output]\nout = "o"\n')
    assert main(["reproduce", "--config", cfg]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "takes 6 numbers" in err[0], err
    assert not (tmp_path / "o").exists()
    cfg = _write(tmp_path / "q.toml", '[run]\nquick = "yes"\n')
    assert main(["reproduce", "--config", cfg]) == 2
    assert "is a flag of reproduce" in capsys.readouterr().err
    cfg = _write(tmp_path / "g.toml", '[fixed]\nt_final = 3\n')
    assert main(["reproduce", "--config", cfg]) == 2
    assert "fixed.t_final: unknown key; allowed: links, arm" in \
        capsys.readouterr().err

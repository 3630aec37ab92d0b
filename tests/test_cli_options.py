"""Issue 13 / 12 on the command line: instant --help, engines, output rate,
references, arms, config files, provenance, n-link runs, the region command."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main

HEAVY = ("control", "scipy.signal", "scipy.integrate", "sympy", "numba",
         "matplotlib")


def read_csv(path):
    """Header, data and the '# ' provenance lines of a CSV written by the CLI."""
    with open(path) as fh:
        lines = fh.read().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    rows = list(csv.reader(ln for ln in lines if not ln.startswith("#")))
    return rows[0], np.array(rows[1:], dtype=float), comments


def run_main(argv, capsys):
    status = main(argv)
    out = capsys.readouterr()
    return status, out.out, out.err


# -- instant --help -------------------------------------------------------------

@pytest.mark.parametrize("command", ["", "simulate", "laws", "compare",
                                     "reproduce", "region", "routh", "place"])
def test_help_imports_nothing_heavy(command):
    code = (
        "import sys\n"
        "from manipctl.cli import main\n"
        "try:\n"
        f"    main({[command, '--help'] if command else ['--help']!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print([m for m in {HEAVY!r} if m in sys.modules])\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip().splitlines()[-1] == "[]", p.stdout[-300:]


@pytest.mark.slow
def test_import_manipctl_is_light_and_names_still_work():
    code = ("import sys, manipctl as mc\n"
            f"light = [m for m in {HEAVY!r} if m in sys.modules]\n"
            "law = mc.get_law('lyapunov')\n"
            "print(light, law.has_linear_model, callable(mc.simulate))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["[]", "True", "True"]


def test_reproduce_default_out_agrees():
    import manipctl.cli.reproduce as cli_reproduce
    from manipctl.reproduce.run import DEFAULT_OUT
    assert cli_reproduce.DEFAULT_OUT == DEFAULT_OUT


# -- engines, output rate, provenance ---------------------------------------------

@pytest.mark.parametrize("law", ["lyapunov", "discontinuous"])
def test_fast_engine_csv_equals_block(law, tmp_path, capsys):
    pytest.importorskip("numba")
    paths = {}
    for engine in ("block", "fast"):
        paths[engine] = tmp_path / f"{engine}.csv"
        status, out, err = run_main(
            ["simulate", "--law", law, "--disturbance", "1", "0.5",
             "--t-final", "2", "--engine", engine, "--csv",
             str(paths[engine])], capsys)
        assert status == 0, err
    hb, db, _ = read_csv(paths["block"])
    hf, df, _ = read_csv(paths["fast"])
    assert hb == hf and db.shape == df.shape
    np.testing.assert_allclose(df, db, rtol=0, atol=1e-8)


def _tv_per_second(path):
    header, data, _ = read_csv(path)
    t = data[:, 0]
    u = data[:, [header.index("u1"), header.index("u2")]]
    return np.abs(np.diff(u, axis=0)).sum(axis=0) / (t[-1] - t[0])


def test_sampled_law_csv_shows_the_switching(tmp_path, capsys):
    """At its sample rate (the default) the CSV of the sampled law keeps
    every switch: the total variation of u is ~ kd per sample, thousands of
    N m/s at 1 ms; at 100 Hz (the old default) it is hundreds of times less."""
    fine, coarse = tmp_path / "fine.csv", tmp_path / "coarse.csv"
    base = ["simulate", "--law", "discontinuous", "--disturbance", "1",
            "0.5", "--t-final", "2", "--engine", "block"]
    assert run_main(base + ["--csv", str(fine)], capsys)[0] == 0
    assert run_main(base + ["--output-rate", "100", "--csv", str(coarse)],
                    capsys)[0] == 0
    header, data, _ = read_csv(fine)
    assert data.shape[0] == 2 * 1000 + 1
    assert np.allclose(np.diff(data[:, 0]), 1e-3)
    tv_fine, tv_coarse = _tv_per_second(fine), _tv_per_second(coarse)
    assert tv_fine.max() > 1000.0, tv_fine
    assert tv_fine.max() > 10 * tv_coarse.max(), (tv_fine, tv_coarse)
    # a continuous law keeps the 100 Hz default
    cont = tmp_path / "c.csv"
    assert run_main(["simulate", "--t-final", "1", "--csv", str(cont)],
                    capsys)[0] == 0
    assert read_csv(cont)[1].shape[0] == 101


def test_csv_provenance_lines(tmp_path, capsys):
    out = tmp_path / "p.csv"
    status, _, err = run_main(["simulate", "--law", "lyapunov",
                               "--t-final", "1", "--gains", "kd=3",
                               "--payload", "0.1", "--csv", str(out)], capsys)
    assert status == 0, err
    header, data, comments = read_csv(out)
    assert comments[0].startswith("# manipctl ") and "numpy" in comments[0]
    assert any(c.startswith("# commit: ") for c in comments)
    command = next(c for c in comments if c.startswith("# command: "))
    assert "--gains" in json.loads(command[len("# command: "):])
    scen = json.loads(next(c for c in comments if c.startswith(
        "# scenario: "))[len("# scenario: "):])
    assert scen["gains"]["kd"] == 3.0 and scen["arm"]["payload"] == 0.1
    assert scen["rtol"] == 1e-8 and scen["engine"] == "block"
    assert header[0] == "t" and data.shape == (101, len(header))


def test_save_round_trip(tmp_path, capsys):
    path = tmp_path / "run.npz"
    status, out, err = run_main(["simulate", "--law", "lyapunov",
                                 "--t-final", "1", "--disturbance", "1", "0.5",
                                 "--save", str(path)], capsys)
    assert status == 0, err
    back = mc.load_result(path)
    res = mc.simulate("lyapunov", disturbance=(1, 0.5), t_final=1.0)
    np.testing.assert_array_equal(back.t, res.t)
    np.testing.assert_allclose(back.q, res.q, rtol=0, atol=1e-12)
    assert back.record["scenario"]["disturbance"] == [1.0, 0.5]


def test_tolerances_reference_and_arm_reach_the_run(tmp_path, capsys):
    out = tmp_path / "r.csv"
    status, _, err = run_main(
        ["simulate", "--law", "pd-gravity", "--t-final", "1",
         "--rtol", "1e-6", "--atol", "1e-9", "--reference",
         "setpoint:target=0.3/-0.2", "--arm", "m2=1.5,g=9.8", "--csv",
         str(out)], capsys)
    assert status == 0, err
    header, data, comments = read_csv(out)
    scen = json.loads(next(c for c in comments if c.startswith(
        "# scenario: "))[len("# scenario: "):])
    assert scen["rtol"] == 1e-6 and scen["atol"] == 1e-9
    assert scen["arm"]["m2"] == 1.5 and scen["arm"]["g"] == 9.8
    assert np.allclose(data[:, header.index("qd1")], 0.3)
    assert np.allclose(data[:, header.index("qd2")], -0.2)
    res = mc.simulate("pd-gravity", t_final=1.0, rtol=1e-6, atol=1e-9,
                      reference=mc.SetPoint(target=(0.3, -0.2)),
                      arm=mc.ArmParams(m2=1.5, g=9.8))
    np.testing.assert_allclose(data[:, 1], res.q[0], rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("text, cls, attrs", [
    ("sinusoid:amplitude=0.2/0.4,omega=2", "Sinusoid",
     {"amplitude": (0.2, 0.4), "omega": (2.0, 2.0)}),
    ("quintic:start=0/0,end=1/0.5,duration=3", "QuinticMove",
     {"end": (1.0, 0.5), "duration": 3.0}),
    ("paper", "Sinusoid", {"amplitude": (0.5, 0.5)}),
])
def test_reference_kinds(text, cls, attrs):
    from manipctl.cli.options import parse_reference
    from manipctl.model.spec import build_reference
    ref = build_reference(*parse_reference(text, 2), 2)
    assert type(ref).__name__ == cls
    for k, v in attrs.items():
        got = getattr(ref, k)
        assert np.allclose(got, v), (k, got)


# -- config files -------------------------------------------------------------------

def test_config_file_and_command_line_override(tmp_path, capsys):
    cfg = tmp_path / "run.toml"
    cfg.write_text('controller = "lyapunov"\nt-final = 1\n'
                   'disturbance = [1, 0.5]\n[gains]\nkd = 3\n')
    out = tmp_path / "c.csv"
    status, stdout, err = run_main(["simulate", "--config", str(cfg),
                                    "--gains", "kd=4", "--csv", str(out)],
                                   capsys)
    assert status == 0, err
    assert "law lyapunov" in stdout and "kd=4" in stdout
    scen = json.loads(next(c for c in read_csv(out)[2] if c.startswith(
        "# scenario: "))[len("# scenario: "):])
    assert scen["t_final"] == 1.0 and scen["disturbance"] == [1.0, 0.5]
    assert scen["gains"]["kd"] == 4.0


@pytest.mark.parametrize("text, phrase", [
    ("t-final = [1\n", "not valid TOML"),
    ("colour = 'red'\n", "unknown key 'colour'"),
    ("[fixed]\nt_final = 'soon'\n", "fixed.t_final: must be a number"),
    # a table of another command's schema: named, not read as the flat
    # dialect (which reported "unknown key 'law'" while listing law)
    ("law = 'lyapunov'\n[run]\njobs = 1\n",
     "run: unknown key; allowed: law, engine, fixed, output"),
    ("[fixed]\nt_final = 0.1\n[tune]\nbudget = 3\n", "tune: unknown key"),
    ("law = 'lyapunov'\nengine = 'warp'\n",
     "engine: must be one of block, fast, auto"),
])
def test_bad_config_one_line_exit_2(text, phrase, tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    status, _, err = run_main(["simulate", "--config", str(cfg)], capsys)
    assert status == 2
    assert len(err.strip().splitlines()) == 1 and phrase in err, err


def test_config_engine_auto_as_the_option(tmp_path, capsys):
    # engine = "auto" in a simulate file is --engine auto (it was refused
    # as "must be block or fast"): the same choice, said on stderr
    cfg = tmp_path / "auto.toml"
    cfg.write_text('law = "lyapunov"\nengine = "auto"\n[fixed]\nt_final = 0.1\n')
    status, stdout, err = run_main(["simulate", "--config", str(cfg)], capsys)
    assert status == 0, err
    res = mc.simulate("lyapunov", t_final=0.1, engine="auto")
    assert f"manipctl: engine auto -> {res.engine}: {res.engine_reason}" in err
    assert f"engine {res.engine}" in stdout


def test_missing_config_file(tmp_path, capsys):
    status, _, err = run_main(["simulate", "--config",
                               str(tmp_path / "none.toml")], capsys)
    assert status == 2 and "no such file" in err


@pytest.mark.parametrize("args, phrase", [
    (["--rtol", "abc"], "--rtol must be a number"),
    (["--rtol", "2"], "rtol must be below 1"),
    (["--output-rate", "0"], "output rate must be positive"),
    (["--output-rate", "x"], "--output-rate must be a number"),
    (["--reference", "spiral"], "unknown kind 'spiral'"),
    (["--reference", "sinusoid:radius=1"], "unknown parameter 'radius'"),
    (["--reference", "setpoint:target=1/2/3"], "takes 2 numbers"),
    (["--arm", "colour=1"], "unknown parameter 'colour'"),
    (["--arm", "m3=1"], "links 1 to 2"),
    (["--arm", "m1=-1"], "must be"),
    (["--links", "0"], "--links must be an integer"),
    (["--links", "3", "--disturbance", "1", "2"],
     "--disturbance takes 3 numbers"),
    (["--links", "3", "--initial-state", "0", "0", "0", "0"],
     "--initial-state takes 6 numbers"),
    (["--disturbance", "1", "2", "3"], "--disturbance takes 2 numbers"),
    (["--save", "run.txt"], "extension must be one of .npz"),
])
def test_bad_options_one_line_exit_2(args, phrase, capsys):
    status, _, err = run_main(["simulate", "--t-final", "0.1"] + args, capsys)
    assert status == 2, err
    assert len(err.strip().splitlines()) == 1 and phrase in err, err


# -- n links --------------------------------------------------------------------

def test_three_link_csv(tmp_path, capsys):
    out = tmp_path / "n3.csv"
    status, stdout, err = run_main(
        ["simulate", "--links", "3", "--law", "lyapunov",
         "--disturbance", "1", "0.5", "0.2", "--initial-state", "0.1", "0",
         "0", "0", "0", "0", "--t-final", "1", "--csv", str(out)], capsys)
    assert status == 0, err
    header, data, _ = read_csv(out)
    assert header == ["t", "q1", "q2", "q3", "dq1", "dq2", "dq3", "qd1",
                      "qd2", "qd3", "dqd1", "dqd2", "dqd3", "u1", "u2", "u3", "dhat1", "dhat2",
                      "dhat3"]
    assert data[0, 1] == pytest.approx(0.1)
    res = mc.simulate("lyapunov", arm=mc.planar_arm(3),
                      disturbance=(1, 0.5, 0.2),
                      initial_state=(0.1, 0, 0, 0, 0, 0), t_final=1.0)
    np.testing.assert_allclose(data[:, 3], res.q[2], rtol=1e-8, atol=1e-9)
    # the reference is eq. 22 extended: q_d,3 = 0.5 sin(t + pi)
    np.testing.assert_allclose(data[:, 9], 0.5 * np.sin(data[:, 0] + np.pi),
                               atol=1e-9)


# -- figures -----------------------------------------------------------------------

def test_plot_is_pyplot_managed_with_symbols():
    import matplotlib.pyplot as plt
    res = mc.simulate("discontinuous", t_final=0.5)
    fig = res.plot()
    try:
        assert plt.fignum_exists(fig.number)
        title = fig._suptitle.get_text()
        assert "λ = 2" in title and "ε = 0" in title
        assert "lam" not in title and "eps" not in title
    finally:
        plt.close(fig)


def test_chattering_detection():
    from manipctl.plots import is_chattering
    t = np.arange(0, 1, 1e-3)
    assert is_chattering(t, np.sin(t) + 2 * (np.arange(t.size) % 2))
    assert not is_chattering(t, np.sin(5 * t))


@pytest.mark.slow
def test_region_command(tmp_path, capsys):
    out = tmp_path / "region.png"
    status, stdout, err = run_main(["region", "--range", "kp=0:40,ki=0:600",
                                    "--out", str(out)], capsys)
    assert status == 0, err
    assert out.read_bytes()[:4] == b"\x89PNG"
    status, _, err = run_main(["region", "--range", "kp=5:1", "--out",
                               str(out)], capsys)
    assert status == 2 and "LO < HI" in err


def test_reproduce_config_file_can_ask_for_pdfs(tmp_path):
    # a flag of the command line is a key of the file too (here --pdf)
    from manipctl.cli import build_parser
    from manipctl.cli.options import apply_config

    cfg = tmp_path / "r.toml"
    cfg.write_text("pdf = true\nquick = true\n", encoding="utf-8")
    args = build_parser().parse_args(["reproduce", "--config", str(cfg)])
    assert args.pdf is False
    apply_config(args, "reproduce", {})
    assert args.pdf is True and args.quick is True
    plain = build_parser().parse_args(["reproduce"])
    assert apply_config(plain, "reproduce", {}).pdf is False


@pytest.mark.parametrize("text", ['pdf = "yes"', "pdf = 1", "quick = 0"])
def test_reproduce_config_flag_must_be_true_or_false(tmp_path, text):
    from manipctl.cli import build_parser
    from manipctl.cli.options import apply_config

    cfg = tmp_path / "r.toml"
    cfg.write_text(text + "\n", encoding="utf-8")
    args = build_parser().parse_args(["reproduce", "--config", str(cfg)])
    with pytest.raises(ValueError, match="is a flag of reproduce: true or false"):
        apply_config(args, "reproduce", {})


def _option_help(command, option):
    from manipctl.cli import build_parser
    sub = build_parser()._subparsers._group_actions[0].choices[command]
    action = next(a for a in sub._actions if option in a.option_strings)
    return " ".join(action.help.split())


def test_config_help_describes_the_schema_not_the_old_dialect(tmp_path,
                                                              capsys):
    # `simulate --help` said "keys as the long options", the flat dialect
    # that now warns as deprecated; it names the schema's tables
    text = _option_help("simulate", "--config")
    assert "[fixed]" in text and "long options" not in text
    # and a file written as the help says runs without a deprecation warning
    cfg = tmp_path / "run.toml"
    cfg.write_text('law = "lyapunov"\n[fixed]\nt_final = 0.05\n'
                   'gains = {kd = 3}\n')
    assert main(["simulate", "--config", str(cfg)]) == 0
    out, err = capsys.readouterr()
    assert "kd=3" in out and "warning" not in err


def test_tune_out_help_names_what_the_file_holds():
    # the help said "(controller and a [gains] table)"; TuneResult.to_toml
    # writes law = ... and a [fixed.gains] table
    from manipctl.design.tune import TuneResult
    text = _option_help("tune", "--out")
    assert "law and a [fixed.gains] table" in text
    from types import SimpleNamespace
    from manipctl import _toml
    from manipctl.laws import get_law
    fake = SimpleNamespace(aggregate="max", scenarios=[None],
                           law=get_law("lyapunov"), gains={"kd": 3.0})
    data = _toml.loads(TuneResult.to_toml(fake))
    assert data == {"law": "lyapunov", "fixed": {"gains": {"kd": 3.0}}}


def test_commit_is_found_in_a_worktree_too(tmp_path, capsys, monkeypatch):
    # `.git` is a file in a git worktree or submodule: the provenance said
    # "commit: None" there.  Held against git itself on the same tree.
    import os
    import shutil
    from manipctl import provenance as pv
    here = os.path.dirname(os.path.dirname(os.path.abspath(pv.__file__)))
    if not os.path.exists(os.path.join(here, ".git")) or not shutil.which("git"):
        pytest.skip("the package is not in a git checkout here")
    head = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"],
                          capture_output=True, text=True).stdout.strip()
    pv._commit.cache_clear()
    try:
        assert pv._commit().split("+")[0] == head
    finally:
        pv._commit.cache_clear()
    # and without a checkout the CSV says so in words, not "None"
    monkeypatch.setattr(pv, "_commit", lambda: None)
    out = tmp_path / "p.csv"
    assert run_main(["simulate", "--t-final", "0.05", "--csv", str(out)],
                    capsys)[0] == 0
    comments = read_csv(out)[2]
    assert "# commit: unknown (not a git checkout)" in comments

"""`manipctl simulate` end to end, in a subprocess as a user runs it."""

import csv
import subprocess
import sys

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "manipctl", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


@pytest.mark.slow
def test_simulate_csv_and_plot(tmp_path):
    out_csv, out_png = tmp_path / "run.csv", tmp_path / "run.png"
    p = run_cli("simulate", "--law", "lyapunov", "--disturbance", "1",
                "0.5", "--t-final", "3", "--payload", "0.2",
                "--csv", str(out_csv), "--plot", str(out_png))
    assert p.returncode == 0, p.stderr
    assert "max |error| over the last 2 s" in p.stdout
    assert "peak |u|" in p.stdout
    with open(out_csv) as fh:
        rows = [r for r in csv.reader(fh) if not r[0].startswith("#")]
    assert rows[0] == ["t", "q1", "q2", "dq1", "dq2", "qd1", "qd2",
                       "dqd1", "dqd2", "u1", "u2", "dhat1", "dhat2"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (3 * 100 + 1, 13)
    # the CSV holds the API's numbers for the same scenario
    res = mc.simulate("lyapunov", disturbance=(1, 0.5), t_final=3.0,
                      payload=0.2)
    np.testing.assert_allclose(data[:, 1], res.q[0], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(data[:, 11], res.dhat[0], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(data[:, 9], res.u[0], rtol=1e-8, atol=1e-10)
    assert out_png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.slow
def test_simulate_row_count_non_integer_horizon(tmp_path):
    out = tmp_path / "a.csv"
    p = run_cli("simulate", "--t-final", "0.255", "--csv", str(out))
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in out.read_text().splitlines()
             if not ln.startswith("#")]
    assert lines[0].endswith("z1,z2")
    assert len(lines) == 1 + 26 + 1  # header, t = 0..0.25 step 0.01, final
    assert float(lines[-1].split(",")[0]) == pytest.approx(0.255)


@pytest.mark.slow
def test_simulate_discontinuous_warns_on_large_d():
    p = run_cli("simulate", "--law", "discontinuous", "--gains",
                "eps=0.05", "--disturbance", "3", "0", "--t-final", "0.2")
    assert p.returncode == 0
    assert "warning" in p.stderr and "kd" in p.stderr


@pytest.mark.parametrize("args, phrase", [
    (["--law", "pid"], "invalid choice"),
    (["--gains", "kd=abc"], "must be a number"),
    (["--gains", "kx=1"], "unknown gain"),
    (["--gains", "kd"], "name=value"),
    (["--gains", "kd=1,kd=2"], "twice"),
    (["--gains", "kd=-1"], "must be positive"),
    (["--gains", "kd=nan"], "finite"),
    (["--disturbance", "1"], "--disturbance takes 2 numbers"),
    (["--disturbance", "1", "inf"], "finite"),
    (["--t-final", "0"], "t_final must be positive"),
    (["--t-final", "-3"], "t_final must be positive"),
    (["--initial-state", "0", "0", "0", "x"], "must be a number"),
    (["--payload", "-1"], "non-negative"),
    (["--sample-time", "0"], "sample_time must be positive"),
    (["--csv", "/nonexistent-dir/x.csv"], "does not exist"),
    (["--plot", "out.txt"], "extension"),
    (["--gains", "__import__('os').system('echo pwned')"], "name=value"),
])
def test_simulate_bad_input(args, phrase, capsys):
    # in-process (same main() as the console script), for speed
    argv = ["simulate", *args] if "--t-final" in args else \
        ["simulate", "--t-final", "0.1", *args]
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert phrase in lines[0]
    assert "Traceback" not in err and "pwned" not in out


def test_bad_input_in_subprocess_has_no_traceback():
    p = run_cli("simulate", "--gains", "kd=abc")
    assert p.returncode == 2
    assert p.stderr.strip() == "manipctl: error: gain kd must be a number, got 'abc'"


def test_no_command_is_usage_error():
    p = run_cli()
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1


def test_internal_error_is_one_line_not_a_traceback(capsys, monkeypatch):
    import manipctl.cli.simulate as cs

    def broken(args):
        raise ZeroDivisionError("division by zero")
    monkeypatch.setattr(cs, "run", broken)
    status = main(["simulate"])
    err = capsys.readouterr().err
    assert status == 1
    assert err.strip() == ("manipctl: internal error (ZeroDivisionError): "
                           "division by zero; please report it")


def test_negative_numbers_in_scientific_notation(capsys):
    status = main(["simulate", "--disturbance", "-1e-3", "0",
                   "--initial-state", "-1e-3", "0", "0", "0", "--t-final",
                   "0.05"])
    out = capsys.readouterr().out
    assert status == 0
    assert "disturbance -0.001 0 N m" in out


def test_divergence_message_points_at_routh(capsys):
    status = main(["simulate", "--gains", "kd=1,kp=1,ki=5", "--t-final", "60"])
    out = capsys.readouterr().out
    assert status == 1
    assert "DIVERGED" in out and "Routh" in out and "unstable" in out


# -- a user law that raises or exits is the user's error (issues 21, 22) ------

_LAWS = '''
import sys
import manipctl as mc

@mc.control_law(name="breaks-later", gains={"kp": 10.0})
def breaks_later(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    if t > 0.05:
        raise ZeroDivisionError("my bug")
    return k.kp * (qd - q)

@mc.control_law(name="wrong-call", gains={"kp": 10.0})
def wrong_call(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return arm.gravity(q, q, q)

@mc.control_law(name="exits", gains={"kp": 10.0})
def exits(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    sys.exit(3)

@mc.control_law(name="exits-in-check", gains={"kp": 10.0})
def exits_in_check(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return k.kp * (qd - q)

@exits_in_check.scenario_check
def _(scenario):
    sys.exit(0)

@mc.control_law(name="check-breaks", gains={"kp": 10.0})
def check_breaks(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return k.kp * (qd - q)

@check_breaks.scenario_check
def broken_check(scenario):
    raise RuntimeError("my check broke")
'''


#: The line of _LAWS that raises in the scenario check.
_CHECK_LINE = _LAWS.splitlines().index('    raise RuntimeError("my check broke")') + 1


@pytest.fixture
def law_file(tmp_path):
    path = tmp_path / "userlaws.py"
    path.write_text(_LAWS)
    return path


@pytest.mark.parametrize("name, phrase", [
    ("breaks_later", "law 'breaks-later' raised ZeroDivisionError: my bug at t = 0.05"),
    ("wrong_call", "law 'wrong-call' raised TypeError"),
    ("exits", "law 'exits' called sys.exit(3) at t = 0 s"),
    ("exits_in_check", "user code called sys.exit(0)"),
    # outside the law's torque: the file and line are named
    ("check_breaks", f"userlaws.py, line {_CHECK_LINE}, in broken_check "
                     "raised RuntimeError: my check broke"),
])
def test_a_user_law_that_fails_is_a_user_error(law_file, name, phrase, capsys):
    # was "internal error ... please report it" (exit 1), and sys.exit(0)
    # made simulate exit 0 with no output
    status = main(["simulate", "--law", f"{law_file}:{name}",
                   "--t-final", "0.2"])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1 and phrase in lines[0], err
    assert "internal error" not in err and "Traceback" not in err


def test_a_law_file_that_exits_on_import_is_refused(tmp_path, capsys):
    path = tmp_path / "quits.py"
    path.write_text("import sys\nsys.exit(0)\n")
    status = main(["simulate", "--law", f"{path}:law"])
    err = capsys.readouterr().err
    assert status == 2
    assert "quits.py failed to run: SystemExit: 0" in err
    assert len(err.strip().splitlines()) == 1


def test_api_names_the_law_and_the_time(law_file):
    from manipctl.errors import LawError
    law = mc.get_law(f"{law_file}:breaks_later")
    with pytest.raises(LawError) as info:
        mc.simulate(law, t_final=0.2)
    err = info.value
    assert isinstance(err, ValueError)        # the documented bad-input type
    assert err.law == "breaks-later"
    # the first evaluation past t = 0.05 s raised: within one solver step
    assert 0.05 < err.time < 0.2
    assert isinstance(err.__cause__, ZeroDivisionError)


@pytest.mark.slow
def test_a_law_that_raises_in_the_fast_engine_is_named(law_file, tmp_path,
                                                       monkeypatch, capsys,
                                                       seed_loop):
    # compiled code keeps no Python frames: the error was "internal error
    # (ZeroDivisionError): my bug; please report it"; the block engine now
    # tells that (and when) the law raised
    pytest.importorskip("numba")
    # a private cache: the law compiles in this test (the integrator, law
    # independent, is there already, compiled once per session)
    monkeypatch.setenv("MANIPCTL_CACHE_DIR", str(seed_loop(tmp_path / "cache")))
    status = main(["simulate", "--law", f"{law_file}:breaks_later",
                   "--engine", "fast", "--t-final", "0.2"])
    err = capsys.readouterr().err
    assert status == 2, err
    assert ("manipctl: error: law 'breaks-later' raised ZeroDivisionError: "
            "my bug at t = 0.05") in err
    assert "internal error" not in err

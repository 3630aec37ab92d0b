"""`manipctl errortf` and `manipctl compare`."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from manipctl.cli import main


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "manipctl", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=300)


def run_main(capsys, *args):
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


def test_help_lists_both_commands():
    p = run_cli("--help")
    assert p.returncode == 0
    assert "errortf" in p.stdout and "compare" in p.stdout


def test_errortf_json_paper_gains(capsys):
    status, out, err = run_main(capsys, "errortf", "--kd", "12", "--kp", "21",
                                "--ki", "10", "--json")
    assert status == 0, err
    data = json.loads(out)
    poles = sorted(complex(*p).real for p in data["poles"])
    assert np.allclose(poles, [-10, -1, -1], atol=10 * math.sqrt(2.2e-16))
    assert all(abs(p[1]) < 1e-7 for p in data["poles"])
    assert data["final_value"] == 0.0 and data["final_value_valid"] is True
    assert data["step_info"]["PeakTime"] == pytest.approx(10 / 9, abs=1e-3)


@pytest.mark.parametrize("gains", [("1", "1", "2"), ("1", "1", "1"),
                                   ("0", "5", "1")])
def test_errortf_json_unstable(capsys, gains):
    kd, kp, ki = gains
    status, out, err = run_main(capsys, "errortf", "--kd", kd, "--kp", kp,
                                "--ki", ki, "--json")
    assert status == 0, err
    data = json.loads(out)
    assert data["final_value"] is None
    assert data["final_value_valid"] is False
    assert "closed right half-plane" in data["final_value_reason"]


def test_errortf_text(capsys):
    status, out, _ = run_main(capsys, "errortf")
    assert status == 0
    for word in ("poles:", "zeta", "peak", "final value (eq. 7): 0",
                 "valid"):
        assert word in out
    status, out, _ = run_main(capsys, "errortf", "--ki", "0")
    assert status == 0
    # ki = 0: the pole at 0 cancels the zero of eq. 6, so the error settles
    # at delta/kp (= 1/21 for kp = 21) while the integrator state ramps
    assert "e(inf) = delta/kp" in out and "grows without bound" in out


def test_errortf_ki_zero_final_value_is_delta_over_kp(capsys):
    status, out, err = run_main(capsys, "errortf", "--kd", "12", "--kp", "21",
                                "--ki", "0", "--json")
    assert status == 0, err
    data = json.loads(out)
    # s E(s) = delta / (s^2 + 12 s + 21), Hurwitz: e(inf) = 1/21 per unit delta
    assert data["final_value"] == pytest.approx(1 / 21, rel=1e-12)
    assert data["final_value_valid"] is True


@pytest.mark.parametrize("args", [
    ("errortf", "--kd", "-1"), ("errortf", "--ki", "nan"),
    ("errortf", "--kp", "inf"), ("errortf", "--kd", "abc"),
    ("errortf", "--ki", "-0.5", "--json"),
    ("compare", "--gains", "kd=-1"), ("compare", "--gains", "kd=nan"),
    ("compare", "--gains", "ki=inf"), ("compare", "--gains", "lam=1"),
    ("compare", "--law", "lyapunov", "--gains", "kp=1"),
    ("compare", "--disturbance", "x", "1"),
    ("compare", "--disturbance", "1", "nan"),
    ("compare", "--delta", "1", "inf"),
    ("compare", "--law", "discontinuous"),
    ("compare", "--plot", "out.txt"),
])
def test_bad_input_exit_2_one_line(capsys, args):
    status, out, err = run_main(capsys, *args)
    assert status == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("manipctl")
    assert "Traceback" not in err


@pytest.mark.slow
def test_bad_input_in_a_subprocess():
    p = run_cli("errortf", "--kd", "-3")
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1


def test_compare_inverse_dynamics_json(capsys):
    status, out, err = run_main(capsys, "compare", "--json")
    assert status == 0, err
    data = json.loads(out)
    ra = data["residual_amplitude"]
    assert len(ra["predicted"]) == len(ra["simulated"]) == 2
    pred, sim = np.array(ra["predicted"]), np.array(ra["simulated"])
    assert np.all(sim > 0)
    assert np.max(np.abs(pred - sim) / sim) < 0.01
    assert data["exactness"]["max_abs_difference"] < 1e-7
    assert data["linearization"]["passed"] is True


@pytest.mark.slow
def test_compare_lyapunov_text_and_plot(tmp_path):
    png = tmp_path / "cmp.png"
    p = run_cli("compare", "--law", "lyapunov", "--disturbance", "0.5",
                "-0.2", "--gains", "kd=3,ki=1.5", "--plot", str(png))
    assert p.returncode == 0, p.stderr
    assert "frozen model" in p.stdout and "d_hat(30 s)" in p.stdout
    assert "match" in p.stdout
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_compare_lyapunov_json(capsys):
    status, out, err = run_main(capsys, "compare", "--law", "lyapunov",
                                "--json")
    assert status == 0, err
    data = json.loads(out)
    ly = data["lyapunov"]
    assert ly["relative_error_difference"] < 0.01
    assert max(ly["paper_reference"]["dhat_error"]) < 1e-3
    assert "residual_amplitude" not in data


@pytest.mark.slow
def test_compare_zero_disturbance_json_is_valid(capsys):
    status, out, err = run_main(capsys, "compare", "--disturbance", "0", "0",
                                "--json")
    assert status == 0, err
    ra = json.loads(out)["residual_amplitude"]
    assert max(ra["simulated"]) < 1e-9 and max(ra["predicted"]) == 0.0
    assert ra["relative_difference"] == [None, None]


def _numbers(x, prefix=""):
    """Every number of a JSON document, by path."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _numbers(v, f"{prefix}/{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{prefix}/{i}")
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        yield prefix, float(x)


@pytest.mark.slow
@pytest.mark.timeout(1200)
@pytest.mark.parametrize("controller", ["inverse-dynamics", "lyapunov"])
def test_compare_engine_fast_runs_the_checks_on_it(controller, capsys):
    pytest.importorskip("numba")
    docs = {}
    for engine in ("block", "fast"):
        status, out, err = run_main(capsys, "compare", "--law",
                                    controller, "--engine", engine, "--json")
        assert status == 0, err
        assert "block engine only" not in err and "ignored" not in err
        docs[engine] = json.loads(out)
    block, fast = dict(_numbers(docs["block"])), dict(_numbers(docs["fast"]))
    assert block.keys() == fast.keys() and len(block) > 5
    for key, v in block.items():
        assert abs(fast[key] - v) <= 1e-8 * max(1.0, abs(v)), key


@pytest.mark.parametrize("argv", [("place", "--poles", "-1", "-2", "-3"),
                                  ("routh", "--law", "inverse-dynamics")])
def test_law_model_commands_work_in_a_fresh_process(argv):
    """A fresh process has not imported the analysis layer that declares the
    paper laws' linear models: the command must import it itself."""
    p = run_cli(*argv)
    assert p.returncode == 0, p.stderr
    if argv[0] == "place":
        # (s + 1)(s + 2)(s + 3) = s^3 + 6 s^2 + 11 s + 6
        assert [ln.split() for ln in p.stdout.splitlines()[:3]] == \
            [["kd", "=", "6"], ["kp", "=", "11"], ["ki", "=", "6"]]
    else:
        assert "stable" in p.stdout


# -- a new user's first hour (session 10) -----------------------------------

@pytest.mark.parametrize("args", [
    ("errortf", "--gains", "kd=3"),
    ("errortf", "--law", "lyapunov"),
])
def test_errortf_names_the_law_not_a_controller(capsys, args):
    # the vocabulary's one name for the thing --law selects is "law"
    status, out, err = run_main(capsys, *args)
    assert status == 0, err
    first = out.splitlines()[0]
    assert first.startswith(f"law {get_law_name(args)}  gains "), first
    assert "controller" not in out


def get_law_name(args):
    return args[args.index("--law") + 1] if "--law" in args else "inverse-dynamics"


def test_errortf_unstable_gains_say_it_once(capsys):
    # kd*kp = 1 < ki = 5: the text says the final value is not defined and
    # why; the API's warning repeated that same reason on stderr
    status, out, err = run_main(capsys, "errortf", "--kd", "1", "--kp", "1",
                                "--ki", "5")
    assert status == 0
    assert "final value (eq. 7): not defined  [invalid:" in out
    assert err == ""


def test_errortf_prints_eq6_as_a_polynomial(capsys):
    # unit coefficients are not written "1 s^2", a zero term is left out
    _, out, _ = run_main(capsys, "errortf", "--kd", "1", "--kp", "1",
                         "--ki", "5")
    assert out.splitlines()[0] == "eq. 6: E(s)/Delta(s) = s / (s^3 + s^2 + s + 5)"
    _, out, _ = run_main(capsys, "errortf", "--ki", "0")
    assert out.splitlines()[0] == "eq. 6: E(s)/Delta(s) = s / (s^3 + 12 s^2 + 21 s)"

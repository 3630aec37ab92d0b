"""`manipctl laws`, and a law of the user's own run from the command line.

A test writes the issue's contract example (PID plus gravity compensation,
one integral state ``z`` per joint) into a temporary ``.py`` file and runs it
with ``--controller FILE.py:NAME`` and as ``package.module:NAME``; the CSV
must hold the states ``z1, z2`` and the numbers of an independent
integration of the same closed loop.
"""

import csv
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import manipctl as mc
from manipctl.cli import main
from manipctl.cli.args import law_engines, numba_available, parse_laws

CONTRACT_LAW = textwrap.dedent('''
    import manipctl as mc

    @mc.control_law(name="pid-gravity-user",
                    gains={"kp": 100.0, "kd": 20.0, "ki": 5.0}, states=("z",))
    def pid_gravity(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) + k.ki * xc

    @pid_gravity.rate
    def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return qd - q
''')

HEADER = ["t", "q1", "q2", "dq1", "dq2", "qd1", "qd2", "dqd1", "dqd2", "u1",
          "u2", "z1", "z2"]


def run_cli(*args, cwd=None, env=None):
    return subprocess.run([sys.executable, "-m", "manipctl", *args],
                          capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=300)


def _reference_run(t_final, gains):
    """The contract law's closed loop, integrated here without the package's
    engines: the arm's dynamics from ArmParams, eq. 22 by hand."""
    arm = mc.ArmParams()
    kp, kd, ki = gains["kp"], gains["kd"], gains["ki"]

    def ref(t):
        return (0.5 * np.array([np.sin(t), np.cos(t)]),
                0.5 * np.array([np.cos(t), -np.sin(t)]))

    def f(t, x):
        q, dq, z = x[:2], x[2:4], x[4:]
        qd, dqd = ref(t)
        tau = arm.gravity(q) + kp * (qd - q) + kd * (dqd - dq) + ki * z
        ddq = np.linalg.solve(arm.mass(q),
                              tau - arm.coriolis(q, dq) @ dq - arm.gravity(q))
        return np.concatenate([dq, ddq, qd - q])

    t = np.linspace(0, t_final, int(round(t_final * 100)) + 1)
    sol = solve_ivp(f, (0, t_final), np.zeros(6), t_eval=t, rtol=1e-10,
                    atol=1e-12)
    return sol.t, sol.y


def _read_csv(path):
    with open(path) as fh:
        rows = [r for r in csv.reader(fh) if not r[0].startswith("#")]
    return rows[0], np.array(rows[1:], dtype=float)


def _check_reference_references():
    # the independent run assumes eq. 22 is 0.5 (sin t, cos t)
    qd, dqd, _ = mc.paper_reference().sample(np.array([0.0, 1.0]))
    np.testing.assert_allclose(qd[:, 1], [0.5 * np.sin(1), 0.5 * np.cos(1)])


@pytest.fixture()
def law_file(tmp_path):
    path = tmp_path / "mylaw.py"
    path.write_text(CONTRACT_LAW)
    return path


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["block", "fast"])
def test_law_in_a_file_runs_from_the_cli(law_file, tmp_path, engine):
    spec = f"{law_file}:pid_gravity"
    # the fast engine runs user laws (issue 11): only a missing numba is a
    # reason to skip; any failure of the engine on this law is a failure
    if engine == "fast" and not numba_available():
        pytest.skip("numba not installed")
    _check_reference_references()
    out = tmp_path / "run.csv"
    p = run_cli("simulate", "--law", spec, "--t-final", "2",
                "--gains", "kp=80", "--engine", engine, "--csv", str(out))
    assert p.returncode == 0, p.stderr
    assert "law pid-gravity-user  gains kp=80, kd=20, ki=5" in p.stdout
    assert "final z:" in p.stdout
    header, data = _read_csv(out)
    assert header == HEADER
    t, y = _reference_run(2.0, {"kp": 80.0, "kd": 20.0, "ki": 5.0})
    np.testing.assert_allclose(data[:, 0], t, atol=1e-12)
    # q and z against the independent integration (CSV holds 10 digits)
    np.testing.assert_allclose(data[:, 1:3], y[:2].T, rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(data[:, 11:13], y[4:].T, rtol=1e-6, atol=1e-7)
    # u is the law's torque on the recorded state
    arm = mc.ArmParams()
    for row in data[::50]:
        q, dq, qd, dqd = row[1:3], row[3:5], row[5:7], row[7:9]
        z = row[11:13]
        np.testing.assert_allclose(
            dqd, 0.5 * np.array([np.cos(row[0]), -np.sin(row[0])]),
            rtol=1e-9, atol=1e-10)
        u = arm.gravity(q) + 80 * (qd - q) + 20 * (dqd - dq) + 5 * z
        np.testing.assert_allclose(row[9:11], u, rtol=1e-7, atol=1e-7)


@pytest.mark.slow
def test_law_in_a_package_module_runs_from_the_cli(tmp_path):
    pkg = tmp_path / "site" / "coursework"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "laws.py").write_text(CONTRACT_LAW)
    out = tmp_path / "run.csv"
    import os
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(tmp_path / "site")] + [p for p in sys.path if p]))
    p = run_cli("simulate", "--law", "coursework.laws:pid_gravity",
                "--t-final", "0.5", "--csv", str(out), env=env,
                cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    header, data = _read_csv(out)
    assert header == HEADER and data.shape == (51, 13)
    t, y = _reference_run(0.5, {"kp": 100.0, "kd": 20.0, "ki": 5.0})
    np.testing.assert_allclose(data[:, 11:13], y[4:].T, rtol=1e-6, atol=1e-8)


BAD_SPECS = [
    ("missing file", "{tmp}/nothere.py:law", "no file"),
    ("missing name", "{file}:nothing", "'nothing'"),
    ("not a law", "{file}:np", "not a law"),
    ("file that raises", "{raises}:law", "failed to run"),
    ("module that does not import", "no_such_pkg_xyz.mod:law",
     "cannot import"),
    ("no name after the colon", "{file}:", "expected a law name"),
    ("unknown name", "pid", "invalid choice"),
]


@pytest.mark.parametrize("what, spec, phrase", BAD_SPECS,
                         ids=[b[0] for b in BAD_SPECS])
def test_bad_controller_spec_is_one_line(what, spec, phrase, tmp_path,
                                         law_file, capsys):
    (tmp_path / "boom.py").write_text("raise RuntimeError('boom')\n")
    law_file.write_text(CONTRACT_LAW + "\nimport numpy as np\n")
    spec = spec.format(tmp=tmp_path, file=law_file,
                       raises=tmp_path / "boom.py")
    status = main(["simulate", "--law", spec, "--t-final", "0.05"])
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert phrase in lines[0]
    assert "Traceback" not in err


def test_unknown_gain_names_the_laws_gains(law_file, capsys):
    status = main(["simulate", "--law", f"{law_file}:pid_gravity",
                   "--gains", "lam=1", "--t-final", "0.05"])
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert err == ("manipctl: error: unknown gain 'lam' for pid-gravity-user; "
                   "allowed: kp, kd, ki")


def test_gain_refused_by_the_law(capsys):
    # the law's own validation: slotine-li's gamma must be positive
    status = main(["simulate", "--law", "slotine-li-adaptive",
                   "--gains", "gamma=0", "--t-final", "0.05"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and "gamma" in err[0] \
        and "positive" in err[0]


def test_summary_works_for_a_law_without_states(capsys):
    status = main(["simulate", "--law", "pd-gravity", "--t-final",
                   "0.2"])
    out = capsys.readouterr().out
    assert status == 0
    assert "law pd-gravity  gains kp=100, kd=20" in out
    assert not [line for line in out.splitlines()
                if line.startswith("final ")]


def test_laws_lists_every_law(capsys):
    assert main(["laws"]) == 0
    out = capsys.readouterr().out
    for law in mc.available_laws():
        assert out.count(f"\n{law.name}") + out.startswith(law.name) == 1
        gains = ", ".join(f"{k}={v:g}" + (f" {law.units[k]}" if k in law.units else "")
                          for k, v in law.default_gains.items())
        assert f"gains    {gains or 'none'}" in out
    assert "gains    kd=12 1/s, kp=21 1/s², ki=10 1/s³" in out
    assert "states   z (columns z1,z2)" in out
    assert "states   dhat, ahat (columns dhat1,dhat2,ahat1" in out


def test_laws_json(capsys):
    assert main(["laws", "--json"]) == 0
    infos = json.loads(capsys.readouterr().out)
    laws = mc.available_laws()
    assert [i["name"] for i in infos] == [law.name for law in laws]
    by = {i["name"]: i for i in infos}
    assert by["inverse-dynamics"]["gains"] == {"kd": 12.0, "kp": 21.0,
                                               "ki": 10.0}
    assert by["inverse-dynamics"]["states"] == ["z"]
    assert by["inverse-dynamics"]["linear_model"] is True
    assert by["discontinuous"]["states"] == []
    assert by["discontinuous"]["sampled_by_default"] is True
    assert by["slotine-li-adaptive"]["columns"][-1] == "ahat5"
    assert by["lyapunov"]["units"] == mc.get_law("lyapunov").units
    assert by["lyapunov"]["units"]["kd"] == "N m s/rad"
    for i in infos:
        assert i["engines"][0] == "block"
        assert ("fast" in i["engines"]) == numba_available()


def test_a_hand_written_system_is_block_only():
    import control as ct
    sys_ = ct.nlsys(None, lambda t, x, u, p: u[6:8] * 0.0,
                    inputs=[f"{s}[{i}]" for s in mc.laws.base.SIGNALS
                            for i in range(2)],
                    outputs=["tau[0]", "tau[1]"], name="zero")
    assert law_engines(mc.get_law(sys_)) == ["block"]


def test_parse_laws_comma_and_repeat():
    laws = parse_laws(["lyapunov,pd-gravity", "lyapunov", "discontinuous"])
    assert [law.name for law in laws] == ["lyapunov", "pd-gravity",
                                          "discontinuous"]
    with pytest.raises(ValueError, match="empty entry"):
        parse_laws(["lyapunov,"])
    assert [law.name for law in parse_laws(None, ("inverse-dynamics",))] == \
        ["inverse-dynamics"]


def test_laws_in_help():
    p = run_cli("--help")
    assert p.returncode == 0 and "laws" in p.stdout


@pytest.mark.parametrize("name", [law.name for law in mc.available_laws()])
def test_every_registered_law_runs_from_the_cli(name, tmp_path, capsys):
    law = mc.get_law(name)
    out = tmp_path / "run.csv"
    # 100 rows a second, the API's default grid (a sampled law's CLI
    # default is its sample rate: tests/test_cli_options.py)
    status = main(["simulate", "--law", name, "--t-final", "0.2",
                   "--output-rate", "100", "--csv", str(out)])
    text = capsys.readouterr().out
    assert status == 0
    header, data = _read_csv(out)
    assert header == HEADER[:11] + law.column_names(2)
    assert data.shape == (21, 11 + law.n_states(2))
    res = mc.simulate(name, t_final=0.2)
    np.testing.assert_allclose(data[:, 9:11], res.u.T, rtol=1e-8, atol=1e-9)
    for s in law.states:
        assert f"final {s}: " in text

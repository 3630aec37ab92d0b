"""Issue 15 (reliability, round two): each class of defect, generated.

Every test generates members of its class with hypothesis and checks the
promise of the class; each carries a pytest-timeout bound generous enough
for a loaded 2-core machine, and each example is timed too.
"""

import json
import os
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

import manipctl as mc
from manipctl.cli import main
from manipctl.cli.args import NUMBER_RE, atomic_write, parse_float
from manipctl.design import polyparse, routh as routh_mod


FEW = settings(max_examples=25, deadline=None, derandomize=True,
               suppress_health_check=[HealthCheck.function_scoped_fixture,
                                      HealthCheck.too_slow])


def _cli(argv, capsys):
    # time is bounded by each test's pytest-timeout marker (generous, for a
    # loaded machine), never asserted: speed belongs to the benchmarks
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


# ---------------------------------------------------------------------------
# class 1: bounded symbolic work
# ---------------------------------------------------------------------------
LIMIT_WORDS = ("at most", "limited to", "MAX_")

small_int = st.integers(min_value=-9, max_value=9)
polynomials = st.one_of(
    # s^k + c, up to and beyond the largest degree
    st.tuples(st.integers(1, 90), small_int).map(lambda a: f"s^{a[0]} + {a[1]}"),
    # nested powers that pass the exponent cap
    st.tuples(st.integers(2, 12), st.integers(2, 12)).map(
        lambda a: f"(s^{a[0]} + 1)^{a[1]} + 1"),
    # long coefficient lists
    st.lists(st.integers(-50, 50), min_size=2, max_size=90).map(
        lambda c: " ".join(map(str, [1] + c))),
    # many symbolic coefficients
    st.integers(1, 10).map(lambda k: " ".join(
        ["1"] + [f"k{i}" for i in range(k)])),
    # products of symbolic factors
    st.integers(1, 7).map(lambda k: "".join(f"(s+a{i})" for i in range(k))),
)


@pytest.mark.timeout(900)
@FEW
@given(text=polynomials)
def test_routh_answers_or_refuses_naming_the_limit(text, capsys):
    status, out, err = _cli(["routh", text], capsys)
    assert status in (0, 2)
    if status == 2:
        line = _one_line(err)
        assert any(w in line for w in LIMIT_WORDS) or "zero polynomial" in line, line


@pytest.mark.timeout(300)
@FEW
@given(n=st.integers(66, 5000))
def test_thousands_of_arguments_are_refused_at_once(n, capsys):
    status, out, err = _cli(["routh", *(["1"] * n)], capsys)
    assert status == 2
    assert f"at most {polyparse.MAX_COEFFICIENTS}" in _one_line(err)


def test_degree_after_expansion_is_bounded():
    with pytest.raises(ValueError, match="degree after expansion"):
        mc.parse_polynomial("(s^10)^10 + 1")
    # the largest accepted degree answers, exactly (the marker bounds it)
    r = mc.routh_array("(s+1)^64")
    assert r.classification == "stable" and r.lhp == 64


def test_api_inputs_meet_the_same_limits():
    with pytest.raises(ValueError, match="at most 64"):
        mc.routh_array([1] * 70)
    import sympy
    a = sympy.symbols("a0:8")
    with pytest.raises(ValueError, match="at most 6"):
        mc.routh_array([1, *a])
    with pytest.raises(ValueError, match="MAX_SYMBOLIC_DEGREE"):
        mc.routh_array([1, a[0], 1, 1, 1, 1, 1, 1])


@pytest.mark.timeout(120)
def test_routh_json_is_valid_json_for_huge_entries(capsys):
    # 10**400 is exact (an int); the first column holds numbers beyond a float
    status, out, err = _cli(["routh", "--json", "1", "1e300", "1e-300", "1"],
                            capsys)
    assert status == 0
    data = json.loads(out, parse_constant=lambda c: pytest.fail(c))
    assert "Infinity" not in out and "NaN" not in out
    assert data["classification"] in ("stable", "unstable", "marginal")


# ---------------------------------------------------------------------------
# class 2: a diverged run inside an analysis
# ---------------------------------------------------------------------------
@pytest.mark.timeout(600)
@settings(max_examples=6, deadline=None, derandomize=True)
@given(scale=st.floats(1e4, 1e6), sign=st.sampled_from([1.0, -1.0]))
def test_exactness_check_reports_divergence(scale, sign):
    try:
        mc.exactness_check(delta=(scale, sign * scale))
    except mc.linear.CheckDiverged as exc:
        assert exc.check == "exactness"
        assert 0 <= exc.t_diverged <= 10
        assert exc.routh == "stable"   # the paper's gains: nonlinear cause
        d = exc.as_dict()
        json.dumps(d, allow_nan=False)
        assert d["diverged"] is True
    else:  # a run that stays bounded is a result, also fine
        pass


@pytest.mark.timeout(600)
def test_compare_with_a_diverging_delta_exits_1_and_reports(capsys):
    status, out, err = _cli(["compare", "--delta", "3e4", "-3e4", "--json"],
                            capsys)
    assert status == 1
    data = json.loads(out)
    assert data["exactness"]["diverged"] is True
    assert data["exactness"]["routh"] == "stable"
    assert data["exactness"]["t_diverged"] > 0
    # everything else is still there
    assert "residual_amplitude" in data and "linearization" in data
    assert "broadcast" not in err and "diverged" in _one_line(err)


@pytest.mark.slow
@pytest.mark.timeout(1200)
@settings(max_examples=4, deadline=None, derandomize=True,
          phases=[Phase.explicit, Phase.reuse, Phase.generate])
# |d_2| >= 1e4 N m: joint 2's acceleration D^-1 d reaches the velocity bound
# (1000 rad/s) long before the feedback (peak e' about delta / kd) holds it
@given(scale=st.floats(2e4, 1e5), signs=st.tuples(st.sampled_from([-1, 1]),
                                                   st.sampled_from([-1, 1])))
def test_reproduce_checks_report_divergence_and_keep_the_rest(scale, signs):
    """reproduce's linear checks with a disturbance that makes their runs
    diverge: rows saying so (time, Routh), the other checks, no exception."""
    from manipctl.reproduce import analysis, errata, report
    d = (signs[0] * scale, signs[1] * scale / 2)
    rows = analysis.linear_checks(d)
    names = [r["name"] for r in rows]
    assert names[:3] == ["exactness", "harmonic residual", "frozen model of (b)"]
    # the exactness check does not depend on d: it still compares
    assert not rows[0].get("diverged") and rows[0]["difference"] < 1e-6
    bad = [r for r in rows if r.get("diverged")]
    assert {r["name"] for r in bad} >= {"harmonic residual"}
    for r in bad:
        assert r["t_diverged"] > 0 and r["routh"] == "stable"
        assert r["predicted"] is None and "DIVERGED" in r["agreement"]
    assert all(v is None for v in report.steady_residual(rows).values())
    hr = next(r for r in rows if r["name"] == "harmonic residual")
    assert "diverged at t =" in errata._linear_check_text(hr)
    csv_text = report.checks_csv(rows)
    assert csv_text.count("\n") == len(rows) + 1


# ---------------------------------------------------------------------------
# class 3: writes that can corrupt or escape
# ---------------------------------------------------------------------------
@pytest.mark.timeout(300)
@FEW
@given(kind=st.sampled_from(["empty", "dash", "dir", "dir-slash", "missing",
                             "ext"]))
def test_compare_plot_path_refused_before_any_work(kind, tmp_path_factory,
                                                   capsys):
    folder = tmp_path_factory.mktemp("plot")
    path = {"empty": "", "dash": "-", "dir": str(folder),
            "dir-slash": str(folder) + "/", "missing": str(folder / "no" / "x.png"),
            "ext": str(folder / "x.txt")}[kind]
    status, out, err = _cli(["compare", "--plot", path], capsys)
    assert status == 2
    line = _one_line(err)
    assert repr(path) in line or path in line
    assert "diverged" not in err and out == ""   # refused before the checks ran
    assert os.listdir(folder) == []


class _Interrupt(BaseException):
    pass


@pytest.mark.timeout(120)
@FEW
@given(old=st.binary(max_size=200), new=st.binary(min_size=1, max_size=2000),
       cut=st.integers(0, 2000))
def test_atomic_write_never_leaves_a_truncated_file(old, new, cut,
                                                     tmp_path_factory):
    folder = tmp_path_factory.mktemp("atomic")
    target = folder / "out.bin"
    target.write_bytes(old)

    def write(f):
        f.write(new[:cut])
        if cut < len(new):
            raise _Interrupt   # Ctrl-C in the middle of the write
        f.write(new[cut:])

    try:
        atomic_write(str(target), write, mode="wb")
    except _Interrupt:
        assert target.read_bytes() == old      # the old file, untouched
    else:
        assert target.read_bytes() == new
    assert sorted(os.listdir(folder)) == ["out.bin"]   # no temporary left


@pytest.mark.parametrize("where", ["open", "fdopen", "replace"])
def test_interrupt_at_any_step_of_the_atomic_write_leaves_no_temp(
        where, tmp_path, monkeypatch):
    """Ctrl-C just after the temporary file is created (before its name
    would be returned by mkstemp), after it is opened, or at the rename:
    the target is untouched and no temporary file is left."""
    from manipctl import _io
    target = tmp_path / "out.png"
    target.write_bytes(b"good old file")
    real = {"open": os.open, "fdopen": os.fdopen, "replace": os.replace}

    def interrupted(*args, **kwargs):
        real[where](*args, **kwargs) if where == "open" else None
        raise KeyboardInterrupt

    def by_path():
        with _io.atomic_path(target) as tmp:
            with open(tmp, "wb") as fh:
                fh.write(b"new")

    writers = [lambda: _io.write_text(target, "new")]
    if where != "fdopen":          # atomic_path hands out a name, no fd
        writers.append(by_path)
    for write in writers:
        monkeypatch.setattr(_io.os, where, interrupted)
        try:
            with pytest.raises(KeyboardInterrupt):
                write()
        finally:
            monkeypatch.undo()
    assert target.read_bytes() == b"good old file"
    assert os.listdir(tmp_path) == ["out.png"]


def test_atomic_write_replaces_a_symlink_instead_of_following_it(tmp_path):
    outside = tmp_path / "outside.txt"
    outside.write_text("precious")
    inside = tmp_path / "out"
    inside.mkdir()
    link = inside / "result.csv"
    link.symlink_to(outside)
    atomic_write(str(link), lambda f: f.write("new"))
    assert outside.read_text() == "precious"
    assert not link.is_symlink() and link.read_text() == "new"


def test_to_csv_is_atomic(tmp_path, monkeypatch):
    res = mc.simulate("inverse-dynamics", t_final=0.05)
    target = tmp_path / "run.csv"
    target.write_text("good old run\n")

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savetxt", boom)
    with pytest.raises(KeyboardInterrupt):
        res.to_csv(target)
    assert target.read_text() == "good old run\n"
    assert os.listdir(tmp_path) == ["run.csv"]
    monkeypatch.undo()
    res.to_csv(target)
    assert target.read_text().startswith("t,q1,q2")


@pytest.mark.timeout(300)
@FEW
@given(kind=st.sampled_from(["csv-empty", "csv-dash", "csv-dir", "plot-dir",
                             "plot-slash", "same", "same-save", "save-dir",
                             "plot-ext"]))
def test_simulate_output_paths_refused_before_the_run(kind, tmp_path_factory,
                                                      capsys):
    folder = tmp_path_factory.mktemp("simout")
    f = str(folder / "run")
    argv = {"csv-empty": ["--csv", ""], "csv-dash": ["--csv", "-"],
            "csv-dir": ["--csv", str(folder)],
            "plot-dir": ["--plot", str(folder)],
            "plot-slash": ["--plot", str(folder) + "/"],
            "same": ["--csv", f + ".png", "--plot", f + ".png"],
            "same-save": ["--csv", f + ".npz", "--save", f],
            "save-dir": ["--save", str(folder)],
            "plot-ext": ["--plot", f + ".csv"]}[kind]
    status, out, err = _cli(["simulate", "--t-final", "0.05"] + argv, capsys)
    assert status == 2
    line = _one_line(err)
    named = [a for a in argv if not a.startswith("--")]
    assert any(repr(a) in line for a in named), line
    assert out == ""                 # refused before the simulation ran
    assert os.listdir(folder) == []


def test_simulate_writes_replace_a_symlink_never_follow_it(tmp_path, capsys):
    outside = tmp_path / "outside"
    outside.mkdir()
    for name in ("run.csv", "run.png", "run.npz"):
        (outside / name).write_text("precious")
    here = tmp_path / "here"
    here.mkdir()
    for name in ("run.csv", "run.png", "run.npz"):
        (here / name).symlink_to(outside / name)
    status, out, err = _cli(["simulate", "--t-final", "0.05",
                             "--csv", str(here / "run.csv"),
                             "--plot", str(here / "run.png"),
                             "--save", str(here / "run.npz")], capsys)
    assert status == 0, err
    for name in ("run.csv", "run.png", "run.npz"):
        assert (outside / name).read_text() == "precious"
        assert not (here / name).is_symlink()
    assert (here / "run.csv").read_text().startswith("# manipctl")
    assert (here / "run.png").read_bytes().startswith(b"\x89PNG")
    assert mc.load_result(str(here / "run.npz")).t[-1] == pytest.approx(0.05)
    assert sorted(os.listdir(here)) == ["run.csv", "run.npz", "run.png"]


def test_io_never_writes_through_a_folder_leading_outside(tmp_path):
    from manipctl import _io
    root = tmp_path / "out"
    root.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (root / "figures").symlink_to(elsewhere)
    for write in (lambda p: _io.write_text(p, "x", root=root),
                  lambda p: _io.atomic_write(p, lambda f: f.write(b"x"), "wb",
                                             root=root)):
        with pytest.raises(ValueError, match="leads outside the output folder"):
            write(root / "figures" / "a.png")
    assert os.listdir(elsewhere) == []
    # inside the root (also through the root's own real path) is fine
    _io.write_text(root / "a.txt", "ok", root=root)
    assert (root / "a.txt").read_text() == "ok"
    assert sorted(os.listdir(root)) == ["a.txt", "figures"]


@pytest.mark.timeout(300)
@pytest.mark.parametrize("sub", ["figures", "animations"])
def test_reproduce_refuses_a_subfolder_linking_outside(sub, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (out / sub).symlink_to(elsewhere)
    status, stdout, err = _cli(["reproduce", "--quick", "--no-progress",
                                "--out", str(out)], capsys)
    assert status == 2
    line = _one_line(err)
    assert str(out / sub) in line and "outside the output folder" in line
    assert os.listdir(elsewhere) == [] and os.listdir(out) == [sub]


@pytest.mark.timeout(300)
@FEW
@given(bad=st.sampled_from([
    ["--payload", "1e300"], ["--payload", "-1"], ["--jobs", "2147483647"],
    ["--jobs", "0"], ["--disturbance", "1e300", "0"], ["--links", "0"],
    ["--law", "no-such-law"], ["--engine", "warp"],
    ["--disturbance", "1", "2", "3"]]))
def test_reproduce_refusal_leaves_no_folder(bad, tmp_path_factory, capsys):
    base = tmp_path_factory.mktemp("refused")
    out = base / "a" / "b"
    status, stdout, err = _cli(["reproduce", "--quick", "--no-progress",
                                "--out", str(out)] + bad, capsys)
    assert status == 2
    _one_line(err)
    assert os.listdir(base) == []


def test_reproduce_output_checks_create_nothing(tmp_path):
    from manipctl.reproduce.run import check_output
    out = tmp_path / "new" / "out"
    assert check_output(out) == str(out)
    assert os.listdir(tmp_path) == []
    (tmp_path / "dangling").symlink_to(tmp_path / "nothing")
    with pytest.raises(ValueError, match="symlink to nothing"):
        check_output(tmp_path / "dangling")
    out.mkdir(parents=True)
    (out / "results.json").mkdir()
    with pytest.raises(ValueError, match="is a folder where the run writes"):
        check_output(out, ["results.json"])


# ---------------------------------------------------------------------------
# class 4: silent coercion and raw exceptions in the API
# ---------------------------------------------------------------------------
C2 = np.array([1 + 2j, 0j])
ENTRIES = {
    "simulate disturbance": lambda v: mc.simulate(
        "inverse-dynamics", disturbance=v, t_final=0.01),
    "simulate initial_state": lambda v: mc.simulate(
        "inverse-dynamics", initial_state=np.concatenate([v, v]), t_final=0.01),
    "mass_matrix": lambda v: mc.mass_matrix(None, v),
    "gravity": lambda v: mc.gravity(None, v),
    "predict_residual": lambda v: mc.predict_residual(disturbance=v),
    "exactness_check": lambda v: mc.exactness_check(delta=v, t_final=0.1),
    "lyapunov_tf": lambda v: mc.lyapunov_tf(q_star=v),
    "frequency_response": lambda v: mc.linear.error_frequency_response(omega=v),
    "routh_array": lambda v: mc.routh_array(np.concatenate([[1], v])),
    "Sinusoid": lambda v: mc.Sinusoid(amplitude=v),
    "SetPoint": lambda v: mc.SetPoint(v),
}
complex_pairs = st.tuples(st.floats(-5, 5), st.floats(-5, 5),
                          st.floats(-5, 5)).map(
    lambda a: np.array([a[0] + 1j * a[2], a[1] + 0j]))


@pytest.mark.timeout(300)
@settings(max_examples=30, deadline=None, derandomize=True)
@given(entry=st.sampled_from(sorted(ENTRIES)), value=complex_pairs)
def test_complex_arrays_are_refused_everywhere(entry, value):
    with pytest.raises((TypeError, ValueError)) as info:
        ENTRIES[entry](value)
    assert "complex" in str(info.value) or "real" in str(info.value)


huge = st.integers(min_value=2 ** 1024, max_value=10 ** 600)
SCALARS = {
    "ArmParams": lambda v: mc.ArmParams(m1=v),
    "error_tf": lambda v: mc.error_tf(kd=v),
    "verify_gains": lambda v: mc.verify_gains(v, 1, 1, simulate=False),
    "gains_from_poles": lambda v: mc.gains_from_poles([-v, -1, -2]),
    "poles_from_spec": lambda v: mc.poles_from_spec(zeta=v, wn=1),
    "QuinticMove": lambda v: mc.QuinticMove(duration=v),
    "simulate gain": lambda v: mc.simulate("inverse-dynamics", gains={"kd": v},
                                           t_final=0.01),
    "simulate t_final": lambda v: mc.simulate("inverse-dynamics", t_final=v),
    "mass_matrix": lambda v: mc.mass_matrix(None, [v, 0]),
}


@pytest.mark.timeout(300)
@settings(max_examples=30, deadline=None, derandomize=True)
@given(entry=st.sampled_from(sorted(SCALARS)), value=huge)
def test_huge_ints_are_a_value_error_not_overflow(entry, value):
    with pytest.raises((ValueError, TypeError)):
        SCALARS[entry](value)


int_like = st.one_of(
    st.integers(-2 ** 70, 2 ** 70).map(str),
    st.integers(0, 400).map(lambda k: "9" * k),
    st.from_regex(r"\A[+-]?[0-9]{1,3}(\.[0-9]{0,2})?([eE][0-9])?\Z"),
    st.text(alphabet="0123456789\u0661\uff11_ +-x", min_size=0, max_size=6),
)


@pytest.mark.timeout(300)
@settings(max_examples=200, deadline=None, derandomize=True)
@given(text=int_like, bounds=st.sampled_from([(1, 256), (1, 64), (0, 10_000),
                                              (2, 200)]))
def test_parse_int_answers_in_range_or_names_the_range(text, bounds):
    from manipctl.cli.args import parse_int
    lo, hi = bounds
    try:
        value = parse_int(text, "--n", minimum=lo, maximum=hi)
    except ValueError as exc:
        assert f"--n must be an integer from {lo} to {hi}" in str(exc)
        import re
        t = text.strip()
        assert not (re.fullmatch(r"[+-]?[0-9]+", t, re.ASCII)
                    and lo <= int(t) <= hi)
    else:
        assert isinstance(value, int) and lo <= value <= hi
        assert value == int(text.strip())


@pytest.mark.timeout(600)
@FEW
@given(option=st.sampled_from([("reproduce", "--jobs", 1, 256),
                               ("reproduce", "--links", 1, None),
                               ("region", "--points", 0, None),
                               ("region", "--grid", 2, None)]),
       value=st.one_of(st.integers(2 ** 8 + 1, 2 ** 80),
                       st.integers(-2 ** 80, -1)))
def test_int_options_out_of_range_are_one_line(option, value, tmp_path_factory,
                                               capsys):
    command, name, lo, hi = option
    if lo <= value <= (hi or 10 ** 4):
        value = -value - 1
    out = tmp_path_factory.mktemp("intopt")
    argv = [command, name, str(value)]
    argv += (["--out", str(out / "o")] if command == "reproduce"
             else ["--out", str(out / "o.png")])
    status, stdout, err = _cli(argv, capsys)
    assert status == 2
    line = _one_line(err)
    assert f"{name} must be an integer from {lo} to" in line
    assert "internal error" not in line and os.listdir(out) == []


# ---------------------------------------------------------------------------
# class 5: memory bounds over everything a sweep allocates
# ---------------------------------------------------------------------------
@pytest.mark.timeout(900)
@settings(max_examples=20, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(n_run=st.integers(1000, 5000), points=st.integers(100_000, 400_000),
       executor=st.booleans())
def test_a_sweep_larger_than_memory_is_refused_before_it_allocates(
        n_run, points, executor):
    import tracemalloc
    # what the runs really need: x (4 rows) and u (2 rows) at every output
    # point, kept for every run -- at least 1e8 x 48 bytes, over the 4 GiB
    need = n_run * (points + 1) * 6 * 8
    assert need > 4 * 2 ** 30
    kwargs = {}
    if executor:   # results come back as copies: buffers count too
        from concurrent.futures import ThreadPoolExecutor
        kwargs["executor"] = ThreadPoolExecutor(1)
    tracemalloc.start()
    try:
        with pytest.raises(ValueError) as info:
            mc.sweep("inverse-dynamics", gains={"kp": np.full(n_run, 21.0)},
                     t_final=1.0, t_eval=np.linspace(0.0, 1.0, points),
                     progress=False, **kwargs)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        if executor:
            kwargs["executor"].shutdown()
    line = _one_line(str(info.value))
    assert "GiB of trajectories and buffers" in line
    # the refusal names at least what the trajectories need, and comes
    # before the trajectories are allocated (a few MB of bookkeeping)
    stated = float(line.split(" would allocate ")[1].split(" GiB")[0])
    assert stated >= round(need / 2 ** 30, 1) - 0.05
    assert peak < 64 * 2 ** 20, peak


# ---------------------------------------------------------------------------
# class 6: one number grammar, messages that name the real cause
# ---------------------------------------------------------------------------
number_like = st.one_of(
    st.from_regex(r"\A[+-]?[0-9]{1,4}(\.[0-9]{0,3})?([eE][+-]?[0-9]{1,2})?\Z"),
    st.text(alphabet="0123456789_.eE+-", min_size=1, max_size=8),
    st.text(alphabet="0123456789\u0661\u0662\u0969\uff11\u00b2", min_size=1,
            max_size=4),
    st.sampled_from(["inf", "-inf", "nan", "-nan", "Infinity", "0x10", "1_2",
                     "1 2", "", " "]),
)


def _grammar(text):
    """The reference grammar: ASCII decimal, finite."""
    import re
    t = text.strip()
    if not re.fullmatch(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?",
                        t, re.ASCII):
        return None
    v = float(t)
    return v if np.isfinite(v) else None


@settings(max_examples=300, deadline=None, derandomize=True)
@given(text=number_like)
def test_parse_float_is_the_reference_grammar(text):
    expected = _grammar(text)
    try:
        value = parse_float(text, "x")
    except ValueError as exc:
        assert expected is None, (text, exc)
        if "_" in text.strip() and NUMBER_RE.fullmatch(text.replace("_", "")):
            assert "separators" in str(exc)
    else:
        assert value == expected


@pytest.mark.timeout(600)
@FEW
@given(text=number_like.filter(lambda t: _grammar(t) is None))
def test_every_command_refuses_the_same_bad_numbers(text, capsys):
    # A number the grammar refuses is refused by each command that reads
    # one, with the same reason, and never read as an option.
    bad = "/nonexistent-dir/x.png"
    runs = [
        ["errortf", "--kd", text],
        ["compare", "--disturbance", text, "0", "--plot", bad],
        ["compare", "--gains", f"kd={text}", "--plot", bad],
        ["place", "--poles", "-1", "-2", "-3", "--t-final", text],
    ]
    reasons = set()
    for argv in runs:
        status, out, err = _cli(argv, capsys)
        assert status == 2, argv
        line = _one_line(err)
        assert "expected 2 arguments" not in line and "unrecognized" not in line, line
        assert "must be a number" in line or "must be finite" in line, line
        reasons.add("finite" if "must be finite" in line else "number")
    assert len(reasons) == 1, reasons


@pytest.mark.timeout(120)
def test_negative_non_finite_is_not_an_option(capsys):
    status, out, err = _cli(["compare", "--disturbance", "-inf", "0"], capsys)
    assert status == 2
    assert "-inf" in _one_line(err) and "finite" in err


@pytest.mark.timeout(300)
@settings(max_examples=8, deadline=None, derandomize=True)
@given(q1=st.floats(0.3, 0.99), controller=st.sampled_from(
    ["inverse-dynamics", "lyapunov"]))
@pytest.mark.slow
def test_near_bound_initial_state_is_named_not_model_mismatch(q1, controller):
    bound = 1000.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = mc.simulate(controller, initial_state=(q1 * bound, 0, 0, 0),
                          t_final=2.0)
    if res.diverged:
        assert "near the state bound" in res.message
        assert "mismatch" not in res.message   # the model is exact here

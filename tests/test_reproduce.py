"""Tests of ``manipctl reproduce`` (manipctl.reproduce and manipctl.cli.reproduce).

The expensive part -- one ``reproduce --quick`` run -- is a module fixture
shared by most tests; the second run (``--jobs 2``) checks determinism,
independence of the job count and in-place updates at once.  The full run's
claims are tested on the scenario and analysis functions it calls (the same
code path), not by running the whole command.
"""

import csv
import inspect
import json
import math
import os
import shutil
import tempfile
import sys
import re

import numpy as np
import pytest

import manipctl as mc
import manipctl.cli.reproduce as cli_reproduce
from manipctl.cli import main
from manipctl.reproduce import (analysis, animation, errata, figures,
                                metrics, report, run, scenarios)
from manipctl.reproduce.report import TABLE_COLUMNS, round_value
from manipctl.sim.result import SimulationResult
from manipctl.sim.scenario import output_times

# every test here shares module fixtures that run `reproduce` (a minute or more)
pytestmark = pytest.mark.slow

TABLE_FILES = ("metrics.csv", "linear-checks.csv", "stability.csv",
               "results.json", "results.md", "errata.md", "index.md")


def expected_files(pdf=False):
    """Every file of a run: PNG figures, and PDFs with ``--pdf`` only."""
    files = set(TABLE_FILES)
    for stem, _ in figures.figure_stems():
        files |= {stem + ".png"} | ({stem + ".pdf"} if pdf else set())
    files |= {os.path.join("animations", f"arm-{c}.gif")
              for c in mc.CONTROLLERS}
    return files


#: Files of the output folder that are symlinks to files outside it before
#: the quick run (issue 15, class 3): the run replaces the links, never
#: writes through them.
LINKED = ("results.json", "index.md",
          os.path.join("figures", "fig2-inverse-dynamics-states.png"),
          os.path.join("animations", "arm-lyapunov.gif"))


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("reproduce")
    out = base / "out"
    outside = base / "outside"
    outside.mkdir()
    for sub in ("figures", "animations"):
        (out / sub).mkdir(parents=True)
    for i, name in enumerate(LINKED):
        (outside / f"{i}").write_text("precious")
        (out / name).symlink_to(outside / f"{i}")
    import contextlib
    import io
    err, stdout = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(stdout):
        status = main(["reproduce", "--out", str(out), "--quick"])
    return {"out": out, "status": status, "stdout": stdout.getvalue(),
            "stderr": err.getvalue(), "outside": outside}


def test_quick_run_replaces_symlinks_never_writes_through(quick_run):
    outside = quick_run["outside"]
    assert sorted(os.listdir(outside)) == [str(i) for i in range(len(LINKED))]
    for i, name in enumerate(LINKED):
        assert (outside / f"{i}").read_text() == "precious"
        path = quick_run["out"] / name
        assert not path.is_symlink() and path.stat().st_size > 100, name
    for folder, _, names in os.walk(quick_run["out"]):
        assert not [n for n in names if n.startswith(".tmp")], folder


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(ln for ln in fh if not ln.startswith("#")))


def without_provenance(path):
    """A file's bytes without what legitimately differs between runs: the
    provenance (command line, commit) of the CSVs and results.json."""
    data = path.read_bytes()
    if path.suffix == ".csv":
        return b"".join(ln for ln in data.splitlines(keepends=True)
                        if not ln.startswith(b"#"))
    if path.name == "results.json":
        doc = json.loads(data)
        doc.pop("provenance", None)
        return json.dumps(doc, sort_keys=True).encode()
    return data


# -- the quick run ------------------------------------------------------------

def test_quick_run_writes_every_listed_file(quick_run):
    assert quick_run["status"] == 0
    out = quick_run["out"]
    written = {os.path.relpath(os.path.join(root, f), out)
               for root, _, names in os.walk(out) for f in names}
    assert expected_files() <= written
    for rel in expected_files():
        assert os.path.getsize(out / rel) > 0, rel
    for c in mc.CONTROLLERS:
        gif = out / "animations" / f"arm-{c}.gif"
        assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
        assert os.path.getsize(gif) < 2_000_000


def test_index_links_resolve(quick_run):
    out = quick_run["out"]
    text = (out / "index.md").read_text()
    links = re.findall(r"\]\(([^)]+)\)", text)
    assert len(links) >= len(expected_files()) - 1
    for link in links:
        assert (out / link).is_file(), link
    assert set(links) >= expected_files() - {"index.md"}


def test_pdfs_only_on_request(quick_run, extra_run):
    """PNG always; PDFs (and their index links) with --pdf only."""
    quick, extra = quick_run["out"], extra_run["out"]
    assert not list(quick.rglob("*.pdf"))
    assert "PDF" not in (quick / "index.md").read_text().replace(
        "writes a PDF of each", "")
    doc = json.loads((quick / "results.json").read_text())
    assert doc["settings"]["pdf"] is False
    text = (extra / "index.md").read_text()
    for stem, _ in figures.figure_stems():
        pdf = extra / (stem + ".pdf")
        data = pdf.read_bytes()
        assert data.startswith(b"%PDF") and b"%%EOF" in data[-1024:], stem
        assert f"[PDF]({stem}.pdf)" in text
    assert json.loads((extra / "results.json").read_text())["settings"]["pdf"]


def test_fixed_layout_keeps_every_text_inside_and_apart():
    """The paper's figures and the overlays are laid out without the
    constrained-layout engine: no text leaves the figure or overlaps
    another text or another panel."""
    import matplotlib.pyplot as plt

    from manipctl import plots
    res = {sc: scenarios.run_spec(scenarios.make_spec(
        "discontinuous", sc, quick=True, engine="block"))
        for sc in scenarios.SCENARIOS}
    labels = ["paper (d = 0)", "d = (1, 0.5) N m", "payload 0.5 kg (unknown)"]
    made = [plots.plot_states(res["paper"], title="Fig. 6: states, a title "
                              "as long as the paper's (kd = 2, λ = 2)"),
            plots.plot_inputs(res["disturbance"], title="Fig. 7"),
            plots.plot_overlay(list(res.values()), labels=labels,
                               quantity="u", title="overlay")]
    try:
        for fig in made:
            figures.fixed_layout(fig)
            assert fig.get_layout_engine() is None
            fig.canvas.draw()
            r = fig.canvas.get_renderer()
            boxes = [("suptitle", -1, fig._suptitle.get_window_extent(r))]
            grid = [a for a in fig.axes if a.get_subplotspec() is not None]
            for i, ax in enumerate(grid):
                boxes.append(("axes", i, ax.bbox))
                boxes.append(("legend", i, ax.get_legend().get_window_extent(r)))
                for lab in (ax.xaxis.label, ax.yaxis.label):
                    if lab.get_text():
                        boxes.append(("label", i, lab.get_window_extent(r)))
                for axis in (ax.xaxis, ax.yaxis):
                    lo, hi = sorted(axis.get_view_interval())
                    for loc, t in zip(axis.get_majorticklocs(),
                                      axis.get_ticklabels()):
                        if t.get_visible() and t.get_text() and \
                                lo - 1e-9 * (hi - lo) <= loc <= hi + 1e-9 * (hi - lo):
                            boxes.append(("tick", i, t.get_window_extent(r)))
            W, H = fig.bbox.width, fig.bbox.height
            for name, i, b in boxes:
                assert b.x0 >= -0.5 and b.y0 >= -0.5, (name, i)
                assert b.x1 <= W + 0.5 and b.y1 <= H + 0.5, (name, i)
            for j, (n1, i1, b1) in enumerate(boxes):
                for n2, i2, b2 in boxes[j + 1:]:
                    if (n1 == n2 == "axes" or (i1 == i2 and (
                            "axes" in (n1, n2) or n1 == n2 == "tick"))):
                        continue   # a panel's own decorations touch it
                    dx = min(b1.x1, b2.x1) - max(b1.x0, b2.x0)
                    dy = min(b1.y1, b2.y1) - max(b1.y0, b2.y0)
                    assert not (dx > 0.5 and dy > 0.5), (n1, i1, n2, i2)
    finally:
        for fig in made:
            plt.close(fig)


def test_progress_on_stderr_summary_on_stdout(quick_run):
    assert "manipctl reproduce" in quick_run["stderr"]
    assert "%|" in quick_run["stderr"]  # tqdm's bar
    lines = quick_run["stdout"].splitlines()
    assert len(lines) <= 25
    assert lines[-1].startswith("wrote ")
    for c in mc.CONTROLLERS:
        assert sum(line.startswith(c) for line in lines) == 3


def test_tables_parse_and_agree(quick_run):
    out = quick_run["out"]
    rows = read_csv(out / "metrics.csv")
    doc = json.loads((out / "results.json").read_text())
    assert [r["law"] for r in rows] == \
        [c for c in mc.CONTROLLERS for _ in scenarios.SCENARIOS]
    assert list(rows[0]) == [n for n, _ in TABLE_COLUMNS]
    assert len(doc["metrics"]) == len(rows) == 9
    for r, j in zip(rows, doc["metrics"]):
        for name, _ in TABLE_COLUMNS:
            if name in ("law", "scenario"):
                assert r[name] == j[name]
            elif name == "diverged":
                assert (r[name] == "yes") == j[name]
            elif j[name] is None:
                assert r[name] == ""
            else:
                assert float(r[name]) == j[name]
    checks = read_csv(out / "linear-checks.csv")
    assert [c["name"] for c in checks] == [c["name"] for c in doc["linear_checks"]]
    stab = read_csv(out / "stability.csv")
    assert [s["classification"] for s in stab][:2] == ["stable", "stable"]
    assert doc["settings"]["quick"] is True
    # every table and run record names its law 'law', the vocabulary's
    # name, and no old spelling (issue 23: they said 'controller')
    from manipctl.vocabulary import old_spellings
    olds = set(old_spellings())
    parts = {"metrics.csv": rows, "linear-checks.csv": checks,
             "stability.csv": stab, "runs": list(doc["runs"].values())}
    parts.update({f"results.json {k}": doc[k]
                  for k in ("metrics", "linear_checks", "stability")})
    for where, part in parts.items():
        for r in part:
            assert "law" in r and not olds & set(r), (where, sorted(r))
    md = (out / "results.md").read_text()
    assert "| law | scenario | T (s) |" in md and "| check | law |" in md
    assert "| controller |" not in md


def test_table_numbers_equal_the_api(quick_run):
    """Each row equals a direct mc.simulate call, measured independently."""
    rows = read_csv(quick_run["out"] / "metrics.csv")
    d, payload = scenarios.DEFAULT_DISTURBANCE, scenarios.DEFAULT_PAYLOAD
    for row in rows:
        ctrl, scen = row["law"], row["scenario"]
        T = scenarios.QUICK_HORIZONS[ctrl]
        res = mc.simulate(ctrl, disturbance=d if scen == "disturbance" else (0, 0),
                          payload=payload if scen == "payload" else 0.0,
                          t_final=T, t_eval=output_times(T, 1000.0))
        assert float(row["t_final"]) == T
        s = res.summary(last=2.0)
        expect = {
            "max_err_last2_q1": s["max_abs_error_last"][0],
            "max_err_last2_q2": s["max_abs_error_last"][1],
            "peak_u1": s["peak_abs_u"][0], "peak_u2": s["peak_abs_u"][1],
            "control_energy": np.trapezoid(np.sum(res.u ** 2, axis=0), res.t),
            "rms_error": math.sqrt(np.trapezoid(
                np.sum(res.error ** 2, axis=0), res.t) / T),
            "chattering": np.abs(np.diff(res.u, axis=1)).sum() / T,
        }
        if ctrl == "lyapunov":
            expect["dhat1_final"] = res.dhat[0, -1]
            expect["dhat2_final"] = res.dhat[1, -1]
        for name, value in expect.items():
            assert float(row[name]) == pytest.approx(value, rel=6e-6,
                                                     abs=1e-300), (ctrl, scen, name)
            assert float(row[name]) == round_value(
                metrics.compute_metrics(res)[name]), (ctrl, scen, name)


def test_second_run_identical_in_place_and_independent_of_jobs(quick_run,
                                                             tmp_path):
    """--jobs 2 into an existing folder: same bytes, user files kept."""
    out = tmp_path / "again"
    (out / "figures").mkdir(parents=True)
    (out / "my-notes.txt").write_text("mine")
    (out / "figures" / "mine.png").write_bytes(b"not a png")
    (out / "metrics.csv").write_text("stale")
    status = main(["reproduce", "--out", str(out), "--quick", "--jobs", "2",
                   "--no-progress"])
    assert status == 0
    assert (out / "my-notes.txt").read_text() == "mine"
    assert (out / "figures" / "mine.png").read_bytes() == b"not a png"
    first = quick_run["out"]
    for rel in sorted(expected_files()):
        assert without_provenance(out / rel) == \
            without_provenance(first / rel), rel


# -- bad input ------------------------------------------------------------------

def _one_line_exit_2(argv, capsys):
    status = main(argv)
    err = capsys.readouterr().err.strip()
    assert status == 2
    assert len(err.splitlines()) == 1, err
    assert err.startswith("manipctl")
    return err


def test_output_is_a_file(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    err = _one_line_exit_2(["reproduce", "--out", str(f), "--quick"], capsys)
    assert "not a folder" in err
    err = _one_line_exit_2(["reproduce", "--out", str(f / "sub"), "--quick"],
                           capsys)
    assert "cannot write" in err
    assert f.read_text() == "x"


def _main_as_nobody(argv):
    """Run ``manipctl.cli.main(argv)`` in a forked child that dropped root.

    Root may write anywhere, so an unwritable folder needs another user; the
    child keeps the already-imported interpreter (the venv's files may not be
    readable by 'nobody') and reports its exit status and stderr by a pipe.
    """
    import io

    from manipctl.cli import main
    import manipctl.reproduce.run  # noqa: F401  (imported before dropping root)
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # child
        status = 99
        try:
            os.close(r)
            os.setgid(65534)
            os.setuid(65534)
            err = io.StringIO()
            sys.stderr = err
            status = main(argv)
            os.write(w, err.getvalue().encode())
        finally:
            os._exit(status)
    os.close(w)
    with os.fdopen(r) as fh:
        err = fh.read()
    _, code = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(code), err


def test_unwritable_folder(capsys):
    base = tempfile.mkdtemp(prefix="manipctl-ro-")
    os.chmod(base, 0o755)
    d = os.path.join(base, "ro")
    os.mkdir(d)
    os.chmod(d, 0o555)
    argv = ["reproduce", "--out", d, "--quick", "--no-progress"]
    try:
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            status, err = _main_as_nobody(argv)
            assert status == 2, err
            lines = err.strip().splitlines()
            assert len(lines) == 1 and "cannot write" in lines[0], err
        else:
            err = _one_line_exit_2(argv, capsys)
            assert "cannot write" in err
        assert os.listdir(d) == []
    finally:
        os.chmod(d, 0o755)
        shutil.rmtree(base)


def test_uncreatable_folder(capsys):
    if not os.path.isdir("/proc/self"):
        pytest.skip("needs /proc")
    err = _one_line_exit_2(["reproduce", "--out", "/proc/self/manipctl-out",
                            "--quick"], capsys)
    assert "cannot write" in err


@pytest.mark.parametrize("argv", [
    ["--jobs", "0"], ["--jobs", "two"], ["--jobs", "1.5"],
    ["--payload", "-1"], ["--payload", "nan"], ["--disturbance", "1", "x"],
])
def test_bad_options_exit_2(argv, tmp_path, capsys):
    _one_line_exit_2(["reproduce", "--out", str(tmp_path / "o"), "--quick"]
                     + argv, capsys)


def test_cli_and_api_jobs_bound_agree():
    assert cli_reproduce.MAX_JOBS == run.MAX_JOBS
    assert cli_reproduce.parse_jobs(str(run.MAX_JOBS)) == run.MAX_JOBS
    with pytest.raises(ValueError, match="from 1 to 256"):
        cli_reproduce.parse_jobs(str(run.MAX_JOBS + 1))


def test_api_rejects_bad_jobs(tmp_path):
    with pytest.raises(ValueError, match="jobs"):
        run.reproduce(tmp_path, quick=True, jobs=0, progress=False)
    with pytest.raises(ValueError, match="scenario"):
        scenarios.make_spec("lyapunov", "nope")


# -- the full run's claims, on the functions it calls -----------------------------

def test_full_run_lyapunov_dhat_converges_to_d():
    spec = scenarios.make_spec("lyapunov", "disturbance")
    assert spec.t_final == 30.0
    res = scenarios.run_spec(spec)
    m = metrics.compute_metrics(res)
    assert m["dhat_error"] < 1e-3
    assert np.max(np.abs(res.dhat[:, -1] - np.array(spec.disturbance))) < 1e-3


@pytest.fixture(scope="module")
def full_linear_checks():
    """The linear checks exactly as the full run computes them (its analysis task)."""
    return analysis.run_analysis("linear_checks", scenarios.DEFAULT_DISTURBANCE)


def test_full_run_residual_matches_linear_prediction(full_linear_checks):
    rows = full_linear_checks
    assert all(r["available"] for r in rows)
    hr = next(r for r in rows if r["name"] == "harmonic residual")
    pred, sim = np.array(hr["predicted"]), np.array(hr["simulated"])
    assert np.all(sim > 1e-4)              # a residual, not eq. 7's zero
    assert hr["final_value_eq7"] == 0.0
    assert np.allclose(pred, sim, rtol=1e-2)
    dh = next(r for r in rows if r["name"] == "d_hat -> d on eq. 22")
    assert np.max(np.abs(dh["difference"])) < 1e-3


def test_full_run_table_carries_the_steady_residual(full_linear_checks):
    """The (a) / constant-d row of the full run's table: steady residual vs eq. 6.

    Built by the full run's own code path: its spec, its simulation, its
    metrics and ``metric_rows`` with the linear checks of its analysis task.
    """
    specs = scenarios.scenario_matrix()
    spec = next(s for s in specs if s.key == "inverse-dynamics-disturbance")
    assert spec.t_final == 10.0               # the paper's figure horizon kept
    res = scenarios.run_spec(spec)
    table = report.metric_rows([spec], {spec.key: metrics.compute_metrics(res)},
                               full_linear_checks)
    row = table[0]
    assert row["steady_run_t_final"] >= 30.0  # long enough for t e^-t to die
    for i in (1, 2):
        sim = row[f"steady_residual_sim_q{i}"]
        pred = row[f"steady_residual_pred_q{i}"]
        rel = row[f"steady_residual_rel_q{i}"]
        assert sim > 1e-4                     # a residual, not eq. 7's zero
        assert rel == pytest.approx((pred - sim) / sim)
        assert abs(rel) < 1e-2, (i, sim, pred)
    # only that row carries the steady columns
    other = report.metric_rows(
        [specs[0]], {specs[0].key: metrics.compute_metrics(
            scenarios.run_spec(scenarios.make_spec(
                "inverse-dynamics", "paper", quick=True)))},
        full_linear_checks)[0]
    assert all(other[name] is None for name, _ in report.STEADY_COLUMNS)


def test_quick_table_has_the_steady_residual(quick_run):
    out = quick_run["out"]
    rows = read_csv(out / "metrics.csv")
    for r in rows:
        filled = [r[name] != "" for name, _ in report.STEADY_COLUMNS]
        if (r["law"], r["scenario"]) == report.STEADY_ROW:
            assert all(filled)
            assert abs(float(r["steady_residual_rel_q1"])) < 1e-2
        else:
            assert not any(filled)
    text = (out / "results.md").read_text()
    assert "## Steady residual of (a) under the constant d" in text
    row = next(r for r in rows
               if (r["law"], r["scenario"]) == report.STEADY_ROW)
    assert _md_number(row["steady_residual_sim_q1"]) in text


def _md_number(cell):
    """A CSV number as results.md prints it (4 significant digits)."""
    return f"{round_value(float(cell), 4):.4g}"


def test_stability_verdicts():
    rows = analysis.stability_verdicts()
    assert [r["law"] for r in rows] == list(mc.CONTROLLERS)
    assert rows[0]["classification"] == "stable"
    assert rows[0]["coefficients"] == [1.0, 12.0, 21.0, 10.0]
    assert rows[1]["classification"] == "stable"
    assert rows[1]["sign_changes"] == 0
    assert len(rows[1]["coefficients"]) == 7      # quartic times (s + lam)^2
    assert rows[0]["placement_ok"] and rows[1]["placement_ok"]
    assert [p[0] for p in rows[0]["poles"]] == pytest.approx([-10, -1, -1])


def test_missing_module_placeholder():
    gap = analysis.missing("manipctl.nothing")
    assert gap == {"available": False,
                   "note": "not available: manipctl.nothing missing"}
    funcs, gap = analysis._load("manipctl.linear", "no_such_check")
    assert funcs is None and "no_such_check missing" in gap["note"]


# -- errata -----------------------------------------------------------------------

def test_eq14_as_printed_makes_vdot_positive():
    s, dt = (0.1, 0.05), (1.0, 0.5)
    assert errata.eq13_vdot(s, dt, sign=+1) > 0
    assert errata.eq13_vdot(s, dt, sign=-1) == pytest.approx(
        -2.0 * (0.1 ** 2 + 0.05 ** 2))


def test_printed_eq14_diverges():
    out = errata.simulate_printed_eq14((1.0, 0.5), t_final=30.0)
    assert out["diverged"]
    assert out["max_abs_error"] > 10


def test_errata_page_has_evidence(quick_run):
    text = (quick_run["out"] / "errata.md").read_text()
    items = re.findall(r"^## \d+\. ", text, re.M)
    assert len(items) >= 7
    assert text.count("**Evidence (this run):**") == len(items)
    for needle in ("Eq. 14", "Eq. 8", "zeta", "Eq. 7", "initial state",
                   "gains for (c)", "payload"):
        assert needle in text
    assert "not available" not in text
    # the default d: the finite-time condition holds, and the page says so
    assert "||d|| = 1.118 N m < kd = 2" in text
    assert "no finite-time guarantee" not in text


def test_errata_quick_wording_uses_the_quick_horizons(quick_run):
    """A --quick page describes the short runs, not the paper's 5/10/15 s."""
    out = quick_run["out"]
    text = (out / "errata.md").read_text()
    doc = json.loads((out / "results.json").read_text())
    T = scenarios.QUICK_HORIZONS["lyapunov"]
    pr = doc["errata"]["eq14"]["printed_run"]
    assert pr["t_final"] == T
    assert [t for t, _ in pr["error_at"]] == pytest.approx([T / 3, 2 * T / 3, T],
                                                          rel=1e-5)
    eq14 = text.split("## 1. ")[1].split("## 2. ")[0]
    assert f"over {T:g} s" in eq14
    assert f"at t = {T:g} s" in eq14
    for stale in ("by 5 s", "by 10 s", "by 15 s"):
        assert stale not in text
    # 4 s is too short to diverge: the page must not claim it does
    assert not pr["diverged"]
    assert "diverges" not in eq14
    assert "does not diverge within this 4-s run" in eq14
    eq20 = text.split("## 3. ")[1].split("## 4. ")[0]
    assert f"over {T:g} s" in eq20


def _reference_module():
    """tests/data/reproduce_reference.py (not a package: loaded by path)."""
    import importlib.util
    path = os.path.join(os.path.dirname(__file__), "data",
                        "reproduce_reference.py")
    spec = importlib.util.spec_from_file_location("reproduce_reference", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def large_d_run(tmp_path_factory):
    """``reproduce --quick --disturbance 3 3`` on the block engine, in this
    process: the settings of the pre-redesign reference
    (tests/data/reproduce_reference.json), whose unrounded numbers and runs
    are recorded on the way for the issue-11 comparison."""
    ref = _reference_module()
    out = tmp_path_factory.mktemp("reproduce-large-d") / "out"
    runs, returned = {}, []
    task, api = run._task_simulate, run.reproduce

    def recording(spec):
        key, m, res = task(spec)
        runs[key] = res
        return key, m, res

    def recording_reproduce(*args, **kwargs):
        returned.append(api(*args, **kwargs))
        return returned[-1]

    s = ref.SETTINGS
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run, "_task_simulate", recording)
        mp.setattr(run, "reproduce", recording_reproduce)
        status = main(["reproduce", "--out", str(out), "--quick", "--no-progress",
                       "--disturbance", *(f"{v:g}" for v in s["disturbance"]),
                       "--payload", f"{s['payload']:g}", "--jobs", "1",
                       "--engine", s["engine"]])
    assert s["quick"] and len(returned) == 1
    return {"out": out, "status": status,
            "numbers": ref.numbers(returned[0], runs)}


def test_block_output_equals_the_pre_redesign_code(large_d_run):
    """Issue 11: every number of the paper's three laws is unchanged by the
    law-contract redesign, to 1e-9 (block engine; fast = block to 1e-8 is
    tested in tests/test_fast.py and tests/test_laws.py), except the
    numbers whose round-off sensitivity exceeds that (law (c) near sigma =
    0: reproduce_reference.roundoff_tolerances, measured there).

    The reference was made by the code before the redesign (commit
    2447471^) with the same settings; see tests/data/reproduce_reference.py.
    """
    ref_mod = _reference_module()
    path = os.path.join(os.path.dirname(__file__), "data",
                        "reproduce_reference.json")
    with open(path, encoding="utf-8") as fh:
        raw = json.load(fh)
    # the old code named the law 'controller'; the output now says 'law'
    assert "controller" in raw["rows"][0] and "law" not in raw["rows"][0]
    ref = ref_mod.current_names(raw)
    assert ref["settings"] == ref_mod.SETTINGS
    assert ref["commit"].startswith("14868db")
    new = large_d_run["numbers"]
    # the reference is the whole evaluation, not an empty shell
    assert [(r["law"], r["scenario"]) for r in ref["rows"]] == \
        [(c, sc) for c in mc.CONTROLLERS for sc in scenarios.SCENARIOS]
    assert {f"{c}-paper" for c in mc.CONTROLLERS} <= set(ref["runs"])
    assert len(ref["checks"]) >= 3 and len(ref["stability"]) == 3
    assert {"eq14", "eq20", "eq7", "payload"} <= set(ref["errata"])
    for key, traj in ref["runs"].items():
        assert len(traj["t"]) >= 31 and len(traj["u"]) == 2, key
    compared = {k: ref[k] for k in ("rows", "checks", "stability",
                                    "errata", "runs")}
    # to 1e-9, except numbers that rounding decides beyond it (the exact
    # sampled law (c) near sigma = 0: see roundoff_tolerances)
    assert ref_mod.compare(compared, new,
                           tolerances=ref_mod.roundoff_tolerances(ref)) == []
    # the redesign added the t_diverged column, and nothing else
    assert ref_mod.added_keys(compared, new) == {"/rows[]/t_diverged"}
    assert all(r["t_diverged"] is None for r in new["rows"])


def test_reference_comparison_can_fail():
    """The comparison reports a change just above 1e-9, not one below."""
    ref_mod = _reference_module()
    a = {"rows": [{"x": 2.0, "s": "stable", "n": None}], "e": [0.0, 1e-3]}
    assert ref_mod.compare(a, json.loads(json.dumps(a))) == []
    b = json.loads(json.dumps(a))
    b["rows"][0]["x"] = 2.0 * (1 + 2e-9) + 1e-9
    assert ref_mod.compare(a, b) == ["/rows[0]/x: 2.0 vs " f"{b['rows'][0]['x']!r}"]
    b["rows"][0]["x"] = 2.0 * (1 + 0.4e-9)
    assert ref_mod.compare(a, b) == []
    for change in ({"s": "marginal"}, {"n": 0.0}):
        c = json.loads(json.dumps(a))
        c["rows"][0].update(change)
        assert len(ref_mod.compare(a, c)) == 1
    assert ref_mod.compare(a, {"rows": a["rows"], "e": [0.0]}) != []
    assert ref_mod.compare(a, {"rows": a["rows"]}) == ["/e: missing from the "
                                                       "new output"]
    # a path's own tolerance, by its longest prefix; its neighbours keep 1e-9
    tol = {"/e": (0.0, 1e-6), "/e[1]": (0.0, 1e-3)}
    assert ref_mod.compare(a, {**a, "e": [5e-7, 1e-3 + 5e-4]},
                           tolerances=tol) == []
    assert len(ref_mod.compare(a, {**a, "e": [2e-6, 1e-3]},
                               tolerances=tol)) == 1
    b = json.loads(json.dumps(a))
    b["rows"][0]["x"] = 2.0 * (1 + 2e-9) + 1e-9
    assert len(ref_mod.compare(a, b, tolerances=tol)) == 1
    ref = {"rows": [{"law": "discontinuous", "scenario": "paper"}]}
    assert ref_mod.roundoff_tolerances(ref)["/rows[0]"] == (1e-7, 1e-7)


def test_errata_large_disturbance_wording(large_d_run):
    """||d|| = 4.243 > kd = 2: the page says '>=' and drops the guarantee."""
    text = (large_d_run["out"] / "errata.md").read_text()
    c = text.split("## 6. ")[1].split("## 7. ")[0]
    assert "||d|| = 4.243 N m >= kd = 2" in c
    assert "no finite-time guarantee" in c
    assert "< kd" not in c.split("**Evidence (this run):**")[1]
    grav = text.split("## 8. ")[1]
    # joint 2's gravity torque (2.453 N m) is below d_2 = 3 N m
    assert "|G_2(0)| = 2.453 < |d_2| = 3" in grav
    assert "|G_1(0)| = 9.81 > |d_1| = 3" in grav


def test_eq14_printed_full_horizon_wording():
    """The 30-s printed-sign run diverges, and the page says so, with its own times."""
    pr = errata.simulate_printed_eq14((1.0, 0.5), t_final=30.0)
    text = errata._printed_eq14_text(pr, "(1, 0.5)")
    assert pr["diverged"] and "diverges: a state leaves +-1000" in text
    assert all(t <= pr["t_end"] for t, _ in pr["error_at"])
    with pytest.raises(ValueError, match="checkpoints"):
        errata.simulate_printed_eq14(t_final=4.0, checkpoints=[5.0])


def test_eq20_check_can_fail():
    """Eq. 20 vs eq. 23: equal for the same law, unequal when the laws differ."""
    spec = scenarios.make_spec("lyapunov", "disturbance", quick=True)
    res = scenarios.run_spec(spec)
    same = errata.eq20_consistency(res)
    assert same["same"] and same["max_q_difference"] < 1e-7
    x0 = res.q[:, 0].tolist() + res.dq[:, 0].tolist()
    other = errata.simulate_eq20(res.disturbance, spec.t_final,
                                 dict(res.gains, ki=2.0), x0, res.t)
    diff = errata.eq20_consistency(res, other)
    assert not diff["same"] and diff["max_q_difference"] > 1e-4
    page = errata.errata_markdown(
        _with(json.loads(json.dumps(_numbers_stub())), eq20=diff), (1, .5), .5)
    assert "the trajectories differ" in page


def _with(numbers, **kw):
    numbers.update(kw)
    return numbers


def _numbers_stub():
    """A minimal errata-numbers dict (for wording tests of errata_markdown)."""
    return {
        "eq14": {"sigma": [0.25, 0.125], "dtilde": [1.0, 0.5],
                 "dtilde_is_d": True, "vdot_printed": 0.47,
                 "vdot_corrected": -0.16,
                 "printed_run": {"t_final": 4.0, "t_end": 4.0,
                                 "diverged": False, "bound": 1e3,
                                 "initial_error": 0.5, "final_error": 0.4,
                                 "max_abs_error": 0.5, "max_abs_dhat": 1.4,
                                 "min_error": 0.03, "t_min": 1.3,
                                 "error_at": [[4.0, 0.4]]},
                 "corrected_t_final": 4.0, "corrected_dhat_error": 0.16,
                 "corrected_max_err_last2": 0.19},
        "eq8": {"peak": 0.04, "t_peak": 2.5, "peak_u": 11.7},
        "eq20": {},
        "eq7": {"d_zero": False,
                "delta_range": {"min": [0.58, 0.76], "max": [0.62, 0.78]},
                "residual_last2": [0.02, 0.03], "t_final": 3.0,
                "final_value": None, "linear_check": None, "steady": {}},
        "initial_state": {"lyapunov": {"peak_u_rest": 1, "peak_u_on_reference": 1,
                                       "rms_rest": 1, "rms_on_reference": 1}},
        "gains_c": {"kd": 2.0, "lam": 2.0, "d_norm": 1.118,
                    "finite_time": True, "max_err_last2": 0.08,
                    "chattering_c": 4267.0, "chattering_b": 2.4},
        "payload": {"payload": 0.5, "min_norm": 4.2, "max_norm": 5.4,
                    "kd_c": 2.0, "max_err_last2": {"lyapunov": 0.7}},
        "gravity": {"G0": [9.81, 2.45], "G0_norm": 10.1, "d": [1.0, 0.5],
                    "d_norm": 1.118},
    }


# -- exit status -------------------------------------------------------------------

def _fake_reproduce(diverged):
    def fake(out, **kw):
        rows = [{"law": c, "scenario": s,
                 "diverged": diverged and (c, s) == ("lyapunov", "payload")}
                for c in mc.CONTROLLERS for s in scenarios.SCENARIOS]
        return run.ReproduceResult(out=str(out), files=[], rows=rows, checks=[],
                                   stability=[], errata={}, summary="summary\n")
    return fake


@pytest.mark.parametrize("diverged, status", [(False, 0), (True, 1)])
def test_exit_status_1_when_a_run_diverged(diverged, status, monkeypatch,
                                           tmp_path, capsys):
    monkeypatch.setattr(run, "reproduce", _fake_reproduce(diverged))
    assert main(["reproduce", "--out", str(tmp_path), "--no-progress"]) == status
    cap = capsys.readouterr()
    assert cap.out == "summary\n"
    if diverged:
        assert "lyapunov/payload" in cap.err and "diverged" in cap.err
    else:
        assert cap.err == ""


def test_quick_run_nothing_diverged(quick_run, large_d_run):
    """Both quick runs end with exit 0: no run of their tables diverged."""
    for r in (quick_run, large_d_run):
        rows = read_csv(r["out"] / "metrics.csv")
        assert not any(row["diverged"] == "yes" for row in rows)
        assert r["status"] == 0


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_large_disturbance_reports_divergence_writes_everything_exit_1(
        tmp_path, capsys):
    """Issue 15, class 2: valid input that makes runs diverge is a result."""
    out = tmp_path / "out"
    status = main(["reproduce", "--out", str(out), "--quick", "--no-progress",
                   "--disturbance", "3e4", "-3e4"])
    cap = capsys.readouterr()
    assert status == 1
    assert "Traceback" not in cap.err and "broadcast" not in cap.err
    line = [ln for ln in cap.err.splitlines() if "diverged" in ln]
    assert len(line) == 1, cap.err
    assert "inverse-dynamics/disturbance at t = " in line[0]
    assert "harmonic residual check at t = " in line[0]
    assert "(Routh: stable)" in line[0]
    # everything is written, and index.md's links resolve
    assert {str(p.relative_to(out)) for p in out.rglob("*") if p.is_file()} \
        == expected_files()
    index = (out / "index.md").read_text()
    for link in re.findall(r"\]\(([^)#]+)\)", index):
        assert (out / link).exists(), link
    rows = read_csv(out / "metrics.csv")
    bad = {(r["law"], r["scenario"]) for r in rows
           if r["diverged"] == "yes"}
    assert ("inverse-dynamics", "disturbance") in bad
    assert all(("paper" != sc) for _, sc in bad)    # d = 0 runs are fine
    for r in rows:
        assert (r["t_diverged"] != "") == (r["diverged"] == "yes")
        if r["t_diverged"]:
            assert 0 < float(r["t_diverged"]) <= float(r["t_final"])
    doc = json.loads((out / "results.json").read_text())
    hr = next(c for c in doc["linear_checks"]
              if c["name"] == "harmonic residual")
    assert hr["diverged"] and hr["routh"] == "stable" and hr["t_diverged"] > 0
    # the routh verdict is the exact one of (a)'s cubic (independently)
    assert mc.routh_array([1, 12, 21, 10]).classification == "stable"
    assert "DIVERGED" in cap.out and "no comparison" in cap.out
    assert "diverged at t =" in (out / "errata.md").read_text()


# -- small pieces -------------------------------------------------------------------

def _fake_result(t, u, err):
    z = np.zeros((2, t.size))
    return SimulationResult(t=t, q=err, dq=z, qd=z, dqd=z, u=u,
                            controller_states=np.zeros((0, t.size)),
                            controller_state_names=[], law_name="inverse-dynamics",
                            gains={}, disturbance=np.zeros(2), response=None)


def test_metrics_on_known_signals():
    t = np.linspace(0.0, 4.0, 4001)
    square = np.where(np.floor(t * 10) % 2 == 0, 1.0, -1.0)
    u = np.vstack([square, np.zeros_like(t)])
    err = np.vstack([np.full_like(t, 0.3), np.full_like(t, -0.4)])
    r = _fake_result(t, u, err)
    assert metrics.rms_error(r) == pytest.approx(0.5)
    assert metrics.control_energy(r) == pytest.approx(4.0, rel=1e-3)
    jumps = np.count_nonzero(np.diff(square))
    assert jumps == 40
    assert metrics.chattering(r) == pytest.approx(2.0 * jumps / 4.0)
    assert metrics.max_error_last(r).tolist() == pytest.approx([0.3, 0.4])
    assert metrics.final_estimate(r) is None
    assert metrics.trapezoid([1.0, 1.0, 1.0], [0.0, 1.0, 3.0]) == 3.0
    with pytest.raises(TypeError):
        metrics.rms_error("not a result")


def test_frame_indices():
    t = np.linspace(0.0, 30.0, 30001)
    idx = animation.frame_indices(t, max_frames=100, fps=10)
    assert idx[0] == 0 and idx[-1] == t.size - 1 and len(idx) == 100
    assert np.all(np.diff(idx) > 0)
    short = animation.frame_indices(np.linspace(0, 2, 201), max_frames=100)
    assert len(short) == 21
    with pytest.raises(ValueError):
        animation.frame_indices(t, max_frames=1)


def test_round_value():
    assert round_value(1.23456789) == 1.23457
    assert round_value(-1e-20, 6) == -1e-20
    assert round_value(-0.0) == 0.0
    assert round_value({"a": [1.0000004, None, True, "x", 3]}) == \
        {"a": [1.0, None, True, "x", 3]}
    assert round_value(float("nan")) is None


def test_prepare_output_keeps_files(tmp_path):
    (tmp_path / "keep.txt").write_text("k")
    path = run.prepare_output(tmp_path)
    assert os.path.isdir(os.path.join(path, "figures"))
    assert (tmp_path / "keep.txt").read_text() == "k"
    with pytest.raises(ValueError, match="not be empty"):
        run.prepare_output("")


# -- documentation meta-test ----------------------------------------------------------

# -- any law: reproduce --controller ----------------------------------------------

USER_LAW = """
import control as ct
import manipctl as mc


@mc.control_law(name="ct-pd-user", gains={"kp": 16.0, "kd": 8.0},
                label="computed-torque PD (user)")
def ct_pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    v = ddqd + k.kd * (dqd - dq) + k.kp * (qd - q)
    return arm.mass(q) @ v + arm.coriolis(q, dq) @ dq + arm.gravity(q)


@ct_pd.linear_model
def _(gains, **options):
    # e'' + kd e' + kp e = -delta per joint
    return ct.tf([-1.0], [1.0, gains["kd"], gains["kp"]])
"""


@pytest.fixture(scope="module")
def extra_run(tmp_path_factory):
    """reproduce --quick with a law from a file and a registered extension,
    in two worker processes (each loads the file law by its spec)."""
    base = tmp_path_factory.mktemp("reproduce-extra")
    law_file = base / "userlaw.py"
    law_file.write_text(USER_LAW)
    out = base / "out"
    import contextlib
    import io
    err, stdout = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(stdout):
        status = main(["reproduce", "--out", str(out), "--quick",
                       "--no-progress", "--jobs", "2", "--law",
                       f"{law_file}:ct_pd,pd-gravity",
                       "--law", "lyapunov", "--pdf"])
    return {"out": out, "status": status, "stdout": stdout.getvalue(),
            "stderr": err.getvalue(), "law_file": law_file}


def test_extra_laws_get_rows_overlays_and_animations(extra_run):
    assert extra_run["status"] == 0, extra_run["stderr"]
    out = extra_run["out"]
    rows = read_csv(out / "metrics.csv")
    names = list(mc.CONTROLLERS) + ["ct-pd-user", "pd-gravity"]
    assert [r["law"] for r in rows] == \
        [c for c in names for _ in scenarios.SCENARIOS]
    for c in ("ct-pd-user", "pd-gravity"):
        for q in ("error", "u"):
            for ext in ("png", "pdf"):
                assert (out / "figures" / f"overlay-{c}-{q}.{ext}").stat().st_size > 0
        assert not (out / "figures" / f"overlay-{c}-dhat.png").exists()
        gif = out / "animations" / f"arm-{c}.gif"
        assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    text = (out / "index.md").read_text()
    for link in re.findall(r"\]\(([^)]+)\)", text):
        assert (out / link).is_file(), link
    assert "computed-torque PD (user): error under the three scenarios" in text
    md = (out / "results.md").read_text()
    assert "| computed-torque PD (user) | constant d |" in md
    doc = json.loads((out / "results.json").read_text())
    assert doc["settings"]["law"]["ct-pd-user"]["gains"] == \
        {"kd": 8.0, "kp": 16.0}
    assert extra_run["stdout"].startswith(
        "manipctl reproduce --quick: 5 laws x 3 scenarios")


def test_extra_laws_leave_the_paper_output_unchanged(extra_run, quick_run):
    """Figs 2-7, the paper's rows, checks and errata: the same bytes (and
    --pdf changes no PNG)."""
    a, b = quick_run["out"], extra_run["out"]
    for stem, _ in figures.figure_stems():
        if os.path.basename(stem).startswith("fig"):
            assert (a / (stem + ".png")).read_bytes() == \
                (b / (stem + ".png")).read_bytes(), stem
    for name in ("linear-checks.csv", "errata.md"):
        assert without_provenance(a / name) == without_provenance(b / name), \
            name
    rows_a, rows_b = read_csv(a / "metrics.csv"), read_csv(b / "metrics.csv")
    assert rows_b[:len(rows_a)] == rows_a
    stab_a, stab_b = read_csv(a / "stability.csv"), read_csv(b / "stability.csv")
    assert stab_b[:len(stab_a)] == stab_a


def test_extra_law_rows_equal_the_api(extra_run):
    law = mc.get_law(f"{extra_run['law_file']}:ct_pd")
    rows = [r for r in read_csv(extra_run["out"] / "metrics.csv")
            if r["law"] == "ct-pd-user"]
    T = scenarios.QUICK_DEFAULT_HORIZON
    d, payload = scenarios.DEFAULT_DISTURBANCE, scenarios.DEFAULT_PAYLOAD
    for row in rows:
        scen = row["scenario"]
        res = mc.simulate(law, disturbance=d if scen == "disturbance" else (0, 0),
                          payload=payload if scen == "payload" else 0.0,
                          t_final=T, t_eval=output_times(T, 1000.0))
        assert float(row["t_final"]) == T
        assert float(row["peak_u1"]) == round_value(float(np.max(np.abs(res.u[0]))))
        assert float(row["control_energy"]) == pytest.approx(
            np.trapezoid(np.sum(res.u ** 2, axis=0), res.t), rel=6e-6)
        assert row["dhat1_final"] == ""
    # computed torque with the exact model and d = 0: e'' + kd e' + kp e = 0
    # from e(0) = -q_d(0), e'(0) = -q_d'(0); check against the closed form
    paper = next(r for r in rows if r["scenario"] == "paper")
    t = np.linspace(T - 2, T, 2001)
    # kd = 8, kp = 16: a double pole at -4, e = (A + B t) exp(-4 t)
    e0 = -np.array([0.0, 0.5])      # q_d(0) = 0.5 (sin 0, cos 0)
    de0 = -np.array([0.5, 0.0])     # q_d'(0) = 0.5 (cos 0, -sin 0)
    A, B = e0, de0 + 4 * e0
    e = np.abs((A[:, None] + B[:, None] * t) * np.exp(-4 * t))
    assert float(paper["max_err_last2_q1"]) == pytest.approx(e[0].max(), rel=1e-4)
    assert float(paper["max_err_last2_q2"]) == pytest.approx(e[1].max(), rel=1e-4)


def test_extra_law_stability_row_is_the_exact_routh_verdict(extra_run):
    from manipctl.design import routh_verdict
    stab = {s["law"]: s for s in read_csv(extra_run["out"] / "stability.csv")}
    row = stab["ct-pd-user"]
    assert row["coefficients"] == "1 8 16"
    assert row["classification"] == routh_verdict([1, 8, 16]) == "stable"
    assert row["sign_changes"] == "0"
    assert "poles -4 -4" in row["placement"]
    assert "no characteristic polynomial" in stab["pd-gravity"]["note"]


def test_law_stability_marginal_and_sampled():
    import control as ct

    @mc.control_law(name="marginal-user", gains={"kd": 3.0, "kp": 0.1, "ki": 0.3})
    def marginal(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q)

    @marginal.linear_model
    def _(gains, **options):
        return ct.tf([1.0, 0.0], [1.0, gains["kd"], gains["kp"], gains["ki"]])

    from manipctl.design import routh_array
    row = analysis.law_stability(marginal, routh_array)
    # kd kp = ki exactly (0.1 read as 1/10): on the boundary, not stable
    assert row["classification"] == "marginal"
    row = analysis.law_stability(mc.get_law("discontinuous"), routh_array)
    assert row["available"] is False and "sampled" in row["note"]
    assert analysis.law_stability(marginal, None)["available"] is False


def test_matrix_and_stems_for_any_law():
    specs = scenarios.scenario_matrix(quick=True,
                                      controllers=["pid-gravity", "lyapunov"])
    assert [s.controller for s in specs[::3]] == list(mc.CONTROLLERS) + \
        ["pid-gravity"]
    assert specs[-1].t_final == scenarios.QUICK_DEFAULT_HORIZON
    assert scenarios.make_spec("pid-gravity", "paper").t_final == \
        scenarios.DEFAULT_HORIZON
    stems = dict(figures.figure_stems(["slotine-li-adaptive"]))
    # a law estimating d gets the dhat overlay; no paper figure
    assert os.path.join("figures", "overlay-slotine-li-adaptive-dhat") in stems
    assert not any("fig" in os.path.basename(s) for s in stems)


@pytest.mark.parametrize("spec, phrase", [
    ("pid", "invalid choice"), ("lyapunov,", "empty entry"),
    ("/nonexistent/law.py:x", "no file"),
])
def test_bad_controller_exits_2_before_any_work(spec, phrase, tmp_path, capsys):
    out = tmp_path / "o"
    err = _one_line_exit_2(["reproduce", "--out", str(out), "--quick",
                            "--law", spec], capsys)
    assert phrase in err
    assert not out.exists()


def test_object_law_needs_one_job(tmp_path):
    @mc.control_law(name="object-only", gains={"kp": 1.0})
    def obj(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q)

    with pytest.raises(ValueError, match="jobs"):
        run.reproduce(tmp_path / "o", quick=True, jobs=2, progress=False,
                      controllers=[obj])
    assert not (tmp_path / "o").exists()


MODULES = [scenarios, metrics, figures, animation, errata, analysis, report,
           run, cli_reproduce]


def _section(doc, name):
    m = re.search(rf"^{name}\n-{{3,}}\n(.*?)(?=^\w[\w ]*\n-{{3,}}\n|\Z)",
                  doc, re.S | re.M)
    return m.group(1) if m else None


def _documented(section):
    names = set()
    for line in section.splitlines():
        if not line.strip() or line.startswith(" "):
            continue
        for part in line.split(" : ")[0].split(","):
            names.add(part.strip())
    return names


def _public_callables():
    items = []
    for mod in MODULES:
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isfunction(obj):
                items.append((f"{mod.__name__}.{name}", obj))
            elif inspect.isclass(obj):
                for mname, meth in vars(obj).items():
                    if inspect.isfunction(meth) and not mname.startswith("_"):
                        items.append((f"{mod.__name__}.{name}.{mname}", meth))
    return items


@pytest.mark.parametrize("qualname, func", _public_callables(),
                         ids=lambda x: x if isinstance(x, str) else "")
def test_every_parameter_documented(qualname, func):
    doc = inspect.getdoc(func)
    assert doc, f"{qualname} has no docstring"
    params = [p for p in inspect.signature(func).parameters.values()
              if p.name not in ("self", "cls")]
    if params:
        sec = _section(doc, "Parameters")
        assert sec is not None, f"{qualname}: no Parameters section"
        documented = _documented(sec)
        for p in params:
            assert p.name in documented, f"{qualname}: {p.name} undocumented"
    assert _section(doc, "Returns") is not None, f"{qualname}: no Returns"

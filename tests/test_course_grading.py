"""Graded exercises (otter-grader): editions, checks with specific feedback, grading.

The checks of a converted lesson are run two ways:

* directly (fast): the test files of the lesson's autograder zip -- the very
  files otter-grader grades with, hidden tests included -- are run against
  answers written here: the right ones (derived here independently: the
  coefficients of (s + a)^3 from ``np.poly``, the final value c/ki by hand,
  the Routh boundary kd kp), each blanked, and plausible wrong ones (wrong
  sign, wrong gain, the PD formula for the ramp); each failing check must
  name the mistake;
* end to end (slow): ``manipctl course grade`` on a folder of three
  submitted student editions of lesson 2 -- one with the teacher's solutions
  pasted in, one partial, one empty -- writes the expected CSV.  That is
  three executions of the lesson, the only ones of this file.
"""

import csv
import subprocess
import sys
import zipfile

import nbformat
import numpy as np
import pytest
# otter-grader comes with the `course` extra, which the development install
# (`make setup`: the docs extra) includes: its absence is a failure, not a skip
from otter.test_files.exception_test import ExceptionTestFile

from manipctl import course
from manipctl import linear

CONVERTED = ("02-error-dynamics", "03-gain-design")


@pytest.fixture(scope="module")
def editions(tmp_path_factory):
    out = tmp_path_factory.mktemp("editions")
    course.write_editions(out, only=list(CONVERTED))
    return out


def checks(editions, stem, question, env):
    """Run one question's tests (hidden ones too): ``[(passed, message), ...]``."""
    with zipfile.ZipFile(editions / "autograder" / f"{stem}-autograder.zip") as zf:
        text = zf.read(f"tests/{question}.py").decode()
    tf = ExceptionTestFile.from_string(text, path=f"{question}.py")
    tf.run(dict(env))
    return [(r.passed, course._short(r.message)) for r in tf.test_case_results]


def failures(results):
    return [m for ok, m in results if not ok]


# -- the editions --------------------------------------------------------------

def test_editions_are_written_with_the_download_names(editions):
    for stem in CONVERTED:
        for part in ("student", "teacher"):
            assert (editions / f"{stem}-{part}.ipynb").is_file()
        assert (editions / "autograder" / f"{stem}-autograder.zip").is_file()


def test_an_ungraded_lesson_gets_two_editions_and_no_autograder(tmp_path):
    # a lesson without an assignment config (made here: the course's own
    # lessons are all graded now): its solution cells blanked as before
    import shutil

    src = tmp_path / "lessons"
    src.mkdir()
    (src / "01-tiny.md").write_text(
        "---\njupytext:\n  text_representation:\n    extension: .md\n"
        "    format_name: myst\nkernelspec:\n  display_name: Python 3\n"
        "  language: python\n  name: python3\n---\n\n# 1. Tiny\n\n"
        "```{code-cell} ipython3\n:tags: [solution]\n\nanswer = 42\n```\n",
        encoding="utf-8")
    out = tmp_path / "out"
    written = course.write_editions(out, source=src)
    assert written["01-tiny"]["autograder"] is None
    assert not (out / "autograder").exists()
    student = nbformat.read(out / "01-tiny-student.ipynb", 4)
    teacher = nbformat.read(out / "01-tiny-teacher.ipynb", 4)
    assert "answer = 42" in teacher.cells[-1].source
    assert "answer = 42" not in student.cells[-1].source
    assert student.cells[-1].metadata["tags"] == ["exercise"]


@pytest.mark.parametrize("stem", CONVERTED)
def test_student_edition_has_no_solution_and_no_hidden_test(editions, stem):
    student = nbformat.read(editions / f"{stem}-student.ipynb", 4)
    teacher = nbformat.read(editions / f"{stem}-teacher.ipynb", 4)
    answers = [c.source for c in student.cells
               if "otter_answer_cell" in c.metadata.get("tags", [])]
    solutions = [c.source for c in teacher.cells
                 if "otter_assign_solution_cell" in c.metadata.get("tags", [])]
    assert len(answers) == len(solutions) == 3
    for a, s in zip(answers, solutions):
        assert "..." in a and "# SOLUTION" not in a and "Solution" not in a
        assert "# SOLUTION" in s
    st_tests = " ".join(student.metadata["otter"]["tests"].values())
    te_tests = " ".join(teacher.metadata["otter"]["tests"].values())
    assert "_hidden" not in st_tests and "_hidden" in te_tests
    # no test cell, raw otter cell or grading secret is left in the student's text
    assert not any(c.cell_type == "raw" for c in student.cells)
    assert not any("def test_" in c.source for c in student.cells)
    assert sum('grader.check("' in c.source for c in student.cells) == 3
    assert student.metadata["otter"]["assignment_name"] == stem
    # tagged as every student edition is: exercises, no solution left
    tags = [t for c in student.cells for t in c.metadata.get("tags", [])]
    assert "solution" not in tags and tags.count("exercise") == 3


def test_recognised_from_metadata_or_title(editions):
    by_number = {int(p.stem[:2]): p.stem for p in course.lessons()}
    nb = nbformat.read(editions / "02-error-dynamics-student.ipynb", 4)
    assert course.recognise(nb, by_number) == "02-error-dynamics"
    nb.metadata.clear()                       # a re-saved notebook: the title decides
    assert course.recognise(nb, by_number) == "02-error-dynamics"
    nb.cells = [c for c in nb.cells if c.cell_type != "markdown"]
    assert course.recognise(nb, by_number) is None


# -- lesson 2 -------------------------------------------------------------------

def _q1_right():
    kd, kp, ki = np.poly([-3.0, -3.0, -3.0])[1:]
    info = linear.error_step_info(kd, kp, ki)
    return {"kd1": kd, "kp1": kp, "ki1": ki, "peak1": info["Peak"],
            "settling1": info["SettlingTime"]}


def test_lesson2_right_answers_pass_every_check(editions):
    stem = "02-error-dynamics"
    assert not failures(checks(editions, stem, "triple_pole", _q1_right()))
    import control as ct
    T = np.linspace(0, 40, 4001)
    sim = ct.forced_response(linear.error_tf(12, 21, 10), T, 0.1 * T).outputs[-1]
    assert not failures(checks(editions, stem, "ramp",
                               {"ramp_final": 0.1 / 10, "ramp_sim": float(sim)}))


@pytest.mark.slow
def test_lesson2_moving_arm_right_and_too_low(editions):
    # the hidden test simulates: a = 16 (triple pole at -16) is below 1e-4 rad,
    # a = 2 is not (lesson 2's solution prints both)
    stem = "02-error-dynamics"
    good = {"kd": 48.0, "kp": 768.0, "ki": 4096.0}
    assert not failures(checks(editions, stem, "moving_arm", {"gains3": good}))
    low = failures(checks(editions, stem, "moving_arm",
                          {"gains3": {"kd": 6.0, "kp": 12.0, "ki": 8.0}}))
    assert len(low) == 1 and "not below 1e-4" in low[0] and "raise them" in low[0]


@pytest.mark.parametrize("question, change, named", [
    ("triple_pole", {"kd1": -9.0, "kp1": 27.0, "ki1": -27.0}, "wrong sign"),
    ("triple_pole", {"ki1": 9.0}, "ki1 = 9 is not the constant coefficient"),
    ("triple_pole", {"kp1": 9.0}, "kp1 = 9 is not the s coefficient"),
    ("triple_pole", {"peak1": linear.error_step_info(12, 21, 10)["Peak"]},
     "the value for the paper's gains"),
    ("ramp", {"ramp_final": -0.01}, "wrong sign"),
    ("ramp", {"ramp_final": 0.1 / 21}, "c/kp"),
    ("ramp", {"ramp_final": 0.0}, "constant delta"),
    ("ramp", {"ramp_final": float("inf")}, "not finite"),
    ("ramp", {"ramp_sim": 0.0}, "ct.forced_response"),
    ("moving_arm", {"gains3": {"kd": 2.0, "kp": 100.0, "ki": 10.0}}, "complex poles"),
    ("moving_arm", {"gains3": {"kd": 1.0, "kp": 1.0, "ki": 2.0}}, "unstable"),
    ("moving_arm", {"gains3": (48, 768, 4096)}, "must be a dict"),
])
def test_lesson2_wrong_answers_are_named(editions, question, change, named):
    right = dict(_q1_right(), ramp_final=0.01, ramp_sim=0.01)
    env = {**right, **change}
    msgs = failures(checks(editions, "02-error-dynamics", question, env))
    assert msgs, f"{change} passed every check of {question}"
    assert any(named in m for m in msgs), msgs


@pytest.mark.parametrize("question, names", [
    ("triple_pole", ["kd1", "peak1"]), ("ramp", ["ramp_final", "ramp_sim"]),
    ("moving_arm", ["gains3"])])
def test_lesson2_blank_answers_say_what_is_missing(editions, question, names):
    env = {k: ... for k in ("kd1", "kp1", "ki1", "peak1", "settling1",
                            "ramp_final", "ramp_sim", "gains3")}
    results = checks(editions, "02-error-dynamics", question, env)
    assert all(not ok for ok, _ in results)
    text = " ".join(m for _, m in results)
    for n in names:
        assert f"{n}" in text and "not set" in text


# -- lesson 3 -------------------------------------------------------------------

def test_lesson3_right_answers_pass_every_check(editions):
    from manipctl import design
    stem = "03-gain-design"
    assert not failures(checks(editions, stem, "largest_ki", {"ki_max1": 2.0 * 3.0}))
    kd, kp, ki = np.poly([-2.0, -2.0, -2.0])[1:]
    report = design.verify_gains(kd, kp, ki, disturbance=(2.0, -1.0))
    assert not failures(checks(editions, stem, "triple_pole_design",
                               {"g2": {"kd": kd, "kp": kp, "ki": ki}, "report2": report}))
    assert not failures(checks(editions, stem, "lyapunov_routh",
                               {"stable3": True, "sign_changes3": 0}))


@pytest.mark.parametrize("question, env, named", [
    ("largest_ki", {"ki_max1": 5.0}, "kd + kp"),
    ("largest_ki", {"ki_max1": 1.5}, "kp / kd"),
    ("largest_ki", {"ki_max1": -6.0}, "positive"),
    ("largest_ki", {"ki_max1": 7.0}, "not the stability boundary"),
    ("largest_ki", {"ki_max1": ...}, "not set"),
    ("triple_pole_design", {"g2": {"kd": -6.0, "kp": 12.0, "ki": -8.0}}, "wrong sign"),
    ("triple_pole_design", {"g2": {"kd": 6.0, "kp": 12.0, "ki": 2.0}},
     "g2['ki'] = 2 is not the constant coefficient"),
    ("triple_pole_design", {"g2": ..., "report2": ...}, "not set"),
    ("triple_pole_design", {"g2": {"kd": 6.0, "kp": 12.0, "ki": 8.0},
                            "report2": "stable"}, "store what design.verify_gains returns"),
    ("lyapunov_routh", {"stable3": False, "sign_changes3": 2}, "stable3 = False"),
    ("lyapunov_routh", {"stable3": True, "sign_changes3": 2}, "each sign change"),
    ("lyapunov_routh", {"stable3": "yes", "sign_changes3": 0}, "True or False"),
])
def test_lesson3_wrong_answers_are_named(editions, question, env, named):
    msgs = failures(checks(editions, "03-gain-design", question, env))
    assert msgs, f"{env} passed every check of {question}"
    assert any(named in m for m in msgs), msgs


# -- the command line --------------------------------------------------------------

def _cli(*args):
    return subprocess.run([sys.executable, "-m", "manipctl", "course", *args],
                          capture_output=True, text=True)


@pytest.mark.parametrize("args, says", [
    (["editions", "OUT", "--only", "99"], "no lesson '99'"),
    (["editions", "OUT", "--lessons", "/nonexistent-lessons"], "no lesson folder"),
    (["grade", "/nonexistent-subs", "--out", "x.csv"], "no such folder"),
    (["grade", "EMPTY", "--out", "x.csv"], "no notebook"),
    (["grade", "EMPTY", "--out", "x.txt"], "x.txt"),
])
def test_cli_refusals_are_one_line(tmp_path, args, says):
    (tmp_path / "EMPTY").mkdir()
    args = [str(tmp_path / a) if a in ("OUT", "EMPTY") else a for a in args]
    proc = _cli(*args)
    assert proc.returncode == 2, proc.stderr
    assert says in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert "Traceback" not in proc.stderr


def _paste(student, teacher, keep=None):
    """The student edition with the teacher's solutions pasted into its answer cells.

    `keep` maps an answer index to replacement text (a written wrong answer).
    """
    nb = nbformat.read(student, 4)
    sols = [c.source for c in nbformat.read(teacher, 4).cells
            if "otter_assign_solution_cell" in c.metadata.get("tags", [])]
    answers = [c for c in nb.cells if "otter_answer_cell" in c.metadata.get("tags", [])]
    for k, (cell, sol) in enumerate(zip(answers, sols)):
        cell.source = (keep or {}).get(k, sol)
    return nb


@pytest.mark.slow
def test_grade_a_folder_of_full_partial_and_empty(editions, tmp_path):
    stem = "02-error-dynamics"
    subs = tmp_path / "subs"
    subs.mkdir()
    st, te = editions / f"{stem}-student.ipynb", editions / f"{stem}-teacher.ipynb"
    nbformat.write(_paste(st, te), subs / "alice_final.ipynb")
    # partial: exercise 1 right, 2 with the wrong sign (its simulation right),
    # 3 left as handed out
    partial = _paste(st, te, keep={
        1: "c = 0.1\nTr = np.linspace(0, 40, 4001)\nramp_final = -c / 10\n"
           "ramp = ct.forced_response(G, Tr, c * Tr)\nramp_sim = float(ramp.outputs[-1])\n",
        2: "gains3 = ...\n"})
    nbformat.write(partial, subs / "carol-v2.ipynb")
    (subs / "bob.ipynb").write_bytes(st.read_bytes())          # handed in untouched
    out = tmp_path / "scores.csv"
    fb = tmp_path / "feedback"
    proc = subprocess.run(
        [sys.executable, "-m", "manipctl", "course", "grade", str(subs), "--out", str(out),
         "--autograders", str(editions), "--feedback", str(fb)],
        capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with open(out, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["submission", "lesson", "score", "max_score"]
    # points: exercise 1 = 3 (3 checks), 2 = 2 (2 checks), 3 = 2 (2 checks), a point
    # a check; carol passes exercise 1 (3) and the hidden simulation check of 2 (1)
    assert rows == [
        {"submission": "alice_final.ipynb", "lesson": stem, "score": "7", "max_score": "7"},
        {"submission": "bob.ipynb", "lesson": stem, "score": "0", "max_score": "7"},
        {"submission": "carol-v2.ipynb", "lesson": stem, "score": "4", "max_score": "7"},
    ]
    progress = [ln for ln in proc.stderr.splitlines() if ln.startswith("course grade: [")]
    assert len(progress) == 3 and all(stem in ln for ln in progress)
    carol = (fb / "carol-v2.txt").read_text()
    assert "ramp: " in carol and "wrong sign" in carol and "gains3 not set" in carol
    assert "triple_pole" not in carol
    assert (fb / "alice_final.txt").read_text().strip() == ""
    assert "kd1, kp1, ki1 not set yet" in (fb / "bob.txt").read_text()


def test_grading_kernels_use_private_ipc_sockets():
    # Regression: otter's TCP kernels hung a grading under load (kernel idle,
    # client waiting); for the time of a grading its config asks for IPC
    # sockets and a cell backstop, and is put back afterwards.
    import otter.execute as oe

    with course._private_kernels():
        c = oe.Config()
        assert c.KernelManager.transport == "ipc"
        assert c.ExecutePreprocessor.timeout == course.CELL_TIMEOUT
    assert "transport" not in oe.Config().KernelManager

"""Graded exercises of lessons 8-11 (otter-grader): right, blank and wrong answers.

The checks are the test files of each lesson's autograder zip -- the very
files otter-grader grades with, hidden tests included -- run here against
answers written in this file:

* the right ones, derived here independently of the lessons' solution cells
  (law (a) written out again, Routh's kd kp, a fresh simulation or sweep);
* each blanked (``...``, as the student edition hands it out): every check
  of the question fails and says which variable is not set;
* plausible wrong ones (wrong sign, a law without its integral, the gains
  of the wrong arm, the wrong choice of a conceptual question): a check
  fails with a message naming the mistake.

That the teacher's solutions, pasted in, score full marks is shown by the
lesson's one execution (the docs build's, shared with the notebook tests:
``tests/conftest.py``): its last cell, which otter-grader leaves out of the
editions, runs every check on the solutions as the grading does
(:func:`manipctl.course.check_solutions`), and the slow test here holds the
checks it passed against the autograder's test files.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

import nbformat
import numpy as np
import pytest
# otter-grader comes with the `course` extra, part of the development install
from otter.test_files.exception_test import ExceptionTestFile

import manipctl as mc
from manipctl import course

ROOT = Path(__file__).resolve().parent.parent
LESSONS_B = ("08-your-own-law", "09-three-link", "10-robustness", "11-real-robot")
#: The conceptual question of each lesson: a choice with a written answer key.
CONCEPTUAL = {"08-your-own-law": "gravity_payload", "09-three-link": "setpoint_offset",
              "10-robustness": "own_law", "11-real-robot": "payload_sensitivity"}


@pytest.fixture(scope="module")
def editions(tmp_path_factory):
    out = tmp_path_factory.mktemp("editions-b")
    course.write_editions(out, only=list(LESSONS_B))
    return out


def _zip(editions, stem):
    return zipfile.ZipFile(editions / "autograder" / f"{stem}-autograder.zip")


def questions(editions, stem):
    with _zip(editions, stem) as zf:
        return sorted(Path(n).stem for n in zf.namelist()
                      if n.startswith("tests/") and n.endswith(".py"))


def checks(editions, stem, question, env):
    """Run one question's tests (hidden ones too): ``[(passed, message), ...]``."""
    with _zip(editions, stem) as zf:
        text = zf.read(f"tests/{question}.py").decode()
    tf = ExceptionTestFile.from_string(text, path=f"{question}.py")
    tf.run(dict(env))
    return [(r.passed, course._short(r.message)) for r in tf.test_case_results]


def failures(results):
    return [m for ok, m in results if not ok]


# -- the editions ----------------------------------------------------------------

@pytest.mark.parametrize("stem", LESSONS_B)
def test_editions_public_and_hidden_checks_and_answer_keys(editions, stem):
    qs = questions(editions, stem)
    assert len(qs) >= 2 and CONCEPTUAL[stem] in qs, qs
    with _zip(editions, stem) as zf:
        texts = {q: zf.read(f"tests/{q}.py").decode() for q in qs}
    assert any("hidden=True" in t for t in texts.values()), "no hidden test"
    student = nbformat.read(editions / f"{stem}-student.ipynb", 4)
    teacher = nbformat.read(editions / f"{stem}-teacher.ipynb", 4)
    # the student edition: answers blanked, public tests only, no test code,
    # no answer key, no self-check cell
    st_tests = " ".join(student.metadata["otter"]["tests"].values())
    assert "hidden=True" not in st_tests and "_hidden" not in st_tests
    assert sum('grader.check("' in c.source for c in student.cells) == len(qs)
    for c in student.cells:
        assert "def test_" not in c.source and "Answer key" not in c.source
        assert "check_solutions" not in c.source and "# SOLUTION" not in c.source
        assert c.cell_type != "raw"
    tags = [t for c in student.cells for t in c.metadata.get("tags", [])]
    assert "solution" not in tags and tags.count("exercise") == len(qs)
    # the teacher edition: the written answer key of the conceptual question
    keys = [c for c in teacher.cells if c.cell_type == "markdown"
            and "Answer key" in c.source]
    assert keys and all(len(c.source) > 300 for c in keys), "a written answer key"
    assert not any("check_solutions" in c.source for c in teacher.cells)


@pytest.mark.slow
@pytest.mark.timeout(3600)
@pytest.mark.parametrize("stem", LESSONS_B)
def test_teacher_solutions_pass_every_check_in_the_lessons_run(editions, stem,
                                                               executed_notebooks):
    # The lesson's one execution ends with check_solutions(globals()): its
    # output names every check it passed; they must be every test function
    # of the autograder (public and hidden), so the solutions score full marks.
    path = ROOT / "notebooks" / f"{stem}.md"
    stored, error = executed_notebooks[path]
    assert not error, f"{stem} failed to execute (a solution failing a check?):\n{error[-3000:]}"
    nb = nbformat.read(stored, as_version=4)
    text = "".join(o.get("text", "") for c in nb.cells if "check_solutions(" in c.source
                   for o in c.get("outputs", []))
    passed = set(re.findall(r"^passed: (test_\w+)$", text, re.M))
    with _zip(editions, stem) as zf:
        defined = set(re.findall(r"^def (test_\w+)\(", " ".join(
            zf.read(n).decode() for n in zf.namelist() if n.startswith("tests/")), re.M))
    assert defined and passed == defined, (sorted(defined - passed), sorted(passed - defined))


@pytest.mark.parametrize("stem", LESSONS_B)
def test_blank_answers_say_what_is_missing(editions, stem):
    for q in questions(editions, stem):
        with _zip(editions, stem) as zf:
            text = zf.read(f"tests/{q}.py").decode()
        names = set()
        for args in re.findall(r"^def test_\w+\(([^)]*)\)", text, re.M):
            names |= {a.strip() for a in args.split(",") if a.strip()}
        results = checks(editions, stem, q, {n: ... for n in names})
        assert results and all(not ok for ok, _ in results), (q, results)
        for ok, msg in results:
            assert "not set" in msg or "not a law" in msg, (q, msg)


# -- lesson 8 -------------------------------------------------------------------------

def _law_a(name="law-a-here", sign=1.0, rate_sign=1.0, integral=True, ki_factor=True):
    """Law (a) written out here (eq. 2-3), or a plausible wrong variant of it."""
    states = ("z",) if integral else ()

    @mc.control_law(name=name, gains={"kd": 12.0, "kp": 21.0, "ki": 10.0}, states=states)
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        integ = (k.ki if ki_factor else 1.0) * xc if integral else 0.0
        v = ddqd + k.kd * (dqd - dq) + k.kp * (qd - q) + sign * integ
        return arm.mass(q) @ v + arm.coriolis(q, dq) @ dq + arm.gravity(q)

    if integral:
        @law.rate
        def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return rate_sign * (qd - q)
    return law


def _with_model(law, num=(1.0, 0.0), order=3):
    import control as ct

    @law.linear_model
    def _(gains, **options):
        den = [1.0, gains["kd"], gains["kp"], gains["ki"]][:order + 1]
        return ct.tf(list(num), den)
    return law


@pytest.fixture(scope="module")
def lesson8_right():
    pd = mc.sweep("pd-gravity", gains={"kp": 100.0, "kd": 20.0},
                  payloads=[0.0, 0.25, 0.5, 1.0], t_final=15.0, progress=False)

    @mc.control_law(name="computed-torque-pd", gains={"kp": 25.0, "kd": 10.0})
    def ct_pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        v = ddqd + k.kd * (dqd - dq) + k.kp * (qd - q)
        return arm.mass(q) @ v + arm.coriolis(q, dq) @ dq + arm.gravity(q)

    ctr = mc.sweep(ct_pd, gains={"kp": 100.0, "kd": 20.0}, payloads=[0.0, 0.25, 0.5, 1.0],
                   t_final=15.0, progress=False)
    return {"my_inverse_dynamics": _with_model(_law_a()), "sw_pd": pd, "sw_ct": ctr,
            "answer2": "b",
            # Routh: the s^1 entry (kd kp - ki)/kd vanishes at ki = kd kp
            "ki_boundary3": 12.0 * 21.0}


def test_lesson8_right_answers_pass_every_check(editions, lesson8_right):
    for q in questions(editions, "08-your-own-law"):
        assert not failures(checks(editions, "08-your-own-law", q, lesson8_right)), q


def test_lesson8_answer_b_is_what_the_sweeps_show(lesson8_right):
    # the key of the conceptual question, from the sweeps themselves: computed
    # torque exact without payload, PD + G not; from 0.25 kg within a factor 2
    pd = lesson8_right["sw_pd"].max_abs_error_last.max(axis=1)
    ctr = lesson8_right["sw_ct"].max_abs_error_last.max(axis=1)
    assert ctr[0] < 1e-6 < 1e-3 < pd[0]
    assert np.all((0.5 < pd[1:] / ctr[1:]) & (pd[1:] / ctr[1:] < 2))
    assert np.all(np.diff(ctr) > 0)


LESSON8_WRONG = [
    ("integral_law", {"my_inverse_dynamics": "law"}, "must be a law"),
    ("integral_law", {"my_inverse_dynamics": _law_a(integral=False)}, "without the integral"),
    ("integral_law", {"my_inverse_dynamics": _law_a(sign=-1.0)}, "wrong sign"),
    ("integral_law", {"my_inverse_dynamics": _law_a(rate_sign=-1.0)},
     "the rate has the wrong sign"),
    ("integral_law", {"my_inverse_dynamics": _law_a(ki_factor=False)}, "not ki * z"),
    ("gravity_payload", {"answer2": "c"}, "not in the model"),
    ("gravity_payload", {"answer2": "a"}, "only without payload"),
    ("gravity_payload", {"answer2": "e"}, 'one of "a" to "d"'),
    ("linear_model", {"my_inverse_dynamics": _law_a()}, "no linear model declared"),
    ("linear_model", {"my_inverse_dynamics": _with_model(_law_a(), num=(1.0,), order=2)},
     "without the integral"),
    ("linear_model", {"my_inverse_dynamics": _with_model(_law_a(), num=(1.0,))},
     "the zero s = 0"),
    ("linear_model", {"ki_boundary3": 33.0}, "kd + kp"),
    ("linear_model", {"ki_boundary3": 200.0}, "(kd kp - ki) / kd"),
]


@pytest.mark.parametrize("question, change, named", LESSON8_WRONG,
                         ids=[f"{q}-{n[:20]}" for q, _, n in LESSON8_WRONG])
def test_lesson8_wrong_answers_are_named(editions, lesson8_right, question, change, named):
    env = {**lesson8_right, **change}
    msgs = failures(checks(editions, "08-your-own-law", question, env))
    assert msgs, f"{change} passed every check of {question}"
    assert any(named in m for m in msgs), msgs

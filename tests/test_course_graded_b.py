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

from .test_course_grading import checks, failures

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


#: Every graded lesson (its master defines otter's test cells).
GRADED = tuple(sorted(p.stem for p in (ROOT / "notebooks").glob("[0-9][0-9]-*.md")
                      if "# BEGIN TESTS" in p.read_text(encoding="utf-8")))


def test_every_lesson_is_graded_and_checks_its_solutions():
    lessons = sorted(p.stem for p in (ROOT / "notebooks").glob("[0-9][0-9]-*.md"))
    assert list(GRADED) == lessons
    for stem in GRADED:
        text = (ROOT / "notebooks" / f"{stem}.md").read_text(encoding="utf-8")
        assert "check_solutions(globals())" in text, stem


@pytest.mark.slow
@pytest.mark.timeout(3600)
@pytest.mark.parametrize("stem", GRADED)
def test_teacher_solutions_pass_every_check_in_the_lessons_run(stem, executed_notebooks):
    # The lesson's one execution (shared with the docs build) ends with
    # check_solutions(globals()): its output names every check it passed;
    # they must be every test function of the lesson's test cells (otter's
    # public and hidden tests are those cells), so the solutions score full
    # marks without executing the lesson a second time.
    path = ROOT / "notebooks" / f"{stem}.md"
    stored, error = executed_notebooks[path]
    assert not error, f"{stem} failed to execute (a solution failing a check?):\n{error[-3000:]}"
    nb = nbformat.read(stored, as_version=4)
    text = "".join(o.get("text", "") for c in nb.cells if "check_solutions(" in c.source
                   for o in c.get("outputs", []))
    passed = set(re.findall(r"^passed: (test_\w+)$", text, re.M))
    defined = set(re.findall(r"^def (test_\w+)\(", path.read_text(encoding="utf-8"), re.M))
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


# -- progress on long work ----------------------------------------------------------

def test_grading_says_which_submission_runs_and_how_long_it_took(tmp_path, monkeypatch,
                                                                 capsys):
    # A folder of two submissions, one not recognised, one of lesson 8 (its
    # grading, an execution of the lesson, replaced by a stand-in that takes
    # a known time): one line each on stderr, numbered, with the score and
    # the time taken.
    import io
    import time

    subs = tmp_path / "subs"
    subs.mkdir()
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("no title here")]
    nbformat.write(nb, subs / "a-unknown.ipynb")
    nb8 = nbformat.v4.new_notebook(metadata={"manipctl": {"lesson": "08-your-own-law"}})
    nbformat.write(nb8, subs / "b-lesson8.ipynb")
    ag = tmp_path / "ag"
    (ag / "autograder").mkdir(parents=True)
    (ag / "autograder" / "08-your-own-law-autograder.zip").write_bytes(b"stand-in")

    def fake_grade(path, autograder, lesson=""):
        time.sleep(1.2)
        return course.Grade(Path(path).name, lesson, 5.0, 7.0, {})

    monkeypatch.setattr(course, "grade_notebook", fake_grade)
    course.grade_folder(subs, tmp_path / "scores.csv", autograders=ag)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("course grade")]
    assert len(lines) == 2, lines
    assert lines[0].startswith("course grade: [1/2] a-unknown.ipynb: not graded: lesson not "
                               "recognised"), lines[0]
    m = re.fullmatch(r"course grade: \[2/2\] b-lesson8\.ipynb: 08-your-own-law 5/7 in (\d+) s",
                     lines[1])
    assert m and int(m.group(1)) >= 1, lines[1]

    buf = io.StringIO()
    course.write_editions(tmp_path / "ed", only=["8"], progress=buf)
    assert re.fullmatch(r"course editions: 08-your-own-law: student, teacher, autograder "
                        r"in \d+\.\d s\n", buf.getvalue()), buf.getvalue()


def _failing(editions, stem, question, env, named):
    msgs = failures(checks(editions, stem, question, env))
    assert msgs, f"{sorted(env)} passed every check of {question}"
    assert any(named in m for m in msgs), msgs


# -- lesson 9 -------------------------------------------------------------------------

D3 = np.array([1.0, 0.5, 0.2])
#: Lesson 9's right answers, derived here: at rest kp (q_d - q) + d = 0, so
#: q - q_d = d / kp; the stretched arm (0, 0) maximises cond D (checked below).
LESSON9_RIGHT = {"offset1": D3 / 100.0, "why1": "a", "worst2": (0.0, 0.0)}


def test_lesson9_worst_configuration_is_the_stretched_arm():
    arm3 = mc.planar_arm(3)
    g = np.linspace(-np.pi, np.pi, 31)
    cond = np.array([[np.linalg.cond(arm3.mass(np.array([0.0, a, b]))) for a in g] for b in g])
    k = np.unravel_index(np.argmax(cond), cond.shape)
    assert (g[k[1]], g[k[0]]) == (0.0, 0.0) or np.allclose((g[k[1]], g[k[0]]), 0, atol=1e-12)


@pytest.mark.parametrize("question", ["setpoint_offset", "worst_configuration"])
def test_lesson9_right_answers_pass_every_check(editions, question):
    assert not failures(checks(editions, "09-three-link", question, LESSON9_RIGHT))


@pytest.mark.slow     # the hidden check simulates the 3-link arm
def test_lesson9_retune_right_and_too_low(editions):
    # 400 = 4 x the 2-link gain: well beyond D11(0)'s growth, meets the spec;
    # 101 is the 2-link gain (which misses it, lesson 9's checks) nudged up
    assert not failures(checks(editions, "09-three-link", "retune", {"kp3": 400.0}))
    _failing(editions, "09-three-link", "retune", {"kp3": 101.0}, "above the 0.02 rad spec")


LESSON9_WRONG = [
    ("setpoint_offset", {"offset1": -D3 / 100.0}, "wrong sign"),
    ("setpoint_offset", {"offset1": np.linalg.solve(
        mc.planar_arm(3).mass(np.array([0.3, -0.2, 0.1])), D3) / 100.0}, "D does not enter"),
    ("setpoint_offset", {"offset1": D3}, "balanced by kp"),
    ("setpoint_offset", {"offset1": D3[:2] / 100.0}, "one number per joint"),
    ("setpoint_offset", {"offset1": D3 / 100.0 + 2e-5}, "to 1e-6 rad"),
    ("setpoint_offset", {"why1": "b"}, "takes only G"),
    ("setpoint_offset", {"why1": "d"}, "zero at rest"),
    ("worst_configuration", {"worst2": (np.pi, 0.0)}, "folded arm"),
    ("worst_configuration", {"worst2": (1.0, -1.0)}, "search the whole grid"),
    ("worst_configuration", {"worst2": 0.0}, "a pair (q2, q3)"),
    ("retune", {"kp3": 100.0}, "not above the 2-link gain"),
    ("retune", {"kp3": -400.0}, "a gain is positive"),
]


@pytest.mark.parametrize("question, change, named", LESSON9_WRONG,
                         ids=[f"{q}-{n[:20]}" for q, _, n in LESSON9_WRONG])
def test_lesson9_wrong_answers_are_named(editions, question, change, named):
    if question == "retune":      # the public checks only (the hidden one simulates)
        msgs = [m for ok, m in checks(editions, "09-three-link", question, change) if not ok]
        assert any(named in m for m in msgs), msgs
        return
    _failing(editions, "09-three-link", question, {**LESSON9_RIGHT, **change}, named)


# -- lesson 10 ------------------------------------------------------------------------

def _pd_gravity_ff(sign=1.0, ff=True, grav=True, swap=False):
    @mc.control_law(name="pd-gravity-ff", gains={"kp": 100.0, "kd": 20.0})
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        kp, kd = (k.kd, k.kp) if swap else (k.kp, k.kd)
        u = sign * (kp * (qd - q) + kd * (dqd - dq))
        if ff:
            u = u + arm.mass(q) @ ddqd
        if grav:
            u = u + arm.gravity(q)
        return u
    return law


def _stand_in_grid(law="pd-gravity-ff"):
    """A Dataset shaped as the lesson's grid (4 payloads x 4 disturbances), for
    the checks that read only its shape and attributes."""
    import xarray as xr

    return xr.Dataset({"max_abs_error_last": (("payload", "disturbance", "joint"),
                                              np.zeros((4, 4, 2)))},
                      coords={"payload": [0.0, 0.5, 1.0, 2.0], "disturbance": [0, 1, 2, 3],
                              "joint": [1, 2]}, attrs={"law": law})


LESSON10_WRONG = [
    ("payload_tolerance", {"first_above1": 0.0}, "without payload"),
    ("payload_tolerance", {"first_above1": 0.5}, "not one of the grid's payloads"),
    ("own_law", {"pd_gravity_ff": _pd_gravity_ff(ff=False)}, "feedforward D(q) ddqd is missing"),
    ("own_law", {"pd_gravity_ff": _pd_gravity_ff(grav=False)}, "gravity compensation"),
    ("own_law", {"pd_gravity_ff": _pd_gravity_ff(sign=-1.0)}, "wrong sign"),
    ("own_law", {"pd_gravity_ff": mc.get_law("pd-gravity")}, "plain PD + gravity"),
    ("own_law", {"pd_gravity_ff": _pd_gravity_ff(swap=True)}, "not D ddqd"),
    ("own_law", {"ds_ff": _stand_in_grid("inverse-dynamics")}, "pass law=pd_gravity_ff"),
    ("own_law", {"lost2": "c"}, "feedforward does not answer a disturbance"),
    ("own_law", {"lost2": "d"}, "no member diverged"),
    ("initial_states", {"gap3": 0.0}, "compare a start with itself"),
    ("initial_states", {"gap3": 0.02}, "member by member"),
    ("initial_states", {"worst3": 0.001}, "maximum over every member"),
]


@pytest.mark.parametrize("question, change, named", LESSON10_WRONG,
                         ids=[f"{q}-{n[:20]}" for q, _, n in LESSON10_WRONG])
def test_lesson10_wrong_answers_are_named(editions, question, change, named):
    # the public checks (the hidden ones run the grid's closed loops again:
    # the slow test below)
    env = {"first_above1": 1.0, "pd_gravity_ff": _pd_gravity_ff(), "ds_ff": _stand_in_grid(),
           "lost2": "a", "gap3": 1e-3, "worst3": 0.3, **change}
    with _zip(editions, "10-robustness") as zf:
        text = zf.read(f"tests/{question}.py").decode()
    public = ExceptionTestFile.from_string(text, path=f"{question}.py")
    public.test_cases = [tc for tc in public.test_cases if not tc.hidden]
    public.run(env)
    msgs = [course._short(r.message) for r in public.test_case_results if not r.passed]
    assert any(named in m for m in msgs), msgs


@pytest.mark.slow     # the lesson's grid (16 closed loops) on Dask, and the hidden checks
def test_lesson10_right_answers_pass_every_check(editions):
    from distributed import Client, LocalCluster

    from manipctl.grid.config import parse_config
    from manipctl.grid.run import run_grid

    grid = (ROOT / "notebooks" / "10-robustness.md").read_text(encoding="utf-8")
    grid = re.search(r'GRID = """(.*?)"""', grid, re.S).group(1)
    law = _pd_gravity_ff()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        ds_ff = run_grid(parse_config(grid, source="test"), client=client, law=law)
    # first payload above 0.01 rad for law (b), from mc.sweep here: 0 kg leaves
    # about 2e-3 rad, 1 kg about 0.3 rad
    sw = mc.sweep("lyapunov", payloads=[0.0, 1.0], disturbances=[(1.0, 0.5)] * 2,
                  t_final=10.0, progress=False)
    worst = sw.max_abs_error_last.max(axis=1)
    assert worst[0] < 0.01 < worst[1]
    # worst member of law (a) over the two starts (2 kg, d = (6, 3)), and the
    # gap between the starts from the same two runs (an upper bound's check)
    runs = [mc.simulate("inverse-dynamics", disturbance=(6.0, 3.0), payload=2.0, t_final=10.0,
                        initial_state=x0, engine="fast").summary(last=2.0)["max_abs_error_last"]
            for x0 in ((0, 0, 0, 0), (0.5, -0.5, 0, 0))]
    worst3 = float(max(np.max(r) for r in runs))
    gap3 = float(abs(np.max(runs[0]) - np.max(runs[1])))
    env = {"first_above1": 1.0, "pd_gravity_ff": law, "ds_ff": ds_ff, "lost2": "a",
           "gap3": max(gap3, 1e-9), "worst3": worst3}
    for q in questions(editions, "10-robustness"):
        assert not failures(checks(editions, "10-robustness", q, env)), q
    _failing(editions, "10-robustness", "payload_tolerance", {"first_above1": 2.0},
             "first exceeds 0.01 rad at 1 kg")


# -- lesson 11 ------------------------------------------------------------------------

#: Peaks of PD + gravity started on the reference (N m), to the 0.1 N m the
#: lesson prints them with: within every assumed limit.
PD_PEAK_ON_REFERENCE = np.array([2.7, 43.6, 6.7, 0.1, 0.1, 0.1])
LESSON11_PUBLIC = {"kp1": 200.0, "wrist_peak1": 100.0, "pd_peak2": PD_PEAK_ON_REFERENCE,
                   "pd_fits2": True, "why3": "a"}


def _public(editions, stem, question, env):
    with _zip(editions, stem) as zf:
        text = zf.read(f"tests/{question}.py").decode()
    tf = ExceptionTestFile.from_string(text, path=f"{question}.py")
    tf.test_cases = [tc for tc in tf.test_cases if not tc.hidden]
    tf.run(env)
    return [(r.passed, course._short(r.message)) for r in tf.test_case_results]


def test_lesson11_public_checks_pass_the_right_answers(editions):
    for q in questions(editions, "11-real-robot"):
        assert not failures(_public(editions, "11-real-robot", q, LESSON11_PUBLIC)), q


LESSON11_WRONG = [
    ("retune_pd", {"kp1": 100.0}, "misses the spec on the Puma"),
    ("retune_pd", {"wrist_peak1": 10.0}, "the whole run"),
    ("start_on_reference", {"pd_peak2": np.array([3.0, 60.0, 20.0, 50.0, 5.0, 50.0])},
     "start on the reference"),
    ("start_on_reference", {"pd_fits2": False}, "all within"),
    ("start_on_reference", {"pd_fits2": "yes"}, "True or False"),
    ("start_on_reference", {"pd_peak2": PD_PEAK_ON_REFERENCE[:2]}, "one peak per joint"),
    ("payload_sensitivity", {"why3": "b"}, "never knows the payload"),
    ("payload_sensitivity", {"why3": "d"}, "shoulder and the elbow"),
    ("payload_sensitivity", {"why3": "c"}, "stays bounded"),
]


@pytest.mark.parametrize("question, change, named", LESSON11_WRONG,
                         ids=[f"{q}-{n[:20]}" for q, _, n in LESSON11_WRONG])
def test_lesson11_wrong_answers_are_named(editions, question, change, named):
    msgs = failures(_public(editions, "11-real-robot", question, {**LESSON11_PUBLIC, **change}))
    assert any(named in m for m in msgs), msgs


@pytest.mark.slow     # the hidden checks simulate the Puma (6 joints, block engine)
def test_lesson11_hidden_checks_right_and_wrong(editions):
    from manipctl import linear

    puma = mc.arm("puma560")
    qd0, dqd0, _ = mc.paper_reference(6).evaluate(0.0)
    run = mc.simulate("pd-gravity", arm=puma, initial_state=np.concatenate([qd0, dqd0]),
                      t_final=2.0 + 2 * np.pi)
    dem = linear.torque_demand(run, arm=puma.with_limits(torque=[100, 100, 50, 10, 10, 10]))
    assert np.allclose(dem.peak, PD_PEAK_ON_REFERENCE, atol=0.05) and not dem.over
    env = {**LESSON11_PUBLIC, "pd_peak2": dem.peak,
           # from rest at q = 0 the PD torque on joints 4 and 6 at t = 0 is kp * 0.5 rad
           "wrist_peak1": 200.0 * 0.5}
    for q in questions(editions, "11-real-robot"):
        assert not failures(checks(editions, "11-real-robot", q, env)), q
    _failing(editions, "11-real-robot", "retune_pd", {**env, "kp1": 101.0},
             "above the 0.02 rad spec")
    _failing(editions, "11-real-robot", "start_on_reference",
             {**env, "pd_peak2": dem.peak * 1.1}, "started on the reference demands")


def test_check_solutions_runs_every_check_and_names_the_failures():
    import io

    def test_good(x):
        assert x == 1

    def test_bad(x, y):
        if y != 2:      # raised, not asserted: pytest rewrites asserts in this file
            raise AssertionError(f"y = {y}, not 2")

    def test_needs_z(z):
        pass

    out = io.StringIO()
    ns = {"x": 1, "y": 2, "z": 0, "test_good": test_good, "test_bad": test_bad,
          "test_not_a_function": 3}
    assert course.check_solutions(ns, out=out) == ["test_bad", "test_good"]
    assert out.getvalue() == "passed: test_bad\npassed: test_good\n"
    with pytest.raises(AssertionError) as err:
        course.check_solutions({**ns, "y": 5, "test_needs_z": test_needs_z},
                               out=io.StringIO())
    assert "test_bad: AssertionError: y = 5, not 2" in str(err.value)
    assert "test_good" not in str(err.value)
    with pytest.raises(AssertionError, match="test_needs_z: .*variables not defined: z"):
        course.check_solutions({"test_needs_z": test_needs_z}, out=io.StringIO())
    with pytest.raises(AssertionError, match="no check"):
        course.check_solutions({"x": 1}, out=io.StringIO())

"""Graded exercises of lesson 13 ("Which gains?"): right answers score full
marks, plausible wrong ones fail with a message naming the mistake.

As in ``test_course_grading``: the test files of the lesson's autograder
zip (hidden tests included) are run against answers derived here
independently -- the coefficients of (s + 2)^2 (s + 20) from ``np.poly``,
the delay margin from the gain crossover of L = (kd s^2 + kp s + ki) / s^3
found by a root finder -- and, end to end (slow), ``manipctl course grade``
grades the student edition with the teacher's solutions pasted in (full
marks) and one with the delay in degrees (that exercise's points lost,
the feedback naming degrees).
"""

import types

import nbformat
import numpy as np
import pytest
from scipy.optimize import brentq

import manipctl as mc
from manipctl import course

from .test_course_grading import checks, failures

STEM = "13-which-gains"
TUNED = {"kd": 26.1103, "kp": 153.135, "ki": 1273.84}   # what the lesson's search finds
PAPER = {"kd": 12.0, "kp": 21.0, "ki": 10.0}


@pytest.fixture(scope="module")
def editions(tmp_path_factory):
    out = tmp_path_factory.mktemp("editions13")
    course.write_editions(out, only=[STEM])
    return out


def _delay(g):
    # |L(jw)| = 1 at the gain crossover; the delay uses up 180 deg + arg L there
    def L(w):
        s = 1j * w
        return (g["kd"] * s**2 + g["kp"] * s + g["ki"]) / s**3
    wgc = brentq(lambda w: abs(L(w)) - 1.0, 1e-3, 1e4, xtol=1e-14)
    return (np.pi + np.angle(L(wgc))) / wgc, wgc


def _peak(gains, d, p):
    s = mc.simulate("inverse-dynamics", gains, disturbance=d, payload=p,
                    t_final=15.0, engine="fast").summary()
    return float(np.max(s["peak_abs_u"]))


def _rows():
    return {"tuned": mc.margins("inverse-dynamics", TUNED).joints[0]}


def test_student_edition_has_three_graded_answers(editions):
    student = nbformat.read(editions / f"{STEM}-student.ipynb", 4)
    answers = [c.source for c in student.cells
               if "otter_answer_cell" in c.metadata.get("tags", [])]
    assert len(answers) == 3 and all("..." in a and "SOLUTION" not in a for a in answers)
    assert not any("def test_" in c.source for c in student.cells)


def test_right_answers_pass_every_check(editions):
    kd, kp, ki = np.poly([-2.0, -2.0, -20.0])[1:]
    g1 = {"kd": kd, "kp": kp, "ki": ki}
    within = max(_peak(g1, (1.0, 0.5), p) for p in (0.0, 0.5, 1.0)) <= 60.0
    assert not failures(checks(editions, STEM, "scaled_poles",
                               {"g1": g1, "within1": within}))
    delay, _ = _delay(TUNED)
    assert not failures(checks(editions, STEM, "delay_margin",
                               {"delay2": delay, "rows": _rows()}))
    r = types.SimpleNamespace(gains=TUNED, start=PAPER)
    peak = _peak(TUNED, (1.0, 0.5), 1.75)
    assert peak > 60.0            # the tuned gains are over the limit already
    assert not failures(checks(editions, STEM, "unseen_scenario",
                               {"peak3": peak, "over3": peak > 60.0, "r": r}))


@pytest.mark.parametrize("question, env, named", [
    ("scaled_poles", {"g1": {"kd": 6.0, "kp": 12.0, "ki": 8.0}, "within1": True},
     "triple pole"),
    ("scaled_poles", {"g1": {"kd": -24.0, "kp": 84.0, "ki": -80.0}, "within1": True},
     "wrong sign"),
    ("scaled_poles", {"g1": {"kd": 24.0, "kp": 84.0, "ki": 40.0}, "within1": True},
     "g1['ki'] = 40 is not the constant coefficient"),
    ("scaled_poles", {"g1": {"kd": 24.0, "kp": 84.0, "ki": 80.0}, "within1": "yes"},
     "True or False"),
    ("scaled_poles", {"g1": ..., "within1": ...}, "not set"),
    ("delay_margin", {"delay2": "degrees"}, "in degrees"),
    ("delay_margin", {"delay2": "phase crossover"}, "phase crossover frequency"),
    ("delay_margin", {"delay2": "times"}, "tau = PM / w_gc"),
    ("delay_margin", {"delay2": -0.05}, "positive time"),
])
def test_wrong_answers_are_named(editions, question, env, named):
    rows = _rows()
    m = rows["tuned"]
    pm, wgc, wpc = (m[k] for k in ("phase_margin", "gain_crossover_frequency",
                                   "phase_crossover_frequency"))
    wrong = {"degrees": pm / wgc, "phase crossover": np.deg2rad(pm) / wpc,
             "times": np.deg2rad(pm) * wgc}
    env = {k: wrong.get(v, v) if isinstance(v, str) and k == "delay2" else v
           for k, v in env.items()}
    env["rows"] = rows
    msgs = failures(checks(editions, STEM, question, env))
    assert msgs, f"{env} passed every check of {question}"
    assert any(named in msg for msg in msgs), msgs


@pytest.mark.parametrize("case, named", [
    ("seen payload", "a payload the tuning saw"),
    ("2 kg", "the lesson's 2 kg payload"),
    ("paper gains", "the paper's gains"),
    ("inconsistent", "against the 60 N m limit"),
])
def test_unseen_scenario_mistakes_are_named(editions, case, named):
    r = types.SimpleNamespace(gains=TUNED, start=PAPER)
    d = (1.0, 0.5)
    peak = {"seen payload": _peak(TUNED, d, 1.0), "2 kg": _peak(TUNED, d, 2.0),
            "paper gains": _peak(PAPER, d, 1.75),
            "inconsistent": _peak(TUNED, d, 1.75)}[case]
    over = (peak <= 60.0) if case == "inconsistent" else (peak > 60.0)
    msgs = failures(checks(editions, STEM, "unseen_scenario",
                           {"peak3": peak, "over3": over, "r": r}))
    assert any(named in msg for msg in msgs), msgs


# The teacher's solutions scoring full marks is shown by the lesson's one
# execution (its check_solutions cell, tests/test_course_graded_b.py), not by
# executing the lesson again through otter-grader here; the grading of real
# submissions end to end is tests/test_course_grading.py's folder test.

"""Graded exercises of lesson 12: right, blank and wrong answers.

As in ``tests/test_course_grading.py``, the checks are run directly: the
test files of the lesson's autograder zip -- what otter-grader grades with,
hidden tests included -- against answers written here:

* the right answers, derived here independently: the reversal peak from
  the closed form of eq. 6's step response (the impulse response of
  1/((s+1)^2 (s+10)), by partial fractions) and D(q) of Table I at
  q_d(pi); the conceptual answer backed by the two runs it is about (the
  run without anti-windup settles: windup is not instability);
* each answer blanked (``...``, as the student edition hands it out) fails,
  saying which name is not set;
* plausible wrong answers (a step of Fc instead of 2 Fc, 1/D_22 instead
  of (D^-1)_22, no D^-1 at all; each wrong letter) fail with a message
  naming the mistake.
"""


import numpy as np
import pytest

import manipctl as mc
from manipctl import course

from .test_course_grading import checks as lesson_checks, failures

STEM = "12-motor-saturates"


@pytest.fixture(scope="module")
def editions(tmp_path_factory):
    out = tmp_path_factory.mktemp("editions")
    course.write_editions(out, only=[STEM])
    return out


def checks(editions, question, env):
    """Run one question's tests of this lesson (hidden ones too)."""
    return lesson_checks(editions, STEM, question, env)


def _step_peak():
    # eq. 6's step response is the impulse response of 1/((s+1)^2 (s+10)):
    # partial fractions A/(s+1) + B/(s+1)^2 + C/(s+10) with C = 1/81,
    # B = 1/9, A = -1/81: y(t) = -e^-t/81 + t e^-t/9 + e^-10t/81
    t = np.linspace(0, 15, 150001)
    y = -np.exp(-t) / 81 + t * np.exp(-t) / 9 + np.exp(-10 * t) / 81
    return np.abs(y).max()


def _dinv_and_d22():
    # q_d(pi) of the default reference (eq. 22: 0.5 sin(t), 0.5 sin(t + pi/2))
    q = np.array([0.5 * np.sin(np.pi), 0.5 * np.sin(np.pi + np.pi / 2)])
    D = mc.ArmParams().mass(q)
    return np.linalg.inv(D)[1, 1], D[1, 1]


def test_the_right_answers_pass_every_check(editions):
    dinv22, _ = _dinv_and_d22()
    peak = 2 * 0.5 * dinv22 * _step_peak()
    assert failures(checks(editions, "reversal_peak", {"peak1": peak})) == []
    assert failures(checks(editions, "why_windup", {"why2": "b"})) == []
    assert failures(checks(editions, "why_windup", {"why2": " B. "})) == []


def test_the_wrong_letters_are_refuted_by_the_runs():
    # d: the run without anti-windup settles (the last second within 1 mrad)
    w = mc.linear.windup_comparison(20.0, reference=mc.SetPoint((1.0, 0.5)),
                                    t_final=12.0)
    last = np.abs(w.plain.error[:, w.plain.t > 11.0]).max()
    assert last < 1e-3 and w.binds


@pytest.mark.parametrize("question, names", [("reversal_peak", ("peak1",)),
                                             ("why_windup", ("why2",))])
def test_blank_answers_say_what_is_missing(editions, question, names):
    got = failures(checks(editions, question, {n: ... for n in names}))
    assert got and all(any(f"{n} not set" in m for n in names) for m in got)


@pytest.mark.parametrize("value, named", [
    ("fc", "a step of 2 Fc"),
    ("one_over_d22", "1 / D_22"),
    ("no_dinv", "delta = D(q)^-1 d"),
])
def test_wrong_reversal_peaks_are_named(editions, value, named):
    dinv22, d22 = _dinv_and_d22()
    y = _step_peak()
    peak = {"fc": 0.5 * dinv22 * y, "one_over_d22": 2 * 0.5 * y / d22,
            "no_dinv": 2 * 0.5 * y}[value]
    got = failures(checks(editions, "reversal_peak", {"peak1": peak}))
    assert got and named in got[0], got


@pytest.mark.parametrize("letter, named", [("a", "same 20 N m"),
                                           ("c", "poles are unchanged"),
                                           ("d", "not instability"),
                                           ("e", "one letter")])
def test_wrong_letters_are_named(editions, letter, named):
    got = failures(checks(editions, "why_windup", {"why2": letter}))
    assert got and named in got[0], got

"""Graded exercises of lessons 1, 4, 5, 6 and 7: right, blank and wrong answers.

As in ``tests/test_course_grading.py`` (lessons 2 and 3), the checks are run
directly: the test files of each lesson's autograder zip -- what
otter-grader grades with, hidden tests included -- against answers written
here:

* the right answers, derived here (a closed form where there is one: the
  extremes of the eigenvalues of a 2x2 D(q2), the boundary-layer width
  eps d / (kd - ||d||); otherwise the run the exercise asks for, made here
  again, and the conceptual answers backed by a computation where one
  decides them: sympy for the wrong C, the overshoot of d_hat for the
  estimator speed) pass every check;
* each answer blanked (``...``, as the student edition hands it out) fails
  every check of its question, saying which name is not set;
* plausible wrong answers (wrong sign, wrong gain, the nominal arm instead
  of the payload, the first entry into a band instead of staying in it, a
  law without its Coriolis term, the mean mismatch instead of the largest,
  ...) fail with a message naming the mistake.

End to end (slow): each lesson's student edition with the teacher's
solutions pasted in scores full marks under ``course.grade_notebook`` --
one execution of each lesson, the only ones of this file.
"""


import nbformat
import numpy as np
import pytest

import manipctl as mc
from manipctl import course

from .test_course_grading import checks, failures

LESSONS = ("01-arm-model", "04-inverse-dynamics", "05-lyapunov",
           "06-discontinuous", "07-capstone")

#: Each question and the names its answer is stored in.
QUESTIONS = {
    "01-arm-model": {"payload_bounds": ("lam_min1", "lam_max1"),
                     "power": ("energy_gain2", "work2"),
                     "wrong_c": ("skew3", "energy3", "needs3")},
    "04-inverse-dynamics": {"proportional": ("mean_err1", "pred1"),
                            "residual_slope": ("amps2", "slope2", "single2"),
                            "payload_disturbance": ("resid3", "rejected3")},
    "05-lyapunov": {"estimator_speed": ("t_in1", "why1"),
                    "barbalat": ("vdot2", "dtilde2"),
                    "no_coriolis": ("err_nc3", "step3")},
    "06-discontinuous": {"layer_width": ("estimate1", "sigma_mean1"),
                         "raise_gain": ("kd2", "grows2"),
                         "sliding_condition": ("condition3",)},
    "07-capstone": {"robustify": ("g1", "pred1"),
                    "fix_c": ("kd2",),
                    "verdict": ("breaks3", "lost3")},
}
CASES = [(stem, q) for stem, qs in QUESTIONS.items() for q in qs]


@pytest.fixture(scope="module")
def editions(tmp_path_factory):
    out = tmp_path_factory.mktemp("editions")
    course.write_editions(out, only=list(LESSONS))
    return out




def steady(result, window=2 * np.pi):
    """max |error| over both joints and the last `window` seconds."""
    return np.abs(result.error[:, result.t >= result.t[-1] - window]).max()


# -- the right answers, derived here ---------------------------------------------

def _lesson1():
    import sympy as sp
    from scipy.integrate import solve_ivp

    # D depends on c = cos q2 only: tr D = a1 + a3 + 2 a2 c grows with c and
    # det D = a1 a3 - a3^2 - a2^2 c^2 is least at c = +-1, so both extreme
    # eigenvalues lie at c = 1 (q2 = 0): those of the 2x2 D(0), by formula
    a1, a2, a3, _, _ = mc.ArmParams().with_payload(0.5).lumped()
    tr, det = a1 + a3 + 2 * a2, (a1 + 2 * a2) * a3 - (a3 + a2) ** 2
    root = np.sqrt(tr**2 - 4 * det)
    arm = mc.ArmParams()
    sol = solve_ivp(lambda t, x: np.concatenate(
                        [x[2:], mc.forward_dynamics(arm, x[:2], x[2:], u=[1.0, 0.0])]),
                    (0, 3), [0.3, 1.0, 0, 0], rtol=1e-10, atol=1e-12)
    gain = (mc.total_energy(arm, sol.y[:2, -1], sol.y[2:, -1])
            - mc.total_energy(arm, sol.y[:2, 0], sol.y[2:, 0]))
    # the wrong C: N' + N'^T != 0, while dq^T N' dq = 0 (its C' dq is C dq)
    q2, dq1, dq2, A1, A2, A3 = sp.symbols("q2 dq1 dq2 a1 a2 a3")
    h = -A2 * sp.sin(q2)
    D = sp.Matrix([[A1 + 2 * A2 * sp.cos(q2), A3 + A2 * sp.cos(q2)],
                   [A3 + A2 * sp.cos(q2), A3]])
    N = sp.diff(D, q2) * dq2 - 2 * sp.Matrix([[2 * h * dq2, h * dq2], [-h * dq1, 0]])
    v = sp.Matrix([dq1, dq2])
    return {"lam_min1": (tr - root) / 2, "lam_max1": (tr + root) / 2,
            "energy_gain2": gain, "work2": sol.y[0, -1] - 0.3,   # work of 1 N m on joint 1
            "skew3": sp.simplify(N + N.T) == sp.zeros(2, 2),
            "energy3": sp.simplify((v.T * N * v)[0]) == 0, "needs3": "b"}


def _lesson4():
    d = np.array([2.0, -1.0])
    tp = np.linspace(0, 2 * np.pi, 512, endpoint=False)
    dbar = np.mean([np.linalg.solve(mc.mass_matrix(None, q), d)
                    for q in mc.paper_reference().sample(tp)[0].T], axis=0)
    r1 = mc.simulate("inverse-dynamics", {"ki": 1e-3}, disturbance=d, t_final=20)
    qd0, dqd0, _ = mc.paper_reference().evaluate(0.0)
    amps = [steady(mc.simulate("inverse-dynamics", {"kd": 3 * a, "kp": 3 * a**2, "ki": a**3},
                               disturbance=d, t_final=25, initial_state=(*qd0, *dqd0)))
            for a in (1.0, 2.0, 4.0)]
    with_payload = steady(mc.simulate("inverse-dynamics", disturbance=d, payload=0.3,
                                      t_final=20))
    without = steady(mc.simulate("inverse-dynamics", disturbance=d, t_final=20))
    assert with_payload > 2 * without        # not rejected completely: (a) is wrong
    return {"pred1": dbar[0] / 21.0,
            "mean_err1": r1.error[0, r1.t > 20 - 2 * np.pi].mean(),
            "amps2": amps, "slope2": np.polyfit(np.log([1.0, 2.0, 4.0]), np.log(amps), 1)[0],
            "single2": False, "resid3": with_payload, "rejected3": "b",
            "_without": without}


def _stay_within(ki, first=False):
    r = mc.simulate("lyapunov", {"ki": ki}, disturbance=(1.0, 0.5), t_final=30)
    off = np.abs(r.dhat[0] - 1.0) > 0.01
    if first:
        return float(r.t[np.argmax(~off)]) if (~off).any() else np.inf
    return np.inf if off[-1] else float(r.t[np.nonzero(off)[0][-1] + 1])


def _lesson5():
    import control as ct

    t_in = {ki: _stay_within(ki) for ki in (0.25, 1.0, 4.0)}
    r4 = mc.simulate("lyapunov", {"ki": 4.0}, disturbance=(1.0, 0.5), t_final=30)
    assert r4.dhat[0].max() > 1.01        # a large ki overshoots: (a) is the reason
    # the law without C dxi, built here from the lesson's own equations
    arm, kd, ki, lam = mc.ArmParams(), 2.0, 1.0, 2.0
    names = [f"{n}[{i}]" for n in ("q", "dq", "qd", "dqd", "ddqd") for i in range(2)]

    def output(t, x, u, params):
        q, dq, qd, dqd, ddqd = u[0:2], u[2:4], u[4:6], u[6:8], u[8:10]
        e, de = q - qd, dq - dqd
        return (mc.mass_matrix(arm, q) @ (ddqd - lam * de) + mc.gravity(arm, q)
                - kd * (de + lam * e) - x)

    block = ct.nlsys(lambda t, x, u, p: ki * ((u[2:4] - u[6:8]) + lam * (u[0:2] - u[4:6])),
                     output, inputs=names, outputs=["tau[0]", "tau[1]"],
                     states=["dhat[0]", "dhat[1]"], name="controller")
    T = np.linspace(0, 10, 1001)
    r = ct.input_output_response(mc.closed_loop(block), T, np.outer([1.0, 0.5], np.ones_like(T)),
                                 X0=np.zeros(6), solve_ivp_kwargs={"rtol": 1e-8, "atol": 1e-10})
    full = mc.simulate("lyapunov", disturbance=(1.0, 0.5), t_final=10.0, t_eval=T)
    return {"t_in1": t_in, "why1": "a", "vdot2": "c", "dtilde2": "b",
            "err_nc3": np.max(np.abs((r.outputs[0:2] - r.outputs[4:6])[:, T > 8])),
            "step3": "b", "_with_c": np.max(np.abs(full.error[:, T > 8]))}


def _lesson6():
    import warnings

    d, eps, kd = np.array([1.0, 0.5]), 0.05, 2.0
    r = mc.simulate("discontinuous", {"eps": eps}, disturbance=d, t_final=6.0,
                    t_eval=np.arange(0.0, 6.0, 1e-3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", mc.ManipctlWarning)
        tracks = mc.simulate("discontinuous", {"kd": 3.0}, disturbance=(2.5, 0.5), t_final=6.0)
    assert np.abs(tracks.error[:, tracks.t >= 4.0]).max() < 0.02
    return {"estimate1": eps * d / (kd - np.linalg.norm(d)),
            "sigma_mean1": (r.derror + 2.0 * r.error)[:, r.t >= 4.0].mean(axis=1),
            "kd2": 3.0, "grows2": True, "condition3": "b"}


def _mismatch_norms(m=1.0, n=629):
    """||d + tau_model - tau_true|| over one period of the reference."""
    nominal, d0 = mc.ArmParams(), np.array([1.0, 0.5])
    true = nominal.with_payload(m)
    qd, dqd, ddqd = mc.paper_reference().sample(np.linspace(0, 2 * np.pi, n))
    return np.array([np.linalg.norm(d0 + mc.inverse_dynamics(nominal, *x)
                                    - mc.inverse_dynamics(true, *x))
                     for x in zip(qd.T, dqd.T, ddqd.T)])


def _equivalent_prediction(g, m=1.0):
    """Lesson 7's equivalent-disturbance prediction (eq. 6 along the reference)."""
    from manipctl import linear
    import control as ct

    nominal, d0 = mc.ArmParams(), np.array([1.0, 0.5])
    true = nominal.with_payload(m)
    t = np.linspace(0, 30.0, 3001)
    qd, dqd, ddqd = mc.paper_reference().sample(t)
    delta = np.array([np.linalg.solve(mc.mass_matrix(nominal, qd[:, k]),
                                      d0 + mc.inverse_dynamics(nominal, qd[:, k], dqd[:, k], ddqd[:, k])
                                      - mc.inverse_dynamics(true, qd[:, k], dqd[:, k], ddqd[:, k]))
                      for k in range(t.size)]).T
    G = linear.error_tf(g["kd"], g["kp"], g["ki"])
    e = np.array([ct.forced_response(G, t, delta[i]).outputs for i in range(2)])
    return np.abs(e[:, t >= 30.0 - 2 * np.pi]).max()


def _lesson7():
    g = {"kd": 36.0, "kp": 432.0, "ki": 1728.0}          # triple pole at -12
    return {"g1": g, "pred1": _equivalent_prediction(g),
            "kd2": 1.2 * _mismatch_norms().max(), "breaks3": "c", "lost3": "a"}


_RIGHT = {"01-arm-model": _lesson1, "04-inverse-dynamics": _lesson4,
          "05-lyapunov": _lesson5, "06-discontinuous": _lesson6, "07-capstone": _lesson7}


@pytest.fixture(scope="module")
def right():
    cache = {}

    def get(stem):
        if stem not in cache:
            cache[stem] = _RIGHT[stem]()
        return cache[stem]
    return get


@pytest.mark.parametrize("stem, question", CASES)
def test_right_answers_pass_every_check(editions, right, stem, question):
    results = checks(editions, stem, question, right(stem))
    assert results and not failures(results), failures(results)


@pytest.mark.parametrize("stem, question", CASES)
def test_blank_answers_say_what_is_missing(editions, stem, question):
    # the student edition hands every answer out as `name = ...`
    env = {n: ... for qs in QUESTIONS[stem].values() for n in qs}
    results = checks(editions, stem, question, env)
    assert results and all(not ok for ok, _ in results)
    for _, msg in results:
        assert "not set" in msg and any(n in msg for n in QUESTIONS[stem][question]), msg


def _kd_first_entry():
    return {0.25: np.inf, 1.0: _stay_within(1.0), 4.0: _stay_within(4.0, first=True)}


# (lesson, question, the wrong answer (a dict of changes, or a function of the
#  right answers giving one), words the failure message must contain)
WRONG = [
    # lesson 1
    ("01-arm-model", "payload_bounds", lambda r: {"lam_min1": r["lam_max1"], "lam_max1": r["lam_min1"]},
     "swapped"),
    ("01-arm-model", "payload_bounds", lambda r: {"lam_min1": -r["lam_min1"]}, "positive definite"),
    ("01-arm-model", "payload_bounds", lambda r: dict(zip(
        ("lam_min1", "lam_max1"), _nominal_bounds())), "nominal arm"),
    ("01-arm-model", "payload_bounds", lambda r: {"lam_max1": 1.2 * r["lam_max1"]},
     "full turn of the elbow"),
    ("01-arm-model", "power", lambda r: {"energy_gain2": -r["energy_gain2"], "work2": r["work2"]},
     "wrong sign"),
    ("01-arm-model", "power", lambda r: {"energy_gain2": r["energy_gain2"] + 0.01}, "differ"),
    ("01-arm-model", "power", lambda r: {"work2": _work_of_joint2(), "energy_gain2": _work_of_joint2()},
     "acts on joint 1"),
    ("01-arm-model", "wrong_c", {"skew3": True}, "property of the matrix"),
    ("01-arm-model", "wrong_c", {"energy3": False}, "C' dq = C dq"),
    ("01-arm-model", "wrong_c", {"needs3": "a"}, "sigma != dq"),
    ("01-arm-model", "wrong_c", {"needs3": "c"}, "not times dq"),
    ("01-arm-model", "wrong_c", {"skew3": "no"}, "True or False"),
    # lesson 4
    ("04-inverse-dynamics", "proportional", {"pred1": 2.0 / 21}, "acceleration"),
    ("04-inverse-dynamics", "proportional", lambda r: {"pred1": -r["pred1"]}, "wrong sign"),
    ("04-inverse-dynamics", "proportional", lambda r: {"pred1": r["pred1"] * 21 / 12}, "wrong gain"),
    ("04-inverse-dynamics", "proportional", lambda r: {"pred1": np.linalg.solve(
        mc.mass_matrix(None, [0.0, 0.0]), [2.0, -1.0])[0] / 21}, "delta at q = 0"),
    ("04-inverse-dynamics", "proportional", lambda r: {"mean_err1": 0.97 * r["mean_err1"]},
     "mean of joint 1's error"),
    ("04-inverse-dynamics", "proportional", {"pred1": np.array([0.31, -0.58])}, "one number"),
    ("04-inverse-dynamics", "residual_slope", lambda r: {"amps2": r["amps2"][::-1]},
     "does not decrease"),
    ("04-inverse-dynamics", "residual_slope", {"slope2": -3.0}, "limit for large a"),
    ("04-inverse-dynamics", "residual_slope", lambda r: {"slope2": r["slope2"] / np.log(10)},
     "least-squares slope"),
    ("04-inverse-dynamics", "residual_slope", {"single2": True}, "changes with a"),
    ("04-inverse-dynamics", "residual_slope", lambda r: {"amps2": [2 * a for a in r["amps2"]],
                                                         "slope2": r["slope2"]},
     "does not match the steady residual"),
    ("04-inverse-dynamics", "payload_disturbance", {"rejected3": "a"}, "varies with the motion"),
    ("04-inverse-dynamics", "payload_disturbance", {"rejected3": "c"}, "does not diverge"),
    ("04-inverse-dynamics", "payload_disturbance", lambda r: {"resid3": r["_without"]},
     "payload=0.3"),
    # lesson 5
    ("05-lyapunov", "estimator_speed", lambda r: {"t_in1": _kd_first_entry()}, "first enters"),
    ("05-lyapunov", "estimator_speed", lambda r: {"t_in1": {**r["t_in1"], 0.25: 30.0}},
     "still outside"),
    ("05-lyapunov", "estimator_speed", lambda r: {"t_in1": {**r["t_in1"], 1.0: None}},
     "t_in1[1.0] not set"),
    ("05-lyapunov", "estimator_speed", {"why1": "b"}, "not of the solver"),
    ("05-lyapunov", "estimator_speed", {"t_in1": [6.0, 7.0]}, "dict"),
    ("05-lyapunov", "barbalat", {"vdot2": "a"}, "Barbalat"),
    ("05-lyapunov", "barbalat", {"dtilde2": "a"}, "contains no d~"),
    ("05-lyapunov", "barbalat", {"dtilde2": "c"}, "simulation cannot tell"),
    ("05-lyapunov", "barbalat", {"vdot2": "yes"}, "'a', 'b' or 'c'"),
    ("05-lyapunov", "no_coriolis", lambda r: {"err_nc3": r["_with_c"]}, "error of the full law"),
    ("05-lyapunov", "no_coriolis", {"step3": "c"}, "twice"),
    ("05-lyapunov", "no_coriolis", {"step3": "a"}, "law does not change"),
    # lesson 6
    ("06-discontinuous", "layer_width", {"estimate1": 0.05 * np.array([1.0, 0.5]) / 2.0},
     "1/(kd - ||d||)"),
    ("06-discontinuous", "layer_width", lambda r: {"estimate1": -r["estimate1"]}, "wrong sign"),
    ("06-discontinuous", "layer_width", {"estimate1": 0.05 * np.array([1.0, 0.5])
                                         / (2.0 + np.sqrt(1.25))}, "sign of ||d||"),
    ("06-discontinuous", "layer_width", lambda r: {"sigma_mean1": 1.5 * r["sigma_mean1"]},
     "t >= 4 s"),
    ("06-discontinuous", "layer_width", {"estimate1": 0.057}, "2-vector"),
    ("06-discontinuous", "raise_gain", {"kd2": 2.0}, "no sliding motion"),
    ("06-discontinuous", "raise_gain", {"kd2": 2.5}, "no sliding motion"),   # d_1, not ||d||
    ("06-discontinuous", "raise_gain", {"grows2": False}, "torque variation"),
    ("06-discontinuous", "sliding_condition", {"condition3": "a"}, "'only if'"),
    ("06-discontinuous", "sliding_condition", {"condition3": "c"}, "sufficient"),
    # lesson 7
    ("07-capstone", "robustify", {"g1": {"kd": 12.0, "kp": 21.0, "ki": 10.0}}, "paper's gains"),
    ("07-capstone", "robustify", {"g1": {"kd": 2.0, "kp": 3.0, "ki": 7.0}}, "unstable"),
    ("07-capstone", "robustify", {"g1": (36, 432, 1728)}, "must be a dict"),
    ("07-capstone", "robustify", lambda r: {"pred1": _naive_prediction(r["g1"])}, "payload ignored"),
    ("07-capstone", "robustify", lambda r: {"g1": {"kd": 24.0, "kp": 192.0, "ki": 512.0}},
     "underestimates"),
    ("07-capstone", "fix_c", {"kd2": 1.2 * np.sqrt(1.25)}, "alone"),
    ("07-capstone", "fix_c", lambda r: {"kd2": _mismatch_norms().mean()}, "the mean"),
    ("07-capstone", "fix_c", lambda r: {"kd2": 0.95 * _mismatch_norms().max()}, "below the largest"),
    ("07-capstone", "verdict", {"breaks3": "b"}, "size of d"),
    ("07-capstone", "verdict", {"lost3": "c"}, "thinner layer"),
    ("07-capstone", "verdict", {"lost3": "b"}, "sliding condition"),
]


def _nominal_bounds():
    grid = np.linspace(-np.pi, np.pi, 361)
    eig = np.array([np.linalg.eigvalsh(mc.mass_matrix(mc.ArmParams(), [0.0, q])) for q in grid])
    return eig[:, 0].min(), eig[:, 1].max()


def _work_of_joint2():
    from scipy.integrate import solve_ivp

    arm = mc.ArmParams()
    sol = solve_ivp(lambda t, x: np.concatenate(
                        [x[2:], mc.forward_dynamics(arm, x[:2], x[2:], u=[1.0, 0.0])]),
                    (0, 3), [0.3, 1.0, 0, 0], rtol=1e-10, atol=1e-12)
    return sol.y[1, -1] - 1.0


def _naive_prediction(g):
    from manipctl import linear

    return linear.predict_residual((1.0, 0.5), gains=dict(g)).amplitude().max()


@pytest.mark.parametrize("stem, question, wrong, named", WRONG,
                         ids=[f"{w[0][:2]}-{w[1]}-{k}" for k, w in enumerate(WRONG)])
def test_wrong_answers_are_named(editions, right, stem, question, wrong, named):
    base = right(stem)
    change = wrong(base) if callable(wrong) else wrong
    msgs = failures(checks(editions, stem, question, {**base, **change}))
    assert msgs, f"{change} passed every check of {question}"
    assert any(named in m for m in msgs), msgs


# -- the editions -----------------------------------------------------------------

def _strip_magics(source):
    return "\n".join("" if ln.lstrip().startswith(("%", "!")) else ln
                     for ln in source.splitlines())


@pytest.mark.parametrize("stem", LESSONS)
def test_student_edition_hides_the_answers_and_runs(editions, stem):
    import ast

    student = nbformat.read(editions / f"{stem}-student.ipynb", 4)
    teacher = nbformat.read(editions / f"{stem}-teacher.ipynb", 4)
    # every code cell of the handed-out notebook is valid Python: otter
    # blanks each `# SOLUTION` line to `...`, which breaks a statement
    # spread over several marked lines
    for cell in student.cells:
        if cell.cell_type == "code":
            ast.parse(_strip_magics(cell.source))
    n = len(QUESTIONS[stem])
    assert sum('grader.check("' in c.source for c in student.cells) == n
    st_tests = " ".join(student.metadata["otter"]["tests"].values())
    assert "_hidden" not in st_tests and "_hidden" in " ".join(
        teacher.metadata["otter"]["tests"].values())
    # the answer keys of the conceptual questions: in the teacher edition only
    key = [c for c in teacher.cells if c.cell_type == "markdown" and "Answer key" in c.source]
    assert key and not any("Answer key" in c.source for c in student.cells)
    answers = [c for c in student.cells if "otter_answer_cell" in c.metadata.get("tags", [])]
    for c in answers:
        if c.cell_type == "code":
            assert "..." in c.source and "# SOLUTION" not in c.source
            # every answer name is handed out as `name = ...`, never left undefined
    handed = "\n".join(c.source for c in answers)
    for names in QUESTIONS[stem].values():
        for name in names:
            assert f"{name} = ..." in handed, name
    assert not any("def test_" in c.source for c in student.cells)
    # tagged as every edition is (the site's download test): one `exercise`
    # in the student edition for each `solution` cell of the teacher's
    tags = lambda nb: [t for c in nb.cells for t in c.metadata.get("tags", [])]  # noqa: E731
    assert tags(student).count("solution") == 0
    assert tags(student).count("exercise") == tags(teacher).count("solution") == n


# The teacher's solutions scoring full marks is shown by the lesson's one
# execution (its check_solutions cell, tests/test_course_graded_b.py), not by
# executing the lesson again through otter-grader here; the grading of real
# submissions end to end is tests/test_course_grading.py's folder test.

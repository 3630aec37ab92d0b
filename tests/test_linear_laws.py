"""errortf, compare, routh and place for any law that declares a linear error model.

A user law written here (and in a temporary file, for the CLI) runs through
the same entry points as the paper's laws; a law without a model is refused
in one line (exit 2); the Routh verdict of gains (3, 0.1, 0.3) is 'marginal'
from every entry point.
"""

import json
import textwrap

import control as ct
import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main
from manipctl.design import (gains_from_poles, place_gains, routh_array,
                             routh_verdict, verify_law_gains)
from manipctl.laws import get_law
from manipctl.linear import (analyze_error_tf, analyze_law_error_model,
                             hurwitz_stable, law_checks, law_error_model,
                             law_linearization_check, lyapunov_tf)
from manipctl.sim.scenario import make_scenario

MARGINAL = {"kd": 3.0, "kp": 0.1, "ki": 0.3}


def run_main(capsys, *args):
    status = main(list(args))
    out, err = capsys.readouterr()
    return status, out, err


# -- a user law with its own linear model -----------------------------------

@mc.control_law(name="user-computed-torque",
                gains={"kd": 6.0, "kp": 11.0, "ki": 6.0}, states=("z",))
def user_ct(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    v = ddqd + k.kd * (dqd - dq) + k.kp * (qd - q) + k.ki * xc
    return arm.mass(q) @ v + arm.coriolis(q, dq) @ dq + arm.gravity(q)


@user_ct.rate
def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return qd - q


@user_ct.linear_model
def _(gains, **options):
    # written independently of manipctl.linear: s / (s^3 + kd s^2 + kp s + ki)
    return ct.tf([1.0, 0.0], [1.0, gains["kd"], gains["kp"], gains["ki"]])


#: A PD + gravity law that *claims* the unit-inertia model s^2 + kd s + kp:
#: wrong for the arm (D(q) != I), so the linearization check must say so.
@mc.control_law(name="user-pd-claim", gains={"kp": 100.0, "kd": 20.0})
def user_pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)


@user_pd.linear_model
def _(gains, **options):
    return ct.tf([1.0], [1.0, gains["kd"], gains["kp"]])


USER_FILE = textwrap.dedent('''
    import control as ct
    import manipctl as mc

    @mc.control_law(name="file-computed-torque",
                    gains={"kd": 6.0, "kp": 11.0, "ki": 6.0}, states=("z",))
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        v = ddqd + k.kd * (dqd - dq) + k.kp * (qd - q) + k.ki * xc
        return arm.mass(q) @ v + arm.coriolis(q, dq) @ dq + arm.gravity(q)

    @law.rate
    def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return qd - q

    @law.linear_model
    def _(gains, **options):
        return ct.tf([1.0, 0.0], [1.0, gains["kd"], gains["kp"], gains["ki"]])

    @mc.control_law(name="file-no-model", gains={"kp": 100.0, "kd": 20.0})
    def plain(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)
''')


@pytest.fixture
def user_file(tmp_path):
    path = tmp_path / "my_laws.py"
    path.write_text(USER_FILE)
    return str(path)


# -- the characteristic polynomial comes from the model ----------------------

def test_characteristic_polynomial_is_the_model_denominator():
    law = get_law("inverse-dynamics")
    assert law.characteristic_polynomial(MARGINAL).tolist() == [1.0, 3.0, 0.1, 0.3]
    # (b): the common denominator of the 2x2 frozen model, counted once
    cp = get_law("lyapunov").characteristic_polynomial()
    den = lyapunov_tf().den[0][0]
    assert np.array_equal(cp, den) and cp.size == 6
    assert user_ct.characteristic_polynomial({"kd": 2}).tolist() == [1, 2, 11, 6]


def test_characteristic_polynomial_distinct_denominators_multiply():
    @mc.control_law(name="two-dens", gains={"a": 1.0, "b": 2.0})
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return 0 * q

    @law.linear_model
    def _(gains, **options):
        return ct.tf([[[1.0], [0.0]], [[0.0], [1.0]]],
                     [[[1.0, gains["a"]], [1.0]], [[1.0], [2.0, 2 * gains["b"]]]])

    # (s + 1) and 2 (s + 2): two distinct factors, the constant dens ignored
    assert np.allclose(law.characteristic_polynomial(), np.polymul([1, 1], [2, 4]))


def test_law_without_model_is_refused_by_the_api():
    law = get_law("pd-gravity")
    assert not law.has_linear_model
    with pytest.raises(ValueError, match="no linear error model"):
        law_error_model(law)
    with pytest.raises(ValueError, match="no linear error model"):
        place_gains(law, [-1, -2])
    with pytest.raises(ValueError, match="no linear error model"):
        law_checks("discontinuous")


# -- one Routh verdict: 'marginal' from every entry point ---------------------

def test_marginal_gains_from_every_entry_point(capsys):
    # design.routh: the one verdict, and the array it is read from
    assert routh_verdict([1, 3, 0.1, 0.3]) == "marginal"
    assert routh_array([1.0, 3.0, 0.1, 0.3]).classification == "marginal"
    # errortf (eq. 6 API and the law's model)
    stable, why = hurwitz_stable(3, 0.1, 0.3)
    assert not stable and "marginal" in why
    with pytest.warns(mc.errors.ManipctlWarning):
        assert analyze_error_tf(3, 0.1, 0.3)["marginal"] is True
    assert analyze_law_error_model("inverse-dynamics", MARGINAL)["routh"] == "marginal"
    # the law's divergence hint
    hint = get_law("inverse-dynamics").hint(make_scenario("inverse-dynamics", MARGINAL))
    assert "marginal" in hint and "unstable" not in hint
    # the command line: errortf (both forms) and routh (coefficients and law)
    status, out, err = run_main(capsys, "errortf", "--kd", "3", "--kp", "0.1",
                                "--ki", "0.3", "--json")
    assert status == 0 and json.loads(out)["marginal"] is True
    status, out, _ = run_main(capsys, "errortf", "--law", "inverse-dynamics",
                              "--gains", "kd=3,kp=0.1,ki=0.3", "--json")
    assert status == 0 and json.loads(out)["routh"] == "marginal"
    status, out, _ = run_main(capsys, "routh", "1", "3", "0.1", "0.3", "--json")
    assert status == 0 and json.loads(out)["classification"] == "marginal"
    status, out, _ = run_main(capsys, "routh", "--law", "inverse-dynamics",
                              "--gains", "kd=3,kp=0.1,ki=0.3", "--json")
    assert status == 0 and json.loads(out)["classification"] == "marginal"


def test_hint_agrees_with_the_verdict_off_the_boundary():
    law = get_law("inverse-dynamics")
    assert "is stable" in law.hint(make_scenario(law, {"kd": 3, "kp": 0.1, "ki": 0.29}))
    assert "unstable" in law.hint(make_scenario(law, {"kd": 3, "kp": 0.1, "ki": 0.31}))


def test_routh_verdict_refuses_symbols_and_text():
    with pytest.raises(ValueError, match="numeric"):
        routh_verdict(routh_array("s^2 + k s + 1").coefficients)
    with pytest.raises(TypeError):
        routh_verdict("1 2 3")
    assert routh_verdict(ct.tf([1], [1, 2, 1])) == "stable"
    assert routh_verdict([1, 0, 1]) == "marginal" and routh_verdict([1, 0, 2, 0, 1]) == "unstable"


# -- a user law through errortf, routh, place and compare ---------------------

def test_user_law_errortf_api():
    out = analyze_law_error_model(user_ct)
    assert out["law"] == "user-computed-torque"
    assert out["characteristic_polynomial"] == [1.0, 6.0, 11.0, 6.0]
    # (s + 1)(s + 2)(s + 3), computed independently
    assert np.allclose(sorted(p[0] for p in out["poles"]), [-3, -2, -1])
    assert out["routh"] == "stable" and out["final_value_valid"]
    assert out["dc_gain"] == [[0.0]] and out["zeros"] == [[0.0, 0.0]]
    out = analyze_law_error_model(user_ct, {"kd": 1, "kp": 1, "ki": 2})
    assert out["routh"] == "unstable" and out["dc_gain"] is None


def test_user_law_from_a_file_through_the_cli(capsys, user_file):
    spec = f"{user_file}:law"
    status, out, err = run_main(capsys, "errortf", "--law", spec, "--json")
    assert status == 0, err
    data = json.loads(out)
    assert data["law"] == "file-computed-torque" and data["routh"] == "stable"
    status, out, err = run_main(capsys, "errortf", "--law", spec,
                                "--gains", "kd=3,kp=0.1,ki=0.3")
    assert status == 0, err
    assert "Routh (exact): marginal" in out and "final value: not defined" in out
    status, out, err = run_main(capsys, "routh", "--law", spec, "--json")
    assert status == 0, err
    assert json.loads(out)["first_column"] == [1, 6, 10, 6]   # (6*11 - 6)/6 = 10
    status, out, err = run_main(capsys, "place", "--law", spec, "--poles",
                                "-1", "-2", "-3", "--json", "--t-final", "5")
    assert status == 0, err
    data = json.loads(out)
    assert {k: data[k] for k in ("kd", "kp", "ki")} == {"kd": 6, "kp": 11, "ki": 6}
    assert data["verified"]["routh"] == "stable" and data["verified"]["simulated"] == "decays"
    status, out, err = run_main(capsys, "compare", "--law", spec, "--json")
    assert status == 0, err
    m = json.loads(out)["model_linearization"]
    assert m["passed"] is True and m["routh"] == "stable"


@pytest.mark.parametrize("command", [
    ("errortf",), ("errortf", "--json"), ("compare",), ("routh",),
    ("place", "--poles", "-1", "-2", "-3"),
])
@pytest.mark.parametrize("which", ["pd-gravity", "discontinuous", "file"])
def test_law_without_model_one_line_exit_2(capsys, user_file, command, which):
    spec = f"{user_file}:plain" if which == "file" else which
    status, out, err = run_main(capsys, command[0], "--law", spec, *command[1:])
    assert status == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1
    assert "has no linear error model" in err and "Traceback" not in err


@pytest.mark.parametrize("args, fragment", [
    (("errortf", "--law", "nope"), "unknown law"),
    (("errortf", "--law", "lyapunov", "--kp", "1"), "no gain 'kp'"),
    (("errortf", "--law", "lyapunov", "--gains", "kd=-1"), "must be positive"),
    (("errortf", "--law", "lyapunov", "--gains", "kd=2", "--kd", "3"), "given twice"),
    (("routh", "1", "2", "--law", "lyapunov"), "not both"),
    (("routh", "--gains", "kd=1"), "need --law"),
    (("routh",), "required: POLY"),
    (("place", "--law", "lyapunov", "--poles", "-1", "-2"), "3 poles"),
    (("place", "--law", "user-x", "--poles", "-1"), "unknown law"),
    (("compare", "--law", "lyapunov", "--gains", "kp=1"), "unknown gain"),
])
def test_bad_input_exit_2(capsys, args, fragment):
    status, out, err = run_main(capsys, *args)
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    if fragment:
        assert fragment in err


def test_user_law_placement_matches_the_closed_form():
    for poles in ([-1, -1, -10], [-1 + 2j, -1 - 2j, -4], [-0.5, -3, -7]):
        g = place_gains(user_ct, poles)
        exact = gains_from_poles(poles)
        assert g == pytest.approx(exact, rel=1e-12)
    with pytest.raises(ValueError, match="give 3 poles"):
        place_gains(user_ct, [-1, -2])


def test_placement_refuses_a_model_it_cannot_match():
    # lyapunov-like: degree 5 with 3 gains, and a user law claiming it
    @mc.control_law(name="user-frozen", gains={"kd": 2.0, "ki": 1.0, "lam": 2.0})
    def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return 0 * q

    @law.linear_model
    def _(gains, **options):
        return lyapunov_tf(gains["kd"], gains["ki"], gains["lam"])

    with pytest.raises(ValueError, match="degree 5"):
        place_gains(law, [-1, -1, -2])

    @mc.control_law(name="user-bilinear", gains={"a": 1.0, "b": 1.0})
    def law2(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return 0 * q

    @law2.linear_model
    def _(gains, **options):
        return ct.tf([1.0], [1.0, gains["a"] * gains["b"], gains["b"]])

    with pytest.raises(ValueError, match="not affine"):
        place_gains(law2, [-1, -2])


def test_place_lyapunov_cli(capsys):
    status, out, err = run_main(capsys, "place", "--law", "lyapunov",
                                "--poles", "-1", "-1", "-2", "--json", "--t-final", "5")
    assert status == 0, err
    data = json.loads(out)
    from manipctl.design import lyapunov_gains_from_poles
    g = lyapunov_gains_from_poles([-1, -1, -2])
    for k in ("kd", "ki", "lam"):
        assert data[k] == float(f"{g[k]:.12g}")
    assert data["verified"]["routh"] == "stable" and data["verified"]["ok"] is True
    # the placed pair is a root of the law's own characteristic polynomial,
    # which (b)'s frozen model defines
    law = get_law("lyapunov")
    cp = law.characteristic_polynomial({k: data[k] for k in ("kd", "ki", "lam")})
    assert abs(np.polyval(cp, -1.0)) < 1e-9 * np.sum(np.abs(cp))
    assert abs(np.polyval(cp, -2.0)) < 1e-9 * np.sum(np.abs(cp))
    status, out, _ = run_main(capsys, "place", "--law", "lyapunov",
                              "--poles", "-1", "-1", "-2", "--t-final", "5")
    assert status == 0 and "lam = 2" in out and "verified: Routh says stable" in out


def test_verify_law_gains_reports_routh_of_the_law():
    rep = verify_law_gains(user_ct, {"kd": 1, "kp": 1, "ki": 2}, simulate=False)
    assert rep.routh.classification == "unstable" and not rep.ok
    assert rep.message.startswith("kd=1, kp=1, ki=2: Routh says unstable")


# -- compare: the generic linear-vs-nonlinear check ---------------------------

def test_linearization_check_sees_a_wrong_model(capsys):
    good = law_linearization_check(user_ct)
    assert good.passed() and good.max_pole_error < 1e-4
    # every eq. 6 root appears among the 6 loop poles
    assert good.model_poles.size == 3 and good.poles.size == 6
    bad = law_linearization_check(user_pd)
    assert bad.equilibrium_residual < 1e-9 and not bad.passed()
    status, out, err = run_main(capsys, "compare", "--law", "inverse-dynamics",
                                "--json")
    assert status == 0
    assert "model_linearization" not in json.loads(out)


def test_compare_generic_text_and_plot_refusal(capsys, user_file, tmp_path):
    spec = f"{user_file}:law"
    status, out, err = run_main(capsys, "compare", "--law", spec)
    assert status == 0, err
    assert "linear model vs ct.linearize" in out and "match" in out
    status, out, err = run_main(capsys, "compare", "--law", spec, "--plot",
                                str(tmp_path / "x.png"))
    assert status == 2 and "no comparison figure" in err


def test_law_checks_by_object_not_name():
    assert law_checks("inverse-dynamics") == ("exactness", "residual", "linearization")
    assert law_checks(get_law("lyapunov")) == ("lyapunov", "linearization")
    assert law_checks(user_ct) == ("model_linearization",)

    # a user law that only borrows the name gets the generic check
    @mc.control_law(name="lyapunov", gains={"kd": 2.0})
    def impostor(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return 0 * q

    @impostor.linear_model
    def _(gains, **options):
        return ct.tf([1.0], [1.0, gains["kd"]])

    assert law_checks(impostor) == ("model_linearization",)


def test_errortf_lyapunov_text(capsys):
    status, out, err = run_main(capsys, "errortf", "--law", "lyapunov")
    assert status == 0, err
    assert "e[0] / d[0]" in out and "Routh (exact): stable" in out
    status, out, err = run_main(capsys, "errortf", "--law", "lyapunov", "--json")
    data = json.loads(out)
    assert data["inputs"] == ["d[0]", "d[1]"] and len(data["poles"]) == 5
    # G(0) = 0: the integral estimate rejects a constant d (eq. 10 frozen)
    assert np.allclose(data["dc_gain"], 0.0)


def test_q_star_reaches_the_frozen_model(capsys):
    from manipctl.linear import lyapunov_poles, model_accepts
    assert model_accepts("lyapunov", "q_star")
    assert not model_accepts("inverse-dynamics", "q_star")   # **options does not count
    status, out, err = run_main(capsys, "errortf", "--law", "lyapunov",
                                "--q-star", "0", "1.5", "--json")
    assert status == 0, err
    got = [complex(*p) for p in json.loads(out)["poles"]]
    want = lyapunov_poles(q_star=(0.0, 1.5))           # the 6 closed-form poles
    # the model's polynomial det(P) (s + lam) has the -lam pole once
    assert len(got) == 5
    for p in got:
        assert np.min(np.abs(want - p)) < 1e-6
    default = [complex(*p) for p in analyze_law_error_model("lyapunov")["poles"]]
    assert not np.allclose(got, default)
    status, out, err = run_main(capsys, "routh", "--law", "lyapunov",
                                "--q-star", "0", "1.5", "--json")
    assert status == 0 and json.loads(out)["classification"] == "stable"
    for cmd in (("errortf",), ("routh",), ("place", "--poles", "-1", "-2", "-3")):
        status, out, err = run_main(capsys, cmd[0], "--law", "inverse-dynamics",
                                    "--q-star", "0", "1", *cmd[1:])
        assert status == 2 and "does not depend on a configuration" in err
    status, out, err = run_main(capsys, "routh", "--q-star", "0", "1")
    assert status == 2 and "need --law" in err


def test_user_law_of_this_module_by_pkg_mod_name(capsys):
    spec = f"{__name__}:user_ct"
    status, out, err = run_main(capsys, "errortf", "--law", spec, "--json")
    assert status == 0, err
    assert json.loads(out)["characteristic_polynomial"] == [1.0, 6.0, 11.0, 6.0]
    status, out, err = run_main(capsys, "routh", "--law", spec, "--gains",
                                "kd=1,kp=1,ki=2", "--json")
    assert status == 0, err
    data = json.loads(out)
    assert data["classification"] == "unstable" and data["rhp"] == 2

"""Laws declare, analysis asks (issue 23; regressions of issue 21).

A law states its linear error model, its error integrators and the arms it
supports as plain data in its own file; nothing attaches anything to a law
on import.  So every public function gives the same answer in a fresh
interpreter that imported only its module as after ``import
manipctl.linear`` -- checked here in subprocesses, because within the test
process everything has long been imported.
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import manipctl as mc
from manipctl.design import declared_stability_check, law_routh_array, routh_verdict
from manipctl.laws import LinearErrorModel, available_laws, control_law, get_law
from manipctl.laws.linear import evaluate

UNSTABLE_A = {"kp": 1.0, "ki": 100.0}  # kd = 12: kd kp = 12 < ki = 100


def _python(code, *args, cwd=None):
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True,
                          text=True, env=env, cwd=cwd)


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "manipctl", *args], capture_output=True,
                          text=True, env={**os.environ, "MPLBACKEND": "Agg"}, cwd=cwd)


# What every law answers, computed with nothing but the laws and the
# Scenario (so it cannot import the analysis layer by itself), then what the
# module under test answers through its own public functions.
_FINGERPRINT = textwrap.dedent('''
    import importlib, json, sys
    first = sys.argv[1]
    if first != "-":
        importlib.import_module(first)
    modules = {name: importlib.import_module(name) for name in sys.argv[2:]}
    from manipctl.laws import available_laws
    from manipctl.sim.scenario import make_scenario
    out = {}
    for law in available_laws():
        row = {"has_linear_model": law.has_linear_model,
               "options": list(law.model_options)}
        if law.has_linear_model:
            row["charpoly"] = [float(c) for c in law.characteristic_polynomial()]
            row["tf"] = repr(law.error_tf())
        bad = {"kp": 1.0, "ki": 100.0} if "ki" in law.gain_names and "kp" in law.gain_names else None
        row["hint"] = law.hint(make_scenario(law, bad))
        out[law.name] = row
    calls = lambda module, mod: {
        "manipctl.linear.errortf": lambda: [mod.error_tf(12, 1, 100).den[0][0].tolist(),
                                            mod.hurwitz_stable(12, 1, 100)],
        "manipctl.linear.frozen": lambda: [mod.lyapunov_poles().real.round(9).tolist(),
                                           mod.lyapunov_tf().den[0][0].tolist()],
        "manipctl.linear.lawmodel": lambda: [mod.analyze_law_error_model(l.name)["routh"]
                                             for l in available_laws() if l.has_linear_model],
        "manipctl.design.routh": lambda: [str(mod.law_routh_array("inverse-dynamics").conditions),
                                          mod.declared_stability_check("inverse-dynamics",
                                                                       {"kp": 1, "ki": 100})],
        "manipctl.design.placement": lambda: [
            {k: round(v, 9) for k, v in mod.place_gains("inverse-dynamics",
                                                        [-1, -1, -10]).items()},
            mod.verify_law_gains("inverse-dynamics", {"kp": 1, "ki": 100},
                                 simulate=False).message],
        "manipctl.design.region": lambda: mod.classify_gain_points(
            [(0.1, 500.0)], t_final=5.0).tolist(),
        "manipctl.sim.engine": lambda: mod.simulate("inverse-dynamics", {"kp": 0.1, "ki": 500},
                                                    t_final=5.0).message,
    }
    out["calls"] = {}
    for name, mod in modules.items():
        call = calls(name, mod).get(name)
        out["calls"][name] = call() if call else None
    print(json.dumps(out, sort_keys=True, default=str))
''')

MODULES = ["manipctl.laws", "manipctl.sim.engine", "manipctl.linear.errortf",
           "manipctl.linear.checks",
           "manipctl.linear.frozen", "manipctl.linear.lawmodel", "manipctl.design.routh",
           "manipctl.design.placement", "manipctl.design.region"]


@pytest.fixture(scope="module")
def after_linear():
    """Every module's answers in one process that imported manipctl.linear first."""
    full = _python(_FINGERPRINT, "manipctl.linear", *MODULES)
    assert full.returncode == 0, full.stderr[-2000:]
    return json.loads(full.stdout)


@pytest.mark.parametrize("module", MODULES)
def test_a_module_alone_behaves_as_after_importing_linear(module, after_linear):
    alone = _python(_FINGERPRINT, "-", module)
    assert alone.returncode == 0, alone.stderr[-2000:]
    got = json.loads(alone.stdout)
    want = dict(after_linear, calls={module: after_linear["calls"][module]})
    assert got == want
    # and the paper laws do have their models and the Routh hint alone
    assert got["inverse-dynamics"]["has_linear_model"]
    assert got["lyapunov"]["has_linear_model"]
    assert "stability needs kd*kp > ki, here 12 vs 100" in got["inverse-dynamics"]["hint"]


def test_importing_laws_imports_no_analysis():
    out = _python("import sys, manipctl.laws as L; L.get_law('inverse-dynamics').error_tf();"
                  "print(sorted(m for m in sys.modules if m.startswith(('manipctl.linear',"
                  "'manipctl.design', 'manipctl.sim'))))")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


# -- issue 21: the two CLI regressions, each in a fresh process ---------------

def test_cli_region_with_diverging_points_works(tmp_path):
    # failed with "controller 'inverse-dynamics' declares no linear error
    # model" as soon as a sampled point diverged (nothing had imported linear)
    res = _cli("region", "--range", "kp=0:40,ki=0:600", "--points", "20",
               "--out", "region.png", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "region.png").stat().st_size > 1000
    assert "20 simulated points" in res.stdout


def test_cli_simulate_divergence_prints_the_routh_verdict():
    res = _cli("simulate", "--gains", "kp=1,ki=100", "--t-final", "40")
    assert res.returncode == 1, res.stderr
    line = [x for x in res.stdout.splitlines() if x.startswith("DIVERGED")]
    assert line and "stability needs kd*kp > ki, here 12 vs 100" in line[0]
    assert "unstable" in line[0]
    # the API says the same
    api = mc.simulate("inverse-dynamics", UNSTABLE_A, t_final=40)
    assert api.diverged and "stability needs kd*kp > ki, here 12 vs 100" in api.message


# -- the declarations ---------------------------------------------------------

def _gain_samples(law, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield {g: float(10 ** rng.uniform(-2, 2)) for g in law.gain_names
               if g not in law.nonnegative}


@pytest.mark.parametrize("law", [l for l in available_laws()
                                 if l.linear is not None and l.linear.stability],
                         ids=lambda l: l.name)
def test_declared_stability_conditions_are_rouths(law):
    # random gains over four decades: the declared conditions hold exactly
    # when the exact Routh verdict on the characteristic polynomial is stable
    for g in _gain_samples(law, 200, 23):
        declared, verdict = declared_stability_check(law, g)
        assert declared == (verdict == "stable"), (g, verdict)
    # and symbolically: Routh's conditions on the declared polynomial, with
    # every gain positive, are the declared ones
    conds = [str(c) for c in law_routh_array(law).conditions]
    positive = {f"{g} > 0" for g in law.gain_names}
    declared = {str(c).replace(" ", "") for c in law.linear.stability}
    assert {c.replace(" ", "") for c in conds if c not in positive} == declared


def test_marginal_boundary_named_in_the_hint():
    # kd kp = ki exactly (3 * 1/10 = 3/10): poles +-j sqrt(kp), Routh marginal
    g = {"kd": 3, "kp": 0.1, "ki": 0.3}
    assert declared_stability_check("inverse-dynamics", g) == (False, "marginal")
    hint = get_law("inverse-dynamics").hint(mc.make_scenario("inverse-dynamics", g))
    assert "marginal at best" in hint and "unstable" not in hint


def test_evaluate_is_exact_and_never_evals():
    assert evaluate("kd*kp > ki", {"kd": 3, "kp": 0.1, "ki": 0.3})[0] is False  # 3/10 = 3/10
    assert evaluate("kd**2 / 4 - ki", {"kd": 2.0, "ki": 0.5}) == 0.5
    for text in ("__import__('os')", "kd.real", "kd if ki else kp", "[kd]", "kd**kp",
                 "kd**100", "kd > ki > kp", "kd (", "unknown + 1"):
        with pytest.raises(ValueError):
            evaluate(text, {"kd": 1.0, "kp": 1.0, "ki": 1.0})


def _torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)


def test_a_user_law_declares_the_same_data():
    # a unit-mass double integrator under PD: e'' + kd e' + kp e = delta,
    # E/Delta = 1 / (s^2 + kd s + kp): stable for any positive gains, so a
    # made-up condition 'kd > kp' is the law's own claim, quoted as declared
    law = control_law(name="user-pd", gains={"kp": 4.0, "kd": 1.0},
                      linear=LinearErrorModel(numerator=("1",),
                                              denominator=("1", "kd", "kp"),
                                              stability=("kd > 0.5*kp",),
                                              description="its PD model"))(_torque)
    assert law.has_linear_model and law.model_options == ()
    np.testing.assert_array_equal(law.characteristic_polynomial(), [1.0, 1.0, 4.0])
    assert law.error_tf({"kd": 2.0}).den[0][0].tolist() == [1.0, 2.0, 4.0]
    hint = law.hint(mc.make_scenario(law))
    assert hint.startswith("Routh verdict on its PD model, s^2 + s + 4: unstable "
                           "(stability needs kd > 0.5*kp, here 1 vs 2)")
    # placement reads the same declaration: s^2 + kd s + kp = (s+2)(s+3)
    placed = mc.design.place_gains(law, [-2, -3])
    assert placed == pytest.approx({"kd": 5.0, "kp": 6.0}, rel=1e-12)
    with pytest.raises(ValueError, match="takes no option q_star"):
        law.error_tf(q_star=(0, 0))


@pytest.mark.parametrize("kw, match", [
    ({"denominator": ("1", "kx")}, "names 'kx', which is not a gain"),
    ({"denominator": ("1", "__import__('os')")}, "only numbers, gain names"),
    ({"denominator": ("1", "kd"), "stability": ("kd",)}, "one comparison"),
])
def test_a_bad_declaration_fails_at_declaration(kw, match):
    kw.setdefault("numerator", ("1",))
    with pytest.raises(ValueError, match=match):
        control_law(name="bad-decl", gains={"kp": 1.0, "kd": 1.0},
                    linear=LinearErrorModel(**kw))(_torque)


def test_old_linear_model_decorator_still_works_but_not_twice():
    import control as ct
    law = control_law(name="old-style", gains={"kp": 4.0, "kd": 1.0})(_torque)

    @law.linear_model
    def _model(gains):
        return ct.tf([1.0], [1.0, gains["kd"], gains["kp"]])

    assert law.has_linear_model
    np.testing.assert_array_equal(law.characteristic_polynomial(), [1.0, 1.0, 4.0])
    assert routh_verdict(list(law.characteristic_polynomial())) == "stable"
    with pytest.raises(ValueError, match="declares its linear model as data"):
        get_law("inverse-dynamics").linear_model(_model)


def test_integrates_names_states():
    assert get_law("inverse-dynamics").integrates == ("z",)
    assert get_law("pid-gravity").integrates == ("z",)
    assert get_law("lyapunov").integrates == ("dhat",)
    assert get_law("pd-gravity").integrates == ()
    with pytest.raises(ValueError, match="integrates names 'w'"):
        control_law(name="bad-int", gains={"kp": 1.0}, states=("z",),
                    integrates=("w",))(_torque)


# -- the arms a law supports (issue 21: slotine-li-adaptive on 3 links) --------

def test_adaptive_law_refuses_other_arms_in_one_line():
    with pytest.raises(ValueError) as exc:
        mc.simulate("slotine-li-adaptive", t_final=0.1, arm=mc.planar_arm(3))
    assert str(exc.value) == ("law 'slotine-li-adaptive' supports 2-joint planar arms only, "
                              "not a 3-joint arm")
    assert get_law("slotine-li-adaptive").supports(2)


def test_unsupported_arm_refused_before_any_run():
    calls = []

    def torque(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        calls.append(t)
        raise AssertionError("the law ran")

    law = control_law(name="two-only", gains={"kp": 1.0}, joints=(2,))(torque)
    for engine in ("block", "fast"):
        with pytest.raises(ValueError, match="supports 2-joint arms only, not a 3-joint"):
            mc.simulate(law, t_final=0.1, arm=mc.planar_arm(3), engine=engine)
    with pytest.raises(ValueError, match="supports 2-joint arms only"):
        mc.sweep(law, [{"kp": 1.0}, {"kp": 2.0}], t_final=0.1, arm=mc.planar_arm(3),
                 progress=False)
    assert calls == []
    with pytest.raises(ValueError, match="positive whole numbers"):
        control_law(name="bad-joints", gains={"kp": 1.0}, joints=(0,))(torque)


def test_cli_adaptive_on_three_links_and_laws_listing():
    res = _cli("simulate", "--law", "slotine-li-adaptive", "--links", "3",
               "--t-final", "0.1")
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "manipctl: error: law 'slotine-li-adaptive' supports 2-joint planar arms only, "
        "not a 3-joint arm"]
    listing = _cli("laws")
    block = listing.stdout.split("slotine-li-adaptive", 1)[1].split("\n\n")[0]
    assert "arms     2-joint planar arms only" in block
    info = {i["name"]: i for i in json.loads(_cli("laws", "--json").stdout)}
    assert info["slotine-li-adaptive"]["joints"] == [2]
    assert info["inverse-dynamics"]["joints"] is None
    assert info["inverse-dynamics"]["stability"] == ["kd*kp > ki"]
    assert info["inverse-dynamics"]["integrates"] == ["z"]

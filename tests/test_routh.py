"""Tests of manipctl.design.routh: counts against independent root computations."""

import argparse
import json

import control as ct
import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from manipctl.cli.design import add_routh_parser
from manipctl.design import EPSILON, RouthArray, parse_polynomial, routh_array

S = sympy.Symbol("s")


def exact_counts(coeffs):
    """(rhp, jw, lhp, classification) from an exact factorisation and 50-digit roots.

    Independent of the Routh array: p is split into squarefree irreducible
    factors over Q (so multiplicities are exact) and each factor's roots are
    computed to 50 digits; a real part below 1e-30 is on the imaginary axis.
    """
    p = sympy.Poly([sympy.Rational(str(c)) for c in coeffs], S)
    rhp = jw = lhp = 0
    repeated_jw = False
    for f, mult in sympy.factor_list(p)[1]:
        f = sympy.Poly(f, S)
        for r in f.nroots(n=50, maxsteps=500):
            re = sympy.re(r)
            if abs(re) < sympy.Float("1e-30"):
                jw += mult
                repeated_jw |= mult > 1
            elif re > 0:
                rhp += mult
            else:
                lhp += mult
    cls = "unstable" if rhp or repeated_jw else ("marginal" if jw else "stable")
    return rhp, jw, lhp, cls


def counts(r):
    return r.rhp, r.jw, r.lhp, r.classification


# --- textbook special cases ------------------------------------------------
TEXTBOOK = [
    ([1, 1, 2, 2, 3], "zero pivot"),                 # 2 RHP
    ([1, 2, 1, 2], "jw pair"),                       # (s+2)(s^2+1): marginal
    ([1, 2, 2, 4, 11, 10], "zero pivot"),            # 2 RHP
    ([1, 0, 2, 0, 1], "repeated jw"),                # (s^2+1)^2: unstable
    ([1, 1, 6, 5, 10, 5, 5], "zero row"),            # (s^4+5s^2+5)(s^2+s+1)
    ([1, 2, 8, 12, 20, 16, 16], "zero row"),         # sympy's docstring example
    ([1, 12, 21, 10], "regular"),                    # eq. 6 with the paper's gains
    ([1, 0, 0, 0, 1], "zero row + zero pivot"),      # s^4 + 1
    ([1, 1, 0], "root at 0"),
    ([1, 0, 0], "double root at 0"),
]


@pytest.mark.parametrize("coeffs,label", TEXTBOOK)
def test_textbook_counts_match_exact_roots(coeffs, label):
    r = routh_array(coeffs)
    assert counts(r) == exact_counts(coeffs)


def test_textbook_expected_values():
    # the counts stated in the issue, checked against numpy.roots too
    assert routh_array([1, 1, 2, 2, 3]).rhp == 2
    assert np.sum(np.roots([1, 1, 2, 2, 3]).real > 0) == 2
    r = routh_array([1, 2, 1, 2])
    assert (r.classification, r.jw, r.jw_roots) == ("marginal", 2, [-sympy.I, sympy.I])
    assert routh_array([1, 2, 2, 4, 11, 10]).rhp == 2
    r = routh_array([1, 0, 2, 0, 1])
    assert (r.classification, r.jw, r.rhp) == ("unstable", 4, 0)
    r = routh_array([1, 1, 6, 5, 10, 5, 5])
    assert (r.classification, r.jw, r.lhp, r.rhp) == ("marginal", 4, 2, 0)


def test_special_case_1_epsilon_and_limits():
    r = routh_array([1, 1, 2, 2, 3])
    assert r.zero_col_infos == [(2, 1)]
    assert r.first_column[2] == EPSILON
    assert r.first_column_limits[3] == -sympy.oo
    assert r.sign_changes == 2
    assert not r.zero_row_case and r.auxiliary_polynomials is None


def test_special_case_2_auxiliary_polynomial():
    r = routh_array([1, 2, 1, 2])
    assert r.zero_row_case and r.zero_rows == [2]
    assert r.auxiliary_polynomials == [sympy.Poly(2 * S**2 + 2, S)]
    assert r.rows[2][0] == 4                       # d/ds (2 s^2 + 2) = 4 s
    # repeated jw pair: a second auxiliary polynomial
    r = routh_array([1, 0, 2, 0, 1])
    assert [a.as_expr() for a in r.auxiliary_polynomials] == [S**4 + 2 * S**2 + 1, S**2 + 1]


def test_epsilon_with_axis_roots_uses_exact_split():
    # zero pivot above the gcd: the plain epsilon method miscounts this one
    coeffs = [1, -1, 1, -1, 0, 2, 0, 2]
    r = routh_array(coeffs)
    assert r.zero_col_infos and r.split is not None
    assert counts(r) == exact_counts(coeffs)


def test_matches_sympy_docstring_table():
    r = routh_array(S**6 + 2 * S**5 + 8 * S**4 + 12 * S**3 + 20 * S**2 + 16 * S + 16)
    assert r.first_column == [1, 2, 2, 8, 6, sympy.Rational(8, 3), 16]


# --- property tests against numpy.roots ---------------------------------------
@pytest.mark.slow
@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.integers(-6, 6), min_size=2, max_size=9).filter(lambda c: c[0] != 0))
def test_counts_agree_with_numpy_roots_integers(coeffs):
    roots = np.roots(coeffs)
    assume(np.min(np.abs(roots.real)) > 1e-6)
    r = routh_array(coeffs)
    assert (r.rhp, r.jw, r.lhp) == (int(np.sum(roots.real > 0)), 0,
                                    int(np.sum(roots.real < 0)))
    assert r.classification == ("stable" if np.all(roots.real < 0) else "unstable")


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-10, 10, allow_nan=False).map(lambda x: round(x, 3)),
                min_size=2, max_size=9).filter(lambda c: abs(c[0]) > 1e-3))
@pytest.mark.slow
def test_counts_agree_with_numpy_roots_floats(coeffs):
    roots = np.roots(coeffs)
    assume(roots.size == len(coeffs) - 1 and np.min(np.abs(roots.real)) > 1e-6)
    r = routh_array(coeffs)
    assert (r.rhp, r.lhp) == (int(np.sum(roots.real > 0)), int(np.sum(roots.real < 0)))


def _small_polys(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        deg = int(rng.integers(1, 8))
        c = [int(rng.choice([1, 2, -1]))] + [int(x) for x in rng.choice([0, 0, 1, -1, 2], deg)]
        out.append(c)
    return out


@pytest.mark.parametrize("coeffs", _small_polys(60, 4))
def test_special_case_dense_polynomials_match_exact(coeffs):
    # small integer coefficients with many zeros: both special cases are frequent
    assert counts(routh_array(coeffs)) == exact_counts(coeffs)


# --- symbolic -------------------------------------------------------------
def test_eq6_conditions():
    r = routh_array("s^3 + kd*s^2 + kp*s + ki")
    kd, kp, ki = sympy.symbols("kd kp ki")
    assert r.conditions == [kd > 0, ki > 0, kd * kp > ki]
    assert [str(c) for c in r.conditions] == ["kd > 0", "ki > 0", "kd*kp > ki"]
    assert r.symbolic and r.classification == "conditional" and r.rhp is None


def test_quartic_conditions():
    r = routh_array("s^4 + a s^3 + b s^2 + c s + d")
    a, b, c, d = sympy.symbols("a b c d")
    assert r.conditions == [a > 0, d > 0, a * b > c, a * b * c > a**2 * d + c**2]


@pytest.mark.parametrize("seed", range(3))
def test_conditions_agree_with_numeric_arrays(seed):
    rng = np.random.default_rng(seed)
    r = routh_array("s^3 + kd*s^2 + kp*s + ki")
    cond = r.stability_condition
    syms = {x.name: x for x in r.free_symbols}
    for _ in range(15):
        vals = {k: int(v) for k, v in zip(("kd", "kp", "ki"), rng.integers(-3, 15, 3))}
        truth = bool(cond.subs({syms[k]: v for k, v in vals.items()}))
        numeric = r.subs(vals)
        assert truth == (numeric.classification == "stable")
        assert truth == bool(np.all(np.roots([1, vals["kd"], vals["kp"], vals["ki"]]).real
                                    < -1e-12)) or numeric.jw > 0


def test_symbolic_zero_row_is_never_asymptotically_stable():
    r = routh_array("s^3 + k s^2 + s + k")     # (s + k)(s^2 + 1) for every k
    assert r.conditions == [sympy.false]


# --- inputs ---------------------------------------------------------------
def test_input_forms_agree():
    kinds = [[1, 12, 21, 10], np.array([1.0, 12.0, 21.0, 10.0]), "1 12 21 10",
             "s^3 + 12 s^2 + 21 s + 10", S**3 + 12 * S**2 + 21 * S + 10,
             sympy.Poly(S**3 + 12 * S**2 + 21 * S + 10, S),
             ct.tf([1, 0], [1, 12, 21, 10]), ["1", "12", "21", "10"]]
    tables = [routh_array(k).rows for k in kinds]
    assert all(t == tables[0] for t in tables)


def test_floats_are_exact_and_tol_snaps():
    r = routh_array([1, 0.1, 0.2])
    assert r.coefficients == [1, sympy.Rational(1, 10), sympy.Rational(1, 5)]
    assert not routh_array([1, 1e-20, 1, 1e-20]).zero_col_infos
    snapped = routh_array([1, 1e-20, 1, 1e-20], tol=1e-12)
    assert snapped.zero_row_case or snapped.zero_col_infos


def test_leading_zeros_are_stripped():
    assert routh_array([0, 0, 1, 3, 2]).degree == 2


@pytest.mark.parametrize("bad,exc", [([0, 0], ValueError), ([1, float("nan")], ValueError),
                                     ([1, 1j], ValueError), (object(), TypeError),
                                     ([1, True], TypeError), ("1/s + 1", ValueError),
                                     (ct.tf([[[1]], [[1]]], [[[1, 1]], [[1, 2]]]), ValueError)])
def test_bad_inputs(bad, exc):
    with pytest.raises(exc):
        routh_array(bad)


def test_renderings():
    r = routh_array([1, 1, 2, 2, 3])
    text = str(r)
    assert "s^4 |" in text and "\N{GREEK SMALL LETTER EPSILON}" in text
    assert "2 sign change" in text and "epsilon" not in text
    assert r._repr_latex_().startswith("$$\\begin{array}")
    assert "<table" in r._repr_html_()
    assert "\N{GREEK SMALL LETTER EPSILON}" in r._repr_html_()
    d = json.loads(json.dumps(r.to_dict()))
    assert d["rhp"] == 2 and d["classification"] == "unstable"
    assert isinstance(RouthArray([1, 2]), RouthArray) and "stable" in repr(RouthArray([1, 2]))
    sym = routh_array("s^3 + kd*s^2 + kp*s + ki")
    assert "kd kp > ki" in str(sym) and "\\iff" in sym._repr_latex_()
    assert json.loads(json.dumps(sym.to_dict()))["conditions"][-1] == "kd*kp > ki"


def test_array_matrix_and_parser_poly():
    r = routh_array(parse_polynomial("(s+1)(s+2)(s+3)"))
    assert r.array.shape == (4, 2) and r.is_stable and not r.is_marginal


# --- CLI handler ----------------------------------------------------------
def _run(capsys, *argv):
    p = argparse.ArgumentParser()
    add_routh_parser(p.add_subparsers())
    args = p.parse_args(list(argv))
    assert args.func(args) == 0
    return capsys.readouterr().out


def test_cli_routh_json(capsys):
    out = json.loads(_run(capsys, "routh", "1", "12", "21", "10", "--json"))
    assert out == {"first_column": [1, 12, 121 / 6, 10], "sign_changes": 0, "rhp": 0,
                   "jw": 0, "lhp": 3, "classification": "stable"}
    out = json.loads(_run(capsys, "routh", "1", "-1", "2", "--json"))
    assert out["rhp"] == 2


def test_cli_routh_symbolic_and_text(capsys):
    out = json.loads(_run(capsys, "routh", "s^3 + kd*s^2 + kp*s + ki", "--json"))
    assert out["conditions"] == ["kd > 0", "ki > 0", "kd*kp > ki"]
    assert out["first_column"] == ["1", "kd", "(kd*kp - ki)/kd", "ki"]
    assert "s^3 |" in _run(capsys, "routh", "1 12 21 10")


@pytest.mark.parametrize("poly", ["__import__('os')", "s^3 + (s", "kd s^2 )", ""])
def test_cli_routh_malformed(capsys, poly):
    p = argparse.ArgumentParser()
    add_routh_parser(p.add_subparsers())
    args = p.parse_args(["routh", poly])
    with pytest.raises(ValueError):
        args.func(args)


def test_main_integration(capsys, monkeypatch):
    # through manipctl.cli.main, registering cli_design if the lead has not yet
    from manipctl import cli
    if "manipctl.cli.design" not in cli._COMMAND_MODULES:
        monkeypatch.setattr(cli, "_COMMAND_MODULES",
                            tuple(cli._COMMAND_MODULES) + ("manipctl.cli.design",))
    assert cli.main(["routh", "1", "12", "21", "10", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["classification"] == "stable"
    assert cli.main(["place", "--poles", "-1+2j", "-1-2j", "-4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {k: out[k] for k in ("kd", "kp", "ki")} == {"kd": 6, "kp": 13, "ki": 20}
    assert out["verified"]["routh"] == "stable" and out["verified"]["simulated"] == "decays"
    for argv in (["routh", "__import__('os').system('echo hi')"], ["routh", "(s+1"],
                 ["place", "--poles", "1", "-1", "-1"], ["place", "--poles", "-1+2j", "-1", "-1"]):
        assert cli.main(argv) == 2
        captured = capsys.readouterr()
        assert captured.err.startswith("manipctl: error:") and captured.out == ""
        assert len(captured.err.strip().splitlines()) == 1


# --- regression: a gain named epsilon is not the internal infinitesimal -------
def test_user_symbol_epsilon_is_a_gain(capsys):
    eps, e = sympy.symbols("epsilon e")
    named_e = routh_array("s^3 + e*s^2 + 2*s + 1").conditions
    assert named_e == [e > 0, 2 * e > 1]
    r = routh_array("s^3 + epsilon*s^2 + 2*s + 1")
    assert r.symbolic and r.classification == "conditional"
    assert r.conditions == [c.subs(e, eps) for c in named_e]
    assert r.free_symbols == {eps}
    out = json.loads(_run(capsys, "routh", "s^3 + epsilon*s^2 + 2*s + 1", "--json"))
    assert out["classification"] == "conditional"
    assert out["conditions"] == ["epsilon > 0", "2*epsilon > 1"]
    # numeric check of the conditions on both sides of the boundary
    assert r.subs({"epsilon": 1}).is_stable and not r.subs({"epsilon": "1/4"}).is_stable


def test_internal_epsilon_is_a_dummy_printed_as_epsilon():
    assert isinstance(EPSILON, sympy.Dummy) and EPSILON != sympy.Symbol("epsilon")
    assert str(EPSILON) == "epsilon" and sympy.latex(EPSILON) == r"\varepsilon"
    assert sympy.pretty(EPSILON) == "\N{GREEK SMALL LETTER EPSILON}"
    r = routh_array([1, 1, 2, 2, 3])            # special case 1
    assert r.first_column[2] is EPSILON and r.epsilon is EPSILON
    assert "\N{GREEK SMALL LETTER EPSILON}" in str(r) and r"\varepsilon" in r._repr_latex_()
    assert r.to_dict()["first_column"][2] == "epsilon"


def test_user_epsilon_together_with_special_case_1():
    # s^4 + s^3 + 2 s^2 + 2 s + epsilon: the s^2 pivot is zero for every gain, so the
    # internal infinitesimal is used; it must not be confused with the gain
    eps = sympy.Symbol("epsilon")
    r = routh_array("s^4 + s^3 + 2*s^2 + 2*s + epsilon")
    assert r.zero_col_infos == [(2, 1)] and r.first_column[2] is r.epsilon
    assert isinstance(r.epsilon, sympy.Dummy) and r.epsilon != eps
    # printed differently from the gain, so the table is unambiguous
    assert str(r.epsilon) == "\N{GREEK SMALL LETTER EPSILON}" and "(-epsilon + 2 \N{GREEK SMALL LETTER EPSILON})" in str(r)
    assert all(r.epsilon not in c.free_symbols for c in r.conditions)
    assert r.conditions == [sympy.false] or not any(
        bool(sympy.And(*r.conditions).subs(eps, v)) for v in (-2, -0.5, 0.5, 3))
    numeric = r.subs({"epsilon": 3})             # the textbook polynomial
    assert (numeric.rhp, numeric.lhp) == (2, 2)
    assert (routh_array([1, 1, 2, 2, 3]).rhp, routh_array([1, 1, 2, 2, 3]).lhp) == (2, 2)


# --- regression: subs never evaluates text ---------------------------------
@pytest.fixture
def no_eval(monkeypatch):
    """eval/exec/compile raise if they see the user's text; sympify of a str raises.

    ``sympify(str)`` imports ``parse_expr`` from ``sympy.parsing.sympy_parser``
    when called, so forbidding that (and ``eval_expr``) catches every route by
    which sympy would evaluate a string, including ``Expr.subs``.
    """
    import builtins

    import sympy.parsing.sympy_parser as sympy_parser
    current = {"text": ""}
    real = {name: getattr(builtins, name) for name in ("eval", "exec", "compile")}

    def guarded(name):
        def wrapper(source, *args, **kwargs):
            text = current["text"]
            if isinstance(source, (str, bytes)) and text and (
                    text in (source if isinstance(source, str) else source.decode())):
                raise AssertionError(f"user text reached {name}: {text!r}")
            return real[name](source, *args, **kwargs)
        return wrapper

    def forbidden(*args, **kwargs):
        raise AssertionError("sympy's string parser was called")

    real_sympify = sympy.sympify

    def sympify_guard(a, *args, **kwargs):
        if isinstance(a, str):
            raise AssertionError(f"sympify was called on the string {a!r}")
        return real_sympify(a, *args, **kwargs)

    for name in real:
        monkeypatch.setattr(builtins, name, guarded(name))
    monkeypatch.setattr(sympy_parser, "parse_expr", forbidden)
    monkeypatch.setattr(sympy_parser, "eval_expr", forbidden)
    monkeypatch.setattr(sympy, "sympify", sympify_guard)

    def use(text):
        current["text"] = text
        return text
    return use


def test_no_eval_guard_can_fail(no_eval):
    no_eval("(lambda: 3)()")
    with pytest.raises(AssertionError):
        eval("(lambda: 3)()")
    with pytest.raises(AssertionError):
        sympy.sympify("1")
    # and what the unguarded subs used to do: Expr.subs sympifies its values
    with pytest.raises(AssertionError):
        (S + sympy.Symbol("k")).subs({sympy.Symbol("k"): "(lambda: 3)()"})


@pytest.mark.parametrize("text", ["(lambda: 3)()", "__import__('os').getpid()",
                                  "k + 1", "s", "exec('1')", "[3]", "1 0"])
def test_subs_refuses_code_in_strings(no_eval, text):
    r = routh_array("s^2 + k*s + 1")
    no_eval(text)
    with pytest.raises(ValueError, match="value for 'k'"):
        r.subs({"k": text})


def test_subs_accepts_numbers_sympy_and_constant_strings(no_eval):
    r = routh_array("s^2 + k*s + 1")
    k = sympy.Symbol("k")
    no_eval("21/2")
    assert r.subs({"k": "21/2"}).polynomial.as_expr() == S**2 + sympy.Rational(21, 2) * S + 1
    assert r.subs({"k": 3}).is_stable and r.subs({k: -1.5}).rhp == 2
    assert r.subs({"k": np.float64(0.5)}).polynomial.all_coeffs()[1] == sympy.Rational(1, 2)
    assert r.subs({"k": sympy.Rational(1, 3)}).is_stable
    assert r.subs({"k": sympy.Symbol("g")}).free_symbols == {sympy.Symbol("g")}
    assert r.subs({"other": "5"}).symbolic        # unknown names are ignored


@pytest.mark.parametrize("value,exc", [(None, TypeError), ([3], TypeError), (True, TypeError),
                                       (object(), TypeError), (float("nan"), ValueError),
                                       (1 + 2j, ValueError), (sympy.true, TypeError)])
def test_subs_bad_values(value, exc):
    with pytest.raises(exc):
        routh_array("s^2 + k*s + 1").subs({"k": value})


def test_subs_bad_mapping():
    r = routh_array("s^2 + k*s + 1")
    with pytest.raises(TypeError):
        r.subs([("k", 1)])
    with pytest.raises(TypeError):
        r.subs({1: 2})


# --- regression: coefficient lists on the command line --------------------
def test_cli_routh_coefficient_lists(capsys):
    out = json.loads(_run(capsys, "routh", "1", "2", "x", "--json"))
    assert out["conditions"] == ["x > 0"]
    assert out["first_column"] == ["1", "2", "x"]
    assert "s^2 + 2 s + x" in _run(capsys, "routh", "1", "2", "x")
    assert "s^2 + 2 s + x" in _run(capsys, "routh", "1 2 x")       # one string: same rule
    cubic = json.loads(_run(capsys, "routh", "1", "kd", "kp", "ki", "--json"))
    assert cubic["conditions"] == ["kd > 0", "ki > 0", "kd*kp > ki"]
    assert json.loads(_run(capsys, "routh", "1 kd kp ki", "--json")) == cubic
    assert json.loads(_run(capsys, "routh", "1 12 21 10", "--json"))["first_column"] == \
        [1, 12, 121 / 6, 10]


@pytest.mark.parametrize("argv", [["s^3 + 12 s^2 + 21 s + 1 0"], ["1 0 + s"], ["1", "2 3"]])
def test_cli_routh_two_numbers_in_a_row(argv):
    p = argparse.ArgumentParser()
    add_routh_parser(p.add_subparsers())
    args = p.parse_args(["routh", *argv])
    with pytest.raises(ValueError, match="two numbers in a row"):
        args.func(args)


@pytest.mark.parametrize("poly, text", [
    ("kd*s^2 + ki + kp*s + s^3", "s^3 + kd s^2 + kp s + ki"),
    ("s^5 + 2 s^4 + 24 s^3 + 48 s^2 - 25 s - 50",
     "s^5 + 2 s^4 + 24 s^3 + 48 s^2 - 25 s - 50"),
    ("-s^2 + (kd + 1) s - 2", "-s^2 + (kd + 1) s - 2"),
    ([2, 0, -1], "2 s^2 - 1")])
def test_polynomial_printed_in_descending_powers(poly, text):
    r = routh_array(poly)
    assert r.polynomial_text() == text
    assert str(r).splitlines()[0] == f"Routh array of {text}"
    assert text in repr(r)
    # the same polynomial, parsed back, is the one analysed
    assert sympy.expand(parse_polynomial(text).as_expr()
                        - r.polynomial.as_expr()) == 0


def test_routh_latex_html_names_gains_and_powers_in_order():
    r = routh_array("s^3 + kd s^2 + kp s + ki")
    assert r.polynomial_text(latex=True) == r"s^{3} + k_{d}\,s^{2} + k_{p}\,s + k_{i}"
    latex = r._repr_latex_()
    rows = [line.split("&")[0].strip() for line in latex.splitlines()[1:5]]
    assert rows == ["s^{3}", "s^{2}", "s^{1}", "s^{0}"]
    assert r"\frac{k_{d} k_{p} - k_{i}}{k_{d}}" in latex
    page = r._repr_html_()
    assert page.index("<sup>3</sup>") < page.index("<sup>2</sup>") < page.index("<sup>0</sup>")
    assert "kd*kp" not in page and "**" not in page


def test_float_coefficients_print_short_but_stay_exact():
    # 1/3 and 2 + 2^-51 as floats are long exact rationals; printed as decimals
    coeffs = [1, 2.0000000000000004, 0.1, 1 / 3]
    r = routh_array(coeffs)
    text = str(r)
    assert "0.333333" in text and "3333333333333333" not in text
    assert max(len(tok) for tok in text.split()) < 20
    # the array itself keeps the exact values
    assert r.rows[1][1] == sympy.Rational(repr(1 / 3))
    assert r.classification == routh_array([sympy.Rational(repr(c)) for c in coeffs]).classification


def test_imaginary_unit_printed_as_j():
    r = routh_array([1, 2, 3, 6])          # (s + 2)(s^2 + 3)
    assert "sqrt(3)j" in str(r) and " I" not in str(r).splitlines()[-1]

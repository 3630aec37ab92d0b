"""Tests of the safe parser manipctl.design.polyparse: never evaluates user text."""

import builtins

import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

import sympy.parsing.sympy_parser as sympy_parser
from manipctl.design import (parse_coefficients, parse_complex, parse_expression,
                             parse_number, parse_polynomial)

s, kd, kp, ki = sympy.symbols("s kd kp ki")


_CURRENT = {"text": ""}


@pytest.fixture
def no_eval(monkeypatch):
    """Make eval/exec/compile raise if they ever see the user's text, and sympy's
    string parser (parse_expr, which evaluates) raise whenever it is called.

    sympy itself exec's generated code internally (e.g. monomial helpers), so
    eval/exec cannot be banned outright; instead every call is inspected.
    """
    real = {name: getattr(builtins, name) for name in ("eval", "exec", "compile")}

    def guarded(name):
        def wrapper(source, *args, **kwargs):
            text = _CURRENT["text"]
            if isinstance(source, (str, bytes)) and len(text) >= 4 and (
                    text in (source if isinstance(source, str) else source.decode())):
                raise AssertionError(f"user text reached {name}: {text!r}")
            return real[name](source, *args, **kwargs)
        return wrapper

    def forbidden(*args, **kwargs):
        raise AssertionError("sympy's parse_expr was called")

    for name in real:
        monkeypatch.setattr(builtins, name, guarded(name))
    monkeypatch.setattr(sympy_parser, "parse_expr", forbidden)
    monkeypatch.setattr(sympy_parser, "eval_expr", forbidden)

    def use(text):
        _CURRENT["text"] = text if isinstance(text, str) else " ".join(text)
        return text
    yield use
    _CURRENT["text"] = ""


VALID = [
    ("s^3 + 12*s^2 + 21*s + 10", s**3 + 12 * s**2 + 21 * s + 10),
    ("s**3 + kd*s**2 + kp*s + ki", s**3 + kd * s**2 + kp * s + ki),
    ("s^3 + kd s^2 + kp s + ki", s**3 + kd * s**2 + kp * s + ki),
    ("2s^2 + 0.5s + 1e-3", 2 * s**2 + sympy.Rational(1, 2) * s + sympy.Rational(1, 1000)),
    ("(s+1)(s+2)", s**2 + 3 * s + 2),
    ("(s + 1)^2 * (s + 10)", s**3 + 12 * s**2 + 21 * s + 10),
    ("-s^2 + .5", -s**2 + sympy.Rational(1, 2)),
    ("s^2/4 - kd/2", s**2 / 4 - kd / 2),
    ("2.5E+1 s", 25 * s),
    ("--s", s),
    ("2^3^2 s", 512 * s),
]


@pytest.mark.parametrize("text,expected", VALID)
def test_valid_expressions(no_eval, text, expected):
    no_eval(text)
    assert sympy.expand(parse_expression(text) - expected) == 0
    assert parse_polynomial(text).as_expr() == sympy.expand(expected)


@pytest.mark.parametrize("text,coeffs", [("1 12 21 10", [1, 12, 21, 10]),
                                         ("1, -2, 3.5", [1, -2, sympy.Rational(7, 2)]),
                                         (["1", "kd", "kp", "ki"], [1, kd, kp, ki]),
                                         (["1", "-1e-3"], [1, sympy.Rational(-1, 1000)])])
def test_coefficient_lists(no_eval, text, coeffs):
    no_eval(text)
    assert parse_polynomial(text).all_coeffs() == coeffs


MALICIOUS = [
    "__import__('os').system('echo pwned')",
    "__import__('os')",
    "().__class__",
    "().__class__.__bases__[0].__subclasses__()",
    "s.__class__",
    "lambda: 0",
    "open('/etc/passwd')",
    "exec('1')",
    "s; import os",
    "[1, 2]",
    "{}",
    "'s'",
    "s @ s",
    "s if s else s",
    "import os",
    "s $ 2",
]


@pytest.mark.parametrize("text", MALICIOUS)
def test_malicious_input_is_rejected_without_evaluation(no_eval, text):
    no_eval(text)
    with pytest.raises(ValueError) as info:
        parse_polynomial(text)
    msg = str(info.value)
    assert "position" in msg and "allowed" in msg


MALFORMED = [
    ("(s+1", "never closed"),
    ("s+1)", "without matching"),
    ("((s)", "never closed"),
    ("s^", "end of input"),
    ("3 +", "end of input"),
    ("*s", "unexpected"),
    ("s^0.5", "integer"),
    ("s^-1", "outside"),
    ("s^kd", "integer"),
    ("1/s", "denominator"),
    ("1/0", "division by zero"),
    ("sin(s)", "function call"),
    ("1.2.3", "'.'"),
    ("s__x", "__"),
    ("2j s", "complex"),
    ("s - s", "zero polynomial"),
    ("1e999999999", "exponent"),
    ("(a+b+c+d)^60 (e+f)^60", "too large"),
    ("(" * 200 + "s" + ")" * 200, "nested"),
    ("x" * 40, "longer"),
]


@pytest.mark.parametrize("text,fragment", MALFORMED)
def test_malformed_input_messages(no_eval, text, fragment):
    no_eval(text)
    with pytest.raises(ValueError) as info:
        parse_polynomial(text)
    assert fragment in str(info.value)


def test_error_reports_position():
    with pytest.raises(ValueError, match="position 4"):
        parse_expression("s + $")


@pytest.mark.parametrize("text", ["", "   ", "\t\n"])
def test_empty(text):
    with pytest.raises(ValueError, match="empty"):
        parse_polynomial(text)


@pytest.mark.parametrize("bad", [None, 3, b"s+1", 1.5])
def test_wrong_types(bad):
    with pytest.raises(TypeError):
        parse_polynomial(bad)


def test_unknown_symbols_in_numeric_context():
    with pytest.raises(ValueError, match="unknown symbol 'kd' where a number is required"):
        parse_number("kd")
    with pytest.raises(ValueError, match="unknown symbol 'x'"):
        parse_polynomial("s^2 + x", symbols=["kd"])
    assert parse_polynomial("s^2 + kd", symbols=["kd"]).all_coeffs() == [1, 0, kd]


def test_guard_detects_evaluation(no_eval):
    # the guard must be able to fail: evaluating the user's text trips it
    no_eval("__import__('os')")
    with pytest.raises(AssertionError):
        eval("__import__('os')")


def test_numbers_and_complex(no_eval):
    assert parse_number("1.25") == sympy.Rational(5, 4)
    assert parse_number("21/2") == sympy.Rational(21, 2)
    assert parse_complex("-1+2j") == complex(-1, 2)
    assert parse_complex("-1 - 2i") == complex(-1, -2)
    assert parse_complex("-0.5+j") == complex(-0.5, 1)
    with pytest.raises(ValueError, match="complex"):
        parse_number("1+2j")
    with pytest.raises(ValueError):
        parse_complex("-1+2k")


def test_variable_and_whitelist():
    z = sympy.Symbol("z")
    assert parse_polynomial("z^2 + 1", variable="z").gen == z
    assert parse_polynomial("z^2 + 1", variable=z).all_coeffs() == [1, 0, 1]
    with pytest.raises(ValueError):
        parse_polynomial("s", variable="__x")
    with pytest.raises(ValueError):
        parse_coefficients([])


def test_implicit_multiplication_can_be_switched_off():
    with pytest.raises(ValueError, match="implicit multiplication"):
        parse_expression("2 s", implicit_multiplication=False)


# property: printing any polynomial in s, kd with ^ and parsing it back is the identity
coef = st.integers(-20, 20)


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(coef, st.integers(0, 6), st.integers(0, 2)), min_size=1, max_size=6))
def test_round_trip_through_text(terms):
    expr = sum(c * s**i * kd**j for c, i, j in terms)
    if expr == 0:
        return
    text = str(sympy.expand(expr)).replace("**", "^")
    assert sympy.expand(parse_expression(text) - expr) == 0


# --- regression: two numbers in a row are an error, never a product -----------
@pytest.mark.parametrize("text", ["s^3 + 12 s^2 + 21 s + 1 0", "1 0 + s", "2^3 4 s",
                                  "s + 1.5 2", "(s + 1) 2 3", "1e-3 2 s", "s + 2 .5"])
def test_two_numbers_in_a_row_are_refused(no_eval, text):
    no_eval(text)
    with pytest.raises(ValueError, match="two numbers in a row") as info:
        parse_polynomial(text)
    assert "use * to multiply or give coefficients separately" in str(info.value)
    with pytest.raises(ValueError, match="two numbers in a row"):
        parse_expression(text)


def test_two_numbers_in_a_row_in_numbers_and_poles():
    with pytest.raises(ValueError, match="two numbers in a row"):
        parse_number("1 0")
    with pytest.raises(ValueError, match="two numbers in a row"):
        parse_complex("-1 2j")
    assert parse_complex("-1+2j") == complex(-1, 2)


def test_explicit_products_of_numbers_still_work():
    assert parse_polynomial("s^3 + 12 s^2 + 21 s + 1*0").all_coeffs() == [1, 12, 21, 0]
    assert parse_polynomial("(2)(3) s").all_coeffs() == [6, 0]
    assert parse_polynomial("2 s 3").all_coeffs() == [6, 0]     # a name in between


# --- regression: the coefficient-list rule for one string --------------------
x = sympy.Symbol("x")


@pytest.mark.parametrize("text,coeffs", [
    ("1 2 x", [1, 2, x]),
    ("1 kd kp ki", [1, kd, kp, ki]),
    ("1, kd, kp, ki", [1, kd, kp, ki]),
    ("1 -2 3", [1, -2, 3]),
    ("1\t12\n21 10", [1, 12, 21, 10]),
    ("kd 1.5e1", [kd, 15]),
])
def test_plain_tokens_are_a_coefficient_list(no_eval, text, coeffs):
    no_eval(text)
    assert parse_polynomial(text).all_coeffs() == coeffs


@pytest.mark.parametrize("text,expr", [
    ("kd s", kd * s),                # names the variable: an expression
    ("2 s", 2 * s),
    ("s kd", kd * s),
    ("1 - 2", sympy.Integer(-1)),    # an operator: an expression
    ("kd*kp", kd * kp),
    ("7", sympy.Integer(7)),         # a single token: a constant polynomial
])
def test_other_strings_are_expressions(text, expr):
    assert parse_polynomial(text).as_expr() == expr


def test_coefficient_list_rule_keeps_the_parser_checks(no_eval):
    for text, fragment in [("1 __import__ 2", "__"), ("1 nan 2", "finite"),
                           ("1 lambda 2", "reserved")]:
        no_eval(text)
        with pytest.raises(ValueError, match=fragment):
            parse_polynomial(text)
    z = sympy.Symbol("z")
    # with another variable, 's' is an ordinary gain name
    assert parse_polynomial("1 s 2", variable="z").all_coeffs() == [1, s, 2]
    assert parse_polynomial("1 z", variable="z").as_expr() == z

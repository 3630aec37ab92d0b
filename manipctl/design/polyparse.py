"""A restricted, safe parser for polynomials, numbers and poles.

User text is **never** evaluated as Python: there is no call to ``eval``,
``exec``, ``compile``, :func:`sympy.sympify` or :func:`sympy.parse_expr` on it
(sympy's parsers evaluate the text they are given).  Instead a small tokenizer
and a recursive-descent parser build sympy objects directly from a whitelist
of tokens:

===================  =====================================================
token                allowed form
===================  =====================================================
number               ``12``, ``1.5``, ``.5``, ``1e-3``, ``2.5E+2``
                     (converted exactly, ``0.1`` becomes ``1/10``)
imaginary number     ``2j``, ``0.5i`` (only where complex numbers are allowed)
name                 ``[A-Za-z_][A-Za-z0-9_]*`` without ``__`` anywhere,
                     at most 32 characters, not a Python keyword
                     (``s``, ``kd``, ``K_P``, ``lam``)
operators            ``+ - * / ^ **`` and parentheses ``( )``
implicit product     ``2s``, ``2 s^2``, ``kd s``, ``(s+1)(s+2)`` (optional);
                     never between two numbers: ``1 0`` or ``2^3 4`` is
                     refused ("two numbers in a row"), write ``1*0``
===================  =====================================================

**Coefficient lists.**  :func:`parse_polynomial` reads a string as a list of
coefficients, highest power first, when it is made *only* of at least two
plain tokens separated by whitespace or commas, with no operator and no
parenthesis: each token a number (optionally signed: ``-2``, ``1.5e-3``) or a
name other than the polynomial variable.  So ``"1 12 21 10"`` is
``s^3 + 12 s^2 + 21 s + 10``, ``"1 kd kp ki"`` is ``s^3 + kd s^2 + kp s + ki``
and ``"1 2 x"`` is ``s^2 + 2 s + x``.  Anything else is an expression:
``"kd s"`` (it names the variable) is ``kd*s``, and ``"1 0 + s"`` is refused
(two numbers in a row).

Anything else -- dots after names, brackets, quotes, commas inside an
expression, function calls such as ``sin(s)`` -- is rejected with a
:class:`ValueError` that names the offending token, its position and what is
allowed.  Exponents must be integer constants between 0 and
:data:`MAX_EXPONENT`, the input at most :data:`MAX_LENGTH` characters and
nested at most :data:`MAX_DEPTH` levels, so hostile input cannot exhaust
memory or the stack either.

Grammar (``^`` and ``**`` bind tighter than unary minus, and are right
associative, so ``-s^2`` is ``-(s^2)`` and ``2^3^2`` is ``2^9``)::

    expr    := term (('+' | '-') term)*
    term    := unary (('*' | '/') unary | <implicit> power)*
    unary   := ('+' | '-') unary | power
    power   := atom (('^' | '**') unary)?
    atom    := NUMBER | IMAG | NAME | '(' expr ')'
"""

from __future__ import annotations

import keyword
import math
import re
from fractions import Fraction

import sympy

# Names that read as numbers but are not finite ones: refused, never symbols.
_NON_FINITE_NAMES = frozenset({"nan", "inf", "infinity", "oo", "zoo"})

__all__ = [
    "parse_expression",
    "parse_polynomial",
    "parse_number",
    "parse_complex",
    "parse_coefficients",
    "MAX_LENGTH",
    "MAX_EXPONENT",
    "MAX_DEPTH",
    "MAX_DEGREE",
    "MAX_COEFFICIENTS",
    "MAX_SYMBOLS",
    "check_polynomial_size",
]

#: Longest accepted input text (characters).
MAX_LENGTH = 2000
#: Largest accepted integer exponent (also bounds the polynomial degree).
MAX_EXPONENT = 64
#: Deepest accepted nesting of parentheses / unary operators.
MAX_DEPTH = 100
#: Largest accepted degree of the polynomial after expansion (a nested power
#: such as ``(s^10)^10`` counts 100), also the largest exponent.
MAX_DEGREE = MAX_EXPONENT
#: Most coefficients accepted (separate arguments or one list): degree + 1.
MAX_COEFFICIENTS = MAX_DEGREE + 1
#: Most distinct names (symbolic gains) besides the polynomial variable.
MAX_SYMBOLS = 6
#: Largest accepted number of monomials of the expanded expression (upper bound).
MAX_TERMS = 5000
#: Longest accepted name.
MAX_NAME_LENGTH = 32

_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_DIGITS = frozenset("0123456789")
_NUMBER_RE = re.compile(r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_SIGNED_NUMBER_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_ALLOWED_TEXT = ("numbers (12, 1.5, 1e-3), names like s, kd, K_P, "
                 "operators + - * / ^ ** and parentheses")

# token kinds
_NUM, _IMAG, _NAME, _OP, _LPAR, _RPAR, _END = (
    "number", "imaginary number", "name", "operator", "'('", "')'", "end of input")


class _Token:
    __slots__ = ("kind", "text", "pos", "value")

    def __init__(self, kind, text, pos, value=None):
        self.kind = kind
        self.text = text
        self.pos = pos
        self.value = value

    def describe(self):
        if self.kind == _END:
            return "end of input"
        return f"{self.text!r} at position {self.pos}"


def _error(text, pos, message):
    """Build a ValueError that points at ``pos`` inside ``text``."""
    snippet = text if len(text) <= 60 else text[:57] + "..."
    return ValueError(f"{message} (in {snippet!r}, position {pos}); allowed: {_ALLOWED_TEXT}")


def _check_text(text, what="expression"):
    if not isinstance(text, str):
        raise TypeError(f"{what} must be a str, not {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ValueError(f"{what} is too long ({len(text)} characters, at most {MAX_LENGTH})")
    if not text.strip():
        raise ValueError(f"empty {what}: expected e.g. 's^3 + 12*s^2 + 21*s + 10' or '1 12 21 10'")


#: Largest accepted decimal exponent in a number literal (``1e300``).
MAX_LITERAL_EXPONENT = 300
#: Largest accepted size (bits) of an integer power of a constant.
MAX_POWER_BITS = 20000


def _to_rational(number_text, text="", pos=0):
    # Fraction parses decimal / exponent notation exactly without evaluating anything;
    # cap the exponent first so that '1e999999999' cannot allocate a huge integer.
    m = re.search(r"[eE]([+-]?\d+)$", number_text)
    if m and abs(int(m.group(1))) > MAX_LITERAL_EXPONENT:
        raise _error(text, pos, f"number {number_text!r} has a decimal exponent beyond "
                                f"+-{MAX_LITERAL_EXPONENT}")
    frac = Fraction(number_text)
    return sympy.Rational(frac.numerator, frac.denominator)


def _tokenize(text):
    """Split ``text`` into tokens; raise ValueError on any character outside the whitelist."""
    tokens = []
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if ch.isspace():
            i += 1
            continue
        # ASCII digits only: str.isdigit() also accepts '²' and other
        # Unicode digits that no number syntax here can read.
        if ch in _DIGITS or (ch == "." and i + 1 < n and text[i + 1] in _DIGITS):
            m = _NUMBER_RE.match(text, i)
            num_text = m.group(0)
            j = m.end()
            if j < n and text[j] in "jJiI" and not (j + 1 < n and (text[j + 1].isalnum()
                                                                    or text[j + 1] == "_")):
                tokens.append(_Token(_IMAG, text[i:j + 1], i, _to_rational(num_text, text, i)))
                i = j + 1
            else:
                if j < n and text[j] == ".":
                    raise _error(text, j, "unexpected '.' after a number")
                if j < n and text[j] == "_":
                    raise _error(text, j, f"digit separators '_' are not allowed in a "
                                          f"number ({text[i:j + 2]!r}...)")
                tokens.append(_Token(_NUM, num_text, i, _to_rational(num_text, text, i)))
                i = j
            continue
        if ch.isalpha() or ch == "_":
            m = _NAME_RE.match(text, i)
            if m is None:  # non-ASCII letter
                raise _error(text, i, f"invalid character {ch!r}")
            name = m.group(0)
            if "__" in name:
                raise _error(text, i, f"invalid name {name!r}: names may not contain '__'")
            if keyword.iskeyword(name):
                raise _error(text, i, f"{name!r} is a reserved word, not allowed as a name")
            if name.lower() in _NON_FINITE_NAMES:
                raise _error(text, i, f"{name!r} is not a finite number: coefficients "
                                      "must be finite")
            if len(name) > MAX_NAME_LENGTH:
                raise _error(text, i, f"name {name[:10]!r}... is longer than {MAX_NAME_LENGTH}")
            tokens.append(_Token(_NAME, name, i))
            i = m.end()
            continue
        if ch == "*" and i + 1 < n and text[i + 1] == "*":
            tokens.append(_Token(_OP, "^", i))
            i += 2
            continue
        if ch in "+-*/^":
            tokens.append(_Token(_OP, ch, i))
            i += 1
            continue
        if ch == "(":
            tokens.append(_Token(_LPAR, ch, i))
            i += 1
            continue
        if ch == ")":
            tokens.append(_Token(_RPAR, ch, i))
            i += 1
            continue
        raise _error(text, i, f"invalid character {ch!r}")
    tokens.append(_Token(_END, "", n))
    return tokens


class _Parser:
    """Recursive-descent parser producing sympy expressions (see module docstring)."""

    def __init__(self, text, *, symbols=None, allow_complex=False, implicit=True,
                 numeric=False):
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0
        self.depth = 0
        self.allow_complex = allow_complex
        self.implicit = implicit
        self.numeric = numeric
        self.symbols = None if symbols is None else {str(k): v for k, v in symbols.items()}
        self.created = {}

    # -- helpers ---------------------------------------------------------
    @property
    def tok(self):
        return self.tokens[self.i]

    def advance(self):
        tok = self.tokens[self.i]
        self.i += 1
        return tok

    def fail(self, tok, message):
        return _error(self.text, tok.pos, message)

    def enter(self, tok):
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self.fail(tok, f"expression nested deeper than {MAX_DEPTH} levels")

    # -- grammar ---------------------------------------------------------
    def parse(self):
        if self.tok.kind == _END:
            raise ValueError("empty expression")
        value, _, _ = self.expr()
        if self.tok.kind != _END:
            tok = self.tok
            if tok.kind == _RPAR:
                raise self.fail(tok, "unbalanced parentheses: ')' without matching '('")
            raise self.fail(tok, f"unexpected {tok.kind} {tok.describe()}")
        return value

    # Every grammar method returns (expr, terms, degree): upper bounds on the number of
    # monomials and on the total degree of the expanded expression, so that an input such as
    # (a+b+c+d)^60 * (e+f)^60 is refused before sympy.expand spends minutes on it.
    def check_size(self, tok, terms, degree=0):
        if terms > MAX_TERMS:
            raise self.fail(tok, f"expression too large to expand (more than {MAX_TERMS} terms)")
        if degree > MAX_DEGREE:
            raise self.fail(tok, f"degree after expansion would be up to {degree}: at most "
                                 f"{MAX_DEGREE} (manipctl.design.polyparse.MAX_DEGREE)")
        return terms

    def expr(self):
        value, terms, deg = self.term()
        while self.tok.kind == _OP and self.tok.text in "+-":
            tok = self.advance()
            rhs, rterms, rdeg = self.term()
            value = value + rhs if tok.text == "+" else value - rhs
            terms, deg = self.check_size(tok, terms + rterms), max(deg, rdeg)
        return value, terms, deg

    def _starts_atom(self, tok):
        return tok.kind in (_NUM, _IMAG, _NAME, _LPAR)

    def term(self):
        value, terms, deg = self.unary()
        while True:
            tok = self.tok
            if tok.kind == _OP and tok.text in "*/":
                self.advance()
                rhs, rterms, rdeg = self.unary()
                if tok.text == "*":
                    value = value * rhs
                else:
                    if rhs == 0:
                        raise self.fail(tok, "division by zero")
                    value = value / rhs
            elif self._starts_atom(tok):
                if not self.implicit:
                    raise self.fail(tok, f"missing operator before {tok.describe()} "
                                         "(implicit multiplication is switched off)")
                prev = self.tokens[self.i - 1]
                if tok.kind in (_NUM, _IMAG) and prev.kind in (_NUM, _IMAG):
                    raise self.fail(tok, f"two numbers in a row ({prev.text!r} then "
                                         f"{tok.text!r}): use * to multiply or give "
                                         "coefficients separately")
                rhs, rterms, rdeg = self.power()
                value = value * rhs
            else:
                return value, terms, deg
            terms, deg = self.check_size(tok, terms * rterms, deg + rdeg), deg + rdeg

    def unary(self):
        tok = self.tok
        if tok.kind == _OP and tok.text in "+-":
            self.advance()
            self.enter(tok)
            operand, terms, deg = self.unary()
            self.depth -= 1
            return (operand if tok.text == "+" else -operand), terms, deg
        return self.power()

    def power(self):
        base, terms, deg = self.atom()
        tok = self.tok
        if tok.kind == _OP and tok.text == "^":
            self.advance()
            self.enter(tok)
            exponent, _, _ = self.unary()
            self.depth -= 1
            if not (exponent.is_Integer):
                raise self.fail(tok, f"exponent must be an integer constant, got {exponent}")
            if not 0 <= int(exponent) <= MAX_EXPONENT:
                shown = str(exponent) if len(str(exponent)) < 20 else str(exponent)[:17] + "..."
                raise self.fail(tok, f"exponent {shown} is outside 0..{MAX_EXPONENT} "
                                     "(manipctl.design.polyparse.MAX_EXPONENT)")
            if base == 0 and exponent == 0:
                raise self.fail(tok, "0^0 is undefined")
            if base.is_Rational and base != 0:
                bits = max(abs(base.p).bit_length(), abs(base.q).bit_length())
                if bits * int(exponent) > MAX_POWER_BITS:
                    raise self.fail(tok, "number too large (power of a constant exceeds "
                                         f"{MAX_POWER_BITS} bits)")
            e = int(exponent)
            # multinomial bound, and the number of monomials of degree <= e*deg in k names
            k = len(base.free_symbols)
            bound = min(math.comb(e + terms - 1, terms - 1) if terms > 1 else 1,
                        math.comb(e * deg + k, k))
            return base ** exponent, self.check_size(tok, bound, e * deg), e * deg
        return base, terms, deg

    def atom(self):
        tok = self.tok
        if tok.kind == _NUM:
            self.advance()
            return tok.value, 1, 0
        if tok.kind == _IMAG:
            if not self.allow_complex:
                raise self.fail(tok, f"complex number {tok.text!r} is not allowed here "
                                     "(polynomial coefficients must be real)")
            self.advance()
            return tok.value * sympy.I, 1, 0
        if tok.kind == _NAME:
            self.advance()
            if self.tok.kind == _LPAR and self.tok.pos == tok.pos + len(tok.text):
                raise self.fail(tok, f"{tok.text}(...) looks like a function call; function "
                                     "calls are not allowed (write k*(s+1) for a product)")
            return self.name(tok), 1, 1
        if tok.kind == _LPAR:
            self.advance()
            self.enter(tok)
            if self.tok.kind == _RPAR:
                raise self.fail(self.tok, "empty parentheses '()'")
            value, terms, deg = self.expr()
            if self.tok.kind != _RPAR:
                if self.tok.kind == _END:
                    raise self.fail(tok, "unbalanced parentheses: '(' is never closed")
                raise self.fail(self.tok, f"expected ')' but found {self.tok.describe()}")
            self.advance()
            self.depth -= 1
            return value, terms, deg
        if tok.kind == _END:
            raise self.fail(tok, "unexpected end of input: expected a number, a name or '('")
        if tok.kind == _RPAR:
            raise self.fail(tok, "unexpected ')': expected a number, a name or '('")
        raise self.fail(tok, f"unexpected {tok.kind} {tok.describe()}: "
                             "expected a number, a name or '('")

    def name(self, tok):
        name = tok.text
        if self.allow_complex and name in ("j", "i", "I", "J"):
            return sympy.I
        if self.numeric:
            raise self.fail(tok, f"unknown symbol {name!r} where a number is required")
        if self.symbols is not None:
            if name not in self.symbols:
                allowed = ", ".join(sorted(self.symbols)) or "none"
                raise self.fail(tok, f"unknown symbol {name!r} (allowed names: {allowed})")
            return self.symbols[name]
        if name not in self.created:
            self.created[name] = sympy.Symbol(name)
        return self.created[name]


def _symbol_table(symbols, variable=None):
    """Normalise a ``symbols`` argument to ``{name: Symbol}`` (or None = any name)."""
    if symbols is None:
        return None
    table = {}
    for item in symbols:
        sym = item if isinstance(item, sympy.Symbol) else sympy.Symbol(str(item))
        if not _NAME_RE.fullmatch(sym.name) or "__" in sym.name:
            raise ValueError(f"invalid symbol name {sym.name!r} in symbols")
        table[sym.name] = sym
    if variable is not None:
        table.setdefault(variable.name, variable)
    return table


def parse_expression(text, symbols=None, *, implicit_multiplication=True):
    """Parse an arithmetic expression into a sympy expression, safely.

    Parameters
    ----------
    text : str
        Expression such as ``"s^3 + kd*s^2 + kp*s + ki"`` built from numbers,
        names, ``+ - * / ^ **`` and parentheses (see the module docstring).
    symbols : iterable of str or sympy.Symbol, optional
        Whitelist of names that may appear.  ``None`` (default) accepts any
        name matching ``[A-Za-z_][A-Za-z0-9_]*`` that contains no ``__``;
        names become plain :class:`sympy.Symbol` objects.
    implicit_multiplication : bool, optional
        Accept juxtaposition as a product (``2s``, ``kd s``, ``(s+1)(s+2)``).
        Default True.

    Returns
    -------
    sympy.Expr
        The expression, with numbers converted exactly to rationals.

    Raises
    ------
    ValueError
        If the text is empty, too long, contains a character or name that is
        not allowed, has unbalanced parentheses, a function call, two numbers
        in a row (``"1 0"``: use ``*``), a non-integer or too large exponent,
        or a division by zero.  The message gives the
        offending token and its position.
    TypeError
        If ``text`` is not a string.

    Examples
    --------
    >>> parse_expression("s^3 + kd*s^2 + kp*s + ki")
    kd*s**2 + ki + kp*s + s**3
    >>> parse_expression("0.5 s")
    s/2
    """
    _check_text(text)
    parser = _Parser(text, symbols=_symbol_table(symbols),
                     implicit=implicit_multiplication)
    return sympy.expand(parser.parse())


def parse_number(text, *, allow_complex=False):
    """Parse a constant (no symbols) given as text, safely.

    Parameters
    ----------
    text : str
        A constant expression such as ``"12"``, ``"-1.5e-3"``, ``"21/2"`` or,
        if ``allow_complex``, ``"-1+2j"`` (``j``, ``i`` or ``I`` alone is the
        imaginary unit).
    allow_complex : bool, optional
        Accept imaginary parts.  Default False.

    Returns
    -------
    sympy.Expr
        An exact sympy number (Rational, or Rational + Rational*I).

    Raises
    ------
    ValueError
        On malformed text or if a name other than the imaginary unit appears
        ("unknown symbol ... where a number is required").
    TypeError
        If ``text`` is not a string.

    Examples
    --------
    >>> parse_number("1.25")
    5/4
    >>> parse_number("-1+2j", allow_complex=True)
    -1 + 2*I
    """
    _check_text(text, "number")
    parser = _Parser(text, allow_complex=allow_complex, numeric=True)
    return sympy.expand(parser.parse())


def parse_complex(text):
    """Parse a (possibly complex) number such as a pole, safely.

    Parameters
    ----------
    text : str
        ``"-10"``, ``"-1+2j"``, ``"-1 - 2i"``, ``"-0.5+j"`` ...

    Returns
    -------
    complex
        The value as a Python complex number.

    Raises
    ------
    ValueError
        On malformed text or names other than the imaginary unit.
    TypeError
        If ``text`` is not a string.

    Examples
    --------
    >>> parse_complex("-1+2j")
    (-1+2j)
    """
    value = parse_number(text, allow_complex=True)
    re_part, im_part = value.as_real_imag()
    return complex(float(re_part), float(im_part))


def parse_coefficients(items, symbols=None):
    """Parse a list of coefficient strings (highest power first), safely.

    Parameters
    ----------
    items : str or sequence of str
        Either one string of whitespace/comma separated numbers
        (``"1 12 21 10"``) or a sequence whose items are each an expression
        (``["1", "kd", "kp", "ki"]``).
    symbols : iterable of str or sympy.Symbol, optional
        Whitelist of names allowed in the coefficients (default: any valid
        name).

    Returns
    -------
    list of sympy.Expr
        The coefficients, highest power first.

    Raises
    ------
    ValueError
        If the list is empty or an item is malformed; the message names the
        item.
    TypeError
        If an item is not a string.

    Examples
    --------
    >>> parse_coefficients("1 12 21 10")
    [1, 12, 21, 10]
    >>> parse_coefficients(["1", "kd", "kp", "ki"])
    [1, kd, kp, ki]
    """
    if isinstance(items, str):
        _check_text(items, "coefficient list")
        items = [it for it in re.split(r"[\s,]+", items.strip()) if it]
    items = list(items)
    if not items:
        raise ValueError("empty coefficient list: expected e.g. '1 12 21 10'")
    if len(items) > MAX_COEFFICIENTS:
        raise ValueError(f"{len(items)} coefficients: at most {MAX_COEFFICIENTS} (degree "
                         f"{MAX_DEGREE}, manipctl.design.polyparse.MAX_COEFFICIENTS)")
    table = _symbol_table(symbols)
    coeffs = []
    for k, item in enumerate(items):
        if not isinstance(item, str):
            raise TypeError(f"coefficient {k} must be a str, not {type(item).__name__}")
        try:
            coeffs.append(parse_expression(item, table))
        except ValueError as exc:
            raise ValueError(f"coefficient {k + 1} ({item!r}): {exc}") from None
    return coeffs


def _looks_like_coefficient_list(text, variable):
    """True for >= 2 plain tokens (signed numbers, or names other than `variable`)."""
    parts = [p for p in re.split(r"[\s,]+", text.strip()) if p]
    return len(parts) >= 2 and all(
        _SIGNED_NUMBER_RE.fullmatch(p) or (_NAME_RE.fullmatch(p) and p != variable)
        for p in parts)


def parse_polynomial(text, variable="s", symbols=None, *, implicit_multiplication=True):
    """Parse a polynomial in ``variable`` from text or a coefficient list, safely.

    Parameters
    ----------
    text : str or sequence of str
        An expression in the variable (``"s^3 + 12*s^2 + 21*s + 10"``,
        ``"s^3 + kd s^2 + kp s + ki"``, ``"(s+1)^2 (s+10)"``), or coefficients
        highest power first.  Rule: a string made only of at least two
        whitespace/comma separated plain tokens -- numbers (``-2``, ``1.5``)
        or names other than the variable -- with no operator or parenthesis is
        a coefficient list (``"1 12 21 10"``, ``"1 kd kp ki"``, ``"1 2 x"``);
        any other string is an expression, in which two numbers in a row
        (``"s + 1 0"``) are an error, never a product.  A list of strings is a
        coefficient list whose items are each an expression
        (``["1", "kd", "kp", "ki"]``).
    variable : str or sympy.Symbol, optional
        The polynomial variable, default ``"s"``.
    symbols : iterable of str or sympy.Symbol, optional
        Whitelist of other names (gains) allowed; default any valid name.
        The variable is always allowed.
    implicit_multiplication : bool, optional
        Accept ``2s`` or ``kd s`` as products.  Default True.

    Returns
    -------
    sympy.Poly
        Polynomial in ``variable``; its coefficients may contain other symbols.

    Raises
    ------
    ValueError
        On malformed text (see :func:`parse_expression`; two numbers in a row
        inside an expression, ``"s^2 + 1 0"``, are refused), or if the result
        is not a polynomial in the variable (e.g. ``1/s``), or is identically 0.
    TypeError
        If ``text`` is neither a string nor a sequence of strings.

    Examples
    --------
    >>> parse_polynomial("s^3 + 12 s^2 + 21 s + 10").all_coeffs()
    [1, 12, 21, 10]
    >>> parse_polynomial("1 12 21 10").all_coeffs()
    [1, 12, 21, 10]
    >>> parse_polynomial("1 2 x").all_coeffs()
    [1, 2, x]
    >>> parse_polynomial("s^3 + kd*s^2 + kp*s + ki").all_coeffs()
    [1, kd, kp, ki]
    """
    var = variable if isinstance(variable, sympy.Symbol) else sympy.Symbol(str(variable))
    if not _NAME_RE.fullmatch(var.name) or "__" in var.name:
        raise ValueError(f"invalid variable name {var.name!r}")
    table = _symbol_table(symbols, var)
    if not isinstance(text, str):
        if isinstance(text, (bytes, bytearray)) or not hasattr(text, "__iter__"):
            raise TypeError(f"polynomial must be a str or a list of str, "
                            f"not {type(text).__name__}")
        coeffs = parse_coefficients(list(text), table)
        if any(c.has(var) for c in coeffs):
            raise ValueError(f"coefficients must not contain the variable {var.name!r}")
        expr = sum(c * var ** k for k, c in enumerate(reversed(coeffs)))
    elif _looks_like_coefficient_list(text, var.name):
        coeffs = parse_coefficients(text, table)
        expr = sum(c * var ** k for k, c in enumerate(reversed(coeffs)))
    else:
        _check_text(text, "polynomial")
        parser = _Parser(text, symbols=table, implicit=implicit_multiplication)
        if table is None:
            parser.created[var.name] = var
        expr = sympy.expand(parser.parse())
    expr = sympy.expand(expr)
    num, den = sympy.fraction(sympy.together(expr))
    if den.has(var):
        raise ValueError(f"{text!r} is not a polynomial in {var.name}: "
                         f"{var.name} appears in a denominator")
    poly = sympy.Poly(expr, var)
    if poly.is_zero:
        raise ValueError(f"{text!r} is the zero polynomial")
    check_polynomial_size(poly.all_coeffs(), var)
    return poly


def check_polynomial_size(coeffs, variable=None):
    """Refuse a polynomial beyond the documented limits, naming the limit.

    Parameters
    ----------
    coeffs : sequence of sympy.Expr
        Coefficients, highest power first.
    variable : sympy.Symbol, optional
        The polynomial variable (not counted as a symbol).

    Returns
    -------
    None

    Raises
    ------
    ValueError
        If the degree exceeds :data:`MAX_DEGREE` or the coefficients hold
        more than :data:`MAX_SYMBOLS` names.
    """
    degree = len(coeffs) - 1
    if degree > MAX_DEGREE:
        raise ValueError(f"polynomial of degree {degree}: at most {MAX_DEGREE} "
                         "(manipctl.design.polyparse.MAX_DEGREE)")
    names = set()
    for c in coeffs:
        names |= {x.name for x in getattr(c, "free_symbols", ())}
    if variable is not None:
        names.discard(getattr(variable, "name", str(variable)))
    if len(names) > MAX_SYMBOLS:
        raise ValueError(f"{len(names)} symbols ({', '.join(sorted(names))}): at most "
                         f"{MAX_SYMBOLS} (manipctl.design.polyparse.MAX_SYMBOLS)")

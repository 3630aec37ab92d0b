"""Routh--Hurwitz arrays with exact arithmetic, both special cases and symbolic gains.

:func:`routh_array` builds the full Routh array of a real polynomial given as
coefficients, as the denominator of a :class:`control.TransferFunction`, as
text (parsed safely by :mod:`manipctl.design.polyparse`) or as a sympy
expression whose coefficients may contain symbolic gains, e.g. the
characteristic polynomial of the paper's eq. 6,
``s^3 + kd s^2 + kp s + ki``.

Arithmetic is exact: integers, decimal strings and floats become sympy
rationals (a float ``x`` becomes the rational of ``repr(x)``, the shortest
decimal that round-trips, so ``0.1`` is ``1/10``), so a zero in the array is a
true zero and both special cases are detected exactly:

* **special case 1** (first element of a non-zero row is zero): the zero is
  replaced by a positive infinitesimal ``epsilon`` and the signs of the first
  column are those of the exact leading terms as ``epsilon -> 0+``
  (:attr:`RouthArray.first_column_limits` holds the sympy limits);
* **special case 2** (a row of zeros): the row above gives the auxiliary
  polynomial ``A(s)`` (a factor of the polynomial holding every root that is
  mirrored about the origin, hence every imaginary-axis root); the zero row is
  replaced by the coefficients of ``A'(s)``.  The imaginary-axis roots are
  the real roots ``w`` of ``A(jw)``, found exactly, so simple ``jw`` roots give
  ``'marginal'`` and repeated ones ``'unstable'``.

Floats that are themselves the result of rounding (for example coefficients
of ``control.tf`` objects built from products) are taken at face value: a
coefficient ``1e-17`` is not zero.  Pass ``tol`` to snap coefficients and
numeric array entries with ``|x| <= tol * scale`` to exactly zero, where
``scale`` is the largest magnitude among the coefficients (for the
polynomial) or among the two rows an entry is computed from.

Relation to sympy's ``RouthHurwitz`` (``sympy.physics.control``, unreleased
in sympy 1.14); the names are mirrored so users can move later:

====================================  ==================================================
sympy ``RouthHurwitz``                :class:`RouthArray`
====================================  ==================================================
``RouthHurwitz(p, s)`` (a Matrix)     ``routh_array(p, s)`` or ``RouthArray(p, s)``;
                                      ``.array`` is the sympy Matrix, ``.rows`` lists
``table[:, 0]``                       ``.first_column``
``.zero_col_infos``                   ``.zero_col_infos`` (same ``(row, n_zeros)``
                                      tuples; we then use epsilon, sympy an extended
                                      table)
``.zero_row_case``                    ``.zero_row_case``
``.auxiliary_polynomials``            ``.auxiliary_polynomials`` (``None`` without a
                                      zero row)
``negative_real_part_conditions``     ``.conditions`` (simplified inequalities)
====================================  ==================================================
"""

from __future__ import annotations

import html
import math
import numbers
from fractions import Fraction

import numpy as np
import sympy


from ..laws.registry import get_law
from .polyparse import (MAX_DEGREE, MAX_SYMBOLS, check_polynomial_size, parse_number,
                        parse_polynomial)

#: Largest degree of a polynomial with symbolic coefficients (the symbolic
#: array and its conditions grow too fast beyond it).
MAX_SYMBOLIC_DEGREE = 6
#: Largest degree at which a zero first-column entry is handled by the
#: epsilon method (exact, but its rational functions of epsilon grow fast).
MAX_EPSILON_DEGREE = 16
#: Most monomials (over all coefficients) of a symbolic polynomial.
MAX_SYMBOLIC_TERMS = 24
#: Bound on degree x total size (bits) of the exact numeric coefficients:
#: the entries of an exact array grow about linearly in both.
MAX_EXACT_SIZE = 1_000_000
#: Work bound of one Routh array, in exact entry operations, counted between
#: operations: a backstop behind the static limits.  A count, not seconds,
#: so that the answer never depends on the machine's load.
MAX_WORK_OPS = 1_000_000


def _refuse_work(what):
    raise ValueError(f"the Routh array {what} needs more than {MAX_WORK_OPS} exact "
                     "operations (manipctl.design.routh.MAX_WORK_OPS): refused; "
                     "use fewer symbols or a lower degree")

__all__ = ["RouthArray", "routh_array", "routh_verdict", "EPSILON"]

class _Infinitesimal(sympy.Dummy):
    """The positive infinitesimal of special case 1 (prints as ``epsilon`` / ``ε``).

    A :class:`sympy.Dummy`, so it is never equal to a user's symbol, even one
    named ``epsilon``; only its printed forms use the name.
    """

    def _sympystr(self, printer):
        return "epsilon"

    def _latex(self, printer):
        return r"\varepsilon"

    def _pretty(self, printer):
        from sympy.printing.pretty.stringpict import prettyForm
        return prettyForm("\N{GREEK SMALL LETTER EPSILON}")


class _GreekInfinitesimal(_Infinitesimal):
    """The infinitesimal printed ``ε`` in text too, used when a gain is named ``epsilon``."""

    def _sympystr(self, printer):
        return "\N{GREEK SMALL LETTER EPSILON}"


#: The infinitesimal used by special case 1.  It is a :class:`sympy.Dummy`
#: (printed ``epsilon`` in text, ``\varepsilon`` in LaTeX, ``ε`` pretty-printed),
#: so a gain the user calls ``epsilon`` is a separate, ordinary symbol.  It has
#: no assumptions (which would make sympy's arithmetic slow); it is always
#: understood as ``epsilon -> 0+``, and signs are decided from exact leading
#: terms in ``epsilon``.  (If the polynomial has a symbol named ``epsilon``,
#: an array uses a second such Dummy printed ``ε`` in text as well, so that the
#: two never look alike; :attr:`RouthArray.epsilon` is the one used.)
EPSILON = _Infinitesimal("epsilon")
_EPSILON_GREEK = _GreekInfinitesimal("epsilon")


# ----------------------------------------------------------------------------
# input normalisation
# ----------------------------------------------------------------------------
def _exact_number(value, index):
    """Convert one numeric coefficient to an exact sympy number."""
    if isinstance(value, sympy.Basic):
        return value
    if isinstance(value, (bool, np.bool_)):
        raise TypeError(f"coefficient {index} is a bool, expected a real number")
    if isinstance(value, numbers.Integral):
        return sympy.Integer(int(value))
    if isinstance(value, Fraction):
        return sympy.Rational(value.numerator, value.denominator)
    if isinstance(value, numbers.Real):
        x = float(value)
        if not math.isfinite(x):
            raise ValueError(f"coefficient {index} is not finite ({x})")
        return sympy.Rational(repr(x))
    if isinstance(value, (numbers.Complex, np.complexfloating)):
        # never silently made real, even with a zero imaginary part
        raise ValueError(f"coefficient {index} is complex ({value}); "
                         "a Routh array needs real coefficients")
    raise TypeError(f"coefficient {index} has unsupported type {type(value).__name__}")


def _pick_variable(expr, var):
    if var is not None:
        return var if isinstance(var, sympy.Symbol) else sympy.Symbol(str(var))
    free = sorted(expr.free_symbols, key=lambda x: x.name)
    named_s = [x for x in free if x.name == "s"]
    if named_s:
        return named_s[0]
    if len(free) == 1:
        return free[0]
    if not free:
        return sympy.Symbol("s")
    raise ValueError("cannot tell the polynomial variable among "
                     f"{', '.join(x.name for x in free)}: pass var=...")


def _normalise(poly, var):
    """Return (coefficients highest power first, variable) for any accepted input."""
    import control

    if isinstance(poly, str) or (isinstance(poly, (list, tuple)) and poly
                                 and all(isinstance(c, str) for c in poly)):
        variable = "s" if var is None else var
        p = parse_polynomial(poly if isinstance(poly, str) else list(poly), variable)
        return list(p.all_coeffs()), p.gen
    if isinstance(poly, control.TransferFunction):
        if poly.ninputs != 1 or poly.noutputs != 1:
            raise ValueError("routh_array needs a SISO TransferFunction "
                             f"(got {poly.noutputs}x{poly.ninputs})")
        den = np.atleast_1d(np.asarray(poly.den[0][0]))
        var = _pick_variable(sympy.Integer(0), var)
        return [_exact_number(c, k) for k, c in enumerate(den)], var
    if isinstance(poly, sympy.Poly):
        if var is None:
            if len(poly.gens) != 1:
                var = _pick_variable(poly.as_expr(), None)
            else:
                var = poly.gens[0]
        var = _pick_variable(sympy.Integer(0), var)
        return list(sympy.Poly(poly.as_expr(), var).all_coeffs()), var
    if isinstance(poly, sympy.Basic):
        if not isinstance(poly, sympy.Expr):
            raise TypeError(f"expected a polynomial expression, got {type(poly).__name__}")
        var = _pick_variable(poly, var)
        expr = sympy.together(sympy.expand(poly))
        num, den = sympy.fraction(expr)
        if den.has(var):
            raise ValueError(f"{poly} is not a polynomial in {var}")
        try:
            return list(sympy.Poly(sympy.expand(poly), var).all_coeffs()), var
        except sympy.PolynomialError as exc:
            raise ValueError(f"{poly} is not a polynomial in {var}: {exc}") from None
    if isinstance(poly, (numbers.Number, np.number)):
        poly = [poly]
    try:
        items = list(np.asarray(poly, dtype=object).ravel()) if not isinstance(
            poly, (list, tuple)) else list(poly)
    except TypeError:
        raise TypeError(f"unsupported polynomial type {type(poly).__name__}") from None
    coeffs = []
    for k, c in enumerate(items):
        if isinstance(c, str):
            raise TypeError("mix of strings and numbers in the coefficient list; "
                            "give all coefficients as strings or all as numbers")
        coeffs.append(_exact_number(c, k))
    var = _pick_variable(sympy.Integer(0), var)
    return coeffs, var


def _substitution_value(val, key):
    """A safe exact value for :meth:`RouthArray.subs` (never evaluates text)."""
    if isinstance(val, str):
        try:
            return parse_number(val)
        except ValueError as exc:
            raise ValueError(f"value for {key!r}: {exc}") from None
    if isinstance(val, (bool, np.bool_)):
        raise TypeError(f"value for {key!r} is a bool, expected a real number")
    if isinstance(val, sympy.Basic):
        if not isinstance(val, sympy.Expr):
            raise TypeError(f"value for {key!r} must be a sympy expression, not "
                            f"{type(val).__name__}")
        return val
    if isinstance(val, (numbers.Number, np.number)):
        try:
            return _exact_number(val, key)
        except ValueError as exc:
            raise ValueError(f"value for {key!r}: {exc}") from None
    raise TypeError(f"value for {key!r} must be a number, a sympy expression or a str "
                    f"holding a constant, not {type(val).__name__}")


def _exact_is_zero(x):
    x = sympy.cancel(x)
    if x == 0:
        return True
    if x.is_Rational or x.free_symbols:
        return False
    # irrational constants: best effort exact test
    return bool(x.equals(0))


def _leading_sign_expr(x, eps=EPSILON):
    """Expression whose sign equals the sign of ``x`` as eps -> 0+ (x itself if no eps)."""
    x = sympy.cancel(x)
    if not x.has(eps):
        return x
    num, den = sympy.fraction(x)
    lead = []
    for part in (num, den):
        coeffs = sympy.Poly(part, eps).all_coeffs()[::-1]  # lowest power first
        lead.append(next(c for c in coeffs if c != 0))
    return sympy.cancel(lead[0] * lead[1])


def _sign(x):
    """Sign (+1/-1/0) of a numeric expression, exactly."""
    if x.is_Rational:
        return 1 if x > 0 else (-1 if x < 0 else 0)
    s = sympy.sign(sympy.nsimplify(x) if x.is_Float else x)
    if s.is_Integer:
        return int(s)
    raise ValueError(f"cannot decide the sign of {x}")


def _relational(expr):
    """``expr > 0`` rewritten with positive terms left, negated negative terms right."""
    expr = sympy.expand(expr)
    pos, neg = [], []
    for term in sympy.Add.make_args(expr):
        coeff, _ = term.as_coeff_Mul()
        (neg if coeff.is_negative else pos).append(term)
    lhs, rhs = sympy.Add(*pos), -sympy.Add(*neg)
    if not neg:
        return sympy.StrictGreaterThan(lhs, 0, evaluate=False)
    if not pos:
        return sympy.StrictLessThan(rhs, 0, evaluate=False)
    return sympy.StrictGreaterThan(lhs, rhs, evaluate=False)


# ----------------------------------------------------------------------------
# the result object
# ----------------------------------------------------------------------------
class RouthArray:
    """Routh array of a real polynomial, with counts, special cases and conditions.

    Usually built with :func:`routh_array`; the constructor takes the same
    arguments.

    Parameters
    ----------
    poly : sequence of numbers or str, str, control.TransferFunction, sympy.Expr or sympy.Poly
        The polynomial: coefficients highest power first (``[1, 12, 21, 10]``),
        text (``"s^3 + kd*s^2 + kp*s + ki"``, parsed without eval), a SISO
        transfer function (its denominator is used) or a sympy polynomial whose
        coefficients may contain symbols.
    var : str or sympy.Symbol, optional
        The polynomial variable.  Default: ``s`` (or the only free symbol of a
        sympy expression).
    tol : float, optional
        Relative tolerance below which numeric coefficients and array entries
        are snapped to exactly zero.  Default 0: exact tests only.

    Attributes
    ----------
    polynomial : sympy.Poly
        The polynomial analysed (leading zeros removed).
    variable : sympy.Symbol
        Its variable.
    degree : int
        Its degree ``n``; the array has ``n + 1`` rows.
    rows : list of list of sympy.Expr
        Every row of the array, padded with zeros to ``n // 2 + 1`` entries;
        row ``i`` belongs to the power ``s^(n-i)``.
    zero_col_infos : list of tuple
        ``(row, n_zeros)`` for each row whose first element was zero although
        the row was not (special case 1); that zero was replaced by
        :attr:`epsilon`.
    epsilon : sympy.Dummy
        The positive infinitesimal of special case 1: :data:`EPSILON`
        (printed ``epsilon``), or, if a symbol of the polynomial is itself
        named ``epsilon``, another Dummy printed ``ε``.
    zero_row_case : bool
        True if a row of zeros occurred (special case 2).
    zero_rows : list of int
        Indices of the rows that were zero and were replaced by ``A'(s)``.
    symbolic : bool
        True if coefficients contain symbols other than the variable; then
        the counts are ``None`` and :attr:`conditions` hold.

    Examples
    --------
    >>> r = routh_array([1, 12, 21, 10])      # eq. 6 with the paper's gains
    >>> r.first_column
    [1, 12, 121/6, 10]
    >>> r.classification, r.lhp, r.jw, r.rhp
    ('stable', 3, 0, 0)
    """

    def __init__(self, poly, var=None, *, tol=0.0):
        coeffs, variable = _normalise(poly, var)
        if tol < 0 or not math.isfinite(tol):
            raise ValueError(f"tol must be a finite number >= 0, got {tol}")
        self.tol = float(tol)
        self.variable = variable
        coeffs = [sympy.sympify(c) if not isinstance(c, sympy.Basic) else c for c in coeffs]
        for c in coeffs:
            if c.has(variable):
                raise ValueError(f"coefficient {c} contains the variable {variable}")
            if c.has(sympy.I) or (c.is_number and c.is_real is False):
                raise ValueError(f"coefficient {c} is not real; a Routh array needs real "
                                 "coefficients")
        if self.tol > 0:
            numeric = [abs(c) for c in coeffs if c.is_number]
            scale = max(numeric) if numeric else 0
            coeffs = [sympy.Integer(0) if c.is_number and abs(c) <= self.tol * scale else c
                      for c in coeffs]
        while coeffs and _exact_is_zero(coeffs[0]):
            coeffs.pop(0)
        if not coeffs:
            raise ValueError("the zero polynomial has no Routh array")
        check_polynomial_size(coeffs, variable)
        if len(coeffs) - 1 > MAX_SYMBOLIC_DEGREE and any(c.free_symbols for c in coeffs):
            raise ValueError(
                f"symbolic polynomial of degree {len(coeffs) - 1}: a Routh array with "
                f"symbolic coefficients is limited to degree {MAX_SYMBOLIC_DEGREE} "
                "(manipctl.design.routh.MAX_SYMBOLIC_DEGREE); substitute numbers for "
                "some gains")
        if any(c.free_symbols for c in coeffs):
            terms = sum(len(sympy.Add.make_args(sympy.expand(c))) for c in coeffs)
            if terms > MAX_SYMBOLIC_TERMS:
                raise ValueError(
                    f"symbolic coefficients with {terms} terms in all: a symbolic Routh "
                    f"array is limited to {MAX_SYMBOLIC_TERMS} "
                    "(manipctl.design.routh.MAX_SYMBOLIC_TERMS); substitute numbers "
                    "for some gains")
        else:
            bits = sum(max(abs(c.p).bit_length(), abs(c.q).bit_length())
                       for c in coeffs if c.is_Rational)
            if bits * (len(coeffs) - 1) > MAX_EXACT_SIZE:
                raise ValueError(
                    f"degree {len(coeffs) - 1} with {bits} bits of exact coefficients: "
                    f"degree x bits is limited to {MAX_EXACT_SIZE} "
                    "(manipctl.design.routh.MAX_EXACT_SIZE); give fewer digits or "
                    "magnitudes closer to 1")
        self._ops = 0
        self.polynomial = sympy.Poly(
            sum(c * variable ** k for k, c in enumerate(reversed(coeffs))), variable)
        self.coefficients = coeffs
        self.degree = len(coeffs) - 1
        self.symbolic = any(c.free_symbols for c in coeffs)
        names = {sym.name for c in coeffs for sym in c.free_symbols}
        self.epsilon = _EPSILON_GREEK if "epsilon" in names else EPSILON
        self.zero_col_infos = []
        self.zero_rows = []
        self._aux = []  # (row index of A, degree of A)
        self._build()
        self._analyse()

    # -- construction ----------------------------------------------------
    def _check_work(self):
        self._ops += 1
        if self._ops > MAX_WORK_OPS:
            _refuse_work(f"of this degree-{self.degree} polynomial")

    def _is_zero(self, x, scale):
        if _exact_is_zero(x):
            return True
        if self.tol > 0 and x.is_number and not x.has(self.epsilon):
            return abs(x) <= self.tol * scale
        return False

    def _build(self):
        n = self.degree
        width = n // 2 + 1
        zero = sympy.Integer(0)
        rows = [[zero] * width for _ in range(n + 1)]
        for k, c in enumerate(self.coefficients):
            rows[k % 2][k // 2] = c
        self.rows = rows
        if n == 0:
            return
        for i in range(1, n + 1):
            if i >= 2:
                a, b = rows[i - 2], rows[i - 1]
                plain = all(x.is_Rational for x in a + b)
                for j in range(width - 1):
                    value = (b[0] * a[j + 1] - a[0] * b[j + 1]) / b[0]
                    rows[i][j] = value if plain else sympy.cancel(value)
                    self._check_work()
                parents = [abs(x) for x in a + b if x.is_number and not x.has(self.epsilon)]
                scale = max(parents) if parents else 1
            else:
                parents = [abs(x) for x in self.coefficients if x.is_number]
                scale = max(parents) if parents else 1
            active = (n - i) // 2 + 1
            row = rows[i]
            for j in range(width):
                if j >= active or self._is_zero(row[j], scale):
                    row[j] = zero
            if all(x == 0 for x in row):
                # special case 2: replace by the derivative of the auxiliary polynomial
                m = n - i + 1
                self.zero_rows.append(i)
                self._aux.append((i - 1, m))
                for j in range(width):
                    power = m - 2 * j
                    row[j] = rows[i - 1][j] * power if power >= 1 else zero
            elif row[0] == 0:
                # special case 1: zero pivot in a non-zero row -> epsilon
                if n > MAX_EPSILON_DEGREE:
                    raise ValueError(
                        f"the Routh array of this degree-{n} polynomial has a zero first "
                        f"entry in row {self.variable}^{n - i}; the epsilon method is "
                        f"limited to degree {MAX_EPSILON_DEGREE} "
                        "(manipctl.design.routh.MAX_EPSILON_DEGREE): refused (multiplying "
                        f"by ({self.variable} + 1) keeps the right-half-plane count and "
                        "often avoids the zero)")
                n_zeros = next(j for j, x in enumerate(row) if x != 0)
                self.zero_col_infos.append((i, n_zeros))
                row[0] = self.epsilon

    def _aux_poly(self, row_index, degree):
        s = self.variable
        expr = sum(self.rows[row_index][j] * s ** (degree - 2 * j)
                   for j in range(degree // 2 + 1))
        return sympy.Poly(expr, s)

    def _analyse(self):
        self._limits = None
        if self.symbolic:
            self.sign_changes = self.rhp = self.jw = self.lhp = None
            self.jw_roots = None
            self._conditions = self._build_conditions()
            self.classification = "conditional"
            if self._conditions == [sympy.false]:
                self.classification = "unstable" if not self.zero_row_case else "not-asymptotic"
            return
        self._conditions = []
        signs = [_sign(_leading_sign_expr(x, self.epsilon)) for x in self.first_column]
        if 0 in signs:  # cannot happen for numeric arrays; guard anyway
            raise ArithmeticError("zero left in the first column of the Routh array")
        self._signs = signs
        self.sign_changes = sum(1 for a, b in zip(signs, signs[1:]) if a != b)
        self.rhp = self.sign_changes
        # imaginary-axis roots, exactly: common real roots w of Re p(jw) and Im p(jw).
        # When a zero row occurred they are the imaginary-axis roots of A(s).
        self._check_work()
        self.jw_roots = self._imaginary_axis_roots(self.polynomial)
        self._check_work()
        self.split = None
        self.notes = []
        jw_from_array = 0
        if self._aux:
            row_index, degree = self._aux[0]
            sub = signs[row_index:]
            jw_from_array = degree - 2 * sum(1 for a, b in zip(sub, sub[1:]) if a != b)
        first_zero_row = self.zero_rows[0] if self.zero_rows else self.degree + 1
        eps_above_aux = any(i < first_zero_row for i, _ in self.zero_col_infos)
        if len(self.jw_roots) != jw_from_array or (self.jw_roots and eps_above_aux):
            # The epsilon substitution perturbs the polynomial; it cannot be trusted
            # when imaginary-axis roots exist (they may move to either side and the
            # row of zeros never appears).  Split p = G q with G = gcd(even, odd part),
            # which holds every root mirrored about the origin; q has none on the axis,
            # so the epsilon method is valid for q, and G's array is a zero-row case.
            self._split_counts()
        self.jw = len(self.jw_roots)
        if self.split is not None:
            self.rhp = self.split[0].rhp + self.split[1].rhp
        self.lhp = self.degree - self.rhp - self.jw
        repeated = len(set(self.jw_roots)) < len(self.jw_roots)
        if self.rhp > 0 or repeated:
            self.classification = "unstable"
        elif self.jw > 0:
            self.classification = "marginal"
        else:
            self.classification = "stable"

    def _split_counts(self):
        s = self.variable
        p = self.polynomial
        coeffs = p.all_coeffs()[::-1]
        even = sympy.Poly(sum(c * s ** k for k, c in enumerate(coeffs) if k % 2 == 0), s)
        odd = sympy.Poly(sum(c * s ** k for k, c in enumerate(coeffs) if k % 2 == 1), s)
        g = sympy.gcd(even, odd)
        q, rem = sympy.div(p, g)
        if not rem.is_zero:  # pragma: no cover - gcd divides p by construction
            raise ArithmeticError("gcd of the even and odd parts does not divide p")
        self.split = (RouthArray(g, s), RouthArray(q, s))
        self.notes.append(
            "the epsilon method is unreliable when imaginary-axis roots exist, so the counts "
            f"come from p = G*q with G = gcd(even, odd part) = {g.as_expr()} "
            f"({self.split[0].rhp} RHP root(s)) and q = {q.as_expr()} "
            f"({self.split[1].rhp} RHP root(s))")

    def _imaginary_axis_roots(self, aux):
        """Exact roots of ``aux`` on the imaginary axis (with multiplicity), sorted."""
        w = sympy.Dummy("w", real=True)
        # p(jw) = sum c_k j^k w^k: real part from k = 0, 2 mod 4, imaginary from 1, 3
        coeffs = aux.all_coeffs()[::-1]
        zero = sympy.Integer(0)
        re_c = [(c if k % 4 == 0 else -c) if k % 2 == 0 else zero for k, c in enumerate(coeffs)]
        im_c = [(c if k % 4 == 1 else -c) if k % 2 == 1 else zero for k, c in enumerate(coeffs)]
        g = sympy.gcd(sympy.Poly(re_c[::-1], w), sympy.Poly(im_c[::-1], w))
        if g.degree() < 1:
            return []
        roots = []
        for f, mult in g.factor_list()[1]:
            exact = f.real_roots()
            if f.degree() <= 2 or (f.degree() == 4 and all(
                    c == 0 for c in f.all_coeffs()[1::2])):
                # prefer radicals (sqrt(2)*I) to CRootOf objects for small factors
                radical = sympy.roots(f, filter="R")
                if sum(radical.values()) == len(exact):
                    exact = list(radical)
            roots.extend(r for r in exact for _ in range(mult))
        return sorted((sympy.I * r for r in roots), key=lambda z: float(sympy.im(z)))

    def _build_conditions(self):
        """Simplified inequalities for all roots in the open left half-plane."""
        if self.zero_row_case:
            # A(s) is a factor for every value of the gains and its roots are
            # mirrored about the origin: never asymptotically stable.
            return [sympy.false]
        first = [_leading_sign_expr(x, self.epsilon) for x in self.first_column]
        lead = first[0]
        lead_sign = None
        if lead.is_number:
            lead_sign = _sign(lead)
        known = set()  # primitive factors known to be positive
        conds = []
        for idx, x in enumerate(first):
            self._check_work()
            e = x * lead_sign if lead_sign is not None else x * lead
            if idx == 0 and lead_sign is not None:
                continue
            e = sympy.cancel(e)
            if e.is_number:
                if _sign(e) > 0:
                    continue
                return [sympy.false]
            num, den = sympy.fraction(e)
            sign = 1
            kept = []
            for part in (num, den):
                c, factors = sympy.factor_list(part)
                sign *= _sign(c) if c.is_number else 1
                if not c.is_number:
                    kept.append((c, 1))
                for f, mult in factors:
                    if mult % 2 == 0:
                        continue  # a square: positive wherever it is non-zero
                    if f in known:
                        continue
                    if -f in known or sympy.expand(-f) in known:
                        sign = -sign
                        continue
                    kept.append((f, 1))
            if not kept:
                if sign > 0:
                    continue
                return [sympy.false]
            expr = sympy.expand(sign * sympy.Mul(*[f for f, _ in kept]))
            if len(kept) == 1:
                known.add(sympy.expand(sign * kept[0][0]))
            rel = _relational(expr)
            if rel not in conds:
                conds.append(rel)
        simple = [c for c in conds if isinstance(c, sympy.StrictGreaterThan)
                  and c.lhs.is_Symbol and c.rhs == 0]
        return simple + [c for c in conds if c not in simple]

    # -- properties ------------------------------------------------------
    @property
    def array(self):
        """sympy.Matrix: the array as a matrix (what sympy's ``RouthHurwitz`` is)."""
        return sympy.Matrix(self.rows)

    @property
    def table(self):
        """list of list: alias of :attr:`rows`."""
        return self.rows

    @property
    def first_column(self):
        """list of sympy.Expr: the first element of every row (may contain epsilon)."""
        return [row[0] for row in self.rows]

    @property
    def first_column_limits(self):
        """list of sympy.Expr: limits of the first column as ``epsilon -> 0+``.

        Entries without epsilon are returned unchanged; others are computed with
        :func:`sympy.limit` and may be ``0``, ``oo`` or ``-oo``.
        """
        if self._limits is None:
            eps = self.epsilon
            self._limits = [sympy.limit(x, eps, 0, "+") if x.has(eps) else x
                            for x in self.first_column]
        return self._limits

    @property
    def zero_row_case(self):
        """bool: True if a row of zeros occurred (special case 2)."""
        return bool(self.zero_rows)

    @property
    def auxiliary_polynomials(self):
        """list of sympy.Poly or None: the auxiliary polynomials, ``None`` without a zero row."""
        if not self._aux:
            return None
        return [self._aux_poly(r, m) for r, m in self._aux]

    @property
    def conditions(self):
        """list of sympy relationals: conditions for every root in the open left half-plane.

        Empty for a numeric polynomial (use :attr:`is_stable`); for the cubic
        of eq. 6 ``s^3 + kd s^2 + kp s + ki`` they are
        ``[kd > 0, ki > 0, kd*kp > ki]``.  ``[False]`` if no gain values can
        make the polynomial asymptotically stable.
        """
        return list(self._conditions)

    @property
    def stability_condition(self):
        """sympy.Boolean: the conjunction of :attr:`conditions` (numeric: True/False)."""
        if not self.symbolic:
            return sympy.true if self.classification == "stable" else sympy.false
        return sympy.And(*self._conditions)

    @property
    def is_stable(self):
        """bool or None: True if all roots are in the open left half-plane (None if symbolic)."""
        return None if self.symbolic else self.classification == "stable"

    @property
    def is_marginal(self):
        """bool or None: True if no right-half-plane roots and simple imaginary-axis roots."""
        return None if self.symbolic else self.classification == "marginal"

    @property
    def free_symbols(self):
        """set of sympy.Symbol: symbols in the coefficients (the gains)."""
        return set().union(*(c.free_symbols for c in self.coefficients))

    # -- operations ------------------------------------------------------
    def subs(self, values):
        """Return the Routh array of the polynomial with symbols substituted.

        Values are never evaluated as Python: a value must be a real number
        (int, float, Fraction, numpy scalar), a sympy expression, or a string
        holding a constant, which is read by the safe
        :func:`~manipctl.design.polyparse.parse_number` (``"21/2"``,
        ``"1e-3"``; no names, no function calls).

        Parameters
        ----------
        values : dict
            Map from symbol or symbol name to value, e.g. ``{'kd': 12}``.
            Names that are not symbols of the polynomial are ignored.

        Returns
        -------
        RouthArray
            A new array (numeric if every symbol got a value).

        Raises
        ------
        TypeError
            If ``values`` is not a dict, a key is neither a str nor a
            Symbol, or a value is of another type (e.g. a list or a bool).
        ValueError
            If a value is not finite or not real, or a string value is not a
            constant (see :func:`~manipctl.design.polyparse.parse_number`).

        Examples
        --------
        >>> routh_array("s^3 + kd s^2 + kp s + ki").subs(
        ...     {"kd": 12, "kp": 21, "ki": 10}).classification
        'stable'
        """
        if not isinstance(values, dict):
            raise TypeError(f"values must be a dict, not {type(values).__name__}")
        by_name = {sym.name: sym for sym in self.free_symbols}
        mapping = {}
        for key, val in values.items():
            if isinstance(key, sympy.Symbol):
                sym = key
            elif isinstance(key, str):
                sym = by_name.get(key)
            else:
                raise TypeError(f"keys must be symbol names or sympy Symbols, not "
                                f"{type(key).__name__}")
            if sym is None:
                continue
            mapping[sym] = _substitution_value(val, str(key))
        expr = self.polynomial.as_expr().subs(mapping)
        return RouthArray(sympy.Poly(expr, self.variable), self.variable, tol=self.tol)

    # -- rendering -------------------------------------------------------
    # Rendered forms, in the order a front end prefers them: _repr_html_ (a
    # table), _repr_latex_ (an array), __str__ (plain text).  All three write
    # the polynomial in descending powers, the infinitesimal as ε, products
    # without "*" and long exact rationals (floats given as coefficients) as
    # short decimals; the exact values stay in :attr:`rows`.
    def _display_expr(self, x, rename_epsilon=True):
        """`x` with long rationals shortened and the infinitesimal named ε."""
        x = sympy.sympify(x)
        long = {r: sympy.Float(r, 6) for r in x.atoms(sympy.Rational)
                if max(len(str(abs(r.p))), len(str(r.q))) > 6}
        if long:
            x = x.xreplace(long)
        if rename_epsilon and x.has(self.epsilon):
            taken = {sym.name for sym in self.free_symbols}
            name = "\N{GREEK SMALL LETTER EPSILON}"
            x = x.xreplace({self.epsilon: sympy.Symbol(
                name if name not in taken else name + "\N{SUBSCRIPT ZERO}")})
        return x

    def _text(self, x):
        """Plain text of one entry: ``kd kp - ki``, ``s^2``, ``0.333333``."""
        x = self._display_expr(x)
        if x.is_Float:
            return f"{float(x):.6g}"
        text = sympy.sstr(x)
        text = text.replace("**", "^")
        # "2*kd" -> "2 kd", "kd*kp" -> "kd kp": a product, not Python
        return text.replace("*", " ")

    def _latex(self, x):
        """LaTeX of one entry, gains written ``k_d``, ``lambda``."""
        x = self._display_expr(x, rename_epsilon=False)   # its own \varepsilon
        if x.is_Float:
            return f"{float(x):.6g}"
        return sympy.latex(x, symbol_names=self._latex_names())

    def _latex_names(self):
        names = {}
        for sym in self.free_symbols:
            n = sym.name
            if len(n) == 2 and n[0] == "k" and n[1].isalpha():
                names[sym] = f"k_{{{n[1]}}}"
            elif n in ("lam", "lambda"):
                names[sym] = r"\lambda"
        return names

    def _poly_terms(self, latex):
        """``[(sign, text)]`` of the polynomial, highest power first."""
        fmt = self._latex if latex else self._text
        v, n = self.variable.name, self.degree
        terms = []
        for i, c in enumerate(self.coefficients):
            k = n - i
            c = sympy.sympify(c)
            if _exact_is_zero(c):
                continue
            neg = c.could_extract_minus_sign()
            c = -c if neg else c
            power = "" if k == 0 else (v if k == 1 else f"{v}^{{{k}}}" if latex
                                       else f"{v}^{k}")
            if c == 1 and k > 0:
                body = power
            else:
                body = fmt(c)
                if isinstance(self._display_expr(c), sympy.Add) and k > 0:
                    body = (r"\left(" + body + r"\right)" if latex
                            else f"({body})")
                if k > 0:
                    body += (r"\," if latex else " ") + power
            terms.append(("-" if neg else "+", body))
        return terms

    def polynomial_text(self, latex=False):
        """The polynomial in descending powers, e.g. ``s^3 + kd s^2 + kp s + ki``.

        Parameters
        ----------
        latex : bool, optional
            LaTeX (``s^{3} + k_{d} s^{2} + ...``) instead of plain text.

        Returns
        -------
        str
            The polynomial, highest power first (not sympy's own term order).

        Examples
        --------
        >>> routh_array("kd*s^2 + ki + kp*s + s^3").polynomial_text()
        's^3 + kd s^2 + kp s + ki'
        """
        terms = self._poly_terms(latex)
        if not terms:
            return "0"
        out = ("-" if terms[0][0] == "-" else "") + terms[0][1]
        for sign, body in terms[1:]:
            out += f" {sign} {body}"
        return out

    def _row_labels(self):
        s = self.variable.name
        return [f"{s}^{self.degree - i}" for i in range(self.degree + 1)]

    def _row_notes(self):
        notes = {}
        eps = self._text(self.epsilon)
        for i, nz in self.zero_col_infos:
            notes[i] = f"zero first element replaced by {eps} -> 0+"
        for (r, m), i in zip(self._aux, self.zero_rows):
            a = self._aux_poly(r, m).as_expr()
            notes[i] = (f"row of zeros: coefficients of d/d{self.variable.name} of "
                        f"A = {RouthArray(a, self.variable).polynomial_text()}")
        return notes

    def _summary(self):
        if self.symbolic:
            conds = ", ".join(self._condition_text(c) for c in self._conditions)
            return f"stable if and only if: {conds}"
        text = (f"{self.sign_changes} sign change(s) in the first column: {self.classification}"
                f" ({self.lhp} left-half-plane, {self.jw} imaginary-axis, "
                f"{self.rhp} right-half-plane root(s))")
        if self.jw_roots:
            text += "; imaginary-axis roots: " + ", ".join(
                self._text(r).replace(" I", "j").replace("I", "j") for r in self.jw_roots)
        for note in getattr(self, "notes", []):
            text += f"\nnote: {note}"
        return text

    def _condition_text(self, c):
        if isinstance(c, sympy.core.relational.Relational):
            return f"{self._text(c.lhs)} {c.rel_op} {self._text(c.rhs)}"
        return self._text(c)

    def __str__(self):
        labels = self._row_labels()
        notes = self._row_notes()
        cells = [[self._text(x) for x in row] for row in self.rows]
        for i, row in enumerate(cells):
            active = (self.degree - i) // 2 + 1
            cells[i] = row[:active]
        ncol = max(len(r) for r in cells)
        widths = [max(len(r[j]) for r in cells if j < len(r)) for j in range(ncol)]
        lw = max(len(lab) for lab in labels)
        lines = [f"Routh array of {self.polynomial_text()}"]
        for i, (lab, row) in enumerate(zip(labels, cells)):
            body = "  ".join(c.rjust(w) for c, w in zip(row, widths))
            line = f"  {lab.rjust(lw)} | {body}"
            if i in notes:
                line += f"    <- {notes[i]}"
            lines.append(line.rstrip())
        lines.append(self._summary())
        return "\n".join(lines)

    def __repr__(self):
        if self.symbolic:
            return f"<RouthArray of {self.polynomial_text()}: conditional>"
        return (f"<RouthArray of {self.polynomial_text()}: {self.classification}, "
                f"rhp={self.rhp}, jw={self.jw}, lhp={self.lhp}>")

    def _repr_latex_(self):
        labels = self._row_labels()
        ncol = max(1, (self.degree // 2) + 1)
        lines = []
        for i, (lab, row) in enumerate(zip(labels, self.rows)):
            active = (self.degree - i) // 2 + 1
            entries = [self._latex(x) for x in row[:active]] + [""] * (ncol - active)
            base, exp = lab.split("^")
            lines.append(f"{sympy.latex(sympy.Symbol(base))}^{{{exp}}} & " + " & ".join(entries))
        body = " \\\\\n".join(lines)
        if self.symbolic:
            summary = r"\text{stable} \iff " + ",\\ ".join(
                sympy.latex(c, symbol_names=self._latex_names()) for c in self._conditions)
        else:
            summary = r"\text{" + self._summary().replace("_", r"\_").replace(
                "\N{GREEK SMALL LETTER EPSILON}", r"$\varepsilon$") + "}"
        return (f"$$\\begin{{array}}{{r|{'c' * ncol}}}\n{body}\n\\end{{array}}"
                f"\\qquad {summary}$$")

    def _html_entry(self, x):
        """One entry as HTML: ``kd kp − ki``, powers as superscripts."""
        import re
        text = html.escape(self._text(x))
        text = re.sub(r"\^(\d+)", r"<sup>\1</sup>", text)
        return text.replace(" - ", " &minus; ").replace("-", "&minus;")

    def _repr_html_(self):
        labels = self._row_labels()
        notes = self._row_notes()
        ncol = max(1, (self.degree // 2) + 1)
        out = ['<table class="manipctl-routh" style="border-collapse:collapse">',
               "<caption>Routh array of "
               f"{self._html_entry(sympy.Symbol(self.polynomial_text()))}</caption>"]
        for i, (lab, row) in enumerate(zip(labels, self.rows)):
            active = (self.degree - i) // 2 + 1
            cells = [self._html_entry(x) for x in row[:active]] + [""] * (ncol - active)
            style = ' style="background:#fff3cd"' if i in notes else ""
            title = f' title="{html.escape(notes[i])}"' if i in notes else ""
            tds = "".join(f'<td style="padding:2px 8px;text-align:right">{c}</td>'
                          for c in cells)
            base, exp = lab.split("^")
            out.append(f'<tr{style}{title}><th style="border-right:1px solid;padding:2px 8px">'
                       f"<i>{html.escape(base)}</i><sup>{exp}</sup></th>{tds}</tr>")
        out.append("</table>")
        summary = html.escape(self._summary())
        for i in notes:
            summary += f"<br>{labels[i]} row: {html.escape(notes[i])}"
        out.append(f"<p>{summary}</p>")
        return "\n".join(out)

    def to_dict(self):
        """Return a JSON-serialisable summary.

        Returns
        -------
        dict
            Keys ``polynomial``, ``variable``, ``degree``, ``rows`` (strings),
            ``first_column`` (numbers, or strings if symbolic or if epsilon
            occurs), ``sign_changes``, ``rhp``, ``jw``, ``lhp``,
            ``classification``, ``jw_roots`` (strings), ``zero_col_infos``,
            ``auxiliary_polynomials`` (strings) and, if symbolic,
            ``conditions`` (strings).

        Examples
        --------
        >>> routh_array([1, 12, 21, 10]).to_dict()["first_column"]
        [1, 12, 20.166666666666668, 10]
        """
        def num(x):
            # JSON has no Infinity/NaN: a value beyond a float is given as text
            if x.is_Integer and abs(x) < 2 ** 1023:
                return int(x)
            value = float(x)
            return value if math.isfinite(value) else str(x)

        if self.symbolic or any(x.has(self.epsilon) for x in self.first_column):
            first = [str(x) for x in self.first_column]
        else:
            first = [num(x) for x in self.first_column]
        aux = self.auxiliary_polynomials
        d = {
            "polynomial": str(self.polynomial.as_expr()),
            "variable": self.variable.name,
            "degree": self.degree,
            "rows": [[str(x) for x in row[: (self.degree - i) // 2 + 1]]
                     for i, row in enumerate(self.rows)],
            "first_column": first,
            "sign_changes": self.sign_changes,
            "rhp": self.rhp,
            "jw": self.jw,
            "lhp": self.lhp,
            "classification": self.classification,
            "jw_roots": None if self.jw_roots is None else [str(r) for r in self.jw_roots],
            "zero_col_infos": [list(t) for t in self.zero_col_infos],
            "auxiliary_polynomials": None if aux is None else [str(a.as_expr()) for a in aux],
        }
        if self.symbolic:
            d["conditions"] = [str(c) for c in self._conditions]
        return d


def routh_array(poly, var=None, *, tol=0.0):
    """Build the Routh array of a polynomial and classify its roots.

    Parameters
    ----------
    poly : sequence of numbers or str, str, control.TransferFunction, sympy.Expr or sympy.Poly
        Coefficients highest power first (``[1, 12, 21, 10]`` for eq. 6 with
        the paper's gains), text parsed safely (``"s^3 + kd s^2 + kp s + ki"``,
        ``"1 12 21 10"``), a SISO transfer function (its denominator is used,
        e.g. eq. 6's error transfer function) or a sympy expression / Poly,
        whose coefficients may contain symbolic gains.
    var : str or sympy.Symbol, optional
        The polynomial variable; default ``s`` or the only free symbol.
    tol : float, optional
        Relative tolerance for snapping numeric coefficients and entries to
        zero (default 0: exact arithmetic, no tolerance).

    Returns
    -------
    RouthArray
        The array with ``rows``, ``first_column``, ``sign_changes``, ``rhp``,
        ``jw``, ``lhp``, ``classification`` (``'stable'``, ``'marginal'``,
        ``'unstable'``, or ``'conditional'`` when symbolic), ``jw_roots``,
        ``zero_col_infos``, ``auxiliary_polynomials`` and ``conditions``.

    Raises
    ------
    ValueError
        For the zero polynomial, complex or non-finite coefficients, malformed
        text, a non-polynomial expression, or a MIMO transfer function.
    TypeError
        For unsupported input types.

    Examples
    --------
    >>> routh_array("s^3 + kd*s^2 + kp*s + ki").conditions
    [kd > 0, ki > 0, kd*kp > ki]
    >>> r = routh_array([1, 2, 1, 2])        # (s + 2)(s^2 + 1)
    >>> r.classification, r.jw_roots
    ('marginal', [-I, I])
    >>> routh_array([1, 0, 2, 0, 1]).classification  # (s^2 + 1)^2
    'unstable'
    """
    return RouthArray(poly, var, tol=tol)


_VERDICTS = {}
_VERDICT_CACHE_SIZE = 4096


def routh_verdict(coeffs):
    """The one exact Routh verdict of a numeric polynomial: every caller's.

    ``errortf`` (:func:`manipctl.linear.hurwitz_stable`), ``manipctl
    routh``, the divergence hint of a law with a linear model, pole
    placement and the stability map of a sweep all decide stability here,
    so a gain set gets the same verdict from every entry point.

    Parameters
    ----------
    coeffs : sequence of real numbers or control.TransferFunction
        Coefficients highest power first (or a SISO transfer function, whose
        denominator is used).  Each float is read as the decimal it prints
        as (``Fraction(repr(x))``): ``0.1`` is 1/10, so ``[1, 3, 0.1,
        0.3]`` is exactly on the boundary ``kd kp = ki``.

    Returns
    -------
    str
        ``'stable'`` (every root in the open left half-plane), ``'marginal'``
        (none in the right half-plane, simple imaginary-axis roots) or
        ``'unstable'`` (including repeated imaginary-axis roots); the
        :attr:`RouthArray.classification` of :func:`routh_array`.

    Raises
    ------
    ValueError
        For symbolic, complex or non-finite coefficients, or the zero
        polynomial.
    TypeError
        For strings or unsupported types (parse text with
        :func:`routh_array` instead).

    Examples
    --------
    >>> routh_verdict([1, 12, 21, 10])
    'stable'
    >>> routh_verdict([1, 3, 0.1, 0.3])   # 3 * 1/10 = 3/10: two poles at +-j sqrt(0.1)
    'marginal'
    >>> routh_verdict([1, 1, 1, 2])
    'unstable'
    """
    import control

    if isinstance(coeffs, str) or (isinstance(coeffs, (list, tuple)) and any(
            isinstance(c, str) for c in coeffs)):
        raise TypeError("routh_verdict takes numbers, not text: use routh_array "
                        "for a polynomial written as text")
    if isinstance(coeffs, control.TransferFunction):
        if coeffs.ninputs != 1 or coeffs.noutputs != 1:
            raise ValueError("routh_verdict needs a SISO TransferFunction "
                             f"(got {coeffs.noutputs}x{coeffs.ninputs})")
        coeffs = np.atleast_1d(np.asarray(coeffs.den[0][0]))
    exact, variable = _normalise(list(np.atleast_1d(np.asarray(coeffs, dtype=object))
                                      .ravel()) if not isinstance(coeffs, (list, tuple))
                                 else list(coeffs), None)
    if any(c.free_symbols for c in exact):
        raise ValueError("routh_verdict needs numeric coefficients; use routh_array "
                         "for symbolic gains")
    key = tuple(exact)
    verdict = _VERDICTS.get(key)
    if verdict is None:
        verdict = RouthArray(exact, variable).classification
        if len(_VERDICTS) >= _VERDICT_CACHE_SIZE:
            _VERDICTS.clear()
        _VERDICTS[key] = verdict
    return verdict


# -- the stability a law declares (manipctl.laws.linear), held against Routh ---

def law_routh_array(controller):
    """The symbolic Routh array of a law's declared characteristic polynomial.

    Parameters
    ----------
    controller : str or ControlLaw
        A law whose linear model is declared as coefficients in its gains
        (``LinearErrorModel(denominator=...)``).

    Returns
    -------
    RouthArray
        With the gains as symbols: its :attr:`~RouthArray.conditions` are
        what the law's ``stability`` declaration must say (given positive
        gains); :meth:`~RouthArray.subs` gives the verdict at numbers.

    Raises
    ------
    ValueError
        For a law without such a declaration.

    Examples
    --------
    >>> law_routh_array("inverse-dynamics").conditions
    [kd > 0, ki > 0, kd*kp > ki]
    """
    law = get_law(controller)
    lin = law.linear
    if lin is None or lin.transfer is not None:
        raise ValueError(
            f"law {law.name!r} declares no characteristic polynomial in "
            "its gains (LinearErrorModel(denominator=...)), so no symbolic "
            "Routh array")
    deg = len(lin.denominator) - 1
    text = " + ".join(f"({c})*s^{deg - i}" for i, c in enumerate(lin.denominator))
    return routh_array(text, "s")


def declared_stability_check(controller, gains=None):
    """A law's declared stability conditions against the exact Routh verdict.

    Parameters
    ----------
    controller : str or ControlLaw
        A law with a linear model declared as data.
    gains : dict, optional
        Gains overriding the defaults.

    Returns
    -------
    declared : bool
        Whether every declared condition holds (exact rationals).
    verdict : str
        :func:`routh_verdict` of the law's characteristic polynomial.
        The declaration is right at these gains when ``declared ==
        (verdict == 'stable')``.

    Raises
    ------
    ValueError
        For a law without a linear model declared as data.

    Examples
    --------
    >>> declared_stability_check("inverse-dynamics", {"kp": 1, "ki": 100})
    (False, 'unstable')
    """
    law = get_law(controller)
    if law.linear is None:
        raise ValueError(f"law {law.name!r} declares no linear error model "
                         "as data (linear=LinearErrorModel(...))")
    g = law.validate_gains(gains)
    declared = law.linear.failed_condition(g) is None
    return declared, routh_verdict(list(law.characteristic_polynomial(g)))

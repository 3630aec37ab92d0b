"""``manipctl routh`` and ``manipctl place``: Routh arrays and pole placement.

``routh POLY... [--json]`` prints the Routh array of a polynomial given as
coefficients or as an expression in ``s``, parsed without evaluating the text
as Python:

* several POLY arguments are always a coefficient list, highest power first,
  each coefficient a number or an expression without ``s`` (``1 12 21 10``,
  ``1 kd kp ki``, ``1 2 x`` is ``s^2 + 2 s + x``);
* one POLY argument made only of plain tokens (numbers or names other than
  ``s``) separated by spaces or commas, with no operator, is a coefficient
  list too (``"1 12 21 10"``, ``"1 kd kp ki"``);
* any other single argument is an expression (``"s^3 + kd*s^2 + kp*s + ki"``);
  two numbers in a row inside it (``"21 s + 1 0"``) are an error, not a
  product.

``routh --law NAME [--gains k=v,...]`` prints the Routh array of that
law's characteristic polynomial (the denominator of the linear error model
it declares); a law without one is refused in one line.

``place --poles P1 P2 P3 [--json] [--t-final T]`` prints the gains
``kd, kp, ki`` of controller (a) that put the poles of eq. 6 there
(``-1+2j -1-2j`` for a complex pair), rounded to 12 significant digits, and
the verdict of :func:`manipctl.design.verify_gains` on those printed gains:
Routh on eq. 6 and a short simulation of the nonlinear closed loop under work
bounds.  ``place --law NAME`` does the same for any law with a linear
error model (:func:`manipctl.design.place_gains`: the closed forms of laws
(a) and (b), coefficient matching for others), verified by Routh on its
characteristic polynomial and a simulation.  Gains that are not finite or
exceed :data:`manipctl.laws.base.GAIN_LIMIT`, or that Routh does not call
stable, are refused.  Handlers raise ``ValueError`` on bad input;
:func:`manipctl.cli.main` prints it on one line with exit status 2.
"""

from __future__ import annotations

import json
import math
import re
import sys

from .args import add_law_argument

__all__ = ["add_parser", "add_routh_parser", "add_place_parser", "run_routh", "run_place"]


def _allow_negative_values(parser):
    # The main parser's _Parser already reads '-1+2j', '-1e-3' and '-inf' as
    # values (one rule for every command, manipctl.cli._NEGATIVE_NUMBER).
    from . import _NEGATIVE_NUMBER
    if hasattr(parser, "_negative_number_matcher"):
        parser._negative_number_matcher = _NEGATIVE_NUMBER


def _add_law_options(p, default, help, q_star_help):
    """--law, --q-star and --json: the options routh and place share."""
    add_law_argument(p, default=default).help = help
    p.add_argument("--q-star", nargs=2, metavar=("Q1", "Q2"), default=None,
                   help=q_star_help)
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _finish(p, func):
    """Negative numbers as values, and the handler: the end of each parser."""
    _allow_negative_values(p)
    p.set_defaults(func=func)
    return p


def add_routh_parser(subparsers):
    """Add the ``routh`` sub-command to an argparse sub-parsers object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The object returned by ``ArgumentParser.add_subparsers``.

    Returns
    -------
    argparse.ArgumentParser
        The new sub-parser (its ``func`` default is :func:`run_routh`).

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers()
    >>> _ = add_routh_parser(sub)
    >>> p.parse_args(["routh", "1", "12", "21", "10"]).poly
    ['1', '12', '21', '10']
    """
    p = subparsers.add_parser(
        "routh", help="Routh array and stability of a polynomial",
        description="Routh array of a polynomial: coefficients highest power first "
                    "(1 12 21 10, or 1 kd kp ki) or an expression in s "
                    "('s^3 + kd*s^2 + kp*s + ki'). Several POLY arguments are a "
                    "coefficient list, each a number or a symbol; one argument made only "
                    "of numbers and names (not s) separated by spaces, with no operator, "
                    "is a coefficient list too ('1 12 21 10'); anything else is an "
                    "expression, where two numbers in a row ('1 0') are an error: use * "
                    "to multiply. Symbolic gains give the stability conditions. "
                    "With --law NAME instead of POLY: the characteristic "
                    "polynomial of that law's linear error model.")
    p.add_argument("poly", nargs="*", metavar="POLY",
                   help="coefficients (separate arguments, or one string of numbers/names "
                        "separated by spaces) or one expression in s")
    _add_law_options(
        p, default=None,
        help="instead of POLY: the characteristic polynomial of this law "
             "(a registered name, FILE.py:NAME or package.module:NAME)",
        q_star_help="configuration (rad) the --law model is frozen at "
                    "(lyapunov; default q_d(0) = 0 0.5)")
    p.add_argument("--gains", metavar="k=v[,k=v...]",
                   help="gains of the --law law, by its gain names")
    return _finish(p, run_routh)


def add_place_parser(subparsers):
    """Add the ``place`` sub-command to an argparse sub-parsers object.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The object returned by ``ArgumentParser.add_subparsers``.

    Returns
    -------
    argparse.ArgumentParser
        The new sub-parser (its ``func`` default is :func:`run_place`).

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); sub = p.add_subparsers()
    >>> _ = add_place_parser(sub)
    >>> p.parse_args(["place", "--poles", "-1+2j", "-1-2j", "-4"]).poles
    ['-1+2j', '-1-2j', '-4']
    """
    p = subparsers.add_parser(
        "place", help="gains from desired poles (eq. 6, or a law's linear model)",
        description="Pole placement for eq. 6: s^3 + kd s^2 + kp s + ki = (s-p1)(s-p2)(s-p3). "
                    "Complex poles as -1+2j -1-2j; all poles need negative real parts. "
                    "The gains (12 significant digits) are verified: Routh on eq. 6 and a "
                    "short simulation of the nonlinear loop; the verdict is printed. "
                    "With --law NAME: the gains of that law (lyapunov: poles "
                    "p1 p2 -lam of its frozen model; other laws with a linear model: "
                    "coefficient matching), verified on its characteristic polynomial.")
    p.add_argument("--poles", nargs="+", required=True, metavar="P",
                   help="three poles, e.g. -1 -1 -10 or -1+2j -1-2j -4")
    _add_law_options(
        p, default="inverse-dynamics",
        help="law with a linear error model: a registered name, FILE.py:NAME "
             "or package.module:NAME (default inverse-dynamics)",
        q_star_help="configuration (rad) the model is frozen at (lyapunov; "
                    "default q_d(0) = 0 0.5)")
    p.add_argument("--t-final", default="10", metavar="T",
                   help="simulated time of the verification run in s (default 10)")
    return _finish(p, run_place)


def add_parser(subparsers):
    """Add both ``routh`` and ``place`` (the ``cli_*`` module convention).

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The object returned by ``ArgumentParser.add_subparsers``.

    Returns
    -------
    None

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser(); add_parser(p.add_subparsers())
    """
    add_routh_parser(subparsers)
    add_place_parser(subparsers)


def _json_number(x):
    x = float(x)
    return int(x) if x.is_integer() and abs(x) < 2 ** 53 else x


#: Significant digits of the printed gains.
GAIN_DIGITS = 12


def _round_significant(x, digits=GAIN_DIGITS):
    """``x`` rounded to `digits` significant digits (not decimal places)."""
    return float(f"{float(x):.{digits}g}")


def _law_with_model(spec, command):
    from ..laws import get_law
    law = get_law(spec)
    if not law.has_linear_model:
        raise ValueError(
            f"{command}: invalid choice: law {law.name!r} has no linear "
            "error model (a law declares one with linear=LinearErrorModel(...))")
    return law


def _law_polynomial(spec, args):
    """The characteristic polynomial of a law's linear model, for ``routh``."""
    from .linear import model_options
    from .simulate import parse_gains
    law = _law_with_model(spec, "routh")
    gains = law.validate_gains(parse_gains(getattr(args, "gains", None), law))
    return law, gains, law.characteristic_polynomial(gains, **model_options(law, args))


def run_routh(args):
    """Handle ``manipctl routh``: print the Routh array (text or JSON).

    Parameters
    ----------
    args : argparse.Namespace
        With ``poly`` (list of str) and ``json`` (bool); optionally
        ``controller`` (a law spec, instead of ``poly``), ``gains`` and
        ``q_star``.

    Returns
    -------
    int
        0 on success.

    Raises
    ------
    ValueError
        For malformed polynomials (message says what was wrong and what is
        allowed), both or neither of POLY and ``--law``, or a law
        without a linear error model.

    Examples
    --------
    >>> import argparse
    >>> run_routh(argparse.Namespace(poly=["1 12 21 10"], json=True))
    {"first_column": [1, 12, 20.166666666666668, 10], "sign_changes": 0, "rhp": 0, "jw": 0, "lhp": 3, "classification": "stable"}
    0
    """
    from ..design.polyparse import parse_polynomial
    from ..design.routh import routh_array

    items = list(args.poly)
    spec = getattr(args, "law", None)
    if spec is not None:
        if items:
            raise ValueError("give POLY or --law, not both")
        law, gains, cp = _law_polynomial(spec, args)
        r = routh_array(list(cp))
        if not args.json:
            print(f"characteristic polynomial of {law.name} ("
                  + ", ".join(f"{k}={v:g}" for k, v in gains.items()) + "): "
                  + " ".join(f"{c:+.6g}" for c in cp) + " (highest power first)")
    elif getattr(args, "gains", None) is not None \
            or getattr(args, "q_star", None) is not None:
        raise ValueError("--gains and --q-star need --law NAME")
    elif not items:
        raise ValueError("the following arguments are required: POLY (or --law NAME)")
    else:
        poly = parse_polynomial(items[0] if len(items) == 1 else items)
        r = routh_array(poly)
    if args.json:
        d = r.to_dict()
        out = {k: d[k] for k in ("first_column", "sign_changes", "rhp", "jw", "lhp",
                                 "classification")}
        if r.symbolic:
            out["conditions"] = d["conditions"]
        elif r.jw:
            out["jw_roots"] = d["jw_roots"]
        print(json.dumps(out, allow_nan=False))
    else:
        print(r)
    return 0


def run_place(args):
    """Handle ``manipctl place``: print ``kd, kp, ki`` for the given poles of eq. 6.

    With ``controller`` (a law with a linear error model), the gains of that
    law (:func:`manipctl.design.place_gains`).  The gains are rounded to 12
    significant digits and those printed gains are verified with
    :func:`manipctl.design.verify_law_gains`: Routh on the law's
    characteristic polynomial (eq. 6 for the default law) and a simulation of the nonlinear closed loop for ``t_final`` seconds
    under the verification work bounds.  The verdict is printed (JSON key
    ``"verified"``: ``{"routh": ..., "simulated": "decays" | "does not
    decay" | "stopped", "t_final": ..., "final_error": ..., "peak_error":
    ..., "diverged": ..., "ok": ...}``).  A simulated error that does not
    decay within ``t_final`` (very slow poles) is reported, with a warning
    on stderr, but is not an error: the gains are still exact.

    Parameters
    ----------
    args : argparse.Namespace
        With ``poles`` (list of str, parsed safely: ``-1``, ``-1+2j``,
        ``-1-2i``), ``json`` (bool) and optionally ``t_final`` (float,
        default 10), ``controller`` (default ``'inverse-dynamics'``) and
        ``q_star`` (two strings: where a law's model is frozen).

    Returns
    -------
    int
        0 on success.

    Raises
    ------
    ValueError
        For malformed poles, not three poles, non-conjugate pairs, poles not
        in the open left half-plane, gains that are not finite or exceed
        :data:`manipctl.laws.base.GAIN_LIMIT`, printed gains that the law
        refuses or Routh does not call stable (e.g. a gain that underflows
        to zero), or a law without a linear model or placement.

    Examples
    --------
    >>> import argparse
    >>> run_place(argparse.Namespace(poles=["-1", "-1", "-10"], json=True))  # doctest: +ELLIPSIS
    {"kd": 12, "kp": 21, "ki": 10, "verified": {"routh": "stable", "simulated": "decays", ...}}
    0
    """
    from ..laws.base import GAIN_LIMIT
    from ..design.placement import place_gains, verify_law_gains
    from ..design.polyparse import parse_complex

    from .linear import model_options
    law = _law_with_model(getattr(args, "law", None) or "inverse-dynamics",
                          "place")
    options = model_options(law, args)
    items = []
    for text in args.poles:
        items.extend(t for t in re.split(r"[\s,]+", text.strip()) if t)
    poles = []
    for k, text in enumerate(items):
        try:
            poles.append(parse_complex(text))
        except ValueError as exc:
            raise ValueError(f"pole {k + 1} ({text!r}): {exc}") from None
    exact = place_gains(law, poles, **options)
    for k, v in exact.items():
        if not math.isfinite(v):
            raise ValueError(f"gain {k} is not finite ({v}): choose poles of smaller magnitude")
        if abs(v) > GAIN_LIMIT:
            raise ValueError(f"gain {k} = {v:.6g} exceeds manipctl's gain limit {GAIN_LIMIT:g} "
                             "(manipctl.laws.base.GAIN_LIMIT): choose poles closer to the "
                             "origin")
    gains = {k: _round_significant(v) for k, v in exact.items()}
    from .args import parse_float
    t_final = parse_float(getattr(args, "t_final", "10"), "--t-final")
    if not (math.isfinite(t_final) and t_final > 0):
        raise ValueError(f"--t-final must be a finite positive number of seconds, got {t_final}")
    shown = ", ".join(f"{k}={v:.12g}" for k, v in gains.items())
    try:
        law.validate_gains(gains)
    except ValueError as exc:
        raise ValueError(f"verification failed: {exc} ({shown})") from None
    routh = verify_law_gains(law, gains, simulate=False, **options).routh
    if routh.classification != "stable":  # a guard: LHP poles give Routh-stable gains
        raise ValueError(f"verification failed: Routh says {routh.classification} for "
                         f"{shown}")
    report = verify_law_gains(law, gains, t_final=t_final, **options)
    verdict = report.verdict()
    if args.json:
        out = {k: _json_number(v) for k, v in gains.items()}
        out["verified"] = verdict
        print(json.dumps(out, allow_nan=False))
    else:
        for k, v in gains.items():
            print(f"{k} = {v:.{GAIN_DIGITS}g}")
        print(f"verified: Routh says {verdict['routh']}; " + report.message.split("; ", 1)[-1])
    if not report.ok:
        print(f"warning: verification by simulation did not confirm the design "
              f"({verdict['simulated']} within {t_final:g} s); for slow poles use a larger "
              "--t-final", file=sys.stderr)
    return 0

"""``manipctl routh`` and ``manipctl place``: Routh arrays and pole placement.

``routh POLY... [--json]`` prints the Routh array of a polynomial given as
coefficients (``1 12 21 10``, as separate arguments or one string) or as an
expression in ``s`` (``"s^3 + kd*s^2 + kp*s + ki"``), parsed without
evaluating the text as Python.  ``place --poles P1 P2 P3 [--json]`` prints
the gains ``kd, kp, ki`` of controller (a) that put the poles of eq. 6 there
(``-1+2j -1-2j`` for a complex pair).  Handlers raise ``ValueError`` on bad
input; :func:`manipctl.cli.main` prints it on one line with exit status 2.
"""

from __future__ import annotations

import json
import re

__all__ = ["add_parser", "add_routh_parser", "add_place_parser", "run_routh", "run_place"]

# Accept arguments such as "-1+2j" or "-1e-3" as values, not as option flags:
# argparse only treats strings matching this pattern as negative numbers.
_NEGATIVE_VALUE = re.compile(r"^-[\d.]")


def _allow_negative_values(parser):
    # argparse decides "-1+2j" is an option because it is not a plain negative
    # number; widening its (instance) pattern makes such strings values.  Safe
    # because these sub-commands define no option that starts with a digit.
    if hasattr(parser, "_negative_number_matcher"):
        parser._negative_number_matcher = _NEGATIVE_VALUE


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
                    "(1 12 21 10) or an expression in s ('s^3 + kd*s^2 + kp*s + ki'). "
                    "Symbolic gains give the stability conditions.")
    p.add_argument("poly", nargs="+", metavar="POLY",
                   help="coefficients (separate arguments or one string) or an expression")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _allow_negative_values(p)
    p.set_defaults(func=run_routh)
    return p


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
        "place", help="gains kd, kp, ki of controller (a) from desired poles of eq. 6",
        description="Pole placement for eq. 6: s^3 + kd s^2 + kp s + ki = (s-p1)(s-p2)(s-p3). "
                    "Complex poles as -1+2j -1-2j; all poles need negative real parts.")
    p.add_argument("--poles", nargs="+", required=True, metavar="P",
                   help="three poles, e.g. -1 -1 -10 or -1+2j -1-2j -4")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _allow_negative_values(p)
    p.set_defaults(func=run_place)
    return p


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


def run_routh(args):
    """Handle ``manipctl routh``: print the Routh array (text or JSON).

    Parameters
    ----------
    args : argparse.Namespace
        With ``poly`` (list of str) and ``json`` (bool).

    Returns
    -------
    int
        0 on success.

    Raises
    ------
    ValueError
        For malformed polynomials (message says what was wrong and what is
        allowed).

    Examples
    --------
    >>> import argparse
    >>> run_routh(argparse.Namespace(poly=["1 12 21 10"], json=True))
    {"first_column": [1, 12, 20.166666666666668, 10], "sign_changes": 0, "rhp": 0, "jw": 0, "lhp": 3, "classification": "stable"}
    0
    """
    from .design.polyparse import parse_polynomial
    from .design.routh import routh_array

    items = list(args.poly)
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
        print(json.dumps(out))
    else:
        print(r)
    return 0


def run_place(args):
    """Handle ``manipctl place``: print ``kd, kp, ki`` for the given poles of eq. 6.

    Parameters
    ----------
    args : argparse.Namespace
        With ``poles`` (list of str, parsed safely: ``-1``, ``-1+2j``,
        ``-1-2i``) and ``json`` (bool).

    Returns
    -------
    int
        0 on success.

    Raises
    ------
    ValueError
        For malformed poles, not three poles, non-conjugate pairs, or poles
        not in the open left half-plane.

    Examples
    --------
    >>> import argparse
    >>> run_place(argparse.Namespace(poles=["-1", "-1", "-10"], json=True))
    {"kd": 12, "kp": 21, "ki": 10}
    0
    """
    from .design.placement import gains_from_poles
    from .design.polyparse import parse_complex

    items = []
    for text in args.poles:
        items.extend(t for t in re.split(r"[\s,]+", text.strip()) if t)
    poles = []
    for k, text in enumerate(items):
        try:
            poles.append(parse_complex(text))
        except ValueError as exc:
            raise ValueError(f"pole {k + 1} ({text!r}): {exc}") from None
    gains = gains_from_poles(poles)
    if args.json:
        print(json.dumps({k: _json_number(round(v, 12)) for k, v in gains.items()}))
    else:
        for k in ("kd", "kp", "ki"):
            print(f"{k} = {round(gains[k], 12):g}")
    return 0

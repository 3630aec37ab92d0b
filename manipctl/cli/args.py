"""Argument types shared by the sub-commands: numbers, gains, control laws.

Every parser here raises :class:`ValueError` with one clear sentence (the
command line prints it on one line and exits with status 2); nothing a user
types is ever evaluated.
"""

from __future__ import annotations

import math

__all__ = ["parse_float", "parse_gains", "parse_law", "parse_laws",
           "add_controller_argument", "law_engines", "numba_available"]


def parse_float(text, name="value"):
    """Parse a finite real number written by a user (never evaluated).

    Parameters
    ----------
    text : str
        The text, e.g. ``"12"`` or ``"1e-3"``.
    name : str
        What the number is, for the error message.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If the text is not a plain finite decimal number.
    """
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {text!r}")
    return value


def parse_law(spec):
    """The control law that `spec` names on the command line.

    Parameters
    ----------
    spec : str or ControlLaw
        A registered name (``manipctl laws`` lists them), ``FILE.py:NAME``
        or ``package.module:NAME``; a law object is returned as is.

    Returns
    -------
    ControlLaw

    Raises
    ------
    ValueError
        For an unknown name (the message says ``invalid choice`` and lists
        the registered laws) or a spec that does not load (missing file,
        missing name, not a law, a file that raises).
    """
    from ..laws import ControlLaw, available_laws, get_law
    if isinstance(spec, ControlLaw):
        return spec
    text = str(spec).strip()
    if not text:
        raise ValueError("argument --controller: expected a law name, "
                         "FILE.py:NAME or package.module:NAME, got ''")
    if ":" not in text:
        names = [law.name for law in available_laws()]
        if text not in names:
            raise ValueError(
                f"argument --controller: invalid choice: {text!r} (choose "
                f"from {', '.join(names)}; or give FILE.py:NAME or "
                "package.module:NAME)")
    return get_law(text)


def parse_laws(values, default=None):
    """Laws from a repeatable, comma-separated ``--controller`` option.

    Parameters
    ----------
    values : list of str or None
        The option's values (each may be a comma list); None gives
        `default`.
    default : sequence, optional
        What None means (names or laws).

    Returns
    -------
    list of ControlLaw
        In the order given, each law once.

    Raises
    ------
    ValueError
        As :func:`parse_law`, or for an empty entry.
    """
    if values is None:
        values = list(default or ())
    laws, seen = [], set()
    for value in values:
        parts = [value] if not isinstance(value, str) else value.split(",")
        for part in parts:
            if isinstance(part, str) and not part.strip():
                raise ValueError(
                    f"--controller has an empty entry in {value!r}; use "
                    "NAME[,NAME...]")
            law = parse_law(part)
            if law.name not in seen:
                seen.add(law.name)
                laws.append(law)
    return laws


def parse_gains(text, controller):
    """Parse ``k=v[,k=v...]`` into a gain dict for `controller`.

    The names are the law's own gain names.  The values are only parsed
    here; pass the dict to :meth:`~manipctl.laws.ControlLaw.validate_gains`
    (or the API call) so that the command line refuses exactly what the
    API refuses.

    Parameters
    ----------
    text : str or None
        The option's text; None or empty gives no overrides.
    controller : str or ControlLaw
        The law (or a spec of it, see :func:`parse_law`) whose gains these
        are.

    Returns
    -------
    dict
        Only the gains given (the law's defaults are not merged in).

    Raises
    ------
    ValueError
        On a malformed pair, an unknown or repeated name (naming the allowed
        gains) or a text that is not a finite number.
    """
    law = parse_law(controller)
    if text is None:
        return {}
    allowed = law.gain_names
    gains = {}
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise ValueError(
                f"--gains has an empty entry in {text!r}; use k=v[,k=v...]")
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(
                f"--gains entry {item!r} is not of the form name=value")
        if name not in allowed:
            raise ValueError(
                f"unknown gain {name!r} for {law.name}; allowed: "
                f"{', '.join(allowed) or 'none (the law has no gains)'}")
        if name in gains:
            raise ValueError(f"gain {name!r} given twice in --gains")
        gains[name] = parse_float(value.strip(), f"gain {name}")
    return gains


def add_controller_argument(parser, default="inverse-dynamics", many=False):
    """Add ``--controller`` (a law name, ``FILE.py:NAME`` or ``pkg.mod:NAME``).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    default : str or None
        Default law (for ``many``: None, resolved by the caller).
    many : bool
        Repeatable, each value a comma list (read with :func:`parse_laws`).

    Returns
    -------
    argparse.Action
    """
    what = ("a registered law (see 'manipctl laws'), FILE.py:NAME or "
            "package.module:NAME")
    if many:
        return parser.add_argument(
            "--controller", action="append", metavar="NAME[,NAME...]",
            default=None, help=f"control law(s): {what}; repeatable")
    return parser.add_argument(
        "--controller", metavar="NAME", default=default,
        help=f"control law: {what} (default {default})")


def numba_available():
    """Whether numba can be imported (found, not imported: cheap).

    Returns
    -------
    bool
    """
    import importlib.util
    try:
        return importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        return False


def law_engines(law):
    """The engines that can run `law`, without compiling anything.

    ``block`` always; ``fast`` too when numba is importable and the law is
    written as torque (and rate) functions (a hand-written python-control
    system runs on the block engine only).  Whether numba then compiles a
    user law is only known when it runs: ``engine='fast'`` says why not in
    one line.

    Parameters
    ----------
    law : ControlLaw

    Returns
    -------
    list of str
    """
    from ..laws import SystemLaw
    engines = ["block"]
    if numba_available() and not isinstance(law, SystemLaw):
        engines.append("fast")
    return engines

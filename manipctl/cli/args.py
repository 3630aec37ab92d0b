"""Argument types shared by the sub-commands: numbers, gains, control laws.

Every parser here raises :class:`ValueError` with one clear sentence (the
command line prints it on one line and exits with status 2); nothing a user
types is ever evaluated.
"""

from __future__ import annotations

import math
import re

from .._validate import quote

__all__ = ["parse_float", "parse_int", "NUMBER_RE", "check_output_path",
           "check_distinct_outputs", "atomic_write", "atomic_savefig", "parse_gains", "parse_law", "parse_laws",
           "add_law_argument", "law_engines", "numba_available"]


#: The one number grammar of every command (ASCII only): an optional sign,
#: digits with an optional fraction, an optional decimal exponent.  No digit
#: separators (``1_2``), no non-ASCII digits, no hex, no ``inf``/``nan``.
NUMBER_RE = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?",
                       re.ASCII)
_NON_FINITE_WORDS = re.compile(r"[+-]?(?:inf|infinity|nan)", re.IGNORECASE)
#: Largest integer option accepted by :func:`parse_int` unless told otherwise.
INT_LIMIT = 10 ** 6


def parse_float(text, name="value"):
    """Parse a finite real number written by a user (never evaluated).

    The grammar is the same for every command and option: an optional sign,
    ASCII digits with an optional fraction and an optional exponent
    (``12``, ``-1.5``, ``.5``, ``1e-3``).  Digit separators (``1_2``),
    non-ASCII digits, hexadecimal and words are refused; ``inf`` and
    ``nan`` are refused as not finite.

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
    if isinstance(text, bool):
        raise ValueError(f"{name} must be a number, got {quote(text)}")
    if isinstance(text, (int, float)):
        text = repr(text)
    stripped = text.strip() if isinstance(text, str) else None
    if stripped is not None and _NON_FINITE_WORDS.fullmatch(stripped):
        raise ValueError(f"{name} must be finite, got {quote(text)}")
    if stripped is None or not NUMBER_RE.fullmatch(stripped):
        hint = ""
        if isinstance(text, str) and "_" in text:
            hint = " (digit separators '_' are not allowed)"
        elif isinstance(text, str) and any(c.isdigit() and not c.isascii()
                                           for c in text):
            hint = " (only the ASCII digits 0-9 are allowed)"
        raise ValueError(
            f"{name} must be a number, got {quote(text)}{hint}")
    value = float(stripped)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {quote(text)} (too large)")
    return value


def parse_int(text, name="value", *, minimum=1, maximum=INT_LIMIT):
    """Parse an integer option (same grammar as :func:`parse_float`, no fraction).

    Parameters
    ----------
    text : str
        The text, e.g. ``"4"``.
    name : str
        The option, for the message (``"--jobs"``).
    minimum, maximum : int
        Bounds, inclusive; the message names them.

    Returns
    -------
    int

    Raises
    ------
    ValueError
        If the text is not ASCII digits (with an optional sign) or is out of
        bounds.
    """
    stripped = str(text).strip()
    if not re.fullmatch(r"[+-]?[0-9]+", stripped, re.ASCII) or len(stripped) > 30:
        raise ValueError(f"{name} must be an integer from {minimum} to {maximum}, "
                         f"got {quote(text)}")
    value = int(stripped)
    if not minimum <= value <= maximum:
        raise ValueError(f"{name} must be an integer from {minimum} to {maximum}, "
                         f"got {quote(text)}")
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
        raise ValueError("argument --law: expected a law name, "
                         "FILE.py:NAME or package.module:NAME, got ''")
    if ":" not in text:
        names = [law.name for law in available_laws()]
        if text not in names:
            raise ValueError(
                f"argument --law: invalid choice: {text!r} (choose "
                f"from {', '.join(names)}; or give FILE.py:NAME or "
                "package.module:NAME)")
    return get_law(text)


def parse_laws(values, default=None):
    """Laws from a repeatable, comma-separated ``--law`` option.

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
                    f"--law has an empty entry in {value!r}; use "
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


def add_law_argument(parser, default="inverse-dynamics", many=False,
                     dest="law"):
    """Add ``--law`` (a law name, ``FILE.py:NAME`` or ``pkg.mod:NAME``).

    ``--controller``, its old spelling, stays an alias for one release: it
    sets the same value, is left out of ``--help`` and warns
    (:class:`~manipctl.vocabulary.ManipctlDeprecationWarning`).  The value
    is ``args.law``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    default : str or None
        Default law (for ``many``: None, resolved by the caller).
    many : bool
        Repeatable, each value a comma list (read with :func:`parse_laws`).
    dest : str
        The attribute of the parsed arguments.

    Returns
    -------
    argparse.Action
        The ``--law`` action (its help can be edited).
    """
    import argparse
    what = ("a registered law (see 'manipctl laws'), FILE.py:NAME or "
            "package.module:NAME")
    kw = dict(dest=dest, default=default)
    if many:
        kw.update(action="append", metavar="NAME[,NAME...]")
        help_text = f"control law(s): {what}; repeatable"
    else:
        kw.update(metavar="NAME")
        help_text = f"control law: {what} (default {default})"
    action = parser.add_argument("--law", help=help_text, **kw)
    old = _DeprecatedAppend if many else _DeprecatedStore
    parser.add_argument("--controller", dest=dest, default=default,
                        action=old, help=argparse.SUPPRESS)
    return action


def _warn_alias(option_string, new):
    from ..vocabulary import deprecated
    deprecated(option_string, new, stacklevel=4)


def _deprecated_actions():
    import argparse

    class Store(argparse._StoreAction):
        def __call__(self, parser, namespace, values, option_string=None):
            _warn_alias(option_string, "--law")
            super().__call__(parser, namespace, values, option_string)

    class Append(argparse._AppendAction):
        def __call__(self, parser, namespace, values, option_string=None):
            _warn_alias(option_string, "--law")
            super().__call__(parser, namespace, values, option_string)

    return Store, Append


_DeprecatedStore, _DeprecatedAppend = _deprecated_actions()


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


def check_output_path(path, kinds=(), option="--out"):
    """Refuse an output file path before any work, naming the path.

    Parameters
    ----------
    path : str
        The path the user gave.
    kinds : sequence of str
        Allowed extensions without the dot (empty: any).
    option : str
        The option, for the message (``"--csv"``).

    Returns
    -------
    str
        The absolute path.

    Raises
    ------
    ValueError
        For an empty path, ``-`` (standard output is not supported), an
        existing directory or a path ending in a separator, a wrong
        extension, or a folder that does not exist or is not writable.
    """
    import os
    if not isinstance(path, str) or not path.strip():
        raise ValueError(f"{option}: empty path {path!r}; give a file name")
    if path.strip() == "-":
        raise ValueError(f"{option} {path!r}: writing to standard output is not "
                         "supported; give a file name")
    if path.endswith(("/", os.sep)) or os.path.isdir(path):
        raise ValueError(f"cannot write {option} {path!r}: it is a directory; give a "
                         "file name")
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    if kinds and ext not in kinds:
        raise ValueError(
            f"cannot write {option} {path!r}: extension must be one of "
            f"{', '.join('.' + k for k in kinds)}")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"cannot write {option} {path!r}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"cannot write {option} {path!r}: folder {folder} is not writable")
    return os.path.abspath(path)


def check_distinct_outputs(paths):
    """Refuse two output options that name the same file.

    Parameters
    ----------
    paths : dict
        ``{option: path}``; None values are skipped.

    Returns
    -------
    None

    Raises
    ------
    ValueError
        If two options resolve to the same file.
    """
    import os
    seen = {}
    for option, path in paths.items():
        if path is None:
            continue
        key = os.path.realpath(os.path.abspath(path))
        if key in seen:
            raise ValueError(f"{seen[key]} and {option} name the same file {path!r}; "
                             "give two different files")
        seen[key] = option


def atomic_write(path, write, mode="w"):
    """Write `path` atomically (see :func:`manipctl._io.atomic_write`).

    An interruption leaves the old file (or none), never a truncated one;
    a symlink at `path` is replaced, never followed.

    Parameters
    ----------
    path : str
        The target file.
    write : callable
        ``write(fileobj)`` writes the content.
    mode : str
        ``"w"`` (text, UTF-8) or ``"wb"``.

    Returns
    -------
    None
    """
    from .._io import atomic_write as _atomic_write
    _atomic_write(path, write, mode)


def atomic_savefig(fig, path):
    """``fig.savefig(path)``, atomically (see :func:`manipctl._io.savefig`).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str
        PNG, PDF or SVG file; the format is taken from the extension.

    Returns
    -------
    None
    """
    from .._io import savefig
    savefig(fig, path)

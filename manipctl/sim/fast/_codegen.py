"""Generate, compile and cache the closed loop of one control law.

numba cannot cache a compiled function that receives another compiled
function as an argument, so the integrator is not shared: for each law a
small module is generated whose header binds the law's own ``torque`` and
``rate`` functions (compiled by numba) and the law's gains named tuple, and
whose body is the integrator template (:mod:`._template`).  For a law whose
module is importable (registered laws, ``package.module:NAME``, a file
loaded with ``FILE.py:NAME``), the module is written into a per-user cache
folder and imported, so numba caches its compiled code on disk; its file
name carries a hash of every source it depends on (the template, the
kernels, the arm model, the law's files, numba's version), so an edit
anywhere compiles afresh.  A law defined in a notebook cell or in
``__main__`` is compiled in memory, without disk cache.

Plain Python functions the law calls (helpers such as ``slotine_li_terms``)
are registered with numba (``register_jitable``) so compiled code can call
them; anything numba cannot type makes the law fail to compile, with the
reason in one line (:class:`LawCompileError`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
import sys
import tempfile
import types
import weakref

from . import _scalarize
from ._arm import _JITABLE, kind_sources, scalar_model
from ._kernels import HAVE_NUMBA, numba

_HERE = os.path.dirname(os.path.abspath(__file__))
_TEMPLATE = os.path.join(_HERE, "_template.py")
_FIXED_SOURCES = (_TEMPLATE, os.path.join(_HERE, "_kernels.py"),
                  os.path.join(_HERE, "_arm.py"),
                  os.path.join(_HERE, "_codegen.py"),
                  os.path.join(_HERE, "_scalarize.py"))

_COMPILED = weakref.WeakKeyDictionary()
#: Laws whose scalar form numba could not compile, per arm kinds: their own
#: code is compiled instead (see :func:`use_plain`).
_PLAIN = weakref.WeakKeyDictionary()

#: Arm kinds (controller's model, true arm) of the paper's runs.
DEFAULT_KINDS = ("two_link", "two_link")


class LawCompileError(ValueError):
    """A law the fast engine cannot compile (the message says why, in one line)."""


def cache_dir():
    """The per-user folder of the generated law modules (created on demand).

    ``MANIPCTL_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/manipctl/fast``
    (``~/.cache/manipctl/fast``); a temporary folder if that is not
    writable; None if nothing is.

    Returns
    -------
    str or None
    """
    candidates = []
    if os.environ.get("MANIPCTL_CACHE_DIR"):
        candidates.append(os.environ["MANIPCTL_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(
        os.path.expanduser("~"), ".cache")
    candidates.append(os.path.join(base, "manipctl", "fast"))
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    candidates.append(os.path.join(tempfile.gettempdir(),
                                   f"manipctl-fast-{uid}"))
    for path in candidates:
        try:
            os.makedirs(path, exist_ok=True)
        except OSError:
            continue
        if os.access(path, os.W_OK | os.X_OK):
            return path
    return None


def _ident(name):
    return re.sub(r"\W", "_", name)


def _functions(fn, seen):
    """`fn` and the plain Python functions it calls through its globals."""
    if fn is None or id(fn) in seen:
        return
    seen[id(fn)] = fn
    code = getattr(fn, "__code__", None)
    if code is None:
        return
    names = set()
    stack = [code]
    while stack:
        c = stack.pop()
        names.update(c.co_names)
        stack.extend(x for x in c.co_consts if isinstance(x, types.CodeType))
    g = getattr(fn, "__globals__", {})
    for name in names:
        value = g.get(name)
        if isinstance(value, types.FunctionType) and \
                value.__module__ not in ("numpy", "math") and \
                not (value.__module__ or "").startswith("numpy."):
            _functions(value, seen)


def _helpers(law):
    """Every plain Python function the law's torque and rate reach."""
    seen = {}
    _functions(law.torque, seen)
    if law.rate_function is not None:
        _functions(law.rate_function, seen)
    return [f for f in seen.values()
            if f is not law.torque and f is not law.rate_function]


def _where(law):
    """``(module name, attribute)`` importing `law` again, or None."""
    modname = getattr(law.torque, "__module__", None)
    module = sys.modules.get(modname) if modname else None
    if module is None or modname == "__main__" or \
            not getattr(module, "__file__", None):
        return None
    gains_cls = type(law.gains_tuple(law.default_gains))
    if getattr(module, gains_cls.__qualname__, None) is not gains_cls:
        return None
    for attr, value in vars(module).items():
        if value is law:
            return modname, attr
    return None


def _hash(law, helpers, kinds=DEFAULT_KINDS, scalar=True):
    h = hashlib.sha256()
    h.update(b"scalar" if scalar else b"plain")
    h.update(f"{sys.version}|{getattr(numba, '__version__', '-')}".encode())
    files = set(_FIXED_SOURCES)
    from ...model import reference, two_link
    files.add(two_link.__file__)
    files.add(reference.__file__)
    for kind in dict.fromkeys(kinds):
        more, key = kind_sources(kind)
        files.update(more)
        h.update(key.encode())
    for fn in [law.torque, law.rate_function, *helpers]:
        code = getattr(fn, "__code__", None)
        if code is not None:
            files.add(code.co_filename)
    for path in sorted(files):
        try:
            with open(path, "rb") as fh:
                h.update(fh.read())
        except OSError:
            h.update(path.encode())
    h.update(repr((law.name, law.gain_names, law.states)).encode())
    return h.hexdigest()[:20]


def can_hold(law):
    """Whether `law` may ever run sampled (it has a ``sampled`` rule).

    Parameters
    ----------
    law : ControlLaw
        The law.

    Returns
    -------
    bool
    """
    return getattr(law, "_sampled", None) is not None


def _importable(fn):
    """Whether `fn` can be imported again by module and name (from a file)."""
    name = getattr(fn, "__module__", None) or ""
    module = sys.modules.get(name)
    return name != "__main__" and bool(getattr(module, "__file__", None)) \
        and getattr(module, fn.__name__, None) is fn


def scalar_form(law, kinds=DEFAULT_KINDS, importable=False):
    """The law rewritten on scalars (:mod:`._scalarize`), or why not.

    Parameters
    ----------
    law : ControlLaw
        The law.
    kinds : tuple of str
        Arm kinds of the controller's model and of the true arm.
    importable : bool
        The generated module is cached on disk, so every function the
        rewritten law calls must be importable by name.

    Returns
    -------
    scalar : ScalarLaw or None
        None if the law keeps its own code.
    reason : str or None
        Why it does (one line), None if it is rewritten.
    """
    if not HAVE_NUMBA:
        return None, "numba is not installed"
    model = scalar_model(kinds[0])
    if model is None:
        return None, (f"the controller's model ({kinds[0]}) is compiled "
                      "for any number of joints")
    n, methods, arm = model
    try:
        scalar = _scalarize.scalarize(law, n, methods)
    except _scalarize.Unsupported as exc:
        return None, str(exc)
    except Exception as exc:  # noqa: BLE001 - the rewrite must never block
        # the law: whatever went wrong, its own code is compiled instead
        return None, f"{type(exc).__name__} while rewriting: {exc}"
    reason = _scalarize.check(scalar, law, arm)
    if reason:
        return None, reason
    if importable:
        for fn in scalar.globals.values():
            if not _importable(fn):
                return None, (f"{fn.__name__} is not importable, so the "
                              "cached module could not call it")
    return scalar, None


def _scalar_lines(scalar, importable):
    lines = []
    if importable:
        for alias, fn in scalar.globals.items():
            lines.append(f"{alias} = getattr(_importlib.import_module("
                         f"{fn.__module__!r}), {fn.__name__!r})")
    if scalar.globals:  # called as they are: numba must know them
        lines += ["from manipctl.sim.fast._codegen import _make_jitable",
                  f"_make_jitable([{', '.join(scalar.globals)}])"]
    lines += ["", "", "# the law rewritten on scalars by "
              "manipctl.sim.fast._scalarize (same", "# operations, same "
              "order; tuples instead of arrays)", scalar.source]
    lines += [f"{name} = jit(cache=False, inline=False)({name})"
              for name in scalar.names]
    lines += [
        "law_torque = _scalar_torque",
        "law_rate = _scalar_rate" if scalar.has_rate else "law_rate = no_rate",
        "_SCALAR_REASON = None",
    ]
    return lines


def _source(law, where, kinds=DEFAULT_KINDS, scalar=True):
    """The generated module's text and the objects it needs bound (in memory).

    Returns
    -------
    text : str
    called : dict
        ``{alias: function}`` of the plain functions the scalar form calls
        as they are: a module compiled in memory binds them before executing
        `text`, one on disk imports them (either registers them with numba).
    """
    ng = len(law.gain_names)
    if ng:
        fields = ", ".join(f"P[{i}]" for i in range(ng))
    else:  # a law without gains: its tuple class's placeholder fields
        nf = len(type(law.gains_tuple(law.default_gains))._fields)
        fields = ", ".join(["0.0"] * nf)
    lines = [
        f'"""Closed loop of the control law {law.name!r}: generated by '
        'manipctl.sim.fast, do not edit."""',
        "import math",
        "import numpy as np",
        "from manipctl.sim.fast._kernels import (A, B, C, E, EPS, MAX_FACTOR,"
        " MIN_FACTOR, PD, SAFETY, bound_gap, dense, jit, prange, reference,"
        " no_rate, rms, unowned)",
        "from manipctl.sim.fast._arm import kind_maker as _kind_maker",
        f"_make_model = _kind_maker({kinds[0]!r})",
        f"_make_plant = _kind_maker({kinds[1]!r})",
        f"_CAN_HOLD = {can_hold(law)!r}",
    ]
    if where is not None:
        modname, attr = where
        lines += [
            "import importlib as _importlib",
            "import sys as _sys",
            f"_module = _sys.modules.get({modname!r}) or "
            f"_importlib.import_module({modname!r})",
            f"_law = getattr(_module, {attr!r})",
            "_CACHE = True",
        ]
    lines += [
        "",
        "",
        "def _jit(parallel=False, nogil=False, inline=False):",
        "    return jit(cache=_CACHE, parallel=parallel, nogil=nogil,"
        " inline=inline)",
        "",
        "",
        "# compiled once and called (not inlined at numba IR level): inlined,"
        "\n# every entry point re-typed the law's code (about 20 % more compile"
        "\n# time) for no measurable gain at run time",
    ]
    form, reason = scalar_form(law, kinds, where is not None) if scalar \
        else (None, "its scalar form did not compile")
    called = {}
    if form is not None:
        lines += _scalar_lines(form, where is not None)
        called = dict(form.globals)
    else:
        lines += [
            "law_torque = jit(cache=False, inline=False)(_law.torque)",
            "law_rate = jit(cache=False, inline=False)(_law.rate_function) "
            "if _law.rate_function is not None else no_rate",
            f"_SCALAR_REASON = {reason!r}",
        ]
    lines += [
        "_Gains = type(_law.gains_tuple(_law.default_gains))",
        "",
        "",
        "@_jit()",
        "def _gains(P):",
        f"    return _Gains({fields})",
        "",
        "",
    ]
    with open(_TEMPLATE) as fh:
        body = fh.read()
    return "\n".join(lines) + body, called


def _make_jitable(helpers):
    if not HAVE_NUMBA:
        return
    from numba.extending import register_jitable
    for fn in helpers:
        if fn not in _JITABLE:  # one registry with the arm kernels
            register_jitable(fn)
            _JITABLE.add(fn)


def module_name(law, kinds=DEFAULT_KINDS, scalar=True):
    """Name of the generated module of `law` on arms of `kinds` (with its hash).

    Parameters
    ----------
    law : ControlLaw
        The law.
    kinds : tuple of str
        Arm kinds of the controller's model and of the true arm.
    scalar : bool
        The module that may hold the law's scalar form (else its own code).

    Returns
    -------
    str
    """
    digest = _hash(law, _helpers(law), kinds, scalar)
    arms = "" if tuple(kinds) == DEFAULT_KINDS else "_".join(kinds) + "_"
    return f"manipctl_law_{_ident(law.name)}_{arms}{digest}"


def _load(law, kinds, scalar=True):
    helpers = _helpers(law)
    _make_jitable(helpers)
    where = _where(law)
    folder = cache_dir() if (where is not None and HAVE_NUMBA) else None
    if folder is not None:
        modname = module_name(law, kinds, scalar)
        path = os.path.join(folder, modname + ".py")
        if modname in sys.modules:
            return sys.modules[modname]
        try:
            if not os.path.exists(path):  # else nothing to generate again
                src, _ = _source(law, where, kinds, scalar)
                tmp = f"{path}.{os.getpid()}.tmp"
                with open(tmp, "w") as fh:
                    fh.write(src)
                os.replace(tmp, path)
            spec = importlib.util.spec_from_file_location(modname, path)
            module = importlib.util.module_from_spec(spec)
            sys.modules[modname] = module
            spec.loader.exec_module(module)
            return module
        except OSError:
            sys.modules.pop(modname, None)
    # in memory, no disk cache
    module = types.ModuleType(f"manipctl_law_{_ident(law.name)}_inmemory")
    src, called = _source(law, None, kinds, scalar)
    module.__dict__.update(_law=law, _CACHE=False, **called)
    exec(compile(src,  # noqa: S102
                 f"<manipctl fast engine: {law.name}>", "exec"),
         module.__dict__)
    return module


def use_plain(law, kinds=DEFAULT_KINDS):
    """Compile the law's own code from now on (its scalar form did not compile).

    Parameters
    ----------
    law : ControlLaw
        The law.
    kinds : tuple of str
        Arm kinds.
    """
    _PLAIN.setdefault(law, set()).add(tuple(kinds))


def kernels(law, kinds=DEFAULT_KINDS):
    """The compiled closed-loop module of `law` (generated on first use).

    Parameters
    ----------
    law : ControlLaw
        The law.
    kinds : tuple of str
        Arm kinds (:func:`manipctl.sim.fast._arm.arm_kind`) of the
        controller's model and of the true arm (default the 2-link arm).

    Returns
    -------
    module
        With ``_probe``, ``_run`` (one run, continuous or held),
        ``_sweep_kernel``, ``_sweep_serial``; each compiles on its first
        call (or loads from the disk cache).  ``_SCALAR_REASON`` is None
        if the law runs in its scalar form (:func:`scalar_form`), else why
        it runs its own code.
    """
    kinds = tuple(kinds)
    scalar = kinds not in _PLAIN.get(law, ())
    per_law = _COMPILED.get(law)
    if per_law is None:
        per_law = _COMPILED[law] = {}
    module = per_law.get((kinds, scalar))
    if module is None:
        module = per_law[(kinds, scalar)] = _load(law, kinds, scalar)
    return module


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_NOISE = ("Failed in ", "During:", "File ", "Enable logging", "This error",
          "- Resolution failure", "There are ", "Rewrite ", "No match",
          "raised from", "<source", "^")


def first_line(exc):
    """The most telling line of a numba error message.

    Parameters
    ----------
    exc : BaseException
        The error.

    Returns
    -------
    str
    """
    text = _ANSI.sub("", str(exc))
    for line in text.splitlines():
        s = line.strip()
        if s and not s.startswith(_NOISE) and not s.startswith(">>>"):
            return s.rstrip(".:")
    return type(exc).__name__


def typing_errors():
    """The exception classes meaning "numba cannot compile this code".

    Returns
    -------
    tuple of type
    """
    if not HAVE_NUMBA:
        return ()
    from numba.core import errors
    return (errors.NumbaError,)


# -- saying once that something compiles ----------------------------------------

_ANNOUNCED = set()


def _cached_on_disk(dispatcher):
    """Whether numba has machine code of `dispatcher` on disk (best guess)."""
    cache = getattr(dispatcher, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return bool(index) and os.path.exists(index)


def is_cold(module, names):
    """Whether calling the entry points `names` of `module` will compile.

    Parameters
    ----------
    module : module
        A law's kernels (:func:`kernels`).
    names : iterable of str
        Entry points, e.g. ``('_probe', '_run')``.

    Returns
    -------
    bool
        False without numba; True if one of them has neither code in this
        process nor a disk cache (a law that is not importable is never
        cached on disk).
    """
    if not HAVE_NUMBA:
        return False
    for name in names:
        dispatcher = getattr(module, name, None)
        if dispatcher is None or getattr(dispatcher, "signatures", None):
            continue
        if not module.__dict__.get("_CACHE") or \
                not _cached_on_disk(dispatcher):
            return True
    return False


def _print_stderr(text):
    print(text, file=sys.stderr, flush=True)


#: Called with the one-line message when something compiles (replace it to
#: redirect or silence the message).
announce_hook = _print_stderr


def announce(module, names, what):
    """Say once, before it happens, that entry points of `module` compile.

    Parameters
    ----------
    module : module
        A law's kernels.
    names : tuple of str
        The entry points about to be called.
    what : str
        What compiles, for the message (e.g. ``"law 'lyapunov'"``).

    Returns
    -------
    bool
        True if the message was given.
    """
    key = (module.__name__, tuple(names))
    if key in _ANNOUNCED or not is_cold(module, names):
        return False
    _ANNOUNCED.add(key)
    where = ("once per installation, cached on disk"
             if module.__dict__.get("_CACHE") else
             "in memory: the law is not importable, so not cached")
    announce_hook(f"manipctl: compiling the fast engine for {what} "
                  f"({where})...")
    return True

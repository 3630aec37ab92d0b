"""Generate, compile and cache the closed loop: the integrator once, each law alone.

* the *loop* (:func:`loop`), one per pair of arm kinds (controller's model,
  true arm): the integrator (:mod:`._template`) after a header binding the
  arms' makers; its entry points take the law as a compiled first-class
  function (:func:`law_type`), so it compiles once for every law;
* the *law's module* (:func:`kernels`), one per law and arm kinds: its
  ``torque`` and ``rate`` (or their scalar form, :mod:`._trace`), gains and
  ``_law_eval``, the one function the loop calls; the loop's entry points
  are bound to it (:class:`Entry`).

The law is bound into its module's namespace, never imported by name.  Both
are cached on disk under a hash of everything the compiled code depends on
(:func:`manipctl.laws.fingerprint.law_fingerprint`, plus what is specific to
generated code); the speed guide's "Compile time and the cache"
(``docs/guide/speed.md``) gives the rules, :mod:`manipctl._cachedir` keeps
the trust ones.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import traceback
import types
import weakref

import manipctl._cachedir as _cachedir  # the package is lazy: no "from ..."
import manipctl.laws.fingerprint as _fingerprint
from ...laws.registry import get_law
from . import _trace
from ._arm import _JITABLE, kind_key, model_type, scalar_model
from ._kernels import HAVE_NUMBA
# numba's internals (its cache files, helpers, first-class functions): the
# adapter's
from ._numba_compat import (cached_on_disk, call_with_function,
                            law_function_type, register_jitable)

_TEMPLATE = os.path.join(os.path.dirname(os.path.abspath(__file__)),
                         "_template.py")

_COMPILED = weakref.WeakKeyDictionary()
#: Laws whose scalar form numba could not compile, per arm kinds: their own
#: code is compiled instead (see :func:`use_plain`).
_PLAIN = weakref.WeakKeyDictionary()

#: Arm kinds (controller's model, true arm) of the paper's runs.
DEFAULT_KINDS = ("two_link", "two_link")


class LawCompileError(ValueError):
    """A law the fast engine cannot compile (the message says why, in one line)."""


def cache_dir():
    """The folder of the generated modules: :func:`manipctl._cachedir.cache_dir` ``('fast')``."""
    return _cachedir.cache_dir("fast")


def _ident(name):
    return re.sub(r"\W", "_", name)


def _helpers(law):
    """Every plain Python function the law's torque and rate reach (through globals)."""
    roots = [law.torque, law.rate_function]
    seen = {}
    stack = [fn for fn in roots if fn is not None]
    while stack:
        fn = stack.pop()
        code = getattr(fn, "__code__", None)
        if id(fn) in seen or code is None:
            continue
        seen[id(fn)] = fn
        names, codes = set(), [code]
        while codes:
            c = codes.pop()
            names.update(c.co_names)
            codes.extend(x for x in c.co_consts if isinstance(x, types.CodeType))
        g = getattr(fn, "__globals__", {})
        stack.extend(v for v in map(g.get, names)
                     if isinstance(v, types.FunctionType) and
                     (v.__module__ or "").partition(".")[0] not in ("numpy",
                                                                    "math"))
    return [f for f in seen.values() if f not in roots]


def _where(law):
    """``(module name, attribute)`` naming `law` at its module's top level, or None.

    The law's identity across processes (part of its cache key); None for
    a notebook cell, ``__main__`` or a closure (compiled in memory).
    """
    modname = getattr(law.torque, "__module__", None)
    module = sys.modules.get(modname) if modname else None
    if module is None or modname == "__main__" or \
            not getattr(module, "__file__", None):
        return None
    gains_cls = type(law.gains_tuple(law.default_gains))
    if getattr(module, gains_cls.__qualname__, None) is not gains_cls:
        return None
    return next(((modname, attr) for attr, value in vars(module).items()
                 if value is law), None)


def _key(head, kinds, text):
    """The hash in a cached module's name: `head`, the arms' kernels, the text."""
    h = hashlib.sha256(head.encode())
    for kind in dict.fromkeys(kinds):
        h.update(kind_key(kind).encode())
    h.update(text.encode())
    return h.hexdigest()[:24]


def scalar_form(law, kinds=DEFAULT_KINDS):
    """Whether the fast engine runs `law` traced into scalar code, and why not.

    On the 2-link arm the engine traces a law's torque and rate functions
    into straight-line code on numbers (:mod:`._trace`; the speed guide's
    "The scalar form of a law" says how, and that it computes the law's own
    floats).  A law the trace cannot follow is compiled as it is.

    Parameters
    ----------
    law : str or ControlLaw
        A law or the name of a registered one.
    kinds : tuple of str, optional
        The arm kinds (controller's model, true arm) of the runs, default
        the 2-link arm's (:func:`manipctl.sim.fast.arm_kinds`).

    Returns
    -------
    form : object or None
        The traced law (its ``source`` is the generated Python code), or
        None.
    reason : str or None
        None if the law is traced, else why not (one line).
    """
    law = get_law(law)
    if not HAVE_NUMBA:
        return None, "numba is not installed"
    model = scalar_model(kinds[0])
    if model is None:
        return None, (f"the controller's model ({kinds[0]}) is compiled "
                      "for any number of joints")
    n, methods, arm = model
    try:
        scalar = _trace.trace(law, n, methods, len(arm.k))
    except _trace.Unsupported as exc:
        return None, str(exc)
    except Exception as exc:  # noqa: BLE001 - the trace must never block
        # the law: whatever went wrong, its own code is compiled instead
        return None, f"{type(exc).__name__} while tracing: {exc}"
    reason = _trace.check(scalar, law, arm)
    return (None, reason) if reason else (scalar, None)


def _scalar_lines(scalar):
    return ["", "", "# the law traced into scalar code by "
            "manipctl.sim.fast._trace (same", "# operations, same "
            "order; tuples instead of arrays)", scalar.source,
            *(f"{name} = jit(cache=False, inline=False)({name})"
              for name in scalar.names),
            "law_torque = _scalar_torque",
            "law_rate = _scalar_rate" if scalar.has_rate else "law_rate = no_rate",
            "_SCALAR_REASON = None"]


#: A law's module (:func:`_source`).  It runs with ``_LAW`` (the law) and
#: ``_CACHE`` (whether numba caches on disk) bound: nothing is imported by
#: the law's name.  ``_law_eval`` is the one function the loop calls
#: (through a pointer): the law's torque into tau, with_rate its rate into
#: rt, the arguments typed read-only (the law contract: numba refuses a
#: write on any path), and the lengths of both (checked once, see _probe).
_LAW_MODULE = '''"""Compiled form of the control law {name!r}: generated by \
manipctl.sim.fast, do not edit (never executed from this file)."""
import math
import numpy as np
from manipctl.sim.fast._kernels import LENGTHS, jit, no_rate, readonly


def _jit():
    return jit(cache=_CACHE)


# compiled once and called from _law_eval (not inlined at numba IR
# level)
{law}
_Gains = type(_LAW.gains_tuple(_LAW.default_gains))


@_jit()
def _gains(P):
    return _Gains({fields})


@_jit()
def _law_eval(t, qd, dqd, ddqd, q, dq, xc, P, model, tau, rt, with_rate):
    k = _gains(P)
    u = law_torque(t, readonly(q), readonly(dq), readonly(qd),
                   readonly(dqd), readonly(ddqd), readonly(xc), k, model)
    nu = len(u)
    for i in range(min(nu, tau.size)):
        tau[i] = u[i]
    nr = -1
    if with_rate:
        r = law_rate(t, readonly(q), readonly(dq), readonly(qd),
                     readonly(dqd), readonly(ddqd), readonly(xc), k, model)
        nr = len(r)
        for i in range(min(nr, rt.size)):
            rt[i] = r[i]
    return nu * LENGTHS + nr + 1
'''


def _source(law, kinds=DEFAULT_KINDS, scalar=True):
    """The text of the module of `law` on arms `kinds` (:data:`_LAW_MODULE`)."""
    ng = len(law.gain_names)
    # a law without gains: its tuple class's placeholder fields
    fields = ", ".join(f"P[{i}]" for i in range(ng)) if ng else ", ".join(
        ["0.0"] * len(type(law.gains_tuple(law.default_gains))._fields))
    form, reason = scalar_form(law, kinds) if scalar \
        else (None, "its scalar form did not compile")
    lines = _scalar_lines(form) if form is not None else [
        "law_torque = jit(cache=False, inline=False)(_LAW.torque)",
        "law_rate = jit(cache=False, inline=False)(_LAW.rate_function) "
        "if _LAW.rate_function is not None else no_rate",
        f"_SCALAR_REASON = {reason!r}"]
    return _LAW_MODULE.format(name=law.name, law="\n".join(lines),
                              fields=fields)


#: The loop module's header (:func:`_loop_source`), before the template.
_LOOP_HEAD = '''"""Closed loop of the fast engine on arms {0}/{1}, for any law: \
generated by manipctl.sim.fast, do not edit (never executed from this file)."""
import math
import numpy as np
from manipctl.sim.fast._kernels import (A, B, C, E, EPS, LENGTHS, MAX_FACTOR, \
MIN_FACTOR, PD, SAFETY, bound_gap, dense, jit, prange, reference, rms, unowned)
from manipctl.sim.fast._arm import kind_maker as _kind_maker
_make_model = _kind_maker({0!r})
_make_plant = _kind_maker({1!r})


def _jit(parallel=False, nogil=False, inline=False):
    return jit(cache=_CACHE, parallel=parallel, nogil=nogil, inline=inline)

'''


def _loop_source(kinds):
    """The loop module's text for arm kinds `kinds` (no law in it)."""
    with open(_TEMPLATE) as fh:
        return _LOOP_HEAD.format(*kinds) + fh.read()


def _make_jitable(helpers):
    for fn in helpers:
        if HAVE_NUMBA and fn not in _JITABLE:  # one registry with the arm kernels
            # with the package's pipeline: a helper's @ sums as the law's
            register_jitable(fn)
            _JITABLE.add(fn)


def _plan(law, kinds, scalar):
    """``(text, name, reason)``: the law's module text, its cached name or None, why not."""
    _make_jitable(_helpers(law))
    text = _source(law, kinds, scalar)
    where = _where(law)
    if not HAVE_NUMBA:
        return text, None, "numba is not installed"
    if where is None:
        return text, None, ("the law is not importable (a notebook cell, "
                            "__main__ or a closure)")
    fp = _fingerprint.law_fingerprint(law)
    # numba freezes the values its compiled functions read: a value that
    # is not a constant (a list, an object) cannot be frozen into a key
    frozen = [why for root, why in fp.not_constant
              if root in ("torque", "rate_function")]
    if frozen:
        return text, None, f"{frozen[0]} has no value to key a disk cache with"
    modname, attr = where
    head = f"scalar={scalar}|law={fp.digest}" + repr(
        (modname, attr, os.path.realpath(sys.modules[modname].__file__), kinds))
    arms = "" if kinds == DEFAULT_KINDS else "_".join(kinds) + "_"
    return (text, f"manipctl_law_{_ident(law.name)}_{arms}"
            f"{_key(head, kinds, text)}", None)


def module_name(law, kinds=DEFAULT_KINDS, scalar=True):
    """Name of the cached module of `law` on arms `kinds` (with its hash), or None.

    `scalar`: the module that may hold the law's scalar form (else its own
    code).  None: not cached on disk (the module's ``_NOT_CACHED`` says why).
    """
    return _plan(law, tuple(kinds), scalar)[1]


def _dispatchers(module):
    """The numba dispatchers compiled from `module`'s own text."""
    return [v for v in list(vars(module).values())
            if getattr(getattr(v, "py_func", None), "__module__", None)
            == module.__name__]


def _run_text(name, text, filename, bindings, register=True):
    """Execute the generated `text` as module `name` (in ``sys.modules``)."""
    module = types.ModuleType(name)
    module.__file__ = filename
    module.__dict__.update(bindings)
    if register:
        sys.modules[name] = module
    try:
        exec(compile(text, filename, "exec"), module.__dict__)  # noqa: S102
    except BaseException:
        if register:
            sys.modules.pop(name, None)
        raise
    return module


def _load_cached(name, folder, text, bindings, what):
    """``(module, reason)``: `name` with numba's disk cache in `folder`, or why not."""
    path = os.path.join(folder, name + ".py")
    fresh = _cachedir.read_trusted(path) != text.encode()
    try:
        if fresh:  # missing, stale, damaged, tampered with, not ours
            _cachedir.write_private(path, text.encode())
        os.makedirs(os.path.join(folder, "__pycache__"), 0o700, exist_ok=True)
    except OSError as exc:
        return None, f"the cache folder cannot be written ({exc.strerror})"
    try:
        # the text generated here, not the file's bytes, is what runs
        module = _run_text(name, text, path,
                           dict(bindings, _CACHE=True, _NOT_CACHED=None))
    except Exception as exc:  # noqa: BLE001 - e.g. numba finds no cache
        # locator: the same text compiled in memory decides
        first = (str(exc).splitlines() or [""])[0][:80]
        return None, f"{type(exc).__name__} preparing the disk cache: {first}"
    dispatchers = _dispatchers(module)
    if fresh:  # numba's files of an older text of the same name
        _cachedir.drop_numba_files(dispatchers, name)
    reason = _cachedir.numba_files_untrusted(dispatchers, name)
    if reason:
        sys.modules.pop(name, None)
        _cachedir.warn_once(f"not using numba's cache files of {what}: "
                            f"{reason}; compiling without a disk cache")
        return None, reason
    # an index that does not load (damaged) would make numba raise on the
    # first call, as if the law failed: removed, it compiles afresh (the
    # folder is trusted: loading an index unpickles it)
    for d in dispatchers:
        cache_file = getattr(getattr(d, "_cache", None), "_cache_file", None)
        try:
            getattr(cache_file, "_load_index", dict)()
        except Exception:  # noqa: BLE001 - any damage: compiled afresh
            _cachedir.drop_numba_index(cache_file._index_path)
    return module, None


def _module(name, text, bindings, what, memory_name, reason=None):
    """The generated module `name` (cached on disk), or compiled in memory.

    `name` None (or no trusted cache folder): in memory, under
    `memory_name`, with `reason` (why not cached) as its ``_NOT_CACHED``.
    """
    if name is not None:
        folder = cache_dir()
        module = sys.modules.get(name)
        if module is not None and module.__dict__.get("_CACHE") and \
                os.path.dirname(module.__file__) == folder:
            return module   # same hash: same code, same frozen values
        module, reason = (None, "no private cache folder") if folder is None \
            else _load_cached(name, folder, text, bindings, what)
        if module is not None:
            return module
    return _run_text(memory_name, text, f"<manipctl fast engine: {what}>",
                     dict(bindings, _CACHE=False, _NOT_CACHED=reason),
                     register=False)


_LOOPS = {}


def loop(kinds=DEFAULT_KINDS):
    """The integrator's module on arm kinds `kinds`, for every law (once a process).

    Its entry points take a law's ``_law_eval`` first (:func:`law_type`).
    """
    kinds = tuple(kinds)
    key = (kinds, cache_dir())   # another folder: its own files
    if key not in _LOOPS:
        text = _loop_source(kinds)
        arms = "_".join(kinds)
        env = repr(sorted(_fingerprint.environment().items()))
        name = f"manipctl_loop_{arms}_{_key(env, kinds, text)}" \
            if HAVE_NUMBA else None
        _LOOPS[key] = _module(name, text, {}, f"the integrator on arms {arms}",
                              f"manipctl_loop_{arms}_inmemory",
                              "numba is not installed")
    return _LOOPS[key]


def law_type(kind):
    """The numba type of a law's ``_law_eval`` on a model of arm `kind`."""
    return law_function_type(model_type(kind))


class Entry:
    """The loop's entry point `name` with the law of `module` bound.

    ``entry(*args)`` is ``loop.<name>(module._law_eval, *args)``, the loop
    compiled once for the law's function type (:func:`law_type`, see
    :func:`manipctl.sim.fast._numba_compat.call_with_function`); any other
    attribute is the loop's dispatcher's (one compiled form for every law).
    """

    def __init__(self, module, name):
        self.module = module
        self.dispatcher = getattr(module._LOOP, name)

    def __call__(self, *args):
        m = self.module
        return call_with_function(self.dispatcher, m._LAW_TYPE, m._law_eval,
                                  args)

    def dispatchers(self):
        """``[(dispatcher, its module)]`` whose code a call needs."""
        return [(self.module._law_eval, self.module),
                (self.dispatcher, self.module._LOOP)]

    def __getattr__(self, name):
        return getattr(self.__dict__["dispatcher"], name)


def _load(law, kinds, scalar=True):
    text, name, reason = _plan(law, kinds, scalar)
    module = _module(name, text, dict(_LAW=law), f"law {law.name!r}",
                     f"manipctl_law_{_ident(law.name)}_inmemory", reason)
    module._LOOP = loop(kinds)
    module._LAW_TYPE = law_type(kinds[0])
    for entry in ("_probe", "_run", "_sweep_kernel", "_sweep_serial"):
        setattr(module, entry, Entry(module, entry))
    return module


def cache_failure(exc, module):
    """Whether `exc` came from numba's disk cache of `module` (then emptied).

    A damaged index or data file makes numba raise while loading it: the
    cache's fault, not the law's.  The files of the function whose index
    was read (else all of the law's and the loop's modules) are removed, so
    the next call compiles afresh.
    """
    modules = [m for m in (module, module._LOOP) if m._CACHE]
    marker = os.path.join("numba", "core", "caching.py")
    for frame, _ in traceback.walk_tb(exc.__traceback__ if modules else None):
        if frame.f_code.co_filename.endswith(marker):
            index = getattr(frame.f_locals.get("self"), "_index_path", None)
            if isinstance(index, str) and index.endswith(".nbi"):
                _cachedir.drop_numba_index(index)
            else:
                for m in modules:
                    _cachedir.drop_numba_files(_dispatchers(m), m.__name__)
            return True
    return False


def use_plain(law, kinds=DEFAULT_KINDS):
    """Compile the law's own code on arms `kinds` (its scalar form failed)."""
    _PLAIN.setdefault(law, set()).add(tuple(kinds))


def kernels(law, kinds=DEFAULT_KINDS):
    """The compiled module of `law` on arm kinds `kinds` (made on first use).

    Its ``_probe``, ``_run`` (one run, continuous or held), ``_sweep_kernel``
    and ``_sweep_serial`` are the loop's entry points with the law bound
    (:class:`Entry`), each compiled or loaded on its first call;
    ``_SCALAR_REASON`` is None if the law runs in its scalar form, else why
    not; ``_LOOP`` is the loop (:func:`loop`).
    """
    kinds = tuple(kinds)
    key = (kinds, kinds not in _PLAIN.get(law, ()))
    per_law = _COMPILED.setdefault(law, {})
    if key not in per_law:
        per_law[key] = _load(law, *key)
    return per_law[key]


# -- saying once that something compiles ----------------------------------------

_ANNOUNCED = set()


def cold_parts(module, names):
    """What calling the entry points `names` of `module` will compile.

    A set of ``'law'`` (the law's ``_law_eval``) and ``'loop'`` (the
    integrator's `names`, e.g. ``('_probe', '_run')``): those with neither
    code in this process nor a disk cache (a module compiled in memory, see
    its ``_NOT_CACHED``, never has one).  Empty without numba.
    """
    return {"law" if owner is module else "loop"
            for name in (names if HAVE_NUMBA else ())
            for dispatcher, owner in getattr(module, name).dispatchers()
            if not dispatcher.signatures and (
                not owner._CACHE or not cached_on_disk(dispatcher))}


def _print_stderr(text):
    print(text, file=sys.stderr, flush=True)


#: Called with the one-line message when something compiles (replace it to
#: redirect or silence the message).
announce_hook = _print_stderr


def announce(module, names, what):
    """Say once, before it happens, that entry points `names` of `module` compile.

    `what` names what compiles (e.g. ``"law 'lyapunov'"``); the message
    adds the integrator when it compiles too.  True if it was given.
    """
    key = (module.__name__, tuple(names))
    cold = cold_parts(module, names) if key not in _ANNOUNCED else ()
    if not cold:
        return False
    _ANNOUNCED.add(key)
    where = ("once per installation, cached on disk" if module._CACHE else
             f"in memory, not cached: {module._NOT_CACHED or 'no disk cache'}")
    if "loop" in cold:  # the integrator: once for every law
        where += "; with the integrator, once per installation"
    announce_hook(f"manipctl: compiling the fast engine for {what} "
                  f"({where})...")
    return True

"""Generate, compile and cache the closed loop: the integrator once, each law alone.

Two kinds of generated module, each compiled by numba and cached on disk:

* the *loop* (:func:`loop`), one per pair of arm kinds (the controller's
  model, the true arm): the integrator template (:mod:`._template`) after a
  header that binds the arms' makers.  It holds no law: every entry point
  takes the law as a compiled first-class function (numba's
  ``FunctionType``, :func:`law_type`), so it compiles once per installation
  and serves every law;
* the *law's module* (:func:`kernels`), one per law and arm kinds: the
  law's own ``torque`` and ``rate`` functions (or their scalar form), its
  gains named tuple and ``_law_eval``, the one function the loop calls.
  A new law compiles only this.  Its entry points ``_probe``, ``_run``,
  ``_sweep_kernel`` and ``_sweep_serial`` are the loop's, with the law
  bound (:class:`Entry`).

The objects a module needs (the law, the helpers its scalar form calls) are
bound into its namespace before it runs, never imported by name, so the
module works whatever name the law's file was loaded under.

For a law whose module is importable (registered laws,
``package.module:NAME``, a file loaded with ``FILE.py:NAME``), the module
is also written into a private per-user cache folder
(:func:`manipctl._cachedir.cache_dir`), so that numba caches its compiled
code on disk beside it.  The rules of that cache:

* The file name carries a hash (:func:`module_name`) of everything the
  compiled code depends on: the law's dependency fingerprint
  (:func:`manipctl.laws.fingerprint.law_fingerprint`, the one rule shared
  with the sweep: the law's code, the user modules it imports
  transitively, the *values* of the globals it reads -- found through
  module attributes such as ``helper.FACTOR`` too, as numba freezes them
  when it compiles -- and the versions of Python, numba, numpy,
  python-control and manipctl with the digest of its sources), and what
  is specific to generated code: the generated text itself, the law's
  module name, the attribute and the file it was loaded from, the arm
  kinds and the sources of the engine, the arm kernels and the helpers
  compiled with the law.  A value the law's torque or rate reads that is
  not a constant (a list, a dict, an object) cannot be frozen: such a law
  is compiled in memory, uncached (numba refuses most of them anyway).
* The cached file is never executed: the text generated in this process is,
  under the file's name.  A file whose bytes differ from that text (stale,
  damaged, tampered with, or not this user's own) is rewritten, and
  numba's index and data files of that module are removed with it.
* numba's pickled index and data files are used only inside a folder that
  passes :func:`manipctl._cachedir.untrusted` (this user's, not writable by
  others, nor replaceable through a folder above it), and only those files
  this user owns and nobody else may write; any other file of the module is
  removed before numba could read it, or the law is compiled in memory.

The loop module follows the same rules; its file name carries a hash of
the environment (:func:`manipctl.laws.fingerprint.environment`: the versions
and the digest of the package's sources), the arm kinds and its text.

A law defined in a notebook cell or in ``__main__`` is compiled in memory,
without disk cache (the loop is still loaded from the disk cache).

Plain Python functions the law calls (helpers such as ``slotine_li_terms``)
are registered with numba (``register_jitable``) so compiled code can call
them; anything numba cannot type makes the law fail to compile, with the
reason in one line (:class:`LawCompileError`).
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import types
import weakref


import manipctl._cachedir as _cachedir  # the package is lazy: no "from ..."
import manipctl.laws.fingerprint as _fingerprint
from . import _trace
from ._arm import _JITABLE, kind_key, model_type, scalar_model
from ._kernels import HAVE_NUMBA, numba
# numba's internals (its error text, its cache files, the small products of
# helpers, first-class functions): the adapter's; first_line and
# typing_errors re-exported
from ._numba_compat import (cached_on_disk, call_with_function, first_line,
                            law_function_type, register_jitable,
                            typing_errors)

_HERE = os.path.dirname(os.path.abspath(__file__))
_TEMPLATE = os.path.join(_HERE, "_template.py")

_COMPILED = weakref.WeakKeyDictionary()
#: Laws whose scalar form numba could not compile, per arm kinds: their own
#: code is compiled instead (see :func:`use_plain`).
_PLAIN = weakref.WeakKeyDictionary()

#: Arm kinds (controller's model, true arm) of the paper's runs.
DEFAULT_KINDS = ("two_link", "two_link")


class LawCompileError(ValueError):
    """A law the fast engine cannot compile (the message says why, in one line)."""


def cache_dir():
    """The private per-user folder of the generated law modules, or None.

    ``$MANIPCTL_CACHE_DIR/fast`` if that variable is set, else
    ``$XDG_CACHE_HOME/manipctl/fast`` (``~/.cache/manipctl/fast``), else
    ``<temp dir>/manipctl-<uid>/fast``; created mode 0700 and used only when
    it is trusted (:func:`manipctl._cachedir.cache_dir` gives the rules; a
    folder that is not says so once in a warning).

    Returns
    -------
    str or None
    """
    return _cachedir.cache_dir("fast")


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
    """``(module name, attribute)`` naming `law` in its module, or None.

    The law's identity across processes (part of its cache key); None for
    a law no file defines at module level (a notebook cell, ``__main__``,
    a closure), which is compiled in memory.
    """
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


# -- the cache key: everything the compiled code depends on --------------------

def _digest(law, kinds, scalar, where, text):
    """``(digest, reason)``: the hash of what `law`'s module depends on, or why none.

    What the law's results depend on (its code, the values of the globals
    it reads, the user modules it imports, the versions, the digest of the
    package's sources) is its dependency fingerprint
    (:func:`manipctl.laws.fingerprint.law_fingerprint`, one rule with the
    sweep's resume); added here is what is specific to generated code: the
    text, where the law is imported from, the arm kinds.  `reason` says in
    one line why the law cannot be cached on disk (digest None).
    """
    fp = _fingerprint.law_fingerprint(law)
    # numba freezes the values its compiled functions read: a value that
    # is not a constant (a list, an object) cannot be frozen into a key
    frozen = [why for root, why in fp.not_constant
              if root in ("torque", "rate_function")]
    if frozen:
        return None, f"{frozen[0]} has no value to key a disk cache with"
    h = hashlib.sha256()
    h.update(f"scalar={scalar}|law={fp.digest}".encode())
    modname, attr = where
    module = sys.modules.get(modname)
    h.update(repr((modname, attr, os.path.realpath(module.__file__),
                   tuple(kinds))).encode())
    for kind in dict.fromkeys(kinds):
        h.update(kind_key(kind).encode())
    h.update(text.encode())
    return h.hexdigest()[:24], None


def can_hold(law):
    """Whether `law` may ever run sampled (it has a ``sampled`` rule; bool)."""
    return getattr(law, "_sampled", None) is not None


def scalar_form(law, kinds=DEFAULT_KINDS):
    """``(scalar, reason)``: the law traced into scalar code (:mod:`._trace`).

    `scalar` (a ScalarLaw) is None if the law keeps its own code on the
    model of `kinds`, and `reason` says why in one line (else None).
    """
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
    if reason:
        return None, reason
    return scalar, None


def _scalar_lines(scalar):
    lines = ["", "", "# the law traced into scalar code by "
             "manipctl.sim.fast._trace (same", "# operations, same "
             "order; tuples instead of arrays)", scalar.source]
    lines += [f"{name} = jit(cache=False, inline=False)({name})"
              for name in scalar.names]
    lines += [
        "law_torque = _scalar_torque",
        "law_rate = _scalar_rate" if scalar.has_rate else "law_rate = no_rate",
        "_SCALAR_REASON = None",
    ]
    return lines


def _source(law, kinds=DEFAULT_KINDS, scalar=True):
    """The generated module's text (str).

    The module runs in a namespace that already holds ``_LAW`` (the law)
    and ``_CACHE`` (whether numba caches on disk): nothing is imported by
    the law's name, so the text is the same whichever name its file was
    loaded under.
    """
    ng = len(law.gain_names)
    if ng:
        fields = ", ".join(f"P[{i}]" for i in range(ng))
    else:  # a law without gains: its tuple class's placeholder fields
        nf = len(type(law.gains_tuple(law.default_gains))._fields)
        fields = ", ".join(["0.0"] * nf)
    lines = [
        f'"""Compiled form of the control law {law.name!r}: generated by '
        'manipctl.sim.fast, do not edit (never executed from this file)."""',
        "import math",
        "import numpy as np",
        "from manipctl.sim.fast._kernels import LENGTHS, jit, no_rate, readonly",
        "",
        "",
        "def _jit():",
        "    return jit(cache=_CACHE)",
        "",
        "",
        "# compiled once and called from _law_eval (not inlined at numba IR"
        "\n# level)",
    ]
    form, reason = scalar_form(law, kinds) if scalar \
        else (None, "its scalar form did not compile")
    if form is not None:
        lines += _scalar_lines(form)
    else:
        lines += [
            "law_torque = jit(cache=False, inline=False)(_LAW.torque)",
            "law_rate = jit(cache=False, inline=False)(_LAW.rate_function) "
            "if _LAW.rate_function is not None else no_rate",
            f"_SCALAR_REASON = {reason!r}",
        ]
    lines += [
        "_Gains = type(_LAW.gains_tuple(_LAW.default_gains))",
        "",
        "",
        "@_jit()",
        "def _gains(P):",
        f"    return _Gains({fields})",
        "",
        "",
        _LAW_EVAL,
    ]
    return "\n".join(lines)


#: The one function of a law's module the loop calls (through a pointer):
#: the law's torque into tau, with_rate its rate into rt, the arguments
#: typed read-only (the law contract: numba refuses a write on any path),
#: and the lengths of both (the engine checks them once, see _probe).
_LAW_EVAL = '''@_jit()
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


def _loop_source(kinds):
    """The loop module's text for arm kinds `kinds` (no law in it)."""
    lines = [
        f'"""Closed loop of the fast engine on arms {kinds[0]}/{kinds[1]}, '
        'for any law: generated by manipctl.sim.fast, do not edit (never '
        'executed from this file)."""',
        "import math",
        "import numpy as np",
        "from manipctl.sim.fast._kernels import (A, B, C, E, EPS, LENGTHS,"
        " MAX_FACTOR, MIN_FACTOR, PD, SAFETY, bound_gap, dense, jit, prange,"
        " reference, rms, unowned)",
        "from manipctl.sim.fast._arm import kind_maker as _kind_maker",
        f"_make_model = _kind_maker({kinds[0]!r})",
        f"_make_plant = _kind_maker({kinds[1]!r})",
        "",
        "",
        "def _jit(parallel=False, nogil=False, inline=False):",
        "    return jit(cache=_CACHE, parallel=parallel, nogil=nogil,"
        " inline=inline)",
        "",
        "",
    ]
    with open(_TEMPLATE) as fh:
        body = fh.read()
    return "\n".join(lines) + body


def _make_jitable(helpers):
    if not HAVE_NUMBA:
        return
    for fn in helpers:
        if fn not in _JITABLE:  # one registry with the arm kernels
            # with the package's pipeline: a helper's @ sums as the law's
            register_jitable(fn)
            _JITABLE.add(fn)


def _plan(law, kinds, scalar):
    """What the module of `law` is: its text, name and cache verdict.

    Returns
    -------
    text : str
    name : str or None
        The cached module's name (with its hash), None if not cacheable.
    reason : str or None
        Why the law is not cached on disk (None if it may be).
    """
    _make_jitable(_helpers(law))
    text = _source(law, kinds, scalar)
    where = _where(law)
    if not HAVE_NUMBA:
        return text, None, "numba is not installed"
    if where is None:
        return text, None, ("the law is not importable (a notebook cell, "
                            "__main__ or a closure)")
    digest, reason = _digest(law, kinds, scalar, where, text)
    if digest is None:
        return text, None, reason
    arms = "" if tuple(kinds) == DEFAULT_KINDS else "_".join(kinds) + "_"
    return text, f"manipctl_law_{_ident(law.name)}_{arms}{digest}", None


def module_name(law, kinds=DEFAULT_KINDS, scalar=True):
    """Name of the cached module of `law` on arms of `kinds` (with its hash).

    `scalar`: the module that may hold the law's scalar form (else its own
    code).  None if the law is not cached on disk (:func:`kernels` says why
    in the module's ``_NOT_CACHED``).
    """
    return _plan(law, kinds, scalar)[1]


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
    """The module `name` with numba's disk cache in `folder`, or why not."""
    path = os.path.join(folder, name + ".py")
    data = text.encode()
    fresh = _cachedir.read_trusted(path) != data
    try:
        if fresh:  # missing, stale, damaged, tampered with, not ours
            _cachedir.write_private(path, data)
        try:
            os.mkdir(os.path.join(folder, "__pycache__"), 0o700)
        except FileExistsError:
            pass
    except OSError as exc:
        return None, f"the cache folder cannot be written ({exc.strerror})"
    bindings = dict(bindings, _CACHE=True, _NOT_CACHED=None)
    try:
        # the text generated here, not the file's bytes, is what runs
        module = _run_text(name, text, path, bindings)
    except Exception as exc:  # noqa: BLE001 - e.g. numba finds no cache
        # locator: the same text compiled in memory decides
        first = (str(exc).splitlines() or [""])[0][:80]
        return None, f"{type(exc).__name__} preparing the disk cache: {first}"
    if fresh:  # numba's files of an older text of the same name
        _cachedir.drop_numba_files(_dispatchers(module), name)
    reason = _cachedir.numba_files_untrusted(_dispatchers(module), name)
    if reason:
        sys.modules.pop(name, None)
        _cachedir.warn_once(f"not using numba's cache files of {what}: "
                            f"{reason}; compiling without a disk cache")
        return None, reason
    _drop_unreadable_indexes(module)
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
        if folder is None:
            reason = "no private cache folder"
        else:
            module, reason = _load_cached(name, folder, text, bindings, what)
            if module is not None:
                return module
    return _run_text(memory_name, text, f"<manipctl fast engine: {what}>",
                     dict(bindings, _CACHE=False, _NOT_CACHED=reason),
                     register=False)


_LOOPS = {}


def loop(kinds=DEFAULT_KINDS):
    """The integrator's module on arm kinds `kinds`, for every law.

    Loaded once per process (from the disk cache, as a law's module); its
    entry points take a law's ``_law_eval`` first (:func:`law_type`).
    """
    kinds = tuple(kinds)
    key = (kinds, cache_dir())   # another folder: its own files
    module = _LOOPS.get(key)
    if module is not None:
        return module
    text = _loop_source(kinds)
    arms = "_".join(kinds)
    name = None
    reason = "numba is not installed"
    if HAVE_NUMBA:
        h = hashlib.sha256()
        h.update(repr(sorted(_fingerprint.environment().items())).encode())
        for kind in dict.fromkeys(kinds):
            h.update(kind_key(kind).encode())
        h.update(text.encode())
        name = f"manipctl_loop_{arms}_{h.hexdigest()[:24]}"
    module = _module(name, text, {}, f"the integrator on arms {arms}",
                     f"manipctl_loop_{arms}_inmemory", reason)
    _LOOPS[key] = module
    return module


def law_type(kind):
    """The numba type of a law's ``_law_eval`` on a model of arm `kind`."""
    return law_function_type(model_type(kind))


#: The loop's entry points that a law's module offers with the law bound.
ENTRY_POINTS = ("_probe", "_run", "_sweep_kernel", "_sweep_serial")


class Entry:
    """The loop's entry point `name` with the law of `module` bound.

    ``entry(*args)`` is ``loop.<name>(module._law_eval, *args)``, the loop
    compiled once for the law's function type (:func:`law_type`, see
    :func:`manipctl.sim.fast._numba_compat.call_with_function`).
    """

    def __init__(self, module, name):
        self.module = module
        self.name = name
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
        # the loop's dispatcher for the rest (signatures, stats, its cache):
        # one compiled form for every law
        return getattr(self.__dict__["dispatcher"], name)


def _load(law, kinds, scalar=True):
    text, name, reason = _plan(law, kinds, scalar)
    module = _module(name, text, dict(_LAW=law),
                     f"law {law.name!r}",
                     f"manipctl_law_{_ident(law.name)}_inmemory", reason)
    module._LOOP = loop(kinds)
    module._LAW_TYPE = law_type(kinds[0])
    for entry in ENTRY_POINTS:
        setattr(module, entry, Entry(module, entry))
    return module


def _drop_function_files(index):
    """Remove numba's index file `index` and the data files it lists."""
    folder, base = os.path.split(index[:-len(".nbi")])
    _cachedir.remove_quietly(index)
    try:
        entries = os.listdir(folder)
    except OSError:
        return
    for entry in entries:
        if entry.startswith(base + ".") and entry.endswith(".nbc"):
            _cachedir.remove_quietly(os.path.join(folder, entry))


def _drop_unreadable_indexes(module):
    """Remove numba's index files of `module` that do not load (damaged).

    numba would raise on the first call of that function, which would look
    like the law's failure; without the file it compiles afresh.  (Only
    called once the folder is trusted: loading an index unpickles it.)
    """
    for dispatcher in _dispatchers(module):
        cache_file = getattr(getattr(dispatcher, "_cache", None),
                             "_cache_file", None)
        load = getattr(cache_file, "_load_index", None)
        if load is None:
            continue
        try:
            load()
        except Exception:  # noqa: BLE001 - any damage: compiled afresh
            _drop_function_files(cache_file._index_path)


def cache_failure(exc, module):
    """Whether `exc` came from numba's disk cache of `module` (then emptied).

    A damaged index or data file makes numba raise while loading it (an
    unpickling error, say): that is the cache's fault, not the law's.  The
    files of the function named (or of the law's and the loop's modules)
    are removed, so the next call of an entry point compiles afresh.
    """
    if module is None:
        return False
    modules = [m for m in (module, module.__dict__.get("_LOOP"))
               if m is not None and m.__dict__.get("_CACHE")]
    if not modules:
        return False
    tb = exc.__traceback__
    marker = os.path.join("numba", "core", "caching.py")
    while tb is not None:
        frame = tb.tb_frame
        if frame.f_code.co_filename.endswith(marker):
            # the index file being read names the function: only its files
            # go (the module's other functions keep their compiled code)
            index = getattr(frame.f_locals.get("self"), "_index_path", None)
            if isinstance(index, str) and index.endswith(".nbi"):
                _drop_function_files(index)
            else:
                for m in modules:
                    _cachedir.drop_numba_files(_dispatchers(m), m.__name__)
            return True
        tb = tb.tb_next
    return False


def use_plain(law, kinds=DEFAULT_KINDS):
    """Compile the law's own code on arms `kinds` (its scalar form failed)."""
    _PLAIN.setdefault(law, set()).add(tuple(kinds))


def kernels(law, kinds=DEFAULT_KINDS):
    """The compiled module of `law` on arm kinds `kinds` (made on first use).

    `kinds`: those (:func:`manipctl.sim.fast._arm.arm_kind`) of the
    controller's model and of the true arm.  The module has ``_probe``,
    ``_run`` (one run, continuous or held), ``_sweep_kernel`` and
    ``_sweep_serial``: the loop's entry points with the law bound
    (:class:`Entry`), each compiled on its first call (or loaded from the
    disk cache), the law's ``_law_eval`` once, the loop's entry point once
    for every law.  ``_SCALAR_REASON`` is None if the law runs in its
    scalar form (:func:`scalar_form`), else why it runs its own code;
    ``_LOOP`` is the loop module (:func:`loop`).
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


# -- saying once that something compiles ----------------------------------------

_ANNOUNCED = set()


def cold_parts(module, names):
    """What calling the entry points `names` of `module` will compile.

    A set of ``'law'`` (the law's ``_law_eval``) and ``'loop'`` (the
    integrator's `names`, e.g. ``('_probe', '_run')``): those with neither
    code in this process nor a disk cache (a module compiled in memory, see
    its ``_NOT_CACHED``, never has one).  Empty without numba.
    """
    cold = set()
    if not HAVE_NUMBA:
        return cold
    for name in names:
        for dispatcher, owner in getattr(module, name).dispatchers():
            if dispatcher.signatures:
                continue
            if not owner.__dict__.get("_CACHE") or \
                    not cached_on_disk(dispatcher):
                cold.add("law" if owner is module else "loop")
    return cold


def is_cold(module, names):
    """Whether calling the entry points `names` of `module` compiles (bool)."""
    return bool(cold_parts(module, names))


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
    where = ("once per installation, cached on disk"
             if module.__dict__.get("_CACHE") else
             f"in memory, not cached: "
             f"{module.__dict__.get('_NOT_CACHED') or 'no disk cache'}")
    if "loop" in cold:  # the integrator: once for every law
        where += "; with the integrator, once per installation"
    announce_hook(f"manipctl: compiling the fast engine for {what} "
                  f"({where})...")
    return True

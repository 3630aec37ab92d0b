"""What a law's results depend on, as one hash: the law's dependency fingerprint.

A result computed with a law depends on more than the law's own ``.py``
file: on the user modules it imports (transitively), on the values of the
globals its functions read, on this package's code and on the versions of
Python, numpy, scipy, numba and python-control.  :func:`law_fingerprint`
hashes all of it, part by part, so that a stored result (a sweep's finished
chunks, the fast engine's compiled module) is reused only by the same law
in the same environment, and a change can be named
(:func:`describe_changes`).  It is the one rule of what a law's results
depend on: the sweep, a result's provenance and the fast engine's disk
cache all use it.

What is walked:

* the law's functions (torque, rate, sampled rule, checks, hints, linear
  model): their code (bytecode, constants, names, nested functions), their
  defaults and closure cells, and every global they read -- followed
  through module attributes, so ``helper.FACTOR`` is read as numba reads
  it when it compiles: a number, string, tuple or array by value; a
  function by walking it in turn; a user module by its source file; a
  list, dict, set or other object by its current value, named in
  :attr:`LawFingerprint.not_constant` (compiled code cannot freeze it);
* user modules (a file outside the standard library, site-packages and
  this package), transitively through the modules, functions and classes
  they import;
* the environment: Python, this package (its version and the digest of its
  source files), numpy, scipy, numba, python-control and the version of
  every other third-party package reached.

The module ``__main__`` (a notebook, a script) is never hashed as a file:
its functions are hashed by their code, so a law written in a notebook has
the same fingerprint in every process that holds it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import dis
import enum
import functools
import hashlib
import importlib.machinery
import os
import sys
import sysconfig
import types

import numpy as np

__all__ = ["LawFingerprint", "law_fingerprint", "law_record", "environment",
           "describe_changes", "SourceOnlyLoader", "user_code_from_source"]

#: Packages whose versions every fingerprint records.
ENV_PACKAGES = ("numpy", "scipy", "numba", "control")

_PKG_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@dataclasses.dataclass(frozen=True)
class LawFingerprint:
    """The dependency fingerprint of a law.

    Attributes
    ----------
    digest : str
        20 hex digits over every part.
    parts : dict of str to str
        What was hashed, part by part: ``code`` (the law's functions and
        the globals they read), ``file:PATH`` (a user module's source and
        the values the law reads from it, as ``helper.FACTOR``),
        ``module:NAME`` (a third-party package's version), ``python``,
        ``manipctl``, and the versions of :data:`ENV_PACKAGES`.
    not_constant : tuple of (str, str)
        The values the law's functions read that are not constants (a
        list, a dict, an object): ``(function, reason)``, e.g.
        ``("torque", "the global WEIGHTS (list)")``.  They are hashed by
        their current value; compiled code cannot freeze them, so the fast
        engine does not cache such a law on disk.
    sources : frozenset of str
        The source files of every function walked (the law's and those it
        calls, libraries' included).
    """

    digest: str
    parts: dict
    not_constant: tuple = ()
    sources: frozenset = frozenset()


def _sha(data):
    return hashlib.sha256(data).hexdigest()[:20]


@functools.lru_cache(maxsize=None)
def _version(name):
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version(name)
    except PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def _package_digest():
    """Digest of this package's source files (once a process)."""
    h = hashlib.sha256()
    for root, dirs, files in os.walk(_PKG_DIR):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                path = os.path.join(root, name)
                h.update(os.path.relpath(path, _PKG_DIR).encode())
                with open(path, "rb") as fh:
                    h.update(fh.read())
    return h.hexdigest()[:20]


def environment():
    """The environment part of every fingerprint (dict of str to str).

    Returns
    -------
    dict
        ``python``, ``manipctl`` (version and source digest) and the version
        of each of :data:`ENV_PACKAGES` (``'-'`` if not installed).
    """
    from .. import __version__
    env = {"python": " ".join(sys.version.split()),  # with its build
           "manipctl": f"{__version__} ({_package_digest()})"}
    for name in ENV_PACKAGES:
        env[name] = _version(name) or "-"
    return env


@functools.lru_cache(maxsize=1)
def _library_dirs():
    """Folders whose modules are libraries, not user code: the standard
    library, site-packages (the user's too) and this package."""
    dirs = set()
    for key in ("stdlib", "platstdlib", "purelib", "platlib"):
        path = sysconfig.get_paths().get(key)
        if path:
            dirs.add(os.path.realpath(path))
    for prefix in {sys.prefix, sys.base_prefix, sys.exec_prefix}:
        dirs.add(os.path.realpath(os.path.join(prefix, "lib")))
    try:
        import site
        dirs.update(os.path.realpath(p) for p in site.getsitepackages())
        dirs.add(os.path.realpath(site.getusersitepackages()))
    except (AttributeError, ImportError):  # pragma: no cover - odd builds
        pass
    dirs.add(os.path.realpath(_PKG_DIR))
    return tuple(sorted(dirs))


def _is_user_file(path):
    """A .py file of the user's own (outside the libraries)."""
    if not path or not path.endswith(".py"):
        return False
    real = os.path.realpath(path)
    return not any(real == d or real.startswith(d + os.sep)
                   for d in _library_dirs())


def _is_user_module(module):
    """A module of the user's own (a .py file outside the libraries)."""
    if not isinstance(module, types.ModuleType) or \
            module.__name__ == "__main__":
        return False
    return _is_user_file(getattr(module, "__file__", None))


class SourceOnlyLoader(importlib.machinery.SourceFileLoader):
    """The loader of a user's module: its source compiled, never a .pyc.

    Python trusts a ``.pyc`` whose recorded modification time (in whole
    seconds) and size match the source's, so a file rewritten within the
    same second to the same size (``FACTOR = 1.0`` to ``FACTOR = 2.0``, as a
    script writing a parameter study does) ran its old bytecode while the
    fingerprint, read from the source, named the new code: results of the
    old code under the new code's hash.  Without file statistics the
    loader compiles the source and writes no bytecode.
    """

    def path_stats(self, path):
        """No statistics of the file: its source is compiled.

        Parameters
        ----------
        path : str
            The module's source file.

        Raises
        ------
        OSError
            Always (Python's loader then compiles the source and writes no
            bytecode).
        """
        raise OSError("manipctl: a user's module runs from its source")


class _UserSourceFinder:
    """Finds a user's module as the path finder does, with :class:`SourceOnlyLoader`."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        spec = importlib.machinery.PathFinder.find_spec(name, path, target)
        if spec is None or type(spec.loader) is not \
                importlib.machinery.SourceFileLoader or \
                not _is_user_file(spec.origin):
            return None  # not a user's source file: the usual finders decide
        spec.loader = SourceOnlyLoader(spec.loader.name, spec.loader.path)
        return spec


@contextlib.contextmanager
def user_code_from_source():
    """Within it, every user module imported runs from its source (see
    :class:`SourceOnlyLoader`): what a law's fingerprint reads is what runs."""
    sys.meta_path.insert(0, _UserSourceFinder)
    try:
        yield
    finally:
        sys.meta_path.remove(_UserSourceFinder)


def _module_of(fn):
    """The module whose namespace `fn` was defined in, or None."""
    module = sys.modules.get(getattr(fn, "__module__", None) or "")
    if module is not None and getattr(fn, "__globals__", None) is \
            vars(module):
        return module
    return None


def _canon(c):
    """repr of a constant, the same in every process (a frozenset's order
    follows the string hashes, which differ from process to process)."""
    if isinstance(c, (frozenset, set)):
        return f"{type(c).__name__}({sorted(_canon(x) for x in c)})"
    if isinstance(c, tuple):
        return "(" + ", ".join(_canon(x) for x in c) + ",)"
    return repr(c)


def _globals_read(code, g):
    """``(name, value, owner)`` of every global `code` reads (nested code too).

    A global is found by its ``LOAD_GLOBAL`` and followed through the
    attribute loads while the value is a module, so ``helper.FACTOR`` gives
    the value of ``FACTOR`` (what numba freezes, and what a result depends
    on even when the module's source is unchanged), not the module alone.
    The modules passed on the way are returned too.  `owner` is the module
    the value was read from as an attribute (None for the function's own
    globals).
    """
    stack = [code]
    while stack:
        c = stack.pop()
        stack.extend(x for x in c.co_consts if isinstance(x, types.CodeType))
        ops = list(dis.get_instructions(c))
        for i, op in enumerate(ops):
            if op.opname not in ("LOAD_GLOBAL", "LOAD_NAME") or \
                    op.argval not in g:
                continue   # a builtin, or a name that fails when run
            obj, where, owner = g[op.argval], op.argval, None
            for nxt in ops[i + 1:]:
                if not isinstance(obj, types.ModuleType) or \
                        nxt.opname not in ("LOAD_ATTR", "LOAD_METHOD") or \
                        not hasattr(obj, nxt.argval):
                    break
                yield where, obj, owner   # the module passed on the way
                owner = obj
                obj, where = getattr(obj, nxt.argval), f"{where}.{nxt.argval}"
            yield where, obj, owner


#: Most user modules followed before a law counts as having globals with no
#: value (a bound for the fast engine's cache key; the walk goes on).
MAX_MODULES = 200


class _Walker:
    """Collects the parts of one fingerprint.

    Every value a law's functions read is hashed by value.  Those that are
    not constants -- a list, a dict, a set, an object array, an instance of
    a class -- are hashed by their current value as well, and named in
    :attr:`not_constant` (``(root, reason)``): compiled code cannot freeze
    them, so the fast engine's disk cache refuses them.
    """

    def __init__(self):
        self.code = hashlib.sha256()
        self.files = {}
        self.libraries = {}
        self.sources = set()
        self.module_values = {}
        self.not_constant = []
        self.root = None
        self._seen = set()
        self._modules = 0

    def _unfrozen(self, why):
        self.not_constant.append((self.root, why))

    # -- values --------------------------------------------------------------
    def value(self, name, v):
        h = self.code
        h.update(f"|{name}=".encode())
        if v is None or isinstance(v, (bool, int, float, complex, str,
                                       bytes)):
            h.update(f"{type(v).__name__}:{v!r}".encode())
        elif isinstance(v, np.ndarray):
            h.update(f"array:{v.dtype.str}:{v.shape}".encode())
            if v.dtype.kind in "biufc":
                h.update(np.ascontiguousarray(v).tobytes())
            else:
                if v.dtype.hasobject:
                    self._unfrozen(f"the global {name} (an object array)")
                h.update(repr(v.tolist()).encode())
        elif isinstance(v, np.generic):
            h.update(f"{v.dtype.str}:{v!r}".encode())
        elif isinstance(v, enum.Enum):
            h.update(f"enum:{type(v).__qualname__}:{v!r}".encode())
        elif isinstance(v, (tuple, list, frozenset, set, dict)) and \
                id(v) in self._seen:
            h.update(b"<cycle>")
        elif isinstance(v, (tuple, list, frozenset, set)):
            self._seen.add(id(v))
            if not isinstance(v, tuple):
                self._unfrozen(f"the global {name} ({type(v).__name__})")
            h.update(f"{type(v).__module__}.{type(v).__qualname__}"
                     f"[{len(v)}]".encode())
            items = sorted(v, key=_canon) if isinstance(v, (set, frozenset)) \
                else v
            for i, item in enumerate(items):
                self.value(f"{name}[{i}]", item)
        elif isinstance(v, dict):
            self._seen.add(id(v))
            self._unfrozen(f"the global {name} (dict)")
            h.update(f"dict[{len(v)}]".encode())
            for k in sorted(v, key=repr):
                self.value(f"{name}[{k!r}]", v[k])
        elif isinstance(v, types.ModuleType):
            h.update(f"module:{v.__name__}".encode())
            self.module(v)
        elif isinstance(getattr(v, "py_func", v), (types.FunctionType,
                                                   types.MethodType)):
            # a function (or a numba dispatcher: its Python function)
            self.function(getattr(v, "py_func", v))
        elif isinstance(v, type):
            h.update(f"class:{v.__module__}.{v.__qualname__}".encode())
            self.module(sys.modules.get(v.__module__))
        else:
            owner = sys.modules.get(getattr(v, "__module__", None) or "")
            if callable(v) and owner is not None and \
                    not _is_user_module(owner) and owner.__name__ != "__main__":
                # a library's callable (a ufunc, a builtin): fixed by the
                # library's version
                what = getattr(v, "__qualname__", None) or type(v).__name__
                h.update(f"callable:{owner.__name__}.{what}".encode())
                self.module(owner)
                return
            # another object (a law, a parameter set): its class and the
            # values of its attributes
            self._unfrozen(f"the global {name} ({type(v).__name__})")
            cls = type(v)
            h.update(f"{cls.__module__}.{cls.__qualname__}".encode())
            self.module(sys.modules.get(cls.__module__))
            state = getattr(v, "__dict__", None)
            if isinstance(state, dict) and id(v) not in self._seen:
                self._seen.add(id(v))
                for k in sorted(state):
                    self.value(f"{name}.{k}", state[k])

    # -- code ----------------------------------------------------------------
    def _code(self, code):
        h = self.code
        h.update(code.co_code)
        h.update(repr((code.co_names, code.co_varnames, code.co_freevars,
                       code.co_cellvars, code.co_argcount,
                       code.co_kwonlyargcount)).encode())
        for c in code.co_consts:
            if isinstance(c, types.CodeType):
                self._code(c)
            else:
                h.update(_canon(c).encode())

    def function(self, fn, root=False):
        """Walk `fn`: its code, defaults, closure and the globals it reads.

        A function of a library (numpy, this package) reached from a law's
        function is named, not walked: its library's version covers it.  A
        `root` (a law's own function) is walked wherever it lives.
        """
        fn = getattr(fn, "__func__", fn)
        if id(fn) in self._seen:
            return
        self._seen.add(id(fn))
        code = getattr(fn, "__code__", None)
        if code is None:
            self.value("callable", type(fn))
            return
        self.sources.add(code.co_filename)
        module = _module_of(fn)
        if not root and module is not None and \
                not _is_user_module(module) and module.__name__ != "__main__":
            self.module(module)
            self.code.update(f"lib:{module.__name__}.{fn.__qualname__}"
                             .encode())
            return
        self.code.update(f"fn:{fn.__qualname__}".encode())
        self._code(code)
        self.value("defaults", fn.__defaults__)
        self.value("kwdefaults", fn.__kwdefaults__)
        for name, cell in zip(code.co_freevars, fn.__closure__ or ()):
            try:
                self.value(f"<closure {name}>", cell.cell_contents)
            except ValueError:  # an empty cell
                self.value(f"<closure {name}>", "<empty>")
        if module is not None:
            self.module(module)
        for where, v, owner in sorted(_globals_read(code, fn.__globals__),
                                      key=lambda item: item[0]):
            if _is_user_module(owner):
                # a value read from a user module (``helper.FACTOR``) is
                # part of that module's part: a change names the module
                saved, self.code = self.code, self._values_of(owner)
                try:
                    self.value(where, v)
                finally:
                    self.code = saved
            else:
                self.value(where, v)

    def _values_of(self, module):
        path = os.path.realpath(module.__file__)
        return self.module_values.setdefault(path, hashlib.sha256())

    def module(self, module):
        if not isinstance(module, types.ModuleType) or id(module) in self._seen:
            return
        self._seen.add(id(module))
        if _is_user_module(module):
            self._modules += 1
            if self._modules == MAX_MODULES + 1:
                self._unfrozen(f"the law's module imports more than "
                               f"{MAX_MODULES} modules of your own")
            path = os.path.realpath(module.__file__)
            try:
                with open(path, "rb") as fh:
                    self.files[f"file:{path}"] = _sha(fh.read())
            except OSError:
                self.files[f"file:{path}"] = "unreadable"
            # the modules it imports, transitively
            for v in list(vars(module).values()):
                if isinstance(v, types.ModuleType):
                    self.module(v)
                elif isinstance(v, (type, types.FunctionType)):
                    other = sys.modules.get(getattr(v, "__module__", "") or "")
                    if other is not None and other is not module:
                        self.module(other)
            return
        name = getattr(module, "__name__", "") or ""
        top = name.partition(".")[0]
        if top and top not in ("manipctl", "__main__") and \
                top not in sys.stdlib_module_names and \
                top not in ENV_PACKAGES:
            self.libraries[f"module:{top}"] = str(
                getattr(sys.modules.get(top), "__version__", None)
                or _version(top) or "?")


def _law_callables(law):
    """The functions of a law, in a fixed order: the compiled ones (torque,
    rate) first, so that what they read is attributed to them."""
    out = []
    first = ("torque", "rate_function")
    for key in sorted(vars(law), key=lambda k: (k not in first, k)):
        v = vars(law)[key]
        items = v if isinstance(v, (list, tuple)) else [v]
        for item in items:
            if isinstance(item, (types.FunctionType, types.MethodType)) or (
                    callable(item) and hasattr(item, "__code__")):
                out.append((key, item))
    return out


def law_fingerprint(law):
    """The dependency fingerprint of `law` (see the module docstring).

    The one rule of what a law's results depend on: the sweep's resume
    (:mod:`manipctl.grid`), a result's provenance
    (:func:`manipctl.provenance.provenance`) and the fast engine's disk
    cache (which adds what is specific to generated code) all use it.

    Parameters
    ----------
    law : ControlLaw
        The law.

    Returns
    -------
    LawFingerprint
    """
    w = _Walker()
    w.code.update(repr((type(law).__module__, type(law).__qualname__,
                        law.name, tuple(law.gain_names),
                        tuple(getattr(law, "states", ()) or ()),
                        sorted(law.default_gains.items()))).encode())
    for key, fn in _law_callables(law):
        fn = getattr(fn, "__func__", fn)
        module = _module_of(fn)
        if module is not None and module.__name__ != "__main__" and \
                not _is_user_module(module) and \
                key not in ("torque", "rate_function"):
            # a library's function besides the compiled two (a built-in
            # law's check or hint): the package's digest covers its code.
            # A built-in law's torque and rate are walked all the same: the
            # values they read count (numba freezes them), whatever changed
            # them at run time
            continue
        w.root = key
        w.code.update(f"#{key}".encode())
        w.function(fn, root=True)
    w.root = "sys"
    system = getattr(law, "sys", None)
    if system is not None:  # a hand-written python-control system
        w.value("system", repr(system))
        for attr in ("updfcn", "outfcn"):
            fn = getattr(system, attr, None)
            if fn is not None:
                w.function(fn, root=True)
    files = dict(w.files)
    for path, h in w.module_values.items():
        key = f"file:{path}"
        files[key] = _sha(f"{files.get(key)}|{h.hexdigest()}".encode())
    parts = {"code": w.code.hexdigest()[:20]}
    parts.update(sorted(files.items()))
    parts.update(sorted(w.libraries.items()))
    parts.update(environment())
    digest = _sha(repr(sorted(parts.items())).encode())
    return LawFingerprint(digest=digest, parts=parts,
                          not_constant=tuple(w.not_constant),
                          sources=frozenset(w.sources))


def law_record(law):
    """What a result's provenance says of the law that produced it.

    Parameters
    ----------
    law : ControlLaw
        The law.

    Returns
    -------
    dict
        ``{"name", "fingerprint", "parts"}``: the law's name, its
        :func:`law_fingerprint` digest and parts (JSON-ready), as a sweep's
        Dataset records them.
    """
    fp = law_fingerprint(law)
    return {"name": law.name, "fingerprint": fp.digest,
            "parts": dict(fp.parts)}


def describe_changes(old, new):
    """What differs between two fingerprints' parts, in words.

    Parameters
    ----------
    old, new : dict of str to str
        :attr:`LawFingerprint.parts` of each.

    Returns
    -------
    list of str
        E.g. ``['helper.py changed', 'numba 0.60.0 -> 0.61.0']``; empty if
        they are the same.
    """
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if key == "code":
            out.append("the law's code or a global it reads changed")
        elif key.startswith("file:"):
            name = os.path.basename(key[5:])
            out.append(f"{name} changed" if a and b else
                       f"{name} {'is no longer' if a else 'is now'} imported")
        else:
            what = key.partition(":")[2] if ":" in key else key
            out.append(f"{what} {a or '-'} -> {b or '-'}")
    return out

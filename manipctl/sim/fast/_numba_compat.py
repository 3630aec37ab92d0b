"""Every numba internal the fast engine touches, in one place.

numba's public API -- ``njit``, ``register_jitable``, ``overload``,
``intrinsic``, ``structref`` -- covers most of what the engine needs.  What
goes below it lives here, as python-control's does in
:mod:`manipctl._compat`, each item with a test against numba's public
behaviour (``tests/test_numba_compat.py``), and ``pyproject.toml`` pins
numba to the range those tests ran on:

* :func:`unowned` and :func:`readonly`, intrinsics whose code generation
  uses numba's lowering API (``context.make_array``, ``populate_array``,
  ``context.nrt``);
* :data:`PIPELINE`, a compiler pipeline (numba's documented
  ``pipeline_class`` hook, with one pass written on numba's IR) that makes
  ``@`` and ``np.dot`` of a small matrix and a vector in the package's
  compiled code sum in one fixed order (see :func:`small_matmul`).  It is
  used only for code the package compiles (:func:`jit`,
  :func:`register_jitable`): a numba function of the user's, in the same
  process, compiles exactly as it would without manipctl;
* :func:`typing_errors`, :func:`first_line` and :func:`readonly_write`,
  which read numba's errors;
* :func:`cached_on_disk`, which looks into a dispatcher's cache object;
* :func:`law_function_type` and :func:`call_with_function`: numba's
  first-class function types (``types.FunctionType``, public), a
  dispatcher's compiled overloads (``overloads``, ``entry_point``) and its
  argument fingerprints (``numba._dispatcher.compute_fingerprint``), so that
  the integrator, compiled once, takes each law's compiled function as an
  argument.

Without numba (not installed, or ``MANIPCTL_DISABLE_NUMBA`` set)
:data:`HAVE_NUMBA` is False and the plain-Python stand-ins apply.
"""

from __future__ import annotations

import atexit
import operator
import os
import re
import threading

import numpy as np

try:  # pragma: no cover - exercised by the environment
    if os.environ.get("MANIPCTL_DISABLE_NUMBA"):
        raise ImportError("disabled by MANIPCTL_DISABLE_NUMBA")
    import numba
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    numba = None
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "numba", "unowned", "readonly", "small_matmul",
           "small_dot", "SMALL", "PIPELINE", "jit", "register_jitable",
           "typing_errors", "first_line", "readonly_write", "cached_on_disk",
           "law_function_type", "call_with_function", "finish_compiles_at_exit"]

#: Largest matrix-vector product (entries of the matrix) summed by a loop;
#: larger ones go to BLAS as numba does.
SMALL = 64


# -- small matrix-vector products in a fixed order -----------------------------

def small_matmul(a, b):
    """``a @ b``; in the package's compiled code, small products by a loop.

    Why: numba lowers ``D @ v`` to a BLAS ``gemv`` call whose fixed cost
    (about half a microsecond) is many times the arithmetic of the 2 x 2
    matrices a control law multiplies, several times per evaluation; and
    BLAS may sum with fused multiply-adds, so its floats are not the ones
    of the law's scalar form.  A matrix of at most :data:`SMALL` entries
    times a vector (either side) of one float dtype is computed as
    ``out[i] = a[i, 0] b[0] + a[i, 1] b[1] + ...`` from left to right, the
    order numpy's ``@`` of object arrays sums in, which the trace of a law
    (:mod:`._trace`) writes out: a law's own compiled code and its scalar
    form give the same floats bit for bit.  Anything else is
    numba's own ``@``.

    The :data:`PIPELINE` rewrites ``a @ b`` in the package's compiled code
    into a call of this function; as plain Python it is numpy's ``@``.

    Parameters
    ----------
    a, b : ndarray

    Returns
    -------
    ndarray
    """
    return a @ b


def small_dot(a, b):
    """``np.dot(a, b)``; in the package's compiled code as :func:`small_matmul`.

    Parameters
    ----------
    a, b : ndarray

    Returns
    -------
    ndarray
    """
    return np.dot(a, b)


def _mv(a, b):
    m, n = a.shape
    if b.shape[0] != n:
        raise ValueError("incompatible array sizes for np.dot(a, b) "
                         "(matrix * vector)")
    out = np.empty(m, a.dtype)
    for i in range(m):
        acc = a[i, 0] * b[0]
        for j in range(1, n):
            acc += a[i, j] * b[j]
        out[i] = acc
    return out


def _vm(a, b):
    m, n = b.shape
    if a.shape[0] != m:
        raise ValueError("incompatible array sizes for np.dot(a, b) "
                         "(vector * matrix)")
    out = np.empty(n, a.dtype)
    for j in range(n):
        acc = a[0] * b[0, j]
        for i in range(1, m):
            acc += a[i] * b[i, j]
        out[j] = acc
    return out


def _unowned_python(a):
    return a


if HAVE_NUMBA:
    from numba.core import ir, types
    from numba.core.compiler import CompilerBase, DefaultPassBuilder
    from numba.core.compiler_machinery import FunctionPass, register_pass
    from numba.core.ir_utils import (build_definitions, find_callname, guard,
                                     mk_unique_var)
    from numba.core.untyped_passes import InlineInlinables
    from numba.extending import intrinsic, overload
    from numba.extending import register_jitable as _register_jitable

    _register_jitable(_mv)
    _register_jitable(_vm)

    def _loop_form(a, b):
        """``_mv``/``_vm`` for operand types the loop serves, else None."""
        if not (isinstance(a, types.Array) and isinstance(b, types.Array)
                and a.dtype == b.dtype
                and isinstance(a.dtype, (types.Float, types.Complex))):
            return None
        if a.ndim == 2 and b.ndim == 1:
            return "mv"
        if a.ndim == 1 and b.ndim == 2:
            return "vm"
        return None

    @overload(small_matmul)
    def _small_matmul_impl(a, b):
        form = _loop_form(a, b)
        if form == "mv":
            def impl(a, b):
                if a.shape[0] * a.shape[1] > SMALL or a.shape[1] == 0:
                    return a @ b
                return _mv(a, b)
            return impl
        if form == "vm":
            def impl(a, b):
                if b.shape[0] * b.shape[1] > SMALL or b.shape[0] == 0:
                    return a @ b
                return _vm(a, b)
            return impl
        return lambda a, b: a @ b

    @overload(small_dot)
    def _small_dot_impl(a, b):
        form = _loop_form(a, b)
        if form == "mv":
            def impl(a, b):
                if a.shape[0] * a.shape[1] > SMALL or a.shape[1] == 0:
                    return np.dot(a, b)
                return _mv(a, b)
            return impl
        if form == "vm":
            def impl(a, b):
                if b.shape[0] * b.shape[1] > SMALL or b.shape[0] == 0:
                    return np.dot(a, b)
                return _vm(a, b)
            return impl
        return lambda a, b: np.dot(a, b)

    @register_pass(mutates_CFG=False, analysis_only=False)
    class SmallProducts(FunctionPass):
        """Rewrite ``a @ b`` and ``np.dot(a, b)`` into the package's products.

        An untyped pass on numba's IR, after closures and inlinable
        functions are inlined: every ``binop`` with ``operator.matmul`` and
        every two-argument call that resolves to ``numpy.dot`` becomes a
        call of :func:`small_matmul` / :func:`small_dot`, whose typing
        picks the loop or numba's own product.
        """

        _name = "manipctl_small_products"

        def __init__(self):
            FunctionPass.__init__(self)

        def run_pass(self, state):
            func_ir = state.func_ir
            func_ir._definitions = build_definitions(func_ir.blocks)
            changed = False
            for block in func_ir.blocks.values():
                body = []
                for stmt in block.body:
                    value = getattr(stmt, "value", None)
                    target = None
                    if isinstance(stmt, ir.Assign) and \
                            isinstance(value, ir.Expr):
                        if value.op == "binop" and \
                                value.fn is operator.matmul:
                            target = ("small_matmul", small_matmul)
                        elif value.op == "call" and len(value.args) == 2 \
                                and not value.kws and value.vararg is None \
                                and guard(find_callname, func_ir, value) \
                                == ("dot", "numpy"):
                            target = ("small_dot", small_dot)
                    if target is not None:
                        loc = value.loc
                        fn = ir.Var(block.scope, mk_unique_var(
                            f"$manipctl_{target[0]}"), loc)
                        body.append(ir.Assign(ir.Global(target[0], target[1],
                                                        loc), fn, loc))
                        args = (value.lhs, value.rhs) if value.op == "binop" \
                            else tuple(value.args)
                        stmt.value = ir.Expr.call(fn, args, (), loc)
                        changed = True
                    body.append(stmt)
                block.body = body
            if changed:
                func_ir._definitions = build_definitions(func_ir.blocks)
            return changed

    class _Pipeline(CompilerBase):
        """numba's nopython pipeline with :class:`SmallProducts` added."""

        def define_pipelines(self):
            pm = DefaultPassBuilder.define_nopython_pipeline(self.state)
            pm.add_pass_after(SmallProducts, InlineInlinables)
            pm.finalize()
            return [pm]

    PIPELINE = _Pipeline

    @intrinsic
    def unowned(typingctx, arr):
        """`arr` as an array that owns no reference (null meminfo).

        numba counts references of every array it binds to a variable or
        passes on, an atomic increment and decrement on the array's memory
        record each time; in the integrator's inner loop, on a 2-joint arm,
        that cost more than the arithmetic.  An array without a memory
        record skips the counting (a null check).  Only for arrays whose
        owner outlives every use of the result (the arguments of the call
        that makes it, buffers of an enclosing call).
        """
        if not isinstance(arr, types.Array):
            return None

        def codegen(context, builder, signature, args):
            src = context.make_array(arr)(context, builder, value=args[0])
            dst = context.make_array(arr)(context, builder)
            context.populate_array(dst, data=src.data, shape=src.shape,
                                   strides=src.strides, itemsize=src.itemsize,
                                   meminfo=None)
            return dst._getvalue()

        return arr(arr), codegen

    @intrinsic
    def readonly(typingctx, arr):
        """`arr` typed as a read-only array (same data, no copy).

        The law's arguments are passed through it: numba refuses to compile
        a write into a read-only array, so a law that writes into the
        reference, the measurement or its states (which would change the
        saved reference or the solver's state) fails to compile, on every
        path of its code, not only the ones a test run takes.  A type
        change only: the machine code of the law's arithmetic is the same.
        """
        if not isinstance(arr, types.Array):
            return None
        frozen = arr.copy(readonly=True)

        def codegen(context, builder, signature, args):
            # same data model; the result is a new reference to the data
            if context.enable_nrt:
                context.nrt.incref(builder, arr, args[0])
            return args[0]

        return frozen(arr), codegen
else:  # pragma: no cover
    PIPELINE = None
    unowned = _unowned_python
    readonly = _unowned_python


_EXIT_WAIT = threading.Lock()
_exit_wait_registered = False


def _wait_for_compiles():
    # Held from here to the end, so that nothing compiles while the
    # interpreter (and LLVM's static state with it) is torn down.
    from numba.core.compiler_lock import global_compiler_lock
    global_compiler_lock.acquire()


def finish_compiles_at_exit():
    """Make the interpreter's exit wait for a compile in another thread.

    The engine compiles in a daemon worker thread (:mod:`manipctl.sim._bounds`)
    so that Ctrl-C is answered at once.  If the process then exits while
    that thread is inside LLVM (llvmlite's calls release the GIL), LLVM's
    global state is destroyed under it and the process aborts (SIGABRT,
    "existing SCEV has not been properly invalidated") instead of exiting
    with its own status.  Registered once, an exit handler takes numba's
    global compiler lock: the exit waits for the running compile, which
    always ends (a compile is bounded work; a law that never returns runs
    compiled code, which holds no lock), and no compile starts after it.

    Does nothing without numba.
    """
    global _exit_wait_registered
    if not HAVE_NUMBA:
        return
    with _EXIT_WAIT:
        if not _exit_wait_registered:
            atexit.register(_wait_for_compiles)
            _exit_wait_registered = True


def jit(cache=True, parallel=False, nogil=False, inline=False):
    """``numba.njit`` with the engine's options and :data:`PIPELINE`.

    The identity without numba.

    Parameters
    ----------
    cache : bool
        Cache the compiled code on disk.
    parallel : bool
        Compile ``prange`` loops to threads.
    nogil : bool
        Release the GIL.
    inline : bool
        Inline at numba IR level.

    Returns
    -------
    callable
        A decorator.
    """
    def deco(fn):
        if not HAVE_NUMBA:
            return fn
        finish_compiles_at_exit()
        return numba.njit(cache=cache, parallel=parallel, nogil=nogil,
                          error_model="numpy", pipeline_class=PIPELINE,
                          inline="always" if inline else "never")(fn)
    return deco


def register_jitable(fn, **options):
    """Let the package's compiled code call the plain function `fn`.

    ``numba.extending.register_jitable`` with :data:`PIPELINE`, so that a
    helper's products sum as the law's own do.  The function itself is
    unchanged (numba registers an overload of it).

    Parameters
    ----------
    fn : function
    **options
        numba options (e.g. ``inline='never'``).

    Returns
    -------
    function
        `fn`.
    """
    if HAVE_NUMBA:
        _register_jitable(pipeline_class=PIPELINE, **options)(fn)
    return fn


# -- numba's errors --------------------------------------------------------------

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


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
#: Lines of numba's error text that say where, not what.
_NOISE = ("Failed in ", "During:", "File ", "Enable logging", "This error",
          "- Resolution failure", "There are ", "Rewrite ", "No match",
          "raised from", "<source", "^")


def first_line(exc):
    """The most telling line of a numba error message.

    numba's messages open with the pipeline stage and end with the source
    location; the line between them says what failed (``Unknown attribute
    'foo' of type array(float64, 1d, C)``, ``No implementation of function
    ...``).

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


#: numba's typing error of a call whose first argument is a read-only array
#: (``>>> setitem(readonly array(float64, 1d, C), ...)``).
_READONLY_CALL = re.compile(r">>> ([\w.]+)\(readonly array")


def readonly_write(exc):
    """The operation a numba typing error found no read-only form of, or None.

    A write into an array typed by :func:`readonly` fails to type: numba
    finds no ``setitem`` (``fill``, ``sort``, ...) taking a read-only array,
    and names the call in its message.

    Parameters
    ----------
    exc : BaseException
        The error.

    Returns
    -------
    str or None
        E.g. ``'setitem'``; None for any other error.
    """
    found = _READONLY_CALL.search(str(exc))
    return found[1] if found else None


# -- numba's disk cache ----------------------------------------------------------

def cached_on_disk(dispatcher):
    """Whether numba has machine code of `dispatcher` on disk (best guess).

    Reads the path of the dispatcher's cache index (``_cache._cache_file.
    _index_path``); False when numba keeps no such thing (compiled in
    memory, or a numba that names it otherwise).

    Parameters
    ----------
    dispatcher : numba dispatcher

    Returns
    -------
    bool
    """
    cache = getattr(dispatcher, "_cache", None)
    index = getattr(getattr(cache, "_cache_file", None), "_index_path", None)
    return bool(index) and os.path.exists(index)


# -- the law as a first-class function of the compiled-once integrator ---------

def law_function_type(model):
    """The numba type of a law's compiled evaluation on arms of type `model`.

    ``F(t, qd, dqd, ddqd, q, dq, xc, P, model, tau, rt, with_rate) -> int``
    (a float, seven 1-D float arrays, the arm, two output arrays, a bool):
    what the integrator calls, through a pointer, for every law (see
    ``_template.py``); None without numba.
    """
    if not HAVE_NUMBA:
        return None
    from numba.core import types
    a = types.Array(types.float64, 1, "C")
    return types.FunctionType(types.int64(
        types.float64, a, a, a, a, a, a, a, model, a, a, types.boolean))


def call_with_function(dispatcher, ftype, fn, args):
    """``dispatcher(fn, *args)``, `fn` passed as a first-class function.

    Called directly, numba would type the dispatcher `fn` as that very
    function and compile `dispatcher` again for every `fn`.  Here
    `dispatcher` is compiled (or loaded from its disk cache) once for the
    function type `ftype`, and that overload is called with `fn` (compiled
    for ``ftype``'s signature first, its own disk cache applying): numba
    passes `fn`'s machine-code address, and the calls go through it.
    """
    if not HAVE_NUMBA:
        return dispatcher(fn, *args)
    fsig = ftype.signature.args
    if fsig not in fn.overloads:
        fn.compile(fsig)
    # the overload found by the arguments' fingerprints (numba's own, as
    # its dispatcher computes them: a few microseconds, where typing the
    # twenty arguments of a run in Python took 0.2 ms, a third of a run)
    key = (dispatcher, ftype, *map(_fingerprint, args))
    entry = _ENTRIES.get(key)
    if entry is None:
        sig = (ftype, *map(numba.typeof, args))
        if sig not in dispatcher.overloads:
            dispatcher.compile(sig)
        entry = _ENTRIES[key] = dispatcher.overloads[sig].entry_point
    return entry(fn, *args)


_ENTRIES = {}


def _fingerprint(value):
    try:
        return _compute_fingerprint(value)
    except (TypeError, ValueError, NotImplementedError):
        return numba.typeof(value)


if HAVE_NUMBA:
    from numba._dispatcher import compute_fingerprint as _compute_fingerprint

"""Every numba internal the fast engine touches, in one place.

As python-control's are in :mod:`manipctl._compat`: each item is tested
against numba's public behaviour (``tests/test_numba_compat.py``), and
``pyproject.toml`` pins numba to the range those tests ran on.

* :func:`unowned` and :func:`readonly`: intrinsics on numba's lowering API
  (``context.make_array``, ``populate_array``, ``context.nrt``);
* :data:`PIPELINE` (numba's ``pipeline_class`` hook, one pass on its IR):
  ``@`` and ``np.dot`` of a small matrix and a vector sum in one fixed
  order (:func:`small_matmul`) in the code the package compiles
  (:func:`jit`, :func:`register_jitable`) and only there: a user's numba
  function in the same process compiles as it would without manipctl;
* :func:`typing_errors`, :func:`first_line` and :func:`readonly_write` read
  numba's errors, :func:`cached_on_disk` a dispatcher's cache object;
  :func:`finish_compiles_at_exit` takes numba's global compiler lock;
* :func:`law_function_type` and :func:`call_with_function`: first-class
  function types (public), a dispatcher's ``overloads`` and their
  ``entry_point``, ``numba._dispatcher.compute_fingerprint``: the
  integrator, compiled once, takes each law's compiled function.

Without numba (not installed, or ``MANIPCTL_DISABLE_NUMBA`` set)
:data:`HAVE_NUMBA` is False and the plain-Python stand-ins apply.
"""

from __future__ import annotations

import atexit
import functools
import operator
import os
import re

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

#: Largest matrix (in entries) of a matrix-vector product summed by a loop;
#: larger ones go to BLAS as numba does.
SMALL = 64


# -- small matrix-vector products in a fixed order -----------------------------

def small_matmul(a, b):
    """``a @ b``; in the package's compiled code, small products by a loop.

    :data:`PIPELINE` rewrites ``a @ b`` into this call: a matrix of at most
    :data:`SMALL` entries times a vector (either side), of one float dtype,
    is summed ``a[i, 0] b[0] + a[i, 1] b[1] + ...``, the order of the law's
    scalar form (:mod:`._trace`), with no BLAS call (its fixed cost, its
    fused multiply-adds: see ``docs/guide/speed.md``); anything else is
    numba's own ``@``.
    """
    return a @ b


def small_dot(a, b):
    """``np.dot(a, b)``; compiled by the package, as :func:`small_matmul`."""
    return np.dot(a, b)


def _mv(a, b):
    # matrix @ vector, each entry summed from left to right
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
    # vector @ matrix, written out: as _mv(b.T, a) a 2 x 2 product took 110
    # ns instead of 80 (the transposed view's reference count and strides)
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


def _by_loop(rows, inner):
    # whether a product with a rows x inner matrix is summed by _mv or _vm
    return rows * inner <= SMALL and inner > 0


def _same(a):
    return a


if HAVE_NUMBA:
    from numba._dispatcher import compute_fingerprint as _compute_fingerprint
    from numba.core import errors, ir, types
    from numba.core.compiler import CompilerBase, DefaultPassBuilder
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.compiler_machinery import FunctionPass, register_pass
    from numba.core.ir_utils import (build_definitions, find_callname, guard,
                                     mk_unique_var)
    from numba.core.untyped_passes import InlineInlinables
    from numba.extending import intrinsic, overload
    from numba.extending import register_jitable as _register_jitable

    for _fn in (_mv, _vm, _by_loop):
        _register_jitable(_fn)

    def _overload_small(fn, op):
        # fn(a, b) compiled: the loop for a small float matrix and vector,
        # numba's own op for anything else
        @overload(fn)
        def _typer(a, b):
            if isinstance(a, types.Array) and isinstance(b, types.Array) \
                    and a.dtype == b.dtype \
                    and isinstance(a.dtype, (types.Float, types.Complex)):
                if (a.ndim, b.ndim) == (2, 1):
                    return lambda a, b: _mv(a, b) if _by_loop(
                        a.shape[0], a.shape[1]) else op(a, b)
                if (a.ndim, b.ndim) == (1, 2):
                    return lambda a, b: _vm(a, b) if _by_loop(
                        b.shape[1], b.shape[0]) else op(a, b)
            return lambda a, b: op(a, b)

    _overload_small(small_matmul, operator.matmul)
    _overload_small(small_dot, np.dot)

    def _stand_in(func_ir, stmt):
        # (small_matmul, (a, b)) if `stmt` assigns a @ b, (small_dot, (a, b))
        # if np.dot(a, b), else None
        value = getattr(stmt, "value", None)
        if not (isinstance(stmt, ir.Assign) and isinstance(value, ir.Expr)):
            return None
        if value.op == "binop" and value.fn is operator.matmul:
            return small_matmul, (value.lhs, value.rhs)
        if value.op == "call" and len(value.args) == 2 and not value.kws \
                and value.vararg is None \
                and guard(find_callname, func_ir, value) == ("dot", "numpy"):
            return small_dot, tuple(value.args)
        return None

    @register_pass(mutates_CFG=False, analysis_only=False)
    class SmallProducts(FunctionPass):
        """Rewrite ``a @ b`` and ``np.dot(a, b)`` into the package's products.

        An untyped pass on numba's IR, after closures and inlinable functions
        are inlined: each becomes a call of :func:`small_matmul` /
        :func:`small_dot`, whose typing picks the loop or numba's product.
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
                    found = _stand_in(func_ir, stmt)
                    if found:
                        (fn, args), loc = found, stmt.value.loc
                        var = ir.Var(block.scope, mk_unique_var(
                            f"$manipctl_{fn.__name__}"), loc)
                        body.append(ir.Assign(ir.Global(fn.__name__, fn, loc),
                                              var, loc))
                        stmt.value = ir.Expr.call(var, args, (), loc)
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
        passes on, an atomic increment and decrement on its memory record
        each time: in the integrator's inner loop, on a 2-joint arm, more
        than the arithmetic.  An array without a memory record skips the
        count.  Only for arrays whose owner outlives every use of the
        result (the arguments of the call, buffers of an enclosing call).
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

        The law's arguments pass through it: a law that writes into the
        reference, the measurement or its states fails to compile, on every
        path of its code.  A type change only: the law's machine code is the
        same.
        """
        if not isinstance(arr, types.Array):
            return None

        def codegen(context, builder, signature, args):
            # same data model; the result is a new reference to the data
            if context.enable_nrt:
                context.nrt.incref(builder, arr, args[0])
            return args[0]

        return arr.copy(readonly=True)(arr), codegen
else:  # pragma: no cover
    PIPELINE = None
    unowned = readonly = _same


def _wait_for_compiles():
    # Held from here to the end, so that nothing compiles while the
    # interpreter (and LLVM's static state with it) is torn down.
    global_compiler_lock.acquire()


@functools.cache
def finish_compiles_at_exit():
    """Make the interpreter's exit wait for a compile in another thread.

    The engine compiles in a daemon thread (:mod:`manipctl.sim._bounds`), so
    that Ctrl-C is answered at once; an exit while it is inside LLVM
    (llvmlite releases the GIL) destroyed LLVM's state under it: SIGABRT
    ("existing SCEV has not been properly invalidated"), not the exit
    status.  An exit handler (registered once; twice in a race is harmless,
    the lock is reentrant) takes numba's global compiler lock: the exit
    waits for the running compile, bounded work (a law that never returns
    runs compiled code, holding no lock), and no compile starts after it.
    """
    if HAVE_NUMBA:
        atexit.register(_wait_for_compiles)


def jit(cache=True, parallel=False, nogil=False, inline=False):
    """``numba.njit`` with the engine's options and :data:`PIPELINE`.

    Parameters
    ----------
    cache, parallel, nogil : bool
        Cache the machine code on disk; ``prange`` loops on threads; release
        the GIL.
    inline : bool
        Inline at numba IR level.

    Returns
    -------
    callable
        A decorator (the identity without numba).
    """
    if not HAVE_NUMBA:
        return _same
    finish_compiles_at_exit()
    return numba.njit(cache=cache, parallel=parallel, nogil=nogil,
                      error_model="numpy", pipeline_class=PIPELINE,
                      inline="always" if inline else "never")


def register_jitable(fn, **options):
    """Let the package's compiled code call the plain function `fn`.

    ``numba.extending.register_jitable`` with :data:`PIPELINE`: a helper's
    products sum as the law's own do.  `fn` itself is unchanged.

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


# -- numba's errors and disk cache ---------------------------------------------

def typing_errors():
    """The exception classes meaning "numba cannot compile this code" (tuple)."""
    return (errors.NumbaError,) if HAVE_NUMBA else ()


_ANSI = re.compile(r"\x1b\[[0-9;]*m")
#: Lines of numba's error text that say where, not what.
_NOISE = ("Failed in ", "During:", "File ", "Enable logging", "This error",
          "- Resolution failure", "There are ", "Rewrite ", "No match",
          "raised from", "<source", "^", ">>>")


def first_line(exc):
    """The most telling line of a numba error message.

    numba's messages open with the pipeline stage and end with the source
    location; the line between them says what failed (``Unknown attribute
    'foo' of type array(float64, 1d, C)``, ``No implementation of function
    ...``).
    """
    for line in _ANSI.sub("", str(exc)).splitlines():
        s = line.strip()
        if s and not s.startswith(_NOISE):
            return s.rstrip(".:")
    return type(exc).__name__


#: numba's typing error of a call whose first argument is a read-only array
#: (``>>> setitem(readonly array(float64, 1d, C), ...)``).
_READONLY_CALL = re.compile(r">>> ([\w.]+)\(readonly array")


def readonly_write(exc):
    """The operation a numba typing error found no read-only form of, or None.

    A write into an array typed by :func:`readonly` fails to type: numba
    finds no ``setitem`` (``fill``, ``sort``, ...) taking a read-only array,
    and names the call (e.g. ``'setitem'``) in its message.
    """
    found = _READONLY_CALL.search(str(exc))
    return found[1] if found else None


def cached_on_disk(dispatcher):
    """Whether numba has machine code of `dispatcher` on disk (best guess).

    Reads the path of the dispatcher's cache index (``_cache._cache_file.
    _index_path``); False when numba keeps no such thing (compiled in
    memory, or a numba that names it otherwise).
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
    a = types.Array(types.float64, 1, "C")
    return types.FunctionType(types.int64(
        types.float64, a, a, a, a, a, a, a, model, a, a, types.boolean))


_ENTRIES = {}


def call_with_function(dispatcher, ftype, fn, args):
    """``dispatcher(fn, *args)``, `fn` passed as a first-class function.

    Called directly, numba would compile `dispatcher` again for every `fn`
    (typed as that very function).  Here `dispatcher` is compiled (or
    loaded from its disk cache) once for the function type `ftype`, and
    called with `fn` compiled for ``ftype``'s signature: numba passes its
    machine-code address.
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


def _fingerprint(value):
    try:
        return _compute_fingerprint(value)
    except (TypeError, ValueError, NotImplementedError):
        return numba.typeof(value)

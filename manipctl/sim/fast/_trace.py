"""Trace a control law into scalar code for the fast engine (joint vectors unrolled).

Why: in compiled code every numpy temporary of a law is a heap block with
an atomically counted reference.  On the 2-link arm a law's vectors have two
entries, and the allocation, the counting and the freeing cost several times
the arithmetic (law (b) spent about 40 % of its run on them).  A tuple of
floats lives in registers.  So for an arm whose number of joints is known
when the engine generates the law's module, the law's torque and rate
functions are *traced* into straight-line code on scalars that returns a
tuple.

How: the law is run once in plain Python on traced values.  Its array
arguments are numpy object arrays whose entries are :class:`Value` objects
(``q[0]``, ``q[1]``, ...), its gains and ``t`` are values too, and every
arithmetic operation on a value appends one line (``_v0_3 = _v0_1 *
q[0]``) to the trace.  numpy does the unrolling (element-wise operations,
``@`` of small matrices in :func:`._numba_compat.small_matmul`'s order,
``np.sum`` from zero as numba sums), Python the inlining of helpers and of
the arm's method bodies and kernels (the same functions the compiled arm
calls: one source of the dynamics) and the unrolling of loops.  The
functions run with their globals rebound: ``np`` makes object arrays,
``math`` records its calls.  A traced value used as a condition (``if``,
``and``, ``max``) forks the trace: the law is run again for each answer and
the paths are joined as ``if``/``else``, so the generated code branches
where the law does.

Anything the trace cannot follow (``float()`` of a traced value, a
function numpy cannot apply to objects, too many paths or lines) raises
:class:`Unsupported` with the reason, and the engine compiles the law's own
code: slower, never wrong.  Each trace is checked against the law in plain
Python at random arguments (:func:`check`) before it is used, and the test
suite compares the compiled forms of every registered law bit for bit.
"""

from __future__ import annotations

import math
import sys
import threading
import types

import numpy as np

__all__ = ["Unsupported", "ScalarLaw", "trace", "check"]

#: Bounds on the work of one trace (every path of the torque and the rate).
MAX_PATHS = 32
MAX_OPS = 20000
MAX_LINES = 200000

#: Relative tolerance of :func:`check` (plain numpy may round a function or
#: sum a BLAS product an ulp apart from the scalar code; compiled, the two
#: forms agree bit for bit).
CHECK_RTOL = 1e-13

_OPERATORS = {"add": "+", "subtract": "-", "multiply": "*",
              "true_divide": "/", "divide": "/", "floor_divide": "//",
              "remainder": "%", "power": "**", "less": "<",
              "less_equal": "<=", "greater": ">", "greater_equal": ">=",
              "equal": "==", "not_equal": "!="}


class Unsupported(Exception):
    """What the trace cannot follow, in one line."""


def _is_number(x):
    return isinstance(x, (Value, bool, int, float, np.bool_, np.integer,
                          np.floating))


def _text(x):
    """The code of a value or a constant."""
    if isinstance(x, Value):
        return x.x
    if isinstance(x, (bool, np.bool_)):
        return repr(bool(x))
    if isinstance(x, (int, np.integer)):
        x = int(x)
        text = repr(x)
    elif isinstance(x, (float, np.floating)):
        x = float(x)
        text = repr(x) if math.isfinite(x) else (
            "np.nan" if math.isnan(x) else ("np.inf" if x > 0 else "-np.inf"))
    else:
        raise Unsupported(f"a {type(x).__name__} in arithmetic with the state")
    # a sign binds less than **: -1.0 ** x is -(1.0 ** x)
    return f"({text})" if text.startswith("-") else text


class _Trace:
    """One run of the law: its lines and the answers it took at conditions."""

    def __init__(self, prefix, arms, budget):
        self.prefix = prefix
        self.taken = []
        self.events = []
        self.pending = []
        self.arms = arms
        self.budget = budget
        self.count = 0

    def emit(self, expr):
        if self.budget.ops <= 0:
            raise Unsupported(f"the traced law makes more than {MAX_OPS} "
                              "operations")
        self.budget.ops -= 1
        arm = self.arms.setdefault(tuple(self.taken), len(self.arms))
        name = f"_v{arm}_{self.count}"
        self.count += 1
        self.events.append(("op", name, expr))
        return Value(name)

    def decide(self, cond):
        i = len(self.taken)
        if i >= MAX_PATHS:  # each condition on the path doubles the paths
            raise Unsupported(f"the law has more than {MAX_PATHS} paths "
                              "through its conditions")
        if i < len(self.prefix):
            choice = self.prefix[i]
        else:
            choice = True
            self.pending.append(self.taken + [False])
        self.taken.append(choice)
        self.events.append(("if", cond.x, choice))
        return choice


#: The trace being run, per thread (two threads may trace two laws at once).
_CURRENT = threading.local()


def _emit(expr):
    return _CURRENT.trace.emit(expr)


def _binary(sym):
    # NotImplemented for an array: numpy then applies the operator entry by
    # entry (through Value.__array_ufunc__)
    def op(a, b):
        if not _is_number(b):
            return NotImplemented
        return _emit(f"{_text(a)} {sym} {_text(b)}")

    def rop(a, b):
        if not _is_number(b):
            return NotImplemented
        return _emit(f"{_text(b)} {sym} {_text(a)}")
    return op, rop


def _ufunc(name, args):
    if name in _OPERATORS and len(args) == 2:
        return _emit(f"{_text(args[0])} {_OPERATORS[name]} {_text(args[1])}")
    if name == "negative":
        return _emit(f"-{_text(args[0])}")
    if name == "absolute":
        return _emit(f"abs({_text(args[0])})")
    return _emit(f"np.{name}({', '.join(_text(a) for a in args)})")


class Value:
    """A number of the traced law: the code that computes it.

    Arithmetic, comparisons and numpy's functions on a value record a line
    and give a new value; ``bool()`` of one forks the trace; ``float()``,
    ``int()`` and indexing with one cannot be followed (:class:`Unsupported`).
    """

    __slots__ = ("x",)
    __hash__ = None

    def __init__(self, x):
        self.x = x

    __add__, __radd__ = _binary("+")
    __sub__, __rsub__ = _binary("-")
    __mul__, __rmul__ = _binary("*")
    __truediv__, __rtruediv__ = _binary("/")
    __floordiv__, __rfloordiv__ = _binary("//")
    __mod__, __rmod__ = _binary("%")
    __pow__, __rpow__ = _binary("**")
    __lt__ = _binary("<")[0]
    __le__ = _binary("<=")[0]
    __gt__ = _binary(">")[0]
    __ge__ = _binary(">=")[0]
    __eq__ = _binary("==")[0]
    __ne__ = _binary("!=")[0]

    def __neg__(self):
        return _emit(f"-{self.x}")

    def __pos__(self):
        return self

    def __abs__(self):
        return _emit(f"abs({self.x})")

    def __bool__(self):
        return _CURRENT.trace.decide(self)

    def _refuse(self, *args):
        raise Unsupported("float(), int() or an index of a value that "
                          "depends on the state")

    def _no_text(self, *args):
        raise Unsupported("str() or format() of a value that depends on the "
                          "state")

    __float__ = __int__ = __index__ = __complex__ = _refuse
    __str__ = __format__ = _no_text

    def __repr__(self):
        return f"<traced {self.x}>"

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if any(isinstance(a, np.ndarray) for a in inputs):
            # with an array: numpy's object loop, entry by entry
            return getattr(ufunc, method)(*map(_boxed, inputs), **kwargs)
        if method != "__call__" or kwargs:
            return NotImplemented
        return _ufunc(ufunc.__name__, inputs)

    def __getattr__(self, name):
        # numpy applies a ufunc to an object array through the entries'
        # method of that name (np.sin: x.sin())
        if not name.startswith("_") and isinstance(getattr(np, name, None),
                                                   np.ufunc):
            return lambda *others: _ufunc(name, (self,) + others)
        raise AttributeError(name)


def _boxed(x):
    """`x`, a value as a 0-d object array (numpy's loops then take it)."""
    if not isinstance(x, Value):
        return x
    box = np.empty((), dtype=object)
    box[()] = x
    return box


def _float_like(dtype):
    return dtype is None or dtype is float or (
        not isinstance(dtype, str) and np.dtype(dtype).kind == "f")


def _made(make, fill=False):
    """A numpy constructor whose array holds traced values (object entries)."""
    def traced(*args, dtype=None, **kwargs):
        if _float_like(dtype):
            if fill:
                return make(*args, dtype=object, **kwargs)
            dtype = float
        return make(*args, dtype=dtype, **kwargs).astype(object)
    return traced


def _arrays(make):
    """``np.array`` or ``np.asarray`` giving object arrays."""
    def traced(obj, dtype=None, **kwargs):
        if not _float_like(dtype):
            return make(obj, dtype=dtype, **kwargs).astype(object)
        kwargs.pop("copy", None)
        return make(obj, dtype=object, **kwargs)
    return traced


def _sum(a, axis=None, **kwargs):
    a = np.asarray(a)
    if a.dtype != object or axis is not None or kwargs:
        return np.sum(a, axis=axis, **kwargs)
    total = 0.0  # numba's np.sum: from zero, in order
    for x in a.ravel():
        total = total + x
    return total


def _traced(x):
    return isinstance(x, Value) or (isinstance(x, np.ndarray)
                                    and x.dtype == object)


class _Ufunc:
    """A numpy ufunc in traced code: one line per entry, no fork.

    ``np.maximum(a, b)`` of traced values is the line ``np.maximum(a, b)``
    (numba's own scalar function, NaN as the law's compiled code has it),
    not numpy's comparisons of objects, which would fork the trace.
    """

    def __init__(self, ufunc):
        self.ufunc = ufunc
        self.entry = np.frompyfunc(self._one, ufunc.nin, 1)

    def _one(self, *args):
        if any(isinstance(a, Value) for a in args):
            return _ufunc(self.ufunc.__name__, args)
        return self.ufunc(*args)

    def __call__(self, *args, **kwargs):
        if kwargs or not any(map(_traced, args)):
            return self.ufunc(*args, **kwargs)
        if not any(isinstance(a, np.ndarray) for a in args):
            return self._one(*args)
        return self.entry(*args)

    def __getattr__(self, name):  # .reduce, .outer, ...: numpy's own
        return getattr(self.ufunc, name)


def _select(c, x, y):
    if not isinstance(c, Value):
        return x if c else y
    return _emit(f"{_text(x)} if {c.x} else {_text(y)}")


_SELECT = np.frompyfunc(_select, 3, 1)


def _where(cond, *xy):
    if len(xy) == 2 and any(map(_traced, (cond,) + xy)):
        return _SELECT(cond, *xy)  # a select per entry, no fork
    return np.where(cond, *xy)


class _Numpy(types.ModuleType):
    """numpy for a traced function: the arrays it makes hold traced values."""

    def __getattr__(self, name):
        real = getattr(np, name)
        if isinstance(real, np.ufunc):
            real = _Ufunc(real)
            setattr(self, name, real)
        return real


class _Math(types.ModuleType):
    """math for a traced function: a call on a traced value is recorded."""

    def __getattr__(self, name):
        real = getattr(math, name)
        if not callable(real):
            return real

        def call(*args):
            if any(isinstance(a, Value) for a in args):
                return _emit(f"math.{name}("
                             f"{', '.join(_text(a) for a in args)})")
            return real(*args)
        return call


_NP = _Numpy("numpy")
for _name in ("zeros", "ones", "zeros_like", "ones_like"):
    setattr(_NP, _name, _made(getattr(np, _name)))
_NP.full = _made(np.full, fill=True)
_NP.full_like = _made(np.full_like, fill=True)
_NP.empty = _made(np.zeros)  # an uninitialised entry is the law's own bug
_NP.empty_like = _made(np.zeros_like)
_NP.array = _arrays(np.array)
_NP.asarray = _arrays(np.asarray)
_NP.sum = _sum
_NP.where = _where
_NP.clip = lambda a, lo, hi, **kw: _NP.minimum(_NP.maximum(a, lo), hi) \
    if not kw and any(map(_traced, (a, lo, hi))) else np.clip(a, lo, hi, **kw)
#: What a traced function sees instead of a global (by identity).
_REPLACE = {id(np): _NP, id(math): _Math("math")}
_REPLACE.update({id(getattr(np, name)): getattr(_NP, name)
                 for name in ("zeros", "ones", "empty", "full", "array",
                              "asarray", "sum", "zeros_like", "ones_like",
                              "empty_like", "full_like", "where", "clip")})


def _builtin(fn):
    """``max``/``min`` of two numbers in traced code: one line, no fork."""
    def traced(*args, **kwargs):
        if len(args) == 2 and not kwargs and any(isinstance(a, Value)
                                                 for a in args):
            return _emit(f"{fn.__name__}({_text(args[0])}, {_text(args[1])})")
        return fn(*args, **kwargs)
    return traced


_BUILTINS = {"max": _builtin(max), "min": _builtin(min)}


def _rebound(obj, memo):
    """`obj` as traced code sees it: functions and modules rebound."""
    new = _REPLACE.get(id(obj))
    if new is not None:
        return new
    if isinstance(obj, types.ModuleType):
        return _ModuleView(obj, memo)
    if not isinstance(obj, types.FunctionType):
        return obj
    new = memo.get(obj)
    if new is None:
        cells = None
        if obj.__closure__ is not None:
            cells = tuple(types.CellType(_rebound(c.cell_contents, memo))
                          if _full(c) else c for c in obj.__closure__)
        new = types.FunctionType(obj.__code__, _Globals(obj.__globals__, memo),
                                 obj.__name__, obj.__defaults__, cells)
        new.__kwdefaults__ = obj.__kwdefaults__
        memo[obj] = new
    return new


def _full(cell):
    try:
        cell.cell_contents
    except ValueError:  # a closure variable not assigned yet
        return False
    return True


class _Globals(dict):
    """A function's globals, each looked up rebound (on first use)."""

    def __init__(self, real, memo):
        super().__init__(__builtins__=real.get("__builtins__", __builtins__))
        self.real = real
        self.memo = memo

    def __missing__(self, name):
        if name not in self.real and name in _BUILTINS:
            return _BUILTINS[name]
        value = self[name] = _rebound(self.real[name], self.memo)
        return value


class _ModuleView:
    """A module seen from traced code: its functions rebound too."""

    def __init__(self, module, memo):
        self._module = module
        self._memo = memo

    def __getattr__(self, name):
        return _rebound(getattr(self._module, name), self._memo)


class _Arm:
    """The controller's model seen from traced code (its constants traced)."""

    def __init__(self, n, n_constants, methods, memo):
        self.n = n
        self.k = tuple(Value(f"arm.k[{i}]") for i in range(n_constants))
        for name, fn in methods.items():
            setattr(self, name, types.MethodType(_rebound(fn, memo), self))


class _Budget:
    def __init__(self):
        self.ops = MAX_OPS
        self.lines = MAX_LINES


def _line_budget(budget, own):
    """A trace function counting the lines run outside this module."""
    def local(frame, event, arg):
        if event == "line":
            budget.lines -= 1
            if budget.lines < 0:
                raise Unsupported(f"the traced law runs more than "
                                  f"{MAX_LINES} lines")
        return local

    def call(frame, event, arg):
        return None if frame.f_code.co_filename == own else local
    return call


def _vector(n, name):
    a = np.array([Value(f"{name}[{j}]") for j in range(n)] or [],
                 dtype=object)
    a.setflags(write=False)  # the law contract: the arguments are read-only
    return a


def _result(out, expect, what):
    if isinstance(out, Value) or np.ndim(out) != 1 or len(out) != expect:
        raise Unsupported(f"{what} does not return a vector of {expect} "
                          "entries")
    entries = []
    for x in out:
        if isinstance(x, np.ndarray) and x.ndim == 0:
            x = x.item()
        entries.append(f"float({_text(x)})")
    return entries


def _paths(fn, args_of, expect, what, budget):
    """Every path of `fn`: ``[(events, returned entries)]``."""
    arms = {}
    todo = [[]]
    paths = []
    own = __file__
    while todo:
        if len(paths) >= MAX_PATHS:
            raise Unsupported(f"the law has more than {MAX_PATHS} paths "
                              "through its conditions")
        tr = _Trace(todo.pop(), arms, budget)
        _CURRENT.trace = tr
        previous = sys.gettrace()
        sys.settrace(_line_budget(budget, own))
        try:
            out = fn(*args_of())
            entries = _result(out, expect, what)
        finally:
            sys.settrace(previous)
            _CURRENT.trace = None
        paths.append((tr.events, entries))
        todo.extend(reversed(tr.pending))
    return paths


def _code(paths, depth, indent, lines):
    """The lines of `paths` (which share their first `depth` events)."""
    events = paths[0][0]

    def shared(i, kind):
        # replayed with the same answers, a law must run the same lines
        here = events[i][:2]
        if any(len(p) <= i or p[i][0] != kind or p[i][:2] != here
               for p, _ in paths):
            raise Unsupported("the law does not run the same way twice")

    while depth < len(events) and events[depth][0] == "op":
        shared(depth, "op")
        _, name, expr = events[depth]
        lines.append(f"{indent}{name} = {expr}")
        depth += 1
    if depth == len(events):
        if len(paths) != 1:
            raise Unsupported("the law does not run the same way twice")
        lines.append(f"{indent}return ({', '.join(paths[0][1])},)")
        return
    shared(depth, "if")
    lines.append(f"{indent}if {events[depth][1]}:")
    _code([p for p in paths if p[0][depth][2]], depth + 1, indent + "    ",
          lines)
    lines.append(f"{indent}else:")
    _code([p for p in paths if not p[0][depth][2]], depth + 1,
          indent + "    ", lines)


class ScalarLaw:
    """The traced law: the source of its scalar functions.

    Attributes
    ----------
    source : str
        Python source defining ``_scalar_torque`` and, with a rate,
        ``_scalar_rate`` (arguments ``t, q, dq, qd, dqd, ddqd, xc, k, arm``;
        each returns a tuple of floats).
    n, nx : int
        Joints and controller states it was traced for.
    names : list of str
        The generated functions.
    has_rate : bool
        Whether the law has a rate function.
    """

    def __init__(self, source, n, nx):
        self.source = source
        self.n = n
        self.nx = nx
        self.names = [line[4:line.index("(")] for line in source.splitlines()
                      if line.startswith("def ")]
        self.has_rate = "_scalar_rate" in self.names

    def namespace(self):
        """Execute the source in plain Python: ``{'_scalar_torque': ...}``."""
        ns = {"np": np, "math": math}
        exec(compile(self.source, "<manipctl scalar law>", "exec"), ns)  # noqa: S102
        return ns


def trace(law, n, methods, n_constants, nx=None):
    """The scalar form of `law` for an arm of `n` joints, or :class:`Unsupported`.

    Parameters
    ----------
    law : ControlLaw
        The law.
    n : int
        Number of joints, fixed for the generated code.
    methods : dict
        ``{name: function}``: the controller's arm model as plain Python
        method bodies (``self`` first; ``self.k`` its constants, ``self.n``
        its joints), as the compiled arm runs them.
    n_constants : int
        How many constants ``arm.k`` holds.
    nx : int, optional
        Controller states (default ``law.n_states(n)``).

    Returns
    -------
    ScalarLaw

    Raises
    ------
    Unsupported
        What the trace cannot follow, in one line.
    """
    nx = law.n_states(n) if nx is None else nx
    gains = type(law.gains_tuple(law.default_gains))
    budget = _Budget()
    functions = []
    for fn, name, expect in ((law.torque, "_scalar_torque", n),
                             (law.rate_function, "_scalar_rate", nx)):
        if fn is None:
            continue
        memo = {}
        traced = _rebound(fn, memo)
        arm = _Arm(n, n_constants, methods, memo)

        def args_of():
            return (Value("t"), *(_vector(n, v) for v in
                                  ("q", "dq", "qd", "dqd", "ddqd")),
                    _vector(nx, "xc"),
                    gains(*(Value(f"k.{f}") for f in gains._fields)), arm)
        try:
            paths = _paths(traced, args_of, expect, fn.__name__, budget)
        except Unsupported:
            raise
        except Exception as exc:  # noqa: BLE001 - anything: the law's own code
            text = str(exc).splitlines()[0][:200] if str(exc) else ""
            raise Unsupported(f"{type(exc).__name__} while tracing "
                              f"{fn.__name__}: {text}") from None
        lines = [f"def {name}(t, q, dq, qd, dqd, ddqd, xc, k, arm):"]
        _code(paths, 0, "    ", lines)
        functions.append("\n".join(lines))
    return ScalarLaw("\n\n\n".join(functions) + "\n", n, nx)


def check(scalar, law, arm, samples=4, seed=0):
    """Whether the scalar form computes the law's floats (in plain Python).

    Equal to :data:`CHECK_RTOL` of ``max(|entry|, 1)`` at `samples` random
    argument sets.

    Parameters
    ----------
    scalar : ScalarLaw
        From :func:`trace`.
    law : ControlLaw
        The law.
    arm : object
        The controller's model as plain Python (methods as in compiled code).
    samples : int
        Random argument sets tried.
    seed : int
        Random seed.

    Returns
    -------
    str or None
        None if they agree; else what differed (one line).
    """
    ns = scalar.namespace()
    k = law.gains_tuple(law.default_gains)
    rng = np.random.default_rng(seed)
    pairs = [(law.torque, ns["_scalar_torque"])]
    if scalar.has_rate:
        pairs.append((law.rate_function, ns["_scalar_rate"]))
    with np.errstate(all="ignore"):
        for _ in range(samples):
            t = float(rng.uniform(0, 10))
            vecs = [rng.normal(size=scalar.n) for _ in range(5)]
            xc = rng.normal(size=scalar.nx)
            for own, traced in pairs:
                try:
                    want = np.asarray(own(t, *vecs, xc, k, arm), dtype=float)
                    got = np.asarray(traced(t, *vecs, xc, k, arm),
                                     dtype=float)
                except Exception as exc:  # noqa: BLE001 - any failure: no
                    return (f"{own.__name__} or its scalar form failed: "
                            f"{type(exc).__name__}: {exc}")
                scale = np.maximum(np.abs(want), 1.0)
                if want.shape != got.shape or not np.all(
                        (np.abs(want - got) <= CHECK_RTOL * scale)
                        | (want == got) | (np.isnan(want) & np.isnan(got))):
                    return (f"{own.__name__} differs from its scalar form "
                            f"at t = {t:.3g}")
    return None

"""Trace a control law into scalar code for the fast engine (joint vectors unrolled).

The law runs once in plain Python on :class:`Value` objects (its arrays are
read-only object arrays of them), its ``np`` and ``math`` rebound to record;
each operation appends a line (``_v0_3 = _v0_1 * q[0]``), a condition forks
the trace (the paths are joined as ``if``/``else``), and what cannot be
followed raises :class:`Unsupported`: the engine then compiles the law's own
code.  Why and what exactly: docs/guide/speed.md, "The scalar form of a law".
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

#: Python's operators: a value's method, numpy's ufunc, the code's symbol.
_OPERATORS = [
    ("add", "add", "+"), ("sub", "subtract", "-"), ("mul", "multiply", "*"),
    ("truediv", "true_divide", "/"), ("floordiv", "floor_divide", "//"),
    ("mod", "remainder", "%"), ("pow", "power", "**"),
    ("lt", "less", "<"), ("le", "less_equal", "<="), ("gt", "greater", ">"),
    ("ge", "greater_equal", ">="), ("eq", "equal", "=="),
    ("ne", "not_equal", "!=")]
_SYMBOLS = {ufunc: symbol for _, ufunc, symbol in _OPERATORS} | {"divide": "/"}
_NUMBERS = (bool, int, float, np.bool_, np.integer, np.floating)
_TOO_MANY_PATHS = (f"the law has more than {MAX_PATHS} paths through its "
                   "conditions")


class Unsupported(Exception):
    """What the trace cannot follow, in one line."""


def _text(x):
    """The code of a value or a constant."""
    if isinstance(x, Value):
        return x.x
    if isinstance(x, (bool, np.bool_)):
        return repr(bool(x))
    if isinstance(x, (int, np.integer)):
        text = repr(int(x))
    elif isinstance(x, (float, np.floating)):  # repr: inf, -inf or nan
        text = repr(float(x)).replace("inf", "np.inf").replace("nan", "np.nan")
    else:
        raise Unsupported(f"a {type(x).__name__} in arithmetic with the state")
    # a sign binds less than **: -1.0 ** x is -(1.0 ** x)
    return f"({text})" if text.startswith("-") else text


#: The run being traced, per thread (two threads may trace two laws at once):
#: its events (lines and conditions), the answers it took at conditions, the
#: paths left to run (see :func:`_paths`).
_CURRENT = threading.local()


def _emit(expr):
    """A new value: its line added to the run."""
    run = _CURRENT.trace
    if run.budget.ops <= 0:
        raise Unsupported(f"the traced law makes more than {MAX_OPS} "
                          "operations")
    run.budget.ops -= 1
    # names unique across the paths: a series per branch taken, numbered by
    # the operations before (the events but the conditions)
    branch = run.branches.setdefault(tuple(run.taken), len(run.branches))
    name = f"_v{branch}_{len(run.events) - len(run.taken)}"
    run.events.append(("op", name, expr))
    return Value(name)


def _call(fn, args):
    return _emit(f"{fn}({', '.join(map(_text, args))})")


def _ufunc(name, args):
    """The line of numpy's ufunc `name` on `args` (an operator: its symbol)."""
    if name in _SYMBOLS and len(args) == 2:
        return _emit(f"{_text(args[0])} {_SYMBOLS[name]} {_text(args[1])}")
    if name == "negative":
        return _emit(f"-{_text(args[0])}")
    return _call("abs" if name == "absolute" else f"np.{name}", args)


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

    def __pos__(self):
        return self

    def __bool__(self):
        # a condition: the answers of `prefix` are replayed, a new one is
        # True and the path answering False is left to run
        run = _CURRENT.trace
        i = len(run.taken)
        if i >= MAX_PATHS:  # each condition on the path doubles the paths
            raise Unsupported(_TOO_MANY_PATHS)
        if i < len(run.prefix):
            choice = run.prefix[i]
        else:
            choice = True
            run.pending.append(run.taken + [False])
        run.taken.append(choice)
        run.events.append(("if", self.x, choice))
        return choice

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
            # (a value as a 0-d object array, which numpy's loops take)
            return getattr(ufunc, method)(*(
                np.array(a, dtype=object) if isinstance(a, Value) else a
                for a in inputs), **kwargs)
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


def _operator(ufunc, reflected=False):
    def method(a, b):
        # NotImplemented for an array: numpy then applies the operator entry
        # by entry (through Value.__array_ufunc__)
        if not isinstance(b, (Value, *_NUMBERS)):
            return NotImplemented
        return _ufunc(ufunc, (b, a) if reflected else (a, b))
    return method


for _method, _name, _symbol in _OPERATORS:
    setattr(Value, f"__{_method}__", _operator(_name))
    if _symbol[0] not in "<>=!":  # Python turns 1 < v into v > 1
        setattr(Value, f"__r{_method}__", _operator(_name, reflected=True))
for _method, _name in (("neg", "negative"), ("abs", "absolute")):
    setattr(Value, f"__{_method}__",
            lambda a, _name=_name: _ufunc(_name, (a,)))


def _float_like(dtype):
    return dtype is None or dtype is float or (
        not isinstance(dtype, str) and np.dtype(dtype).kind == "f")


def _made(make, fill=False):
    """A numpy constructor making object arrays (`fill`: of a value given)."""
    at = 2 if fill else 1  # dtype's place: zeros(shape, dtype), full(shape, v, dtype)

    def traced(*args, **kwargs):
        args = list(args)
        given = len(args) > at
        dtype = args[at] if given else kwargs.get("dtype")
        if _float_like(dtype):  # 0.0, not 0: the code's constants are floats
            dtype = object if fill else float
        if given:
            args[at] = dtype
        else:
            kwargs["dtype"] = dtype
        return make(*args, **kwargs).astype(object, copy=False)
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


def _per_entry(one, nin, args):
    """`one` of numbers, numpy's loop of it with an array: no fork."""
    if any(isinstance(a, np.ndarray) for a in args):
        return np.frompyfunc(one, nin, 1)(*args)
    return one(*args)


class _Ufunc:
    """A numpy ufunc in traced code: one line per entry (``np.maximum(a, b)``:
    numba's scalar function, NaN as compiled code has it), where numpy's loop
    on objects would compare, forking the trace."""

    def __init__(self, ufunc):
        self.ufunc = ufunc

    def _one(self, *args):
        if any(isinstance(a, Value) for a in args):
            return _ufunc(self.ufunc.__name__, args)
        return self.ufunc(*args)

    def __call__(self, *args, **kwargs):
        if kwargs or not any(map(_traced, args)):
            return self.ufunc(*args, **kwargs)
        return _per_entry(self._one, self.ufunc.nin, args)

    def __getattr__(self, name):  # .reduce, .outer, ...: numpy's own
        return getattr(self.ufunc, name)


def _where(cond, *xy):
    if len(xy) != 2 or not any(map(_traced, (cond,) + xy)):
        return np.where(cond, *xy)

    def select(c, x, y):
        if not isinstance(c, Value):
            return x if c else y
        return _emit(f"{_text(x)} if {c.x} else {_text(y)}")
    return _per_entry(select, 3, (cond, *xy))


def _clip(a, lo, hi, **kwargs):
    if kwargs or not any(map(_traced, (a, lo, hi))):
        return np.clip(a, lo, hi, **kwargs)
    return _NP.minimum(_NP.maximum(a, lo), hi)  # numba's scalar functions


def _recorded(fn, name, nargs=None):
    """`fn` in traced code: on traced numbers, the line calling `name`."""
    def call(*args, **kwargs):
        if (not kwargs and nargs in (None, len(args))
                and any(isinstance(a, Value) for a in args)):
            return _call(name, args)
        return fn(*args, **kwargs)
    return call


#: numpy's functions as traced code has them (``np.zeros`` and, by
#: identity, a global ``zeros`` imported from numpy).
_FUNCTIONS = {
    "zeros": _made(np.zeros), "ones": _made(np.ones),
    "zeros_like": _made(np.zeros_like), "ones_like": _made(np.ones_like),
    "full": _made(np.full, fill=True),
    "full_like": _made(np.full_like, fill=True),
    # an uninitialised entry is the law's own bug
    "empty": _made(np.zeros), "empty_like": _made(np.zeros_like),
    "array": _arrays(np.array), "asarray": _arrays(np.asarray),
    "sum": _sum, "where": _where, "clip": _clip}
#: numpy for traced code: its arrays hold traced values, its ufuncs are one
#: line per entry; the rest is numpy's own.
_NP = types.ModuleType("numpy")
vars(_NP).update({name: _Ufunc(fn) for name, fn in vars(np).items()
                  if isinstance(fn, np.ufunc)}, **_FUNCTIONS,
                 __getattr__=lambda name: getattr(np, name))
#: math for traced code: a call on a traced value is recorded.
_MATH = types.ModuleType("math")
vars(_MATH).update({name: _recorded(fn, f"math.{name}") if callable(fn)
                    else fn for name, fn in vars(math).items()
                    if not name.startswith("_")})
#: What a traced function sees instead of a global (by identity).
_REPLACE = {id(np): _NP, id(math): _MATH,
            **{id(getattr(np, name)): fn for name, fn in _FUNCTIONS.items()}}
#: max()/min() of two numbers: one line (numba's), no fork.
_BUILTINS = {"max": _recorded(max, "max", 2), "min": _recorded(min, "min", 2)}


def _rebound(obj, memo):
    """`obj` as traced code sees it: functions and modules rebound."""
    new = _REPLACE.get(id(obj))
    if new is not None:
        return new
    if isinstance(obj, types.ModuleType):  # its functions rebound too
        view = types.ModuleType(obj.__name__)
        view.__getattr__ = lambda name: _rebound(getattr(obj, name), memo)
        return view
    if not isinstance(obj, types.FunctionType):
        return obj
    if obj not in memo:
        cells = tuple(_cell(c, memo) for c in obj.__closure__ or ())
        new = memo[obj] = types.FunctionType(
            obj.__code__, _Globals(obj.__globals__, memo), obj.__name__,
            obj.__defaults__, cells)
        new.__kwdefaults__ = obj.__kwdefaults__
    return memo[obj]


def _cell(cell, memo):
    try:
        value = cell.cell_contents
    except ValueError:  # a closure variable not assigned yet
        return cell
    return types.CellType(_rebound(value, memo))


class _Globals(dict):
    """A function's globals, each looked up rebound (on first use)."""

    def __init__(self, real, memo):
        super().__init__(__builtins__=real.get("__builtins__", __builtins__))
        self.real, self.memo = real, memo

    def __missing__(self, name):
        if name not in self.real and name in _BUILTINS:
            return _BUILTINS[name]
        value = self[name] = _rebound(self.real[name], self.memo)
        return value


class _Arm(types.SimpleNamespace):
    """The controller's model seen from traced code (its constants traced)."""


def _vector(n, name):
    a = np.array([Value(f"{name}[{j}]") for j in range(n)], dtype=object)
    a.setflags(write=False)  # the law contract: the arguments are read-only
    return a


def _result(out, expect, what):
    if isinstance(out, Value) or np.ndim(out) != 1 or len(out) != expect:
        raise Unsupported(f"{what} does not return a vector of {expect} "
                          "entries")
    # an entry may be a 0-d array (numpy's loops give them)
    entries = [x.item() if isinstance(x, np.ndarray) and x.ndim == 0 else x
               for x in out]
    return [f"float({_text(x)})" for x in entries]


def _paths(fn, args_of, expect, what, budget):
    """Every path of `fn`: ``[(events, returned entries)]``."""
    def line(frame, event, arg):  # a trace function: the lines, counted
        if event == "line":
            budget.lines -= 1
            if budget.lines < 0:
                raise Unsupported(f"the traced law runs more than "
                                  f"{MAX_LINES} lines")
        return line

    def call(frame, event, arg):  # a new frame: this module's not counted
        return None if frame.f_code.co_filename == __file__ else line

    branches, todo, paths = {}, [[]], []
    while todo:
        if len(paths) >= MAX_PATHS:
            raise Unsupported(_TOO_MANY_PATHS)
        run = _CURRENT.trace = types.SimpleNamespace(
            prefix=todo.pop(), branches=branches, budget=budget, taken=[],
            events=[], pending=[])
        previous = sys.gettrace()
        sys.settrace(call)
        try:
            entries = _result(fn(*args_of()), expect, what)
        finally:
            sys.settrace(previous)
            _CURRENT.trace = None
        paths.append((run.events, entries))
        todo.extend(reversed(run.pending))
    return paths


def _code(paths, depth, indent, lines):
    """The lines of `paths` (which share their first `depth` events)."""
    events = paths[0][0]
    while True:
        # replayed with the same answers, a law must run the same lines
        here = events[depth][:2] if depth < len(events) else None
        if (here is None and len(paths) != 1) or any(
                (p[depth][:2] if depth < len(p) else None) != here
                for p, _ in paths):
            raise Unsupported("the law does not run the same way twice")
        if here is None:
            lines.append(f"{indent}return ({', '.join(paths[0][1])},)")
            return
        if here[0] == "if":
            break
        lines.append(f"{indent}{here[1]} = {events[depth][2]}")
        depth += 1
    for head, choice in ((f"if {here[1]}:", True), ("else:", False)):
        lines.append(indent + head)
        _code([p for p in paths if p[0][depth][2] == choice], depth + 1,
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
        self.source, self.n, self.nx = source, n, nx
        self.names = [line[4:line.index("(")] for line in source.splitlines()
                      if line.startswith("def ")]
        self.has_rate = "_scalar_rate" in self.names

    def namespace(self):
        """Execute the source in plain Python: ``{'_scalar_torque': ...}``."""
        ns = {"np": np, "math": math}
        exec(compile(self.source, "<manipctl scalar law>", "exec"), ns)  # noqa: S102
        return ns


def trace(law, n, methods, n_constants):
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

    Returns
    -------
    ScalarLaw

    Raises
    ------
    Unsupported
        What the trace cannot follow, in one line.
    """
    nx = law.n_states(n)
    gains = type(law.gains_tuple(law.default_gains))
    budget = types.SimpleNamespace(ops=MAX_OPS, lines=MAX_LINES)
    functions = []
    for fn, name, expect in ((law.torque, "_scalar_torque", n),
                             (law.rate_function, "_scalar_rate", nx)):
        if fn is None:
            continue
        memo = {}
        traced = _rebound(fn, memo)
        arm = _Arm(n=n, k=tuple(
            Value(f"arm.k[{i}]") for i in range(n_constants)))
        for method, body in methods.items():
            setattr(arm, method, types.MethodType(_rebound(body, memo), arm))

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
            text = (str(exc).splitlines() or [""])[0][:200]
            raise Unsupported(f"{type(exc).__name__} while tracing "
                              f"{fn.__name__}: {text}") from None
        lines = [f"def {name}(t, q, dq, qd, dqd, ddqd, xc, k, arm):"]
        _code(paths, 0, "    ", lines)
        functions.append("\n".join(lines))
    return ScalarLaw("\n\n\n".join(functions) + "\n", n, nx)


def check(scalar, law, arm):
    """Whether the scalar form computes the law's floats (in plain Python).

    Equal to :data:`CHECK_RTOL` of ``max(|entry|, 1)`` at 4 random argument
    sets (the same each time).

    Parameters
    ----------
    scalar : ScalarLaw
        From :func:`trace`.
    law : ControlLaw
        The law.
    arm : object
        The controller's model as plain Python (methods as in compiled code).

    Returns
    -------
    str or None
        None if they agree; else what differed (one line).
    """
    ns = scalar.namespace()
    k = law.gains_tuple(law.default_gains)
    rng = np.random.default_rng(0)
    pairs = [(law.torque, ns["_scalar_torque"])]
    if scalar.has_rate:
        pairs.append((law.rate_function, ns["_scalar_rate"]))
    with np.errstate(all="ignore"):
        for _ in range(4):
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

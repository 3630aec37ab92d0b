"""Rewrite a control law as scalar code for the fast engine (joint vectors unrolled).

Why: in compiled code every numpy temporary of a law is a heap block with
an atomically counted reference.  On the 2-link arm a law's vectors have two
entries, and the allocation, the counting and the freeing cost several times
the arithmetic: law (b) makes seven arrays per evaluation and spent about
40 % of its run on them.  A tuple of floats, by contrast, lives in
registers.  So for an arm whose number of joints is known when the engine
generates the law's module, the law's torque and rate functions (and every
helper and arm method they call) are rewritten into straight-line code on
scalars that returns a tuple: ``dxi = dqd - lam * (q - qd)`` becomes
``_t1 = qd[0]``-style element expressions, one temporary per operation and
entry.

Every operation is kept, in its order, on the same operands, so the
rewritten law computes the same floats as the law itself (numpy element by
element, numba's sums from zero, the small matrix-vector products of
:func:`._numba_compat.small_matmul`).  The test suite compares the two compiled forms
of every registered law bit for bit, and each rewrite is checked here, in
plain Python, against the law at random arguments before it is used.

The rewrite covers what control laws are written with: arithmetic on
scalars, joint vectors and small matrices (``+ - * /``, unary minus, ``@``
of a matrix and a vector), comparisons and ``if`` on scalars, ``for`` over a
constant ``range`` (unrolled), element reads and writes of arrays the law
made itself (``np.empty``, ``np.zeros``, ``np.array``), slices with constant
bounds, ``np.sum``, element-wise ``np``/``math`` functions, the gains
``k.name``, ``arm.n`` and the arm's methods, and calls of plain Python
helpers (rewritten the same way, once per shape of their arguments).  For
anything else :func:`scalarize` raises :class:`Unsupported` with the
reason, and the engine compiles the law's own code: slower, never wrong.
"""

from __future__ import annotations

import ast
import inspect
import itertools
import math
import textwrap
import types

import numpy as np

from ._numba_compat import SMALL

__all__ = ["Unsupported", "scalarize", "ScalarLaw"]

#: Element-wise functions (numpy ones also act on arrays, entry by entry).
_NP_ELEMENTWISE = {"sin", "cos", "tan", "arcsin", "arccos", "arctan", "sinh",
                   "cosh", "tanh", "exp", "log", "sqrt", "abs", "absolute",
                   "fabs", "sign", "floor", "ceil"}
_MATH_SCALAR = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh",
                "cosh", "tanh", "exp", "log", "sqrt", "fabs", "floor",
                "ceil", "hypot", "copysign", "pow"}
_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_SCALAR_ONLY_BINOPS = {ast.Pow: "**", ast.FloorDiv: "//", ast.Mod: "%"}
_CMPOPS = {ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=",
           ast.Gt: ">", ast.GtE: ">="}
#: Largest matrix-vector product written out (as
#: :func:`._numba_compat.small_matmul` sums it).
_SMALL = SMALL
#: Agreement the plain-Python check asks for: numpy's ``@`` may sum with a
#: fused multiply-add where compiled code does not, an ulp apart; a wrong
#: rewrite is wrong by far more.  (Compiled forms are compared bit for bit
#: in the test suite.)
_CHECK_RTOL = 1e-13
#: Bounds on the generated code and on the loop iterations unrolled (a loop
#: whose body writes nothing counts too), so that a long loop gives up.
_MAX_LINES = 20000
_MAX_ITERATIONS = 10000


class Unsupported(Exception):
    """The law uses something the scalar rewrite does not cover (the reason)."""


# -- values of the symbolic evaluation -------------------------------------------

class _S:
    """A scalar: the text of an expression (a name, a literal or an element)."""

    __slots__ = ("x", "const")

    def __init__(self, x, const=None):
        self.x = x
        self.const = const


class _V:
    """A vector: the texts of its entries; `owner` is the scope that may write it."""

    __slots__ = ("e", "owner")

    def __init__(self, e, owner=None):
        self.e = list(e)
        self.owner = owner


class _M:
    """A matrix: rows of entry texts."""

    __slots__ = ("r", "owner")

    def __init__(self, r, owner=None):
        self.r = [list(row) for row in r]
        self.owner = owner


class _T:
    """A tuple of values."""

    __slots__ = ("items",)

    def __init__(self, items):
        self.items = list(items)


class _O:
    """Passed through as it is: ``kind`` is gains, arm, expr, module, func, call."""

    __slots__ = ("kind", "x", "obj")

    def __init__(self, kind, x, obj=None):
        self.kind = kind
        self.x = x
        self.obj = obj


def _shape(v):
    """A hashable description of a value's structure (for helper signatures)."""
    if isinstance(v, _S):
        return "s"
    if isinstance(v, _V):
        return ("v", len(v.e))
    if isinstance(v, _M):
        return ("m", len(v.r), len(v.r[0]) if v.r else 0)
    if isinstance(v, _T):
        return ("t", tuple(_shape(i) for i in v.items))
    if v.kind in ("gains", "arm", "expr", "call"):
        return ("o", v.kind)
    raise Unsupported(f"a {v.kind} cannot be passed to a helper")


def _flatten(v):
    if isinstance(v, _S):
        return [v.x]
    if isinstance(v, _V):
        return list(v.e)
    if isinstance(v, _M):
        return [x for row in v.r for x in row]
    if isinstance(v, _T):
        return [x for i in v.items for x in _flatten(i)]
    return [v.x]


def _rebuild(shape, names):
    """The value of `shape` whose entries are the texts `names` (consumed)."""
    if shape == "s":
        return _S(next(names))
    tag = shape[0]
    if tag == "v":
        return _V([next(names) for _ in range(shape[1])])
    if tag == "m":
        return _M([[next(names) for _ in range(shape[2])]
                   for _ in range(shape[1])])
    if tag == "t":
        return _T([_rebuild(s, names) for s in shape[1]])
    return _O(shape[1], next(names))


def _fresh(shape, owner):
    if isinstance(shape, int):
        return _V(["0.0"] * shape, owner)
    if len(shape) == 1:
        return _V(["0.0"] * shape[0], owner)
    if len(shape) == 2:
        return _M([["0.0"] * shape[1] for _ in range(shape[0])], owner)
    raise Unsupported("arrays of more than two dimensions")


class _Return(Exception):
    """Control flow of the evaluator: every path of a block has returned."""


# -- the generator -------------------------------------------------------------

class _Generator:
    """Generated functions of one law (shared temporaries, helpers, globals)."""

    def __init__(self, n, methods, gain_fields):
        self.n = n
        self.methods = methods
        self.gain_fields = set(gain_fields)
        self.functions = []        # source texts
        self.globals = {}          # alias -> object
        self._aliases = {}         # id(obj) -> alias
        self._specialised = {}     # (fn, shapes) -> (name, return shape)
        self._busy = set()
        self._count = itertools.count(1)
        self.lines = 0
        self.iterations = 0
        self.products = False      # a matrix product was written out

    def alias(self, obj):
        key = id(obj)
        if key not in self._aliases:
            name = f"_g{len(self._aliases) + 1}_{getattr(obj, '__name__', 'f')}"
            self._aliases[key] = name
            self.globals[name] = obj
        return self._aliases[key]

    def temp(self):
        return f"_t{next(self._count)}"

    def specialise(self, fn, args):
        """The generated function of helper `fn` for the shapes of `args`."""
        shapes = tuple(_shape(a) for a in args)
        key = (fn, shapes)
        if key in self._specialised:
            return self._specialised[key]
        if key in self._busy:
            raise Unsupported(f"{fn.__name__} calls itself")
        self._busy.add(key)
        name = f"_scalar_{fn.__name__}_{next(self._count)}"
        body = _Function(self, fn, name)
        params = []
        values = []
        for pname, shape in zip(body.param_names, shapes):
            if shape == "s" or shape[0] == "o":
                flat = [pname]
            else:
                count = len(_flatten(_rebuild(shape, itertools.repeat("x"))))
                flat = [f"{pname}_{i}" for i in range(count)]
            params += flat
            value = _rebuild(shape, iter(flat))
            if isinstance(value, (_V, _M)):
                value.owner = None  # an argument: read-only
            values.append(value)
        ret = body.run(values, params)
        self._specialised[key] = (name, ret)
        self._busy.discard(key)
        return name, ret


class _Function:
    """The symbolic evaluation of one Python function into scalar code."""

    def __init__(self, gen, fn, name, top=False):
        if not isinstance(fn, types.FunctionType):
            raise Unsupported(f"{fn!r} is not a plain Python function")
        if fn.__closure__:
            raise Unsupported(f"{fn.__name__} uses variables of an enclosing "
                              "function")
        try:
            src = textwrap.dedent(inspect.getsource(fn))
        except (OSError, TypeError):
            raise Unsupported(f"the source of {fn.__name__} is not "
                              "available") from None
        tree = ast.parse(src)
        fdef = tree.body[0]
        if not isinstance(fdef, ast.FunctionDef):
            raise Unsupported(f"{fn.__name__} is not a def")
        a = fdef.args
        if a.vararg or a.kwarg or a.kwonlyargs or a.posonlyargs or a.defaults:
            raise Unsupported(f"{fn.__name__} has *args, keywords or "
                              "defaults")
        self.gen = gen
        self.fn = fn
        self.name = name
        self.fdef = fdef
        self.param_names = [p.arg for p in a.args]
        self.globals = fn.__globals__
        self.out = []
        self.ret_shape = None
        self.top = top
        self._scope = itertools.count(1)

    # -- emitting ------------------------------------------------------------

    def emit(self, line, indent):
        self.out.append("    " * indent + line)
        self.gen.lines += 1
        if self.gen.lines > _MAX_LINES:
            raise Unsupported("the unrolled code would be too long")

    def let(self, expr, indent):
        name = self.gen.temp()
        self.emit(f"{name} = {expr}", indent)
        return name

    def run(self, values, params):
        if len(values) != len(self.param_names):
            raise Unsupported(f"{self.fn.__name__} called with "
                              f"{len(values)} arguments")
        env = dict(zip(self.param_names, values))
        try:
            self.block(self.fdef.body, env, 1, scope=0)
        except _Return:
            pass
        else:
            raise Unsupported(f"{self.fn.__name__} can end without return")
        head = f"def {self.name}({', '.join(params)}):"
        self.gen.functions.append("\n".join([head] + self.out))
        return self.ret_shape

    # -- statements ------------------------------------------------------------

    def block(self, stmts, env, indent, scope):
        for st in stmts:
            self.stmt(st, env, indent, scope)

    def stmt(self, st, env, indent, scope):
        if isinstance(st, ast.Expr) and isinstance(st.value, ast.Constant):
            return  # a docstring
        if isinstance(st, ast.Pass):
            return
        if isinstance(st, ast.Assign):
            value = self.expr(st.value, env, indent, scope)
            for target in st.targets:
                self.assign(target, value, env, indent, scope)
            return
        if isinstance(st, ast.AnnAssign) and st.value is not None:
            self.assign(st.target, self.expr(st.value, env, indent, scope),
                        env, indent, scope)
            return
        if isinstance(st, ast.AugAssign):
            self.augassign(st, env, indent, scope)
            return
        if isinstance(st, ast.Return):
            if st.value is None:
                raise Unsupported("a return without a value")
            self.ret(self.expr(st.value, env, indent, scope), indent)
            raise _Return
        if isinstance(st, ast.If):
            self.if_(st, env, indent, scope)
            return
        if isinstance(st, ast.For):
            self.for_(st, env, indent, scope)
            return
        raise Unsupported(f"the statement {type(st).__name__} "
                          f"(line {st.lineno} of {self.fn.__name__})")

    def ret(self, value, indent):
        shape = _shape(value)
        if self.ret_shape is None:
            self.ret_shape = shape
        elif self.ret_shape != shape:
            raise Unsupported(f"{self.fn.__name__} returns values of "
                              "different shapes")
        flat = _flatten(value)
        if self.top:  # floats: an int literal would make a mixed tuple
            flat = [f"float({x})" for x in flat]
        self.emit(f"return ({', '.join(flat)},)", indent)

    def assign(self, target, value, env, indent, scope):
        if isinstance(target, ast.Name):
            env[target.id] = value
            return
        if isinstance(target, (ast.Tuple, ast.List)):
            items = self.unpack(value, len(target.elts), indent)
            for t, v in zip(target.elts, items):
                self.assign(t, v, env, indent, scope)
            return
        if isinstance(target, ast.Subscript):
            self.store(target, value, env, indent, scope)
            return
        raise Unsupported(f"assignment to {type(target).__name__}")

    def unpack(self, value, count, indent):
        if isinstance(value, _T):
            items = value.items
        elif isinstance(value, _V):
            items = [_S(x) for x in value.e]
        elif isinstance(value, _M):
            items = [_V(row) for row in value.r]
        elif isinstance(value, _O) and value.kind == "call":
            items = [_S(self.let(f"{value.x}[{i}]", indent))
                     for i in range(count)]
        else:
            raise Unsupported("unpacking a value that is not a tuple")
        if len(items) != count:
            raise Unsupported("unpacking the wrong number of values")
        return items

    def store(self, target, value, env, indent, scope):
        base = self.expr(target.value, env, indent, scope)
        if not isinstance(base, (_V, _M)) or base.owner is None or \
                base.owner != scope:
            raise Unsupported("writing into an array the law did not make "
                              "at this level (an argument, a view, or an "
                              "array made outside an if)")
        idx = self.indices(target.slice, env, indent, scope)
        if isinstance(base, _V) and len(idx) == 1 and \
                isinstance(idx[0], ast.Slice):
            r = self.slice_bounds(idx[0], len(base.e), env, indent, scope)
            if isinstance(value, _V):
                if len(value.e) != len(r):
                    raise Unsupported("a slice assignment of the wrong "
                                      "length")
                items = value.e
            else:
                items = [self.scalar(value, "a slice entry").x] * len(r)
            for i, x in zip(r, items):
                base.e[i] = x
            return
        value = self.scalar(value, "an array entry")
        if isinstance(base, _V):
            if len(idx) != 1:
                raise Unsupported("two indices on a vector")
            base.e[self.index(idx[0], len(base.e))] = value.x
        else:
            if len(idx) != 2:
                raise Unsupported("a matrix entry needs two indices")
            i = self.index(idx[0], len(base.r))
            j = self.index(idx[1], len(base.r[0]))
            base.r[i][j] = value.x

    def augassign(self, st, env, indent, scope):
        op = ast.BinOp(left=st.target if not isinstance(st.target, ast.Name)
                       else ast.Name(id=st.target.id, ctx=ast.Load()),
                       op=st.op, right=st.value)
        if isinstance(st.target, ast.Name):
            old = env.get(st.target.id)
            new = self.expr(op, env, indent, scope)
            if isinstance(old, (_V, _M)):  # numpy: in place
                if old.owner is None or old.owner != scope:
                    raise Unsupported("an in-place update of an array the "
                                      "law did not make at this level")
                if _shape(old) != _shape(new):
                    raise Unsupported("an in-place update that changes "
                                      "the shape")
                if isinstance(old, _V):
                    old.e = new.e
                else:
                    old.r = new.r
                return
            env[st.target.id] = new
            return
        if isinstance(st.target, ast.Subscript):
            load = ast.Subscript(value=st.target.value, slice=st.target.slice,
                                 ctx=ast.Load())
            op.left = load
            self.store(st.target, self.expr(op, env, indent, scope), env,
                       indent, scope)
            return
        raise Unsupported("an augmented assignment to this target")

    def if_(self, st, env, indent, scope):
        cond = self.scalar(self.expr(st.test, env, indent, scope),
                           "an if condition")
        if cond.const is not None:  # decided when generating (arm.n == 2)
            self.block(st.body if cond.const else st.orelse, env, indent,
                       scope)
            return
        branches = []
        for body in (st.body, st.orelse):
            sub_env = dict(env)
            sub_scope = next(self._scope)
            mark = len(self.out)
            returned = False
            try:
                self.block(body, sub_env, indent + 1, sub_scope)
            except _Return:
                returned = True
            branches.append((sub_env, self.out[mark:], returned))
            del self.out[mark:]
        (env1, lines1, ret1), (env2, lines2, ret2) = branches
        if ret1 and ret2:
            self.emit(f"if {cond.x}:", indent)
            self.out += lines1
            self.emit("else:", indent)
            self.out += lines2
            raise _Return
        if ret1 or ret2:
            kept_env, kept_lines = (env2, lines2) if ret1 else (env1, lines1)
            gone = lines1 if ret1 else lines2
            self.emit(f"if {cond.x}:" if ret1 else f"if not ({cond.x}):",
                      indent)
            self.out += gone
            for line in kept_lines:  # the path that goes on, one level up
                self.out.append(line[4:])
            env.clear()
            env.update(kept_env)
            return
        # neither returned: names the branches bind differently are merged
        tail1, tail2 = [], []
        merged = {}
        for name in set(env1) | set(env2):
            v1, v2 = env1.get(name), env2.get(name)
            if v1 is v2:
                merged[name] = v1
                continue
            if v1 is None or v2 is None:
                continue  # bound on one path only: not usable after the if
            if isinstance(v1, _O) or isinstance(v2, _O):
                if isinstance(v1, _O) and isinstance(v2, _O) and \
                        v1.kind == v2.kind and v1.x == v2.x:
                    merged[name] = v1
                    continue
                raise Unsupported(f"{name} is bound to different objects "
                                  "in the branches of an if")
            if _shape(v1) != _shape(v2):
                raise Unsupported(f"{name} has different shapes in the "
                                  "branches of an if")
            f1, f2 = _flatten(v1), _flatten(v2)
            names = [self.gen.temp() for _ in f1]
            for m, a, b in zip(names, f1, f2):
                tail1.append("    " * (indent + 1) + f"{m} = {a}")
                tail2.append("    " * (indent + 1) + f"{m} = {b}")
            merged[name] = _rebuild(_shape(v1), iter(names))
        self.emit(f"if {cond.x}:", indent)
        self.out += lines1 + tail1 or ["    " * (indent + 1) + "pass"]
        self.emit("else:", indent)
        self.out += lines2 + tail2 or ["    " * (indent + 1) + "pass"]
        env.clear()
        env.update(merged)

    def for_(self, st, env, indent, scope):
        if st.orelse or not isinstance(st.target, ast.Name):
            raise Unsupported("a for loop with else or a tuple target")
        it = st.iter
        if not (isinstance(it, ast.Call) and isinstance(it.func, ast.Name)
                and it.func.id == "range" and not it.keywords):
            raise Unsupported("a for loop over something else than range()")
        bounds = []
        for a in it.args:
            v = self.expr(a, env, indent, scope)
            if not isinstance(v, _S) or not isinstance(v.const, int):
                raise Unsupported("a range whose bounds are not known when "
                                  "the law is compiled")
            bounds.append(v.const)
        for walk in ast.walk(ast.Module(body=st.body, type_ignores=[])):
            if isinstance(walk, (ast.Break, ast.Continue, ast.Return)):
                raise Unsupported("break, continue or return in a loop")
        steps = range(*bounds)
        self.gen.iterations += len(steps)
        if self.gen.iterations > _MAX_ITERATIONS:
            raise Unsupported("the unrolled loops would be too long")
        for i in steps:
            env[st.target.id] = _S(str(i), const=i)
            self.block(st.body, env, indent, scope)

    # -- expressions -------------------------------------------------------------

    def scalar(self, v, what):
        if isinstance(v, _S):
            return v
        if isinstance(v, _O) and v.kind == "call":
            return _S(v.x)
        raise Unsupported(f"{what} must be a scalar")

    def index(self, v, size):
        if not isinstance(v, _S) or not isinstance(v.const, int):
            raise Unsupported("an index that is not known when the law is "
                              "compiled")
        i = v.const
        if not -size <= i < size:
            raise Unsupported("an index out of range")
        return i % size

    def indices(self, node, env, indent, scope):
        if isinstance(node, ast.Tuple):
            return [self.expr(e, env, indent, scope) if not
                    isinstance(e, ast.Slice) else e for e in node.elts]
        if isinstance(node, ast.Slice):
            return [node]
        return [self.expr(node, env, indent, scope)]

    def slice_bounds(self, node, size, env, indent, scope):
        parts = []
        for part in (node.lower, node.upper, node.step):
            if part is None:
                parts.append(None)
                continue
            v = self.expr(part, env, indent, scope)
            if not isinstance(v, _S) or not isinstance(v.const, int):
                raise Unsupported("a slice whose bounds are not known when "
                                  "the law is compiled")
            parts.append(v.const)
        return range(size)[slice(*parts)]

    def expr(self, node, env, indent, scope):
        method = getattr(self, "x_" + type(node).__name__, None)
        if method is None:
            raise Unsupported(f"the expression {type(node).__name__} (line "
                              f"{getattr(node, 'lineno', '?')} of "
                              f"{self.fn.__name__})")
        return method(node, env, indent, scope)

    def x_Constant(self, node, env, indent, scope):
        v = node.value
        if isinstance(v, bool):
            return _S(repr(v), const=v)
        if isinstance(v, int):
            return _S(repr(v), const=v)
        if isinstance(v, float):
            if not math.isfinite(v):
                raise Unsupported("an infinite or NaN literal")
            return _S(repr(v))
        raise Unsupported(f"the constant {v!r}")

    def x_Name(self, node, env, indent, scope):
        if node.id in env:
            return env[node.id]
        if node.id not in self.globals:
            if node.id in ("range", "len", "abs", "min", "max", "float"):
                return _O("builtin", node.id)
            raise Unsupported(f"the name {node.id}")
        obj = self.globals[node.id]
        if obj is np or obj is math:
            return _O("module", "np" if obj is np else "math", obj)
        if isinstance(obj, types.FunctionType):
            return _O("func", node.id, obj)
        if isinstance(obj, bool) or isinstance(obj, int):
            return _S(repr(int(obj)) if not isinstance(obj, bool)
                      else repr(obj), const=obj)
        if isinstance(obj, float) and math.isfinite(obj):
            return _S(repr(obj))
        raise Unsupported(f"the global {node.id} ({type(obj).__name__})")

    def x_Attribute(self, node, env, indent, scope):
        base = self.expr(node.value, env, indent, scope)
        attr = node.attr
        if isinstance(base, _O):
            if base.kind == "gains":
                if attr not in self.gen.gain_fields:
                    raise Unsupported(f"the gain {attr} is not one of the "
                                      "law's")
                return _S(f"{base.x}.{attr}")
            if base.kind == "arm":
                if attr == "n":
                    return _S(str(self.gen.n), const=self.gen.n)
                if attr == "k":
                    return _O("expr", f"{base.x}.k")
                if attr in self.gen.methods:
                    return _O("method", attr, base)
                raise Unsupported(f"arm.{attr}")
            if base.kind == "module":
                if attr == "pi":
                    return _S(repr(math.pi))
                if attr == "e":
                    return _S(repr(math.e))
                if attr == "linalg":
                    raise Unsupported("np.linalg (its sums are not the "
                                      "law's own order)")
                return _O("npfunc" if base.x == "np" else "mathfunc",
                          f"{base.x}.{attr}", attr)
        if isinstance(base, _M) and attr == "T":
            base.owner = None  # a view: no writes after
            return _M([list(col) for col in zip(*base.r)])
        if isinstance(base, (_V, _M)) and attr in ("shape", "size"):
            shape = (len(base.e),) if isinstance(base, _V) else \
                (len(base.r), len(base.r[0]))
            if attr == "size":
                return _S(str(math.prod(shape)), const=math.prod(shape))
            return _T([_S(str(s), const=s) for s in shape])
        raise Unsupported(f"the attribute .{attr}")

    def x_Subscript(self, node, env, indent, scope):
        base = self.expr(node.value, env, indent, scope)
        idx = self.indices(node.slice, env, indent, scope)
        if isinstance(base, _T):
            if len(idx) != 1 or isinstance(idx[0], ast.Slice):
                raise Unsupported("slicing a tuple")
            return base.items[self.index(idx[0], len(base.items))]
        if isinstance(base, _O) and base.kind == "expr":
            if len(idx) != 1 or isinstance(idx[0], ast.Slice):
                raise Unsupported("slicing the arm's constants")
            i = idx[0]
            if not isinstance(i, _S) or not isinstance(i.const, int):
                raise Unsupported("an index that is not known when the law "
                                  "is compiled")
            return _S(f"{base.x}[{i.const}]")
        if isinstance(base, _V):
            if len(idx) != 1:
                raise Unsupported("two indices on a vector")
            if isinstance(idx[0], ast.Slice):
                r = self.slice_bounds(idx[0], len(base.e), env, indent, scope)
                base.owner = None  # a view shares entries: no writes after
                return _V([base.e[i] for i in r])
            return _S(base.e[self.index(idx[0], len(base.e))])
        if isinstance(base, _M):
            if len(idx) == 1 and not isinstance(idx[0], ast.Slice):
                base.owner = None  # a row is a view: no writes after
                return _V(base.r[self.index(idx[0], len(base.r))])
            if len(idx) == 2 and not any(isinstance(i, ast.Slice)
                                         for i in idx):
                i = self.index(idx[0], len(base.r))
                j = self.index(idx[1], len(base.r[0]))
                return _S(base.r[i][j])
            raise Unsupported("slicing a matrix")
        raise Unsupported("indexing this value")

    def x_Tuple(self, node, env, indent, scope):
        return _T([self.expr(e, env, indent, scope) for e in node.elts])

    x_List = x_Tuple

    def x_UnaryOp(self, node, env, indent, scope):
        v = self.expr(node.operand, env, indent, scope)
        if isinstance(node.op, ast.Not):
            s = self.scalar(v, "not")
            return _S(self.let(f"not {s.x}", indent))
        if isinstance(node.op, ast.UAdd):
            return v
        if not isinstance(node.op, ast.USub):
            raise Unsupported("the operator ~")
        if isinstance(v, _S) and v.const is not None and \
                not isinstance(v.const, bool):
            return _S(f"({-v.const!r})", const=-v.const)
        return self.elementwise(v, lambda x: f"-{x}", indent)

    def elementwise(self, v, fmt, indent):
        if isinstance(v, _O) and v.kind == "call":
            v = _S(v.x)
        if isinstance(v, _S):
            return _S(self.let(fmt(v.x), indent))
        if isinstance(v, _V):
            return _V([self.let(fmt(x), indent) for x in v.e], owner=-1)
        if isinstance(v, _M):
            return _M([[self.let(fmt(x), indent) for x in row]
                       for row in v.r], owner=-1)
        raise Unsupported("arithmetic on this value")

    def x_BinOp(self, node, env, indent, scope):
        a = self.expr(node.left, env, indent, scope)
        b = self.expr(node.right, env, indent, scope)
        out = self.binop(node.op, a, b, indent)
        if isinstance(out, (_V, _M)):
            out.owner = scope  # a new array: the law may write into it
        return out

    def binop(self, op, a, b, indent):
        a = _S(a.x) if isinstance(a, _O) and a.kind == "call" else a
        b = _S(b.x) if isinstance(b, _O) and b.kind == "call" else b
        if isinstance(op, ast.MatMult):
            return self.matmul(a, b, indent)
        if type(op) in _SCALAR_ONLY_BINOPS:
            if not (isinstance(a, _S) and isinstance(b, _S)):
                raise Unsupported(f"{_SCALAR_ONLY_BINOPS[type(op)]} on "
                                  "arrays")
            sym = _SCALAR_ONLY_BINOPS[type(op)]
            return _S(self.let(f"{a.x} {sym} {b.x}", indent))
        if type(op) not in _BINOPS:
            raise Unsupported(f"the operator {type(op).__name__}")
        sym = _BINOPS[type(op)]
        if isinstance(a, _S) and isinstance(b, _S):
            const = None
            if isinstance(a.const, int) and isinstance(b.const, int) and \
                    not isinstance(a.const, bool) and sym != "/":
                const = _eval_int(sym, a.const, b.const)
                return _S(f"({const!r})", const=const)
            return _S(self.let(f"{a.x} {sym} {b.x}", indent))
        ea, eb = self.broadcast(a, b)
        flat = [self.let(f"{x} {sym} {y}", indent)
                for x, y in zip(_flatten(ea), _flatten(eb))]
        return _rebuild(_shape(ea if not isinstance(ea, _S) else eb),
                        iter(flat))

    def broadcast(self, a, b):
        def grid(v, like):
            if isinstance(v, _S):
                if isinstance(like, _V):
                    return _V([v.x] * len(like.e))
                return _M([[v.x] * len(like.r[0]) for _ in like.r])
            return v
        for v in (a, b):
            if not isinstance(v, (_S, _V, _M)):
                raise Unsupported("arithmetic on this value")
        if isinstance(a, _S):
            return grid(a, b), b
        if isinstance(b, _S):
            return a, grid(b, a)
        if _shape(a) != _shape(b):
            raise Unsupported("arrays of different shapes in one operation")
        return a, b

    def matmul(self, a, b, indent):
        self.gen.products = True
        if isinstance(a, _M) and isinstance(b, _V):
            m, n = len(a.r), len(a.r[0])
            if n != len(b.e):
                raise Unsupported("matrix and vector sizes differ")
            if m * n > _SMALL or n == 0:
                raise Unsupported("a large matrix product (BLAS sums)")
            out = []
            for i in range(m):  # _numba_compat.small_matmul's order
                acc = self.let(f"{a.r[i][0]} * {b.e[0]}", indent)
                for j in range(1, n):
                    prod = self.let(f"{a.r[i][j]} * {b.e[j]}", indent)
                    acc = self.let(f"{acc} + {prod}", indent)
                out.append(acc)
            return _V(out)
        if isinstance(a, _V) and isinstance(b, _M):
            # v @ B sums v[i] B[i, j] over i, as B.T @ v does (x * y == y * x)
            return self.matmul(_M([list(c) for c in zip(*b.r)]), a, indent)
        raise Unsupported("@ other than matrix times vector (BLAS sums)")

    def x_Compare(self, node, env, indent, scope):
        left = self.scalar(self.expr(node.left, env, indent, scope),
                           "a comparison")
        parts = []
        consts = []
        for op, right in zip(node.ops, node.comparators):
            if type(op) not in _CMPOPS:
                raise Unsupported(f"the comparison {type(op).__name__}")
            r = self.scalar(self.expr(right, env, indent, scope),
                            "a comparison")
            parts.append(f"({left.x} {_CMPOPS[type(op)]} {r.x})")
            if left.const is not None and r.const is not None:
                consts.append(_eval_cmp(_CMPOPS[type(op)], left.const,
                                       r.const))
            else:
                consts.append(None)
            left = r
        if all(c is not None for c in consts):
            value = all(consts)
            return _S(repr(value), const=value)
        return _S(self.let(" and ".join(parts), indent))

    def x_BoolOp(self, node, env, indent, scope):
        sym = " and " if isinstance(node.op, ast.And) else " or "
        items = [self.scalar(self.expr(v, env, indent, scope), "and/or")
                 for v in node.values]
        return _S(self.let(sym.join(f"({i.x})" for i in items), indent))

    def x_IfExp(self, node, env, indent, scope):
        cond = self.scalar(self.expr(node.test, env, indent, scope),
                           "a conditional expression")
        if cond.const is not None:
            return self.expr(node.body if cond.const else node.orelse, env,
                             indent, scope)
        # both sides are pure arithmetic here: evaluated in their branch
        mark = len(self.out)
        a = self.expr(node.body, env, indent + 1, scope)
        lines_a = self.out[mark:]
        del self.out[mark:]
        b = self.expr(node.orelse, env, indent + 1, scope)
        lines_b = self.out[mark:]
        del self.out[mark:]
        if isinstance(a, _O) or isinstance(b, _O) or _shape(a) != _shape(b):
            raise Unsupported("a conditional expression whose sides differ")
        names = [self.gen.temp() for _ in _flatten(a)]
        self.emit(f"if {cond.x}:", indent)
        self.out += lines_a
        for m, x in zip(names, _flatten(a)):
            self.emit(f"{m} = {x}", indent + 1)
        self.emit("else:", indent)
        self.out += lines_b
        for m, x in zip(names, _flatten(b)):
            self.emit(f"{m} = {x}", indent + 1)
        return _rebuild(_shape(a), iter(names))

    def x_Call(self, node, env, indent, scope):
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            raise Unsupported("a call with keywords or *args")
        f = self.expr(node.func, env, indent, scope)
        if not isinstance(f, _O):
            raise Unsupported("calling a value")
        args = [self.expr(a, env, indent, scope) for a in node.args]
        if f.kind == "builtin":
            return self.builtin(f.x, args, indent)
        if f.kind == "npfunc":
            return self.np_call(f.obj, args, indent, scope)
        if f.kind == "mathfunc":
            if f.obj not in _MATH_SCALAR:
                raise Unsupported(f"math.{f.obj}")
            xs = [self.scalar(a, f"math.{f.obj}").x for a in args]
            return _S(self.let(f"math.{f.obj}({', '.join(xs)})", indent))
        if f.kind == "method":
            fn = self.gen.methods[f.x]
            return self.helper(fn, [f.obj] + args, indent)
        if f.kind == "func":
            return self.helper(f.obj, args, indent)
        raise Unsupported(f"calling {f.x}")

    def builtin(self, name, args, indent):
        if name == "len":
            if len(args) != 1:
                raise Unsupported("len of several values")
            v = args[0]
            size = len(v.e) if isinstance(v, _V) else len(v.r) if \
                isinstance(v, _M) else len(v.items) if isinstance(v, _T) \
                else None
            if size is None:
                raise Unsupported("len of this value")
            return _S(str(size), const=size)
        if name in ("abs", "float") and len(args) == 1:
            s = self.scalar(args[0], name)
            return _S(self.let(f"{name}({s.x})", indent))
        if name in ("min", "max") and len(args) >= 2:
            xs = [self.scalar(a, name).x for a in args]
            return _S(self.let(f"{name}({', '.join(xs)})", indent))
        raise Unsupported(f"the builtin {name} here")

    def shape_arg(self, v):
        if isinstance(v, _S) and isinstance(v.const, int):
            return v.const
        if isinstance(v, _T) and all(isinstance(i, _S) and
                                     isinstance(i.const, int)
                                     for i in v.items):
            return tuple(i.const for i in v.items)
        raise Unsupported("an array size not known when the law is compiled")

    def np_call(self, name, args, indent, scope):
        if name in ("empty", "zeros") and len(args) == 1:
            return _fresh(self.shape_arg(args[0]), scope)
        if name in ("empty_like", "zeros_like") and len(args) == 1:
            v = args[0]
            if not isinstance(v, (_V, _M)):
                raise Unsupported(f"np.{name} of a scalar")
            return _fresh((len(v.e),) if isinstance(v, _V) else
                          (len(v.r), len(v.r[0])), scope)
        if name == "array" and len(args) == 1:
            v = args[0]
            if isinstance(v, _T) and all(isinstance(i, _S) for i in v.items):
                # np.array of numbers is float64 only if one of them is
                return _V([self.let(f"float({i.x})", indent)
                           for i in v.items], scope)
            if isinstance(v, _T) and v.items and all(
                    isinstance(i, _T) and all(isinstance(x, _S)
                                              for x in i.items)
                    for i in v.items):
                rows = [[self.let(f"float({x.x})", indent) for x in i.items]
                        for i in v.items]
                if len({len(r) for r in rows}) != 1:
                    raise Unsupported("a ragged np.array")
                return _M(rows, scope)
            raise Unsupported("np.array of something else than numbers")
        if name == "sum" and len(args) == 1:
            v = args[0]
            if isinstance(v, _S):
                return v
            if not isinstance(v, _V):
                # a matrix view (D.T) is summed in memory order by numba
                raise Unsupported("np.sum of something else than a vector")
            flat = v.e
            acc = "0.0"  # numba's np.sum: from zero, entry by entry
            for x in flat:
                acc = self.let(f"{acc} + {x}", indent)
            return _S(acc)
        if name == "dot" and len(args) == 2:
            return self.matmul(args[0], args[1], indent)
        if name in _NP_ELEMENTWISE and len(args) == 1:
            return self.elementwise(args[0], lambda x: f"np.{name}({x})",
                                    indent)
        raise Unsupported(f"np.{name}")

    def helper(self, fn, args, indent):
        if not isinstance(fn, types.FunctionType):
            raise Unsupported(f"calling {fn!r}")
        if all(isinstance(a, _S) or (isinstance(a, _O) and a.kind in
                                     ("expr", "call", "gains"))
               for a in args) and fn not in self.gen.methods.values():
            # only numbers in and (a tuple of) numbers out: called as it is
            alias = self.gen.alias(fn)
            return _O("call", self.let(
                f"{alias}({', '.join(a.x for a in args)})", indent))
        name, ret = self.gen.specialise(fn, args)
        flat = [x for a in args for x in _flatten(a)]
        call = self.let(f"{name}({', '.join(flat)})", indent)
        count = len(_flatten(_rebuild(ret, itertools.repeat("x"))))
        names = [self.let(f"{call}[{i}]", indent) for i in range(count)]
        out = _rebuild(ret, iter(names))
        if isinstance(out, (_V, _M)):
            out.owner = -1  # returned by a helper: may alias its argument
        return out


def _eval_int(sym, a, b):
    """An integer operation folded when generating (sizes, indices)."""
    return {"+": a + b, "-": a - b, "*": a * b}[sym]


def _eval_cmp(sym, a, b):
    """A comparison of constants folded when generating (``arm.n == 2``)."""
    return {"==": a == b, "!=": a != b, "<": a < b, "<=": a <= b,
            ">": a > b, ">=": a >= b}[sym]


class ScalarLaw:
    """The rewritten law: the source of its functions and the globals they need.

    Attributes
    ----------
    source : str
        Python source defining ``_scalar_torque`` and (with states)
        ``_scalar_rate`` and their helpers.
    globals : dict
        ``{alias: function}`` of the plain functions called as they are.
    n, nx : int
        Joints and controller states it was written for.
    names : list of str
        The generated functions, helpers first.
    has_rate : bool
        Whether the law has a rate function.
    exact : bool
        Whether plain Python must reproduce the law exactly (no matrix
        product, whose numpy sums may differ by an ulp).
    """

    def __init__(self, source, globals_, n, nx):
        self.source = source
        self.globals = globals_
        self.n = n
        self.nx = nx
        self.names = [line[4:line.index("(")] for line in source.splitlines()
                      if line.startswith("def ")]
        self.has_rate = "_scalar_rate" in self.names
        self.exact = False

    def namespace(self):
        """Execute the source in plain Python: ``{'_scalar_torque': ...}``."""
        ns = {"np": np, "math": math, **self.globals}
        exec(compile(self.source, "<manipctl scalar law>", "exec"), ns)  # noqa: S102
        return ns


def _top(gen, fn, name, n, nx, expect):
    """Rewrite a law's torque or rate function (the nine contract arguments)."""
    body = _Function(gen, fn, name, top=True)
    if len(body.param_names) != 9:
        raise Unsupported(f"{fn.__name__} does not take the nine arguments "
                          "of a law")
    names = body.param_names
    values = []
    for i, pname in enumerate(names):
        if i == 0:
            values.append(_S(pname))
        elif i <= 5:
            values.append(_V([f"{pname}[{j}]" for j in range(n)]))
        elif i == 6:
            values.append(_V([f"{pname}[{j}]" for j in range(nx)]))
        elif i == 7:
            values.append(_O("gains", pname))
        else:
            values.append(_O("arm", pname))
    shape = body.run(values, names)
    if shape != ("v", expect):
        raise Unsupported(f"{fn.__name__} does not return a vector of "
                          f"{expect} entries")


def scalarize(law, n, methods, nx=None):
    """The scalar form of `law` for an arm of `n` joints, or :class:`Unsupported`.

    Parameters
    ----------
    law : ControlLaw
        The law.
    n : int
        Number of joints, fixed for the generated code.
    methods : dict
        ``{name: function}`` of the controller's arm model (plain Python
        method bodies, ``self`` first).
    nx : int, optional
        Controller states (default ``law.n_states(n)``).

    Returns
    -------
    ScalarLaw

    Raises
    ------
    Unsupported
        What the rewrite does not cover, in one line.
    """
    nx = law.n_states(n) if nx is None else nx
    fields = type(law.gains_tuple(law.default_gains))._fields
    gen = _Generator(n, methods, fields)
    _top(gen, law.torque, "_scalar_torque", n, nx, n)
    if law.rate_function is not None:
        _top(gen, law.rate_function, "_scalar_rate", n, nx, nx)
    form = ScalarLaw("\n\n\n".join(gen.functions) + "\n", dict(gen.globals),
                     n, nx)
    form.exact = not gen.products
    return form


def check(scalar, law, arm, samples=4, seed=0):
    """Whether the scalar form computes the law's floats (in plain Python).

    Equal entries; within ``_CHECK_RTOL`` only for a law with a matrix
    product, which numpy's ``@`` may sum differently from compiled code.

    Parameters
    ----------
    scalar : ScalarLaw
        From :func:`scalarize`.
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
        None if every entry is equal; else what differed.
    """
    ns = scalar.namespace()
    k = law.gains_tuple(law.default_gains)
    rng = np.random.default_rng(seed)
    n, nx = scalar.n, scalar.nx
    with np.errstate(all="ignore"):
        for _ in range(samples):
            t = float(rng.uniform(0, 10))
            vecs = [rng.normal(size=n) for _ in range(5)]
            xc = rng.normal(size=nx)
            pairs = [(law.torque, ns["_scalar_torque"])]
            if law.rate_function is not None:
                pairs.append((law.rate_function, ns["_scalar_rate"]))
            for own, rewritten in pairs:
                try:
                    want = np.asarray(own(t, *vecs, xc, k, arm), dtype=float)
                    got = np.asarray(rewritten(t, *vecs, xc, k, arm),
                                     dtype=float)
                except Exception as exc:  # noqa: BLE001 - any failure: no
                    return (f"{own.__name__} or its scalar form failed: "
                            f"{type(exc).__name__}: {exc}")
                rtol = 0.0 if scalar.exact else _CHECK_RTOL
                scale = np.maximum(np.abs(want), 1.0)
                if want.shape != got.shape or not np.all(
                        (np.abs(want - got) <= rtol * scale)
                        | (want == got) | (np.isnan(want) & np.isnan(got))):
                    return (f"{own.__name__} differs from its scalar form "
                            f"at t = {t:.3g}")
    return None

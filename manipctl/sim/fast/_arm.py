"""Arm models as numba objects: what ``arm`` is inside compiled law code.

A law calls ``arm.mass(q)``, ``arm.coriolis(q, dq)``, ``arm.gravity(q)``,
``arm.computed_torque(q, dq, w, v)``, ``arm.acceleration(q, dq, f)`` and
reads ``arm.n``.  Compiled, ``arm`` is a named tuple for the 2-link arm
(:class:`TwoLinkArm`) and a numba *structref* for a planar or a serial arm;
their methods call the kernels the arm models' own methods call (those of
:mod:`manipctl.model.two_link`, :mod:`manipctl.model._derive`,
:mod:`manipctl.model.serial`): one source of the dynamics.  Their types are
attributes of this module, so numba caches them on disk.  Without numba the
same methods run as plain Python classes.
"""

from __future__ import annotations

import re
from typing import NamedTuple

import numpy as np

from ...model import planar as _pl
from ...model import serial as _sr
from ...model import two_link as _tl
from ...model.two_link import (accel_terms, coriolis_apply_terms,
                               gravity_terms, mass_terms)
from ._numba_compat import HAVE_NUMBA, unowned

if HAVE_NUMBA:
    from numba import typeof
    from numba.core import types
    from numba.experimental import structref
    from numba.extending import overload, overload_method, register_jitable

#: Every function registered with ``register_jitable`` (once each).
_JITABLE = set()


def _register(fns):
    """Register each of `fns` with ``register_jitable`` unless it is already."""
    for fn in fns:
        if fn not in _JITABLE:
            # called, not inlined at numba IR level (numba's default): the
            # generated planar kernels are long, and every call site would
            # re-type them
            register_jitable(inline="never")(fn)
            _JITABLE.add(fn)


def _overload_methods(typ, methods, cls=None):
    # on instances of `cls` only, if given (named tuples share one numba
    # type class); numba requires a typer's parameters to be its method's
    for name, fn in methods.items():
        ns = {"fn": fn, "cls": cls}
        exec(f"def typer(self, {_SIGNATURES[name][0]}):\n"  # noqa: S102
             "    if cls is None or getattr(self, 'instance_class', None) is cls:"
             "\n        return fn\n", ns)
        overload_method(typ, name)(ns["typer"])


# -- the 2-link arm: a named tuple, methods on the scalar kernels ------------

class TwoLinkArm(NamedTuple):
    """The 2-link arm as compiled code sees it: constants ``k``, joints ``n``.

    A named tuple, passed by value: numba counts no references for it or
    its constants (a structref holding an array cost two atomic reference
    counts per method call and argument passed, more than the 2 x 2
    arithmetic).  Its methods run the scalar kernels of
    :mod:`manipctl.model.two_link`: compiled, as plain Python, or traced
    (:mod:`._trace`) into a law's scalar form.

    Parameters
    ----------
    k : tuple of float or ndarray
        The lumped constants (:meth:`ArmParams.constants`).
    n : int
        Number of joints (2).
    """

    k: tuple
    n: int

    def mass(self, q):
        d11, d12, d22 = mass_terms(self.k, q[1])
        D = np.empty((2, 2))
        D[0, 0], D[0, 1], D[1, 0], D[1, 1] = d11, d12, d12, d22
        return D

    def coriolis(self, q, dq):
        # the columns C e1, C e2 from the kernel that applies C to a vector
        c11, c21 = coriolis_apply_terms(self.k, q[1], dq[0], dq[1], 1.0, 0.0)
        c12, c22 = coriolis_apply_terms(self.k, q[1], dq[0], dq[1], 0.0, 1.0)
        C = np.empty((2, 2))
        C[0, 0], C[0, 1], C[1, 0], C[1, 1] = c11, c12, c21, c22
        return C

    def gravity(self, q):
        G = np.empty(2)
        G[0], G[1] = gravity_terms(self.k, q[0], q[1])
        return G

    def computed_torque(self, q, dq, w, v):
        d11, d12, d22 = mass_terms(self.k, q[1])
        c1, c2 = coriolis_apply_terms(self.k, q[1], dq[0], dq[1], w[0], w[1])
        g1, g2 = gravity_terms(self.k, q[0], q[1])
        out = np.empty(2)
        out[0] = d11 * v[0] + d12 * v[1] + c1 + g1
        out[1] = d12 * v[0] + d22 * v[1] + c2 + g2
        return out

    def acceleration(self, q, dq, f):
        a = np.empty(2)
        a[0], a[1] = accel_terms(self.k, q[0], q[1], dq[0], dq[1], f[0], f[1])
        return a

    def acceleration_into(self, q, dq, f, out):
        # the integrator's own call: the same kernel, no allocation
        out[0], out[1] = accel_terms(self.k, q[0], q[1], dq[0], dq[1], f[0],
                                     f[1])


#: Every compiled arm's methods: parameters after ``self``, dimensions of the
#: array returned (0: they fill the integrator's ``out``, allocating nothing).
_SIGNATURES = {"mass": ("q", 2), "coriolis": ("q, dq", 2), "gravity": ("q", 1),
               "computed_torque": ("q, dq, w, v", 1),
               "acceleration": ("q, dq, f", 1),
               "acceleration_into": ("q, dq, f, out", 0)}

#: The 2-link arm's methods as plain functions (``self`` first).
_METHODS = {name: getattr(TwoLinkArm, name) for name in _SIGNATURES}


def _make_two_link(P, o, m, n):
    # the 5 lumped constants as a tuple of floats (see TwoLinkArm)
    return TwoLinkArm((P[o], P[o + 1], P[o + 2], P[o + 3], P[o + 4]), n)


if HAVE_NUMBA:
    _register((_tl.mass_terms, _tl.coriolis_vector_terms,
               _tl.coriolis_apply_terms, _tl.gravity_terms, _tl.accel_terms,
               _tl.solve_mass_terms))
    register_jitable(_make_two_link)
    _overload_methods(types.NamedTuple, _METHODS, TwoLinkArm)


# -- the planar and serial arms: structrefs, methods on the array kernels ----

def _kernel_methods(kernels, n, tail=""):
    """The methods ``name: kernel(self.k, <params><extra>, out<tail>)``.

    `kernels` maps each name to ``(kernel, extra)``; ``out`` is made of `n`
    or `n` x `n` (source: ``"3"``, ``"self.n"``) unless the method takes it.
    The kernel is in a closure cell (a constant to numba).
    """
    methods = {}
    for name, (kernel, extra) in kernels.items():
        params, dims = _SIGNATURES[name]
        body = [f"kernel(self.k, {params}{extra}{tail})"]
        if dims:
            shape = n if dims == 1 else f"({n}, {n})"
            body = [f"out = np.empty({shape})",
                    f"kernel(self.k, {params}{extra}, out{tail})", "return out"]
        ns = {"np": np, "__name__": __name__}
        exec(f"def make(kernel):\n    def {name}(self, {params}):\n"  # noqa: S102
             + "".join(f"        {line}\n" for line in body)
             + f"    return {name}\n", ns)
        methods[name] = ns["make"](kernel)
    return methods


def _unliteral(self, fields):
    # a field's type is its value's, never a literal (n=3 is an int64)
    return tuple((f, types.unliteral(t)) for f, t in fields)


def _struct_class(name, fields, methods):
    """The class ``name(*fields)`` with `methods`: a structref proxy.

    It and its numba type ``<name>Type`` are module attributes: numba's disk
    cache finds them by name in a new process.  Without numba, a plain class.
    """
    if not HAVE_NUMBA:
        def __init__(self, *values):
            self.__dict__.update(zip(fields, values))
        cls = type(name, (), {"__init__": __init__, "__module__": __name__,
                              **methods})
    else:
        typ = type(f"{name}Type", (types.StructRef,),
                   {"preprocess_fields": _unliteral, "__module__": __name__})
        structref.register(typ)
        globals()[typ.__name__] = typ
        cls = type(name, (structref.StructRefProxy,), {"__module__": __name__})
        structref.define_proxy(cls, typ, list(fields))
        _overload_methods(typ, methods)
    globals()[name] = cls
    return cls


def _planar_methods(K):
    """The methods of the planar arm of ``K.N`` links, on its kernels `K`."""
    n = K.N
    mass_k, coriolis_k, gravity_k = K.mass_k, K.coriolis_k, K.gravity_k

    def computed_torque(self, q, dq, w, v):
        D = np.empty((n, n))
        C = np.empty((n, n))
        out = np.empty(n)
        mass_k(self.k, q, D)
        coriolis_k(self.k, q, dq, C)
        gravity_k(self.k, q, out)
        for i in range(n):   # (D v + C w) + G, as the Python method sums
            dv = 0.0
            cw = 0.0
            for j in range(n):
                dv += D[i, j] * v[j]
                cw += C[i, j] * w[j]
            out[i] = dv + cw + out[i]
        return out

    return {"computed_torque": computed_torque, **_kernel_methods(
        {"mass": (mass_k, ""), "coriolis": (coriolis_k, ""),
         "gravity": (gravity_k, ""), "acceleration": (K.acceleration_k, ""),
         "acceleration_into": (K.acceleration_k, "")}, str(n))}


def planar_class(n):
    """The class ``PlanarArm<n>(k, n)`` of a planar arm of `n` links.

    Made on first use, with its maker (:func:`kind_maker`).
    """
    n = int(n)
    kind = f"planar{n}"
    if kind not in _CLASSES:
        K = _pl.generated_kernels(n)
        if HAVE_NUMBA:
            _register(getattr(K, f) for f in _pl.KERNEL_NAMES)
        cls = _struct_class(f"PlanarArm{n}", ("k", "n"), _planar_methods(K))

        def make(P, o, m, joints):
            return cls(P[o:o + m].copy(), joints)

        if HAVE_NUMBA:
            register_jitable(make)
        _CLASSES[kind], _MAKERS[kind] = cls, make
    return _CLASSES[kind]


def __getattr__(name):
    # PlanarArm<n>Type / PlanarArm<n>: made on first use (numba's cache
    # loader asks for them by name in a new process)
    m = re.fullmatch(r"PlanarArm(\d+)(Type)?", name)
    if m:
        planar_class(int(m.group(1)))
        if name in globals():
            return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# The spatial serial arm: one class for every serial chain, since the kernels
# of manipctl.model.serial loop over the joints the constants describe.  The
# constants travel in the packed row P, copied into the object when a run
# starts (a warm cache never holds a stale arm), with the kernels' scratch
# arrays (serial.workspace): the inner loop allocates only what a method
# returns.

def _serial_methods():
    """The compiled serial arm's method bodies (``self.k``, ``.n``, ``.ws``)."""
    rnea_w = _sr.rnea_w

    def gravity(self, q):
        ws = self.ws
        z = ws[11]   # the workspace's zero vector: no velocity, no accel.
        out = np.empty(self.n)
        rnea_w(self.k, q, z, z, z, 1.0, out, ws)
        return out

    # computed_torque: D v + C(q, dq) w + G in one Newton--Euler pass, as
    # SerialArm does
    return {"gravity": gravity, **_kernel_methods(
        {"mass": (_sr.crba_w, ""), "coriolis": (_sr.coriolis_w, ""),
         "computed_torque": (rnea_w, ", 1.0"),
         "acceleration": (_sr.acceleration_w, ""),
         "acceleration_into": (_sr.acceleration_w, "")}, "self.n", ", self.ws")}


_SERIAL_METHODS = _serial_methods()

if HAVE_NUMBA and _sr.register_jitable():
    # the kernels numba may call, registered once by their own module
    _JITABLE.update(_sr.JITABLE)

#: The serial arm compiled: constants ``k`` (:meth:`SerialArm.constants`),
#: joints ``n``, scratch ``ws``; ``k`` and ``ws`` borrowed from ``own``.
SerialChain = _struct_class("SerialChain", ("k", "n", "ws", "own"),
                            _SERIAL_METHODS)


def _lend(k, ws):
    """`k` and the arrays of `ws` as arrays that count no references.

    numba counts a reference (an atomic increment and decrement) for every
    array it reads from the object or passes down a call: the constants and
    13 scratch arrays passed down two or three calls made about 100 counts
    per right-hand side, 15-20 % of a Panda's kernels (measured).  Borrowed
    arrays (:func:`._numba_compat.unowned`) skip the count; the object keeps
    the owned ones (``own``).  Plain Python gets `k` and `ws` themselves.
    """
    return k, ws


def _make_serial(P, o, m, n):
    # a copy of the arm's constants (the row P may be a sweep's shared
    # matrix) and a fresh workspace: one per run, so prange runs share none
    k = P[o:o + m].copy()
    ws = _sr.workspace(n)
    lk, lws = _lend(k, ws)
    return SerialChain(lk, n, lws, (k, ws))


if HAVE_NUMBA:
    @overload(_lend)
    def _lend_numba(k, ws):
        # one unowned() per entry of the workspace tuple, however many
        items = "".join(f"unowned(ws[{i}]), " for i in range(len(ws)))
        ns = {"unowned": unowned}
        exec(f"def impl(k, ws):\n    return unowned(k), ({items})\n",  # noqa: S102
             ns)
        return ns["impl"]

    register_jitable(_make_serial)


# -- the kinds ----------------------------------------------------------------

#: The compiled class and maker of each kind (planar ones added on first use).
_CLASSES = {"two_link": TwoLinkArm, "serial": SerialChain}
_MAKERS = {"two_link": _make_two_link, "serial": _make_serial}


def arm_kind(arm):
    """The compiled form of `arm`: ``'two_link'``, ``'planar<n>'``, ``'serial'``.

    Parameters
    ----------
    arm : arm model

    Returns
    -------
    str or None
        None for an arm without a compiled form.
    """
    if type(arm) is _tl.ArmParams:
        return "two_link"
    if type(arm) is _pl.PlanarArm:
        return f"planar{arm.n}"
    return "serial" if type(arm) is _sr.SerialArm else None


def _links(kind):
    # the n of 'planar<n>' (None for another kind)
    return int(kind[len("planar"):]) if kind.startswith("planar") else None


def kind_class(kind):
    """The class of the compiled object of an arm kind (see :func:`arm_kind`)."""
    return _CLASSES.get(kind) or planar_class(_links(kind))


def kind_maker(kind):
    """How compiled code (or plain Python) builds the arm of a kind.

    ``make(P, offset, m, n)``: the arm of the ``m`` constants
    ``P[offset:offset + m]`` and ``n`` joints.
    """
    kind_class(kind)   # a planar kind's class and maker, made on first use
    return _MAKERS[kind]


def scalar_model(kind):
    """``(n, methods, arm)`` of a kind for the tracer (:mod:`._trace`), or None.

    The joints, fixed for the kind; the plain Python method bodies
    (``self`` first); the default arm, to check the trace with.  None for
    the planar and serial arms (compiled for any number of joints).
    """
    if kind != "two_link":
        return None
    return 2, dict(_METHODS), TwoLinkArm(
        tuple(float(c) for c in _tl.ArmParams().constants()), 2)


def kind_key(kind):
    """What an arm kind's code depends on beyond the package's sources (str).

    A planar arm's generated kernels; a serial arm's numbers are in the
    packed row, not in the code.
    """
    n = _links(kind)
    return kind if n is None else \
        f"planar n={n} key={_pl.generated_kernels(n).KEY}"


def model_type(kind):
    """The numba type of the arm :func:`kind_maker` builds (None without numba).

    Read from one built in Python; part of the law's function type
    (:func:`._numba_compat.law_function_type`).
    """
    if not HAVE_NUMBA:
        return None
    n = _links(kind) or 2
    return typeof(kind_maker(kind)(np.zeros(5), 0, 5, np.int64(n)))

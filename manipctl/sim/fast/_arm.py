"""Arm models as numba objects: what ``arm`` is inside compiled law code.

A control law calls ``arm.mass(q)``, ``arm.coriolis(q, dq)``,
``arm.gravity(q)``, ``arm.acceleration(q, dq, f)`` and reads ``arm.n``.  In
the fast engine ``arm`` of the 2-link arm is a named tuple of the arm's
constants (:meth:`ArmParams.constants`) and its joint count (passed by value:
no reference counting in the inner loop); a planar arm's and a spatial
serial arm's are numba *structrefs*.  Their methods are compiled
from the very kernels the arm models' own methods call -- the scalar kernels
of :mod:`manipctl.model.two_link`, the generated ones of
:mod:`manipctl.model._derive`, the Newton--Euler and CRBA kernels of
:mod:`manipctl.model.serial` (registered with
``numba.extending.register_jitable``: one source of the dynamics).  A
type defined in an importable module caches on disk.

Without numba the same method bodies run as a plain Python class.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...model import serial as _sr
from ...model import two_link as _tl
from ...model.two_link import (accel_terms, coriolis_apply_terms,
                               gravity_terms, mass_terms)
from ._kernels import HAVE_NUMBA

_JITABLE = set()

#: The scalar kernels compiled code may call (one source each).
KERNELS = (_tl.mass_terms, _tl.coriolis_vector_terms,
           _tl.coriolis_apply_terms, _tl.gravity_terms, _tl.accel_terms,
           _tl.solve_mass_terms)


# -- the method bodies (plain Python; compiled by numba unchanged) ----------

def _mass(self, q):
    d11, d12, d22 = mass_terms(self.k, q[1])
    D = np.empty((2, 2))
    D[0, 0] = d11
    D[0, 1] = d12
    D[1, 0] = d12
    D[1, 1] = d22
    return D


def _coriolis(self, q, dq):
    # the columns C e1, C e2 from the kernel that applies C to a vector
    c11, c21 = coriolis_apply_terms(self.k, q[1], dq[0], dq[1], 1.0, 0.0)
    c12, c22 = coriolis_apply_terms(self.k, q[1], dq[0], dq[1], 0.0, 1.0)
    C = np.empty((2, 2))
    C[0, 0] = c11
    C[0, 1] = c12
    C[1, 0] = c21
    C[1, 1] = c22
    return C


def _gravity(self, q):
    g1, g2 = gravity_terms(self.k, q[0], q[1])
    G = np.empty(2)
    G[0] = g1
    G[1] = g2
    return G


def _computed_torque(self, q, dq, w, v):
    d11, d12, d22 = mass_terms(self.k, q[1])
    c1, c2 = coriolis_apply_terms(self.k, q[1], dq[0], dq[1], w[0], w[1])
    g1, g2 = gravity_terms(self.k, q[0], q[1])
    out = np.empty(2)
    out[0] = d11 * v[0] + d12 * v[1] + c1 + g1
    out[1] = d12 * v[0] + d22 * v[1] + c2 + g2
    return out


def _acceleration(self, q, dq, f):
    a1, a2 = accel_terms(self.k, q[0], q[1], dq[0], dq[1], f[0], f[1])
    a = np.empty(2)
    a[0] = a1
    a[1] = a2
    return a


def _acceleration_into(self, q, dq, f, out):
    # the integrator's own call: the same kernel, no allocation
    a1, a2 = accel_terms(self.k, q[0], q[1], dq[0], dq[1], f[0], f[1])
    out[0] = a1
    out[1] = a2


_METHODS = {"mass": _mass, "coriolis": _coriolis, "gravity": _gravity,
            "computed_torque": _computed_torque,
            "acceleration": _acceleration,
            "acceleration_into": _acceleration_into}


class TwoLinkArm(NamedTuple):
    """The 2-link arm as compiled code sees it: constants ``k``, joints ``n``.

    A named tuple, passed by value: numba counts no references for it or
    for its constants (a numba structref holding an array, the earlier
    form, cost two atomic reference counts per method call and argument
    passed, more than the 2 x 2 arithmetic of the methods).  Its methods
    ``mass``, ``coriolis``, ``gravity``, ``computed_torque``,
    ``acceleration`` and ``acceleration_into`` run the scalar kernels of
    :mod:`manipctl.model.two_link` (compiled: registered on the named tuple
    types for this class only; plain Python without numba).

    Parameters
    ----------
    k : tuple of float or ndarray
        The lumped constants (:meth:`ArmParams.constants`).
    n : int
        Number of joints (2).
    """

    k: tuple
    n: int

    mass = _mass
    coriolis = _coriolis
    gravity = _gravity
    computed_torque = _computed_torque
    acceleration = _acceleration
    acceleration_into = _acceleration_into


if HAVE_NUMBA:
    from numba.core import types
    from numba.experimental import structref
    from numba.extending import overload_method, register_jitable

    for _f in KERNELS:
        register_jitable(_f)
        _JITABLE.add(_f)

    def _typer(fn, cls=None):
        # an overload typer with the parameters of `fn`, returning `fn`
        # (only for instances of `cls`, if given: named tuples share one
        # numba type class)
        import inspect
        names = list(inspect.signature(fn).parameters)
        params = ", ".join(names)
        ns = {"_fn": fn, "_cls": cls}
        guard = "" if cls is None else (
            f"    if getattr({names[0]}, 'instance_class', None) is not _cls:"
            "\n        return None\n")
        exec(f"def typer({params}):\n{guard}    return _fn\n",  # noqa: S102
             ns)
        return ns["typer"]

    for _name, _fn in _METHODS.items():
        for _tuple_type in (types.NamedTuple, types.NamedUniTuple):
            overload_method(_tuple_type, _name)(_typer(_fn, TwoLinkArm))


def _make_two_link(P, o, m, n):
    # the 5 lumped constants as a tuple of floats (see TwoLinkArm)
    return TwoLinkArm((P[o], P[o + 1], P[o + 2], P[o + 3], P[o + 4]), n)


if HAVE_NUMBA:
    register_jitable(_make_two_link)


# -- the planar n-link arm: methods on the generated kernels -----------------
#
# One numba type per number of links n: its methods call the plain-float
# kernels that manipctl.model._derive generated for that n (the very
# functions PlanarArm's own methods call; registered with register_jitable,
# so the compiled engine carries no copy of D, C, G).  The types are module
# attributes ``PlanarArm<n>Type`` created on first use (module __getattr__),
# so numba's on-disk cache finds them again by name in a new process.

def _planar_methods(K):
    """The method bodies of the planar arm of ``K.N`` links (closures)."""
    n = K.N
    mass_k, coriolis_k = K.mass_k, K.coriolis_k
    gravity_k, acceleration_k = K.gravity_k, K.acceleration_k

    def _p_mass(self, q):
        out = np.empty((n, n))
        mass_k(self.k, q, out)
        return out

    def _p_coriolis(self, q, dq):
        out = np.empty((n, n))
        coriolis_k(self.k, q, dq, out)
        return out

    def _p_gravity(self, q):
        out = np.empty(n)
        gravity_k(self.k, q, out)
        return out

    def _p_computed_torque(self, q, dq, w, v):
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

    def _p_acceleration(self, q, dq, f):
        out = np.empty(n)
        acceleration_k(self.k, q, dq, f, out)
        return out

    def _p_acceleration_into(self, q, dq, f, out):
        acceleration_k(self.k, q, dq, f, out)

    return {"mass": _p_mass, "coriolis": _p_coriolis, "gravity": _p_gravity,
            "computed_torque": _p_computed_torque,
            "acceleration": _p_acceleration,
            "acceleration_into": _p_acceleration_into}


_PLANAR = {}


def planar_class(n):
    """The compiled object standing for a planar arm of `n` links.

    Parameters
    ----------
    n : int
        Number of links.

    Returns
    -------
    type
        A class ``PlanarArm<n>(k, n)`` (a numba structref proxy; a plain
        Python class without numba) whose methods run the generated
        kernels of :mod:`manipctl.model._derive`.
    """
    n = int(n)
    cls = _PLANAR.get(n)
    if cls is not None:
        return cls
    from ...model import planar
    K = planar.generated_kernels(n)
    methods = _planar_methods(K)
    name = f"PlanarArm{n}"
    if HAVE_NUMBA:
        for fname in planar.KERNEL_NAMES:
            fn = getattr(K, fname)
            if fn not in _JITABLE:
                # called, not inlined at numba IR level: the generated
                # kernels are long and every call site would re-type them
                register_jitable(inline="never")(fn)
                _JITABLE.add(fn)

        def preprocess_fields(self, fields):
            return tuple((f, types.unliteral(t)) for f, t in fields)

        typ = type(f"{name}Type", (types.StructRef,),
                   {"preprocess_fields": preprocess_fields,
                    "__module__": __name__})
        typ.__qualname__ = f"{name}Type"
        globals()[typ.__name__] = typ
        structref.register(typ)

        def __new__(c, k, n):
            return structref.StructRefProxy.__new__(c, k, n)

        cls = type(name, (structref.StructRefProxy,),
                   {"__new__": __new__, "__module__": __name__})
        cls.__qualname__ = name
        globals()[name] = cls
        structref.define_proxy(cls, typ, ["k", "n"])
        for mname, fn in methods.items():
            overload_method(typ, mname)(_typer(fn))
    else:  # pragma: no cover - without numba
        def __init__(self, k, n):
            self.k = k
            self.n = n
        ns = {"__init__": __init__, "__module__": __name__}
        ns.update(methods)
        cls = type(name, (), ns)
        globals()[name] = cls
    _PLANAR[n] = cls
    return cls


def __getattr__(name):
    # PlanarArm<n>Type / PlanarArm<n>: made on first use (numba's cache
    # loader asks for them by name in a new process)
    import re
    m = re.fullmatch(r"PlanarArm(\d+)(Type)?", name)
    if m:
        planar_class(int(m.group(1)))
        if name in globals():
            return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# -- the spatial serial arm: methods on the Newton--Euler / CRBA kernels ------
#
# One numba type for every serial chain (any n, any mix of revolute and
# prismatic joints): the kernels of manipctl.model.serial loop over the
# joints that the constants themselves describe (n, each joint's type, axis,
# placement and inertia), so the compiled code does not depend on the arm.
# The constants travel in the packed row P (the Layout's model and plant
# slots), copied into the object when a run starts: a warm cache can never
# hold a stale arm.  The object also keeps the kernels' scratch arrays
# (serial.workspace), so the inner loop allocates only what a method
# returns.  The type is a module attribute, found again by numba's on-disk
# cache in a new process.

#: The arm kind of every :class:`~manipctl.model.serial.SerialArm`.
SERIAL = "serial"


def _serial_methods():
    """The compiled serial arm's method bodies (``self.k``, ``.n``, ``.ws``)."""
    rnea_w, crba_w = _sr.rnea_w, _sr.crba_w
    coriolis_w, acceleration_w = _sr.coriolis_w, _sr.acceleration_w

    def _s_mass(self, q):
        out = np.empty((self.n, self.n))
        crba_w(self.k, q, out, self.ws)
        return out

    def _s_coriolis(self, q, dq):
        out = np.empty((self.n, self.n))
        coriolis_w(self.k, q, dq, out, self.ws)
        return out

    def _s_gravity(self, q):
        ws = self.ws
        z = ws[11]   # the workspace's zero vector: no velocity, no accel.
        out = np.empty(self.n)
        rnea_w(self.k, q, z, z, z, 1.0, out, ws)
        return out

    def _s_computed_torque(self, q, dq, w, v):
        # D v + C(q, dq) w + G in one Newton--Euler pass, as SerialArm does
        out = np.empty(self.n)
        rnea_w(self.k, q, dq, w, v, 1.0, out, self.ws)
        return out

    def _s_acceleration(self, q, dq, f):
        out = np.empty(self.n)
        acceleration_w(self.k, q, dq, f, out, self.ws)
        return out

    def _s_acceleration_into(self, q, dq, f, out):
        # the integrator's own call: nothing allocated
        acceleration_w(self.k, q, dq, f, out, self.ws)

    return {"mass": _s_mass, "coriolis": _s_coriolis, "gravity": _s_gravity,
            "computed_torque": _s_computed_torque,
            "acceleration": _s_acceleration,
            "acceleration_into": _s_acceleration_into}


_SERIAL_METHODS = _serial_methods()


def _serial_class():
    """The compiled serial arm class ``SerialChain(k, n, ws, own)``."""
    if not HAVE_NUMBA:
        def __init__(self, k, n, ws, own):
            self.k = k
            self.n = n
            self.ws = ws
            self.own = own
        ns = {"__init__": __init__, "__module__": __name__,
              "__qualname__": "SerialChain"}
        ns.update(_SERIAL_METHODS)
        return type("SerialChain", (), ns)
    if _sr.register_jitable():
        # the kernels numba may call, registered once by their own module
        _JITABLE.update(_sr.JITABLE)

    def __new__(cls, k, n, ws, own):
        return structref.StructRefProxy.__new__(cls, k, n, ws, own)

    cls = type("SerialChain", (structref.StructRefProxy,),
               {"__new__": __new__, "__module__": __name__})
    structref.define_proxy(cls, SerialChainType, ["k", "n", "ws", "own"])
    for mname, fn in _SERIAL_METHODS.items():
        overload_method(SerialChainType, mname)(_typer(fn))
    return cls


if HAVE_NUMBA:
    @structref.register
    class SerialChainType(types.StructRef):
        """numba type of :data:`SerialChain` (``k``, ``n``, ``ws``, ``own``)."""

        def preprocess_fields(self, fields):
            return tuple((f, types.unliteral(t)) for f, t in fields)


#: The serial arm as compiled code sees it: the arm's constants ``k``
#: (:meth:`SerialArm.constants`), its joints ``n`` and the kernels' scratch
#: ``ws`` (:func:`manipctl.model.serial.workspace`), both borrowed from
#: ``own`` (see :func:`_lend`); its methods call the ``_w`` kernels of
#: :mod:`manipctl.model.serial` (a numba structref; a plain class without
#: numba).
SerialChain = _serial_class()


_workspace = _sr.workspace


def _lend(k, ws):
    """`k` and the arrays of `ws` as arrays that count no references.

    numba counts a reference (an atomic increment and decrement) for every
    array it reads from the object or passes down a call; the kernels pass
    the constants and the 13 scratch arrays down two or three calls, about
    100 counts per right-hand side, 15-20 % of a Panda's kernels (measured).
    Borrowed arrays (:func:`~manipctl.sim.fast._numba_compat.unowned`) skip
    the count; the object keeps the owned ones (``own``), so they outlive
    every use.  Plain Python (and numba's typing of an arm built in Python)
    gets `k` and `ws` themselves.
    """
    return k, ws


if HAVE_NUMBA:
    from numba.extending import overload

    from ._numba_compat import unowned

    @overload(_lend)
    def _lend_numba(k, ws):
        # one unowned() per entry of the workspace tuple, however many
        items = "".join(f"unowned(ws[{i}]), " for i in range(len(ws)))
        ns = {"unowned": unowned}
        exec(f"def impl(k, ws):\n    return unowned(k), ({items})\n",  # noqa: S102
             ns)
        return ns["impl"]


def _make_serial(P, o, m, n):
    # a copy of the arm's constants (the row P may be a sweep's shared
    # matrix) and a fresh workspace: one per run, so prange runs share none
    k = P[o:o + m].copy()
    ws = _workspace(n)
    lk, lws = _lend(k, ws)
    return SerialChain(lk, n, lws, (k, ws))


if HAVE_NUMBA:
    register_jitable(_make_serial)


def _serial_kind(arm):
    """``'serial'`` for a :class:`~manipctl.model.serial.SerialArm`, or None."""
    return SERIAL if type(arm) is _sr.SerialArm else None


def arm_kind(arm):
    """The compiled form of `arm`: ``'two_link'``, ``'planar<n>'``, ``'serial'``.

    Parameters
    ----------
    arm : arm model
        An arm model.

    Returns
    -------
    str or None
    """
    if type(arm) is _tl.ArmParams:
        return "two_link"
    from ...model.planar import PlanarArm
    if type(arm) is PlanarArm:
        return f"planar{arm.n}"
    return _serial_kind(arm)


def kind_class(kind):
    """The class of the compiled object of an arm kind (see :func:`arm_kind`)."""
    if kind == "two_link":
        return TwoLinkArm
    if kind == SERIAL:
        return SerialChain
    return planar_class(int(kind[len("planar"):]))


_MAKERS = {}


def kind_maker(kind):
    """How compiled code builds the arm of a kind from the packed row.

    ``make(P, offset, m, n)``: the arm of the ``m`` constants
    ``P[offset:offset + m]`` and ``n`` joints (registered with numba, so
    compiled callers call it; plain Python too).
    """
    if kind == "two_link":
        return _make_two_link
    if kind == SERIAL:
        return _make_serial
    make = _MAKERS.get(kind)
    if make is None:
        cls = kind_class(kind)

        def make(P, o, m, n):
            return cls(P[o:o + m].copy(), n)

        if HAVE_NUMBA:
            register_jitable(make)
        _MAKERS[kind] = make
    return make


def scalar_model(kind):
    """The controller's model of a kind as the scalar rewrite needs it, or None.

    ``(n, methods, arm)``: the joints, fixed for the kind; the plain Python
    method bodies (``self`` first); the default arm as plain Python, for
    checking the rewrite.  None for a kind whose compiled methods serve any
    number of joints (the planar and serial arms).
    """
    if kind != "two_link":
        return None
    arm = TwoLinkArm(k=tuple(float(c) for c in _tl.ArmParams().constants()),
                     n=2)
    return 2, dict(_METHODS), arm


def kind_key(kind):
    """What an arm kind's compiled code depends on beyond the package (str).

    The package's sources are in every cache key (their digest): this adds
    the generated planar kernels' key.
    """
    if kind in ("two_link", SERIAL):
        # a serial arm's numbers are in the packed row, not in the code
        return kind
    from ...model import planar
    n = int(kind[len("planar"):])
    return f"planar n={n} key={planar.generated_kernels(n).KEY}"


def model_type(kind):
    """The numba type of the arm :func:`kind_maker` builds (None without numba).

    Read from one built in Python the same way; part of the law's function
    type (:func:`manipctl.sim.fast._numba_compat.law_function_type`).
    """
    if not HAVE_NUMBA:
        return None
    import numba
    n = 2 if kind in ("two_link", SERIAL) else int(kind[len("planar"):])
    arm = kind_maker(kind)(np.zeros(5), 0, 5, np.int64(n))
    return numba.typeof(arm)

"""Spatial serial arms: one chain of revolute and prismatic joints in 3-D.

A :class:`SerialArm` is a fixed-base chain of ``n`` rigid links.  Joint
``i`` sits at a fixed placement ``(R_i, p_i)`` in the frame of link
``i - 1`` (link ``-1`` is the base), turns about (revolute) or slides along
(prismatic) a unit axis ``a_i`` of its own frame, and carries link ``i``
with mass ``m_i``, centre of mass ``c_i`` and inertia tensor ``I_i`` about
that centre (both in link ``i``'s frame), plus the reflected inertia
``G_i^2 J_{m,i}`` of its motor (the *armature*, added to ``D_ii``).  Gravity
is a vector in the base frame (``(0, 0, -9.81)`` by default).  DH tables
(:mod:`manipctl.model.dh`) and URDF files (:mod:`manipctl.model.urdf`) are
two ways of filling these arrays; the dynamics

.. math:: D(q)\\ddot q + C(q, \\dot q)\\dot q + G(q) = u + d

are computed from them by the algorithms below, written once.

**The kernels** take the arm's constants ``c`` (one flat float64 array,
:meth:`SerialArm.constants`; layout in :data:`LAYOUT`) and float64 vectors,
loop over plain arrays and hold no Python object, so ``numba.njit``
compiles them unchanged (the arm does that itself when numba is installed;
``MANIPCTL_DISABLE_NUMBA=1`` keeps plain Python):

* :func:`rnea_k` -- recursive Newton--Euler in link frames, generalised to
  two velocity arguments: ``rnea_k(c, q, u, w, a, s, out)`` gives
  ``D(q) a + C(q, u) w + s G(q)``.  Every product of two velocities in the
  recursion (``w x (w x r)``, ``w x I w``, the Coriolis terms of the
  joints) is replaced by its symmetric bilinear form
  ``(B(u, w) + B(w, u)) / 2``.  The result is the unique symmetric bilinear
  map whose diagonal ``u = w = dq`` is the velocity product ``C dq`` of the
  ordinary recursion, i.e. ``sum_jk Gamma_ijk u_j w_k`` with the Christoffel
  symbols of the first kind of ``D``: so ``C(q, dq) w`` is the Christoffel
  matrix applied to ``w``, and ``dD/dt - 2C`` is skew-symmetric *exactly*
  (it is an identity of the algorithm, not of a finite difference).
* :func:`crba_k` -- the composite-rigid-body algorithm for ``D(q)``.
* :func:`coriolis_k` -- the matrix ``C(q, dq)``, column ``j`` being
  ``rnea_k`` with ``w = e_j`` (``n`` passes, O(n^2)).
* :func:`acceleration_k` -- forward dynamics, ``D^-1 (f - C dq - G)`` by a
  Cholesky factorisation.
* :func:`potential_k`, :func:`link_poses_k` -- potential energy and the
  links' poses in the base frame.

All are O(n) per pass (``D`` and ``C`` O(n^2)); nothing is symbolic.
Each of :func:`rnea_k`, :func:`crba_k`, :func:`coriolis_k` and
:func:`acceleration_k` allocates its scratch arrays (:func:`workspace`) and
calls its ``_w`` form (:func:`rnea_w` ...): the block engine's arm calls
the former, the fast engine's compiled arm (:mod:`manipctl.sim.fast._arm`)
the latter with scratch kept per arm.  The ``_w`` forms compute the joint
frames and hand them, with the scratch arrays each needs, to the
algorithms themselves, ``rnea_f`` and ``crba_f`` (compiled code inlines
the ``_w`` forms: an array passed down a call costs numba a reference
count, and the workspace holds 13).
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = ["SerialArm", "LAYOUT", "REVOLUTE", "PRISMATIC", "rnea_k",
           "crba_k", "coriolis_k", "acceleration_k", "potential_k",
           "workspace", "rnea_w", "crba_w", "coriolis_w", "acceleration_w",
           "link_poses_k", "joint_frames_k", "combine_inertia", "JITABLE",
           "register_jitable"]

#: Joint type codes in the constants.
REVOLUTE, PRISMATIC = 0, 1

_HEAD = 4       # n, gravity (3)
_STRIDE = 30    # per joint, see LAYOUT

#: Offsets inside one joint's block of :meth:`SerialArm.constants` (the
#: block of joint ``i`` starts at ``4 + 30 i``; ``c[0] = n``, ``c[1:4]`` is
#: the gravity vector in the base frame).
LAYOUT = {"type": 0, "axis": 1, "rotation": 4, "position": 13, "mass": 16,
          "com": 17, "inertia": 20, "armature": 29}

_T, _AX, _R, _P, _M, _C, _I, _ARM = (LAYOUT[k] for k in (
    "type", "axis", "rotation", "position", "mass", "com", "inertia",
    "armature"))


# ---------------------------------------------------------------------------
# Kernels.  Plain loops on float64 arrays, no Python objects: numba compiles
# them unchanged, and they are the only copy of the algorithms.
# ---------------------------------------------------------------------------

def joint_frames_k(c, q, R, p):
    """Fill ``R[i]`` (rotation) and ``p[i]`` of link ``i`` in link ``i - 1``.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q : ndarray, shape (n,)
        Joint positions.
    R : ndarray, shape (n, 3, 3)
        Output: ``R[i] @ x`` maps link-``i`` coordinates to link ``i - 1``.
    p : ndarray, shape (n, 3)
        Output: the origin of link ``i`` in link ``i - 1``.
    """
    n = int(c[0])
    for i in range(n):
        b = _HEAD + _STRIDE * i
        ax, ay, az = c[b + _AX], c[b + _AX + 1], c[b + _AX + 2]
        if c[b + _T] == REVOLUTE:
            # Rodrigues: E = I + sin t [a]x + (1 - cos t) [a]x^2
            s, v = math.sin(q[i]), 1.0 - math.cos(q[i])
            e00 = 1.0 - v * (ay * ay + az * az)
            e11 = 1.0 - v * (ax * ax + az * az)
            e22 = 1.0 - v * (ax * ax + ay * ay)
            e01 = v * ax * ay - s * az
            e10 = v * ax * ay + s * az
            e02 = v * ax * az + s * ay
            e20 = v * ax * az - s * ay
            e12 = v * ay * az - s * ax
            e21 = v * ay * az + s * ax
            for r in range(3):
                k0 = c[b + _R + 3 * r]
                k1 = c[b + _R + 3 * r + 1]
                k2 = c[b + _R + 3 * r + 2]
                R[i, r, 0] = k0 * e00 + k1 * e10 + k2 * e20
                R[i, r, 1] = k0 * e01 + k1 * e11 + k2 * e21
                R[i, r, 2] = k0 * e02 + k1 * e12 + k2 * e22
                p[i, r] = c[b + _P + r]
        else:
            for r in range(3):
                k0 = c[b + _R + 3 * r]
                k1 = c[b + _R + 3 * r + 1]
                k2 = c[b + _R + 3 * r + 2]
                R[i, r, 0] = k0
                R[i, r, 1] = k1
                R[i, r, 2] = k2
                p[i, r] = c[b + _P + r] + (k0 * ax + k1 * ay + k2 * az) * q[i]


def _cross(x0, x1, x2, y0, y1, y2):
    return x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0


def workspace(n):
    """Scratch arrays for the ``*_w`` kernels of an arm of `n` joints.

    The kernels that end in ``_k`` allocate this tuple on every call; the
    fast engine keeps one per arm object and calls the ``_w`` forms, so its
    inner loop allocates nothing for the arm's own scratch.  Its entries
    ``(R, p, F, N, M, H, J, T, h, D, e, z, col)`` are documented where they
    are used; ``e`` and ``z`` are zero between calls (a kernel that sets an
    entry of ``e`` resets it; none writes ``z``).

    Parameters
    ----------
    n : int
        Number of joints.

    Returns
    -------
    tuple of ndarray
    """
    return (np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)),
            np.empty((n, 3)), np.empty(n), np.empty((n, 3)),
            np.empty((n, 3, 3)), np.empty((3, 3)), np.empty(3),
            np.empty((n, n)), np.zeros(n), np.zeros(n), np.empty(n))


def rnea_k(c, q, u, w, acc, s, out):
    """``out <- D(q) acc + C(q, u) w + s G(q)`` (bilinear Newton--Euler).

    Allocates its scratch; :func:`rnea_w` is the algorithm.

    With ``u = w = dq`` this is the ordinary recursive Newton--Euler
    algorithm (inverse dynamics for ``s = 1``); with different ``u`` and
    ``w`` every velocity product is symmetrised (see the module docstring),
    which gives the Christoffel matrix ``C(q, u)`` applied to ``w``.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q, u, w, acc : ndarray, shape (n,)
        Joint positions, the two velocity arguments and the acceleration.
    s : float
        Gravity scale (1: with gravity, 0: without).
    out : ndarray, shape (n,)
        Output torques (forces for prismatic joints).
    """
    rnea_w(c, q, u, w, acc, s, out, workspace(int(c[0])))


def rnea_w(c, q, u, w, acc, s, out, ws):
    """:func:`rnea_k` with the scratch arrays `ws` (:func:`workspace`).

    Uses ``ws[0:4]``: the joint frames ``R``, ``p`` and each link's force
    ``F`` and moment ``N``.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q, u, w, acc : ndarray, shape (n,)
        Joint positions, the two velocity arguments and the acceleration.
    s : float
        Gravity scale (1: with gravity, 0: without).
    out : ndarray, shape (n,)
        Output torques (forces for prismatic joints).
    ws : tuple of ndarray
        Scratch arrays (:func:`workspace`).
    """
    joint_frames_k(c, q, ws[0], ws[1])
    rnea_f(c, u, w, acc, s, out, ws[0], ws[1], ws[2], ws[3])


def rnea_f(c, u, w, acc, s, out, R, p, F, N):
    """:func:`rnea_w` on the joint frames ``R``, ``p`` (scratch ``F``, ``N``).

    The arrays themselves, not the workspace tuple: a call passes each
    array's fields, so the tuple's 13 would cost more than they do here.
    """
    n = int(c[0])
    # the two velocity arguments equal entry by entry (inverse dynamics,
    # the bias forces): each symmetrised product (x + y) / 2 then has
    # y = x, so it is computed once, with the very same result (a loop
    # here, not a call: a call passing arrays costs reference counts)
    same = True
    for i in range(n):
        if u[i] != w[i]:
            same = False
    # parent quantities (base: at rest, accelerating upwards against gravity)
    wu0 = wu1 = wu2 = 0.0
    ww0 = ww1 = ww2 = 0.0
    al0 = al1 = al2 = 0.0
    a0, a1, a2 = -s * c[1], -s * c[2], -s * c[3]
    for i in range(n):
        b = _HEAD + _STRIDE * i
        ax, ay, az = c[b + _AX], c[b + _AX + 1], c[b + _AX + 2]
        r0, r1, r2 = p[i, 0], p[i, 1], p[i, 2]
        # origin acceleration in the parent frame: a + al x r + sym(w x (w x r))
        t0, t1, t2 = _cross(wu0, wu1, wu2, r0, r1, r2)
        if same:
            h0, h1, h2 = t0, t1, t2
        else:
            h0, h1, h2 = _cross(ww0, ww1, ww2, r0, r1, r2)
        x0, x1, x2 = _cross(wu0, wu1, wu2, h0, h1, h2)
        if same:
            y0, y1, y2 = x0, x1, x2
        else:
            y0, y1, y2 = _cross(ww0, ww1, ww2, t0, t1, t2)
        e0, e1, e2 = _cross(al0, al1, al2, r0, r1, r2)
        g0 = a0 + e0 + 0.5 * (x0 + y0)
        g1 = a1 + e1 + 0.5 * (x1 + y1)
        g2 = a2 + e2 + 0.5 * (x2 + y2)
        # into the link frame (R^T)
        a0 = R[i, 0, 0] * g0 + R[i, 1, 0] * g1 + R[i, 2, 0] * g2
        a1 = R[i, 0, 1] * g0 + R[i, 1, 1] * g1 + R[i, 2, 1] * g2
        a2 = R[i, 0, 2] * g0 + R[i, 1, 2] * g1 + R[i, 2, 2] * g2
        pu0 = R[i, 0, 0] * wu0 + R[i, 1, 0] * wu1 + R[i, 2, 0] * wu2
        pu1 = R[i, 0, 1] * wu0 + R[i, 1, 1] * wu1 + R[i, 2, 1] * wu2
        pu2 = R[i, 0, 2] * wu0 + R[i, 1, 2] * wu1 + R[i, 2, 2] * wu2
        if same:
            pw0, pw1, pw2 = pu0, pu1, pu2
        else:
            pw0 = R[i, 0, 0] * ww0 + R[i, 1, 0] * ww1 + R[i, 2, 0] * ww2
            pw1 = R[i, 0, 1] * ww0 + R[i, 1, 1] * ww1 + R[i, 2, 1] * ww2
            pw2 = R[i, 0, 2] * ww0 + R[i, 1, 2] * ww1 + R[i, 2, 2] * ww2
        q0 = R[i, 0, 0] * al0 + R[i, 1, 0] * al1 + R[i, 2, 0] * al2
        q1 = R[i, 0, 1] * al0 + R[i, 1, 1] * al1 + R[i, 2, 1] * al2
        q2 = R[i, 0, 2] * al0 + R[i, 1, 2] * al1 + R[i, 2, 2] * al2
        if c[b + _T] == REVOLUTE:
            # w_i = R^T w_p + a qd; al_i = R^T al_p + sym((R^T w_p) x a qd) + a qdd
            x0, x1, x2 = _cross(pu0, pu1, pu2, ax * w[i], ay * w[i], az * w[i])
            if same:
                y0, y1, y2 = x0, x1, x2
            else:
                y0, y1, y2 = _cross(pw0, pw1, pw2, ax * u[i], ay * u[i],
                                    az * u[i])
            al0 = q0 + 0.5 * (x0 + y0) + ax * acc[i]
            al1 = q1 + 0.5 * (x1 + y1) + ay * acc[i]
            al2 = q2 + 0.5 * (x2 + y2) + az * acc[i]
            wu0, wu1, wu2 = pu0 + ax * u[i], pu1 + ay * u[i], pu2 + az * u[i]
            ww0, ww1, ww2 = pw0 + ax * w[i], pw1 + ay * w[i], pw2 + az * w[i]
        else:
            # the slide adds 2 sym(w_i x a qd) + a qdd to the acceleration
            wu0, wu1, wu2 = pu0, pu1, pu2
            ww0, ww1, ww2 = pw0, pw1, pw2
            al0, al1, al2 = q0, q1, q2
            x0, x1, x2 = _cross(wu0, wu1, wu2, ax * w[i], ay * w[i], az * w[i])
            if same:
                y0, y1, y2 = x0, x1, x2
            else:
                y0, y1, y2 = _cross(ww0, ww1, ww2, ax * u[i], ay * u[i],
                                    az * u[i])
            a0 += x0 + y0 + ax * acc[i]
            a1 += x1 + y1 + ay * acc[i]
            a2 += x2 + y2 + az * acc[i]
        # centre-of-mass acceleration and the link's force and moment
        m = c[b + _M]
        k0, k1, k2 = c[b + _C], c[b + _C + 1], c[b + _C + 2]
        e0, e1, e2 = _cross(al0, al1, al2, k0, k1, k2)
        t0, t1, t2 = _cross(wu0, wu1, wu2, k0, k1, k2)
        if same:
            h0, h1, h2 = t0, t1, t2
        else:
            h0, h1, h2 = _cross(ww0, ww1, ww2, k0, k1, k2)
        x0, x1, x2 = _cross(wu0, wu1, wu2, h0, h1, h2)
        if same:
            y0, y1, y2 = x0, x1, x2
        else:
            y0, y1, y2 = _cross(ww0, ww1, ww2, t0, t1, t2)
        F[i, 0] = m * (a0 + e0 + 0.5 * (x0 + y0))
        F[i, 1] = m * (a1 + e1 + 0.5 * (x1 + y1))
        F[i, 2] = m * (a2 + e2 + 0.5 * (x2 + y2))
        ib = b + _I
        lu0 = c[ib] * wu0 + c[ib + 1] * wu1 + c[ib + 2] * wu2
        lu1 = c[ib + 3] * wu0 + c[ib + 4] * wu1 + c[ib + 5] * wu2
        lu2 = c[ib + 6] * wu0 + c[ib + 7] * wu1 + c[ib + 8] * wu2
        if same:
            lw0, lw1, lw2 = lu0, lu1, lu2
        else:
            lw0 = c[ib] * ww0 + c[ib + 1] * ww1 + c[ib + 2] * ww2
            lw1 = c[ib + 3] * ww0 + c[ib + 4] * ww1 + c[ib + 5] * ww2
            lw2 = c[ib + 6] * ww0 + c[ib + 7] * ww1 + c[ib + 8] * ww2
        x0, x1, x2 = _cross(wu0, wu1, wu2, lw0, lw1, lw2)
        if same:
            y0, y1, y2 = x0, x1, x2
        else:
            y0, y1, y2 = _cross(ww0, ww1, ww2, lu0, lu1, lu2)
        N[i, 0] = (c[ib] * al0 + c[ib + 1] * al1 + c[ib + 2] * al2
                   + 0.5 * (x0 + y0))
        N[i, 1] = (c[ib + 3] * al0 + c[ib + 4] * al1 + c[ib + 5] * al2
                   + 0.5 * (x1 + y1))
        N[i, 2] = (c[ib + 6] * al0 + c[ib + 7] * al1 + c[ib + 8] * al2
                   + 0.5 * (x2 + y2))
    # backward: the force f and moment n (about the link origin) each joint
    # transmits, accumulated from the tip
    f0 = f1 = f2 = 0.0
    n0 = n1 = n2 = 0.0
    for i in range(n - 1, -1, -1):
        b = _HEAD + _STRIDE * i
        if i < n - 1:
            # the child's (f, n) into this frame: f <- R f, n <- R n + p x R f
            j = i + 1
            g0 = R[j, 0, 0] * f0 + R[j, 0, 1] * f1 + R[j, 0, 2] * f2
            g1 = R[j, 1, 0] * f0 + R[j, 1, 1] * f1 + R[j, 1, 2] * f2
            g2 = R[j, 2, 0] * f0 + R[j, 2, 1] * f1 + R[j, 2, 2] * f2
            h0 = R[j, 0, 0] * n0 + R[j, 0, 1] * n1 + R[j, 0, 2] * n2
            h1 = R[j, 1, 0] * n0 + R[j, 1, 1] * n1 + R[j, 1, 2] * n2
            h2 = R[j, 2, 0] * n0 + R[j, 2, 1] * n1 + R[j, 2, 2] * n2
            x0, x1, x2 = _cross(p[j, 0], p[j, 1], p[j, 2], g0, g1, g2)
            f0, f1, f2 = g0, g1, g2
            n0, n1, n2 = h0 + x0, h1 + x1, h2 + x2
        k0, k1, k2 = c[b + _C], c[b + _C + 1], c[b + _C + 2]
        x0, x1, x2 = _cross(k0, k1, k2, F[i, 0], F[i, 1], F[i, 2])
        f0 += F[i, 0]
        f1 += F[i, 1]
        f2 += F[i, 2]
        n0 += N[i, 0] + x0
        n1 += N[i, 1] + x1
        n2 += N[i, 2] + x2
        ax, ay, az = c[b + _AX], c[b + _AX + 1], c[b + _AX + 2]
        if c[b + _T] == REVOLUTE:
            out[i] = ax * n0 + ay * n1 + az * n2 + c[b + _ARM] * acc[i]
        else:
            out[i] = ax * f0 + ay * f1 + az * f2 + c[b + _ARM] * acc[i]


def crba_k(c, q, out):
    """``out <- D(q)`` by the composite-rigid-body algorithm.

    Each link's composite body (itself and everything beyond it) is kept as
    mass, first moment and inertia about the link origin, in the link frame;
    ``D_ji`` is joint ``j``'s component of the momentum that a unit rate of
    joint ``i`` gives composite ``i``, carried down the chain.  The armature
    is added to the diagonal.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q : ndarray, shape (n,)
        Joint positions.
    out : ndarray, shape (n, n)
        Output mass matrix.
    """
    crba_w(c, q, out, workspace(int(c[0])))


def crba_w(c, q, out, ws):
    """:func:`crba_k` with the scratch arrays `ws` (:func:`workspace`).

    Uses ``ws[0:2]`` (the joint frames) and ``ws[4:9]``: each composite's
    mass ``M``, first moment ``H`` and inertia ``J``, and scratch ``T``,
    ``h``.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q : ndarray, shape (n,)
        Joint positions.
    out : ndarray, shape (n, n)
        Output mass matrix.
    ws : tuple of ndarray
        Scratch arrays (:func:`workspace`).
    """
    joint_frames_k(c, q, ws[0], ws[1])
    crba_f(c, out, ws[0], ws[1], ws[4], ws[5], ws[6], ws[7], ws[8])


def crba_f(c, out, R, p, M, H, J, T, h):
    """:func:`crba_w` on the joint frames ``R``, ``p`` (scratch ``M`` ... ``h``).

    The arrays themselves, not the workspace tuple (see :func:`rnea_f`).
    """
    n = int(c[0])
    for i in range(n):
        b = _HEAD + _STRIDE * i
        m = c[b + _M]
        k0, k1, k2 = c[b + _C], c[b + _C + 1], c[b + _C + 2]
        M[i] = m
        H[i, 0], H[i, 1], H[i, 2] = m * k0, m * k1, m * k2
        kk = k0 * k0 + k1 * k1 + k2 * k2
        for r in range(3):
            for s in range(3):
                kr = k0 if r == 0 else (k1 if r == 1 else k2)
                ks = k0 if s == 0 else (k1 if s == 1 else k2)
                J[i, r, s] = (c[b + _I + 3 * r + s]
                              + m * ((kk if r == s else 0.0) - kr * ks))
    # fold each composite into its parent (parallel-axis theorem)
    for i in range(n - 1, 0, -1):
        for r in range(3):
            h[r] = R[i, r, 0] * H[i, 0] + R[i, r, 1] * H[i, 1] + R[i, r, 2] * H[i, 2]
        for r in range(3):
            for s in range(3):
                T[r, s] = (J[i, r, 0] * R[i, s, 0] + J[i, r, 1] * R[i, s, 1]
                           + J[i, r, 2] * R[i, s, 2])
        pp = p[i, 0] * p[i, 0] + p[i, 1] * p[i, 1] + p[i, 2] * p[i, 2]
        ph = p[i, 0] * h[0] + p[i, 1] * h[1] + p[i, 2] * h[2]
        mi = M[i]
        for r in range(3):
            for s in range(3):
                rot = (R[i, r, 0] * T[0, s] + R[i, r, 1] * T[1, s]
                       + R[i, r, 2] * T[2, s])
                diag = (mi * pp + 2.0 * ph) if r == s else 0.0
                J[i - 1, r, s] += (rot + diag - mi * p[i, r] * p[i, s]
                                   - p[i, r] * h[s] - h[r] * p[i, s])
        M[i - 1] += mi
        for r in range(3):
            H[i - 1, r] += h[r] + mi * p[i, r]
    for i in range(n):
        b = _HEAD + _STRIDE * i
        ax, ay, az = c[b + _AX], c[b + _AX + 1], c[b + _AX + 2]
        if c[b + _T] == REVOLUTE:
            # unit rotation rate: moment J a, force a x h
            n0 = J[i, 0, 0] * ax + J[i, 0, 1] * ay + J[i, 0, 2] * az
            n1 = J[i, 1, 0] * ax + J[i, 1, 1] * ay + J[i, 1, 2] * az
            n2 = J[i, 2, 0] * ax + J[i, 2, 1] * ay + J[i, 2, 2] * az
            f0, f1, f2 = _cross(ax, ay, az, H[i, 0], H[i, 1], H[i, 2])
            out[i, i] = ax * n0 + ay * n1 + az * n2 + c[b + _ARM]
        else:
            # unit slide rate: force M a, moment h x a
            f0, f1, f2 = M[i] * ax, M[i] * ay, M[i] * az
            n0, n1, n2 = _cross(H[i, 0], H[i, 1], H[i, 2], ax, ay, az)
            out[i, i] = ax * f0 + ay * f1 + az * f2 + c[b + _ARM]
        for j in range(i, 0, -1):
            # into frame j - 1: f <- R f, n <- R n + p x (R f)
            g0 = R[j, 0, 0] * f0 + R[j, 0, 1] * f1 + R[j, 0, 2] * f2
            g1 = R[j, 1, 0] * f0 + R[j, 1, 1] * f1 + R[j, 1, 2] * f2
            g2 = R[j, 2, 0] * f0 + R[j, 2, 1] * f1 + R[j, 2, 2] * f2
            h0 = R[j, 0, 0] * n0 + R[j, 0, 1] * n1 + R[j, 0, 2] * n2
            h1 = R[j, 1, 0] * n0 + R[j, 1, 1] * n1 + R[j, 1, 2] * n2
            h2 = R[j, 2, 0] * n0 + R[j, 2, 1] * n1 + R[j, 2, 2] * n2
            x0, x1, x2 = _cross(p[j, 0], p[j, 1], p[j, 2], g0, g1, g2)
            f0, f1, f2 = g0, g1, g2
            n0, n1, n2 = h0 + x0, h1 + x1, h2 + x2
            bj = _HEAD + _STRIDE * (j - 1)
            bx, by, bz = c[bj + _AX], c[bj + _AX + 1], c[bj + _AX + 2]
            if c[bj + _T] == REVOLUTE:
                v = bx * n0 + by * n1 + bz * n2
            else:
                v = bx * f0 + by * f1 + bz * f2
            out[j - 1, i] = v
            out[i, j - 1] = v


def coriolis_k(c, q, dq, out):
    """``out <- C(q, dq)``, the Christoffel matrix, column by column.

    Column ``j`` is :func:`rnea_k` with ``w = e_j``, no acceleration and no
    gravity: ``C(q, dq) e_j``.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q, dq : ndarray, shape (n,)
        Joint positions and velocities.
    out : ndarray, shape (n, n)
        Output matrix.
    """
    coriolis_w(c, q, dq, out, workspace(int(c[0])))


def coriolis_w(c, q, dq, out, ws):
    """:func:`coriolis_k` with the scratch arrays `ws` (:func:`workspace`).

    Uses those of :func:`rnea_w` and ``ws[10:13]``: the unit vector ``e``,
    the zero vector ``z`` and a column.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q, dq : ndarray, shape (n,)
        Joint positions and velocities.
    out : ndarray, shape (n, n)
        Output matrix.
    ws : tuple of ndarray
        Scratch arrays (:func:`workspace`).
    """
    n = int(c[0])
    e, zero, col = ws[10], ws[11], ws[12]
    joint_frames_k(c, q, ws[0], ws[1])   # once for the n passes
    for j in range(n):
        e[j] = 1.0
        rnea_f(c, dq, e, zero, 0.0, col, ws[0], ws[1], ws[2], ws[3])
        for i in range(n):
            out[i, j] = col[i]
        e[j] = 0.0


def _cholesky_solve(A, x):
    """Solve ``A y = x`` in place (``x <- y``) for SPD ``A`` (overwritten).

    Returns False if ``A`` is not numerically positive definite.
    """
    n = A.shape[0]
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d > 0.0:
            return False
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= A[i, k] * A[j, k]
            A[i, j] = v / d
    for i in range(n):
        v = x[i]
        for k in range(i):
            v -= A[i, k] * x[k]
        x[i] = v / A[i, i]
    for i in range(n - 1, -1, -1):
        v = x[i]
        for k in range(i + 1, n):
            v -= A[k, i] * x[k]
        x[i] = v / A[i, i]
    return True


def acceleration_k(c, q, dq, f, out):
    """``out <- D(q)^-1 (f - C(q, dq) dq - G(q))`` (forward dynamics).

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q, dq, f : ndarray, shape (n,)
        Joint positions, velocities and the applied torque ``u + d``.
    out : ndarray, shape (n,)
        Output accelerations (NaN if ``D`` is not positive definite).

    Returns
    -------
    bool
        False if ``D(q)`` was not numerically positive definite.
    """
    return acceleration_w(c, q, dq, f, out, workspace(int(c[0])))


def acceleration_w(c, q, dq, f, out, ws):
    """:func:`acceleration_k` with the scratch arrays `ws` (:func:`workspace`).

    Uses those of :func:`crba_w` and :func:`rnea_w`, ``ws[9]`` for ``D``
    (factorised in place) and the zero vector ``ws[11]``.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q, dq, f : ndarray, shape (n,)
        Joint positions, velocities and the applied torque ``u + d``.
    out : ndarray, shape (n,)
        Output accelerations (NaN if ``D`` is not positive definite).
    ws : tuple of ndarray
        Scratch arrays (:func:`workspace`).

    Returns
    -------
    bool
        False if ``D(q)`` was not numerically positive definite.
    """
    n = int(c[0])
    D, zero = ws[9], ws[11]
    joint_frames_k(c, q, ws[0], ws[1])   # once for both passes
    crba_f(c, D, ws[0], ws[1], ws[4], ws[5], ws[6], ws[7], ws[8])
    rnea_f(c, dq, dq, zero, 1.0, out, ws[0], ws[1], ws[2], ws[3])
    for i in range(n):
        out[i] = f[i] - out[i]
    if not _cholesky_solve(D, out):
        for i in range(n):
            out[i] = math.nan
        return False
    return True


def link_poses_k(c, q, Rw, pw):
    """Fill the pose of every link in the base frame.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q : ndarray, shape (n,)
        Joint positions.
    Rw : ndarray, shape (n, 3, 3)
        Output orientations (link to base).
    pw : ndarray, shape (n, 3)
        Output origins in the base frame.
    """
    n = int(c[0])
    R = np.empty((n, 3, 3))
    p = np.empty((n, 3))
    joint_frames_k(c, q, R, p)
    for i in range(n):
        for r in range(3):
            if i == 0:
                pw[i, r] = p[i, r]
                for s in range(3):
                    Rw[i, r, s] = R[i, r, s]
            else:
                pw[i, r] = (pw[i - 1, r] + Rw[i - 1, r, 0] * p[i, 0]
                            + Rw[i - 1, r, 1] * p[i, 1]
                            + Rw[i - 1, r, 2] * p[i, 2])
                for s in range(3):
                    Rw[i, r, s] = (Rw[i - 1, r, 0] * R[i, 0, s]
                                   + Rw[i - 1, r, 1] * R[i, 1, s]
                                   + Rw[i - 1, r, 2] * R[i, 2, s])


def potential_k(c, q):
    """Gravitational potential energy in J, ``-sum_i m_i dot(g, x_i)``.

    Zero with every centre of mass at the height of the base origin; its
    gradient is ``G(q)``.

    Parameters
    ----------
    c : ndarray
        The arm's constants.
    q : ndarray, shape (n,)
        Joint positions.

    Returns
    -------
    float
    """
    n = int(c[0])
    Rw = np.empty((n, 3, 3))
    pw = np.empty((n, 3))
    link_poses_k(c, q, Rw, pw)
    v = 0.0
    for i in range(n):
        b = _HEAD + _STRIDE * i
        for r in range(3):
            x = (pw[i, r] + Rw[i, r, 0] * c[b + _C] + Rw[i, r, 1] * c[b + _C + 1]
                 + Rw[i, r, 2] * c[b + _C + 2])
            v -= c[b + _M] * c[1 + r] * x
    return v


#: Every kernel, helpers included (what compiled code may call).
JITABLE = (joint_frames_k, _cross, workspace, rnea_f, rnea_w, rnea_k,
           crba_f, crba_w, crba_k, coriolis_w, coriolis_k, _cholesky_solve, acceleration_w,
           acceleration_k, link_poses_k, potential_k)

_WRAPPERS = (rnea_w, crba_w, coriolis_w, acceleration_w)

#: The kernels :class:`SerialArm` calls (compiled as entry points).
ENTRY_POINTS = ("rnea_k", "crba_k", "coriolis_k", "acceleration_k",
                "link_poses_k", "potential_k")

_registered = []


def register_jitable():
    """Register every kernel with ``numba.extending.register_jitable`` (once).

    After this, compiled code (the arm's own entry points, or an engine's)
    may call any kernel; the Python functions themselves are unchanged.

    Returns
    -------
    bool
        False if numba is not installed (or disabled by
        ``MANIPCTL_DISABLE_NUMBA``).
    """
    if _registered:
        return True
    if os.environ.get("MANIPCTL_DISABLE_NUMBA"):
        return False
    try:
        from numba.extending import register_jitable as _reg
    except ImportError:
        return False
    for f in JITABLE:
        # the _w forms only unpack the workspace and call the algorithms:
        # inlined where they are called, so the arrays they pass on cost
        # no reference counts of their own
        _reg(inline="always" if f in _WRAPPERS else "never")(f)
    _registered.append(True)
    return True


class _Kernels:
    """The entry points as the arm calls them: compiled with numba if present.

    Compiled at first use (on-disk cache: a new process loads them in well
    under a second); plain Python without numba.
    """

    def __init__(self):
        self._ns = None

    def get(self):
        """The namespace of entry points (``ns.compiled`` says which kind)."""
        if self._ns is None:
            import types
            g = globals()
            ns = types.SimpleNamespace(**{k: g[k] for k in ENTRY_POINTS})
            ns.compiled = False
            if register_jitable():
                import numba
                for k in ENTRY_POINTS:
                    setattr(ns, k, numba.njit(cache=True,
                                              error_model="numpy")(g[k]))
                ns.compiled = True
            self._ns = ns
        return self._ns


KERNELS = _Kernels()


# ---------------------------------------------------------------------------
# Inertia helpers (Python; used to build the arrays)
# ---------------------------------------------------------------------------

def combine_inertia(bodies):
    """Mass, centre of mass and central inertia of rigid bodies joined together.

    Parameters
    ----------
    bodies : iterable of (float, array_like, array_like)
        ``(mass, com, inertia)`` with the centre of mass (3,) and the inertia
        about it (3, 3), all in one frame.

    Returns
    -------
    mass : float
    com : ndarray, shape (3,)
    inertia : ndarray, shape (3, 3)
        About the combined centre of mass (parallel-axis theorem).
    """
    bodies = [(float(m), np.asarray(k, dtype=float), np.asarray(i, dtype=float))
              for m, k, i in bodies]
    total = sum(m for m, _, _ in bodies)
    if total <= 0.0:
        return 0.0, np.zeros(3), sum((i for _, _, i in bodies), np.zeros((3, 3)))
    com = sum(m * k for m, k, _ in bodies) / total
    inertia = np.zeros((3, 3))
    for m, k, i in bodies:
        d = k - com
        inertia += i + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return total, com, inertia


# ---------------------------------------------------------------------------
# The arm object: holds the arrays, calls the kernels
# ---------------------------------------------------------------------------

_TYPE_NAMES = {"revolute": REVOLUTE, "prismatic": PRISMATIC,
               "r": REVOLUTE, "p": PRISMATIC}

# Non-physical beyond this (kg, m, kg m^2, m/s^2), as for the planar arms.
_LIMIT = 1e6


def _array(name, value, shape):
    """`value` as a finite float array of `shape`, or one clear error."""
    from .._validate import float_array
    arr = float_array(name, value)
    if arr.shape != shape:
        raise ValueError(f"serial arm {name} must have shape {shape}, got "
                         f"shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"serial arm {name} must be finite")
    if np.any(np.abs(arr) > _LIMIT):
        raise ValueError(f"serial arm {name} has an entry above {_LIMIT:g} "
                         "in magnitude")
    return arr


def _limits(name, value, n, lower_ok=False):
    if value is None:
        arr = (np.array([[-np.inf] * n, [np.inf] * n]) if lower_ok
               else np.full(n, np.inf))
        arr.setflags(write=False)
        return arr
    from .._validate import float_array
    arr = float_array(name, value)
    shape = (2, n) if lower_ok else (n,)
    if arr.shape != shape:
        raise ValueError(f"serial arm {name} must have shape {shape}, got "
                         f"shape {arr.shape}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"serial arm {name} must not be NaN (inf: no limit)")
    if lower_ok:
        bad = np.flatnonzero(~(arr[0] < arr[1]))
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"serial arm {name}: joint {i + 1} has lower "
                             f"{arr[0, i]:g} not below upper {arr[1, i]:g}")
    elif np.any(~(arr > 0)):
        i = int(np.flatnonzero(~(arr > 0))[0])
        raise ValueError(f"serial arm {name}[{i}] must be positive (inf: no "
                         f"limit), got {arr[i]:g}")
    arr.setflags(write=False)
    return arr


class SerialArm:
    """A fixed-base spatial chain of revolute and prismatic joints.

    Build one with :func:`~manipctl.model.dh.serial_arm` (a DH table),
    :func:`~manipctl.model.urdf.arm_from_urdf` (a URDF file) or
    :func:`~manipctl.model.robots.arm` (a built-in robot); this constructor
    takes the arrays themselves (see the module docstring for what they
    mean).  The object is immutable; its dynamics run on the kernels of
    this module.

    Parameters
    ----------
    joint_types : sequence of {'revolute', 'prismatic'}
        One entry a joint (``'r'``/``'p'`` accepted).
    axes : array_like, shape (n, 3)
        Joint axes in the joint frames (normalised here; non-zero).
    rotations : array_like, shape (n, 3, 3)
        Rotation of joint ``i``'s frame in link ``i - 1`` (at ``q_i = 0``).
    positions : array_like, shape (n, 3)
        Origin of joint ``i``'s frame in link ``i - 1`` (m).
    masses : array_like, shape (n,)
        Link masses (kg), non-negative.
    com : array_like, shape (n, 3)
        Centres of mass in the link frames (m).
    inertias : array_like, shape (n, 3, 3)
        Inertia tensors about the centres of mass, in the link frames
        (kg m^2): symmetric positive semi-definite.
    armature : array_like, shape (n,), optional
        Reflected motor inertia ``G^2 J_m`` of each joint, added to ``D_ii``
        (default zeros).
    gravity : array_like, shape (3,)
        Gravitational acceleration in the base frame (default
        ``(0, 0, -9.81)``).
    tip : array_like, shape (3,), optional
        The tool point in the last link's frame, where a payload sits
        (default its origin).
    joint_names : sequence of str, optional
        Default ``joint1 ... jointN``.
    position_limits : array_like, shape (2, n), optional
        Lower and upper joint positions (rad or m; default +-inf).
    velocity_limits, torque_limits : array_like, shape (n,), optional
        Largest joint speed and torque (force) magnitudes (default inf).
    payload : float
        Point mass (kg) at `tip` (default 0).
    name, source : str
        What the arm is and where its parameters come from (for listings).

    Raises
    ------
    TypeError, ValueError
        On an array of the wrong shape, a value not finite, a zero axis, a
        rotation that is not orthonormal, a negative mass, armature or
        payload, an inertia tensor that is not symmetric positive
        semi-definite, or a mass matrix that is singular at ``q = 0`` (a
        joint that moves nothing).
    """

    #: The arm family a law can declare it is written for
    #: (:class:`~manipctl.laws.base.ControlLaw` ``arms=``): a spatial chain.
    family = "serial"

    def __init__(self, joint_types, axes, rotations, positions, masses, com,
                 inertias, *, armature=None, gravity=(0.0, 0.0, -9.81),
                 tip=None, joint_names=None, position_limits=None,
                 velocity_limits=None, torque_limits=None, payload=0.0,
                 name="serial arm", source=""):
        if isinstance(joint_types, str):
            joint_types = list(joint_types)
        types = []
        for i, t in enumerate(joint_types):
            code = _TYPE_NAMES.get(str(t).lower()) if isinstance(t, str) else None
            if code is None:
                raise ValueError(f"serial arm joint {i + 1} has type "
                                 f"{str(t)[:20]!r}; allowed: revolute, prismatic")
            types.append(code)
        n = len(types)
        if not 1 <= n <= 64:
            raise ValueError(f"serial arm must have 1 to 64 joints, got {n}")
        self.n = n
        axes = _array("axes", axes, (n, 3))
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-9):
            i = int(np.flatnonzero(norms < 1e-9)[0])
            raise ValueError(f"serial arm joint {i + 1} has a zero axis")
        axes = axes / norms[:, None]
        rotations = _array("rotations", rotations, (n, 3, 3))
        err = np.abs(np.einsum("nij,nkj->nik", rotations, rotations)
                     - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(rotations)
        if np.any(err > 1e-9) or np.any(det < 0):
            i = int(np.flatnonzero((err > 1e-9) | (det < 0))[0])
            raise ValueError(f"serial arm rotations[{i}] is not a rotation "
                             "matrix (orthonormal, determinant 1)")
        positions = _array("positions", positions, (n, 3))
        masses = _array("masses", masses, (n,))
        com = _array("com", com, (n, 3))
        inertias = _array("inertias", inertias, (n, 3, 3))
        armature = (np.zeros(n) if armature is None
                    else _array("armature", armature, (n,)))
        for label, arr in (("masses", masses), ("armature", armature)):
            if np.any(arr < 0):
                i = int(np.flatnonzero(arr < 0)[0])
                raise ValueError(f"serial arm {label}[{i}] must be "
                                 f"non-negative, got {arr[i]:g}")
        for i in range(n):
            _check_inertia(f"link {i + 1}", inertias[i])
        self._gravity = _array("gravity", gravity, (3,))
        self._tip = np.zeros(3) if tip is None else _array("tip", tip, (3,))
        from .._validate import real_number
        self.payload = real_number("payload", payload, nonneg=True,
                                   limit=_LIMIT)
        if joint_names is None:
            joint_names = [f"joint{i + 1}" for i in range(n)]
        joint_names = tuple(str(s) for s in joint_names)
        if len(joint_names) != n or len(set(joint_names)) != n:
            raise ValueError(f"serial arm joint_names must be {n} distinct "
                             f"names, got {len(joint_names)}")
        self.joint_names = joint_names
        self.position_limits = _limits("position_limits", position_limits, n,
                                       lower_ok=True)
        self.velocity_limits = _limits("velocity_limits", velocity_limits, n)
        self.torque_limits = _limits("torque_limits", torque_limits, n)
        self.name, self.source = str(name), str(source)
        self._parts = dict(joint_types=types, axes=axes, rotations=rotations,
                           positions=positions, masses=masses, com=com,
                           inertias=inertias, armature=armature)
        for arr in self._parts.values():
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)
        # kept writable (never exposed: constants() copies) so that compiled
        # kernels see one array type, whoever calls them
        self._c = self._pack()
        _check_mass_matrix(self._c, self.joint_names)
        self._k = None

    # -- the arrays ----------------------------------------------------------
    def _pack(self):
        """The kernels' constants, payload folded into the last link."""
        P = self._parts
        n = self.n
        c = np.zeros(_HEAD + _STRIDE * n)
        c[0] = n
        c[1:4] = self._gravity
        masses, com, inertias = (P["masses"].copy(), P["com"].copy(),
                                 P["inertias"].copy())
        if self.payload:
            masses[-1], com[-1], inertias[-1] = combine_inertia(
                [(masses[-1], com[-1], inertias[-1]),
                 (self.payload, self._tip, np.zeros((3, 3)))])
        for i in range(n):
            b = _HEAD + _STRIDE * i
            c[b + _T] = P["joint_types"][i]
            c[b + _AX:b + _AX + 3] = P["axes"][i]
            c[b + _R:b + _R + 9] = P["rotations"][i].ravel()
            c[b + _P:b + _P + 3] = P["positions"][i]
            c[b + _M] = masses[i]
            c[b + _C:b + _C + 3] = com[i]
            c[b + _I:b + _I + 9] = inertias[i].ravel()
            c[b + _ARM] = P["armature"][i]
        return c

    def constants(self):
        """The kernels' constants as a float array (payload folded in).

        Returns
        -------
        ndarray, shape (4 + 30 n,)
            ``n``, the gravity vector, then one block a joint (see
            :data:`LAYOUT`).
        """
        return self._c.copy()

    @property
    def arrays(self):
        """The arrays the arm was built from (read-only), as a dict."""
        return dict(self._parts, gravity=self._gravity, tip=self._tip)

    @property
    def joint_types(self):
        """``'revolute'`` or ``'prismatic'`` for each joint (tuple)."""
        return tuple("revolute" if t == REVOLUTE else "prismatic"
                     for t in self._parts["joint_types"])

    @property
    def gravity_vector(self):
        """Gravitational acceleration in the base frame (m/s^2), shape (3,)."""
        return self._gravity.copy()

    @property
    def tip(self):
        """The tool point in the last link's frame (m), shape (3,)."""
        return self._tip.copy()

    @property
    def total_mass(self):
        """Mass of the moving links, payload included (kg)."""
        return float(self._parts["masses"].sum() + self.payload)

    def _replace(self, **changes):
        kw = dict(self._parts, gravity=self._gravity, tip=self._tip,
                  joint_names=self.joint_names,
                  position_limits=self.position_limits,
                  velocity_limits=self.velocity_limits,
                  torque_limits=self.torque_limits, payload=self.payload,
                  name=self.name, source=self.source)
        kw["joint_types"] = self.joint_types
        kw.update(changes)
        return SerialArm(kw.pop("joint_types"), kw.pop("axes"),
                         kw.pop("rotations"), kw.pop("positions"),
                         kw.pop("masses"), kw.pop("com"), kw.pop("inertias"),
                         **kw)

    def with_payload(self, mass):
        """Return a copy carrying a point payload of `mass` kg at the tip.

        Parameters
        ----------
        mass : float
            Payload mass in kg, non-negative.

        Returns
        -------
        SerialArm
        """
        return self._replace(payload=mass)

    def with_link_mass(self, link, mass):
        """Return a copy with one link's mass changed (a model error).

        The link's centre of mass and its inertia about that centre are
        kept: a model that has the mass wrong and the rest right.

        Parameters
        ----------
        link : int or str
            The link, by its joint's 1-based index or name.
        mass : float
            The new mass in kg, non-negative.

        Returns
        -------
        SerialArm
        """
        if isinstance(link, str):
            if link not in self.joint_names:
                raise ValueError(f"unknown link {link[:30]!r}; the joints are "
                                 f"{', '.join(self.joint_names)[:80]}")
            i = self.joint_names.index(link)
        elif isinstance(link, (int, np.integer)) and not isinstance(link, bool) \
                and 1 <= link <= self.n:
            i = int(link) - 1
        else:
            raise ValueError(f"link must be a joint name or an index from 1 "
                             f"to {self.n}, got {str(link)[:30]!r}")
        from .._validate import real_number
        masses = self._parts["masses"].copy()
        masses[i] = real_number("mass", mass, nonneg=True, limit=_LIMIT)
        return self._replace(masses=masses)

    def with_limits(self, position=None, velocity=None, torque=None):
        """Return a copy with other joint limits (None: keep the arm's).

        Parameters
        ----------
        position : array_like, shape (2, n), optional
            Lower and upper joint positions (rad or m; +-inf: none).
        velocity, torque : array_like, shape (n,), optional
            Largest joint speeds and torques (forces); inf: none.

        Returns
        -------
        SerialArm
        """
        return self._replace(
            position_limits=self.position_limits if position is None
            else position,
            velocity_limits=self.velocity_limits if velocity is None
            else velocity,
            torque_limits=self.torque_limits if torque is None else torque)

    def with_gravity(self, gravity):
        """Return a copy with another gravity vector (base frame, m/s^2).

        Parameters
        ----------
        gravity : array_like, shape (3,)

        Returns
        -------
        SerialArm
        """
        return self._replace(gravity=gravity)

    # -- kernels -------------------------------------------------------------
    @property
    def _kern(self):
        if self._k is None:
            self._k = KERNELS.get()
        return self._k

    # -- the arm protocol (hot path: no argument checks) ---------------------
    def mass(self, q):
        """D(q), without argument checks.

        Parameters
        ----------
        q : ndarray, shape (n,)
            Joint positions.

        Returns
        -------
        ndarray, shape (n, n)
        """
        out = np.empty((self.n, self.n))
        self._kern.crba_k(self._c, _f64(q), out)
        return out

    def coriolis(self, q, dq):
        """C(q, q'), the Christoffel matrix (``D' - 2C`` skew), without checks.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)
            Joint positions and velocities.

        Returns
        -------
        ndarray, shape (n, n)
        """
        out = np.empty((self.n, self.n))
        self._kern.coriolis_k(self._c, _f64(q), _f64(dq), out)
        return out

    def coriolis_vector(self, q, dq):
        """C(q, q') q' (Coriolis and centrifugal torques), without checks.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)

        Returns
        -------
        ndarray, shape (n,)
        """
        dq = _f64(dq)
        out = np.empty(self.n)
        self._kern.rnea_k(self._c, _f64(q), dq, dq, np.zeros(self.n), 0.0, out)
        return out

    def gravity(self, q):
        """G(q), without argument checks.

        Parameters
        ----------
        q : ndarray, shape (n,)

        Returns
        -------
        ndarray, shape (n,)
        """
        z = np.zeros(self.n)
        out = np.empty(self.n)
        self._kern.rnea_k(self._c, _f64(q), z, z, z, 1.0, out)
        return out

    def computed_torque(self, q, dq, w, v):
        """``D(q) v + C(q, q') w + G(q)`` in one Newton--Euler pass, no checks.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)
            Joint positions and velocities in D and C.
        w : ndarray, shape (n,)
            The vector C multiplies.
        v : ndarray, shape (n,)
            The vector D multiplies (an acceleration).

        Returns
        -------
        ndarray, shape (n,)
        """
        out = np.empty(self.n)
        self._kern.rnea_k(self._c, _f64(q), _f64(dq), _f64(w), _f64(v), 1.0,
                          out)
        return out

    def acceleration(self, q, dq, f):
        """q'' = D^-1 (f - C q' - G) for total torque `f`, without checks.

        Parameters
        ----------
        q, dq, f : ndarray, shape (n,)
            Joint positions, velocities and the applied torque ``u + d``.

        Returns
        -------
        ndarray, shape (n,)
            NaN entries if D(q) is not numerically positive definite.
        """
        out = np.empty(self.n)
        self._kern.acceleration_k(self._c, _f64(q), _f64(dq), _f64(f), out)
        return out

    # -- validated user API -----------------------------------------------
    def _vec(self, name, value):
        from .._validate import real_vector
        return real_vector(name, value, self.n)

    def kinetic_energy(self, q, dq):
        """Kinetic energy ``0.5 dq' D(q) dq`` in J (armature included).

        Parameters
        ----------
        q, dq : array_like, shape (n,)

        Returns
        -------
        float
        """
        q, dq = self._vec("q", q), self._vec("dq", dq)
        return 0.5 * float(dq @ self.mass(q) @ dq)

    def potential_energy(self, q):
        """Gravitational potential energy in J (zero at the base's height).

        Its gradient is G(q).

        Parameters
        ----------
        q : array_like, shape (n,)

        Returns
        -------
        float
        """
        return float(self._kern.potential_k(self._c, self._vec("q", q)))

    def total_energy(self, q, dq):
        """Kinetic plus potential energy in J.

        Parameters
        ----------
        q, dq : array_like, shape (n,)

        Returns
        -------
        float
        """
        return self.kinetic_energy(q, dq) + self.potential_energy(q)

    def forward_dynamics(self, q, dq, u, d=None):
        """Joint accelerations ``D^-1 (u + d - C q' - G)``.

        Parameters
        ----------
        q, dq, u : array_like, shape (n,)
            Joint positions, velocities and torques.
        d : array_like, shape (n,), optional
            Disturbance torque (default zero).

        Returns
        -------
        ndarray, shape (n,)
        """
        q, dq, u = (self._vec(k, v) for k, v in (("q", q), ("dq", dq),
                                                   ("u", u)))
        d = np.zeros(self.n) if d is None else self._vec("d", d)
        return self.acceleration(q, dq, u + d)

    def inverse_dynamics(self, q, dq, ddq):
        """Torques ``D q'' + C q' + G`` that produce `ddq` (Newton--Euler).

        Parameters
        ----------
        q, dq, ddq : array_like, shape (n,)

        Returns
        -------
        ndarray, shape (n,)
        """
        q, dq, ddq = (self._vec(k, v) for k, v in (("q", q), ("dq", dq),
                                                     ("ddq", ddq)))
        return self.computed_torque(q, dq, dq, ddq)

    def link_poses(self, q):
        """Orientation and origin of every link frame in the base frame.

        Parameters
        ----------
        q : array_like, shape (n,)

        Returns
        -------
        rotations : ndarray, shape (n, 3, 3)
        origins : ndarray, shape (n, 3)
        """
        q = self._vec("q", q)
        Rw, pw = np.empty((self.n, 3, 3)), np.empty((self.n, 3))
        self._kern.link_poses_k(self._c, q, Rw, pw)
        return Rw, pw

    def forward_kinematics(self, q):
        """Positions of the base, every link origin and the tip (base frame).

        Parameters
        ----------
        q : array_like, shape (n,)

        Returns
        -------
        ndarray, shape (3, n + 2)
            Row 0 x, row 1 y, row 2 z (m); column 0 the base origin, column
            ``i`` link ``i``'s origin, the last the tip.
        """
        Rw, pw = self.link_poses(q)
        tip = pw[-1] + Rw[-1] @ self._tip
        return np.concatenate([np.zeros((1, 3)), pw, tip[None]]).T

    # -- identity --------------------------------------------------------------
    def __getstate__(self):
        # the compiled kernels are found again after unpickling
        return {k: v for k, v in self.__dict__.items() if k != "_k"}

    def __setstate__(self, state):
        self.__dict__.update(state, _k=None)

    def _key(self):
        return (self._c.tobytes(), self._tip.tobytes(), self.joint_names,
                self.position_limits.tobytes(), self.velocity_limits.tobytes(),
                self.torque_limits.tobytes(), self.name)

    def __eq__(self, other):
        return type(other) is type(self) and other._key() == self._key()

    def __hash__(self):
        return hash(self._key())

    def __repr__(self):
        extra = f", payload={self.payload:g}" if self.payload else ""
        return (f"SerialArm({self.name!r}, n={self.n}, "
                f"mass={self.total_mass:.4g} kg{extra})")


def _f64(v):
    return np.ascontiguousarray(v, dtype=np.float64)


def _check_inertia(what, inertia):
    """Refuse an inertia tensor that is not symmetric positive semi-definite."""
    scale = max(float(np.abs(inertia).max()), 1e-300)
    if np.abs(inertia - inertia.T).max() > 1e-9 * scale:
        raise ValueError(f"{what}: inertia tensor is not symmetric")
    low = float(np.linalg.eigvalsh(inertia).min())
    if low < -1e-12 * scale:
        raise ValueError(f"{what}: inertia tensor is not positive "
                         f"semi-definite (smallest eigenvalue {low:.3g})")


def _check_mass_matrix(c, names):
    """Refuse an arm whose D(q = 0) is singular (a joint that moves nothing)."""
    n = int(c[0])
    D = np.empty((n, n))
    crba_k(c, np.zeros(n), D)   # plain Python: no compile just to check
    scale = float(np.abs(np.diag(D)).max())
    A = D.copy()
    for j in range(n):
        d = A[j, j] - float(A[j, :j] @ A[j, :j])
        if not d > 1e-12 * max(scale, 1e-300):
            raise ValueError(
                f"the mass matrix D(q) is singular at q = 0: joint "
                f"{names[j]!r} moves no mass or inertia of its own (give its "
                "link a mass and inertia, or a motor inertia)")
        A[j, j] = math.sqrt(d)
        A[j + 1:, j] = (A[j + 1:, j] - A[j + 1:, :j] @ A[j, :j]) / A[j, j]

"""Arms and references from plain settings (command-line options, TOML).

The command line (``--arm``, ``--reference``, ``--config``) and the sweep
grid files (``manipctl sweep``) both describe an arm and a reference with
plain numbers; this module is the one place that turns those settings into
model objects, so that the same settings mean the same run everywhere.
"""

from __future__ import annotations

import math

__all__ = ["ARM_KEYS", "LINK_DEFAULTS", "REFERENCE_KINDS", "build_arm",
           "build_reference"]

#: The settings of an arm and their short names in options and grid files
#: (every entry one number a link).
ARM_KEYS = {"masses": "m", "lengths": "l", "com": "lc", "inertias": "I"}

#: Each link's default (Table I, extended to every link), by short name.
LINK_DEFAULTS = {"m": 1.0, "l": 0.5, "lc": 0.25, "I": 0.25}

#: The reference kinds and the parameters each takes.
REFERENCE_KINDS = {
    "paper": (),
    "setpoint": ("target",),
    "sinusoid": ("amplitude", "omega", "phase", "offset"),
    "quintic": ("start", "end", "duration", "t0"),
}


def build_arm(params, n):
    """The arm that `params` describe: :class:`ArmParams` for 2 links.

    Parameters
    ----------
    params : dict
        Any of ``masses``, ``lengths``, ``com``, ``inertias`` (sequences of
        `n` numbers, SI units) and ``gravity`` (m/s^2); a missing entry keeps
        the default (Table I, extended to every link).
    n : int
        Number of links.

    Returns
    -------
    ArmParams or PlanarArm or None
        None for the default arm of 2 links (Table I), so that callers keep
        the nominal arm's fast path.

    Raises
    ------
    ValueError
        If a sequence does not have `n` entries or the arm is not physical
        (the arm classes' own checks).
    """
    unknown = set(params) - set(ARM_KEYS) - {"gravity"}
    if unknown:
        raise ValueError(f"unknown arm settings {sorted(unknown)}; allowed: "
                         f"{', '.join(ARM_KEYS)}, gravity")
    for name in ARM_KEYS:
        if name in params and len(params[name]) != n:
            raise ValueError(f"arm {name}: {n} numbers expected (one a link), "
                             f"got {len(params[name])}")
    if n == 2:
        if not params:
            return None
        from .two_link import ArmParams
        kw = {}
        for name, pre in ARM_KEYS.items():
            if name in params:
                kw[f"{pre}1"], kw[f"{pre}2"] = params[name]
        if "gravity" in params:
            kw["g"] = params["gravity"]
        return ArmParams(**kw)
    from .planar import planar_arm
    return planar_arm(n, **{k: (list(v) if k in ARM_KEYS else v)
                            for k, v in params.items()})


def build_reference(kind, params, n):
    """The reference that ``(kind, params)`` describe, for `n` joints.

    Parameters
    ----------
    kind : {'paper', 'setpoint', 'sinusoid', 'quintic'}
        The paper's eq. 22 (extended to `n` joints), a set point, a sinusoid
        or a quintic point-to-point move.
    params : dict
        Its parameters; a missing one keeps its default: ``target`` zeros;
        ``amplitude``, ``omega``, ``phase``, ``offset`` those of eq. 22;
        ``start`` zeros, ``end`` (pi/2, 0, ...), ``duration`` 2 s, ``t0`` 0.
    n : int
        Number of joints.

    Returns
    -------
    Reference

    Raises
    ------
    ValueError
        For an unknown kind or parameter, or values the reference classes
        refuse.
    """
    from . import reference as ref
    allowed = REFERENCE_KINDS
    if kind not in allowed:
        raise ValueError(f"unknown reference kind {kind!r}; choose from "
                         f"{', '.join(allowed)}")
    unknown = set(params) - set(allowed[kind])
    if unknown:
        raise ValueError(f"{sorted(unknown)} not parameters of a {kind} "
                         f"reference; allowed: {', '.join(allowed[kind]) or 'none'}")
    if kind == "paper":
        return ref.paper_reference(n)
    if kind == "setpoint":
        return ref.SetPoint(target=tuple(params.get("target", [0.0] * n)))
    if kind == "sinusoid":
        paper = ref.paper_reference(n)
        return ref.Sinusoid(**{
            k: tuple(params.get(k, getattr(paper, k)))
            for k in allowed["sinusoid"]})
    return ref.QuinticMove(
        start=tuple(params.get("start", [0.0] * n)),
        end=tuple(params.get("end", [math.pi / 2] + [0.0] * (n - 1))),
        duration=params.get("duration", 2.0), t0=params.get("t0", 0.0))

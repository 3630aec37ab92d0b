"""Checks of user-supplied numbers, shared by every entry point (private)."""

import math
import reprlib
from numbers import Real

import numpy as np

__all__ = ["LIMITS", "quote", "real_number", "real_vector", "float_array", "complex_number",
           "disturbance_vector", "divergence_causes", "describe_causes",
           "per_joint_entries", "per_joint"]


#: Largest magnitudes accepted: far beyond anything physical for this arm,
#: well inside what double precision integrates without overflow.
LIMITS = {"disturbance": 1e6, "t_final": 1e6, "payload": 1e4}


#: Most characters of a bad value an error message quotes.
QUOTE_CHARS = 40

_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = QUOTE_CHARS
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_REPR.maxlevel = 3


def quote(value):
    """`value`'s repr for an error message: at most a few dozen characters.

    Long strings and containers are cut (``'aaaa...aaa'``, ``[1, 2, ...]``)
    so that a bad value of megabytes makes a one-line message, not a
    megabyte one.

    Parameters
    ----------
    value : object
        The user's value.

    Returns
    -------
    str
    """
    text = _REPR.repr(value)
    if len(text) > 2 * QUOTE_CHARS:  # nested containers add up
        text = text[:2 * QUOTE_CHARS - 3] + "..."
    return text


def real_number(name, value, *, positive=False, nonneg=False, limit=None):
    """`value` as a float, or one clear error naming `name` and the rule.

    Parameters
    ----------
    name : str
        What the number is, for the message.
    value : object
        The user's value.
    positive, nonneg : bool
        Require ``> 0`` or ``>= 0``.
    limit : float, optional
        Largest magnitude accepted.

    Returns
    -------
    float
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number, got {quote(value)}")
    try:
        value = float(value)
    except OverflowError:
        raise ValueError(
            f"{name} is too large to be a float"
            + (f": at most {limit:g}" if limit is not None else "")) from None
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    if positive and value <= 0:
        raise ValueError(f"{name} must be positive, got {value}")
    if nonneg and value < 0:
        raise ValueError(f"{name} must be non-negative, got {value}")
    if limit is not None and abs(value) > limit:
        raise ValueError(f"{name} = {value:g} is too large: at most {limit:g}")
    return value


def float_array(name, value, what="real numbers"):
    """`value` as a float array of any shape, refusing what is not real.

    Complex entries (even with zero imaginary part: a complex array is
    never silently made real), booleans, strings and objects are a
    TypeError; an integer too large for a float is a ValueError (never an
    ``OverflowError``).  Shape and finiteness are the caller's to check.

    Parameters
    ----------
    name : str
        What the array is, for the message.
    value : array_like
        The user's value.
    what : str
        What the entries must be, for the message.

    Returns
    -------
    ndarray of float
    """
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be {what}, got {quote(value)}")
    try:
        raw = np.asarray(value)
    except (OverflowError, ValueError):
        raw = np.asarray(value, dtype=object) if not isinstance(value, np.ndarray) \
            else value
    except TypeError:
        raise TypeError(f"{name} must be {what}, got {quote(value)}") from None
    if np.iscomplexobj(raw) or raw.dtype == bool or raw.dtype.kind in "USV" or any(
            isinstance(v, (complex, np.complexfloating, bool, np.bool_, str, bytes))
            for v in (raw.ravel().tolist() if raw.dtype == object else ())):
        raise TypeError(f"{name} must be {what}, got {quote(value)}")
    try:
        return np.asarray(value, dtype=float)
    except OverflowError:
        raise ValueError(f"{name} has an entry too large to be a float") from None
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {what}, got {quote(value)}") from None


def complex_number(name, value):
    """`value` as a Python complex, refusing bools, text and overflow.

    Parameters
    ----------
    name : str
        What the number is, for the message.
    value : object
        The user's value (a real or complex number).

    Returns
    -------
    complex
    """
    from numbers import Number
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Number, np.number)):
        raise TypeError(f"{name} ({quote(value)}) is not a number")
    try:
        return complex(value)
    except OverflowError:
        raise ValueError(f"{name} is too large to be a float") from None


def real_vector(name, value, n):
    """`value` as a float array of `n` finite entries, or one clear error.

    Complex entries are refused (never silently made real), as are
    booleans and integers too large for a float.

    Parameters
    ----------
    name : str
        What the vector is, for the message.
    value : array_like
        The user's value.
    n : int
        Required number of entries.

    Returns
    -------
    ndarray, shape (n,)
    """
    raw = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if raw is None or np.iscomplexobj(raw) or raw.dtype == bool or any(
            isinstance(v, (complex, bool, np.bool_))
            for v in (raw.ravel().tolist() if raw.dtype == object else ())):
        raise TypeError(
            f"{name} must be {n} real numbers, got {quote(value)}")
    try:
        arr = np.asarray(value, dtype=float)
    except OverflowError:
        raise ValueError(f"{name} has an entry too large to be a float") from None
    except (TypeError, ValueError):
        raise TypeError(
            f"{name} must be {n} real numbers, got {quote(value)}") from None
    if arr.shape != (n,):
        raise ValueError(
            f"{name} must have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def per_joint_entries(name, value, check):
    """`value` as a tuple of entries, each passed through `check`.

    The one rule of an effect's setting that is "one number for every joint,
    or one per joint" (actuator limits, friction coefficients, sensors): a
    scalar is one entry, a flat list, tuple or array its entries.

    Parameters
    ----------
    name : str
        The setting, for the message.
    value : object
        The user's value.
    check : callable
        Called with each entry; returns it checked (or raises).

    Returns
    -------
    tuple
    """
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if not isinstance(value, (list, tuple, np.ndarray)):
        return (check(value),)
    arr = np.asarray(value, dtype=object)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be one number or one per joint, got "
                         f"{quote(value)}")
    return tuple(check(v) for v in arr)


def per_joint(name, value, n, check):
    """`value` for each of `n` joints: a float array of shape ``(n,)``.

    Parameters
    ----------
    name : str
        The setting, for the message.
    value : object
        One value for every joint, or `n` values (:func:`per_joint_entries`).
    n : int
        Joints of the arm.
    check : callable
        Checks one entry (as in :func:`per_joint_entries`).

    Returns
    -------
    ndarray, shape (n,)
    """
    entries = per_joint_entries(name, value, check)
    if len(entries) not in (1, n):
        raise ValueError(f"{name} must be one number or {n} (one per joint), "
                         f"got {len(entries)}")
    return np.full(n, entries[0], dtype=float) if len(entries) == 1 \
        else np.array(entries, dtype=float)


def disturbance_vector(value, n):
    """A constant disturbance of `n` joints, checked as every entry point does.

    Parameters
    ----------
    value : array_like
        The user's value (N m, or rad/s^2 in acceleration mode).
    n : int
        Number of joints.

    Returns
    -------
    ndarray, shape (n,)
    """
    d = real_vector("disturbance", value, n)
    if d.size and np.max(np.abs(d)) > LIMITS["disturbance"]:
        raise ValueError(
            f"disturbance {quote(d.tolist())} is too large: at most "
            f"{LIMITS['disturbance']:g} in magnitude")
    return d


#: An initial arm state within this fraction of the state bound is "near" it.
NEAR_BOUND = 0.25


def divergence_causes(scenario):
    """What in a scenario can explain a divergence, as short phrases.

    Shared by the laws' divergence hints, so that a message names the real
    cause: an initial state near the state bound, a model that differs from
    the true arm (model mismatch), a large disturbance.  Only causes that
    are present are listed (an exact model is never blamed).

    Parameters
    ----------
    scenario : Scenario
        The run's scenario (``x0``, ``state_bound``, ``arm``, ``model``,
        ``disturbance``).

    Returns
    -------
    list of str
    """
    causes = []
    n = int(getattr(scenario, "n_joints", len(scenario.disturbance)))
    x0 = np.asarray(scenario.x0, dtype=float)[:2 * n]
    bound = float(scenario.state_bound)
    peak = float(np.max(np.abs(x0))) if x0.size else 0.0
    if peak >= NEAR_BOUND * bound:
        causes.append(
            f"an initial state at |x| = {peak:.4g}, near the state bound "
            f"+-{bound:g} (the run has little room before it counts as diverged; "
            "start closer to the reference or raise state_bound)")
    if scenario.arm != scenario.model:
        diff = getattr(scenario.arm, "payload", 0.0) - getattr(scenario.model, "payload", 0.0)
        what = f"a payload of {diff:g} kg" if diff else "arm parameters"
        causes.append(f"model mismatch ({what} unknown to the controller acts as an "
                      "extra disturbance)")
    d = float(np.linalg.norm(np.asarray(scenario.disturbance, dtype=float)))
    if d > 0:
        causes.append(f"the disturbance, ||d|| = {d:.4g}")
    return causes


def describe_causes(causes):
    """``'a; b'`` for :func:`divergence_causes`, or a neutral sentence.

    Parameters
    ----------
    causes : list of str

    Returns
    -------
    str
    """
    if not causes:
        return ("no initial offset near the bound, no model mismatch and no "
                "disturbance explain it: look at the gains and the horizon")
    return ("likely cause" + ("s" if len(causes) > 1 else "") + ": "
            + "; ".join(causes))

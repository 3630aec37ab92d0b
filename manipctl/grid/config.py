"""The grid file of ``manipctl sweep``: TOML, validated in one pass.

A grid file names the law, its fixed settings and a grid whose every key is
a list; the members of the sweep are the Cartesian product of the grid's
lists, in the order the keys are written::

    law = "inverse-dynamics"      # a registered name, FILE.py:NAME or pkg.mod:NAME
    engine = "auto"               # auto (default) | fast | block

    [fixed]                       # optional: the same for every member
    gains = {kd = 20.0}           # gains not in the grid (the rest: defaults)
    t_final = 5.0
    links = 2                     # planar arm of N links (default 2, Table I)
    arm = {m2 = 1.5}              # true arm: m, l, lc, I (every link or a list), g
    reference = {kind = "setpoint", target = [0.5, 0.2]}
    rtol = 1e-8

    [grid]                        # every key a list
    kp = [10.0, 50.0, 100.0]      # any gain of the law
    disturbance = [[0, 0], [1, 0.5]]  # a list of vectors, one number a joint
    payload = [0.0, 0.5]          # kg, added to the arm's own (as simulate)
    initial_state = [[0, 0, 0, 0]]
    t_final = [5.0]

    [output]                      # optional
    last = 2.0                    # window (s) of max |error| over the last seconds
    trajectory_rate = 10          # Hz: keep downsampled q and u (default: none)

    [run]                         # optional
    chunk_size = 200              # members a chunk (default: sized to memory)
    memory_mb = 256               # memory a chunk may use on a worker

Every mistake -- an unknown key, a value of the wrong type or shape, an
empty grid or an empty list -- is one :class:`ValueError` (or
:class:`TypeError`) line naming the file and the key; the command line
prints it and exits with status 2.  Nothing in the file is evaluated.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
from numbers import Integral, Real

__all__ = ["GridConfig", "parse_config", "load_config", "SCENARIO_KEYS",
           "ENGINES", "N_LINKS_MAX", "MAX_MEMBERS"]

#: Engines of a grid: ``auto`` runs each member on the compiled engine
#: where it can and on the block engine otherwise.
ENGINES = ("auto", "fast", "block")

#: Grid keys other than the law's gains.
SCENARIO_KEYS = ("disturbance", "payload", "initial_state", "t_final")

#: Largest number of links (the symbolic derivation's limit).
N_LINKS_MAX = 8

#: Most members one grid may hold (a work bound: the plan itself is kept in
#: memory, one record a member).
MAX_MEMBERS = 10_000_000

_TOP = ("law", "engine", "fixed", "grid", "output", "run")
_FIXED = ("gains", "links", "arm", "model", "reference", "disturbance_mode",
          "sample_time", "rtol", "atol", "max_rhs_evals", "state_bound",
          "output_rate") + SCENARIO_KEYS
_OUTPUT = ("last", "trajectory_rate")
_RUN = ("chunk_size", "memory_mb")
_ARM_KEYS = ("m", "l", "lc", "I", "g")
from ..model.spec import REFERENCE_KINDS as _REFERENCE_KEYS  # one table for every face
# default output rate of the engines (simulate's t_eval: 100 per second)
_OUTPUT_RATE = 100.0


class _Where:
    """Prefix of every message: the file (or 'grid') and the key."""

    def __init__(self, source):
        self.source = source

    def fail(self, key, text, kind=ValueError):
        raise kind(f"{self.source}: {key}: {text}")


def _number(where, key, value, *, positive=False, nonneg=False,
            integer=False, limit=None):
    if isinstance(value, bool) or not isinstance(value, Real):
        where.fail(key, f"must be a {'integer' if integer else 'number'}, "
                   f"got {value!r}", TypeError)
    if integer and not isinstance(value, Integral):
        where.fail(key, f"must be an integer, got {value!r}", TypeError)
    value = int(value) if integer else float(value)
    if not math.isfinite(value):
        where.fail(key, f"must be finite, got {value!r}")
    if positive and value <= 0:
        where.fail(key, f"must be positive, got {value!r}")
    if nonneg and value < 0:
        where.fail(key, f"must be non-negative, got {value!r}")
    if limit is not None and abs(value) > limit:
        where.fail(key, f"{value!r} is too large: at most {limit:g}")
    return value


def _vector(where, key, value, n, what):
    if not isinstance(value, list):
        where.fail(key, f"must be a vector of {n} numbers ({what}), got "
                   f"{value!r}", TypeError)
    if len(value) != n:
        where.fail(key, f"must have {n} entries ({what}), got {len(value)}: "
                   f"{value!r}")
    return tuple(_number(where, key, v) for v in value)


def _list(where, key, value):
    if not isinstance(value, list):
        where.fail(key, "every grid key is a list (write [value] for one "
                   f"value), got {value!r}", TypeError)
    if not value:
        where.fail(key, "the list is empty: a grid key needs at least one "
                   "value")
    return value


def _table(where, key, value, allowed):
    if not isinstance(value, dict):
        where.fail(key, f"must be a table, got {value!r}", TypeError)
    for k in value:
        if k not in allowed:
            where.fail(f"{key}.{k}" if key else k,
                       f"unknown key; allowed: {', '.join(allowed) or 'none'}")
    return value


@dataclasses.dataclass(frozen=True)
class GridConfig:
    """A validated grid: the law, its fixed settings and the grid lists.

    Build it with :func:`load_config` (a file) or :func:`parse_config` (a
    dict or TOML text).  It holds plain data only (numbers, tuples,
    strings), so it pickles to any worker; :meth:`scenario_kwargs` builds
    the arm, model and reference objects where they are needed.

    Attributes
    ----------
    law : str or ControlLaw
        The law as given: a registered name, ``FILE.py:NAME``,
        ``package.module:NAME`` or a law object.
    law_name : str
        The law's name.
    engine : {'auto', 'fast', 'block'}
        Engine choice of the grid.
    links : int
        Number of joints of the arm.
    fixed : dict
        Fixed settings (validated plain values): ``gains``, ``arm``,
        ``model``, ``reference``, solver settings, and the scenario keys
        not in the grid.
    grid : dict of str to tuple
        Grid key -> values, in the file's order (vectors as tuples).
    last : float
        Window in s of ``max_abs_error_last``.
    trajectory_rate : float or None
        Points per second of the kept trajectories (None: none kept).
    chunk_size : int or None
        Members a chunk (None: sized to memory).
    memory_mb : float
        Memory in MiB a chunk may use on a worker.
    source : str
        Where the grid came from (file name), for messages.
    text : str
        The grid as canonical JSON (what the results' provenance records).
    """

    law: object
    law_name: str
    engine: str
    links: int
    fixed: dict
    grid: dict
    last: float = 2.0
    trajectory_rate: float | None = None
    chunk_size: int | None = None
    memory_mb: float = 256.0
    source: str = "grid"
    text: str = ""

    @property
    def dims(self):
        """The grid keys, in order (tuple of str)."""
        return tuple(self.grid)

    @property
    def shape(self):
        """Number of values of each grid key (tuple of int)."""
        return tuple(len(v) for v in self.grid.values())

    @property
    def size(self):
        """Number of members: the product of :attr:`shape` (int)."""
        return math.prod(self.shape)

    def fingerprint(self):
        """A hash of everything that decides the results (str, 16 hex).

        Finished chunks on disk are reused only by a grid with the same
        fingerprint.  A law loaded from a file adds the file's contents.

        Returns
        -------
        str
        """
        h = hashlib.sha256(self.text.encode())
        spec = self.law if isinstance(self.law, str) else None
        if spec and ":" in spec:
            path = spec.rsplit(":", 1)[0]
            if path.endswith(".py") and os.path.isfile(path):
                with open(path, "rb") as fh:
                    h.update(fh.read())
        if spec is None:
            h.update(repr(("object", self.law_name)).encode())
        return h.hexdigest()[:16]

    def member_values(self, index):
        """The grid values of member `index` (dict key -> value).

        Parameters
        ----------
        index : tuple of int
            One index per grid key.

        Returns
        -------
        dict
        """
        return {k: v[i] for (k, v), i in zip(self.grid.items(), index)}

    def scenario_kwargs(self, values):
        """The arguments of :func:`~manipctl.simulate` for one member.

        Parameters
        ----------
        values : dict
            The member's grid values (:meth:`member_values`).

        Returns
        -------
        dict
            ``controller``, ``gains`` and every scenario argument (arm,
            model, reference objects built here).
        """
        fx = self.fixed
        gains = dict(fx.get("gains", {}))
        kw = {}
        for key, value in values.items():
            if key in SCENARIO_KEYS:
                kw[key] = value
            else:
                gains[key] = value
        for key in SCENARIO_KEYS:
            if key not in kw and key in fx:
                kw[key] = fx[key]
        for key in ("disturbance_mode", "sample_time", "rtol", "atol",
                    "max_rhs_evals", "state_bound"):
            if key in fx:
                kw[key] = fx[key]
        arm, model, reference = _objects(self)
        kw["arm"] = arm
        kw["model"] = model
        kw["reference"] = reference
        tf = kw.get("t_final", 10.0)
        kw["t_final"] = tf
        kw["t_eval"] = _output_times(tf, fx.get("output_rate", _OUTPUT_RATE))
        return dict(controller=self.law, gains=gains, **kw)


def _output_times(t_final, rate):
    from ..sim.scenario import output_times
    return output_times(t_final, rate)


# the objects of a grid, built once a process (they are pure functions of it)
_OBJECTS = {}


def _objects(cfg):
    key = json.dumps([cfg.links, cfg.fixed.get("arm"), cfg.fixed.get("model"),
                      cfg.fixed.get("reference")], sort_keys=True)
    if key not in _OBJECTS:
        where = _Where(cfg.source)
        _OBJECTS[key] = (
            _arm(where, "fixed.arm", cfg.fixed.get("arm"), cfg.links),
            _arm(where, "fixed.model", cfg.fixed.get("model"), cfg.links),
            _reference(where, cfg.fixed.get("reference"), cfg.links))
    return _OBJECTS[key]


def _arm(where, key, params, n):
    """ArmParams (2 links) or a PlanarArm, or None for the nominal arm."""
    from ..model.spec import ARM_KEYS, build_arm
    if params is None:
        if n == 2:
            return None
        from ..model.planar import planar_arm
        return planar_arm(n)
    settings = {}
    for name, short in ARM_KEYS.items():
        if short in params:
            v = params[short]
            settings[name] = list(v) if isinstance(v, (list, tuple)) else [v] * n
    if "g" in params:
        settings["gravity"] = params["g"]
    try:
        return build_arm(settings, n)
    except (TypeError, ValueError) as exc:
        where.fail(key, " ".join(str(exc).split()))

def _reference(where, params, n):
    from ..model.spec import build_reference
    params = dict(params or {})
    kind = params.pop("kind", "paper")
    try:
        return build_reference(kind, params, n)
    except (TypeError, ValueError) as exc:
        where.fail("fixed.reference", " ".join(str(exc).split()))

def _check_arm(where, key, value, n):
    """An arm table: m, l, lc, I (every link, or a list), m1..mN, ..., g."""
    if not isinstance(value, dict):
        where.fail(key, f"must be a table, got {value!r}", TypeError)
    from ..model.spec import LINK_DEFAULTS as defaults
    vectors = {}
    out = {}
    per_link = {}
    for k, v in value.items():
        name = f"{key}.{k}"
        if k == "g":
            out[k] = _number(where, name, v, nonneg=True)
            continue
        base = k.rstrip("0123456789")
        index = k[len(base):]
        if base not in defaults or (index and not 1 <= int(index) <= n):
            where.fail(name, "unknown key; allowed: m, l, lc, I (every link "
                       f"or a list of {n}), m1..m{n}, l1..l{n}, lc1..lc{n}, "
                       f"I1..I{n}, g")
        if index:
            per_link[(base, int(index) - 1)] = _number(
                where, name, v, positive=(base != "I"), nonneg=True)
        elif isinstance(v, list):
            vectors[base] = list(_vector(where, name, v, n,
                                         "one number a link"))
        else:
            vectors[base] = [_number(where, name, v, positive=(base != "I"),
                                     nonneg=True)] * n
    for (base, i), v in per_link.items():
        vectors.setdefault(base, [defaults[base]] * n)[i] = v
    for base, vec in vectors.items():
        if base != "I" and any(x <= 0 for x in vec):
            where.fail(f"{key}.{base}", f"must be positive, got {vec}")
        out[base] = tuple(vec)
    return out


def _check_reference(where, value, n):
    _table(where, "fixed.reference", value,
           ("kind",) + tuple({p for ps in _REFERENCE_KEYS.values() for p in ps}))
    kind = value.get("kind", "paper")
    if kind not in _REFERENCE_KEYS:
        where.fail("fixed.reference.kind", f"unknown kind {kind!r}; choose "
                   f"from {', '.join(_REFERENCE_KEYS)}")
    out = {"kind": kind}
    for k, v in value.items():
        if k == "kind":
            continue
        if k not in _REFERENCE_KEYS[kind]:
            where.fail(f"fixed.reference.{k}", f"not a parameter of a {kind} "
                       f"reference; allowed: "
                       f"{', '.join(_REFERENCE_KEYS[kind]) or 'none'}")
        if k in ("duration", "t0"):
            out[k] = _number(where, f"fixed.reference.{k}", v,
                             positive=(k == "duration"), nonneg=True)
        else:
            out[k] = _vector(where, f"fixed.reference.{k}", v, n,
                             "one number a joint")
    return out


def _scenario_value(where, key, value, n):
    """One value of a scenario key (disturbance, payload, ...), validated."""
    from .._validate import LIMITS
    kind = key.rpartition(".")[2]
    if kind == "disturbance":
        d = _vector(where, key, value, n, "one torque a joint, N m")
        if max(abs(x) for x in d) > LIMITS["disturbance"]:
            where.fail(key, f"{list(d)} is too large: at most "
                       f"{LIMITS['disturbance']:g} in magnitude")
        return d
    if kind == "initial_state":
        return _vector(where, key, value, 2 * n, "q1..qN dq1..dqN")
    if kind == "payload":
        return _number(where, key, value, nonneg=True, limit=LIMITS["payload"])
    return _number(where, key, value, positive=True, limit=LIMITS["t_final"])


def parse_config(data, *, law=None, source="grid"):
    """Validate a grid (a dict as read from TOML, or TOML text).

    Parameters
    ----------
    data : dict or str
        The grid: the parsed TOML document, or its text.
    law : str or ControlLaw, optional
        The law, overriding (or standing in for) the file's ``law`` key --
        how the API passes a law object written in a notebook.
    source : str
        Name used in messages (the file name).

    Returns
    -------
    GridConfig

    Raises
    ------
    ValueError, TypeError
        One line naming `source` and the key: unknown keys, wrong types or
        shapes, an empty grid or list, an unknown law or gain.
    """
    where = _Where(source)
    if isinstance(data, str):
        from .. import _toml as tomllib  # tomllib, or tomli on Python 3.10
        try:
            data = tomllib.loads(data)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{source}: not valid TOML: "
                             f"{' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        raise TypeError(f"{source}: a grid must be a table, got "
                        f"{type(data).__name__}")
    _table(where, "", data, _TOP)
    spec = law if law is not None else data.get("law", None)
    if spec is None:
        where.fail("law", "missing: name the law (law = \"inverse-dynamics\", "
                   "\"FILE.py:NAME\" or \"package.module:NAME\")")
    if law is None and not isinstance(spec, str):
        where.fail("law", f"must be a string, got {spec!r}", TypeError)
    from ..laws.registry import get_law
    try:
        law_obj = get_law(spec)
    except (TypeError, ValueError) as exc:
        where.fail("law", " ".join(str(exc).split()))
    if isinstance(spec, str) and ".py:" in spec:
        # workers (other processes, other folders) load the same file
        path, _, name = spec.rpartition(":")
        spec = f"{os.path.abspath(path)}:{name}"
    elif not isinstance(spec, str):
        try:  # a registered law travels by name
            if get_law(law_obj.name) is law_obj:
                spec = law_obj.name
        except ValueError:
            pass
    engine = data.get("engine", "auto")
    if engine not in ENGINES:
        where.fail("engine", f"must be one of {', '.join(ENGINES)}, got "
                   f"{engine!r}")

    fixed_in = _table(where, "fixed", data.get("fixed", {}), _FIXED)
    links = _number(where, "fixed.links", fixed_in.get("links", 2),
                    integer=True)
    if not 1 <= links <= N_LINKS_MAX:
        where.fail("fixed.links", f"must be from 1 to {N_LINKS_MAX}, got "
                   f"{links}")
    gain_names = tuple(law_obj.gain_names)

    if "grid" not in data:
        where.fail("grid", "missing: a sweep needs a [grid] table with at "
                   "least one key")
    grid_in = _table(where, "grid", data["grid"], gain_names + SCENARIO_KEYS)
    if not grid_in:
        where.fail("grid", "the grid is empty: give at least one key (a gain "
                   f"of {law_obj.name}: {', '.join(gain_names) or 'none'}; or "
                   f"{', '.join(SCENARIO_KEYS)})")
    grid = {}
    for key, values in grid_in.items():
        values = _list(where, f"grid.{key}", values)
        if key in SCENARIO_KEYS:
            vals = tuple(_scenario_value(where, f"grid.{key}", v, links)
                         for v in values)
        else:
            vals = tuple(_number(where, f"grid.{key}", v) for v in values)
        if len(set(vals)) != len(vals):
            where.fail(f"grid.{key}", "a value repeats (each value is a "
                       "coordinate of the results)")
        grid[key] = vals

    fixed = {}
    for key, value in fixed_in.items():
        name = f"fixed.{key}"
        if key in grid and key in SCENARIO_KEYS:
            where.fail(name, "is also a grid key: give it in one place")
        if key == "links":
            continue
        if key == "gains":
            _table(where, name, value, gain_names)
            for g in value:
                if g in grid:
                    where.fail(f"{name}.{g}", "is also a grid key: give it "
                               "in one place")
            fixed[key] = {g: _number(where, f"{name}.{g}", v)
                          for g, v in value.items()}
        elif key in ("arm", "model"):
            fixed[key] = _check_arm(where, name, value, links)
        elif key == "reference":
            fixed[key] = _check_reference(where, value, links)
        elif key in SCENARIO_KEYS:
            fixed[key] = _scenario_value(where, name, value, links)
        elif key == "disturbance_mode":
            if value not in ("torque", "acceleration"):
                where.fail(name, "must be 'torque' or 'acceleration', got "
                           f"{value!r}")
            fixed[key] = value
        elif key == "max_rhs_evals":
            fixed[key] = _number(where, name, value, integer=True,
                                 positive=True)
        elif key == "output_rate":
            fixed[key] = _number(where, name, value, positive=True,
                                 limit=1e6)
        else:
            fixed[key] = _number(where, name, value, positive=True)

    out_in = _table(where, "output", data.get("output", {}), _OUTPUT)
    last = _number(where, "output.last", out_in.get("last", 2.0),
                   positive=True)
    rate = out_in.get("trajectory_rate")
    if rate is not None:
        rate = _number(where, "output.trajectory_rate", rate, positive=True)
        base = fixed.get("output_rate", _OUTPUT_RATE)
        step = base / rate
        if abs(step - round(step)) > 1e-9 or round(step) < 1:
            where.fail("output.trajectory_rate",
                       f"{rate:g} Hz must divide the output rate "
                       f"({base:g} Hz) into whole steps")
    run_in = _table(where, "run", data.get("run", {}), _RUN)
    chunk = run_in.get("chunk_size")
    if chunk is not None:
        chunk = _number(where, "run.chunk_size", chunk, integer=True,
                        positive=True)
    memory = _number(where, "run.memory_mb", run_in.get("memory_mb", 256.0),
                     positive=True)

    size = math.prod(len(v) for v in grid.values())
    if size > MAX_MEMBERS:
        where.fail("grid", f"{size:.3g} members: at most {MAX_MEMBERS:g}")
    canon = json.dumps({
        "law": spec if isinstance(spec, str) else f"<law {law_obj.name}>",
        "engine": engine, "links": links, "fixed": fixed,
        "grid": {k: list(v) for k, v in grid.items()},
        "output": {"last": last, "trajectory_rate": rate}}, sort_keys=True)
    cfg = GridConfig(law=spec, law_name=law_obj.name, engine=engine,
                     links=links, fixed=fixed, grid=grid, last=last,
                     trajectory_rate=rate, chunk_size=chunk,
                     memory_mb=memory, source=source, text=canon)
    # build the arm, model and reference once here, so their own checks
    # (lc <= l, a reference of the wrong length, ...) are one line too
    _objects(cfg)
    return cfg


def load_config(path, *, law=None):
    """Read and validate a grid file.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file.
    law : str or ControlLaw, optional
        The law, overriding the file's ``law`` key.

    Returns
    -------
    GridConfig

    Raises
    ------
    ValueError
        For a file that cannot be read or is not valid TOML, and for every
        mistake :func:`parse_config` finds (one line).
    """
    from .._toml import read_file
    name = os.path.basename(os.fspath(path))
    data = read_file(path, name)
    return parse_config(data, law=law, source=name)

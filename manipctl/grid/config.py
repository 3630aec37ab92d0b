"""The one TOML schema of every command, and the grid file of ``manipctl sweep``.

Every TOML file the package reads (``simulate``, ``reproduce``, ``sweep``
and ``tune --config``) has this schema; :data:`SCHEMA` lists each key with
the commands that read it.  ``simulate`` reads a grid file without a
``[grid]`` (:func:`read_settings`): the one member it runs.

A grid file names the law, its fixed settings and a grid whose every key is
a list; the members of the sweep are the Cartesian product of the grid's
lists, in the order the keys are written::

    law = "inverse-dynamics"      # a registered name, FILE.py:NAME or pkg.mod:NAME
    engine = "auto"               # auto (default) | fast | block

    [fixed]                       # optional: the same for every member
    gains = {kd = 20.0}           # gains not in the grid (the rest: defaults)
    t_final = 5.0
    links = 2                     # planar arm of N links (default 2, Table I)
    arm = {m2 = 1.5}              # true arm: m, l, lc, I (every link or a list), g;
                                  # or a name: "puma560", "panda", "planar:3", "FILE.urdf"
    reference = {kind = "setpoint", target = [0.5, 0.2]}
    rtol = 1e-8

    [grid]                        # every key a list
    kp = [10.0, 50.0, 100.0]      # any gain of the law
    disturbance = [[0, 0], [1, 0.5]]  # a list of vectors, one number a joint
    payload = [0.0, 0.5]          # kg, added to the arm's own (as simulate)
    initial_state = [[0, 0, 0, 0]]
    t_final = [5.0]
    # arm = ["planar:3", "my3.urdf"]  # named arms of one joint count

    [output]                      # optional
    last = 2.0                    # window (s) of max |error| over the last seconds
    trajectory_rate = 10          # Hz: keep downsampled q and u (default: none)

    [run]                         # optional
    chunk_size = 200              # members a chunk (default: sized to memory)
    memory_mb = 256               # memory a chunk may use on a worker

Every mistake -- an unknown key, a value of the wrong type or shape, an
empty grid or an empty list, a grid too large -- is one :class:`ValueError`
(or :class:`TypeError`) line naming the file and the key, quoting at most a
few dozen characters of a bad value; the command line prints it and exits
with status 2.

A grid file is as trusted as a script: its values are data (parsed as TOML,
never evaluated), but ``law = "FILE.py:NAME"`` or ``"package.module:NAME"``
*runs* that file or module, as ``simulate --law FILE.py:NAME`` does.
A relative ``FILE.py`` is found next to the grid file (not in the current
folder).  The law is loaded once, here; :attr:`GridConfig.law_hash` is its
dependency fingerprint (:func:`manipctl.laws.fingerprint.law_fingerprint`),
with which every worker checks that it runs the same law.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import threading
from numbers import Integral, Real

from .._validate import quote

__all__ = ["GridConfig", "parse_config", "load_config", "SCENARIO_KEYS",
           "SCHEMA", "COMMANDS", "schema_keys",
           "ENGINES", "N_LINKS_MAX", "MAX_MEMBERS", "LawChanged"]

#: Engines of a grid: ``auto`` runs each member on the compiled engine
#: where it can and on the block engine otherwise.
ENGINES = ("auto", "fast", "block")

#: Grid keys other than the law's gains.
SCENARIO_KEYS = ("disturbance", "payload", "initial_state", "t_final")

#: Largest number of links (the symbolic derivation's limit).
N_LINKS_MAX = 8

#: Most members one grid may hold: every gain set is checked before the
#: run (a few minutes at this size, with a progress bar) and the Dataset is
#: assembled in memory; split a larger sweep into several grid files.
MAX_MEMBERS = 1_000_000

#: Longest law specification (``FILE.py:NAME``) a grid may give.
MAX_LAW_SPEC = 4096


class LawChanged(ValueError):
    """The law a worker loads is not the law the sweep started with."""

#: Commands that read the schema (``simulate --config``, ``sweep --config``,
#: ``reproduce --config``, ``tune --config``).
COMMANDS = ("simulate", "sweep", "reproduce", "tune")
_SWEEPS = ("sweep", "tune")
_RUNS = ("simulate", "sweep", "tune")

#: THE schema of every TOML file the package reads: ``(table, key)`` ->
#: ``(commands that accept it, what it is)``; table ``""`` is the top level.
#: One row a key -- a new setting is one new row here (and its check in
#: :func:`parse_config` if it is not a positive number); every message
#: naming the allowed keys, the docs page (docs/cli.md) and the vocabulary
#: table (:mod:`manipctl.vocabulary`) are read from it.  ``[tune]`` is the
#: tuning table of :mod:`manipctl.design.tune` (its keys: ``TUNE_KEYS``).
SCHEMA = {
    ("", "law"): (COMMANDS, "the law: a registered name, FILE.py:NAME or "
                  "package.module:NAME (reproduce: a list, laws besides the "
                  "paper's three)"),
    ("", "engine"): (COMMANDS, "auto | fast | block"),
    ("fixed", "gains"): (_RUNS, "the law's gains by name, a table"),
    ("fixed", "links"): (COMMANDS, "joints of the planar arm (default 2)"),
    ("fixed", "arm"): (COMMANDS, "the true arm: a name (puma560, panda, ur5, "
                       "planar:N, FILE.urdf) or a table of planar "
                       "parameters m, l, lc, I, g"),
    ("fixed", "model"): (_RUNS, "the controller's arm model (a table as arm; "
                         "default: the true arm's nominal model)"),
    ("fixed", "reference"): (_RUNS, "the reference: a table, kind = paper | "
                             "setpoint | sinusoid | quintic and its "
                             "parameters"),
    ("fixed", "disturbance_mode"): (_RUNS, "torque | acceleration"),
    ("fixed", "sample_time"): (_RUNS, "sample period of a digital law, s"),
    ("fixed", "rtol"): (_RUNS, "relative solver tolerance"),
    ("fixed", "atol"): (_RUNS, "absolute solver tolerance"),
    ("fixed", "max_rhs_evals"): (_RUNS, "right-hand-side evaluations a run "
                                 "may spend"),
    ("fixed", "state_bound"): (_RUNS, "|state| at which a run diverged"),
    ("fixed", "output_rate"): (_RUNS, "output points per simulated second"),
    ("fixed", "disturbance"): (COMMANDS, "constant disturbance, one number a "
                               "joint (N m)"),
    ("fixed", "payload"): (COMMANDS, "tip payload of the true arm, kg"),
    ("fixed", "initial_state"): (_RUNS, "q1..qN dq1..dqN"),
    ("fixed", "t_final"): (_RUNS, "simulated time, s"),
    ("grid", "disturbance"): (_SWEEPS, "a list of disturbance vectors"),
    ("grid", "payload"): (_SWEEPS, "a list of payloads"),
    ("grid", "initial_state"): (_SWEEPS, "a list of initial states"),
    ("grid", "t_final"): (_SWEEPS, "a list of horizons"),
    ("grid", "arm"): (("sweep",), "a list of arm names, one joint count "
                      "(a coordinate of the results)"),
    ("grid", "<gain>"): (("sweep",), "a list of values of any gain of the "
                         "law"),
    ("output", "last"): (("sweep",), "window (s) of max |error| over the "
                         "last seconds"),
    ("output", "trajectory_rate"): (("sweep",), "Hz of the kept downsampled "
                                    "q and u (default none)"),
    ("output", "csv"): (("simulate",), "the CSV file to write"),
    ("output", "plot"): (("simulate",), "the figure to write"),
    ("output", "save"): (("simulate",), "the .npz result to write"),
    ("output", "out"): (("reproduce",), "the output folder"),
    ("output", "pdf"): (("reproduce",), "PDFs of every figure too (true or "
                        "false)"),
    ("run", "chunk_size"): (("sweep",), "members a chunk"),
    ("run", "memory_mb"): (("sweep",), "memory a chunk may use on a worker"),
    ("run", "jobs"): (("reproduce",), "worker processes"),
    ("run", "quick"): (("reproduce",), "short horizons (true or false)"),
    ("tune", "<tune>"): (("tune",), "the tuning table (see manipctl tune)"),
}


# the effects (issue 25): the one table of manipctl.sim.effectkeys, one
# schema row each
from ..sim.effectkeys import EFFECT_KEYS as _EFFECTS  # noqa: E402
from ..sim.effectkeys import GRID_EFFECT_KEYS  # noqa: E402
for _key, _what in _EFFECTS.items():
    SCHEMA.setdefault(("fixed", _key), (_RUNS, _what))
for _key in GRID_EFFECT_KEYS:
    SCHEMA.setdefault(("grid", _key), (_SWEEPS, "a list of values of the "
                                        "effect (one number each)"))
del _key, _what

def schema_keys(table, command):
    """The keys `command` accepts in `table` of :data:`SCHEMA` (tuple).

    Parameters
    ----------
    table : str
        ``""`` (the top level), ``"fixed"``, ``"grid"``, ``"output"``,
        ``"run"`` or ``"tune"``.
    command : str
        One of :data:`COMMANDS`.

    Returns
    -------
    tuple of str
        Table ``""`` also lists the tables `command` accepts.
    """
    keys = tuple(k for (t, k), (cmds, _) in SCHEMA.items()
                 if t == table and command in cmds)
    if table == "":
        keys += tuple(dict.fromkeys(
            t for (t, _k), (cmds, _) in SCHEMA.items()
            if t and command in cmds))
    return keys


_ARM_KEYS = ("m", "l", "lc", "I", "g")
from ..model.spec import REFERENCE_KINDS as _REFERENCE_KEYS  # one table for every face
# default output rate of the engines (simulate's t_eval: 100 per second)
_OUTPUT_RATE = 100.0


class _Where:
    """Prefix of every message: the file (or 'grid') and the key."""

    def __init__(self, source):
        self.source = source

    def fail(self, key, text, kind=ValueError):
        raise kind(f"{self.source}: {_name(key)}: {text}")


def _name(key):
    """A key for a message (a key of megabytes is cut, as values are)."""
    key = str(key)
    return key if len(key) <= 80 else quote(key)


def _number(where, key, value, *, positive=False, nonneg=False,
            integer=False, limit=None):
    if isinstance(value, bool) or not isinstance(value, Real):
        where.fail(key, f"must be a {'integer' if integer else 'number'}, "
                   f"got {quote(value)}", TypeError)
    if integer and not isinstance(value, Integral):
        where.fail(key, f"must be an integer, got {quote(value)}", TypeError)
    if integer and abs(value) > 2 ** 62:
        where.fail(key, f"{quote(value)} is too large")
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
                   f"{quote(value)}", TypeError)
    if len(value) != n:
        where.fail(key, f"must have {n} entries ({what}), got {len(value)}: "
                   f"{quote(value)}")
    return tuple(_number(where, key, v) for v in value)


def _list(where, key, value):
    if not isinstance(value, list):
        where.fail(key, "every grid key is a list (write [value] for one "
                   f"value), got {quote(value)}", TypeError)
    if not value:
        where.fail(key, "the list is empty: a grid key needs at least one "
                   "value")
    return value


def _table(where, key, value, allowed):
    if not isinstance(value, dict):
        where.fail(key, f"must be a table, got {quote(value)}", TypeError)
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
    law_hash : str
        The law's dependency fingerprint: its code and the user modules it
        imports, this package and the versions it runs on
        (:func:`manipctl.laws.fingerprint.law_fingerprint`).
    law_parts : tuple of (str, str)
        What `law_hash` covers, part by part (to name a change).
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
    law_hash: str = ""
    law_parts: tuple = ()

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

        The grid (:attr:`text`) and the law's dependency fingerprint
        (:attr:`law_hash`: its code, the user modules it imports, this
        package and the versions of Python, numpy, scipy, numba and
        python-control).  Finished chunks on disk are reused only by a
        grid with the same fingerprint.

        Returns
        -------
        str
        """
        h = hashlib.sha256(self.text.encode())
        h.update(self.law_hash.encode())
        return h.hexdigest()[:16]

    def law_object(self):
        """The law of the grid, loaded once a process and checked.

        The process that parsed the grid holds the law it loaded; any other
        process (a worker) loads it once (a file law: from its file) and
        checks that its dependency fingerprint is :attr:`law_hash`, so
        that a law edited during a sweep never mixes into its results.

        Returns
        -------
        ControlLaw

        Raises
        ------
        LawChanged
            If the law loaded here is not the law the grid was made with
            (the message names what changed).
        """
        key = (self.law if isinstance(self.law, str) else id(self.law),
               self.law_hash)
        law = _LOADED.get(key)
        if law is not None:
            return law
        with _LOCK:
            law = _LOADED.get(key)
            if law is None:
                law = _load_checked(self)
                _LOADED[key] = law
        return law

    def replace(self, **changes):
        """A copy with other settings (``engine``), its text made again.

        Parameters
        ----------
        **changes
            ``engine``.

        Returns
        -------
        GridConfig
        """
        if set(changes) - {"engine"}:
            raise TypeError(f"only the engine can be replaced, not "
                            f"{', '.join(sorted(set(changes) - {'engine'}))}")
        engine = changes.get("engine", self.engine)
        if engine not in ENGINES:
            _Where(self.source).fail("engine", f"must be one of "
                                     f"{', '.join(ENGINES)}, got "
                                     f"{quote(engine)}")
        text = json.loads(self.text)
        text["engine"] = engine
        return dataclasses.replace(self, engine=engine,
                                   text=json.dumps(text, sort_keys=True))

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
        law = self.law_object()
        effects = {k: fx[k] for k in _EFFECTS if k in fx}
        if "sample_time" in fx:
            effects["sample_time"] = fx["sample_time"]
        grid_arm = None
        for key, value in values.items():
            if key in SCENARIO_KEYS:
                kw[key] = value
            elif key == "arm":
                grid_arm = value
            elif key in GRID_EFFECT_KEYS and key not in law.gain_names:
                effects[key] = value
            else:
                gains[key] = value
        for key in SCENARIO_KEYS:
            if key not in kw and key in fx:
                kw[key] = fx[key]
        for key in ("disturbance_mode", "rtol", "atol",
                    "max_rhs_evals", "state_bound"):
            if key in fx:
                kw[key] = fx[key]
        from ..sim.effectkeys import effect_kwargs
        kw.update(effect_kwargs(effects))
        arm, model, reference = _objects(self)
        kw["arm"] = arm if grid_arm is None else \
            _named_arm(_Where(self.source), "grid.arm", grid_arm)
        named = grid_arm is not None or isinstance(fx.get("arm"), str)
        # a named arm's controller model is that arm (simulate's default,
        # model=None), never the planar arm of as many links
        kw["model"] = None if named and "model" not in fx else model
        kw["reference"] = reference
        tf = kw.get("t_final", 10.0)
        kw["t_final"] = tf
        kw["t_eval"] = _output_times(tf, fx.get("output_rate", _OUTPUT_RATE))
        return dict(controller=law, gains=gains, **kw)


# The laws of the grids this process made or checked: (spec, law_hash) -> law
_LOADED = {}
_LOCK = threading.Lock()


def _load_checked(cfg):
    """Load the grid's law in this process and check its fingerprint."""
    from ..laws.fingerprint import describe_changes, law_fingerprint
    from ..laws.registry import get_law
    try:
        law = get_law(cfg.law)
    except (TypeError, ValueError) as exc:
        raise LawChanged(f"{cfg.source}: law: the law the sweep started with "
                         f"no longer loads: {' '.join(str(exc).split())}") \
            from None
    fp = law_fingerprint(law)
    if cfg.law_hash and fp.digest != cfg.law_hash:
        changes = describe_changes(dict(cfg.law_parts), fp.parts)
        raise LawChanged(
            f"{cfg.source}: law {cfg.law_name!r} is not the law this sweep "
            f"started with ({'; '.join(changes) or 'its fingerprint differs'})"
            ": the results would mix two laws; run the sweep again")
    return law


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
    if isinstance(params, str):
        return _named_arm(where, key, params)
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

def _arm_spec(where, key, spec, base):
    """A named arm as the grid keeps it: a URDF path made absolute (found
    next to the grid file, as a law file is)."""
    if len(spec) > MAX_LAW_SPEC:
        where.fail(key, f"{quote(spec)} is {len(spec)} characters long: at "
                   f"most {MAX_LAW_SPEC}")
    if spec.strip().lower().endswith(".urdf"):
        path = spec.strip()
        if base is not None and not os.path.isabs(path):
            path = os.path.join(base, path)
        return os.path.abspath(path)
    return spec.strip()


def _named_arm(where, key, spec):
    """The arm :func:`manipctl.arm` makes of `spec`, or one line naming `key`
    (built once a process: arms are immutable, and one object a name lets
    the fast engine batch the members of one arm together)."""
    from ..model.robots import arm
    if spec not in _ARMS:
        try:
            _ARMS[spec] = arm(spec)
        except (TypeError, ValueError, OSError) as exc:
            where.fail(key, " ".join(str(exc).split()))
    return _ARMS[spec]


_ARMS = {}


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
        where.fail(key, f"must be a table, got {quote(value)}", TypeError)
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
        where.fail("fixed.reference.kind", f"unknown kind {quote(kind)}; choose "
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
            where.fail(key, f"{quote(list(d))} is too large: at most "
                       f"{LIMITS['disturbance']:g} in magnitude")
        return d
    if kind == "initial_state":
        return _vector(where, key, value, 2 * n, "q1..qN dq1..dqN")
    if kind == "payload":
        return _number(where, key, value, nonneg=True, limit=LIMITS["payload"])
    return _number(where, key, value, positive=True, limit=LIMITS["t_final"])


def _effect_value(where, key, name, value, n):
    """One value of an effect key (manipctl.sim.effectkeys), validated.

    Kept plain (numbers, lists, strings, a table of numbers): the grid's
    canonical text; the objects are built per member by
    :meth:`GridConfig.scenario_kwargs`, so the API's rules decide.
    """
    from ..sim.effectkeys import effect_kwargs
    if name in ("seed", "quantization") and not isinstance(value, list):
        value = _number(where, key, value, integer=True)
    elif name in ("sample_time", "torque_limit", "rate_limit", "torque_lag",
                  "noise") \
            and not isinstance(value, list):
        value = _number(where, key, value, positive=name == "sample_time")
    elif isinstance(value, list):
        value = [_number(where, key, v, integer=name == "quantization")
                 for v in value]
    elif name == "friction" and isinstance(value, dict):
        value = {k: (v if isinstance(v, str) else
                     [_number(where, f"{key}.{k}", x) for x in v]
                     if isinstance(v, list) else
                     _number(where, f"{key}.{k}", v))
                 for k, v in value.items()}
    try:
        built = effect_kwargs({name: value})
        for obj in built.values():
            if hasattr(obj, "check"):   # the effects (not a sample time)
                obj.check(n)            # one value or one per joint
    except (TypeError, ValueError) as exc:
        where.fail(key, " ".join(str(exc).split()), type(exc))
    return value


def parse_config(data, *, law=None, source="grid", base=None,
                 command="sweep"):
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
    base : str, optional
        Folder against which a relative ``law = "FILE.py:NAME"`` of `data`
        is found (:func:`load_config` passes the grid file's folder;
        default the current folder).
    command : {'sweep', 'tune', 'simulate'}
        The command reading it: the keys it accepts are its rows of
        :data:`SCHEMA`; ``simulate`` reads one member (no ``[grid]``; the
        result has an empty :attr:`GridConfig.grid` and size 1).

    Returns
    -------
    GridConfig

    Raises
    ------
    ValueError, TypeError
        One line naming `source` and the key: unknown keys, wrong types or
        shapes, an empty grid or list, an unknown law or gain, a grid
        beyond the size limits.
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
    _table(where, "", data, schema_keys("", command))
    spec = law if law is not None else data.get("law", None)
    if spec is None:
        where.fail("law", "missing: name the law (law = \"inverse-dynamics\", "
                   "\"FILE.py:NAME\" or \"package.module:NAME\")")
    if law is None and not isinstance(spec, str):
        where.fail("law", f"must be a string, got {quote(spec)}", TypeError)
    if isinstance(spec, str) and len(spec) > MAX_LAW_SPEC:
        where.fail("law", f"{quote(spec)} is {len(spec)} characters long: at "
                   f"most {MAX_LAW_SPEC}")
    if isinstance(spec, str) and ".py:" in spec:
        # the file's own law is found next to the file; workers (other
        # processes, other folders) load the same file
        path, _, name = spec.rpartition(":")
        if law is None and base is not None and not os.path.isabs(path):
            path = os.path.join(base, path)
        spec = f"{os.path.abspath(path)}:{name}"
    from ..laws.fingerprint import law_fingerprint
    from ..laws.registry import get_law
    try:
        law_obj = get_law(spec)  # runs a law file: once, here
    except (TypeError, ValueError) as exc:
        where.fail("law", " ".join(str(exc).split()))
    if not isinstance(spec, str):
        try:  # a registered law travels by name
            if get_law(law_obj.name) is law_obj:
                spec = law_obj.name
        except ValueError:
            pass
    law_fp = law_fingerprint(law_obj)
    engine = data.get("engine", "auto" if command != "simulate" else "block")
    if engine not in ENGINES:
        where.fail("engine", f"must be one of {', '.join(ENGINES)}, got "
                   f"{quote(engine)}")

    fixed_in = _table(where, "fixed", data.get("fixed", {}),
                      schema_keys("fixed", command))
    links = _number(where, "fixed.links", fixed_in.get("links", 2),
                    integer=True)
    if not 1 <= links <= N_LINKS_MAX:
        where.fail("fixed.links", f"must be from 1 to {N_LINKS_MAX}, got "
                   f"{links}")
    arm_spec = fixed_in.get("arm")
    if isinstance(arm_spec, str):
        # a named arm decides the joint count
        arm_spec = _arm_spec(where, "fixed.arm", arm_spec, base)
        n_arm = _named_arm(where, "fixed.arm", arm_spec).n
        if "links" in fixed_in and n_arm != links:
            where.fail("fixed.links", f"is {links} but arm {quote(arm_spec)} "
                       f"has {n_arm} joints: give one of them")
        links = n_arm
    gain_names = tuple(law_obj.gain_names)

    if "grid" not in data and command in _SWEEPS:
        where.fail("grid", "missing: a sweep needs a [grid] table with at "
                   "least one key")
    grid_keys = gain_names + tuple(k for k in schema_keys("grid", command)
                                   if k != "<gain>")
    grid_in = _table(where, "grid", data.get("grid", {}), grid_keys)
    if "arm" in grid_in:
        # the arms decide the joint count before any vector is checked
        specs, counts = [], {}
        for v in _list(where, "grid.arm", grid_in["arm"]):
            if not isinstance(v, str):
                where.fail("grid.arm", f"a list of arm names (puma560, "
                           f"planar:3, FILE.urdf, ...), got {quote(v)}",
                           TypeError)
            spec = _arm_spec(where, "grid.arm", v, base)
            specs.append(spec)
            counts[spec] = _named_arm(where, "grid.arm", spec).n
        if len(set(counts.values())) > 1:
            where.fail("grid.arm", "the arms of one grid have one joint count "
                       "(every vector has one number a joint), got "
                       + ", ".join(f"{k[-30:]} {n}" for k, n in counts.items()))
        n_arm = next(iter(counts.values()))
        if "links" in fixed_in and n_arm != links:
            where.fail("fixed.links", f"is {links} but the grid's arms have "
                       f"{n_arm} joints: give one of them")
        links = n_arm
    if not grid_in and command in _SWEEPS:
        where.fail("grid", "the grid is empty: give at least one key (a gain "
                   f"of {law_obj.name}: {', '.join(gain_names) or 'none'}; or "
                   f"{', '.join(SCENARIO_KEYS)})")
    grid = {}
    for key, values in grid_in.items():
        values = _list(where, f"grid.{key}", values)
        if key == "arm":
            vals = tuple(specs)
        elif key in SCENARIO_KEYS:
            vals = tuple(_scenario_value(where, f"grid.{key}", v, links)
                         for v in values)
        elif key in GRID_EFFECT_KEYS and key not in gain_names:
            if any(isinstance(v, list) for v in values):
                where.fail(f"grid.{key}", "a grid value of an effect is one "
                           "number (for every joint); give per-joint values "
                           "in [fixed]", TypeError)
            vals = tuple(_effect_value(where, f"grid.{key}", key, v, links)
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
        if key in grid and key in SCENARIO_KEYS + GRID_EFFECT_KEYS + ("arm",):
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
        elif key == "arm" and isinstance(value, str):
            fixed[key] = arm_spec
        elif key in ("arm", "model"):
            fixed[key] = _check_arm(where, name, value, links)
        elif key == "reference":
            fixed[key] = _check_reference(where, value, links)
        elif key in SCENARIO_KEYS:
            fixed[key] = _scenario_value(where, name, value, links)
        elif key == "disturbance_mode":
            if value not in ("torque", "acceleration"):
                where.fail(name, "must be 'torque' or 'acceleration', got "
                           f"{quote(value)}")
            fixed[key] = value
        elif key == "max_rhs_evals":
            fixed[key] = _number(where, name, value, integer=True,
                                 positive=True)
        elif key == "output_rate":
            fixed[key] = _number(where, name, value, positive=True,
                                 limit=1e6)
        elif key in _EFFECTS:
            fixed[key] = _effect_value(where, name, key, value, links)
        else:
            fixed[key] = _number(where, name, value, positive=True)

    out_in = _table(where, "output", data.get("output", {}),
                    schema_keys("output", command))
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
    run_in = _table(where, "run", data.get("run", {}),
                    schema_keys("run", command))
    chunk = run_in.get("chunk_size")
    if chunk is not None:
        chunk = _number(where, "run.chunk_size", chunk, integer=True,
                        positive=True)
    memory = _number(where, "run.memory_mb", run_in.get("memory_mb", 256.0),
                     positive=True)

    size = math.prod(len(v) for v in grid.values())
    if size > MAX_MEMBERS:
        where.fail("grid", f"{size:,} members: at most {MAX_MEMBERS:,} "
                   "(split the sweep into several grid files)")
    _check_sizes(where, grid, fixed, rate, size, links,
                 law_obj.n_states(links))
    canon = json.dumps({
        "law": spec if isinstance(spec, str) else f"<law {law_obj.name}>",
        "engine": engine, "links": links, "fixed": fixed,
        "grid": {k: list(v) for k, v in grid.items()},
        "output": {"last": last, "trajectory_rate": rate}}, sort_keys=True)
    cfg = GridConfig(law=spec, law_name=law_obj.name, engine=engine,
                     links=links, fixed=fixed, grid=grid, last=last,
                     trajectory_rate=rate, chunk_size=chunk,
                     memory_mb=memory, source=source, text=canon,
                     law_hash=law_fp.digest,
                     law_parts=tuple(sorted(law_fp.parts.items())))
    # the law loaded here is the one every member of this process runs
    _LOADED[(spec if isinstance(spec, str) else id(spec), law_fp.digest)] = \
        law_obj
    # build the arm, model and reference once here, so their own checks
    # (lc <= l, a reference of the wrong length, ...) are one line too
    _objects(cfg)
    return cfg


def _check_sizes(where, grid, fixed, traj_rate, size, links, n_states):
    """Refuse, before anything is allocated, a grid whose arrays are too big.

    A member's output grid (``t_final * output_rate`` points, the engines'
    limit :data:`manipctl.sim.scenario.MAX_OUTPUT_POINTS`) and the Dataset
    (every member's record and kept trajectories, twice while it is
    assembled: the sweep's memory bound
    :data:`manipctl.sim.batch.MAX_SWEEP_BYTES`).
    """
    from ..sim.batch import MAX_SWEEP_BYTES
    from ..sim.scenario import MAX_OUTPUT_POINTS
    tfs = grid.get("t_final", (fixed.get("t_final", 10.0),))
    t_max = max(tfs)
    rate = fixed.get("output_rate", _OUTPUT_RATE)
    points = math.floor(t_max * rate) + 2
    if points > MAX_OUTPUT_POINTS:
        key = "grid.t_final" if "t_final" in grid else "fixed.output_rate"
        where.fail(key, f"t_final = {t_max:g} s at {rate:g} output points a "
                   f"second is {points:.3g} points a member: at most "
                   f"{MAX_OUTPUT_POINTS:,} (a shorter t_final or a lower "
                   "output_rate)")
    n_traj = 0 if traj_rate is None else math.floor(t_max * traj_rate) + 1
    # per member: 4 per-joint metrics, the controller states, the
    # divergence time, nfev, the status (16 characters), a message (64),
    # the kept q and u
    record = (4 * links + n_states + 3) * 8 + 16 * 4 + 64 * 4 \
        + 2 * links * n_traj * 8
    need = 2 * size * record
    if need > MAX_SWEEP_BYTES:
        where.fail("grid", f"{size:,} members of {record:,} bytes would take "
                   f"{need / 2**30:.3g} GiB to assemble: at most "
                   f"{MAX_SWEEP_BYTES / 2**30:g} GiB (fewer members, or a "
                   "lower output.trajectory_rate)")


def load_config(path, *, law=None, arm=None):
    """Read and validate a grid file.

    Parameters
    ----------
    path : str or os.PathLike
        The TOML file.
    law : str or ControlLaw, optional
        The law, overriding the file's ``law`` key.
    arm : str, optional
        An arm name (``sweep --arm``: ``puma560``, ``planar:3``, ...),
        overriding the file's ``fixed.arm`` (and ``fixed.links``).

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
    if arm is not None and isinstance(data.get("fixed", {}), dict):
        fixed = {k: v for k, v in data.get("fixed", {}).items()
                 if k not in ("arm", "links")}
        data = {**data, "fixed": {**fixed, "arm": arm}}
    return parse_config(data, law=law, source=name,
                        base=os.path.dirname(os.path.abspath(os.fspath(path))))


#: Where each option of the flat ``simulate``/``reproduce`` dialect lives in
#: the schema (option dest -> ``table.key``); the rest are ``fixed.key``.
FLAT_KEYS = {"controller": "law", "engine": "engine", "csv": "output.csv",
             "plot": "output.plot", "save": "output.save",
             "out": "output.out", "pdf": "output.pdf", "jobs": "run.jobs",
             "quick": "run.quick"}


def is_schema(data, command):
    """Whether a TOML document is written in the schema (not the flat dialect).

    Parameters
    ----------
    data : dict
    command : str

    Returns
    -------
    bool
        True when every top-level key is a key or table of the schema (an
        empty file too), or when any is one the flat dialect never has
        (``law`` or a table of any command's schema): such a file is the
        schema's with a key `command` does not take, refused by
        :func:`read_settings` naming it (read as the flat dialect, ``[run]``
        in a simulate file was reported as "unknown key 'law'").
    """
    keys = set(data)
    only_schema = {"law", "grid"} | {t for (t, _k) in SCHEMA if t}
    return keys <= set(schema_keys("", command)) | {"grid"} \
        or bool(keys & only_schema)


def read_settings(data, command, *, source, base=None, law=None):
    """The settings of a one-run command from a document of the schema.

    The document is checked against `command`'s rows of :data:`SCHEMA`
    (an unknown table or key is one line naming the allowed ones); for
    ``simulate`` every value is validated by :func:`parse_config` (the
    sweep's own rules, for one member).

    Parameters
    ----------
    data : dict
        The parsed TOML document.
    command : {'simulate', 'reproduce'}
    source : str
        Name in messages.
    base : str, optional
        Folder of the file (relative law and URDF files are found there).
    law : str, optional
        The law the command line names, standing in for a missing ``law``
        key when the gains are checked.

    Returns
    -------
    settings : dict
        Option name (``law``, ``gains``, ``t_final``, ``csv``, ...) -> the
        file's value (TOML types).
    extra : dict
        Arguments of :func:`manipctl.simulate` that no option sets
        (``model``, ``disturbance_mode``, ``max_rhs_evals``,
        ``state_bound``), validated.

    Raises
    ------
    ValueError, TypeError
        One line naming `source` and the key.
    """
    where = _Where(source)
    top = schema_keys("", command)
    _table(where, "", data, top)
    for table in top:
        if table in ("fixed", "output", "run", "grid", "tune"):
            _table(where, table, data.get(table, {}),
                   schema_keys(table, command))
    settings = {}
    extra = {}
    if command == "simulate":
        doc = {k: v for k, v in data.items() if k in ("law", "engine",
                                                      "fixed")}
        if "law" not in doc:
            doc["law"] = law or "inverse-dynamics"
        engine = doc.get("engine", "block")
        # simulate's engines (``auto`` too, as ``--engine auto``): the
        # check said "block or fast" after simulate had learnt ``auto``
        from ..sim.engine import ENGINES as _RUN_ENGINES
        if engine not in _RUN_ENGINES:
            where.fail("engine", f"must be one of {', '.join(_RUN_ENGINES)} "
                       f"for one run, got {quote(engine)}")
        cfg = parse_config(doc, source=source, base=base, command=command)
        if "law" in data:
            settings["law"] = cfg.law
        if "model" in cfg.fixed:
            extra["model"] = _objects(cfg)[1]
        for key in ("disturbance_mode", "max_rhs_evals", "state_bound"):
            if key in cfg.fixed:
                extra[key] = cfg.fixed[key]
        fixed = data.get("fixed", {})
        for key, value in fixed.items():
            if key not in extra:
                # a named arm as parse_config found it (a URDF next to
                # the file); the rest as written
                settings[key] = cfg.fixed[key] \
                    if key == "arm" and isinstance(value, str) else value
    else:
        spec = data.get("law")
        if spec is not None:
            specs = spec if isinstance(spec, list) else [spec]
            if not specs or not all(isinstance(s, str) for s in specs):
                where.fail("law", "must be a law or a list of laws (strings), "
                           f"got {quote(spec)}", TypeError)
            settings["law"] = specs
        for key, value in data.get("fixed", {}).items():
            settings[key] = value
    if "engine" in data:
        settings["engine"] = data["engine"]
    for table in ("output", "run"):
        for key, value in data.get(table, {}).items():
            settings[key] = value
    return settings, extra

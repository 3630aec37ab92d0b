"""Run options shared by ``simulate``, ``compare``, ``reproduce`` and ``region``.

``--engine``, ``--links``, ``--rtol``, ``--atol``, ``--output-rate``,
``--reference``, ``--arm`` and ``--config FILE.toml``.  Parsing here is
light (no numpy, control or matplotlib), so ``--help`` stays instant; the
objects (arms, references) are built only when a command runs.

Every parser raises :class:`ValueError` with one sentence (the command line
prints it on one line, exit status 2).
"""

from __future__ import annotations


from .args import parse_float, parse_int

__all__ = ["engine_kwargs", "add_engine_argument", "add_run_arguments", "apply_config",
           "parse_vector", "parse_reference", "parse_arm", "resolve_arm",
           "is_named_arm",
           "output_rate", "CONFIG_KEYS",
           "csv_with_provenance", "N_LINKS_MAX"]

#: Largest ``--links`` accepted (the symbolic derivation's limit).
N_LINKS_MAX = 8

#: Reference kinds of ``--reference`` and their parameters (vectors are
#: ``v1/v2/...``, one number a joint or one number for every joint).
_REFERENCE_SCALARS = {"duration", "t0"}

#: Physical parameters of ``--arm``: per link (``m1``, ``l2``, ...) or for
#: every link (``m``, ``l``, ``lc``, ``I``), and gravity ``g``.


def add_engine_argument(parser, default="block", auto=False):
    """Add ``--engine {block,fast}`` (and ``auto`` if the command takes it).

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    default : str or None
        The default engine (None: decided by the command).
    auto : bool
        Offer ``auto`` (:func:`manipctl.sim.engine.choose_engine`).

    Returns
    -------
    argparse.Action
    """
    text = ("block: the python-control block diagram; fast: the "
            "numba-compiled engine (same numbers to 1e-8; compiled once per "
            "installation, or ahead of time by 'make setup')")
    if auto:
        text += ("; auto: fast when its code is compiled already or the run "
                 "outweighs the compile, else block (the choice and why on "
                 "stderr)")
    if default is not None:
        text += f" (default {default})"
    choices = ("block", "fast", "auto") if auto else ("block", "fast")
    return parser.add_argument("--engine", choices=choices,
                               default=default, help=text)


def add_run_arguments(parser, *, links=True, output=True):
    """Add the solver, reference, arm and config options (defaults None).

    Every default is None so that :func:`apply_config` can tell an option
    given on the command line (it wins) from one to take from the file.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The sub-command's parser.
    links : bool
        Add ``--links N``.
    output : bool
        Add ``--output-rate``.

    Returns
    -------
    None
    """
    if links:
        parser.add_argument(
            "--links", metavar="N", default=None,
            help="number of links of the planar arm (default 2, the "
                 f"paper's; up to {N_LINKS_MAX}); vectors then take N "
                 "numbers, the initial state 2N")
    parser.add_argument("--rtol", metavar="R", default=None,
                        help="relative solver tolerance (default 1e-8)")
    parser.add_argument("--atol", metavar="A", default=None,
                        help="absolute solver tolerance (default 1e-10)")
    if output:
        parser.add_argument(
            "--output-rate", metavar="HZ", default=None,
            help="rows per simulated second in the CSV and the plots "
                 "(default 100; for a sampled law its sample rate, "
                 "1/--sample-time, so every switch is visible)")
    parser.add_argument(
        "--reference", metavar="KIND[:k=v,...]", default=None,
        help="reference trajectory: 'paper' (eq. 22, default), "
             "'setpoint:target=0.5/0.2', 'sinusoid:amplitude=0.5/0.5,"
             "omega=1,phase=0/1.5708,offset=0', 'quintic:start=0/0,"
             "end=1.5708/0,duration=2,t0=0'; per-joint values separated "
             "by '/', one value for every joint")
    add_arm_argument(parser)
    parser.add_argument(
        "--config", metavar="FILE.toml", default=None,
        help="read the run from a TOML file of the one schema: law, "
             "engine, a [fixed] table (gains, t_final, disturbance, "
             "initial_state, ...) and [output] (csv, plot, save); see "
             "'Run options, config files' in docs/cli.md; an option on the "
             "command line overrides the file")


def add_arm_argument(parser):
    """Add ``--arm NAME|k=v[,k=v...]`` (the true arm).

    Parameters
    ----------
    parser : argparse.ArgumentParser

    Returns
    -------
    argparse.Action
    """
    return parser.add_argument(
        "--arm", metavar="NAME|k=v,...", default=None,
        help="the true arm: puma560, panda, ur5 ('manipctl arms'), "
             "planar:N or FILE.urdf; or physical parameters of the planar "
             "arm: m, l, lc, I (every link) or m1, l2, lc1, I2, ... (one "
             "link), and g, e.g. 'm2=1.5,g=0' (default Table I)")


def engine_kwargs(engine, *functions):
    """``{'engine': engine}`` if every function takes ``engine``, else {}.

    ``compare`` passes its ``--engine`` to the analysis checks that accept
    one; when a check does not (yet) and ``fast`` was asked, it says so on
    stderr and the checks run on the block engine.

    Parameters
    ----------
    engine : str
        ``'block'`` or ``'fast'``.
    *functions : callable
        The functions that would receive it.

    Returns
    -------
    dict
    """
    import inspect
    import sys
    if engine == "block":
        return {}
    if all("engine" in inspect.signature(f).parameters for f in functions):
        return {"engine": engine}
    print("manipctl: warning: these checks run on the block engine only "
          "(--engine fast ignored)", file=sys.stderr)
    return {}


# -- config files -------------------------------------------------------------

#: Keys a config file may hold, per command (option dest names).
CONFIG_KEYS = {
    "simulate": ("controller", "gains", "engine", "links", "disturbance",
                 "t_final", "initial_state", "payload", "sample_time",
                 "rtol", "atol", "output_rate", "reference", "arm", "csv",
                 "plot", "save",
                 # the effects (manipctl.sim.effectkeys), as the options take them
                 "delay", "torque_limit", "friction", "anti_windup", "noise",
                 "seed", "quantization", "velocity"),
    "reproduce": ("controller", "engine", "links", "disturbance", "payload",
                  "out", "quick", "pdf", "jobs", "rtol", "atol", "reference",
                  "arm"),
    "compare": ("controller", "gains", "engine", "links", "disturbance",
                "t_final", "payload", "sample_time", "rtol", "atol",
                "reference", "arm"),
    "region": ("controller", "gains", "engine", "x", "y", "steps",
               "t_final", "disturbance", "out", "csv"),
}

#: Keys of :data:`CONFIG_KEYS` that are flags (``store_true`` options): a
#: config file gives them ``true`` or ``false``.
FLAG_KEYS = frozenset({"quick", "pdf", "delay"})


def _config_text(key, value):
    """A TOML value as the text (or list of texts) the option parsers read."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return value
    if isinstance(value, list):
        if not all(isinstance(v, (int, float, str)) and not isinstance(v, bool)
                   for v in value):
            raise ValueError(f"config key {key!r}: a list must hold numbers "
                             f"or strings, got {value!r}")
        return [repr(v) if not isinstance(v, str) else v for v in value]
    if isinstance(value, dict):
        # gains = {kd = 2}, arm = {m2 = 1.5}, reference = {kind = ..., ...}
        if key == "arm":   # a list a key is one number a link: m = [1, 2]
            return ",".join(
                ",".join(f"{k}{i + 1}={x}" for i, x in enumerate(v))
                if isinstance(v, list) else f"{k}={v}"
                for k, v in value.items())
        if key == "reference":
            kind = value.get("kind", "paper")
            rest = [f"{k}={'/'.join(map(str, v)) if isinstance(v, list) else v}"
                    for k, v in value.items() if k != "kind"]
            return f"{kind}:{','.join(rest)}" if rest else str(kind)
        return ",".join(f"{k}={v}" for k, v in value.items())
    raise ValueError(f"config key {key!r}: unsupported value {value!r}")


def apply_config(args, command, defaults):
    """Fill `args` from ``--config`` (if given), then from `defaults`.

    An option given on the command line (not None) is kept; a key of the
    file fills an option left out; `defaults` fill the rest.  The file is
    read in the one schema of every command (``law``, ``[fixed]``,
    ``[output]``, ``[run]``: :data:`manipctl.grid.config.SCHEMA`, read and
    checked by :func:`manipctl.grid.config.read_settings`); the old flat
    dialect (``controller = ...``, ``t-final = ...``) still works for one
    release and warns, naming the new spelling of each key.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments (options left out are None).  Settings of the
        file that no option sets go to ``args.config_extra`` (keyword
        arguments of :func:`manipctl.simulate`).
    command : str
        The sub-command (``simulate`` or ``reproduce``).
    defaults : dict
        Option dest -> default value (as the option's text).

    Returns
    -------
    argparse.Namespace
        `args`, filled in place.

    Raises
    ------
    ValueError
        For a file that cannot be read, is not valid TOML, or holds an
        unknown key (one line naming the file and the key).
    """
    import os
    args.config_extra = {}
    path = getattr(args, "config", None)
    if path:
        from .._toml import read_file
        from ..grid.config import is_schema, read_settings
        data = read_file(path, f"--config {path}")
        if is_schema(data, command):
            settings, args.config_extra = read_settings(
                data, command, source=f"--config {path}",
                base=os.path.dirname(os.path.abspath(os.fspath(path))),
                law=getattr(args, "law", None))
        else:
            settings = _flat_settings(data, path, command)
        for key, value in settings.items():
            current = getattr(args, key, None)
            if key in FLAG_KEYS and not isinstance(value, bool):
                raise ValueError(
                    f"--config {path}: key {key!r} is a flag of {command}: "
                    f"true or false, got {value!r}")
            if current in (None, False):
                value = _config_text(key, value)
                if key == "law" and getattr(args, "_many_controller",
                                            False):
                    value = value if isinstance(value, list) else [value]
                setattr(args, key, value)
    for key, value in defaults.items():
        if getattr(args, key, None) is None:
            setattr(args, key, value)
    return args


def _flat_settings(data, path, command):
    """The settings of a file in the old flat dialect, with one warning
    naming the schema's spelling of each of its keys."""
    from ..grid.config import FLAT_KEYS
    from ..vocabulary import deprecated
    allowed = CONFIG_KEYS[command]
    settings, moved = {}, []
    for raw, value in data.items():
        key = raw.replace("-", "_")
        if key not in allowed:
            raise ValueError(
                f"--config {path}: unknown key {raw!r} for {command}; "
                f"allowed: law, engine, [fixed], [output], [run] (see "
                f"docs/cli.md), or in the old flat dialect "
                f"{', '.join(k.replace('_', '-') for k in allowed)}")
        new = FLAT_KEYS.get(key, f"fixed.{key}")
        moved.append(f"{raw} -> {new}")
        settings["law" if key == "controller" else key] = value
    if moved:
        shown = "; ".join(moved[:6]) + ("; ..." if len(moved) > 6 else "")
        deprecated(f"--config {path}: the flat {command} dialect",
                   f"the schema of docs/cli.md ({shown})", stacklevel=4)
    return settings


# -- vectors, references, arms ------------------------------------------------

def parse_vector(values, n, name):
    """Numbers for `n` joints (or `n` entries) from a list of texts.

    Parameters
    ----------
    values : list of str or str
        The option's values (a single text may hold ``v1,v2`` or
        ``v1/v2``).
    n : int
        How many numbers are needed.
    name : str
        The option, for the message (``"--disturbance"``).

    Returns
    -------
    list of float

    Raises
    ------
    ValueError
        If the count is not `n` or a value is not a number.
    """
    if isinstance(values, str):
        values = [values]
    parts = []
    for v in values:
        parts.extend(p for p in str(v).replace("/", ",").split(",")
                     if p.strip() != "" or len(values) == 1)
    if len(parts) != n:
        raise ValueError(f"{name} takes {n} number{'s' if n != 1 else ''} "
                         f"for this arm, got {len(parts)}: "
                         f"{' '.join(map(str, values))!r}")
    return [parse_float(p, name) for p in parts]


def _pairs(text, option):
    out = {}
    for item in str(text).split(","):
        item = item.strip()
        if not item:
            raise ValueError(f"{option} has an empty entry in {text!r}; use "
                             "k=v[,k=v...]")
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"{option} entry {item!r} is not of the form "
                             "name=value")
        if key in out:
            raise ValueError(f"{option}: {key!r} given twice")
        out[key] = value.strip()
    return out


def parse_reference(text, n):
    """Check a ``--reference`` text; return ``(kind, params)`` for `n` joints.

    Parameters
    ----------
    text : str or None
        ``paper`` (default), ``setpoint:target=...``, ``sinusoid:...`` or
        ``quintic:...``.
    n : int
        Number of joints.

    Returns
    -------
    (str, dict)
        The kind and its parameters as floats (vectors as lists of `n`).

    Raises
    ------
    ValueError
        For an unknown kind or parameter, or a vector of the wrong length.
    """
    if text is None:
        return "paper", {}
    kind, _, rest = str(text).strip().partition(":")
    kind = kind.strip().lower().replace("-", "").replace("_", "")
    kind = {"set point": "setpoint", "setpoint": "setpoint",
            "sin": "sinusoid", "sine": "sinusoid"}.get(kind, kind)
    from ..model.spec import REFERENCE_KINDS  # the model layer's table
    if kind not in REFERENCE_KINDS:
        raise ValueError(f"--reference: unknown kind {text.split(':')[0]!r}; "
                         f"choose from {', '.join(REFERENCE_KINDS)}")
    params = {}
    if rest.strip():
        allowed = REFERENCE_KINDS[kind]
        if kind == "setpoint" and "=" not in rest:
            rest = f"target={rest}"
        for key, value in _pairs(rest, "--reference").items():
            if key not in allowed:
                raise ValueError(
                    f"--reference {kind}: unknown parameter {key!r}; allowed: "
                    f"{', '.join(allowed) or 'none'}")
            if key in _REFERENCE_SCALARS:
                params[key] = parse_float(value, f"--reference {key}")
                continue
            parts = value.split("/")
            if len(parts) == 1:
                parts = parts * n
            params[key] = parse_vector(parts, n, f"--reference {key}")
    return kind, params


def parse_arm(text, n):
    """Check an ``--arm`` text for an `n`-link arm.

    Parameters
    ----------
    text : str or None
        ``k=v[,k=v...]`` with keys ``m``, ``l``, ``lc``, ``I`` (every link),
        ``m1``, ``l2``, ... (one link) and ``g``.
    n : int
        Number of links.

    Returns
    -------
    dict
        ``masses``, ``lengths``, ``com``, ``inertias`` (lists of `n`, or
        absent) and ``gravity``.

    Raises
    ------
    ValueError
        For an unknown key, a link index out of range or a bad number.
    """
    if not text:
        return {}
    from ..model.spec import ARM_KEYS, LINK_DEFAULTS as defaults
    vectors, out = {}, {}
    for key, value in _pairs(text, "--arm").items():
        number = parse_float(value, f"--arm {key}")
        if key == "g":
            out["gravity"] = number
            continue
        base = key.rstrip("0123456789")
        index = key[len(base):]
        if base not in defaults:
            raise ValueError(
                f"--arm: unknown parameter {key!r}; allowed: m, l, lc, I "
                f"(every link) or m1..m{n}, l1..l{n}, lc1..lc{n}, I1..I{n}, "
                "and g")
        vec = vectors.setdefault(base, [None] * n)
        if index:
            if len(index) > 6 or not 1 <= int(index) <= n:
                raise ValueError(f"--arm {key}: this arm has links 1 to {n}")
            i = int(index)
            vec[i - 1] = number
        else:
            vec[:] = [number if v is None else v for v in vec]
    names = {short: name for name, short in ARM_KEYS.items()}
    for base, vec in vectors.items():
        out[names[base]] = [defaults[base] if v is None else v for v in vec]
    return out


def is_named_arm(text):
    """Whether an ``--arm`` text names an arm (``panda``, ``planar:3``,
    ``FILE.urdf``) rather than listing planar parameters (``m2=1.5``).

    Parameters
    ----------
    text : str or None

    Returns
    -------
    bool
    """
    return isinstance(text, str) and "=" not in text and bool(text.strip())


def resolve_arm(arm_text, links_text):
    """The true arm and its joint count from ``--arm`` and ``--links``.

    Parameters
    ----------
    arm_text : str or None
        A name (:func:`manipctl.arm`: ``puma560``, ``panda``, ``ur5``,
        ``planar:N``, ``FILE.urdf``) or planar parameters ``k=v[,k=v...]``
        (:func:`parse_arm`).
    links_text : str or None
        ``--links``.

    Returns
    -------
    arm : arm model or None
        None for the paper's 2-link arm (Table I).
    n : int
        Number of joints.

    Raises
    ------
    ValueError
        For an arm :func:`manipctl.arm` refuses, bad parameters, or a
        ``--links`` that is not the named arm's joint count (one line).
    """
    if is_named_arm(arm_text):
        from ..model.robots import arm as make_arm
        try:
            arm = make_arm(arm_text)
        except TypeError as exc:
            raise ValueError(f"--arm: {exc}") from None
        except ValueError as exc:
            raise ValueError(f"--arm: {' '.join(str(exc).split())}") from None
        if links_text is not None and parse_links(links_text) != arm.n:
            raise ValueError(f"--links {links_text} but --arm "
                             f"{arm_text[:40]!r} has {arm.n} joints: give "
                             "one of them")
        return arm, arm.n
    n = parse_links(links_text)
    from ..model.spec import build_arm
    arm = build_arm(parse_arm(arm_text, n), n)
    if arm is None and n != 2:
        from ..model.planar import planar_arm
        arm = planar_arm(n)
    return arm, n


def output_rate(text, law, gains, sample_time):
    """Rows per simulated second: `text`, or the law's own default.

    Parameters
    ----------
    text : str or None
        ``--output-rate``.
    law : ControlLaw
        The law.
    gains : dict
        Its validated gains.
    sample_time : float
        The sample period of a sampled law.

    Returns
    -------
    float
        100 for a continuous law, ``1 / sample_time`` for a sampled one,
        unless `text` says otherwise (checked by
        :func:`~manipctl.sim.scenario.output_times`, which the caller builds
        the grid with).
    """
    if text is None:
        return 1.0 / sample_time if law.is_sampled(gains) else 100.0
    # the number only: its rules (positive, a bounded number of rows) are
    # those of the output grid, manipctl.sim.scenario.output_times
    return parse_float(text, "--output-rate")


def parse_links(text):
    """``--links`` as an integer from 1 to :data:`N_LINKS_MAX`.

    Parameters
    ----------
    text : str or None
        The option's text (None: 2).

    Returns
    -------
    int
    """
    if text is None:
        return 2
    return parse_int(text, "--links", minimum=1, maximum=N_LINKS_MAX)


# -- provenance in CSV files ----------------------------------------------------

def csv_with_provenance(write, path, record=None, command=None):
    """Write a CSV through `write(path)`, with ``#`` provenance lines first.

    Atomic (:func:`manipctl._io.atomic_path`): the body and the provenance
    lines go to a temporary file in the same folder, renamed onto `path`
    when complete.

    Parameters
    ----------
    write : callable
        ``write(path)`` writes the CSV body (header row and data).
    path : str
        Destination.
    record : dict, optional
        The run's scenario record (``SimulationResult.record``).
    command : list of str, optional
        The command line (default ``sys.argv``).

    Returns
    -------
    None
    """
    import json

    from ..provenance import provenance
    prov = provenance(command)
    lines = [f"# manipctl {prov['manipctl']} (python {prov['python']}; "
             + ", ".join(f"{k} {v}" for k, v in prov["packages"].items()
                         if v) + ")",
             "# commit: " + (prov["commit"] or "unknown (not a git "
                             "checkout)"),
             f"# command: {json.dumps(prov['command'])}"]
    if record:
        scenario = record.get("scenario", record)
        lines.append(f"# scenario: {json.dumps(scenario, sort_keys=True)}")
    from .._io import atomic_path
    with atomic_path(path, suffix=".csv") as tmp:
        write(tmp)
        with open(tmp, encoding="utf-8") as fh:
            body = fh.read()
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write("\n".join(lines) + "\n" + body)

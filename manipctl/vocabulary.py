"""The package's vocabulary: one name for each signal, state, result field,
CSV column, Dataset variable, command-line option and config key.

:data:`VOCABULARY` is the one source: the docs page
``docs/guide/vocabulary.md`` is generated from it (``python -m
manipctl.vocabulary``) and a test checks that the command-line help, the CSV
header, the sweep's Dataset and the result fields use only its names.

Vector signals follow one rule, not two names: element ``i`` of a signal
``x`` is ``x[i]`` (0-based) in a block diagram's signal names --
python-control's convention, ``arm.q[0]`` -- and ``x{i+1}`` (1-based, the
paper's q1, q2) in flat tables: CSV columns, Dataset coordinates, printed
summaries.  So the reference ``qd`` is ``qd[0]`` in the diagram and ``qd1``
in the CSV.

Old spellings of options and config keys keep working for one release
and warn with
:class:`ManipctlDeprecationWarning`, naming the new spelling
(:func:`deprecated`).
"""

from __future__ import annotations

import re

# the warning lives with the package's other warnings (a shared module that
# every layer may import); the table re-exports it
from .errors import ManipctlDeprecationWarning, deprecated

__all__ = ["VOCABULARY", "ManipctlDeprecationWarning", "deprecated",
           "names", "old_spellings", "markdown", "flat_name_pattern"]


#: kind -> what the kind covers (the table's sections, in order).
KINDS = {
    "signal": "signals of the block diagram and of a result (vectors, one "
              "entry a joint)",
    "state": "states of the arm and of a law",
    "result": "fields of SimulationResult and SweepResult",
    "csv": "columns of 'simulate --csv'",
    "dataset": "variables and coordinates of a sweep's Dataset",
    "option": "command-line options of simulate, sweep, reproduce",
    "config": "keys of a TOML file (the schema: manipctl.grid.config.SCHEMA)",
}

#: name -> (kind, meaning, old spellings).  A name ending in ``{i}`` is a
#: flat (1-based) column of a vector, ``[i]`` a diagram signal (0-based).
VOCABULARY = {
    # signals
    "q": ("signal", "joint positions of the true arm (rad or m)", ()),
    "dq": ("signal", "joint velocities (rad/s)", ()),
    "qd": ("signal", "reference joint positions", ()),
    "dqd": ("signal", "reference joint velocities", ()),
    "ddqd": ("signal", "reference joint accelerations", ()),
    "tau": ("signal", "the torque the law commands, before the actuator "
            "(a law's output tau[i])", ()),
    "u": ("signal", "the joint torque applied to the arm, after the "
          "actuator (saturation, rate limit, lag); u = tau without them",
          ()),
    "d": ("signal", "the disturbance torque (N m)", ()),
    "delta": ("signal", "the disturbance as an acceleration, D^-1 d "
              "(rad/s^2; disturbance_mode = 'acceleration')", ()),
    "e": ("signal", "the tracking error q - qd (SimulationResult.error)",
          ()),
    # states
    "z": ("state", "integral of the error of law (a) (z[i] in the "
          "diagram, z{i} in tables)", ()),
    "dhat": ("state", "disturbance estimate of law (b) and the adaptive "
             "laws", ()),
    # result fields (SimulationResult; SweepResult the same per run)
    "t": ("result", "time (s)", ()),
    "law_name": ("result", "the law's name on a result (SimulationResult, "
                 "SweepResult; a SweepResult's law is the law object)",
                 ("controller",)),
    "controller_states": ("result", "the law's states over time (z, dhat, "
                          "...)", ()),
    "controller_state_names": ("result", "their flat names (z1, z2, ...)",
                               ()),
    "gains": ("result", "the complete gain set", ()),
    "disturbance": ("result", "the constant disturbance, one a joint", ()),
    "payload": ("result", "tip payload on the true arm (kg)", ()),
    "response": ("result", "the run as python-control's TimeResponseData",
                 ()),
    "diverged": ("result", "whether the state bound was hit", ()),
    "diverged_time": ("result", "when it was hit (s)", ()),
    "nfev": ("result", "right-hand-side evaluations", ()),
    "engine": ("result", "the engine that ran it (block or fast)", ()),
    "engine_reason": ("result", "why that engine ran it (the choice of "
                      "engine auto, or a fallback to the block engine)", ()),
    "message": ("result", "the solver's message or why the run diverged",
                ()),
    "scenario": ("result", "the validated run (Scenario)", ()),
    "status": ("result", "ok, diverged, work-bound, solver-failure, failed",
               ()),
    "x": ("result", "SweepResult: the closed loop's states over time, "
          "(runs, states, time); its first axis counts runs", ()),
    "x_event": ("result", "SweepResult: the states at the end or at "
                "divergence", ()),
    "u_event": ("result", "SweepResult: u there", ()),
    "elapsed": ("result", "SweepResult: wall time spent (s)", ()),
    # CSV columns (t, then the vectors above, then the law's states)
    "q{i}": ("csv", "q of joint i (python-control's response labels the "
             "interconnect's state arm_q1)", ()),
    "dq{i}": ("csv", "dq of joint i", ()),
    "qd{i}": ("csv", "qd of joint i", ("q{i}_des",)),
    "dqd{i}": ("csv", "dqd of joint i (new: the CSV had none)", ()),
    "u{i}": ("csv", "u of joint i", ()),
    "z{i}": ("csv", "z of joint i (law (a); the response's state "
             "controller_z[0])", ()),
    "dhat{i}": ("csv", "dhat of joint i (law (b); the response's state "
                "controller_dhat[0])", ()),
    # Dataset
    "law": ("dataset", "the law (a Dataset attribute; also the option "
            "--law, the config key law, the column law of reproduce's "
            "tables and the key law of every JSON output and run record)",
            ("controller",)),
    "joint": ("dataset", "coordinate: joint number 1..N", ()),
    "time": ("dataset", "coordinate of kept trajectories (s)", ()),
    "state": ("dataset", "coordinate of an initial state: q1..qN, "
              "dq1..dqN", ()),
    "controller_state": ("dataset", "coordinate: the law's state names",
                         ()),
    "max_abs_error_last": ("dataset", "max |e| over the last seconds "
                           "(rad)", ()),
    "rms_error": ("dataset", "RMS of e (rad)", ()),
    "peak_abs_u": ("dataset", "max |u| (N m)", ()),
    "final_error": ("dataset", "e at the end (rad)", ()),
    "final_controller_state": ("dataset", "the law's states at the end",
                               ()),
    "traj_q": ("dataset", "kept downsampled q", ()),
    "traj_u": ("dataset", "kept downsampled u", ()),
    "disturbance_value": ("dataset", "coordinate: the disturbance vectors",
                          ()),
    "disturbance_norm": ("dataset", "coordinate: their norms", ()),
    "initial_state_value": ("dataset", "coordinate: the initial states",
                            ()),
    # command-line options (the values: --help)
    "--law": ("option", "the control law", ("--controller",)),
    "--gains": ("option", "the law's gains, k=v[,k=v...]", ()),
    "--arm": ("option", "the true arm: puma560, panda, ur5, planar:N, "
              "FILE.urdf, or k=v planar parameters", ()),
    "--links": ("option", "joints of the planar arm", ()),
    "--t-final": ("option", "simulated time (s); config t_final", ()),
    "--initial-state": ("option", "q1..qN dq1..dqN; config initial_state",
                        ()),
    "--config": ("option", "a TOML file of the schema", ()),
    "--delay": ("option", "one-sample computation delay", ()),
    "--torque-limit": ("option", "actuator torque limit (u is the torque "
                       "after it)", ()),
    "--friction": ("option", "joint friction of the true arm", ()),
    "--anti-windup": ("option", "anti-windup of the law's integral states",
                      ()),
}

#: Config keys are the rows of the schema (manipctl.grid.config.SCHEMA),
#: named ``table.key`` here (``fixed.t_final``); filled in by
#: :func:`_config_rows` so that the schema stays the one source.
_OLD_CONFIG = {"law": ("controller",), "fixed.t_final": ("t-final",),
               "fixed.initial_state": ("initial-state",),
               "fixed.sample_time": ("sample-time",),
               "fixed.output_rate": ("output-rate",)}


def _config_rows():
    from .grid.config import SCHEMA
    rows = {}
    for (table, key), (commands, meaning) in SCHEMA.items():
        name = f"{table}.{key}" if table else key
        rows[f"config:{name}"] = ("config",
                                  f"{meaning} ({', '.join(commands)})",
                                  _OLD_CONFIG.get(name, ()))
    return rows


def names(kind=None):
    """The names of `kind` (or every name), as a set.

    Parameters
    ----------
    kind : str, optional
        A key of :data:`KINDS`.

    Returns
    -------
    set of str
        Config keys as ``table.key`` (top-level keys bare).
    """
    table = dict(VOCABULARY)
    out = {n for n, row in table.items() if kind in (None, row[0])}
    if kind in (None, "config"):
        out |= {n.partition(":")[2] for n in _config_rows()}
    if kind is None:   # a schema key is also its bare name (t_final)
        out |= {n.rpartition(".")[2] for n in _config_rows()}
    return out


def old_spellings():
    """Old spelling -> its name (dict), for every row."""
    out = {}
    for name, (_, _, old) in {**VOCABULARY, **_config_rows()}.items():
        for o in old:
            out[o] = name.removeprefix("config:")
    return out


def flat_name_pattern(kind="csv"):
    """A regex matching the flat names of `kind` (``q{i}`` is ``q\\d+``).

    Parameters
    ----------
    kind : str

    Returns
    -------
    re.Pattern
    """
    alts = [re.escape(n).replace(re.escape("{i}"), r"[1-9]\d*")
            for n in names(kind)]
    return re.compile("(?:" + "|".join(sorted(alts)) + ")")


def markdown():
    """The vocabulary table as Markdown (the body of docs/guide/vocabulary.md).

    Returns
    -------
    str
    """
    rows = {**VOCABULARY, **_config_rows()}
    out = []
    for kind, what in KINDS.items():
        out += [f"## {kind}: {what}", "",
                "| name | meaning | old spelling |",
                "|---|---|---|"]
        for name, (k, meaning, old) in rows.items():
            if k != kind:
                continue
            shown = name.removeprefix("config:")
            olds = ", ".join(f"`{o}`" for o in old) or ""
            out.append(f"| `{shown}` | {meaning.replace('|', '&#124;')} | "
                       f"{olds} |")
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    print(markdown())

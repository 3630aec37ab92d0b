"""The effects as plain keys: one table for config files, sweep grids and the CLI.

A config file (``simulate --config``), a sweep's ``[fixed]`` table and its
``[grid]`` name the effects of issue 25 by the same keys, with plain TOML
values; :func:`effect_kwargs` turns them into the keyword arguments of
:func:`~manipctl.simulate` (the :class:`~manipctl.Actuator`,
:class:`~manipctl.Friction`, :class:`~manipctl.AntiWindup` and
:class:`~manipctl.Sensors` objects), so every face accepts, and refuses,
exactly what the API does.
"""

from __future__ import annotations

from .._validate import quote

__all__ = ["EFFECT_KEYS", "GRID_EFFECT_KEYS", "effect_kwargs"]

#: Effect keys of a config file and a sweep's ``[fixed]`` table, with what
#: each takes (``sample_time`` is a run setting every table already has).
EFFECT_KEYS = {
    "delay": "true or false: a one-sample computation delay (needs a sample "
             "time)",
    "torque_limit": "N m, one number or one per joint",
    "rate_limit": "N m/s, the actuator's torque slew limit, one number or "
                  "one per joint",
    "torque_lag": "s, the time constant of a first-order torque "
                  "(current-loop) lag",
    "anti_windup": "'back-calculation' or 'conditional' (needs torque_limit)",
    "friction": "a table of viscous, coulomb, width, stribeck, "
                "stribeck_velocity",
    "noise": "std of the encoder noise in rad, one number or one per joint",
    "seed": "seed of the noise (whole number >= 0)",
    "quantization": "encoder counts per revolution, one or one per joint",
    "velocity": "'measured', 'estimated' or 'estimated:TAU' (TAU in s)",
}

#: Effect keys a ``[grid]`` may span (numbers: each value a coordinate of
#: the results), besides ``sample_time``.
GRID_EFFECT_KEYS = ("sample_time", "torque_limit", "rate_limit",
                    "torque_lag", "noise", "seed", "quantization")

_SENSOR_KEYS = ("noise", "seed", "quantization", "velocity")

#: The keys that build the one :class:`~manipctl.Actuator` (its fields).
_ACTUATOR_KEYS = ("torque_limit", "rate_limit", "torque_lag")


def _plain(value):
    """A list as a tuple: the effect objects are frozen (hashable) data."""
    return tuple(value) if isinstance(value, list) else value


def effect_kwargs(values):
    """The :func:`~manipctl.simulate` keywords of plain effect values.

    Parameters
    ----------
    values : dict
        Keys of :data:`EFFECT_KEYS` (and ``sample_time``, passed through)
        with plain values: numbers, lists of numbers, strings, a table for
        ``friction``, a bool for ``delay``.

    Returns
    -------
    dict
        ``delay``, ``actuator``, ``friction``, ``anti_windup``,
        ``sensors``, ``sample_time`` -- only those given.

    Raises
    ------
    ValueError, TypeError
        The API's own message for a bad value; an unknown key or a
        ``friction`` key that is not a field is named with what is allowed.
    """
    from .effects import Actuator, AntiWindup, Friction
    from .sensors import Sensors, parse_velocity
    unknown = set(values) - set(EFFECT_KEYS) - {"sample_time"}
    if unknown:
        raise ValueError(f"unknown effect key {quote(sorted(unknown)[0])}; "
                         f"allowed: {', '.join(EFFECT_KEYS)}, sample_time")
    out = {}
    if "sample_time" in values:
        out["sample_time"] = values["sample_time"]
    if "delay" in values:
        if not isinstance(values["delay"], bool):
            raise TypeError(f"delay must be true or false, got "
                            f"{quote(values['delay'])}")
        out["delay"] = values["delay"]
    actuator = {k: _plain(values[k]) for k in _ACTUATOR_KEYS if k in values}
    if actuator:
        out["actuator"] = Actuator(**actuator)
    if "anti_windup" in values:
        out["anti_windup"] = AntiWindup(values["anti_windup"])
    if "friction" in values:
        table = values["friction"]
        if not isinstance(table, dict):
            raise TypeError(f"friction must be a table (viscous = B, coulomb "
                            f"= F, ...), got {quote(table)}")
        import dataclasses
        fields = [f.name for f in dataclasses.fields(Friction)]
        for key in table:
            if key not in fields:
                raise ValueError(f"friction: unknown key {quote(key)}; "
                                 f"allowed: {', '.join(fields)}")
        out["friction"] = Friction(**{k: _plain(v) for k, v in table.items()})
    if any(k in values for k in _SENSOR_KEYS):
        kw = {k: values[k] for k in ("noise", "seed", "quantization")
              if k in values}
        kw = {k: _plain(v) for k, v in kw.items()}
        if "velocity" in values:
            kw.update(parse_velocity(values["velocity"]))
        out["sensors"] = Sensors(**kw)
    return out

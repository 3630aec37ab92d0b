"""``manipctl laws``: every available control law, with its gains and states."""

from __future__ import annotations

import json
import sys

from .args import law_engines

__all__ = ["add_parser", "law_info", "run"]


def law_info(law):
    """What ``manipctl laws`` shows of one law, as plain data.

    Parameters
    ----------
    law : ControlLaw
        A registered law.

    Returns
    -------
    dict
        ``name``, ``label``, ``description``, ``gains`` (name -> default),
        ``units`` (gain name -> unit, for the gains that have one),
        ``nonnegative`` (gains that may be zero), ``states`` (state vector
        names), ``columns`` (CSV columns on the 2-link arm),
        ``linear_model`` (bool), ``stability`` (the declared Routh
        conditions), ``integrates`` (states that integrate an error),
        ``joints`` (supported joint counts, None for any arm),
        ``sampled_by_default`` (bool) and ``engines`` (list of str).
    """
    n = 2
    return {
        "name": law.name,
        "label": law.label,
        "description": law.description or "",
        "gains": dict(law.default_gains),
        "units": dict(law.units),
        "nonnegative": list(law.nonnegative),
        "states": list(law.states),
        "columns": list(law.column_names(n)),
        "linear_model": bool(law.has_linear_model),
        "stability": list(law.linear.stability) if law.linear is not None else [],
        "integrates": list(law.integrates),
        "joints": None if law.joints is None else sorted(law.joints),
        "arms": law.joints_text(),
        "sampled_by_default": bool(law.is_sampled(law.default_gains)),
        "engines": law_engines(law),
    }


def add_parser(subparsers):
    """Add the ``laws`` sub-command.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The sub-command registry of the main parser.

    Returns
    -------
    argparse.ArgumentParser
    """
    p = subparsers.add_parser(
        "laws", help="list the available control laws",
        description="List every available control law: the paper's three, "
                    "the package's extensions and those that installed "
                    "packages register (entry-point group manipctl.laws), "
                    "with their gains and defaults, states and engines. A "
                    "law of your own runs with --law FILE.py:NAME or "
                    "package.module:NAME.")
    p.add_argument("--json", action="store_true",
                   help="print the list as JSON")
    p.set_defaults(func=run)
    return p


def _text(info):
    units = info.get("units", {})
    gains = ", ".join(f"{k}={v:g}" + (f" {units[k]}" if k in units else "")
                      for k, v in info["gains"].items())
    states = info["states"]
    lines = [f"{info['name']}" + (f"  ({info['label']})"
                                  if info["label"] != info["name"] else ""),
             f"  gains    {gains or 'none'}",
             f"  states   {', '.join(states) or 'none'}"
             + (f" (columns {','.join(info['columns'])})" if states else ""),
             f"  engines  {', '.join(info['engines'])}",
             f"  arms     {info['arms']}"]
    extras = []
    if info["linear_model"]:
        extras.append("linear error model" + (
            f" (stable when {' and '.join(info['stability'])})"
            if info["stability"] else ""))
    if info["integrates"]:
        extras.append(f"error integrators {', '.join(info['integrates'])}")
    if info["sampled_by_default"]:
        extras.append("sampled with its default gains")
    if extras:
        lines.append(f"  has      {'; '.join(extras)}")
    if info["description"]:
        lines.append(f"  {info['description']}")
    return "\n".join(lines)


def run(args):
    """Run ``manipctl laws`` with parsed `args`.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments.

    Returns
    -------
    int
        Exit status (0).
    """
    from ..laws import available_laws
    infos = [law_info(law) for law in available_laws()]
    if args.json:
        sys.stdout.write(json.dumps(infos, indent=1) + "\n")
    else:
        sys.stdout.write("\n\n".join(_text(i) for i in infos) + "\n")
    return 0

"""The numbers of ``manipctl reproduce`` compared with the pre-redesign code (issue 11).

Issue 11 asks that the law-contract redesign (started at commit 2447471)
leave every result of the paper's three laws unchanged: the reproduce
output numerically the same to 1e-9.  ``reproduce_reference.json`` beside
this file holds the numbers of the code *before* the redesign (commit
2447471^ = 14868db), made by running this file with that code on the path::

    git worktree add /tmp/old 2447471^
    PYTHONPATH=/tmp/old .venv/bin/python tests/data/reproduce_reference.py \\
        tests/data/reproduce_reference.json
    git worktree remove /tmp/old

It runs ``reproduce(quick=True, disturbance=(3, 3), jobs=1)`` (the block
engine: the only one the old ``reproduce`` had) into a temporary folder and
keeps, unrounded: the comparison table, the linear checks, the Routh
verdicts, the errata numbers, and every run's trajectory (q, dq, u and the
controller states) every 100th output sample, the data of figures 2-7 and
of the overlays.  tests/test_reproduce.py extracts the same numbers from
the current code's block-engine run of the same settings (its ``large_d_run``
fixture) with :func:`numbers` and compares them with :func:`compare`.

Nothing here imports manipctl at module level: the same functions serve the
old code (making the file) and the new (the test).
"""

from __future__ import annotations

import json
import math
import sys

#: The settings of the reference run (the test's run uses the same).
SETTINGS = {"quick": True, "disturbance": [3.0, 3.0], "payload": 0.5,
            "engine": "block"}

#: Every how many output samples a trajectory is kept.
STRIDE = 100

#: Tolerances of :func:`compare` (issue 11: "the same to 1e-9").
RTOL, ATOL = 1e-9, 1e-9


def plain(value):
    """`value` as JSON-ready Python (numpy scalars and arrays to floats and
    lists, tuples to lists, dict keys to str)."""
    try:
        import numpy as np
    except ImportError:    # pragma: no cover - numpy is always there
        np = None
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if np is not None and isinstance(value, np.ndarray):
        return plain(value.tolist())
    if np is not None and isinstance(value, np.generic):
        return value.item()
    return value


def trajectory(result):
    """Every :data:`STRIDE`-th sample (and the last) of one run."""
    import numpy as np
    n = len(result.t)
    idx = sorted(set(range(0, n, STRIDE)) | {n - 1})
    xc = np.asarray(result.controller_states)
    return {"t": plain(np.asarray(result.t)[idx]),
            "q": plain(np.asarray(result.q)[:, idx]),
            "dq": plain(np.asarray(result.dq)[:, idx]),
            "u": plain(np.asarray(result.u)[:, idx]),
            "controller_states": plain(xc[:, idx]) if xc.size else [],
            "state_names": list(result.controller_state_names)}


def numbers(result, runs):
    """The compared numbers of one reproduce run.

    Parameters
    ----------
    result : ReproduceResult
        What ``reproduce`` returned.
    runs : dict
        Run key (``lyapunov-paper``, ...) -> SimulationResult of the runs it
        made.

    Returns
    -------
    dict
    """
    return {"rows": plain(result.rows), "checks": plain(result.checks),
            "stability": plain(result.stability),
            "errata": plain(result.errata),
            "runs": {k: trajectory(r) for k, r in sorted(runs.items())}}


def compare(ref, new, path="", rtol=RTOL, atol=ATOL):
    """Every difference between two :func:`numbers` dicts, as messages.

    Numbers agree when ``|a - b| <= atol + rtol |a|``; NaN equals NaN;
    strings, booleans and None must be equal; a key of one dict missing
    from the other is a difference, except that `new` may add keys that
    `ref` lacks (the redesign added columns, e.g. ``t_diverged``: reported
    separately by :func:`added_keys`).
    """
    out = []
    if isinstance(ref, dict):
        if not isinstance(new, dict):
            return [f"{path}: {type(ref).__name__} vs {type(new).__name__}"]
        for k in ref:
            if k not in new:
                out.append(f"{path}/{k}: missing from the new output")
            else:
                out += compare(ref[k], new[k], f"{path}/{k}", rtol, atol)
        return out
    if isinstance(ref, list):
        if not isinstance(new, list) or len(new) != len(ref):
            return [f"{path}: length {len(ref)} vs "
                    f"{len(new) if isinstance(new, list) else new!r}"]
        for i, (a, b) in enumerate(zip(ref, new)):
            out += compare(a, b, f"{path}[{i}]", rtol, atol)
        return out
    numeric = (int, float)
    if (isinstance(ref, numeric) and isinstance(new, numeric)
            and not isinstance(ref, bool) and not isinstance(new, bool)):
        if math.isnan(ref) and math.isnan(new):
            return []
        if not abs(ref - new) <= atol + rtol * abs(ref):
            return [f"{path}: {ref!r} vs {new!r}"]
        return []
    if ref != new:
        return [f"{path}: {ref!r} vs {new!r}"]
    return []


def added_keys(ref, new, path=""):
    """Keys of `new` that `ref` lacks (columns added by the redesign)."""
    out = set()
    if isinstance(ref, dict) and isinstance(new, dict):
        out |= {f"{path}/{k}" for k in new if k not in ref}
        for k in ref:
            if k in new:
                out |= added_keys(ref[k], new[k], f"{path}/{k}")
    elif isinstance(ref, list) and isinstance(new, list):
        for a, b in zip(ref, new):
            out |= added_keys(a, b, path + "[]")
    return out


def main(argv=None):
    """Run the reference ``reproduce`` with the code on the path; write JSON."""
    import os
    import subprocess
    import tempfile

    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        sys.exit("usage: reproduce_reference.py OUT.json")
    import manipctl
    from manipctl.reproduce import run
    runs = {}
    task = run._task_simulate

    def recording(spec):
        key, metrics, res = task(spec)
        runs[key] = res
        return key, metrics, res

    run._task_simulate = recording
    src = os.path.dirname(os.path.dirname(os.path.abspath(manipctl.__file__)))
    commit = subprocess.run(["git", "-C", src, "rev-parse", "HEAD"],
                            capture_output=True, text=True).stdout.strip()
    kwargs = {"quick": SETTINGS["quick"],
              "disturbance": tuple(SETTINGS["disturbance"]),
              "payload": SETTINGS["payload"], "jobs": 1, "progress": False}
    import inspect
    if "engine" in inspect.signature(run.reproduce).parameters:
        kwargs["engine"] = SETTINGS["engine"]   # the old code had only block
    with tempfile.TemporaryDirectory() as tmp:
        result = run.reproduce(os.path.join(tmp, "out"), **kwargs)
    doc = {"note": ("numbers of manipctl reproduce before the law-contract "
                    "redesign (issue 11), made by tests/data/"
                    "reproduce_reference.py with the code of commit "
                    f"{commit or '?'} on PYTHONPATH"),
           "commit": commit, "settings": SETTINGS,
           "command": ("PYTHONPATH=<worktree of 2447471^> python "
                       "tests/data/reproduce_reference.py " + argv[0]),
           "stride": STRIDE}
    doc.update(numbers(result, runs))
    with open(argv[0], "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=0, sort_keys=True)
        fh.write("\n")


if __name__ == "__main__":
    main()

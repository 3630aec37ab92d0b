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

#: Tolerances of :func:`compare` (issue 11: "the same to 1e-9").  Measured
#: (issue 21): a one-ulp change of the initial state moves every run of
#: laws (a) and (b), and of (c) where sigma stays away from 0, by at most
#: 7e-14 (states), 7e-13 (u) and 2e-14 (table numbers, relative to
#: 1 + |value|), and OpenBLAS's Nehalem kernels instead of the Haswell ones
#: move no number outside :func:`roundoff_tolerances` by more than 3e-13:
#: 1e-9 leaves a margin of 1e3 for the rounding of another CPU, BLAS or
#: numpy.
RTOL, ATOL = 1e-9, 1e-9


#: Keys the output renamed since the reference was made: the table rows,
#: checks and Routh rows (also those quoted by the errata) name their law
#: ``law`` (issue 23; the old code wrote ``controller``).
#: :func:`current_names` applies them to the reference before it is
#: compared.
RENAMED = {"controller": "law"}


def current_names(ref):
    """`ref` with every dict key renamed by :data:`RENAMED`, at any depth
    (the values untouched)."""
    if isinstance(ref, dict):
        return {RENAMED.get(k, k): current_names(v) for k, v in ref.items()}
    if isinstance(ref, list):
        return [current_names(v) for v in ref]
    return ref


def roundoff_tolerances(ref):
    """``{path prefix: (rtol, atol)}`` for numbers rounding decides beyond 1e-9.

    The exact (eps = 0) sampled unit-vector law (c) amplifies a rounding
    difference where sigma passes near 0: one sample's torque direction
    sigma / |sigma| moves by (difference) / |sigma| (tests/test_fast.py::
    test_sampled_switching_amplifies_round_off_by_itself).  Measured on the
    reference settings, by rerunning with one ulp (or 1e-16 where 0) added
    to one initial state (issue 21):

    * ``discontinuous-paper`` (arrives at sigma = 0 at t = 0.58 s): states
      move by 5.9e-9, u by 3.2e-6, its table numbers by 5e-10 relative
      (to 1 + |value|).  Another machine's rounding differs at every step,
      not once: allowed ~200x, i.e. states 1e-6 (the bound
      tests/test_laws.py uses for the same effect), u 1e-3, numbers 1e-7.
      (This machine vs the reference's: 4.4e-10 in the states.)
    * ``discontinuous-on-reference`` (starts at sigma = 0): the first
      torque directions are those of rounding noise, so a single ulp
      already moves the states by 1.5e-2 and u by 3.9 (the switching
      term's full range 2 kd = 4) and the rms error by a factor 3: all
      that can be compared is the physics both runs obey.  Both stay in
      the chattering band, sigma ~ kd T ||D^-1|| ~ 1e-2, so q and dq (and
      the rms error) agree to a few bands, 0.05; u and its peak to the
      switching range, 2 kd + 1 = 5.

    Parameters
    ----------
    ref : dict
        The reference document, as :func:`current_names` gives it (its
        ``rows`` give the table row's index).

    Returns
    -------
    dict
    """
    kd = 2.0                       # the paper's gain of (c)
    derived = (1e-7, 1e-7)
    out = {"/runs/discontinuous-paper/q": (0.0, 1e-6),
           "/runs/discontinuous-paper/dq": (0.0, 1e-6),
           "/runs/discontinuous-paper/u": (0.0, 1e-3),
           "/errata/gains_c/chattering_c": derived,
           "/errata/initial_state/discontinuous/peak_u_rest": derived,
           "/errata/initial_state/discontinuous/rms_rest": derived,
           "/runs/discontinuous-on-reference/q": (0.0, 0.05),
           "/runs/discontinuous-on-reference/dq": (0.0, 0.05),
           "/runs/discontinuous-on-reference/u": (0.0, 2 * kd + 1),
           "/errata/initial_state/discontinuous/peak_u_on_reference":
               (0.0, 2 * kd + 1),
           "/errata/initial_state/discontinuous/rms_on_reference":
               (0.0, 0.05)}
    for i, row in enumerate(ref.get("rows", [])):
        if (row.get("law"), row.get("scenario")) == ("discontinuous",
                                                      "paper"):
            out[f"/rows[{i}]"] = derived
    return out


def _tolerance(path, tolerances, rtol, atol):
    """The longest prefix of `path` in `tolerances`, else ``(rtol, atol)``."""
    best = None
    for prefix in tolerances or ():
        if path == prefix or (path.startswith(prefix)
                              and path[len(prefix)] in "/["):
            if best is None or len(prefix) > len(best):
                best = prefix
    return tolerances[best] if best is not None else (rtol, atol)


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


def compare(ref, new, path="", rtol=RTOL, atol=ATOL, tolerances=None):
    """Every difference between two :func:`numbers` dicts, as messages.

    Numbers agree when ``|a - b| <= atol + rtol |a|`` (`rtol`, `atol`, or
    those of the longest prefix of their path in `tolerances`, see
    :func:`roundoff_tolerances`); NaN equals NaN;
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
                out += compare(ref[k], new[k], f"{path}/{k}", rtol, atol,
                               tolerances)
        return out
    if isinstance(ref, list):
        if not isinstance(new, list) or len(new) != len(ref):
            return [f"{path}: length {len(ref)} vs "
                    f"{len(new) if isinstance(new, list) else new!r}"]
        for i, (a, b) in enumerate(zip(ref, new)):
            out += compare(a, b, f"{path}[{i}]", rtol, atol, tolerances)
        return out
    numeric = (int, float)
    if (isinstance(ref, numeric) and isinstance(new, numeric)
            and not isinstance(ref, bool) and not isinstance(new, bool)):
        if math.isnan(ref) and math.isnan(new):
            return []
        r, a = _tolerance(path, tolerances, rtol, atol)
        if not abs(ref - new) <= a + r * abs(ref):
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

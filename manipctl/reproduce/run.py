"""``reproduce()``: the whole evaluation, in parallel if asked, into one folder.

Work is split into independent tasks -- one simulation a run, the analysis
sections, the printed-eq.-14 simulation, then one rendering task per figure
group and animation -- executed in order (``jobs = 1``) or by a
:class:`concurrent.futures.ProcessPoolExecutor` (``jobs > 1``).  Each task is
a pure function of its arguments and results are collected by name, never by
completion order, so the output does not depend on `jobs`.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import multiprocessing
import os
import sys
import tempfile

from tqdm import tqdm

from ..laws import PAPER_LAWS, ControlLaw
from . import analysis as _analysis
from .animation import animate_arm
from .errata import errata_markdown, errata_numbers, simulate_printed_eq14
from .figures import PAPER_FIGURES, figure_stems, overlay_figures, paper_figures
from .metrics import compute_metrics
from ..provenance import provenance
from .report import (checks_csv, index_markdown, metric_rows, metrics_csv,
                     results_json, results_markdown, stability_csv,
                     summary_text)
from .scenarios import (DEFAULT_DISTURBANCE, DEFAULT_PAYLOAD, ENGINES,
                        HORIZONS, OUTPUT_RATE, QUICK_HORIZONS, SCENARIOS,
                        arm_disturbance, auxiliary_specs, default_engine,
                        named_arm, resolve_laws, run_spec, scenario_matrix)

__all__ = ["reproduce", "ReproduceResult", "prepare_output", "check_output",
           "DEFAULT_OUT"]

#: Default output folder.
DEFAULT_OUT = "manipctl-output"

#: Sub-folders of the output folder.
_SUBDIRS = ("figures", "animations")


@dataclasses.dataclass
class ReproduceResult:
    """What :func:`reproduce` wrote and computed.

    Attributes
    ----------
    out : str
        The output folder, as given.
    files : list of str
        Every file written, relative to `out`, sorted.
    rows : list of dict
        The comparison table (unrounded).
    checks : list of dict
        The linear-vs-nonlinear checks.
    stability : list of dict
        The Routh verdicts.
    errata : dict
        The errata page's numbers.
    summary : str
        The stdout summary.
    """

    out: str
    files: list
    rows: list
    checks: list
    stability: list
    errata: dict
    summary: str


def check_output(out, files=()):
    """Check that `out` can be the output folder, creating nothing.

    Everything is checked before any folder is made, so a refusal leaves
    nothing behind.

    Parameters
    ----------
    out : str or os.PathLike
        The folder; it may exist (it is updated in place, nothing is
        deleted).
    files : sequence of str
        Paths relative to `out` that the run will write: none may be an
        existing folder.

    Returns
    -------
    str
        Its absolute path.

    Raises
    ------
    ValueError
        If `out` is empty, a file or a dangling symlink, cannot be created
        or is not writable; if a sub-folder (``figures``, ``animations``)
        is a file or a symlink leading outside `out`; if one of `files` is
        a folder.
    """
    from .._io import is_inside
    text = os.fspath(out)
    if not text:
        raise ValueError("the output folder must not be empty")
    path = os.path.abspath(text)
    if os.path.lexists(path) and not os.path.isdir(path):
        what = ("a symlink to nothing" if os.path.islink(path)
                else "it exists and is not a folder")
        raise ValueError(f"cannot write to {text!r}: {what}")
    for sub in _SUBDIRS:
        p = os.path.join(path, sub)
        if os.path.lexists(p) and not os.path.isdir(p):
            raise ValueError(f"cannot write to {text!r}: {p} exists and is "
                             "not a folder")
        if os.path.isdir(p) and not is_inside(os.path.join(p, "x"), path):
            raise ValueError(
                f"cannot write to {text!r}: {p} is a symlink to "
                f"{os.path.realpath(p)}, outside the output folder; remove "
                "the link")
    for name in files:
        p = os.path.join(path, name)
        if os.path.isdir(p) and not os.path.islink(p):
            raise ValueError(f"cannot write to {text!r}: {p} is a folder "
                             "where the run writes a file")
    # writability, probed where the folder is or will be made (a file
    # created and removed at once: no folder is left behind)
    probe = path
    while not os.path.isdir(probe):
        if os.path.lexists(probe):   # a file (or dangling link) on the way
            raise ValueError(f"cannot write to {text!r}: {probe} is not a "
                             "folder")
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise ValueError(
            f"cannot write to {text!r}: {reason}"
            + ("" if probe == path else f" ({probe})")) from None
    return path


def prepare_output(out, files=()):
    """Create the output folder (and its sub-folders) or explain why not.

    :func:`check_output` first, so that a refusal creates nothing.

    Parameters
    ----------
    out : str or os.PathLike
        The folder; it may exist (it is updated in place, nothing is
        deleted).
    files : sequence of str
        Paths relative to `out` that the run will write (see
        :func:`check_output`).

    Returns
    -------
    str
        Its absolute path.

    Raises
    ------
    ValueError
        If `out` is a file, cannot be created, or is not writable.
    """
    text = os.fspath(out)
    path = check_output(out, files)
    try:
        os.makedirs(path, exist_ok=True)
        for sub in _SUBDIRS:
            os.makedirs(os.path.join(path, sub), exist_ok=True)
    except OSError as exc:
        reason = exc.strerror or str(exc)
        raise ValueError(
            f"cannot write to {text!r}: {reason}"
            + (f" ({exc.filename})" if exc.filename
               and os.path.abspath(exc.filename) != path else "")) from None
    return path


# -- tasks (top-level, picklable) -------------------------------------------

def _task_simulate(spec):
    result = run_spec(spec)
    metrics = compute_metrics(result, compare_dhat=spec.scenario != "payload")
    # the python-control response duplicates the arrays: not needed here
    return spec.key, metrics, dataclasses.replace(result, response=None)


def _task_analysis(name, disturbance, extra=(), engine="block"):
    return name, _analysis.run_analysis(name, disturbance, extra, engine)


def _task_printed_eq14(disturbance, t_final):
    return "printed_eq14", simulate_printed_eq14(disturbance, t_final)


def _task_paper_figures(result, outdir, numbers, label, pdf):
    return paper_figures(result, outdir, *numbers, label=label, pdf=pdf)


def _task_overlays(results, outdir, disturbance, payload, law, pdf):
    return overlay_figures(results, outdir, disturbance, payload, law=law,
                           pdf=pdf)


def _task_animation(result, path, max_frames, title, root=None):
    return [animate_arm(result, path, max_frames=max_frames, title=title,
                        root=root)]


class _Runner:
    """Runs tasks inline or in a process pool; yields results in task order."""

    def __init__(self, jobs, bar):
        self.jobs = jobs
        self.bar = bar
        self.pool = None
        if jobs > 1:
            self.pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=jobs,
                mp_context=multiprocessing.get_context("spawn"))

    def map(self, tasks):
        if self.pool is None:
            out = []
            for fn, args in tasks:
                out.append(fn(*args))
                self.bar.update(1)
            return out
        futures = [self.pool.submit(fn, *args) for fn, args in tasks]
        for fut in concurrent.futures.as_completed(futures):
            fut.result()  # re-raise early
            self.bar.update(1)
        return [f.result() for f in futures]

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


#: Most worker processes of a reproduce run.
MAX_JOBS = 256


def _check_jobs(jobs):
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    if jobs > MAX_JOBS:
        raise ValueError(f"jobs = {jobs} is too many worker processes: at most "
                         f"{MAX_JOBS} (manipctl.reproduce.run.MAX_JOBS)")
    return jobs


def _write_text(path, text, root):
    # atomic (a temporary file in the same folder, then renamed: never a
    # truncated file after Ctrl-C); a symlink at `path` is replaced, not
    # followed, and a folder leading out of `root` is refused
    from .._io import write_text
    write_text(path, text, root=root)


def reproduce(out=DEFAULT_OUT, quick=False, jobs=1, *,
              disturbance=DEFAULT_DISTURBANCE, payload=DEFAULT_PAYLOAD,
              progress=True, controllers=None, engine=None, links=2,
              command=None, pdf=False, arm=None):
    """Regenerate the paper's evaluation, and its extensions, into `out`.

    Parameters
    ----------
    out : str or os.PathLike
        Output folder (created if needed, updated in place).
    quick : bool
        Short horizons and short animations (smoke tests).
    jobs : int
        Parallel worker processes (1: everything in this process).  The
        output does not depend on it.
    disturbance : sequence of 2 floats
        The constant disturbance of the ``disturbance`` scenario (N m).
    payload : float
        The tip payload of the ``payload`` scenario (kg).
    progress : bool
        Show a tqdm progress bar on stderr.
    controllers : sequence of (str or ControlLaw), optional
        Laws to evaluate besides the paper's three (registered names,
        ``FILE.py:NAME``, ``package.module:NAME`` or law objects): each gets
        its three table rows, overlay figures, animation and a stability
        row (Routh on its linear error model's characteristic polynomial,
        or why there is none).  The paper's figures 2-7, checks and errata
        are the same with or without them.  A law object defined in this
        process needs ``jobs = 1`` (worker processes find laws by spec).
    engine : {'fast', 'block'}, optional
        ``'fast'`` (default when numba is installed): every run the compiled
        engine supports runs there (the same numbers as the block engine to
        1e-8), the others on the block engine; ``'block'``: all on the
        python-control block diagram.  Each run records its engine.
    links : int
        Joints of the planar arm: 2 (default) is the paper's evaluation;
        another number writes the comparison tables, overlay figures and
        animations of the n-link arm (:func:`manipctl.planar_arm`, the
        reference eq. 22 extended), without the paper's figures, linear
        checks and errata, which are about the 2-link arm.
    command : list of str, optional
        The command line recorded in the provenance of ``results.json`` and
        every CSV (default ``sys.argv``).
    pdf : bool
        Write every figure as PDF too (``manipctl reproduce --pdf``); PNG
        always.  Off by default: the PDFs add about a fifth to the run
        and index.md shows the PNGs.
    arm : str, optional
        A spatial arm by name (``puma560``, ``panda``, ``ur5``,
        ``FILE.urdf``; :func:`manipctl.arm`): the laws with their default
        gains on that arm, at rest at its home, tracking its default
        reference (eq. 22 about the home, inside its joint limits), under
        d = 0, a constant disturbance (default scaled per joint,
        :func:`~manipctl.reproduce.scenarios.arm_disturbance`) and the tip
        payload; the tables and overlay figures of `links` != 2 (no
        animations: the drawing is planar).  `links` is then ignored.

    Returns
    -------
    ReproduceResult

    Raises
    ------
    ValueError
        For a bad argument, a law that cannot be found or an output folder
        that cannot be written.
    """
    jobs = _check_jobs(jobs)
    engine = default_engine() if engine is None else engine
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got "
                         f"{engine!r}")
    if isinstance(links, bool) or not isinstance(links, int) or links < 1:
        raise ValueError(f"links must be a positive integer, got {links!r}")
    laws = resolve_laws(controllers)
    if jobs > 1:
        objects = [law.name for law, spec in laws
                   if isinstance(spec, ControlLaw)]
        if objects:
            raise ValueError(
                f"law {', '.join(objects)} is an object of this process: "
                "with jobs > 1 give it as FILE.py:NAME or package.module:NAME"
                ", or use jobs=1")
    extra = [spec for law, spec in laws[len(PAPER_LAWS):]]
    if arm is not None:
        if not isinstance(arm, str) or not arm.strip():
            raise TypeError(f"arm must be a robot name or a .urdf path, got "
                            f"{type(arm).__name__}")
        model = named_arm(arm)
    if arm is not None and _is_planar(model):
        links, arm = model.n, None     # planar:N is the --links N evaluation
    if arm is not None:
        for law, _ in laws:
            law.check_arm(model.n, arms=(model,))
        if disturbance is DEFAULT_DISTURBANCE:
            disturbance = arm_disturbance(model)
        return _reproduce_links(out, quick, jobs, disturbance, payload,
                                progress, laws, extra, engine, model.n,
                                command, pdf, arm_spec=arm)
    if links != 2:
        return _reproduce_links(out, quick, jobs, disturbance, payload,
                                progress, laws, extra, engine, links,
                                command, pdf)
    specs = scenario_matrix(quick=quick, disturbance=disturbance,
                            payload=payload, controllers=extra, engine=engine)
    d = specs[1].disturbance
    payload = specs[2].payload
    pdf = bool(pdf)
    expected = _expected_files(laws, _TEXTS, pdf)
    # checked now, created only when the first file is written: a refusal
    # or a failed run leaves no empty folders
    outdir = check_output(out, expected)
    aux = auxiliary_specs(quick=quick, engine=engine)
    horizons = QUICK_HORIZONS if quick else HORIZONS
    n_paper = len(PAPER_LAWS)
    gains = {law.name: dict(s.gains)
             for (law, _), s in zip(laws, specs[::len(SCENARIOS)])}
    settings = {
        "quick": bool(quick), "disturbance": list(d), "payload": payload,
        "horizons": dict(horizons), "output_rate": OUTPUT_RATE,
        "initial_state": [0.0, 0.0, 0.0, 0.0], "engine": engine,
        "pdf": pdf,
        "paper_gains": {law.name: gains[law.name] for law, _ in laws[:n_paper]},
    }
    if len(laws) > n_paper:
        settings["law"] = {
            law.name: {"gains": gains[law.name], "t_final": s.t_final,
                       "label": law.label}
            for (law, _), s in zip(laws[n_paper:],
                                   specs[n_paper * len(SCENARIOS)::len(SCENARIOS)])}
    labels = {law.name: law.label for law, _ in laws}
    phase1 = [(_task_simulate, (s,)) for s in specs + aux]
    phase1 += [(_task_analysis, (name, d, tuple(extra), engine))
               for name in _analysis.ANALYSIS_TASKS]
    phase1.append((_task_printed_eq14, (d, horizons["lyapunov"])))
    n_render = 2 * len(laws) + sum(
        1 for law, _ in laws if law.name in {c for _, c, _ in PAPER_FIGURES})
    bar = tqdm(total=len(phase1) + n_render + 1, desc="manipctl reproduce",
               unit="task", file=sys.stderr, disable=not progress,
               dynamic_ncols=True)
    runner = _Runner(jobs, bar)
    try:
        done = runner.map(phase1)
        results, metrics, extra_out = {}, {}, {}
        for item in done:
            if len(item) == 3:
                key, m, res = item
                results[key], metrics[key] = res, m
            else:
                extra_out[item[0]] = item[1]
        checks = extra_out["linear_checks"]
        rows = metric_rows(specs, metrics, checks)
        aux_rows = metric_rows(aux, metrics)
        stability = extra_out["stability_verdicts"]
        residual = next((c for c in checks if c.get("name") ==
                         "harmonic residual"), checks[0] if checks else None)
        analysis = {"final_value": extra_out["final_value_eq7"],
                    "residual_check": residual}

        numbers = {}
        for (f1, c1, _), (f2, _, _) in zip(PAPER_FIGURES[::2],
                                           PAPER_FIGURES[1::2]):
            numbers[c1] = (f1, f2)
        render = []
        for (law, spec), s in zip(laws, specs[::len(SCENARIOS)]):
            ctrl = law.name
            if ctrl in numbers:
                render.append((_task_paper_figures,
                               (results[f"{ctrl}-paper"], outdir,
                                numbers[ctrl], law.label, pdf)))
            render.append((_task_overlays,
                           ({sc: results[f"{ctrl}-{sc}"] for sc in SCENARIOS},
                            outdir, d, payload, spec if s.law else ctrl, pdf)))
            render.append((_task_animation, (
                results[f"{ctrl}-disturbance"],
                os.path.join(outdir, "animations", f"arm-{ctrl}.gif"),
                25 if quick else 100,
                f"{law.label}\nd = ({d[0]:g}, {d[1]:g}) N m", outdir)))
        prepare_output(outdir, expected)
        written = [p for paths in runner.map(render) for p in paths]
    finally:
        runner.close()

    errata = errata_numbers(results, rows + aux_rows, analysis,
                            extra_out["printed_eq14"], d, payload)
    prov = provenance(command)
    runs = _run_records(results)
    texts = {
        "results.md": results_markdown(rows, checks, stability, settings,
                                       labels=labels),
        "metrics.csv": metrics_csv(rows, prov),
        "linear-checks.csv": checks_csv(checks, prov),
        "stability.csv": stability_csv(stability, prov),
        "results.json": results_json(rows, checks, stability, errata,
                                     settings, prov, runs),
        "errata.md": errata_markdown(errata, d, payload, quick=quick),
    }
    pages = [
        ("results.md", "comparison table, linear-vs-nonlinear checks, Routh "
                       "verdicts"),
        ("metrics.csv", "comparison table (CSV)"),
        ("linear-checks.csv", "linear analysis against the simulation (CSV)"),
        ("stability.csv", "Routh verdict of each gain set (CSV)"),
        ("results.json", "every number of the run (JSON)"),
        ("errata.md", "the paper's typos and gaps, with evidence"),
    ]
    animations = [(os.path.join("animations", f"arm-{law.name}.gif"),
                   f"{law.label}, d = ({d[0]:g}, {d[1]:g}) N m")
                  for law, _ in laws]
    texts["index.md"] = index_markdown(
        pages, figure_stems([law for law, _ in laws]), animations, settings)
    for name, text in texts.items():
        _write_text(os.path.join(outdir, name), text, outdir)
    bar.update(1)
    bar.close()
    files = sorted(set(texts) | {os.path.relpath(p, outdir) for p in written})
    summary = summary_text(rows, checks, stability, os.fspath(out),
                           len(files), settings)
    return ReproduceResult(out=os.fspath(out), files=files, rows=rows,
                           checks=checks, stability=stability, errata=errata,
                           summary=summary)


#: The text outputs of the 2-link evaluation.
_TEXTS = ("results.md", "metrics.csv", "linear-checks.csv", "stability.csv",
          "results.json", "errata.md", "index.md")


def _is_planar(model):
    """Whether `model` is a planar arm (the n-link evaluation covers it)."""
    return getattr(model, "family", None) == "planar"


def _expected_files(laws, texts, pdf=False, animations=True, paper=True):
    """Every file a run will write, relative to the output folder."""
    files = list(texts)
    for stem, _ in figure_stems([law for law, _ in laws], paper=paper):
        files += [stem + ".png"] + ([stem + ".pdf"] if pdf else [])
    if animations:
        files += [os.path.join("animations", f"arm-{law.name}.gif")
                  for law, _ in laws]
    return files


def _run_records(results):
    """Run key -> the run's full scenario record (sorted keys)."""
    return {key: (res.record or {}).get("scenario")
            for key, res in sorted(results.items())}


def _links_row(spec, res):
    """One row of the n-link comparison table."""
    import numpy as np
    window = res.t >= res.t[-1] - 2.0 - 1e-12
    err = np.max(np.abs(res.error[:, window]), axis=1)
    row = {"law": spec.controller, "scenario": spec.scenario,
           "t_final": spec.t_final, "engine": res.engine,
           "diverged": bool(res.diverged),
           "t_diverged": (float(res.diverged_time) if res.diverged
                          and res.diverged_time is not None else None),
           "max_err_last2": float(np.max(err)),
           "rms_error": float(np.sqrt(np.mean(res.error ** 2))),
           "peak_u": float(np.max(np.abs(res.u))),
           "dhat_error": None}
    for i, v in enumerate(err):
        row[f"max_err_last2_q{i + 1}"] = float(v)
    if res.dhat is not None and spec.scenario != "payload":
        row["dhat_error"] = float(np.max(np.abs(
            res.dhat[:, -1] - np.asarray(res.disturbance, dtype=float))))
    return row


def _reproduce_links(out, quick, jobs, disturbance, payload, progress, laws,
                     extra, engine, n, command, pdf=False, arm_spec=None):
    """:func:`reproduce` for an n-link arm (n != 2) or a named spatial arm
    (`arm_spec`): tables, overlays, and GIFs of a planar arm."""
    import csv
    import io
    import json

    from .report import provenance_lines, round_value
    specs = scenario_matrix(quick=quick, disturbance=disturbance,
                            payload=payload, controllers=extra,
                            engine=engine, n_links=n, arm=arm_spec or "")
    d = specs[1].disturbance
    payload = specs[2].payload
    pdf = bool(pdf)
    planar = arm_spec is None   # the animation draws a planar arm only
    title = (f"manipctl reproduce --links {n}" if planar else
             f"manipctl reproduce --arm {arm_spec}")
    expected = _expected_files(laws, ("metrics.csv", "results.json",
                                      "index.md"), pdf, animations=planar,
                               paper=False)
    outdir = check_output(out, expected)
    bar = tqdm(total=len(specs) + (2 if planar else 1) * len(laws) + 1,
               desc=title, unit="task",
               file=sys.stderr, disable=not progress, dynamic_ncols=True)
    runner = _Runner(jobs, bar)
    try:
        done = runner.map([(_task_simulate_only, (s,)) for s in specs])
        results = dict(done)
        render = []
        for law, spec in laws:
            ctrl = law.name
            render.append((_task_overlays,
                           ({sc: results[f"{ctrl}-{sc}"] for sc in SCENARIOS},
                            outdir, d, payload, spec, pdf)))
            if not planar:
                continue
            render.append((_task_animation, (
                results[f"{ctrl}-disturbance"],
                os.path.join(outdir, "animations", f"arm-{ctrl}.gif"),
                25 if quick else 100,
                f"{law.label}, {n} links\nd = ("
                + ", ".join(f"{v:g}" for v in d) + ") N m", outdir)))
        prepare_output(outdir, expected)
        written = [p for paths in runner.map(render) for p in paths]
    finally:
        runner.close()
    rows = [_links_row(s, results[s.key]) for s in specs]
    prov = provenance(command)
    settings = {"quick": bool(quick), "links": n, "disturbance": list(d),
                "payload": payload, "engine": engine,
                "output_rate": OUTPUT_RATE, "pdf": pdf,
                "initial_state": list(specs[0].initial_state)}
    if not planar:
        settings["arm"] = arm_spec
    header = list(rows[0])
    buf = io.StringIO()
    buf.write(provenance_lines(prov))
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        rr = round_value(r)
        w.writerow(["" if rr.get(h) is None else
                    ("yes" if rr[h] is True else "no" if rr[h] is False
                     else rr[h]) for h in header])
    doc = {"settings": settings, "metrics": round_value(rows),
           "provenance": prov, "runs": _run_records(results)}
    arm_text = (f"A planar arm of {n} links (manipctl.planar_arm({n}): "
                "Table I extended to every link), tracking eq. 22 extended "
                "(q_d,i = 0.5 sin(t + (i - 1) pi/2))" if planar else
                f"The arm {arm_spec} ({n} joints, manipctl.arm("
                f"{arm_spec!r})), started at rest at its home and tracking "
                "its default reference (eq. 22 about the home, inside its "
                "joint limits), the laws with their default gains")
    lines = [f"# {title}", "",
             arm_text + ", under the paper's "
             "scenarios: d = 0, a constant disturbance d = ("
             + ", ".join(f"{v:g}" for v in d) + f") N m and an unknown tip "
             f"payload of {payload:g} kg.", "",
             "- [metrics.csv](metrics.csv): comparison table (CSV)",
             "- [results.json](results.json): every number, provenance and "
             "each run's full scenario", "", "## Figures", ""]
    # the paper's figures 2-7 are of the 2-link arm: not written here
    for stem, caption in figure_stems([law for law, _ in laws], paper=False):
        lines += [f"### {caption}", "", f"![{caption}]({stem}.png)", ""]
        if pdf:
            lines += [f"[PNG]({stem}.png) | [PDF]({stem}.pdf)", ""]
    if planar:
        lines += ["## Animations", ""]
        for law, _ in laws:
            lines += [f"![{law.label}](animations/arm-{law.name}.gif)", ""]
    texts = {"metrics.csv": buf.getvalue(),
             "results.json": json.dumps(doc, indent=1, sort_keys=True) + "\n",
             "index.md": "\n".join(lines).rstrip("\n") + "\n"}
    for name, text in texts.items():
        _write_text(os.path.join(outdir, name), text, outdir)
    bar.update(1)
    bar.close()
    files = sorted(set(texts) | {os.path.relpath(p, outdir) for p in written})
    w_name = max([18] + [len(r["law"]) + 1 for r in rows])
    summary = [f"{title}: {len(laws)} laws x 3 "
               f"scenarios (engine {engine})",
               f"{'law':<{w_name}}{'scenario':<13}{'T':>4} "
               f"{'max|e| last2':>12}{'peak|u|':>9}{'|dhat-d|':>10}  engine"]
    for r in rows:
        dh = "" if r["dhat_error"] is None else f"{r['dhat_error']:.2e}"
        summary.append(
            f"{r['law']:<{w_name}}{r['scenario']:<13}"
            f"{r['t_final']:>4g} {r['max_err_last2']:>12.3e}"
            f"{r['peak_u']:>9.4g}{dh:>10}  {r['engine']}"
            + ("  DIVERGED" if r["diverged"] else ""))
    summary.append(f"wrote {len(files)} files to {os.fspath(out)} (open "
                   f"{os.path.join(os.fspath(out), 'index.md')})")
    return ReproduceResult(out=os.fspath(out), files=files, rows=rows,
                           checks=[], stability=[], errata={},
                           summary="\n".join(summary) + "\n")


def _task_simulate_only(spec):
    result = run_spec(spec)
    return spec.key, dataclasses.replace(result, response=None)

"""Tables (Markdown, CSV, JSON), the index page and the stdout summary.

Everything written here is deterministic: numbers are rounded to
:data:`SIGNIFICANT` significant digits (CSV/JSON) or 4 (Markdown), rows come
in a fixed order, keys are sorted where order is not meaningful, and no
timestamps or paths outside the output folder appear.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os

from .metrics import METRIC_COLUMNS
from .scenarios import CONTROLLER_LABELS, SCENARIO_LABELS

__all__ = [
    "SIGNIFICANT",
    "round_value",
    "steady_residual",
    "metric_rows",
    "STEADY_COLUMNS",
    "STEADY_ROW",
    "TABLE_COLUMNS",
    "metrics_csv",
    "checks_csv",
    "stability_csv",
    "results_json",
    "results_markdown",
    "index_markdown",
    "summary_text",
]

#: Significant digits of the CSV and JSON tables.
SIGNIFICANT = 6

#: The steady-residual columns: filled only for controller (a) under the
#: constant disturbance, from :func:`manipctl.linear.harmonic_residual_check`
#: (a run started on the reference, long enough for the transient to die out;
#: amplitude ``max |q~_i|`` over its last reference period) against eq. 6's
#: linear prediction, and ``(predicted - simulated) / simulated``.
STEADY_COLUMNS = (
    ("steady_run_t_final", "s"),
    ("steady_residual_sim_q1", "rad"),
    ("steady_residual_sim_q2", "rad"),
    ("steady_residual_pred_q1", "rad"),
    ("steady_residual_pred_q2", "rad"),
    ("steady_residual_rel_q1", ""),
    ("steady_residual_rel_q2", ""),
)

#: The run whose table row carries :data:`STEADY_COLUMNS`.
STEADY_ROW = ("inverse-dynamics", "disturbance")

#: Columns of the comparison table, in order.
TABLE_COLUMNS = (("law", ""), ("scenario", ""), ("t_final", "s"),
                 ("d1", "N m"), ("d2", "N m"), ("payload", "kg")) \
    + METRIC_COLUMNS + STEADY_COLUMNS + (("diverged", ""),
                                         ("t_diverged", "s"))


def round_value(x, digits=SIGNIFICANT):
    """Round a number to `digits` significant digits (recursively for lists/dicts).

    Parameters
    ----------
    x : object
        A float, int, bool, str, None, or a list/tuple/dict of those.
    digits : int
        Significant digits.

    Returns
    -------
    object
        The same structure with every float rounded (``-0.0`` becomes
        ``0.0``; non-finite floats become None).
    """
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, dict):
        return {k: round_value(v, digits) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [round_value(v, digits) for v in x]
    if isinstance(x, int):
        return x
    x = float(x)
    if not math.isfinite(x):
        return None
    y = float(f"{x:.{digits}g}")
    return 0.0 if y == 0 else y


def steady_residual(checks):
    """The steady-residual columns, from the linear checks' harmonic-residual row.

    Parameters
    ----------
    checks : list of dict or None
        From :func:`manipctl.reproduce.analysis.linear_checks` (the row named
        ``'harmonic residual'``, i.e.
        :func:`manipctl.linear.harmonic_residual_check` of the run's d).

    Returns
    -------
    dict
        Keys of :data:`STEADY_COLUMNS`; all None when the check is missing
        (``manipctl.linear`` not installed) or undefined (``d = 0``: no
        residual, so no relative difference).
    """
    out = {name: None for name, _ in STEADY_COLUMNS}
    hr = next((c for c in checks or () if c.get("name") == "harmonic residual"
               and c.get("available", True) and not c.get("diverged")), None)
    if hr is None:
        return out
    out["steady_run_t_final"] = hr.get("t_final")
    rel = hr.get("relative_difference") or [None, None]
    for i in range(2):
        out[f"steady_residual_sim_q{i + 1}"] = hr["simulated"][i]
        out[f"steady_residual_pred_q{i + 1}"] = hr["predicted"][i]
        r = rel[i]
        out[f"steady_residual_rel_q{i + 1}"] = (
            None if r is None or not math.isfinite(r) else r)
    return out


def metric_rows(specs, metrics, checks=None):
    """The comparison table as a list of dicts (unrounded).

    Parameters
    ----------
    specs : sequence of RunSpec
        The runs, in table order.
    metrics : dict
        Run key -> :func:`~manipctl.reproduce.metrics.compute_metrics` dict.
    checks : list of dict, optional
        The linear checks; their harmonic-residual row fills the
        :data:`STEADY_COLUMNS` of the :data:`STEADY_ROW` run (controller (a)
        under the constant disturbance).  Every other row, and every row when
        `checks` is None, has None there.

    Returns
    -------
    list of dict
        Keys of :data:`TABLE_COLUMNS`.
    """
    steady = steady_residual(checks)
    rows = []
    for s in specs:
        row = {"law": s.controller, "scenario": s.scenario,
               "t_final": s.t_final, "d1": s.disturbance[0],
               "d2": s.disturbance[1], "payload": s.payload}
        row.update(metrics[s.key])
        on = (s.controller, s.scenario) == STEADY_ROW
        row.update({k: (v if on else None) for k, v in steady.items()})
        rows.append({name: row[name] for name, _ in TABLE_COLUMNS})
    return rows


def _cell(v, digits=SIGNIFICANT):
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple)):
        return " ".join(_cell(x, digits) for x in v)
    if isinstance(v, int):
        return str(v)
    r = round_value(v, digits)
    return "" if r is None else f"{r:.{digits}g}"


def provenance_lines(prov):
    """The ``#`` comment lines that open every CSV of the reproduction.

    Parameters
    ----------
    prov : dict or None
        :func:`manipctl.provenance.provenance` (None: no lines).

    Returns
    -------
    str
        Lines ``# manipctl ...``, ``# commit: ...``, ``# command: ...``
        (readers skip lines starting with ``#``).
    """
    if not prov:
        return ""
    pkgs = ", ".join(f"{k} {v}" for k, v in prov["packages"].items() if v)
    return (f"# manipctl {prov['manipctl']} (python {prov['python']}; "
            f"{pkgs})\n# commit: {prov['commit']}\n"
            f"# command: {json.dumps(prov['command'])}\n"
            "# every run's full scenario: results.json, key 'runs'\n")


def _csv(header, rows, prov=None):
    buf = io.StringIO()
    buf.write(provenance_lines(prov))
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([_cell(r.get(h)) for h in header])
    return buf.getvalue()


def metrics_csv(rows, prov=None):
    """The comparison table as CSV text.

    Parameters
    ----------
    rows : list of dict
        From :func:`metric_rows`.
    prov : dict, optional
        Provenance (:func:`manipctl.provenance.provenance`) written as
        leading ``#`` lines.

    Returns
    -------
    str
        Header of :data:`TABLE_COLUMNS` names; numbers with
        :data:`SIGNIFICANT` significant digits, empty cells for None,
        ``yes``/``no`` for ``diverged``.
    """
    return _csv([n for n, _ in TABLE_COLUMNS], rows, prov)


_CHECK_COLUMNS = ("name", "law", "quantity", "predicted", "simulated",
                  "difference", "agreement")
_STABILITY_COLUMNS = ("law", "polynomial", "coefficients",
                      "first_column", "sign_changes", "classification",
                      "placement", "placement_ok")


def checks_csv(checks, prov=None):
    """The linear-vs-nonlinear checks as CSV text (vectors space-separated).

    Parameters
    ----------
    checks : list of dict
        From :func:`manipctl.reproduce.analysis.linear_checks`.
    prov : dict, optional
        Provenance, written as leading ``#`` lines.

    Returns
    -------
    str
    """
    return _csv(list(_CHECK_COLUMNS) + ["note"], checks, prov)


def stability_csv(stability, prov=None):
    """The Routh verdicts as CSV text.

    Parameters
    ----------
    stability : list of dict
        From :func:`manipctl.reproduce.analysis.stability_verdicts`.
    prov : dict, optional
        Provenance, written as leading ``#`` lines.

    Returns
    -------
    str
    """
    return _csv(list(_STABILITY_COLUMNS) + ["note"], stability, prov)


def results_json(rows, checks, stability, errata, settings, prov=None,
                 runs=None):
    """Everything numeric of the run as JSON text.

    Parameters
    ----------
    rows : list of dict
        The comparison table.
    checks : list of dict
        Linear-vs-nonlinear checks.
    stability : list of dict
        Routh verdicts.
    errata : dict
        The errata page's numbers.
    settings : dict
        The run's settings (quick, disturbance, payload, horizons).
    prov : dict, optional
        Provenance (versions, commit, command line), key ``provenance``.
    runs : dict, optional
        Run key -> full scenario record (gains, reference, arm, payload,
        initial state, engine, tolerances), key ``runs``.

    Returns
    -------
    str
        Indented JSON, keys sorted, numbers rounded to
        :data:`SIGNIFICANT` digits (the scenario records exactly), with a
        final newline.
    """
    doc = {"settings": settings, "metrics": rows, "linear_checks": checks,
           "stability": stability, "errata": errata,
           "units": {n: u for n, u in TABLE_COLUMNS if u}}
    doc = round_value(doc)
    if prov is not None:
        doc["provenance"] = prov
    if runs is not None:
        doc["runs"] = runs
    return json.dumps(doc, indent=1, sort_keys=True) + "\n"


def _md_table(header, rows, digits=4):
    out = ["| " + " | ".join(header) + " |",
           "|" + "|".join("---" for _ in header) + "|"]
    for r in rows:
        out.append("| " + " | ".join(_cell(v, digits).replace("|", "\\|")
                                     for v in r) + " |")
    return out


def _steady_section(rows):
    """The results page's steady-residual table (from the table's own columns)."""
    row = next((r for r in rows if (r["law"], r["scenario"])
                == STEADY_ROW), None)
    lines = ["", "## Steady residual of (a) under the constant d", ""]
    if row is None or row["steady_residual_sim_q1"] is None:
        return lines + ["*not available: no harmonic-residual check in this "
                        "run (manipctl.linear missing, or d = 0).*"]
    T = row["steady_run_t_final"]
    lines += [
        "The 'max e last 2 s' of the (a) / constant-d row above is taken "
        f"{_cell(row['t_final'], 4)} s after a start from rest and still "
        "contains the decaying transient. The steady residual is measured "
        "instead on a run started on the reference and "
        f"{_cell(T, 4)} s long (manipctl.linear.harmonic_residual_check): "
        "amplitude max |q~_i| over its last reference period (2 pi s), "
        "against eq. 6's linear prediction (its frequency response applied "
        "to the harmonics of delta = D(q_d)^-1 d; eq. 7 predicts 0). "
        "Relative difference = (predicted - simulated) / simulated. The same "
        "numbers are the `steady_*` columns of [metrics.csv](metrics.csv).",
        ""]
    lines += _md_table(
        ["joint", "steady residual, simulated (rad)",
         "linear prediction (rad)", "relative difference"],
        [[i, row[f"steady_residual_sim_q{i}"],
          row[f"steady_residual_pred_q{i}"],
          row[f"steady_residual_rel_q{i}"]] for i in (1, 2)])
    return lines


def results_markdown(rows, checks, stability, settings, labels=None):
    """The comparison, checks and stability tables as one Markdown page.

    Parameters
    ----------
    rows : list of dict
        The comparison table.
    checks : list of dict
        Linear-vs-nonlinear checks.
    stability : list of dict
        Routh verdicts.
    settings : dict
        The run's settings.
    labels : dict, optional
        Law name -> label (each law's
        :attr:`~manipctl.laws.ControlLaw.label`); default: the paper's laws'
        labels, the name for any other law.

    Returns
    -------
    str
    """
    labels = dict(CONTROLLER_LABELS, **(labels or {}))
    d = settings["disturbance"]
    lines = ["# Results", ""]
    if settings.get("quick"):
        lines += ["> **Quick run** (`--quick`): short horizons, for smoke "
                  "tests only.", ""]
    lines += [
        "Every controller with its default gains on the reference of eq. 22, "
        "the arm starting at rest at q = (0, 0). Scenarios: `paper` "
        f"(d = 0), `disturbance` (d = ({d[0]:g}, {d[1]:g}) N m), `payload` "
        f"({settings['payload']:g} kg at the tip, unknown to the controller).",
        "",
        "## Comparison", "",
        "Columns: max |q~_i| over the last 2 s (rad); RMS error "
        "sqrt(1/T int ||q~||^2 dt) (rad); peak |u_i| (N m); control energy "
        "int ||u||^2 dt (N^2 m^2 s); chattering = total variation of u per "
        "second on the 1 kHz output grid (N m/s); for (b) the final d_hat "
        "(N m) and max |d_hat - d| (not for the payload, which has no single "
        "true d). CSV: [metrics.csv](metrics.csv); JSON: "
        "[results.json](results.json).", ""]
    header = ["law", "scenario", "T (s)", "max e1 last 2 s",
              "max e2 last 2 s", "RMS e", "peak u1", "peak u2", "energy",
              "chattering", "d_hat1(T)", "d_hat2(T)", "d_hat err", "diverged"]
    lines += _md_table(header, [
        [labels.get(r["law"], r["law"]),
         SCENARIO_LABELS[r["scenario"]], r["t_final"],
         r["max_err_last2_q1"], r["max_err_last2_q2"], r["rms_error"],
         r["peak_u1"], r["peak_u2"], r["control_energy"], r["chattering"],
         r["dhat1_final"], r["dhat2_final"], r["dhat_error"],
         (f"yes, at t = {_cell(r['t_diverged'], 4)} s"
          if r["diverged"] and r.get("t_diverged") is not None
          else r["diverged"])]
        for r in rows])
    lines += _steady_section(rows)
    lines += ["", "## Linear analysis against the nonlinear simulation", "",
              "From `manipctl.linear` (CSV: [linear-checks.csv]"
              "(linear-checks.csv)).", ""]
    if checks and not checks[0].get("available", True):
        lines.append(f"*{checks[0]['note']}*")
    else:
        lines += _md_table(["check", "law", "quantity", "predicted",
                            "simulated", "difference", "agreement"],
                           [[c[k] for k in _CHECK_COLUMNS] for c in checks])
    lines += ["", "## Stability of the gain sets (Routh, pole placement)", "",
              "From `manipctl.design` (CSV: [stability.csv](stability.csv)).",
              ""]
    srows = []
    for s in stability:
        if not s.get("available", True):
            srows.append([s["law"], s["note"], "", "", "", "", ""])
        else:
            srows.append([s["law"], s["polynomial"],
                          s["coefficients"], s["first_column"],
                          s["sign_changes"], s["classification"],
                          s["placement"]])
    lines += _md_table(["law", "polynomial", "coefficients",
                        "Routh first column", "sign changes", "verdict",
                        "pole placement"], srows)
    return "\n".join(lines) + "\n"


def index_markdown(files, figures, animations, settings):
    """The index page linking every output.

    Parameters
    ----------
    files : list of (str, str)
        ``(relative path, description)`` of the tables and pages.
    figures : list of (str, str)
        ``(relative stem, caption)`` of each figure (its PNG exists, and
        its PDF if ``settings["pdf"]``).
    animations : list of (str, str)
        ``(relative path, caption)`` of each GIF.
    settings : dict
        The run's settings.

    Returns
    -------
    str
    """
    d = settings["disturbance"]
    lines = ["# manipctl reproduce", "",
             "The evaluation of Aminzadeh Ghavifekr et al., *Evaluation of "
             "three nonlinear control methods to reject the constant bounded "
             "disturbance for robotic manipulators*, regenerated and "
             "extended by `manipctl reproduce"
             + (" --quick" if settings.get("quick") else "") + "`.", "",
             f"Disturbance scenario d = ({d[0]:g}, {d[1]:g}) N m; payload "
             f"scenario {settings['payload']:g} kg.", "",
             "## Tables and pages", ""]
    lines += [f"- [{p}]({p}): {desc}" for p, desc in files]
    lines += ["", "## Figures", ""]
    if not settings.get("pdf"):
        lines += ["Each figure is a PNG; `manipctl reproduce --pdf` also "
                  "writes a PDF of each.", ""]
    for stem, caption in figures:
        png, pdf = stem + ".png", stem + ".pdf"
        lines += [f"### {caption}", "", f"![{caption}]({png})", ""]
        if settings.get("pdf"):
            lines += [f"[PNG]({png}) | [PDF]({pdf})", ""]
    lines += ["## Animations", ""]
    for path, caption in animations:
        lines += [f"### {caption}", "", f"![{caption}]({path})", ""]
    return "\n".join(lines).rstrip("\n") + "\n"


def summary_text(rows, checks, stability, out, n_files, settings):
    """The one-screen summary printed on stdout.

    Parameters
    ----------
    rows : list of dict
        The comparison table.
    checks : list of dict
        Linear-vs-nonlinear checks.
    stability : list of dict
        Routh verdicts.
    out : str
        The output folder, as given.
    n_files : int
        Number of files written.
    settings : dict
        The run's settings.

    Returns
    -------
    str
    """
    d = settings["disturbance"]
    n_laws = len(dict.fromkeys(r["law"] for r in rows))
    w = max([18] + [len(r["law"]) + 1 for r in rows])
    lines = [f"manipctl reproduce{' --quick' if settings.get('quick') else ''}:"
             f" {n_laws} laws x 3 scenarios (d = ({d[0]:g}, {d[1]:g}) N m, "
             f"payload {settings['payload']:g} kg)",
             f"{'law':<{w}}{'scenario':<13}{'T':>4} {'max|e| last2':>12}"
             f" {'RMS e':>9} {'peak|u|':>9} {'energy':>9} {'chatter':>9}"
             f" {'|dhat-d|':>9}"]
    for r in rows:
        e = max(r["max_err_last2_q1"], r["max_err_last2_q2"])
        u = max(r["peak_u1"], r["peak_u2"])
        dh = "" if r["dhat_error"] is None else f"{r['dhat_error']:.2e}"
        flag = ""
        if r["diverged"]:
            t = r.get("t_diverged")
            flag = "  DIVERGED" + ("" if t is None else f" at t = {t:.4g} s")
        lines.append(
            f"{r['law']:<{w}}{r['scenario']:<13}{r['t_final']:>4g} "
            f"{e:>12.3e} {r['rms_error']:>9.3e} {u:>9.4g}"
            f" {r['control_energy']:>9.4g} {r['chattering']:>9.4g} {dh:>9}{flag}")
    lines.append("linear vs nonlinear:")
    for c in checks:
        if not c.get("available", True):
            lines.append(f"  {c['note']}")
        else:
            lines.append(f"  {c['name']} ({c['law']}): {c['agreement']}")
    lines.append("Routh: " + "; ".join(
        f"{s['law']} {s.get('classification') or s.get('note')}"
        for s in stability))
    placed = [s for s in stability if s.get("placement_ok") is not None]
    if placed:
        lines.append("pole placement gives back the paper's gains: " + "; ".join(
            f"{s['law']} {'yes' if s['placement_ok'] else 'NO'}"
            for s in placed))
    lines.append(f"wrote {n_files} files to {out} (open "
                 f"{os.path.join(out, 'index.md')})")
    return "\n".join(lines) + "\n"

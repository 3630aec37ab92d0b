"""The paper's figures 2-7 and the per-controller scenario overlays.

Figures are built with :mod:`manipctl.plots` (object-oriented Matplotlib, no
pyplot) and written as PNG and PDF with fixed metadata, so two runs write the
same bytes.
"""

from __future__ import annotations

import os

from ..laws.paper_kernels import CONTROLLERS
from ..plots import plot_inputs, plot_overlay, plot_states
from .scenarios import CONTROLLER_LABELS, SCENARIO_LABELS, SCENARIOS

__all__ = [
    "PAPER_FIGURES",
    "save_figure",
    "paper_figures",
    "overlay_figures",
    "figure_stems",
]

#: The paper's figure numbers: (number, controller, kind).
PAPER_FIGURES = (
    (2, "inverse-dynamics", "states"),
    (3, "inverse-dynamics", "inputs"),
    (4, "lyapunov", "states"),
    (5, "lyapunov", "inputs"),
    (6, "discontinuous", "states"),
    (7, "discontinuous", "inputs"),
)

#: Metadata that keeps the files byte-identical between runs.
_PNG_METADATA = {"Software": None}
_PDF_METADATA = {"CreationDate": None, "Producer": None, "Creator": None}


def save_figure(fig, stem, dpi=110):
    """Write `fig` as ``stem.png`` and ``stem.pdf`` with fixed metadata.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    stem : str or os.PathLike
        Path without extension.
    dpi : float
        Resolution of the PNG.

    Returns
    -------
    list of str
        The two paths written.
    """
    stem = os.fspath(stem)
    png, pdf = stem + ".png", stem + ".pdf"
    fig.savefig(png, dpi=dpi, metadata=_PNG_METADATA)
    fig.savefig(pdf, metadata=_PDF_METADATA)
    return [png, pdf]


def figure_stems(controllers=CONTROLLERS):
    """Relative paths (no extension) of every figure, in index order.

    Parameters
    ----------
    controllers : sequence of str
        Controllers included.

    Returns
    -------
    list of (str, str)
        ``(stem, caption)`` pairs, paths relative to the output folder.
    """
    out = []
    for num, ctrl, kind in PAPER_FIGURES:
        if ctrl in controllers:
            out.append((_paper_stem(num, ctrl, kind),
                        f"Fig. {num}: {kind} of {CONTROLLER_LABELS[ctrl]}, "
                        "d = 0"))
    for ctrl in controllers:
        for quantity in _overlay_quantities(ctrl):
            out.append((_overlay_stem(ctrl, quantity),
                        f"{CONTROLLER_LABELS[ctrl]}: {quantity} under the "
                        "three scenarios"))
    return out


def _paper_stem(num, ctrl, kind):
    return os.path.join("figures", f"fig{num}-{ctrl}-{kind}")


def _overlay_stem(ctrl, quantity):
    return os.path.join("figures", f"overlay-{ctrl}-{quantity}")


def _overlay_quantities(ctrl):
    return ("error", "u", "dhat") if ctrl == "lyapunov" else ("error", "u")


def paper_figures(result, outdir, number_states, number_inputs):
    """The paper's states and inputs figures for one controller, d = 0.

    Parameters
    ----------
    result : SimulationResult
        The controller's ``paper`` run.
    outdir : str or os.PathLike
        Output folder (figures go to ``outdir/figures``).
    number_states, number_inputs : int
        The paper's figure numbers (2 and 3, 4 and 5, or 6 and 7).

    Returns
    -------
    list of str
        Paths written.
    """
    ctrl = result.controller
    gains = ", ".join(f"{k} = {v:g}" for k, v in result.gains.items())
    written = []
    fig = plot_states(result, title=(
        f"Fig. {number_states}: states, {CONTROLLER_LABELS[ctrl]} "
        f"({gains}), d = (0, 0)"))
    written += save_figure(fig, os.path.join(
        outdir, _paper_stem(number_states, ctrl, "states")))
    fig = plot_inputs(result, title=(
        f"Fig. {number_inputs}: control inputs, {CONTROLLER_LABELS[ctrl]} "
        f"({gains}), d = (0, 0)"))
    written += save_figure(fig, os.path.join(
        outdir, _paper_stem(number_inputs, ctrl, "inputs")))
    return written


def overlay_figures(results, outdir, disturbance, payload):
    """Error, torque (and for (b) d_hat) of one controller under the three scenarios.

    Parameters
    ----------
    results : dict
        Scenario name -> SimulationResult of one controller, for every
        scenario of :data:`~manipctl.reproduce.scenarios.SCENARIOS`.
    outdir : str or os.PathLike
        Output folder (figures go to ``outdir/figures``).
    disturbance : sequence of 2 floats
        The disturbance of the ``disturbance`` scenario, for the legend.
    payload : float
        The payload of the ``payload`` scenario, for the legend.

    Returns
    -------
    list of str
        Paths written.
    """
    runs = [results[s] for s in SCENARIOS]
    ctrl = runs[0].controller
    labels = [SCENARIO_LABELS["paper"],
              f"d = ({disturbance[0]:g}, {disturbance[1]:g}) N m",
              f"payload {payload:g} kg (unknown)"]
    written = []
    for quantity in _overlay_quantities(ctrl):
        fig = plot_overlay(runs, labels=labels, quantity=quantity,
                           title=f"{CONTROLLER_LABELS[ctrl]}: {quantity}")
        written += save_figure(fig, os.path.join(
            outdir, _overlay_stem(ctrl, quantity)))
    return written

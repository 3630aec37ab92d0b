"""The paper's figures 2-7 and the per-controller scenario overlays.

Labels come from each law (:attr:`~manipctl.laws.ControlLaw.label`) and the
overlaid quantities from its states (a law with a disturbance estimate
``dhat`` gets a third overlay of it), so any law gets its overlays.

Figures are built with :mod:`manipctl.plots` (through pyplot, so that
they display in scripts and notebooks), written as PNG and PDF with fixed
metadata, so two runs write the same bytes, and closed once saved.
"""

from __future__ import annotations

import os

from ..laws import PAPER_LAWS, get_law
from ..plots import gain_text, plot_inputs, plot_overlay, plot_states
from .scenarios import SCENARIO_LABELS, SCENARIOS

__all__ = [
    "PAPER_FIGURES",
    "save_figure",
    "paper_figures",
    "overlay_figures",
    "figure_stems",
    "overlay_quantities",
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


def save_figure(fig, stem, dpi=110, *, root=None):
    """Write `fig` as ``stem.png`` and ``stem.pdf`` with fixed metadata.

    Each file is written atomically (:func:`manipctl._io.savefig`: a
    temporary file in the same folder, then renamed), so an interruption
    never leaves a truncated image, even over one of an earlier run.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    stem : str or os.PathLike
        Path without extension.
    dpi : float
        Resolution of the PNG.
    root : str or os.PathLike, optional
        The output folder the files must stay inside (a symlinked folder
        leading out of it is refused).

    Returns
    -------
    list of str
        The two paths written.
    """
    from .._io import savefig
    stem = os.fspath(stem)
    png, pdf = stem + ".png", stem + ".pdf"
    try:
        savefig(fig, png, format="png", dpi=dpi, metadata=_PNG_METADATA,
                root=root)
        # the layout is computed once, for the PNG; the PDF reuses it.  No
        # layout engine at all (not the "none" placeholder, which still makes
        # savefig draw the whole figure once more before printing): the PDF
        # is the same bytes at a third of the cost
        fig.set_layout_engine(None)
        savefig(fig, pdf, format="pdf", metadata=_PDF_METADATA, root=root)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)
    return [png, pdf]


def figure_stems(controllers=PAPER_LAWS):
    """Relative paths (no extension) of every figure, in index order.

    Parameters
    ----------
    controllers : sequence of (str or ControlLaw)
        Laws included (names or law objects); the paper's figures 2-7 are
        listed for those of the paper's laws among them.

    Returns
    -------
    list of (str, str)
        ``(stem, caption)`` pairs, paths relative to the output folder.
    """
    laws = [get_law(c) for c in controllers]
    names = [law.name for law in laws]
    out = []
    for num, ctrl, kind in PAPER_FIGURES:
        if ctrl in names:
            out.append((_paper_stem(num, ctrl, kind),
                        f"Fig. {num}: {kind} of {get_law(ctrl).label}, "
                        "d = 0"))
    for law in laws:
        for quantity in overlay_quantities(law):
            out.append((_overlay_stem(law.name, quantity),
                        f"{law.label}: {quantity} under the three scenarios"))
    return out


def _paper_stem(num, ctrl, kind):
    return os.path.join("figures", f"fig{num}-{ctrl}-{kind}")


def _overlay_stem(ctrl, quantity):
    return os.path.join("figures", f"overlay-{ctrl}-{quantity}")


def overlay_quantities(law):
    """The quantities overlaid for `law`: error and torque, and ``dhat`` if
    the law estimates the disturbance (has a state named ``dhat``).

    Parameters
    ----------
    law : ControlLaw

    Returns
    -------
    tuple of str
    """
    return ("error", "u") + (("dhat",) if "dhat" in law.states else ())


def paper_figures(result, outdir, number_states, number_inputs, label=None):
    """The paper's states and inputs figures for one controller, d = 0.

    Parameters
    ----------
    result : SimulationResult
        The controller's ``paper`` run.
    outdir : str or os.PathLike
        Output folder (figures go to ``outdir/figures``).
    number_states, number_inputs : int
        The paper's figure numbers (2 and 3, 4 and 5, or 6 and 7).
    label : str, optional
        The law's label (default: that of the registered law of the run).

    Returns
    -------
    list of str
        Paths written.
    """
    ctrl = result.controller
    label = label or get_law(ctrl).label
    gains = gain_text(result.gains)
    written = []
    fig = plot_states(result, title=(
        f"Fig. {number_states}: states, {label} "
        f"({gains}), d = (0, 0)"))
    written += save_figure(fig, os.path.join(
        outdir, _paper_stem(number_states, ctrl, "states")), root=outdir)
    fig = plot_inputs(result, title=(
        f"Fig. {number_inputs}: control inputs, {label} "
        f"({gains}), d = (0, 0)"))
    written += save_figure(fig, os.path.join(
        outdir, _paper_stem(number_inputs, ctrl, "inputs")), root=outdir)
    return written


_QUANTITY_TITLES = {"error": "tracking error", "u": "control torque",
                    "dhat": "disturbance estimate"}


def overlay_figures(results, outdir, disturbance, payload, law=None):
    """Error, torque (and d_hat, if estimated) of one law under the three scenarios.

    Parameters
    ----------
    results : dict
        Scenario name -> SimulationResult of one controller, for every
        scenario of :data:`~manipctl.reproduce.scenarios.SCENARIOS`.
    outdir : str or os.PathLike
        Output folder (figures go to ``outdir/figures``).
    disturbance : sequence of n floats
        The disturbance of the ``disturbance`` scenario, for the legend.
    payload : float
        The payload of the ``payload`` scenario, for the legend.
    law : str or ControlLaw, optional
        The law of the runs or its spec (``FILE.py:NAME``, ...; default: the
        registered law of the runs' name).

    Returns
    -------
    list of str
        Paths written.
    """
    runs = [results[s] for s in SCENARIOS]
    law = get_law(law if law is not None else runs[0].controller)
    ctrl = law.name
    labels = [SCENARIO_LABELS["paper"],
              "d = (" + ", ".join(f"{v:g}" for v in disturbance) + ") N m",
              f"payload {payload:g} kg (unknown)"]
    written = []
    for quantity in overlay_quantities(law):
        fig = plot_overlay(runs, labels=labels, quantity=quantity,
                           title=f"{law.label} ({gain_text(runs[0].gains)})"
                                 f": {_QUANTITY_TITLES.get(quantity, quantity)}")
        written += save_figure(fig, os.path.join(
            outdir, _overlay_stem(ctrl, quantity)), root=outdir)
    return written

"""The paper's figures 2-7 and the per-controller scenario overlays.

Labels come from each law (:attr:`~manipctl.laws.ControlLaw.label`) and the
overlaid quantities from its states (a law with a disturbance estimate
``dhat`` gets a third overlay of it), so any law gets its overlays.

Figures are built with :mod:`manipctl.plots` (through pyplot, so that
they display in scripts and notebooks), laid out with fixed margins computed
from their content (:func:`fixed_layout`: the constrained layout engine
measured every text twice more), written as PNG (and PDF when asked:
``reproduce --pdf``; a PDF costs about two thirds of its PNG) with fixed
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
    "fixed_layout",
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


def save_figure(fig, stem, dpi=110, *, root=None, pdf=False):
    """Write `fig` as ``stem.png`` (and ``stem.pdf``) with fixed metadata.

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
    pdf : bool
        Write the PDF too (default False: PNG only, as ``reproduce``).

    Returns
    -------
    list of str
        The paths written (PNG, then PDF).
    """
    from .._io import savefig
    stem = os.fspath(stem)
    png = stem + ".png"
    written = [png]
    try:
        savefig(fig, png, format="png", dpi=dpi, metadata=_PNG_METADATA,
                root=root)
        if pdf:
            # the layout is computed once, for the PNG; the PDF reuses it.
            # No layout engine at all (not the "none" placeholder, which
            # still makes savefig draw the whole figure once more before
            # printing): the PDF is the same bytes at a third of the cost
            fig.set_layout_engine(None)
            written.append(stem + ".pdf")
            savefig(fig, written[-1], format="pdf", metadata=_PDF_METADATA,
                    root=root)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)
    return written


#: Fixed layout (inches): a text line of a legend, the suptitle band, the
#: bottom band (tick labels and x label), the right margin, and the room
#: of the y label beside its tick labels.
_LEGEND_LINE, _TITLE_BAND, _BOTTOM, _RIGHT, _YLABEL = 0.19, 0.38, 0.50, 0.10, 0.30


def fixed_layout(fig):
    """Replace the constrained layout of a grid of axes by fixed margins.

    The margins are computed from what the figure holds -- the rows of each
    legend above an axes, the widest y tick label (from the axis' own
    locator and formatter) -- without drawing it: constrained layout draws
    every text twice more to measure it, a third of a figure's cost.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure of :mod:`manipctl.plots` (one grid of axes, legends above
        the axes, a suptitle).

    Returns
    -------
    matplotlib.figure.Figure
        `fig`, laid out.
    """
    import math
    axes = [a for a in fig.axes if a.get_subplotspec() is not None]
    if not axes:
        return fig
    nr, nc = axes[0].get_subplotspec().get_gridspec().get_geometry()
    width, height = fig.get_size_inches()
    rows = [0] * nr
    for ax in axes:
        leg = ax.get_legend()
        if leg is not None:
            r = ax.get_subplotspec().rowspan.start
            rows[r] = max(rows[r], math.ceil(len(leg.get_texts())
                                             / max(leg._ncols, 1)))
    fig.set_layout_engine(None)
    top = _TITLE_BAND + _LEGEND_LINE * rows[0]
    hgap = max([_LEGEND_LINE * r + 0.18 for r in rows[1:]], default=0.0)
    ah = (height - top - _BOTTOM - (nr - 1) * hgap) / nr

    def place(left):
        wgap = max(left[1:], default=0.0) + _RIGHT
        aw = (width - left[0] - _RIGHT - (nc - 1) * wgap) / nc
        fig.subplots_adjust(left=left[0] / width, right=1 - _RIGHT / width,
                            bottom=_BOTTOM / height, top=1 - top / height,
                            wspace=wgap / aw, hspace=hgap / ah if nr > 1 else 0)

    # the heights are final now, so are the y ticks (their number follows
    # the axes' height): then the room their labels need on the left
    place([0.8] * nc)
    left = [0.0] * nc
    for ax in axes:
        c = ax.get_subplotspec().colspan.start
        left[c] = max(left[c], _left_room(ax))
    place(left)
    return fig


def _left_room(ax):
    """Inches left of `ax` that its y tick labels and y label take."""
    from matplotlib import rcParams
    from matplotlib.font_manager import FontProperties
    lo, hi = sorted(ax.get_ylim())
    locs = [v for v in ax.yaxis.get_major_locator().tick_values(lo, hi)
            if lo - 1e-9 * (hi - lo) <= v <= hi + 1e-9 * (hi - lo)]
    labels = ax.yaxis.get_major_formatter().format_ticks(locs) or [""]
    size = FontProperties(size=rcParams["ytick.labelsize"]).get_size_in_points()
    # DejaVu Sans digits, sign and point: at most 0.64 em wide
    chars = max(len(t) for t in labels)
    return (chars * 0.64 * size + rcParams["ytick.major.size"]
            + rcParams["ytick.major.pad"]) / 72.0 + _YLABEL


def figure_stems(controllers=PAPER_LAWS, paper=True):
    """Relative paths (no extension) of every figure, in index order.

    Parameters
    ----------
    controllers : sequence of (str or ControlLaw)
        Laws included (names or law objects); the paper's figures 2-7 are
        listed for those of the paper's laws among them.
    paper : bool
        List the paper's figures 2-7 (False: the overlays only, as the
        n-link and spatial evaluations write).

    Returns
    -------
    list of (str, str)
        ``(stem, caption)`` pairs, paths relative to the output folder.
    """
    laws = [get_law(c) for c in controllers]
    names = [law.name for law in laws]
    out = []
    for num, ctrl, kind in PAPER_FIGURES:
        if paper and ctrl in names:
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


def paper_figures(result, outdir, number_states, number_inputs, label=None,
                  *, pdf=False):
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
    pdf : bool
        Write a PDF of each figure besides its PNG.

    Returns
    -------
    list of str
        Paths written.
    """
    ctrl = result.controller
    label = label or get_law(ctrl).label
    gains = gain_text(result.gains)
    written = []
    fig = fixed_layout(plot_states(result, title=(
        f"Fig. {number_states}: states, {label} "
        f"({gains}), d = (0, 0)")))
    written += save_figure(fig, os.path.join(
        outdir, _paper_stem(number_states, ctrl, "states")), root=outdir,
        pdf=pdf)
    fig = fixed_layout(plot_inputs(result, title=(
        f"Fig. {number_inputs}: control inputs, {label} "
        f"({gains}), d = (0, 0)")))
    written += save_figure(fig, os.path.join(
        outdir, _paper_stem(number_inputs, ctrl, "inputs")), root=outdir,
        pdf=pdf)
    return written


_QUANTITY_TITLES = {"error": "tracking error", "u": "control torque",
                    "dhat": "disturbance estimate"}


def overlay_figures(results, outdir, disturbance, payload, law=None, *,
                    pdf=False):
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
    pdf : bool
        Write a PDF of each figure besides its PNG.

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
        fig = fixed_layout(plot_overlay(
            runs, labels=labels, quantity=quantity,
            title=f"{law.label} ({gain_text(runs[0].gains)})"
                  f": {_QUANTITY_TITLES.get(quantity, quantity)}"))
        written += save_figure(fig, os.path.join(
            outdir, _overlay_stem(ctrl, quantity)), root=outdir, pdf=pdf)
    return written

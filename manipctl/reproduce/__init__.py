"""``manipctl reproduce``: the paper's evaluation, regenerated and extended.

:func:`reproduce` runs the controller x scenario matrix
(:mod:`~manipctl.reproduce.scenarios`), measures each run
(:mod:`~manipctl.reproduce.metrics`), collects the linear-analysis and
design verdicts (:mod:`~manipctl.reproduce.analysis`), draws the paper's
figures 2-7 and the overlays (:mod:`~manipctl.reproduce.figures`), animates
the arm (:mod:`~manipctl.reproduce.animation`), writes the errata page
(:mod:`~manipctl.reproduce.errata`) and the tables and index
(:mod:`~manipctl.reproduce.report`).
"""

from .metrics import compute_metrics
from .run import DEFAULT_OUT, ReproduceResult, prepare_output, reproduce
from .scenarios import (DEFAULT_DISTURBANCE, DEFAULT_PAYLOAD, SCENARIOS,
                        RunSpec, make_spec, run_scenario, run_spec,
                        scenario_matrix)

__all__ = [
    "reproduce", "ReproduceResult", "prepare_output", "DEFAULT_OUT",
    "compute_metrics", "SCENARIOS", "DEFAULT_DISTURBANCE", "DEFAULT_PAYLOAD",
    "RunSpec", "make_spec", "run_scenario", "run_spec", "scenario_matrix",
]

"""Gain design helpers: Routh--Hurwitz arrays, pole placement, stability regions.

===================================  ==============================================
:func:`routh_array`                  Routh array, counts, special cases, conditions
:class:`RouthArray`                  its result object (text / LaTeX / HTML / dict)
:func:`routh_verdict`                the one exact verdict every caller uses
:func:`law_routh_array`              symbolic Routh array of a law's declared polynomial
:func:`declared_stability_check`     a law's declared conditions against Routh
:func:`parse_polynomial`             safe parser (no eval) for text polynomials
:func:`gains_from_poles`             eq. 6 poles -> kd, kp, ki of controller (a)
:func:`poles_from_spec`              zeta/wn, settling time/overshoot, prototypes
:func:`lyapunov_gains_from_poles`    kd, ki, lam of controller (b) at q*
:func:`verify_gains`                 Routh + nonlinear simulation of a gain set
:func:`place_gains`                  any law with a linear model: gains from poles
:func:`verify_law_gains`             any law: Routh on its polynomial + simulation
:func:`plot_stability_region`        Routh region in a gain plane, simulated points
:func:`joint_loop`                   a joint's loop broken at the arm's input
:class:`MarginsResult`               margins per joint (``manipctl.margins``)
:func:`margin_map`                   MIMO disk margin, S and T over operating points
:class:`MarginMap`                   its result (``manipctl.margin_map``)
:class:`TuneResult`                  gains tuned by simulation (``manipctl.tune``)
:func:`tune_config`                  the same from a tuning file
===================================  ==============================================
"""

from .margin_map import MarginMap, margin_map, operating_loop
from .margins import MarginsResult, joint_loop, loop_transfer, mimo_disk_margin
from .placement import (GainReport, gains_from_poles, lyapunov_characteristic_polynomial,
                        lyapunov_closed_loop_poles, lyapunov_gains_from_poles,
                        place_gains, poles_from_gains, poles_from_spec, verify_gains,
                        verify_law_gains)
from .polyparse import (parse_coefficients, parse_complex, parse_expression, parse_number,
                        parse_polynomial)
from .region import classify_gain_points, plot_stability_region, stability_region_grid
from .tune import TuneResult, load_tune, parse_tune, settling_time, tune_config
from .routh import (EPSILON, RouthArray, declared_stability_check, law_routh_array,
                    routh_array, routh_verdict)

__all__ = [
    "routh_array", "routh_verdict", "RouthArray", "EPSILON",
    "law_routh_array", "declared_stability_check",
    "parse_polynomial", "parse_expression", "parse_number", "parse_complex",
    "parse_coefficients",
    "gains_from_poles", "poles_from_gains", "poles_from_spec",
    "lyapunov_gains_from_poles", "lyapunov_characteristic_polynomial",
    "lyapunov_closed_loop_poles", "verify_gains", "GainReport",
    "place_gains", "verify_law_gains",
    "stability_region_grid", "classify_gain_points", "plot_stability_region",
    "MarginsResult", "joint_loop", "loop_transfer", "mimo_disk_margin",
    "margin_map", "MarginMap", "operating_loop",
    "TuneResult", "tune_config", "parse_tune", "load_tune", "settling_time",
]

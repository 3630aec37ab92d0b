"""The uncontrolled arm: free motion, with an energy-conservation health check.

With ``u = d = 0`` the arm is a conservative system, so its total energy is a
first integral.  A simulation that drifts in energy beyond a tolerance is
numerically suspect, and :func:`simulate_free` says so with a warning.
"""

from __future__ import annotations

import warnings

import control as ct
import math

import numpy as np
from scipy.integrate import solve_ivp

from ..model.two_link import ArmParams, total_energy
from .block import arm_system
from .._compat import bound_functions
from ._bounds import Budget, WorkLimit
from .._validate import real_number, real_vector
from ..errors import ManipctlWarning, SimulationError

__all__ = ["simulate_free"]


def simulate_free(arm=None, initial_state=(0.5, -0.3, 0.0, 0.0), t_final=5.0,
                  rtol=1e-9, atol=1e-11, energy_tol=1e-6, n_points=501,
                  max_rhs_evals=2_000_000, max_wall_time=None):
    """Simulate the unforced arm (``u = d = 0``) and check energy conservation.

    Parameters
    ----------
    arm : ArmParams, optional
        The arm (default Table I).
    initial_state : sequence of 4 floats
        ``(q1, q2, dq1, dq2)`` at t = 0.
    t_final : float
        Simulated time in s.
    rtol, atol : float
        Solver tolerances (RK45).
    energy_tol : float
        Largest acceptable energy drift, relative to ``max(1 J, |E(0)|)``.
    n_points : int
        Number of output points.
    max_rhs_evals, max_wall_time : int, float
        Work bounds, as for :func:`manipctl.simulate`.

    Returns
    -------
    control.TimeResponseData
        The arm's response, with two extra attributes: ``energy`` (J, one
        value per output time) and ``energy_drift`` (max relative drift).

    Warns
    -----
    ManipctlWarning
        If the energy drift exceeds `energy_tol`.

    Raises
    ------
    SimulationError
        If the solver fails or a work bound is exceeded.
    """
    if arm is None:
        arm = ArmParams()
    if not isinstance(arm, ArmParams):
        raise TypeError(f"arm must be an ArmParams, got {type(arm).__name__}")
    x0 = real_vector("initial_state", initial_state, 4)
    t_final = real_number("t_final", t_final, positive=True)
    rtol = real_number("rtol", rtol, positive=True)
    atol = real_number("atol", atol, positive=True)
    energy_tol = real_number("energy_tol", energy_tol, positive=True)
    if isinstance(n_points, bool) or not isinstance(n_points, int) \
            or n_points < 2:
        raise ValueError(f"n_points must be an integer >= 2, got {n_points!r}")
    # no wall-clock bound unless asked for: whether a run succeeds must not
    # depend on the machine's load (the work bound is max_rhs_evals)
    max_wall_time = (math.inf if max_wall_time is None else
                     real_number("max_wall_time", max_wall_time, positive=True))
    if isinstance(max_rhs_evals, bool) or not isinstance(max_rhs_evals, int) \
            or max_rhs_evals <= 0:
        raise ValueError(
            f"max_rhs_evals must be a positive integer, got {max_rhs_evals!r}")
    T = np.linspace(0.0, t_final, n_points)
    plant = arm_system(arm)
    plant_rhs, _ = bound_functions(plant)
    zero = np.zeros(4)
    budget = Budget(max_rhs_evals, max_wall_time, t_final)

    def rhs(t, x):
        budget.tick(t)
        return plant_rhs(t, x, zero)

    try:
        sol = solve_ivp(rhs, (0.0, t_final), x0, t_eval=T, rtol=rtol,
                        atol=atol)
    except WorkLimit as exc:
        raise SimulationError(f"free-motion simulation {exc}") from None
    if sol.status != 0:
        raise SimulationError(f"free-motion simulation failed: {sol.message}")
    x = sol.y
    resp = ct.TimeResponseData(
        sol.t, x, x, np.zeros((4, sol.t.size)),
        output_labels=plant.output_labels, state_labels=plant.state_labels,
        input_labels=plant.input_labels, title="free motion", sysname="arm",
        success=True, message=sol.message)
    energy = np.array([total_energy(arm, xi[:2], xi[2:]) for xi in x.T])
    scale = max(1.0, abs(energy[0]))
    drift = float(np.max(np.abs(energy - energy[0])) / scale)
    resp.energy = energy
    resp.energy_drift = drift
    if drift > energy_tol:
        warnings.warn(
            f"energy drift {drift:.2e} of the unforced arm exceeds "
            f"energy_tol = {energy_tol:.1e}: the result is numerically suspect; "
            "tighten rtol/atol", ManipctlWarning, stacklevel=2)
    return resp

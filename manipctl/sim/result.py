"""The result of a closed-loop simulation, shared by every engine."""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np

__all__ = ["SimulationResult", "package_result", "controller_state_names"]


@dataclasses.dataclass
class SimulationResult:
    """The outcome of :func:`simulate`.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time in s.
    q, dq : ndarray, shape (2, N)
        Joint angles (rad) and velocities (rad/s) of the true arm.
    qd, dqd : ndarray, shape (2, N)
        Reference and its derivative.
    u : ndarray, shape (2, N)
        Joint torque in N m (held value for a sampled controller).
    controller_states : ndarray, shape (k, N)
        The controller's states: ``z`` for (a), ``dhat`` for (b), none for (c).
    controller_state_names : list of str
        Their names, e.g. ``['dhat1', 'dhat2']``.
    controller : str
        The law's name.
    gains : dict
        The complete gain set used.
    disturbance : ndarray, shape (2,)
        The constant disturbance (torque in N m, or delta in rad/s^2 when
        ``disturbance_mode = 'acceleration'``).
    response : control.TimeResponseData
        The same run as python-control's response object.
    diverged : bool
        True if the state bound was hit; the arrays end there.
    diverged_time : float or None
        Time at which the state bound was hit.
    nfev : int
        Right-hand-side evaluations spent.
    engine : str
        The engine that produced the result.
    message : str
        The solver's message, or why the run diverged.
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    qd: np.ndarray
    dqd: np.ndarray
    u: np.ndarray
    controller_states: np.ndarray
    controller_state_names: list
    controller: str
    gains: dict
    disturbance: np.ndarray
    response: object
    diverged: bool = False
    diverged_time: float | None = None
    nfev: int = 0
    engine: str = "block"
    message: str = ""

    @property
    def error(self):
        """Tracking error ``q - q_d`` (rad), shape (2, N)."""
        return self.q - self.qd

    @property
    def derror(self):
        """Velocity error ``q' - q_d'`` (rad/s), shape (2, N)."""
        return self.dq - self.dqd

    @property
    def dhat(self):
        """Disturbance estimate of controller (b), shape (2, N), else None."""
        if self.controller == "lyapunov":
            return self.controller_states
        return None

    def summary(self, last=2.0):
        """Headline numbers of the run.

        Parameters
        ----------
        last : float
            Length in s of the final window for the steady error.

        Returns
        -------
        dict
            ``max_abs_error_last`` (per joint, over the last `last` s),
            ``peak_abs_u`` (per joint), ``diverged``.
        """
        window = self.t >= self.t[-1] - last - 1e-12
        return {
            "max_abs_error_last": np.max(np.abs(self.error[:, window]),
                                         axis=1).tolist(),
            "peak_abs_u": np.max(np.abs(self.u), axis=1).tolist(),
            "diverged": self.diverged,
        }

    def to_csv(self, path):
        """Write the run as CSV.

        Columns ``t,q1,q2,dq1,dq2,q1_des,q2_des,u1,u2`` then the controller's
        states (``z1,z2`` or ``dhat1,dhat2``).

        Parameters
        ----------
        path : str or os.PathLike
            Destination file.

        Returns
        -------
        None
        """
        header = ["t", "q1", "q2", "dq1", "dq2", "q1_des", "q2_des",
                  "u1", "u2"] + list(self.controller_state_names)
        data = np.vstack([self.t, self.q, self.dq, self.qd, self.u,
                          self.controller_states]).T
        np.savetxt(path, data, delimiter=",", header=",".join(header),
                   comments="", fmt="%.10g")

    def plot(self, **kwargs):
        """Paper-style figure of states and errors (see :func:`manipctl.plots.plot_states`).

        Parameters
        ----------
        **kwargs
            Passed to :func:`manipctl.plots.plot_states`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plots import plot_states
        return plot_states(self, **kwargs)

    def plot_inputs(self, **kwargs):
        """Paper-style figure of the control inputs (see :func:`manipctl.plots.plot_inputs`).

        Parameters
        ----------
        **kwargs
            Passed to :func:`manipctl.plots.plot_inputs`.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from ..plots import plot_inputs
        return plot_inputs(self, **kwargs)


def controller_state_names(controller):
    """Names of a law's controller states in results and CSV files.

    Parameters
    ----------
    controller : str
        Controller name.

    Returns
    -------
    list of str
    """
    return {"inverse-dynamics": ["z1", "z2"],
            "lyapunov": ["dhat1", "dhat2"]}.get(controller, [])


def _stability_hint(scenario):
    """Explain a divergence by the linear verdict on the gains, if there is one."""
    if scenario.controller == "discontinuous":
        dnorm = float(np.hypot(*scenario.disturbance))
        if dnorm >= scenario.gains["kd"]:
            return (f"||d|| = {dnorm:.4g} >= kd = {scenario.gains['kd']:.4g}: "
                    "the switching gain cannot dominate the disturbance "
                    "(eq. 21 needs ||d|| < kd).")
        return ("||d|| < kd, so sigma should reach zero; look at the payload "
                "(model mismatch acts as an extra disturbance) or the "
                "initial state.")
    if scenario.controller != "inverse-dynamics":
        return ("The Lyapunov analysis guarantees convergence for any "
                "positive gains of this law with a constant d; look at the "
                "payload (a configuration-dependent disturbance) or the "
                "initial state.")
    g = scenario.gains
    kd, kp, ki = g["kd"], g["kp"], g["ki"]
    from ..design.routh import routh_array
    verdict = routh_array([1.0, kd, kp, ki])
    if verdict.classification == "stable":
        return (f"Routh says s^3 + {kd:g} s^2 + {kp:g} s + {ki:g} is stable, "
                "so the divergence is nonlinear (model mismatch or a large "
                "disturbance).")
    return (f"Routh verdict on eq. 6, s^3 + {kd:g} s^2 + {kp:g} s + {ki:g}: "
            f"{verdict.classification} ({verdict.rhp} right-half-plane roots; "
            f"stability needs kd*kp > ki, here {kd * kp:g} vs {ki:g}).")


def package_result(scenario, t, x, u, nfev, engine, diverged_time=None,
                   message=""):
    """Assemble a :class:`SimulationResult` from engine arrays.

    Parameters
    ----------
    scenario : Scenario
        The run that was simulated.
    t : ndarray, shape (N,)
        Output times.
    x : ndarray, shape (4 + k, N)
        Arm states then controller states.
    u : ndarray, shape (2, N)
        Joint torques.
    nfev : int
        Right-hand-side evaluations spent.
    engine : str
        Engine name.
    diverged_time : float, optional
        Time the state bound was hit, if it was.
    message : str
        Solver message.

    Returns
    -------
    SimulationResult
    """
    qd, dqd, _ = scenario.reference.sample(t)
    names = controller_state_names(scenario.controller)
    if diverged_time is not None:
        message = (f"diverged: a state left +-{scenario.state_bound:g} at "
                   f"t = {diverged_time:.6g} s. {_stability_hint(scenario)}")
    d = scenario.disturbance
    inputs = np.repeat(d[:, None], t.size, axis=1)
    outputs = np.vstack([x[:4], qd, dqd, u])
    labels = ["q[0]", "q[1]", "dq[0]", "dq[1]", "qd[0]", "qd[1]",
              "dqd[0]", "dqd[1]", "tau[0]", "tau[1]"]
    in_labels = (["d[0]", "d[1]"] if scenario.disturbance_mode == "torque"
                 else ["delta[0]", "delta[1]"])
    response = ct.TimeResponseData(
        t, outputs, x, inputs, output_labels=labels,
        state_labels=["q1", "q2", "dq1", "dq2"] + names,
        input_labels=in_labels, title=f"{scenario.controller} closed loop",
        sysname=scenario.controller, success=True, message=message)
    return SimulationResult(
        t=t, q=x[:2], dq=x[2:4], qd=qd, dqd=dqd, u=u,
        controller_states=x[4:], controller_state_names=names,
        controller=scenario.controller, gains=dict(scenario.gains),
        disturbance=d.copy(), response=response,
        diverged=diverged_time is not None, diverged_time=diverged_time,
        nfev=nfev, engine=engine, message=message)

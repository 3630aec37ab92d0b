"""Linear predictions against the nonlinear simulation: three checks.

1. :func:`exactness_check` -- inject ``d(t) = D(q(t)) delta`` so that delta
   of eq. 4 is constant: with a perfect model the nonlinear tracking error
   *is* the linear response of eq. 6, to solver tolerance.
2. :func:`harmonic_residual_check` -- a constant torque d on the moving
   reference of eq. 22: ``delta(t) = D(q(t))^-1 d`` is periodic, so eq. 7's
   "zero final error" is not the truth.  Eq. 6's frequency response applied
   to the harmonics of delta along the reference predicts the steady
   periodic residual.
3. :func:`lyapunov_check` -- the frozen linear model of controller (b)
   (:func:`~manipctl.linear.lyapunov_linear_model`) against the nonlinear
   loop held at ``q*``, and ``d_hat(t) -> d`` on the paper's reference.

Each returns a small result object with ``predicted``, ``simulated`` and
``difference`` and a ``plot()`` that returns a
:class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import control as ct
import numpy as np

from ..model.two_link import ArmParams, mass_matrix
from ..laws import get_law
from ..errors import ManipctlWarning, SimulationError
from ..model.reference import SetPoint, as_reference
from ..sim.engine import simulate
from ..sim.scenario import MAX_OUTPUT_POINTS
from .errortf import error_final_value, error_poles, error_ss, error_tf
from .frozen import _q_star, _vec2, lyapunov_linear_model

__all__ = [
    "CheckDiverged",
    "ExactnessResult",
    "ResidualPrediction",
    "ResidualResult",
    "LyapunovResult",
    "exactness_check",
    "predict_residual",
    "harmonic_residual_check",
    "residual_run_length",
    "lyapunov_check",
]


class CheckDiverged(SimulationError):
    """The nonlinear run of a linear-vs-nonlinear check diverged.

    Valid input (a large disturbance, say) can make the nonlinear loop leave
    the simulator's state bound: the check has no comparison to make, and
    says so with the time of the divergence and the exact Routh verdict on
    the law's characteristic polynomial (a stable verdict means the
    divergence is nonlinear).  A :class:`~manipctl.SimulationError`, not a
    usage error: ``manipctl compare`` reports it and exits with status 1.

    Parameters
    ----------
    check : str
        Which check.
    t_diverged : float
        Time (s) of the divergence.
    routh : str or None
        Exact Routh verdict on the law's characteristic polynomial.
    detail : str
        The simulator's message.

    Attributes
    ----------
    check : str
        Which check (``'exactness'``, ``'residual'``, ``'lyapunov'``).
    t_diverged : float
        Time (s) at which the run left the state bound.
    routh : str or None
        Exact Routh verdict on the law's characteristic polynomial.
    detail : str
        The simulator's message.
    """

    def __init__(self, check, t_diverged, routh, detail):
        self.check, self.t_diverged, self.routh, self.detail = (
            check, float(t_diverged), routh, detail)
        super().__init__(
            f"{check} check: the nonlinear run diverged at t = {t_diverged:.4g} s "
            f"(Routh on the linear model: {routh}); {detail}")

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        return {"diverged": True, "t_diverged": self.t_diverged,
                "routh": self.routh, "message": " ".join(str(self.detail).split())}


def _raise_if_diverged(check, res, law_name, gains, **options):
    """Raise :class:`CheckDiverged` for a diverged run `res`."""
    if not res.diverged:
        return
    try:
        from ..design.routh import routh_verdict
        routh = routh_verdict(list(get_law(law_name).characteristic_polynomial(
            gains, **options)))
    except (ValueError, TypeError):  # pragma: no cover - a law without a model
        routh = None
    raise CheckDiverged(check, res.t[-1], routh, res.message)


def _engine_kw(engine):
    """simulate() keywords of a check's run on `engine`: the block engine
    integrates with DOP853 (the tight tolerances of the checks); the fast
    engine has its compiled RK45 only."""
    from ..sim.engine import ENGINES
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got "
                         f"{engine!r}")
    if engine == "block":
        return {"engine": "block", "method": "DOP853"}
    return {"engine": engine}


def _figure(nrows, ncols, figsize):
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    return fig, axes


#: Most FFT samples a period and harmonic-balance iterations a prediction
#: may use (work bounds: unbounded, ``n_samples=10**9`` ran out of memory).
MAX_SAMPLES, MAX_ITERATIONS = 2 ** 16, 100


def _int(name, value, minimum, maximum=None):
    """`value` as an integer in ``[minimum, maximum]`` (the work bound)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum \
            or (maximum is not None and value > maximum):
        allowed = (f">= {minimum}" if maximum is None
                   else f"from {minimum} to {maximum:,}")
        raise ValueError(f"{name} must be an integer {allowed}, got "
                         f"{value!r:.40}")
    return value


def _positive(name, value):
    from .._validate import real_number
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    value = real_number(name, value)  # huge ints: ValueError, not OverflowError
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value}")
    return value


def _numbers(a):
    """A short vector as text (``[0.1, -0.2]``), 3 significant digits."""
    return "[" + ", ".join(f"{float(v):.3g}" for v in np.ravel(a)) + "]"


def _short_repr(name, what, t, joints, lines):
    """A check result's repr: a few lines, as xarray prints a Dataset (the
    arrays, which would fill pages, are one attribute away)."""
    span = f"[{t[0]:.4g}, {t[-1]:.4g}] s" if np.size(t) else "no times"
    return "\n".join([f"<manipctl.{name}: {what}>",
                      f"Sizes:  joints: {joints}, times: {np.size(t)} "
                      f"over {span}"] + [f"        {line}" for line in lines])


# ---------------------------------------------------------------------------
# 1. Exactness
# ---------------------------------------------------------------------------

@dataclasses.dataclass
class ExactnessResult:
    """Nonlinear error against eq. 6 with a constant delta (exactness check).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times in s.
    predicted : ndarray, shape (2, N)
        Linear error: step response of eq. 6 times delta (or the response
        of eq. 4's state-space model from the initial error).
    simulated : ndarray, shape (2, N)
        Nonlinear ``q - q_d``.
    delta : ndarray, shape (2,)
        The constant acceleration disturbance (rad/s^2).
    initial_error : ndarray, shape (4,)
        ``(e1, e2, de1, de2)`` at t = 0.
    gains : dict
        Gains of controller (a).
    linear_response : control.TimeResponseData
        The linear prediction as python-control's response.
    rtol, atol : float
        Solver tolerances of the nonlinear run.
    """

    t: np.ndarray
    predicted: np.ndarray
    simulated: np.ndarray
    delta: np.ndarray
    initial_error: np.ndarray
    gains: dict
    linear_response: object
    rtol: float
    atol: float

    @property
    def difference(self):
        """``max |predicted - simulated|`` over time and joints (rad)."""
        return float(np.max(np.abs(self.predicted - self.simulated)))

    @property
    def scale(self):
        """``max |simulated|`` (rad), to read :attr:`difference` against."""
        return float(np.max(np.abs(self.simulated)))

    def __repr__(self):
        return _short_repr(
            "ExactnessResult", "eq. 6 vs the nonlinear loop, constant delta",
            self.t, self.simulated.shape[0],
            [f"delta {_numbers(self.delta)} rad/s^2, initial error "
             f"{_numbers(self.initial_error)}",
             f"max |predicted - simulated| {self.difference:.3g} rad "
             f"(max |error| {self.scale:.3g} rad)"])

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        return {"delta": self.delta.tolist(),
                "initial_error": self.initial_error.tolist(),
                "max_abs_difference": self.difference,
                "max_abs_error": self.scale,
                "rtol": self.rtol, "atol": self.atol}

    def plot(self):
        """Overlay of the linear and nonlinear errors, and their difference.

        Returns
        -------
        matplotlib.figure.Figure
        """
        fig, ax = _figure(2, 2, (9.0, 5.5))
        for i in range(2):
            ax[0, i].plot(self.t, self.simulated[i], label="nonlinear")
            ax[0, i].plot(self.t, self.predicted[i], "--", label="eq. 6")
            ax[0, i].set_title(f"joint {i + 1}: error (rad)")
            ax[1, i].plot(self.t, self.simulated[i] - self.predicted[i])
            ax[1, i].set_title("nonlinear - linear (rad)")
            ax[1, i].set_xlabel("t (s)")
        ax[0, 0].legend()
        fig.suptitle(f"exactness check, δ = {self.delta.tolist()}: "
                     f"max diff {self.difference:.2e} rad")
        fig.tight_layout()
        return fig


def exactness_check(delta=(0.2, -0.1), gains=None, reference=None,
                    initial_error=(0.0, 0.0, 0.0, 0.0), t_final=10.0,
                    n_points=1001, rtol=1e-10, atol=1e-12, engine="block"):
    """The nonlinear loop with constant delta obeys eq. 4 / eq. 6 exactly.

    Parameters
    ----------
    delta : array_like, shape (2,)
        Constant acceleration disturbance of eq. 4 in rad/s^2; the arm
        receives the torque ``d(t) = D(q(t)) delta``.
    gains : dict, optional
        Gains of controller (a) (default the paper's 12, 21, 10).
    reference : Reference, optional
        Reference (default eq. 22).
    initial_error : array_like, shape (4,)
        ``(e1, e2, de1, de2)`` at t = 0; the arm starts at
        ``q_d(0) + e(0)``, ``q_d'(0) + e'(0)``.  Zero (default) puts it on
        the reference, so the error is the pure step response of eq. 6.
    t_final : float
        Simulated time in s.
    n_points : int
        Number of output times.
    rtol, atol : float
        Solver tolerances of the nonlinear run.
    engine : {'block', 'fast'}
        Engine of the nonlinear run(s): the python-control block diagram
        (integrated with DOP853) or the compiled engine (its RK45); the
        same numbers to the tolerances.

    Returns
    -------
    ExactnessResult

    Notes
    -----
    With a perfect model, eq. 2-3 in eq. 1 give ``q'' = v + D(q)^-1 d`` and
    ``D(q)^-1 d = delta`` by construction, so the error obeys eq. 4 with a
    constant right-hand side exactly.  With zero initial error the linear
    prediction is :func:`control.step_response` of eq. 6 times delta;
    otherwise :func:`control.forced_response` of the third-order model
    :func:`~manipctl.linear.error_ss` from ``x0 = (w=0, e, e')`` (the
    controller's integrator starts at zero).  Note eq. 22 has
    ``q_d(0) = (0, 0.5)``, ``q_d'(0) = (0.5, 0)``: the simulator's default
    start at rest at 0 is *not* on the reference.

    Examples
    --------
    >>> from manipctl.linear import exactness_check
    >>> r = exactness_check(t_final=2.0, n_points=201)
    >>> r.difference < 1e-7
    True
    """
    g = get_law("inverse-dynamics").validate_gains(gains)
    ref = as_reference(reference)
    delta = _vec2("delta", delta)
    try:
        from .._validate import float_array
        e0 = float_array("initial_error", initial_error).reshape(-1)
    except TypeError:
        raise TypeError(f"initial_error must be 4 numbers, got "
                        f"{initial_error!r}") from None
    if e0.shape != (4,) or not np.all(np.isfinite(e0)):
        raise ValueError(f"initial_error must be 4 finite numbers, got "
                         f"{initial_error!r}")
    t_final = _positive("t_final", t_final)
    n_points = _int("n_points", n_points, 2, MAX_OUTPUT_POINTS)
    t = np.linspace(0.0, t_final, n_points)
    qd0, dqd0, _ = ref.evaluate(0.0)
    x0 = (qd0[0] + e0[0], qd0[1] + e0[1], dqd0[0] + e0[2], dqd0[1] + e0[3])
    res = simulate("inverse-dynamics", g, disturbance=delta,
                   disturbance_mode="acceleration", reference=ref,
                   initial_state=x0, t_final=t_final, t_eval=t,
                   rtol=rtol, atol=atol, **_engine_kw(engine))
    _raise_if_diverged("exactness", res, "inverse-dynamics", g)
    if np.any(e0):
        sys = error_ss(g["kd"], g["kp"], g["ki"])
        X0 = [0.0, e0[0], e0[2], 0.0, e0[1], e0[3]]
        U = np.repeat(delta[:, None], t.size, axis=1)
        lin = ct.forced_response(sys, T=t, U=U, X0=X0)
        pred = np.asarray(lin.outputs)
    else:
        G = error_tf(g["kd"], g["kp"], g["ki"])
        lin = ct.step_response(G, T=t)
        pred = np.outer(delta, np.asarray(lin.outputs).reshape(-1))
    return ExactnessResult(t=res.t, predicted=pred, simulated=res.error,
                           delta=delta, initial_error=e0, gains=g,
                           linear_response=lin, rtol=rtol, atol=atol)


# ---------------------------------------------------------------------------
# 2. Harmonic residual
# ---------------------------------------------------------------------------

@dataclasses.dataclass
class ResidualPrediction:
    """Steady periodic error predicted by eq. 6 from the harmonics of delta.

    Attributes
    ----------
    period : float
        Period of the reference (s).
    t : ndarray, shape (N,)
        Sample times over one period, ``k period / N``.
    delta : ndarray, shape (2, N)
        ``D(q)^-1 d`` sampled along the (last iterate of the) trajectory.
    coefficients : ndarray of complex, shape (2, K + 1)
        One-sided Fourier coefficients ``c_k`` of delta (``k = 0..K``):
        ``delta(t) = Re sum_k a_k c_k e^{j k w0 t}`` with ``a_0 = 1``,
        ``a_k = 2``.
    response : ndarray of complex, shape (K + 1,)
        ``G(j k w0)`` of eq. 6 (``G(0) = 0``: the zero at the origin).
    iterations : int
        Harmonic-balance refinements done (0 = first order: delta evaluated
        on the reference).
    """

    period: float
    t: np.ndarray
    delta: np.ndarray
    coefficients: np.ndarray
    response: np.ndarray
    iterations: int

    def evaluate(self, t):
        """The predicted steady error at arbitrary times.

        Parameters
        ----------
        t : array_like, shape (M,)
            Times in s (the waveform is in phase with the reference).

        Returns
        -------
        ndarray, shape (2, M)
            Error in rad.
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        k = np.arange(self.coefficients.shape[1])
        w0 = 2 * math.pi / self.period
        weights = np.where(k == 0, 1.0, 2.0)
        phasors = np.exp(1j * w0 * np.outer(k, t))  # (K+1, M)
        spec = self.coefficients * self.response * weights  # (2, K+1)
        return np.real(spec @ phasors)

    def amplitude(self, n=4096):
        """``max |e_ss|`` over one period per joint, on `n` points.

        Parameters
        ----------
        n : int
            Evaluation points over one period.

        Returns
        -------
        ndarray, shape (2,)
        """
        t = np.arange(n) * self.period / n
        return np.max(np.abs(self.evaluate(t)), axis=1)


def _delta_along(arm, q, d):
    """``D(q)^-1 d`` for each column of q."""
    return np.array([np.linalg.solve(mass_matrix(arm, q[:, k]), d)
                     for k in range(q.shape[1])]).T


def predict_residual(disturbance=(1.0, 0.5), gains=None, reference=None,
                     arm=None, n_samples=256, n_harmonics=None, iterations=0):
    """Predict the steady periodic tracking error of (a) under a constant torque.

    Parameters
    ----------
    disturbance : array_like, shape (2,)
        Constant torque disturbance d in N m.
    gains : dict, optional
        Gains of controller (a) (default the paper's).
    reference : Reference, optional
        A periodic reference (default eq. 22, period ``2 pi``).
    arm : ArmParams, optional
        The arm (default Table I); the model is assumed perfect.
    n_samples : int
        Samples of delta per period for the FFT.
    n_harmonics : int, optional
        Harmonics kept (default all below Nyquist, ``n_samples // 2 - 1``).
    iterations : int
        Harmonic-balance refinements: iterate ``delta = D(q_d + e_ss)^-1 d``.
        0 (default) is the first-order prediction, delta on the reference.

    Returns
    -------
    ResidualPrediction

    Raises
    ------
    ValueError
        If the reference is not periodic or eq. 6 is unstable for the gains.

    Notes
    -----
    Eq. 4 is linear in delta; with ``delta(t) = D(q(t))^-1 d`` periodic, the
    steady response is ``sum_k G(j k w0) c_k e^{j k w0 t}`` with ``G`` of
    eq. 6.  ``G(0) = 0``: the mean of delta (what eq. 7 sees) is rejected;
    the harmonics are not.  The first-order prediction evaluates delta on
    ``q_d``; the nonlinear truth has ``q = q_d + e``, a correction of order
    ``|d delta / d q| |e|`` relative, i.e. proportional to d.  The
    refinement removes it (it is a fixed point iteration of the exact
    periodic solution, since with a perfect model eq. 4 holds for any
    delta(t)).

    Examples
    --------
    >>> from manipctl.linear import predict_residual
    >>> p = predict_residual((1.0, 0.5))
    >>> p.amplitude().round(6).tolist()
    [0.000666, 0.000341]
    """
    g = get_law("inverse-dynamics").validate_gains(gains)
    ref = as_reference(reference)
    arm = arm or ArmParams()
    if not isinstance(arm, ArmParams):
        raise TypeError(f"arm must be an ArmParams, got {type(arm).__name__}")
    d = _vec2("disturbance", disturbance)
    n_samples = _int("n_samples", n_samples, 8, MAX_SAMPLES)
    iterations = _int("iterations", iterations, 0, MAX_ITERATIONS)
    period = ref.period
    if period is None:
        raise ValueError("the reference is not periodic (reference.period is "
                         "None): there is no steady periodic residual to "
                         "predict")
    fv = error_final_value(g["kd"], g["kp"], g["ki"])
    if not fv.valid:
        raise ValueError(f"eq. 6 is unstable for these gains: {fv.reason}")
    kmax = n_samples // 2 - 1
    if n_harmonics is not None:
        kmax = min(_int("n_harmonics", n_harmonics, 0), kmax)
    G = error_tf(g["kd"], g["kp"], g["ki"])
    w0 = 2 * math.pi / period
    k = np.arange(kmax + 1)
    # the mean of delta passes with eq. 7's DC gain: 0 with integral action,
    # 1/kp without it (the integrator pole then cancels eq. 6's zero at 0)
    H = np.array([complex(fv.value)] + [complex(G(1j * kk * w0)) for kk in k[1:]])
    t = np.arange(n_samples) * period / n_samples
    qd, _, _ = ref.sample(t)
    pred = None
    for it in range(iterations + 1):
        q = qd if pred is None else qd + pred.evaluate(t)
        delta = _delta_along(arm, q, d)
        coeffs = np.fft.rfft(delta, axis=1)[:, :kmax + 1] / n_samples
        pred = ResidualPrediction(period=period, t=t, delta=delta,
                                  coefficients=coeffs, response=H,
                                  iterations=it)
    return pred


@dataclasses.dataclass
class ResidualResult:
    """Steady residual under a constant torque: eq. 6 harmonics vs simulation.

    Attributes
    ----------
    t : ndarray, shape (M,)
        Times over the last reference period of the run (s).
    predicted_waveform, simulated_waveform : ndarray, shape (2, M)
        First-order prediction and nonlinear ``q - q_d`` on `t`.
    refined_waveform : ndarray, shape (2, M)
        Harmonic-balance prediction (``refine_iterations`` iterations).
    predicted, simulated, refined : ndarray, shape (2,)
        Amplitudes ``max |e|`` over the period (rad).
    disturbance : ndarray, shape (2,)
        The torque d (N m).
    final_value : FinalValue
        What eq. 7 predicts (0): the contrast.
    prediction : ResidualPrediction
        The first-order prediction (its harmonics, delta samples).
    t_final : float
        End of the run (s).
    transient_decayed : bool
        True iff the compared window starts at least ``30 / |Re p_slow|``
        after t = 0 (``p_slow`` the slowest pole of eq. 6): the transient
        has decayed by ``e^-30``.  False when the cap on the automatic
        `t_final` of :func:`harmonic_residual_check` binds (or a given
        `t_final` is shorter): the simulated amplitude may still contain
        transient.
    """

    t: np.ndarray
    predicted_waveform: np.ndarray
    simulated_waveform: np.ndarray
    refined_waveform: np.ndarray
    predicted: np.ndarray
    simulated: np.ndarray
    refined: np.ndarray
    disturbance: np.ndarray
    final_value: object
    prediction: ResidualPrediction
    t_final: float
    transient_decayed: bool = True

    def _relative(self, num):
        # No residual to speak of (d = 0): the ratio is undefined -> nan.
        tiny = 1e-10 * max(1.0, float(np.max(np.abs(self.disturbance))))
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.simulated > tiny, num / self.simulated,
                            np.nan)

    @property
    def difference(self):
        """Relative amplitude difference ``(predicted - simulated) / simulated``.

        ``nan`` for a joint without residual (``d = 0``).
        """
        return self._relative(self.predicted - self.simulated)

    @property
    def refined_difference(self):
        """Relative amplitude difference of the refined prediction."""
        return self._relative(self.refined - self.simulated)

    @property
    def waveform_difference(self):
        """``max |pred - sim| / max |sim|`` per joint (first order)."""
        return self._relative(np.max(np.abs(self.predicted_waveform
                                            - self.simulated_waveform),
                                     axis=1))

    def __repr__(self):
        return _short_repr(
            "ResidualResult", "steady residual: eq. 6 harmonics vs the "
            "nonlinear loop", self.t, self.simulated.shape[0],
            [f"d {_numbers(self.disturbance)} N m; amplitude predicted "
             f"{_numbers(self.predicted)}, simulated "
             f"{_numbers(self.simulated)}, refined {_numbers(self.refined)} rad",
             f"relative difference {_numbers(self.difference)} (refined "
             f"{_numbers(self.refined_difference)}); transient "
             f"{'decayed' if self.transient_decayed else 'may remain'}"])

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        def clean(a):
            return [float(v) if np.isfinite(v) else None for v in a]

        return {
            "disturbance": self.disturbance.tolist(),
            "predicted": self.predicted.tolist(),
            "simulated": self.simulated.tolist(),
            "relative_difference": clean(self.difference),
            "waveform_relative_difference": clean(self.waveform_difference),
            "refined": self.refined.tolist(),
            "refined_relative_difference": clean(self.refined_difference),
            "final_value_theorem": self.final_value.value,
            "window": [float(self.t[0]), float(self.t[-1])],
            "t_final": float(self.t_final),
            "transient_decayed": bool(self.transient_decayed),
        }

    def plot(self):
        """Predicted and simulated residual waveforms over the last period.

        Returns
        -------
        matplotlib.figure.Figure
        """
        fig, ax = _figure(1, 2, (9.0, 3.8))
        for i in range(2):
            a = ax[0, i]
            a.plot(self.t, self.simulated_waveform[i], label="nonlinear")
            a.plot(self.t, self.predicted_waveform[i], "--",
                   label="eq. 6 harmonics")
            a.plot(self.t, self.refined_waveform[i], ":",
                   label="harmonic balance")
            a.axhline(0.0, color="k", lw=0.6, label="eq. 7 (FVT)")
            a.set_title(f"joint {i + 1}: amplitude {self.simulated[i]:.3e} "
                        f"(pred. {self.difference[i]:+.2%})", fontsize=9)
            a.set_xlabel("t (s)")
            a.set_ylabel(r"$q - q_d$ (rad)")
        ax[0, 0].legend(fontsize=8)
        fig.suptitle(f"steady residual under d = {self.disturbance.tolist()} N m")
        fig.tight_layout()
        return fig


#: Transient decay required before the residual window, in time constants
#: of the slowest pole of eq. 6 (``e^-30``: below any tolerance used here).
SETTLE_TIME_CONSTANTS = 30.0
#: Shortest automatic run of :func:`harmonic_residual_check` (s); with the
#: paper's gains (slowest pole -1) the run is exactly this long.
RESIDUAL_T_MIN = 40.0
#: Longest automatic run of :func:`harmonic_residual_check` (s).
RESIDUAL_T_MAX = 2000.0


def _slowest_decay(g):
    """``-Re`` of the slowest pole of eq. 6 (<= 0 if it is not decaying)."""
    return float(-max(p.real for p in error_poles(g["kd"], g["kp"], g["ki"])))


def residual_run_length(gains=None, period=2 * math.pi):
    """Length of the run that lets the transient of eq. 6 decay, and whether it does.

    Parameters
    ----------
    gains : dict, optional
        Gains of controller (a) (default the paper's).
    period : float
        Reference period ``P`` in s (default ``2 pi``, eq. 22).

    Returns
    -------
    t_final : float
        ``max(RESIDUAL_T_MIN, P + SETTLE_TIME_CONSTANTS / |Re p_slow|)``,
        capped at :data:`RESIDUAL_T_MAX`.
    decayed : bool
        False when the cap binds: the window ``[t_final - P, t_final]``
        then starts before the transient has decayed.

    Notes
    -----
    ``p_slow`` is the pole of eq. 6 with the largest real part.  The
    paper's gains (slowest pole -1) give 40 s; ``kd = 2, kp = 1, ki = 1``
    (slowest pole about -0.12) about 256 s.

    Examples
    --------
    >>> from manipctl.linear import residual_run_length
    >>> residual_run_length()
    (40.0, True)
    """
    g = get_law("inverse-dynamics").validate_gains(gains)
    period = _positive("period", period)
    sigma = _slowest_decay(g)
    need = period + SETTLE_TIME_CONSTANTS / sigma if sigma > 0 else math.inf
    if need > RESIDUAL_T_MAX:
        return RESIDUAL_T_MAX, False
    return float(max(RESIDUAL_T_MIN, need)), True


def harmonic_residual_check(disturbance=(1.0, 0.5), gains=None,
                            reference=None, t_final=None, n_samples=256,
                            n_eval=513, refine_iterations=3, rtol=1e-9,
                            atol=1e-11, engine="block"):
    """Eq. 6's frequency response vs the nonlinear steady residual (a).

    Parameters
    ----------
    disturbance : array_like, shape (2,)
        Constant torque disturbance d in N m.
    gains : dict, optional
        Gains of controller (a) (default the paper's).
    reference : Reference, optional
        A periodic reference (default eq. 22).
    t_final : float, optional
        End of the run in s; the last period ``[t_final - P, t_final]`` is
        compared, so it must exceed the transient.  Default: chosen from
        the slowest pole of eq. 6 by :func:`residual_run_length`, ``P + 30
        / |Re p_slow|`` but at least 40 s (the paper's gains: 40 s) and at
        most 2000 s.
    n_samples : int
        FFT samples of delta per period.
    n_eval : int
        Comparison points over the last period.
    refine_iterations : int
        Harmonic-balance iterations for the refined prediction.
    rtol, atol : float
        Solver tolerances.
    engine : {'block', 'fast'}
        Engine of the nonlinear run(s): the python-control block diagram
        (integrated with DOP853) or the compiled engine (its RK45); the
        same numbers to the tolerances.

    Returns
    -------
    ResidualResult

    Warns
    -----
    ManipctlWarning
        When the automatic `t_final` is capped at 2000 s: the transient may
        not have decayed (``transient_decayed`` is then False).

    Notes
    -----
    The arm starts on the reference (perfect model, zero initial error), so
    only d excites the error.  The amplitude is ``max |q - q_d|`` over one
    period after the transient.  Eq. 7 says the error tends to 0; it
    assumes delta constant, but ``delta = D(q)^-1 d`` follows ``q2(t) =
    0.5 cos t`` (even harmonics of the reference frequency only, since
    ``D`` depends on ``cos q2``).  The remaining first-order discrepancy is
    the ``e``-dependence of ``D(q)`` (see :func:`predict_residual`); the
    refined prediction removes it.

    Examples
    --------
    >>> from manipctl.linear import harmonic_residual_check
    >>> r = harmonic_residual_check((1.0, 0.5), t_final=30.0)
    >>> bool(abs(r.difference).max() < 0.01)
    True
    """
    g = get_law("inverse-dynamics").validate_gains(gains)
    ref = as_reference(reference)
    d = _vec2("disturbance", disturbance)
    n_eval = _int("n_eval", n_eval, 3, MAX_OUTPUT_POINTS)
    first = predict_residual(d, g, ref, n_samples=n_samples)
    refined = predict_residual(d, g, ref, n_samples=n_samples,
                               iterations=refine_iterations)
    P = first.period
    if t_final is None:
        t_final, decayed = residual_run_length(g, P)
        if not decayed:
            warnings.warn(
                f"the slowest pole of eq. 6 needs more than "
                f"{RESIDUAL_T_MAX:g} s to decay by e^-30; the run is capped "
                f"at {RESIDUAL_T_MAX:g} s, so the transient may not have "
                "decayed and the simulated residual may contain it",
                ManipctlWarning, stacklevel=2)
    else:
        t_final = _positive("t_final", t_final)
        decayed = (t_final - P) * _slowest_decay(g) >= SETTLE_TIME_CONSTANTS
    if t_final <= P:
        raise ValueError(f"t_final = {t_final} must exceed the reference "
                         f"period {P:.6g} s")
    t_win = np.linspace(t_final - P, t_final, n_eval)
    t_eval = np.concatenate([[0.0], t_win])
    qd0, dqd0, _ = ref.evaluate(0.0)
    # Work bound scaled with the run (the default 2e6 covers 40 s many
    # times over; a slow gain set runs up to 50 times longer).
    res = simulate("inverse-dynamics", g, disturbance=d, reference=ref,
                   initial_state=(*qd0, *dqd0), t_final=t_final,
                   t_eval=t_eval, rtol=rtol, atol=atol, **_engine_kw(engine),
                   max_rhs_evals=int(2_000_000 * max(1.0, t_final / 40.0)))
    _raise_if_diverged("residual", res, "inverse-dynamics", g)
    sim = res.error[:, 1:]
    pred = first.evaluate(t_win)
    ref_w = refined.evaluate(t_win)
    return ResidualResult(
        t=t_win, predicted_waveform=pred, simulated_waveform=sim,
        refined_waveform=ref_w, predicted=np.max(np.abs(pred), axis=1),
        simulated=np.max(np.abs(sim), axis=1),
        refined=np.max(np.abs(ref_w), axis=1), disturbance=d,
        final_value=error_final_value(g["kd"], g["kp"], g["ki"]),
        prediction=first, t_final=t_final, transient_decayed=decayed)


# ---------------------------------------------------------------------------
# 3. Controller (b)
# ---------------------------------------------------------------------------

@dataclasses.dataclass
class LyapunovResult:
    """Frozen linear model of controller (b) against the nonlinear loop.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Times (s) of the set-point run at ``q*``.
    predicted, simulated : ndarray, shape (2, N)
        Tracking error ``q - q*``: linear step response times d, nonlinear.
    predicted_dhat, simulated_dhat : ndarray, shape (2, N)
        Disturbance estimate (N m).
    disturbance : ndarray, shape (2,)
        The torque d (N m).
    q_star : ndarray, shape (2,)
        Freezing configuration and set point.
    gains : dict
        Gains of controller (b).
    linear_response : control.TimeResponseData
        The linear model's response to the step d.
    paper_t, paper_dhat : ndarray or None
        ``d_hat(t)`` on the paper's reference (eq. 22), arm at rest at 0.
    paper_error : ndarray or None
        ``q - q_d`` of that run.
    """

    t: np.ndarray
    predicted: np.ndarray
    simulated: np.ndarray
    predicted_dhat: np.ndarray
    simulated_dhat: np.ndarray
    disturbance: np.ndarray
    q_star: np.ndarray
    gains: dict
    linear_response: object
    paper_t: np.ndarray | None = None
    paper_dhat: np.ndarray | None = None
    paper_error: np.ndarray | None = None

    @property
    def difference(self):
        """``max |predicted - simulated|`` of the error (rad)."""
        return float(np.max(np.abs(self.predicted - self.simulated)))

    @property
    def relative_difference(self):
        """:attr:`difference` over ``max |simulated|``.

        ``nan`` when there is no error to compare against (``d = 0``: the
        arm stays at ``q*``), like the inverse-dynamics residual.
        """
        scale = float(np.max(np.abs(self.simulated)))
        tiny = 1e-10 * max(1.0, float(np.max(np.abs(self.disturbance))))
        if not scale > tiny:
            return float("nan")
        return self.difference / scale

    @property
    def dhat_difference(self):
        """``max |predicted_dhat - simulated_dhat|`` (N m)."""
        return float(np.max(np.abs(self.predicted_dhat - self.simulated_dhat)))

    @property
    def paper_dhat_error(self):
        """``|d_hat(T) - d|`` per joint at the end of the paper-reference run."""
        if self.paper_dhat is None:
            return None
        return np.abs(self.paper_dhat[:, -1] - self.disturbance)

    def __repr__(self):
        return _short_repr(
            "LyapunovResult", "frozen linear model of controller (b) vs the "
            "nonlinear loop", self.t, self.simulated.shape[0],
            [f"d {_numbers(self.disturbance)} N m at q* "
             f"{_numbers(self.q_star)} rad",
             f"max |predicted - simulated| {self.difference:.3g} rad "
             f"(relative {self.relative_difference:.3g}); d_hat "
             f"{self.dhat_difference:.3g} N m"])

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        out = {
            "disturbance": self.disturbance.tolist(),
            "q_star": self.q_star.tolist(),
            "max_abs_error_simulated": float(np.max(np.abs(self.simulated))),
            "max_abs_error_difference": self.difference,
            "relative_error_difference": (
                None if math.isnan(self.relative_difference)
                else self.relative_difference),
            "max_abs_dhat_difference": self.dhat_difference,
            "dhat_final_predicted": self.predicted_dhat[:, -1].tolist(),
            "dhat_final_simulated": self.simulated_dhat[:, -1].tolist(),
        }
        if self.paper_dhat is not None:
            out["paper_reference"] = {
                "t_final": float(self.paper_t[-1]),
                "dhat_final": self.paper_dhat[:, -1].tolist(),
                "dhat_error": self.paper_dhat_error.tolist(),
            }
        return out

    def plot(self):
        """Error and d_hat overlays (linear vs nonlinear), and d_hat on eq. 22.

        Returns
        -------
        matplotlib.figure.Figure
        """
        ncols = 3 if self.paper_dhat is not None else 2
        fig, ax = _figure(2, ncols, (4.0 * ncols, 5.5))
        for i in range(2):
            ax[i, 0].plot(self.t, self.simulated[i], label="nonlinear")
            ax[i, 0].plot(self.t, self.predicted[i], "--", label="frozen linear")
            ax[i, 0].set_ylabel(rf"$e_{{{i + 1}}}$ (rad)")
            ax[i, 1].plot(self.t, self.simulated_dhat[i], label="nonlinear")
            ax[i, 1].plot(self.t, self.predicted_dhat[i], "--",
                          label="frozen linear")
            ax[i, 1].axhline(self.disturbance[i], color="k", lw=0.6)
            ax[i, 1].set_ylabel(rf"$\hat d_{{{i + 1}}}$ (N m)")
            if ncols == 3:
                ax[i, 2].plot(self.paper_t, self.paper_dhat[i])
                ax[i, 2].axhline(self.disturbance[i], color="k", lw=0.6)
                ax[i, 2].set_ylabel(rf"$\hat d_{{{i + 1}}}$ on eq. 22 (N m)")
        for a in ax[1]:
            a.set_xlabel("t (s)")
        ax[0, 0].legend(fontsize=8)
        fig.suptitle(f"controller (b) frozen at q* = {self.q_star.round(4).tolist()}, "
                     f"d = {self.disturbance.tolist()} N m")
        fig.tight_layout()
        return fig


def lyapunov_check(disturbance=(1.0, 0.5), gains=None, q_star=None,
                   t_final=20.0, paper_t_final=30.0, n_points=401,
                   rtol=1e-9, atol=1e-11, engine="block"):
    """Frozen linear model of controller (b) vs the nonlinear loop, and d_hat -> d.

    Parameters
    ----------
    disturbance : array_like, shape (2,)
        Constant torque disturbance d in N m (a step at t = 0).
    gains : dict, optional
        Gains of controller (b) (default the paper's 2, 1, 2).
    q_star : array_like, shape (2,), optional
        Freezing configuration and set point (default ``q_d(0)`` of eq. 22).
    t_final : float
        Length of the set-point run in s.
    paper_t_final : float or None
        Length of the run on the paper's reference (eq. 22, arm at rest at
        0) for ``d_hat(t) -> d``; None skips it.
    n_points : int
        Output times of the set-point run.
    rtol, atol : float
        Solver tolerances.
    engine : {'block', 'fast'}
        Engine of the nonlinear run(s): the python-control block diagram
        (integrated with DOP853) or the compiled engine (its RK45); the
        same numbers to the tolerances.

    Returns
    -------
    LyapunovResult

    Notes
    -----
    The fair comparison: a :class:`~manipctl.model.reference.SetPoint` at
    ``q*`` with the arm starting there at rest and ``d_hat(0) = 0``, so the
    step d is the only excitation.  The linear model
    (:func:`~manipctl.linear.lyapunov_linear_model`, eq. 10 frozen) predicts
    ``e`` and ``d_hat = K_I integral(sigma)``; the nonlinear run departs from
    it by terms of second order in the excursion (``C(q, q') sigma`` and the
    variation of ``D(q)`` with ``e``), so the relative difference scales
    with ``|d|``.

    Examples
    --------
    >>> from manipctl.linear import lyapunov_check
    >>> r = lyapunov_check((0.2, 0.1), t_final=10.0, paper_t_final=None)
    >>> r.relative_difference < 0.05
    True
    """
    g = get_law("lyapunov").validate_gains(gains)
    d = _vec2("disturbance", disturbance)
    q = _q_star(q_star)
    t_final = _positive("t_final", t_final)
    n_points = _int("n_points", n_points, 2, MAX_OUTPUT_POINTS)
    t = np.linspace(0.0, t_final, n_points)
    res = simulate("lyapunov", g, disturbance=d, reference=SetPoint(tuple(q)),
                   initial_state=(q[0], q[1], 0.0, 0.0), t_final=t_final,
                   t_eval=t, rtol=rtol, atol=atol, **_engine_kw(engine))
    _raise_if_diverged("lyapunov", res, "lyapunov", g, q_star=list(q))
    sys = lyapunov_linear_model(g["kd"], g["ki"], g["lam"], q)
    U = np.repeat(d[:, None], t.size, axis=1)
    lin = ct.forced_response(sys, T=t, U=U)
    y = np.asarray(lin.outputs)
    out = LyapunovResult(t=res.t, predicted=y[0:2], simulated=res.error,
                         predicted_dhat=y[2:4], simulated_dhat=res.dhat,
                         disturbance=d, q_star=q, gains=g,
                         linear_response=lin)
    if paper_t_final is not None:
        paper_t_final = _positive("paper_t_final", paper_t_final)
        tp = np.linspace(0.0, paper_t_final,
                         int(round(paper_t_final * 20)) + 1)
        pr = simulate("lyapunov", g, disturbance=d, t_final=paper_t_final,
                      t_eval=tp, rtol=rtol, atol=atol, **_engine_kw(engine))
        _raise_if_diverged("lyapunov", pr, "lyapunov", g)
        out.paper_t, out.paper_dhat, out.paper_error = pr.t, pr.dhat, pr.error
    return out

"""Law (a) as a digital controller: the discrete-time error dynamics and the
largest stable sample time.

Run with a sample time ``T`` (``simulate(..., sample_time=T)``), law (a)
reads the arm at ``t_k = k T``, computes ``v_k`` and its torque, and holds
the torque on ``[t_k, t_k+1)`` (zero-order hold; with ``delay=True`` on
``[t_k+1, t_k+2)``); its integral state is updated at the samples by forward
Euler, ``z_k+1 = z_k + T (q_d - q)_k``, the usual digital implementation.
With a perfect model (and a set point, or within a sample a reference whose
acceleration changes little) each joint's error ``e = q - q_d`` is a double
integrator driven by the held ``-(kd e' + kp e + ki w)`` plus the
acceleration disturbance ``delta``, with ``w = -z`` the sampled integral of
``e``.  Sampled exactly (ZOH),

.. math::

    x_{k+1} = \\Phi x_k + \\Gamma a_k, \\quad
    \\Phi = \\begin{pmatrix}1 & T\\\\ 0 & 1\\end{pmatrix}, \\quad
    \\Gamma = \\begin{pmatrix}T^2/2\\\\ T\\end{pmatrix}, \\qquad
    w_{k+1} = w_k + T e_k,

with ``a_k = -(kp e_k + kd e'_k + ki w_k)`` (or the previous sample's,
with the delay: one more state, the torque register).  This module builds
that loop as a python-control discrete-time system (``ct.sample_system`` of
the double integrator, the digital integrator and the delay as
``ct.ss(..., dt=T)`` blocks joined by ``ct.interconnect``), its poles, and
decides its stability *exactly*: the characteristic polynomial is computed
in rational arithmetic from the same matrices (the decimal gains and ``T``
as typed) and put to the Jury (Schur-Cohn) test.  The largest stable ``T``
is the end of the first interval ``(0, T*)`` of stable sample times, found
on a geometric grid and bisected in exact arithmetic.

Without the delay the loop's characteristic polynomial has
``p(-1) = 4 T kd - 8``: a pole leaves the unit circle through ``z = -1`` at
``T = 2 / kd`` (the sampled derivative term over-corrects and flips sign
every sample) unless another Jury condition fails first; for the paper's
gains (12, 21, 10) ``T* = 2/12 = 0.1667 s``.  With the delay ``T* =
0.0769 s``.  :func:`sampling_check` finds the onset of instability of the
nonlinear arm by bisection on ``T`` and holds it against the prediction
(the tests: within 5 %, with and without delay).
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

import control as ct
import numpy as np

from .._validate import real_number
from ..sim.engine import simulate
from .errortf import _exact, _gains

__all__ = [
    "sampled_error_ss",
    "sampled_poles",
    "sampled_characteristic_polynomial",
    "jury_stable",
    "sampled_stable",
    "max_stable_sample_time",
    "SamplingCheck",
    "sampling_check",
    "has_sampled_model",
    "SampledPrediction",
    "sampled_prediction",
]


def _period(sample_time):
    return real_number("sample_time", sample_time, positive=True)


def sampled_error_ss(kd=12.0, kp=21.0, ki=10.0, *, sample_time, delay=False):
    """The per-joint error loop of law (a) under a digital controller.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of law (a).
    sample_time : float
        Sample time ``T`` in s (positive).
    delay : bool
        One-sample computation delay: the value computed from the sample at
        ``t_k`` is applied on ``[t_k+1, t_k+2)``.

    Returns
    -------
    control.StateSpace
        Discrete-time (``dt = T``), input ``delta`` (a constant acceleration
        disturbance, exactly held by ZOH), output ``e``; states ``e``,
        ``de`` (the error and its rate), ``w`` (the digital integral of
        ``e``) and, with the delay, ``a_prev`` (the torque register).
    """
    kd, kp, ki = _gains(kd, kp, ki)
    T = _period(sample_time)
    # the arm's error per joint: a double integrator, its input the held
    # acceleration a plus the disturbance delta, sampled exactly (ZOH)
    arm = ct.sample_system(
        ct.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0, 0.0], [1.0, 1.0]],
              np.eye(2), np.zeros((2, 2))), T, method="zoh")
    arm = ct.ss(arm.A, arm.B, arm.C, arm.D, dt=T, inputs=["a", "delta"],
                outputs=["e", "de"], states=["e", "de"], name="arm")
    # the digital law: w_k+1 = w_k + T e_k (forward Euler of z' = -e),
    # a_k = -(kp e_k + kd de_k + ki w_k)
    law = ct.ss([[1.0]], [[T, 0.0]], [[-ki]], [[-kp, -kd]], dt=T,
                inputs=["e", "de"], outputs=["a_cmd"], states=["w"],
                name="law")
    if delay:
        # the torque register: a_k = a_cmd_k-1
        link = ct.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], dt=T, inputs=["a_cmd"],
                     outputs=["a"], states=["a_prev"], name="delay")
    else:
        link = ct.ss([], [], [], [[1.0]], dt=T, inputs=["a_cmd"],
                     outputs=["a"], name="hold")
    sys = ct.interconnect([arm, law, link], inputs="delta", outputs="e",
                          name="sampled_error")
    # a plain StateSpace, states in the documented order (interconnect
    # prefixes each state with its block's name)
    states = ["e", "de", "w"] + (["a_prev"] if delay else [])
    order = [sys.state_labels.index(f"{block}_{s}") for block, s in
             zip(("arm", "arm", "law", "delay"), states)]
    A = sys.A[np.ix_(order, order)]
    return ct.ss(A, sys.B[order], sys.C[:, order], sys.D, dt=T,
                 inputs=["delta"], outputs=["e"], states=states,
                 name="sampled_error")


def sampled_poles(kd=12.0, kp=21.0, ki=10.0, *, sample_time, delay=False):
    """Poles (in z) of the sampled error loop of law (a).

    Parameters
    ----------
    kd, kp, ki, sample_time, delay
        As for :func:`sampled_error_ss`.

    Returns
    -------
    ndarray of complex
        Sorted by decreasing magnitude; the loop is stable when all are
        inside the unit circle.
    """
    p = sampled_error_ss(kd, kp, ki, sample_time=sample_time, delay=delay).poles()
    return p[np.argsort(-np.abs(p), kind="stable")]


def _closed_loop_matrix(kd, kp, ki, T, delay):
    """The loop matrix in exact rationals (the matrices of the module docstring)."""
    half = T * T / 2
    rows = [[1 - half * kp, T - half * kd, -half * ki],
            [-T * kp, 1 - T * kd, -T * ki],
            [T, Fraction(0), Fraction(1)]]
    if not delay:
        return rows
    return [[Fraction(1), T, Fraction(0), half],
            [Fraction(0), Fraction(1), Fraction(0), T],
            [T, Fraction(0), Fraction(1), Fraction(0)],
            [-kp, -kd, -ki, Fraction(0)]]


def _charpoly(A):
    """Characteristic polynomial of a square rational matrix (Faddeev-LeVerrier).

    Exact in :class:`~fractions.Fraction` arithmetic; coefficients highest
    power first, monic.
    """
    n = len(A)
    M = [[Fraction(0)] * n for _ in range(n)]
    coeffs = [Fraction(1)]
    for k in range(1, n + 1):
        # M_k = A M_k-1 + c_k-1 I ; c_k = -tr(A M_k) / k
        prev = M
        M = [[sum(A[i][m] * prev[m][j] for m in range(n))
              + (coeffs[-1] if i == j else 0) for j in range(n)]
             for i in range(n)]
        AM = [[sum(A[i][m] * M[m][j] for m in range(n)) for j in range(n)]
              for i in range(n)]
        coeffs.append(-sum(AM[i][i] for i in range(n)) / k)
    return coeffs


def sampled_characteristic_polynomial(kd=12.0, kp=21.0, ki=10.0, *,
                                      sample_time, delay=False):
    """The characteristic polynomial in z of the sampled loop, exactly.

    Parameters
    ----------
    kd, kp, ki, sample_time, delay
        As for :func:`sampled_error_ss`; read as the decimals they print as
        (``0.1`` is 1/10).

    Returns
    -------
    list of Fraction
        Monic, highest power first (degree 3, or 4 with the delay).
    """
    kd, kp, ki = (_exact(g) for g in _gains(kd, kp, ki))
    T = _exact(_period(sample_time))
    return _charpoly(_closed_loop_matrix(kd, kp, ki, T, bool(delay)))


def jury_stable(coeffs):
    """Jury's (Schur-Cohn's) test: are all roots strictly inside the unit circle?

    The recursion ``p -> (a0 p(z) - an p*(z)) / z`` (``p*`` the reversed
    polynomial) keeps the number of roots inside the unit circle while
    ``|an| < |a0|``; the polynomial is stable exactly when that holds at
    every degree.  Exact for rational coefficients.

    Parameters
    ----------
    coeffs : sequence of numbers
        Real coefficients, highest power first (leading one nonzero).

    Returns
    -------
    bool

    Examples
    --------
    >>> from manipctl.linear.sampled import jury_stable
    >>> jury_stable([1, -0.5]), jury_stable([1, 0, 1])
    (True, False)
    """
    c = [Fraction(x) if not isinstance(x, float) else Fraction(repr(x))
         for x in coeffs]
    if not c or c[0] == 0:
        raise ValueError("jury_stable needs a nonzero leading coefficient")
    while len(c) > 1:
        a0, an = c[0], c[-1]
        if abs(an) >= abs(a0):
            return False
        n = len(c) - 1
        c = [a0 * c[i] - an * c[n - i] for i in range(n)]
    return True


def sampled_stable(kd=12.0, kp=21.0, ki=10.0, *, sample_time, delay=False):
    """Exact verdict: is the sampled error loop of law (a) stable at `sample_time`?

    Parameters
    ----------
    kd, kp, ki, sample_time, delay
        As for :func:`sampled_error_ss`.

    Returns
    -------
    bool
    """
    return jury_stable(sampled_characteristic_polynomial(
        kd, kp, ki, sample_time=sample_time, delay=delay))


#: Grid ratio of the search for the first unstable sample time.
_GRID_RATIO = Fraction(21, 20)


def max_stable_sample_time(kd=12.0, kp=21.0, ki=10.0, *, delay=False,
                           rtol=1e-12):
    """The largest sample time keeping law (a)'s sampled loop stable.

    The end ``T*`` of the first interval ``(0, T*)`` of stable sample times:
    the exact Jury verdict (:func:`sampled_stable`) on a 5 % geometric grid
    from far below the loop's fastest time constant up to the first unstable
    ``T``, then bisected (exact rationals) to a relative width `rtol`.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of law (a).
    delay : bool
        With the one-sample computation delay.
    rtol : float
        Relative width of the final bracket (default 1e-12).

    Returns
    -------
    float
        ``T*`` in s: stable just below, unstable just above.

    Raises
    ------
    ValueError
        If the continuous loop itself is unstable (``kd kp <= ki`` or a gain
        not positive: no sample time is stable), or no instability is found
        up to 1e6 times the fastest time constant.

    Examples
    --------
    >>> from manipctl.linear import max_stable_sample_time
    >>> round(max_stable_sample_time(12, 21, 10), 6)
    0.166667
    """
    kd, kp, ki = _gains(kd, kp, ki)
    rtol = real_number("rtol", rtol, positive=True)
    if not (kd > 0 and kp > 0 and ki > 0 and kd * kp > ki):
        raise ValueError(
            f"the continuous loop of law (a) is unstable for kd={kd:g}, "
            f"kp={kp:g}, ki={ki:g} (it needs positive gains and kd*kp > ki): "
            "no sample time is stable")
    exact = [_exact(g) for g in (kd, kp, ki)]

    def stable(T):
        return jury_stable(_charpoly(_closed_loop_matrix(*exact, T, delay)))

    # far below the fastest continuous time constant (1 / the largest
    # coefficient's scale) the sampled loop is the continuous one, stable
    scale = Fraction(max(kd, math.sqrt(kp), ki ** (1 / 3)))
    lo = Fraction(1, 1000) / scale
    if not stable(lo):  # pragma: no cover - a stable cubic is stable sampled fast
        raise ValueError("the sampled loop is unstable at the shortest sample time tried")
    hi = lo * _GRID_RATIO
    limit = lo * 10**9
    while stable(hi):
        lo, hi = hi, hi * _GRID_RATIO
        if hi > limit:
            raise ValueError("no unstable sample time found up to "
                             f"{float(limit):.3g} s")
    while (hi - lo) > Fraction(repr(rtol)) * hi:
        # the midpoint as the nearest double, exactly: short rationals
        mid = Fraction(float((lo + hi) / 2))
        if not lo < mid < hi:
            break
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return float((lo + hi) / 2)


@dataclasses.dataclass
class SamplingCheck:
    """The predicted largest stable sample time against the nonlinear arm.

    Attributes
    ----------
    predicted : float
        ``T*`` of :func:`max_stable_sample_time` (s).
    stable_time, unstable_time : float
        The final bisection bracket on the nonlinear arm (s): the run at
        `stable_time` decays, the one at `unstable_time` grows.
    delay : bool
        With the one-sample computation delay.
    gains : dict
        Gains of law (a).
    samples : int
        Samples per nonlinear run.
    """

    predicted: float
    stable_time: float
    unstable_time: float
    delay: bool
    gains: dict
    samples: int

    @property
    def onset(self):
        """Midpoint of the bracket: the simulated onset of instability (s)."""
        return 0.5 * (self.stable_time + self.unstable_time)

    @property
    def relative_error(self):
        """``onset / predicted - 1``."""
        return self.onset / self.predicted - 1.0

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        return {"predicted_max_sample_time": self.predicted,
                "simulated_onset": self.onset,
                "bracket": [self.stable_time, self.unstable_time],
                "relative_error": self.relative_error,
                "delay": self.delay, "gains": dict(self.gains),
                "samples": self.samples}


def _grows(kd, kp, ki, T, delay, samples, reference, engine):
    """Whether the sampled nonlinear loop of law (a) at `T` is unstable.

    Unstable: the run diverges (a state leaves its bound), or the error's
    envelope over the last tenth of the samples exceeds the one over the
    first tenth (a stable loop forgets its initial error, an unstable one
    amplifies it; near ``T*`` the poles' magnitude is ``1 +- O(T - T*)``, so
    a few hundred samples separate a few percent on either side).
    """
    res = simulate("inverse-dynamics", {"kd": kd, "kp": kp, "ki": ki},
                   t_final=samples * T, sample_time=T, delay=delay,
                   reference=reference, t_eval=np.arange(samples) * T,
                   engine=engine)
    return _unstable(res, samples)


def _unstable(res, samples):
    """The rule of :func:`_grows` on a run of `samples` samples."""
    if res.diverged:
        return True
    env = np.max(np.abs(res.error), axis=0)
    tenth = max(1, samples // 10)
    return bool(env[-tenth:].max() > env[:tenth].max())


def sampling_check(kd=12.0, kp=21.0, ki=10.0, *, delay=False, samples=300,
                   steps=6, reference=None, engine="block"):
    """Hold the predicted largest stable sample time against the nonlinear arm.

    Bisects on ``T`` the onset of instability of law (a) run digitally on
    the full nonlinear arm (perfect model; default reference eq. 22, whose
    initial error excites the loop), starting from the bracket ``[0.8 T*,
    1.2 T*]`` around the prediction of :func:`max_stable_sample_time`.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of law (a).
    delay : bool
        With the one-sample computation delay.
    samples : int
        Samples per nonlinear run (at least 50).
    steps : int
        Bisection steps (the bracket's width is ``0.4 T* / 2**steps``).
    reference : Reference, optional
        The reference (default eq. 22).
    engine : str
        Simulation engine.

    Returns
    -------
    SamplingCheck

    Raises
    ------
    ValueError
        If the nonlinear loop does not change from stable to unstable within
        ``[0.8 T*, 1.2 T*]`` (the prediction is off by more than 20 %).
    """
    kd, kp, ki = _gains(kd, kp, ki)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 50:
        raise ValueError(f"samples must be an integer of at least 50, got {samples!r:.40}")
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= 30:
        raise ValueError(f"steps must be an integer from 1 to 30, got {steps!r:.40}")
    predicted = max_stable_sample_time(kd, kp, ki, delay=delay)
    lo, hi = 0.8 * predicted, 1.2 * predicted

    def grows(T):
        return _grows(kd, kp, ki, T, delay, samples, reference, engine)

    if grows(lo) or not grows(hi):
        raise ValueError(
            f"the nonlinear loop does not turn unstable between 0.8 and 1.2 "
            f"times the predicted T* = {predicted:.4g} s")
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        if grows(mid):
            hi = mid
        else:
            lo = mid
    return SamplingCheck(predicted, lo, hi, bool(delay),
                         {"kd": kd, "kp": kp, "ki": ki}, samples)


def has_sampled_model(controller):
    """Whether a law has the discrete-time error model of this module.

    Asked of the law *object* (the registered law (a)), as
    :func:`~manipctl.linear.law_checks` does: a user law named like it does
    not inherit the model.

    Parameters
    ----------
    controller : str or ControlLaw

    Returns
    -------
    bool
    """
    from ..laws import get_law
    return get_law(controller) is get_law("inverse-dynamics")


@dataclasses.dataclass
class SampledPrediction:
    """The sampled loop's predicted poles and limit next to the nonlinear run.

    Attributes
    ----------
    sample_time : float
        The run's ``T`` (s).
    delay : bool
        With the one-sample computation delay.
    gains : dict
        Gains of law (a).
    poles : ndarray of complex
        Predicted poles in z at ``T`` (:func:`sampled_poles`).
    predicted_stable : bool
        The exact Jury verdict at ``T`` (:func:`sampled_stable`).
    max_stable_sample_time : float
        ``T*`` (:func:`max_stable_sample_time`).
    simulated_grows : bool
        The nonlinear run at ``T`` is unstable (diverged, or its error
        envelope grows over the run: the rule of :func:`sampling_check`).
    diverged : bool
        The nonlinear run left the state bound.
    samples : int
        Samples of the nonlinear run.
    """

    sample_time: float
    delay: bool
    gains: dict
    poles: np.ndarray
    predicted_stable: bool
    max_stable_sample_time: float
    simulated_grows: bool
    diverged: bool
    samples: int

    @property
    def agree(self):
        """The prediction and the nonlinear run agree on stability (bool)."""
        return self.predicted_stable != self.simulated_grows

    def as_dict(self):
        """JSON-ready summary.

        Returns
        -------
        dict
        """
        return {"sample_time": self.sample_time, "delay": self.delay,
                "gains": dict(self.gains),
                "poles": [[float(p.real), float(p.imag)] for p in self.poles],
                "max_abs_pole": float(np.max(np.abs(self.poles))),
                "predicted_stable": self.predicted_stable,
                "max_stable_sample_time": self.max_stable_sample_time,
                "simulated_grows": self.simulated_grows,
                "diverged": self.diverged, "agree": self.agree,
                "samples": self.samples}


def sampled_prediction(controller="inverse-dynamics", gains=None, *,
                       sample_time, delay=False, samples=300, reference=None,
                       engine="block"):
    """Predict the sampled loop at `sample_time` and hold it against the arm.

    The discrete-time error model of this module at ``T`` (its poles, the
    exact Jury verdict, the largest stable ``T*``) next to the nonlinear
    arm run digitally at ``T`` for `samples` samples (the run and the
    stability rule of :func:`sampling_check`, without the bisection).

    Parameters
    ----------
    controller : str or ControlLaw
        A law with this module's model (:func:`has_sampled_model`: law (a)).
    gains : dict, optional
        Its gains (default the paper's).
    sample_time : float
        ``T`` in s.
    delay : bool
        With the one-sample computation delay.
    samples : int
        Samples of the nonlinear run (at least 50).
    reference : Reference, optional
        Default eq. 22.
    engine : str
        Simulation engine.

    Returns
    -------
    SampledPrediction

    Raises
    ------
    ValueError
        For a law without the model, bad gains or a bad sample time.
    """
    from ..laws import get_law
    law = get_law(controller)
    if not has_sampled_model(law):
        raise ValueError(f"law {law.name!r} has no discrete-time error model "
                         "(the sampled analysis is law (a)'s, "
                         "inverse-dynamics)")
    g = law.validate_gains(gains)
    kd, kp, ki = _gains(g["kd"], g["kp"], g["ki"])
    T = _period(sample_time)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 50:
        raise ValueError(f"samples must be an integer of at least 50, got {samples!r:.40}")
    if not isinstance(delay, (bool, np.bool_)):
        raise TypeError(f"delay must be True or False, got {delay!r:.40}")
    res = simulate(law, g, t_final=samples * T, sample_time=T,
                   delay=bool(delay), reference=reference,
                   t_eval=np.arange(samples) * T, engine=engine)
    grows = _unstable(res, samples)
    return SampledPrediction(
        sample_time=T, delay=bool(delay), gains=g,
        poles=sampled_poles(kd, kp, ki, sample_time=T, delay=bool(delay)),
        predicted_stable=sampled_stable(kd, kp, ki, sample_time=T,
                                        delay=bool(delay)),
        max_stable_sample_time=max_stable_sample_time(kd, kp, ki,
                                                      delay=bool(delay)),
        simulated_grows=grows, diverged=bool(res.diverged), samples=samples)

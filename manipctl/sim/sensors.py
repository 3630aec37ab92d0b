"""Sensors between the arm and the law: encoder quantisation, noise, velocity.

The law of an ideal loop reads the exact ``q`` and ``q'``.  A real one reads
an encoder and, mostly, estimates the velocity from it.  :class:`Sensors`
describes that, once, as plain data in the
:class:`~manipctl.sim.scenario.Scenario` (``simulate(..., sensors=...)``);
the zero-order-hold loop of :mod:`manipctl.sim.zoh` reads the arm through
it at every controller sample::

    arm --q,dq--> sensors --qm,dqm--> digital controller --tau--> hold --> arm

At the sample ``t_k`` the law receives

* ``qm_k = Delta round(q(t_k) / Delta) + n_k``: the encoder's reading,
  ``Delta = 2 pi / counts`` (round to the nearest count, so the
  quantisation error is at most half a count), plus the noise ``n_k``
  (independent normal draws of standard deviation ``noise`` per joint,
  drawn once per sample from ``numpy.random.default_rng(seed)`` and held
  until the next one);
* ``dqm_k = q'(t_k)`` with ``velocity='measured'`` (a tachometer, exact),
  or with ``velocity='estimated'`` the backward difference of the readings
  through a first-order filter of time constant ``tau``
  (``velocity_filter``)::

      v_k  = (qm_k - qm_k-1) / T                    (qm_-1 = qm_0)
      dqm_k = a dqm_k-1 + (1 - a) v_k,   a = exp(-T / tau)   (dqm_-1 = 0)

  (``tau = 0``: no filter, ``dqm_k = v_k``), i.e. the transfer function
  ``(1 - a)(1 - z^-1) / (T (1 - a z^-1))`` from the readings; the estimate
  starts at zero, as an estimator switched on at t = 0 does.

**Why the sensors need a sample time.**  Noise drawn inside the right-hand
side of an adaptive solver would be drawn again at every trial step: a
random, state-independent jump the step-size control cannot converge on,
and a result that depends on how many steps the solver happened to try.
Drawn once per controller sample and held, it is well posed and the same
seed gives the same run bit for bit.  So every sensor effect belongs to a
digital controller: :func:`~manipctl.sim.scenario.make_scenario` refuses
sensors without a sample time (a law sampled by its own rule, the exact
discontinuous law, has one).  Ideal sensors (the defaults) place nothing:
the run is today's, bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import re

import numpy as np

from .._validate import per_joint, per_joint_entries, quote, real_number

__all__ = ["Sensors", "SensorReader", "parse_velocity", "VELOCITY_MODES",
           "MAX_COUNTS", "quantize", "estimate_velocity", "noise_draws"]

#: How the law gets the joint velocity.
VELOCITY_MODES = ("measured", "estimated")

#: Most counts per revolution accepted (a 40-bit encoder is far beyond any).
MAX_COUNTS = 2 ** 40

#: Largest noise standard deviation accepted (rad): beyond a revolution the
#: reading carries no information.
MAX_NOISE = 2 * math.pi


def quantize(q, delta):
    """The encoder's reading of one joint angle: the nearest count.

    The one formula of the quantisation, on numbers: numba compiles it for
    the fast engine and the block engine's :class:`SensorReader` calls it
    per joint.

    Parameters
    ----------
    q : float
        The true angle (rad).
    delta : float
        The encoder step ``2 pi / counts`` (rad); 0: read exactly.

    Returns
    -------
    float
        ``delta round(q / delta)`` (round half to even, as ``np.round``).
    """
    if delta > 0.0:
        return delta * np.round(q / delta)
    return q


def estimate_velocity(reading, previous, estimate, T, a):
    """The velocity estimate of one joint at a sample: the filtered difference.

    ``v = (reading - previous) / T``, then ``a estimate + (1 - a) v``; the
    one formula, on numbers (numba compiles it for the fast engine, the
    block engine's :class:`SensorReader` calls it per joint).

    Parameters
    ----------
    reading, previous : float
        This sample's reading and the last one (the first sample passes its
        own reading: no difference yet).
    estimate : float
        The last estimate (0 before the first sample).
    T : float
        Sample time (s).
    a : float
        The filter's pole ``exp(-T / tau)`` (0: no filter).

    Returns
    -------
    float
    """
    return a * estimate + (1.0 - a) * ((reading - previous) / T)


def noise_draws(sensors, n, rows):
    """The noise of the first `rows` readings of a run, one row per reading.

    Row ``k`` is what the ``k``-th reading adds (``std`` times the ``k``-th
    row of ``default_rng(seed).standard_normal((rows, n))``: the draws a
    :class:`SensorReader` makes, one vector per reading, in order).  The
    fast engine reads its noise from this array.

    Parameters
    ----------
    sensors : Sensors
    n : int
        Joints.
    rows : int
        Readings of the run (its samples, and the readings at the output
        times after the last sample).

    Returns
    -------
    ndarray, shape (rows, n)
        No rows, shape ``(0, n)``, if no joint is noisy (nothing is drawn,
        as a reader draws nothing).
    """
    std = sensors.stds(n)
    if not np.any(std > 0):
        return np.zeros((0, n))
    return std * np.random.default_rng(int(sensors.seed)).standard_normal(
        (rows, n))


def _count(v):
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise TypeError(f"quantization must be whole counts per revolution, "
                        f"got {quote(v)}")
    if not 0 < v <= MAX_COUNTS:
        raise ValueError(f"quantization must be positive counts per revolution "
                         f"(at most {MAX_COUNTS:g}), got {int(v)}")
    return int(v)


def _std(v):
    return real_number("noise (standard deviation, rad)", v, nonneg=True,
                       limit=MAX_NOISE)


@dataclasses.dataclass(frozen=True)
class Sensors:
    """What the law reads of the arm: encoder, noise and velocity.

    Parameters
    ----------
    quantization : int or sequence of int, optional
        Encoder counts per revolution of each joint (positive integers; one
        for every joint or one per joint).  None: q is read exactly.
    noise : float or sequence of float
        Standard deviation in rad of the additive noise on each joint's
        reading (non-negative, finite; default 0: none).
    seed : int
        Seed of the noise generator (``numpy.random.default_rng``; default
        0).  The same seed gives the same run bit for bit.
    velocity : {'measured', 'estimated'}
        ``'measured'`` (default): the law reads the exact q'.
        ``'estimated'``: the backward difference of the readings at the
        controller samples, through a first-order filter.
    velocity_filter : float
        Time constant ``tau`` in s of that filter (non-negative; 0, the
        default: no filter).  Only with ``velocity='estimated'``.

    Notes
    -----
    The formulas are in :mod:`manipctl.sim.sensors`.  Every sensor effect
    needs a sample time (``simulate(..., sample_time=T)``).

    Examples
    --------
    >>> import manipctl as mc
    >>> s = mc.Sensors(quantization=4096, noise=1e-4, seed=1)
    >>> res = mc.simulate("inverse-dynamics", t_final=0.5, sample_time=0.002,
    ...                   sensors=s)
    >>> res.engine
    'block-sampled'
    """

    quantization: object = None
    noise: object = 0.0
    seed: int = 0
    velocity: str = "measured"
    velocity_filter: float = 0.0

    def __post_init__(self):
        if self.quantization is not None:
            per_joint_entries("quantization", self.quantization, _count)
        per_joint_entries("noise", self.noise, _std)
        if isinstance(self.seed, bool) or not isinstance(self.seed,
                                                         numbers.Integral):
            raise TypeError(f"seed must be a whole number, got {quote(self.seed)}")
        if not 0 <= self.seed < 2 ** 63:
            raise ValueError(f"seed must be from 0 to 2**63 - 1, got {int(self.seed)}")
        if self.velocity not in VELOCITY_MODES:
            raise ValueError(f"velocity must be one of "
                             f"{', '.join(VELOCITY_MODES)}, got "
                             f"{quote(self.velocity)}")
        tau = real_number("velocity_filter (s)", self.velocity_filter,
                          nonneg=True)
        if tau and self.velocity != "estimated":
            raise ValueError("velocity_filter filters an estimated velocity: "
                             "give velocity='estimated' (or no filter)")

    @property
    def ideal(self):
        """True if the law reads the exact q and q' (bool)."""
        return (self.quantization is None
                and not any(per_joint_entries("noise", self.noise, _std))
                and self.velocity == "measured")

    def resolution(self, n):
        """The encoder step ``2 pi / counts`` of each of `n` joints (rad).

        Parameters
        ----------
        n : int

        Returns
        -------
        ndarray
            0 for a joint read exactly (no quantisation).
        """
        if self.quantization is None:
            return np.zeros(n)
        counts = per_joint("quantization", self.quantization, n, _count)
        return 2 * math.pi / counts

    def stds(self, n):
        """The noise standard deviation of each of `n` joints (rad).

        Parameters
        ----------
        n : int

        Returns
        -------
        ndarray
        """
        return per_joint("noise", self.noise, n, _std)

    def check(self, n):
        """Refuse a per-joint setting of the wrong length for `n` joints.

        Parameters
        ----------
        n : int

        Raises
        ------
        ValueError
        """
        self.resolution(n)
        self.stds(n)

    def reader(self, n, sample_time):
        """A fresh :class:`SensorReader` for one run.

        Parameters
        ----------
        n : int
            Joints.
        sample_time : float
            Controller sample time ``T`` in s.

        Returns
        -------
        SensorReader
        """
        return SensorReader(self, n, sample_time)


class SensorReader:
    """The sensors' running state over one run: read once per sample, in order.

    Parameters
    ----------
    sensors : Sensors
    n : int
        Joints.
    sample_time : float
        Controller sample time ``T`` in s.
    """

    def __init__(self, sensors, n, sample_time):
        self.n = n
        self.T = float(sample_time)
        self.delta = sensors.resolution(n)
        self.std = sensors.stds(n)
        self.noisy = bool(np.any(self.std > 0))
        self.rng = np.random.default_rng(int(sensors.seed))
        self.estimated = sensors.velocity == "estimated"
        tau = float(sensors.velocity_filter)
        self.a = math.exp(-self.T / tau) if tau > 0 else 0.0
        self.previous = None   # the last reading (the backward difference's)
        self.estimate = np.zeros(n)

    def position(self, q):
        """The reading of `q` at one sample: quantised, then the noise added.

        Draws the sample's noise (so it is called once per sample).

        Parameters
        ----------
        q : ndarray, shape (n,)

        Returns
        -------
        ndarray
        """
        q = np.asarray(q, dtype=float)
        qm = np.array([quantize(float(q[i]), float(self.delta[i]))
                       for i in range(self.n)])
        if self.noisy:
            qm = qm + self.std * self.rng.standard_normal(self.n)
        return qm

    def read(self, q, dq):
        """What the law receives at the next sample: ``(qm, dqm)``.

        Parameters
        ----------
        q, dq : ndarray, shape (n,)
            The true joint positions and velocities at the sample.

        Returns
        -------
        tuple of ndarray
        """
        qm = self.position(q)
        if not self.estimated:
            return qm, np.asarray(dq, dtype=float).copy()
        previous = qm if self.previous is None else self.previous
        self.estimate = np.array([estimate_velocity(
            qm[i], previous[i], self.estimate[i], self.T, self.a)
            for i in range(self.n)])
        self.previous = qm
        return qm, self.estimate.copy()


# a decimal number, as typed (never evaluated; its sign is Sensors' rule)
_TAU = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def parse_velocity(text):
    """The velocity setting written as text: the one spelling of every face.

    ``'measured'``, ``'estimated'`` (no filter) or ``'estimated:TAU'`` (a
    first-order filter of time constant TAU in s), as the command line's
    ``--velocity`` and the ``velocity`` key of a config file take it.

    Parameters
    ----------
    text : str

    Returns
    -------
    dict
        ``velocity`` and ``velocity_filter``, the :class:`Sensors` fields.

    Raises
    ------
    ValueError, TypeError
        For any other text.
    """
    if not isinstance(text, str):
        raise TypeError(f"velocity must be text (measured, estimated or "
                        f"estimated:TAU), got {quote(text)}")
    mode, sep, tau = text.strip().partition(":")
    if mode not in VELOCITY_MODES or (sep and mode != "estimated") \
            or (sep and not _TAU.fullmatch(tau.strip())):
        raise ValueError(f"velocity takes measured, estimated or "
                         f"estimated:TAU (TAU >= 0 in s), got {quote(text)}")
    return {"velocity": mode,
            "velocity_filter": float(tau) if sep else 0.0}

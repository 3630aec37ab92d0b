"""The control-law contract: a law written once, run by every engine.

A law is a torque function of the measured state, the reference, its own
states, its gains and the *controller's model* of the arm::

    import manipctl as mc

    @mc.control_law(name="pid-gravity", gains={"kp": 100.0, "kd": 20.0, "ki": 5.0},
                    states=("z",))
    def pid_gravity(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) + k.ki * xc

    @pid_gravity.rate
    def _(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return qd - q

========  ==============================================================
argument  meaning
========  ==============================================================
t         time in s
q, dq     measured joint angles (rad) and velocities (rad/s), 1-D arrays
qd, dqd,  reference, its velocity and acceleration, 1-D arrays
ddqd
xc        the law's own states: for ``states=("z",)`` one entry per joint;
          for two names ``2 n`` entries, in order (``xc[:n]``, ``xc[n:]``)
k         the gains by attribute (``k.kp``); a named tuple
arm       the controller's model: ``arm.mass(q)`` (D), ``arm.coriolis(q,
          dq)`` (the C matrix), ``arm.gravity(q)`` (G), ``arm.n`` (joints)
========  ==============================================================

The torque function returns the torque vector; the rate function (only for a
law with states) returns ``d xc / dt`` with the shape of ``xc``.  Written in
plain numpy arithmetic on these arguments, the same two functions run in
the block diagram (python-control), the zero-order-hold loop and, compiled
by numba, in the fast engine and in sweeps.  Engines never ask for a law by
name: what differs between laws (sampling, warnings, advice, a linear error
model) is asked of the :class:`ControlLaw` object.
"""

from __future__ import annotations

import collections
import keyword
import re
import sys

import numpy as np

from .._validate import describe_causes, divergence_causes, real_number
from .linear import LinearErrorModel, polynomial_text

__all__ = ["ControlLaw", "control_law", "GAIN_LIMIT", "SIGNALS"]

#: Largest gain accepted (beyond it the closed loop is numerically stiff
#: beyond any use, and products of gains overflow).
GAIN_LIMIT = 1e8

#: Input signal groups of every controller block, in order.
SIGNALS = ("qd", "dqd", "ddqd", "q", "dq")

_NAME = re.compile(r"^[a-z][a-z0-9]*(-[a-z0-9]+)*$")


def _identifier(name):
    return re.sub(r"\W", "_", name)


class ControlLaw:
    """A control law: torque and state-rate functions, gains and states.

    Made by :func:`control_law`; see the module docstring for the contract.

    Parameters
    ----------
    name : str
        Lower-case name with hyphens (``'pid-gravity'``); the CLI and the
        registry use it.
    torque : callable
        ``torque(t, q, dq, qd, dqd, ddqd, xc, k, arm) -> tau``.
    gains : dict
        Gain names and their default values.
    states : tuple
        Names of the law's state vectors, one entry per joint each; a pair
        ``(name, size)`` is a vector of fixed size (e.g. parameter estimates).
    description : str
        One line for ``manipctl laws`` and reports.
    nonnegative : tuple of str
        Gains that may be zero (every other gain must be positive).
    sampled : callable, optional
        ``sampled(k) -> bool``: whether, for gains `k`, the law is run as a
        sampled controller (zero-order hold, period ``sample_time``).  Use
        it for discontinuous laws, which adaptive solvers cannot integrate.
    label : str, optional
        Short label for figures (default: `name`).
    units : dict of str to str, optional
        The physical unit of each gain that has one (``{'kp': '1/s²'}``),
        for axis labels (:meth:`gain_label`) and ``manipctl laws``.
    linear : LinearErrorModel, optional
        The law's linear error model as plain data (coefficients in the
        gains, stability conditions): see :mod:`manipctl.laws.linear`.
    integrates : tuple of str
        The states that integrate an error (``('z',)`` for ``z' = q_d -
        q``): what anti-windup would clamp.
    joints : iterable of int, optional
        The joint counts the law supports (default: any arm); a scenario
        on another arm is refused before it runs (:meth:`check_arm`).
    arms : iterable of str, optional
        The arm families (an arm model's ``family``: ``'planar'`` for the
        2-link and planar n-link models, ``'serial'`` for spatial chains)
        whose structure the law's own terms are written for (default: any).
        The adaptive law's regressor is the planar elbow arm's: on a
        2-joint spatial chain it would silently adapt the wrong model.

    Attributes
    ----------
    rate_function : callable or None
        The state-rate function set by :meth:`rate`.
    linear : LinearErrorModel or None
        The declared linear error model.
    error_model : callable or None
        A linear error model given as a function (:meth:`linear_model`).
    """

    def __init__(self, name, torque, gains, states=(), *, description="",
                 nonnegative=(), sampled=None, label=None, units=None,
                 linear=None, integrates=(), joints=None, arms=None):
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(
                f"law name must be lower-case words joined by '-', like "
                f"'pid-gravity'; got {name!r}")
        if not callable(torque):
            raise TypeError(f"torque must be a function, got {torque!r}")
        if not isinstance(gains, dict):
            raise TypeError(
                f"gains must be a dict of name -> default value, got "
                f"{type(gains).__name__}")
        for g in gains:
            if not isinstance(g, str) or not g.isidentifier() \
                    or keyword.iskeyword(g) or g.startswith("_"):
                raise ValueError(
                    f"gain name {g!r} of law {name!r} must be a Python "
                    "identifier (letters, digits, '_'; not starting with '_')")
        if isinstance(states, str):
            states = (states,)
        states, sizes = _state_spec(name, states)
        if len(set(states)) != len(states):
            raise ValueError(f"state names of law {name!r} repeat: {states}")
        nonnegative = tuple(nonnegative)
        for g in nonnegative:
            if g not in gains:
                raise ValueError(
                    f"nonnegative names {g!r}, which is not a gain of {name!r}")
        units = {} if units is None else units
        if not isinstance(units, dict) or not all(
                isinstance(u, str) and u for u in units.values()):
            raise TypeError(f"units of law {name!r} must be a dict of gain "
                            f"name -> unit text, got {units!r}")
        for g in units:
            if g not in gains:
                raise ValueError(f"units names {g!r}, which is not a gain of "
                                 f"{name!r} (gains: {', '.join(gains)})")
        self.name = name
        self.torque = torque
        self.units = dict(units)
        self.states = states
        self._sizes = sizes
        self.description = description
        self.nonnegative = nonnegative
        self.label = label or name
        self._sampled = sampled
        self.rate_function = None
        self.error_model = None
        if isinstance(integrates, str):
            integrates = (integrates,)
        integrates = tuple(integrates)
        for st in integrates:
            if st not in states:
                raise ValueError(f"integrates names {st!r}, which is not a state "
                                 f"of {name!r} (states: {', '.join(states) or 'none'})")
        self.integrates = integrates
        self.joints = _joint_set(name, joints)
        self.arms = _family_set(name, arms)
        self._checks = []
        self._hint = None
        self._advice = None
        # a validation pass on the defaults, so a bad default fails here
        self.default_gains = {}
        self.default_gains = self.validate_gains(dict(gains), merge=False)
        self.Gains = self._gains_class(torque)
        if linear is not None and not isinstance(linear, LinearErrorModel):
            raise TypeError(f"linear of law {name!r} must be a "
                            f"manipctl.laws.LinearErrorModel, got {type(linear).__name__}")
        self.linear = None if linear is None else linear.bind(name, self.gain_names)

    def gain_label(self, gain):
        """Axis label of `gain`: its name, with its unit when it has one.

        Parameters
        ----------
        gain : str
            A gain name of this law.

        Returns
        -------
        str
            ``'kp (1/s²)'``, or ``'gamma'`` for a gain without a unit.

        Raises
        ------
        ValueError
            For a name that is not a gain of this law.
        """
        if gain not in self.default_gains:
            raise ValueError(f"{gain!r} is not a gain of law {self.name!r}; "
                             f"its gains: {', '.join(self.default_gains)}")
        unit = self.units.get(gain)
        return f"{gain} ({unit})" if unit else gain

    # -- the contract ------------------------------------------------------
    def rate(self, fn):
        """Decorator: set the rate function ``d xc/dt`` of the law's states.

        Parameters
        ----------
        fn : callable
            ``fn(t, q, dq, qd, dqd, ddqd, xc, k, arm) -> dxc``.

        Returns
        -------
        callable
            `fn`, unchanged.
        """
        if not self.states:
            raise ValueError(
                f"law {self.name!r} has no states, so it has no rate function")
        if not callable(fn):
            raise TypeError(f"rate must be a function, got {fn!r}")
        self.rate_function = fn
        return fn

    def linear_model(self, fn):
        """Decorator: give the law's linear error model as a function.

        The data form (``linear=LinearErrorModel(...)`` of
        :func:`control_law`) is preferred: from coefficients and stability
        conditions the law also explains a divergence and the design layer
        reads symbolic conditions.  This form stays for a model that is
        easiest written as python-control code.  Use it in the law's own
        module, right after the law (never on another module's law).

        Parameters
        ----------
        fn : callable
            ``fn(gains, **options) -> control.TransferFunction``: the
            per-joint transfer function from a constant disturbance to the
            tracking error for the complete gain dict `gains`.

        Returns
        -------
        callable
            `fn`, unchanged.
        """
        if not callable(fn):
            raise TypeError(f"linear_model must be a function, got {fn!r}")
        if self.linear is not None:
            raise ValueError(f"law {self.name!r} declares its linear model as "
                             "data (linear=...); it cannot have a second one")
        self.error_model = fn
        return fn

    def scenario_check(self, fn):
        """Decorator: a check run on every validated scenario of this law.

        Parameters
        ----------
        fn : callable
            ``fn(scenario) -> str or None``: a warning text, or None.

        Returns
        -------
        callable
        """
        self._checks.append(fn)
        return fn

    def divergence_hint(self, fn):
        """Decorator: explain a diverged run of this law.

        Parameters
        ----------
        fn : callable
            ``fn(scenario) -> str``.

        Returns
        -------
        callable
        """
        self._hint = fn
        return fn

    def work_advice(self, fn):
        """Decorator: what to try when a run of this law exceeds its work bound.

        Parameters
        ----------
        fn : callable
            ``fn(scenario) -> str or None`` (None: the generic advice).

        Returns
        -------
        callable
        """
        self._advice = fn
        return fn

    # -- what engines ask --------------------------------------------------
    @property
    def gain_names(self):
        """The gain names, in declaration order (tuple of str)."""
        return tuple(self.default_gains)

    def n_states(self, n_joints):
        """Number of controller states on an arm of `n_joints` joints.

        Parameters
        ----------
        n_joints : int

        Returns
        -------
        int
        """
        return sum(n_joints if size is None else size for size in self._sizes)

    def _state_slots(self, n_joints):
        for s, size in zip(self.states, self._sizes):
            yield s, n_joints if size is None else size

    def state_labels(self, n_joints):
        """python-control labels of the states: ``['z[0]', 'z[1]', ...]``.

        Parameters
        ----------
        n_joints : int

        Returns
        -------
        list of str
        """
        return [f"{s}[{i}]" for s, m in self._state_slots(n_joints)
                for i in range(m)]

    def column_names(self, n_joints):
        """CSV column names of the states: ``['z1', 'z2', ...]``.

        Parameters
        ----------
        n_joints : int

        Returns
        -------
        list of str
        """
        return [f"{s}{i + 1}" for s, m in self._state_slots(n_joints)
                for i in range(m)]

    def is_sampled(self, gains):
        """Whether the law runs as a sampled (zero-order-hold) controller.

        Parameters
        ----------
        gains : dict
            A complete gain set.

        Returns
        -------
        bool
        """
        if self._sampled is None:
            return False
        return bool(self._sampled(self.gains_tuple(gains)))

    def gains_tuple(self, gains):
        """The gains as the named tuple the law functions receive.

        Parameters
        ----------
        gains : dict
            A complete gain set.

        Returns
        -------
        tuple
        """
        return self.Gains(*(float(gains[g]) for g in self.gain_names))

    def validate_gains(self, gains=None, merge=True):
        """Merge `gains` into the defaults and check them.

        Parameters
        ----------
        gains : dict, optional
            Gains to override, by name.
        merge : bool
            Start from the defaults (True) or from nothing.

        Returns
        -------
        dict
            The complete gain set as floats.

        Raises
        ------
        ValueError
            For an unknown name, a value that is not finite, not positive
            (zero allowed for the law's `nonnegative` gains) or above
            :data:`GAIN_LIMIT`.
        TypeError
            If `gains` is not a dict or a value is not a real number.
        """
        merged = dict(self.default_gains) if merge else {}
        if gains is None:
            gains = {}
        if not isinstance(gains, dict):
            raise TypeError(
                f"gains must be a dict of name -> number, got {type(gains).__name__}")
        allowed = self.default_gains if merge else gains
        for name, value in gains.items():
            if name not in allowed:
                raise ValueError(
                    f"unknown gain {name!r} for law {self.name!r}; "
                    f"allowed: {', '.join(allowed) or 'none'}")
            value = real_number(f"gain {name}", value, limit=GAIN_LIMIT)
            if name in self.nonnegative:
                if value < 0:
                    raise ValueError(
                        f"gain {name} must be >= 0, got {value}")
            elif value <= 0:
                raise ValueError(f"gain {name} must be positive, got {value}")
            merged[name] = value
        return merged

    def check(self, scenario):
        """Warnings the law raises on a validated scenario.

        Parameters
        ----------
        scenario : Scenario

        Returns
        -------
        list of str
        """
        return [w for w in (fn(scenario) for fn in self._checks) if w]

    def hint(self, scenario):
        """Why a run of this law may have diverged (text for the message).

        Parameters
        ----------
        scenario : Scenario

        Returns
        -------
        str
        """
        if self._hint is not None:
            return self._hint(scenario)
        if self.linear is not None and self.linear.stability:
            return self._routh_hint(scenario)
        return ("look at the gains, the payload (model mismatch acts as an "
                "extra disturbance) and the initial state.")

    def _routh_hint(self, scenario):
        # the declared Routh conditions of the characteristic polynomial,
        # evaluated exactly at the run's gains
        g = scenario.gains
        what = self.linear.description or "its linear error model"
        poly = polynomial_text(self.characteristic_polynomial(g))
        failed = self.linear.failed_condition(g)
        if failed is None:
            return (f"Routh says {poly} ({what}) is stable, so the divergence "
                    "is nonlinear: " + describe_causes(divergence_causes(scenario))
                    + ".")
        text, lhs, rhs = failed
        # a negative first-column entry is a sign change (a root in the
        # right half-plane); a zero one Routh's special case, never stable
        verdict = ("marginal at best (on the stability boundary)" if lhs == rhs
                   else "unstable")
        return (f"Routh verdict on {what}, {poly}: {verdict} (stability needs "
                f"{text}, here {_number(lhs)} vs {_number(rhs)}).")

    def advice(self, scenario):
        """What to try when a run of this law exceeds its work bound.

        Parameters
        ----------
        scenario : Scenario

        Returns
        -------
        str
        """
        text = self._advice(scenario) if self._advice is not None else None
        return text or (
            "the solver is stalling (a stiff closed loop: very large gains?) "
            "or the horizon is long: loosen rtol/atol, shorten t_final or "
            "raise max_rhs_evals / max_wall_time")

    @property
    def has_linear_model(self):
        """True if the law declares a linear error model (bool)."""
        return self.linear is not None or self.error_model is not None

    @property
    def model_options(self):
        """Keywords the law's linear model accepts (tuple of str).

        From the declaration (:attr:`LinearErrorModel.options`), or the
        named parameters of a :meth:`linear_model` function (a catch-all
        ``**options`` does not count: it would ignore a keyword).
        """
        if self.linear is not None:
            return self.linear.options
        if self.error_model is None:
            return ()
        import inspect
        try:
            params = inspect.signature(self.error_model).parameters
        except (TypeError, ValueError):  # pragma: no cover - builtins
            return ()
        return tuple(k for k, p in list(params.items())[1:]
                     if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD))

    def _no_model(self):
        return ValueError(
            f"law {self.name!r} declares no linear error model (a law "
            "declares one with linear=LinearErrorModel(...), see "
            "manipctl.laws.linear)")

    def error_coefficients(self, gains=None, **options):
        """Coefficients of the law's linear error model, as plain lists.

        Parameters
        ----------
        gains : dict, optional
            Gains overriding the defaults.
        **options
            Options of the model (e.g. ``q_star`` for law (b)).

        Returns
        -------
        num, den : list of list of list of float
            ``num[i][j]`` and ``den[i][j]``: the entry from input ``j`` to
            output ``i``, highest power of ``s`` first.

        Raises
        ------
        ValueError
            If the law declares no model as data (:attr:`linear`), or for an
            option the model does not take.
        """
        if self.linear is None:
            raise self._no_model()
        return self.linear.coefficients(self.gains_tuple(self.validate_gains(gains)),
                                        **options)

    def error_tf(self, gains=None, **options):
        """The law's per-joint linear error model for `gains`.

        Parameters
        ----------
        gains : dict, optional
            Gains overriding the defaults.
        **options
            Passed to the law's model (e.g. the freezing point ``q_star``).

        Returns
        -------
        control.TransferFunction
            Built from the declared coefficients (inputs ``delta[i]`` or
            ``d[i]``, outputs ``e[i]``), or as a :meth:`linear_model`
            function returns it.

        Raises
        ------
        ValueError
            If the law declares no linear model.
        """
        if self.linear is None:
            if self.error_model is None:
                raise self._no_model()
            return self.error_model(self.validate_gains(gains), **options)
        import control as ct
        num, den = self.error_coefficients(gains, **options)
        lin = self.linear
        if len(num) == 1 and len(num[0]) == 1:
            return ct.tf(num[0][0], den[0][0], inputs=lin.input,
                         outputs=lin.output, name=f"{_identifier(self.name)}_error")
        return ct.tf(num, den, inputs=[f"{lin.input}[{j}]" for j in range(len(num[0]))],
                     outputs=[f"{lin.output}[{i}]" for i in range(len(num))],
                     name=f"{_identifier(self.name)}_error")

    def characteristic_polynomial(self, gains=None, **options):
        """Characteristic polynomial of the law's linear error model.

        Derived from the model itself (one source): the declared
        denominator, or, for a transfer matrix, the product of its
        distinct entry denominators (equal up to scale counts once).
        Nothing is cancelled, so a pole that a zero hides is kept.

        Parameters
        ----------
        gains : dict, optional
            Gains overriding the defaults.
        **options
            Passed to the law's model (e.g. ``q_star``).

        Returns
        -------
        ndarray
            Coefficients, highest power first, as the model gives them (not
            rescaled, so an exact verdict reads the gains as written).

        Raises
        ------
        ValueError
            If the law declares no linear model, or a :meth:`linear_model`
            function returns no ``control.TransferFunction``.
        """
        if self.linear is not None:
            _, den = self.error_coefficients(gains, **options)
        else:
            import control as ct

            tf = self.error_tf(gains, **options)
            if not isinstance(tf, ct.TransferFunction):
                raise ValueError(
                    f"the linear model of law {self.name!r} must be a "
                    f"control.TransferFunction, got {type(tf).__name__}")
            den = tf.den
        dens = []
        for row in den:
            for d in row:
                d = np.trim_zeros(np.atleast_1d(np.asarray(d, dtype=float)), "f")
                if d.size < 2:
                    continue  # a constant: no pole
                if not any(x.size == d.size and np.allclose(x / x[0], d / d[0],
                                                            rtol=1e-12, atol=0)
                           for x in dens):
                    dens.append(d)
        out = np.array([1.0])
        for d in dens:
            out = np.polymul(out, d) if out.size > 1 else d
        return np.asarray(out, dtype=float)

    def supports(self, n_joints, arm=None):
        """Whether the law runs on an arm of `n_joints` joints (bool).

        Parameters
        ----------
        n_joints : int
        arm : arm model, optional
            Also ask whether the arm's ``family`` is one the law declares.
        """
        if self.joints is not None and int(n_joints) not in self.joints:
            return False
        return (arm is None or self.arms is None
                or getattr(arm, "family", None) in self.arms)

    def check_arm(self, n_joints, arms=()):
        """Refuse an arm the law does not support, in one line.

        Parameters
        ----------
        n_joints : int
            Joints of the scenario's arm.
        arms : sequence of arm models
            The true arm and the controller's model (None entries skipped):
            each must be of a family the law declares (``arms=``).

        Raises
        ------
        ValueError
            Naming the law and the arms it supports.
        """
        if not self.supports(n_joints):
            raise ValueError(
                f"law {self.name!r} supports {self.joints_text()}, not a "
                f"{n_joints}-joint arm")
        for arm in arms:
            if arm is not None and not self.supports(n_joints, arm):
                family = getattr(arm, "family", None)
                raise ValueError(
                    f"law {self.name!r} supports {self.joints_text()}, not "
                    f"the {family or 'undeclared'}-family arm "
                    f"{type(arm).__name__} (its own terms are written for "
                    f"{' or '.join(sorted(self.arms))} arms)")

    def joints_text(self):
        """``'any arm'`` or ``'2-joint planar arms only'`` (for messages and ``laws``).

        Returns
        -------
        str
        """
        kind = ("" if self.arms is None
                else " or ".join(sorted(self.arms)) + " ")
        if self.joints is None:
            return "any arm" if self.arms is None else f"{kind}arms only"
        counts = sorted(self.joints)
        return (", ".join(str(c) for c in counts[:-1])
                + (" or " if len(counts) > 1 else "")
                + f"{counts[-1]}-joint {kind}arms only")

    # -- the block ---------------------------------------------------------
    def system(self, gains=None, model=None, n_joints=None,
               sample_time=1e-3, name="controller"):
        """The law as a python-control ``NonlinearIOSystem``.

        =======  =========================================================
        inputs   ``qd[i]``, ``dqd[i]``, ``ddqd[i]``, ``q[i]``, ``dq[i]``
        outputs  ``tau[i]``
        states   the law's, e.g. ``z[i]``
        params   the gains, by name
        =======  =========================================================

        Parameters
        ----------
        gains : dict, optional
            Gains overriding the defaults.
        model : arm model, optional
            The controller's model of the arm (default: the Table I arm).
            Bound in a closure, never exposed through ``params``, so the
            true arm's parameters cannot replace it in an interconnect.
        n_joints : int, optional
            Joints (default ``model.n``).
        sample_time : float
            Period of a sampled law (see `sampled` of :class:`ControlLaw`).
        name : str
            System name.

        Returns
        -------
        control.NonlinearIOSystem
            Discrete-time with ``dt = sample_time`` when the law is sampled
            for these gains, else continuous-time.
        """
        import control as ct

        from ..model import as_arm_model
        gains = self.validate_gains(gains)
        arm = as_arm_model(model, "model")
        sample_time = real_number("sample_time", sample_time, positive=True)
        n = arm.n if n_joints is None else int(n_joints)
        if n != arm.n:
            raise ValueError(
                f"n_joints = {n} does not match the model's {arm.n} joints")
        rate, Gains = self.rate_function, self.Gains
        names = self.gain_names
        nx = self.n_states(n)
        if nx and rate is None:
            raise ValueError(
                f"law {self.name!r} has states {self.states} but no rate "
                "function: add one with @law.rate")

        def unpack(x, u):
            # read-only views (their slices are read-only too): the block
            # diagram's arrays stay writable for python-control, a copy
            # would cost twice as much a call
            u = readonly(u, copy=False)
            return readonly(x, copy=False), (
                u[0:n], u[n:2 * n], u[2 * n:3 * n], u[3 * n:4 * n],
                u[4 * n:5 * n])

        # the contract (read-only arguments, shape of the result) is checked
        # at every call: `evaluate`, the rule the fast engine's probe uses
        def outfcn(t, x, u, params):
            k = Gains(*(params[g] for g in names))
            return evaluate(self, "torque", t, *unpack(x, u), k, arm, n)

        def updfcn(t, x, u, params):
            k = Gains(*(params[g] for g in names))
            return evaluate(self, "rate", t, *unpack(x, u), k, arm, nx)

        inputs = [f"{s}[{i}]" for s in SIGNALS for i in range(n)]
        outputs = [f"tau[{i}]" for i in range(n)]
        dt = float(sample_time) if self.is_sampled(gains) else 0
        sys_ = ct.nlsys(updfcn if nx else None, outfcn, inputs=inputs,
                        outputs=outputs, states=self.state_labels(n) if nx else None,
                        params=gains, dt=dt, name=name)
        sys_.control_law = self
        return sys_

    # -- python-level conveniences -----------------------------------------
    def _gains_class(self, torque):
        # numba caches compiled code keyed on argument types; a named tuple
        # type pickles by reference, so it must be importable from the
        # law's module.
        cls = collections.namedtuple(
            f"{_identifier(self.name)}_gains", self.gain_names)
        module = getattr(torque, "__module__", None)
        if module and module in sys.modules:
            cls.__module__ = module
            cls.__qualname__ = f"_{_identifier(self.name)}_Gains"
            setattr(sys.modules[module], cls.__qualname__, cls)
        return cls

    def __repr__(self):
        gains = ", ".join(f"{k}={v:g}" for k, v in self.default_gains.items())
        states = ", ".join(self.states) or "none"
        return f"<ControlLaw {self.name!r}: gains {gains or 'none'}; states {states}>"

    def summary(self):
        """One line: name, gains with defaults, states.

        Returns
        -------
        str
        """
        gains = ", ".join(f"{k}={v:g}" for k, v in self.default_gains.items())
        return (f"{self.name}: gains {gains or 'none'}; states "
                f"{', '.join(self.states) or 'none'}")


def _number(x):
    # an exact side of a condition, as the user reads it (:g), never raising
    try:
        return f"{float(x):g}"
    except OverflowError:
        return "a number beyond 1e308" if x > 0 else "a number below -1e308"


def _joint_set(law, joints):
    if joints is None:
        return None
    if isinstance(joints, int) and not isinstance(joints, bool):
        joints = (joints,)
    try:
        out = frozenset(joints)
    except TypeError:
        raise TypeError(f"joints of law {law!r} must be joint counts like (2,), "
                        f"got {joints!r}") from None
    if not out or any(isinstance(j, bool) or not isinstance(j, int) or j < 1
                      for j in out):
        raise ValueError(f"joints of law {law!r} must be positive whole numbers, "
                         f"got {sorted(out, key=repr)!r}")
    return out


def _family_set(law, arms):
    if arms is None:
        return None
    if isinstance(arms, str):
        arms = (arms,)
    out = frozenset(arms)
    if not out or not all(isinstance(a, str) and a for a in out):
        raise ValueError(f"arms of law {law!r} must be arm family names like "
                         f"('planar',), got {arms!r}")
    return out


def _state_spec(law, states):
    names, sizes = [], []
    for s in states:
        size = None
        if isinstance(s, tuple) and len(s) == 2:
            s, size = s
            if isinstance(size, bool) or not isinstance(size, int) \
                    or not 1 <= size <= 10_000:
                raise ValueError(
                    f"state {s!r} of law {law!r}: a fixed size must be an "
                    f"integer from 1 to 10000, got {size!r}")
        if not isinstance(s, str) or not s.isidentifier() \
                or s in SIGNALS + ("tau", "d", "delta"):
            raise ValueError(
                f"state name {s!r} of law {law!r} must be an identifier "
                f"other than the signal names {', '.join(SIGNALS)}, tau, d "
                "(or a pair (name, size) for a vector of fixed size)")
        names.append(s)
        sizes.append(size)
    return tuple(names), tuple(sizes)


def control_law(name, gains, states=(), **options):
    """Decorator: make a :class:`ControlLaw` from its torque function.

    Parameters
    ----------
    name : str
        The law's name (lower-case words joined by ``-``).
    gains : dict
        Gain names and default values.
    states : tuple of str
        Names of the law's state vectors (each has one entry per joint).
    **options
        `description`, `nonnegative`, `sampled`, `label`, `units`,
        `linear`, `integrates`, `joints`, `arms`: see :class:`ControlLaw`.

    Returns
    -------
    callable
        A decorator turning ``torque(t, q, dq, qd, dqd, ddqd, xc, k, arm)``
        into a :class:`ControlLaw`.

    Examples
    --------
    >>> import manipctl as mc
    >>> @mc.control_law(name="pd", gains={"kp": 100.0, "kd": 20.0})
    ... def pd(t, q, dq, qd, dqd, ddqd, xc, k, arm):
    ...     return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)
    >>> pd.gain_names
    ('kp', 'kd')
    """
    def deco(torque):
        law = ControlLaw(name, torque, gains, states, **options)
        law.__doc__ = getattr(torque, "__doc__", None)
        return law
    return deco


# -- the call contract, one rule for every engine ----------------------------
# The block engine calls `evaluate` at every evaluation; the fast engine calls
# it once at the initial state (its plain-Python probe) and then compiles the
# law with read-only argument types (see manipctl.sim.fast._template).

def readonly(value, copy=True):
    """`value` as a read-only float array, for a law's argument.

    Parameters
    ----------
    value : array_like
        An argument of a law.
    copy : bool
        A copy (default), or a read-only view of `value` when it is a
        float array: the law cannot write through it, the caller's array
        stays writable.

    Returns
    -------
    ndarray
        Writes into it (or its slices) raise ``ValueError``.
    """
    out = np.array(value, dtype=float) if copy else \
        np.asarray(value, dtype=float).view()
    out.setflags(write=False)
    return out


def check_output(law, which, value, size):
    """A law's torque or rate as a float vector of `size` entries, or one error.

    Parameters
    ----------
    law : ControlLaw
        The law (named in the message).
    which : {'torque', 'rate'}
        Which function returned `value`.
    value : object
        What it returned.
    size : int
        Entries expected: one per joint (torque), one per state (rate).

    Returns
    -------
    ndarray, shape (size,)

    Raises
    ------
    ValueError
        For a value that is not numbers or not of shape ``(size,)``.
    """
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        out = None
    if out is not None and out.shape == (size,):
        return out
    got = (f"shape {out.shape}" if out is not None
           else f"a {type(value).__name__}")
    per = "joint" if which == "torque" else "state"
    raise ValueError(
        f"law {law.name!r}: the {which} function returned {got}, "
        f"expected shape ({size},): one number per {per}")


def evaluate(law, which, t, x, u, k, arm, size):
    """Call a law's torque or rate function under the contract.

    Its array arguments are read-only (:func:`readonly`), so a law cannot
    change the reference, the measurement or the solver's state it is
    given; a write raises one error naming the law and the time, and the
    result must be a vector of `size` numbers (:func:`check_output`).

    Parameters
    ----------
    law : ControlLaw
        The law.
    which : {'torque', 'rate'}
        The function to call.
    t : float
        Time in s.
    x : ndarray
        The law's states ``xc``, read-only.
    u : sequence of 5 ndarray
        ``qd, dqd, ddqd, q, dq`` (the block's input order, :data:`SIGNALS`),
        read-only.
    k : tuple
        The gains (:meth:`ControlLaw.gains_tuple`).
    arm : arm model
        The controller's model.
    size : int
        Entries expected.

    Returns
    -------
    ndarray, shape (size,)

    Raises
    ------
    ValueError
        If the law writes into an argument or returns the wrong shape.
    """
    qd, dqd, ddqd, q, dq = u
    fn = law.torque if which == "torque" else law.rate_function
    try:
        value = fn(t, q, dq, qd, dqd, ddqd, x, k, arm)
    except ValueError as exc:
        if "read-only" not in str(exc):
            raise
        raise write_error(law, which, t) from None
    return check_output(law, which, value, size)

def write_error(law, which=None, t=None):
    """The error of a law that writes into one of its (read-only) arguments.

    Parameters
    ----------
    law : ControlLaw
        The law.
    which : {'torque', 'rate'}, optional
        The function that writes, if known.
    t : float, optional
        The time of the write, if known.

    Returns
    -------
    ValueError
    """
    fn = f"the {which} function" if which else "its code"
    at = f" (at t = {float(t):.6g} s)" if t is not None else ""
    return ValueError(
        f"law {law.name!r}: {fn} writes into one of its arguments{at}; they "
        "are read-only: compute into a new array (e.g. e = qd - q, or "
        "q = q.copy())")

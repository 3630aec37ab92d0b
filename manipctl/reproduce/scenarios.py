"""The controller x scenario matrix of ``manipctl reproduce``.

The paper's three controllers ((a), (b), (c) with their default gains), and
any other law asked for (``reproduce --law NAME``: a registered name,
``FILE.py:NAME`` or ``package.module:NAME``), run under three scenarios:

``paper``
    the paper's figures: reference eq. 22, ``d = (0, 0)``, no payload;
``disturbance``
    the paper's claim: a constant torque disturbance, default
    ``d = (1, 0.5)`` N m (``||d|| = 1.118 < kd = 2``, as (c) requires);
``payload``
    model mismatch: a tip payload unknown to the controllers, default 0.5 kg.

Horizons are the paper's: 10 s for (a) and (c), 30 s for (b), and
:data:`DEFAULT_HORIZON` for any other law; ``quick`` shortens them for smoke
tests.  Every run starts with the arm at rest at
``q = (0, 0)`` (the paper gives no initial state) and records its output on a
1 kHz grid, the sample rate of the exact discontinuous law, so the chattering
measure sees every switch.

A :class:`RunSpec` is a plain, picklable description of one run;
:func:`run_spec` is the single code path that turns it into a
:class:`~manipctl.sim.result.SimulationResult`, used by the command, by the
parallel workers and by the tests alike.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from ..laws import PAPER_LAWS, ControlLaw, get_law
from ..model.reference import paper_reference
from ..sim.engine import simulate
from ..sim.scenario import output_times

__all__ = [
    "SCENARIOS",
    "CONTROLLER_LABELS",
    "DEFAULT_HORIZON",
    "QUICK_DEFAULT_HORIZON",
    "resolve_laws",
    "law_of",
    "SCENARIO_LABELS",
    "DEFAULT_DISTURBANCE",
    "DEFAULT_PAYLOAD",
    "HORIZONS",
    "QUICK_HORIZONS",
    "OUTPUT_RATE",
    "RunSpec",
    "make_spec",
    "scenario_matrix",
    "auxiliary_specs",
    "run_spec",
    "run_scenario",
    "default_engine",
    "ENGINES",
]

#: Engines of the reproduction: ``fast`` runs every run the compiled engine
#: supports there (the others fall back to ``block``, silently: each run
#: records its engine), ``block`` runs all on the python-control diagram.
ENGINES = ("fast", "block")


def default_engine():
    """``'fast'`` when numba is installed, else ``'block'``.

    Returns
    -------
    str
    """
    import importlib.util
    try:
        return "fast" if importlib.util.find_spec("numba") else "block"
    except (ImportError, ValueError):
        return "block"

#: Scenario names, in table order.
SCENARIOS = ("paper", "disturbance", "payload")

#: Labels of the paper's controllers in figures and tables (each law's own
#: :attr:`~manipctl.laws.ControlLaw.label`; any other law uses its own too).
CONTROLLER_LABELS = {name: get_law(name).label for name in PAPER_LAWS}

#: Human-readable scenario labels.
SCENARIO_LABELS = {
    "paper": "paper (d = 0)",
    "disturbance": "constant d",
    "payload": "unknown payload",
    "on-reference": "start on the reference",
}

#: Default constant disturbance of the ``disturbance`` scenario (N m).
DEFAULT_DISTURBANCE = (1.0, 0.5)

#: Default tip payload of the ``payload`` scenario (kg).
DEFAULT_PAYLOAD = 0.5

#: The paper's horizons (s).
HORIZONS = {"inverse-dynamics": 10.0, "lyapunov": 30.0, "discontinuous": 10.0}

#: Horizons of ``--quick`` (s).
QUICK_HORIZONS = {"inverse-dynamics": 3.0, "lyapunov": 4.0,
                  "discontinuous": 3.0}

#: Horizon of a law the paper does not evaluate (s), and under ``--quick``.
DEFAULT_HORIZON = 10.0
QUICK_DEFAULT_HORIZON = 3.0

#: Output points per second of every run.
OUTPUT_RATE = 1000.0


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One closed-loop run of the reproduction, as plain data.

    Attributes
    ----------
    controller : str
        The law's name (row and file names).
    scenario : str
        ``'paper'``, ``'disturbance'``, ``'payload'`` or ``'on-reference'``.
    t_final : float
        Horizon in s.
    disturbance : tuple of float
        Constant torque disturbance in N m.
    payload : float
        Tip payload in kg, unknown to the controller.
    initial_state : tuple of float
        ``(q1, q2, dq1, dq2)`` at t = 0.
    gains : tuple of (str, float)
        The complete gain set, as sorted pairs (hashable).
    law : str or ControlLaw
        How to find the law again, in this or a worker process: its
        registered name, ``FILE.py:NAME`` or ``package.module:NAME``, or the
        law object itself (then only in this process); empty means
        `controller`.
    engine : str
        ``'block'`` or ``'fast'`` (see :data:`ENGINES`).
    n_links : int
        Joints of the planar arm (2: the paper's arm, Table I; otherwise
        :func:`manipctl.planar_arm` with its defaults), or of `arm`.
    arm : str
        A named arm (:func:`manipctl.arm`: ``puma560``, ``panda``, ``ur5``,
        ``FILE.urdf``), kept as its name so that a worker process builds it
        again; empty: the planar arm of `n_links`.
    """

    controller: str
    scenario: str
    t_final: float
    disturbance: tuple = (0.0, 0.0)
    payload: float = 0.0
    initial_state: tuple = (0.0, 0.0, 0.0, 0.0)
    gains: tuple = ()
    law: object = ""
    engine: str = "block"
    n_links: int = 2
    arm: str = ""

    @property
    def key(self):
        """Identifier ``'<controller>-<scenario>'`` used in file names."""
        return f"{self.controller}-{self.scenario}"

    def gain_dict(self):
        """The gains as a dict.

        Returns
        -------
        dict
        """
        return dict(self.gains)

    def simulate_kwargs(self):
        """Keyword arguments of :func:`manipctl.simulate` for this run.

        Returns
        -------
        dict
            ``controller`` (the law's spec), ``gains``, ``disturbance``,
            ``t_final``, ``payload``, ``initial_state``, ``t_eval``,
            ``engine`` and (for ``n_links != 2``) ``arm``.
        """
        extra = {}
        if self.arm:
            extra["arm"] = named_arm(self.arm)
        elif self.n_links != 2:
            from ..model.planar import planar_arm
            extra["arm"] = planar_arm(self.n_links)
        return {**extra,
            "engine": self.engine,
            "controller": self.law or self.controller,
            "gains": self.gain_dict(),
            "disturbance": self.disturbance,
            "t_final": self.t_final,
            "payload": self.payload,
            "initial_state": self.initial_state,
            "t_eval": output_times(self.t_final, OUTPUT_RATE),
        }


@functools.lru_cache(maxsize=8)
def named_arm(spec):
    """The arm :func:`manipctl.arm` builds from `spec`, built once a process.

    Parameters
    ----------
    spec : str
        ``puma560``, ``panda``, ``ur5``, ``planar:N`` or ``FILE.urdf``.

    Returns
    -------
    arm model
    """
    from ..model.robots import arm
    return arm(spec)


def arm_disturbance(arm, acceleration=0.2):
    """The disturbance scenario's torque on a spatial arm, scaled per joint.

    The paper's ``d = (1, 0.5) N m`` is sized for its two links; a Puma 560's
    wrist has a fiftieth of its shoulder's inertia, so one number for every
    joint would be either nothing to the shoulder or a blow to the wrist.
    Each joint gets the torque that gives it `acceleration` on its own
    inertia at the home, with alternating signs:
    ``d_i = (-1)^i a D_ii(q_home)`` (N m).

    Parameters
    ----------
    arm : arm model
    acceleration : float
        rad/s^2 (m/s^2 on a prismatic joint).

    Returns
    -------
    tuple of float
    """
    from ..model.limits import home_position
    diag = np.diag(arm.mass(home_position(arm)))
    return tuple(float((-1) ** i * acceleration * v)
                 for i, v in enumerate(diag))


def _check_disturbance(disturbance, n=2):
    # the simulator's own rule (finite, n entries, bounded), before any run
    from .._validate import disturbance_vector
    return tuple(float(v) for v in disturbance_vector(disturbance, n))


def _check_payload(payload):
    from .._validate import LIMITS, real_number
    return real_number("payload", payload, nonneg=True, limit=LIMITS["payload"])


def law_of(controller):
    """The law `controller` names and how to name it again (see :class:`RunSpec`).

    Parameters
    ----------
    controller : str or ControlLaw
        A registered name, ``FILE.py:NAME``, ``package.module:NAME`` or a
        law.

    Returns
    -------
    (ControlLaw, str or ControlLaw)
        The law, and its spec: the string given, the name of a registered
        law object, or the object itself.

    Raises
    ------
    ValueError, TypeError
        As :func:`manipctl.get_law`.
    """
    law = get_law(controller)
    if isinstance(controller, str):
        return law, controller
    try:
        registered = get_law(law.name)
    except ValueError:
        registered = None
    return law, (law.name if registered is law else law)


def resolve_laws(controllers=None):
    """The laws of the matrix: the paper's three, then those asked for.

    Parameters
    ----------
    controllers : sequence of (str or ControlLaw), optional
        Laws to add (names, ``FILE.py:NAME``, ``package.module:NAME`` or
        law objects); a paper law or a repeat is listed once.

    Returns
    -------
    list of (ControlLaw, str or ControlLaw)
        ``(law, spec)`` pairs, the paper's first (see :func:`law_of`).

    Raises
    ------
    ValueError, TypeError
        For a spec that names no law.
    """
    if isinstance(controllers, (str, ControlLaw)):
        controllers = [controllers]
    out, seen = [], set()
    for c in list(PAPER_LAWS) + list(controllers or ()):
        law, spec = law_of(c)
        if law.name in seen:
            if not any(law is other for other, _ in out):
                raise ValueError(
                    f"two different laws are named {law.name!r}; rename one "
                    "(ControlLaw name)")
            continue
        seen.add(law.name)
        out.append((law, spec))
    return out


def _horizon(name, quick):
    if quick:
        return QUICK_HORIZONS.get(name, QUICK_DEFAULT_HORIZON)
    return HORIZONS.get(name, DEFAULT_HORIZON)


def make_spec(controller, scenario, *, quick=False,
              disturbance=DEFAULT_DISTURBANCE, payload=DEFAULT_PAYLOAD,
              engine="block", n_links=2, arm=""):
    """The :class:`RunSpec` of one cell of the matrix.

    Parameters
    ----------
    controller : str or ControlLaw
        A registered law name (the paper's three:
        :data:`manipctl.laws.PAPER_LAWS`), ``FILE.py:NAME``,
        ``package.module:NAME`` or a law; it runs with its default gains.
    scenario : str
        One of :data:`SCENARIOS`, or ``'on-reference'`` (the paper's case
        started exactly on the reference, used by the errata).
    quick : bool
        Use :data:`QUICK_HORIZONS` instead of the paper's horizons.
    disturbance : sequence of 2 floats
        The constant disturbance of the ``disturbance`` scenario (N m).
    payload : float
        The tip payload of the ``payload`` scenario (kg).
    engine : str
        ``'block'`` or ``'fast'``.
    n_links : int
        Joints of the arm (the disturbance then has `n_links` entries).
    arm : str
        A named arm (``puma560``, ``panda``, ``ur5``, ``FILE.urdf``): then
        `n_links` is its joint count, it starts at rest at its home
        (:func:`~manipctl.model.limits.rest_state`) and tracks its default
        reference (eq. 22 about the home, inside its joint limits).

    Returns
    -------
    RunSpec

    Raises
    ------
    ValueError
        For an unknown law or scenario or a bad disturbance/payload.
    """
    law, spec = law_of(controller)
    if scenario not in SCENARIOS + ("on-reference",):
        raise ValueError(f"unknown scenario {scenario!r}; choose one of "
                         f"{', '.join(SCENARIOS + ('on-reference',))}")
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got "
                         f"{engine!r}")
    if isinstance(n_links, bool) or not isinstance(n_links, int) \
            or n_links < 1:
        raise ValueError(f"n_links must be a positive integer, got {n_links!r}")
    rest = (0.0,) * (2 * n_links)
    reference = paper_reference(n_links)
    if arm:
        from ..model.limits import default_reference, rest_state
        model = named_arm(arm)
        n_links = model.n
        rest = tuple(float(v) for v in rest_state(model))
        reference = default_reference(model)
    d = _check_disturbance(disturbance, n_links)
    payload = _check_payload(payload)
    t_final = _horizon(law.name, quick)
    gains = tuple(sorted(law.default_gains.items()))
    kw = {"engine": engine, "n_links": n_links, "arm": arm,
          "initial_state": rest, "disturbance": (0.0,) * n_links}
    if scenario == "disturbance":
        kw["disturbance"] = d
    elif scenario == "payload":
        kw["payload"] = payload
    elif scenario == "on-reference":
        qd, dqd, _ = reference.sample(np.array([0.0]))
        kw["initial_state"] = tuple(float(v) for v in
                                    np.concatenate([qd[:, 0], dqd[:, 0]]))
    return RunSpec(controller=law.name, scenario=scenario, t_final=t_final,
                   gains=gains, law="" if spec == law.name else spec, **kw)


def scenario_matrix(quick=False, disturbance=DEFAULT_DISTURBANCE,
                    payload=DEFAULT_PAYLOAD, controllers=None, engine="block",
                    n_links=2, arm=""):
    """Every controller under every scenario, in table order.

    Parameters
    ----------
    quick : bool
        Shorter horizons (:data:`QUICK_HORIZONS`).
    disturbance : sequence of 2 floats
        Disturbance of the ``disturbance`` scenario (N m).
    payload : float
        Payload of the ``payload`` scenario (kg).
    controllers : sequence of (str or ControlLaw), optional
        Laws to add after the paper's three (see :func:`resolve_laws`).
    engine : str
        ``'block'`` or ``'fast'``.
    n_links : int
        Joints of the arm.
    arm : str
        A named arm (see :func:`make_spec`); empty: planar.

    Returns
    -------
    list of RunSpec
        Three specs a law (nine for the paper's laws alone),
        controller-major.
    """
    return [make_spec(spec, s, quick=quick, disturbance=disturbance,
                      payload=payload, engine=engine, n_links=n_links,
                      arm=arm)
            for _, spec in resolve_laws(controllers) for s in SCENARIOS]


def auxiliary_specs(quick=False, engine="block"):
    """Extra runs the errata page needs (the paper's case started on the reference).

    Parameters
    ----------
    quick : bool
        Shorter horizons.
    engine : str
        ``'block'`` or ``'fast'``.

    Returns
    -------
    list of RunSpec
    """
    return [make_spec(c, "on-reference", quick=quick, engine=engine)
            for c in PAPER_LAWS]


def run_spec(spec):
    """Simulate one :class:`RunSpec` (the code path of every reproduce run).

    Parameters
    ----------
    spec : RunSpec
        The run.

    Returns
    -------
    SimulationResult
    """
    if not isinstance(spec, RunSpec):
        raise TypeError(f"spec must be a RunSpec, got {type(spec).__name__}")
    if spec.engine != "fast":
        return simulate(**spec.simulate_kwargs())
    import warnings
    with warnings.catch_warnings():
        # where the fast engine does not support a run it falls back to the
        # block engine; the result's `engine` says which one ran
        warnings.filterwarnings("ignore", message=".*fast engine.*block engine")
        return simulate(**spec.simulate_kwargs())


def run_scenario(controller, scenario, *, quick=False,
                 disturbance=DEFAULT_DISTURBANCE, payload=DEFAULT_PAYLOAD,
                 engine="block"):
    """Simulate one cell of the matrix, exactly as ``manipctl reproduce`` does.

    Parameters
    ----------
    controller : str or ControlLaw
        A law or its spec (see :func:`make_spec`).
    scenario : str
        One of :data:`SCENARIOS` or ``'on-reference'``.
    quick : bool
        Shorter horizons.
    disturbance : sequence of 2 floats
        Disturbance of the ``disturbance`` scenario (N m).
    payload : float
        Payload of the ``payload`` scenario (kg).
    engine : str
        ``'block'`` or ``'fast'``.

    Returns
    -------
    SimulationResult
    """
    return run_spec(make_spec(controller, scenario, quick=quick,
                              disturbance=disturbance, payload=payload,
                              engine=engine))

"""Find a control law by name, by ``FILE.py:NAME`` or ``package.module:NAME``.

The paper's three laws and the package's own extensions are registered here;
third-party packages add theirs through the entry-point group
``manipctl.laws`` (each entry point names a :class:`ControlLaw`)::

    [project.entry-points."manipctl.laws"]
    my-law = "mypackage.laws:my_law"
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re

from .base import ControlLaw
from .fingerprint import SourceOnlyLoader, user_code_from_source
from .discontinuous import discontinuous
from .inverse_dynamics import inverse_dynamics
from .lyapunov import lyapunov
from .pd_gravity import pd_gravity, pid_gravity
from .adaptive import slotine_li_adaptive

__all__ = ["register", "get_law", "available_laws", "load_law",
           "PAPER_LAWS", "SystemLaw"]

#: The paper's three laws, in the paper's order (a), (b), (c).
PAPER_LAWS = ("inverse-dynamics", "lyapunov", "discontinuous")

ENTRY_POINT_GROUP = "manipctl.laws"

#: Module-name prefix of a law file loaded from ``FILE.py:NAME``.
USER_MODULE_PREFIX = "manipctl_user_"

_REGISTRY = {}
_entry_points_loaded = False


def register(law, replace=False):
    """Register `law` under its name.

    Parameters
    ----------
    law : ControlLaw
    replace : bool
        Allow replacing a registered law of the same name.

    Returns
    -------
    ControlLaw
        `law` (so ``register`` works as a decorator on a law).

    Raises
    ------
    TypeError
        If `law` is not a :class:`ControlLaw`.
    ValueError
        If the name is taken and `replace` is false.
    """
    if not isinstance(law, ControlLaw):
        raise TypeError(f"only a ControlLaw can be registered, got {law!r}")
    if law.name in _REGISTRY and _REGISTRY[law.name] is not law and not replace:
        raise ValueError(f"a law named {law.name!r} is already registered")
    _REGISTRY[law.name] = law
    return law


for _law in (inverse_dynamics, lyapunov, discontinuous, pd_gravity,
             pid_gravity, slotine_li_adaptive):
    register(_law)


def _load_entry_points():
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    from importlib.metadata import entry_points
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            law = ep.load()
        except Exception as exc:  # a broken plug-in must not break the package
            import warnings

            from ..errors import ManipctlWarning
            warnings.warn(f"law entry point {ep.name!r} failed to load: {exc}",
                          ManipctlWarning, stacklevel=3)
            continue
        if isinstance(law, ControlLaw) and law.name not in _REGISTRY:
            _REGISTRY[law.name] = law


def available_laws():
    """Every registered law, the paper's first.

    Returns
    -------
    list of ControlLaw
    """
    _load_entry_points()
    return list(_REGISTRY.values())


_SPEC = re.compile(r"^(?P<where>.+):(?P<name>[A-Za-z_][A-Za-z0-9_]*)$")


def load_law(spec):
    """Load a law from ``FILE.py:NAME`` or ``package.module:NAME``.

    Parameters
    ----------
    spec : str

    Returns
    -------
    ControlLaw

    Raises
    ------
    ValueError
        If the file or module cannot be loaded or `NAME` is not a law.
    """
    m = _SPEC.match(spec)
    if not m:
        raise ValueError(
            f"law {spec!r}: expected a law name, FILE.py:NAME or "
            "package.module:NAME")
    where, name = m.group("where"), m.group("name")
    if where.endswith(".py"):
        path = os.path.abspath(where)
        if not os.path.isfile(path):
            raise ValueError(f"law {spec!r}: no file {where!r}")
        modname = USER_MODULE_PREFIX + re.sub(r"\W", "_", os.path.splitext(
            os.path.basename(path))[0])
        module_spec = importlib.util.spec_from_file_location(
            modname, path, loader=SourceOnlyLoader(modname, path))
        module = importlib.util.module_from_spec(module_spec)
        import sys
        sys.modules[modname] = module
        try:
            with user_code_from_source():
                module_spec.loader.exec_module(module)
        except (Exception, SystemExit) as exc:  # sys.exit() too: the file's error
            sys.modules.pop(modname, None)
            raise ValueError(
                f"law {spec!r}: {where} failed to run: "
                f"{type(exc).__name__}: {exc}") from None
    else:
        try:
            with user_code_from_source():
                module = importlib.import_module(where)
        except (Exception, SystemExit) as exc:
            raise ValueError(
                f"law {spec!r}: cannot import {where!r}: "
                f"{type(exc).__name__}: {exc}") from None
    law = getattr(module, name, None)
    if not isinstance(law, ControlLaw):
        raise ValueError(
            f"law {spec!r}: {name!r} in {where} is "
            f"{'missing' if law is None else 'not a law made with @mc.control_law'}")
    return law


class SystemLaw(ControlLaw):
    """A hand-written python-control controller, seen as a law.

    The system must have inputs ``qd[i], dqd[i], ddqd[i], q[i], dq[i]`` and
    outputs ``tau[i]``; it runs on the block engine only (the fast engine
    needs the law's torque function).

    Parameters
    ----------
    sys : control.NonlinearIOSystem
    """

    def __init__(self, sys):
        import control as ct
        if not isinstance(sys, ct.NonlinearIOSystem):
            raise TypeError(f"expected a NonlinearIOSystem, got {sys!r}")
        n = sys.noutputs
        want_in = {f"{s}[{i}]" for s in ("qd", "dqd", "ddqd", "q", "dq")
                   for i in range(n)}
        want_out = [f"tau[{i}]" for i in range(n)]
        if sorted(sys.output_labels) != sorted(want_out) \
                or not set(sys.input_labels) <= want_in:
            raise ValueError(
                f"controller system {sys.name!r} must have outputs "
                f"{', '.join(want_out)} and inputs among qd[i], dqd[i], "
                f"ddqd[i], q[i], dq[i]; it has outputs {sys.output_labels} and "
                f"inputs {sys.input_labels}")
        name = re.sub(r"[^a-z0-9]+", "-", (sys.name or "custom").lower()).strip("-")
        if not name or not name[0].isalpha():
            name = "custom-" + (name or "system")
        super().__init__(name, _no_torque, {}, description="hand-written "
                         "python-control system", label=sys.name)
        self.sys = sys
        self.n_joints = n
        self._labels = list(sys.state_labels)
        self.dt = sys.dt

    def n_states(self, n_joints):
        """Number of the system's states.

        Parameters
        ----------
        n_joints : int
            Ignored (the system fixes it).

        Returns
        -------
        int
        """
        return len(self._labels)

    def state_labels(self, n_joints):
        """The system's own state labels.

        Parameters
        ----------
        n_joints : int
            Ignored.

        Returns
        -------
        list of str
        """
        return list(self._labels)

    def column_names(self, n_joints):
        """CSV names of the states (``z[0]`` becomes ``z1``).

        Parameters
        ----------
        n_joints : int
            Ignored.

        Returns
        -------
        list of str
        """
        return [re.sub(r"\[(\d+)\]", lambda m: str(int(m.group(1)) + 1), s)
                for s in self._labels]

    def is_sampled(self, gains):
        """True for a discrete-time system.

        Parameters
        ----------
        gains : dict
            Ignored (a hand-written system has no gain spec).

        Returns
        -------
        bool
        """
        return self.dt not in (0, None)

    def system(self, gains=None, model=None, n_joints=None, sample_time=1e-3,
               name="controller"):
        """The hand-written system itself (its own model and gains).

        Parameters
        ----------
        gains, model, n_joints, sample_time, name
            Ignored: the system was built by hand.

        Returns
        -------
        control.NonlinearIOSystem
        """
        return self.sys


def _no_torque(*args):  # pragma: no cover - never called
    raise TypeError("a hand-written system has no torque function")


def get_law(spec):
    """The :class:`ControlLaw` that `spec` names.

    Parameters
    ----------
    spec : str, ControlLaw or control.NonlinearIOSystem
        A registered name (see :func:`available_laws`), ``FILE.py:NAME``,
        ``package.module:NAME``, a law object, or a hand-written controller
        system.

    Returns
    -------
    ControlLaw

    Raises
    ------
    ValueError
        For an unknown name or a spec that does not load.
    TypeError
        For anything else.
    """
    if isinstance(spec, ControlLaw):
        return spec
    if not isinstance(spec, str):
        import control as ct  # only for a system: names stay light
        if isinstance(spec, ct.NonlinearIOSystem):
            return SystemLaw(spec)
        raise TypeError(
            "controller must be a law name, a ControlLaw or a "
            f"NonlinearIOSystem, got {type(spec).__name__}")
    if spec in _REGISTRY:
        return _REGISTRY[spec]
    if ":" in spec:
        return load_law(spec)
    _load_entry_points()
    if spec in _REGISTRY:
        return _REGISTRY[spec]
    raise ValueError(
        f"unknown law {spec!r}; choose one of "
        f"{', '.join(_REGISTRY)}, or give FILE.py:NAME or package.module:NAME")

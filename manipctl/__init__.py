"""manipctl: robot-arm control with python-control, after Aminzadeh Ghavifekr et al.

A 2-link planar elbow arm hit by a constant unknown torque disturbance, and
three controllers that reject it: (a) inverse dynamics with integral action,
(b) a Lyapunov (Slotine-Li) controller with an integral disturbance estimate,
(c) a discontinuous unit-vector Lyapunov controller.

Typical use::

    import manipctl as mc
    res = mc.simulate("lyapunov", disturbance=(1.0, 0.5), t_final=30)
    res.plot()
"""

__version__ = "0.1.0"

__all__ = [
    "ArmParams", "PlanarArm", "planar_arm", "mass_matrix", "coriolis_matrix", "gravity",
    "kinetic_energy", "potential_energy", "total_energy",
    "forward_dynamics", "inverse_dynamics", "forward_kinematics",
    "arm_system", "reference_system", "acceleration_disturbance",
    "closed_loop", "connection_table", "LeanInterconnect",
    "lean_interconnect",
    "CONTROLLERS", "DEFAULT_GAINS", "make_controller", "validate_gains",
    "control_law", "ControlLaw", "LinearErrorModel", "available_laws", "get_law", "load_law",
    "register_law",
    "Reference", "Sinusoid", "SetPoint", "QuinticMove", "paper_reference",
    "simulate", "make_scenario", "Scenario", "SimulationResult", "load_result",
    "SimulationError", "ManipctlWarning", "ENGINES", "simulate_free",
    "design", "reproduce", "routh_array", "RouthArray", "parse_polynomial",
    "gains_from_poles", "poles_from_spec", "lyapunov_gains_from_poles",
    "verify_gains", "plot_stability_region",
    "linear", "error_tf", "error_tf_mimo", "error_ss", "error_final_value",
    "final_value", "FinalValue", "lyapunov_linear_model", "lyapunov_tf",
    "linearization_check", "exactness_check", "harmonic_residual_check",
    "lyapunov_check", "predict_residual",
]
__all__ += ["ArmModel", "SerialArm", "serial_arm", "arm_from_urdf", "arm"]
__all__ += ["draw_diagram", "draw_error_loop"]
__all__ += ["Actuator", "Friction", "AntiWindup", "Sensors"]
__all__ += ["sweep", "stability_map", "plot_stability_map",
            "SweepResult", "StabilityMap",
            "run_grid", "load_sweep", "robustness_map"]
__all__ += ["margins", "MarginsResult", "tune", "TuneResult"]
__all__ += ["margin_map", "MarginMap"]

# `import manipctl` (and so `manipctl --help`, whose module lives in this
# package) imports nothing heavy: the public names below load on first use
# (PEP 562).  The first name asked for loads them all at once, exactly as an
# eager import would; the compiled engines (numba) load only when used.
_LAZY = {"sweep": "sim.batch", "SweepResult": "sim.batch",
         "Actuator": "sim.effects", "Friction": "sim.effects",
         "AntiWindup": "sim.effects", "Sensors": "sim.sensors",
         "stability_map": "design.stability_map",
         "plot_stability_map": "design.stability_map",
         "StabilityMap": "design.stability_map",
         # sweeps on Dask: dask and xarray load only when one runs
         "run_grid": "grid.run", "load_sweep": ("grid.dataset", "load_dataset"),
         "robustness_map": "grid.maps",
         "margins": "design.margins", "MarginsResult": "design.margins",
         "tune": "design.tune", "TuneResult": "design.tune",
         "margin_map": "design.margin_map", "MarginMap": "design.margin_map"}
_loaded = False


def _load_all():
    """Import every public name of the package (once)."""
    global _loaded
    if not _loaded:
        _loaded = True  # a module that reads manipctl.X while loading
        from .model.two_link import (ArmParams, coriolis_matrix, forward_dynamics,
                          forward_kinematics, gravity, inverse_dynamics,
                          kinetic_energy, mass_matrix, potential_energy, total_energy)
        from .model.planar import PlanarArm, planar_arm
        from .model import ArmModel, SerialArm, arm, arm_from_urdf, serial_arm
        from .sim.block import (LeanInterconnect, acceleration_disturbance,
                             arm_system, closed_loop, connection_table,
                             lean_interconnect, reference_system)
        from .laws import (CONTROLLERS, DEFAULT_GAINS, ControlLaw, LinearErrorModel,
                           available_laws,
                           control_law, get_law, load_law, make_controller,
                           register as register_law, validate_gains)
        from .model.reference import (QuinticMove, Reference, SetPoint, Sinusoid,
                                paper_reference)
        from .sim.free_motion import simulate_free
        from .errors import ManipctlWarning, SimulationError
        from .sim.result import SimulationResult, load_result
        from .sim.engine import ENGINES, simulate
        from .sim.scenario import Scenario, make_scenario

        from . import design
        from . import linear
        from . import reproduce
        from .design import (RouthArray, gains_from_poles,
                             lyapunov_gains_from_poles, parse_polynomial,
                             plot_stability_region, poles_from_spec, routh_array,
                             verify_gains)
        from .linear import (FinalValue, error_final_value, error_ss, error_tf,
                             error_tf_mimo, exactness_check, final_value,
                             harmonic_residual_check, linearization_check,
                             lyapunov_check, lyapunov_linear_model, lyapunov_tf,
                             predict_residual)
        globals().update({k: v for k, v in locals().items()
                          if not k.startswith("_")})


# block diagrams (matplotlib loads when one is drawn)
_LAZY.update({"draw_diagram": "diagram", "draw_error_loop": "diagram"})


def __getattr__(name):
    import importlib
    if name in _LAZY:
        where = _LAZY[name]
        where, attr = where if isinstance(where, tuple) else (where, name)
        return getattr(importlib.import_module(f".{where}", __name__), attr)
    if name.startswith("__"):
        raise AttributeError(f"module 'manipctl' has no attribute {name!r}")
    _load_all()
    if name in globals():
        return globals()[name]
    try:
        return importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module 'manipctl' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))

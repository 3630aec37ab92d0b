"""Physics: arm models and reference trajectories (the bottom layer).

An *arm model* is any object with ``n`` (joints), ``mass(q)``,
``coriolis(q, dq)``, ``gravity(q)``, ``computed_torque(q, dq, w, v)``
(``D v + C w + G`` in one call) and ``acceleration(q, dq, f)``;
:class:`~manipctl.model.two_link.ArmParams` is the paper's 2-link arm,
:func:`~manipctl.model.planar.planar_arm` builds an n-link
:class:`~manipctl.model.planar.PlanarArm`.
"""

from .two_link import ArmParams
from .planar import PlanarArm, planar_arm

__all__ = ["ArmParams", "PlanarArm", "planar_arm", "as_arm_model"]


def as_arm_model(value, name="arm"):
    """Check that `value` is an arm model (None: the Table I arm).

    Parameters
    ----------
    value : arm model or None
        An :class:`ArmParams` or any object with the model interface.
    name : str
        Argument name for the error message.

    Returns
    -------
    arm model

    Raises
    ------
    TypeError
        If `value` lacks the model interface.
    """
    if value is None:
        return ArmParams()
    missing = [m for m in ("mass", "coriolis", "gravity", "computed_torque",
                           "acceleration", "n")
               if not hasattr(value, m)]
    if missing:
        raise TypeError(
            f"{name} must be an ArmParams (or an arm model with n, mass, "
            f"coriolis, gravity, computed_torque, acceleration), got "
            f"{type(value).__name__}")
    return value

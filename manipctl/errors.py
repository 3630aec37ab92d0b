"""The package's own exception and warning classes."""

__all__ = ["SimulationError", "ManipctlWarning"]


class SimulationError(RuntimeError):
    """A simulation that could not be completed (solver failure or work bound)."""


class ManipctlWarning(UserWarning):
    """A result that is valid but suspect (e.g. no convergence guarantee)."""

"""The package's own exception and warning classes."""

import warnings

__all__ = ["SimulationError", "LawError", "ManipctlWarning",
           "ManipctlDeprecationWarning", "deprecated"]


class SimulationError(RuntimeError):
    """A simulation that could not be completed (solver failure or work bound)."""


class LawError(ValueError):
    """A control law's own code raised while a simulation evaluated it.

    The error is the law's, not the package's: the message names the law,
    the simulated time and the law's exception, which is chained as
    ``__cause__`` (its traceback shows the line of the law).

    Parameters
    ----------
    law : str
        The law's name.
    time : float or None
        The simulated time at which the law raised (s), if known.
    error : BaseException
        The law's exception.
    """

    def __init__(self, law, time, error):
        self.law, self.time, self.error = law, time, error
        text = " ".join(str(error).split())
        if len(text) > 100:   # the law's message, not a page of it
            text = text[:100] + "..."
        if isinstance(error, SystemExit):
            what = f"called sys.exit({error.code!r})"
        else:
            what = f"raised {type(error).__name__}" + (f": {text}" if text else "")
        at = f" at t = {time:.6g} s" if time is not None else ""
        super().__init__(f"law {law!r} {what}{at} (an error in the law's "
                         "code, not in manipctl)")

    @classmethod
    def find(cls, law, error):
        """The :class:`LawError` for `error` if the law's code raised it.

        `error` is the law's when its traceback passes through one of the
        law's own functions (its torque or rate function, or the functions
        of a hand-written system); the simulated time is that function's
        first argument, ``t``, in that frame.

        Parameters
        ----------
        law : ControlLaw
            The law the run evaluated.
        error : BaseException
            What the run raised.

        Returns
        -------
        LawError or None
            None if the error did not come from the law's code.
        """
        system = getattr(law, "sys", None)
        codes = {getattr(f, "__code__", None) for f in (
            getattr(law, "torque", None), getattr(law, "rate_function", None),
            getattr(system, "updfcn", None), getattr(system, "outfcn", None))}
        codes.discard(None)
        tb = error.__traceback__
        while tb is not None:
            code = tb.tb_frame.f_code
            if code in codes:
                t = tb.tb_frame.f_locals.get(code.co_varnames[0]) \
                    if code.co_argcount else None
                try:
                    t = float(t)
                except (TypeError, ValueError, OverflowError):
                    t = None
                return cls(law.name, t, error)
            tb = tb.tb_next
        return None


class ManipctlWarning(UserWarning):
    """A result that is valid but suspect (e.g. no convergence guarantee)."""


class ManipctlDeprecationWarning(DeprecationWarning):
    """An old spelling (an option, a config key, a result field) that goes in the next release."""


def deprecated(old, new, *, stacklevel=3):
    """Warn that `old` is the old spelling of `new`.

    Parameters
    ----------
    old, new : str
        The spellings, as the user writes them (``"--controller"``,
        ``"--law"``).
    stacklevel : int
        As :func:`warnings.warn`.

    Returns
    -------
    None
    """
    warnings.warn(f"{old} is deprecated and goes in the next release: write "
                  f"{new}", ManipctlDeprecationWarning, stacklevel=stacklevel)

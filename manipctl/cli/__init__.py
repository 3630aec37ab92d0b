"""The ``manipctl`` command line: a thin argparse front over the API.

Each sub-command lives in its own module of this package, which provides
``add_parser(subparsers)`` and sets ``func`` on its parser.  A handler that
meets bad input raises ``ValueError`` or ``TypeError``; :func:`main` turns it
into one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
import warnings

__all__ = ["main", "build_parser", "CLIError"]

#: Modules that contribute sub-commands, in the order of ``manipctl --help``.
_COMMAND_MODULES = (
    "manipctl.cli.simulate",
    "manipctl.cli.laws",
    "manipctl.cli.arms",
    "manipctl.cli.course",
    "manipctl.cli.linear",
    "manipctl.cli.design",
    "manipctl.cli.region",
    "manipctl.cli.reproduce",
    "manipctl.cli.sweep",
    "manipctl.cli.margins",
    "manipctl.cli.tune",
)


# Anything that starts with '-' and then neither a letter nor '-' is a value
# (a negative number, or text the number grammar then refuses with its own
# message: '-1e-3', '-1+2j', '-.5', '-1_2'); so are '-inf' and '-nan', which
# the number grammar refuses as not finite.  No option of manipctl starts
# with '-' and a digit.
_NEGATIVE_NUMBER = re.compile(r"^-(?![A-Za-z-])|^-(inf|infinity|nan)$",
                              re.IGNORECASE)


class CLIError(ValueError):
    """Bad command-line input (reported on one line, exit status 2)."""


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line and exit status 2.

    It also reads ``-1e-3``, ``-1+2j`` and ``-inf`` as values, not options
    (argparse's own pattern knows only ``-1`` and ``-1.5``), so that the
    number grammar, not argparse, says what is wrong with them.
    """

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message):
        if message.startswith("unrecognized arguments: "):
            message += _unrecognized_hint(message.split(": ", 1)[1].split())
        raise CLIError(f"{self.prog}: {message}")


def _unrecognized_hint(words):
    """What to write instead of the extra `words` argparse did not take.

    ``--gains kd=12 kp=21`` (a space, not a comma) is the usual slip: say
    so; anything else points at the help that lists the options.
    """
    if any("=" in w and not w.startswith("-") for w in words):
        return (" (k=v pairs go in one argument, separated by commas: "
                "--gains kd=12,kp=21)")
    return " (see 'manipctl COMMAND --help' for the options)"


def build_parser():
    """Build the ``manipctl`` argument parser with every sub-command.

    Returns
    -------
    argparse.ArgumentParser
    """
    from .. import __version__
    parser = _Parser(
        prog="manipctl",
        description="Robot-arm disturbance rejection with python-control "
                    "(the paper's three controllers for a 2-link elbow arm, "
                    "and any control law you write: see 'manipctl laws').")
    parser.add_argument("--version", action="version",
                        version=f"manipctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND",
                                parser_class=_Parser)
    sub.required = True
    for name in _COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def main(argv=None):
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 on success, 2 on bad input (a user law that raises or
        calls ``sys.exit`` included: :class:`~manipctl.errors.LawError`), 1
        on a failed run or an internal error (reported on one line, without
        a traceback).
    """
    from ..errors import ManipctlWarning
    from ..vocabulary import ManipctlDeprecationWarning

    def show_warning(message, category, filename, lineno, file=None,
                     line=None):
        print(f"manipctl: warning: {message}", file=sys.stderr)

    # Warnings become one line each, for this call only (main() is also
    # called in-process, by tests and notebooks).
    with warnings.catch_warnings():
        warnings.showwarning = show_warning
        warnings.simplefilter("always", ManipctlWarning)
        # an old spelling (--controller, a flat simulate config) says so
        warnings.simplefilter("always", ManipctlDeprecationWarning)
        return _run(argv)


def _run(argv):
    """Parse and dispatch; map every failure to one line and a status."""
    from ..errors import SimulationError

    try:
        # argparse's own exits (--help, --version) pass through, status 0
        args = build_parser().parse_args(argv)
        # the command line as typed, for the provenance of what it writes
        args.command_line = ["manipctl"] + list(
            sys.argv[1:] if argv is None else argv)
        try:
            status = args.func(args)
            # flush here, not at exit, so that a closed pipe is seen below
            sys.stdout.flush()
        except SystemExit as exc:
            # No command of manipctl exits this way: user code did (a law
            # file calling sys.exit()).  Never a silent exit 0.
            raise ValueError(f"user code called sys.exit({exc.code!r}) "
                             "while the command ran (a law file?); a law "
                             "must return its torque, not exit") from None
    except (CLIError, ValueError, TypeError) as exc:
        text = " ".join(str(exc).split())
        if not text.startswith("manipctl"):
            text = f"manipctl: error: {text}"
        print(text, file=sys.stderr)
        return 2
    except SimulationError as exc:
        print(f"manipctl: simulation failed: {' '.join(str(exc).split())}",
              file=sys.stderr)
        return 1
    except BrokenPipeError:
        # The reader of our output left (`manipctl laws | head -1`): not an
        # error of the user's input, so no message, and the shell's status
        # of a closed pipe (128 + SIGPIPE), as other Unix tools end.
        _discard_stdout()
        return 141
    except OSError as exc:
        print(f"manipctl: error: {exc.strerror or exc}: "
              f"{getattr(exc, 'filename', '') or ''}".rstrip(": "),
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("manipctl: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 -- the last line of defence
        text = " ".join(str(exc).split())[:200] or "(no message)"
        where = _user_frame(exc)
        if where is not None:
            # raised in a law file the user gave (outside a simulation,
            # which names the law itself): their error, not a bug of ours
            print(f"manipctl: error: {where} raised {type(exc).__name__}: "
                  f"{text} (an error in that file, not in manipctl)",
                  file=sys.stderr)
            return 2
        # A bug, not bad input: still one line, never a traceback; the
        # exception type tells a bug report where to look.
        print(f"manipctl: internal error ({type(exc).__name__}): {text}; "
              "please report it", file=sys.stderr)
        return 1
    return 0 if status is None else int(status)


def _discard_stdout():
    """Point standard output at the null device after its pipe closed, so
    that Python's flush at exit does not report the closed pipe again."""
    import os
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass  # not a real file (a test's capture): nothing to flush there


def _user_frame(exc):
    """``'FILE.py, line N, in NAME'`` of the innermost frame of `exc` in a law
    file loaded from ``FILE.py:NAME``, or None."""
    import os
    try:
        from ..laws.registry import USER_MODULE_PREFIX
    except Exception:  # noqa: BLE001 -- the handler itself must not fail
        return None
    found = None
    tb = exc.__traceback__
    while tb is not None:
        frame = tb.tb_frame
        if str(frame.f_globals.get("__name__", "")).startswith(
                USER_MODULE_PREFIX):
            found = (f"{os.path.basename(frame.f_code.co_filename)}, line "
                     f"{tb.tb_lineno}, in {frame.f_code.co_name}")
        tb = tb.tb_next
    return found


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

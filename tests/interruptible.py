"""Start ``python -m manipctl ...`` so that SIGINT interrupts it, as Ctrl-C does.

A test run started in the background (``make test &`` from a script, a CI
runner's shell without job control) hands SIGINT to its children *ignored*,
and Python then never installs the handler that turns it into
``KeyboardInterrupt``: a test that sends SIGINT would see the command finish
as if nothing had happened.  This command line installs the handler first.
"""

import sys


def manipctl_command(*args):
    """The argv of ``python -m manipctl *args`` with SIGINT interrupting it.

    Parameters
    ----------
    *args : str
        The command's arguments (``"sweep", "--config", ...``).

    Returns
    -------
    list of str
    """
    return [sys.executable, "-c",
            "import runpy, signal, sys; "
            "signal.signal(signal.SIGINT, signal.default_int_handler); "
            "sys.argv = ['manipctl'] + sys.argv[1:]; "
            "runpy.run_module('manipctl', run_name='__main__', "
            "alter_sys=True)",
            *map(str, args)]

"""The Ctrl-C tests' launcher interrupts a command even if SIGINT is ignored."""

import signal
import subprocess
import sys
import time

import pytest

from .interruptible import manipctl_command

# about half a minute of work (the block engine, 2000 s of arm time)
LONG = ("simulate", "--t-final", "2000")


@pytest.mark.slow  # two subprocesses of several seconds each
@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("launcher", ["plain", "interruptible"])
def test_sigint_interrupts_even_when_inherited_ignored(launcher):
    # as in a test run started with `&` by a shell without job control
    argv = [sys.executable, "-m", "manipctl", *LONG] if launcher == "plain" \
        else manipctl_command(*LONG)
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, text=True)
    finally:
        signal.signal(signal.SIGINT, old)
    try:
        time.sleep(3.0)  # well into the simulation
        proc.send_signal(signal.SIGINT)
        if launcher == "plain":
            # the reason the launcher exists: the plain command ignores it
            time.sleep(2.0)
            assert proc.poll() is None
            return
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 130, err
        assert "interrupted" in err and "Traceback" not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()

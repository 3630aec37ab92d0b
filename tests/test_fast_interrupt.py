"""Issue 22, class 4: a law that never returns, and Ctrl-C, on the engines.

Before, a law looping forever on the fast engine ignored Ctrl-C and
``max_wall_time`` (compiled code never returns to the interpreter), and
Ctrl-C during numba's compile could be swallowed.  Now the compiled work runs
in a worker thread (the GIL released) while the caller waits in short
intervals (:func:`manipctl.sim._bounds.in_worker`).

A hung worker cannot be stopped, only abandoned, so every hang is made in a
child process.  No timing here depends on the machine's load: a child says
when it is ready (a line on stderr, or numba's cache file of the compiled
run), the test then signals it and waits without a tight timeout; the
bounded outcome is checked against the limit plus a margin far beyond any
scheduling delay.
"""

import glob
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from manipctl.errors import SimulationError
from manipctl.sim import _bounds

from .interruptible import manipctl_command

pytestmark = pytest.mark.skipif(sys.platform == "win32",
                                reason="POSIX signals")

# seconds a bounded run may take beyond its limit: the wait wakes every
# _bounds.POLL = 0.05 s, so anything near this is a hang, not load
MARGIN = 30.0

LAWS = textwrap.dedent('''
    import sys
    import manipctl as mc

    @mc.control_law(name="hangs-at-once", gains={"kp": 100.0, "kd": 20.0})
    def hangs_at_once(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        print("hanging", file=sys.stderr, flush=True)
        while True:
            pass

    @mc.control_law(name="hangs-later", gains={"kp": 100.0, "kd": 20.0})
    def hangs_later(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        s = 0.0
        while t > 0.5 and s >= 0.0:   # forever, once t > 0.5 s
            s += 1.0
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq) + 0 * s

    @mc.control_law(name="pd-compiles", gains={"kp": 100.0, "kd": 20.0})
    def pd_compiles(t, q, dq, qd, dqd, ddqd, xc, k, arm):
        return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)
''')


@pytest.fixture
def laws(tmp_path):
    path = tmp_path / "laws.py"
    path.write_text(LAWS, encoding="utf-8")
    cache = tmp_path / "cache"
    cache.mkdir()
    env = dict(os.environ, MANIPCTL_CACHE_DIR=str(cache),
               PYTHONPATH=os.pathsep.join(
                   [str(tmp_path)] + [p for p in (
                       os.environ.get("PYTHONPATH"),) if p]))
    return path, cache, env


def _script(code):
    """argv of a Python child running `code` with SIGINT interrupting it."""
    return [sys.executable, "-c",
            "import signal; signal.signal(signal.SIGINT, "
            "signal.default_int_handler)\n" + textwrap.dedent(code)]


# a child not ready after this long is hung (the old code's failure mode):
# it is killed, so the test fails instead of waiting for pytest's timeout
READY = 900.0


def _wait_for_line(proc, needle):
    """Read the child's stderr until a line holds `needle`; the lines read."""
    lines = []
    watchdog = threading.Timer(READY, proc.kill)
    watchdog.start()
    try:
        for line in proc.stderr:
            lines.append(line)
            if needle in line:
                return lines
    finally:
        watchdog.cancel()
    raise AssertionError(f"child ended before {needle!r}: {''.join(lines)}")


def _wait_for_file(proc, folder, pattern):
    """Wait until `folder` holds a file matching `pattern` (or fail)."""
    deadline = time.monotonic() + READY
    while not glob.glob(os.path.join(folder, pattern)):
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "child not ready"
        time.sleep(0.02)


def _interrupt(proc):
    proc.send_signal(signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return out, err


# ---------------------------------------------------------------------------
# in_worker, in this process (nothing hangs for good)
# ---------------------------------------------------------------------------

def test_in_worker_returns_and_raises_what_the_job_does():
    assert _bounds.in_worker(divmod, 7, 2) == (3, 1)
    with pytest.raises(ZeroDivisionError) as info:
        _bounds.in_worker(divmod, 1, 0)
    # the job's own traceback is kept (the law's line, for a law's error)
    frames = []
    tb = info.value.__traceback__
    while tb is not None:
        frames.append(tb.tb_frame.f_code.co_name)
        tb = tb.tb_next
    assert "_loop" in frames


def test_in_worker_honours_max_wall_and_sets_cancel():
    release = threading.Event()
    cancel = threading.Event()
    start = time.perf_counter()
    with pytest.raises(SimulationError, match="limit"):
        _bounds.in_worker(release.wait, max_wall=0.2,
                          on_timeout=lambda: SimulationError("limit"),
                          cancel=cancel)
    elapsed = time.perf_counter() - start
    release.set()  # let the abandoned job end
    assert cancel.is_set()
    assert 0.2 <= elapsed < 0.2 + MARGIN


def test_in_worker_is_interrupted_by_sigint():
    release = threading.Event()
    cancel = threading.Event()
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    main = threading.main_thread().ident
    # the signal is sent once the job runs (it sets `started`)
    started = threading.Event()

    def job():
        started.set()
        release.wait()

    def send():
        started.wait()
        signal.pthread_kill(main, signal.SIGINT)

    sender = threading.Thread(target=send)
    sender.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            _bounds.in_worker(job, cancel=cancel)
    finally:
        signal.signal(signal.SIGINT, old)
        release.set()
        sender.join()
    assert cancel.is_set()
    # the next job runs (on a fresh worker, or on the abandoned one once
    # its job has ended)
    assert _bounds.in_worker(divmod, 9, 4) == (2, 1)


# ---------------------------------------------------------------------------
# A law that never returns, in a child process
# ---------------------------------------------------------------------------

def test_a_law_hanging_at_the_initial_state_is_bounded_by_max_wall_time(laws):
    # the plain-Python probe of the fast engine meets it before any compile
    path, cache, env = laws
    code = '''
        import time
        import manipctl as mc
        from laws import hangs_at_once
        start = time.perf_counter()
        try:
            mc.simulate(hangs_at_once, engine="fast", max_wall_time=1.0)
        except mc.SimulationError as exc:
            print("bounded", time.perf_counter() - start, exc, flush=True)
    '''
    proc = subprocess.run(_script(code), capture_output=True, text=True,
                          env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    word, elapsed, msg = proc.stdout.split(" ", 2)
    assert word == "bounded"
    assert 1.0 <= float(elapsed) < 1.0 + MARGIN
    assert "max_wall_time" in msg and "did not return at the initial state" \
        in msg


def test_ctrl_c_stops_a_law_hanging_at_the_initial_state(laws):
    path, cache, env = laws
    proc = subprocess.Popen(
        manipctl_command("simulate", "--engine", "fast", "--law",
                         f"{path}:hangs_at_once", "--t-final", "1"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    _wait_for_line(proc, "hanging")  # the law runs: its loop comes next
    _, err = _interrupt(proc)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err


@pytest.mark.slow  # compiles the law (10-60 s)
def test_a_compiled_law_that_never_returns_is_bounded_and_interruptible(
        laws, seed_loop):
    """max_wall_time bounds it; Ctrl-C then stops a second run: exit 130."""
    path, cache, env = laws
    seed_loop(cache)   # the integrator compiled already: the law compiles
    code = f'''
        import sys, time
        import manipctl as mc
        from manipctl.cli import main
        from laws import hangs_later
        start = time.perf_counter()
        try:
            mc.simulate(hangs_later, engine="fast", t_final=1.0,
                        max_wall_time=2.0)
        except mc.SimulationError as exc:
            print("bounded", time.perf_counter() - start, flush=True)
        # compiled and cached now: this run is in the law's loop at once
        print("ready", file=sys.stderr, flush=True)
        sys.exit(main(["simulate", "--engine", "fast", "--law",
                       {str(path) + ":hangs_later"!r}, "--t-final", "1"]))
    '''
    proc = subprocess.Popen(_script(code), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    _wait_for_line(proc, "ready")
    time.sleep(0.5)  # into the run (if not, the signal still stops it)
    out, err = _interrupt(proc)
    # the bound: the compile is not counted (the clock starts at the run)
    word, elapsed = out.split()
    assert word == "bounded"
    assert 2.0 <= float(elapsed)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err


@pytest.mark.slow  # compiles the law twice (20-120 s)
def test_ctrl_c_during_the_compile_exits_130_and_leaves_a_usable_cache(laws):
    path, cache, env = laws
    argv = manipctl_command("simulate", "--engine", "fast", "--law",
                            f"{path}:pd_compiles", "--t-final", "1")
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    _wait_for_line(proc, "compiling the fast engine")
    # the probe is compiled and cached: the run's integrator compiles now
    _wait_for_file(proc, cache / "fast" / "__pycache__", "*._probe-*.nbi")
    # before: could be swallowed (exit 0) or end in "no compiled object yet"
    # (exit 1); now the compile runs in a worker and this thread only waits
    _, err = _interrupt(proc)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    # no half-written file: numba and the engine write by rename
    left = [os.path.join(d, f) for d, _, fs in os.walk(cache) for f in fs
            if ".tmp" in f]
    assert left == []
    done = subprocess.run(argv, capture_output=True, text=True, env=env,
                          timeout=1800)
    assert done.returncode == 0, done.stderr
    assert "max |error|" in done.stdout


@pytest.mark.slow  # compiles the law's sweep kernel (20-120 s)
def test_ctrl_c_stops_a_sweep_whose_law_never_returns(laws, seed_loop):
    """The batched kernel runs in a worker thread too (issue 22, class 4).

    The compiled probe at the initial state passes (t = 0); every member
    then loops for ever once t > 0.5 s, inside the sweep's kernel.  Called
    from the main thread, that kernel never returned to the interpreter
    and the SIGINT was never handled (the old code's failure: the child is
    killed after 300 s and the exit status is not 130).
    """
    path, cache, env = laws
    # the integrator's single-run part compiled already, not its sweep
    # functions: their files, written once the kernel is compiled, are the
    # sign that the members are about to run (waited for below)
    seed_loop(cache, skip=("_sweep",))
    code = '''
        import sys
        import manipctl as mc
        from manipctl.sim.batch import sweep
        from laws import hangs_later
        print("ready", file=sys.stderr, flush=True)
        try:
            sweep(hangs_later, {"kp": [100.0, 120.0]}, t_final=1.0,
                  progress=False)
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr, flush=True)
            sys.exit(130)
        sys.exit(0)
    '''
    proc = subprocess.Popen(_script(code), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    _wait_for_line(proc, "ready")
    # into the kernel: its module (and numba's index beside it) is written
    # once the compile is done; the members reach t = 0.5 s at once after
    _wait_for_file(proc, cache / "fast" / "__pycache__", "*._sweep_*.nbi")
    time.sleep(1.0)
    out, err = _interrupt(proc)
    assert proc.returncode == 130, err
    assert "interrupted" in err

"""``manipctl sweep --scheduler``: a Dask scheduler and two workers started as
separate processes on 127.0.0.1 (issue 16).

The scheduler picks its own free port and writes its address to a scheduler
file (no port race); readiness is awaited with generous bounds; the
processes are always terminated.  The Dataset the command writes must equal
the in-process (LocalCluster) Dataset and every member's ``simulate`` run.
"""

import contextlib
import json
import os
import pathlib
import subprocess
import sys
import time

import pytest

from manipctl.cli import main
from manipctl.grid.config import parse_config
from manipctl.grid.dataset import load_dataset
from manipctl.grid.run import run_grid

from .interruptible import manipctl_command
from .test_grid import GRID_A, _check_members, _same

pytest.importorskip("distributed")

ROOT = pathlib.Path(__file__).resolve().parents[1]
# generous: the machine may be shared and the workers import numba
READY_S = 900


def _stop(proc):
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=30)


@contextlib.contextmanager
def _scheduler_and_workers(tmp_path, n_workers=2):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    sfile = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    procs = []
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler",
             "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(sfile)],
            env=env, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path))
        deadline = time.monotonic() + READY_S
        while not sfile.exists() or not sfile.read_text().strip():
            assert procs[0].poll() is None, "the scheduler exited"
            assert time.monotonic() < deadline, "no scheduler file"
            time.sleep(0.2)
        address = json.loads(sfile.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(n_workers):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker",
                 "--scheduler-file", str(sfile), "--nthreads", "1",
                 "--nworkers", "1", "--no-nanny", "--no-dashboard",
                 "--host", "127.0.0.1", "--name", f"w{i}",
                 "--local-directory", str(tmp_path / f"w{i}")],
                env=env, stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path))
        from distributed import Client
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(n_workers, timeout=READY_S)
            assert len(client.scheduler_info()["workers"]) == n_workers
        yield address
    finally:
        for proc in reversed(procs):
            _stop(proc)
        log.close()


@pytest.mark.slow
def test_sweep_on_a_scheduler_with_two_worker_processes(tmp_path, capsys):
    import tomllib  # noqa: F401 -- the grid is written as TOML below
    grid = tmp_path / "grid.toml"
    grid.write_text(
        'law = "inverse-dynamics"\nengine = "fast"\n'
        "[fixed]\nt_final = 3.0\nstate_bound = 50.0\n"
        "gains = {kd = 2.0, kp = 5.0}\n"
        "[grid]\nki = [1.0, 400.0]\npayload = [0.0, 0.5]\n"
        "disturbance = [[0.0, 0.0], [1.0, 0.5], [4.0, -2.0]]\n"
        "[output]\ntrajectory_rate = 10\nlast = 1.0\n")
    cfg = parse_config(GRID_A)
    out = tmp_path / "dist.nc"
    with _scheduler_and_workers(tmp_path) as address:
        status = main(["sweep", "--config", str(grid), "--out", str(out),
                       "--scheduler", address, "--chunk-size", "2",
                       "--no-progress"])
    text = capsys.readouterr()
    assert status == 0, text.err
    assert f"on {address}" in text.out
    remote = load_dataset(out)
    # the same grid, in this process on one thread worker, one chunk
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as lc, Client(lc) as client:
        local = run_grid(cfg, client=client, chunk_size=12)
    # the files differ only in the (canonical) source of the grid
    assert json.loads(remote.attrs["config"]) == json.loads(local.attrs["config"])
    _same(local, remote)
    assert int(remote["diverged"].sum()) > 0
    _check_members(remote, cfg, "fast", last=1.0)


@pytest.mark.slow
def test_ctrl_c_then_rerun_resumes(tmp_path):
    """SIGINT to ``manipctl sweep`` after its first finished chunk: exit 130,
    no results file, the finished chunks on disk; the same command again
    computes only the rest and writes the Dataset of an uninterrupted run."""
    import signal

    grid = tmp_path / "grid.toml"
    # members long enough (about 0.1 s each) that the other 11 cannot all
    # finish in the moment between seeing the first chunk and the signal
    grid.write_text('law = "inverse-dynamics"\nengine = "block"\n'
                    "[fixed]\nt_final = 10.0\n"
                    "[grid]\nkp = [10.0, 20.0, 40.0, 80.0]\n"
                    "payload = [0.0, 0.3, 0.6]\n")
    out = tmp_path / "r.nc"
    parts = tmp_path / "r.nc.parts"
    cmd = [sys.executable, "-m", "manipctl", "sweep", "--config", str(grid),
           "--out", str(out), "--workers", "1", "--chunk-size", "1",
           "--no-progress"]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    # SIGINT must interrupt it even if this test run ignores SIGINT
    proc = subprocess.Popen(manipctl_command(*cmd[3:]), env=env, cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        deadline = time.monotonic() + READY_S
        while not (parts.is_dir() and list(parts.glob("*.npz"))):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no chunk finished"
            time.sleep(0.02)
        # frozen first, so that however loaded the machine, no chunk is
        # stored between the check above and the interrupt; SIGINT is then
        # the first thing it handles when it runs again
        proc.send_signal(signal.SIGSTOP)
        proc.send_signal(signal.SIGINT)
        proc.send_signal(signal.SIGCONT)
        _, err = proc.communicate(timeout=600)
    finally:
        _stop(proc)
    done = list(parts.glob("*.npz"))
    if proc.returncode == 0:  # pragma: no cover - finished before the signal
        pytest.fail("the sweep finished before it could be interrupted")
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not out.exists()
    assert 1 <= len(done) < 12
    assert not list(parts.glob(".tmp-*"))

    rerun = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True,
                           text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert "resuming" in rerun.stdout and "12 ok" in rerun.stdout
    assert not parts.exists()
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as lc, Client(lc) as client:
        whole = run_grid(str(grid), client=client, chunk_size=12)
    _same(whole, load_dataset(out))

"""Sweeps whose results can be trusted (issue 22, and the sweep item of issue 21).

* a resume reuses finished members only for the same law -- its code, the
  user modules it imports, this package and the versions it runs on -- the
  same grid and the same engine; after any change the members are
  computed again, with a warning naming the change;
* the law is loaded once: editing it during a sweep never mixes two laws
  into one Dataset (a worker that loads a changed law refuses, naming it);
* part files are data: a forged, truncated or malformed part is removed and
  its members computed again (checked exhaustively by hypothesis);
* a symlinked parts folder, a missing ``sweep`` extra, a scheduler that
  never answers, grids too large to allocate, megabyte values and an
  ``rtol`` that ``simulate`` refuses are each one line, exit status 2.

Members are checked against individual ``simulate`` runs of the same law
(block engine, to 1e-10) with the helpers of ``test_grid``.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
import uuid
import warnings

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main
from manipctl.errors import ManipctlWarning
from manipctl.grid import config as grid_config
from manipctl.grid.config import LawChanged, load_config, parse_config
from manipctl.grid.parts import PartStore
from manipctl.grid.run import run_chunk, run_grid
from manipctl.laws.fingerprint import describe_changes, law_fingerprint

from .test_grid import _check_members, _same

pytest.importorskip("distributed")
pytest.importorskip("xarray")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as lc, Client(lc) as client:
        yield client


def _law_files(folder, factor=1.0, scale="1.0"):
    """A law file importing a helper module (unique names: no cache)."""
    helper = f"sweep_helper_{uuid.uuid4().hex[:8]}"
    (folder / f"{helper}.py").write_text(f"FACTOR = {factor!r}\n")
    law = folder / "mylaw.py"
    law.write_text(textwrap.dedent(f"""
        import manipctl as mc
        import {helper} as helper

        @mc.control_law(name="pd-helper", gains={{"kp": 30.0, "kd": 10.0}})
        def pd_helper(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return arm.gravity(q) + {scale} * helper.FACTOR * (
                k.kp * (qd - q) + k.kd * (dqd - dq))
    """))
    return helper, law


def _grid_file(folder, members=8):
    kp = [10.0, 20.0, 30.0, 40.0][:max(1, members // 2)]
    path = folder / "grid.toml"
    path.write_text('law = "mylaw.py:pd_helper"\nengine = "block"\n'
                    "[fixed]\nt_final = 0.5\n"
                    f"[grid]\nkp = {kp}\npayload = [0.0, 0.5]\n"
                    "[output]\nlast = 0.2\n")
    return path


def _interrupt_after(monkeypatch, n, then=None):
    """PartStore.write stops the sweep (as Ctrl-C) after `n` parts, or
    calls `then()` after the first part and goes on."""
    real = PartStore.write
    count = []

    def write(store, rec):
        real(store, rec)
        count.append(1)
        if then is not None and len(count) == 1:
            then()
        if n is not None and len(count) == n:
            raise KeyboardInterrupt

    monkeypatch.setattr(PartStore, "write", write)
    return real


# ---------------------------------------------------------------------------
# The law's dependency fingerprint
# ---------------------------------------------------------------------------

def test_fingerprint_covers_imported_modules_closures_and_versions(
        tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    helper, law_path = _law_files(tmp_path)
    spec = f"{law_path}:pd_helper"
    a = law_fingerprint(mc.get_law(spec))
    # loading the same files again: the same fingerprint
    assert law_fingerprint(mc.get_law(spec)) == a
    assert f"file:{os.path.realpath(tmp_path / (helper + '.py'))}" in a.parts
    # the imported module changes (as a new process would see it)
    (tmp_path / f"{helper}.py").write_text("FACTOR = 2.0\n")
    sys.modules.pop(helper)
    b = law_fingerprint(mc.get_law(spec))
    assert b.digest != a.digest
    assert describe_changes(a.parts, b.parts) == [f"{helper}.py changed"]
    # a law built in a function: its closure's values count
    def make(gain):
        @mc.control_law(name="closure-law", gains={"kp": 1.0})
        def law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return gain * (qd - q)
        return law
    assert law_fingerprint(make(1.0)).digest == \
        law_fingerprint(make(1.0)).digest
    assert law_fingerprint(make(1.0)).digest != \
        law_fingerprint(make(2.0)).digest
    # the versions the results depend on are parts of it
    for key in ("python", "manipctl", "numpy", "scipy", "numba", "control"):
        assert key in a.parts
    changed = dict(a.parts, numba="0.1")
    assert describe_changes(a.parts, changed) == \
        [f"numba {a.parts['numba']} -> 0.1"]


# ---------------------------------------------------------------------------
# Resume after a change; a change during the run
# ---------------------------------------------------------------------------

def test_resume_after_a_change_to_an_imported_module_recomputes(
        cluster, tmp_path, monkeypatch):
    """The old code said 'resuming ... 8 ok' with members of the old law."""
    monkeypatch.syspath_prepend(str(tmp_path))
    helper, _ = _law_files(tmp_path, factor=1.0)
    grid = _grid_file(tmp_path)
    out = tmp_path / "r.nc"
    old = load_config(grid)
    real = _interrupt_after(monkeypatch, 2)
    with pytest.raises(KeyboardInterrupt):
        run_grid(old, out, client=cluster, chunk_size=2)
    monkeypatch.setattr(PartStore, "write", real)
    assert len(list((tmp_path / "r.nc.parts").glob("*.npz"))) == 2

    # the module the law imports changes; a new process loads it anew
    (tmp_path / f"{helper}.py").write_text("FACTOR = 2.0\n")
    sys.modules.pop(helper)
    new = load_config(grid)
    assert new.fingerprint() != old.fingerprint()
    lines = []
    with pytest.warns(ManipctlWarning, match=f"4 finished members .*"
                      f"{helper}.py changed.*computed again"):
        ds = run_grid(new, out, client=cluster, chunk_size=2,
                      report=lines.append)
    assert lines == []  # nothing was resumed
    _check_members(ds, new, "block", last=0.2)
    assert ds.attrs["law_hash"] == new.law_hash
    prov = json.loads(ds.attrs["provenance"])
    assert prov["law"]["fingerprint"] == new.law_hash
    # the change matters: the first member of the old law differs
    first = old.scenario_kwargs(old.member_values((0, 0)))
    res = mc.simulate(first.pop("controller"), first.pop("gains"), **first)
    assert abs(float(ds["rms_error"].isel(kp=0, payload=0, joint=0))
               - np.sqrt(np.mean((res.q - res.qd)[0] ** 2))) > 1e-6
    assert not (tmp_path / "r.nc.parts").exists()


def test_same_law_resumes_and_says_so(cluster, tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    _law_files(tmp_path)
    cfg = load_config(_grid_file(tmp_path))
    out = tmp_path / "r.nc"
    real = _interrupt_after(monkeypatch, 2)
    with pytest.raises(KeyboardInterrupt):
        run_grid(cfg, out, client=cluster, chunk_size=2)
    monkeypatch.setattr(PartStore, "write", real)
    lines = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", ManipctlWarning)
        ds = run_grid(load_config(_grid_file(tmp_path)), out, client=cluster,
                      chunk_size=2, report=lines.append)
    assert lines == [f"resuming from {out}.parts: 4 of 8 members done"]
    _same(ds, run_grid(cfg, client=cluster, chunk_size=8))


def test_law_edited_during_the_sweep_never_mixes(cluster, tmp_path,
                                                 monkeypatch):
    """The old code executed the law file again for every chunk (every
    member): an edit during the run gave a Dataset half old, half new."""
    monkeypatch.syspath_prepend(str(tmp_path))
    _, law_path = _law_files(tmp_path)
    cfg = load_config(_grid_file(tmp_path))
    ref = run_grid(cfg, client=cluster, chunk_size=8)

    def edit():
        law_path.write_text(law_path.read_text().replace("1.0 *", "3.0 *"))

    real = _interrupt_after(monkeypatch, None, then=edit)
    ds = run_grid(cfg, tmp_path / "r.nc", client=cluster, chunk_size=1)
    monkeypatch.setattr(PartStore, "write", real)
    assert "3.0 *" in law_path.read_text()
    _same(ref, ds)
    _check_members(ds, cfg, "block", last=0.2)
    # a worker in another process loads the file once and checks it: the
    # edited law is refused, naming the file
    monkeypatch.setattr(grid_config, "_LOADED", {})
    with pytest.raises(LawChanged, match="mylaw.py changed.*mix two laws"):
        run_chunk(cfg, "block", np.array([0]))
    with pytest.raises(LawChanged):
        cfg.law_object()


# ---------------------------------------------------------------------------
# Part files are data
# ---------------------------------------------------------------------------

def _small():
    return {"law": "inverse-dynamics", "engine": "block",
            "fixed": {"t_final": 0.3},
            "grid": {"kp": [5.0, 20.0], "payload": [0.0, 0.5]}}


def test_forged_and_broken_parts_are_recomputed(cluster, tmp_path):
    """Old code: index -1 landed forged values in the last member ('4 ok'),
    a part with only 'index' wrote uninitialised memory, a truncated part
    was an internal error."""
    cfg = parse_config(_small())
    ref = run_grid(cfg, client=cluster, chunk_size=4)
    out = tmp_path / "r.nc"
    store = PartStore(out, cfg, "block", 2, None)  # law (a): 2 states
    good = run_chunk(cfg, "block", np.array([0, 1]))
    store.write(good)
    folder = tmp_path / "r.nc.parts"
    forged = {k: v.copy() for k, v in good.items()}
    forged["index"] = np.array([2, -1])
    forged["rms_error"][:] = 123.0
    np.savez(folder / f"{store.key}-000000002-2.npz", **forged)
    np.savez(folder / f"{store.key}-000000003-1.npz", index=np.array([3]))
    data = (folder / f"{store.key}-000000000-2.npz").read_bytes()
    (folder / f"{store.key}-000000001-1.npz").write_bytes(data[:len(data) // 2])
    with pytest.warns(ManipctlWarning) as caught:
        ds = run_grid(cfg, out, client=cluster, chunk_size=1)
    text = " | ".join(str(w.message) for w in caught)
    assert "000000002-2.npz: a member number is outside 0..3" in text
    assert "000000003-1.npz: missing diverged" in text
    assert "000000001-1.npz: unreadable" in text
    _same(ref, ds)
    assert float(ds["rms_error"].max()) < 1.0
    assert not folder.exists()


_KEYS = ("index", "max_abs_error_last", "rms_error", "peak_abs_u",
         "final_error", "final_state", "diverged", "diverged_time", "nfev",
         "status", "message")


@pytest.fixture(scope="module")
def good_record():
    cfg = parse_config(_small())
    return cfg, run_chunk(cfg, "block", np.array([1, 2]))


def _mutate(rec, kind, key, value, cut):
    """A copy of `rec` damaged one way; None: the bytes are truncated."""
    rec = {k: v.copy() for k, v in rec.items()}
    if kind == "drop":
        rec.pop(key)
    elif kind == "extra":
        rec["extra_" + key] = rec[key]
    elif kind == "dtype":
        rec[key] = rec[key].astype("S" if rec[key].dtype.kind == "U" else
                                   np.float32)
    elif kind == "shape":
        rec[key] = np.concatenate([rec[key], rec[key][:1]])
    elif kind == "index":
        rec["index"] = rec["index"].copy()
        rec["index"][1] = value
    elif kind == "nan" and rec[key].dtype.kind == "f" and rec[key][0].size:
        rec[key][0] = np.nan
    elif kind == "status":
        rec["status"] = np.array(["ok", "forged"])
    return rec


def test_part_files_hypothesis(good_record):
    """Whatever a part file holds, load() never raises, and trusts it only
    when it is the chunk that was written."""
    from hypothesis import given, settings, strategies as st
    cfg, rec = good_record
    size = cfg.size

    @settings(max_examples=150, deadline=None)
    @given(kind=st.sampled_from(["none", "drop", "extra", "dtype", "shape",
                                 "index", "nan", "status", "truncate"]),
           key=st.sampled_from(_KEYS),
           value=st.sampled_from([-1, 1, size, 2 ** 40, -2 ** 40]),
           cut=st.floats(0.0, 0.999))
    def check(kind, key, value, cut):
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "r.nc")
            store = PartStore(out, cfg, "block",
                              cfg.law_object().n_states(cfg.links), None)
            bad = _mutate(rec, kind, key, value, cut)
            name = os.path.join(tmp, "r.nc.parts",
                                f"{store.key}-000000001-2.npz")
            store.write(bad if kind not in ("drop", "extra", "dtype",
                                            "shape") else rec)
            if kind in ("drop", "extra", "dtype", "shape"):
                np.savez(name, **bad)
            if kind == "truncate":
                data = open(name, "rb").read()
                open(name, "wb").write(data[:int(cut * len(data))])
            parts, notes = store.load()
            # the damage that leaves a valid chunk: none, or a NaN where a
            # finished member holds NaN anyway (diverged_time), or in an
            # array without entries (no controller states)
            intact = kind == "none" or (kind == "nan" and (
                key == "diverged_time" or rec[key].dtype.kind != "f"
                or rec[key][0].size == 0))
            if intact:
                assert notes == [] and len(parts) == 1
                for k in rec:
                    np.testing.assert_array_equal(parts[0][k], bad[k])
            else:
                assert parts == [] and len(notes) == 1, (kind, key, notes)
                assert "computed again" in notes[0]
                assert not os.path.exists(name)

    check()


def test_symlinked_parts_folder_is_refused(tmp_path, capsys):
    grid = tmp_path / "g.toml"
    grid.write_text('law = "inverse-dynamics"\n[grid]\nkp = [1.0]\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "r.nc.parts").symlink_to(elsewhere)
    status = main(["sweep", "--config", str(grid), "--out",
                   str(tmp_path / "r.nc")])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert "symbolic link" in err and "r.nc.parts" in err
    # a link inside the folder is refused too
    (tmp_path / "r.nc.parts").unlink()
    (tmp_path / "r.nc.parts").mkdir()
    (tmp_path / "r.nc.parts" / "0123456789abcdef-000000000-1.npz") \
        .symlink_to(elsewhere / "x.npz")
    status = main(["sweep", "--config", str(grid), "--out",
                   str(tmp_path / "r.nc")])
    err = capsys.readouterr().err
    assert status == 2 and "a symbolic link in the folder" in err, err


# ---------------------------------------------------------------------------
# Configs: a law file is found next to the grid file
# ---------------------------------------------------------------------------

def test_relative_law_path_is_next_to_the_config(tmp_path, monkeypatch):
    sub = tmp_path / "study"
    sub.mkdir()
    (sub / "plain.py").write_text(textwrap.dedent("""
        import manipctl as mc

        @mc.control_law(name="plain-pd", gains={"kp": 30.0, "kd": 10.0})
        def plain(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            return arm.gravity(q) + k.kp * (qd - q) + k.kd * (dqd - dq)
    """))
    (sub / "g.toml").write_text('law = "plain.py:plain"\n[grid]\n'
                                'kp = [1.0]\n')
    monkeypatch.chdir(tmp_path)  # not the grid's folder
    cfg = load_config("study/g.toml")
    assert cfg.law == f"{sub / 'plain.py'}:plain"
    assert cfg.law_object().name == "plain-pd"


# ---------------------------------------------------------------------------
# Issue 21: the sweep extra, checked first
# ---------------------------------------------------------------------------

def test_missing_sweep_extra_is_one_line_before_anything(tmp_path):
    marker = tmp_path / "law-ran"
    (tmp_path / "law.py").write_text(
        f"open({str(marker)!r}, 'w').close()\n"
        "from manipctl.laws import inverse_dynamics as law\n")
    (tmp_path / "g.toml").write_text('law = "law.py:law"\n[grid]\n'
                                     'kp = [1.0]\n')
    code = ("import sys; sys.modules['dask'] = None; "
            "sys.modules['distributed'] = None; "
            "from manipctl.cli import main; "
            "sys.exit(main(['sweep', '--config', 'g.toml', '--out', "
            "'r.nc']))")
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path,
                          env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert "pip install 'manipctl[sweep]'" in lines[0]
    assert not marker.exists()  # nothing ran before the check
    assert not (tmp_path / "r.nc.parts").exists()


# ---------------------------------------------------------------------------
# A scheduler that accepts but never answers
# ---------------------------------------------------------------------------

class _SilentServer:
    """Accepts TCP connections on loopback and never says anything."""

    def __init__(self):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.sock.settimeout(0.2)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.accepted = threading.Event()
        self.conns = []
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except (socket.timeout, OSError):
                continue
            self.conns.append(conn)
            self.accepted.set()

    def close(self):
        self._stop.set()
        self.thread.join(10)
        for c in self.conns:
            c.close()
        self.sock.close()


def test_silent_scheduler_is_one_line_exit_2(tmp_path, capsys):
    grid = tmp_path / "g.toml"
    grid.write_text('law = "inverse-dynamics"\nengine = "block"\n'
                    "[fixed]\nt_final = 0.1\n[grid]\nkp = [1.0]\n")
    server = _SilentServer()
    try:
        status = main(["sweep", "--config", str(grid), "--out",
                       str(tmp_path / "r.nc"), "--scheduler", server.address,
                       "--connect-timeout", "1", "--no-progress"])
    finally:
        server.close()
    err = capsys.readouterr().err
    assert server.accepted.is_set()
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert "cannot reach the Dask scheduler" in err
    assert "no answer within 1 s" in err
    with pytest.raises(ValueError, match="connect_timeout must be positive"):
        run_grid(str(grid), scheduler=server.address, connect_timeout=0)


@pytest.mark.slow
def test_ctrl_c_while_connecting_is_exit_130(tmp_path):
    from .interruptible import manipctl_command
    grid = tmp_path / "g.toml"
    grid.write_text('law = "inverse-dynamics"\nengine = "block"\n'
                    "[fixed]\nt_final = 0.1\n[grid]\nkp = [1.0]\n")
    server = _SilentServer()
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.Popen(
        manipctl_command("sweep", "--config", str(grid), "--out",
                         str(tmp_path / "r.nc"), "--scheduler",
                         server.address, "--no-progress"),
        cwd=tmp_path, env=env, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    try:
        # generous: the machine may be loaded; the default connect timeout
        # (30 s) has not run out when the first connection is accepted
        assert server.accepted.wait(600), "never connected"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(30)
        server.close()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err


# ---------------------------------------------------------------------------
# Sizes before allocation, short messages, one validator
# ---------------------------------------------------------------------------

def _grid(**fixed):
    return {"law": "inverse-dynamics", "fixed": fixed,
            "grid": {"kp": [10.0, 20.0]}}


def test_output_grid_too_large_is_refused_before_allocating():
    """Old code: 'internal error (MemoryError): 74.5 GiB'."""
    with pytest.raises(ValueError) as info:
        parse_config(_grid(output_rate=1e6, t_final=1e4))
    text = str(info.value)
    assert "1e+10 points a member: at most 2,000,000" in text
    assert len(text) < 300
    # kept trajectories of every member are counted as well
    g = {"law": "inverse-dynamics", "fixed": {"t_final": 1000.0},
         "grid": {"kp": [float(k) for k in range(1, 1001)]},
         "output": {"trajectory_rate": 100}}
    with pytest.raises(ValueError, match="GiB to assemble: at most 4 GiB"):
        parse_config(g)


def test_a_grid_above_the_member_limit_is_refused_up_front():
    """Old code accepted 9 million members, then checked them for many
    minutes without a word."""
    from manipctl.grid.config import MAX_MEMBERS
    side = int(np.sqrt(MAX_MEMBERS)) + 1
    g = {"law": "inverse-dynamics",
         "grid": {"kp": [float(k) for k in range(1, side + 1)],
                  "ki": [float(k) for k in range(1, side + 1)]}}
    start = time.process_time()
    with pytest.raises(ValueError, match=f"at most {MAX_MEMBERS:,}"):
        parse_config(g)
    # O(keys), not O(members): far less than the check of a million sets
    assert time.process_time() - start < 30


def test_checking_many_gain_sets_shows_progress(capsys):
    from manipctl.grid.plan import PROGRESS_FROM, make_plan
    side = int(np.sqrt(PROGRESS_FROM)) + 1
    cfg = parse_config({"law": "inverse-dynamics", "engine": "block",
                        "fixed": {"t_final": 0.1},
                        "grid": {"kp": [float(k) for k in range(1, side + 1)],
                                 "kd": [float(k) for k in range(1, side + 1)]}})
    make_plan(cfg, progress=True)
    assert "checking the gain sets" in capsys.readouterr().err


@pytest.mark.parametrize("where", ["grid value", "law", "unknown key",
                                   "disturbance"])
def test_megabyte_values_are_quoted_short(where):
    big = "a" * 8_000_000
    g = {"law": "inverse-dynamics", "grid": {"kp": [1.0]}}
    if where == "grid value":
        g["grid"]["kp"] = [big]
    elif where == "law":
        g["law"] = big
    elif where == "unknown key":
        g["grid"][big] = [1.0]
    else:
        g["grid"]["disturbance"] = [[1.0] * 1_000_000]
    with pytest.raises((TypeError, ValueError)) as info:
        parse_config(g)
    assert len(str(info.value)) < 400, str(info.value)[:500]


def test_rtol_refused_by_sweep_as_by_simulate(cluster):
    """Old code: the sweep ran rtol = 5 that simulate refuses."""
    with pytest.raises(ValueError, match="rtol must be below 1") as sim:
        mc.simulate("inverse-dynamics", rtol=5, t_final=0.1)
    with pytest.raises(ValueError, match="rtol must be below 1") as grid:
        run_grid(_grid(rtol=5.0, t_final=0.1), client=cluster)
    assert str(sim.value) in str(grid.value)


def test_cli_numbers_are_quoted_short(capsys):
    """The command line's number parser quotes through the same helper: an
    8 MB gain made an 8 MB line."""
    status = main(["simulate", "--gains", "kd=" + "a" * 8_000_000])
    err = capsys.readouterr().err
    assert status == 2 and len(err) < 200, err[:300]
    assert "gain kd must be a number, got 'aaaa" in err


@pytest.mark.slow
def test_worker_process_refuses_a_law_edited_after_the_start(tmp_path,
                                                            monkeypatch):
    """Worker processes load the law file themselves: one that finds it
    edited stops the sweep, naming the file, instead of mixing it in."""
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(
        [str(tmp_path), ROOT, os.environ.get("PYTHONPATH", "")]))
    _, law_path = _law_files(tmp_path)
    cfg = load_config(_grid_file(tmp_path))
    law_path.write_text(law_path.read_text().replace("1.0 *", "3.0 *"))
    with pytest.raises(LawChanged, match="mylaw.py changed"):
        run_grid(cfg, tmp_path / "r.nc", n_workers=1, processes=True,
                 chunk_size=8)
    assert not (tmp_path / "r.nc").exists()


def test_fingerprint_of_a_built_in_law_does_not_depend_on_imports():
    """manipctl.linear attaches linear models and hints to the built-in laws
    when it is imported; a worker imports it, the process that read the
    grid may not: the fingerprint must be the same in both (the package's
    digest covers those functions)."""
    code = textwrap.dedent("""
        from manipctl.laws.registry import available_laws
        from manipctl.laws.fingerprint import law_fingerprint
        before = {l.name: law_fingerprint(l).digest for l in available_laws()}
        import manipctl.linear  # noqa: F401
        after = {l.name: law_fingerprint(l).digest for l in available_laws()}
        assert len(before) >= 5 and before == after, (before, after)
    """)
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.run([sys.executable, "-c", code], env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr


def test_fingerprint_is_the_same_in_every_process(tmp_path):
    """Workers compare fingerprints computed in other processes, whose
    string hashes differ (a set constant's order with them)."""
    (tmp_path / "setlaw.py").write_text(textwrap.dedent("""
        import manipctl as mc
        MODES = {"alpha", "beta", "gamma", "delta"}

        @mc.control_law(name="set-law", gains={"kp": 30.0, "kd": 10.0})
        def set_law(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            mode = "alpha" if "alpha" in {"alpha", "beta", "gamma"} else "x"
            scale = 1.0 if mode in MODES else 2.0
            return scale * (k.kp * (qd - q) + k.kd * (dqd - dq))
    """))
    code = ("import manipctl as mc; "
            "from manipctl.laws.fingerprint import law_fingerprint; "
            "print(law_fingerprint(mc.get_law('setlaw.py:set_law')).digest)")
    digests = set()
    for seed in ("1", "2", "3"):
        env = dict(os.environ, PYTHONPATH=ROOT, PYTHONHASHSEED=seed)
        proc = subprocess.run([sys.executable, "-c", code], env=env,
                              cwd=tmp_path, capture_output=True, text=True,
                              timeout=600)
        assert proc.returncode == 0, proc.stderr
        digests.add(proc.stdout.strip())
    assert len(digests) == 1, digests


def test_replacing_the_engine_changes_the_fingerprint():
    cfg = parse_config(_small())
    fast = cfg.replace(engine="fast")
    assert fast.engine == "fast" and json.loads(fast.text)["engine"] == "fast"
    assert fast.fingerprint() != cfg.fingerprint()
    assert fast.law_hash == cfg.law_hash
    with pytest.raises(ValueError, match="engine: must be one of"):
        cfg.replace(engine="gpu")
    with pytest.raises(TypeError, match="only the engine"):
        cfg.replace(links=3)


def test_a_part_repeating_members_of_another_is_set_aside(good_record,
                                                          tmp_path):
    cfg, rec = good_record  # members 1 and 2
    store = PartStore(tmp_path / "r.nc", cfg, "block",
                      cfg.law_object().n_states(cfg.links), None)
    store.write(rec)
    again = {k: v[1:].copy() for k, v in rec.items()}  # member 2 alone
    store.write(again)
    parts, notes = store.load()
    # parts are read in name order: 1-2 first, then 2-1, which repeats 2
    assert len(parts) == 1 and parts[0]["index"].tolist() == [1, 2]
    assert len(notes) == 1 and "000000002-1.npz: it repeats members" in notes[0]


def test_a_law_and_its_helper_rewritten_in_the_same_second_run_anew(
        tmp_path, monkeypatch):
    """Python trusts a .pyc whose recorded mtime (whole seconds) and size
    match the source's: a helper rewritten to the same size within one
    second (FACTOR = 1.0 -> 2.0) ran its old bytecode, while the law's
    fingerprint, read from the source, named the new code."""
    from manipctl.laws.registry import load_law
    monkeypatch.setattr(sys, "dont_write_bytecode", False)  # .pyc written
    monkeypatch.syspath_prepend(str(tmp_path))
    helper, law_path = _law_files(tmp_path, factor=1.0)
    helper_path = tmp_path / f"{helper}.py"
    stamp = os.stat(helper_path).st_mtime_ns
    # an ordinary import of the helper writes its .pyc (FACTOR = 1.0)
    __import__(helper)
    sys.modules.pop(helper)
    assert list((tmp_path / "__pycache__").glob(f"{helper}.*.pyc"))
    old = load_law(f"{law_path}:pd_helper")
    # the same size, the same second: the .pyc still "matches"
    helper_path.write_text("FACTOR = 2.0\n")
    law_path.write_text(law_path.read_text().replace("1.0 *", "3.0 *"))
    for path in (helper_path, law_path):
        os.utime(path, ns=(stamp, stamp))
    sys.modules.pop(helper)
    new = load_law(f"{law_path}:pd_helper")
    args = [np.full(2, 0.1), np.zeros(2), np.full(2, 0.3), np.zeros(2),
            np.zeros(2), np.zeros(0)]
    k = new.gains_tuple(new.default_gains)
    arm = mc.ArmParams()
    g = arm.gravity(args[0])
    pd = k.kp * (args[2] - args[0])
    np.testing.assert_allclose(old.torque(0.0, *args, k, arm) - g, pd)
    # the new helper and the new law file both run: 3.0 * 2.0 * the PD part
    np.testing.assert_allclose(new.torque(0.0, *args, k, arm) - g, 6.0 * pd)

"""Sweeps on Dask (manipctl.grid, ``manipctl sweep``): issue 16.

Every member of a grid's Dataset is checked against an individual
``simulate`` run of the same settings on the same engine (to 1e-10), through
``SimulationResult.summary`` and numpy on the run's own arrays; the Dataset
is the same for any number of workers and chunks; an interrupted sweep
resumes from its finished chunks; a bad grid file is one line and exit 2.
The clusters are small (at most 2 workers, threads on loopback).
"""

import json
import textwrap
import warnings

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli import main
from manipctl.grid import run as grid_run
from manipctl.grid.config import load_config, parse_config
from manipctl.grid.dataset import load_dataset
from manipctl.grid.plan import make_plan
from manipctl.grid.run import run_grid

dask_distributed = pytest.importorskip("distributed")
pytest.importorskip("xarray")

# a grid of law (a) with a diverging corner: kd kp < ki breaks Routh (eq. 6)
GRID_A = {
    "law": "inverse-dynamics",
    # the fast engine by name: auto would weigh the compile against these
    # 24 short members (choose_engine), which depends on the cache's state
    "engine": "fast",
    "fixed": {"t_final": 3.0, "gains": {"kd": 2.0, "kp": 5.0},
              "state_bound": 50.0},
    "grid": {"ki": [1.0, 400.0], "payload": [0.0, 0.5],
             "disturbance": [[0.0, 0.0], [1.0, 0.5], [4.0, -2.0]]},
    "output": {"trajectory_rate": 10, "last": 1.0},
}


@pytest.fixture(scope="module")
def cluster():
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as lc, \
            Client(lc) as client:
        yield client


def _simulate(ds, cfg, member, engine):
    """The individual simulate run of one member (by its grid index)."""
    values = cfg.member_values(member)
    kw = cfg.scenario_kwargs(values)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mc.simulate(kw.pop("controller"), kw.pop("gains"),
                           engine=engine, **kw)


def _check_members(ds, cfg, engine, last):
    """Every member of `ds` against its own simulate run, to 1e-10."""
    traj_t = ds["time"].values if "time" in ds.coords else None
    n_div = 0
    for member in np.ndindex(*cfg.shape):
        sel = dict(zip(cfg.dims, member))
        row = ds.isel(sel)
        res = _simulate(ds, cfg, member, engine)
        assert bool(row["diverged"]) == res.diverged
        assert str(row["status"].values) == ("diverged" if res.diverged else "ok")
        s = res.summary(last=last)
        if res.diverged:
            n_div += 1
            assert abs(float(row["diverged_time"]) - res.diverged_time) < 1e-10
            assert np.all(np.isnan(row["max_abs_error_last"]))
        else:
            assert np.isnan(float(row["diverged_time"]))
            np.testing.assert_allclose(row["max_abs_error_last"],
                                       s["max_abs_error_last"],
                                       rtol=0, atol=1e-10)
        np.testing.assert_allclose(row["peak_abs_u"], s["peak_abs_u"],
                                   rtol=1e-12, atol=1e-10)
        e = res.q - res.qd
        np.testing.assert_allclose(row["rms_error"],
                                   np.sqrt(np.mean(e ** 2, axis=1)),
                                   rtol=0, atol=1e-10)
        np.testing.assert_allclose(row["final_error"], e[:, -1], rtol=0,
                                   atol=1e-10)
        if res.controller_states.shape[0]:
            np.testing.assert_allclose(row["final_controller_state"],
                                       res.controller_states[:, -1],
                                       rtol=1e-12, atol=1e-10)
        assert int(row["nfev"]) == res.nfev
        if traj_t is not None:
            end = res.t[-2] if res.diverged else res.t[-1]
            for k, tk in enumerate(traj_t):
                hit = np.flatnonzero(np.abs(res.t - tk) < 1e-9)
                if tk > end + 1e-9 or not hit.size or (
                        res.diverged and hit[0] == res.t.size - 1):
                    assert np.all(np.isnan(row["traj_q"][:, k]))
                    continue
                np.testing.assert_allclose(row["traj_q"][:, k],
                                           res.q[:, hit[0]], rtol=0,
                                           atol=1e-10)
                np.testing.assert_allclose(row["traj_u"][:, k],
                                           res.u[:, hit[0]], rtol=0,
                                           atol=1e-10)
    return n_div


def _same(a, b):
    """Identical Datasets, but for the command line (and commit) in the
    provenance."""
    import xarray as xr
    a, b = a.copy(), b.copy()
    pa, pb = json.loads(a.attrs.pop("provenance")), \
        json.loads(b.attrs.pop("provenance"))
    for key in ("command", "commit"):  # other commits may land meanwhile
        pa.pop(key), pb.pop(key)
    assert pa == pb
    xr.testing.assert_identical(a, b)


# ---------------------------------------------------------------------------
# The Dataset equals individual simulate runs, whatever the workers/chunks
# ---------------------------------------------------------------------------

@pytest.mark.slow
def test_local_cluster_members_equal_simulate(cluster, tmp_path):
    cfg = parse_config(GRID_A)
    out = tmp_path / "a.nc"
    ds = run_grid(cfg, out, client=cluster, chunk_size=5)
    assert ds.attrs["engine"] == "fast"
    assert ds.sizes == {"ki": 2, "payload": 2, "disturbance": 3, "joint": 2,
                        "controller_state": 2, "time": 31}
    assert list(ds["max_abs_error_last"].dims) == ["ki", "payload",
                                                   "disturbance", "joint"]
    np.testing.assert_array_equal(ds["disturbance_value"],
                                  GRID_A["grid"]["disturbance"])
    n_div = _check_members(ds, cfg, "fast", last=1.0)
    # the corner kd kp < ki (Routh) diverges; the others track
    assert n_div == int(ds["diverged"].sum()) > 0
    assert not ds["diverged"].sel(ki=1.0).any()
    # what was written is what came back; the chunks are gone
    _same(ds, load_dataset(out))
    assert not (tmp_path / "a.nc.parts").exists()
    rec = json.loads(ds.attrs["scenario"])
    assert rec["law"] == "inverse-dynamics" and rec["t_final"] == 3.0
    assert json.loads(ds.attrs["provenance"])["packages"]["numpy"]

    # one worker, other chunk sizes: the same Dataset
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as lc, \
            Client(lc) as one:
        for size in (1, 12):
            _same(ds, run_grid(cfg, client=one, chunk_size=size))


@pytest.mark.slow
def test_block_members_equal_simulate(cluster, tmp_path):
    """A law numba cannot compile, and a 3-link arm, run on the block engine;
    a member whose law raises is recorded, the others are not stopped."""
    law = tmp_path / "mylaw.py"
    law.write_text(textwrap.dedent("""
        import fractions
        import manipctl as mc

        @mc.control_law(name="pd-fraction", gains={"kp": 30.0, "kd": 10.0})
        def pd_fraction(t, q, dq, qd, dqd, ddqd, xc, k, arm):
            if k.kp == 13.0:
                raise RuntimeError("kp = 13 is unlucky")
            half = float(fractions.Fraction(1, 2))  # not numba: block engine
            return arm.gravity(q) + 2 * half * (k.kp * (qd - q) + k.kd * (dqd - dq))
    """))
    grid = {"law": f"{law}:pd_fraction",
            "fixed": {"t_final": 0.5, "links": 3},
            "grid": {"kp": [13.0, 40.0], "payload": [0.0, 0.3]},
            "output": {"last": 0.2}}
    cfg = parse_config(grid)
    ds = run_grid(cfg, tmp_path / "b.nc", client=cluster, chunk_size=1)
    assert ds.attrs["engine"] == "block"
    # the fast engine says why: the law (numba), the arm (no compiled form),
    # the law's own error in the probe at the first member (kp = 13),
    # which fails on every engine and so leaves numba untried, or auto's
    # rule (four 0.5 s members do not pay for a compile)
    reason = ds.attrs["engine_reason"]
    assert "numba" in reason or "PlanarArm" in reason or \
        "the law raised RuntimeError at the first member" in reason or \
        "compiling law 'pd-fraction'" in reason
    bad = ds.sel(kp=13.0)
    assert (bad["status"] == "failed").all()
    assert all("kp = 13 is unlucky" in str(m) for m in bad["message"].values)
    assert np.isnan(bad["rms_error"]).all()
    good = ds.sel(kp=[40.0])
    sub = parse_config(dict(grid, grid={"kp": [40.0], "payload": [0.0, 0.3]}))
    assert (good["status"] == "ok").all()
    _check_members(good, sub, "block", last=0.2)
    assert ds.sizes["joint"] == 3

    # on the 2-link arm it is the law that numba cannot compile: auto picks
    # the block engine and says why (four 0.5 s members do not pay for a
    # compile, or numba refuses the law); engine = fast refuses in one line
    # (kp = 40 first: the probe runs the first member, and at kp = 13 the
    # law's own error would decide before numba is tried)
    two = dict(grid, fixed={"t_final": 0.5},
               grid={"kp": [40.0, 13.0], "payload": [0.0, 0.3]})
    plan = make_plan(parse_config(two))
    assert plan.engine == "block" and (
        "numba" in plan.engine_reason or
        "compiling law 'pd-fraction'" in plan.engine_reason)
    with pytest.raises(ValueError, match="engine = fast: law 'pd-fraction'"):
        make_plan(parse_config(dict(two, engine="fast")))


# ---------------------------------------------------------------------------
# Interruption and resume
# ---------------------------------------------------------------------------

def _small_grid():
    return {"law": "inverse-dynamics", "fixed": {"t_final": 1.0},
            "grid": {"kp": [5.0, 20.0, 80.0], "payload": [0.0, 0.5]}}


@pytest.mark.slow
def test_interrupted_sweep_resumes(cluster, tmp_path, monkeypatch):
    cfg = parse_config(_small_grid())
    out = tmp_path / "r.nc"
    full = run_grid(cfg, client=cluster, chunk_size=1)

    written = []
    from manipctl.grid.parts import PartStore
    real_write = PartStore.write

    def write_then_stop(store, rec):
        real_write(store, rec)
        written.append(rec["index"].tolist())
        if len(written) == 2:
            raise KeyboardInterrupt  # as Ctrl-C in the middle of a sweep

    monkeypatch.setattr(PartStore, "write", write_then_stop)
    with pytest.raises(KeyboardInterrupt):
        run_grid(cfg, out, client=cluster, chunk_size=1)
    monkeypatch.setattr(PartStore, "write", real_write)
    assert not out.exists()
    parts = sorted((tmp_path / "r.nc.parts").glob("*.npz"))
    assert len(parts) == 2
    assert len(list((tmp_path / "r.nc.parts").glob("*.json"))) == 1
    assert not list((tmp_path / "r.nc.parts").glob(".tmp-*"))

    ran = []
    real_execute = grid_run._execute

    def counting(client, config, plan, *args):
        ran.extend(int(m) for chunk in plan.chunks for m in chunk)
        return real_execute(client, config, plan, *args)

    monkeypatch.setattr(grid_run, "_execute", counting)
    # the rerun may cut the rest differently: the Dataset is the same
    resumed = run_grid(cfg, out, client=cluster, chunk_size=3)
    done = {m for idx in written for m in idx}
    assert sorted(ran) == sorted(set(range(cfg.size)) - done)
    _same(full, resumed)
    _same(full, load_dataset(out))
    assert not (tmp_path / "r.nc.parts").exists()


def test_parts_of_another_grid_are_not_used(tmp_path):
    """A chunk on disk counts only for the grid (fingerprint) it came from."""
    from manipctl.grid.parts import PartStore
    a = parse_config(_small_grid())
    other = _small_grid()
    other["fixed"]["t_final"] = 2.0
    b = parse_config(other)
    assert a.fingerprint() != b.fingerprint()
    assert a.fingerprint() == parse_config(_small_grid()).fingerprint()
    rec = grid_run.run_chunk(a, "block", np.array([0]))
    out = tmp_path / "x.nc"
    mine = PartStore(out, a, "block", 2, None)
    mine.write(rec)
    assert len(mine.load()[0]) == 1
    # another grid, or the same grid on another engine: not its parts
    for store in (PartStore(out, b, "block", 2, None),
                  PartStore(out, a, "fast", 2, None)):
        parts, notes = store.load()
        assert parts == [] and "1 finished member of" in notes[0]
    assert "the grid's fixed" in PartStore(out, b, "block", 2,
                                           None).load()[1][0]
    assert "engine block -> fast" in PartStore(out, a, "fast", 2,
                                               None).load()[1][0]
    # a truncated part is run again, not trusted
    folder = tmp_path / "x.nc.parts"
    (folder / f"{mine.key}-000000001-1.npz").write_bytes(b"PK\x03")
    parts, notes = mine.load()
    assert len(parts) == 1 and "unreadable" in notes[0]
    assert not (folder / f"{mine.key}-000000001-1.npz").exists()


# ---------------------------------------------------------------------------
# The command line
# ---------------------------------------------------------------------------

def _write(tmp_path, text, name="grid.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.slow
def test_cli_sweep_local_cluster(tmp_path, capsys):
    cfg = _write(tmp_path, """
        law = "lyapunov"
        [fixed]
        t_final = 1.0
        [grid]
        ki = [5.0, 20.0]
        disturbance = [[0, 0], [1, 0.5]]
    """)
    out = tmp_path / "res.nc"
    status = main(["sweep", "--config", str(cfg), "--out", str(out),
                   "--workers", "1", "--chunk-size", "2", "--no-progress"])
    text = capsys.readouterr()
    assert status == 0, text.err
    assert "4 members" in text.out and "4 ok" in text.out
    ds = load_dataset(out)
    assert ds.attrs["law"] == "lyapunov"
    assert ds["final_controller_state"].dims[-1] == "controller_state"
    assert list(ds["controller_state"].values) == ["dhat1", "dhat2"]
    prov = json.loads(ds.attrs["provenance"])
    assert prov["command"][:2] == ["manipctl", "sweep"]
    # a worker process computed what simulate computes here
    res = mc.simulate("lyapunov", {"ki": 20.0}, disturbance=(1, 0.5),
                      t_final=1.0, engine="fast")
    np.testing.assert_allclose(
        ds["final_controller_state"].sel(ki=20.0, disturbance=1),
        res.controller_states[:, -1], rtol=0, atol=1e-10)


BAD_GRIDS = [
    ("unknown top key", 'law = "inverse-dynamics"\nlaws = 1\n[grid]\nkp = [1.0]',
     "laws: unknown key"),
    ("unknown grid key", 'law = "inverse-dynamics"\n[grid]\nlam = [1.0]',
     "grid.lam: unknown key"),
    ("unknown fixed key", 'law = "inverse-dynamics"\n[fixed]\ntfinal = 2\n'
     '[grid]\nkp = [1.0]', "fixed.tfinal: unknown key"),
    ("empty grid", 'law = "inverse-dynamics"\n[grid]\n', "the grid is empty"),
    ("no grid", 'law = "inverse-dynamics"\n', "grid: missing"),
    ("empty list", 'law = "inverse-dynamics"\n[grid]\nkp = []',
     "grid.kp: the list is empty"),
    ("not a list", 'law = "inverse-dynamics"\n[grid]\nkp = 5.0',
     "grid.kp: every grid key is a list"),
    ("wrong type", 'law = "inverse-dynamics"\n[grid]\nkp = ["big"]',
     "grid.kp: must be a number"),
    ("boolean", 'law = "inverse-dynamics"\n[grid]\nkp = [true]',
     "grid.kp: must be a number"),
    ("disturbance shape", 'law = "inverse-dynamics"\n[grid]\n'
     'disturbance = [[1, 2, 3]]', "grid.disturbance: must have 2 entries"),
    ("disturbance not vectors", 'law = "inverse-dynamics"\n[grid]\n'
     'disturbance = [1, 2]', "grid.disturbance: must be a vector of 2"),
    ("initial state shape", 'law = "inverse-dynamics"\n[grid]\n'
     'initial_state = [[0, 0]]', "grid.initial_state: must have 4 entries"),
    ("negative payload", 'law = "inverse-dynamics"\n[grid]\n'
     'payload = [-1.0]', "grid.payload: must be non-negative"),
    ("repeated value", 'law = "inverse-dynamics"\n[grid]\nkp = [1.0, 1.0]',
     "grid.kp: a value repeats"),
    ("twice", 'law = "inverse-dynamics"\n[fixed]\npayload = 1.0\n[grid]\n'
     'payload = [0.5]', "fixed.payload: is also a grid key"),
    ("gain twice", 'law = "inverse-dynamics"\n[fixed]\ngains = {kp = 1.0}\n'
     '[grid]\nkp = [0.5]', "fixed.gains.kp: is also a grid key"),
    ("missing law", '[grid]\nkp = [1.0]', "law: missing"),
    ("unknown law", 'law = "no-such-law"\n[grid]\nkp = [1.0]', "law:"),
    ("bad engine", 'law = "inverse-dynamics"\nengine = "gpu"\n[grid]\n'
     'kp = [1.0]', "engine: must be one of auto, fast, block"),
    ("links", 'law = "inverse-dynamics"\n[fixed]\nlinks = 99\n[grid]\n'
     'kp = [1.0]', "fixed.links: must be from 1 to 8"),
    ("arm", 'law = "inverse-dynamics"\n[fixed]\narm = {m9 = 1}\n[grid]\n'
     'kp = [1.0]', "fixed.arm.m9: unknown key"),
    ("arm value", 'law = "inverse-dynamics"\n[fixed]\narm = {m = -1}\n'
     '[grid]\nkp = [1.0]', "fixed.arm.m: must be positive"),
    ("trajectory rate", 'law = "inverse-dynamics"\n[output]\n'
     'trajectory_rate = 7\n[grid]\nkp = [1.0]',
     "output.trajectory_rate: 7 Hz must divide"),
    ("not toml", 'law = "inverse-dynamics"\n[grid\nkp = [1.0]',
     "not valid TOML"),
    ("gain refused by the law", 'law = "inverse-dynamics"\n[grid]\n'
     'kp = [10.0, -1.0]', "kp = -1"),
]


@pytest.mark.parametrize("text, expected", [b[1:] for b in BAD_GRIDS],
                         ids=[b[0] for b in BAD_GRIDS])
def test_bad_grid_is_one_line_exit_2(tmp_path, capsys, text, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    status = main(["sweep", "--config", str(path), "--out",
                   str(tmp_path / "o.nc")])
    err = capsys.readouterr().err
    assert status == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert expected in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "o.nc").exists()


@pytest.mark.parametrize("args, expected", [
    (["--out", "o.csv"], "NetCDF"),
    (["--out", "no/such/folder/o.nc"], "does not exist"),
    (["--out", "o.nc", "--workers", "0"], "--workers"),
    (["--out", "o.nc", "--chunk-size", "x"], "--chunk-size"),
    (["--out", "o.nc", "--workers", "2", "--scheduler", "tcp://x:1"],
     "not with --scheduler"),
    (["--out", "o.nc", "--engine", "gpu"], "invalid choice"),
])
def test_bad_options_one_line_exit_2(tmp_path, capsys, monkeypatch, args,
                                     expected):
    monkeypatch.chdir(tmp_path)
    _write(tmp_path, 'law = "inverse-dynamics"\n[grid]\nkp = [1.0]\n')
    status = main(["sweep", "--config", "grid.toml"] + args)
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert expected in err


def test_config_members_and_scenario():
    """The grid's order, member values and the payload rule of simulate."""
    cfg = parse_config({
        "law": "inverse-dynamics",
        "fixed": {"arm": {"m2": 1.5}, "gains": {"kd": 3.0}, "t_final": 2.0},
        "grid": {"payload": [0.0, 0.25], "kp": [10, 20, 40]}})
    assert cfg.dims == ("payload", "kp") and cfg.shape == (2, 3)
    assert cfg.size == 6
    kw = cfg.scenario_kwargs(cfg.member_values((1, 2)))
    assert kw["gains"] == {"kd": 3.0, "kp": 40.0}
    assert kw["payload"] == 0.25 and kw["arm"].m2 == 1.5
    from manipctl.sim.scenario import make_scenario
    sc = make_scenario(**kw)
    # the payload is added to the arm's own (as simulate does), the model
    # stays nominal
    assert sc.arm.payload == 0.25 and sc.model.m2 == 1.0
    assert sc.t_eval[-1] == 2.0


def test_load_config_file_errors(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        load_config(tmp_path / "none.toml")
    path = tmp_path / "g.toml"
    path.write_bytes(b'law = "\xff"')
    with pytest.raises(ValueError, match="not valid TOML"):
        load_config(path)


# ---------------------------------------------------------------------------
# A task that fails whole, chunks sized to memory, the maps
# ---------------------------------------------------------------------------

_REAL_RUN_CHUNK = grid_run.run_chunk


def _chunk_or_crash(config, engine, members, threads=1):
    """run_chunk, but the chunk holding member 0 dies (as a lost worker)."""
    if 0 in members:
        raise RuntimeError("worker lost")
    return _REAL_RUN_CHUNK(config, engine, members, threads)


def test_a_failed_task_is_recorded_not_lost(cluster, monkeypatch):
    cfg = parse_config(_small_grid())
    monkeypatch.setattr(grid_run, "run_chunk", _chunk_or_crash)
    ds = run_grid(cfg, client=cluster, chunk_size=2)
    status = ds["status"].values.ravel()
    message = ds["message"].values.ravel()
    assert list(status[:2]) == ["failed", "failed"]
    assert all("task failed: RuntimeError: worker lost" in m
               for m in message[:2])
    assert (status[2:] == "ok").all()
    assert np.isnan(ds["rms_error"].values.reshape(cfg.size, -1)[:2]).all()


def test_chunks_sized_to_memory():
    from manipctl.grid.plan import member_bytes
    grid = _small_grid()
    cfg = parse_config(grid)
    # a member keeps ~3 copies of (states + torques) x output points
    n_out = 100 * 1.0 + 2
    assert member_bytes(cfg) >= 3 * n_out * (6 + 2) * 8
    tiny = parse_config(dict(grid, run={"memory_mb": member_bytes(cfg) * 1.5
                                        / 2**20}))
    plan = make_plan(tiny)
    assert plan.chunk_size == 1 and len(plan.chunks) == cfg.size
    # plenty of memory: about four chunks a worker, every member once
    plan = make_plan(cfg, n_workers=1)
    assert plan.chunk_size == 2 and len(plan.chunks) == 3
    assert sorted(np.concatenate(plan.chunks)) == list(range(cfg.size))
    plan.rechunk(done={0, 1, 2}, chunk_size=2)
    assert [c.tolist() for c in plan.chunks] == [[3, 4], [5]]


def _fake_sweep():
    """A hand-made Dataset: payload x disturbance x kp, known values."""
    import xarray as xr
    rng = np.random.default_rng(3)
    err = rng.uniform(1e-4, 1.0, size=(3, 2, 4, 2))   # payload, dist, kp, joint
    diverged = np.zeros((3, 2, 4), bool)
    diverged[2, 1, 3] = True
    status = np.where(diverged, "diverged", "ok").astype("<U16")
    status[0, 0, 0] = "work-bound"
    return xr.Dataset(
        {"max_abs_error_last": (("payload", "disturbance", "kp", "joint"), err),
         "diverged": (("payload", "disturbance", "kp"), diverged),
         "status": (("payload", "disturbance", "kp"), status)},
        coords={"payload": [0.0, 0.5, 1.0], "disturbance": [0, 1],
                "kp": [1.0, 2.0, 3.0, 4.0], "joint": [1, 2],
                "disturbance_value": (("disturbance", "joint"),
                                      [[0.0, 0.0], [3.0, 4.0]]),
                "disturbance_norm": (("disturbance",), [0.0, 5.0])},
        attrs={"law": "fake"}), err, diverged


def test_map_values_is_the_worst_case():
    from manipctl.grid.maps import map_values, robustness_map
    ds, err, diverged = _fake_sweep()
    worst, div, failed = map_values(ds)
    assert worst.dims == ("disturbance", "payload")
    np.testing.assert_array_equal(worst.values, err.max(axis=(2, 3)).T)
    np.testing.assert_array_equal(div.values, diverged.any(axis=2).T)
    assert failed.values.sum() == 1 and bool(failed.sel(payload=0.0,
                                                         disturbance=0))
    fig = robustness_map([ds, ds])
    axes = [ax for ax in fig.axes if ax.get_title() == "fake"]
    assert len(axes) == 2
    with pytest.raises(ValueError, match="needs a 'payload' grid key"):
        map_values(ds.isel(payload=0, drop=True))
    with pytest.raises(ValueError, match="unknown metric"):
        map_values(ds, "nope")


@pytest.mark.slow
def test_three_link_grid_equals_simulate(cluster):
    """An n-link arm: whichever engine the plan picks, each member is the
    simulate run of that engine."""
    grid = {"law": "inverse-dynamics", "fixed": {"t_final": 0.5, "links": 3},
            "grid": {"disturbance": [[0, 0, 0], [1, 0.5, 0.2]],
                     "payload": [0.0, 0.3]},
            "output": {"last": 0.2}}
    cfg = parse_config(grid)
    ds = run_grid(cfg, client=cluster, chunk_size=2)
    assert ds.sizes["joint"] == 3 and (ds["status"] == "ok").all()
    _check_members(ds, cfg, ds.attrs["engine"], last=0.2)

"""Chunked execution of a grid on a ``dask.distributed`` client.

:func:`run_grid` plans the members (:mod:`.plan`), submits one task a chunk
to a Dask client -- a :class:`~distributed.LocalCluster` sized to the
machine when no scheduler is named, else ``Client(address)`` of a running
``dask scheduler`` -- and gathers the chunks as they finish.  With an output
file, every finished chunk is first written next to it (``OUT.parts/``,
atomically), so an interrupted sweep resumes: a rerun of the same grid
skips the members on disk.  The Dataset depends only on the grid, never on
the number of workers or chunks: every member is computed alone, by the
same engine as :func:`~manipctl.simulate`, and placed by its number.

The law is loaded once, when the grid is read, and travels to the workers
with its dependency fingerprint (:attr:`GridConfig.law_hash`): a worker in
another process loads it once and checks the fingerprint, so a law (or a
module it imports) edited during the sweep stops it with one line naming
the change instead of mixing two laws into one Dataset.

A member that diverges, hits a work bound, or fails (an exception of the
law, the solver, even of a whole task) is recorded -- status, message,
divergence time -- and never stops the others.
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings

import numpy as np

from .._validate import quote
from .parts import parts_folder
from .records import (STATUSES, empty_records, member_record,
                      trajectory_times)

__all__ = ["run_grid", "run_chunk", "member_record", "parts_folder",
           "dask_client", "worker_count", "numba_threads",
           "require_extra", "MissingExtra", "CONNECT_TIMEOUT", "STATUSES"]


def _status_of(exc):
    text = " ".join(str(exc).split()) or type(exc).__name__
    if "max_rhs_evals" in text or "work bound" in text:
        return "work-bound", text
    if "step size" in text:
        return "solver-failure", text
    return "failed", f"{type(exc).__name__}: {text}"


# ---------------------------------------------------------------------------
# One chunk (a task on a worker)
# ---------------------------------------------------------------------------

def run_chunk(config, engine, members, threads=1):
    """Run the members of one chunk; a Dask task (module level: picklable).

    Parameters
    ----------
    config : GridConfig
        The grid.
    engine : {'fast', 'block'}
        The engine of the grid (:class:`~manipctl.grid.plan.Plan`).
    members : ndarray of int
        Member numbers.
    threads : int
        Threads of the compiled sweep kernel in this task (1: one a
        worker thread, so workers do not oversubscribe the cores).

    Returns
    -------
    dict of ndarray
        The chunk's records, one row a member (``index`` holds the member
        numbers): see :func:`member_record`, plus ``diverged``,
        ``diverged_time``, ``nfev``, ``status`` and ``message``.
    """
    members = np.asarray(members, dtype=np.int64)
    # loaded once a process and checked against the grid's law_hash: a law
    # edited during the sweep raises LawChanged, it never mixes in
    law = config.law_object()
    n = config.links
    traj_times = trajectory_times(config)
    out = empty_records(config, members.size, law.n_states(n),
                 None if traj_times is None else traj_times.size)
    out["index"][:] = members
    values = [config.member_values(np.unravel_index(m, config.shape))
              for m in members]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if engine == "fast":
            _run_fast(config, values, out, traj_times, threads)
        else:
            for row, vals in enumerate(values):
                _run_block(config, vals, out, row, traj_times)
    out["message"] = out["message"].astype(str)
    return out


def _store(out, row, rec):
    for key, value in rec.items():
        out[key][row] = value


def _run_block(config, values, out, row, traj_times):
    from ..errors import SimulationError
    from ..sim.engine import run_block
    from ..sim.scenario import make_scenario
    try:
        sc = make_scenario(**config.scenario_kwargs(values))
        res = run_block(sc)
    except (SimulationError, Exception) as exc:  # noqa: BLE001 -- recorded
        out["status"][row], out["message"][row] = _status_of(exc)
        return
    _record_result(out, row, res, config, traj_times)


@contextlib.contextmanager
def numba_threads(threads):
    """Run the compiled kernels with `threads` threads inside the block.

    Parameters
    ----------
    threads : int
        Threads (at least 1, at most numba's ``NUMBA_NUM_THREADS``); the
        previous count is put back on exit.  Without numba: nothing.
    """
    try:
        import numba
    except ImportError:
        yield
        return
    old = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(threads),
                                     numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(old)


#: The simulate keywords of the effects (manipctl.sim.effectkeys).
_EFFECT_KWARGS = ("sample_time", "delay", "actuator", "friction",
                  "anti_windup", "sensors")


def _run_fast(config, values, out, traj_times, threads):
    """Members on the compiled engine: one batch sweep per (t_final, x0)."""
    groups = {}
    for row, vals in enumerate(values):
        kw = config.scenario_kwargs(vals)
        # a batch sweep shares everything but gains, disturbance and payload:
        # members whose effects or arms differ (a grid over torque_limit,
        # arm, ...) are in different groups
        key = (kw["t_final"], kw.get("initial_state"), vals.get("arm"),
               tuple(repr(kw.get(k)) for k in _EFFECT_KWARGS))
        groups.setdefault(key, []).append((row, kw))
    with numba_threads(threads):
        for rows in groups.values():
            try:
                _sweep_group(config, rows, out, traj_times)
            except Exception:  # noqa: BLE001 -- isolate the failing member
                for row, kw in rows:
                    _run_one_fast(config, kw, out, row, traj_times)


def _sweep_group(config, rows, out, traj_times):
    from ..sim.batch import sweep
    kw0 = rows[0][1]
    common = {k: v for k, v in kw0.items()
              if k not in ("controller", "gains", "disturbance", "payload")}
    res = sweep(kw0["controller"], [kw["gains"] for _, kw in rows],
                disturbances=[kw.get("disturbance",
                                     np.zeros(config.links))
                              for _, kw in rows],
                payloads=[kw.get("payload", 0.0) for _, kw in rows],
                progress=False, chunk_size=len(rows), last=config.last,
                max_total_rhs_evals=None, **common)
    n = config.links
    ref = res.scenario(0).reference
    qd_grid = ref.sample(res.t)[0]
    for j, (row, _) in enumerate(rows):
        status = str(res.status[j])
        out["nfev"][row] = res.nfev[j]
        if status not in ("ok", "diverged"):
            out["status"][row] = status
            out["message"][row] = (
                "stopped after max_rhs_evals right-hand-side evaluations"
                if status == "work-bound" else
                "Required step size is less than spacing between numbers")
            continue
        valid = ~np.isnan(res.x[j, 0])
        t = res.t[valid]
        x = res.x[j][:, valid]
        u = res.u[j][:, valid]
        qd = qd_grid[:, valid]
        if res.diverged[j]:
            tev = float(res.diverged_time[j])
            t = np.append(t, tev)
            x = np.hstack([x, res.x_event[j][:, None]])
            u = np.hstack([u, res.u_event[j][:, None]])
            qd = ref.sample(t)[0]
            out["diverged"][row] = True
            out["diverged_time"][row] = tev
            sc = res.scenario(j)
            out["message"][row] = (
                f"diverged: a state left +-{sc.state_bound:g} at t = "
                f"{tev:.6g} s. {sc.law.hint(sc)}")
        out["status"][row] = status
        _store(out, row, member_record(t, x[:n], qd, u, x[2 * n:],
                                       bool(res.diverged[j]), config.last,
                                       traj_times))


def _run_one_fast(config, kw, out, row, traj_times):
    from ..sim.engine import run_fast
    from ..sim.scenario import make_scenario
    try:
        res = run_fast(make_scenario(**kw))
    except Exception as exc:  # noqa: BLE001 -- recorded, never stops others
        out["status"][row], out["message"][row] = _status_of(exc)
        return
    _record_result(out, row, res, config, traj_times)


def _record_result(out, row, res, config, traj_times):
    """Store one member's SimulationResult in row `row` of the chunk `out`."""
    _store(out, row, member_record(res.t, res.q, res.qd, res.u,
                                   res.controller_states, res.diverged,
                                   config.last, traj_times))
    out["diverged"][row] = res.diverged
    out["diverged_time"][row] = (np.nan if res.diverged_time is None
                                 else res.diverged_time)
    out["nfev"][row] = res.nfev
    out["status"][row] = "diverged" if res.diverged else "ok"
    out["message"][row] = res.message if res.diverged else ""

# ---------------------------------------------------------------------------
# The driver
# ---------------------------------------------------------------------------

#: Seconds the connection to a Dask scheduler may take (connecting and the
#: handshake only, never the work): a server that accepts but never answers
#: is refused after this long.
CONNECT_TIMEOUT = 30.0


class MissingExtra(ImportError):
    """The ``sweep`` extra (dask, distributed, xarray) is not installed."""


def require_extra():
    """Refuse at once, naming the extra, when the sweep packages are missing.

    Raises
    ------
    MissingExtra
        If ``dask``, ``distributed`` or ``xarray`` cannot be imported.
    """
    import importlib
    missing = []
    for name in ("dask", "distributed", "xarray"):
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append(name)
    if missing:
        raise MissingExtra(
            f"sweeps need the 'sweep' extra ({', '.join(missing)} not "
            "installed): pip install 'manipctl[sweep]'")


def _connect(address, timeout):
    """``Client(address)``, bounded: connect, handshake and registration.

    distributed bounds the TCP connect but not the handshake that follows,
    so the whole construction runs in a thread and is waited for at most
    `timeout` s (Ctrl-C interrupts the wait).
    """
    import threading

    from dask.distributed import Client
    box = {}
    lock = threading.Lock()
    finished = threading.Event()

    def connect():
        try:
            client = Client(address, timeout=f"{timeout}s")
        except BaseException as exc:  # noqa: BLE001 -- reported below
            box["error"] = exc
        else:
            with lock:
                if box.get("abandoned"):
                    client.close()  # too late: nobody waits for it
                else:
                    box["client"] = client
        finally:
            finished.set()

    threading.Thread(target=connect, name="manipctl-connect",
                     daemon=True).start()
    finished.wait(timeout)
    with lock:
        if "client" in box:
            return box["client"]
        box["abandoned"] = True
    error = box.get("error")
    if error is None:
        why = (f"no answer within {timeout:g} s (the connect timeout bounds "
               "connecting only, not the work)")
    elif isinstance(error, (OSError, TimeoutError, ValueError)):
        why = " ".join(str(error).split()) or type(error).__name__
    else:
        raise error
    raise ValueError(f"cannot reach the Dask scheduler at {quote(address)}: "
                     f"{quote(why) if len(why) > 200 else why}")


@contextlib.contextmanager
def dask_client(client, scheduler, n_workers, processes,
                connect_timeout=CONNECT_TIMEOUT):
    """A ``dask.distributed`` client for the time of the block.

    The one rule of where a sweep (and a tuner's population) runs: the
    given `client` (not closed here), else ``Client(scheduler)`` connected
    within `connect_timeout`, else a local cluster of `n_workers` (default
    one a core) single-threaded workers, processes or threads on loopback.

    Parameters
    ----------
    client : distributed.Client or None
    scheduler : str or None
        Address of a running scheduler.
    n_workers : int or None
    processes : bool
        Local workers as processes (True) or threads.
    connect_timeout : float
        Seconds connecting to `scheduler` may take.

    Yields
    ------
    distributed.Client
    """
    if client is not None:
        yield client
        return
    from dask.distributed import Client, LocalCluster
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip():
            raise ValueError(f"scheduler must be an address such as "
                             f"'tcp://127.0.0.1:8786', got {quote(scheduler)}")
        c = _connect(scheduler, connect_timeout)
        try:
            yield c
        finally:
            c.close()
        return
    if n_workers is None:
        n_workers = max(1, len(os.sched_getaffinity(0))
                        if hasattr(os, "sched_getaffinity")
                        else os.cpu_count() or 1)
    import logging
    # worker processes listen on loopback only; threads talk in-process
    where = {"host": "127.0.0.1"} if processes else {}
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1,
                           processes=processes, dashboard_address=None,
                           silence_logs=logging.ERROR, **where)
    try:
        c = Client(cluster)
        try:
            yield c
        finally:
            c.close()
    finally:
        cluster.close()


def worker_count(client):
    """Workers the client's scheduler knows (at least 1).

    Parameters
    ----------
    client : distributed.Client

    Returns
    -------
    int
    """
    try:
        return max(1, len(client.scheduler_info().get("workers", {})))
    except Exception:  # noqa: BLE001 -- only the default chunk size
        return 1


def run_grid(config, out=None, *, law=None, client=None, scheduler=None,
             n_workers=None, processes=True, chunk_size=None, progress=False,
             command=None, connect_timeout=CONNECT_TIMEOUT, report=None):
    """Run a grid on Dask and return (and optionally write) its Dataset.

    Parameters
    ----------
    config : GridConfig, dict, str or os.PathLike
        The grid: validated, a dict as read from TOML, or a TOML file.
    out : str or os.PathLike, optional
        NetCDF file to write (atomically).  Finished chunks are kept in
        ``OUT.parts/`` until it is written, and a rerun of the same grid
        skips them (resume) -- only if the grid, the law's dependency
        fingerprint and the engine are the same, and only the parts that
        pass every check (:mod:`manipctl.grid.parts`).
    law : str or ControlLaw, optional
        The law, overriding the grid's ``law`` key (e.g. a law object
        written in a notebook).
    client : distributed.Client, optional
        A client to run on (not closed here).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``); a client
        is connected and closed here.
    n_workers : int, optional
        Workers of the local cluster started when neither `client` nor
        `scheduler` is given (default: one a core of this machine).
    processes : bool
        Local cluster workers as processes (default) or threads.
    chunk_size : int, optional
        Members a chunk (default: the grid's, else sized to memory).
    progress : bool
        Show progress bars on stderr (checking many gain sets; the chunks).
    command : list of str, optional
        The command line, for the provenance (default ``sys.argv``).
    connect_timeout : float
        Seconds connecting to `scheduler` may take (default
        :data:`CONNECT_TIMEOUT`); it never bounds the work.
    report : callable, optional
        ``report(line)`` is called with what a resume found (default: say
        nothing).

    Returns
    -------
    xarray.Dataset
        See :func:`manipctl.grid.dataset.build_dataset`.

    Raises
    ------
    MissingExtra
        Without the ``sweep`` extra (checked first).
    ValueError, TypeError
        For a bad grid (one line), an unreachable scheduler, or a law that
        changed during the sweep (:class:`~manipctl.grid.config.LawChanged`).
    """
    require_extra()
    from .._validate import real_number
    from .config import GridConfig, load_config, parse_config
    from .plan import make_plan
    connect_timeout = real_number("connect_timeout", connect_timeout,
                                  positive=True, limit=86400)
    if isinstance(config, GridConfig):
        cfg = config if law is None else parse_config(
            _config_dict(config), law=law, source=config.source)
    elif isinstance(config, dict):
        cfg = parse_config(config, law=law)
    elif isinstance(config, (str, os.PathLike)):
        cfg = load_config(config, law=law)
    else:
        raise TypeError("config must be a GridConfig, a dict or a TOML file, "
                        f"got {type(config).__name__}")
    if out is not None:
        from .dataset import check_output
        check_output(out)

    # every member's settings are checked before any cluster starts
    plan = make_plan(cfg, chunk_size=chunk_size, progress=progress)
    for note in plan.warnings:
        warnings.warn(f"{cfg.law_name}: {note}", _warning_class(),
                      stacklevel=2)
    store = None
    parts = []
    if out is not None:
        from .parts import PartStore
        traj = trajectory_times(cfg)
        store = PartStore(out, cfg, plan.engine,
                          cfg.law_object().n_states(cfg.links),
                          None if traj is None else traj.size)
        parts, notes = store.load()
        for note in notes:
            warnings.warn(note, _warning_class(), stacklevel=2)
    done = {int(i) for p in parts for i in p["index"]}
    if done and report is not None:
        report(f"resuming from {parts_folder(out)}: {len(done)} of "
               f"{cfg.size} members done")
    plan.rechunk(done=done, chunk_size=chunk_size)
    if plan.chunks:
        with dask_client(client, scheduler, n_workers, processes,
                     connect_timeout) as c:
            if chunk_size is None and cfg.chunk_size is None:
                plan.rechunk(done=done, n_workers=worker_count(c))
            parts.extend(_execute(c, cfg, plan, store, progress))
    return _finish(cfg, plan, parts, out, store, command)


def _warning_class():
    from ..errors import ManipctlWarning
    return ManipctlWarning


def _config_dict(cfg):
    """A GridConfig back as a plain dict (to re-parse with another law)."""
    fixed = {k: (list(v) if isinstance(v, tuple) else v)
             for k, v in cfg.fixed.items()}
    fixed["links"] = cfg.links
    d = {"engine": cfg.engine, "fixed": fixed,
         "grid": {k: [list(x) if isinstance(x, tuple) else x for x in v]
                  for k, v in cfg.grid.items()},
         "output": {"last": cfg.last}}
    if cfg.trajectory_rate is not None:
        d["output"]["trajectory_rate"] = cfg.trajectory_rate
    run = {"memory_mb": cfg.memory_mb}
    if cfg.chunk_size is not None:
        run["chunk_size"] = cfg.chunk_size
    d["run"] = run
    return d


def _execute(client, cfg, plan, store, progress):
    """Submit the chunks, store each as it finishes; return the records."""
    from dask.distributed import as_completed

    from .config import LawChanged
    if not plan.chunks:
        return []
    # the grid goes to the workers once, not once a chunk; with it the
    # law's hash, which every worker checks when it loads the law
    [cfg_future] = client.scatter([cfg], broadcast=False, hash=False)
    futures = {client.submit(run_chunk, cfg_future, plan.engine, chunk,
                             pure=False): chunk for chunk in plan.chunks}
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=len(futures), desc=f"sweep {cfg.law_name}",
                   unit="chunk", file=sys.stderr, leave=False)
    nxc = cfg.law_object().n_states(cfg.links)
    traj = trajectory_times(cfg)
    records = []
    try:
        for fut in as_completed(futures):
            chunk = futures.pop(fut)
            try:
                rec = fut.result()
            except LawChanged:
                raise  # never a result: the sweep stops, naming the change
            except Exception as exc:  # noqa: BLE001 -- a task failed whole
                rec = empty_records(cfg, chunk.size, nxc,
                             None if traj is None else traj.size)
                rec["index"][:] = chunk
                status, text = _status_of(exc)
                rec["status"][:] = status
                rec["message"] = np.full(chunk.size, f"task failed: {text}")
            if store is not None:
                store.write(rec)
            records.append(rec)
            if bar is not None:
                bar.update(1)
    finally:
        for fut in futures:
            fut.cancel()
        if bar is not None:
            bar.close()
    return records


def _finish(cfg, plan, parts, out, store, command):
    from .dataset import build_dataset, write_dataset
    ds = build_dataset(cfg, plan, parts, command=command)
    if out is not None:
        write_dataset(ds, out)
        store.remove()
    return ds

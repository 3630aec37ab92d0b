"""The results of a grid as an :class:`xarray.Dataset`, and its NetCDF file.

One dimension per grid key, in the grid's order, plus ``joint`` (and
``controller_state``, ``time`` where they apply).  A gain, ``payload`` and
``t_final`` are their own coordinates; ``disturbance`` and
``initial_state`` (vectors) are numbered 0, 1, ... with the vectors as
coordinates ``disturbance_value (disturbance, joint)`` and
``initial_state_value (initial_state, state)`` -- plus
``disturbance_norm`` (the Euclidean norm, for a map axis).

Variables:

====================== ====================== =====================================
name                   dims                   meaning
====================== ====================== =====================================
max_abs_error_last     grid, joint            max ``|q - q_d|`` over the last
                                              ``last`` s (rad; NaN if diverged)
rms_error              grid, joint            RMS of ``q - q_d`` over the run
peak_abs_u             grid, joint            max ``|u|`` (N m)
final_error            grid, joint            ``q - q_d`` at the end of the run
final_controller_state grid, controller_state the law's states at the end
diverged               grid                   the state bound was hit
diverged_time          grid                   when (s; NaN otherwise)
status                 grid                   ``ok``, ``diverged``, ``work-bound``,
                                              ``solver-failure`` or ``failed``
message                grid                   why (empty for ``ok``)
nfev                   grid                   right-hand-side evaluations
traj_q, traj_u         grid, joint, time      downsampled q and u (optional)
====================== ====================== =====================================

Attributes: ``law``, ``engine`` (and ``engine_reason``), ``config`` (the
grid as canonical JSON), ``scenario`` (the first member's full scenario
record, JSON), ``provenance`` (versions, commit, command line and the law's
dependency fingerprint, JSON), ``fingerprint`` (grid and law) and
``law_hash`` (the law's dependency fingerprint alone).  The Dataset depends only on the grid: the same for any
number of workers or chunks (``provenance`` records the command line).
"""

from __future__ import annotations

import json
import os

import numpy as np

from .. import _io

__all__ = ["build_dataset", "write_dataset", "load_dataset", "check_output",
           "VARIABLES", "netcdf_engine"]

#: Per-member variables (with their extra dimensions).
VARIABLES = {
    "max_abs_error_last": ("joint",),
    "rms_error": ("joint",),
    "peak_abs_u": ("joint",),
    "final_error": ("joint",),
    "final_controller_state": ("controller_state",),
    "diverged": (),
    "diverged_time": (),
    "status": (),
    "message": (),
    "nfev": (),
    "traj_q": ("joint", "time"),
    "traj_u": ("joint", "time"),
}

_UNITS = {"max_abs_error_last": "rad", "rms_error": "rad",
          "peak_abs_u": "N m", "final_error": "rad", "diverged_time": "s",
          "traj_q": "rad", "traj_u": "N m", "payload": "kg", "t_final": "s",
          "disturbance_value": "N m", "disturbance_norm": "N m"}


def build_dataset(config, plan, parts, command=None):
    """Assemble the Dataset of a grid from its chunk records.

    Parameters
    ----------
    config : GridConfig
        The grid.
    plan : Plan
        Its plan (the engine).
    parts : list of dict
        Chunk records (:func:`manipctl.grid.run.run_chunk`), covering every
        member once.
    command : list of str, optional
        The command line for the provenance (default ``sys.argv``).

    Returns
    -------
    xarray.Dataset

    Raises
    ------
    ValueError
        If the records do not cover every member.
    """
    import xarray as xr

    from ..provenance import provenance, scenario_record
    from ..sim.scenario import make_scenario
    from .records import empty_records, trajectory_times
    import warnings

    cfg = config
    law = cfg.law_object()
    n = cfg.links
    size = cfg.size
    names = {"final_state": "final_controller_state"}
    traj = trajectory_times(cfg)
    # every variable starts as a failed member's (NaN, 'failed'), never as
    # uninitialised memory; each record fills exactly its own keys
    empty = empty_records(cfg, size, law.n_states(n),
                   None if traj is None else traj.size)
    flat = {names.get(k, k): v for k, v in empty.items() if k != "index"}
    seen = np.zeros(size, bool)
    for rec in parts:
        if set(rec) != set(empty):
            raise ValueError("a record has the keys "
                             f"{sorted(rec)}, not {sorted(empty)}")
        idx = np.asarray(rec["index"], dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= size or seen[idx].any()
                         or np.unique(idx).size != idx.size):
            raise ValueError("a record's members are out of range or repeat")
        seen[idx] = True
        for key, value in rec.items():
            if key != "index":
                flat[names.get(key, key)][idx] = value
    if not seen.all():
        raise ValueError(f"the records cover {int(seen.sum())} of {size} "
                         "members")
    dims = cfg.dims
    shape = cfg.shape
    coords = {"joint": np.arange(1, n + 1)}
    for key, values in cfg.grid.items():
        if key == "disturbance":
            d = np.array(values, dtype=float)
            coords[key] = np.arange(len(values))
            coords["disturbance_value"] = ((key, "joint"), d)
            coords["disturbance_norm"] = ((key,), np.linalg.norm(d, axis=1))
        elif key == "initial_state":
            coords[key] = np.arange(len(values))
            coords["state"] = [f"{s}{i + 1}" for s in ("q", "dq")
                               for i in range(n)]
            coords["initial_state_value"] = ((key, "state"),
                                             np.array(values, dtype=float))
        elif key == "arm":   # names (a URDF by its path)
            coords[key] = np.array(values, dtype=str)
        else:
            coords[key] = np.array(values, dtype=float)
    states = law.column_names(n)
    if states:
        coords["controller_state"] = list(states)
    if traj is not None:
        coords["time"] = traj
    data = {}
    for key, extra in VARIABLES.items():
        if key not in flat or (key == "final_controller_state" and not states):
            continue
        arr = flat[key].reshape(shape + flat[key].shape[1:])
        if arr.dtype == object:
            arr = arr.astype(str)
        data[key] = (dims + extra, arr)
    ds = xr.Dataset(data, coords=coords)
    for key, unit in _UNITS.items():
        if key in ds.variables:
            ds[key].attrs["units"] = unit
    first = {k: v[0] for k, v in cfg.grid.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = make_scenario(**cfg.scenario_kwargs(first))
    prov = provenance(command)
    # the law every member ran with (checked by every worker), not the
    # law's file as it is now
    prov["law"] = {"name": law.name, "fingerprint": cfg.law_hash,
                   "parts": dict(cfg.law_parts)}
    ds.attrs.update({
        "title": f"manipctl sweep of {law.name}",
        "law": law.name,
        "engine": plan.engine,
        "engine_reason": plan.engine_reason,
        "grid_dims": json.dumps(list(dims)),
        "config": cfg.text,
        "scenario": json.dumps(scenario_record(sc, plan.engine),
                               sort_keys=True),
        "provenance": json.dumps(prov, sort_keys=True),
        "fingerprint": cfg.fingerprint(),
        "law_hash": cfg.law_hash,
        "members": size,
    })
    return ds


def check_output(path):
    """Refuse an output path that cannot be written, before any work.

    Parameters
    ----------
    path : str or os.PathLike
        The NetCDF file to write (``.nc``).

    Returns
    -------
    str
        The path.

    Raises
    ------
    ValueError
        For another extension, a missing or read-only folder, or a folder
        at the path.
    """
    path = os.fspath(path)
    if os.path.splitext(path)[1].lower() != ".nc":
        raise ValueError(f"cannot write {path!r}: the results file is "
                         "NetCDF, name it RESULTS.nc")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ValueError(f"cannot write {path!r}: folder {folder} does not "
                         "exist")
    if not os.access(folder, os.W_OK):
        raise ValueError(f"cannot write {path!r}: folder {folder} is not "
                         "writable")
    if os.path.isdir(path):
        raise ValueError(f"cannot write {path!r}: it is a folder")
    from .parts import check_folder
    check_folder(path)  # the finished chunks stay in the output folder
    return path


def write_dataset(ds, path):
    """Write a sweep's Dataset to NetCDF atomically (h5netcdf).

    A temporary file in the same folder, then renamed over `path`: an
    interruption never leaves a truncated file.

    Parameters
    ----------
    ds : xarray.Dataset
        The results.
    path : str or os.PathLike
        Destination (``.nc``).

    Returns
    -------
    str
        The path written.
    """
    path = check_output(path)
    engine = netcdf_engine()
    if engine == "scipy":
        ds = _netcdf3(ds)
    with _io.atomic_path(path, suffix=".nc") as tmp:
        ds.to_netcdf(tmp, engine=engine)
    return path


def netcdf_engine():
    """The xarray engine that writes NetCDF here: h5netcdf, else scipy.

    h5netcdf (NetCDF4) needs h5py; without it the file is NetCDF3, written
    by SciPy (64-bit offsets; integers as int32, text as characters),
    which every NetCDF reader opens.

    Returns
    -------
    str
        ``'h5netcdf'`` or ``'scipy'``.
    """
    try:
        import h5netcdf  # noqa: F401
        import h5py  # noqa: F401
    except ImportError:
        return "scipy"
    return "h5netcdf"


def _netcdf3(ds):
    """NetCDF3 has no int64 and no booleans: store what it can hold."""
    ds = ds.copy()
    for name in list(ds.variables):
        var = ds[name]
        if var.dtype == np.int64:
            big = var.size and np.abs(var.values).max() > np.iinfo(np.int32).max
            ds[name] = var.astype(float if big else np.int32)
    return ds


def load_dataset(path):
    """Read a sweep's NetCDF file back (fully loaded, file closed).

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`write_dataset`.

    Returns
    -------
    xarray.Dataset
    """
    import xarray as xr
    with xr.open_dataset(path, engine=netcdf_engine()) as ds:
        ds = ds.load()
    for name in ("nfev", "joint"):
        if name in ds.variables and ds[name].dtype.kind in "iu":
            ds[name] = ds[name].astype(np.int64)
    for name in list(ds.variables):
        # text comes back as objects or bytes from some backends: str again
        if ds[name].dtype.kind in "OS":
            ds[name] = ds[name].astype(str)
    return ds

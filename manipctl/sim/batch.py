"""Batch sweeps: many closed-loop runs at once.

:func:`sweep` simulates many gain sets, disturbances or payloads of one
control law with the compiled engine of :mod:`manipctl.sim.fast` -- one numba
kernel loops over the runs in parallel (``prange``), each run with the same
adaptive RK45, tolerances, state bound and work bound as
``simulate(engine='fast')``, so a run of a sweep equals the individual
simulation (:meth:`SweepResult.result` rebuilds it).  Results come back as
arrays (:class:`SweepResult`) plus a tidy table (:meth:`SweepResult.table`,
:meth:`SweepResult.to_csv`; no pandas needed -- ``pandas.DataFrame(res.table())``
works if you have it).

Large sweeps show a tqdm progress bar on stderr and can be spread over any
:class:`concurrent.futures.Executor` (a process pool, or a
``dask.distributed`` client's ``get_executor()``): the runs are cut into
chunks and each chunk is submitted to the executor.

:func:`manipctl.design.stability_map.stability_map` uses a sweep to classify
``(kp, ki)`` of law (a) by simulation against the Routh boundary
``kd kp = ki`` of the error dynamics ``s^3 + kd s^2 + kp s + ki`` (eq. 6).
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
import sys
import time as _time
import warnings
from numbers import Integral, Real

import numpy as np

from . import fast as _fast
from .._validate import LIMITS, float_array, quote, real_number, real_vector
from ..errors import ManipctlWarning, SimulationError, deprecated
from ..laws.registry import get_law
from ._bounds import in_worker
from .metrics import error_metrics, window_start
from .result import package_result
from .scenario import make_scenario

#: The per-run metrics of a sweep, in the order of its metric matrix (the
#: definitions: manipctl.sim.metrics.error_metrics).
METRICS = ("final_error", "max_abs_error_last", "rms_error", "peak_abs_u")


#: Memory a sweep may allocate (bytes: kept trajectories, chunk buffers,
#: per-run records and the caller's own per-run arrays); beyond it, ask first.
MAX_SWEEP_BYTES = 4 * 2**30
#: Default work bound of a sweep: right-hand-side evaluations summed over
#: its runs (each run is bounded by max_rhs_evals too), checked between chunks.
DEFAULT_SWEEP_RHS_EVALS = 1_000_000_000

__all__ = ["sweep", "SweepResult"]

STATUS_TEXT = {_fast.DONE: "ok", _fast.DIVERGED: "diverged",
               _fast.FAIL_STEP: "solver-failure",
               _fast.FAIL_EVALS: "work-bound"}


# ---------------------------------------------------------------------------
# Building the runs
# ---------------------------------------------------------------------------

def _gain_sets(gains):
    """A list of gain dicts (overrides only) from the `gains` argument."""
    if gains is None:
        return [{}]
    if isinstance(gains, dict):
        if not gains:
            return [{}]
        arrays = {}
        for name, value in gains.items():
            arr = float_array(f"gain {name}", value).reshape(-1) \
                if not isinstance(value, Real) else np.array(
                    [real_number(f"gain {name}", value)])
            arrays[name] = arr
        lengths = {a.size for a in arrays.values() if a.size != 1}
        if len(lengths) > 1:
            raise ValueError(
                "gains: the arrays must have equal lengths (or length 1), got "
                + ", ".join(f"{k}: {a.size}" for k, a in arrays.items()))
        n = lengths.pop() if lengths else 1
        return [{name: float(a[i] if a.size > 1 else a[0])
                 for name, a in arrays.items()} for i in range(n)]
    try:
        sets = list(gains)
    except TypeError:
        raise TypeError(
            "gains must be a dict of name -> array or a list of dicts, got "
            f"{type(gains).__name__}") from None
    for g in sets:
        if not isinstance(g, dict):
            raise TypeError(
                f"gains: each gain set must be a dict, got {type(g).__name__}")
    return sets or [{}]


def _pairs(name, value, n=2):
    """A list of n-vectors from one vector or a sequence of them."""
    arr = float_array(name, value)
    if arr.shape == (n,):
        return [arr]
    if arr.ndim == 2 and arr.shape[1] == n and arr.shape[0] > 0:
        return list(arr)
    raise ValueError(
        f"{name} must be one vector of {n} entries (d1, d2, ...) or a "
        f"sequence of them, got shape {arr.shape}")


def _scalars(name, value):
    arr = float_array(name, value).reshape(-1)
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    return list(arr)


def _combine(lists, product):
    """Zip (broadcasting length-1 lists) or take the Cartesian product."""
    if product:
        return [tuple(c) for c in itertools.product(*lists)]
    lengths = {len(v) for v in lists if len(v) != 1}
    if len(lengths) > 1:
        raise ValueError(
            "gains, disturbances and payloads must have equal numbers of "
            "entries (or one entry) unless product=True; got "
            f"{[len(v) for v in lists]}")
    n = lengths.pop() if lengths else 1
    return [tuple(v[i] if len(v) > 1 else v[0] for v in lists)
            for i in range(n)]


# ---------------------------------------------------------------------------
# Result
# ---------------------------------------------------------------------------

@dataclasses.dataclass
class SweepResult:
    """Outcome of :func:`sweep`: arrays over runs plus a tidy table.

    The first axis of every array counts the runs (``len(result)``); ``j``
    is the number of joints, ``k`` of closed-loop states (arm, then law),
    ``N`` of output times.

    Attributes
    ----------
    law_name : str
        The name of the law simulated (its old name ``controller`` still
        reads, with a ManipctlDeprecationWarning, for one release).
    gains : dict of str to ndarray
        Complete gain set of every run, shape (runs,) each, by the law's gain
        names.
    disturbance : ndarray, shape (runs, j)
        Disturbance of every run (j joints).
    payload : ndarray, shape (runs,)
        Tip payload (kg) of every run, added to the ``arm``'s own payload as
        :func:`~manipctl.simulate` adds it.
    t : ndarray, shape (N,)
        Output times.
    x : ndarray, shape (runs, k, N) or None
        States (arm, then controller) on the output grid; NaN after a run
        diverged.  None if ``keep_trajectories=False``.
    u : ndarray, shape (runs, j, N) or None
        Torques on the output grid (NaN after divergence).
    x_event : ndarray, shape (runs, k)
        State at the divergence time (NaN for runs that did not diverge).
    u_event : ndarray, shape (runs, j)
        Torque at the divergence time.
    status : ndarray of str, shape (runs,)
        ``'ok'``, ``'diverged'``, ``'work-bound'`` (max_rhs_evals exceeded)
        or ``'solver-failure'``.
    diverged : ndarray of bool, shape (runs,)
    diverged_time : ndarray, shape (runs,)
        NaN where not diverged.
    nfev : ndarray of int, shape (runs,)
        Right-hand-side evaluations per run.
    final_error : ndarray, shape (runs, j)
        ``q - q_d`` at the last valid output time.
    max_abs_error_last : ndarray, shape (runs, j)
        Max ``|q - q_d|`` over the last `last` seconds (as
        :meth:`SimulationResult.summary`); NaN unless status is ok.
    rms_error : ndarray, shape (runs, j)
        RMS of ``q - q_d`` over the valid outputs.
    peak_abs_u : ndarray, shape (runs, j)
        Max ``|u|`` over the valid outputs.
    elapsed : float
        Wall time of the sweep in s.
    law : ControlLaw
        The law object simulated.
    """

    law_name: str
    gains: dict
    disturbance: np.ndarray
    payload: np.ndarray
    t: np.ndarray
    x: np.ndarray | None
    u: np.ndarray | None
    x_event: np.ndarray
    u_event: np.ndarray
    status: np.ndarray
    diverged: np.ndarray
    diverged_time: np.ndarray
    nfev: np.ndarray
    final_error: np.ndarray
    max_abs_error_last: np.ndarray
    rms_error: np.ndarray
    peak_abs_u: np.ndarray
    elapsed: float = 0.0
    law: object = dataclasses.field(default=None, repr=False)
    _scenario_kwargs: dict = dataclasses.field(default_factory=dict,
                                               repr=False)

    @property
    def controller(self):
        """The law's name: the old spelling of :attr:`law_name` (deprecated)."""
        deprecated("SweepResult.controller", "SweepResult.law_name")
        return self.law_name

    def __repr__(self):
        # a summary, as xarray prints a Dataset: the arrays are one
        # attribute away (they would fill pages)
        n, j = len(self), self.disturbance.shape[1]
        counts = ", ".join(f"{s} {c}" for s, c in zip(
            *np.unique(self.status.astype(str), return_counts=True)))
        ranges = ", ".join(
            f"{k} {np.min(v):.4g}" if np.min(v) == np.max(v) else
            f"{k} {np.min(v):.4g}..{np.max(v):.4g}"
            for k, v in self.gains.items()) if n else "-"
        ok = self.status == "ok"
        worst = (f"{np.max(self.max_abs_error_last[ok]):.3g} rad"
                 if ok.any() else "-")
        kept = "kept" if self.x is not None else "not kept"
        return "\n".join([
            f"<manipctl.SweepResult {self.law_name!r}>",
            f"Sizes:   runs: {n}, joints: {j}, times: {self.t.size} "
            f"(trajectories {kept})",
            f"Status:  {counts or '-'}",
            f"Gains:   {ranges}",
            f"Error:   worst max |q - q_d| over the last window (ok runs) "
            f"{worst}",
            f"Elapsed: {self.elapsed:.3g} s; .table() for one row per run"])

    def __len__(self):
        return self.status.size

    def table(self):
        """The sweep as a tidy table: one dict per run.

        Returns
        -------
        list of dict
            Keys: the gains, ``payload``, ``d1``, ``d2``, ... (one per
            joint), ``status``, ``diverged_time``, ``nfev``, then per joint
            ``final_error1``, ..., ``max_abs_error_last1``, ...,
            ``rms_error1``, ..., ``peak_abs_u1``, ....
        """
        rows = []
        for i in range(len(self)):
            row = {name: float(v[i]) for name, v in self.gains.items()}
            row["payload"] = float(self.payload[i])
            for j in range(self.disturbance.shape[1]):
                row[f"d{j + 1}"] = float(self.disturbance[i, j])
            row["status"] = str(self.status[i])
            row["diverged_time"] = (float(self.diverged_time[i])
                                    if self.diverged[i] else None)
            row["nfev"] = int(self.nfev[i])
            for name in METRICS:
                arr = getattr(self, name)
                for j in range(arr.shape[1]):
                    row[f"{name}{j + 1}"] = float(arr[i, j])
            rows.append(row)
        return rows

    def to_csv(self, path):
        """Write :meth:`table` as CSV (header row, one line per run).

        Parameters
        ----------
        path : str or os.PathLike
            Destination file (written atomically: a temporary file in the
            same folder, then renamed).

        Returns
        -------
        None
        """
        from .._io import atomic_write
        rows = self.table()

        def write(fh):
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            for row in rows:
                writer.writerow({k: ("" if v is None else v)
                                 for k, v in row.items()})
        atomic_write(path, write)  # never a truncated file

    def _run_index(self, i):
        """`i` checked as a run index (negative counts from the end): numpy
        indexing gave its own messages, and ``True`` an ambiguous-truth
        error."""
        n = len(self)
        if isinstance(i, bool) or not isinstance(i, Integral):
            raise TypeError(f"a run index must be an integer, got "
                            f"{i!r:.40}")
        if not -n <= i < n:
            raise ValueError(f"run index {int(i)} is out of range: the sweep "
                             f"has {n} runs (0 to {n - 1}, or -{n} to -1)")
        return int(i) % n

    def scenario(self, i):
        """The validated :class:`~manipctl.sim.scenario.Scenario` of run `i`.

        Parameters
        ----------
        i : int
            Run index.

        Returns
        -------
        Scenario

        Raises
        ------
        TypeError, ValueError
            If `i` is not an integer index of a run.
        """
        i = self._run_index(i)
        gains = {name: float(v[i]) for name, v in self.gains.items()}
        kw = dict(self._scenario_kwargs)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return make_scenario(
                self.law or self.law_name, gains, disturbance=self.disturbance[i],
                payload=float(self.payload[i]), **kw)

    def result(self, i):
        """Run `i` as a :class:`~manipctl.sim.result.SimulationResult`.

        It equals ``simulate(..., engine='fast')`` of that run (same
        integrator, same arrays), including the final point at the
        divergence time of a diverged run.

        Parameters
        ----------
        i : int
            Run index.

        Returns
        -------
        SimulationResult

        Raises
        ------
        TypeError, ValueError
            If `i` is not an integer index of a run, trajectories were not
            kept or the run did not complete.
        """
        i = self._run_index(i)
        if self.x is None:
            raise ValueError("run the sweep with keep_trajectories=True")
        if self.status[i] not in ("ok", "diverged"):
            raise ValueError(f"run {i} did not complete: {self.status[i]}")
        sc = self.scenario(i)
        valid = ~np.isnan(self.x[i, 0])
        t = self.t[valid]
        x = self.x[i][:, valid]
        u = self.u[i][:, valid]
        dt = None
        if self.diverged[i]:
            dt = float(self.diverged_time[i])
            t = np.append(t, dt)
            x = np.hstack([x, self.x_event[i][:, None]])
            u = np.hstack([u, self.u_event[i][:, None]])
        engine = "fast-sampled" if sc.sampled else "fast"
        return package_result(sc, t, x, u, int(self.nfev[i]), engine,
                                     dt, "sweep")


# ---------------------------------------------------------------------------
# Running
# ---------------------------------------------------------------------------

def _registered(law):
    """True if `law` is the registered law of its name (picklable by name)."""
    try:
        return get_law(law.name) is law
    except ValueError:
        return False


def _law_kernels(law, kinds=("two_link", "two_link")):
    """The compiled kernels of `law` (a law object or a registered name)."""
    from .fast import _codegen  # noqa: PLC0415 - the engine's compiler
    return _codegen.kernels(get_law(law), kinds)


def _run_chunk(law, kinds, held, Pm, L, X0, t_final, sample_time, t_out,
               rtol, atol, bound, max_evals, out=None, parallel=True):
    """Simulate the runs of one chunk with the law's compiled sweep kernel.

    Module-level (picklable with a registered law's name) so that any
    Executor can run it.

    Parameters
    ----------
    law : ControlLaw or str
        The law, or its registered name (what a process pool can pickle).
    kinds : tuple of str
        Arm kinds of the controller's model and of the true arm
        (:func:`manipctl.sim.fast.arm_kinds`).
    held : ndarray of bool, shape (m,)
        Run ``i`` is a sampled law (zero-order-hold loop).
    Pm : ndarray, shape (m, p)
        Packed parameters per run (:class:`manipctl.sim.fast.Layout`).
    L : ndarray of int64
        The layout's integer row.
    X0 : ndarray, shape (m, k)
        Initial states.
    t_final, sample_time : float
        Final time and sampling period (s).
    t_out : ndarray, shape (N,)
        Output times.
    rtol, atol, bound : float
        Tolerances and state bound.
    max_evals : int
        Work bound per run.
    out : tuple of ndarray, optional
        Arrays to fill in place (``X, U, status, nfev, ncol, tev``);
        default: new arrays.
    parallel : bool
        Use the multi-threaded kernel (False: one thread, GIL released).

    Returns
    -------
    tuple of ndarray
        ``X (m, k, N+1), U (m, j, N+1)`` (the first ``ncol`` columns
        filled, the last of them at the event for a diverged run),
        ``status, nfev, ncol, tev``.
    """
    module = _law_kernels(law, kinds)
    m, n = X0.shape
    nj = int(L[0])
    nt = t_out.size
    if out is None:
        out = (np.empty((m, n, nt + 1)), np.empty((m, nj, nt + 1)),
               np.zeros(m, np.int64), np.zeros(m, np.int64),
               np.zeros(m, np.int64), np.full(m, np.nan))
    kernel = module._sweep_kernel if parallel else module._sweep_serial
    # in a worker thread (both kernels release the GIL): a law that never
    # returns cannot make the sweep ignore Ctrl-C (issue 22, class 4)
    in_worker(
        kernel,
        np.ascontiguousarray(held, dtype=np.bool_), np.ascontiguousarray(Pm),
        np.ascontiguousarray(L, dtype=np.int64), np.ascontiguousarray(X0),
        float(t_final), float(sample_time),
        np.ascontiguousarray(t_out, dtype=float), float(rtol),
        float(atol), float(bound), int(max_evals), *out)
    return out


def _chunk_size(n_run, executor, chunk_size):
    if chunk_size is not None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) \
                or chunk_size <= 0:
            raise ValueError(
                f"chunk_size must be a positive integer, got {quote(chunk_size)}")
        return chunk_size
    if executor is not None:
        return max(1, min(1000, math.ceil(n_run / 32)))
    return max(16, min(500, math.ceil(n_run / 20)))


def sweep(controller="inverse-dynamics", gains=None, *, disturbances=None,
          payloads=None, product=False, t_final=10.0, progress=True,
          executor=None, chunk_size=None, keep_trajectories=True,
          last=2.0, max_wall_time=None,
          max_total_rhs_evals=DEFAULT_SWEEP_RHS_EVALS, _extra_bytes_per_run=0,
          **scenario_kwargs):
    """Simulate many runs of one controller with the compiled engine.

    Parameters
    ----------
    controller : str or ControlLaw
        The law: a registered name, ``FILE.py:NAME``,
        ``package.module:NAME`` or a law object (any law the fast engine
        can compile).
    gains : dict of str to array_like, or list of dict, optional
        Gain sets by the law's gain names: ``{'kp': [..], 'ki': [..]}``
        (equal lengths, or length 1 to broadcast) or a list of gain dicts.
        Gains not given take the law's defaults.
    disturbances : array_like, shape (j,) or (m, j), optional
        Torque disturbances, one entry per joint (default: the
        ``disturbance`` keyword, else 0).
    payloads : float or array_like, shape (m,), optional
        Tip payloads in kg on the true arm, *added* to the ``arm``'s own
        payload exactly as :func:`~manipctl.simulate` adds its `payload`
        (default: the ``payload`` keyword, else 0).
    product : bool
        False (default): gain sets, disturbances and payloads are zipped
        (length-1 entries broadcast).  True: their Cartesian product.
    t_final : float
        Simulated time per run in s.
    progress : bool
        Show a tqdm progress bar on stderr for sweeps of more than one chunk.
    executor : concurrent.futures.Executor, optional
        Where to run the chunks (e.g. ``ProcessPoolExecutor()`` or a dask
        client's ``get_executor()``).  Default: in this process, with the
        compiled kernel's own threads.
    chunk_size : int, optional
        Runs per chunk (default: about 1/20 of the sweep, at most 500).
    keep_trajectories : bool
        Keep ``x`` and ``u`` on the output grid (default True); False keeps
        only the per-run metrics (less memory for huge sweeps).
    last : float
        Window in s of ``max_abs_error_last``.
    max_wall_time : float, optional
        Work bound on the whole sweep in s, checked between chunks (each run
        is bounded by ``max_rhs_evals``).
    max_total_rhs_evals : int or None
        Work bound on the whole sweep: right-hand-side evaluations summed
        over the runs, checked between chunks (default
        :data:`DEFAULT_SWEEP_RHS_EVALS`, 1e9; None: no bound).
    **scenario_kwargs
        Any other argument of :func:`~manipctl.sim.engine.simulate`
        (``rtol``, ``atol``, ``reference``, ``initial_state``, ``model``,
        ``arm``, ``disturbance``, ``payload``, ``disturbance_mode``,
        ``sample_time``, ``t_eval``, ``max_rhs_evals``, ``state_bound``).

    Returns
    -------
    SweepResult

    Raises
    ------
    ValueError, TypeError
        For invalid arguments (each run is validated as by ``simulate``).
    SimulationError
        If `max_wall_time` or `max_total_rhs_evals` is exceeded.

    Warns
    -----
    ManipctlWarning
        Once per kind of warning the law raises on its runs (e.g. the
        discontinuous law's ``||d|| >= kd``), with the number of runs.

    Examples
    --------
    >>> import numpy as np, manipctl as mc
    >>> res = mc.sweep("inverse-dynamics",
    ...                gains={"kp": np.linspace(10, 30, 4)},
    ...                t_final=2.0, progress=False)
    >>> res.status.tolist()
    ['ok', 'ok', 'ok', 'ok']
    """
    start = _time.perf_counter()
    law = get_law(controller)
    for bad in ("engine", "method", "max_wall_time", "gains"):
        if bad in scenario_kwargs:
            raise TypeError(f"sweep() got an unexpected argument {quote(bad)}")
    base_d = scenario_kwargs.pop("disturbance", None)
    base_payload = scenario_kwargs.pop("payload", 0.0)
    sets = _gain_sets(gains)
    if not sets:
        raise ValueError("sweep needs at least one run; got an empty batch")
    if max_wall_time is not None:
        real_number("max_wall_time", max_wall_time, positive=True)
    if max_total_rhs_evals is not None and (
            isinstance(max_total_rhs_evals, bool)
            or not isinstance(max_total_rhs_evals, (int, np.integer))
            or max_total_rhs_evals <= 0):
        raise ValueError("max_total_rhs_evals must be a positive integer or None, "
                         f"got {quote(max_total_rhs_evals)}")
    real_number("last", last, positive=True)
    kw = dict(scenario_kwargs, t_final=t_final)

    # Validate once through make_scenario (all shared arguments) ...
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = make_scenario(law, sets[0], disturbance=base_d,
                             payload=base_payload, **kw)
    nj = base.n_joints
    dists = _pairs("disturbances", base.disturbance if disturbances is None
                   else disturbances, nj)
    pays = _scalars("payloads",
                    base_payload if payloads is None else payloads)
    runs = _combine([sets, dists, pays], product)
    n_run = len(runs)
    if n_run == 0:
        raise ValueError("sweep needs at least one run; got an empty batch")
    reason = _fast.unsupported(base, sweep=True)
    if reason:
        raise ValueError(f"sweep runs on the fast engine only: {reason}")
    module = _fast.compile_law(base)  # one-line ValueError if it cannot
    layout = _fast.Layout(base)
    P0 = layout.pack(base)
    arms = {}

    def true_arm(p):
        # the payload rule is make_scenario's: added to the arm's own
        if p not in arms:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                arms[p] = make_scenario(law, base.gains, payload=p,
                                        **kw).arm.constants()
        return arms[p]

    # ... and each run's own values cheaply.
    Pm = np.repeat(P0[None, :], n_run, axis=0)
    held = np.zeros(n_run, np.bool_)
    full_gains = {name: np.empty(n_run) for name in law.gain_names}
    dist = np.empty((n_run, nj))
    pay = np.empty(n_run)
    warned = {}
    for i, (g, d, p) in enumerate(runs):
        merged = law.validate_gains(g)
        d = real_vector("disturbance", d, nj)
        if np.max(np.abs(d)) > LIMITS["disturbance"]:
            raise ValueError(
                f"disturbance {d.tolist()} of run {i} is too large: at most "
                f"{LIMITS['disturbance']:g} in magnitude")
        p = real_number("payload", p, nonneg=True, limit=LIMITS["payload"])
        for name, value in merged.items():
            full_gains[name][i] = value
        Pm[i, layout.gains] = [merged[name] for name in law.gain_names]
        Pm[i, layout.disturbance] = d
        Pm[i, layout.plant] = true_arm(p)
        dist[i] = d
        pay[i] = p
        held[i] = base.digital or law.is_sampled(merged)
        if held[i] and law.n_states(nj):
            raise ValueError(
                f"law {law.name!r} is sampled for the gains of run {i} and "
                f"has states {law.states}: a sampled law must be static")
        run_sc = dataclasses.replace(base, gains=merged, disturbance=d)
        for text in law.check(run_sc):
            warned.setdefault(text.split(":")[0], [0, text])[0] += 1
    for count, text in warned.values():
        warnings.warn(f"{count} of {n_run} {law.name} runs: {text}",
                      ManipctlWarning, stacklevel=2)
    law_ref = law.name if _registered(law) else law

    t_out = base.t_eval
    nt = t_out.size
    n = base.x0.size
    size = _chunk_size(n_run, executor, chunk_size)
    # What is really allocated: the kept trajectories (x and u, nt + 1
    # columns each), the chunk buffers (in this process; with an executor
    # every chunk's result comes back as a copy), the per-run records and
    # what the caller allocates per run on top.
    traj = (nt + 1) * (n + nj) * 8
    kept = n_run * traj if keep_trajectories else 0
    buffers = n_run * traj if executor is not None else (
        0 if keep_trajectories else min(size, n_run) * traj)
    records = n_run * (Pm.shape[1] + 2 * n + 6 * nj + len(law.gain_names) + 8) * 8
    stored = kept + buffers + records + n_run * int(_extra_bytes_per_run)
    if stored > MAX_SWEEP_BYTES:
        raise ValueError(
            f"{n_run} runs x {nt} output points would allocate "
            f"{stored / 2**30:.1f} GiB of trajectories and buffers (at most "
            f"{MAX_SWEEP_BYTES / 2**30:.0f} GiB): pass keep_trajectories="
            "False, a coarser t_eval or fewer runs")
    X0 = np.repeat(base.x0[None, :], n_run, axis=0)
    chunks = [slice(k, min(k + size, n_run)) for k in range(0, n_run, size)]
    qd_out = np.ascontiguousarray(base.reference.sample(t_out)[0])
    jw = window_start(t_out, last)
    if keep_trajectories:
        Xall = np.empty((n_run, n, nt + 1))
        Uall = np.empty((n_run, nj, nt + 1))
    status = np.zeros(n_run, np.int64)
    nfev = np.zeros(n_run, np.int64)
    ncol = np.zeros(n_run, np.int64)
    tev = np.full(n_run, np.nan)
    metrics = {name: np.zeros((n_run, nj)) for name in METRICS}
    x_event = np.full((n_run, n), np.nan)
    u_event = np.full((n_run, nj), np.nan)

    kinds = _fast.arm_kinds(base)

    def args(sl):
        return (law_ref, kinds, held[sl], Pm[sl], layout.L, X0[sl],
                base.t_final,
                base.sample_time, t_out, base.rtol, base.atol,
                base.state_bound, base.max_rhs_evals)

    def views(sl):
        if keep_trajectories:
            return (Xall[sl], Uall[sl], status[sl], nfev[sl], ncol[sl],
                    tev[sl])
        m = sl.stop - sl.start
        return (np.empty((m, n, nt + 1)), np.empty((m, nj, nt + 1)),
                status[sl], nfev[sl], ncol[sl], tev[sl])

    def store(sl, out, inplace):
        """Copy a chunk's results in place; the event columns, the metrics."""
        if not inplace:  # came back from an executor
            status[sl], nfev[sl], ncol[sl], tev[sl] = out[2:6]
            if keep_trajectories:
                Xall[sl] = out[0]
                Uall[sl] = out[1]
        Xc, Uc = (Xall[sl], Uall[sl]) if keep_trajectories else out[:2]
        after = np.arange(nt + 1) >= ncol[sl][:, None]  # not filled: NaN
        np.copyto(Xc, np.nan, where=after[:, None, :])
        np.copyto(Uc, np.nan, where=after[:, None, :])
        # the errors on the grid, and a diverged run's at its event (its
        # last column, at the event time): a single run's columns
        E = np.full((Xc.shape[0], nj, nt + 1), np.nan)
        np.subtract(Xc[:, :nj, :nt], qd_out, out=E[:, :, :nt])
        div = np.flatnonzero(status[sl] == _fast.DIVERGED)
        cols = ncol[sl][div] - 1
        if div.size:
            qd_event = base.reference.sample(tev[sl][div])[0].T
            E[div, :, cols] = Xc[div, :nj, cols] - qd_event
        chunk = error_metrics(E, Uc, jw, count=ncol[sl],
                              done=status[sl] == _fast.DONE)
        for name in METRICS:
            metrics[name][sl] = chunk[name]
        if div.size:
            x_event[sl.start + div] = Xc[div, :, cols]
            u_event[sl.start + div] = Uc[div, :, cols]
            Xc[div, :, cols] = np.nan
            Uc[div, :, cols] = np.nan

    # the sweep kernel compiles on its first use: say so before the bar
    # shows (here it would sit at 0 meanwhile)
    from .fast import _codegen  # noqa: PLC0415 - the engine's compiler
    _codegen.announce(module, ("_sweep_kernel",) if executor is None
                      else ("_sweep_serial",),
                      f"sweeps of law {law.name!r}")
    bar = None
    if progress and len(chunks) > 1:
        from tqdm.auto import tqdm
        bar = tqdm(total=n_run, desc=f"sweep {law.name}", unit="run",
                   file=sys.stderr, leave=False)

    def check_time():
        if max_wall_time is not None and \
                _time.perf_counter() - start > max_wall_time:
            raise SimulationError(
                f"sweep stopped after {max_wall_time:g} s of wall time "
                "(max_wall_time)")
        used = int(nfev.sum())
        if max_total_rhs_evals is not None and used > max_total_rhs_evals:
            raise SimulationError(
                f"sweep stopped after {used:.3g} right-hand-side evaluations, more "
                f"than its work bound max_total_rhs_evals = {max_total_rhs_evals:.3g} "
                "(default manipctl.sim.batch.DEFAULT_SWEEP_RHS_EVALS): pass a larger "
                "max_total_rhs_evals, fewer runs or a shorter t_final")

    try:
        if executor is None:
            for sl in chunks:
                store(sl, _run_chunk(*args(sl), out=views(sl)), True)
                if bar is not None:
                    bar.update(sl.stop - sl.start)
                check_time()
        else:
            from concurrent.futures import as_completed
            futures = {executor.submit(_run_chunk, *args(sl),
                                       parallel=False): sl for sl in chunks}
            try:
                for fut in as_completed(futures):
                    sl = futures[fut]
                    store(sl, fut.result(), False)
                    if bar is not None:
                        bar.update(sl.stop - sl.start)
                    check_time()
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
    finally:
        if bar is not None:
            bar.close()

    X = Xall[:, :, :nt] if keep_trajectories else None
    U = Uall[:, :, :nt] if keep_trajectories else None
    kw_keep = dict(scenario_kwargs, t_final=t_final)
    return SweepResult(
        law_name=law.name, gains=full_gains, disturbance=dist,
        payload=pay, t=t_out.copy(), x=X, u=U, x_event=x_event,
        u_event=u_event,
        status=np.array([STATUS_TEXT.get(int(s), "failed") for s in status]),
        diverged=status == _fast.DIVERGED, diverged_time=tev, nfev=nfev,
        **metrics, elapsed=_time.perf_counter() - start, law=law,
        _scenario_kwargs=kw_keep)

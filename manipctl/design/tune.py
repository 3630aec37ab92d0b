"""Gain tuning against the nonlinear loop: a seeded global search on the fast engine.

:func:`tune` looks for the gains of a law that minimise a cost of its
*nonlinear* simulations, robustly over a set of scenarios (payloads,
disturbances, initial states, horizons), under a torque limit:

* **cost** of a run: a built-in metric (:data:`OBJECTIVES`; the first and
  the last are the names of :meth:`SimulationResult.summary`), the largest
  over the joints, or a weighted sum of metrics, or a function of a
  :class:`~manipctl.sim.result.SimulationResult`;
* **robust**: the worst case (``aggregate='max'``) or the mean over the
  scenarios;
* **constraints**: peak ``|u|`` at most `peak_u` in every scenario, no
  divergence (a run that diverges or fails costs ``inf``, is counted and
  never crashes the search) and, for a law with a linear model, gains inside
  the Routh-stable region: a gain set the Routh test
  (:func:`~manipctl.design.routh_verdict` on the law's characteristic
  polynomial) rejects is never simulated -- it gets a penalty above every
  simulated cost and is counted in :attr:`TuneResult.routh_rejected`;
* **method**: ``scipy.optimize.differential_evolution``, seeded, with
  ``vectorized=True``: each generation's population is simulated as one
  :func:`manipctl.sim.batch.sweep` per group of scenarios that differ only in
  disturbance and payload (usually a single batch), started from the law's
  default gains (the paper's pole placement), in log10 of the gains by
  default; then a bounded Nelder--Mead polish (the worst case is not smooth).
  Work is bounded (`maxiter`, `max_evaluations`); Ctrl-C returns the best
  gains so far (``stopped='interrupted'``).

:func:`tune_config` reads the same from a tuning file: the sweep's schema
(:mod:`manipctl.grid.config`: ``law``, ``[fixed]``, ``[grid]`` over scenario
keys) plus a ``[tune]`` table (:data:`TUNE_KEYS`).
"""

from __future__ import annotations

import json
import math
import time
import warnings

import numpy as np

from .._validate import quote
from ..errors import deprecated
from ..laws import get_law
from ..sim.metrics import settling_time

__all__ = ["tune", "tune_config", "parse_tune", "TuneResult", "load_tune",
           "settling_time", "SCHEDULERS", "check_scheduler",
           "OBJECTIVES", "TUNE_KEYS"]

#: Built-in cost of a run, each per joint (then the largest over the joints).
OBJECTIVES = {
    "max_abs_error_last": "max |q - q_d| over the last `last` s (rad)",
    "rms_error": "RMS of q - q_d over the run (rad)",
    "peak_abs_u": "max |u| (N m)",
    "itae": "integral of t |q - q_d| dt (rad s^2)",
    "integral_u2": "integral of u^2 dt (N^2 m^2 s)",
    "settling_time": "time after which |q - q_d| stays within `band` (s)",
}
_TRAJECTORY = {"itae", "integral_u2", "settling_time"}
#: Values of `scheduler` besides a Dask scheduler's address.
SCHEDULERS = ("synchronous", "threads", "processes")
#: Keys of a tuning file's ``[tune]`` table.
TUNE_KEYS = ("gains", "objective", "aggregate", "peak_u", "seed", "maxiter",
             "popsize", "max_evaluations", "polish", "polish_evaluations",
             "scale", "band")
_SCENARIO_KEYS = ("disturbance", "payload", "initial_state", "t_final")
#: Penalties the search sees (never reported as costs): above every real
#: cost, ordered rejected > diverged > over the torque limit.
_REJECTED, _DIVERGED, _OVER = 1e30, 1e25, 1e20


class _Stop(Exception):
    """The evaluation budget is spent."""


class _Abort(Exception):
    """An error of an evaluation, carried past scipy (which turns a
    ValueError or TypeError of the objective into a RuntimeError)."""


def _positive_number(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a positive number, got {quote(value)}")
    return float(value)


def check_scheduler(scheduler=None, n_workers=None, connect_timeout=None):
    """Check :func:`tune`'s Dask arguments without starting anything.

    Parameters
    ----------
    scheduler, n_workers, connect_timeout
        As for :func:`tune`.

    Raises
    ------
    ValueError, TypeError
        One line naming the argument and what is allowed.
    """
    _pool(scheduler, n_workers, connect_timeout)


def _pool(scheduler, n_workers, connect_timeout):
    """A :class:`_Pool` for `tune`'s arguments, checked (not yet started)."""
    from ..grid.run import CONNECT_TIMEOUT
    if scheduler is not None:
        if not isinstance(scheduler, str) or not scheduler.strip() or (
                scheduler not in SCHEDULERS and ":" not in scheduler):
            raise ValueError(
                "scheduler must be one of " + ", ".join(SCHEDULERS)
                + f" or a scheduler address such as 'tcp://127.0.0.1:8786', "
                f"got {quote(scheduler)}")
    if n_workers is not None:
        n_workers = _positive_int("n_workers", n_workers, 256)
        if scheduler is None or scheduler not in SCHEDULERS:
            raise ValueError("n_workers sizes a local Dask cluster: give "
                             "scheduler = 'synchronous', 'threads' or "
                             "'processes' with it")
    if connect_timeout is None:
        connect_timeout = CONNECT_TIMEOUT
    else:
        if scheduler is None or scheduler in SCHEDULERS:
            raise ValueError("connect_timeout bounds connecting to a "
                             "scheduler address: not without one")
        connect_timeout = _positive_number("connect_timeout", connect_timeout)
    return _Pool(scheduler, n_workers, connect_timeout)


def _positive_int(name, value, limit=10**7):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be a whole number, got {quote(value)}")
    if not 1 <= value <= limit:
        raise ValueError(f"{name} must be from 1 to {limit:,}, got {value}")
    return int(value)


def _bounds(law, bounds, scale):
    if not isinstance(bounds, dict):
        raise TypeError(f"bounds must be a table gain -> [low, high], got "
                        f"{type(bounds).__name__}")
    if not bounds:
        raise ValueError("bounds are empty: give [low, high] for at least one "
                         f"gain of {law.name} ({', '.join(law.gain_names)})")
    out = {}
    for name, pair in bounds.items():
        if name not in law.gain_names:
            raise ValueError(f"unknown gain {quote(name)} for {law.name}; "
                             f"allowed: {', '.join(law.gain_names)}")
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise TypeError(f"bounds of {name} must be [low, high] numbers, "
                            f"got {quote(pair)}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"bounds of {name} must be finite, got {quote(pair)}")
        if not lo < hi:
            raise ValueError(f"bounds of {name}: need low < high, got [{lo:g}, {hi:g}]")
        if scale == "log" and lo <= 0:
            raise ValueError(f"bounds of {name}: a log-scale search needs "
                             f"low > 0, got {lo:g} (or scale = 'linear')")
        out[name] = (lo, hi)
    return out


def _objective(objective):
    """``{name: weight}`` or a callable of a SimulationResult."""
    if callable(objective):
        return objective
    if isinstance(objective, str):
        objective = {objective: 1.0}
    if not isinstance(objective, dict) or not objective:
        raise TypeError("objective must be a metric name, a table name -> "
                        "weight or a function of a SimulationResult")
    out = {}
    for name, w in objective.items():
        if name not in OBJECTIVES:
            raise ValueError(f"unknown objective {quote(name)}; allowed: "
                             f"{', '.join(OBJECTIVES)}")
        if isinstance(w, bool) or not isinstance(w, (int, float)) \
                or not math.isfinite(w) or w <= 0:
            raise ValueError(f"weight of {name} must be a positive number, "
                             f"got {quote(w)}")
        out[name] = float(w)
    return out


def _population_costs(law, groups, n_scen, objective, last, band,
                      fixed_gains, candidates):
    """Per candidate and scenario: (cost, peak ``|u|``); inf where a run failed.

    Each group of scenarios (those differing only in disturbance and
    payload) is one :func:`~manipctl.sim.batch.sweep` of the candidates
    times its scenarios.  Every run is computed alone, so a candidate's
    costs do not depend on which others share its batch (the population
    can be split across Dask tasks without changing the search).
    """
    from ..sim.batch import sweep
    m = len(candidates)
    cost = np.full((m, n_scen), np.inf)
    peak = np.full((m, n_scen), np.inf)
    traj = callable(objective) or bool(_TRAJECTORY & set(objective))
    for kw, members in groups:
        idx = [i for i, _, _ in members]
        gains = [{**fixed_gains, **c} for c in candidates for _ in members]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = sweep(law, gains=gains,
                        disturbances=[d for _ in candidates for _, d, _ in members],
                        payloads=[p for _ in candidates for _, _, p in members],
                        progress=False, keep_trajectories=traj, last=last,
                        max_total_rhs_evals=None, **kw)
        ok = (res.status == "ok").reshape(m, len(members))
        pk = res.peak_abs_u.max(axis=1).reshape(m, len(members))
        c = _run_costs(res, objective, band).reshape(m, len(members))
        cost[:, idx] = np.where(ok, c, np.inf)
        peak[:, idx] = np.where(ok, pk, np.inf)
    return cost, peak


def _run_costs(res, objective, band):
    if callable(objective):
        out = np.full(len(res), np.inf)
        for i in range(len(res)):
            if res.status[i] == "ok":
                value = float(objective(res.result(i)))
                out[i] = value if math.isfinite(value) else np.inf
        return out
    total = np.zeros(len(res))
    for name, w in objective.items():
        total += w * _metric(res, name, band)
    return total


def _metric(res, name, band):
    """Metric `name` of every run of a sweep, the largest over the joints."""
    if name in ("max_abs_error_last", "rms_error", "peak_abs_u"):
        return getattr(res, name).max(axis=1)
    t = res.t
    if name == "integral_u2":
        return np.trapezoid(res.u ** 2, t, axis=2).sum(axis=1)
    qd = res.scenario(0).reference.sample(t)[0]
    nj = qd.shape[0]
    err = np.abs(res.x[:, :nj, :] - qd[None])
    if name == "settling_time":
        return settling_time(t, err, band).max(axis=1)
    return np.trapezoid(t * err, t, axis=2).max(axis=1)


def _population_task(task, candidates):
    """A Dask task: :func:`_population_costs` of a chunk of the population.

    `task` holds the law as a :class:`~manipctl.grid.config.GridConfig`
    does: a worker loads it once and checks its dependency fingerprint
    (:meth:`GridConfig.law_object`), so a law edited during the search
    stops it (:class:`~manipctl.grid.config.LawChanged`) instead of mixing
    two laws into one population.
    """
    from ..grid.run import numba_threads
    law_cfg, rest = task
    law = law_cfg.law_object()
    with numba_threads(1):  # one thread a task: workers do not oversubscribe
        return _population_costs(law, *rest, candidates)


def _law_config(law, n_joints, spec=None):
    """The law as a grid holds it: a spec that travels, and its fingerprint.

    A law file (`spec` ``FILE.py:NAME``) travels as its absolute path (a
    worker loads the file once and checks it), a registered law by name,
    any other as the object.
    """
    import os

    from ..grid.config import GridConfig
    from ..laws.fingerprint import law_fingerprint
    if isinstance(spec, str) and ".py:" in spec:
        path, _, name = spec.rpartition(":")
        spec = f"{os.path.abspath(path)}:{name}"
    else:
        spec = law
        try:
            if get_law(law.name) is law:
                spec = law.name
        except ValueError:
            pass
    fp = law_fingerprint(law)
    return GridConfig(law=spec, law_name=law.name, engine="fast",
                      links=n_joints, fixed={}, grid={}, source="tune",
                      law_hash=fp.digest,
                      law_parts=tuple(sorted(fp.parts.items())))


class _Pool:
    """Where a population is evaluated: here, or in chunks on Dask.

    Parameters
    ----------
    scheduler : str or None
        None: in this process, one batch; ``'synchronous'``: Dask's
        synchronous scheduler (in this process, task by task: for
        debugging); ``'threads'`` / ``'processes'``: a local
        ``dask.distributed`` cluster of `n_workers` threads / processes;
        else the address of a running Dask scheduler -- the clients of
        ``manipctl sweep`` (:mod:`manipctl.grid.run`).
    n_workers : int or None
        Workers of a local cluster (default one a core) and the chunks a
        population is split into (default: the cluster's workers; 1 for
        ``'synchronous'``).
    connect_timeout : float
        Seconds connecting to an address may take.
    """

    def __init__(self, scheduler, n_workers, connect_timeout):
        self.scheduler, self.n_workers = scheduler, n_workers
        self.connect_timeout = connect_timeout
        self.client, self.chunks = None, n_workers or 1
        self._task = self._future = None
        self._stack = None

    def __enter__(self):
        import contextlib
        self._stack = contextlib.ExitStack()
        if self.scheduler is not None:
            from ..grid.run import MissingExtra, require_extra
            try:  # the sweep's extra: dask, distributed (xarray unused here)
                require_extra()
            except MissingExtra as exc:
                raise ValueError(str(exc)) from None
        if self.scheduler not in (None, "synchronous"):
            from ..grid.run import dask_client, worker_count
            local = self.scheduler in ("threads", "processes")
            self.client = self._stack.enter_context(dask_client(
                None, None if local else self.scheduler, self.n_workers,
                self.scheduler == "processes", self.connect_timeout))
            self.chunks = self.n_workers or worker_count(self.client)
        return self

    def __exit__(self, *exc):
        self._stack.close()
        return False

    def costs(self, law_cfg, law, rest, candidates):
        """``(cost, peak)`` of `candidates` (see :func:`_population_costs`)."""
        if self.scheduler is None:
            return _population_costs(law, *rest, candidates)
        n = max(1, min(self.chunks, len(candidates)))
        parts = [list(p) for p in np.array_split(np.arange(len(candidates)), n)]
        chunks = [[candidates[i] for i in p] for p in parts if p]
        task = (law_cfg, rest)
        if self.client is None:
            import dask
            out = dask.compute(*[dask.delayed(_population_task, pure=False)(task, c)
                                 for c in chunks], scheduler="synchronous")
        else:
            if self._future is None:  # the problem goes to the workers once
                [self._future] = self.client.scatter([task], broadcast=False,
                                                     hash=False)
            futures = [self.client.submit(_population_task, self._future, c,
                                          pure=False) for c in chunks]
            try:
                out = self.client.gather(futures)
            finally:
                for f in futures:
                    f.cancel()
        return (np.concatenate([c for c, _ in out]),
                np.concatenate([p for _, p in out]))


class _Problem:
    """The scenarios grouped into batches, the law, the cost of gain sets."""

    def __init__(self, law, groups, labels, objective, aggregate, peak_u,
                 last, fixed_gains, band=0.01, pool=None):
        self.law, self.groups, self.labels = law, groups, labels
        self.objective, self.aggregate = objective, aggregate
        self.peak_u, self.last, self.fixed_gains = peak_u, last, fixed_gains
        self.band = band
        self.n_scen = len(labels)
        self.pool = pool or _Pool(None, None, None)
        self.law_cfg = self.spec = None
        self.simulated = []          # every gain set simulated, in order
        self.routh_rejected = 0
        self.diverged = 0            # gain sets with a diverged scenario
        self.over_limit = 0

    def routh_ok(self, gains):
        from .routh import routh_verdict
        if not self.law.has_linear_model:
            return True
        try:
            return routh_verdict(list(self.law.characteristic_polynomial(gains))) \
                == "stable"
        except ValueError:
            return False

    def scenario_costs(self, candidates):
        """Per candidate and scenario: (cost, peak ``|u|``); inf where a run failed."""
        if self.pool.scheduler is not None and self.law_cfg is None:
            nj = len(self.groups[0][1][0][1])
            self.law_cfg = _law_config(self.law, nj, self.spec)
        rest = (self.groups, self.n_scen, self.objective, self.last,
                self.band, self.fixed_gains)
        return self.pool.costs(self.law_cfg, self.law, rest, candidates)

    def aggregate_cost(self, cost):
        with np.errstate(invalid="ignore"):
            return cost.max(axis=1) if self.aggregate == "max" else cost.mean(axis=1)


def _scenario_label(s):
    """``'payload=0.5, disturbance=(1, 0.5)'`` for a scenario dict."""
    def text(v):
        if isinstance(v, (tuple, list, np.ndarray)):
            return "(" + ", ".join(f"{float(x):g}" for x in v) + ")"
        return f"{float(v):g}"
    return ", ".join(f"{k}={text(s[k])}" for k in _SCENARIO_KEYS if k in s) \
        or "default"


def _groups_api(scenarios, base, nj):
    """Scenario dicts -> ``[(sweep kwargs, [(index, d, payload)])]``.

    Scenarios that differ only in disturbance and payload share one sweep
    (the population times those scenarios: one batch).
    """
    groups = {}
    d0 = base.pop("disturbance", None)
    p0 = base.pop("payload", 0.0)
    for i, s in enumerate(scenarios):
        rest = {k: v for k, v in s.items() if k not in ("disturbance", "payload")}
        key = json.dumps({k: np.asarray(v, dtype=float).tolist()
                          for k, v in rest.items()}, sort_keys=True)
        members = groups.setdefault(key, ({**base, **rest}, []))[1]
        d = s.get("disturbance", d0)
        d = (0.0,) * nj if d is None else tuple(float(x) for x in np.ravel(d))
        members.append((i, d, float(s.get("payload", p0))))
    return list(groups.values())


def _validate_scenarios(scenarios):
    if scenarios is None:
        return [{}]
    if isinstance(scenarios, dict):
        raise TypeError("scenarios must be a list of dicts (one per scenario)")
    scenarios = list(scenarios)
    if not scenarios:
        raise ValueError("scenarios are empty: give at least one (or None for "
                         "the default scenario)")
    for s in scenarios:
        if not isinstance(s, dict):
            raise TypeError(f"a scenario must be a dict, got {type(s).__name__}")
        bad = sorted(set(s) - set(_SCENARIO_KEYS))
        if bad:
            raise ValueError(f"unknown scenario key {quote(bad[0])}; allowed: "
                             f"{', '.join(_SCENARIO_KEYS)}")
    return scenarios


def tune(law, bounds, *, objective="max_abs_error_last", aggregate="max",
         scenarios=None, peak_u=None, seed=None, maxiter=30, popsize=8,
         max_evaluations=5000, polish=True, polish_evaluations=200,
         scale="log", last=2.0, band=0.01, gains=None, progress=False,
         scheduler=None, n_workers=None, connect_timeout=None, _groups=None,
         _labels=None, _source=None, _law_cfg=None, **fixed):
    """Tune a law's gains against nonlinear simulations (see the module docstring).

    Parameters
    ----------
    law : str or ControlLaw
        Any law the fast engine compiles.
    bounds : dict
        Gain name -> ``(low, high)``: the gains tuned (the others keep their
        values: `gains`, else the law's defaults).
    objective : str, dict or callable
        A name of :data:`OBJECTIVES`, ``{name: weight}`` (a weighted sum) or
        ``f(SimulationResult) -> float`` (slower: each run is rebuilt).
    aggregate : {'max', 'mean'}
        Worst case or mean over the scenarios.
    scenarios : list of dict, optional
        Each with keys ``disturbance``, ``payload``, ``initial_state``,
        ``t_final`` (default one scenario: `fixed` alone).
    peak_u : float, optional
        Limit on ``max |u|`` (N m) in every scenario.
    seed : int, optional
        Seed of the search (the same seed gives the same gains).
    maxiter : int
        Generations of the global search.
    popsize : int
        Population per tuned gain (scipy's `popsize`).
    max_evaluations : int
        Gain sets simulated at most (each in every scenario), polish included.
    polish : bool
        Refine the best point with Nelder--Mead.
    polish_evaluations : int
        Gain sets the polish simulates at most.
    scale : {'log', 'linear'}
        Search in log10 of the gains (default; bounds must be positive) or
        in the gains.
    last : float
        Window (s) of ``max_abs_error_last``.
    band : float
        Half-width (rad) of the band of ``settling_time``: the time after
        which every joint's ``|q - q_d|`` stays within it
        (:func:`settling_time`).
    gains : dict, optional
        Values of the gains not tuned.
    progress : bool
        One line per batch on stderr (gain sets simulated, best cost).
    scheduler : str, optional
        Evaluate each population on Dask, split into chunks (one task
        each), as ``manipctl sweep`` runs a grid: ``'synchronous'`` (Dask's
        in-process scheduler, for debugging), ``'threads'`` or
        ``'processes'`` (a local cluster of `n_workers`), or the address
        of a running scheduler (``'tcp://host:port'``).  Every worker
        checks the law's dependency fingerprint.  The gains do not depend
        on it: each run is computed alone, so the same seed gives the same
        gains with and without Dask.  Default: one batch in this process.
    n_workers : int, optional
        Workers of a local cluster (default one a core) and chunks a
        population is split into (default the cluster's workers; 1 for
        ``'synchronous'``).
    connect_timeout : float, optional
        Seconds connecting to a scheduler address may take (default
        :data:`manipctl.grid.run.CONNECT_TIMEOUT`); never bounds the work.
    **fixed
        Arguments of :func:`~manipctl.simulate` common to every scenario
        (``t_final``, ``disturbance``, ``arm``, ``model``, ``reference``,
        ``rtol``, ...).

    Returns
    -------
    TuneResult

    Raises
    ------
    ValueError, TypeError
        For empty or inverted bounds, an unknown gain or objective, a zero
        budget, bad scenarios.
    """
    spec, law = law, get_law(law)
    if scale not in ("log", "linear"):
        raise ValueError(f"scale must be 'log' or 'linear', got {quote(scale)}")
    if aggregate not in ("max", "mean"):
        raise ValueError(f"aggregate must be 'max' or 'mean', got {quote(aggregate)}")
    box = _bounds(law, bounds, scale)
    obj = _objective(objective)
    maxiter = _positive_int("maxiter", maxiter)
    popsize = _positive_int("popsize", popsize, 1000)
    max_evaluations = _positive_int("max_evaluations", max_evaluations)
    polish_evaluations = _positive_int("polish_evaluations", polish_evaluations)
    if peak_u is not None:
        if isinstance(peak_u, bool) or not isinstance(peak_u, (int, float)) \
                or not math.isfinite(peak_u) or peak_u <= 0:
            raise ValueError(f"peak_u must be a positive number, got {quote(peak_u)}")
        peak_u = float(peak_u)
    band = _positive_number("band", band)
    pool = _pool(scheduler, n_workers, connect_timeout)
    fixed_gains = dict(gains or {})
    clash = sorted(set(fixed_gains) & set(box))
    if clash:
        raise ValueError(f"gain {clash[0]!r} is tuned (in bounds) and fixed: "
                         "give it in one place")
    start_gains = law.validate_gains(fixed_gains)
    if _groups is None:
        scen = _validate_scenarios(scenarios)
        from ..sim.scenario import make_scenario
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            nj = make_scenario(law, fixed_gains, **fixed).n_joints
        groups = _groups_api(scen, dict(fixed), nj)
        labels = [_scenario_label(s) for s in scen]
    else:
        groups, labels = _groups, _labels
    prob = _Problem(law, groups, labels, obj, aggregate, peak_u, last,
                    fixed_gains, band=band, pool=pool)
    prob.law_cfg, prob.spec = _law_cfg, spec
    with pool:
        return _search(prob, box, scale, start_gains, fixed_gains, seed,
                       maxiter, popsize, max_evaluations, polish,
                       polish_evaluations, progress, _source)


def _search(prob, box, scale, start_gains, fixed_gains, seed, maxiter,
            popsize, max_evaluations, polish, polish_evaluations, progress,
            source):
    """Differential evolution, then the polish, on `prob` (see :func:`tune`)."""
    from scipy.optimize import differential_evolution, minimize

    law, aggregate, peak_u = prob.law, prob.aggregate, prob.peak_u
    groups, labels, obj = prob.groups, prob.labels, prob.objective
    names = list(box)
    lo = np.array([box[n][0] for n in names])
    hi = np.array([box[n][1] for n in names])
    to_x = (np.log10 if scale == "log" else (lambda v: np.asarray(v, float)))
    xlo, xhi = to_x(lo), to_x(hi)

    def gains_of(x):
        v = 10.0 ** np.asarray(x) if scale == "log" else np.asarray(x)
        return {n: float(min(max(g, a), b)) for n, g, a, b in zip(names, v, lo, hi)}

    best = {"f": math.inf, "x": None}
    history = []
    budget = {"left": max_evaluations}

    def evaluate(X):
        """Search costs of the columns of X (one gain set a column)."""
        cands = [gains_of(X[:, k]) for k in range(X.shape[1])]
        f = np.full(len(cands), _REJECTED)
        ok = []
        for k, c in enumerate(cands):
            if prob.routh_ok({**start_gains, **c}):
                ok.append(k)
            else:
                prob.routh_rejected += 1
        if ok:
            if budget["left"] <= 0:
                raise _Stop
            ok = ok[:budget["left"]]
            budget["left"] -= len(ok)
            sims = [cands[k] for k in ok]
            try:
                cost, peak = prob.scenario_costs(sims)
            except (ValueError, TypeError) as exc:  # e.g. LawChanged
                raise _Abort(exc) from exc
            agg = prob.aggregate_cost(cost)
            for j, k in enumerate(ok):
                prob.simulated.append({**start_gains, **sims[j]})
                if not np.all(np.isfinite(cost[j])):
                    prob.diverged += 1
                    f[k] = _DIVERGED
                elif peak_u is not None and peak[j].max() > peak_u:
                    prob.over_limit += 1
                    f[k] = _OVER * (1.0 + (peak[j].max() - peak_u) / peak_u)
                else:
                    f[k] = agg[j]
                if f[k] < best["f"]:
                    best["f"], best["x"] = float(f[k]), X[:, k].copy()
        history.append((len(prob.simulated), best["f"]))
        if progress and X.shape[1] > 1:  # a generation (the polish is quiet)
            import sys
            shown = f"{best['f']:.4g}" if best["f"] < _OVER else "none feasible yet"
            print(f"tune {law.name}: {len(prob.simulated)} gain sets simulated, "
                  f"best {aggregate} cost {shown}", file=sys.stderr, flush=True)
        return f

    x0 = to_x(np.clip([start_gains[n] for n in names], lo, hi))
    t0 = time.perf_counter()
    stopped, message = "converged", ""
    try:
        with warnings.catch_warnings():
            # vectorized=True implies updating='deferred' (scipy says so)
            warnings.simplefilter("ignore", UserWarning)
            de = differential_evolution(
                evaluate, list(zip(xlo, xhi)), maxiter=maxiter, popsize=popsize,
                rng=np.random.default_rng(seed), polish=False, x0=x0,
                vectorized=True, updating="deferred", init="latinhypercube")
        message = str(de.message)
        if de.nit >= maxiter:
            stopped = "maxiter"
        if polish and best["x"] is not None and best["f"] < _OVER:
            left = {"n": polish_evaluations}

            def one(x):
                if left["n"] <= 0:
                    raise _Stop
                left["n"] -= 1
                return float(evaluate(np.asarray(x)[:, None])[0])
            try:
                minimize(one, best["x"], method="Nelder-Mead",
                         bounds=list(zip(xlo, xhi)),
                         options={"maxfev": polish_evaluations, "xatol": 1e-4,
                                  "fatol": 1e-9})
            except _Stop:
                if budget["left"] <= 0:
                    stopped = "budget"
                    message = f"max_evaluations = {max_evaluations} spent"
    except _Stop:
        stopped, message = "budget", f"max_evaluations = {max_evaluations} spent"
    except KeyboardInterrupt:
        stopped, message = "interrupted", "interrupted: the best gains so far"
    except _Abort as exc:
        raise exc.args[0] from None
    elapsed = time.perf_counter() - t0
    if stopped == "interrupted" and best["x"] is None:
        raise KeyboardInterrupt  # nothing to return yet: an ordinary Ctrl-C
    if best["x"] is None or best["f"] >= _OVER:
        raise ValueError(
            f"no gain set within the bounds met the constraints "
            f"({len(prob.simulated)} simulated: {prob.diverged} diverged, "
            f"{prob.over_limit} over peak_u, {prob.routh_rejected} rejected by "
            "Routh); widen the bounds or relax peak_u")
    tuned = {**start_gains, **fixed_gains, **gains_of(best["x"])}
    c0, p0 = prob.scenario_costs([{n: start_gains[n] for n in names}])
    c1, p1 = prob.scenario_costs([gains_of(best["x"])])
    return TuneResult(
        law=law, gains=tuned, start=dict(start_gains), bounds=box,
        objective=obj if not callable(obj) else getattr(obj, "__name__", "function"),
        aggregate=aggregate, peak_u=peak_u, scenarios=labels,
        before=c0[0].tolist(), after=c1[0].tolist(),
        peak_before=p0[0].tolist(), peak_after=p1[0].tolist(),
        history=history, evaluated=[dict(g) for g in prob.simulated],
        routh_rejected=prob.routh_rejected, diverged=prob.diverged,
        over_limit=prob.over_limit, seed=seed, stopped=stopped, message=message,
        elapsed=elapsed, source=source, band=prob.band,
        runs=_scenario_runs(groups, len(labels)))


def _scenario_runs(groups, n):
    """simulate() keywords of each scenario (for the response figure)."""
    runs = [None] * n
    for kw, members in groups:
        for i, d, p in members:
            runs[i] = dict(kw, disturbance=d, payload=p)
    return runs


class TuneResult:
    """The outcome of :func:`tune`.

    Parameters
    ----------
    **kw
        The attributes below, by name (:func:`tune` and :func:`load_tune`
        build it).

    Attributes
    ----------
    law : ControlLaw
    gains : dict
        The tuned gains (every gain of the law).
    start : dict
        The gains the search started from (the law's defaults).
    bounds : dict
    objective, aggregate, peak_u, seed, band
        The problem as posed.
    scenarios : list of str
        Each scenario, as text.
    before, after : list of float
        The cost of each scenario at the start and at the tuned gains
        (``inf``: the run diverged or failed).
    peak_before, peak_after : list of float
        Peak ``|u|`` of each scenario.
    history : list of (int, float)
        After each batch: gain sets simulated so far, best search cost.
    evaluated : list of dict
        Every gain set simulated (each passed the Routh test first).
    routh_rejected, diverged, over_limit : int
        Gain sets rejected by Routh (never simulated), with a diverged
        scenario, over the torque limit.
    stopped : str
        ``'converged'``, ``'maxiter'``, ``'budget'`` or ``'interrupted'``.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)

    @property
    def worst_before(self):
        """Aggregate cost at the start (float)."""
        return _agg(self.before, self.aggregate)

    @property
    def worst_after(self):
        """Aggregate cost at the tuned gains (float)."""
        return _agg(self.after, self.aggregate)

    def __repr__(self):
        g = ", ".join(f"{k}={v:.4g}" for k, v in self.gains.items())
        return (f"<TuneResult {self.law.name}: {g}; {self.aggregate} cost "
                f"{self.worst_before:.3g} -> {self.worst_after:.3g}; "
                f"{len(self.evaluated)} simulated, {self.routh_rejected} "
                f"rejected by Routh ({self.stopped})>")

    def table(self):
        """Cost and peak ``|u|`` per scenario, before and after, as text.

        Returns
        -------
        str
        """
        w = max(len(s) for s in self.scenarios + ["scenario"])
        rows = [f"tuned {self.law.name}: "
                + ", ".join(f"{k}={v:.6g}" for k, v in self.gains.items()),
                f"{'scenario':{w}s}  {'cost before':>12s}  {'cost after':>12s}"
                f"  {'peak|u| before':>14s}  {'peak|u| after':>13s}"]
        for s, a, b, pa, pb in zip(self.scenarios, self.before, self.after,
                                   self.peak_before, self.peak_after):
            rows.append(f"{s:{w}s}  {a:12.4g}  {b:12.4g}  {pa:14.4g}  {pb:13.4g}")
        rows.append(f"{self.aggregate + ' over scenarios':{w}s}  "
                    f"{self.worst_before:12.4g}  {self.worst_after:12.4g}")
        rows.append(f"{len(self.evaluated)} gain sets simulated, "
                    f"{self.routh_rejected} rejected by Routh (not simulated), "
                    f"{self.diverged} diverged, {self.over_limit} over peak_u; "
                    f"stopped: {self.stopped}")
        return "\n".join(rows)

    def to_dict(self):
        """Plain data (JSON-ready: ``inf`` as None).

        Returns
        -------
        dict
        """
        def num(x):
            return float(x) if math.isfinite(x) else None
        return {"law": self.law.name, "gains": self.gains,
                "start": self.start, "bounds": {k: list(v) for k, v in self.bounds.items()},
                "objective": self.objective, "aggregate": self.aggregate,
                "peak_u": self.peak_u, "scenarios": self.scenarios,
                "before": [num(x) for x in self.before],
                "after": [num(x) for x in self.after],
                "peak_before": [num(x) for x in self.peak_before],
                "peak_after": [num(x) for x in self.peak_after],
                "history": [[n, num(f)] for n, f in self.history],
                "evaluated": self.evaluated, "routh_rejected": self.routh_rejected,
                "diverged": self.diverged, "over_limit": self.over_limit,
                "band": getattr(self, "band", None),
                "seed": self.seed, "stopped": self.stopped,
                "message": self.message, "elapsed": self.elapsed}

    def save(self, path, command=None):
        """Write the result as JSON with provenance (atomically).

        Parameters
        ----------
        path : str or os.PathLike
        command : list of str, optional
            The command line recorded in the provenance.

        Returns
        -------
        str
            The path written.
        """
        from .._io import write_text
        from ..laws.fingerprint import law_record
        from ..provenance import provenance
        prov = provenance(command)
        prov["law"] = law_record(self.law)
        data = {"tune": self.to_dict(), "provenance": prov}
        return write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")

    def to_toml(self):
        """A file ``simulate --config`` reads: the law and ``[fixed.gains]``.

        Returns
        -------
        str
        """
        lines = [f"# gains tuned by manipctl tune ({self.aggregate} over "
                 f"{len(self.scenarios)} scenario(s))",
                 f"law = {json.dumps(self.law.name)}", "", "[fixed.gains]"]
        lines += [f"{k} = {float(v)!r}" for k, v in self.gains.items()]
        return "\n".join(lines) + "\n"

    def plot(self, responses=False):
        """Search history and per-scenario cost before and after.

        Parameters
        ----------
        responses : bool
            Add the error responses ``max_j |q_j - q_dj|`` of the start and
            the tuned gains in the scenario worst after tuning (simulated
            again on the fast engine; not for a result read by
            :func:`load_tune`, which keeps no scenario objects).

        Returns
        -------
        matplotlib.figure.Figure

        Raises
        ------
        ValueError
            For `responses` on a loaded result.
        """
        import matplotlib.pyplot as plt
        runs = getattr(self, "runs", None)
        if responses and not runs:
            raise ValueError("responses need the scenarios, which a saved "
                             "result does not keep: plot(responses=False)")
        ncol = 3 if responses else 2
        fig, axes = plt.subplots(1, ncol, figsize=(4.5 * ncol, 3.6),
                                 layout="constrained")
        a, b = axes[0], axes[1]
        hist = [(n, f) for n, f in self.history if f < _OVER]
        if hist:
            n, f = zip(*hist)
            a.step(n, f, where="post")
            a.set_yscale("log")
        a.set_xlabel("gain sets simulated")
        a.set_ylabel(f"best {self.aggregate} cost")
        a.set_title("search history")
        x = np.arange(len(self.scenarios))
        def fin(v):
            return [y if math.isfinite(y) else np.nan for y in v]
        b.bar(x - 0.2, fin(self.before), 0.4, label="start")
        b.bar(x + 0.2, fin(self.after), 0.4, label="tuned")
        b.set_xticks(x, self.scenarios, rotation=20, fontsize=7)
        b.set_yscale("log")
        b.set_title("cost per scenario")
        b.legend()
        if responses:
            from ..sim.engine import simulate
            k = int(np.nanargmax(fin(self.after)))
            for label, gains in (("start", self.start), ("tuned", self.gains)):
                res = simulate(self.law, gains, engine="fast", **runs[k])
                axes[2].semilogy(res.t, np.max(np.abs(res.error), axis=0),
                                 label=label)
            axes[2].set_xlabel("t (s)")
            axes[2].set_ylabel("max_j |e_j| (rad)")
            axes[2].set_title(f"worst scenario: {self.scenarios[k]}", fontsize=8)
            axes[2].legend()
        return fig


def _agg(values, how):
    v = np.asarray(values, dtype=float)
    return float(v.max() if how == "max" else v.mean())


def load_tune(path):
    """Read a :class:`TuneResult` written by :meth:`TuneResult.save`.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    TuneResult
        With ``provenance`` as recorded.

    Raises
    ------
    ValueError
        For a file that is not a saved tuning result.

    Warns
    -----
    ManipctlDeprecationWarning
        For a file saved with the old key ``controller`` (now ``law``).
    """
    with open(path, encoding="utf-8") as fh:
        try:
            data = json.load(fh)
        except json.JSONDecodeError:
            raise ValueError(f"{path}: not a saved tuning result (not JSON)") from None
    if not isinstance(data, dict) or "tune" not in data:
        raise ValueError(f"{path}: not a saved tuning result (no 'tune' key)")
    d = dict(data["tune"])
    if "law" not in d and "controller" in d:
        # a file saved before the key was renamed (issue 23): read for one
        # release, with the package's warning for an old spelling
        deprecated(f"{path}: the key 'controller'", "'law'")
        d["law"] = d.pop("controller")
    inf = (lambda v: [math.inf if x is None else x for x in v])  # noqa: E731
    law = get_law(d.pop("law"))
    return TuneResult(
        law=law, gains=d["gains"], start=d["start"],
        bounds={k: tuple(v) for k, v in d["bounds"].items()},
        objective=d["objective"], aggregate=d["aggregate"], peak_u=d["peak_u"],
        scenarios=d["scenarios"], before=inf(d["before"]), after=inf(d["after"]),
        peak_before=inf(d["peak_before"]), peak_after=inf(d["peak_after"]),
        history=[(n, math.inf if f is None else f) for n, f in d["history"]],
        evaluated=d["evaluated"], routh_rejected=d["routh_rejected"],
        diverged=d["diverged"], over_limit=d["over_limit"], seed=d["seed"],
        stopped=d["stopped"], message=d["message"], elapsed=d["elapsed"],
        band=d.get("band"), source=None, provenance=data.get("provenance"))


def parse_tune(data, *, source="tune"):
    """Validate a tuning file: the sweep's schema plus ``[tune]``.

    Parameters
    ----------
    data : dict or str
        The parsed TOML document, or its text.
    source : str
        Name in messages.

    Returns
    -------
    config : GridConfig
        The scenarios (its ``[grid]``: scenario keys only).
    options : dict
        The ``[tune]`` table as :func:`tune` arguments.

    Raises
    ------
    ValueError, TypeError
        One line naming `source` and the key.
    """
    from ..grid.config import SCENARIO_KEYS, parse_config
    if isinstance(data, str):
        from .. import _toml as tomllib
        try:
            data = tomllib.loads(data)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{source}: not valid TOML: "
                             f"{' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        raise TypeError(f"{source}: a tuning file must be a table")
    data = dict(data)
    table = data.pop("tune", None)
    if not isinstance(table, dict):
        raise ValueError(f"{source}: tune: missing: a [tune] table with at least "
                         "gains = {name = [low, high], ...}")
    bad = sorted(set(table) - set(TUNE_KEYS))
    if bad:
        raise ValueError(f"{source}: tune.{bad[0]}: unknown key; allowed: "
                         f"{', '.join(TUNE_KEYS)}")
    if "gains" not in table:
        raise ValueError(f"{source}: tune.gains: missing: the bounds, e.g. "
                         "gains = {kp = [1.0, 100.0]}")
    cfg = parse_config(data, source=source)
    law = cfg.law_object()
    tuned = set(table["gains"]) if isinstance(table["gains"], dict) else set()
    for key in cfg.grid:
        if key not in SCENARIO_KEYS:
            raise ValueError(f"{source}: grid.{key}: a tuning grid holds the "
                             f"scenarios ({', '.join(SCENARIO_KEYS)}), not gains")
    for key in cfg.fixed.get("gains", {}):
        if key in tuned:
            raise ValueError(f"{source}: fixed.gains.{key}: is tuned "
                             "(tune.gains): give it in one place")
    opts = {"bounds": table["gains"]}
    for key in TUNE_KEYS[1:]:
        if key in table:
            opts[key] = table[key]
    try:
        _bounds(law, opts["bounds"], opts.get("scale", "log"))
        _objective(opts.get("objective", "max_abs_error_last"))
        for key in ("maxiter", "popsize", "max_evaluations", "polish_evaluations"):
            if key in opts:
                _positive_int(key, opts[key])
        if "seed" in opts and (isinstance(opts["seed"], bool)
                               or not isinstance(opts["seed"], int)
                               or opts["seed"] < 0):
            raise ValueError(f"seed must be a whole number >= 0, got {quote(opts['seed'])}")
        if "band" in opts:
            _positive_number("band", opts["band"])
        if "polish" in opts and not isinstance(opts["polish"], bool):
            raise TypeError(f"polish must be true or false, got {quote(opts['polish'])}")
    except (ValueError, TypeError) as exc:
        raise type(exc)(f"{source}: tune: {exc}") from None
    return cfg, opts


def tune_config(data, *, source="tune", **overrides):
    """Run :func:`tune` as a tuning file describes it.

    Parameters
    ----------
    data : dict, str or os.PathLike
        The document (parsed TOML) or the path of the file.
    source : str
        Name in messages (a file's name by default).
    **overrides
        Arguments of :func:`tune` replacing the file's.

    Returns
    -------
    TuneResult
    """
    import itertools
    import os
    if isinstance(data, (str, os.PathLike)):
        from .._toml import read_file
        source = os.path.basename(os.fspath(data))
        data = read_file(data, source)
    cfg, opts = parse_tune(data, source=source)
    opts.update(overrides)
    keys = list(cfg.grid)
    groups, labels = {}, []
    nj = cfg.links
    for index, combo in enumerate(itertools.product(*cfg.grid.values())):
        values = dict(zip(keys, combo))
        labels.append(_scenario_label(values))
        rest = {k: v for k, v in values.items() if k not in ("disturbance", "payload")}
        key = json.dumps(rest, sort_keys=True)
        if key not in groups:
            kw = cfg.scenario_kwargs(rest)
            kw.pop("controller")
            fixed_gains = kw.pop("gains")
            d0 = kw.pop("disturbance", None)
            p0 = kw.pop("payload", 0.0)
            groups[key] = (kw, [], d0, p0, fixed_gains)
        kw, members, d0, p0, fixed_gains = groups[key]
        d = values.get("disturbance", d0)
        members.append((index, tuple(d) if d is not None else (0.0,) * nj,
                        float(values.get("payload", p0))))
    fixed_gains = next(iter(groups.values()))[4]
    return tune(cfg.law_object(), opts.pop("bounds"), gains=fixed_gains,
                _groups=[(kw, m) for kw, m, *_ in groups.values()],
                _labels=labels, _source=source, _law_cfg=cfg, last=cfg.last,
                **opts)

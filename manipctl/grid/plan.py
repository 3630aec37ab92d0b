"""The members of a grid, the engine that runs them, and chunks sized to memory.

Members are numbered in C order over the grid's shape (the last key varies
fastest), so a member's number, its grid index and its place in the
Dataset are one and the same whatever the chunking.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import warnings

import numpy as np

from .._validate import quote

__all__ = ["Plan", "make_plan", "member_bytes", "MAX_CHUNK"]

#: Most members in one chunk (more gives no speed, only coarser resumes).
MAX_CHUNK = 2000


@dataclasses.dataclass
class Plan:
    """What a sweep will run: the members, their engine, the chunks.

    Attributes
    ----------
    config : GridConfig
        The validated grid.
    engine : {'fast', 'block'}
        The engine of every member (the arm, model and reference are the
        same for every member, so is the engine).
    engine_reason : str
        Why this engine runs the grid (one line).
    chunks : list of ndarray of int
        Member numbers of each chunk still to run.
    chunk_size : int
        Members a chunk.
    warnings : list of str
        What the law said about the members (counted), shown once.
    """

    config: object
    engine: str
    engine_reason: str
    chunks: list
    chunk_size: int
    warnings: list = dataclasses.field(default_factory=list)

    @property
    def size(self):
        """Number of members of the grid (int)."""
        return self.config.size

    def rechunk(self, done=(), chunk_size=None, n_workers=1):
        """Cut the members still to run into chunks, in member order.

        Parameters
        ----------
        done : iterable of int
            Members already finished, left out.
        chunk_size : int, optional
            Members a chunk (default the grid's ``run.chunk_size``, else
            sized to ``run.memory_mb`` and to give every worker about four
            chunks, at most :data:`MAX_CHUNK`).
        n_workers : int
            Workers that will run the chunks.

        Returns
        -------
        Plan
            This plan, its :attr:`chunks` replaced.
        """
        return _rechunk(self, done, chunk_size, n_workers)

    def index(self, member):
        """Grid index (one entry per key) of member number `member`.

        Parameters
        ----------
        member : int
            Member number.

        Returns
        -------
        tuple of int
        """
        return tuple(int(i) for i in np.unravel_index(member,
                                                      self.config.shape))


def member_bytes(config):
    """Memory one member needs on a worker while it runs (bytes, int).

    The engines keep the trajectory on the output grid (arm and controller
    states and torques, one column an output time plus the event column),
    about three copies of it between the kernel, the result and the
    metrics.

    Parameters
    ----------
    config : GridConfig

    Returns
    -------
    int
    """
    n = config.links
    nx = 2 * n + config.law_object().n_states(n)
    tfs = config.grid.get("t_final", (config.fixed.get("t_final", 10.0),))
    rate = config.fixed.get("output_rate", 100.0)
    nt = math.ceil(max(tfs) * rate) + 2
    return 3 * nt * (nx + n) * 8 + 4096


def _choose_engine(config, scenario):
    """``('fast' | 'block', reason)`` for the grid's engine setting.

    ``auto`` is :func:`manipctl.sim.engine.choose_engine`'s rule (the one of
    ``simulate(engine='auto')``) for the grid's members as one batch sweep;
    when it picks the fast engine, or ``fast`` is asked for, the law is
    compiled here, on the first member, so that a law numba refuses is known
    before any worker starts.
    """
    if config.engine == "block":
        return "block", "engine = block"
    from ..sim import fast
    from ..sim.engine import choose_engine
    if config.engine == "auto":
        chosen, why = choose_engine(scenario, runs=config.size, sweep=True)
        if chosen == "block":
            return "block", why
        reason = None
    else:
        why = "engine = fast"
        reason = fast.unsupported(scenario, sweep=True)
    if reason is None:
        try:
            fast.compile_law(scenario)
        except ValueError as exc:
            reason = " ".join(str(exc).split())
        except Exception as exc:  # noqa: BLE001 -- the law's own error
            # the probe runs the law at the first member's initial state: if
            # the law raises there, that member fails on any engine, and
            # whether numba could compile the law is unknown, so the grid
            # runs on the block engine, where each member's failure is
            # recorded and the others run
            reason = (f"the law raised {type(exc).__name__} at the first "
                      f"member's initial state: {quote(str(exc))}")
    if reason is None:
        return "fast", why
    if config.engine == "fast":
        raise ValueError(f"{config.source}: engine = fast: {reason}")
    return "block", reason


#: Gain sets from which checking them shows a progress bar (about a second).
PROGRESS_FROM = 5000


def make_plan(config, *, done=(), chunk_size=None, n_workers=1,
              progress=False):
    """Validate every member's settings, pick the engine, cut the chunks.

    Parameters
    ----------
    config : GridConfig
        The validated grid.
    done : iterable of int
        Members already finished (on disk), left out of the chunks.
    chunk_size : int, optional
        Members a chunk (default the grid's ``run.chunk_size``, else sized
        to ``run.memory_mb`` and to give every worker several chunks).
    n_workers : int
        Workers that will run the chunks (for the default chunk size).
    progress : bool
        Show a progress bar on stderr while checking more than
        :data:`PROGRESS_FROM` gain sets.

    Returns
    -------
    Plan

    Raises
    ------
    ValueError, TypeError
        One line, for a gain set the law refuses or a grid value the
        scenario refuses (naming the key and the value).
    """
    from ..sim.scenario import make_scenario
    cfg = config
    from .config import GRID_EFFECT_KEYS, SCENARIO_KEYS
    gain_names = cfg.law_object().gain_names
    gain_keys = [k for k in cfg.grid if k in gain_names
                 or k not in SCENARIO_KEYS + GRID_EFFECT_KEYS + ("arm",)]
    base_values = {k: v[0] for k, v in cfg.grid.items()}
    messages = {}

    def scenario(values, what):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                sc = make_scenario(**cfg.scenario_kwargs(values))
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"{cfg.source}: {what}: "
                                f"{' '.join(str(exc).split())}") from None
        for w in caught:
            text = " ".join(str(w.message).split())
            messages.setdefault(text, set()).add(what)
        return sc

    base = scenario(base_values, "the first member")
    # every gain set (the law's own rules, sampled laws with states, ...):
    # make_scenario is the one validator, as for simulate
    n_sets = math.prod(len(cfg.grid[k]) for k in gain_keys)
    bar = None
    if progress and n_sets > PROGRESS_FROM:
        import sys

        from tqdm.auto import tqdm
        bar = tqdm(total=n_sets, desc="checking the gain sets", unit="set",
                   file=sys.stderr, leave=False, mininterval=0.5)
    try:
        for combo in itertools.product(*(cfg.grid[k] for k in gain_keys)):
            values = dict(base_values, **dict(zip(gain_keys, combo)))
            scenario(values, ", ".join(f"{k} = {v:g}"
                                       for k, v in zip(gain_keys, combo)))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    # every other value, each with the first of the rest
    for key in cfg.grid:
        if key in gain_keys:
            continue
        for v in cfg.grid[key][1:]:
            scenario(dict(base_values, **{key: v}), f"grid.{key} = "
                     f"{list(v) if isinstance(v, tuple) else v}")
    engine, reason = _choose_engine(cfg, base)
    for v in cfg.grid.get("arm", ())[1:]:
        # each arm of the grid can decide the engine (a spatial arm the
        # fast engine cannot run sends the grid to the block engine)
        if engine == "fast":
            engine, reason = _choose_engine(
                cfg, scenario(dict(base_values, arm=v), f"grid.arm = {v}"))

    if chunk_size is not None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) \
                or chunk_size <= 0:
            raise ValueError(
                f"chunk_size must be a positive integer, got "
                f"{quote(chunk_size)}")
    notes = [f"{text} ({', '.join(sorted(whats)[:3])}"
             f"{', ...' if len(whats) > 3 else ''})"
             for text, whats in messages.items()]
    plan = Plan(config=cfg, engine=engine, engine_reason=reason,
                chunks=[], chunk_size=1, warnings=notes)
    plan.rechunk(done=done, chunk_size=chunk_size, n_workers=n_workers)
    return plan


def _rechunk(plan, done=(), chunk_size=None, n_workers=1):
    """Cut the members not in `done` into chunks (see :meth:`Plan.rechunk`)."""
    cfg = plan.config
    if chunk_size is None:
        chunk_size = cfg.chunk_size
    done = np.asarray(sorted(done), dtype=np.int64)
    is_done = np.zeros(cfg.size, bool)
    is_done[done] = True
    pending = np.flatnonzero(~is_done)
    if chunk_size is None:
        by_memory = max(1, int(cfg.memory_mb * 2**20 // member_bytes(cfg)))
        # a few chunks a worker: balance, and a resume loses little
        by_balance = max(1, math.ceil(pending.size / (4 * max(1, n_workers))))
        chunk_size = max(1, min(by_memory, by_balance, MAX_CHUNK))
    plan.chunk_size = chunk_size
    plan.chunks = [pending[k:k + chunk_size]
                   for k in range(0, pending.size, chunk_size)]
    return plan

"""Shared fixtures: a seeded RNG and general (never q = 0) configurations."""

import os

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import manipctl as mc  # noqa: E402


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture
def nominal():
    return mc.ArmParams()


def general_states(n, seed=7):
    """`n` random arm states (q, dq) away from the special point q = 0."""
    r = np.random.default_rng(seed)
    q = r.uniform(-np.pi, np.pi, size=(n, 2))
    dq = r.uniform(-3.0, 3.0, size=(n, 2))
    return list(zip(q, dq))


IN_CI = os.environ.get("CI", "").lower() == "true"


# ---------------------------------------------------------------------------
# The course notebooks, executed once per run
# ---------------------------------------------------------------------------

def _nbstore():
    """docs/_ext/nbstore.py, the one executor of the lessons (docs build too)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "docs" / "_ext" / "nbstore.py"
    spec = importlib.util.spec_from_file_location("_manipctl_nbstore", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def nbstore():
    return _nbstore()


@pytest.fixture(scope="session")
def executed_notebooks(nbstore):
    """``{lesson path: (executed .ipynb or None, error text)}``, one run each.

    The store is the docs build's (``docs/_build/executed`` or
    ``$MANIPCTL_NB_STORE``): a lesson already executed with the same text,
    package code and library versions is not executed again, so the notebook
    tests and the docs build share one execution per run.
    """
    jobs = int(os.environ.get("MANIPCTL_NB_JOBS", "2"))
    return nbstore.execute_all(nbstore.lessons(), jobs=jobs)


# ---------------------------------------------------------------------------
# Parallel runs (pytest-xdist, `make test`): whole files to one worker
# ---------------------------------------------------------------------------

#: Files whose tests share the executed lessons (the nbstore): one worker runs
#: them all, so the other never waits for a lesson being executed.
LESSON_FILES = ("test_docs.py", "test_notebooks.py", "test_course_graded_b.py")


def pytest_collection_modifyitems(config, items):
    """Group the tests by file for ``--dist loadgroup``, the longest first.

    A file's module fixtures (a ``reproduce`` run, a docs build) run once,
    in one worker.  With ``--no-loadscope-reorder`` the workers take the
    groups in this order: the lessons first (the longest chain: ten lessons,
    then the site), then the files with the most slow tests, so that the
    workers finish together instead of one waiting on a late long file.
    """
    # xdist's workers (who collect) see dist = "no" and loadgroup = True
    if not (getattr(config.option, "loadgroup", False)
            or getattr(config.option, "dist", "no") == "loadgroup"):
        return
    groups = {}
    for item in items:
        name = item.path.name
        groups.setdefault("lessons" if name in LESSON_FILES else name, []).append(item)

    def weight(entry):
        name, members = entry
        slow = sum(m.get_closest_marker("slow") is not None for m in members)
        return (name != "lessons", -slow)

    ordered = []
    for name, members in sorted(groups.items(), key=weight):   # stable
        for item in members:
            item.add_marker(pytest.mark.xdist_group(name))
        ordered.extend(members)
    items[:] = ordered


# ---------------------------------------------------------------------------
# Private cache folders that hold the compiled integrator (loop) already
# ---------------------------------------------------------------------------

#: What a seed's process runs: a single fast run of a paper law on the arm
#: ``sys.argv[1]`` ('' is the 2-link arm): the loop's ``_probe`` and
#: ``_run``, what ``make setup``'s warm-up compiles.  The sweep kernels are
#: not asked for: no seeded test needs them, and each worker would compile
#: them.
_SEED_RUN = (
    "import sys, warnings\n"
    "warnings.simplefilter('ignore')\n"
    "import manipctl as mc\n"
    "arm = mc.arm(sys.argv[1]) if sys.argv[1] else None\n"
    "mc.simulate('lyapunov', engine='fast', t_final=0.01, arm=arm)\n"
)


def _seed_run(arm, cache=None):
    """Run :data:`_SEED_RUN` in a child, with ``MANIPCTL_CACHE_DIR=cache``."""
    import subprocess
    import sys

    env = dict(os.environ)
    if cache is not None:
        env["MANIPCTL_CACHE_DIR"] = cache
    out = subprocess.run([sys.executable, "-c", _SEED_RUN, arm or ""],
                         env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def _loop_files(fast_folder, stem, skip=()):
    """The loop module `stem`'s file and numba's files of it in `fast_folder`.

    ``(path, path relative to fast_folder)``; numba's files of a function
    whose name starts with one of `skip` are left out.
    """
    import glob

    out = [os.path.join(fast_folder, stem + ".py")]
    for path in glob.glob(os.path.join(fast_folder, "__pycache__",
                                       glob.escape(stem) + ".*")):
        function = os.path.basename(path)[len(stem) + 1:].split("-")[0]
        if not function.startswith(tuple(skip)):
            out.append(path)
    return [(p, os.path.relpath(p, fast_folder)) for p in out]


def _copy_loop(source, cache, stem, skip=()):
    """Copy the loop `stem` from ``<source>/fast`` into ``<cache>/fast``.

    shutil.copy2 keeps the files' modes (this user's, nobody else may
    write: what the cache rules of :mod:`manipctl._cachedir` ask) and the
    module's modification time, which numba's index is stamped with: a
    copy with another time would be a stale index, compiled afresh.
    """
    import shutil

    for folder in (cache, os.path.join(cache, "fast"),
                   os.path.join(cache, "fast", "__pycache__")):
        os.makedirs(folder, mode=0o700, exist_ok=True)
        os.chmod(folder, 0o700)
    for path, rel in _loop_files(os.path.join(source, "fast"), stem, skip):
        if os.path.exists(path):
            shutil.copy2(path, os.path.join(cache, "fast", rel))


@pytest.fixture(scope="session")
def compiled_loops(tmp_path_factory):
    """``get(arm)``: ``(folder, stem)``, a cache folder with the loop of `arm`.

    (None without numba: nothing is compiled.)

    Many tests use an empty private cache (``MANIPCTL_CACHE_DIR``) to see a
    *law's* module compiled and cached; the integrator (the loop, law
    independent, :func:`manipctl.sim.fast._codegen.loop`) compiled again in
    each of them took a minute of CPU each.  The folder of this session
    holds the loop of `arm`'s kinds (None: the 2-link arm) compiled once:
    the user's cache (warm after ``make setup``'s warm-up) is warmed by a
    child process if its loop has no compiled code on disk, the loop's
    files are copied from it, then a child runs the loop's entry points
    from the copy, compiling what it lacked (an index another worker
    rewrote meanwhile).  So a seed depends on no other test, nor on what
    the user's cache held.
    """
    import manipctl as mc
    from manipctl.sim import fast
    from manipctl.sim.fast import _codegen
    from manipctl.sim.fast._numba_compat import cached_on_disk

    seeds = {}

    def get(arm=None):
        if not fast.HAVE_NUMBA:
            return None          # nothing is compiled: nothing to seed
        if arm in seeds:
            return seeds[arm]
        sc = mc.make_scenario("lyapunov", t_final=0.01,
                              arm=mc.arm(arm) if arm else None)
        user = _codegen.loop(fast.arm_kinds(sc))   # loaded, not compiled
        stem = user.__name__
        seed = str(tmp_path_factory.mktemp("loop-seed") / "cache")
        if user.__dict__.get("_CACHE"):
            if not all(cached_on_disk(getattr(user, name))
                       for name in ("_probe", "_run")):
                _seed_run(arm)   # a cold user cache: warm for all tests
            _copy_loop(os.path.dirname(os.path.dirname(user.__file__)),
                       seed, stem)
        _seed_run(arm, seed)
        assert os.path.exists(os.path.join(seed, "fast", stem + ".py")), \
            f"the seed's process did not use the loop {stem}"
        seeds[arm] = seed, stem
        return seeds[arm]

    return get


@pytest.fixture
def seed_loop(compiled_loops):
    """``seed_loop(cache, skip=(), arm=None)``: put a compiled loop in `cache`.

    `cache` is a folder for ``MANIPCTL_CACHE_DIR`` (created, mode 0700, if
    missing); the loop is that of `arm`'s kinds (a name of
    :func:`manipctl.arm`; None: the 2-link arm).  numba's files of the
    loop's functions whose names start with one of `skip` (e.g.
    ``("_sweep",)``) are not copied, so those compile in the test.  For
    tests about a law's module in an empty cache, not about the loop's own
    compile or files.  Without numba the folder is left empty.
    """
    def put(cache, skip=(), arm=None):
        seed = compiled_loops(arm)
        if seed is not None:
            _copy_loop(seed[0], str(cache), seed[1], skip)
        return cache

    return put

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
# A private cache folder that holds the compiled 2-link integrator already
# ---------------------------------------------------------------------------

#: What the seed's process runs: a single fast run (``_probe``, ``_run``)
#: and a sweep (``_sweep_kernel``) of a paper law on the 2-link arm.
_SEED_RUN = (
    "import warnings\n"
    "warnings.simplefilter('ignore')\n"
    "import manipctl as mc\n"
    "from manipctl.sim import batch\n"
    "mc.simulate('lyapunov', engine='fast', t_final=0.01)\n"
    "batch.sweep('lyapunov', {'kd': [10.0, 20.0]}, t_final=0.01, progress=False)\n"
)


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
def compiled_loop(tmp_path_factory):
    """``(folder, stem)``: a cache folder of this session with the 2-link loop.

    Many tests use an empty private cache (``MANIPCTL_CACHE_DIR``) to see a
    *law's* module compiled and cached; the integrator (the loop, law
    independent, :func:`manipctl.sim.fast._codegen.loop`) compiled again in
    each of them took a minute of CPU each.  This folder holds the loop
    compiled once: its files are copied from the user's cache (warm after
    ``make setup``'s warm-up) when there, then a child process runs the
    loop's entry points from this folder, compiling only what the copy
    lacked (all of it if the user's cache is cold).  So the seed depends
    on no other test, nor on what the user's cache holds.
    """
    import subprocess
    import sys

    from manipctl.sim import fast
    from manipctl.sim.fast import _codegen

    if not fast.HAVE_NUMBA:
        pytest.skip("numba is not installed")
    user = _codegen.loop()           # only loaded (numba compiles lazily)
    stem = user.__name__
    seed = str(tmp_path_factory.mktemp("loop-seed") / "cache")
    if user.__dict__.get("_CACHE"):
        _copy_loop(os.path.dirname(os.path.dirname(user.__file__)), seed,
                   stem)
    env = dict(os.environ, MANIPCTL_CACHE_DIR=seed)
    out = subprocess.run([sys.executable, "-c", _SEED_RUN], env=env,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert os.path.exists(os.path.join(seed, "fast", stem + ".py")), \
        f"the seed's process did not use the loop {stem}"
    return seed, stem


@pytest.fixture
def seed_loop(compiled_loop):
    """``seed_loop(cache, skip=())``: put the compiled 2-link loop in `cache`.

    `cache` is a folder for ``MANIPCTL_CACHE_DIR`` (created, mode 0700, if
    missing); numba's files of the loop's functions whose names start with
    one of `skip` (e.g. ``("_sweep",)``) are not copied, so those compile
    in the test.  For tests about a law's module in an empty cache, not
    about the loop's own compile or files.
    """
    seed, stem = compiled_loop

    def put(cache, skip=()):
        _copy_loop(seed, str(cache), stem, skip)
        return cache

    return put

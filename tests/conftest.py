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

"""Every course notebook runs top to bottom and checks its own results.

The notebooks are MyST Markdown text files (``notebooks/NN-*.md``); jupytext
reads each into a notebook, nbclient executes it in a fresh kernel with a
per-cell timeout.  Every notebook must contain at least one code cell that
asserts something about its results, and every notebook must show figures
(an inherited ``MPLBACKEND=Agg`` would silently turn them into text).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.md"))

jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")

CELL_TIMEOUT = 300


def _kernel_env():
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    return env


def test_there_are_at_least_seven_lessons():
    assert len(NOTEBOOKS) >= 7, [p.name for p in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_structure(path):
    nb = jupytext.read(path)
    text = path.read_text(encoding="utf-8")
    assert "Learning goals" in text.split("```{code-cell}")[0], \
        "a lesson opens with its learning goals"
    assert re.search(r"^## Exercises", text, re.M), "a lesson ends with exercises"
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert any(re.search(r"^\s*assert ", c.source, re.M) for c in code
               if "solution" not in c.metadata.get("tags", [])), \
        "at least one (non-solution) cell asserts something about the results"
    assert any("solution" in c.metadata.get("tags", []) for c in code), \
        "solutions live in cells tagged 'solution'"


@pytest.mark.timeout(900)
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path):
    nb = jupytext.read(path)
    client = nbclient.NotebookClient(
        nb, timeout=CELL_TIMEOUT, kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
        allow_errors=False, record_timing=True)
    # The kernel gets this environment minus MPLBACKEND (see module doc).
    import time as _t
    _t0 = _t.time()
    try:
        client.execute(env=_kernel_env())
    finally:
        if os.environ.get("MANIPCTL_NB_TIMING"):
            print(f"\n{path.name}: total {_t.time() - _t0:.1f}s")
            for c in nb.cells:
                ex = c.get("metadata", {}).get("execution", {})
                if ex:
                    print(" ", {k: v for k, v in ex.items()}, c.source[:60].replace("\n", " | "))
    images = sum(1 for c in nb.cells if c.cell_type == "code"
                 for o in c.get("outputs", [])
                 if "image/png" in o.get("data", {}))
    assert images >= 1, "no figure was rendered (MPLBACKEND leaking in?)"



def test_student_version_drops_every_solution(tmp_path):
    import importlib.util

    import nbformat

    spec = importlib.util.spec_from_file_location(
        "make_student", ROOT / "notebooks" / "make_student.py")
    make_student = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_student)
    assert make_student.main(["--all", "-o", str(tmp_path)]) == 0
    for src in NOTEBOOKS:
        teacher = jupytext.read(src)
        student = nbformat.read(tmp_path / (src.stem + ".ipynb"), as_version=4)
        nbformat.validate(student)
        n_solutions = sum("solution" in c.metadata.get("tags", []) for c in teacher.cells)
        assert n_solutions >= 1
        assert not any("solution" in c.metadata.get("tags", []) for c in student.cells)
        assert sum("exercise" in c.metadata.get("tags", []) for c in student.cells) == n_solutions
        assert len(student.cells) == len(teacher.cells)

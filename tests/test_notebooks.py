"""Every course notebook runs top to bottom and checks its own results.

The notebooks are MyST Markdown text files (``notebooks/NN-*.md``); jupytext
reads each into a notebook, nbclient executes it in a fresh kernel -- through
``docs/_ext/nbstore.py``, the executor the docs build uses too, so that one
run of the suite executes each lesson once.  Every notebook must contain at least one code cell that
asserts something about its results, and every notebook must show figures
(an inherited ``MPLBACKEND=Agg`` would silently turn them into text).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.md"))

jupytext = pytest.importorskip("jupytext")
nbclient = pytest.importorskip("nbclient")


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


def _figures(nb):
    return sum(1 for c in nb.cells if c.cell_type == "code"
               for o in c.get("outputs", [])
               if {"image/png", "image/svg+xml"} & set(o.get("data", {})))


# Executing a lesson takes from seconds to minutes of kernel time; the
# executions are shared with the docs build (see tests/conftest.py), so a
# run of the whole suite pays for each once.  The first test here waits for
# all of them (two at a time): the bound is a backstop against a kernel that
# never returns, far beyond what a loaded machine needs (the simulations
# bound their own work).
@pytest.mark.slow
@pytest.mark.timeout(3600)
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, executed_notebooks):
    import nbformat

    stored, error = executed_notebooks[path]
    assert not error, f"{path.name} failed to execute:\n{error}"
    nb = nbformat.read(stored, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.get("execution_count") for c in code), \
        "every code cell ran"
    assert not any(o.get("output_type") == "error" for c in code
                   for o in c.get("outputs", []))
    assert _figures(nb) >= 1, "no figure was rendered (MPLBACKEND leaking in?)"
    assert "widgets" not in nb.metadata, "widget state is not stored"


def test_store_key_follows_the_package_code(nbstore, tmp_path, monkeypatch):
    # Editing any package module must re-execute every lesson: the key covers
    # manipctl/**.py, not only the lesson's own text.  On a copy of the tree.
    import shutil

    shutil.copytree(ROOT / "manipctl", tmp_path / "manipctl",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    (tmp_path / "notebooks").mkdir()
    lesson = tmp_path / "notebooks" / NOTEBOOKS[0].name
    shutil.copy2(NOTEBOOKS[0], lesson)
    monkeypatch.setattr(nbstore, "ROOT", tmp_path)
    monkeypatch.setattr(nbstore, "NOTEBOOKS", tmp_path / "notebooks")
    before = nbstore.notebook_key(lesson)
    assert nbstore.notebook_key(lesson) == before
    module = tmp_path / "manipctl" / "linear" / "errortf.py"
    module.write_text(module.read_text(encoding="utf-8") + "\n# edited\n",
                      encoding="utf-8")
    after_code = nbstore.notebook_key(lesson)
    assert after_code != before
    lesson.write_text(lesson.read_text(encoding="utf-8") + "\n", encoding="utf-8")
    assert nbstore.notebook_key(lesson) not in (before, after_code)
    # The stored file's name carries the key: an old run is never read back.
    assert nbstore.stored_path(lesson, tmp_path).name.startswith(lesson.stem + ".")


def test_two_runs_at_once_execute_a_lesson_once(nbstore, tmp_path, monkeypatch):
    # Two test workers (or a docs build beside a test run) asking for the
    # same lesson: the second waits for the first's run and reads it back.
    import threading
    import time

    import nbformat

    lesson = tmp_path / "01-tiny.md"
    lesson.write_text("# tiny\n", encoding="utf-8")
    runs = []

    def slow_execute(path):
        runs.append(path)
        time.sleep(0.5)      # the other thread asks meanwhile
        return nbformat.v4.new_notebook()

    monkeypatch.setattr(nbstore, "_execute", slow_execute)
    store = tmp_path / "store"
    got = []
    threads = [threading.Thread(target=lambda: got.append(nbstore.executed(lesson, store)))
               for _ in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert len(runs) == 1
    assert len(got) == 2 and got[0] == got[1] and got[0].is_file()


@pytest.mark.slow   # a kernel of its own: ~5 s idle, far more on a loaded machine
def test_a_failing_lesson_is_reported_and_not_stored(nbstore, tmp_path):
    lesson = tmp_path / "99-broken.md"
    lesson.write_text(
        "---\njupytext:\n  text_representation:\n    extension: .md\n"
        "    format_name: myst\nkernelspec:\n  display_name: Python 3\n"
        "  language: python\n  name: python3\n---\n\n# Broken\n\n"
        "```{code-cell} ipython3\nraise RuntimeError('the lesson is broken')\n```\n",
        encoding="utf-8")
    store = tmp_path / "store"
    results = nbstore.execute_all([lesson], store=store, jobs=1)
    stored, error = results[lesson]
    assert stored is None and "the lesson is broken" in error
    assert not list(store.glob("*.ipynb"))


def test_student_version_drops_every_solution():
    # the rule for a lesson without graded exercises (manipctl.course; a
    # graded lesson's student edition is otter-grader's: tests/test_course_*)
    import nbformat

    from manipctl.course import strip_solutions

    for src in NOTEBOOKS:
        teacher = jupytext.read(src)
        student = strip_solutions(teacher)
        nbformat.validate(student)
        n_solutions = sum("solution" in c.metadata.get("tags", []) for c in teacher.cells)
        assert n_solutions >= 1
        assert not any("solution" in c.metadata.get("tags", []) for c in student.cells)
        assert sum("exercise" in c.metadata.get("tags", []) for c in student.cells) == n_solutions
        assert len(student.cells) == len(teacher.cells)
        assert not any(c.get("outputs") for c in student.cells if c.cell_type == "code")


# ---------------------------------------------------------------------------
# The student edition runs up to each exercise
# ---------------------------------------------------------------------------

def _strip_magics(source):
    """`source` with IPython's ``%``/``!`` lines blanked (plain Python)."""
    return "\n".join("" if line.lstrip().startswith(("%", "!")) else line
                     for line in source.splitlines())


def _bound_and_used(source):
    """Names a cell binds and names it reads (any scope of the cell)."""
    import ast

    tree = ast.parse(_strip_magics(source))
    bound, used = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            (used if isinstance(node.ctx, ast.Load) else bound).add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, ast.alias):
            bound.add((node.asname or node.name).split(".")[0])
        elif isinstance(node, ast.ExceptHandler) and node.name:
            bound.add(node.name)
    return bound, used - bound


def names_only_solutions_give(nb, tag="solution"):
    """Cells of the student edition that would fail before a later exercise.

    The student edition is the teacher's notebook with every ``solution``
    cell blanked.  A cell before the last exercise that reads a name which
    only an earlier solution binds would raise ``NameError`` there: the
    student could not run the lesson up to the next exercise.  (Cells after
    the last exercise may use the student's answers.)

    Returns
    -------
    list of (int, set of str)
        Cell index and the names it lacks in the student edition.
    """
    cells = nb.cells
    exercises = [i for i, c in enumerate(cells)
                 if c.cell_type == "code" and tag in c.metadata.get("tags", [])]
    if not exercises:
        return []
    given, from_solutions, missing = set(), set(), []
    for i, cell in enumerate(cells[:exercises[-1]]):
        if cell.cell_type != "code":
            continue
        bound, used = _bound_and_used(cell.source)
        if tag in cell.metadata.get("tags", []):
            from_solutions |= bound - given
            continue
        lacking = (used & from_solutions) - given
        if lacking:
            missing.append((i, lacking))
        given |= bound
        from_solutions -= bound
    return missing


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_student_edition_runs_up_to_each_exercise(path):
    # With the teacher's run (test_notebook_executes) this is the student
    # edition's run: its cells are the teacher's, solutions blanked
    # (test_student_version_drops_every_solution), so a cell before an
    # exercise can only fail there by needing a solution's names.
    assert names_only_solutions_give(jupytext.read(path)) == []


def test_student_edition_check_sees_a_cell_that_needs_a_solution():
    import nbformat

    v4 = nbformat.v4
    nb = v4.new_notebook(cells=[
        v4.new_code_cell("import numpy as np\nx = np.ones(2)"),
        v4.new_code_cell("law = make_law(x)", metadata={"tags": ["solution"]}),
        v4.new_code_cell("%matplotlib inline\ny = [law(v) for v in x]"),
        v4.new_code_cell("def f(a):\n    return a + x\nz = f(1)"),
        v4.new_code_cell("answer = 1", metadata={"tags": ["solution"]}),
        v4.new_code_cell("print(answer)"),       # after the last exercise
    ])
    assert names_only_solutions_give(nb) == [(2, {"law"})]
    # a name the lesson itself binds again is not the solution's any more
    nb.cells.insert(2, v4.new_code_cell("law = abs"))
    assert names_only_solutions_give(nb) == []

"""The course's editions and its grading, made with otter-grader.

Each lesson has one source, ``notebooks/NN-name.md`` (MyST Markdown).  A
*graded* lesson carries otter-grader's assignment format in it: an
``# ASSIGNMENT CONFIG`` raw cell, and per exercise a question block (raw
cells ``# BEGIN QUESTION`` ... ``# END QUESTION``) holding the prompt, the
solution (lines marked ``# SOLUTION``) and the tests (exception-based test
functions whose assertion messages are the feedback; those with
``hidden: true`` run only in the teacher's grading).  Raw cells are not
rendered on the site and the test cells only define functions, so the
lesson still executes and renders as before.

From that one source:

* :func:`write_editions` writes the student edition (solutions replaced by
  ``...``, hidden tests removed, a ``grader.check`` cell under each
  exercise), the teacher edition (solutions, every test) and the
  autograder zip that otter-grader grades with (``otter assign``);
  lessons without an assignment get the two editions made as before
  (``solution`` cells blanked);
* :func:`grade_folder` grades a folder of submitted notebooks: each is
  recognised from its metadata (the assignment name otter-grader writes
  into it) or, failing that, from its title, graded by otter-grader without
  containers (``otter.api.grade_submission``) and written as one CSV row.

otter-grader was chosen over nbgrader because it grades a single notebook
file with no course database or Jupyter server extension, runs offline in
the current environment (no Docker needed for local grading), and shows
the message of a failed assertion to the student in ``grader.check``.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import os
import re
import sys
import tempfile
import time
from pathlib import Path

__all__ = ["default_source", "lessons", "is_graded", "write_editions",
           "recognise", "grade_notebook", "grade_folder", "Grade",
           "CSV_COLUMNS", "check_solutions", "strip_solutions"]

#: A backstop against a kernel exchange that never completes (seen on a
#: heavily loaded machine: kernel idle, client waiting for ever), not a speed
#: requirement: the slowest cell of a lesson takes minutes at most on a
#: loaded 2-core machine.  A submission whose kernel timed out or died is
#: graded once more, then reported as not graded (never as a score).
CELL_TIMEOUT = 1200
RETRIES = 1
#: Columns of the scores file written by :func:`grade_folder`.
CSV_COLUMNS = ("submission", "lesson", "score", "max_score")
_CONFIG_MARK = "# ASSIGNMENT CONFIG"
_TITLE = re.compile(r"^#\s+(\d+)\.\s+(.+?)\s*$", re.M)


def default_source():
    """The checkout's lesson folder (``notebooks/`` beside the package), or None.

    Returns
    -------
    pathlib.Path or None
    """
    here = Path(__file__).resolve().parents[2] / "notebooks"
    return here if here.is_dir() else None


def _source(source):
    src = Path(source) if source is not None else default_source()
    if src is None or not src.is_dir():
        raise ValueError(
            "no lesson folder: give the folder of the lessons' MyST sources "
            "(notebooks/ of a manipctl checkout)"
            + (f", not {str(source)[:60]!r}" if source is not None else ""))
    return src


def lessons(source=None):
    """The lesson sources ``NN-name.md`` of `source`, in order.

    Parameters
    ----------
    source : path-like, optional
        Default: :func:`default_source`.

    Returns
    -------
    list of pathlib.Path

    Raises
    ------
    ValueError
        If the folder does not exist or holds no lesson.
    """
    src = _source(source)
    found = sorted(src.glob("[0-9][0-9]-*.md"))
    if not found:
        raise ValueError(f"no lesson (NN-name.md) in {str(src)[:80]}")
    return found


def _need(module):
    import warnings

    try:
        # otter's import chain (traitlets) warns of its own deprecations:
        # noise for the user, not about the user's input
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            return __import__(module, fromlist=["_"])
    except ImportError as exc:
        raise ImportError(
            f"the course editions and grading need {module.split('.')[0]} "
            "(pip install '.[course]')") from exc


def is_graded(nb):
    """Whether the notebook `nb` holds an otter-grader assignment config cell.

    Parameters
    ----------
    nb : nbformat.NotebookNode

    Returns
    -------
    bool
    """
    return any(c.cell_type == "raw" and c.source.lstrip().startswith(_CONFIG_MARK)
               for c in nb.cells)


def _title(nb):
    """``(number, title)`` of the notebook's first ``# N. Title`` heading, or None."""
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            m = _TITLE.search(cell.source)
            if m:
                return int(m.group(1)), m.group(2)
    return None


def _write_atomic(target, write):
    """Write `target` through a temporary file in its folder, then rename."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                               dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            write(fh)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _write_nb(nb, target):
    import nbformat

    _write_atomic(target, lambda fh: nbformat.write(nb, fh))


def _read_source(path):
    import jupytext

    nb = jupytext.read(path)
    nb.metadata.pop("jupytext", None)
    return nb


#: The tag of a solution cell in a lesson source (folded on the site).
SOLUTION_TAG = "solution"
#: What replaces a solution in the student edition of an ungraded lesson.
PLACEHOLDER = "# your answer here\n"


def strip_solutions(nb):
    """Student edition of an ungraded lesson: every ``solution`` cell blanked.

    Each code cell tagged ``solution`` becomes ``# your answer here``
    (tagged ``exercise``); every other cell is kept, outputs cleared.  A
    graded lesson's student edition is otter-grader's instead (see
    :func:`write_editions`).

    Parameters
    ----------
    nb : nbformat.NotebookNode

    Returns
    -------
    nbformat.NotebookNode
        A new notebook; `nb` is not changed.
    """
    import copy

    import nbformat

    out = copy.deepcopy(nb)
    cells = []
    for cell in out.cells:
        tags = cell.get("metadata", {}).get("tags", [])
        if cell.cell_type == "code" and SOLUTION_TAG in tags:
            cells.append(nbformat.v4.new_code_cell(
                PLACEHOLDER, metadata={"tags": ["exercise"]}))
            continue
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
        cells.append(cell)
    out.cells = cells
    return out


def check_solutions(namespace, out=None):
    """Run a lesson's checks on its teacher's solutions, as the grading does.

    A graded lesson's test cells only define ``test_*`` functions; when the
    lesson (with its solutions) is executed, a last cell -- marked
    ``# ignore`` so that otter-grader leaves it out of every edition --
    calls this on ``globals()``.  Every check, public and hidden, is called
    with the variables its parameters name, after the whole notebook ran:
    what ``otter.api.grade_submission`` does with a submission.  So the one
    execution of a lesson (the docs build's, shared with the test suite)
    shows that the teacher's solutions score full marks.

    Parameters
    ----------
    namespace : dict
        The executed lesson's globals.
    out : file-like, optional
        Where the one line per check goes (default stdout): ``passed: NAME``.

    Returns
    -------
    list of str
        The names of the checks run.

    Raises
    ------
    AssertionError
        If a check fails (every failure named) or the lesson defines none.
    """
    import inspect

    stream = out if out is not None else sys.stdout
    checks = sorted(k for k, v in namespace.items()
                    if k.startswith("test_") and inspect.isfunction(v))
    if not checks:
        raise AssertionError("no check (test_* function) defined in this lesson")
    failed = []
    for name in checks:
        fn = namespace[name]
        missing = [p for p in inspect.signature(fn).parameters if p not in namespace]
        try:
            if missing:
                raise AssertionError(f"variables not defined: {', '.join(missing)}")
            fn(*(namespace[p] for p in inspect.signature(fn).parameters))
        except Exception as exc:     # a check fails by any exception, as in otter
            failed.append(f"{name}: {type(exc).__name__}: {_short(exc)}")
        else:
            print(f"passed: {name}", file=stream, flush=True)
    if failed:
        raise AssertionError("the solutions fail checks:\n" + "\n".join(failed))
    return checks


def _say(progress, line):
    stream = progress if progress is not None else sys.stderr
    print(line, file=stream, flush=True)


def _assign(nb, stem, workdir):
    """Run ``otter assign`` on the master notebook `nb`; return its output folder."""
    _need("otter")
    from otter.assign import main as assign

    workdir = Path(workdir)
    # the student notebook's init cell names the file it reads its tests
    # from: the master is named as the student edition will be
    master = workdir / f"{stem}-student.ipynb"
    _write_nb(nb, master)
    out = workdir / "out"
    log = io.StringIO()
    try:
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            assign(str(master), str(out), no_pdfs=True, no_run_tests=True)
    except Exception as exc:
        raise ValueError(f"{stem}: otter assign failed: {type(exc).__name__}: "
                         f"{str(exc)[:300]}\n{log.getvalue()[-2000:]}") from exc
    return out


def write_editions(outdir, source=None, only=None, progress=None):
    """Write every lesson's student and teacher editions and its autograder.

    Parameters
    ----------
    outdir : path-like
        Destination folder (created).  It receives
        ``NN-name-student.ipynb`` and ``NN-name-teacher.ipynb`` for every
        lesson, and ``autograder/NN-name-autograder.zip`` for each graded
        lesson (what :func:`grade_folder` grades with).
    source : path-like, optional
        The lessons' folder (default :func:`default_source`).
    only : iterable of str, optional
        Lesson stems (``"02-error-dynamics"``) or numbers (``"2"``) to
        write; default all.
    progress : file-like, optional
        Where the one progress line per lesson goes (default stderr).

    Returns
    -------
    dict
        ``{stem: {"student": path, "teacher": path, "autograder": path or None}}``.
    """
    import nbformat

    outdir = Path(outdir)
    paths = _select(lessons(source), only)
    written = {}
    for path in paths:
        start = time.monotonic()
        stem = path.stem
        nb = _read_source(path)
        student_path = outdir / f"{stem}-student.ipynb"
        teacher_path = outdir / f"{stem}-teacher.ipynb"
        zip_path = None
        if is_graded(nb):
            with tempfile.TemporaryDirectory(prefix="manipctl-assign-") as tmp:
                out = _assign(nb, stem, tmp)
                student = nbformat.read(out / "student" / f"{stem}-student.ipynb", 4)
                teacher = nbformat.read(out / "autograder" / f"{stem}-student.ipynb", 4)
                _retarget_init_cell(teacher, f"{stem}-teacher.ipynb")
                _tag_exercises(student)
                zips = sorted((out / "autograder").glob("*.zip"))
                if len(zips) != 1:
                    raise ValueError(f"{stem}: otter assign wrote {len(zips)} autograder zips")
                zip_path = outdir / "autograder" / f"{stem}-autograder.zip"
                data = zips[0].read_bytes()
                zip_path.parent.mkdir(parents=True, exist_ok=True)
                fd, tmpzip = tempfile.mkstemp(dir=zip_path.parent, suffix=".tmp")
                with os.fdopen(fd, "wb") as fh:
                    fh.write(data)
                os.replace(tmpzip, zip_path)
        else:
            teacher = nb
            student = strip_solutions(nb)
        for book in (student, teacher):
            book.metadata.setdefault("manipctl", {})["lesson"] = stem
        _write_nb(student, student_path)
        _write_nb(teacher, teacher_path)
        written[stem] = {"student": student_path, "teacher": teacher_path,
                         "autograder": zip_path}
        what = "student, teacher, autograder" if zip_path else "student, teacher (not graded)"
        _say(progress, f"course editions: {stem}: {what} in "
                       f"{time.monotonic() - start:.1f} s")
    return written


def _tag_exercises(nb):
    """Tag the student's code answer cells ``exercise`` (not ``solution``),
    as the ungraded lessons' student editions are: a ``solution`` tag in a
    student edition would mean a solution was left in.  The markdown cells
    a written answer goes in (otter's prompts) are answer cells too, but
    have no ``solution`` cell of their own in the teacher edition."""
    for cell in nb.cells:
        tags = cell.metadata.get("tags", [])
        if "otter_answer_cell" in tags and cell.cell_type == "code":
            cell.metadata["tags"] = [t for t in tags if t != "solution"] + ["exercise"]


def _retarget_init_cell(nb, name):
    """Point otter's init cell (``otter.Notebook("...")``) at the file `name`."""
    for cell in nb.cells:
        if cell.cell_type == "code" and "otter.Notebook(" in cell.source:
            cell.source = re.sub(r'otter\.Notebook\("[^"]*"\)',
                                 f'otter.Notebook("{name}")', cell.source)


def _select(paths, only):
    if only is None:
        return paths
    wanted = [str(x) for x in only]
    chosen = []
    for w in wanted:
        hits = [p for p in paths if p.stem == w or (w.isdigit() and int(p.stem[:2]) == int(w))]
        if not hits:
            raise ValueError(f"no lesson {w[:40]!r}; lessons: "
                             + ", ".join(p.stem for p in paths))
        chosen += [h for h in hits if h not in chosen]
    return chosen


def recognise(nb, stems_by_number):
    """The lesson a submitted notebook belongs to, or None.

    The assignment name otter-grader writes into the notebook's metadata
    (``metadata.otter.assignment_name``) or manipctl's own
    (``metadata.manipctl.lesson``) decides; a notebook without either (an
    edition made by other means) is recognised by its ``# N. Title``
    heading.

    Parameters
    ----------
    nb : nbformat.NotebookNode
    stems_by_number : dict
        ``{lesson number: stem}`` of the known lessons.

    Returns
    -------
    str or None
    """
    stems = set(stems_by_number.values())
    for where in (nb.metadata.get("otter", {}).get("assignment_name"),
                  nb.metadata.get("manipctl", {}).get("lesson")):
        if where in stems:
            return where
    title = _title(nb)
    if title is not None:
        return stems_by_number.get(title[0])
    return None


@dataclasses.dataclass
class Grade:
    """The grade of one submission.

    Attributes
    ----------
    submission : str
        File name.
    lesson : str
        Lesson stem, ``""`` if not recognised.
    score, max_score : float or None
        None when the submission could not be graded (see `note`).
    feedback : dict
        ``{question: [message of each failed check, ...]}``.
    note : str
        Why it was not graded, or ``""``.
    """

    submission: str
    lesson: str
    score: float | None
    max_score: float | None
    feedback: dict
    note: str = ""


def grade_notebook(path, autograder, lesson=""):
    """Grade one submitted notebook with otter-grader (no container).

    Parameters
    ----------
    path : path-like
        The submission (``.ipynb``).
    autograder : path-like
        The lesson's autograder zip (from :func:`write_editions`).
    lesson : str, optional
        Lesson stem, recorded in the result.

    Returns
    -------
    Grade
    """
    _need("otter")
    from otter.api import grade_submission

    from nbclient.exceptions import CellTimeoutError, DeadKernelError

    path = Path(path)
    log = io.StringIO()
    for attempt in range(RETRIES + 1):
        try:
            with _private_kernels(), contextlib.redirect_stdout(log):
                res = grade_submission(str(path), str(autograder), quiet=True)
            break
        except (CellTimeoutError, DeadKernelError):
            if attempt == RETRIES:
                raise
    feedback = {}
    for name, tr in res.results.items():
        msgs = [_short(r.message) for r in tr.test_case_results if not r.passed]
        if msgs:
            feedback[name] = msgs
    return Grade(path.name, lesson, float(res.total), float(res.possible), feedback)


@contextlib.contextmanager
def _private_kernels():
    """Make otter-grader's executions use IPC kernels and a cell backstop.

    otter builds its execution config inside ``otter.execute.grade_notebook``
    and offers no hook for it; its kernels then listen on TCP ports of
    localhost, which another kernel started at the same moment (a second
    grading, a test run) can take, leaving the client waiting for ever.
    For the time of one grading, the config it builds gets the transport
    ``docs/_ext/nbstore.py`` uses (IPC sockets in a private folder) and the
    backstop :data:`CELL_TIMEOUT`.
    """
    import otter.execute as oe

    base = oe.Config
    with tempfile.TemporaryDirectory(prefix="manipctl-kernel-") as tmp:
        def config(*args, **kwargs):
            c = base(*args, **kwargs)
            c.KernelManager.transport = "ipc"
            c.KernelManager.ip = os.path.join(tmp, "kernel")
            c.ExecutePreprocessor.timeout = CELL_TIMEOUT
            return c

        oe.Config = config
        try:
            yield
        finally:
            oe.Config = base


def _short(message):
    """The assertion message of a failed otter check (its last line)."""
    lines = [ln for ln in str(message).strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else str(message)


def grade_folder(folder, out, autograders=None, source=None, feedback=None,
                 progress=None):
    """Grade every ``.ipynb`` in `folder` into the CSV file `out`.

    Parameters
    ----------
    folder : path-like
        Submitted notebooks, any file names.
    out : path-like
        The CSV written (atomically), columns :data:`CSV_COLUMNS`, one row a
        submission in file-name order; `score` and `max_score` are empty for a
        submission that could not be graded (the reason goes to `progress`).
    autograders : path-like, optional
        A folder from :func:`write_editions` (its ``autograder/``
        sub-folder is used); default: made now, in a temporary folder, for
        the lessons the submissions belong to.
    source : path-like, optional
        The lessons' folder (default :func:`default_source`).
    feedback : path-like, optional
        A folder receiving ``<submission>.txt``: each failed check's message.
    progress : file-like, optional
        One line per notebook (default stderr).

    Returns
    -------
    list of Grade
    """
    import nbformat

    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"no such folder: {str(folder)[:80]}")
    subs = sorted(p for p in folder.iterdir() if p.suffix == ".ipynb" and p.is_file())
    if not subs:
        raise ValueError(f"no notebook (.ipynb) in {str(folder)[:80]}")
    paths = lessons(source)
    by_number = {int(p.stem[:2]): p.stem for p in paths}
    graded = {p.stem: is_graded(_read_source(p)) for p in paths}

    found = []
    for sub in subs:
        try:
            nb = nbformat.read(sub, as_version=4)
        except Exception as exc:     # any unreadable file: reported, not fatal
            found.append((sub, None, f"not a readable notebook ({type(exc).__name__})"))
            continue
        stem = recognise(nb, by_number)
        if stem is None:
            found.append((sub, None, "lesson not recognised (no lesson metadata or title)"))
        elif not graded[stem]:
            found.append((sub, stem, f"lesson {stem} has no graded exercises"))
        else:
            found.append((sub, stem, ""))

    grades = []
    with contextlib.ExitStack() as stack:
        if autograders is not None:
            ag_dir = Path(autograders) / "autograder"
        else:
            ag_dir = Path(stack.enter_context(
                tempfile.TemporaryDirectory(prefix="manipctl-grade-"))) / "autograder"
            need = sorted({s for _, s, note in found if s and not note})
            if need:
                write_editions(ag_dir.parent, source, only=need, progress=progress)
        for k, (sub, stem, note) in enumerate(found, 1):
            start = time.monotonic()
            head = f"course grade: [{k}/{len(found)}] {sub.name}"
            zip_path = ag_dir / f"{stem}-autograder.zip" if stem else None
            if not note and not zip_path.is_file():
                note = f"no autograder for {stem} in {str(ag_dir)[:60]}"
            if note:
                grades.append(Grade(sub.name, stem or "", None, None, {}, note))
                _say(progress, f"{head}: not graded: {note}")
                continue
            try:
                g = grade_notebook(sub, zip_path, stem)
            except Exception as exc:   # one bad submission does not stop the rest
                g = Grade(sub.name, stem, None, None, {},
                          f"grading failed: {type(exc).__name__}: {str(exc)[:120]}")
                _say(progress, f"{head}: not graded: {g.note}")
            else:
                _say(progress, f"{head}: {stem} {g.score:g}/{g.max_score:g} "
                               f"in {time.monotonic() - start:.0f} s")
            grades.append(g)

    def write(fh):
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for g in grades:
            w.writerow([g.submission, g.lesson,
                        "" if g.score is None else f"{g.score:g}",
                        "" if g.max_score is None else f"{g.max_score:g}"])

    _write_atomic(out, write)
    if feedback is not None:
        for g in grades:
            lines = [g.note] if g.note else []
            for q, msgs in g.feedback.items():
                lines += [f"{q}: {m}" for m in msgs]
            _write_atomic(Path(feedback) / f"{Path(g.submission).stem}.txt",
                          lambda fh, t="\n".join(lines) + "\n": fh.write(t))
    return grades

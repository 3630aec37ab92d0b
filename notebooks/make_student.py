"""Make the student version of course notebooks: solutions removed.

Every code cell tagged ``solution`` is replaced by an empty code cell
(``# your answer here``, tagged ``exercise``); everything else is kept.  The
result is written as a classic ``.ipynb`` (outputs empty), ready to hand out.

One line, for one notebook or for all of them::

    python notebooks/make_student.py notebooks/05-lyapunov.md -o student/
    python notebooks/make_student.py --all -o student/

The teacher's version with solutions is one line too::

    jupytext --to ipynb notebooks/05-lyapunov.md

Needs jupytext and nbformat (the ``notebooks`` extra).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SOLUTION_TAG = "solution"
PLACEHOLDER = "# your answer here\n"


def strip_solutions(nb):
    """Return a copy of `nb` with every ``solution`` cell replaced by a blank one.

    Parameters
    ----------
    nb : nbformat.NotebookNode
        A notebook (as read by :func:`jupytext.read`).

    Returns
    -------
    nbformat.NotebookNode
        The student notebook; outputs are cleared.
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


def convert(path, outdir):
    """Write the student ``.ipynb`` of the notebook at `path` into `outdir`.

    Parameters
    ----------
    path : str or os.PathLike
        A MyST Markdown (or any jupytext-readable) notebook.
    outdir : str or os.PathLike
        Destination folder, created if missing.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    import jupytext
    import nbformat

    path = Path(path)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    student = strip_solutions(jupytext.read(path))
    student.metadata.pop("jupytext", None)
    target = outdir / (path.stem + ".ipynb")
    # written whole or not at all: a temporary file in the same folder, then
    # renamed over the target (an interrupted run leaves no half notebook)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp",
                               dir=outdir)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            nbformat.write(student, fh)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)      # mkstemp's 0600 is for secrets
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def main(argv=None):
    """Command line: ``make_student.py [--all] [NOTEBOOK ...] [-o DIR]``.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    parser = argparse.ArgumentParser(
        description="Write student .ipynb notebooks without the solution cells.")
    parser.add_argument("notebooks", nargs="*", help="notebooks (.md) to convert")
    parser.add_argument("--all", action="store_true",
                        help="convert every lesson in notebooks/")
    parser.add_argument("-o", "--outdir", default="student",
                        help="output folder (default: ./student)")
    args = parser.parse_args(argv)
    paths = [Path(p) for p in args.notebooks]
    if args.all:
        paths += sorted(HERE.glob("[0-9][0-9]-*.md"))
    if not paths:
        parser.error("give notebooks or --all")
    for p in paths:
        if not p.is_file():
            print(f"make_student: no such notebook: {p}", file=sys.stderr)
            return 2
        print(convert(p, args.outdir))
    return 0


if __name__ == "__main__":
    sys.exit(main())

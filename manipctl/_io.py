"""Atomic, contained output writes: the one place the package writes files.

Every output (figures, GIFs, CSV, JSON, Markdown, from ``reproduce``, the
command line or the API) goes through :func:`atomic_write`: the content is
written to a temporary file in the target's own folder, then renamed over the
target with :func:`os.replace`.  An interruption (Ctrl-C, a full disk, an
exception in a writer) leaves the old file, or none, never a truncated one,
and removes the temporary file.

Symlinks: a symlink *at the target* is replaced by the new file (the rename
replaces the directory entry; the file the link pointed to is never opened,
so nothing outside the folder is written).  A *folder* on the way that leads
outside the output folder (``root``), e.g. ``out/figures`` a symlink to
``/elsewhere``, is refused with a :class:`ValueError` before anything is
written.

This module imports nothing from the package (it sits below every layer).
"""

from __future__ import annotations

import contextlib
import os

__all__ = ["TEMP_PREFIX", "is_inside", "check_inside", "atomic_path",
           "atomic_write", "write_text", "savefig"]

#: Prefix of the temporary files (hidden, and recognisably the package's).
TEMP_PREFIX = ".tmp-manipctl-"

# The process's umask, read once (reading it means setting it): output files
# get the usual mode 0666 & ~umask, not mkstemp's 0600.
_UMASK = os.umask(0o022)
os.umask(_UMASK)


class _Temp:
    """A temporary file next to a target, created so that an interruption
    (KeyboardInterrupt between any two bytecodes) never leaves it behind:
    its name is known to the cleanup before the file exists."""

    def __init__(self, folder):
        self.folder = folder
        self.path = None
        self.fd = None

    def create(self, suffix=""):
        folder = self.folder
        flags = os.O_RDWR | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
        for _ in range(100):
            name = os.path.join(folder,
                                TEMP_PREFIX + os.urandom(8).hex() + suffix)
            self.path = name
            try:
                # mode 0666 & ~umask (os.open applies the umask)
                self.fd = os.open(name, flags, 0o666)
                return
            except FileExistsError:
                self.path = None     # someone else's file: never removed
        raise FileExistsError(f"no free temporary name in {folder}")

    def discard(self):
        if self.fd is not None:
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = None
        if self.path is not None:
            with contextlib.suppress(OSError):
                os.unlink(self.path)


def _short(path):
    """`path` quoted for a message, its end kept when it is long."""
    text = os.fspath(path)
    return repr(text if len(text) <= 80 else "..." + text[-77:])


def is_inside(path, root):
    """Whether `path`'s folder, symlinks resolved, lies inside `root`.

    Parameters
    ----------
    path : str or os.PathLike
        A file to be written (it need not exist; a symlink at `path` itself
        does not count, since it is replaced, not followed).
    root : str or os.PathLike
        The output folder (symlinks resolved too: a root that is itself a
        link is the folder it names).

    Returns
    -------
    bool
    """
    folder = os.path.realpath(os.path.dirname(os.path.abspath(os.fspath(path))))
    base = os.path.realpath(os.path.abspath(os.fspath(root)))
    return folder == base or folder.startswith(base.rstrip(os.sep) + os.sep)


def check_inside(path, root):
    """Refuse a target whose folder leads outside `root` (through a symlink).

    Parameters
    ----------
    path : str or os.PathLike
        The file to be written.
    root : str or os.PathLike or None
        The output folder; None: no containment check.

    Returns
    -------
    str
        The absolute path of `path`.

    Raises
    ------
    ValueError
        If `path` is a folder, its folder does not exist, or its folder,
        symlinks resolved, is outside `root`.
    """
    path = os.path.abspath(os.fspath(path))
    # refused here, before a temporary file exists: otherwise a folder as
    # the target put the temporary file in its parent and failed at the
    # rename, and a missing folder failed naming the temporary file
    if os.path.isdir(path):
        raise ValueError(f"cannot write {_short(path)}: it is a folder; "
                         "give a file name")
    folder = os.path.dirname(path)
    if not os.path.isdir(folder):
        raise ValueError(f"cannot write {_short(path)}: the folder "
                         f"{_short(folder)} does not exist; create it first")
    if root is not None and not is_inside(path, root):
        folder = os.path.dirname(path)
        raise ValueError(
            f"refusing to write {path!r}: its folder {folder} leads outside "
            f"the output folder {os.fspath(root)!r} (through a symlink to "
            f"{os.path.realpath(folder)}); remove the link")
    return path


@contextlib.contextmanager
def atomic_path(path, *, root=None, suffix=""):
    """A temporary path next to `path`, renamed onto `path` on success.

    Use it for writers that want a file name (``np.savez``, a library's
    ``save(path)``)::

        with atomic_path("out/run.csv") as tmp:
            write_csv(tmp)

    Parameters
    ----------
    path : str or os.PathLike
        The target.
    root : str or os.PathLike, optional
        The output folder `path` must stay inside (see :func:`check_inside`).
    suffix : str
        Suffix of the temporary name (some writers infer a format from it).

    Yields
    ------
    str
        The temporary path (it exists, empty, when the block starts).

    Raises
    ------
    ValueError
        If `path` leads outside `root`.
    """
    path = check_inside(path, root)
    # the cleanup knows the temporary name before the file exists
    temp = _Temp(os.path.dirname(path))
    try:
        temp.create(suffix)
        os.close(temp.fd)
        temp.fd = None
        yield temp.path
        # a writer may have replaced the file (with mkstemp's mode 0600)
        os.chmod(temp.path, 0o666 & ~_UMASK)
        os.replace(temp.path, path)
    except BaseException:
        temp.discard()
        raise


def atomic_write(path, write, mode="w", *, root=None):
    """Write `path` atomically: ``write(fileobj)`` into a temporary file in
    the same folder, flushed to disk, then renamed over `path`.

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    write : callable
        ``write(fileobj)`` writes the content.
    mode : {'w', 'wb'}
        Text (UTF-8, newlines untranslated) or binary.
    root : str or os.PathLike, optional
        The output folder `path` must stay inside (see :func:`check_inside`).

    Returns
    -------
    str
        The absolute path written.

    Raises
    ------
    ValueError
        If `path` leads outside `root`, or `mode` is neither.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    path = check_inside(path, root)
    # the cleanup knows the temporary name before the file exists
    temp = _Temp(os.path.dirname(path))
    try:
        temp.create()
        kw = {} if mode == "wb" else {"encoding": "utf-8", "newline": ""}
        fh = os.fdopen(temp.fd, mode, **kw)
        temp.fd = None       # the file object owns it now
        with fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(temp.path, path)
    except BaseException:
        temp.discard()
        raise
    return path


def write_text(path, text, *, root=None):
    """Write `text` (UTF-8, ``\\n`` line ends as given) atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The target file.
    text : str
        The content.
    root : str or os.PathLike, optional
        The output folder `path` must stay inside.

    Returns
    -------
    str
        The absolute path written.
    """
    return atomic_write(path, lambda fh: fh.write(text), root=root)


#: Formats :func:`savefig` infers from an extension.
_FIGURE_FORMATS = {"png", "pdf", "svg", "gif", "jpg", "jpeg", "eps", "ps",
                   "tif", "tiff", "webp"}


def savefig(fig, path, *, format=None, root=None, **kwargs):
    """``fig.savefig`` into a temporary file, then renamed onto `path`.

    The format is passed explicitly (the temporary name has no meaningful
    extension).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike
        The target file.
    format : str, optional
        ``'png'``, ``'pdf'``, ``'svg'``, ... (default: from the extension).
    root : str or os.PathLike, optional
        The output folder `path` must stay inside.
    **kwargs
        Passed to :meth:`matplotlib.figure.Figure.savefig` (``dpi``,
        ``metadata``, ...).

    Returns
    -------
    str
        The absolute path written.

    Raises
    ------
    ValueError
        If no format is given and the extension names none.
    """
    if format is None:
        format = os.path.splitext(os.fspath(path))[1].lower().lstrip(".")
        if format not in _FIGURE_FORMATS:
            raise ValueError(f"cannot tell the figure format of "
                             f"{os.fspath(path)!r}: give format=")
    return atomic_write(path, lambda fh: fig.savefig(fh, format=format,
                                                     **kwargs),
                        mode="wb", root=root)

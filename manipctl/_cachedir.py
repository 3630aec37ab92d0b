"""Per-user cache folders that code may be loaded from (private).

Two caches of the package hold code that is executed when loaded: the fast
engine's generated law modules, with numba's pickled index and data files
beside them (:mod:`manipctl.sim.fast._codegen`), and the derived planar-arm
kernels (:mod:`manipctl.model._derive`).  Whoever can write into such a
folder can make this user run their code, so a folder is used only when it
is *trusted* (:func:`untrusted` says why not), the rule of ssh's
``StrictModes`` and of pip's cache:

* the folder is a directory owned by this user and not writable by its
  group or by others;
* every folder above it, and every symbolic link on the way, is owned by
  this user or by root, and one writable by group or others has the sticky
  bit (``/tmp``): nobody else can rename or replace a folder on the path;
* a folder the package creates is created one level at a time, mode 0700,
  and checked like any other once made (so a folder someone pre-created at
  a predictable path, such as the temporary-folder fallback, is refused,
  never adopted);
* a file is read only when it is a regular file (not a link) owned by this
  user and not writable by group or others (:func:`read_trusted`).

The folder of a cache is ``$MANIPCTL_CACHE_DIR/<sub>`` if that variable is
set, else ``$XDG_CACHE_HOME/manipctl/<sub>`` (``~/.cache/manipctl/<sub>``;
``%LOCALAPPDATA%\\manipctl\\Cache\\<sub>`` on Windows), else
``<temp dir>/manipctl-<uid>/<sub>`` when the first cannot be created (a
read-only home).  A folder that exists but is not trusted is not used, and
nothing else is tried: a :class:`~manipctl.errors.ManipctlWarning` says once
which folder and why, and the caller works without a disk cache.  On
Windows (no owners or modes to check) the folders are used as they are.
"""

from __future__ import annotations

import os
import stat
import sys
import tempfile
import warnings

__all__ = ["cache_dir", "untrusted", "file_untrusted", "read_trusted",
           "write_private", "remove_quietly", "numba_files_untrusted",
           "drop_numba_files", "drop_numba_index"]

_POSIX = hasattr(os, "geteuid")
_WARNED = set()


def _me():
    return os.geteuid()


def _others_may_write(st):
    return bool(st.st_mode & (stat.S_IWGRP | stat.S_IWOTH))


def _describe(st):
    return f"owner uid {st.st_uid}, mode {stat.S_IMODE(st.st_mode):04o}"


def _check_above(path):
    """Why a folder above a cache folder (or a link on the way) is unsafe."""
    try:
        st = os.lstat(path)
    except OSError as exc:
        return f"{path} cannot be inspected ({exc.strerror})"
    if st.st_uid not in (_me(), 0):
        return f"{path} belongs to another user ({_describe(st)})"
    if stat.S_ISLNK(st.st_mode):
        return None   # its target is checked on the resolved path
    if _others_may_write(st) and not st.st_mode & stat.S_ISVTX:
        return (f"{path} is writable by other users without the sticky bit "
                f"({_describe(st)}): they could replace the folder below it")
    return None


def _components(path):
    """`path` and every folder above it, top first."""
    out = []
    while True:
        out.append(path)
        parent = os.path.dirname(path)
        if parent == path:
            return out[::-1]
        path = parent


def untrusted(folder):
    """Why code must not be loaded from `folder` (None: it may).

    Parameters
    ----------
    folder : str
        An existing folder.

    Returns
    -------
    str or None
        One line naming the offending path and its owner and mode.
    """
    if not _POSIX:
        return None
    folder = os.path.abspath(folder)
    real = os.path.realpath(folder)
    try:
        st = os.stat(real)
    except OSError as exc:
        return f"{folder} cannot be inspected ({exc.strerror})"
    if not stat.S_ISDIR(st.st_mode):
        return f"{folder} is not a folder"
    if st.st_uid != _me():
        return f"{folder} belongs to another user ({_describe(st)})"
    if _others_may_write(st):
        return (f"{folder} is writable by other users ({_describe(st)})")
    # the path as given (its links) and as resolved (the real folders)
    return untrusted_above(os.path.dirname(folder)) or \
        untrusted_above(os.path.dirname(real))


def _ensure(folder):
    """Create `folder` (each missing level mode 0700); OSError if it cannot.

    Returns why not, without creating anything, if a folder it would be
    created in is unsafe (nothing is made where others could replace it).
    """
    missing = []
    path = folder
    while not os.path.lexists(path):
        missing.append(path)
        parent = os.path.dirname(path)
        if parent == path:
            break
        path = parent
    if missing and _POSIX:
        reason = untrusted_above(os.path.dirname(missing[-1]))
        if reason:
            return reason
    for path in reversed(missing):
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:
            pass   # made meanwhile by someone: checked below like any other
    return None


def untrusted_above(path):
    """Why a new folder must not be made in the existing folder `path`."""
    path = os.path.abspath(path)
    for p in dict.fromkeys(_components(path)
                           + _components(os.path.realpath(path))):
        reason = _check_above(p)
        if reason:
            return reason
    return None


def _candidates(sub):
    if os.environ.get("MANIPCTL_CACHE_DIR"):
        first = os.environ["MANIPCTL_CACHE_DIR"]
    elif sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        first = os.path.join(os.environ["LOCALAPPDATA"], "manipctl", "Cache")
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(
            os.path.expanduser("~"), ".cache")
        first = os.path.join(base, "manipctl")
    user = str(_me()) if _POSIX else os.environ.get("USERNAME", "user")
    tmp = os.path.join(tempfile.gettempdir(), f"manipctl-{user}")
    return [os.path.abspath(os.path.join(first, sub)),
            os.path.abspath(os.path.join(tmp, sub))]


def warn_once(message):
    """A :class:`~manipctl.errors.ManipctlWarning`, once per process and text."""
    if message in _WARNED:
        return
    _WARNED.add(message)
    from .errors import ManipctlWarning
    warnings.warn(message, ManipctlWarning, stacklevel=3)


def cache_dir(sub):
    """The trusted per-user folder of the cache `sub`, created if needed.

    Parameters
    ----------
    sub : str
        The cache's own subfolder (``'fast'``, ``'planar'``).

    Returns
    -------
    str or None
        None if no folder can be created, or if the one found is not
        trusted (then a warning says once which and why).
    """
    for folder in _candidates(sub):
        try:
            reason = _ensure(folder) or untrusted(folder)
        except OSError:
            continue   # cannot be created here (read-only home): next one
        if reason is None:
            return folder
        warn_once(f"cache folder not used: {reason}; working "
                  "without a disk cache (make the folder private, e.g. chmod "
                  "700, or set MANIPCTL_CACHE_DIR to a folder of your own)")
        return None
    return None


def read_trusted(path):
    """The bytes of `path` if it is a file this user may trust, else None.

    The file is opened without following a link and checked on the open
    descriptor (no window between check and read): a regular file owned by
    this user that neither group nor others may write.

    Parameters
    ----------
    path : str

    Returns
    -------
    bytes or None
    """
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or (
                _POSIX and (st.st_uid != _me() or _others_may_write(st))):
            return None
        chunks = []
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                return b"".join(chunks)
            chunks.append(chunk)
    except OSError:
        return None
    finally:
        os.close(fd)


def file_untrusted(path):
    """Why the existing file `path` must not be read (None: it may).

    Parameters
    ----------
    path : str

    Returns
    -------
    str or None
    """
    try:
        st = os.lstat(path)
    except OSError as exc:
        return f"{path} cannot be inspected ({exc.strerror})"
    if not stat.S_ISREG(st.st_mode):
        return f"{path} is not a regular file"
    if _POSIX and (st.st_uid != _me() or _others_may_write(st)):
        return f"{path} is not this user's own file ({_describe(st)})"
    return None


def write_private(path, data):
    """Write `data` (bytes) to `path` atomically, readable by this user only.

    A temporary file (mode 0600) in the same folder, then renamed over
    `path`: never a half-written file, and a file someone else left at
    `path` is replaced, not written through.

    Parameters
    ----------
    path : str
    data : bytes

    Raises
    ------
    OSError
        If the folder cannot be written.
    """
    folder = os.path.dirname(path)
    fd, tmp = tempfile.mkstemp(prefix=".manipctl-", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        remove_quietly(tmp)
        raise


def remove_quietly(path):
    """Remove the file `path` if it exists (best effort).

    Parameters
    ----------
    path : str

    Returns
    -------
    bool
        False if a file is still there.
    """
    try:
        os.unlink(path)
    except FileNotFoundError:
        return True
    except OSError:
        return not os.path.lexists(path)
    return True


# -- numba's pickled index and data files ------------------------------------------

def _numba_cache_paths(dispatchers):
    """Folders numba keeps the dispatchers' files in (None: not known)."""
    paths = set()
    for dispatcher in dispatchers:
        cache = getattr(dispatcher, "_cache", None)
        if cache is None or type(cache).__name__ == "NullCache":
            continue   # compiled in memory only
        path = getattr(cache, "_cache_path", None)
        if path is None:
            return None   # a numba whose cache this code does not know
        paths.add(path)
    return sorted(paths)


def _numba_files(path, stem):
    # numba names them <source file stem>.<function>-<line>.py<ver>.nb[ic]
    try:
        entries = os.listdir(path)
    except OSError:
        return []
    return [os.path.join(path, e) for e in entries if e.startswith(stem + ".")]


def numba_files_untrusted(dispatchers, stem):
    """Why numba's cache files of `dispatchers` must not be read (None: they may).

    numba unpickles its index and data files when a function is first
    called, so they are code too: their folder must pass :func:`untrusted`,
    and a file of `stem` that is not this user's own (or others may write)
    is removed before numba could read it.

    Parameters
    ----------
    dispatchers : iterable
        numba dispatchers (others are ignored) compiled from one source file.
    stem : str
        That file's name without ``.py``.

    Returns
    -------
    str or None
    """
    paths = _numba_cache_paths(dispatchers)
    if paths is None:
        return "numba's cache files could not be located"
    for path in paths:
        reason = untrusted(path)
        if reason:
            return reason
        for file in _numba_files(path, stem):
            if file_untrusted(file) and not remove_quietly(file):
                return f"{file} is not this user's own and cannot be removed"
    return None


def drop_numba_files(dispatchers, stem):
    """Remove numba's cache files of `stem` (compiled and written again on use).

    Parameters
    ----------
    dispatchers : iterable
        numba dispatchers compiled from the file `stem`.
    stem : str
    """
    for path in _numba_cache_paths(dispatchers) or ():
        for file in _numba_files(path, stem):
            remove_quietly(file)


def drop_numba_index(index):
    """Remove numba's index file `index` (``<base>.nbi``) and its data files.

    Parameters
    ----------
    index : str
        The path of the index; its data files are ``<base>.<n>.nbc``.
    """
    folder, name = os.path.split(index)
    for file in _numba_files(folder, name[:-len(".nbi")]):
        remove_quietly(file)

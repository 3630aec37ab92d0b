"""TOML reading for Python 3.10+: the standard library's ``tomllib`` from
3.11, its PyPI original ``tomli`` (same API) on 3.10."""

from __future__ import annotations

try:
    from tomllib import TOMLDecodeError, load, loads
except ModuleNotFoundError:  # Python 3.10
    from tomli import TOMLDecodeError, load, loads

__all__ = ["TOMLDecodeError", "load", "loads", "read_file"]


def read_file(path, label):
    """Read a TOML file, with one-line errors the command line can print.

    Parameters
    ----------
    path : str or os.PathLike
        The file (``--config``).
    label : str
        How messages about its content name it (e.g. ``"--config run.toml"``).

    Returns
    -------
    dict
        The document.

    Raises
    ------
    ValueError
        For a missing file, a folder, a file that cannot be read, or text
        that is not UTF-8 TOML.
    """
    import os
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            return load(fh)
    except FileNotFoundError:
        raise ValueError(f"--config: no such file {path!r}") from None
    except IsADirectoryError:
        raise ValueError(f"--config: {path!r} is a folder") from None
    except OSError as exc:
        raise ValueError(f"--config: cannot read {path!r}: "
                         f"{exc.strerror or exc}") from None
    except TOMLDecodeError as exc:
        raise ValueError(f"{label}: not valid TOML: "
                         f"{' '.join(str(exc).split())}") from None
    except UnicodeDecodeError:
        raise ValueError(f"{label}: not valid TOML (not UTF-8)") from None

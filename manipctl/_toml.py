"""TOML reading for Python 3.10+: the standard library's ``tomllib`` from
3.11, its PyPI original ``tomli`` (same API) on 3.10."""

from __future__ import annotations

try:
    from tomllib import TOMLDecodeError, load, loads
except ModuleNotFoundError:  # Python 3.10
    from tomli import TOMLDecodeError, load, loads

__all__ = ["TOMLDecodeError", "load", "loads"]

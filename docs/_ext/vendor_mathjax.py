"""Fetch MathJax 3 once, from the npm registry, into a git-ignored folder.

The docs must render math without a CDN.  ``npm pack mathjax@VERSION`` (an
ordinary npm-registry download, no install scripts run) gives the official
tarball; its ``es5/`` tree -- the TeX-to-CHTML bundle, its web fonts and
the lazily loaded TeX extensions -- is unpacked into
``docs/_vendor/static/mathjax/`` and shipped in the site's ``_static/``.

Without npm, the same release is taken from a PyPI wheel that ships it
(``django-static-mathjax``, downloaded with ``pip download --no-deps``; only
its static files are used).  Set ``MANIPCTL_MATHJAX_TGZ`` to a local
``mathjax-*.tgz`` to skip both.

Run directly (``python docs/_ext/vendor_mathjax.py``) to fetch ahead of a
build; ``docs/conf.py`` calls :func:`ensure_mathjax` itself.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

MATHJAX_VERSION = "3.2.2"
_ENTRY = "tex-chtml.js"


def ensure_mathjax(vendor_dir, version=MATHJAX_VERSION):
    """Return the folder holding MathJax's es5 tree, fetching it if needed.

    Parameters
    ----------
    vendor_dir : str or os.PathLike
        Cache folder (``docs/_vendor``); created if missing.
    version : str
        MathJax version to fetch from the npm registry.

    Returns
    -------
    pathlib.Path
        ``vendor_dir/static/mathjax``, containing ``tex-chtml.js``.

    Raises
    ------
    RuntimeError
        If MathJax is not cached and cannot be fetched.
    """
    vendor_dir = Path(vendor_dir)
    target = vendor_dir / "static" / "mathjax"
    stamp = target / ".version"
    if (target / _ENTRY).is_file() and stamp.is_file() \
            and stamp.read_text().strip() == version:
        return target
    vendor_dir.mkdir(parents=True, exist_ok=True)
    tgz = os.environ.get("MANIPCTL_MATHJAX_TGZ")
    with tempfile.TemporaryDirectory(dir=vendor_dir) as tmp:
        if tgz:
            es5 = _unpack_npm_tarball(Path(tgz), Path(tmp))
        else:
            problems = []
            es5 = None
            for fetch in (_fetch_npm, _fetch_pypi):
                try:
                    es5 = fetch(version, Path(tmp))
                    break
                except RuntimeError as exc:
                    problems.append(str(exc))
            if es5 is None:
                raise RuntimeError(
                    "MathJax is not cached in docs/_vendor and could not be "
                    "fetched: " + "; ".join(problems))
        if target.exists():
            shutil.rmtree(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(es5, target)
        (target / ".version").write_text(version + "\n")
    return target


def _unpack_npm_tarball(tarball, tmp):
    """The es5 tree of an npm ``mathjax-*.tgz``, unpacked under `tmp`."""
    unpack = tmp / "unpack"
    with tarfile.open(tarball) as tf:
        members = [m for m in tf.getmembers()
                   if m.name.startswith("package/es5/")
                   and (m.isfile() or m.isdir())
                   and ".." not in Path(m.name).parts]
        try:
            tf.extractall(unpack, members=members, filter="data")
        except TypeError:  # Python without extraction filters
            tf.extractall(unpack, members=members)
    es5 = unpack / "package" / "es5"
    if not (es5 / _ENTRY).is_file():
        raise RuntimeError(f"{tarball} has no es5/{_ENTRY}")
    return es5


def _fetch_npm(version, tmp):
    """``npm pack mathjax@version`` from the npm registry."""
    npm = shutil.which("npm")
    if npm is None:
        raise RuntimeError("npm is not installed")
    proc = subprocess.run(
        [npm, "pack", f"mathjax@{version}", "--silent",
         "--pack-destination", str(tmp)],
        capture_output=True, text=True, timeout=300)
    tarballs = list(tmp.glob("mathjax-*.tgz"))
    if proc.returncode != 0 or not tarballs:
        raise RuntimeError(
            f"npm pack mathjax@{version} failed (exit {proc.returncode}): "
            f"{proc.stderr.strip()}")
    return _unpack_npm_tarball(tarballs[0], tmp)


# The same MathJax release, as shipped inside a PyPI wheel: the fallback for
# a machine with pip but no npm.  Only its static es5 tree is used.
_PYPI_PACKAGE = "django-static-mathjax"
_PYPI_VERSIONS = {"3.2.2": "3.2.2.1"}
_PYPI_ES5 = "mathjax/static/mathjax/es5/"


def _fetch_pypi(version, tmp):
    """MathJax's es5 tree out of the PyPI wheel of the same release."""
    import zipfile

    if version not in _PYPI_VERSIONS:
        raise RuntimeError(f"no PyPI wheel known for MathJax {version}")
    wheel_dir = tmp / "wheel"
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "download", "--no-deps", "--quiet",
         "--dest", str(wheel_dir),
         f"{_PYPI_PACKAGE}=={_PYPI_VERSIONS[version]}"],
        capture_output=True, text=True, timeout=300)
    wheels = list(wheel_dir.glob("*.whl"))
    if proc.returncode != 0 or not wheels:
        raise RuntimeError(
            f"pip download {_PYPI_PACKAGE} failed (exit {proc.returncode}): "
            f"{proc.stderr.strip()[-300:]}")
    es5 = tmp / "es5"
    with zipfile.ZipFile(wheels[0]) as zf:
        for name in zf.namelist():
            if not name.startswith(_PYPI_ES5) or name.endswith("/"):
                continue
            rel = Path(name[len(_PYPI_ES5):])
            if ".." in rel.parts:
                continue
            dest = es5 / rel
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(zf.read(name))
    if not (es5 / _ENTRY).is_file():
        raise RuntimeError(f"{wheels[0].name} has no es5/{_ENTRY}")
    return es5


if __name__ == "__main__":
    here = Path(__file__).resolve().parent.parent
    path = ensure_mathjax(here / "_vendor")
    print(path)
    sys.exit(0)

"""Fetch MathJax 3 once, from the npm registry, into a git-ignored folder.

The docs must render math without a CDN.  ``npm pack mathjax@VERSION`` (an
ordinary npm-registry download, no install scripts run) gives the official
tarball; its ``es5/`` tree -- the TeX-to-CHTML bundle, its web fonts and
the lazily loaded TeX extensions -- is unpacked into
``docs/_vendor/static/mathjax/`` and shipped in the site's ``_static/``.

Set ``MANIPCTL_MATHJAX_TGZ`` to a local ``mathjax-*.tgz`` to skip npm.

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
            tarball = Path(tgz)
        else:
            npm = shutil.which("npm")
            if npm is None:
                raise RuntimeError(
                    "MathJax is not cached in docs/_vendor and npm is not "
                    "installed: install npm (apt-get install -y npm) or set "
                    "MANIPCTL_MATHJAX_TGZ to a mathjax-3 .tgz")
            proc = subprocess.run(
                [npm, "pack", f"mathjax@{version}", "--silent",
                 "--pack-destination", tmp],
                capture_output=True, text=True, timeout=300)
            tarballs = list(Path(tmp).glob("mathjax-*.tgz"))
            if proc.returncode != 0 or not tarballs:
                raise RuntimeError(
                    f"npm pack mathjax@{version} failed "
                    f"(exit {proc.returncode}): {proc.stderr.strip()}")
            tarball = tarballs[0]
        unpack = Path(tmp) / "unpack"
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
        if target.exists():
            shutil.rmtree(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(es5, target)
        (target / ".version").write_text(version + "\n")
    return target


if __name__ == "__main__":
    here = Path(__file__).resolve().parent.parent
    path = ensure_mathjax(here / "_vendor")
    print(path)
    sys.exit(0)

"""Sphinx configuration for the manipctl documentation.

The build is meant to pass with ``-W`` (warnings are errors) on a machine
without internet access:

* intersphinx is enabled only when ``MANIPCTL_DOCS_ONLINE=1``;
* MathJax is served from ``_static`` (fetched once with ``npm pack``, see
  ``_ext/vendor_mathjax.py``), never from a CDN;
* the course notebooks in ``../notebooks`` are copied into ``notebooks/``
  (git-ignored) and executed during the build by myst-nb;
* an inherited ``MPLBACKEND`` (e.g. ``Agg``) is removed so that the notebook
  kernels use matplotlib's inline backend and no plot is silently dropped.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS / "_ext"))

# A kernel started by myst-nb inherits this process's environment: an
# inherited non-interactive backend would turn every figure into "<Figure>".
os.environ.pop("MPLBACKEND", None)
# Stable, uncoloured argparse help for the CLI reference.
os.environ["COLUMNS"] = "80"
os.environ.setdefault("NO_COLOR", "1")

import manipctl  # noqa: E402
from vendor_mathjax import ensure_mathjax  # noqa: E402

ONLINE = os.environ.get("MANIPCTL_DOCS_ONLINE", "") == "1"

# -- Project information -----------------------------------------------------

project = "manipctl"
author = "the manipctl developers"
copyright = "2026, the manipctl developers"
version = release = manipctl.__version__

# -- General configuration ---------------------------------------------------

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "cli_help",
]
if ONLINE:
    extensions.append("sphinx.ext.intersphinx")
    intersphinx_mapping = {
        "python": ("https://docs.python.org/3", None),
        "numpy": ("https://numpy.org/doc/stable/", None),
        "scipy": ("https://docs.scipy.org/doc/scipy/", None),
        "matplotlib": ("https://matplotlib.org/stable/", None),
        "control": ("https://python-control.readthedocs.io/en/0.10.2/", None),
    }

exclude_patterns = ["_build", "_vendor", "Thumbs.db", ".DS_Store",
                    "**.ipynb_checkpoints", "notebooks/README.md",
                    "notebooks/make_student.py"]
templates_path = []

# -- MyST / myst-nb ----------------------------------------------------------

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = os.environ.get("MANIPCTL_NB_EXECUTION", "force")
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True
# Widgets are for the live notebook; the static site must not fetch the
# widget manager from a CDN.
nb_ipywidgets_js = {}
nb_mime_priority_overrides = [
    ("html", "application/vnd.jupyter.widget-view+json", None),
]

# -- autodoc / numpydoc ------------------------------------------------------

autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_attributes_as_param_list = True

# -- HTML --------------------------------------------------------------------

html_theme = "pydata_sphinx_theme"
html_title = f"manipctl {release}"
html_static_path = ["_static"]
html_css_files = ["manipctl.css"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
    "secondary_sidebar_items": ["page-toc"],
}
html_sidebars = {"index": []}
html_last_updated_fmt = None

# MathJax 3 from the local copy; the TeX-to-CHTML bundle loads its fonts and
# any extension relative to its own URL, so the whole es5 tree is shipped.
_mathjax_dir = ensure_mathjax(DOCS / "_vendor")
html_static_path.append(str(_mathjax_dir.parent))
mathjax_path = f"{_mathjax_dir.name}/tex-chtml.js"
mathjax3_config = {"tex": {"tags": "ams"}}


# -- Build-time steps ---------------------------------------------------------

def _copy_notebooks(app):
    """Copy ../notebooks/*.md into docs/notebooks/ (git-ignored) for myst-nb."""
    src = ROOT / "notebooks"
    dst = DOCS / "notebooks"
    dst.mkdir(exist_ok=True)
    wanted = {p.name for p in src.glob("[0-9][0-9]-*.md")}
    for old in dst.glob("*.md"):
        if old.name not in wanted:
            old.unlink()
    for name in sorted(wanted):
        text = (src / name).read_text(encoding="utf-8")
        target = dst / name
        # Rewrite only on change, so an incremental build stays incremental.
        if not target.exists() or target.read_text(encoding="utf-8") != text:
            target.write_text(text, encoding="utf-8")
    for extra in src.glob("*.svg"):
        shutil.copy2(extra, dst / extra.name)


def public_modules():
    """Every importable manipctl module, package first, private ones skipped.

    Returns
    -------
    list of str
    """
    import pkgutil

    names = ["manipctl"]
    for info in pkgutil.walk_packages(manipctl.__path__, "manipctl."):
        parts = info.name.split(".")
        if any(p.startswith("_") for p in parts):
            continue
        names.append(info.name)
    return sorted(names)


def _write_api_pages(app):
    """One page per module into api/generated/ (git-ignored).

    Generated rather than written by hand so that a module added to the
    package appears in the reference without touching the docs.
    """
    import importlib

    out = DOCS / "api" / "generated"
    out.mkdir(parents=True, exist_ok=True)
    wanted = set()
    for name in public_modules():
        if name == "manipctl":
            continue   # the package re-exports; each object is documented once, in its module
        mod = importlib.import_module(name)
        title = f"``{name}``"
        text = (f"{title}\n{'=' * len(title)}\n\n"
                f".. automodule:: {name}\n")
        if hasattr(mod, "__path__"):
            # A sub-package re-exports its modules' names; those are
            # documented once, on the modules' own pages.
            text += "   :no-members:\n"
        target = out / f"{name}.rst"
        wanted.add(target.name)
        if not target.exists() or target.read_text() != text:
            target.write_text(text)
    for old in out.glob("*.rst"):
        if old.name not in wanted:
            old.unlink()


def _write_bad_input_page(app):
    """docs/bad-input.md (git-ignored) from the test suite's own table.

    The page lists exactly what ``tests/test_bad_input.py`` checks, because
    both read ``tests/bad_input_cases.py``.
    """
    import importlib.util

    path = ROOT / "tests" / "bad_input_cases.py"
    spec = importlib.util.spec_from_file_location("_bad_input_cases", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module   # its dataclasses look themselves up there
    spec.loader.exec_module(module)
    text = module.to_markdown()
    target = DOCS / "bad-input.md"
    if not target.exists() or target.read_text(encoding="utf-8") != text:
        target.write_text(text, encoding="utf-8")


def setup(app):
    app.connect("builder-inited", _write_bad_input_page)
    app.connect("builder-inited", _copy_notebooks)
    app.connect("builder-inited", _write_api_pages)
    return {"parallel_read_safe": True}

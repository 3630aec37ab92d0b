"""The course's front matter and install line against what they describe.

Each test reads a statement of the docs (the ``course`` extra, the
glossary, the syllabus, the README) and checks it against its source of
truth (the lessons' imports and the installed packages' metadata, the law
registry, the lesson files), so that the statement cannot drift.
"""

from __future__ import annotations

import ast
import functools
import importlib.metadata as md
import io
import re
import subprocess
import sys
from pathlib import Path

import pytest
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

import manipctl as mc
from manipctl._toml import read_file

ROOT = Path(__file__).resolve().parent.parent
LESSONS = sorted((ROOT / "notebooks").glob("[0-9][0-9]-*.md"))
PYPROJECT = read_file(ROOT / "pyproject.toml", "pyproject.toml")["project"]
SELF = canonicalize_name(PYPROJECT["name"])


def builtin_laws():
    """The laws manipctl itself registers (not ones a test or plug-in adds)."""
    return [law for law in mc.available_laws()
            if law.torque.__module__.startswith("manipctl.laws.")]


# ---------------------------------------------------------------------------
# Which distributions an extra brings, and which the lessons import
# ---------------------------------------------------------------------------

def _requirements_of(extra):
    """The project's core dependencies plus those of `extra` (self-references resolved)."""
    reqs, seen, todo = list(PYPROJECT["dependencies"]), set(), [extra]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for text in PYPROJECT["optional-dependencies"][name]:
            req = Requirement(text)
            if canonicalize_name(req.name) == SELF:
                todo.extend(req.extras)
            else:
                reqs.append(text)
    return reqs


@functools.lru_cache(maxsize=None)
def _closure(requirements):
    return frozenset(distribution_closure(requirements))


@functools.lru_cache(maxsize=None)
def _providers():
    return md.packages_distributions()


def distribution_closure(requirements):
    """Every distribution that installing `requirements` brings, by the installed metadata.

    Markers are evaluated for this interpreter (and for the extras asked
    of each distribution), as pip would.

    Returns
    -------
    set of str
        Canonical distribution names.

    Raises
    ------
    AssertionError
        If a required distribution is not installed here: its own
        requirements cannot be read then.
    """
    env = default_environment()
    found, todo = set(), [(Requirement(r), "") for r in requirements]
    while todo:
        req, extra = todo.pop()
        if req.marker is not None and not req.marker.evaluate({**env, "extra": extra}):
            continue
        name = canonicalize_name(req.name)
        new_extras = [e for e in req.extras if (name, e) not in found] or (
            [""] if name not in found else [])
        found.add(name)
        for e in req.extras:
            found.add((name, e))
        if not new_extras:
            continue
        try:
            requires = md.requires(req.name) or []
        except md.PackageNotFoundError:
            raise AssertionError(f"{req.name} is required but not installed here, "
                                 "so its own requirements cannot be checked") from None
        for text in requires:
            for e in new_extras:
                todo.append((Requirement(text), e))
    return {x for x in found if isinstance(x, str)}


def _optional_import_lines(tree):
    """Line numbers of imports that are optional by design.

    An import in a ``try`` whose handler catches ImportError (or in that
    handler: ``tomllib`` or else ``tomli``) may fail without harm.
    """
    lines = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.Try):
            continue
        names = set()
        for h in node.handlers:
            for t in ([h.type] if not isinstance(h.type, ast.Tuple) else h.type.elts):
                if isinstance(t, ast.Name):
                    names.add(t.id)
        if names & {"ImportError", "ModuleNotFoundError"}:
            for part in node.body + [n for h in node.handlers for n in h.body]:
                for sub in ast.walk(part):
                    if isinstance(sub, (ast.Import, ast.ImportFrom)):
                        lines.add(sub.lineno)
    return lines


def imported_modules(source):
    """Absolute module names imported anywhere in `source` (function bodies too).

    IPython's ``%``/``!`` lines are dropped; ``%matplotlib inline`` needs
    the ``matplotlib_inline`` backend.  Optional imports (see
    :func:`_optional_import_lines`) are left out.
    """
    lines = source.splitlines()
    out = set()
    if any(re.match(r"\s*%matplotlib\s+inline", ln) for ln in lines):
        out.add("matplotlib_inline")
    code = "\n".join("" if ln.lstrip().startswith(("%", "!")) else ln for ln in lines)
    tree = ast.parse(code)
    optional = _optional_import_lines(tree)
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in optional:
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
            # `from manipctl import linear` imports the module manipctl.linear
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


def _manipctl_file(module):
    base = ROOT.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


@functools.lru_cache(maxsize=None)
def _package_module_imports(module):
    """Modules the package's `module` imports (absolute names), relative ones resolved."""
    path = _manipctl_file(module)
    if path is None:
        return ()
    src = path.read_text(encoding="utf-8")
    found = list(imported_modules(src))
    pkg = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = pkg.rsplit(".", node.level - 1)[0] if node.level > 1 else pkg
            target = f"{base}.{node.module}" if node.module else base
            found.append(target)
            found.extend(f"{target}.{a.name}" for a in node.names)
    return tuple(found)


def third_party_imports(sources):
    """Top-level modules outside the standard library that `sources` need.

    The package's own modules are followed (every import of every module a
    source imports, recursively), since a lesson calling ``run_grid`` needs
    what ``manipctl.grid.run`` imports inside its functions.
    """
    todo = [m for s in sources for m in imported_modules(s)]
    seen, out = set(), set()
    while todo:
        module = todo.pop()
        if module in seen:
            continue
        seen.add(module)
        top = module.split(".")[0]
        if top == "manipctl":
            todo.extend(_package_module_imports(module))
            continue
        if top not in sys.stdlib_module_names and top != "__future__":
            out.add(top)
    return out


def uncovered(sources, requirements):
    """Modules `sources` import that no distribution of `requirements` provides."""
    provided = _providers()
    closure = _closure(tuple(requirements))
    missing = {}
    for module in sorted(third_party_imports(sources)):
        dists = {canonicalize_name(d) for d in provided.get(module, [])}
        if not dists & closure:
            missing[module] = sorted(dists) or ["(no installed distribution provides it)"]
    return missing


def _lesson_code(path):
    import jupytext

    return "\n".join(c.source for c in jupytext.read(path).cells if c.cell_type == "code")


@pytest.fixture(scope="module")
def lesson_sources():
    pytest.importorskip("jupytext")
    return {p.name: _lesson_code(p) for p in LESSONS}


# Conservative on purpose: a lesson that imports manipctl is taken to need
# every module the package imports anywhere (function bodies included), since
# it can reach any of them without an import of its own (engine="fast" needs
# numba; run_grid needs dask).
@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.stem)
def test_course_extra_satisfies_every_import_of_the_lesson(path, lesson_sources):
    missing = uncovered([lesson_sources[path.name]], _requirements_of("course"))
    assert not missing, (f"{path.name} imports modules that `pip install .[course]` "
                         f"does not bring: {missing}")


def test_docs_extra_can_execute_the_lessons_and_build(lesson_sources):
    # The docs build executes every lesson, with docs/conf.py, its extensions
    # (docs/_ext, the ones named in `extensions`) and the course editions.
    sources = list(lesson_sources.values())
    for path in [ROOT / "docs" / "conf.py", ROOT / "manipctl" / "course" / "__init__.py",
                 *sorted((ROOT / "docs" / "_ext").glob("*.py"))]:
        sources.append(path.read_text(encoding="utf-8"))
    conf = ast.parse((ROOT / "docs" / "conf.py").read_text(encoding="utf-8"))
    local = {p.stem for p in (ROOT / "docs" / "_ext").glob("*.py")}
    for node in ast.walk(conf):
        if isinstance(node, ast.Assign) and any(
                getattr(t, "id", None) == "extensions" for t in node.targets):
            names = [e.value for e in node.value.elts]
            sources.append("\n".join(f"import {n}" for n in names
                                     if n.split(".")[0] not in local))
    for line in ("import jupyter_client", "import nbclient", "import nbformat"):
        sources.append(line)                      # nbstore's executor
    missing = uncovered(sources, _requirements_of("docs"))
    local_missing = {m: d for m, d in missing.items() if m not in local}
    assert not local_missing, f"`pip install .[docs]` lacks: {local_missing}"


def test_the_checker_finds_what_the_old_extras_lacked(lesson_sources):
    # Regression (issue 27): the `notebooks` extra, and the docs extra as it
    # was, could not run lesson 10 (it imports `distributed`).
    lesson10 = [lesson_sources[p.name] for p in LESSONS if p.name.startswith("10-")]
    assert "distributed" in uncovered(lesson10, _requirements_of("notebooks"))
    old_docs = list(PYPROJECT["dependencies"]) + [
        "sphinx>=7", "myst-nb>=1.0", "pydata-sphinx-theme>=0.15", "sphinx-design>=0.5",
        "sphinx-togglebutton>=0.3", "numpydoc>=1.6", "jupytext>=1.15", "ipykernel",
        "ipywidgets>=8"]
    assert "distributed" in uncovered(lesson10, old_docs)


def test_import_scanner_follows_the_package_and_skips_optional_imports():
    # manipctl.grid.run imports dask inside a function; _toml imports tomli
    # only where tomllib is missing.
    found = third_party_imports(["from manipctl.grid.run import run_grid\n"
                                 "import manipctl._toml\n"])
    assert "dask" in found
    assert "tomli" not in found
    assert imported_modules("%matplotlib inline\nimport numpy as np\n") == {
        "matplotlib_inline", "numpy"}


# ---------------------------------------------------------------------------
# The glossary, the syllabus, the README
# ---------------------------------------------------------------------------

GLOSSARY = ROOT / "docs" / "course" / "glossary.md"
SYLLABUS = ROOT / "docs" / "course" / "syllabus.md"


def glossary_gains():
    """{(law, gain): unit} from the glossary's table of gains."""
    rows = {}
    for m in re.finditer(r"^\| `([a-z-]+)` \| `(\w+)` \| [^|]+ \| ([^|]+) \|",
                         GLOSSARY.read_text(encoding="utf-8"), re.M):
        key = (m.group(1), m.group(2))
        assert key not in rows, f"glossary lists {key} twice"
        rows[key] = m.group(3).strip()
    return rows


def test_glossary_has_every_gain_of_every_law_with_the_laws_unit():
    rows = glossary_gains()
    wanted = set()
    for law in builtin_laws():
        for gain in law.default_gains:
            wanted.add((law.name, gain))
            assert (law.name, gain) in rows, f"the glossary lacks {law.name} {gain}"
            unit = rows[law.name, gain]
            if gain in law.units:
                # the glossary derives each unit from the law's equation; the
                # law declares its own: two derivations that must agree
                assert unit == law.units[gain], (law.name, gain, unit, law.units[gain])
            else:
                assert unit.startswith("—"), \
                    f"{law.name} {gain} declares no unit; the glossary says {unit!r}"
    assert set(rows) == wanted, f"glossary rows of no law: {set(rows) - wanted}"


def test_glossary_kd_has_three_units_as_the_issue_says():
    rows = glossary_gains()
    assert (rows["inverse-dynamics", "kd"], rows["lyapunov", "kd"],
            rows["discontinuous", "kd"]) == ("1/s", "N m s/rad", "N m")


def syllabus_rows():
    out = []
    for m in re.finditer(r"^\| (\d+) \| \{doc\}`\.\./notebooks/([^`]+)` \|.*\| (\d+) min \| "
                         r"(core|optional) \|", SYLLABUS.read_text(encoding="utf-8"), re.M):
        out.append((int(m.group(1)), m.group(2), int(m.group(3)), m.group(4)))
    return out


def test_syllabus_lists_every_lesson_once_in_order():
    rows = syllabus_rows()
    assert [r[1] for r in rows] == [p.stem for p in LESSONS]
    assert [r[0] for r in rows] == [int(p.name[:2]) for p in LESSONS]


def test_syllabus_core_and_optional_parts_and_their_totals():
    rows = syllabus_rows()
    # lessons 8-10 are the software topics (issue 27), 11 the real robot
    # (issue 24), 12 the effects (issue 25), 13 tuning (issue 26): optional
    assert {r[0] for r in rows if r[3] == "optional"} == {8, 9, 10, 11, 12, 13}
    text = SYLLABUS.read_text(encoding="utf-8")
    m = re.search(r"core part takes about ([\d.]+) hours, the optional part ([\d.]+) hours",
                  text)
    assert m, "the syllabus states the time of each part"
    core = sum(r[2] for r in rows if r[3] == "core") / 60
    optional = sum(r[2] for r in rows if r[3] == "optional") / 60
    assert (float(m.group(1)), float(m.group(2))) == (core, optional)


def test_readme_controller_list_and_gains_are_the_registry():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    m = re.search(r"`--law NAME`, one of the registered laws (.*?), or `FILE\.py:NAME`",
                  text, re.S)
    assert m, "the README lists the laws --law takes"
    listed = re.findall(r"`([a-z-]+)`", m.group(1))
    assert listed == [law.name for law in builtin_laws()]
    g = re.search(r"`--gains k=v\[,k=v\.\.\.\]`\s*\((.*?)\), `--engine", text, re.S)
    assert g, "the README lists each law's gains"
    gains = dict(re.findall(r"([a-z-]+) `([a-z,]+)`", g.group(1)))
    assert gains == {law.name: ",".join(law.default_gains) for law in builtin_laws()}


@pytest.mark.parametrize("page", ["README.md", "notebooks/README.md", "docs/getting-started.md",
                                  "docs/install.md", "docs/course/teaching.md",
                                  "docs/course/index.md"])
def test_every_page_gives_the_same_install_line(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    assert re.search(r'pip install (-e )?"\.\[course\]"', text), page
    # the lines that failed at lesson 10 (issue 27) are gone
    for stale in ('".[notebooks]"', '".[test,docs,notebooks]"'):
        assert f"pip install -e {stale}" not in text and f"pip install {stale}" not in text


# ---------------------------------------------------------------------------
# Sliders that keep up
# ---------------------------------------------------------------------------

def _slider_problems(source):
    """Sliders that update on every pixel, and simulations not on the fast engine."""
    tree = ast.parse("\n".join("" if ln.lstrip().startswith("%") else ln
                               for ln in source.splitlines()))
    quiet = set()       # names bound to dict(continuous_update=False, ...)
    for node in ast.walk(tree):
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Call)
                and getattr(node.value.func, "id", None) == "dict"
                and any(k.arg == "continuous_update" and getattr(k.value, "value", 1) is False
                        for k in node.value.keywords)):
            quiet.update(t.id for t in node.targets if isinstance(t, ast.Name))
    problems = []
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    for call in calls:
        name = getattr(call.func, "id", None) or getattr(call.func, "attr", "")
        if name.endswith("Slider"):
            ok = any((k.arg == "continuous_update" and getattr(k.value, "value", 1) is False)
                     or (k.arg is None and getattr(k.value, "id", None) in quiet)
                     for k in call.keywords)
            if not ok:
                problems.append(f"line {call.lineno}: {name} updates while dragged")
        if name == "simulate":
            engine = [k for k in call.keywords if k.arg == "engine"]
            if not engine or getattr(engine[0].value, "value", None) != "fast":
                problems.append(f"line {call.lineno}: simulate not on the fast engine")
    return problems


def _widget_cells(path):
    import jupytext

    return [c.source for c in jupytext.read(path).cells
            if c.cell_type == "code" and "ipywidgets" in c.source]


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.stem)
def test_sliders_that_simulate_update_on_release_on_the_fast_engine(path):
    pytest.importorskip("jupytext")
    for source in _widget_cells(path):
        if "simulate(" in source:
            assert _slider_problems(source) == [], path.name


def test_slider_check_sees_a_slider_that_runs_on_every_pixel():
    old = ("from ipywidgets import FloatSlider, interact\n"
           "@interact(kd=FloatSlider(value=2, min=0.2, max=10))\n"
           "def explore(kd):\n"
           "    r = mc.simulate('lyapunov', {'kd': kd}, t_final=20)\n")
    assert len(_slider_problems(old)) == 2
    new = ("on_release = dict(continuous_update=False)\n"
           "@interact(kd=FloatSlider(value=2, **on_release))\n"
           "def explore(kd):\n"
           "    r = mc.simulate('lyapunov', {'kd': kd}, engine='fast')\n")
    assert _slider_problems(new) == []


# ---------------------------------------------------------------------------
# Progress of the lesson executor
# ---------------------------------------------------------------------------

def test_execute_all_says_which_lesson_runs_and_how_long_it_took(nbstore, tmp_path,
                                                                 monkeypatch):
    # Two lessons to run and one already stored; the worker processes are
    # replaced by a stand-in that "stores" its lesson (or fails), so no
    # kernel starts.
    import nbformat

    lessons = []
    for name in ("01-one.md", "02-two.md", "03-three.md"):
        p = tmp_path / name
        p.write_text(f"# {name}\n", encoding="utf-8")
        lessons.append(p)
    store = tmp_path / "store"
    digest = nbstore._code_digest()
    stored = nbstore.stored_path(lessons[0], store, digest)
    stored.parent.mkdir(parents=True)
    nbformat.write(nbformat.v4.new_notebook(), stored)

    def fake_run(cmd, **kwargs):
        lesson = Path(cmd[-1])
        if lesson.name.startswith("03"):
            return subprocess.CompletedProcess(cmd, 1, "", "boom")
        target = nbstore.stored_path(lesson, store, digest)
        nbformat.write(nbformat.v4.new_notebook(), target)
        return subprocess.CompletedProcess(cmd, 0, f"{target}\n", "")

    monkeypatch.setattr(nbstore.subprocess, "run", fake_run)
    log = io.StringIO()
    results = nbstore.execute_all(lessons, store=store, jobs=1, progress=log)
    lines = log.getvalue().splitlines()
    assert lines[0] == (f"nbstore: executing 2 of 3 lessons, 1 at a time "
                        f"(1 stored already, in {store})")
    assert lines[1:] == [
        "nbstore: 02-two.md: running",
        lines[2], "nbstore: 03-three.md: running", lines[4]]
    assert re.fullmatch(r"nbstore: 02-two\.md: executed in \d+\.\d s", lines[2])
    assert re.fullmatch(r"nbstore: 03-three\.md: FAILED after \d+\.\d s", lines[4])
    assert results[lessons[1]][1] == "" and "boom" in results[lessons[2]][1]

    log = io.StringIO()
    nbstore.execute_all(lessons[:2], store=store, jobs=1, progress=log)
    assert log.getvalue() == f"nbstore: all 2 lessons stored already (in {store}): none to execute\n"


def test_every_extra_that_runs_lessons_keeps_ipykernel_below_7():
    # ipykernel 7 can leave a shell request unread, so a client waits forever
    # on an idle kernel (ipython/ipykernel#1554): the lessons hung on their
    # first run in a fresh `.[course]` venv.  Every extra that brings a kernel
    # must exclude it, whichever way the extra reaches ipykernel.
    for extra in PYPROJECT["optional-dependencies"]:
        pins = [Requirement(t) for t in _requirements_of(extra)
                if canonicalize_name(Requirement(t).name) == "ipykernel"]
        for req in pins:
            assert not req.specifier.contains("7.0.0"), (extra, str(req))
            assert req.specifier.contains("6.31.0"), (extra, str(req))
    assert any(canonicalize_name(Requirement(t).name) == "ipykernel"
               for t in _requirements_of("course"))

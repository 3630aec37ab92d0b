"""The package's layers: nothing imports upward, nothing imports in a circle.

physics (model) < laws < engines (sim, with plots) < analysis (linear,
design, grid) < faces (reproduce, cli) < the top-level package.  Every
import statement of every module is read from its source -- imports inside
functions included (a lazy import is still a dependency) -- and resolved to
the package's own modules.  The checks:

* every module belongs to a listed layer (an unlisted one fails, so a new
  package must be placed);
* no module imports a module of a higher layer;
* within a layer, the modules' imports form no cycle (a cycle hidden behind
  a function-level import is still a cycle);
* no module imports a private name or module (``_x``) of another package:
  what two packages share is public in one place.

The checker runs on any package root, so the tests below also plant an
upward import inside a function and a cycle in a temporary package and see
them caught.
"""

import ast
import pathlib
import textwrap

import pytest

import manipctl

ROOT = pathlib.Path(manipctl.__file__).parent

#: Layer of each top-level module or package of manipctl.
LAYER = {"model": 0, "laws": 1, "sim": 2, "plots": 2, "diagram": 2, "linear": 3, "design": 3,
         "grid": 3, "vocabulary": 3, "reproduce": 4, "cli": 4, "course": 4, "__main__": 5, "": 5}
#: Shared low-level utilities, importable from every layer (they import
#: nothing of the package but each other).
SHARED = {"_validate", "errors", "_compat", "provenance", "_io", "_toml",
          "_cachedir"}

#: Cycles known to remain, each the set of modules of one strongly connected
#: component: none (issue 23 untied the last ones -- plots <-> sim.result by
#: duck-typed plotting, sim.batch/sim.fast/sim.engine by the engine owning
#: the fallback and the warm-up sitting above both).  The parameter stays
#: so that a future exception is listed here, in the open.
KNOWN_CYCLES = []
#: Private cross-package imports known to remain, ``(importing module,
#: private name)``: none.
KNOWN_PRIVATE = set()


def module_key(path, root):
    """``'sim.result'`` for sim/result.py, ``'sim'`` for sim/__init__.py, ``''`` for the root."""
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _exists(root, parts):
    base = root.joinpath(*parts) if parts else root
    if parts and base.with_suffix(".py").is_file():
        return True
    return (base / "__init__.py").is_file()


def imports(path, root, package):
    """``(line, target module key, imported name or None)`` of every import in `path`."""
    key = module_key(path, root)
    is_pkg = path.name == "__init__.py"
    here = key.split(".") if key else []
    pkg = here if is_pkg else here[:-1]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[:len(pkg) - (node.level - 1)] if node.level > 1 else list(pkg)
            elif node.module and node.module.split(".")[0] == package:
                base = []
            else:
                continue
            mod = node.module.split(".") if node.module else []
            if not node.level:
                mod = mod[1:]
            target = base + mod
            for alias in node.names:
                sub = target + [alias.name]
                if alias.name != "*" and _exists(root, sub):
                    yield node.lineno, ".".join(sub), None
                else:
                    yield node.lineno, ".".join(target), alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == package:
                    yield node.lineno, ".".join(parts[1:]), None


def _head(key):
    return key.split(".")[0] if key else ""


def layer_of(key, layers, shared):
    """Layer of a module key: -1 shared, None unlisted."""
    head = _head(key)
    if head in shared:
        return -1
    return layers.get(head)


def _cycles(edges):
    """Strongly connected components with a cycle (Tarjan), as sets of keys."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1 or v in edges.get(v, ()):
                out.append(comp)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def violations(root, package, layers, shared, known_cycles=(), known_private=()):
    """Every breach of the layer rules in the package at `root` (list of str)."""
    root = pathlib.Path(root)
    paths = sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)
    keys = {module_key(p, root) for p in paths}
    bad, edges = [], {}
    for path in paths:
        key = module_key(path, root)
        own = layer_of(key, layers, shared)
        where = str(path.relative_to(root))
        if own is None:
            bad.append(f"{where}: its package {_head(key)!r} is in no layer (list it)")
            continue
        for line, target, name in imports(path, root, package):
            if target not in keys:
                continue  # not a module of the package (a guarded optional import)
            if target == "" and name and name.startswith("__") and name.endswith("__"):
                continue  # the package's metadata (__version__), not its API
            theirs = layer_of(target, layers, shared)
            if theirs is None:
                bad.append(f"{where} line {line}: imports {package}.{target}, "
                           "which is in no layer")
                continue
            if theirs > own:
                bad.append(f"{where} line {line}: layer {own} imports "
                           f"{package}.{target} of layer {theirs}")
            if theirs == own and target != key:
                edges.setdefault(key, set()).add(target)
            if theirs >= 0 and _head(target) != _head(key):
                private = [p for p in target.split(".")[1:] if p.startswith("_")]
                if name and name.startswith("_"):
                    private.append(name)
                private = [p for p in private if (key, p) not in known_private]
                if private:
                    bad.append(f"{where} line {line}: imports the private "
                               f"{', '.join(private)} of {package}.{target} "
                               "(make it public in one place)")
    for comp in _cycles(edges):
        if not any(comp <= set(k) for k in known_cycles):
            bad.append("import cycle: " + " -> ".join(sorted(comp)))
    return bad


# -- the package --------------------------------------------------------------

def test_the_package_keeps_its_layers():
    bad = violations(ROOT, "manipctl", LAYER, SHARED, KNOWN_CYCLES, KNOWN_PRIVATE)
    assert not bad, "\n".join(bad)


def test_the_walk_sees_the_layers():
    keys = {module_key(p, ROOT) for p in ROOT.rglob("*.py")}
    assert {"model.two_link", "laws.base", "sim.engine", "linear.errortf", "cli",
            "design.routh", "plots", ""} <= keys
    # a function-level import is read: SimulationResult.plot imports plots
    targets = {t for _, t, _ in imports(ROOT / "sim" / "result.py", ROOT, "manipctl")}
    assert "plots" in targets


def test_shared_modules_import_nothing_above_them():
    for name in SHARED:
        path = ROOT / f"{name}.py"
        for line, target, what in imports(path, ROOT, "manipctl"):
            if target == "" and what == "__version__":
                continue  # the version, read lazily from the package
            assert _head(target) in SHARED, f"{name}.py line {line} imports {target}"


# -- the checker catches what it must (a planted temporary package) -----------

def _package(tmp_path, files):
    root = tmp_path / "pkg"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text), encoding="utf-8")
    return root


CLEAN = {
    "__init__.py": "from .top import face\n",
    "low/__init__.py": "from .a import f\n",
    "low/a.py": "def f():\n    return 1\n",
    "low/b.py": "from .a import f\n",
    "top/__init__.py": "def face():\n    from ..low import f\n    return f()\n",
}
TEST_LAYERS = {"low": 0, "top": 1, "": 2}


def test_a_clean_package_passes(tmp_path):
    assert violations(_package(tmp_path, CLEAN), "pkg", TEST_LAYERS, set()) == []


def test_an_upward_import_inside_a_function_fails(tmp_path):
    files = dict(CLEAN)
    files["low/b.py"] = "def g():\n    from ..top import face\n    return face()\n"
    bad = violations(_package(tmp_path, files), "pkg", TEST_LAYERS, set())
    assert bad == ["low/b.py line 2: layer 0 imports pkg.top of layer 1"]


def test_a_cycle_fails_even_behind_a_function(tmp_path):
    files = dict(CLEAN)
    files["low/a.py"] = "def f():\n    from .b import g\n    return g()\n"
    files["low/b.py"] = "from .a import f\n\ndef g():\n    return 2\n"
    bad = violations(_package(tmp_path, files), "pkg", TEST_LAYERS, set())
    assert bad == ["import cycle: low.a -> low.b"]
    # listed as known, it passes; a larger cycle containing it does not
    assert violations(_package(tmp_path, files), "pkg", TEST_LAYERS, set(),
                      [{"low.a", "low.b"}]) == []


def test_an_unlisted_package_and_a_private_import_fail(tmp_path):
    files = dict(CLEAN)
    files["extra/__init__.py"] = "x = 1\n"
    files["top/c.py"] = "from ..low.a import _hidden\n"
    bad = violations(_package(tmp_path, files), "pkg", TEST_LAYERS, set())
    assert bad == ["extra/__init__.py: its package 'extra' is in no layer (list it)",
                   "top/c.py line 1: imports the private _hidden of pkg.low.a "
                   "(make it public in one place)"]


@pytest.mark.parametrize("text", ["import pkg.top\n", "from pkg import top\n",
                                  "from pkg.top import face\n"])
def test_absolute_imports_are_read(tmp_path, text):
    files = dict(CLEAN)
    files["low/b.py"] = text
    bad = violations(_package(tmp_path, files), "pkg", TEST_LAYERS, set())
    assert bad == ["low/b.py line 1: layer 0 imports pkg.top of layer 1"]


def test_a_cycle_through_a_subpackage_behind_a_function_fails(tmp_path):
    # the shape of the cycles issue 23 untied: a subpackage's __init__
    # (sim/fast) reaching back, inside a function, to a sibling module of
    # its parent (sim/engine) that imports the subpackage
    files = dict(CLEAN)
    files["low/sub/__init__.py"] = ("def g():\n    from ..a import f\n"
                                    "    return f()\n")
    files["low/a.py"] = ("def f():\n    return 1\n\n\ndef h():\n"
                         "    from .sub import g\n    return g()\n")
    bad = violations(_package(tmp_path, files), "pkg", TEST_LAYERS, set())
    assert bad == ["import cycle: low.a -> low.sub"]

"""The package's layers: nothing imports upward.

physics (model) < laws < engines (sim) < analysis (linear, design) < faces
(reproduce, cli).  Every import statement of every module is read from its
source, including imports inside functions (a lazy import is still a
dependency), and resolved to the package's own modules.
"""

import ast
import pathlib

import pytest

import manipctl

ROOT = pathlib.Path(manipctl.__file__).parent
LAYER = {"model": 0, "laws": 1, "sim": 2, "linear": 3, "design": 3,
         "grid": 3, "reproduce": 4, "cli": 4}
# modules outside the layers: shared utilities used from below, and the
# top-level package (which re-exports everything) and plots (a face of sim
# results used by SimulationResult.plot)
SHARED = {"_validate", "errors", "_compat", "provenance", "_io", "_toml"}


def _layer(parts):
    if not parts:
        return None
    head = parts[0]
    if head in SHARED:
        return -1
    return LAYER.get(head)


def _imports(path):
    rel = path.relative_to(ROOT).with_suffix("")
    pkg = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[:len(pkg) - (node.level - 1)] if node.level > 1 else pkg
                target = base + (node.module.split(".") if node.module else [])
                if node.module is None:
                    for alias in node.names:
                        yield node.lineno, target + [alias.name]
                    continue
                yield node.lineno, target
            elif node.module and node.module.split(".")[0] == "manipctl":
                yield node.lineno, node.module.split(".")[1:]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "manipctl":
                    yield node.lineno, parts[1:]


MODULES = sorted(p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(ROOT)))
def test_nothing_imports_upward(path):
    rel = path.relative_to(ROOT)
    own = _layer(list(rel.with_suffix("").parts))
    if own is None or own < 0:
        return
    bad = [f"line {line}: imports manipctl.{'.'.join(target)}"
           for line, target in _imports(path)
           if (_layer(target) or 0) > own]
    assert not bad, f"{rel} is in layer {own}: " + "; ".join(bad)


def test_the_walk_sees_the_layers():
    names = {str(p.relative_to(ROOT)) for p in MODULES}
    assert {"model/two_link.py", "laws/base.py", "sim/engine.py",
            "linear/errortf.py", "cli/__init__.py"} <= names

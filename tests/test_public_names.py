"""Every name a module exports in ``__all__`` exists (``from M import *`` works).

Regression: ``manipctl.sim.batch`` still listed ``stability_map``,
``StabilityMap`` and ``plot_stability_map`` after they moved to
``manipctl.design.stability_map``, so a star import of it raised
AttributeError.
"""

import importlib
import pkgutil

import pytest

import manipctl

# _template is the text of generated code (not importable on its own);
# __main__ runs the command line.
MODULES = sorted(m.name for m in pkgutil.walk_packages(manipctl.__path__, "manipctl.")
                 if not m.name.endswith(("._template", ".__main__")))


@pytest.mark.parametrize("name", MODULES)
def test_every_exported_name_exists(name):
    module = importlib.import_module(name)
    missing = [n for n in getattr(module, "__all__", ()) if not hasattr(module, n)]
    assert not missing, f"{name}.__all__ names what it lacks: {missing}"


def test_the_walk_finds_the_modules():
    assert {"manipctl.sim.batch", "manipctl.design.stability_map",
            "manipctl.sim.fast._codegen"} <= set(MODULES)

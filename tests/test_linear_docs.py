"""Meta-tests of manipctl.linear and manipctl.cli.linear documentation."""

import inspect
import re

import pytest

import manipctl.cli.linear as cli_linear
import manipctl.linear as linear
from manipctl.linear import (anyarm, checks, errortf, friction, frozen,
                             lawmodel, sampled, saturation)

MODULES = [errortf, frozen, checks, lawmodel, anyarm, saturation, friction]


def _section(doc, name):
    m = re.search(rf"^\s*{name}\n\s*-{{3,}}\n(.*?)(?=^\s*\w[\w ]*\n\s*-{{3,}}\n|\Z)",
                  doc, re.S | re.M)
    return m.group(1) if m else None


def _documented(section):
    names = set()
    for line in section.splitlines():
        if not line.strip() or line.startswith(" " * 8):
            continue
        head = line.split(" : ")[0].strip()
        for part in head.split(","):
            names.add(part.strip())
    return names


def _public_callables():
    items = []
    for mod in MODULES + [sampled, cli_linear]:
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isfunction(obj):
                items.append((f"{mod.__name__}.{name}", obj))
            elif inspect.isclass(obj):
                for mname, meth in vars(obj).items():
                    if inspect.isfunction(meth) and not mname.startswith("_"):
                        items.append((f"{mod.__name__}.{name}.{mname}", meth))
    return items


@pytest.mark.parametrize("qualname, func", _public_callables(),
                         ids=lambda x: x if isinstance(x, str) else "")
def test_every_parameter_documented(qualname, func):
    doc = inspect.getdoc(func)
    assert doc, f"{qualname} has no docstring"
    params = [p for p in inspect.signature(func).parameters.values()
              if p.name not in ("self", "cls")]
    if params:
        sec = _section(doc, "Parameters")
        assert sec is not None, f"{qualname}: no Parameters section"
        documented = _documented(sec)
        for p in params:
            name = {p.VAR_POSITIONAL: "*" + p.name,
                    p.VAR_KEYWORD: "**" + p.name}.get(p.kind, p.name)
            assert name in documented, f"{qualname}: {name} undocumented"
    assert _section(doc, "Returns") is not None or isinstance(
        inspect.getattr_static(func, "__isabstractmethod__", None), bool), \
        f"{qualname}: no Returns section"


@pytest.mark.parametrize("mod", MODULES, ids=lambda m: m.__name__)
def test_module_functions_have_notes_and_examples(mod):
    for name in mod.__all__:
        obj = getattr(mod, name)
        if inspect.isfunction(obj):
            doc = inspect.getdoc(obj)
            assert _section(doc, "Notes") is not None, f"{name}: no Notes"
            assert _section(doc, "Examples") is not None, \
                f"{name}: no Examples"


def test_all_is_complete():
    assert set(linear.__all__) == set(errortf.__all__) | set(
        frozen.__all__) | set(checks.__all__) | set(lawmodel.__all__) | set(
        anyarm.__all__) | set(sampled.__all__) | set(saturation.__all__) | set(
        friction.__all__)
    for name in linear.__all__:
        assert hasattr(linear, name)


# the doctests of these modules run with every public module's in
# tests/test_doc_references.py

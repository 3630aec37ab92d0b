"""Arms and references from plain settings mean the same run everywhere.

The command line (``--arm``, ``--reference``) and the sweep's grid files
describe arms and references with the same settings; both are built by
:mod:`manipctl.model.spec`.  These tests hold the two faces against each
other and against the defaults the docs state (Table I, eq. 22).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import manipctl as mc
from manipctl.cli.options import parse_arm, parse_reference
from manipctl.grid.config import _objects, parse_config
from manipctl.model.spec import build_arm, build_reference


def _grid(fixed, links=2):
    text = f'law = "inverse-dynamics"\n[fixed]\nlinks = {links}\n{fixed}\n' \
           '[grid]\nkp = [21.0]\n'
    return parse_config(text)


def _same_reference(a, b, n):
    t = np.linspace(0.0, 3.0, 31)
    for x, y in zip(a.sample(t), b.sample(t)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


@pytest.mark.parametrize("cli, toml", [
    ("quintic", '[fixed.reference]\nkind = "quintic"'),
    ("quintic:duration=3", '[fixed.reference]\nkind = "quintic"\nduration = 3.0'),
    ("setpoint", '[fixed.reference]\nkind = "setpoint"'),
    ("sinusoid:omega=2/2", '[fixed.reference]\nkind = "sinusoid"\nomega = [2.0, 2.0]'),
])
def test_a_reference_from_the_cli_equals_the_same_one_from_a_grid(cli, toml):
    kind, params = parse_reference(cli, 2)
    from_cli = build_reference(kind, params, 2)
    from_grid = _objects(_grid(toml))[2]
    _same_reference(from_cli, from_grid, 2)


def test_quintic_defaults_are_the_documented_ones():
    ref = build_reference("quintic", {}, 3)
    qd, dqd, ddqd = (np.asarray(v) for v in ref.sample([0.0, 2.0]))
    np.testing.assert_allclose(qd[:, 0], 0.0)
    np.testing.assert_allclose(qd[:, 1], [math.pi / 2, 0.0, 0.0])  # end at 2 s
    np.testing.assert_allclose(dqd[:, 1], 0.0, atol=1e-12)


def test_an_arm_from_the_cli_equals_the_same_one_from_a_grid():
    from_cli = build_arm(parse_arm("m=2,lc2=0.3,g=9.7", 2), 2)
    from_grid = _objects(_grid('[fixed.arm]\nm = 2.0\nlc2 = 0.3\ng = 9.7'))[0]
    assert from_cli == from_grid == mc.ArmParams(m1=2, m2=2, lc2=0.3, g=9.7)


def test_a_three_link_arm_from_settings_is_the_planar_arm():
    arm = build_arm({"masses": [1.0, 2.0, 3.0]}, 3)
    ref = mc.planar_arm(3, masses=[1.0, 2.0, 3.0])
    q = np.array([0.1, -0.4, 0.7])
    np.testing.assert_allclose(arm.mass(q), ref.mass(q), rtol=0, atol=0)


@pytest.mark.parametrize("params, kind, match", [
    ({"masses": [1.0]}, None, "2 numbers expected"),
    ({"mass": [1.0, 1.0]}, None, "unknown arm settings"),
    ({}, "spiral", "unknown reference kind"),
    ({"omega": [1.0, 1.0]}, "setpoint", "not parameters of a setpoint"),
])
def test_bad_settings_are_named(params, kind, match):
    with pytest.raises(ValueError, match=match):
        if kind is None:
            build_arm(params, 2)
        else:
            build_reference(kind, params, 2)

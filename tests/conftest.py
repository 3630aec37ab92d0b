"""Shared fixtures: a seeded RNG and general (never q = 0) configurations."""

import os

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import manipctl as mc  # noqa: E402


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture
def nominal():
    return mc.ArmParams()


def general_states(n, seed=7):
    """`n` random arm states (q, dq) away from the special point q = 0."""
    r = np.random.default_rng(seed)
    q = r.uniform(-np.pi, np.pi, size=(n, 2))
    dq = r.uniform(-3.0, 3.0, size=(n, 2))
    return list(zip(q, dq))


IN_CI = os.environ.get("CI", "").lower() == "true"

"""Reference generators: analytic derivatives against finite differences."""

import math

import numpy as np
import pytest

import manipctl as mc

REFERENCES = [
    mc.paper_reference(),
    mc.Sinusoid(amplitude=(0.3, 1.2), omega=(2.0, 0.5), phase=(0.1, -0.4),
                offset=(0.2, -0.3)),
    mc.SetPoint((math.pi / 2, 0.0)),
    mc.QuinticMove(start=(0.1, -0.2), end=(1.0, 0.7), duration=1.5, t0=0.5),
]


@pytest.mark.parametrize("ref", REFERENCES, ids=type)
@pytest.mark.parametrize("t", [0.0, 0.37, 1.1, 1.9, 4.2])
def test_derivatives_match_finite_differences(ref, t):
    h = 1e-5
    qd, dqd, ddqd = (np.array(v) for v in ref.evaluate(t))
    qp, dqp, _ = (np.array(v) for v in ref.evaluate(t + h))
    qm, dqm, _ = (np.array(v) for v in ref.evaluate(t - h))
    np.testing.assert_allclose(dqd, (qp - qm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(ddqd, (dqp - dqm) / (2 * h), atol=1e-6)


def test_paper_reference_is_eq22():
    for t in (0.0, 0.8, 3.0):
        qd, _, _ = mc.paper_reference().evaluate(t)
        np.testing.assert_allclose(qd, [0.5 * math.sin(t), 0.5 * math.cos(t)],
                                   atol=1e-15)
    assert mc.paper_reference().period == pytest.approx(2 * math.pi)


def test_quintic_rest_to_rest():
    ref = mc.QuinticMove(start=(0.0, 1.0), end=(2.0, -1.0), duration=2.0)
    for t in (0.0, -1.0):
        qd, dqd, ddqd = ref.evaluate(t)
        assert qd == (0.0, 1.0) and dqd == (0.0, 0.0) and ddqd == (0.0, 0.0)
    qd, dqd, ddqd = ref.evaluate(2.0)
    np.testing.assert_allclose(qd, (2.0, -1.0))
    np.testing.assert_allclose(dqd, 0, atol=1e-15)
    # midpoint: half way, peak speed 15/8 * distance / duration
    qd, dqd, _ = ref.evaluate(1.0)
    np.testing.assert_allclose(qd, (1.0, 0.0))
    np.testing.assert_allclose(dqd, (15 / 8 * 2 / 2, -15 / 8 * 2 / 2))


def test_sample_shapes():
    qd, dqd, ddqd = mc.paper_reference().sample(np.linspace(0, 1, 7))
    assert qd.shape == dqd.shape == ddqd.shape == (2, 7)


@pytest.mark.parametrize("make, exc, phrase", [
    (lambda: mc.QuinticMove(start=(1.0,), end=(0.0, 0.0)), ValueError,
     "lengths must match"),
    (lambda: mc.SetPoint((1.0, float("nan"))), ValueError, "finite"),
    (lambda: mc.Sinusoid(omega=(-1.0, 1.0)), ValueError, "non-negative"),
    (lambda: mc.QuinticMove(duration=0.0), ValueError, "positive"),
    (lambda: mc.QuinticMove(duration="1"), TypeError, "real number"),
    (lambda: mc.SetPoint("ab"), TypeError, "2 real numbers"),
])
def test_bad_references(make, exc, phrase):
    with pytest.raises(exc, match=phrase):
        make()


@pytest.mark.parametrize("ref", REFERENCES, ids=type)
def test_vectorised_sample_equals_pointwise(ref):
    t = np.linspace(0, 5, 57)
    got = ref.sample(t)
    expected = [np.array([ref.evaluate(ti)[k] for ti in t]).T for k in range(3)]
    for g, e in zip(got, expected):
        np.testing.assert_allclose(g, e, rtol=1e-14, atol=1e-15)


def test_paper_reference_extends_eq22_to_n_joints():
    t = np.linspace(0.0, 7.0, 29)
    for n in (1, 2, 3, 5):
        qd, dqd, ddqd = mc.paper_reference(n).sample(t)
        for i in range(n):
            np.testing.assert_allclose(qd[i], 0.5 * np.sin(t + i * np.pi / 2),
                                       atol=1e-15)
            np.testing.assert_allclose(dqd[i], 0.5 * np.cos(t + i * np.pi / 2),
                                       atol=1e-15)
            np.testing.assert_allclose(ddqd[i], -qd[i], atol=1e-15)
    two = mc.paper_reference(2).sample(t)[0]
    np.testing.assert_allclose(two, [0.5 * np.sin(t), 0.5 * np.cos(t)], atol=1e-15)
    assert mc.paper_reference(3).period == pytest.approx(2 * np.pi)


def test_three_joint_references_evaluate_like_their_samples():
    refs = [mc.SetPoint((0.1, -0.2, 0.3)),
            mc.QuinticMove(start=(0, 0, 0), end=(1.0, -0.5, 0.25), duration=2.0),
            mc.Sinusoid(amplitude=(0.1, 0.2, 0.3), omega=(1, 2, 3),
                        phase=(0, 1, 2), offset=(0, 0, 0.1))]
    t = np.array([0.0, 0.3, 1.1, 2.5])
    for ref in refs:
        assert ref.n == 3
        sampled = ref.sample(t)
        for j, tj in enumerate(t):
            for k, part in enumerate(ref.evaluate(tj)):
                np.testing.assert_allclose(sampled[k][:, j], part, atol=1e-14)

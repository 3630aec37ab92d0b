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


def test_one_set_of_reference_formulas_for_every_engine():
    """evaluate() and the compiled engine call the same plain-float functions."""
    import inspect
    import math

    from manipctl.model import reference as refmod
    from manipctl.sim.fast import _kernels

    # the compiled kernel has no formula of its own: it calls the model's
    import re
    src = inspect.getsource(_kernels.reference)
    assert not re.search(r"\b(sin|cos)\(|\*\*", src)
    assert "sinusoid_terms(" in src and "quintic_terms(" in src
    assert _kernels.sinusoid_terms is refmod.sinusoid_terms
    assert _kernels.quintic_terms is refmod.quintic_terms
    # the formulas themselves, against closed forms
    a, w, ph, off, t = 0.3, 2.0, 0.4, -0.1, 0.7
    q, dq, ddq = refmod.sinusoid_terms(a, w, ph, off, t)
    assert q == pytest.approx(off + a * math.sin(w * t + ph), abs=1e-15)
    assert dq == pytest.approx(a * w * math.cos(w * t + ph), abs=1e-15)
    assert ddq == pytest.approx(-a * w * w * math.sin(w * t + ph), abs=1e-15)
    for t, expect in ((0.0, (0.2, 0.0, 0.0)), (0.5, (0.2, 0.0, 0.0)),
                      (1.75, (0.7, 0.75, 0.0)), (3.0, (1.2, 0.0, 0.0)),
                      (9.0, (1.2, 0.0, 0.0))):
        # start 0.2, end 1.2, duration 2.5, t0 0.5: mid-move at t = 1.75
        got = refmod.quintic_terms(0.2, 1.2, 2.5, 0.5, t)
        np.testing.assert_allclose(got, expect, atol=1e-15)
    # and the compiled kernel gives evaluate()'s numbers
    from manipctl.model.reference import QuinticMove, Sinusoid
    from manipctl.sim import fast
    for ref in (Sinusoid((0.3, 0.2, 0.1), (2.0, 0.5, 1.0), (0.1, 0.4, 0.0),
                         (0.2, -0.1, 0.0)),
                QuinticMove((0.1, 0.2, 0.3), (1.0, -1.0, 0.0), 2.5, 0.5)):
        rk, params = fast._reference_params(ref)
        P = np.asarray(params, dtype=float)
        out = np.zeros((3, 3))
        for t in (0.0, 0.9, 1.7, 4.0):
            _kernels.reference(rk, P, 0, 3, t, out[0], out[1], out[2])
            np.testing.assert_allclose(out, np.array(ref.evaluate(t)),
                                       rtol=1e-14, atol=1e-15)

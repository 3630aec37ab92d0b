"""The three linear-vs-nonlinear checks."""

import control as ct
import numpy as np
import pytest
from matplotlib.figure import Figure

import manipctl as mc
from manipctl.linear import (error_ss, exactness_check,
                             harmonic_residual_check, lyapunov_check,
                             predict_residual)

# These tests ask for final values of unstable gain sets on purpose; the
# warning that request raises is itself tested in test_linear_frozen.py.
pytestmark = pytest.mark.filterwarnings(
    "ignore:final value requested on an unstable system")


# --- 1. exactness --------------------------------------------------------

@pytest.mark.parametrize("delta, reference", [
    ((0.2, -0.1), None),
    ((1.5, 0.7), None),
    ((-0.4, 0.9), mc.SetPoint((0.3, -0.4))),
])
def test_exactness_step_response(delta, reference):
    r = exactness_check(delta, reference=reference, t_final=8.0,
                        n_points=401)
    assert r.scale > 1e-3          # the error is not trivially zero
    assert r.difference < 1e-7     # ... and equals eq. 6's step response
    # the prediction is delta times the closed form of 1/((s+1)^2 (s+10))
    t = r.t
    closed = (-np.exp(-t) / 81 + t * np.exp(-t) / 9 + np.exp(-10 * t) / 81)
    assert np.allclose(r.predicted, np.outer(delta, closed), atol=1e-12)


@pytest.mark.parametrize("e0", [(0.05, -0.03, 0.1, 0.0),
                                (0.0, 0.2, -0.3, 0.4)])
def test_exactness_with_initial_error(e0):
    r = exactness_check((0.3, 0.2), initial_error=e0, t_final=8.0,
                        n_points=401)
    assert r.difference < 1e-7
    assert isinstance(r.linear_response, ct.TimeResponseData)


def test_exactness_detects_a_wrong_model():
    """The check can fail: the paper's default start (rest at 0) is *off*
    the reference, so comparing with the zero-initial-error step response
    is wrong by the initial-error transient."""
    good = exactness_check((0.2, -0.1), t_final=5.0, n_points=201)
    res = mc.simulate("inverse-dynamics", disturbance=(0.2, -0.1),
                      disturbance_mode="acceleration", t_final=5.0,
                      t_eval=good.t, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(res.error - good.predicted)) > 0.1
    # ... and the state-space model from that initial error is exact again
    e0 = res.error[:, 0], res.derror[:, 0]
    X0 = [0, e0[0][0], e0[1][0], 0, e0[0][1], e0[1][1]]
    lin = ct.forced_response(error_ss(), T=good.t,
                             U=np.outer([0.2, -0.1], np.ones(good.t.size)),
                             X0=X0)
    assert np.max(np.abs(res.error - lin.outputs)) < 1e-7


# --- 2. harmonic residual --------------------------------------------------

@pytest.fixture(scope="module")
def residual_paper():
    return harmonic_residual_check((1.0, 0.5))


def test_residual_amplitude_within_one_percent(residual_paper):
    r = residual_paper
    assert np.all(r.simulated > 1e-4)             # a real residual ...
    assert r.final_value.valid and r.final_value.value == 0.0  # ... eq. 7: 0
    assert np.max(np.abs(r.difference)) < 0.01
    assert np.max(r.waveform_difference) < 0.01
    # harmonic balance removes the e-dependence of D(q) entirely
    assert np.max(np.abs(r.refined_difference)) < 1e-6
    d = r.as_dict()
    assert len(d["predicted"]) == len(d["simulated"]) == 2


def test_residual_first_order_error_scales_with_d():
    """Large delta: the first-order prediction errs by ~5 % (the residual e
    moves D(q)), the refined one does not."""
    r = harmonic_residual_check((2.0, -1.0), t_final=30.0)
    assert 0.02 < np.max(np.abs(r.difference)) < 0.1
    assert np.max(np.abs(r.refined_difference)) < 1e-3


def test_prediction_against_time_domain_linear_simulation():
    """Frequency domain vs time domain: drive eq. 4's state-space model with
    delta(t) = D(q_d(t))^-1 d and compare the last period."""
    d = np.array([1.0, 0.5])
    p = predict_residual(d)
    P = 2 * np.pi
    t = np.linspace(0, 12 * P, 12 * 400 + 1)
    qd, _, _ = mc.paper_reference().sample(t)
    delta = np.array([np.linalg.solve(mc.mass_matrix(None, qd[:, k]), d)
                      for k in range(t.size)]).T
    lin = ct.forced_response(error_ss(), T=t, U=delta)
    last = t > 11 * P
    ref = np.asarray(lin.outputs)[:, last]
    # forced_response holds the input linearly between samples: tiny error
    assert np.max(np.abs(p.evaluate(t[last]) - ref)) < 1e-3 * np.max(abs(ref))


def test_prediction_has_only_even_harmonics_and_zero_mean():
    p = predict_residual((1.0, 0.5))
    c = np.abs(p.coefficients)
    assert p.response[0] == 0                     # eq. 6's zero at s = 0
    assert np.allclose(p.coefficients[:, 0], p.delta.mean(axis=1))
    assert np.all(c[:, 0] > 20 * c[:, 2])          # delta is mostly its mean
    assert np.max(c[:, 1::2]) < 1e-12             # D depends on cos(0.5 cos t)
    t = np.linspace(0, 2 * np.pi, 1001)
    assert abs(np.mean(p.evaluate(t[:-1]))) < 1e-12


def test_prediction_rejects_aperiodic_reference_and_unstable_gains():
    with pytest.raises(ValueError, match="not periodic"):
        predict_residual((1.0, 0.5), reference=mc.SetPoint((0.0, 0.0)))
    with pytest.raises(ValueError):
        predict_residual((1.0, 0.5), gains={"kd": 1.0, "kp": 1.0, "ki": 2.0})


# --- 3. controller (b) -------------------------------------------------------

@pytest.fixture(scope="module")
def lyap_paper():
    return lyapunov_check((1.0, 0.5))


def test_lyapunov_frozen_model_matches(lyap_paper):
    r = lyap_paper
    assert np.max(np.abs(r.simulated)) > 0.05
    assert r.relative_difference < 0.01
    assert r.dhat_difference < 5e-3
    # both converge to d
    assert np.allclose(r.simulated_dhat[:, -1], r.disturbance, atol=1e-4)
    assert np.allclose(r.predicted_dhat[:, -1], r.disturbance, atol=1e-4)


def test_dhat_converges_on_paper_reference(lyap_paper):
    assert np.all(lyap_paper.paper_dhat_error < 1e-3)
    assert lyap_paper.paper_t[-1] == pytest.approx(30.0)


def test_lyapunov_discrepancy_is_second_order():
    """Halving d halves the relative linear-vs-nonlinear difference."""
    r1 = lyapunov_check((1.0, 0.5), t_final=10.0, paper_t_final=None)
    r2 = lyapunov_check((0.5, 0.25), t_final=10.0, paper_t_final=None)
    ratio = r2.relative_difference / r1.relative_difference
    assert 0.35 < ratio < 0.65
    assert r1.paper_dhat is None and r1.paper_dhat_error is None


# --- figures -------------------------------------------------------------------

def test_plots_are_figures(residual_paper, lyap_paper):
    ex = exactness_check(t_final=2.0, n_points=101)
    for res, n_axes in ((ex, 4), (residual_paper, 2), (lyap_paper, 6)):
        fig = res.plot()
        assert isinstance(fig, Figure)
        assert len(fig.axes) == n_axes
        fig.canvas.draw()   # the labels' mathtext is parsed only when drawn
        labels = [a.get_ylabel() for a in fig.axes]
        assert "dhat" not in " ".join(labels)


@pytest.mark.parametrize("kwargs", [{"delta": (1.0,)},
                                    {"initial_error": (0.0, 0.0)},
                                    {"t_final": -1.0},
                                    {"n_points": 1}])
def test_exactness_bad_input(kwargs):
    with pytest.raises((ValueError, TypeError)):
        exactness_check(**kwargs)


# -- the checks on the fast engine (issue 13) ------------------------------------

def _max_diff(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    return float(np.max(np.abs(a - b)))


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_checks_on_the_fast_engine_equal_the_block_engine():
    """Each check's nonlinear run on the compiled engine (RK45) gives the
    block engine's (DOP853) numbers to 1e-8: two different integrators of
    the same loop, each at the check's tight tolerances."""
    pytest.importorskip("numba")
    from manipctl.linear import harmonic_residual_check, lyapunov_check
    runs = {}
    for engine in ("block", "fast"):
        runs[engine] = (
            exactness_check((0.2, -0.1), t_final=5.0, n_points=501,
                            engine=engine),
            harmonic_residual_check((1.0, 0.5), t_final=20.0, engine=engine),
            lyapunov_check((1.0, 0.5), t_final=10.0, paper_t_final=10.0,
                           engine=engine))
    (eb, hb, lb), (ef, hf, lf) = runs["block"], runs["fast"]
    assert _max_diff(eb.simulated, ef.simulated) < 1e-8
    assert _max_diff(hb.simulated_waveform, hf.simulated_waveform) < 1e-8
    assert _max_diff(lb.simulated, lf.simulated) < 1e-8
    assert _max_diff(lb.simulated_dhat, lf.simulated_dhat) < 1e-8
    assert _max_diff(lb.paper_dhat, lf.paper_dhat) < 1e-8
    # and the comparisons that the checks report agree with it
    assert abs(eb.difference - ef.difference) < 1e-8
    assert _max_diff(hb.simulated, hf.simulated) < 1e-8
    # the runs are not trivially equal: each is a real nonlinear response
    assert float(np.max(np.abs(eb.simulated))) > 1e-3
    assert float(np.max(np.abs(lb.simulated_dhat))) > 0.1


def test_check_engine_is_validated():
    with pytest.raises(ValueError, match="engine must be one of"):
        exactness_check(t_final=0.1, n_points=3, engine="warp")

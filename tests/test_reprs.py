"""Short, xarray-style reprs of the result objects (issue 23: SweepResult,
GainReport and the linear-vs-nonlinear check results printed pages of
arrays).  Each repr is a few lines naming what it is, its sizes and its key
numbers; the numbers are checked against the attributes they summarise."""

import numpy as np
import pytest

import manipctl as mc
from manipctl.linear import checks
from manipctl.sim.batch import SweepResult

#: A repr a reader takes in at a glance (xarray prints about this much).
MAX_LINES, MAX_CHARS = 8, 900


def _short(text):
    assert len(text.splitlines()) <= MAX_LINES and len(text) <= MAX_CHARS, \
        text
    assert "array(" not in text and "..." not in text   # no array dumps
    return text


def _sweep_result(n=500, nt=1000):
    rng = np.random.default_rng(3)
    status = np.array(["ok"] * n, dtype="<U14")
    status[[4, 9]] = "diverged"
    status[7] = "work-bound"
    err = rng.uniform(0, 1e-3, (n, 2))
    err[status != "ok"] = np.nan
    return SweepResult(
        law_name="inverse-dynamics",
        gains={"kp": np.linspace(10, 30, n), "kd": np.full(n, 12.0)},
        disturbance=np.zeros((n, 2)), payload=np.zeros(n),
        t=np.linspace(0, 10, nt), x=np.zeros((n, 6, nt)),
        u=np.zeros((n, 2, nt)), x_event=np.zeros((n, 6)),
        u_event=np.zeros((n, 2)), status=status,
        diverged=status == "diverged", diverged_time=np.full(n, np.nan),
        nfev=np.zeros(n, int), final_error=err, max_abs_error_last=err,
        rms_error=err, peak_abs_u=err, elapsed=1.25), err, status


def test_sweep_result_repr_names_sizes_status_and_key_numbers():
    res, err, status = _sweep_result()
    text = _short(repr(res))
    assert text.startswith("<manipctl.SweepResult 'inverse-dynamics'>")
    assert "runs: 500, joints: 2, times: 1000 (trajectories kept)" in text
    assert "diverged 2, ok 497, work-bound 1" in text
    assert "kp 10..30" in text and "kd 12" in text
    worst = np.max(err[status == "ok"])      # the ok runs' worst error
    assert f"{worst:.3g} rad" in text
    res.x = None
    assert "(trajectories not kept)" in repr(res)


def test_gain_report_repr():
    rep = mc.verify_gains(12, 21, 10, simulate=False)
    text = _short(repr(rep))
    assert text.splitlines()[0] == \
        "<manipctl.GainReport kd=12, kp=21, ki=10: ok>"
    # s^3 + 12 s^2 + 21 s + 10 = (s + 10)(s + 1)^2
    assert "stable" in text and "-10" in text and "not run" in text
    bad = mc.verify_gains(1, 1, 5, simulate=True, t_final=2.0)
    text = _short(repr(bad))
    assert text.splitlines()[0].endswith(": not ok>")
    assert bad.routh.classification in text


@pytest.mark.parametrize("make", [
    lambda: checks.exactness_check(t_final=2.0, n_points=201),
    lambda: checks.lyapunov_check((0.2, 0.1), t_final=10.0,
                                  paper_t_final=None),
    lambda: checks.harmonic_residual_check((1.0, 0.5), t_final=30.0),
], ids=["exactness", "lyapunov", "residual"])
def test_check_result_reprs(make):
    res = make()
    text = _short(repr(res))
    name = type(res).__name__
    assert text.startswith(f"<manipctl.{name}: ")
    assert f"joints: 2, times: {res.t.size} over [{res.t[0]:.4g}, " \
        f"{res.t[-1]:.4g}] s" in text
    if name == "ResidualResult":
        key = res.difference
        assert "[" + ", ".join(f"{v:.3g}" for v in key) + "]" in text
    else:
        assert f"max |predicted - simulated| {res.difference:.3g} rad" in text

"""``compare --sample-time``: the sampling check of law (a) next to the arm (issue 25).

The prediction (discrete poles, exact Jury verdict, largest stable T of
:mod:`manipctl.linear.sampled`) is held against the nonlinear arm run
digitally; the bisection test of the onset itself is
``tests/test_sampled.py::test_predicted_stability_limit_matches_the_nonlinear_onset``,
which ``compare --onset`` runs.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from manipctl.cli import main
from manipctl.linear.sampled import (has_sampled_model, max_stable_sample_time,
                                     sampled_poles, sampled_prediction)

PAPER = {"kd": 12.0, "kp": 21.0, "ki": 10.0}


@pytest.mark.parametrize("delay", [False, True])
@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_prediction_agrees_with_the_nonlinear_run_either_side_of_the_limit(
        delay, factor):
    # 10 % either side of T*: the poles are 1 -+ O(0.1) in magnitude, so
    # 300 samples tell growth from decay by a wide margin (the bisection
    # test resolves 0.6 %)
    t_star = max_stable_sample_time(**PAPER, delay=delay)
    p = sampled_prediction("inverse-dynamics", PAPER,
                           sample_time=factor * t_star, delay=delay)
    assert bool(p.predicted_stable) == (factor < 1)
    assert bool(p.simulated_grows) == (factor > 1)
    assert p.agree
    assert p.max_stable_sample_time == t_star
    assert np.allclose(np.sort_complex(p.poles), np.sort_complex(
        sampled_poles(**PAPER, sample_time=factor * t_star, delay=delay)))
    assert bool(np.max(np.abs(p.poles)) < 1) == (factor < 1)


def test_only_law_a_has_the_sampled_model():
    assert has_sampled_model("inverse-dynamics")
    assert not has_sampled_model("lyapunov")
    with pytest.raises(ValueError, match="no discrete-time error model"):
        sampled_prediction("pd-gravity", sample_time=0.01)


def test_compare_reports_the_sampling_check(capsys):
    status = main(["compare", "--sample-time", "0.2", "--json"])
    out = capsys.readouterr()
    assert status == 0, out.err
    s = json.loads(out.out)["sampling"]
    assert s["sample_time"] == 0.2 and s["delay"] is False
    assert s["max_stable_sample_time"] == pytest.approx(2 / 12, rel=1e-9)
    assert s["predicted_stable"] is False and s["simulated_grows"] is True
    assert s["agree"] is True and len(s["poles"]) == 3


@pytest.mark.parametrize("argv, phrase", [
    (["compare", "--delay"], "--delay needs --sample-time"),
    (["compare", "--onset"], "--onset needs --sample-time"),
    (["compare", "--sample-time", "-0.1"], "sample_time must be positive"),
    (["compare", "--law", "lyapunov", "--sample-time", "0.1"],
     "no discrete-time error model"),
])
def test_compare_sampling_bad_input_is_one_line(argv, phrase, capsys):
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2 and phrase in err and err.count("\n") == 1


@pytest.mark.slow
def test_compare_onset_matches_the_prediction_within_5_percent(capsys):
    status = main(["compare", "--sample-time", "0.07", "--delay", "--onset",
                   "--json"])
    out = capsys.readouterr()
    assert status == 0, out.err
    o = json.loads(out.out)["sampling"]["onset"]
    assert abs(o["relative_error"]) < 0.05 and o["delay"] is True

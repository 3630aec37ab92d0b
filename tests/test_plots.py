"""The figures read a run by its fields, not its class (issue 23).

``plots`` must not import ``sim.result`` (which imports ``plots`` for its
``plot`` method): the check is by the names the figures read.  So an
object that has them plots, and one without them is refused naming what
it lacks.
"""

import types

import matplotlib.pyplot as plt
import numpy as np
import pytest

from manipctl import plots


def _run_like(n=2, k=50):
    t = np.linspace(0.0, 1.0, k)
    q = np.vstack([np.sin((i + 1) * t) for i in range(n)])
    qd = np.zeros_like(q)
    return types.SimpleNamespace(
        t=t, q=q, qd=qd, u=np.cos(q), error=q - qd, n_joints=n,
        law_name="mine", gains={"kd": 2.0, "lam": 1.0},
        disturbance=np.zeros(n))


@pytest.mark.parametrize("plot", [plots.plot_states, plots.plot_inputs,
                                  plots.plot_overview])
def test_any_object_with_the_fields_plots(plot):
    run = _run_like()
    fig = plot(run)
    try:
        # the data drawn is the object's: the first joint's first curve
        line = fig.axes[0].get_lines()[0]
        drawn = run.u[0] if plot is plots.plot_inputs else run.q[0]
        np.testing.assert_array_equal(line.get_ydata(), drawn)
        assert "mine" in fig._suptitle.get_text()
    finally:
        plt.close(fig)


def test_an_object_without_the_fields_is_refused_naming_them():
    run = _run_like()
    del run.error
    with pytest.raises(TypeError, match=r"got SimpleNamespace without error"):
        plots.plot_states(run)
    with pytest.raises(TypeError, match="SimulationResult"):
        plots.plot_overlay([run, 3])


def test_overlay_of_runs_without_dhat_says_so():
    with pytest.raises(ValueError, match="mine has no dhat"):
        plots.plot_overlay([_run_like()], quantity="dhat")

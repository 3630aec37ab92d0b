"""Tests of manipctl.design.region: Routh stability regions and simulated points."""

import matplotlib
import numpy as np
import pytest

from manipctl.design import classify_gain_points, plot_stability_region, stability_region_grid

matplotlib.use("Agg")


def test_grid_matches_eq6_condition():
    g = stability_region_grid("kp", "ki", fixed={"kd": 12}, ranges={"kp": (0, 10), "ki": (0, 150)},
                              resolution=41)
    kp, ki = np.meshgrid(g["x"], g["y"])
    expected = (ki > 0) & (12 * kp > ki)              # kd > 0, ki > 0, kd kp > ki
    assert np.array_equal(g["stable"], expected)


def test_grid_other_plane():
    g = stability_region_grid("kd", "kp", fixed={"ki": 10}, ranges=((0.1, 20), (0.1, 20)),
                              resolution=31)
    kd, kp = np.meshgrid(g["x"], g["y"])
    assert np.array_equal(g["stable"], kd * kp > 10)


def test_grid_custom_polynomial():
    g = stability_region_grid("a", "b", fixed={}, ranges=((-1, 3), (-1, 3)), resolution=21,
                              polynomial="s^2 + a s + b")
    a, b = np.meshgrid(g["x"], g["y"])
    assert np.array_equal(g["stable"], (a > 0) & (b > 0))


@pytest.mark.parametrize("kwargs", [{"x": "kx"}, {"x": "kp", "y": "kp"},
                                    {"fixed": {}}, {"fixed": {"kd": 12, "kp": 1}},
                                    {"ranges": {"kp": (5, 1)}}, {"resolution": 1},
                                    {"fixed": {"kd": float("nan")}}])
def test_grid_errors(kwargs):
    args = {"x": "kp", "y": "ki", "fixed": {"kd": 12}}
    args.update(kwargs)
    with pytest.raises(ValueError):
        stability_region_grid(**args)


def test_plot_without_simulation():
    fig = plot_stability_region("kp", "ki", fixed={"kd": 12}, resolution=51)
    assert isinstance(fig, matplotlib.figure.Figure)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "kp (1/s²)" and ax.get_ylabel() == "ki (1/s³)"
    assert "kd*kp > ki" in ax.get_title()
    assert fig.stability_region["points"] is None


@pytest.mark.slow
def test_simulated_points_agree_with_routh():
    fig = plot_stability_region("kp", "ki", fixed={"kd": 12},
                                ranges={"kp": (0.5, 10), "ki": (1, 150)},
                                simulate_points=16, resolution=41, seed=3)
    data = fig.stability_region
    pts, sim = data["points"], data["points_stable"]
    routh = pts[:, 1] < 12 * pts[:, 0]
    # away from the boundary (where convergence within 10 s is too slow to judge)
    clear = np.abs(pts[:, 1] - 12 * pts[:, 0]) > 0.1 * 12 * pts[:, 0]
    assert clear.sum() >= 8
    assert np.array_equal(sim[clear], routh[clear])
    assert sim.any() and (~sim).any()
    assert len(fig.axes[0].lines) >= 2


def test_classify_points_directly():
    out = classify_gain_points([[21, 10], [1, 30]], fixed={"kd": 12})
    assert out.tolist() == [True, False]
    with pytest.raises(ValueError):
        classify_gain_points([1, 2, 3])


def test_grid_points_on_the_boundary_get_the_exact_verdict():
    # kd = 3: kp = 0.1, ki = 0.3 is marginal (3 * 1/10 = 3/10) -- the verdict of
    # routh_verdict and errortf -- although 3 * 0.1 > 0.3 in binary floating point
    from manipctl.design import routh_verdict
    g = stability_region_grid(fixed={"kd": 3}, ranges=((0, 0.2), (0, 0.6)), resolution=3)
    assert g["x"][1] == 0.1 and g["y"][1] == 0.3 and 3 * 0.1 > 0.3
    assert not g["stable"][1, 1]
    assert not g["stable"][2, 2]                 # 3 * 0.2 = 0.6: marginal too
    assert g["stable"][1, 2]                     # kp = 0.2, ki = 0.3: stable
    for i, ki in enumerate(g["y"]):
        for j, kp in enumerate(g["x"]):
            assert g["stable"][i, j] == (routh_verdict([1, 3, kp, ki]) == "stable")


def test_region_axes_carry_the_units_of_law_a_gains():
    # eq. 6 is law (a)'s polynomial: its gains' units label the axes; a
    # polynomial of the user's has names only
    import matplotlib.pyplot as plt

    fig = plot_stability_region(resolution=21)
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("kp (1/s²)", "ki (1/s³)")
    plt.close(fig)
    fig = plot_stability_region("a", "b", polynomial="s^2 + a*s + b",
                                ranges={"a": (0.1, 5), "b": (0.1, 5)}, resolution=21)
    assert (fig.axes[0].get_xlabel(), fig.axes[0].get_ylabel()) == ("a", "b")
    plt.close(fig)

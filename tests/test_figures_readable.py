"""Figures a reader can read: a time axis under every column of joint panels, ticks on every scaled axis."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402


def _labels(ax, which="x"):
    ax.figure.canvas.draw()
    axis = ax.xaxis if which == "x" else ax.yaxis
    return [t.get_text() for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]


@pytest.mark.parametrize("K", [1, 2, 3, 5, 6])
def test_every_column_of_joint_panels_shows_its_time_axis(K):
    import matplotlib.pyplot as plt

    from udesmc.sim.results import _joint_grid

    fig, axes = _joint_grid(K, "t")
    for ax in axes:
        ax.plot([0.0, 16.0], [0.0, 1.0])
    fig.canvas.draw()
    columns = {}
    for ax in axes:
        columns.setdefault(round(ax.get_position().x0, 3), []).append(ax)
    for col in columns.values():
        low = min(col, key=lambda a: a.get_position().y0)
        assert low.get_xlabel() == "time t (s)" and len(_labels(low)) >= 3, [a.get_xlabel() for a in col]
    plt.close(fig)


@pytest.mark.parametrize("values, scale", [([8.1, 8.6, 11.6, 12.9], "linear"), ([11.6, 25.5, 1270.0], "log")])
def test_a_scaled_axis_has_readable_ticks(values, scale):
    from matplotlib.figure import Figure

    from udesmc.util import readable_scale

    ax = Figure().subplots()
    ax.plot(values, values)
    assert readable_scale(ax.yaxis, values) == scale == ax.get_yscale()
    labels = _labels(ax, "y")
    assert len(labels) >= 3, labels
    assert not any("10^" in s or "times" in s for s in labels), labels     # plain numbers, not 8x10^0


def test_convergence_plot_of_a_short_range_reads_plainly():
    from udesmc.studies.tune import plot_history

    p = plot_history([[10, 9.4], [20, 8.7], [30, 8.2]], 11.6, "max ratio")
    ax = p.figure.axes[0]
    assert ax.get_yscale() == "linear" and len(_labels(ax, "y")) >= 3

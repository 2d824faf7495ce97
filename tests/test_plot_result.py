"""Every ``.plot()`` of udesmc returns a :class:`udesmc.util.PlotResult`: the figure, its data axes and lines.

Each plot method is called on a cheap result (a short run, a small grid, or a result object built
from synthetic data where computing the real one takes minutes); the test checks that the object
holds a matplotlib Figure, that its axes belong to that figure and are the panels the method
documents, that ``lines`` matches the axes' lines, and that ``savefig`` writes the figure.
"""

from __future__ import annotations

import io

import numpy as np
import pytest

pytest.importorskip("matplotlib")
import matplotlib  # noqa: E402

matplotlib.use("Agg")

from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from udesmc.config import load_gains  # noqa: E402
from udesmc.linear import LoopParameters  # noqa: E402
from udesmc.util import PlotResult  # noqa: E402

B = np.full(6, 0.1)


def check(out, n_axes: int | None = None, *, xlabel: str | None = None) -> PlotResult:
    """Assert the PlotResult contract on `out` (and `n_axes` data panels, the last one's x label)."""
    import matplotlib.pyplot as plt

    assert isinstance(out, PlotResult), type(out)
    assert isinstance(out.figure, Figure)
    assert isinstance(out.axes, np.ndarray) and out.axes.ndim == 1 and len(out.axes) >= 1
    assert all(isinstance(ax, Axes) and ax.figure is out.figure for ax in out.axes)
    if n_axes is not None:
        assert len(out.axes) == n_axes
    assert len(out.lines) == len(out.axes)
    for ax, lines in zip(out.axes, out.lines):
        assert lines == list(ax.get_lines())
    if xlabel is not None:
        assert out.axes[-1].get_xlabel().startswith(xlabel), out.axes[-1].get_xlabel()
    buf = io.BytesIO()
    out.savefig(buf, format="png")
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
    plt.close(out.figure)
    return out


def test_plot_result_defaults_to_every_axes_and_keeps_an_explicit_order():
    fig = Figure()
    a, b = fig.subplots(1, 2)
    a.plot([0, 1], [0, 1])
    b.plot([0, 1], [1, 0])
    b.plot([0, 1], [2, 2])
    out = PlotResult(fig)
    assert list(out.axes) == [a, b] and [len(x) for x in out.lines] == [1, 2]
    out = PlotResult(fig, [b])
    assert list(out.axes) == [b] and len(out.lines[0]) == 2


@pytest.fixture(scope="module")
def lin():
    return LoopParameters.from_gains(load_gains().smc_ude, B, linearise_switching=True)


# -- linear analysis ------------------------------------------------------------------------------

def test_linear_plots(lin):
    from udesmc.linear import design_joint, filter_response, mismatch_sweep, verify_eq39
    from udesmc.linear.describing import describing_function

    check(verify_eq39(LoopParameters.from_gains(load_gains().smc_ude, B)).plot(), 6, xlabel="real part (1/s)")
    check(filter_response(0.05, (75.0, 1100.0)).plot(), 2, xlabel="frequency (rad/s)")
    check(design_joint([-20.0, -55.0], lam=6.5, tf=0.05).plot(), 1, xlabel="real part (1/s)")
    check(mismatch_sweep(lin, r=np.geomspace(0.5, 8, 8)).plot(), 1, xlabel="r =")
    check(mismatch_sweep(lin, r=np.geomspace(0.5, 8, 8), sample_time=1e-3).plot(), 2, xlabel="r =")
    out = check(describing_function(lin, 0, 10.0).plot(), 1, xlabel="Re L(jw)")
    assert len(out.lines[0]) >= 3                       # L(jw) for w > 0 and w < 0, the locus -1/N(a)
    fig = Figure()
    ax = fig.subplots()
    out = describing_function(lin, 0, 10.0).plot(ax=ax)   # drawn into a caller's axes
    assert out.figure is fig and list(out.axes) == [ax]


def test_coupled_loop_plot():
    from udesmc.linear.robustness import CoupledLoop

    eig = np.array([[-1.0 + 2j, -3.0], [-0.5, -2.0 + 1j]])
    out = check(CoupledLoop(np.array([0.0, 1.0]), eig, "test").plot(), 1, xlabel="time along the reference (s)")
    np.testing.assert_array_equal(out.lines[0][0].get_ydata(), [-1.0, -0.5])    # the largest real part


# -- simulation and the block diagram -------------------------------------------------------------

@pytest.fixture(scope="module")
def study(setup):
    from udesmc.sim import engine

    return engine.run(setup, engine.paper_controllers(load_gains(), setup.b, setup.scenario.sample_time),
                      duration=0.05)


@pytest.mark.parametrize("call", ["references", "errors", "estimate", "rates", "result.errors", "result.estimate",
                                  "result.rates"])
def test_simulation_plots(study, call):
    target = study["smc-ude"] if call.startswith("result.") else study
    out = check(target.plot(call.split(".")[-1]), 6, xlabel="time t (s)")
    assert all(ax.get_visible() for ax in out.axes)      # the joint panels only, not the hidden spare


def test_an_unknown_figure_is_refused_and_the_old_plot_names_warn_and_draw_the_same(study):
    import matplotlib.pyplot as plt

    with pytest.raises(ValueError, match="'references', 'errors'"):
        study.plot("torques")
    with pytest.raises(ValueError, match="'errors', 'estimate', 'rates'"):
        study["smc-ude"].plot("references")
    for target, old, new in [(study, "plot_references", ("references",)), (study, "plot_errors", ("errors",)),
                             (study["smc-ude"], "plot_estimate", ("estimate",)),
                             (study["smc-ude"], "plot_rates", ("rates",))]:
        with pytest.warns(DeprecationWarning, match=old):
            was = getattr(target, old)()
        now = target.plot(*new)
        assert [[ln.get_ydata().tolist() for ln in lines] for lines in was.lines] == \
            [[ln.get_ydata().tolist() for ln in lines] for lines in now.lines], old
        plt.close(was.figure)
        plt.close(now.figure)
    out = study.plot("errors", title="one title")
    assert out.figure.get_suptitle() == "one title"
    plt.close(out.figure)


def test_block_diagram_plot(setup):
    pytest.importorskip("control")
    from udesmc.blocks import closed_loop, diagram_plot, plot_diagram

    loop = closed_loop(setup=setup, design="smc-ude")
    check(diagram_plot(loop), 1)
    with pytest.warns(DeprecationWarning, match="diagram_plot"):
        check(plot_diagram(loop), 1)


# -- studies (results built from small synthetic data where the real study takes minutes) --------

def test_stability_study_plots():
    from udesmc.report import ReportContext
    from udesmc.report.stability import compute

    study, _ = compute(ReportContext())
    out = check(study.plot("coupled"), 1, xlabel="time along the reference (s)")
    check(study.plot("mismatch"), len(study.sweep.plot().axes))
    with pytest.warns(DeprecationWarning, match="plot_coupled"):
        check(study.plot_coupled(), 1)
    assert len(out.lines[0]) == len(study.coupled) + (study.proposed_coupled is not None) \
        + (study.proposed_full_coupled is not None) + 1          # one line per loop, the zero line


def test_limit_cycle_study_plot(lin):
    from conftest import synthetic_limit_cycle_study

    check(synthetic_limit_cycle_study(lin).plot("smc-ude", 1), 2, xlabel="Re L(jw)")


def test_tune_result_plot():
    pytest.importorskip("cma")
    from udesmc.studies.tune import TuneOptions, TuneResult

    r = TuneResult(design=None, value=1.0, start_value=3.0, rows=np.ones((1, 2)), plants=["nominal"],
                   history=np.array([[4.0, 2.0], [8.0, 1.0]]), evaluations=8, generations=2, refused=0, diverged=0,
                   margin=0.6, wall_s=1.0, options=TuneOptions())
    check(r.plot(), 1, xlabel="candidate evaluations")


def test_campaign_summary_plot():
    from udesmc.studies.campaign import CampaignSummary

    curves = {"smc": np.array([[1.0, 2.0, 3.0], [2.0, np.inf, 1.0]])}
    s = CampaignSummary("store", 2, 2, 7, {"accuracy_percent": 5.0}, {}, curves)
    out = check(s.plot(), 3)
    assert [ax.get_xlabel()[:7] for ax in out.axes] == ["joint 1", "joint 2", "joint 3"]

"""The figures (emff_system.plots) on hand-made runs: what they show equals the metrics, curves that
coincide are named, log axes get positive data only, figures of absent runs are skipped."""
import matplotlib.image
import matplotlib.pyplot as plt
import numpy as np
import pytest

from emff_system import plots
from emff_system.metrics import wheel_shares
from orbit_plant.formation import paper_targets

TARGETS = paper_targets("maintenance")


def _run(samples: int = 121, end: float = 600.0, seed: int = 0, m: int = 5) -> dict:
    """A run on target at t = 0 (zero errors and momenta there), then sats 2–5 with equal position
    errors, sat 1 with ten times theirs; L about z, the wheels 1..m near L/m, attitudes small."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, end, samples)
    grow = (t / end)[:, None]
    r = np.repeat(TARGETS[None], samples, axis=0)
    r[:, :, 0] += 1e-4 * grow * np.array([10.0, 1.0, 1.0, 1.0, 1.0])
    sigma = 1e-6 * grow[:, :, None] * rng.uniform(0.5, 1.0, (1, 5, 3))
    L = np.zeros((samples, 3))
    L[:, 2] = 30.0 * np.sin(2.0 * np.pi * t / (4.0 * end))
    h = np.zeros((samples, 5, 3))
    h[:, :m] = L[:, None] / m + 1e-3 * grow[:, :, None] * rng.normal(size=(1, m, 3))
    mu = 1e4 * (1.0 + 0.5 * np.sin(t[:, None] / 100.0 + np.arange(5)))
    return {"t": t, "r": r, "sigma": sigma, "h": h, "L": L, "mu": mu}


@pytest.fixture
def figure():
    fig = plots.run_figure(_run(), TARGETS, 5, "synthetic")
    yield fig
    plt.close(fig)


def _axes(fig, name):
    [ax] = [ax for ax in fig.axes if ax.get_label() == name]
    return ax


def _sat_lines(ax):
    return {int(line.get_label().split()[1]): line for line in ax.get_lines() if line.get_label().startswith("sat ")}


def test_plot_run_writes_a_png(tmp_path):
    path = plots.plot_run(_run(), TARGETS, 5, "synthetic", tmp_path / "run.png")
    assert path == tmp_path / "run.png"
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 500 and image.shape[1] > 500


def test_share_curves_are_the_metric_on_a_log_axis(figure):
    run = _run()
    ax = _axes(figure, "wheel_share")
    assert ax.get_yscale() == "log"
    expected = np.linalg.norm(wheel_shares(run, 5), axis=2) / np.linalg.norm(run["L"], axis=1).max()
    lines = _sat_lines(ax)
    assert sorted(lines) == [1, 2, 3, 4, 5]
    for j, line in lines.items():
        drawn = np.asarray(line.get_ydata(), dtype=float)
        assert np.isnan(drawn[0]) and expected[0, j - 1] == 0.0      # the zero at t = 0 is left out
        assert np.allclose(drawn[1:], expected[1:, j - 1], rtol=1e-12, atol=0.0)


def test_share_panel_has_only_the_wheel_carrying_satellites():
    fig = plots.run_figure(_run(m=3), TARGETS, 3, "three wheels")
    assert sorted(_sat_lines(_axes(fig, "wheel_share"))) == [1, 2, 3]
    plt.close(fig)


def test_log_axes_get_positive_data_only(figure):
    logs = [ax for ax in figure.axes if ax.get_yscale() == "log"]
    assert {ax.get_label() for ax in logs} >= {"position_error", "attitude", "wheel_share"}
    for ax in logs:
        for line in ax.get_lines():
            y = np.asarray(line.get_ydata(), dtype=float)
            assert np.all(y[np.isfinite(y)] > 0.0), (ax.get_label(), line.get_label())


def test_coinciding_curves_are_named_and_styles_differ(figure):
    ax = _axes(figure, "position_error")
    title = ax.get_legend().get_title().get_text()
    assert "sats 2–5 overlap" in title and "1" not in title.replace("2–5", "")
    lines = _sat_lines(ax)
    assert len({(line.get_color(), line.get_linestyle(), line.get_marker()) for line in lines.values()}) == 5
    assert len({line.get_color() for line in lines.values()}) == 5
    assert len({line.get_linestyle() for line in lines.values()}) >= 4


@pytest.mark.parametrize("offset, note", [(1e-18, "sat 5 below the axis (at most 1e-18)"),
                                          (0.0, "sat 5: zero throughout")])
def test_a_curve_the_log_axis_cannot_show_is_named(offset, note):
    run = _run()
    run["r"][:, 4, 0] = TARGETS[4, 0] + offset * run["t"] / run["t"][-1]
    fig = plots.run_figure(run, TARGETS, 5, "chief on target")
    title = _axes(fig, "position_error").get_legend().get_title().get_text()
    plt.close(fig)
    assert note in title.splitlines()


def test_every_panel_has_a_legend_and_units(figure):
    panels = [ax for ax in figure.axes if ax.get_lines()]
    assert len(panels) == 5
    for ax in panels:
        assert ax.get_legend() is not None, ax.get_label()
        assert "(" in ax.get_ylabel() and ax.get_xlabel() == "time (s)", ax.get_label()


def test_hours_on_long_runs():
    fig = plots.run_figure(_run(end=3 * 3600.0), TARGETS, 5, "long")
    ax = _axes(fig, "position_error")
    assert ax.get_xlabel() == "time (h)" and np.isclose(ax.get_lines()[0].get_xdata()[-1], 3.0)
    plt.close(fig)


def test_paper_figures_skip_absent_runs(tmp_path):
    both = {("EmffProposed", "maintenance"): _run(), ("EmffConventional", "maintenance"): _run(seed=1)}
    assert plots.paper_figures({("EmffProposed", "maintenance"): _run()}, tmp_path, "_x") == []
    assert plots.paper_figures(both, tmp_path, "_x") == [tmp_path / "maintenance_momentum_comparison_x.png"]
    everything = {**both, ("EmffProposed", "reconfiguration"): _run(m=3),
                  ("EmffProposed", "unloading"): _run(seed=2), ("EmffUnloading", "unloading"): _run(seed=3)}
    made = plots.paper_figures(everything, tmp_path, "")
    assert [path.name for path in made] == ["maintenance_momentum_comparison.png", "reconfiguration.png",
                                            "unloading_comparison.png"]
    for path in made:
        assert matplotlib.image.imread(path).shape[0] > 300

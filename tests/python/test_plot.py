"""rollpy.plot: result.plot.heatmap / settling / saturation with matplotlib (Agg).

The figures' numbers are checked against the summary and samples tables computed
independently here with pandas, so a wrong reduction fails even if it draws."""

from __future__ import annotations

import subprocess
import sys

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
import rollpy
from _rollcli import REPO  # noqa: E402
from rollpy.plot import SweepPlots  # noqa: E402

# The study the report tests share (tests/data/report_study.toml).
STUDY = (REPO / "tests" / "data" / "report_study.toml").read_text()


@pytest.fixture(scope="module")
def result() -> rollpy.SweepResult:
    return rollpy.sweep(STUDY, threads=2)


@pytest.fixture(autouse=True)
def _close_figures() -> object:
    yield None
    plt.close("all")


def test_importing_the_module_does_not_import_matplotlib() -> None:
    code = "import sys, rollpy, rollpy.plot; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    assert out.stdout.strip() == "False"


def test_grid_is_the_mean_over_the_other_axes(result: rollpy.SweepResult) -> None:
    s = result.summary_frame()
    xs, ys, z = result.plot.grid("capsize_probability", gains="paper")
    assert list(xs) == [0.8, 1.0, 1.2] and list(ys) == [0.05, 0.2]
    expected = (
        s[s.gains == "paper"]
        .groupby(["wave.amplitude", "wave.omega"])["capsize_probability"]
        .mean()
        .unstack()
    )
    np.testing.assert_array_equal(z, expected.to_numpy())
    assert np.nanmax(z) > 0, "the study capsizes somewhere"


def test_fix_slices_and_wrong_values_name_the_axis_values(result: rollpy.SweepResult) -> None:
    s = result.summary_frame()
    _, _, z = result.plot.grid("settling_time_p90", gains="stiff", fix={"actuator.omega_max": 50})
    cells = s[(s.gains == "stiff") & (s["actuator.omega_max"] == 50.0)]
    expected = cells.pivot(index="wave.amplitude", columns="wave.omega", values="settling_time_p90")
    np.testing.assert_array_equal(z, expected.to_numpy())
    with pytest.raises(ValueError, match=r"not a value of the axis \(its values: 20, 50\)"):
        result.plot.grid(fix={"actuator.omega_max": 30})
    with pytest.raises(ValueError, match="not a grid axis of this sweep"):
        result.plot.heatmap(x="wave.height")
    with pytest.raises(ValueError, match="gain sets: paper, stiff"):
        result.plot.grid(gains="gentle")


def test_heatmap_draws_a_panel_per_gain_set_with_a_colour_bar(result: rollpy.SweepResult, tmp_path) -> None:
    fig = result.plot.heatmap()
    panels = [a for a in fig.axes if a.get_images()]
    assert [a.get_title() for a in panels] == ["gains paper", "gains stiff"]
    assert panels[0].get_xlabel() == "wave frequency Ω (× ω0)"
    assert panels[0].get_ylabel() == "wave moment F (plant units)"
    colourbars = [a for a in fig.axes if a.get_ylabel() == "capsize probability"]
    assert len(colourbars) == 1
    assert "mean over motor top speed ω_max (2 values)" in fig._suptitle.get_text()
    for a, name in zip(panels, ["paper", "stiff"]):
        drawn = a.get_images()[0].get_array()
        np.testing.assert_array_equal(np.ma.filled(drawn, np.nan), result.plot.grid(gains=name)[2])
        assert drawn.shape == (2, 3)
        assert a.get_images()[0].get_clim() == (0.0, 1.0)
    png = tmp_path / "map.png"
    fig.savefig(png)
    assert png.stat().st_size > 10_000


def test_settling_curves_end_at_each_gain_sets_settled_fraction(result: rollpy.SweepResult) -> None:
    fig = result.plot.settling()
    lines = fig.axes[0].get_lines()
    samples = result.samples_frame()
    assert len(lines) == 2
    for line, name in zip(lines, ["paper", "stiff"]):
        t = samples.loc[samples.gains == name, "settling_time"]
        assert line.get_ydata()[-1] == pytest.approx(t.notna().mean())
        assert line.get_xdata()[-1] == pytest.approx(t.max())
        assert line.get_label().startswith(f"{name}: {t.notna().sum()} of {len(t)} samples settled")
    title = fig.axes[0].get_title()
    assert "pooled over " in title and "over over" not in title, title


def test_saturation_curves_are_the_mean_saturated_fraction(result: rollpy.SweepResult) -> None:
    fig = result.plot.saturation()
    ax = fig.axes[0]
    assert ax.get_xlabel() == "wave moment F (plant units)"
    s = result.summary_frame()
    mean = s[s.gains == "stiff"].groupby("wave.amplitude")["saturated_fraction_mean"].mean()
    line = next(line for line in ax.get_lines() if line.get_label() == "stiff: mean")
    np.testing.assert_allclose(line.get_ydata(), mean.to_numpy(), rtol=1e-12)
    assert "mean over wave frequency Ω (3 values), motor top speed ω_max (2 values)" in ax.get_title()


def test_without_matplotlib_the_error_says_what_to_install(result: rollpy.SweepResult, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setitem(sys.modules, "matplotlib.pyplot", None)
    # The command works from anywhere (rollpy is installed), and from the repository.
    with pytest.raises(ImportError, match=r"pip install matplotlib .*pip install \"\./crates/rollpy\[plot\]\""):
        result.plot.heatmap()
    # The numbers need no matplotlib.
    assert result.plot.grid()[2].shape == (2, 3)


def test_plots_work_on_a_result_without_samples(result: rollpy.SweepResult) -> None:
    bare = rollpy.SweepResult(summary=result.summary, samples=None, run=result.run)
    fig = bare.plot.settling()
    assert fig.axes[0].get_ylabel() == "fraction of cells with p90 ≤ t"
    assert isinstance(bare.plot, SweepPlots)
    assert pd.Series(bare.plot.gain_sets).tolist() == ["paper", "stiff"]

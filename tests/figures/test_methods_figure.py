"""``methods.png``: one panel per camera model and family of runs, each in its own units,
a colour per controller the same in every panel and a line style per desired motion."""

from pathlib import Path

import matplotlib.pyplot as plt
import pytest

import visrhc
from visrhc.figures import runs as plots
from visrhc.registry import CONTROLLERS, DESIRED


def test_runs_are_grouped_by_camera_model_and_family() -> None:
    keys = ["rhc/navigation", "vpc/constant", "rhc/constant@sensor", "rhc/navigation@tag", "rhc/constant@tag",
            "rhc/navigation@bounded"]
    pixel = [False, False, False, True, True, False]
    assert plots.method_panels(keys, pixel) == {
        ("metric", ""): [0, 1], ("metric", "sensor"): [2], ("pixel", "tag"): [3, 4], ("metric", "bounded"): [5]}


def test_every_controller_has_its_own_colour() -> None:
    colours = plots.METHOD_COLORS[:len(CONTROLLERS)]
    assert len(set(colours)) == len(CONTROLLERS)
    assert set(plots.DESIRED_STYLES) == set(DESIRED)


def test_the_figure_draws_each_panel_in_its_units_with_the_runs_name(tmp_path: Path, monkeypatch) -> None:
    short = {"simulation.duration": 0.3}
    metric = visrhc.Scenario.seed().with_overrides(short)
    pixel = visrhc.Scenario.load("seed_pixels").with_overrides(short)
    runs = {"rhc/navigation": visrhc.simulate(metric, desired="navigation"),
            "vpc/constant": visrhc.simulate(metric, controller="vpc", desired="constant"),
            "rhc/constant@sensor": visrhc.simulate(metric.with_overrides({"simulation.visibility": "sensor"}),
                                                   desired="constant"),
            "rhc/navigation@tag": visrhc.simulate(pixel, desired="navigation")}
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to read it back
    out = plots.methods_figure(runs, tmp_path / "methods.png", title="scenario seed")
    assert out.is_file() and out.stat().st_size > 0
    (fig,) = figures
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == 3
    by_title = {ax.get_title(): ax for ax in axes}
    assert set(by_title) == {"metric camera — ideal sensor", "metric camera — sensor: features may leave D",
                             "pixel camera — AprilTag corners, detected"}
    ideal = by_title["metric camera — ideal sensor"]
    assert ideal.get_xlabel() == "$f_x$ (mm)"
    assert by_title["pixel camera — AprilTag corners, detected"].get_xlabel() == "$f_x$ (normalized)"
    lines = {ln.get_label(): ln for ln in ideal.get_lines() if not ln.get_label().startswith("_")}
    assert set(lines) == {"rhc/navigation", "vpc/constant"}
    assert lines["rhc/navigation"].get_linestyle() == "-" and lines["vpc/constant"].get_linestyle() == "--"
    rhc = plots.METHOD_COLORS[CONTROLLERS.index("rhc")]
    sensor = by_title["metric camera — sensor: features may leave D"]
    (sensed,) = [ln for ln in sensor.get_lines() if ln.get_label() == "rhc/constant"]
    assert sensed.get_color() == lines["rhc/navigation"].get_color() == rhc
    assert "scenario seed" in fig._suptitle.get_text()
    # The metric panel's data are millimetres: the features of the seed are a few mm from the centre.
    x = lines["rhc/navigation"].get_xdata()
    f = runs["rhc/navigation"].arrays["f"][:, 0, 0]
    assert x == pytest.approx(f * 1e3)

"""Visibility: with ``simulation.visibility = "sensor"`` a feature outside D
or behind the camera is not measured, the observer uses the rows of J_L it has, coasts below
``min_visible`` and a long coast ends the run as ``target_lost``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import visrhc
from visrhc._core import ScenarioError

from ..conftest import run_cli

ROOT = Path(__file__).resolve().parents[2]
SENSOR = {"simulation.visibility": "sensor"}


def test_ideal_visibility_measures_everything() -> None:
    r = visrhc.simulate(visrhc.Scenario.seed(), controller="passivity", desired="constant")
    m = r.metrics
    # The previous method leaves D, yet every feature is measured.
    assert m["fov_violation_fraction"] > 0
    assert (m["features_lost_fraction"], m["min_visible"], m["target_lost_time_s"]) == (0.0, 4, None)


@pytest.mark.parametrize("pixels", [False, True])
def test_the_proposed_method_converges_with_sensor_visibility(pixels: bool) -> None:
    s = visrhc.Scenario.load(ROOT / "scenarios" / ("seed_pixels.toml" if pixels else "seed.toml"))
    r = visrhc.simulate(s.with_overrides(SENSOR), controller="rhc", desired="navigation")
    m = r.metrics
    assert r.status == "ok"
    assert m["features_lost_fraction"] == 0.0 and m["min_visible"] == 4
    assert m["convergence_time_s"] is not None


def test_the_previous_method_loses_the_target_with_sensor_visibility() -> None:
    """The paper's experiment: with g_cd ≡ g_cdf the features leave the image. With all four
    needed (min_visible = 4) the observer coasts as soon as one leaves, and the run ends
    ``target_lost`` once that lasts ``lost_timeout``."""
    s = visrhc.Scenario.seed().with_overrides({**SENSOR, "simulation.lost_timeout": 0.05})
    r = visrhc.simulate(s, controller="rhc", desired="constant")
    m = r.metrics
    assert r.status == "target_lost", m["status_detail"]
    assert m["target_lost_time_s"] is not None and 0 < m["target_lost_time_s"] < 6.0
    assert m["min_visible"] < 4 and m["features_lost_fraction"] > 0
    assert m["convergence_time_s"] is None
    # The ideal run of the same scenario leaves D at the same place: the first sample
    # outside D is where the sensor run starts to coast.
    ideal = visrhc.simulate(visrhc.Scenario.seed(), controller="rhc", desired="constant")
    cam = visrhc.Scenario.seed().camera
    f = ideal.f
    in_x = (f[..., 0] > cam.fov_x[0]) & (f[..., 0] < cam.fov_x[1])
    inside = (in_x & (f[..., 1] > cam.fov_y[0]) & (f[..., 1] < cam.fov_y[1])).all(axis=1)
    first_out = ideal.t[np.argmin(inside)]
    assert m["target_lost_time_s"] == pytest.approx(first_out + 0.05, abs=2.5 * s.period)


def test_target_lost_with_files_written(tmp_path: Path) -> None:
    """The target flies out of the image: the CLI writes the run's files, says target_lost
    and exits 1."""
    s = visrhc.Scenario.seed().with_overrides(
        {**SENSOR, "target.motion": {"kind": "constant", "twist": [3.0, 0.0, 0.0, 0.0, 0.0, 0.0]}}
    )
    path = tmp_path / "flee.toml"
    s.save(path)
    out = tmp_path / "run"
    p = run_cli("run", str(path), "--out", str(out), "--quiet", "--no-plots")
    assert p.returncode == 1, p.stderr
    m = json.loads((out / "metrics.json").read_text())
    assert m["status"] == "target_lost"
    assert m["target_lost_time_s"] is not None
    assert "features visible" in m["status_detail"]
    with np.load(out / "trajectory.npz") as z:
        assert z["t"][-1] == pytest.approx(m["target_lost_time_s"])


@pytest.mark.parametrize(
    ("overrides", "path"),
    [
        ({"simulation.visibility": "camera"}, "simulation.visibility"),
        ({**SENSOR, "simulation.min_visible": 2}, "simulation.min_visible"),
        ({**SENSOR, "simulation.min_visible": 5}, "simulation.min_visible"),
        ({**SENSOR, "simulation.lost_timeout": -1.0}, "simulation.lost_timeout"),
        ({"simulation.min_visible": 3}, "simulation.min_visible"),
    ],
)
def test_visibility_settings_are_checked(overrides: dict, path: str) -> None:
    with pytest.raises(ScenarioError) as e:
        visrhc.Scenario.seed().with_overrides(overrides)
    assert str(e.value).startswith(f"{path}: "), str(e.value)


def test_servo_loop_takes_a_visibility_mask() -> None:
    """The robot-side interface: a feature vector and its mask. Three of four visible and
    min_visible = 3: the observer uses them; two: it coasts."""
    s = visrhc.Scenario.seed().with_overrides({**SENSOR, "simulation.min_visible": 3})
    loop = visrhc.ServoLoop(s, controller="passivity", desired="constant")
    f = s.camera.project(s.initial_pose, s.points)
    out = loop.step(0.0, f, visible=[True, True, True, False])
    assert (out.visible, out.coasting) == (3, False)
    full = visrhc.ServoLoop(s, controller="passivity", desired="constant").step(0.0, f)
    # The estimate starts at the truth: e_e = 0 either way.
    np.testing.assert_allclose(out.e_e, full.e_e, atol=1e-12)
    loop.advance()
    out = loop.step(s.period, f, visible=[True, False, True, False])
    assert (out.visible, out.coasting) == (2, True)
    np.testing.assert_array_equal(out.e_e, np.zeros(6))
    with pytest.raises(ValueError, match="visible"):
        loop.step(0.0, f, visible=[True])

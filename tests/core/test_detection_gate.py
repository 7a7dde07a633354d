"""The detection gate (``crates/visrhc-core/src/sim/gate.rs``): a detection off the sensor,
not finite, or farther than ``simulation.detection_gate_px`` from the observer's
prediction is a lost feature, counted in the metrics and the log, whichever detector
made it (here a user's ``detector=`` callable on the rendered seed scenario)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from visrhc._core import ScenarioError
from visrhc.scenario import Scenario
from visrhc.simulate import simulate

SCENARIOS = Path(__file__).parents[2] / "scenarios"


def rendered(tmp_path: Path, extra: str = "", duration: float | None = None) -> Scenario:
    """The rendered seed scenario (640x480), with ``extra`` lines in [simulation]."""
    text = (SCENARIOS / "seed_pixels_rendered.toml").read_text(encoding="utf-8")
    text = text.replace('measurement = "rendered"', f'measurement = "rendered"\n{extra}')
    if duration is not None:
        text = text.replace("duration = 6.0", f"duration = {duration}")
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    return Scenario.load(p)


def detector(shift=None, noise=0.0, seed=1):
    """True pixels, plus Gaussian noise of ``noise`` px, with ``shift(t, px)`` editing
    them; found wherever the point is in front of the camera."""
    rng = np.random.default_rng(seed)

    def measure(t, points_cv, truth_px, predicted_px):
        px = truth_px + rng.normal(0.0, noise, truth_px.shape) if noise else truth_px.copy()
        if shift is not None:
            shift(t, px)
        return px, np.isfinite(truth_px).all(axis=1)

    return measure


def travel(r) -> float:
    p = np.linalg.inv(r.arrays["g_co"])[:, :3, 3]
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@pytest.mark.parametrize("offset", [2000.0, 1e6])
def test_an_off_sensor_detection_loses_the_target_instead_of_steering(tmp_path, offset):
    sc = rendered(tmp_path)
    clean = simulate(sc, detector=detector())

    def off(t, px):
        px[0, 0] += offset

    r = simulate(sc, detector=detector(off))
    m = r.metrics
    # Four features, all needed (min_visible 4): one off the sensor, the observer
    # coasts, and the target is lost after lost_timeout.
    assert m["status"] == "target_lost" and m["target_lost_time_s"] == pytest.approx(0.5, abs=1e-9)
    n = len(r.arrays["t"])
    assert m["rejected_detections"] == {"non_finite": 0, "off_sensor": n, "gate": 0}
    assert m["features_lost_fraction"] == pytest.approx(0.25) and m["min_visible"] == 3
    assert not r.arrays["visible"][:, 0].any() and r.arrays["visible"][:, 1:].all()
    assert travel(r) < travel(clean)


def test_with_three_features_enough_the_run_goes_on_without_the_lost_one(tmp_path):
    sc = rendered(tmp_path, "min_visible = 3")

    def off(t, px):
        px[3] = [-2000.0, 1e6]

    r = simulate(sc, detector=detector(off))
    m = r.metrics
    assert m["status"] == "ok" and m["final_position_error_m"] < 1e-3
    assert m["rejected_detections"]["off_sensor"] == len(r.arrays["t"]) and m["features_lost_fraction"] == 0.25


def test_non_finite_detections_are_lost_features(tmp_path):
    sc = rendered(tmp_path, "min_visible = 3", duration=0.2)

    def bad(t, px):
        px[1] = [np.nan, 10.0] if t < 0.1 else [np.inf, -np.inf]

    r = simulate(sc, detector=detector(bad))
    n = len(r.arrays["t"])
    assert r.metrics["status"] == "ok"
    assert r.metrics["rejected_detections"] == {"non_finite": n, "off_sensor": 0, "gate": 0}


@pytest.mark.parametrize(("u", "inside"), [(-0.49, True), (-0.51, False), (639.49, True), (639.51, False)])
def test_a_detection_just_inside_the_border_is_used_just_outside_it_is_not(tmp_path, u, inside):
    """Sensor (−½, W − ½): the gate on the prediction set out of the way (1e9 px)."""
    sc = rendered(tmp_path, "min_visible = 3\ndetection_gate_px = 1e9", duration=0.01)

    def edge(t, px):
        px[0, 0] = u

    r = simulate(sc, detector=detector(edge))
    n = len(r.arrays["t"])
    assert r.metrics["rejected_detections"]["off_sensor"] == (0 if inside else n)
    assert r.arrays["visible"][:, 0].all() == inside


def test_the_gate_rejects_an_outlier_and_passes_half_a_pixel_of_noise(tmp_path):
    sc = rendered(tmp_path)
    window = (1.0, 1.2)

    def outlier(t, px):
        if window[0] <= t < window[1]:
            # 150 px towards the sensor's centre: on the sensor, 1.5 gates off the truth.
            c = np.array([319.5, 239.5])
            px[2] += 150.0 * (c - px[2]) / np.linalg.norm(c - px[2])

    r = simulate(sc, detector=detector(outlier, noise=0.5))
    t = r.arrays["t"]
    in_window = (t >= window[0]) & (t < window[1])
    m = r.metrics
    # Exactly the outlier's samples, none of the noisy ones (0.2 s of coasting < lost_timeout).
    assert m["rejected_detections"] == {"non_finite": 0, "off_sensor": 0, "gate": int(in_window.sum())}
    assert (r.arrays["visible"][:, 2] == ~in_window).all()
    assert m["status"] == "ok" and m["final_position_error_m"] < 1e-3


def test_a_tighter_gate_is_a_scenario_setting(tmp_path):
    """10 px: an 11 px offset is refused, a 5 px one is not."""
    sc = rendered(tmp_path, "detection_gate_px = 10.0", duration=0.1)
    assert sc._core.value_in_effect("simulation.detection_gate_px") == 10.0

    def five(t, px):
        px[1, 0] += 5.0

    assert simulate(sc, detector=detector(five)).metrics["rejected_detections"]["gate"] == 0

    def eleven(t, px):
        px[1, 0] += 11.0

    r = simulate(sc, detector=detector(eleven))
    assert r.metrics["rejected_detections"]["gate"] == len(r.arrays["t"])


def test_clean_runs_reject_nothing():
    for name in ("seed", "seed_pixels", "estimation_error"):
        r = simulate(Scenario.load(name), on_interrupt="return")
        assert r.metrics["rejected_detections"] == {"non_finite": 0, "off_sensor": 0, "gate": 0}, name
        assert r.arrays["visible"].all(), name


@pytest.mark.parametrize("value", ["0.0", "-1.0", "nan", "inf", "true"])
def test_the_gate_setting_is_checked(tmp_path, value):
    with pytest.raises(ScenarioError, match=r"simulation\.detection_gate_px"):
        rendered(tmp_path, f"detection_gate_px = {value}")


def test_the_gate_needs_a_pixel_camera(tmp_path):
    text = (SCENARIOS / "seed.toml").read_text(encoding="utf-8").replace(
        "image_noise_std = 0.0", "image_noise_std = 0.0\ndetection_gate_px = 20.0")
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"simulation\.detection_gate_px: applies only to a pixel camera"):
        Scenario.load(p)

"""A pixel camera in the scenario: the seed's metric camera and its 640×480
pixel equivalent give the same runs, and ``camera.calibration_file`` reads ROS/OpenCV files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import visrhc
from visrhc._core import ScenarioError

ROOT = Path(__file__).resolve().parents[2]
PIXELS = ROOT / "scenarios" / "seed_pixels.toml"
LAMBDA = 0.008
#: Channels in image coordinates: metres for the metric camera, f/λ for the pixel one.
IMAGE = ("f", "f_bar", "f_cd")
#: Channels that do not depend on the image's scale.
SAME = ("t", "g_co", "g_co_est", "g_cd", "x", "u", "V_wc", "V_cd", "V", "stage_cost", "nav_phi")


@pytest.mark.parametrize("controller", ["rhc", "passivity"])
@pytest.mark.parametrize("desired", ["navigation", "constant"])
def test_the_pixel_seed_runs_as_the_metric_seed(controller: str, desired: str) -> None:
    metric = visrhc.simulate(visrhc.Scenario.seed(), controller=controller, desired=desired)
    pixel = visrhc.simulate(visrhc.Scenario.load(PIXELS), controller=controller, desired=desired)
    assert metric.status == pixel.status == "ok"
    # 1e-9 of each channel's largest value, or absolute where the channel stays near zero
    # (x, u and V of the navigation runs are ~1e-14: the observer starts at the truth).
    # Measured: at most 5e-14 relative.
    for name in SAME + IMAGE:
        a, b = getattr(metric, name), getattr(pixel, name)
        if name in IMAGE:
            a = a / LAMBDA
        scale = max(float(np.nanmax(np.abs(a), initial=0.0)), 1.0)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * scale, equal_nan=True, err_msg=name)
    assert np.array_equal(metric.fallback, pixel.fallback)


def test_the_pixel_scenario_exposes_its_intrinsics() -> None:
    s = visrhc.Scenario.load(PIXELS)
    assert visrhc.Scenario.seed().intrinsics is None
    k = s.intrinsics
    assert (k.width, k.height) == (640, 480)
    assert s.camera.focal_length == 1.0
    assert s.depth_sign == -1.0
    np.testing.assert_allclose(s.camera.fov_x, (-0.0023 / LAMBDA, 0.0023 / LAMBDA), rtol=1e-12)


def _ros_yaml(fx: float = 1113.0434782608697) -> str:
    k = [fx, 0.0, 319.5, 0.0, 738.4615384615386, 239.5, 0.0, 0.0, 1.0]
    return (
        "image_width: 640\nimage_height: 480\ncamera_name: seed\n"
        f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: {k}\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0.0, 0.0, 0.0, 0.0, 0.0]\n"
    )


def _with_calibration_file(tmp_path: Path, camera_table: str) -> Path:
    text = PIXELS.read_text()
    start, end = text.index("[camera]"), text.index("[target]")
    p = tmp_path / "scen" / "s.toml"
    p.parent.mkdir()
    p.write_text(text[:start] + "[camera]\n" + camera_table + "\n\n" + text[end:])
    return p


def test_calibration_file_is_read_relative_to_the_scenario(tmp_path: Path) -> None:
    pytest.importorskip("yaml")
    p = _with_calibration_file(tmp_path, 'calibration_file = "cam.yaml"\nmargin_px = 2.0')
    (p.parent / "cam.yaml").write_text(_ros_yaml())
    s = visrhc.Scenario.load(p)
    inline = visrhc.Scenario.load(PIXELS)
    for key in ("fx", "fy", "cx", "cy", "width", "height"):
        assert getattr(s.intrinsics, key) == getattr(inline.intrinsics, key), key
    assert s.intrinsics.margin_px == 2.0
    # The margin shrinks D: 2 px on each side of 640.
    (a0, a1), (b0, b1) = s.camera.fov_x, inline.camera.fov_x
    assert (a1 - a0) / (b1 - b0) == pytest.approx(636 / 640, rel=1e-12)


@pytest.mark.parametrize(
    ("table", "yaml_text", "message"),
    [
        ('calibration_file = "missing.yaml"', None, "missing.yaml: no such calibration file"),
        ('calibration_file = "cam.yaml"\nfx = 3.0', "ok", "may add only margin_px, got fx"),
        ('calibration_file = "cam.yaml"', "bad-fx", "fx"),
        ("calibration_file = 3", None, "must be a path"),
    ],
)
def test_bad_calibration_files_are_one_line_errors(tmp_path: Path, table: str, yaml_text, message: str) -> None:
    pytest.importorskip("yaml")
    p = _with_calibration_file(tmp_path, table)
    if yaml_text is not None:
        (p.parent / "cam.yaml").write_text(_ros_yaml(-5.0 if yaml_text == "bad-fx" else 1113.0434782608697))
    with pytest.raises(ScenarioError) as e:
        visrhc.Scenario.load(p)
    msg = str(e.value)
    assert msg.startswith("camera.calibration_file: "), msg
    assert message in msg and "\n" not in msg, msg

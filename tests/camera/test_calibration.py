"""Calibration files: ROS camera_info YAML and OpenCV FileStorage YAML/XML."""

import builtins
import importlib

import numpy as np
import pytest

from visrhc.camera.calibration import CalibrationError, load_calibration
from visrhc.optional import MissingDependencyError

cv2 = pytest.importorskip("cv2")
yaml = pytest.importorskip("yaml")

K = [[612.3, 0.0, 318.2], [0.0, 608.9, 243.7], [0.0, 0.0, 1.0]]
D = [-0.28, 0.09, 1.2e-3, -8e-4, -0.012]


def ros_doc(**override):
    doc = {
        "image_width": 640,
        "image_height": 480,
        "camera_name": "narrow_stereo",
        "camera_matrix": {"rows": 3, "cols": 3, "data": sum(K, [])},
        "distortion_model": "plumb_bob",
        "distortion_coefficients": {"rows": 1, "cols": 5, "data": list(D)},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]},
        "projection_matrix": {"rows": 3, "cols": 4, "data": [600.0, 0, 320.0, 0, 0, 600.0, 240.0, 0, 0, 0, 1.0, 0]},
    }
    for k, v in override.items():
        if v is None:
            doc.pop(k)
        else:
            doc[k] = v
    return doc


def write_ros(tmp_path, name="cam.yaml", **override):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(ros_doc(**override), sort_keys=False))
    return p


def write_opencv(tmp_path, name, k=K, d=D, width=640, height=480):
    p = tmp_path / name
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    if width is not None:
        fs.write("image_width", width)
    if height is not None:
        fs.write("image_height", height)
    if k is not None:
        fs.write("camera_matrix", np.array(k, dtype=float))
    if d is not None:
        fs.write("distortion_coefficients", np.array(d, dtype=float).reshape(-1, 1))
    fs.release()
    return p


def check(cal):
    assert (cal.fx, cal.fy, cal.cx, cal.cy) == (612.3, 608.9, 318.2, 243.7)
    assert (cal.width, cal.height) == (640, 480)
    np.testing.assert_array_equal(cal.distortion, D)
    cam = cal.intrinsics(margin_px=4.0)
    np.testing.assert_array_equal(cam.camera_matrix, K)
    assert cam.margin_px == 4.0


def test_ros_camera_info(tmp_path):
    cal = load_calibration(write_ros(tmp_path))
    check(cal)
    assert cal.source == "ros" and cal.camera_name == "narrow_stereo"
    assert cal.projection_matrix.shape == (3, 4)
    # As ROS's camera_calibration writes it (block style, flow lists).
    text = (tmp_path / "cam.yaml").read_text()
    assert "distortion_model: plumb_bob" in text


@pytest.mark.parametrize("name", ["cam.yml", "cam.xml"])
def test_opencv_file_storage(tmp_path, name):
    p = write_opencv(tmp_path, name)
    head = p.read_text()[:40]
    assert head.startswith("%YAML") or head.startswith("<?xml")
    cal = load_calibration(p)
    check(cal)
    assert cal.source == "opencv"


OPENCV4_YAML = """%YAML:1.0
---
calibration_time: "Mon Dec 14 2026"
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 612.3, 0., 318.2, 0., 608.9, 243.7, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.28, 0.09, 1.2e-3, -8e-4, -0.012 ]
avg_reprojection_error: 0.21
"""


def test_opencv4_calibration_sample_output(tmp_path):
    """The file OpenCV 4's calibration sample writes (YAML 1.0 header, which PyYAML rejects)."""
    p = tmp_path / "out_camera_data.yml"
    p.write_text(OPENCV4_YAML)
    with pytest.raises(yaml.YAMLError):
        yaml.safe_load(OPENCV4_YAML)
    check(load_calibration(p))


def test_opencv_eight_coefficients_with_zero_rational_terms_are_plumb_bob(tmp_path):
    cal = load_calibration(write_opencv(tmp_path, "c8.yml", d=D + [0.0, 0.0, 0.0]))
    np.testing.assert_array_equal(cal.distortion, D)
    cal4 = load_calibration(write_opencv(tmp_path, "c4.yml", d=D[:4]))
    assert cal4.k3 == 0.0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (dict(camera_matrix=None), "camera_matrix: missing"),
        (dict(image_width=None), "image_width: missing"),
        (dict(distortion_model="rational_polynomial"), "distortion_model: unsupported 'rational_polynomial'"),
        (
            dict(camera_matrix={"rows": 3, "cols": 3, "data": [1.0] * 8}),
            "camera_matrix.data: has 8 numbers, rows x cols = 3 x 3 needs 9",
        ),
        (dict(camera_matrix={"rows": 2, "cols": 3, "data": [1.0] * 6}), "camera_matrix: must be 3 x 3, got 2 x 3"),
        (
            dict(distortion_coefficients={"rows": 1, "cols": 4, "data": D[:4]}),
            "distortion_coefficients: plumb_bob needs 1 x 5",
        ),
        (dict(camera_matrix={"rows": 3, "cols": 3, "data": [612.3, 0, 318.2, 0, ".nan", 243.7, 0, 0, 1]}), "must be"),
        (
            dict(camera_matrix={"rows": 3, "cols": 3, "data": [-612.3, 0, 318.2, 0, 608.9, 243.7, 0, 0, 1]}),
            r"camera_matrix\[0\]\[0\] \(fx\): must be a finite number > 0",
        ),
        (
            dict(camera_matrix={"rows": 3, "cols": 3, "data": [612.3, 0.5, 318.2, 0, 608.9, 243.7, 0, 0, 1]}),
            r"camera_matrix\[0\]\[1\]: skew must be 0",
        ),
        (dict(image_height=0), "image_height: must be a whole number of pixels >= 1"),
        (dict(projection_matrix={"rows": 3, "cols": 3, "data": [1.0] * 9}), "projection_matrix: must be 3 x 4"),
    ],
)
def test_bad_ros_files_name_the_file_and_field(tmp_path, override, message):
    p = write_ros(tmp_path, **override)
    with pytest.raises(CalibrationError, match=message) as e:
        load_calibration(p)
    msg = str(e.value)
    assert msg.startswith(str(p) + ": ") and "\n" not in msg


def test_non_finite_number_in_ros_file(tmp_path):
    p = tmp_path / "nan.yaml"
    p.write_text(yaml.safe_dump(ros_doc()).replace("612.3", ".nan"))
    with pytest.raises(CalibrationError, match=r"camera_matrix.data\[0\]: must be finite"):
        load_calibration(p)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(k=None), "camera_matrix: missing"),
        (dict(width=None), "image_width: missing"),
        (dict(k=np.eye(3)[:2]), "camera_matrix: must be 3 x 3, got 2 x 3"),
        (dict(d=D + [0.1, 0.0, 0.0]), "distortion_coefficients: unsupported distortion model"),
        (dict(d=D[:3]), "distortion_coefficients: OpenCV takes 4, 5, 8, 12 or 14 coefficients, got 3"),
        (dict(d=[np.inf] + D[1:]), r"distortion_coefficients.data\[0\]: must be finite"),
        (dict(k=[[612.3, 0, 318.2], [0, 608.9, 243.7], [0, 0, 2.0]]), r"camera_matrix\[2\]\[2\]: must be 1"),
    ],
)
@pytest.mark.parametrize("name", ["bad.yml", "bad.xml"])
def test_bad_opencv_files_name_the_file_and_field(tmp_path, kwargs, message, name):
    p = write_opencv(tmp_path, name, **kwargs)
    with pytest.raises(CalibrationError, match=message) as e:
        load_calibration(p)
    msg = str(e.value)
    assert msg.startswith(str(p) + ": ") and "\n" not in msg


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(CalibrationError, match="nope.yaml: no such calibration file") as e:
        load_calibration(tmp_path / "nope.yaml")
    assert "\n" not in str(e.value)
    p = tmp_path / "broken.yaml"
    p.write_text("image_width: [640\n")
    with pytest.raises(CalibrationError, match="not valid YAML") as e:
        load_calibration(p)
    assert "\n" not in str(e.value)
    x = tmp_path / "broken.xml"
    x.write_text("<?xml version='1.0'?>\n<opencv_storage><camera_matrix>")
    with pytest.raises(CalibrationError, match="broken.xml: ") as e:
        load_calibration(x)
    assert "\n" not in str(e.value)


def test_missing_packages_name_the_extra(tmp_path, monkeypatch):
    real_import = builtins.__import__

    def no_yaml(name, *args, **kwargs):
        if name == "yaml" or name.startswith("yaml."):
            raise ImportError("No module named 'yaml'")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(__import__("sys").modules, "yaml")
    monkeypatch.setattr(builtins, "__import__", no_yaml)
    monkeypatch.setattr(importlib, "import_module", lambda n: no_yaml(n))
    with pytest.raises(MissingDependencyError, match=r"'pyyaml'.*pip install 'visrhc\[camera\]'") as e:
        load_calibration(write_ros(tmp_path))
    assert "\n" not in str(e.value)

"""A pixel camera loaded from a ROS ``camera_info`` file.

``examples/camera_info.yaml`` is read twice: by :func:`visrhc.camera.calibration.load_calibration`
(the intrinsics, the plumb_bob distortion), and by a scenario whose ``[camera]`` table names it
with ``calibration_file``: the seed task seen by that camera, run with the proposed method.
Needs the ``camera`` extra (PyYAML, OpenCV).

``VISRHC_EXAMPLE_DURATION`` (seconds, default: the scenario's) shortens the run.
"""

import os
import tempfile
from pathlib import Path

import visrhc
from visrhc.camera.calibration import load_calibration

HERE = Path(__file__).resolve().parent
info = HERE / "camera_info.yaml"

cal = load_calibration(info)
print(f"{cal.path}: {cal.width}x{cal.height} px, fx={cal.fx}, fy={cal.fy}, distortion {cal.distortion}")

# The seed task with this camera: every table of the shipped seed_pixels scenario but its camera.
text = (Path(visrhc.__file__).parent / "scenarios" / "seed_pixels.toml").read_text(encoding="utf-8")
head, _, rest = text.partition("[camera]")
rest = rest[rest.index("\n[") :]
with tempfile.TemporaryDirectory() as tmp:
    scenario_file = Path(tmp) / "ros_camera.toml"
    scenario_file.write_text(f'{head}[camera]\ncalibration_file = "{info}"\nmargin_px = 10\n{rest}', encoding="utf-8")
    scenario = visrhc.Scenario.load(scenario_file)
if "VISRHC_EXAMPLE_DURATION" in os.environ:
    scenario = scenario.with_overrides({"simulation.duration": float(os.environ["VISRHC_EXAMPLE_DURATION"])})

result = visrhc.simulate(scenario, log=False)
m = result.metrics
print(f"{result.status}: min FOV margin {m['min_fov_margin']:+.4f}, final error {m['final_position_error_m']:.2e} m")

"""Bad MuJoCo scenarios: one line naming the field, before any physics runs."""

from __future__ import annotations

import os

import pytest

from tests.conftest import ROOT, one_error_line, run_cli, variant
from tests.mujoco.conftest import SCENARIO
from tests.mujoco.test_models import OWN_PLANT, OWN_UR5E, own_scenario

PLANT = '[plant]\nkind = "mujoco"\nmodel = "ur5e"\n'

# (edit of the shipped scenario, the message's start)
EDITS = [
    ((PLANT, '[plant]\nkind = "kinematic"\nmodel = "ur5e"\n'), 'plant.kind: must be "mujoco"'),
    ((PLANT, PLANT + "speed = 2\n"), "plant.speed: unknown field"),
    ((PLANT, '[plant]\nkind = "mujoco"\nmodel = 5\n'), "plant.model: must be"),
    ((PLANT, '[plant]\nkind = "mujoco"\nmodel = "nowhere.xml"\n'), "plant.model: "),
    ((PLANT, '[plant]\nkind = "mujoco"\nmodel = "/dev/zero"\n'), "plant.model: /dev/zero: not a regular file"),
    ((PLANT, PLANT + 'camera = "eye"\n'), "plant.camera: no camera 'eye' in the model"),
    ((PLANT, PLANT + 'joints = ["a", "b", "c", "d", "e", "f"]\n'), "plant.joints[0]: no joint 'a' in the model"),
    ((PLANT, PLANT + 'joints = ["shoulder_pan"]\n'), "plant.joints: 1 joints, but robot.model = 'ur5e' has 6"),
    ((PLANT, PLANT + 'actuators = ["x"]\n'), "plant.actuators: 1 actuators"),
    (('model = "ur5e"\nik_seed = [0.0, -1.57, 1.57, -1.57, -1.57, 0.0]', 'model = "panda"'),
     "plant.joints: 6 joints, but robot.model = 'panda' has 7"),
    (("frame_rate = 30.0", "frame_rate = 0.0"), "camera.frame_rate: must be a positive number"),
    (("frame_rate = 30.0", "frame_rate = -30.0"), "camera.frame_rate: must be a positive number"),
    (("frame_rate = 30.0", 'frame_rate = "fast"'), "camera.frame_rate: must be a positive number"),
    (("frame_rate = 30.0", "frame_rate = 501.0"), "camera.frame_rate: 501.0 Hz is above the control rate 500 Hz"),
    (("frame_rate = 30.0", "frame_rate = 30.0\nfx = 500.0"), "camera.fx: the MuJoCo model's camera gives"),
    (('texture = "apriltag"\n', ""), "target.tags: a MuJoCo plant renders AprilTags"),
    (("[robot.target_in_base]", "[robot.hand_eye]\nposition = [0.0, 0.0, 0.06]\n\n[robot.target_in_base]"),
     "robot.hand_eye: not where the model puts camera 'flange_camera' on the flange"),
]


@pytest.mark.parametrize(("edit", "message"), EDITS, ids=[m.split(":")[0] + ":" + e[1][:20] for e, m in EDITS])
def test_bad_mujoco_scenarios_fail_in_one_line_naming_the_field(mujoco, tmp_path, edit, message):
    from visrhc._core import ScenarioError
    from visrhc.mujoco.run import load_scenario

    path = tmp_path / "bad.toml"
    path.write_text(variant(SCENARIO.read_text(), *edit))
    with pytest.raises(ScenarioError) as e:
        load_scenario(path)
    text = str(e.value)
    assert text.startswith(message) and "\n" not in text, text


def write_model(tmp_path, old, new, plant=OWN_PLANT):
    return own_scenario(tmp_path, variant(OWN_UR5E, old, new), plant)


MODEL_EDITS = [
    (('<velocity name="v3" joint="j3" kv="300"', '<motor name="v3" joint="j3"'),
     "plant.actuators[2]: actuator 'v3' is not a velocity interface"),
    (('<velocity name="v3" joint="j3" kv="300"', '<position name="v3" joint="j3" kp="300"'),
     "plant.actuators[2]: actuator 'v3' is not a velocity interface"),
    (('<velocity name="v3" joint="j3"', '<velocity name="v3" joint="j4"'),
     "plant.actuators[2]: actuator 'v3' does not drive joint 'j3'"),
    (('<joint name="j2" axis="0 0 1" range="-6.2831853 6.2831853"', '<joint name="j2" type="slide" axis="0 0 1"'),
     "plant.joints[1]: joint 'j2' is not a hinge"),
    (('<joint name="j2" axis="0 0 1"', '<joint name="j2" axis="0 1 0"'),
     "plant.joints: the model's camera does not move as robot.model = 'ur5e' moves it"),
    (("</worldbody>", "<body></worldbody>"), "plant.model: "),
]


@pytest.mark.parametrize(("edit", "message"), MODEL_EDITS, ids=[m.split(":")[0] for _, m in MODEL_EDITS])
def test_bad_user_models_fail_in_one_line_naming_the_field(mujoco, tmp_path, edit, message):
    from visrhc._core import ScenarioError
    from visrhc.mujoco.run import load_scenario

    with pytest.raises(ScenarioError) as e:
        load_scenario(write_model(tmp_path, *edit))
    text = str(e.value)
    assert text.startswith(message) and "\n" not in text, text


def test_the_command_line_says_a_bad_model_and_a_missing_egl_in_one_line(mujoco, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(variant(SCENARIO.read_text(), PLANT, PLANT + 'camera = "eye"\n'))
    line = one_error_line(run_cli("run", str(bad), "--out", str(tmp_path / "out")))
    assert line.startswith("visrhc: error: plant.camera: no camera 'eye'"), line
    assert not (tmp_path / "out").exists()
    # An EGL that cannot start (a device this machine does not have): one line, no files.
    env = {**os.environ, "MUJOCO_GL": "egl", "MUJOCO_EGL_DEVICE_ID": "4096"}
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "visrhc.cli", "run", str(SCENARIO), "--out", str(tmp_path / "out2")],
        capture_output=True, text=True, env=env, cwd=ROOT, timeout=300,
    )
    line = one_error_line(r)
    assert line.startswith("visrhc: error: plant.kind: MuJoCo cannot render offscreen (MUJOCO_GL=egl; needs EGL"), line
    assert not (tmp_path / "out2").exists()

"""The shipped MJCF models against the project's own arm kinematics, and a user's own robot."""

from __future__ import annotations

import numpy as np
import pytest

import visrhc
from tests.conftest import variant
from tests.mujoco.conftest import SCENARIO

#: The shipped models' camera in the flange frame: 5 cm along z, turned by π about x.
G_FC = np.array([[1.0, 0, 0, 0], [0, -1, 0, 0], [0, 0, -1, 0.05], [0, 0, 0, 1]])


def camera_pose(mujoco, model, data, cam, q):
    data.qpos[: len(q)] = q
    mujoco.mj_forward(model, data)
    g = np.eye(4)
    g[:3, :3] = data.cam_xmat[cam].reshape(3, 3)
    g[:3, 3] = data.cam_xpos[cam]
    return g


@pytest.mark.parametrize("name", ["ur5e", "panda"])
def test_shipped_model_camera_matches_the_arm_kinematics(mujoco, name):
    from visrhc.mujoco.models import shipped_model_path

    model = mujoco.MjModel.from_xml_path(str(shipped_model_path(name)))
    data = mujoco.MjData(model)
    cam = model.camera("flange_camera").id
    arm = visrhc.Arm(name, G_FC)
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(200):
        q = rng.uniform(arm.lower, arm.upper)
        worst = max(worst, np.abs(camera_pose(mujoco, model, data, cam, q) - arm.camera_pose(q)).max())
    assert worst < 1e-12, worst
    # The model's limits are the preset's.
    j = [model.actuator_trnid[a, 0] for a in range(model.nu)]
    np.testing.assert_allclose(model.jnt_range[j, 0], arm.lower, rtol=0, atol=1e-15)
    np.testing.assert_allclose(model.jnt_range[j, 1], arm.upper, rtol=0, atol=1e-15)
    np.testing.assert_allclose(model.actuator_ctrlrange[:, 1], arm.velocity_limits, rtol=0, atol=1e-15)
    assert (model.jnt_actfrclimited[j] == 1).all() and (model.jnt_actfrcrange[j, 1] > 0).all()


# A UR5e written another way: one body per joint placed by the DH row's transform folded
# into the child (θ offsets 0), joints and camera named otherwise, a damper-type velocity
# actuator, a different camera mount (hand-eye from the model) and extra bodies.
OWN_UR5E = """<mujoco model="my_arm">
  <compiler angle="radian"/>
  <option timestep="0.0005"/>
  <visual><global offwidth="320" offheight="240"/><quality shadowsize="0" offsamples="0"/></visual>
  <worldbody>
    <body name="pedestal" pos="1 1 0"><geom type="box" size="0.1 0.1 0.1" contype="0" conaffinity="0"/></body>
    <body name="b1">
        <inertial pos="0 0 0.05" mass="3" diaginertia="0.02 0.02 0.02"/>
      <joint name="j1" axis="0 0 1" range="-6.2831853 6.2831853" armature="0.5"/>
      <body name="b2" pos="0 0 0.1625" euler="1.5707963267948966 0 0">
        <inertial pos="-0.2 0 0" mass="8" diaginertia="0.1 0.1 0.1"/>
        <joint name="j2" axis="0 0 1" range="-6.2831853 6.2831853" armature="0.5"/>
        <body name="b3" pos="-0.425 0 0">
        <inertial pos="-0.2 0 0" mass="3" diaginertia="0.04 0.04 0.04"/>
          <joint name="j3" axis="0 0 1" range="-6.2831853 6.2831853" armature="0.3"/>
          <body name="b4" pos="-0.3922 0 0">
        <inertial pos="0 0 0.05" mass="1.4" diaginertia="0.003 0.003 0.003"/>
            <joint name="j4" axis="0 0 1" range="-6.2831853 6.2831853" armature="0.1"/>
            <body name="b5" pos="0 0 0.1333" euler="1.5707963267948966 0 0">
        <inertial pos="0 0 0.05" mass="1.3" diaginertia="0.002 0.002 0.002"/>
              <joint name="j5" axis="0 0 1" range="-6.2831853 6.2831853" armature="0.1"/>
              <body name="b6" pos="0 0 0.0997" euler="-1.5707963267948966 0 0">
        <inertial pos="0 0 0.05" mass="0.4" diaginertia="0.001 0.001 0.001"/>
                <joint name="j6" axis="0 0 1" range="-6.2831853 6.2831853" armature="0.1"/>
                <camera name="wrist_cam" pos="0.01 0 0.1596" euler="3.141592653589793 0 0.2" fovy="60"
                        resolution="320 240"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="v1" joint="j1" kv="400" ctrlrange="-3.14159 3.14159"/>
    <velocity name="v2" joint="j2" kv="400" ctrlrange="-3.14159 3.14159"/>
    <velocity name="v3" joint="j3" kv="300" ctrlrange="-3.14159 3.14159"/>
    <velocity name="v4" joint="j4" kv="60" ctrlrange="-3.14159 3.14159"/>
    <velocity name="v5" joint="j5" kv="60" ctrlrange="-3.14159 3.14159"/>
    <velocity name="v6" joint="j6" kv="60" ctrlrange="-3.14159 3.14159"/>
  </actuator>
</mujoco>
"""

OWN_PLANT = """[plant]
kind = "mujoco"
model = "my_arm.xml"
camera = "wrist_cam"
joints = ["j1", "j2", "j3", "j4", "j5", "j6"]
actuators = ["v1", "v2", "v3", "v4", "v5", "v6"]
"""


def own_scenario(tmp_path, model=OWN_UR5E, plant=OWN_PLANT):
    (tmp_path / "my_arm.xml").write_text(model)
    text = variant(SCENARIO.read_text(), '[plant]\nkind = "mujoco"\nmodel = "ur5e"\n', plant)
    # No margin: the wider 60° camera leaves room.
    text = variant(text, "margin_px = 10.0\n", "")
    path = tmp_path / "own.toml"
    path.write_text(text)
    return path


def test_a_users_own_robot_works_when_it_names_its_camera_and_joints(mujoco, egl, tmp_path):
    from visrhc.mujoco.run import load_scenario, run

    ms = load_scenario(own_scenario(tmp_path))
    intr = ms.scenario.intrinsics
    assert (intr.width, intr.height) == (320, 240)
    assert intr.fx == pytest.approx(120 / np.tan(np.radians(30)), rel=1e-14)
    assert ms.arm.kind == ["velocity"] * 6
    # The hand-eye comes from the model: the model's camera seen from the preset's flange is
    # the same pose at every configuration, the scenario's robot.hand_eye.
    he = ms.scenario._core.value_in_effect("robot.hand_eye")
    g_he = visrhc.se3_exp(np.r_[np.zeros(3), he["rotation_vector"]])
    g_he[:3, 3] = he["position"]
    expected = np.eye(4)
    expected[:3, :3] = visrhc.se3_exp([0, 0, 0, np.pi, 0, 0])[:3, :3] @ visrhc.se3_exp([0, 0, 0, 0, 0, 0.2])[:3, :3]
    expected[:3, 3] = [0.01, 0.0, 0.06]
    np.testing.assert_allclose(g_he, expected, rtol=0, atol=1e-12)
    model, data = ms.arm.model, mujoco.MjData(ms.arm.model)
    arm = visrhc.Arm("ur5e", g_he)
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 6)
        g_mj = camera_pose(mujoco, model, data, ms.arm.camera, q)
        np.testing.assert_allclose(arm.camera_pose(q), g_mj, rtol=0, atol=1e-12)
    # A short closed loop runs on it, every sample from MuJoCo's state.
    ms.scenario = ms.scenario.with_overrides({"simulation.duration": 0.2})
    r = run(ms)
    assert r.status == "ok", r.message
    assert len(r.log["t"]) == 100 and r.log["visible"][0].all()


"""A moving target on the MuJoCo plant: the tags' mocap body follows the core's target
motion, and the core's target poses are the plant's."""

from __future__ import annotations

import numpy as np
import pytest

import visrhc
from tests.conftest import variant
from tests.mujoco.conftest import SCENARIO

MOTIONS = {
    "constant": '[target.motion]\nkind = "constant"\ntwist = [0.02, -0.01, 0.0, 0.0, 0.0, 0.1]\n',
    "sinusoidal": ('[target.motion]\nkind = "sinusoidal"\namplitude = [0.03, 0.0, 0.01, 0.0, 0.0, 0.2]\n'
                   "frequency_hz = 2.0\nphase = 0.3\noffset = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n"),
}


def moving(tmp_path, kind, duration="0.3"):
    text = variant(SCENARIO.read_text(), "duration = 6.0", f"duration = {duration}")
    text = variant(text, "[initial]", MOTIONS[kind] + "\n[initial]")
    (tmp_path / "m.toml").write_text(text)
    return tmp_path / "m.toml"


def test_the_cores_target_poses_integrate_a_constant_twist_to_its_exponential(mujoco, tmp_path):
    from visrhc.mujoco.run import load_scenario

    ms = load_scenario(moving(tmp_path, "constant"))
    v = np.array([0.02, -0.01, 0.0, 0.0, 0.0, 0.1])
    times = [0.0, 0.002, 0.1, 0.101, 0.25]
    poses = ms.scenario._core.target_poses(times)
    for t, g in zip(times, poses, strict=True):
        np.testing.assert_allclose(g, ms.g_wo @ visrhc.se3_exp(v * t), rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match="times"):
        ms.scenario._core.target_poses([0.2, 0.1])


def test_the_cores_target_poses_are_its_own_plants(tmp_path):
    """The core's arm plant moves the target: g_bo(t) = g_bc(q(t)) g_co(t) from its log."""
    text = variant((visrhc.Scenario.load("ur5e_seed").to_toml()), "[initial]", MOTIONS["sinusoidal"] + "\n[initial]")
    sc = visrhc.Scenario.from_toml(text).with_overrides({"simulation.duration": 0.5})
    res = visrhc.simulate(sc)
    a = res.arrays
    he = sc._core.value_in_effect("robot.hand_eye")
    g_fc = visrhc.se3_exp(np.r_[np.zeros(3), he["rotation_vector"]])
    g_fc[:3, 3] = he["position"]
    arm = visrhc.Arm("ur5e", g_fc)
    poses = sc._core.target_poses(a["t"].tolist())
    for k in range(0, len(a["t"]), 50):
        np.testing.assert_allclose(np.asarray(arm.camera_pose(a["q"][k])) @ a["g_co"][k], poses[k], rtol=0,
                                   atol=1e-12)


@pytest.mark.parametrize("kind", sorted(MOTIONS))
def test_the_tags_body_in_mujoco_is_the_cores_target_pose(mujoco, egl, tmp_path, kind):
    from visrhc.mujoco.run import load_scenario, run

    ms = load_scenario(moving(tmp_path, kind))
    r = run(ms)
    assert r.status == "ok", r.message
    t = r.log["t"]
    core = ms.scenario._core.target_poses(t.tolist())
    assert np.abs(core[-1][:3, 3] - core[0][:3, 3]).max() > 1e-3  # the target moved
    for k in (0, 1, 17, 100, len(t) - 1):
        np.testing.assert_allclose(r.log["g_wo"][k], core[k], rtol=0, atol=1e-12)
    # Each tag's body rides on the target body as the scenario places it.
    from visrhc.mujoco.plant import MujocoArmPlant

    plant = MujocoArmPlant(ms.arm, ms.q0)
    tags = ms.scenario._core.value_in_effect("target.tags")
    for k in (0, 77, len(t) - 1):
        plant.place_target(core[k])
        plant.forward()
        for tag in tags:
            b = mujoco.mj_name2id(ms.arm.model, mujoco.mjtObj.mjOBJ_BODY, f"tag{tag['id']}_body")
            g_ot = visrhc.se3_exp(np.r_[np.zeros(3), tag["rotation_vector"]])
            g_ot[:3, 3] = tag["position"]
            want = core[k] @ g_ot
            np.testing.assert_allclose(plant.data.xpos[b], want[:3, 3], rtol=0, atol=1e-12)
            np.testing.assert_allclose(plant.data.xmat[b].reshape(3, 3), want[:3, :3], rtol=0, atol=1e-12)
    # The truth is the moving target's: g_co = g_wc⁻¹ g_wo at every sample.
    for k in (0, 50, len(t) - 1):
        np.testing.assert_allclose(r.log["g_co"][k], np.linalg.solve(_camera(ms, r.log["q"][k]), core[k]),
                                   rtol=0, atol=1e-11)


def _camera(ms, q):
    from visrhc.mujoco.run import _camera_in_world

    return _camera_in_world(ms.arm.model, ms.arm, q)

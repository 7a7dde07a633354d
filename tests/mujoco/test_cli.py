"""The command line on the shipped MuJoCo seed: validate, and the whole run's verdicts."""

from __future__ import annotations

import json

import numpy as np

from tests.conftest import run_cli


def test_validate_checks_the_mujoco_scenario_with_its_model(mujoco):
    r = run_cli("validate", "mujoco_ur5e_tag", "mujoco_panda_tag")
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [
        "mujoco_ur5e_tag: ok (rhc / navigation, 3000 steps)",
        "mujoco_panda_tag: ok (rhc / navigation, 3000 steps)",
    ]


def test_the_seed_converges_on_the_mujoco_ur5e_with_every_feature_in_view(egl, tmp_path):
    """The seed task with the UR5e's physics and its camera's own frames at 30 Hz: within
    1 mm and 1 mrad of the goal, every feature inside the sensor at every sample."""
    r = run_cli("run", "mujoco_ur5e_tag", "--out", str(tmp_path / "out"), "--quiet")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["status"] == "ok" and m["frames"] == 180 and m["samples"] == 3000
    assert m["converged"] and m["convergence_time_s"] < 6.0
    assert m["all_in_view"]
    log = np.load(tmp_path / "out" / "trajectory.npz")
    assert log["in_view"].all()
    assert log["position_error"][-1] < 1e-3 and log["rotation_error"][-1] < 1e-3
    assert m["final_position_error_m"] == log["position_error"][-1]

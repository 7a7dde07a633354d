"""Scenario files: every validation path reports the field and the reason, in one line."""

import math

import numpy as np
import pytest

import visrhc
from visrhc import Scenario, ScenarioError


def variant(seed_text: str, old: str, new: str) -> str:
    assert old in seed_text, old
    return seed_text.replace(old, new, 1)


def test_seed_loads_with_the_spec_numbers(seed):
    assert seed.name == "seed"
    assert seed.controller == "rhc"
    assert seed.desired_motion == "navigation"
    assert seed.num_steps == 3000
    assert seed.period == 0.002
    assert seed.camera.focal_length == 0.008
    np.testing.assert_allclose(seed.initial_pose[:3, 3], [0.2, 0.2, -1.35])
    np.testing.assert_allclose(seed.goal_pose[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    assert seed.points.shape == (4, 3)


CASES = [
    # (old, new, field path at the start of the message)
    ("focal_length = 0.008", "focal_length = \"x\"", "camera.focal_length"),
    ("focal_length = 0.008", "focal_length = nan", "camera.focal_length"),
    ("focal_length = 0.008", "focal_length = -0.008", "camera.focal_length"),
    ("fov_x = [-0.0023, 0.0023]", "fov_x = [0.0023, -0.0023]", "camera.fov_x"),
    ("fov_y = [-0.0026, 0.0026]", "fov_y = [-0.0026]", "camera.fov_y"),
    ("[-0.1, 0.1, 0.0]", "[-0.1, 0.1]", "target.points[1]"),
    ("[-0.1, -0.1, 0.0]", "[-0.1, inf, 0.0]", "target.points[2][1]"),
    ("points = [[0.1, 0.1, -0.1], ", "points = [", "target.points"),
    ("position = [0.2, 0.2, -1.35]", "position = [0.2, 0.2, 0.05]", "initial"),
    ("position = [0.2, 0.2, -1.35]", "position = [0.7, 0.2, -1.35]", "initial"),
    ("position = [-0.23, -0.3, -1.35]", "position = [-0.9, -0.3, -1.35]", "goal"),
    ("period = 0.002", "period = 0", "simulation.period"),
    ("duration = 6.0", "duration = -1.0", "simulation.duration"),
    ("log_every = 1", "log_every = 0", "simulation.log_every"),
    ("image_noise_std = 0.0", "image_noise_std = -1.0", "simulation.image_noise_std"),
    ("seed = 0", "seed = -1", "simulation.seed"),
    ("q_pc = 10.0", "q_pc = -10.0", "cost.q_pc"),
    ("r = 1.0", "r = [1.0, 2.0]", "cost.r"),
    ("rho = 6.5", "rho = 6.0", "cost.rho"),
    ("rho = 6.5", "rho = 0.0", "cost.rho"),
    ("steps = 10", "steps = 0", "rhc.steps"),
    ("kmax = 5", "kmax = 500", "rhc.kmax"),
    ("zeta = 500.0", "zeta = -1.0", "rhc.zeta"),
    ("fd_step = 1e-6", "fd_step = 0.0", "rhc.fd_step"),
    ("horizon = 0.02", "horizon = -0.02", "rhc.horizon"),
    ("kappa = 1.0", "kappa = 0.0", "planner.kappa"),
    ("k_cd = 2e-5", "k_cd = -2e-5", "planner.k_cd"),
    ("kind = \"navigation\"", "kind = \"potential\"", "planner.kind"),
    ("controller = \"rhc\"", "controller = \"lqr\"", "controller"),
    ("[camera]", "[camera]\nzoom = 2.0", "camera.zoom"),
    ("[camera]", "[camra]\nfocal_length = 1.0\n[camera]", "camra"),
]


@pytest.mark.parametrize(("old", "new", "field"), CASES, ids=[c[2] + ":" + c[1][:20] for c in CASES])
def test_every_validation_error_names_its_field(seed_text, old, new, field):
    with pytest.raises(ScenarioError) as e:
        Scenario.from_toml(variant(seed_text, old, new))
    msg = str(e.value)
    assert msg.startswith(field + ":"), msg
    assert "\n" not in msg


def test_malformed_toml_is_one_line(seed_text):
    with pytest.raises(ScenarioError, match=r"^toml: ") as e:
        Scenario.from_toml(seed_text + "\n[camera\n")
    assert "\n" not in str(e.value)


def test_lemma1_opt_out_carries_a_warning(seed_text):
    s = Scenario.from_toml(variant(seed_text, "rho = 6.5", "rho = 6.0\nallow_lemma1_violation = true"))
    assert len(s.warnings) == 1 and "Lemma 1" in s.warnings[0]


def test_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        Scenario.load(tmp_path / "absent.toml")


def test_overrides_are_checked_again(seed):
    s = seed.with_overrides({"simulation.seed": 7, "initial.position": np.array([0.1, 0.2, -1.3])})
    assert s.to_dict()["simulation"]["seed"] == 7
    with pytest.raises(ScenarioError, match=r"^simulation.period: must be a finite number"):
        seed.with_overrides({"simulation.period": math.nan})
    with pytest.raises(ScenarioError, match=r"^camera.fov_x"):
        seed.with_overrides({"camera.fov_x": [1.0, 2.0, 3.0]})


def test_round_trip_through_toml_and_dict(seed):
    again = Scenario.from_toml(seed.to_toml())
    assert again.to_dict() == seed.to_dict()
    assert Scenario.from_dict(seed.to_dict()).to_dict() == seed.to_dict()


def test_simulate_rejects_unknown_choices(seed):
    with pytest.raises(ValueError, match="controller: must be one of"):
        visrhc.simulate(seed, controller="pid")
    with pytest.raises(TypeError, match="scenario"):
        visrhc.simulate("scenarios/seed.toml")

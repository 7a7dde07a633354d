"""Scenario files: every validation path reports the field and the reason, in one line."""

import math

import numpy as np
import pytest

import visrhc
from visrhc import Scenario, ScenarioError

from ..conftest import REJECTED_EDITS, variant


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



@pytest.mark.parametrize("edit", REJECTED_EDITS, ids=[e.id for e in REJECTED_EDITS])
def test_every_validation_error_names_its_field(edit):
    with pytest.raises(ScenarioError) as e:
        Scenario.from_toml(edit.text())
    msg = str(e.value)
    assert msg.startswith(edit.message), msg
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


def test_the_readmes_scenarios_paths_load_the_shipped_files_from_any_directory(tmp_path, monkeypatch):
    """``scenarios/NAME.toml`` as the README writes it: the shipped file where no such file
    is in the working directory, the local one where there is, and an error naming the
    shipped scenarios where neither is."""
    monkeypatch.chdir(tmp_path)
    shipped = Scenario.load("scenarios/seed_bounded.toml")
    assert shipped.to_dict() == Scenario.load("seed_bounded").to_dict()
    assert shipped.path.parent.name == "scenarios" and shipped.path.is_absolute()
    with pytest.raises(ScenarioError, match=r"^scenarios/nope.toml: no such scenario file \(shipped scenarios, "
                                            r"loadable by name: .*seed_bounded"):
        Scenario.load("scenarios/nope.toml")
    for other in ("other/seed.toml", "scenarios/seed", "./x/scenarios/seed.toml"):
        with pytest.raises(ScenarioError, match="no such scenario file"):
            Scenario.load(other)
    (tmp_path / "scenarios").mkdir()
    local = Scenario.seed().with_overrides({"simulation.seed": 99})
    local.save(tmp_path / "scenarios" / "seed.toml")
    assert Scenario.load("scenarios/seed.toml").to_dict()["simulation"]["seed"] == 99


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

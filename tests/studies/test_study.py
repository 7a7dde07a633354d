"""The study runner, the report writer, the value of a field in effect and a result's setup."""

from __future__ import annotations

import numpy as np
import pytest

import visrhc
from visrhc import registry
from visrhc import tables as report
from visrhc.studies import grid as study
from visrhc.studies.vary import MISSING, value_in_effect

FAULT = {"target.motion": {"kind": "constant", "twist": [0, 0, 100.0, 0, 0, 0]}}


def cells(seed: visrhc.Scenario) -> list[study.Cell]:
    noisy = [seed.with_overrides({"simulation.image_noise_std": 1e-6, "simulation.seed": k}) for k in (1, 2)]
    return [study.Cell(s, "passivity", d, k) for k, s in enumerate(noisy) for d in registry.DESIRED]


def test_the_grid_keeps_the_cells_order_and_its_numbers_do_not_depend_on_jobs(seed) -> None:
    cs = cells(seed)
    one, two = study.run_grid(cs), study.run_grid(cs, jobs=2)
    assert [o.cell for o in one.outcomes] == cs == [o.cell for o in two.outcomes]
    for a, b in zip(one.outcomes, two.outcomes, strict=True):
        assert a.metrics == b.metrics and a.compute_time_s > 0.0 and a.result is None
        assert a.metrics["controller"] == a.cell.controller and a.metrics["desired_motion"] == a.cell.desired
    # The two noise seeds give different runs, so the order is really checked.
    assert one.outcomes[0].metrics != one.outcomes[2].metrics
    assert one.all_ok and one.faults() == {} and one.jobs == 1 and two.jobs == 2
    assert one.compute_time_s == pytest.approx(sum(o.compute_time_s for o in one.outcomes))


def test_faults_are_counted_by_status_and_results_kept_on_request(seed) -> None:
    progress: list[tuple[int, int]] = []
    grid = study.run_grid(
        [study.Cell(seed, "passivity", "constant"), study.Cell(seed.with_overrides(FAULT), "passivity", "constant")],
        progress=lambda done, total: progress.append((done, total)),
        keep_results=True,
    )
    assert progress == [(1, 2), (2, 2)]
    ok, fault = grid.outcomes
    assert ok.ok and not fault.ok and fault.status == "image_plane"
    assert grid.faults() == {"image_plane": 1} and not grid.all_ok
    assert isinstance(ok.result, visrhc.SimulationResult) and ok.result.metrics is ok.metrics


@pytest.mark.parametrize("jobs", [1, 2])
def test_an_error_in_a_cell_propagates(seed, jobs: int) -> None:
    with pytest.raises(ValueError, match="controller: must be one of"):
        study.run_grid([study.Cell(seed, "passivity", "constant"), study.Cell(seed, "pid", "constant")], jobs=jobs)


def test_solver_timings_are_read_from_the_results_timings_apart_from_its_metrics(seed) -> None:
    rhc = visrhc.simulate(seed.with_overrides({"simulation.duration": 0.2}), controller="rhc", desired="constant")
    t = study.solver_timings(rhc)
    assert set(t) == set(study.TIMING_NAMES)
    assert 0.0 < t["solver.update_us_p50"] <= t["solver.update_us_max"]
    assert t["solver.update_us_p50"] == rhc.timings["update_us_p50"]
    assert "update_us_p50" not in rhc.metrics["solver"]  # wall-clock figures stay out of the metrics
    pas = visrhc.simulate(seed.with_overrides({"simulation.duration": 0.2}), controller="passivity")
    assert pas.timings is None and study.solver_timings(pas) == {}


def test_report_numbers_tables_and_command() -> None:
    assert [report.num(v) for v in (None, True, False, float("nan"), 0.000123456, 12345.678, 7)] == [
        "never", "yes", "no", "n/a", "0.0001235", "1.235e+04", "7"]
    assert report.num(None, none="—") == "—" and report.num(2.0 / 3.0, 3) == "0.667"
    assert report.markdown_table(["a/b", "c/d"], [("x", ["1", "2"]), ("y", ["3", "4"])]) == (
        "| | `a/b` | `c/d` |\n| --- | --- | --- |\n| x | 1 | 2 |\n| y | 3 | 4 |")
    assert report.text_table([["run", "status"], ["rhc/navigation", "ok"]]) == (
        "run             status\nrhc/navigation  ok")
    assert report.command_line(["visrhc", "run", "my dir/s.toml", 3]) == "visrhc run 'my dir/s.toml' 3"
    assert report.command_section(None) == []
    assert report.command_section("visrhc x") == ["## Command", "", "```", "visrhc x", "```", ""]


def test_statuses_compare_by_value() -> None:
    class RunStatus(str):  # a str enum member has the value as .value
        value = "ok"

    assert registry.is_ok("ok") and registry.is_ok(RunStatus("ok")) and not registry.is_ok("image_plane")
    assert registry.status_text(RunStatus("ok")) == "ok"
    assert registry.run_key("rhc", "navigation") == "rhc/navigation"


def test_value_in_effect_agrees_with_the_core_defaults(seed) -> None:
    d = seed.to_dict()
    assert "estimate_position" not in d["initial"]
    assert value_in_effect(seed, "initial.position") == d["initial"]["position"]
    assert list(value_in_effect(seed, "initial.estimate_position")) == list(d["initial"]["position"])
    assert value_in_effect(seed, "cost.no_such_field") is MISSING
    # With the run's own values: what the core makes of the same scenario.
    p, w = [0.21, 0.18, -1.3], [0.02, -0.03, 0.05]
    varied = {"initial.position": p, "initial.rotation_vector": w}
    ran = seed.with_overrides(varied)
    est_p = value_in_effect(seed, "initial.estimate_position", varied)
    est_w = value_in_effect(seed, "initial.estimate_rotation_vector", varied)
    assert list(est_p) == p and list(est_w) == w
    np.testing.assert_array_equal(ran.initial_estimate[:3, 3], est_p)
    explicit = seed.with_overrides(
        {**varied, "initial.estimate_position": est_p, "initial.estimate_rotation_vector": est_w})
    np.testing.assert_array_equal(explicit.initial_estimate, ran.initial_estimate)


def test_a_result_keeps_its_setup_not_its_scenario(seed) -> None:
    r = visrhc.simulate(seed.with_overrides({"simulation.duration": 0.1}), controller="passivity")
    assert r.setup.name == seed.name and r.setup.period == seed.period
    np.testing.assert_array_equal(r.setup.goal_pose, seed.goal_pose)
    np.testing.assert_array_equal(r.setup.points, seed.points)
    assert r.setup.camera.fov_x == seed.camera.fov_x
    assert not hasattr(r, "scenario")
    np.testing.assert_allclose(r.position_error(), r.g_co[:, :3, 3] - seed.goal_pose[:3, 3], rtol=0, atol=0)
    bare = visrhc.SimulationResult(r.metrics, r.arrays)
    with pytest.raises(ValueError, match="^setup: "):
        bare.position_error()

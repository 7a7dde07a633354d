"""The paper's Section VI comparison (Figs. 4-5) on the seed scenario, and `visrhc reproduce`.

Every claim is checked for both controllers.
"""

import json
from functools import cache
from pathlib import Path

import numpy as np
import pytest

import visrhc
from visrhc import cli

CONTROLLERS = ["rhc", "passivity"]


@cache
def _seed() -> visrhc.Scenario:
    return visrhc.Scenario.seed()


@cache
def run(controller: str, desired: str) -> visrhc.SimulationResult:
    return visrhc.simulate(_seed(), controller=controller, desired=desired)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_proposed_keeps_every_feature_in_view_and_converges(controller: str) -> None:
    m = run(controller, "navigation").metrics
    assert m["status"] == "ok", m["status_detail"]
    assert m["min_fov_margin"] > 0.0, m["min_fov_margin"]
    assert m["fov_violation_fraction"] == 0.0
    assert m["convergence_time_s"] is not None
    assert m["final_position_error_m"] < 1e-3 and m["final_rotation_error_rad"] < 1e-3


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_previous_leaves_the_view_on_the_way_and_still_converges(controller: str) -> None:
    m = run(controller, "constant").metrics
    assert m["status"] == "ok", m["status_detail"]
    assert m["min_fov_margin"] < 0.0, m["min_fov_margin"]
    assert m["fov_violation_fraction"] > 0.0
    assert m["convergence_time_s"] is not None
    # Leaving and coming back: the first and the last image are inside D.
    camera = _seed().camera
    r = run(controller, "constant")
    for k in (0, -1):
        assert camera.in_view(r.g_co[k], _seed().points).all()


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_proposed_depth_error_grows_then_shrinks(controller: str) -> None:
    r = run(controller, "navigation")
    dz = np.abs(r.position_error()[:, 2])
    k = int(np.argmax(dz))
    assert 0 < k < len(dz) - 1, k
    # The camera backs away: well above both ends (SPEC: |z| 1.35 m → ≈ 2.9 m → 1.35 m).
    assert dz[k] > 0.5, dz[k]
    assert dz[k] > 100.0 * max(dz[0], dz[-1]), (dz[0], dz[k], dz[-1])
    assert dz[-1] < 1e-3
    # Fig. 5 of the paper: x and y end near zero too, from well away.
    pe = r.position_error()
    assert np.all(np.abs(pe[0, :2]) > 0.4) and np.all(np.abs(pe[-1, :2]) < 1e-3)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_planner_phi_is_non_increasing_along_the_proposed_run(controller: str) -> None:
    r = run(controller, "navigation")
    phi = r.nav_phi
    assert np.all(np.isfinite(phi))
    assert np.all(np.diff(phi) <= 0.0), float(np.max(np.diff(phi)))
    p = r.metrics["planner"]
    assert p["phi_monotone"] is True
    assert p["stalled"] is False and p["stall_time_s"] is None
    assert p["desired_always_in_view"] is True
    assert p["final_phi"] < 1e-6 and p["final_phi"] == pytest.approx(phi[-1], rel=1e-9, abs=1e-15)


def test_reproduce_seed_cli_writes_every_file(tmp_path: Path, capsys) -> None:
    from visrhc.registry import CONTROLLERS as have
    from visrhc.reproduce.bounded import limits_keys
    from visrhc.reproduce.comparison import SENSOR_RUNS
    from visrhc.reproduce.tag import TAG_TAGS, tag_keys
    out = tmp_path / "tmp"
    assert cli.main(["reproduce", "seed", "--out", str(out), "--figures", "all"]) == 0
    stdout = capsys.readouterr().out

    keys = [f"{c}/{d}" for c in have for d in ("navigation", "constant")]
    keys += [f"{c}/{d}@sensor" for c, d in SENSOR_RUNS]
    keys += limits_keys()
    keys += tag_keys()
    for name in ("fig4.png", "fig5.png", "methods.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    comparison = json.loads((out / "comparison.json").read_text())
    assert comparison["scenario"] == "seed"
    assert list(comparison["runs"]) == keys
    assert len(comparison["runs"]) == 2 * len(have) + len(SENSOR_RUNS) + len(limits_keys()) + len(tag_keys())
    for key in keys:
        r = comparison["runs"][key]
        c, d = key.split("@")[0].split("/")
        variant = key.split("@")[1] if "@" in key else None
        assert r["metrics"]["controller"] == c and r["metrics"]["desired_motion"] == d
        assert r["visibility"] == ("sensor" if variant in ("sensor", *TAG_TAGS) else "ideal")
        assert r["measurement"] == ("rendered" if variant == "tag" else "exact")
        assert r["scenario"] == ("seed_bounded" if variant in ("bounded", "saturate") else
                                 "seed_tag" if variant in TAG_TAGS else "seed")
        assert (r["metrics"].get("limits") is not None) == (variant in ("bounded", "saturate"))
        assert r["compute_time_s"] > 0.0
        # The solvers' wall-clock figures sit apart from the metrics, for the C/GMRES runs only.
        assert set(r["timings"]) == (
            {"solver.update_us_p50", "solver.update_us_max"} if c in ("rhc", "vpc") else set())
        run_dir = out / (f"{c}_{d}" + (f"_{variant}" if variant else ""))
        for name in ("metrics.json", "trajectory.npz", "image_plane.png", "errors.png"):
            assert (run_dir / name).is_file(), run_dir / name
        assert json.loads((run_dir / "metrics.json").read_text()) == r["metrics"]
        assert key in stdout
    assert comparison["total_compute_time_s"] == pytest.approx(
        sum(r["compute_time_s"] for r in comparison["runs"].values())
    )
    assert "total compute time" in stdout
    # The split of the wall time: each part measured, the simulation at least the longest run.
    w = comparison["wall_time_s"]
    assert set(w) == {"simulation", "figures", "writing", "files"} and all(v > 0.0 for v in w.values())
    assert w["simulation"] >= max(r["compute_time_s"] for r in comparison["runs"].values())
    assert f"simulation {w['simulation']:.2f} s" in stdout

    report = (out / "report.md").read_text()
    for key in keys:
        assert f"`{key}`" in report
    assert "![Fig. 4" in report and "(fig4.png)" in report and "(fig5.png)" in report
    assert "visrhc reproduce seed --out" in report
    # The sentences come from the numbers: the previous method's share outside D is quoted.
    # The bounded-vs-clip rows: the bounded problem keeps its bounds and the field of view,
    # the clipped command neither (README, "Bounds on the camera command").
    lb, ls, nb, ns = (comparison["runs"][k]["metrics"] for k in limits_keys())
    assert lb["limits"]["mode"] == "bounded" and ls["limits"]["mode"] == "saturate"
    assert lb["limits"]["max_command_ratio"] < 1.0 < ls["limits"]["max_command_ratio"]
    assert lb["integrated_cost"] < ls["integrated_cost"]
    assert lb["min_fov_margin"] > 0.0 > ls["min_fov_margin"]
    assert f"reaches at most {lb['limits']['max_command_ratio']:.5g} of the bounds" in report
    assert f"saturated on {100 * ls['limits']['saturated_fraction']:.1f} % of the samples" in report
    # With the planner time-scaled to half of each bound (planner, "Time scaling"): the bounded
    # problem keeps the bounds without a fallback and converges; the planner's path stays in
    # view with ϕ monotone, its V_cd slowed to ≈ 0.115 of eq. 34's at most.
    assert nb["limits"]["max_command_ratio"] < 1.0 and nb["limits"]["saturated_fraction"] == 0.0
    assert nb["solver"]["fallbacks"] == 0 and nb["convergence_time_s"] is not None
    assert nb["simulated_time_s"] == pytest.approx(30.0) and ns["convergence_time_s"] is not None
    for m in (nb, ns):
        p = m["planner"]
        assert p["phi_monotone"] and p["desired_always_in_view"] and not p["stalled"]
        assert 0.1 < p["time_scale_min"] < 0.13
        assert m["min_fov_margin"] > 0.0 and m["fov_violation_fraction"] == 0.0
    assert "time_scale_min" not in comparison["runs"][f"{have[0]}/navigation"]["metrics"]["planner"]
    assert f"V_cd scaled by s ∈ [{nb['planner']['time_scale_min']:.3g}, 1]" in report
    prev = comparison["runs"][f"{have[0]}/constant"]["metrics"]
    assert f"{100 * prev['fov_violation_fraction']:.1f}% of the samples" in report
    # The tag rows (visrhc.reproduce.tag): the proposed method converges on the rendered tags,
    # within a few milliseconds of the exact measurement of the same corners.
    tr, te = (comparison["runs"][k]["metrics"] for k in tag_keys()[:2])
    assert tr["status"] == te["status"] == "ok" and tr["features_lost_fraction"] == 0.0
    assert abs(tr["convergence_time_s"] - te["convergence_time_s"]) < 0.05
    assert f"change the convergence time by {tr['convergence_time_s'] - te['convergence_time_s']:+.3f} s" in report

    # The seed task on a UR5e: one row per desired motion, its run directory with the arm's
    # figures, and the row's figures those of the run's metrics.json.
    assert comparison["arm_scenario"] == "ur5e_seed"
    arm_keys = ["ur5e_seed:rhc/navigation", "ur5e_seed:rhc/constant"]
    assert list(comparison["arm_runs"]) == arm_keys
    assert "## The seed task on an arm" in report
    for key in arm_keys:
        r = comparison["arm_runs"][key]
        run_dir = out / r["dir"]
        assert r["dir"] == "ur5e_seed_" + key.split(":")[1].replace("/", "_")
        for name in ("metrics.json", "trajectory.npz", "joints.png", "arm3d.png"):
            assert (run_dir / name).is_file(), run_dir / name
        m = json.loads((run_dir / "metrics.json").read_text())
        assert m == r["metrics"] and m["robot"]["model"] == "ur5e"
        row = next(line for line in report.splitlines() if line.startswith(f"| `{key}` |"))
        assert f"| {m['robot']['peak_joint_speed_ratio']:.4g} |" in row
        assert f"({r['dir']}/arm3d.png)" in report
        assert key in stdout


def test_reproduce_reports_a_bad_scenario_path_in_one_line(tmp_path: Path, capsys) -> None:
    missing = str(tmp_path / "no.toml")
    code = cli.main(["reproduce", "seed", "--out", str(tmp_path / "o"), "--scenario", missing])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such scenario file" in err[0]
    assert not (tmp_path / "o").exists()


def test_with_a_real_sensor_the_previous_method_loses_the_target_and_the_proposed_converges(tmp_path: Path) -> None:
    """The comparison the paper could only describe, on the seed with an initial estimation
    error: the previous method's features leave the image, the observer coasts, and the run ends
    `target_lost`; the planner's run measures every feature and converges. On the seed itself the
    estimate is exact, and the sensor runs equal the ideal ones (the report says so)."""
    from visrhc.reproduce.comparison import reproduce_seed

    c = reproduce_seed(tmp_path / "e", scenario="estimation_error")
    prev, prop = (c["runs"][f"rhc/{d}@sensor"]["metrics"] for d in ("constant", "navigation"))
    assert prev["status"] == "target_lost" and prev["target_lost_time_s"] > 0.0
    assert prev["features_lost_fraction"] > 0.0 and prev["convergence_time_s"] is None
    assert prop["features_lost_fraction"] == 0.0 and prop["convergence_time_s"] is not None
    assert c["runs"]["rhc/constant"]["metrics"]["status"] == "ok"  # an ideal sensor hides it
    # PBVS moves the camera on a straight line and loses the target too; IBVS, whose image
    # moves on nearly straight lines from this start, measures every feature.
    assert c["runs"]["pbvs/constant@sensor"]["metrics"]["status"] == "target_lost"
    assert c["runs"]["ibvs/constant@sensor"]["metrics"]["features_lost_fraction"] == 0.0
    report = (tmp_path / "e" / "report.md").read_text()
    assert f"loses the target at t = {prev['target_lost_time_s']:.3f} s" in report
    seed = reproduce_seed(tmp_path / "s", tags=False)  # the tag rows: test_reproduce_seed_cli_writes_every_file
    assert seed["runs"]["rhc/constant@sensor"]["metrics"]["integrated_cost"] == \
        seed["runs"]["rhc/constant"]["metrics"]["integrated_cost"]
    assert "to the last digit" in (tmp_path / "s" / "report.md").read_text()

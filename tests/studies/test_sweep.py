"""`visrhc sweep`: variation specs, deterministic draws, invalid variants, outputs and counts.

Kept fast: a few runs each, the passivity controller for most, one small rhc sweep.
"""

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest

import visrhc
from visrhc import cli
from visrhc.studies import grid as study
from visrhc.studies import stats
from visrhc.studies import sweep as sw
from visrhc.studies.vary import Variation, VariationError

from ..conftest import ROOT, SEED

VARY = (
    "initial.position=normal:0.02",
    "initial.estimate_position=uniform:0.05",
    "initial.estimate_rotation_vector=normal:0.05",
    "simulation.image_noise_std=set:1e-6",
)


def rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def passivity_sweep(seed: int = 0, runs: int = 4, vary=VARY, **kw) -> sw.SweepResult:
    return sw.sweep(visrhc.Scenario.load(SEED), runs, vary, controllers=("passivity",), seed=seed, **kw)


def test_same_seed_gives_the_same_runs_csv_whatever_the_jobs_and_another_seed_differs() -> None:
    a = passivity_sweep(seed=7).runs_csv()
    assert passivity_sweep(seed=7).runs_csv() == a
    assert passivity_sweep(seed=7, jobs=2).runs_csv() == a
    b = passivity_sweep(seed=8).runs_csv()
    assert b != a
    ra, rb = rows(a), rows(b)
    assert len(ra) == len(rb) == 4 * 2  # runs × desired (navigation, constant)
    assert ra[0]["initial.position[0]"] != rb[0]["initial.position[0]"]
    # No wall-clock figure in runs.csv: they go to timing.csv.
    assert not any("update_us" in c or "compute_time" in c for c in ra[0])


def test_drawn_values_are_the_base_plus_offsets_of_the_documented_rng_and_are_applied() -> None:
    seed, runs = 3, 4
    result = passivity_sweep(seed=seed, runs=runs)
    table = rows(result.runs_csv())
    base = visrhc.Scenario.load(SEED).to_dict()
    p0 = np.array(base["initial"]["position"])
    r0 = np.array(base["initial"]["rotation_vector"])
    assert "estimate_position" not in base["initial"]  # so the estimate starts from the run's true pose

    rng = np.random.default_rng(seed)
    for i in range(runs):
        dp = rng.normal(0.0, 0.02, 3)
        de = rng.uniform(-0.05, 0.05, 3)
        dr = rng.normal(0.0, 0.05, 3)
        expected = {"initial.position": p0 + dp, "initial.estimate_position": p0 + dp + de,
                    "initial.estimate_rotation_vector": r0 + dr}
        for row in (r for r in table if r["run"] == str(i)):
            for path, v in expected.items():
                got = [float(row[f"{path}[{k}]"]) for k in range(3)]
                assert got == v.tolist(), (i, path)
            assert float(row["simulation.image_noise_std"]) == 1e-6
            assert int(row["simulation.seed"]) == base["simulation"]["seed"] + i
        # The values are those of the scenario that ran.
        variant = result.variants[i]
        ran = variant.scenario.to_dict()
        assert list(ran["initial"]["position"]) == expected["initial.position"].tolist()
        assert list(ran["initial"]["estimate_position"]) == expected["initial.estimate_position"].tolist()
        assert ran["simulation"]["image_noise_std"] == 1e-6
        assert ran["simulation"]["seed"] == i
        np.testing.assert_allclose(variant.scenario.initial_pose[:3, 3], expected["initial.position"], rtol=0, atol=0)
    # The draws do not depend on the number of runs.
    assert result.variants[1].values == passivity_sweep(seed=seed, runs=2).variants[1].values


@pytest.mark.parametrize(
    ("spec", "path", "kind", "value"),
    [
        ("initial.position=normal:0.02", "initial.position", "normal", 0.02),
        ("initial.estimate_position=uniform:5e-2", "initial.estimate_position", "uniform", 0.05),
        ("simulation.image_noise_std=set:1e-6", "simulation.image_noise_std", "set", 1e-6),
        ("initial.position = set: [0.2, 0.1, -1.3]", "initial.position", "set", [0.2, 0.1, -1.3]),
        ("simulation.seed=set:5", "simulation.seed", "set", 5),
    ],
)
def test_variation_specs_parse(spec: str, path: str, kind: str, value) -> None:
    v = Variation.parse(spec)
    assert (v.path, v.kind, v.value) == (path, kind, value)


BAD_SPECS = [
    ("initial.position", "expected PATH=KIND:VALUE"),
    ("initial.position=gauss:0.1", "not one of normal, uniform, set"),
    ("initial.position=normal:-0.1", "≥ 0"),
    ("initial.position=uniform:nan", "≥ 0"),
    ("initial.position=normal:big", "not a number"),
    ("initial.position=normal:", "needs a value"),
    ("initial.positon=normal:0.1", "does not set initial.positon"),
    ("simulation.seed=normal:1", "integer"),
    ("simulation.image_noise_std=set:-1", "simulation.image_noise_std"),
    ("initial.position=set:[1, 2]", "initial.position"),
]


@pytest.mark.parametrize(("spec", "why"), BAD_SPECS)
def test_a_bad_spec_raises_naming_it(spec: str, why: str) -> None:
    with pytest.raises(VariationError, match=why) as e:
        passivity_sweep(runs=1, vary=(spec,))
    assert spec in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize(("spec", "why"), [BAD_SPECS[1], BAD_SPECS[6], BAD_SPECS[7]])
def test_a_bad_spec_on_the_command_line_is_one_line_and_exit_2(tmp_path: Path, capsys, spec: str, why: str) -> None:
    out = tmp_path / "o"
    code = cli.main(["sweep", str(SEED), "--out", str(out), "--runs", "2", "--vary", spec, "--quiet"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and spec in err[0] and why in err[0], err
    assert not out.exists()


def test_a_field_varied_twice_is_a_spec_error() -> None:
    with pytest.raises(VariationError, match="varied twice"):
        passivity_sweep(runs=1, vary=("initial.position=normal:0.01", "initial.position=set:[0.2, 0.2, -1.3]"))


def test_an_invalid_variant_is_counted_as_invalid_not_raised() -> None:
    # 10 cm per axis pushes some initial images out of the field of view (seed 0: run 2 of 6).
    result = passivity_sweep(seed=0, runs=6, vary=("initial.position=normal:0.1",))
    invalid = [v for v in result.variants if not v.valid]
    assert 0 < len(invalid) < 6
    for v in invalid:
        assert v.error.startswith("initial") and "field of view" in v.error
    table = rows(result.runs_csv())
    bad = [r for r in table if r["status"] == "invalid"]
    assert len(bad) == 2 * len(invalid)  # one row per desired motion, none of them run
    assert all(r["status_detail"] and r["min_fov_margin"] == "" for r in bad)
    s = result.summary()
    assert s["invalid_variants"] == len(invalid)
    for g in s["groups"].values():
        assert g["invalid"] == len(invalid) and g["valid"] == 6 - len(invalid)
        assert "invalid" not in g["faults"]
        assert g["success_rate"] == pytest.approx(g["successes"] / g["valid"])
        assert g["success_interval"] == list(stats.wilson_interval(g["successes"], g["valid"]))


def test_faults_are_rows_with_their_status_and_counted_by_status(monkeypatch) -> None:
    real = study.run_cell

    def faulty(cell, keep=False):
        outcome = real(cell, keep)
        if cell.scenario.to_dict()["simulation"]["seed"] % 2 == 1 and cell.desired == "constant":
            outcome.metrics = dict(outcome.metrics, status="feature_on_image_plane",
                                   status_detail="feature 2 reached z = 0", convergence_time_s=None)
        return outcome

    monkeypatch.setattr(study, "run_cell", faulty)
    result = passivity_sweep(runs=4, vary=("initial.position=normal:0.01",))
    g = result.summary()["groups"]
    assert g["passivity/constant"]["faults"] == {"feature_on_image_plane": 2}
    assert g["passivity/constant"]["ok"] == 2 and g["passivity/constant"]["converged"] == 2
    assert g["passivity/navigation"]["faults"] == {}
    table = rows(result.runs_csv())
    assert [r["status"] for r in table if r["desired"] == "constant"] == ["ok", "feature_on_image_plane"] * 2


def test_cli_writes_every_file_and_the_counts_add_up(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sweep"
    runs = 3
    args = ["sweep", str(SEED), "--out", str(out), "--runs", str(runs), "--seed", "1",
            "--vary", "initial.position=normal:0.01", "--vary", "simulation.image_noise_std=set:1e-7",
            "--controller", "rhc", "--desired", "navigation", "--desired", "constant", "--jobs", "2"]
    assert cli.main(args) == 0
    stdout = capsys.readouterr().out
    assert "rhc/navigation" in stdout and "rhc/constant" in stdout
    for name in ("runs.csv", "summary.json", "summary.md", "sweep.png", "timing.csv"):
        assert (out / name).is_file(), name
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    table = rows((out / "runs.csv").read_text())
    assert len(table) == runs * 2
    for col in ("run", "controller", "desired", "initial.position[2]", "simulation.seed", "status",
                "min_fov_margin", "convergence_time_s", "integrated_cost", "solver.fallbacks",
                "solver.max_residual", "planner.stalled", "planner.final_phi", "depth_range_m[0]"):
        assert col in table[0], col

    s = json.loads((out / "summary.json").read_text())
    assert s["runs"] == runs and s["controllers"] == ["rhc"] and s["desired"] == ["navigation", "constant"]
    assert s["variations"] == ["initial.position=normal:0.01", "simulation.image_noise_std=set:1e-7"]
    for key, g in s["groups"].items():
        mine = [r for r in table if f"{r['controller']}/{r['desired']}" == key]
        assert g["count"] == len(mine) == runs
        assert g["valid"] + g["invalid"] == g["count"]
        assert g["ok"] + sum(g["faults"].values()) == g["valid"]
        assert g["successes"] <= min(g["converged"], g["in_view"]) and g["converged"] <= g["ok"]
        success = sum(r["status"] == "ok" and r["convergence_time_s"] != "" and float(r["min_fov_margin"]) > 0
                      and r.get("planner.stalled") != "True" for r in mine)
        assert g["successes"] == success
        assert g["success_rate"] == pytest.approx(success / g["valid"])
        margins = [float(r["min_fov_margin"]) for r in mine if r["status"] != "invalid"]
        d = g["metrics"]["min_fov_margin"]
        assert d["n"] == len(margins) and d["p50"] == float(np.quantile(margins, 0.5, method="inverted_cdf"))
        assert set(d) == {"n", "p5", "p50", "p95", "min", "max"}
        assert "solver.fallbacks" in g["metrics"]
    # The seed comparison holds under small perturbations: the planner keeps the features in
    # view, constant desired motion does not.
    assert s["groups"]["rhc/navigation"]["in_view"] == runs
    assert s["groups"]["rhc/constant"]["in_view"] == 0
    assert s["timing"]["jobs"] == 2 and s["timing"]["simulations"] == runs * 2

    md = (out / "summary.md").read_text()
    assert "`rhc/navigation`" in md and "success rate" in md and "](sweep.png)" in md
    assert "visrhc sweep" in md and "--vary initial.position=normal:0.01" in md


def test_help_documents_the_spec_syntax(capsys) -> None:
    with pytest.raises(SystemExit):
        cli.main(["sweep", "--help"])
    out = capsys.readouterr().out
    for s in ("normal:SIGMA", "uniform:A", "set:VALUE", "simulation.seed", "--jobs", "runs.csv", "invalid"):
        assert s in out, s


def test_example_scenarios_load_and_run() -> None:
    est = visrhc.Scenario.load(ROOT / "scenarios" / "estimation_error.toml")
    assert not np.allclose(est.initial_estimate, est.initial_pose)
    rhc = visrhc.simulate(est, controller="rhc").metrics
    pas = visrhc.simulate(est, controller="passivity").metrics
    for m in (rhc, pas):
        assert m["status"] == "ok" and m["min_fov_margin"] > 0 and m["convergence_time_s"] is not None
        assert m["final_estimation_position_error_m"] < 1e-6  # the observer converged
    assert rhc["integrated_cost"] != pas["integrated_cost"]

    moving = visrhc.Scenario.load(ROOT / "scenarios" / "moving_target.toml")
    assert moving.to_dict()["target"]["motion"]["kind"] == "sinusoidal"
    m = visrhc.simulate(moving, controller="passivity").metrics
    assert m["status"] == "ok" and m["min_fov_margin"] > 0
    assert 1e-3 < m["final_position_error_m"] < 1e-2  # a lag of a few mm behind the moving target

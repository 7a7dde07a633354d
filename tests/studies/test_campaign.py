"""Campaign specs (checks, sampling, perturbations), the chunk store and the summary, without Dask."""

import copy
import json
import math

import numpy as np
import pytest
from spatialmath import SO3

import visrhc
from visrhc.studies import campaign as cp
from visrhc.studies import campaign_report as summary
from visrhc.studies import stats
from visrhc.studies.store import StoreError, StudyStore

START = {"position_min": [-0.3, -0.35, -1.6], "position_max": [0.3, 0.35, -1.1], "tilt_max": 0.2,
         "min_fov_margin": 0.02}
SMALL = {"scenario": "seed", "runs": 6, "seed": 5, "controllers": ["passivity"], "desired": ["navigation", "constant"],
         "start": START, "overrides": {"simulation": {"duration": 0.4}}}


def spec(**changes) -> cp.CampaignSpec:
    d = copy.deepcopy(SMALL)
    d.update(changes)
    return cp.CampaignSpec.from_dict(d)


# -- the shipped campaign --------------------------------------------------------------------------


def test_shipped_campaign_loads_by_name_from_any_directory(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    s = cp.CampaignSpec.load("random_starts")
    assert s.name == "random_starts" and s.runs == 1000
    assert s.methods() == [("rhc", "navigation"), ("rhc", "constant")]
    assert s.start["roll_max"] == pytest.approx(math.pi) and s.start["tilt_max"] == 0.2
    # The goal of the shipped campaign is the seed's g_cdf.
    seed = visrhc.Scenario.seed().to_dict()
    assert s.goal == {k: list(v) for k, v in seed["goal"].items()}
    with pytest.raises(cp.CampaignError, match=r"^nope: no such campaign file, nor a shipped campaign \(shipped: "):
        cp.CampaignSpec.load("nope")


def test_every_start_the_shipped_campaign_samples_is_accepted_by_the_core() -> None:
    # The campaign's own in-view test agrees with the core's scenario checks (require_in_view).
    s = cp.CampaignSpec.load("random_starts")
    for run in range(40):
        start, _, scenario, why = s.run_scenario(run)
        assert start.found, why
        assert scenario is not None, why


# -- bad specs: one line, the field first ---------------------------------------------------------

BAD = [
    ({"colour": "red"}, "colour: unknown field; expected one of name, description, scenario"),
    ({"runs": 0}, "runs: must be an integer in [1, "),
    ({"runs": True}, "runs: must be an integer, got True"),
    ({"seed": -1}, "seed: must be an integer in [0, "),
    ({"scenario": "nope"}, "scenario: 'nope' is not a shipped scenario ("),
    ({"scenario": "missing/dir.toml"}, "scenario: missing/dir.toml: no such scenario file"),
    ({"controllers": ["mpc"]}, "controllers: 'mpc' is not one of rhc, passivity"),
    ({"controllers": []}, "controllers: must be a non-empty array"),
    ({"desired": ["constant", "constant"]}, "desired: lists a value twice"),
    ({"chunk_size": 0}, "chunk_size: must be an integer in [1, "),
    ({"start": {**START, "spin": 1.0}}, "start.spin: unknown field; expected one of position_min"),
    ({"start": {**START, "position_min": [0.0, 0.0]}}, "start.position_min: must have exactly 3 numbers, got 2"),
    ({"start": {**START, "position_max": [0.3, -0.5, -1.1]}}, "start.position_max[1]: must be ≥ start.position_min[1]"),
    ({"start": {**START, "roll_max": 4.0}}, "start.roll_max: must be ≤ 3.14159"),
    ({"start": {**START, "tilt_max": -0.1}}, "start.tilt_max: must be ≥ 0"),
    ({"start": {**START, "max_tries": 0}}, "start.max_tries: must be an integer in [1, "),
    ({"start": {**START, "min_fov_margin": "big"}}, "start.min_fov_margin: must be a finite number"),
    ({"start": {k: v for k, v in START.items() if k != "position_max"}}, "start.position_max: is required"),
    ({"perturb": {"latency": 0.01}}, "perturb.latency: unknown field; expected one of image_noise_std, "
                                     "estimate_position_std, estimate_depth_error, estimate_rotation_std"),
    ({"perturb": {"image_noise_std": -1e-6}}, "perturb.image_noise_std: must be ≥ 0"),
    ({"perturb": {"image_noise_std": [2e-6, 1e-6]}}, "perturb.image_noise_std: range [lo, hi] needs lo ≤ hi"),
    ({"perturb": {"estimate_depth_error": math.inf}}, "perturb.estimate_depth_error: must be a finite number"),
    ({"goal": {"position": [5.0, 0.0, -1.35]}}, "goal: feature 0 of the final desired image is at"),
    ({"goal": {"orientation": [0, 0, 0]}}, "goal.orientation: unknown field"),
    ({"success": {"require_in_view": "yes"}}, "success.require_in_view: must be true or false"),
    ({"overrides": {"initial": {"position": [0, 0, -1]}}}, "overrides.initial.position: is set by the campaign"),
    ({"overrides": {"simulation": {"image_noise_std": 1e-6}}}, "overrides.simulation.image_noise_std: is set by"),
    ({"overrides": {"simulation": {"duration": -1.0}}}, "overrides.simulation.duration: "),
]


@pytest.mark.parametrize(("change", "message"), BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_bad_campaign_specs_are_rejected_naming_the_field(change, message) -> None:
    with pytest.raises(cp.CampaignError) as e:
        spec(**change)
    text = str(e.value)
    assert text.startswith(message), text
    assert "\n" not in text


def test_missing_required_fields_and_bad_toml_are_named() -> None:
    d = copy.deepcopy(SMALL)
    del d["runs"]
    with pytest.raises(cp.CampaignError, match=r"^runs: is required$"):
        cp.CampaignSpec.from_dict(d)
    with pytest.raises(cp.CampaignError, match=r"^x\.toml: not valid TOML"):
        cp.CampaignSpec.from_toml("runs = = 3", source="x.toml")


def test_a_base_scenario_path_is_relative_to_the_campaign_file(tmp_path) -> None:
    from ..conftest import SEED

    (tmp_path / "base.toml").write_text(SEED.read_text().replace('name = "seed"', 'name = "copied"', 1))
    text = f'scenario = "base.toml"\nruns = 2\n[start]\nposition_min = {START["position_min"]}\n' \
           f'position_max = {START["position_max"]}\n'
    (tmp_path / "c.toml").write_text(text)
    s = cp.CampaignSpec.load(tmp_path / "c.toml")
    assert s.base["name"] == "copied" and s.scenario_ref == "base.toml"


# -- the sampled space ---------------------------------------------------------------------------


def test_starts_lie_in_the_sampled_space_and_match_an_independent_rotation_composition() -> None:
    s = spec(runs=200, start={**START, "roll_max": 2.0, "tilt_max": 0.3,
                              "reference_rotation_vector": [0.1, -0.2, 0.3]})
    cam, points = visrhc.Scenario.seed().camera, visrhc.Scenario.seed().points
    r_ref = SO3.EulerVec([0.1, -0.2, 0.3])
    for run in range(60):
        st = s.draw_start(run)
        assert st.found
        assert np.all(st.position >= START["position_min"]) and np.all(st.position <= START["position_max"])
        assert abs(st.roll) <= 2.0 and 0.0 <= st.tilt <= 0.3
        # R = Rz(ψ) · exp(β [cos a, sin a, 0]^) · R_ref, composed by spatialmath (a peer library).
        axis = [math.cos(st.azimuth), math.sin(st.azimuth), 0.0]
        expected = SO3.Rz(st.roll) * SO3.AngVec(st.tilt, axis) * r_ref
        np.testing.assert_allclose(st.rotation, expected.A, atol=1e-12)
        # The optical axis is tilted by exactly β; the roll does not move it.
        z = (st.rotation @ r_ref.A.T).T @ np.array([0.0, 0.0, 1.0])
        assert math.acos(np.clip(z[2], -1, 1)) == pytest.approx(st.tilt, abs=1e-9)
        # Every feature in view by the core's test, with the required margin by the pinhole of eq. 3.
        g = np.eye(4)
        g[:3, :3], g[:3, 3] = st.rotation, st.position
        assert np.all(cam.in_view(g, points))
        pc = points @ st.rotation.T + st.position
        f = 0.008 * pc[:, :2] / pc[:, 2:3]
        margin = min(((f[:, 0] + 0.0023) / 0.0046).min(), ((0.0023 - f[:, 0]) / 0.0046).min(),
                     ((f[:, 1] + 0.0026) / 0.0052).min(), ((0.0026 - f[:, 1]) / 0.0052).min())
        assert margin == pytest.approx(st.margin, abs=1e-12) and margin >= 0.02
        assert np.all(pc[:, 2] < 0)  # the seed's side of the camera


def test_tilt_is_uniform_on_the_spherical_cap_and_roll_uniform() -> None:
    # With no in-view constraint binding (a tiny target near the axis), cos β ~ U(cos β_max, 1)
    # and ψ ~ U(−ψ_max, ψ_max): compare the sample means with their closed forms.
    s = spec(runs=2000, start={"position_min": [0.0, 0.0, -1.35], "position_max": [0.0, 0.0, -1.35],
                               "tilt_max": 0.05, "roll_max": 1.0})
    draws = [s.draw_start(i) for i in range(2000)]
    assert all(d.rejected == 0 for d in draws)
    cos_b = np.array([math.cos(d.tilt) for d in draws])
    assert cos_b.mean() == pytest.approx((1 + math.cos(0.05)) / 2, abs=4 * (1 - math.cos(0.05)) / math.sqrt(12 * 2000))
    rolls = np.array([d.roll for d in draws])
    assert abs(rolls.mean()) < 4 / math.sqrt(3 * 2000)
    assert np.var(rolls) == pytest.approx(1 / 3, rel=0.1)


def test_rejection_is_counted_and_an_impossible_box_gives_no_start() -> None:
    easy, hard = spec(start={**START, "min_fov_margin": 0.0}), spec(start={**START, "min_fov_margin": 0.15})
    r_easy = sum(easy.draw_start(i).rejected for i in range(40))
    r_hard = sum(hard.draw_start(i).rejected for i in range(40))
    assert r_hard > r_easy
    # Behind the camera (z > 0 while the goal has the target at z < 0): no start can be found.
    s = spec(start={"position_min": [0.0, 0.0, 1.0], "position_max": [0.1, 0.1, 1.2], "max_tries": 25})
    st = s.draw_start(0)
    assert not st.found and st.rejected == 25
    records = cp.run_chunk(s.to_dict(), 0, 2)
    assert [r["status"] for r in records] == ["no_start"] * 4
    assert records[0]["status_detail"] == "no start with every feature in view in 25 draws"
    assert stats.summarize(records)["passivity/navigation"]["valid"] == 0


def test_draws_depend_on_the_run_index_alone_and_perturbations_keep_the_starts() -> None:
    a = spec(runs=20)
    b = spec(runs=7, perturb={"image_noise_std": [1e-6, 2e-6], "estimate_depth_error": 0.05})
    for run in (0, 3, 6):
        sa, sb = a.draw_start(run), b.draw_start(run)
        np.testing.assert_array_equal(sa.position, sb.position)
        np.testing.assert_array_equal(sa.rotation, sb.rotation)
    other = spec(seed=6)
    assert not np.array_equal(other.draw_start(0).position, a.draw_start(0).position)


def test_perturbations_are_applied_to_the_runs_scenario() -> None:
    s = spec(perturb={"image_noise_std": [1e-6, 2e-6], "estimate_position_std": 0.01, "estimate_depth_error": 0.05,
                      "estimate_rotation_std": 0.02})
    seeds = set()
    for run in range(5):
        start, drawn, sc, why = s.run_scenario(run)
        assert sc is not None, why
        d = sc.to_dict()
        assert 1e-6 <= d["simulation"]["image_noise_std"] <= 2e-6
        assert d["simulation"]["image_noise_std"] == drawn["perturb.image_noise_std"]
        seeds.add(d["simulation"]["seed"])
        np.testing.assert_allclose(np.array(d["initial"]["estimate_position"]) - start.position,
                                   [drawn[f"perturb.estimate_dp_{a}"] for a in "xyz"], atol=1e-15)
        assert abs(drawn["perturb.estimate_depth_error"]) <= 0.05
        est = np.asarray(sc.initial_estimate)
        dr = SO3(est[:3, :3] @ start.rotation.T).log(twist=True)
        np.testing.assert_allclose(dr, [drawn[f"perturb.estimate_dr_{a}"] for a in "xyz"], atol=1e-9)
    assert len(seeds) == 5  # every run its own noise seed


def test_log_every_does_not_change_the_metrics_the_campaign_keeps() -> None:
    # The campaign logs only the first and last sample (the metrics accumulate over every sample).
    sc = visrhc.Scenario.seed().with_overrides({"simulation.duration": 0.6})
    full = visrhc.simulate(sc).metrics
    sparse = visrhc.simulate(sc.with_overrides({"simulation.log_every": sc.num_steps})).metrics
    assert "update_us_p50" not in str(full)  # the wall-clock figures are the result's timings, apart
    assert sparse == full


def test_records_carry_start_draws_metrics_and_timing_apart() -> None:
    s = spec(runs=2)
    records = cp.run_chunk(s.to_dict(), 0, 2)
    assert [(r["run"], r["desired"]) for r in records] == [(0, "navigation"), (0, "constant"),
                                                           (1, "navigation"), (1, "constant")]
    r = records[0]
    assert r["status"] == "ok" and r["outcome"] == stats.outcome(r)
    assert {"start.p_x", "start.roll", "start.tilt", "start.angle_to_goal_rad", "min_fov_margin",
            "depth_range_m[0]", "planner.stalled", "timing.compute_time_s"} <= set(r)
    assert not any("update_us" in k and not k.startswith("timing.") for k in r)
    # The same run in another chunk gives the same record (timing aside).
    again = cp.run_chunk(s.to_dict(), 1, 2)
    strip = [{k: v for k, v in x.items() if not k.startswith("timing.")} for x in (records[2], again[0])]
    assert strip[0] == strip[1]


def test_a_chunks_batch_call_gives_each_run_what_simulate_gives_it() -> None:
    # One Rust call per method and chunk (simulate_batch) against one visrhc.simulate per run.
    s = spec(runs=3, controllers=["rhc", "passivity"], desired=["navigation"])
    records = cp.run_chunk(s.to_dict(), 0, 3)
    assert len(records) == 6
    for r in records:
        _start, _cols, scenario, _why = s.run_scenario(r["run"])
        one = visrhc.simulate(scenario, controller=r["controller"], desired=r["desired"])
        flat = stats.flatten(one.metrics, lists=True)
        assert {k: r[k] for k in flat if k not in ("controller", "desired_motion")} == {
            k: v for k, v in flat.items() if k not in ("controller", "desired_motion")}
        if r["controller"] == "rhc":
            assert 0.0 < r["timing.update_us_p50"] <= r["timing.update_us_max"]
        else:
            assert "timing.update_us_p50" not in r


# -- the store ----------------------------------------------------------------------------------------


def manifest(**kw):
    return {"kind": "test", "runs": 5, "chunk_size": 2, "seed": 1, "spec": {"a": [1, 2]}, **kw}


def recs(a: int, b: int):
    return [{"run": i, "x": float(i), **({"only_odd": i} if i % 2 else {})} for i in range(a, b)]


def test_store_writes_chunks_atomically_resumes_and_unifies_columns(tmp_path) -> None:
    st = StudyStore.open(tmp_path / "s", manifest())
    assert st.chunks == 3 and st.pending() == [0, 1, 2]
    st.write_chunk(0, recs(0, 2))
    st.write_chunk(2, recs(4, 5))
    assert not list((tmp_path / "s" / "chunks").glob("*.tmp"))
    (tmp_path / "s" / "chunks" / "chunk-000001.parquet.abc.tmp").write_bytes(b"half a file")
    again = StudyStore.open(tmp_path / "s", manifest())
    assert again.pending() == [1]
    assert not list((tmp_path / "s" / "chunks").glob("*.tmp"))  # a dead writer's leftover is removed
    with pytest.raises(StoreError, match="1 of 3 chunks are not finished"):
        again.read_records()
    again.write_chunk(1, recs(2, 4))
    rows = again.read_records()
    assert [r["run"] for r in rows] == [0, 1, 2, 3, 4]
    assert [r["only_odd"] for r in rows] == [None, 1, None, 3, None]
    with pytest.raises(StoreError, match=r"^chunk 1: records do not cover runs 2\.\.3"):
        again.write_chunk(1, recs(2, 3))


def test_store_refuses_another_study_a_foreign_directory_and_a_corrupt_chunk(tmp_path) -> None:
    StudyStore.open(tmp_path / "s", manifest())
    with pytest.raises(StoreError) as e:
        StudyStore.open(tmp_path / "s", manifest(seed=2))
    assert str(e.value) == (f"{tmp_path / 's'}: holds a different study (seed: 1 in the existing study, 2 now); "
                            "use another output directory, or pass --force (force=True) to replace it")
    with pytest.raises(StoreError, match=r"spec\.a: \[1, 2\] in the existing study, \[1, 3\] now"):
        StudyStore.open(tmp_path / "s", manifest(spec={"a": [1, 3]}))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="exists, is not empty and holds no manifest.json"):
        StudyStore.open(tmp_path / "other", manifest())
    (tmp_path / "file").write_text("x")
    with pytest.raises(StoreError, match="exists and is not a directory"):
        StudyStore.open(tmp_path / "file", manifest())
    st = StudyStore.open(tmp_path / "s", manifest())
    st.chunk_path(0).write_bytes(b"not parquet")
    with pytest.raises(StoreError, match="chunk-000000.parquet: a truncated or corrupt chunk file"):
        st.read_records(allow_partial=True)


# -- the summary --------------------------------------------------------------------------------


def test_summary_files_agree_with_the_records(tmp_path) -> None:
    s = spec(runs=4)
    records = cp.run_chunk(s.to_dict(), 0, 4)
    out = summary.campaign_summary(s, records, command="visrhc campaign small --out x")
    paths = summary.write_summary(out, records, tmp_path)
    assert sorted(p.name for p in paths) == ["convergence_cdf.png", "starts.png", "success_rates.png",
                                             "summary.json", "summary.md"]
    assert all(p.stat().st_size > 0 for p in paths)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    for key, m in on_disk["methods"].items():
        mine = [r for r in records if stats.method_key(r) == key]
        assert m["successes"] == sum(r["outcome"] == "success" for r in mine)
        assert m["valid"] == len(mine)
    assert on_disk["starts"]["runs"] == 4
    assert on_disk["starts"]["draws"] == 4 + sum(r["start.rejected"] for r in records[::2])
    md = (tmp_path / "summary.md").read_text()
    assert "| `passivity/navigation` |" in md and "visrhc campaign small --out x" in md

"""The closed loop from Python: convergence, energy, faults, determinism, files."""

import json

import numpy as np
import pytest

import visrhc


@pytest.fixture(scope="module")
def passivity_constant(seed):
    return visrhc.simulate(seed, controller="passivity", desired="constant")


def test_passivity_run_converges(passivity_constant):
    m = passivity_constant.metrics
    assert m["status"] == "ok"
    assert m["final_position_error_m"] < 1e-6
    assert m["final_rotation_error_rad"] < 1e-6
    assert m["convergence_time_s"] is not None
    # Straight-line pose control ignores the image: the previous method leaves D.
    assert m["min_fov_margin"] < 0 < m["fov_violation_fraction"]


def test_logged_arrays_are_consistent(passivity_constant, seed):
    r = passivity_constant
    n = len(r.t)
    assert n == 3001
    assert r.f.shape == (n, 4, 2) and r.g_co.shape == (n, 4, 4) and r.x.shape == (n, 12)
    # f is the projection of g_co (eq. 3), checked with the Camera class.
    k = 1234
    np.testing.assert_allclose(r.f[k], seed.camera.project(r.g_co[k], seed.points), rtol=1e-12)
    # V_wc = Ad(g_cd)(u_c − V_cd) (eq. 28).
    np.testing.assert_allclose(r.V_wc[k], visrhc.adjoint(r.g_cd[k]) @ (r.u[k, :6] - r.V_cd[k]), atol=1e-14)
    # V(x) of eq. 14, from x: ½‖p‖² + φ with φ = 1 − √(1 − ‖e_R‖²) below π/2.
    x = r.x[k]
    v = sum(0.5 * x[i:i + 3] @ x[i:i + 3] + 1 - np.sqrt(1 - x[i + 3:i + 6] @ x[i + 3:i + 6]) for i in (0, 6))
    assert r.V[k] == pytest.approx(v, rel=1e-9)


def test_gmres_iterations_are_logged_and_stop_at_the_tolerance(passivity_constant, seed):
    """The RHC's log counts its GMRES iterations: at most kmax, fewer once the residual
    reached ``rhc.gmres_rtol`` of the warm start's; ``gmres_rtol = 0`` takes kmax at every
    update. A law without a solver logs NaN."""
    assert np.isnan(passivity_constant.gmres_iterations).all()
    early = visrhc.simulate(seed, controller="rhc", desired="constant")
    fixed = visrhc.simulate(seed.with_overrides({"rhc.gmres_rtol": 0.0}), controller="rhc", desired="constant")
    assert set(np.unique(early.gmres_iterations)) <= {1.0, 2.0, 3.0, 4.0, 5.0}
    assert early.gmres_iterations.mean() < 3.5
    assert (fixed.gmres_iterations == 5.0).all()
    # The same problem solved: u apart by far less than the forward differences' own
    # error (halving fd_step moves u by ~5e-7).
    assert np.abs(early.u - fixed.u).max() < 1e-9 * np.abs(fixed.u).max()


def test_energy_never_rises_with_a_static_target(passivity_constant):
    v = passivity_constant.V
    assert np.all(np.diff(v) <= 1e-9 * v[:-1] + 1e-15)


def test_observer_converges_from_an_initial_estimation_error(seed):
    s = seed.with_overrides({
        "initial.estimate_position": [0.25, 0.15, -1.25],
        "initial.estimate_rotation_vector": [0.05, -0.05, 0.1],
        "planner.kind": "constant",
    })
    r = visrhc.simulate(s, controller="passivity", desired="constant")
    e0 = np.linalg.norm(r.g_co[0][:3, 3] - r.g_co_est[0][:3, 3])
    assert e0 > 0.05
    assert r.metrics["final_estimation_position_error_m"] < 1e-8


def test_fault_stops_the_run_and_keeps_what_it_has(seed):
    s = seed.with_overrides({"target.motion": {"kind": "constant", "twist": [0, 0, 100.0, 0, 0, 0]}})
    r = visrhc.simulate(s, controller="passivity", desired="constant")
    m = r.metrics
    assert m["status"] == "image_plane"
    assert "image plane" in m["status_detail"]
    assert 0 < m["simulated_time_s"] < 0.1
    assert len(r.t) > 0 and r.t[-1] <= m["simulated_time_s"]
    assert np.isfinite(m["integrated_cost"])


def test_a_run_without_its_log_reports_the_same_metrics(seed):
    noisy = seed.with_overrides({"simulation.image_noise_std": 2e-6, "simulation.seed": 5})
    for controller, desired in (("rhc", "navigation"), ("passivity", "constant")):
        full = visrhc.simulate(noisy, controller=controller, desired=desired)
        bare = visrhc.simulate(noisy, controller=controller, desired=desired, log=False)
        assert bare.arrays == {} and len(full.t) == 3001
        assert json.dumps(bare.metrics, sort_keys=True) == json.dumps(full.metrics, sort_keys=True)
        assert (bare.timings is None) == (full.timings is None) == (controller != "rhc")
    with pytest.raises(AttributeError, match="^g_co: this run kept no log"):
        _ = bare.g_co
    with pytest.raises(TypeError, match="^log: expected True or False"):
        visrhc.simulate(seed, log="no")


def test_same_scenario_and_seed_give_identical_results(seed):
    s = seed.with_overrides({"simulation.image_noise_std": 2e-6, "simulation.seed": 5})
    a = visrhc.simulate(s, controller="passivity", desired="navigation")
    b = visrhc.simulate(s, controller="passivity", desired="navigation")
    for name in ("f", "g_co", "u", "nav_phi"):
        np.testing.assert_array_equal(a.arrays[name], b.arrays[name])
    c = visrhc.simulate(s.with_overrides({"simulation.seed": 6}), controller="passivity", desired="navigation")
    assert not np.array_equal(a.f, c.f)


def test_progress_callback_is_called_and_can_cancel(seed):
    calls = []

    def cb(step, total):
        calls.append((step, total))
        return step < 1000

    r = visrhc.simulate(seed, controller="passivity", desired="constant", progress=cb)
    assert calls[0] == (250, 3000)
    assert r.metrics["status"] == "cancelled"
    assert r.t[-1] < 2.1


def test_progress_callback_errors_propagate(seed):
    def cb(step, total):
        raise KeyError("boom")

    with pytest.raises(KeyError):
        visrhc.simulate(seed, controller="passivity", desired="constant", progress=cb)


def test_save_writes_metrics_trajectory_and_figures(passivity_constant, tmp_path):
    passivity_constant.save(tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["status"] == "ok"
    for name in ("fov_violation_fraction", "min_fov_margin", "convergence_time_s", "final_position_error_m",
                 "final_rotation_error_rad", "depth_range_m", "integrated_cost"):
        assert name in m
    npz = np.load(tmp_path / "trajectory.npz")
    assert npz["f"].shape == (3001, 4, 2)
    assert (tmp_path / "image_plane.png").stat().st_size > 10_000
    assert (tmp_path / "errors.png").stat().st_size > 10_000


def test_metrics_json_is_byte_identical_across_runs_and_timings_go_to_their_own_file(seed, tmp_path):
    s = seed.with_overrides({"simulation.duration": 0.5, "simulation.image_noise_std": 2e-6, "simulation.seed": 3})
    a = visrhc.simulate(s, controller="rhc", desired="navigation").save(tmp_path / "a", figures=False)
    b = visrhc.simulate(s, controller="rhc", desired="navigation").save(tmp_path / "b", figures=False)
    assert (a / "metrics.json").read_bytes() == (b / "metrics.json").read_bytes()
    metrics = json.loads((a / "metrics.json").read_text())
    assert not any("update_us" in k for k in metrics["solver"])
    timings = json.loads((a / "timings.json").read_text())
    assert set(timings) == {"update_us_p50", "update_us_max"}
    assert 0 < timings["update_us_p50"] <= timings["update_us_max"]
    # Without a solver there are no timings to write.
    c = visrhc.simulate(s, controller="passivity", desired="constant").save(tmp_path / "c", figures=False)
    assert not (c / "timings.json").exists()


def test_run_status_is_a_str_enum_built_from_the_core():
    assert visrhc.RunStatus.OK == "ok"
    assert [s.value for s in visrhc.RunStatus] == list(visrhc._core.RUN_STATUSES)
    assert {"ok", "cancelled", "image_plane", "estimate_image_plane", "non_finite"} <= set(visrhc.RunStatus)
    assert visrhc.CONTROLLERS == ("rhc", "passivity", "ibvs", "pbvs", "vpc")
    assert visrhc.DESIRED_MOTIONS == ("navigation", "constant")


def test_fault_status_is_typed(seed):
    s = seed.with_overrides({"target.motion": {"kind": "constant", "twist": [0, 0, 100.0, 0, 0, 0]}})
    r = visrhc.simulate(s, controller="passivity", desired="constant")
    assert r.status is visrhc.RunStatus.IMAGE_PLANE and not r.ok
    assert r.metrics["status_detail"].startswith("feature ")
    assert " at t = " in r.metrics["status_detail"]


def test_result_arrays_are_the_core_log_channels(seed):
    r = visrhc.simulate(seed.with_overrides({"simulation.duration": 0.1}), controller="passivity")
    names = [c["name"] for c in visrhc._core.LOG_CHANNELS]
    assert list(r.arrays) == names == list(visrhc.result.ARRAYS)
    m = len(seed.points)
    n = len(r.t)
    for c in visrhc._core.LOG_CHANNELS:
        a = r.arrays[c["name"]]
        assert a.shape[0] == n
        dims = c["shape"][1:-1].split(", ")[1:]  # "(n, m, 2)" → ["m", "2"]
        sizes = {"m": m, "dof": 0}  # the free camera has no joints
        assert a.shape[1:] == tuple(sizes[d] if d in sizes else int(d) for d in dims)
        assert str(a.dtype) == c["dtype"]
    assert "phi" not in r.arrays and "nav_phi" in r.arrays

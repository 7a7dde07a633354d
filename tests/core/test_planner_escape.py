"""The planner's escape from spurious minima: on the starts of ``random_starts`` where the
navigation flow is held (re-drawn from their seeds) and on the coplanar tag, the via-goal
escape reaches the goal with every feature of ``f_cd`` strictly inside D at every sample,
checked by projecting the returned ``g_cd`` again here; a planner that never stalls is the
same bit for bit with the escape on or off."""

from __future__ import annotations

import numpy as np
import pytest

import visrhc
from visrhc import _core
from visrhc.studies.campaign import CampaignSpec

#: The starts of ``random_starts`` whose navigation flow, without the escape, runs off to
#: infinite depth until a ZOH step would raise ϕ and the planner holds g_cd.
HELD_STARTS = [183, 294, 299, 362, 431, 444, 447, 953]


def assert_path_in_view(sc: visrhc.Scenario, path: dict) -> None:
    """Every feature of f(g_cd) (eq. 3), projected here from the scenario's camera and points,
    strictly inside D at every sample, every point in front of the camera."""
    cam = sc.camera
    pts = np.asarray(sc.points, dtype=float)
    g = path["g_cd"]
    pc = np.einsum("nij,mj->nmi", g[:, :3, :3], pts) + g[:, None, :3, 3]
    z = pc[..., 2]
    assert np.all(z * cam.depth_sign > 0.0)
    f = cam.focal_length * pc[..., :2] / z[..., None]
    assert np.all((cam.fov_x[0] < f[..., 0]) & (f[..., 0] < cam.fov_x[1]))
    assert np.all((cam.fov_y[0] < f[..., 1]) & (f[..., 1] < cam.fov_y[1]))


def held_start(run: int) -> visrhc.Scenario:
    _start, _cols, sc, why = CampaignSpec.load("random_starts").run_scenario(run)
    assert sc is not None, why
    return sc


@pytest.mark.parametrize("run", HELD_STARTS)
def test_a_held_random_start_escapes_to_the_goal_inside_d(run: int) -> None:
    sc = held_start(run)
    off = _core.plan_path(sc.with_overrides({"planner.escape_tries": 0})._core, duration=10.0)
    assert off["status"]["held"] and off["status"]["converged_time_s"] is None
    path = _core.plan_path(sc._core, duration=10.0)
    st = path["status"]
    assert st["converged_time_s"] is not None and st["converged_time_s"] < 10.0, st
    assert st["escapes"] >= 1 and not st["held"] and not st["stalled"]
    assert st["always_in_view"] and st["min_margin"] > 0.0
    assert_path_in_view(sc, path)
    # The goal is reached in pose, not only in image: g_cd ends at g_cdf.
    g_cdf = sc.to_dict()["goal"]["position"]
    np.testing.assert_allclose(path["g_cd"][-1][:3, 3], g_cdf, atol=1e-3)


def test_a_held_random_start_converges_in_the_closed_loop() -> None:
    sc = held_start(HELD_STARTS[0]).with_overrides({"simulation.duration": 10.0})
    m = visrhc.simulate(sc).metrics
    assert m["status"] == "ok" and m["convergence_time_s"] is not None, m["status_detail"]
    assert m["fov_violation_fraction"] == 0.0 and m["planner"]["escapes"] >= 1


def test_the_coplanar_tag_escapes_its_spurious_minimum_inside_d() -> None:
    sc = visrhc.Scenario.load("seed_tag_flat")
    off = _core.plan_path(sc.with_overrides({"planner.escape_tries": 0})._core, duration=14.0)
    assert off["status"]["stalled"] and off["status"]["nav_phi"] > 1e-4
    path = _core.plan_path(sc._core, duration=14.0)
    st = path["status"]
    assert st["converged_time_s"] is not None and st["escapes"] >= 1 and not st["stalled"]
    assert st["always_in_view"] and not st["phi_monotone"]
    assert_path_in_view(sc, path)
    # Up to the stall the two planners are the same: the escape acts only once it fires.
    k = int(np.argmax(np.any(path["g_cd"] != off["g_cd"], axis=(1, 2))))
    assert k > 0 and path["t"][k] >= 6.0 - 1e-9


def test_a_planner_that_never_stalls_is_the_same_with_the_escape_on_or_off(seed) -> None:
    on = _core.plan_path(seed._core)
    off = _core.plan_path(seed.with_overrides({"planner.escape_tries": 0})._core)
    assert on["status"]["escapes"] == 0
    np.testing.assert_array_equal(on["g_cd"], off["g_cd"])
    np.testing.assert_array_equal(on["nav_phi"], off["nav_phi"])


def test_the_escape_draws_are_seeded() -> None:
    sc = held_start(HELD_STARTS[1])
    a = _core.plan_path(sc._core, duration=10.0)
    b = _core.plan_path(sc._core, duration=10.0)
    np.testing.assert_array_equal(a["g_cd"], b["g_cd"])


def test_escape_tries_out_of_range_is_a_field_error(seed) -> None:
    with pytest.raises(visrhc.ScenarioError, match=r"planner.escape_tries"):
        seed.with_overrides({"planner.escape_tries": 100000})

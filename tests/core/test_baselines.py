"""The classical baselines, IBVS and PBVS (Chaumette & Hutchinson 2006).

IBVS is checked against Peter Corke's Machine Vision Toolbox (``machinevisiontoolbox``,
its ``IBVS`` class and ``CentralCamera.visjac_p``) on the seed camera, points and start.
The conventions that have to be matched:

* MVTB's camera looks along +z, the seed's along −z. The comparison runs in the mirrored
  camera frame c' = Rx(π) c (p_c' = M p_c, M = diag(1, −1, −1)): the same physical
  camera, whose points have z > 0. A twist maps as V' = [M v; M ω]; IBVS is equivariant
  under this change of frame, so V' is what MVTB must command.
* Both command the camera's body velocity ([v; ω], translation first) and subtract the
  desired features (e = s − s*, v = −λ L⁺ e).
* MVTB works in pixels: the camera below has pixel size 10 µm, so the image plane of D
  (±2.3 mm × ±2.6 mm) is 460 × 520 pixels about the principal point. With square pixels
  L_pix = (λ/ρ) L, the pixel error scales alike, and the command is the same.
* MVTB's ``IBVS.step`` moves the camera by ``SE3.Delta(v)`` per step (a first-order
  displacement, the gain taken per step), visrhc by exp(V δ) over the hold period δ. The
  trajectories are compared with MVTB's gain λδ and its update replaced by ``SE3.Exp``;
  with ``SE3.Delta`` they differ by O((Vδ)²) per step (2e-5 m after 15 steps here).
"""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import visrhc
from visrhc.registry import CONTROLLERS

mvtb = pytest.importorskip("machinevisiontoolbox")
sm = pytest.importorskip("spatialmath")

M = np.diag([1.0, -1.0, -1.0])
M4 = np.diag([1.0, -1.0, -1.0, 1.0])
RHO = 1e-5


def mirror_twist(v: np.ndarray) -> np.ndarray:
    return np.concatenate([M @ v[:3], M @ v[3:]])


def mvtb_camera(seed: visrhc.Scenario):
    lam = seed.to_dict()["camera"]["focal_length"]
    return mvtb.CentralCamera(f=lam, rho=RHO, pp=(230.0, 260.0), imagesize=(460, 520))


def camera_pose(g_co: np.ndarray):
    """The mirrored camera c' in the object frame (MVTB's camera pose, world = object)."""
    return sm.SE3(np.linalg.inv(M4 @ g_co), check=False)


def seed_with(seed: visrhc.Scenario, **tables) -> visrhc.Scenario:
    d = seed.to_dict()
    d.update(tables)
    return visrhc.Scenario.from_dict(d)


def test_the_baselines_are_in_the_registry():
    assert {"ibvs", "pbvs"} <= set(CONTROLLERS)
    assert CONTROLLERS[:2] == ("rhc", "passivity")


def mvtb_commands(monkeypatch) -> list[np.ndarray]:
    """Records the velocity MVTB's ``IBVS.step`` computes: it passes it to ``SE3.Delta``
    and keeps only the delta of the normalised pose, which is not the command itself."""
    seen: list[np.ndarray] = []
    delta = sm.SE3.Delta

    def recording(d):
        seen.append(np.array(d, dtype=float))
        return delta(d)

    module = importlib.import_module("machinevisiontoolbox.VisualServo")
    monkeypatch.setattr(module.SE3, "Delta", staticmethod(recording))
    return seen


def test_ibvs_first_command_matches_mvtb(seed, monkeypatch):
    gain = 2.0
    loop = visrhc.ServoLoop(seed, controller="ibvs", desired="constant")
    f = seed.camera.project(seed.initial_pose, seed.points)
    ours = loop.step(0.0, f).V_wc

    cam = mvtb_camera(seed)
    P = seed.points.T
    p_star = cam.project_point(P, pose=camera_pose(seed.goal_pose))
    ibvs = mvtb.IBVS(cam, P=P, p_d=p_star, pose_0=camera_pose(seed.initial_pose), lmbda=gain, graphics=False)
    seen = mvtb_commands(monkeypatch)
    ibvs.init()
    ibvs.step(0.0)
    theirs = seen[-1]
    np.testing.assert_allclose(mirror_twist(ours), theirs, rtol=0, atol=1e-9)
    assert np.linalg.norm(ours) > 0.1  # a real command, not a trivially small one


@pytest.mark.parametrize("interaction", ["current", "desired", "mean"])
def test_ibvs_interaction_choices_match_visjac_p(seed, interaction):
    gain = 1.3
    sc = seed_with(seed, ibvs={"gain": gain, "interaction": interaction})
    loop = visrhc.ServoLoop(sc, controller="ibvs", desired="constant")
    f = sc.camera.project(sc.initial_pose, sc.points)
    ours = loop.step(0.0, f).V_wc

    cam = mvtb_camera(sc)
    P = sc.points.T
    pose0, posed = camera_pose(sc.initial_pose), camera_pose(sc.goal_pose)
    uv, uv_star = cam.project_point(P, pose=pose0), cam.project_point(P, pose=posed)
    z, z_star = (pose0.inv() * P)[2, :], (posed.inv() * P)[2, :]
    L = {
        "current": cam.visjac_p(uv, z),
        "desired": cam.visjac_p(uv_star, z_star),
        "mean": 0.5 * (cam.visjac_p(uv, z) + cam.visjac_p(uv_star, z_star)),
    }[interaction]
    e = (uv - uv_star).flatten(order="F")
    theirs = -gain * np.linalg.pinv(L) @ e
    np.testing.assert_allclose(mirror_twist(ours), theirs, rtol=0, atol=1e-9)


def test_ibvs_trajectory_matches_mvtb(seed, monkeypatch):
    """MVTB's own loop (gain λδ per step) against the closed loop of visrhc, with MVTB's
    pose update made the exact exponential of the held command (visrhc's zero-order hold,
    eq. 2) instead of its first-order ``SE3.Delta``: then the conventions match and so
    must the trajectories, sample by sample."""
    gain, steps = 2.0, 1500
    run = visrhc.simulate(seed, controller="ibvs", desired="constant")
    assert run.status == "ok"
    module = importlib.import_module("machinevisiontoolbox.VisualServo")
    monkeypatch.setattr(module.SE3, "Delta", staticmethod(lambda d: sm.SE3.Exp(np.asarray(d, dtype=float))))
    cam = mvtb_camera(seed)
    P = seed.points.T
    p_star = cam.project_point(P, pose=camera_pose(seed.goal_pose))
    ibvs = mvtb.IBVS(cam, P=P, p_d=p_star, pose_0=camera_pose(seed.initial_pose), lmbda=gain * seed.period,
                     graphics=False)
    ibvs.init()
    for k in range(steps):
        ibvs.step(k * seed.period)
        np.testing.assert_allclose(ibvs.camera.pose.A, camera_pose(run.g_co[k + 1]).A, rtol=0, atol=1e-9,
                                   err_msg=f"step {k}")
    # The image error has shrunk by about e^{−λt}, so the comparison was not trivial.
    f0 = np.linalg.norm(run.f[0] - run.f_cd[0])
    assert np.linalg.norm(run.f[steps] - run.f_cd[steps]) < 0.1 * f0


def test_ibvs_converges_on_the_seed_and_leaves_the_field_of_view_not(seed):
    m = visrhc.simulate(seed, controller="ibvs", desired="constant").metrics
    assert m["status"] == "ok"
    assert m["convergence_time_s"] is not None
    assert m["final_position_error_m"] < 1e-3


def test_pbvs_converges_on_the_seed_from_the_estimate(seed):
    """From an initial estimate 3 cm and 0.05 rad off: the observer corrects it while the
    law drives the estimated pose to the goal."""
    sc = seed.with_overrides({
        "initial.estimate_position": np.array([0.23, 0.18, -1.33]),
        "initial.estimate_rotation_vector": np.array([0.0, 0.03, 0.04]),
    })
    run = visrhc.simulate(sc, controller="pbvs", desired="constant")
    m = run.metrics
    assert m["status"] == "ok"
    assert m["convergence_time_s"] is not None and m["convergence_time_s"] < 5.0
    assert m["final_position_error_m"] < 1e-3 and m["final_rotation_error_rad"] < 1e-3
    # The camera path is nearly straight once the estimate has settled: PBVS's signature.
    p = np.array([np.linalg.inv(g)[:3, 3] for g in run.g_co])
    k = int(0.5 / sc.period)
    chord = p[-1] - p[k]
    off = np.cross(p[k:] - p[k], chord / np.linalg.norm(chord))
    assert np.max(np.linalg.norm(off, axis=1)) < 0.02 * np.linalg.norm(chord)


def test_pbvs_with_a_speed_cap_respects_it(seed):
    sc = seed_with(seed, pbvs={"gain": 2.0, "max_linear_speed": 0.1, "max_angular_speed": 0.4})
    run = visrhc.simulate(sc, controller="pbvs", desired="constant")
    assert np.max(np.linalg.norm(run.V_wc[:, :3], axis=1)) <= 0.1 + 1e-12
    assert np.max(np.linalg.norm(run.V_wc[:, 3:], axis=1)) <= 0.4 + 1e-12


@pytest.mark.parametrize(("tables", "field"), [
    ({"ibvs": {"gain": -1.0}}, "ibvs.gain"),
    ({"ibvs": {"interaction": "average"}}, "ibvs.interaction"),
    ({"ibvs": {"adaptive": {"at_zero": 0.1, "at_infinity": 1.0, "slope_at_zero": 3.0}}}, "ibvs.adaptive.at_zero"),
    ({"ibvs": {"max_linear_speed": 0.0}}, "ibvs.max_linear_speed"),
    ({"ibvs": {"gian": 1.0}}, "ibvs"),
    ({"pbvs": {"gain": float("nan")}}, "pbvs.gain"),
    ({"pbvs": {"max_angular_speed": -2.0}}, "pbvs.max_angular_speed"),
    ({"vpc": {"horizon": 0.0}}, "vpc.horizon"),
    ({"vpc": {"kmax": 61}}, "vpc.kmax"),
    ({"vpc": {"q": -1.0}}, "vpc.q"),
    ({"vpc": {"r": [0.1, 0.1, 0.1, 0.1, 0.1]}}, "vpc.r"),
    ({"vpc": {"r": [0.1, 0.1, 0.1, 0.0, 0.1, 0.1]}}, "vpc.r"),
    ({"vpc": {"terminal_weight": -0.5}}, "vpc.terminal_weight"),
    ({"vpc": {"pose_weight": -1.0}}, "vpc.pose_weight"),
    ({"vpc": {"pose_terminal_weight": float("nan")}}, "vpc.pose_terminal_weight"),
    ({"vpc": {"barrier_weight": 0.0}}, "vpc.barrier_weight"),
    ({"vpc": {"relaxation": 0.7}}, "vpc.relaxation"),
    ({"vpc": {"max_residual": float("inf")}}, "vpc.max_residual"),
    ({"vpc": {"barrier": 1.0}}, "vpc"),
])  # fmt: skip
def test_bad_baseline_settings_are_rejected_with_the_field_named(seed, tables, field):
    with pytest.raises(visrhc.ScenarioError, match=rf"^{field}[.:\[ ]"):
        seed_with(seed, **tables)

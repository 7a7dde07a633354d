"""PBVS's optional pose source: the pose of one image alone, by
Gauss–Newton PnP in the core, checked against `cv2.solvePnP`, and PBVS run on it."""

from __future__ import annotations

import numpy as np
import pytest

import visrhc
from visrhc._core import ScenarioError, solve_pnp

cv2 = pytest.importorskip("cv2")


def _opencv_frame(g: np.ndarray, depth_sign: float) -> np.ndarray:
    """g_co in OpenCV's camera frame (+z forward): turned by π about x for the seed's −z."""
    flip = np.diag([1.0, -1.0, -1.0, 1.0]) if depth_sign < 0 else np.eye(4)
    return flip @ g


def test_the_pose_matches_cv2_solvepnp_with_and_without_noise() -> None:
    """cv2.solvePnP (SOLVEPNP_ITERATIVE, Levenberg–Marquardt on the reprojection error) and the
    core's Gauss–Newton minimize the same error up to a constant factor (OpenCV's in pixels of a
    600 px focal length, the core's on the metric image plane), so from the same start they find
    the same pose. (In metres OpenCV's termination, tuned for pixels, stops millimetres early.)
    OpenCV's ``solvePnPRefineLM`` with a tight criterion is the reference."""
    seed = visrhc.Scenario.seed()
    lam, pts, ds = seed.camera.focal_length, seed.points, seed.depth_sign
    px = 600.0 / lam  # pixels per metre of the image plane
    K = np.diag([600.0, 600.0, 1.0])
    rng = np.random.default_rng(5)
    for noise in (0.0, 2e-6):  # 2e-6 m ≈ 0.15 px
        for _ in range(20):
            truth = visrhc.se3_exp(np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.2, 0.2), rng.uniform(-0.3, 0.3, 3)])
            truth = truth @ seed.initial_pose
            f = seed.camera.project(truth, pts) + rng.normal(0, noise, (len(pts), 2))
            start = truth @ visrhc.se3_exp(np.r_[rng.normal(0, 0.02, 3), rng.normal(0, 0.05, 3)])
            g, it = solve_pnp(seed._core, f, start)
            assert it <= 12
            # OpenCV: the image in its frame, where the seed's mirrored image has x → −x.
            uv = f * ([-1.0, 1.0] if ds < 0 else [1.0, 1.0]) * px
            s0 = _opencv_frame(start, ds)
            ok, rvec, tvec = cv2.solvePnP(pts, uv, K, None, cv2.Rodrigues(s0[:3, :3])[0], s0[:3, 3].copy(),
                                          useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE)
            assert ok
            # Its default termination (20 steps, FLT_EPSILON) stops about a micrometre early:
            # its own LM refinement with a tight criterion takes it to the minimum.
            rvec, tvec = cv2.solvePnPRefineLM(pts, uv, K, None, rvec, tvec,
                                              criteria=(cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 200, 1e-15))
            ref = np.eye(4)
            ref[:3, :3], ref[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
            mine = _opencv_frame(g, ds)
            # Noise-free both reach the truth; with noise OpenCV's LM stops within ~1e-8 m of the
            # minimum, and the core's pose is never the worse fit.
            tol = 1e-9 if noise == 0.0 else 1e-7
            assert np.abs(mine[:3, 3] - ref[:3, 3]).max() < tol, (noise, mine[:3, 3] - ref[:3, 3])
            assert np.abs(mine[:3, :3] - ref[:3, :3]).max() < tol

            def cost(rot, t, uv=uv, K=K):
                return np.sum((cv2.projectPoints(pts, rot, t, K, None)[0].reshape(-1, 2) - uv) ** 2)

            assert cost(cv2.Rodrigues(mine[:3, :3])[0], mine[:3, 3]) <= cost(rvec, tvec) * (1 + 1e-9) + 1e-24
            if noise == 0.0:
                assert np.abs(g - truth).max() < 1e-9


def test_pbvs_on_the_image_alone_converges_and_ignores_the_observers_error() -> None:
    """From an estimate that starts 3 cm and 0.1 rad off, PBVS on the observer's pose starts
    from the wrong pose; on PnP it acts on the image's own pose from the first sample, so its
    first command is the one PBVS gives on the true pose."""
    sc = visrhc.Scenario.load("estimation_error")
    truth_run = visrhc.simulate(sc.with_overrides({"initial.estimate_position": sc.initial_pose[:3, 3].tolist(),
                                                   "initial.estimate_rotation_vector": [0.0, 0.0, 0.0]}),
                                controller="pbvs", desired="constant")
    obs = visrhc.simulate(sc, controller="pbvs", desired="constant")
    pnp = visrhc.simulate(sc.with_overrides({"pbvs.pose": "pnp"}), controller="pbvs", desired="constant")
    assert np.abs(pnp.arrays["V_wc"][0] - truth_run.arrays["V_wc"][0]).max() < 1e-9
    assert np.abs(obs.arrays["V_wc"][0] - truth_run.arrays["V_wc"][0]).max() > 1e-3
    for r in (obs, pnp):
        assert r.metrics["status"] == "ok" and r.metrics["convergence_time_s"] is not None
    assert not pnp.arrays["fallback"].any()


def test_with_too_few_features_pnp_falls_back_to_the_observer_and_says_so() -> None:
    sc = visrhc.Scenario.load("estimation_error").with_overrides(
        {"pbvs.pose": "pnp", "simulation.visibility": "sensor", "simulation.min_visible": 3})
    r = visrhc.simulate(sc, controller="pbvs", desired="constant")
    lost = r.metrics["features_lost_fraction"]
    assert lost > 0  # some samples have 3 features: PnP refuses them and the step is flagged
    assert r.arrays["fallback"].any()


def test_bad_pose_source_is_named() -> None:
    with pytest.raises(ScenarioError, match=r'^pbvs\.pose: must be "observer" or "pnp"'):
        visrhc.Scenario.seed().with_overrides({"pbvs.pose": "solvepnp"})
    with pytest.raises(ValueError, match="^measured"):
        solve_pnp(visrhc.Scenario.seed()._core, np.zeros((3, 2)), np.eye(4))

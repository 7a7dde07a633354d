"""The MuJoCo camera's pinhole model against pupil-apriltags' corners, its frames'
determinism, and the frame schedule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from visrhc.mujoco.camera import frame_steps


def frame_and_truth(ms, data, q, renderer, mujoco):
    """The detected corners of every tag and their projections, at joints ``q``."""
    from visrhc.camera.detect import detect_tags, match_tag
    from visrhc.mujoco.run import _project

    data.qpos[ms.arm.qpos] = q
    mujoco.mj_forward(ms.arm.model, data)
    g_wc = np.eye(4)
    g_wc[:3, :3] = data.cam_xmat[ms.arm.camera].reshape(3, 3)
    g_wc[:3, 3] = data.cam_xpos[ms.arm.camera]
    truth, inside = _project(ms.scenario.intrinsics, np.linalg.solve(g_wc, ms.g_wo), np.asarray(ms.scenario.points))
    img = renderer.render(data)
    dets = detect_tags(img)
    found = [match_tag(dets, tag) for tag in (0, 1)]
    return img, truth, inside, found


def test_detected_corners_match_the_pinhole_of_fovy_and_resolution(seed_ms, egl, mujoco):
    """fx = fy = (H/2)/tan(fovy/2) and the principal point at the image centre, to 0.3 px
    at every corner over poses around the start, off-axis and turned."""
    from visrhc.mujoco.camera import CameraRenderer

    intr = seed_ms.scenario.intrinsics
    model = seed_ms.arm.model
    fovy = math.radians(model.cam_fovy[seed_ms.arm.camera])
    assert intr.fx == intr.fy == pytest.approx(240 / math.tan(fovy / 2), rel=1e-15)
    assert (intr.cx, intr.cy) == (319.5, 239.5)
    data = mujoco.MjData(model)
    renderer = CameraRenderer(model, seed_ms.arm.camera)
    rng = np.random.default_rng(11)
    errors = []
    for k in range(12):
        q = seed_ms.q0 + (0 if k == 0 else 1) * rng.uniform(-0.12, 0.12, 6)
        _, truth, inside, found = frame_and_truth(seed_ms, data, q, renderer, mujoco)
        if not inside.all():
            continue
        for i, (px, ok) in enumerate(found):
            assert ok.all(), (k, i)
            errors.append(px[:4] - truth[4 * i : 4 * i + 4])
    renderer.close()
    e = np.concatenate(errors)
    assert len(e) >= 8 * 8
    assert np.abs(e).max() < 0.3, np.abs(e).max()
    # No half-pixel bias: taking W/2 in OpenCV's convention would put it at 0.5 px.
    assert np.abs(e.mean(axis=0)).max() < 0.05, e.mean(axis=0)


def test_frames_are_deterministic(seed_ms, egl, mujoco):
    """The same state gives the same frame, byte for byte, from one renderer and from a new one."""
    from visrhc.mujoco.camera import CameraRenderer

    model = seed_ms.arm.model
    data = mujoco.MjData(model)
    a = CameraRenderer(model, seed_ms.arm.camera)
    q = seed_ms.q0 + np.array([0.05, -0.03, 0.02, 0.04, -0.05, 0.3])
    first, truth, _, found = frame_and_truth(seed_ms, data, q, a, mujoco)
    frame_and_truth(seed_ms, data, seed_ms.q0, a, mujoco)  # another pose in between
    again = frame_and_truth(seed_ms, data, q, a, mujoco)[0]
    a.close()
    b = CameraRenderer(model, seed_ms.arm.camera)
    fresh = frame_and_truth(seed_ms, data, q, b, mujoco)[0]
    b.close()
    assert first.dtype == np.uint8 and first.shape == (480, 640)
    assert first.std() > 10  # the tags are in it
    assert np.array_equal(first, again) and np.array_equal(first, fresh)


@pytest.mark.parametrize(("rate", "frames"), [(30.0, 180), (60.0, 360), (500.0, 3000), (None, 3000), (7.0, 42)])
def test_frame_schedule_is_the_first_control_step_at_or_after_each_frame_time(rate, frames):
    due = frame_steps(3000, 0.002, rate)
    assert due[0] and due.sum() == frames
    if rate is not None:
        # Frame k falls at step ceil(k / (rate · period)) (exact multiples: that step).
        expected = sorted({math.ceil(k / (rate * 0.002) - 1e-9) for k in range(frames)})
        assert np.flatnonzero(due).tolist() == expected

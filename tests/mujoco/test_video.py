"""``visrhc run … --video`` of a MuJoCo run: the camera's frames beside an external view."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.conftest import run_cli, variant
from tests.mujoco.conftest import SCENARIO


def test_the_video_of_a_mujoco_run_has_every_frame_at_its_size(egl, tmp_path):
    from PIL import Image

    from visrhc.figures.video import frame_samples

    (tmp_path / "s.toml").write_text(variant(SCENARIO.read_text(), "duration = 6.0", "duration = 0.3"))
    video = tmp_path / "v.gif"
    r = run_cli("run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--resolution", "320x240",
                "--video", str(video), "--video-fps", "20", "--quiet")
    assert r.returncode == 0, r.stderr
    t = np.load(tmp_path / "out" / "trajectory.npz")["t"]
    idx, speed = frame_samples(t, 20.0, 600)
    assert speed == 1.0 and len(idx) == 7  # 0.3 s at 20 frames a second, and the last sample
    with Image.open(video) as im:
        assert im.size == (800, 352)  # 10 x 4.4 inches at 80 dpi
        assert im.n_frames == len(idx)
        im.seek(0)
        first = np.asarray(im.convert("L"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("L"))
    assert np.abs(first.astype(int) - last).max() > 50  # the arm moved between them
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["status"] == "ok"


@pytest.mark.parametrize("flag", [("--video", "v.txt"), ("--video-image", "ideal")])
def test_a_video_option_that_cannot_work_is_one_line(mujoco, tmp_path, flag):
    from tests.conftest import one_error_line

    args = [*flag] if flag[0] == "--video" else [*flag, "--video", str(tmp_path / "v.gif")]
    if flag[0] == "--video":
        args[1] = str(tmp_path / flag[1])
    line = one_error_line(run_cli("run", "mujoco_ur5e_tag", "--out", str(tmp_path / "o"), *args))
    assert line.startswith(f"visrhc: error: {flag[0]}: "), line

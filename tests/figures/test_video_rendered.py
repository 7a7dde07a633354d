"""The rendered image in ``visrhc run … --video``: the sensor's 8-bit image
re-rendered from the logged poses is the image the detector was handed, sample for sample."""

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import visrhc
from visrhc.camera.render import DotStyle, Photometry, render_dots
from visrhc.camera.rendered import RenderedDetector
from visrhc.cli import main
from visrhc.figures.frames import camera_frames, pixels_of
from visrhc.figures.video import VideoError, frame_samples, write_video

cv2 = pytest.importorskip("cv2")

SCENARIOS = Path(__file__).parents[2] / "scenarios"


def load(name: str, **overrides) -> visrhc.Scenario:
    s = visrhc.Scenario.load(SCENARIOS / f"{name}.toml")
    return s.with_overrides(overrides) if overrides else s


def opencv_pixels(scenario: visrhc.Scenario, g_co: np.ndarray) -> np.ndarray:
    """The model points' pixels at ``g_co`` by OpenCV: the seed's camera looks along −z, so
    OpenCV's frame is the model frame turned by π about x."""
    assert scenario.depth_sign == -1.0
    flip = np.diag([1.0, -1.0, -1.0])
    cam_pts = (np.asarray(scenario.points) @ g_co[:3, :3].T + g_co[:3, 3]) @ flip.T
    cam = scenario.intrinsics
    px, _ = cv2.projectPoints(cam_pts, np.zeros(3), np.zeros(3), np.asarray(cam.camera_matrix),
                              np.asarray(cam.distortion))
    return px.reshape(-1, 2)


class Keeping(RenderedDetector):
    """The loop's detector, keeping every image it was handed and its answer."""

    def __init__(self, core) -> None:
        super().__init__(core)
        self.seen: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, t, points_cv, truth_px, predicted_px):
        px, found = super().__call__(t, points_cv, truth_px, predicted_px)
        self.seen.append((self.last_image.copy(), np.array(px, dtype=float), np.array(found)))
        return px, found


@pytest.fixture(scope="module")
def short():
    s = load("seed_pixels_rendered", **{"simulation.duration": 0.2})
    return s, visrhc.simulate(s)


def test_the_first_frame_is_render_dots_at_the_logged_initial_pose(short):
    s, r = short
    g0 = r.arrays["g_co"][0]
    assert np.array_equal(g0, np.asarray(s.initial_pose))
    (frame,) = camera_frames(s, r.arrays, [0])
    reference = render_dots(opencv_pixels(s, g0), 640, 480, style=DotStyle(3.0),
                            photometry=Photometry(background=20.0, contrast=200.0))
    assert frame.image.dtype == np.uint8 and frame.image.shape == (480, 640)
    assert np.array_equal(frame.image, reference)
    assert (reference > 100).sum() > 4 * 20  # four dots of radius 3 px are there
    assert frame.found.all()
    assert np.abs(frame.detected_px - opencv_pixels(s, g0)).max() < 0.1


@pytest.mark.parametrize("log_every", [1, 4])
def test_noisy_frames_are_the_images_the_detector_saw_and_its_answers(log_every):
    s = load("seed_pixels_rendered", **{"simulation.duration": 0.1, "simulation.log_every": log_every,
                                         "render.noise_sigma": 3.0, "render.blur_sigma_px": 0.8})
    keep = Keeping(s._core)
    r = visrhc.simulate(s, detector=keep)
    assert r.status == "ok" and len(keep.seen) == r.metrics["steps"] + 1 == 51
    rows = [0, 1, 3, len(r.arrays["t"]) - 1]
    frames = list(camera_frames(s, r.arrays, rows))
    for row, frame in zip(rows, frames, strict=True):
        k = round(r.arrays["t"][row] / s.period)
        assert frame.sample == k
        image, px, found = keep.seen[k]
        assert np.array_equal(frame.image, image), (row, k)
        assert np.array_equal(frame.found, found)
        if log_every == 1:  # the prediction is the loop's own: the same detections, bit for bit
            assert np.array_equal(frame.detected_px[found], px[found])
    # The noise differs from frame to frame: the replay did not restart its generator.
    assert not np.array_equal(frames[0].image, frames[1].image)


def test_the_loops_features_map_to_the_pixels_opencv_projects(short):
    # f (and f_cd, drawn the same way) are undistorted normalized coordinates of the model frame.
    s, r = short
    for n in (0, -1):
        uv = pixels_of(s.intrinsics, r.arrays["f"][n], s.depth_sign)
        np.testing.assert_allclose(uv, opencv_pixels(s, r.arrays["g_co"][n]), atol=1e-6)
    # g_cd(0) = ḡ_co(0) = g_co(0) here: the first desired features sit on the first true ones.
    np.testing.assert_allclose(pixels_of(s.intrinsics, r.arrays["f_cd"][0], s.depth_sign),
                               opencv_pixels(s, r.arrays["g_co"][0]), atol=1e-6)


def test_a_rendered_gif_has_its_frames_and_size_and_shows_the_sensor_image(short, tmp_path):
    s, r = short
    rendered = write_video(r, tmp_path / "r.gif", fps=20.0, dpi=50, scenario=s)
    ideal = write_video(r, tmp_path / "i.gif", fps=20.0, dpi=50, scenario=s, image="ideal")
    idx, _ = frame_samples(r.arrays["t"], 20.0, 600)
    means = []
    for path in (rendered, ideal):
        with Image.open(path) as im:
            assert im.n_frames == len(idx) == 5 and im.size == (500, 250)
            im.seek(0)
            left = np.asarray(im.convert("L"), dtype=float)[60:190, 60:220]
            means.append(left.mean())
    # The sensor's grey-20 background fills the rendered panel; the ideal one is a white plot.
    assert means[0] < 80 < 200 < means[1], means


def test_an_exact_pixel_run_may_be_shown_rendered_and_a_metric_one_may_not(tmp_path):
    s = load("seed_pixels", **{"simulation.duration": 0.1})
    r = visrhc.simulate(s)
    path = write_video(r, tmp_path / "e.gif", fps=20.0, dpi=40, scenario=s, image="rendered")
    with Image.open(path) as im:
        assert im.n_frames == 3
    (frame,) = camera_frames(s, r.arrays, [0])
    assert np.array_equal(frame.image, render_dots(opencv_pixels(s, r.arrays["g_co"][0]), 640, 480))
    seed = visrhc.Scenario.seed().with_overrides({"simulation.duration": 0.1})
    with pytest.raises(VideoError, match="needs the run's scenario on a pixel camera"):
        write_video(visrhc.simulate(seed), tmp_path / "m.gif", scenario=seed, image="rendered")


def test_cli_video_of_a_rendered_run_and_its_one_line_errors(tmp_path, capsys):
    text = (SCENARIOS / "seed_pixels_rendered.toml").read_text().replace("duration = 6.0", "duration = 0.1")
    short_toml = tmp_path / "short.toml"
    short_toml.write_text(text)
    assert main(["run", str(short_toml), "--out", str(tmp_path / "o"), "--quiet", "--no-plots",
                 "--video", str(tmp_path / "v.gif")]) == 0
    with Image.open(tmp_path / "v.gif") as im:
        assert im.n_frames == 3
    for argv, why in [
        (["run", "seed", "--out", str(tmp_path / "x"), "--video", str(tmp_path / "w.gif"), "--video-image",
          "rendered"], "--video-image: image: rendered needs the run's scenario on a pixel camera"),
        (["run", "seed", "--out", str(tmp_path / "y"), "--video-image", "ideal"], "--video-image: needs --video"),
    ]:
        capsys.readouterr()
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert why in err and err.count("\n") == 1, err
        assert not (tmp_path / "x").exists()

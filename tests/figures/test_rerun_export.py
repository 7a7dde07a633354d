"""``visrhc run … --rerun out.rrd``: the recording, read back with Rerun's own reader, holds
the run's features, D, the camera's 3-D path and the arm's joints, sample for sample."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import visrhc
from visrhc.cli import main
from visrhc.figures.rerun_export import camera_positions

from ..conftest import one_error_line

rr = pytest.importorskip("rerun")


def _read(path: Path) -> dict[str, list]:
    """Each entity's chunks of the recording at ``path``, as Arrow record batches."""
    out: dict[str, list] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        out.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return out


def _column(batches: list, name: str) -> list:
    rows = []
    for b in batches:
        rows += b.column(b.schema.names.index(name)).to_pylist()
    return rows


def test_the_recording_holds_the_run_sample_for_sample(tmp_path: Path) -> None:
    rrd = tmp_path / "run.rrd"
    code = main(["run", "ur5e_seed", "--out", str(tmp_path / "o"), "--no-plots", "--quiet",
                 "--set", "simulation.duration=0.2", "--rerun", str(rrd)])
    assert code == 0
    r = visrhc.simulate(visrhc.Scenario.load("ur5e_seed", {"simulation.duration": 0.2}))
    n, m = r.arrays["f"].shape[:2]
    entities = _read(rrd)
    assert {"/image/features", "/image/D", "/world/camera", "/world/camera_path", "/arm/joints"} <= set(entities)
    feats = np.array(_column(entities["/image/features"], "Points2D:positions"))
    assert feats.shape == (n, m, 2)
    np.testing.assert_allclose(feats, r.arrays["f"] * 1e3, rtol=1e-6, atol=1e-9)  # f32 in the file, mm
    t = np.array(_column(entities["/image/features"], "t"), dtype="timedelta64[ns]").astype(float) * 1e-9
    np.testing.assert_allclose(t, r.arrays["t"], atol=1e-9)
    (box,) = _column(entities["/image/D"], "LineStrips2D:strips")
    (x0, x1), (y0, y1) = r.setup.camera.fov_x, r.setup.camera.fov_y
    np.testing.assert_allclose(np.array(box[0]), 1e3 * np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]),
                               rtol=1e-6)
    (path,) = _column(entities["/world/camera_path"], "LineStrips3D:strips")
    # p_oc = −R_coᵀ p_co, checked against the inverse of each pose.
    inv = np.linalg.inv(r.arrays["g_co"])[:, :3, 3]
    np.testing.assert_allclose(camera_positions(r.arrays["g_co"]), inv, atol=1e-12)
    np.testing.assert_allclose(np.array(path[0]), inv, rtol=1e-6, atol=1e-7)
    q = np.array(_column(entities["/arm/joints"], "Scalars:scalars"))
    np.testing.assert_allclose(q, r.arrays["q"], rtol=1e-12, atol=1e-12)


def test_a_free_camera_has_no_joints(tmp_path: Path) -> None:
    rrd = tmp_path / "seed.rrd"
    assert main(["run", "seed", "--out", str(tmp_path / "o"), "--no-plots", "--quiet",
                 "--set", "simulation.duration=0.1", "--rerun", str(rrd)]) == 0
    assert "/arm/joints" not in _read(rrd) and "/image/features" in _read(rrd)


def test_without_the_extra_the_error_is_one_line_naming_it(tmp_path: Path) -> None:
    # sys.modules[name] = None makes every import of it fail, as if it were not installed.
    code = ("import sys; sys.modules['rerun'] = None; from visrhc.cli import main; "
            f"sys.exit(main(['run', 'seed', '--out', {str(tmp_path / 'o')!r}, "
            f"'--rerun', {str(tmp_path / 'x.rrd')!r}]))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    line = one_error_line(r)
    assert "pip install 'visrhc[rerun]'" in line and "rerun-sdk" in line
    assert not (tmp_path / "o").exists() and not (tmp_path / "x.rrd").exists()

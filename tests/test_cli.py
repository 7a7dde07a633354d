"""The command line: outputs, help, and one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest

from visrhc.cli import main

from .conftest import SEED


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "visrhc.cli", *args], capture_output=True, text=True)


def test_run_writes_the_four_files(tmp_path):
    assert main(["run", str(SEED), "--out", str(tmp_path), "--controller", "passivity",
                 "--desired", "constant", "--quiet"]) == 0
    for f in ("metrics.json", "trajectory.npz", "image_plane.png", "errors.png"):
        assert (tmp_path / f).is_file(), f
    assert json.loads((tmp_path / "metrics.json").read_text())["controller"] == "passivity"


def test_help_explains_each_command():
    out = run_cli("--help").stdout
    assert "run" in out and "validate" in out
    out = run_cli("run", "--help").stdout
    assert "metrics.json" in out and "--controller" in out


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("focal_length = 0.008", "focal_length = 0.008 0.1", "toml"),
        ("focal_length = 0.008", "focal_length = [1, 2]", "camera.focal_length"),
        ("rho = 6.5", "rho = nan", "cost.rho"),
        ("[-0.1, 0.1, 0.0]", "[-0.1, 0.1]", "target.points[1]"),
        ("points = [[0.1, 0.1, -0.1], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0], [0.1, -0.1, 0.0]]", "points = []",
         "target.points"),
    ],
)
def test_user_errors_are_one_line_with_exit_code_2(tmp_path, old, new, field):
    p = tmp_path / "bad.toml"
    p.write_text(SEED.read_text().replace(old, new, 1))
    r = run_cli("run", str(p), "--out", str(tmp_path / "out"))
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"visrhc: error: {field}"), lines[0]
    assert "Traceback" not in r.stderr


def test_missing_file_exit_code_2(tmp_path):
    r = run_cli("run", str(tmp_path / "nope.toml"), "--out", str(tmp_path))
    assert r.returncode == 2
    assert r.stderr.strip() == f"visrhc: error: {tmp_path / 'nope.toml'}: no such scenario file"


def test_validate(tmp_path):
    r = run_cli("validate", str(SEED))
    assert r.returncode == 0 and "ok" in r.stdout


def test_unwritable_output_is_one_line_with_exit_code_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    r = run_cli("run", str(SEED), "--out", str(blocker / "out"), "--controller", "passivity", "--quiet")
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert r.stderr.startswith("visrhc: error: ")

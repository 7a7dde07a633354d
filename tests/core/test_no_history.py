"""The product tree carries no project history: ``.ci/no-history`` fires on a planted tracker
reference, date of work or change story, lets upstream URLs and ordinary numbered prose pass,
and finds nothing in the repository itself.

The planted lines are assembled from pieces so that this file holds none of them whole."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHECK = ROOT / ".ci" / "no-history"

ISSUE = "issue"
PLANTED = [
    f"# The moving-target comparison ({ISSUE} 14).",
    f'"""Latency ({ISSUE.capitalize()} 9, item 3): delays every measurement."""',
    f"//! Targets ({ISSUE}s 2–4): passivity run < 20 ms.",
    f"    help='see {ISSUE} #12 for the layout'",
    f"# what item 5 of the {ISSUE} asks",
    "/// Fixed in pull " + "request #31.",
    "# fast hosts simulate ~600 s of this run in 0.3 s (" + "20" + "26-12-24: 611 s).",
    "# the pins as of commit " + "3ac875c" + " are kept",
    "Before this " + "change, the same setup took 13–15 s.",
]
CLEAN = [
    "# AprilTag puts pixel centres at (0.5, 0.5): https://github.com/AprilRobotics/apriltag/"
    + ISSUE + "s/121",
    "# upstream: https://github.com/ohtsukalab/autogenu-jupyter/" + "commit/dc157e7",
    "/// Bounds on the camera command `V_wc` (eq. 28), item 3 of the list below.",
    "tissue = 12; issued = 3; n_" + ISSUE + "s = 4",
    "version = \"0.3.1\"  # 1280x720 at 30 Hz, seed 20",
    "# The seed regression: four runs, SHA-256 of every logged array.",
]


def run(*paths: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, str(CHECK), *map(str, paths)],
                          capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize("line", PLANTED)
def test_planted_history_line_is_reported_with_its_line_number(tmp_path: Path, line: str) -> None:
    path = tmp_path / "module.py"
    path.write_text("x = 1\n" + line + "\ny = 2\n", encoding="utf-8")
    out = run(path)
    assert out.returncode == 1, out.stdout + out.stderr
    (reported,) = out.stdout.splitlines()
    assert reported.startswith(f"{path}:2: ") and reported.endswith(": " + line.strip())


@pytest.mark.parametrize("line", CLEAN)
def test_upstream_urls_and_numbered_prose_pass(tmp_path: Path, line: str) -> None:
    path = tmp_path / "module.rs"
    path.write_text(line + "\n", encoding="utf-8")
    out = run(path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout == ""


def test_a_url_does_not_hide_a_local_reference_on_the_same_line(tmp_path: Path) -> None:
    path = tmp_path / "scenario.toml"
    path.write_text(f"# https://github.com/AprilRobotics/apriltag/{ISSUE}s/121, see {ISSUE} 9\n",
                    encoding="utf-8")
    assert run(path).returncode == 1


def test_directories_are_walked_and_binary_files_skipped(tmp_path: Path) -> None:
    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    (tmp_path / "pkg" / "sub" / "a.md").write_text(f"ok\nsee {ISSUE} 3\n", encoding="utf-8")
    (tmp_path / "pkg" / "b.py").write_text("fine = True\n", encoding="utf-8")
    (tmp_path / "pkg" / "blob.bin").write_bytes(b"\xff\xfe\x00" + f"{ISSUE} 4".encode())
    out = run(tmp_path / "pkg")
    assert out.returncode == 1
    assert out.stdout.splitlines() == [f"{tmp_path / 'pkg' / 'sub' / 'a.md'}:2: tracker reference: see {ISSUE} 3"]


def test_a_missing_path_is_a_usage_error(tmp_path: Path) -> None:
    out = run(tmp_path / "absent")
    assert out.returncode == 2
    assert "no such file or directory" in out.stderr


def test_the_product_tree_carries_no_project_history() -> None:
    out = run()
    assert out.returncode == 0, out.stdout + out.stderr

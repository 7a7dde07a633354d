"""Each script of ``examples/`` runs, with cheap settings, and prints what it claims to show."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import visrhc

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def run(name: str, cwd: Path, **env: str) -> str:
    e = dict(os.environ, MPLBACKEND="Agg", **env)
    # The visrhc this test imports (the installed wheel, or a checkout's build on PYTHONPATH).
    pkg = str(Path(visrhc.__file__).resolve().parents[1])
    e["PYTHONPATH"] = os.pathsep.join(p for p in (pkg, e.get("PYTHONPATH", "")) if p)
    r = subprocess.run([sys.executable, str(EXAMPLES / name)], cwd=cwd, env=e, capture_output=True, text=True)
    assert r.returncode == 0, f"{name} exited {r.returncode}: {r.stderr[-2000:]}"
    return r.stdout


def test_every_example_has_a_docstring_and_a_test():
    scripts = sorted(p.name for p in EXAMPLES.glob("*.py"))
    tested = set(re.findall(r'run\("(\w+\.py)"', Path(__file__).read_text(encoding="utf-8")))
    assert set(scripts) == tested
    for name in scripts:
        text = (EXAMPLES / name).read_text(encoding="utf-8")
        assert text.startswith('"""'), f"{name}: no module docstring"


def test_three_lines(tmp_path):
    run("three_lines.py", tmp_path)
    metrics = json.loads((tmp_path / "out" / "three_lines" / "metrics.json").read_text())
    assert metrics["status"] == "ok"
    assert metrics["fov_violation_fraction"] == 0.0
    assert (tmp_path / "out" / "three_lines" / "image_plane.png").stat().st_size > 0


def test_robot_driver_loop_converges_like_the_simulator(tmp_path):
    """The driver's loop (frames at a third of the control rate, the plant integrated by the
    script itself) ends where the simulator's seed run ends."""
    import visrhc

    out = run("robot_driver_loop.py", tmp_path)
    m = re.search(r"position error ([0-9.e+-]+) m, every measured feature inside D: (\w+)", out)
    assert m, out
    sim = visrhc.simulate(visrhc.Scenario.load("seed"), log=False).metrics["final_position_error_m"]
    assert float(m.group(1)) == pytest.approx(sim, rel=1e-2)
    assert m.group(2) == "True"


def test_offline_plan(tmp_path):
    out = run("offline_plan.py", tmp_path, VISRHC_EXAMPLE_DURATION="1")
    phi0, phi1 = (float(x) for x in re.search(r"ϕ from ([0-9.e+-]+) to ([0-9.e+-]+)", out).groups())
    assert phi1 < phi0
    assert float(re.search(r"margin to the border of D ([0-9.e+-]+)", out).group(1)) > 0
    assert (tmp_path / "out" / "offline_plan.png").stat().st_size > 0


def test_sweep_and_campaign(tmp_path):
    pytest.importorskip("dask.distributed")
    out = run("sweep_and_campaign.py", tmp_path, VISRHC_EXAMPLE_RUNS="4")
    assert "sweep rhc/navigation 1.0" in out
    assert (tmp_path / "out" / "sweep" / "runs.csv").exists()
    summary = json.loads((tmp_path / "out" / "campaign" / "summary.json").read_text())
    assert summary["methods"]["rhc/navigation"]["valid"] == 4


def test_ros_camera_info(tmp_path):
    pytest.importorskip("yaml")
    pytest.importorskip("cv2")
    out = run("ros_camera_info.py", tmp_path, VISRHC_EXAMPLE_DURATION="1")
    assert "640x480 px, fx=612.3, fy=608.9" in out
    assert out.splitlines()[-1].startswith("ok: min FOV margin +")

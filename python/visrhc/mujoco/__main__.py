"""``python -m visrhc.mujoco SCENARIO --out DIR``: one run on the MuJoCo plant.

Writes ``DIR/log.npz`` (every control sample: joints, commanded and actual joint
velocities and their difference, torques, MuJoCo's true ``g_co``, the estimate, the true
pixels, what was measured and what was in view) and ``DIR/summary.json``, and prints the
summary's verdict line. Exit codes: 0 a run that reached its duration, 1 one that ended
early (``diverged``, ``servo_fault``, ``robot_fault``; its data kept), 2 a user error (one
line on stderr), 130 Ctrl-C (the data so far kept).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from visrhc._core import ScenarioError
from visrhc.optional import MissingDependencyError


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m visrhc.mujoco", description=__doc__.splitlines()[0])
    p.add_argument("scenario", help='a scenario with [plant] kind = "mujoco" (e.g. mujoco_ur5e_tag)')
    p.add_argument("--out", type=Path, help="folder for log.npz and summary.json")
    p.add_argument("--controller", help="override the scenario's controller (rhc, passivity, ...)")
    p.add_argument("--resolution", help="the camera's WIDTHxHEIGHT instead of the model's (same field of view)")
    p.add_argument(
        "--between",
        choices=("hold", "predict"),
        default="hold",
        help="between camera frames: hold the last frame's features (default), or measure nothing (observer predicts)",
    )
    a = p.parse_args(argv)
    from visrhc.mujoco.run import load_scenario, run

    try:
        res = None
        if a.resolution:
            try:
                w, h = (int(x) for x in a.resolution.lower().split("x"))
                assert w > 0 and h > 0
            except (ValueError, AssertionError):
                raise ScenarioError(f"--resolution: must be WIDTHxHEIGHT, got {a.resolution!r}") from None
            res = (w, h)
        ms = load_scenario(a.scenario, resolution=res)
        r = run(ms, controller=a.controller, between=a.between)
    except (ScenarioError, MissingDependencyError, ValueError) as e:
        print(f"error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(a.out / "log.npz", **r.log)
        (a.out / "summary.json").write_text(json.dumps(r.summary, indent=2) + "\n")
    s = r.summary
    print(
        f"{s['status']}: {s['samples']} samples, {s['frames']} frames, final error {s['final_position_error_m']:.3g} m "
        f"/ {s['final_rotation_error_rad']:.3g} rad, converged {s['converged']}, all in view {s['all_in_view']}, "
        f"joint-velocity tracking error rms {s['rms_qdot_error']:.3g} rad/s, {s['wall_s']:.2f} s wall"
        + (f" ({s['message']})" if s["message"] else "")
    )
    return {"ok": 0, "interrupted": 130}.get(s["status"], 1)


if __name__ == "__main__":
    sys.exit(main())

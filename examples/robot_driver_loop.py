"""A ``ServoLoop`` driven from a robot driver's own control loop.

The driver owns the clock and the hardware: at each control period it reads the camera's
features (or nothing, when no new frame came in), asks the loop for the camera twist
``V_wc`` and sends it to the robot. Here the "robot" is a kinematic camera integrated
exactly (eq. 2 with a static target, ``g_co <- exp(-V_wc^ dt) g_co``), and the "camera" projects
the target's points through the scenario's pinhole model, at a third of the control rate.
Replace ``read_features`` and ``send_camera_twist`` with your driver's calls.

``VISRHC_EXAMPLE_DURATION`` (seconds, default: the scenario's) shortens the loop.
"""

import os

import numpy as np

import visrhc

scenario = visrhc.Scenario.load("seed")
cfg = scenario.to_dict()
sim = cfg["simulation"]
dt = sim["period"]
duration = float(os.environ.get("VISRHC_EXAMPLE_DURATION", sim["duration"]))
points = np.array(cfg["target"]["points"])  # the target's points in its own frame
camera = visrhc.Camera(
    cfg["camera"]["focal_length"], fov_x=cfg["camera"]["fov_x"], fov_y=cfg["camera"]["fov_y"]
)

# The true camera-to-object pose, which only the simulated robot knows.
g_co = np.eye(4)
g_co[:3, 3] = cfg["initial"]["position"]


def read_features(k: int) -> np.ndarray | None:
    """The camera driver: the image features (m, 2), or None between frames (every 3rd step)."""
    if k % 3:
        return None
    return np.array(camera.project(g_co, points))


def send_camera_twist(v_wc: np.ndarray) -> None:
    """The robot driver: move the camera with body twist ``v_wc`` = [v, ω] for one period."""
    global g_co
    g_co = visrhc.se3_exp(-np.asarray(v_wc) * dt) @ g_co


loop = visrhc.ServoLoop(scenario)
all_in_view = True
for k in range(round(duration / dt)):
    out = loop.step(k * dt, read_features(k))
    send_camera_twist(out.V_wc)
    loop.advance()
    all_in_view &= bool(out.all_in_view) or not out.frame

goal = np.array(cfg["goal"]["position"])
print(f"after {duration:g} s: position error {np.linalg.norm(g_co[:3, 3] - goal):.2e} m, "
      f"every measured feature inside D: {all_in_view}")

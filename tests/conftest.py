import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import visrhc

ROOT = Path(__file__).resolve().parent.parent
SEED = ROOT / "scenarios" / "seed.toml"
SEED_BOUNDED = ROOT / "scenarios" / "seed_bounded.toml"

#: Edits of the seed scenario's text that its checks reject: (old, new, the field path its
#: one-line message starts with). The library is tried with all of them (test_scenario.py),
#: the command line with :data:`CLI_SCENARIO_ERRORS` (test_cli.py).
CLI_SCENARIO_ERRORS = [
    # One of each kind: malformed TOML, a wrong type, a non-finite number, a wrong length, an empty list.
    ("focal_length = 0.008", "focal_length = 0.008 0.1", "toml"),
    ("focal_length = 0.008", "focal_length = [1, 2]", "camera.focal_length"),
    ("rho = 6.5", "rho = nan", "cost.rho"),
    ("[-0.1, 0.1, 0.0]", "[-0.1, 0.1]", "target.points[1]"),
    ("points = [[0.1, 0.1, -0.1], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0], [0.1, -0.1, 0.0]]", "points = []",
     "target.points"),
]
SCENARIO_ERRORS = [
    ("focal_length = 0.008", "focal_length = \"x\"", "camera.focal_length"),
    ("focal_length = 0.008", "focal_length = nan", "camera.focal_length"),
    ("focal_length = 0.008", "focal_length = -0.008", "camera.focal_length"),
    ("fov_x = [-0.0023, 0.0023]", "fov_x = [0.0023, -0.0023]", "camera.fov_x"),
    ("fov_y = [-0.0026, 0.0026]", "fov_y = [-0.0026]", "camera.fov_y"),
    ("[-0.1, -0.1, 0.0]", "[-0.1, inf, 0.0]", "target.points[2][1]"),
    ("points = [[0.1, 0.1, -0.1], ", "points = [", "target.points"),
    ("position = [0.2, 0.2, -1.35]", "position = [0.2, 0.2, 0.05]", "initial"),
    ("position = [0.2, 0.2, -1.35]", "position = [0.7, 0.2, -1.35]", "initial"),
    ("position = [-0.23, -0.3, -1.35]", "position = [-0.9, -0.3, -1.35]", "goal"),
    ("period = 0.002", "period = 0", "simulation.period"),
    ("duration = 6.0", "duration = -1.0", "simulation.duration"),
    ("log_every = 1", "log_every = 0", "simulation.log_every"),
    ("image_noise_std = 0.0", "image_noise_std = -1.0", "simulation.image_noise_std"),
    ("seed = 0", "seed = -1", "simulation.seed"),
    ("q_pc = 10.0", "q_pc = -10.0", "cost.q_pc"),
    ("r = 1.0", "r = [1.0, 2.0]", "cost.r"),
    ("rho = 6.5", "rho = 6.0", "cost.rho"),
    ("rho = 6.5", "rho = 0.0", "cost.rho"),
    ("steps = 10", "steps = 0", "rhc.steps"),
    ("kmax = 5", "kmax = 500", "rhc.kmax"),
    ("zeta = 500.0", "zeta = -1.0", "rhc.zeta"),
    ("fd_step = 1e-6", "fd_step = 0.0", "rhc.fd_step"),
    ("horizon = 0.02", "horizon = -0.02", "rhc.horizon"),
    ("kappa = 1.0", "kappa = 0.0", "planner.kappa"),
    ("k_cd = 2e-5", "k_cd = -2e-5", "planner.k_cd"),
    ("kind = \"navigation\"", "kind = \"potential\"", "planner.kind"),
    ("controller = \"rhc\"", "controller = \"lqr\"", "controller"),
    ("[camera]", "[camera]\nzoom = 2.0", "camera.zoom"),
    ("[camera]", "[camra]\nfocal_length = 1.0\n[camera]", "camra"),
    *CLI_SCENARIO_ERRORS,
]


def canonical(records):
    """A campaign's records without wall-clock columns or empty cells, as exact text (NaN
    equal to NaN), to compare runs of the same starts."""
    return [json.dumps({k: v for k, v in r.items() if not k.startswith("timing.") and v is not None},
                       sort_keys=True) for r in records]


def variant(text, old, new):
    """``text`` with its first ``old`` replaced by ``new``, after asserting ``old`` is there
    (so a case never passes on an edit that did not happen)."""
    assert old in text, old
    return text.replace(old, new, 1)


def run_cli(*args, cwd=None, timeout=300):
    """``python -m visrhc.cli ARGS`` in a fresh process (its exit code and its text output)."""
    return subprocess.run([sys.executable, "-m", "visrhc.cli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def one_error_line(r, code=2):
    """Asserts the command exited with ``code`` having written exactly one line on stderr and
    no traceback; returns that line."""
    assert r.returncode == code, (r.returncode, r.stderr)
    assert r.stderr.count("\n") == 1 and r.stderr.endswith("\n") and "Traceback" not in r.stderr, r.stderr
    return r.stderr[:-1]


def pose(p, w):
    """The 4×4 pose at position ``p`` with rotation ``exp(w^)``."""
    g = visrhc.se3_exp(np.r_[np.zeros(3), w])
    g[:3, 3] = p
    return g


def optimum(solved):
    """The inputs of a CasADi reference's ``solve`` (its ``(inputs, stats)``), after
    asserting that IPOPT converged."""
    best, stats = solved
    assert stats["success"], stats["return_status"]
    return best


def rel_diff(a, b):
    """``‖a − b‖ / ‖b‖``."""
    return np.linalg.norm(a - b) / np.linalg.norm(b)


def close_to(mine, best, t, checked, tol=1e-4):
    """Asserts the C/GMRES sequence ``mine`` is within ``tol`` (relative) of IPOPT's
    ``best`` at ``t``, and records the gap in ``checked``."""
    rel = rel_diff(mine, best)
    checked.append(rel)
    assert rel < tol, (t, rel)


def error_step(g_ec, g_ee, u, dt, step_wo=None):
    """The error poses one sample ``dt`` on under the input ``u = [u_c; u_e]`` held over it
    (eq. 13), with the target's own step ``step_wo`` on the right when it moves."""
    g_ec = visrhc.se3_exp(-u[:6] * dt) @ g_ec
    g_ee = visrhc.se3_exp(-u[6:] * dt) @ g_ee
    if step_wo is not None:
        g_ec, g_ee = g_ec @ step_wo, g_ee @ step_wo
    return g_ec, g_ee


@pytest.fixture(scope="session")
def seed() -> visrhc.Scenario:
    return visrhc.Scenario.load(SEED)


@pytest.fixture(scope="session")
def seed_text() -> str:
    return SEED.read_text()


@pytest.fixture(scope="session")
def seed_camera() -> visrhc.Camera:
    return visrhc.Camera(0.008, fov_x=(-0.0023, 0.0023), fov_y=(-0.0026, 0.0026))


@pytest.fixture(scope="session")
def seed_points() -> np.ndarray:
    return np.array([[0.1, 0.1, -0.1], [-0.1, 0.1, 0.0], [-0.1, -0.1, 0.0], [0.1, -0.1, 0.0]])

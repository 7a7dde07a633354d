from pathlib import Path

import numpy as np
import pytest

import visrhc

ROOT = Path(__file__).resolve().parent.parent
SEED = ROOT / "scenarios" / "seed.toml"
SEED_BOUNDED = ROOT / "scenarios" / "seed_bounded.toml"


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

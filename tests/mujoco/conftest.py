"""Fixtures of the MuJoCo tests. Without the ``mujoco`` package, or without a working
offscreen OpenGL (EGL), the tests that need them skip with a reason naming what is
missing; with ``VISRHC_REQUIRE_MUJOCO=1`` (CI, whose machine has Mesa EGL) they fail instead."""

from __future__ import annotations

import os

import pytest

from tests.conftest import ROOT

SCENARIO = ROOT / "scenarios" / "mujoco_ur5e_tag.toml"


def _missing(reason: str):
    if os.environ.get("VISRHC_REQUIRE_MUJOCO") == "1":
        pytest.fail(f"VISRHC_REQUIRE_MUJOCO=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def mujoco():
    try:
        from visrhc.mujoco import MujocoUnavailableError, import_mujoco

        return import_mujoco()
    except MujocoUnavailableError as e:
        _missing(f"the mujoco package is not installed ({e})")


@pytest.fixture(scope="session")
def egl(mujoco):
    """A working offscreen renderer: the reason a test skips is the renderer's own message."""
    from visrhc.mujoco import MujocoUnavailableError
    from visrhc.mujoco.camera import CameraRenderer

    model = mujoco.MjModel.from_xml_string(
        '<mujoco><visual><global offwidth="8" offheight="8"/></visual>'
        '<worldbody><camera name="c" resolution="8 8"/></worldbody></mujoco>'
    )
    try:
        CameraRenderer(model, 0).close()
    except MujocoUnavailableError as e:
        _missing(f"no working offscreen OpenGL (EGL): {e}")
    return True


@pytest.fixture(scope="session")
def seed_ms(mujoco):
    """The shipped MuJoCo seed scenario, loaded and checked."""
    from visrhc.mujoco.run import load_scenario

    return load_scenario(SCENARIO)

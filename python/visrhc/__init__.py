"""visrhc: real-time visual servoing with stability and field-of-view guarantees.

A visual motion observer estimates the camera-to-object pose from image features, a
stabilizing receding horizon controller (C/GMRES with a control-Lyapunov terminal cost)
drives the error to zero, and an image-space navigation-function planner keeps every
feature in view.

Three lines from import to a figure::

    import visrhc
    result = visrhc.simulate(visrhc.Scenario.load("scenarios/seed.toml"))
    result.plot_image_plane()

Everything else a user needs sits in one subpackage: :mod:`visrhc.studies` (campaigns and
sweeps), :mod:`visrhc.camera` (calibration, rendering, detection), :mod:`visrhc.mujoco`,
:mod:`visrhc.figures`, :mod:`visrhc.reproduce`; every error derives from
:class:`visrhc.errors.VisrhcError`.

Poses are 4x4 homogeneous numpy arrays, twists are ``[v, w]`` 6-arrays (translation first).
"""

# First of all: the command line's Ctrl-C during its imports (visrhc._startup).
from visrhc import _startup  # noqa: F401
from visrhc._core import (
    CONTROLLERS,
    CONVERGED_POSITION_M,
    CONVERGED_ROTATION_RAD,
    DESIRED_MOTIONS,
    Arm,
    BoundedRhcSolver,
    Camera,
    Intrinsics,
    RhcSolver,
    VpcSolver,
    adjoint,
    error_vector,
    hat,
    pose_from_error_vector,
    rotation_potential,
    se3_compose,
    se3_exp,
    se3_inverse,
    se3_log,
    solve_pnp,
    vee,
)
from visrhc._version import __version__ as __version__
from visrhc.errors import Interrupted, RobotFaultError, ScenarioError, ServoFaultError, VisrhcError
from visrhc.result import RunStatus, SimulationResult
from visrhc.scenario import Scenario
from visrhc.servo import JointStep, PlannedPath, ServoLoop, ServoStep, plan_path
from visrhc.simulate import CancelToken, SimulationInterrupted, simulate

__all__ = [
    "CONTROLLERS",
    "CONVERGED_POSITION_M",
    "CONVERGED_ROTATION_RAD",
    "DESIRED_MOTIONS",
    "Arm",
    "BoundedRhcSolver",
    "Camera",
    "CancelToken",
    "Interrupted",
    "Intrinsics",
    "JointStep",
    "PlannedPath",
    "RhcSolver",
    "RobotFaultError",
    "RunStatus",
    "Scenario",
    "ScenarioError",
    "ServoFaultError",
    "ServoLoop",
    "ServoStep",
    "SimulationInterrupted",
    "SimulationResult",
    "VisrhcError",
    "VpcSolver",
    "adjoint",
    "error_vector",
    "hat",
    "plan_path",
    "pose_from_error_vector",
    "rotation_potential",
    "se3_compose",
    "se3_exp",
    "se3_inverse",
    "se3_log",
    "simulate",
    "solve_pnp",
    "vee",
]
